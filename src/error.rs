//! The error type of the root crate.

use std::path::PathBuf;

/// Everything that can go wrong in the renderer, the expression files and the pipeline.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The face model or its simulation failed.
    #[error(transparent)]
    Tissue(#[from] myoface_tissue::TissueError),
    /// A GPU operation failed.
    #[error("GPU: {0}")]
    Gpu(String),
    /// An option or input value is out of its range.
    #[error("{0}")]
    InvalidInput(String),
    /// An expression weight file could not be read or is malformed.
    #[error("expression file {path}: {detail}")]
    ExpressionFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

/// Result with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
