"""Plumber's front: tubular features of a closed mesh as typed objects, with JSON I/O.

:func:`analyze` runs Plumber (the Rust core, :mod:`handhold._core`) at one or several
sphere radii and returns a :class:`ShapeAnalysis`: the :class:`Tube` s with their
:class:`Section` s, skeletons and average radii, their kind (protrusion, handle, tunnel,
well), the :class:`Cap` s, the :class:`Body` parts, the :class:`ShapeGraph` that links tube
ends to what they meet, and a label for every face. :class:`Analyzer` keeps the mesh's
topology for repeated work (:meth:`Analyzer.bubble`, one scale at a time).

The JSON form (:meth:`ShapeAnalysis.save`, :meth:`ShapeAnalysis.load`) is documented in
``docs/shape-analysis-format.md``; its ``format``/``version`` keys are checked on load.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from handhold import _core
from handhold._io import FileTooLargeError, atomic_write_text, read_capped
from handhold.kinds import (
    CONVEX_KINDS,
    NEIGHBOUR_KINDS,
    STOP_RULES,
    TUBE_KINDS,
    NeighbourKind,
    StopRule,
    TubeKind,
)
from handhold.mesh import (
    UNIT_SCALE_M,
    UP_AXES,
    Mesh,
    MeshError,
    check_mesh,
    component_volumes,
    coordinates_in_range,
)

if TYPE_CHECKING:
    from handhold._core import _Analysis, _Loop

__all__ = [
    "DEFAULT_RELATIVE_RADII",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "MAX_ANALYSIS_BYTES",
    "Analyzer",
    "Body",
    "Bubble",
    "BubbleLoop",
    "Cap",
    "GraphEdge",
    "PlumberParams",
    "Section",
    "ShapeAnalysis",
    "ShapeGraph",
    "Tube",
    "TubeEnd",
    "analyze",
    "bubble",
]

FORMAT_NAME = "handhold.shape-analysis"
FORMAT_VERSION = 2
#: Largest analysis file read: an analysis takes ~13 bytes per mesh face (the demo mug's
#: 11,638 faces make 148 kB), so 256 MiB holds a 20-million-face mesh's; larger is a blob.
MAX_ANALYSIS_BYTES = 256 * 2**20
#: Versions :meth:`ShapeAnalysis.load` reads. Version 1 had no unit, up axis or notes, and
#: its ``source`` was relative to the working directory of the run that wrote it.
READABLE_VERSIONS = (1, 2)

#: Default sphere radii as fractions of the bounding-box diagonal. A tube is found at the
#: first radius above about twice its own radius, so these cover tubes from about 1 % to
#: 6 % of the diagonal in radius: fingers and handles on an object, limbs on a figure.
#: Consecutive radii are within a factor 1.33 of each other: with coarser steps (we tried
#: 0.03, 0.05, 0.08, 0.12) a tube is first seen only at a radius where its neighbours
#: already merge with it (the curled, touching fingers of PSB hand 182), and PSB's
#: 1 - Rand Index over our 36-model subset was 0.184 instead of 0.172.
DEFAULT_RELATIVE_RADII: tuple[float, ...] = (0.03, 0.04, 0.05, 0.065, 0.08, 0.1, 0.12)


@dataclass(frozen=True)
class PlumberParams:
    """Plumber's thresholds. None of them is the paper's (it publishes none); each is ours,
    chosen on the synthetic shapes and the PSB models, with the reason given.

    These defaults are the one source: :meth:`Analyzer.run` and
    :meth:`Analyzer.loop_counts` pass every field the core takes to it, and the Rust
    ``PlumberParams::default()`` (used only by Rust callers and the Rust tests) is asserted
    equal to them by ``tests/unit/test_plumber.py``. The core validates them (the one
    validator: ``PlumberParams::check`` in ``plumber.rs``), here when the object is made
    and again when the core is given them; ``max_edge_factor`` and ``split_bodies`` act
    outside the core and are checked here. A new threshold goes here and into the core's
    struct.

    Raises
    ------
    ValueError
        ``"PlumberParams.growth_factor = 0.5 is out of range: expected >= 1"``: the field,
        its value and its range.

    Attributes
    ----------
    max_loop_factor : float, default 1.3
        A loop can be a tube section only if its length is at most this times ``π R``.
        Two loops appear only when the tube is narrower than the bubble (diameter below
        ``R``), so a section is shorter than ``π R``; the slack covers non-planar and
        elliptic loops.
    seed_loop_ratio : float, default 2.0
        The two loops of a seed vertex may differ in length by at most this factor; a long
        and a short loop mean the ball straddles a tube's end and a body.
    min_seed_cluster : int, default 4
        Seed clusters with fewer vertices are dropped as noise.
    growth_factor : float, default 1.5
        A new section may be at most this times longer than the previous one; a longer
        loop means the sweep reached a body (the paper's "much longer" rule).
    max_steps : int, default 10000
        Sweep steps per direction at most; a guard against cycling on a broken mesh.
    min_length_factor : float, default 0.0
        Tubes whose skeleton is shorter than this times ``R`` are dropped.
    sample_spacing_factor : float, default 0.25
        Seed classification blows bubbles only at sample vertices spaced this times ``R``
        apart, and every other vertex takes its nearest sample's result; 0 blows one at
        every vertex (exact, and slower by ``(R / edge)² · factor²``). A tube's band of
        seeds is about ``R`` wide, so it is still sampled ``1 / factor`` times across.
    end_refinements : int, default 3
        When a sweep stops at a body or a bifurcation, it goes on with smaller spheres
        centred on the last section (radius halving towards the section's radius this many
        times), so the tube reaches its junction instead of ending up to one step ``R``
        short of it. 0 gives the paper's plain sweep. Ours, not the paper's.
    max_section_aspect : float, default 3.5
        A tube is dropped (its faces go back to the bodies) when its sections' loops are,
        at the median, more than this many times as long as they are wide (square root of
        the ratio of the loop points' two largest principal moments): a flat plate swept
        across, like a chair's backrest, is not a tube. On the PSB models real tubes are
        at 1.0-3.1, the backrest at 4.2. 0 keeps every tube. A tube with fewer than two
        sections (no length) is always dropped; its faces (the core's
        ``dropped_faces``: a glasses' bridge) become a body of their own.
    max_edge_factor : float, default 1.0
        Before the sweep, edges longer than this times the smallest radius are split
        (CAD meshes with long thin triangles), and the results are given on the original
        faces; 0 turns it off. Python-only: it acts before the core runs.
    split_bodies : bool, default True
        Split every body where it narrows (neck, waist, the junction of a stubby limb):
        :mod:`handhold.constrictions`. False keeps the paper's bodies (connected
        components of the faces no tube claimed).
    short_tubes : bool, default True
        Make tubes of what the sweep is too coarse for (:mod:`handhold.part_tubes`): each
        step of a stepped shaft a tube of its own radius; through-holes shorter than
        wide (as many as the genus exceeds the handles and tunnels found) tunnels; with
        ``split_bodies``, body parts that are short thick limbs protrusions with sections
        and radii. False leaves them as the sweep and the split give them.
        Python-only: it acts after the core.
    join_tubes : bool, default True
        Join two tubes the sweep broke one feature into (:mod:`handhold.tube_joins`): a
        fuselage swept from nose and tail up to its wings, through the junction; a
        tapering wing's tip tube and the tube a larger scale found for its root. False
        leaves the sweep's tubes as they are. Python-only: it acts after the core,
        before ``short_tubes`` and ``split_bodies``.
    split_limbs : bool, default True
        Cut every long protrusion into segments where it clearly narrows (an arm at the
        elbow and the wrist, a leg at the knee): :func:`handhold.constrictions.
        limb_segments`. Each segment is a protrusion of its own, linked to the next one
        (a ``tube`` end); the tip's segment keeps the cap. False keeps every tube whole.
        Python-only: it acts after the core.
    """

    max_loop_factor: float = 1.3
    seed_loop_ratio: float = 2.0
    min_seed_cluster: int = 4
    growth_factor: float = 1.5
    max_steps: int = 10_000
    min_length_factor: float = 0.0
    sample_spacing_factor: float = 0.25
    end_refinements: int = 3
    max_section_aspect: float = 3.5
    max_edge_factor: float = 1.0
    split_bodies: bool = True
    short_tubes: bool = True
    join_tubes: bool = True
    split_limbs: bool = True

    def __post_init__(self) -> None:
        # The core checks the fields it takes (the one validator, so a bad value reads the
        # same from Python and from Rust); the two that act before it are checked here.
        for name, value in asdict(self).items():
            if name in _CORE_PARAMS:
                _core.check_plumber_param(name, value)
        for name, ok, expected in (
            ("max_edge_factor", self.max_edge_factor >= 0, ">= 0"),
            ("split_bodies", isinstance(self.split_bodies, bool), "True or False"),
            ("short_tubes", isinstance(self.short_tubes, bool), "True or False"),
            ("join_tubes", isinstance(self.join_tubes, bool), "True or False"),
            ("split_limbs", isinstance(self.split_limbs, bool), "True or False"),
        ):
            value = getattr(self, name)
            if not ok or not math.isfinite(value):
                raise ValueError(
                    f"PlumberParams.{name} = {value!r} is out of range: expected {expected}"
                )

    def _core(self) -> dict[str, float]:
        """The fields the core takes, by name (``Analyzer.start``, ``Analyzer.classify``):
        the core builds its struct from them and checks each."""
        return {k: v for k, v in asdict(self).items() if k in _CORE_PARAMS}


#: PlumberParams fields the core takes (the others, ``max_edge_factor`` and
#: ``split_bodies``, act before or after it): the core's own field list.
_CORE_PARAMS = frozenset(_core.plumber_defaults())


@dataclass(frozen=True, eq=False)
class BubbleLoop:
    """One boundary curve of a bubble or one tube section's loop.

    Attributes
    ----------
    points : (k, 3) float64
        Exact edge-sphere crossings, in order.
    faces : (k,) or (k-1,) int64
        The face each segment lies in.
    length : float
    barycentre : (3,) float64
        Length-weighted.
    mean_normal : (3,) float64
        Length-weighted mean of the crossed faces' normals.
    radius : float
        Length-weighted mean distance from the points to the barycentre.
    convexity : float
        > 0 when the surface normals point away from the loop's centre (convex), < 0
        towards it (concave).
    closed : bool
    """

    points: npt.NDArray[np.float64]
    faces: npt.NDArray[np.int64]
    length: float
    barycentre: npt.NDArray[np.float64]
    mean_normal: npt.NDArray[np.float64]
    radius: float
    convexity: float
    closed: bool

    @staticmethod
    def _from_core(d: _Loop) -> BubbleLoop:
        return BubbleLoop(
            points=np.asarray(d["points"], dtype=np.float64).reshape(-1, 3),
            faces=np.asarray(d["faces"], dtype=np.int64),
            length=float(d["length"]),
            barycentre=np.asarray(d["barycentre"], dtype=np.float64),
            mean_normal=np.asarray(d["mean_normal"], dtype=np.float64),
            radius=float(d["radius"]),
            convexity=float(d["convexity"]),
            closed=bool(d["closed"]),
        )


@dataclass(frozen=True, eq=False)
class Bubble:
    """The component of surface ∩ ball that contains the seed, and its loops.

    Attributes
    ----------
    centre : (3,) float64
    radius : float
    vertices : (p,) int64
        The component's vertices.
    faces : (q,) int64
        Faces with at least one vertex in the component, sorted.
    loops : tuple of BubbleLoop
        Longest first.
    """

    centre: npt.NDArray[np.float64]
    radius: float
    vertices: npt.NDArray[np.int64]
    faces: npt.NDArray[np.int64]
    loops: tuple[BubbleLoop, ...]


@dataclass(frozen=True, eq=False)
class Section:
    """A cross-section of a tube.

    Attributes
    ----------
    index : int
        Position along the tube, from end 0.
    centre : (3,) float64
        The loop's barycentre: a node of the skeleton.
    radius_m : float
        Mean distance from the loop to its centre, in metres (the mesh is brought to
        metres when it is loaded, see :func:`~handhold.mesh.load_mesh`).
    perimeter_m : float
        Length of the loop.
    axis : (3,) float64
        Unit tangent of the skeleton at this section, pointing towards end 1.
    points : (k, 3) float64
        The loop.
    is_medial : bool
        True for the medial loop the tube was grown from.
    """

    index: int
    centre: npt.NDArray[np.float64]
    radius_m: float
    perimeter_m: float
    axis: npt.NDArray[np.float64]
    points: npt.NDArray[np.float64]
    is_medial: bool = False


@dataclass(frozen=True)
class TubeEnd:
    """How one end of a tube stopped, and what it touches.

    Attributes
    ----------
    stop : str
        The stop rule that fired: ``cap`` (no loop ahead), ``body`` (much longer loop),
        ``wide`` (loop too long for a section at this scale), ``bifurcation`` (two or more
        loops ahead), ``tube`` (faces of another tube ahead), ``joined`` (the tube closes on
        itself), ``open`` (a mesh boundary, degraded mode), ``stalled`` (no progress).
    touches : str
        ``body``, ``tube``, ``cap``, ``itself`` or ``nothing``.
    touches_id : int
        Id of the body or tube touched, -1 otherwise.
    """

    stop: StopRule
    touches: NeighbourKind
    touches_id: int = -1


@dataclass(frozen=True, eq=False)
class Cap:
    """The tip of a tube: the faces swallowed by its last sphere."""

    tube: int
    end: int
    faces: npt.NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Body:
    """A connected component of the faces no tube claimed."""

    id: int
    faces: npt.NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Tube:
    """A tubular feature.

    Attributes
    ----------
    id : int
    kind : {'protrusion', 'handle', 'tunnel', 'well'}
        Convex (axis inside the solid) with a cap: protrusion; convex with no cap: handle;
        concave with no cap: tunnel; concave with a cap: well.
    scale_index : int
        Index into :attr:`ShapeAnalysis.radii_m` of the scale that found it.
    scale_radius_m : float
        That sphere radius.
    sections : tuple of Section
        From end 0 to end 1.
    ends : (TubeEnd, TubeEnd)
    faces : (p,) int64
        All its faces, caps included, sorted.
    caps : tuple of Cap
    convexity : float
        Mean section convexity: > 0 convex, < 0 concave.
    """

    id: int
    kind: TubeKind
    scale_index: int
    scale_radius_m: float
    sections: tuple[Section, ...]
    ends: tuple[TubeEnd, TubeEnd]
    faces: npt.NDArray[np.int64]
    caps: tuple[Cap, ...]
    convexity: float

    @property
    def skeleton(self) -> npt.NDArray[np.float64]:
        """(k, 3) float64: the section centres, end 0 first."""
        return np.array([s.centre for s in self.sections], dtype=np.float64).reshape(-1, 3)

    @property
    def average_radius_m(self) -> float:
        """Mean of the section radii."""
        return float(np.mean([s.radius_m for s in self.sections]))

    @property
    def length_m(self) -> float:
        """Length of the skeleton polyline."""
        sk = self.skeleton
        return float(np.linalg.norm(np.diff(sk, axis=0), axis=1).sum()) if len(sk) > 1 else 0.0

    @property
    def is_convex(self) -> bool:
        """True for protrusions and handles."""
        return self.kind in CONVEX_KINDS


@dataclass(frozen=True)
class GraphEdge:
    """A link of the shape graph: end ``end`` of tube ``tube`` meets ``kind`` ``target``."""

    tube: int
    end: int
    kind: NeighbourKind
    target: int


@dataclass(frozen=True)
class ShapeGraph:
    """How tubes attach to bodies, to each other and to caps.

    Attributes
    ----------
    n_tubes, n_bodies : int
    edges : tuple of GraphEdge
        One per tube end, sorted by (tube, end).
    body_links : tuple of (int, int)
        Bodies that touch (parts of one body split at a constriction), sorted pairs
        ``(a, b)`` with ``a < b``, sorted.
    """

    n_tubes: int
    n_bodies: int
    edges: tuple[GraphEdge, ...]
    body_links: tuple[tuple[int, int], ...] = ()

    def to_networkx(self) -> Any:
        """The graph as a :class:`networkx.MultiGraph` with nodes ``("tube", i)``,
        ``("body", j)`` and ``("cap", i, end)``."""
        import networkx as nx

        g = nx.MultiGraph()
        g.add_nodes_from(("tube", i) for i in range(self.n_tubes))
        g.add_nodes_from(("body", j) for j in range(self.n_bodies))
        for e in self.edges:
            a = ("tube", e.tube)
            if e.kind in ("body", "tube"):
                g.add_edge(a, (e.kind, e.target), end=e.end)
            elif e.kind == "cap":
                g.add_edge(a, ("cap", e.tube, e.end), end=e.end)
            elif e.kind == "itself":
                g.add_edge(a, a, end=e.end)
        for b0, b1 in self.body_links:
            g.add_edge(("body", b0), ("body", b1), end=-1)
        return g


@dataclass(frozen=True, eq=False)
class ShapeAnalysis:
    """Plumber's result on one mesh.

    Attributes
    ----------
    n_vertices, n_faces : int
    diagonal_m : float
        Bounding-box diagonal of the mesh.
    radii_m : tuple of float
        The sphere radii used, ascending.
    params : PlumberParams
    tubes : tuple of Tube
        Ordered by scale, then by the size of the seed cluster that found them.
    bodies : tuple of Body
    graph : ShapeGraph
    face_labels : (m,) int64
        Tube id for tube faces, ``len(tubes) + body id`` for body faces: one segment id per
        face, as the Princeton Segmentation Benchmark counts them.
    face_part : (m,) uint8
        0 body, 1 tube wall, 2 cap.
    stats : tuple of dict
        Per scale: seed vertices, clusters, dropped clusters, tubes.
    source : str or None
        The mesh file, if known (read from a file: resolved in the file's folder).
    source_in_file : str or None
        ``source`` as the JSON file wrote it, for checking that it stays in the file's
        folder (:func:`handhold._io.resolve_inside`); None when not read from JSON.
    unit : str or None
        The unit the mesh file was read in (None: not given, read as metres). Every
        length here is in metres.
    up : str
        The mesh file's up axis; every point here is +Y up.
    notes : tuple of str
        What the analysis did to the mesh beyond reading it (turned an inside-out mesh
        right side out, split long edges), one sentence each.
    """

    n_vertices: int
    n_faces: int
    diagonal_m: float
    radii_m: tuple[float, ...]
    params: PlumberParams
    tubes: tuple[Tube, ...]
    bodies: tuple[Body, ...]
    graph: ShapeGraph
    face_labels: npt.NDArray[np.int64]
    face_part: npt.NDArray[np.uint8]
    stats: tuple[dict[str, Any], ...] = field(default_factory=tuple)
    source: str | None = None
    unit: str | None = None
    up: str = "+Y"
    notes: tuple[str, ...] = ()
    source_in_file: str | None = None

    def __repr__(self) -> str:
        kinds = ", ".join(t.kind for t in self.tubes)
        src = f", source={self.source!r}" if self.source else ""
        return (
            f"ShapeAnalysis({self.n_vertices} vertices, {self.n_faces} faces, "
            f"{len(self.tubes)} tube{'s' if len(self.tubes) != 1 else ''} [{kinds}], "
            f"{len(self.bodies)} bod{'ies' if len(self.bodies) != 1 else 'y'}{src})"
        )

    @property
    def caps(self) -> tuple[Cap, ...]:
        """All caps, by tube then end."""
        return tuple(c for t in self.tubes for c in t.caps)

    def tubes_of_kind(self, kind: TubeKind) -> list[Tube]:
        """The tubes of one kind, in id order."""
        return [t for t in self.tubes if t.kind == kind]

    def summary_rows(self) -> list[dict[str, Any]]:
        """One row per tube: id, kind, scale, radius, length, sections, ends."""
        return [
            {
                "tube": t.id,
                "kind": t.kind,
                "scale_m": t.scale_radius_m,
                "avg_radius_m": t.average_radius_m,
                "length_m": t.length_m,
                "sections": len(t.sections),
                "ends": " / ".join(_end_text(e) for e in t.ends),
            }
            for t in self.tubes
        ]

    # ---- JSON ---------------------------------------------------------------------
    def to_json(self, *, relative_to: str | os.PathLike[str] | None = None) -> dict[str, Any]:
        """The documented JSON form (see ``docs/shape-analysis-format.md``).

        ``relative_to``: a folder (that of the JSON file) to write ``source`` relative to,
        so the file still finds its mesh when both move together or when it is used from
        another folder.
        """
        source = self.source
        if source is not None and relative_to is not None:
            try:
                source = Path(
                    os.path.relpath(Path(source).resolve(), Path(relative_to).resolve())
                ).as_posix()
            except ValueError:  # another drive: keep it absolute
                source = Path(source).resolve().as_posix()
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "source": source,
            "mesh": {
                "n_vertices": self.n_vertices,
                "n_faces": self.n_faces,
                "diagonal_m": self.diagonal_m,
                "unit": self.unit,
                "up": self.up,
            },
            "notes": list(self.notes),
            "radii_m": list(self.radii_m),
            "params": asdict(self.params),
            "tubes": [
                {
                    "id": t.id,
                    "kind": t.kind,
                    "scale_index": t.scale_index,
                    "scale_radius_m": t.scale_radius_m,
                    "convexity": t.convexity,
                    "ends": [asdict(e) for e in t.ends],
                    "caps": [{"end": c.end, "faces": c.faces.tolist()} for c in t.caps],
                    "sections": [
                        {
                            "centre": s.centre.tolist(),
                            "radius_m": s.radius_m,
                            "perimeter_m": s.perimeter_m,
                            "axis": s.axis.tolist(),
                            "is_medial": s.is_medial,
                            "points": s.points.tolist(),
                        }
                        for s in t.sections
                    ],
                }
                for t in self.tubes
            ],
            "n_bodies": len(self.bodies),
            "graph": [asdict(e) for e in self.graph.edges],
            "body_links": [list(b) for b in self.graph.body_links],
            "face_labels": self.face_labels.tolist(),
            "face_part": self.face_part.tolist(),
            "stats": list(self.stats),
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the JSON form atomically (``source`` relative to its folder) and return
        the path."""
        data = self.to_json(relative_to=Path(path).resolve().parent)
        return atomic_write_text(path, json.dumps(data, separators=(",", ":")))

    @classmethod
    def from_json(
        cls, data: Any, *, where: str = "<json>", base: str | os.PathLike[str] | None = None
    ) -> ShapeAnalysis:
        """Rebuild from :meth:`to_json` output (version 1 or 2), checking every field.

        ``base``: the folder a relative ``source`` is relative to (the JSON file's).

        Raises
        ------
        ValueError
            Naming the file and the JSON path of the first bad field, e.g.
            ``"a.json: tubes[2].sections[0].radius_m: expected a number, got 'x'"``.
        """
        r = _Reader(where)
        r.expect(isinstance(data, dict), "", "expected a JSON object", data)
        fmt = data.get("format")
        r.expect(fmt == FORMAT_NAME, "format", f"expected {FORMAT_NAME!r}", fmt)
        ver = data.get("version")
        r.expect(
            ver in READABLE_VERSIONS and not isinstance(ver, bool),
            "version",
            f"this Handhold reads versions {', '.join(map(str, READABLE_VERSIONS))}",
            ver,
        )
        mesh = r.obj(data, "mesh")
        unit, up, notes = None, "+Y", ()
        if ver >= 2:
            unit = mesh.get("unit")
            r.expect(
                unit is None or (isinstance(unit, str) and unit in UNIT_SCALE_M),
                "mesh.unit",
                f"expected null or one of {', '.join(UNIT_SCALE_M)}",
                unit,
            )
            up = mesh.get("up", "+Y")
            r.expect(
                isinstance(up, str) and up in UP_AXES,
                "mesh.up",
                f"expected one of {', '.join(UP_AXES)}",
                up,
            )
            raw_notes = data.get("notes", [])
            r.expect(
                isinstance(raw_notes, list) and all(isinstance(x, str) for x in raw_notes),
                "notes",
                "expected a list of strings",
                raw_notes,
            )
            notes = tuple(raw_notes)
        source = source_in_file = r.source(data)
        if source is not None and base is not None and not Path(source).is_absolute():
            beside = Path(os.path.normpath(Path(base) / source))
            # Version 1 wrote it relative to the working directory of the run.
            if ver >= 2 or (beside.exists() and not Path(source).exists()):
                source = str(beside)
        n_faces = r.integer(mesh, "n_faces", "mesh.")
        n_vertices = r.integer(mesh, "n_vertices", "mesh.")
        labels = r.int_array(data, "face_labels", n_faces)
        part = r.int_array(data, "face_part", n_faces).astype(np.uint8)
        praw = r.obj(data, "params")
        names = {f.name for f in fields(PlumberParams)}
        try:
            params = PlumberParams(**{k: v for k, v in praw.items() if k in names})
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: params: {exc}") from exc
        tubes: list[Tube] = []
        for ti, t in enumerate(r.items(data, "tubes")):
            p = f"tubes[{ti}]."
            secs = []
            for si, s in enumerate(r.items(t, "sections", p)):
                sp = f"{p}sections[{si}]."
                secs.append(
                    Section(
                        index=si,
                        centre=r.vec(s, "centre", sp),
                        radius_m=r.num(s, "radius_m", sp),
                        perimeter_m=r.num(s, "perimeter_m", sp),
                        axis=r.vec(s, "axis", sp),
                        points=r.points(s, "points", sp),
                        is_medial=r.flag(s, "is_medial", sp),
                    )
                )
            ends = []
            for ei, e in enumerate(r.items(t, "ends", p)):
                ep = f"{p}ends[{ei}]."
                ends.append(
                    TubeEnd(
                        stop=r.choice(e, "stop", STOP_RULES, ep),  # type: ignore[arg-type]
                        touches=r.choice(e, "touches", NEIGHBOUR_KINDS, ep),  # type: ignore[arg-type]
                        touches_id=r.integer(e, "touches_id", ep),
                    )
                )
            r.expect(len(ends) == 2, f"{p}ends", "expected two ends", ends)
            caps = tuple(
                Cap(
                    tube=ti,
                    end=r.integer(c, "end", f"{p}caps[{ci}]."),
                    faces=r.int_array(c, "faces", None, f"{p}caps[{ci}]."),
                )
                for ci, c in enumerate(r.items(t, "caps", p))
            )
            tubes.append(
                Tube(
                    id=ti,
                    kind=r.choice(t, "kind", TUBE_KINDS, p),  # type: ignore[arg-type]
                    scale_index=r.integer(t, "scale_index", p),
                    scale_radius_m=r.num(t, "scale_radius_m", p),
                    sections=tuple(secs),
                    ends=(ends[0], ends[1]),
                    faces=np.flatnonzero(labels == ti).astype(np.int64),
                    caps=caps,
                    convexity=r.num(t, "convexity", p),
                )
            )
        n_bodies = r.integer(data, "n_bodies")
        # Every body owns at least one face: a larger count is damage (and a loop of
        # 2**70 bodies would never end).
        r.expect(0 <= n_bodies <= n_faces, "n_bodies", f"expected 0 to {n_faces}", n_bodies)
        bodies = tuple(
            Body(j, np.flatnonzero(labels == len(tubes) + j).astype(np.int64))
            for j in range(n_bodies)
        )
        edges = tuple(
            GraphEdge(
                tube=r.integer(e, "tube", f"graph[{i}]."),
                end=r.integer(e, "end", f"graph[{i}]."),
                kind=r.choice(e, "kind", NEIGHBOUR_KINDS, f"graph[{i}]."),  # type: ignore[arg-type]
                target=r.integer(e, "target", f"graph[{i}]."),
            )
            for i, e in enumerate(r.items(data, "graph"))
        )
        links = data.get("body_links", [])
        r.expect(
            isinstance(links, list)
            and all(
                isinstance(b, list)
                and len(b) == 2
                and all(isinstance(x, int) and not isinstance(x, bool) for x in b)
                and 0 <= b[0] < b[1] < n_bodies
                for b in links
            ),
            "body_links",
            f"expected a list of [a, b] body id pairs with 0 <= a < b < {n_bodies}",
            links,
        )
        return cls(
            n_vertices=n_vertices,
            n_faces=n_faces,
            diagonal_m=r.num(mesh, "diagonal_m", "mesh."),
            radii_m=r.nums(data, "radii_m"),
            params=params,
            tubes=tuple(tubes),
            bodies=bodies,
            graph=ShapeGraph(
                len(tubes), n_bodies, edges, tuple((int(a), int(b)) for a, b in links)
            ),
            face_labels=labels,
            face_part=part,
            stats=r.stats(data),
            source=source,
            source_in_file=source_in_file,
            unit=unit,
            up=up,
            notes=notes,
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str], *, max_bytes: int | None = None) -> ShapeAnalysis:
        """Read a file written by :meth:`save`; one larger than ``max_bytes`` (default
        :data:`MAX_ANALYSIS_BYTES`) is refused without being read.

        Raises
        ------
        ValueError
            If the file is missing, not JSON, or not a valid shape analysis; the message
            names the file (and the line and column for a JSON syntax error).
        """
        p = Path(path)
        if p.exists() and not (p.is_file() or p.is_dir()):
            # A FIFO or a device would block the read or never end.
            raise ValueError(f"{p}: is not a regular file (a pipe, device or socket)")
        if p.is_dir():
            raise ValueError(f"{p}: is a folder, not an analysis file")
        try:
            text = read_capped(p, MAX_ANALYSIS_BYTES if max_bytes is None else max_bytes).decode(
                "utf-8"
            )
        except FileNotFoundError:
            raise ValueError(f"{p}: no such file") from None
        except FileTooLargeError as exc:
            raise ValueError(
                f"{p}: the file is {exc.size}, over the {exc.limit} limit for an analysis "
                "file; it is not read (if you trust it, pass a larger max_bytes)"
            ) from None
        except OSError as exc:
            raise ValueError(f"{p}: cannot read it: {exc.strerror}") from None
        except UnicodeDecodeError as exc:
            raise ValueError(f"{p}: not a UTF-8 text file ({exc})") from exc
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(
                f"{p}: line {exc.lineno}, column {exc.colno}: not valid JSON: {exc.msg}"
            ) from exc
        except RecursionError:
            raise ValueError(
                f"{p}: the JSON is nested too deeply to read (a shape analysis nests 5 levels)"
            ) from None
        return cls.from_json(data, where=str(p), base=p.resolve().parent)


def _end_text(e: TubeEnd) -> str:
    if e.touches in ("body", "tube"):
        return f"{e.stop}→{e.touches} {e.touches_id}"
    return e.stop


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


class _Reader:
    """Field access with messages that name the file and the JSON path."""

    def __init__(self, where: str) -> None:
        self.where = where

    def expect(self, ok: bool, path: str, what: str, got: Any) -> None:
        if not ok:
            shown = repr(got)
            if len(shown) > 60:
                shown = shown[:57] + "..."
            raise ValueError(f"{self.where}: {path or '<top>'}: {what}, got {shown}")

    def get(self, d: Any, key: str, prefix: str) -> Any:
        self.expect(isinstance(d, dict) and key in d, prefix + key, "missing", None)
        return d[key]

    def obj(self, d: Any, key: str, prefix: str = "") -> dict[str, Any]:
        v = self.get(d, key, prefix)
        self.expect(isinstance(v, dict), prefix + key, "expected an object", v)
        return v  # type: ignore[no-any-return]

    def items(self, d: Any, key: str, prefix: str = "") -> list[Any]:
        v = self.get(d, key, prefix)
        self.expect(isinstance(v, list), prefix + key, "expected a list", v)
        return v  # type: ignore[no-any-return]

    def num(self, d: Any, key: str, prefix: str = "") -> float:
        v = self.get(d, key, prefix)
        ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
        self.expect(ok, prefix + key, "expected a finite number", v)
        return float(v)

    def integer(self, d: Any, key: str, prefix: str = "") -> int:
        v = self.get(d, key, prefix)
        self.expect(
            isinstance(v, int) and not isinstance(v, bool), prefix + key, "expected an integer", v
        )
        return int(v)

    def choice(self, d: Any, key: str, options: Sequence[str], prefix: str = "") -> str:
        v = self.get(d, key, prefix)
        self.expect(v in options, prefix + key, f"expected one of {', '.join(options)}", v)
        return str(v)

    def nums(self, d: Any, key: str, prefix: str = "") -> tuple[float, ...]:
        v = self.items(d, key, prefix)
        for i, x in enumerate(v):
            self.expect(_is_number(x), f"{prefix}{key}[{i}]", "expected a finite number", x)
        return tuple(float(x) for x in v)

    def flag(self, d: Any, key: str, prefix: str = "") -> bool:
        v = d.get(key, False)
        self.expect(isinstance(v, bool), prefix + key, "expected true or false", v)
        return bool(v)

    def stats(self, d: Any) -> tuple[dict[str, Any], ...]:
        v = d.get("stats", [])
        ok = isinstance(v, list) and all(isinstance(x, dict) for x in v)
        self.expect(ok, "stats", "expected a list of objects", v)
        return tuple(v)

    def source(self, d: Any) -> str | None:
        v = d.get("source")
        self.expect(v is None or isinstance(v, str), "source", "expected a file path or null", v)
        return v  # type: ignore[no-any-return]

    def vec(self, d: Any, key: str, prefix: str = "") -> npt.NDArray[np.float64]:
        v = self.get(d, key, prefix)
        ok = isinstance(v, list) and len(v) == 3 and all(_is_number(x) for x in v)
        arr = np.asarray(v, dtype=np.float64) if ok else None
        self.expect(
            arr is not None and bool(np.isfinite(arr).all()),
            prefix + key,
            "expected 3 finite numbers",
            v,
        )
        assert arr is not None
        return arr

    def points(self, d: Any, key: str, prefix: str = "") -> npt.NDArray[np.float64]:
        v = self.get(d, key, prefix)
        try:
            arr = np.asarray(v, dtype=np.float64).reshape(-1, 3)
        except (TypeError, ValueError):
            arr = None
        self.expect(
            arr is not None and bool(np.isfinite(arr).all()),
            prefix + key,
            "expected a list of [x, y, z]",
            v,
        )
        assert arr is not None
        return arr

    def int_array(self, d: Any, key: str, n: int | None, prefix: str = "") -> npt.NDArray[np.int64]:
        v = self.get(d, key, prefix)
        try:
            arr = np.asarray(v, dtype=np.int64)
        except (TypeError, ValueError, OverflowError):
            arr = None
        self.expect(
            arr is not None and arr.ndim == 1, prefix + key, "expected a list of integers", v
        )
        assert arr is not None
        if n is not None:
            self.expect(
                len(arr) == n, prefix + key, f"expected {n} entries (one per face)", len(arr)
            )
        return arr


# ---- running Plumber ----------------------------------------------------------------

ProgressCallback = Callable[[int, int, str], None]


class Analyzer:
    """Plumber on one mesh, keeping its topology for repeated work.

    Parameters
    ----------
    mesh : Mesh
    allow_defects : bool, default False
        Run on open or non-manifold meshes in the degraded mode: loops that hit a boundary
        are open and end a sweep (stop rule ``open``); results near defects are unreliable.
        Without it, such a mesh raises :class:`~handhold.mesh.MeshError`.

    Raises
    ------
    MeshError
        If the mesh is not a closed 2-manifold (unless ``allow_defects``) or has
        non-finite coordinates.
    """

    def __init__(self, mesh: Mesh, *, allow_defects: bool = False) -> None:
        finite = coordinates_in_range(mesh.vertices)
        core = _core.Analyzer(mesh.vertices, mesh.faces) if finite else None
        self.report = check_mesh(mesh, _core_analyzer=core)
        if core is None or not allow_defects:
            # Non-finite or out-of-range coordinates are fatal even in the degraded mode.
            self.report.require_closed_manifold()
        assert core is not None
        #: What was done to the mesh before the analysis, one sentence each.
        self.notes: list[str] = []
        if self.report.inverted_components:
            # Plumber tells convex from concave by the normals: inside out, every handle
            # would be a tunnel and every protrusion a well.
            comp, vol = component_volumes(mesh.vertices, mesh.faces)
            flip = vol[comp] < 0
            faces = mesh.faces.copy()
            faces[flip] = faces[flip][:, [0, 2, 1]]
            mesh = replace(mesh, faces=faces)
            core = _core.Analyzer(mesh.vertices, mesh.faces)
            r = self.report
            self.notes.append(
                f"{mesh.where} is inside out ({r.inverted_components} of {r.components} "
                "components have negative volume): turned right side out for the analysis"
            )
        self.mesh = mesh
        self._core = core

    @property
    def diagonal(self) -> float:
        """Bounding-box diagonal of the mesh."""
        return float(self._core.diagonal)

    def bubble(
        self,
        vertex: int | None = None,
        radius: float = 0.0,
        *,
        centre: npt.ArrayLike | None = None,
        seeds: Sequence[int] | None = None,
    ) -> Bubble:
        """The bubble at ``vertex`` (or at ``centre`` grown from ``seeds``).

        Raises
        ------
        ValueError
            For a vertex out of range, a non-positive radius or a non-finite centre.
        """
        if centre is None:
            if vertex is None:
                raise ValueError("bubble() needs a vertex, or a centre and seeds")
            n = len(self.mesh.vertices)
            if not 0 <= vertex < n:
                raise ValueError(f"vertex {vertex} does not exist: the mesh has {n} vertices")
            c = self.mesh.vertices[vertex]
            seed_list = [int(vertex)]
        else:
            c = np.asarray(centre, dtype=np.float64).reshape(3)
            seed_list = [int(s) for s in (seeds if seeds is not None else [])]
            if vertex is not None:
                seed_list.append(int(vertex))
        raw = self._core.bubble([float(x) for x in c], float(radius), seed_list)
        return Bubble(
            centre=np.asarray(raw["centre"]),
            radius=float(raw["radius"]),
            vertices=np.asarray(raw["vertices"], dtype=np.int64),
            faces=np.asarray(raw["faces"], dtype=np.int64),
            loops=tuple(BubbleLoop._from_core(lp) for lp in raw["loops"]),
        )

    def loop_counts(self, radius: float) -> npt.NDArray[np.int64]:
        """(n,) int64: the number of loops of every vertex's bubble at ``radius``."""
        exact = PlumberParams(sample_spacing_factor=0.0)
        n, _, _ = self._core.classify(float(radius), exact._core())
        return np.asarray(n, dtype=np.int64)

    def resolve_radii(
        self,
        radii: Sequence[float] | None = None,
        relative_radii: Sequence[float] | None = None,
    ) -> tuple[float, ...]:
        """Absolute radii (metres, as the mesh) from absolute and/or diagonal-relative ones."""
        out = [float(r) for r in (radii or [])]
        rel = relative_radii
        if rel is None and not out:
            rel = DEFAULT_RELATIVE_RADII
        out += [float(r) * self.diagonal for r in (rel or [])]
        for r in out:
            if not (math.isfinite(r) and r > 0):
                raise ValueError(f"every radius must be a positive number, got {r}")
        return tuple(sorted(set(out)))

    def run(
        self,
        *,
        radii: Sequence[float] | None = None,
        relative_radii: Sequence[float] | None = None,
        params: PlumberParams | None = None,
        progress: bool | ProgressCallback = False,
    ) -> ShapeAnalysis:
        """Run Plumber at every radius, smallest first; see :func:`analyze`."""
        from handhold import _core

        params = params or PlumberParams()
        scales = self.resolve_radii(radii, relative_radii)
        mesh, core, parent = self.mesh, self._core, None
        notes = list(self.notes)
        report = _progress_reporter(progress, len(scales))
        max_edge = params.max_edge_factor * min(scales)
        if max_edge > 0:
            v, f = mesh.vertices, mesh.faces
            # np.linalg.norm(v[f] - v[np.roll(f, -1, axis=1)], axis=2).max(), in the core.
            longest = _core.longest_edge(
                np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(f, dtype=np.int64)
            )
            if longest > max_edge:
                from handhold.refine import split_long_edges

                report(0, len(scales), f"splitting edges longer than {max_edge:.3g} m")
                v2, f2, parent, complete = split_long_edges(v, f, max_edge)
                mesh = Mesh(v2, f2, mesh.path, mesh.unit, mesh.up)
                core = _core.Analyzer(v2, f2)
                notes.append(
                    f"edges up to {longest:.3g} m long were split to at most {max_edge:.3g} m "
                    f"({params.max_edge_factor:g} x the smallest radius): {len(f)} faces analysed "
                    f"as {len(f2)}, results given on the original faces"
                    + ("" if complete else "; refinement stopped at its face budget")
                )
        core.start(params._core())
        stats = []
        for i, r in enumerate(scales):
            report(i, len(scales), f"scale {i + 1}/{len(scales)}: R = {r:.4g}")
            stats.append(core.run_scale(r, i))
        report(len(scales), len(scales), "done")
        analysis = _build_analysis(mesh, self.diagonal, scales, params, core.finish())
        if parent is not None:
            analysis = _on_parent_faces(analysis, parent, self.mesh)
        return replace(analysis, notes=tuple(notes))


def _majority(parent: npt.NDArray[np.int64], value: npt.NDArray[np.int64], n: int) -> Any:
    """Per parent face (0..n-1), the most common value among its children."""
    span = int(value.max()) + 1 if len(value) else 1
    keys, counts = np.unique(parent * span + value, return_counts=True)
    # Sorted by key: for each parent the last of its keys with the highest count wins.
    order = np.lexsort((counts, keys // span))
    best = np.zeros(n, dtype=np.int64)
    best[keys[order] // span] = keys[order] % span
    return best


def _on_parent_faces(
    a: ShapeAnalysis, parent: npt.NDArray[np.int64], original: Mesh
) -> ShapeAnalysis:
    """Results on a refined mesh, given on the faces of the original one."""
    n = len(original.faces)
    labels = _majority(parent, a.face_labels, n)
    part = _majority(parent, a.face_part.astype(np.int64), n).astype(np.uint8)
    tubes = tuple(
        replace(
            t,
            faces=np.flatnonzero(labels == t.id).astype(np.int64),
            caps=tuple(replace(c, faces=np.unique(parent[c.faces])) for c in t.caps),
        )
        for t in a.tubes
    )
    bodies = tuple(
        replace(b, faces=np.flatnonzero(labels == len(tubes) + b.id).astype(np.int64))
        for b in a.bodies
    )
    return replace(
        a,
        n_vertices=len(original.vertices),
        n_faces=n,
        tubes=tubes,
        bodies=bodies,
        face_labels=labels,
        face_part=part,
    )


def _progress_reporter(progress: bool | ProgressCallback, total: int) -> ProgressCallback:
    if callable(progress):
        return progress
    if not progress:
        return lambda i, n, msg: None
    from tqdm import tqdm

    bar = tqdm(total=total, unit="scale", desc="plumber", leave=False, disable=None)

    def report(i: int, n: int, msg: str) -> None:
        bar.set_postfix_str(msg)
        bar.n = i
        bar.refresh()
        if i >= n:
            bar.close()

    return report


def _build_analysis(
    mesh: Mesh,
    diagonal: float,
    radii: tuple[float, ...],
    params: PlumberParams,
    raw: _Analysis,
) -> ShapeAnalysis:
    work: dict[str, Any] = dict(raw)
    if params.join_tubes:
        from handhold.tube_joins import join_tubes

        work = join_tubes(mesh.vertices, mesh.faces, work)
    if params.short_tubes:
        work = _holes(mesh, _shafts(mesh, work, radii), radii)
    face_tube = np.asarray(work["face_tube"], dtype=np.int64)
    face_body = np.asarray(work["face_body"], dtype=np.int64)
    is_cap = np.asarray(work["face_is_cap"], dtype=np.uint8)
    n_tubes = len(work["tubes"])
    n_bodies = int(work["n_bodies"])
    graph = work["graph"]
    links: list[tuple[int, int]] = []
    stubs: list[dict[str, Any]] = []
    if params.split_bodies:
        face_body, n_bodies, graph = _carve_dropped(mesh, face_body, n_bodies, graph, work)
        face_body, n_bodies, graph, links = _split(mesh, face_body, n_bodies, graph, work)
        if params.short_tubes:
            face_tube, face_body, n_bodies, graph, links, stubs = _stubs(
                mesh, face_tube, face_body, n_bodies, graph, links, is_cap
            )
    part = np.where(face_tube >= 0, np.where(is_cap > 0, 2, 1), 0).astype(np.uint8)
    tubes = []
    for ti, t in enumerate(work["tubes"]):
        centres = np.array([s["barycentre"] for s in t["sections"]], dtype=np.float64)
        axes = _tangents(centres)
        sections = tuple(
            Section(
                index=si,
                centre=centres[si],
                radius_m=float(s["radius"]),
                perimeter_m=float(s["length"]),
                axis=axes[si],
                points=np.asarray(s["points"], dtype=np.float64).reshape(-1, 3),
                is_medial=bool(s["is_medial"]),
            )
            for si, s in enumerate(t["sections"])
        )
        ends = tuple(
            TubeEnd(stop=stop, touches=nb[0], touches_id=int(nb[1]))
            for (stop, _), nb in zip(t["ends"], graph[ti], strict=True)
        )
        caps = tuple(
            Cap(ti, e, np.asarray(t["cap_faces"][e], dtype=np.int64))
            for e in (0, 1)
            if t["ends"][e][0] == "cap"
        )
        kind = _kind(ti, float(t["convexity"]), work["graph"])
        tubes.append(
            Tube(
                id=ti,
                kind=kind,
                scale_index=int(t["scale_index"]),
                scale_radius_m=float(t["scale_radius"]),
                sections=sections,
                ends=(ends[0], ends[1]),
                faces=np.asarray(t["faces"], dtype=np.int64),
                caps=caps,
                convexity=float(t["convexity"]),
            )
        )
    for k, st in enumerate(stubs):
        tubes.append(_stub_tube(n_tubes + k, st, graph[n_tubes + k], radii))
    n_tubes += len(stubs)
    if params.split_limbs:
        tubes, graph, face_tube = _segment_limbs(mesh, tubes, graph, face_tube)
        n_tubes = len(tubes)
    labels = np.where(face_tube >= 0, face_tube, n_tubes + face_body).astype(np.int64)
    bodies = tuple(
        Body(j, np.flatnonzero(face_body == j).astype(np.int64)) for j in range(n_bodies)
    )
    edges = tuple(
        GraphEdge(tube=ti, end=e, kind=graph[ti][e][0], target=int(graph[ti][e][1]))
        for ti in range(n_tubes)
        for e in (0, 1)
    )
    return ShapeAnalysis(
        n_vertices=len(mesh.vertices),
        n_faces=len(mesh.faces),
        diagonal_m=diagonal,
        radii_m=radii,
        params=params,
        tubes=tuple(tubes),
        bodies=bodies,
        graph=ShapeGraph(n_tubes, n_bodies, edges, tuple(links)),
        face_labels=labels,
        face_part=part,
        stats=tuple(work["stats"]),
        source=str(mesh.path) if mesh.path is not None else None,
        unit=mesh.unit,
        up=mesh.up,
    )


def _carve_dropped(
    mesh: Mesh, face_body: npt.NDArray[np.int64], n_bodies: int, graph: list[Any], raw: Any
) -> tuple[npt.NDArray[np.int64], int, list[Any]]:
    """Every degenerate tube the sweep dropped (the core's ``dropped_faces``: a glasses'
    bridge, where both sweeps stopped at once) made a body of its own, and the rest of
    the body it was in split into its connected pieces (the two rims either side of a
    bridge), with the tube ends moved as in :func:`_split`. Dropped sets that overlap or
    touch (the same bridge dropped at several scales) make one body."""
    from handhold.constrictions import _face_components

    dropped = [np.asarray(d, dtype=np.int64) for d in raw.get("dropped_faces", [])]
    dropped = [d[face_body[d] >= 0] for d in dropped]
    dropped = [d for d in dropped if len(d)]
    if not dropped:
        return face_body, n_bodies, graph
    carved = np.zeros(len(face_body), dtype=np.bool_)
    for d in dropped:
        carved[d] = True
    new_body = np.full(len(face_body), -1, dtype=np.int64)
    n_new = 0
    for j in range(n_bodies):
        fj = np.flatnonzero((face_body == j) & ~carved)
        comps = _face_components(mesh.faces[fj]) if len(fj) else []
        for c in sorted(comps, key=lambda c: -len(c)):
            new_body[fj[c]] = n_new
            n_new += 1
    # Overlapping or touching sets (the same bridge dropped at several scales) are one.
    fc = np.flatnonzero(carved)
    for c in _face_components(mesh.faces[fc]):
        new_body[fc[c]] = n_new
        n_new += 1
    return new_body, n_new, _move_ends(mesh, face_body, new_body, graph, raw)


def _split(
    mesh: Mesh, face_body: npt.NDArray[np.int64], n_bodies: int, graph: list[Any], raw: Any
) -> tuple[npt.NDArray[np.int64], int, list[Any], list[tuple[int, int]]]:
    """Bodies split at their constrictions (:func:`handhold.constrictions.split_bodies`),
    with every tube end that touched a body moved to the part of it nearest the end's
    last section."""
    from handhold.constrictions import split_bodies

    new_body, n_new, links = split_bodies(mesh.vertices, mesh.faces, face_body, n_bodies)
    if n_new == n_bodies:
        return new_body, n_new, graph, links
    return new_body, n_new, _move_ends(mesh, face_body, new_body, graph, raw), links


def _move_ends(
    mesh: Mesh,
    face_body: npt.NDArray[np.int64],
    new_body: npt.NDArray[np.int64],
    graph: list[Any],
    raw: Any,
) -> list[Any]:
    """The shape graph with every tube end that touched body ``j`` of ``face_body`` moved
    to the body of ``new_body`` (its parts) nearest the end's last section."""
    from scipy.spatial import cKDTree

    centroids = mesh.vertices[mesh.faces].mean(axis=1)
    trees: dict[int, tuple[Any, npt.NDArray[np.int64]]] = {}
    out = []
    for ti, ends in enumerate(graph):
        new_ends = []
        for e, (kind, target) in enumerate(ends):
            if kind == "body":
                j = int(target)
                if j not in trees:
                    fj = np.flatnonzero(face_body == j)
                    trees[j] = (cKDTree(centroids[fj]), new_body[fj])
                tree, parts = trees[j]
                secs = raw["tubes"][ti]["sections"]
                pts = np.asarray(secs[0 if e == 0 else -1]["points"], dtype=np.float64)
                _, near = tree.query(pts.reshape(-1, 3))
                vals, counts = np.unique(parts[near], return_counts=True)
                target = int(vals[np.argmax(counts)])
            new_ends.append((kind, target))
        out.append(new_ends)
    return out


def _scale_of(sections: Sequence[Any], radii: tuple[float, ...]) -> int:
    """The scale of a tube found from plane sections: the smallest analysis radius at
    least its mean section radius (the largest when none is)."""
    mean_r = float(np.mean([lp.radius for lp in sections]))
    return next((i for i, r in enumerate(radii) if r >= mean_r), len(radii) - 1)


def _raw_tube(
    found: dict[str, Any], ends: list[Any], cap_faces: list[Any], radii: tuple[float, ...]
) -> dict[str, Any]:
    """A tube of :mod:`handhold.part_tubes` (``faces``, ``sections`` as plane loops,
    ``convexity``) in the core's form, so that it is built like the swept ones."""
    secs = found["sections"]
    scale = _scale_of(secs, radii)
    return {
        "scale_index": scale,
        "scale_radius": radii[scale],
        "sections": [
            {
                "barycentre": lp.centre,
                "radius": lp.radius,
                "length": lp.perimeter,
                "points": lp.points,
                "is_medial": False,
            }
            for lp in secs
        ],
        "ends": ends,
        "cap_faces": cap_faces,
        "faces": np.sort(found["faces"]).tolist(),
        "convexity": found["convexity"],
    }


def _shafts(mesh: Mesh, raw: dict[str, Any], radii: tuple[float, ...]) -> dict[str, Any]:
    """The core's result with every stepped shaft (:func:`handhold.part_tubes.
    shaft_steps`) made one tube per step: the swept tubes and bodies on a shaft's faces
    are dropped (the others renumbered), its steps come after the swept tubes."""
    from handhold.part_tubes import shaft_steps

    shafts = shaft_steps(mesh.vertices, mesh.faces)
    if not shafts:
        return raw
    face_tube = np.asarray(raw["face_tube"], dtype=np.int64).copy()
    face_body = np.asarray(raw["face_body"], dtype=np.int64).copy()
    is_cap = np.asarray(raw["face_is_cap"], dtype=np.uint8).copy()
    on_shaft = np.zeros(len(face_tube), dtype=np.bool_)
    for shaft in shafts:
        for step in shaft:
            on_shaft[step["faces"]] = True
    old_tubes = len(raw["tubes"])
    drop_t = set(np.unique(face_tube[on_shaft & (face_tube >= 0)]).tolist())
    drop_b = set(np.unique(face_body[on_shaft & (face_body >= 0)]).tolist())
    keep_t = [t for t in range(old_tubes) if t not in drop_t]
    keep_b = [b for b in range(int(raw["n_bodies"])) if b not in drop_b]
    new_t = np.full(old_tubes + 1, -1, dtype=np.int64)
    new_t[keep_t] = np.arange(len(keep_t))
    new_b = np.full(int(raw["n_bodies"]) + 1, -1, dtype=np.int64)
    new_b[keep_b] = np.arange(len(keep_b))

    def renumber(ends: list[Any]) -> list[tuple[str, int]]:
        table = {"tube": new_t, "body": new_b}
        return [(k, int(table[k][t]) if k in table and t >= 0 else int(t)) for k, t in ends]

    tubes = [dict(raw["tubes"][t], ends=renumber(raw["tubes"][t]["ends"])) for t in keep_t]
    graph = [renumber(raw["graph"][t]) for t in keep_t]
    face_tube = np.where(face_tube >= 0, new_t[face_tube], -1)
    face_body = np.where(face_body >= 0, new_b[face_body], -1)
    is_cap[on_shaft] = 0
    for shaft in shafts:
        first = len(tubes)
        for k, step in enumerate(shaft):
            tid = first + k
            ends = [
                ("tube", tid - 1) if k > 0 else ("cap", -1),
                ("tube", tid + 1) if k < len(shaft) - 1 else ("cap", -1),
            ]
            tubes.append(_raw_tube(step, ends, [c.tolist() for c in step["cap_faces"]], radii))
            graph.append(ends)
            face_tube[step["faces"]] = tid
            face_body[step["faces"]] = -1
            for c in step["cap_faces"]:
                is_cap[c] = 1
    return dict(
        raw,
        tubes=tubes,
        graph=graph,
        face_tube=face_tube,
        face_body=face_body,
        face_is_cap=is_cap,
        n_bodies=len(keep_b),
    )


def _holes(mesh: Mesh, raw: dict[str, Any], radii: tuple[float, ...]) -> dict[str, Any]:
    """The core's result with the through-holes the sweep missed added as tubes (:func:`
    handhold.part_tubes.short_holes`): as many as the mesh's genus exceeds the tubes on a
    cycle of the shape graph. Each takes its band of wall out of its body and touches that
    body at both ends."""
    from handhold.constrictions import _face_pairs
    from handhold.part_tubes import genus, short_holes

    g = genus(mesh.faces, len(mesh.vertices))
    on_cycle = sum(_kind(t, -1.0, raw["graph"]) == "tunnel" for t in range(len(raw["tubes"])))
    if g <= on_cycle:
        return raw
    face_tube = np.asarray(raw["face_tube"], dtype=np.int64).copy()
    face_body = np.asarray(raw["face_body"], dtype=np.int64).copy()
    holes = short_holes(mesh.vertices, mesh.faces, face_tube < 0, g - on_cycle)
    if not holes:
        return raw
    fa, fb = _face_pairs(mesh.faces)
    tubes, graph = list(raw["tubes"]), list(raw["graph"])
    for h in holes:
        tid = len(tubes)
        band = np.zeros(len(face_tube), dtype=np.bool_)
        band[h["faces"]] = True
        rim = np.r_[fb[band[fa] & ~band[fb]], fa[band[fb] & ~band[fa]]]
        bodies = face_body[rim][face_body[rim] >= 0]
        body = int(np.bincount(bodies).argmax()) if len(bodies) else -1
        nb = ("body", body) if body >= 0 else ("nothing", -1)
        tubes.append(_raw_tube(h, [("body", -1), ("body", -1)], [[], []], radii))
        graph.append([nb, nb])
        face_tube[h["faces"]] = tid
        face_body[h["faces"]] = -1
    return dict(raw, tubes=tubes, graph=graph, face_tube=face_tube, face_body=face_body)


def _stubs(
    mesh: Mesh,
    face_tube: npt.NDArray[np.int64],
    face_body: npt.NDArray[np.int64],
    n_bodies: int,
    graph: list[Any],
    links: list[tuple[int, int]],
    is_cap: npt.NDArray[np.uint8],
) -> tuple[
    npt.NDArray[np.int64],
    npt.NDArray[np.int64],
    int,
    list[Any],
    list[tuple[int, int]],
    list[dict[str, Any]],
]:
    """Body parts that are short thick limbs made tubes (:func:`handhold.part_tubes.
    stub_tubes`): their faces move to new tubes after the swept ones, the other parts are
    renumbered, and each stub's graph entry is ``[("body", parent), ("cap", -1)]``
    (``is_cap`` is set on their caps, in place)."""
    from handhold.part_tubes import stub_tubes

    touched = {int(t) for ends in graph for kind, t in ends if kind == "body"}
    stubs = stub_tubes(mesh.vertices, mesh.faces, face_body, n_bodies, links, touched)
    if not stubs:
        return face_tube, face_body, n_bodies, graph, links, stubs
    n_tubes = len(graph)
    gone = {st["part"] for st in stubs}
    new_id = np.full(n_bodies + 1, -1, dtype=np.int64)
    keep = [j for j in range(n_bodies) if j not in gone]
    new_id[keep] = np.arange(len(keep))
    face_tube = face_tube.copy()
    for k, st in enumerate(stubs):
        face_tube[st["faces"]] = n_tubes + k
        is_cap[st["cap_faces"]] = 1
    face_body = np.where(face_tube >= 0, -1, new_id[face_body]).astype(np.int64)
    graph = [
        [(kind, int(new_id[t]) if kind == "body" else t) for kind, t in ends] for ends in graph
    ]
    graph += [[("body", int(new_id[st["parent"]])), ("cap", -1)] for st in stubs]
    links = sorted(
        (int(new_id[a]), int(new_id[b])) for a, b in links if a not in gone and b not in gone
    )
    return face_tube, face_body, len(keep), graph, links, stubs


def _stub_tube(tube_id: int, st: dict[str, Any], ends: list[Any], radii: tuple[float, ...]) -> Tube:
    """A :class:`Tube` from a stub of :func:`handhold.part_tubes.stub_tubes`. Its scale
    is the smallest analysis radius at least its mean section radius (the largest when
    none is)."""
    secs = st["sections"]
    centres = np.array([lp.centre for lp in secs], dtype=np.float64)
    axes = _tangents(centres)
    sections = tuple(
        Section(
            index=si,
            centre=centres[si],
            radius_m=lp.radius,
            perimeter_m=lp.perimeter,
            axis=axes[si],
            points=lp.points,
        )
        for si, lp in enumerate(secs)
    )
    scale = _scale_of(secs, radii)
    return Tube(
        id=tube_id,
        kind="protrusion",
        scale_index=scale,
        scale_radius_m=radii[scale],
        sections=sections,
        ends=(
            TubeEnd(stop="body", touches="body", touches_id=int(ends[0][1])),
            TubeEnd(stop="cap", touches="cap"),
        ),
        faces=np.sort(st["faces"]).astype(np.int64),
        caps=(Cap(tube_id, 1, np.sort(st["cap_faces"]).astype(np.int64)),),
        convexity=float(st["convexity"]),
    )


def _segment_limbs(
    mesh: Mesh, tubes: list[Tube], graph: list[Any], face_tube: npt.NDArray[np.int64]
) -> tuple[list[Tube], list[Any], npt.NDArray[np.int64]]:
    """Every protrusion cut into segments where it narrows
    (:func:`handhold.constrictions.limb_segments`, from the end it is attached by). The
    segment at end 0 keeps the tube's id, the others are new tubes after the last one;
    consecutive segments touch (``tube`` ends) and share a section on their cut (the
    loop of the vertices both have), each section goes to the segment of the face
    nearest its centre (none within the cut loop's radius of a cut), a cap to the
    segment that holds it, and an end of another tube that touched the tube moves to
    the segment nearest its last section."""
    from scipy.spatial import cKDTree

    from handhold.constrictions import limb_segments

    out = list(tubes)
    graph = [list(e) for e in graph]
    face_tube = face_tube.copy()
    moved: dict[int, list[tuple[int, npt.NDArray[np.int64]]]] = {}
    for t in tubes:
        if t.kind != "protrusion" or len(t.sections) < 2:
            continue
        stops = [e.stop for e in t.ends]
        if stops[0] == "cap" and stops[1] == "cap":
            continue
        e0 = 1 if stops[0] == "cap" else 0
        base = t.sections[0 if e0 == 0 else -1].centre
        segs = limb_segments(mesh.vertices, mesh.faces, t.faces, base, t.average_radius_m)
        segs = [q for q in segs if len(q)]
        if len(segs) < 2:
            continue
        if e0 == 1:
            segs = segs[::-1]
        ids = [t.id, *range(len(out), len(out) + len(segs) - 1)]
        which = np.full(len(mesh.faces), -1, dtype=np.int64)
        for k, q in enumerate(segs):
            which[q] = k
        tree = cKDTree(mesh.vertices[mesh.faces[t.faces]].mean(axis=1))
        _, near = tree.query(np.array([s_.centre for s_ in t.sections]))
        sec_seg = which[t.faces[near]]
        cut_secs = [_cut_section(mesh, segs[k], segs[k + 1]) for k in range(len(segs) - 1)]
        pieces: list[Tube] = []
        for k, q in enumerate(segs):
            secs = [c for c in cut_secs[k - 1 : k] if c is not None]
            secs += [
                s_
                for s_, w in zip(t.sections, sec_seg, strict=True)
                if w == k and not any(_at_cut(s_, c) for c in cut_secs if c is not None)
            ]
            secs += [c for c in cut_secs[k : k + 1] if c is not None]
            end0 = t.ends[0] if k == 0 else TubeEnd("tube", "tube", ids[k - 1])
            end1 = t.ends[1] if k == len(segs) - 1 else TubeEnd("tube", "tube", ids[k + 1])
            if len(secs) == 1:
                # Only its cut: a second section at its far end, so that no segment is a
                # tube of one section and length 0.
                after = k > 0 and secs[0] is cut_secs[k - 1]
                far = _far_section(mesh, q, t.faces, secs[0], (end1 if after else end0).stop)
                if far is not None:
                    secs = [secs[0], far] if after else [far, secs[0]]
            centres = np.array([c.centre for c in secs], dtype=np.float64).reshape(-1, 3)
            axes = _tangents(centres)
            secs = [replace(c, index=si, axis=axes[si]) for si, c in enumerate(secs)]
            caps = tuple(
                Cap(ids[k], c.end, np.intersect1d(c.faces, q))
                for c in t.caps
                if (c.end == 0 and k == 0) or (c.end == 1 and k == len(segs) - 1)
            )
            pieces.append(
                replace(t, id=ids[k], sections=tuple(secs), ends=(end0, end1), faces=q, caps=caps)
            )
            face_tube[q] = ids[k]
        for k, piece in enumerate(pieces):
            if k == 0:
                out[t.id] = piece
                continue
            out.append(piece)
            graph.append([(e.touches, e.touches_id) for e in piece.ends])
        graph[t.id] = [(e.touches, e.touches_id) for e in pieces[0].ends]
        moved[t.id] = [(ids[k], q) for k, q in enumerate(segs)]
    if not moved:
        return out, graph, face_tube
    centroids = mesh.vertices[mesh.faces].mean(axis=1)
    # Ends of other tubes that touched a split tube: to the segment nearest them.
    for u, tube in enumerate(out):
        ends = list(tube.ends)
        for e, end in enumerate(ends):
            if end.touches != "tube" or end.touches_id not in moved:
                continue
            if any(u == i for i, _ in moved[end.touches_id]):
                continue
            sec = tube.sections[0 if e == 0 else -1].centre
            best = min(
                moved[end.touches_id],
                key=lambda iq: float(np.min(np.linalg.norm(centroids[iq[1]] - sec, axis=1))),
            )[0]
            ends[e] = replace(end, touches_id=best)
            graph[u][e] = ("tube", best)
        out[u] = replace(tube, ends=(ends[0], ends[1]))
    return out, graph, face_tube


def _at_cut(section: Section, cut: Section) -> bool:
    """Does a tube's section lie at a cut (its centre within the cut loop's radius of the
    cut's centre)? The cut's own section stands there instead."""
    return bool(np.linalg.norm(section.centre - cut.centre) < cut.radius_m)


def _cut_section(mesh: Mesh, a: npt.NDArray[np.int64], b: npt.NDArray[np.int64]) -> Section | None:
    """The section on the cut between two segments of a tube: the vertices both hold,
    in order round their centre (in the plane of their two main axes); None when they
    share fewer than three."""
    shared = np.intersect1d(np.unique(mesh.faces[a]), np.unique(mesh.faces[b]))
    if len(shared) < 3:
        return None
    pts = mesh.vertices[shared]
    centre = pts.mean(axis=0)
    _, vec = np.linalg.eigh(np.cov((pts - centre).T))
    u, v = vec[:, 2], vec[:, 1]
    angle = np.arctan2((pts - centre) @ v, (pts - centre) @ u)
    pts = pts[np.argsort(angle)]
    perimeter = float(np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1).sum())
    return Section(
        index=0,
        centre=centre,
        radius_m=float(np.linalg.norm(pts - centre, axis=1).mean()),
        perimeter_m=perimeter,
        axis=vec[:, 0],
        points=pts,
    )


def _far_section(
    mesh: Mesh,
    faces: npt.NDArray[np.int64],
    tube_faces: npt.NDArray[np.int64],
    cut: Section,
    stop: str,
) -> Section | None:
    """A segment's (``faces``) section at the end away from its ``cut``, whose end stops
    at ``stop``. At a tip (``cap``): the loop where the plane halfway from the cut to the
    segment's farthest point along the cut's normal cuts it
    (:func:`handhold.part_tubes.plane_loops`), nearest the cut's axis. Elsewhere the
    segment meets the rest of the mesh there, often obliquely (a shoulder on the body,
    where no plane across the limb closes a loop): the loop of the vertices it shares
    with the faces outside its tube (:func:`_cut_section`). None when there is none."""
    if stop != "cap":
        outside = np.ones(len(mesh.faces), dtype=np.bool_)
        outside[tube_faces] = False
        return _cut_section(mesh, faces, np.flatnonzero(outside))
    from handhold.part_tubes import plane_loops

    n = cut.axis / np.linalg.norm(cut.axis)
    d = (mesh.vertices[mesh.faces[faces]] - cut.centre) @ n
    if d.mean() < 0:
        n, d = -n, -d
    origin = cut.centre + 0.5 * float(d.max()) * n
    normals = _core.face_normals(
        np.ascontiguousarray(mesh.vertices, dtype=np.float64),
        np.ascontiguousarray(mesh.faces, dtype=np.int64),
    )
    loops, closed = plane_loops(mesh.vertices, mesh.faces, faces, origin, n, normals)
    if not loops or not closed:
        return None
    lp = min(loops, key=lambda lp: float(np.linalg.norm(np.cross(lp.centre - origin, n))))
    return Section(
        index=0,
        centre=lp.centre,
        radius_m=lp.radius,
        perimeter_m=lp.perimeter,
        axis=n,
        points=lp.points,
    )


def _kind(tube: int, convexity: float, graph: list[Any]) -> TubeKind:
    """A tube is a handle (convex) or a tunnel (concave) when it lies on a cycle of the
    shape graph: its two ends reach the same part, or parts still joined without it, so
    removing it would not cut the shape in two; otherwise it is a protrusion or a well.

    This is the topological meaning of the paper's "both ends attached to the body": a
    leg that ends in a hoof (a small body reached only through the leg) stays a
    protrusion, while a cup handle (both ends on the cup) is a handle.
    """
    import networkx as nx

    ends = graph[tube]
    if any(e[0] == "itself" for e in ends):
        on_cycle = True
    elif all(e[0] in ("body", "tube") for e in ends):
        a, b = ((e[0], int(e[1])) for e in ends)
        if a == b:
            on_cycle = True
        else:
            g = nx.Graph()
            for ti, tube_ends in enumerate(graph):
                if ti == tube:
                    continue
                for kind, target in tube_ends:
                    if kind in ("body", "tube") and (kind, int(target)) != ("tube", tube):
                        g.add_edge(("tube", ti), (kind, int(target)))
            on_cycle = a in g and b in g and nx.has_path(g, a, b)
    else:
        on_cycle = False
    if convexity > 0:
        return "handle" if on_cycle else "protrusion"
    return "tunnel" if on_cycle else "well"


def _tangents(centres: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Unit tangents of a polyline: central differences inside, one-sided at the ends."""
    k = len(centres)
    if k < 2:
        return np.tile(np.array([0.0, 0.0, 0.0]), (k, 1))
    d = np.empty_like(centres)
    d[0] = centres[1] - centres[0]
    d[-1] = centres[-1] - centres[-2]
    d[1:-1] = centres[2:] - centres[:-2]
    n = np.linalg.norm(d, axis=1, keepdims=True)
    out: npt.NDArray[np.float64] = np.divide(d, n, out=np.zeros_like(d), where=n > 0)
    return out


def analyze(
    mesh: Mesh,
    *,
    radii: Sequence[float] | None = None,
    relative_radii: Sequence[float] | None = None,
    params: PlumberParams | None = None,
    allow_defects: bool = False,
    progress: bool | ProgressCallback = False,
) -> ShapeAnalysis:
    """Find the tubular features of a closed mesh with Plumber.

    Parameters
    ----------
    mesh : Mesh
        A closed, 2-manifold triangle mesh (see :func:`~handhold.mesh.check_mesh`).
    radii : sequence of float, optional
        Sphere radii in metres (a :class:`~handhold.mesh.Mesh` is in metres: a file in
        another unit is converted when it is loaded).
    relative_radii : sequence of float, optional
        Sphere radii as fractions of the bounding-box diagonal; added to ``radii``.
        With neither, :data:`DEFAULT_RELATIVE_RADII`.
    params : PlumberParams, optional
    allow_defects : bool, default False
        Run on an open or non-manifold mesh in the degraded mode (see :class:`Analyzer`).
    progress : bool or callable, default False
        True shows a progress bar on stderr; a callable gets ``(done, total, message)``.

    Returns
    -------
    ShapeAnalysis

    Raises
    ------
    MeshError
        If the mesh is open, non-manifold or has non-finite coordinates.
    ValueError
        For a non-positive radius or a parameter out of range.

    Examples
    --------
    >>> from handhold import synthetic
    >>> shape = synthetic.snake()
    >>> a = analyze(Mesh(shape.vertices, shape.faces), relative_radii=[0.08])
    >>> [t.kind for t in a.tubes]
    ['protrusion']
    """
    return Analyzer(mesh, allow_defects=allow_defects).run(
        radii=radii, relative_radii=relative_radii, params=params, progress=progress
    )


def bubble(mesh: Mesh, vertex: int, radius: float) -> Bubble:
    """The bubble of ``mesh`` at ``vertex`` with ``radius`` (see :class:`Bubble`).

    Works on any mesh, closed or not (open loops have ``closed=False``).

    Examples
    --------
    >>> import trimesh
    >>> s = trimesh.creation.icosphere(subdivisions=4)
    >>> b = bubble(Mesh(s.vertices, s.faces), 0, 0.5)
    >>> len(b.loops), b.loops[0].closed
    (1, True)
    """
    an = Analyzer(mesh, allow_defects=True)
    return an.bubble(vertex, radius)


__all__ += ["MeshError"]
