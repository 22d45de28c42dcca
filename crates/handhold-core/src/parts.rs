//! Kernels of the Python passes after the sweep (`handhold.constrictions`,
//! `handhold.part_tubes`, `handhold.refine`): face adjacency and components, the genus,
//! plane sections of a face set, long-edge refinement, and the body split's graph, fold
//! measures and graph walks (average geodesic distance, connected pieces).
//!
//! Each kernel computes exactly what its numpy reference did (same orders, same
//! floating-point operations where a comparison depends on them), so the decisions the
//! Python code takes on the results do not change; the Python helpers are thin wrappers.
//! Faces come as flat `i64` triples straight from numpy (no copy); an index out of range
//! is refused with the face and the index named.

use crate::body_split::dijkstra;
use crate::error::{CoreError, Result};
use crate::geom::{cross, sub, V3};

/// The face's three vertex ids, checked against `n_vertices`.
#[inline]
pub(crate) fn face(faces: &[i64], f: usize, n_vertices: usize) -> Result<[usize; 3]> {
    let mut out = [0usize; 3];
    for k in 0..3 {
        let x = faces[3 * f + k];
        out[k] = usize::try_from(x).ok().filter(|&u| u < n_vertices).ok_or(
            CoreError::FaceIndexOutOfRange {
                face: f,
                index: x as u64,
                n_vertices,
            },
        )?;
    }
    Ok(out)
}

/// A face set's faces (checked against `n_vertices`), the vertices it uses (ascending,
/// as `np.unique`), and per mesh vertex its index among them (`usize::MAX` if unused).
pub(crate) type LocalIds = (Vec<[usize; 3]>, Vec<usize>, Vec<usize>);

/// [`LocalIds`] of `faces` (flat triples) on a mesh of `n_vertices` vertices.
pub(crate) fn local_ids(faces: &[i64], n_vertices: usize) -> Result<LocalIds> {
    let m = faces.len() / 3;
    let mut local = vec![usize::MAX; n_vertices];
    let mut fs = Vec::with_capacity(m);
    for f in 0..m {
        let t = face(faces, f, n_vertices)?;
        for &v in &t {
            local[v] = 0;
        }
        fs.push(t);
    }
    let mut verts = Vec::new();
    for (v, l) in local.iter_mut().enumerate() {
        if *l == 0 {
            *l = verts.len();
            verts.push(v);
        }
    }
    Ok((fs, verts, local))
}

/// Point `i` of a flat (n, 3) array.
#[inline]
pub(crate) fn v3(a: &[f64], i: usize) -> V3 {
    [a[3 * i], a[3 * i + 1], a[3 * i + 2]]
}

/// One more than the largest vertex id of `faces` (0 for none); refuses a negative id.
fn vertex_bound(faces: &[i64]) -> Result<usize> {
    let mut m = 0usize;
    for (i, &x) in faces.iter().enumerate() {
        let u = usize::try_from(x).map_err(|_| CoreError::FaceIndexOutOfRange {
            face: i / 3,
            index: x as u64,
            n_vertices: 0,
        })?;
        m = m.max(u + 1);
    }
    Ok(m)
}

/// Every corner's edge as (lower, higher) vertex and its position (face, corner), in
/// the order of numpy's stable argsort of `lower * n + higher`: a counting sort by the
/// lower vertex (positions stay in order), then each bucket (a vertex's few edges) by
/// the higher one.
fn sorted_edges(faces: &[i64]) -> Result<Vec<(usize, usize, usize)>> {
    let nv = vertex_bound(faces)?;
    let m = faces.len() / 3;
    let mut count = vec![0usize; nv + 1];
    for f in 0..m {
        for k in 0..3 {
            let (a, b) = (faces[3 * f + k], faces[3 * f + (k + 1) % 3]);
            count[a.min(b) as usize + 1] += 1;
        }
    }
    for i in 0..nv {
        count[i + 1] += count[i];
    }
    let mut e = vec![(0usize, 0usize, 0usize); 3 * m];
    let mut at = count.clone();
    for f in 0..m {
        for k in 0..3 {
            let (a, b) = (faces[3 * f + k], faces[3 * f + (k + 1) % 3]);
            let lo = a.min(b) as usize;
            e[at[lo]] = (lo, a.max(b) as usize, f);
            at[lo] += 1;
        }
    }
    for w in count.windows(2) {
        // Positions are unique and already increasing: sorting by (higher, position)
        // keeps numpy's stable order.
        e[w[0]..w[1]].sort_unstable();
    }
    Ok(e)
}

/// Pairs `(a, b)` of faces sharing an edge, as `constrictions._face_pairs`: the edges
/// sorted by their (lower, higher) vertex ids, ties by position (face, then corner); each
/// run of equal edges gives its consecutive pairs.
pub fn face_pairs(faces: &[i64]) -> Result<(Vec<usize>, Vec<usize>)> {
    Ok(pairs_of(&sorted_edges(faces)?))
}

/// [`face_pairs`] from the [`sorted_edges`].
fn pairs_of(e: &[(usize, usize, usize)]) -> (Vec<usize>, Vec<usize>) {
    let (mut pa, mut pb) = (
        Vec::with_capacity(e.len() / 2),
        Vec::with_capacity(e.len() / 2),
    );
    for w in e.windows(2) {
        if w[0].0 == w[1].0 && w[0].1 == w[1].1 {
            pa.push(w[0].2);
            pb.push(w[1].2);
        }
    }
    (pa, pb)
}

/// Unit normal of every face (zero for a degenerate one), as `part_tubes._face_normals`:
/// the cross product of the edges from the first corner, divided by its length, with
/// numpy's operations in numpy's order (the same bits).
pub fn face_normals(vertices: &[f64], faces: &[i64]) -> Result<Vec<f64>> {
    let nv = vertices.len() / 3;
    let m = faces.len() / 3;
    let mut out = Vec::with_capacity(3 * m);
    for f in 0..m {
        let [a, b, c] = face(faces, f, nv)?.map(|i| v3(vertices, i));
        let n = cross(sub(b, a), sub(c, a));
        let l = norm3(n);
        if l > 0.0 {
            out.extend([n[0] / l, n[1] / l, n[2] / l]);
        } else {
            out.extend([0.0; 3]);
        }
    }
    Ok(out)
}

/// What the body split (`constrictions._split_once`) needs of one face set before its
/// AGD: the local vertex ids, the edge graph, and the concavity of every pair of faces
/// across an edge.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SplitGeometry {
    /// The face set's vertices (global ids), ascending: `np.unique(faces)`.
    pub verts: Vec<usize>,
    /// The faces in local ids, flat (m, 3).
    pub local_faces: Vec<usize>,
    /// The edge graph in CSR as `constrictions._graph` builds it with scipy: each row's
    /// columns ascending, an edge's weight its length (at least 1e-300) once per corner
    /// that runs along it either way (twice on a shared edge, once on the set's rim).
    pub indptr: Vec<usize>,
    pub indices: Vec<usize>,
    pub weights: Vec<f64>,
    /// Pairs of faces across an edge ([`face_pairs`] of the local faces).
    pub pa: Vec<usize>,
    pub pb: Vec<usize>,
    /// Per pair `1 - cos` of the angle between the unit normals where the pair is
    /// concave (the centre of `pb` above the plane of `pa`), else 0.
    pub concave: Vec<f64>,
    /// Per concave pair the length of the shared edge, else 0 (times the dihedral angle
    /// `arccos(1 - concave)`, the pair's turning; numpy's `arccos` is left to Python,
    /// whose last bits differ from `f64::acos`).
    pub edge_len: Vec<f64>,
}

/// [`SplitGeometry`] of a face set (global vertex ids into `vertices`), with numpy's
/// operations in numpy's order (`np.cross`, `np.linalg.norm`, `mean`, and `einsum`'s
/// sum of three products: the first and third, then the second), so every number is
/// the same bits as the numpy reference's.
pub fn split_geometry(vertices: &[f64], faces: &[i64]) -> Result<SplitGeometry> {
    let m = faces.len() / 3;
    let (fs, verts, local) = local_ids(faces, vertices.len() / 3)?;
    let n = verts.len();
    let lf: Vec<usize> = fs.iter().flat_map(|t| t.map(|v| local[v])).collect();
    // The corners' edges both ways, bucketed by row; each row sorted by column and
    // equal columns summed (all copies of one edge have the same length).
    let mut count = vec![0usize; n + 1];
    for f in 0..m {
        for k in 0..3 {
            count[lf[3 * f + k] + 1] += 1;
            count[lf[3 * f + (k + 1) % 3] + 1] += 1;
        }
    }
    for i in 0..n {
        count[i + 1] += count[i];
    }
    let mut entries = vec![(0usize, 0.0f64); count[n]];
    let mut at = count.clone();
    for f in 0..m {
        for k in 0..3 {
            let (a, b) = (lf[3 * f + k], lf[3 * f + (k + 1) % 3]);
            let d = sub(v3(vertices, verts[a]), v3(vertices, verts[b]));
            let w = norm3(d).max(1e-300);
            entries[at[a]] = (b, w);
            at[a] += 1;
            entries[at[b]] = (a, w);
            at[b] += 1;
        }
    }
    let (mut indptr, mut indices, mut weights) = (
        Vec::with_capacity(n + 1),
        Vec::with_capacity(count[n] / 2),
        Vec::with_capacity(count[n] / 2),
    );
    indptr.push(0);
    for r in 0..n {
        let row = &mut entries[count[r]..count[r + 1]];
        row.sort_by_key(|e| e.0);
        let mut i = 0;
        while i < row.len() {
            let (c, mut w) = row[i];
            let mut j = i + 1;
            while j < row.len() && row[j].0 == c {
                w += row[j].1;
                j += 1;
            }
            indices.push(c);
            weights.push(w);
            i = j;
        }
        indptr.push(indices.len());
    }
    let lf64: Vec<i64> = lf.iter().map(|&x| x as i64).collect();
    let (pa, pb) = face_pairs(&lf64)?;
    // Unit normals (divided by at least 1e-300) and centres of the faces.
    let (mut nrm, mut ctr) = (Vec::with_capacity(m), Vec::with_capacity(m));
    for t in &fs {
        let [a, b, c] = t.map(|i| v3(vertices, i));
        let x = cross(sub(b, a), sub(c, a));
        let l = norm3(x).max(1e-300);
        nrm.push([x[0] / l, x[1] / l, x[2] / l]);
        ctr.push([0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0));
    }
    let dot = |p: V3, q: V3| (p[0] * q[0] + p[2] * q[2]) + p[1] * q[1];
    let (mut concave, mut edge_len) = (Vec::with_capacity(pa.len()), Vec::with_capacity(pa.len()));
    for (&fa, &fb) in pa.iter().zip(&pb) {
        let bend = 1.0 - dot(nrm[fa], nrm[fb]);
        if dot(sub(ctr[fb], ctr[fa]), nrm[fa]) > 0.0 {
            // The shared edge: the corners of `fa` that are corners of `fb`, in order.
            let ta = &lf[3 * fa..3 * fa + 3];
            let tb = &lf[3 * fb..3 * fb + 3];
            let mut ends = ta
                .iter()
                .filter(|v| tb.contains(v))
                .map(|&v| v3(vertices, verts[v]));
            let len = match (ends.next(), ends.next()) {
                (Some(p), Some(q)) => norm3(sub(q, p)),
                _ => 0.0,
            };
            concave.push(bend);
            edge_len.push(len);
        } else {
            concave.push(0.0);
            edge_len.push(0.0);
        }
    }
    Ok(SplitGeometry {
        verts,
        local_faces: lf,
        indptr,
        indices,
        weights,
        pa,
        pb,
        concave,
        edge_len,
    })
}

fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Connected components (through shared edges) of a face set: per face its component,
/// numbered in order of each component's first face (as scipy's `connected_components`),
/// and the number of components.
pub fn face_components(faces: &[i64]) -> Result<(Vec<usize>, usize)> {
    let (pa, pb) = face_pairs(faces)?;
    Ok(components_of(faces.len() / 3, &pa, &pb))
}

/// Components of `m` nodes joined by the pairs `(pa[i], pb[i])`, numbered in order of
/// each one's lowest node ([`face_components`] of `m` faces from their [`face_pairs`]).
fn components_of(m: usize, pa: &[usize], pb: &[usize]) -> (Vec<usize>, usize) {
    let mut parent: Vec<usize> = (0..m).collect();
    for (&a, &b) in pa.iter().zip(pb) {
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    let mut label = vec![usize::MAX; m];
    let mut n = 0;
    for f in 0..m {
        let r = find(&mut parent, f);
        if label[r] == usize::MAX {
            label[r] = n;
            n += 1;
        }
        label[f] = label[r];
    }
    (label, n)
}

/// The length of the longest edge of `faces` (0 for none), as numpy's
/// `np.linalg.norm(v[f] - v[np.roll(f, -1, axis=1)], axis=2).max()`: the root of the
/// largest squared length, each summed in numpy's order (the root is monotone).
pub fn longest_edge(vertices: &[f64], faces: &[i64]) -> Result<f64> {
    let nv = vertices.len() / 3;
    let mut most = 0.0f64;
    for f in 0..faces.len() / 3 {
        let t = face(faces, f, nv)?;
        for k in 0..3 {
            let d = sub(v3(vertices, t[k]), v3(vertices, t[(k + 1) % 3]));
            most = most.max(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        }
    }
    Ok(most.sqrt())
}

/// trimesh's `merge_vertices` (as `mesh.load_mesh` calls it: no UVs or normals), without
/// its sort: the vertices used by a face, keyed by their coordinates times `10^digits`
/// rounded half to even (numpy's `round`) as integers, grouped by key in the order of
/// each key's first vertex. Returns the first vertex of every group (ascending: the
/// vertices kept) and the faces renumbered to the groups, flat.
pub fn merge_vertices(
    vertices: &[f64],
    faces: &[i64],
    digits: i32,
) -> Result<(Vec<usize>, Vec<i64>)> {
    let nv = vertices.len() / 3;
    let m = faces.len() / 3;
    let mut referenced = vec![false; nv];
    for f in 0..m {
        for v in face(faces, f, nv)? {
            referenced[v] = true;
        }
    }
    let scale = 10f64.powi(digits);
    let mut group: std::collections::HashMap<[i64; 3], usize> =
        std::collections::HashMap::with_capacity(nv);
    let mut inverse = vec![0i64; nv];
    let mut keep = Vec::with_capacity(nv);
    for v in (0..nv).filter(|&v| referenced[v]) {
        let key = [0, 1, 2].map(|k| (vertices[3 * v + k] * scale).round_ties_even() as i64);
        let next = keep.len();
        let g = *group.entry(key).or_insert(next);
        if g == next {
            keep.push(v);
        }
        inverse[v] = g as i64;
    }
    let new_faces = faces.iter().map(|&x| inverse[x as usize]).collect();
    Ok((keep, new_faces))
}

/// Per vertex its connected component through the faces' edges, numbered in order of
/// each component's lowest vertex (as scipy's `connected_components` numbers them, a
/// vertex of no face a component of its own), and the number of components.
pub fn vertex_components(faces: &[i64], n_vertices: usize) -> Result<(Vec<usize>, usize)> {
    let m = faces.len() / 3;
    let (mut pa, mut pb) = (Vec::with_capacity(2 * m), Vec::with_capacity(2 * m));
    for f in 0..m {
        let t = face(faces, f, n_vertices)?;
        pa.extend([t[0], t[1]]);
        pb.extend([t[1], t[2]]);
    }
    Ok(components_of(n_vertices, &pa, &pb))
}

/// Total genus of a closed mesh (sum over its connected parts), as
/// `part_tubes.genus`: `max(0, (2 c - chi) // 2)` with chi over the used vertices.
pub fn genus(faces: &[i64], n_vertices: usize) -> Result<i64> {
    let m = faces.len() / 3;
    let mut used = vec![false; n_vertices];
    for f in 0..m {
        for v in face(faces, f, n_vertices)? {
            used[v] = true;
        }
    }
    let e = sorted_edges(faces)?;
    let n_edges = 1 + e
        .windows(2)
        .filter(|w| (w[0].0, w[0].1) != (w[1].0, w[1].1))
        .count();
    let (pa, pb) = pairs_of(&e);
    let (_, c) = components_of(m, &pa, &pb);
    let n_used = used.iter().filter(|&&u| u).count() as i64;
    let chi = n_used - if e.is_empty() { 0 } else { n_edges as i64 } + m as i64;
    Ok(((2 * c as i64 - chi).div_euclid(2)).max(0))
}

/// A CSR graph (`indptr`, `indices`, `weights`) checked: one more pointer than nodes,
/// non-decreasing, every neighbour a node.
pub(crate) fn csr(
    indptr: &[i64],
    indices: &[i64],
    weights: &[f64],
) -> Result<(Vec<usize>, Vec<usize>)> {
    let bad = |value: f64| CoreError::BadParameter {
        name: "graph",
        value,
        expected: "a CSR graph: non-decreasing indptr of n + 1 entries, indices of nodes",
    };
    let n = indptr.len().checked_sub(1).ok_or(bad(0.0))?;
    let ip: Vec<usize> = indptr
        .iter()
        .map(|&x| usize::try_from(x).map_err(|_| bad(x as f64)))
        .collect::<Result<_>>()?;
    if ip.windows(2).any(|w| w[0] > w[1])
        || ip[n] != indices.len()
        || weights.len() != indices.len()
    {
        return Err(bad(ip[n] as f64));
    }
    let ix: Vec<usize> = indices
        .iter()
        .map(|&x| {
            usize::try_from(x)
                .ok()
                .filter(|&u| u < n)
                .ok_or(bad(x as f64))
        })
        .collect::<Result<_>>()?;
    Ok((ip, ix))
}

/// `constrictions._agd`: the mean geodesic distance (along the graph's edges) to
/// `n_sources` farthest-point samples, the first at node 0; unreachable nodes add 0.
pub fn agd(indptr: &[i64], indices: &[i64], weights: &[f64], n_sources: usize) -> Result<Vec<f64>> {
    let (ip, ix) = csr(indptr, indices, weights)?;
    let n = ip.len() - 1;
    if n == 0 {
        return Ok(Vec::new());
    }
    let mut d = dijkstra(&ip, &ix, weights, &[0]);
    let mut acc = vec![0.0; n];
    let mut nearest = d.clone();
    let mut n_src = 1;
    for _ in 0..n_sources {
        for (a, &x) in acc.iter_mut().zip(&d) {
            *a += if x.is_finite() { x } else { 0.0 };
        }
        // numpy's argmax: the first of the largest (unreachable ones count as -1).
        let mut nxt = 0;
        let mut best = f64::NEG_INFINITY;
        for (i, &x) in nearest.iter().enumerate() {
            let x = if x.is_finite() { x } else { -1.0 };
            if x > best {
                best = x;
                nxt = i;
            }
        }
        if n_src >= n_sources {
            break;
        }
        n_src += 1;
        d = dijkstra(&ip, &ix, weights, &[nxt]);
        for (m, &x) in nearest.iter_mut().zip(&d) {
            *m = m.min(x);
        }
    }
    Ok(acc.into_iter().map(|a| a / n_src as f64).collect())
}

/// `constrictions._component`: the nodes of `mask` reachable from `start` through
/// `mask` (none when `start` is not in it); the graph's rows are checked as they are
/// walked ([`crate::body_split::walk`]).
pub fn component(
    indptr: &[i64],
    indices: &[i64],
    mask: &[bool],
    start: usize,
) -> Result<Vec<bool>> {
    crate::body_split::walk(indptr, indices, mask, start)
}

/// numpy's pairwise summation of a contiguous `f64` array (`np.sum`), bit for bit.
pub fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        let mut r = 0.0;
        for &x in a {
            r += x;
        }
        r
    } else if n <= 128 {
        let mut r = [0.0; 8];
        r.copy_from_slice(&a[..8]);
        let mut i = 8;
        while i < n - n % 8 {
            for j in 0..8 {
                r[j] += a[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        while i < n {
            res += a[i];
            i += 1;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}

/// `np.linalg.norm` of a 3-vector: `sqrt((x² + y²) + z²)`.
#[inline]
pub(crate) fn norm3(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Eigenvalues of a symmetric 3 x 3 matrix, ascending, by cyclic Jacobi rotations
/// (accurate to rounding, like LAPACK's `eigvalsh`, also for nearly equal or tiny ones).
pub fn sym3_eigenvalues(mut a: [[f64; 3]; 3]) -> [f64; 3] {
    for _ in 0..50 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        let diag = a[0][0].abs() + a[1][1].abs() + a[2][2].abs();
        if off == 0.0 || off <= 1e-300 || off < f64::EPSILON * 1e-3 * diag {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            let r = 3 - p - q;
            let (app, aqq, apq) = (a[p][p], a[q][q], a[p][q]);
            a[p][p] = app - t * apq;
            a[q][q] = aqq + t * apq;
            a[p][q] = 0.0;
            a[q][p] = 0.0;
            let (arp, arq) = (a[r][p], a[r][q]);
            a[r][p] = c * arp - s * arq;
            a[p][r] = a[r][p];
            a[r][q] = s * arp + c * arq;
            a[q][r] = a[r][q];
        }
    }
    let mut e = [a[0][0], a[1][1], a[2][2]];
    e.sort_by(|x, y| x.total_cmp(y));
    e
}

/// `part_tubes.loop_aspect`: square root of the ratio of the two largest principal
/// moments of the points (infinite when the second is not positive).
pub fn loop_aspect(points: &[V3]) -> f64 {
    let n = points.len().max(1) as f64;
    let mut c = [0.0; 3];
    for p in points {
        for k in 0..3 {
            c[k] += p[k];
        }
    }
    let c = [c[0] / n, c[1] / n, c[2] / n];
    let mut m = [[0.0; 3]; 3];
    for p in points {
        let d = sub(*p, c);
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += d[i] * d[j];
            }
        }
    }
    for row in &mut m {
        for x in row.iter_mut() {
            *x /= n;
        }
    }
    let ev = sym3_eigenvalues(m);
    if ev[1] > 0.0 {
        (ev[2] / ev[1]).sqrt()
    } else {
        f64::INFINITY
    }
}

/// A closed loop of a plane section (`part_tubes.PlaneLoop`).
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneLoop {
    /// The crossing points on the edges, in order round the loop.
    pub points: Vec<V3>,
    /// The face crossed between point `k` and point `k + 1`.
    pub faces: Vec<usize>,
    /// Length-weighted mean of the segments' midpoints.
    pub centre: V3,
    /// Length-weighted mean distance of the midpoints from the centre.
    pub radius: f64,
    pub perimeter: f64,
    pub aspect: f64,
    /// Length-weighted mean cosine between the faces' normals and the outward radial.
    pub convexity: f64,
}

fn make_loop(points: Vec<V3>, faces: Vec<usize>, normals: &[V3]) -> PlaneLoop {
    let k = points.len();
    let mut mid = Vec::with_capacity(k);
    let mut length = Vec::with_capacity(k);
    for i in 0..k {
        let (p, q) = (points[i], points[(i + 1) % k]);
        mid.push([
            0.5 * (p[0] + q[0]),
            0.5 * (p[1] + q[1]),
            0.5 * (p[2] + q[2]),
        ]);
        length.push(norm3(sub(q, p)));
    }
    let total = pairwise_sum(&length);
    let w: Vec<f64> = if total > 0.0 {
        length.iter().map(|l| l / total).collect()
    } else {
        vec![1.0 / k as f64; k]
    };
    let mut centre = [0.0; 3];
    for (wi, m) in w.iter().zip(&mid) {
        for c in 0..3 {
            centre[c] += wi * m[c];
        }
    }
    let mut wd = Vec::with_capacity(k);
    let mut wc = Vec::with_capacity(k);
    for i in 0..k {
        let rel = sub(mid[i], centre);
        let d = norm3(rel);
        let radial = if d > 0.0 {
            [rel[0] / d, rel[1] / d, rel[2] / d]
        } else {
            [0.0; 3]
        };
        let n = normals[i];
        wd.push(w[i] * d);
        wc.push(w[i] * (n[0] * radial[0] + n[1] * radial[1] + n[2] * radial[2]));
    }
    PlaneLoop {
        aspect: loop_aspect(&points),
        points,
        faces,
        centre,
        radius: pairwise_sum(&wd),
        perimeter: total,
        convexity: pairwise_sum(&wc),
    }
}

/// The closed loops where the plane `d = 0` (`d`: every vertex's signed distance to it)
/// cuts the faces `face_ids`, as `part_tubes._plane_loops`: `Some(loops)` (loops of at
/// least three points, in order of their first face), or `None` when a crossing does not
/// close (the plane leaves the face set through its border). `normals`: unit normal per
/// mesh face. A vertex within 1e-12 of the plane counts as 1e-12 above it.
pub fn plane_loops(
    vertices: &[f64],
    faces: &[i64],
    face_ids: &[usize],
    d: &[f64],
    normals: &[f64],
) -> Result<Option<Vec<PlaneLoop>>> {
    let nv = vertices.len() / 3;
    let m = faces.len() / 3;
    if d.len() != nv || normals.len() != 3 * m {
        return Err(CoreError::BadParameter {
            name: "plane_loops",
            value: d.len() as f64,
            expected: "one distance per vertex and one normal per face",
        });
    }
    let dd = |v: usize| {
        let x = d[v];
        if x.abs() < 1e-12 {
            1e-12
        } else {
            x
        }
    };
    // Per crossing face: its id and its two cut edges (lower, higher vertex), sorted.
    let mut segs: Vec<(usize, [(usize, usize); 2])> = Vec::new();
    for &fid in face_ids {
        if fid >= m {
            return Err(CoreError::BadParameter {
                name: "plane_loops face id",
                value: fid as f64,
                expected: "a face of the mesh",
            });
        }
        let t = face(faces, fid, nv)?;
        let s = [dd(t[0]) > 0.0, dd(t[1]) > 0.0, dd(t[2]) > 0.0];
        if s[0] == s[1] && s[1] == s[2] {
            continue;
        }
        let mut cut = [(0, 0); 2];
        let mut n = 0;
        for k in 0..3 {
            if s[k] != s[(k + 1) % 3] {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                cut[n] = (a.min(b), a.max(b));
                n += 1;
            }
        }
        if cut[1] < cut[0] {
            cut.swap(0, 1);
        }
        segs.push((fid, cut));
    }
    if segs.is_empty() {
        return Ok(Some(Vec::new()));
    }
    let mut keys: Vec<(usize, usize)> = segs.iter().flat_map(|s| s.1).collect();
    keys.sort_unstable();
    keys.dedup();
    let inv: Vec<[usize; 2]> = segs
        .iter()
        .map(|s| {
            let at = |e| keys.binary_search(&e).unwrap_or(0);
            [at(s.1[0]), at(s.1[1])]
        })
        .collect();
    // Per node (edge) its segments, in order of position; every node must have two.
    let mut pair: Vec<[usize; 2]> = vec![[usize::MAX; 2]; keys.len()];
    let mut degree = vec![0usize; keys.len()];
    for (si, nodes) in inv.iter().enumerate() {
        for &nd in nodes {
            if degree[nd] < 2 {
                pair[nd][degree[nd]] = si;
            }
            degree[nd] += 1;
        }
    }
    if degree.iter().any(|&g| g != 2) {
        return Ok(None);
    }
    let pts: Vec<V3> = keys
        .iter()
        .map(|&(ea, eb)| {
            let (da, db) = (dd(ea), dd(eb));
            let t = da / (da - db);
            let (a, b) = (v3(vertices, ea), v3(vertices, eb));
            [
                a[0] + t * (b[0] - a[0]),
                a[1] + t * (b[1] - a[1]),
                a[2] + t * (b[2] - a[2]),
            ]
        })
        .collect();
    // The cycles, as `part_tubes._cycles`.
    let mut seen = vec![false; segs.len()];
    let mut loops = Vec::new();
    for s0 in 0..segs.len() {
        if seen[s0] {
            continue;
        }
        let start = inv[s0][0];
        let (mut nodes, mut seq) = (vec![start], Vec::new());
        let (mut node, mut seg) = (start, s0);
        while !seen[seg] {
            seen[seg] = true;
            seq.push(seg);
            let [e0, e1] = inv[seg];
            node = if e0 == node { e1 } else { e0 };
            if node == start {
                break;
            }
            nodes.push(node);
            let [a, b] = pair[node];
            seg = if a == seg { b } else { a };
        }
        if seq.len() >= 3 {
            let fids: Vec<usize> = seq.iter().map(|&s| segs[s].0).collect();
            let nrm: Vec<V3> = fids.iter().map(|&f| v3(normals, f)).collect();
            let p: Vec<V3> = nodes.iter().map(|&nd| pts[nd]).collect();
            loops.push(make_loop(p, fids, &nrm));
        }
    }
    Ok(Some(loops))
}

/// `numpy.linspace(0, 1, num)`, bit for bit.
fn linspace01(num: usize) -> Vec<f64> {
    if num == 1 {
        return vec![0.0];
    }
    let step = 1.0 / (num - 1) as f64;
    let mut y: Vec<f64> = (0..num).map(|i| i as f64 * step + 0.0).collect();
    y[num - 1] = 1.0;
    y
}

/// Triangulate between polylines `p` (the longest edge, a to b) and `q` (a to c to b),
/// zigzagging by arc parameter (`refine._strip`).
fn strip(p: &[usize], q: &[usize], tp: &[f64], tq: &[f64], out: &mut Vec<[i64; 3]>) {
    let (k, m) = (p.len() - 1, q.len() - 1);
    let t = |a: usize, b: usize, c: usize| [a as i64, b as i64, c as i64];
    out.push(t(p[0], p[1], q[1]));
    let (mut i, mut j) = (1, 1);
    while i + 1 < k || j + 1 < m {
        if j + 1 >= m || (i + 1 < k && tp[i + 1] <= tq[j + 1]) {
            out.push(t(p[i], p[i + 1], q[j]));
            i += 1;
        } else {
            out.push(t(p[i], q[j + 1], q[j]));
            j += 1;
        }
    }
    out.push(t(p[k - 1], p[k], q[m - 1]));
}

/// The refined mesh of [`split_long_edges`]: vertices, faces, each face's original
/// face, and whether refinement finished below the face budget.
pub type Refined = (Vec<V3>, Vec<[i64; 3]>, Vec<usize>, bool);

/// `refine.split_long_edges`: bisect every edge longer than `max_edge` into equal
/// pieces and triangulate each face between its longest edge and the other two, round
/// after round (at most `max_rounds`), stopping before the mesh would have more than
/// `max_faces` faces. The same vertices, faces and order as the numpy reference.
pub fn split_long_edges(
    vertices: &[V3],
    faces: &[i64],
    max_edge: f64,
    max_faces: usize,
    max_rounds: usize,
) -> Result<Refined> {
    if !(max_edge.is_finite() && max_edge > 0.0) {
        return Err(CoreError::BadParameter {
            name: "max_edge",
            value: max_edge,
            expected: "a positive length",
        });
    }
    let mut v: Vec<V3> = vertices.to_vec();
    let mut f: Vec<[i64; 3]> = Vec::with_capacity(faces.len() / 3);
    for fi in 0..faces.len() / 3 {
        let t = face(faces, fi, v.len())?;
        f.push([t[0] as i64, t[1] as i64, t[2] as i64]);
    }
    let mut parent: Vec<usize> = (0..f.len()).collect();
    for _ in 0..max_rounds {
        // Edges sorted by (lower, higher) vertex: numpy's unique of lo * n + hi, and
        // each corner's edge; by a counting sort on the lower vertex, then each
        // vertex's few corners sorted by the higher one.
        let mut count = vec![0usize; v.len() + 1];
        for t in &f {
            for k in 0..3 {
                count[t[k].min(t[(k + 1) % 3]) as usize + 1] += 1;
            }
        }
        for i in 0..v.len() {
            count[i + 1] += count[i];
        }
        let mut at = count.clone();
        let mut slot = vec![(0i64, 0usize); 3 * f.len()];
        for (fi, t) in f.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let lo = a.min(b) as usize;
                slot[at[lo]] = (a.max(b), 3 * fi + k);
                at[lo] += 1;
            }
        }
        let mut edges: Vec<(i64, i64)> = Vec::with_capacity(3 * f.len() / 2 + 1);
        let mut eid = vec![0usize; 3 * f.len()];
        for (lo, w) in count.windows(2).enumerate() {
            let bucket = &mut slot[w[0]..w[1]];
            bucket.sort_unstable();
            for run in bucket.chunk_by(|x, y| x.0 == y.0) {
                for &(_, corner) in run {
                    eid[corner] = edges.len();
                }
                edges.push((lo as i64, run[0].0));
            }
        }
        let pieces: Vec<usize> = edges
            .iter()
            .map(|&(a, b)| {
                let n = (norm3(sub(v[b as usize], v[a as usize])) / max_edge).ceil();
                (n as usize).max(1)
            })
            .collect();
        if pieces.iter().all(|&p| p <= 1) {
            return Ok((v, f, parent, true));
        }
        let mut start = Vec::with_capacity(edges.len());
        let mut next = v.len();
        for &p in &pieces {
            start.push(next);
            next += p - 1;
        }
        let mut new_v = v.clone();
        new_v.reserve(next - v.len());
        for (&(a, b), &n) in edges.iter().zip(&pieces) {
            let (pa, pb) = (v[a as usize], v[b as usize]);
            for i in 1..n {
                let t = i as f64 / n as f64;
                new_v.push([
                    pa[0] + t * (pb[0] - pa[0]),
                    pa[1] + t * (pb[1] - pa[1]),
                    pa[2] + t * (pb[2] - pa[2]),
                ]);
            }
        }
        let edge_points = |e: usize, u: i64| -> Vec<usize> {
            let inner: Vec<usize> = (start[e]..start[e] + pieces[e] - 1).collect();
            if u == edges[e].0 {
                inner
            } else {
                inner.into_iter().rev().collect()
            }
        };
        let split = |fi: usize| (0..3).any(|k| pieces[eid[3 * fi + k]] > 1);
        let mut out_f: Vec<[i64; 3]> = Vec::with_capacity(f.len() * 2);
        let mut out_p: Vec<usize> = Vec::with_capacity(f.len() * 2);
        for (fi, t) in f.iter().enumerate() {
            if !split(fi) {
                out_f.push(*t);
                out_p.push(parent[fi]);
            }
        }
        for (fi, t) in f.iter().enumerate() {
            if !split(fi) {
                continue;
            }
            let pe = [0, 1, 2].map(|k| pieces[eid[3 * fi + k]]);
            let k = (0..3).fold(0, |best, j| if pe[j] > pe[best] { j } else { best });
            let [a, b, c] = [0, 1, 2].map(|d| t[(k + d) % 3]);
            let [e_ab, e_bc, e_ca] = [0, 1, 2].map(|d| eid[3 * fi + (k + d) % 3]);
            let mut p = vec![a as usize];
            p.extend(edge_points(e_ab, a));
            p.push(b as usize);
            let mut q = vec![a as usize];
            q.extend(edge_points(e_ca, c).into_iter().rev());
            q.push(c as usize);
            q.extend(edge_points(e_bc, b).into_iter().rev());
            q.push(b as usize);
            let tp = linspace01(p.len());
            let lq: Vec<f64> = q
                .windows(2)
                .map(|w| norm3(sub(new_v[w[1]], new_v[w[0]])))
                .collect();
            let sum = pairwise_sum(&lq);
            let mut tq = Vec::with_capacity(q.len());
            tq.push(0.0 / sum);
            let mut acc = 0.0;
            for l in &lq {
                acc += l;
                tq.push(acc / sum);
            }
            let before = out_f.len();
            strip(&p, &q, &tp, &tq, &mut out_f);
            out_p.extend(std::iter::repeat_n(parent[fi], out_f.len() - before));
        }
        if out_f.len() > max_faces {
            return Ok((v, f, parent, false));
        }
        v = new_v;
        f = out_f;
        parent = out_p;
    }
    Ok((v, f, parent, false))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles sharing the edge 1-2, and a lone one.
    #[test]
    fn pairs_components_and_genus_of_small_sets() {
        let f = [0, 1, 2, 2, 1, 3, 4, 5, 6];
        let (a, b) = face_pairs(&f).unwrap();
        assert_eq!((a, b), (vec![0], vec![1]));
        let (lab, n) = face_components(&f).unwrap();
        assert_eq!((lab, n), (vec![0, 0, 1], 2));
        // A tetrahedron is a sphere: genus 0.
        let tet = [0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2];
        assert_eq!(genus(&tet, 4).unwrap(), 0);
        assert!(matches!(
            genus(&tet, 3),
            Err(CoreError::FaceIndexOutOfRange { index: 3, .. })
        ));
    }

    /// A path 0 - 1 - 2 with weights 1 and 2, and a lone node 3.
    #[test]
    fn agd_and_component_of_a_path() {
        let (ip, ix, w) = ([0, 1, 3, 4, 4], [1, 0, 2, 1], [1.0, 1.0, 2.0, 2.0]);
        // Sources 0 then 2 (the farthest): distances (0, 1, 3, -) and (3, 2, 0, -).
        let f = agd(&ip, &ix, &w, 2).unwrap();
        assert_eq!(f, vec![1.5, 1.5, 1.5, 0.0]);
        let c = component(&ip, &ix, &[true, true, false, true], 0).unwrap();
        assert_eq!(c, vec![true, true, false, false]);
        assert!(component(&ip, &ix, &[true; 3], 0).is_err());
    }

    #[test]
    fn pairwise_sum_matches_the_blocked_order() {
        let a: Vec<f64> = (0..300).map(|i| 1.0 / (i as f64 + 1.0)).collect();
        let seq: f64 = a.iter().sum();
        assert!((pairwise_sum(&a) - seq).abs() < 1e-12);
        assert_eq!(pairwise_sum(&a[..5]), a[..5].iter().fold(0.0, |s, x| s + x));
    }

    #[test]
    fn eigenvalues_of_known_matrices() {
        let e = sym3_eigenvalues([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]]);
        for (got, want) in e.iter().zip([1.0, 3.0, 5.0]) {
            assert!((got - want).abs() < 1e-14, "{e:?}");
        }
        let e = sym3_eigenvalues([[1.0, 0.0, 0.0], [0.0, 1e-20, 0.0], [0.0, 0.0, 3.0]]);
        assert_eq!(e, [1e-20, 1.0, 3.0]);
    }

    /// A unit square cut through its middle by the plane x = 0.5: an open crossing
    /// (no loop), and a closed ring of a cube cut across.
    #[test]
    fn plane_loops_of_a_cube() {
        let v: Vec<V3> = (0..8)
            .map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64])
            .collect();
        let f: Vec<i64> = vec![
            0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4,
            6, 1, 3, 5, 3, 7, 5,
        ];
        let normals: Vec<f64> = (0..12).flat_map(|_| [0.0, 0.0, 1.0]).collect();
        let d: Vec<f64> = v.iter().map(|p| p[0] - 0.5).collect();
        let v: Vec<f64> = v.iter().flatten().copied().collect();
        let all: Vec<usize> = (0..12).collect();
        let loops = plane_loops(&v, &f, &all, &d, &normals).unwrap().unwrap();
        assert_eq!(loops.len(), 1);
        let lp = &loops[0];
        assert_eq!(lp.points.len(), 8);
        assert!((lp.perimeter - 4.0).abs() < 1e-12);
        assert!((lp.centre[1] - 0.5).abs() < 1e-12 && (lp.centre[2] - 0.5).abs() < 1e-12);
        assert!((lp.aspect - 1.0).abs() < 1e-12);
        // Only the bottom face's triangles: the crossing leaves the set.
        assert_eq!(plane_loops(&v, &f, &[0, 1], &d, &normals).unwrap(), None);
    }

    #[test]
    fn long_edges_split_as_the_docstring_says() {
        let v = [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let (v2, f2, parent, done) = split_long_edges(&v, &[0, 1, 2], 1.5, 1000, 60).unwrap();
        assert_eq!((v2.len(), f2.len(), done), (8, 7, true));
        assert!(parent.iter().all(|&p| p == 0));
        assert!(matches!(
            split_long_edges(&v, &[0, 1, 2], 0.0, 10, 60),
            Err(CoreError::BadParameter {
                name: "max_edge",
                ..
            })
        ));
    }
}
