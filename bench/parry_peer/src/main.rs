//! Segment–segment distance peers, timed on the same pairs.
//!
//! Usage: `parry_peer PAIRS.bin OUT_PREFIX REPEATS`
//!
//! `PAIRS.bin` holds n pairs of segments as little-endian f64, 12 per pair:
//! p0, p1, q0, q1 (xyz each). For each implementation the binary writes the n
//! distances to `OUT_PREFIX.<name>.bin` (little-endian f64) and prints one JSON line
//! with the best-of-`REPEATS` time per query in nanoseconds:
//!
//! - `ours`: `handhold_core::capsule::segment_distances` (Eberly's ComputeRobust);
//! - `parry_seg`: parry's `closest_points_segment_segment_with_locations_nD`
//!   (Ericson), then the norm of the difference of the two points;
//! - `parry_gjk`: parry's `query::distance` on two radius-0 capsules (GJK).

use std::hint::black_box;
use std::time::Instant;

use handhold_core::capsule::{self, SegDist};
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query;
use parry3d_f64::shape::{Capsule, Segment};

type V3 = [f64; 3];

fn fail(msg: String) -> ! {
    eprintln!("parry_peer: {msg}");
    std::process::exit(2)
}

fn read_pairs(path: &str) -> Vec<[V3; 4]> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| fail(format!("cannot read {path}: {e}")));
    if !bytes.len().is_multiple_of(96) {
        fail(format!(
            "{path}: {} bytes is not a whole number of 96-byte pairs",
            bytes.len()
        ));
    }
    let vals: Vec<f64> = bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
        .collect();
    vals.chunks_exact(12)
        .map(|c| {
            [
                [c[0], c[1], c[2]],
                [c[3], c[4], c[5]],
                [c[6], c[7], c[8]],
                [c[9], c[10], c[11]],
            ]
        })
        .collect()
}

fn write_f64(path: &str, v: &[f64]) {
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap_or_else(|e| fail(format!("cannot write {path}: {e}")));
}

/// Best of `repeats` runs of `f`, in ns per query.
fn time(repeats: usize, n: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best * 1e9 / n.max(1) as f64
}

fn v(p: V3) -> Vector {
    Vector::new(p[0], p[1], p[2])
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        fail("usage: parry_peer PAIRS.bin OUT_PREFIX REPEATS".to_owned());
    }
    let pairs = read_pairs(&args[1]);
    let prefix = &args[2];
    let repeats: usize = args[3]
        .parse()
        .unwrap_or_else(|e| fail(format!("REPEATS {:?}: {e}", args[3])));
    let n = pairs.len();

    // Ours, on the layout the Python binding hands to the core.
    let sa: Vec<[V3; 2]> = pairs.iter().map(|p| [p[0], p[1]]).collect();
    let sb: Vec<[V3; 2]> = pairs.iter().map(|p| [p[2], p[3]]).collect();
    let mut out = vec![SegDist::default(); n];
    let ours_ns = time(repeats, n, || {
        capsule::segment_distances(black_box(&sa), black_box(&sb), &mut out)
            .unwrap_or_else(|e| fail(e.to_string()));
        black_box(&out);
    });
    let ours: Vec<f64> = out.iter().map(|r| r.distance).collect();

    // parry segment–segment.
    let segs: Vec<(Segment, Segment)> = pairs
        .iter()
        .map(|p| {
            (
                Segment::new(v(p[0]), v(p[1])),
                Segment::new(v(p[2]), v(p[3])),
            )
        })
        .collect();
    let mut seg = vec![0.0; n];
    let parry_seg_ns = time(repeats, n, || {
        for (o, (s1, s2)) in seg.iter_mut().zip(black_box(&segs)) {
            let (l1, l2) = query::details::closest_points_segment_segment_with_locations_nD(
                (&s1.a, &s1.b),
                (&s2.a, &s2.b),
            );
            *o = (s1.point_at(&l1) - s2.point_at(&l2)).length();
        }
        black_box(&seg);
    });

    // parry capsule–capsule through the dispatcher (GJK), radius 0.
    let caps: Vec<(Capsule, Capsule)> = pairs
        .iter()
        .map(|p| {
            (
                Capsule::new(v(p[0]), v(p[1]), 0.0),
                Capsule::new(v(p[2]), v(p[3]), 0.0),
            )
        })
        .collect();
    let id = Pose::IDENTITY;
    let mut gjk = vec![0.0; n];
    let mut unsupported = 0usize;
    let parry_gjk_ns = time(repeats, n, || {
        unsupported = 0;
        for (o, (c1, c2)) in gjk.iter_mut().zip(black_box(&caps)) {
            *o = match query::distance(&id, c1, &id, c2) {
                Ok(d) => d.distance,
                Err(_) => {
                    unsupported += 1;
                    f64::NAN
                }
            };
        }
        black_box(&gjk);
    });

    write_f64(&format!("{prefix}.ours.bin"), &ours);
    write_f64(&format!("{prefix}.parry_seg.bin"), &seg);
    write_f64(&format!("{prefix}.parry_gjk.bin"), &gjk);
    println!(
        "{{\"n\": {n}, \"ours_ns\": {ours_ns:.3}, \"parry_seg_ns\": {parry_seg_ns:.3}, \
         \"parry_gjk_ns\": {parry_gjk_ns:.3}, \"parry_gjk_unsupported\": {unsupported}}}"
    );
}
