//! # myoface-mlp
//!
//! The network of design section 7 that turns 17 action-unit intensities into the 56 muscle and
//! jaw values that drive the face: 17 inputs, four hidden layers of 100 ReLU units, 56 linear
//! outputs (37,300 weights and 456 biases).
//!
//! - [`Network`]: hand-written inference, single ([`Network::infer`]) and batched
//!   ([`Network::infer_batch`] on one core, [`Network::infer_batch_parallel`] on all cores).
//!   No ML framework: each layer is a register-blocked loop over a padded, transposed weight
//!   layout that the compiler vectorises.
//! - Weight files: safetensors with plain `f32` arrays `layers.{k}.weight` (`[out, in]`) and
//!   `layers.{k}.bias` (`[out]`), `k = 0..=4`, and JSON strings in the metadata for the input
//!   order, the output names and the AU normalisation ([`Network::save`], [`Network::load`]).
//!   `python/myoface_mlp.py` in this crate reads and writes the same files with numpy alone.
//! - Normalisation: [`AuNormalization`] (per-AU range, mean and standard deviation of the
//!   training set, stored in the file and applied by the network, which holds each input to its
//!   training range) and [`normalize_sequence`] (min-max of each
//!   AU over all frames of one sequence, applied by the caller before the network).
//! - The trainer, behind the cargo feature `train`: [`train::train`] (MSE, Adam, mini-batches,
//!   a validation split, deterministic for a seed), the pairs CSV reader and the loss curve as
//!   CSV and PNG.
//!
//! Outputs are the network's linear outputs, not clamped: the caller clamps them to the
//! activation range of the face (`[0, 1]`), so that a trained network's small overshoots are
//! visible to whoever evaluates it.

mod error;
mod kernel;
mod network;
mod normalize;
mod weights_file;

#[cfg(feature = "train")]
pub mod train;

pub use error::MlpError;
pub use network::{LayerWeights, Network};
pub use normalize::{AuNormalization, normalize_sequence};

/// Number of network inputs: the 17 action units.
pub const AU_COUNT: usize = 17;

/// The action units the network reads, in input order (OpenFace's intensity AUs).
pub const AU_NAMES: [&str; AU_COUNT] = [
    "AU01", "AU02", "AU04", "AU05", "AU06", "AU07", "AU09", "AU10", "AU12", "AU14", "AU15", "AU17",
    "AU20", "AU23", "AU25", "AU26", "AU45",
];

/// Units in each hidden layer.
pub const HIDDEN_WIDTH: usize = 100;

/// Number of hidden (ReLU) layers.
pub const HIDDEN_LAYERS: usize = 4;

/// Number of network outputs: 52 muscle activations (26 pairs), the jaw's
/// rotation, slide and twist, and one auxiliary value that the face carries but does not use.
pub const OUTPUT_COUNT: usize = 56;

/// Number of dense layers (hidden layers plus the linear output layer).
pub const LAYER_COUNT: usize = HIDDEN_LAYERS + 1;

/// Widths of the network from input to output.
pub const LAYER_SIZES: [usize; LAYER_COUNT + 1] = [
    AU_COUNT,
    HIDDEN_WIDTH,
    HIDDEN_WIDTH,
    HIDDEN_WIDTH,
    HIDDEN_WIDTH,
    OUTPUT_COUNT,
];

/// Total number of weights (37,300).
pub const WEIGHT_COUNT: usize = {
    let mut n = 0;
    let mut k = 0;
    while k < LAYER_COUNT {
        n += LAYER_SIZES[k] * LAYER_SIZES[k + 1];
        k += 1;
    }
    n
};

/// Total number of biases (456).
pub const BIAS_COUNT: usize = {
    let mut n = 0;
    let mut k = 1;
    while k <= LAYER_COUNT {
        n += LAYER_SIZES[k];
        k += 1;
    }
    n
};

const _: () = assert!(WEIGHT_COUNT == 37_300 && BIAS_COUNT == 456);
