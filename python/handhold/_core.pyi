"""Type stub of the compiled Rust module (crates/handhold-py)."""

from typing import Any, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

__version__: str
__all__ = [
    "Analyzer",
    "Sdf",
    "__version__",
    "body_matrices",
    "classify_touch",
    "distance_matrix",
    "grasp",
    "grasp_many",
    "hand_segments",
    "merge_tree",
    "plumber_defaults",
    "segment_distance",
    "segment_distances",
    "signed_distance",
    "solve_arms",
    "solve_legs",
]

# PyO3 classes: final (no subclassing), built by __new__.
@final
class Analyzer:
    def __new__(cls, vertices: npt.NDArray[np.float64], faces: npt.NDArray[np.int64]) -> Self: ...
    @property
    def diagonal(self) -> float: ...
    def check(self) -> dict[str, Any]: ...
    def bubble(self, centre: list[float], radius: float, seeds: list[int]) -> dict[str, Any]: ...
    def classify(
        self, radius: float
    ) -> tuple[npt.NDArray[np.uint32], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def start(
        self,
        *,
        max_loop_factor: float,
        seed_loop_ratio: float,
        min_seed_cluster: int,
        growth_factor: float,
        max_steps: int,
        min_length_factor: float,
        sample_spacing_factor: float,
        end_refinements: int,
        max_section_aspect: float,
    ) -> None: ...
    def run_scale(self, radius: float, scale_index: int) -> dict[str, Any]: ...
    def finish(self) -> dict[str, Any]: ...

def plumber_defaults() -> dict[str, float | int]: ...

def grasp(
    hand: dict[str, Any],
    region_segments: npt.NDArray[np.float64],
    region_radii: npt.NDArray[np.float64],
    params: dict[str, Any],
    obstacle: Sdf | None = None,
) -> dict[str, Any]: ...
def grasp_many(
    requests: list[
        tuple[
            dict[str, Any],
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
            dict[str, Any],
            Sdf | None,
        ]
    ],
) -> list[dict[str, Any] | str]: ...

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
