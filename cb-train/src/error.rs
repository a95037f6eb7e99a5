//! The trainer's error type.

/// Everything that can fail in training, export and the experiments.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// cb-core rejected an architecture or a blob.
    #[error("cb-core: {0}")]
    Core(#[from] cb_core::Error),
    /// Writing or reading a blob failed.
    #[error(transparent)]
    Blob(#[from] cb_blob::BlobError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// A data file is malformed.
    #[error("{path}: {reason}")]
    Data {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A checkpoint could not be saved or loaded.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// The checkpoint folder.
        path: std::path::PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A configuration value is out of range.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A broken invariant inside the trainer (a bug).
    #[error("internal error: {0}")]
    Internal(&'static str),
}

impl TrainError {
    /// Wrap an I/O error with the path it concerns.
    pub fn io(path: impl Into<std::path::PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
