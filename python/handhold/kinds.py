"""The words of Plumber's output: tube kinds, stop rules and neighbour kinds, defined once.

:mod:`handhold.shape` (the analysis and its JSON), :mod:`handhold.smartobject` (the model
and, through ``tests/unit/test_kinds.py``, the XSD's enumerations ``TubeKind``,
``StopRule`` and ``NeighbourKind``) and :mod:`handhold.synthetic` (the ground truth of the
test shapes) all import them from here. The core produces the stop rules and
neighbours and spells them itself (``EndKind::as_str`` / ``Neighbour::as_str`` and their
``WORDS`` in ``crates/handhold-core/src/plumber.rs``); ``tests/unit/test_kinds.py``
checks those words against these. A new one is added there, here and in the XSD.

Tube kinds (DESIGN §1): a convex tube has its axis inside the solid, a concave one outside.

``protrusion``
    Convex, with a capped free end (or two, for a tube that is the whole object).
``handle``
    Convex, both ends on the body (or on a ring of tubes).
``tunnel``
    Concave, open at both ends: a through-hole.
``well``
    Concave, with a bottom: a blind hole.

Stop rules, how a sweep ended: ``cap`` (no loop ahead), ``body`` (a much longer loop),
``wide`` (a loop longer than any section at that scale), ``bifurcation`` (two or more
loops), ``tube`` (faces of another tube), ``joined`` (the tube's own other end: a ring),
``open`` (a mesh boundary) and ``stalled`` (no progress, or the step guard).

Neighbour kinds, what a tube end meets in the shape graph: ``body``, ``tube``, ``cap``,
``itself`` (a ring) or ``nothing``.

Examples
--------
>>> from handhold.kinds import CONVEX_KINDS, TUBE_KINDS
>>> TUBE_KINDS
('protrusion', 'handle', 'tunnel', 'well')
>>> CONVEX_KINDS
('protrusion', 'handle')
"""

from __future__ import annotations

from typing import Final, Literal, get_args

__all__ = [
    "CONVEX_KINDS",
    "NEIGHBOUR_KINDS",
    "STOP_RULES",
    "TUBE_KINDS",
    "NeighbourKind",
    "StopRule",
    "TubeKind",
]

TubeKind = Literal["protrusion", "handle", "tunnel", "well"]
StopRule = Literal["cap", "body", "wide", "bifurcation", "tube", "joined", "open", "stalled"]
NeighbourKind = Literal["body", "tube", "cap", "itself", "nothing"]

#: Every tube kind, convex ones first.
TUBE_KINDS: Final[tuple[TubeKind, ...]] = get_args(TubeKind)
#: The kinds whose axis is inside the solid: the ones a hand can close round.
CONVEX_KINDS: Final[tuple[TubeKind, ...]] = ("protrusion", "handle")
#: Every stop rule, in the order of the core's ``EndKind``.
STOP_RULES: Final[tuple[StopRule, ...]] = get_args(StopRule)
#: Every neighbour kind, in the order of the core's ``Neighbour``.
NEIGHBOUR_KINDS: Final[tuple[NeighbourKind, ...]] = get_args(NeighbourKind)
