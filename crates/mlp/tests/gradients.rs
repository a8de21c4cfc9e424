//! Backpropagation against central finite differences, in f64, for every parameter.

mod common;

use myoface_mlp::train::model::{Cache, Params};
use myoface_mlp::{AU_COUNT, OUTPUT_COUNT};
use rand::RngExt;

#[test]
fn backpropagation_matches_finite_differences() {
    let mut rng = common::rng(7);
    let mut params = Params::<f64>::he_uniform(&mut rng);
    for l in &mut params.layers {
        for b in &mut l.bias {
            *b = rng.random_range(-0.1..0.1);
        }
    }
    let n = 4;
    let x: Vec<f64> = (0..n * AU_COUNT)
        .map(|_| rng.random_range(-2.0..2.0))
        .collect();
    let y: Vec<f64> = (0..n * OUTPUT_COUNT)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();

    let mut cache = Cache::default();
    let mut grad = Params::<f64>::zeros();
    params.loss_and_gradient(&x, &y, n, 1.0, &mut cache, &mut grad);
    let analytic: Vec<f64> = grad.values().copied().collect();

    // Step: the loss is about 4.5, so its round-off error over the step (about 1e-16 * 4.5 / h)
    // dominates below h = 1e-5 (measured: the worst error grew tenfold at each tenfold smaller
    // step); at 1e-4 a ReLU kink is rarely crossed and the cubic term is negligible.
    let h = 1e-4;
    let mut scratch = Params::<f64>::zeros();
    let mut loss_at = |p: &Params<f64>| {
        scratch.clear();
        p.loss_and_gradient(&x, &y, n, 1.0, &mut cache, &mut scratch)
    };
    let count = analytic.len();
    let mut numeric = Vec::with_capacity(count);
    for i in 0..count {
        let original = *params.value_mut(i);
        *params.value_mut(i) = original + h;
        let plus = loss_at(&params);
        *params.value_mut(i) = original - h;
        let minus = loss_at(&params);
        *params.value_mut(i) = original;
        numeric.push((plus - minus) / (2.0 * h));
    }

    // Per parameter, relative to the larger of the two (with a floor far below the typical
    // gradient, where both are round-off), and over the whole gradient vector.
    let typical = analytic.iter().map(|g| g.abs()).sum::<f64>() / count as f64;
    let floor = 1e-6 * typical;
    let (mut worst, mut worst_at) = (0.0f64, 0);
    for (i, (&a, &f)) in analytic.iter().zip(&numeric).enumerate() {
        let rel = (a - f).abs() / a.abs().max(f.abs()).max(floor);
        if rel > worst {
            (worst, worst_at) = (rel, i);
        }
    }
    let diff: f64 = analytic
        .iter()
        .zip(&numeric)
        .map(|(a, f)| (a - f).powi(2))
        .sum::<f64>();
    let norm: f64 = numeric.iter().map(|f| f * f).sum::<f64>();
    let global = (diff / norm).sqrt();
    println!(
        "{count} parameters: worst relative error {worst:.2e} (parameter {worst_at}: analytic {:.6e}, numeric {:.6e}), over the vector {global:.2e}",
        analytic[worst_at], numeric[worst_at]
    );
    assert!(
        analytic.iter().filter(|g| **g != 0.0).count() > count / 2,
        "most gradients are non-zero"
    );
    assert!(worst <= 1e-4, "worst relative error {worst:e}");
    assert!(global <= 1e-4, "relative error of the gradient {global:e}");
}
