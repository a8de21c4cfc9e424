//! Soft-tissue depth over the face: the distance from the skin to the bone beneath it.
//!
//! Depths are given at craniometric landmarks and spread over the mesh by inverse-distance
//! weighting (power 3) on the rest positions. The figures are the adult grand means of the
//! facial soft-tissue depth review of Stephan and Simpson, "Facial soft tissue depths in
//! craniofacial identification (part I): an analytical review of the published adult data",
//! J. Forensic Sci. 53(6), 2008, rounded to 0.5 mm. Two places have no bone right under the skin
//! and use other figures: the eyelids (3.5 mm, the lid's own thickness over the eyeball) and the
//! nose tip (over cartilage; 9 mm).

/// (landmark id, depth mm, what the landmark is). Bilateral points are listed once, for the
/// subject's left; the right side is the mirror.
pub const DEPTH_TABLE: &[(u32, f32, &str)] = &[
    (10, 5.0, "supraglabella / frontal, upper"),
    (151, 4.5, "supraglabella"),
    (9, 5.5, "glabella"),
    (168, 6.5, "nasion"),
    (6, 4.0, "mid-nasal"),
    (195, 3.0, "rhinion"),
    (4, 9.0, "pronasale (cartilage)"),
    (2, 14.0, "subnasale"),
    (0, 11.5, "labrale superius"),
    (13, 11.0, "stomion, upper"),
    (14, 11.0, "stomion, lower"),
    (17, 12.5, "labrale inferius"),
    (18, 11.0, "mentolabial sulcus"),
    (199, 11.0, "pogonion"),
    (152, 7.5, "menton"),
    (334, 6.0, "mid-supraorbital"),
    (297, 5.0, "frontal eminence"),
    (386, 3.5, "upper lid"),
    (374, 3.5, "lower lid"),
    (450, 6.5, "infraorbital"),
    (265, 6.0, "lateral orbit"),
    (447, 7.0, "zygion"),
    (346, 7.5, "mid-infraorbital / zygomatic"),
    (425, 21.0, "supra-M2 (cheek)"),
    (411, 20.0, "mid-masseter"),
    (434, 20.0, "infra-M2"),
    (291, 12.0, "cheilion"),
    (397, 17.5, "gonion"),
    (365, 10.0, "mid-mandible"),
    (361, 18.0, "mid-ramus"),
    (454, 10.0, "pre-auricular"),
    (389, 6.0, "temporal"),
    (251, 5.5, "lateral frontal"),
    (278, 4.0, "nasal side wall"),
    (358, 9.0, "alare"),
    (267, 11.5, "upper lip, lateral"),
    (314, 12.0, "lower lip, lateral"),
];

/// Soft-tissue depth at every vertex, mm.
pub fn depth_at_vertices(positions: &[[f32; 3]], mirror: &[Option<u32>]) -> Vec<f32> {
    let mut anchors: Vec<([f32; 3], f32)> = Vec::new();
    for &(id, d, _) in DEPTH_TABLE {
        let p = positions[id as usize];
        anchors.push((p, d));
        if let Some(m) = mirror[id as usize]
            && m != id
        {
            anchors.push((positions[m as usize], d));
        }
    }
    positions
        .iter()
        .map(|p| {
            let (mut wsum, mut dsum) = (0.0f64, 0.0f64);
            for (a, d) in &anchors {
                let r2 =
                    ((p[0] - a[0]).powi(2) + (p[1] - a[1]).powi(2) + (p[2] - a[2]).powi(2)) as f64;
                if r2 < 1e-6 {
                    return *d;
                }
                let w = 1.0 / (r2 * r2.sqrt());
                wsum += w;
                dsum += w * *d as f64;
            }
            (dsum / wsum) as f32
        })
        .collect()
}
