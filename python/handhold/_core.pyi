"""Type stub of the compiled Rust module (crates/handhold-py)."""

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

class Analyzer:
    def __init__(self, vertices: npt.NDArray[np.float64], faces: npt.NDArray[np.int64]) -> None: ...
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
    ) -> None: ...
    def run_scale(self, radius: float, scale_index: int) -> dict[str, Any]: ...
    def finish(self) -> dict[str, Any]: ...
