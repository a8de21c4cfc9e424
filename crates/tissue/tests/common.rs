//! Shared by the tissue tests: building models once per level and random activations.
#![allow(dead_code)]

use std::sync::{Mutex, OnceLock};

use myoface_tissue::{ACTIVATION_LEN, Activations, FaceModel, TissueParams};
use rand::{RngExt, SeedableRng};

/// The model at a subdivision level with default parameters, built once per test binary.
pub fn model(level: u32) -> &'static FaceModel {
    static MODELS: OnceLock<Mutex<Vec<(u32, &'static FaceModel)>>> = OnceLock::new();
    let mut models = MODELS.get_or_init(Default::default).lock().unwrap();
    if let Some((_, m)) = models.iter().find(|(l, _)| *l == level) {
        return m;
    }
    let params = TissueParams {
        subdivision: level,
        ..TissueParams::default()
    };
    let m: &'static FaceModel = Box::leak(Box::new(
        FaceModel::load_default(&params).unwrap_or_else(|e| panic!("{e}")),
    ));
    models.push((level, m));
    m
}

/// A random activation vector in [0, 1]^56, reproducible from `seed`.
pub fn random_activations(seed: u64) -> Activations {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let v: Vec<f32> = (0..ACTIVATION_LEN)
        .map(|_| rng.random_range(0.0..=1.0))
        .collect();
    Activations::from_slice(&v).unwrap()
}

/// Distance between two points.
pub fn dist(a: [f32; 4], b: [f32; 4]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Neutral activations with the values of `(name, value)` set.
pub fn activations(settings: &[(&str, f32)]) -> Activations {
    let mut a = Activations::neutral();
    for (name, v) in settings {
        a.set(name, *v).unwrap();
    }
    a
}

/// The equilibrium state from rest for activations set by `(name, value)`, on the CPU twin;
/// the solve must converge.
pub fn solve(m: &FaceModel, settings: &[(&str, f32)]) -> Vec<[f32; 4]> {
    use myoface_tissue::cpu::{CpuSim, Threads};
    use myoface_tissue::{Simulator, solve_equilibrium};
    let a = activations(settings);
    let mut sim = CpuSim::new(m, Threads::All);
    let eq = solve_equilibrium(&mut sim, &a).unwrap();
    assert!(eq.converged, "{settings:?}: {eq:?}");
    sim.state().unwrap()
}

/// How far node `i` of a state lies from its rest position, mm.
pub fn displacement(m: &FaceModel, s: &[[f32; 4]], i: usize) -> [f32; 3] {
    let r = m.rest[i];
    [s[i][0] - r[0], s[i][1] - r[1], s[i][2] - r[2]]
}

/// The largest distance between a skin vertex of `a` and the mirror image (x -> -x) of its
/// mirror vertex in `b`, mm: 0 when the two states are mirror images.
pub fn mirror_difference(m: &FaceModel, a: &[[f32; 4]], b: &[[f32; 4]]) -> f32 {
    (0..m.vertex_count())
        .map(|v| {
            let (p, q) = (a[v], b[m.mirror[v] as usize]);
            ((p[0] + q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .fold(0.0f32, f32::max)
}
