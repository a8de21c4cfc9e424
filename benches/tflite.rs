//! Latency of the three FaceLandmarker networks on the project's TFLite interpreter, on one
//! thread and on all threads, with LiteRT (XNNPACK, `pip install ai-edge-litert`) on the same
//! models in the same run as the reference, and the ratio. The inputs are random tensors of
//! each network's input shape; pre- and post-processing are not included. The summary table
//! gives medians on both sides.
//!
//! Goal (issue "Read action units"): whole-frame latency at most 1.0x LiteRT on one thread.

use std::hint::black_box;
use std::process::Command;
use std::time::{Duration, Instant};

use criterion::Criterion;
use myoface::au_detect::tflite::{Interpreter, Model, Tensor};
use myoface::tissue::assets::ModelBundle;

const NETWORKS: [&str; 3] = [
    "face_detector",
    "face_landmarks_detector",
    "face_blendshapes",
];

/// The median latency (ms) of runs of `f` for about `budget`: the same statistic as
/// `litert_reference.py`, and one that a burst of load on a shared machine (this one's timings
/// vary by a third from run to run) does not move the way it moves a mean.
fn median_ms(budget: Duration, mut f: impl FnMut()) -> f64 {
    f();
    let start = Instant::now();
    let mut times = Vec::new();
    while start.elapsed() < budget || times.len() < 5 {
        let t = Instant::now();
        f();
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(10)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(300))
        .configure_from_args();
    let bundle = ModelBundle::open_default().expect("the model bundle (run scripts/setup.sh)");
    let dir = std::env::temp_dir().join(format!("myoface-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let threads = rayon::current_num_threads();
    let mut rows = Vec::new();
    let mut paths = Vec::new();
    for name in NETWORKS {
        let bytes = bundle.member(&format!("{name}.tflite")).unwrap();
        let path = dir.join(format!("{name}.tflite"));
        std::fs::write(&path, &bytes).unwrap();
        paths.push(path);
        let model = Model::from_bytes(&bytes).unwrap();
        let shape = model.tensors[model.inputs[0]].shape.clone();
        let n: usize = shape.iter().product();
        let input = Tensor::f32(
            shape,
            (0..n)
                .map(|i| ((i * 7919) % 1000) as f32 / 1000.0)
                .collect(),
        );
        let interp = Interpreter::new(model).unwrap();
        let mut group = c.benchmark_group(format!("tflite/{name}"));
        group.bench_function("one_thread", |b| {
            b.iter(|| one.install(|| black_box(interp.run(std::slice::from_ref(&input)).unwrap())))
        });
        group.bench_function("all_threads", |b| {
            b.iter(|| black_box(interp.run(std::slice::from_ref(&input)).unwrap()))
        });
        group.finish();
        let budget = Duration::from_secs(1);
        let t1 = median_ms(budget, || {
            one.install(|| black_box(interp.run(std::slice::from_ref(&input)).unwrap()));
        });
        let tn = median_ms(budget, || {
            black_box(interp.run(std::slice::from_ref(&input)).unwrap());
        });
        rows.push((name, t1, tn));
    }

    // LiteRT on the same files, in the same run.
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/litert_reference.py");
    let litert: Option<serde_json::Value> = Command::new("python3")
        .arg(script)
        .arg(threads.to_string())
        .args(&paths)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| serde_json::from_slice(&o.stdout).ok());
    println!();
    println!("TFLite interpreter latency, median ms ({threads} threads for 'all'):");
    println!("  network                    ours 1t   ours all   LiteRT 1t  LiteRT all   ratio 1t");
    let (mut sum1, mut sumn, mut lit1, mut litn) = (0.0, 0.0, 0.0, 0.0);
    for ((name, t1, tn), path) in rows.iter().zip(&paths) {
        sum1 += t1;
        sumn += tn;
        let reference = litert
            .as_ref()
            .and_then(|v| v.get(path.to_str().unwrap()))
            .map(|r| {
                (
                    r["1"].as_f64().unwrap_or(f64::NAN),
                    r["all"].as_f64().unwrap_or(f64::NAN),
                )
            });
        match reference {
            Some((r1, rn)) => {
                lit1 += r1;
                litn += rn;
                println!(
                    "  {name:<24} {t1:>9.2} {tn:>10.2} {r1:>11.2} {rn:>11.2} {:>10.2}x",
                    t1 / r1
                );
            }
            None => println!("  {name:<24} {t1:>9.2} {tn:>10.2}"),
        }
    }
    if litert.is_some() {
        println!(
            "  all three networks       {sum1:>9.2} {sumn:>10.2} {lit1:>11.2} {litn:>11.2} {:>10.2}x   goal <= 1.0x: {}",
            sum1 / lit1,
            if sum1 <= lit1 { "met" } else { "NOT met" }
        );
    } else {
        println!("  all three networks       {sum1:>9.2} {sumn:>10.2}");
        println!("  LiteRT: not available (pip install ai-edge-litert), so no ratio");
    }
    std::fs::remove_dir_all(&dir).ok();
    c.final_summary();
}
