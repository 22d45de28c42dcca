"""Skinned hand mesh: generation time, size, closedness, and how well the posed mesh lies
on the posed capsules, for every preset hand.

For each preset (right hand; the left is its mirror image) the mesh is built ``--runs``
times from scratch (cache cleared) and the median wall and CPU time reported, with the
face count and the project's own closed / 2-manifold check. Then it is posed in four
postures: the bind pose, the functional rest posture on a random wrist, a power grasp,
and the grasp the search finds on a free bar of radius 15 mm. For each, every posed
vertex's signed distance to the posed capsules of the bones that move it: the 95th and
99th percentiles and the largest outward and inward values (mm), and the largest for
vertices moved by one bone alone (weight > 0.95). The goal is generation under 1 s; the
distances are what the unit tests bound.

Run: ``.venv/bin/python bench/hand_mesh.py [--runs 5]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers
from handhold import hand_mesh
from handhold.grasp import GraspRegion, grasp
from handhold.hand import PRESETS, HandModel, Posture
from handhold.mesh import Mesh, check_mesh

POWER = Posture.from_angles(
    thumb=(0.4, 0.5, 0.5, 0.6),
    index=(0.05, 1.0, 1.2),
    middle=(0.0, 1.05, 1.25),
    ring=(-0.05, 1.1, 1.3),
    little=(-0.1, 1.15, 1.3),
)
GOAL_SECONDS = 1.0


def _random_wrist(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q[:, 0] *= np.sign(np.linalg.det(q))
    t = np.eye(4)
    t[:3, :3] = q
    t[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    print(_peers.machine_description())
    bar = GraspRegion.from_polyline([[0, 0, -0.1], [0, 0, 0.1]], [0.015, 0.015])
    hand_mesh.HandMesh.from_model(HandModel.preset("p50-male"))  # imports warmed up
    print(
        f"\n{'hand':11s} {'faces':>6s} {'wall s':>7s} {'cpu s':>6s} {'closed':>6s}  "
        f"{'posture':8s} {'p95':>5s} {'p99':>5s} {'out':>5s} {'in':>5s} {'1-bone':>6s}  (mm)"
    )
    slowest = 0.0
    for name in PRESETS:
        hand = HandModel.preset(name)
        walls, cpus = [], []
        for _ in range(args.runs):
            hand_mesh._right_geometry.cache_clear()
            w0, c0 = time.perf_counter(), time.process_time()
            mesh = hand_mesh.HandMesh.from_model(hand)
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
        wall, cpu = statistics.median(walls), statistics.median(cpus)
        slowest = max(slowest, wall)
        closed = "yes" if not check_mesh(Mesh(mesh.vertices, mesh.faces)).problems() else "NO"
        found = grasp(bar, hand)
        cases = [
            ("bind", hand_mesh.BIND_POSTURE, None),
            ("relaxed", Posture.relaxed(), _random_wrist(1)),
            ("power", POWER, _random_wrist(2)),
            ("bar", found.posture, found.wrist_in_object),
        ]
        rigid = mesh.weights[:, 0] > 0.95
        for k, (label, posture, wrist) in enumerate(cases):
            e = mesh.capsule_gap(posture, wrist) * 1e3
            head = (
                f"{name:11s} {len(mesh.faces):6d} {wall:7.3f} {cpu:6.3f} {closed:>6s}"
                if k == 0
                else " " * 38
            )
            print(
                f"{head}  {label:8s} {np.percentile(np.abs(e), 95):5.2f} "
                f"{np.percentile(np.abs(e), 99):5.2f} {e.max():5.2f} {-e.min():5.2f} "
                f"{np.abs(e[rigid]).max():6.2f}"
            )
    ok = slowest < GOAL_SECONDS
    print(f"\ngoal: generation < {GOAL_SECONDS} s (median wall): {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
