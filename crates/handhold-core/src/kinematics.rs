//! Forward kinematics of many skeletons at once: the virtual humans' bodies every frame.
//!
//! A skeleton is a list of joints in parent-before-child order. Joint `j`'s world matrix
//! is `world[parent] · T(offset[j]) · R(pose[j]) · R(rest[j])`, where the rest rotation
//! is not inherited by the children (it only orients the joint's own frame, as the hand
//! frames of `handhold.human.body` do); the root (parent `-1`) starts from the body's node
//! transform and its hips position instead of a parent.
//!
//! [`solve_legs`] is the analytic two-bone leg (hip, knee, ankle) of many legs at once:
//! the knee bends in the plane of the hip-ankle line and the foot's forward direction,
//! and the foot stays flat (or pitched about its lateral axis by a lifted heel).

use crate::geom::{add, cross, dot, norm, scale, sub, V3};

/// The joints' shared structure: parent of each joint (`-1` for the root) and each
/// joint's rest rotation (row-major 3 x 3).
pub struct Skeleton<'a> {
    pub parents: &'a [i64],
    pub rest: &'a [[f64; 9]],
}

/// One body's pose: per joint offset from its parent (`3 J`) and pose rotation (`9 J`,
/// row-major), the hips joint's position in the node frame (3) and the node's world
/// transform (row-major 4 x 4).
pub struct BodyPose<'a> {
    pub offsets: &'a [f64],
    pub rotations: &'a [f64],
    pub hips: &'a [f64],
    pub root: &'a [f64],
}

/// Why a skeleton cannot be walked.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SkeletonError {
    #[error("joint {joint}'s parent {parent} does not come before it")]
    Order { joint: usize, parent: i64 },
    #[error("{rest} rest rotations for {joints} joints")]
    Rest { rest: usize, joints: usize },
}

type M3 = [f64; 9];

fn mul(a: &M3, b: &M3) -> M3 {
    let mut out = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            out[r * 3 + c] = a[r * 3] * b[c] + a[r * 3 + 1] * b[3 + c] + a[r * 3 + 2] * b[6 + c];
        }
    }
    out
}

fn apply(a: &M3, v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|r| a[r * 3] * v[0] + a[r * 3 + 1] * v[1] + a[r * 3 + 2] * v[2])
}

impl Skeleton<'_> {
    /// Check the order of the joints and the number of rest rotations.
    ///
    /// # Errors
    /// [`SkeletonError`] naming the first joint at fault.
    pub fn check(&self) -> Result<(), SkeletonError> {
        if self.rest.len() != self.parents.len() {
            return Err(SkeletonError::Rest {
                rest: self.rest.len(),
                joints: self.parents.len(),
            });
        }
        for (j, &p) in self.parents.iter().enumerate() {
            if p >= 0 && p as usize >= j {
                return Err(SkeletonError::Order {
                    joint: j,
                    parent: p,
                });
            }
        }
        Ok(())
    }

    /// World matrices (`16 J`, row-major 4 x 4 each) of one body; `axes` and `pos` are
    /// scratch of `J` entries (a joint's world rotation without its rest rotation, its
    /// position). The skeleton must have passed [`Skeleton::check`] and the slices have
    /// the lengths of [`BodyPose`].
    fn world(&self, body: &BodyPose<'_>, axes: &mut [M3], pos: &mut [[f64; 3]], out: &mut [f64]) {
        let root = body.root;
        let root_r: M3 = [
            root[0], root[1], root[2], root[4], root[5], root[6], root[8], root[9], root[10],
        ];
        for (j, &p) in self.parents.iter().enumerate() {
            let rot: M3 = std::array::from_fn(|k| body.rotations[j * 9 + k]);
            if p < 0 {
                axes[j] = mul(&root_r, &rot);
                let h = apply(&root_r, [body.hips[0], body.hips[1], body.hips[2]]);
                pos[j] = [h[0] + root[3], h[1] + root[7], h[2] + root[11]];
            } else {
                let p = p as usize;
                let o = &body.offsets[j * 3..j * 3 + 3];
                let d = apply(&axes[p], [o[0], o[1], o[2]]);
                pos[j] = [pos[p][0] + d[0], pos[p][1] + d[1], pos[p][2] + d[2]];
                axes[j] = mul(&axes[p], &rot);
            }
            let r = mul(&axes[j], &self.rest[j]);
            let m = &mut out[j * 16..j * 16 + 16];
            for row in 0..3 {
                m[row * 4..row * 4 + 3].copy_from_slice(&r[row * 3..row * 3 + 3]);
                m[row * 4 + 3] = pos[j][row];
            }
            m[12..16].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
        }
    }
}

/// World matrices of `n` bodies (`out`: `16 J n`), all arrays body-major as in
/// [`BodyPose`] (`offsets` `3 J n`, `rotations` `9 J n`, `hips` `3 n`, `roots` `16 n`).
///
/// # Errors
/// [`SkeletonError`] for a skeleton out of order.
///
/// # Panics
/// When a slice's length does not match `n` and the skeleton (the caller checks shapes).
pub fn body_matrices(
    skeleton: &Skeleton<'_>,
    offsets: &[f64],
    rotations: &[f64],
    hips: &[f64],
    roots: &[f64],
    out: &mut [f64],
) -> Result<(), SkeletonError> {
    skeleton.check()?;
    let j = skeleton.parents.len();
    let n = hips.len() / 3;
    assert!(
        offsets.len() == 3 * j * n
            && rotations.len() == 9 * j * n
            && roots.len() == 16 * n
            && out.len() == 16 * j * n,
        "body_matrices: array lengths do not match {n} bodies of {j} joints"
    );
    if j == 0 {
        return Ok(());
    }
    // One thread: a body takes well under a microsecond, less than handing work to
    // another thread costs (a frame of 1,000 humans is about 0.1 ms).
    let (mut axes, mut pos) = (vec![[0.0; 9]; j], vec![[0.0; 3]; j]);
    for (i, dst) in out.chunks_exact_mut(16 * j).enumerate() {
        let body = BodyPose {
            offsets: &offsets[i * 3 * j..(i + 1) * 3 * j],
            rotations: &rotations[i * 9 * j..(i + 1) * 9 * j],
            hips: &hips[i * 3..i * 3 + 3],
            root: &roots[i * 16..i * 16 + 16],
        };
        skeleton.world(&body, &mut axes, &mut pos, dst);
    }
    Ok(())
}

/// One leg's goal: the hip joint centre, the ankle's goal and the foot's horizontal
/// forward direction (all in one frame, e.g. the world), the pelvis's rotation (the
/// thigh's parent, row-major), the thigh and shank lengths and the foot's pitch (rad,
/// + toes down).
pub struct LegRequest {
    pub hip: V3,
    pub ankle: V3,
    pub forward: V3,
    pub pelvis: M3,
    pub thigh_m: f64,
    pub shank_m: f64,
    pub foot_pitch: f64,
}

/// One leg's pose rotations (row-major: thigh, knee, foot) and where the ankle is (the
/// goal, or the nearest point of a straight leg).
pub struct LegSolution {
    pub thigh: M3,
    pub knee: M3,
    pub foot: M3,
    pub reached: V3,
}

/// `v / |v|`, or `v / 1e-12` for a vanishing `v` (as the Python side always did).
fn unit(v: V3) -> V3 {
    scale(v, 1.0 / norm(v).max(1e-12))
}

fn columns(a: V3, b: V3, c: V3) -> M3 {
    [a[0], b[0], c[0], a[1], b[1], c[1], a[2], b[2], c[2]]
}

fn transpose_mul(a: &M3, b: &M3) -> M3 {
    let mut out = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            out[r * 3 + c] = a[r] * b[c] + a[3 + r] * b[3 + c] + a[6 + r] * b[6 + c];
        }
    }
    out
}

fn rot_x(t: f64) -> M3 {
    let (s, c) = t.sin_cos();
    [1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c]
}

/// Solve one leg (module docs).
#[must_use]
pub fn solve_leg(q: &LegRequest) -> LegSolution {
    let d_vec = sub(q.ankle, q.hip);
    let d = norm(d_vec);
    let (l1, l2) = (q.thigh_m, q.shank_m);
    let dd = d.clamp((l1 - l2).abs() + 1e-9, (l1 + l2) * (1.0 - 1e-12));
    let n = unit(d_vec);
    let f = unit(q.forward);
    let pole = unit(sub(f, scale(n, dot(f, n))));
    let cos_a = ((l1 * l1 + dd * dd - l2 * l2) / (2.0 * l1 * dd)).clamp(-1.0, 1.0);
    let sin_a = (1.0 - cos_a * cos_a).sqrt();
    let d1 = unit(add(scale(n, cos_a), scale(pole, sin_a)));
    let knee_p = add(q.hip, scale(d1, l1));
    let reached = add(q.hip, scale(n, dd));
    let d2 = unit(sub(reached, knee_p));
    let h = unit(cross(pole, n));
    let down = scale(d1, -1.0);
    let thigh_w = columns(h, down, cross(h, down));
    let knee = rot_x(dot(d1, d2).clamp(-1.0, 1.0).acos());
    let up = [0.0, 1.0, 0.0];
    let mut foot_w = columns(cross(up, f), up, f);
    if q.foot_pitch != 0.0 {
        foot_w = mul(&foot_w, &rot_x(q.foot_pitch));
    }
    let shank_w = mul(&thigh_w, &knee);
    LegSolution {
        thigh: transpose_mul(&q.pelvis, &thigh_w),
        knee,
        foot: transpose_mul(&shank_w, &foot_w),
        reached,
    }
}

/// Solve many legs, in request order (one thread: a leg is a few hundred flops).
#[must_use]
pub fn solve_legs(reqs: &[LegRequest]) -> Vec<LegSolution> {
    reqs.iter().map(solve_leg).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const I3: M3 = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    /// 90 degrees about z: x -> y.
    const RZ90: M3 = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];

    #[test]
    fn a_chain_of_three_turns_and_translates() {
        // root at the node, a child 1 m along x turned 90 deg about z, a grandchild 1 m
        // along the (turned) x: it lands at (1, 1, 0). The node is moved by (0, 0, 5).
        let parents = [-1, 0, 1];
        let rest = [I3, I3, RZ90]; // the grandchild's own frame only
        let skel = Skeleton {
            parents: &parents,
            rest: &rest,
        };
        let offsets = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0];
        let mut rotations = [0.0; 27];
        rotations[..9].copy_from_slice(&I3);
        rotations[9..18].copy_from_slice(&RZ90);
        rotations[18..].copy_from_slice(&I3);
        let hips = [0.0, 2.0, 0.0];
        let mut root = [0.0; 16];
        for k in 0..4 {
            root[k * 5] = 1.0;
        }
        root[11] = 5.0;
        let mut out = [0.0; 48];
        body_matrices(&skel, &offsets, &rotations, &hips, &root, &mut out).unwrap();
        let at = |j: usize| [out[j * 16 + 3], out[j * 16 + 7], out[j * 16 + 11]];
        assert_eq!(at(0), [0.0, 2.0, 5.0]);
        assert_eq!(at(1), [1.0, 2.0, 5.0]);
        assert_eq!(at(2), [1.0, 3.0, 5.0]);
        // The grandchild's axes: the parent's 90 deg turn and its own rest 90 deg: x -> -x.
        assert_eq!(out[2 * 16], -1.0);
        assert_eq!(out[2 * 16 + 15], 1.0);
    }

    #[test]
    fn a_parent_after_its_child_is_refused() {
        let parents = [-1, 2, 0];
        let rest = [I3; 3];
        let skel = Skeleton {
            parents: &parents,
            rest: &rest,
        };
        assert_eq!(
            skel.check(),
            Err(SkeletonError::Order {
                joint: 1,
                parent: 2
            })
        );
        let short = Skeleton {
            parents: &parents,
            rest: &rest[..2],
        };
        assert_eq!(
            short.check(),
            Err(SkeletonError::Rest { rest: 2, joints: 3 })
        );
    }

    #[test]
    fn a_leg_reaches_its_ankle_goal_with_the_knee_forward() {
        // Hip at 0.9 m, ankle goal 0.8 m below it and 0.1 m forward (+z): the leg of
        // 0.45 + 0.43 m bends, the knee forward of the hip-ankle line, the ankle on goal.
        let req = LegRequest {
            hip: [0.1, 0.9, 0.0],
            ankle: [0.1, 0.1, 0.1],
            forward: [0.0, 0.0, 1.0],
            pelvis: I3,
            thigh_m: 0.45,
            shank_m: 0.43,
            foot_pitch: 0.0,
        };
        let sol = solve_leg(&req);
        let thigh_dir = apply(&sol.thigh, [0.0, -1.0, 0.0]);
        let knee = add(req.hip, scale(thigh_dir, req.thigh_m));
        let shank = mul(&sol.thigh, &sol.knee);
        let ankle = add(knee, scale(apply(&shank, [0.0, -1.0, 0.0]), req.shank_m));
        for k in 0..3 {
            assert!((ankle[k] - req.ankle[k]).abs() < 1e-12, "{ankle:?}");
            assert!((sol.reached[k] - req.ankle[k]).abs() < 1e-12);
        }
        assert!(knee[2] > 0.05, "the knee bends forward: {knee:?}");
        // The foot stays flat, pointing forward: its world rotation is the identity.
        let foot_world = mul(&shank, &sol.foot);
        for (k, v) in foot_world.iter().enumerate() {
            assert!((v - I3[k]).abs() < 1e-12, "{foot_world:?}");
        }
        // Out of reach: the leg straightens towards the goal.
        let far = solve_leg(&LegRequest {
            ankle: [0.1, -0.5, 0.0],
            ..req
        });
        assert!((far.reached[1] - (0.9 - 0.88 * (1.0 - 1e-12))).abs() < 1e-12);
    }
}
