//! Throughput of the tissue step: the CPU twin on one thread, on all threads, and the WGSL
//! kernel, at subdivision levels 1 to 3, in spring evaluations per second (each spring is
//! evaluated once from each of its two nodes); then the time from rest to equilibrium of a joy
//! expression (AU6 + AU12) at the default level, on the GPU and on the CPU twin: a light one
//! (zygomaticus major 0.8, orbicularis oculi's orbital part 0.5) and the app's own
//! (`data/expressions/joy.json`, seven muscle pairs and the jaw); and how far the default
//! tolerances stop from a solve to a hundredth of them (the light joy, on the twin).
//!
//! Goals (issue 2): on lavapipe the GPU kernel at least matches the CPU twin on all threads;
//! a new expression's equilibrium in at most 100 ms at the default level.

use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput};
use myoface_tissue::cpu::{CpuSim, Threads};
use myoface_tissue::gpu::{GpuContext, GpuSim};
use myoface_tissue::{
    Activations, FaceModel, Simulator, StepMode, TissueParams, solve_equilibrium,
};

/// Steps per measured batch (one GPU submission, one read-back).
const BATCH: u32 = 20;

/// The light joy: zygomaticus major 0.8 and the orbital orbicularis oculi 0.5.
fn joy() -> Activations {
    let mut a = Activations::neutral();
    a.set("zygomaticus_major", 0.8).unwrap();
    a.set("orbicularis_oculi_orbital", 0.5).unwrap();
    a
}

/// The app's joy, `data/expressions/joy.json`, at full intensity (the root crate reads the same
/// file into its `Expression::Joy`).
fn builtin_joy() -> Activations {
    let text = include_str!("../../../data/expressions/joy.json");
    let file: serde_json::Value = serde_json::from_str(text).expect("the joy file is JSON");
    let mut a = Activations::neutral();
    for (name, w) in file["muscles"].as_object().expect("a muscles object") {
        a.set(name, w.as_f64().expect("a weight") as f32).unwrap();
    }
    a.set(
        "jaw_rotation",
        file["jaw_rotation"].as_f64().unwrap_or(0.0) as f32,
    )
    .unwrap();
    a
}

/// Time per step of each simulator, per round: every round runs one batch of each in turn, so
/// that a machine whose speed drifts (a shared virtual machine's can, twofold within minutes)
/// slows them alike and the ratios of one round stay comparable.
fn time_interleaved(sims: &mut [&mut dyn Simulator], rounds: usize) -> Vec<Vec<Duration>> {
    for sim in sims.iter_mut() {
        sim.run(BATCH, StepMode::Dynamics).unwrap();
    }
    let mut times = vec![Vec::new(); sims.len()];
    for _ in 0..rounds {
        for (sim, t) in sims.iter_mut().zip(&mut times) {
            let start = Instant::now();
            sim.run(BATCH, StepMode::Dynamics).unwrap();
            t.push(start.elapsed() / BATCH);
        }
    }
    times
}

fn median<T: PartialOrd + Copy>(mut v: Vec<T>) -> T {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(10)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500))
        .configure_from_args();
    let gpu = GpuContext::new().ok();
    match &gpu {
        Some(g) => println!(
            "GPU: {} ({:?})",
            g.adapter_info.name, g.adapter_info.backend
        ),
        None => println!("GPU: none found; GPU columns are skipped"),
    }
    let mut summary = Vec::new();
    for level in 1..=3u32 {
        let params = TissueParams {
            subdivision: level,
            ..Default::default()
        };
        let model = FaceModel::load_default(&params).expect("model");
        let evals = model.springs.len() as u64;
        let mut group = c.benchmark_group(format!("tissue_step/level_{level}"));
        group.throughput(Throughput::Elements(evals * BATCH as u64));
        let mut cpu1 = CpuSim::new(&model, Threads::One);
        let mut cpun = CpuSim::new(&model, Threads::All);
        cpu1.set_activations(&joy()).unwrap();
        cpun.set_activations(&joy()).unwrap();
        group.bench_function("cpu_one_thread", |b| {
            b.iter(|| cpu1.run(BATCH, StepMode::Dynamics).unwrap())
        });
        group.bench_function("cpu_all_threads", |b| {
            b.iter(|| cpun.run(BATCH, StepMode::Dynamics).unwrap())
        });
        let mut gsim = gpu.as_ref().map(|g| {
            let mut s = GpuSim::new(g, &model).unwrap();
            s.set_activations(&joy()).unwrap();
            s
        });
        if let Some(s) = gsim.as_mut() {
            group.bench_function("gpu", |b| {
                b.iter(|| s.run(BATCH, StepMode::Dynamics).unwrap())
            });
        }
        group.finish();
        // The summary, timed again with the simulators interleaved: medians over the rounds,
        // and the GPU / CPU ratio as the median of the rounds' ratios.
        let rounds = if level == 3 { 5 } else { 11 };
        let mut sims: Vec<&mut dyn Simulator> = vec![&mut cpu1, &mut cpun];
        if let Some(s) = gsim.as_mut() {
            sims.push(s);
        }
        let times = time_interleaved(&mut sims, rounds);
        let ratio = times.get(2).map(|tg| {
            median(
                tg.iter()
                    .zip(&times[1])
                    .map(|(g, n)| n.as_secs_f64() / g.as_secs_f64())
                    .collect(),
            )
        });
        let mut per_sim = times.into_iter().map(median);
        let (t1, tn, tg) = (
            per_sim.next().unwrap(),
            per_sim.next().unwrap(),
            per_sim.next(),
        );
        summary.push((
            level,
            model.node_count(),
            model.unique_springs,
            evals,
            t1,
            tn,
            tg,
            ratio,
        ));
    }
    println!(
        "\nlevel    nodes  springs | spring evaluations per second: cpu 1 thread  cpu {} threads  gpu | gpu / cpu all (median of the rounds)",
        rayon::current_num_threads()
    );
    for (level, nodes, springs, evals, t1, tn, tg, ratio) in &summary {
        let rate = |t: &Duration| *evals as f64 / t.as_secs_f64();
        let g = tg.as_ref().map(rate);
        println!(
            "{level:5} {nodes:8} {springs:8} | {:14.3e} {:15.3e} {:>12} | {}",
            rate(t1),
            rate(tn),
            g.map(|g| format!("{g:.3e}")).unwrap_or("-".into()),
            ratio.map(|r| format!("{r:.2}")).unwrap_or("-".into()),
        );
    }

    // Rest to equilibrium of joy at the default level.
    let params = TissueParams::default();
    let model = FaceModel::load_default(&params).expect("model");
    let report = |name: &str, sim: &mut dyn Simulator| {
        for (which, target) in [("light joy", joy()), ("the app's joy", builtin_joy())] {
            let rest = model.rest_state();
            let mut times = Vec::new();
            let mut its = 0;
            for _ in 0..3 {
                sim.set_activations(&Activations::neutral()).unwrap();
                sim.set_state(&rest).unwrap();
                let t = Instant::now();
                let eq = solve_equilibrium(sim, &target).unwrap();
                times.push(t.elapsed());
                its = eq.iterations;
                assert!(eq.converged);
            }
            times.sort();
            println!(
                "{which} from rest to equilibrium, level {} on {name}: {:.0} ms (median of 3, {its} iterations; goal 100 ms)",
                params.subdivision,
                times[1].as_secs_f64() * 1e3
            );
        }
    };
    if let Some(g) = &gpu {
        report("GPU", &mut GpuSim::new(g, &model).unwrap());
    }
    report(
        "CPU twin, all threads",
        &mut CpuSim::new(&model, Threads::All),
    );
    // A solver can meet the residual tolerance sooner by stopping further from the equilibrium
    // (the mouth corners' soft mode is slow to settle), so the bench also says how far the
    // default stop is from a solve to a hundredth of the tolerance.
    let stop = solved(&model, &joy());
    let mut tight = model.clone();
    tight.params.residual_tolerance_mm = params.residual_tolerance_mm / 100.0;
    tight.params.move_tolerance_mm = params.move_tolerance_mm / 100.0;
    tight.params.max_iterations = 10 * params.max_iterations;
    let exact = solved(&tight, &joy());
    let skin = (0..model.vertex_count())
        .map(|i| {
            let d = [0, 1, 2].map(|k| stop[i][k] - exact[i][k]);
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        })
        .fold(0.0f32, f32::max);
    println!(
        "joy at the default tolerances ({:.0e} mm force correction, {:.0e} mm move) stops at \
         most {skin:.2} mm (skin) from the solve to a hundredth of them",
        params.residual_tolerance_mm, params.move_tolerance_mm
    );
    c.final_summary();
}

/// The state of a solve from rest on the CPU twin.
fn solved(model: &FaceModel, a: &Activations) -> Vec<[f32; 4]> {
    let mut sim = CpuSim::new(model, Threads::All);
    assert!(solve_equilibrium(&mut sim, a).unwrap().converged);
    sim.state().unwrap()
}
