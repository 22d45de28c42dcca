//! Kernels of the body split's loops (`handhold.constrictions`): the walks and masks that
//! `_split_once`, `_part_at` and `_cut_at_join` repeat for every candidate part, and a
//! tube's girth profile (`limb_profile`).
//!
//! As in [`crate::parts`], each kernel computes exactly what its numpy/scipy reference
//! did (the same sums in the same order), so every decision the Python code takes on the
//! results is unchanged; the references are kept in `tests/unit/test_part_kernels.py`.

use crate::error::{CoreError, Result};
use crate::geom::{cross, sub, V3};
use crate::parts::{csr, face, local_ids, norm3, v3};

/// Shortest path lengths from the nearest of `sources` (Dijkstra; `f64::INFINITY` where
/// unreachable), as scipy's `dijkstra(g, indices=sources, min_only=True)`. With positive
/// weights the distances are the unique fixed point `d[v] = min(d[u] + w(u, v))` (every
/// distance the least left-to-right floating-point sum along a path), so they are
/// scipy's numbers whatever the order of equal keys. Also the AGD's (`parts::agd`).
pub(crate) fn dijkstra(ip: &[usize], ix: &[usize], w: &[f64], sources: &[usize]) -> Vec<f64> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    #[derive(PartialEq)]
    struct Key(f64);
    impl Eq for Key {}
    impl PartialOrd for Key {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Key {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            self.0.total_cmp(&o.0)
        }
    }
    let mut dist = vec![f64::INFINITY; ip.len() - 1];
    let mut heap = BinaryHeap::new();
    for &s in sources {
        dist[s] = 0.0;
        heap.push(Reverse((Key(0.0), s)));
    }
    while let Some(Reverse((Key(d), u))) = heap.pop() {
        if d > dist[u] {
            continue;
        }
        for k in ip[u]..ip[u + 1] {
            let (v, nd) = (ix[k], d + w[k]);
            if nd < dist[v] {
                dist[v] = nd;
                heap.push(Reverse((Key(nd), v)));
            }
        }
    }
    dist
}

/// The nodes of `mask` reachable from `start` through `mask` over a CSR graph (none when
/// `start` is not in it), checking only the rows it walks (the body split asks this of
/// one graph hundreds of times): `parts::component`.
pub(crate) fn walk(
    indptr: &[i64],
    indices: &[i64],
    mask: &[bool],
    start: usize,
) -> Result<Vec<bool>> {
    let n = mask.len();
    let bad = |value: f64| CoreError::BadParameter {
        name: "graph",
        value,
        expected: "a CSR graph of one node per mask flag, and a start node",
    };
    if indptr.len() != n + 1 || start >= n {
        return Err(bad(start as f64));
    }
    let mut out = vec![false; n];
    if !mask[start] {
        return Ok(out);
    }
    out[start] = true;
    let mut stack = vec![start];
    while let Some(u) = stack.pop() {
        let (a, b) = (indptr[u], indptr[u + 1]);
        let row = usize::try_from(a)
            .ok()
            .zip(usize::try_from(b).ok())
            .and_then(|(a, b)| indices.get(a..b))
            .ok_or(bad(a as f64))?;
        for &v in row {
            let v = usize::try_from(v)
                .ok()
                .filter(|&v| v < n)
                .ok_or(bad(v as f64))?;
            if mask[v] && !out[v] {
                out[v] = true;
                stack.push(v);
            }
        }
    }
    Ok(out)
}

/// The edges of a face set (local vertex ids below `n`), each once as (lower, higher,
/// number of faces holding it), sorted; the vertices on its border (edges of one face
/// only), ascending, and the border loop of each (numbered in order of each loop's least
/// vertex, as scipy's `connected_components`): `constrictions.border_loops`.
struct Border {
    edges: Vec<(usize, usize, usize)>,
    on: Vec<usize>,
    loops: Vec<usize>,
}

fn border(lf: &[[usize; 3]], n: usize) -> Border {
    let mut e: Vec<(usize, usize)> = lf
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]))))
        .collect();
    e.sort_unstable();
    let mut edges: Vec<(usize, usize, usize)> = Vec::new();
    for &(a, b) in &e {
        match edges.last_mut() {
            Some(u) if u.0 == a && u.1 == b => u.2 += 1,
            _ => edges.push((a, b, 1)),
        }
    }
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let mut on_border = vec![false; n];
    for &(a, b, c) in &edges {
        if c == 1 {
            on_border[a] = true;
            on_border[b] = true;
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra != rb {
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    let on: Vec<usize> = (0..n).filter(|&v| on_border[v]).collect();
    let mut loop_of_root = vec![usize::MAX; n];
    let mut n_loops = 0;
    let mut loops = Vec::with_capacity(on.len());
    for &v in &on {
        let r = find(&mut parent, v);
        if loop_of_root[r] == usize::MAX {
            loop_of_root[r] = n_loops;
            n_loops += 1;
        }
        loops.push(loop_of_root[r]);
    }
    Border { edges, on, loops }
}

/// Checked local faces: triples of ids below `n`.
fn checked_faces(faces: &[i64], n: usize) -> Result<Vec<[usize; 3]>> {
    (0..faces.len() / 3).map(|f| face(faces, f, n)).collect()
}

/// The length of every border loop of a face set (`constrictions._border_loop_lengths`;
/// `faces` in ids of `points`, loops as [`border`] numbers them): each loop's border edges
/// summed in edge order, as `np.bincount`.
pub fn border_loop_lengths(faces: &[i64], points: &[f64]) -> Result<Vec<f64>> {
    let n = points.len() / 3;
    let lf = checked_faces(faces, n)?;
    let b = border(&lf, n);
    let n_loops = b.loops.iter().max().map_or(0, |&l| l + 1);
    let mut loop_of = vec![usize::MAX; n];
    for (&v, &l) in b.on.iter().zip(&b.loops) {
        loop_of[v] = l;
    }
    let mut out = vec![0.0; n_loops];
    for &(a, c, k) in &b.edges {
        if k == 1 {
            out[loop_of[a]] += norm3(sub(v3(points, a), v3(points, c)));
        }
    }
    Ok(out)
}

/// The faces of `local_faces` with all three vertices in `mask` (`mask[lf].all(axis=1)`).
pub fn faces_within(local_faces: &[i64], mask: &[bool]) -> Result<Vec<bool>> {
    Ok(checked_faces(local_faces, mask.len())?
        .iter()
        .map(|t| t.iter().all(|&v| mask[v]))
        .collect())
}

/// Where `_split_once` looks for the part of the branch of maximum `m`: the branch's
/// vertices (`label == m`), and the faces and face pairs (`pa`, `pb`) of its region, all
/// of whose vertices are in the branch or, with `below = Some((t_low, dies))`, in the
/// piece of `f >= t_low` that holds `m` at levels under `dies` (below where the branch
/// meets an older one).
pub struct BranchRegion {
    pub in_branch: Vec<bool>,
    pub faces: Vec<bool>,
    pub pairs: Vec<bool>,
}

#[allow(clippy::too_many_arguments)]
pub fn branch_region(
    indptr: &[i64],
    indices: &[i64],
    local_faces: &[i64],
    pa: &[usize],
    pb: &[usize],
    f: &[f64],
    label: &[i64],
    m: usize,
    below: Option<(f64, f64)>,
) -> Result<BranchRegion> {
    let n = f.len();
    if label.len() != n {
        return Err(CoreError::BadParameter {
            name: "label",
            value: label.len() as f64,
            expected: "one label per node",
        });
    }
    let in_branch: Vec<bool> = label.iter().map(|&l| l == m as i64).collect();
    let mut region = in_branch.clone();
    if let Some((t_low, dies)) = below {
        let high: Vec<bool> = f.iter().map(|&x| x >= t_low).collect();
        let piece = walk(indptr, indices, &high, m)?;
        for ((r, &p), &x) in region.iter_mut().zip(&piece).zip(f) {
            *r |= p && x < dies;
        }
    }
    let faces = faces_within(local_faces, &region)?;
    let mut pairs = Vec::with_capacity(pa.len());
    for (&a, &b) in pa.iter().zip(pb) {
        let ok = faces
            .get(a)
            .zip(faces.get(b))
            .ok_or(CoreError::BadParameter {
                name: "face pairs",
                value: a.max(b) as f64,
                expected: "face ids of local_faces",
            })?;
        pairs.push(*ok.0 && *ok.1);
    }
    Ok(BranchRegion {
        in_branch,
        faces,
        pairs,
    })
}

/// `constrictions._absorb_slivers`: every face still labelled -1 takes the label of a
/// labelled neighbour across an edge (`pa[i]` from `pb[i]`, both ways listed), growing
/// inwards round by round until none changes or `rounds` are done; within a round the
/// labels are read before any is written and the last pair listed wins (numpy's
/// `local[pa[give]] = local[pb[give]]`).
pub fn absorb_slivers(pa: &[usize], pb: &[usize], labels: &mut [i64], rounds: usize) -> Result<()> {
    if let Some(&x) = pa.iter().chain(pb).find(|&&x| x >= labels.len()) {
        return Err(CoreError::BadParameter {
            name: "face pairs",
            value: x as f64,
            expected: "face ids of the labels",
        });
    }
    let mut give = Vec::new();
    for _ in 0..rounds {
        give.clear();
        give.extend(
            pa.iter()
                .zip(pb)
                .filter(|&(&a, &b)| labels[a] < 0 && labels[b] >= 0)
                .map(|(&a, &b)| (a, labels[b])),
        );
        if give.is_empty() {
            break;
        }
        for &(a, l) in &give {
            labels[a] = l;
        }
    }
    Ok(())
}

/// Every face's mean of a per-node value (`values[lf].mean(axis=1)`: `(a + b + c) / 3`).
pub fn face_means(local_faces: &[i64], values: &[f64]) -> Result<Vec<f64>> {
    Ok(checked_faces(local_faces, values.len())?
        .iter()
        .map(|t| (values[t[0]] + values[t[1]] + values[t[2]]) / 3.0)
        .collect())
}

/// `constrictions._convexity` of the faces `sel` of a face set (global vertex ids into
/// `vertices`, areas `area`): the area-weighted mean cosine between each face's normal
/// and the direction from the faces' area-weighted centre to the face's centre, in
/// numpy's order (the centre's sums row by row, the weights' and the mean's pairwise);
/// 0 when the faces have no area.
pub fn convexity(vertices: &[f64], faces: &[i64], area: &[f64], sel: &[bool]) -> Result<f64> {
    use crate::parts::pairwise_sum;
    let nv = vertices.len() / 3;
    let m = faces.len() / 3;
    if area.len() != m || sel.len() != m {
        return Err(CoreError::BadParameter {
            name: "convexity",
            value: area.len().min(sel.len()) as f64,
            expected: "one area and one flag per face",
        });
    }
    let (mut ctr, mut nrm, mut w) = (Vec::new(), Vec::new(), Vec::new());
    for f in (0..m).filter(|&f| sel[f]) {
        let [a, b, c] = face(faces, f, nv)?.map(|i| v3(vertices, i));
        ctr.push([0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0));
        let (u, v) = (sub(b, a), sub(c, a));
        nrm.push([
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]);
        w.push(area[f]);
    }
    let total = pairwise_sum(&w);
    let mut acc = [0.0f64; 3];
    for (c, &x) in ctr.iter().zip(&w) {
        for k in 0..3 {
            acc[k] += c[k] * x;
        }
    }
    let mid = acc.map(|x| x / total);
    let dot = |p: V3, q: V3| (p[0] * q[0] + p[2] * q[2]) + p[1] * q[1];
    let weighted: Vec<f64> = ctr
        .iter()
        .zip(&nrm)
        .zip(&w)
        .map(|((&c, &n), &x)| {
            let d = sub(c, mid);
            let dn = norm3(d) * norm3(n);
            dot(n, d) / dn.max(1e-300) * x
        })
        .collect();
    Ok(if total > 0.0 {
        pairwise_sum(&weighted) / total
    } else {
        0.0
    })
}

/// Geodesic distances along a CSR graph's edges from the nearest of `sources`
/// (`_cut_at_join`'s ball round a tip; scipy's `dijkstra`, the same numbers).
pub fn distances(
    indptr: &[i64],
    indices: &[i64],
    weights: &[f64],
    sources: &[usize],
) -> Result<Vec<f64>> {
    let (ip, ix) = csr(indptr, indices, weights)?;
    let n = ip.len() - 1;
    if let Some(&s) = sources.iter().find(|&&s| s >= n) {
        return Err(CoreError::BadParameter {
            name: "sources",
            value: s as f64,
            expected: "node ids of the graph",
        });
    }
    Ok(dijkstra(&ip, &ix, weights, sources))
}

/// A candidate part of the body split (`_part_at`): its vertices, the ones on its cut
/// (with a neighbour outside it), and its faces (two or more vertices in it).
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    pub vertices: Vec<bool>,
    pub ring: Vec<bool>,
    pub faces: Vec<bool>,
}

/// The piece of `mask` that holds `start` (through the graph's edges), its ring and its
/// faces among `local_faces` (flat triples of node ids): `_part_at`'s component, its
/// `bincount` of outside neighbours and its two-vertex vote, in one pass.
pub fn piece_at(
    indptr: &[i64],
    indices: &[i64],
    local_faces: &[i64],
    mask: &[bool],
    start: usize,
) -> Result<Piece> {
    let piece = walk(indptr, indices, mask, start)?;
    let n = piece.len();
    let mut ring = vec![false; n];
    for (u, r) in ring.iter_mut().enumerate() {
        // `walk` has checked the rows of the piece's nodes.
        if piece[u] {
            let (a, b) = (indptr[u] as usize, indptr[u + 1] as usize);
            *r = indices[a..b].iter().any(|&v| !piece[v as usize]);
        }
    }
    let m = local_faces.len() / 3;
    let mut faces = Vec::with_capacity(m);
    for f in 0..m {
        let t = face(local_faces, f, n)?;
        faces.push(t.iter().filter(|&&v| piece[v]).count() >= 2);
    }
    Ok(Piece {
        vertices: piece,
        ring,
        faces,
    })
}

/// A tube's girth profile (`constrictions.limb_profile`): per face the mean of its
/// vertices' geodesic distances from the rim, the faces' areas, and the rim's vertices
/// (global ids, ascending).
#[derive(Debug, Clone, PartialEq)]
pub struct LimbProfile {
    pub distance: Vec<f64>,
    pub area: Vec<f64>,
    pub rim: Vec<usize>,
}

/// [`LimbProfile`] of a face set (global vertex ids into `vertices`) from `base`: the rim
/// is the border loop whose vertices are nearest `base` on average (the first such loop,
/// loops numbered by their least vertex), the distances are along the set's edges (each
/// once, at its length, at least 1e-300) from the nearest rim vertex, and faces cut off
/// from the rim take the largest finite distance (0 if none). None when the set has no
/// border. Every number is the numpy/scipy reference's.
pub fn limb_profile(vertices: &[f64], faces: &[i64], base: V3) -> Result<Option<LimbProfile>> {
    let (fs, verts, local) = local_ids(faces, vertices.len() / 3)?;
    let n = verts.len();
    let lf: Vec<[usize; 3]> = fs.iter().map(|t| t.map(|v| local[v])).collect();
    let Border {
        edges: uniq,
        on,
        loops,
    } = border(&lf, n);
    if on.is_empty() {
        return Ok(None);
    }
    let n_loops = loops.iter().max().map_or(0, |&l| l + 1);
    // The loops' mean distance from `base` (np.bincount: summed in vertex order).
    let (mut tot, mut cnt) = (vec![0.0f64; n_loops], vec![0usize; n_loops]);
    for (&v, &l) in on.iter().zip(&loops) {
        tot[l] += norm3(sub(v3(vertices, verts[v]), base));
        cnt[l] += 1;
    }
    let mut rim_loop = 0;
    let mut best = f64::INFINITY;
    for l in 0..n_loops {
        let mean = tot[l] / cnt[l].max(1) as f64;
        if mean < best || (l == 0 && mean.is_nan()) {
            best = mean;
            rim_loop = l;
        }
    }
    let src: Vec<usize> = on
        .iter()
        .zip(&loops)
        .filter(|&(_, &l)| l == rim_loop)
        .map(|(&v, _)| v)
        .collect();
    // The edge graph, each edge once both ways.
    let mut deg = vec![0usize; n + 1];
    for &(a, b, _) in &uniq {
        deg[a + 1] += 1;
        deg[b + 1] += 1;
    }
    for i in 0..n {
        deg[i + 1] += deg[i];
    }
    let mut at = deg.clone();
    let mut ix = vec![0usize; deg[n]];
    let mut w = vec![0.0f64; deg[n]];
    for &(a, b, _) in &uniq {
        let len = norm3(sub(v3(vertices, verts[a]), v3(vertices, verts[b]))).max(1e-300);
        ix[at[a]] = b;
        w[at[a]] = len;
        at[a] += 1;
        ix[at[b]] = a;
        w[at[b]] = len;
        at[b] += 1;
    }
    let mut dist = dijkstra(&deg, &ix, &w, &src);
    let far = dist
        .iter()
        .copied()
        .filter(|d| d.is_finite())
        .fold(None, |acc: Option<f64>, d| {
            Some(acc.map_or(d, |a| a.max(d)))
        })
        .unwrap_or(0.0);
    for d in &mut dist {
        if !d.is_finite() {
            *d = far;
        }
    }
    let distance = lf
        .iter()
        .map(|t| (dist[t[0]] + dist[t[1]] + dist[t[2]]) / 3.0)
        .collect();
    let area = fs
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| v3(vertices, i));
            let x = cross(sub(b, a), sub(c, a));
            0.5 * norm3(x)
        })
        .collect();
    Ok(Some(LimbProfile {
        distance,
        area,
        rim: src.iter().map(|&v| verts[v]).collect(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An open tube of `rings` rings of `k` vertices (unit radius, rings `h` apart along
    /// z), its faces, as flat arrays.
    fn tube(k: usize, rings: usize, h: f64) -> (Vec<f64>, Vec<i64>) {
        let mut v = Vec::new();
        for r in 0..rings {
            for j in 0..k {
                let a = std::f64::consts::TAU * j as f64 / k as f64;
                v.extend([a.cos(), a.sin(), r as f64 * h]);
            }
        }
        let mut f = Vec::new();
        for r in 0..rings - 1 {
            for j in 0..k {
                let (a, b) = ((r * k + j) as i64, (r * k + (j + 1) % k) as i64);
                let (c, d) = (a + k as i64, b + k as i64);
                f.extend([a, b, d, a, d, c]);
            }
        }
        (v, f)
    }

    #[test]
    fn limb_profile_of_a_tube_counts_rings_from_the_base() {
        let (k, rings, h) = (12, 6, 0.5);
        let (v, f) = tube(k, rings, h);
        // From the far end: the rim is the last ring, distances count down.
        let p = limb_profile(&v, &f, [0.0, 0.0, 10.0]).unwrap().unwrap();
        assert_eq!(p.rim, ((rings - 1) * k..rings * k).collect::<Vec<_>>());
        let p = limb_profile(&v, &f, [0.0, 0.0, -1.0]).unwrap().unwrap();
        assert_eq!(p.rim, (0..k).collect::<Vec<_>>());
        // A face of band r has two vertices on one ring and one on the next: its mean
        // distance is (r + 1/3) h or (r + 2/3) h (the rings are h apart along the axis,
        // the shortest path runs straight up the tube's edges).
        for (i, &s) in p.distance.iter().enumerate() {
            let r = (i / (2 * k)) as f64;
            let frac = if i % 2 == 0 { 1.0 / 3.0 } else { 2.0 / 3.0 };
            assert!((s - (r + frac) * h).abs() < 1e-12, "face {i}: {s}");
        }
        // The faces tile the tube's polygonal surface: side 2 sin(pi/k), height h.
        let total: f64 = p.area.iter().sum();
        let side = 2.0 * (std::f64::consts::PI / k as f64).sin();
        assert!((total - side * h * (rings - 1) as f64 * k as f64).abs() < 1e-12);
    }

    #[test]
    fn limb_profile_of_a_closed_surface_is_none_and_bad_ids_are_refused() {
        // A tetrahedron has no border.
        let v = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let f = [0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2];
        assert_eq!(limb_profile(&v, &f, [0.0; 3]).unwrap(), None);
        let e = limb_profile(&v, &[0, 1, 7], [0.0; 3]).unwrap_err();
        assert!(e.to_string().contains("face 0 refers to vertex 7"), "{e}");
    }

    #[test]
    fn piece_at_on_a_path_and_a_fan() {
        // A strip of triangles over vertices 0..6: (0,1,2), (1,2,3), (2,3,4), (3,4,5).
        let lf = [0, 1, 2, 1, 2, 3, 2, 3, 4, 3, 4, 5];
        let mut adj = vec![Vec::new(); 6];
        for t in lf.chunks(3) {
            for k in 0..3 {
                let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
                if !adj[a].contains(&b) {
                    adj[a].push(b);
                    adj[b].push(a);
                }
            }
        }
        let mut indptr = vec![0i64];
        let mut indices = Vec::new();
        for a in &mut adj {
            a.sort_unstable();
            indices.extend(a.iter().map(|&x| x as i64));
            indptr.push(indices.len() as i64);
        }
        let mask = [true, true, true, false, true, true];
        let p = piece_at(&indptr, &indices, &lf, &mask, 0).unwrap();
        // 4 and 5 are in the mask but reached only through 3 (out) or 2 (in: 2-4 edge).
        assert_eq!(p.vertices, [true, true, true, false, true, true]);
        assert_eq!(p.ring, [false, true, true, false, true, true]);
        assert_eq!(p.faces, [true, true, true, true]);
        let p = piece_at(&indptr, &indices, &lf, &mask, 3).unwrap();
        assert!(!p.vertices.iter().any(|&x| x) && !p.faces.iter().any(|&x| x));
        let mask = [true, true, false, false, false, false];
        let p = piece_at(&indptr, &indices, &lf, &mask, 1).unwrap();
        assert_eq!(p.ring, [true, true, false, false, false, false]);
        assert_eq!(p.faces, [true, false, false, false]);
    }

    #[test]
    fn distances_from_several_sources() {
        // A path 0 - 1 - 2 - 3 with edges 1, 2, 4, and an isolated node 4.
        let indptr = [0, 1, 3, 5, 6, 6];
        let indices = [1, 0, 2, 1, 3, 2];
        let w = [1.0, 1.0, 2.0, 2.0, 4.0, 4.0];
        let d = distances(&indptr, &indices, &w, &[0]).unwrap();
        assert_eq!(d[..4], [0.0, 1.0, 3.0, 7.0]);
        assert!(d[4].is_infinite());
        let d = distances(&indptr, &indices, &w, &[0, 3]).unwrap();
        assert_eq!(d[..4], [0.0, 1.0, 3.0, 0.0]);
        let e = distances(&indptr, &indices, &w, &[5]).unwrap_err();
        assert!(e.to_string().contains("sources"), "{e}");
    }
    #[test]
    fn border_loop_lengths_of_a_tube_are_its_two_rims() {
        let (k, rings) = (10, 4);
        let (v, f) = tube(k, rings, 0.3);
        let got = border_loop_lengths(&f, &v).unwrap();
        let rim = 2.0 * k as f64 * (std::f64::consts::PI / k as f64).sin();
        assert_eq!(got.len(), 2);
        for x in got {
            assert!((x - rim).abs() < 1e-12, "{x}");
        }
        let closed = [0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2];
        assert!(border_loop_lengths(&closed, &[0.0; 12]).unwrap().is_empty());
        assert!(border_loop_lengths(&[0, 1, 4], &[0.0; 12]).is_err());
    }

    #[test]
    fn branch_region_and_faces_within_on_a_strip() {
        // The strip of `piece_at_on_a_path_and_a_fan`, f rising along it, two branches.
        let lf = [0, 1, 2, 1, 2, 3, 2, 3, 4, 3, 4, 5];
        let indptr = [0, 2, 5, 9, 13, 16, 18];
        let indices = [1, 2, 0, 2, 3, 0, 1, 3, 4, 1, 2, 4, 5, 2, 3, 5, 3, 4];
        let (pa, pb) = (vec![0, 1, 2], vec![1, 2, 3]);
        let f = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let label = [2, 2, 2, 5, 5, 5];
        assert_eq!(
            faces_within(&lf, &[true, true, true, true, false, false]).unwrap(),
            [true, true, false, false]
        );
        let r = branch_region(&indptr, &indices, &lf, &pa, &pb, &f, &label, 5, None).unwrap();
        assert_eq!(r.in_branch, [false, false, false, true, true, true]);
        assert_eq!(r.faces, [false, false, false, true]);
        assert_eq!(r.pairs, [false, false, false]);
        // Below where it dies (3.0), down to 1.5: vertex 2 joins the region.
        let below = Some((1.5, 3.0));
        let r = branch_region(&indptr, &indices, &lf, &pa, &pb, &f, &label, 5, below).unwrap();
        assert_eq!(r.faces, [false, false, true, true]);
        assert_eq!(r.pairs, [false, false, true]);
        assert!(branch_region(&indptr, &indices, &lf, &pa, &pb, &f, &label[..5], 5, None).is_err());
    }

    #[test]
    fn absorb_slivers_grows_labels_inwards_last_pair_winning() {
        // A row of faces 0 - 1 - 2 - 3 - 4 (pairs both ways), labelled at the ends.
        let pa = [0, 1, 2, 3, 1, 2, 3, 4];
        let pb = [1, 2, 3, 4, 0, 1, 2, 3];
        let mut l = [7, -1, -1, -1, 9];
        absorb_slivers(&pa, &pb, &mut l, 5).unwrap();
        assert_eq!(l, [7, 7, 7, 9, 9]);
        // Face 2 is reached by both in the same round: the pair listed last (from 1)
        // wins over the first (from 3).
        let mut l = [7, 7, -1, 9, 9];
        absorb_slivers(&pa, &pb, &mut l, 5).unwrap();
        assert_eq!(l, [7, 7, 7, 9, 9]);
        let mut l = [7, -1, -1, -1, 9];
        absorb_slivers(&pa, &pb, &mut l, 1).unwrap();
        assert_eq!(l, [7, 7, -1, 9, 9]);
        assert!(absorb_slivers(&[5], &[0], &mut l, 1).is_err());
    }
}
