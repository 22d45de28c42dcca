//! PyO3 bindings of `handhold-core`: array conversion and error mapping only.

use std::collections::BTreeMap;
use std::sync::Arc;

use handhold_core::bubble::{self, Loop, Scratch};
use handhold_core::mesh::{Mesh, MeshReport, NONE};
use handhold_core::plumber::{EndKind, Neighbour, Plumber, PlumberParams, ScaleStats, Tube};
use handhold_core::CoreError;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

mod body_split;
mod capsule;
mod field;
mod grasp;
mod ik;
mod parts;

fn err(e: CoreError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn v3_array<'py>(py: Python<'py>, pts: &[[f64; 3]]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = pts.iter().flat_map(|p| p.iter().copied()).collect();
    Ok(PyArray1::from_vec(py, flat)
        .reshape([pts.len(), 3])?
        .into_any())
}

fn labels<'py>(py: Python<'py>, v: &[u32]) -> Bound<'py, PyAny> {
    let out: Vec<i64> = v
        .iter()
        .map(|&x| if x == NONE { -1 } else { x as i64 })
        .collect();
    PyArray1::from_vec(py, out).into_any()
}

fn read_mesh(
    vertices: PyReadonlyArray2<'_, f64>,
    faces: PyReadonlyArray2<'_, i64>,
) -> PyResult<Mesh> {
    let v = vertices.as_array();
    let f = faces.as_array();
    if v.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "vertices must have shape (n, 3), got (n, {})",
            v.ncols()
        )));
    }
    if f.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "faces must have shape (m, 3), got (m, {})",
            f.ncols()
        )));
    }
    let pos: Vec<[f64; 3]> = v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    let mut tri = Vec::with_capacity(f.nrows());
    for (i, r) in f.rows().into_iter().enumerate() {
        if r.iter().any(|&x| x < 0) {
            return Err(PyValueError::new_err(format!(
                "face {i} has a negative vertex index ({}, {}, {})",
                r[0], r[1], r[2]
            )));
        }
        tri.push([r[0] as u64, r[1] as u64, r[2] as u64]);
    }
    Mesh::new(pos, tri).map_err(err)
}

fn loop_dict<'py>(py: Python<'py>, l: &Loop) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("points", v3_array(py, &l.points)?)?;
    d.set_item("half_edges", PyArray1::from_slice(py, &l.half_edges))?;
    d.set_item("faces", PyArray1::from_slice(py, &l.faces))?;
    d.set_item("length", l.length)?;
    d.set_item("barycentre", l.barycentre.to_vec())?;
    d.set_item("mean_normal", l.mean_normal.to_vec())?;
    d.set_item("radius", l.radius)?;
    d.set_item("convexity", l.convexity)?;
    d.set_item("closed", l.closed)?;
    Ok(d)
}

fn report_dict<'py>(py: Python<'py>, r: &MeshReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("n_vertices", r.n_vertices)?;
    d.set_item("n_faces", r.n_faces)?;
    d.set_item("n_edges", r.n_edges)?;
    d.set_item("boundary_edges", r.boundary_edges)?;
    d.set_item("non_manifold_edges", r.non_manifold_edges)?;
    d.set_item("inconsistent_edges", r.inconsistent_edges)?;
    d.set_item("non_manifold_vertices", r.non_manifold_vertices)?;
    d.set_item("unreferenced_vertices", r.unreferenced_vertices)?;
    d.set_item("degenerate_faces", r.degenerate_faces)?;
    d.set_item("components", r.components)?;
    d.set_item("euler", r.euler)?;
    d.set_item("first_boundary_edge", r.first_boundary_edge)?;
    d.set_item("first_non_manifold_edge", r.first_non_manifold_edge)?;
    d.set_item("first_inconsistent_edge", r.first_inconsistent_edge)?;
    d.set_item("first_non_manifold_vertex", r.first_non_manifold_vertex)?;
    d.set_item("first_degenerate_face", r.first_degenerate_face)?;
    Ok(d)
}

/// A tube end or a neighbour as (word, id), id −1 when it names no tube or body.
type KindTuple = (&'static str, i64);

fn end_tuple(e: EndKind) -> KindTuple {
    (e.as_str(), e.tube().map_or(-1, i64::from))
}

fn neighbour_tuple(n: Neighbour) -> KindTuple {
    (n.as_str(), n.id().map_or(-1, i64::from))
}

fn stats_dict<'py>(py: Python<'py>, s: &ScaleStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("radius", s.radius)?;
    d.set_item("seed_vertices", s.seed_vertices)?;
    d.set_item("clusters", s.clusters)?;
    d.set_item("clusters_dropped_small", s.clusters_dropped_small)?;
    d.set_item("clusters_already_owned", s.clusters_already_owned)?;
    d.set_item("medial_failed", s.medial_failed)?;
    d.set_item("tubes", s.tubes)?;
    d.set_item("tubes_dropped_short", s.tubes_dropped_short)?;
    d.set_item("tubes_dropped_flat", s.tubes_dropped_flat)?;
    Ok(d)
}

fn tube_dict<'py>(py: Python<'py>, t: &Tube) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("scale_index", t.scale_index)?;
    d.set_item("scale_radius", t.scale_radius)?;
    let secs = PyList::empty(py);
    for s in &t.sections {
        let sd = loop_dict(py, &s.lp)?;
        sd.set_item("is_medial", s.is_medial)?;
        secs.append(sd)?;
    }
    d.set_item("sections", secs)?;
    d.set_item("ends", vec![end_tuple(t.ends[0]), end_tuple(t.ends[1])])?;
    d.set_item("faces", PyArray1::from_slice(py, &t.faces))?;
    d.set_item(
        "cap_faces",
        vec![
            PyArray1::from_slice(py, &t.cap_faces[0]),
            PyArray1::from_slice(py, &t.cap_faces[1]),
        ],
    )?;
    d.set_item("convexity", t.convexity)?;
    d.set_item("seed_vertex", t.seed_vertex)?;
    Ok(d)
}

/// Mesh topology plus Plumber's state for repeated work on one mesh.
#[pyclass(module = "handhold._core")]
struct Analyzer {
    mesh: Arc<Mesh>,
    plumber: Option<Plumber>,
}

#[pymethods]
impl Analyzer {
    #[new]
    fn new(
        vertices: PyReadonlyArray2<'_, f64>,
        faces: PyReadonlyArray2<'_, i64>,
    ) -> PyResult<Self> {
        Ok(Analyzer {
            mesh: Arc::new(read_mesh(vertices, faces)?),
            plumber: None,
        })
    }

    #[getter]
    fn diagonal(&self) -> f64 {
        self.mesh.diagonal
    }

    fn check<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mesh = Arc::clone(&self.mesh);
        let r = py.detach(move || mesh.check());
        report_dict(py, &r)
    }

    #[pyo3(signature = (centre, radius, seeds))]
    fn bubble<'py>(
        &self,
        py: Python<'py>,
        centre: [f64; 3],
        radius: f64,
        seeds: Vec<u32>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut s = Scratch::new(&self.mesh);
        let b = bubble::bubble(&self.mesh, &mut s, centre, radius, &seeds).map_err(err)?;
        let d = PyDict::new(py);
        d.set_item("centre", b.centre.to_vec())?;
        d.set_item("radius", b.radius)?;
        d.set_item("vertices", PyArray1::from_slice(py, &b.vertices))?;
        let faces = bubble::component_faces(&self.mesh, &b.vertices);
        d.set_item("faces", PyArray1::from_vec(py, faces))?;
        let loops = PyList::empty(py);
        for l in &b.loops {
            loops.append(loop_dict(py, l)?)?;
        }
        d.set_item("loops", loops)?;
        Ok(d)
    }

    /// Per vertex at `radius`: (number of loops, longest loop length, second longest),
    /// with Plumber's parameters `params` (Python passes `sample_spacing_factor` 0 for
    /// the exact count at every vertex).
    fn classify<'py>(
        &self,
        py: Python<'py>,
        radius: f64,
        params: BTreeMap<String, f64>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let p = Plumber::new(Arc::clone(&self.mesh), plumber_params(params)?).map_err(err)?;
        let vb = py.detach(|| p.classify(radius)).map_err(err)?;
        let n: Vec<u32> = vb.iter().map(|b| b.n_loops).collect();
        let l0: Vec<f64> = vb.iter().map(|b| b.len0).collect();
        let l1: Vec<f64> = vb.iter().map(|b| b.len1).collect();
        Ok((
            PyArray1::from_vec(py, n).into_any(),
            PyArray1::from_vec(py, l0).into_any(),
            PyArray1::from_vec(py, l1).into_any(),
        ))
    }

    /// Starts a multi-scale run with Plumber's parameters `params`.
    fn start(&mut self, params: BTreeMap<String, f64>) -> PyResult<()> {
        self.plumber =
            Some(Plumber::new(Arc::clone(&self.mesh), plumber_params(params)?).map_err(err)?);
        Ok(())
    }

    fn run_scale<'py>(
        &mut self,
        py: Python<'py>,
        radius: f64,
        scale_index: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = self
            .plumber
            .as_mut()
            .ok_or_else(|| PyRuntimeError::new_err("call start() before run_scale()"))?;
        let st = py
            .detach(|| p.run_scale(radius, scale_index))
            .map_err(err)?;
        stats_dict(py, &st)
    }

    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self
            .plumber
            .take()
            .ok_or_else(|| PyRuntimeError::new_err("call start() before finish()"))?;
        let a = py.detach(move || p.finish());
        let d = PyDict::new(py);
        let tubes = PyList::empty(py);
        for t in &a.tubes {
            tubes.append(tube_dict(py, t)?)?;
        }
        d.set_item("tubes", tubes)?;
        d.set_item("face_tube", labels(py, &a.face_tube))?;
        d.set_item("face_body", labels(py, &a.face_body))?;
        d.set_item("face_is_cap", PyArray1::from_vec(py, a.face_is_cap))?;
        d.set_item("n_bodies", a.n_bodies)?;
        let graph: Vec<[KindTuple; 2]> = a
            .graph
            .iter()
            .map(|g| [neighbour_tuple(g[0]), neighbour_tuple(g[1])])
            .collect();
        d.set_item("graph", graph)?;
        let stats = PyList::empty(py);
        for s in &a.stats {
            stats.append(stats_dict(py, s)?)?;
        }
        d.set_item("stats", stats)?;
        let dropped = PyList::empty(py);
        for fs in a.dropped_faces {
            dropped.append(PyArray1::from_vec(py, fs))?;
        }
        d.set_item("dropped_faces", dropped)?;
        Ok(d)
    }
}

/// [`PlumberParams`] from Python's dict of the fields the core takes (the field list
/// and the checks are the core's: [`PlumberParams::from_fields`]).
fn plumber_params(params: BTreeMap<String, f64>) -> PyResult<PlumberParams> {
    PlumberParams::from_fields(params.iter().map(|(k, &v)| (k.as_str(), v))).map_err(err)
}

/// The Rust defaults of [`PlumberParams`], by field name, so that a Python test can check
/// they are the values of `handhold.shape.PlumberParams` (the one place users see).
#[pyfunction]
fn plumber_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in PlumberParams::default().fields() {
        d.set_item(name, value)?;
    }
    Ok(d)
}

/// The core's check of one Plumber parameter (the one validator, see
/// [`PlumberParams::check`]): `ValueError` naming the field and its range.
#[pyfunction]
fn check_plumber_param(name: &str, value: f64) -> PyResult<()> {
    PlumberParams::check(name, value).map_err(err)
}

/// The stop rules' words in the order of the core's `EndKind`.
#[pyfunction]
fn stop_rules() -> Vec<&'static str> {
    EndKind::WORDS.to_vec()
}

/// The neighbour kinds' words in the order of the core's `Neighbour`.
#[pyfunction]
fn neighbour_kinds() -> Vec<&'static str> {
    Neighbour::WORDS.to_vec()
}

/// The merge tree of `f`'s superlevel sets on a CSR graph (see
/// `handhold_core::merge_tree`): per vertex its branch's maximum, and the persistent
/// maxima with their death levels.
type MergeTreeOut<'py> = (Bound<'py, PyAny>, Vec<(usize, f64)>);

#[pyfunction]
fn merge_tree<'py>(
    py: Python<'py>,
    f: PyReadonlyArray1<'_, f64>,
    indptr: PyReadonlyArray1<'_, i64>,
    indices: PyReadonlyArray1<'_, i64>,
    min_persistence: f64,
) -> PyResult<MergeTreeOut<'py>> {
    let f = f.as_slice()?;
    let to_usize = |a: &[i64], name: &str, bound: usize| -> PyResult<Vec<usize>> {
        a.iter()
            .map(|&x| {
                usize::try_from(x)
                    .ok()
                    .filter(|&u| u <= bound)
                    .ok_or_else(|| PyValueError::new_err(format!("{name}: {x} out of range")))
            })
            .collect()
    };
    let ix = to_usize(indices.as_slice()?, "indices", f.len().saturating_sub(1))?;
    let ip = to_usize(indptr.as_slice()?, "indptr", ix.len())?;
    if ip.len() != f.len() + 1 || ip.windows(2).any(|w| w[0] > w[1]) {
        return Err(PyValueError::new_err(
            "indptr must be non-decreasing with one entry per vertex plus one",
        ));
    }
    let (label, pers) =
        py.detach(|| handhold_core::merge_tree::merge_tree(f, &ip, &ix, min_persistence));
    let label: Vec<i64> = label.into_iter().map(|x| x as i64).collect();
    Ok((PyArray1::from_vec(py, label).into_any(), pers))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Analyzer>()?;
    m.add_function(wrap_pyfunction!(plumber_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(check_plumber_param, m)?)?;
    m.add_function(wrap_pyfunction!(stop_rules, m)?)?;
    m.add_function(wrap_pyfunction!(neighbour_kinds, m)?)?;
    m.add_function(wrap_pyfunction!(merge_tree, m)?)?;
    capsule::register(m)?;
    grasp::register(m)?;
    field::register(m)?;
    ik::register(m)?;
    parts::register(m)?;
    body_split::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
