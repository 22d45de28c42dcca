"""The smart object as JSON for the page, and back: the page edits JSON, Python writes XML.

The browser never writes XML itself: it sends the object as JSON, :func:`object_from_json`
builds the :class:`~handhold.smartobject.SmartObject` (every dataclass checks its values),
and the server writes it with the canonical writer (``SmartObject.to_xml``). Field names
are those of the dataclasses (snake_case, SI units); a motion carries ``"type"``
(``rotate``, ``translate`` or ``keyframes``). A mistake is a :class:`JsonFieldError` whose
message starts with the JSON path of the item at fault (``grasp_regions[0].params[1]``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Final

from handhold.grasp import GraspParams
from handhold.smartobject import (
    Animation,
    Behaviour,
    Features,
    FeatureSection,
    FeatureTube,
    FieldError,
    Geometry,
    GraspParamSet,
    GraspRegionSpec,
    HandTarget,
    Key,
    Keyframes,
    Node,
    Position,
    Property,
    Rotate,
    Slot,
    SmartObject,
    Translate,
    TubeEndInfo,
)

__all__ = [
    "JsonFieldError",
    "object_from_json",
    "object_to_json",
    "param_set_from_json",
    "param_set_to_json",
]

_MOTIONS: Final[dict[str, type]] = {
    "rotate": Rotate,
    "translate": Translate,
    "keyframes": Keyframes,
}
_MOTION_NAMES: Final = {cls: name for name, cls in _MOTIONS.items()}

# For each dataclass, the fields that hold other dataclasses: a class (one item), a
# one-item list of a class (a list of them), or "motion" (a tagged union).
_NESTED: Final[dict[type, dict[str, Any]]] = {
    SmartObject: {
        "geometry": Geometry,
        "features": Features,
        "nodes": [Node],
        "grasp_regions": [GraspRegionSpec],
        "positions": [Position],
        "hand_targets": [HandTarget],
        "animations": [Animation],
        "properties": [Property],
        "slots": [Slot],
        "behaviours": [Behaviour],
    },
    Features: {"tubes": [FeatureTube]},
    FeatureTube: {"ends": [TubeEndInfo], "sections": [FeatureSection]},
    GraspRegionSpec: {"params": [GraspParamSet]},
    Animation: {"motion": "motion"},
    Keyframes: {"keys": [Key]},
}
# Fields that are not data (where the object was read from).
_SKIPPED: Final = {"source"}


class JsonFieldError(ValueError):
    """The page sent an object that cannot be built; the message names the JSON path."""


def _plain(value: Any) -> Any:
    if isinstance(value, GraspParamSet):
        # The page sees one flat set: its name and hands beside every GraspParams field.
        return {"name": value.name, "hands": list(value.hands), **_plain(value.params)}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out: dict[str, Any] = {}
        if type(value) in _MOTION_NAMES:
            out["type"] = _MOTION_NAMES[type(value)]
        for f in dataclasses.fields(value):
            if f.name not in _SKIPPED:
                out[f.name] = _plain(getattr(value, f.name))
        return out
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{value!r} has no JSON form")
    return value


def object_to_json(obj: SmartObject) -> dict[str, Any]:
    """The smart object as plain JSON values (dicts, lists, numbers, strings, None).

    Examples
    --------
    >>> from handhold.smartobject import Features, Geometry
    >>> so = SmartObject("Cup", Geometry("cup.obj"), Features(0, 0, 0.0, (0.01,)))
    >>> object_to_json(so)["geometry"]
    {'mesh': 'cup.obj', 'unit': 'm', 'up': '+Y'}
    >>> object_from_json(object_to_json(so)) == so
    True
    """
    out: dict[str, Any] = _plain(obj)
    return out


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def _param_set(data: Any, where: str) -> GraspParamSet:
    if not isinstance(data, dict):
        raise JsonFieldError(f"{where}: expected an object, got {type(data).__name__}")
    known = {f.name for f in dataclasses.fields(GraspParams)}
    unknown = sorted(set(data) - known - {"name", "hands"})
    if unknown:
        raise JsonFieldError(
            f"{where}: unknown field {unknown[0]!r}; a parameter set has name, hands, "
            + ", ".join(sorted(known))
        )
    if "name" not in data:
        raise JsonFieldError(f"{where}: missing field 'name' (GraspParamSet)")
    params = {k: _tuples(v) for k, v in data.items() if k in known}
    try:
        return GraspParamSet.of(data["name"], hands=tuple(data.get("hands", ("right",))), **params)
    except (TypeError, ValueError) as exc:
        raise JsonFieldError(f"{where}: {exc}") from None


def _build(cls: type, data: Any, where: str) -> Any:
    if cls is GraspParamSet:
        return _param_set(data, where)
    if not isinstance(data, dict):
        raise JsonFieldError(f"{where}: expected an object, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)} - _SKIPPED
    unknown = sorted(set(data) - names - ({"type"} if cls in _MOTION_NAMES else set()))
    if unknown:
        raise JsonFieldError(
            f"{where}: unknown field {unknown[0]!r}; {cls.__name__} has {', '.join(sorted(names))}"
        )
    missing = [
        f.name
        for f in dataclasses.fields(cls)
        if f.name not in data
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise JsonFieldError(f"{where}: missing field {missing[0]!r} ({cls.__name__})")
    nested = _NESTED.get(cls, {})
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        if name == "type" and cls in _MOTION_NAMES:
            continue
        spec = nested.get(name)
        here = f"{where}.{name}"
        if spec is None:
            kwargs[name] = _tuples(value)
        elif spec == "motion":
            kwargs[name] = _motion(value, here)
        elif isinstance(spec, list):
            if not isinstance(value, list):
                raise JsonFieldError(f"{here}: expected a list, got {type(value).__name__}")
            items = [_build(spec[0], v, f"{here}[{i}]") for i, v in enumerate(value)]
            kwargs[name] = items if cls is SmartObject else tuple(items)
        else:
            kwargs[name] = _build(spec, value, here)
    try:
        return cls(**kwargs)
    except FieldError as exc:
        raise JsonFieldError(f"{where}: {exc}") from None
    except (TypeError, ValueError) as exc:
        # A value of the wrong shape that a check let through (a string for a list ...).
        raise JsonFieldError(f"{where}: {exc}") from None


def _motion(data: Any, where: str) -> Any:
    kind = data.get("type") if isinstance(data, dict) else None
    if kind not in _MOTIONS:
        raise JsonFieldError(
            f"{where}: expected a motion with type rotate, translate or keyframes, got {kind!r}"
        )
    return _build(_MOTIONS[kind], data, where)


def object_from_json(data: Any) -> SmartObject:
    """The smart object the page sent (see :func:`object_to_json`).

    Raises
    ------
    JsonFieldError
        Naming the JSON path of the first bad item.
    """
    obj: SmartObject = _build(SmartObject, data, "object")
    return obj


def param_set_to_json(params: GraspParamSet) -> dict[str, Any]:
    """One parameter set as the page edits it: name, hands and every GraspParams field."""
    out: dict[str, Any] = _plain(params)
    return out


def param_set_from_json(data: Any) -> GraspParamSet:
    """One grasp parameter set (the live preview's request).

    Raises
    ------
    JsonFieldError
    """
    return _param_set(data, "params")
