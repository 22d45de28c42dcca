//! Exact distances from points to a triangle soup, and inside/outside, through a
//! bounding-volume hierarchy of triangles.
//!
//! [`TriangleBvh`] answers the nearest triangle of a point (exact point-triangle distance,
//! Ericson, *Real-Time Collision Detection* §5.1.5) in `O(log m)` and whether a point is
//! inside a closed mesh by the winding number along rays (three rays, majority vote, so a
//! ray that grazes an edge cannot flip the answer). It is the exact reference that the
//! object field ([`crate::sdf`]) is checked against and what `measure_against_mesh` uses.

use crate::error::{CoreError, Result};
use crate::geom::{add, cross, dot, norm2, scale, sub, V3};

/// Triangles per leaf: below this a linear scan beats descending further.
const LEAF_SIZE: usize = 4;

/// Ray directions of the inside test: not along any axis or diagonal, so the rays of a
/// grid-aligned query point do not run along the edges of an axis-aligned (CAD) mesh.
const RAY_DIRECTIONS: [V3; 3] = [
    [0.519_615_2, 0.692_820_3, 0.5],
    [-0.267_261_2, 0.534_522_5, 0.801_783_7],
    [0.872_871_6, -0.218_217_9, -0.436_435_8],
];

/// Positions and faces checked for the distance queries: finite coordinates, every index
/// in range.
pub fn triangles(positions: &[V3], faces: &[[u64; 3]]) -> Result<Vec<[V3; 3]>> {
    if faces.is_empty() {
        return Err(CoreError::EmptyMesh);
    }
    let n = positions.len();
    for (v, p) in positions.iter().enumerate() {
        if !p.iter().all(|x| x.is_finite()) {
            return Err(CoreError::NonFiniteVertex {
                vertex: v,
                x: p[0],
                y: p[1],
                z: p[2],
            });
        }
    }
    faces
        .iter()
        .enumerate()
        .map(|(f, t)| {
            let mut out = [[0.0; 3]; 3];
            for (k, &i) in t.iter().enumerate() {
                if i >= n as u64 {
                    return Err(CoreError::FaceIndexOutOfRange {
                        face: f,
                        index: i,
                        n_vertices: n,
                    });
                }
                out[k] = positions[i as usize];
            }
            Ok(out)
        })
        .collect()
}

#[derive(Debug, Clone)]
struct Node {
    lo: V3,
    hi: V3,
    /// Leaf: first triangle in `order`; inner: index of the left child (right is next
    /// after the left subtree, stored in `right`).
    start: u32,
    /// Leaf: number of triangles; 0 for an inner node.
    count: u32,
    right: u32,
}

/// A bounding-volume hierarchy over triangles (median split on the longest axis).
#[derive(Debug, Clone)]
pub struct TriangleBvh {
    tris: Vec<[V3; 3]>,
    order: Vec<u32>,
    nodes: Vec<Node>,
}

/// The nearest point of the mesh to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    pub distance2: f64,
    pub face: usize,
    pub point: V3,
}

fn bounds_of(tris: &[[V3; 3]], ids: &[u32]) -> (V3, V3) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &t in ids {
        for p in &tris[t as usize] {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    (lo, hi)
}

fn box_distance2(p: V3, lo: V3, hi: V3) -> f64 {
    (0..3)
        .map(|k| {
            let d = (lo[k] - p[k]).max(p[k] - hi[k]).max(0.0);
            d * d
        })
        .sum()
}

/// Does the ray `o + t d`, `t >= 0`, meet the box? (slab test; `inv` = 1 / d)
fn ray_hits_box(o: V3, inv: V3, lo: V3, hi: V3) -> bool {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        let a = (lo[k] - o[k]) * inv[k];
        let b = (hi[k] - o[k]) * inv[k];
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    t0 <= t1
}

/// The point of triangle `abc` nearest to `p` (Ericson §5.1.5, by Voronoi regions).
pub fn closest_point_on_triangle(p: V3, [a, b, c]: [V3; 3]) -> V3 {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return add(a, scale(ab, v));
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return add(a, scale(ac, w));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return add(b, scale(sub(c, b), w));
    }
    let denom = va + vb + vc;
    if denom.abs() <= f64::MIN_POSITIVE {
        // A degenerate triangle whose regions all failed: its vertices are one point.
        return a;
    }
    let v = vb / denom;
    let w = vc / denom;
    add(a, add(scale(ab, v), scale(ac, w)))
}

/// Signed crossing of the ray `o + t d` (`t > 0`) with triangle `abc` (Möller–Trumbore):
/// +1 when the ray leaves through the front (counter-clockwise) side, -1 when it enters,
/// 0 when it misses.
fn ray_crossing(o: V3, d: V3, [a, b, c]: [V3; 3]) -> i32 {
    let e1 = sub(b, a);
    let e2 = sub(c, a);
    let pv = cross(d, e2);
    let det = dot(e1, pv);
    if det == 0.0 {
        return 0;
    }
    let inv = 1.0 / det;
    let tv = sub(o, a);
    let u = dot(tv, pv) * inv;
    if !(0.0..=1.0).contains(&u) {
        return 0;
    }
    let qv = cross(tv, e1);
    let v = dot(d, qv) * inv;
    if v < 0.0 || u + v > 1.0 {
        return 0;
    }
    if dot(e2, qv) * inv <= 0.0 {
        return 0;
    }
    if det < 0.0 {
        1
    } else {
        -1
    }
}

impl TriangleBvh {
    /// Build the hierarchy. `tris` from [`triangles`].
    pub fn new(tris: Vec<[V3; 3]>) -> Self {
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        let centroids: Vec<V3> = tris
            .iter()
            .map(|[a, b, c]| scale(add(add(*a, *b), *c), 1.0 / 3.0))
            .collect();
        let mut nodes = Vec::with_capacity(2 * tris.len() / LEAF_SIZE + 1);
        let n = order.len();
        build(&tris, &centroids, &mut order, 0, n, &mut nodes);
        TriangleBvh { tris, order, nodes }
    }

    pub fn len(&self) -> usize {
        self.tris.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// The nearest point of the mesh to `p`.
    pub fn nearest(&self, p: V3) -> Nearest {
        let mut best = Nearest {
            distance2: f64::INFINITY,
            face: 0,
            point: p,
        };
        let mut stack: Vec<u32> = Vec::with_capacity(64);
        if self.nodes.is_empty() {
            return best;
        }
        stack.push(0);
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            if box_distance2(p, node.lo, node.hi) >= best.distance2 {
                continue;
            }
            if node.count > 0 {
                let s = node.start as usize;
                for &t in &self.order[s..s + node.count as usize] {
                    let q = closest_point_on_triangle(p, self.tris[t as usize]);
                    let d2 = norm2(sub(q, p));
                    if d2 < best.distance2 {
                        best = Nearest {
                            distance2: d2,
                            face: t as usize,
                            point: q,
                        };
                    }
                }
                continue;
            }
            let (l, r) = (i + 1, node.right);
            let dl = box_distance2(p, self.nodes[l as usize].lo, self.nodes[l as usize].hi);
            let dr = box_distance2(p, self.nodes[r as usize].lo, self.nodes[r as usize].hi);
            // Nearer child last, so it is popped first.
            if dl < dr {
                stack.push(r);
                stack.push(l);
            } else {
                stack.push(l);
                stack.push(r);
            }
        }
        best
    }

    /// The winding number of the mesh around `p` along the ray `p + t d`.
    fn winding_along(&self, p: V3, d: V3) -> i32 {
        let inv = [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]];
        let mut w = 0;
        let mut stack: Vec<u32> = Vec::with_capacity(64);
        if self.nodes.is_empty() {
            return 0;
        }
        stack.push(0);
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            if !ray_hits_box(p, inv, node.lo, node.hi) {
                continue;
            }
            if node.count > 0 {
                let s = node.start as usize;
                for &t in &self.order[s..s + node.count as usize] {
                    w += ray_crossing(p, d, self.tris[t as usize]);
                }
            } else {
                stack.push(node.right);
                stack.push(i + 1);
            }
        }
        w
    }

    /// Is `p` inside the closed surface? Nonzero winding along at least two of three rays,
    /// so an inverted mesh (winding -1) still has an inside and a doubled face does not
    /// turn the inside out.
    pub fn contains(&self, p: V3) -> bool {
        RAY_DIRECTIONS
            .iter()
            .filter(|&&d| self.winding_along(p, d) != 0)
            .count()
            >= 2
    }

    /// Signed distance: negative inside, positive outside.
    pub fn signed_distance(&self, p: V3) -> f64 {
        let d = self.nearest(p).distance2.sqrt();
        if self.contains(p) {
            -d
        } else {
            d
        }
    }
}

fn build(
    tris: &[[V3; 3]],
    centroids: &[V3],
    order: &mut [u32],
    start: usize,
    end: usize,
    nodes: &mut Vec<Node>,
) -> u32 {
    let me = nodes.len() as u32;
    let (lo, hi) = bounds_of(tris, &order[start..end]);
    nodes.push(Node {
        lo,
        hi,
        start: start as u32,
        count: (end - start) as u32,
        right: 0,
    });
    if end - start <= LEAF_SIZE {
        return me;
    }
    let mut clo = [f64::INFINITY; 3];
    let mut chi = [f64::NEG_INFINITY; 3];
    for &t in &order[start..end] {
        let c = centroids[t as usize];
        for k in 0..3 {
            clo[k] = clo[k].min(c[k]);
            chi[k] = chi[k].max(c[k]);
        }
    }
    let axis = (0..3)
        .max_by(|&a, &b| (chi[a] - clo[a]).total_cmp(&(chi[b] - clo[b])))
        .unwrap_or(0);
    let mid = (start + end) / 2;
    order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
        centroids[a as usize][axis].total_cmp(&centroids[b as usize][axis])
    });
    nodes[me as usize].count = 0;
    build(tris, centroids, order, start, mid, nodes);
    let right = build(tris, centroids, order, mid, end, nodes);
    nodes[me as usize].right = right;
    me
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit cube [0, 1]³, counter-clockwise seen from outside.
    pub(crate) fn cube() -> (Vec<V3>, Vec<[u64; 3]>) {
        let v: Vec<V3> = (0..8)
            .map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64])
            .collect();
        let f = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6], // z = 0, z = 1
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7], // y = 0, y = 1
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5], // x = 0, x = 1
        ];
        (v, f)
    }

    #[test]
    fn cube_distances_and_inside() {
        let (v, f) = cube();
        let bvh = TriangleBvh::new(triangles(&v, &f).unwrap());
        assert!((bvh.signed_distance([0.5, 0.5, 0.5]) + 0.5).abs() < 1e-12);
        assert!((bvh.signed_distance([0.5, 0.5, 0.1]) + 0.1).abs() < 1e-12);
        assert!((bvh.signed_distance([2.0, 0.5, 0.5]) - 1.0).abs() < 1e-12);
        // Nearest to a corner region: distance to the vertex (1, 1, 1).
        assert!((bvh.signed_distance([2.0, 2.0, 2.0]) - 3f64.sqrt()).abs() < 1e-12);
        // Points on a face's plane, grid-aligned with the cube's edges.
        assert!(bvh.contains([0.5, 0.5, 0.5]));
        assert!(!bvh.contains([1.5, 0.5, 0.5]));
        // Inverted: still an inside.
        let inv: Vec<[u64; 3]> = f.iter().map(|t| [t[0], t[2], t[1]]).collect();
        let bvh = TriangleBvh::new(triangles(&v, &inv).unwrap());
        assert!(bvh.contains([0.5, 0.5, 0.5]));
        assert!(!bvh.contains([-0.5, 0.5, 0.5]));
    }

    #[test]
    fn bad_indices_are_refused() {
        let (v, _) = cube();
        let e = triangles(&v, &[[0, 1, 9]]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "face 0 refers to vertex 9, but the mesh has only 8 vertices"
        );
        assert_eq!(triangles(&v, &[]).unwrap_err(), CoreError::EmptyMesh);
    }

    #[test]
    fn nearest_matches_brute_force() {
        // A noisy sphere-ish soup: random triangles, brute force against the hierarchy.
        let mut s = 12345u64;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 1_000_000) as f64 / 1_000_000.0
        };
        let tris: Vec<[V3; 3]> = (0..500)
            .map(|_| {
                let c = [rnd(), rnd(), rnd()];
                let mut t = [[0.0; 3]; 3];
                for p in &mut t {
                    *p = [
                        c[0] + 0.05 * rnd(),
                        c[1] + 0.05 * rnd(),
                        c[2] + 0.05 * rnd(),
                    ];
                }
                t
            })
            .collect();
        let bvh = TriangleBvh::new(tris.clone());
        for _ in 0..200 {
            let p = [2.0 * rnd() - 0.5, 2.0 * rnd() - 0.5, 2.0 * rnd() - 0.5];
            let brute = tris
                .iter()
                .map(|&t| norm2(sub(closest_point_on_triangle(p, t), p)))
                .fold(f64::INFINITY, f64::min);
            assert!((bvh.nearest(p).distance2 - brute).abs() < 1e-15);
        }
    }
}
