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

/// The faces with all three vertices in `mask` (`constrictions._faces_within`).
#[pyfunction]
fn faces_within<'py>(
    py: Python<'py>,
    local_faces: PyReadonlyArray2<'_, i64>,
    mask: PyReadonlyArray1<'_, bool>,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let (lf, m) = (flat3(&local_faces, "local_faces")?, mask.as_slice()?);
    let out = py.detach(|| body_split::faces_within(lf, m)).map_err(err)?;
    Ok(PyArray1::from_vec(py, out))
}

/// The branch of maximum `m`, its region's faces and face pairs
/// (`constrictions._branch_region`).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (indptr, indices, local_faces, pa, pb, f, label, m, below=None))]
fn branch_region<'py>(
    py: Python<'py>,
    indptr: PyReadonlyArray1<'_, i64>,
    indices: PyReadonlyArray1<'_, i64>,
    local_faces: PyReadonlyArray2<'_, i64>,
    pa: PyReadonlyArray1<'_, i64>,
    pb: PyReadonlyArray1<'_, i64>,
    f: PyReadonlyArray1<'_, f64>,
    label: PyReadonlyArray1<'_, i64>,
    m: usize,
    below: Option<(f64, f64)>,
) -> PyResult<Bound<'py, PyTuple>> {
    let (ip, ix, lf) = (
        indptr.as_slice()?,
        indices.as_slice()?,
        flat3(&local_faces, "local_faces")?,
    );
    let (a, b) = (ids(pa.as_slice()?, "pa")?, ids(pb.as_slice()?, "pb")?);
    let (fv, lab) = (f.as_slice()?, label.as_slice()?);
    let r = py
        .detach(|| body_split::branch_region(ip, ix, lf, &a, &b, fv, lab, m, below))
        .map_err(err)?;
    PyTuple::new(
        py,
        [
            PyArray1::from_vec(py, r.in_branch),
            PyArray1::from_vec(py, r.faces),
            PyArray1::from_vec(py, r.pairs),
        ],
    )
}

/// The length of every border loop of a face set (`constrictions._border_loop_lengths`).
#[pyfunction]
fn border_loop_lengths(
    py: Python<'_>,
    faces: PyReadonlyArray2<'_, i64>,
    points: PyReadonlyArray2<'_, f64>,
) -> PyResult<Vec<f64>> {
    let (f, p) = (flat3(&faces, "faces")?, flat3(&points, "points")?);
    py.detach(|| body_split::border_loop_lengths(f, p))
        .map_err(err)
}

/// Labels grown into the unlabelled (-1) faces across the face pairs
/// (`constrictions._absorb_slivers`).
#[pyfunction]
fn absorb_slivers<'py>(
    py: Python<'py>,
    pa: PyReadonlyArray1<'_, i64>,
    pb: PyReadonlyArray1<'_, i64>,
    labels: PyReadonlyArray1<'_, i64>,
    rounds: usize,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let (a, b) = (ids(pa.as_slice()?, "pa")?, ids(pb.as_slice()?, "pb")?);
    let mut l = labels.as_slice()?.to_vec();
    py.detach(|| body_split::absorb_slivers(&a, &b, &mut l, rounds))
        .map_err(err)?;
    Ok(PyArray1::from_vec(py, l))
}

/// Every face's mean of a per-node value (`constrictions._face_means`).
#[pyfunction]
fn face_means<'py>(
    py: Python<'py>,
    local_faces: PyReadonlyArray2<'_, i64>,
    values: PyReadonlyArray1<'_, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (lf, v) = (flat3(&local_faces, "local_faces")?, values.as_slice()?);
    let out = py.detach(|| body_split::face_means(lf, v)).map_err(err)?;
    Ok(PyArray1::from_vec(py, out))
}

/// How much the faces `sel` face outwards from their centre (`constrictions._convexity`).
#[pyfunction]
fn convexity(
    py: Python<'_>,
    vertices: PyReadonlyArray2<'_, f64>,
    faces: PyReadonlyArray2<'_, i64>,
    area: PyReadonlyArray1<'_, f64>,
    sel: PyReadonlyArray1<'_, bool>,
) -> PyResult<f64> {
    let (v, f) = (flat3(&vertices, "vertices")?, flat3(&faces, "faces")?);
    let (a, s) = (area.as_slice()?, sel.as_slice()?);
    py.detach(|| body_split::convexity(v, f, a, s)).map_err(err)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(graph_distances, m)?)?;
    m.add_function(wrap_pyfunction!(piece_at, m)?)?;
    m.add_function(wrap_pyfunction!(limb_profile, m)?)?;
    m.add_function(wrap_pyfunction!(faces_within, m)?)?;
    m.add_function(wrap_pyfunction!(branch_region, m)?)?;
    m.add_function(wrap_pyfunction!(border_loop_lengths, m)?)?;
    m.add_function(wrap_pyfunction!(absorb_slivers, m)?)?;
    m.add_function(wrap_pyfunction!(face_means, m)?)?;
    m.add_function(wrap_pyfunction!(convexity, m)?)?;
    Ok(())
}
