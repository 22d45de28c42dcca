"""The tube kinds, stop rules and neighbour kinds are defined once (handhold.kinds): the
smart-object schema's enumerations, the analysis reader and the smart-object model all
accept exactly those words."""

from __future__ import annotations

import pytest
from handhold import kinds
from handhold.smartobject import FeatureSection, FeatureTube, TubeEndInfo, schema_path
from handhold.smartobject.errors import FieldError
from lxml import etree

XS = "{http://www.w3.org/2001/XMLSchema}"


def _enumeration(type_name: str) -> tuple[str, ...]:
    tree = etree.parse(str(schema_path()))
    (simple,) = tree.iterfind(f"{XS}simpleType[@name='{type_name}']")
    return tuple(e.get("value") for e in simple.iterfind(f"{XS}restriction/{XS}enumeration"))


@pytest.mark.parametrize(
    ("type_name", "words"),
    [
        ("TubeKind", kinds.TUBE_KINDS),
        ("StopRule", kinds.STOP_RULES),
        ("NeighbourKind", kinds.NEIGHBOUR_KINDS),
    ],
)
def test_schema_enumerations_are_the_kinds(type_name: str, words: tuple[str, ...]) -> None:
    assert _enumeration(type_name) == words


def test_the_core_spells_the_words_of_kinds() -> None:
    """The core names its stop rules and neighbours itself (``EndKind::as_str``,
    ``Neighbour::as_str``): the same words, in the same order, as :mod:`handhold.kinds`."""
    from handhold import _core

    assert tuple(_core.stop_rules()) == kinds.STOP_RULES
    assert tuple(_core.neighbour_kinds()) == kinds.NEIGHBOUR_KINDS


def test_convex_kinds_are_tube_kinds() -> None:
    assert set(kinds.CONVEX_KINDS) < set(kinds.TUBE_KINDS)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (
            lambda: TubeEndInfo("sideways", "body"),
            "tube end: stop 'sideways' is not allowed; expected one of cap, body, wide, "
            "bifurcation, tube, joined, open, stalled",
        ),
        (
            lambda: TubeEndInfo("cap", "wall"),
            "tube end: touches 'wall' is not allowed; expected one of body, tube, cap, "
            "itself, nothing",
        ),
    ],
)
def test_model_refuses_other_words(build: object, message: str) -> None:
    with pytest.raises(FieldError) as info:
        build()  # type: ignore[operator]
    assert str(info.value) == message


def test_model_accepts_every_word() -> None:
    ends = [TubeEndInfo(s, t) for s in kinds.STOP_RULES for t in kinds.NEIGHBOUR_KINDS]
    assert len(ends) == len(kinds.STOP_RULES) * len(kinds.NEIGHBOUR_KINDS)
    section = FeatureSection(0, (0.0, 0.0, 0.0), 0.01, 0.06, (0.0, 0.0, 1.0))
    for kind in kinds.TUBE_KINDS:
        assert FeatureTube(0, kind, 0.02, 1.0, (ends[0], ends[0]), (section,)).kind == kind
    with pytest.raises(FieldError, match="kind 'spout' is not allowed"):
        FeatureTube(0, "spout", 0.02, 1.0, (ends[0], ends[0]), (section,))  # type: ignore[arg-type]
