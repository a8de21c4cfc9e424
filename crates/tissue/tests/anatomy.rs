//! Anatomy at equilibrium, one muscle pair fully active at a time, measured at the landmarks
//! that the model's vertices still are (default subdivision level).

mod common;

use myoface_tissue::muscles::MUSCLES;
use myoface_tissue::{FaceModel, TissueParams};

fn model() -> &'static FaceModel {
    common::model(TissueParams::default().subdivision)
}

/// Equilibrium skin positions for activations set by `(name, value)`.
fn solve(settings: &[(&str, f32)]) -> Vec<[f32; 4]> {
    common::solve(model(), settings)
}

fn rest(i: usize) -> [f32; 4] {
    let p = model().rest[i];
    [p[0], p[1], p[2], 0.0]
}

fn delta(s: &[[f32; 4]], i: usize) -> [f32; 3] {
    common::displacement(model(), s, i)
}

#[test]
fn zygomaticus_major_lifts_the_mouth_corners_up_and_out() {
    let s = solve(&[("zygomaticus_major", 1.0)]);
    for (i, outward) in [(61usize, -1.0f32), (291, 1.0)] {
        let d = delta(&s, i);
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        // The up-and-outward part: the move in the face's frontal plane (x out, y up).
        let up_and_out = (d[0] * d[0] + d[1] * d[1]).sqrt();
        println!("corner {i}: moved {d:?}, {len:.2} mm, {up_and_out:.2} mm up and out");
        assert!(d[1] > 0.0 && d[0] * outward > 0.0, "corner {i} moved {d:?}");
        assert!(
            (4.0..=15.0).contains(&up_and_out) && len <= 15.0,
            "corner {i} moved {up_and_out} mm up and out, {len} mm in all"
        );
    }
}

#[test]
fn depressor_anguli_oris_pulls_the_corners_down() {
    let s = solve(&[("depressor_anguli_oris", 1.0)]);
    for i in [61usize, 291] {
        let d = delta(&s, i);
        println!("corner {i}: moved {d:?}");
        assert!(d[1] <= -3.0, "corner {i} moved {d:?}");
    }
}

/// FACS's AU10 at full strength lifts the upper lip far enough to show the upper front teeth;
/// the lower lip stays where it is.
#[test]
fn levator_labii_superioris_raises_the_upper_lip() {
    let s = solve(&[("levator_labii_superioris", 1.0)]);
    for (i, least) in [(0usize, 2.0f32), (13, 2.0), (39, 3.0), (269, 3.0)] {
        let d = delta(&s, i);
        println!("upper lip {i}: moved {d:?}");
        assert!(d[1] >= least, "upper lip {i} rose only {} mm", d[1]);
    }
    for i in [14usize, 17] {
        let d = delta(&s, i);
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        println!("lower lip {i}: moved {d:?}");
        assert!(len <= 1.0, "lower lip {i} moved {len} mm");
    }
}

#[test]
fn medial_frontalis_raises_the_inner_brows() {
    let s = solve(&[("frontalis_medial", 1.0)]);
    for i in [107usize, 336] {
        let d = delta(&s, i);
        println!("inner brow {i}: moved {d:?}");
        assert!(d[1] >= 3.0, "inner brow {i} moved {d:?}");
    }
}

#[test]
fn corrugator_draws_the_brows_together() {
    let s = solve(&[("corrugator_supercilii", 1.0)]);
    let before = common::dist(rest(107), rest(336));
    let after = common::dist(s[107], s[336]);
    println!("inner brows {before:.2} mm apart at rest, {after:.2} mm with the corrugator");
    assert!(before - after >= 2.0, "{before} -> {after}");
}

#[test]
fn jaw_rotation_parts_the_lips() {
    let s = solve(&[("jaw_rotation", 1.0)]);
    let gap = common::dist(s[13], s[14]);
    println!(
        "inner lips 13-14: {:.2} mm at rest, {gap:.2} mm open",
        common::dist(rest(13), rest(14))
    );
    assert!(gap >= 15.0, "lips only {gap} mm apart");
}

#[test]
fn palpebral_orbicularis_closes_the_eyes() {
    let s = solve(&[
        ("orbicularis_oculi_palpebral_upper", 1.0),
        ("orbicularis_oculi_palpebral_lower", 1.0),
    ]);
    for (up, low) in [(159usize, 145usize), (386, 374)] {
        let gap = common::dist(s[up], s[low]);
        println!(
            "lids {up}-{low}: {:.2} mm at rest, {gap:.2} mm closed",
            common::dist(rest(up), rest(low))
        );
        assert!(gap <= 1.0, "eye {up}-{low} still {gap} mm open");
    }
}

/// Every one of the 26 pairs, one side at a time: the skin of the left side's equilibrium is the
/// mirror image of the right side's.
#[test]
fn left_and_right_activations_are_mirror_images() {
    let m = model();
    let mut worst = (0.0f32, "");
    for pair in MUSCLES.iter().map(|spec| spec.name) {
        let left = solve(&[(&format!("{pair}_left"), 1.0)]);
        let right = solve(&[(&format!("{pair}_right"), 1.0)]);
        let pair_worst = common::mirror_difference(m, &left, &right);
        println!("{pair}: largest mirror difference {pair_worst:.3} mm");
        if pair_worst > worst.0 {
            worst = (pair_worst, pair);
        }
    }
    assert!(
        worst.0 <= 0.5,
        "left and right differ by {} mm for {}",
        worst.0,
        worst.1
    );
}
