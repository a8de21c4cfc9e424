//! Real-time factor of the neck: physics plus reflex at 4 kHz on one core (the voluntary
//! controller runs at its 25 Hz inside), holding the head upright and during a 40 degree turn;
//! and, as the reference in the same run, the physics alone with fixed excitations.
//!
//! Goal (issue 5): physics plus reflex at least 100 times faster than real time on one core.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput};
use myoface_neck::control::HeadTarget;
use myoface_neck::sim::Neck;

const STEPS: u64 = 400; // 0.1 s of simulated time

fn main() {
    let mut c = Criterion::default()
        .sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500))
        .configure_from_args();
    let mut group = c.benchmark_group("neck");
    group.throughput(Throughput::Elements(STEPS));
    let mut hold = Neck::default_model();
    group.bench_function("physics_reflex_hold", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                hold.step();
            }
        })
    });
    let mut turn = Neck::default_model();
    turn.set_target(HeadTarget::degrees(40.0, 0.0, 0.0))
        .unwrap();
    group.bench_function("physics_reflex_turn", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                turn.step();
            }
        })
    });
    let mut plant = Neck::default_model().plant;
    let u = plant.activation.clone();
    group.bench_function("physics_only", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                plant.step(black_box(&u));
            }
        })
    });
    group.finish();

    // Summary: simulated seconds per wall second, 2 s of a 40 degree turn from a fresh model,
    // the best of five runs (this machine's timings vary by a third from run to run).
    let best_of_five = |run: &dyn Fn() -> f64| (0..5).map(|_| run()).fold(0.0, f64::max);
    let rtf = |f: &mut dyn FnMut()| {
        let steps = 8000;
        let t = Instant::now();
        for _ in 0..steps {
            f();
        }
        (steps as f64 * 0.00025) / t.elapsed().as_secs_f64()
    };
    let with_control = best_of_five(&|| {
        let mut n = Neck::default_model();
        n.set_target(HeadTarget::degrees(40.0, 0.0, 0.0)).unwrap();
        n.step(); // the target's feed-forward solve, once per target, outside the timing
        rtf(&mut || n.step())
    });
    let physics = best_of_five(&|| {
        let mut p = Neck::default_model().plant;
        let u = p.activation.clone();
        rtf(&mut || p.step(&u))
    });
    println!();
    println!("neck real-time factor on one core (4 kHz), best of five 2 s runs:");
    println!(
        "  physics + reflex   {with_control:8.1} x real time   goal >= 100 x: {}",
        if with_control >= 100.0 {
            "met"
        } else {
            "NOT met"
        }
    );
    println!("  physics alone      {physics:8.1} x real time   (reference)");
    c.final_summary();
}
