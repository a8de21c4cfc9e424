//! With zero activation the face stays at rest.

mod common;

use myoface_tissue::gpu::{GpuContext, GpuSim};
use myoface_tissue::{Activations, Simulator, simulate};

#[test]
fn zero_activation_stays_at_rest_for_two_seconds() {
    let model = common::model(myoface_tissue::TissueParams::default().subdivision);
    let ctx = GpuContext::new_fallback().unwrap_or_else(|e| panic!("needs a GPU adapter: {e}"));
    let mut sim = GpuSim::new(&ctx, model).unwrap();
    let steps = simulate(&mut sim, &Activations::neutral(), 2000.0).unwrap();
    let s = sim.state().unwrap();
    let rest = model.rest_state();
    let moved = (0..model.node_count())
        .map(|i| common::dist(s[i], rest[i]))
        .fold(0.0f32, f32::max);
    println!(
        "{steps} steps of {} ms: largest movement {moved:.2e} mm",
        model.params.time_step_ms
    );
    assert_eq!(steps as f32 * model.params.time_step_ms, 2000.0);
    assert!(moved <= 0.1, "the neutral face moved {moved} mm");
}
