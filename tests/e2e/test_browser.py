"""The design tool and viewer in a real headless Chromium (Debian's), driven by Playwright.

Design: open the mug, select the handle, drag along it to make a region, change its roll
range and see the preview update, save, and compare the file with the expected XML made
in Python. Viewer: play the wheel's ``Turn``; open a run GLB and scrub to an event.
One browser serves the whole module (starting Chromium is the slow part)."""

from __future__ import annotations

import math
import shutil
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from handhold.server import Session, running
from handhold.smartobject import GraspParamSet, to_xml
from handhold.smartobject import load as load_object

from .system_tools import system_tool

REPO = Path(__file__).resolve().parents[2]
#: Software WebGL (no GPU on CI): SwiftShader through ANGLE.
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]
#: Longest wait for the page (a cold Chromium on 2 busy cores).
PAGE_TIMEOUT_MS = 30_000


def chromium_path() -> str:
    why = "`make test` installs Debian's chromium (apt-get install)"
    return system_tool("chromium", "chromium-browser", why=why)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture()
def page(browser: Any) -> Iterator[Any]:
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    yield pg
    ctx.close()
    assert errors == []


def _copy(example: str, tmp: Path) -> Path:
    for f in (REPO / "examples" / example).iterdir():
        shutil.copy(f, tmp / f.name)
    return tmp / f"{example}.xml"


def _enter(page: Any, selector: str, text: str) -> None:
    """Type ``text`` into a field and press Enter (the page applies it on change)."""
    page.fill(selector, text)
    page.press(selector, "Enter")


def _ready(page: Any, url: str) -> None:
    page.goto(url)
    page.wait_for_selector("body[data-ready='1']", timeout=PAGE_TIMEOUT_MS)


def test_design_a_region_preview_and_save(page: Any, tmp_path: Path) -> None:
    xml = _copy("mug", tmp_path)
    session = Session.for_design(xml)
    with running(session) as url:
        _ready(page, url)
        page.wait_for_selector("#preview-verdict", timeout=PAGE_TIMEOUT_MS)
        # Select the handle by clicking it on the mesh.
        at = page.evaluate("window.handhold.screenOf(0, 5)")
        page.mouse.click(at["x"], at["y"])
        page.wait_for_function(
            "document.querySelector('#selection').textContent.startsWith('Selected: tube 0')"
        )
        assert "tube 0: handle" in page.text_content("#selection")
        # Drag along its skeleton from section 2 to section 8: sections 2:9.
        a = page.evaluate("window.handhold.screenOf(0, 2)")
        b = page.evaluate("window.handhold.screenOf(0, 8)")
        page.mouse.move(a["x"], a["y"])
        page.mouse.down()
        for k in range(1, 11):
            f = k / 10
            page.mouse.move(a["x"] + (b["x"] - a["x"]) * f, a["y"] + (b["y"] - a["y"]) * f)
        page.mouse.up()
        page.fill("#region-name", "Grip")
        page.click("#add-region")
        page.wait_for_selector("[data-region='Grip']")
        assert page.input_value("#region-sections") == "2:9"
        # Change the roll range: the preview runs again.
        before = int(page.get_attribute("body", "data-previews") or 0)
        page.fill("#p-roll", "-100..-60")
        page.press("#p-roll", "Enter")
        page.wait_for_function(f"Number(document.body.dataset.previews) > {before}")
        page.wait_for_selector("#preview-verdict")
        assert page.input_value("#p-roll") == "-100..-60"
        assert page.text_content("#title").endswith("•")  # unsaved changes
        page.click("#save")
        page.wait_for_selector("#status.ok", timeout=PAGE_TIMEOUT_MS)
        assert page.text_content("#status") == "saved mug.xml"
    expected = load_object(REPO / "examples" / "mug" / "mug.xml")
    expected.add_grasp_region(
        "Grip",
        tube=0,
        sections=(2, 9),
        params=[
            GraspParamSet.of("default", wrist_roll_rad=(math.radians(-100), math.radians(-60)))
        ],
    )
    assert xml.read_bytes() == to_xml(expected)


def test_hand_target_from_the_preview_and_a_property(page: Any, tmp_path: Path) -> None:
    xml = _copy("mug", tmp_path)
    with running(Session.for_design(xml)) as url:
        _ready(page, url)
        page.wait_for_selector("#preview-verdict.ok", timeout=PAGE_TIMEOUT_MS)
        wrist = page.evaluate("window.handhold.lastPreview.wrist_in_object")
        page.fill("#target-name", "Sip")
        page.click("#add-target")
        page.wait_for_selector("[data-placed='handTarget:Sip']")
        page.fill("[data-property='mass']", "0.4")
        page.press("[data-property='mass']", "Enter")
        page.click("#save")
        page.wait_for_selector("#status.ok", timeout=PAGE_TIMEOUT_MS)
    saved = load_object(xml)
    target = saved.hand_target("Sip")
    assert (target.hand, target.region, target.params) == ("right", "Handle", "drink")
    m = np.array(wrist).reshape(4, 4)
    assert np.allclose(target.position, m[:3, 3], atol=1e-6)
    from scipy.spatial.transform import Rotation

    assert np.allclose(Rotation.from_quat(target.rotation).as_matrix(), m[:3, :3], atol=1e-5)
    assert saved.get_property("mass").value == 0.4


def test_a_save_shows_the_problem_with_its_line(page: Any, tmp_path: Path) -> None:
    xml = _copy("mug", tmp_path)
    before = xml.read_bytes()
    with running(Session.for_design(xml)) as url:
        _ready(page, url)
        # Checks the page makes itself, next to the field:
        page.click("#add-set")
        page.fill("#p-name", "drink")
        page.press("#p-name", "Enter")
        assert page.text_content("label:has(#p-name) .error") == "name: drink is taken"
        page.fill("#region-sections", "1:40")
        page.press("#region-sections", "Enter")
        assert page.text_content("#region-sections-error") == (
            "sections: expected START:STOP within 0:11, at least two"
        )
        # A rule of the file, checked by the server on save: the hand target names the
        # region that is deleted here.
        page.click("#delete-region")
        page.click("#save")
        page.wait_for_selector("#status.error")
        assert page.text_content("#status") == "not saved: 1 problem(s)"
        # The problem quotes the mug's own hand target line (make_examples writes its
        # position from the grasp) and points at its region attribute.
        target = next(
            line
            for line in (REPO / "examples" / "mug" / "mug.xml").read_text().splitlines()
            if '<handTarget name="RightHand"' in line
        )
        assert 'region="Handle" params="drink"/>' in target
        assert page.text_content(".problem") == (
            f"line 26, column {target.index('region=') + 1}: handTarget 'RightHand': region "
            f"'Handle' does not exist; the object has no grasp regions{target.strip()}"
        )
        # Undo brings the region back; the save goes through.
        page.click("#undo")
        page.click("#save")
        page.wait_for_selector("#status.ok")
    # What was saved: the mug with the copied parameter set "set1".
    expected = load_object(REPO / "examples" / "mug" / "mug.xml")
    drink = expected.grasp_region("Handle").param_set("drink")
    expected.add_grasp_params("Handle", replace(drink, name="set1"))
    assert xml.read_bytes() == to_xml(expected) != before


def test_viewer_plays_the_wheel_turn(page: Any, tmp_path: Path) -> None:
    xml = _copy("wheel", tmp_path)
    with running(Session.for_view(xml)) as url:
        _ready(page, url)
        assert "Turn" in page.text_content("#clip")
        angle = (
            "(() => { let q; window.handhold.root.traverse(o => { if (o.name === 'wheel') "
            "q = o.quaternion; }); return 2 * Math.acos(Math.min(1, Math.abs(q.w))); })()"
        )
        assert page.evaluate(angle) == 0
        page.click("#play")
        page.wait_for_function("Number(document.body.dataset.time) > 0.3")
        page.click("#play")  # pause
        t = float(page.get_attribute("body", "data-time"))
        obj = load_object(xml)
        turn = obj.animation("Turn")
        expected = abs(turn.motion.angle_rad) * t / turn.duration_s  # type: ignore[union-attr]
        assert page.evaluate(angle) == pytest.approx(expected, abs=0.02)


def _run_glb(path: Path) -> None:
    """A tiny run: a box node 'Anna' walking 1 m along x in 3 s, with events in extras."""
    import pygltflib as g

    box_v = np.array(
        [[x, y, z] for x in (-0.1, 0.1) for y in (0, 0.2) for z in (-0.1, 0.1)], dtype="<f4"
    )
    box_f = np.array(
        [0, 1, 3, 0, 3, 2, 4, 6, 7, 4, 7, 5, 0, 4, 5, 0, 5, 1, 2, 3, 7, 2, 7, 6, 0, 2, 6, 0, 6,
         4, 1, 5, 7, 1, 7, 3], dtype="<u2",
    )  # fmt: skip
    times = np.array([0.0, 3.0], dtype="<f4")
    moves = np.array([[0, 0, 0], [1, 0, 0]], dtype="<f4")
    blob = box_v.tobytes() + box_f.tobytes() + times.tobytes() + moves.tobytes()
    o1 = len(box_v.tobytes())
    o2 = o1 + len(box_f.tobytes())
    o3 = o2 + len(times.tobytes())
    gl = g.GLTF2(
        asset=g.Asset(version="2.0"),
        scene=0,
        scenes=[
            g.Scene(
                name="run",
                nodes=[0],
                extras={
                    "events": [
                        {"name": "WalkReached", "time": 1.5, "actor": "Anna"},
                        {"name": "GraspClosed", "time": 2.25, "actor": "Anna"},
                    ]
                },
            )
        ],
        nodes=[g.Node(name="Anna", mesh=0)],
        meshes=[g.Mesh(primitives=[g.Primitive(attributes=g.Attributes(POSITION=0), indices=1)])],
        buffers=[g.Buffer(byteLength=len(blob))],
        bufferViews=[
            g.BufferView(buffer=0, byteOffset=0, byteLength=o1),
            g.BufferView(buffer=0, byteOffset=o1, byteLength=o2 - o1),
            g.BufferView(buffer=0, byteOffset=o2, byteLength=o3 - o2),
            g.BufferView(buffer=0, byteOffset=o3, byteLength=len(blob) - o3),
        ],
        accessors=[
            g.Accessor(
                bufferView=0,
                componentType=g.FLOAT,
                count=8,
                type="VEC3",
                min=box_v.min(0).tolist(),
                max=box_v.max(0).tolist(),
            ),
            g.Accessor(bufferView=1, componentType=g.UNSIGNED_SHORT, count=36, type="SCALAR"),
            g.Accessor(
                bufferView=2, componentType=g.FLOAT, count=2, type="SCALAR", min=[0.0], max=[3.0]
            ),
            g.Accessor(bufferView=3, componentType=g.FLOAT, count=2, type="VEC3"),
        ],
        animations=[
            g.Animation(
                name="run",
                samplers=[g.AnimationSampler(input=2, output=3)],
                channels=[
                    g.AnimationChannel(
                        sampler=0, target=g.AnimationChannelTarget(node=0, path="translation")
                    )
                ],
            )
        ],
    )
    gl.set_binary_blob(blob)
    gl.save_binary(str(path))


def test_design_page_previews_the_wheel_turn_with_its_hand_targets(
    page: Any, tmp_path: Path
) -> None:
    xml = _copy("wheel", tmp_path)
    with running(Session.for_design(xml)) as url:
        _ready(page, url)
        page.click("[data-animation='Turn']")
        page.wait_for_function("window.handhold.anim !== null")
        where = (
            "(() => { const p = {}; window.handhold.anim.root.traverse(o => { if (o.name === "
            "'handTarget LeftHand' || o.name === 'wheel') { const v = o.getWorldPosition(new "
            "o.position.constructor()); p[o.name] = [v.x, v.y, v.z, o.quaternion.w]; } }); "
            "return [window.handhold.anim.mixer.time, p]; })()"
        )
        page.wait_for_function("window.handhold.anim.mixer.time > 0.5")
        t, p = page.evaluate(where)
        # The hand target turns with the wheel about +z through the wheel's centre.
        obj = load_object(xml)
        turn = obj.animation("Turn")
        angle = turn.motion.angle_rad * (t % turn.duration_s) / turn.duration_s  # type: ignore[union-attr]
        x, y, z = obj.hand_target("LeftHand").position
        c, s_ = math.cos(angle), math.sin(angle)
        # (tolerance: the frame may advance between reading the time and the positions)
        assert p["handTarget LeftHand"][:3] == pytest.approx(
            [c * x - s_ * y, s_ * x + c * y, z], abs=0.03
        )
        page.click("[data-animation='Turn']")  # stop: the design view comes back
        assert page.evaluate("window.handhold.anim") is None


def test_viewer_scrubs_a_run_to_an_event(page: Any, tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    _run_glb(run / "run.glb")
    with running(Session.for_view(run)) as url:
        _ready(page, url)
        markers = page.locator(".marker")
        assert markers.all_text_contents() == ["WalkReached", "GraspClosed"]
        assert page.get_attribute(".marker[data-event='WalkReached']", "style") == "left:50.000%"
        page.click(".marker[data-event='GraspClosed']")
        assert float(page.get_attribute("body", "data-time")) == pytest.approx(2.25, abs=1e-3)
        assert page.text_content("#clock") == "0:02.25 / 0:03.00"
        x = page.evaluate(
            "(() => { let p; window.handhold.root.traverse(o => { if (o.name === 'Anna') "
            "p = o.position.x; }); return p; })()"
        )
        assert x == pytest.approx(0.75, abs=1e-4)
        # The camera follows Anna when asked.
        page.select_option("#follow", label="Anna")
        page.fill("#scrub", "0")
        page.dispatch_event("#scrub", "input")
        assert page.get_attribute("body", "data-time") == "0.000"


# ---- editing nodes, animations and slots ---------------------------------------------------


def _runs(mask: Any) -> list[tuple[int, int]]:
    """Half-open runs of the True entries of a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def test_design_a_node_an_animation_and_a_slot_then_save(page: Any, tmp_path: Path) -> None:
    from handhold.smartobject import Rotate

    xml = _copy("mug", tmp_path)
    session = Session.for_design(xml)
    assert session.analysis is not None
    with running(session) as url:
        _ready(page, url)
        # A moving part made from the handle: it carries the handle's faces.
        page.click("[data-tube='0']")
        page.fill("#node-new-name", "HandlePart")
        page.click("#add-node")
        page.wait_for_selector("[data-node='HandlePart']")
        # Its pivot typed in millimetres, turned 90 degrees about Y.
        _enter(page, "#node-position", "40 25 0")
        _enter(page, "#node-rotation", "0 90 0")
        # A rotate animation of it: 45 degrees about +z in 1.5 s.
        page.select_option("#animation-type", "rotate")
        page.fill("#animation-name", "Swing")
        page.click("#add-animation")
        _enter(page, "#anim-angle", "45")
        _enter(page, "#anim-duration", "1.5")
        # A keyframed one, then deleted again: deletes leave nothing behind.
        page.select_option("#animation-type", "keyframes")
        page.fill("#animation-name", "Lift")
        page.click("#add-animation")
        page.fill("#anim-keys", "0\n0.5 0 20 0\n1 0 40 0 0 0 30")
        page.dispatch_event("#anim-keys", "change")
        keys = page.evaluate("window.handhold.obj.animations[1].motion.keys")
        assert [k["time_s"] for k in keys] == [0, 0.5, 1]
        assert keys[2]["position"] == [0, 0.04, 0]
        page.fill("#anim-keys", "0\n3 0 0 0")
        page.dispatch_event("#anim-keys", "change")
        assert page.text_content("#anim-keys-error") == (
            "keys: the last key (3 s) is after the end (2 s)"
        )
        page.click("#delete-animation")
        assert page.locator("[data-animation='Lift']").count() == 0
        # The hand target rides on the part; a slot uses it.
        page.click("[data-placed='handTarget:RightHand']")
        page.select_option("#placed-node", "HandlePart")
        page.fill("#slot-new-name", "carrier")
        page.click("#add-slot")
        page.check("[data-slot-position='Front']")
        page.check("[data-slot-target='RightHand']")
        _enter(page, "#slot-activities", "carry drink")
        # The preview turns the part, the hand target with it: about the node's z axis,
        # which its rest rotation turned onto object +x, through the pivot.
        page.click("[data-animation='Swing']")
        page.wait_for_function("window.handhold.anim && window.handhold.anim.mixer.time > 0.3")
        t, hand = page.evaluate(
            "(() => { let p; const a = window.handhold.anim; a.root.traverse(o => { if (o.name "
            "=== 'handTarget RightHand') { const v = o.getWorldPosition(new o.position."
            "constructor()); p = [v.x, v.y, v.z]; } }); return [a.mixer.time, p]; })()"
        )
        page.click("[data-animation='Swing']")
        angle = (45 / (180 / math.pi)) * (t % 1.5) / 1.5
        pivot = np.array([0.04, 0.025, 0.0])
        x, y, z = np.array(load_object(xml).hand_target("RightHand").position) - pivot
        c, s_ = math.cos(angle), math.sin(angle)
        assert hand == pytest.approx(
            list(pivot + np.array([x, c * y - s_ * z, s_ * y + c * z])), abs=1e-5
        )
        # A node that is used cannot be deleted: the page says by what (it is still the
        # open node since it was made).
        page.click("#delete-node")
        assert page.text_content("#delete-node-error") == (
            "node HandlePart is used by animation Swing, hand target RightHand: change or "
            "delete those first"
        )
        page.click("#save")
        page.wait_for_selector("#status.ok", timeout=PAGE_TIMEOUT_MS)
        assert page.text_content("#status") == "saved mug.xml"
    expected = load_object(REPO / "examples" / "mug" / "mug.xml")
    deg = 180 / math.pi  # the page's degrees -> radians (units.ts divides by it)
    half = math.sin(math.pi / 4)
    expected.add_node(
        "HandlePart",
        position=(0.04, 0.025, 0.0),
        rotation=(0.0, half, 0.0, math.cos(math.pi / 4)),
        faces=_runs(np.asarray(session.analysis.face_labels) == 0),
    )
    expected.add_animation(
        "Swing", node="HandlePart", duration_s=1.5, motion=Rotate((0.0, 0.0, 1.0), 45 / deg)
    )
    expected.hand_targets[0] = replace(expected.hand_targets[0], node="HandlePart")
    expected.add_slot(
        "carrier", positions=["Front"], hand_targets=["RightHand"], activities=["carry", "drink"]
    )
    saved = load_object(xml)
    got = saved.node("HandlePart")
    assert got.faces == expected.node("HandlePart").faces
    assert np.allclose(got.rotation, expected.node("HandlePart").rotation, atol=1e-15)
    # The quaternion three.js makes from 0 90 0 degrees may differ from Python's in the
    # last bit: compare the rest of the file exactly with the saved rotation.
    expected.nodes[0] = replace(expected.nodes[0], rotation=got.rotation)
    assert xml.read_bytes() == to_xml(expected)


# ---- the transform gizmo and the up axis -----------------------------------------------------


def _drag_gizmo(page: Any, axis: int, origin: Any, pixels: float) -> tuple[Any, Any]:
    """Drag the gizmo's arrow for ``axis`` (0, 1, 2) ``pixels`` along the screen direction
    of that world axis from ``origin`` (the attached object's place); returns where the
    drag started (with the arrow's world point) and the drag vector."""
    start = page.evaluate(f"window.handhold.screenOfPoint({list(origin)})")
    at = page.evaluate(f"window.handhold.gizmoHandle('{'XYZ'[axis]}')")
    step = np.array(origin, dtype=float)
    step[axis] += 0.01
    tip = page.evaluate(f"window.handhold.screenOfPoint({step.tolist()})")
    d = np.array([tip["x"] - start["x"], tip["y"] - start["y"]])
    d = pixels * d / np.linalg.norm(d)
    page.mouse.move(at["x"], at["y"])
    page.mouse.down()
    for k in range(1, 11):
        page.mouse.move(at["x"] + d[0] * k / 10, at["y"] + d[1] * k / 10)
    page.mouse.up()
    page.wait_for_function("document.querySelector('#title').textContent.endsWith('•')")
    return at, d


def _followed(page: Any, at: Any, d: Any, axis: int, moved: float) -> None:
    """The arrow's grabbed point, moved by ``moved`` along ``axis``, is under the
    pointer's end (the gizmo moved the object exactly as far as the mouse went)."""
    p = np.array(at["world"], dtype=float)
    p[axis] += moved
    end = page.evaluate(f"window.handhold.screenOfPoint({p.tolist()})")
    assert [end["x"], end["y"]] == pytest.approx([at["x"] + d[0], at["y"] + d[1]], abs=1.5)


def test_the_gizmo_drags_a_hand_target_along_x(page: Any, tmp_path: Path) -> None:
    xml = _copy("mug", tmp_path)
    before = load_object(xml).hand_target("RightHand")
    with running(Session.for_design(xml)) as url:
        _ready(page, url)
        # (the first preview frames the object and the hand, the target in view)
        page.wait_for_selector("#preview-verdict.ok", timeout=PAGE_TIMEOUT_MS)
        page.click("[data-placed='handTarget:RightHand']")
        page.click("#gizmo-move")
        at, d = _drag_gizmo(page, 0, before.position, 60)
        page.click("#save")
        page.wait_for_selector("#status.ok", timeout=PAGE_TIMEOUT_MS)
        after = load_object(xml).hand_target("RightHand")
        # Only x moved (exactly), the rotation is kept, and the target followed the mouse.
        assert after.position[1:] == before.position[1:]
        assert after.rotation == pytest.approx(before.rotation, abs=1e-12)
        dx = after.position[0] - before.position[0]
        assert dx > 0.005
        _followed(page, at, d, 0, dx)


def test_the_gizmo_moves_a_node_pivot_relative_to_its_parent(page: Any, tmp_path: Path) -> None:
    xml = _copy("wheel", tmp_path)
    with running(Session.for_design(xml)) as url:
        _ready(page, url)
        # Lift the parent 'mount' by 100 mm first, so the child's saved pivot is relative.
        page.click("[data-node='mount']")
        _enter(page, "#node-position", "0 100 0")
        page.click("[data-node='wheel']")
        page.click("#gizmo-move")
        at, d = _drag_gizmo(page, 1, [0.0, 0.1, 0.0], 50)
        page.click("#save")
        page.wait_for_selector("#status.ok", timeout=PAGE_TIMEOUT_MS)
        saved = load_object(xml)
        wheel = saved.node("wheel")
        assert saved.node("mount").position == (0.0, 0.1, 0.0)
        # The wheel's pivot went up in object space; the file keeps it relative to mount.
        x, dy, z = wheel.position
        assert (x, z) == pytest.approx((0.0, 0.0), abs=1e-12) and dy > 0.01
        assert wheel.rotation == pytest.approx((0.0, 0.0, 0.0, 1.0), abs=1e-12)
        assert (
            wheel.faces
            == load_object(REPO / "examples" / "wheel" / "wheel.xml").node("wheel").faces
        )
        _followed(page, at, d, 1, dy)


def test_a_z_up_mesh_stands_upright(page: Any, tmp_path: Path) -> None:
    import trimesh

    # A bottle 0.3 m tall along the file's +z, 0.06 m across.
    tall = trimesh.creation.cylinder(radius=0.03, height=0.3, sections=32)
    tall.apply_translation([0, 0, 0.15])
    tall.export(tmp_path / "bottle.obj")
    session = Session.for_design(tmp_path / "bottle.obj", up="+Z")
    with running(session) as url:
        _ready(page, url)
        size = page.evaluate(
            "(() => { const b = window.handhold.mesh.geometry.boundingBox; "
            "return [b.max.x - b.min.x, b.max.y - b.min.y, b.max.z - b.min.z]; })()"
        )
        assert size == pytest.approx([0.06, 0.3, 0.06], abs=1e-3)
        assert page.evaluate("window.handhold.stage.camera.up.toArray()") == [0, 1, 0]
        # On screen: the bottle's pixels are a tall shape (background black, grid off).
        page.evaluate(
            "(() => { const s = window.handhold.stage; s.grid.visible = false; "
            "s.scene.background.set(0x000000); s.requestRender(); })()"
        )
        page.wait_for_timeout(300)
        png = page.locator("#view").screenshot()
    from io import BytesIO

    import matplotlib.image as mpimg

    img = mpimg.imread(BytesIO(png), format="png")[..., :3]
    ys, xs = np.nonzero(img.max(axis=2) > 0.15)
    height, width = ys.max() - ys.min(), xs.max() - xs.min()
    assert height > 2.5 * width, (height, width)
    saved = session.obj
    assert saved is not None and saved.geometry.up == "+Z"


# ---- re-running Plumber: regions carried over, cancel ------------------------------------


def test_a_re_run_carries_regions_over_and_flags_the_lost_one(page: Any, tmp_path: Path) -> None:
    from handhold.smartobject import Features

    xml = _copy("mug", tmp_path)
    obj = load_object(xml)
    # A second tube 1 m away that Plumber will not find again, with a region on it.
    handle = obj.features.tube(0)
    ghost = replace(
        handle,
        id=1,
        sections=tuple(
            replace(s, centre=(s.centre[0] + 1.0, *s.centre[1:])) for s in handle.sections
        ),
    )
    obj.features = replace(obj.features, tubes=(handle, ghost))
    obj.add_grasp_region("Ghost", tube=1, sections=(0, 3), params=[GraspParamSet("default")])
    xml.write_bytes(to_xml(obj))
    session = Session.for_design(xml)
    radii = (0.006, 0.009, 0.012)
    with running(session) as url:
        _ready(page, url)
        page.fill("#radii", "6, 9, 12")
        page.click("#rerun")
        page.wait_for_selector("#unmatched", timeout=120_000)
        assert page.text_content("[data-unmatched='Ghost']") == (
            "region Ghost (tube 1, sections 0:3): no new tube holds at least 50% of its "
            "sections (best 0%); re-attach it or delete it"
        )
        remapped = page.text_content("#remapped")
        assert remapped.startswith("region Handle (tube 0, sections 1:10) -> tube 0, sections")
        # Kept, not dropped: the save is refused until the designer decides.
        page.click("#save")
        assert page.text_content("#status") == (
            "not saved: region(s) Ghost no longer match a tube after the re-run; re-attach or "
            "delete them"
        )
        page.click("[data-region='Ghost']")
        page.click("#delete-region")
        page.click("#save")
        page.wait_for_selector("#status.ok", timeout=PAGE_TIMEOUT_MS)
        new_handle = page.evaluate(
            "window.handhold.obj.grasp_regions.find(r => r.name === 'Handle')"
        )
    from handhold.shape import analyze

    new = Features.from_analysis(analyze(obj.load_mesh(), radii=radii, allow_defects=True))
    expected = load_object(REPO / "examples" / "mug" / "mug.xml")
    expected.features = new
    a, b = new_handle["sections"]
    expected.grasp_regions[0] = replace(
        expected.grasp_regions[0], tube=new_handle["tube"], sections=(a, b)
    )
    assert xml.read_bytes() == to_xml(expected)
    # The carried-over range is the same stretch of the handle: its ends are near the old ones.
    old_c = [handle.sections[i].centre for i in (1, 9)]
    new_t = new.tube(new_handle["tube"])
    new_c = [new_t.sections[i].centre for i in (a, b - 1)]
    gap = min(
        np.linalg.norm(np.subtract(old_c, new_c), axis=1).max(),
        np.linalg.norm(np.subtract(old_c, new_c[::-1]), axis=1).max(),
    )
    assert gap < 2 * max(s.radius_m for s in handle.sections)


def test_cancel_stops_a_running_re_run(
    page: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import threading

    import handhold.server.session as session_mod

    gate = threading.Event()

    def slow_analyze(mesh: Any, *, progress: Any, **kw: Any) -> Any:
        for i in range(1000):  # a run that only ends by being cancelled
            progress(i, 1000, f"scale {i + 1}/1000")
            gate.wait(0.05)
        raise AssertionError("not cancelled")

    xml = _copy("mug", tmp_path)
    before = xml.read_bytes()
    session = Session.for_design(xml)
    features = session.obj.features if session.obj else None
    monkeypatch.setattr(session_mod, "analyze", slow_analyze)
    with running(session) as url:
        _ready(page, url)
        page.click("#rerun")
        page.wait_for_function("document.querySelector('#cancel-rerun').disabled === false")
        page.wait_for_function("document.querySelector('#status').textContent.includes('scale')")
        page.click("#cancel-rerun")
        page.wait_for_selector("#status.ok", timeout=PAGE_TIMEOUT_MS)
        assert page.text_content("#status") == "Plumber cancelled: the tubes are unchanged"
        assert session.job.state == "cancelled"
        assert page.get_attribute("#rerun", "disabled") is None
    assert session.obj is not None and session.obj.features == features
    assert xml.read_bytes() == before


def test_viewer_plays_a_run_with_a_skinned_human(page: Any, tmp_path: Path) -> None:
    # A real run (a human walking) exported by export_run: three.js loads the skinned
    # body, and scrubbing moves its bones and its skinned vertices.
    from handhold.export.gltf import export_run
    from handhold.human import Human
    from handhold.sim import Simulation

    sim = Simulation()
    ann = sim.add_human("ann", Human.preset("p50-female"))
    ann.walk_to((0.0, 0.0, 1.5))
    sim.run(1.5)
    run = tmp_path / "run"
    run.mkdir()
    export_run(sim, run / "walk.glb", name="walk", every=3)
    probe = (
        "(() => { let skin = null; const bones = {}; window.handhold.root.traverse(o => {"
        # (three.js drops the '.' of node names: 'ann.skin' is 'annskin')
        " if (o.isSkinnedMesh && o.name === 'annskin') skin = o;"
        " if (o.isBone || o.name === 'leftLowerLeg' || o.name === 'rightHand') {"
        " const v = o.getWorldPosition(new o.position.constructor());"
        " bones[o.name] = [v.x, v.y, v.z]; } });"
        " if (skin === null) return null; skin.updateMatrixWorld(true);"
        " const n = skin.geometry.attributes.position.count; let lowest = [0, 1e9, 0];"
        " const v = new skin.position.constructor();"
        " for (let i = 0; i < n; i += 7) { skin.getVertexPosition(i, v);"
        " v.applyMatrix4(skin.matrixWorld);"
        " if (v.y < lowest[1]) lowest = [v.x, v.y, v.z]; }"
        " return {bones: skin.skeleton.bones.length, names: skin.skeleton.bones.map(b => b.name),"
        " knee: bones['leftLowerLeg'], hand: bones['rightHand'], lowest: lowest}; })()"
    )
    with running(Session.for_view(run)) as url:
        _ready(page, url)
        seen = []
        for t in ("0", "1.4"):
            page.fill("#scrub", t)
            page.dispatch_event("#scrub", "input")
            page.wait_for_function(f"Math.abs(Number(document.body.dataset.time) - {t}) < 0.05")
            seen.append(page.evaluate(probe))
        a, b = seen
        assert a is not None, "no skinned mesh 'ann.skin' (annskin) in the loaded run"
        assert a["bones"] >= 50 and {"hips", "leftUpperArm", "leftIndexProximal"} <= set(a["names"])
        # She walked forward (+z) about a metre in 1.4 s: the bones and the skin went along.
        assert b["knee"][2] - a["knee"][2] > 0.5
        assert b["hand"][2] - a["hand"][2] > 0.5
        assert b["lowest"][2] - a["lowest"][2] > 0.4
