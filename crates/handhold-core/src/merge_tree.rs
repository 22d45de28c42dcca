//! The merge tree of the superlevel sets of a function on a graph, with persistence
//! simplification: which tip (maximum) each vertex's branch grows from.
//!
//! Body splitting (`python/handhold/constrictions.py`) cuts a body into parts along the
//! branches of its average geodesic distance; this is its one loop that numpy cannot do.

/// Per vertex, the persistent maximum whose branch it belongs to; and per persistent
/// maximum (highest first) the level where its branch dies, merging into a higher one
/// (`-inf` for the highest).
///
/// Vertices are swept from the highest value down; each starts a component or joins its
/// neighbours'; where components meet, the one with the lower maximum dies. A maximum is
/// persistent when its branch is at least `min_persistence` tall (`f(max) - f(death)`);
/// a branch that is not hands its vertices to the branch it merged into. `indptr` and
/// `indices` are the graph in CSR form (symmetric). Ties in `f` go to the lower index.
pub fn merge_tree(
    f: &[f64],
    indptr: &[usize],
    indices: &[usize],
    min_persistence: f64,
) -> (Vec<usize>, Vec<(usize, f64)>) {
    let n = f.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| f[b].total_cmp(&f[a]).then(a.cmp(&b)));
    // Pass 1: the death level of every maximum.
    let mut death: Vec<f64> = vec![f64::NAN; n];
    let mut is_max = vec![false; n];
    sweep(
        f,
        &order,
        indptr,
        indices,
        |dying, _, v| death[dying] = f[v],
        |v, top| is_max[v] = v == top,
    );
    let mut persistent = vec![false; n];
    let mut out: Vec<(usize, f64)> = Vec::new();
    for &v in &order {
        if is_max[v] {
            let d = death[v];
            if d.is_nan() || f[v] - d >= min_persistence {
                persistent[v] = true;
                out.push((v, if d.is_nan() { f64::NEG_INFINITY } else { d }));
            }
        }
    }
    // Pass 2: labels; a branch without a persistent maximum joins the one it meets.
    let mut label = vec![usize::MAX; n];
    let mut absorbed: Vec<usize> = (0..n).collect();
    sweep(
        f,
        &order,
        indptr,
        indices,
        |dying, survivor, _| {
            if !persistent[dying] {
                absorbed[dying] = survivor;
            }
        },
        |v, top| label[v] = top,
    );
    // Follow each absorbed maximum to the persistent one it ended in (always higher, so
    // the chains end).
    for l in label.iter_mut() {
        let mut t = *l;
        let mut guard = 0;
        while t < n && absorbed[t] != t && guard < n {
            t = absorbed[t];
            guard += 1;
        }
        *l = t;
    }
    (label, out)
}

/// Sweep the vertices in `order` (highest first), growing superlevel components by
/// union-find. Where components meet at vertex `v`, each but the one with the highest
/// maximum dies: `on_merge(its maximum, the survivor's maximum, v)`. Then
/// `on_vertex(v, the maximum of v's component)` (`v` itself when it starts one).
fn sweep(
    f: &[f64],
    order: &[usize],
    indptr: &[usize],
    indices: &[usize],
    mut on_merge: impl FnMut(usize, usize, usize),
    mut on_vertex: impl FnMut(usize, usize),
) {
    let n = f.len();
    let nbrs = |v: usize| -> &[usize] {
        let (a, b) = (indptr[v], indptr.get(v + 1).copied().unwrap_or(indptr[v]));
        indices.get(a..b).unwrap_or(&[])
    };
    let higher = |a: usize, b: usize| f[a].total_cmp(&f[b]).then(b.cmp(&a)).is_gt();
    let mut uf = UnionFind::new(n);
    let mut top = vec![usize::MAX; n];
    let mut roots: Vec<usize> = Vec::new();
    for &v in order {
        collect_roots(&mut uf, nbrs(v), &mut roots);
        uf.activate(v);
        let best = roots
            .iter()
            .copied()
            .reduce(|a, b| if higher(top[a], top[b]) { a } else { b });
        let Some(keep) = best else {
            top[v] = v;
            on_vertex(v, v);
            continue;
        };
        for &r in &roots {
            if r != keep {
                on_merge(top[r], top[keep], v);
                uf.join(r, keep);
            }
        }
        uf.join(v, keep);
        on_vertex(v, top[keep]);
    }
}

fn collect_roots(uf: &mut UnionFind, nbrs: &[usize], roots: &mut Vec<usize>) {
    roots.clear();
    for &w in nbrs {
        if uf.active(w) {
            let r = uf.find(w);
            if !roots.contains(&r) {
                roots.push(r);
            }
        }
    }
}

/// Union-find over `0..n` where a vertex joins only once activated.
struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind {
            parent: vec![usize::MAX; n],
        }
    }
    fn active(&self, v: usize) -> bool {
        self.parent.get(v).is_some_and(|&p| p != usize::MAX)
    }
    fn activate(&mut self, v: usize) {
        self.parent[v] = v;
    }
    fn find(&mut self, mut x: usize) -> usize {
        let mut r = x;
        while self.parent[r] != r {
            r = self.parent[r];
        }
        while self.parent[x] != r {
            let next = self.parent[x];
            self.parent[x] = r;
            x = next;
        }
        r
    }
    /// Make `child`'s root point at `root` (a root).
    fn join(&mut self, child: usize, root: usize) {
        let c = self.find(child);
        if c != root {
            self.parent[c] = root;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The path graph 0 - 1 - ... - n-1 in CSR form.
    fn path(n: usize) -> (Vec<usize>, Vec<usize>) {
        let mut indptr = vec![0];
        let mut indices = Vec::new();
        for v in 0..n {
            if v > 0 {
                indices.push(v - 1);
            }
            if v + 1 < n {
                indices.push(v + 1);
            }
            indptr.push(indices.len());
        }
        (indptr, indices)
    }

    #[test]
    fn branches_of_a_path_and_persistence() {
        // Maxima at 0 (3), 2 (2), 4 (5) and 6 (6).
        let f = [3.0, 1.0, 2.0, 0.0, 5.0, 4.0, 6.0];
        let (ip, ix) = path(f.len());
        // Every maximum is kept at persistence 0.
        let (label, pers) = merge_tree(&f, &ip, &ix, 0.0);
        // 4 dies at 4 (meeting 6), 2 at 1 (meeting 0), 0 at 0 (meeting 6).
        assert_eq!(
            pers,
            vec![(6, f64::NEG_INFINITY), (4, 4.0), (0, 0.0), (2, 1.0)]
        );
        assert_eq!(label, vec![0, 0, 2, 6, 4, 6, 6]);
        // At 1.5 the branches of 4 and 2 (each 1 tall) are bumps of 6 and 0.
        let (label, pers) = merge_tree(&f, &ip, &ix, 1.5);
        assert_eq!(pers, vec![(6, f64::NEG_INFINITY), (0, 0.0)]);
        assert_eq!(label, vec![0, 0, 0, 6, 6, 6, 6]);
    }
}
