//! The grasp search (Abacı et al., §6): place the palm against a region of a tube, then
//! close each selected finger by dichotomy on its joints until its capsules touch the
//! region's capsules within the touch tolerance, never inside.
//!
//! Wrist poses come from the designer's ranges in a dichotomy order: centre first, then
//! the halves, then the quarters …, each dimension on its own odd stride through the
//! same dyadic sequence so the dimensions do not move in lockstep; a non-zero seed
//! shifts and re-strides the sequence, so repeated grasps differ but stay in range.
//!
//! For a finger, the finger plane (normal: its flexion axis after abduction, through its
//! MCP joint) cut with the region's centre line picks the region capsules it can meet;
//! only those are tested while it closes. The accepted posture is then checked against
//! every region capsule and the palm, so no segment is ever returned inside.

use crate::capsule::segment_distance;
use crate::geom::{add, cross, dist, dot, norm, normalize, scale, sub, V3};
use crate::hand::{Hand, Pose, N_ANGLES, N_DIGITS, THUMB};
use crate::sdf::Sdf;

/// One capsule of the grasp region, in object space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionCapsule {
    pub a: V3,
    pub b: V3,
    pub radius: f64,
}

/// A closed interval; `lo == hi` is a fixed value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
}

impl Range {
    pub fn fixed(v: f64) -> Self {
        Range { lo: v, hi: v }
    }
    fn at(&self, u: f64) -> f64 {
        self.lo + (self.hi - self.lo) * u
    }
    fn is_range(&self) -> bool {
        self.hi > self.lo
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThumbMode {
    /// The thumb wraps the tube opposite the fingers.
    Closed,
    /// The thumb lies along the tube, touching its side.
    Side,
}

#[derive(Debug, Clone, PartialEq)]
pub struct GraspParams {
    /// Where the palm meets the region: 0 at its first section, 1 at its last.
    pub position: Range,
    /// Rotation of the hand around the tube axis (rad); 0 puts the back of the hand on
    /// the side of the object's +Y (or +Z when the tube is vertical).
    pub roll: Range,
    /// Tilt of the hand's flexion axis away from the tube axis (rad).
    pub tilt: Range,
    /// Angle between neighbouring fingers (rad); the middle finger is the reference.
    pub spread: Range,
    /// How far a segment may sink into the tube (m).
    pub tolerance: f64,
    pub thumb: ThumbMode,
    /// Which digits take part: thumb, index, middle, ring, little.
    pub digits: [bool; N_DIGITS],
    pub max_postures: usize,
    pub seed: u64,
    /// Where roll 0 puts the back of the hand: this direction projected off the tube
    /// axis (e.g. away from the object's centre, so the palm faces the object); zero
    /// means world +Y (or +Z for a vertical tube).
    pub up: V3,
}

/// The search's own fixed settings, with reasons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchSettings {
    /// Coarse steps of a joint sweep before bisection. Reason: the first contact along
    /// a sweep is wanted, and a bisection alone could jump past a thin tube.
    pub sweep_steps: usize,
    /// Bisection halvings after the coarse step. Reason: 2⁻²⁰ of a 100° sweep is 2e-6
    /// rad, far below any touch tolerance.
    pub bisections: usize,
    /// Contacts must surround the tube over at least this angle (rad) around its axis
    /// for a wrap. Reason: below a half-turn the hand only rests on the tube (a 10 cm
    /// tube is touched by fingers that cannot wrap it).
    pub min_wrap: f64,
    /// A side thumb must be within this angle (rad) of parallel to the tube axis.
    pub side_thumb_max_angle: f64,
}

impl Default for SearchSettings {
    fn default() -> Self {
        SearchSettings {
            sweep_steps: 16,
            bisections: 20,
            min_wrap: std::f64::consts::PI,
            side_thumb_max_angle: 35f64.to_radians(),
        }
    }
}

/// State of a capsule against the region (the paper's three cases).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    Outside,
    Touching,
    Inside,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// The region has no capsule.
    EmptyRegion,
    /// No finger plane of this digit meets the region (it lies beyond the region's ends).
    OffRegion(usize),
    /// The digit closed to its joint limits without touching.
    NeverTouched(usize),
    /// The digit hit the palm before touching the tube (the tube is too thin).
    HitPalm(usize),
    /// The digit hit another part of the object before touching the tube.
    HitObject(usize),
    /// A digit was already inside the tube in its open posture.
    StartsInside(usize),
    /// The side thumb could not lie along the tube.
    ThumbNotParallel,
    /// Every digit touched, but the contacts do not surround the tube (too thick).
    NoWrap,
    /// A fixed (non-selected) digit or the palm ends up inside the tube.
    Penetration,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SegmentReport {
    /// Digit index (0..5), or `usize::MAX` for palm capsules.
    pub digit: usize,
    /// Segment within the digit (0..3), or the palm capsule index.
    pub segment: usize,
    pub state: State,
    /// Segment distance minus radius sum (m): > 0 apart, ≤ 0 touching or inside.
    pub clearance: f64,
    pub start: V3,
    pub end: V3,
    pub radius: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct GraspOutcome {
    pub success: bool,
    pub wrist: Pose,
    pub angles: [[f64; N_ANGLES]; N_DIGITS],
    pub segments: Vec<SegmentReport>,
    pub postures_tried: usize,
    /// Why the last tried posture failed (the most common reason when all failed).
    pub failure: Option<Failure>,
    /// The wrist parameters used: position, roll, tilt, spread.
    pub wrist_params: [f64; 4],
    /// Angle (rad) over which the contacts surround the tube.
    pub wrap: f64,
}

/// The dyadic sequence 1/2, 1/4, 3/4, 1/8, 5/8, 3/8, 7/8 … (van der Corput, base 2).
fn van_der_corput(mut k: u64) -> f64 {
    let mut v = 0.0;
    let mut f = 0.5;
    while k > 0 {
        if k & 1 == 1 {
            v += f;
        }
        k >>= 1;
        f *= 0.5;
    }
    v
}

/// splitmix64: a small, well-mixed generator for the seed's shifts and strides.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The `k`-th wrist sample in [0,1)^4: centre first for seed 0.
fn sample(k: usize, seed: u64, n: usize) -> [f64; 4] {
    let m = (n.max(1)).next_power_of_two() as u64;
    let mut st = seed;
    let mut out = [0.5; 4];
    for (j, o) in out.iter_mut().enumerate() {
        let (shift, stride) = if seed == 0 {
            (0, 2 * j as u64 + 1)
        } else {
            (splitmix(&mut st) % m, (splitmix(&mut st) % m) | 1)
        };
        let idx = ((k as u64).wrapping_mul(stride).wrapping_add(shift)) % m;
        // Index 0 of the dyadic sequence is 0; start at 1 so the first sample is 1/2.
        *o = van_der_corput(idx % m + 1);
        if *o >= 1.0 {
            *o = 0.5;
        }
    }
    out
}

struct Frame {
    /// Point on the region's centre line and its unit tangent, outward normal.
    point: V3,
    tangent: V3,
    radius: f64,
}

/// The point at fraction `u` of the region's centre line, its tangent and radius.
fn along(region: &[RegionCapsule], u: f64) -> Frame {
    let total: f64 = region.iter().map(|c| dist(c.a, c.b)).sum();
    let mut target = u.clamp(0.0, 1.0) * total;
    for (i, c) in region.iter().enumerate() {
        let l = dist(c.a, c.b);
        if target <= l || i + 1 == region.len() {
            let t = if l > 0.0 { (target / l).clamp(0.0, 1.0) } else { 0.0 };
            return Frame {
                point: add(c.a, scale(sub(c.b, c.a), t)),
                tangent: normalize(sub(c.b, c.a)),
                radius: c.radius,
            };
        }
        target -= l;
    }
    Frame {
        point: [0.0; 3],
        tangent: [1.0, 0.0, 0.0],
        radius: 0.0,
    }
}

/// A unit vector perpendicular to `t`: `up` projected off `t`, or world +Y (+Z when `t`
/// is nearly vertical) when `up` is zero or along `t`.
fn reference_normal(t: V3, up: V3) -> V3 {
    let given = normalize(up);
    if norm(given) > 0.0 && dot(t, given).abs() < 0.95 {
        return normalize(sub(given, scale(t, dot(given, t))));
    }
    let up = if dot(t, [0.0, 1.0, 0.0]).abs() < 0.9 { [0.0, 1.0, 0.0] } else { [0.0, 0.0, 1.0] };
    normalize(sub(up, scale(t, dot(up, t))))
}

/// Grip point of the hand frame: where the tube axis crosses under the palm.
fn grip_point(hand: &Hand, tube_radius: f64, tolerance: f64) -> V3 {
    // Between the wrist and the MCP heads, 85 % of the way: the proximal phalanges then
    // wrap the tube, as in a power grasp.
    let mcp_x: f64 = (1..N_DIGITS).map(|d| hand.origins[d][0]).sum::<f64>() / 4.0;
    let palm_r = hand.palm.iter().map(|p| p.1).fold(0.0, f64::max);
    // The palm sinks half the tolerance into the tube: touching, never inside.
    [0.85 * mcp_x, 0.0, -(palm_r + tube_radius - 0.5 * tolerance)]
}

fn wrist_pose(hand: &Hand, region: &[RegionCapsule], p: &GraspParams, w: [f64; 4]) -> Pose {
    let f = along(region, w[0]);
    let n0 = reference_normal(f.tangent, p.up);
    let b0 = cross(f.tangent, n0);
    let (sr, cr) = w[1].sin_cos();
    let n = add(scale(n0, cr), scale(b0, sr));
    let (st, ct) = w[2].sin_cos();
    let y = normalize(add(scale(f.tangent, ct), scale(cross(n, f.tangent), st)));
    let z = n;
    let x = cross(y, z);
    let rot = [x, y, z];
    let g = grip_point(hand, f.radius, p.tolerance);
    let origin = sub(f.point, crate::hand::apply_rot(&rot, g));
    Pose { rot, origin }
}

/// Capsule clearances against a set of region capsules: min of `D - Rsum`.
fn clearance(seg: &[V3; 2], r: f64, region: &[RegionCapsule], which: &[usize]) -> f64 {
    let mut best = f64::INFINITY;
    for &i in which {
        let c = &region[i];
        let d = segment_distance(seg[0], seg[1], c.a, c.b).distance - (r + c.radius);
        if d < best {
            best = d;
        }
    }
    best
}

fn state_of(clear: f64, tol: f64) -> State {
    if clear > 0.0 {
        State::Outside
    } else if clear > -tol {
        State::Touching
    } else {
        State::Inside
    }
}

struct Ctx<'a> {
    hand: &'a Hand,
    region: &'a [RegionCapsule],
    /// The whole object, when given: nothing may sink into it deeper than
    /// `tol + obstacle.pitch` (the tolerance plus the field's resolution).
    obstacle: Option<&'a Sdf>,
    /// Bit `d` set when digit `d` was stopped by another part of the object.
    blocked: std::cell::Cell<u8>,
    all: Vec<usize>,
    wrist: Pose,
    palm_world: Vec<([V3; 2], f64)>,
    tol: f64,
    settings: SearchSettings,
}

impl Ctx<'_> {
    fn world_segments(&self, d: usize, a: &[f64; N_ANGLES]) -> [[V3; 2]; 3] {
        let segs = self.hand.digit_segments(d, a);
        segs.map(|s| [self.wrist.apply(s[0]), self.wrist.apply(s[1])])
    }

    /// Min clearance of digit `d`'s segments `from..3` against `which` region capsules,
    /// and the segment that attains it.
    fn digit_clearance(&self, d: usize, a: &[f64; N_ANGLES], from: usize, which: &[usize]) -> (f64, usize) {
        let segs = self.world_segments(d, a);
        let mut best = (f64::INFINITY, from);
        for (k, seg) in segs.iter().enumerate().skip(from) {
            let c = clearance(seg, self.hand.radii[d][k], self.region, which);
            if c < best.0 {
                best = (c, k);
            }
        }
        best
    }

    /// Min clearance of digit `d`'s distal segments (2 and 3) against the palm.
    fn palm_clearance(&self, d: usize, a: &[f64; N_ANGLES]) -> f64 {
        let segs = self.world_segments(d, a);
        let mut best = f64::INFINITY;
        for (k, seg) in segs.iter().enumerate().skip(1) {
            for (ps, pr) in &self.palm_world {
                let c = segment_distance(seg[0], seg[1], ps[0], ps[1]).distance - (pr + self.hand.radii[d][k]);
                best = best.min(c);
            }
        }
        best
    }

    /// Least clearance of digit `d`'s segments `from..3` against the whole object.
    fn obstacle_clearance(&self, d: usize, a: &[f64; N_ANGLES], from: usize) -> f64 {
        let Some(sdf) = self.obstacle else { return f64::INFINITY };
        let segs = self.world_segments(d, a);
        (from..3)
            .map(|k| sdf.capsule_clearance(segs[k][0], segs[k][1], self.hand.radii[d][k]))
            .fold(f64::INFINITY, f64::min)
    }

    /// How deep a capsule may sink into the obstacle field: the tolerance plus the
    /// field's resolution (a grid cannot place the surface more finely).
    fn obstacle_limit(&self) -> f64 {
        -(self.tol + self.obstacle.map_or(0.0, |s| s.pitch))
    }

    /// Region capsules the finger plane of digit `d` meets.
    fn candidates(&self, d: usize, abd: f64) -> Vec<usize> {
        let nrm = crate::hand::apply_rot(&self.wrist.rot, self.hand.flexion_axis(d, abd));
        let base = self.wrist.apply(self.hand.base(d));
        let reach: f64 = self.hand.lengths[d].iter().sum::<f64>() + self.hand.radii[d][0];
        let mut out = Vec::new();
        for (i, c) in self.region.iter().enumerate() {
            let (da, db) = (dot(sub(c.a, base), nrm), dot(sub(c.b, base), nrm));
            let crosses = da * db <= 0.0;
            let near = da.abs().min(db.abs()) <= c.radius + self.hand.radii[d][0];
            let reachable = segment_distance(c.a, c.b, base, base).distance <= reach + c.radius;
            if (crosses || near) && reachable {
                out.push(i);
            }
        }
        out
    }

    /// Sweep one joint group over `span = (lo, hi)` (coarse steps, then bisection) and return
    /// the first angle at which the digit touches, or None when it never does.
    /// `set(angles, x)` writes the swept angle(s); `from` is the first moving segment.
    fn close<F: Fn(&mut [f64; N_ANGLES], f64)>(
        &self,
        d: usize,
        angles: &mut [f64; N_ANGLES],
        (lo, hi): (f64, f64),
        from: usize,
        which: &[usize],
        set: F,
    ) -> Result<Option<usize>, Failure> {
        let eval = |x: f64, a: &mut [f64; N_ANGLES]| {
            set(a, x);
            self.digit_clearance(d, a, from, which)
        };
        let (c0, k0) = eval(lo, angles);
        if c0 <= -self.tol {
            return Err(Failure::StartsInside(d));
        }
        if self.obstacle_clearance(d, angles, from) <= self.obstacle_limit() {
            // Already inside another part of the object before moving: no sweep helps.
            self.blocked.set(self.blocked.get() | (1 << d));
            return Err(Failure::HitObject(d));
        }
        if c0 <= 0.0 {
            return Ok(Some(k0));
        }
        let steps = self.settings.sweep_steps.max(1);
        let mut prev = lo;
        for i in 1..=steps {
            let x = lo + (hi - lo) * i as f64 / steps as f64;
            let (c, k) = eval(x, angles);
            // The thumb sits beside the palm: only fingers can curl into it.
            if d != THUMB && c > 0.0 && self.palm_clearance(d, angles) <= -self.tol {
                return Err(Failure::HitPalm(d));
            }
            if c > 0.0 && self.obstacle_clearance(d, angles, from) <= 0.0 {
                // Another part of the object is in the way: the digit rests on it. Find
                // the contact (bisection on the object's clearance into the touch band)
                // and stop there; the caller goes on with the next joints.
                let (mut a, mut b) = (prev, x);
                for _ in 0..self.settings.bisections {
                    let m = 0.5 * (a + b);
                    set(angles, m);
                    let co = self.obstacle_clearance(d, angles, from);
                    if co > 0.0 {
                        a = m;
                    } else if co <= -self.tol {
                        b = m;
                    } else {
                        a = m;
                        break;
                    }
                }
                let (ca, ka) = eval(a, angles);
                self.blocked.set(self.blocked.get() | (1 << d));
                return Ok(if ca <= 0.0 && ca > -self.tol { Some(ka) } else { Some(from) });
            }
            if c <= 0.0 {
                if c > -self.tol {
                    return Ok(Some(k));
                }
                // Bisect [prev, x] for the touch band.
                let (mut a, mut b) = (prev, x);
                let mut best = None;
                for _ in 0..self.settings.bisections {
                    let m = 0.5 * (a + b);
                    let (cm, km) = eval(m, angles);
                    if cm > 0.0 {
                        a = m;
                    } else if cm <= -self.tol {
                        b = m;
                    } else {
                        best = Some((m, km));
                        break;
                    }
                }
                let Some((m, km)) = best else {
                    // The band is thinner than the bisection resolution: take the last
                    // outside angle (clearance a hair above zero counts as touching
                    // only when within the tolerance, which it is not here).
                    eval(a, angles);
                    return Ok(None);
                };
                eval(m, angles);
                return Ok(Some(km));
            }
            prev = x;
        }
        Ok(None)
    }

    /// Close digit `d`: MCP (or CMC) flexion first, then the distal joints. Returns
    /// whether it touches the region.
    fn close_digit(&self, d: usize, angles: &mut [f64; N_ANGLES], which: &[usize]) -> Result<(), Failure> {
        let h = self.hand;
        let ratio = h.dip_pip_ratio;
        // Fingers start straight; the thumb starts extended, out of the palm's way.
        let lo1 = if d == THUMB { h.lower[d][1] } else { h.lower[d][1].max(0.0) };
        let hi1 = h.upper[d][1];
        angles[1] = lo1;
        angles[2] = h.lower[d][2].max(0.0);
        angles[3] = h.lower[d][3].max(0.0);
        let mut first = self.close(d, angles, (lo1, hi1), 0, which, |a, x| a[1] = x)?;
        if let Some(k) = first {
            if k > 0 {
                return Ok(());
            }
        }
        if first.is_none() && d == THUMB {
            // The thumb's second CMC axis: swing it from its open abduction towards the
            // other limit, across the tube, until it touches.
            let start = angles[0];
            let (l0, u0) = (h.lower[d][0], h.upper[d][0]);
            let target = if start - l0 > u0 - start { l0 } else { u0 };
            first = self.close(d, angles, (start, target), 0, which, |a, x| a[0] = x)?;
            if first.is_some() {
                return Ok(());
            }
        }
        // Distal joints together (DIP coupled to PIP; the thumb's IP follows its MCP).
        let (lo2, hi2) = (h.lower[d][2].max(0.0), h.upper[d][2]);
        let (lo3, hi3) = (h.lower[d][3], h.upper[d][3]);
        let coupled = move |a: &mut [f64; N_ANGLES], x: f64| {
            a[2] = x;
            a[3] = (ratio * x).clamp(lo3, hi3);
        };
        match self.close(d, angles, (lo2, hi2), 1, which, coupled)? {
            Some(_) => Ok(()),
            None if first.is_some() => Ok(()),
            None if self.blocked.get() & (1 << d) != 0 => Err(Failure::HitObject(d)),
            None => Err(Failure::NeverTouched(d)),
        }
    }
}

/// Run the search.
pub fn grasp(
    hand: &Hand,
    region: &[RegionCapsule],
    obstacle: Option<&Sdf>,
    params: &GraspParams,
    settings: SearchSettings,
) -> GraspOutcome {
    let mut out = GraspOutcome {
        success: false,
        wrist: Pose::IDENTITY,
        angles: [[0.0; N_ANGLES]; N_DIGITS],
        segments: Vec::new(),
        postures_tried: 0,
        failure: None,
        wrist_params: [0.0; 4],
        wrap: 0.0,
    };
    if region.is_empty() {
        out.failure = Some(Failure::EmptyRegion);
        return out;
    }
    let dims = [params.position, params.roll, params.tilt, params.spread];
    let n = params.max_postures.max(1);
    let mut tally: Vec<(Failure, usize)> = Vec::new();
    for k in 0..n {
        let u = sample(k, params.seed, n);
        let w: [f64; 4] = std::array::from_fn(|j| if dims[j].is_range() { dims[j].at(u[j]) } else { dims[j].lo });
        out.postures_tried = k + 1;
        // Only the first pose's failure is reported in full; later failures skip the
        // per-segment report.
        match try_posture(hand, region, obstacle, params, settings, w, k == 0) {
            Ok(o) => return GraspOutcome { postures_tried: k + 1, ..o },
            Err(boxed) => {
                let (f, o) = *boxed;
                match tally.iter_mut().find(|e| e.0 == f) {
                    Some(e) => e.1 += 1,
                    None => tally.push((f, 1)),
                }
                if k == 0 {
                    out = GraspOutcome { postures_tried: 1, ..o };
                }
            }
        }
    }
    out.success = false;
    out.failure = tally.iter().max_by_key(|e| e.1).map(|e| e.0);
    out.postures_tried = n;
    out
}

type Tried = Result<GraspOutcome, Box<(Failure, GraspOutcome)>>;

fn try_posture(
    hand: &Hand,
    region: &[RegionCapsule],
    obstacle: Option<&Sdf>,
    p: &GraspParams,
    settings: SearchSettings,
    w: [f64; 4],
    report_failure: bool,
) -> Tried {
    let wrist = wrist_pose(hand, region, p, w);
    let palm_world: Vec<([V3; 2], f64)> = hand
        .palm_segments()
        .into_iter()
        .map(|(s, r)| ([wrist.apply(s[0]), wrist.apply(s[1])], r))
        .collect();
    let ctx = Ctx {
        hand,
        region,
        obstacle,
        blocked: std::cell::Cell::new(0),
        all: (0..region.len()).collect(),
        wrist,
        palm_world,
        tol: p.tolerance,
        settings,
    };
    let spread = w[3];
    let mut angles = [[0.0; N_ANGLES]; N_DIGITS];
    // Abduction: index +spread, middle 0, ring -spread, little -2 spread.
    for (d, a) in angles.iter_mut().enumerate().skip(1) {
        a[0] = (spread * (2.0 - d as f64)).clamp(hand.lower[d][0], hand.upper[d][0]);
    }
    angles[THUMB][0] = match p.thumb {
        ThumbMode::Closed => open_thumb_abduction(&ctx),
        ThumbMode::Side => 0.0, // chosen by side_thumb
    };
    let mut failure: Option<Failure> = None;
    // Fail fast: a selected finger whose plane misses the region cannot touch it, so
    // this pose is dropped before any digit is closed.
    // The finger plane picks the capsules a finger can meet; the thumb moves on two axes
    // out of any one plane, so it is tested against the whole region.
    let which: [Vec<usize>; N_DIGITS] = std::array::from_fn(|d| {
        if d == THUMB || !p.digits[d] {
            Vec::new()
        } else {
            ctx.candidates(d, angles[d][0])
        }
    });
    if let Some(d) = (1..N_DIGITS).find(|&d| p.digits[d] && which[d].is_empty()) {
        failure = Some(Failure::OffRegion(d));
    }
    // …and so is a pose whose palm is already inside another part of the object.
    if let Some(o) = obstacle {
        if ctx.palm_world.iter().any(|(s, r)| o.capsule_clearance(s[0], s[1], *r) <= ctx.obstacle_limit()) {
            failure = failure.or(Some(Failure::Penetration));
        }
    }
    for (d, slot) in angles.iter_mut().enumerate() {
        if failure.is_some() {
            break;
        }
        if !p.digits[d] {
            // A finger that takes no part curls in until it touches or reaches its
            // limits (the paper's "predefined posture"), so it does not stick out
            // through the object; the thumb stays open.
            if d != THUMB {
                let mut a = *slot;
                if ctx.close_digit(d, &mut a, &ctx.all).is_ok()
                    || ctx.digit_clearance(d, &a, 0, &ctx.all).0 > -ctx.tol
                {
                    *slot = a;
                }
            }
            continue;
        }
        let which: &[usize] = if d == THUMB { &ctx.all } else { &which[d] };
        let mut a = *slot;
        let r = if d == THUMB && p.thumb == ThumbMode::Side {
            side_thumb(&ctx, &mut a, which)
        } else {
            ctx.close_digit(d, &mut a, which)
        };
        *slot = a;
        if let Err(f) = r {
            failure = Some(f);
            break;
        }
    }
    hand.clamp(&mut angles);
    let (segments, wrap) = if failure.is_some() && !report_failure {
        (Vec::new(), 0.0)
    } else {
        report(&ctx, &angles, p)
    };
    let mut o = GraspOutcome {
        success: false,
        wrist,
        angles,
        segments,
        postures_tried: 0,
        failure,
        wrist_params: w,
        wrap,
    };
    if let Some(f) = failure {
        return Err(Box::new((f, o)));
    }
    // Every selected digit touches, nothing is inside, limits hold, the wrap surrounds.
    for d in (0..N_DIGITS).filter(|&d| p.digits[d]) {
        let touches = o.segments.iter().any(|s| s.digit == d && s.state == State::Touching);
        if !touches {
            let f = if ctx.blocked.get() & (1 << d) != 0 {
                Failure::HitObject(d)
            } else {
                Failure::NeverTouched(d)
            };
            o.failure = Some(f);
            return Err(Box::new((f, o)));
        }
    }
    if o.segments.iter().any(|s| s.state == State::Inside) {
        o.failure = Some(Failure::Penetration);
        return Err(Box::new((Failure::Penetration, o)));
    }
    if p.thumb == ThumbMode::Side && p.digits[THUMB] && !thumb_parallel(&ctx, &angles, settings) {
        o.failure = Some(Failure::ThumbNotParallel);
        return Err(Box::new((Failure::ThumbNotParallel, o)));
    }
    if wrap < settings.min_wrap {
        o.failure = Some(Failure::NoWrap);
        return Err(Box::new((Failure::NoWrap, o)));
    }
    o.success = true;
    Ok(o)
}

/// Every capsule's state against all region capsules, and the wrap angle of the
/// touching ones (the palm included) around the tube axis.
fn report(ctx: &Ctx<'_>, angles: &[[f64; N_ANGLES]; N_DIGITS], p: &GraspParams) -> (Vec<SegmentReport>, f64) {
    let mut segs = Vec::new();
    let mut contacts: Vec<V3> = Vec::new();
    let push_contact = |seg: &[V3; 2], contacts: &mut Vec<V3>| {
        // The direction from the nearest tube axis point to the nearest segment point.
        let mut best = (f64::INFINITY, [0.0; 3]);
        for c in ctx.region {
            let sd = segment_distance(seg[0], seg[1], c.a, c.b);
            if sd.distance < best.0 {
                let ps = add(seg[0], scale(sub(seg[1], seg[0]), sd.s));
                let pt = add(c.a, scale(sub(c.b, c.a), sd.t));
                let axis = normalize(sub(c.b, c.a));
                let radial = sub(ps, pt);
                best = (sd.distance, normalize(sub(radial, scale(axis, dot(radial, axis)))));
            }
        }
        if norm(best.1) > 0.0 {
            contacts.push(best.1);
        }
    };
    // Against the whole object: deeper than the limit is inside; within the touch band
    // the capsule rests on the object (a finger on a mug's body counts as a contact).
    let object_state = |s: &[V3; 2], r: f64| -> Option<State> {
        let o = ctx.obstacle?;
        let c = o.capsule_clearance(s[0], s[1], r);
        if c <= ctx.obstacle_limit() {
            Some(State::Inside)
        } else if c <= 0.0 {
            Some(State::Touching)
        } else {
            None
        }
    };
    let combine = |region: State, object: Option<State>| match (region, object) {
        (_, Some(State::Inside)) | (State::Inside, _) => State::Inside,
        (State::Touching, _) | (_, Some(State::Touching)) => State::Touching,
        _ => State::Outside,
    };
    for (i, (s, r)) in ctx.palm_world.iter().enumerate() {
        let c = clearance(s, *r, ctx.region, &ctx.all);
        let st = combine(state_of(c, ctx.tol), object_state(s, *r));
        if st == State::Touching {
            push_contact(s, &mut contacts);
        }
        segs.push(SegmentReport { digit: usize::MAX, segment: i, state: st, clearance: c, start: s[0], end: s[1], radius: *r });
    }
    for (d, a) in angles.iter().enumerate() {
        for (k, s) in ctx.world_segments(d, a).iter().enumerate() {
            let r = ctx.hand.radii[d][k];
            let c = clearance(s, r, ctx.region, &ctx.all);
            let st = combine(state_of(c, ctx.tol), object_state(s, r));
            if st == State::Touching && p.digits[d] {
                push_contact(s, &mut contacts);
            }
            segs.push(SegmentReport { digit: d, segment: k, state: st, clearance: c, start: s[0], end: s[1], radius: r });
        }
    }
    (segs, wrap_angle(&contacts, ctx))
}

/// The largest angle around the tube axis not covered by a gap between contacts: 2π
/// minus the largest gap between consecutive contact directions.
fn wrap_angle(dirs: &[V3], ctx: &Ctx<'_>) -> f64 {
    if dirs.len() < 2 {
        return 0.0;
    }
    let f = along(ctx.region, 0.5);
    let n0 = reference_normal(f.tangent, [0.0; 3]);
    let b0 = cross(f.tangent, n0);
    let mut ang: Vec<f64> = dirs.iter().map(|v| dot(*v, b0).atan2(dot(*v, n0))).collect();
    ang.sort_by(|a, b| a.total_cmp(b));
    let mut gap: f64 = ang[0] + 2.0 * std::f64::consts::PI - ang[ang.len() - 1];
    for w in ang.windows(2) {
        gap = gap.max(w[1] - w[0]);
    }
    2.0 * std::f64::consts::PI - gap
}

/// The thumb abduction that keeps the extended thumb farthest from the tube, so that it
/// can then close around it.
fn open_thumb_abduction(ctx: &Ctx<'_>) -> f64 {
    let h = ctx.hand;
    let steps = 16;
    let mut best = (f64::NEG_INFINITY, 0.0);
    for i in 0..=steps {
        let abd = h.lower[THUMB][0] + (h.upper[THUMB][0] - h.lower[THUMB][0]) * i as f64 / steps as f64;
        let a = [abd, h.lower[THUMB][1], h.lower[THUMB][2].max(0.0), h.lower[THUMB][3].max(0.0)];
        let (c, _) = ctx.digit_clearance(THUMB, &a, 0, &ctx.all);
        if c > best.0 {
            best = (c, abd);
        }
    }
    best.1
}

/// The side thumb: for a grid of CMC abductions and MCP flexions (IP straight), swing
/// the CMC flexion until the thumb touches, and keep the touching posture whose phalanges
/// lie most parallel to the tube axis.
fn side_thumb(ctx: &Ctx<'_>, a: &mut [f64; N_ANGLES], which: &[usize]) -> Result<(), Failure> {
    let h = ctx.hand;
    let (lo, hi) = (h.lower[THUMB], h.upper[THUMB]);
    let steps = 12;
    let mut best: Option<(f64, [f64; N_ANGLES])> = None;
    let mut last = Failure::NeverTouched(THUMB);
    for i in 0..=steps {
        let abd = lo[0] + (hi[0] - lo[0]) * i as f64 / steps as f64;
        for j in 0..=steps / 2 {
            let mcp = lo[2] + (hi[2] - lo[2]) * j as f64 / (steps / 2) as f64;
            let mut t = [abd, lo[1], mcp, lo[3].max(0.0)];
            match ctx.close(THUMB, &mut t, (lo[1], hi[1]), 0, which, |a, x| a[1] = x) {
                Ok(Some(_)) => {
                    let score = thumb_alignment(ctx, &t);
                    if best.is_none_or(|b| score > b.0) {
                        best = Some((score, t));
                    }
                }
                Ok(None) => {}
                Err(e) => last = e,
            }
        }
    }
    match best {
        Some((score, t)) if score >= ctx.settings.side_thumb_max_angle.cos() => {
            *a = t;
            Ok(())
        }
        Some(_) => Err(Failure::ThumbNotParallel),
        None => Err(last),
    }
}

/// |cos| of the angle between the thumb's phalanges and the tube axis.
fn thumb_alignment(ctx: &Ctx<'_>, t: &[f64; N_ANGLES]) -> f64 {
    let s = ctx.world_segments(THUMB, t);
    let f = along(ctx.region, 0.5);
    dot(normalize(sub(s[2][1], s[1][0])), f.tangent).abs()
}

fn thumb_parallel(ctx: &Ctx<'_>, angles: &[[f64; N_ANGLES]; N_DIGITS], s: SearchSettings) -> bool {
    thumb_alignment(ctx, &angles[THUMB]) >= s.side_thumb_max_angle.cos()
}
