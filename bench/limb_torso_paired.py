"""The armadillo rules of issue 15 against the earlier thresholds, paired in one process.

For every PSB model of ``../shared/data/psb`` (or ``--ids``), ``handhold.analyze`` runs with
today's defaults and with the earlier ones (``LimbSplitParams(min_length=4.0,
max_neck_ratio=0.9)``, ``BodySplitParams(whole_n_sources=6, whole_resplit=False)``),
alternating ``--repeat`` times each, in CPU seconds of this process (the machine is shared;
wall seconds beside them). Prints per model the 1 - Rand Index of both and the median CPU
of each, then per category the mean 1 - RI and, over all models, the CPU cost of the change
at the median model and the median of the per-model ratios.

Run: ``.venv/bin/python bench/limb_torso_paired.py [--ids 281,282] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import collections
import functools
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers
import _psb
import handhold
from handhold import constrictions

#: The defaults before the change.
EARLIER_LIMB: dict[str, Any] = {"min_length": 4.0, "max_neck_ratio": 0.9}
EARLIER_BODY: dict[str, Any] = {"whole_n_sources": 6, "whole_resplit": False}


def _run(mesh: handhold.Mesh, earlier: bool) -> tuple[np.ndarray, float, float]:
    """Face labels, CPU and wall seconds of one analysis, with the earlier defaults or not
    (the split functions read the parameter classes' defaults, so the classes are
    swapped for the call; the cached whole-mesh AGD is dropped first)."""
    names = vars(constrictions)
    limb, body = names["LimbSplitParams"], names["BodySplitParams"]
    if earlier:
        names["LimbSplitParams"] = functools.partial(limb, **EARLIER_LIMB)
        names["BodySplitParams"] = functools.partial(body, **EARLIER_BODY)
    # The whole mesh's AGD is cached per mesh; its source count is one of the changes.
    constrictions._WHOLE_AGD_CACHE.clear()
    try:
        c0, t0 = time.process_time(), time.perf_counter()
        labels = handhold.analyze(mesh).face_labels
        return labels, time.process_time() - c0, time.perf_counter() - t0
    finally:
        names["LimbSplitParams"], names["BodySplitParams"] = limb, body


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ids", help="comma-separated PSB ids (default: all in the subset)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each, alternating")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error(f"--repeat must be at least 1, got {args.repeat}")
    ids = [int(x) for x in args.ids.split(",")] if args.ids else _psb.model_ids()
    print(f"# limb and torso rules vs the earlier defaults — {_peers.machine_description()}")
    print(f"# CPU seconds of this process, median of {args.repeat} alternating runs each\n")
    header = (
        f"{'id':>4} {'category':9} {'faces':>6} {'1-RI now':>8} {'earlier':>8} "
        f"{'cpu now':>8} {'earlier':>8} {'wall now':>8} {'earlier':>8}"
    )
    print(header)
    print("-" * len(header))
    rows: dict[str, list[tuple[float, float, float, float]]] = collections.defaultdict(list)
    for i in ids:
        mesh = handhold.load_mesh(_psb.off_path(i))
        got: dict[bool, list[tuple[np.ndarray, float, float]]] = {False: [], True: []}
        for _ in range(args.repeat):
            for earlier in (False, True):
                got[earlier].append(_run(mesh, earlier))
        ri = {e: _psb.psb_score(got[e][0][0], i) for e in got}
        cpu = {e: statistics.median(r[1] for r in got[e]) for e in got}
        wall = {e: statistics.median(r[2] for r in got[e]) for e in got}
        cat = _psb.category(i)
        rows[cat].append((ri[False], ri[True], cpu[False], cpu[True]))
        print(
            f"{i:>4} {cat:9} {len(mesh.faces):>6} {ri[False]:>8.4f} {ri[True]:>8.4f} "
            f"{cpu[False]:>8.3f} {cpu[True]:>8.3f} {wall[False]:>8.3f} {wall[True]:>8.3f}",
            flush=True,
        )
    print("\n## Per category (mean 1 - RI)\n")
    print(f"{'category':9} {'now':>7} {'earlier':>7}")
    for cat, rs in rows.items():
        print(f"{cat:9} {np.mean([r[0] for r in rs]):>7.4f} {np.mean([r[1] for r in rs]):>7.4f}")
    allr = [r for rs in rows.values() for r in rs]
    print(
        f"{'overall':9} {np.mean([r[0] for r in allr]):>7.4f} {np.mean([r[1] for r in allr]):>7.4f}"
    )
    # The median model: the one whose CPU under the earlier defaults is the median.
    order = sorted(allr, key=lambda r: r[3])
    mid = order[len(order) // 2]
    ratios = [r[2] / r[3] for r in allr]
    print(
        f"\nCPU at the median model: {mid[2]:.3f} s now vs {mid[3]:.3f} s earlier "
        f"({100 * (mid[2] / mid[3] - 1):+.1f} %); median per-model ratio "
        f"{statistics.median(ratios):.3f}; total {sum(r[2] for r in allr):.2f} s vs "
        f"{sum(r[3] for r in allr):.2f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
