//! Bad input gives a clear error (or a documented clamp), never a panic and never a NaN in the
//! state.

mod common;

use myoface_tissue::assets::{BUNDLE_SIZE, GEOMETRY_MEMBER, ModelBundle, asset_dir};
use myoface_tissue::canonical::CanonicalMesh;
use myoface_tissue::cpu::{CpuSim, Threads};
use myoface_tissue::gpu::{GpuContext, GpuSim};
use myoface_tissue::{
    ACTIVATION_LEN, Activations, FaceModel, Simulator, StepMode, TissueError, TissueParams,
    simulate, solve_equilibrium,
};

fn bundle_bytes() -> Vec<u8> {
    std::fs::read(asset_dir().join("face_landmarker.task"))
        .expect("the model bundle; run `bash scripts/fetch-assets.sh`")
}

#[test]
fn truncated_bundle_is_named_corrupt() {
    let mut b = bundle_bytes();
    b.truncate(BUNDLE_SIZE / 2);
    let e = ModelBundle::from_bytes(b, "truncated.task".into()).unwrap_err();
    assert!(matches!(e, TissueError::AssetCorrupt { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("truncated.task") && msg.contains("fetch-assets.sh"),
        "{msg}"
    );
}

#[test]
fn flipped_byte_fails_the_checksum() {
    let mut b = bundle_bytes();
    b[1000] ^= 0xff;
    let e = ModelBundle::from_bytes(b, "flipped.task".into()).unwrap_err();
    assert!(e.to_string().contains("sha256"), "{e}");
}

#[test]
fn missing_bundle_names_the_fix() {
    let e =
        ModelBundle::open(std::path::Path::new("/nonexistent/face_landmarker.task")).unwrap_err();
    assert!(matches!(e, TissueError::AssetMissing { .. }));
    assert!(e.to_string().contains("MYOFACE_ASSETS"), "{e}");
}

#[test]
fn truncated_or_garbage_mesh_is_an_error() {
    let bundle = ModelBundle::open_default().unwrap();
    let good = bundle.member(GEOMETRY_MEMBER).unwrap();
    assert!(CanonicalMesh::from_binarypb(&good).is_ok());
    for cut in [1, 100, good.len() / 2, good.len() - 3] {
        let e = CanonicalMesh::from_binarypb(&good[..cut]).unwrap_err();
        assert!(matches!(e, TissueError::MeshMalformed(_)), "cut {cut}: {e}");
    }
    assert!(CanonicalMesh::from_binarypb(b"this is not a protobuf at all").is_err());
    assert!(bundle.member("no_such_member.tflite").is_err());
}

#[test]
fn activation_vectors_are_checked() {
    let e = Activations::from_slice(&[0.0; 55]).unwrap_err();
    assert!(
        e.to_string().contains("55 values given, expected 56"),
        "{e}"
    );
    let mut v = vec![0.0f32; ACTIVATION_LEN];
    v[3] = f32::NAN;
    let e = Activations::from_slice(&v).unwrap_err();
    assert!(
        e.to_string()
            .contains("frontalis_lateral_right (index 3) is NaN"),
        "{e}"
    );
    v[3] = 1.5;
    assert!(
        Activations::from_slice(&v)
            .unwrap_err()
            .to_string()
            .contains("outside [0, 1]")
    );
    let (a, clamped) = Activations::from_slice_clamped(&v).unwrap();
    assert_eq!((a.get(3), clamped), (1.0, 1));
    v[3] = f32::INFINITY;
    assert!(Activations::from_slice_clamped(&v).is_err());
    let mut a = Activations::neutral();
    let e = a.set("zygomatic_major", 0.5).unwrap_err();
    assert!(e.to_string().contains("unknown muscle"), "{e}");
    assert!(a.set("zygomaticus_major", -0.1).is_err());
    assert!(a.set("jaw_rotation", f32::NAN).is_err());
    assert_eq!(a, Activations::neutral(), "failed sets change nothing");
}

#[test]
fn invalid_parameters_are_named() {
    let p = TissueParams {
        time_step_ms: f32::NAN,
        ..Default::default()
    };
    assert!(
        p.validate()
            .unwrap_err()
            .to_string()
            .contains("time_step_ms")
    );
    let p = TissueParams {
        subdivision: 4,
        ..Default::default()
    };
    assert!(
        p.validate()
            .unwrap_err()
            .to_string()
            .contains("subdivision")
    );
    let mesh = CanonicalMesh::from_bundle(&ModelBundle::open_default().unwrap()).unwrap();
    assert!(myoface_tissue::FaceModel::build(&mesh, &p).is_err());
    // The numerical limits and the barrier are checked as the mechanics are.
    for (p, name) in [
        (
            TissueParams {
                contact_tolerance_mm: -0.01,
                ..Default::default()
            },
            "contact_tolerance_mm",
        ),
        (
            TissueParams {
                move_tolerance_mm: f32::INFINITY,
                ..Default::default()
            },
            "move_tolerance_mm",
        ),
        (
            TissueParams {
                barrier_floor: 0.6,
                ..Default::default()
            },
            "barrier_start",
        ),
    ] {
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains(name), "{name}: {e}");
    }
}

#[test]
fn a_bad_state_is_refused_and_the_old_one_kept() {
    let model = common::model(0);
    let mut sim = CpuSim::new(model, Threads::One);
    let before = sim.state().unwrap();
    let mut bad = before.clone();
    bad[5][1] = f32::NAN;
    assert!(sim.set_state(&bad).is_err());
    assert!(sim.set_state(&before[..10]).is_err());
    assert_eq!(sim.state().unwrap(), before);
    // A duration that is not finite, negative or too many steps is refused before any step
    // (an infinite one ran u32::MAX steps).
    for ms in [f32::NAN, f32::INFINITY, -1.0, 1e12] {
        let e = simulate(&mut sim, &Activations::neutral(), ms).unwrap_err();
        assert!(e.to_string().contains("duration_ms"), "{e}");
    }
    assert_eq!(sim.state().unwrap(), before);
    assert_eq!(
        simulate(&mut sim, &Activations::neutral(), 0.05).unwrap(),
        0
    );
    assert_eq!(simulate(&mut sim, &Activations::neutral(), 1.0).unwrap(), 5);
}

/// A good equilibrium at level 0, the activations that reached it, and the same model with
/// absurd muscle forces (1e30 N), which overflow the relaxation.
fn overflowing_model() -> (Vec<[f32; 4]>, Activations, FaceModel) {
    let model = common::model(0);
    let mut sim = CpuSim::new(model, Threads::One);
    let mut a = Activations::neutral();
    a.set("zygomaticus_major", 1.0).unwrap();
    solve_equilibrium(&mut sim, &a).unwrap();
    let mut huge = model.clone();
    huge.params.muscle_force_scale = 1e30;
    (sim.state().unwrap(), a, huge)
}

/// The solver reports the overflow and leaves the last good state.
fn assert_unstable_solve_restores(sim: &mut dyn Simulator, good: &[[f32; 4]], a: &Activations) {
    sim.set_state(good).unwrap();
    let r = solve_equilibrium(sim, a);
    let s = sim.state().unwrap();
    assert!(
        s.iter().flatten().all(|v| v.is_finite()),
        "state must stay finite"
    );
    let e = r.expect_err("forces of 1e30 N cannot converge");
    assert!(matches!(e, TissueError::Unstable(_)), "{e}");
    assert_eq!(s, good);
}

#[test]
fn an_unstable_solve_restores_the_previous_state() {
    let (good, a, huge) = overflowing_model();
    assert_unstable_solve_restores(&mut CpuSim::new(&huge, Threads::One), &good, &a);
}

#[test]
fn an_unstable_gpu_solve_restores_the_previous_state() {
    let (good, a, huge) = overflowing_model();
    let gpu =
        GpuContext::new_fallback().unwrap_or_else(|e| panic!("this test needs a GPU adapter: {e}"));
    assert_unstable_solve_restores(&mut GpuSim::new(&gpu, &huge).unwrap(), &good, &a);
}

/// A state that a run outside a solve made non-finite (`run` leaves it so, as documented) is
/// named as such by the next solve or run, which had blamed a `state` parameter that the
/// caller never gave ("contains NaN or infinity", from failing to put it back).
#[test]
fn a_solve_from_a_non_finite_state_says_so() {
    let model = common::model(0);
    let mut sim = CpuSim::new(model, Threads::One);
    // The skin a thousand light years away: finite, so set_state takes it.
    let mut far = model.rest_state();
    for p in &mut far[..model.vertex_count()] {
        p[0] *= 1e30;
    }
    sim.set_state(&far).unwrap();
    let r = sim.run(10, StepMode::Relax).unwrap();
    assert!(!r.is_finite(), "{r}");
    let state = sim.state().unwrap();
    assert!(state.iter().flatten().any(|v| !v.is_finite()));
    let a = Activations::neutral();
    let e = solve_equilibrium(&mut sim, &a).unwrap_err();
    assert!(
        e.to_string().contains("not finite before this solve"),
        "{e}"
    );
    let e = simulate(&mut sim, &a, 1.0).unwrap_err();
    assert!(
        e.to_string().contains("not finite before this solve"),
        "{e}"
    );
}

#[test]
fn a_solve_out_of_budget_says_what_converged_means() {
    let mut model = common::model(0).clone();
    model.params.max_iterations = 20;
    let mut sim = CpuSim::new(&model, Threads::One);
    let mut a = Activations::neutral();
    a.set("zygomaticus_major", 1.0).unwrap();
    let eq = solve_equilibrium(&mut sim, &a).unwrap();
    assert!(!eq.converged, "{eq:?}");
    assert_eq!(eq.iterations, 20);
    let m = eq.failure_message(&model.params);
    assert!(m.contains("within 20 iterations"), "{m}");
    assert!(
        m.contains(
            "force correction below 1.00e-3 mm and its move below 3.00e-3 mm at 2 checks in a \
             row, 10 iterations apart"
        ),
        "{m}"
    );
    // The jaw's increments count against the budget too, and leave the final relaxation its
    // 20: a full opening in a budget of 20 used 4,500 iterations and reported an infinite
    // residual.
    a.set("jaw_rotation", 1.0).unwrap();
    let eq = solve_equilibrium(&mut sim, &a).unwrap();
    assert!(!eq.converged, "{eq:?}");
    assert_eq!(eq.iterations, 20, "{eq:?}");
    assert!(eq.residual_mm.is_finite(), "{eq:?}");
    let mut model = common::model(0).clone();
    model.params.max_iterations = 100;
    let mut sim = CpuSim::new(&model, Threads::One);
    let eq = solve_equilibrium(&mut sim, &a).unwrap();
    assert_eq!(eq.iterations, 100, "{eq:?}");
    assert!(eq.residual_mm.is_finite(), "{eq:?}");
}
