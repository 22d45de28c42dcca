//! Errors of the numerical core. Every variant says what was wrong and where.

use thiserror::Error;

/// Everything the core can refuse. The Python binding turns each into a `ValueError`
/// (or a subclass) with the same message.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CoreError {
    #[error("the mesh has no faces")]
    EmptyMesh,
    #[error("face {face} refers to vertex {index}, but the mesh has only {n_vertices} vertices")]
    FaceIndexOutOfRange {
        face: usize,
        index: u64,
        n_vertices: usize,
    },
    #[error("vertex {vertex} has a non-finite coordinate ({x}, {y}, {z})")]
    NonFiniteVertex {
        vertex: usize,
        x: f64,
        y: f64,
        z: f64,
    },
    #[error("vertex {vertex} does not exist: the mesh has {n_vertices} vertices")]
    NoSuchVertex { vertex: usize, n_vertices: usize },
    #[error("radius must be a positive finite number of mesh units, got {0}")]
    BadRadius(f64),
    #[error("bubble centre ({0}, {1}, {2}) is not finite")]
    BadCentre(f64, f64, f64),
    #[error("parameter {name} = {value} is out of range: {expected}")]
    BadParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("PlumberParams.{name} = {value} is out of range: expected {expected}")]
    BadPlumberParameter {
        name: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error("PlumberParams has no field {0:?}")]
    UnknownPlumberParameter(String),
    #[error("PlumberParams.{0} is missing")]
    MissingPlumberParameter(&'static str),
    #[error("the mesh has {count} vertices but vertex indices are 32-bit: at most {max}")]
    TooLarge { count: usize, max: usize },
}

pub type Result<T> = std::result::Result<T, CoreError>;
