//! Bindings of `handhold_core::grasp` and `handhold_core::hand`: dicts and arrays in,
//! a dict out. No logic.

use std::str::FromStr;

use handhold_core::grasp::{
    self, Failure, GraspError, GraspOutcome, GraspParams, GraspType, Range, RegionCapsule, Request,
    SearchSettings, ThumbMode,
};
use handhold_core::hand::{Hand, Rot, N_ANGLES, N_DIGITS};
use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};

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
    let sc = &o.score;
    d.set_item(
        "score",
        (
            sc.total,
            sc.winding,
            sc.contacts,
            sc.thumb,
            sc.joints,
            sc.wrist,
        ),
    )?;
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

/// Many searches on all cores (or on `threads` threads): a list of (hand, region
/// segments, radii, params, obstacle) in, a list of result dicts (or an error string
/// each) out, in order.
#[pyfunction]
#[pyo3(signature = (requests, threads=None))]
fn grasp_many<'py>(
    py: Python<'py>,
    requests: Vec<BatchItem<'py>>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyList>> {
    let mut parsed = Vec::with_capacity(requests.len());
    for (hand, seg, rad, params, _) in &requests {
        parsed.push((
            hand_arg(hand)?,
            region_from(seg, rad)?,
            params_from(params)?,
        ));
    }
    let sdfs: Vec<Option<&handhold_core::sdf::Sdf>> = requests
        .iter()
        .map(|r| r.4.as_ref().map(|o| &o.inner))
        .collect();
    let batch: Vec<Request<'_>> = parsed
        .iter()
        .zip(&sdfs)
        .map(|((h, region, p), sdf)| Request {
            hand: h.hand(),
            region,
            obstacle: *sdf,
            params: p,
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
    let out = PyList::empty(py);
    for r in &results {
        match r {
            Ok(o) => out.append(outcome_dict(py, o)?)?,
            Err(e) => out.append(e.to_string())?,
        }
    }
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyHand>()?;
    m.add_function(wrap_pyfunction!(grasp_py, m)?)?;
    m.add_function(wrap_pyfunction!(grasp_many, m)?)?;
    m.add_function(wrap_pyfunction!(hand_segments, m)?)?;
    Ok(())
}
