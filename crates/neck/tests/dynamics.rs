//! The dynamics are right: the articulated-body algorithm equals a mass-matrix solve, energy is
//! kept without dissipation, and the unsupported head falls into flexion.

use glam::{DQuat, DVec3};
use myoface_neck::multibody::{DOF, JOINTS, JointState, solve_spd};
use myoface_neck::plant::{Plant, PlantParams};
use myoface_neck::spatial::Force;
use rand::{RngExt, SeedableRng};

fn random_state(rng: &mut impl rand::Rng) -> JointState {
    let mut s = JointState::default();
    for i in 0..JOINTS {
        let axis = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        s.rotation[i] = DQuat::from_scaled_axis(axis * 0.3);
        s.velocity[i] = DVec3::new(
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
        );
    }
    s
}

#[test]
fn articulated_body_equals_mass_matrix_solve() {
    let plant = Plant::default_model();
    let mb = &plant.body;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut worst = 0f64;
    for _ in 0..20 {
        let s = random_state(&mut rng);
        let k = mb.kinematics(&s);
        let v3 = |rng: &mut rand_chacha::ChaCha8Rng, r: f64| {
            DVec3::new(
                rng.random_range(-r..r),
                rng.random_range(-r..r),
                rng.random_range(-r..r),
            )
        };
        let tau: [DVec3; JOINTS] = std::array::from_fn(|_| v3(&mut rng, 5.0));
        let f_ext: [Force; JOINTS] = std::array::from_fn(|_| Force {
            n: v3(&mut rng, 1.0),
            f: v3(&mut rng, 20.0),
        });
        let aba = mb.forward_dynamics(&s, &k, &tau, &f_ext, true);
        let h = mb.mass_matrix(&k);
        let bias = mb.inverse_dynamics(&s, &k, &[DVec3::ZERO; JOINTS], &f_ext, true);
        let rhs: Vec<f64> = (0..DOF)
            .map(|d| tau[d / 3][d % 3] - bias[d / 3][d % 3])
            .collect();
        let crba = solve_spd(&h, &rhs).expect("the mass matrix is positive definite");
        // And inverse dynamics of the ABA accelerations gives back the torques.
        let back = mb.inverse_dynamics(&s, &k, &aba, &f_ext, true);
        for d in 0..DOF {
            let (a, c) = (aba[d / 3][d % 3], crba[d]);
            worst = worst.max((a - c).abs() / c.abs().max(1.0));
            assert!((back[d / 3][d % 3] - tau[d / 3][d % 3]).abs() < 1e-9 * 5.0_f64.max(1.0));
        }
    }
    println!("worst difference ABA vs CRBA: {worst:.2e} (relative, floor 1 rad/s^2)");
    assert!(worst <= 1e-9, "{worst:e}");
}

#[test]
fn energy_is_kept_without_gravity_damping_and_muscles() {
    let params = PlantParams {
        gravity: false,
        damping_scale: 0.0,
        muscles: false,
        ..Default::default()
    };
    let mut plant = Plant::new(&myoface_neck::data::NeckData::default_model(), params);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut state = random_state(&mut rng);
    for v in &mut state.velocity {
        *v *= 0.5;
    }
    plant.set_state(state);
    let e0 = plant.energy();
    let u = vec![0.0; plant.muscles.len()];
    let steps = (2.0 / plant.params.dt) as usize;
    let mut worst = 0f64;
    for s in 0..steps {
        plant.step(&u);
        if s % 40 == 0 {
            worst = worst.max((plant.energy() - e0).abs() / e0);
        }
    }
    println!("energy {e0:.4} J, worst relative change over 2 s: {worst:.2e}");
    assert!(worst <= 1e-3, "{worst:e}");
}

#[test]
fn unsupported_head_falls_into_flexion() {
    let params = PlantParams {
        muscles: false,
        ..Default::default()
    };
    let mut plant = Plant::new(&myoface_neck::data::NeckData::default_model(), params);
    let u = vec![0.0; plant.muscles.len()];
    let mut pitch = Vec::new();
    for s in 0..4000 {
        plant.step(&u);
        if s % 400 == 399 {
            pitch.push(plant.head_orientation()[1].to_degrees());
        }
    }
    println!("head pitch each 0.1 s without muscles (deg): {pitch:.1?}");
    let [yaw, p, roll] = plant.head_orientation().map(f64::to_degrees);
    assert!(p < -20.0, "the head flexes (face down): pitch {p:.1} deg");
    assert!(
        yaw.abs() < 0.5 && roll.abs() < 0.5,
        "and stays in the sagittal plane: {yaw} {roll}"
    );
}
