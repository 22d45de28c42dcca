"""How long the synthetic test shapes take to build, per shape and resolution level.

The budgets are those of :data:`handhold.synthetic.LEVEL_EDGE_LENGTH_M`: every shape under
0.5 s at level 0 (4 mm edges) and under 3 s at level 1 (2.5 mm). Each row is the median
(and the fastest) of ``--repeat`` builds in this process, with the face count; the last
column says whether the median is within its budget. This was a timed test in
``tests/unit/test_synthetic.py``; wall-clock figures belong here, where the machine is
stated, not in a test that a busy machine fails.

Run: ``.venv/bin/python bench/synthetic_speed.py [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers
from handhold import synthetic

#: Seconds per shape at each level (the synthetic module's stated budgets).
BUDGET_S = {0: 0.5, 1: 3.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="builds per shape and level")
    args = ap.parse_args()
    print(f"# Synthetic shape generation — {_peers.machine_description()}")
    print(f"# median and fastest of {args.repeat} builds; budgets {BUDGET_S} s per level\n")
    print(f"{'shape':<13}{'level':>6}{'faces':>9}{'median s':>10}{'min s':>8}  within budget")
    print("-" * 61)
    for level, budget in BUDGET_S.items():
        edge = synthetic.edge_length_for_level(level)
        for name, make in synthetic.SHAPES.items():
            times = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                shape = make(edge_length=edge)
                times.append(time.perf_counter() - t0)
            median = statistics.median(times)
            ok = "yes" if median < budget else "NO"
            print(
                f"{name:<13}{level:>6}{len(shape.faces):>9}{median:>10.3f}{min(times):>8.3f}  {ok}"
            )


if __name__ == "__main__":
    main()
