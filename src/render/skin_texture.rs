//! The procedural skin texture, painted in the canonical mesh's UV space: skin tone with
//! low-frequency blotches and fine pores, flushed cheeks and nose, lip vermilion, the shadowed
//! creases of the mouth corners, eyebrows and lid margins. The features are placed by the UVs
//! of MediaPipe landmark contours, so they sit where the detector expects them on any
//! subdivision of the mesh.

use glam::Vec2;
use rayon::prelude::*;

/// Linear RGB albedo of the base skin tone; the rigid head shell and neck use the same.
pub const SKIN_ALBEDO: [f32; 3] = [0.80, 0.57, 0.47];
const LIP_ALBEDO: [f32; 3] = [0.52, 0.20, 0.20];
const BROW_ALBEDO: [f32; 3] = [0.09, 0.06, 0.045];
const LASH_ALBEDO: [f32; 3] = [0.04, 0.03, 0.03];
const FLUSH_ALBEDO: [f32; 3] = [0.80, 0.45, 0.40];

/// Outer lip contour (vermilion border), a closed loop.
const OUTER_LIP: [u32; 20] = [
    61, 185, 40, 39, 37, 0, 267, 269, 270, 409, 291, 375, 321, 405, 314, 17, 84, 181, 91, 146,
];
/// Right eyebrow outline (upper edge outward, then lower edge back), a closed loop.
const RIGHT_BROW: [u32; 10] = [70, 63, 105, 66, 107, 55, 65, 52, 53, 46];
/// Left eyebrow outline, a closed loop.
const LEFT_BROW: [u32; 10] = [300, 293, 334, 296, 336, 285, 295, 282, 283, 276];
/// The mouth corners (commissures), where the lips fold into the cheek: the skin there is in
/// shadow, a dark crease that moves with the corner as the face deforms. Without the creases
/// the detectors read joy's smile at yaw -30 as 0.16 and 0.27 (goal 0.4). Darker lips read
/// better at -30 too, but worse at +30.
const MOUTH_CORNERS: [u32; 2] = [61, 291];
/// Radius of a mouth corner's crease in UV units. The albedo is multiplied by
/// `1 - exp(-d^2 / r^2)`: black at the corner, 63% at `r`, about 5 mm away (the mouth corners,
/// 49 mm apart, lie 0.236 apart in UV). At rest the creases make the detectors read a trace of
/// a smile from the front (mouthSmile 0.08 and 0.10, without them 0.01 and 0.02).
const CORNER_CREASE_RADIUS: f32 = 0.025;
/// Cheek centres (right, left) and the nose tip, where the skin is flushed.
const FLUSH: [(u32, f32, f32); 3] = [(50, 0.07, 0.30), (280, 0.07, 0.30), (4, 0.035, 0.25)];

fn hash(x: i32, y: i32, seed: u32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h & 0x00ff_ffff) as f32 / 0x0100_0000 as f32
}

/// Smooth value noise in [0, 1].
fn value_noise(p: Vec2, seed: u32) -> f32 {
    let i = p.floor();
    let f = p - i;
    let s = f * f * (Vec2::splat(3.0) - 2.0 * f);
    let (x, y) = (i.x as i32, i.y as i32);
    let a = hash(x, y, seed);
    let b = hash(x + 1, y, seed);
    let c = hash(x, y + 1, seed);
    let d = hash(x + 1, y + 1, seed);
    let top = a + (b - a) * s.x;
    let bottom = c + (d - c) * s.x;
    top + (bottom - top) * s.y
}

fn fbm(p: Vec2, seed: u32) -> f32 {
    let mut sum = 0.0;
    let mut amp = 0.5;
    let mut q = p;
    for octave in 0..4 {
        sum += amp * value_noise(q, seed + octave);
        q *= 2.03;
        amp *= 0.5;
    }
    sum / 0.9375
}

/// Hermite step from 0 at `e0` to 1 at `e1` (either order), clamped.
pub(crate) fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
    (p - (a + ab * t)).length()
}

/// A closed or open contour in UV space with its bounding box.
struct Contour {
    points: Vec<Vec2>,
    closed: bool,
    min: Vec2,
    max: Vec2,
}

impl Contour {
    fn new(uvs: &[[f32; 2]], ids: &[u32], closed: bool) -> Self {
        let points: Vec<Vec2> = ids.iter().map(|&i| Vec2::from(uvs[i as usize])).collect();
        let min = points.iter().fold(Vec2::splat(f32::MAX), |m, p| m.min(*p));
        let max = points.iter().fold(Vec2::splat(f32::MIN), |m, p| m.max(*p));
        Self {
            points,
            closed,
            min,
            max,
        }
    }

    fn near(&self, p: Vec2, margin: f32) -> bool {
        p.cmpge(self.min - margin).all() && p.cmple(self.max + margin).all()
    }

    fn segments(&self) -> impl Iterator<Item = (Vec2, Vec2)> + '_ {
        let n = self.points.len();
        let count = if self.closed { n } else { n - 1 };
        (0..count).map(move |i| (self.points[i], self.points[(i + 1) % n]))
    }

    /// Distance to the contour; negative inside a closed one.
    fn signed_distance(&self, p: Vec2) -> f32 {
        let mut d = f32::MAX;
        let mut inside = false;
        for (a, b) in self.segments() {
            d = d.min(segment_distance(p, a, b));
            if self.closed && ((a.y > p.y) != (b.y > p.y)) {
                let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if p.x < x {
                    inside = !inside;
                }
            }
        }
        if inside { -d } else { d }
    }
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * t)
}

fn to_srgb8(linear: f32) -> u8 {
    let c = linear.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// Paints the texture: `size` x `size` RGBA8, sRGB encoded, row 0 at v = 0. `uvs` are the skin
/// surface's texture coordinates, indexed by vertex id; the painter reads those of landmark
/// contours, so `uvs` must hold at least the 468 canonical vertices (any subdivision's
/// [`myoface_tissue::surface::Surface::uvs`] does; a shorter slice panics).
pub fn paint(uvs: &[[f32; 2]], size: u32) -> Vec<u8> {
    let lips = Contour::new(uvs, &OUTER_LIP, true);
    let brows = [
        Contour::new(uvs, &RIGHT_BROW, true),
        Contour::new(uvs, &LEFT_BROW, true),
    ];
    let upper_lids = [
        Contour::new(uvs, &myoface_tissue::landmarks::RIGHT_EYE_UPPER, false),
        Contour::new(uvs, &myoface_tissue::landmarks::LEFT_EYE_UPPER, false),
    ];
    let lower_lids = [
        Contour::new(uvs, &myoface_tissue::landmarks::RIGHT_EYE_LOWER, false),
        Contour::new(uvs, &myoface_tissue::landmarks::LEFT_EYE_LOWER, false),
    ];
    let flush: Vec<(Vec2, f32, f32)> = FLUSH
        .iter()
        .map(|&(i, r, s)| (Vec2::from(uvs[i as usize]), r, s))
        .collect();
    let corners = MOUTH_CORNERS.map(|i| Vec2::from(uvs[i as usize]));
    let texel = |x: u32, y: u32| -> [u8; 4] {
        let p = Vec2::new(
            (x as f32 + 0.5) / size as f32,
            (y as f32 + 0.5) / size as f32,
        );
        {
            // Skin tone: blotches and pores.
            let blotch = fbm(p * 9.0, 1) - 0.5;
            let pores = value_noise(p * 260.0, 2) - 0.5;
            let tone = 1.0 + 0.10 * blotch + 0.05 * pores;
            let mut c = SKIN_ALBEDO.map(|v| v * tone);
            for &(centre, radius, strength) in &flush {
                let w = (-(p - centre).length_squared() / (radius * radius)).exp();
                c = mix(c, FLUSH_ALBEDO, w * strength);
            }
            if lips.near(p, 0.02) {
                let d = lips.signed_distance(p);
                let lines = 0.9 + 0.1 * value_noise(Vec2::new(p.x * 400.0, p.y * 40.0), 3);
                let w = smoothstep(0.004, -0.004, d);
                c = mix(c, LIP_ALBEDO.map(|v| v * lines), w);
            }
            for corner in corners {
                let r2 =
                    (p - corner).length_squared() / (CORNER_CREASE_RADIUS * CORNER_CREASE_RADIUS);
                c = c.map(|v| v * (1.0 - (-r2).exp()));
            }
            for brow in &brows {
                if brow.near(p, 0.02) {
                    let d = brow.signed_distance(p);
                    // Hairs: noise stretched along the brow.
                    let hair = value_noise(Vec2::new(p.x * 90.0, p.y * 700.0), 4);
                    let w = smoothstep(0.008, -0.006, d) * (0.75 + 0.25 * hair);
                    c = mix(c, BROW_ALBEDO, w * 0.92);
                }
            }
            for lid in &upper_lids {
                if lid.near(p, 0.02) {
                    let w = smoothstep(0.010, 0.003, lid.signed_distance(p));
                    c = mix(c, LASH_ALBEDO, w * 0.9);
                }
            }
            for lid in &lower_lids {
                if lid.near(p, 0.02) {
                    let w = smoothstep(0.006, 0.001, lid.signed_distance(p));
                    c = mix(c, [0.30, 0.16, 0.15], w * 0.6);
                }
            }
            let [r, g, b] = c.map(to_srgb8);
            [r, g, b, 255]
        }
    };
    // Row by row on rayon's threads: each texel depends on its place alone.
    let row_bytes = size as usize * 4;
    let mut out = vec![0u8; row_bytes * size as usize];
    // (A chunk of at least one texel: rayon refuses chunks of 0 bytes, and size 0 paints none.)
    out.par_chunks_mut(row_bytes.max(4))
        .enumerate()
        .for_each(|(y, row)| {
            for (x, rgba) in row.chunks_exact_mut(4).enumerate() {
                rgba.copy_from_slice(&texel(x as u32, y as u32));
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_a_square_is_negative() {
        let uvs = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let c = Contour::new(&uvs, &[0, 1, 2, 3], true);
        assert!((c.signed_distance(Vec2::new(0.5, 0.4)) + 0.4).abs() < 1e-6);
        assert!((c.signed_distance(Vec2::new(1.5, 0.5)) - 0.5).abs() < 1e-6);
    }

    /// A texture of `size` x `size` texels has four bytes a texel, and one of none is empty
    /// (rayon refuses a chunk of 0 bytes, so painting row by row must not ask for one).
    #[test]
    fn a_texture_has_four_bytes_a_texel_and_none_at_size_0() {
        // A stand-in for the skin's UVs: every landmark id the painter reads, spread over [0, 1].
        let uvs: Vec<[f32; 2]> = (0..468)
            .map(|i| [(i % 22) as f32 / 21.0, (i / 22) as f32 / 21.0])
            .collect();
        assert_eq!(paint(&uvs, 24).len(), 24 * 24 * 4);
        assert_eq!(paint(&uvs, 1).len(), 4);
        assert!(paint(&uvs, 0).is_empty());
    }

    #[test]
    fn noise_is_deterministic_and_bounded() {
        for i in 0..1000 {
            let p = Vec2::new(i as f32 * 0.37, i as f32 * 0.11);
            let v = fbm(p, 7);
            assert!((0.0..=1.0).contains(&v));
            assert_eq!(v, fbm(p, 7));
        }
    }
}
