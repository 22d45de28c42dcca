"""Meshes as they come from elsewhere, through the command line: other units, Z up,
inside out, CAD strips of long triangles, duplicate and degenerate faces.

Each awkward copy is made here from a clean mesh; each gives the clean version's tubes
(radius within 5 %) or a clear one-line error, never a traceback.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from handhold import ShapeAnalysis, smartobject, synthetic
from handhold.cli import main
from handhold.mesh import check_mesh, load_mesh

#: Awkward copies of the mug: file name -> (scale of the file's numbers, Z up?, CLI options).
MUG_COPIES: dict[str, tuple[float, bool, list[str]]] = {
    "mug_mm.obj": (1000.0, False, ["--unit", "mm"]),
    "mug_cm.ply": (100.0, False, ["--unit", "cm"]),
    "mug_in.stl": (1 / 0.0254, False, ["--unit", "in"]),
    "mug_zup.obj": (1.0, True, ["--up", "+Z"]),
    "mug_zup_mm.off": (1000.0, True, ["--unit", "mm", "--up", "+Z"]),
}


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder of awkward meshes, all made from clean ones."""
    d = tmp_path_factory.mktemp("awkward")
    clean = synthetic.save_mug(d / "mug.obj", edge_length=synthetic.edge_length_for_level(0))
    mug = trimesh.load(clean, process=False)
    for name, (scale, z_up, _) in MUG_COPIES.items():
        v = np.asarray(mug.vertices) * scale
        if z_up:
            v = np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)  # +Y up -> +Z up
        trimesh.Trimesh(v, mug.faces, process=False).export(d / name)
    inverted = mug.copy()
    inverted.invert()
    inverted.export(d / "mug_inside_out.ply")
    # CAD style: one strip of 30 cm triangles along the bar.
    trimesh.creation.capsule(height=0.3, radius=0.015).export(d / "capsule.stl")
    trimesh.creation.cylinder(radius=0.015, height=0.3).export(d / "cylinder.stl")
    _door_pull().export(d / "door_pull.stl")
    # The same faces twice: every edge has four faces.
    doubled = trimesh.Trimesh(mug.vertices, np.vstack([mug.faces, mug.faces]), process=False)
    doubled.export(d / "mug_doubled.obj")
    return d


def _door_pull() -> trimesh.Trimesh:
    """A CAD-like door pull: a plate, two posts and a 12 mm bar, unioned (manifold3d);
    388 faces, edges up to 22 cm."""
    plate = trimesh.creation.box((0.04, 0.22, 0.01))
    post = trimesh.creation.cylinder(radius=0.008, height=0.05, sections=24)
    post.apply_translation((0, -0.08, 0.025))
    other = post.copy()
    other.apply_translation((0, 0.16, 0))
    bar = trimesh.creation.cylinder(radius=0.012, height=0.2, sections=32)
    bar.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    bar.apply_translation((0, 0, 0.05))
    return trimesh.boolean.union([plate, post, other, bar], engine="manifold")


def _analyze(folder: Path, name: str, *options: str) -> tuple[int, ShapeAnalysis | None, str]:
    out = folder / (Path(name).stem + f"{'-'.join(options)}.json")
    rc = main(["analyze", str(folder / name), "-o", str(out), "-q", *options])
    return rc, (ShapeAnalysis.load(out) if rc == 0 else None), str(out)


@pytest.fixture(scope="module")
def clean(folder: Path) -> ShapeAnalysis:
    rc, a, _ = _analyze(folder, "mug.obj")
    assert rc == 0 and a is not None
    assert [t.kind for t in a.tubes] == ["handle"]
    return a


def _same_tubes(a: ShapeAnalysis, ref: ShapeAnalysis) -> None:
    assert [t.kind for t in a.tubes] == [t.kind for t in ref.tubes]
    for t, r in zip(a.tubes, ref.tubes, strict=True):
        assert t.average_radius_m == pytest.approx(r.average_radius_m, rel=0.05)
        assert t.length_m == pytest.approx(r.length_m, rel=0.05)


@pytest.mark.parametrize("name", sorted(MUG_COPIES))
def test_other_units_and_up_axes_give_the_clean_tubes(
    folder: Path, clean: ShapeAnalysis, name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    _, z_up, options = MUG_COPIES[name]
    rc, a, out = _analyze(folder, name, *options)
    assert rc == 0 and a is not None
    _same_tubes(a, clean)
    assert a.unit == (options[options.index("--unit") + 1] if "--unit" in options else None)
    assert a.up == ("+Z" if z_up else "+Y")
    # The analysis is in metres, +Y up: its handle sits where the clean one does.
    assert np.allclose(
        a.tubes[0].skeleton.mean(axis=0),
        clean.tubes[0].skeleton.mean(axis=0),
        atol=0.05 * clean.tubes[0].length_m,
    )
    capsys.readouterr()
    # grasp finds the mesh again, in the same unit and up axis, from another folder.
    rc = main(
        ["grasp", out, "--tube", "0", "-o", str(folder / f"{name}.grasp.json"), "--check-mesh"]
    )
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "grasped" in text and "against the mesh: deepest" in text


def test_millimetres_read_as_metres_say_so_before_any_work(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc, a, out = _analyze(folder, "mug_mm.obj")
    err = capsys.readouterr().err
    assert rc == 0 and a is not None
    assert f"note: {folder / 'mug_mm.obj'} is 17" in err
    assert "m across when its numbers are read as metres" in err and "--unit mm" in err
    rc = main(["grasp", out, "--tube", "0", "-o", str(folder / "g.json")])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.startswith("handhold: error: tube 0 has a radius of ")
    assert "no hand can hold a tube that thick" in err
    assert "analyse it again with --unit mm" in err
    assert "Traceback" not in err and not (folder / "g.json").exists()


def test_inside_out_mug_is_checked_and_fixed(
    folder: Path, clean: ShapeAnalysis, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["check", str(folder / "mug_inside_out.ply")]) == 0
    out = capsys.readouterr().out
    assert "warning: 1 of 1 components are inside out (negative volume" in out
    assert main(["check", str(folder / "mug.obj")]) == 0
    assert "inside out" not in capsys.readouterr().out
    rc, a, _ = _analyze(folder, "mug_inside_out.ply")
    assert rc == 0 and a is not None
    _same_tubes(a, clean)  # a handle, not a tunnel
    assert "is inside out (1 of 1 components have negative volume)" in capsys.readouterr().err
    assert any("turned right side out" in n for n in a.notes)


@pytest.mark.parametrize("name", ["capsule.stl", "cylinder.stl"])
def test_cad_strips_give_their_tube(folder: Path, name: str) -> None:
    rc, a, _ = _analyze(folder, name)
    assert rc == 0 and a is not None
    assert len(a.tubes) == 1
    assert a.tubes[0].average_radius_m == pytest.approx(0.015, rel=0.05)
    assert a.tubes[0].length_m > 0.2
    assert any("were split" in n for n in a.notes)
    # Results on the original faces: every one labelled, counts those of the file.
    original = load_mesh(Path(folder) / name)
    assert a.n_faces == len(original.faces) == len(a.face_labels)


def test_cad_door_pull_gives_its_bar(folder: Path) -> None:
    rc, a, _ = _analyze(folder, "door_pull.stl")
    assert rc == 0 and a is not None
    bars = [t for t in a.tubes if abs(t.average_radius_m - 0.012) < 0.05 * 0.012]
    assert len(bars) == 1 and bars[0].kind == "handle" and bars[0].length_m > 0.12


def test_without_refinement_the_capsule_has_no_tube() -> None:
    from handhold.mesh import Mesh
    from handhold.shape import PlumberParams, analyze

    c = trimesh.creation.capsule(height=0.3, radius=0.015)
    assert analyze(Mesh(c.vertices, c.faces), params=PlumberParams(max_edge_factor=0)).tubes == ()


def test_cad_handle_from_new_is_a_valid_smart_object(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    xml = folder / "capsule.xml"
    assert main(["new", str(folder / "capsule.stl"), "-o", str(xml), "-q"]) == 0
    assert main(["validate", str(xml)]) == 0
    assert f"{xml}: valid" in capsys.readouterr().out


def test_new_in_millimetres_and_z_up_matches_the_clean_mug(
    folder: Path, clean: ShapeAnalysis, capsys: pytest.CaptureFixture[str]
) -> None:

    xml = folder / "mug_zup_mm.xml"
    rc = main(
        ["new", str(folder / "mug_zup_mm.off"), "--unit", "mm", "--up", "+Z", "-o", str(xml), "-q"]
    )
    assert rc == 0
    obj = smartobject.load(xml)
    assert (obj.geometry.unit, obj.geometry.up) == ("mm", "+Z")
    tube = obj.features.tubes[0]
    radius = float(np.mean([s.radius_m for s in tube.sections]))
    assert radius == pytest.approx(clean.tubes[0].average_radius_m, rel=0.05)


def test_doubled_faces_are_a_clear_error(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = folder / "mug_doubled.obj"
    assert main(["check", str(path)]) == 1
    assert "non-manifold edges shared by more than two faces" in capsys.readouterr().out
    rc, _, _ = _analyze(folder, "mug_doubled.obj")
    err = capsys.readouterr().err
    assert rc == 1 and err.startswith(f"handhold: error: {path} cannot be analysed: ")
    assert "Traceback" not in err
    rc = main(["new", str(path), "-o", str(folder / "doubled.xml"), "-q"])
    assert rc == 1 and "cannot be analysed" in capsys.readouterr().err


def test_new_on_an_open_mesh_takes_the_option_it_suggests(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mug = trimesh.load(folder / "mug.obj", process=False)
    path = folder / "mug_open.obj"
    trimesh.Trimesh(mug.vertices, mug.faces[3:], process=False).export(path)
    xml = folder / "open.xml"
    assert main(["new", str(path), "-o", str(xml), "-q"]) == 1
    err = capsys.readouterr().err
    assert "the mesh is open" in err and "(CLI: --allow-defects)" in err
    assert main(["new", str(path), "-o", str(xml), "-q", "--allow-defects"]) == 0
    assert xml.exists()


def test_degenerate_faces_are_reported_and_skipped(folder: Path, clean: ShapeAnalysis) -> None:
    from handhold.mesh import Mesh
    from handhold.shape import analyze

    mug = trimesh.load(folder / "mug.obj", process=False)
    v = np.asarray(mug.vertices).copy()
    f = np.asarray(mug.faces)
    # Move a vertex onto the middle of its face's opposite edge: zero area, still closed.
    # (In memory: mesh files round coordinates, and the face would keep a tiny area.)
    a, b, c = f[0]
    v[c] = 0.5 * (v[a] + v[b])
    report = check_mesh(Mesh(v, f))
    assert report.problems() == []
    assert report.warnings() == [
        "1 degenerate faces of zero area (first: face 0); Plumber skips them"
    ]
    _same_tubes(analyze(Mesh(v, f)), clean)


def test_analysis_source_is_relative_to_the_json_file(
    folder: Path, clean: ShapeAnalysis, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sub = folder / "results"
    sub.mkdir(exist_ok=True)
    out = sub / "mug.json"
    monkeypatch.chdir(folder)
    assert main(["analyze", "mug.obj", "-o", str(out.relative_to(folder)), "-q"]) == 0
    data: dict[str, Any] = json.loads(out.read_text())
    assert data["version"] == 2 and data["source"] == "../mug.obj"
    assert data["mesh"]["unit"] is None and data["mesh"]["up"] == "+Y"
    monkeypatch.chdir(tmp_path)  # another folder
    assert Path(ShapeAnalysis.load(out).source or "") == folder / "mug.obj"
    # The mesh is outside the JSON file's folder: grasp opens it only when told to.
    assert main(["grasp", str(out), "--tube", "0", "-o", "g.json"]) == 1
    assert main(["grasp", str(out), "--tube", "0", "-o", "g.json", "--allow-outside"]) == 0


def test_version_1_analyses_are_still_read(folder: Path, clean: ShapeAnalysis) -> None:
    data = clean.to_json()
    data["version"] = 1
    del data["notes"]
    del data["mesh"]["unit"], data["mesh"]["up"]
    old = ShapeAnalysis.from_json(data, where="old.json")
    assert (old.unit, old.up, old.notes) == (None, "+Y", ())
    assert [t.kind for t in old.tubes] == ["handle"]


@pytest.mark.shared_data
def test_the_horse_either_way_out_has_five_protrusions(shared_data: Path, tmp_path: Path) -> None:
    """``horse.ply`` is stored inside out (negative volume): once every tube came out a
    well. Read as it is, or flipped, it has the same five protrusions: four legs and the
    neck (two legs' upper parts, found at larger scales, are one tube with their lower
    parts: :mod:`handhold.tube_joins`; without the joins there were seven tubes), its
    legs whole (the limb split would cut them at the knees, the same either way out)."""
    from handhold.shape import PlumberParams, analyze

    horse = load_mesh(shared_data / "meshes" / "horse.ply")
    assert check_mesh(horse).is_inverted
    flipped = type(horse)(horse.vertices, horse.faces[:, [0, 2, 1]])
    assert not check_mesh(flipped).is_inverted
    kinds = []
    for mesh in (horse, flipped):
        a = analyze(mesh, params=PlumberParams(split_limbs=False))
        kinds.append([t.kind for t in a.tubes])
        assert any("inside out" in n for n in a.notes) == (mesh is horse)
    assert kinds[0] == kinds[1] == ["protrusion"] * 5


def test_a_tube_too_thick_for_the_hand_is_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A 12 cm thick bar with its unit given: refused before any field or search,
    without a unit hint; a 9 cm one is searched."""
    for radius, refused in ((0.06, True), (0.045, False)):
        path = tmp_path / f"bar{radius}.stl"
        trimesh.creation.capsule(height=0.4, radius=radius).export(path)
        out = tmp_path / f"bar{radius}.json"
        args = ["analyze", str(path), "--unit", "m", "--radii", "0.13", "0.16", "-o", str(out)]
        assert main([*args, "-q"]) == 0
        capsys.readouterr()
        rc = main(["grasp", str(out), "--tube", "0", "-o", str(tmp_path / "g.json")])
        err = capsys.readouterr().err
        if refused:
            assert rc == 1
            assert "no hand can hold a tube that thick (this hand is 0.193 m long; at most " in err
            assert "--unit" not in err
        else:
            assert "no hand can hold" not in err
