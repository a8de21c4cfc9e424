//! The jaw's three motions at equilibrium: protrusion (slide) moves the chin forward and back,
//! lateral deviation (twist) turns it to either side as mirror images, and the mandible region
//! of the skull and the lower teeth move with the jaw while the skull and the upper teeth stay.

mod common;

use myoface_tissue::model::BONE;
use myoface_tissue::rigid::RigidMesh;
use myoface_tissue::{Activations, FaceModel, TissueParams};

/// The chin's lowest landmark and one on the forehead, far from the mandible.
const CHIN: usize = 152;
const FOREHEAD: usize = 10;

fn model() -> &'static FaceModel {
    common::model(TissueParams::default().subdivision)
}

fn solve(name: &str, value: f32) -> Vec<[f32; 4]> {
    common::solve(model(), &[(name, value)])
}

fn moved(s: &[[f32; 4]], i: usize) -> [f32; 3] {
    common::displacement(model(), s, i)
}

fn norm(d: [f32; 3]) -> f32 {
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

#[test]
fn the_jaw_slide_moves_the_chin_forward_and_back() {
    let m = model();
    let full = m.jaw.max_slide_mm;
    let bone_chin = m.node(BONE, CHIN);
    for (value, sign) in [(1.0f32, 1.0f32), (0.0, -1.0)] {
        let s = solve("jaw_slide", value);
        let (skin, bone) = (moved(&s, CHIN), moved(&s, bone_chin));
        println!(
            "slide {value}: chin skin moved {skin:?}, bone {bone:?}; forehead {:?}",
            moved(&s, FOREHEAD)
        );
        // The mandible moves rigidly by the full protrusion; the soft chin goes most of the way.
        assert!(
            (bone[2] * sign - full).abs() < 0.01,
            "chin bone moved {bone:?}"
        );
        assert!(skin[2] * sign >= 0.5 * full, "chin skin moved {skin:?}");
        assert!(norm(moved(&s, FOREHEAD)) < 0.5, "the forehead moved");
    }
}

#[test]
fn the_jaw_twist_turns_the_chin_to_either_side_as_mirror_images() {
    let m = model();
    let to_left = solve("jaw_twist", 1.0);
    let to_right = solve("jaw_twist", 0.0);
    let bone_chin = m.node(BONE, CHIN);
    let (l, r) = (moved(&to_left, CHIN), moved(&to_right, CHIN));
    let (bl, br) = (moved(&to_left, bone_chin), moved(&to_right, bone_chin));
    println!(
        "twist to the left: chin moved {l:?} (bone {bl:?}); to the right: {r:?} (bone {br:?})"
    );
    // The subject's left is +x (the left mouth corner, 291, lies at +x). The mandible turns
    // about the vertical through the hinge, so the chin's bone swings sideways; the soft chin
    // goes most of the way with it.
    assert!(
        bl[0] > 0.0 && br[0] < 0.0,
        "the chin's bone moved {bl:?} and {br:?}"
    );
    assert!(
        l[0] >= 0.5 * bl[0] && r[0] <= 0.5 * br[0],
        "chin moved {l:?} and {r:?}"
    );
    let worst = common::mirror_difference(m, &to_left, &to_right);
    println!("largest mirror difference of the skin {worst:.3} mm");
    assert!(
        worst <= 0.5,
        "the two twists differ from mirror images by {worst} mm"
    );
}

fn rigid(m: &FaceModel, name: &str) -> RigidMesh {
    m.rigid
        .meshes
        .iter()
        .find(|r| r.name == name)
        .unwrap_or_else(|| panic!("no {name}"))
        .clone()
}

#[test]
fn the_mandible_region_and_the_lower_teeth_move_with_the_jaw() {
    let m = model();
    let mut a = Activations::neutral();
    a.set("jaw_rotation", 0.6).unwrap();
    a.set("jaw_twist", 0.8).unwrap();
    let motion = m.jaw.motion(a.jaw());
    let (posed, _) = m.pose(a.jaw());
    // Bone nodes: the chin's moves as the mandible does, the forehead's stays.
    let chin = m.node(BONE, CHIN);
    let r = glam::Vec3::from(m.rest[chin]);
    let expected = motion.point(r);
    let p = glam::Vec3::new(posed[chin][0], posed[chin][1], posed[chin][2]);
    assert!(
        (p - expected).length() < 1e-3,
        "chin bone at {p}, mandible puts it at {expected}"
    );
    let forehead = m.node(BONE, FOREHEAD);
    let f = glam::Vec3::new(posed[forehead][0], posed[forehead][1], posed[forehead][2]);
    assert!((f - glam::Vec3::from(m.rest[forehead])).length() < 1e-4);
    // Teeth: every lower tooth vertex moves rigidly with the mandible, the upper ones stay.
    let skin = m.rest_state();
    let lower = rigid(m, "teeth_lower");
    let (lower_posed, _) = lower.posed(&motion, &skin);
    for (q, r) in lower_posed.iter().zip(&lower.positions) {
        let e = motion.point(glam::Vec3::from(*r));
        assert!(
            (glam::Vec3::from(*q) - e).length() < 1e-3,
            "lower tooth at {q:?}, not {e}"
        );
    }
    let lowest_moved = lower_posed
        .iter()
        .zip(&lower.positions)
        .map(|(q, r)| (glam::Vec3::from(*q) - glam::Vec3::from(*r)).length())
        .fold(f32::INFINITY, f32::min);
    assert!(
        lowest_moved > 1.0,
        "a lower tooth moved only {lowest_moved} mm"
    );
    let upper = rigid(m, "teeth_upper");
    let (upper_posed, _) = upper.posed(&motion, &skin);
    assert_eq!(upper_posed, upper.positions, "the upper teeth moved");
}
