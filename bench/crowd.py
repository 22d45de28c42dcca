"""Crowd benchmark: N scripted humans share N/2 wheels by claims (issue 12).

Each human runs one Lua script (in its own sandboxed Lua state): pick a free wheel by a
semantic query (``FreeSlots("turn", Human)``, nearest first), claim it, walk to it, reach
its rim, turn it (its 4 s animation), release the claim and pick the next. Measured for
N = 10, 100, 1000 over 10 simulated seconds at 60 Hz: the median, 95th and 99th percentile,
max and mean CPU time (the process's, all threads) of one step (simulation + scripts) and
the share of steps over the 16.7 ms of 60 Hz, the median and p95 wall time, the
scripts' share, events per CPU and per wall second, and the checks that no event was lost
(every claim released or still held by a running script, every action ended or running, no
script failure). On a loaded machine read the CPU columns: wall time there is several
times the CPU time.

``--humans double`` (the default) uses the kinematic stand-in of the script tests
(``tests/unit/script_double.py``): the numbers are then the cost of the scripts, the
scheduler, the scene's claims, queries and animations, not of bodies and IK.
``--humans real`` uses the virtual humans (``handhold.sim.Simulation``: skeletons, walking,
arm IK); the column "scripts" is the scripts' share in both.

    .venv/bin/python bench/crowd.py [--n 10 100 1000] [--seconds 10] [--humans real]
        [--reach-starts 4]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from handhold.scene import Scene  # noqa: E402
from handhold.script.runner import ScriptRunner  # noqa: E402
from handhold.sim import ClaimChanged  # noqa: E402
from handhold.smartobject import load as load_smart_object  # noqa: E402

from tests.unit.script_double import DoubleSim  # noqa: E402

SCRIPT = """
while true do
  local slot = FreeSlots("turn", Human)[1]
  local claim = slot and Human:TryClaim(slot)
  if claim then
    local wheel = Object(slot.object)
    Human:WalkTo(wheel.FrontPosition)
    WaitUntilEvent(WalkReached(Human), 20)
    Human:Reach(wheel.LeftHand)
    WaitUntilEvent(ReachReached(Human), 5)
    wheel:StartAnim(wheel.Turn)
    WaitUntilEvent(AnimFinished(wheel.Turn), 10)
    claim:Release()
  else
    Wait(0.5)
  end
end
"""


def one(
    n: int, seconds: float, humans: str = "double", reach_starts: int | None = None
) -> dict[str, float]:
    so = load_smart_object(REPO / "examples" / "wheel" / "wheel.xml")
    scene = Scene()
    wheels = max(1, n // 2)
    side = int(wheels**0.5) + 1
    for i in range(wheels):
        scene.add_object(f"wheel{i}", so, position=(3.0 * (i % side), 1.05, 3.0 * (i // side)))
    sim: Any
    if humans == "real":
        import handhold.human.stepper  # noqa: F401  (imports outside the timed steps, as humans.py)
        from handhold.human import Human
        from handhold.sim import Simulation

        sim = Simulation(scene, record=False, reach_starts_per_step=reach_starts)
        body = Human.preset("p50-male")
        for i in range(n):
            at = (3.0 * (i % side) + 0.5, 0.0, 3.0 * (i // side) + 1.5)
            sim.add_human(f"h{i}", body, position=at)
    else:
        sim = DoubleSim(scene)
        for i in range(n):
            at = (3.0 * (i % side) + 0.5, 0.0, 3.0 * (i // side) + 1.5)
            sim.add_human(f"h{i}", position=at)
    runner = ScriptRunner(sim)
    for i in range(n):
        runner.add_lua(SCRIPT, name=f"crowd{i}.lua", bindings={"Human": f"human:h{i}"})
    frames, script_s, cpu, script_cpu = [], [], [], []
    start_all, cpu_all = time.perf_counter(), time.process_time()
    steps = round(seconds * 60)
    runner.scheduler.run_ready()  # the scripts' first resume (their first query) at t = 0
    runner._started = True
    for _ in range(steps):
        t0, c0 = time.perf_counter(), time.process_time()
        sim.step()
        t1, c1 = time.perf_counter(), time.process_time()
        runner.scheduler.run_ready()
        t2, c2 = time.perf_counter(), time.process_time()
        frames.append(t2 - t0)
        script_s.append(t2 - t1)
        cpu.append(c2 - c0)
        script_cpu.append(c2 - c1)
    wall = time.perf_counter() - start_all
    cpu_total = time.process_time() - cpu_all
    hist = scene.events.history
    claims = [e for e in hist if isinstance(e, ClaimChanged)]
    taken = sum(1 for e in claims if e.new == "claimed")
    freed = sum(1 for e in claims if e.new == "free")
    held = len(scene.claims())
    actions = [a for h in runner.hosts.values() for a in h.actions.values()]
    ended_wrong = sum(1 for a in actions if a.status == "failed" and not a.reason)
    frames.sort()
    cpu.sort()
    return {
        "n": n,
        "median_ms": statistics.median(frames) * 1e3,
        "p95_ms": frames[int(0.95 * (len(frames) - 1))] * 1e3,
        "cpu_median_ms": statistics.median(cpu) * 1e3,
        "cpu_p95_ms": cpu[int(0.95 * (len(cpu) - 1))] * 1e3,
        "cpu_p99_ms": cpu[int(0.99 * (len(cpu) - 1))] * 1e3,
        "cpu_max_ms": cpu[-1] * 1e3,
        "cpu_over_pct": 100.0 * sum(1 for c in cpu if c > 1 / 60) / len(cpu),
        "cpu_mean_ms": cpu_total / steps * 1e3,
        "scripts_ms": statistics.mean(script_s) * 1e3,
        "scripts_cpu_ms": statistics.mean(script_cpu) * 1e3,
        "events_per_s": len(hist) / wall,
        "events_per_cpu_s": len(hist) / cpu_total,
        "realtime": (seconds / wall),
        "realtime_cpu": (seconds / cpu_total),
        "uses": freed,
        "lost": (taken - freed - held) + ended_wrong + len(runner.failures),
    }


def query_cost(objects: int, repeat: int = 200) -> tuple[float, float]:
    """CPU ms of one ``FreeSlots("turn", near)`` query over ``objects`` wheels, half of them
    claimed: the scene's free-slot index against the scan of every object it replaced."""
    so = load_smart_object(REPO / "examples" / "wheel" / "wheel.xml")
    scene = Scene()
    side = int(objects**0.5) + 1
    for i in range(objects):
        scene.add_object(f"wheel{i}", so, position=(3.0 * (i % side), 1.05, 3.0 * (i // side)))
    for i in range(0, objects, 2):
        scene.claim_slot(f"h{i}", f"wheel{i}", "operator")
    here = np.array([10.0, 0.0, 10.0])

    def scan() -> list[tuple[str, str]]:
        hits = []
        for inst in scene.instances():
            free = scene.free_slots(inst.name)
            d = float(((scene.world_matrix(inst.name)[:3, 3] - here) ** 2).sum())
            hits += [(d, inst.name, s.name) for s in inst.definition.slots if s.name in free]
        return [(o, s) for _, o, s in sorted(hits)]

    if scan() != scene.free_slots_offering("turn", near=here):
        raise AssertionError("the index and the scan disagree")

    def index() -> list[tuple[str, str]]:
        return scene.free_slots_offering("turn", near=here)

    out = []
    for query in (index, scan):
        c = time.process_time()
        for _ in range(repeat):
            query()
        out.append((time.process_time() - c) / repeat * 1e3)
    return out[0], out[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--humans", choices=["double", "real"], default="double")
    ap.add_argument(
        "--reach-starts",
        type=int,
        default=None,
        help="real humans: at most this many reaches start in one step, the rest in the next "
        "(Simulation(reach_starts_per_step=...)); default: all at once",
    )
    args = ap.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; {args.seconds:g} simulated s at 60 Hz; "
        f"humans: {args.humans}"
        + (f", reach starts per step {args.reach_starts}" if args.reach_starts else "")
    )
    print(
        f"{'N':>5}  {'CPU ms/step med / p95 / p99 / max / mean':>40}  {'> 16.7 ms':>9}  "
        f"{'wall ms/step med / p95':>22}  "
        f"{'scripts CPU / wall ms':>21}  {'events/CPU s':>12}  {'events/s':>8}  "
        f"{'x real time CPU / wall':>22}  {'uses':>5}  {'lost':>4}"
    )
    for n in args.n:
        r = one(n, args.seconds, args.humans, args.reach_starts)
        print(
            f"{r['n']:>5}  "
            f"{r['cpu_median_ms']:>8.2f} / {r['cpu_p95_ms']:>6.2f} / {r['cpu_p99_ms']:>6.2f} / "
            f"{r['cpu_max_ms']:>6.2f} / {r['cpu_mean_ms']:>6.2f}  {r['cpu_over_pct']:>8.1f}%  "
            f"{r['median_ms']:>13.2f} / {r['p95_ms']:>6.2f}  "
            f"{r['scripts_cpu_ms']:>12.2f} / {r['scripts_ms']:>6.2f}  "
            f"{r['events_per_cpu_s']:>12.0f}  {r['events_per_s']:>8.0f}  "
            f"{r['realtime_cpu']:>13.2f} / {r['realtime']:>6.2f}  "
            f"{r['uses']:>5.0f}  {r['lost']:>4.0f}"
        )
    print(
        "CPU: the process's CPU time (all threads); 'x real time CPU' is simulated seconds per "
        "CPU second (what a quiet machine's wall clock gives)."
    )
    print("goal: N = 100 at 60 Hz in real time (step under 16.7 ms, x real time >= 1), lost = 0")
    index_ms, scan_ms = query_cost(500)
    print(
        f"FreeSlots query over 500 wheels (half claimed), CPU ms: index {index_ms:.3f}, "
        f"scan of every object {scan_ms:.3f} (x{scan_ms / index_ms:.0f})"
    )


if __name__ == "__main__":
    main()
