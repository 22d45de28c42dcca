"""Array and tuple aliases for annotations, defined once for the whole package.

``FloatArray`` is ``(…) float64`` (coordinates, radii, angles), ``IndexArray`` ``(…)
int64`` (vertex and face indices, labels) and ``BoolArray`` a mask; docstrings still give
each array's shape. ``Vec3`` is a point or direction and ``Quat`` a unit quaternion
``(x, y, z, w)`` as plain float tuples (the smart-object model and the scene graph).
"""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
import numpy.typing as npt

__all__ = ["BoolArray", "FloatArray", "IndexArray", "Quat", "Vec3"]

FloatArray = npt.NDArray[np.float64]
IndexArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
Vec3: TypeAlias = tuple[float, float, float]
Quat: TypeAlias = tuple[float, float, float, float]
