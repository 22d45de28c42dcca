//! Bindings of `handhold_core::ik`: arrays of arm problems in, arrays of solutions out.

use handhold_core::geom::normalize;
use handhold_core::ik::{self, ArmLimits, ArmParams, ArmRequest, IkError, M3};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn bad(msg: String) -> PyErr {
    PyValueError::new_err(msg)
}

fn limits_from(
    ranges: &PyReadonlyArray1<'_, f64>,
    cones: &PyReadonlyArray2<'_, f64>,
) -> PyResult<ArmLimits> {
    let r = ranges.as_slice()?;
    if r.len() != 10 {
        return Err(bad(format!(
            "arm limits must be 10 numbers (twist, elbow, pronation, flexion, deviation as low, high), got {}",
            r.len()
        )));
    }
    let c = cones.as_array();
    if c.ncols() != 4 {
        return Err(bad(format!(
            "forbidden cones must be (k, 4): axis x y z and half-angle, got (k, {})",
            c.ncols()
        )));
    }
    Ok(ArmLimits {
        twist: (r[0], r[1]),
        elbow: (r[2], r[3]),
        pronation: (r[4], r[5]),
        flexion: (r[6], r[7]),
        deviation: (r[8], r[9]),
        forbidden_cones: c
            .rows()
            .into_iter()
            .map(|row| (normalize([row[0], row[1], row[2]]), row[3]))
            .collect(),
    })
}

/// Solve `n` arms in one call; see `handhold.human.ik.solve_arms`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (upper_m, lower_m, right, wrist, hand, swivel_hint, ranges, cones))]
fn solve_arms<'py>(
    py: Python<'py>,
    upper_m: PyReadonlyArray1<'py, f64>,
    lower_m: PyReadonlyArray1<'py, f64>,
    right: PyReadonlyArray1<'py, bool>,
    wrist: PyReadonlyArray2<'py, f64>,
    hand: PyReadonlyArray3<'py, f64>,
    swivel_hint: PyReadonlyArray1<'py, f64>,
    ranges: PyReadonlyArray1<'py, f64>,
    cones: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let limits = limits_from(&ranges, &cones)?;
    let (u, l, s, w, h, hint) = (
        upper_m.as_array(),
        lower_m.as_array(),
        right.as_array(),
        wrist.as_array(),
        hand.as_array(),
        swivel_hint.as_array(),
    );
    let n = u.len();
    if l.len() != n
        || s.len() != n
        || hint.len() != n
        || w.shape() != [n, 3]
        || h.shape() != [n, 3, 3]
    {
        return Err(bad(format!(
            "solve_arms: upper_m, lower_m, right, swivel_hint must be ({n},), wrist ({n}, 3), hand ({n}, 3, 3); got {:?}, {:?}, {:?}, {:?}, {:?}",
            l.shape(), s.shape(), hint.shape(), w.shape(), h.shape()
        )));
    }
    let reqs: Vec<ArmRequest> = (0..n)
        .map(|i| ArmRequest {
            upper_m: u[i],
            lower_m: l[i],
            right: s[i],
            wrist: [w[[i, 0]], w[[i, 1]], w[[i, 2]]],
            hand: std::array::from_fn(|r| std::array::from_fn(|c| h[[i, r, c]])),
            swivel_hint: if hint[i].is_nan() {
                None
            } else {
                Some(hint[i])
            },
        })
        .collect();
    let sols = py.detach(|| ik::solve_arms(&reqs, &limits, &ArmParams::default()));
    let mut mats: [Vec<f64>; 3] = [vec![0.0; n * 9], vec![0.0; n * 9], vec![0.0; n * 9]];
    let names = [
        "swivel",
        "elbow_flexion",
        "twist",
        "pronation",
        "flexion",
        "deviation",
        "orientation_error",
        "limit_excess",
        "short_m",
    ];
    let mut scalars: Vec<Vec<f64>> = vec![vec![f64::NAN; n]; names.len()];
    let mut errors: Vec<Option<String>> = vec![None; n];
    let put = |dst: &mut Vec<f64>, i: usize, m: &M3| {
        for r in 0..3 {
            for c in 0..3 {
                dst[i * 9 + r * 3 + c] = m[r][c];
            }
        }
    };
    for (i, sol) in sols.iter().enumerate() {
        match sol {
            Ok(s) => {
                put(&mut mats[0], i, &s.shoulder);
                put(&mut mats[1], i, &s.elbow);
                put(&mut mats[2], i, &s.wrist);
                let vals = [
                    s.swivel,
                    s.elbow_flexion,
                    s.twist,
                    s.pronation,
                    s.flexion,
                    s.deviation,
                    s.orientation_error,
                    s.limit_excess,
                    0.0,
                ];
                for (k, v) in vals.iter().enumerate() {
                    scalars[k][i] = *v;
                }
            }
            Err(e) => {
                if let IkError::TooFar { short_m, .. } | IkError::TooClose { short_m, .. } = e {
                    scalars[8][i] = *short_m;
                }
                errors[i] = Some(e.to_string());
            }
        }
    }
    let d = PyDict::new(py);
    for (name, m) in ["shoulder", "elbow", "wrist"].iter().zip(mats) {
        d.set_item(*name, PyArray1::from_vec(py, m).reshape([n, 3, 3])?)?;
    }
    for (name, v) in names.iter().zip(scalars) {
        d.set_item(*name, PyArray1::from_vec(py, v))?;
    }
    d.set_item("error", errors)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(solve_arms, m)?)?;
    Ok(())
}
