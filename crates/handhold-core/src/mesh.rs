//! Triangle-mesh topology: half-edges with twins, vertex stars, face normals, and the
//! validation report that tells a user whether Plumber can run on the mesh.
//!
//! Half-edge `h = 3 f + i` runs from `faces[f][i]` to `faces[f][(i + 1) % 3]`. Its twin is
//! the opposite half-edge of the neighbouring face, or [`NONE`] on a boundary, on a
//! non-manifold edge (more than two faces) and on an edge whose two faces disagree in
//! orientation: the traversals of [`crate::bubble`] stop there instead of going wrong.

use crate::error::{CoreError, Result};
use crate::geom::{cross, norm, norm2, sub, V3};

/// Marks a missing twin.
pub const NONE: u32 = u32::MAX;

/// A triangle mesh with the adjacency Plumber needs. Immutable once built.
#[derive(Debug, Clone)]
pub struct Mesh {
    pub positions: Vec<V3>,
    pub faces: Vec<[u32; 3]>,
    /// Twin of each half-edge, or [`NONE`].
    pub twin: Vec<u32>,
    /// Unit normal of each face (zero for a degenerate face).
    pub face_normals: Vec<V3>,
    /// CSR: the outgoing half-edges of vertex `v` are `star[star_start[v]..star_start[v+1]]`
    /// (one for each face around `v`).
    pub star_start: Vec<u32>,
    pub star: Vec<u32>,
    /// CSR: the distinct neighbour vertices of `v`.
    pub nbr_start: Vec<u32>,
    pub nbr: Vec<u32>,
    /// Length of the bounding-box diagonal.
    pub diagonal: f64,
}

/// What [`Mesh::check`] found. Counts only; the Python front turns them into advice.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshReport {
    pub n_vertices: usize,
    pub n_faces: usize,
    pub n_edges: usize,
    pub boundary_edges: usize,
    pub non_manifold_edges: usize,
    pub inconsistent_edges: usize,
    pub non_manifold_vertices: usize,
    pub unreferenced_vertices: usize,
    pub degenerate_faces: usize,
    pub components: usize,
    /// Euler characteristic over the referenced vertices: V - E + F.
    pub euler: i64,
    /// First offending vertex/face/edge of each kind, for error messages.
    pub first_boundary_edge: Option<(u32, u32)>,
    pub first_non_manifold_edge: Option<(u32, u32)>,
    pub first_inconsistent_edge: Option<(u32, u32)>,
    pub first_non_manifold_vertex: Option<u32>,
    pub first_degenerate_face: Option<u32>,
}

impl MeshReport {
    /// True when Plumber's input contract holds: closed, 2-manifold, consistently oriented.
    pub fn is_closed_manifold(&self) -> bool {
        self.boundary_edges == 0
            && self.non_manifold_edges == 0
            && self.inconsistent_edges == 0
            && self.non_manifold_vertices == 0
    }
}

#[inline]
pub fn next_he(h: u32) -> u32 {
    if h % 3 == 2 {
        h - 2
    } else {
        h + 1
    }
}
#[inline]
pub fn prev_he(h: u32) -> u32 {
    if h % 3 == 0 {
        h + 2
    } else {
        h - 1
    }
}
#[inline]
pub fn face_of(h: u32) -> u32 {
    h / 3
}

impl Mesh {
    /// Build the topology. Fails on an empty mesh, an index out of range, a non-finite
    /// coordinate or more than 2³² − 2 vertices; every other defect is tolerated here and
    /// reported by [`Mesh::check`].
    pub fn new(positions: Vec<V3>, faces: Vec<[u64; 3]>) -> Result<Self> {
        let n = positions.len();
        if faces.is_empty() {
            return Err(CoreError::EmptyMesh);
        }
        if n >= NONE as usize || faces.len() * 3 >= NONE as usize {
            return Err(CoreError::TooLarge {
                count: n.max(faces.len() * 3),
                max: NONE as usize - 1,
            });
        }
        for (i, p) in positions.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
                return Err(CoreError::NonFiniteVertex {
                    vertex: i,
                    x: p[0],
                    y: p[1],
                    z: p[2],
                });
            }
        }
        let mut tri = Vec::with_capacity(faces.len());
        for (f, face) in faces.iter().enumerate() {
            for &idx in face {
                if idx as usize >= n {
                    return Err(CoreError::FaceIndexOutOfRange {
                        face: f,
                        index: idx,
                        n_vertices: n,
                    });
                }
            }
            tri.push([face[0] as u32, face[1] as u32, face[2] as u32]);
        }
        Ok(Self::build(positions, tri))
    }

    fn build(positions: Vec<V3>, faces: Vec<[u32; 3]>) -> Self {
        let n = positions.len();
        let nh = faces.len() * 3;
        // Twins: the two oppositely oriented half-edges of a manifold edge.
        let mut twin = vec![NONE; nh];
        for_each_edge(&faces, |_, run| {
            if let [(_, h0), (_, h1)] = *run {
                if endpoints(&faces, h0).0 != endpoints(&faces, h1).0 {
                    twin[h0 as usize] = h1;
                    twin[h1 as usize] = h0;
                }
            }
        });
        // Vertex stars (outgoing half-edges).
        let mut count = vec![0u32; n + 1];
        for f in &faces {
            for &v in f {
                count[v as usize + 1] += 1;
            }
        }
        for v in 0..n {
            count[v + 1] += count[v];
        }
        let star_start = count.clone();
        let mut fill = count;
        let mut star = vec![0u32; nh];
        for (fi, f) in faces.iter().enumerate() {
            for (c, &v) in f.iter().enumerate() {
                star[fill[v as usize] as usize] = (3 * fi + c) as u32;
                fill[v as usize] += 1;
            }
        }
        // Neighbours: destinations of outgoing half-edges plus origins of incoming ones.
        let mut nbr_start = vec![0u32; n + 1];
        let mut nbr: Vec<u32> = Vec::with_capacity(nh);
        let mut scratch: Vec<u32> = Vec::new();
        for v in 0..n {
            scratch.clear();
            for &h in &star[star_start[v] as usize..star_start[v + 1] as usize] {
                let f = &faces[face_of(h) as usize];
                let c = (h % 3) as usize;
                scratch.push(f[(c + 1) % 3]);
                scratch.push(f[(c + 2) % 3]);
            }
            scratch.sort_unstable();
            scratch.dedup();
            scratch.retain(|&w| w as usize != v);
            nbr.extend_from_slice(&scratch);
            nbr_start[v + 1] = nbr.len() as u32;
        }
        let face_normals = faces
            .iter()
            .map(|f| {
                let (a, b, c) = (
                    positions[f[0] as usize],
                    positions[f[1] as usize],
                    positions[f[2] as usize],
                );
                let nrm = cross(sub(b, a), sub(c, a));
                let l = norm(nrm);
                if l > 0.0 {
                    [nrm[0] / l, nrm[1] / l, nrm[2] / l]
                } else {
                    [0.0; 3]
                }
            })
            .collect();
        let diagonal = bbox_diagonal(&positions, &faces);
        Mesh {
            positions,
            faces,
            twin,
            face_normals,
            star_start,
            star,
            nbr_start,
            nbr,
            diagonal,
        }
    }

    #[inline]
    pub fn n_vertices(&self) -> usize {
        self.positions.len()
    }
    #[inline]
    pub fn n_faces(&self) -> usize {
        self.faces.len()
    }
    /// Origin and destination of half-edge `h`.
    #[inline]
    pub fn he(&self, h: u32) -> (u32, u32) {
        endpoints(&self.faces, h)
    }
    #[inline]
    pub fn star_of(&self, v: u32) -> &[u32] {
        &self.star[self.star_start[v as usize] as usize..self.star_start[v as usize + 1] as usize]
    }
    #[inline]
    pub fn neighbours(&self, v: u32) -> &[u32] {
        &self.nbr[self.nbr_start[v as usize] as usize..self.nbr_start[v as usize + 1] as usize]
    }
    #[inline]
    pub fn pos(&self, v: u32) -> V3 {
        self.positions[v as usize]
    }

    /// The same mesh with its vertices and faces renumbered: vertex `v` becomes
    /// `new_vertex[v]`, new face `g` is old face `old_face[g]` (both permutations). Each
    /// face keeps its corner order, so half-edge `3 f + i` becomes `3 g + i`, and every
    /// star and neighbour list keeps its order (mapped, not re-sorted): a traversal from
    /// mapped seeds visits the mapped vertices and half-edges in the same order as on
    /// `self`, and so computes the same numbers bit for bit.
    pub fn permuted(&self, new_vertex: &[u32], old_face: &[u32]) -> Mesh {
        let (n, nf) = (self.n_vertices(), self.n_faces());
        assert!(new_vertex.len() == n && old_face.len() == nf);
        let mut old_vertex = vec![0u32; n];
        for (o, &v) in new_vertex.iter().enumerate() {
            old_vertex[v as usize] = o as u32;
        }
        let mut new_face = vec![0u32; nf];
        for (g, &o) in old_face.iter().enumerate() {
            new_face[o as usize] = g as u32;
        }
        let new_he = |h: u32| {
            if h == NONE {
                NONE
            } else {
                3 * new_face[face_of(h) as usize] + h % 3
            }
        };
        let faces = old_face
            .iter()
            .map(|&o| self.faces[o as usize].map(|v| new_vertex[v as usize]))
            .collect();
        let twin = old_face
            .iter()
            .flat_map(|&o| (0..3).map(move |i| 3 * o + i))
            .map(|h| new_he(self.twin[h as usize]))
            .collect();
        let face_normals = old_face
            .iter()
            .map(|&o| self.face_normals[o as usize])
            .collect();
        let (mut star_start, mut star) = (
            Vec::with_capacity(n + 1),
            Vec::with_capacity(self.star.len()),
        );
        let (mut nbr_start, mut nbr) = (
            Vec::with_capacity(n + 1),
            Vec::with_capacity(self.nbr.len()),
        );
        star_start.push(0);
        nbr_start.push(0);
        for &o in &old_vertex {
            star.extend(self.star_of(o).iter().map(|&h| new_he(h)));
            star_start.push(star.len() as u32);
            nbr.extend(self.neighbours(o).iter().map(|&w| new_vertex[w as usize]));
            nbr_start.push(nbr.len() as u32);
        }
        Mesh {
            positions: old_vertex
                .iter()
                .map(|&o| self.positions[o as usize])
                .collect(),
            faces,
            twin,
            face_normals,
            star_start,
            star,
            nbr_start,
            nbr,
            diagonal: self.diagonal,
        }
    }

    /// Count every defect Plumber cares about.
    pub fn check(&self) -> MeshReport {
        let mut r = MeshReport {
            n_vertices: self.n_vertices(),
            n_faces: self.n_faces(),
            ..Default::default()
        };
        for_each_edge(&self.faces, |edge, run| {
            r.n_edges += 1;
            match *run {
                [_] => {
                    r.boundary_edges += 1;
                    r.first_boundary_edge.get_or_insert(edge);
                }
                [(_, h0), (_, h1)] => {
                    if self.he(h0).0 == self.he(h1).0 {
                        r.inconsistent_edges += 1;
                        r.first_inconsistent_edge.get_or_insert(edge);
                    }
                }
                _ => {
                    r.non_manifold_edges += 1;
                    r.first_non_manifold_edge.get_or_insert(edge);
                }
            }
        });
        // Degenerate faces: a repeated index or (numerically) zero area.
        let tiny = (self.diagonal * 1e-12).powi(2);
        for (fi, f) in self.faces.iter().enumerate() {
            let (a, b, c) = (self.pos(f[0]), self.pos(f[1]), self.pos(f[2]));
            let area2 = norm2(cross(sub(b, a), sub(c, a)));
            if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] || area2 <= tiny {
                r.degenerate_faces += 1;
                r.first_degenerate_face.get_or_insert(fi as u32);
            }
        }
        // Vertex fans: a manifold vertex has one fan of faces joined through twins.
        let mut seen: Vec<u32> = Vec::new();
        for v in 0..self.n_vertices() as u32 {
            let star = self.star_of(v);
            if star.is_empty() {
                r.unreferenced_vertices += 1;
                continue;
            }
            seen.clear();
            seen.push(star[0]);
            // Walk both ways around v from the first outgoing half-edge.
            let mut h = star[0];
            loop {
                let t = self.twin[prev_he(h) as usize];
                if t == NONE || t == star[0] || seen.contains(&t) {
                    break;
                }
                seen.push(t);
                h = t;
            }
            let mut h = star[0];
            loop {
                let t = self.twin[h as usize];
                if t == NONE {
                    break;
                }
                let o = next_he(t);
                if o == star[0] || seen.contains(&o) {
                    break;
                }
                seen.push(o);
                h = o;
            }
            if seen.len() != star.len() {
                r.non_manifold_vertices += 1;
                r.first_non_manifold_vertex.get_or_insert(v);
            }
        }
        // Components through shared vertices (union-find).
        let n = self.n_vertices();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                p[x as usize] = p[p[x as usize] as usize];
                x = p[x as usize];
            }
            x
        }
        for f in &self.faces {
            for k in 1..3 {
                let (a, b) = (find(&mut parent, f[0]), find(&mut parent, f[k]));
                if a != b {
                    parent[a as usize] = b;
                }
            }
        }
        let mut roots = 0;
        for v in 0..n as u32 {
            if !self.star_of(v).is_empty() && find(&mut parent, v) == v {
                roots += 1;
            }
        }
        r.components = roots;
        let referenced = (n - r.unreferenced_vertices) as i64;
        r.euler = referenced - r.n_edges as i64 + r.n_faces as i64;
        r
    }
}

/// Visits every undirected edge once, in (lo, hi) vertex order, with the half-edges along
/// it (one on a boundary, two on a manifold edge, more on a non-manifold one), each as
/// `(key, half-edge)`. `build` pairs twins and `check` counts defects from this one
/// grouping, so they agree on what an edge is.
fn for_each_edge(faces: &[[u32; 3]], mut visit: impl FnMut((u32, u32), &[(u64, u32)])) {
    // A counting sort by the lower vertex, then each vertex's few edges sorted: the
    // order of one sort of every (key, half-edge), without sorting them all at once.
    let nh = (faces.len() * 3) as u32;
    let lo_of = |h: u32| {
        let (a, b) = endpoints(faces, h);
        a.min(b) as usize
    };
    let nv = faces.iter().flatten().max().map_or(0, |&v| v as usize + 1);
    let mut start = vec![0usize; nv + 1];
    for h in 0..nh {
        start[lo_of(h) + 1] += 1;
    }
    for v in 0..nv {
        start[v + 1] += start[v];
    }
    let mut at = start.clone();
    let mut keyed = vec![(0u64, 0u32); nh as usize];
    for h in 0..nh {
        let (a, b) = endpoints(faces, h);
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        keyed[at[lo as usize]] = (((lo as u64) << 32) | hi as u64, h);
        at[lo as usize] += 1;
    }
    for w in start.windows(2) {
        let bucket = &mut keyed[w[0]..w[1]];
        bucket.sort_unstable();
        for run in bucket.chunk_by(|x, y| x.0 == y.0) {
            visit(((run[0].0 >> 32) as u32, run[0].0 as u32), run);
        }
    }
}

#[inline]
fn endpoints(faces: &[[u32; 3]], h: u32) -> (u32, u32) {
    let f = &faces[(h / 3) as usize];
    let c = (h % 3) as usize;
    (f[c], f[(c + 1) % 3])
}

fn bbox_diagonal(positions: &[V3], faces: &[[u32; 3]]) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for f in faces {
        for &v in f {
            let p = positions[v as usize];
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    norm(sub(hi, lo))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A closed octahedron: 6 vertices, 8 faces, outward orientation.
    pub fn octahedron() -> Mesh {
        let p = vec![
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let f: Vec<[u64; 3]> = vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        Mesh::new(p, f).unwrap_or_else(|e| unreachable!("{e}"))
    }

    #[test]
    fn octahedron_is_closed_manifold() {
        let m = octahedron();
        let r = m.check();
        assert!(r.is_closed_manifold(), "{r:?}");
        assert_eq!(r.n_edges, 12);
        assert_eq!(r.euler, 2);
        assert_eq!(r.components, 1);
        assert!(m.twin.iter().all(|&t| t != NONE));
        assert_eq!(m.neighbours(4).len(), 4);
    }

    #[test]
    fn open_mesh_reports_boundary() {
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ];
        let m = Mesh::new(p, vec![[0, 1, 2], [1, 3, 2]]).unwrap_or_else(|e| unreachable!("{e}"));
        let r = m.check();
        assert_eq!(r.boundary_edges, 4);
        assert!(!r.is_closed_manifold());
    }

    #[test]
    fn bowtie_vertex_is_non_manifold() {
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [-1.0, -1.0, 0.0],
        ];
        let m = Mesh::new(p, vec![[0, 1, 2], [0, 3, 4]]).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(m.check().non_manifold_vertices, 1);
    }

    #[test]
    fn bad_inputs_are_refused() {
        assert_eq!(Mesh::new(vec![], vec![]).err(), Some(CoreError::EmptyMesh));
        let e = Mesh::new(vec![[0.0; 3]; 3], vec![[0, 1, 3]]).err();
        assert!(matches!(
            e,
            Some(CoreError::FaceIndexOutOfRange {
                face: 0,
                index: 3,
                ..
            })
        ));
        let e = Mesh::new(vec![[0.0, f64::NAN, 0.0]; 3], vec![[0, 1, 2]]).err();
        assert!(matches!(
            e,
            Some(CoreError::NonFiniteVertex { vertex: 0, .. })
        ));
    }
}
