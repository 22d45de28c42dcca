//! Capsules: segment–segment distance and the touch test.
//!
//! A capsule is the set of points within a radius of a segment, so two capsules touch
//! exactly when the distance `D` between their axes is at most the sum `Rsum` of their
//! radii. The grasp search classifies a pair with a tolerance `eps` (the touch band):
//!
//! - outside: `D > Rsum`,
//! - touching: `Rsum >= D > Rsum - eps`,
//! - inside: otherwise (`D <= Rsum - eps`).
//!
//! Everything hinges on a robust `D`. [`segment_distance`] is a port of David Eberly's
//! `DCPQuery<T, Segment, Segment>::ComputeRobust` from Geometric Tools
//! (`GTE/Mathematics/DistSegmentSegment.h`, version 6.0.2022.01.06, Boost Software
//! License 1.0; background in Eberly's "Distance Between Two Lines in 3D",
//! `DistanceLine3Line3.pdf`). It minimises the convex quadratic
//!
//! `R(s, t) = |P(s) - Q(t)|² = a s² − 2 b s t + c t² + 2 d s − 2 e t + f`
//!
//! over `[0, 1]²` by one conjugate-gradient step: it finds where the line `∂R/∂s = 0`
//! crosses the square, then minimises `R` along that piece. It divides only where the
//! quotient is known to lie in `[0, 1]` and replaces a rounded quotient outside that
//! interval by `0.5`, so nearly parallel and degenerate (zero-length) segments need no
//! special thresholds.

use thiserror::Error;

use crate::geom::{dot, sub, V3};

pub mod arrays;

/// Closest-point query result between segments `P(s) = P0 + s (P1 − P0)` and
/// `Q(t) = Q0 + t (Q1 − Q0)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegDist {
    /// `|P(s) − Q(t)|`, in the units of the input (metres in Handhold).
    pub distance: f64,
    /// Parameter of the closest point on the first segment, in `[0, 1]`.
    pub s: f64,
    /// Parameter of the closest point on the second segment, in `[0, 1]`.
    pub t: f64,
}

/// Where two capsules are relative to each other, for a touch band `eps`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(i8)]
pub enum Touch {
    /// `D > Rsum`: a gap between the surfaces.
    Outside = 0,
    /// `Rsum >= D > Rsum − eps`: in contact, within the tolerance.
    Touching = 1,
    /// `D <= Rsum − eps`: interpenetrating by at least the tolerance.
    Inside = 2,
}

impl Touch {
    /// The state's name, as the Python API spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            Touch::Outside => "outside",
            Touch::Touching => "touching",
            Touch::Inside => "inside",
        }
    }
}

/// What the batch functions (here and in [`arrays`]) refuse. Each message names the
/// argument, and where it helps the shape expected or the first bad element.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CapsuleError {
    #[error("pairwise segment distances need as many segments in b ({b}) as in a ({a})")]
    LengthMismatch { a: usize, b: usize },
    #[error("the output holds {got} results, {expected} are needed")]
    OutputLength { expected: usize, got: usize },
    #[error("{name} must have shape {expected}, got {}", arrays::shape_str(.got))]
    Shape {
        name: &'static str,
        expected: String,
        got: Vec<usize>,
    },
    #[error("{name} must be finite, but {} is {value}", arrays::index_str(.name, .index))]
    NonFinite {
        name: &'static str,
        index: Vec<usize>,
        value: f64,
    },
    #[error(
        "{name} must be 3 finite numbers (shape (3,)), got [{}, {}, {}]",
        .point[0], .point[1], .point[2]
    )]
    Point { name: &'static str, point: V3 },
    #[error("d must not contain NaN, but {} is NaN", arrays::index_str("d", .index))]
    NanDistance { index: Vec<usize> },
    #[error(
        "radius_sum must be a float or an array of shape {} like d, got shape {}",
        arrays::shape_str(.expected), arrays::shape_str(.got)
    )]
    RadiusSumShape {
        expected: Vec<usize>,
        got: Vec<usize>,
    },
    #[error("radius_sum must be finite, got {0}")]
    RadiusSum(f64),
    #[error("tolerance must be a finite number >= 0, got {0}")]
    Tolerance(f64),
    #[error("a {n} × {m} distance matrix does not fit in memory")]
    MatrixTooLarge { n: usize, m: usize },
    #[error(
        "a {n} × {m} distance matrix needs {:.1} GiB, more than this machine can give; \
         compute it in blocks of rows",
        (*.n as f64) * (*.m as f64) * 8.0 / f64::from(1u32 << 30)
    )]
    NoMemory { n: usize, m: usize },
}

/// The root of `h(z) = h0 + slope z` clamped to `[0, 1]` (GTE `GetClampedRoot`).
///
/// Meant for `slope > 0` and `h1 = h0 + slope`. Returns 0 when `h0 >= 0`, 1 when
/// `h1 <= 0`, else `−h0 / slope`; a quotient that rounding puts above 1 (slope, `h0`
/// and `h1` all tiny) becomes 0.5, where the quadratic is nearly constant anyway.
#[inline(always)]
fn clamped_root(slope: f64, h0: f64, h1: f64) -> f64 {
    if h0 < 0.0 {
        if h1 > 0.0 {
            let r = -h0 / slope;
            if r > 1.0 {
                0.5
            } else {
                r
            }
        } else {
            1.0
        }
    } else {
        0.0
    }
}

/// Where a root from [`clamped_root`] lies: −1 at or below 0, +1 at or above 1, else 0.
#[inline(always)]
fn side(r: f64) -> i8 {
    if r <= 0.0 {
        -1
    } else if r >= 1.0 {
        1
    } else {
        0
    }
}

/// Domain edges of `[0, 1]²` as GTE numbers them.
const EDGE_S0: u8 = 0;
const EDGE_S1: u8 = 1;
const EDGE_T0: u8 = 2;
const EDGE_T1: u8 = 3;

/// `q` if it lies in `[0, 1]`, else 0.5 (GTE's guard on the quotients `f00 / b`,
/// `f10 / b`, which are in `[0, 1]` in exact arithmetic). A NaN also becomes 0.5.
#[inline(always)]
fn unit_or_half(q: f64) -> f64 {
    if (0.0..=1.0).contains(&q) {
        q
    } else {
        0.5
    }
}

/// GTE `ComputeIntersection`: the two ends `(s, t)` of the piece of the line
/// `∂R/∂s = 0` inside `[0, 1]²`, and the edge each lies on.
#[inline(always)]
fn intersection(
    s_value: [f64; 2],
    class: [i8; 2],
    b: f64,
    f00: f64,
    f10: f64,
) -> ([u8; 2], [[f64; 2]; 2]) {
    let on_s0 = || (EDGE_S0, [0.0, unit_or_half(f00 / b)]);
    let on_s1 = || (EDGE_S1, [1.0, unit_or_half(f10 / b)]);
    let on_t1 = (EDGE_T1, [s_value[1], 1.0]);
    let (e0, e1) = if class[0] < 0 {
        (on_s0(), if class[1] == 0 { on_t1 } else { on_s1() })
    } else if class[0] == 0 {
        let first = (EDGE_T0, [s_value[0], 0.0]);
        let second = if class[1] < 0 {
            on_s0()
        } else if class[1] == 0 {
            on_t1
        } else {
            on_s1()
        };
        (first, second)
    } else {
        (on_s1(), if class[1] == 0 { on_t1 } else { on_s0() })
    };
    ([e0.0, e1.0], [e0.1, e1.1])
}

/// GTE `ComputeMinimumParameters`: the minimum of `R` on the piece from
/// [`intersection`], via the directional derivative `H(z)` at its two ends.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn minimum_parameters(
    edge: [u8; 2],
    end: [[f64; 2]; 2],
    b: f64,
    c: f64,
    e: f64,
    g00: f64,
    g10: f64,
    g01: f64,
    g11: f64,
) -> (f64, f64) {
    // On an s-edge the minimum along the edge is re-solved in t; on a t-edge the end
    // itself is the answer.
    let at_end = |k: usize| -> (f64, f64) {
        match edge[k] {
            EDGE_S0 => (0.0, clamped_root(c, g00, g01)),
            EDGE_S1 => (1.0, clamped_root(c, g10, g11)),
            _ => (end[k][0], end[k][1]),
        }
    };
    let delta = end[1][1] - end[0][1];
    let h0 = delta * (-b * end[0][0] + c * end[0][1] - e);
    if h0 >= 0.0 {
        return at_end(0);
    }
    let h1 = delta * (-b * end[1][0] + c * end[1][1] - e);
    if h1 <= 0.0 {
        return at_end(1);
    }
    let z = (h0 / (h0 - h1)).clamp(0.0, 1.0);
    let omz = 1.0 - z;
    (
        omz * end[0][0] + z * end[1][0],
        omz * end[0][1] + z * end[1][1],
    )
}

/// The closest parameters `(s, t)` of GTE `ComputeRobust`, before the distance, and
/// whether the quadratic's coefficients are all finite (false only when a product
/// overflowed or the input was not finite).
#[inline(always)]
fn robust_parameters(p0: V3, p1: V3, q0: V3, q1: V3) -> (f64, f64, bool) {
    let p1mp0 = sub(p1, p0);
    let q1mq0 = sub(q1, q0);
    let p0mq0 = sub(p0, q0);
    let a = dot(p1mp0, p1mp0);
    let b = dot(p1mp0, q1mq0);
    let c = dot(q1mq0, q1mq0);
    let d = dot(p1mp0, p0mq0);
    let e = dot(q1mq0, p0mq0);
    let finite = (a + c + b.abs() + d.abs() + e.abs()).is_finite();

    // Halved derivatives dR/ds and dR/dt at the corners (i, j) = (s, t).
    let f00 = d;
    let f10 = f00 + a;
    let f01 = f00 - b;
    let f11 = f10 - b;
    let g00 = -e;
    let g10 = g00 - b;
    let g01 = g00 + c;
    let g11 = g10 + c;

    let (s, t) = if a > 0.0 && c > 0.0 {
        // Roots of dR/ds = 0 on the edges t = 0 and t = 1, and where they fall.
        let s_value = [clamped_root(a, f00, f10), clamped_root(a, f01, f11)];
        let class = [side(s_value[0]), side(s_value[1])];
        if class[0] == -1 && class[1] == -1 {
            (0.0, clamped_root(c, g00, g01))
        } else if class[0] == 1 && class[1] == 1 {
            (1.0, clamped_root(c, g10, g11))
        } else {
            let (edge, end) = intersection(s_value, class, b, f00, f10);
            minimum_parameters(edge, end, b, c, e, g00, g10, g01, g11)
        }
    } else if a > 0.0 {
        // Q is a point: minimise R(s, 0) = a s² + 2 d s + f.
        (clamped_root(a, f00, f10), 0.0)
    } else if c > 0.0 {
        // P is a point: minimise R(0, t) = c t² − 2 e t + f.
        (0.0, clamped_root(c, g00, g01))
    } else {
        (0.0, 0.0)
    };
    (s, t, finite)
}

#[inline(always)]
fn finish(p0: V3, p1: V3, q0: V3, q1: V3, s: f64, t: f64) -> SegDist {
    let (oms, omt) = (1.0 - s, 1.0 - t);
    let mut sq = 0.0;
    for k in 0..3 {
        let diff = (oms * p0[k] + s * p1[k]) - (omt * q0[k] + t * q1[k]);
        sq += diff * diff;
    }
    SegDist {
        distance: sq.sqrt(),
        s,
        t,
    }
}

/// `2^-600`: brings any finite coordinates into a range where `a`, `b`, ..., `e`
/// cannot overflow (|x| ≤ 1.8e308 becomes ≤ 4.6e127).
const SHRINK: f64 = 2.409919865102884e-181;
/// `2^600`, the inverse of [`SHRINK`] (both exact powers of two).
const GROW: f64 = 4.149515568880993e180;

#[cold]
#[inline(never)]
fn segment_distance_rescaled(p0: V3, p1: V3, q0: V3, q1: V3) -> SegDist {
    let shrink = |v: V3| [v[0] * SHRINK, v[1] * SHRINK, v[2] * SHRINK];
    let (p0, p1, q0, q1) = (shrink(p0), shrink(p1), shrink(q0), shrink(q1));
    let (s, t, _) = robust_parameters(p0, p1, q0, q1);
    let r = finish(p0, p1, q0, q1, s, t);
    SegDist {
        distance: r.distance * GROW,
        ..r
    }
}

/// Distance between segments `[p0, p1]` and `[q0, q1]`, with the closest parameters.
///
/// A port of Eberly's `ComputeRobust` (see the module docs): `s` and `t` lie in
/// `[0, 1]`, zero-length segments are allowed, and nearly parallel segments need no
/// threshold. When the closest pair is not unique (parallel overlapping segments) one
/// of them is returned. For finite input the result is never NaN: coordinates so large
/// that a square overflows (beyond about 1e154) are handled by an exact power-of-two
/// rescaling (the distance is `+inf` only if it exceeds `f64::MAX`).
#[inline]
pub fn segment_distance(p0: V3, p1: V3, q0: V3, q1: V3) -> SegDist {
    segment_distance_inline(p0, p1, q0, q1)
}

/// [`segment_distance`], forced inline so that the batch loops keep the result in
/// registers (an out-of-line call returns it through memory).
#[inline(always)]
fn segment_distance_inline(p0: V3, p1: V3, q0: V3, q1: V3) -> SegDist {
    let (s, t, finite) = robust_parameters(p0, p1, q0, q1);
    let r = finish(p0, p1, q0, q1, s, t);
    if !(finite && r.distance.is_finite()) {
        // Only reached when a square overflowed (coordinates beyond ~1e154) or the
        // input was not finite.
        return segment_distance_rescaled(p0, p1, q0, q1);
    }
    r
}

/// The touch test: `distance > radius_sum` is [`Touch::Outside`],
/// `radius_sum >= distance > radius_sum − tolerance` is [`Touch::Touching`], anything
/// else (including a NaN distance) is [`Touch::Inside`].
#[inline]
pub fn classify(distance: f64, radius_sum: f64, tolerance: f64) -> Touch {
    if distance > radius_sum {
        Touch::Outside
    } else if distance > radius_sum - tolerance {
        Touch::Touching
    } else {
        Touch::Inside
    }
}

/// Pairwise distances: `out[i]` is the distance between `a[i]` and `b[i]`.
///
/// # Errors
/// [`CapsuleError::LengthMismatch`] if `a` and `b` differ in length,
/// [`CapsuleError::OutputLength`] if `out` is not as long as `a`.
pub fn segment_distances(
    a: &[[V3; 2]],
    b: &[[V3; 2]],
    out: &mut [SegDist],
) -> Result<(), CapsuleError> {
    if a.len() != b.len() {
        return Err(CapsuleError::LengthMismatch {
            a: a.len(),
            b: b.len(),
        });
    }
    if out.len() != a.len() {
        return Err(CapsuleError::OutputLength {
            expected: a.len(),
            got: out.len(),
        });
    }
    for ((o, sa), sb) in out.iter_mut().zip(a).zip(b) {
        *o = segment_distance_inline(sa[0], sa[1], sb[0], sb[1]);
    }
    Ok(())
}

/// All distances between the segments of `a` (n) and of `b` (m), row-major:
/// `out[i * m + j]` is the distance between `a[i]` and `b[j]`.
///
/// # Errors
/// [`CapsuleError::OutputLength`] if `out` does not hold `n × m` values.
pub fn distance_matrix(a: &[[V3; 2]], b: &[[V3; 2]], out: &mut [f64]) -> Result<(), CapsuleError> {
    let expected = a
        .len()
        .checked_mul(b.len())
        .ok_or(CapsuleError::OutputLength {
            expected: usize::MAX,
            got: out.len(),
        })?;
    if out.len() != expected {
        return Err(CapsuleError::OutputLength {
            expected,
            got: out.len(),
        });
    }
    if b.is_empty() {
        return Ok(());
    }
    for (row, sa) in out.chunks_exact_mut(b.len()).zip(a) {
        for (o, sb) in row.iter_mut().zip(b) {
            *o = segment_distance_inline(sa[0], sa[1], sb[0], sb[1]).distance;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: f64 = 1e-14;

    fn close(r: SegDist, d: f64, s: f64, t: f64) {
        assert!(
            (r.distance - d).abs() <= TOL,
            "distance {} != {d}",
            r.distance
        );
        assert!((r.s - s).abs() <= TOL, "s {} != {s}", r.s);
        assert!((r.t - t).abs() <= TOL, "t {} != {t}", r.t);
    }

    fn in_unit(r: SegDist) {
        assert!(
            (0.0..=1.0).contains(&r.s) && (0.0..=1.0).contains(&r.t),
            "{r:?}"
        );
        assert!(r.distance.is_finite(), "{r:?}");
    }

    #[test]
    fn perpendicular() {
        // x-axis segment and a z-offset y-direction segment crossing above its middle.
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [1.0, -1.0, 1.0],
            [1.0, 1.0, 1.0],
        );
        close(r, 1.0, 0.5, 0.5);
        // The sceneview bug case: perpendicular segments whose closest points are ends.
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 1.0],
            [2.0, 0.0, 3.0],
        );
        close(r, 2f64.sqrt(), 1.0, 0.0);
    }

    #[test]
    fn parallel_overlapping() {
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [3.0, 1.0, 0.0],
        );
        in_unit(r);
        assert!((r.distance - 1.0).abs() <= TOL);
        // Any minimiser: the closest points must differ by the offset only.
        assert!((2.0 * r.s - (1.0 + 2.0 * r.t)).abs() <= TOL, "{r:?}");
        // Antiparallel too.
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [3.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
        );
        in_unit(r);
        assert!((r.distance - 1.0).abs() <= TOL);
        assert!((2.0 * r.s - (3.0 - 2.0 * r.t)).abs() <= TOL, "{r:?}");
    }

    #[test]
    fn parallel_disjoint() {
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [3.0, 0.0, 1.0],
            [4.0, 0.0, 1.0],
        );
        close(r, 5f64.sqrt(), 1.0, 0.0);
        // The GeometRi case: parallel segments, closest ends (1.70 expected).
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 1.0, 2.0],
            [1.0, 1.0, 3.0],
        );
        close(r, 3f64.sqrt(), 1.0, 0.0);
    }

    #[test]
    fn collinear() {
        // Disjoint on one line.
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [1.0, 1.0, 1.0],
            [3.0, 3.0, 3.0],
            [2.0, 2.0, 2.0],
        );
        close(r, 3f64.sqrt(), 1.0, 1.0);
        // Overlapping on one line: distance zero.
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [3.0, 0.0, 0.0],
        );
        in_unit(r);
        assert!(r.distance <= TOL, "{r:?}");
    }

    #[test]
    fn crossing() {
        let r = segment_distance(
            [-1.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 3.0, 0.0],
        );
        close(r, 0.0, 0.5, 0.25);
        // Crossing at an end of one segment (T junction).
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, 5.0],
        );
        close(r, 0.0, 0.25, 0.0);
    }

    #[test]
    fn zero_length_vs_segment() {
        // Point over the middle of a segment, either way round.
        let p = [0.5, 2.0, 0.0];
        let r = segment_distance(p, p, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
        close(r, 2.0, 0.0, 0.5);
        let r = segment_distance([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], p, p);
        close(r, 2.0, 0.5, 0.0);
        // Point beyond an end.
        let r = segment_distance(
            [3.0, 0.0, 4.0],
            [3.0, 0.0, 4.0],
            [-1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
        );
        close(r, 5.0, 0.0, 1.0);
    }

    #[test]
    fn both_zero_length() {
        let r = segment_distance(
            [1.0, 2.0, 3.0],
            [1.0, 2.0, 3.0],
            [4.0, 6.0, 3.0],
            [4.0, 6.0, 3.0],
        );
        close(r, 5.0, 0.0, 0.0);
        let r = segment_distance([1.0; 3], [1.0; 3], [1.0; 3], [1.0; 3]);
        close(r, 0.0, 0.0, 0.0);
    }

    #[test]
    fn near_parallel() {
        // A unit segment and a copy rotated by 1e-9 rad about its start, offset by 1 in z.
        // In exact arithmetic the closest pair is at the start-ish end: the copy
        // departs from the line by at most 1e-9, so the distance is within 1e-9 of 1.
        let th = 1e-9f64;
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [th.cos(), th.sin(), 1.0],
        );
        in_unit(r);
        assert!((r.distance - 1.0).abs() <= 1e-12, "{r:?}");
        // Nearly parallel, crossing near the far end: Q goes from y = +1e-9 to y = −1e-9
        // over x in [0, 2], so it crosses P's line at x = 1 (P's end): distance 0.
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1e-9, 0.0],
            [2.0, -1e-9, 0.0],
        );
        in_unit(r);
        assert!(r.distance <= 1e-15, "{r:?}");
        assert!(
            (r.s - 1.0).abs() <= 1e-6 && (r.t - 0.5).abs() <= 1e-6,
            "{r:?}"
        );
        // The yarn-contact shape (nearly parallel, offset ~1 mm, overlapping spans) where a
        // "parallel" threshold jumps between edges: Q rises away from P, so the exact
        // minimum is at Q's start t = 0, over P's middle s = 0.5, distance √2 mm.
        let r = segment_distance(
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0e-3, 1.0e-3],
            [1.5, 1.0e-3 + 1e-10, 1.0e-3],
        );
        in_unit(r);
        assert!((r.distance - 2.0e-6f64.sqrt()).abs() <= 1e-15, "{r:?}");
        assert!((r.s - 0.5).abs() <= 1e-9 && r.t <= 1e-9, "{r:?}");
    }

    #[test]
    fn never_nan_even_when_squares_overflow() {
        let big = 1.0e300;
        let r = segment_distance(
            [-big, 0.0, 0.0],
            [big, 0.0, 0.0],
            [0.0, -big, 1.0e299],
            [0.0, big, 1.0e299],
        );
        in_unit(r);
        assert!((r.distance - 1.0e299).abs() <= 1.0e299 * 1e-15, "{r:?}");
        let r = segment_distance(
            [f64::MAX; 3],
            [-f64::MAX; 3],
            [f64::MAX, 0.0, 0.0],
            [0.0; 3],
        );
        assert!(!r.distance.is_nan(), "{r:?}");
    }

    #[test]
    fn rescaling_constants_are_exact_powers_of_two() {
        assert_eq!(SHRINK * GROW, 1.0);
        assert_eq!(SHRINK.to_bits() & ((1u64 << 52) - 1), 0);
        assert_eq!(GROW.to_bits() & ((1u64 << 52) - 1), 0);
        assert_eq!(SHRINK, 0.5f64.powi(600));
    }

    #[test]
    fn classify_cases() {
        assert_eq!(classify(3.0, 2.0, 0.5), Touch::Outside);
        assert_eq!(classify(2.0, 2.0, 0.5), Touch::Touching);
        assert_eq!(classify(1.75, 2.0, 0.5), Touch::Touching);
        assert_eq!(classify(1.5, 2.0, 0.5), Touch::Inside);
        assert_eq!(classify(0.0, 2.0, 0.5), Touch::Inside);
        assert_eq!(classify(f64::NAN, 2.0, 0.5), Touch::Inside);
        assert_eq!(classify(f64::INFINITY, 2.0, 0.5), Touch::Outside);
    }

    #[test]
    fn batches_match_single() {
        let segs: Vec<[V3; 2]> = (0..7)
            .map(|i| {
                let x = i as f64;
                [[x, 0.5 * x, -x], [1.0 - x, x * x, 0.25]]
            })
            .collect();
        let other: Vec<[V3; 2]> = segs.iter().rev().map(|s| [s[1], s[0]]).collect();
        let mut out = vec![SegDist::default(); segs.len()];
        segment_distances(&segs, &other, &mut out).unwrap();
        for i in 0..segs.len() {
            let r = segment_distance(segs[i][0], segs[i][1], other[i][0], other[i][1]);
            assert_eq!(out[i], r);
        }
        let mut m = vec![0.0; segs.len() * 3];
        distance_matrix(&segs, &other[..3], &mut m).unwrap();
        for i in 0..segs.len() {
            for j in 0..3 {
                let r = segment_distance(segs[i][0], segs[i][1], other[j][0], other[j][1]);
                assert_eq!(m[i * 3 + j].to_bits(), r.distance.to_bits());
            }
        }
        assert_eq!(
            segment_distances(&segs, &other[..2], &mut out),
            Err(CapsuleError::LengthMismatch { a: 7, b: 2 })
        );
        assert_eq!(
            distance_matrix(&segs, &other[..3], &mut m[..5]),
            Err(CapsuleError::OutputLength {
                expected: 21,
                got: 5
            })
        );
        let mut empty: [f64; 0] = [];
        distance_matrix(&segs, &[], &mut empty).unwrap();
    }
}
