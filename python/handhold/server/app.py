"""The HTTP side of the design tool and viewer: a Starlette app guarded by a launch token.

Every URL starts with ``/TOKEN/`` (a random token made per launch, see :func:`new_token`):
the page is ``http://127.0.0.1:PORT/TOKEN/``, its assets and API calls are relative to it,
so each request carries the token without cookies (a cookie would be sent to every port of
127.0.0.1, including another local user's server). A request is refused with 403 when

* its path does not start with the token (another local user, another web page: neither
  knows it),
* its ``Host`` is not ``127.0.0.1:PORT`` or ``localhost:PORT`` (DNS rebinding), or
* it is a POST whose ``Origin`` is another site's.

Request bodies are capped (:data:`MAX_BODY_BYTES`, 413 past it). Files are served and
saved only inside the session's folder (:meth:`Session.inside`; 403 otherwise).
"""

from __future__ import annotations

import asyncio
import hmac
import json
import secrets
from pathlib import Path
from typing import Any, Final

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, PlainTextResponse, Response
from starlette.routing import Route
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from handhold._io import OutsideFolderError, UnsafeDestinationError
from handhold.server.convert import JsonFieldError
from handhold.server.session import Session

__all__ = ["MAX_BODY_BYTES", "STATIC_DIR", "TOKEN_BYTES", "create_app", "new_token"]

#: Largest request body (a save of a smart object with a few thousand sections is ~2 MB).
MAX_BODY_BYTES: Final = 16 * 1024 * 1024
#: Random bytes in a launch token (URL-safe base64: 32 characters).
TOKEN_BYTES: Final = 24
#: The built page (``make web`` writes it; shipped in the wheel).
STATIC_DIR: Final = Path(__file__).parent / "static"

FORBIDDEN_TOKEN: Final = (
    "forbidden: every request must carry this launch's token (open the URL that "
    "handhold design/view printed)"
)


def new_token() -> str:
    """A fresh launch token (URL-safe, :data:`TOKEN_BYTES` random bytes)."""
    return secrets.token_urlsafe(TOKEN_BYTES)


class _Guard:
    """ASGI middleware: token prefix, Host and Origin checks, body cap (see module doc)."""

    def __init__(self, app: ASGIApp, *, token: str, port: int | None) -> None:
        self.app = app
        self.prefix = f"/{token}"
        self.port = port

    def _hosts(self) -> set[str]:
        if self.port is None:
            return {"127.0.0.1", "localhost", "testserver"}
        return {f"127.0.0.1:{self.port}", f"localhost:{self.port}"}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        path: str = scope["path"]
        head, _, rest = path[1:].partition("/")
        if not hmac.compare_digest(f"/{head}".encode(), self.prefix.encode()):
            await PlainTextResponse(FORBIDDEN_TOKEN, 403)(scope, receive, send)
            return
        if headers.get("host", "") not in self._hosts():
            msg = "forbidden: this server answers only to 127.0.0.1 and localhost"
            await PlainTextResponse(msg, 403)(scope, receive, send)
            return
        origin = headers.get("origin")
        foreign = origin is not None and origin.removeprefix("http://") not in self._hosts()
        if scope["method"] != "GET" and foreign:
            msg = f"forbidden: a request from {origin} may not drive this server"
            await PlainTextResponse(msg, 403)(scope, receive, send)
            return
        if path == self.prefix:
            await Response(status_code=307, headers={"location": self.prefix + "/"})(
                scope, receive, send
            )
            return
        length = headers.get("content-length")
        if length is not None and (not length.isdigit() or int(length) > MAX_BODY_BYTES):
            await _too_large(scope, receive, send)
            return
        # Read the whole (capped) body before the app runs, so a refusal is one clean 413.
        chunks: list[bytes] = []
        seen = 0
        more = True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                return  # the client went away
            chunk = message.get("body", b"")
            seen += len(chunk)
            if seen > MAX_BODY_BYTES:
                await _too_large(scope, receive, send)
                return
            chunks.append(chunk)
            more = bool(message.get("more_body", False))
        body = b"".join(chunks)
        sent = False

        async def replay() -> Message:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        inner = dict(scope, path="/" + rest, raw_path=("/" + rest).encode(), root_path="")
        await self.app(inner, replay, send)


async def _too_large(scope: Scope, receive: Receive, send: Send) -> None:
    msg = f"request body over {MAX_BODY_BYTES // (1024 * 1024)} MiB refused"
    await PlainTextResponse(msg, 413)(scope, receive, send)


def _error(message: str, status: int = 400) -> JSONResponse:
    return JSONResponse({"error": message}, status)


async def _json_body(request: Request) -> Any:
    try:
        return json.loads(await request.body())
    except (ValueError, UnicodeDecodeError) as exc:
        raise JsonFieldError(f"the request body is not JSON: {exc}") from None


def _regions(data: Any) -> list[tuple[str, int, tuple[int, int]]] | None:
    """The page's grasp regions for a re-run's remapping (None: the object's own)."""
    if data is None:
        return None
    if not isinstance(data, list):
        raise JsonFieldError("regions: expected a list of {name, tube, sections}")
    out = []
    for i, r in enumerate(data):
        try:
            a, b = (int(x) for x in r["sections"])
            out.append((str(r["name"]), int(r["tube"]), (a, b)))
        except (KeyError, TypeError, ValueError):
            raise JsonFieldError(
                f"regions[{i}]: expected {{name, tube, sections: [start, stop]}}, got {r!r}"
            ) from None
    return out


def create_app(session: Session, *, token: str, port: int | None = None) -> ASGIApp:
    """The ASGI app serving ``session`` under ``/token/``.

    Parameters
    ----------
    session : Session
    token : str
        The launch token every path must start with.
    port : int or None
        The port it listens on (for the ``Host`` check); None accepts any port (tests).
    """

    async def index(request: Request) -> Response:
        page = STATIC_DIR / "index.html"
        if not page.is_file():
            return PlainTextResponse(
                "the page is not built: run `make web` in the Handhold checkout", 500
            )
        return FileResponse(page, headers={"cache-control": "no-store"})

    async def api_session(request: Request) -> Response:
        return JSONResponse(session.session_json())

    async def api_mesh(request: Request) -> Response:
        if session.mesh is None:
            return _error("this session has no mesh", 404)
        data = await asyncio.to_thread(session.mesh_bytes)
        return Response(data, media_type="application/octet-stream")

    async def api_file(request: Request) -> Response:
        rel = request.query_params.get("path", "")
        try:
            path = session.inside(rel, what="file")
        except OutsideFolderError as exc:
            return _error(str(exc), 403)
        if not path.is_file():
            return _error(f"{rel}: no such file in {session.root}", 404)
        return FileResponse(path)

    async def api_hand(request: Request) -> Response:
        q = request.query_params
        try:
            data = await asyncio.to_thread(
                session.hand_json,
                length_m=float(q.get("length_m", "nan")),
                breadth_m=float(q.get("breadth_m", "nan")),
                side=q.get("side", "right"),
            )
        except ValueError as exc:
            return _error(str(exc))
        return JSONResponse(data)

    async def api_grasp(request: Request) -> Response:
        try:
            body = await _json_body(request)
            if not isinstance(body, dict):
                raise JsonFieldError("the grasp request must be a JSON object")
            data = await asyncio.to_thread(session.preview, body)
        except (ValueError, TypeError, KeyError) as exc:
            return _error(str(exc))
        return JSONResponse(data)

    async def api_save(request: Request) -> Response:
        try:
            body = await _json_body(request)
        except JsonFieldError as exc:
            return _error(str(exc))
        if not isinstance(body, dict) or "object" not in body:
            return _error('a save sends {"object": ..., "path": optional}')
        try:
            result = await asyncio.to_thread(session.save, body["object"], body.get("path"))
        except (OutsideFolderError, UnsafeDestinationError) as exc:
            return _error(str(exc), 403)
        except OSError as exc:
            return _error(str(exc), 500)
        problems = [
            {"message": p.message, "line": p.line, "column": p.column} for p in result.problems
        ]
        status = 200 if result.ok else 422
        return JSONResponse(
            {"ok": result.ok, "path": result.path, "problems": problems, "xml": result.xml},
            status,
        )

    async def api_analyze(request: Request) -> Response:
        if request.method == "POST":
            try:
                body = await _json_body(request)
                if not isinstance(body, dict):
                    raise JsonFieldError('a re-run sends {"radii_m": [...], "regions": [...]}')
                session.start_analysis(list(body.get("radii_m", [])), _regions(body.get("regions")))
            except (ValueError, TypeError, AttributeError) as exc:
                return _error(str(exc))
        return JSONResponse(_job_json(request.method == "GET"))

    async def api_analyze_cancel(request: Request) -> Response:
        try:
            session.cancel_analysis()
        except ValueError as exc:
            return _error(str(exc), 409)
        return JSONResponse(_job_json(False))

    def _job_json(with_session: bool) -> dict[str, Any]:
        job = session.job
        out: dict[str, Any] = {
            "state": job.state,
            "done": job.done,
            "total": job.total,
            "message": job.message,
            "error": job.error,
        }
        if job.state == "done" and with_session:
            out["session"] = session.session_json()
            out["remap"] = [r.to_json() for r in job.remap]
        return out

    routes = [
        Route("/", index),
        Route("/api/session", api_session),
        Route("/api/mesh", api_mesh),
        Route("/api/file", api_file),
        Route("/api/hand", api_hand),
        Route("/api/grasp", api_grasp, methods=["POST"]),
        Route("/api/save", api_save, methods=["POST"]),
        Route("/api/analyze", api_analyze, methods=["GET", "POST"]),
        Route("/api/analyze/cancel", api_analyze_cancel, methods=["POST"]),
    ]
    app = Starlette(routes=routes)
    if (STATIC_DIR / "assets").is_dir():
        app.mount("/assets", StaticFiles(directory=STATIC_DIR / "assets"), name="assets")
    return _Guard(app, token=token, port=port)
