"""Where Plumber's CPU time goes on the PSB subset, stage by stage and per category.

For every model of ``../shared/data/psb``: reading the mesh (``load_mesh``), the core's
topology and mesh check (``Analyzer``), its sweep over the scales (``run_scale``), and the
passes after it (``handhold.constrictions.split_bodies``, the stepped shafts, short holes and
stubs of ``handhold.part_tubes``, long-edge refinement), in CPU seconds of this process (all
threads). The stages are timed by wrapping the functions; the rest of ``analyze`` (building
the result) is ``other``. Prints a table of the sums per category and overall, each stage's
share, and the machine.

Run: ``.venv/bin/python bench/plumber_profile.py [--ids 161,341]``.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers
import _psb
import handhold
from handhold import _core, constrictions, part_tubes, refine, shape, tube_joins

STAGES = (
    "load",
    "core topology",
    "core sweep",
    "tube joins",
    "body split",
    "shafts",
    "holes",
    "stubs",
    "refine",
    "other",
)

_acc: dict[str, float] = collections.defaultdict(float)


def _timed(label: str, f: Callable[..., Any]) -> Callable[..., Any]:
    def g(*a: Any, **k: Any) -> Any:
        c = time.process_time()
        try:
            return f(*a, **k)
        finally:
            _acc[label] += time.process_time() - c

    return g


class _TimedAnalyzer:
    """The core's Analyzer with its construction, check and sweep timed."""

    _real = _core.Analyzer

    def __init__(self, *a: Any) -> None:
        self._a = _timed("core topology", self._real)(*a)

    def __getattr__(self, name: str) -> Any:
        f = getattr(self._a, name)
        if name == "run_scale":
            return _timed("core sweep", f)
        if name == "check":
            return _timed("core topology", f)
        return f


def _install() -> None:
    shape._core.Analyzer = _TimedAnalyzer  # type: ignore[misc]
    constrictions.split_bodies = _timed("body split", constrictions.split_bodies)
    tube_joins.join_tubes = _timed("tube joins", tube_joins.join_tubes)
    part_tubes.shaft_steps = _timed("shafts", part_tubes.shaft_steps)
    part_tubes.short_holes = _timed("holes", part_tubes.short_holes)
    part_tubes.genus = _timed("holes", part_tubes.genus)
    part_tubes.stub_tubes = _timed("stubs", part_tubes.stub_tubes)
    refine.split_long_edges = _timed("refine", refine.split_long_edges)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ids", help="comma-separated PSB ids (default: all in the subset)")
    args = ap.parse_args()
    ids = [int(x) for x in args.ids.split(",")] if args.ids else _psb.model_ids()
    import trimesh  # noqa: F401  (imported once before timing: not a per-model cost)

    _install()
    print(f"# Plumber's CPU seconds by stage on PSB — {_peers.machine_description()}\n")
    per_cat: dict[str, dict[str, float]] = collections.defaultdict(
        lambda: collections.defaultdict(float)
    )
    for i in ids:
        _acc.clear()
        c0 = time.process_time()
        mesh = _timed("load", handhold.load_mesh)(_psb.off_path(i))
        handhold.analyze(mesh)
        total = time.process_time() - c0
        _acc["other"] = total - sum(v for k, v in _acc.items() if k != "other")
        for k, v in _acc.items():
            per_cat[_psb.category(i)][k] += v
            per_cat["overall"][k] += v
        per_cat[_psb.category(i)]["total"] += total
        per_cat["overall"]["total"] += total
    head = f"{'category':10}" + "".join(f"{s:>14}" for s in (*STAGES, "total"))
    print(head)
    print("-" * len(head))
    for cat, d in sorted(per_cat.items(), key=lambda kv: kv[0] == "overall"):
        print(f"{cat:10}" + "".join(f"{d.get(s, 0.0):>14.3f}" for s in (*STAGES, "total")))
    d = per_cat["overall"]
    print(f"{'share':10}" + "".join(f"{d.get(s, 0.0) / d['total']:>14.0%}" for s in STAGES))
    return 0


if __name__ == "__main__":
    sys.exit(main())
