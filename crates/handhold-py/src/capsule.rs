//! Bindings of `handhold_core::capsule`: numpy arrays in and out, errors mapped. The
//! checks and the chunked loops are the core's (`handhold_core::capsule::arrays`).

use handhold_core::capsule::arrays::{self, Array, RadiusSum};
use handhold_core::capsule::CapsuleError;
use handhold_core::geom::V3;
use numpy::ndarray::{CowArray, IxDyn};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::prelude::*;

/// A matrix that cannot be allocated is a `MemoryError`; anything else a `ValueError`.
fn err(e: CapsuleError) -> PyErr {
    match e {
        CapsuleError::NoMemory { .. } => PyMemoryError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// The array in row-major order: borrowed when it is C-contiguous, else copied.
fn standard<'a>(a: &'a PyReadonlyArrayDyn<'_, f64>) -> CowArray<'a, f64, IxDyn> {
    let v = a.as_array();
    if v.is_standard_layout() {
        CowArray::from(v)
    } else {
        CowArray::from(v.as_standard_layout().into_owned())
    }
}

/// The core's view of a row-major array.
fn view<'a>(name: &'static str, a: &'a CowArray<'_, f64, IxDyn>) -> Array<'a> {
    Array {
        name,
        values: a.as_slice().unwrap_or_default(),
        shape: a.shape(),
    }
}

/// Distance between segments [p0, p1] and [q0, q1], with the closest parameters.
///
/// Returns (distance, s, t), s and t in [0, 1] along each segment.
#[pyfunction]
fn segment_distance(p0: V3, p1: V3, q0: V3, q1: V3) -> PyResult<(f64, f64, f64)> {
    let r = arrays::checked_segment_distance(p0, p1, q0, q1).map_err(err)?;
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
    let (a, b) = (standard(&a), standard(&b));
    let (a, b) = (view("a", &a), view("b", &b));
    let r = py.detach(|| arrays::pairwise(a, b)).map_err(err)?;
    Ok((
        PyArray1::from_vec(py, r.distance).into_any(),
        PyArray1::from_vec(py, r.s).into_any(),
        PyArray1::from_vec(py, r.t).into_any(),
    ))
}

/// All distances between segments a (n, 2, 3) and b (m, 2, 3): float64 (n, m).
#[pyfunction]
fn distance_matrix<'py>(
    py: Python<'py>,
    a: PyReadonlyArrayDyn<'py, f64>,
    b: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let (a, b) = (standard(&a), standard(&b));
    let (a, b) = (view("a", &a), view("b", &b));
    let (n, m) = (a.shape.first().copied(), b.shape.first().copied());
    let out = py.detach(|| arrays::matrix(a, b)).map_err(err)?;
    let shape = [n.unwrap_or_default(), m.unwrap_or_default()];
    Ok(PyArray1::from_vec(py, out).reshape(shape)?.into_any())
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
    let shape = d.shape().to_vec();
    let d = standard(&d);
    let rsum_arr: Option<PyReadonlyArrayDyn<'py, f64>> = radius_sum.extract().ok();
    let rsum_std = rsum_arr.as_ref().map(standard);
    let rsum = match &rsum_std {
        Some(arr) if arr.ndim() == 0 => {
            RadiusSum::Scalar(arr.iter().copied().next().unwrap_or(f64::NAN))
        }
        Some(arr) => RadiusSum::Array(view("radius_sum", arr)),
        None => RadiusSum::Scalar(radius_sum.extract::<f64>().map_err(|_| {
            PyValueError::new_err(format!(
                "radius_sum must be a float or a float64 array of shape {} like d",
                arrays::shape_str(&shape)
            ))
        })?),
    };
    let d = view("d", &d);
    let out = py
        .detach(|| arrays::touch_codes(d, rsum, tolerance))
        .map_err(err)?;
    Ok(PyArray1::from_vec(py, out).reshape(shape)?.into_any())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(segment_distance, m)?)?;
    m.add_function(wrap_pyfunction!(segment_distances, m)?)?;
    m.add_function(wrap_pyfunction!(distance_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(classify_touch, m)?)?;
    Ok(())
}
