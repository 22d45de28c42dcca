//! Analytic 7-DOF arm inverse kinematics after Tolani, Goswami & Badler (2000), *Real-Time
//! Inverse Kinematics Techniques for Anthropomorphic Limbs*, Graphical Models 62:353-388.
//!
//! The arm is a spherical shoulder (3 DOF), an elbow hinge (1) and a spherical wrist (3:
//! forearm pronation and the wrist's flexion and deviation). Everything is expressed in
//! the *canonical left shoulder frame*: origin at the glenohumeral joint, +x lateral along
//! the rest (T-pose) arm, +y up, +z forward. A right arm is solved as the mirror image
//! (`M = diag(-1, 1, 1)`: its targets are mirrored in, its rotations `M R M` out), so both
//! sides share one set of limits and signs.
//!
//! 1. The shoulder-wrist distance `d` fixes the elbow flexion (law of cosines); `d` beyond
//!    `L1 + L2` is unreachable (the error says by how much).
//! 2. The elbow lies on a circle about the shoulder-wrist axis `n`; the **swivel angle**
//!    `phi` places it: `r(phi) = cos(phi) u + sin(phi) v`, `u` the downward direction
//!    perpendicular to `n`, `v = n x u` (outward for an arm reaching forward).
//! 3. Given `phi` the shoulder rotation is analytic (upper arm along the elbow, the elbow
//!    axis normal to the arm's plane), and the wrist is the residual rotation to the goal.
//! 4. Joint limits become feasible `phi` intervals: the circle is sampled every
//!    [`ArmParams::swivel_samples`] and the boundaries bisected. The solver keeps the
//!    feasible `phi` nearest the hint (the previous frame's swivel, so a hand following a
//!    turning wheel moves continuously) or the preferred elbow-down-and-out swivel.
//! 5. When no swivel satisfies every limit, the position is still met exactly: the swivel
//!    with the smallest excess is kept, the wrist angles are clamped to their ranges, and
//!    the solution reports its orientation error and the limit excess left.
//!
//! Rotations are row-major `[[f64; 3]; 3]`; a pose rotation `R` of a joint maps the joint's
//! rest axes to its posed axes, in its parent's frame.

use crate::geom::{cross, dot, norm, normalize, scale, sub, V3};
use rayon::prelude::*;
use thiserror::Error;

pub type M3 = [[f64; 3]; 3];

/// Why an arm cannot reach.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum IkError {
    #[error("the target is {short_m:.4} m beyond the arm's reach ({reach_m:.4} m from the shoulder at most, it is {distance_m:.4} m away)")]
    TooFar {
        short_m: f64,
        reach_m: f64,
        distance_m: f64,
    },
    #[error("the target is {short_m:.4} m too close to the shoulder (the folded arm's wrist is at least {min_m:.4} m away)")]
    TooClose { short_m: f64, min_m: f64 },
    #[error("the target is not finite")]
    NotFinite,
}

/// Joint ranges of the canonical left arm, radians (low, high).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmLimits {
    /// Humeral axial rotation (internal +), about the upper arm after the swing.
    pub twist: (f64, f64),
    /// Elbow flexion (0 straight).
    pub elbow: (f64, f64),
    /// Forearm pronation (+) / supination (-) from the T-pose palm-down neutral.
    pub pronation: (f64, f64),
    /// Wrist flexion (+ palm-ward) / extension.
    pub flexion: (f64, f64),
    /// Wrist radial (+) / ulnar deviation.
    pub deviation: (f64, f64),
    /// Forbidden directions of the upper arm: (unit axis, half-angle).
    pub forbidden_cones: Vec<(V3, f64)>,
}

/// Solver settings with their defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmParams {
    /// Samples of the swivel circle when looking for feasible intervals (5 degrees apart).
    pub swivel_samples: usize,
    /// Bisection steps towards an interval's boundary (2 pi / 72 / 2^20: 1e-7 rad).
    pub bisection_steps: usize,
    /// The swivel without a hint: elbow down and 20 degrees out.
    pub preferred_swivel: f64,
    /// Distances closer than this fraction of the full reach count as the full reach
    /// (the fully straight arm has no elbow circle to choose from).
    pub reach_epsilon: f64,
}

impl Default for ArmParams {
    fn default() -> Self {
        ArmParams {
            swivel_samples: 72,
            bisection_steps: 20,
            preferred_swivel: 20f64.to_radians(),
            reach_epsilon: 1e-9,
        }
    }
}

/// One arm problem, in the side's own shoulder frame (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmRequest {
    pub upper_m: f64,
    pub lower_m: f64,
    pub right: bool,
    /// The wrist joint centre.
    pub wrist: V3,
    /// The hand bone's goal rotation (the rest T-pose hand is the identity).
    pub hand: M3,
    /// The swivel to stay near (the previous frame's), if any.
    pub swivel_hint: Option<f64>,
}

/// A solved arm: the three joints' pose rotations and the angles that describe them.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSolution {
    pub shoulder: M3,
    pub elbow: M3,
    pub wrist: M3,
    pub swivel: f64,
    pub elbow_flexion: f64,
    pub twist: f64,
    pub pronation: f64,
    pub flexion: f64,
    pub deviation: f64,
    /// Angle between the reached and the goal hand orientation (0 unless clamped).
    pub orientation_error: f64,
    /// Sum of how far the shoulder's angles lie outside their limits (0 when all hold).
    pub limit_excess: f64,
}

const MIRROR: V3 = [-1.0, 1.0, 1.0];

pub(crate) fn mirror_m(m: &M3) -> M3 {
    let mut out = *m;
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x *= MIRROR[i] * MIRROR[j];
        }
    }
    out
}

pub(crate) fn mul(a: &M3, b: &M3) -> M3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    out
}

pub(crate) fn transpose(a: &M3) -> M3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = a[j][i];
        }
    }
    out
}

fn apply(a: &M3, v: V3) -> V3 {
    [dot(a[0], v), dot(a[1], v), dot(a[2], v)]
}

fn from_columns(x: V3, y: V3, z: V3) -> M3 {
    [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]]
}

pub fn rot_x(t: f64) -> M3 {
    let (s, c) = t.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

pub fn rot_y(t: f64) -> M3 {
    let (s, c) = t.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

pub fn rot_z(t: f64) -> M3 {
    let (s, c) = t.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// Intrinsic x-z-y angles: `r = Rx(a) Rz(b) Ry(c)`.
pub fn euler_xzy(r: &M3) -> (f64, f64, f64) {
    let b = (-r[0][1]).clamp(-1.0, 1.0).asin();
    let c = r[0][2].atan2(r[0][0]);
    let a = r[2][1].atan2(r[1][1]);
    (a, b, c)
}

/// The rotation angle of `r` (0..pi).
pub fn rotation_angle(r: &M3) -> f64 {
    (((r[0][0] + r[1][1] + r[2][2]) - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
}

/// The unit quaternion `(x, y, z, w)`, `w >= 0`, of a rotation (Shepperd's method).
pub fn quat_of(r: &M3) -> [f64; 4] {
    let tr = r[0][0] + r[1][1] + r[2][2];
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            (r[2][1] - r[1][2]) / s,
            (r[0][2] - r[2][0]) / s,
            (r[1][0] - r[0][1]) / s,
            0.25 * s,
        ]
    } else if r[0][0] > r[1][1] && r[0][0] > r[2][2] {
        let s = (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt() * 2.0;
        [
            0.25 * s,
            (r[0][1] + r[1][0]) / s,
            (r[0][2] + r[2][0]) / s,
            (r[2][1] - r[1][2]) / s,
        ]
    } else if r[1][1] > r[2][2] {
        let s = (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt() * 2.0;
        [
            (r[0][1] + r[1][0]) / s,
            0.25 * s,
            (r[1][2] + r[2][1]) / s,
            (r[0][2] - r[2][0]) / s,
        ]
    } else {
        let s = (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt() * 2.0;
        [
            (r[0][2] + r[2][0]) / s,
            (r[1][2] + r[2][1]) / s,
            0.25 * s,
            (r[1][0] - r[0][1]) / s,
        ]
    };
    if q[3] < 0.0 {
        [-q[0], -q[1], -q[2], -q[3]]
    } else {
        q
    }
}

/// The humeral axial rotation (internal +) of a shoulder pose rotation `r`: the twist,
/// about the hanging arm's axis -y, of `r Rz(pi/2)` (the rotation from the arm hanging at
/// the side, palm facing the thigh, the anatomical zero) after its swing.
pub fn humeral_twist(r: &M3) -> f64 {
    let q = quat_of(&mul(r, &RZ_QUARTER));
    wrap(2.0 * (-q[1]).atan2(q[3]))
}

/// `rot_z(pi / 2)`, as [`rot_z`] computes it (its cosine is 6.1e-17, not 0): the twist
/// of every candidate swivel needs it.
const RZ_QUARTER: M3 = [
    [6.123233995736766e-17, -1.0, 0.0],
    [1.0, 6.123233995736766e-17, 0.0],
    [0.0, 0.0, 1.0],
];

pub(crate) fn wrap(t: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    (t + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI
}

fn excess(v: f64, (lo, hi): (f64, f64)) -> f64 {
    if v < lo {
        lo - v
    } else if v > hi {
        v - hi
    } else {
        0.0
    }
}

#[derive(Clone, Copy)]
pub(crate) struct Geometry {
    n: V3,
    u: V3,
    v: V3,
    cos_a: f64,
    sin_a: f64,
    elbow: f64,
    /// `rot_y(-elbow)`, the elbow's pose rotation.
    elbow_m: M3,
    hand: M3,
}

impl Geometry {
    /// The same elbow circle with another goal hand rotation.
    pub(crate) fn with_hand(&self, hand: M3) -> Geometry {
        Geometry { hand, ..*self }
    }
}

pub(crate) struct Candidate {
    shoulder: M3,
    wrist: M3,
    twist: f64,
    wrist_angles: (f64, f64, f64),
    pub(crate) shoulder_excess: f64,
    pub(crate) wrist_excess: f64,
}

/// The elbow's direction `r(phi)` on its circle and the upper arm's direction `d1`.
fn elbow_directions(g: &Geometry, phi: f64) -> (V3, V3) {
    let (s, c) = phi.sin_cos();
    let r = [
        c * g.u[0] + s * g.v[0],
        c * g.u[1] + s * g.v[1],
        c * g.u[2] + s * g.v[2],
    ];
    let d1 = normalize([
        g.cos_a * g.n[0] + g.sin_a * r[0],
        g.cos_a * g.n[1] + g.sin_a * r[1],
        g.cos_a * g.n[2] + g.sin_a * r[2],
    ]);
    (r, d1)
}

/// The upper arm's direction at swivel `phi` (canonical frame).
pub(crate) fn upper_arm_direction(g: &Geometry, phi: f64) -> V3 {
    elbow_directions(g, phi).1
}

/// The hand-independent part of a [`Candidate`]: the upper arm and forearm at a swivel.
pub(crate) struct Upper {
    shoulder: M3,
    forearm: M3,
    twist: f64,
    pub(crate) shoulder_excess: f64,
}

pub(crate) fn upper_at(g: &Geometry, limits: &ArmLimits, phi: f64) -> Upper {
    let (r, d1) = elbow_directions(g, phi);
    let y = normalize(cross(g.n, r));
    let shoulder = from_columns(d1, y, cross(d1, y));
    let twist = humeral_twist(&shoulder);
    let mut shoulder_excess = excess(twist, limits.twist);
    for &(axis, half) in &limits.forbidden_cones {
        let angle = dot(d1, axis).clamp(-1.0, 1.0).acos();
        if angle < half {
            shoulder_excess += half - angle;
        }
    }
    Upper {
        shoulder,
        forearm: mul(&shoulder, &g.elbow_m),
        twist,
        shoulder_excess,
    }
}

/// The candidate of `upper`'s arm with the goal hand rotation `hand`.
pub(crate) fn with_hand(upper: &Upper, hand: &M3, limits: &ArmLimits) -> Candidate {
    let wrist = mul(&transpose(&upper.forearm), hand);
    let (a, b, cc) = euler_xzy(&wrist);
    let (pron, flex, dev) = (a, -b, -cc);
    let wrist_excess = excess(pron, limits.pronation)
        + excess(flex, limits.flexion)
        + excess(dev, limits.deviation);
    Candidate {
        shoulder: upper.shoulder,
        wrist,
        twist: upper.twist,
        wrist_angles: (pron, flex, dev),
        shoulder_excess: upper.shoulder_excess,
        wrist_excess,
    }
}

pub(crate) fn candidate(g: &Geometry, limits: &ArmLimits, phi: f64) -> Candidate {
    with_hand(&upper_at(g, limits, phi), &g.hand, limits)
}

fn geometry(w: V3, hand: M3, l1: f64, l2: f64, d: f64) -> Geometry {
    let n = normalize(w);
    let cos_e = ((d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
    let cos_a = ((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d)).clamp(-1.0, 1.0);
    let down = if n[1].abs() < 0.999 {
        [0.0, -1.0, 0.0]
    } else {
        [0.0, 0.0, -1.0]
    };
    let u = normalize(sub(down, scale(n, dot(down, n))));
    Geometry {
        n,
        u,
        v: cross(n, u),
        cos_a,
        sin_a: (1.0 - cos_a * cos_a).max(0.0).sqrt(),
        elbow: cos_e.acos(),
        elbow_m: rot_y(-cos_e.acos()),
        hand,
    }
}

fn angular_gap(a: f64, b: f64) -> f64 {
    wrap(a - b).abs()
}

/// The arm's problem in the canonical frame: its elbow circle and goal hand.
pub(crate) struct Prepared {
    pub(crate) g: Geometry,
    /// The wrist in the canonical frame.
    pub(crate) w: V3,
    pub(crate) right: bool,
}

/// Check `req`, mirror a right arm into the canonical frame and place its elbow circle.
///
/// # Errors
/// As [`solve_arm`].
pub(crate) fn prepare(
    req: &ArmRequest,
    limits: &ArmLimits,
    params: &ArmParams,
) -> Result<Prepared, IkError> {
    let finite = req.wrist.iter().all(|x| x.is_finite())
        && req.hand.iter().flatten().all(|x| x.is_finite())
        && req.upper_m.is_finite()
        && req.lower_m.is_finite()
        && req.swivel_hint.is_none_or(f64::is_finite);
    if !finite {
        return Err(IkError::NotFinite);
    }
    let (w, hand) = if req.right {
        (
            [-req.wrist[0], req.wrist[1], req.wrist[2]],
            mirror_m(&req.hand),
        )
    } else {
        (req.wrist, req.hand)
    };
    let (l1, l2) = (req.upper_m, req.lower_m);
    let d = norm(w);
    let reach = l1 + l2;
    // The folded arm: the elbow at its flexion limit.
    let min_d = (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * limits.elbow.1.cos())
        .max(0.0)
        .sqrt();
    if d > reach * (1.0 + params.reach_epsilon) {
        return Err(IkError::TooFar {
            short_m: d - reach,
            reach_m: reach,
            distance_m: d,
        });
    }
    if d < min_d {
        return Err(IkError::TooClose {
            short_m: min_d - d,
            min_m: min_d,
        });
    }
    Ok(Prepared {
        g: geometry(w, hand, l1, l2, d.min(reach)),
        w,
        right: req.right,
    })
}

/// Solve one arm (module docs).
///
/// # Errors
/// [`IkError::TooFar`] / [`IkError::TooClose`] when the wrist cannot be placed at all,
/// [`IkError::NotFinite`] for a non-finite input.
pub fn solve_arm(
    req: &ArmRequest,
    limits: &ArmLimits,
    params: &ArmParams,
) -> Result<ArmSolution, IkError> {
    let p = prepare(req, limits, params)?;
    let want = req.swivel_hint.unwrap_or(params.preferred_swivel);
    let phi = choose_swivel(&p.g, limits, params, want);
    Ok(finish(&p.g, limits, phi, p.right))
}

/// The feasible swivel nearest `want` (step 4 of the module docs), or the least-bad one.
fn choose_swivel(g: &Geometry, limits: &ArmLimits, params: &ArmParams, want: f64) -> f64 {
    let total = |c: &Candidate| c.shoulder_excess + c.wrist_excess;
    let first = candidate(g, limits, want);
    if total(&first) == 0.0 {
        return want;
    }
    // The nearest feasible sample, then bisect from it towards `want`.
    let k = params.swivel_samples.max(8);
    let step = std::f64::consts::TAU / k as f64;
    let mut best: Option<(f64, f64)> = None; // (gap, phi)
    let mut least = (f64::INFINITY, want);
    // The samples in rings of growing distance from `want` (i and k - i): the first
    // ring with a feasible sample holds the nearest one, so the rest need no solving
    // (the hint of a followed target is usually next to its feasible boundary). The
    // least-bad sample only matters when no ring has a feasible one, and then every
    // sample has been scored.
    for ring in 0..=k / 2 {
        let pair = [ring, k - ring];
        let in_ring = if ring == 0 || 2 * ring == k { 1 } else { 2 };
        for &i in &pair[..in_ring] {
            let p = want + (i as f64) * step;
            let c = candidate(g, limits, p);
            let t = total(&c);
            let gap = angular_gap(p, want);
            if t == 0.0 && best.is_none_or(|(bg, _)| gap < bg) {
                best = Some((gap, p));
            }
            let score = c.shoulder_excess * 10.0 + c.wrist_excess;
            if score < least.0 {
                least = (score, p);
            }
        }
        if best.is_some() {
            break;
        }
    }
    match best {
        Some((_, p)) => {
            // Bisect along the shorter way from the feasible p towards want.
            let delta = wrap(want - p);
            let (mut ok, mut bad) = (0.0f64, delta);
            for _ in 0..params.bisection_steps {
                let mid = 0.5 * (ok + bad);
                if total(&candidate(g, limits, p + mid)) == 0.0 {
                    ok = mid;
                } else {
                    bad = mid;
                }
            }
            p + ok
        }
        None => {
            // Nothing feasible on the samples: refine the least-bad swivel between its
            // neighbours (golden-section search on the same score).
            let score = |p: f64| {
                let c = candidate(g, limits, p);
                c.shoulder_excess * 10.0 + c.wrist_excess
            };
            let (mut a, mut b) = (least.1 - step, least.1 + step);
            let r = 0.5 * (5f64.sqrt() - 1.0);
            // Each step keeps one of its two inner points as the next step's other one
            // (r^2 = 1 - r), so a step solves one new swivel, not two.
            let (mut c1, mut c2) = (b - r * (b - a), a + r * (b - a));
            let (mut s1, mut s2) = (score(c1), score(c2));
            for _ in 0..40 {
                if s1 < s2 {
                    b = c2;
                    (c2, s2) = (c1, s1);
                    c1 = b - r * (b - a);
                    s1 = score(c1);
                } else {
                    a = c1;
                    (c1, s1) = (c2, s2);
                    c2 = a + r * (b - a);
                    s2 = score(c2);
                }
            }
            let mid = 0.5 * (a + b);
            if score(mid) < least.0 {
                mid
            } else {
                least.1
            }
        }
    }
}

/// The arm's solution at swivel `phi`: the wrist clamped to its limits where the goal
/// orientation is out of them (step 5 of the module docs), mirrored back for a right arm.
pub(crate) fn finish(g: &Geometry, limits: &ArmLimits, phi: f64, right: bool) -> ArmSolution {
    let elbow = g.elbow;
    let c = candidate(g, limits, phi);
    let (mut pron, mut flex, mut dev) = c.wrist_angles;
    let mut wrist = c.wrist;
    let mut orientation_error = 0.0;
    if c.wrist_excess > 0.0 {
        (pron, flex, dev, wrist, orientation_error) = clamp_wrist(&c, limits);
    }
    let mut shoulder = c.shoulder;
    let mut elbow_m = g.elbow_m;
    if right {
        shoulder = mirror_m(&shoulder);
        elbow_m = mirror_m(&elbow_m);
        wrist = mirror_m(&wrist);
    }
    ArmSolution {
        shoulder,
        elbow: elbow_m,
        wrist,
        swivel: wrap(phi),
        elbow_flexion: elbow,
        twist: c.twist,
        pronation: pron,
        flexion: flex,
        deviation: dev,
        orientation_error,
        limit_excess: c.shoulder_excess,
    }
}

/// The wrist angles clamped to their ranges, the rotation they make and its angle from
/// the goal's wrist rotation.
pub(crate) fn clamp_wrist(c: &Candidate, limits: &ArmLimits) -> (f64, f64, f64, M3, f64) {
    let (pron, flex, dev) = c.wrist_angles;
    let pron = pron.clamp(limits.pronation.0, limits.pronation.1);
    let flex = flex.clamp(limits.flexion.0, limits.flexion.1);
    let dev = dev.clamp(limits.deviation.0, limits.deviation.1);
    let clamped = mul(&mul(&rot_x(pron), &rot_z(-flex)), &rot_y(-dev));
    let error = rotation_angle(&mul(&transpose(&clamped), &c.wrist));
    (pron, flex, dev, clamped, error)
}

/// A lower bound (rad) of how far the candidate's wrist rotation is from every rotation
/// within the wrist's limits (so of [`clamp_wrist`]'s error too), from its angles alone.
/// With `wrist = Rx(a) Rz(b) Ry(c)` (pronation `a`, flexion `-b`, deviation `-c`): a
/// rotation moves no vector further than its angle, so the wrist is at least as far from
/// an allowed rotation as its `y` column (latitude `b` from the `x` pole, longitude `a`)
/// and its `x` row (latitude `b` from `y`, longitude `c`) are from theirs: at least the
/// flexion's excess, and `asin(cos b sin d)` for a longitude `d` (wrapped, at most pi/2)
/// off its range, the distance to the nearest allowed meridian's great circle.
pub(crate) fn wrist_miss_bound(c: &Candidate, limits: &ArmLimits) -> f64 {
    if c.wrist_excess == 0.0 {
        return 0.0;
    }
    let (pron, flex, dev) = c.wrist_angles;
    let tau = std::f64::consts::TAU;
    let off = |v: f64, range: (f64, f64)| {
        let d = excess(v, range)
            .min(excess(v - tau, range))
            .min(excess(v + tau, range));
        d.min(std::f64::consts::FRAC_PI_2)
    };
    let cos_b = (1.0 - c.wrist[0][1] * c.wrist[0][1]).max(0.0).sqrt();
    let along = off(pron, limits.pronation).max(off(dev, limits.deviation));
    excess(flex, limits.flexion).max((cos_b * along.sin()).min(1.0).asin())
}

/// Solve many arms (every human's, every frame) in one call, in request order.
pub fn solve_arms(
    reqs: &[ArmRequest],
    limits: &ArmLimits,
    params: &ArmParams,
) -> Vec<Result<ArmSolution, IkError>> {
    // Arms are independent: split across threads once there are enough to pay for it.
    reqs.par_iter()
        .with_min_len(16)
        .map(|r| solve_arm(r, limits, params))
        .collect()
}

/// Forward kinematics of a solution in the side's shoulder frame: (elbow, wrist, hand).
pub fn arm_fk(sol: &ArmSolution, upper_m: f64, lower_m: f64, right: bool) -> (V3, V3, M3) {
    let axis = if right {
        [-1.0, 0.0, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let e = scale(apply(&sol.shoulder, axis), upper_m);
    let fore = mul(&sol.shoulder, &sol.elbow);
    let w = [
        e[0] + lower_m * apply(&fore, axis)[0],
        e[1] + lower_m * apply(&fore, axis)[1],
        e[2] + lower_m * apply(&fore, axis)[2],
    ];
    (e, w, mul(&fore, &sol.wrist))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Limits like the body's (the clearance tests share them).
    pub(crate) fn limits() -> ArmLimits {
        let d = f64::to_radians;
        ArmLimits {
            twist: (d(-90.0), d(70.0)),
            elbow: (0.0, d(150.0)),
            pronation: (d(-80.0), d(80.0)),
            flexion: (d(-70.0), d(80.0)),
            deviation: (d(-30.0), d(20.0)),
            forbidden_cones: vec![
                ([-1.0, 0.0, 0.0], d(40.0)),
                (normalize([0.0, 0.287, -0.958]), d(45.0)),
            ],
        }
    }

    fn geometry_of(r: &ArmRequest) -> Geometry {
        geometry(r.wrist, r.hand, r.upper_m, r.lower_m, norm(r.wrist))
    }

    fn req(wrist: V3, hand: M3, right: bool) -> ArmRequest {
        ArmRequest {
            upper_m: 0.33,
            lower_m: 0.26,
            right,
            wrist,
            hand,
            swivel_hint: None,
        }
    }

    /// A target made by forward kinematics of known, feasible joint angles.
    fn known(forward: f64, down: f64, elbow: f64, pron: f64, flex: f64) -> (V3, M3) {
        let shoulder = mul(&rot_y(-forward), &rot_z(-down));
        let fore = mul(&shoulder, &rot_y(-elbow));
        let e = scale(apply(&shoulder, [1.0, 0.0, 0.0]), 0.33);
        let f = apply(&fore, [1.0, 0.0, 0.0]);
        let w = [e[0] + 0.26 * f[0], e[1] + 0.26 * f[1], e[2] + 0.26 * f[2]];
        (w, mul(&fore, &mul(&rot_x(pron), &rot_z(-flex))))
    }

    #[test]
    fn fk_meets_the_target_both_sides() {
        for (k, &(fw, dn, el, pr, fl)) in [
            (0.9, 0.4, 0.8, 0.3, 0.2),
            (1.2, 0.9, 0.4, -0.5, -0.3),
            (0.5, -0.3, 1.5, 0.9, 0.6),
            (1.5, 0.2, 0.1, 0.0, 0.0),
        ]
        .iter()
        .enumerate()
        {
            let (w, hand) = known(fw, dn, el, pr, fl);
            for right in [false, true] {
                let (w, hand) = if right {
                    ([-w[0], w[1], w[2]], mirror_m(&hand))
                } else {
                    (w, hand)
                };
                let r = req(w, hand, right);
                let s = solve_arm(&r, &limits(), &ArmParams::default()).unwrap();
                let (_, got, h) = arm_fk(&s, 0.33, 0.26, right);
                assert!(norm(sub(got, w)) < 1e-9, "case {k}: {got:?} vs {w:?}");
                let err = rotation_angle(&mul(&transpose(&h), &hand));
                assert!(err < 1e-6, "case {k} right={right}: {err} rad, {s:?}");
                assert_eq!((s.orientation_error, s.limit_excess), (0.0, 0.0));
            }
        }
    }

    #[test]
    fn the_hint_is_kept_when_feasible_else_the_nearest_boundary() {
        let (w, hand) = known(0.9, 0.4, 0.8, 0.3, 0.2);
        let lim = limits();
        for hint in [-1.0, 0.0, 0.3, 0.5, 1.0, 2.0] {
            let mut r = req(w, hand, false);
            r.swivel_hint = Some(hint);
            let s = solve_arm(&r, &lim, &ArmParams::default()).unwrap();
            assert_eq!(s.limit_excess + s.orientation_error, 0.0);
            let g = geometry_of(&r);
            let feasible = |p: f64| {
                let c = candidate(&g, &lim, p);
                c.shoulder_excess + c.wrist_excess == 0.0
            };
            if feasible(hint) {
                assert!((s.swivel - hint).abs() < 1e-12);
            } else {
                // A boundary: a step further towards the hint is infeasible.
                let toward = wrap(hint - s.swivel).signum() * 1e-5;
                assert!(feasible(s.swivel) && !feasible(s.swivel + toward), "{hint}");
            }
        }
    }

    #[test]
    fn an_infeasible_preference_moves_to_the_nearest_boundary() {
        // Hand turned palm up (supinated past 80 degrees for most swivels).
        let hand = rot_x(-1.6);
        let r = req([0.2, -0.1, 0.4], hand, false);
        let s = solve_arm(&r, &limits(), &ArmParams::default()).unwrap();
        let tol = 1e-6;
        assert!(s.pronation >= -80f64.to_radians() - tol);
        assert!(s.twist >= -90f64.to_radians() - tol && s.twist <= 70f64.to_radians() + tol);
    }

    #[test]
    fn too_far_says_by_how_much() {
        let r = req([0.0, 0.0, 0.69], rot_x(0.0), false);
        match solve_arm(&r, &limits(), &ArmParams::default()) {
            Err(IkError::TooFar { short_m, .. }) => assert!((short_m - 0.10).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn batch_equals_one_by_one() {
        let reqs: Vec<ArmRequest> = (0..20)
            .map(|i| {
                let t = i as f64 * 0.1;
                req(
                    [0.2 * t.cos(), -0.2, 0.3 + 0.1 * t.sin()],
                    rot_x(0.1 * t),
                    i % 2 == 0,
                )
            })
            .collect();
        let batch = solve_arms(&reqs, &limits(), &ArmParams::default());
        for (r, b) in reqs.iter().zip(batch) {
            assert_eq!(b, solve_arm(r, &limits(), &ArmParams::default()));
        }
    }

    #[test]
    fn the_quarter_turn_constant_is_rot_z() {
        assert_eq!(RZ_QUARTER, rot_z(std::f64::consts::FRAC_PI_2));
    }

    #[test]
    fn euler_round_trip() {
        let r = mul(&mul(&rot_x(0.3), &rot_z(-0.4)), &rot_y(0.7));
        let (a, b, c) = euler_xzy(&r);
        assert!((a - 0.3).abs() < 1e-12 && (b + 0.4).abs() < 1e-12 && (c - 0.7).abs() < 1e-12);
    }

    #[test]
    fn the_wrist_miss_bound_is_below_every_allowed_rotation() {
        // Wrists on a grid of angles in and far out of the limits: the bound is never more
        // than the clamped error nor than the nearest allowed rotation of a dense grid, and
        // it is not vacuous (two in five wrists well out of range get half their clamped error).
        let lim = limits();
        let span = |(lo, hi): (f64, f64), k: usize, n: usize| lo + (hi - lo) * k as f64 / n as f64;
        let mut allowed = Vec::new();
        for i in 0..=12 {
            for j in 0..=12 {
                for k in 0..=12 {
                    let (a, b, c) = (
                        span(lim.pronation, i, 12),
                        -span(lim.flexion, j, 12),
                        -span(lim.deviation, k, 12),
                    );
                    allowed.push(mul(&mul(&rot_x(a), &rot_z(b)), &rot_y(c)));
                }
            }
        }
        let upper = Upper {
            shoulder: rot_x(0.0),
            forearm: rot_x(0.0),
            twist: 0.0,
            shoulder_excess: 0.0,
        };
        let (mut out, mut tight) = (0, 0);
        for i in 0..11 {
            for j in 0..9 {
                for k in 0..9 {
                    let a = -3.1 + 6.2 * f64::from(i) / 10.0;
                    let b = -1.5 + 3.0 * f64::from(j) / 8.0;
                    let c = -3.1 + 6.2 * f64::from(k) / 8.0;
                    let w = mul(&mul(&rot_x(a), &rot_z(b)), &rot_y(c));
                    let cand = with_hand(&upper, &w, &lim);
                    let bound = wrist_miss_bound(&cand, &lim);
                    let nearest = allowed
                        .iter()
                        .map(|s| rotation_angle(&mul(&transpose(s), &w)))
                        .fold(f64::INFINITY, f64::min);
                    assert!(bound <= nearest + 1e-12, "{a} {b} {c}: {bound} > {nearest}");
                    if cand.wrist_excess == 0.0 {
                        assert_eq!(bound, 0.0);
                        continue;
                    }
                    let error = clamp_wrist(&cand, &lim).4;
                    assert!(bound <= error + 1e-12, "{a} {b} {c}: {bound} > {error}");
                    if error > 0.2 {
                        out += 1;
                        tight += usize::from(bound >= 0.5 * error);
                    }
                }
            }
        }
        assert!(out > 400 && tight * 5 >= out * 2, "{tight} of {out}");
    }
}
