//! Latency of the three FaceLandmarker networks on the project's TFLite interpreter, on one
//! thread and on all threads, with LiteRT (XNNPACK, `pip install ai-edge-litert`) on the same
//! models in the same run as the reference, and the ratio. The inputs are random tensors of
//! each network's input shape; pre- and post-processing are not included.
//!
//! The comparison takes turns: a batch of our runs, then a batch of LiteRT's (a Python process
//! serving `benches/litert_reference.py`), network by network, for several rounds, so that a
//! burst of load on a shared machine falls on both sides alike instead of on whichever ran at
//! the time. The table gives the medians of all those runs, and a last line the fastest run on
//! each side (the least disturbed figure).
//!
//! Goal (issue "Read action units"): whole-frame latency at most 1.0x LiteRT on one thread.

use std::hint::black_box;
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use criterion::Criterion;
use myoface::au_detect::tflite::{Interpreter, Model, Tensor};
use myoface::tissue::assets::ModelBundle;

const NETWORKS: [&str; 3] = [
    "face_detector",
    "face_landmarks_detector",
    "face_blendshapes",
];

/// Rounds of the interleaved comparison.
const ROUNDS: usize = 8;
/// Each side's batch of one round takes about this long.
const BATCH: Duration = Duration::from_millis(120);

/// LiteRT in a Python process, answering requests for timed runs.
struct LiteRt {
    child: Child,
    requests: ChildStdin,
    replies: BufReader<ChildStdout>,
}

impl LiteRt {
    /// Starts the server on `models`; `None` (and why, on stderr) when Python or LiteRT is
    /// missing.
    fn start(threads: usize, models: &[std::path::PathBuf]) -> Option<Self> {
        let script = std::path::Path::new(
            &std::env::var("CARGO_MANIFEST_DIR")
                .unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()),
        )
        .join("benches/litert_reference.py");
        let mut child = Command::new("python3")
            .arg(script)
            .arg(threads.to_string())
            .args(models)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| eprintln!("LiteRT reference: cannot start python3: {e}"))
            .ok()?;
        let requests = child.stdin.take()?;
        let mut replies = BufReader::new(child.stdout.take()?);
        let mut line = String::new();
        replies.read_line(&mut line).ok()?;
        if line.trim() != "ready" {
            eprintln!("LiteRT reference did not start (pip install ai-edge-litert)");
            child.kill().ok();
            return None;
        }
        Some(Self {
            child,
            requests,
            replies,
        })
    }

    /// `runs` timed invocations of model `index`, ms.
    fn times(&mut self, index: usize, all_threads: bool, runs: usize) -> Option<Vec<f64>> {
        let threads = if all_threads { "all" } else { "1" };
        writeln!(self.requests, "{index} {threads} {runs}").ok()?;
        let mut line = String::new();
        self.replies.read_line(&mut line).ok()?;
        serde_json::from_str(&line).ok()
    }
}

impl Drop for LiteRt {
    fn drop(&mut self) {
        self.child.kill().ok();
        self.child.wait().ok();
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn fastest(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

/// Every run's time: ours and LiteRT's, one thread and all.
#[derive(Default)]
struct Samples {
    ours: [Vec<f64>; 2],
    litert: [Vec<f64>; 2],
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
    let mut nets = Vec::new();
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
        nets.push((name, interp, input));
    }

    // The comparison, in turns.
    let mut litert = LiteRt::start(threads, &paths);
    let mut samples: Vec<Samples> = NETWORKS.iter().map(|_| Samples::default()).collect();
    for _ in 0..ROUNDS {
        for (i, (_, interp, input)) in nets.iter().enumerate() {
            for all in [false, true] {
                let run = || black_box(interp.run(std::slice::from_ref(input)).unwrap());
                let started = Instant::now();
                let mut runs = 0;
                while started.elapsed() < BATCH || runs < 3 {
                    let t = Instant::now();
                    if all {
                        run();
                    } else {
                        one.install(run);
                    }
                    samples[i].ours[all as usize].push(t.elapsed().as_secs_f64() * 1e3);
                    runs += 1;
                }
                if let Some(l) = litert.as_mut() {
                    match l.times(i, all, runs) {
                        Some(t) => samples[i].litert[all as usize].extend(t),
                        None => {
                            eprintln!("LiteRT reference stopped answering");
                            litert = None;
                        }
                    }
                }
            }
        }
    }
    let compared = litert.is_some();
    drop(litert);

    println!();
    println!(
        "TFLite interpreter latency, median ms of runs taken in turns with LiteRT ({threads} threads for 'all'):"
    );
    println!("  network                    ours 1t   ours all   LiteRT 1t  LiteRT all   ratio 1t");
    let (mut sum1, mut sumn, mut lit1, mut litn) = (0.0, 0.0, 0.0, 0.0);
    let (mut fast_ours, mut fast_lit) = (0.0, 0.0);
    for ((name, _, _), s) in nets.iter().zip(&mut samples) {
        let (t1, tn) = (median(&mut s.ours[0]), median(&mut s.ours[1]));
        sum1 += t1;
        sumn += tn;
        fast_ours += fastest(&s.ours[0]);
        if compared {
            let (r1, rn) = (median(&mut s.litert[0]), median(&mut s.litert[1]));
            lit1 += r1;
            litn += rn;
            fast_lit += fastest(&s.litert[0]);
            println!(
                "  {name:<24} {t1:>9.2} {tn:>10.2} {r1:>11.2} {rn:>11.2} {:>10.2}x",
                t1 / r1
            );
        } else {
            println!("  {name:<24} {t1:>9.2} {tn:>10.2}");
        }
    }
    if compared {
        println!(
            "  all three networks       {sum1:>9.2} {sumn:>10.2} {lit1:>11.2} {litn:>11.2} {:>10.2}x   goal <= 1.0x: {}",
            sum1 / lit1,
            if sum1 <= lit1 { "met" } else { "NOT met" }
        );
        println!(
            "  fastest runs, one thread: ours {fast_ours:.2} ms, LiteRT {fast_lit:.2} ms, {:.2}x",
            fast_ours / fast_lit
        );
    } else {
        println!("  all three networks       {sum1:>9.2} {sumn:>10.2}");
        println!("  LiteRT: not available (pip install ai-edge-litert), so no ratio");
    }
    std::fs::remove_dir_all(&dir).ok();
    c.final_summary();
}
