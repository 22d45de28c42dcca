//! Bindings of `handhold_core::sdf` and `handhold_core::bvh`: the object field and exact
//! signed distances to a mesh. Arrays in, arrays out; no logic.

use handhold_core::bvh::{self, TriangleBvh};
use handhold_core::sdf::Sdf;
use numpy::{PyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

fn bad(msg: String) -> PyErr {
    PyValueError::new_err(msg)
}

pub(crate) fn triangles(
    vertices: &PyReadonlyArray2<'_, f64>,
    faces: &PyReadonlyArray2<'_, i64>,
) -> PyResult<Vec<[[f64; 3]; 3]>> {
    let v = vertices.as_array();
    let f = faces.as_array();
    if v.ncols() != 3 || f.ncols() != 3 {
        return Err(bad(format!(
            "vertices and faces must have shapes (n, 3) and (m, 3), got ({}, {}) and ({}, {})",
            v.nrows(),
            v.ncols(),
            f.nrows(),
            f.ncols()
        )));
    }
    let pos: Vec<[f64; 3]> = v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    let mut tri = Vec::with_capacity(f.nrows());
    for (i, r) in f.rows().into_iter().enumerate() {
        if let Some(&x) = r.iter().find(|&&x| x < 0) {
            return Err(bad(format!(
                "face {i} refers to vertex {x}, but indices start at 0 (the mesh has {} vertices)",
                pos.len()
            )));
        }
        tri.push([r[0] as u64, r[1] as u64, r[2] as u64]);
    }
    bvh::triangles(&pos, &tri).map_err(|e| bad(e.to_string()))
}

/// A signed distance field held on the Rust side, built once per object.
#[pyclass(module = "handhold._core", name = "Sdf", frozen)]
pub struct PySdf {
    pub(crate) inner: Sdf,
}

#[pymethods]
impl PySdf {
    #[new]
    fn new(origin: [f64; 3], pitch: f64, values: PyReadonlyArray3<'_, f32>) -> PyResult<Self> {
        let v = values.as_array();
        if !(pitch.is_finite() && pitch > 0.0 && origin.iter().all(|x| x.is_finite())) {
            return Err(bad(
                "obstacle: origin must be finite and pitch positive".into()
            ));
        }
        let (nx, ny, nz) = (v.shape()[0], v.shape()[1], v.shape()[2]);
        // Python gives values[i, j, k] (x first); store x fastest.
        let flat: Vec<f32> = v.t().iter().copied().collect();
        let inner =
            Sdf::from_values(origin, pitch, [nx, ny, nz], &flat).map_err(|e| bad(e.to_string()))?;
        Ok(PySdf { inner })
    }

    /// The field of a closed mesh (see `handhold_core::sdf`).
    #[staticmethod]
    fn from_mesh(
        py: Python<'_>,
        vertices: PyReadonlyArray2<'_, f64>,
        faces: PyReadonlyArray2<'_, i64>,
        pitch: f64,
        margin: f64,
        max_nodes: usize,
    ) -> PyResult<Self> {
        let tris = triangles(&vertices, &faces)?;
        // Without the GIL, so Python can show progress while it builds.
        let inner = py
            .detach(|| Sdf::from_triangles(&tris, pitch, margin, max_nodes))
            .map_err(|e| bad(e.to_string()))?;
        Ok(PySdf { inner })
    }

    /// The field at points (n, 3).
    fn sample(&self, points: PyReadonlyArray2<'_, f64>) -> Vec<f64> {
        points
            .as_array()
            .rows()
            .into_iter()
            .map(|r| self.inner.sample([r[0], r[1], r[2]]))
            .collect()
    }

    #[getter]
    fn origin(&self) -> [f64; 3] {
        self.inner.origin
    }

    #[getter]
    fn pitch(&self) -> f64 {
        self.inner.pitch
    }

    /// (nx, ny, nz).
    #[getter]
    fn dims(&self) -> [usize; 3] {
        self.inner.dims
    }

    /// The node values, x fastest (reshape to (nz, ny, nx)).
    fn values_flat<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_vec(py, self.inner.node_values())
    }
}

/// Exact signed distances (negative inside) from points (n, 3) to a closed mesh, and the
/// nearest face of each.
#[pyfunction]
fn signed_distance(
    vertices: PyReadonlyArray2<'_, f64>,
    faces: PyReadonlyArray2<'_, i64>,
    points: PyReadonlyArray2<'_, f64>,
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let tree = TriangleBvh::new(triangles(&vertices, &faces)?);
    let p = points.as_array();
    if p.ncols() != 3 {
        return Err(bad(format!(
            "points must have shape (n, 3), got (n, {})",
            p.ncols()
        )));
    }
    let mut dist = Vec::with_capacity(p.nrows());
    let mut face = Vec::with_capacity(p.nrows());
    for r in p.rows() {
        let q = [r[0], r[1], r[2]];
        let n = tree.nearest(q);
        let d = n.distance2.sqrt();
        dist.push(if tree.contains(q) { -d } else { d });
        face.push(n.face);
    }
    Ok((dist, face))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySdf>()?;
    m.add_function(wrap_pyfunction!(signed_distance, m)?)?;
    Ok(())
}
