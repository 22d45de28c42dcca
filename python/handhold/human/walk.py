"""Walking: a path on the floor around obstacles, and a procedural gait along it.

:func:`plan_path` finds a path on a grid over the floor (the x-z plane): obstacles are
axis-aligned footprints grown by the walker's radius, A* with 8 neighbours finds the
cells, and the path is shortened by keeping only the corners that lines of sight need.
:class:`Gait` turns a path into the root's motion and the feet's plants: the gait phase is
driven by the distance walked (the *stride wheel*: one stride per cycle), stance feet are
fixed on the floor, swing feet move on an arc from one plant to the next, the pelvis bobs
twice and sways once per cycle, and at the end the walker slows down, turns to the asked
facing and steps both feet beside each other.

Sharp turns are *pivot steps*, so the legs never cross: a turn at the end of more than
:data:`PIVOT_MIN_RAD` is stepped with the foot on the turn's side first (the left foot
turning left), the other closing beside it, in steps of at most :data:`PIVOT_STEP_RAD`
about the end point; a path corner sharper than :data:`CORNER_PIVOT_RAD` is walked as two
walks (:func:`split_at_corners`) with such a turn at the corner.

Parameters with their units and reasons are in :class:`WalkParams`.
"""

from __future__ import annotations

import bisect
import heapq
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from handhold._typing import FloatArray

__all__ = ["Footprint", "Gait", "PathBlockedError", "WalkParams", "plan_path", "split_at_corners"]


class PathBlockedError(ValueError):
    """No path on the floor leads to the goal (it is inside an obstacle, or walled off)."""


@dataclass(frozen=True)
class Footprint:
    """An obstacle's footprint on the floor: x-z rectangle, metres, world frame."""

    name: str
    min_xz: tuple[float, float]
    max_xz: tuple[float, float]
    height_m: float = 0.0  # a table's top: the body keeps clear of it (walks go round it)

    def boxes(self) -> list[tuple[FloatArray, FloatArray]]:
        """The solid parts above the floor as axis-aligned boxes ``(lo, hi)`` (3,) each, in
        the world (y up, the floor at 0): a footprint with a height is a table, a
        :data:`TABLE_TOP_M` top on four :data:`TABLE_LEG_M` square legs set
        :data:`TABLE_LEG_INSET_M` in from its corners (the space under the top is free, as
        under a real table); one without a height has none (a walk goes round it, nothing
        else touches it)."""
        h = self.height_m
        if h <= 0.0:
            return []
        (x0, z0), (x1, z1) = self.min_xz, self.max_xz
        top = min(TABLE_TOP_M, h)
        out = [(np.array([x0, h - top, z0]), np.array([x1, h, z1]))]
        half, inset = TABLE_LEG_M / 2, TABLE_LEG_INSET_M
        for x in (x0 + inset, x1 - inset):
            for z in (z0 + inset, z1 - inset):
                leg_lo = np.array([x - half, 0.0, z - half])
                out.append((leg_lo, np.array([x + half, h - top, z + half])))
        return out


TABLE_TOP_M = 0.04
"""Thickness of a table's top (m)."""
TABLE_LEG_M = 0.05
"""Side of a table's square legs (m) ..."""
TABLE_LEG_INSET_M = 0.04
"""... their centres this far in from the top's edges (m)."""


@dataclass(frozen=True)
class WalkParams:
    """Gait and planner settings; lengths are fractions of stature unless named ``_m``.

    Attributes
    ----------
    stride : float
        Stride (two steps) / stature: 0.42. Shorter than a brisk walk's ~0.8 because the
        model has no heel strike or toe-off, so the legs reach less far.
    cadence_hz : float
        Strides per second (0.9: an unhurried walk, ~108 steps a minute).
    swing_fraction : float
        The part of a cycle each foot swings (0.4; the rest is stance, with two double
        supports of 0.1).
    step_height : float
        Swing foot clearance / stature (0.035, about 6 cm).
    bob, sway : float
        Pelvis vertical bob and lateral sway amplitudes / stature (0.006, 0.012).
    crouch : float
        How much lower than at rest the pelvis rides while walking / stature (0.03), so
        the legs reach the plants with bent knees.
    arm_swing_rad : float
        Shoulder swing amplitude (0.3 rad, counter to the legs).
    turn_rate_rad_s : float
        Fastest turn of the heading (2.5 rad/s).
    accel_s : float
        Time to reach full speed and to stop (0.6 s, smooth ramps).
    grid_m, clearance_m : float
        Planner cell (0.05 m) and the walker's radius added to every footprint (0.30 m).
    """

    stride: float = 0.42
    cadence_hz: float = 0.9
    swing_fraction: float = 0.4
    step_height: float = 0.035
    bob: float = 0.006
    sway: float = 0.012
    crouch: float = 0.03
    arm_swing_rad: float = 0.3
    turn_rate_rad_s: float = 2.5
    accel_s: float = 0.6
    grid_m: float = 0.05
    clearance_m: float = 0.30


MIN_CLEARANCE_M = 0.10
"""Closest a walk's goal may be to an obstacle's footprint (m): a body's half-depth."""


def _rect_distance(p: FloatArray, o: Footprint) -> float:
    dx = max(o.min_xz[0] - p[0], 0.0, p[0] - o.max_xz[0])
    dz = max(o.min_xz[1] - p[1], 0.0, p[1] - o.max_xz[1])
    return math.hypot(dx, dz)


def _blocked(p: FloatArray, obstacles: list[Footprint], grow: float) -> bool:
    return any(
        o.min_xz[0] - grow < p[0] < o.max_xz[0] + grow
        and o.min_xz[1] - grow < p[1] < o.max_xz[1] + grow
        for o in obstacles
    )


def _line_free(
    a: FloatArray, b: FloatArray, obstacles: list[Footprint], grow: float, step: float
) -> bool:
    n = max(2, math.ceil(float(np.linalg.norm(b - a)) / (step / 2)))
    return not any(_blocked(a + (b - a) * (k / n), obstacles, grow) for k in range(n + 1))


def plan_path(
    start_xz: npt.ArrayLike,
    goal_xz: npt.ArrayLike,
    obstacles: list[Footprint],
    *,
    params: WalkParams | None = None,
) -> FloatArray:
    """(k, 2) float64 floor path (x, z) from ``start_xz`` to ``goal_xz``, k >= 2.

    Raises
    ------
    PathBlockedError
        If the goal lies inside an obstacle's grown footprint (names it) or no path exists.

    Examples
    --------
    >>> box = Footprint("table", (-0.5, 1.0), (0.5, 1.5))
    >>> path = plan_path((0, 0), (0, 2.5), [box])
    >>> len(path) > 2, bool(abs(path[1][0]) > 0.5)
    (True, True)
    """
    p = params or WalkParams()
    a = np.asarray(start_xz, dtype=np.float64)
    b = np.asarray(goal_xz, dtype=np.float64)
    # Each obstacle is grown by the walker's radius, less where the start or the goal
    # stands closer to it than that (a stand position in front of a table): the walker
    # may come as close as it starts or ends, never closer than MIN_CLEARANCE_M.
    live: list[Footprint] = []
    for o in obstacles:
        gap = min(_rect_distance(a, o), _rect_distance(b, o))
        if _rect_distance(b, o) < MIN_CLEARANCE_M:
            raise PathBlockedError(
                f"the goal ({b[0]:.3f}, {b[1]:.3f}) is {_rect_distance(b, o):.3f} m from obstacle "
                f"{o.name!r}; a walker needs {MIN_CLEARANCE_M} m"
            )
        g = min(p.clearance_m, max(gap - 0.01, 0.0))
        live.append(
            Footprint(
                o.name,
                (o.min_xz[0] - g + p.clearance_m, o.min_xz[1] - g + p.clearance_m),
                (o.max_xz[0] + g - p.clearance_m, o.max_xz[1] + g - p.clearance_m),
            )
        )
    grow = p.clearance_m
    if _line_free(a, b, live, grow, p.grid_m):
        return np.stack([a, b])
    pts = np.concatenate([[a, b], *[[o.min_xz, o.max_xz] for o in live]])
    lo = pts.min(axis=0) - 2 * grow - 1.0
    hi = pts.max(axis=0) + 2 * grow + 1.0
    shape = np.ceil((hi - lo) / p.grid_m).astype(int) + 1
    if int(shape[0]) * int(shape[1]) > 4_000_000:
        raise PathBlockedError("the walk is too long for the floor grid (over 4 million cells)")

    def cell(q: FloatArray) -> tuple[int, int]:
        i, j = np.rint((q - lo) / p.grid_m).astype(int)
        return int(i), int(j)

    def centre(c: tuple[int, int]) -> FloatArray:
        out: FloatArray = lo + np.array(c, dtype=np.float64) * p.grid_m
        return out

    start, goal = cell(a), cell(b)
    free: dict[tuple[int, int], bool] = {}

    def is_free(c: tuple[int, int]) -> bool:
        if c not in free:
            free[c] = (
                0 <= c[0] < shape[0]
                and 0 <= c[1] < shape[1]
                and not _blocked(centre(c), live, grow)
            )
        return free[c]

    moves = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
    dist = {start: 0.0}
    came: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(0.0, 0, start)]
    tick = 0
    while heap:
        _, _, c = heapq.heappop(heap)
        if c == goal:
            break
        for di, dj in moves:
            nb = (c[0] + di, c[1] + dj)
            if not is_free(nb) and nb != goal:
                continue
            nd = dist[c] + math.hypot(di, dj)
            if nd < dist.get(nb, math.inf):
                dist[nb] = nd
                came[nb] = c
                tick += 1
                h = math.hypot(nb[0] - goal[0], nb[1] - goal[1])
                heapq.heappush(heap, (nd + h, tick, nb))
    if goal not in dist:
        raise PathBlockedError(
            f"no path on the floor from ({a[0]:.3f}, {a[1]:.3f}) to ({b[0]:.3f}, {b[1]:.3f})"
        )
    cells = [goal]
    while cells[-1] != start:
        cells.append(came[cells[-1]])
    raw = [a, *[centre(c) for c in reversed(cells[1:-1])], b]
    # String pulling: from each kept point jump to the farthest point in sight.
    out = [raw[0]]
    i = 0
    while i < len(raw) - 1:
        j = len(raw) - 1
        while j > i + 1 and not _line_free(raw[i], raw[j], live, grow, p.grid_m):
            j -= 1
        out.append(raw[j])
        i = j
    return np.stack(out)


PIVOT_STEP_RAD = math.radians(60.0)
"""Largest turn of one pivot step (the feet turn about the walk's end point)."""
PIVOT_MIN_RAD = math.radians(15.0)
"""A turn at the end larger than this is stepped lead foot first (:data:`PIVOT_STEP_RAD`)."""
SHORT_STEP_LIFT = 0.3
"""The least swing-foot lift, as a fraction of :attr:`WalkParams.step_height` (a step in
place)."""
CORNER_PIVOT_RAD = math.radians(30.0)
"""A path corner sharper than this is walked as two walks: up to the corner, a pivot
turn there (:data:`PIVOT_STEP_RAD` steps), then on (a walker turning in one stride
would swing one leg through the other)."""


def split_at_corners(path: FloatArray, max_turn_rad: float = CORNER_PIVOT_RAD) -> list[FloatArray]:
    """``path`` (k, 2) cut at each inner point where its heading turns by more than
    ``max_turn_rad``: the pieces share their end points, in order.

    >>> [len(p) for p in split_at_corners(np.array([[0, 0], [0, 1], [1, 1], [2, 1.3]]))]
    [2, 3]
    """
    pieces, start = [], 0
    for k in range(1, len(path) - 1):
        a, b = path[k] - path[k - 1], path[k + 1] - path[k]
        turn = abs(_wrap(math.atan2(b[0], b[1]) - math.atan2(a[0], a[1])))
        if turn > max_turn_rad:
            pieces.append(path[start : k + 1])
            start = k
    pieces.append(path[start:])
    return pieces


MAX_HIP_YAW = math.radians(35.0)
"""Largest angle between the pelvis' heading and a foot's (the hip's rotation is 45)."""
START_LEAD = 0.2
"""How far (cycles) the stride wheel runs ahead of the distance walked (see Gait)."""


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def heading_of(facing: npt.ArrayLike) -> float:
    """Yaw (rad) of a horizontal facing: 0 faces +z, +pi/2 faces +x."""
    f = np.asarray(facing, dtype=np.float64)
    return math.atan2(float(f[0]), float(f[2]))


@dataclass
class Gait:
    """The motion of a walk along ``path`` (floor x, z) ending facing ``end_yaw``.

    Call :meth:`at` with the time since the walk started. ``stature_m`` scales stride,
    speed, step height and the pelvis motion; ``foot_spacing_m`` is the lateral distance
    between the ankles; ``start_plants`` are where the feet stand when the walk begins.
    """

    path: FloatArray
    end_yaw: float
    start_yaw: float
    stature_m: float
    foot_spacing_m: float
    start_plants: FloatArray  # (2, 3) left, right ankle positions on the floor
    params: WalkParams = field(default_factory=WalkParams)

    def __post_init__(self) -> None:
        seg = np.diff(self.path, axis=0)
        self._seglen = np.linalg.norm(seg, axis=1)
        self._cum = np.concatenate([[0.0], np.cumsum(self._seglen)])
        self.length_m = float(self._cum[-1])
        p = self.params
        self.stride_m = p.stride * self.stature_m
        self.speed_m_s = self.stride_m * p.cadence_hz
        # Arc length s(t): smooth ramps up and down (a minimum-jerk-like profile).
        self._ramp = min(p.accel_s, self.length_m / max(self.speed_m_s, 1e-9))
        self._travel_s = (self.length_m / self.speed_m_s + self._ramp) if self.length_m else 0.0
        self._arrive_phase = self._phase_at(self.length_m)
        # After arriving the phase runs on in time until both feet stepped to the end.
        end = self._arrive_phase + 1.0
        self.end_phase = math.floor(end) + 0.95 if end % 1.0 <= 0.95 else math.floor(end) + 1.95
        self.duration_s = self._travel_s + (self.end_phase - self._arrive_phase) / p.cadence_hz
        # The per-frame evaluation works on Python floats (a frame of 100 walkers makes
        # thousands of these small calls; numpy's per-call overhead would dominate).
        self._path_l = [(float(x), float(z)) for x, z in self.path]
        self._cum_l = [float(c) for c in self._cum]
        self._seglen_l = [float(v) for v in self._seglen]
        self._plants: dict[tuple[int, int], tuple[float, float, float]] = {}
        self._plant_yaws: dict[tuple[int, int], float] = {}
        # Pivot steps: a turn of more than PIVOT_STEP_RAD at the end is made in steps of at
        # most that, the foot on the turn's side first (the left one turning left), the
        # other closing beside it, the feet turning about the end point: never crossing.
        if self.length_m > 1e-6:
            (ax, az), (bx, bz) = self._path_l[-2], self._path_l[-1]
            self._arrive_yaw = math.atan2(bx - ax, bz - az)
        else:
            self._arrive_yaw = self.start_yaw
        self._turn = _wrap(self.end_yaw - self._arrive_yaw)
        self._pivots = max(1, math.ceil(abs(self._turn) / PIVOT_STEP_RAD - 1e-9))
        self._lead = 0 if self._turn > 0 else 1  # the left foot leads a left turn (+yaw)
        # Each foot's first stance at the path's end, and which foot steps there first.
        last = (self.length_m - 0.05 * self.stride_m) / self.stride_m
        self._first_final = [max(0, math.ceil(last - side / 2 - 0.5 - 1e-12)) for side in (0, 1)]
        first = 0 if self._first_final[0] <= self._first_final[1] + 0.5 else 1
        # The lead foot's m-th step at the end turns to the m-th pivot heading and the other
        # closes beside it; when the other foot gets there first, its first step there
        # keeps the arrival heading, and it makes one step more.
        self._lag = 1 if first != self._lead else 0
        self._pivoting = abs(self._turn) > PIVOT_MIN_RAD
        if self._pivoting:
            self.end_phase += self._pivots - 1 + self._lag
        self.duration_s = self._travel_s + (self.end_phase - self._arrive_phase) / p.cadence_hz

    # ---- path geometry ------------------------------------------------------------------

    def _point(self, s: float) -> tuple[tuple[float, float], float]:
        """The path point at arc length ``s`` and the path's heading there."""
        s = min(max(s, 0.0), self.length_m)
        path = self._path_l
        if self.length_m == 0.0:
            return path[-1], self.end_yaw
        k = bisect.bisect_right(self._cum_l, s) - 1
        k = min(max(k, 0), len(self._seglen_l) - 1)
        u = (s - self._cum_l[k]) / max(self._seglen_l[k], 1e-12)
        (ax, az), (bx, bz) = path[k], path[k + 1]
        dx, dz = bx - ax, bz - az
        return (ax + u * dx, az + u * dz), math.atan2(dx, dz)

    def _distance(self, t: float) -> float:
        """Arc length walked at time t: accelerate over the ramp, cruise, decelerate."""
        if self.length_m == 0.0:
            return 0.0
        v, r, total = self.speed_m_s, self._ramp, self._travel_s
        if t <= 0:
            return 0.0
        if t >= total:
            return self.length_m

        # Velocity: smoothstep up over [0, r], constant, smoothstep down over [total-r, total].
        def ramp_area(x: float) -> float:  # integral of smoothstep(x/r) from 0 to x, times v
            u = x / r
            return v * r * (u**3 - u**4 / 2)

        if t < r:
            return ramp_area(t)
        if t <= total - r:
            return ramp_area(r) + v * (t - r)
        return self.length_m - ramp_area(total - t)

    def _phase_at(self, s: float) -> float:
        """The stride wheel: one cycle per stride, run a fifth of a cycle ahead once
        walking (the first fifth of a stride spins it twice as fast), so that each foot
        lands 0.3 stride ahead of the pelvis and leaves 0.3 stride behind it, from the
        first step on."""
        lead = START_LEAD * _smooth(s / (START_LEAD * self.stride_m))
        return s / self.stride_m + lead

    def _phase(self, t: float) -> float:
        if t <= self._travel_s:
            return self._phase_at(self._distance(t))
        return min(
            self._arrive_phase + (t - self._travel_s) * self.params.cadence_hz, self.end_phase
        )

    def _yaw(self, t: float, s: float) -> float:
        """Heading: the path's tangent, turning towards the end facing in the last stride."""
        _, tangent = self._point(s)
        if self.length_m < 1e-6:
            tangent = self.start_yaw
        # Blend from the path tangent to the final facing over the last half stride and
        # the settling time; a rate limit is not needed: the blend is smooth.
        left = self.length_m - s
        u = 1.0 - min(1.0, left / (0.5 * self.stride_m)) if self.length_m > 1e-6 else 1.0
        if t > self._travel_s:
            u = 1.0
        settle = min(
            1.0,
            max(
                0.0,
                (t - self._travel_s + 0.5 * self.stride_m / self.speed_m_s)
                / max(self.duration_s - self._travel_s, 1e-6),
            ),
        )
        w = _smooth(max(u * 0.5, settle))
        if self.length_m > 1e-6 and s < 0.5 * self.stride_m:
            # Turn from the start heading onto the path over the first half stride.
            w0 = _smooth(s / (0.5 * self.stride_m))
            tangent = self.start_yaw + _wrap(tangent - self.start_yaw) * w0
        return tangent + _wrap(self.end_yaw - tangent) * w

    def _plant(self, side: int, k: int) -> tuple[float, float, float]:
        """Ankle position of ``side`` (0 left, 1 right) during its stance ``k`` (computed
        once per stance)."""
        key = (side, k)
        got = self._plants.get(key)
        if got is not None:
            return got
        y = float(self.start_plants[side][1])
        if k < 0:
            sp = self.start_plants[side]
            got = (float(sp[0]), y, float(sp[2]))
        else:
            s = (k + 0.5 * side + 0.5) * self.stride_m
            final = s >= self.length_m - 0.05 * self.stride_m
            if final:
                p, yaw = self._path_l[-1], self._final_yaw(side, k)
            else:
                p, yaw = self._point(s)
            off = (0.5 if side == 0 else -0.5) * self.foot_spacing_m
            # +x of the body, in (x, z): (cos yaw, -sin yaw)
            got = (p[0] + off * math.cos(yaw), y, p[1] + off * -math.sin(yaw))
        self._plants[key] = got
        return got

    # ---- the motion ---------------------------------------------------------------------

    def at(self, t: float) -> dict[str, object]:
        """The walk at time ``t`` (s since its start).

        Returns a dict: ``root_xz`` (2,), ``yaw``, ``phase``, ``ankles`` (2, 3),
        ``ankle_yaw`` (2,), ``stance`` (2,) bool, ``hips_offset`` (3,) in the body frame
        (bob and sway, and the crouch), ``arm_swing`` (rad, + left arm forward), ``done``.
        """
        p = self.params
        s = self._distance(t)
        phase = self._phase(t)
        root, _ = self._point(s)
        yaw = self._yaw(t, s)
        ankles = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        ankle_yaw = [0.0, 0.0]
        stance = [False, False]
        for side in (0, 1):
            local = phase - 0.5 * side
            k = math.floor(local)
            frac = local - k
            if frac < p.swing_fraction and local >= 0.0:
                u = _smooth(frac / p.swing_fraction)
                a, b = self._plant(side, k - 1), self._plant(side, k)
                ankles[side] = [a[i] + (b[i] - a[i]) * u for i in range(3)]
                # A short step (the last ones, setting the feet side by side) lifts the
                # foot less: in proportion to its length up to half a stride, at least
                # SHORT_STEP_LIFT of the full lift.
                step = math.hypot(b[0] - a[0], b[2] - a[2]) / (0.5 * self.stride_m)
                lift = p.step_height * self.stature_m * min(1.0, max(SHORT_STEP_LIFT, step))
                ankles[side][1] += lift * math.sin(math.pi * u)
                ya, yb = self._plant_yaw(side, k - 1), self._plant_yaw(side, k)
                ankle_yaw[side] = ya + _wrap(yb - ya) * u
            else:
                kk = k if local >= 0.0 else -1
                ankles[side] = list(self._plant(side, kk))
                ankle_yaw[side] = self._plant_yaw(side, kk)
                stance[side] = True
        # A swing foot passes its stance foot no closer than the feet's spacing (on a
        # turn the straight line between two plants may cross the stance leg).
        for side in (0, 1):
            other = 1 - side
            if stance[side] or not stance[other]:
                continue
            dx = ankles[side][0] - ankles[other][0]
            dz = ankles[side][2] - ankles[other][2]
            dist = math.hypot(dx, dz)
            if dist < self.foot_spacing_m:
                yaw_o = ankle_yaw[other]
                sign = 1.0 if side == 0 else -1.0
                ox, oz = math.cos(yaw_o) * sign, -math.sin(yaw_o) * sign
                dot = dx * ox + dz * oz
                ax, az = dx - ox * dot, dz - oz * dot
                need = math.sqrt(max(self.foot_spacing_m**2 - (ax * ax + az * az), 0.0))
                lateral = max(dot, need)
                ankles[side][0] = ankles[other][0] + ax + ox * lateral
                ankles[side][2] = ankles[other][2] + az + oz * lateral
        # The pelvis turns no further than MAX_HIP_YAW from where the feet point (a turn
        # on the spot is made in steps, not by twisting the hips).
        mid = ankle_yaw[0] + _wrap(ankle_yaw[1] - ankle_yaw[0]) / 2
        spread = abs(_wrap(ankle_yaw[1] - ankle_yaw[0])) / 2
        room = max(MAX_HIP_YAW - spread, 0.0)
        yaw = mid + min(max(_wrap(yaw - mid), -room), room)
        moving = min(1.0, s / max(0.25 * self.stride_m, 1e-9)) * min(
            1.0, max(0.0, self.end_phase - phase) / 0.5
        )
        h = self.stature_m
        bob = -p.bob * h * math.cos(4 * math.pi * (phase - 0.2))
        sway = p.sway * h * math.sin(2 * math.pi * (phase - 0.2))
        hips = [sway * moving, -(p.crouch * h) * moving + bob * moving - 0.004 * h, 0.0]
        return {
            "root_xz": np.array(root),
            "yaw": yaw,
            "phase": phase,
            "ankles": np.array(ankles),
            "ankle_yaw": np.array(ankle_yaw),
            "stance": np.array(stance),
            "hips_offset": np.array(hips),
            "arm_swing": p.arm_swing_rad * moving * math.sin(2 * math.pi * (phase - 0.2)),
            "done": t >= self.duration_s,
        }

    def _plant_yaw(self, side: int, k: int) -> float:
        key = (side, k)
        got = self._plant_yaws.get(key)
        if got is None:
            if k < 0:
                got = self.start_yaw
            else:
                s = (k + 0.5 * side + 0.5) * self.stride_m
                if s >= self.length_m - 0.05 * self.stride_m:
                    got = self._final_yaw(side, k)
                else:
                    got = self._point(s)[1]
            self._plant_yaws[key] = got
        return got

    def _final_yaw(self, side: int, k: int) -> float:
        """The heading of ``side``'s stance ``k`` at the path's end: the end facing, or
        with pivot steps the pivot heading of that step."""
        if not self._pivoting:
            return self.end_yaw
        m = k - self._first_final[side] + 1
        j = min(max(m - (self._lag if side != self._lead else 0), 0), self._pivots)
        return self._arrive_yaw + self._turn * j / self._pivots


def _smooth(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u * u * (3 - 2 * u)
