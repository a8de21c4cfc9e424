//! The muscle paths as the physics step reads them: every muscle's length and lengthening
//! speed, and the pull of the tendon forces on the bodies, from the chain's kinematics.
//!
//! A path segment whose two ends sit on the same body keeps its length, adds nothing to the
//! lengthening speed, and its pull on the body's two points cancels (equal, opposite and along
//! the line joining them): its length is added once, at build, and the pass visits only the
//! segments that cross from one body to another (98 of the model's 186 path points' segments).
//!
//! Those crossings are grouped by their pair of bodies (20 pairs in the model) and packed
//! eight to a block, lane by lane (22 blocks); the last block of a pair is padded with lanes
//! that belong to no muscle and whose sums are skipped. Within a block both bodies are the
//! same in every lane, so the pass runs on vectors with the bodies' frames broadcast: no
//! gathers, no per-point body lookups. It is compiled for the instruction set that [`pulp`]
//! finds at run time: one AVX-512 vector per block, two AVX2 vectors, or scalar code. 512-bit
//! vectors beat AVX2 on the benchmark machine (a whole step 2.92 against 3.31 us, measured
//! with a temporary per-step timer).
//!
//! With `u` the segment's unit direction from its first end `P0` (on body `a`) to its second
//! `P1` (on body `b`), both in the torso frame, and each body's velocity as the pair
//! `(w, V)`, its angular velocity and the velocity of its material point at the torso origin,
//! a point's velocity is `V + w x P`, so the segment lengthens at
//! `u . (V_b - V_a) + w_b . (P1 x u) - w_a . (P0 x u)`. The moments `P x u` serve twice: for
//! the speed here and, times the tension, for the moment of the pull about the torso origin,
//! which is turned into each body's frame once per body.

use glam::{DMat3, DVec3};

use crate::multibody::{JOINTS, Kinematics};
use crate::muscle::TensionTable;
use crate::spatial::Force;
use crate::vector::{Isa, Vec3s, cross, dispatch, dot, splat};

/// Lanes per block: one AVX-512 vector, two AVX2 vectors.
const LANES: usize = 8;

/// Eight path segments that cross from body `bodies.0` to body `bodies.1`, lane by lane.
// Aligned to a cache line, so that no vector load of a lane array straddles two.
#[derive(Debug, Clone)]
#[repr(C, align(64))]
struct CrossingBlock {
    /// The first ends in the first body's frame, by axis, m.
    first: [[f64; LANES]; 3],
    /// The second ends in the second body's frame, by axis, m.
    second: [[f64; LANES]; 3],
    /// Each lane's muscle; the muscle count for a padding lane.
    muscle: [usize; LANES],
    /// Lanes that carry a segment (the padding comes last).
    used: usize,
    /// The bodies of the first and second ends (`JOINTS` for the torso).
    bodies: (usize, usize),
}

/// What the geometry pass leaves for the pull: each lane's unit direction and the two ends'
/// moments `P x u` about the torso origin (m), by axis.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
struct BlockLines {
    unit: [[f64; LANES]; 3],
    first_moment: [[f64; LANES]; 3],
    second_moment: [[f64; LANES]; 3],
}

/// A body's pose and velocity in the torso frame, as the pass reads them.
#[derive(Debug, Clone, Copy)]
struct Frame {
    /// Body-to-torso rotation, row by row.
    rotation: [[f64; 3]; 3],
    /// The body's origin, m.
    origin: [f64; 3],
    /// Angular velocity, rad/s.
    angular: [f64; 3],
    /// Velocity of the body's material point at the torso origin, m/s.
    linear_at_origin: [f64; 3],
}

impl Frame {
    const TORSO: Frame = Frame {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        origin: [0.0; 3],
        angular: [0.0; 3],
        linear_at_origin: [0.0; 3],
    };

    fn of_body(k: &Kinematics, i: usize) -> Frame {
        let r = k.world_rotation[i].transpose(); // columns of the transpose are R's rows
        let (o, w) = (k.world_origin[i], k.world_angular[i]);
        Frame {
            rotation: [
                r.x_axis.to_array(),
                r.y_axis.to_array(),
                r.z_axis.to_array(),
            ],
            origin: o.to_array(),
            angular: w.to_array(),
            linear_at_origin: (k.world_linear[i] - w.cross(o)).to_array(),
        }
    }
}

/// A path point: its body (`JOINTS` for the torso) and its place in that body's frame, m.
pub type PathPoint = (usize, DVec3);

/// A crossing segment: its muscle and its two ends in their bodies' frames.
type Crossing = (usize, DVec3, DVec3);

/// The muscle paths flattened for the force pass, with its scratch space.
#[derive(Debug, Clone)]
pub struct PathTable {
    blocks: Vec<CrossingBlock>,
    /// Each muscle's length inside single bodies (constant), m.
    fixed_length: Vec<f64>,
    /// The muscles' curves.
    pub tensions: TensionTable,
    /// Scratch: what the geometry leaves for the pull, block by block.
    lines: Vec<BlockLines>,
    /// Scratch: tendon force per muscle and one more for the padding lanes (which stays 0), N.
    tension: Vec<f64>,
}

impl PathTable {
    /// The table of these muscles' paths (each from origin to insertion) and curves.
    pub fn new(paths: &[Vec<PathPoint>], tensions: TensionTable) -> Self {
        let n = paths.len();
        let mut fixed_length = vec![0.0; n];
        // Crossings keyed by their pair of bodies, in the order the pairs first appear.
        let mut pairs: Vec<((usize, usize), Vec<Crossing>)> = Vec::new();
        for (m, path) in paths.iter().enumerate() {
            for w in path.windows(2) {
                let ((b0, p0), (b1, p1)) = (w[0], w[1]);
                if b0 == b1 {
                    fixed_length[m] += (p1 - p0).length();
                    continue;
                }
                match pairs.iter_mut().find(|(key, _)| *key == (b0, b1)) {
                    Some((_, list)) => list.push((m, p0, p1)),
                    None => pairs.push(((b0, b1), vec![(m, p0, p1)])),
                }
            }
        }
        let mut blocks = Vec::new();
        for (bodies, list) in pairs {
            for chunk in list.chunks(LANES) {
                let mut q = CrossingBlock {
                    bodies,
                    muscle: [n; LANES],
                    used: chunk.len(),
                    first: [[0.0; LANES]; 3],
                    second: [[0.0; LANES]; 3],
                };
                for (lane, &(m, p0, p1)) in chunk.iter().enumerate() {
                    q.muscle[lane] = m;
                    for axis in 0..3 {
                        q.first[axis][lane] = p0[axis];
                        q.second[axis][lane] = p1[axis];
                    }
                }
                blocks.push(q);
            }
        }
        Self {
            lines: vec![BlockLines::default(); blocks.len()],
            blocks,
            fixed_length,
            tensions,
            tension: vec![0.0; n + 1],
        }
    }

    /// Every muscle's path length (m) and lengthening speed (m/s) into `lengths` and `speeds`
    /// at kinematics `k`; then, if `pull`, the tendon forces at activations `activation` and
    /// their pull on each body: spatial forces in the body's frame about its origin (zero if
    /// not `pull`). On the instruction set `isa` ([`Isa::Best`] in the physics step).
    pub(crate) fn forces(
        &mut self,
        isa: Isa,
        k: &Kinematics,
        activation: &[f64],
        lengths: &mut [f64],
        speeds: &mut [f64],
        pull: bool,
    ) -> [Force; JOINTS] {
        let n = self.fixed_length.len();
        let frames: [Frame; JOINTS + 1] = std::array::from_fn(|i| {
            if i < JOINTS {
                Frame::of_body(k, i)
            } else {
                Frame::TORSO
            }
        });
        lengths.copy_from_slice(&self.fixed_length);
        speeds.fill(0.0);
        dispatch(
            isa,
            Geometry {
                table: self,
                frames: &frames,
                lengths,
                speeds,
            },
        );
        if !pull {
            return [Force::default(); JOINTS];
        }
        self.tensions
            .tensions(activation, lengths, speeds, &mut self.tension[..n]);
        let mut sums = BodySums([[[0.0; LANES]; 6]; JOINTS + 1]);
        dispatch(
            isa,
            Pull {
                table: self,
                sums: &mut sums.0,
            },
        );
        let sums = &sums.0;
        std::array::from_fn(|i| {
            let lanes = |c: usize| sums[i][c].iter().sum::<f64>();
            let force = DVec3::new(lanes(0), lanes(1), lanes(2));
            let moment = DVec3::new(lanes(3), lanes(4), lanes(5));
            let rt: DMat3 = k.world_rotation[i].transpose();
            Force {
                n: rt * (moment - k.world_origin[i].cross(force)),
                f: rt * force,
            }
        })
    }
}

/// One row of `o + R p`.
#[inline(always)]
fn place_row<S: pulp::Simd>(simd: S, origin: f64, r: [f64; 3], p: Vec3s<S>) -> S::f64s {
    let x = simd.mul_add_e_f64s(simd.splat_f64s(r[0]), p[0], simd.splat_f64s(origin));
    let x = simd.mul_add_e_f64s(simd.splat_f64s(r[1]), p[1], x);
    simd.mul_add_e_f64s(simd.splat_f64s(r[2]), p[2], x)
}

/// `P = o + R p` for a frame's broadcast pose and points `p` by lane.
#[inline(always)]
fn place<S: pulp::Simd>(simd: S, f: &Frame, p: Vec3s<S>) -> Vec3s<S> {
    [
        place_row(simd, f.origin[0], f.rotation[0], p),
        place_row(simd, f.origin[1], f.rotation[1], p),
        place_row(simd, f.origin[2], f.rotation[2], p),
    ]
}

/// The lanes of `[f64; LANES]` arrays, by axis, as native vectors.
#[inline(always)]
fn lanes3<S: pulp::Simd>(a: &[[f64; LANES]; 3]) -> [&[S::f64s]; 3] {
    [
        S::as_simd_f64s(&a[0]).0,
        S::as_simd_f64s(&a[1]).0,
        S::as_simd_f64s(&a[2]).0,
    ]
}

/// The same, writable.
#[inline(always)]
fn lanes3_mut<S: pulp::Simd>(a: &mut [[f64; LANES]; 3]) -> [&mut [S::f64s]; 3] {
    let [x, y, z] = a;
    [
        S::as_mut_simd_f64s(x).0,
        S::as_mut_simd_f64s(y).0,
        S::as_mut_simd_f64s(z).0,
    ]
}

/// Each body's force and moment about the torso origin (by axis), lane by lane, cache-line
/// aligned.
#[repr(C, align(64))]
struct BodySums([[[f64; LANES]; 6]; JOINTS + 1]);

/// The geometry pass: lengths, speeds, directions and moments, block by block.
struct Geometry<'a> {
    table: &'a mut PathTable,
    frames: &'a [Frame; JOINTS + 1],
    lengths: &'a mut [f64],
    speeds: &'a mut [f64],
}

impl pulp::WithSimd for Geometry<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let t = self.table;
        let (tiny, one) = (simd.splat_f64s(1e-9), simd.splat_f64s(1.0));
        for (q, lines) in t.blocks.iter().zip(&mut t.lines) {
            let (a, b) = (&self.frames[q.bodies.0], &self.frames[q.bodies.1]);
            let (wa, wb) = (splat(simd, a.angular), splat(simd, b.angular));
            let relative = [
                b.linear_at_origin[0] - a.linear_at_origin[0],
                b.linear_at_origin[1] - a.linear_at_origin[1],
                b.linear_at_origin[2] - a.linear_at_origin[2],
            ];
            let relative = splat(simd, relative);
            let (first, second) = (lanes3::<S>(&q.first), lanes3::<S>(&q.second));
            let mut length = [0.0; LANES];
            let mut speed = [0.0; LANES];
            {
                let length = S::as_mut_simd_f64s(&mut length).0;
                let speed = S::as_mut_simd_f64s(&mut speed).0;
                let [ux, uy, uz] = lanes3_mut::<S>(&mut lines.unit);
                let [fx, fy, fz] = lanes3_mut::<S>(&mut lines.first_moment);
                let [sx, sy, sz] = lanes3_mut::<S>(&mut lines.second_moment);
                for c in 0..length.len() {
                    let p0 = place(simd, a, [first[0][c], first[1][c], first[2][c]]);
                    let p1 = place(simd, b, [second[0][c], second[1][c], second[2][c]]);
                    let d = [
                        simd.sub_f64s(p1[0], p0[0]),
                        simd.sub_f64s(p1[1], p0[1]),
                        simd.sub_f64s(p1[2], p0[2]),
                    ];
                    let l = simd.max_f64s(simd.sqrt_f64s(dot(simd, d, d)), tiny);
                    let inv = simd.div_f64s(one, l);
                    let u = [
                        simd.mul_f64s(d[0], inv),
                        simd.mul_f64s(d[1], inv),
                        simd.mul_f64s(d[2], inv),
                    ];
                    let (m0, m1) = (cross(simd, p0, u), cross(simd, p1, u));
                    length[c] = l;
                    speed[c] = simd.sub_f64s(
                        simd.add_f64s(dot(simd, u, relative), dot(simd, wb, m1)),
                        dot(simd, wa, m0),
                    );
                    (ux[c], uy[c], uz[c]) = (u[0], u[1], u[2]);
                    (fx[c], fy[c], fz[c]) = (m0[0], m0[1], m0[2]);
                    (sx[c], sy[c], sz[c]) = (m1[0], m1[1], m1[2]);
                }
            }
            for lane in 0..q.used {
                let m = q.muscle[lane];
                self.lengths[m] += length[lane];
                self.speeds[m] += speed[lane];
            }
        }
    }
}

/// The pull pass: each block's tensions along its lines, summed lane by lane into each body's
/// force and moment about the torso origin (the first end is pulled toward the second, the
/// second toward the first).
struct Pull<'a> {
    table: &'a PathTable,
    sums: &'a mut [[[f64; LANES]; 6]; JOINTS + 1],
}

/// Adds `sign` times the tensions `tension` along `unit` and `moment` into a body's sums.
#[inline(always)]
fn add_pull<S: pulp::Simd>(
    simd: S,
    sums: &mut [[f64; LANES]; 6],
    tension: &[f64; LANES],
    unit: &[[f64; LANES]; 3],
    moment: &[[f64; LANES]; 3],
    sign: f64,
) {
    let tension = S::as_simd_f64s(tension).0;
    let sign = simd.splat_f64s(sign);
    let (unit, moment) = (lanes3::<S>(unit), lanes3::<S>(moment));
    for (axis, sum) in sums.iter_mut().enumerate() {
        let line = if axis < 3 {
            unit[axis]
        } else {
            moment[axis - 3]
        };
        let sum = S::as_mut_simd_f64s(sum).0;
        for c in 0..sum.len() {
            let signed = simd.mul_f64s(sign, tension[c]);
            sum[c] = simd.mul_add_e_f64s(signed, line[c], sum[c]);
        }
    }
}

impl pulp::WithSimd for Pull<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let t = self.table;
        for (q, lines) in t.blocks.iter().zip(&t.lines) {
            let mut tension = [0.0; LANES];
            for (lane, tension) in tension.iter_mut().enumerate() {
                *tension = t.tension[q.muscle[lane]];
            }
            let (a, b) = q.bodies;
            add_pull(
                simd,
                &mut self.sums[a],
                &tension,
                &lines.unit,
                &lines.first_moment,
                1.0,
            );
            add_pull(
                simd,
                &mut self.sums[b],
                &tension,
                &lines.unit,
                &lines.second_moment,
                -1.0,
            );
        }
    }
}
