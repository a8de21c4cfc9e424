//! The GPU kernel and its CPU twin compute the same face (issue: "GPU and CPU twin agree").
//!
//! Needs a Vulkan (or other) adapter with 10 storage buffers per shader stage; CI runs it on
//! Mesa lavapipe, the fallback adapter.

mod common;

use myoface_tissue::cpu::{CpuSim, Threads};
use myoface_tissue::gpu::{GpuContext, GpuSim};
use myoface_tissue::{Simulator, StepMode};

fn gpu() -> GpuContext {
    GpuContext::new_fallback().unwrap_or_else(|e| panic!("this test needs a GPU adapter: {e}"))
}

fn compare(level: u32, steps: u32) {
    let model = common::model(level);
    let a = common::random_activations(7 + level as u64);
    let mut cpu = CpuSim::new(model, Threads::All);
    let ctx = gpu();
    let mut gpu = GpuSim::new(&ctx, model).unwrap();
    let rc = cpu.run_dynamics(steps, &a).unwrap();
    let rg = gpu.run_dynamics(steps, &a).unwrap();
    let sc = cpu.state().unwrap();
    let sg = gpu.state().unwrap();
    let n = model.node_count();
    let (mut worst, mut at) = (0.0f32, 0);
    for i in 0..n {
        let d = common::dist(sc[i], sg[i]);
        if d > worst || d.is_nan() {
            worst = d;
            at = i;
        }
    }
    let mut diffs: Vec<(f32, usize)> = (0..n).map(|i| (common::dist(sc[i], sg[i]), i)).collect();
    diffs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let vc = model.vertex_count();
    let over = diffs.iter().filter(|d| d.0 > 1e-3).count();
    println!(
        "nodes differing by more than 1e-3 mm: {over}; largest: {:?}",
        diffs[..5]
            .iter()
            .map(|&(d, i)| format!("{i} (layer {}, vertex {}): {d:.2e}", i / vc, i % vc))
            .collect::<Vec<_>>()
    );
    let moved = (0..n)
        .map(|i| common::dist(sc[i], model.rest_state()[i]))
        .fold(0.0f32, f32::max);
    let limit = 1e-4 * model.face_width;
    println!(
        "level {level}: {n} nodes, {steps} steps on {}: largest CPU-GPU difference {worst:.3e} mm \
         at node {at} (limit {limit:.3e} mm); largest movement {moved:.3} mm; residuals {rc:.3e} / {rg:.3e}",
        ctx.adapter_info.name
    );
    assert!(moved > 0.01, "the activation should move the face");
    assert!(
        worst <= limit,
        "CPU and GPU differ by {worst} mm at node {at}"
    );
}

#[test]
fn gpu_matches_cpu_twin_level_0() {
    compare(0, 500);
}

#[test]
fn gpu_matches_cpu_twin_level_2() {
    compare(2, 500);
}

/// The CPU twin (one thread) and the GPU kernel at level 0, at rest, both set to the random
/// activation vector of `seed`.
fn level_0_pair(seed: u64) -> (CpuSim<'static>, GpuSim<'static>) {
    let model = common::model(0);
    let a = common::random_activations(seed);
    let mut cpu = CpuSim::new(model, Threads::One);
    let mut gpu = GpuSim::new(&gpu(), model).unwrap();
    cpu.set_activations(&a).unwrap();
    gpu.set_activations(&a).unwrap();
    (cpu, gpu)
}

#[test]
fn gpu_relaxation_matches_cpu_twin() {
    let model = common::model(0);
    let (mut cpu, mut gpu) = level_0_pair(99);
    cpu.run(300, StepMode::Relax).unwrap();
    gpu.run(300, StepMode::Relax).unwrap();
    let (sc, sg) = (cpu.state().unwrap(), gpu.state().unwrap());
    let worst = (0..model.node_count())
        .map(|i| common::dist(sc[i], sg[i]))
        .fold(0.0f32, f32::max);
    assert!(
        worst <= 1e-4 * model.face_width,
        "relaxation differs by {worst} mm"
    );
}

/// The relaxation's global restart: after every step the GPU's power (the sum of the nodes'
/// `f . v`, which decides whether the next step starts every node from rest) has the twin's
/// sign and is within a tenth of it; the run restarts at least once, so the restart is tested.
#[test]
fn gpu_restarts_the_relaxation_with_the_cpu_twin() {
    let (mut cpu, mut gpu) = level_0_pair(5);
    let mut restarts = 0;
    let mut worst = 0.0f32;
    for step in 0..200 {
        cpu.run(1, StepMode::Relax).unwrap();
        gpu.run(1, StepMode::Relax).unwrap();
        let (pc, pg) = (cpu.last_power().unwrap(), gpu.last_power().unwrap());
        assert!(
            pc.is_finite() && pg.is_finite(),
            "step {step}: power {pc} / {pg}"
        );
        assert_eq!(
            pc < 0.0,
            pg < 0.0,
            "step {step}: the CPU's power is {pc}, the GPU's {pg}"
        );
        worst = worst.max((pc - pg).abs() / pc.abs().max(1e-9));
        restarts += usize::from(pc < 0.0);
    }
    println!(
        "200 relaxation steps at level 0: {restarts} global restarts, the same on both; \
         powers differ by at most {worst:.2e} of the CPU's"
    );
    assert!(restarts > 0, "the run should restart at least once");
    // The states drift apart by rounding (see the tests above), and the power, a sum with
    // cancellation, more in proportion: 2.2e-2 measured at most.
    assert!(worst <= 0.1, "the powers differ by {worst} of the CPU's");
    cpu.zero_velocities().unwrap();
    gpu.zero_velocities().unwrap();
    assert_eq!(cpu.last_power().unwrap(), 0.0);
    assert_eq!(gpu.last_power().unwrap(), 0.0);
}
