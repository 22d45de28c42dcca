"""The smart object data model: typed dataclasses for every element of the format.

A :class:`SmartObject` holds the :class:`Geometry` (mesh file, unit, up axis), the moving
parts (:class:`Node`, flat, parents first), the Plumber :class:`Features` the grasp data
refers to (:class:`FeatureTube` with :class:`FeatureSection` s), the grasp regions
(:class:`GraspRegionSpec`, each with named :class:`GraspParamSet` s), standing
:class:`Position` s, :class:`HandTarget` s, :class:`Animation` s (:class:`Rotate`,
:class:`Translate` or :class:`Keyframes`), typed :class:`Property` s, :class:`Slot` s and
:class:`Behaviour` s (scripts kept as text). Build one from an analysis with
:meth:`SmartObject.from_analysis` and the ``add_*`` methods, or read one with
:func:`handhold.smartobject.load`; :func:`handhold.smartobject.save` writes it (both live
with the reader and writer in :mod:`handhold.smartobject.xmlio`, which imports this
module, never the other way round).

Two layers of checks: each dataclass checks its own values when built (a
:class:`~handhold.smartobject.errors.FieldError` naming the XML attribute), and
:meth:`SmartObject.check` checks what spans items (names unique, references resolve,
section ranges in bounds ...) and returns :class:`Issue` s, which the reader turns into
``file:line:column`` problems. Every ``add_*`` method runs both and refuses an item that
would make the object invalid.

Units are SI (metres, radians, seconds, kilograms); quaternions are ``(x, y, z, w)``; all
frames are in object space with every node at rest (see ``docs/smartobject-format.md``).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final, Literal, Protocol, TypeAlias, TypeVar, cast

import numpy as np
import numpy.typing as npt

from handhold._io import resolve_inside
from handhold._typing import Quat, Vec3
from handhold.grasp import MAX_POSTURES_LIMIT, GraspParams, GraspRegion
from handhold.kinds import NEIGHBOUR_KINDS, STOP_RULES, TUBE_KINDS, TubeKind
from handhold.smartobject.errors import FieldError, Problem, SmartObjectError

if TYPE_CHECKING:
    from handhold.mesh import Mesh
    from handhold.shape import ShapeAnalysis

__all__ = [
    "IDENTIFIER_MAX_LENGTH",
    "MAX_POSTURES_LIMIT",
    "MESH_UNIT_SCALE_M",
    "PROPERTY_UNITS",
    "QUATERNION_NORM_TOLERANCE",
    "SEED_LIMIT",
    "WELL_KNOWN_PROPERTIES",
    "Animation",
    "Behaviour",
    "FeatureSection",
    "FeatureTube",
    "Features",
    "Geometry",
    "GraspParamSet",
    "GraspRegionSpec",
    "HandTarget",
    "Issue",
    "Key",
    "Keyframes",
    "Node",
    "Position",
    "Property",
    "Rotate",
    "Slot",
    "SmartObject",
    "Translate",
    "TubeEndInfo",
]

ValueOrRange: TypeAlias = float | tuple[float, float]
Hand = Literal["left", "right"]
MeshUnit = Literal["m", "cm", "mm", "in"]
UpAxis = Literal["+Y", "+Z"]
PropertyType = Literal["string", "float", "integer", "boolean", "vec3"]
PropertyValue: TypeAlias = str | float | int | bool | Vec3


class _Named(Protocol):
    @property
    def name(self) -> str: ...


_T = TypeVar("_T")

# ---- tolerances and limits (one place) --------------------------------------------------

#: A quaternion is a rotation when its norm is 1 within this: written values keep 15+
#: digits (repr), so a normalised quaternion is within 1e-15; 1e-6 still refuses a typo.
QUATERNION_NORM_TOLERANCE: Final = 1e-6
#: An axis or facing direction shorter than this (metres or unitless) has no direction.
MIN_DIRECTION_NORM: Final = 1e-9
#: Longest name (the schema's Identifier maxLength).
IDENTIFIER_MAX_LENGTH: Final = 64
#: ``seed`` must be below this (the schema's xs:unsignedInt).
SEED_LIMIT: Final = 2**32
#: Metres per mesh-file unit.
MESH_UNIT_SCALE_M: Final[dict[str, float]] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
#: Units a free property may carry (the schema's SIUnit; "1" is a pure number).
PROPERTY_UNITS: Final = (
    "1", "m", "m2", "m3", "kg", "kg/m3", "s", "rad", "m/s", "m/s2", "rad/s",
    "N", "N.m", "Pa", "J", "W", "K",
)  # fmt: skip
#: Properties with their own element: name -> (type, unit).
WELL_KNOWN_PROPERTIES: Final[dict[str, tuple[PropertyType, str | None]]] = {
    "mass": ("float", "kg"),
    "material": ("string", None),
    "centerOfMass": ("vec3", "m"),
}

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_RELATIVE_PATH = re.compile(r"[^/\\:\s][^\\:]*\Z")
# Characters XML 1.0 cannot carry (a file holding them would not parse).
_NOT_XML = re.compile("[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")

# ---- value helpers ---------------------------------------------------------------------


def _identifier(what: str, attribute: str, name: object) -> str:
    if not isinstance(name, str) or not _IDENTIFIER.match(name):
        raise FieldError(
            attribute,
            f"{what}: {attribute} {name!r} is not a valid name; expected a letter or _ then "
            "letters, digits or _ (a name a script can use, like LeftHand)",
        )
    if len(name) > IDENTIFIER_MAX_LENGTH:
        raise FieldError(
            attribute,
            f"{what}: {attribute} {name[:20]!r}... is {len(name)} characters long; expected "
            f"at most {IDENTIFIER_MAX_LENGTH}",
        )
    return name


def _identifiers(what: str, attribute: str, names: Iterable[str]) -> tuple[str, ...]:
    if isinstance(names, str):
        raise FieldError(attribute, f"{what}: {attribute} must be a list of names, got a string")
    out = tuple(_identifier(what, attribute, n) for n in names)
    seen: set[str] = set()
    for n in out:
        if n in seen:
            raise FieldError(attribute, f"{what}: {attribute} lists {n!r} twice")
        seen.add(n)
    return out


def _optional_identifier(what: str, attribute: str, name: str | None) -> str | None:
    return None if name is None else _identifier(what, attribute, name)


def _real(what: str, attribute: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise FieldError(attribute, f"{what}: {attribute} must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise FieldError(attribute, f"{what}: {attribute} must be finite, got {x!r}")
    return x


def _positive(what: str, attribute: str, value: object) -> float:
    x = _real(what, attribute, value)
    if x <= 0:
        raise FieldError(attribute, f"{what}: {attribute} must be positive, got {x!r}")
    return x


def _vector(what: str, attribute: str, value: object, n: int) -> tuple[float, ...]:
    try:
        items = list(cast(Iterable[object], value))
    except TypeError:
        items = []
    if isinstance(value, str) or len(items) != n:
        raise FieldError(attribute, f"{what}: {attribute} must be {n} numbers, got {value!r}")
    return tuple(_real(what, attribute, x) for x in items)


def _vec3(what: str, attribute: str, value: object) -> Vec3:
    x, y, z = _vector(what, attribute, value, 3)
    return (x, y, z)


def _direction(what: str, attribute: str, value: object) -> Vec3:
    v = _vec3(what, attribute, value)
    if math.hypot(*v) < MIN_DIRECTION_NORM:
        raise FieldError(attribute, f"{what}: {attribute} {_fmt(v)} is zero; expected a direction")
    return v


def _quaternion(what: str, attribute: str, value: object) -> Quat:
    x, y, z, w = _vector(what, attribute, value, 4)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise FieldError(
            attribute,
            f"{what}: {attribute} {_fmt((x, y, z, w))} is not a unit quaternion (its norm "
            f"is {norm:.6g}); expected x y z w with norm 1 (within "
            f"{QUATERNION_NORM_TOLERANCE:g})",
        )
    return (x, y, z, w)


def _xml_text(what: str, attribute: str, text: object) -> str:
    if not isinstance(text, str):
        raise FieldError(attribute, f"{what}: {attribute} must be text, got {text!r}")
    bad = _NOT_XML.search(text)
    if bad:
        raise FieldError(
            attribute,
            f"{what}: {attribute} holds the character U+{ord(bad.group()):04X}, which an XML "
            "file cannot carry",
        )
    return text


def _choice(what: str, attribute: str, value: object, options: Sequence[str]) -> str:
    if value not in options:
        raise FieldError(
            attribute,
            f"{what}: {attribute} {value!r} is not allowed; expected one of " + ", ".join(options),
        )
    return cast(str, value)


def _integer(what: str, attribute: str, value: object, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise FieldError(attribute, f"{what}: {attribute} must be an integer, got {value!r}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        span = f"at least {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise FieldError(attribute, f"{what}: {attribute} must be {span}, got {v}")
    return v


def _fmt(v: Sequence[float]) -> str:
    return "(" + ", ".join(repr(x) for x in v) + ")"


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


# ---- geometry --------------------------------------------------------------------------


@dataclass(frozen=True)
class Geometry:
    """The mesh file and how its numbers map to object space.

    Attributes
    ----------
    mesh : str
        Path of the mesh file relative to the smart object file, with ``/`` separators.
    unit : {'m', 'cm', 'mm', 'in'}
        The unit of the numbers in the mesh file.
    up : {'+Y', '+Z'}
        The mesh file's up axis. Object space is metres, +Y up.
    """

    mesh: str
    unit: MeshUnit = "m"
    up: UpAxis = "+Y"

    def __post_init__(self) -> None:
        mesh = _xml_text("geometry", "mesh", self.mesh)
        if not _RELATIVE_PATH.match(mesh) or len(mesh) > 1024:
            raise FieldError(
                "mesh",
                f"geometry: mesh {mesh!r} is not a relative path; expected a path relative "
                "to the smart object file with / separators (no leading /, drive letter or "
                "URL scheme), e.g. meshes/wheel.obj",
            )
        _choice("geometry", "unit", self.unit, tuple(MESH_UNIT_SCALE_M))
        _choice("geometry", "up", self.up, ("+Y", "+Z"))

    @property
    def unit_scale_m(self) -> float:
        """Metres per mesh-file unit."""
        return MESH_UNIT_SCALE_M[self.unit]

    def mesh_to_object(self) -> npt.NDArray[np.float64]:
        """(4, 4) float64: mesh-file coordinates to object space (scale, then +Z up to +Y).

        Examples
        --------
        >>> Geometry("a.obj", unit="mm", up="+Z").mesh_to_object() @ [0, 0, 1000, 1]
        array([0., 1., 0., 1.])
        """
        m = np.eye(4) * self.unit_scale_m
        m[3, 3] = 1.0
        if self.up == "+Z":
            # A -90 degree turn about +X: (x, y, z) -> (x, z, -y).
            turn = np.array(
                [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0, 0, 0, 1]]
            )
            m = turn @ m
        return m


@dataclass(frozen=True)
class Node:
    """A moving part: a frame with a rest transform relative to its parent.

    Attributes
    ----------
    name : str
    parent : str or None
        The parent node's name; None for a node attached to the object itself.
    position : (float, float, float)
        Rest position relative to the parent, metres.
    rotation : (float, float, float, float)
        Rest rotation relative to the parent, unit quaternion x y z w.
    faces : tuple of (int, int)
        The mesh faces the part carries, as half-open ranges ``(start, stop)``.
    """

    name: str
    parent: str | None = None
    position: Vec3 = (0.0, 0.0, 0.0)
    rotation: Quat = (0.0, 0.0, 0.0, 1.0)
    faces: tuple[tuple[int, int], ...] = ()

    def __post_init__(self) -> None:
        what = f"node {self.name!r}"
        _identifier("node", "name", self.name)
        _optional_identifier(what, "parent", self.parent)
        _set(self, "position", _vec3(what, "position", self.position))
        _set(self, "rotation", _quaternion(what, "rotation", self.rotation))
        ranges = []
        for r in self.faces:
            a, b = (int(x) for x in r)
            if not 0 <= a < b:
                raise FieldError(
                    "faces",
                    f"{what}: face range {a}:{b} is empty or negative; expected "
                    "START:STOP with 0 <= START < STOP",
                )
            ranges.append((a, b))
        _set(self, "faces", tuple(ranges))


# ---- features --------------------------------------------------------------------------


@dataclass(frozen=True)
class FeatureSection:
    """A cross-section of a tube (see :class:`handhold.shape.Section`), in object space.

    Attributes
    ----------
    index : int
        Position along the tube, from end 0.
    centre : (float, float, float)
        Metres.
    radius_m : float
    perimeter_m : float
    axis : (float, float, float)
        Unit tangent of the skeleton, towards end 1 (may be zero for a one-section tube).
    is_medial : bool
    """

    index: int
    centre: Vec3
    radius_m: float
    perimeter_m: float
    axis: Vec3
    is_medial: bool = False

    def __post_init__(self) -> None:
        what = f"section {self.index}"
        _set(self, "index", _integer(what, "index", self.index, 0))
        _set(self, "centre", _vec3(what, "centre", self.centre))
        _set(self, "radius_m", _positive(what, "radius", self.radius_m))
        perimeter = _real(what, "perimeter", self.perimeter_m)
        if perimeter < 0:
            raise FieldError("perimeter", f"{what}: perimeter must be >= 0, got {perimeter!r}")
        _set(self, "perimeter_m", perimeter)
        _set(self, "axis", _vec3(what, "axis", self.axis))
        _set(self, "is_medial", bool(self.is_medial))


@dataclass(frozen=True)
class TubeEndInfo:
    """How one end of a tube stopped and what it touches (see :class:`handhold.shape.TubeEnd`)."""

    stop: str
    touches: str
    touches_id: int = -1

    def __post_init__(self) -> None:
        _choice("tube end", "stop", self.stop, STOP_RULES)
        _choice("tube end", "touches", self.touches, NEIGHBOUR_KINDS)
        _set(self, "touches_id", _integer("tube end", "touchesId", self.touches_id, -(2**62)))


@dataclass(frozen=True)
class FeatureTube:
    """A tube of the analysis, as the smart object keeps it.

    Attributes
    ----------
    id : int
        The tube's id in the analysis; grasp regions refer to it.
    kind : {'protrusion', 'handle', 'tunnel', 'well'}
    scale_radius_m : float
        The sphere radius that found it.
    convexity : float
    ends : (TubeEndInfo, TubeEndInfo)
    sections : tuple of FeatureSection
        From end 0 to end 1, numbered 0, 1, ...
    """

    id: int
    kind: TubeKind
    scale_radius_m: float
    convexity: float
    ends: tuple[TubeEndInfo, TubeEndInfo]
    sections: tuple[FeatureSection, ...]

    def __post_init__(self) -> None:
        what = f"tube {self.id}"
        _set(self, "id", _integer(what, "id", self.id, 0))
        _choice(what, "kind", self.kind, TUBE_KINDS)
        _set(self, "scale_radius_m", _positive(what, "scaleRadius", self.scale_radius_m))
        _set(self, "convexity", _real(what, "convexity", self.convexity))
        ends = tuple(self.ends)
        if len(ends) != 2:
            raise FieldError("end", f"{what}: expected 2 ends, got {len(ends)}")
        _set(self, "ends", ends)
        sections = tuple(self.sections)
        if not sections:
            raise FieldError("section", f"{what}: expected at least one section")
        _set(self, "sections", sections)

    @property
    def centres(self) -> npt.NDArray[np.float64]:
        """(k, 3) float64: the section centres, end 0 first."""
        return np.array([s.centre for s in self.sections], dtype=np.float64).reshape(-1, 3)


@dataclass(frozen=True)
class Features:
    """The Plumber output a smart object refers to.

    Attributes
    ----------
    n_vertices, n_faces : int
        Of the mesh it was run on.
    diagonal_m : float
        Bounding-box diagonal of that mesh.
    radii_m : tuple of float
        The sphere radii used, as run (ascending for :func:`handhold.analyze`).
    tubes : tuple of FeatureTube
    """

    n_vertices: int
    n_faces: int
    diagonal_m: float
    radii_m: tuple[float, ...]
    tubes: tuple[FeatureTube, ...] = ()

    def __post_init__(self) -> None:
        _set(self, "n_vertices", _integer("features", "nVertices", self.n_vertices, 0))
        _set(self, "n_faces", _integer("features", "nFaces", self.n_faces, 0))
        d = _real("features", "diagonal", self.diagonal_m)
        if d < 0:
            raise FieldError("diagonal", f"features: diagonal must be >= 0, got {d!r}")
        _set(self, "diagonal_m", d)
        _set(self, "radii_m", tuple(_positive("features", "radii", r) for r in self.radii_m))
        _set(self, "tubes", tuple(self.tubes))

    def tube(self, tube_id: int) -> FeatureTube:
        """The tube with id ``tube_id``.

        Raises
        ------
        KeyError
            If there is none.
        """
        for t in self.tubes:
            if t.id == tube_id:
                return t
        raise KeyError(f"no tube {tube_id}; the features have tubes {_list_ids(self)}")

    @classmethod
    def from_analysis(cls, analysis: ShapeAnalysis) -> Features:
        """The features of ``analysis`` (every tube with every section; no loop points or
        face labels)."""
        tubes = tuple(
            FeatureTube(
                id=t.id,
                kind=t.kind,
                scale_radius_m=float(t.scale_radius_m),
                convexity=float(t.convexity),
                ends=(
                    TubeEndInfo(t.ends[0].stop, t.ends[0].touches, int(t.ends[0].touches_id)),
                    TubeEndInfo(t.ends[1].stop, t.ends[1].touches, int(t.ends[1].touches_id)),
                ),
                sections=tuple(
                    FeatureSection(
                        index=s.index,
                        centre=_vec3("section", "centre", [float(x) for x in s.centre]),
                        radius_m=float(s.radius_m),
                        perimeter_m=float(s.perimeter_m),
                        axis=_vec3("section", "axis", [float(x) for x in s.axis]),
                        is_medial=bool(s.is_medial),
                    )
                    for s in t.sections
                ),
            )
            for t in analysis.tubes
        )
        return cls(
            n_vertices=int(analysis.n_vertices),
            n_faces=int(analysis.n_faces),
            diagonal_m=float(analysis.diagonal_m),
            radii_m=tuple(float(r) for r in analysis.radii_m),
            tubes=tubes,
        )


def _list_ids(features: Features) -> str:
    ids = [str(t.id) for t in features.tubes]
    return ", ".join(ids) if ids else "none"


# ---- grasp regions ---------------------------------------------------------------------


#: The XML name (attribute or child element of ``<graspParams>``) of each
#: :class:`~handhold.grasp.GraspParams` field: the reader, the writer and the error
#: locations use it.
GRASP_PARAM_XML: Final[dict[str, str]] = {
    "wrist_position": "wristPosition",
    "wrist_roll_rad": "wristRoll",
    "wrist_tilt_rad": "wristTilt",
    "spread_rad": "spread",
    "touch_tolerance_m": "touchTolerance",
    "thumb": "thumb",
    "fingers": "fingers",
    "max_postures": "maxPostures",
    "seed": "seed",
    "depth": "depth",
    "grasp_type": "graspType",
}
_GRASP_FIELD = re.compile(r"GraspParams\.(\w+) (.*)", re.S)


@dataclass(frozen=True)
class GraspParamSet:
    """One named set of grasp parameters and the hands it is for.

    Attributes
    ----------
    name : str
        Unique within its region.
    hands : tuple of {'left', 'right'}
    params : handhold.grasp.GraspParams
        The parameters, checked by :class:`~handhold.grasp.GraspParams` itself (the one
        validator); default ``GraspParams()``. :meth:`of` builds one from keywords with
        the refusal naming the XML attribute.

    Examples
    --------
    >>> GraspParamSet.of("pour", wrist_position=(0.4, 0.6)).params.wrist_position
    (0.4, 0.6)
    >>> try:
    ...     GraspParamSet.of("g", wrist_position=1.5)
    ... except FieldError as e:
    ...     print(e.attribute, "|", str(e).removeprefix("graspParams 'g': "))
    wristPosition | wristPosition must lie in [0, 1] (fraction of the region), got 1.5
    """

    name: str
    hands: tuple[Hand, ...] = ("right",)
    params: GraspParams = field(default_factory=GraspParams)

    def __post_init__(self) -> None:
        what = f"graspParams {self.name!r}"
        _identifier("graspParams", "name", self.name)
        hands = tuple(self.hands)
        if not hands:
            raise FieldError("hands", f"{what}: hands is empty; expected left, right or both")
        for h in hands:
            _choice(what, "hands", h, ("left", "right"))
        if len(set(hands)) != len(hands):
            raise FieldError("hands", f"{what}: hands lists {hands[0]!r} twice")
        _set(self, "hands", hands)
        if not isinstance(self.params, GraspParams):
            raise FieldError(
                "graspParams", f"{what}: params must be a GraspParams, got {self.params!r}"
            )
        # The file format's own limit (the schema's xs:unsignedInt), below GraspParams'.
        _integer(what, "seed", self.params.seed, 0, SEED_LIMIT - 1)

    @classmethod
    def of(cls, name: str, *, hands: Sequence[Hand] = ("right",), **params: Any) -> GraspParamSet:
        """A set of ``GraspParams(**params)``; a refused value is a
        :class:`~handhold.smartobject.errors.FieldError` naming its XML attribute."""
        try:
            grasp_params = GraspParams(**params)
        except ValueError as exc:
            m = _GRASP_FIELD.match(str(exc))
            if m is None or m[1] not in GRASP_PARAM_XML:
                raise
            xml = GRASP_PARAM_XML[m[1]]
            raise FieldError(xml, f"graspParams {name!r}: {xml} {m[2]}") from None
        return cls(name, tuple(hands), grasp_params)

    def to_grasp_params(self) -> GraspParams:
        """The :class:`~handhold.grasp.GraspParams` for :func:`handhold.grasp.grasp`."""
        return self.params

    @classmethod
    def from_grasp_params(
        cls, name: str, params: GraspParams, *, hands: Sequence[Hand] = ("right",)
    ) -> GraspParamSet:
        """A named set holding ``params``."""
        return cls(name=name, hands=tuple(hands), params=params)


@dataclass(frozen=True)
class GraspRegionSpec:
    """A grasp region as the designer gave it: sections ``start:stop`` of one tube.

    Attributes
    ----------
    name : str
    tube : int
        A tube id of the features.
    sections : (int, int)
        ``start:stop``, stop excluded (a Python slice), at least two sections.
    params : tuple of GraspParamSet
        At least one.
    node : str or None
        The part the region moves with (None: the object).
    activities : tuple of str
        What the region is for (``turn``, ``carry``, ``pour`` ...).
    regrip_rad : float or None
        For a region that looks the same all the way round its node's turn (a wheel's
        rim): a hand holding it follows the turn over this angle at most, then lets go and
        takes hold again that angle back, as people turn a wheel hand over hand (None: the
        hand follows the whole turn).
    regrip_phase : float
        Where in that window (a fraction, 0 its start) the rest place lies: hands with
        different phases re-grip at different moments (one always holds).
    """

    name: str
    tube: int
    sections: tuple[int, int]
    params: tuple[GraspParamSet, ...]
    node: str | None = None
    activities: tuple[str, ...] = ()
    regrip_rad: float | None = None
    regrip_phase: float = 0.0

    def __post_init__(self) -> None:
        what = f"graspRegion {self.name!r}"
        _identifier("graspRegion", "name", self.name)
        _set(self, "tube", _integer(what, "tube", self.tube, 0))
        a, b = _vector(what, "sections", self.sections, 2)
        if a != int(a) or b != int(b):
            raise FieldError("sections", f"{what}: sections must be integers START:STOP")
        _set(self, "sections", (int(a), int(b)))
        params = tuple(self.params)
        if not params:
            raise FieldError(None, f"{what}: expected at least one graspParams set")
        _set(self, "params", params)
        _optional_identifier(what, "node", self.node)
        _set(self, "activities", _identifiers(what, "activities", self.activities))
        if self.regrip_rad is not None:
            _set(self, "regrip_rad", _positive(what, "regrip", self.regrip_rad))
        phase = _real(what, "regripPhase", self.regrip_phase)
        if not 0.0 <= phase <= 1.0:
            raise FieldError("regripPhase", f"{what}: regripPhase must be in [0, 1], got {phase!r}")
        _set(self, "regrip_phase", phase)

    def param_set(self, name: str) -> GraspParamSet:
        """The parameter set called ``name``.

        Raises
        ------
        KeyError
        """
        for p in self.params:
            if p.name == name:
                return p
        names = ", ".join(p.name for p in self.params)
        raise KeyError(f"grasp region {self.name!r} has no parameter set {name!r} (it has {names})")


# ---- positions, hand targets -----------------------------------------------------------


@dataclass(frozen=True)
class Position:
    """Where a virtual human stands to use the object, and which way it faces.

    Attributes
    ----------
    name : str
    position : (float, float, float)
        A point on the floor, object space, metres.
    facing : (float, float, float)
        The direction to face (not necessarily unit length; never zero).
    node : str or None
        The part it moves with (None: the object).
    """

    name: str
    position: Vec3
    facing: Vec3
    node: str | None = None

    def __post_init__(self) -> None:
        what = f"position {self.name!r}"
        _identifier("position", "name", self.name)
        _set(self, "position", _vec3(what, "position", self.position))
        _set(self, "facing", _direction(what, "facing", self.facing))
        _optional_identifier(what, "node", self.node)


@dataclass(frozen=True)
class HandTarget:
    """A 6-DOF wrist frame for one hand, moving with a node.

    The frame is the hand frame of :mod:`handhold.hand` (origin at the wrist, +x distal,
    +y towards the thumb, +z dorsal), given in object space with every node at rest: the
    same frame as :attr:`handhold.grasp.GraspResult.wrist_in_object`.

    Attributes
    ----------
    name : str
    hand : {'left', 'right'}
    position : (float, float, float)
    rotation : (float, float, float, float)
        Unit quaternion x y z w.
    node : str or None
        The part it moves with (None: the object).
    region, params : str or None
        The grasp region (and its parameter set) this target prepares.
    """

    name: str
    hand: Hand
    position: Vec3
    rotation: Quat = (0.0, 0.0, 0.0, 1.0)
    node: str | None = None
    region: str | None = None
    params: str | None = None

    def __post_init__(self) -> None:
        what = f"handTarget {self.name!r}"
        _identifier("handTarget", "name", self.name)
        _choice(what, "hand", self.hand, ("left", "right"))
        _set(self, "position", _vec3(what, "position", self.position))
        _set(self, "rotation", _quaternion(what, "rotation", self.rotation))
        _optional_identifier(what, "node", self.node)
        _optional_identifier(what, "region", self.region)
        _optional_identifier(what, "params", self.params)
        if self.params is not None and self.region is None:
            raise FieldError(
                "params", f"{what}: params {self.params!r} needs a region; add region=..."
            )


# ---- animations ------------------------------------------------------------------------


@dataclass(frozen=True)
class Rotate:
    """Turn by ``angle_rad`` about ``axis`` (node frame, through its origin), at a constant rate."""

    axis: Vec3
    angle_rad: float

    def __post_init__(self) -> None:
        _set(self, "axis", _direction("rotate", "axis", self.axis))
        _set(self, "angle_rad", _real("rotate", "angle", self.angle_rad))


@dataclass(frozen=True)
class Translate:
    """Slide by ``distance_m`` along ``axis`` (node frame), at a constant rate."""

    axis: Vec3
    distance_m: float

    def __post_init__(self) -> None:
        _set(self, "axis", _direction("translate", "axis", self.axis))
        _set(self, "distance_m", _real("translate", "distance", self.distance_m))


@dataclass(frozen=True)
class Key:
    """An offset from the node's rest transform at ``time_s`` seconds after the start."""

    time_s: float
    position: Vec3 = (0.0, 0.0, 0.0)
    rotation: Quat = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        t = _real("key", "time", self.time_s)
        if t < 0:
            raise FieldError("time", f"key: time must be >= 0, got {t!r}")
        _set(self, "time_s", t)
        _set(self, "position", _vec3("key", "position", self.position))
        _set(self, "rotation", _quaternion("key", "rotation", self.rotation))


@dataclass(frozen=True)
class Keyframes:
    """Keys at increasing times; positions interpolate linearly, rotations by slerp."""

    keys: tuple[Key, ...]

    def __post_init__(self) -> None:
        keys = tuple(self.keys)
        if not keys:
            raise FieldError("key", "keyframes: expected at least one key")
        _set(self, "keys", keys)


@dataclass(frozen=True)
class Animation:
    """A named motion of one node, lasting ``duration_s`` seconds.

    Attributes
    ----------
    name : str
    node : str
    duration_s : float
    motion : Rotate, Translate or Keyframes
        Relative to the node's rest transform, in the node's frame.
    """

    name: str
    node: str
    duration_s: float
    motion: Rotate | Translate | Keyframes

    def __post_init__(self) -> None:
        what = f"animation {self.name!r}"
        _identifier("animation", "name", self.name)
        _identifier(what, "node", self.node)
        _set(self, "duration_s", _positive(what, "duration", self.duration_s))
        if not isinstance(self.motion, Rotate | Translate | Keyframes):
            raise FieldError(None, f"{what}: motion must be Rotate, Translate or Keyframes")


# ---- properties, slots, behaviours -----------------------------------------------------


def _infer_type(value: object) -> PropertyType:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int | np.integer):
        return "integer"
    if isinstance(value, float | np.floating):
        return "float"
    if isinstance(value, str):
        return "string"
    return "vec3"


@dataclass(frozen=True)
class Property:
    """A typed attribute of the object (weight, material, any key-value).

    Attributes
    ----------
    name : str
        ``mass`` (float, kg), ``material`` (string) and ``centerOfMass`` (vec3, m) are
        well known (:data:`WELL_KNOWN_PROPERTIES`); any other name is free.
    value : str, float, int, bool or (float, float, float)
    type : {'string', 'float', 'integer', 'boolean', 'vec3'} or None
        None infers it from ``value``.
    unit : str or None
        For numbers: one of :data:`PROPERTY_UNITS`; well-known properties get theirs.

    Examples
    --------
    >>> Property("mass", 2).value, Property("mass", 2).unit
    (2.0, 'kg')
    """

    name: str
    value: PropertyValue
    type: PropertyType | None = None
    unit: str | None = None

    def __post_init__(self) -> None:
        what = f"property {self.name!r}"
        _identifier("property", "name", self.name)
        ptype = self.type if self.type is not None else _infer_type(self.value)
        _choice(what, "type", ptype, ("string", "float", "integer", "boolean", "vec3"))
        unit = self.unit
        known = WELL_KNOWN_PROPERTIES.get(self.name)
        if known is not None:
            ktype, kunit = known
            if self.type is None and ktype == "float" and ptype == "integer":
                ptype = "float"
            if ptype != ktype:
                raise FieldError(
                    "type", f"{what}: must be of type {ktype}, got {ptype} ({self.value!r})"
                )
            if unit is None:
                unit = kunit
            if unit != kunit:
                raise FieldError(
                    "unit",
                    f"{what}: unit must be {kunit or 'none'}, got {unit!r} (Handhold "
                    "files are in SI units: metres, radians, seconds, kilograms)",
                )
        elif unit is not None:
            if ptype not in ("float", "integer", "vec3"):
                raise FieldError("unit", f"{what}: a {ptype} property has no unit")
            _choice(what, "unit", unit, PROPERTY_UNITS)
        value: PropertyValue
        v = self.value
        if ptype == "string":
            value = _xml_text(what, "value", v)
            if self.name == "material" and not value:
                raise FieldError("value", f"{what}: material must not be empty")
        elif ptype == "float":
            value = _real(what, "value", v)
            if self.name == "mass" and value <= 0:
                raise FieldError("value", f"{what}: mass must be positive, got {value!r}")
        elif ptype == "integer":
            value = _integer(what, "value", v, -(2**63), 2**63 - 1)
        elif ptype == "boolean":
            if not isinstance(v, bool | np.bool_):
                raise FieldError("value", f"{what}: expected true or false, got {v!r}")
            value = bool(v)
        else:
            value = _vec3(what, "value", v)
        _set(self, "type", ptype)
        _set(self, "unit", unit)
        _set(self, "value", value)


@dataclass(frozen=True)
class Slot:
    """A place for one user at a time.

    Attributes
    ----------
    name : str
    positions : tuple of str
        The positions it is entered from (several entrances allowed).
    hand_targets : tuple of str
        The hand targets its user takes.
    activities : tuple of str
        What it offers (``turn``, ``drink`` ...).
    """

    name: str
    positions: tuple[str, ...] = ()
    hand_targets: tuple[str, ...] = ()
    activities: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        what = f"slot {self.name!r}"
        _identifier("slot", "name", self.name)
        _set(self, "positions", _identifiers(what, "positions", self.positions))
        _set(self, "hand_targets", _identifiers(what, "handTargets", self.hand_targets))
        _set(self, "activities", _identifiers(what, "activities", self.activities))


@dataclass(frozen=True)
class Behaviour:
    """A named script kept as text (the interpreter is the animation work's).

    Attributes
    ----------
    name : str
    script : str
        Kept exactly, whitespace included.
    activity : str or None
    """

    name: str
    script: str
    activity: str | None = None

    def __post_init__(self) -> None:
        what = f"behaviour {self.name!r}"
        _identifier("behaviour", "name", self.name)
        _xml_text(what, "script", self.script)
        _optional_identifier(what, "activity", self.activity)


# ---- cross-item checks -----------------------------------------------------------------


@dataclass(frozen=True)
class Issue:
    """A mistake that spans items, found by :meth:`SmartObject.check`.

    Attributes
    ----------
    element : str
        The XML element at fault (``handTarget``, ``section`` ...).
    key : tuple of str
        Identifies the element among its kind: its name, or (region, params name) for a
        ``graspParams``, (tube id,) for a ``tube``, (tube id, index) for a ``section``,
        (animation, key index) for a ``key``; () for ``geometry`` and ``features``.
    message : str
    attribute : str or None
        The attribute at fault.
    occurrence : int
        Which of several elements with the same key (0: the first), for duplicates.
    first : (str, tuple of str) or None
        For a duplicate: the element and key of the first one, so that the reader can say
        where it is.
    """

    element: str
    key: tuple[str, ...]
    message: str
    attribute: str | None = None
    occurrence: int = 0
    first: tuple[str, tuple[str, ...]] | None = None


def property_element(name: str) -> str:
    """The XML element that holds property ``name``."""
    return name if name in WELL_KNOWN_PROPERTIES else "property"


_KIND_TEXT = {
    "node": "node",
    "graspRegion": "grasp region",
    "position": "position",
    "handTarget": "hand target",
    "animation": "animation",
    "property": "property",
    "slot": "slot",
    "behaviour": "behaviour",
}


def _one_of(kind: str, names: Sequence[str]) -> str:
    if names:
        return f"expected one of the object's {kind}s: {', '.join(names)}"
    return f"the object has no {kind}s"


class _Checker:
    def __init__(self, obj: SmartObject) -> None:
        self.obj = obj
        self.issues: list[Issue] = []
        self.names: dict[str, tuple[str, tuple[str, ...], str]] = {}
        self.seen_keys: dict[tuple[str, tuple[str, ...]], int] = {}

    def add(
        self,
        element: str,
        key: tuple[str, ...],
        message: str,
        attribute: str | None = None,
        occurrence: int = 0,
        first: tuple[str, tuple[str, ...]] | None = None,
    ) -> None:
        self.issues.append(Issue(element, key, message, attribute, occurrence, first))

    def occurrence(self, element: str, key: tuple[str, ...]) -> int:
        n = self.seen_keys.get((element, key), 0)
        self.seen_keys[(element, key)] = n + 1
        return n

    def name(self, element: str, name: str) -> None:
        """Register a name of the object's shared namespace."""
        key = (name,)
        occ = self.occurrence(element, key)
        if name in self.names:
            el, k, kind = self.names[name]
            self.add(
                element,
                key,
                f"duplicate name {name!r}: the {kind} {name!r} already has it; nodes, grasp "
                "regions, positions, hand targets, animations, properties, slots and "
                "behaviours share one namespace (a script says Object.Name)",
                "name",
                occ,
                (el, k),
            )
        else:
            kind = "property" if element in WELL_KNOWN_PROPERTIES else element
            self.names[name] = (element, key, _KIND_TEXT[kind])

    def node_ref(
        self, element: str, key: tuple[str, ...], what: str, node: str | None, nodes: list[str]
    ) -> None:
        if node is not None and node not in nodes:
            hint = (
                f"expected one of the nodes in <geometry>: {', '.join(nodes)}"
                if nodes
                else "the object has no nodes; add one in <geometry>, or leave out node= to "
                "attach it to the object"
            )
            self.add(element, key, f"{what}: node {node!r} does not exist; {hint}", "node")

    def run(self) -> list[Issue]:
        obj = self.obj
        nodes = [n.name for n in obj.nodes]
        self.check_nodes()
        self.check_features()
        regions = {r.name: r for r in obj.grasp_regions}
        for r in obj.grasp_regions:
            self.check_region(r, nodes)
        for p in obj.positions:
            self.name("position", p.name)
            self.node_ref("position", (p.name,), f"position {p.name!r}", p.node, nodes)
        for h in obj.hand_targets:
            self.check_hand_target(h, nodes, regions)
        for a in obj.animations:
            self.check_animation(a, nodes)
        for i, prop in enumerate(obj.properties):
            self.name(property_element(prop.name), prop.name)
            rank = _property_rank(prop.name)
            if i and rank < _property_rank(obj.properties[i - 1].name):
                self.add(
                    property_element(prop.name),
                    (prop.name,),
                    f"property {prop.name!r} is out of order: mass, material and centerOfMass "
                    "come first, in that order (use SmartObject.set_property)",
                )
        positions = [p.name for p in obj.positions]
        targets = [h.name for h in obj.hand_targets]
        for s in obj.slots:
            self.name("slot", s.name)
            for entrance in s.positions:
                if entrance not in positions:
                    self.add(
                        "slot",
                        (s.name,),
                        f"slot {s.name!r}: position {entrance!r} does not exist; "
                        + _one_of("position", positions),
                        "positions",
                    )
            for t in s.hand_targets:
                if t not in targets:
                    self.add(
                        "slot",
                        (s.name,),
                        f"slot {s.name!r}: hand target {t!r} does not exist; "
                        + _one_of("hand target", targets),
                        "handTargets",
                    )
        for b in obj.behaviours:
            self.name("behaviour", b.name)
        return self.issues

    def check_nodes(self) -> None:
        obj = self.obj
        placed: list[str] = []
        owner: list[tuple[int, int, str]] = []
        n_faces = obj.features.n_faces
        for node in obj.nodes:
            self.name("node", node.name)
            key = (node.name,)
            if node.parent is not None and node.parent not in placed:
                exists = any(n.name == node.parent for n in obj.nodes)
                why = (
                    "list parents first (SmartObject.add_node does)"
                    if exists
                    else "expected the name of another node, or no parent"
                )
                state = "comes after it" if exists else "does not exist"
                self.add("node", key, f"node {node.name!r}: parent {node.parent!r} {state}; {why}",
                         "parent")  # fmt: skip
            elif node.parent is not None and placed[-1] != node.parent:
                # Depth first: a child follows its parent or the parent's other descendants.
                last = placed[-1]
                chain = _ancestors(obj.nodes, last)
                if node.parent not in chain:
                    self.add(
                        "node",
                        key,
                        f"node {node.name!r}: nodes must be in depth-first order (each child "
                        f"right after its parent's subtree), but it follows {last!r}; build "
                        "them with SmartObject.add_node",
                        "parent",
                    )
            placed.append(node.name)
            for a, b in node.faces:
                if b > n_faces:
                    self.add(
                        "node",
                        key,
                        f"node {node.name!r}: face range {a}:{b} is out of bounds; the mesh "
                        f"has {n_faces} faces (features nFaces), expected STOP <= {n_faces}",
                        "faces",
                    )
                for oa, ob, other in owner:
                    if a < ob and oa < b:
                        self.add(
                            "node",
                            key,
                            f"node {node.name!r}: faces {a}:{b} overlap faces {oa}:{ob} of "
                            f"node {other!r}; a face belongs to one node",
                            "faces",
                        )
                owner.append((a, b, node.name))

    def check_features(self) -> None:
        ids: set[int] = set()
        for tube in self.obj.features.tubes:
            key = (str(tube.id),)
            occ = self.occurrence("tube", key)
            if tube.id in ids:
                message = f"duplicate tube id {tube.id}; expected each id once"
                self.add("tube", key, message, "id", occ, ("tube", key))
            ids.add(tube.id)
            for i, s in enumerate(tube.sections):
                if s.index != i:
                    self.add(
                        "section",
                        (str(tube.id), str(i)),
                        f"tube {tube.id}: section number {i} has index {s.index}; expected "
                        f"sections numbered 0, 1, 2 ... in order (expected {i})",
                        "index",
                    )

    def check_region(self, r: GraspRegionSpec, nodes: list[str]) -> None:
        self.name("graspRegion", r.name)
        key = (r.name,)
        what = f"graspRegion {r.name!r}"
        try:
            tube = self.obj.features.tube(r.tube)
        except KeyError:
            self.add(
                "graspRegion",
                key,
                f"{what}: tube {r.tube} does not exist; expected one of the tube ids in "
                f"<features>: {_list_ids(self.obj.features)}",
                "tube",
            )
        else:
            n = len(tube.sections)
            a, b = r.sections
            if not (0 <= a < b <= n) or b - a < 2:
                self.add(
                    "graspRegion",
                    key,
                    f"{what}: sections {a}:{b} are out of bounds for tube {r.tube}, which has "
                    f"{n} sections; expected START:STOP with 0 <= START < STOP <= {n} and at "
                    "least 2 sections",
                    "sections",
                )
        self.node_ref("graspRegion", key, what, r.node, nodes)
        names: dict[str, None] = {}
        for p in r.params:
            pkey = (r.name, p.name)
            occ = self.occurrence("graspParams", pkey)
            if p.name in names:
                self.add(
                    "graspParams",
                    pkey,
                    f"{what}: duplicate graspParams name {p.name!r}; expected each parameter "
                    "set of a region to have its own name",
                    "name",
                    occ,
                    ("graspParams", pkey),
                )
            names[p.name] = None

    def check_hand_target(
        self, h: HandTarget, nodes: list[str], regions: dict[str, GraspRegionSpec]
    ) -> None:
        self.name("handTarget", h.name)
        key = (h.name,)
        what = f"handTarget {h.name!r}"
        self.node_ref("handTarget", key, what, h.node, nodes)
        if h.region is None:
            return
        region = regions.get(h.region)
        if region is None:
            self.add(
                "handTarget",
                key,
                f"{what}: region {h.region!r} does not exist; "
                + _one_of("grasp region", list(regions)),
                "region",
            )
            return
        if h.params is None:
            return
        try:
            ps = region.param_set(h.params)
        except KeyError:
            self.add(
                "handTarget",
                key,
                f"{what}: region {h.region!r} has no graspParams {h.params!r}; expected one "
                f"of its sets: {', '.join(p.name for p in region.params)}",
                "params",
            )
            return
        if h.hand not in ps.hands:
            self.add(
                "handTarget",
                key,
                f"{what}: it is a {h.hand} hand target but graspParams {h.params!r} of "
                f"region {h.region!r} is for hands {' '.join(ps.hands)}; expected a set that "
                f"includes {h.hand}",
                "hand",
            )

    def check_animation(self, a: Animation, nodes: list[str]) -> None:
        self.name("animation", a.name)
        key = (a.name,)
        what = f"animation {a.name!r}"
        if a.node not in nodes:
            hint = (
                f"expected one of the nodes in <geometry>: {', '.join(nodes)}"
                if nodes
                else "the object has no nodes; add the moving part as a <node> in <geometry>"
            )
            self.add("animation", key, f"{what}: node {a.node!r} does not exist; {hint}", "node")
        if isinstance(a.motion, Keyframes):
            prev = -math.inf
            for i, k in enumerate(a.motion.keys):
                kkey = (a.name, str(i))
                if k.time_s <= prev:
                    self.add(
                        "key",
                        kkey,
                        f"{what}: key {i} at time {k.time_s!r} s does not come after the "
                        f"previous key ({prev!r} s); expected increasing times",
                        "time",
                    )
                if k.time_s > a.duration_s:
                    self.add(
                        "key",
                        kkey,
                        f"{what}: key {i} at time {k.time_s!r} s is after the end of the "
                        f"animation; expected a time within the duration ({a.duration_s!r} s)",
                        "time",
                    )
                prev = k.time_s


def _ancestors(nodes: Sequence[Node], name: str) -> list[str]:
    by_name = {n.name: n for n in nodes}
    out = []
    cur: str | None = name
    while cur is not None and cur in by_name and cur not in out:
        out.append(cur)
        cur = by_name[cur].parent
    return out


def _property_rank(name: str) -> int:
    order = list(WELL_KNOWN_PROPERTIES)
    return order.index(name) if name in order else len(order)


# ---- the smart object ------------------------------------------------------------------


@dataclass
class SmartObject:
    """A smart object: geometry plus what a designer said about using it.

    Attributes
    ----------
    name : str
        The object's name in scripts (``Wheel``).
    geometry : Geometry
    features : Features
    description : str or None
    nodes : list of Node
        Depth first: each node right after its parent's earlier subtree.
    grasp_regions, positions, hand_targets, animations, slots, behaviours : list
        In file order.
    properties : list of Property
        ``mass``, ``material``, ``centerOfMass`` first (in that order), then the others.
    source : Path or None
        The file it was read from (not compared).

    Examples
    --------
    >>> from handhold import synthetic, Mesh, analyze
    >>> s = synthetic.mug()
    >>> so = SmartObject.from_analysis(analyze(Mesh(s.vertices, s.faces)), name="Mug",
    ...                                mesh="mug.obj")
    >>> so.add_grasp_region("Handle", tube=0, sections=(2, 9),
    ...                     params=[GraspParamSet("power", hands=("right",))]).sections
    (2, 9)
    >>> so.set_property("mass", 0.35)
    >>> from handhold import smartobject
    >>> smartobject.from_xml(smartobject.to_xml(so)) == so
    True
    """

    name: str
    geometry: Geometry
    features: Features
    description: str | None = None
    nodes: list[Node] = field(default_factory=list)
    grasp_regions: list[GraspRegionSpec] = field(default_factory=list)
    positions: list[Position] = field(default_factory=list)
    hand_targets: list[HandTarget] = field(default_factory=list)
    animations: list[Animation] = field(default_factory=list)
    properties: list[Property] = field(default_factory=list)
    slots: list[Slot] = field(default_factory=list)
    behaviours: list[Behaviour] = field(default_factory=list)
    source: Path | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        _identifier("smartObject", "name", self.name)
        if self.description is not None:
            _xml_text("smartObject", "description", self.description)

    # ---- construction ---------------------------------------------------------------

    @classmethod
    def from_analysis(
        cls,
        analysis: ShapeAnalysis,
        *,
        name: str,
        mesh: str,
        unit: MeshUnit = "m",
        up: UpAxis = "+Y",
        description: str | None = None,
    ) -> SmartObject:
        """A smart object holding the features of ``analysis`` and nothing else yet.

        Parameters
        ----------
        analysis : ShapeAnalysis
            Plumber's result on the mesh in object space (metres, +Y up: the mesh file's
            coordinates through :meth:`Geometry.mesh_to_object`).
        name : str
        mesh : str
            The mesh file, relative to where the smart object will be saved.
        unit, up : str
            The mesh file's unit and up axis.
        description : str, optional
        """
        return cls(
            name=name,
            geometry=Geometry(mesh, unit, up),
            features=Features.from_analysis(analysis),
            description=description,
        )

    def _adding(self, items: list[_T], item: _T, index: int | None = None) -> _T:
        pos = len(items) if index is None else index
        items.insert(pos, item)
        issues = self.check()
        if issues:
            del items[pos]
            raise SmartObjectError([Problem(i.message) for i in issues])
        return item

    def add_node(
        self,
        name: str,
        *,
        parent: str | None = None,
        position: Sequence[float] = (0.0, 0.0, 0.0),
        rotation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
        faces: Sequence[tuple[int, int]] = (),
    ) -> Node:
        """Add a moving part (placed depth first after its parent's subtree).

        Raises
        ------
        SmartObjectError
            If the name is taken, the parent does not exist or a face range is out of
            bounds or overlaps another node's.
        """
        node = Node(name, parent, _vec3("node", "position", position),
                    _quaternion("node", "rotation", rotation), tuple(faces))  # fmt: skip
        index = None
        if parent is not None:
            names = [n.name for n in self.nodes]
            if parent not in names:
                raise SmartObjectError(
                    f"node {name!r}: parent {parent!r} does not exist; " + _one_of("node", names)
                )
            index = names.index(parent) + 1
            while index < len(self.nodes) and parent in _ancestors(
                self.nodes, self.nodes[index].name
            ):
                index += 1
        return self._adding(self.nodes, node, index)

    def add_grasp_region(
        self,
        name: str,
        *,
        tube: int,
        sections: tuple[int, int] | None = None,
        params: Sequence[GraspParamSet] = (),
        node: str | None = None,
        activities: Sequence[str] = (),
        regrip_rad: float | None = None,
        regrip_phase: float = 0.0,
    ) -> GraspRegionSpec:
        """Add a grasp region: sections ``start:stop`` of tube ``tube`` (default: all);
        ``regrip_rad`` / ``regrip_phase``: a rim held hand over hand (:class:`GraspRegionSpec`).

        ``params`` defaults to one set ``default`` of :class:`GraspParamSet` defaults.

        Raises
        ------
        SmartObjectError
            If the tube does not exist, the range is out of bounds, the name is taken ...
        """
        if sections is None:
            try:
                sections = (0, len(self.features.tube(tube).sections))
            except KeyError as exc:
                raise SmartObjectError(f"graspRegion {name!r}: {exc.args[0]}") from None
        ps = tuple(params) or (GraspParamSet("default"),)
        region = GraspRegionSpec(
            name, tube, sections, ps, node, tuple(activities), regrip_rad, regrip_phase
        )
        return self._adding(self.grasp_regions, region)

    def add_grasp_params(self, region: str, params: GraspParamSet) -> GraspRegionSpec:
        """Add a parameter set to an existing region; returns the updated region."""
        i = self._index(self.grasp_regions, region, "grasp region")
        old = self.grasp_regions[i]
        new = replace(old, params=(*old.params, params))
        self.grasp_regions[i] = new
        issues = self.check()
        if issues:
            self.grasp_regions[i] = old
            raise SmartObjectError([Problem(x.message) for x in issues])
        return new

    def add_position(
        self,
        name: str,
        *,
        position: Sequence[float],
        facing: Sequence[float],
        node: str | None = None,
    ) -> Position:
        """Add a standing position (a floor point and a facing direction)."""
        p = Position(name, _vec3("position", "position", position),
                     _vec3("position", "facing", facing), node)  # fmt: skip
        return self._adding(self.positions, p)

    def add_hand_target(
        self,
        name: str,
        *,
        hand: Hand,
        position: Sequence[float],
        rotation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
        node: str | None = None,
        region: str | None = None,
        params: str | None = None,
    ) -> HandTarget:
        """Add a hand target (a wrist frame in object space at rest, moving with ``node``)."""
        h = HandTarget(
            name,
            hand,
            _vec3("handTarget", "position", position),
            _quaternion("handTarget", "rotation", rotation),
            node,
            region,
            params,
        )
        return self._adding(self.hand_targets, h)

    def add_animation(
        self, name: str, *, node: str, duration_s: float, motion: Rotate | Translate | Keyframes
    ) -> Animation:
        """Add an animation of ``node``."""
        return self._adding(self.animations, Animation(name, node, duration_s, motion))

    def set_property(
        self,
        name: str,
        value: PropertyValue,
        *,
        type: PropertyType | None = None,
        unit: str | None = None,
    ) -> None:
        """Set property ``name`` (replacing it if present), keeping the canonical order."""
        prop = Property(name, value, type, unit)
        for i, p in enumerate(self.properties):
            if p.name == name:
                self.properties[i] = prop
                return
        rank = _property_rank(name)
        index = next(
            (i for i, p in enumerate(self.properties) if _property_rank(p.name) > rank),
            len(self.properties),
        )
        self._adding(self.properties, prop, index)

    def add_slot(
        self,
        name: str,
        *,
        positions: Sequence[str] = (),
        hand_targets: Sequence[str] = (),
        activities: Sequence[str] = (),
    ) -> Slot:
        """Add a slot (one user at a time)."""
        slot = Slot(name, tuple(positions), tuple(hand_targets), tuple(activities))
        return self._adding(self.slots, slot)

    def add_behaviour(self, name: str, script: str, *, activity: str | None = None) -> Behaviour:
        """Add a behaviour: a named script kept as text."""
        return self._adding(self.behaviours, Behaviour(name, script, activity))

    # ---- checks ---------------------------------------------------------------------

    def check(self) -> list[Issue]:
        """Every mistake that spans items (references, names, bounds), in file order."""
        return _Checker(self).run()

    def validate(self) -> None:
        """Raise :class:`SmartObjectError` listing every :meth:`check` issue, if any."""
        issues = self.check()
        if issues:
            raise SmartObjectError([Problem(i.message) for i in issues])

    # ---- look-ups -------------------------------------------------------------------

    @staticmethod
    def _index(items: Sequence[_Named], name: str, kind: str) -> int:
        for i, item in enumerate(items):
            if item.name == name:
                return i
        names = [x.name for x in items]
        raise KeyError(f"no {kind} {name!r}; " + _one_of(kind, names))

    def node(self, name: str) -> Node:
        """The node called ``name`` (KeyError if none)."""
        return self.nodes[self._index(self.nodes, name, "node")]

    def grasp_region(self, name: str) -> GraspRegionSpec:
        """The grasp region called ``name`` (KeyError if none)."""
        return self.grasp_regions[self._index(self.grasp_regions, name, "grasp region")]

    def position(self, name: str) -> Position:
        """The position called ``name`` (KeyError if none)."""
        return self.positions[self._index(self.positions, name, "position")]

    def hand_target(self, name: str) -> HandTarget:
        """The hand target called ``name`` (KeyError if none)."""
        return self.hand_targets[self._index(self.hand_targets, name, "hand target")]

    def animation(self, name: str) -> Animation:
        """The animation called ``name`` (KeyError if none)."""
        return self.animations[self._index(self.animations, name, "animation")]

    def slot(self, name: str) -> Slot:
        """The slot called ``name`` (KeyError if none)."""
        return self.slots[self._index(self.slots, name, "slot")]

    def behaviour(self, name: str) -> Behaviour:
        """The behaviour called ``name`` (KeyError if none)."""
        return self.behaviours[self._index(self.behaviours, name, "behaviour")]

    def get_property(self, name: str) -> Property:
        """The property called ``name`` (KeyError if none)."""
        return self.properties[self._index(self.properties, name, "property")]

    def region_capsules(self, name: str) -> GraspRegion:
        """The grasp region ``name`` as capsules for :func:`handhold.grasp.grasp`, in
        object space at rest."""
        r = self.grasp_region(name)
        tube = self.features.tube(r.tube)
        secs = tube.sections[r.sections[0] : r.sections[1]]
        chain = GraspRegion.from_polyline([s.centre for s in secs], [s.radius_m for s in secs])
        return GraspRegion(chain.segments, chain.radii, r.tube, r.sections)

    def node_chain(self, name: str) -> list[Node]:
        """The nodes from the top-level ancestor down to ``name``."""
        return [self.node(n) for n in reversed(_ancestors(self.nodes, name))]

    def iter_named(self) -> Iterator[tuple[str, str]]:
        """(kind, name) for every named member, in file order."""
        for kind, items in (
            ("node", self.nodes),
            ("graspRegion", self.grasp_regions),
            ("position", self.positions),
            ("handTarget", self.hand_targets),
            ("animation", self.animations),
            ("property", self.properties),
            ("slot", self.slots),
            ("behaviour", self.behaviours),
        ):
            for item in cast(Sequence[_Named], items):
                yield kind, item.name

    @property
    def mesh_path(self) -> Path | None:
        """The mesh file next to :attr:`source` (None for an object not read from a file).

        Raises
        ------
        handhold._io.OutsideFolderError
            If the mesh path leaves the folder of :attr:`source` (see :meth:`load_mesh`).
        """
        if self.source is None:
            return None
        return resolve_inside(
            self.source.parent, self.geometry.mesh, what=f"{self.source}: geometry mesh"
        )

    def load_mesh(
        self, base: str | os.PathLike[str] | None = None, *, allow_outside: bool = False
    ) -> Mesh:
        """The mesh in object space (metres, +Y up).

        Parameters
        ----------
        base : path-like, optional
            The folder the mesh path is relative to (default: the folder of :attr:`source`).
        allow_outside : bool, default False
            Open a mesh outside that folder. By default a mesh path that leaves it (``..``,
            an absolute path, a symbolic link to elsewhere) is refused before anything is
            opened, so a hostile file cannot make Handhold read ``/etc/passwd``.

        Raises
        ------
        MeshError
            If the file is missing or unreadable.
        handhold._io.OutsideFolderError
            If the mesh path leaves the folder and ``allow_outside`` is false.
        """
        from handhold.mesh import Mesh, load_mesh

        folder = Path(base) if base is not None else (
            self.source.parent if self.source is not None else Path(".")
        )  # fmt: skip
        where = f"{self.source}: geometry mesh" if self.source is not None else "geometry mesh"
        mesh = load_mesh(
            resolve_inside(folder, self.geometry.mesh, what=where, allow_outside=allow_outside)
        )
        m = self.geometry.mesh_to_object()
        vertices = mesh.vertices @ m[:3, :3].T + m[:3, 3]
        return Mesh(vertices, mesh.faces, mesh.path)
