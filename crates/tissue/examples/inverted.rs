//! Finds inverted elements after the equilibrium for random activations (debugging aid).
use myoface_tissue::cpu::{CpuSim, Threads};
use myoface_tissue::model::tet_volumes;
use myoface_tissue::*;
use rand::{RngExt, SeedableRng};
fn main() -> Result<()> {
    let level: u32 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let seed: u64 = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let jaw_only = std::env::args().nth(3).is_some();
    let mut params: TissueParams = match std::env::var("PARAMS") {
        Ok(j) => serde_json::from_str(&j).expect("PARAMS json"),
        Err(_) => TissueParams::default(),
    };
    params.subdivision = level;
    let model = FaceModel::load_default(&params)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut v: Vec<f32> = (0..ACTIVATION_LEN)
        .map(|_| rng.random_range(0.0..=1.0))
        .collect();
    if jaw_only {
        for x in &mut v[..52] {
            *x = 0.0;
        }
    }
    if let Ok(r) = std::env::var("ROT") {
        v[52] = r.parse().unwrap();
        v[53] = 0.5;
        v[54] = 0.5;
    }
    println!("jaw {:?}", &v[52..]);
    let a = Activations::from_slice(&v)?;
    let mut sim = CpuSim::new(&model, Threads::All);
    let eq = solve_equilibrium(&mut sim, &a)?;
    println!("{eq:?}");
    let s = sim.state()?;
    let vc = model.vertex_count();
    for (k, pr) in model.prisms.iter().enumerate() {
        let p = pr
            .nodes
            .map(|i| glam::Vec3::from_slice(&s[i as usize][..3]));
        let t = tet_volumes(&p);
        if t.iter().sum::<f32>() <= 0.0 {
            println!(
                "prism {k} layer {} vertices {:?} tets {:?} rest {:.2} mandible w {:?}",
                pr.nodes[0] as usize / vc,
                [
                    pr.nodes[0] as usize % vc,
                    pr.nodes[1] as usize % vc,
                    pr.nodes[2] as usize % vc
                ],
                t,
                pr.rest_volume,
                [
                    model.mandible_weight[pr.nodes[0] as usize % vc],
                    model.mandible_weight[pr.nodes[1] as usize % vc],
                    model.mandible_weight[pr.nodes[2] as usize % vc]
                ]
            );
        }
    }
    Ok(())
}
