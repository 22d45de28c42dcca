//! Bindings of `handhold_core::parts` (the kernels of the passes after the sweep) and of
//! a reusable inside test: array conversion and error mapping only.

use handhold_core::bvh::TriangleBvh;
use handhold_core::parts;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::err;

/// A (n, 3) array as a flat contiguous slice, or a clear error naming it.
pub(crate) fn flat3<'a, T: numpy::Element>(
    a: &'a PyReadonlyArray2<'_, T>,
    name: &str,
) -> PyResult<&'a [T]> {
    if a.as_array().ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (n, 3), got (n, {})",
            a.as_array().ncols()
        )));
    }
    a.as_slice()
        .map_err(|_| PyValueError::new_err(format!("{name} must be C-contiguous")))
}

pub(crate) fn ids(a: &[i64], name: &str) -> PyResult<Vec<usize>> {
    a.iter()
        .map(|&x| {
            usize::try_from(x)
                .map_err(|_| PyValueError::new_err(format!("{name}: {x} is negative")))
        })
        .collect()
}

pub(crate) fn i64_array<'py>(py: Python<'py>, v: &[usize]) -> Bound<'py, PyAny> {
    PyArray1::from_vec(py, v.iter().map(|&x| x as i64).collect()).into_any()
}

/// Pairs of faces sharing an edge (`constrictions._face_pairs`).
#[pyfunction]
fn face_pairs<'py>(
    py: Python<'py>,
    faces: PyReadonlyArray2<'_, i64>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let f = flat3(&faces, "faces")?;
    let (a, b) = py.detach(|| parts::face_pairs(f)).map_err(err)?;
    Ok((i64_array(py, &a), i64_array(py, &b)))
}

/// Unit normal of every face (`part_tubes._face_normals`), (m, 3).
#[pyfunction]
fn face_normals<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'_, f64>,
    faces: PyReadonlyArray2<'_, i64>,
) -> PyResult<Bound<'py, PyAny>> {
    let (v, f) = (flat3(&vertices, "vertices")?, flat3(&faces, "faces")?);
    let n = py.detach(|| parts::face_normals(v, f)).map_err(err)?;
    let m = n.len() / 3;
    Ok(PyArray1::from_vec(py, n).reshape([m, 3])?.into_any())
}

/// The body split's geometry of one face set (`constrictions._split_geometry`): local
/// vertex ids, local faces (m, 3), the edge graph's CSR, the face pairs, their
/// concavity and their shared edge's length where concave.
#[pyfunction]
fn split_geometry<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'_, f64>,
    faces: PyReadonlyArray2<'_, i64>,
) -> PyResult<Bound<'py, PyTuple>> {
    let (v, f) = (flat3(&vertices, "vertices")?, flat3(&faces, "faces")?);
    let g = py.detach(|| parts::split_geometry(v, f)).map_err(err)?;
    let m = g.local_faces.len() / 3;
    let lf = PyArray1::from_vec(py, g.local_faces.iter().map(|&x| x as i64).collect())
        .reshape([m, 3])?
        .into_any();
    PyTuple::new(
        py,
        [
            i64_array(py, &g.verts),
            lf,
            i64_array(py, &g.indptr),
            i64_array(py, &g.indices),
            PyArray1::from_vec(py, g.weights).into_any(),
            i64_array(py, &g.pa),
            i64_array(py, &g.pb),
            PyArray1::from_vec(py, g.concave).into_any(),
            PyArray1::from_vec(py, g.edge_len).into_any(),
        ],
    )
}

/// The whitespace-separated decimal numbers of `text` (a plain OFF file's body), each
/// rounded correctly as numpy's `fromstring` rounds it; None when a word is no number.
#[pyfunction]
fn parse_floats<'py>(py: Python<'py>, text: &str) -> Option<Bound<'py, PyAny>> {
    let nums: Vec<f64> = text
        .split_ascii_whitespace()
        .map(str::parse::<f64>)
        .collect::<Result<_, _>>()
        .ok()?;
    Some(PyArray1::from_vec(py, nums).into_any())
}

/// Per face its connected component (through shared edges), and their number.
#[pyfunction]
fn face_components<'py>(
    py: Python<'py>,
    faces: PyReadonlyArray2<'_, i64>,
) -> PyResult<(Bound<'py, PyAny>, usize)> {
    let f = flat3(&faces, "faces")?;
    let (lab, n) = py.detach(|| parts::face_components(f)).map_err(err)?;
    Ok((i64_array(py, &lab), n))
}

/// The longest edge's length (`Analyzer.run`'s refinement test).
#[pyfunction]
fn longest_edge(
    py: Python<'_>,
    vertices: PyReadonlyArray2<'_, f64>,
    faces: PyReadonlyArray2<'_, i64>,
) -> PyResult<f64> {
    let (v, f) = (flat3(&vertices, "vertices")?, flat3(&faces, "faces")?);
    py.detach(|| parts::longest_edge(v, f)).map_err(err)
}

/// trimesh's `merge_vertices` without its sort (`mesh.load_mesh`): the vertices kept
/// (ascending) and the faces renumbered, (m, 3).
#[pyfunction]
fn merge_vertices<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'_, f64>,
    faces: PyReadonlyArray2<'_, i64>,
    digits: i32,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let (v, f) = (flat3(&vertices, "vertices")?, flat3(&faces, "faces")?);
    let (keep, nf) = py
        .detach(|| parts::merge_vertices(v, f, digits))
        .map_err(err)?;
    let m = nf.len() / 3;
    Ok((
        i64_array(py, &keep),
        PyArray1::from_vec(py, nf).reshape([m, 3])?.into_any(),
    ))
}

/// Per vertex its component through the faces' edges (scipy's numbering), and their number.
#[pyfunction]
fn vertex_components<'py>(
    py: Python<'py>,
    faces: PyReadonlyArray2<'_, i64>,
    n_vertices: usize,
) -> PyResult<(Bound<'py, PyAny>, usize)> {
    let f = flat3(&faces, "faces")?;
    let (lab, n) = py
        .detach(|| parts::vertex_components(f, n_vertices))
        .map_err(err)?;
    Ok((i64_array(py, &lab), n))
}

/// Total genus of a closed mesh (`part_tubes.genus`).
#[pyfunction]
fn genus(py: Python<'_>, faces: PyReadonlyArray2<'_, i64>, n_vertices: usize) -> PyResult<i64> {
    let f = flat3(&faces, "faces")?;
    py.detach(|| parts::genus(f, n_vertices)).map_err(err)
}

/// One loop of `plane_loops`: points (k, 3), faces (k,), centre, radius, perimeter,
/// aspect, convexity.
type LoopOut<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    [f64; 3],
    f64,
    f64,
    f64,
    f64,
);

/// The closed loops of a plane section (`part_tubes._plane_loops`), or None when a
/// crossing does not close.
#[pyfunction]
fn plane_loops<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'_, f64>,
    faces: PyReadonlyArray2<'_, i64>,
    face_ids: PyReadonlyArray1<'_, i64>,
    d: PyReadonlyArray1<'_, f64>,
    normals: PyReadonlyArray2<'_, f64>,
) -> PyResult<Option<Vec<LoopOut<'py>>>> {
    let v = flat3(&vertices, "vertices")?;
    let f = flat3(&faces, "faces")?;
    let n = flat3(&normals, "normals")?;
    let fid = ids(face_ids.as_slice()?, "face_ids")?;
    let d = d.as_slice()?;
    let got = py
        .detach(|| parts::plane_loops(v, f, &fid, d, n))
        .map_err(err)?;
    let Some(loops) = got else {
        return Ok(None);
    };
    loops
        .into_iter()
        .map(|lp| {
            Ok((
                crate::v3_array(py, &lp.points)?,
                i64_array(py, &lp.faces),
                lp.centre,
                lp.radius,
                lp.perimeter,
                lp.aspect,
                lp.convexity,
            ))
        })
        .collect::<PyResult<Vec<_>>>()
        .map(Some)
}

/// Vertices (n', 3), faces (m', 3), parent (m',) and complete (`refine.split_long_edges`).
type RefinedOut<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    bool,
);

#[pyfunction]
fn split_long_edges<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'_, f64>,
    faces: PyReadonlyArray2<'_, i64>,
    max_edge: f64,
    max_faces: usize,
    max_rounds: usize,
) -> PyResult<RefinedOut<'py>> {
    let v: Vec<[f64; 3]> = flat3(&vertices, "vertices")?
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let f = flat3(&faces, "faces")?;
    let (v2, f2, parent, complete) = py
        .detach(|| parts::split_long_edges(&v, f, max_edge, max_faces, max_rounds))
        .map_err(err)?;
    let flat: Vec<i64> = f2.iter().flatten().copied().collect();
    let f2 = PyArray1::from_vec(py, flat)
        .reshape([f2.len(), 3])?
        .into_any();
    Ok((
        crate::v3_array(py, &v2)?,
        f2,
        i64_array(py, &parent),
        complete,
    ))
}

/// Mean geodesic distance to farthest-point samples over a CSR graph
/// (`constrictions._agd`).
#[pyfunction]
fn agd<'py>(
    py: Python<'py>,
    indptr: PyReadonlyArray1<'_, i64>,
    indices: PyReadonlyArray1<'_, i64>,
    weights: PyReadonlyArray1<'_, f64>,
    n_sources: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (ip, ix, w) = (indptr.as_slice()?, indices.as_slice()?, weights.as_slice()?);
    let f = py
        .detach(|| parts::agd(ip, ix, w, n_sources))
        .map_err(err)?;
    Ok(PyArray1::from_vec(py, f))
}

/// The nodes of `mask` reachable from `start` through `mask` (`constrictions._component`).
#[pyfunction]
fn component<'py>(
    py: Python<'py>,
    indptr: PyReadonlyArray1<'_, i64>,
    indices: PyReadonlyArray1<'_, i64>,
    mask: PyReadonlyArray1<'_, bool>,
    start: usize,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let (ip, ix, m) = (indptr.as_slice()?, indices.as_slice()?, mask.as_slice()?);
    let out = py
        .detach(|| parts::component(ip, ix, m, start))
        .map_err(err)?;
    Ok(PyArray1::from_vec(py, out))
}

/// A closed mesh's bounding-volume hierarchy, built once, for repeated inside tests.
#[pyclass(name = "InsideTest", module = "handhold._core", frozen)]
struct PyInsideTest {
    tree: TriangleBvh,
}

#[pymethods]
impl PyInsideTest {
    #[new]
    fn new(
        py: Python<'_>,
        vertices: PyReadonlyArray2<'_, f64>,
        faces: PyReadonlyArray2<'_, i64>,
    ) -> PyResult<Self> {
        let tris = crate::field::triangles(&vertices, &faces)?;
        Ok(PyInsideTest {
            tree: py.detach(|| TriangleBvh::new(tris)),
        })
    }

    /// Signed distance (negative inside) from each point (n, 3), as `signed_distance`.
    fn signed_distance(&self, points: PyReadonlyArray2<'_, f64>) -> PyResult<Vec<f64>> {
        let p = flat3(&points, "points")?;
        Ok(p.chunks_exact(3)
            .map(|c| self.tree.signed_distance([c[0], c[1], c[2]]))
            .collect())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyInsideTest>()?;
    m.add_function(wrap_pyfunction!(agd, m)?)?;
    m.add_function(wrap_pyfunction!(component, m)?)?;
    m.add_function(wrap_pyfunction!(face_pairs, m)?)?;
    m.add_function(wrap_pyfunction!(face_normals, m)?)?;
    m.add_function(wrap_pyfunction!(face_components, m)?)?;
    m.add_function(wrap_pyfunction!(genus, m)?)?;
    m.add_function(wrap_pyfunction!(longest_edge, m)?)?;
    m.add_function(wrap_pyfunction!(merge_vertices, m)?)?;
    m.add_function(wrap_pyfunction!(vertex_components, m)?)?;
    m.add_function(wrap_pyfunction!(plane_loops, m)?)?;
    m.add_function(wrap_pyfunction!(split_long_edges, m)?)?;
    m.add_function(wrap_pyfunction!(split_geometry, m)?)?;
    m.add_function(wrap_pyfunction!(parse_floats, m)?)?;
    Ok(())
}
