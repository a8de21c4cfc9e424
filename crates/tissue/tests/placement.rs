//! The model's landmarks (`myoface_tissue::placement`): points carried by the skin's triangles,
//! on the lid and lip margins where the landmark is one of a margin's, mirror symmetric, the same
//! at every subdivision level, and the canonical vertices themselves when the placement is off.

mod common;

use std::collections::HashSet;

use glam::Vec3;
use myoface_tissue::placement::opening_margins;
use myoface_tissue::{FaceModel, TissueParams, landmarks};

fn rest_landmarks(m: &FaceModel) -> Vec<Vec3> {
    m.landmark_positions(&m.rest_state())
        .into_iter()
        .map(Vec3::from)
        .collect()
}

#[test]
fn without_the_placement_the_landmarks_are_the_vertices() {
    let m = FaceModel::load_default(&TissueParams {
        detector_landmarks: false,
        ..TissueParams::default()
    })
    .unwrap_or_else(|e| panic!("{e}"));
    for (i, p) in m.landmark_positions(&m.rest_state()).iter().enumerate() {
        assert_eq!(*p, m.surface.positions[i], "landmark {i}");
    }
}

/// Each landmark is carried by one triangle of the skin: barycentric weights summing to 1 (a
/// foot above a ridge or beyond the outer edge lies outside its triangle, by less than the
/// triangle's size) and a height of at most 5 mm. The landmarks of the lid margins and the inner
/// lips are points of one edge of their margin, at no height. The landmarks move from the
/// vertices by millimetres; those of the outer edge may leave it, and the top of the forehead
/// (10) does.
#[test]
fn the_landmarks_are_carried_by_the_skin_and_margins_keep_theirs() {
    let m = common::model(TissueParams::default().subdivision);
    let triangles: HashSet<[u32; 3]> = m
        .surface
        .triangles
        .iter()
        .map(|t| {
            let mut s = *t;
            s.sort_unstable();
            s
        })
        .collect();
    let loops = opening_margins(&m.surface);
    assert_eq!(loops.len(), 3, "the mouth and the two eyes");
    let loop_of = |v: u32| loops.iter().position(|l| l.contains(&v));
    let forehead = m.landmarks[10];
    assert!(
        forehead.weights.iter().filter(|&&w| w > 0.0).count() == 3,
        "landmark 10 stayed on the outer edge: {forehead:?}"
    );
    let least_weight = m
        .landmarks
        .iter()
        .flat_map(|l| l.weights)
        .fold(f32::MAX, f32::min);
    println!("the least barycentric weight: {least_weight:.3}");
    for (i, l) in m.landmarks.iter().enumerate() {
        let sum: f32 = l.weights.iter().sum();
        assert!(
            (sum - 1.0).abs() < 1e-5,
            "landmark {i}: weights {:?}",
            l.weights
        );
        // The foot of a point above a ridge lies a little outside its triangle.
        assert!(
            l.weights.iter().all(|&w| w >= -1.0),
            "landmark {i}: {:?}",
            l.weights
        );
        match loop_of(i as u32) {
            Some(k) => {
                assert_eq!(l.height_mm, 0.0, "landmark {i} left its margin: {l:?}");
                for (&v, &w) in l.vertices.iter().zip(&l.weights) {
                    assert!(
                        w == 0.0 || loop_of(v) == Some(k),
                        "landmark {i} left its edge: {l:?}"
                    );
                }
            }
            None => {
                let mut t = l.vertices;
                t.sort_unstable();
                assert!(
                    triangles.contains(&t),
                    "landmark {i} is on no triangle: {l:?}"
                );
            }
        }
    }
    let heights: Vec<f32> = m.landmarks.iter().map(|l| l.height_mm.abs()).collect();
    let highest = heights.iter().fold(0.0f32, |a, &b| a.max(b));
    println!(
        "landmarks lie {:.2} mm off the skin on average, {highest:.2} mm at most",
        heights.iter().sum::<f32>() / heights.len() as f32,
    );
    assert!(highest < 5.0, "a landmark {highest} mm off the skin");
    let moved: Vec<f32> = rest_landmarks(m)
        .iter()
        .enumerate()
        .map(|(i, p)| (*p - Vec3::from(m.surface.positions[i])).length())
        .collect();
    let (mean, largest) = (
        moved.iter().sum::<f32>() / moved.len() as f32,
        moved.iter().fold(0.0f32, |a, &b| a.max(b)),
    );
    println!("landmarks lie {mean:.2} mm from their vertices on average, {largest:.2} mm at most");
    assert!(mean > 1.0 && largest < 12.0, "{mean} {largest}");
}

/// The left landmarks are the right ones' mirror images, and those of the midline lie on it, to
/// within a tenth of a millimetre (0.0000 mm today: the fitted points are mirror symmetric, and
/// a landmark is its point wherever the triangle that carries it is).
#[test]
fn the_landmarks_are_mirror_symmetric() {
    let m = common::model(TissueParams::default().subdivision);
    let asymmetry = |p: &[Vec3]| {
        (0..p.len())
            .map(|i| (p[i] - p[m.mirror[i] as usize] * Vec3::new(-1.0, 1.0, 1.0)).length())
            .fold(0.0f32, f32::max)
    };
    let vertices: Vec<Vec3> = m.surface.positions[..468]
        .iter()
        .map(|&p| Vec3::from(p))
        .collect();
    let (of_vertices, of_landmarks) = (asymmetry(&vertices), asymmetry(&rest_landmarks(m)));
    println!(
        "off their mirror images by at most: the vertices {of_vertices:.4} mm, the landmarks \
         {of_landmarks:.4} mm"
    );
    assert!(of_landmarks < 0.1, "{of_landmarks} mm");
}

/// The placement does not depend on the subdivision level: the landmarks at levels 0 and 2 lie
/// within half a millimetre of those at the default level 1. Each is the same point, carried by
/// its level's nearest triangle, except those of the margins, each the closest point of its
/// level's margin (0.34 and 0.27 mm apart at most today).
#[test]
fn the_landmarks_are_the_same_at_every_level() {
    let at_default = rest_landmarks(common::model(1));
    for level in [0, 2] {
        let p = rest_landmarks(common::model(level));
        let worst = p
            .iter()
            .zip(&at_default)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0f32, f32::max);
        println!("level {level}: landmarks within {worst:.3} mm of level 1's");
        assert!(worst < 0.5, "level {level}: {worst} mm");
    }
    // The lid margins stay lid margins at every level.
    let m = common::model(2);
    let loops = m.surface.boundary_loops();
    for &i in landmarks::RIGHT_EYE_UPPER
        .iter()
        .chain(&landmarks::LEFT_EYE_LOWER)
    {
        let own = loops.iter().position(|l| l.contains(&i)).unwrap();
        let l = m.landmarks[i as usize];
        assert!(
            l.vertices.iter().all(|v| loops[own].contains(v)),
            "landmark {i}: {l:?}"
        );
    }
}
