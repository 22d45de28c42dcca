"""Segment-segment distance: accuracy against an exact oracle, and speed, beside peers.

Accuracy is the worst absolute error against the exact rational minimum of
``bench/_exact.py`` (50-digit square root) on three sets: random pairs in [-1, 1]^3,
GTE-style near-parallel pairs (angles down to 1e-9 rad, many of them crossing or nearly
crossing), and finger-scale pairs in metres (20-50 mm segments 1-2 mm apart).

Implementations:

- ours: ``handhold._core`` (Rust port of Eberly's ``ComputeRobust``). "single" is one
  Python call of ``_core.segment_distance`` per query, so it is mostly the Python call
  and argument conversion; "batch" is ``_core.segment_distances`` on arrays of
  ``--batch`` pairs, validation and copying included, per pair;
- ours, Rust loop: the same core function in a compiled loop, timed in the
  ``bench/parry_peer`` binary beside parry (no Python at all);
- parry3d-f64 0.31.1 (crates.io): segment-segment closest points (Ericson's method) and
  ``query::distance`` on radius-0 capsules (GJK), compiled loops in ``bench/parry_peer``;
- coal 3.0.3 and python-fcl 0.7 (PyPI): capsule-capsule distance with radius 0, so
  the capsule distance is the segment distance. A capsule lies along its local z axis
  with the *full* length ``lz``, so each segment becomes a transform (rotation taking
  z to the segment's direction, translation to its midpoint) and ``lz = |P1 - P0|``.
  The transform rounds the end points by about one ulp, which is part of what these
  peers' users get. Their "single" time is one ``distance`` call with the shapes,
  transforms, request and result built beforehand; they have no batch API.

The batch timing set is ``--batch`` pairs drawn from the three sets' generators in
equal parts and shuffled (so branch prediction cannot learn one kind of pair).

Setup: the peers are installed if missing (``python -m pip install coal python-fcl``
into this interpreter's environment; the parry peer is built with ``cargo build
--release --manifest-path bench/parry_peer/Cargo.toml``, about a minute the first time).

Run: ``.venv/bin/python bench/capsule_distance.py [--batch 1000000] [--quick]``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _exact
import _peers
from handhold import _core

BENCH = Path(__file__).resolve().parent
PARRY_DIR = BENCH / "parry_peer"
PARRY_BIN = PARRY_DIR / "target" / "release" / "parry_peer"

#: Goal: nanoseconds per query of ours in batch.
GOAL_BATCH_NS = 60.0

Pairs = npt.NDArray[np.float64]
Row = dict[str, Any]


def _peer_module(name: str, pip_name: str) -> ModuleType | None:
    """Import a peer, installing it with pip first if it is missing."""
    try:
        return importlib.import_module(name)
    except ImportError:
        pass
    print(f"installing {pip_name} ...", file=sys.stderr)
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", pip_name],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        print(f"could not install {pip_name}: {proc.stderr.strip()}", file=sys.stderr)
        return None
    importlib.invalidate_caches()
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        print(f"{pip_name} installed but does not import: {exc}", file=sys.stderr)
        return None


def _build_parry() -> bool:
    proc = subprocess.run(
        ["cargo", "build", "--release", "-q", "--manifest-path", str(PARRY_DIR / "Cargo.toml")],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0 or not PARRY_BIN.is_file():
        print(f"parry peer build failed:\n{proc.stderr.strip()}", file=sys.stderr)
        return False
    return True


def _run_parry(pairs: Pairs, repeats: int) -> tuple[dict[str, Any], dict[str, Pairs]]:
    """Run the parry peer binary on ``pairs``: its JSON line and its distances."""
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "pairs.bin"
        src.write_bytes(np.ascontiguousarray(pairs, dtype="<f8").tobytes())
        prefix = str(Path(tmp) / "out")
        proc = subprocess.run(
            [str(PARRY_BIN), str(src), prefix, str(repeats)],
            capture_output=True,
            text=True,
            check=False,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"parry_peer failed:\n{proc.stderr.strip()}")
        info: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
        dists = {
            k: np.fromfile(f"{prefix}.{k}.bin", dtype="<f8")
            for k in ("ours", "parry_seg", "parry_gjk")
        }
    return info, dists


def _z_to(u: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """A rotation matrix taking the z axis to the direction of ``u`` (identity for 0).

    Rodrigues' formula about ``z x u``, which is well conditioned only when ``u`` is
    in the upper half space; for a downward ``u`` it rotates z to ``-u`` and then
    composes with the half turn about x (z to -z), so the matrix is orthogonal to
    rounding for every direction.
    """
    n = float(np.linalg.norm(u))
    if n == 0.0:
        return np.eye(3)
    u = u / n
    flip = u[2] < 0.0
    if flip:
        u = -u
    c = float(u[2])  # >= 0, so 1 + c >= 1
    vx = np.array([[0.0, 0.0, u[0]], [0.0, 0.0, u[1]], [-u[0], -u[1], 0.0]])  # [z x u]_x
    r: npt.NDArray[np.float64] = np.eye(3) + vx + vx @ vx / (1.0 + c)
    if flip:
        r = r @ np.diag([1.0, -1.0, -1.0])
    return r


def _placements(pairs: Pairs) -> list[tuple[float, Any, Any, float, Any, Any]]:
    """Per pair: (lz, R, t) of each segment as a z-axis capsule."""
    out = []
    for p0, p1, q0, q1 in pairs:
        out.append(
            (
                float(np.linalg.norm(p1 - p0)),
                _z_to(p1 - p0),
                0.5 * (p0 + p1),
                float(np.linalg.norm(q1 - q0)),
                _z_to(q1 - q0),
                0.5 * (q0 + q1),
            )
        )
    return out


def _coal_setup(coal: ModuleType, pairs: Pairs) -> list[Callable[[], float]]:
    req = coal.DistanceRequest()
    res = coal.DistanceResult()
    calls = []
    for lp, rp, tp, lq, rq, tq in _placements(pairs):
        c1, c2 = coal.Capsule(0.0, lp), coal.Capsule(0.0, lq)
        t1, t2 = coal.Transform3s(rp, tp), coal.Transform3s(rq, tq)

        def call(c1: Any = c1, t1: Any = t1, c2: Any = c2, t2: Any = t2) -> float:
            res.clear()
            return float(coal.distance(c1, t1, c2, t2, req, res))

        calls.append(call)
    return calls


def _fcl_setup(fcl: ModuleType, pairs: Pairs) -> list[Callable[[], float]]:
    req = fcl.DistanceRequest()
    calls = []
    for lp, rp, tp, lq, rq, tq in _placements(pairs):
        o1 = fcl.CollisionObject(fcl.Capsule(0.0, lp), fcl.Transform(rp, tp))
        o2 = fcl.CollisionObject(fcl.Capsule(0.0, lq), fcl.Transform(rq, tq))

        def call(o1: Any = o1, o2: Any = o2) -> float:
            return float(fcl.distance(o1, o2, req, fcl.DistanceResult()))

        calls.append(call)
    return calls


def _time_calls(calls: list[Callable[[], float]], repeats: int = 3) -> float:
    """Best-of-``repeats`` ns per call over the list."""
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        for c in calls:
            c()
        best = min(best, time.perf_counter() - t)
    return best * 1e9 / max(len(calls), 1)


def _ours_single_ns(pairs: Pairs, repeats: int = 3) -> float:
    args = [tuple(x.tolist() for x in p) for p in pairs]
    f = _core.segment_distance
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        for p0, p1, q0, q1 in args:
            f(p0, p1, q0, q1)
        best = min(best, time.perf_counter() - t)
    return best * 1e9 / len(args)


def _ours_batch_ns(pairs: Pairs, repeats: int = 5) -> float:
    a = np.ascontiguousarray(pairs[:, :2])
    b = np.ascontiguousarray(pairs[:, 2:])
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        _core.segment_distances(a, b)
        best = min(best, time.perf_counter() - t)
    return best * 1e9 / len(pairs)


def _matrix_ns(pairs: Pairs, repeats: int = 3) -> float:
    k = int(np.sqrt(len(pairs)))
    a = np.ascontiguousarray(pairs[:k, :2])
    b = np.ascontiguousarray(pairs[k : 2 * k, 2:])
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        _core.distance_matrix(a, b)
        best = min(best, time.perf_counter() - t)
    return best * 1e9 / (k * k)


def _fmt_err(x: float | None) -> str:
    return "-" if x is None else ("NaN!" if np.isnan(x) else f"{x:.1e}")


def _fmt_ns(x: float | None) -> str:
    return "-" if x is None else f"{x:,.1f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch", type=int, default=1_000_000, help="pairs in the batch timing")
    ap.add_argument("--quick", action="store_true", help="smaller accuracy sets (a smoke run)")
    args = ap.parse_args()

    scale = 10 if args.quick else 1
    sets: dict[str, Pairs] = {
        "random": _exact.random_pairs(3000 // scale, seed=100),
        "near-parallel": _exact.near_parallel_pairs(5000 // scale, seed=101, min_angle=1e-9),
        "finger-scale": _exact.finger_pairs(2000 // scale, seed=102),
    }
    t0 = time.perf_counter()
    exact = {k: _exact.exact_distances(v) for k, v in sets.items()}
    t_exact = time.perf_counter() - t0

    rng = np.random.default_rng(103)
    third = max(args.batch // 3, 1)
    timing = np.concatenate(
        [
            _exact.random_pairs(third, seed=104),
            _exact.near_parallel_pairs(third, seed=105),
            _exact.finger_pairs(args.batch - 2 * third, seed=106),
        ]
    )
    timing = timing[rng.permutation(len(timing))]
    single_set = timing[:20_000]

    rows: list[Row] = []

    def accuracy(fn: Callable[[Pairs], npt.ArrayLike]) -> dict[str, float]:
        out = {}
        for name, pairs in sets.items():
            err = _exact.errors(exact[name], fn(pairs))
            out[name] = float(np.nan if np.isnan(err).any() else err.max())
        return out

    # Ours, through Python.
    ours_acc = accuracy(lambda p: _core.segment_distances(p[:, :2].copy(), p[:, 2:].copy())[0])
    rows.append(
        {
            "name": "ours (handhold, Eberly ComputeRobust, Rust via PyO3)",
            **ours_acc,
            "single": _ours_single_ns(single_set),
            "batch": _ours_batch_ns(timing),
            "peer": False,
        }
    )

    # Rust loops: ours and parry in one binary.
    if _build_parry():
        acc_runs = {name: _run_parry(p, 1)[1] for name, p in sets.items()}
        info, _ = _run_parry(timing, 5)

        def from_runs(key: str) -> dict[str, float]:
            out = {}
            for name in sets:
                err = _exact.errors(exact[name], acc_runs[name][key])
                out[name] = float(np.nan if np.isnan(err).any() else err.max())
            return out

        rows.append(
            {
                "name": "ours, compiled Rust loop (no Python)",
                **from_runs("ours"),
                "single": None,
                "batch": info["ours_ns"],
                "peer": False,
            }
        )
        rows.append(
            {
                "name": "parry3d-f64 0.31.1 segment-segment (Ericson)",
                **from_runs("parry_seg"),
                "single": None,
                "batch": info["parry_seg_ns"],
                "peer": True,
            }
        )
        rows.append(
            {
                "name": "parry3d-f64 0.31.1 capsule query::distance (GJK, r=0)",
                **from_runs("parry_gjk"),
                "single": None,
                "batch": info["parry_gjk_ns"],
                "peer": True,
            }
        )

    coal = _peer_module("coal", "coal")
    if coal is not None:

        def coal_acc(p: Pairs) -> list[float]:
            return [c() for c in _coal_setup(coal, p)]

        rows.append(
            {
                "name": f"coal {getattr(coal, '__version__', '?')} capsule-capsule (r=0)",
                **accuracy(coal_acc),
                "single": _time_calls(_coal_setup(coal, single_set)),
                "batch": None,
                "peer": True,
            }
        )
    fcl = _peer_module("fcl", "python-fcl")
    if fcl is not None:

        def fcl_acc(p: Pairs) -> list[float]:
            return [c() for c in _fcl_setup(fcl, p)]

        rows.append(
            {
                "name": "python-fcl 0.7 capsule-capsule (r=0)",
                **accuracy(fcl_acc),
                "single": _time_calls(_fcl_setup(fcl, single_set)),
                "batch": None,
                "peer": True,
            }
        )

    matrix_ns = _matrix_ns(timing)

    # The table.
    print(f"# Segment-segment distance ({_peers.machine_description()})")
    print(
        f"# accuracy sets: random {len(sets['random'])}, near-parallel "
        f"{len(sets['near-parallel'])}, finger-scale {len(sets['finger-scale'])} pairs; "
        f"exact oracle took {t_exact:.1f} s. Timing: single over {len(single_set):,} "
        f"queries, batch over {len(timing):,} shuffled mixed pairs (best of 5)."
    )
    print()
    head = (
        "| implementation | max err random | near-parallel | finger-scale (m) "
        "| ns/query single | ns/query batch |"
    )
    print(head)
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['name']} | {_fmt_err(r['random'])} | {_fmt_err(r['near-parallel'])} | "
            f"{_fmt_err(r['finger-scale'])} | {_fmt_ns(r['single'])} | {_fmt_ns(r['batch'])} |"
        )
    print()
    print(
        "single: one Python call per query (ours: _core.segment_distance, call overhead and "
        "list conversion included; coal/fcl: distance() on prebuilt shapes and transforms). "
        "batch: per pair over the whole array (ours: validation and copy included)."
    )
    print(f"ours distance_matrix: {matrix_ns:.1f} ns per entry (square matrix of mixed pairs)")

    # Goals. Errors within 4 ulp of a set's coordinate scale are the float64 rounding
    # floor (the closest points alone are rounded by an ulp), so a difference below it
    # is a tie; the strict comparison is printed as well.
    peers = [r for r in rows if r["peer"]]
    ours = rows[0]
    verdicts = []
    acc_ok = True
    for name, pairs in sets.items():
        floor = 4.0 * np.finfo(np.float64).eps * float(np.abs(pairs).max())
        errs = [r[name] for r in peers if not np.isnan(r[name])]
        if np.isnan(ours[name]):
            acc_ok = False
            verdicts.append(f"{name}: ours NaN")
            continue
        if not errs:
            verdicts.append(f"{name}: no peer")
            continue
        best = min(errs)
        strict = ours[name] <= best
        ok = strict or max(ours[name], best) <= floor
        acc_ok &= ok
        how = "better or equal" if strict else ("tie at rounding floor" if ok else "WORSE")
        verdicts.append(
            f"{name} {_fmt_err(ours[name])} vs best peer {_fmt_err(best)}: {how}"
            f" (floor {floor:.1e})"
        )
    speed_ok = ours["batch"] <= GOAL_BATCH_NS
    print(
        f"goal accuracy (max error <= best peer's on each set, 4-ulp floor): "
        f"{'pass' if acc_ok else 'FAIL'} "
        f"({'; '.join(verdicts)})"
    )
    print(
        f"goal speed (batch <= {GOAL_BATCH_NS:.0f} ns/query): {'pass' if speed_ok else 'FAIL'} "
        f"({ours['batch']:.1f} ns)"
    )
    return 0 if acc_ok and speed_ok else 1


if __name__ == "__main__":
    sys.exit(main())
