//! Bindings of `handhold_core::capsule`: shape and finiteness checks, array conversion.
//!
//! Segments arrive as float64 arrays of shape (n, 2, 3) (n segments, two ends, xyz).
//! They are checked and copied into `[[V3; 2]]` in one pass with the GIL released,
//! then the core's loops run on the copy.

use handhold_core::capsule::{self as core, SegDist};
use handhold_core::geom::V3;
use numpy::ndarray::{ArrayViewD, Dimension};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::prelude::*;

type Seg = [V3; 2];

/// A shape as Python prints it: `(4,)`, `(4, 2, 3)`, `()`.
fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", parts.join(", "))
        }
    }
}

/// An index as Python prints it in a subscript: `a[3, 1, 2]`.
fn index_str(name: &str, index: &[usize]) -> String {
    let parts: Vec<String> = index.iter().map(usize::to_string).collect();
    format!("{name}[{}]", parts.join(", "))
}

/// Checks that `arr` has shape (n, 2, 3), or exactly `(n, 2, 3)` when `n` is given
/// (`like` names the argument whose length it must match).
fn check_segment_shape(
    name: &str,
    arr: &PyReadonlyArrayDyn<'_, f64>,
    n: Option<(usize, &str)>,
) -> PyResult<usize> {
    let shape = arr.shape();
    let ok = shape.len() == 3 && shape[1] == 2 && shape[2] == 3;
    match n {
        None if !ok => Err(PyValueError::new_err(format!(
            "{name} must have shape (n, 2, 3), got {}",
            shape_str(shape)
        ))),
        Some((n, like)) if !ok || shape[0] != n => Err(PyValueError::new_err(format!(
            "{name} must have shape ({n}, 2, 3) like {like}, got {}",
            shape_str(shape)
        ))),
        _ => Ok(shape[0]),
    }
}

/// The first non-finite element of `view`, as an error message naming it.
fn non_finite_message(name: &str, view: &ArrayViewD<'_, f64>) -> String {
    for (idx, &x) in view.indexed_iter() {
        if !x.is_finite() {
            return format!(
                "{name} must be finite, but {} is {x}",
                index_str(name, idx.slice())
            );
        }
    }
    format!("{name} must be finite")
}

/// Segments per chunk: the batch loops copy and check this many pairs into buffers
/// that are reused (a few hundred kB, cache-resident, no fresh pages), then run the
/// core's loop on them.
const CHUNK: usize = 2048;

/// An (n, 2, 3) view read chunk by chunk into `[V3; 2]` segments.
struct Segments<'a> {
    name: &'static str,
    view: ArrayViewD<'a, f64>,
    flat: Option<&'a [f64]>,
}

impl<'a> Segments<'a> {
    fn new(name: &'static str, view: ArrayViewD<'a, f64>) -> Self {
        // A C-contiguous view is read as one flat slice; any other layout by index.
        let flat = view.to_slice();
        Segments { name, view, flat }
    }

    /// Replaces `buf` by segments `start..start + len`; an error message if one of
    /// them holds a NaN or infinity.
    fn fill(&self, start: usize, len: usize, buf: &mut Vec<Seg>) -> Result<(), String> {
        buf.clear();
        // x * 0 is 0 for finite x and NaN otherwise: one branch-free check per lane.
        let mut acc = [0.0f64; 6];
        let part = self.flat.and_then(|f| f.get(start * 6..(start + len) * 6));
        match part {
            Some(part) => buf.extend(part.chunks_exact(6).map(|c| {
                for (a, &x) in acc.iter_mut().zip(c) {
                    *a += x * 0.0;
                }
                [[c[0], c[1], c[2]], [c[3], c[4], c[5]]]
            })),
            None => {
                for seg in self.view.outer_iter().skip(start).take(len) {
                    let mut sg = [[0.0; 3]; 2];
                    for (i, &x) in seg.indexed_iter() {
                        if let Some(v) = sg.get_mut(i[0]).and_then(|e| e.get_mut(i[1])) {
                            *v = x;
                        }
                        acc[0] += x * 0.0;
                    }
                    buf.push(sg);
                }
            }
        }
        if acc.iter().all(|&a| a == 0.0) {
            Ok(())
        } else {
            Err(non_finite_message(self.name, &self.view))
        }
    }
}

fn check_point(name: &str, p: V3) -> PyResult<V3> {
    if p.iter().all(|x| x.is_finite()) {
        Ok(p)
    } else {
        Err(PyValueError::new_err(format!(
            "{name} must be 3 finite numbers (shape (3,)), got [{}, {}, {}]",
            p[0], p[1], p[2]
        )))
    }
}

/// Distance between segments [p0, p1] and [q0, q1], with the closest parameters.
///
/// Returns (distance, s, t), s and t in [0, 1] along each segment.
#[pyfunction]
fn segment_distance(p0: V3, p1: V3, q0: V3, q1: V3) -> PyResult<(f64, f64, f64)> {
    let r = core::segment_distance(
        check_point("p0", p0)?,
        check_point("p1", p1)?,
        check_point("q0", q0)?,
        check_point("q1", q1)?,
    );
    Ok((r.distance, r.s, r.t))
}

type Arrays3<'py> = (Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>);

/// Pairwise distances between segments a[i] and b[i], both float64 (n, 2, 3).
///
/// Returns (distance, s, t), each float64 (n,).
#[pyfunction]
fn segment_distances<'py>(
    py: Python<'py>,
    a: PyReadonlyArrayDyn<'py, f64>,
    b: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Arrays3<'py>> {
    let n = check_segment_shape("a", &a, None)?;
    check_segment_shape("b", &b, Some((n, "a")))?;
    let (sa, sb) = (
        Segments::new("a", a.as_array()),
        Segments::new("b", b.as_array()),
    );
    let res = py.detach(move || -> Result<_, String> {
        let (mut d, mut s, mut t) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        let (mut ba, mut bb) = (Vec::with_capacity(CHUNK), Vec::with_capacity(CHUNK));
        let mut out = vec![SegDist::default(); CHUNK];
        for start in (0..n).step_by(CHUNK) {
            let len = CHUNK.min(n - start);
            sa.fill(start, len, &mut ba)?;
            sb.fill(start, len, &mut bb)?;
            let out = out.get_mut(..len).unwrap_or_default();
            core::segment_distances(&ba, &bb, out).map_err(|e| e.to_string())?;
            d.extend(out.iter().map(|r| r.distance));
            s.extend(out.iter().map(|r| r.s));
            t.extend(out.iter().map(|r| r.t));
        }
        Ok((d, s, t))
    });
    let (d, s, t) = res.map_err(PyValueError::new_err)?;
    Ok((
        PyArray1::from_vec(py, d).into_any(),
        PyArray1::from_vec(py, s).into_any(),
        PyArray1::from_vec(py, t).into_any(),
    ))
}

fn no_memory(n: usize, m: usize) -> PyErr {
    let gib = (n as f64) * (m as f64) * 8.0 / f64::from(1u32 << 30);
    PyMemoryError::new_err(format!(
        "a {n} × {m} distance matrix needs {gib:.1} GiB, more than this machine can give; \
         compute it in blocks of rows"
    ))
}

/// All distances between segments a (n, 2, 3) and b (m, 2, 3): float64 (n, m).
#[pyfunction]
fn distance_matrix<'py>(
    py: Python<'py>,
    a: PyReadonlyArrayDyn<'py, f64>,
    b: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let n = check_segment_shape("a", &a, None)?;
    let m = check_segment_shape("b", &b, None)?;
    let total = n.checked_mul(m).ok_or_else(|| {
        PyValueError::new_err(format!(
            "a {n} × {m} distance matrix does not fit in memory"
        ))
    })?;
    let (sa, sb) = (
        Segments::new("a", a.as_array()),
        Segments::new("b", b.as_array()),
    );
    let res = py.detach(move || -> Result<Vec<f64>, PyErr> {
        // Allocations sized by the input are fallible: a matrix that does not fit is a
        // MemoryError, not an abort of the whole process.
        let mut all_b = Vec::new();
        all_b.try_reserve_exact(m).map_err(|_| no_memory(n, m))?;
        sb.fill(0, m, &mut all_b).map_err(PyValueError::new_err)?;
        let mut out: Vec<f64> = Vec::new();
        out.try_reserve_exact(total).map_err(|_| no_memory(n, m))?;
        out.resize(total, 0.0);
        let mut ba = Vec::with_capacity(CHUNK);
        if m > 0 {
            for (k, rows) in out.chunks_mut(CHUNK * m).enumerate() {
                sa.fill(k * CHUNK, rows.len() / m, &mut ba)
                    .map_err(PyValueError::new_err)?;
                core::distance_matrix(&ba, &all_b, rows)
                    .map_err(|e| PyValueError::new_err(e.to_string()))?;
            }
        } else {
            // Still refuse non-finite input in a.
            for start in (0..n).step_by(CHUNK) {
                sa.fill(start, CHUNK.min(n - start), &mut ba)
                    .map_err(PyValueError::new_err)?;
            }
        }
        Ok(out)
    });
    let out = res?;
    Ok(PyArray1::from_vec(py, out).reshape([n, m])?.into_any())
}

/// Touch states of axis distances `d` against `radius_sum` (a float or an array of
/// d's shape) and touch band `tolerance`: int8 of d's shape, 0 outside, 1 touching,
/// 2 inside.
#[pyfunction]
fn classify_touch<'py>(
    py: Python<'py>,
    d: PyReadonlyArrayDyn<'py, f64>,
    radius_sum: &Bound<'py, PyAny>,
    tolerance: f64,
) -> PyResult<Bound<'py, PyAny>> {
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(PyValueError::new_err(format!(
            "tolerance must be a finite number >= 0, got {tolerance}"
        )));
    }
    let shape = d.shape().to_vec();
    let rsum_arr: Option<PyReadonlyArrayDyn<'py, f64>> = radius_sum.extract().ok();
    let (scalar, rsum) = match rsum_arr {
        Some(arr) if arr.ndim() == 0 => (arr.as_array().iter().copied().next(), None),
        Some(arr) if arr.shape() == shape.as_slice() => (None, Some(arr)),
        Some(arr) => {
            return Err(PyValueError::new_err(format!(
                "radius_sum must be a float or an array of shape {} like d, got shape {}",
                shape_str(&shape),
                shape_str(arr.shape())
            )))
        }
        None => match radius_sum.extract::<f64>() {
            Ok(x) => (Some(x), None),
            Err(_) => {
                return Err(PyValueError::new_err(format!(
                    "radius_sum must be a float or a float64 array of shape {} like d",
                    shape_str(&shape)
                )))
            }
        },
    };
    if let Some(x) = scalar {
        if !x.is_finite() {
            return Err(PyValueError::new_err(format!(
                "radius_sum must be finite, got {x}"
            )));
        }
    }
    let vd = d.as_array();
    let vr = rsum.as_ref().map(|r| r.as_array());
    let res = py.detach(move || -> Result<Vec<i8>, String> {
        let code = |x: f64, r: f64| core::classify(x, r, tolerance) as i8;
        let mut out = Vec::with_capacity(vd.len());
        let mut bad = false;
        match (&vr, scalar) {
            (Some(vr), _) => {
                for (&x, &r) in vd.iter().zip(vr.iter()) {
                    bad |= x.is_nan() || !r.is_finite();
                    out.push(code(x, r));
                }
            }
            (None, Some(r)) => {
                for &x in vd.iter() {
                    bad |= x.is_nan();
                    out.push(code(x, r));
                }
            }
            (None, None) => return Err("radius_sum is missing".to_owned()),
        }
        if !bad {
            return Ok(out);
        }
        for (idx, &x) in vd.indexed_iter() {
            if x.is_nan() {
                return Err(format!(
                    "d must not contain NaN, but {} is NaN",
                    index_str("d", idx.slice())
                ));
            }
        }
        Err(match &vr {
            Some(vr) => non_finite_message("radius_sum", vr),
            None => "radius_sum must be finite".to_owned(),
        })
    });
    let out = res.map_err(PyValueError::new_err)?;
    Ok(PyArray1::from_vec(py, out).reshape(shape)?.into_any())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(segment_distance, m)?)?;
    m.add_function(wrap_pyfunction!(segment_distances, m)?)?;
    m.add_function(wrap_pyfunction!(distance_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(classify_touch, m)?)?;
    Ok(())
}
