//! The model's landmarks: the points, carried by its skin, where MediaPipe's landmark network
//! reads them.
//!
//! The canonical mesh names its vertex `i` after landmark `i`, but MediaPipe's landmark network,
//! run on a render of that very mesh, reads many landmarks elsewhere on the skin. Over smooth skin
//! (the upper lid between its margin and the brow, the cheeks, the forehead) nothing in the
//! picture marks a landmark's spot, and the network puts it where its training faces had it. On
//! the neutral renders at yaw -30, 0 and +30 degrees it read the landmarks 3.19% to 4.85% of the
//! inter-ocular distance (IOD) from the canonical vertices, the upper lid's second ring (27 to
//! 30, 56, 247 and their mirrors) 5 to 9% higher. It reads real faces off the canonical mesh by
//! much the same field (`tests/render_faces.rs` compares the two).
//!
//! So the model's landmark `i` ([`crate::FaceModel::landmarks`]) is the point where the network
//! reads landmark `i` on the model's neutral renders, triangulated from the three views, and
//! carried by the skin's triangle nearest to it as the face deforms ([`SkinPoint`]: barycentric
//! weights and a height along the triangle's normal). The points lie 0.99 mm off the skin on
//! average and 3.6 mm at most: the network's readings of the three views do not meet on the
//! skin (it reads the turned head as turned by 25 to 30 degrees, not 30). Held to the skin, the
//! best points lie 1.71% (frontal), 2.50% (-30) and 2.44% (+30) of the IOD from its readings;
//! off it, 1.55, 1.65 and 1.84%. The mesh is not changed: its vertex `i` stays at the canonical
//! vertex, and the muscles' attachments, the tissue and the anatomy tests are given at the
//! vertices. Landmarks of the lid margins and the inner lips stay on those edges, which the
//! picture marks. Those of the face's outer edge do not: the edge is only where the canonical
//! mesh was cut, and on the frontal neutral render the network read the top of the forehead
//! (10, 109, 338) 12% of the IOD lower than that edge, and the face's outline on the turned
//! renders beyond it. [`crate::TissueParams::detector_landmarks`] set to false makes landmark
//! `i` vertex `i`.
//!
//! The placement is data, `data/landmark_placement.json`: each landmark's offset from its
//! canonical vertex, fitted by `examples/fit_landmark_placement.rs` to MediaPipe's answers on
//! the three neutral renders alone (the expressions' renders are not used). At each subdivision
//! level the landmark is carried by that level's triangle nearest to the point
//! ([`SkinLocator::attach`]), so at rest it is the same point at every level.

use std::collections::HashMap;

use glam::Vec3;
use serde::Deserialize;

use crate::canonical::CANONICAL_VERTICES;
use crate::error::{Result, TissueError};
use crate::surface::Surface;

/// The placement built into the crate.
pub const LANDMARK_PLACEMENT_JSON: &str = include_str!("../../../data/landmark_placement.json");

/// Largest offset a landmark may have from its canonical vertex, mm (the fitted ones are below
/// 10).
const MAX_OFFSET_MM: f32 = 20.0;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlacementFile {
    #[allow(dead_code)]
    about: String,
    offsets_mm: Vec<[f32; 3]>,
}

/// A point carried by the skin: barycentric weights on three vertices (one triangle's, or an
/// edge's two with a zero weight, or one vertex), and a height above that triangle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SkinPoint {
    /// Vertex ids.
    pub vertices: [u32; 3],
    /// Their weights, summing to 1.
    pub weights: [f32; 3],
    /// Distance from the skin along the unit normal of the triangle of `vertices` (as
    /// `(v1 - v0) x (v2 - v0)` orients it), mm; 0 for a point of an edge or a vertex.
    pub height_mm: f32,
}

impl SkinPoint {
    /// The vertex itself.
    pub fn vertex(v: u32) -> Self {
        Self {
            vertices: [v; 3],
            weights: [1.0, 0.0, 0.0],
            height_mm: 0.0,
        }
    }

    /// The point in a tissue state (positions, skin first) or a list of positions.
    pub fn at<P: AsRef<[f32]>>(&self, positions: &[P]) -> [f32; 3] {
        let corner = |k: usize| {
            let q = positions[self.vertices[k] as usize].as_ref();
            Vec3::new(q[0], q[1], q[2])
        };
        let mut p = Vec3::ZERO;
        for (k, &w) in self.weights.iter().enumerate() {
            p += corner(k) * w;
        }
        if self.height_mm != 0.0 {
            let normal = (corner(1) - corner(0)).cross(corner(2) - corner(0));
            p += normal.normalize_or_zero() * self.height_mm;
        }
        p.to_array()
    }
}

/// Each landmark's offset from its canonical vertex.
#[derive(Clone, Debug, PartialEq)]
pub struct LandmarkPlacement {
    /// Offset of landmark `i` from vertex `i` of the canonical mesh (level 0), mm.
    pub offsets_mm: Vec<[f32; 3]>,
}

fn malformed(detail: String) -> TissueError {
    TissueError::PlacementMalformed(detail)
}

impl LandmarkPlacement {
    /// The placement built into the crate.
    pub fn detector() -> Result<Self> {
        Self::parse(LANDMARK_PLACEMENT_JSON)
    }

    /// Reads a placement file's text, checking its size and values.
    pub fn parse(text: &str) -> Result<Self> {
        let file: PlacementFile =
            serde_json::from_str(text).map_err(|e| malformed(e.to_string()))?;
        let n = file.offsets_mm.len();
        if n != CANONICAL_VERTICES {
            return Err(malformed(format!(
                "offsets_mm has {n} entries, expected one per landmark ({CANONICAL_VERTICES})"
            )));
        }
        for (i, o) in file.offsets_mm.iter().enumerate() {
            let length = Vec3::from(*o).length();
            if !length.is_finite() || length > MAX_OFFSET_MM {
                return Err(malformed(format!(
                    "landmark {i}'s offset {o:?} mm is not a finite offset of at most \
                     {MAX_OFFSET_MM} mm"
                )));
            }
        }
        Ok(Self {
            offsets_mm: file.offsets_mm,
        })
    }

    /// The landmarks on a skin surface of any subdivision level, given the canonical vertex
    /// positions (level 0): each its vertex plus its offset, carried by the closest triangle of
    /// the surface ([`SkinLocator::attach`]); the closest point of its own margin for a landmark
    /// of a lid margin or the inner lips.
    pub fn embed(&self, surface: &Surface, canonical: &[[f32; 3]]) -> Vec<SkinPoint> {
        let locator = SkinLocator::new(surface);
        (0..CANONICAL_VERTICES)
            .map(|i| {
                locator.attach(
                    i as u32,
                    Vec3::from(canonical[i]) + Vec3::from(self.offsets_mm[i]),
                )
            })
            .collect()
    }
}

/// Finds the closest points of a skin surface: for a landmark of an opening's margin (the lid
/// margins, the inner lips) the closest point of that margin.
pub struct SkinLocator<'a> {
    surface: &'a Surface,
    /// Per vertex of an opening's margin, its margin's index in `loop_edges`.
    loop_of: HashMap<u32, usize>,
    loop_edges: Vec<Vec<(u32, u32)>>,
}

/// The margins of a surface's openings (the mouth and the two eyes): its boundary loops through
/// the contours of [`crate::landmarks::openings`]. The outer edge is not one of them.
pub fn opening_margins(surface: &Surface) -> Vec<Vec<u32>> {
    let contours: Vec<u32> = crate::landmarks::openings()
        .iter()
        .flat_map(|(upper, lower)| upper.iter().chain(lower.iter()).copied())
        .collect();
    surface
        .boundary_loops()
        .into_iter()
        .filter(|l| l.iter().any(|v| contours.contains(v)))
        .collect()
}

impl<'a> SkinLocator<'a> {
    /// Indexes the margins of a surface's openings ([`opening_margins`]).
    pub fn new(surface: &'a Surface) -> Self {
        let loops = opening_margins(surface);
        let loop_of = loops
            .iter()
            .enumerate()
            .flat_map(|(k, l)| l.iter().map(move |&v| (v, k)))
            .collect();
        let loop_edges = loops
            .iter()
            .map(|l| (0..l.len()).map(|j| (l[j], l[(j + 1) % l.len()])).collect())
            .collect();
        Self {
            surface,
            loop_of,
            loop_edges,
        }
    }

    /// The closest point to `p` of the skin, or of vertex `v`'s margin if it is on one.
    pub fn locate(&self, v: u32, p: Vec3) -> SkinPoint {
        let point = |k: u32| Vec3::from(self.surface.positions[k as usize]);
        match self.loop_of.get(&v) {
            Some(&k) => closest_on_edges(p, &self.loop_edges[k], point),
            None => closest_on_triangles(p, &self.surface.triangles, point),
        }
    }

    /// `p` itself, carried by the skin's triangle closest to it: its height above the plane of
    /// that triangle, and the barycentric weights of its foot in that plane. Where the closest
    /// point of the skin is on the triangle's edge (above a ridge), the foot lies a little outside
    /// the triangle and one weight is a little negative. A landmark of a margin is the closest
    /// point of its margin instead, at no height.
    pub fn attach(&self, v: u32, p: Vec3) -> SkinPoint {
        let q = self.locate(v, p);
        if self.loop_of.contains_key(&v) {
            return q;
        }
        let [a, b, c] = q
            .vertices
            .map(|k| Vec3::from(self.surface.positions[k as usize]));
        let n = (b - a).cross(c - a);
        let nn = n.length_squared();
        if nn <= 0.0 {
            return q;
        }
        let along = (p - a).dot(n) / nn;
        let foot = p - n * along;
        let share = |x: Vec3, y: Vec3, z: Vec3| (y - x).cross(z - x).dot(n) / nn;
        SkinPoint {
            vertices: q.vertices,
            weights: [share(foot, b, c), share(a, foot, c), share(a, b, foot)],
            height_mm: along * nn.sqrt(),
        }
    }
}

fn closest_on_segment(p: Vec3, a: Vec3, b: Vec3) -> (f32, f32) {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
    ((p - (a + ab * t)).length_squared(), t)
}

fn closest_on_edges(p: Vec3, edges: &[(u32, u32)], point: impl Fn(u32) -> Vec3) -> SkinPoint {
    let mut best = (f32::MAX, SkinPoint::vertex(0));
    for &(a, b) in edges {
        let (d, t) = closest_on_segment(p, point(a), point(b));
        if d < best.0 {
            best = (
                d,
                SkinPoint {
                    vertices: [a, b, b],
                    weights: [1.0 - t, t, 0.0],
                    height_mm: 0.0,
                },
            );
        }
    }
    best.1
}

fn closest_on_triangles(p: Vec3, triangles: &[[u32; 3]], point: impl Fn(u32) -> Vec3) -> SkinPoint {
    let mut best = (f32::MAX, SkinPoint::vertex(0));
    for t in triangles {
        let [a, b, c] = t.map(&point);
        // A triangle whose nearest corner is farther than its longest edge beyond the best so
        // far cannot hold a nearer point.
        let reach = (b - a).length().max((c - b).length()).max((a - c).length());
        let near = (p - a).length();
        if near - reach > best.0.sqrt() {
            continue;
        }
        let n = (b - a).cross(c - a);
        let nn = n.length_squared();
        if nn <= 0.0 {
            continue;
        }
        let q = p - n * ((p - a).dot(n) / nn);
        let share = |x: Vec3, y: Vec3, z: Vec3| (y - x).cross(z - x).dot(n) / nn;
        let w = [share(q, b, c), share(a, q, c), share(a, b, q)];
        let candidate = if w.iter().all(|&x| x >= 0.0) {
            ((p - q).length_squared(), w)
        } else {
            // Outside: the nearest point is on an edge.
            let mut edge = (f32::MAX, [0.0f32; 3]);
            for (x, y, ix, iy) in [(a, b, 0, 1), (b, c, 1, 2), (c, a, 2, 0)] {
                let (d, s) = closest_on_segment(p, x, y);
                if d < edge.0 {
                    let mut w = [0.0f32; 3];
                    w[ix] = 1.0 - s;
                    w[iy] = s;
                    edge = (d, w);
                }
            }
            edge
        };
        if candidate.0 < best.0 {
            best = (
                candidate.0,
                SkinPoint {
                    vertices: *t,
                    weights: candidate.1,
                    height_mm: 0.0,
                },
            );
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(offsets: &[[f32; 3]]) -> String {
        serde_json::json!({"about": "test", "offsets_mm": offsets}).to_string()
    }

    fn error_of(text: &str) -> String {
        LandmarkPlacement::parse(text).unwrap_err().to_string()
    }

    #[test]
    fn the_built_in_placement_reads() {
        let p = LandmarkPlacement::detector().unwrap();
        assert!(p.offsets_mm.iter().any(|o| Vec3::from(*o).length() > 1.0));
    }

    #[test]
    fn a_malformed_file_is_an_error_that_names_the_problem() {
        let zeros = vec![[0.0f32; 3]; CANONICAL_VERTICES];
        let truncated = &LANDMARK_PLACEMENT_JSON[..LANDMARK_PLACEMENT_JSON.len() / 2];
        assert!(
            error_of(truncated).contains("EOF"),
            "{}",
            error_of(truncated)
        );
        let short = error_of(&file(&zeros[..467]));
        assert!(short.contains("offsets_mm has 467 entries"), "{short}");
        let mut far = zeros.clone();
        far[12] = [0.0, 1e30, 0.0];
        let far = error_of(&file(&far));
        assert!(far.contains("landmark 12's offset"), "{far}");
        let extra = error_of(r#"{"about": "", "offsets_mm": [], "scale": 2}"#);
        assert!(extra.contains("unknown field `scale`"), "{extra}");
    }

    /// Two squares of two triangles each: a point above a square lands inside it. The first
    /// square's edge runs through vertex 33, a lid margin's, and so is the margin of an opening:
    /// landmark 33 stays on its edges. The second's edge is an outer edge, and its landmark 40
    /// moves inside.
    #[test]
    fn landmarks_land_on_the_nearest_triangle_or_their_own_margin() {
        let mut positions = vec![[0.0f32; 3]; CANONICAL_VERTICES];
        for (v, p) in [
            (33, [0.0, 0.0, 0.0]),
            (1, [1.0, 0.0, 0.0]),
            (2, [1.0, 1.0, 0.0]),
            (3, [0.0, 1.0, 0.0]),
            (40, [5.0, 0.0, 0.0]),
            (41, [6.0, 0.0, 0.0]),
            (42, [6.0, 1.0, 0.0]),
            (43, [5.0, 1.0, 0.0]),
        ] {
            positions[v] = p;
        }
        let surface = Surface {
            uvs: vec![[0.0; 2]; CANONICAL_VERTICES],
            triangles: vec![[33, 1, 2], [33, 2, 3], [40, 41, 42], [40, 42, 43]],
            positions,
        };
        let inside = closest_on_triangles(Vec3::new(0.8, 0.3, 2.0), &surface.triangles, |v| {
            Vec3::from(surface.positions[v as usize])
        });
        let p = inside.at(&surface.positions);
        assert!((p[0] - 0.8).abs() < 1e-6 && (p[1] - 0.3).abs() < 1e-6 && p[2] == 0.0);
        let mut offsets = vec![[0.0f32; 3]; CANONICAL_VERTICES];
        offsets[33] = [0.4, 0.3, 1.0];
        offsets[40] = [0.4, 0.3, 1.0];
        let points = LandmarkPlacement {
            offsets_mm: offsets,
        }
        .embed(&surface, &surface.positions);
        // On the margin's nearest edge, from 33 to 1.
        let p = points[33].at(&surface.positions);
        assert!((p[0] - 0.4).abs() < 1e-6 && p[1].abs() < 1e-6, "{p:?}");
        // Inside its square.
        let p = points[40].at(&surface.positions);
        assert!(
            (p[0] - 5.4).abs() < 1e-6 && (p[1] - 0.3).abs() < 1e-6,
            "{p:?}"
        );
    }
}
