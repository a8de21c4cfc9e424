//! Inference speed of the AU-to-muscle network: single-sample latency, batched inferences per
//! second on one core and on all cores, and, as the reference in the same run, the trainer's
//! plain forward pass (row-by-row `axpy`, no register tiling) on one core.
//!
//! Goals (issue 6): at most 10 us per single inference; at least 200,000 inferences per second
//! batched on one core.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BatchSize, Criterion, Throughput};
use myoface_mlp::train::model::{Cache, Params};
use myoface_mlp::{AU_COUNT, AuNormalization, Network, OUTPUT_COUNT};
use rand::{RngExt, SeedableRng};

const BATCH: usize = 4096;

fn network(rng: &mut impl rand::Rng) -> Network {
    let params = Params::<f32>::he_uniform(rng);
    let names = (0..OUTPUT_COUNT).map(|i| format!("out_{i}")).collect();
    Network::from_layers(
        params.to_layer_weights(),
        AuNormalization::identity(),
        names,
    )
    .expect("valid network")
}

/// Mean time per call of `f` over about `budget`.
fn time_per_call(budget: Duration, mut f: impl FnMut()) -> Duration {
    f();
    let mut calls = 0u32;
    let t = Instant::now();
    while t.elapsed() < budget {
        f();
        calls += 1;
    }
    t.elapsed() / calls
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(20)
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(300))
        .configure_from_args();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let net = network(&mut rng);
    let params = Params::<f32>::from_layer_weights(net.layers());
    let inputs: Vec<f32> = (0..BATCH * AU_COUNT)
        .map(|_| rng.random_range(0.0..5.0))
        .collect();
    let one: [f32; AU_COUNT] = inputs[..AU_COUNT].try_into().unwrap();
    let mut out = vec![0f32; BATCH * OUTPUT_COUNT];

    let mut group = c.benchmark_group("mlp");
    group.throughput(Throughput::Elements(1));
    group.bench_function("single", |b| b.iter(|| net.infer(black_box(&one)).unwrap()));
    group.throughput(Throughput::Elements(BATCH as u64));
    group.bench_function("batch_one_core", |b| {
        b.iter(|| net.infer_batch(black_box(&inputs), &mut out).unwrap())
    });
    group.bench_function("batch_all_cores", |b| {
        b.iter(|| {
            net.infer_batch_parallel(black_box(&inputs), &mut out)
                .unwrap()
        })
    });
    group.bench_function("reference_plain_forward_one_core", |b| {
        b.iter_batched_ref(
            Cache::default,
            |cache| {
                black_box(params.forward(black_box(&inputs), BATCH, cache));
            },
            BatchSize::LargeInput,
        )
    });
    group.finish();

    // The summary, measured again here so that it is printed in one place.
    let budget = Duration::from_secs(1);
    let single = time_per_call(budget, || {
        black_box(net.infer(black_box(&one)).unwrap());
    });
    let one_core = time_per_call(budget, || {
        net.infer_batch(black_box(&inputs), &mut out).unwrap()
    });
    let all_cores = time_per_call(budget, || {
        net.infer_batch_parallel(black_box(&inputs), &mut out)
            .unwrap()
    });
    let mut cache = Cache::default();
    let reference = time_per_call(budget, || {
        black_box(params.forward(black_box(&inputs), BATCH, &mut cache));
    });
    let per_s = |d: Duration| BATCH as f64 / d.as_secs_f64();
    let verdict = |ok: bool| if ok { "met" } else { "NOT met" };
    println!();
    println!(
        "mlp inference summary ({} threads in rayon's pool)",
        rayon::current_num_threads()
    );
    println!(
        "  single inference        {:>9.2} us   goal <= 10 us: {}",
        single.as_secs_f64() * 1e6,
        verdict(single <= Duration::from_micros(10))
    );
    println!(
        "  batched, one core       {:>9.0} /s   goal >= 200,000/s: {}",
        per_s(one_core),
        verdict(per_s(one_core) >= 200_000.0)
    );
    println!(
        "  batched, all cores      {:>9.0} /s   ({:.2}x one core)",
        per_s(all_cores),
        per_s(all_cores) / per_s(one_core)
    );
    println!(
        "  reference plain forward {:>9.0} /s   (tiled kernel is {:.2}x faster)",
        per_s(reference),
        per_s(one_core) / per_s(reference)
    );
    c.final_summary();
}
