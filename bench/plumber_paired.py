"""Two builds of Plumber on the PSB subset, side by side: same outputs? which is faster?

A speed change to Plumber must leave its results as they were, and its saving is small
beside the noise of a shared machine. This runs a reference build (a folder holding a
``handhold`` package with its compiled ``_core``, e.g. a copy of ``python/handhold`` taken
before the change) and this repository's build in two worker processes, model after model
and in alternating order, so both see the same load. For every model of
``../shared/data/psb`` it prints both CPU seconds (each worker's own, reading the mesh and
``handhold.analyze``), their ratio, and whether the two ``ShapeAnalysis.to_json`` forms are
identical (every face label, tube, section point and radius, bit for bit); then the median
CPU seconds of each, the median paired ratio and the machine. ``--rounds N`` times each
model N times per build (the minimum is kept; the outputs are compared once).

Run: ``.venv/bin/python bench/plumber_paired.py REFERENCE_DIR [--ids 1,2] [--rounds 2]
[--diff-dir D]``; with ``--diff-dir`` both JSON forms of every model that differs are
written there; with ``--cgal-cache F`` (``psb_eval.py``'s cache of CGAL SDF's CPU seconds
per model) also each build's median CPU speed-up against CGAL, as ``psb_eval.py`` counts
it (CPU seconds of reading and analysing; the median over models of CGAL's / ours). Exits 1
when any model's outputs differ.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

BENCH = Path(__file__).resolve().parent
REPO_PYTHON = BENCH.parent / "python"


def _worker() -> int:
    """Read ``id rounds dump_path`` lines; answer one JSON line per model."""
    sys.path.insert(0, str(BENCH))
    import _psb
    import handhold
    import trimesh  # noqa: F401  (imported before timing: not a per-model cost)

    for line in sys.stdin:
        mid, rounds, dump = line.split()
        best, data = float("inf"), ""
        for _ in range(int(rounds)):
            c0 = time.process_time()
            a = handhold.analyze(handhold.load_mesh(_psb.off_path(int(mid))))
            best = min(best, time.process_time() - c0)
            data = json.dumps(a.to_json(), sort_keys=True)
        if dump != "-":
            Path(dump).write_text(data)
        digest = hashlib.sha256(data.encode()).hexdigest()
        print(json.dumps({"cpu": best, "digest": digest}), flush=True)
    return 0


class _Worker:
    def __init__(self, python_dir: Path) -> None:
        env = dict(os.environ, PYTHONPATH=str(python_dir))
        self.p = subprocess.Popen(
            [sys.executable, __file__, "--worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        self.where = python_dir

    def run(self, mid: int, rounds: int, dump: Path | None) -> dict[str, Any]:
        assert self.p.stdin is not None and self.p.stdout is not None
        self.p.stdin.write(f"{mid} {rounds} {dump or '-'}\n")
        self.p.stdin.flush()
        line = self.p.stdout.readline()
        if not line:
            raise SystemExit(f"the worker on {self.where} died on model {mid}")
        out: dict[str, Any] = json.loads(line)
        return out

    def close(self) -> None:
        assert self.p.stdin is not None
        self.p.stdin.close()
        self.p.wait()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference", type=Path, help="folder holding the reference handhold package")
    ap.add_argument("--ids", help="comma-separated PSB ids (default: all in the subset)")
    ap.add_argument("--rounds", type=int, default=1, help="timings per model and build (min kept)")
    ap.add_argument("--diff-dir", type=Path, help="write both JSON forms of differing models here")
    ap.add_argument("--cgal-cache", type=Path, help="psb_eval.py's JSON cache of CGAL's times")
    args = ap.parse_args()
    if not (args.reference / "handhold" / "__init__.py").is_file():
        print(f"error: {args.reference} holds no handhold package", file=sys.stderr)
        return 2
    sys.path.insert(0, str(BENCH))
    import _peers
    import _psb

    ids = [int(x) for x in args.ids.split(",")] if args.ids else _psb.model_ids()
    if args.diff_dir:
        args.diff_dir.mkdir(parents=True, exist_ok=True)
    print(f"# Plumber, reference {args.reference} vs this build — {_peers.machine_description()}")
    print(f"# CPU seconds per model (load + analyze), min of {args.rounds}\n")
    print(f"{'id':>4} {'category':9} {'ref cpu':>8} {'new cpu':>8} {'new/ref':>8} outputs")
    ref, new = _Worker(args.reference.resolve()), _Worker(REPO_PYTHON)
    rows, differ = [], []
    for k, mid in enumerate(ids):
        dumps = (
            (args.diff_dir / f"{mid}_ref.json", args.diff_dir / f"{mid}_new.json")
            if args.diff_dir
            else (None, None)
        )
        # Alternate which build goes first, so neither always meets the other's cache.
        order = ((ref, dumps[0]), (new, dumps[1]))
        got = [w.run(mid, args.rounds, d) for w, d in (order if k % 2 == 0 else order[::-1])]
        r, n = got if k % 2 == 0 else got[::-1]
        same = r["digest"] == n["digest"]
        if not same:
            differ.append(mid)
        elif args.diff_dir:
            for d in dumps:
                assert d is not None
                d.unlink()
        rows.append((r["cpu"], n["cpu"]))
        print(
            f"{mid:>4} {_psb.category(mid):9} {r['cpu']:>8.3f} {n['cpu']:>8.3f} "
            f"{n['cpu'] / r['cpu']:>8.3f} {'identical' if same else 'DIFFER'}",
            flush=True,
        )
    ref.close()
    new.close()
    med_r = statistics.median(r for r, _ in rows)
    med_n = statistics.median(n for _, n in rows)
    ratio = statistics.median(n / r for r, n in rows)
    print(
        f"\nmedian CPU s per model: reference {med_r:.4f}, new {med_n:.4f}; "
        f"median paired new/ref {ratio:.3f}; total {sum(r for r, _ in rows):.2f} -> "
        f"{sum(n for _, n in rows):.2f}"
    )
    print(f"outputs: {len(ids) - len(differ)} of {len(ids)} models identical", end="")
    print(f"; differ: {', '.join(map(str, differ))}" if differ else "")
    if args.cgal_cache:
        cache = json.loads(args.cgal_cache.read_text())
        cgal = {int(k.split(":")[0]): float(v["cpu"]) for k, v in cache.items()}
        have = [(cgal[m], r, n) for m, (r, n) in zip(ids, rows, strict=True) if m in cgal]
        if have:
            up_r = statistics.median(c / r for c, r, _ in have)
            up_n = statistics.median(c / n for c, _, n in have)
            print(
                f"median CPU speed-up against CGAL SDF ({len(have)} models, CGAL from "
                f"{args.cgal_cache}): reference {up_r:.1f}x, new {up_n:.1f}x"
            )
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(_worker() if sys.argv[1:] == ["--worker"] else main())
