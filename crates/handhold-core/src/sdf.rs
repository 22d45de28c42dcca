//! A signed distance field of the whole object on a regular grid, so the grasp search can
//! keep the hand out of the parts of the object that are not the grasp region (a mug's
//! body next to its handle). Positive outside, negative inside; trilinear between nodes.
//!
//! [`Sdf::from_triangles`] builds it from a closed mesh in three passes over the grid,
//! each linear in the number of nodes:
//!
//! 1. *band*: the exact distance to the nearest triangle at every node within
//!    [`BAND_PITCHES`] pitches of the surface (each triangle visits the nodes of its
//!    bounding box that lie near its plane);
//! 2. *far*: elsewhere, the Euclidean distance transform to the band (Felzenszwalb and
//!    Huttenlocher's lower envelope, one axis at a time) gives a lower bound within
//!    `√3` pitches of the true distance (see [`far_distance`]);
//! 3. *sign*: the winding number along every grid line in x, from the triangles that the
//!    line crosses, with a symbolic perturbation so a line through an edge or a vertex is
//!    counted once (nonzero winding is inside: an inverted or doubled surface still has an
//!    inside).
//!
//! The grid holds at most `max_nodes` nodes: a pitch that would need more is coarsened to
//! the finest that fits, and the caller is told (memory stays bounded for any input).
use rayon::prelude::*;

use crate::bvh::closest_point_on_triangle;
use crate::error::{CoreError, Result};
use crate::geom::{add, cross, dist, dot, norm, norm2, scale, sub, V3};

/// Width of the band of exact distances, in pitches. It must exceed half a cell diagonal
/// (0.87) for the far-field bound to hold; 1.5 keeps every node of the cells the surface
/// crosses exact but for their far corners, and costs half the time of 2.
pub const BAND_PITCHES: f64 = 1.5;
/// Grid layers handled together by one task of the band and sign passes.
const SLAB_LAYERS: usize = 4;

/// Nodes per side of a brick of the stored field (a power of two).
const BRICK: usize = 8;
const BRICK_SHIFT: u32 = BRICK.trailing_zeros();
const BRICK_MASK: usize = BRICK - 1;
const BRICK_NODES: usize = BRICK * BRICK * BRICK;

/// The object field. The node values are stored in bricks of [`BRICK`]³ nodes (x fastest
/// inside a brick, bricks x fastest), not row by row: the eight corners of a cell, and the
/// cells a capsule passes, then lie in one or a few neighbouring cache lines of one small
/// block instead of four lines a whole layer apart (the grasp search spent half its time
/// waiting on those). Each brick also keeps the least value of its nodes and of the next
/// node layer beyond it: a lower bound of the field over every cell whose lower corner is
/// in the brick, held in a small array that stays in the cache.
#[derive(Debug, Clone, PartialEq)]
pub struct Sdf {
    /// Position of node (0, 0, 0).
    pub origin: V3,
    /// Node spacing (m).
    pub pitch: f64,
    pub dims: [usize; 3],
    /// Bricks per axis.
    bricks: [usize; 3],
    /// Node values by brick; padding nodes beyond `dims` are never read.
    values: Vec<f32>,
    /// Per brick, the least value of the trilinear field over its cells.
    lower: Vec<f32>,
    /// Per axis, the largest difference between two neighbouring nodes on that axis over
    /// the pitch (infinite when a node is not finite): the trilinear field changes by at
    /// most `Σ lipschitz[k] · |Δp[k]|` between two points of the grid (see
    /// [`Sdf::capsule_clearance_until`]). About 1 for a distance field.
    lipschitz: V3,
    /// `1 / pitch`, once.
    inv_pitch: f64,
}

/// Where a point falls in the grid: its cell's lower corner, the fractions within the
/// cell, and the squared distance (in pitches²) to the grid when outside it.
struct Located {
    cell: [usize; 3],
    t: [f64; 3],
    outside2: f64,
}

impl Sdf {
    /// A field from node values, x fastest: `values[i + nx * (j + ny * k)]`.
    ///
    /// # Errors
    /// When `values` does not hold `nx · ny · nz` values.
    pub fn from_values(origin: V3, pitch: f64, dims: [usize; 3], values: &[f32]) -> Result<Sdf> {
        let [nx, ny, nz] = dims;
        let count = nx.checked_mul(ny).and_then(|n| n.checked_mul(nz));
        if count != Some(values.len()) {
            return Err(CoreError::BadParameter {
                name: "field values",
                value: values.len() as f64,
                expected: "one value per node (nx * ny * nz)",
            });
        }
        let bricks = dims.map(|n| n.div_ceil(BRICK));
        let n_bricks = bricks.iter().product::<usize>();
        let mut sdf = Sdf {
            origin,
            pitch,
            dims,
            bricks,
            values: vec![f32::INFINITY; n_bricks * BRICK_NODES],
            lower: vec![f32::INFINITY; n_bricks],
            lipschitz: node_slopes(values, dims, pitch),
            inv_pitch: 1.0 / pitch,
        };
        if n_bricks == 0 {
            return Ok(sdf);
        }
        // One task per z-layer of bricks: they own disjoint parts of both arrays.
        let layer = bricks[0] * bricks[1];
        sdf.values
            .par_chunks_mut(layer * BRICK_NODES)
            .zip(sdf.lower.par_chunks_mut(layer))
            .enumerate()
            .for_each(|(bk, (out, low))| {
                for bj in 0..bricks[1] {
                    for bi in 0..bricks[0] {
                        let b = bi + bricks[0] * bj;
                        let brick = &mut out[b * BRICK_NODES..(b + 1) * BRICK_NODES];
                        let mut least = f32::INFINITY;
                        // The brick's nodes and the next layer on each axis (the far
                        // corners of its last cells).
                        for k in bk * BRICK..(bk * BRICK + BRICK + 1).min(nz) {
                            for j in bj * BRICK..(bj * BRICK + BRICK + 1).min(ny) {
                                for i in bi * BRICK..(bi * BRICK + BRICK + 1).min(nx) {
                                    let v = values[i + nx * (j + ny * k)];
                                    least = least.min(v);
                                    let (li, lj, lk) =
                                        (i - bi * BRICK, j - bj * BRICK, k - bk * BRICK);
                                    if li < BRICK && lj < BRICK && lk < BRICK {
                                        brick[li + BRICK * (lj + BRICK * lk)] = v;
                                    }
                                }
                            }
                        }
                        // A NaN node (never made by `from_triangles`) bounds nothing.
                        low[b] = if least.is_nan() {
                            f32::NEG_INFINITY
                        } else {
                            least
                        };
                    }
                }
            });
        if sdf.values.iter().any(|v| v.is_nan()) {
            sdf.lower.fill(f32::NEG_INFINITY);
        }
        Ok(sdf)
    }

    /// The node values, x fastest: `values[i + nx * (j + ny * k)]`.
    pub fn node_values(&self) -> Vec<f32> {
        let [nx, ny, nz] = self.dims;
        let mut out = Vec::with_capacity(nx * ny * nz);
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    out.push(self.node(i, j, k));
                }
            }
        }
        out
    }

    /// The brick holding node (i, j, k).
    #[inline]
    fn brick_of(&self, [i, j, k]: [usize; 3]) -> usize {
        (i >> BRICK_SHIFT)
            + self.bricks[0] * ((j >> BRICK_SHIFT) + self.bricks[1] * (k >> BRICK_SHIFT))
    }

    /// Index of node (i, j, k) in `values`.
    #[inline]
    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        self.brick_of([i, j, k]) * BRICK_NODES
            + (i & BRICK_MASK)
            + BRICK * ((j & BRICK_MASK) + BRICK * (k & BRICK_MASK))
    }

    /// The value at node (i, j, k).
    #[inline]
    pub fn node(&self, i: usize, j: usize, k: usize) -> f32 {
        self.values[self.index(i, j, k)]
    }

    /// The cell of `p` (clamped into the grid); `None` for a grid of fewer than two nodes
    /// on an axis.
    #[inline]
    fn locate(&self, p: V3) -> Option<Located> {
        if self.dims.iter().any(|&n| n < 2) {
            return None;
        }
        let q = scale(sub(p, self.origin), self.inv_pitch);
        let mut cell = [0usize; 3];
        let mut t = [0.0f64; 3];
        let mut outside2 = 0.0;
        for k in 0..3 {
            let n = self.dims[k];
            let hi = (n - 1) as f64;
            let c = if q[k].is_nan() {
                0.0
            } else {
                q[k].clamp(0.0, hi)
            };
            outside2 += (q[k] - c) * (q[k] - c);
            // c ≥ 0: truncation is the floor (and no call into libm).
            let f = (c as usize).min(n - 2);
            cell[k] = f;
            t[k] = c - f as f64;
        }
        Some(Located { cell, t, outside2 })
    }

    /// A value `v` at the clamped point, seen from a point `outside2` pitches² outside
    /// the grid: the object lies inside the grid, so the distance is at least `δ`, the
    /// distance to the grid, and at least `v − δ` (a distance field is 1-Lipschitz).
    #[inline]
    fn seen_from_outside(&self, v: f64, outside2: f64) -> f64 {
        if outside2 > 0.0 {
            let delta = outside2.sqrt() * self.pitch;
            return (v - delta).max(delta);
        }
        v
    }

    /// The eight corner values of cell `(i, j, k)`, x fastest; inside one brick they
    /// are at fixed offsets.
    #[inline]
    fn corners(&self, [i, j, k]: [usize; 3]) -> [f32; 8] {
        let mut c = [0f32; 8];
        if (i & BRICK_MASK) < BRICK_MASK
            && (j & BRICK_MASK) < BRICK_MASK
            && (k & BRICK_MASK) < BRICK_MASK
        {
            const OFFSETS: [usize; 8] = [
                0,
                1,
                BRICK,
                BRICK + 1,
                BRICK * BRICK,
                BRICK * BRICK + 1,
                BRICK * BRICK + BRICK,
                BRICK * BRICK + BRICK + 1,
            ];
            let base = self.index(i, j, k);
            let brick = &self.values[base..base + OFFSETS[7] + 1];
            for (v, o) in c.iter_mut().zip(OFFSETS) {
                *v = brick[o];
            }
        } else {
            for (n, v) in c.iter_mut().enumerate() {
                *v = self.node(i + (n & 1), j + ((n >> 1) & 1), k + (n >> 2));
            }
        }
        c
    }

    /// Trilinear blend of a cell's corners at fractions `t`.
    #[inline]
    fn blend(c: &[f32; 8], t: [f64; 3]) -> f64 {
        let mut v = 0.0;
        for (dz, wz) in [(0, 1.0 - t[2]), (1, t[2])] {
            for (dy, wy) in [(0, 1.0 - t[1]), (1, t[1])] {
                for (dx, wx) in [(0, 1.0 - t[0]), (1, t[0])] {
                    v += wx * wy * wz * c[dx + 2 * dy + 4 * dz] as f64;
                }
            }
        }
        v
    }

    /// The distance at `p`, trilinear between nodes. Outside the grid it is a lower
    /// bound (see [`Sdf::seen_from_outside`]).
    pub fn sample(&self, p: V3) -> f64 {
        let Some(l) = self.locate(p) else {
            return f64::INFINITY;
        };
        self.seen_from_outside(Self::blend(&self.corners(l.cell), l.t), l.outside2)
    }

    /// A lower bound of [`Sdf::sample`] at `p` from the brick of its cell alone: one read
    /// of a small array, no node values.
    #[inline]
    pub fn sample_lower_bound(&self, p: V3) -> f64 {
        let Some(l) = self.locate(p) else {
            return f64::INFINITY;
        };
        self.seen_from_outside(self.lower[self.brick_of(l.cell)] as f64, l.outside2)
    }

    /// Clearance of a capsule: the least field value along its axis minus its radius,
    /// sampled every pitch or every half radius, whichever is longer (between samples a
    /// capsule's own roundness hides less than `spacing² / 8 r` of the surface). The same
    /// as [`Sdf::capsule_clearance_until`] with no early stop.
    pub fn capsule_clearance(&self, a: V3, b: V3, radius: f64) -> f64 {
        self.capsule_clearance_until(a, b, radius, f64::NEG_INFINITY)
    }

    /// [`Sdf::capsule_clearance`] for a caller that only compares the result with
    /// thresholds at or below 0 and at or above `stop`:
    ///
    /// - a result ≤ 0 and > `stop` is exactly the least sample's;
    /// - a result ≤ `stop` means the least sample's is too (the scan ends at the first
    ///   sample that deep);
    /// - a positive result means every sample clears the capsule (it may differ from the
    ///   least sample's: a sample whose brick's lower bound already clears the capsule is
    ///   not read, the bound stands for it).
    ///
    /// Inside the grid, every fourth sample (and the last) is read first; a sample
    /// between two of them is read only where they leave room for it to reach the
    /// capsule: the trilinear field changes by at most [`Sdf::lipschitz`] per unit along
    /// each axis (each cell's derivative along an axis is a blend of its edges' slopes),
    /// so `m` samples from a sample of value `v` it is at least `v − m · step`.
    pub fn capsule_clearance_until(&self, a: V3, b: V3, radius: f64, stop: f64) -> f64 {
        let spacing = self.pitch.max(0.5 * radius);
        let length = dist(a, b);
        let n = ((length / spacing).ceil() as usize).clamp(1, MAX_STEPS);
        let d = sub(b, a);
        let mut scan = Scan {
            sdf: self,
            a,
            d,
            n,
            radius,
            stop,
            least: f64::INFINITY,
            held: Default::default(),
            count: 0,
            ends: [f64::INFINITY; MAX_STEPS / STRIDE + 1],
        };
        // The most the field can change from one sample to the next.
        let step = (0..3).map(|k| self.lipschitz[k] * d[k].abs()).sum::<f64>() / n as f64;
        // A scan that ends early (`Deep`) leaves the least sample it read.
        let _ = if step.is_finite() && self.holds(a) && self.holds(b) {
            scan.traced(step)
        } else {
            // Outside the grid the field is only a bound: every sample in order.
            scan.all()
        };
        scan.least - radius
    }

    /// Whether `p` lies in the grid's box, where the field is trilinear and
    /// [`Sdf::lipschitz`] bounds it.
    fn holds(&self, p: V3) -> bool {
        (0..3).all(|k| {
            let q = (p[k] - self.origin[k]) / self.pitch;
            q >= 0.0 && q <= self.dims[k].saturating_sub(1) as f64
        })
    }
}

/// Most samples along one capsule.
const MAX_STEPS: usize = 256;
/// Samples the bounds do not clear are read a batch at a time: the reads of one batch do
/// not wait on each other, so their cache misses overlap.
const BATCH: usize = 8;
/// A capsule scan inside the grid reads every this many samples first.
const STRIDE: usize = 4;

/// One capsule scan of [`Sdf::capsule_clearance_until`]: the least value so far, the
/// samples waiting to be read (each with the coarse sample it is, if any), and the
/// coarse samples' values (or lower bounds).
struct Scan<'a> {
    sdf: &'a Sdf,
    a: V3,
    d: V3,
    n: usize,
    radius: f64,
    stop: f64,
    least: f64,
    held: [(Option<Located>, Option<usize>); BATCH],
    count: usize,
    ends: [f64; MAX_STEPS / STRIDE + 1],
}

/// The scan read a sample at or below the stop (plus the radius): it ends there.
struct Deep;

impl Scan<'_> {
    /// Every sample in order (the scan before the Lipschitz bound).
    fn all(&mut self) -> std::result::Result<(), Deep> {
        for k in 0..=self.n {
            self.visit(k, None)?;
        }
        self.flush()
    }

    /// Inside the grid: every [`STRIDE`]-th sample and the last first; then a sample
    /// between two of them only where neither leaves it clear: a field that changes by at
    /// most `step` per sample is at least `v − step · m` `m` samples from a sample of
    /// (at least) `v`.
    fn traced(&mut self, step: f64) -> std::result::Result<(), Deep> {
        let n = self.n;
        let coarse = |c: usize| (c * STRIDE).min(n);
        let n_coarse = n.div_ceil(STRIDE) + 1;
        for c in 0..n_coarse {
            self.visit(coarse(c), Some(c))?;
        }
        self.flush()?;
        // A sample is skipped only when its bound clears it by this much (rounding).
        let margin = 1e-9 * (1.0 + self.radius);
        for c in 0..n_coarse - 1 {
            let (k0, k1) = (coarse(c), coarse(c + 1));
            let (v0, v1) = (self.ends[c], self.ends[c + 1]);
            for k in k0 + 1..k1 {
                let from = (v0 - step * (k - k0) as f64).max(v1 - step * (k1 - k) as f64) - margin;
                if from > self.radius {
                    self.least = self.least.min(from);
                } else {
                    self.visit(k, None)?;
                }
            }
        }
        self.flush()
    }

    /// Sample `k`: cleared by its brick's bound, or held to be read. `slot`: the coarse
    /// sample it is, whose value (or bound) is kept.
    fn visit(&mut self, k: usize, slot: Option<usize>) -> std::result::Result<(), Deep> {
        let s = self.sdf;
        let p = add(self.a, scale(self.d, k as f64 / self.n as f64));
        let Some(l) = s.locate(p) else {
            // No grid: nothing to stop a capsule.
            return Ok(());
        };
        let bound = s.seen_from_outside(s.lower[s.brick_of(l.cell)] as f64, l.outside2);
        if let Some(c) = slot {
            self.ends[c] = bound;
        }
        if bound > self.radius {
            self.least = self.least.min(bound);
            return Ok(());
        }
        self.held[self.count] = (Some(l), slot);
        self.count += 1;
        if self.count == BATCH {
            return self.flush();
        }
        Ok(())
    }

    /// Read the held samples: all corners first, then the blends.
    fn flush(&mut self) -> std::result::Result<(), Deep> {
        let s = self.sdf;
        let mut c = [[0f32; 8]; BATCH];
        for (c, (l, _)) in c.iter_mut().zip(&self.held[..self.count]) {
            if let Some(l) = l {
                *c = s.corners(l.cell);
            }
        }
        for (c, (l, slot)) in c.iter().zip(&self.held[..self.count]) {
            if let Some(l) = l {
                let v = s.seen_from_outside(Sdf::blend(c, l.t), l.outside2);
                self.least = self.least.min(v);
                if let Some(i) = slot {
                    self.ends[*i] = v;
                }
            }
        }
        let read = self.count > 0;
        self.count = 0;
        if read && self.least - self.radius <= self.stop {
            return Err(Deep);
        }
        Ok(())
    }
}

/// Per axis, the largest difference between neighbouring nodes over `pitch`, from node
/// values x fastest (infinite where a difference is not finite: NaN or infinite nodes).
fn node_slopes(values: &[f32], [nx, ny, nz]: [usize; 3], pitch: f64) -> V3 {
    let finite = |d: f64| if d.is_nan() { f64::INFINITY } else { d };
    let most = |a: V3, b: V3| std::array::from_fn(|k| a[k].max(b[k]));
    let layer = nx * ny;
    let steepest = (0..nz)
        .into_par_iter()
        .map(|k| {
            let mut m = [0.0f64; 3];
            for j in 0..ny {
                for i in 0..nx {
                    let at = i + nx * j + layer * k;
                    let v = values[at] as f64;
                    let next = [
                        (i + 1 < nx).then(|| at + 1),
                        (j + 1 < ny).then(|| at + nx),
                        (k + 1 < nz).then(|| at + layer),
                    ];
                    for (m, q) in m.iter_mut().zip(next) {
                        if let Some(q) = q {
                            *m = m.max(finite((values[q] as f64 - v).abs()));
                        }
                    }
                }
            }
            m
        })
        .reduce(|| [0.0; 3], most);
    steepest.map(|d| d / pitch)
}

fn grid_dims(lo: V3, hi: V3, margin: f64, pitch: f64) -> [f64; 3] {
    std::array::from_fn(|k| ((hi[k] - lo[k] + 2.0 * margin) / pitch).floor() + 2.0)
}

/// The pitch used for a requested one: the same, or the finest coarser one whose grid
/// holds at most `max_nodes` nodes.
pub fn fitted_pitch(lo: V3, hi: V3, margin: f64, pitch: f64, max_nodes: usize) -> f64 {
    let count = |h: f64| grid_dims(lo, hi, margin, h).iter().product::<f64>();
    let max = max_nodes as f64;
    let n = count(pitch);
    if n <= max {
        return pitch;
    }
    // A pitch that surely fits: the longest side over the nodes an axis may have.
    let longest = (0..3)
        .map(|k| hi[k] - lo[k] + 2.0 * margin)
        .fold(0.0, f64::max);
    let safe = longest / (max.cbrt() - 2.0).max(1.0);
    let mut h = if n.is_finite() {
        (pitch * (n / max).cbrt()).min(safe)
    } else {
        safe
    };
    while count(h) > max {
        h *= 1.01;
    }
    h
}

/// The far-field value of a node at Euclidean distance `to_band` (m) from the nearest band
/// node: a lower bound of its distance to the surface.
///
/// The surface point nearest to such a node `p` sees, on the way to `p`, a point at
/// `w - √3 h / 2` from the surface whose nearest node is in the band; so
/// `d(p) >= to_band + w - √3 h`, and `d(p) <= to_band + w` by the triangle inequality.
/// The bound never makes the object look farther than it is.
pub fn far_distance(to_band: f64, band: f64, pitch: f64) -> f64 {
    (to_band + band - 3f64.sqrt() * pitch).max(band)
}

/// Stand-in for "no seed on this line yet" in the squared-distance passes.
const FAR: f32 = 1e30;

/// Buffers of [`edt_line`], sized for the longest line.
struct EdtScratch {
    src: Vec<f32>,
    v: Vec<u32>,
    z: Vec<f32>,
}

impl EdtScratch {
    fn new(n: usize) -> Self {
        EdtScratch {
            src: vec![0.0; n],
            v: vec![0; n],
            z: vec![0.0; n + 1],
        }
    }
}

/// Felzenszwalb–Huttenlocher: `f[q] = min_p (q - p)² + f[p]` on one line, in place
/// (entries of [`FAR`] or more are not seeds).
fn edt_line(f: &mut [f32], s: &mut EdtScratch) {
    let n = f.len();
    let (src, v, z) = (&mut s.src[..n], &mut s.v[..n], &mut s.z[..n + 1]);
    src.copy_from_slice(f);
    let Some(first) = src.iter().position(|&x| x < FAR) else {
        return;
    };
    let mut k = 0usize;
    v[0] = first as u32;
    z[0] = f32::NEG_INFINITY;
    z[1] = f32::INFINITY;
    for q in first + 1..n {
        let fq = src[q];
        if fq >= FAR {
            continue;
        }
        let qf = q as f32;
        loop {
            let p = v[k] as usize;
            let pf = p as f32;
            let cut = ((fq + qf * qf) - (src[p] + pf * pf)) / (2.0 * (qf - pf));
            if cut <= z[k] {
                // z[0] is -inf, so k > 0 here.
                k -= 1;
                continue;
            }
            k += 1;
            v[k] = q as u32;
            z[k] = cut;
            z[k + 1] = f32::INFINITY;
            break;
        }
    }
    let mut k = 0usize;
    for (q, out) in f.iter_mut().enumerate() {
        let qf = q as f32;
        while z[k + 1] < qf {
            k += 1;
        }
        let p = v[k] as usize;
        let d = qf - p as f32;
        *out = d * d + src[p];
    }
}

/// Sign of edge `u → v`'s function at `q` in the (y, z) plane, with `q` perturbed by
/// `(ε, ε²)` when it lies on the edge's line. Computed on the edge in a canonical direction
/// so the two triangles of an edge see the same value with opposite signs: a point on an
/// edge belongs to exactly one of them.
fn edge_sign(u: [f64; 2], v: [f64; 2], q: [f64; 2]) -> (f64, i32) {
    let flip = (u[0], u[1]) > (v[0], v[1]);
    let (a, b) = if flip { (v, u) } else { (u, v) };
    let e = (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0]);
    let mut s = if e > 0.0 {
        1
    } else if e < 0.0 {
        -1
    } else if b[1] != a[1] {
        if b[1] > a[1] {
            -1
        } else {
            1
        }
    } else if b[0] > a[0] {
        1
    } else {
        -1
    };
    let mut e = e;
    if flip {
        s = -s;
        e = -e;
    }
    (e, s)
}

/// Where the x-line through `q = (y, z)` crosses triangle `t`, and its winding step: +1
/// entering (the triangle faces -x), -1 leaving; `None` when it misses.
fn line_crossing(t: &[V3; 3], q: [f64; 2]) -> Option<(f64, i32)> {
    let p = |k: usize| [t[k][1], t[k][2]];
    let (ea, sa) = edge_sign(p(1), p(2), q);
    let (eb, sb) = edge_sign(p(2), p(0), q);
    let (ec, sc) = edge_sign(p(0), p(1), q);
    if !(sa == sb && sb == sc) {
        return None;
    }
    let total = ea + eb + ec;
    if total == 0.0 {
        return None;
    }
    let x = (ea * t[0][0] + eb * t[1][0] + ec * t[2][0]) / total;
    Some((x, if sa > 0 { -1 } else { 1 }))
}

/// Per slab of [`SLAB_LAYERS`] z-layers, the triangles whose z-range, widened by `pad`,
/// meets it.
fn slab_bins(tris: &[[V3; 3]], origin: V3, pitch: f64, nz: usize, pad: f64) -> Vec<Vec<u32>> {
    let n_slabs = nz.div_ceil(SLAB_LAYERS);
    let mut bins = vec![Vec::new(); n_slabs];
    for (ti, t) in tris.iter().enumerate() {
        let zlo = t.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min) - pad;
        let zhi = t.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max) + pad;
        let k0 = (((zlo - origin[2]) / pitch).ceil().max(0.0)) as usize;
        let k1 = (((zhi - origin[2]) / pitch).floor().max(-1.0) + 1.0) as usize;
        let k1 = k1.min(nz);
        if k0 >= k1 {
            continue;
        }
        for bin in &mut bins[k0 / SLAB_LAYERS..=(k1 - 1) / SLAB_LAYERS] {
            bin.push(ti as u32);
        }
    }
    bins
}

/// Index range of nodes along one axis within `[lo, hi]`.
fn node_range(lo: f64, hi: f64, origin: f64, pitch: f64, n: usize) -> (usize, usize) {
    let a = ((lo - origin) / pitch).ceil().max(0.0) as usize;
    let b = (((hi - origin) / pitch).floor() + 1.0).clamp(0.0, n as f64) as usize;
    (a.min(n), b)
}

impl Sdf {
    /// The signed distance field of a closed triangle mesh (see the module docs).
    ///
    /// `tris` from [`crate::bvh::triangles`]; the grid spans their bounds plus `margin` on
    /// every side at `pitch`, coarsened if it would hold more than `max_nodes` nodes.
    /// Exact within [`BAND_PITCHES`] pitches of the surface, a lower bound within `√3`
    /// pitches beyond.
    pub fn from_triangles(
        tris: &[[V3; 3]],
        pitch: f64,
        margin: f64,
        max_nodes: usize,
    ) -> Result<Sdf> {
        if !(pitch.is_finite() && pitch > 0.0) {
            return Err(CoreError::BadParameter {
                name: "pitch",
                value: pitch,
                expected: "a positive number of metres",
            });
        }
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(CoreError::BadParameter {
                name: "margin",
                value: margin,
                expected: "zero or a positive number of metres",
            });
        }
        if max_nodes < 8 {
            return Err(CoreError::BadParameter {
                name: "max_nodes",
                value: max_nodes as f64,
                expected: "at least 8 nodes",
            });
        }
        if tris.is_empty() {
            return Err(CoreError::EmptyMesh);
        }
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in tris.iter().flatten() {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if !(0..3).all(|k| (hi[k] - lo[k] + 2.0 * margin).is_finite()) {
            return Err(CoreError::BadParameter {
                name: "object size",
                value: (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max),
                expected: "a finite extent (coordinates too large to subtract)",
            });
        }
        let h = fitted_pitch(lo, hi, margin, pitch, max_nodes);
        let dims_f = grid_dims(lo, hi, margin, h);
        let dims = dims_f.map(|x| x as usize);
        let [nx, ny, nz] = dims;
        let origin = sub(lo, [margin; 3]);
        let w = BAND_PITCHES * h;
        let layer = nx * ny;
        let node = |i: usize, j: usize, k: usize| {
            [
                origin[0] + h * i as f64,
                origin[1] + h * j as f64,
                origin[2] + h * k as f64,
            ]
        };

        // 1. Band: squared exact distances, infinite outside the band.
        let mut values = vec![f32::INFINITY; nx * ny * nz];
        let bins = slab_bins(tris, origin, h, nz, w);
        values
            .par_chunks_mut(layer * SLAB_LAYERS)
            .zip(&bins)
            .enumerate()
            .for_each(|(s, (slab, bin))| {
                let k_base = s * SLAB_LAYERS;
                let k_end = k_base + slab.len() / layer;
                for &ti in bin {
                    let t = tris[ti as usize];
                    let tlo: V3 = std::array::from_fn(|k| {
                        t.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min) - w
                    });
                    let thi: V3 = std::array::from_fn(|k| {
                        t.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max) + w
                    });
                    let (i0, i1) = node_range(tlo[0], thi[0], origin[0], h, nx);
                    let (j0, j1) = node_range(tlo[1], thi[1], origin[1], h, ny);
                    let (k0, k1) = node_range(tlo[2], thi[2], origin[2], h, nz);
                    let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
                    let nn = norm(n);
                    let unit = if nn > 0.0 {
                        scale(n, 1.0 / nn)
                    } else {
                        [0.0; 3]
                    };
                    for k in k0.max(k_base)..k1.min(k_end) {
                        for j in j0..j1 {
                            let row = (k - k_base) * layer + j * nx;
                            // Nodes of this row within `w` of the triangle's plane.
                            let (mut a, mut b) = (i0, i1);
                            if nn > 0.0 && unit[0].abs() > 1e-12 {
                                let c = dot(unit, sub(node(0, j, k), t[0]));
                                let (x0, x1) = ((-w - c) / (h * unit[0]), (w - c) / (h * unit[0]));
                                let (x0, x1) = (x0.min(x1), x0.max(x1));
                                a = a.max(x0.ceil().max(0.0) as usize);
                                b = b.min((x1.floor() + 1.0).max(0.0) as usize);
                            }
                            for i in a..b {
                                let p = node(i, j, k);
                                let cell = &mut slab[row + i];
                                // The plane distance is a lower bound of the triangle's.
                                let pd = if nn > 0.0 {
                                    dot(unit, sub(p, t[0]))
                                } else {
                                    0.0
                                };
                                if pd.abs() > w || ((pd * pd) as f32) >= *cell {
                                    continue;
                                }
                                let d2 = norm2(sub(closest_point_on_triangle(p, t), p));
                                if d2 <= w * w && (d2 as f32) < *cell {
                                    *cell = d2 as f32;
                                }
                            }
                        }
                    }
                }
            });

        // 2. Far: squared distance (in pitches²) to the nearest band node, axis by axis.
        let mut g: Vec<f32> = vec![FAR; values.len()];
        // z: a plain two-way scan of 1-D distances, whole layers at a time.
        const CHUNK: usize = 8192;
        for k in 0..nz {
            let (prev, cur) = g.split_at_mut(k * layer);
            let cur = &mut cur[..layer];
            let seeds = &values[k * layer..(k + 1) * layer];
            let below: &[f32] = if k == 0 {
                &[]
            } else {
                &prev[(k - 1) * layer..]
            };
            cur.par_chunks_mut(CHUNK).enumerate().for_each(|(c, out)| {
                let at = c * CHUNK;
                for (o, (i, &x)) in out.iter_mut().zip(seeds[at..].iter().enumerate()) {
                    *o = if x.is_finite() {
                        0.0
                    } else if k == 0 {
                        FAR
                    } else {
                        (below[at + i] + 1.0).min(FAR)
                    };
                }
            });
        }
        for k in (0..nz.saturating_sub(1)).rev() {
            let (cur, next) = g.split_at_mut((k + 1) * layer);
            let cur = &mut cur[k * layer..];
            let above = &next[..layer];
            cur.par_chunks_mut(CHUNK).enumerate().for_each(|(c, out)| {
                for (o, &n) in out.iter_mut().zip(&above[c * CHUNK..]) {
                    *o = o.min(n + 1.0);
                }
            });
        }
        // y: columns within each layer (squared on the way in).
        g.par_chunks_mut(layer).for_each(|slab| {
            let mut scratch = EdtScratch::new(ny);
            let mut col = vec![0f32; ny];
            for i in 0..nx {
                for (j, c) in col.iter_mut().enumerate() {
                    let x = slab[i + nx * j];
                    *c = if x >= FAR { FAR } else { x * x };
                }
                edt_line(&mut col, &mut scratch);
                for (j, &c) in col.iter().enumerate() {
                    slab[i + nx * j] = c;
                }
            }
        });
        // x: contiguous lines, then the far-field values of the same line.
        g.par_chunks_mut(nx)
            .zip(values.par_chunks_mut(nx))
            .for_each_init(
                || EdtScratch::new(nx),
                |scratch, (line, out)| {
                    edt_line(line, scratch);
                    for (x, &g2) in out.iter_mut().zip(line.iter()) {
                        *x = if x.is_finite() {
                            x.sqrt()
                        } else {
                            far_distance((g2 as f64).sqrt() * h, w, h) as f32
                        };
                    }
                },
            );
        drop(g);

        // 3. Sign: winding number along x-lines.
        let bins = slab_bins(tris, origin, h, nz, 0.0);
        values
            .par_chunks_mut(layer * SLAB_LAYERS)
            .zip(&bins)
            .enumerate()
            .for_each(|(s, (slab, bin))| {
                let k_base = s * SLAB_LAYERS;
                let mut crossings: Vec<(usize, f64, i32)> = Vec::new();
                for kk in 0..slab.len() / layer {
                    let k = k_base + kk;
                    let zk = origin[2] + h * k as f64;
                    crossings.clear();
                    for &ti in bin {
                        let t = &tris[ti as usize];
                        let zlo = t.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
                        let zhi = t.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max);
                        if zk < zlo || zk > zhi {
                            continue;
                        }
                        let ylo = t.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
                        let yhi = t.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
                        let (j0, j1) = node_range(ylo, yhi, origin[1], h, ny);
                        for j in j0..j1 {
                            let yj = origin[1] + h * j as f64;
                            if let Some((x, step)) = line_crossing(t, [yj, zk]) {
                                crossings.push((j, x, step));
                            }
                        }
                    }
                    crossings.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
                    let mut c = 0;
                    while c < crossings.len() {
                        let j = crossings[c].0;
                        let row = &mut slab[kk * layer + j * nx..kk * layer + (j + 1) * nx];
                        let mut winding = 0;
                        for (i, cell) in row.iter_mut().enumerate() {
                            let xi = origin[0] + h * i as f64;
                            while c < crossings.len() && crossings[c].0 == j && crossings[c].1 < xi
                            {
                                winding += crossings[c].2;
                                c += 1;
                            }
                            if winding != 0 {
                                *cell = -*cell;
                            }
                        }
                        while c < crossings.len() && crossings[c].0 == j {
                            c += 1;
                        }
                    }
                }
            });
        Sdf::from_values(origin, h, dims, &values)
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
                    let p = [
                        origin[0] + h * i as f64,
                        origin[1] + h * j as f64,
                        origin[2] + h * k as f64,
                    ];
                    values.push((crate::geom::norm(p) - 1.0) as f32);
                }
            }
        }
        Sdf::from_values(origin, h, [n; 3], &values).unwrap()
    }

    #[test]
    fn trilinear_samples_and_capsules() {
        let s = sphere();
        assert!((s.sample([0.0, 0.0, 0.0]) + 1.0).abs() < 1e-6);
        assert!((s.sample([1.2, 0.0, 0.0]) - 0.2).abs() < 2e-3);
        // Outside the grid: a lower bound, here the distance to the grid (3.5).
        assert!((s.sample([5.0, 0.0, 0.0]) - 3.5).abs() < 1e-9);
        // A capsule along x at height 1.3 (0.3 from the sphere at x = 0): radius 0.35
        // sinks 0.05 in; radius 0.1 is clear (positive; a bound may stand for the value).
        let c = s.capsule_clearance([-0.5, 0.0, 1.3], [0.5, 0.0, 1.3], 0.35);
        assert!((c + 0.05).abs() < 5e-3, "{c}");
        let c = s.capsule_clearance([-0.5, 0.0, 1.3], [0.5, 0.0, 1.3], 0.1);
        assert!(c > 0.0 && c <= 0.2 + 5e-3, "{c}");
    }

    /// The capsule clearance from every sample, one by one (no bound skips any).
    fn every_sample(s: &Sdf, a: V3, b: V3, r: f64) -> f64 {
        let n = ((dist(a, b) / s.pitch.max(0.5 * r)).ceil() as usize).clamp(1, 256);
        (0..=n)
            .map(|k| s.sample(add(a, scale(sub(b, a), k as f64 / n as f64))))
            .fold(f64::INFINITY, f64::min)
            - r
    }

    /// The guarantees of [`Sdf::capsule_clearance_until`] for a scan `got` with `stop`
    /// against the plain `want`: deeper than the stop stays deeper, a touch is exact, a
    /// clear capsule positive.
    fn assert_scan_decides_as(got: f64, want: f64, stop: f64, what: &str) {
        if want <= stop {
            assert!(got <= stop, "{what}: {got} vs {want}");
        } else if want <= 0.0 {
            assert_eq!(got, want, "{what}");
        } else {
            assert!(got > 0.0, "{what}: {got} vs {want}");
        }
    }

    /// The skipping capsule test gives exactly the least sample wherever a capsule
    /// touches or enters the field, and a positive value wherever every sample clears it.
    #[test]
    fn skipped_samples_never_change_a_touch() {
        let s = sphere();
        let uniform = |a: V3, b: V3, r: f64| every_sample(&s, a, b, r);
        let (mut touched, mut skipped) = (0, 0);
        for i in 0..400 {
            let t = i as f64 * 0.37;
            let h = 0.6 + 0.9 * ((i * 7) % 13) as f64 / 13.0;
            let a = [-1.2 * t.cos(), 0.4 * t.sin(), h];
            let b = [1.2 * (0.5 * t).sin(), -0.9, h - 0.6 * t.cos()];
            let r = 0.02 + 0.1 * ((i * 3) % 7) as f64 / 7.0;
            let (fast, slow) = (s.capsule_clearance(a, b, r), uniform(a, b, r));
            // With an early stop: deeper than the stop stays deeper, the rest is exact.
            let stop = -0.05;
            let until = s.capsule_clearance_until(a, b, r, stop);
            assert_scan_decides_as(until, slow, stop, &format!("capsule {i}"));
            if slow <= 0.0 {
                assert_eq!(fast, slow, "capsule {i}");
                touched += 1;
            } else {
                // Positive, but a brick's bound may stand for a clear sample.
                assert!(fast > 0.0, "capsule {i}: {fast} {slow}");
                skipped += (fast != slow) as usize;
            }
        }
        assert!(touched > 50 && skipped > 50, "{touched} {skipped}");
    }

    /// A field of random values on a grid whose sides are not whole bricks.
    fn random_field(seed: u64) -> (Vec<f32>, Sdf) {
        let dims = [19usize, 13, 11];
        let mut st = seed;
        let mut next = move || {
            // splitmix64
            st = st.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = st;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let values: Vec<f32> = (0..dims.iter().product::<usize>())
            .map(|_| (2.0 * next() - 1.0) as f32)
            .collect();
        let sdf = Sdf::from_values([0.1, -0.2, 0.3], 0.05, dims, &values).unwrap();
        (values, sdf)
    }

    /// Trilinear interpolation straight from x-fastest rows, as the field was stored
    /// before the bricks.
    fn direct_sample(values: &[f32], s: &Sdf, p: V3) -> f64 {
        let [nx, ny, _] = s.dims;
        let q = scale(sub(p, s.origin), 1.0 / s.pitch);
        let (mut i, mut t, mut outside2) = ([0usize; 3], [0.0; 3], 0.0);
        for k in 0..3 {
            let hi = (s.dims[k] - 1) as f64;
            let c = q[k].clamp(0.0, hi);
            outside2 += (q[k] - c) * (q[k] - c);
            let f = c.floor().min(hi - 1.0);
            i[k] = f as usize;
            t[k] = c - f;
        }
        let at = |a: usize, b: usize, c: usize| values[a + nx * (b + ny * c)] as f64;
        let mut v = 0.0;
        for (dz, wz) in [(0, 1.0 - t[2]), (1, t[2])] {
            for (dy, wy) in [(0, 1.0 - t[1]), (1, t[1])] {
                for (dx, wx) in [(0, 1.0 - t[0]), (1, t[0])] {
                    v += wx * wy * wz * at(i[0] + dx, i[1] + dy, i[2] + dz);
                }
            }
        }
        if outside2 > 0.0 {
            let delta = outside2.sqrt() * s.pitch;
            return (v - delta).max(delta);
        }
        v
    }

    /// The bricked field gives the values of a direct trilinear sample of the rows it
    /// was made from, at random points inside, across brick seams and outside the grid;
    /// its brick bound is never above the sample; its rows come back unchanged.
    #[test]
    fn bricks_sample_as_the_rows_they_hold() {
        for seed in [1u64, 2, 3] {
            let (values, s) = random_field(seed);
            assert_eq!(s.node_values(), values);
            let ext: V3 = std::array::from_fn(|k| (s.dims[k] - 1) as f64 * s.pitch);
            let mut st = seed.wrapping_mul(7919);
            let mut rand = move || {
                st = st
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (st >> 11) as f64 / (1u64 << 53) as f64
            };
            let mut seams = 0;
            for n in 0..5000 {
                // 10 % of points outside the grid (up to a quarter of its size away).
                let spread = if n % 10 == 0 { 1.5 } else { 1.0 };
                let p: V3 =
                    std::array::from_fn(|k| s.origin[k] + ext[k] * (0.5 + spread * (rand() - 0.5)));
                let (got, want) = (s.sample(p), direct_sample(&values, &s, p));
                assert!((got - want).abs() <= 1e-12, "{p:?}: {got} vs {want}");
                let bound = s.sample_lower_bound(p);
                assert!(bound <= got, "{p:?}: bound {bound} above {got}");
                let i = ((p[0] - s.origin[0]) / s.pitch).floor();
                seams += (i as i64 % BRICK as i64 == BRICK as i64 - 1) as usize;
            }
            assert!(seams > 200, "{seams} points in cells across a brick seam");
            // Nodes themselves, the last ones included.
            let [nx, ny, nz] = s.dims;
            for (i, j, k) in [(0, 0, 0), (7, 8, 9), (8, 7, 7), (nx - 1, ny - 1, nz - 1)] {
                let p = [
                    s.origin[0] + s.pitch * i as f64,
                    s.origin[1] + s.pitch * j as f64,
                    s.origin[2] + s.pitch * k as f64,
                ];
                let want = values[i + nx * (j + ny * k)] as f64;
                assert!((s.sample(p) - want).abs() <= 1e-12, "node {i} {j} {k}");
                assert_eq!(s.node(i, j, k) as f64, want);
            }
        }
    }

    /// Known answer: a capsule of radius `r` parallel to the plane field `±(z − 0.5)`
    /// (the object below or above the plane) at height `z` has the clearance
    /// `|z − 0.5| − r` wherever it touches or enters, whichever bricks the bounds skip;
    /// a clear one is positive. The field falls towards a brick's last node layer when
    /// the object is above: a bound that missed that layer would skip contacts.
    #[test]
    fn the_brick_bound_never_skips_a_contact() {
        let (n, h) = (40usize, 0.025);
        for sign in [1.0, -1.0] {
            let values: Vec<f32> = (0..n * n * n)
                .map(|x| (sign * ((x / (n * n)) as f64 * h - 0.5)) as f32)
                .collect();
            let s = Sdf::from_values([0.0; 3], h, [n; 3], &values).unwrap();
            let mut touching = 0;
            for step in 0..400 {
                let z = 0.05 + 0.9 * step as f64 / 400.0;
                let r = 0.04;
                let c = s.capsule_clearance([0.1, 0.2, z], [0.8, 0.6, z], r);
                let exact = sign * (z - 0.5) - r;
                if exact <= 0.0 && exact > -0.05 {
                    assert!((c - exact).abs() < 1e-6, "{sign} z {z}: {c} vs {exact}");
                    touching += 1;
                } else if exact > 0.0 {
                    assert!(c > 0.0, "{sign} z {z}: {c}");
                }
                let p = [0.3, 0.4, z];
                assert!(s.sample_lower_bound(p) <= s.sample(p), "{sign} z {z}");
            }
            assert!(touching > 15, "{touching}");
        }
        let values: Vec<f32> = (0..n * n * n)
            .map(|x| ((x / (n * n)) as f64 * h - 0.5) as f32)
            .collect();
        // A wrong number of values is refused.
        let e = Sdf::from_values([0.0; 3], h, [n, n, n - 1], &values).unwrap_err();
        assert!(
            e.to_string().starts_with("parameter field values = "),
            "{e}"
        );
        // A NaN node makes every bound useless rather than wrong.
        let mut bad = values.clone();
        bad[5] = f32::NAN;
        let s = Sdf::from_values([0.0; 3], h, [n; 3], &bad).unwrap();
        assert_eq!(s.sample_lower_bound([0.5; 3]), f64::NEG_INFINITY);
    }

    /// Every capsule sample at or below the radius is read, whatever the Lipschitz bound
    /// skips: against a plain scan of every sample, on a mesh's field (band and far
    /// nodes), the sphere's exact field and random node values (steep: the bound seldom
    /// clears there), for capsules inside the grid, across its sides and outside it.
    #[test]
    fn the_lipschitz_bound_never_skips_a_contact() {
        let (v, f) = uv_sphere([0.1, -0.05, 0.02], 0.3, 12);
        let tris = crate::bvh::triangles(&v, &f).unwrap();
        let mesh = Sdf::from_triangles(&tris, 0.02, 0.1, 1 << 22).unwrap();
        let fields = [mesh, sphere(), random_field(4).1];
        let mut st = 99u64;
        let mut rand = move || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (st >> 11) as f64 / (1u64 << 53) as f64
        };
        for (i, s) in fields.iter().enumerate() {
            let size: V3 = std::array::from_fn(|k| (s.dims[k] - 1) as f64 * s.pitch);
            let plain = |a: V3, b: V3, r: f64| every_sample(s, a, b, r);
            let (mut touching, mut inside_grid) = (0, 0);
            for case in 0..3000 {
                // 20 % of the capsules reach out of the grid.
                let spread = if case % 5 == 0 { 1.4 } else { 1.0 };
                let mut point = || -> V3 {
                    std::array::from_fn(|k| s.origin[k] + size[k] * (0.5 + spread * (rand() - 0.5)))
                };
                let (a, b) = (point(), point());
                let r = size[0] * (0.01 + 0.1 * rand());
                let want = plain(a, b, r);
                inside_grid += (s.holds(a) && s.holds(b)) as usize;
                for stop in [f64::NEG_INFINITY, -0.02 * size[0]] {
                    let got = s.capsule_clearance_until(a, b, r, stop);
                    assert_scan_decides_as(got, want, stop, &format!("field {i} case {case}"));
                }
                touching += (want <= 0.0) as usize;
            }
            assert!(
                touching > 300 && inside_grid > 1500,
                "field {i}: {touching} {inside_grid}"
            );
        }
        // The mesh's field and the exact one change by about a pitch per pitch.
        for s in &fields[..2] {
            for k in 0..3 {
                assert!((0.9..1.2).contains(&s.lipschitz[k]), "{:?}", s.lipschitz);
            }
        }
    }

    /// Known answers of the node slopes: a plane field `z − 0.5` has slopes (0, 0, 1);
    /// one steeper in y has that slope in y; a NaN node makes them infinite (no bound).
    #[test]
    fn node_slopes_of_plane_fields() {
        let (n, h) = (12usize, 0.025);
        let plane = |gy: f64| -> Vec<f32> {
            (0..n * n * n)
                .map(|x| ((x / (n * n)) as f64 * h - 0.5 + gy * ((x / n) % n) as f64 * h) as f32)
                .collect()
        };
        let s = Sdf::from_values([0.0; 3], h, [n; 3], &plane(0.0)).unwrap();
        assert_eq!(s.lipschitz[0], 0.0);
        assert_eq!(s.lipschitz[1], 0.0);
        assert!((s.lipschitz[2] - 1.0).abs() < 1e-5, "{:?}", s.lipschitz);
        let s = Sdf::from_values([0.0; 3], h, [n; 3], &plane(3.0)).unwrap();
        assert!((s.lipschitz[1] - 3.0).abs() < 1e-5, "{:?}", s.lipschitz);
        let mut bad = plane(0.0);
        bad[40] = f32::NAN;
        let s = Sdf::from_values([0.0; 3], h, [n; 3], &bad).unwrap();
        assert!(
            s.lipschitz.iter().all(|l| *l == f64::INFINITY),
            "{:?}",
            s.lipschitz
        );
        // Such a field still scans every sample: a capsule through it touches exactly.
        let c = s.capsule_clearance([0.05, 0.05, 0.25], [0.2, 0.2, 0.25], 0.01);
        assert!((c + 0.26).abs() < 1e-6, "{c}");
    }

    /// A UV sphere of radius `r` at `c`, counter-clockwise seen from outside.
    fn uv_sphere(c: V3, r: f64, n: usize) -> (Vec<V3>, Vec<[u64; 3]>) {
        let mut v = vec![[c[0], c[1], c[2] + r], [c[0], c[1], c[2] - r]];
        for a in 1..n {
            let th = std::f64::consts::PI * a as f64 / n as f64;
            for b in 0..2 * n {
                let ph = std::f64::consts::PI * b as f64 / n as f64;
                v.push([
                    c[0] + r * th.sin() * ph.cos(),
                    c[1] + r * th.sin() * ph.sin(),
                    c[2] + r * th.cos(),
                ]);
            }
        }
        let ring = |a: usize, b: usize| (2 + (a - 1) * 2 * n + b % (2 * n)) as u64;
        let mut f = Vec::new();
        for b in 0..2 * n {
            f.push([0, ring(1, b), ring(1, b + 1)]);
            f.push([1, ring(n - 1, b + 1), ring(n - 1, b)]);
        }
        for a in 1..n - 1 {
            for b in 0..2 * n {
                f.push([ring(a, b), ring(a + 1, b), ring(a + 1, b + 1)]);
                f.push([ring(a, b), ring(a + 1, b + 1), ring(a, b + 1)]);
            }
        }
        (v, f)
    }

    fn check_against_bvh(v: &[V3], f: &[[u64; 3]], pitch: f64) {
        let tris = crate::bvh::triangles(v, f).unwrap();
        let sdf = Sdf::from_triangles(&tris, pitch, 0.3, 1 << 22).unwrap();
        let bvh = crate::bvh::TriangleBvh::new(tris);
        let [nx, ny, nz] = sdf.dims;
        let h = sdf.pitch;
        let band = BAND_PITCHES * h;
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let p = [
                        sdf.origin[0] + h * i as f64,
                        sdf.origin[1] + h * j as f64,
                        sdf.origin[2] + h * k as f64,
                    ];
                    let exact = bvh.signed_distance(p);
                    let got = sdf.node(i, j, k) as f64;
                    if exact.abs() <= band {
                        assert!(
                            (got - exact).abs() < 1e-5,
                            "band node {p:?}: {got} vs {exact}"
                        );
                    } else {
                        // Same side, never farther than the truth, at most √3 pitches nearer.
                        assert_eq!(
                            got.signum(),
                            exact.signum(),
                            "sign at {p:?}: {got} vs {exact}"
                        );
                        assert!(got.abs() <= exact.abs() + 1e-5, "{p:?}: {got} vs {exact}");
                        assert!(
                            got.abs() >= exact.abs() - 1.75 * h,
                            "{p:?}: {got} vs {exact}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn field_of_a_sphere_matches_exact_distances() {
        let (v, f) = uv_sphere([0.1, -0.2, 0.3], 0.5, 16);
        check_against_bvh(&v, &f, 0.05);
    }

    #[test]
    fn field_of_grid_aligned_and_inverted_cubes() {
        // The cube's faces lie on grid planes and its edges on grid lines: the sign pass
        // must count a line through an edge or a vertex once.
        let v: Vec<V3> = (0..8)
            .map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64])
            .collect();
        let f: Vec<[u64; 3]> = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        check_against_bvh(&v, &f, 0.1);
        let inv: Vec<[u64; 3]> = f.iter().map(|t| [t[0], t[2], t[1]]).collect();
        check_against_bvh(&v, &inv, 0.1);
    }

    #[test]
    fn a_grid_too_fine_is_coarsened_to_the_budget() {
        let (v, f) = uv_sphere([0.0; 3], 1.0, 8);
        let tris = crate::bvh::triangles(&v, &f).unwrap();
        let sdf = Sdf::from_triangles(&tris, 1e-4, 0.0, 100_000).unwrap();
        let n: usize = sdf.dims.iter().product();
        assert!(
            n <= 100_000 && n > 90_000,
            "{n} nodes at pitch {}",
            sdf.pitch
        );
        let exact = crate::bvh::TriangleBvh::new(tris.clone()).signed_distance([0.0; 3]);
        let got = sdf.sample([0.0; 3]);
        // Node values within √3 h of the truth, and trilinear between nodes another √3 h / 2.
        assert!(
            got >= exact && got <= exact + 2.6 * sdf.pitch,
            "{got} vs {exact}"
        );
        // A pitch so small the node count overflows, and a huge object: still bounded.
        let tiny = Sdf::from_triangles(&tris, 1e-300, 0.0, 100_000).unwrap();
        assert!(tiny.dims.iter().product::<usize>() <= 100_000 && tiny.pitch.is_finite());
        let huge: Vec<[V3; 3]> = tris.iter().map(|t| t.map(|p| scale(p, 1e150))).collect();
        let big = Sdf::from_triangles(&huge, 1e-3, 0.0, 100_000).unwrap();
        assert!(big.dims.iter().product::<usize>() <= 100_000);
        let far: Vec<[V3; 3]> = vec![[[-1e308, 0.0, 0.0], [1e308, 0.0, 0.0], [0.0, 1.0, 0.0]]];
        let e = Sdf::from_triangles(&far, 1e-3, 0.0, 100_000).unwrap_err();
        assert!(e.to_string().starts_with("parameter object size = "), "{e}");
        for bad in [0.0, -1.0, f64::NAN] {
            let e = Sdf::from_triangles(&tris, bad, 0.0, 100).unwrap_err();
            assert!(e.to_string().starts_with("parameter pitch = "), "{e}");
        }
    }
}
