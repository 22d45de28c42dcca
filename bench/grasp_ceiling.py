"""How far can a rigid-phalanx finger of the model wind round a thin bar? (issue 7)

The realism goal asks every finger to wind >= 0.7 of its ceiling L / (R + r) (finger
length over bar radius plus mean finger radius: a flexible finger lying on the bar).
This script computes, for each finger of every preset hand, the most a finger of the
model can actually wind: in the finger plane across the bar, over every bar position
and every MCP / PIP / DIP flexion within the hand's joint limits, with each capsule
phalanx at most the touch tolerance into the bar, the bar outside the finger's
metacarpal (palm) capsule and the middle and distal phalanges outside it too. The
winding is measured as the grasp search measures it (MCP, PIP, DIP and the fingertip,
the distal capsule's end). Random sampling (400,000 configurations), then SLSQP from the
best six.

If this is below 0.7 of L / (R + r), the goal is out of reach for rigid phalanges and
needs soft pads; it is not (0.80-0.95 at 8-10 mm), so the search's placement was the
limit (see bench/README.md, grasp figures).

Run: ``.venv/bin/python bench/grasp_ceiling.py [--radii 0.008,0.010] [--tolerance 0.002]``
(a few minutes).
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers
from handhold.hand import DIGITS, PRESETS, HandModel

SAMPLES = 400_000
STARTS = 6


def _seg_dist(px, pz, ax, az, bx, bz):  # type: ignore[no-untyped-def]
    dx, dz = bx - ax, bz - az
    dd = dx * dx + dz * dz
    t = np.clip(((px - ax) * dx + (pz - az) * dz) / np.where(dd > 0, dd, 1), 0, 1)
    return np.hypot(ax + t * dx - px, az + t * dz - pz)


def _seg_seg(a, b, c, d, n: int = 9):  # type: ignore[no-untyped-def]
    """Distance between segments ab and cd (cd sampled at n points)."""
    best = np.inf
    for s in np.linspace(0, 1, n):
        px, pz = c[0] + s * (d[0] - c[0]), c[1] + s * (d[1] - c[1])
        best = np.minimum(best, _seg_dist(px, pz, a[0], a[1], b[0], b[1]))
    return best


def evaluate(hand: HandModel, d: int, radius: float, tol: float, x):  # type: ignore[no-untyped-def]
    """Winding and least constraint slack (>= 0 allowed) of finger ``d`` for
    ``x = (bar x, bar z, MCP, PIP, DIP)`` in the finger plane (x distal, z dorsal)."""
    cx, cz, f1, f2, f3 = x
    arrays = hand.to_arrays()
    lengths, radii = hand.lengths[d], hand.radii[d]
    mx = float(hand.origins[d][0])
    palm_r = float(arrays["palm_radii"][d - 1])
    cmc_x = float(arrays["palm_segments"][d - 1][0][0])
    phi = [f1, f1 + f2, f1 + f2 + f3]
    pts = [(mx + 0 * f1, 0 * f1)]
    for k in range(3):
        x0, z0 = pts[-1]
        pts.append((x0 + lengths[k] * np.cos(phi[k]), z0 - lengths[k] * np.sin(phi[k])))
    tip = (pts[3][0] + radii[2] * np.cos(phi[2]), pts[3][1] - radii[2] * np.sin(phi[2]))
    slack = np.full(np.shape(cx), np.inf)
    for k in range(3):
        gap = _seg_dist(cx, cz, *pts[k], *pts[k + 1]) - (radius + radii[k] - tol)
        slack = np.minimum(slack, gap)
    slack = np.minimum(slack, _seg_dist(cx, cz, cmc_x, 0.0, mx, 0.0) - (radius + palm_r - tol))
    for k in (1, 2):
        gap = _seg_seg((cmc_x, 0.0), (mx, 0.0), pts[k], pts[k + 1]) - (radii[k] + palm_r - tol)
        slack = np.minimum(slack, gap)
    ang = [np.arctan2(p[1] - cz, p[0] - cx) for p in (pts[0], pts[1], pts[2], tip)]
    wind = sum((a1 - a0 + np.pi) % (2 * np.pi) - np.pi for a0, a1 in itertools.pairwise(ang))
    return np.abs(wind), slack


def rigid_ceiling(hand: HandModel, d: int, radius: float, tol: float) -> tuple[float, object]:
    """The largest winding (rad) of finger ``d`` round a bar, and its configuration."""
    rng = np.random.default_rng(0)
    lo, hi = hand.lower[d], hand.upper[d]
    mx, l1 = float(hand.origins[d][0]), float(hand.lengths[d][0])
    bounds = [
        (mx - 0.06, mx + l1 + 0.02),
        (-0.07, -0.005),
        (max(lo[1], 0.0), hi[1]),
        (lo[2], hi[2]),
        (lo[3], hi[3]),
    ]
    x = [rng.uniform(a, b, SAMPLES) for a, b in bounds]
    wind, slack = evaluate(hand, d, radius, tol, x)
    wind = np.where(slack >= 0, wind, -1)
    best: tuple[float, object] = (float(wind.max()), None)
    for i in np.argsort(-wind)[:STARTS]:
        x0 = np.array([v[i] for v in x])
        cons = [
            {"type": "ineq", "fun": lambda y: 1e3 * float(evaluate(hand, d, radius, tol, y)[1])}
        ]
        res = minimize(
            lambda y: -float(evaluate(hand, d, radius, tol, y)[0]),
            x0,
            bounds=bounds,
            constraints=cons,
            method="SLSQP",
            options={"maxiter": 80, "ftol": 1e-10},
        )
        w, s = evaluate(hand, d, radius, tol, res.x)
        if s >= -1e-7 and w > best[0]:
            best = (float(w), res.x)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radii", default="0.008,0.010")
    ap.add_argument("--tolerance", type=float, default=0.002)
    args = ap.parse_args()
    print(f"# Rigid-phalanx winding ceiling — {_peers.machine_description()}")
    print("# most winding / L/(R+r) per finger; bar x, z from the MCP (mm) and MCP/PIP/DIP (deg)")
    for radius in (float(r) for r in args.radii.split(",")):
        for preset in PRESETS:
            hand = HandModel.preset(preset)
            cells = []
            for d in range(1, 5):
                w, x = rigid_ceiling(hand, d, radius, args.tolerance)
                flexible = float(hand.lengths[d].sum()) / (radius + float(hand.radii[d].mean()))
                cell = f"{DIGITS[d]} {w / flexible:.2f}"
                if x is not None:
                    bx, bz, *fl = x  # type: ignore[misc]
                    cell += f" ({(bx - hand.origins[d][0]) * 1e3:.0f},{bz * 1e3:.0f}; "
                    cell += "/".join(f"{math.degrees(a):.0f}" for a in fl) + ")"
                cells.append(cell)
            print(f"R {radius * 1e3:4.1f} mm  {preset:10s}  " + " | ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
