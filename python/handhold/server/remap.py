"""Grasp regions carried over to the tubes of a new Plumber run (the page's re-run).

A re-run with other radii numbers the tubes afresh and cuts them into other sections, so a
region's ``tube`` and ``sections`` may mean something else afterwards. The rule (decided
here; the issue is silent):

* A region is the chain of its old section centres. An old centre lies **on** a new tube
  when its distance to the new tube's skeleton (the polyline through its section centres)
  is at most the larger of the two cross-section radii there: the point is inside both
  tubes.
* The new tube is the one with the most of the region's centres on it, and it must hold
  at least :data:`MIN_OVERLAP` of them; its new range runs from the new section nearest
  the first such centre to the one nearest the last (both included, widened to two
  sections, in the tube's own order).
* A region that no new tube holds is **not dropped**: it comes back with ``tube=None``
  and a message, the page lists it, keeps it, and refuses to save until the designer
  re-attaches it to a selection or deletes it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from handhold.smartobject import Features, FeatureTube

__all__ = ["MIN_OVERLAP", "RegionRemap", "remap_regions"]

#: Share of a region's old section centres a new tube must hold to take the region.
MIN_OVERLAP: Final = 0.5


@dataclass(frozen=True)
class RegionRemap:
    """Where one region went: ``tube`` and ``sections`` on the new tubes, or None."""

    name: str
    old_tube: int
    old_sections: tuple[int, int]
    tube: int | None
    sections: tuple[int, int] | None
    overlap: float
    message: str

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "old_tube": self.old_tube,
            "old_sections": list(self.old_sections),
            "tube": self.tube,
            "sections": None if self.sections is None else list(self.sections),
            "overlap": self.overlap,
            "message": self.message,
        }


def _centres(t: FeatureTube) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    c = np.array([s.centre for s in t.sections], dtype=np.float64).reshape(-1, 3)
    r = np.array([s.radius_m for s in t.sections], dtype=np.float64)
    return c, r


def _to_polyline(
    p: npt.NDArray[np.float64], c: npt.NDArray[np.float64], r: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """For each point, its distance to the polyline ``c`` and the radius there."""
    if len(c) == 1:
        return np.linalg.norm(p - c[0], axis=1), np.full(len(p), r[0])
    a, b = c[:-1], c[1:]
    ab = b - a
    ll = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-30)
    t = np.clip(np.einsum("pij,ij->pi", p[:, None, :] - a[None], ab) / ll, 0.0, 1.0)
    foot = a[None] + t[..., None] * ab[None]
    d = np.linalg.norm(p[:, None, :] - foot, axis=2)
    k = np.argmin(d, axis=1)
    rows = np.arange(len(p))
    radius = r[:-1][k] * (1 - t[rows, k]) + r[1:][k] * t[rows, k]
    return d[rows, k], radius


def remap_regions(
    old: Features, new: Features, regions: Sequence[tuple[str, int, tuple[int, int]]]
) -> list[RegionRemap]:
    """Carry each ``(name, tube, (start, stop))`` region of ``old`` over to ``new``.

    Examples
    --------
    >>> from handhold.smartobject import FeatureSection, TubeEndInfo
    >>> def tube(i, xs):
    ...     secs = tuple(FeatureSection(k, (x, 0.0, 0.0), 0.01, 0.06, (1.0, 0.0, 0.0))
    ...                  for k, x in enumerate(xs))
    ...     ends = (TubeEndInfo("body", "body", 0),) * 2
    ...     return FeatureTube(i, "handle", 0.02, 0.9, ends, secs)
    >>> old = Features(8, 12, 1.0, (0.02,), (tube(0, [0.0, 0.01, 0.02, 0.03, 0.04]),))
    >>> new = Features(8, 12, 1.0, (0.03,), (tube(0, [1.0, 1.1]), tube(1, [0.04, 0.025, 0.0])))
    >>> r = remap_regions(old, new, [("Grip", 0, (1, 4))])[0]
    >>> r.tube, r.sections, r.overlap
    (1, (1, 3), 1.0)
    """
    out: list[RegionRemap] = []
    by_id = {t.id: t for t in old.tubes}
    shapes = [(t.id, *_centres(t)) for t in new.tubes if t.sections]
    for name, tube_id, (a, b) in regions:
        was = f"region {name} (tube {tube_id}, sections {a}:{b})"

        def lost(share: float, why: str) -> RegionRemap:
            return RegionRemap(name, tube_id, (a, b), None, None, share, f"{was}: {why}")  # noqa: B023

        t = by_id.get(tube_id)
        if t is None or not 0 <= a < b <= len(t.sections):
            out.append(lost(0.0, "not on the old tubes, so it cannot be carried over"))
            continue
        p, pr = _centres(t)
        p, pr = p[a:b], pr[a:b]
        best: tuple[int, int, npt.NDArray[np.bool_]] | None = None
        for uid, c, r in shapes:
            d, radius = _to_polyline(p, c, r)
            on = d <= np.maximum(pr, radius)
            if best is None or int(on.sum()) > best[1]:
                best = (uid, int(on.sum()), on)
        share = 0.0 if best is None else best[1] / len(p)
        if best is None or share < MIN_OVERLAP or best[1] == 0:
            out.append(lost(share, f"no new tube holds at least {MIN_OVERLAP:.0%} of its sections "
                                   f"(best {share:.0%}); re-attach it or delete it"))  # fmt: skip
            continue
        uid, _, on = best
        c = next(c for i, c, _ in shapes if i == uid)
        if len(c) < 2:
            out.append(lost(share, f"new tube {uid} has one section, too few for a region"))
            continue
        held = p[on]
        near = [int(np.argmin(np.linalg.norm(c - q, axis=1))) for q in (held[0], held[-1])]
        lo, hi = min(near), max(near)
        if hi == lo:
            hi, lo = (hi + 1, lo) if hi < len(c) - 1 else (hi, lo - 1)
        sections = (lo, hi + 1)
        out.append(RegionRemap(name, tube_id, (a, b), uid, sections, share,
                               f"{was} -> tube {uid}, sections {sections[0]}:{sections[1]} "
                               f"({math.floor(share * 100)}% of its sections on it)"))  # fmt: skip
    return out
