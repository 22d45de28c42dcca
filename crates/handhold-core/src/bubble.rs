//! Bubbles: the intersection of a ball with the surface, restricted to the connected
//! component that contains the seed, and the closed polylines ("loops") that bound it.
//!
//! The component is grown from the seed vertices over edges whose both ends lie inside
//! the ball (an edge with both ends inside lies inside, the ball being convex). Its
//! boundary crosses exactly the edges from a component vertex to a vertex outside the
//! ball; each crossing is the exact edge–sphere intersection. Each face with a vertex on
//! either side holds exactly two crossings, which chains the crossings into loops.
//! Counting loops of this component alone, and not of everything inside the ball, is
//! what keeps thin-walled objects (a cup) from looking tubular everywhere
//! (see `reference/plumber-notes.md` §1.3).
//!
//! The same tracer extracts level sets of any vertex predicate ([`trace_loops`]); the
//! medial loop of [`crate::plumber`] uses it.

use crate::error::{CoreError, Result};
use crate::geom::{add, dist, dot, lerp, normalize, scale, sub, V3};
use crate::mesh::{face_of, next_he, prev_he, Mesh, NONE};

/// One boundary curve of a bubble.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Loop {
    /// Crossing points, in order along the loop, `(k, 3)`.
    pub points: Vec<V3>,
    /// For each point, the half-edge it lies on, oriented from inside to outside.
    pub half_edges: Vec<u32>,
    /// The face between point `i` and point `i + 1`.
    pub faces: Vec<u32>,
    /// Polyline length (closing segment included when closed).
    pub length: f64,
    /// Length-weighted barycentre of the segments.
    pub barycentre: V3,
    /// Length-weighted mean of the crossed faces' unit normals (not normalised).
    pub mean_normal: V3,
    /// Length-weighted mean distance from the points to the barycentre, in the unit of
    /// the mesh's coordinates (the core has no unit of its own; Python hands it meshes in
    /// metres, so `Section.radius_m` is in metres whatever the file's unit).
    pub radius: f64,
    /// Mean of `n · (p - barycentre) / |p - barycentre|` over the segments: > 0 when the
    /// surface normals point away from the loop's centre (a convex tube), < 0 towards it.
    pub convexity: f64,
    /// False when the chain ran into a boundary or a non-manifold edge.
    pub closed: bool,
}

/// A bubble: its component and its loops.
#[derive(Debug, Clone, Default)]
pub struct Bubble {
    pub centre: V3,
    pub radius: f64,
    /// Vertices of the component, in breadth-first order from the seeds.
    pub vertices: Vec<u32>,
    /// Loops, longest first.
    pub loops: Vec<Loop>,
}

/// Reusable buffers, so that one bubble costs no allocation in a hot loop. One per thread.
#[derive(Debug, Clone)]
pub struct Scratch {
    vstamp: Vec<u32>,
    hstamp: Vec<u32>,
    stamp: u32,
    pub(crate) queue: Vec<u32>,
    border: Vec<u32>,
}

impl Scratch {
    pub fn new(mesh: &Mesh) -> Self {
        Scratch {
            vstamp: vec![0; mesh.n_vertices()],
            hstamp: vec![0; mesh.n_faces() * 3],
            stamp: 0,
            queue: Vec::new(),
            border: Vec::new(),
        }
    }
    /// A fresh stamp. Stamps go up by two: [`grow`] marks the vertices it found outside
    /// the ball with `stamp + 1`, so that each is measured once.
    fn next_stamp(&mut self) -> u32 {
        if self.stamp >= u32::MAX - 3 {
            self.vstamp.iter_mut().for_each(|s| *s = 0);
            self.hstamp.iter_mut().for_each(|s| *s = 0);
            self.stamp = 0;
        }
        self.stamp += 2;
        self.stamp
    }
    /// True when `v` is in the component of the latest bubble.
    #[inline]
    pub fn in_component(&self, v: u32) -> bool {
        self.vstamp[v as usize] == self.stamp
    }
}

/// A copy of a mesh renumbered for memory locality: vertices in Morton (Z-curve) order
/// of their positions, faces by their lowest new vertex. A bubble touches the vertices
/// and faces of one ball; in this order they sit in a few runs of memory instead of all
/// over it, and bubbles at successive samples (taken in the new order) share their cache
/// lines. [`Mesh::permuted`] keeps every list's order, so a bubble on the copy from the
/// mapped seeds yields the same loops, lengths included, bit for bit.
#[derive(Debug, Clone)]
pub struct LocalMesh {
    pub mesh: Mesh,
    /// The copy's number of each vertex of the original.
    pub new_vertex: Vec<u32>,
}

impl LocalMesh {
    pub fn new(mesh: &Mesh) -> Self {
        let (lo, hi) = mesh.positions.iter().fold(
            ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
            |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                    [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
                )
            },
        );
        let cells = f64::from((1u32 << 21) - 1);
        let code = |p: &V3| -> u64 {
            (0..3).fold(0u64, |c, a| {
                let ext = hi[a] - lo[a];
                let q = if ext > 0.0 {
                    ((p[a] - lo[a]) / ext * cells) as u64
                } else {
                    0
                };
                c | spread3(q) << a
            })
        };
        let mut order: Vec<(u64, u32)> = mesh
            .positions
            .iter()
            .enumerate()
            .map(|(v, p)| (code(p), v as u32))
            .collect();
        order.sort_unstable();
        let mut new_vertex = vec![0u32; mesh.n_vertices()];
        for (k, &(_, v)) in order.iter().enumerate() {
            new_vertex[v as usize] = k as u32;
        }
        // Faces by their lowest new vertex, ties by index: a counting sort (stable).
        let low: Vec<u32> = mesh
            .faces
            .iter()
            .map(|t| {
                t.map(|v| new_vertex[v as usize])
                    .into_iter()
                    .min()
                    .unwrap_or(0)
            })
            .collect();
        let mut at = vec![0u32; mesh.n_vertices() + 1];
        for &l in &low {
            at[l as usize + 1] += 1;
        }
        for v in 0..mesh.n_vertices() {
            at[v + 1] += at[v];
        }
        let mut old_face = vec![0u32; low.len()];
        for (f, &l) in low.iter().enumerate() {
            old_face[at[l as usize] as usize] = f as u32;
            at[l as usize] += 1;
        }
        LocalMesh {
            mesh: mesh.permuted(&new_vertex, &old_face),
            new_vertex,
        }
    }
}

/// The low 21 bits of `x` spread to every third bit.
fn spread3(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | x << 32) & 0x1f_0000_0000_ffff;
    x = (x | x << 16) & 0x1f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

/// Grow the component of the ball `(centre, radius)` from the seeds that lie inside it.
/// Returns the component's vertices (empty when no seed is inside); the ones with a
/// neighbour outside the ball, where loops start, are left in `s.border`.
pub fn grow(mesh: &Mesh, s: &mut Scratch, centre: V3, radius: f64, seeds: &[u32]) -> Vec<u32> {
    let r2 = radius * radius;
    let stamp = s.next_stamp();
    let outside = stamp + 1;
    let mut comp = std::mem::take(&mut s.queue);
    comp.clear();
    s.border.clear();
    for &v in seeds {
        let vi = v as usize;
        if vi < mesh.n_vertices()
            && s.vstamp[vi] != stamp
            && crate::geom::dist2(mesh.positions[vi], centre) < r2
        {
            s.vstamp[vi] = stamp;
            comp.push(v);
        }
    }
    let n = mesh.n_vertices();
    assert!(s.vstamp.len() >= n && mesh.positions.len() >= n);
    let (vstamp, pos) = (&mut s.vstamp[..n], &mesh.positions[..n]);
    let (nbr_start, nbr) = (&mesh.nbr_start, &mesh.nbr);
    let mut head = 0;
    while head < comp.len() {
        let v = comp[head] as usize;
        head += 1;
        let mut on_border = false;
        let (a, b) = (nbr_start[v] as usize, nbr_start[v + 1] as usize);
        for &w in &nbr[a..b] {
            let wi = w as usize;
            if wi >= n {
                continue; // never: neighbours are vertices (lets the checks below go)
            }
            let sw = vstamp[wi];
            if sw == stamp {
                continue;
            }
            if sw != outside && crate::geom::dist2(pos[wi], centre) < r2 {
                vstamp[wi] = stamp;
                comp.push(w);
            } else {
                vstamp[wi] = outside;
                on_border = true;
            }
        }
        if on_border {
            s.border.push(v as u32);
        }
    }
    comp
}

/// A quick proof that the bubble of the ball `(centre, radius)` grown from `seed` has a
/// loop that is open or longer than `max_len`, without growing its component: walk from
/// the seed away from the centre, through vertices inside the ball, to one with a
/// neighbour outside it, and trace the loop through that crossing. `false` when the walk
/// gets stuck or the loop is closed and not surely longer (then only the whole bubble
/// tells).
///
/// The loop is one of the component's: the walk moves along edges with both ends in the
/// ball, so it stays in the seed's component, and every face the tracer enters holds a
/// component vertex, whose neighbours in the ball are in the component too, so "inside
/// the ball" and "in the component" agree on every vertex it looks at. Whether the chain
/// closes does not depend on where it starts; its length summed from another start
/// differs in the last bits only, so the test has a margin of 1e-9 (far above the
/// rounding of any reordered sum of nonnegative terms). A closed loop is at least as
/// long as the part traced so far plus the chord back to its start, which ends most
/// traces before half the loop.
pub fn has_long_loop(
    mesh: &Mesh,
    s: &mut Scratch,
    centre: V3,
    radius: f64,
    seed: u32,
    max_len: f64,
) -> bool {
    let r2 = radius * radius;
    let n = mesh.n_vertices();
    if seed as usize >= n {
        return false;
    }
    let d2 = |v: u32| crate::geom::dist2(mesh.positions[v as usize], centre);
    let inside = |v: u32| d2(v) < r2;
    let (mut u, mut du) = (seed, d2(seed));
    if !inside(seed) {
        return false;
    }
    // Strictly away from the centre each step, so the walk ends.
    let h0 = loop {
        let (mut far, mut dfar) = (u, du);
        let mut out = false;
        for &w in mesh.neighbours(u) {
            let dw = d2(w);
            if !inside(w) {
                out = true;
                break;
            }
            if dw > dfar {
                (far, dfar) = (w, dw);
            }
        }
        if out {
            match mesh
                .star_of(u)
                .iter()
                .copied()
                .find(|&h| !inside(mesh.he(h).1))
            {
                Some(h) => break h,
                None => return false,
            }
        }
        if far == u {
            return false; // a local maximum of the distance inside the ball
        }
        (u, du) = (far, dfar);
    };
    let point = |h: u32| {
        let (a, b) = mesh.he(h);
        sphere_crossing(mesh.pos(a), mesh.pos(b), centre, radius)
    };
    let limit = max_len * (1.0 + 1e-9);
    let stamp = s.next_stamp();
    s.hstamp[h0 as usize] = stamp;
    let first = point(h0);
    let (mut prev, mut length, mut h) = (first, 0.0, h0);
    loop {
        let t = mesh.twin[h as usize];
        if t == NONE {
            return true; // open
        }
        // In the face of `t` (outside -> inside), the exit leaves from the inside end
        // to the third corner when that is outside, else from the third corner to the
        // outside end: the first of `next(t)`, `prev(t)` going inside -> outside.
        let nt = next_he(t);
        let nx = if inside(mesh.he(nt).1) {
            prev_he(t)
        } else {
            nt
        };
        if nx == h0 {
            return length + dist(prev, first) > limit;
        }
        if s.hstamp[nx as usize] == stamp {
            return true; // open (never on a manifold)
        }
        s.hstamp[nx as usize] = stamp;
        let p = point(nx);
        length += dist(prev, p);
        prev = p;
        // A closed loop is at least as long as the part traced plus the chord back to
        // its start (an open one is no seed's anyway).
        let rest = limit - length;
        if rest < 0.0 || rest * rest < crate::geom::dist2(p, first) {
            return true;
        }
        h = nx;
    }
}

/// The exact crossing of the sphere on the edge from `a` (inside) to `b` (outside).
#[inline]
pub fn sphere_crossing(a: V3, b: V3, centre: V3, radius: f64) -> V3 {
    let d = sub(b, a);
    let ac = sub(a, centre);
    let qa = dot(d, d);
    let qb = dot(ac, d);
    let qc = dot(ac, ac) - radius * radius; // < 0: a is inside
    if qa <= 0.0 {
        return a;
    }
    let disc = (qb * qb - qa * qc).max(0.0).sqrt();
    // The positive root, in the form that does not cancel.
    let t = if qb >= 0.0 {
        -qc / (qb + disc)
    } else {
        (disc - qb) / qa
    };
    lerp(a, b, t.clamp(0.0, 1.0))
}

/// Chain the crossings of a vertex predicate into loops.
///
/// `inside(v)` splits the vertices; `starts` are the vertices on the inside from which
/// crossing half-edges are looked for; `point(h)` places the crossing on half-edge `h`
/// (from inside to outside). `stamp`/`hstamp` mark visited half-edges.
pub fn trace_loops<I, P>(
    mesh: &Mesh,
    hstamp: &mut [u32],
    stamp: u32,
    starts: &[u32],
    inside: I,
    point: P,
    full: bool,
) -> Vec<Loop>
where
    I: Fn(u32) -> bool,
    P: Fn(u32) -> V3,
{
    trace_loops_until(
        mesh,
        hstamp,
        stamp,
        starts,
        inside,
        point,
        full,
        f64::INFINITY,
        |_, _| false,
    )
    .unwrap_or_default()
}

/// [`trace_loops`], giving up (`None`) as soon as `stop(loop, loops so far)` holds for a
/// loop just traced, or (with `full` false) as soon as a loop's length summed so far
/// exceeds `max_len` (the sum only grows, in the order [`loop_length_only`] sums it, so
/// the whole loop would be longer); otherwise the same loops in the same order.
#[allow(clippy::too_many_arguments)]
fn trace_loops_until<I, P, S>(
    mesh: &Mesh,
    hstamp: &mut [u32],
    stamp: u32,
    starts: &[u32],
    inside: I,
    point: P,
    full: bool,
    max_len: f64,
    stop: S,
) -> Option<Vec<Loop>>
where
    I: Fn(u32) -> bool,
    P: Fn(u32) -> V3,
    S: Fn(&Loop, usize) -> bool,
{
    let exit_of_face = |entry: u32| -> Option<u32> {
        // In the face of `entry` (outside -> inside), the half-edge inside -> outside.
        for h in [next_he(entry), prev_he(entry)] {
            let (a, b) = mesh.he(h);
            if inside(a) && !inside(b) {
                return Some(h);
            }
        }
        None
    };
    let entry_of_face = |exit: u32| -> Option<u32> {
        for h in [next_he(exit), prev_he(exit)] {
            let (a, b) = mesh.he(h);
            if !inside(a) && inside(b) {
                return Some(h);
            }
        }
        None
    };
    let mut loops = Vec::new();
    for &v in starts {
        for &h0 in mesh.star_of(v) {
            let (_, b) = mesh.he(h0);
            if inside(b) || hstamp[h0 as usize] == stamp {
                continue;
            }
            // Forward: exit h of face(h) -> twin (an entry of the next face) -> its exit.
            let mut hes = vec![h0];
            hstamp[h0 as usize] = stamp;
            let mut closed = false;
            let mut h = h0;
            // Without `full`: the running length, summed as `loop_length_only` sums it.
            let first = if full { [0.0; 3] } else { point(h0) };
            let (mut prev, mut length) = (first, 0.0);
            loop {
                let t = mesh.twin[h as usize];
                if t == NONE {
                    break;
                }
                match exit_of_face(t) {
                    Some(nx) if nx == h0 => {
                        closed = true;
                        break;
                    }
                    Some(nx) if hstamp[nx as usize] != stamp => {
                        hstamp[nx as usize] = stamp;
                        hes.push(nx);
                        h = nx;
                        if !full {
                            let p = point(nx);
                            length += dist(prev, p);
                            prev = p;
                            if length > max_len {
                                return None;
                            }
                        }
                    }
                    _ => break,
                }
            }
            if !closed {
                // Open chain: extend backwards from h0 too.
                let mut back = Vec::new();
                let mut h = h0;
                while let Some(en) = entry_of_face(h) {
                    let t = mesh.twin[en as usize];
                    if t == NONE || hstamp[t as usize] == stamp {
                        break;
                    }
                    hstamp[t as usize] = stamp;
                    back.push(t);
                    h = t;
                }
                back.reverse();
                back.extend(hes);
                hes = back;
            }
            let l = if full {
                make_loop(mesh, hes, closed, &point)
            } else if closed {
                // `loop_length_only` of a closed loop: the same sum, closed.
                if hes.len() > 1 {
                    length += dist(prev, first);
                }
                length_loop(hes, length, closed)
            } else {
                loop_length_only(hes, closed, &point)
            };
            if stop(&l, loops.len() + 1) {
                return None;
            }
            loops.push(l);
        }
    }
    loops.sort_by(|a, b| b.length.total_cmp(&a.length));
    Some(loops)
}

/// A loop with only its length, `closed` and half-edges filled in: what seed
/// classification needs, at a third of the cost of [`make_loop`].
fn loop_length_only<P: Fn(u32) -> V3>(hes: Vec<u32>, closed: bool, point: &P) -> Loop {
    let k = hes.len();
    let mut length = 0.0;
    if k > 1 {
        let first = point(hes[0]);
        let mut prev = first;
        for &h in &hes[1..] {
            let p = point(h);
            length += dist(prev, p);
            prev = p;
        }
        if closed {
            length += dist(prev, first);
        }
    }
    length_loop(hes, length, closed)
}

/// A loop of only its half-edges, length and closure.
fn length_loop(half_edges: Vec<u32>, length: f64, closed: bool) -> Loop {
    Loop {
        half_edges,
        length,
        closed,
        ..Loop::default()
    }
}

fn make_loop<P: Fn(u32) -> V3>(mesh: &Mesh, hes: Vec<u32>, closed: bool, point: &P) -> Loop {
    let points: Vec<V3> = hes.iter().map(|&h| point(h)).collect();
    let k = points.len();
    let n_seg = if closed { k } else { k.saturating_sub(1) };
    // The face between crossing i and i+1 is the face of the twin of half-edge i, which
    // is also the face of half-edge i+1.
    let faces: Vec<u32> = (0..n_seg).map(|i| face_of(hes[(i + 1) % k])).collect();
    let mut length = 0.0;
    let mut bary = [0.0; 3];
    let mut nrm = [0.0; 3];
    for i in 0..n_seg {
        let (p, q) = (points[i], points[(i + 1) % k]);
        let l = dist(p, q);
        length += l;
        bary = add(bary, scale(add(p, q), 0.5 * l));
        nrm = add(nrm, scale(mesh.face_normals[faces[i] as usize], l));
    }
    let (bary, nrm) = if length > 0.0 {
        (scale(bary, 1.0 / length), scale(nrm, 1.0 / length))
    } else if k > 0 {
        (points[0], [0.0; 3])
    } else {
        ([0.0; 3], [0.0; 3])
    };
    let mut radius = 0.0;
    let mut convexity = 0.0;
    for i in 0..n_seg {
        let (p, q) = (points[i], points[(i + 1) % k]);
        let l = dist(p, q);
        let mid = scale(add(p, q), 0.5);
        radius += l * 0.5 * (dist(p, bary) + dist(q, bary));
        convexity += l * dot(
            mesh.face_normals[faces[i] as usize],
            normalize(sub(mid, bary)),
        );
    }
    if length > 0.0 {
        radius /= length;
        convexity /= length;
    }
    Loop {
        points,
        half_edges: hes,
        faces,
        length,
        barycentre: bary,
        mean_normal: nrm,
        radius,
        convexity,
        closed,
    }
}

/// The bubble at `centre` with `radius`, grown from `seeds`.
pub fn bubble(
    mesh: &Mesh,
    s: &mut Scratch,
    centre: V3,
    radius: f64,
    seeds: &[u32],
) -> Result<Bubble> {
    let loops = bubble_loops(mesh, s, centre, radius, seeds, true)?;
    Ok(Bubble {
        centre,
        radius,
        vertices: s.queue.clone(),
        loops,
    })
}

/// The loops of [`bubble`] alone, without copying out the component (the hot path of
/// seed classification). The component stays in the scratch until the next call. With
/// `full` false only each loop's `length`, `closed` and `half_edges` are filled in.
pub fn bubble_loops(
    mesh: &Mesh,
    s: &mut Scratch,
    centre: V3,
    radius: f64,
    seeds: &[u32],
    full: bool,
) -> Result<Vec<Loop>> {
    Ok(bubble_loops_until(
        mesh,
        s,
        centre,
        radius,
        seeds,
        full,
        f64::INFINITY,
        |_, _| false,
    )?
    .unwrap_or_default())
}

/// [`bubble_loops`] that gives up (`Ok(None)`) as soon as `stop(loop, loops so far)`
/// holds for a loop just traced, or (with `full` false) a loop grows longer than
/// `max_len` while it is traced (seed classification stops at a third loop, an open one
/// or one too long to be a tube's section).
#[allow(clippy::too_many_arguments)]
pub fn bubble_loops_until<S: Fn(&Loop, usize) -> bool>(
    mesh: &Mesh,
    s: &mut Scratch,
    centre: V3,
    radius: f64,
    seeds: &[u32],
    full: bool,
    max_len: f64,
    stop: S,
) -> Result<Option<Vec<Loop>>> {
    if !(radius.is_finite() && radius > 0.0) {
        return Err(CoreError::BadRadius(radius));
    }
    if !centre.iter().all(|c| c.is_finite()) {
        return Err(CoreError::BadCentre(centre[0], centre[1], centre[2]));
    }
    let comp = grow(mesh, s, centre, radius, seeds);
    let stamp = s.stamp;
    let loops = {
        let vstamp = &s.vstamp;
        let inside = |v: u32| vstamp[v as usize] == stamp;
        let point = |h: u32| {
            let (a, b) = mesh.he(h);
            sphere_crossing(mesh.pos(a), mesh.pos(b), centre, radius)
        };
        trace_loops_until(
            mesh,
            &mut s.hstamp,
            stamp,
            &s.border,
            inside,
            point,
            full,
            max_len,
            stop,
        )
    };
    s.queue = comp;
    Ok(loops)
}

/// The bubble at a vertex, seeded by that vertex.
pub fn vertex_bubble(mesh: &Mesh, s: &mut Scratch, vertex: usize, radius: f64) -> Result<Bubble> {
    if vertex >= mesh.n_vertices() {
        return Err(CoreError::NoSuchVertex {
            vertex,
            n_vertices: mesh.n_vertices(),
        });
    }
    let c = mesh.positions[vertex];
    bubble(mesh, s, c, radius, &[vertex as u32])
}

/// Faces with at least one vertex in the latest bubble's component (`vertices`), sorted.
pub fn component_faces(mesh: &Mesh, vertices: &[u32]) -> Vec<u32> {
    let mut faces: Vec<u32> = vertices
        .iter()
        .flat_map(|&v| mesh.star_of(v).iter().map(|&h| face_of(h)))
        .collect();
    faces.sort_unstable();
    faces.dedup();
    faces
}

/// The scratch's current stamp buffers, for callers that trace their own level sets.
pub(crate) fn stamps(s: &mut Scratch) -> (&mut Vec<u32>, u32) {
    let st = s.next_stamp();
    (&mut s.hstamp, st)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A closed cylinder of radius `r` along z from 0 to `h`, with fan caps.
    pub fn cylinder(r: f64, h: f64, n_around: usize, n_along: usize) -> Mesh {
        let mut p = Vec::new();
        let mut f: Vec<[u64; 3]> = Vec::new();
        for j in 0..=n_along {
            for i in 0..n_around {
                let a = 2.0 * PI * i as f64 / n_around as f64;
                p.push([r * a.cos(), r * a.sin(), h * j as f64 / n_along as f64]);
            }
        }
        let idx = |i: usize, j: usize| (j * n_around + i % n_around) as u64;
        for j in 0..n_along {
            for i in 0..n_around {
                f.push([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)]);
                f.push([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]);
            }
        }
        let b = p.len() as u64;
        p.push([0.0, 0.0, 0.0]);
        let t = p.len() as u64;
        p.push([0.0, 0.0, h]);
        for i in 0..n_around {
            f.push([b, idx(i + 1, 0), idx(i, 0)]);
            f.push([t, idx(i, n_along), idx(i + 1, n_along)]);
        }
        Mesh::new(p, f).unwrap()
    }

    /// A PSB model from the shared data (`$HANDHOLD_TEST_DATA` or `../shared/data`
    /// beside the repository), or `None` where the data is absent.
    fn psb_model(id: u32) -> Option<Mesh> {
        let root = std::env::var("HANDHOLD_TEST_DATA").map_or_else(
            |_| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
            std::path::PathBuf::from,
        );
        let text = std::fs::read_to_string(root.join(format!("psb/off/{id}.off"))).ok()?;
        let mut it = text.split_whitespace().skip(1);
        let mut next = || it.next().unwrap();
        let (nv, nf): (usize, usize) = (next().parse().unwrap(), next().parse().unwrap());
        next();
        let p = (0..nv)
            .map(|_| [0; 3].map(|_: i32| next().parse::<f64>().unwrap()))
            .collect();
        let f = (0..nf)
            .map(|_| {
                assert_eq!(next(), "3");
                [0; 3].map(|_: i32| next().parse::<u64>().unwrap())
            })
            .collect();
        Some(Mesh::new(p, f).unwrap())
    }

    /// The cylinder with its vertices numbered at random (a fixed LCG), so that the
    /// Morton renumbering has something to undo.
    fn shuffled_cylinder() -> Mesh {
        let m = cylinder(1.0, 20.0, 40, 120);
        let n = m.n_vertices();
        let mut perm: Vec<u32> = (0..n as u32).collect();
        let mut x = 12345u64;
        for i in (1..n).rev() {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            perm.swap(i, (x >> 33) as usize % (i + 1));
        }
        let p = (0..n)
            .map(|o| m.positions[perm.iter().position(|&v| v as usize == o).unwrap()])
            .collect();
        let f = m
            .faces
            .iter()
            .map(|t| t.map(|v| u64::from(perm[v as usize])))
            .collect();
        Mesh::new(p, f).unwrap()
    }

    /// Every vertex's bubble on the renumbered copy has the same loops as on the mesh,
    /// bit for bit and in the same order, over the same edges.
    fn assert_local_bubbles_equal(m: &Mesh, radii: &[f64]) {
        let local = LocalMesh::new(m);
        let lm = &local.mesh;
        let (mut s, mut ls) = (Scratch::new(m), Scratch::new(lm));
        let mut loops_seen = 0;
        for &r in radii {
            for v in 0..m.n_vertices() as u32 {
                let nv = local.new_vertex[v as usize];
                assert_eq!(m.pos(v), lm.pos(nv));
                for full in [false, true] {
                    let a = bubble_loops(m, &mut s, m.pos(v), r, &[v], full).unwrap();
                    let b = bubble_loops(lm, &mut ls, lm.pos(nv), r, &[nv], full).unwrap();
                    assert_eq!(a.len(), b.len(), "vertex {v}, radius {r}");
                    for (x, y) in a.iter().zip(&b) {
                        let edges =
                            |l: &Loop, mesh: &Mesh, map: &dyn Fn(u32) -> u32| -> Vec<(u32, u32)> {
                                l.half_edges
                                    .iter()
                                    .map(|&h| {
                                        let (p, q) = mesh.he(h);
                                        (map(p), map(q))
                                    })
                                    .collect()
                            };
                        let to_new = |w: u32| local.new_vertex[w as usize];
                        assert_eq!(edges(x, m, &to_new), edges(y, lm, &|w| w));
                        assert_eq!(
                            (
                                x.length,
                                x.closed,
                                &x.points,
                                x.barycentre,
                                x.mean_normal,
                                x.radius,
                                x.convexity
                            ),
                            (
                                y.length,
                                y.closed,
                                &y.points,
                                y.barycentre,
                                y.mean_normal,
                                y.radius,
                                y.convexity
                            ),
                            "vertex {v}, radius {r}"
                        );
                    }
                    loops_seen += a.len();
                }
            }
        }
        assert!(loops_seen > 0);
    }

    #[test]
    fn renumbered_mesh_has_the_same_bubbles() {
        let m = cylinder(1.0, 20.0, 40, 120);
        assert_local_bubbles_equal(&m, &[0.4, 3.0]);
        let m = shuffled_cylinder();
        let local = LocalMesh::new(&m);
        // The random numbering is undone: neighbours are near in the copy's numbering.
        let spread = |mesh: &Mesh| -> u64 {
            (0..mesh.n_vertices() as u32)
                .flat_map(|v| {
                    mesh.neighbours(v)
                        .iter()
                        .map(move |&w| u64::from(v.abs_diff(w)))
                })
                .sum()
        };
        assert!(
            spread(&local.mesh) * 4 < spread(&m),
            "{} {}",
            spread(&local.mesh),
            spread(&m)
        );
        assert_local_bubbles_equal(&m, &[0.4, 3.0]);
        let mut found = 0;
        for id in [1, 161, 341] {
            if let Some(m) = psb_model(id) {
                found += 1;
                let d = m.diagonal;
                assert_local_bubbles_equal(&m, &[0.02 * d, 0.08 * d]);
            }
        }
        eprintln!("renumbered bubbles checked on {found} PSB models");
    }

    /// `Plumber::classify` (bubbles on the renumbered copy) against the summaries of
    /// bubbles on the mesh itself, every vertex, on shuffled and PSB meshes.
    #[test]
    fn classify_on_the_copy_equals_bubbles_on_the_mesh() {
        use crate::plumber::{Plumber, PlumberParams};
        let mut meshes = vec![(shuffled_cylinder(), vec![0.4, 3.0])];
        for id in [21, 161] {
            if let Some(m) = psb_model(id) {
                let d = m.diagonal;
                meshes.push((m, vec![0.03 * d, 0.1 * d]));
            }
        }
        for (m, radii) in meshes {
            let m = std::sync::Arc::new(m);
            let params = PlumberParams {
                sample_spacing_factor: 0.0,
                ..PlumberParams::default()
            };
            let p = Plumber::new(m.clone(), params.clone()).unwrap();
            let mut s = Scratch::new(&m);
            for r in radii {
                let got = p.classify(r).unwrap();
                // The sweep's classification stops early on non-seeds only.
                let max_loop = params.max_loop_factor * PI * r;
                let is_seed = |g: &crate::plumber::VertexBubble| {
                    g.n_loops == 2
                        && g.all_closed
                        && g.len1 > 0.0
                        && g.len0 <= max_loop
                        && g.len0 <= params.seed_loop_ratio * g.len1
                };
                let seeds = p.classify_seeds(r).unwrap();
                let mut n_seeds = 0;
                for (g, q) in got.iter().zip(&seeds) {
                    assert_eq!(is_seed(g), is_seed(q));
                    if is_seed(g) {
                        n_seeds += 1;
                        assert_eq!((g.n_loops, g.len0, g.len1), (q.n_loops, q.len0, q.len1));
                    }
                }
                eprintln!("radius {r}: {n_seeds} seeds");
                for v in 0..m.n_vertices() as u32 {
                    let l = bubble_loops(&m, &mut s, m.pos(v), r, &[v], false).unwrap();
                    let g = got[v as usize];
                    assert_eq!(
                        (g.n_loops, g.len0, g.len1, g.all_closed),
                        (
                            l.len() as u32,
                            l.first().map_or(0.0, |l| l.length),
                            l.get(1).map_or(0.0, |l| l.length),
                            l.iter().all(|l| l.closed)
                        ),
                        "vertex {v}, radius {r}"
                    );
                }
            }
        }
    }

    /// `has_long_loop` only says yes where the whole bubble has an open loop or one
    /// longer than the bound (so seed classification may skip it), and says it for the
    /// patches wider than a tube: known answers on a cylinder of radius 1 (a ball of
    /// radius 0.5 on its side cuts one loop of about pi; one of radius 3 cuts two
    /// circles of 2 pi), and every vertex of shuffled and PSB meshes.
    #[test]
    fn long_loop_probe_agrees_with_the_whole_bubble() {
        let m = cylinder(1.0, 20.0, 40, 120);
        let mut s = Scratch::new(&m);
        let mid = (60 * 40) as u32; // on the side, half way up
        assert!(has_long_loop(
            &m,
            &mut s,
            m.pos(mid),
            0.5,
            mid,
            1.3 * PI * 0.5
        ));
        assert!(!has_long_loop(&m, &mut s, m.pos(mid), 0.5, mid, 1.1 * PI));
        assert!(!has_long_loop(
            &m,
            &mut s,
            m.pos(mid),
            3.0,
            mid,
            1.3 * PI * 3.0
        ));
        assert!(!has_long_loop(&m, &mut s, m.pos(mid), 0.5, 1 << 30, 1.0));
        let mut meshes = vec![(shuffled_cylinder(), vec![0.4, 1.4, 3.0])];
        for id in [1, 161] {
            if let Some(m) = psb_model(id) {
                let d = m.diagonal;
                meshes.push((m, vec![0.03 * d, 0.08 * d]));
            }
        }
        for (m, radii) in meshes {
            let mut s = Scratch::new(&m);
            for r in radii {
                let max_len = 1.3 * PI * r;
                let mut yes = 0;
                for v in 0..m.n_vertices() as u32 {
                    if has_long_loop(&m, &mut s, m.pos(v), r, v, max_len) {
                        yes += 1;
                        let loops = bubble_loops(&m, &mut s, m.pos(v), r, &[v], false).unwrap();
                        assert!(
                            loops.iter().any(|l| !l.closed || l.length > max_len),
                            "vertex {v}, radius {r}: {loops:?}"
                        );
                    }
                }
                // Most bubbles are wider than a tube at these radii, but for the
                // cylinder's circles at radius 3 (its caps: most of the ends).
                let share = yes as f64 / m.n_vertices() as f64;
                if r < 2.0 {
                    assert!(share > 0.3, "radius {r}: {yes} of {}", m.n_vertices());
                } else {
                    assert!(share < 0.2, "radius {r}: {yes} of {}", m.n_vertices());
                }
            }
        }
    }

    #[test]
    fn sphere_crossing_is_on_the_sphere() {
        let c = [0.1, -0.2, 0.3];
        let x = sphere_crossing([0.1, -0.2, 0.3], [5.0, 1.0, 0.0], c, 1.5);
        assert!((dist(x, c) - 1.5).abs() < 1e-12);
        let x = sphere_crossing([1.4, -0.2, 0.3], [1.6, -0.2, 0.3], c, 1.5);
        assert!((dist(x, c) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn cylinder_middle_vertex_has_two_loops_of_circumference() {
        let (r, h) = (1.0, 20.0);
        let m = cylinder(r, h, 64, 200);
        let mut s = Scratch::new(&m);
        // Vertex in the middle of the wall; the ball (R = 3 > 2r) cuts the tube twice.
        let v = 100 * 64;
        let b = vertex_bubble(&m, &mut s, v, 3.0).unwrap();
        assert_eq!(b.loops.len(), 2);
        for l in &b.loops {
            assert!(l.closed);
            // The loop is a closed non-planar curve around the tube: longer than 2πr.
            assert!(l.length > 2.0 * PI * r * 0.99 && l.length < 2.0 * PI * r * 1.3);
            assert!(l.convexity > 0.9);
        }
        // Small ball: a disc, one loop of length about 2π R.
        let b = vertex_bubble(&m, &mut s, v, 0.5).unwrap();
        assert_eq!(b.loops.len(), 1);
        assert!((b.loops[0].length - 2.0 * PI * 0.5).abs() < 0.05 * 2.0 * PI * 0.5);
        // Ball on the axis: two circles of radius r at z = 10 ± sqrt(R² - r²), up to the
        // 64-gon's chord error (1 - cos(π/64) ≈ 1.2e-3).
        let b = bubble(&m, &mut s, [0.0, 0.0, 10.0], 2.0, &[v as u32]).unwrap();
        assert_eq!(b.loops.len(), 2);
        for l in &b.loops {
            assert!((l.radius - r).abs() < 1.3e-3, "{}", l.radius);
            let dz = (l.barycentre[2] - 10.0).abs();
            assert!((dz - 3f64.sqrt()).abs() < 2e-3, "{dz}");
            assert!(l.barycentre[0].abs() < 1e-9 && l.barycentre[1].abs() < 1e-9);
        }
    }

    #[test]
    fn ball_containing_everything_has_no_loop() {
        let m = crate::mesh::tests::octahedron();
        let mut s = Scratch::new(&m);
        let b = vertex_bubble(&m, &mut s, 0, 10.0).unwrap();
        assert_eq!(b.loops.len(), 0);
        assert_eq!(b.vertices.len(), 6);
    }

    #[test]
    fn bad_radius_and_vertex_are_errors() {
        let m = crate::mesh::tests::octahedron();
        let mut s = Scratch::new(&m);
        assert_eq!(
            vertex_bubble(&m, &mut s, 0, -1.0).err(),
            Some(CoreError::BadRadius(-1.0))
        );
        assert!(matches!(
            vertex_bubble(&m, &mut s, 99, 1.0).err(),
            Some(CoreError::NoSuchVertex { vertex: 99, .. })
        ));
    }
}
