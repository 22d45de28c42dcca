"""Simulation frame time with 1, 10, 100 and 1,000 virtual humans, and the arm solver
against a numerical IK library (ikpy) on the same reaches.

Scene: N p50 humans on a grid 2 m apart, each walking 3 m forward while its right hand
reaches a target that circles in front of it (so the arm IK runs every frame for every
human, and the legs' IK too; the target's palm-in rotation is beyond the wrist at most
swivels, so the solver takes its slowest path, and the forearm sinks into the body, so the
clearance search runs). Timed: every ``Simulation.step()`` at 60 Hz with recording off, from
the first; the table gives CPU milliseconds per frame (the process's CPU time, all
threads: what a quiet machine's wall clock would show, and what a loaded one cannot) beside
wall milliseconds, per human, the growth with the count, and whether the frame fits the
16.7 ms budget of 60 Hz.

Peer: the same reach (shoulder frame targets of a feasible 7-DOF arm: wrist position and
hand orientation) solved by our analytic solver (batched, one Rust call) and by ikpy's
numerical optimiser (URDF-style chain of seven revolute joints, full-pose target), for
accuracy (position mm, orientation degrees) and time per solve.

Run: ``.venv/bin/python bench/humans.py [--frames 180] [--counts 1 10 100 1000]``
(ikpy is installed by ``make test``, the ``bench`` extra; without it the peer row says so).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

import numpy as np
from handhold.human import Human
from handhold.human.ik import solve_arms
from handhold.sim import Simulation
from scipy.spatial.transform import Rotation

_PALM_IN = Rotation.from_euler("z", -90, degrees=True).as_matrix()


def scene(n: int) -> Simulation:
    sim = Simulation(record=False)
    body = Human.preset("p50-male")
    side = math.ceil(math.sqrt(n))
    for k in range(n):
        x, z = 2.0 * (k % side), 2.0 * (k // side)
        h = sim.add_human(f"h{k}", body, position=(x, 0.0, z), facing=(0, 0, 1))
        h.walk_to((x, 0.0, z + 3.0), (0.0, 0.0, 1.0))

        def target(t: float, h: object = h) -> np.ndarray:
            root = h.root_matrix()  # type: ignore[attr-defined]
            m = np.eye(4)
            local = np.array([-0.25 + 0.08 * math.cos(2 * t), 1.05 + 0.08 * math.sin(2 * t), 0.35])
            m[:3, :3] = root[:3, :3] @ _PALM_IN
            m[:3, 3] = root[:3, :3] @ local + root[:3, 3]
            return m

        h.reach("right", target, duration_s=0.5)
    return sim


def time_frames(n: int, frames: int) -> dict[str, float]:
    """Milliseconds per frame over every frame of the run from its first step (walk, reach,
    hold): wall and the process's CPU time (every thread, the core's included) at the
    median, p90, p99 and max, and the CPU mean."""
    warm = scene(1)  # imports and caches, outside the timed run
    for _ in range(3):
        warm.step()
    sim = scene(n)
    wall, cpu = [], []
    for _ in range(frames):
        c0, t0 = time.process_time(), time.perf_counter()
        sim.step()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    ms = {"wall": wall, "cpu": cpu}
    out = {
        f"{k}_{q}": float(np.percentile(v, p)) * 1e3
        for k, v in ms.items()
        for q, p in (("med", 50), ("p90", 90), ("p99", 99), ("max", 100))
    }
    out["cpu_mean"] = float(np.mean(cpu)) * 1e3
    return out


def peer(n: int) -> None:
    rng = np.random.default_rng(0)
    l1, l2 = 0.327, 0.256
    wrists, hands = [], []
    for _ in range(n):
        s = Rotation.from_euler(
            "yz", [rng.uniform(-80, -20), rng.uniform(-70, 10)], degrees=True
        ).as_matrix()
        e = Rotation.from_euler("y", -rng.uniform(20, 120), degrees=True).as_matrix()
        w = Rotation.from_euler(
            "xz", [rng.uniform(-40, 40), rng.uniform(-30, 30)], degrees=True
        ).as_matrix()
        x = np.array([1.0, 0, 0])
        wrists.append(s @ x * l1 + s @ e @ x * l2)
        hands.append(s @ e @ w)
    wrists_a, hands_a = np.array(wrists), np.array(hands)
    t0 = time.perf_counter()
    sol = solve_arms(
        upper_m=np.full(n, l1),
        lower_m=np.full(n, l2),
        right=np.zeros(n, bool),
        wrist_in_shoulder=wrists_a,
        hand_in_shoulder=hands_a,
    )
    ours_s = (time.perf_counter() - t0) / n
    x = np.array([1.0, 0, 0])
    got = (
        np.einsum("nij,j->ni", sol.shoulder, x) * l1
        + np.einsum("nij,j->ni", sol.shoulder @ sol.elbow, x) * l2
    )
    pos = np.linalg.norm(got - wrists_a, axis=1) * 1e3
    ori = np.degrees(
        Rotation.from_matrix(
            np.swapaxes(sol.shoulder @ sol.elbow @ sol.wrist, 1, 2) @ hands_a
        ).magnitude()
    )
    print(
        f"| handhold analytic (Rust, batched) | {n} | {ours_s * 1e6:.1f} us | "
        f"{np.median(pos):.2e} / {pos.max():.2e} | {np.median(ori):.2e} / {ori.max():.2e} |"
    )
    try:
        from ikpy.chain import Chain
        from ikpy.link import OriginLink, URDFLink
    except ImportError:
        print("| ikpy | - | not installed (make test installs it; or pip install ikpy) | | |")
        return
    links = [OriginLink()]
    axes = [(0, 1, 0), (0, 0, 1), (1, 0, 0), (0, 1, 0), (1, 0, 0), (0, 0, 1), (0, 1, 0)]
    offsets = [(0, 0, 0), (0, 0, 0), (0, 0, 0), (l1, 0, 0), (0, 0, 0), (l2, 0, 0), (0, 0, 0)]
    for k, (ax, off) in enumerate(zip(axes, offsets, strict=True)):
        links.append(
            URDFLink(
                name=f"j{k}", origin_translation=off, origin_orientation=(0, 0, 0), rotation=ax
            )
        )
    chain = Chain(links, active_links_mask=[False] + [True] * 7)
    m = min(n, 100)
    errs_p, errs_o = [], []
    t0 = time.perf_counter()
    for k in range(m):
        goal = np.eye(4)
        goal[:3, :3], goal[:3, 3] = hands_a[k], wrists_a[k]
        q = chain.inverse_kinematics_frame(goal, orientation_mode="all")
        fk = chain.forward_kinematics(q)
        errs_p.append(np.linalg.norm(fk[:3, 3] - wrists_a[k]) * 1e3)
        errs_o.append(np.degrees(Rotation.from_matrix(fk[:3, :3].T @ hands_a[k]).magnitude()))
    ik_s = (time.perf_counter() - t0) / m
    print(
        f"| ikpy {__import__('ikpy').__version__} (scipy optimiser, one by one) | {m} | "
        f"{ik_s * 1e3:.1f} ms | {np.median(errs_p):.2e} / {max(errs_p):.2e} | "
        f"{np.median(errs_o):.2e} / {max(errs_o):.2e} |"
    )
    print(f"\nanalytic / ikpy time per solve: 1 : {ik_s / ours_s:.0f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=180)
    ap.add_argument("--counts", type=int, nargs="+", default=[1, 10, 100, 1000])
    args = ap.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, load average {os.getloadavg()[0]:.1f}\n"
    )
    print(
        f"Every frame of {args.frames} (60 Hz: {args.frames / 60:.1f} s of walking, reaching "
        "and holding) from the first step.\n"
    )
    print(
        "| humans | CPU ms / frame (median / p90 / p99 / max) | CPU mean | "
        "wall ms / frame (median / p90 / p99 / max) | CPU ms per human | "
        "CPU growth vs previous row | every frame fits 60 Hz (CPU max <= 16.7 ms) |"
    )
    print("|---|---|---|---|---|---|---|")
    prev: tuple[int, float] | None = None
    for n in args.counts:
        r = time_frames(n, args.frames)
        cpu = r["cpu_med"]
        growth = f"x{cpu / prev[1]:.1f} for x{n / prev[0]:g} humans" if prev else "-"
        prev = (n, cpu)
        cpu_q, wall_q = (
            " / ".join(f"{r[f'{clock}_{q}']:.2f}" for q in ("med", "p90", "p99", "max"))
            for clock in ("cpu", "wall")
        )
        print(
            f"| {n} | {cpu_q} | {r['cpu_mean']:.2f} | {wall_q} | {cpu / n:.3f} | {growth} | "
            f"{'yes' if r['cpu_max'] <= 16.7 else 'no'} |"
        )
    print(
        "\nCPU: the process's CPU time (all threads; time.process_time) per frame. Wall is "
        "what a quiet machine gives; on a loaded one it is several times the CPU time."
    )
    print(
        "\n| arm IK | solves | time per solve | position error mm (median / max) | "
        "orientation error deg (median / max) |"
    )
    print("|---|---|---|---|---|")
    peer(1000)


if __name__ == "__main__":
    main()
