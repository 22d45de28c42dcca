#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
//! Handhold's numerical core, in pure Rust with no knowledge of Python.
//!
//! - [`mesh`]: triangle-mesh topology (half-edges, twins, vertex stars) and validation.
//! - [`bubble`]: the intersection of a sphere with the surface, restricted to the
//!   connected component that contains the seed, and its boundary loops.
//! - [`plumber`]: Plumber's seeds, medial loops, sweeps, tubes, caps, bodies and graph.
//! - [`bvh`]: exact point-to-mesh distances and inside tests; [`sdf`]: the object's
//!   signed distance field on a grid, built from them with a bounded number of nodes.
//! - [`ik`]: analytic 7-DOF arm inverse kinematics (Tolani, Goswami & Badler), batched;
//!   [`clearance`]: the elbow swivel that keeps a solved arm out of the body.
//! - [`kinematics`]: forward kinematics of many skeletons at once (the humans' bodies).
//! - [`merge_tree`]: the merge tree of a function's superlevel sets (body splitting).
//! - [`parts`]: kernels of the passes after the sweep (face adjacency and components,
//!   genus, plane sections, long-edge refinement); [`body_split`]: the body split's
//!   candidate parts, its balls round a tip and a tube's girth profile.

pub mod body_split;
pub mod bubble;
pub mod bvh;
pub mod capsule;
pub mod clearance;
pub mod error;
pub mod geom;
pub mod grasp;
pub mod hand;
pub mod ik;
pub mod kinematics;
pub mod merge_tree;
pub mod mesh;
pub mod parts;
pub mod plumber;
pub mod sdf;

pub use error::{CoreError, Result};
