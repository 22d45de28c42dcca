"""Grasp realism: do the grasps look like a person's? Free bars and real mug handles.

Measured on every returned grasp from the posture itself (``handhold.realism``, numpy, the
same whichever version of the search produced it):

- **winding** of each taking-part finger round the tube's local axis (MCP to fingertip,
  in the plane across the axis) as a fraction of its ceiling L / (R + r);
- **region contacts**: digits with a segment touching the grasp region itself (within
  the touch band of the region's capsules), not merely some part of the object;
- **thumb opposition** (closed thumb): the thumb tip a quarter-turn or more round the axis
  from the palm, MCP + IP flexed, touching;
- **wrap-model error**: mean absolute difference (deg) of the finger flexions from the
  Buchholz & Armstrong cylinder-wrap model for the same wrist pose, on free cylinders of
  2-7.6 cm diameter;
- on mug handles: grasps in which at least two fingers pass round the handle (>= 180 deg)
  and touch it; inside segments; the deepest point inside the real mesh.

Bars: radius 8-25 mm (every finger >= 0.7 of its ceiling, thumb opposes, wrap-model error
<= 12 deg are the goals) and 10-38 mm for the wrap model. Handles: the bundled demo mug
and the PSB cups 21-24 (``../shared/data/psb``) scaled to 10 cm, grasped with the whole
object as obstacle (>= 90 % of grasps with two fingers round the handle for every preset
hand). Four preset hands, ``--seeds`` seeds each. Writes a contact sheet (handles x
hands) to ``--sheet``.

Run: ``.venv/bin/python bench/grasp_realism.py [--seeds 5] [--sheet out/grasp-realism.png]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers
import _psb
import handhold
from handhold import synthetic
from handhold.grasp import GraspParams, GraspRegion, ObjectSdf, grasp, measure_against_mesh
from handhold.hand import DIGITS, PRESETS, HandModel
from handhold.realism import fingertip_path, winding_rad, wrap_model_error_deg

CUP_SIZE_M = 0.10
BAR_RADII_M = (0.008, 0.010, 0.0125, 0.015, 0.0175, 0.020, 0.0225, 0.025)
WRAP_MODEL_RADII_M = (0.010, 0.015, 0.020, 0.025, 0.030, 0.038)
GOAL_FRACTION, GOAL_WRAP_DEG, GOAL_ROUND = 0.7, 12.0, 0.9
FINGERS = DIGITS[1:]


def _nearest_capsule(region: GraspRegion, p: np.ndarray) -> int:
    a, b = region.segments[:, 0], region.segments[:, 1]
    d = b - a
    s = np.clip(((p - a) * d).sum(1) / (d * d).sum(1), 0, 1)
    return int(np.argmin(np.linalg.norm(a + s[:, None] * d - p, axis=1) - region.radii))


def measure(result, hand: HandModel, region: GraspRegion, tol: float) -> dict:  # type: ignore[no-untyped-def]
    """Realism figures of one grasp, from its posture and segments."""
    wind, frac = {}, {}
    for d in FINGERS:
        path = fingertip_path(hand, result.posture, result.wrist_in_object, d)
        i = _nearest_capsule(region, path[2])
        a, b = region.segments[i]
        w = winding_rad(path, a, b - a)
        di = DIGITS.index(d)
        ceiling = float(hand.lengths[di].sum()) / (region.radii[i] + float(hand.radii[di].mean()))
        wind[d], frac[d] = w, w / ceiling
    band = {s.name.split(".")[0] for s in result.segments if -tol < s.clearance_m <= 0.0}
    taking = [d for d in FINGERS if not hasattr(result, "digits") or result.digits[d].takes_part]
    round_ = [d for d in taking if wind[d] >= math.pi and d in band]
    t = result.posture.angles[0]
    thumb_touch = any(s.name.startswith("thumb") and s.state == "touching" for s in result.segments)
    opposes = getattr(result, "thumb_opposes", None)
    if opposes is None:  # the search before the realism work does not report it
        opposes = thumb_touch and t[2] + t[3] >= math.radians(10)
    return {
        "wind": wind,
        "frac": frac,
        "taking": taking,
        "region": band,
        "round": round_,
        "opposes": bool(opposes),
        "inside": sum(s.state == "inside" for s in result.segments),
    }


def _table(head: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    print("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)))
    sys.stdout.flush()


def bars(seeds: int, by_radius: list[list[str]]) -> list[list[str]]:
    """Rows of the bar table; appends to ``by_radius`` each hand's worst finger per radius."""
    rows = []
    for preset in PRESETS:
        hand = HandModel.preset(preset)
        fr: dict[str, list[float]] = {d: [] for d in FINGERS}
        worst_at: dict[float, float] = {}
        ok = opp = n = 0
        for r in BAR_RADII_M:
            bar = GraspRegion.from_polyline([[0, 0, -0.1], [0, 0, 0.1]], [r, r])
            for s in range(seeds):
                res = grasp(bar, hand, GraspParams(seed=s))
                n += 1
                if not res.success:
                    continue
                ok += 1
                m = measure(res, hand, bar, GraspParams().touch_tolerance_m)
                for d in m["taking"]:
                    fr[d].append(m["frac"][d])
                    worst_at[r] = min(worst_at.get(r, math.inf), m["frac"][d])
                opp += m["opposes"]
        errs = []
        for r in WRAP_MODEL_RADII_M:
            bar = GraspRegion.from_polyline([[0, 0, -0.1], [0, 0, 0.1]], [r, r])
            res = grasp(bar, hand, GraspParams(grasp_type="power", spread_rad=0.0))
            if res.success:
                errs.append(
                    wrap_model_error_deg(
                        hand, res.posture, res.wrist_in_object, [0, 0, 0], [0, 0, 1], r
                    )
                )
        worst = min((min(v) for v in fr.values() if v), default=float("nan"))
        by_radius.append([preset, *(f"{worst_at.get(r, math.nan):.2f}" for r in BAR_RADII_M)])
        rows.append(
            [
                preset,
                f"{ok}/{n}",
                *(
                    f"{min(fr[d]):.2f}/{statistics.median(fr[d]):.2f}" if fr[d] else "-"
                    for d in FINGERS
                ),
                f"{opp}/{ok}",
                f"{statistics.mean(errs):.1f}" if errs else "-",
                "PASS"
                if ok == n
                and worst >= GOAL_FRACTION
                and opp == ok
                and errs
                and max(errs) <= GOAL_WRAP_DEG
                else "FAIL",
            ]
        )
    return rows


def handles() -> list[tuple[str, np.ndarray, np.ndarray]]:
    out = []
    mug = synthetic.mug(edge_length=synthetic.edge_length_for_level(0))
    out.append(("demo mug", mug.vertices, mug.faces))
    return out + _psb.scaled_cups(CUP_SIZE_M)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--sheet", default="out/grasp-realism.png")
    args = ap.parse_args()
    print(f"# Grasp realism — {_peers.machine_description()}")
    print(
        f"\nFree bars, radius {BAR_RADII_M[0] * 1e3:g}-{BAR_RADII_M[-1] * 1e3:g} mm, "
        f"{args.seeds} seeds"
    )
    head = [
        "hand",
        "success",
        *(f"{d} min/med" for d in FINGERS),
        "thumb opposes",
        "wrap err deg",
        "goal",
    ]
    by_radius: list[list[str]] = []
    _table(head, bars(args.seeds, by_radius))
    print("\nWorst finger's winding / ceiling by bar radius (goal >= 0.7)")
    _table(["hand", *(f"{r * 1e3:g} mm" for r in BAR_RADII_M)], by_radius)

    print("\nMug handles with the whole object as obstacle (cups scaled to 10 cm)")
    rows, times, sheet = [], [], []
    tol = GraspParams().touch_tolerance_m
    for name, v, f in handles():
        analysis = handhold.analyze(handhold.Mesh(v, f))
        tube = max(analysis.tubes_of_kind("handle"), key=lambda t: t.length_m)
        region = GraspRegion.from_analysis(analysis, tube.id, (1, len(tube.sections) - 1))
        sdf = ObjectSdf.from_mesh(v, f)
        for preset in PRESETS:
            hand = HandModel.preset(preset)
            ok = round_ = inside = 0
            winds: list[float] = []
            contacts: dict[str, int] = {d: 0 for d in DIGITS}
            first = None
            for s in range(args.seeds):
                t0 = time.perf_counter()
                res = grasp(region, hand, GraspParams(seed=s), obstacle=sdf)
                times.append(time.perf_counter() - t0)
                m = measure(res, hand, region, tol)
                if not res.success:
                    continue
                inside += m["inside"]
                ok += 1
                first = first or res
                round_ += len(m["round"]) >= 2
                winds.append(math.degrees(m["wind"]["index"]))
                for d in m["region"] & set(DIGITS):
                    contacts[d] += 1
            deep = "-"
            if first is not None:
                q = measure_against_mesh(first, hand, v, f)
                deep = f"{q.deepest_m * 1e3:.2f}"
                sheet.append((f"{name}", preset, v, f, first, hand))
            rows.append(
                [
                    name,
                    preset,
                    f"{tube.average_radius_m * 1e3:.1f}",
                    f"{ok}/{args.seeds}",
                    f"{round_}/{args.seeds}",
                    f"{statistics.median(winds):.0f}" if winds else "-",
                    " ".join(f"{d[0]}{contacts[d]}" for d in DIGITS),
                    str(inside),
                    deep,
                    "PASS" if round_ >= GOAL_ROUND * args.seeds and inside == 0 else "FAIL",
                ]
            )
    head = [
        "handle",
        "hand",
        "R mm",
        "success",
        ">=2 round",
        "index wind deg",
        "region contacts",
        "inside",
        "deepest mm",
        "goal",
    ]
    _table(head, rows)
    print(
        f"\ntime per grasp: median {statistics.median(times) * 1e3:.2f} ms, "
        f"p99 {np.percentile(times, 99) * 1e3:.2f} ms over {len(times)} grasps"
    )
    from handhold.grasp_views import SheetCell, contact_sheet

    path = Path(args.sheet)
    path.parent.mkdir(parents=True, exist_ok=True)
    cells = [SheetCell(row, col, v, f, res, hand) for row, col, v, f, res, hand in sheet]
    contact_sheet(cells, path, view="fingertips")
    print(f"contact sheet: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
