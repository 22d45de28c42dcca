//! Bindings of `handhold_core::ik` (arrays of arm problems in, arrays of solutions out)
//! and of `handhold_core::kinematics` (the bodies' forward kinematics).

use handhold_core::clearance::{
    self, ArmBone, ArmCapsules, Capsule, ClearanceParams, ClearanceRequest,
};
use handhold_core::geom::normalize;
use handhold_core::ik::{self, ArmLimits, ArmParams, ArmRequest, IkError, M3};
use handhold_core::kinematics;
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArray4, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3, PyReadonlyArray4, PyUntypedArrayMethods,
};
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

/// Keep `n` solved arms clear of the body; see `handhold.human.ik.clear_arms`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (upper_m, lower_m, right, wrist, hands, swivel, max_orientation_error, arm_capsules, against, against_lower, to_world, boxes, ranges, cones, search))]
fn clear_arms<'py>(
    py: Python<'py>,
    upper_m: PyReadonlyArray1<'py, f64>,
    lower_m: PyReadonlyArray1<'py, f64>,
    right: PyReadonlyArray1<'py, bool>,
    wrist: PyReadonlyArray2<'py, f64>,
    hands: PyReadonlyArray4<'py, f64>,
    swivel: PyReadonlyArray1<'py, f64>,
    max_orientation_error: PyReadonlyArray1<'py, f64>,
    arm_capsules: PyReadonlyArray2<'py, f64>,
    against: PyReadonlyArray3<'py, f64>,
    against_lower: PyReadonlyArray1<'py, bool>,
    to_world: PyReadonlyArray3<'py, f64>,
    boxes: PyReadonlyArray3<'py, f64>,
    ranges: PyReadonlyArray1<'py, f64>,
    cones: PyReadonlyArray2<'py, f64>,
    search: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let limits = limits_from(&ranges, &cones)?;
    let (u, l, s, w, h, sw, me, caps, ag, low) = (
        upper_m.as_array(),
        lower_m.as_array(),
        right.as_array(),
        wrist.as_array(),
        hands.as_array(),
        swivel.as_array(),
        max_orientation_error.as_array(),
        arm_capsules.as_array(),
        against.as_array(),
        against_lower.as_array(),
    );
    let n = u.len();
    let k = low.len();
    let t = h.shape()[1];
    if l.len() != n
        || s.len() != n
        || sw.len() != n
        || me.len() != n
        || w.shape() != [n, 3]
        || h.shape() != [n, t, 3, 3]
        || caps.shape() != [n, 4]
        || ag.shape() != [n, k, 7]
        || to_world.shape() != [n, 3, 4]
        || boxes.shape()[1..] != [2, 3]
    {
        return Err(bad(format!(
            "clear_arms: upper_m, lower_m, right, swivel, max_orientation_error must be ({n},), wrist ({n}, 3), hands ({n}, t, 3, 3), arm_capsules ({n}, 4), against ({n}, {k}, 7) for {k} against_lower flags, to_world ({n}, 3, 4), boxes (b, 2, 3); got {:?}, {:?}, {:?}, {:?}, {:?}, {:?}, {:?}, {:?}, {:?}, {:?}",
            l.shape(), s.shape(), sw.shape(), me.shape(), w.shape(), h.shape(), caps.shape(), ag.shape(), to_world.shape(), boxes.shape()
        )));
    }
    let (tw, bx) = (to_world.as_array(), boxes.as_array());
    let world_boxes: Vec<([f64; 3], [f64; 3])> = (0..bx.shape()[0])
        .map(|b| {
            (
                std::array::from_fn(|c| bx[[b, 0, c]]),
                std::array::from_fn(|c| bx[[b, 1, c]]),
            )
        })
        .collect();
    let m3 = |i: usize, j: usize| -> M3 {
        std::array::from_fn(|r| std::array::from_fn(|c| h[[i, j, r, c]]))
    };
    let reqs: Vec<ClearanceRequest> = (0..n)
        .map(|i| ClearanceRequest {
            arm: ArmRequest {
                upper_m: u[i],
                lower_m: l[i],
                right: s[i],
                wrist: [w[[i, 0]], w[[i, 1]], w[[i, 2]]],
                hand: m3(i, 0),
                swivel_hint: Some(sw[i]),
            },
            hands: (0..t).map(|j| m3(i, j)).collect(),
            capsules: ArmCapsules {
                upper_length_m: caps[[i, 0]],
                upper_radius_m: caps[[i, 1]],
                lower_length_m: caps[[i, 2]],
                lower_radius_m: caps[[i, 3]],
            },
            against: (0..k)
                .map(|j| {
                    let c = |q: usize| ag[[i, j, q]];
                    let bone = if low[j] {
                        ArmBone::Lower
                    } else {
                        ArmBone::Upper
                    };
                    let cap = Capsule {
                        a: [c(0), c(1), c(2)],
                        b: [c(3), c(4), c(5)],
                        radius_m: c(6),
                    };
                    (bone, cap)
                })
                .collect(),
            max_orientation_error: me[i],
            to_world: (
                std::array::from_fn(|r| std::array::from_fn(|c| tw[[i, r, c]])),
                std::array::from_fn(|r| tw[[i, r, 3]]),
            ),
            boxes: world_boxes.clone(),
        })
        .collect();
    let arm = ArmParams::default();
    let params = ClearanceParams::default();
    let outs: Vec<Result<clearance::Clearance, IkError>> = py.detach(|| {
        if search {
            clearance::clear_arms(&reqs, &limits, &arm, &params)
        } else {
            clearance::arm_depths(&reqs, &limits, &arm)
                .into_iter()
                .map(|d| {
                    d.map(|depth| clearance::Clearance {
                        depth_before_m: depth,
                        depth_m: depth,
                        solution: None,
                    })
                })
                .collect()
        }
    });
    let mut mats: [Vec<f64>; 3] = [vec![0.0; n * 9], vec![0.0; n * 9], vec![0.0; n * 9]];
    let mut before = vec![f64::NAN; n];
    let mut after = vec![f64::NAN; n];
    let mut new_swivel = vec![f64::NAN; n];
    let mut changed = vec![false; n];
    let mut errors: Vec<Option<String>> = vec![None; n];
    for (i, out) in outs.iter().enumerate() {
        match out {
            Ok(c) => {
                before[i] = c.depth_before_m;
                after[i] = c.depth_m;
                if let Some(sol) = &c.solution {
                    changed[i] = true;
                    new_swivel[i] = sol.swivel;
                    for (dst, m) in mats.iter_mut().zip([&sol.shoulder, &sol.elbow, &sol.wrist]) {
                        dst[i * 9..i * 9 + 9].copy_from_slice(&m.concat());
                    }
                }
            }
            Err(e) => errors[i] = Some(e.to_string()),
        }
    }
    let d = PyDict::new(py);
    for (name, m) in ["shoulder", "elbow", "wrist"].iter().zip(mats) {
        d.set_item(*name, PyArray1::from_vec(py, m).reshape([n, 3, 3])?)?;
    }
    d.set_item("depth_before", PyArray1::from_vec(py, before))?;
    d.set_item("depth", PyArray1::from_vec(py, after))?;
    d.set_item("swivel", PyArray1::from_vec(py, new_swivel))?;
    d.set_item("changed", PyArray1::from_vec(py, changed))?;
    d.set_item("error", errors)?;
    Ok(d)
}

/// Forward kinematics of `n` bodies; see `handhold.human.ik.body_matrices`.
#[pyfunction]
#[pyo3(signature = (parents, rest, offsets, rotations, hips, roots))]
fn body_matrices<'py>(
    py: Python<'py>,
    parents: PyReadonlyArray1<'py, i64>,
    rest: PyReadonlyArray3<'py, f64>,
    offsets: PyReadonlyArray3<'py, f64>,
    rotations: PyReadonlyArray4<'py, f64>,
    hips: PyReadonlyArray2<'py, f64>,
    roots: PyReadonlyArray3<'py, f64>,
) -> PyResult<Bound<'py, PyArray4<f64>>> {
    let j = parents.len();
    let n = hips.shape()[0];
    if rest.shape() != [j, 3, 3]
        || offsets.shape() != [n, j, 3]
        || rotations.shape() != [n, j, 3, 3]
        || hips.shape() != [n, 3]
        || roots.shape() != [n, 4, 4]
    {
        return Err(bad(format!(
            "body_matrices: for {n} bodies of {j} joints rest must be ({j}, 3, 3), offsets ({n}, {j}, 3), rotations ({n}, {j}, 3, 3), hips ({n}, 3), roots ({n}, 4, 4); got {:?}, {:?}, {:?}, {:?}, {:?}",
            rest.shape(), offsets.shape(), rotations.shape(), hips.shape(), roots.shape()
        )));
    }
    let rest_m: Vec<[f64; 9]> = rest
        .as_slice()?
        .chunks_exact(9)
        .map(|c| std::array::from_fn(|k| c[k]))
        .collect();
    let skeleton = kinematics::Skeleton {
        parents: parents.as_slice()?,
        rest: &rest_m,
    };
    let (o, r, h, t) = (
        offsets.as_slice()?,
        rotations.as_slice()?,
        hips.as_slice()?,
        roots.as_slice()?,
    );
    let mut out = vec![0.0; 16 * j * n];
    py.detach(|| kinematics::body_matrices(&skeleton, o, r, h, t, &mut out))
        .map_err(|e| bad(format!("body_matrices: {e}")))?;
    PyArray1::from_vec(py, out).reshape([n, j, 4, 4])
}

type Legs<'py> = (
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// Two-bone legs, `n` at once; see `handhold.human.ik.solve_legs`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (hip, ankle, forward, pelvis, thigh_m, shank_m, foot_pitch))]
fn solve_legs<'py>(
    py: Python<'py>,
    hip: PyReadonlyArray2<'py, f64>,
    ankle: PyReadonlyArray2<'py, f64>,
    forward: PyReadonlyArray2<'py, f64>,
    pelvis: PyReadonlyArray3<'py, f64>,
    thigh_m: PyReadonlyArray1<'py, f64>,
    shank_m: PyReadonlyArray1<'py, f64>,
    foot_pitch: PyReadonlyArray1<'py, f64>,
) -> PyResult<Legs<'py>> {
    let n = hip.shape()[0];
    if hip.shape() != [n, 3]
        || ankle.shape() != [n, 3]
        || forward.shape() != [n, 3]
        || pelvis.shape() != [n, 3, 3]
        || thigh_m.len() != n
        || shank_m.len() != n
        || foot_pitch.len() != n
    {
        return Err(bad(format!(
            "solve_legs: hip, ankle, forward must be ({n}, 3), pelvis ({n}, 3, 3), thigh_m, shank_m, foot_pitch ({n},); got {:?}, {:?}, {:?}, {:?}, {}, {}, {}",
            hip.shape(), ankle.shape(), forward.shape(), pelvis.shape(), thigh_m.len(), shank_m.len(), foot_pitch.len()
        )));
    }
    let (h, a, f, p) = (
        hip.as_slice()?,
        ankle.as_slice()?,
        forward.as_slice()?,
        pelvis.as_slice()?,
    );
    let (t, s, fp) = (
        thigh_m.as_slice()?,
        shank_m.as_slice()?,
        foot_pitch.as_slice()?,
    );
    let v3 = |x: &[f64], i: usize| [x[3 * i], x[3 * i + 1], x[3 * i + 2]];
    let reqs: Vec<kinematics::LegRequest> = (0..n)
        .map(|i| kinematics::LegRequest {
            hip: v3(h, i),
            ankle: v3(a, i),
            forward: v3(f, i),
            pelvis: std::array::from_fn(|k| p[9 * i + k]),
            thigh_m: t[i],
            shank_m: s[i],
            foot_pitch: fp[i],
        })
        .collect();
    let sols = kinematics::solve_legs(&reqs);
    let mut mats: [Vec<f64>; 3] = [
        Vec::with_capacity(9 * n),
        Vec::with_capacity(9 * n),
        Vec::with_capacity(9 * n),
    ];
    let mut reached = Vec::with_capacity(3 * n);
    for sol in &sols {
        mats[0].extend_from_slice(&sol.thigh);
        mats[1].extend_from_slice(&sol.knee);
        mats[2].extend_from_slice(&sol.foot);
        reached.extend_from_slice(&sol.reached);
    }
    let [thigh, knee, foot] = mats;
    Ok((
        PyArray1::from_vec(py, thigh).reshape([n, 3, 3])?,
        PyArray1::from_vec(py, knee).reshape([n, 3, 3])?,
        PyArray1::from_vec(py, foot).reshape([n, 3, 3])?,
        PyArray1::from_vec(py, reached).reshape([n, 3])?,
    ))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(solve_legs, m)?)?;
    m.add_function(wrap_pyfunction!(solve_arms, m)?)?;
    m.add_function(wrap_pyfunction!(clear_arms, m)?)?;
    m.add_function(wrap_pyfunction!(body_matrices, m)?)?;
    Ok(())
}
