//! The trainer (cargo feature `train`): mean squared error, Adam, mini-batches, a validation
//! split, deterministic for a seed.
//!
//! [`train`] standardises the AUs with statistics of the training split (stored in the
//! network), initialises the layers with He-uniform weights and zero biases, and runs
//! [`TrainConfig::epochs`] epochs over a freshly shuffled order each. The result does not depend
//! on the number of threads: each batch is cut into fixed shards whose gradients are summed in a
//! fixed order.

mod data;
pub mod model;
mod plot;

pub use data::{DataError, Dataset};
pub use plot::{LossCurve, PlotError, chosen_font_problem, register_font};

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::{AU_COUNT, AuNormalization, MlpError, Network, OUTPUT_COUNT};
use model::{Cache, Params};

/// Settings of a training run; the defaults are design section 7's.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// Passes over the training split. Default 100.
    pub epochs: usize,
    /// Pairs per Adam step (the last batch of an epoch may be smaller). Default 32. More than
    /// the training split holds is the whole split: each step is then full-batch (see
    /// [`TrainConfig::batch_for`]).
    pub batch_size: usize,
    /// Adam's step size. Default 0.01.
    pub learning_rate: f64,
    /// Adam's decay of the first moment. Default 0.9.
    pub beta1: f64,
    /// Adam's decay of the second moment. Default 0.999.
    pub beta2: f64,
    /// Adam's epsilon, added to the root of the bias-corrected second moment as in Keras and
    /// TensorFlow (`lr * sqrt(1 - beta2^t) / (1 - beta1^t) * m / (sqrt(v) + epsilon)`).
    /// Default 1e-7.
    pub epsilon: f64,
    /// How the step size changes over the run.
    pub schedule: LrSchedule,
    /// Share of the pairs held out for validation, in `[0, 1)`; chosen at random from the seed.
    /// Default 0.1.
    pub validation_fraction: f64,
    /// Seed of the split, the initial weights and the shuffles. Default 0.
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            epochs: 100,
            batch_size: 32,
            learning_rate: 0.01,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-7,
            schedule: LrSchedule::default(),
            validation_fraction: 0.1,
            seed: 0,
        }
    }
}

impl TrainConfig {
    /// Whether the settings are in range for a run on `pairs` pairs (as [`train`] checks them
    /// first): [`MlpError::InvalidTrainingSettings`] says what is not.
    pub fn validate(&self, pairs: usize) -> Result<(), MlpError> {
        let bad = |m: String| Err(MlpError::InvalidTrainingSettings(m));
        if self.epochs == 0 || self.batch_size == 0 {
            return bad("epochs and batch size must be at least 1".into());
        }
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return bad(format!(
                "learning rate {} must be a finite number above 0",
                self.learning_rate
            ));
        }
        if !((0.0..1.0).contains(&self.beta1) && (0.0..1.0).contains(&self.beta2)) {
            return bad("beta1 and beta2 must lie in [0, 1)".into());
        }
        // An infinite epsilon would make every Adam step 0: a run that trains nothing.
        if !(self.epsilon > 0.0 && self.epsilon.is_finite()) {
            return bad(format!(
                "epsilon {} must be a finite number above 0",
                self.epsilon
            ));
        }
        if !(0.0..1.0).contains(&self.validation_fraction) {
            return bad(format!(
                "validation fraction {} must lie in [0, 1)",
                self.validation_fraction
            ));
        }
        if pairs < 2 {
            return bad(format!(
                "the data holds {pairs} pair{}; training needs at least 2",
                if pairs == 1 { "" } else { "s" }
            ));
        }
        let (held_out, left) = self.split(pairs);
        if left < 2 {
            return bad(format!(
                "validation fraction {} holds out {held_out} of the {pairs} pairs and leaves \
                 {left} to train on; at least 2 are needed",
                self.validation_fraction
            ));
        }
        Ok(())
    }

    /// The batch a run on `pairs` pairs takes: [`TrainConfig::batch_size`], at most the pairs
    /// it trains on (a larger one would only cost memory: the gradient buffers are sized by
    /// it).
    pub fn batch_for(&self, pairs: usize) -> usize {
        self.batch_size.min(self.split(pairs).1.max(1))
    }

    /// How `pairs` pairs split: (held out for validation, trained on).
    pub fn split(&self, pairs: usize) -> (usize, usize) {
        let held_out = ((pairs as f64) * self.validation_fraction).round() as usize;
        let held_out = held_out.min(pairs.saturating_sub(1));
        (held_out, pairs - held_out)
    }
}

/// The step size over a run, as a multiple of [`TrainConfig::learning_rate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LrSchedule {
    /// The same step size throughout.
    Constant,
    /// Half a cosine from the full rate at the first step down to `final_fraction` of it at the
    /// last.
    Cosine {
        /// Rate at the end as a fraction of the initial rate, in `[0, 1]`.
        final_fraction: f64,
    },
}

impl Default for LrSchedule {
    fn default() -> Self {
        LrSchedule::Cosine {
            final_fraction: 0.0,
        }
    }
}

impl LrSchedule {
    /// The factor at progress `p` in `[0, 1]` through the run.
    pub fn factor(self, p: f64) -> f64 {
        match self {
            LrSchedule::Constant => 1.0,
            LrSchedule::Cosine { final_fraction } => {
                final_fraction
                    + (1.0 - final_fraction) * 0.5 * (1.0 + (std::f64::consts::PI * p).cos())
            }
        }
    }
}

/// What a training run produced.
#[derive(Debug, Clone)]
pub struct Trained {
    /// The trained network, with the training split's AU normalisation.
    pub network: Network,
    /// Training and validation loss after each epoch.
    pub curve: LossCurve,
    /// Indices of the pairs held out for validation.
    pub validation_indices: Vec<usize>,
}

/// A training loss this many times what predicting each output's mean scores (at least
/// [`RUNAWAY_FLOOR`]) means the run has blown up: with a learning rate of 10, the loss of a run
/// on activations in [0, 1] grew to 5e8 while staying finite, and 100 gave 4e30.
const RUNAWAY_FACTOR: f64 = 1e6;
/// The least reference for [`RUNAWAY_FACTOR`], so that near-constant targets do not make any
/// loss a runaway (an untrained network's is of order 1 to 100).
const RUNAWAY_FLOOR: f64 = 1e-2;

/// The mean squared error of predicting each output's mean over `idx`: the variance of the
/// targets, averaged over the outputs.
fn mean_predictor_mse(data: &Dataset, idx: &[usize]) -> f64 {
    let n = idx.len() as f64;
    let per_output = |o: usize| {
        let values = || {
            idx.iter()
                .map(|&i| f64::from(data.targets[i * OUTPUT_COUNT + o]))
        };
        let mean = values().sum::<f64>() / n;
        values().map(|v| (v - mean).powi(2)).sum::<f64>() / n
    };
    (0..OUTPUT_COUNT).map(per_output).sum::<f64>() / OUTPUT_COUNT as f64
}

/// Samples per shard of a batch: shards are fixed, so the result does not depend on threads.
const SHARD: usize = 8;

/// Trains a network on `data`. `progress` is called after every epoch with the epoch (1-based)
/// and the losses so far.
pub fn train(
    data: &Dataset,
    config: &TrainConfig,
    mut progress: impl FnMut(usize, &LossCurve),
) -> Result<Trained, MlpError> {
    let n = data.len();
    config.validate(n)?;
    let batch_size = config.batch_for(n);
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut rng);
    let (n_val, _) = config.split(n);
    let (val_idx, train_idx) = order.split_at(n_val);
    let (mut val_idx, train_idx) = (val_idx.to_vec(), train_idx.to_vec());
    val_idx.sort_unstable();

    let gather_aus = |idx: &[usize]| -> Vec<f32> {
        idx.iter()
            .flat_map(|&i| &data.aus[i * AU_COUNT..][..AU_COUNT])
            .copied()
            .collect()
    };
    let normalization = AuNormalization::from_samples(&gather_aus(&train_idx))?;
    let runaway = RUNAWAY_FACTOR * mean_predictor_mse(data, &train_idx).max(RUNAWAY_FLOOR);
    let standardised = |idx: &[usize]| -> Vec<f32> {
        let mut x = gather_aus(idx);
        for row in x.chunks_exact_mut(AU_COUNT) {
            normalization.apply(row.try_into().expect("AU_COUNT-long chunk"));
        }
        x
    };
    let gather_targets = |idx: &[usize]| -> Vec<f32> {
        idx.iter()
            .flat_map(|&i| &data.targets[i * OUTPUT_COUNT..][..OUTPUT_COUNT])
            .copied()
            .collect()
    };
    let (x_train, mut y_train) = (standardised(&train_idx), gather_targets(&train_idx));
    let (x_val, mut y_val) = (standardised(&val_idx), gather_targets(&val_idx));
    let scaling = TargetScaling::from_targets(&y_train);
    scaling.apply(&mut y_train);
    scaling.apply(&mut y_val);
    let loss_scale = f64::from(scaling.scale).powi(2);

    let mut params = Params::<f32>::he_uniform(&mut rng);
    let mut adam = Adam::new(config);
    let shards_per_batch = batch_size.div_ceil(SHARD);
    let mut shards: Vec<(Cache<f32>, Params<f32>)> = (0..shards_per_batch)
        .map(|_| (Cache::default(), Params::zeros()))
        .collect();
    let mut grad = Params::<f32>::zeros();
    let mut curve = LossCurve::default();
    let mut xb = Vec::with_capacity(batch_size * AU_COUNT);
    let mut yb = Vec::with_capacity(batch_size * OUTPUT_COUNT);
    let mut epoch_order: Vec<usize> = (0..train_idx.len()).collect();
    let total_steps = config.epochs * train_idx.len().div_ceil(batch_size);
    let mut step_index = 0usize;

    for epoch in 1..=config.epochs {
        epoch_order.shuffle(&mut rng);
        let (mut loss_sum, mut loss_count) = (0f64, 0usize);
        for batch in epoch_order.chunks(batch_size) {
            xb.clear();
            yb.clear();
            for &i in batch {
                xb.extend_from_slice(&x_train[i * AU_COUNT..][..AU_COUNT]);
                yb.extend_from_slice(&y_train[i * OUTPUT_COUNT..][..OUTPUT_COUNT]);
            }
            let b = batch.len();
            let losses: Vec<f32> = shards
                .par_iter_mut()
                .enumerate()
                .map(|(s, (cache, g))| {
                    g.clear();
                    let start = (s * SHARD).min(b);
                    let m = (b - start).min(SHARD);
                    if m == 0 {
                        return 0.0;
                    }
                    let w = m as f32 / b as f32;
                    let loss = params.loss_and_gradient(
                        &xb[start * AU_COUNT..],
                        &yb[start * OUTPUT_COUNT..(start + m) * OUTPUT_COUNT],
                        m,
                        w,
                        cache,
                        g,
                    );
                    loss * w
                })
                .collect();
            grad.clear();
            for (_, g) in &shards {
                grad.add_assign(g);
            }
            let progress_share = step_index as f64 / (total_steps.max(2) - 1) as f64;
            adam.step(&mut params, &grad, config.schedule.factor(progress_share));
            step_index += 1;
            loss_sum += losses.iter().map(|&l| f64::from(l)).sum::<f64>() * b as f64 * loss_scale;
            loss_count += b;
        }
        let val = if val_idx.is_empty() {
            None
        } else {
            Some(mean_squared_error(&params, &x_val, &y_val) * loss_scale)
        };
        let loss = loss_sum / loss_count as f64;
        if !loss.is_finite() || loss > runaway {
            return Err(MlpError::Diverged {
                epoch,
                loss,
                learning_rate: config.learning_rate,
            });
        }
        curve.push(epoch, loss, val);
        progress(epoch, &curve);
    }

    let mut layers = params.to_layer_weights();
    scaling.fold_into(layers.last_mut().expect("five layers"));
    let network = Network::from_layers(layers, normalization, data.output_names.clone())?;
    Ok(Trained {
        network,
        curve,
        validation_indices: val_idx,
    })
}

/// Targets are trained centred and divided by one common scale, which leaves the mean squared
/// error the same objective (times a constant) but spares the output biases a long walk to
/// targets far from 0. The scaling is folded into the last layer on export.
struct TargetScaling {
    mean: Vec<f32>,
    scale: f32,
}

impl TargetScaling {
    fn from_targets(y: &[f32]) -> Self {
        let n = (y.len() / OUTPUT_COUNT).max(1) as f64;
        let mut mean = vec![0f64; OUTPUT_COUNT];
        for row in y.chunks_exact(OUTPUT_COUNT) {
            for (m, &v) in mean.iter_mut().zip(row) {
                *m += f64::from(v) / n;
            }
        }
        let var = y
            .chunks_exact(OUTPUT_COUNT)
            .flat_map(|row| {
                row.iter()
                    .zip(&mean)
                    .map(|(&v, &m)| (f64::from(v) - m).powi(2))
            })
            .sum::<f64>()
            / (n * OUTPUT_COUNT as f64);
        Self {
            mean: mean.iter().map(|&m| m as f32).collect(),
            scale: if var > 1e-12 { var.sqrt() as f32 } else { 1.0 },
        }
    }

    fn apply(&self, y: &mut [f32]) {
        for row in y.chunks_exact_mut(OUTPUT_COUNT) {
            for (v, &m) in row.iter_mut().zip(&self.mean) {
                *v = (*v - m) / self.scale;
            }
        }
    }

    fn fold_into(&self, last: &mut crate::LayerWeights) {
        for w in &mut last.weight {
            *w *= self.scale;
        }
        for (b, &m) in last.bias.iter_mut().zip(&self.mean) {
            *b = *b * self.scale + m;
        }
    }
}

/// Mean squared error of `params` over standardised inputs `x` and targets `y`.
pub fn mean_squared_error(params: &Params<f32>, x: &[f32], y: &[f32]) -> f64 {
    let n = x.len() / AU_COUNT;
    let chunk = 256;
    let sum: f64 = (0..n.div_ceil(chunk))
        .into_par_iter()
        .map_init(Cache::default, |cache, c| {
            let s = c * chunk;
            let m = (n - s).min(chunk);
            let p = params.forward(&x[s * AU_COUNT..], m, cache);
            p.iter()
                .zip(&y[s * OUTPUT_COUNT..(s + m) * OUTPUT_COUNT])
                .map(|(&p, &t)| f64::from(p - t).powi(2))
                .sum::<f64>()
        })
        .sum();
    sum / (n * OUTPUT_COUNT) as f64
}

/// Adam's state.
struct Adam {
    m: Params<f32>,
    v: Params<f32>,
    t: i32,
    lr: f64,
    beta1: f64,
    beta2: f64,
    epsilon: f32,
}

impl Adam {
    fn new(c: &TrainConfig) -> Self {
        Self {
            m: Params::zeros(),
            v: Params::zeros(),
            t: 0,
            lr: c.learning_rate,
            beta1: c.beta1,
            beta2: c.beta2,
            epsilon: c.epsilon as f32,
        }
    }

    fn step(&mut self, params: &mut Params<f32>, grad: &Params<f32>, rate_factor: f64) {
        self.t += 1;
        let step = (self.lr * rate_factor * (1.0 - self.beta2.powi(self.t)).sqrt()
            / (1.0 - self.beta1.powi(self.t))) as f32;
        let (b1, b2) = (self.beta1 as f32, self.beta2 as f32);
        for (((p, &g), m), v) in params
            .values_mut()
            .zip(grad.values())
            .zip(self.m.values_mut())
            .zip(self.v.values_mut())
        {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= step * *m / (v.sqrt() + self.epsilon);
        }
    }
}
