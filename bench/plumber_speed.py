"""Plumber's speed and memory at the default radii, beside CGAL's SDF segmentation.

Meshes: PSB cup 21 (15k vertices), horse.ply (48k), and the horse subdivided to about
200k and 800k faces, so the growth with size shows. Each measurement runs in a fresh
subprocess that reports its wall time and peak memory (VmHWM of the whole process, and
"+MB", what the analysis added to the high-water mark after reading the mesh). Ours:
median of ``--repeat`` runs; CGAL (SDF values plus segmentation, defaults, file reading
excluded): median of up to 3 runs.

Run: ``.venv/bin/python bench/plumber_speed.py [--repeat 5] [--no-cgal]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers
import _psb


def handhold_radii() -> tuple[float, ...]:
    from handhold.shape import DEFAULT_RELATIVE_RADII

    return DEFAULT_RELATIVE_RADII


SHARED = Path(__file__).resolve().parent.parent / ".." / "shared" / "data"

#: Goals of the Plumber issue, seconds on this 2-core machine.
GOALS_S = {"cup 21": 0.5, "horse": 2.0}
#: Required speed-up over CGAL SDF on the same meshes.
GOAL_SPEEDUP = 10.0

_CHILD = r"""
import json, sys, time
def hwm():
    for line in open('/proc/self/status'):
        if line.startswith('VmHWM:'):
            return int(line.split()[1]) / 1024
import handhold
m = handhold.load_mesh(sys.argv[1])
base = hwm()  # after imports and reading
t = time.perf_counter()
a = handhold.analyze(m)
dt = time.perf_counter() - t
print(json.dumps({"seconds": dt, "peak_mb": hwm(), "extra_mb": hwm() - base,
                  "tubes": len(a.tubes),
                  "vertices": len(m.vertices), "faces": len(m.faces)}))
"""


def _ours(path: Path) -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(path)], capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def _meshes(tmp: Path) -> list[tuple[str, Path]]:
    horse = trimesh.load(SHARED / "meshes" / "horse.ply", force="mesh")
    horse_off = tmp / "horse.off"
    horse.export(horse_off)
    out = [("cup 21", _psb.off_path(21)), ("horse", horse_off)]
    edges = horse.edges_unique_length
    for target in (200_000, 800_000):
        # Bisect the longest edge kept so the subdivided horse has about `target` faces.
        lo, hi = float(np.min(edges)) / 4, float(np.max(edges))
        for _ in range(12):
            length = (lo * hi) ** 0.5
            v, f = trimesh.remesh.subdivide_to_size(horse.vertices, horse.faces, max_edge=length)
            if abs(len(f) - target) < 0.1 * target:
                break
            lo, hi = (lo, length) if len(f) < target else (length, hi)
        m = trimesh.Trimesh(v, f, process=True)
        p = tmp / f"horse_{len(m.faces) // 1000}k.off"
        m.export(p)
        out.append((f"horse {len(m.faces) // 1000}k", p))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-cgal", action="store_true")
    args = ap.parse_args()
    print(f"# Plumber speed — {_peers.machine_description()}")
    print(f"# default radii {handhold_radii()} x diagonal, default PlumberParams;")
    print(f"# ours: median of {args.repeat} fresh processes; CGAL SDF: median of <= 3\n")
    hdr = (
        f"{'mesh':12} {'vertices':>9} {'faces':>9} {'tubes':>5} {'ours s':>8} {'min s':>7} "
        f"{'peak MB':>8} {'+MB':>5} {'CGAL s':>8} {'CGAL MB':>8} {'speed-up':>8}"
    )
    print(hdr)
    print("-" * len(hdr))
    tmp = Path(tempfile.mkdtemp(prefix="plumber_speed_"))
    verdicts = []
    for name, path in _meshes(tmp):
        runs = [_ours(path) for _ in range(args.repeat)]
        secs = [r["seconds"] for r in runs]
        med = statistics.median(secs)
        peak = max(r["peak_mb"] for r in runs)
        extra = max(r["extra_mb"] for r in runs)
        cg_s, cg_mb, ratio = "-", "-", "-"
        if not args.no_cgal:
            n_cgal = 3 if runs[0]["faces"] < 150_000 else 1
            cg = [_peers.cgal_sdf(path) for _ in range(n_cgal)]
            cgs = statistics.median(c["sdf_s"] + c["segmentation_s"] for c in cg)
            cg_s, cg_mb = f"{cgs:.2f}", f"{max(c['peak_rss_mb'] for c in cg):.0f}"
            ratio = f"{cgs / med:.0f}x"
            if name in GOALS_S:
                verdicts.append(
                    (
                        cgs / med >= GOAL_SPEEDUP,
                        f"{name}: {cgs / med:.0f}x faster than CGAL SDF (goal >= 10x)",
                    )
                )
        if name in GOALS_S:
            verdicts.append(
                (med < GOALS_S[name], f"{name}: {med:.3f} s (goal < {GOALS_S[name]} s)")
            )
        print(
            f"{name:12} {runs[0]['vertices']:>9} {runs[0]['faces']:>9} {runs[0]['tubes']:>5} "
            f"{med:>8.3f} {min(secs):>7.3f} {peak:>8.0f} {extra:>5.0f} "
            f"{cg_s:>8} {cg_mb:>8} {ratio:>8}",
            flush=True,
        )
    print()
    for ok, text in verdicts:
        print(f"{'pass' if ok else 'FAIL'}: {text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
