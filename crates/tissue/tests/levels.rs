//! Every subdivision level, 0 to 3, builds a sound model: Loop subdivision's counts (each edge
//! gains a vertex, each triangle becomes four), four node layers per vertex, every prism of
//! positive volume at rest, every vertex with its mirror image, and the default level's
//! equilibrium reached at level 3 too.

mod common;

use std::collections::BTreeSet;

use myoface_tissue::model::LAYERS;

#[test]
fn every_level_builds_a_sound_model() {
    let mut last: Option<(usize, usize, usize)> = None;
    for level in 0..=3 {
        let m = common::model(level);
        let s = &m.surface;
        let (v, t) = (s.vertex_count(), s.triangles.len());
        let edges: BTreeSet<(u32, u32)> = s
            .triangles
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect();
        println!(
            "level {level}: {v} vertices, {t} triangles, {} nodes, {} springs, {} prisms",
            m.node_count(),
            m.unique_springs,
            m.prisms.len()
        );
        if let Some((v0, e0, t0)) = last {
            assert_eq!(v, v0 + e0, "level {level}: vertices");
            assert_eq!(t, 4 * t0, "level {level}: triangles");
        } else {
            assert_eq!(v, 468, "level 0 is the canonical mesh");
        }
        last = Some((v, edges.len(), t));
        assert_eq!(m.node_count(), LAYERS * v, "level {level}: nodes");
        assert_eq!(m.prisms.len(), (LAYERS - 1) * t, "level {level}: prisms");
        let volumes = m.prism_volumes(&m.rest_state());
        let smallest = volumes.iter().copied().fold(f32::INFINITY, f32::min);
        assert!(
            smallest > 0.0,
            "level {level}: a prism of volume {smallest} at rest"
        );
        for (i, &j) in m.mirror.iter().enumerate() {
            assert_eq!(
                m.mirror[j as usize] as usize, i,
                "level {level}: mirror of {i}"
            );
            let (p, q) = (s.positions[i], s.positions[j as usize]);
            let off =
                ((p[0] + q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            assert!(
                off < 0.05,
                "level {level}: vertex {j} lies {off} mm off {i}'s mirror image"
            );
        }
    }
}

/// The finest level is not only built: a muscle's pull reaches equilibrium there too.
#[test]
fn level_3_reaches_equilibrium() {
    // `common::solve` holds the solve to converging.
    let state = common::solve(common::model(3), &[("zygomaticus_major", 0.5)]);
    assert!(state.iter().flatten().all(|v| v.is_finite()));
}
