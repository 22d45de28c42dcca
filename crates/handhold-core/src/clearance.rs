//! Arms clear of the body: the elbow swivel that keeps a solved arm out of the torso, the
//! head, the thighs and the other arm.
//!
//! The arm IK ([`crate::ik`]) places the hand exactly and leaves one degree of freedom,
//! the elbow's swivel `phi` about the shoulder-wrist axis. Where the chosen swivel sinks
//! the arm's capsules (upper arm, forearm) into the body's by more than
//! [`ClearanceParams::sunk_m`], [`clear_arm`] looks for another swivel:
//!
//! 1. The overlap `depth(phi)` depends on the swivel only (the wrist is fixed and the hand
//!    carries no capsule), so it is sampled once on a ring of [`ClearanceParams::samples`]
//!    swivels starting at the arm's own, for every hand orientation tried.
//! 2. The hand orientations ([`ClearanceRequest::hands`], least off the goal first) only
//!    change which swivels the joint limits allow. For each in turn, the sample nearest
//!    the arm's own swivel (alternately on either side) that is clear to
//!    [`ClearanceParams::clear_to_m`] and allowed — shoulder within its limits, wrist within
//!    its limits or no further off the goal than the arm's own solution — wins, and the
//!    step to it is bisected so that the arm swings no further than it must: the pick is
//!    the boundary of the clear, allowed swivels nearest the old one (continuous from frame
//!    to frame as the goal moves). `clear_to_m` below `sunk_m` keeps the next frame's arm
//!    from sinking again at once.
//! 3. When no sample clears the body, the arm descends: the least deep allowed sample
//!    (with any of the hands) within [`ClearanceParams::descent_window_rad`] of its own
//!    swivel is found; the arm keeps its own unless that one is shallower by more than
//!    [`ClearanceParams::tolerance_m`], and then takes the allowed sample within the
//!    tolerance of it nearest its own. Frame after frame a sunk arm so moves towards its
//!    least deep swivel without jumping across the circle.
//!
//! The work per arm is bounded: `samples` overlap evaluations and shoulder solutions, at
//! most `samples x hands` wrist checks and `bisection_steps` of both, whatever the pose
//! (the earlier search solved the full IK for 35 swivel hints x 13 hands, each up to 115
//! swivels, and compared whole bodies in Python: ~13 ms per sunk arm against ~30 us).

use std::cell::Cell;

use rayon::prelude::*;

use crate::capsule::segment_distance;
use crate::geom::{add, dist, dot, norm, normalize, scale, sub, V3};
use crate::ik::{
    candidate, clamp_wrist, finish, mirror_m, mul, prepare, rotation_angle, transpose,
    upper_arm_direction, upper_at, with_hand, wrist_miss_bound, ArmLimits, ArmParams, ArmRequest,
    ArmSolution, Candidate, Geometry, IkError, Prepared, Upper, M3,
};

/// Which of the arm's two capsules a body capsule is tested against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArmBone {
    Upper,
    Lower,
}

/// A capsule: the points within `radius_m` of the segment `[a, b]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    pub a: V3,
    pub b: V3,
    pub radius_m: f64,
}

/// The arm's own capsules, each from its joint along its bone (the upper arm from the
/// shoulder, the forearm from the elbow).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmCapsules {
    pub upper_length_m: f64,
    pub upper_radius_m: f64,
    pub lower_length_m: f64,
    pub lower_radius_m: f64,
}

/// One arm to keep clear, in its side's shoulder frame (as [`ArmRequest`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ClearanceRequest {
    /// The arm as solved this frame: `swivel_hint` is the swivel the solver chose.
    pub arm: ArmRequest,
    /// Hand rotations the search may give the hand, least off the goal first; empty means
    /// the goal `arm.hand` only.
    pub hands: Vec<M3>,
    pub capsules: ArmCapsules,
    /// The body capsules the arm must stay out of, and which of its bones each is for.
    pub against: Vec<(ArmBone, Capsule)>,
    /// How far (rad) a pick's wrist may miss its hand rotation: the arm's own solution's
    /// miss (0 unless its wrist is at a limit).
    pub max_orientation_error: f64,
    /// The side's shoulder frame in the world (rotation, origin), for `boxes`.
    pub to_world: (M3, V3),
    /// Solid axis-aligned boxes of the scene (world corners low, high: a table) the arm's
    /// capsules must stay out of as well.
    pub boxes: Vec<(V3, V3)>,
}

/// The search's settings with their defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct ClearanceParams {
    /// An arm deeper than this (m) in the body looks for another swivel.
    pub sunk_m: f64,
    /// The overlap (m) a new swivel must be within.
    pub clear_to_m: f64,
    /// When nothing clears the body: overlaps (m) this close to the least count as equal
    /// (the nearest swivel among them is kept).
    pub tolerance_m: f64,
    /// Swivels sampled on the circle (5 degrees apart).
    pub samples: usize,
    /// Bisection steps from the first clear sample back towards the arm's own swivel
    /// (5 degrees / 2^16: 1.3e-6 rad).
    pub bisection_steps: usize,
    /// When nothing clears the body: how far (rad) from its own swivel the arm may swing
    /// in one frame towards a shallower one (30 degrees).
    pub descent_window_rad: f64,
}

impl Default for ClearanceParams {
    fn default() -> Self {
        ClearanceParams {
            sunk_m: 0.005,
            clear_to_m: 0.004,
            tolerance_m: 0.001,
            samples: 72,
            bisection_steps: 16,
            descent_window_rad: 30f64.to_radians(),
        }
    }
}

/// The outcome for one arm.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearance {
    /// The arm's overlap with the body at its own swivel (m, 0 when clear).
    pub depth_before_m: f64,
    /// The overlap after the search (m).
    pub depth_m: f64,
    /// The new solution; None when the arm keeps its own (clear enough, or nothing clears
    /// it better).
    pub solution: Option<ArmSolution>,
}

/// The arm and the body in the canonical frame (a right arm's mirrored).
struct Scene<'a> {
    p: Prepared,
    upper_m: f64,
    caps: &'a ArmCapsules,
    /// (bone, a, b, radius sum, centre, bounding radius of the body capsule + radius sum)
    against: Vec<(ArmBone, V3, V3, f64, V3, f64)>,
    /// The canonical frame in the world (a right arm's mirrored) and the boxes.
    to_world: (M3, V3),
    boxes: &'a [(V3, V3)],
}

impl<'a> Scene<'a> {
    fn new(req: &'a ClearanceRequest, p: Prepared) -> Self {
        let right = p.right;
        let m = |v: V3| if p.right { [-v[0], v[1], v[2]] } else { v };
        let against = req
            .against
            .iter()
            .map(|&(bone, c)| {
                let (a, b) = (m(c.a), m(c.b));
                let own = match bone {
                    ArmBone::Upper => req.capsules.upper_radius_m,
                    ArmBone::Lower => req.capsules.lower_radius_m,
                };
                let r = c.radius_m + own;
                let centre = scale(add(a, b), 0.5);
                (bone, a, b, r, centre, 0.5 * dist(a, b) + r)
            })
            .collect();
        Scene {
            p,
            upper_m: req.arm.upper_m,
            caps: &req.capsules,
            against,
            to_world: if right {
                let (r, o) = req.to_world;
                (r.map(|row| [-row[0], row[1], row[2]]), o)
            } else {
                req.to_world
            },
            boxes: &req.boxes,
        }
    }

    /// The deepest overlap (m, 0 when clear) of the arm at swivel `phi` with the body.
    fn depth(&self, phi: f64) -> f64 {
        let d1 = upper_arm_direction(&self.p.g, phi);
        let elbow = scale(d1, self.upper_m);
        let fore = normalize(sub(self.p.w, elbow));
        let bones = [
            ([0.0; 3], scale(d1, self.caps.upper_length_m)),
            (elbow, add(elbow, scale(fore, self.caps.lower_length_m))),
        ];
        let centres = bones.map(|(a, b)| (scale(add(a, b), 0.5), 0.5 * dist(a, b)));
        let mut deepest = 0.0f64;
        for &(bone, a, b, r, centre, bound) in &self.against {
            let k = match bone {
                ArmBone::Upper => 0,
                ArmBone::Lower => 1,
            };
            let (c, half) = centres[k];
            // Bounding spheres apart: no overlap (most pairs, most swivels).
            let gap = dist(c, centre) - half - bound;
            if gap >= -deepest {
                continue;
            }
            let (p0, p1) = bones[k];
            let depth = r - segment_distance(p0, p1, a, b).distance;
            deepest = deepest.max(depth);
        }
        if !self.boxes.is_empty() {
            let (rot, o) = &self.to_world;
            let world = |p: V3| add([dot(rot[0], p), dot(rot[1], p), dot(rot[2], p)], *o);
            let radii = [self.caps.upper_radius_m, self.caps.lower_radius_m];
            for (k, &(p0, p1)) in bones.iter().enumerate() {
                let (a, b) = (world(p0), world(p1));
                for &(lo, hi) in self.boxes {
                    deepest = deepest.max(radii[k] - segment_box_distance(a, b, lo, hi));
                }
            }
        }
        deepest
    }
}

/// Signed distance of `p` to the box `lo`-`hi` (negative inside).
fn box_signed_distance(p: V3, lo: V3, hi: V3) -> f64 {
    let q: V3 =
        std::array::from_fn(|i| (p[i] - 0.5 * (lo[i] + hi[i])).abs() - 0.5 * (hi[i] - lo[i]));
    let outside = norm(q.map(|x| x.max(0.0)));
    outside + q[0].max(q[1]).max(q[2]).min(0.0)
}

/// The least signed distance from segment `a`-`b` to the box `lo`-`hi`: the box's signed
/// distance is convex, so along the segment it has one minimum, found by golden-section
/// search (34 steps, as `handhold.human.capsules.box_penetration`), or at an end.
fn segment_box_distance(a: V3, b: V3, lo: V3, hi: V3) -> f64 {
    let d = sub(b, a);
    let f = |u: f64| box_signed_distance(add(a, scale(d, u)), lo, hi);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x0, mut x1) = (0.0, 1.0);
    let (mut c, mut e) = (x1 - g * (x1 - x0), x0 + g * (x1 - x0));
    let (mut fc, mut fe) = (f(c), f(e));
    for _ in 0..34 {
        if fc < fe {
            x1 = e;
            (e, fe) = (c, fc);
            c = x1 - g * (x1 - x0);
            fc = f(c);
        } else {
            x0 = c;
            (c, fc) = (e, fe);
            e = x0 + g * (x1 - x0);
            fe = f(e);
        }
    }
    fc.min(fe).min(f(0.0)).min(f(1.0))
}

/// The arm's overlap with the body at its own swivel (`req.arm.swivel_hint`, else the
/// preferred one), in metres.
///
/// # Errors
/// As [`crate::ik::solve_arm`], for a wrist out of reach or non-finite input.
pub fn arm_depth(
    req: &ClearanceRequest,
    limits: &ArmLimits,
    arm: &ArmParams,
) -> Result<f64, IkError> {
    let p = prepare(&req.arm, limits, arm)?;
    let scene = Scene::new(req, p);
    Ok(scene.depth(req.arm.swivel_hint.unwrap_or(arm.preferred_swivel)))
}

/// Keep one arm clear of the body (module docs).
///
/// # Errors
/// As [`crate::ik::solve_arm`], for a wrist out of reach or non-finite input.
pub fn clear_arm(
    req: &ClearanceRequest,
    limits: &ArmLimits,
    arm: &ArmParams,
    params: &ClearanceParams,
) -> Result<Clearance, IkError> {
    if req.hands.iter().flatten().flatten().any(|x| !x.is_finite())
        || !req.max_orientation_error.is_finite()
    {
        return Err(IkError::NotFinite);
    }
    let p = prepare(&req.arm, limits, arm)?;
    let right = p.right;
    let scene = Scene::new(req, p);
    let own = req.arm.swivel_hint.unwrap_or(arm.preferred_swivel);
    let before = scene.depth(own);
    let keep = Clearance {
        depth_before_m: before,
        depth_m: before,
        solution: None,
    };
    if before <= params.sunk_m {
        return Ok(keep);
    }
    let base = scene.p.g;
    let given = if req.hands.is_empty() {
        std::slice::from_ref(&req.arm.hand)
    } else {
        &req.hands[..]
    };
    let hands: Vec<M3> = given
        .iter()
        .map(|h| if right { mirror_m(h) } else { *h })
        .collect();
    let max_error = req.max_orientation_error + 1e-9;
    let k = params.samples.max(8);
    let step = std::f64::consts::TAU / k as f64;
    // The ring: the own swivel, then alternately one step further on either side.
    let offsets: Vec<f64> = (0..k)
        .map(|i| {
            let ring = i.div_ceil(2) as f64;
            if i % 2 == 1 {
                ring
            } else {
                -ring
            }
        })
        .collect();
    let phis: Vec<f64> = offsets.iter().map(|o| own + o * step).collect();
    let depths: Vec<f64> = phis.iter().map(|&phi| scene.depth(phi)).collect();
    // The shoulder does not depend on the hand: once per sample.
    let uppers: Vec<Upper> = phis
        .iter()
        .map(|&phi| upper_at(&base, limits, phi))
        .collect();
    // A wrist beyond its limits is clamped, and misses its hand rotation: allowed only
    // when the arm's own solution missed as much (with an exact one, no clamping).
    let clamp_allowed = req.max_orientation_error > 0.0;
    // Wrists proved further than this from every allowed rotation miss (the bound's
    // rounding is far below the margin, so the pick is the exact checks').
    let miss = if clamp_allowed { max_error } else { 0.0 } + 1e-6;
    let wrist_ok = |c: &Candidate| {
        c.wrist_excess == 0.0
            || (clamp_allowed
                && wrist_miss_bound(c, limits) <= miss
                && clamp_wrist(c, limits).4 <= max_error)
    };
    // Hand `j`'s wrist is `turn[j]` from the first hand's at every swivel (the forearm is
    // the same), so it misses wherever the first one's is further than that plus `miss`
    // from every allowed rotation: one bound per sample for all the hands.
    let turn: Vec<f64> = hands
        .iter()
        .map(|h| rotation_angle(&mul(&transpose(&hands[0]), h)))
        .collect();
    let first_miss: Vec<Cell<f64>> = (0..k).map(|_| Cell::new(f64::NAN)).collect();
    let allowed_with = |i: usize, j: usize| {
        if uppers[i].shoulder_excess >= 1e-9 {
            return false;
        }
        if j > 0 {
            let mut m = first_miss[i].get();
            if m.is_nan() {
                m = wrist_miss_bound(&with_hand(&uppers[i], &hands[0], limits), limits);
                first_miss[i].set(m);
            }
            if m - turn[j] > miss {
                return false;
            }
        }
        wrist_ok(&with_hand(&uppers[i], &hands[j], limits))
    };
    let allowed_at = |g: &Geometry, phi: f64| {
        let c = candidate(g, limits, phi);
        c.shoulder_excess < 1e-9 && wrist_ok(&c)
    };
    let solved = |hand: &M3, phi: f64| {
        Ok(Clearance {
            depth_before_m: before,
            depth_m: scene.depth(phi),
            solution: Some(finish(&base.with_hand(*hand), limits, phi, right)),
        })
    };
    for (j, hand) in hands.iter().enumerate() {
        let first = (1..k).find(|&i| depths[i] <= params.clear_to_m && allowed_with(i, j));
        if let Some(i) = first {
            // Every sample nearer the own swivel failed for this hand: the boundary lies
            // between this one and its neighbour on the way back.
            let g = base.with_hand(*hand);
            let (mut good, mut bad) = (phis[i], phis[i] - offsets[i].signum() * step);
            for _ in 0..params.bisection_steps {
                let mid = 0.5 * (good + bad);
                if scene.depth(mid) <= params.clear_to_m && allowed_at(&g, mid) {
                    good = mid;
                } else {
                    bad = mid;
                }
            }
            return solved(hand, good);
        }
    }
    // Nothing clears the body: the least deep allowed sample near the own swivel (in order
    // of depth, so that only the deeper ones are checked against every hand rotation); the
    // arm moves only if that is shallower than its own by more than the tolerance, to the
    // nearest allowed sample within the tolerance of it.
    // The clear samples were tried with every hand above and none was allowed.
    let near = ((params.descent_window_rad / step).floor() as usize * 2 + 1).min(k);
    let mut first_hand: Vec<Option<Option<usize>>> = vec![None; near];
    let mut hand_for = |i: usize| {
        *first_hand[i].get_or_insert_with(|| {
            if depths[i] <= params.clear_to_m {
                return None;
            }
            (0..hands.len()).find(|&j| allowed_with(i, j))
        })
    };
    let shallower = |i: &usize| depths[*i] < before - params.tolerance_m;
    let mut by_depth: Vec<usize> = (1..near).filter(shallower).collect();
    by_depth.sort_by(|&a, &b| depths[a].total_cmp(&depths[b]).then(a.cmp(&b)));
    let Some(least) = by_depth
        .iter()
        .find(|&&i| hand_for(i).is_some())
        .map(|&i| depths[i])
    else {
        return Ok(keep);
    };
    for i in (1..near).filter(shallower) {
        if depths[i] <= least + params.tolerance_m {
            if let Some(h) = hand_for(i) {
                return solved(&hands[h], phis[i]);
            }
        }
    }
    Ok(keep)
}

/// [`arm_depth`] of many arms (threads once there are enough), in request order.
pub fn arm_depths(
    reqs: &[ClearanceRequest],
    limits: &ArmLimits,
    arm: &ArmParams,
) -> Vec<Result<f64, IkError>> {
    reqs.par_iter()
        .with_min_len(64)
        .map(|r| arm_depth(r, limits, arm))
        .collect()
}

/// [`clear_arm`] of many arms, each on its own thread where there are several, in
/// request order.
pub fn clear_arms(
    reqs: &[ClearanceRequest],
    limits: &ArmLimits,
    arm: &ArmParams,
    params: &ClearanceParams,
) -> Vec<Result<Clearance, IkError>> {
    reqs.par_iter()
        .with_min_len(2)
        .map(|r| clear_arm(r, limits, arm, params))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::tests::limits;
    use crate::ik::{arm_fk, mul, rot_x, rot_y, rot_z, rotation_angle, solve_arm, transpose, wrap};

    fn run(r: &ClearanceRequest) -> Clearance {
        let (arm, params) = (ArmParams::default(), ClearanceParams::default());
        clear_arm(r, &limits(), &arm, &params).unwrap()
    }

    const CAPS: ArmCapsules = ArmCapsules {
        upper_length_m: 0.30,
        upper_radius_m: 0.045,
        lower_length_m: 0.24,
        lower_radius_m: 0.035,
    };

    /// A reach made by forward kinematics of feasible joint angles (upper arm forward and
    /// down, elbow bent, wrist turned a little), solved at the preferred swivel.
    fn request(right: bool, block: Capsule) -> ClearanceRequest {
        let shoulder = mul(&rot_y(-0.9), &rot_z(-0.4));
        let fore = mul(&shoulder, &rot_y(-0.8));
        let x = |m: &M3| [m[0][0], m[1][0], m[2][0]];
        let wrist = add(scale(x(&shoulder), 0.33), scale(x(&fore), 0.26));
        let hand = mul(&fore, &mul(&rot_x(0.3), &rot_z(-0.2)));
        let (wrist, hand) = if right {
            ([-wrist[0], wrist[1], wrist[2]], mirror_m(&hand))
        } else {
            (wrist, hand)
        };
        let arm = ArmRequest {
            upper_m: 0.33,
            lower_m: 0.26,
            right,
            wrist,
            hand,
            swivel_hint: None,
        };
        let solved = solve_arm(&arm, &limits(), &ArmParams::default()).unwrap();
        ClearanceRequest {
            arm: ArmRequest {
                swivel_hint: Some(solved.swivel),
                ..arm
            },
            hands: vec![hand, mul(&hand, &rot_x(0.05))],
            capsules: CAPS,
            against: vec![(ArmBone::Lower, block), (ArmBone::Upper, block)],
            max_orientation_error: solved.orientation_error,
            to_world: (rot_x(0.0), [0.0; 3]),
            boxes: Vec::new(),
        }
    }

    /// The depth by brute force from the solution's forward kinematics.
    fn depth_of(req: &ClearanceRequest, sol: &ArmSolution) -> f64 {
        let (e, w, _) = arm_fk(sol, req.arm.upper_m, req.arm.lower_m, req.arm.right);
        let upper = [[0.0; 3], scale(normalize(e), CAPS.upper_length_m)];
        let lower = [e, add(e, scale(normalize(sub(w, e)), CAPS.lower_length_m))];
        req.against
            .iter()
            .map(|(bone, c)| {
                let ([p0, p1], r) = match bone {
                    ArmBone::Upper => (upper, CAPS.upper_radius_m),
                    ArmBone::Lower => (lower, CAPS.lower_radius_m),
                };
                r + c.radius_m - segment_distance(p0, p1, c.a, c.b).distance
            })
            .fold(0.0, f64::max)
    }

    fn block_at_forearm(right: bool) -> Capsule {
        let r = request(
            right,
            Capsule {
                a: [9.0; 3],
                b: [9.0; 3],
                radius_m: 0.0,
            },
        );
        let sol = solve_arm(&r.arm, &limits(), &ArmParams::default()).unwrap();
        let (e, w, _) = arm_fk(&sol, 0.33, 0.26, right);
        // A 2 cm capsule across the middle of the forearm.
        let mid = scale(add(e, w), 0.5);
        let across = normalize(crate::geom::cross(sub(w, e), [0.0, 1.0, 0.0]));
        Capsule {
            a: sub(mid, scale(across, 0.01)),
            b: add(mid, scale(across, 0.01)),
            radius_m: 0.02,
        }
    }

    #[test]
    fn depth_matches_the_forward_kinematics() {
        for right in [false, true] {
            let r = request(right, block_at_forearm(right));
            for phi in [-1.0, 0.0, 0.4, 1.3, 2.5] {
                let arm = ArmRequest {
                    swivel_hint: Some(phi),
                    ..r.arm.clone()
                };
                let sol = solve_arm(&arm, &limits(), &ArmParams::default()).unwrap();
                let q = ClearanceRequest {
                    arm: ArmRequest {
                        swivel_hint: Some(sol.swivel),
                        ..arm
                    },
                    ..r.clone()
                };
                let got = arm_depth(&q, &limits(), &ArmParams::default()).unwrap();
                assert!((got - depth_of(&q, &sol)).abs() < 1e-12, "{right} {phi}");
            }
        }
    }

    #[test]
    fn a_sunk_arm_swings_to_the_nearest_clear_swivel() {
        let lim = limits();
        for right in [false, true] {
            let r = request(right, block_at_forearm(right));
            let out = run(&r);
            assert!(out.depth_before_m > 0.04, "{out:?}");
            let sol = out.solution.clone().expect("a clear swivel exists");
            assert!(
                out.depth_m <= 0.004 + 1e-12 && out.depth_m > 0.0039,
                "{out:?}"
            );
            assert!((depth_of(&r, &sol) - out.depth_m).abs() < 1e-12);
            // The hand is still on its point, the limits hold.
            let (_, w, h) = arm_fk(&sol, 0.33, 0.26, right);
            assert!(dist(w, r.arm.wrist) < 1e-9);
            let err = rotation_angle(&mul(&transpose(&h), &r.arm.hand));
            assert!(err < 1e-6 && sol.limit_excess == 0.0);
            // Nothing clear and allowed lies nearer the own swivel (dense scan).
            let own = r.arm.swivel_hint.unwrap();
            let gap = wrap(sol.swivel - own).abs();
            let g = prepare(&r.arm, &lim, &ArmParams::default()).unwrap();
            let scene = Scene::new(&r, g);
            for j in 1..2000 {
                let d = gap * j as f64 / 2000.0 - 1e-6;
                for phi in [own + d, own - d] {
                    let clear = scene.depth(phi) <= 0.004;
                    let c = candidate(&scene.p.g, &lim, phi);
                    let ok = c.shoulder_excess < 1e-9 && c.wrist_excess == 0.0;
                    assert!(!(clear && ok), "{phi}");
                }
            }
        }
    }

    #[test]
    fn a_clear_arm_is_kept() {
        let far = Capsule {
            a: [0.0, 0.0, -1.0],
            b: [0.1, 0.0, -1.0],
            radius_m: 0.1,
        };
        let r = request(false, far);
        let out = run(&r);
        assert_eq!((out.depth_before_m, out.solution), (0.0, None));
    }

    #[test]
    fn nothing_clear_descends_within_the_window() {
        // A fat body capsule along the elbow circle's axis: no swivel clears it, some are
        // shallower than others.
        let r = request(
            false,
            Capsule {
                a: [0.0, -0.1, 0.1],
                b: [0.1, -0.3, 0.4],
                radius_m: 0.12,
            },
        );
        let out = run(&r);
        let own = r.arm.swivel_hint.unwrap();
        assert!(out.depth_before_m > 0.05, "{out:?}");
        let sol = out.solution.clone().expect("a shallower swivel nearby");
        assert!(
            out.depth_m > 0.004 && out.depth_m < out.depth_before_m - 0.001,
            "{out:?}"
        );
        assert!(wrap(sol.swivel - own).abs() <= 30f64.to_radians() + 1e-9);
        // Within the window nothing allowed is shallower by more than the tolerance.
        let p = prepare(&r.arm, &limits(), &ArmParams::default()).unwrap();
        let scene = Scene::new(&r, p);
        for j in -300..=300 {
            let phi = own + 30f64.to_radians() * f64::from(j) / 300.0;
            let c = candidate(&scene.p.g, &limits(), phi);
            if c.shoulder_excess < 1e-9 && c.wrist_excess == 0.0 {
                assert!(scene.depth(phi) > out.depth_m - 0.001 - 0.003, "{phi}");
            }
        }
    }

    #[test]
    fn segment_box_distance_known_answers() {
        let (lo, hi) = ([0.0; 3], [1.0; 3]);
        // Through the middle: half a side deep; above it: a metre off; corner to corner.
        let through = segment_box_distance([0.5, 0.5, -1.0], [0.5, 0.5, 2.0], lo, hi);
        assert!((through + 0.5).abs() < 3e-7, "{through}"); // 1e-7 of the segment
        let above = segment_box_distance([-1.0, 2.0, 0.5], [2.0, 2.0, 0.5], lo, hi);
        assert!((above - 1.0).abs() < 1e-12, "{above}");
        let off = segment_box_distance([2.0, 2.0, 2.0], [3.0, 3.0, 3.0], lo, hi);
        assert!((off - 3f64.sqrt()).abs() < 1e-12, "{off}");
    }

    #[test]
    fn bad_input_is_refused() {
        let mut r = request(false, block_at_forearm(false));
        r.hands[1][0][0] = f64::NAN;
        let got = clear_arm(
            &r,
            &limits(),
            &ArmParams::default(),
            &ClearanceParams::default(),
        );
        assert_eq!(got, Err(IkError::NotFinite));
    }
}
