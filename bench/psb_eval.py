"""Plumber on the Princeton Segmentation Benchmark subset, beside CGAL's SDF segmentation.

For every model in ``../shared/data/psb``: the tubes found, by kind; how many distinct
human segments a tube matches (IoU >= 0.5 against the human segmentation where most
match); PSB's 1 - Rand Index of our face labelling against every human segmentation
(mean over the humans); the same for CGAL's SDF segmentation (default parameters), run
here in the same process; and humans against each other (leave one out). Then the means
per category and overall, and the goals of the Plumber issue, each with pass or FAIL.

Speed is compared in CPU seconds (this process's, all threads, for reading the mesh and
analysing it; the CGAL driver's, as a child process, file reading included), since the
machine is shared; wall seconds are printed beside them.

Run: ``.venv/bin/python bench/psb_eval.py [--no-cgal] [--ids 21,22] [--cgal-cache F]``.
``--cgal-cache F`` keeps CGAL's labels and times in the JSON file ``F`` and reuses them for
unchanged meshes (CGAL's result does not depend on ours); a table made with reused CGAL
figures says so.
"""

from __future__ import annotations

import argparse
import collections
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers
import _psb
import handhold

#: A tube "matches" a human segment when their face sets overlap this much (IoU).
MATCH_IOU = 0.5

#: The issue's per-category goals: (category, what is counted, minimum per model).
GOALS = {
    "cup": ("handle tubes", 1),
    "octopus": ("matched parts", 7),
    "hand": ("matched parts", 5),
    "ant": ("matched parts", 6),
    "plier": ("matched parts", 2),
}
#: Our 1 - RI must be below CGAL SDF's in every category of the subset (issue 15).
BEAT_CGAL = tuple(_psb.CATEGORIES.values())
#: Plumber must run at least this many times faster than CGAL SDF (median per model).
MIN_SPEEDUP = 10.0


def matched_parts(labels: np.ndarray, n_tubes: int, humans: list[np.ndarray]) -> int:
    """Distinct human segments matched by a tube (IoU >= MATCH_IOU), best human."""
    best = 0
    for seg in humans:
        matched = set()
        for t in range(n_tubes):
            mine = labels == t
            ids, counts = np.unique(seg[mine], return_counts=True)
            for sid, inter in zip(ids, counts, strict=True):
                union = int(mine.sum() + (seg == sid).sum() - inter)
                if inter / union >= MATCH_IOU:
                    matched.add(int(sid))
        best = max(best, len(matched))
    return best


def human_loo(humans: list[np.ndarray]) -> float:
    """Humans against the other humans of the model (leave one out)."""
    if len(humans) < 2:
        return float("nan")
    scores = []
    for i, h in enumerate(humans):
        others = [o for j, o in enumerate(humans) if j != i]
        scores.append(np.mean([_psb.rand_index_error(h, o) for o in others]))
    return float(np.mean(scores))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-cgal", action="store_true", help="skip the CGAL peer")
    ap.add_argument("--ids", help="comma-separated PSB ids (default: all in the subset)")
    ap.add_argument("--cgal-cache", type=Path, help="JSON file of CGAL results to reuse")
    args = ap.parse_args()
    cache: dict[str, dict[str, object]] = {}
    if args.cgal_cache and args.cgal_cache.exists():
        cache = json.loads(args.cgal_cache.read_text())
    reused = 0
    if not args.no_cgal:
        _peers._ensure_cgal_built()  # before the loop: its compiler is a child process too
    ids = [int(x) for x in args.ids.split(",")] if args.ids else _psb.model_ids()
    print(f"# Plumber vs CGAL SDF on PSB — {_peers.machine_description()}")
    print(
        f"# handhold {handhold.__version__}, default radii "
        f"{handhold.shape.DEFAULT_RELATIVE_RADII} x diagonal, default PlumberParams\n"
    )
    header = (
        f"{'id':>4} {'category':9} {'faces':>6} {'tubes by kind':34} {'matched':>7} "
        f"{'ours 1-RI':>9} {'CGAL 1-RI':>9} {'human':>6} {'ours s':>7} {'CGAL s':>7} "
        f"{'ours cpu':>8} {'CGAL cpu':>8}"
    )
    print(header)
    print("-" * len(header))
    per_cat: dict[str, list[dict[str, float]]] = collections.defaultdict(list)
    goal_fail: list[str] = []
    tmp = Path(tempfile.mkdtemp(prefix="psb_eval_"))
    for i in ids:
        cat = _psb.category(i)
        c0 = time.process_time()
        mesh = handhold.load_mesh(_psb.off_path(i))
        t0 = time.perf_counter()
        a = handhold.analyze(mesh)
        ours_s = time.perf_counter() - t0
        ours_cpu = time.process_time() - c0
        humans = _psb.human_segmentations(i)
        ours = _psb.psb_score(a.face_labels, i)
        kinds = collections.Counter(t.kind for t in a.tubes)
        matched = matched_parts(a.face_labels, len(a.tubes), humans)
        row = {
            "ours": ours,
            "human": human_loo(humans),
            "ours_s": ours_s,
            "ours_cpu": ours_cpu,
            "matched": matched,
            "handles": kinds.get("handle", 0),
        }
        cgal_txt, cgal_s_txt, cgal_cpu_txt = "-", "-", "-"
        if not args.no_cgal:
            off = _psb.off_path(i)
            key = f"{i}:{off.stat().st_size}:{off.stat().st_mtime_ns}"
            if key in cache:
                got = cache[key]
                reused += 1
            else:
                seg_path = tmp / f"{i}.seg"
                r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                res = _peers.cgal_sdf(off, seg_out=seg_path)
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                got = {
                    "labels": np.loadtxt(seg_path, dtype=np.int64).tolist(),
                    "s": res["sdf_s"] + res["segmentation_s"],
                    "cpu": (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime),
                }
                cache[key] = got
                if args.cgal_cache:
                    args.cgal_cache.write_text(json.dumps(cache))
            row["cgal"] = _psb.psb_score(np.asarray(got["labels"], dtype=np.int64), i)
            row["cgal_s"] = float(got["s"])  # type: ignore[arg-type]
            row["cgal_cpu"] = float(got["cpu"])  # type: ignore[arg-type]
            cgal_txt, cgal_s_txt = f"{row['cgal']:.3f}", f"{row['cgal_s']:.2f}"
            cgal_cpu_txt = f"{row['cgal_cpu']:.2f}"
        per_cat[cat].append(row)
        kinds_txt = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) or "none"
        print(
            f"{i:>4} {cat:9} {a.n_faces:>6} {kinds_txt:34} {matched:>7} {ours:>9.3f} "
            f"{cgal_txt:>9} {row['human']:>6.3f} {ours_s:>7.3f} {cgal_s_txt:>7} "
            f"{ours_cpu:>8.3f} {cgal_cpu_txt:>8}",
            flush=True,
        )
        if cat in GOALS:
            what, need = GOALS[cat]
            have = row["handles"] if what == "handle tubes" else matched
            if have < need:
                goal_fail.append(f"{cat} {i}: {have} {what}, goal >= {need}")
    print("\n## Per category (means)\n")
    print(
        f"{'category':9} {'models':>6} {'ours 1-RI':>9} {'CGAL 1-RI':>9} {'human':>6} "
        f"{'ours s':>7} {'CGAL s':>7} {'speed-up':>8} {'ours cpu':>8} {'CGAL cpu':>8} "
        f"{'cpu speed-up':>12}"
    )
    allrows = [r for rows in per_cat.values() for r in rows]
    for cat, rows in [*per_cat.items(), ("overall", allrows)]:
        m = {k: float(np.nanmean([r[k] for r in rows])) for k in rows[0] if k != "handles"}
        cg = f"{m['cgal']:.3f}" if "cgal" in m else "-"
        cs = f"{m['cgal_s']:.2f}" if "cgal_s" in m else "-"
        sp = (
            f"{np.median([r['cgal_s'] / r['ours_s'] for r in rows]):.0f}x" if "cgal_s" in m else "-"
        )
        ccpu = f"{m['cgal_cpu']:.2f}" if "cgal_cpu" in m else "-"
        csp = (
            f"{np.median([r['cgal_cpu'] / r['ours_cpu'] for r in rows]):.1f}x"
            if "cgal_cpu" in m
            else "-"
        )
        print(
            f"{cat:9} {len(rows):>6} {m['ours']:>9.3f} {cg:>9} {m['human']:>6.3f} "
            f"{m['ours_s']:>7.3f} {cs:>7} {sp:>8} {m['ours_cpu']:>8.3f} {ccpu:>8} {csp:>12}"
        )
    print("\n## Goals\n")
    for cat, (what, need) in GOALS.items():
        fails = [g for g in goal_fail if g.startswith(cat + " ")]
        print(
            f"{'pass' if not fails else 'FAIL'}: every {cat} has >= {need} {what}"
            + (f" ({'; '.join(fails)})" if fails else "")
        )
    if not args.no_cgal:
        for cat in BEAT_CGAL:
            rows = per_cat.get(cat, [])
            if not rows:
                continue
            ours = float(np.mean([r["ours"] for r in rows]))
            cgal = float(np.mean([r["cgal"] for r in rows]))
            print(
                f"{'pass' if ours < cgal else 'FAIL'}: {cat} 1-RI {ours:.3f} below CGAL SDF "
                f"{cgal:.3f}"
            )
        speedup = float(np.median([r["cgal_cpu"] / r["ours_cpu"] for r in allrows]))
        wall = float(np.median([r["cgal_s"] / r["ours_s"] for r in allrows]))
        print(
            f"{'pass' if speedup >= MIN_SPEEDUP else 'FAIL'}: median speed-up in CPU time "
            f"{speedup:.1f}x >= {MIN_SPEEDUP:.0f}x CGAL SDF (wall {wall:.1f}x)"
        )
        if reused:
            print(
                f"note: CGAL's figures for {reused} of {len(ids)} models were reused from "
                f"{args.cgal_cache} (an earlier run), not measured in this run"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
