//! The mouth and the eyes are cut open along the inner lip and lid contours: at level 0 each
//! opening is one boundary loop made of exactly its contour's landmarks, and at the default level
//! that loop (now also through the new edge vertices) still holds every one of them and no other
//! canonical vertex, so that the lips can part and the lids close.

mod common;

use std::collections::BTreeSet;

use myoface_tissue::TissueParams;
use myoface_tissue::landmarks::openings;

/// The boundary loop through `v`, as a set.
fn loop_through(loops: &[Vec<u32>], v: u32) -> BTreeSet<u32> {
    let found: Vec<_> = loops.iter().filter(|l| l.contains(&v)).collect();
    assert_eq!(
        found.len(),
        1,
        "vertex {v} is on {} boundary loops",
        found.len()
    );
    found[0].iter().copied().collect()
}

#[test]
fn the_mouth_and_the_eyes_are_open_along_their_contours() {
    for level in [0, TissueParams::default().subdivision] {
        let surface = &common::model(level).surface;
        let loops = surface.boundary_loops();
        for (upper, lower) in openings() {
            let contour: BTreeSet<u32> = upper.iter().chain(lower).copied().collect();
            let opening = loop_through(&loops, upper[upper.len() / 2]);
            // Canonical vertices keep their indices below 468 at every level.
            let canonical: BTreeSet<u32> = opening.iter().copied().filter(|&v| v < 468).collect();
            assert_eq!(
                canonical, contour,
                "level {level}: the opening's canonical vertices"
            );
            if level == 0 {
                assert_eq!(opening, contour, "level 0: the opening is its contour");
            }
            // The upper and lower halves' middles face each other across the opening: no
            // triangle holds both.
            let (u, l) = (upper[upper.len() / 2], lower[lower.len() / 2]);
            assert!(
                !surface
                    .triangles
                    .iter()
                    .any(|t| t.contains(&u) && t.contains(&l)),
                "level {level}: a triangle joins {u} and {l}"
            );
        }
    }
}
