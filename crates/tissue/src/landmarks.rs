//! MediaPipe face-mesh landmark ids used by the model, and the left-right mirror map.
//!
//! "Left" and "right" are the subject's: the subject's left is +x in the canonical mesh.

/// Upper inner lip contour, from the right corner (78) to the left corner (308).
pub const INNER_LIP_UPPER: [u32; 11] = [78, 191, 80, 81, 82, 13, 312, 311, 310, 415, 308];
/// Lower inner lip contour, from the right corner (78) to the left corner (308).
pub const INNER_LIP_LOWER: [u32; 11] = [78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308];
/// Upper lid margin of the right eye, outer (33) to inner (133) corner.
pub const RIGHT_EYE_UPPER: [u32; 9] = [33, 246, 161, 160, 159, 158, 157, 173, 133];
/// Lower lid margin of the right eye.
pub const RIGHT_EYE_LOWER: [u32; 9] = [33, 7, 163, 144, 145, 153, 154, 155, 133];
/// Upper lid margin of the left eye, outer (263) to inner (362) corner.
pub const LEFT_EYE_UPPER: [u32; 9] = [263, 466, 388, 387, 386, 385, 384, 398, 362];
/// Lower lid margin of the left eye.
pub const LEFT_EYE_LOWER: [u32; 9] = [263, 249, 390, 373, 374, 380, 381, 382, 362];

/// Mouth corners (right, left).
pub const MOUTH_CORNERS: [u32; 2] = [61, 291];
/// Inner brow points (right, left).
pub const INNER_BROWS: [u32; 2] = [107, 336];
/// Middle of the inner lips (upper, lower).
pub const INNER_LIP_MIDDLE: [u32; 2] = [13, 14];
/// Upper and lower lid middle of the right eye.
pub const RIGHT_LID_MIDDLE: [u32; 2] = [159, 145];
/// Upper and lower lid middle of the left eye.
pub const LEFT_LID_MIDDLE: [u32; 2] = [386, 374];

/// The three openings cut into the canonical mesh, each as (upper contour, lower contour).
pub fn openings() -> [(&'static [u32], &'static [u32]); 3] {
    [
        (&INNER_LIP_UPPER, &INNER_LIP_LOWER),
        (&RIGHT_EYE_UPPER, &RIGHT_EYE_LOWER),
        (&LEFT_EYE_UPPER, &LEFT_EYE_LOWER),
    ]
}

/// For every vertex, the vertex at the mirrored position (x -> -x), found geometrically within
/// `tolerance` mm; `None` where no vertex is that close. The canonical mesh is symmetric, and so is
/// every subdivision of it.
pub fn mirror_map(positions: &[[f32; 3]], tolerance: f32) -> Vec<Option<u32>> {
    // Sort by (y, z) buckets so the search is near-linear.
    let cell = tolerance.max(1e-3) * 4.0;
    let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<u32>> = Default::default();
    let key = |p: [f32; 3]| {
        (
            (p[0] / cell).floor() as i64,
            (p[1] / cell).floor() as i64,
            (p[2] / cell).floor() as i64,
        )
    };
    for (i, p) in positions.iter().enumerate() {
        grid.entry(key(*p)).or_default().push(i as u32);
    }
    positions
        .iter()
        .map(|p| {
            let m = [-p[0], p[1], p[2]];
            let (kx, ky, kz) = key(m);
            let mut best: Option<(f32, u32)> = None;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        if let Some(list) = grid.get(&(kx + dx, ky + dy, kz + dz)) {
                            for &j in list {
                                let q = positions[j as usize];
                                let d = ((q[0] - m[0]).powi(2)
                                    + (q[1] - m[1]).powi(2)
                                    + (q[2] - m[2]).powi(2))
                                .sqrt();
                                if d <= tolerance && best.is_none_or(|(bd, _)| d < bd) {
                                    best = Some((d, j));
                                }
                            }
                        }
                    }
                }
            }
            best.map(|(_, j)| j)
        })
        .collect()
}
