//! The grasp search (Abacı et al., §6), made to produce grasps a person would make.
//!
//! For each wrist pose drawn from the designer's ranges (position along the region, roll
//! and tilt of the hand, finger spread, and the *depth*: where the tube sits in the hand,
//! from deep in the palm — a power grasp — to across the proximal phalanges — a hook
//! grasp), the search places the hand at the tube and closes the digits:
//!
//! - **Fingers wrap** as in Buchholz & Armstrong's cylinder-wrap model: the MCP flexes
//!   until the proximal phalanx rests on something, then the PIP (with the DIP coupled to
//!   it) until the middle or distal phalanx does. A phalanx stops on the *region*, on the
//!   rest of the object (an obstacle, not a contact that makes a grasp), on the palm, or
//!   at its joint limit. While one joint closes, the phalanges beyond it are not tested
//!   (their own joint places them next), so a straight fingertip touching the tube no
//!   longer stops the whole finger.
//! - **The thumb** closes after the fingers, against the region, the object and the posed
//!   fingers: CMC flexion (then abduction) until the thumb's base rests, then MCP and IP;
//!   when that thumb does not reach round the tube's far side, again from the fully
//!   abducted (then adducted) thumb. A side thumb lies along the tube instead. A hook's
//!   thumb is free: it is left open while wrist poses are searched (no rule of a hook
//!   needs it), and on the returned grasp it rests over the handle's top, or curls.
//! - **Where the tube sits**: a power grasp lays it on the palm along the MCP line; a
//!   thin one (below 2 cm radius) lies off the palm in the curled fingers (the *small
//!   diameter* wrap). Where the object's surface is the region's own (a handle's mesh
//!   round its capsules), a phalanx settles onto the region instead of stopping on the
//!   mesh just above it.
//! - **Fingers that fit** (`auto_fingers`): the selected fingers whose finger plane meets
//!   the region take part; the others curl freely (all joints together, as far as they
//!   go without entering anything) and do not fail the grasp.
//!
//! A posture is a grasp when, for its grasp type, enough fingers *wind* round the tube
//! (winding angle close to what their length allows), the thumb opposes (power), every
//! required digit touches the region, the contacts surround the tube (or two fingers
//! each wind more than a half-turn round it), nothing is inside
//! and the joint limits hold. Several wrist poses are tried in dichotomy order; the
//! accepted ones are scored for realism ([`RealismScore`]) and the best is returned, or,
//! with a non-zero seed, one of the good ones (so repeated grasps differ). The search
//! goes on (up to `patience` samples) while no accepted pose has two fingers round the
//! tube, and a seeded order that finds none spends the rest of `max_postures` on the
//! centre-first order.
//!
//! Wrist poses come in a dichotomy order: centre first, then the halves, the quarters …,
//! each dimension on its own odd stride through the same dyadic sequence so the
//! dimensions do not move in lockstep; a non-zero seed shifts and re-strides the sequence.

use std::f64::consts::PI;

use rayon::prelude::*;
use thiserror::Error;

use crate::capsule::{classify, segment_distance, Touch};
use crate::geom::{add, cross, dist, dot, norm, normalize, scale, sub, V3};
use crate::hand::{apply_rot, Hand, Pose, N_ANGLES, N_DIGITS, THUMB};
use crate::sdf::Sdf;

/// One capsule of the grasp region, in object space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionCapsule {
    pub a: V3,
    pub b: V3,
    pub radius_m: f64,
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
    fn is_valid(&self) -> bool {
        self.lo.is_finite() && self.hi.is_finite() && self.lo <= self.hi
    }
}

/// What the search refuses before it starts.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GraspError {
    #[error("grasp parameter {name}: {why}")]
    Param { name: &'static str, why: String },
    #[error("unknown {what} {value:?}: expected one of {expected}")]
    UnknownName {
        what: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error("grasp region capsule {index}: {why}")]
    Region { index: usize, why: String },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThumbMode {
    /// The thumb wraps the tube opposite the fingers.
    Closed,
    /// The thumb lies along the tube, touching its side.
    Side,
}

impl ThumbMode {
    pub fn as_str(self) -> &'static str {
        match self {
            ThumbMode::Closed => "closed",
            ThumbMode::Side => "side",
        }
    }
}

impl std::str::FromStr for ThumbMode {
    type Err = GraspError;
    fn from_str(s: &str) -> Result<Self, GraspError> {
        match s {
            "closed" => Ok(ThumbMode::Closed),
            "side" => Ok(ThumbMode::Side),
            _ => Err(GraspError::UnknownName {
                what: "thumb mode",
                value: s.into(),
                expected: "closed, side",
            }),
        }
    }
}

/// Grasp types after Feix et al., *The GRASP Taxonomy of Human Grasp Types* (2016).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspType {
    /// Power or hook, whichever the tube's radius and the room around it allow and
    /// scores better; a pinch for a part thinner than `pinch_max_radius`.
    Auto,
    /// Medium wrap: the tube in the palm, the fingers round it, the thumb opposing.
    Power,
    /// Hook: the tube across the proximal phalanges, fingers round it, thumb free
    /// (mug and bag handles).
    Hook,
    /// Palmar pinch: the pads of thumb and index on a thin part, the other fingers curled.
    Pinch,
}

impl GraspType {
    pub fn as_str(self) -> &'static str {
        match self {
            GraspType::Auto => "auto",
            GraspType::Power => "power",
            GraspType::Hook => "hook",
            GraspType::Pinch => "pinch",
        }
    }
}

impl std::str::FromStr for GraspType {
    type Err = GraspError;
    fn from_str(s: &str) -> Result<Self, GraspError> {
        match s {
            "auto" => Ok(GraspType::Auto),
            "power" => Ok(GraspType::Power),
            "hook" => Ok(GraspType::Hook),
            "pinch" => Ok(GraspType::Pinch),
            _ => Err(GraspError::UnknownName {
                what: "grasp type",
                value: s.into(),
                expected: "auto, power, hook, pinch",
            }),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct GraspParams {
    /// Where the hand meets the region: 0 at its first section, 1 at its last.
    pub position: Range,
    /// Rotation of the hand around the tube axis (rad); 0 turns the palm to `toward`
    /// (see there), else puts the back of the hand towards world +Y (+Z for a vertical
    /// tube).
    pub roll_rad: Range,
    /// Tilt of the hand's flexion axis away from the tube axis (rad).
    pub tilt_rad: Range,
    /// Angle between neighbouring fingers (rad); the middle finger is the reference.
    pub spread_rad: Range,
    /// Where the tube sits in the hand: 0 deep in the palm (power), 1 across the
    /// proximal phalanges (hook). `None`: the grasp type's own range.
    pub depth: Option<Range>,
    /// How far a segment may sink into the tube (m).
    pub tolerance_m: f64,
    pub thumb: ThumbMode,
    pub grasp_type: GraspType,
    /// Selected digits: thumb, index, middle, ring, little.
    pub digits: [bool; N_DIGITS],
    /// `true`: of the selected fingers, those whose finger plane meets the region take
    /// part and the others curl freely. `false`: every selected digit must touch.
    pub auto_fingers: bool,
    pub max_postures: usize,
    pub seed: u64,
    /// Roll 0 turns the palm along this direction projected off the tube axis (the
    /// object's centre seen from the region, so the fingers curl round a handle into its
    /// opening), and the search tries rolls near 0 first; zero: no object direction
    /// (see `roll`).
    pub toward: V3,
}

impl Default for GraspParams {
    fn default() -> Self {
        GraspParams {
            position: Range { lo: 0.3, hi: 0.7 },
            roll_rad: Range { lo: -PI, hi: PI },
            tilt_rad: Range::fixed(0.0),
            spread_rad: Range::fixed(5f64.to_radians()),
            depth: None,
            tolerance_m: 0.002,
            thumb: ThumbMode::Closed,
            grasp_type: GraspType::Auto,
            digits: [true; N_DIGITS],
            auto_fingers: true,
            max_postures: 64,
            seed: 0,
            toward: [0.0; 3],
        }
    }
}

/// The most wrist poses one search may try: beyond it a search on an impossible region
/// would run for seconds.
pub const MAX_POSTURES_LIMIT: usize = 100_000;

impl GraspParams {
    /// Refuse what the search cannot use: NaN or reversed ranges, a wrist position outside
    /// [0, 1], a non-positive or absurd tolerance, no digit, too many postures.
    pub fn validate(&self) -> Result<(), GraspError> {
        let bad = |name: &'static str, why: String| Err(GraspError::Param { name, why });
        let ranges = [
            ("position", self.position),
            ("roll_rad", self.roll_rad),
            ("tilt_rad", self.tilt_rad),
            ("spread_rad", self.spread_rad),
        ];
        for (name, r) in ranges {
            if !r.is_valid() {
                return bad(
                    name,
                    format!("needs finite lo <= hi, got ({}, {})", r.lo, r.hi),
                );
            }
        }
        if self.position.lo < 0.0 || self.position.hi > 1.0 {
            return bad("position", "must lie in [0, 1]".into());
        }
        if let Some(d) = self.depth {
            if !d.is_valid() || d.lo < 0.0 || d.hi > 1.0 {
                return bad(
                    "depth",
                    format!("must be a range within [0, 1], got ({}, {})", d.lo, d.hi),
                );
            }
        }
        if !(self.tolerance_m.is_finite() && self.tolerance_m > 0.0 && self.tolerance_m <= 0.05) {
            return bad(
                "tolerance_m",
                format!("must be in (0, 0.05] m, got {}", self.tolerance_m),
            );
        }
        if !self.digits.iter().any(|&d| d) {
            return bad("digits", "at least one digit must take part".into());
        }
        if self.max_postures == 0 || self.max_postures > MAX_POSTURES_LIMIT {
            return bad(
                "max_postures",
                format!(
                    "must be in 1..={MAX_POSTURES_LIMIT}, got {}",
                    self.max_postures
                ),
            );
        }
        if !self.toward.iter().all(|x| x.is_finite()) {
            return bad("toward", "must be finite".into());
        }
        Ok(())
    }
}

/// Weights of the realism score's terms (they sum to 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreWeights {
    pub winding: f64,
    pub contacts: f64,
    pub thumb: f64,
    pub joints: f64,
    pub wrist: f64,
}

/// The search's own fixed settings, each with its reason.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchSettings {
    /// Coarse steps of a joint sweep before bisection. Reason: the first contact along a
    /// sweep is wanted; 12 steps of a 90–110° range are 8–9° each, so a phalanx end moves
    /// at most about 8 mm a step, half the 2 (R + r) ≥ 16 mm it takes to cross a tube: no
    /// tube is stepped over. (8 steps are 40 % faster but miss pinch thumbs and some
    /// handle openings.)
    pub sweep_steps: usize,
    /// Bisection halvings after the coarse step. Reason: 2⁻¹⁶ of a 9° step is 2e-6 rad,
    /// far below any touch band; bisection stops as soon as the band is reached.
    pub bisections: usize,
    /// Contacts with the region must surround the tube over at least this angle (rad)
    /// around its axis. Reason: below a half-turn the hand only rests on the tube.
    pub min_wrap_rad: f64,
    /// A side thumb must be within this angle (rad) of parallel to the tube axis.
    pub side_thumb_max_angle_rad: f64,
    /// Power grasp: the tube lies on the palm along the line of the MCP joints (obliquely
    /// across the palm, as a bar held in a medium wrap lies along the distal palmar
    /// crease), proximal of it so that each MCP joint centre sits this angle round the
    /// tube's axis from the palm normal. Reason: a scan of tube positions touching the
    /// palm for the cylinder-wrap closing of each finger of the p50-male hand (in its
    /// finger plane) put the largest winding at 29–41° for bars of 8–25 mm, and a scan of
    /// this angle over 15–60° in the search itself gave every preset hand its most winding
    /// at 40° (`bench/README.md`, grasp figures). The previous square placement at 0.85 of
    /// the mean MCP distance put the little finger's MCP nearly over the tube (7–20°).
    pub power_mcp_angle_rad: f64,
    /// Hook grasp: the longest proximal phalanx's PIP lies this many middle-phalanx radii
    /// past the tube's surface. Reason: a mug or bag handle hangs in the crook of the
    /// fingers, by the PIP joints, so the middle and distal phalanges curl round behind
    /// it (through a handle's opening) instead of reaching past it into the body.
    pub hook_pip_clearance: f64,
    /// Pinch: the tube lies under the index distal pad at this fraction of its length.
    pub pinch_grip_fraction: f64,
    /// `Auto` pinches parts up to this radius (m). Reason: below about 3 mm (a cable, a
    /// pen refill) fingers cannot wrap a part, they hold it between the pads.
    pub pinch_max_radius_m: f64,
    /// A finger winds round the tube when its winding angle reaches this fraction of its
    /// ceiling L / (R + r) (capped at a half-turn). Reason: a finger that only rests its
    /// tip on the tube reaches about 0.3; a wrapped finger 0.7–0.95.
    pub wrap_fraction: f64,
    /// Power and hook grasps need this many fingers winding round the tube (fewer when
    /// fewer take part). Reason: a person holds a mug handle with at least two fingers
    /// through the opening.
    pub min_wrapping_fingers: usize,
    /// The closed thumb opposes when its tip lies at least this far round the tube axis
    /// from the palm (rad). Reason: past a quarter-turn it presses the tube towards the
    /// palm instead of resting beside it.
    pub opposition_min_rad: f64,
    /// A pinch's thumb and index pads must face each other across the tube at least this
    /// far apart round its axis (rad).
    pub pinch_opposition_min_rad: f64,
    /// The opposing thumb's MCP + IP flexion is at least this (rad): a straight thumb
    /// does not wrap.
    pub thumb_min_flex_rad: f64,
    /// Accepted poses collected before choosing. Reason: 3 lets the score pick between
    /// the first good poses (power against hook, rolls, one or two fingers through a
    /// handle's opening); 2 lost the two-finger hook on the bundled mug, 4 costs a third
    /// more for little gain on the benchmark.
    pub candidates: usize,
    /// Wrist samples tried at most while no accepted pose has `min_wrapping_fingers`
    /// fingers round the tube (within `max_postures`). Reason: on the mug and PSB cups the
    /// largest hand finds its first two-finger hook within 8–20 samples when one exists;
    /// 24 bounds the extra cost where none does.
    pub patience: usize,
    /// `auto` gives up the preferred type (power) after this many wrist samples on which
    /// it failed while a hook was accepted, and then stops at `candidates` hooks without
    /// waiting `2 × candidates` samples for a power grasp. Reason: on the mug handles
    /// of `bench/grasp_speed.py` (240 grasps) power poses were 60 % of the poses tried
    /// and 43 % of the time (6.4 failures per grasp at about twice a hook's cost) but
    /// found a power grasp in 9 grasps, 8 of them after the second sample (seeded orders
    /// on the synthetic mugs, no handle size in particular); free bars find theirs on
    /// the first sample. 2 → 1 (grasp-batch): with power given up after 2 samples it
    /// was still found in 1 of those 240 grasps, on the first sample, while its second
    /// failing sample was an eighth of the search's time (`bench/README.md`, grasp
    /// figures).
    pub preferred_patience: usize,
    /// `auto`: once the preferred type (power) has failed on `preferred_patience`
    /// samples with nothing accepted yet, it *waits*: the next samples try the fallback
    /// (hook) alone, until one is accepted (the preferred type is then given up, as
    /// after a sample on which it failed beside an accepted hook) or half the search's
    /// budget is spent (then both types are tried again, so an object that only a power
    /// grasp fits still gets one). Reason: on the mug handles of `bench/grasp_speed.py`
    /// a power pose was tried beside every hook until the first hook was accepted, 2.6
    /// per grasp (1.4 of them failing only after every finger had closed: a fifth of
    /// the search's clearance evaluations), and a power grasp was returned in 1 of 240
    /// grasps, on the first sample. Waiting tries 6.8 wrist poses per grasp instead of
    /// 8.4 and 15 % fewer instructions, with 476 of the 480 grasps of right and left
    /// hands the same to the bit (the 4 others: seeded searches that ran 28–61 poses
    /// without a good hook, ending elsewhere in their budget: scores −0.085 to +0.006;
    /// `bench/README.md`, grasp figures). The cost: a power grasp
    /// found only on a later sample before the first hook (a roll or position the
    /// centre sample blocked) is returned as that hook. `false`: the preferred type is
    /// tried beside the fallback on every sample until given up.
    pub preferred_waits: bool,
    /// Coarse steps of the sweeps of a hook's free thumb ([`Ctx::free_thumb`], once on
    /// the returned pose). Reason: its 15 closings were a fifth of a hook grasp's time;
    /// a sixth of the thumb MCP's 70° (the IP coupled) moves the largest preset thumb's
    /// tip about 20 mm, under the 2 (R + r) ≥ 22 mm it takes to cross a 4.3 mm handle
    /// with its 7–9 mm distal phalanx, so no handle is stepped over; 12 → 6 took its
    /// evaluations from 190 to 116 per grasp.
    pub free_thumb_sweep_steps: usize,
    /// A hook's free thumb (closed, selected, fingers `auto`) is left open while wrist
    /// poses are searched and closed on the returned pose only: its capsules neither
    /// fail nor score a pose in the search. Reason: the thumb takes no part in a hook's
    /// rules, and the returned hook's thumb is re-posed anyway ([`Ctx::free_thumb`]); its
    /// closing was a third of an accepted hook's evaluations (107 → 70). When the free
    /// thumb does not fit the chosen pose, the search's own hook thumb is closed there;
    /// when neither fits, the next accepted pose is taken, and when none is left the
    /// search runs again with the thumb closed on every pose (`false`; not met on the
    /// benchmarks: 2 of 240 grasps took the search's hook thumb).
    pub defer_hook_thumb: bool,
    /// A pose scoring at least this ends the search at once (seed 0 only).
    pub excellent_score: f64,
    /// An accepted hook with enough fingers round the tube ([`full_wrap`]) scoring at
    /// least this, whose free thumb rests as a person's ([`thumb_rests_well`]), ends the
    /// search (any seed) once hooks are the type to return (asked for, or power given
    /// up): the search keeps the first good hook instead of collecting `candidates`.
    /// Power grasps still collect `candidates` (their winding varies more between poses:
    /// stopping at the first one from 0.68 lost a bar's worst finger below 0.7 of its
    /// ceiling for the largest hand). Reason: on the 240
    /// handle grasps of `bench/grasp_speed.py` the accepted hooks with two fingers round
    /// scored 0.61–0.89 (median 0.72); stopping at the first one from 0.68 tried 7 poses
    /// instead of 14 (half the time), for a mean loss of 0.02 of score against the best
    /// of the full search (90th percentile 0.07; `early_stop_loses_little_score_on_
    /// synthetic_handles`). A seeded search still returns different grasps: its order
    /// reaches a different good pose first. `f64::INFINITY` turns it off.
    pub good_score: f64,
    /// A hook's rested free thumb looks like a person's when MCP + IP flex at least this
    /// (rad) and it rests on the handle or flexes `free_thumb_curled_rad`. Reason: a
    /// straight thumb along the cup is what the small hands did before the free thumb
    /// was rested (MCP + IP 17°).
    pub free_thumb_min_curl_rad: f64,
    pub free_thumb_curled_rad: f64,
    /// A free thumb's rest ([`Ctx::free_thumb`]) ends at the first cell of its grid
    /// (nearest mid-range first) whose pad rests on the region, curled at least
    /// `free_thumb_min_curl_rad`; `false` takes the grid's best score. Reason: such a
    /// thumb is what [`thumb_rests_well`] asks for; on the 340 grasps of
    /// `bench/grasp_speed.py` and `bench/grasp_realism.py` the thumbs are the full grid's
    /// to the bit either way, and on the synthetic hooks of
    /// `the_bounded_free_thumb_rests_where_the_full_grid_does` it saves a fifth of the
    /// rest's clearance evaluations (89 → 72 per rest; the full grid took 111 and 15
    /// region clearances).
    pub free_thumb_first_good: bool,
    /// With a non-zero seed, the returned grasp is drawn among those scoring within this
    /// of the best.
    pub pick_margin: f64,
    /// Where the object's clearance is within this many tolerances of the region's, the
    /// object's surface there is taken for the region's own: it only limits how deep a
    /// phalanx may sink (the tolerance, as for a phalanx resting on the object), and the
    /// phalanx rests on the region's capsules. Reason: a handle's mesh bulges past the capsules of its
    /// mean section radius by up to about a millimetre, so a finger stopped on the mesh
    /// hovered 0.5–1 mm above the region and did not count as touching it (PSB cup 23:
    /// the middle finger round the handle at 0.6 mm; the bundled mug, p50-male, seed 1).
    /// 0 lets every object surface stop a phalanx.
    pub region_surface_band: f64,
    /// Only on an obstacle field at most this fine (m) is `region_surface_band` used.
    /// Reason: a coarser grid cannot tell a millimetre's bulge from the capsule (a mug
    /// scaled up to a 2.5 cm handle has a 2.9 mm pitch, where sinking let other poses win
    /// and the palm end 3.0 mm deep in the real mesh).
    pub region_surface_max_pitch_m: f64,
    /// A thin tube in a power grasp lies this fraction of the middle finger's length
    /// off the palm (below `small_diameter_full_m` of radius; none from
    /// `small_diameter_none_m`, linearly between), held in the curled fingers as in the
    /// *small diameter* wrap of Feix et al. Reason: with rigid phalanges and the tube on
    /// the palm, the long proximal phalanx leaves the middle and distal ones too little
    /// room to wind round an 8–10 mm bar (0.57–0.68 of the ceiling); a scan of the gap
    /// (0–16 mm) on 8–20 mm bars for every preset hand gave the most winding of the worst
    /// finger at 12–16 mm (≈ 0.14 of the middle finger) up to 10 mm of radius, 8–12 mm
    /// at 12.5 mm and none needed from 20 mm (`bench/README.md`, grasp figures).
    pub small_diameter_gap: f64,
    pub small_diameter_full_m: f64,
    pub small_diameter_none_m: f64,
    pub weights: ScoreWeights,
}

impl Default for SearchSettings {
    fn default() -> Self {
        SearchSettings {
            sweep_steps: 12,
            bisections: 16,
            min_wrap_rad: PI,
            side_thumb_max_angle_rad: 35f64.to_radians(),
            power_mcp_angle_rad: 40f64.to_radians(),
            hook_pip_clearance: 0.5,
            pinch_grip_fraction: 0.6,
            pinch_max_radius_m: 0.003,
            wrap_fraction: 0.6,
            min_wrapping_fingers: 2,
            opposition_min_rad: 0.5 * PI,
            pinch_opposition_min_rad: 2.0 * PI / 3.0,
            thumb_min_flex_rad: 10f64.to_radians(),
            candidates: 3,
            patience: 24,
            preferred_patience: 1,
            preferred_waits: true,
            free_thumb_sweep_steps: 6,
            defer_hook_thumb: true,
            excellent_score: 0.9,
            good_score: 0.68,
            free_thumb_min_curl_rad: 30f64.to_radians(),
            free_thumb_curled_rad: 90f64.to_radians(),
            free_thumb_first_good: true,
            pick_margin: 0.05,
            region_surface_band: 1.0,
            region_surface_max_pitch_m: 0.001,
            small_diameter_gap: 0.14,
            small_diameter_full_m: 0.010,
            small_diameter_none_m: 0.020,
            weights: ScoreWeights {
                winding: 0.35,
                contacts: 0.25,
                thumb: 0.15,
                joints: 0.15,
                wrist: 0.10,
            },
        }
    }
}

/// State of a capsule (the paper's three cases), from the one classifier in `capsule`.
pub type State = Touch;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// The region has no capsule.
    EmptyRegion,
    /// No finger plane of this digit meets the region (it lies beyond the region's ends).
    OffRegion(usize),
    /// The digit closed to its joint limits without touching.
    NeverTouched(usize),
    /// The digit met another part of the object before touching the tube.
    HitObject(usize),
    /// A digit was already inside the tube in its open posture.
    StartsInside(usize),
    /// The side thumb could not lie along the tube.
    ThumbNotParallel,
    /// The closed thumb does not reach round the far side of the tube.
    ThumbNotOpposed,
    /// Too few fingers wind round the tube, or the contacts do not surround it.
    NoWrap,
    /// The palm, a fixed digit or the thumb ends up inside the tube, the object or a finger.
    Penetration,
}

impl Failure {
    /// The failure's code and the digit it names (`None` when it names none), as the
    /// Python API spells them.
    pub fn code(self) -> (&'static str, Option<usize>) {
        match self {
            Failure::EmptyRegion => ("empty_region", None),
            Failure::OffRegion(d) => ("off_region", Some(d)),
            Failure::NeverTouched(d) => ("never_touched", Some(d)),
            Failure::HitObject(d) => ("hit_object", Some(d)),
            Failure::StartsInside(d) => ("starts_inside", Some(d)),
            Failure::ThumbNotParallel => ("thumb_not_parallel", Some(THUMB)),
            Failure::ThumbNotOpposed => ("thumb_not_opposed", Some(THUMB)),
            Failure::NoWrap => ("no_wrap", None),
            Failure::Penetration => ("penetration", None),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct SegmentReport {
    /// Digit index (0..5), or `usize::MAX` for palm capsules.
    pub digit: usize,
    /// Segment within the digit (0..3), or the palm capsule index.
    pub segment: usize,
    pub state: State,
    /// Whether the touch is with the region (not only with another part of the object).
    pub on_region: bool,
    /// Segment distance minus radius sum against the region (m).
    pub clearance_m: f64,
    pub start: V3,
    pub end: V3,
    pub radius_m: f64,
}

/// Realism measures of one digit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DigitReport {
    /// The digit took part in the grasp (selected and, with auto fingers, fitting).
    pub takes_part: bool,
    /// Some segment touches the region.
    pub touches_region: bool,
    /// Angle (rad) the digit winds round the local tube axis from its base joint to its
    /// tip (the end of the distal capsule), in the plane across the axis.
    pub winding_rad: f64,
    /// The physical ceiling of `winding`: L / (R + r) for digit length L, tube radius R
    /// and mean digit radius r.
    pub ceiling_rad: f64,
}

/// The realism score of an accepted posture and its terms, each in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RealismScore {
    pub total: f64,
    /// Mean over the fingers the grasp type wants (the selected ones; the index for a
    /// pinch) of winding / (0.85 ceiling), capped at 1; a finger that found no room is 0.
    pub winding: f64,
    /// Fraction of the taking-part digits touching the region.
    pub contacts: f64,
    /// Thumb: opposition (power, pinch), alignment (side), 0.5 (hook, thumb free).
    pub thumb: f64,
    /// 1 − mean of ((angle − mid) / half-range)⁴ over the flexion joints.
    pub joints: f64,
    /// Mean of 1 − (tilt / 90°)² and 1 − (2 |position − ½|)².
    pub wrist: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct GraspOutcome {
    pub success: bool,
    pub wrist: Pose,
    pub angles: [[f64; N_ANGLES]; N_DIGITS],
    pub segments: Vec<SegmentReport>,
    pub postures_tried: usize,
    /// Why it failed (the most common reason when all poses failed).
    pub failure: Option<Failure>,
    /// The wrist parameters used: position, roll, tilt, spread, depth.
    pub wrist_params: [f64; 5],
    /// Angle (rad) over which the region contacts surround the tube.
    pub wrap_rad: f64,
    pub grasp_type: GraspType,
    pub digits: [DigitReport; N_DIGITS],
    /// Angle (rad) round the tube axis from the palm (pinch: the index tip) to the thumb tip.
    pub thumb_opposition_rad: f64,
    /// The thumb opposes: its tip at least `opposition_min_rad` (pinch:
    /// `pinch_opposition_min_rad`) round the axis, MCP + IP flexed, resting on something.
    pub thumb_opposes: bool,
    pub score: RealismScore,
    /// Accepted poses found before choosing.
    pub accepted: usize,
}

impl GraspOutcome {
    /// A failed outcome with nothing measured (the identity wrist, open digits).
    pub fn empty() -> Self {
        GraspOutcome {
            success: false,
            wrist: Pose::IDENTITY,
            angles: [[0.0; N_ANGLES]; N_DIGITS],
            segments: Vec::new(),
            postures_tried: 0,
            failure: None,
            wrist_params: [0.0; 5],
            wrap_rad: 0.0,
            grasp_type: GraspType::Auto,
            digits: [DigitReport::default(); N_DIGITS],
            thumb_opposition_rad: 0.0,
            thumb_opposes: false,
            score: RealismScore::default(),
            accepted: 0,
        }
    }
}

// --------------------------------------------------------------------------------------
// Wrist poses
// --------------------------------------------------------------------------------------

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

/// splitmix64: a small, well-mixed generator for the seed's shifts, strides and picks.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

const N_WRIST: usize = 5;

/// The `k`-th wrist sample in [0,1)^5: centre first for seed 0.
fn sample(k: usize, seed: u64, n: usize) -> [f64; N_WRIST] {
    let m = (n.max(1)).next_power_of_two() as u64;
    let mut st = seed;
    let mut out = [0.5; N_WRIST];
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
    /// Point on the region's centre line, its unit tangent and the radius there.
    point: V3,
    tangent: V3,
    radius_m: f64,
}

/// The point at fraction `u` of the region's centre line, its tangent and radius.
fn along(region: &[RegionCapsule], u: f64) -> Frame {
    let total: f64 = region.iter().map(|c| dist(c.a, c.b)).sum();
    let mut target = u.clamp(0.0, 1.0) * total;
    for (i, c) in region.iter().enumerate() {
        let l = dist(c.a, c.b);
        if target <= l || i + 1 == region.len() {
            let t = if l > 0.0 {
                (target / l).clamp(0.0, 1.0)
            } else {
                0.0
            };
            return Frame {
                point: add(c.a, scale(sub(c.b, c.a), t)),
                tangent: normalize(sub(c.b, c.a)),
                radius_m: c.radius_m,
            };
        }
        target -= l;
    }
    Frame {
        point: [0.0; 3],
        tangent: [1.0, 0.0, 0.0],
        radius_m: 0.0,
    }
}

/// The back-of-hand direction at roll 0, perpendicular to `t`: away from `toward`
/// (projected off `t`), so the palm faces the object and the fingers curl round the
/// tube into the opening between a handle and the body; or world +Y (+Z when `t` is
/// nearly vertical) when `toward` is zero or along `t`.
fn reference_normal(t: V3, toward: V3) -> V3 {
    let given = normalize(toward);
    if has_direction(t, toward) {
        return scale(normalize(sub(given, scale(t, dot(given, t)))), -1.0);
    }
    let up = if dot(t, [0.0, 1.0, 0.0]).abs() < 0.9 {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    normalize(sub(up, scale(t, dot(up, t))))
}

/// Where the tube axis crosses the hand, in the hand frame, for a grasp type and depth.
fn grip_point(
    hand: &Hand,
    kind: GraspType,
    depth: f64,
    tube_radius: f64,
    tol: f64,
    s: &SearchSettings,
) -> V3 {
    let fingers = 1..N_DIGITS;
    let mcp_x: f64 = fingers.clone().map(|d| hand.origins_m[d][0]).sum::<f64>() / 4.0;
    if kind == GraspType::Pinch {
        // The index pad in the pinch pre-shape, pushed out by the tube's radius.
        let segs = hand.digit_segments(1, &pinch_index(hand));
        let [a, b] = segs[2].map(|p| hand.mirrored(p));
        let axis = hand.mirrored(hand.flexion_axis(1, 0.0));
        let pad = normalize(cross(axis, sub(b, a)));
        let on_pad = add(a, scale(sub(b, a), s.pinch_grip_fraction));
        return add(
            on_pad,
            scale(pad, hand.radii_m[1][2] + tube_radius - 0.5 * tol),
        );
    }
    let palm_r = hand.palm_m.iter().map(|p| p.1).fold(0.0, f64::max);
    // The tube along the MCP line, `tan(angle) (palm_r + R)` proximal of it (the
    // tilt that turns the tube along the line is `power_tilt`).
    let (m1, m4) = (hand.origins_m[1], hand.origins_m[N_DIGITS - 1]);
    let line = normalize(sub(m1, m4));
    let towards_fingers = [line[1], -line[0], 0.0];
    let mid = scale(add(m1, m4), 0.5);
    // No deeper than where the tube's near side comes within half a radius of the thumb's
    // base joint: a thick tube (beyond about 2.5 cm radius) laid deeper starts on the
    // thumb, which then cannot close round it (a 38 mm bar failed at 1.0 radius).
    let thumb_room = (mid[0] - hand.origins_m[THUMB][0] - 1.5 * tube_radius) / towards_fingers[0];
    let back = (s.power_mcp_angle_rad.tan() * (palm_r + tube_radius)).min(thumb_room.max(0.0));
    let prox_l: f64 = fingers
        .clone()
        .map(|d| hand.lengths_m[d][0])
        .fold(0.0, f64::max);
    let mid_r: f64 = fingers
        .clone()
        .map(|d| hand.radii_m[d][1])
        .fold(0.0, f64::max);
    // The thickest proximal phalanx rests on the tube; the others just above it.
    let prox_r: f64 = fingers.map(|d| hand.radii_m[d][0]).fold(0.0, f64::max);
    // Each sinks half the tolerance into the tube: touching, never inside.
    let gap = small_diameter_gap(hand, tube_radius, s);
    let power = [
        mid[0] - back * towards_fingers[0],
        mid[1] - back * towards_fingers[1],
        -(palm_r + tube_radius - 0.5 * tol) - gap,
    ];
    // The longest proximal phalanx ends just past the tube (its PIP half a middle
    // phalanx beyond the tube's surface), so the middle phalanges curl down behind it —
    // through a handle's opening when the fingers point at the body.
    let hook_x = mcp_x + prox_l - tube_radius - s.hook_pip_clearance * mid_r;
    // Centred between the index and middle fingers: the two that go through a short
    // handle's opening (a mug's), the others below or beside it.
    let hook_y = 0.5 * (hand.origins_m[1][1] + hand.origins_m[2][1]);
    let hook = [hook_x, hook_y, -(prox_r + tube_radius - 0.5 * tol)];
    let u = depth.clamp(0.0, 1.0);
    std::array::from_fn(|k| power[k] + u * (hook[k] - power[k]))
}

/// How far (m) a power grasp holds a thin tube off the palm, in the curled fingers
/// (Feix et al.'s *small diameter* wrap): `small_diameter_gap` × the middle finger's
/// length up to `small_diameter_full_m` of radius, falling linearly to 0 at
/// `small_diameter_none_m` (see [`SearchSettings::small_diameter_gap`]).
fn small_diameter_gap(hand: &Hand, tube_radius: f64, s: &SearchSettings) -> f64 {
    let (full, none) = (s.small_diameter_full_m, s.small_diameter_none_m);
    let share = ((none - tube_radius) / (none - full)).clamp(0.0, 1.0);
    let finger: f64 = hand.lengths_m[2].iter().sum();
    share * s.small_diameter_gap * finger
}

/// The tilt (rad) a power grasp adds to the designer's: the hand's flexion axis turned
/// so that the tube runs along the line of the MCP joints (index to little), obliquely
/// across the palm (see [`SearchSettings::power_mcp_angle_rad`]); 0 for other types.
fn power_tilt(hand: &Hand, kind: GraspType) -> f64 {
    if kind != GraspType::Power {
        return 0.0;
    }
    // In the hand frame (mirrored for a left hand) the tube's direction, pointing
    // from the little finger to the index (+y for a right hand).
    let line = sub(hand.base(1), hand.base(N_DIGITS - 1));
    let line = if line[1] < 0.0 {
        scale(line, -1.0)
    } else {
        line
    };
    line[0].atan2(line[1])
}

/// The index finger's pinch pre-shape: MCP 35°, PIP 45°, DIP coupled (a palmar pinch's
/// flexion, Feix et al.), within its limits.
fn pinch_index(hand: &Hand) -> [f64; N_ANGLES] {
    let (lo, hi) = (hand.lower_rad[1], hand.upper_rad[1]);
    let pip = 45f64.to_radians().clamp(lo[2], hi[2]);
    [
        0.0,
        35f64.to_radians().clamp(lo[1], hi[1]),
        pip,
        (hand.dip_pip_ratio * pip).clamp(lo[3], hi[3]),
    ]
}

/// Whether `toward` gives roll 0 a direction: non-zero and not along the tube axis `t`.
fn has_direction(t: V3, toward: V3) -> bool {
    let given = normalize(toward);
    norm(given) > 0.0 && dot(t, given).abs() < 0.95
}

/// The roll sample's fraction of the roll range for the dichotomy value `u`. With an
/// object direction (roll 0: the palm faces the object) the samples gather round the
/// range's centre: `u` 1/4 and 3/4 land at 0.37 and 0.63 of the range (±46° of a full
/// turn), 3/8 and 5/8 at ±18°, the ends stay the ends. Reason: through a handle's opening
/// the good rolls lie within about ±45° of the palm facing the body (a scan of every
/// roll on the demo mug and PSB cups 21–24 found every two-finger hook there), and
/// the rest of the turn is still sampled for other objects. Without a direction, the
/// range is sampled evenly.
fn roll_fraction(u: f64, gather: bool) -> f64 {
    if !gather {
        return u;
    }
    let c = u - 0.5;
    0.5 + c * (ROLL_GATHER + (1.0 - ROLL_GATHER) * 4.0 * c * c)
}

/// The slope of [`roll_fraction`] at the range's centre (1: even sampling).
const ROLL_GATHER: f64 = 0.35;

fn wrist_pose(
    hand: &Hand,
    region: &[RegionCapsule],
    p: &GraspParams,
    kind: GraspType,
    w: &[f64; N_WRIST],
    s: &SearchSettings,
) -> Pose {
    let f = along(region, w[0]);
    let n0 = reference_normal(f.tangent, p.toward);
    let b0 = cross(f.tangent, n0);
    let (sr, cr) = w[1].sin_cos();
    let n = add(scale(n0, cr), scale(b0, sr));
    let (st, ct) = (w[2] + power_tilt(hand, kind)).sin_cos();
    let y = normalize(add(scale(f.tangent, ct), scale(cross(n, f.tangent), st)));
    let z = n;
    let x = cross(y, z);
    let rot = [x, y, z];
    let g = hand.mirrored(grip_point(hand, kind, w[4], f.radius_m, p.tolerance_m, s));
    Pose {
        rot,
        origin: sub(f.point, apply_rot(&rot, g)),
    }
}

// --------------------------------------------------------------------------------------
// Clearances
// --------------------------------------------------------------------------------------

/// A capsule with what the pruning bound of [`least_clearance`] needs of it: its
/// midpoint, half-length and the midpoint's norm, computed once per pose for the
/// region's and the palm's capsules instead of at every clearance.
#[derive(Debug, Clone, Copy)]
struct Cap {
    seg: [V3; 2],
    r: f64,
    mid: V3,
    half: f64,
    mid_norm: f64,
}

impl Cap {
    fn new(seg: [V3; 2], r: f64) -> Self {
        let mid = scale(add(seg[0], seg[1]), 0.5);
        Cap {
            seg,
            r,
            mid,
            half: 0.5 * dist(seg[0], seg[1]),
            mid_norm: norm(mid),
        }
    }

    fn of_region(region: &[RegionCapsule]) -> Vec<Cap> {
        region
            .iter()
            .map(|c| Cap::new([c.a, c.b], c.radius_m))
            .collect()
    }
}

/// Capsule clearance against a set of region capsules (`which` of `region`): min of
/// `D − Rsum` (see [`least_clearance`]).
fn clearance(seg: &[V3; 2], r: f64, region: &[Cap], which: &[usize]) -> f64 {
    clearance_below(seg, r, region, which, f64::INFINITY)
}

/// [`clearance`] for a caller that compares it only with thresholds at or below `floor`:
/// exact at or below `floor`, else a value above it (see [`least_clearance`]).
fn clearance_below(seg: &[V3; 2], r: f64, region: &[Cap], which: &[usize], floor: f64) -> f64 {
    least_clearance(seg, r, which.len(), |n| region[which[n]], floor)
}

/// Clearance against capsules whose bounds are computed already, exact at or below
/// `floor`.
fn clearance_to_caps(seg: &[V3; 2], r: f64, others: &[Cap], floor: f64) -> f64 {
    least_clearance(seg, r, others.len(), |n| others[n], floor)
}

/// Clearance against a list of capsules, exact at or below `floor`.
fn clearance_to(seg: &[V3; 2], r: f64, others: &[([V3; 2], f64)], floor: f64) -> f64 {
    least_clearance(
        seg,
        r,
        others.len(),
        |n| Cap::new(others[n].0, others[n].1),
        floor,
    )
}

/// A ball holding a set of capsules whole, with the pruning bound of [`least_clearance`]
/// for all of them at once.
#[derive(Debug, Clone, Copy)]
struct Ball {
    centre: V3,
    radius: f64,
    centre_norm: f64,
}

impl Ball {
    /// The ball round the capsules' midpoints' mean (`None` for no capsule).
    fn round(caps: &[Cap]) -> Option<Ball> {
        if caps.is_empty() {
            return None;
        }
        let sum = caps.iter().fold([0.0; 3], |s, c| add(s, c.mid));
        let centre = scale(sum, 1.0 / caps.len() as f64);
        let radius = caps
            .iter()
            .map(|c| dist(c.mid, centre) + c.half + c.r)
            .fold(0.0, f64::max);
        Some(Ball {
            centre,
            radius: radius * (1.0 + 1e-12),
            centre_norm: norm(centre),
        })
    }

    /// A lower bound of the clearance of a capsule to everything in the ball (its
    /// distance to the centre less the ball's radius; a margin of rounding kept).
    fn clearance(&self, seg: &[V3; 2], r: f64) -> f64 {
        let axis = sub(seg[1], seg[0]);
        let len2 = dot(axis, axis);
        let t = if len2 > 0.0 {
            (dot(sub(self.centre, seg[0]), axis) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let margin = 1e-12 * (norm(seg[0]) + norm(seg[1]) + 1.0 + self.centre_norm);
        dist(self.centre, add(seg[0], scale(axis, t))) - self.radius - r - margin
    }
}

/// The least `D − Rsum` of a capsule against `count` others (`other(n)` gives each). A
/// capsule that cannot come nearer than the best so far is skipped (no point of its axis
/// is farther than its half-length from its midpoint, so `D` is at least the distance
/// from that midpoint to this segment minus the half-length), so the least value is the
/// same as testing every capsule; the one with the lowest such bound is tested first, so
/// that the others are mostly skipped. The bound keeps a margin of rounding.
///
/// At or below `floor` the value is exact; a capsule whose bound is above `floor` is not
/// tested either, so a result above `floor` may be a bound, above `floor` too
/// (`f64::INFINITY`: always exact). A caller that only compares the result with
/// thresholds at or below `floor` decides the same as with the exact value.
fn least_clearance(
    seg: &[V3; 2],
    r: f64,
    count: usize,
    other: impl Fn(usize) -> Cap,
    floor: f64,
) -> f64 {
    let axis = sub(seg[1], seg[0]);
    let len2 = dot(axis, axis);
    let inv_len2 = if len2 > 0.0 { 1.0 / len2 } else { 0.0 };
    // The margin's scale: the sum of the coordinates' magnitudes is at least the norm.
    let l1 = |p: V3| p[0].abs() + p[1].abs() + p[2].abs();
    let scale_m = l1(seg[0]) + l1(seg[1]) + 1.0;
    let near = |c: Cap| {
        let m = c.mid;
        let t = (dot(sub(m, seg[0]), axis) * inv_len2).clamp(0.0, 1.0);
        let margin = 1e-12 * (scale_m + c.mid_norm);
        dist(m, add(seg[0], scale(axis, t))) - c.half - (r + c.r) - margin
    };
    let exact = |c: Cap| segment_distance(seg[0], seg[1], c.seg[0], c.seg[1]).distance - (r + c.r);
    const HELD: usize = 64;
    if count > HELD {
        return (0..count).fold(f64::INFINITY, |best, n| {
            let c = other(n);
            let b = near(c);
            if b >= best || b > floor {
                return best;
            }
            best.min(exact(c))
        });
    }
    let mut bounds = [0.0f64; HELD];
    let (mut first, mut nearest) = (0, f64::INFINITY);
    for (n, b) in bounds.iter_mut().enumerate().take(count) {
        *b = near(other(n));
        if *b < nearest {
            (first, nearest) = (n, *b);
        }
    }
    if count == 0 {
        return f64::INFINITY;
    }
    if nearest > floor {
        return nearest;
    }
    let mut best = exact(other(first));
    for (n, &b) in bounds.iter().enumerate().take(count) {
        if n != first && b < best && b <= floor {
            best = best.min(exact(other(n)));
        }
    }
    best
}

/// A closed digit's posed capsules and the ball round them.
#[derive(Debug, Clone, Copy)]
struct Closed {
    ball: Ball,
    caps: [Cap; 3],
}

/// What a set of segments has around it: the least clearance to the region, the rest of
/// the object, the palm and the other digits.
#[derive(Debug, Clone, Copy)]
struct Around {
    region: f64,
    object: f64,
    /// What the object gives a sweep's stop: `object` where the object is another part
    /// than the region; where it is the region's own surface (see
    /// [`SearchSettings::region_surface_band`]) only a bound on the sinking, so a phalanx
    /// resting on the real handle still settles onto the region's capsules.
    object_stop: f64,
    palm: f64,
    others: f64,
}

impl Around {
    /// The clearance a sweep stops on: > 0 free, in (−tolerance, 0] resting.
    fn least(&self) -> f64 {
        self.region
            .min(self.object_stop)
            .min(self.palm)
            .min(self.others)
    }
}

/// Whether a sweep may start inside the object and sweep out of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Exit {
    Never,
    /// Out of the object, but not through the region: a wrapping finger must stay on its
    /// side of the tube.
    AvoidingRegion,
    /// Out by any way: a finger that takes no part only has to end outside everything.
    Any,
}

/// The posed-hand context of one wrist pose.
struct Ctx<'a> {
    hand: &'a Hand,
    region: &'a [RegionCapsule],
    obstacle: Option<&'a Sdf>,
    all: Vec<usize>,
    wrist: Pose,
    palm_world: Vec<([V3; 2], f64)>,
    /// The region's and the posed palm's capsules with their pruning bounds' terms.
    region_caps: Vec<Cap>,
    palm_caps: Vec<Cap>,
    /// A ball round the posed palm's capsules: a phalanx clear of it is clear of all.
    palm_ball: Option<Ball>,
    /// Posed capsules of the digits closed so far (the thumb rests on them).
    closed: Vec<Closed>,
    tol: f64,
    settings: &'a SearchSettings,
    /// The pose's grasp type and depth (where the tube sits in the hand).
    kind: GraspType,
    depth: f64,
}

impl Ctx<'_> {
    fn world_segments(&self, d: usize, a: &[f64; N_ANGLES]) -> [[V3; 2]; 3] {
        self.hand
            .digit_segments(d, a)
            .map(|s| [self.wrist.apply(s[0]), self.wrist.apply(s[1])])
    }

    /// How deep a capsule may sink into the obstacle field: the tolerance plus the
    /// field's resolution (a grid cannot place the surface more finely).
    fn obstacle_limit(&self) -> f64 {
        -(self.tol + self.obstacle.map_or(0.0, |s| s.pitch))
    }

    /// Clearances of digit `d`'s segments `segs` at `a`; the palm counts for the fingers'
    /// middle and distal phalanges, the closed digits for the thumb. The object (the
    /// costly field samples) is only sampled while the others are not already inside
    /// (≤ −tolerance): then every decision on the result is the same whatever the object
    /// gives, and `object` is left at infinity.
    fn around(
        &self,
        d: usize,
        a: &[f64; N_ANGLES],
        segs: (usize, usize),
        which: &[usize],
    ) -> Around {
        self.around_above(d, a, segs, which, -self.tol)
    }

    /// Whether digit `d`'s segments `segs` at `a` rest on or enter anything
    /// (`around(…).least() <= 0`), the object sampled only when nothing else does.
    fn touches(
        &self,
        d: usize,
        a: &[f64; N_ANGLES],
        segs: (usize, usize),
        which: &[usize],
    ) -> bool {
        self.around_above(d, a, segs, which, 0.0).least() <= 0.0
    }

    /// [`Ctx::around`], the object sampled only while the others' least clearance is
    /// above `above` (the object can only lower it: a caller that compares the result's
    /// `least()` with thresholds at or above `above` alone decides the same).
    fn around_above(
        &self,
        d: usize,
        a: &[f64; N_ANGLES],
        segs: (usize, usize),
        which: &[usize],
        above: f64,
    ) -> Around {
        let world = self.world_segments(d, a);
        let mut out = Around {
            region: f64::INFINITY,
            object: f64::INFINITY,
            object_stop: f64::INFINITY,
            palm: f64::INFINITY,
            others: f64::INFINITY,
        };
        let parts = || world.iter().enumerate().take(segs.1).skip(segs.0);
        // Every decision on the region's clearance compares it with 0, −tolerance, or
        // (in `object_stop`) the object's plus the surface band; on the palm's and the
        // digits' with 0 and −tolerance: above those, bounds decide the same.
        let region_floor = self.region_floor();
        for (k, seg) in parts() {
            let r = self.hand.radii_m[d][k];
            out.region = out.region.min(clearance_below(
                seg,
                r,
                &self.region_caps,
                which,
                region_floor,
            ));
            if d != THUMB && k > 0 {
                out.palm = out.palm.min(self.palm_clearance(seg, r));
            }
            if d == THUMB {
                out.others = out.others.min(self.closed_clearance(seg, r));
            }
        }
        if out.least() > above {
            for (k, seg) in parts() {
                out.object = out
                    .object
                    .min(self.object_clearance(seg, self.hand.radii_m[d][k]));
                // Deeper than the limit decides every comparison: the rest cannot matter.
                if out.object <= self.obstacle_limit() {
                    break;
                }
            }
            out.object_stop = self.object_stop(out.object, out.region);
        }
        out
    }

    /// At or below this the region's clearance in [`Ctx::around`] is exact; above it
    /// every decision is the same whatever its value: in [`Ctx::object_stop`] the
    /// object's clearance matters only at or below 0, so a region more than the surface
    /// band clear is as far from it as an exact one.
    fn region_floor(&self) -> f64 {
        (self.settings.region_surface_band * self.tol).max(0.0)
    }

    /// Clearance of a phalanx to the digits closed so far, exact at or below 0 (a
    /// positive value may be a bound; see [`Ctx::palm_clearance`]).
    fn closed_clearance(&self, seg: &[V3; 2], r: f64) -> f64 {
        self.closed
            .iter()
            .map(|c| {
                let b = c.ball.clearance(seg, r);
                if b > 0.0 {
                    b
                } else {
                    clearance_to_caps(seg, r, &c.caps, 0.0)
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Digit `d` is closed at `a`: its posed capsules join those the thumb rests on.
    fn close(&mut self, d: usize, a: &[f64; N_ANGLES]) {
        let world = self.world_segments(d, a);
        let caps = std::array::from_fn(|k| Cap::new(world[k], self.hand.radii_m[d][k]));
        if let Some(ball) = Ball::round(&caps) {
            self.closed.push(Closed { ball, caps });
        }
    }

    /// Clearance of a phalanx to the posed palm, exact at or below 0 (a positive value
    /// may be a bound: every decision compares it with 0 and −tolerance).
    fn palm_clearance(&self, seg: &[V3; 2], r: f64) -> f64 {
        if let Some(b) = self.palm_ball {
            let c = b.clearance(seg, r);
            if c > 0.0 {
                return c;
            }
        }
        clearance_to_caps(seg, r, &self.palm_caps, 0.0)
    }

    /// The object's share of a sweep's stop (see [`Around::object_stop`]): where the
    /// object's surface is the region's own ([`SearchSettings::region_surface_band`]) it
    /// only bounds the sinking at the tolerance (as deep as a phalanx resting on the
    /// object may be), elsewhere its clearance.
    fn object_stop(&self, object: f64, region: f64) -> f64 {
        let fine = self
            .obstacle
            .is_some_and(|o| o.pitch <= self.settings.region_surface_max_pitch_m);
        if !fine || region - object >= self.settings.region_surface_band * self.tol {
            object
        } else if object <= -self.tol {
            // Never deeper into the object than a phalanx resting on it may sink.
            f64::NEG_INFINITY
        } else {
            f64::INFINITY
        }
    }

    /// The least clearance of digit `d`'s segments `segs` at `a` to the region capsules
    /// `which` alone (no object, palm or digits), exact at or below `floor` (above, it
    /// may be a bound; `f64::INFINITY`: exact).
    fn region_clearance(
        &self,
        d: usize,
        a: &[f64; N_ANGLES],
        segs: (usize, usize),
        which: &[usize],
        floor: f64,
    ) -> f64 {
        let world = self.world_segments(d, a);
        world
            .iter()
            .enumerate()
            .take(segs.1)
            .skip(segs.0)
            .map(|(k, seg)| {
                clearance_below(
                    seg,
                    self.hand.radii_m[d][k],
                    &self.region_caps,
                    which,
                    floor,
                )
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Clearance of a capsule against the whole object. Far from it, a lower bound is
    /// enough (the field is 1-Lipschitz: from the capsule's midpoint, no point of its
    /// axis is nearer than the half-length; the field's brick bound at the midpoint is
    /// below the field there), which skips the sampling along the axis.
    fn object_clearance(&self, seg: &[V3; 2], r: f64) -> f64 {
        let Some(o) = self.obstacle else {
            return f64::INFINITY;
        };
        let mid = scale(add(seg[0], seg[1]), 0.5);
        let bound = o.sample_lower_bound(mid) - 0.5 * dist(seg[0], seg[1]) - r;
        if bound > 0.0 {
            return bound;
        }
        // Every decision compares this with 0, −tol or the obstacle limit: the scan may
        // stop once a sample is that deep.
        o.capsule_clearance_until(seg[0], seg[1], r, self.obstacle_limit())
    }

    fn is_inside(&self, c: &Around) -> bool {
        c.region <= -self.tol
            || c.object <= self.obstacle_limit()
            || c.palm <= -self.tol
            || c.others <= -self.tol
    }

    /// Region capsules the finger plane of digit `d` meets.
    fn candidates(&self, d: usize, abd: f64) -> Vec<usize> {
        let nrm = apply_rot(&self.wrist.rot, self.hand.flexion_axis(d, abd));
        let base = self.wrist.apply(self.hand.base(d));
        let reach: f64 = self.hand.lengths_m[d].iter().sum::<f64>() + self.hand.radii_m[d][0];
        let mut out = Vec::new();
        for (i, c) in self.region.iter().enumerate() {
            let (da, db) = (dot(sub(c.a, base), nrm), dot(sub(c.b, base), nrm));
            let crosses = da * db <= 0.0;
            let near = da.abs().min(db.abs()) <= c.radius_m + self.hand.radii_m[d][0];
            let reachable = segment_distance(c.a, c.b, base, base).distance <= reach + c.radius_m;
            if (crosses || near) && reachable {
                out.push(i);
            }
        }
        out
    }

    /// Sweep one joint group from `lo` to `hi` (`set(angles, x)` writes it) and stop at
    /// the first angle where segments `segs` rest on anything: coarse steps, then
    /// bisection into the touch band. `Ok(true)`: resting there; `Ok(false)`: nothing met
    /// (angles left at `hi`). Segments that start inside the object (not the region)
    /// first sweep out of it when `exit` allows — a finger curling back out of a mug's
    /// body into the handle's opening. Only the final posture is a grasp (the reach that
    /// brings the hand there opens it), so the way out may cross the object.
    #[allow(clippy::too_many_arguments)]
    fn sweep<F: Fn(&mut [f64; N_ANGLES], f64)>(
        &self,
        d: usize,
        angles: &mut [f64; N_ANGLES],
        (lo, hi): (f64, f64),
        segs: (usize, usize),
        which: &[usize],
        exit: Exit,
        set: F,
    ) -> Result<bool, Failure> {
        let eval = |x: f64, a: &mut [f64; N_ANGLES]| {
            set(a, x);
            self.around(d, a, segs, which)
        };
        let touch = |x: f64, a: &mut [f64; N_ANGLES]| {
            set(a, x);
            self.touches(d, a, segs, which)
        };
        let steps = self.settings.sweep_steps.max(1);
        let c0 = eval(lo, angles);
        if c0.region <= -self.tol && exit != Exit::Any {
            return Err(Failure::StartsInside(d));
        }
        let mut start = lo;
        if self.is_inside(&c0) {
            if exit == Exit::Never {
                return Err(Failure::HitObject(d));
            }
            let mut out = None;
            for i in 1..=steps {
                let x = lo + (hi - lo) * i as f64 / steps as f64;
                set(angles, x);
                let c = self.around_above(d, angles, segs, which, 0.0);
                if exit == Exit::AvoidingRegion && c.region <= -self.tol {
                    return Err(Failure::HitObject(d));
                }
                if c.least() > 0.0 {
                    out = Some(x);
                    break;
                }
            }
            start = out.ok_or(Failure::HitObject(d))?;
        } else if c0.least() <= 0.0 {
            return Ok(true);
        }
        let mut prev = start;
        for i in 1..=steps {
            let x = start + (hi - start) * i as f64 / steps as f64;
            if touch(x, angles) {
                self.rest_within(d, angles, (prev, x), segs, which, &set);
                return Ok(true);
            }
            prev = x;
        }
        Ok(false)
    }

    /// After a proximal joint stopped, the straight phalanges beyond it may already be in
    /// the tube (the phalanx touched with its end, so the next one points into the tube):
    /// open that joint back until they only touch.
    #[allow(clippy::too_many_arguments)]
    fn back_off<F: Fn(&mut [f64; N_ANGLES], f64)>(
        &self,
        d: usize,
        angles: &mut [f64; N_ANGLES],
        lo: f64,
        segs: (usize, usize),
        which: &[usize],
        get: fn(&[f64; N_ANGLES]) -> f64,
        set: F,
    ) {
        let x = get(angles);
        // Compared with −tolerance and 0 only: exact up to 0.
        if self.region_clearance(d, angles, segs, which, 0.0) > -self.tol {
            return;
        }
        let (mut a, mut b) = (lo, x);
        for _ in 0..self.settings.bisections {
            let m = 0.5 * (a + b);
            set(angles, m);
            let c = self.region_clearance(d, angles, segs, which, 0.0);
            if c > -self.tol {
                a = m;
                if c <= 0.0 {
                    return;
                }
            } else {
                b = m;
            }
        }
        set(angles, a);
    }

    /// Close a finger as in the cylinder-wrap model: MCP until the proximal phalanx rests,
    /// then PIP (DIP coupled) until the middle or distal one does, then the DIP alone
    /// until the distal pad rests when it still hovers.
    fn wrap_finger(
        &self,
        d: usize,
        angles: &mut [f64; N_ANGLES],
        which: &[usize],
    ) -> Result<(), Failure> {
        let h = self.hand;
        let ratio = h.dip_pip_ratio;
        let (lo3, hi3) = (h.lower_rad[d][3], h.upper_rad[d][3]);
        angles[1] = h.lower_rad[d][1].max(0.0);
        angles[2] = h.lower_rad[d][2].max(0.0);
        angles[3] = (ratio * angles[2]).clamp(lo3, hi3);
        let mut lo1 = angles[1];
        if self.region_clearance(d, angles, (0, 1), which, 0.0) <= -self.tol {
            // The proximal phalanx starts in the tube (a curved handle comes nearer under
            // this finger than under the hand's middle): lift it onto the tube by
            // extending the MCP.
            let ext = h.lower_rad[d][1].min(0.0);
            self.back_off(d, angles, ext, (0, 1), which, |a| a[1], |a, x| a[1] = x);
            if self.region_clearance(d, angles, (0, 1), which, 0.0) <= -self.tol {
                return Err(Failure::StartsInside(d));
            }
            lo1 = angles[1];
        }
        self.sweep(
            d,
            angles,
            (lo1, h.upper_rad[d][1]),
            (0, 1),
            which,
            Exit::AvoidingRegion,
            |a, x| a[1] = x,
        )?;
        self.back_off(d, angles, lo1, (1, 3), which, |a| a[1], |a, x| a[1] = x);
        let coupled = move |a: &mut [f64; N_ANGLES], x: f64| {
            a[2] = x;
            a[3] = (ratio * x).clamp(lo3, hi3);
        };
        let lo2 = angles[2];
        self.sweep(
            d,
            angles,
            (lo2, h.upper_rad[d][2]),
            (1, 3),
            which,
            Exit::AvoidingRegion,
            coupled,
        )?;
        // The distal pad settles onto the tube when the coupled closing left it hovering.
        if !self.touches(d, angles, (2, 3), which) {
            let from = angles[3];
            self.sweep(
                d,
                angles,
                (from, hi3),
                (2, 3),
                which,
                Exit::Never,
                |a, x| a[3] = x,
            )?;
        }
        Ok(())
    }

    /// A finger that takes no part curls, all joints together, as far as it can without
    /// going inside anything (up to its limits; the paper's "predefined posture"): a
    /// finger that starts resting on the object (its side lying on a mug's body) still
    /// curls along it beside the others instead of staying straight. A finger that starts
    /// inside the object first curls out of it.
    fn curl_free(&self, d: usize, angles: &mut [f64; N_ANGLES]) -> Result<(), Failure> {
        let h = self.hand;
        let (ratio, lo, hi) = (h.dip_pip_ratio, h.lower_rad[d], h.upper_rad[d]);
        let curl = move |a: &mut [f64; N_ANGLES], s: f64| {
            a[1] = (s * hi[1]).max(lo[1].max(0.0));
            a[2] = (s * hi[2]).max(lo[2].max(0.0));
            a[3] = (ratio * a[2]).clamp(lo[3], hi[3]);
        };
        let all = &self.all;
        let inside = |x: f64, a: &mut [f64; N_ANGLES]| {
            curl(a, x);
            self.is_inside(&self.around(d, a, (0, 3), all))
        };
        let mut start = 0.0;
        if inside(0.0, angles) {
            self.sweep(d, angles, (0.0, 1.0), (0, 3), all, Exit::Any, curl)?;
            start = curl_amount(h, d, angles);
        }
        self.curl_until_inside(angles, start, inside, curl);
        Ok(())
    }

    /// Curl from `start` to 1 (`curl(a, x)` writes the posture at `x`) and stop just
    /// before `inside(x)`; at 1 when nothing is met.
    fn curl_until_inside(
        &self,
        angles: &mut [f64; N_ANGLES],
        start: f64,
        inside: impl Fn(f64, &mut [f64; N_ANGLES]) -> bool,
        curl: impl Fn(&mut [f64; N_ANGLES], f64),
    ) {
        let steps = self.settings.sweep_steps.max(1);
        let mut prev = start;
        for i in 1..=steps {
            let x = start + (1.0 - start) * i as f64 / steps as f64;
            if inside(x, angles) {
                let (mut a, mut b) = (prev, x);
                // A free digit's rest needs no touch-band precision: 2⁻⁶ of a step is
                // under 0.2° per joint.
                for _ in 0..FREE_CURL_BISECTIONS {
                    let m = 0.5 * (a + b);
                    if inside(m, angles) {
                        b = m;
                    } else {
                        a = m;
                    }
                }
                curl(angles, a);
                return;
            }
            prev = x;
        }
        curl(angles, 1.0);
    }

    /// A hook's thumb in the search: closed as an opposing one at the open abduction
    /// (left open when it rests nowhere), then relaxed.
    fn hook_thumb(&self, t: &mut [f64; N_ANGLES], index: &[f64; N_ANGLES]) {
        if self.oppose_thumb(t, index).is_err() {
            // A hook grasp leaves the thumb free: open when it cannot rest anywhere.
            *t = [t[0], self.hand.lower_rad[THUMB][1], 0.0, 0.0];
        }
        self.relax_thumb(t);
    }

    /// A hook's free thumb relaxes: MCP and IP flex together from where the thumb
    /// stopped to halfway to their limits, as far as they go without entering anything
    /// (instead of staying straight, pointing away from the hand).
    fn relax_thumb(&self, t: &mut [f64; N_ANGLES]) {
        let (hi, from) = (self.hand.upper_rad[THUMB], *t);
        let curl = move |a: &mut [f64; N_ANGLES], x: f64| {
            for k in 2..N_ANGLES {
                a[k] = from[k] + 0.5 * x * (hi[k] - from[k]).max(0.0);
            }
        };
        let inside = |x: f64, a: &mut [f64; N_ANGLES]| {
            curl(a, x);
            self.is_inside(&self.around(THUMB, a, (1, 3), &self.all))
        };
        if !inside(0.0, t) {
            self.curl_until_inside(t, 0.0, inside, curl);
        } else {
            *t = from;
        }
    }

    /// A hook's free thumb, as a person rests it: for a grid of CMC abductions and
    /// flexions, MCP and IP (coupled) close from straight until the thumb rests on
    /// something or reaches its limits. The posture kept scores best on: pad on the region
    /// (over the handle's top) 1, resting on anything 0.5, plus its MCP + IP curl (0–1),
    /// less half the CMC's strain (mean distance from mid-range over half-range, 0–1) — so
    /// a curled thumb near its rest posture, not one splayed to a limit; ties to the first
    /// in grid order. A straight thumb inside a finger or the object first curls out of
    /// it; a CMC whose metacarpal is inside something is skipped (`None` when all are).
    ///
    /// Branch and bound, to the bit the full grid's answer (the cells nearest mid-range
    /// first): a cell's score is at most that of its closing's farthest possible rest,
    /// on the region only if the region clearance can fall to 0 before it (it falls at
    /// most as fast as the phalanges move). A closing is given up at a coarse step once
    /// that bound is below the best found; one stopped within a step is bisected (the
    /// costly part) only while its bound may beat the best. Reason: the rest was about
    /// 30 % of a hook grasp's CPU (1.3 rests per grasp, 15 closings each), and most of
    /// the grid's cells come nowhere near the best. With
    /// [`SearchSettings::free_thumb_first_good`] it also ends at the first cell (in that
    /// order) whose pad is on the region, curled `free_thumb_min_curl_rad`.
    fn free_thumb(&self) -> Option<[f64; N_ANGLES]> {
        let h = self.hand;
        let (lo, hi) = (h.lower_rad[THUMB], h.upper_rad[THUMB]);
        let ratio = h.dip_pip_ratio;
        let coupled = |a: &mut [f64; N_ANGLES], x: f64| {
            a[2] = x;
            a[3] = (ratio * x).clamp(lo[3], hi[3]);
        };
        let curl = |a: &[f64; N_ANGLES]| (a[2] + a[3]) / (hi[2] + hi[3]).max(1e-9);
        let strain = |a: &[f64; N_ANGLES]| {
            (0..2)
                .map(|k| {
                    let half = 0.5 * (hi[k] - lo[k]);
                    if half > 0.0 {
                        (a[k] - 0.5 * (hi[k] + lo[k])).abs() / half
                    } else {
                        0.0
                    }
                })
                .sum::<f64>()
                / 2.0
        };
        let value = |a: &[f64; N_ANGLES], rests: bool, region: f64| {
            f64::from(u8::from(region <= 0.0)) + 0.5 * f64::from(u8::from(rests)) + curl(a)
                - 0.5 * strain(a)
        };
        // How fast (m per rad of MCP) any point of the phalanges moves as MCP and IP close
        // together: a bound on how fast their clearance to the region changes.
        let l = h.lengths_m[THUMB];
        let speed = l[1] + l[2] + l[2] * ratio.abs();
        // A region clearance above the floor may be a bound above it ([`least_clearance`]):
        // the true one is at least the smaller of the two.
        let region_floor = self.region_floor();
        let at_least = |r: f64| r.min(region_floor);
        // 5 abductions × 3 flexions: the thumb's rest needs no finer choice.
        let (n, m) = (4, 2);
        // (score, grid index, posture) of the cells known exactly; the best wins.
        let mut best: Option<(f64, usize, [f64; N_ANGLES])> = None;
        let better = |b: &Option<(f64, usize, [f64; N_ANGLES])>, v: f64, idx: usize| {
            b.is_none_or(|b| v > b.0 || (v == b.0 && idx < b.1))
        };
        // The most a cell at `a`'s CMC can score when its rest is in `x`: as curled as at
        // its far end, and on the region only if its clearance there may reach 0 (it is
        // at least `region_low` in `x`).
        let bound = |a: &[f64; N_ANGLES], x: (f64, f64), region_low: f64| {
            let mut far = *a;
            coupled(&mut far, x.0);
            let ip = far[3];
            coupled(&mut far, x.1);
            far[3] = far[3].max(ip);
            value(&far, true, if region_low > 1e-12 { 1.0 } else { 0.0 })
        };
        let cell = |idx: usize| {
            let (i, j) = (idx / (m + 1), idx % (m + 1));
            let abd = lo[0] + (hi[0] - lo[0]) * i as f64 / n as f64;
            let flex = lo[1] + (hi[1] - lo[1]) * j as f64 / m as f64;
            [abd, flex, lo[2].max(0.0), lo[3].max(0.0)]
        };
        // The cells nearest mid-range first (they may score most), so that a good best is
        // known early.
        let mut order: Vec<usize> = (0..(n + 1) * (m + 1)).collect();
        order.sort_by(|&p, &q| {
            strain(&cell(p))
                .total_cmp(&strain(&cell(q)))
                .then(p.cmp(&q))
        });
        // (bound, grid index, posture, bracket) of the cells stopped within a step that
        // could not beat the best when they were met.
        let mut open = Vec::new();
        let st = self.settings;
        // Whether the best is on the region.
        let mut best_on = false;
        for idx in order {
            let good = best.is_some_and(|(_, _, a)| {
                let curl = a[2] + a[3];
                best_on && curl >= st.free_thumb_min_curl_rad
            });
            if st.free_thumb_first_good && good {
                break;
            }
            let mut a = cell(idx);
            if self.is_inside(&self.around(THUMB, &a, (0, 1), &self.all)) {
                continue;
            }
            let from2 = a[2];
            let floor = best.map_or(f64::NEG_INFINITY, |b| b.0);
            let cmc = a;
            // Given up once, free at `x` with region clearance `r`, the rest of the closing
            // cannot beat the best: no farther than `hi` and the clearance falling at most
            // `speed` per radian.
            let give_up =
                |x: f64, r: f64| bound(&cmc, (x, hi[2]), at_least(r) - speed * (hi[2] - x)) < floor;
            match self.free_thumb_coarse(&mut a, (from2, hi[2]), coupled, give_up) {
                None => {}
                Some(Coarse::Ends { rests, region }) => {
                    let v = value(&a, rests, region);
                    if better(&best, v, idx) {
                        best = Some((v, idx, a));
                        best_on = region <= 0.0;
                    }
                }
                Some(Coarse::Within(br)) => {
                    let (r0, r1) = (at_least(br.region.0), at_least(br.region.1));
                    let low = 0.5 * (r0 + r1 - speed * (br.x.1 - br.x.0));
                    let b = bound(&a, br.x, low);
                    if b < floor {
                        open.push((b, idx, a, br));
                        continue;
                    }
                    let region = self.free_thumb_bisect(&mut a, br.x, coupled);
                    let v = value(&a, true, region);
                    if better(&best, v, idx) {
                        best = Some((v, idx, a));
                        best_on = region <= 0.0;
                    }
                }
            }
        }
        open.sort_by(|p, q| q.0.total_cmp(&p.0).then(p.1.cmp(&q.1)));
        for (b, idx, mut a, br) in open {
            if best.is_some_and(|best| b < best.0) {
                break;
            }
            let region = self.free_thumb_bisect(&mut a, br.x, coupled);
            let v = value(&a, true, region);
            if better(&best, v, idx) {
                best = Some((v, idx, a));
            }
        }
        best.map(|b| b.2)
    }

    /// The coarse steps of a free thumb's closing (MCP and IP, `set(a, x)`, segments 1–2):
    /// [`Ctx::sweep`] with [`Exit::Any`] up to its first step onto something, with the
    /// region clearances it met. `None`: it does not get out of what it starts in, or
    /// `give_up(x, region clearance)` at a free step.
    fn free_thumb_coarse(
        &self,
        a: &mut [f64; N_ANGLES],
        (lo, hi): (f64, f64),
        set: impl Fn(&mut [f64; N_ANGLES], f64),
        give_up: impl Fn(f64, f64) -> bool,
    ) -> Option<Coarse> {
        // As `sweep`, the object is sampled at a step only when nothing else touches:
        // each step compares `least()` with 0 alone.
        let step = |x: f64, a: &mut [f64; N_ANGLES]| {
            set(a, x);
            self.around_above(THUMB, a, (1, 3), &self.all, 0.0)
        };
        let steps = self.settings.sweep_steps.max(1);
        set(a, lo);
        let c0 = self.around(THUMB, a, (1, 3), &self.all);
        let mut start = (lo, c0.region);
        if self.is_inside(&c0) {
            start = (1..=steps).find_map(|i| {
                let x = lo + (hi - lo) * i as f64 / steps as f64;
                let c = step(x, a);
                (c.least() > 0.0).then_some((x, c.region))
            })?;
        } else if c0.least() <= 0.0 {
            return Some(Coarse::Ends {
                rests: true,
                region: c0.region,
            });
        }
        let mut prev = start;
        for i in 1..=steps {
            if give_up(prev.0, prev.1) {
                return None;
            }
            let x = start.0 + (hi - start.0) * i as f64 / steps as f64;
            let c = step(x, a);
            if c.least() <= 0.0 {
                return Some(Coarse::Within(Bracket {
                    x: (prev.0, x),
                    region: (prev.1, c.region),
                }));
            }
            prev = (x, c.region);
        }
        Some(Coarse::Ends {
            rests: false,
            region: prev.1,
        })
    }

    /// The rest of a free thumb's closing stopped within `x`: [`Ctx::rest_within`] of
    /// its MCP and IP (segments 1–2). The region clearance there.
    fn free_thumb_bisect(
        &self,
        a: &mut [f64; N_ANGLES],
        x: (f64, f64),
        set: impl Fn(&mut [f64; N_ANGLES], f64),
    ) -> f64 {
        self.rest_within(THUMB, a, x, (1, 3), &self.all, &set)
            .region
    }

    /// Bisect a closing that is free at `x.0` and touches at `x.1` (`set(a, x)` writes
    /// it) into the touch band of segments `segs`: the clearances where it rests there,
    /// or just outside it when the band is thinner than the bisection resolution (the
    /// angles are left at that rest).
    fn rest_within(
        &self,
        d: usize,
        a: &mut [f64; N_ANGLES],
        x: (f64, f64),
        segs: (usize, usize),
        which: &[usize],
        set: &impl Fn(&mut [f64; N_ANGLES], f64),
    ) -> Around {
        let eval = |x: f64, a: &mut [f64; N_ANGLES]| {
            set(a, x);
            self.around(d, a, segs, which)
        };
        let (mut lo, mut hi) = x;
        for _ in 0..self.settings.bisections {
            let m = 0.5 * (lo + hi);
            let c = eval(m, a);
            let least = c.least();
            if least > 0.0 {
                lo = m;
            } else if least <= -self.tol {
                hi = m;
            } else {
                return c;
            }
        }
        eval(lo, a)
    }

    /// Close the thumb round the tube: CMC flexion (then abduction, across the tube) until
    /// its base rests, then MCP with IP coupled until its phalanges do.
    fn wrap_thumb(&self, angles: &mut [f64; N_ANGLES]) -> Result<(), Failure> {
        let h = self.hand;
        let (lo, hi) = (h.lower_rad[THUMB], h.upper_rad[THUMB]);
        let ratio = h.dip_pip_ratio;
        angles[1] = lo[1];
        angles[2] = lo[2].max(0.0);
        angles[3] = lo[3].max(0.0);
        let all = &self.all;
        let met = self.sweep(
            THUMB,
            angles,
            (lo[1], hi[1]),
            (0, 2),
            all,
            Exit::Never,
            |a, x| a[1] = x,
        )?;
        if !met {
            let start = angles[0];
            let target = if start - lo[0] > hi[0] - start {
                lo[0]
            } else {
                hi[0]
            };
            self.sweep(
                THUMB,
                angles,
                (start, target),
                (0, 2),
                all,
                Exit::Never,
                |a, x| a[0] = x,
            )?;
        }
        self.back_off(THUMB, angles, lo[1], (2, 3), all, |a| a[1], |a, x| a[1] = x);
        let coupled = move |a: &mut [f64; N_ANGLES], x: f64| {
            a[2] = x;
            a[3] = (ratio * x).clamp(lo[3], hi[3]);
        };
        let lo2 = angles[2];
        self.sweep(
            THUMB,
            angles,
            (lo2, hi[2]),
            (1, 3),
            all,
            Exit::AvoidingRegion,
            coupled,
        )?;
        Ok(())
    }

    /// Close the thumb round the tube from the open abduction that keeps it farthest from
    /// the tube; when it does not then reach round the tube's far side (a large tube in a
    /// small hand, where the farthest abduction is the adducted one), from the fully
    /// abducted and then the fully adducted thumb, keeping the first that opposes (else
    /// the first that closed). `index`: the index finger's angles (a pinch's reference).
    fn oppose_thumb(
        &self,
        t: &mut [f64; N_ANGLES],
        index: &[f64; N_ANGLES],
    ) -> Result<(), Failure> {
        let (lo, hi) = (self.hand.lower_rad[THUMB][0], self.hand.upper_rad[THUMB][0]);
        let s = self.settings;
        let mut first: Option<Result<[f64; N_ANGLES], Failure>> = None;
        for abd in [self.open_thumb_abduction(), hi, lo] {
            let mut a = *t;
            a[0] = abd;
            let r = self.wrap_thumb(&mut a).map(|()| a);
            if let Ok(a) = r {
                if thumb_round(self, &a, index) >= s.opposition_min_rad
                    && a[2] + a[3] >= s.thumb_min_flex_rad
                {
                    *t = a;
                    return Ok(());
                }
            }
            first.get_or_insert(r);
            if self.kind == GraspType::Hook {
                break;
            }
        }
        match first {
            Some(Ok(a)) => {
                *t = a;
                Ok(())
            }
            Some(Err(f)) => {
                t[0] = self.open_thumb_abduction();
                Err(f)
            }
            None => Ok(()),
        }
    }

    /// The thumb abduction that keeps the extended thumb farthest from the tube, so that
    /// it can then close round it.
    fn open_thumb_abduction(&self) -> f64 {
        let h = self.hand;
        let steps = self.settings.sweep_steps;
        let mut best = (f64::NEG_INFINITY, 0.0);
        for i in 0..=steps {
            let abd = h.lower_rad[THUMB][0]
                + (h.upper_rad[THUMB][0] - h.lower_rad[THUMB][0]) * i as f64 / steps as f64;
            let a = [
                abd,
                h.lower_rad[THUMB][1],
                h.lower_rad[THUMB][2].max(0.0),
                h.lower_rad[THUMB][3].max(0.0),
            ];
            // The farthest: exact values.
            let c = self.region_clearance(THUMB, &a, (0, 3), &self.all, f64::INFINITY);
            if c > best.0 {
                best = (c, abd);
            }
        }
        best.1
    }

    /// The pinch thumb: for a grid of CMC abductions and flexions, close MCP and IP
    /// (coupled) until the thumb rests, and keep the posture whose distal phalanx touches
    /// the part farthest round it from the index tip `opposite`.
    fn pinch_thumb(&self, a: &mut [f64; N_ANGLES], opposite: V3) -> Result<(), Failure> {
        let h = self.hand;
        let (lo, hi) = (h.lower_rad[THUMB], h.upper_rad[THUMB]);
        let ratio = h.dip_pip_ratio;
        let n = self.settings.sweep_steps / 2;
        let cap = *self.nearest_capsule(opposite);
        let mut best: Option<(f64, [f64; N_ANGLES])> = None;
        for i in 0..=n {
            for j in 0..=n {
                let abd = lo[0] + (hi[0] - lo[0]) * i as f64 / n as f64;
                let flex = lo[1] + (hi[1] - lo[1]) * j as f64 / n as f64;
                let mut t = [abd, flex, lo[2].max(0.0), lo[3].max(0.0)];
                let coupled = |a: &mut [f64; N_ANGLES], x: f64| {
                    a[2] = x;
                    a[3] = (ratio * x).clamp(lo[3], hi[3]);
                };
                let from = t[2];
                if !matches!(
                    self.sweep(
                        THUMB,
                        &mut t,
                        (from, hi[2]),
                        (0, 3),
                        &self.all,
                        Exit::Never,
                        coupled
                    ),
                    Ok(true)
                ) {
                    continue;
                }
                let distal = self.world_segments(THUMB, &t)[2];
                let (r, all) = (h.radii_m[THUMB][2], &self.all);
                if clearance_below(&distal, r, &self.region_caps, all, 0.0) > 0.0 {
                    continue;
                }
                let ang = angles_round(&cap, &[opposite, distal[1]]);
                let apart = wrapped(ang[1] - ang[0]).abs();
                if best.is_none_or(|b| apart > b.0) {
                    best = Some((apart, t));
                }
            }
        }
        let (_, t) = best.ok_or(Failure::NeverTouched(THUMB))?;
        *a = t;
        Ok(())
    }

    /// The side thumb: for a grid of CMC abductions and MCP flexions (IP straight), swing
    /// the CMC flexion until the thumb rests, and keep the resting posture whose
    /// phalanges lie most parallel to the tube axis.
    fn side_thumb(&self, a: &mut [f64; N_ANGLES]) -> Result<(), Failure> {
        let h = self.hand;
        let (lo, hi) = (h.lower_rad[THUMB], h.upper_rad[THUMB]);
        let steps = self.settings.sweep_steps;
        let mut best: Option<(f64, [f64; N_ANGLES])> = None;
        let mut last = Failure::NeverTouched(THUMB);
        for i in 0..=steps {
            let abd = lo[0] + (hi[0] - lo[0]) * i as f64 / steps as f64;
            for j in 0..=steps / 2 {
                let mcp = lo[2] + (hi[2] - lo[2]) * j as f64 / (steps / 2) as f64;
                let mut t = [abd, lo[1], mcp, lo[3].max(0.0)];
                match self.sweep(
                    THUMB,
                    &mut t,
                    (lo[1], hi[1]),
                    (0, 3),
                    &self.all,
                    Exit::Never,
                    |a, x| a[1] = x,
                ) {
                    Ok(true) if self.region_clearance(THUMB, &t, (0, 3), &self.all, 0.0) <= 0.0 => {
                        let score = self.thumb_alignment(&t);
                        if best.is_none_or(|b| score > b.0) {
                            best = Some((score, t));
                        }
                    }
                    Ok(_) => {}
                    Err(e) => last = e,
                }
            }
        }
        match best {
            Some((score, t)) if score >= self.settings.side_thumb_max_angle_rad.cos() => {
                *a = t;
                Ok(())
            }
            Some(_) => Err(Failure::ThumbNotParallel),
            None => Err(last),
        }
    }

    /// |cos| of the angle between the thumb's phalanges and the tube axis.
    fn thumb_alignment(&self, t: &[f64; N_ANGLES]) -> f64 {
        let s = self.world_segments(THUMB, t);
        let f = along(self.region, 0.5);
        dot(normalize(sub(s[2][1], s[1][0])), f.tangent).abs()
    }

    /// The region capsule nearest to a point.
    fn nearest_capsule(&self, p: V3) -> &RegionCapsule {
        let mut best = (f64::INFINITY, &self.region[0]);
        for c in self.region {
            let d = segment_distance(p, p, c.a, c.b).distance - c.radius_m;
            if d < best.0 {
                best = (d, c);
            }
        }
        best.1
    }
}

/// A free thumb's closing after its coarse steps ([`Ctx::free_thumb_coarse`]).
enum Coarse {
    /// Its end: resting (or at its limits when not `rests`), with the region clearance.
    Ends { rests: bool, region: f64 },
    /// Stopped within a step, to bisect.
    Within(Bracket),
}

/// A coarse step of MCP `x` (free, onto something) and the region clearances at both ends.
struct Bracket {
    x: (f64, f64),
    region: (f64, f64),
}

/// Bisections of a free finger's curl (see [`Ctx::curl_free`]).
const FREE_CURL_BISECTIONS: usize = 6;

/// How far (0 open, 1 at its limits) the free curl of [`Ctx::curl_free`] has taken
/// digit `d` at `a`: its PIP's share of its upper limit.
fn curl_amount(h: &Hand, d: usize, a: &[f64; N_ANGLES]) -> f64 {
    if h.upper_rad[d][2] > 0.0 {
        (a[2] / h.upper_rad[d][2]).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Angles (rad) of points round the axis of capsule `c`, in the plane across it.
fn angles_round(c: &RegionCapsule, pts: &[V3]) -> Vec<f64> {
    let t = normalize(sub(c.b, c.a));
    let n0 = reference_normal(t, [0.0; 3]);
    let b0 = cross(t, n0);
    pts.iter()
        .map(|p| {
            let q = sub(*p, c.a);
            dot(q, b0).atan2(dot(q, n0))
        })
        .collect()
}

/// Wrap an angle difference into (−π, π].
fn wrapped(d: f64) -> f64 {
    let mut x = d % (2.0 * PI);
    if x > PI {
        x -= 2.0 * PI;
    } else if x <= -PI {
        x += 2.0 * PI;
    }
    x
}

/// The winding angle of a polyline round the axis of `c`: the sum of its wrapped turns.
pub fn winding_round(c: &RegionCapsule, pts: &[V3]) -> f64 {
    let ang = angles_round(c, pts);
    ang.windows(2)
        .map(|w| wrapped(w[1] - w[0]))
        .sum::<f64>()
        .abs()
}

// --------------------------------------------------------------------------------------
// One wrist pose
// --------------------------------------------------------------------------------------

/// The digits' roles for one grasp type.
struct Roles {
    kind: GraspType,
    /// Fingers (1..5) that close round the region.
    wrap: [bool; N_DIGITS],
    /// Digits that must touch the region (explicit selection, or the pinch pair).
    required: [bool; N_DIGITS],
    /// Fingers that would wrap in a grasp of this type: the selected ones (the index
    /// alone for a pinch). The score counts those that found no room as not winding.
    wanted: [bool; N_DIGITS],
    thumb_closes: bool,
    /// A hook's free thumb is left open in the search and closed on the returned pose
    /// only ([`SearchSettings::defer_hook_thumb`]): its capsules neither fail nor score
    /// a pose.
    thumb_deferred: bool,
}

/// One wrist pose, start to end: [`place_hand`] (pose set-up), [`set_up`] (roles),
/// [`close_digits`] (digit closing), [`judge`] (measures and acceptance), then the
/// score. `report_failure`: measure a failing pose in full and close all its fingers
/// (the first pose, shown when every pose fails).
#[allow(clippy::too_many_arguments)]
fn try_posture(
    hand: &Hand,
    region: &[RegionCapsule],
    obstacle: Option<&Sdf>,
    p: &GraspParams,
    s: &SearchSettings,
    kind: GraspType,
    w: [f64; N_WRIST],
    report_failure: bool,
) -> Result<GraspOutcome, Box<(Failure, GraspOutcome)>> {
    let (mut ctx, mut angles) = place_hand(hand, region, obstacle, p, s, kind, &w);
    let (mut roles, mut failure) = set_up(&ctx, p, kind, &angles);
    if failure.is_none() {
        failure = close_digits(&mut ctx, p, &mut roles, &mut angles, !report_failure).err();
    }
    hand.clamp(&mut angles);
    let mut o = GraspOutcome {
        wrist: ctx.wrist,
        angles,
        wrist_params: w,
        grasp_type: kind,
        ..GraspOutcome::empty()
    };
    let failure = match failure {
        Some(f) if !report_failure => Some(f),
        f => {
            let verdict = judge(&ctx, p, &roles, &mut o);
            f.or(verdict)
        }
    };
    match failure {
        Some(f) => {
            o.failure = Some(f);
            Err(Box::new((f, o)))
        }
        None => {
            o.success = true;
            o.score = score(&ctx, &roles, &o);
            Ok(o)
        }
    }
}

/// Pose set-up: the wrist pose for sample `w`, the posed palm, and the open digits
/// (abduction from the spread: index +spread, middle 0, ring −spread, little −2 spread;
/// every flexion 0).
fn place_hand<'a>(
    hand: &'a Hand,
    region: &'a [RegionCapsule],
    obstacle: Option<&'a Sdf>,
    p: &GraspParams,
    s: &'a SearchSettings,
    kind: GraspType,
    w: &[f64; N_WRIST],
) -> (Ctx<'a>, [[f64; N_ANGLES]; N_DIGITS]) {
    let wrist = wrist_pose(hand, region, p, kind, w, s);
    let palm_world: Vec<([V3; 2], f64)> = hand
        .palm_segments()
        .into_iter()
        .map(|(sg, r)| ([wrist.apply(sg[0]), wrist.apply(sg[1])], r))
        .collect();
    let palm_caps: Vec<Cap> = palm_world.iter().map(|&(sg, r)| Cap::new(sg, r)).collect();
    let ctx = Ctx {
        hand,
        region,
        obstacle,
        all: (0..region.len()).collect(),
        wrist,
        region_caps: Cap::of_region(region),
        palm_ball: Ball::round(&palm_caps),
        palm_caps,
        palm_world,
        closed: Vec::with_capacity(N_DIGITS - 1),
        tol: p.tolerance_m,
        settings: s,
        kind,
        depth: w[4],
    };
    let spread = w[3];
    let mut angles = [[0.0; N_ANGLES]; N_DIGITS];
    for (d, a) in angles.iter_mut().enumerate().skip(1) {
        a[0] = (spread * (2.0 - d as f64)).clamp(hand.lower_rad[d][0], hand.upper_rad[d][0]);
    }
    (ctx, angles)
}

/// Acceptance: every capsule's state and the realism measures into `o`, then the first
/// acceptance rule the posture breaks, if any.
fn judge(ctx: &Ctx<'_>, p: &GraspParams, roles: &Roles, o: &mut GraspOutcome) -> Option<Failure> {
    measure(ctx, roles, o);
    o.thumb_opposes = thumb_opposes(ctx, o, roles.kind);
    accept(ctx, p, roles, o)
}

/// Which digits wrap, which must touch, and whether the pose fails before closing (a
/// required finger's plane misses the region, the palm starts inside the object).
#[allow(clippy::needless_range_loop)] // digits index several parallel arrays
fn set_up(
    ctx: &Ctx<'_>,
    p: &GraspParams,
    kind: GraspType,
    angles: &[[f64; N_ANGLES]; N_DIGITS],
) -> (Roles, Option<Failure>) {
    let mut roles = Roles {
        kind,
        wrap: [false; N_DIGITS],
        required: [false; N_DIGITS],
        wanted: std::array::from_fn(|d| {
            d != THUMB && p.digits[d] && (kind != GraspType::Pinch || d == 1)
        }),
        thumb_closes: p.digits[THUMB],
        thumb_deferred: defers_thumb(ctx.settings, p, kind),
    };
    let mut failure = None;
    for d in 1..N_DIGITS {
        if !p.digits[d] || (kind == GraspType::Pinch && d != 1) {
            continue;
        }
        let meets = !ctx.candidates(d, angles[d][0]).is_empty();
        roles.wrap[d] = meets;
        roles.required[d] = !p.auto_fingers || kind == GraspType::Pinch;
        if roles.required[d] && !meets {
            failure = failure.or(Some(Failure::OffRegion(d)));
        }
    }
    if p.auto_fingers && failure.is_none() && !roles.wrap.iter().any(|&x| x) {
        failure = (1..N_DIGITS).find(|&d| p.digits[d]).map(Failure::OffRegion);
    }
    roles.required[THUMB] = p.digits[THUMB] && (!p.auto_fingers || kind == GraspType::Pinch);
    if ctx
        .palm_world
        .iter()
        .any(|(sg, r)| ctx.object_clearance(sg, *r) <= ctx.obstacle_limit())
    {
        failure = failure.or(Some(Failure::Penetration));
    }
    (roles, failure)
}

/// Whether a pose of `kind` leaves its thumb open in the search (see
/// [`SearchSettings::defer_hook_thumb`]): a closed, selected thumb that no rule of a hook
/// needs (fingers `auto`).
fn defers_thumb(s: &SearchSettings, p: &GraspParams, kind: GraspType) -> bool {
    s.defer_hook_thumb
        && kind == GraspType::Hook
        && p.digits[THUMB]
        && p.thumb == ThumbMode::Closed
        && p.auto_fingers
}

/// Close the fingers (wrapping or curling freely), then the thumb. With `fail_fast`
/// the pose fails as soon as the fingers closed so far leave too few to wind round the
/// tube; else only once every finger is closed.
#[allow(clippy::needless_range_loop)] // digits index several parallel arrays
fn close_digits(
    ctx: &mut Ctx<'_>,
    p: &GraspParams,
    roles: &mut Roles,
    angles: &mut [[f64; N_ANGLES]; N_DIGITS],
    fail_fast: bool,
) -> Result<(), Failure> {
    let mut wound = [false; N_DIGITS];
    // The wrapping fingers first, then the free ones (those that take no part, or found
    // no room): a finger's closing depends on the region, the object and the palm, not
    // on the other fingers, so the order changes no posture, but a pose that leaves too
    // few fingers winding fails before any finger curls freely.
    let mut free = [false; N_DIGITS];
    for d in 1..N_DIGITS {
        let mut a = angles[d];
        if roles.kind == GraspType::Pinch && d == 1 {
            // The index holds its pre-shape, its pad on the part.
            let pre = pinch_index(ctx.hand);
            a = [a[0], pre[1], pre[2], pre[3]];
        } else if roles.wrap[d] {
            let which = ctx.candidates(d, a[0]);
            match ctx.wrap_finger(d, &mut a, &which) {
                Ok(()) => {}
                // A finger that has no room (blocked by the object) curls freely instead,
                // unless the designer required it.
                Err(_) if !roles.required[d] => {
                    roles.wrap[d] = false;
                    free[d] = true;
                }
                Err(f) => return Err(f),
            }
        } else {
            free[d] = true;
        }
        if !free[d] {
            angles[d] = a;
            ctx.close(d, &a);
            if roles.wrap[d] {
                wound[d] = winds(&finger_report(ctx, d, &a), ctx.settings);
            }
        }
        if roles.kind != GraspType::Pinch
            && fail_fast
            && !can_still_wind(roles, ctx.settings, &wound, d)
        {
            // Fail fast: the fingers still to close, the thumb and the full report
            // cannot make up for the fingers closed so far.
            return Err(Failure::NoWrap);
        }
    }
    for d in (1..N_DIGITS).filter(|&d| free[d]) {
        let mut a = angles[d];
        ctx.curl_free(d, &mut a).map_err(|_| Failure::Penetration)?;
        angles[d] = a;
        ctx.close(d, &a);
    }
    if roles.kind != GraspType::Pinch && !can_still_wind(roles, ctx.settings, &wound, N_DIGITS - 1)
    {
        return Err(Failure::NoWrap);
    }
    if !roles.thumb_closes || roles.thumb_deferred {
        return Ok(());
    }
    let mut t = angles[THUMB];
    if roles.kind == GraspType::Pinch {
        let tip = ctx.world_segments(1, &angles[1])[2][1];
        ctx.pinch_thumb(&mut t, tip)?;
    } else if p.thumb == ThumbMode::Side {
        ctx.side_thumb(&mut t)?;
    } else {
        if roles.kind == GraspType::Hook {
            ctx.hook_thumb(&mut t, &angles[1]);
        } else {
            ctx.oppose_thumb(&mut t, &angles[1])?;
        }
    }
    angles[THUMB] = t;
    Ok(())
}

/// Whether the winding rule of [`enough_wind`] can still hold once fingers 1..=`last`
/// are closed (`wound[d]`: finger `d` winds round the tube): each wrapping finger still
/// to close is counted as winding or as curling freely, whichever helps. After the last
/// finger this is exactly [`enough_wind`] on the fingers.
fn can_still_wind(
    roles: &Roles,
    s: &SearchSettings,
    wound: &[bool; N_DIGITS],
    last: usize,
) -> bool {
    let taking = (1..=last).filter(|&d| roles.wrap[d]).count();
    let winding = (1..=last).filter(|&d| roles.wrap[d] && wound[d]).count();
    let rest = (last + 1..N_DIGITS).filter(|&d| roles.wrap[d]).count();
    (0..=rest).any(|c| winding + c >= s.min_wrapping_fingers.min(taking + c).max(1))
}

/// The winding rule: at least one taking-part finger winds round the tube, and
/// `min_wrapping_fingers` where that many took part (a pose whose fingers all found no
/// room is a fist beside the object, not a grasp). `report(d)` gives finger `d`'s measure.
fn enough_wind(roles: &Roles, s: &SearchSettings, report: impl Fn(usize) -> DigitReport) -> bool {
    let taking: Vec<usize> = (1..N_DIGITS).filter(|&d| roles.wrap[d]).collect();
    let needed = s.min_wrapping_fingers.min(taking.len()).max(1);
    taking.iter().filter(|&&d| winds(&report(d), s)).count() >= needed
}

/// Region contact, winding and ceiling of digit `d` at `a` (the measure of
/// [`DigitReport`] without the segment states). The winding runs from the base joint to
/// the tip: the end of the distal capsule, its radius past the last joint axis end.
fn finger_report(ctx: &Ctx<'_>, d: usize, a: &[f64; N_ANGLES]) -> DigitReport {
    let world = ctx.world_segments(d, a);
    let touches_region = world.iter().enumerate().any(|(k, sg)| {
        // Touching is at or below 0: exact there.
        let c = clearance_below(sg, ctx.hand.radii_m[d][k], &ctx.region_caps, &ctx.all, 0.0);
        classify(c, 0.0, ctx.tol) == Touch::Touching
    });
    let (winding_rad, ceiling_rad) = finger_shape(ctx, d, &world);
    DigitReport {
        takes_part: true,
        touches_region,
        winding_rad,
        ceiling_rad,
    }
}

/// Winding and ceiling of digit `d` posed at `world` (see [`finger_report`]).
fn finger_shape(ctx: &Ctx<'_>, d: usize, world: &[[V3; 2]; 3]) -> (f64, f64) {
    let tip = add(
        world[2][1],
        scale(
            normalize(sub(world[2][1], world[2][0])),
            ctx.hand.radii_m[d][2],
        ),
    );
    let pts = [world[0][0], world[0][1], world[1][1], tip];
    let cap = ctx.nearest_capsule(world[1][1]);
    let length: f64 = ctx.hand.lengths_m[d].iter().sum();
    let r_mean = ctx.hand.radii_m[d].iter().sum::<f64>() / 3.0;
    (winding_round(cap, &pts), length / (cap.radius_m + r_mean))
}

/// Every capsule's state, each digit's winding and contacts, the thumb's opposition and
/// the angle the region contacts surround.
fn measure(ctx: &Ctx<'_>, roles: &Roles, o: &mut GraspOutcome) {
    let mut contacts: Vec<V3> = Vec::new();
    let object_state =
        |sg: &[V3; 2], r: f64| classify(ctx.object_clearance(sg, r), 0.0, -ctx.obstacle_limit());
    let push = |sg: &[V3; 2], contacts: &mut Vec<V3>| {
        let mut best = (f64::INFINITY, [0.0; 3]);
        for c in ctx.region {
            let sd = segment_distance(sg[0], sg[1], c.a, c.b);
            if sd.distance < best.0 {
                let ps = add(sg[0], scale(sub(sg[1], sg[0]), sd.s));
                let pt = add(c.a, scale(sub(c.b, c.a), sd.t));
                let axis = normalize(sub(c.b, c.a));
                let radial = sub(ps, pt);
                best = (
                    sd.distance,
                    normalize(sub(radial, scale(axis, dot(radial, axis)))),
                );
            }
        }
        if norm(best.1) > 0.0 {
            contacts.push(best.1);
        }
    };
    let mut segs = Vec::with_capacity(ctx.palm_world.len() + 15);
    for (i, (sg, r)) in ctx.palm_world.iter().enumerate() {
        let c = clearance(sg, *r, &ctx.region_caps, &ctx.all);
        let on = classify(c, 0.0, ctx.tol);
        let st = worst(on, object_state(sg, *r));
        if on == Touch::Touching {
            push(sg, &mut contacts);
        }
        segs.push(SegmentReport {
            digit: usize::MAX,
            segment: i,
            state: st,
            on_region: on == Touch::Touching,
            clearance_m: c,
            start: sg[0],
            end: sg[1],
            radius_m: *r,
        });
    }
    let fingers: Vec<([V3; 2], f64)> = (1..N_DIGITS)
        .flat_map(|d| {
            ctx.world_segments(d, &o.angles[d])
                .into_iter()
                .enumerate()
                .map(move |(k, sg)| (sg, ctx.hand.radii_m[d][k]))
        })
        .collect();
    for d in 0..N_DIGITS {
        let world = ctx.world_segments(d, &o.angles[d]);
        let thumb_part = d == THUMB && roles.thumb_closes && roles.kind != GraspType::Hook;
        let mut rep = DigitReport {
            takes_part: roles.wrap[d] || thumb_part,
            ..DigitReport::default()
        };
        for (k, sg) in world.iter().enumerate() {
            let r = ctx.hand.radii_m[d][k];
            let c = clearance(sg, r, &ctx.region_caps, &ctx.all);
            let on = classify(c, 0.0, ctx.tol);
            let mut st = worst(on, object_state(sg, r));
            if d == THUMB {
                st = worst(
                    st,
                    classify(clearance_to(sg, r, &fingers, 0.0), 0.0, ctx.tol),
                );
            }
            if on == Touch::Touching {
                rep.touches_region = true;
                if rep.takes_part {
                    push(sg, &mut contacts);
                }
            }
            segs.push(SegmentReport {
                digit: d,
                segment: k,
                state: st,
                on_region: on == Touch::Touching,
                clearance_m: c,
                start: sg[0],
                end: sg[1],
                radius_m: r,
            });
        }
        (rep.winding_rad, rep.ceiling_rad) = finger_shape(ctx, d, &world);
        o.digits[d] = rep;
    }
    o.segments = segs;
    o.wrap_rad = surround(&contacts, ctx);
    o.thumb_opposition_rad = thumb_round(ctx, &o.angles[THUMB], &o.angles[1]);
}

/// Angle (rad) round the tube axis from the palm (pinch: the index tip, `index` its
/// angles) to the tip of the thumb at `thumb`.
fn thumb_round(ctx: &Ctx<'_>, thumb: &[f64; N_ANGLES], index: &[f64; N_ANGLES]) -> f64 {
    let tip = ctx.world_segments(THUMB, thumb)[2][1];
    let cap = ctx.nearest_capsule(tip);
    let reference = if ctx.kind == GraspType::Pinch {
        ctx.world_segments(1, index)[2][1]
    } else {
        let g = grip_point(
            ctx.hand,
            ctx.kind,
            ctx.depth,
            cap.radius_m,
            ctx.tol,
            ctx.settings,
        );
        ctx.wrist.apply(ctx.hand.mirrored([g[0], g[1], 0.0]))
    };
    let ang = angles_round(cap, &[reference, tip]);
    wrapped(ang[1] - ang[0]).abs()
}

/// The worse of two states (inside over touching over outside).
fn worst(a: Touch, b: Touch) -> Touch {
    if a as i8 >= b as i8 {
        a
    } else {
        b
    }
}

/// The largest angle round the tube axis not covered by a gap between contacts.
fn surround(dirs: &[V3], ctx: &Ctx<'_>) -> f64 {
    if dirs.len() < 2 {
        return 0.0;
    }
    let f = along(ctx.region, 0.5);
    let n0 = reference_normal(f.tangent, [0.0; 3]);
    let b0 = cross(f.tangent, n0);
    let mut ang: Vec<f64> = dirs
        .iter()
        .map(|v| dot(*v, b0).atan2(dot(*v, n0)))
        .collect();
    ang.sort_by(|a, b| a.total_cmp(b));
    let mut gap: f64 = ang[0] + 2.0 * PI - ang[ang.len() - 1];
    for w in ang.windows(2) {
        gap = gap.max(w[1] - w[0]);
    }
    2.0 * PI - gap
}

/// A finger winds round the tube: it touches the region and its winding reaches the
/// settings' fraction of its ceiling (capped at a half-turn).
fn winds(r: &DigitReport, s: &SearchSettings) -> bool {
    r.touches_region && r.winding_rad >= (s.wrap_fraction * r.ceiling_rad).min(PI)
}

/// Power: the tip a quarter-turn round the tube from the palm, MCP + IP flexed, resting
/// on something. Pinch: the distal pad on the part, facing the index tip across it.
fn thumb_opposes(ctx: &Ctx<'_>, o: &GraspOutcome, kind: GraspType) -> bool {
    let s = ctx.settings;
    let t = &o.angles[THUMB];
    if kind == GraspType::Pinch {
        let pad = o
            .segments
            .iter()
            .any(|sg| sg.digit == THUMB && sg.segment == 2 && sg.on_region);
        return pad && o.thumb_opposition_rad >= s.pinch_opposition_min_rad;
    }
    let rests = o
        .segments
        .iter()
        .any(|sg| sg.digit == THUMB && sg.state == Touch::Touching);
    o.thumb_opposition_rad >= s.opposition_min_rad && t[2] + t[3] >= s.thumb_min_flex_rad && rests
}

/// The first acceptance rule the posture breaks, if any.
fn accept(ctx: &Ctx<'_>, p: &GraspParams, roles: &Roles, o: &GraspOutcome) -> Option<Failure> {
    let s = ctx.settings;
    if o.segments
        .iter()
        .any(|sg| sg.state == Touch::Inside && !(roles.thumb_deferred && sg.digit == THUMB))
    {
        return Some(Failure::Penetration);
    }
    for d in (0..N_DIGITS).filter(|&d| roles.required[d]) {
        if !o.digits[d].touches_region {
            return Some(Failure::NeverTouched(d));
        }
    }
    if roles.kind == GraspType::Pinch {
        return (!o.thumb_opposes).then_some(Failure::ThumbNotOpposed);
    }
    // A hook holds the tube from one side (its contacts span less than a half-turn); a
    // power grasp's palm, fingers and thumb surround it.
    // A power grasp's palm, fingers and thumb surround it — or the fingers do by
    // themselves: `min_wrapping_fingers` finger loops of more than a half-turn round a
    // thin bar held off the palm enclose it, with the thumb pressing over them.
    let enclosing = (1..N_DIGITS)
        .filter(|&d| roles.wrap[d] && o.digits[d].touches_region && o.digits[d].winding_rad > PI)
        .count();
    let surrounds = roles.kind != GraspType::Power
        || o.wrap_rad >= s.min_wrap_rad
        || enclosing >= s.min_wrapping_fingers;
    if !enough_wind(roles, s, |d| o.digits[d]) || !surrounds {
        return Some(Failure::NoWrap);
    }
    if !roles.thumb_closes {
        return None;
    }
    match (p.thumb, roles.kind) {
        (ThumbMode::Side, _)
            if ctx.thumb_alignment(&o.angles[THUMB]) < s.side_thumb_max_angle_rad.cos() =>
        {
            Some(Failure::ThumbNotParallel)
        }
        (ThumbMode::Closed, GraspType::Power) if !o.thumb_opposes => Some(Failure::ThumbNotOpposed),
        _ => None,
    }
}

/// The realism score of an accepted posture (see [`RealismScore`]).
fn score(ctx: &Ctx<'_>, roles: &Roles, o: &GraspOutcome) -> RealismScore {
    let (s, h) = (ctx.settings, ctx.hand);
    // Over the fingers the grasp type wants: one that found no room counts as 0, so two
    // fingers through a handle's opening score above one.
    let wanted: Vec<usize> = (1..N_DIGITS).filter(|&d| roles.wanted[d]).collect();
    let winding = wanted
        .iter()
        .filter(|&&d| roles.wrap[d])
        .map(|&d| (o.digits[d].winding_rad / (0.85 * o.digits[d].ceiling_rad)).min(1.0))
        .sum::<f64>()
        / wanted.len().max(1) as f64;
    let parts: Vec<usize> = (0..N_DIGITS).filter(|&d| o.digits[d].takes_part).collect();
    let contacts = parts
        .iter()
        .filter(|&&d| o.digits[d].touches_region)
        .count() as f64
        / parts.len().max(1) as f64;
    let thumb = if !roles.thumb_closes {
        0.5
    } else {
        match roles.kind {
            GraspType::Hook => 0.5,
            GraspType::Pinch => (o.thumb_opposition_rad / PI).min(1.0),
            _ if o
                .segments
                .iter()
                .any(|sg| sg.digit == THUMB && sg.state == Touch::Touching) =>
            {
                (o.thumb_opposition_rad / (0.75 * PI)).min(1.0)
            }
            _ => 0.0,
        }
    };
    let mut strain = 0.0;
    let mut n = 0.0f64;
    let first = usize::from(roles.thumb_deferred);
    for d in first..N_DIGITS {
        for k in 1..N_ANGLES {
            let half = 0.5 * (h.upper_rad[d][k] - h.lower_rad[d][k]);
            if half > 0.0 {
                let u = (o.angles[d][k] - 0.5 * (h.upper_rad[d][k] + h.lower_rad[d][k])) / half;
                strain += u.powi(4);
                n += 1.0;
            }
        }
    }
    let joints = 1.0 - strain / n.max(1.0);
    let tilt = o.wrist_params[2] / (0.5 * PI);
    let pos = 2.0 * (o.wrist_params[0] - 0.5);
    let wrist = 0.5 * ((1.0 - tilt * tilt).max(0.0) + (1.0 - pos * pos).max(0.0));
    let wt = s.weights;
    let total = wt.winding * winding
        + wt.contacts * contacts
        + wt.thumb * thumb
        + wt.joints * joints
        + wt.wrist * wrist;
    RealismScore {
        total,
        winding,
        contacts,
        thumb,
        joints,
        wrist,
    }
}

// --------------------------------------------------------------------------------------
// The search
// --------------------------------------------------------------------------------------

/// Check a region: at least one capsule, finite points, positive finite radii.
pub fn validate_region(region: &[RegionCapsule]) -> Result<(), GraspError> {
    for (index, c) in region.iter().enumerate() {
        let finite =
            c.a.iter()
                .chain(c.b.iter())
                .all(|x| x.is_finite() && x.abs() < 1e6);
        if !finite {
            return Err(GraspError::Region {
                index,
                why: "points must be finite and within 1000 km".into(),
            });
        }
        if !(c.radius_m.is_finite() && c.radius_m > 0.0) {
            return Err(GraspError::Region {
                index,
                why: format!("radius must be positive, got {}", c.radius_m),
            });
        }
    }
    Ok(())
}

/// The grasp types a search tries, and the depth range of each.
fn types_for(
    p: &GraspParams,
    region: &[RegionCapsule],
    s: &SearchSettings,
) -> Vec<(GraspType, Range)> {
    let mean_r = region.iter().map(|c| c.radius_m).sum::<f64>() / region.len().max(1) as f64;
    let kind = match p.grasp_type {
        GraspType::Auto if mean_r <= s.pinch_max_radius_m => GraspType::Pinch,
        k => k,
    };
    match kind {
        GraspType::Auto => match p.depth {
            Some(d) => vec![(GraspType::Power, d), (GraspType::Hook, d)],
            // Power 0–0.1: deeper towards the hook position the fingers wind less (a
            // scan on free bars lost up to 0.15 of the ceiling at 0.3).
            None => vec![
                (GraspType::Power, Range { lo: 0.0, hi: 0.1 }),
                (GraspType::Hook, Range { lo: 0.8, hi: 1.0 }),
            ],
        },
        GraspType::Power => vec![(kind, p.depth.unwrap_or(Range { lo: 0.0, hi: 0.1 }))],
        GraspType::Hook => vec![(kind, p.depth.unwrap_or(Range { lo: 0.8, hi: 1.0 }))],
        GraspType::Pinch => vec![(kind, Range::fixed(0.0))],
    }
}

/// Run the search. Invalid parameters or regions are refused with a [`GraspError`].
pub fn grasp(
    hand: &Hand,
    region: &[RegionCapsule],
    obstacle: Option<&Sdf>,
    params: &GraspParams,
    settings: &SearchSettings,
) -> Result<GraspOutcome, GraspError> {
    params.validate()?;
    validate_region(region)?;
    Ok(search(hand, region, obstacle, params, settings))
}

fn search(
    hand: &Hand,
    region: &[RegionCapsule],
    obstacle: Option<&Sdf>,
    p: &GraspParams,
    s: &SearchSettings,
) -> GraspOutcome {
    if region.is_empty() {
        return GraspOutcome {
            failure: Some(Failure::EmptyRegion),
            ..GraspOutcome::empty()
        };
    }
    let n = p.max_postures.max(1);
    let mut run = Run {
        tally: Vec::new(),
        accepted: Vec::new(),
        thumbs: Vec::new(),
        good: false,
        tried: 0,
        first: None,
        missed: 0,
        preferred_failed: 0,
    };
    // Auto tries power and hook poses side by side and keeps the power grasps when there
    // are any: a power grasp where the palm and fingers fit round the tube, else a hook.
    let types = types_for(p, region, s);
    // A seeded search keeps half its poses for the centre-first order below.
    let first_budget = if p.seed == 0 { n } else { n.div_ceil(2) };
    run.poses(hand, region, obstacle, p, s, &types, n, first_budget);
    if p.seed != 0 && !run.accepted.iter().any(|o| full_wrap(o, p, s)) {
        // The seed's order found no pose with enough fingers round the tube (a large
        // hand at a small handle, where few wrist poses fit): try the centre-first order
        // too, so a seeded grasp is as believable as the default one.
        let centred = GraspParams {
            seed: 0,
            ..p.clone()
        };
        let rest = n.saturating_sub(run.tried);
        if rest > 0 {
            run.poses(hand, region, obstacle, &centred, s, &types, n, rest);
        }
    }
    if let Some(&(first, _)) = types.first() {
        if run.accepted.iter().any(|o| o.grasp_type == first) {
            let keep: Vec<bool> = run.accepted.iter().map(|o| o.grasp_type == first).collect();
            let mut i = 0;
            run.thumbs.retain(|_| {
                i += 1;
                keep[i - 1]
            });
            run.accepted.retain(|o| o.grasp_type == first);
        }
    }
    if run.accepted.is_empty() && p.grasp_type == GraspType::Auto && p.auto_fingers {
        // No room for a wrap round this part (a tea cup's small handle): pinch it.
        let pinch = [(GraspType::Pinch, Range::fixed(0.0))];
        let m = (n / 4).max(1);
        run.poses(hand, region, obstacle, p, s, &pinch, m, m);
    }
    let tried = run.tried;
    let mut accepted = run.accepted;
    let mut thumbs = run.thumbs;
    if accepted.is_empty() {
        let mut out = run.first.unwrap_or_else(GraspOutcome::empty);
        out.success = false;
        out.failure = run.tally.iter().max_by_key(|e| e.1).map(|e| e.0);
        out.postures_tried = tried;
        return out;
    }
    let n_accepted = accepted.len();
    let mut st = p.seed ^ 0xA5A5_A5A5_5A5A_5A5A;
    while !accepted.is_empty() {
        let pick = choose(&accepted, p, s, &mut st);
        let o = accepted.swap_remove(pick);
        // A good hook's thumb was rested when it was found.
        let rested = match thumbs.swap_remove(pick) {
            Thumb::Final => Some(o),
            Thumb::Rested(r) => r.map(|b| *b),
            Thumb::Open if rests_thumb(p, o.grasp_type) => {
                rest_free_thumb(hand, region, obstacle, p, s, o)
            }
            Thumb::Open => Some(o),
        };
        // Neither thumb fits this pose: the next one.
        let Some(mut o) = rested else {
            continue;
        };
        o.postures_tried = tried;
        o.accepted = n_accepted;
        return o;
    }
    // No accepted hook takes a thumb without it entering something (not met on the
    // benchmarks): search again closing every hook's thumb in the search.
    let closing = SearchSettings {
        defer_hook_thumb: false,
        ..*s
    };
    search(hand, region, obstacle, p, &closing)
}

/// Whether the returned pose of `kind` has its free thumb rested ([`rest_free_thumb`]):
/// a hook's closed, selected thumb.
fn rests_thumb(p: &GraspParams, kind: GraspType) -> bool {
    kind == GraspType::Hook && p.digits[THUMB] && p.thumb == ThumbMode::Closed
}

/// Whether a rested free thumb looks like a person's in a hook: curled at least
/// `free_thumb_min_curl_rad` (MCP + IP), and resting on the handle or curled past
/// `free_thumb_curled_rad`; not lying straight along the cup.
fn thumb_rests_well(o: &GraspOutcome, s: &SearchSettings) -> bool {
    let t = &o.angles[THUMB];
    let curl = t[2] + t[3];
    let on_handle = o
        .segments
        .iter()
        .any(|sg| sg.digit == THUMB && sg.on_region);
    curl >= s.free_thumb_min_curl_rad && (on_handle || curl >= s.free_thumb_curled_rad)
}

/// The accepted pose returned: the best (ties to the first found, the centre of the
/// ranges first), or with a non-zero seed one drawn (from `st`) among those scoring
/// within `pick_margin` of the best.
fn choose(accepted: &[GraspOutcome], p: &GraspParams, s: &SearchSettings, st: &mut u64) -> usize {
    let best = accepted
        .iter()
        .map(|o| o.score.total)
        .fold(f64::NEG_INFINITY, f64::max);
    if p.seed == 0 {
        return (0..accepted.len())
            .find(|&i| accepted[i].score.total == best)
            .unwrap_or(0);
    }
    let good: Vec<usize> = (0..accepted.len())
        .filter(|&i| accepted[i].score.total >= best - s.pick_margin)
        .collect();
    good[(splitmix(st) % good.len() as u64) as usize]
}

/// The returned hook's free thumb rests as a person's does ([`Ctx::free_thumb`]),
/// instead of where the opposing closing left it (often straight along the body). Done
/// once, on the chosen pose only: the thumb takes no part in a hook's acceptance or
/// score, so it need not be done for every pose tried. The pose is measured and judged
/// again; if the new thumb breaks a rule, the old one stays.
fn rest_free_thumb(
    hand: &Hand,
    region: &[RegionCapsule],
    obstacle: Option<&Sdf>,
    p: &GraspParams,
    s: &SearchSettings,
    o: GraspOutcome,
) -> Option<GraspOutcome> {
    // The free thumb's closings take coarser steps (see `free_thumb_sweep_steps`).
    let coarse = SearchSettings {
        sweep_steps: s.free_thumb_sweep_steps,
        ..*s
    };
    let (mut ctx, open) = place_hand(
        hand,
        region,
        obstacle,
        p,
        &coarse,
        o.grasp_type,
        &o.wrist_params,
    );
    let (mut roles, _) = set_up(&ctx, p, o.grasp_type, &open);
    // Searched with the thumb left open: the thumb closed here is judged.
    let deferred = roles.thumb_deferred;
    roles.thumb_deferred = false;
    for d in 1..N_DIGITS {
        roles.wrap[d] = o.digits[d].takes_part;
        ctx.close(d, &o.angles[d]);
    }
    let judged = |ctx: &Ctx<'_>, thumb: [f64; N_ANGLES]| {
        let mut angles = o.angles;
        angles[THUMB] = thumb;
        hand.clamp(&mut angles);
        let mut new = GraspOutcome {
            angles,
            segments: Vec::new(),
            ..o.clone()
        };
        if judge(ctx, p, &roles, &mut new).is_some() {
            return None;
        }
        new.score = score(ctx, &roles, &new);
        Some(new)
    };
    if let Some(new) = ctx.free_thumb().and_then(|t| judged(&ctx, t)) {
        return Some(new);
    }
    if !deferred {
        return Some(o);
    }
    // The thumb as the search closes it for a hook, at the search's own steps.
    ctx.settings = s;
    let mut t = open[THUMB];
    ctx.hook_thumb(&mut t, &o.angles[1]);
    judged(&ctx, t)
}

/// An accepted pose's free thumb ([`rest_free_thumb`]).
enum Thumb {
    /// Not rested yet (rested if the pose is returned and [`rests_thumb`]).
    Open,
    /// Rested: the accepted pose is the one to return.
    Final,
    /// Rested, not well enough to end the search: the pose to return if it is chosen
    /// (None: no thumb fits it).
    Rested(Option<Box<GraspOutcome>>),
}

/// The state of one search: failures by reason, accepted poses, poses tried, and the
/// first pose's full report (shown when every pose fails).
struct Run {
    tally: Vec<(Failure, usize)>,
    accepted: Vec<GraspOutcome>,
    /// Each accepted pose's free thumb, if it was rested already.
    thumbs: Vec<Thumb>,
    /// A good pose ([`SearchSettings::good_score`]) is among the accepted ones.
    good: bool,
    tried: usize,
    first: Option<GraspOutcome>,
    /// Samples on which the preferred type failed while a fallback was accepted.
    missed: usize,
    /// Samples on which the preferred type was tried and failed.
    preferred_failed: usize,
}

impl Run {
    /// Try the first of `n` wrist samples (the dichotomy order of `n`) of each grasp type
    /// in `types`, until enough poses are accepted or `limit` poses were tried.
    #[allow(clippy::too_many_arguments)]
    fn poses(
        &mut self,
        hand: &Hand,
        region: &[RegionCapsule],
        obstacle: Option<&Sdf>,
        p: &GraspParams,
        s: &SearchSettings,
        types: &[(GraspType, Range)],
        n: usize,
        limit: usize,
    ) {
        let budget = self.tried + limit;
        // The preferred type waits (see `SearchSettings::preferred_waits`) at most while
        // the first half of this budget is tried.
        let wait_until = self.tried + limit / 2;
        let gather = norm(p.toward) > 0.0;
        // Samples on which the preferred type (auto: power) failed while a fallback
        // (hook) was accepted; at `preferred_patience` the preferred type is given up.
        for k in 0..n {
            let mut u = sample(k, p.seed, n);
            u[1] = roll_fraction(u[1], gather);
            let given_up = types.len() > 1 && self.missed >= s.preferred_patience;
            // Failed on its first samples, with no fallback accepted yet: the preferred
            // type waits while the fallback is looked for.
            let waiting = s.preferred_waits
                && types.len() > 1
                && self.accepted.is_empty()
                && self.preferred_failed >= s.preferred_patience
                && self.tried < wait_until;
            let mut preferred_ok = false;
            for (i, &(kind, depth)) in types.iter().enumerate() {
                if i == 0 && (given_up || waiting) {
                    continue;
                }
                let dims = [p.position, p.roll_rad, p.tilt_rad, p.spread_rad, depth];
                let w: [f64; N_WRIST] = std::array::from_fn(|j| {
                    if dims[j].is_range() {
                        dims[j].at(u[j])
                    } else {
                        dims[j].lo
                    }
                });
                self.tried += 1;
                match try_posture(hand, region, obstacle, p, s, kind, w, self.first.is_none()) {
                    Ok(mut o) => {
                        let preferred = o.grasp_type == types[0].0;
                        preferred_ok |= preferred;
                        let excellent =
                            preferred && p.seed == 0 && o.score.total >= s.excellent_score;
                        let mut thumb = Thumb::Open;
                        if o.grasp_type == GraspType::Hook
                            && o.score.total >= s.good_score
                            && full_wrap(&o, p, s)
                        {
                            // A good hook ends the search if its free thumb rests as a
                            // person's does (rested now, once: it is returned).
                            self.good |= if rests_thumb(p, o.grasp_type) {
                                match rest_free_thumb(hand, region, obstacle, p, s, o.clone()) {
                                    Some(r) if thumb_rests_well(&r, s) => {
                                        o = r;
                                        thumb = Thumb::Final;
                                        true
                                    }
                                    // Kept: the pose may still be returned.
                                    r => {
                                        thumb = Thumb::Rested(r.map(Box::new));
                                        false
                                    }
                                }
                            } else {
                                true
                            };
                        }
                        self.accepted.push(o);
                        self.thumbs.push(thumb);
                        if excellent || self.enough(p, s, types[0].0, k, given_up) {
                            return;
                        }
                    }
                    Err(boxed) => {
                        let (f, o) = *boxed;
                        if i == 0 {
                            self.preferred_failed += 1;
                        }
                        match self.tally.iter_mut().find(|e| e.0 == f) {
                            Some(e) => e.1 += 1,
                            None => self.tally.push((f, 1)),
                        }
                        if self.first.is_none() {
                            self.first = Some(o);
                        }
                    }
                }
            }
            let fallback = self.accepted.iter().any(|a| a.grasp_type != types[0].0);
            if !preferred_ok
                && fallback
                && !self.accepted.iter().any(|a| a.grasp_type == types[0].0)
            {
                self.missed += 1;
                // Given up now: a good fallback already in hand ends the search.
                let given_up = types.len() > 1 && self.missed >= s.preferred_patience;
                if given_up && self.enough(p, s, types[0].0, k, given_up) {
                    return;
                }
            }
            if self.tried >= budget {
                return;
            }
        }
    }
}

impl Run {
    /// Whether the poses accepted by sample `k` end the search: a good pose
    /// ([`SearchSettings::good_score`]) of the type to return, or `candidates` poses,
    /// one of the preferred type (or, after `2 × candidates` samples or once it was given
    /// up, of any type), one with enough fingers round the tube (or `patience` samples
    /// without one).
    fn enough(
        &self,
        p: &GraspParams,
        s: &SearchSettings,
        preferred: GraspType,
        k: usize,
        given_up: bool,
    ) -> bool {
        // A good hook is the type to return when hooks are preferred or power was given
        // up.
        if self.good && (preferred == GraspType::Hook || given_up) {
            return true;
        }
        // Enough once one of the preferred type (auto: power) is among them; fallbacks
        // alone (hooks) wait a few samples more for it, unless it was given up.
        let any_preferred = self.accepted.iter().any(|a| a.grasp_type == preferred);
        let waited = k + 1 >= 2 * s.candidates || given_up;
        // Keep looking (up to `patience` samples) while no accepted pose has
        // `min_wrapping_fingers` fingers round the tube: a large hand at a small handle
        // often finds one-finger hooks first.
        let wraps = self.accepted.iter().any(|a| full_wrap(a, p, s)) || k + 1 >= s.patience;
        self.accepted.len() >= s.candidates && (any_preferred || waited) && wraps
    }
}

/// Whether an accepted pose has `min_wrapping_fingers` fingers winding round the tube
/// (or every selected finger, when fewer are selected); a pinch always has.
fn full_wrap(o: &GraspOutcome, p: &GraspParams, s: &SearchSettings) -> bool {
    if o.grasp_type == GraspType::Pinch {
        return true;
    }
    let selected = (1..N_DIGITS).filter(|&d| p.digits[d]).count();
    let winding = (1..N_DIGITS)
        .filter(|&d| o.digits[d].takes_part && winds(&o.digits[d], s))
        .count();
    winding >= s.min_wrapping_fingers.min(selected).max(1)
}

/// One request of a batch: a hand, a region, an optional object field and parameters.
pub struct Request<'a> {
    pub hand: &'a Hand,
    pub region: &'a [RegionCapsule],
    pub obstacle: Option<&'a Sdf>,
    pub params: &'a GraspParams,
}

/// Many searches at once on all cores; the same results as one by one, in order.
pub fn grasp_many(
    requests: &[Request<'_>],
    settings: &SearchSettings,
) -> Vec<Result<GraspOutcome, GraspError>> {
    requests
        .par_iter()
        .map(|r| grasp(r.hand, r.region, r.obstacle, r.params, settings))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::rot_z;

    /// A hand of four straight fingers of three 40/25/20 mm phalanges along +x and a thumb,
    /// with limits wide enough to wrap a bar; enough to exercise the search without the
    /// anthropometry (which lives in Python).
    fn hand() -> Hand {
        let ys = [0.03, 0.02, 0.0, -0.02, -0.04];
        let origins: [V3; N_DIGITS] = std::array::from_fn(|d| {
            if d == THUMB {
                [0.02, 0.03, 0.0]
            } else {
                [0.09, ys[d], 0.0]
            }
        });
        let mut rotations = [Pose::IDENTITY.rot; N_DIGITS];
        rotations[THUMB] = rot_z(0.6);
        let lengths = [
            [0.045, 0.035, 0.028],
            [0.045, 0.026, 0.018],
            [0.048, 0.03, 0.019],
            [0.045, 0.028, 0.019],
            [0.038, 0.021, 0.017],
        ];
        let radii = [
            [0.016, 0.009, 0.008],
            [0.009, 0.008, 0.007],
            [0.009, 0.008, 0.007],
            [0.0085, 0.0075, 0.007],
            [0.008, 0.007, 0.006],
        ];
        let lower = [
            [-0.35, -0.35, -0.17, -0.26],
            [-0.35, -0.52, 0.0, 0.0],
            [-0.26, -0.52, 0.0, 0.0],
            [-0.26, -0.52, 0.0, 0.0],
            [-0.44, -0.52, 0.0, 0.0],
        ];
        let upper = [
            [0.79, 0.79, 1.05, 1.57],
            [0.35, 1.57, 1.92, 1.57],
            [0.26, 1.57, 1.92, 1.57],
            [0.26, 1.57, 1.92, 1.57],
            [0.44, 1.57, 1.92, 1.57],
        ];
        let palm = (1..N_DIGITS)
            .map(|d| ([[0.015, ys[d] * 0.6, 0.0], origins[d]], 0.011))
            .collect();
        Hand {
            origins_m: origins,
            rotations,
            lengths_m: lengths,
            radii_m: radii,
            lower_rad: lower,
            upper_rad: upper,
            palm_m: palm,
            mirror: false,
            dip_pip_ratio: 2.0 / 3.0,
        }
    }

    fn bar(r: f64) -> Vec<RegionCapsule> {
        vec![RegionCapsule {
            a: [0.0, 0.0, -0.1],
            b: [0.0, 0.0, 0.1],
            radius_m: r,
        }]
    }

    /// The pruned, nearest-first clearance is the plain minimum over every capsule, to
    /// the bit, for capsules near and far, overlapping or not, and for no capsules.
    #[test]
    fn pruned_clearances_are_the_plain_minimum() {
        let mut st = 17u64;
        let mut rand = || splitmix(&mut st) as f64 / u64::MAX as f64 - 0.5;
        let (mut pruned, mut floored) = (0, 0);
        for case in 0..300 {
            let count = [0, 1, 3, 12, 70][case % 5];
            let others: Vec<([V3; 2], f64)> = (0..count)
                .map(|_| {
                    let a = [rand(), rand(), rand()];
                    let b = add(a, scale([rand(), rand(), rand()], 0.3));
                    ([a, b], 0.05 * (rand() + 0.5))
                })
                .collect();
            let seg = [[rand(), rand(), rand()], [rand(), rand(), rand()]];
            let r = 0.03;
            let plain = others.iter().fold(f64::INFINITY, |best, (s, ro)| {
                best.min(segment_distance(seg[0], seg[1], s[0], s[1]).distance - (r + ro))
            });
            assert_eq!(
                clearance_to(&seg, r, &others, f64::INFINITY),
                plain,
                "case {case}"
            );
            let region: Vec<RegionCapsule> = others
                .iter()
                .map(|(s, ro)| RegionCapsule {
                    a: s[0],
                    b: s[1],
                    radius_m: *ro,
                })
                .collect();
            let which: Vec<usize> = (0..count).rev().collect();
            let caps = Cap::of_region(&region);
            assert_eq!(clearance(&seg, r, &caps, &which), plain, "case {case}");
            assert_eq!(
                clearance_to_caps(&seg, r, &caps, f64::INFINITY),
                plain,
                "case {case}"
            );
            // With a floor: exact at or below it (to the bit), above it only above it —
            // on both sides of the plain value and exactly at it.
            for floor in [-0.3, -0.05, 0.0, 0.02, 0.1, plain, f64::NEG_INFINITY] {
                for got in [
                    clearance_below(&seg, r, &caps, &which, floor),
                    clearance_to_caps(&seg, r, &caps, floor),
                    clearance_to(&seg, r, &others, floor),
                ] {
                    if plain <= floor {
                        assert_eq!(got, plain, "case {case} floor {floor}");
                    } else {
                        assert!(got > floor, "case {case} floor {floor}: {got} vs {plain}");
                        floored += (got != plain) as usize;
                    }
                }
            }
            // The ball round the capsules never claims more room than there is.
            if let Some(ball) = Ball::round(&caps) {
                assert!(ball.clearance(&seg, r) <= plain, "case {case}");
            }
            pruned += (count > 3) as usize;
        }
        assert!(pruned > 100 && floored > 100, "{pruned} {floored}");
    }

    /// Known answers of the ball round capsules: it holds each capsule whole, and its
    /// bound is the distance to its centre less its radius.
    #[test]
    fn the_ball_round_capsules_holds_them_whole() {
        let caps = [
            Cap::new([[-0.1, 0.0, 0.0], [0.1, 0.0, 0.0]], 0.01),
            Cap::new([[0.0, -0.05, 0.0], [0.0, 0.05, 0.0]], 0.02),
        ];
        let ball = Ball::round(&caps).unwrap();
        assert!(norm(ball.centre) < 1e-15);
        assert!((ball.radius - 0.11).abs() < 1e-12, "{}", ball.radius);
        // A capsule of radius 0.01 along z at x = 0.5: 0.5 − 0.11 − 0.01 from the ball,
        // 0.5 − 0.1 − 0.02 from the first capsule.
        let seg = [[0.5, 0.0, -1.0], [0.5, 0.0, 1.0]];
        assert!((ball.clearance(&seg, 0.01) - 0.38).abs() < 1e-9);
        assert!((clearance_to_caps(&seg, 0.01, &caps, f64::INFINITY) - 0.38).abs() < 1e-12);
        assert!(Ball::round(&[]).is_none());
    }

    #[test]
    fn the_first_wrist_sample_is_the_centre_of_every_range() {
        assert_eq!(sample(0, 0, 64), [0.5; N_WRIST]);
        let u = sample(5, 7, 64);
        assert!(u.iter().all(|&x| (0.0..1.0).contains(&x)));
        assert_eq!(u, sample(5, 7, 64));
        assert_ne!(u, sample(5, 8, 64));
    }

    #[test]
    fn winding_counts_the_turns_round_the_axis() {
        let c = bar(0.01)[0];
        let half: Vec<V3> = (0..=8)
            .map(|k| {
                let t = PI * k as f64 / 8.0;
                [t.cos(), t.sin(), 0.3 * k as f64]
            })
            .collect();
        assert!((winding_round(&c, &half) - PI).abs() < 1e-12);
        // Back and forth winds nothing.
        let there_and_back = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]];
        assert!(winding_round(&c, &there_and_back).abs() < 1e-12);
        assert!((wrapped(1.5 * PI) + 0.5 * PI).abs() < 1e-12);
    }

    #[test]
    fn invalid_input_is_refused_by_name() {
        let h = hand();
        let mut p = GraspParams {
            tolerance_m: -1.0,
            ..GraspParams::default()
        };
        let e = grasp(&h, &bar(0.015), None, &p, &SearchSettings::default());
        assert!(
            matches!(
                e,
                Err(GraspError::Param {
                    name: "tolerance_m",
                    ..
                })
            ),
            "{e:?}"
        );
        p.tolerance_m = 0.002;
        p.max_postures = MAX_POSTURES_LIMIT + 1;
        assert!(matches!(
            grasp(&h, &bar(0.015), None, &p, &SearchSettings::default()),
            Err(GraspError::Param {
                name: "max_postures",
                ..
            })
        ));
        p.max_postures = 8;
        let nan = [RegionCapsule {
            a: [f64::NAN, 0.0, 0.0],
            b: [0.0; 3],
            radius_m: 0.01,
        }];
        assert!(matches!(
            grasp(&h, &nan, None, &p, &SearchSettings::default()),
            Err(GraspError::Region { index: 0, .. })
        ));
        assert_eq!("hook".parse::<GraspType>(), Ok(GraspType::Hook));
        assert!("grip".parse::<GraspType>().is_err());
        assert_eq!(
            "side".parse::<ThumbMode>().map(ThumbMode::as_str),
            Ok("side")
        );
    }

    #[test]
    fn fingers_wrap_a_bar_and_nothing_is_inside() {
        let h = hand();
        let p = GraspParams {
            grasp_type: GraspType::Hook,
            ..GraspParams::default()
        };
        let o = grasp(&h, &bar(0.015), None, &p, &SearchSettings::default()).unwrap();
        assert!(o.success, "{:?}", o.failure);
        assert_eq!(o.grasp_type, GraspType::Hook);
        assert!(o.segments.iter().all(|s| s.state != Touch::Inside));
        let winding: Vec<usize> = (1..N_DIGITS)
            .filter(|&d| winds(&o.digits[d], &SearchSettings::default()))
            .collect();
        assert!(winding.len() >= 2, "{:?}", o.digits);
        // A coupled closing: every finger's DIP is at least its PIP's coupled share, or it
        // settled further onto the bar.
        for d in 1..N_DIGITS {
            assert!(
                o.angles[d][3] >= (h.dip_pip_ratio * o.angles[d][2]).min(h.upper_rad[d][3]) - 1e-9
            );
        }
        assert!(o.score.total > 0.0 && o.score.total <= 1.0);
    }

    #[test]
    fn a_far_too_thick_tube_is_not_wrapped() {
        let h = hand();
        let p = GraspParams {
            grasp_type: GraspType::Power,
            max_postures: 8,
            ..GraspParams::default()
        };
        let o = grasp(&h, &bar(0.12), None, &p, &SearchSettings::default()).unwrap();
        assert!(!o.success);
        assert_eq!(o.failure, Some(Failure::NoWrap));
        assert_eq!(o.postures_tried, 8);
    }

    /// The search's pieces on one hook pose of a 15 mm bar: centre of every range.
    fn hook_pose<'a>(
        h: &'a Hand,
        region: &'a [RegionCapsule],
        p: &GraspParams,
        s: &'a SearchSettings,
    ) -> (Ctx<'a>, [[f64; N_ANGLES]; N_DIGITS]) {
        let w = [0.5, 0.0, 0.0, 0.1, 0.9];
        place_hand(h, region, None, p, s, GraspType::Hook, &w)
    }

    #[test]
    fn pose_set_up_opens_the_digits_and_puts_the_tube_at_the_grip() {
        let (h, bar, p, s) = (
            hand(),
            bar(0.015),
            GraspParams::default(),
            SearchSettings::default(),
        );
        let (ctx, angles) = hook_pose(&h, &bar, &p, &s);
        for (d, a) in angles.iter().enumerate().skip(1) {
            let abd = (0.1 * (2.0 - d as f64)).clamp(h.lower_rad[d][0], h.upper_rad[d][0]);
            assert_eq!(*a, [abd, 0.0, 0.0, 0.0], "digit {d}");
        }
        // The tube's axis passes through the hook grip point, across the fingers.
        let g = ctx.wrist.apply(grip_point(
            &h,
            GraspType::Hook,
            0.9,
            0.015,
            p.tolerance_m,
            &s,
        ));
        assert!((g[0].hypot(g[1])) < 1e-12, "{g:?}");
        assert!(dot(ctx.wrist.rot[1], [0.0, 0.0, 1.0]).abs() > 1.0 - 1e-12);
        assert_eq!(ctx.palm_world.len(), h.palm_m.len());
        assert!(ctx.closed.is_empty());
    }

    #[test]
    fn set_up_lets_the_fingers_whose_planes_meet_the_region_take_part() {
        let (h, s) = (hand(), SearchSettings::default());
        let p = GraspParams::default();
        let long = bar(0.015);
        let (ctx, angles) = hook_pose(&h, &long, &p, &s);
        let (roles, failure) = set_up(&ctx, &p, GraspType::Hook, &angles);
        assert_eq!(failure, None);
        assert_eq!(roles.wrap, [false, true, true, true, true]);
        assert_eq!(roles.required, [false; N_DIGITS]);
        // A 6 mm stub under the index finger alone: only the index and middle planes (the
        // stub's radius reaches the middle's) meet it; auto fingers let the others curl.
        let (ctx, _) = hook_pose(&h, &long, &p, &s);
        let y = ctx.wrist.apply(h.base(1));
        let stub = [RegionCapsule {
            a: [0.0, 0.0, y[2] - 0.003],
            b: [0.0, 0.0, y[2] + 0.003],
            radius_m: 0.015,
        }];
        let (ctx, angles) = hook_pose(&h, &stub, &p, &s);
        let (roles, failure) = set_up(&ctx, &p, GraspType::Hook, &angles);
        assert_eq!(failure, None);
        assert!(
            roles.wrap[1] && !roles.wrap[3] && !roles.wrap[4],
            "{:?}",
            roles.wrap
        );
        // Named fingers must take part: the little finger's plane misses the stub.
        let named = GraspParams {
            auto_fingers: false,
            ..GraspParams::default()
        };
        let (_, failure) = set_up(&ctx, &named, GraspType::Hook, &angles);
        assert!(
            matches!(failure, Some(Failure::OffRegion(3 | 4))),
            "{failure:?}"
        );
    }

    #[test]
    fn digit_closing_wraps_a_bar_and_fails_fast_when_too_few_can_wind() {
        let (h, s, p) = (hand(), SearchSettings::default(), GraspParams::default());
        let thin = bar(0.015);
        let (mut ctx, mut angles) = hook_pose(&h, &thin, &p, &s);
        let (mut roles, _) = set_up(&ctx, &p, GraspType::Hook, &angles);
        assert_eq!(
            close_digits(&mut ctx, &p, &mut roles, &mut angles, true),
            Ok(())
        );
        let winding = (1..N_DIGITS)
            .filter(|&d| winds(&finger_report(&ctx, d, &angles[d]), &s))
            .count();
        assert!(winding >= 2, "{angles:?}");
        for (d, a) in angles.iter().enumerate().skip(1) {
            assert!(a[1] + a[2] > 0.5, "finger {d} did not close: {a:?}");
        }
        assert_eq!(ctx.closed.len(), 4);
        // A 12 cm bar where a half-turn is wanted: no finger can wind, so failing fast
        // stops after the third finger (one left cannot make two); the full closing
        // closes all four, the first three the same way.
        let strict = SearchSettings {
            wrap_fraction: 10.0,
            ..SearchSettings::default()
        };
        let thick = bar(0.12);
        let (mut fast, mut a) = hook_pose(&h, &thick, &p, &strict);
        let (mut r, _) = set_up(&fast, &p, GraspType::Hook, &a);
        assert_eq!(
            close_digits(&mut fast, &p, &mut r, &mut a, true),
            Err(Failure::NoWrap)
        );
        assert_eq!(fast.closed.len(), 3);
        let (mut full, mut b) = hook_pose(&h, &thick, &p, &strict);
        let (mut r, _) = set_up(&full, &p, GraspType::Hook, &b);
        assert_eq!(
            close_digits(&mut full, &p, &mut r, &mut b, false),
            Err(Failure::NoWrap)
        );
        assert_eq!(full.closed.len(), 4);
        assert_eq!(a[1..4], b[1..4]);
    }

    #[test]
    fn the_winding_rule_can_still_hold_only_with_enough_fingers_left() {
        let s = SearchSettings::default();
        let roles = |wrap: [bool; N_DIGITS]| Roles {
            kind: GraspType::Hook,
            wrap,
            required: [false; N_DIGITS],
            wanted: [false, true, true, true, true],
            thumb_closes: true,
            thumb_deferred: false,
        };
        let all = roles([false, true, true, true, true]);
        let one = roles([false, false, true, false, false]);
        let (no, yes) = (false, true);
        // (roles, wound index..little, last finger closed, can still hold). Two of four
        // must wind: after two misses two are left, after three one; one taking part
        // must wind itself.
        let cases = [
            (&all, [no, no, no, no], 2, true),
            (&all, [no, no, no, no], 3, false),
            (&all, [yes, no, no, no], 3, true),
            (&all, [yes, no, no, no], 4, false),
            (&all, [yes, no, no, yes], 4, true),
            (&one, [no, no, no, no], 1, true),
            (&one, [no, no, no, no], 2, false),
            (&one, [no, yes, no, no], 4, true),
        ];
        for (i, (r, v, last, want)) in cases.into_iter().enumerate() {
            let wound = [false, v[0], v[1], v[2], v[3]];
            assert_eq!(can_still_wind(r, &s, &wound, last), want, "case {i}");
        }
    }

    #[test]
    fn acceptance_names_the_rule_a_posture_breaks() {
        let (h, s, p) = (hand(), SearchSettings::default(), GraspParams::default());
        let b = bar(0.015);
        let (mut ctx, mut angles) = hook_pose(&h, &b, &p, &s);
        let (mut roles, _) = set_up(&ctx, &p, GraspType::Hook, &angles);
        close_digits(&mut ctx, &p, &mut roles, &mut angles, true).unwrap();
        let fresh = |angles| GraspOutcome {
            wrist: ctx.wrist,
            angles,
            wrist_params: [0.5, 0.0, 0.0, 0.1, 0.9],
            grasp_type: GraspType::Hook,
            ..GraspOutcome::empty()
        };
        let mut o = fresh(angles);
        assert_eq!(judge(&ctx, &p, &roles, &mut o), None);
        assert!(o.segments.iter().all(|sg| sg.state != Touch::Inside));
        // A finger pushed 20° further into the bar is inside it.
        let mut deeper = angles;
        deeper[2][2] += 0.35;
        let mut o = fresh(deeper);
        assert_eq!(judge(&ctx, &p, &roles, &mut o), Some(Failure::Penetration));
        // Open fingers wind nothing.
        let mut open = angles;
        for a in open.iter_mut().skip(1) {
            a[1..].fill(0.0);
        }
        let mut o = fresh(open);
        assert_eq!(judge(&ctx, &p, &roles, &mut o), Some(Failure::NoWrap));
        // A required thumb that does not touch the region.
        let mut need_thumb = Roles { ..roles };
        need_thumb.required[THUMB] = true;
        let mut o = fresh(angles);
        let f = judge(&ctx, &p, &need_thumb, &mut o);
        assert!(o.digits[THUMB].touches_region || f == Some(Failure::NeverTouched(THUMB)));
    }

    #[test]
    fn rolls_gather_round_the_palm_facing_the_object() {
        assert_eq!(roll_fraction(0.25, false), 0.25);
        assert_eq!(roll_fraction(0.5, true), 0.5);
        assert!((roll_fraction(0.0, true)).abs() < 1e-15);
        assert!((roll_fraction(1.0, true) - 1.0).abs() < 1e-15);
        let quarter = roll_fraction(0.25, true);
        assert!(
            (quarter - (0.5 - 0.25 * (ROLL_GATHER + (1.0 - ROLL_GATHER) * 0.25))).abs() < 1e-15
        );
        assert!((roll_fraction(0.75, true) - 0.5 - (0.5 - quarter)).abs() < 1e-15);
        let xs: Vec<f64> = (0..=64)
            .map(|k| roll_fraction(k as f64 / 64.0, true))
            .collect();
        assert!(xs.windows(2).all(|w| w[1] > w[0]), "monotone");
    }

    #[test]
    fn names_cross_the_boundary_as_the_python_api_spells_them() {
        assert_eq!(Failure::OffRegion(4).code(), ("off_region", Some(4)));
        assert_eq!(Failure::NoWrap.code(), ("no_wrap", None));
        assert_eq!(
            Failure::ThumbNotOpposed.code(),
            ("thumb_not_opposed", Some(THUMB))
        );
        assert_eq!(Touch::Touching.as_str(), "touching");
        for k in [
            GraspType::Auto,
            GraspType::Power,
            GraspType::Hook,
            GraspType::Pinch,
        ] {
            assert_eq!(k.as_str().parse::<GraspType>(), Ok(k));
        }
        assert_eq!(
            "Closed".parse::<ThumbMode>(),
            Err(GraspError::UnknownName {
                what: "thumb mode",
                value: "Closed".into(),
                expected: "closed, side",
            })
        );
    }

    #[test]
    fn a_batch_gives_the_results_of_one_by_one() {
        let h = hand();
        let (b1, b2) = (bar(0.012), bar(0.02));
        let ps: Vec<GraspParams> = (0..4)
            .map(|seed| GraspParams {
                seed,
                ..GraspParams::default()
            })
            .collect();
        let reqs: Vec<Request<'_>> = ps
            .iter()
            .enumerate()
            .map(|(i, p)| Request {
                hand: &h,
                region: if i % 2 == 0 { &b1 } else { &b2 },
                obstacle: None,
                params: p,
            })
            .collect();
        let many = grasp_many(&reqs, &SearchSettings::default());
        for (r, m) in reqs.iter().zip(&many) {
            let one = grasp(r.hand, r.region, None, r.params, &SearchSettings::default());
            assert_eq!(&one, m);
        }
    }

    #[test]
    fn auto_gives_up_power_after_its_patience_once_hooks_are_found() {
        // No thumb can flex this far: every power pose fails (its thumb does not
        // oppose), every hook of a free bar is accepted.
        let h = hand();
        let b = bar(0.015);
        let p = GraspParams::default();
        let run = |patience: usize| {
            let s = SearchSettings {
                thumb_min_flex_rad: 10.0,
                preferred_patience: patience,
                // No early stop at a good hook: the count of candidates ends the search.
                good_score: f64::INFINITY,
                ..SearchSettings::default()
            };
            grasp(&h, &b, None, &p, &s).expect("valid")
        };
        let (first, gives_up, waits) = (run(1), run(2), run(usize::MAX));
        for o in [&first, &gives_up, &waits] {
            assert!(o.success);
            assert_eq!(o.grasp_type, GraspType::Hook);
        }
        // Power and hook on sample 0, then hooks only: the third hook ends it.
        assert_eq!((first.postures_tried, first.accepted), (4, 3));
        // Power and hook on samples 0 and 1, then hooks only.
        assert_eq!((gives_up.postures_tried, gives_up.accepted), (5, 3));
        // Without giving up, hooks alone wait 2 × candidates samples for a power grasp.
        assert_eq!((waits.postures_tried, waits.accepted), (12, 6));
    }

    /// The free thumb's rest as the full grid finds it: every cell closed to its end by
    /// [`Ctx::sweep`], the best score (ties to the first cell) kept.
    fn free_thumb_full_grid(ctx: &Ctx<'_>) -> Option<[f64; N_ANGLES]> {
        let h = ctx.hand;
        let (lo, hi) = (h.lower_rad[THUMB], h.upper_rad[THUMB]);
        let ratio = h.dip_pip_ratio;
        let mut best: Option<(f64, [f64; N_ANGLES])> = None;
        for i in 0..=4 {
            for j in 0..=2 {
                let abd = lo[0] + (hi[0] - lo[0]) * i as f64 / 4.0;
                let flex = lo[1] + (hi[1] - lo[1]) * j as f64 / 2.0;
                let mut a = [abd, flex, lo[2].max(0.0), lo[3].max(0.0)];
                if ctx.is_inside(&ctx.around(THUMB, &a, (0, 1), &ctx.all)) {
                    continue;
                }
                let coupled = |a: &mut [f64; N_ANGLES], x: f64| {
                    a[2] = x;
                    a[3] = (ratio * x).clamp(lo[3], hi[3]);
                };
                let from2 = a[2];
                let Ok(rests) = ctx.sweep(
                    THUMB,
                    &mut a,
                    (from2, hi[2]),
                    (1, 3),
                    &ctx.all,
                    Exit::Any,
                    coupled,
                ) else {
                    continue;
                };
                let on = ctx.region_clearance(THUMB, &a, (1, 3), &ctx.all, 0.0) <= 0.0;
                let strain = (0..2)
                    .map(|k| (a[k] - 0.5 * (hi[k] + lo[k])).abs() / (0.5 * (hi[k] - lo[k])))
                    .sum::<f64>()
                    / 2.0;
                let v = f64::from(u8::from(on))
                    + 0.5 * f64::from(u8::from(rests))
                    + (a[2] + a[3]) / (hi[2] + hi[3])
                    - 0.5 * strain;
                if best.is_none_or(|b| v > b.0) {
                    best = Some((v, a));
                }
            }
        }
        best.map(|b| b.1)
    }

    /// The branch-and-bound free thumb returns the full grid's rest to the bit, on hooks
    /// of bars and synthetic mugs (with their fields) of several sizes, on the poses the
    /// search returns and on poses round them.
    #[test]
    fn the_bounded_free_thumb_rests_where_the_full_grid_does() {
        let h = hand();
        let s = SearchSettings {
            sweep_steps: SearchSettings::default().free_thumb_sweep_steps,
            free_thumb_first_good: false,
            ..SearchSettings::default()
        };
        let first_good = SearchSettings {
            free_thumb_first_good: true,
            ..s
        };
        let p = GraspParams {
            grasp_type: GraspType::Hook,
            ..GraspParams::default()
        };
        let mut cases: Vec<(Vec<RegionCapsule>, Option<Sdf>)> = [0.008, 0.012, 0.02]
            .into_iter()
            .map(|r| (bar(r), Some(bar_field(r))))
            .collect();
        cases.push((bar(0.015), None));
        for (ring, r) in [(0.03, 0.006), (0.035, 0.009)] {
            let (field, region) = mug_field(ring, r);
            cases.push((region, Some(field)));
        }
        let (mut compared, mut some) = (0, 0);
        for (region, field) in &cases {
            for seed in 0..3 {
                let ps = GraspParams { seed, ..p.clone() };
                let o = grasp(&h, region, field.as_ref(), &ps, &SearchSettings::default())
                    .expect("valid");
                if !o.success {
                    continue;
                }
                for shift in [0.0, 0.05, -0.1] {
                    let mut w = o.wrist_params;
                    w[0] += shift;
                    let (mut ctx, _) =
                        place_hand(&h, region, field.as_ref(), &ps, &s, GraspType::Hook, &w);
                    for d in 1..N_DIGITS {
                        ctx.close(d, &o.angles[d]);
                    }
                    let want = free_thumb_full_grid(&ctx);
                    assert_eq!(ctx.free_thumb(), want, "seed {seed}, wrist {w:?}");
                    // Ended at the first good cell, it rests well whenever the grid's
                    // best does (else it went through the whole grid).
                    ctx.settings = &first_good;
                    let well = |t: Option<[f64; N_ANGLES]>| {
                        t.is_some_and(|a| {
                            ctx.region_clearance(THUMB, &a, (1, 3), &ctx.all, 0.0) <= 0.0
                                && a[2] + a[3] >= s.free_thumb_min_curl_rad
                        })
                    };
                    let first = ctx.free_thumb();
                    assert!(well(first) || (!well(want) && first == want), "{first:?}");
                    compared += 1;
                    some += usize::from(want.is_some());
                }
            }
        }
        assert!(
            compared >= 30 && some >= 30,
            "{compared} poses, {some} rests"
        );
    }

    #[test]
    fn a_hook_thumb_left_open_in_the_search_is_closed_on_the_returned_pose() {
        let h = hand();
        let b = bar(0.015);
        let p = GraspParams {
            grasp_type: GraspType::Hook,
            ..GraspParams::default()
        };
        let closing = SearchSettings {
            defer_hook_thumb: false,
            ..SearchSettings::default()
        };
        let deferred = grasp(&h, &b, None, &p, &SearchSettings::default()).expect("valid");
        let closed = grasp(&h, &b, None, &p, &closing).expect("valid");
        assert!(deferred.success && closed.success);
        // The returned thumb is closed and judged: moved from the open thumb, no
        // capsule inside.
        assert_ne!(deferred.angles[THUMB], [0.0; N_ANGLES]);
        assert!(deferred.segments.iter().all(|sg| sg.state != Touch::Inside));
        assert!(deferred.segments.iter().any(|sg| sg.digit == THUMB));
        // Here the same pose wins either way, so the grasp is the same: leaving the
        // thumb open only saves its closing on the poses not returned.
        assert_eq!(deferred.wrist_params, closed.wrist_params);
        assert_eq!(deferred.angles, closed.angles);
        assert_eq!(deferred.score, closed.score);
        // The thumb must touch when the fingers are explicit: then it is closed in the
        // search as before.
        let explicit = GraspParams {
            auto_fingers: false,
            ..p.clone()
        };
        assert!(!defers_thumb(
            &SearchSettings::default(),
            &explicit,
            GraspType::Hook
        ));
        assert!(defers_thumb(
            &SearchSettings::default(),
            &p,
            GraspType::Hook
        ));
        assert!(!defers_thumb(
            &SearchSettings::default(),
            &p,
            GraspType::Power
        ));
    }

    /// An analytic field of an infinite bar of radius `r` along z (negative inside), on a
    /// 1 mm grid within 4 cm of its axis (beyond, the field's lower bound).
    fn bar_field(r: f64) -> Sdf {
        let (pitch, origin, dims) = (0.001, [-0.04, -0.04, -0.1], [81, 81, 201]);
        let mut values = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
        for _k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let (x, y) = (origin[0] + pitch * i as f64, origin[1] + pitch * j as f64);
                    values.push(((x * x + y * y).sqrt() - r) as f32);
                }
            }
        }
        Sdf::from_values(origin, pitch, dims, &values).expect("one value per node")
    }

    /// A synthetic mug: a capped body cylinder (radius 4 cm, 10 cm tall, axis z) and a
    /// half-ring handle of ring radius `ring` and tube radius `r` in the x–z plane, as
    /// an analytic field on a 1 mm grid, and the handle's region (the ring from −60° to
    /// 60°, without the junctions).
    fn mug_field(ring: f64, r: f64) -> (Sdf, Vec<RegionCapsule>) {
        let (body_r, cz) = (0.04, 0.05);
        let centre = [body_r, 0.0, cz];
        let arc = |t: f64| [centre[0] + ring * t.cos(), 0.0, cz + ring * t.sin()];
        let (pitch, origin) = (0.001, [-0.05, -0.045, -0.01]);
        let dims = [
            ((body_r + ring + r + 0.05 - origin[0]) / pitch) as usize,
            91,
            ((0.11 - origin[2]) / pitch) as usize,
        ];
        let mut values = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let q = [
                        origin[0] + pitch * i as f64,
                        origin[1] + pitch * j as f64,
                        origin[2] + pitch * k as f64,
                    ];
                    // The body: a capped cylinder's exact distance.
                    let dr = (q[0] * q[0] + q[1] * q[1]).sqrt() - body_r;
                    let dz = (q[2] - 0.05).abs() - 0.05;
                    let body = dr.max(dz).min(0.0) + norm([dr.max(0.0), dz.max(0.0), 0.0]);
                    // The handle: distance to the half-ring's centre line, less its radius.
                    let t = (q[2] - cz)
                        .atan2(q[0] - centre[0])
                        .clamp(-0.5 * PI, 0.5 * PI);
                    let handle = dist(q, arc(t)) - r;
                    values.push(body.min(handle) as f32);
                }
            }
        }
        let field = Sdf::from_values(origin, pitch, dims, &values).expect("one value per node");
        let n = 8;
        let region = (0..n)
            .map(|i| {
                let t = |i: usize| (-60.0 + 120.0 * i as f64 / n as f64).to_radians();
                RegionCapsule {
                    a: arc(t(i)),
                    b: arc(t(i + 1)),
                    radius_m: r,
                }
            })
            .collect();
        (field, region)
    }

    /// The synthetic mug handles of `mug_field` (three sizes), five seeds each, with the
    /// object direction: each case's name, its parameters and its searches with
    /// settings `a` and `b`.
    fn on_synthetic_mugs(
        a: &SearchSettings,
        b: &SearchSettings,
    ) -> Vec<(String, GraspParams, GraspOutcome, GraspOutcome)> {
        let h = hand();
        let mut out = Vec::new();
        for (ring, r) in [(0.035, 0.005), (0.04, 0.008), (0.045, 0.012)] {
            let (field, region) = mug_field(ring, r);
            let mid = scale(add(region[3].a, region[4].b), 0.5);
            for seed in 0..5 {
                let p = GraspParams {
                    seed,
                    toward: sub([0.0, 0.0, 0.05], mid),
                    ..GraspParams::default()
                };
                let run = |s: &SearchSettings| grasp(&h, &region, Some(&field), &p, s).unwrap();
                let (x, y) = (run(a), run(b));
                out.push((format!("ring {ring} r {r} seed {seed}"), p, x, y));
            }
        }
        out
    }

    /// The first good pose ([`SearchSettings::good_score`]) with power given up after one
    /// sample, against the search without early stops (good score off, power given up
    /// after two samples and tried beside every hook as before), on synthetic mug
    /// handles, five seeds each: a
    /// success wherever the full search succeeds, with enough fingers round; its score
    /// is below the full search's best by at most the documented bound (the hook's
    /// largest possible score, 0.925, less `good_score`) and by 0.03 on average; and
    /// fewer poses are tried.
    #[test]
    fn early_stop_loses_little_score_on_synthetic_handles() {
        let early = SearchSettings::default();
        let full = SearchSettings {
            good_score: f64::INFINITY,
            preferred_patience: 2,
            preferred_waits: false,
            ..early
        };
        let (mut losses, mut tried) = (Vec::new(), [0usize; 2]);
        for (case, p, e, f) in on_synthetic_mugs(&early, &full) {
            tried[0] += e.postures_tried;
            tried[1] += f.postures_tried;
            assert!(f.success, "{case}: {:?}", f.failure);
            assert!(e.success && full_wrap(&e, &p, &early), "{:?}", e.failure);
            let loss = f.score.total - e.score.total;
            let bound = 0.925 - early.good_score;
            assert!(loss <= bound, "{case}: lost {loss}");
            losses.push(loss);
        }
        let mean = losses.iter().sum::<f64>() / losses.len() as f64;
        assert!(mean <= 0.03, "mean loss {mean}: {losses:?}");
        assert!(tried[0] < tried[1], "{tried:?}");
    }

    /// The waiting power ([`SearchSettings::preferred_waits`]) on synthetic mug handles,
    /// five seeds each, against power tried beside every hook: the same grasps to the
    /// bit but for at most one of the 15, the documented cost (there a seeded order's
    /// power grasp came on a later sample than the centre, before the first hook: the
    /// waiting search returns that hook, with enough fingers round), never more poses,
    /// fewer in all; and on a free bar the power grasp is still the one returned.
    #[test]
    fn a_waiting_power_grasp_changes_little_and_tries_fewer_poses() {
        let h = hand();
        let waits = SearchSettings::default();
        let beside = SearchSettings {
            preferred_waits: false,
            ..waits
        };
        let (mut tried, mut changed) = ([0usize; 2], 0);
        for (case, p, w, b) in on_synthetic_mugs(&waits, &beside) {
            assert!(
                w.success && b.success,
                "{case}: {:?} {:?}",
                w.failure,
                b.failure
            );
            if (w.angles, w.wrist_params) != (b.angles, b.wrist_params) {
                changed += 1;
                assert_eq!(
                    (b.grasp_type, w.grasp_type),
                    (GraspType::Power, GraspType::Hook)
                );
                assert!(full_wrap(&w, &p, &waits), "{case}");
            }
            assert!(w.postures_tried <= b.postures_tried, "{case}");
            tried[0] += w.postures_tried;
            tried[1] += b.postures_tried;
        }
        assert!(changed <= 1, "{changed} of 15 grasps changed");
        assert!(tried[0] < tried[1], "{tried:?}");
        let (field, region) = (bar_field(0.012), bar(0.012));
        let o = grasp(&h, &region, Some(&field), &GraspParams::default(), &waits).unwrap();
        assert!(
            o.success && o.grasp_type == GraspType::Power,
            "{:?}",
            o.failure
        );
    }

    #[test]
    fn fingers_settle_on_a_region_whose_mesh_bulges_past_its_capsules() {
        // The object's surface 1.5 mm outside the region's capsule (a handle's mesh
        // bulges past the capsules of its mean section radius): a finger stopped on the
        // object hovers above the region; taking that surface for the region's own lets
        // it sink onto the region (at most the tolerance into the object).
        let (h, field, region) = (hand(), bar_field(0.0135), bar(0.012));
        let p = GraspParams::default();
        let new = grasp(&h, &region, Some(&field), &p, &SearchSettings::default()).unwrap();
        assert!(new.success, "{:?}", new.failure);
        let touching = (1..N_DIGITS)
            .filter(|&d| new.digits[d].touches_region)
            .count();
        assert!(touching >= 3, "{:?}", new.digits);
        assert!(new.segments.iter().all(|sg| sg.state != Touch::Inside));
        let old = SearchSettings {
            region_surface_band: 0.0,
            ..SearchSettings::default()
        };
        let before = grasp(&h, &region, Some(&field), &p, &old).unwrap();
        let touched = (1..N_DIGITS)
            .filter(|&d| before.digits[d].touches_region)
            .count();
        assert!(!before.success || touched < touching, "{:?}", before.digits);
    }

    /// The evaluations that skip exact work (clearances exact only up to the thresholds
    /// compared with, the palm's and the closed digits' balls, the touch test that scans
    /// the object only when nothing else stops the phalanx) against the exact values, for
    /// random postures of every digit near a bar and its field, the fingers closed first.
    #[test]
    fn cheap_evaluations_decide_as_the_exact_ones() {
        let (h, field, region) = (hand(), bar_field(0.0135), bar(0.012));
        let (p, s) = (GraspParams::default(), SearchSettings::default());
        let w = [0.5, 0.0, 0.0, 0.1, 0.9];
        let (mut ctx, _) = place_hand(&h, &region, Some(&field), &p, &s, GraspType::Hook, &w);
        let mut st = 5u64;
        let mut rand = || splitmix(&mut st) as f64 / u64::MAX as f64;
        let (floor, mut near, mut touching) = (ctx.region_floor(), 0, 0);
        for case in 0..4000 {
            let d = [1, 2, 3, 4, THUMB][(case / 800) % N_DIGITS];
            let a: [f64; N_ANGLES] = std::array::from_fn(|k| {
                h.lower_rad[d][k] + (h.upper_rad[d][k] - h.lower_rad[d][k]) * rand()
            });
            let segs = [(0, 1), (1, 3), (2, 3), (0, 3)][case % 4];
            let all = ctx.all.clone();
            let got = ctx.around(d, &a, segs, &all);
            let world = ctx.world_segments(d, &a);
            let (mut region_c, mut palm, mut others) =
                (f64::INFINITY, f64::INFINITY, f64::INFINITY);
            for (k, sg) in world.iter().enumerate().take(segs.1).skip(segs.0) {
                let r = h.radii_m[d][k];
                region_c = region_c.min(clearance(sg, r, &ctx.region_caps, &all));
                if d != THUMB && k > 0 {
                    palm = palm.min(clearance_to_caps(sg, r, &ctx.palm_caps, f64::INFINITY));
                }
                if d == THUMB {
                    for c in &ctx.closed {
                        others = others.min(clearance_to_caps(sg, r, &c.caps, f64::INFINITY));
                    }
                }
            }
            let what = format!("case {case} digit {d} {segs:?}");
            for (got, want, floor) in [
                (got.region, region_c, floor),
                (got.palm, palm, 0.0),
                (got.others, others, 0.0),
            ] {
                if want <= floor {
                    assert_eq!(got, want, "{what}");
                } else {
                    assert!(got > floor, "{what}: {got} vs {want}");
                }
            }
            let touch = ctx.touches(d, &a, segs, &all);
            assert_eq!(touch, got.least() <= 0.0, "{what}");
            near += (region_c <= floor) as usize;
            touching += touch as usize;
            if case == 3199 {
                // The fingers closed somewhere: the thumb now tests them too.
                for f in 1..N_DIGITS {
                    let a = [0.0, 0.8, 0.8, 0.5];
                    ctx.close(f, &a);
                }
            }
        }
        assert!(
            near > 200 && touching > 400 && touching < 3600,
            "{near} {touching}"
        );
    }

    #[test]
    fn a_thin_bar_lies_off_the_palm_in_the_curled_fingers() {
        let (h, s) = (hand(), SearchSettings::default());
        let finger: f64 = h.lengths_m[2].iter().sum();
        let gap = |r: f64| small_diameter_gap(&h, r, &s);
        assert!((gap(0.008) - 0.14 * finger).abs() < 1e-12);
        assert!((gap(0.010) - 0.14 * finger).abs() < 1e-12);
        assert!((gap(0.015) - 0.07 * finger).abs() < 1e-12);
        assert_eq!(gap(0.020), 0.0);
        assert_eq!(gap(0.030), 0.0);
        // The power grip point sinks by the gap below the palm.
        let g = |r: f64| grip_point(&h, GraspType::Power, 0.0, r, 0.002, &s)[2];
        let palm_r = h.palm_m.iter().map(|p| p.1).fold(0.0, f64::max);
        assert!((g(0.008) + palm_r + 0.008 - 0.001 + 0.14 * finger).abs() < 1e-12);
        assert!((g(0.025) + palm_r + 0.025 - 0.001).abs() < 1e-12);
    }
}
