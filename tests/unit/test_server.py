"""The design tool's server: the launch token, 127.0.0.1 only, the folder rule, the body
cap, saves (validated, atomic, concurrent), the JSON form of smart objects, the live
grasp preview endpoint, and the ``design``/``view`` commands' refusals."""

from __future__ import annotations

import copy
import json
import shutil
import socket
import threading
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import pytest
from handhold.cli import main
from handhold.server import MAX_BODY_BYTES, Session, create_app, running
from handhold.server.convert import object_from_json, object_to_json
from handhold.smartobject import from_xml, to_xml
from handhold.smartobject import load as load_object
from handhold.smartobject.xmlio import check_bytes
from starlette.testclient import TestClient

REPO = Path(__file__).resolve().parents[2]
TOKEN = "T0ken-for-tests_0123456789abcdef"


@pytest.fixture(scope="module")
def mug_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("mug")
    for f in ("mug.obj", "mug.xml"):
        shutil.copy(REPO / "examples" / "mug" / f, d / f)
    (d.parent / "secret.txt").write_text("not yours")
    (d / "escape.txt").symlink_to(d.parent / "secret.txt")
    (d / "inside.txt").write_text("hello")
    return d


@pytest.fixture(scope="module")
def session(mug_dir: Path) -> Session:
    return Session.for_design(mug_dir / "mug.xml")


@pytest.fixture()
def client(session: Session) -> TestClient:
    return TestClient(create_app(session, token=TOKEN))


def _mug_json(session: Session) -> dict[str, Any]:
    assert session.obj is not None
    return object_to_json(load_object(REPO / "examples" / "mug" / "mug.xml"))


# ---- the token ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "path",
    [
        "/",
        "/api/session",
        "/api/mesh",
        "/assets/index.js",
        "/wrong-token/api/session",
        f"/{TOKEN}x/api/session",
        f"/{TOKEN[:-1]}/api/session",
        f"/x/{TOKEN}/api/session",
    ],
)
def test_every_request_without_the_token_is_refused(client: TestClient, path: str) -> None:
    r = client.get(path)
    assert r.status_code == 403
    assert r.text.startswith("forbidden: every request must carry this launch's token")


def test_a_post_without_the_token_is_refused(client: TestClient, session: Session) -> None:
    r = client.post("/api/save", json={"object": _mug_json(session)})
    assert r.status_code == 403


def test_with_the_token_the_page_and_api_answer(client: TestClient) -> None:
    assert client.get(f"/{TOKEN}/api/session").json()["mode"] == "design"
    assert client.get(f"/{TOKEN}", follow_redirects=False).headers["location"] == f"/{TOKEN}/"
    page = client.get(f"/{TOKEN}/")
    assert page.status_code == 200 and '<canvas id="view">' in page.text


def test_the_tokens_differ_per_launch() -> None:
    from handhold.server import new_token

    tokens = {new_token() for _ in range(50)}
    assert len(tokens) == 50 and all(len(t) == 32 for t in tokens)


def test_another_host_name_is_refused(session: Session) -> None:
    c = TestClient(create_app(session, token=TOKEN, port=8123), base_url="http://evil.example:8123")
    r = c.get(f"/{TOKEN}/api/session")
    assert r.status_code == 403
    assert r.text == "forbidden: this server answers only to 127.0.0.1 and localhost"
    ok = TestClient(create_app(session, token=TOKEN, port=8123), base_url="http://127.0.0.1:8123")
    assert ok.get(f"/{TOKEN}/api/session").status_code == 200


def test_a_post_from_another_site_is_refused(client: TestClient, session: Session) -> None:
    r = client.post(
        f"/{TOKEN}/api/save",
        json={"object": _mug_json(session)},
        headers={"origin": "http://evil.example"},
    )
    assert r.status_code == 403
    assert r.text == "forbidden: a request from http://evil.example may not drive this server"


# ---- 127.0.0.1 only --------------------------------------------------------------------


def test_the_server_listens_on_127_0_0_1_only(session: Session) -> None:
    with running(session) as url:
        port = int(url.split(":")[2].split("/")[0])
        assert url.startswith(f"http://127.0.0.1:{port}/")
        with urllib.request.urlopen(url + "api/session") as r:
            assert r.status == 200
        # A wildcard bind would answer on every loopback address; 127.0.0.1 alone does not.
        with pytest.raises(ConnectionRefusedError):
            socket.create_connection(("127.0.0.2", port), timeout=2).close()
        with pytest.raises(urllib.error.HTTPError) as exc:
            urllib.request.urlopen(url.rsplit("/", 2)[0] + "/api/session")
        assert exc.value.code == 403


# ---- the folder rule -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("path", "why"),
    [
        ("../secret.txt", "it climbs out with '..'"),
        ("sub/../../secret.txt", "it climbs out with '..'"),
        ("/etc/passwd", "it is an absolute path"),
        ("escape.txt", "a symbolic link leads to"),
    ],
)
def test_files_outside_the_folder_are_refused(client: TestClient, path: str, why: str) -> None:
    r = client.get(f"/{TOKEN}/api/file", params={"path": path})
    assert r.status_code == 403
    message = r.json()["error"]
    assert message.startswith(f"file {path!r} is outside the folder") and why in message
    assert "not yours" not in r.text


def test_a_file_inside_the_folder_is_served(client: TestClient) -> None:
    r = client.get(f"/{TOKEN}/api/file", params={"path": "inside.txt"})
    assert r.status_code == 200 and r.text == "hello"
    r = client.get(f"/{TOKEN}/api/file", params={"path": "absent.glb"})
    assert r.status_code == 404 and r.json()["error"].startswith("absent.glb: no such file")


@pytest.mark.parametrize("path", ["../out.xml", "/tmp/out.xml", "escape.txt"])
def test_saves_outside_the_folder_are_refused(
    client: TestClient, session: Session, mug_dir: Path, path: str
) -> None:
    before = (mug_dir.parent / "secret.txt").read_text()
    r = client.post(f"/{TOKEN}/api/save", json={"object": _mug_json(session), "path": path})
    assert r.status_code == 403, r.text
    assert "outside the folder" in r.json()["error"]
    assert (mug_dir.parent / "secret.txt").read_text() == before
    assert not (mug_dir.parent / "out.xml").exists()


# ---- the body cap ------------------------------------------------------------------------


def test_an_oversize_body_is_refused(client: TestClient, mug_dir: Path) -> None:
    before = (mug_dir / "mug.xml").read_bytes()
    big = b'{"object": "' + b"x" * (MAX_BODY_BYTES + 1) + b'"}'
    r = client.post(f"/{TOKEN}/api/save", content=big)
    assert r.status_code == 413
    assert r.text == "request body over 16 MiB refused"

    def chunks() -> Any:  # no Content-Length: the cap counts what arrives
        for _ in range(MAX_BODY_BYTES // 65536 + 2):
            yield b"x" * 65536

    r = client.post(f"/{TOKEN}/api/save", content=chunks())
    assert r.status_code == 413
    assert (mug_dir / "mug.xml").read_bytes() == before


# ---- saving --------------------------------------------------------------------------------


def test_json_round_trips_every_example() -> None:
    for xml in sorted((REPO / "examples").glob("*/*.xml")):
        obj = load_object(xml)
        again = object_from_json(json.loads(json.dumps(object_to_json(obj))))
        assert again == obj, xml.name
        assert to_xml(again) == to_xml(obj)


def test_a_save_writes_the_canonical_xml(
    client: TestClient, session: Session, mug_dir: Path
) -> None:
    data = _mug_json(session)
    data["grasp_regions"][0]["params"][0]["wrist_roll_rad"] = [-1.0, 0.5]
    r = client.post(f"/{TOKEN}/api/save", json={"object": data, "path": "edited.xml"})
    assert r.status_code == 200 and r.json() == {
        "ok": True,
        "path": "edited.xml",
        "problems": [],
        "xml": None,
    }
    written = (mug_dir / "edited.xml").read_bytes()
    expected = load_object(REPO / "examples" / "mug" / "mug.xml")
    region = expected.grasp_regions[0]
    from dataclasses import replace

    expected.grasp_regions[0] = replace(
        region,
        params=(
            replace(
                region.params[0],
                params=replace(region.params[0].params, wrist_roll_rad=(-1.0, 0.5)),
            ),
        ),
    )
    assert written == to_xml(expected)
    assert b'<wristRoll unit="rad" min="-1.0" max="0.5"/>' in written


@pytest.mark.parametrize(
    ("change", "status", "problem"),
    [
        (
            lambda d: d["grasp_regions"][0].update(sections=[1, 40]),
            (23, 41),
            "graspRegion 'Handle': sections 1:40 are out of bounds for tube 0, which has 11 "
            "sections",
        ),
        (
            lambda d: d["grasp_regions"][0]["params"][0].update(wrist_roll_rad=[1, 0]),
            (0, 0),
            "object.grasp_regions[0].params[0]: graspParams 'drink': wristRoll must be a finite "
            "value or a range (lo <= hi), got (1, 0)",
        ),
        (
            lambda d: d["grasp_regions"][0].pop("tube"),
            (0, 0),
            "object.grasp_regions[0]: missing field 'tube' (GraspRegionSpec)",
        ),
        (
            lambda d: d["grasp_regions"][0]["params"][0].update(foo=1),
            (0, 0),
            "object.grasp_regions[0].params[0]: unknown field 'foo'",
        ),
        (
            lambda d: d["grasp_regions"].append(copy.deepcopy(d["grasp_regions"][0])),
            (32, 18),
            "duplicate name 'Handle'",
        ),
    ],
)
def test_an_invalid_object_is_not_written_and_the_problem_has_line_and_column(
    client: TestClient,
    session: Session,
    mug_dir: Path,
    change: Any,
    status: tuple[int, int],
    problem: str,
) -> None:
    before = (mug_dir / "mug.xml").read_bytes()
    data = _mug_json(session)
    change(data)
    r = client.post(f"/{TOKEN}/api/save", json={"object": data})
    assert r.status_code == 422
    body = r.json()
    assert body["ok"] is False
    [p] = body["problems"]
    assert (p["line"], p["column"]) == status
    assert p["message"].startswith(problem), p["message"]
    if status[0]:
        assert 'name="Handle"' in body["xml"].splitlines()[status[0] - 1]
    assert (mug_dir / "mug.xml").read_bytes() == before


def test_a_behaviour_that_does_not_parse_is_not_saved(
    client: TestClient, session: Session, mug_dir: Path
) -> None:
    before = (mug_dir / "mug.xml").read_bytes()
    data = _mug_json(session)
    name = data["behaviours"][0]["name"]
    data["behaviours"][0]["script"] = "local ok = true\nif ok then\n"
    r = client.post(f"/{TOKEN}/api/save", json={"object": data})
    assert r.status_code == 422
    [p] = r.json()["problems"]
    assert p["message"].startswith(
        f"behaviour {name!r}: the Lua script does not parse (script line 3)"
    ), p["message"]
    lines = r.json()["xml"].splitlines()
    assert f'<behaviour name="{name}"' in lines[p["line"] - 3]  # script line 1 is the tag's
    assert (mug_dir / "mug.xml").read_bytes() == before


def test_concurrent_saves_never_leave_a_partial_or_invalid_file(
    session: Session, mug_dir: Path
) -> None:
    base = _mug_json(session)
    bodies = []
    for i in range(6):
        d = copy.deepcopy(base)
        d["description"] = f"version {i} " + "long text " * 2000  # ~20 kB writes
        bodies.append(json.dumps({"object": d, "path": "race.xml"}).encode())
    seen: set[bytes] = set()
    bad: list[str] = []
    stop = threading.Event()

    def reader() -> None:
        target = mug_dir / "race.xml"
        while not stop.is_set():
            try:
                data = target.read_bytes()
            except FileNotFoundError:
                continue
            obj, problems = check_bytes(data, where="race.xml")
            if problems or obj is None:
                bad.append(str(problems[:1]))
            else:
                seen.add(data)

    with running(session) as url:

        def post(body: bytes) -> int:
            req = urllib.request.Request(
                url + "api/save", body, headers={"content-type": "application/json"}
            )
            with urllib.request.urlopen(req) as r:
                return int(r.status)

        t = threading.Thread(target=reader)
        t.start()
        codes: list[int] = []
        workers = [
            threading.Thread(target=lambda b=b: codes.extend(post(b) for _ in range(3)))
            for b in bodies
        ]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        stop.set()
        t.join()
    assert codes == [200] * 18
    assert bad == []
    final = (mug_dir / "race.xml").read_bytes()
    assert final == to_xml(from_xml(final)) and final in seen | {final}
    assert not list(mug_dir.glob(".race.xml.*.tmp"))


# ---- the live preview ------------------------------------------------------------------------


def test_the_preview_grasps_the_mug_handle(client: TestClient, session: Session) -> None:
    region_json = _mug_json(session)["grasp_regions"][0]
    req = {"tube": region_json["tube"], "sections": region_json["sections"],
           "params": region_json["params"][0], "hand": {"preset": "p50-male"}}  # fmt: skip
    r = client.post(f"/{TOKEN}/api/grasp", json=req).json()
    assert r["success"] is True and r["reason"] is None
    hand = client.get(f"/{TOKEN}/api/hand", params=r["hand"]).json()
    import base64

    import numpy as np
    from handhold.hand_mesh import CAPSULE_NAMES

    def arr(key: str, dtype: str, width: int) -> Any:
        return np.frombuffer(base64.b64decode(hand[key]), dtype=dtype).reshape(-1, width)

    bind, joints, weights = (
        arr("vertices", "<f4", 3),
        arr("joints", "<u2", 4),
        arr("weights", "<f4", 4),
    )
    skin = np.transpose(np.array(r["skin_matrices"]).reshape(16, 4, 4), (0, 2, 1))
    # The page's linear blend skinning of the bind pose is the posed hand of the PNGs.
    hb = np.c_[bind, np.ones(len(bind))]
    posed = np.einsum("vi,vijk,vk->vj", weights, skin[joints], hb)[:, :3]
    model, hmesh = session.hand(
        side="right", **{k: r["hand"][k] for k in ("length_m", "breadth_m")}
    )
    region = session.region(0, tuple(region_json["sections"]))
    from handhold.grasp import grasp

    expected = grasp(region, model, session.obj.grasp_regions[0].params[0].params,
                     obstacle=session.obstacle())  # fmt: skip
    assert np.abs(posed - hmesh.pose(expected.posture, expected.wrist_in_object)).max() < 1e-5
    assert len(bind) == hand["n_vertices"] and hand["capsules"] == list(CAPSULE_NAMES)
    states = dict(zip(CAPSULE_NAMES, r["capsule_states"], strict=True))
    touching = {n.split(".")[0] for n, state in states.items() if state == "touching"}
    assert r["touching"] and set(r["touching"]) <= touching
    assert hand["rgb"]["touching"] == "#4cb04f"


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"tube": 7}, "no tube 7; the features have tubes 0"),
        ({"sections": [3, 40]}, "sections 3:40 of tube 0: expected START:STOP with 0 <= START"),
        ({"hand": {"preset": "giant"}}, "hand preset 'giant' is unknown; choose one of"),
        ({"side": "middle"}, "side 'middle': expected left or right"),
        ({"params": {"name": "x", "thumb": "up"}}, "params: graspParams 'x': thumb"),
    ],
)
def test_a_bad_preview_request_says_what(
    client: TestClient, session: Session, change: dict[str, Any], message: str
) -> None:
    region = _mug_json(session)["grasp_regions"][0]
    req = {"tube": 0, "sections": region["sections"], "params": region["params"][0]}
    req.update(change)
    r = client.post(f"/{TOKEN}/api/grasp", json=req)
    assert r.status_code == 400
    assert r.json()["error"].startswith(message), r.json()["error"]


# ---- the commands ----------------------------------------------------------------------------


def test_design_refuses_to_start_over_an_existing_object(
    mug_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["design", str(mug_dir / "mug.obj"), "--no-browser"]) == 1
    err = capsys.readouterr().err
    assert f"{mug_dir / 'mug.xml'} exists: open it with `handhold design" in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["design", "nowhere.obj"], "nowhere.obj: no such file"),
        (["view", "nowhere.glb"], "nowhere.glb: no such file"),
        (
            ["design", "README.md"],
            "README.md: handhold design opens a mesh (.obj, .ply, .stl, .off, .glb, .gltf) or "
            "a smart object (.xml)",
        ),
        (
            ["view", "README.md"],
            "README.md: handhold view plays a .glb/.gltf file, a smart object (.xml) or a "
            "folder of GLB files (a run)",
        ),
    ],
)
def test_the_commands_refuse_bad_files(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str], monkeypatch: Any
) -> None:
    monkeypatch.chdir(REPO)
    assert main([*args, "--no-browser"]) == 1
    assert capsys.readouterr().err.strip() == f"handhold: error: {message}"


# ---- re-running Plumber from the page ---------------------------------------------------------


def test_plumber_re_runs_with_new_radii_and_reports_progress(mug_dir: Path) -> None:
    import time

    session = Session.for_design(mug_dir / "mug.xml")
    c = TestClient(create_app(session, token=TOKEN))
    bad = c.post(f"/{TOKEN}/api/analyze", json={"radii_m": [0.01, -1]})
    assert bad.status_code == 400
    assert bad.json()["error"] == "radii must be positive numbers (metres), got [0.01, -1]"
    r = c.post(f"/{TOKEN}/api/analyze", json={"radii_m": [0.012, 0.008]})
    assert r.status_code == 200 and r.json()["state"] == "running"
    states = set()
    deadline = time.monotonic() + 120
    while True:
        job = c.get(f"/{TOKEN}/api/analyze").json()
        states.add(job["state"])
        if job["state"] in ("done", "failed") or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert job["state"] == "done", job
    assert job["total"] > 0 and job["done"] == job["total"]
    new = job["session"]
    assert new["radii_m"] == [0.008, 0.012]
    assert new["object"]["features"]["radii_m"] == [0.008, 0.012]
    assert [t["kind"] for t in new["tubes"]] == ["handle"]


def _tube(i: int, xs: list[float], r: float = 0.01) -> Any:
    from handhold.smartobject import FeatureSection, FeatureTube, TubeEndInfo

    secs = tuple(
        FeatureSection(k, (x, 0.0, 0.0), r, 6 * r, (1.0, 0.0, 0.0)) for k, x in enumerate(xs)
    )
    return FeatureTube(i, "handle", 0.02, 0.9, (TubeEndInfo("body", "body", 0),) * 2, secs)


def test_regions_are_carried_over_by_the_overlap_of_their_sections() -> None:
    from handhold.server.remap import remap_regions
    from handhold.smartobject import Features

    xs = [0.01 * k for k in range(10)]
    old = Features(8, 12, 1.0, (0.02,), (_tube(0, xs), _tube(1, [x + 1 for x in xs])))
    # The new run: tube 0 is far away, the old tube 0 is now tube 2, reversed and with
    # half as many sections; the old tube 1 became shorter (it holds 3 of 5 old centres).
    new = Features(8, 12, 1.0, (0.03,), (
        _tube(0, [5.0, 5.1]),
        _tube(1, [1.0, 1.02, 1.04]),
        _tube(2, xs[::-2]),
    ))  # fmt: skip
    out = remap_regions(old, new, [("A", 0, (3, 8)), ("B", 1, (0, 5)), ("C", 1, (4, 9)),
                                   ("D", 7, (0, 2))])  # fmt: skip
    by = {r.name: r for r in out}
    # A: old centres x = 0.03 .. 0.07 lie on new tube 2 (x = 0.09, 0.07, 0.05, 0.03,
    # 0.01): its sections 1 (x = 0.07) to 3 (x = 0.03).
    assert (by["A"].tube, by["A"].sections, by["A"].overlap) == (2, (1, 4), 1.0)
    # B: x = 1.00 .. 1.04 on tube 1, all of it.
    assert (by["B"].tube, by["B"].sections) == (1, (0, 3))
    # C: x = 1.04 .. 1.08: only 1.04 lies on tube 1 (which ends there).
    assert by["C"].tube is None and by["C"].sections is None
    assert by["C"].message == (
        "region C (tube 1, sections 4:9): no new tube holds at least 50% of its sections "
        "(best 20%); re-attach it or delete it"
    )
    assert by["D"].message == (
        "region D (tube 7, sections 0:2): not on the old tubes, so it cannot be carried over"
    )


def test_a_re_run_is_cancelled_from_the_page(
    mug_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import time

    import handhold.server.session as session_mod

    calls: list[int] = []

    def slow(mesh: Any, *, progress: Any, **kw: Any) -> Any:
        for i in range(400):
            progress(i, 400, f"scale {i + 1}/400")
            calls.append(i)
            time.sleep(0.01)
        raise AssertionError("not cancelled")

    session = Session.for_design(mug_dir / "mug.xml")
    features = session.obj.features if session.obj else None
    c = TestClient(create_app(session, token=TOKEN))
    idle = c.post(f"/{TOKEN}/api/analyze/cancel")
    assert idle.status_code == 409
    assert idle.json()["error"] == "no analysis is running (the last one is idle)"
    monkeypatch.setattr(session_mod, "analyze", slow)
    bad = c.post(f"/{TOKEN}/api/analyze", json={"radii_m": [0.01], "regions": [{"name": "x"}]})
    assert bad.status_code == 400
    assert bad.json()["error"] == (
        "regions[0]: expected {name, tube, sections: [start, stop]}, got {'name': 'x'}"
    )
    assert c.post(f"/{TOKEN}/api/analyze", json={"radii_m": [0.01]}).json()["state"] == "running"
    while not calls:
        time.sleep(0.01)
    r = c.post(f"/{TOKEN}/api/analyze/cancel")
    assert r.status_code == 200 and r.json()["message"] == "cancelling…"
    deadline = time.monotonic() + 10
    while session.job.state == "running" and time.monotonic() < deadline:
        time.sleep(0.01)
    job = c.get(f"/{TOKEN}/api/analyze").json()
    assert job["state"] == "cancelled"
    assert job["message"] == "cancelled: the features are unchanged"
    assert len(calls) < 400 and "session" not in job
    assert session.obj is not None and session.obj.features == features
