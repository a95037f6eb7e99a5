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
    /// A blob file that cb-core does not accept.
    #[error("{} {what}", path.display())]
    BlobFile {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong (`is not a readable blob`, `does not load in cb-core`).
        what: &'static str,
        /// cb-core's reason.
        #[source]
        source: cb_core::Error,
    },
    /// A name (method, distraction, data set, ...) that is not one of the
    /// known ones.
    #[error("unknown {kind} {name:?} (expected one of: {expected})")]
    UnknownName {
        /// What kind of name.
        kind: &'static str,
        /// The name given.
        name: String,
        /// The names accepted.
        expected: String,
    },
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
    /// A setting (flag, TOML key, experiment option) is out of range or
    /// inconsistent with another.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A settings file is not valid TOML for its type.
    #[error("{path}: {reason}")]
    SettingsFile {
        /// The file.
        path: std::path::PathBuf,
        /// The parser's or the validation's message.
        reason: String,
    },
    /// Settings could not be written as TOML.
    #[error("writing settings as TOML: {0}")]
    TomlWrite(#[from] toml::ser::Error),
    /// Settings text is not valid TOML for its type.
    #[error("settings: {0}")]
    TomlRead(#[from] toml::de::Error),
    /// The network's architecture cannot do what is asked of it (train a
    /// compressor without a latent head, a channel count the data lacks, a
    /// shape cb-core cannot hold).
    #[error("architecture: {0}")]
    Architecture(String),
    /// Input of the wrong size or shape reached a computation (images that
    /// are not whole frames, labels and images that differ in count).
    #[error("input of the wrong shape: {0}")]
    InputShape(String),
    /// A label is outside the classes the model predicts.
    #[error("label {label} is not one of the {classes} classes")]
    Label {
        /// The label.
        label: u8,
        /// The number of classes.
        classes: usize,
    },
    /// The data lack what the experiment needs (no test image of a class, no
    /// donor image for a distraction).
    #[error("not enough data: {0}")]
    MissingData(String),
    /// A checkpoint does not fit the run that would continue from it.
    #[error("cannot resume: {0}")]
    Resume(String),
    /// An output folder cannot be used as asked (another run's settings in
    /// it, nothing to report, no folder name).
    #[error("{}: {reason}", path.display())]
    OutputFolder {
        /// The folder.
        path: std::path::PathBuf,
        /// Why.
        reason: String,
    },
    /// One run of an experiment failed.
    #[error("run {name}")]
    Run {
        /// The run's name.
        name: String,
        /// What failed.
        #[source]
        source: Box<TrainError>,
    },
    /// A command's own check of its result failed (novelty-demo's rare
    /// digit not scoring above the common one); the result is still written.
    #[error("check failed: {0}")]
    CheckFailed(String),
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
    /// A quantity that must be finite is not (NaN or infinite), e.g. an
    /// exploration bonus: the model diverged or was fed broken input.
    #[error("the {what} is not finite ({at})")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
        /// Where it was found.
        at: String,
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
