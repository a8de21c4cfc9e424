//! The renders that the face-detector checks use: neutral and the six basic expressions at full
//! intensity, each at head yaw -30, 0 and +30 degrees, 512x512 with the default camera.
//! `examples/render_fixtures.rs` writes them for `../shared/tools/mediapipe_oracle.py`, whose
//! answers are kept in `tests/fixtures/render_mediapipe/`; `tests/render_faces.rs` renders
//! them afresh.

#![allow(dead_code)]

use myoface::expressions::Expression;
use myoface::render::{HeadPose, RenderOptions, Renderer};
use myoface::tissue::gpu::GpuSim;
use myoface::tissue::jaw::JawPose;
use myoface::tissue::{Simulator, solve_equilibrium};
use myoface::{Activations, FaceModel, GpuContext};

/// Head yaws, degrees.
pub const YAWS: [f32; 3] = [-30.0, 0.0, 30.0];
/// Side of the detector renders, pixels.
pub const SIZE: u32 = 512;

/// A solved face: its name, the simulator state and the jaw pose.
pub struct Solved {
    /// "neutral" or an expression's name.
    pub name: String,
    /// Positions then velocities.
    pub state: Vec<[f32; 4]>,
    /// The jaw pose the state was solved for.
    pub jaw: JawPose,
}

/// Neutral, then the six expressions at intensity 1.
pub fn cases() -> Vec<(String, Activations)> {
    let mut v = vec![("neutral".to_string(), Activations::neutral())];
    for e in Expression::ALL {
        v.push((e.name().to_string(), e.weights().activations(1.0).unwrap()));
    }
    v
}

/// Solves every case on the GPU, each from rest.
pub fn solve_all(gpu: &GpuContext, model: &FaceModel) -> Vec<Solved> {
    let mut sim = GpuSim::new(gpu, model).expect("a GPU simulator");
    cases()
        .into_iter()
        .map(|(name, a)| {
            sim.set_activations(&Activations::neutral()).unwrap();
            sim.set_state(&model.rest_state()).unwrap();
            let eq = solve_equilibrium(&mut sim, &a).unwrap();
            assert!(eq.converged, "{name}: {eq:?}");
            Solved {
                name,
                state: sim.state().unwrap(),
                jaw: a.jaw(),
            }
        })
        .collect()
}

/// The file name of a render.
pub fn file_name(name: &str, yaw: f32) -> String {
    format!("{name}_yaw{yaw:+.0}.png")
}

/// The renderer of the detector renders.
pub fn renderer(gpu: &GpuContext, model: &FaceModel) -> Renderer {
    let options = RenderOptions {
        width: SIZE,
        height: SIZE,
        ..RenderOptions::default()
    };
    Renderer::new(gpu, model, &options).expect("a renderer")
}

/// The head pose of a yaw.
pub fn head(yaw: f32) -> HeadPose {
    HeadPose {
        yaw_deg: yaw,
        ..HeadPose::default()
    }
}
