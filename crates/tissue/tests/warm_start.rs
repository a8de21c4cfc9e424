//! The equilibrium solve warm-starts from the previous state: a sequence of nearby expressions
//! (as in video) converges, and each frame takes fewer iterations than a solve from rest.

mod common;

use myoface_tissue::cpu::{CpuSim, Threads};
use myoface_tissue::{Activations, solve_equilibrium};

#[test]
fn a_smile_ramp_warm_starts_frame_to_frame() {
    let model = common::model(myoface_tissue::TissueParams::default().subdivision);
    let frame = |k: usize| {
        let mut a = Activations::neutral();
        let t = k as f32 / 10.0;
        a.set("zygomaticus_major", 0.8 * t).unwrap();
        a.set("orbicularis_oculi_orbital", 0.5 * t).unwrap();
        a.set("jaw_rotation", 0.2 * t).unwrap();
        a
    };
    let mut warm = CpuSim::new(model, Threads::All);
    let mut warm_total = 0;
    let mut cold_total = 0;
    for k in 1..=10 {
        let eq = solve_equilibrium(&mut warm, &frame(k)).unwrap();
        assert!(eq.converged, "frame {k}: {eq:?}");
        warm_total += eq.iterations;
        let mut cold = CpuSim::new(model, Threads::All);
        let eq = solve_equilibrium(&mut cold, &frame(k)).unwrap();
        assert!(eq.converged);
        cold_total += eq.iterations;
        // Solving the same frame again from its own equilibrium is immediate.
        let again = solve_equilibrium(&mut warm, &frame(k)).unwrap();
        assert_eq!(
            again.iterations,
            myoface_tissue::sim::CHECK_EVERY * myoface_tissue::sim::CONVERGED_CHECKS,
            "frame {k} again"
        );
    }
    println!("10 frames: {warm_total} iterations warm-started, {cold_total} from rest");
    assert!(
        warm_total < cold_total,
        "warm {warm_total} vs cold {cold_total}"
    );
}
