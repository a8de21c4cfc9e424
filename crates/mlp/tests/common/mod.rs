//! Helpers shared by the network's tests.
#![allow(dead_code)]

use myoface_mlp::train::model::Params;
use myoface_mlp::{AU_COUNT, AuNormalization, Network, OUTPUT_COUNT};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded random generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Output names `out_0` .. `out_55`.
pub fn output_names() -> Vec<String> {
    (0..OUTPUT_COUNT).map(|i| format!("out_{i}")).collect()
}

/// A He-initialised network with non-zero biases and a non-trivial normalisation.
pub fn random_network(seed: u64) -> Network {
    let mut rng = rng(seed);
    let mut params = Params::<f32>::he_uniform(&mut rng);
    for l in &mut params.layers {
        for b in &mut l.bias {
            *b = rng.random_range(-0.1..0.1);
        }
    }
    let normalization = AuNormalization {
        mean: std::array::from_fn(|_| rng.random_range(0.0..2.0)),
        std: std::array::from_fn(|_| rng.random_range(0.5..2.0)),
        // Ranges that the 0-5 inputs of `random_aus` cross on both sides.
        min: std::array::from_fn(|_| rng.random_range(0.0..1.0)),
        max: std::array::from_fn(|_| rng.random_range(3.5..4.5)),
    };
    Network::from_layers(params.to_layer_weights(), normalization, output_names()).unwrap()
}

/// `n` samples of AU intensities uniform on OpenFace's 0-5 scale.
pub fn random_aus(seed: u64, n: usize) -> Vec<f32> {
    let mut rng = rng(seed);
    (0..n * AU_COUNT)
        .map(|_| rng.random_range(0.0..5.0))
        .collect()
}

/// A teacher for the learning test: He-uniform weights, zero biases, no input scaling.
pub fn teacher(seed: u64) -> Network {
    let params = Params::<f32>::he_uniform(&mut rng(seed));
    Network::from_layers(
        params.to_layer_weights(),
        AuNormalization::identity(),
        output_names(),
    )
    .unwrap()
}

/// `n` AU vectors distributed as the training data of design section 1 produces them: six
/// random expression prototypes (each AU active with probability 0.3, at 1 to 5), each scaled by
/// an intensity uniform in [0, 1], plus uniform jitter of +-`jitter` on every AU, clipped at 0.
/// Sample `i` belongs to expression `i % 6`.
pub fn expression_like_aus(seed: u64, n: usize, jitter: f32) -> Vec<f32> {
    let mut rng = rng(seed);
    let prototypes: Vec<[f32; AU_COUNT]> = (0..6)
        .map(|_| {
            std::array::from_fn(|_| {
                if rng.random_range(0.0..1.0) < 0.3 {
                    rng.random_range(1.0..5.0)
                } else {
                    0.0
                }
            })
        })
        .collect();
    let mut aus = Vec::with_capacity(n * AU_COUNT);
    for i in 0..n {
        let s: f32 = rng.random_range(0.0..1.0);
        for &p in &prototypes[i % 6] {
            aus.push((p * s + rng.random_range(-jitter..jitter)).max(0.0));
        }
    }
    aus
}
