//! The kinematic hand: five digits of three capsules each, plus fixed palm capsules.
//!
//! The model comes from `handhold.hand.HandModel.to_arrays()` (anthropometry lives in
//! Python); this file only poses it. Conventions (the same as the Python reference
//! `handhold.hand.forward_kinematics`): hand frame of a right hand with +x distal, +y
//! radial, +z dorsal, the palm facing −z. Digit `d` is the chain
//! `base_d · Rz(abd) · Ry(flex1)`, segment 1 along local +x, `Ry(flex2)`, segment 2,
//! `Ry(flex3)`, segment 3. A left hand is the right hand with hand-frame y negated.
//! Digit order: thumb, index, middle, ring, little.

use crate::geom::{add, scale, V3};

pub const N_DIGITS: usize = 5;
pub const THUMB: usize = 0;
/// Angles per digit: abduction, then three flexions.
pub const N_ANGLES: usize = 4;
pub const DIGIT_NAMES: [&str; N_DIGITS] = ["thumb", "index", "middle", "ring", "little"];

/// A 3×3 rotation stored by columns: `cols[k]` is the k-th axis of the rotated frame.
pub type Rot = [V3; 3];

#[derive(Debug, Clone, PartialEq)]
pub struct Hand {
    pub origins_m: [V3; N_DIGITS],
    pub rotations: [Rot; N_DIGITS],
    pub lengths_m: [[f64; 3]; N_DIGITS],
    pub radii_m: [[f64; 3]; N_DIGITS],
    pub lower_rad: [[f64; N_ANGLES]; N_DIGITS],
    pub upper_rad: [[f64; N_ANGLES]; N_DIGITS],
    pub palm_m: Vec<([V3; 2], f64)>,
    pub mirror: bool,
    pub dip_pip_ratio: f64,
}

/// A rigid transform: `p_world = rot · p + origin`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub rot: Rot,
    pub origin: V3,
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        rot: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        origin: [0.0; 3],
    };
    #[inline]
    pub fn apply(&self, p: V3) -> V3 {
        add(apply_rot(&self.rot, p), self.origin)
    }
}

#[inline]
pub fn apply_rot(r: &Rot, v: V3) -> V3 {
    add(add(scale(r[0], v[0]), scale(r[1], v[1])), scale(r[2], v[2]))
}

/// `a · b` for rotations stored by columns.
#[inline]
pub fn mul_rot(a: &Rot, b: &Rot) -> Rot {
    [apply_rot(a, b[0]), apply_rot(a, b[1]), apply_rot(a, b[2])]
}

#[inline]
pub fn rot_y(t: f64) -> Rot {
    let (s, c) = t.sin_cos();
    // Columns of [[c,0,s],[0,1,0],[-s,0,c]].
    [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]
}

#[inline]
pub fn rot_z(t: f64) -> Rot {
    let (s, c) = t.sin_cos();
    // Columns of [[c,-s,0],[s,c,0],[0,0,1]].
    [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]
}

impl Hand {
    /// The three segments of digit `d` at `angles`, in the hand frame (mirrored for a
    /// left hand), as `[start, end]` pairs.
    pub fn digit_segments(&self, d: usize, angles: &[f64; N_ANGLES]) -> [[V3; 2]; 3] {
        let mut t = mul_rot(
            &mul_rot(&self.rotations[d], &rot_z(angles[0])),
            &rot_y(angles[1]),
        );
        let mut p = self.origins_m[d];
        let mut out = [[[0.0; 3]; 2]; 3];
        for (k, seg) in out.iter_mut().enumerate() {
            if k > 0 {
                t = mul_rot(&t, &rot_y(angles[k + 1]));
            }
            let q = add(p, scale(t[0], self.lengths_m[d][k]));
            *seg = [self.mirrored(p), self.mirrored(q)];
            p = q;
        }
        out
    }

    /// The flexion axis (local +y after abduction) of digit `d` in the hand frame: the
    /// normal of its finger plane.
    pub fn flexion_axis(&self, d: usize, abd: f64) -> V3 {
        let t = mul_rot(&self.rotations[d], &rot_z(abd));
        self.mirrored(t[1])
    }

    /// The MCP (or thumb CMC) joint centre in the hand frame.
    pub fn base(&self, d: usize) -> V3 {
        self.mirrored(self.origins_m[d])
    }

    #[inline]
    pub fn mirrored(&self, p: V3) -> V3 {
        if self.mirror {
            [p[0], -p[1], p[2]]
        } else {
            p
        }
    }

    /// Palm capsules in the hand frame (mirrored for a left hand).
    pub fn palm_segments(&self) -> Vec<([V3; 2], f64)> {
        self.palm_m
            .iter()
            .map(|(s, r)| ([self.mirrored(s[0]), self.mirrored(s[1])], *r))
            .collect()
    }

    /// Clamp every angle into the joint limits.
    pub fn clamp(&self, angles: &mut [[f64; N_ANGLES]; N_DIGITS]) {
        for (d, digit) in angles.iter_mut().enumerate() {
            for (k, a) in digit.iter_mut().enumerate() {
                *a = a.clamp(self.lower_rad[d][k], self.upper_rad[d][k]);
            }
        }
    }

    pub fn within_limits(&self, angles: &[[f64; N_ANGLES]; N_DIGITS]) -> bool {
        (0..N_DIGITS).all(|d| {
            (0..N_ANGLES).all(|k| {
                angles[d][k] >= self.lower_rad[d][k] - 1e-12
                    && angles[d][k] <= self.upper_rad[d][k] + 1e-12
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    /// Five straight digits of 40/25/20 mm phalanges along +x from (0.09, y, 0); the
    /// thumb's base turned 90° about z (it points along +y).
    fn hand(mirror: bool) -> Hand {
        let ys = [0.03, 0.02, 0.0, -0.02, -0.04];
        let mut rotations = [Pose::IDENTITY.rot; N_DIGITS];
        rotations[THUMB] = rot_z(FRAC_PI_2);
        Hand {
            origins_m: std::array::from_fn(|d| [0.09, ys[d], 0.0]),
            rotations,
            lengths_m: [[0.04, 0.025, 0.02]; N_DIGITS],
            radii_m: [[0.009, 0.008, 0.007]; N_DIGITS],
            lower_rad: [[-0.3, -0.5, 0.0, 0.0]; N_DIGITS],
            upper_rad: [[0.3, 1.6, 1.9, 1.6]; N_DIGITS],
            palm_m: vec![([[0.0, 0.01, 0.0], [0.09, 0.02, 0.0]], 0.011)],
            mirror,
            dip_pip_ratio: 2.0 / 3.0,
        }
    }

    fn close(a: V3, b: V3) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12)
    }

    #[test]
    fn a_straight_digit_lies_along_its_base_axis() {
        let h = hand(false);
        let s = h.digit_segments(1, &[0.0; N_ANGLES]);
        assert!(close(s[0][0], [0.09, 0.02, 0.0]));
        assert!(close(s[0][1], [0.13, 0.02, 0.0]));
        assert!(close(s[2][1], [0.175, 0.02, 0.0]));
        // The thumb's base turns it to +y.
        let t = h.digit_segments(THUMB, &[0.0; N_ANGLES]);
        assert!(close(t[2][1], [0.09, 0.03 + 0.085, 0.0]));
    }

    #[test]
    fn flexion_curls_towards_the_palm_and_abduction_swings_in_the_palm_plane() {
        let h = hand(false);
        // MCP 90°: the whole digit points to −z (the palm side).
        let s = h.digit_segments(2, &[0.0, FRAC_PI_2, 0.0, 0.0]);
        assert!(close(s[0][1], [0.09, 0.0, -0.04]));
        assert!(close(s[2][1], [0.09, 0.0, -0.085]));
        // PIP 90° on top: the middle and distal phalanges point back to −x.
        let s = h.digit_segments(2, &[0.0, FRAC_PI_2, FRAC_PI_2, 0.0]);
        assert!(close(s[2][1], [0.09 - 0.045, 0.0, -0.04]));
        // Abduction +90°: the straight digit points to +y; its flexion axis is −x.
        let s = h.digit_segments(2, &[FRAC_PI_2, 0.0, 0.0, 0.0]);
        assert!(close(s[0][1], [0.09, 0.04, 0.0]));
        assert!(close(h.flexion_axis(2, FRAC_PI_2), [-1.0, 0.0, 0.0]));
        assert!(close(h.flexion_axis(2, 0.0), [0.0, 1.0, 0.0]));
    }

    #[test]
    fn a_left_hand_is_the_right_hand_mirrored_in_y() {
        let (r, l) = (hand(false), hand(true));
        let a = [0.2, 0.7, 0.4, 0.3];
        for d in 0..N_DIGITS {
            let (sr, sl) = (r.digit_segments(d, &a), l.digit_segments(d, &a));
            for k in 0..3 {
                for e in 0..2 {
                    let p = sr[k][e];
                    assert!(close(sl[k][e], [p[0], -p[1], p[2]]));
                }
            }
        }
        assert!(close(l.base(1), [0.09, -0.02, 0.0]));
        assert!(close(l.palm_segments()[0].0[1], [0.09, -0.02, 0.0]));
    }

    #[test]
    fn angles_are_clamped_into_the_joint_limits() {
        let h = hand(false);
        let mut a = [[1.0, -1.0, 2.5, 0.5]; N_DIGITS];
        assert!(!h.within_limits(&a));
        h.clamp(&mut a);
        assert_eq!(a[3], [0.3, -0.5, 1.9, 0.5]);
        assert!(h.within_limits(&a));
    }

    #[test]
    fn a_pose_rotates_then_translates() {
        let pose = Pose {
            rot: rot_z(FRAC_PI_2),
            origin: [1.0, 2.0, 3.0],
        };
        assert!(close(pose.apply([1.0, 0.0, 0.0]), [1.0, 3.0, 3.0]));
        assert!(close(
            apply_rot(
                &mul_rot(&rot_y(FRAC_PI_2), &rot_z(FRAC_PI_2)),
                [1.0, 0.0, 0.0]
            ),
            [0.0, 1.0, 0.0]
        ));
        assert!(close(
            apply_rot(&rot_y(FRAC_PI_2), [1.0, 0.0, 0.0]),
            [0.0, 0.0, -1.0]
        ));
    }
}
