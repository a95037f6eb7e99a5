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
    /// A file could not be read or written. (The I/O error is part of the
    /// message, not a separate cause, so a printed chain names it once.)
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        error: std::io::Error,
    },
    /// An I/O error whose message already names its file (from
    /// `cb_blob::fileio`).
    #[error("{0}")]
    File(std::io::Error),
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
    /// Training produced a non-finite loss: the settings (learning rate,
    /// beta) make it diverge.
    #[error(
        "training diverged at step {step}: the {what} is not finite (lower the learning rate or beta)"
    )]
    Diverged {
        /// The optimiser step.
        step: u64,
        /// Which quantity.
        what: &'static str,
    },
    /// The settings would need more memory than allowed.
    #[error(
        "the settings need about {needed_mib} MiB ({what}), more than the limit of {limit_mib} MiB (raise it with --max-memory-mib)"
    )]
    TooMuchMemory {
        /// Estimated need.
        needed_mib: u64,
        /// The limit.
        limit_mib: u64,
        /// What dominates the estimate.
        what: String,
    },
    /// The Treasure Hunt world rejected a setting or an input.
    #[error("world: {0}")]
    World(#[from] treasure_hunt::WorldError),
    /// Another process holds the output folder.
    #[error(
        "{path} is in use by another cb-train process (lock file {lock}); wait for it or choose another --out"
    )]
    Locked {
        /// The folder.
        path: std::path::PathBuf,
        /// The lock file.
        lock: std::path::PathBuf,
    },
    /// A broken invariant inside the trainer (a bug).
    #[error("internal error: {0}")]
    Internal(&'static str),
}

impl TrainError {
    /// Wrap an I/O error with the path it concerns.
    pub fn io(path: impl Into<std::path::PathBuf>, error: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            error,
        }
    }
}
