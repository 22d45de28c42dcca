//! The capsule queries on whole arrays, as a binding hands them over: row-major float64
//! values with their shape. Shapes and finiteness are checked here, with messages that
//! name the argument, the shape expected and the first bad element (`a[2, 1, 0] is NaN`),
//! so every caller (the Python binding today) only converts.
//!
//! Segments are arrays of shape (n, 2, 3): n segments, two ends, xyz. The batch loops
//! copy and check [`CHUNK`] segments at a time into buffers that are reused (a few
//! hundred kB, cache-resident, no fresh pages), then run the slice functions of
//! [`super`] on them.

use super::{classify, segment_distance, CapsuleError, SegDist};
use crate::geom::V3;

/// Segments per chunk of the batch loops.
pub const CHUNK: usize = 2048;

/// A float64 array as its owner holds it: the values in row-major (C) order, its shape,
/// and the name the messages give it.
#[derive(Debug, Clone, Copy)]
pub struct Array<'a> {
    pub name: &'static str,
    pub values: &'a [f64],
    pub shape: &'a [usize],
}

/// The radius sums of [`touch_codes`]: one for every distance, or one per distance.
#[derive(Debug, Clone, Copy)]
pub enum RadiusSum<'a> {
    Scalar(f64),
    Array(Array<'a>),
}

/// The three arrays of [`pairwise`], one entry per pair of segments.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Distances {
    pub distance: Vec<f64>,
    pub s: Vec<f64>,
    pub t: Vec<f64>,
}

/// A shape as Python prints it: `(4,)`, `(4, 2, 3)`, `()`.
pub fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", parts.join(", "))
        }
    }
}

/// An index as Python prints it in a subscript: `a[3, 1, 2]`.
pub fn index_str(name: &str, index: &[usize]) -> String {
    let parts: Vec<String> = index.iter().map(usize::to_string).collect();
    format!("{name}[{}]", parts.join(", "))
}

/// The multi-index of row-major offset `flat` in an array of `shape`.
fn unravel(mut flat: usize, shape: &[usize]) -> Vec<usize> {
    let mut index = vec![0; shape.len()];
    for (i, &n) in index.iter_mut().zip(shape).rev() {
        if n > 0 {
            *i = flat % n;
            flat /= n;
        }
    }
    index
}

impl Array<'_> {
    /// The first element that is not finite, as an error naming it.
    fn non_finite(&self) -> CapsuleError {
        let (flat, value) = self
            .values
            .iter()
            .enumerate()
            .find(|(_, x)| !x.is_finite())
            .map_or((0, f64::NAN), |(i, &x)| (i, x));
        CapsuleError::NonFinite {
            name: self.name,
            index: unravel(flat, self.shape),
            value,
        }
    }

    /// Checks that the array has shape (n, 2, 3), or exactly `(n, 2, 3)` when `like`
    /// gives `n` and the argument whose length it must match; the number of segments.
    fn segments(&self, like: Option<(usize, &'static str)>) -> Result<usize, CapsuleError> {
        let shape = self.shape;
        let ok = shape.len() == 3 && shape[1] == 2 && shape[2] == 3;
        let expected = match like {
            None if !ok => "(n, 2, 3)".to_owned(),
            Some((n, like)) if !ok || shape[0] != n => format!("({n}, 2, 3) like {like}"),
            _ => return Ok(shape[0]),
        };
        Err(CapsuleError::Shape {
            name: self.name,
            expected,
            got: shape.to_vec(),
        })
    }

    /// Replaces `buf` by segments `start..start + len` of an (n, 2, 3) array; an error
    /// naming the first non-finite element if one of them is not finite.
    fn fill(&self, start: usize, len: usize, buf: &mut Vec<[V3; 2]>) -> Result<(), CapsuleError> {
        buf.clear();
        // x * 0 is 0 for finite x and NaN otherwise: one branch-free check per lane.
        let mut acc = [0.0f64; 6];
        let part = self
            .values
            .get(start * 6..(start + len) * 6)
            .unwrap_or_default();
        buf.extend(part.chunks_exact(6).map(|c| {
            for (a, &x) in acc.iter_mut().zip(c) {
                *a += x * 0.0;
            }
            [[c[0], c[1], c[2]], [c[3], c[4], c[5]]]
        }));
        if acc.iter().all(|&a| a == 0.0) {
            Ok(())
        } else {
            Err(self.non_finite())
        }
    }
}

/// `p` if its three coordinates are finite.
///
/// # Errors
/// [`CapsuleError::Point`] naming it.
pub fn point(name: &'static str, p: V3) -> Result<V3, CapsuleError> {
    if p.iter().all(|x| x.is_finite()) {
        Ok(p)
    } else {
        Err(CapsuleError::Point { name, point: p })
    }
}

/// [`segment_distance`] of finite points `p0`, `p1`, `q0`, `q1`.
///
/// # Errors
/// [`CapsuleError::Point`] naming the first point that is not finite.
pub fn checked_segment_distance(p0: V3, p1: V3, q0: V3, q1: V3) -> Result<SegDist, CapsuleError> {
    Ok(segment_distance(
        point("p0", p0)?,
        point("p1", p1)?,
        point("q0", q0)?,
        point("q1", q1)?,
    ))
}

/// Pairwise distances between segments `a[i]` and `b[i]`, both (n, 2, 3).
///
/// # Errors
/// [`CapsuleError::Shape`] if `a` is not (n, 2, 3) or `b` not of `a`'s shape,
/// [`CapsuleError::NonFinite`] naming the first NaN or infinity.
pub fn pairwise(a: Array<'_>, b: Array<'_>) -> Result<Distances, CapsuleError> {
    let n = a.segments(None)?;
    b.segments(Some((n, a.name)))?;
    let mut r = Distances {
        distance: Vec::with_capacity(n),
        s: Vec::with_capacity(n),
        t: Vec::with_capacity(n),
    };
    let (mut ba, mut bb) = (Vec::with_capacity(CHUNK), Vec::with_capacity(CHUNK));
    let mut out = vec![SegDist::default(); CHUNK];
    for start in (0..n).step_by(CHUNK) {
        let len = CHUNK.min(n - start);
        a.fill(start, len, &mut ba)?;
        b.fill(start, len, &mut bb)?;
        let out = out.get_mut(..len).unwrap_or_default();
        super::segment_distances(&ba, &bb, out)?;
        r.distance.extend(out.iter().map(|d| d.distance));
        r.s.extend(out.iter().map(|d| d.s));
        r.t.extend(out.iter().map(|d| d.t));
    }
    Ok(r)
}

/// All distances between the segments of `a` (n, 2, 3) and of `b` (m, 2, 3), row-major
/// (n × m values: entry `i * m + j` is the distance between `a[i]` and `b[j]`).
///
/// Allocations sized by the input are fallible: a matrix that does not fit is an error,
/// not an abort of the whole process.
///
/// # Errors
/// [`CapsuleError::Shape`], [`CapsuleError::NonFinite`] (non-finite input in `a` is
/// refused even when `b` is empty), [`CapsuleError::MatrixTooLarge`] when `n × m`
/// overflows, [`CapsuleError::NoMemory`] when it cannot be allocated.
pub fn matrix(a: Array<'_>, b: Array<'_>) -> Result<Vec<f64>, CapsuleError> {
    let n = a.segments(None)?;
    let m = b.segments(None)?;
    let total = n
        .checked_mul(m)
        .ok_or(CapsuleError::MatrixTooLarge { n, m })?;
    let mut all_b = Vec::new();
    all_b
        .try_reserve_exact(m)
        .map_err(|_| CapsuleError::NoMemory { n, m })?;
    b.fill(0, m, &mut all_b)?;
    let mut out: Vec<f64> = Vec::new();
    out.try_reserve_exact(total)
        .map_err(|_| CapsuleError::NoMemory { n, m })?;
    out.resize(total, 0.0);
    let mut ba = Vec::with_capacity(CHUNK);
    if m > 0 {
        for (k, rows) in out.chunks_mut(CHUNK * m).enumerate() {
            a.fill(k * CHUNK, rows.len() / m, &mut ba)?;
            super::distance_matrix(&ba, &all_b, rows)?;
        }
    } else {
        for start in (0..n).step_by(CHUNK) {
            a.fill(start, CHUNK.min(n - start), &mut ba)?;
        }
    }
    Ok(out)
}

/// Touch states ([`classify`] as `i8` codes: 0 outside, 1 touching, 2 inside) of the
/// axis distances `d` (any shape) against `radius_sum` and touch band `tolerance`.
///
/// # Errors
/// [`CapsuleError::Tolerance`] unless the tolerance is finite and >= 0,
/// [`CapsuleError::RadiusSumShape`] unless an array of radius sums has `d`'s shape,
/// [`CapsuleError::RadiusSum`] / [`CapsuleError::NonFinite`] for a radius sum that is
/// not finite, [`CapsuleError::NanDistance`] for a NaN distance (an infinite one is
/// outside).
pub fn touch_codes(
    d: Array<'_>,
    radius_sum: RadiusSum<'_>,
    tolerance: f64,
) -> Result<Vec<i8>, CapsuleError> {
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(CapsuleError::Tolerance(tolerance));
    }
    let code = |x: f64, r: f64| classify(x, r, tolerance) as i8;
    let mut bad = false;
    let out: Vec<i8> = match radius_sum {
        RadiusSum::Scalar(r) => {
            if !r.is_finite() {
                return Err(CapsuleError::RadiusSum(r));
            }
            d.values
                .iter()
                .map(|&x| {
                    bad |= x.is_nan();
                    code(x, r)
                })
                .collect()
        }
        RadiusSum::Array(rs) => {
            if rs.shape != d.shape {
                return Err(CapsuleError::RadiusSumShape {
                    expected: d.shape.to_vec(),
                    got: rs.shape.to_vec(),
                });
            }
            d.values
                .iter()
                .zip(rs.values)
                .map(|(&x, &r)| {
                    bad |= x.is_nan() || !r.is_finite();
                    code(x, r)
                })
                .collect()
        }
    };
    if !bad {
        return Ok(out);
    }
    if let Some(flat) = d.values.iter().position(|x| x.is_nan()) {
        return Err(CapsuleError::NanDistance {
            index: unravel(flat, d.shape),
        });
    }
    Err(match radius_sum {
        RadiusSum::Array(rs) => rs.non_finite(),
        RadiusSum::Scalar(r) => CapsuleError::RadiusSum(r),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arr<'a>(name: &'static str, values: &'a [f64], shape: &'a [usize]) -> Array<'a> {
        Array {
            name,
            values,
            shape,
        }
    }

    fn message<T: std::fmt::Debug>(r: Result<T, CapsuleError>) -> String {
        r.err().map(|e| e.to_string()).unwrap_or_default()
    }

    #[test]
    fn shapes_and_indices_read_as_python_prints_them() {
        assert_eq!(shape_str(&[4]), "(4,)");
        assert_eq!(shape_str(&[]), "()");
        assert_eq!(shape_str(&[4, 2, 3]), "(4, 2, 3)");
        assert_eq!(index_str("a", &[3, 1, 2]), "a[3, 1, 2]");
        assert_eq!(unravel(17, &[3, 2, 3]), [2, 1, 2]);
    }

    #[test]
    fn bad_input_is_refused_naming_it() {
        let z = [0.0; 30];
        let good = arr("a", &z[..30], &[5, 2, 3]);
        assert_eq!(
            message(pairwise(arr("a", &z[..15], &[5, 3]), good)),
            "a must have shape (n, 2, 3), got (5, 3)"
        );
        assert_eq!(
            message(pairwise(good, arr("b", &z[..24], &[4, 2, 3]))),
            "b must have shape (5, 2, 3) like a, got (4, 2, 3)"
        );
        let mut bad = [0.0; 18];
        bad[15] = f64::NAN; // [2, 1, 0]
        assert_eq!(
            message(matrix(
                arr("a", &bad, &[3, 2, 3]),
                arr("b", &z[..0], &[0, 2, 3])
            )),
            "a must be finite, but a[2, 1, 0] is NaN"
        );
        bad[15] = f64::INFINITY;
        assert_eq!(
            message(pairwise(
                arr("a", &z[..18], &[3, 2, 3]),
                arr("b", &bad, &[3, 2, 3])
            )),
            "b must be finite, but b[2, 1, 0] is inf"
        );
        assert_eq!(
            message(checked_segment_distance(
                [0.0; 3],
                [1.0, 0.0, 0.0],
                [f64::NAN, 0.0, 0.0],
                [1.0; 3]
            )),
            "q0 must be 3 finite numbers (shape (3,)), got [NaN, 0, 0]"
        );
        assert_eq!(
            CapsuleError::NoMemory { n: 40000, m: 40000 }.to_string(),
            "a 40000 × 40000 distance matrix needs 11.9 GiB, more than this machine can \
             give; compute it in blocks of rows"
        );
    }

    #[test]
    fn touch_codes_check_their_input() {
        let d = [1.0, f64::NAN];
        let one = arr("d", &d[..1], &[1]);
        assert_eq!(
            message(touch_codes(one, RadiusSum::Scalar(1.0), -1.0)),
            "tolerance must be a finite number >= 0, got -1"
        );
        assert_eq!(
            message(touch_codes(arr("d", &d, &[2]), RadiusSum::Scalar(1.0), 0.1)),
            "d must not contain NaN, but d[1] is NaN"
        );
        assert_eq!(
            message(touch_codes(one, RadiusSum::Scalar(f64::INFINITY), 0.1)),
            "radius_sum must be finite, got inf"
        );
        let nan = [f64::NAN];
        assert_eq!(
            message(touch_codes(
                one,
                RadiusSum::Array(arr("radius_sum", &nan, &[1])),
                0.1
            )),
            "radius_sum must be finite, but radius_sum[0] is NaN"
        );
        assert_eq!(
            message(touch_codes(
                arr("d", &[1.0, 1.0, 1.0], &[3]),
                RadiusSum::Array(arr("radius_sum", &d, &[2])),
                0.1
            )),
            "radius_sum must be a float or an array of shape (3,) like d, got shape (2,)"
        );
        let d = [3.0, 2.0, 1.75, 1.5];
        assert_eq!(
            touch_codes(arr("d", &d, &[2, 2]), RadiusSum::Scalar(2.0), 0.5),
            Ok(vec![0, 1, 1, 2])
        );
    }

    #[test]
    fn batches_across_chunks_equal_single_queries() {
        let n = CHUNK + 3;
        let a: Vec<f64> = (0..n * 6).map(|i| (i as f64 * 0.37).sin()).collect();
        let b: Vec<f64> = (0..n * 6).map(|i| (i as f64 * 0.11).cos()).collect();
        let shape = [n, 2, 3];
        let r = pairwise(arr("a", &a, &shape), arr("b", &b, &shape)).unwrap_or_default();
        assert_eq!(r.distance.len(), n);
        let seg = |v: &[f64], i: usize| -> [V3; 2] {
            let c = &v[i * 6..i * 6 + 6];
            [[c[0], c[1], c[2]], [c[3], c[4], c[5]]]
        };
        for i in [0, CHUNK - 1, CHUNK, n - 1] {
            let (p, q) = (seg(&a, i), seg(&b, i));
            let one = segment_distance(p[0], p[1], q[0], q[1]);
            assert_eq!(
                (r.distance[i], r.s[i], r.t[i]),
                (one.distance, one.s, one.t)
            );
        }
        let m = matrix(arr("a", &a, &shape), arr("b", &b[..12], &[2, 2, 3])).unwrap_or_default();
        assert_eq!(m.len(), 2 * n);
        let (p, q) = (seg(&a, n - 1), seg(&b, 1));
        assert_eq!(
            m[2 * (n - 1) + 1],
            segment_distance(p[0], p[1], q[0], q[1]).distance
        );
    }
}
