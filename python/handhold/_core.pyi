"""Type stub of the compiled Rust module (crates/handhold-py)."""

from typing import Any, TypedDict, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

from handhold.kinds import NeighbourKind, StopRule

__version__: str
__all__ = [
    "Analyzer",
    "Hand",
    "InsideTest",
    "Sdf",
    "__version__",
    "absorb_slivers",
    "agd",
    "body_matrices",
    "border_loop_lengths",
    "branch_region",
    "check_plumber_param",
    "classify_touch",
    "clear_arms",
    "component",
    "convexity",
    "distance_matrix",
    "face_components",
    "face_means",
    "face_normals",
    "face_pairs",
    "faces_within",
    "genus",
    "graph_distances",
    "grasp",
    "grasp_many",
    "hand_segments",
    "limb_profile",
    "longest_edge",
    "merge_tree",
    "merge_vertices",
    "neighbour_kinds",
    "parse_floats",
    "piece_at",
    "plane_loops",
    "plumber_defaults",
    "segment_distance",
    "segment_distances",
    "signed_distance",
    "solve_arms",
    "solve_legs",
    "split_geometry",
    "split_long_edges",
    "stop_rules",
    "vertex_components",
]

class _MeshReport(TypedDict):
    """``Analyzer.check()``: the core's ``MeshReport``, field for field."""

    n_vertices: int
    n_faces: int
    n_edges: int
    boundary_edges: int
    non_manifold_edges: int
    inconsistent_edges: int
    non_manifold_vertices: int
    unreferenced_vertices: int
    degenerate_faces: int
    components: int
    euler: int
    first_boundary_edge: tuple[int, int] | None
    first_non_manifold_edge: tuple[int, int] | None
    first_inconsistent_edge: tuple[int, int] | None
    first_non_manifold_vertex: int | None
    first_degenerate_face: int | None

class _Loop(TypedDict):
    """A bubble loop or tube section (the core's ``Loop``); lengths in the mesh's unit."""

    points: npt.NDArray[np.float64]
    half_edges: npt.NDArray[np.uint32]
    faces: npt.NDArray[np.uint32]
    length: float
    barycentre: list[float]
    mean_normal: list[float]
    radius: float
    convexity: float
    closed: bool

class _Section(_Loop):
    is_medial: bool

class _Bubble(TypedDict):
    """``Analyzer.bubble()``."""

    centre: list[float]
    radius: float
    vertices: npt.NDArray[np.uint32]
    faces: npt.NDArray[np.uint32]
    loops: list[_Loop]

class _Tube(TypedDict):
    """A tube of ``Analyzer.finish()`` (the core's ``Tube``)."""

    scale_index: int
    scale_radius: float
    sections: list[_Section]
    ends: list[tuple[StopRule, int]]
    faces: npt.NDArray[np.uint32]
    cap_faces: list[npt.NDArray[np.uint32]]
    convexity: float
    seed_vertex: int

class _Analysis(TypedDict):
    """``Analyzer.finish()`` (the core's ``Analysis``); -1 for "none" in the face labels."""

    tubes: list[_Tube]
    face_tube: npt.NDArray[np.int64]
    face_body: npt.NDArray[np.int64]
    face_is_cap: npt.NDArray[np.uint8]
    n_bodies: int
    graph: list[list[tuple[NeighbourKind, int]]]
    stats: list[dict[str, float]]
    dropped_faces: list[npt.NDArray[np.uint32]]

# PyO3 classes: final (no subclassing), built by __new__.
@final
class Analyzer:
    def __new__(cls, vertices: npt.NDArray[np.float64], faces: npt.NDArray[np.int64]) -> Self: ...
    @property
    def diagonal(self) -> float: ...
    def check(self) -> _MeshReport: ...
    def bubble(self, centre: list[float], radius: float, seeds: list[int]) -> _Bubble: ...
    def classify(
        self, radius: float, params: dict[str, float]
    ) -> tuple[npt.NDArray[np.uint32], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def start(self, params: dict[str, float]) -> None: ...
    def run_scale(self, radius: float, scale_index: int) -> dict[str, float]: ...
    def finish(self) -> _Analysis: ...

def plumber_defaults() -> dict[str, float]: ...
def check_plumber_param(name: str, value: float) -> None: ...
def stop_rules() -> list[str]: ...
def neighbour_kinds() -> list[str]: ...

@final
class Hand:
    """A hand converted once from its arrays (``HandModel.to_arrays()``)."""

    def __new__(cls, arrays: dict[str, Any]) -> Self: ...

def grasp(
    hand: dict[str, Any] | Hand,
    region_segments: npt.NDArray[np.float64],
    region_radii: npt.NDArray[np.float64],
    params: dict[str, Any],
    obstacle: Sdf | None = None,
) -> dict[str, Any]: ...
def grasp_many(
    requests: list[
        tuple[
            dict[str, Any] | Hand,
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
            dict[str, Any],
            Sdf | None,
        ]
    ],
    threads: int | None = None,
) -> dict[str, Any]: ...

@final
class Sdf:
    def __new__(
        cls, origin: list[float], pitch: float, values: npt.NDArray[np.float32]
    ) -> Self: ...
    @staticmethod
    def from_mesh(
        vertices: npt.NDArray[np.float64],
        faces: npt.NDArray[np.int64],
        pitch: float,
        margin: float,
        max_nodes: int,
    ) -> Sdf: ...
    def sample(self, points: npt.NDArray[np.float64]) -> list[float]: ...
    @property
    def origin(self) -> list[float]: ...
    @property
    def pitch(self) -> float: ...
    @property
    def dims(self) -> list[int]: ...
    def values_flat(self) -> npt.NDArray[np.float32]: ...

# Exact distances (crates/handhold-py/src/field.rs).
def signed_distance(
    vertices: npt.NDArray[np.float64],
    faces: npt.NDArray[np.int64],
    points: npt.NDArray[np.float64],
) -> tuple[list[float], list[int]]: ...
def hand_segments(
    hand: dict[str, Any], angles: npt.NDArray[np.float64]
) -> list[tuple[list[float], list[float], float]]: ...

# Body splitting (crates/handhold-core/src/merge_tree.rs).
def merge_tree(
    f: npt.NDArray[np.float64],
    indptr: npt.NDArray[np.int64],
    indices: npt.NDArray[np.int64],
    min_persistence: float,
) -> tuple[npt.NDArray[np.int64], list[tuple[int, float]]]: ...

# Kernels of the passes after the sweep (crates/handhold-core/src/parts.rs).
def agd(
    indptr: npt.NDArray[np.int64],
    indices: npt.NDArray[np.int64],
    weights: npt.NDArray[np.float64],
    n_sources: int,
) -> npt.NDArray[np.float64]: ...
def component(
    indptr: npt.NDArray[np.int64],
    indices: npt.NDArray[np.int64],
    mask: npt.NDArray[np.bool_],
    start: int,
) -> npt.NDArray[np.bool_]: ...
def face_pairs(
    faces: npt.NDArray[np.int64],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...
def face_normals(
    vertices: npt.NDArray[np.float64], faces: npt.NDArray[np.int64]
) -> npt.NDArray[np.float64]: ...
def face_components(faces: npt.NDArray[np.int64]) -> tuple[npt.NDArray[np.int64], int]: ...
def genus(faces: npt.NDArray[np.int64], n_vertices: int) -> int: ...
def longest_edge(vertices: npt.NDArray[np.float64], faces: npt.NDArray[np.int64]) -> float: ...
def merge_vertices(
    vertices: npt.NDArray[np.float64], faces: npt.NDArray[np.int64], digits: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...
def vertex_components(
    faces: npt.NDArray[np.int64], n_vertices: int
) -> tuple[npt.NDArray[np.int64], int]: ...

_PlaneLoop = tuple[
    npt.NDArray[np.float64], npt.NDArray[np.int64], list[float], float, float, float, float
]

def plane_loops(
    vertices: npt.NDArray[np.float64],
    faces: npt.NDArray[np.int64],
    face_ids: npt.NDArray[np.int64],
    d: npt.NDArray[np.float64],
    normals: npt.NDArray[np.float64],
) -> list[_PlaneLoop] | None: ...
def split_long_edges(
    vertices: npt.NDArray[np.float64],
    faces: npt.NDArray[np.int64],
    max_edge: float,
    max_faces: int,
    max_rounds: int,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.int64], bool]: ...
def parse_floats(text: str) -> npt.NDArray[np.float64] | None: ...
def graph_distances(
    indptr: npt.NDArray[np.int64],
    indices: npt.NDArray[np.int64],
    weights: npt.NDArray[np.float64],
    sources: npt.NDArray[np.int64],
) -> npt.NDArray[np.float64]: ...
def piece_at(
    indptr: npt.NDArray[np.int64],
    indices: npt.NDArray[np.int64],
    local_faces: npt.NDArray[np.int64],
    mask: npt.NDArray[np.bool_],
    start: int,
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]: ...
def limb_profile(
    vertices: npt.NDArray[np.float64],
    faces: npt.NDArray[np.int64],
    base: tuple[float, float, float],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.int64]] | None: ...
def faces_within(
    local_faces: npt.NDArray[np.int64], mask: npt.NDArray[np.bool_]
) -> npt.NDArray[np.bool_]: ...
def branch_region(
    indptr: npt.NDArray[np.int64],
    indices: npt.NDArray[np.int64],
    local_faces: npt.NDArray[np.int64],
    pa: npt.NDArray[np.int64],
    pb: npt.NDArray[np.int64],
    f: npt.NDArray[np.float64],
    label: npt.NDArray[np.int64],
    m: int,
    below: tuple[float, float] | None = None,
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]: ...
def border_loop_lengths(
    faces: npt.NDArray[np.int64], points: npt.NDArray[np.float64]
) -> list[float]: ...
def absorb_slivers(
    pa: npt.NDArray[np.int64],
    pb: npt.NDArray[np.int64],
    labels: npt.NDArray[np.int64],
    rounds: int,
) -> npt.NDArray[np.int64]: ...
def face_means(
    local_faces: npt.NDArray[np.int64], values: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]: ...
def convexity(
    vertices: npt.NDArray[np.float64],
    faces: npt.NDArray[np.int64],
    area: npt.NDArray[np.float64],
    sel: npt.NDArray[np.bool_],
) -> float: ...
def split_geometry(
    vertices: npt.NDArray[np.float64], faces: npt.NDArray[np.int64]
) -> tuple[
    npt.NDArray[np.int64],
    npt.NDArray[np.int64],
    npt.NDArray[np.int64],
    npt.NDArray[np.int64],
    npt.NDArray[np.float64],
    npt.NDArray[np.int64],
    npt.NDArray[np.int64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
]: ...

@final
class InsideTest:
    """A closed mesh's bounding-volume hierarchy, built once for repeated queries."""

    def __new__(cls, vertices: npt.NDArray[np.float64], faces: npt.NDArray[np.int64]) -> Self: ...
    def signed_distance(self, points: npt.NDArray[np.float64]) -> list[float]: ...

# Capsules (crates/handhold-py/src/capsule.rs).
def segment_distance(
    p0: list[float], p1: list[float], q0: list[float], q1: list[float]
) -> tuple[float, float, float]: ...
def segment_distances(
    a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def distance_matrix(
    a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]: ...
def classify_touch(
    d: npt.NDArray[np.float64], radius_sum: float | npt.NDArray[np.float64], tolerance: float
) -> npt.NDArray[np.int8]: ...
def solve_arms(
    upper_m: npt.NDArray[np.float64],
    lower_m: npt.NDArray[np.float64],
    right: npt.NDArray[np.bool_],
    wrist: npt.NDArray[np.float64],
    hand: npt.NDArray[np.float64],
    swivel_hint: npt.NDArray[np.float64],
    ranges: npt.NDArray[np.float64],
    cones: npt.NDArray[np.float64],
) -> dict[str, Any]: ...
def clear_arms(
    upper_m: npt.NDArray[np.float64],
    lower_m: npt.NDArray[np.float64],
    right: npt.NDArray[np.bool_],
    wrist: npt.NDArray[np.float64],
    hands: npt.NDArray[np.float64],
    swivel: npt.NDArray[np.float64],
    max_orientation_error: npt.NDArray[np.float64],
    arm_capsules: npt.NDArray[np.float64],
    against: npt.NDArray[np.float64],
    against_lower: npt.NDArray[np.bool_],
    to_world: npt.NDArray[np.float64],
    boxes: npt.NDArray[np.float64],
    ranges: npt.NDArray[np.float64],
    cones: npt.NDArray[np.float64],
    search: bool,
) -> dict[str, Any]: ...
def body_matrices(
    parents: npt.NDArray[np.int64],
    rest: npt.NDArray[np.float64],
    offsets: npt.NDArray[np.float64],
    rotations: npt.NDArray[np.float64],
    hips: npt.NDArray[np.float64],
    roots: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]: ...
def solve_legs(
    hip: npt.NDArray[np.float64],
    ankle: npt.NDArray[np.float64],
    forward: npt.NDArray[np.float64],
    pelvis: npt.NDArray[np.float64],
    thigh_m: npt.NDArray[np.float64],
    shank_m: npt.NDArray[np.float64],
    foot_pitch: npt.NDArray[np.float64],
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
]: ...
