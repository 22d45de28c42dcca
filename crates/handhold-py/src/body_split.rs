//! Bindings of `handhold_core::body_split` (the body split's per-candidate walks and a
//! tube's girth profile): array conversion and error mapping only.

use handhold_core::body_split;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::err;
use crate::parts::{flat3, i64_array, ids};

/// Geodesic distances over a CSR graph from the nearest of `sources`
/// (`constrictions._distances`).
#[pyfunction]
fn graph_distances<'py>(
    py: Python<'py>,
    indptr: PyReadonlyArray1<'_, i64>,
    indices: PyReadonlyArray1<'_, i64>,
    weights: PyReadonlyArray1<'_, f64>,
    sources: PyReadonlyArray1<'_, i64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (ip, ix, w) = (indptr.as_slice()?, indices.as_slice()?, weights.as_slice()?);
    let src = ids(sources.as_slice()?, "sources")?;
    let d = py
        .detach(|| body_split::distances(ip, ix, w, &src))
        .map_err(err)?;
    Ok(PyArray1::from_vec(py, d))
}

/// The piece of `mask` holding `start`, its ring and its faces (`constrictions._piece_at`).
#[pyfunction]
fn piece_at<'py>(
    py: Python<'py>,
    indptr: PyReadonlyArray1<'_, i64>,
    indices: PyReadonlyArray1<'_, i64>,
    local_faces: PyReadonlyArray2<'_, i64>,
    mask: PyReadonlyArray1<'_, bool>,
    start: usize,
) -> PyResult<Bound<'py, PyTuple>> {
    let (ip, ix, m) = (indptr.as_slice()?, indices.as_slice()?, mask.as_slice()?);
    let lf = flat3(&local_faces, "local_faces")?;
    let p = py
        .detach(|| body_split::piece_at(ip, ix, lf, m, start))
        .map_err(err)?;
    PyTuple::new(
        py,
        [
            PyArray1::from_vec(py, p.vertices),
            PyArray1::from_vec(py, p.ring),
            PyArray1::from_vec(py, p.faces),
        ],
    )
}

/// A tube's girth profile from `base` (`constrictions.limb_profile`): per face its
/// distance from the rim, its area, and the rim's vertex ids; None without a border.
#[pyfunction]
fn limb_profile<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'_, f64>,
    faces: PyReadonlyArray2<'_, i64>,
    base: [f64; 3],
) -> PyResult<Option<Bound<'py, PyTuple>>> {
    let (v, f) = (flat3(&vertices, "vertices")?, flat3(&faces, "faces")?);
    let Some(p) = py
        .detach(|| body_split::limb_profile(v, f, base))
        .map_err(err)?
    else {
        return Ok(None);
    };
    Ok(Some(PyTuple::new(
        py,
        [
            PyArray1::from_vec(py, p.distance).into_any(),
            PyArray1::from_vec(py, p.area).into_any(),
            i64_array(py, &p.rim),
        ],
    )?))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(graph_distances, m)?)?;
    m.add_function(wrap_pyfunction!(piece_at, m)?)?;
    m.add_function(wrap_pyfunction!(limb_profile, m)?)?;
    Ok(())
}
