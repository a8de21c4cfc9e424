//! What can go wrong with a network, its files and its inputs.

use std::path::PathBuf;

/// An error of the network crate. Every variant names what is wrong and, for files, where.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MlpError {
    /// Training ran away: the loss stopped being a finite number, or grew a million times past
    /// what predicting the mean would score.
    #[error(
        "training diverged at epoch {epoch}: the training loss is {loss:e}; a learning rate below {learning_rate:e} may help"
    )]
    Diverged {
        /// The epoch (1-based) whose loss was not finite.
        epoch: usize,
        /// That loss.
        loss: f64,
        /// The learning rate the run started with.
        learning_rate: f64,
    },
    /// The weight file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The file is not a readable safetensors file (truncated, corrupt header, bad offsets).
    #[error("{origin}: not a valid safetensors file ({detail}); was it truncated or overwritten?")]
    NotSafetensors {
        /// Where the bytes came from (a path, or a description).
        origin: String,
        /// What the safetensors reader reported.
        detail: String,
    },
    /// A tensor the network needs is not in the file.
    #[error(
        "{origin}: tensor `{name}` is missing (a myoface network has layers.0 to layers.4, each a weight and a bias)"
    )]
    MissingTensor {
        /// Where the bytes came from.
        origin: String,
        /// The tensor's name.
        name: String,
    },
    /// The file holds a tensor that is not part of the network.
    #[error(
        "{origin}: unexpected tensor `{name}`: a myoface network holds only layers.0 to layers.4 (weight and bias)"
    )]
    UnexpectedTensor {
        /// Where the bytes came from.
        origin: String,
        /// The tensor's name.
        name: String,
    },
    /// A tensor has the wrong element type.
    #[error(
        "{origin}: tensor `{name}` is {found}, expected F32 (in numpy: arr.astype(np.float32))"
    )]
    WrongDtype {
        /// Where the bytes came from.
        origin: String,
        /// The tensor's name.
        name: String,
        /// The type found.
        found: String,
    },
    /// A tensor has the wrong shape.
    #[error("{origin}: tensor `{name}` has shape {found:?}, expected {expected:?}")]
    WrongShape {
        /// Where the bytes came from.
        origin: String,
        /// The tensor's name.
        name: String,
        /// The shape found.
        found: Vec<usize>,
        /// The shape the architecture needs.
        expected: Vec<usize>,
    },
    /// A weight or bias is NaN or infinite.
    #[error("{origin}: tensor `{name}` element {index} is {value} (weights must be finite)")]
    NonFiniteWeight {
        /// Where the bytes came from.
        origin: String,
        /// The tensor's name.
        name: String,
        /// Flat index of the element.
        index: usize,
        /// The value.
        value: f32,
    },
    /// The metadata is missing an entry or an entry is malformed.
    #[error("{origin}: metadata `{key}`: {problem}")]
    BadMetadata {
        /// Where the bytes came from.
        origin: String,
        /// The metadata key.
        key: String,
        /// What is wrong with it.
        problem: String,
    },
    /// An input value is NaN or infinite.
    #[error("input {sample}, {au}: {value} is not a finite AU intensity")]
    NonFiniteInput {
        /// Index of the sample (frame) in the batch; 0 for a single input.
        sample: usize,
        /// The action unit.
        au: &'static str,
        /// The value.
        value: f32,
    },
    /// The network's output is NaN or infinite for a finite input: its weights overflow `f32`
    /// there (the outputs written are not to be used).
    #[error(
        "sample {sample}, output {output}: the network gave {value}; its weights overflow f32 \
         for this input"
    )]
    NonFiniteOutput {
        /// Index of the sample in the batch; 0 for a single input.
        sample: usize,
        /// The output's name.
        output: String,
        /// The value.
        value: f32,
    },
    /// A buffer's length does not fit the number of samples.
    #[error("{what}: length {found} is not a multiple of {per_sample} (values per sample)")]
    BadLength {
        /// Which buffer.
        what: &'static str,
        /// Its length.
        found: usize,
        /// Values per sample.
        per_sample: usize,
    },
    /// Input and output buffers hold different numbers of samples.
    #[error("inputs hold {inputs} samples but outputs have room for {outputs}")]
    SampleCountMismatch {
        /// Samples in the input buffer.
        inputs: usize,
        /// Samples the output buffer holds.
        outputs: usize,
    },
    /// A training run's settings are out of range, or too few pairs are given.
    #[error("invalid training settings: {0}")]
    InvalidTrainingSettings(String),
    /// Network parts given in memory do not fit the architecture.
    #[error("invalid network: {0}")]
    InvalidNetwork(String),
}
