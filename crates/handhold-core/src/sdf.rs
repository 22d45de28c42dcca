//! A signed distance field of the whole object on a regular grid, so the grasp search can
//! keep the hand out of the parts of the object that are not the grasp region (a mug's
//! body next to its handle). Positive outside, negative inside; trilinear between nodes.

use crate::geom::{add, dist, scale, sub, V3};

#[derive(Debug, Clone, PartialEq)]
pub struct Sdf {
    /// Position of node (0, 0, 0).
    pub origin: V3,
    /// Node spacing (m).
    pub pitch: f64,
    pub dims: [usize; 3],
    /// Values, x fastest: `values[i + nx * (j + ny * k)]`.
    pub values: Vec<f32>,
}

impl Sdf {
    /// The distance at `p`. Outside the grid it is a lower bound: the object lies inside
    /// the grid, so the distance is at least `δ`, the distance to the grid, and at least
    /// the value at the nearest grid point minus `δ` (a distance field is 1-Lipschitz).
    pub fn sample(&self, p: V3) -> f64 {
        let [nx, ny, nz] = self.dims;
        if nx < 2 || ny < 2 || nz < 2 {
            return f64::INFINITY;
        }
        let q = scale(sub(p, self.origin), 1.0 / self.pitch);
        let mut i = [0usize; 3];
        let mut t = [0.0f64; 3];
        let mut outside2 = 0.0;
        for k in 0..3 {
            let n = self.dims[k];
            let hi = (n - 1) as f64;
            let c = if q[k].is_nan() { 0.0 } else { q[k].clamp(0.0, hi) };
            outside2 += (q[k] - c) * (q[k] - c);
            let f = c.floor().min(hi - 1.0);
            i[k] = f as usize;
            t[k] = c - f;
        }
        let at = |a: usize, b: usize, c: usize| self.values[a + nx * (b + ny * c)] as f64;
        let mut v = 0.0;
        for (dz, wz) in [(0, 1.0 - t[2]), (1, t[2])] {
            for (dy, wy) in [(0, 1.0 - t[1]), (1, t[1])] {
                for (dx, wx) in [(0, 1.0 - t[0]), (1, t[0])] {
                    v += wx * wy * wz * at(i[0] + dx, i[1] + dy, i[2] + dz);
                }
            }
        }
        if outside2 > 0.0 {
            let delta = outside2.sqrt() * self.pitch;
            return (v - delta).max(delta);
        }
        v
    }

    /// Clearance of a capsule: the least field value along its axis minus its radius,
    /// sampled every pitch or every half radius, whichever is longer (between samples a
    /// capsule's own roundness hides less than `spacing² / 8 r` of the surface).
    pub fn capsule_clearance(&self, a: V3, b: V3, radius: f64) -> f64 {
        let spacing = self.pitch.max(0.5 * radius);
        let n = ((dist(a, b) / spacing).ceil() as usize).clamp(1, 256);
        let d = sub(b, a);
        (0..=n)
            .map(|k| self.sample(add(a, scale(d, k as f64 / n as f64))))
            .fold(f64::INFINITY, f64::min)
            - radius
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact field of a sphere of radius 1 at the origin, on a grid of pitch 0.05.
    fn sphere() -> Sdf {
        let (n, h) = (61usize, 0.05);
        let origin = [-1.5; 3];
        let mut values = Vec::with_capacity(n * n * n);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let p = [origin[0] + h * i as f64, origin[1] + h * j as f64, origin[2] + h * k as f64];
                    values.push((crate::geom::norm(p) - 1.0) as f32);
                }
            }
        }
        Sdf { origin, pitch: h, dims: [n; 3], values }
    }

    #[test]
    fn trilinear_samples_and_capsules() {
        let s = sphere();
        assert!((s.sample([0.0, 0.0, 0.0]) + 1.0).abs() < 1e-6);
        assert!((s.sample([1.2, 0.0, 0.0]) - 0.2).abs() < 2e-3);
        // Outside the grid: a lower bound, here the distance to the grid (3.5).
        assert!((s.sample([5.0, 0.0, 0.0]) - 3.5).abs() < 1e-9);
        // A capsule of radius 0.1 along x at height 1.3: clearance 0.2.
        let c = s.capsule_clearance([-0.5, 0.0, 1.3], [0.5, 0.0, 1.3], 0.1);
        assert!((c - 0.2).abs() < 5e-3, "{c}");
    }
}
