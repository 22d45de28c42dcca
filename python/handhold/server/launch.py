"""Starting the server: uvicorn on 127.0.0.1 only, a fresh token, the URL printed.

The listening socket is bound here to ``127.0.0.1`` (never a wildcard address; there is
no option to change it) and handed to uvicorn, so the port is known before the URL is
printed and port 0 picks a free one. :func:`serve` runs until Ctrl-C;
:func:`running` runs a server in a thread for tests and benchmarks.
"""

from __future__ import annotations

import contextlib
import socket
import sys
import threading
import time
import webbrowser
from collections.abc import Iterator
from typing import Final

import uvicorn

from handhold.server.app import create_app, new_token
from handhold.server.session import Session

__all__ = ["HOST", "bind", "running", "serve"]

#: The only address the server listens on.
HOST: Final = "127.0.0.1"
#: How long :func:`running` waits for the server to come up.
START_TIMEOUT_S: Final = 10.0


def bind(port: int = 0) -> socket.socket:
    """A listening TCP socket on 127.0.0.1 (port 0: a free one).

    Raises
    ------
    OSError
        With a message naming the port when it is taken.
    """
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.bind((HOST, port))
    except OSError as exc:
        sock.close()
        raise OSError(
            exc.errno, f"cannot listen on {HOST}:{port}: {exc.strerror}; pick another --port"
        ) from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def _server(session: Session, sock: socket.socket, token: str) -> uvicorn.Server:
    port = sock.getsockname()[1]
    app = create_app(session, token=token, port=port)
    config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="off")
    return uvicorn.Server(config)


def serve(session: Session, *, port: int = 0, open_browser: bool = True) -> int:
    """Serve ``session`` until Ctrl-C; prints the URL (and opens it unless told not to)."""
    sock = bind(port)
    token = new_token()
    url = f"http://{HOST}:{sock.getsockname()[1]}/{token}/"
    server = _server(session, sock, token)
    print(f"handhold {session.mode}: {url}", flush=True)
    print("  (the token in the URL is this launch's key; Ctrl-C stops the server)", flush=True)
    if open_browser:
        threading.Timer(0.5, lambda: webbrowser.open(url)).start()
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:
        pass
    finally:
        sock.close()
    print("stopped", file=sys.stderr)
    return 0


@contextlib.contextmanager
def running(session: Session, *, port: int = 0) -> Iterator[str]:
    """Run a server for ``session`` in a thread; yields its URL (with the token).

    Examples
    --------
    >>> from pathlib import Path
    >>> import urllib.request
    >>> s = Session(mode="view", root=Path("."), target=Path("."))
    >>> with running(s) as url:
    ...     urllib.request.urlopen(url + "api/session").status
    200
    """
    sock = bind(port)
    token = new_token()
    url = f"http://{HOST}:{sock.getsockname()[1]}/{token}/"
    server = _server(session, sock, token)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + START_TIMEOUT_S
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError("the server did not start")
        time.sleep(0.01)
    try:
        yield url
    finally:
        server.should_exit = True
        thread.join(START_TIMEOUT_S)
        sock.close()
