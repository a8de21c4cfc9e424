//! Stability of the equilibrium solve: 200 random activation vectors and the all-ones vector at
//! the default subdivision level, each solved from rest (random vectors are far apart; the warm
//! start of nearby frames is tested in `warm_start.rs`).

mod common;

use myoface_tissue::cpu::{CpuSim, Threads};
use myoface_tissue::model::{BONE, FASCIA, tet_volumes};
use myoface_tissue::{Activations, FaceModel, Simulator, solve_equilibrium};

/// How far the deepest fascia node is inside the bone surface under it, mm (0 when none is).
fn deepest_penetration(model: &FaceModel, state: &[[f32; 4]], a: &Activations) -> f32 {
    let (_, normals) = model.pose(a.jaw());
    let vc = model.vertex_count();
    (0..vc)
        .map(|v| {
            let f = state[model.node(FASCIA, v)];
            let b = state[model.node(BONE, v)];
            let n = normals[model.node(BONE, v)];
            let d = (f[0] - b[0]) * n[0] + (f[1] - b[1]) * n[1] + (f[2] - b[2]) * n[2];
            (-d).max(0.0)
        })
        .fold(0.0, f32::max)
}

/// The smallest ratio of an element's (prism's) signed volume to its rest volume.
fn smallest_volume_ratio(model: &FaceModel, state: &[[f32; 4]]) -> f32 {
    model
        .prism_volumes(state)
        .iter()
        .zip(&model.prisms)
        .map(|(v, pr)| v / pr.rest_volume)
        .fold(f32::INFINITY, f32::min)
}

/// How many of the prisms' tetrahedra have turned over (a prism can shear that far and keep a
/// positive volume); reported, not a failure.
fn folded_tetrahedra(model: &FaceModel, state: &[[f32; 4]]) -> usize {
    model
        .prisms
        .iter()
        .map(|pr| {
            let p = pr
                .nodes
                .map(|i| glam::Vec3::from_slice(&state[i as usize][..3]));
            tet_volumes(&p).iter().filter(|&&v| v <= 0.0).count()
        })
        .sum()
}

#[test]
fn random_and_full_activations_are_stable() {
    let model = common::model(model_level());
    let mut sim = CpuSim::new(model, Threads::All);
    let mut cases: Vec<(String, Activations)> = (0..200)
        .map(|k| (format!("random #{k}"), common::random_activations(1000 + k)))
        .collect();
    cases.push((
        "all ones".into(),
        Activations::from_slice(&[1.0; myoface_tissue::ACTIVATION_LEN]).unwrap(),
    ));
    // The joy expression of `data/expressions/joy.json` with the jaw at 0.2 and 0.25: the
    // mouth corners' muscle-layer prisms turned inside out (volume ratio -1.6) while the
    // volume barrier stopped growing below its floor.
    let file: serde_json::Value =
        serde_json::from_str(include_str!("../../../data/expressions/joy.json")).unwrap();
    for jaw in [0.2, 0.25] {
        let mut joy = Activations::neutral();
        for (muscle, value) in file["muscles"].as_object().unwrap() {
            joy.set(muscle, value.as_f64().unwrap() as f32).unwrap();
        }
        joy.set("jaw_rotation", jaw).unwrap();
        cases.push((format!("joy with the jaw at {jaw}"), joy));
    }
    let (mut worst_iterations, mut worst_residual, mut worst_pen, mut min_vol, mut folded) =
        (0, 0.0f32, 0.0f32, f32::INFINITY, 0);
    for (name, a) in &cases {
        sim.set_activations(&Activations::neutral()).unwrap();
        sim.set_state(&model.rest_state()).unwrap();
        let eq = solve_equilibrium(&mut sim, a).unwrap_or_else(|e| panic!("{name}: {e}"));
        let s = sim.state().unwrap();
        assert!(
            s.iter().flatten().all(|v| v.is_finite()),
            "{name}: non-finite state"
        );
        assert!(
            eq.converged,
            "{name}: not converged in {} iterations (residual {} mm)",
            eq.iterations, eq.residual_mm
        );
        let vol = smallest_volume_ratio(model, &s);
        assert!(
            vol > 0.0,
            "{name}: an element is inverted (volume ratio {vol})"
        );
        folded = folded.max(folded_tetrahedra(model, &s));
        let pen = deepest_penetration(model, &s, a);
        assert!(
            pen <= 0.5,
            "{name}: a fascia node is {pen} mm inside the bone"
        );
        worst_iterations = worst_iterations.max(eq.iterations);
        worst_residual = worst_residual.max(eq.residual_mm);
        worst_pen = worst_pen.max(pen);
        min_vol = min_vol.min(vol);
    }
    println!(
        "{} solves at level {}: at most {worst_iterations} iterations (budget {}), residual at \
         most {worst_residual:.2e} mm (tolerance {:.0e}), deepest fascia penetration \
         {worst_pen:.3} mm, smallest element volume {min_vol:.3} of its rest volume, at most \
         {folded} of {} tetrahedra folded",
        cases.len(),
        model.params.subdivision,
        model.params.max_iterations,
        model.params.residual_tolerance_mm,
        model.prisms.len() * 6,
    );
}

fn model_level() -> u32 {
    myoface_tissue::TissueParams::default().subdivision
}
