//! Plumber (Mortara, Patanè, Spagnuolo, Falcidieno, Rossignac, SM'04): tubular features
//! of a closed triangle mesh, at one scale and at several.
//!
//! At scale `R`: seed vertices (bubble with exactly two short loops) are clustered; each
//! cluster gives a medial loop (the curve equidistant along the surface from its two
//! loops); a sphere at the medial loop's barycentre must cut the surface in exactly two
//! loops; then the sphere rolls, in each direction, to the barycentre of the newest loop,
//! marking the faces it swallows, until one of the stop rules of [`EndKind`] fires. A
//! face belongs to the first tube that claims it, smallest scale first. The faces no tube
//! claims form the bodies; the shape graph links every tube end to what it meets.
//!
//! Every threshold is in [`PlumberParams`], with its reason. They are ours, not the
//! paper's (which does not publish them): see `reference/plumber-notes.md` §1.4.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use std::sync::Arc;

use rayon::prelude::*;

use crate::bubble::{self, component_faces, trace_loops, LocalMesh, Loop, Scratch};
use crate::error::{CoreError, Result};
use crate::geom::{dist, V3};
use crate::mesh::{face_of, Mesh, NONE};

/// All of Plumber's thresholds. Lengths are relative to the sphere radius `R` so one set
/// of defaults serves every scale.
///
/// The defaults users see and set are those of Python's `handhold.shape.PlumberParams`,
/// which passes every value to the core (`Analyzer.start`, `Analyzer.classify`).
/// [`Default`] serves Rust callers and the Rust tests; `tests/unit/test_plumber.py`
/// asserts it equals the Python defaults field by field. [`PlumberParams::check`] is the
/// one validator, on both sides.
#[derive(Debug, Clone, PartialEq)]
pub struct PlumberParams {
    /// A loop may be a tube section only if its length is at most this times `π R`.
    /// Reason: two loops appear only when the tube's diameter is below `R`, so a section's
    /// circumference is below `π R`; the slack covers non-planar and elliptic loops.
    pub max_loop_factor: f64,
    /// The two loops of a seed may differ in length by at most this factor.
    /// Reason: on a tube both loops are near-equal sections; a long and a short loop mean
    /// the ball straddles a tube end and a body.
    pub seed_loop_ratio: f64,
    /// Seed clusters with fewer vertices are dropped. Reason: isolated seeds are noise
    /// (a bump, a sliver), a real tube yields a band of seeds.
    pub min_seed_cluster: usize,
    /// A new section may be at most this times longer than the previous one; a longer loop
    /// means the tube has reached a body. Reason: the paper's "much longer" rule; 1.5
    /// tolerates cones and tapering tentacles while catching the flare at a junction.
    pub growth_factor: f64,
    /// At most this many sweep steps per direction. Reason: a guard against cycling on a
    /// broken mesh; a real tube needs length / R steps.
    pub max_steps: usize,
    /// Tubes whose skeleton is shorter than this times `R` are dropped. Reason: a tube
    /// shorter than the bubble is a dent, not a part.
    pub min_length_factor: f64,
    /// Seed classification blows bubbles only at sample vertices spaced this times `R`
    /// apart (every other vertex takes the result of its nearest sample); 0 blows one at
    /// every vertex. Reason: a bubble costs as many vertices as it swallows, so blowing one
    /// everywhere costs `V · (R / edge)²`; with samples the cost is `V / factor²` whatever
    /// `R`, and a band of seeds on a tube is about `R` wide, so it is still sampled
    /// `1 / factor` times across.
    pub sample_spacing_factor: f64,
    /// When a sweep stops at a body (or a bifurcation), it goes on with smaller spheres,
    /// this many times halving the gap between the sphere and the tube's radius, so the
    /// tube ends at its junction rather than up to one step `R` short of it; 0 turns this
    /// off (the paper's plain sweep). Reason: a step of the sweep advances about `R`, so
    /// without it a tube loses on average half a step of its length at each such end.
    pub end_refinements: usize,
    /// A tube is dropped when its sections' loops are, at the median, more than this many
    /// times as long as they are wide (the square root of the ratio of the two largest
    /// principal moments of the loop's points); 0 keeps every tube. Reason: a flat plate
    /// swept across (a chair's backrest) gives long thin loops, a limb or a handle round
    /// ones (PSB: tubes 1.0-3.1, the backrest 4.2).
    pub max_section_aspect: f64,
}

impl Default for PlumberParams {
    fn default() -> Self {
        PlumberParams {
            max_loop_factor: 1.3,
            seed_loop_ratio: 2.0,
            min_seed_cluster: 4,
            growth_factor: 1.5,
            max_steps: 10_000,
            min_length_factor: 0.0,
            sample_spacing_factor: 0.25,
            end_refinements: 3,
            max_section_aspect: 3.5,
        }
    }
}

/// Largest integer a Python int crosses into [`PlumberParams::check`] exactly (`2^53`).
const MAX_EXACT_INTEGER: f64 = 9_007_199_254_740_992.0;

impl PlumberParams {
    /// Every field by name with its value as a number, in declaration order: the field
    /// list Python reads (`_core.plumber_defaults`) and [`Self::validate`] walks.
    pub fn fields(&self) -> [(&'static str, f64); 9] {
        [
            ("max_loop_factor", self.max_loop_factor),
            ("seed_loop_ratio", self.seed_loop_ratio),
            ("min_seed_cluster", self.min_seed_cluster as f64),
            ("growth_factor", self.growth_factor),
            ("max_steps", self.max_steps as f64),
            ("min_length_factor", self.min_length_factor),
            ("sample_spacing_factor", self.sample_spacing_factor),
            ("end_refinements", self.end_refinements as f64),
            ("max_section_aspect", self.max_section_aspect),
        ]
    }

    /// The one validator of Plumber's parameters: checks field `name` holding `value`.
    ///
    /// Python's `handhold.shape.PlumberParams` calls it for every field the core takes
    /// (`_core.check_plumber_param`), so a bad value reads the same from either side;
    /// [`Plumber::new`] calls it through [`Self::validate`] on what it is given. Every
    /// value must be finite; the counts must be whole numbers.
    ///
    /// # Errors
    /// [`CoreError::BadPlumberParameter`] naming the field, the value and the range;
    /// [`CoreError::UnknownPlumberParameter`] for a name that is not a field.
    pub fn check(name: &str, value: f64) -> Result<()> {
        let (name, ok, expected): (&'static str, bool, &'static str) = match name {
            "max_loop_factor" => ("max_loop_factor", value > 0.0, "> 0"),
            "seed_loop_ratio" => ("seed_loop_ratio", value >= 1.0, ">= 1"),
            "min_seed_cluster" => ("min_seed_cluster", value >= 1.0, "an integer >= 1"),
            "growth_factor" => ("growth_factor", value >= 1.0, ">= 1"),
            "max_steps" => ("max_steps", value >= 1.0, "an integer >= 1"),
            "min_length_factor" => ("min_length_factor", value >= 0.0, ">= 0"),
            "sample_spacing_factor" => (
                "sample_spacing_factor",
                (0.0..=1.0).contains(&value),
                "in [0, 1]",
            ),
            "end_refinements" => ("end_refinements", value >= 0.0, "an integer >= 0"),
            "max_section_aspect" => (
                "max_section_aspect",
                value == 0.0 || value >= 1.0,
                "0 or >= 1",
            ),
            _ => return Err(CoreError::UnknownPlumberParameter(name.to_owned())),
        };
        let whole = !expected.starts_with("an integer")
            || (value.fract() == 0.0 && value <= MAX_EXACT_INTEGER);
        if ok && whole && value.is_finite() {
            return Ok(());
        }
        let value = if expected.starts_with("an integer") && value.fract() == 0.0 {
            format!("{value:.0}")
        } else {
            format!("{value:?}")
        };
        Err(CoreError::BadPlumberParameter {
            name,
            value,
            expected,
        })
    }

    /// The parameters from `(name, value)` pairs, one per field (the binding hands
    /// Python's fields over this way, so it lists none of them): each is checked with
    /// [`Self::check`], and the counts are whole numbers by then.
    ///
    /// # Errors
    /// As [`Self::check`]; [`CoreError::MissingPlumberParameter`] naming the first field
    /// not given.
    pub fn from_fields<'a>(pairs: impl IntoIterator<Item = (&'a str, f64)>) -> Result<Self> {
        let mut p = PlumberParams::default();
        // Which fields were given, in the order of `fields()`.
        let mut given = p.fields().map(|_| false);
        for (name, value) in pairs {
            Self::check(name, value)?;
            // `check` has refused any other name, and counts that are not whole numbers.
            match name {
                "max_loop_factor" => p.max_loop_factor = value,
                "seed_loop_ratio" => p.seed_loop_ratio = value,
                "min_seed_cluster" => p.min_seed_cluster = value as usize,
                "growth_factor" => p.growth_factor = value,
                "max_steps" => p.max_steps = value as usize,
                "min_length_factor" => p.min_length_factor = value,
                "sample_spacing_factor" => p.sample_spacing_factor = value,
                "end_refinements" => p.end_refinements = value as usize,
                _ => p.max_section_aspect = value,
            }
            if let Some(slot) = p.fields().iter().position(|(field, _)| *field == name) {
                given[slot] = true;
            }
        }
        match p.fields().iter().zip(given).find(|(_, g)| !g) {
            Some(((name, _), _)) => Err(CoreError::MissingPlumberParameter(name)),
            None => Ok(p),
        }
    }

    /// Checks every field with [`Self::check`].
    ///
    /// # Errors
    /// The first field out of range, as [`Self::check`] words it.
    pub fn validate(&self) -> Result<()> {
        self.fields()
            .into_iter()
            .try_for_each(|(name, value)| Self::check(name, value))
    }
}

/// How a tube end stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndKind {
    /// No loop ahead: the sphere swallowed the tip.
    Cap,
    /// The next loop was much longer than the last section: a body.
    Body,
    /// The next loop was longer than a section can be at this scale: a body.
    Wide,
    /// Two or more loops ahead.
    Bifurcation,
    /// The loop ahead lies on faces of another tube (its id).
    Tube(u32),
    /// The loop ahead lies on faces this tube swept from its other end: a ring.
    Joined,
    /// The chain ran into a mesh boundary (degraded mode on open meshes).
    Open,
    /// No progress, or the step guard fired.
    Stalled,
}

impl EndKind {
    /// Every stop rule's word, in the order of the variants: `handhold.kinds.STOP_RULES`
    /// (a Python test compares them through `_core.stop_rules`).
    pub const WORDS: [&'static str; 8] = [
        "cap",
        "body",
        "wide",
        "bifurcation",
        "tube",
        "joined",
        "open",
        "stalled",
    ];

    /// The stop rule's word, as the analysis and the smart-object format spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            EndKind::Cap => "cap",
            EndKind::Body => "body",
            EndKind::Wide => "wide",
            EndKind::Bifurcation => "bifurcation",
            EndKind::Tube(_) => "tube",
            EndKind::Joined => "joined",
            EndKind::Open => "open",
            EndKind::Stalled => "stalled",
        }
    }

    /// The tube met, for [`EndKind::Tube`].
    pub fn tube(self) -> Option<u32> {
        match self {
            EndKind::Tube(t) => Some(t),
            _ => None,
        }
    }
}

/// A cross-section of a tube.
#[derive(Debug, Clone)]
pub struct Section {
    pub lp: Loop,
    pub is_medial: bool,
}

#[derive(Debug, Clone)]
pub struct Tube {
    pub scale_index: usize,
    pub scale_radius: f64,
    /// Ordered from end 0 to end 1.
    pub sections: Vec<Section>,
    pub ends: [EndKind; 2],
    /// All faces of the tube (caps included), sorted.
    pub faces: Vec<u32>,
    /// Cap faces at each end (empty unless the end is a cap), sorted.
    pub cap_faces: [Vec<u32>; 2],
    /// Mean convexity of the sections (> 0 convex, < 0 concave).
    pub convexity: f64,
    /// The seed vertex whose bubble gave the medial loop.
    pub seed_vertex: u32,
}

/// Per-vertex bubble summary at one scale.
#[derive(Debug, Clone, Copy, Default)]
pub struct VertexBubble {
    pub n_loops: u32,
    /// Lengths of the two longest loops (0 when absent).
    pub len0: f64,
    pub len1: f64,
    pub all_closed: bool,
}

/// Counters that explain what happened at one scale.
#[derive(Debug, Clone, Default)]
pub struct ScaleStats {
    pub radius: f64,
    pub seed_vertices: usize,
    pub clusters: usize,
    pub clusters_dropped_small: usize,
    pub clusters_already_owned: usize,
    pub medial_failed: usize,
    pub tubes: usize,
    pub tubes_dropped_short: usize,
    /// Tubes dropped because their sections are flat ([`PlumberParams::max_section_aspect`]).
    pub tubes_dropped_flat: usize,
}

/// What a tube end touches in the shape graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Neighbour {
    Body(u32),
    Tube(u32),
    Cap,
    Itself,
    Nothing,
}

impl Neighbour {
    /// Every neighbour kind's word, in the order of the variants:
    /// `handhold.kinds.NEIGHBOUR_KINDS` (compared through `_core.neighbour_kinds`).
    pub const WORDS: [&'static str; 5] = ["body", "tube", "cap", "itself", "nothing"];

    /// The neighbour kind's word, as the analysis and the smart-object format spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            Neighbour::Body(_) => "body",
            Neighbour::Tube(_) => "tube",
            Neighbour::Cap => "cap",
            Neighbour::Itself => "itself",
            Neighbour::Nothing => "nothing",
        }
    }

    /// The id of the body or tube met, if it is one.
    pub fn id(self) -> Option<u32> {
        match self {
            Neighbour::Body(i) | Neighbour::Tube(i) => Some(i),
            _ => None,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Analysis {
    pub tubes: Vec<Tube>,
    /// Per face: tube id, or `NONE` when the face is in a body.
    pub face_tube: Vec<u32>,
    /// Per face: body id, or `NONE` when the face is in a tube.
    pub face_body: Vec<u32>,
    /// Per face: 1 when the face is a cap face.
    pub face_is_cap: Vec<u8>,
    pub n_bodies: usize,
    /// `[tube][end]`: what that end touches.
    pub graph: Vec<[Neighbour; 2]>,
    pub stats: Vec<ScaleStats>,
    /// The faces of every degenerate tube the sweep dropped (fewer than two sections or
    /// no length: both sweeps stopped at once, like the glasses' bridge), sorted, less
    /// the faces a later tube took; empty sets are left out. Such a face set is a part
    /// a person names (the bridge between two rims), not a piece of the body beside it.
    pub dropped_faces: Vec<Vec<u32>>,
}

/// The stateful analyser: build once per mesh, then run scales smallest first.
pub struct Plumber {
    mesh: Arc<Mesh>,
    params: PlumberParams,
    owner: Vec<u32>,
    /// Sweep direction that marked each face of the tube under construction.
    dir: Vec<u8>,
    cap: Vec<u8>,
    tubes: Vec<Tube>,
    stats: Vec<ScaleStats>,
    /// Faces of the degenerate tubes dropped so far ([`Analysis::dropped_faces`]).
    dropped: Vec<Vec<u32>>,
    scratch: Scratch,
    /// The mesh renumbered for locality, built at the first [`Plumber::classify`].
    local: std::sync::OnceLock<LocalMesh>,
    /// Scratches of the copy, kept between the chunks and scales of `classify` (a new
    /// one is O(mesh) to allocate and zero; a used one is as good: see `Scratch`).
    pool: std::sync::Mutex<Vec<Scratch>>,
}

impl Plumber {
    pub fn new(mesh: Arc<Mesh>, params: PlumberParams) -> Result<Self> {
        params.validate()?;
        let nf = mesh.n_faces();
        let scratch = Scratch::new(&mesh);
        Ok(Plumber {
            mesh,
            params,
            owner: vec![NONE; nf],
            dir: vec![0; nf],
            cap: vec![0; nf],
            tubes: Vec::new(),
            stats: Vec::new(),
            dropped: Vec::new(),
            scratch,
            local: std::sync::OnceLock::new(),
            pool: std::sync::Mutex::new(Vec::new()),
        })
    }

    fn max_loop(&self, radius: f64) -> f64 {
        self.params.max_loop_factor * std::f64::consts::PI * radius
    }

    /// Bubble summaries of every vertex at `radius` (in parallel over sample vertices;
    /// see [`PlumberParams::sample_spacing_factor`]). Vertices on faces already owned by a
    /// tube get an empty summary.
    pub fn classify(&self, radius: f64) -> Result<Vec<VertexBubble>> {
        self.classify_with(radius, false)
    }

    /// [`Plumber::classify`] exact only where it matters to the sweep: a vertex whose
    /// bubble has a third loop, an open loop or one longer than the longest seed loop is
    /// not a seed whatever the rest, so its bubble stops there (most are found by
    /// [`bubble::has_long_loop`] without growing the bubble at all). Seeds get the same
    /// summary as from `classify`, every other vertex the empty one (also not a seed).
    pub fn classify_seeds(&self, radius: f64) -> Result<Vec<VertexBubble>> {
        self.classify_with(radius, true)
    }

    fn classify_with(&self, radius: f64, seeds_only: bool) -> Result<Vec<VertexBubble>> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(CoreError::BadRadius(radius));
        }
        let mesh = &*self.mesh;
        let owner = &self.owner;
        let n = mesh.n_vertices();
        let eligible: Vec<bool> = (0..n as u32)
            .map(|v| {
                let star = mesh.star_of(v);
                !star.is_empty() && star.iter().all(|&h| owner[face_of(h) as usize] == NONE)
            })
            .collect();
        let spacing = self.params.sample_spacing_factor * radius;
        let samples: Vec<u32> = if spacing > 0.0 {
            sample_vertices(mesh, &eligible, spacing)
        } else {
            (0..n as u32).filter(|&v| eligible[v as usize]).collect()
        };
        // The bubbles run on the renumbered copy, samples in its order (the same loops,
        // bit for bit; see `LocalMesh`), and go back to the samples' order.
        let local = self.local.get_or_init(|| LocalMesh::new(mesh));
        let max_loop = self.max_loop(radius);
        let lm = &local.mesh;
        let mut order: Vec<u32> = samples
            .iter()
            .map(|&v| local.new_vertex[v as usize])
            .collect();
        order.sort_unstable();
        // One scratch per chunk (not per rayon job), from the pool: a new one is O(mesh).
        let chunk = (samples.len() / (4 * rayon::current_num_threads().max(1))).max(64);
        let by_new: Vec<VertexBubble> = order
            .par_chunks(chunk)
            .flat_map_iter(|part| {
                let mut s = self
                    .pool
                    .lock()
                    .ok()
                    .and_then(|mut p| p.pop())
                    .unwrap_or_else(|| Scratch::new(lm));
                let out = part
                    .iter()
                    .map(|&v| {
                        let stop = |l: &Loop, k: usize| {
                            seeds_only && (k > 2 || !l.closed || l.length > max_loop)
                        };
                        // Most bubbles are no seed for a loop too long (a patch of
                        // surface wider than a tube): found without the component.
                        if seeds_only
                            && bubble::has_long_loop(lm, &mut s, lm.pos(v), radius, v, max_loop)
                        {
                            return VertexBubble::default();
                        }
                        match bubble::bubble_loops_until(
                            lm,
                            &mut s,
                            lm.pos(v),
                            radius,
                            &[v],
                            false,
                            if seeds_only { max_loop } else { f64::INFINITY },
                            stop,
                        ) {
                            Ok(None) => VertexBubble::default(),
                            Ok(Some(loops)) => VertexBubble {
                                n_loops: loops.len() as u32,
                                len0: loops.first().map_or(0.0, |l| l.length),
                                len1: loops.get(1).map_or(0.0, |l| l.length),
                                all_closed: loops.iter().all(|l| l.closed),
                            },
                            Err(_) => VertexBubble::default(),
                        }
                    })
                    .collect::<Vec<_>>();
                if let Ok(mut p) = self.pool.lock() {
                    p.push(s);
                }
                out
            })
            .collect();
        let mut rank = vec![0u32; lm.n_vertices()];
        for (k, &v) in order.iter().enumerate() {
            rank[v as usize] = k as u32;
        }
        let mut summaries: Vec<VertexBubble> = samples
            .iter()
            .map(|&v| by_new[rank[local.new_vertex[v as usize] as usize] as usize])
            .collect();
        let mut out = vec![VertexBubble::default(); n];
        if seeds_only {
            // Only seeds matter: the others' summaries are the empty one, and with no
            // seed among the samples there is nothing to hand out.
            for b in &mut summaries {
                if !self.is_seed(b, radius) {
                    *b = VertexBubble::default();
                }
            }
            if !summaries.iter().any(|b| self.is_seed(b, radius)) {
                return Ok(out);
            }
        }
        if spacing > 0.0 {
            // Every eligible vertex takes the summary of its nearest sample along edges.
            let nearest = nearest_source(mesh, &eligible, &samples);
            for v in 0..n {
                if let Some(k) = nearest[v] {
                    out[v] = summaries[k];
                }
            }
        } else {
            for (k, &v) in samples.iter().enumerate() {
                out[v as usize] = summaries[k];
            }
        }
        Ok(out)
    }

    fn is_seed(&self, vb: &VertexBubble, radius: f64) -> bool {
        vb.n_loops == 2
            && vb.all_closed
            && vb.len1 > 0.0
            && vb.len0 <= self.max_loop(radius)
            && vb.len0 <= self.params.seed_loop_ratio * vb.len1
    }

    /// Run one scale. `scale_index` is recorded on the tubes it finds.
    pub fn run_scale(&mut self, radius: f64, scale_index: usize) -> Result<ScaleStats> {
        let vb = self.classify_seeds(radius)?;
        self.run_scale_with(radius, scale_index, &vb)
    }

    /// Run one scale from precomputed [`Plumber::classify`] output.
    pub fn run_scale_with(
        &mut self,
        radius: f64,
        scale_index: usize,
        vb: &[VertexBubble],
    ) -> Result<ScaleStats> {
        let mesh_arc = Arc::clone(&self.mesh);
        let mesh = &*mesh_arc;
        let mut st = ScaleStats {
            radius,
            ..Default::default()
        };
        let is_seed: Vec<bool> = vb.iter().map(|b| self.is_seed(b, radius)).collect();
        st.seed_vertices = is_seed.iter().filter(|&&s| s).count();
        // Clusters: connected components of seed vertices.
        let mut cluster_of = vec![NONE; mesh.n_vertices()];
        let mut clusters: Vec<Vec<u32>> = Vec::new();
        for v in 0..mesh.n_vertices() as u32 {
            if !is_seed[v as usize] || cluster_of[v as usize] != NONE {
                continue;
            }
            let id = clusters.len() as u32;
            let mut c = vec![v];
            cluster_of[v as usize] = id;
            let mut head = 0;
            while head < c.len() {
                let u = c[head];
                head += 1;
                for &w in mesh.neighbours(u) {
                    if is_seed[w as usize] && cluster_of[w as usize] == NONE {
                        cluster_of[w as usize] = id;
                        c.push(w);
                    }
                }
            }
            clusters.push(c);
        }
        st.clusters = clusters.len();
        let mut order: Vec<usize> = (0..clusters.len()).collect();
        order.sort_by(|&a, &b| clusters[b].len().cmp(&clusters[a].len()).then(a.cmp(&b)));
        for ci in order {
            let cl = &clusters[ci];
            if cl.len() < self.params.min_seed_cluster {
                st.clusters_dropped_small += 1;
                continue;
            }
            let owned = cl
                .iter()
                .filter(|&&v| {
                    mesh.star_of(v)
                        .iter()
                        .any(|&h| self.owner[face_of(h) as usize] != NONE)
                })
                .count();
            if 2 * owned > cl.len() {
                st.clusters_already_owned += 1;
                continue;
            }
            let centre = self.cluster_centre(cl, &cluster_of, ci as u32, vb);
            match self.grow_tube(centre, radius, scale_index)? {
                Grown::Tube => st.tubes += 1,
                Grown::NoMedial => st.medial_failed += 1,
                Grown::TooShort => st.tubes_dropped_short += 1,
                Grown::Flat => st.tubes_dropped_flat += 1,
            }
        }
        self.stats.push(st.clone());
        Ok(st)
    }

    /// The cluster vertex deepest inside the cluster (hops from its border); ties go to
    /// the one whose two loops are most alike, then to the lowest index.
    fn cluster_centre(&self, cl: &[u32], cluster_of: &[u32], id: u32, vb: &[VertexBubble]) -> u32 {
        let mesh_arc = Arc::clone(&self.mesh);
        let mesh = &*mesh_arc;
        let mut depth: HashMap<u32, u32> = HashMap::with_capacity(cl.len());
        let mut queue: Vec<u32> = Vec::new();
        for &v in cl {
            if mesh
                .neighbours(v)
                .iter()
                .any(|&w| cluster_of[w as usize] != id)
            {
                depth.insert(v, 0);
                queue.push(v);
            }
        }
        if queue.is_empty() {
            depth.insert(cl[0], 0);
            queue.push(cl[0]);
        }
        let mut head = 0;
        while head < queue.len() {
            let v = queue[head];
            head += 1;
            let d = depth.get(&v).copied().unwrap_or(0);
            for &w in mesh.neighbours(v) {
                if cluster_of[w as usize] == id && !depth.contains_key(&w) {
                    depth.insert(w, d + 1);
                    queue.push(w);
                }
            }
        }
        let alike = |v: u32| {
            let b = &vb[v as usize];
            if b.len0 > 0.0 {
                b.len1 / b.len0
            } else {
                0.0
            }
        };
        let mut best = cl[0];
        for &v in cl {
            let (dv, db) = (
                depth.get(&v).copied().unwrap_or(0),
                depth.get(&best).copied().unwrap_or(0),
            );
            let better = match dv.cmp(&db) {
                Ordering::Greater => true,
                Ordering::Less => false,
                Ordering::Equal => match alike(v).total_cmp(&alike(best)) {
                    Ordering::Greater => true,
                    Ordering::Less => false,
                    Ordering::Equal => v < best,
                },
            };
            if better {
                best = v;
            }
        }
        best
    }

    /// The medial loop of the bubble at seed vertex `v0`: the zero level of
    /// `d_A - d_B`, where `d_X` is the distance along edges of the component from loop X.
    fn medial_loop(&mut self, v0: u32, radius: f64) -> Result<Option<Loop>> {
        let mesh_arc = Arc::clone(&self.mesh);
        let mesh = &*mesh_arc;
        let b = bubble::vertex_bubble(mesh, &mut self.scratch, v0 as usize, radius)?;
        if b.loops.len() != 2 {
            return Ok(None);
        }
        let local: HashMap<u32, usize> = b
            .vertices
            .iter()
            .enumerate()
            .map(|(i, &v)| (v, i))
            .collect();
        let dists: Vec<Vec<f64>> = b
            .loops
            .iter()
            .map(|lp| {
                let mut d = vec![f64::INFINITY; b.vertices.len()];
                let mut heap = BinaryHeap::new();
                for (i, &h) in lp.half_edges.iter().enumerate() {
                    let (a, _) = mesh.he(h);
                    if let Some(&li) = local.get(&a) {
                        let dd = dist(mesh.pos(a), lp.points[i]);
                        if dd < d[li] {
                            d[li] = dd;
                            heap.push(HeapItem(dd, li));
                        }
                    }
                }
                while let Some(HeapItem(dv, li)) = heap.pop() {
                    if dv > d[li] {
                        continue;
                    }
                    let v = b.vertices[li];
                    for &w in mesh.neighbours(v) {
                        if let Some(&lw) = local.get(&w) {
                            let nd = dv + dist(mesh.pos(v), mesh.pos(w));
                            if nd < d[lw] {
                                d[lw] = nd;
                                heap.push(HeapItem(nd, lw));
                            }
                        }
                    }
                }
                d
            })
            .collect();
        let (ba, bb) = (b.loops[0].barycentre, b.loops[1].barycentre);
        let value = |v: u32| -> f64 {
            match local.get(&v) {
                Some(&li) => dists[0][li] - dists[1][li],
                None => dist(mesh.pos(v), ba) - dist(mesh.pos(v), bb),
            }
        };
        let inside = |v: u32| value(v) < 0.0;
        let point = |h: u32| {
            let (a, c) = mesh.he(h);
            let (fa, fc) = (value(a), value(c));
            let t = if (fa - fc).abs() > 0.0 {
                fa / (fa - fc)
            } else {
                0.5
            };
            crate::geom::lerp(mesh.pos(a), mesh.pos(c), t.clamp(0.0, 1.0))
        };
        let starts: Vec<u32> = b.vertices.iter().copied().filter(|&v| inside(v)).collect();
        let (hstamp, stamp) = bubble::stamps(&mut self.scratch);
        let loops = trace_loops(mesh, hstamp, stamp, &starts, inside, point, true);
        Ok(loops.into_iter().find(|l| l.closed && l.points.len() >= 3))
    }

    fn grow_tube(&mut self, v0: u32, radius: f64, scale_index: usize) -> Result<Grown> {
        let mesh_arc = Arc::clone(&self.mesh);
        let mesh = &*mesh_arc;
        let tube_id = self.tubes.len() as u32;
        let Some(medial) = self.medial_loop(v0, radius)? else {
            return Ok(Grown::NoMedial);
        };
        let mut seeds = loop_seeds(mesh, &medial);
        seeds.push(v0);
        let mb = bubble::bubble(mesh, &mut self.scratch, medial.barycentre, radius, &seeds)?;
        if mb.loops.len() != 2
            || mb.loops.iter().any(|l| {
                !l.closed
                    || l.length > self.max_loop(radius)
                    || self.class_of(l, tube_id, 0) != LoopClass::Free
            })
        {
            return Ok(Grown::NoMedial);
        }
        let mut marked: Vec<u32> = Vec::new();
        self.mark(
            &component_faces(mesh, &mb.vertices),
            tube_id,
            0,
            &mut marked,
        );
        let mut halves: [Vec<Section>; 2] = [Vec::new(), Vec::new()];
        let mut ends = [EndKind::Stalled; 2];
        let mut caps: [Vec<u32>; 2] = [Vec::new(), Vec::new()];
        for d in 0..2usize {
            let first = mb.loops[d].clone();
            let (end, secs, cap) = self.sweep(
                first,
                medial.length,
                radius,
                tube_id,
                d as u8 + 1,
                &mut marked,
            )?;
            ends[d] = end;
            halves[d] = secs;
            caps[d] = cap;
        }
        let mut sections: Vec<Section> = halves[0].drain(..).rev().collect();
        sections.push(Section {
            lp: medial,
            is_medial: true,
        });
        sections.append(&mut halves[1]);
        let length: f64 = sections
            .windows(2)
            .map(|w| dist(w[0].lp.barycentre, w[1].lp.barycentre))
            .sum();
        // A tube has a length: one section (both sweeps stopped at once, the glasses'
        // bridge) or coincident ones are not a tube.
        let degenerate = sections.len() < 2 || length <= 0.0;
        let short = degenerate || length < self.params.min_length_factor * radius;
        let flat = !short
            && self.params.max_section_aspect > 0.0
            && median(sections.iter().map(|s| loop_aspect(&s.lp.points)).collect())
                > self.params.max_section_aspect;
        if short || flat {
            for &f in &marked {
                self.owner[f as usize] = NONE;
                self.cap[f as usize] = 0;
            }
            if degenerate {
                marked.sort_unstable();
                self.dropped.push(marked);
            }
            return Ok(if short { Grown::TooShort } else { Grown::Flat });
        }
        let convexity =
            sections.iter().map(|s| s.lp.convexity).sum::<f64>() / sections.len() as f64;
        marked.sort_unstable();
        for c in caps.iter_mut() {
            c.sort_unstable();
        }
        self.tubes.push(Tube {
            scale_index,
            scale_radius: radius,
            sections,
            ends,
            faces: marked,
            cap_faces: caps,
            convexity,
            seed_vertex: v0,
        });
        Ok(Grown::Tube)
    }

    fn mark(&mut self, faces: &[u32], tube: u32, dir: u8, marked: &mut Vec<u32>) -> usize {
        let mut n = 0;
        for &f in faces {
            if self.owner[f as usize] == NONE {
                self.owner[f as usize] = tube;
                self.dir[f as usize] = dir;
                marked.push(f);
                n += 1;
            }
        }
        n
    }

    fn class_of(&self, l: &Loop, tube: u32, dir: u8) -> LoopClass {
        let (mut free, mut back, mut joined) = (0usize, 0usize, 0usize);
        let mut others: HashMap<u32, usize> = HashMap::new();
        for &f in &l.faces {
            let o = self.owner[f as usize];
            if o == NONE {
                free += 1;
            } else if o == tube {
                let fd = self.dir[f as usize];
                if fd == 0 || fd == dir {
                    back += 1;
                } else {
                    joined += 1;
                }
            } else {
                *others.entry(o).or_insert(0) += 1;
            }
        }
        let total = l.faces.len().max(1);
        if 2 * free > total {
            return LoopClass::Free;
        }
        let (other_id, other_n) = others
            .iter()
            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
            .map_or((NONE, 0), |(&k, &v)| (k, v));
        if back >= joined && back >= other_n {
            LoopClass::Back
        } else if other_n >= joined {
            LoopClass::Other(other_id)
        } else {
            LoopClass::Joined
        }
    }

    /// Roll the sphere from `first` in direction `dir` until a stop rule fires.
    fn sweep(
        &mut self,
        first: Loop,
        prev_len: f64,
        radius: f64,
        tube: u32,
        dir: u8,
        marked: &mut Vec<u32>,
    ) -> Result<(EndKind, Vec<Section>, Vec<u32>)> {
        let mesh_arc = Arc::clone(&self.mesh);
        let mesh = &*mesh_arc;
        let max_loop = self.max_loop(radius);
        let mut sections = Vec::new();
        if first.length > self.params.growth_factor * prev_len {
            return Ok((EndKind::Body, sections, Vec::new()));
        }
        let mut current = first;
        for _ in 0..self.params.max_steps {
            sections.push(Section {
                lp: current.clone(),
                is_medial: false,
            });
            let seeds = loop_seeds(mesh, &current);
            let b = bubble::bubble(mesh, &mut self.scratch, current.barycentre, radius, &seeds)?;
            let mut ahead: Vec<(Loop, LoopClass)> = Vec::new();
            for l in b.loops {
                let c = self.class_of(&l, tube, dir);
                if c != LoopClass::Back {
                    ahead.push((l, c));
                }
            }
            let faces = component_faces(mesh, &b.vertices);
            match ahead.len() {
                0 => {
                    let mut cap = Vec::new();
                    self.mark(&faces, tube, dir, &mut cap);
                    for &f in &cap {
                        self.cap[f as usize] = 1;
                    }
                    marked.extend_from_slice(&cap);
                    return Ok((EndKind::Cap, sections, cap));
                }
                1 => {}
                _ => {
                    self.refine_end(&mut current, &mut sections, radius, tube, dir, marked)?;
                    return Ok((EndKind::Bifurcation, sections, Vec::new()));
                }
            }
            let Some((next, class)) = ahead.pop() else {
                return Ok((EndKind::Stalled, sections, Vec::new()));
            };
            match class {
                LoopClass::Joined => return Ok((EndKind::Joined, sections, Vec::new())),
                LoopClass::Other(t) => return Ok((EndKind::Tube(t), sections, Vec::new())),
                LoopClass::Back | LoopClass::Free => {}
            }
            if !next.closed {
                return Ok((EndKind::Open, sections, Vec::new()));
            }
            let grown = next.length > self.params.growth_factor * current.length;
            if grown || next.length > max_loop {
                self.refine_end(&mut current, &mut sections, radius, tube, dir, marked)?;
                let end = if grown { EndKind::Body } else { EndKind::Wide };
                return Ok((end, sections, Vec::new()));
            }
            if self.mark(&faces, tube, dir, marked) == 0 {
                return Ok((EndKind::Stalled, sections, Vec::new()));
            }
            current = next;
        }
        Ok((EndKind::Stalled, sections, Vec::new()))
    }

    /// Advance a stopped tube end with smaller spheres centred on its last section:
    /// radius `ρ = r + (R - r) / 2^j` for `j = 1 ..= end_refinements`, where `r` is that
    /// section's radius, so each sphere's forward loop lies about `sqrt(ρ² - r²)` ahead.
    /// A forward loop is accepted under the same rules as a sweep step (one loop ahead,
    /// on free faces, closed, not much longer); otherwise `ρ` is halved towards `r`.
    fn refine_end(
        &mut self,
        current: &mut Loop,
        sections: &mut Vec<Section>,
        radius: f64,
        tube: u32,
        dir: u8,
        marked: &mut Vec<u32>,
    ) -> Result<()> {
        let mesh_arc = Arc::clone(&self.mesh);
        let mesh = &*mesh_arc;
        let mut level = 1;
        let mut guard = 0;
        while level <= self.params.end_refinements && guard < self.params.max_steps {
            guard += 1;
            let r = current.radius;
            let rho = r + (radius - r) / f64::powi(2.0, level as i32);
            if !(rho > r && rho < radius) {
                break;
            }
            let seeds = loop_seeds(mesh, current);
            let b = bubble::bubble(mesh, &mut self.scratch, current.barycentre, rho, &seeds)?;
            let mut ahead: Vec<Loop> = Vec::new();
            let mut blocked = false;
            for l in b.loops {
                match self.class_of(&l, tube, dir) {
                    LoopClass::Back => {}
                    LoopClass::Free => ahead.push(l),
                    _ => blocked = true,
                }
            }
            let ok = !blocked
                && ahead.len() == 1
                && ahead[0].closed
                && ahead[0].length <= self.params.growth_factor * current.length
                && ahead[0].length <= self.max_loop(radius);
            if !ok {
                level += 1;
                continue;
            }
            let faces = component_faces(mesh, &b.vertices);
            if self.mark(&faces, tube, dir, marked) == 0 {
                level += 1;
                continue;
            }
            let Some(next) = ahead.pop() else { break };
            *current = next;
            sections.push(Section {
                lp: current.clone(),
                is_medial: false,
            });
        }
        Ok(())
    }

    /// Bodies, labels and the shape graph.
    pub fn finish(self) -> Analysis {
        let mesh_arc = Arc::clone(&self.mesh);
        let mesh = &*mesh_arc;
        let nf = mesh.n_faces();
        let face_tube = self.owner;
        let mut face_body = vec![NONE; nf];
        let mut n_bodies = 0u32;
        for f0 in 0..nf {
            if face_tube[f0] != NONE || face_body[f0] != NONE {
                continue;
            }
            face_body[f0] = n_bodies;
            let mut stack = vec![f0 as u32];
            while let Some(f) = stack.pop() {
                for k in 0..3 {
                    let t = mesh.twin[(3 * f + k) as usize];
                    if t == NONE {
                        continue;
                    }
                    let g = face_of(t) as usize;
                    if face_tube[g] == NONE && face_body[g] == NONE {
                        face_body[g] = n_bodies;
                        stack.push(g as u32);
                    }
                }
            }
            n_bodies += 1;
        }
        let graph = self
            .tubes
            .iter()
            .enumerate()
            .map(|(ti, t)| {
                let end_nb = |e: usize| -> Neighbour {
                    match t.ends[e] {
                        EndKind::Cap => return Neighbour::Cap,
                        EndKind::Joined => return Neighbour::Itself,
                        _ => {}
                    }
                    let sec = if e == 0 {
                        t.sections.first()
                    } else {
                        t.sections.last()
                    };
                    let Some(sec) = sec else {
                        return Neighbour::Nothing;
                    };
                    let mut votes: HashMap<Neighbour, usize> = HashMap::new();
                    for &f in &sec.lp.faces {
                        for k in 0..3 {
                            let tw = mesh.twin[(3 * f + k) as usize];
                            if tw == NONE {
                                continue;
                            }
                            let g = face_of(tw) as usize;
                            let nb = if face_tube[g] == NONE {
                                Neighbour::Body(face_body[g])
                            } else if face_tube[g] as usize != ti {
                                Neighbour::Tube(face_tube[g])
                            } else {
                                continue;
                            };
                            *votes.entry(nb).or_insert(0) += 1;
                        }
                    }
                    votes
                        .into_iter()
                        .max_by(|a, b| a.1.cmp(&b.1).then(nb_key(&b.0).cmp(&nb_key(&a.0))))
                        .map_or(Neighbour::Nothing, |(k, _)| k)
                };
                [end_nb(0), end_nb(1)]
            })
            .collect();
        let mut seen = vec![false; nf];
        let dropped_faces = self
            .dropped
            .into_iter()
            .map(|fs| {
                fs.into_iter()
                    .filter(|&f| {
                        let free = face_tube[f as usize] == NONE && !seen[f as usize];
                        seen[f as usize] = true;
                        free
                    })
                    .collect::<Vec<u32>>()
            })
            .filter(|fs| !fs.is_empty())
            .collect();
        Analysis {
            tubes: self.tubes,
            face_tube,
            face_body,
            face_is_cap: self.cap,
            n_bodies: n_bodies as usize,
            graph,
            stats: self.stats,
            dropped_faces,
        }
    }
}

impl std::hash::Hash for Neighbour {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        nb_key(self).hash(state);
    }
}

fn nb_key(n: &Neighbour) -> (u8, u32) {
    match *n {
        Neighbour::Body(b) => (0, b),
        Neighbour::Tube(t) => (1, t),
        Neighbour::Cap => (2, 0),
        Neighbour::Itself => (3, 0),
        Neighbour::Nothing => (4, 0),
    }
}

/// Run Plumber at every radius (sorted ascending) and finish.
pub fn analyze(mesh: Arc<Mesh>, radii: &[f64], params: PlumberParams) -> Result<Analysis> {
    let mut sorted: Vec<f64> = radii.to_vec();
    for &r in &sorted {
        if !(r.is_finite() && r > 0.0) {
            return Err(CoreError::BadRadius(r));
        }
    }
    sorted.sort_by(|a, b| a.total_cmp(b));
    let mut p = Plumber::new(mesh, params)?;
    for (i, &r) in sorted.iter().enumerate() {
        p.run_scale(r, i)?;
    }
    Ok(p.finish())
}

/// Both ends of a loop's crossing edges: the seeds of the next bubble grown from it.
fn loop_seeds(mesh: &Mesh, lp: &Loop) -> Vec<u32> {
    lp.half_edges
        .iter()
        .flat_map(|&h| {
            let (a, b) = mesh.he(h);
            [a, b]
        })
        .collect()
}

/// Greedy cover: walk the vertices in index order and keep each one not yet within
/// `spacing` (Euclidean, reached along edges) of a kept one. Deterministic.
fn sample_vertices(mesh: &Mesh, eligible: &[bool], spacing: f64) -> Vec<u32> {
    let n = mesh.n_vertices();
    let s2 = spacing * spacing;
    let mut covered = vec![false; n];
    let mut samples = Vec::new();
    let mut queue: Vec<u32> = Vec::new();
    for v in 0..n as u32 {
        if covered[v as usize] || !eligible[v as usize] {
            continue;
        }
        samples.push(v);
        covered[v as usize] = true;
        let c = mesh.pos(v);
        queue.clear();
        queue.push(v);
        let mut head = 0;
        while head < queue.len() {
            let u = queue[head];
            head += 1;
            for &w in mesh.neighbours(u) {
                if !covered[w as usize]
                    && eligible[w as usize]
                    && crate::geom::dist2(mesh.pos(w), c) < s2
                {
                    covered[w as usize] = true;
                    queue.push(w);
                }
            }
        }
    }
    samples
}

/// For every eligible vertex, the index (into `sources`) of the nearest source along
/// edges through eligible vertices (Dijkstra), or `None` when none is reachable.
fn nearest_source(mesh: &Mesh, eligible: &[bool], sources: &[u32]) -> Vec<Option<usize>> {
    let n = mesh.n_vertices();
    let mut best = vec![f64::INFINITY; n];
    let mut owner: Vec<Option<usize>> = vec![None; n];
    let mut heap = BinaryHeap::new();
    for (k, &v) in sources.iter().enumerate() {
        best[v as usize] = 0.0;
        owner[v as usize] = Some(k);
        heap.push(HeapItem(0.0, v as usize));
    }
    while let Some(HeapItem(d, u)) = heap.pop() {
        if d > best[u] {
            continue;
        }
        for &w in mesh.neighbours(u as u32) {
            let wi = w as usize;
            if !eligible[wi] {
                continue;
            }
            let nd = d + dist(mesh.positions[u], mesh.positions[wi]);
            if nd < best[wi] {
                best[wi] = nd;
                owner[wi] = owner[u];
                heap.push(HeapItem(nd, wi));
            }
        }
    }
    owner
}

enum Grown {
    Tube,
    NoMedial,
    TooShort,
    Flat,
}

/// How much longer than wide a loop is: the square root of the ratio of the two largest
/// eigenvalues of its points' covariance (1 for a circle, `a / b` for an ellipse).
fn loop_aspect(points: &[V3]) -> f64 {
    let n = points.len();
    if n < 3 {
        return f64::INFINITY;
    }
    let mut c = [0.0; 3];
    for p in points {
        for k in 0..3 {
            c[k] += p[k] / n as f64;
        }
    }
    let mut m = [[0.0; 3]; 3];
    for p in points {
        let d = crate::geom::sub(*p, c);
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += d[i] * d[j] / n as f64;
            }
        }
    }
    let e = sym3_eigenvalues(m);
    if e[1] > 0.0 {
        (e[2] / e[1]).sqrt()
    } else {
        f64::INFINITY
    }
}

/// Eigenvalues of a symmetric 3 x 3 matrix, ascending (the trigonometric closed form).
fn sym3_eigenvalues(m: [[f64; 3]; 3]) -> [f64; 3] {
    let p1 = m[0][1].powi(2) + m[0][2].powi(2) + m[1][2].powi(2);
    let q = (m[0][0] + m[1][1] + m[2][2]) / 3.0;
    if p1 == 0.0 {
        let mut d = [m[0][0], m[1][1], m[2][2]];
        d.sort_by(|a, b| a.total_cmp(b));
        return d;
    }
    let p2 = (m[0][0] - q).powi(2) + (m[1][1] - q).powi(2) + (m[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let mut b = m;
    for (i, row) in b.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (*v - if i == j { q } else { 0.0 }) / p;
        }
    }
    let det = b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1])
        - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]);
    let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let hi = q + 2.0 * p * phi.cos();
    let lo = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    [lo, 3.0 * q - hi - lo, hi]
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let k = v.len() / 2;
    if v.len() % 2 == 1 {
        v[k]
    } else {
        0.5 * (v[k - 1] + v[k])
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LoopClass {
    Free,
    Back,
    Joined,
    Other(u32),
}

#[derive(PartialEq)]
struct HeapItem(f64, usize);
impl Eq for HeapItem {}
impl PartialOrd for HeapItem {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for HeapItem {
    // Min-heap on distance.
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

/// Sanity: `V3` is used in the public API through [`Loop`].
pub type Point = V3;

#[cfg(test)]
mod tests {
    use super::*;

    /// A capped cylinder of radius 1 and length 20 along z: one protrusion at R = 3,
    /// capped at both ends, with sections of radius 1 centred on the axis.
    #[test]
    fn cylinder_is_one_capped_tube() {
        let mesh = Arc::new(crate::bubble::tests::cylinder(1.0, 20.0, 48, 160));
        let a = analyze(Arc::clone(&mesh), &[3.0], PlumberParams::default()).unwrap();
        assert_eq!(a.tubes.len(), 1);
        let t = &a.tubes[0];
        assert_eq!(t.ends, [EndKind::Cap, EndKind::Cap]);
        assert!(t.convexity > 0.9);
        let mid: Vec<&Section> = t
            .sections
            .iter()
            .filter(|s| (s.lp.barycentre[2] - 10.0).abs() < 7.0)
            .collect();
        assert!(mid.len() >= 3);
        for s in mid {
            assert!((s.lp.radius - 1.0).abs() < 0.01, "{}", s.lp.radius);
            assert!(s.lp.barycentre[0].abs() < 0.01 && s.lp.barycentre[1].abs() < 0.01);
        }
        // Every face belongs to the tube: no body is left.
        assert_eq!(a.n_bodies, 0);
        assert!(a.face_tube.iter().all(|&f| f == 0));
    }

    /// The loop aspect is 1 for a circle and a / b for an ellipse.
    #[test]
    fn loop_aspect_of_circle_and_ellipse() {
        let ring = |a: f64, b: f64| -> Vec<V3> {
            (0..64)
                .map(|k| {
                    let t = k as f64 * std::f64::consts::TAU / 64.0;
                    [a * t.cos() + 1.0, 2.0, b * t.sin() - 3.0]
                })
                .collect()
        };
        assert!((loop_aspect(&ring(1.0, 1.0)) - 1.0).abs() < 1e-6);
        assert!((loop_aspect(&ring(4.0, 1.0)) - 4.0).abs() < 1e-6);
        let e = sym3_eigenvalues([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]]);
        for (got, want) in e.iter().zip([1.0, 3.0, 5.0]) {
            assert!((got - want).abs() < 1e-12, "{e:?}");
        }
    }

    #[test]
    fn sphere_like_octahedron_has_no_tube_and_bad_params_fail() {
        let mesh = Arc::new(crate::mesh::tests::octahedron());
        let a = analyze(Arc::clone(&mesh), &[0.5, 1.0], PlumberParams::default()).unwrap();
        assert!(a.tubes.is_empty());
        assert_eq!(a.n_bodies, 1);
        let bad = PlumberParams {
            growth_factor: 0.5,
            ..PlumberParams::default()
        };
        assert_eq!(
            analyze(Arc::clone(&mesh), &[1.0], bad)
                .err()
                .map(|e| e.to_string())
                .as_deref(),
            Some("PlumberParams.growth_factor = 0.5 is out of range: expected >= 1")
        );
        assert_eq!(
            analyze(mesh, &[-1.0], PlumberParams::default()).err(),
            Some(CoreError::BadRadius(-1.0))
        );
    }

    #[test]
    fn every_field_is_checked_with_its_range() {
        assert_eq!(PlumberParams::default().validate(), Ok(()));
        let msg = |name: &str, v: f64| PlumberParams::check(name, v).unwrap_err().to_string();
        assert_eq!(
            msg("max_loop_factor", 0.0),
            "PlumberParams.max_loop_factor = 0.0 is out of range: expected > 0"
        );
        assert_eq!(
            msg("seed_loop_ratio", f64::NAN),
            "PlumberParams.seed_loop_ratio = NaN is out of range: expected >= 1"
        );
        assert_eq!(
            msg("min_seed_cluster", 0.0),
            "PlumberParams.min_seed_cluster = 0 is out of range: expected an integer >= 1"
        );
        assert_eq!(
            msg("max_steps", 2.5),
            "PlumberParams.max_steps = 2.5 is out of range: expected an integer >= 1"
        );
        assert_eq!(
            msg("min_length_factor", f64::NEG_INFINITY),
            "PlumberParams.min_length_factor = -inf is out of range: expected >= 0"
        );
        assert_eq!(
            msg("sample_spacing_factor", 1.5),
            "PlumberParams.sample_spacing_factor = 1.5 is out of range: expected in [0, 1]"
        );
        assert_eq!(
            msg("end_refinements", -1.0),
            "PlumberParams.end_refinements = -1 is out of range: expected an integer >= 0"
        );
        assert_eq!(msg("growth", 1.0), "PlumberParams has no field \"growth\"");
        let p = PlumberParams::default();
        assert_eq!(PlumberParams::from_fields(p.fields()), Ok(p.clone()));
        let mut pairs = p.fields().to_vec();
        pairs.retain(|(n, _)| *n != "max_steps");
        assert_eq!(
            PlumberParams::from_fields(pairs).map_err(|e| e.to_string()),
            Err("PlumberParams.max_steps is missing".to_owned())
        );
        assert_eq!(
            PlumberParams::from_fields([("min_seed_cluster", 7.0), ("min_seed_cluster", -1.0)])
                .map_err(|e| e.to_string()),
            Err(
                "PlumberParams.min_seed_cluster = -1 is out of range: expected an integer >= 1"
                    .to_owned()
            )
        );
        // The edges of each range are accepted.
        for (name, v) in [
            ("seed_loop_ratio", 1.0),
            ("growth_factor", 1.0),
            ("min_length_factor", 0.0),
            ("sample_spacing_factor", 0.0),
            ("sample_spacing_factor", 1.0),
            ("end_refinements", 0.0),
            ("min_seed_cluster", 1.0),
        ] {
            assert_eq!(PlumberParams::check(name, v), Ok(()), "{name} = {v}");
        }
    }

    #[test]
    fn words_are_the_variants_in_order() {
        let ends = [
            EndKind::Cap,
            EndKind::Body,
            EndKind::Wide,
            EndKind::Bifurcation,
            EndKind::Tube(3),
            EndKind::Joined,
            EndKind::Open,
            EndKind::Stalled,
        ];
        assert_eq!(ends.map(EndKind::as_str), EndKind::WORDS);
        assert_eq!(ends.map(EndKind::tube)[4], Some(3));
        let neighbours = [
            Neighbour::Body(1),
            Neighbour::Tube(2),
            Neighbour::Cap,
            Neighbour::Itself,
            Neighbour::Nothing,
        ];
        assert_eq!(neighbours.map(Neighbour::as_str), Neighbour::WORDS);
        assert_eq!(
            neighbours.map(Neighbour::id),
            [Some(1), Some(2), None, None, None]
        );
    }
}
