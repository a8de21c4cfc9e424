//! Learning: a student of the network's shape learns a random teacher of the same shape.
//!
//! The inputs are distributed as real training inputs are (six expression directions times an
//! intensity, with jitter; see `common::expression_like_aus`), not uniformly over the 17-cube:
//! on uniform inputs a random 4 x 100 ReLU teacher is far more folded than the AU-to-muscle
//! map, and the trainer with the design's settings reached only 0.08 of the variance on the
//! training split (measured with teacher seed 11). With inputs like these, the held-out ratio was
//! 6.8e-4 for the data tested here and 4.5e-4 to 8.7e-4 for three other draws of teacher and
//! inputs (measured with `cargo test --release -p myoface-mlp --test learning -- --nocapture`
//! and a tuning run); the trainer's default schedule (cosine decay from 0.01) matters: at a
//! constant 0.01, Adam's step noise left the ratio near 5e-3.

mod common;

use myoface_mlp::train::{Dataset, TrainConfig, train};
use myoface_mlp::{AU_COUNT, OUTPUT_COUNT};

#[test]
fn student_learns_a_random_teacher() {
    let pairs = 6000;
    let teacher = common::teacher(12);
    let aus = common::expression_like_aus(12, pairs, 0.05);
    let mut targets = vec![0f32; pairs * OUTPUT_COUNT];
    teacher.infer_batch(&aus, &mut targets).unwrap();
    let data = Dataset::new(aus.clone(), targets.clone(), common::output_names()).unwrap();

    let config = TrainConfig::default();
    let t = std::time::Instant::now();
    let trained = train(&data, &config, |_, _| {}).unwrap();
    let seconds = t.elapsed().as_secs_f64();

    // Held-out error of the exported f32 network, against the variance of the held-out targets
    // (per output, averaged over outputs).
    let val = &trained.validation_indices;
    assert_eq!(val.len(), 600);
    let (mut se, mut var) = (0f64, 0f64);
    for o in 0..OUTPUT_COUNT {
        let t: Vec<f64> = val
            .iter()
            .map(|&i| f64::from(targets[i * OUTPUT_COUNT + o]))
            .collect();
        let mean = t.iter().sum::<f64>() / t.len() as f64;
        var += t.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / t.len() as f64;
    }
    var /= OUTPUT_COUNT as f64;
    for &i in val {
        let x: [f32; AU_COUNT] = aus[i * AU_COUNT..][..AU_COUNT].try_into().unwrap();
        let y = trained.network.infer(&x).unwrap();
        for o in 0..OUTPUT_COUNT {
            se += f64::from(y[o] - targets[i * OUTPUT_COUNT + o]).powi(2);
        }
    }
    let mse = se / (val.len() * OUTPUT_COUNT) as f64;
    let last = trained.curve.validation.last().unwrap().unwrap();
    println!(
        "trained in {seconds:.1} s: held-out MSE {mse:.3e}, target variance {var:.3e}, ratio {:.3e} (trainer's own validation MSE {last:.3e}); first epochs {:?}",
        mse / var,
        &trained.curve.validation[..3]
    );
    assert!(
        (mse - last).abs() <= 1e-3 * last.max(1e-12) + 1e-9,
        "the exported network is the trained one"
    );
    assert!(
        mse < 1e-3 * var,
        "held-out MSE {mse:e} is not below 1e-3 of the variance {var:e}"
    );
}

/// `pairs` pairs of random AUs and a random network's outputs for them.
fn random_teacher_pairs(pairs: usize) -> Dataset {
    let teacher = common::random_network(3);
    let aus = common::random_aus(4, pairs);
    let mut targets = vec![0f32; pairs * OUTPUT_COUNT];
    teacher.infer_batch(&aus, &mut targets).unwrap();
    Dataset::new(aus, targets, common::output_names()).unwrap()
}

#[test]
fn training_is_deterministic_for_a_seed() {
    let pairs = 300;
    let data = random_teacher_pairs(pairs);
    let config = TrainConfig {
        epochs: 3,
        seed: 5,
        ..Default::default()
    };
    let a = train(&data, &config, |_, _| {}).unwrap();
    let b = train(&data, &config, |_, _| {}).unwrap();
    assert_eq!(a.network.layers(), b.network.layers());
    assert_eq!(a.curve, b.curve);
    let c = train(&data, &TrainConfig { seed: 6, ..config }, |_, _| {}).unwrap();
    assert_ne!(
        a.network.layers(),
        c.network.layers(),
        "another seed gives another network"
    );
}

/// A batch larger than the training split is the whole split: the same run as a batch of
/// exactly the split, without memory sized by the number asked for (10 million pairs once took
/// the CLI to an allocation failure).
#[test]
fn a_batch_larger_than_the_data_is_the_whole_training_split() {
    let pairs = 50;
    let data = random_teacher_pairs(pairs);
    let config = TrainConfig {
        epochs: 3,
        ..Default::default()
    };
    let (_, trained_on) = config.split(pairs);
    assert_eq!(trained_on, 45);
    let whole = TrainConfig {
        batch_size: trained_on,
        ..config.clone()
    };
    let huge = TrainConfig {
        batch_size: usize::MAX / 2,
        ..config
    };
    assert_eq!(huge.batch_for(pairs), trained_on);
    let a = train(&data, &whole, |_, _| {}).unwrap();
    let b = train(&data, &huge, |_, _| {}).unwrap();
    assert_eq!(a.network.layers(), b.network.layers());
    assert_eq!(a.curve, b.curve);
    let bad = TrainConfig {
        batch_size: 0,
        ..whole
    };
    let e = train(&data, &bad, |_, _| {}).unwrap_err().to_string();
    assert!(e.starts_with("invalid training settings: "), "{e}");
}

/// A step size that blows the weights up is a named error, not a network of NaNs.
#[test]
fn a_run_that_diverges_says_so() {
    let pairs = 64;
    let teacher = common::teacher(3);
    let aus = common::expression_like_aus(3, pairs, 0.05);
    let mut targets = vec![0f32; pairs * OUTPUT_COUNT];
    teacher.infer_batch(&aus, &mut targets).unwrap();
    let data = Dataset::new(aus, targets, common::output_names()).unwrap();
    let config = TrainConfig {
        learning_rate: 1e10,
        epochs: 5,
        ..TrainConfig::default()
    };
    let e = train(&data, &config, |_, _| {}).unwrap_err().to_string();
    assert!(
        e.contains("training diverged at epoch") && e.contains("1e10"),
        "{e}"
    );
    // A run that blows up while its loss stays finite (5e8 at a constant 10 on the CLI's data
    // once): stopped too.
    let config = TrainConfig {
        learning_rate: 100.0,
        epochs: 20,
        schedule: myoface_mlp::train::LrSchedule::Constant,
        ..TrainConfig::default()
    };
    let e = train(&data, &config, |_, _| {}).unwrap_err().to_string();
    assert!(e.contains("training diverged at epoch"), "{e}");
}

#[test]
fn settings_that_cannot_train_are_refused_naming_the_value() {
    for (config, wanted) in [
        (
            TrainConfig {
                learning_rate: f64::INFINITY,
                ..TrainConfig::default()
            },
            "learning rate inf must be a finite number above 0",
        ),
        (
            TrainConfig {
                learning_rate: -0.01,
                ..TrainConfig::default()
            },
            "learning rate -0.01 must be a finite number above 0",
        ),
        // Every Adam step would be 0: a run that trains nothing.
        (
            TrainConfig {
                epsilon: f64::INFINITY,
                ..TrainConfig::default()
            },
            "epsilon inf must be a finite number above 0",
        ),
    ] {
        let e = config.validate(100).unwrap_err().to_string();
        assert!(e.contains(wanted), "{e}");
    }
    TrainConfig::default().validate(100).unwrap();
}
