"""Array aliases for annotations, defined once for the whole package.

``FloatArray`` is ``(…) float64`` (coordinates, radii, angles), ``IndexArray`` ``(…)
int64`` (vertex and face indices, labels) and ``BoolArray`` a mask; docstrings still give
each array's shape.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["BoolArray", "FloatArray", "IndexArray"]

FloatArray = npt.NDArray[np.float64]
IndexArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
