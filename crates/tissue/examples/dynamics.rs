//! Runs the dynamics for a random activation vector and reports the first non-finite node
//! (debugging aid).
use myoface_tissue::cpu::{CpuSim, Threads};
use myoface_tissue::*;
use rand::{RngExt, SeedableRng};
fn main() -> Result<()> {
    let level: u32 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let seed: u64 = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(7);
    let params = TissueParams {
        subdivision: level,
        ..Default::default()
    };
    let model = FaceModel::load_default(&params)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let v: Vec<f32> = (0..ACTIVATION_LEN)
        .map(|_| rng.random_range(0.0..=1.0))
        .collect();
    let a = Activations::from_slice(&v)?;
    let mut sim = CpuSim::new(&model, Threads::One);
    for k in 0..100 {
        let r = sim.run_dynamics(10, &a)?;
        let s = sim.state()?;
        if let Some(i) = s.iter().position(|p| p.iter().any(|x| !x.is_finite())) {
            println!(
                "step {} residual {r}: node {i} (layer {}, vertex {}) = {:?}",
                k * 10,
                i / model.vertex_count(),
                i % model.vertex_count(),
                s[i]
            );
            return Ok(());
        }
        if k % 10 == 0 {
            println!("step {} residual {r:.3e} jaw {:?}", k * 10, sim.jaw());
        }
    }
    println!("finite");
    worst(&model, &sim.state()?, &a);
    Ok(())
}

/// Prints the node with the largest residual and the volume ratios of its elements.
#[allow(dead_code)]
pub fn worst(model: &FaceModel, s: &[[f32; 4]], a: &Activations) {
    use myoface_tissue::cpu::{StepInputs, step_node};
    let (rest, normals) = model.pose(a.jaw());
    let mut pose = rest;
    pose.extend(normals);
    let recs = model.muscle_records(a);
    let inp = StepInputs {
        uniforms: StepMode::Dynamics.uniforms(model),
        state_in: s,
        pose: &pose,
        model,
        muscles: &recs,
    };
    let (r, i) = (0..model.node_count())
        .map(|i| (step_node(&inp, i).2, i))
        .fold((0.0f32, 0), |a, b| if b.0 > a.0 { b } else { a });
    let vc = model.vertex_count();
    println!(
        "worst node {i} layer {} vertex {} residual {r} vel {:?}",
        i / vc,
        i % vc,
        s[model.node_count() + i]
    );
    let vols = model.prism_volumes(s);
    let nr = model.nodes[i];
    let nx = model.nodes[i + 1];
    for er in &model.element_refs[nr.element_start as usize..nx.element_start as usize] {
        let pr = &model.prisms[er.element as usize];
        println!(
            "  element {} J {:.3}",
            er.element,
            vols[er.element as usize] / pr.rest_volume
        );
    }
}
