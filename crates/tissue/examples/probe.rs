//! Prints the model's size and the equilibrium displacement of a few landmarks for each muscle
//! pair at full activation: the quick look used to tune the muscle table.
use myoface_tissue::cpu::{CpuSim, Threads};
use myoface_tissue::*;

fn main() -> Result<()> {
    let level: u32 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let only: Option<String> = std::env::args().nth(2);
    let mut params: TissueParams = match std::env::var("PARAMS") {
        Ok(j) => serde_json::from_str(&j).expect("PARAMS json"),
        Err(_) => TissueParams::default(),
    };
    params.subdivision = level;
    let t = std::time::Instant::now();
    let model = FaceModel::load_default(&params)?;
    println!(
        "level {level}: {} vertices, {} nodes, {} springs, {} prisms, built in {:?}, face width {:.1} mm",
        model.vertex_count(),
        model.node_count(),
        model.unique_springs,
        model.prisms.len(),
        t.elapsed(),
        model.face_width
    );
    let rest = model.rest_state();
    let ids = [61usize, 291, 107, 336, 13, 14, 159, 145];
    let mut controls: Vec<String> = muscles::MUSCLES
        .iter()
        .map(|m| m.name.to_string())
        .collect();
    controls.push("jaw_rotation".into());
    for name in controls {
        if only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let mut sim = CpuSim::new(&model, Threads::All);
        let mut a = Activations::neutral();
        a.set(&name, 1.0)?;
        if name.starts_with("orbicularis_oculi_palpebral") {
            a.set("orbicularis_oculi_palpebral_upper", 1.0)?;
            a.set("orbicularis_oculi_palpebral_lower", 1.0)?;
        }
        let t = std::time::Instant::now();
        let eq = solve_equilibrium(&mut sim, &a)?;
        let s = sim.state()?;
        print!(
            "{name:40} it {:5} r {:.1e} {:6.0?} |",
            eq.iterations,
            eq.residual_mm,
            t.elapsed()
        );
        for &i in &ids {
            let d = [
                s[i][0] - rest[i][0],
                s[i][1] - rest[i][1],
                s[i][2] - rest[i][2],
            ];
            print!(" {i}:({:+.1},{:+.1},{:+.1})", d[0], d[1], d[2]);
        }
        let gap = |a: usize, b: usize| {
            ((s[a][0] - s[b][0]).powi(2)
                + (s[a][1] - s[b][1]).powi(2)
                + (s[a][2] - s[b][2]).powi(2))
            .sqrt()
        };
        println!(
            " lip {:.1} eyeR {:.1} eyeL {:.1} brows {:.1}",
            gap(13, 14),
            gap(159, 145),
            gap(386, 374),
            gap(107, 336)
        );
    }
    Ok(())
}
