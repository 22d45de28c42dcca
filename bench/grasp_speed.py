"""Grasp search speed and quality on real and synthetic mug handles, for every preset hand.

Handles: the cups of the PSB subset (``../shared/data/psb`` 21-24), scaled so each cup's
largest extent is 10 cm as a real cup, and the project's synthetic mug scaled so that
its handle's radius runs from 0.8 to 2.5 cm (a coffee mug up to a bucket). Each handle
is analysed with the default radii; the grasp region is the handle tube without its end
sections (the junction flares). For each handle and preset hand the search runs with
``--seeds`` seeds (different wrist orders inside the default ranges).

Reported: median and 99th-percentile time per grasp and grasps per second; success on
the handles with radius 0.8-2.5 cm, per hand; inside segments in any returned grasp
(must be 0); and, for the first successful grasp of each handle and hand, the deepest
point of the hand inside the real mesh (sampled capsule surfaces against the mesh's
inside test), which must be at most the touch tolerance plus 1 mm. Then ``grasp_many``
of every request on 1 thread and on all cores: grasps per second (wall) and per
CPU-second, the scaling, and whether the results equal the one-by-one results (every
field of every result; the batch's arrays are compared with no Python object made in
the timed call, then each ``GraspResult`` is made from them, timed apart after a
``gc.collect()``).

Run: ``.venv/bin/python bench/grasp_speed.py [--seeds 20]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers
import _psb
import handhold
from handhold import synthetic
from handhold.grasp import (
    GraspParams,
    GraspRegion,
    GraspRequest,
    GraspResult,
    ObjectSdf,
    grasp,
    grasp_many,
    measure_against_mesh,
)
from handhold.hand import PRESETS, HandModel

#: Real cups are about this tall (m).
CUP_SIZE_M = 0.10
#: Synthetic mug handle radii (m) to test, by scaling the 6 mm-handle mug.
SYNTHETIC_HANDLE_RADII_M = (0.008, 0.010, 0.0125, 0.015, 0.0175, 0.020, 0.0225, 0.025)
#: Handles in this radius range (m) must be grasped by every preset hand (the goal).
GOAL_RADII_M = (0.008, 0.025)
GOAL_SUCCESS = 0.95
GOAL_MEDIAN_S, GOAL_P99_S = 1e-3, 5e-3
GOAL_BATCH_PER_S = 5000


def _handles() -> list[tuple[str, np.ndarray, np.ndarray]]:
    out = _psb.scaled_cups(CUP_SIZE_M)
    base = synthetic.mug(edge_length=synthetic.edge_length_for_level(0))
    r0 = base.tubes[0].radius_m
    for r in SYNTHETIC_HANDLE_RADII_M:
        out.append((f"mug r={r * 1e3:.1f} mm", base.vertices * (r / r0), base.faces))
    return out


def _same(a: GraspResult, b: GraspResult) -> bool:
    """Every field of two results equal but ``seconds`` (arrays to the bit)."""
    for f in dataclasses.fields(GraspResult):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "posture":
            x, y = x.angles, y.angles
        if f.name != "seconds" and not (
            np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y
        ):
            return False
    return True


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument(
        "--no-obstacle",
        action="store_true",
        help="test the region only (the paper's method), not the whole object",
    )
    args = ap.parse_args()
    print(f"# Grasp search — {_peers.machine_description()}")
    mode = "region only" if args.no_obstacle else "region + whole-object distance field"
    print(f"# default GraspParams; {args.seeds} seeds per handle and hand; {mode}\n")
    hdr = (
        f"{'handle':18} {'radius mm':>9} {'hand':11} {'success':>8} {'median ms':>9} "
        f"{'p99 ms':>7} {'postures':>8} {'inside':>6} {'deepest mm':>10}"
    )
    print(hdr)
    print("-" * len(hdr))
    times: list[float] = []
    # CPU seconds of each grasp call (this process; the search is one thread): unlike
    # wall time, not inflated when other work shares the cores.
    cpu: list[float] = []
    requests: list[GraspRequest] = []
    one_by_one: list[GraspResult] = []
    goal_tally: dict[str, list[bool]] = {h: [] for h in PRESETS}
    inside_total = 0
    deepest_fail = []
    for name, v, f in _handles():
        a = handhold.analyze(handhold.Mesh(v, f))
        handles = a.tubes_of_kind("handle")
        if not handles:
            print(f"{name:18} no handle found")
            continue
        tube = max(handles, key=lambda t: len(t.sections))
        n = len(tube.sections)
        sections = (1, n - 1) if n >= 4 else (0, n)
        region = GraspRegion.from_analysis(a, tube.id, sections)
        radius = float(region.radii.mean())
        sdf = None if args.no_obstacle else ObjectSdf.from_mesh(v, f)
        for preset in sorted(PRESETS):
            hand = HandModel.preset(preset)
            reqs = [GraspRequest(region, hand, GraspParams(seed=s), sdf) for s in range(args.seeds)]
            results = []
            for q in reqs:
                c0 = time.process_time()
                results.append(grasp(q.region, q.hand, q.params, obstacle=q.obstacle))
                cpu.append(time.process_time() - c0)
            requests += reqs
            one_by_one += results
            ok = [r for r in results if r.success]
            t = [r.seconds for r in results]
            times += t
            inside = sum(1 for r in ok for s in r.segments if s.state == "inside")
            inside_total += inside
            deep = "-"
            if ok:
                q = measure_against_mesh(ok[0], hand, v, f)
                deep = f"{q.deepest_m * 1e3:.2f}"
                limit = GraspParams().touch_tolerance_m + 0.001
                if q.deepest_m > limit:
                    deepest_fail.append(f"{name}/{preset}: {q.deepest_m * 1e3:.2f} mm")
            if GOAL_RADII_M[0] - 1e-4 <= radius <= GOAL_RADII_M[1] + 1e-4:
                goal_tally[preset] += [r.success for r in results]
            print(
                f"{name:18} {radius * 1e3:>9.2f} {preset:11} {len(ok):>4}/{len(results):<3} "
                f"{np.median(t) * 1e3:>9.3f} {np.percentile(t, 99) * 1e3:>7.3f} "
                f"{np.mean([r.postures_tried for r in results]):>8.1f} {inside:>6} {deep:>10}",
                flush=True,
            )
    med, p99 = float(np.median(times)), float(np.percentile(times, 99))
    print(
        f"\nall grasps: {len(times)}, median {med * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} ms, "
        f"{1 / np.mean(times):.0f} grasps/s (one thread); wrist poses per grasp "
        f"{np.mean([r.postures_tried for r in one_by_one]):.1f}\n"
    )
    cmed = float(np.median(cpu))
    print(
        f"CPU time per grasp call (incl. Python conversion): median {cmed * 1e3:.3f} ms, "
        f"p99 {np.percentile(cpu, 99) * 1e3:.3f} ms, {1 / np.mean(cpu):.0f} grasps/s of one "
        f"core; load average at the end {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores\n"
    )
    print(f"{'pass' if med < GOAL_MEDIAN_S else 'FAIL'}: median {med * 1e3:.3f} ms (goal < 1 ms)")
    print(f"{'pass' if p99 < GOAL_P99_S else 'FAIL'}: p99 {p99 * 1e3:.3f} ms (goal < 5 ms)")
    for preset, tally in goal_tally.items():
        rate = float(np.mean(tally)) if tally else float("nan")
        print(
            f"{'pass' if rate >= GOAL_SUCCESS else 'FAIL'}: {preset} grasps {rate:.0%} of "
            f"{len(tally)} grasps of handles with radius 0.8-2.5 cm (goal >= 95%)"
        )
    # Batch: every request above at once, on one thread and on every core, against the
    # same one by one.
    n_cores = os.cpu_count() or 1
    batch_rates: dict[int, tuple[float, float]] = {}
    same = True
    for threads in sorted({1, n_cores}):
        rates, cpu_rates = [], []
        for _ in range(3):
            t0, c0 = time.perf_counter(), time.process_time()
            batch = grasp_many(requests, threads=threads)
            rates.append(len(requests) / (time.perf_counter() - t0))
            # All threads' CPU: grasps per CPU-second, times the cores, is the rate the
            # batch would reach on an idle machine if it scales.
            cpu_rates.append(len(requests) / (time.process_time() - c0))
        # The arrays against the one-by-one results, then every field of every result
        # made from them (their making timed apart: it is not part of the batch).
        same = same and np.array_equal(batch.angles, [r.posture.angles for r in one_by_one])
        # Collected first: Python's full cyclic collection, due after the earlier loops'
        # garbage, landed in whichever making came first (266 us CPU per result on one
        # thread, 71 on two, the conversion itself the same).
        gc.collect()
        c0 = time.process_time()
        made = list(batch)
        make_s = (time.process_time() - c0) / len(made)
        same = same and all(_same(a, b) for a, b in zip(made, one_by_one, strict=True))
        batch_rates[threads] = (float(np.median(rates)), float(np.median(cpu_rates)))
        print(
            f"grasp_many on {threads} thread(s): {batch_rates[threads][0]:.0f} grasps/s wall, "
            f"{batch_rates[threads][1]:.0f} grasps per CPU-second "
            f"({1e3 / batch_rates[threads][1]:.3f} ms CPU per grasp; median of 3 batches of "
            f"{len(requests)}); making every GraspResult from the arrays afterwards: "
            f"{make_s * 1e6:.0f} us CPU each"
        )
    rate, cpu_rate = batch_rates[n_cores]
    if n_cores > 1:
        print(
            f"scaling 1 -> {n_cores} threads: x{rate / batch_rates[1][0]:.2f} wall "
            f"(CPU per grasp x{batch_rates[1][1] / cpu_rate:.2f}; load average "
            f"{os.getloadavg()[0]:.1f})"
        )
    print(
        f"{'pass' if rate >= GOAL_BATCH_PER_S else 'FAIL'}: grasp_many {rate:.0f} grasps/s "
        f"({n_cores} threads; one by one {1 / np.mean(times):.0f}/s; goal >= "
        f"{GOAL_BATCH_PER_S}); same results as one by one on every thread count: "
        f"{'yes' if same else 'NO'}"
    )
    print(
        f"grasp_many: {cpu_rate:.0f} grasps per CPU-second "
        f"(x {n_cores} cores = {cpu_rate * n_cores:.0f}/s on an idle machine if the batch "
        "scales)"
    )
    verdict = "pass" if inside_total == 0 else "FAIL"
    print(f"{verdict}: {inside_total} inside segments in returned grasps")
    print(
        f"{'pass' if not deepest_fail else 'FAIL'}: deepest penetration into the mesh <= "
        f"tolerance + 1 mm{' (' + '; '.join(deepest_fail) + ')' if deepest_fail else ''}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
