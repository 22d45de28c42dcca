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
    pub origins: [V3; N_DIGITS],
    pub rotations: [Rot; N_DIGITS],
    pub lengths: [[f64; 3]; N_DIGITS],
    pub radii: [[f64; 3]; N_DIGITS],
    pub lower: [[f64; N_ANGLES]; N_DIGITS],
    pub upper: [[f64; N_ANGLES]; N_DIGITS],
    pub palm: Vec<([V3; 2], f64)>,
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
        let mut p = self.origins[d];
        let mut out = [[[0.0; 3]; 2]; 3];
        for (k, seg) in out.iter_mut().enumerate() {
            if k > 0 {
                t = mul_rot(&t, &rot_y(angles[k + 1]));
            }
            let q = add(p, scale(t[0], self.lengths[d][k]));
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
        self.mirrored(self.origins[d])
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
        self.palm
            .iter()
            .map(|(s, r)| ([self.mirrored(s[0]), self.mirrored(s[1])], *r))
            .collect()
    }

    /// Clamp every angle into the joint limits.
    pub fn clamp(&self, angles: &mut [[f64; N_ANGLES]; N_DIGITS]) {
        for (d, digit) in angles.iter_mut().enumerate() {
            for (k, a) in digit.iter_mut().enumerate() {
                *a = a.clamp(self.lower[d][k], self.upper[d][k]);
            }
        }
    }

    pub fn within_limits(&self, angles: &[[f64; N_ANGLES]; N_DIGITS]) -> bool {
        (0..N_DIGITS).all(|d| {
            (0..N_ANGLES).all(|k| {
                angles[d][k] >= self.lower[d][k] - 1e-12 && angles[d][k] <= self.upper[d][k] + 1e-12
            })
        })
    }
}
