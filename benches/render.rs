//! Frames per second of the renderer at 512x512 on the GPU device (lavapipe here): drawing the
//! joy expression's equilibrium (simulation excluded), with and without the read-back of the
//! image; and a frame of an expression ramp at 30 frames per second (the dynamics steps of
//! 1/30 s plus the drawing and read-back), as `myoface render --ramp` does.
//!
//! Run: `WGPU_BACKEND=vulkan cargo bench --bench render`.

use std::time::Duration;

use criterion::{Criterion, Throughput};
use myoface::expressions::Expression;
use myoface::render::{HeadPose, RenderOptions, Renderer};
use myoface::tissue::gpu::GpuSim;
use myoface::tissue::{Simulator, solve_equilibrium};
use myoface::{Activations, FaceModel, GpuContext, TissueParams};

fn main() {
    let mut c = Criterion::default()
        .sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_millis(500))
        .configure_from_args();
    let gpu =
        GpuContext::new().expect("a GPU device (lavapipe: apt-get install mesa-vulkan-drivers)");
    let model = FaceModel::load_default(&TissueParams::default()).expect("the model bundle");
    println!(
        "render bench on {} ({:?}), subdivision {}: {} skin vertices, {} triangles",
        gpu.adapter_info.name,
        gpu.adapter_info.backend,
        model.params.subdivision,
        model.vertex_count(),
        model.surface.triangles.len()
    );
    let mut sim = GpuSim::new(&gpu, &model).unwrap();
    let joy = Expression::Joy.weights().activations(1.0).unwrap();
    solve_equilibrium(&mut sim, &joy).unwrap();
    let mut renderer = Renderer::new(&gpu, &model, &RenderOptions::default()).unwrap();
    let head = HeadPose {
        yaw_deg: 15.0,
        ..HeadPose::default()
    };
    let jaw = joy.jaw();
    let mut g = c.benchmark_group("render 512x512");
    g.throughput(Throughput::Elements(1));
    g.bench_function("draw (frames)", |b| {
        b.iter(|| {
            renderer
                .draw(sim.current_state_buffer(), jaw, head)
                .unwrap();
            gpu.wait().unwrap();
        })
    });
    g.bench_function("draw + read-back (frames)", |b| {
        b.iter(|| renderer.render_sim(&sim, head).unwrap())
    });
    g.finish();

    let mut g = c.benchmark_group("ramp 512x512 at 30 fps");
    g.throughput(Throughput::Elements(1));
    let frame_ms = 1000.0 / 30.0;
    let steps = (frame_ms / model.params.time_step_ms).round() as u32;
    let mut toward_joy = true;
    g.bench_function(
        format!("simulate {steps} steps + draw + read-back (frames)"),
        |b| {
            b.iter(|| {
                // Alternate the target so the face keeps moving.
                let target = if toward_joy {
                    joy.clone()
                } else {
                    Activations::neutral()
                };
                toward_joy = !toward_joy;
                sim.run_dynamics(steps, &target).unwrap();
                renderer.render_sim(&sim, head).unwrap()
            })
        },
    );
    g.finish();
    c.final_summary();
}
