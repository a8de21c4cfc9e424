//! The rigid parts around the soft face: the head shell (skull cap and back of the head, joined
//! to the face's outer boundary), the neck, the eyeballs (sclera, iris, pupil), the teeth and a
//! dark mouth cavity. They are for drawing and export; the lower teeth and the head shell's jaw
//! line move with the jaw, each vertex by its [`RigidMesh::jaw_weights`].

use glam::Vec3;

use crate::jaw::{RigidMotion, blend, blend_normal};
use crate::landmarks;
use crate::muscles::Bone;
use crate::surface::{Surface, vertex_normals};

/// One rigid triangle mesh with a flat colour.
#[derive(Clone, Debug)]
pub struct RigidMesh {
    /// Name (also the glTF node name).
    pub name: &'static str,
    /// Positions, mm.
    pub positions: Vec<[f32; 3]>,
    /// Unit normals.
    pub normals: Vec<[f32; 3]>,
    /// Counter-clockwise triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Linear RGBA base colour.
    pub color: [f32; 4],
    /// How far each vertex follows the mandible, 0 (the skull) to 1: 1 for the lower teeth,
    /// the face edge's own weights along the head shell's lower edge, fading out toward the
    /// back of the head, 0 elsewhere.
    pub jaw_weights: Vec<f32>,
    /// `(vertex, skin vertex)` pairs: vertices drawn where the deformed skin's vertex is, so
    /// that the part stays joined to the face (the head shell's edge ring, which is the face's
    /// outer boundary at rest). Empty for the other parts.
    pub joined_to_skin: Vec<(u32, u32)>,
}

impl RigidMesh {
    fn new(
        name: &'static str,
        positions: Vec<[f32; 3]>,
        mut triangles: Vec<[u32; 3]>,
        outward_from: impl Fn(Vec3) -> Vec3,
        color: [f32; 4],
        bone: Bone,
    ) -> Self {
        // Wind every triangle so that its normal points away from the given interior point.
        for t in &mut triangles {
            let [a, b, c] = t.map(|i| Vec3::from(positions[i as usize]));
            let centre = (a + b + c) / 3.0;
            if (b - a).cross(c - a).dot(centre - outward_from(centre)) < 0.0 {
                t.swap(1, 2);
            }
        }
        let normals = vertex_normals(&positions, &triangles);
        let follows = if bone == Bone::Mandible { 1.0 } else { 0.0 };
        Self {
            name,
            jaw_weights: vec![follows; positions.len()],
            joined_to_skin: Vec::new(),
            positions,
            normals,
            triangles,
            color,
        }
    }

    /// Whether the part is skin (the head shell and the neck), to be drawn as the face is where
    /// it meets the face.
    pub fn is_skin(&self) -> bool {
        matches!(self.name, "head" | "neck")
    }

    /// Positions and normals moved by the mandible's motion, each vertex by its jaw weight,
    /// and the vertices joined to the skin at the skin's positions in `skin` (a tissue state:
    /// positions, epidermis first).
    pub fn posed(&self, motion: &RigidMotion, skin: &[[f32; 4]]) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let (mut positions, normals): (Vec<[f32; 3]>, Vec<[f32; 3]>) = self
            .positions
            .iter()
            .zip(&self.normals)
            .zip(&self.jaw_weights)
            .map(|((&p, &n), &w)| {
                (
                    blend(Vec3::from(p), w, motion).to_array(),
                    blend_normal(Vec3::from(n), w, motion).to_array(),
                )
            })
            .unzip();
        for &(v, s) in &self.joined_to_skin {
            let p = skin[s as usize];
            positions[v as usize] = [p[0], p[1], p[2]];
        }
        (positions, normals)
    }
}

/// All rigid parts.
#[derive(Clone, Debug)]
pub struct RigidParts {
    /// The meshes.
    pub meshes: Vec<RigidMesh>,
}

/// The skin's linear RGBA colour: the head shell's and the neck's, and the face's in a `.glb`
/// without a skin texture.
pub(crate) const SKIN: [f32; 4] = [0.80, 0.57, 0.47, 1.0];
/// How far the head shell runs on under the face's outer edge, mm.
const FLANGE_MM: f32 = 6.0;
/// How far beneath the skin surface it runs there, mm.
const FLANGE_DEPTH_MM: f32 = 1.5;
/// The flange fades in over 20 mm above this height (model y, mm; the mouth corners are at
/// about -43, the eyes at about +30).
const FLANGE_FROM_Y_MM: f32 = -10.0;
/// Over how many rings behind its edge the head shell stops following the mandible.
const JAW_FADE_RINGS: usize = 4;
/// Over what share of its way from the face's edge to the back of the head the shell turns from
/// the face's own surface onto its path over the ellipsoid (0.15: its first two rings).
const SHELL_TANGENT_SHARE: f32 = 0.15;
const HEAD_CENTRE: Vec3 = Vec3::new(0.0, 15.0, -40.0);
const HEAD_RADII: Vec3 = Vec3::new(66.0, 115.0, 100.0);

fn ellipsoid_radius(dir: Vec3) -> f32 {
    1.0 / ((dir / HEAD_RADII).length())
}

fn slerp(a: Vec3, b: Vec3, t: f32) -> Vec3 {
    let cos = a.dot(b).clamp(-1.0, 1.0);
    let angle = cos.acos();
    if angle < 1e-4 {
        return a;
    }
    ((a * ((1.0 - t) * angle).sin() + b * (t * angle).sin()) / angle.sin()).normalize()
}

impl RigidParts {
    /// Builds the parts around a skin surface (at rest), given how far each of its vertices
    /// follows the mandible.
    pub fn build(surface: &Surface, mandible_weight: &[f32]) -> Self {
        let mut meshes = vec![head_shell(surface, mandible_weight), neck()];
        for (upper, lower, name) in [
            (&landmarks::RIGHT_EYE_UPPER, &landmarks::RIGHT_EYE_LOWER, 0),
            (&landmarks::LEFT_EYE_UPPER, &landmarks::LEFT_EYE_LOWER, 1),
        ] {
            let ids: Vec<u32> = upper.iter().chain(lower.iter()).copied().collect();
            let centroid = ids
                .iter()
                .map(|&i| Vec3::from(surface.positions[i as usize]))
                .sum::<Vec3>()
                / ids.len() as f32;
            meshes.extend(eye(centroid, name == 1));
        }
        let corner_l = Vec3::from(surface.positions[308]);
        let lip = Vec3::from(surface.positions[13]);
        meshes.push(teeth(corner_l, lip, true));
        meshes.push(teeth(corner_l, lip, false));
        meshes.push(mouth_cavity(corner_l, lip));
        Self { meshes }
    }
}

fn head_shell(surface: &Surface, mandible_weight: &[f32]) -> RigidMesh {
    let loops = surface.boundary_loops();
    let outer = loops
        .iter()
        .max_by_key(|l| l.len())
        .expect("the face has an outer boundary");
    let back = Vec3::NEG_Z;
    let rings = 14;
    let mut positions = Vec::new();
    // A flange first: the shell runs on FLANGE_MM under the skin's outer edge, FLANGE_DEPTH_MM
    // beneath its surface, so that when the muscles pull that edge a millimetre or two into
    // the face (the brow lowerers do at the forehead), the shell shows there, not the gap.
    let normals = surface.vertex_normals();
    let centre = outer
        .iter()
        .map(|&b| Vec3::from(surface.positions[b as usize]))
        .sum::<Vec3>()
        / outer.len() as f32;
    let mut flange = Vec::with_capacity(outer.len());
    // Per edge vertex: the way into the face along its surface.
    let mut inwards = Vec::with_capacity(outer.len());
    for &b in outer {
        let p = Vec3::from(surface.positions[b as usize]);
        let n = Vec3::from(normals[b as usize]);
        let to_centre = centre - p;
        let inward = (to_centre - n * to_centre.dot(n)).normalize_or_zero();
        inwards.push(inward);
        // Only the upper face's edge: the lower edge moves with the mandible, and a flange
        // fixed to the skull would stand out of the skin there when the jaw opens.
        let t = ((p.y - FLANGE_FROM_Y_MM) / 20.0).clamp(0.0, 1.0);
        let w = t * t * (3.0 - 2.0 * t);
        flange.push(w);
        positions.push((p + (inward * FLANGE_MM - n * FLANGE_DEPTH_MM) * w).to_array());
    }
    for &b in outer {
        positions.push(surface.positions[b as usize]);
    }
    let k = outer.len();
    for j in 1..rings {
        let t = j as f32 / rings as f32;
        for (&b, &inward) in outer.iter().zip(&inwards) {
            let edge = Vec3::from(surface.positions[b as usize]);
            let p = edge - HEAD_CENTRE;
            let d = slerp(p.normalize(), back, t);
            let s = (t * 3.0).min(1.0);
            let s = s * s * (3.0 - 2.0 * s);
            let r = p.length() * (1.0 - s) + ellipsoid_radius(d) * s;
            let over_head = HEAD_CENTRE + d * r;
            // The first rings go on from the edge the way the face's surface leaves it, then
            // turn onto the path over the head: with no kink at the edge, no crease shows
            // along the temples and the forehead where the shell meets the face.
            let along_face = edge - inward * (over_head - edge).length();
            let u = (t / SHELL_TANGENT_SHARE).min(1.0);
            let u = u * u * (3.0 - 2.0 * u);
            positions.push(along_face.lerp(over_head, u).to_array());
        }
    }
    let pole = positions.len() as u32;
    positions.push((HEAD_CENTRE + back * ellipsoid_radius(back)).to_array());
    let mut triangles = Vec::new();
    // The flange ring, the edge ring and `rings - 1` more: `rings` bands between them.
    for j in 0..rings {
        for i in 0..k {
            let a = (j * k + i) as u32;
            let b = (j * k + (i + 1) % k) as u32;
            let c = a + k as u32;
            let d = b + k as u32;
            // Where the flange has faded out, its vertex is the edge's and the triangle on it
            // would have no area.
            if j > 0 || flange[(i + 1) % k] > 0.0 {
                triangles.push([a, b, d]);
            }
            if j > 0 || flange[i] > 0.0 {
                triangles.push([a, d, c]);
            }
        }
    }
    let last = (rings * k) as u32;
    for i in 0..k as u32 {
        triangles.push([last + i, last + (i + 1) % k as u32, pole]);
    }
    let mut shell = RigidMesh::new(
        "head",
        positions,
        triangles,
        |_| HEAD_CENTRE,
        SKIN,
        Bone::Skull,
    );
    // The shell's edge ring is drawn on the face's edge, wherever the skin takes it; behind
    // it the shell follows the mandible where the face's edge does (the jaw line and chin),
    // fading out over the first JAW_FADE_RINGS rings. Fixed to the skull, the shell's rest jaw
    // line stood out in front of an opened jaw, and a face detector took it for the chin.
    shell.joined_to_skin = outer
        .iter()
        .enumerate()
        .map(|(i, &b)| ((k + i) as u32, b))
        .collect();
    for j in 0..=rings {
        let fade = 1.0 - (j.saturating_sub(1) as f32 / JAW_FADE_RINGS as f32).min(1.0);
        for (i, &b) in outer.iter().enumerate() {
            shell.jaw_weights[j * k + i] = mandible_weight[b as usize] * fade;
        }
    }
    shell
}

fn neck() -> RigidMesh {
    let (segments, rings) = (32, 6);
    let axis = Vec3::new(0.0, 0.0, -45.0);
    let mut positions = Vec::new();
    for j in 0..rings {
        let y = -55.0 - 115.0 * j as f32 / (rings - 1) as f32;
        for i in 0..segments {
            let a = i as f32 / segments as f32 * std::f32::consts::TAU;
            positions.push([52.0 * a.cos(), y, axis.z + 50.0 * a.sin()]);
        }
    }
    let mut triangles = Vec::new();
    for j in 0..rings - 1 {
        for i in 0..segments {
            let a = (j * segments + i) as u32;
            let b = (j * segments + (i + 1) % segments) as u32;
            triangles.push([a, b, b + segments as u32]);
            triangles.push([a, b + segments as u32, a + segments as u32]);
        }
    }
    RigidMesh::new(
        "neck",
        positions,
        triangles,
        |p| Vec3::new(axis.x, p.y, axis.z),
        SKIN,
        Bone::Skull,
    )
}

/// A UV sphere cap: polar angle from 0 to `max_polar` about +z, scaled.
fn sphere_cap(
    centre: Vec3,
    radius: f32,
    max_polar: f32,
    min_polar: f32,
) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let (segments, rings) = (32u32, 12u32);
    let mut positions = Vec::new();
    for j in 0..=rings {
        let th = min_polar + (max_polar - min_polar) * j as f32 / rings as f32;
        for i in 0..segments {
            let ph = i as f32 / segments as f32 * std::f32::consts::TAU;
            let d = Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
            positions.push((centre + d * radius).to_array());
        }
    }
    // A ring at a pole is one point: the triangles with two corners on it have no area.
    let (pole_first, pole_last) = (min_polar.sin().abs() < 1e-6, max_polar.sin().abs() < 1e-6);
    let mut triangles = Vec::new();
    for j in 0..rings {
        for i in 0..segments {
            let a = j * segments + i;
            let b = j * segments + (i + 1) % segments;
            if !(pole_first && j == 0) {
                triangles.push([a, b, b + segments]);
            }
            if !(pole_last && j == rings - 1) {
                triangles.push([a, b + segments, a + segments]);
            }
        }
    }
    (positions, triangles)
}

fn eye(lid_centroid: Vec3, left: bool) -> Vec<RigidMesh> {
    let radius = 12.0;
    // The cornea's apex sits 1.5 mm behind the lid opening's centre.
    let centre = lid_centroid - Vec3::Z * (radius + 1.5 - 1.0);
    let names = if left {
        ["eye_left_sclera", "eye_left_iris", "eye_left_pupil"]
    } else {
        ["eye_right_sclera", "eye_right_iris", "eye_right_pupil"]
    };
    let (p, t) = sphere_cap(centre, radius, std::f32::consts::PI, 0.52);
    let sclera = RigidMesh::new(
        names[0],
        p,
        t,
        move |_| centre,
        [0.92, 0.90, 0.86, 1.0],
        Bone::Skull,
    );
    let (p, t) = sphere_cap(centre, radius + 0.05, 0.52, 0.2);
    let iris = RigidMesh::new(
        names[1],
        p,
        t,
        move |_| centre,
        [0.25, 0.32, 0.42, 1.0],
        Bone::Skull,
    );
    let (p, t) = sphere_cap(centre, radius + 0.05, 0.2, 0.0);
    let pupil = RigidMesh::new(
        names[2],
        p,
        t,
        move |_| centre,
        [0.02, 0.02, 0.02, 1.0],
        Bone::Skull,
    );
    vec![sclera, iris, pupil]
}

/// A curved slab of teeth along a parabolic arch behind the lips: the incisors 6 mm behind the
/// inner lip contour, the arch 12 mm deeper at the mouth corners and running on 10% past them
/// behind the cheeks, about where a dental arch sits. (An arch 9 mm back and 20 mm deep at the
/// corners showed, from 30 degrees, the dark cavity between the lips and a lone block of teeth,
/// and MediaPipe read a smile there as hardly one.)
fn teeth(corner_left: Vec3, upper_lip: Vec3, upper: bool) -> RigidMesh {
    let half_width = corner_left.x.abs() * 1.1;
    let front_z = upper_lip.z - 6.0;
    let y_mid = corner_left.y;
    let (y0, y1) = if upper {
        (y_mid - 0.5, y_mid + 9.0)
    } else {
        (y_mid - 9.5, y_mid - 1.0)
    };
    let steps = 24;
    let mut positions = Vec::new();
    for i in 0..=steps {
        let s = -1.0 + 2.0 * i as f32 / steps as f32;
        let x = half_width * s;
        let z = front_z - 12.0 * s * s;
        for (dz, y) in [(0.0, y0), (0.0, y1), (-6.0, y1), (-6.0, y0)] {
            positions.push([x * (1.0 + dz / 60.0), y, z + dz]);
        }
    }
    let mut triangles = Vec::new();
    for i in 0..steps as u32 {
        for k in 0..4u32 {
            let a = i * 4 + k;
            let b = i * 4 + (k + 1) % 4;
            triangles.push([a, b, b + 4]);
            triangles.push([a, b + 4, a + 4]);
        }
    }
    let centre_z = front_z - 3.0;
    RigidMesh::new(
        if upper { "teeth_upper" } else { "teeth_lower" },
        positions,
        triangles,
        move |p| {
            Vec3::new(
                0.0,
                (y0 + y1) * 0.5,
                centre_z - 12.0 * (p.x / half_width).powi(2),
            )
        },
        [0.93, 0.91, 0.84, 1.0],
        if upper { Bone::Skull } else { Bone::Mandible },
    )
}

fn mouth_cavity(corner_left: Vec3, upper_lip: Vec3) -> RigidMesh {
    let centre = Vec3::new(0.0, corner_left.y, upper_lip.z - 14.0);
    // A bowl open to the front (polar angles from 65 degrees back), so it lines the mouth
    // behind the lips instead of covering them.
    let (positions, triangles) = sphere_cap(Vec3::ZERO, 1.0, std::f32::consts::PI, 1.13);
    let scale = Vec3::new(corner_left.x.abs() * 1.05, 16.0, 22.0);
    let positions = positions
        .into_iter()
        .map(|p| (centre + Vec3::from(p) * scale).to_array())
        .collect();
    // The cavity is seen from inside: normals point to its centre.
    let mut m = RigidMesh::new(
        "mouth_cavity",
        positions,
        triangles,
        move |_| centre,
        [0.12, 0.03, 0.03, 1.0],
        Bone::Skull,
    );
    for t in &mut m.triangles {
        t.swap(1, 2);
    }
    m.normals = vertex_normals(&m.positions, &m.triangles);
    m
}
