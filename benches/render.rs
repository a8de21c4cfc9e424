//! Frames per second of the renderer at 512x512 on the GPU device (lavapipe here): drawing the
//! joy expression's equilibrium (simulation excluded), with and without the read-back of the
//! image; and a frame of an expression ramp at 30 frames per second (the dynamics steps of
//! 1/30 s plus the drawing and read-back), as `myoface render --ramp` does.
//!
//! Also the skin-normal kernel against its CPU twin on the same state, with the ratio.
//!
//! Run: `WGPU_BACKEND=vulkan cargo bench --bench render`.

use std::time::Duration;

use criterion::{Criterion, Throughput};
use myoface::expressions::Expression;
use myoface::render::normals::{NormalPass, VertexTriangles, cpu_normals, crease_reference};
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

    let mut g = c.benchmark_group("skin normals");
    g.throughput(Throughput::Elements(model.vertex_count() as u64));
    let tris = &model.surface.triangles;
    let rest = model.rest_state();
    let mut pass = NormalPass::new(&gpu.device, model.vertex_count(), tris, &rest).unwrap();
    let state = sim.state().unwrap();
    let adjacency = VertexTriangles::new(model.vertex_count(), tris);
    let rest_length = crease_reference(&rest, tris, &adjacency);
    let time = |f: &mut dyn FnMut()| {
        f();
        let t = std::time::Instant::now();
        for _ in 0..50 {
            f();
        }
        t.elapsed().as_secs_f64() / 50.0
    };
    let mut gpu_normals = || {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        pass.encode(&gpu.device, &mut enc, sim.current_state_buffer());
        gpu.queue.submit([enc.finish()]);
        gpu.wait().unwrap();
    };
    let mut cpu_twin = || {
        std::hint::black_box(cpu_normals(&state, tris, &adjacency, &rest_length));
    };
    let (tg, tc) = (time(&mut gpu_normals), time(&mut cpu_twin));
    g.bench_function("GPU kernel (vertices)", |b| b.iter(&mut gpu_normals));
    g.bench_function("CPU twin, one thread (vertices)", |b| b.iter(&mut cpu_twin));
    g.finish();
    println!(
        "skin normals, {} vertices: GPU {:.1} us, CPU twin {:.1} us, GPU / CPU speed {:.2}x",
        model.vertex_count(),
        tg * 1e6,
        tc * 1e6,
        tc / tg
    );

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
