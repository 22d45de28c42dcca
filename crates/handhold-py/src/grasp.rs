//! Bindings of `handhold_core::grasp` and `handhold_core::hand`: dicts and arrays in,
//! a dict out (a batch: a dict of arrays, one row per grasp). No logic.

use std::str::FromStr;

use handhold_core::grasp::{
    self, Failure, GraspError, GraspOutcome, GraspParams, GraspType, Range, RealismScore,
    RegionCapsule, Request, SearchSettings, ThumbMode,
};
use handhold_core::hand::{Hand, Rot, N_ANGLES, N_DIGITS};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};

use crate::field::PySdf;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

fn bad(msg: String) -> PyErr {
    PyValueError::new_err(msg)
}

/// `d[key]`, or an error naming `what` (the dict) and the missing key.
fn get<'py>(d: &Bound<'py, PyDict>, what: &str, key: &str) -> PyResult<Bound<'py, PyAny>> {
    d.get_item(key)?
        .ok_or_else(|| bad(format!("{what}: missing key {key:?}")))
}

fn rows<const N: usize>(
    a: &PyReadonlyArray2<'_, f64>,
    name: &str,
    n: usize,
) -> PyResult<Vec<[f64; N]>> {
    let v = a.as_array();
    if v.nrows() != n || v.ncols() != N {
        return Err(bad(format!(
            "hand arrays: {name} must have shape ({n}, {N}), got ({}, {})",
            v.nrows(),
            v.ncols()
        )));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| std::array::from_fn(|k| r[k]))
        .collect())
}

fn hand_from(d: &Bound<'_, PyDict>) -> PyResult<Hand> {
    let origins: PyReadonlyArray2<'_, f64> = get(d, "hand arrays", "origins")?.extract()?;
    let rotations: PyReadonlyArray3<'_, f64> = get(d, "hand arrays", "rotations")?.extract()?;
    let lengths: PyReadonlyArray2<'_, f64> = get(d, "hand arrays", "lengths")?.extract()?;
    let radii: PyReadonlyArray2<'_, f64> = get(d, "hand arrays", "radii")?.extract()?;
    let lower: PyReadonlyArray2<'_, f64> = get(d, "hand arrays", "lower")?.extract()?;
    let upper: PyReadonlyArray2<'_, f64> = get(d, "hand arrays", "upper")?.extract()?;
    let palm_segments: PyReadonlyArray3<'_, f64> =
        get(d, "hand arrays", "palm_segments")?.extract()?;
    let palm_radii: PyReadonlyArray1<'_, f64> = get(d, "hand arrays", "palm_radii")?.extract()?;
    let mirror: bool = get(d, "hand arrays", "mirror")?.extract()?;
    let ratio: f64 = get(d, "hand arrays", "dip_pip_ratio")?.extract()?;
    let r = rotations.as_array();
    if r.shape() != [N_DIGITS, 3, 3] {
        return Err(bad(format!(
            "hand arrays: rotations must have shape (5, 3, 3), got {:?}",
            r.shape()
        )));
    }
    // Python gives matrices whose columns are the base axes; store by columns.
    let rots: Vec<Rot> = (0..N_DIGITS)
        .map(|k| std::array::from_fn(|c| std::array::from_fn(|row| r[[k, row, c]])))
        .collect();
    let ps = palm_segments.as_array();
    let pr = palm_radii.as_array();
    if ps.ndim() != 3 || ps.shape()[1] != 2 || ps.shape()[2] != 3 || ps.shape()[0] != pr.len() {
        return Err(bad(
            "hand arrays: palm_segments must be (P, 2, 3) with one radius each".into(),
        ));
    }
    let palm = (0..pr.len())
        .map(|i| {
            (
                [
                    [ps[[i, 0, 0]], ps[[i, 0, 1]], ps[[i, 0, 2]]],
                    [ps[[i, 1, 0]], ps[[i, 1, 1]], ps[[i, 1, 2]]],
                ],
                pr[i],
            )
        })
        .collect();
    let to5 = |v: Vec<[f64; 3]>| -> [[f64; 3]; N_DIGITS] { std::array::from_fn(|k| v[k]) };
    let to5x4 =
        |v: Vec<[f64; N_ANGLES]>| -> [[f64; N_ANGLES]; N_DIGITS] { std::array::from_fn(|k| v[k]) };
    Ok(Hand {
        origins_m: to5(rows::<3>(&origins, "origins", N_DIGITS)?),
        rotations: std::array::from_fn(|k| rots[k]),
        lengths_m: to5(rows::<3>(&lengths, "lengths", N_DIGITS)?),
        radii_m: to5(rows::<3>(&radii, "radii", N_DIGITS)?),
        lower_rad: to5x4(rows::<N_ANGLES>(&lower, "lower", N_DIGITS)?),
        upper_rad: to5x4(rows::<N_ANGLES>(&upper, "upper", N_DIGITS)?),
        palm_m: palm,
        mirror,
        dip_pip_ratio: ratio,
    })
}

/// A hand converted once (`_core.Hand(arrays)`), so repeated grasps with the same hand
/// skip reading its arrays.
#[pyclass(module = "handhold._core", name = "Hand", frozen)]
pub struct PyHand {
    inner: Hand,
}

#[pymethods]
impl PyHand {
    #[new]
    fn new(arrays: &Bound<'_, PyDict>) -> PyResult<Self> {
        Ok(PyHand {
            inner: hand_from(arrays)?,
        })
    }
}

/// A hand given as a converted [`PyHand`] or as its arrays (a dict).
enum HandArg<'py> {
    Converted(PyRef<'py, PyHand>),
    Arrays(Box<Hand>),
}

impl HandArg<'_> {
    fn hand(&self) -> &Hand {
        match self {
            HandArg::Converted(h) => &h.inner,
            HandArg::Arrays(h) => h,
        }
    }
}

fn hand_arg<'py>(hand: &Bound<'py, PyAny>) -> PyResult<HandArg<'py>> {
    if let Ok(h) = hand.cast::<PyHand>() {
        return Ok(HandArg::Converted(h.borrow()));
    }
    let d = hand.cast::<PyDict>().map_err(|_| {
        bad(format!(
            "hand: expected a dict of hand arrays or a _core.Hand, got {}",
            hand.get_type()
                .name()
                .map_or_else(|_| "?".to_string(), |n| n.to_string())
        ))
    })?;
    Ok(HandArg::Arrays(Box::new(hand_from(d)?)))
}

fn range(d: &Bound<'_, PyDict>, key: &str) -> PyResult<Range> {
    let (lo, hi): (f64, f64) = get(d, "grasp params", key)?.extract()?;
    Ok(Range { lo, hi })
}

/// A failure as (code, digit), digit −1 when it names none.
fn failure_tuple(f: Failure) -> (&'static str, i64) {
    let (code, digit) = f.code();
    (code, digit.map_or(-1, |d| d as i64))
}

fn core_err(e: GraspError) -> PyErr {
    bad(e.to_string())
}

fn params_from(params: &Bound<'_, PyDict>) -> PyResult<GraspParams> {
    let thumb: String = get(params, "grasp params", "thumb")?.extract()?;
    let kind: String = get(params, "grasp params", "grasp_type")?.extract()?;
    let digits: Vec<bool> = get(params, "grasp params", "digits")?.extract()?;
    if digits.len() != N_DIGITS {
        return Err(bad("grasp params: digits must have 5 flags".into()));
    }
    let depth = match params.get_item("depth")? {
        Some(v) if !v.is_none() => {
            let (lo, hi): (f64, f64) = v.extract()?;
            Some(Range { lo, hi })
        }
        _ => None,
    };
    Ok(GraspParams {
        position: range(params, "position")?,
        roll_rad: range(params, "roll_rad")?,
        tilt_rad: range(params, "tilt_rad")?,
        spread_rad: range(params, "spread_rad")?,
        depth,
        tolerance_m: get(params, "grasp params", "tolerance_m")?.extract()?,
        thumb: ThumbMode::from_str(&thumb).map_err(core_err)?,
        grasp_type: GraspType::from_str(&kind).map_err(core_err)?,
        digits: std::array::from_fn(|k| digits[k]),
        auto_fingers: get(params, "grasp params", "auto_fingers")?.extract()?,
        max_postures: get(params, "grasp params", "max_postures")?.extract()?,
        seed: get(params, "grasp params", "seed")?.extract()?,
        toward: match params.get_item("toward")? {
            Some(v) if !v.is_none() => v.extract()?,
            _ => [0.0; 3],
        },
    })
}

fn region_from(
    region_segments: &PyReadonlyArray3<'_, f64>,
    region_radii: &PyReadonlyArray1<'_, f64>,
) -> PyResult<Vec<RegionCapsule>> {
    let seg = region_segments.as_array();
    let rad = region_radii.as_array();
    if seg.ndim() != 3 || seg.shape()[1] != 2 || seg.shape()[2] != 3 || seg.shape()[0] != rad.len()
    {
        return Err(bad(format!(
            "region: segments must be (k, 2, 3) with k radii, got {:?} and {}",
            seg.shape(),
            rad.len()
        )));
    }
    Ok((0..rad.len())
        .map(|i| RegionCapsule {
            a: [seg[[i, 0, 0]], seg[[i, 0, 1]], seg[[i, 0, 2]]],
            b: [seg[[i, 1, 0]], seg[[i, 1, 1]], seg[[i, 1, 2]]],
            radius_m: rad[i],
        })
        .collect())
}

/// The score's terms in the order of Python's `RealismScore` (total first).
fn score_terms(sc: &RealismScore) -> [f64; 6] {
    [
        sc.total,
        sc.winding,
        sc.contacts,
        sc.thumb,
        sc.joints,
        sc.wrist,
    ]
}

fn outcome_dict<'py>(py: Python<'py>, o: &GraspOutcome) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("success", o.success)?;
    let rot: Vec<Vec<f64>> = (0..3)
        .map(|row| (0..3).map(|c| o.wrist.rot[c][row]).collect())
        .collect();
    d.set_item("wrist_rotation", rot)?;
    d.set_item("wrist_origin", o.wrist.origin.to_vec())?;
    d.set_item(
        "angles",
        o.angles.iter().map(|a| a.to_vec()).collect::<Vec<_>>(),
    )?;
    d.set_item("postures_tried", o.postures_tried)?;
    d.set_item("accepted", o.accepted)?;
    d.set_item("failure", o.failure.map(failure_tuple))?;
    d.set_item("wrist_params", o.wrist_params.to_vec())?;
    d.set_item("wrap", o.wrap_rad)?;
    d.set_item("grasp_type", o.grasp_type.as_str())?;
    let digits: Vec<(bool, bool, f64, f64)> = o
        .digits
        .iter()
        .map(|r| (r.takes_part, r.touches_region, r.winding_rad, r.ceiling_rad))
        .collect();
    d.set_item("digits", digits)?;
    d.set_item("thumb_opposition", o.thumb_opposition_rad)?;
    d.set_item("thumb_opposes", o.thumb_opposes)?;
    d.set_item("score", score_terms(&o.score))?;
    let segs = PyList::empty(py);
    for s in &o.segments {
        let digit: i64 = if s.digit == usize::MAX {
            -1
        } else {
            s.digit as i64
        };
        segs.append((
            digit,
            s.segment,
            s.state.as_str(),
            s.on_region,
            s.clearance_m,
            (s.start[0], s.start[1], s.start[2]),
            (s.end[0], s.end[1], s.end[2]),
            s.radius_m,
        ))?;
    }
    d.set_item("segments", segs)?;
    Ok(d)
}

/// The 15 digit capsules (and palm capsules) of a posture in the world, for tests that
/// compare the Rust kinematics with the Python reference.
#[pyfunction]
fn hand_segments<'py>(
    py: Python<'py>,
    hand: &Bound<'py, PyDict>,
    angles: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyList>> {
    let h = hand_from(hand)?;
    let a = rows::<N_ANGLES>(&angles, "angles", N_DIGITS)?;
    let out = PyList::empty(py);
    for (s, r) in h.palm_segments() {
        out.append((s[0].to_vec(), s[1].to_vec(), r))?;
    }
    for (d, ang) in a.iter().enumerate() {
        for (k, s) in h.digit_segments(d, ang).iter().enumerate() {
            out.append((s[0].to_vec(), s[1].to_vec(), h.radii_m[d][k]))?;
        }
    }
    Ok(out)
}

#[pyfunction]
#[pyo3(name = "grasp", signature = (hand, region_segments, region_radii, params, obstacle=None))]
fn grasp_py<'py>(
    py: Python<'py>,
    hand: &Bound<'py, PyAny>,
    region_segments: PyReadonlyArray3<'py, f64>,
    region_radii: PyReadonlyArray1<'py, f64>,
    params: &Bound<'py, PyDict>,
    obstacle: Option<PyRef<'py, PySdf>>,
) -> PyResult<Bound<'py, PyDict>> {
    let h = hand_arg(hand)?;
    let h = h.hand();
    let region = region_from(&region_segments, &region_radii)?;
    let gp = params_from(params)?;
    let sdf = obstacle.as_ref().map(|o| &o.inner);
    let o = py
        .detach(|| grasp::grasp(h, &region, sdf, &gp, &SearchSettings::default()))
        .map_err(core_err)?;
    outcome_dict(py, &o)
}

type BatchItem<'py> = (
    Bound<'py, PyAny>,
    PyReadonlyArray3<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    Bound<'py, PyDict>,
    Option<PyRef<'py, PySdf>>,
);

/// Codes of names (a failure reason, a grasp type, a segment state) for the columns of
/// a batch: each name once, in order of first use.
#[derive(Default)]
struct Names(Vec<&'static str>);

impl Names {
    fn code(&mut self, name: &'static str) -> i64 {
        let i = self.0.iter().position(|&n| n == name).unwrap_or_else(|| {
            self.0.push(name);
            self.0.len() - 1
        });
        i as i64
    }
}

/// The outcomes of a batch as columns, one row per grasp (segments: one row per
/// capsule, grasp `i`'s rows `seg_offsets[i]..seg_offsets[i + 1]`).
#[derive(Default)]
struct Columns {
    success: Vec<bool>,
    wrist: Vec<f64>,
    angles: Vec<f64>,
    postures_tried: Vec<i64>,
    accepted: Vec<i64>,
    failure: Vec<i64>,
    failure_digit: Vec<i64>,
    failure_names: Names,
    wrist_params: Vec<f64>,
    wrap: Vec<f64>,
    grasp_type: Vec<i64>,
    type_names: Names,
    takes_part: Vec<bool>,
    touches_region: Vec<bool>,
    winding: Vec<f64>,
    ceiling: Vec<f64>,
    thumb_opposition: Vec<f64>,
    thumb_opposes: Vec<bool>,
    score: Vec<f64>,
    seg_offsets: Vec<i64>,
    seg_digit: Vec<i64>,
    seg_index: Vec<i64>,
    seg_state: Vec<i64>,
    state_names: Names,
    seg_on_region: Vec<bool>,
    seg_clearance: Vec<f64>,
    seg_start: Vec<f64>,
    seg_end: Vec<f64>,
    seg_radius: Vec<f64>,
}

impl Columns {
    /// A row of `o`, the same values as [`outcome_dict`] gives.
    fn push(&mut self, o: &GraspOutcome) {
        self.success.push(o.success);
        for row in 0..3 {
            self.wrist.extend((0..3).map(|c| o.wrist.rot[c][row]));
            self.wrist.push(o.wrist.origin[row]);
        }
        self.wrist.extend([0.0, 0.0, 0.0, 1.0]);
        self.angles.extend(o.angles.iter().flatten());
        self.postures_tried.push(o.postures_tried as i64);
        self.accepted.push(o.accepted as i64);
        let (code, digit) = match o.failure.map(failure_tuple) {
            Some((name, digit)) => (self.failure_names.code(name), digit),
            None => (-1, -1),
        };
        self.failure.push(code);
        self.failure_digit.push(digit);
        self.wrist_params.extend(o.wrist_params);
        self.wrap.push(o.wrap_rad);
        self.grasp_type
            .push(self.type_names.code(o.grasp_type.as_str()));
        for r in &o.digits {
            self.takes_part.push(r.takes_part);
            self.touches_region.push(r.touches_region);
            self.winding.push(r.winding_rad);
            self.ceiling.push(r.ceiling_rad);
        }
        self.thumb_opposition.push(o.thumb_opposition_rad);
        self.thumb_opposes.push(o.thumb_opposes);
        self.score.extend(score_terms(&o.score));
        if self.seg_offsets.is_empty() {
            self.seg_offsets.push(0);
        }
        for sg in &o.segments {
            self.seg_digit.push(if sg.digit == usize::MAX {
                -1
            } else {
                sg.digit as i64
            });
            self.seg_index.push(sg.segment as i64);
            self.seg_state
                .push(self.state_names.code(sg.state.as_str()));
            self.seg_on_region.push(sg.on_region);
            self.seg_clearance.push(sg.clearance_m);
            self.seg_start.extend(sg.start);
            self.seg_end.extend(sg.end);
            self.seg_radius.push(sg.radius_m);
        }
        self.seg_offsets.push(self.seg_digit.len() as i64);
    }

    fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let n = self.success.len();
        let m = self.seg_digit.len();
        let d = PyDict::new(py);
        d.set_item("success", PyArray1::from_vec(py, self.success))?;
        d.set_item(
            "wrist",
            PyArray1::from_vec(py, self.wrist).reshape([n, 4, 4])?,
        )?;
        d.set_item(
            "angles",
            PyArray1::from_vec(py, self.angles).reshape([n, N_DIGITS, N_ANGLES])?,
        )?;
        d.set_item(
            "postures_tried",
            PyArray1::from_vec(py, self.postures_tried),
        )?;
        d.set_item("accepted", PyArray1::from_vec(py, self.accepted))?;
        d.set_item("failure", PyArray1::from_vec(py, self.failure))?;
        d.set_item("failure_digit", PyArray1::from_vec(py, self.failure_digit))?;
        d.set_item("failure_names", self.failure_names.0)?;
        d.set_item(
            "wrist_params",
            PyArray1::from_vec(py, self.wrist_params).reshape([n, 5])?,
        )?;
        d.set_item("wrap", PyArray1::from_vec(py, self.wrap))?;
        d.set_item("grasp_type", PyArray1::from_vec(py, self.grasp_type))?;
        d.set_item("type_names", self.type_names.0)?;
        for (key, v) in [
            ("takes_part", self.takes_part),
            ("touches_region", self.touches_region),
        ] {
            d.set_item(key, PyArray1::from_vec(py, v).reshape([n, N_DIGITS])?)?;
        }
        for (key, v) in [("winding", self.winding), ("ceiling", self.ceiling)] {
            d.set_item(key, PyArray1::from_vec(py, v).reshape([n, N_DIGITS])?)?;
        }
        d.set_item(
            "thumb_opposition",
            PyArray1::from_vec(py, self.thumb_opposition),
        )?;
        d.set_item("thumb_opposes", PyArray1::from_vec(py, self.thumb_opposes))?;
        d.set_item("score", PyArray1::from_vec(py, self.score).reshape([n, 6])?)?;
        let mut offsets = self.seg_offsets;
        if offsets.is_empty() {
            offsets.push(0);
        }
        d.set_item("seg_offsets", PyArray1::from_vec(py, offsets))?;
        d.set_item("seg_digit", PyArray1::from_vec(py, self.seg_digit))?;
        d.set_item("seg_index", PyArray1::from_vec(py, self.seg_index))?;
        d.set_item("seg_state", PyArray1::from_vec(py, self.seg_state))?;
        d.set_item("state_names", self.state_names.0)?;
        d.set_item("seg_on_region", PyArray1::from_vec(py, self.seg_on_region))?;
        d.set_item("seg_clearance", PyArray1::from_vec(py, self.seg_clearance))?;
        d.set_item(
            "seg_start",
            PyArray1::from_vec(py, self.seg_start).reshape([m, 3])?,
        )?;
        d.set_item(
            "seg_end",
            PyArray1::from_vec(py, self.seg_end).reshape([m, 3])?,
        )?;
        d.set_item("seg_radius", PyArray1::from_vec(py, self.seg_radius))?;
        Ok(d)
    }
}

/// Many searches on all cores (or on `threads` threads): a list of (hand, region
/// segments, radii, params, obstacle) in; out, a dict of columns (one row per request,
/// in order; see [`Columns`]) and `errors`, a list of (index, message) of the requests
/// the core refused (their rows are empty outcomes). Requests that share a params dict
/// or a region's arrays are converted once.
#[pyfunction]
#[pyo3(signature = (requests, threads=None))]
fn grasp_many<'py>(
    py: Python<'py>,
    requests: Vec<BatchItem<'py>>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    // Each distinct params dict and region (by its arrays' addresses) converted once.
    let mut params: Vec<(usize, GraspParams)> = Vec::new();
    let mut regions: Vec<((usize, usize), Vec<RegionCapsule>)> = Vec::new();
    let mut which = Vec::with_capacity(requests.len());
    let mut hands = Vec::with_capacity(requests.len());
    for (hand, seg, rad, dict, _) in &requests {
        hands.push(hand_arg(hand)?);
        let key = dict.as_ptr() as usize;
        let pi = match params.iter().rposition(|e| e.0 == key) {
            Some(i) => i,
            None => {
                params.push((key, params_from(dict)?));
                params.len() - 1
            }
        };
        let rkey = (seg.data() as usize, rad.data() as usize);
        let ri = match regions.iter().rposition(|e| e.0 == rkey) {
            Some(i) => i,
            None => {
                regions.push((rkey, region_from(seg, rad)?));
                regions.len() - 1
            }
        };
        which.push((pi, ri));
    }
    let batch: Vec<Request<'_>> = requests
        .iter()
        .zip(&hands)
        .zip(&which)
        .map(|((r, h), &(pi, ri))| Request {
            hand: h.hand(),
            region: &regions[ri].1,
            obstacle: r.4.as_ref().map(|o| &o.inner),
            params: &params[pi].1,
        })
        .collect();
    let settings = SearchSettings::default();
    let results = match threads {
        None => py.detach(|| grasp::grasp_many(&batch, &settings)),
        Some(0) => {
            return Err(PyValueError::new_err(
                "threads must be a positive number of threads, got 0",
            ))
        }
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| PyRuntimeError::new_err(format!("grasp_many threads: {e}")))?;
            py.detach(|| pool.install(|| grasp::grasp_many(&batch, &settings)))
        }
    };
    let mut cols = Columns::default();
    let errors = PyList::empty(py);
    let empty = GraspOutcome::empty();
    for (i, r) in results.iter().enumerate() {
        match r {
            Ok(o) => cols.push(o),
            Err(e) => {
                errors.append((i, e.to_string()))?;
                cols.push(&empty);
            }
        }
    }
    let d = cols.into_dict(py)?;
    d.set_item("errors", errors)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyHand>()?;
    m.add_function(wrap_pyfunction!(grasp_py, m)?)?;
    m.add_function(wrap_pyfunction!(grasp_many, m)?)?;
    m.add_function(wrap_pyfunction!(hand_segments, m)?)?;
    Ok(())
}
