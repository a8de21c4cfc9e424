//! Residual history of the equilibrium solver and the nodes that hold it up (tuning aid).
use myoface_tissue::cpu::{CpuSim, StepInputs, Threads, step_node};
use myoface_tissue::*;
fn main() -> Result<()> {
    let level: u32 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let muscle = std::env::args()
        .nth(2)
        .unwrap_or("zygomaticus_major".into());
    let params = TissueParams {
        subdivision: level,
        ..Default::default()
    };
    let model = FaceModel::load_default(&params)?;
    let mut sim = CpuSim::new(&model, Threads::All);
    let mut a = Activations::neutral();
    if muscle.chars().next().is_some_and(|c| c.is_ascii_digit()) {
        use rand::{RngExt, SeedableRng};
        for seed in muscle.split(',').map(|s| s.parse::<u64>().unwrap()) {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let v: Vec<f32> = (0..ACTIVATION_LEN)
                .map(|_| rng.random_range(0.0..=1.0))
                .collect();
            a = Activations::from_slice(&v)?;
            println!("{seed}: {:?}", solve_equilibrium(&mut sim, &a)?);
        }
    } else {
        a.set(&muscle, 1.0)?;
    }
    sim.set_activations(&a)?;
    for _ in 0..6 {
        let r = sim.run(500, StepMode::Relax)?;
        print!(" {:.1e}", r);
    }
    println!();
    let s = sim.state()?;
    let (rest, normals) = model.pose(a.jaw());
    let mut pose = rest;
    pose.extend(normals);
    let recs = model.muscle_records(&a);
    let inp = StepInputs {
        uniforms: StepMode::Relax.uniforms(&model),
        state_in: &s,
        pose: &pose,
        model: &model,
        muscles: &recs,
    };
    let mut res: Vec<(f32, usize)> = (0..model.node_count())
        .map(|i| (step_node(&inp, i).2, i))
        .collect();
    res.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap());
    let v = model.vertex_count();
    for &(r, i) in &res[..8] {
        println!(
            "node {i} layer {} vertex {} residual {r:.2e} pos {:?} rest {:?} vel {:?} depth {:.2}",
            i / v,
            i % v,
            s[i],
            model.rest[i],
            s[model.node_count() + i],
            model.depth[i % v]
        );
    }
    Ok(())
}
