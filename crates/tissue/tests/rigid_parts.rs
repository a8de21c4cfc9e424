//! The rigid parts stay joined to the soft face when the jaw opens, and the head shell meets the
//! face without a crease.

mod common;

use myoface_tissue::cpu::{CpuSim, Threads};
use myoface_tissue::rigid::RigidMesh;
use myoface_tissue::{Activations, FaceModel, Simulator, TissueParams, solve_equilibrium};

fn head_shell(model: &FaceModel) -> &RigidMesh {
    model
        .rigid
        .meshes
        .iter()
        .find(|m| m.name == "head")
        .expect("a head shell")
}

fn length(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The head shell's edge is drawn on the face's edge, and with the jaw fully open the band of
/// the shell behind it keeps its shape to within 20 mm (15 mm measured, at the chin, where the skin lags the
/// mandible that the shell behind its edge follows).
/// Fixed to the skull behind its edge, the band from the opened chin back to the rest jaw line
/// deformed by 50 mm (and, before the edge was joined to the skin, the rest jaw
/// line stood in front of the opened face, where a face detector took it for the chin).
#[test]
fn the_head_shell_stays_joined_to_the_face_when_the_jaw_opens() {
    let model = common::model(TissueParams::default().subdivision);
    let mut a = Activations::neutral();
    a.set("jaw_rotation", 1.0).unwrap();
    let mut sim = CpuSim::new(model, Threads::All);
    assert!(solve_equilibrium(&mut sim, &a).unwrap().converged);
    let skin = sim.state().unwrap();
    let shell = head_shell(model);
    assert!(!shell.joined_to_skin.is_empty());
    let motion = model.jaw.motion(a.jaw());
    let (posed, _) = shell.posed(&motion, &skin);
    for &(v, s) in &shell.joined_to_skin {
        let p = skin[s as usize];
        assert_eq!(posed[v as usize], [p[0], p[1], p[2]]);
    }
    // The same shell with everything behind its edge fixed to the skull, for comparison.
    let mut fixed = shell.clone();
    fixed.jaw_weights.iter_mut().for_each(|w| *w = 0.0);
    let (fixed_posed, _) = fixed.posed(&motion, &skin);
    // How far the shell's edges from the joined ring to the ring behind it change, as vectors.
    let joined: std::collections::HashSet<u32> =
        shell.joined_to_skin.iter().map(|&(v, _)| v).collect();
    let band_change = |p: &[[f32; 3]]| {
        shell
            .triangles
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .filter(|(i, j)| joined.contains(i) && !joined.contains(j))
            .map(|(i, j)| {
                let (i, j) = (i as usize, j as usize);
                let r = &shell.positions;
                let now = [p[j][0] - p[i][0], p[j][1] - p[i][1], p[j][2] - p[i][2]];
                let rest = [r[j][0] - r[i][0], r[j][1] - r[i][1], r[j][2] - r[i][2]];
                length(now, rest)
            })
            .fold(0.0f32, f32::max)
    };
    let (change, fixed_change) = (band_change(&posed), band_change(&fixed_posed));
    println!(
        "jaw open: the band behind the shell's edge changes by at most {change:.2} mm \
         ({fixed_change:.2} mm with the shell behind the edge fixed to the skull)"
    );
    assert!(
        change <= 20.0,
        "the band behind the shell's edge changes by {change} mm"
    );
}

/// The head shell leaves the face's edge along the face's own surface, so no crease shows where
/// they meet: along the upper face's edge (above the eyes' corners, the forehead and temples), the
/// shell's first band rises out of the face's tangent plane by at most 15 degrees (7.4 on average
/// and 11.2 at most today). When the shell's rings left the edge straight for their path over the
/// head, the band stood at up to 24 degrees to that plane (15 on average), a crease in every
/// render.
#[test]
fn the_head_shell_leaves_the_face_along_its_surface() {
    let model = common::model(TissueParams::default().subdivision);
    let shell = head_shell(model);
    let normals = model.surface.vertex_normals();
    let k = shell.joined_to_skin.len();
    let mut angles = Vec::new();
    for (i, &(edge, skin)) in shell.joined_to_skin.iter().enumerate() {
        let p = model.surface.positions[skin as usize];
        if p[1] < 27.0 {
            continue;
        }
        // The rings follow the edge ring vertex for vertex: the next ring's vertex is k on.
        assert_eq!(edge as usize, k + i);
        let q = shell.positions[2 * k + i];
        let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
        let n = normals[skin as usize];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let out_of_plane = (d[0] * n[0] + d[1] * n[1] + d[2] * n[2]).abs() / len;
        angles.push(out_of_plane.asin().to_degrees());
    }
    let largest = angles.iter().copied().fold(0.0f32, f32::max);
    println!(
        "the shell's first band over {} edge vertices of the upper face: {:.1} degrees out of \
         the face's tangent plane on average, {largest:.1} at most",
        angles.len(),
        angles.iter().sum::<f32>() / angles.len() as f32
    );
    assert!(largest <= 15.0, "{largest} degrees");
}
