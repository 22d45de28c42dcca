"""What one launch of ``handhold design`` or ``handhold view`` works on, and its rules.

A :class:`Session` knows its folder (the folder of the object or file it was opened on;
nothing outside it is read or written), the smart object being edited, the mesh in
object space with Plumber's analysis (face labels, colours, sections for the page), and
caches the live grasp preview needs (the object field, the hand meshes). Every path the
page names goes through :meth:`Session.inside`, which refuses absolute paths, ``..`` and
symbolic links that leave the folder.

Decisions where the issue is silent:

* ``handhold design MESH`` edits ``MESH`` with its suffix replaced by ``.xml`` (or
  ``--output``); an existing file there is refused at launch (open that file instead),
  so a launch never overwrites what a designer saved before.
* For a smart object, the face colours come from running Plumber at launch with the
  radii the file records (deterministic, so the tube ids agree with the file's
  features); the file's features stay the source of the grasp data.
* Saves are serialised by one lock and written atomically after the XML passed the
  schema and the semantic checks, so concurrent saves leave one whole valid file.
* A Plumber re-run carries the grasp regions over to the new tubes (the rule is in
  :mod:`handhold.server.remap`). Cancelling it is cooperative: the run stops at its next
  progress report (between two radii; a radius in the Rust core is not interrupted) and
  the features stay as they were; a result that arrives after the cancel is dropped.
"""

from __future__ import annotations

import base64
import math
import os
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt
from lxml import etree

from handhold._io import OutsideFolderError, atomic_write_bytes, resolve_inside
from handhold.grasp import GraspRegion, GraspResult, grasp
from handhold.hand import PRESETS, HandModel
from handhold.hand_mesh import HandMesh
from handhold.mesh import Mesh
from handhold.server.convert import (
    object_from_json,
    object_to_json,
    param_set_from_json,
    param_set_to_json,
)
from handhold.server.remap import RegionRemap, remap_regions
from handhold.shape import ShapeAnalysis, analyze
from handhold.shape_views import face_colours
from handhold.smartobject import GraspParamSet, Problem, SmartObject, xmlio
from handhold.smartobject import load as load_object
from handhold.smartobject.errors import SmartObjectError

__all__ = [
    "GLB_SUFFIXES",
    "HAND_MESH_CACHE",
    "MESH_SUFFIXES",
    "AnalysisCancelledError",
    "AnalysisJob",
    "SaveResult",
    "Session",
]

#: Files the viewer plays.
GLB_SUFFIXES: Final = (".glb", ".gltf")
#: Files ``handhold design`` takes as a mesh (anything else must be a smart object .xml).
MESH_SUFFIXES: Final = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
#: Hand meshes kept for the preview (one per hand size and side; building one takes ~0.1 s).
HAND_MESH_CACHE: Final = 8

Mode = Literal["design", "view"]


def _b64(array: npt.ArrayLike, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def _hex(rgb: npt.ArrayLike) -> str:
    r, g, b = (round(float(c) * 255) for c in np.asarray(rgb).reshape(3))
    return f"#{r:02x}{g:02x}{b:02x}"


@dataclass
class SaveResult:
    """What a save did: ``ok`` with the file written, or the problems (nothing written)."""

    ok: bool
    path: str
    problems: list[Problem] = field(default_factory=list)
    xml: str | None = None


@dataclass
class AnalysisJob:
    """A re-run of Plumber from the page: its progress and outcome."""

    state: Literal["idle", "running", "done", "failed", "cancelled"] = "idle"
    done: int = 0
    total: int = 0
    message: str = ""
    error: str | None = None
    #: Where each grasp region went on the new tubes (see :mod:`handhold.server.remap`).
    remap: list[RegionRemap] = field(default_factory=list)
    #: Set by :meth:`Session.cancel_analysis`; the run stops at its next progress report.
    cancel: threading.Event = field(default_factory=threading.Event, repr=False)


class AnalysisCancelledError(Exception):
    """Raised inside a re-run's progress callback once the page asked to cancel it."""


class Session:
    """The state of one launch (see the module docstring).

    Parameters
    ----------
    mode : {'design', 'view'}
    root : path
        The folder everything is confined to.
    target : path
        Design: the smart object file to save (may not exist yet). View: the file or
        folder opened.
    obj : SmartObject or None
        The object being edited (design) or shown (view of an .xml).
    mesh : Mesh or None
        In object space (metres, +Y up).
    analysis : ShapeAnalysis or None
        Plumber on ``mesh`` (face labels and section loops for the page).
    """

    def __init__(
        self,
        *,
        mode: Mode,
        root: Path,
        target: Path,
        obj: SmartObject | None = None,
        mesh: Mesh | None = None,
        analysis: ShapeAnalysis | None = None,
    ) -> None:
        self.mode: Mode = mode
        self.root = Path(os.path.realpath(root))
        self.target = target
        self.obj = obj
        self.mesh = mesh
        self.analysis = analysis
        self.job = AnalysisJob()
        self._save_lock = threading.Lock()
        self._state_lock = threading.Lock()
        self._obstacle: Any = None
        self._hands: OrderedDict[tuple[float, float, str], tuple[HandModel, HandMesh]] = (
            OrderedDict()
        )

    # ---- opening --------------------------------------------------------------------

    @classmethod
    def for_design(
        cls,
        path: str | os.PathLike[str],
        *,
        output: str | os.PathLike[str] | None = None,
        unit: str | None = None,
        up: str | None = None,
    ) -> Session:
        """Open a mesh (analysed now, read with ``unit`` and ``up``) or a smart object
        for editing.

        Raises
        ------
        FileNotFoundError, FileExistsError, ValueError, SmartObjectError, MeshError
            With a message naming the file and what to do.
        """
        from handhold.mesh import load_mesh

        src = Path(path)
        if not src.exists():
            raise FileNotFoundError(f"{src}: no such file")
        if src.suffix.lower() == ".xml":
            obj = load_object(src)
            mesh = obj.load_mesh()
            radii = list(obj.features.radii_m) or None
            analysis = analyze(mesh, radii=radii, allow_defects=True)
            target = Path(output) if output is not None else src
        elif src.suffix.lower() in MESH_SUFFIXES:
            target = Path(output) if output is not None else src.with_suffix(".xml")
            if target.exists():
                raise FileExistsError(
                    f"{target} exists: open it with `handhold design {target}`, or pass "
                    f"--output NEW.xml to start a new smart object for {src.name}"
                )
            mesh = load_mesh(src, unit=unit, up=up or "+Y")
            analysis = analyze(mesh, allow_defects=True)
            rel = os.path.relpath(src.resolve(), target.resolve().parent)
            obj = SmartObject.from_analysis(
                analysis,
                name=_object_name(src),
                mesh=Path(rel).as_posix(),
                unit=unit or "m",  # type: ignore[arg-type]
                up=up or "+Y",  # type: ignore[arg-type]
            )
        else:
            raise ValueError(
                f"{src}: handhold design opens a mesh ({', '.join(MESH_SUFFIXES)}) or a smart "
                "object (.xml)"
            )
        root = target.parent if str(target.parent) else Path(".")
        session = cls(mode="design", root=root, target=target, obj=obj, mesh=mesh,
                      analysis=analysis)  # fmt: skip
        # The output must be inside the folder too (it is its own folder's file).
        session.inside(target.name, what="output")
        return session

    @classmethod
    def for_view(cls, path: str | os.PathLike[str]) -> Session:
        """Open a GLB/glTF, a smart object (its animations) or a run folder (its GLBs).

        Raises
        ------
        FileNotFoundError, ValueError, SmartObjectError
        """
        src = Path(path)
        if src.is_dir():
            if not any(p.suffix.lower() in GLB_SUFFIXES for p in src.iterdir()):
                raise ValueError(f"{src}: no .glb or .gltf file in this folder to play")
            return cls(mode="view", root=src, target=src)
        if not src.exists():
            raise FileNotFoundError(f"{src}: no such file")
        root = src.parent if str(src.parent) else Path(".")
        if src.suffix.lower() in GLB_SUFFIXES:
            return cls(mode="view", root=root, target=src)
        if src.suffix.lower() == ".xml":
            obj = load_object(src)
            return cls(mode="view", root=root, target=src, obj=obj, mesh=obj.load_mesh())
        raise ValueError(
            f"{src}: handhold view plays a .glb/.gltf file, a smart object (.xml) or a folder "
            "of GLB files (a run)"
        )

    # ---- the folder rule ------------------------------------------------------------

    def inside(self, relative: str, *, what: str = "path") -> Path:
        """``root / relative``, refused when it leaves the folder.

        Raises
        ------
        OutsideFolderError
        """
        if "\x00" in relative or relative.strip() == "":
            raise OutsideFolderError(f"{what} {relative!r} is not a file name")
        return resolve_inside(self.root, relative, what=what)

    def files(self) -> list[str]:
        """The GLB/glTF files of the folder (relative, sorted), for the viewer's list."""
        out = []
        for p in sorted(self.root.iterdir()):
            if p.suffix.lower() in GLB_SUFFIXES and p.is_file():
                try:
                    self.inside(p.name)
                except OutsideFolderError:
                    continue
                out.append(p.name)
        return out

    # ---- what the page shows ----------------------------------------------------------

    def mesh_bytes(self) -> bytes:
        """The mesh for the page: little-endian ``uint32 n_vertices, uint32 n_faces``, then
        ``float32 positions (n, 3)``, ``uint32 indices (m, 3)``, ``int32 part (m,)`` (a
        tube id, or ``-1`` for a body), ``uint8 rgb (m, 3)`` (the PNG palette)."""
        if self.mesh is None:
            raise LookupError("this session has no mesh")
        v = np.asarray(self.mesh.vertices, dtype="<f4")
        f = np.asarray(self.mesh.faces, dtype="<u4")
        if self.analysis is not None and self.analysis.n_faces == len(f):
            n_tubes = len(self.analysis.tubes)
            labels = np.asarray(self.analysis.face_labels)
            part = np.where(labels < n_tubes, labels, -1).astype("<i4")
            rgb = np.clip(np.round(face_colours(self.analysis) * 255), 0, 255).astype(np.uint8)
        else:
            part = np.full(len(f), -1, dtype="<i4")
            rgb = np.full((len(f), 3), 204, dtype=np.uint8)
        head = np.array([len(v), len(f)], dtype="<u4")
        return b"".join(x.tobytes() for x in (head, v, f, part, rgb))

    def tubes_json(self) -> list[dict[str, Any]]:
        """Each tube of the analysis: id, kind, colour, radius, length, sections (with
        their loops), ends, for the legend, the hover and the section picking."""
        from handhold.render import part_palette

        if self.analysis is None:
            return []
        palette = part_palette(max(len(self.analysis.tubes), 1))
        out = []
        for t in self.analysis.tubes:
            out.append(
                {
                    "id": t.id,
                    "kind": t.kind,
                    "colour": _hex(palette[t.id]),
                    "average_radius_m": float(t.average_radius_m),
                    "length_m": float(t.length_m),
                    "scale_radius_m": float(t.scale_radius_m),
                    "ends": [
                        {"stop": e.stop, "touches": e.touches, "touches_id": int(e.touches_id)}
                        for e in t.ends
                    ],
                    "sections": [
                        {
                            "index": s.index,
                            "centre": [float(x) for x in s.centre],
                            "radius_m": float(s.radius_m),
                            "points": [float(x) for x in np.asarray(s.points).reshape(-1)],
                        }
                        for s in t.sections
                    ],
                }
            )
        return out

    def session_json(self) -> dict[str, Any]:
        """Everything the page needs to start (the mesh comes from ``api/mesh``)."""
        from handhold.render import BODY_RGB

        rel = os.path.relpath(self.target, self.root) if self.target != self.root else "."
        return {
            "mode": self.mode,
            "target": Path(rel).as_posix(),
            "object": object_to_json(self.obj) if self.obj is not None else None,
            "has_mesh": self.mesh is not None,
            "tubes": self.tubes_json(),
            "body_colour": _hex(BODY_RGB),
            "radii_m": list(self.analysis.radii_m) if self.analysis is not None else [],
            "hand_presets": {k: [v[0], v[1]] for k, v in PRESETS.items()},
            # A new region's first set: GraspParams' defaults, as Python makes them.
            "default_param_set": param_set_to_json(GraspParamSet("default")),
            "files": self.files() if self.mode == "view" else [],
        }

    # ---- saving ---------------------------------------------------------------------

    def save(self, data: Any, relative: str | None = None) -> SaveResult:
        """Build the object the page sent, check it as the file it would become, and
        write it atomically; nothing is written when anything is wrong.

        Raises
        ------
        OutsideFolderError
            If ``relative`` leaves the folder.
        """
        from handhold.server.convert import JsonFieldError

        name = relative if relative is not None else self.target.name
        dest = self.inside(name, what="save path")
        if dest.suffix.lower() != ".xml":
            return SaveResult(False, name, [Problem(f"{name}: a smart object is saved as .xml")])
        try:
            obj = object_from_json(data)
        except JsonFieldError as exc:
            return SaveResult(False, name, [Problem(str(exc))])
        # The document exactly as the canonical writer lays it out, checked as a file so
        # every problem has its line and column in what would have been written.
        draft: bytes = b'<?xml version="1.0" encoding="UTF-8"?>\n' + etree.tostring(
            xmlio._Builder.write(obj), encoding="UTF-8", pretty_print=True
        )
        _, problems = xmlio.check_bytes(draft, where=name, scripts=True)
        if problems:
            return SaveResult(False, name, problems, draft.decode("utf-8"))
        try:
            xml = xmlio.to_xml(obj)
        except SmartObjectError as exc:
            return SaveResult(False, name, list(exc.problems))
        with self._save_lock:
            atomic_write_bytes(dest, xml)
            obj.source = dest
            self.obj = obj
        return SaveResult(True, name)

    # ---- the live grasp preview -------------------------------------------------------

    def hand(self, *, length_m: float, breadth_m: float, side: str) -> tuple[HandModel, HandMesh]:
        """The hand model and its skinned mesh for a size (cached)."""
        key = (round(length_m, 5), round(breadth_m, 5), side)
        with self._state_lock:
            hit = self._hands.get(key)
            if hit is not None:
                self._hands.move_to_end(key)
                return hit
        model = HandModel.from_anthropometry(
            hand_length_m=length_m,
            hand_breadth_m=breadth_m,
            side=side,
        )
        pair = (model, HandMesh.from_model(model))
        with self._state_lock:
            self._hands[key] = pair
            while len(self._hands) > HAND_MESH_CACHE:
                self._hands.popitem(last=False)
        return pair

    def obstacle(self) -> Any:
        """The whole object's field (built once, on first use)."""
        from handhold.field import ObjectSdf

        if self._obstacle is None and self.mesh is not None:
            field_ = ObjectSdf.from_mesh(self.mesh.vertices, self.mesh.faces)
            with self._state_lock:
                self._obstacle = field_
        return self._obstacle

    def region(self, tube_id: int, sections: tuple[int, int]) -> GraspRegion:
        """The capsules of sections ``start:stop`` of a tube of the object's features.

        Raises
        ------
        ValueError
            For a tube that does not exist or a range out of bounds.
        """
        if self.obj is None:
            raise ValueError("no smart object is open")
        try:
            tube = self.obj.features.tube(tube_id)
        except KeyError as exc:
            raise ValueError(str(exc.args[0])) from None
        a, b = sections
        if not 0 <= a < b <= len(tube.sections) or b - a < 2:
            raise ValueError(
                f"sections {a}:{b} of tube {tube_id}: expected START:STOP with "
                f"0 <= START, STOP <= {len(tube.sections)} and at least two sections"
            )
        secs = tube.sections[a:b]
        chain = GraspRegion.from_polyline([s.centre for s in secs], [s.radius_m for s in secs])
        return GraspRegion(chain.segments, chain.radii, tube_id, (a, b))

    def preview(self, request: dict[str, Any]) -> dict[str, Any]:
        """One live grasp: the posed hand's vertices and which phalanges touch, or why
        there is none.

        ``request``: ``tube``, ``sections`` [start, stop], ``params`` (a parameter set as
        JSON), ``hand`` (``{"preset": name}`` or ``{"length_m", "breadth_m"}``), ``side``
        (left or right), ``seed`` (replaces the set's seed), ``whole_object`` (bool,
        default true: the rest of the object stops the fingers).

        Raises
        ------
        ValueError, JsonFieldError
            For a bad request (the message says which field).
        """
        hand_spec = request.get("hand") or {"preset": "p50-male"}
        if "preset" in hand_spec:
            if hand_spec["preset"] not in PRESETS:
                raise ValueError(
                    f"hand preset {hand_spec['preset']!r} is unknown; choose one of "
                    + ", ".join(PRESETS)
                )
            length_m, breadth_m = PRESETS[hand_spec["preset"]]
        else:
            length_m = float(hand_spec.get("length_m", math.nan))
            breadth_m = float(hand_spec.get("breadth_m", math.nan))
        side = request.get("side", "right")
        if side not in ("left", "right"):
            raise ValueError(f"side {side!r}: expected left or right")
        model, hmesh = self.hand(length_m=length_m, breadth_m=breadth_m, side=side)
        params_set = param_set_from_json(request.get("params", {"name": "preview"}))
        params = params_set.params
        if "seed" in request:
            from dataclasses import replace

            params = replace(params, seed=int(request["seed"]))
        sections = request.get("sections", [0, 0])
        region = self.region(int(request.get("tube", -1)), (int(sections[0]), int(sections[1])))
        obstacle = self.obstacle() if request.get("whole_object", True) else None
        result = grasp(region, model, params, obstacle=obstacle)
        return _preview_json(result, model, hmesh)

    def hand_json(self, *, length_m: float, breadth_m: float, side: str) -> dict[str, Any]:
        """The skinned hand for the page, sent once per hand size: bind-pose vertices
        (hand frame), faces, the four bone influences of each vertex, and each vertex's
        colour group (its capsule in :data:`~handhold.hand_mesh.CAPSULE_NAMES`, or -1 for
        the back of the palm and thenar, which stays skin, as in the PNGs)."""
        from handhold.grasp_views import INSIDE_RGB, SKIN_RGB, TOUCH_RGB, _vertex_rgb
        from handhold.hand_mesh import CAPSULE_NAMES

        _, hmesh = self.hand(length_m=length_m, breadth_m=breadth_m, side=side)
        # The PNG's rule for which vertices take their capsule's colour, read off by
        # colouring every capsule "touching" once.
        probe = _AllTouching()
        coloured = np.all(np.isclose(_vertex_rgb(hmesh, probe), TOUCH_RGB), axis=1)  # type: ignore[arg-type]
        group = np.where(coloured, hmesh.vertex_capsule, -1)
        return {
            "vertices": _b64(hmesh.vertices, "<f4"),
            "faces": _b64(hmesh.faces, "<u4"),
            "joints": _b64(hmesh.joints, "<u2"),
            "weights": _b64(hmesh.weights, "<f4"),
            "colour_group": _b64(group, "<i1"),
            "n_vertices": len(hmesh.vertices),
            "capsules": list(CAPSULE_NAMES),
            "rgb": {
                "skin": _hex(SKIN_RGB),
                "touching": _hex(TOUCH_RGB),
                "inside": _hex(INSIDE_RGB),
            },
        }

    # ---- re-running Plumber -----------------------------------------------------------

    def start_analysis(
        self,
        radii_m: list[float],
        regions: list[tuple[str, int, tuple[int, int]]] | None = None,
    ) -> None:
        """Run Plumber again with ``radii_m`` in a thread; :attr:`job` reports progress.
        On success the object's features (and the page's colours) are replaced, and
        ``regions`` (name, tube, sections; default: the object's grasp regions) are
        carried over to the new tubes (:func:`~handhold.server.remap.remap_regions`,
        in ``job.remap``).

        Raises
        ------
        ValueError
            For radii that are not positive numbers, or while a run is going on.
        """
        if self.mesh is None or self.obj is None:
            raise ValueError("no mesh to analyse")
        if self.job.state == "running":
            raise ValueError("an analysis is already running")
        radii = [float(r) for r in radii_m]
        if not radii or not all(math.isfinite(r) and r > 0 for r in radii):
            raise ValueError(f"radii must be positive numbers (metres), got {radii_m!r}")
        if regions is None:
            regions = [(r.name, r.tube, r.sections) for r in self.obj.grasp_regions]
        self.job = AnalysisJob(state="running", message="starting")
        mesh = self.mesh
        job = self.job
        old_features = self.obj.features

        def progress(done: int, total: int, message: str) -> None:
            if job.cancel.is_set():
                raise AnalysisCancelledError
            job.done, job.total, job.message = done, total, message

        def work() -> None:
            from dataclasses import replace

            from handhold.smartobject import Features

            try:
                analysis = analyze(mesh, radii=sorted(radii), allow_defects=True,
                                   progress=progress)  # fmt: skip
                features = Features.from_analysis(analysis)
                remap = remap_regions(old_features, features, regions)
                with self._state_lock:
                    if job.cancel.is_set():
                        raise AnalysisCancelledError
                    self.analysis = analysis
                    if self.obj is not None:
                        self.obj = replace(self.obj, features=features)
                    job.remap = remap
                    job.state = "done"
            except AnalysisCancelledError:
                job.state, job.message = "cancelled", "cancelled: the features are unchanged"
            except Exception as exc:  # reported to the page, which shows it
                job.state, job.error = "failed", str(exc)

        threading.Thread(target=work, daemon=True).start()

    def cancel_analysis(self) -> None:
        """Ask the running re-run to stop (it stops at its next progress report, between
        two radii, and leaves the features as they were).

        Raises
        ------
        ValueError
            When no analysis is running.
        """
        if self.job.state != "running":
            raise ValueError(f"no analysis is running (the last one is {self.job.state})")
        self.job.cancel.set()
        self.job.message = "cancelling…"


def _object_name(path: Path) -> str:
    import re

    name = re.sub(r"[^A-Za-z0-9_]", "_", path.stem) or "Object"
    if not (name[0].isalpha() or name[0] == "_"):
        name = "_" + name
    return name[:1].upper() + name[1:64]


class _AllTouching:
    """Stands in for a GraspResult whose every capsule touches (see :meth:`hand_json`)."""

    def __init__(self) -> None:
        from handhold.hand_mesh import CAPSULE_NAMES

        self.segments = [_Touching(n) for n in CAPSULE_NAMES]


@dataclass(frozen=True)
class _Touching:
    name: str
    state: str = "touching"


def _preview_json(result: GraspResult, model: HandModel, hmesh: HandMesh) -> dict[str, Any]:
    from handhold.hand_mesh import CAPSULE_NAMES

    states = {s.name: s.state for s in result.segments}
    out: dict[str, Any] = {
        "success": bool(result.success),
        "reason": result.reason,
        "grasp_type": result.grasp_type,
        "touching": list(result.touching),
        "region_contacts": list(result.region_contacts),
        "score": None if result.score is None else float(result.score.total),
        "postures_tried": int(result.postures_tried),
        "search_ms": float(result.seconds * 1e3),
        "capsule_states": [states.get(n, "outside") for n in CAPSULE_NAMES],
        "hand": {
            "length_m": model.hand_length_m,
            "breadth_m": model.hand_breadth_m,
            "side": model.side,
        },
    }
    if result.success:
        # The page skins the hand itself (linear blend, as HandMesh.pose): 16 matrices,
        # bind-pose hand frame -> object, each column-major as three.js reads them.
        skin = hmesh.skin_matrices(result.posture, result.wrist_in_object)
        out["skin_matrices"] = np.transpose(skin, (0, 2, 1)).reshape(-1).tolist()
        out["wrist_in_object"] = np.asarray(result.wrist_in_object).reshape(-1).tolist()
    return out
