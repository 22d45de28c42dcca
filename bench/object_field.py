"""The object field and the real-mesh check, before (trimesh + scipy) and after (Rust).

On the demo mug (``handhold demo``'s mesh: 14.7k vertices, 29.3k faces, 12 cm across),
in this one run:

- *field*: ``ObjectSdf.from_mesh`` at the default pitch; before: the previous path
  (trimesh voxelisation and fill, then scipy's Euclidean distance transforms inside and
  out), kept here as the peer;
- *measure*: ``measure_against_mesh`` on the grasp of the handle; before: trimesh's
  ``signed_distance``, ``closest_point`` and ``contains`` per capsule;
- *CLI grasp*: the whole command ``handhold grasp mug.json --tube 0 --check-mesh`` in a
  fresh process (import, mesh loading, field, search, check, writing), with its peak
  resident memory (``VmHWM``); before: the same command with the peer's field and
  measure patched in;
- *accuracy*: worst difference from exact signed distances (the core's BVH, checked
  against trimesh in the tests) at 3000 points within 1 cm of the surface.

Times are medians over ``--repeat`` runs (the before path once: it takes seconds). Goals
(issue 9): field < 0.3 s, measure < 0.2 s, CLI grasp < 2 s, peak memory < 500 MB.

Run: ``.venv/bin/python bench/object_field.py [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers
from handhold import _core, synthetic
from handhold.field import SDF_MARGIN_M, SDF_PITCH_BOUNDS_M, SDF_PITCH_FRACTION, ObjectSdf
from handhold.grasp import GraspRegion, grasp, hand_capsules, measure_against_mesh
from handhold.hand import DIGITS, HandModel
from handhold.mesh import load_mesh
from handhold.shape import analyze

GOALS = {"field": 0.3, "measure": 0.2, "cli": 2.0, "memory": 500.0}


def peer_field(vertices: np.ndarray, faces: np.ndarray) -> ObjectSdf:
    """The previous ``ObjectSdf.from_mesh``: voxelise, fill, two distance transforms."""
    import trimesh
    from scipy import ndimage

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    diag = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    pitch = float(np.clip(diag * SDF_PITCH_FRACTION, *SDF_PITCH_BOUNDS_M))
    grid = mesh.voxelized(pitch).fill()
    margin = math.ceil(SDF_MARGIN_M / pitch)
    occ = np.pad(np.asarray(grid.matrix, dtype=bool), margin)
    outside = ndimage.distance_transform_edt(~occ) * pitch
    inside = ndimage.distance_transform_edt(occ) * pitch
    sdf = np.where(occ, -(inside - 0.5 * pitch), outside - 0.5 * pitch).astype(np.float32)
    origin = np.asarray(grid.transform[:3, 3], dtype=np.float64) - margin * pitch
    return ObjectSdf(origin, pitch, sdf, np.asarray(mesh.center_mass, dtype=np.float64))


def peer_measure(result: Any, hand: HandModel, vertices: np.ndarray, faces: np.ndarray) -> Any:
    """The previous ``measure_against_mesh``: trimesh queries per capsule."""
    import trimesh
    from handhold.field import _RINGS, MeshQuality, _capsule_surface

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    deepest, where = 0.0, None
    touching: set[str] = set()
    for name, a, b, r in hand_capsules(result):
        sd = trimesh.proximity.signed_distance(mesh, _capsule_surface(a, b, r))
        if sd.max() > deepest:
            deepest, where = float(sd.max()), name
        axis_pts = a + np.linspace(0, 1, _RINGS)[:, None] * (b - a)
        _, dist, _ = trimesh.proximity.closest_point(mesh, axis_pts)
        clearance = np.where(mesh.contains(axis_pts), -dist, dist) - r
        if not name.startswith("palm") and clearance.min() <= 0.002:
            touching.add(name.split(".")[0])
    return MeshQuality(deepest, where, tuple(d for d in DIGITS if d in touching), True)


def timed(fn: Callable[[], Any], repeat: int) -> tuple[float, float, Any]:
    """Median wall and CPU seconds (all threads) over ``repeat`` runs, and the result."""
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), out


_CLI = """
import sys, time
sys.path.insert(0, {bench!r})
t0 = time.perf_counter()
import handhold.cli, handhold.grasp
if {peer!r}:
    import object_field
    handhold.grasp.ObjectSdf.from_mesh = staticmethod(object_field.peer_field)
    handhold.grasp.measure_against_mesh = (
        lambda r, h, v, f, tolerance_m=None: object_field.peer_measure(r, h, v, f))
rc = handhold.cli.main(["grasp", {analysis!r}, "--tube", "0", "-o", {out!r}, "--check-mesh"])
wall = time.perf_counter() - t0
# VmHWM: this process's peak resident memory (ru_maxrss would include the parent's).
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM")][0].split()[1]
print("RESULT", rc, wall, int(hwm) / 1024)
"""


def cli_grasp(analysis: Path, out: Path, *, peer: bool) -> tuple[float, float, int, float]:
    code = _CLI.format(
        bench=str(Path(__file__).resolve().parent),
        peer=peer,
        analysis=str(analysis),
        out=str(out),
    )
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT")]
    if not line:
        raise RuntimeError(f"the CLI run failed:\n{p.stdout}\n{p.stderr}")
    _, rc, _, rss_mib = line[0].split()
    return wall, float(rss_mib), int(rc), cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per timing (after path)")
    args = ap.parse_args()
    print(f"machine: {_peers.machine_description()}")
    tmp = Path(tempfile.mkdtemp(prefix="handhold-bench-field-"))
    mesh = load_mesh(synthetic.save_mug(tmp / "mug.obj"))
    v, f = mesh.vertices, mesh.faces
    analysis = analyze(mesh)
    analysis.save(tmp / "mug.json")
    handle = analysis.tubes_of_kind("handle")[0]
    region = GraspRegion.from_analysis(analysis, handle.id, (1, len(handle.sections) - 1))
    hand = HandModel.preset("p50-male")
    print(f"demo mug: {len(v)} vertices, {len(f)} faces, {mesh.diagonal:.3f} m diagonal")

    t_after, tc_after, sdf = timed(lambda: ObjectSdf.from_mesh(v, f), args.repeat)
    t_before, tc_before, sdf_peer = timed(lambda: peer_field(v, f), 1)
    result = grasp(region, hand, obstacle=sdf)
    m_after, _, q = timed(lambda: measure_against_mesh(result, hand, v, f), args.repeat)
    m_before, _, q_peer = timed(lambda: peer_measure(result, hand, v, f), 1)

    rng = np.random.default_rng(0)
    pts = v[rng.integers(0, len(v), 3000)] + rng.normal(scale=0.004, size=(3000, 3))
    exact = np.asarray(_core.signed_distance(v, f, pts)[0])
    err_after = float(np.abs(sdf.sample(pts) - exact).max())
    err_before = float(np.abs(sdf_peer.sample(pts) - exact).max())

    cli_after = [cli_grasp(tmp / "mug.json", tmp / "g.json", peer=False) for _ in range(3)]
    cli_before = cli_grasp(tmp / "mug.json", tmp / "g0.json", peer=True)
    c_after = statistics.median(c[0] for c in cli_after)
    cc_after = statistics.median(c[3] for c in cli_after)
    mem_after = max(c[1] for c in cli_after)

    rows = [
        ("field wall (s)", t_before, t_after, GOALS["field"]),
        ("field CPU, all threads (s)", tc_before, tc_after, None),
        ("measure_against_mesh (s)", m_before, m_after, GOALS["measure"]),
        ("CLI grasp --check-mesh (s)", cli_before[0], c_after, GOALS["cli"]),
        ("CLI grasp CPU (s)", cli_before[3], cc_after, None),
        ("CLI peak memory (MiB)", cli_before[1], mem_after, GOALS["memory"]),
    ]
    load = os.getloadavg()[0]
    print(f"load average during the run: {load:.2f} on {os.cpu_count()} CPUs")
    print()
    print(f"{'quantity':28} {'before':>10} {'after':>10} {'ratio':>8} {'goal':>8}  met")
    for name, b, a, goal in rows:
        ratio = b / a if a > 0 else float("inf")
        met = "" if goal is None else ("yes" if a < goal else "NO")
        g = "" if goal is None else f"{goal:.3g}"
        print(f"{name:28} {b:10.3f} {a:10.3f} {ratio:7.1f}x {g:>8}  {met}")
    print(
        f"{'field max error (mm)':28} {err_before * 1e3:10.3f} {err_after * 1e3:10.3f}"
        f"   (pitch {sdf.pitch_m * 1e3:.3f} mm; grid {sdf.shape}, {math.prod(sdf.shape):,} nodes)"
    )
    print(
        f"measure: deepest {q_peer.deepest_m * 1e3:.3f} mm before, {q.deepest_m * 1e3:.3f} mm "
        f"after; touching {','.join(q_peer.touching)} / {','.join(q.touching)}"
    )
    print(f"CLI exit codes: before {cli_before[2]}, after {[c[2] for c in cli_after]}")
    print(json.dumps({"field_s": t_after, "measure_s": m_after, "cli_s": c_after}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
