"""The stepper's batches give what the one-at-a-time code gives: the approach frames of
every hand on its way, the grips' turns, and the rim-roll pick of every held hand."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from handhold.human import Human, stepper
from handhold.human.agent import grip_turns
from handhold.sim import Simulation
from handhold.smartobject.xmlio import load as read
from handhold.transforms import quat_from_matrix, quat_slerp, quat_to_matrix
from scipy.spatial.transform import Rotation

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_approach_frames_match_the_scalar_slerp() -> None:
    rng = np.random.default_rng(7)
    k = 400
    a = Rotation.random(k, random_state=1).as_matrix()
    b = Rotation.random(k, random_state=2).as_matrix()
    # Near rotations (the linear branch), opposite quaternion signs, and each of
    # Shepperd's four cases (trace > 0, or the largest diagonal x, y or z).
    b[:100] = a[:100] @ Rotation.from_rotvec(rng.normal(size=(100, 3)) * 0.01).as_matrix()
    turns = Rotation.from_euler("xyz", [[180, 0, 0], [0, 180, 0], [0, 0, 180], [0, 0, 0]], True)
    a[100:104] = turns.as_matrix()
    b[104:108] = turns.as_matrix()
    starts, goals = np.tile(np.eye(4), (k, 1, 1)), np.tile(np.eye(4), (k, 1, 1))
    starts[:, :3, :3], goals[:, :3, :3] = a, b
    starts[:, :3, 3], goals[:, :3, 3] = rng.normal(size=(k, 3)), rng.normal(size=(k, 3))
    u, arcs = rng.uniform(0.0, 1.0, k), rng.uniform(0.0, 0.2, k)
    got = stepper.approach_frames(starts, goals, u, arcs)
    for i in range(k):
        want = np.eye(4)
        want[:3, 3] = starts[i, :3, 3] + (goals[i, :3, 3] - starts[i, :3, 3]) * u[i]
        want[1, 3] += arcs[i] * math.sin(math.pi * u[i])
        qa, qb = quat_from_matrix(a[i]), quat_from_matrix(b[i])
        want[:3, :3] = quat_to_matrix(quat_slerp(qa, qb, float(u[i])))
        np.testing.assert_allclose(got[i], want, rtol=0, atol=1e-12, err_msg=str(i))


def test_grip_turns_turn_about_the_grip_line() -> None:
    rng = np.random.default_rng(3)
    axis = rng.normal(size=(50, 3))
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    point, angles = rng.normal(size=(50, 3)), rng.uniform(-math.pi, math.pi, 50)
    got = grip_turns(axis, point, angles)
    want = Rotation.from_rotvec(axis * angles[:, None]).as_matrix()
    np.testing.assert_allclose(got[:, :3, :3], want, atol=1e-12)
    # Every point of the line stays where it is.
    on_line = point + 0.3 * axis
    moved = np.einsum("kij,kj->ki", got[:, :3, :3], on_line) + got[:, :3, 3]
    np.testing.assert_allclose(moved, on_line, atol=1e-12)
    np.testing.assert_array_equal(got[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (50, 1)))


def _reference_pick(
    humans: list[Any], m: np.ndarray, row: tuple[int, str], target: np.ndarray
) -> float:
    """The roll the whole set of tries solved at once picks (the wheel-hold rule)."""
    i, side = row
    arm = humans[i].arms[side]
    rolls = humans[i]._roll_tries(side)
    miss = stepper._roll_misses(humans, m, [row], [target], [rolls])
    exact = miss < 1e-9
    if exact.any():
        return float(rolls[int(np.argmin(np.where(exact, np.abs(rolls), np.inf)))])
    if np.isfinite(miss).any():
        return float(rolls[int(np.argmin(miss))])
    return float(arm.roll_rad)


def test_rim_roll_waves_pick_what_all_tries_at_once_pick(monkeypatch: pytest.MonkeyPatch) -> None:
    so = read(EXAMPLES / "wheel" / "wheel.xml")
    sim = Simulation()
    sim.add_object("wheel", so, position=(0, 1.05, 0))
    h = sim.add_human("op", Human.preset("p95-male"), position=(1.2, 0.0, 2.5), facing=(0, 0, -1))
    w = h.walk_to(("wheel", "FrontPosition"))
    sim.run_until(lambda: w.status != "running", max_s=20)
    grips = [h.grasp("left", ("wheel", "RimLeft")), h.grasp("right", ("wheel", "RimRight"))]
    sim.run_until(lambda: all(g.status != "running" for g in grips), max_s=6)
    sim.scene.start_animation("wheel", "Turn")
    real = stepper.follow_rolls
    seen = {"rows": 0, "missed_nearest": 0, "moved": 0}

    def checked(humans: list[Any], m: np.ndarray, rows: list[Any], targets: list[Any]) -> None:
        want = [_reference_pick(humans, m, r, tg) for r, tg in zip(rows, targets, strict=True)]
        before = [humans[i].arms[side].roll_rad for i, side in rows]
        for (i, side), tg in zip(rows, targets, strict=True):
            tries = humans[i]._roll_tries(side)
            near = tries[int(np.argmin(np.abs(tries)))]
            miss = stepper._roll_misses(humans, m, [(i, side)], [tg], [np.array([near])])
            seen["missed_nearest"] += bool(miss[0] >= 1e-9)
        real(humans, m, rows, targets)
        got = [humans[i].arms[side].roll_rad for i, side in rows]
        assert got == want
        seen["rows"] += len(rows)
        seen["moved"] += sum(g != b for g, b in zip(got, before, strict=True))

    monkeypatch.setattr(stepper, "follow_rolls", checked)
    for _ in range(150):
        sim.step()
    # The run held both hands and went through the later waves, and the roll moved.
    assert seen["rows"] > 200, seen
    assert seen["missed_nearest"] > 10, seen
    assert seen["moved"] > 10, seen
