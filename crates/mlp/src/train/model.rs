//! The network as the trainer sees it: parameters in `f32` or `f64`, the forward pass with its
//! cached activations, and backpropagation of the mean squared error.
//!
//! One generic code path serves training (`f32`) and the gradient check against finite
//! differences (`f64`), so the check tests the code that trains.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, Sub};

use rand::{Rng, RngExt};

use crate::{LAYER_COUNT, LAYER_SIZES, LayerWeights, OUTPUT_COUNT};

/// The floating-point types the trainer runs in.
pub trait Real:
    Copy
    + Debug
    + Send
    + Sync
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + AddAssign
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// Conversion from `f64` (rounding for `f32`).
    fn from_f64(v: f64) -> Self;
    /// Conversion to `f64`.
    fn to_f64(self) -> f64;
    /// Square root.
    fn sqrt(self) -> Self;
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    fn from_f64(v: f64) -> Self {
        v
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
}

/// One dense layer, stored input-major (`wt[k * outputs + o]` is the weight from input `k` to
/// output `o`) so that the forward pass and the weight gradient are contiguous row updates.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense<T> {
    /// Inputs of the layer.
    pub inputs: usize,
    /// Outputs of the layer.
    pub outputs: usize,
    /// Transposed weights, `inputs * outputs`.
    pub wt: Vec<T>,
    /// Biases, `outputs`.
    pub bias: Vec<T>,
}

/// All parameters of the network (or their gradients, or Adam's moments), input to output.
#[derive(Debug, Clone, PartialEq)]
pub struct Params<T> {
    /// The five dense layers.
    pub layers: Vec<Dense<T>>,
}

impl<T: Real> Params<T> {
    /// All zeros, in the network's shape.
    pub fn zeros() -> Self {
        Self {
            layers: (0..LAYER_COUNT)
                .map(|k| {
                    let (inputs, outputs) = (LAYER_SIZES[k], LAYER_SIZES[k + 1]);
                    Dense {
                        inputs,
                        outputs,
                        wt: vec![T::ZERO; inputs * outputs],
                        bias: vec![T::ZERO; outputs],
                    }
                })
                .collect(),
        }
    }

    /// He initialisation for ReLU layers: weights uniform in `±sqrt(6 / inputs)` (variance
    /// `2 / inputs`), biases 0.
    pub fn he_uniform(rng: &mut impl Rng) -> Self {
        let mut p = Self::zeros();
        for l in &mut p.layers {
            let limit = (6.0 / l.inputs as f64).sqrt();
            for w in &mut l.wt {
                *w = T::from_f64(rng.random_range(-limit..limit));
            }
        }
        p
    }

    /// The parameters as weight-file layers (`[out, in]` weights, converted to `f32`).
    pub fn to_layer_weights(&self) -> Vec<LayerWeights> {
        self.layers
            .iter()
            .map(|l| {
                let mut weight = vec![0f32; l.inputs * l.outputs];
                for k in 0..l.inputs {
                    for o in 0..l.outputs {
                        weight[o * l.inputs + k] = l.wt[k * l.outputs + o].to_f64() as f32;
                    }
                }
                LayerWeights {
                    weight,
                    bias: l.bias.iter().map(|b| b.to_f64() as f32).collect(),
                }
            })
            .collect()
    }

    /// Parameters from weight-file layers.
    pub fn from_layer_weights(layers: &[LayerWeights]) -> Self {
        let mut p = Self::zeros();
        for (d, l) in p.layers.iter_mut().zip(layers) {
            for k in 0..d.inputs {
                for o in 0..d.outputs {
                    d.wt[k * d.outputs + o] = T::from_f64(f64::from(l.weight[o * d.inputs + k]));
                }
            }
            for (b, &v) in d.bias.iter_mut().zip(&l.bias) {
                *b = T::from_f64(f64::from(v));
            }
        }
        p
    }

    /// Every parameter, layer by layer (weights then biases), as mutable references in the same
    /// order for any two `Params`.
    pub fn values_mut(&mut self) -> impl Iterator<Item = &mut T> {
        self.layers
            .iter_mut()
            .flat_map(|l| l.wt.iter_mut().chain(l.bias.iter_mut()))
    }

    /// Every parameter, in the order of [`Params::values_mut`].
    pub fn values(&self) -> impl Iterator<Item = &T> {
        self.layers
            .iter()
            .flat_map(|l| l.wt.iter().chain(l.bias.iter()))
    }

    /// Number of values (weights and biases).
    pub fn len(&self) -> usize {
        self.layers.iter().map(|l| l.wt.len() + l.bias.len()).sum()
    }

    /// Whether there are no values (never, for the network's shape).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `i`-th value in the order of [`Params::values`].
    pub fn value_mut(&mut self, mut i: usize) -> &mut T {
        for l in &mut self.layers {
            if i < l.wt.len() {
                return &mut l.wt[i];
            }
            i -= l.wt.len();
            if i < l.bias.len() {
                return &mut l.bias[i];
            }
            i -= l.bias.len();
        }
        panic!("parameter index out of range")
    }

    /// Sets every value to 0.
    pub fn clear(&mut self) {
        self.values_mut().for_each(|v| *v = T::ZERO);
    }

    /// Adds `other` to `self`, value by value.
    pub fn add_assign(&mut self, other: &Self) {
        for (a, &b) in self.values_mut().zip(other.values()) {
            *a += b;
        }
    }

    /// Forward pass of `n` samples (`x`: `n * 17`, already standardised). Returns the outputs
    /// (`n * 56`); every layer's output stays in `cache` for the backward pass.
    pub fn forward<'c>(&self, x: &[T], n: usize, cache: &'c mut Cache<T>) -> &'c [T] {
        cache.acts.resize_with(LAYER_COUNT + 1, Vec::new);
        cache.acts[0].clear();
        cache.acts[0].extend_from_slice(&x[..n * LAYER_SIZES[0]]);
        for (k, l) in self.layers.iter().enumerate() {
            let (before, after) = cache.acts.split_at_mut(k + 1);
            let input = &before[k];
            let out = &mut after[0];
            out.clear();
            out.resize(n * l.outputs, T::ZERO);
            let relu = k + 1 < LAYER_COUNT;
            for (xs, z) in input
                .chunks_exact(l.inputs)
                .zip(out.chunks_exact_mut(l.outputs))
            {
                z.copy_from_slice(&l.bias);
                for (&xk, w) in xs.iter().zip(l.wt.chunks_exact(l.outputs)) {
                    // Most hidden inputs are 0 after ReLU; skipping them changes nothing.
                    if xk != T::ZERO {
                        axpy(z, xk, w);
                    }
                }
                if relu {
                    for v in z.iter_mut() {
                        if *v < T::ZERO {
                            *v = T::ZERO;
                        }
                    }
                }
            }
        }
        &cache.acts[LAYER_COUNT]
    }

    /// Mean squared error over the `n * 56` outputs for inputs `x` and targets `y`; adds its
    /// gradient, scaled by `weight`, into `grad`. (`weight` is the share of these samples in the
    /// batch, so that shards of one batch add up to the batch's gradient.)
    pub fn loss_and_gradient(
        &self,
        x: &[T],
        y: &[T],
        n: usize,
        weight: T,
        cache: &mut Cache<T>,
        grad: &mut Params<T>,
    ) -> T {
        let count = T::from_f64((n * OUTPUT_COUNT) as f64);
        let mut delta = std::mem::take(&mut cache.delta);
        let predicted = self.forward(x, n, cache);
        let mut loss = T::ZERO;
        delta.clear();
        delta.extend(predicted.iter().zip(y).map(|(&p, &t)| {
            let e = p - t;
            loss += e * e;
            // d/dp of weight * mean((p - t)^2)
            T::from_f64(2.0) * e * weight / count
        }));
        let mut below = std::mem::take(&mut cache.delta_below);
        for k in (0..LAYER_COUNT).rev() {
            let l = &self.layers[k];
            let g = &mut grad.layers[k];
            let input = &cache.acts[k];
            for (d, xs) in delta
                .chunks_exact(l.outputs)
                .zip(input.chunks_exact(l.inputs))
            {
                for (gb, &dv) in g.bias.iter_mut().zip(d) {
                    *gb += dv;
                }
                for (&xk, gw) in xs.iter().zip(g.wt.chunks_exact_mut(l.outputs)) {
                    if xk != T::ZERO {
                        axpy(gw, xk, d);
                    }
                }
            }
            if k == 0 {
                break;
            }
            // Delta of the layer below: W^T delta, through the ReLU (active where its output > 0).
            below.clear();
            below.resize(n * l.inputs, T::ZERO);
            for ((d, xs), b) in delta
                .chunks_exact(l.outputs)
                .zip(input.chunks_exact(l.inputs))
                .zip(below.chunks_exact_mut(l.inputs))
            {
                for ((bk, &xk), w) in b.iter_mut().zip(xs).zip(l.wt.chunks_exact(l.outputs)) {
                    if xk > T::ZERO {
                        *bk = dot(w, d);
                    }
                }
            }
            std::mem::swap(&mut delta, &mut below);
        }
        cache.delta = delta;
        cache.delta_below = below;
        loss / count
    }
}

/// Activations and deltas kept between the forward and backward pass.
#[derive(Debug, Default, Clone)]
pub struct Cache<T> {
    acts: Vec<Vec<T>>,
    delta: Vec<T>,
    delta_below: Vec<T>,
}

/// `y += a * x`.
#[inline]
fn axpy<T: Real>(y: &mut [T], a: T, x: &[T]) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Dot product with eight independent partial sums, so the compiler can vectorise it.
#[inline]
fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    let mut acc = [T::ZERO; 8];
    let (ac, ar) = a.split_at(a.len() / 8 * 8);
    let (bc, br) = b.split_at(ac.len());
    for (x, y) in ac.chunks_exact(8).zip(bc.chunks_exact(8)) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut s = T::ZERO;
    for (&x, &y) in ar.iter().zip(br) {
        s += x * y;
    }
    acc.iter().fold(s, |s, &v| s + v)
}
