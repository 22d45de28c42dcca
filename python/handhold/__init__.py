"""Handhold: virtual humans grasp objects the way the objects are meant to be used.

The package's front door. Shape analysis (Plumber) lives in :mod:`handhold.shape`, mesh
input in :mod:`handhold.mesh`, pictures and glTF files in :mod:`handhold.render`, and
the procedural test objects in :mod:`handhold.synthetic`.
"""

from handhold.mesh import Mesh, MeshError, MeshReport, check_mesh, load_mesh
from handhold.shape import (
    Body,
    Cap,
    PlumberParams,
    Section,
    ShapeAnalysis,
    ShapeGraph,
    Tube,
    TubeEnd,
    analyze,
)

__version__ = "0.1.0"

__all__ = [
    "Body",
    "Cap",
    "Mesh",
    "MeshError",
    "MeshReport",
    "PlumberParams",
    "Section",
    "ShapeAnalysis",
    "ShapeGraph",
    "Tube",
    "TubeEnd",
    "__version__",
    "analyze",
    "check_mesh",
    "load_mesh",
]
