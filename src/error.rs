//! The engine's one error type. Each variant says what is wrong and how to fix it; the Python
//! bindings map each variant to its own exception class (`src/python/exceptions.rs`).

use thiserror::Error;

/// Everything the engine can report about its input. No input reaches a panic.
#[derive(Debug, Error)]
pub enum Error {
    /// A mesh or collider whose geometry cannot be used.
    #[error("{name}: {problem}")]
    Geometry { name: String, problem: String },
    /// A texture that cannot be read or sampled.
    #[error("texture '{path}': {problem}")]
    Texture { path: String, problem: String },
    /// A parameter out of its documented range.
    #[error("{name}: {problem}")]
    Parameter { name: String, problem: String },
    /// Arrays or indices that do not match the scene (`step`'s inputs, a mesh or collider
    /// index): a bug in the caller, not bad input, since the Python package checks every
    /// input's shape against its prim first. Python raises `skintouch.InternalError` for it.
    #[error("{name}: {problem}")]
    Shape { name: String, problem: String },
}

impl Error {
    pub(crate) fn geometry(name: &str, problem: impl Into<String>) -> Self {
        Error::Geometry { name: name.to_owned(), problem: problem.into() }
    }
    pub(crate) fn parameter(name: &str, problem: impl Into<String>) -> Self {
        Error::Parameter { name: name.to_owned(), problem: problem.into() }
    }
    pub(crate) fn shape(name: &str, problem: impl Into<String>) -> Self {
        Error::Shape { name: name.to_owned(), problem: problem.into() }
    }
}

/// The engine's result type.
pub type Result<T> = std::result::Result<T, Error>;
