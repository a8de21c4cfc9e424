//! The network: its weights, its input normalisation and its inference.

use rayon::prelude::*;

use crate::kernel::{PackedLayer, padded};
use crate::normalize::check_finite;
use crate::{
    AU_COUNT, AU_NAMES, AuNormalization, HIDDEN_WIDTH, LAYER_COUNT, LAYER_SIZES, MlpError,
    OUTPUT_COUNT,
};

/// One dense layer as stored in a weight file.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerWeights {
    /// `[outputs, inputs]`, row-major (row `o` holds the weights into output `o`).
    pub weight: Vec<f32>,
    /// `[outputs]`.
    pub bias: Vec<f32>,
}

/// The AU-to-muscle network: 17 AUs, standardised by [`AuNormalization`], through four
/// 100-unit ReLU layers to 56 linear outputs.
#[derive(Debug, Clone)]
pub struct Network {
    layers: Vec<LayerWeights>,
    packed: Vec<PackedLayer>,
    normalization: AuNormalization,
    output_names: Vec<String>,
}

/// Padded width of a hidden layer in the inference layout.
const HIDDEN_PADDED: usize = padded(HIDDEN_WIDTH);
/// Samples per block of batched inference: the activations of a block stay in the L1 cache.
const BATCH_BLOCK: usize = 64;
/// Samples per task of parallel batched inference.
const PARALLEL_CHUNK: usize = 1024;

impl Network {
    /// A network from its layers (input to output), the normalisation of its inputs and the names
    /// of its 56 outputs. Checks every shape and that every value is finite.
    pub fn from_layers(
        layers: Vec<LayerWeights>,
        normalization: AuNormalization,
        output_names: Vec<String>,
    ) -> Result<Self, MlpError> {
        if layers.len() != LAYER_COUNT {
            return Err(MlpError::InvalidNetwork(format!(
                "{} layers, expected {LAYER_COUNT}",
                layers.len()
            )));
        }
        for (k, layer) in layers.iter().enumerate() {
            let (inputs, outputs) = (LAYER_SIZES[k], LAYER_SIZES[k + 1]);
            if layer.weight.len() != inputs * outputs || layer.bias.len() != outputs {
                return Err(MlpError::InvalidNetwork(format!(
                    "layer {k} has {} weights and {} biases, expected {} and {outputs}",
                    layer.weight.len(),
                    layer.bias.len(),
                    inputs * outputs
                )));
            }
            if let Some(i) = layer
                .weight
                .iter()
                .chain(&layer.bias)
                .position(|v| !v.is_finite())
            {
                return Err(MlpError::InvalidNetwork(format!(
                    "layer {k} has a non-finite value at index {i}"
                )));
            }
        }
        normalization.validate().map_err(MlpError::InvalidNetwork)?;
        if output_names.len() != OUTPUT_COUNT {
            return Err(MlpError::InvalidNetwork(format!(
                "{} output names, expected {OUTPUT_COUNT}",
                output_names.len()
            )));
        }
        check_output_names(&output_names).map_err(MlpError::InvalidNetwork)?;
        let packed = layers
            .iter()
            .enumerate()
            .map(|(k, l)| {
                let rows = if k == 0 {
                    AU_COUNT
                } else {
                    padded(LAYER_SIZES[k])
                };
                PackedLayer::pack(
                    &l.weight,
                    &l.bias,
                    LAYER_SIZES[k],
                    rows,
                    k + 1 < LAYER_COUNT,
                )
            })
            .collect();
        Ok(Self {
            layers,
            packed,
            normalization,
            output_names,
        })
    }

    /// The layers, input to output.
    pub fn layers(&self) -> &[LayerWeights] {
        &self.layers
    }

    /// The standardisation applied to inputs.
    pub fn normalization(&self) -> &AuNormalization {
        &self.normalization
    }

    /// The names of the 56 outputs, in order.
    pub fn output_names(&self) -> &[String] {
        &self.output_names
    }

    /// The input names, in order ([`AU_NAMES`]).
    pub fn input_names(&self) -> [&'static str; AU_COUNT] {
        AU_NAMES
    }

    /// Outputs for one sample of 17 AU intensities. No allocation.
    pub fn infer(&self, aus: &[f32; AU_COUNT]) -> Result<[f32; OUTPUT_COUNT], MlpError> {
        check_finite(aus)?;
        let mut x = *aus;
        self.normalization.apply(&mut x);
        let mut a = [0f32; HIDDEN_PADDED];
        let mut b = [0f32; HIDDEN_PADDED];
        // Four columns of eight outputs per tile: independent accumulator chains for one sample.
        self.packed[0].forward::<1, 4>(&x, 1, &mut a);
        for layer in &self.packed[1..LAYER_COUNT - 1] {
            layer.forward::<1, 4>(&a, 1, &mut b);
            std::mem::swap(&mut a, &mut b);
        }
        let mut out = [0f32; padded(OUTPUT_COUNT)];
        self.packed[LAYER_COUNT - 1].forward::<1, 4>(&a, 1, &mut out);
        let out = std::array::from_fn(|o| out[o]);
        self.check_outputs(&out)?;
        Ok(out)
    }

    /// Finite weights can still overflow `f32` on a large input; the NaN or infinity that
    /// results is an error, not an activation.
    fn check_outputs(&self, out: &[f32]) -> Result<(), MlpError> {
        match out.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(MlpError::NonFiniteOutput {
                sample: i / OUTPUT_COUNT,
                output: self.output_names[i % OUTPUT_COUNT].clone(),
                value: out[i],
            }),
            None => Ok(()),
        }
    }

    /// Outputs for `n` samples on the calling thread: `aus` holds 17 values per sample, `out`
    /// receives 56 per sample.
    pub fn infer_batch(&self, aus: &[f32], out: &mut [f32]) -> Result<(), MlpError> {
        let n = check_batch(aus, out)?;
        let mut scratch = BatchScratch::default();
        for (s, o) in aus
            .chunks(BATCH_BLOCK * AU_COUNT)
            .zip(out.chunks_mut(BATCH_BLOCK * OUTPUT_COUNT))
        {
            self.infer_block(s, o, &mut scratch);
        }
        debug_assert_eq!(n, out.len() / OUTPUT_COUNT);
        self.check_outputs(out)
    }

    /// As [`Network::infer_batch`], on all cores of rayon's pool. Results are identical to the
    /// single-threaded call (each sample is computed the same way, whichever thread runs it).
    pub fn infer_batch_parallel(&self, aus: &[f32], out: &mut [f32]) -> Result<(), MlpError> {
        check_batch(aus, out)?;
        aus.par_chunks(PARALLEL_CHUNK * AU_COUNT)
            .zip(out.par_chunks_mut(PARALLEL_CHUNK * OUTPUT_COUNT))
            .for_each_init(BatchScratch::default, |scratch, (s, o)| {
                for (s, o) in s
                    .chunks(BATCH_BLOCK * AU_COUNT)
                    .zip(o.chunks_mut(BATCH_BLOCK * OUTPUT_COUNT))
                {
                    self.infer_block(s, o, scratch);
                }
            });
        self.check_outputs(out)
    }

    /// At most [`BATCH_BLOCK`] samples, inputs already checked.
    fn infer_block(&self, aus: &[f32], out: &mut [f32], scratch: &mut BatchScratch) {
        let n = aus.len() / AU_COUNT;
        let x = &mut scratch.input[..n * AU_COUNT];
        x.copy_from_slice(aus);
        for row in x.chunks_exact_mut(AU_COUNT) {
            let row: &mut [f32; AU_COUNT] = row.try_into().expect("AU_COUNT-long chunk");
            self.normalization.apply(row);
        }
        let (a, b) = (&mut scratch.a, &mut scratch.b);
        self.packed[0].forward::<4, 2>(x, n, a);
        for layer in &self.packed[1..LAYER_COUNT - 1] {
            layer.forward::<4, 2>(a, n, b);
            std::mem::swap(a, b);
        }
        let last = &self.packed[LAYER_COUNT - 1];
        last.forward::<4, 2>(a, n, b);
        for (o, row) in out
            .chunks_exact_mut(OUTPUT_COUNT)
            .zip(b.chunks_exact(last.width))
        {
            o.copy_from_slice(&row[..OUTPUT_COUNT]);
        }
    }
}

/// Activations of one block of batched inference.
struct BatchScratch {
    input: Vec<f32>,
    a: Vec<f32>,
    b: Vec<f32>,
}

impl Default for BatchScratch {
    fn default() -> Self {
        Self {
            input: vec![0.0; BATCH_BLOCK * AU_COUNT],
            a: vec![0.0; BATCH_BLOCK * HIDDEN_PADDED],
            b: vec![0.0; BATCH_BLOCK * HIDDEN_PADDED],
        }
    }
}

/// A caller maps the outputs by name, so an empty or repeated name would map two outputs to one
/// place: refused.
pub(crate) fn check_output_names(names: &[String]) -> Result<(), String> {
    for (k, name) in names.iter().enumerate() {
        if name.trim().is_empty() {
            return Err(format!("output {k} has an empty name"));
        }
        if let Some(j) = names[..k].iter().position(|n| n == name) {
            return Err(format!("outputs {j} and {k} are both named `{name}`"));
        }
    }
    Ok(())
}

/// Checks a batch's buffers and inputs; returns the number of samples.
fn check_batch(aus: &[f32], out: &[f32]) -> Result<usize, MlpError> {
    if !aus.len().is_multiple_of(AU_COUNT) {
        return Err(MlpError::BadLength {
            what: "AU inputs",
            found: aus.len(),
            per_sample: AU_COUNT,
        });
    }
    if !out.len().is_multiple_of(OUTPUT_COUNT) {
        return Err(MlpError::BadLength {
            what: "outputs",
            found: out.len(),
            per_sample: OUTPUT_COUNT,
        });
    }
    let (n, m) = (aus.len() / AU_COUNT, out.len() / OUTPUT_COUNT);
    if n != m {
        return Err(MlpError::SampleCountMismatch {
            inputs: n,
            outputs: m,
        });
    }
    check_finite(aus)?;
    Ok(n)
}
