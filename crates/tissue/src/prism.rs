//! The prism pass of the CPU twin (`prism_terms` in `shaders/tissue_step.wgsl`), written once
//! over a number type: `f32` for one prism, [`Lanes`] for [`LANES`] prisms at a time. The
//! lanes are plain arrays that the compiler turns into SIMD instructions; every operation is
//! the scalar one in the same order (no fused multiply-adds), so both give the same bits.
//! The small functions are forced inline: left to itself the compiler passes the lanes through
//! memory, and the eight-prism pass was slower than the scalar one.

use std::ops::{Add, Div, Mul, Sub};

use crate::layout::Prism;
use crate::model::{SHAPE_ROW_SUM, VOLUME_CURVATURE_ROW_SUM};

/// Prisms evaluated together by [`prism_terms_lanes`].
pub const LANES: usize = 8;

/// Per prism corner: force (xyz) and scalar stiffness bound (w); then the stiffness as an
/// isotropic part (w) plus the outer product of a vector (xyz).
pub type CornerTerms = [[f32; 4]; 2];

/// The arithmetic the prism pass needs.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// Every lane `v`.
    fn splat(v: f32) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Larger of the two (`f32::max` in each lane).
    fn max(self, other: Self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// `then` where `self < bound`, else `otherwise`.
    fn select_below(self, bound: f32, then: Self, otherwise: Self) -> Self;
}

impl Real for f32 {
    #[inline(always)]
    fn splat(v: f32) -> Self {
        v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f32::max(self, other)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f32::abs(self)
    }
    #[inline(always)]
    fn select_below(self, bound: f32, then: Self, otherwise: Self) -> Self {
        if self < bound { then } else { otherwise }
    }
}

/// [`LANES`] values, one per prism.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes(pub [f32; LANES]);

impl Lanes {
    #[inline(always)]
    fn map2(self, other: Self, f: impl Fn(f32, f32) -> f32) -> Self {
        Self(std::array::from_fn(|l| f(self.0[l], other.0[l])))
    }
}

impl Add for Lanes {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.map2(o, |a, b| a + b)
    }
}
impl Sub for Lanes {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.map2(o, |a, b| a - b)
    }
}
impl Mul for Lanes {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.map2(o, |a, b| a * b)
    }
}
impl Div for Lanes {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self.map2(o, |a, b| a / b)
    }
}

impl Real for Lanes {
    #[inline(always)]
    fn splat(v: f32) -> Self {
        Self([v; LANES])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Self(self.0.map(f32::sqrt))
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        self.map2(other, f32::max)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Self(self.0.map(f32::abs))
    }
    #[inline(always)]
    fn select_below(self, bound: f32, then: Self, otherwise: Self) -> Self {
        Self(std::array::from_fn(|l| {
            if self.0[l] < bound {
                then.0[l]
            } else {
                otherwise.0[l]
            }
        }))
    }
}

type V<T> = [T; 3];

#[inline(always)]
pub(crate) fn add<T: Real>(a: V<T>, b: V<T>) -> V<T> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline(always)]
pub(crate) fn sub<T: Real>(a: V<T>, b: V<T>) -> V<T> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline(always)]
pub(crate) fn scale<T: Real>(a: V<T>, s: T) -> V<T> {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline(always)]
pub(crate) fn dot<T: Real>(a: V<T>, b: V<T>) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline(always)]
fn cross<T: Real>(a: V<T>, b: V<T>) -> V<T> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline(always)]
pub(crate) fn length<T: Real>(a: V<T>) -> T {
    dot(a, a).sqrt()
}

/// A tetrahedron's volume and the gradients of its volume with respect to `b`, `c`, `d`, each
/// halved (the mean of two splits takes half of each), as the kernel's `tet_terms`.
#[inline(always)]
fn tet_terms<T: Real>(a: V<T>, b: V<T>, c: V<T>, d: V<T>) -> (T, [V<T>; 3]) {
    let det = dot(cross(sub(b, a), sub(c, a)), sub(d, a)) / T::splat(6.0);
    let k = T::splat(1.0 / 12.0);
    let g1 = scale(cross(sub(c, a), sub(d, a)), k);
    let g2 = scale(cross(sub(d, a), sub(b, a)), k);
    let g3 = scale(cross(sub(b, a), sub(c, a)), k);
    (det, [g1, g2, g3])
}

/// The constants of a prism (or of [`LANES`] prisms).
#[derive(Clone, Copy)]
pub struct PrismConstants<T> {
    /// Rest volume, mm^3.
    pub rest_volume: T,
    /// Volume stiffness k1, N/mm^2.
    pub k1: T,
    /// Shape stiffness k2, N/mm.
    pub k2: T,
    /// Sum of the rest volume gradients' lengths, mm^2.
    pub gradient_sum: T,
    /// Longest distance between two corners at rest, mm.
    pub longest_edge: T,
}

/// The volume barrier of every prism: [`crate::TissueParams::barrier_start`],
/// [`crate::TissueParams::barrier_gain`] and [`crate::TissueParams::barrier_floor`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Barrier {
    /// Volume ratio below which the barrier acts.
    pub start: f32,
    /// Its gain, in units of k1.
    pub gain: f32,
    /// Volume ratio below which it goes on along its tangent.
    pub floor: f32,
}

impl Barrier {
    /// The barrier of a model's parameters.
    pub fn of(params: &crate::TissueParams) -> Self {
        Self {
            start: params.barrier_start,
            gain: params.barrier_gain,
            floor: params.barrier_floor,
        }
    }
}

/// Volume preservation, `k1 (V_rest - V) grad V`, and the shape term `k2` of a prism for each
/// of its six corners, from the corners' positions `p` and posed rest positions `q`.
#[inline(always)]
pub fn terms<T: Real>(
    p: [V<T>; 6],
    q: [V<T>; 6],
    pr: PrismConstants<T>,
    barrier: Barrier,
) -> [[[T; 4]; 2]; 6] {
    let zero = T::splat(0.0);
    let sum6 = |v: &[V<T>; 6]| add(add(add(add(add(v[0], v[1]), v[2]), v[3]), v[4]), v[5]);
    let centroid = scale(sum6(&p), T::splat(1.0 / 6.0));
    let rest_centroid = scale(sum6(&q), T::splat(1.0 / 6.0));
    let half = T::splat(0.5);
    let mut volume = zero;
    let mut grads = [[zero; 3]; 6];
    // The prism as it is, and read with its triangle reversed (corners 0, 2, 1, 3, 5, 4):
    // the mean of the two splits, so that mirror image prisms behave alike.
    const REVERSED: [usize; 6] = crate::model::PRISM_REVERSED;
    let r = REVERSED.map(|k| p[k]);
    for t in 0..3 {
        let (det, [g1, g2, g3]) = tet_terms(p[t], p[t + 1], p[t + 2], p[t + 3]);
        volume = volume - half * det;
        grads[t] = add(grads[t], add(add(g1, g2), g3));
        grads[t + 1] = sub(grads[t + 1], g1);
        grads[t + 2] = sub(grads[t + 2], g2);
        grads[t + 3] = sub(grads[t + 3], g3);
        let (det, [h1, h2, h3]) = tet_terms(r[t], r[t + 1], r[t + 2], r[t + 3]);
        volume = volume + half * det;
        let o = &REVERSED;
        grads[o[t]] = sub(grads[o[t]], add(add(h1, h2), h3));
        grads[o[t + 1]] = add(grads[o[t + 1]], h1);
        grads[o[t + 2]] = add(grads[o[t + 2]], h2);
        grads[o[t + 3]] = add(grads[o[t + 3]], h3);
    }
    let lengths = grads.map(length);
    let gradient_sum = lengths[0] + lengths[1] + lengths[2] + lengths[3] + lengths[4] + lengths[5];
    // Below `barrier.start` (half its rest volume) an element also meets a barrier that grows
    // as 1 / J (and on along its tangent below the floor).
    let j = volume / pr.rest_volume;
    let one = T::splat(1.0);
    let start = T::splat(barrier.start);
    let gain = pr.k1 * T::splat(barrier.gain);
    let jc = j.max(T::splat(barrier.floor));
    let pressure = pr.k1 * (j - one);
    let pressure = j.select_below(
        barrier.start,
        pressure + gain * (one - start / jc + start / (jc * jc) * (j - jc)),
        pressure,
    );
    let stiffness = j.select_below(barrier.start, pr.k1 + gain * start / (jc * jc), pr.k1);
    // Edges grow as the square root of the faces' areas.
    let edge = pr.longest_edge * (gradient_sum / pr.gradient_sum).sqrt().max(one);
    let isotropic = pressure.abs() * T::splat(VOLUME_CURVATURE_ROW_SUM) * edge
        + T::splat(SHAPE_ROW_SUM) * pr.k2;
    let mut out = [[[zero; 4]; 2]; 6];
    for (k, corner) in out.iter_mut().enumerate() {
        let g = grads[k];
        let force = sub(
            scale(sub(sub(q[k], rest_centroid), sub(p[k], centroid)), pr.k2),
            scale(g, pressure),
        );
        let volume_bound = stiffness * lengths[k] * gradient_sum / pr.rest_volume;
        // The volume term's share as a 3x3 matrix: along the gradient only, with the same
        // bound (w w^T has the eigenvalue |w|^2 = volume_bound along g).
        let w = scale(
            g,
            (stiffness * gradient_sum / (pr.rest_volume * lengths[k].max(T::splat(1e-20)))).sqrt(),
        );
        *corner = [
            [force[0], force[1], force[2], volume_bound + isotropic],
            [w[0], w[1], w[2], isotropic],
        ];
    }
    out
}

#[inline(always)]
fn corner_positions(points: &[[f32; 4]], nodes: &[u32; 6]) -> [V<f32>; 6] {
    nodes.map(|i| {
        let p = points[i as usize];
        [p[0], p[1], p[2]]
    })
}

#[inline(always)]
fn constants(pr: &Prism) -> PrismConstants<f32> {
    PrismConstants {
        rest_volume: pr.rest_volume,
        k1: pr.k1,
        k2: pr.k2,
        gradient_sum: pr.gradient_sum,
        longest_edge: pr.longest_edge,
    }
}

/// The six corners' terms of one prism, from the state's positions and the posed rest ones.
#[inline(always)]
pub fn prism_terms(
    state_in: &[[f32; 4]],
    pose: &[[f32; 4]],
    pr: &Prism,
    barrier: Barrier,
) -> [CornerTerms; 6] {
    terms(
        corner_positions(state_in, &pr.nodes),
        corner_positions(pose, &pr.nodes),
        constants(pr),
        barrier,
    )
}

/// [`prism_terms`] of up to [`LANES`] prisms at once, into `out` (six entries per prism).
pub fn prism_terms_lanes(
    state_in: &[[f32; 4]],
    pose: &[[f32; 4]],
    prisms: &[Prism],
    out: &mut [CornerTerms],
    barrier: Barrier,
) {
    debug_assert!(!prisms.is_empty() && prisms.len() <= LANES);
    debug_assert_eq!(out.len(), 6 * prisms.len());
    // Short groups repeat their last prism; its extra results are dropped.
    let pick = |l: usize| &prisms[l.min(prisms.len() - 1)];
    let zero = Lanes([0.0; LANES]);
    let mut p = [[zero; 3]; 6];
    let mut q = [[zero; 3]; 6];
    let mut pr = PrismConstants {
        rest_volume: zero,
        k1: zero,
        k2: zero,
        gradient_sum: zero,
        longest_edge: zero,
    };
    for l in 0..LANES {
        let prism = pick(l);
        for k in 0..6 {
            let i = prism.nodes[k] as usize;
            for c in 0..3 {
                p[k][c].0[l] = state_in[i][c];
                q[k][c].0[l] = pose[i][c];
            }
        }
        pr.rest_volume.0[l] = prism.rest_volume;
        pr.k1.0[l] = prism.k1;
        pr.k2.0[l] = prism.k2;
        pr.gradient_sum.0[l] = prism.gradient_sum;
        pr.longest_edge.0[l] = prism.longest_edge;
    }
    let t = terms(p, q, pr, barrier);
    for (l, corners) in out.chunks_exact_mut(6).enumerate() {
        for (k, slot) in corners.iter_mut().enumerate() {
            for (half, values) in slot.iter_mut().zip(&t[k]) {
                for (v, lanes) in half.iter_mut().zip(values) {
                    *v = lanes.0[l];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lanes give the scalar twin's bits, prism for prism, on a deformed state with
    /// inverted and squeezed elements (the barrier) among them.
    #[test]
    fn lanes_equal_the_scalar_pass_bit_for_bit() {
        let model = crate::FaceModel::load_default(&crate::TissueParams {
            subdivision: 0,
            ..Default::default()
        })
        .unwrap();
        let mut state = model.rest_state();
        let n = model.node_count();
        for (i, s) in state[..n].iter_mut().enumerate() {
            let k = i as f32;
            s[0] += 3.0 * (k * 0.37).sin();
            s[1] += 3.0 * (k * 0.91).cos();
            s[2] += 2.0 * (k * 1.3).sin();
        }
        let pose = model.rest_state();
        let barrier = Barrier::of(&model.params);
        let volumes = model.prism_volumes(&state);
        let below: Vec<bool> = volumes
            .iter()
            .zip(&model.prisms)
            .map(|(v, p)| v / p.rest_volume < model.params.barrier_start)
            .collect();
        assert!(below.iter().any(|&b| b) && below.iter().any(|&b| !b));
        // A group count that leaves a short last group.
        let prisms = &model.prisms[..model.prisms.len() / LANES * LANES - 3];
        let mut lanes = vec![[[0.0f32; 4]; 2]; prisms.len() * 6];
        for (group, out) in prisms.chunks(LANES).zip(lanes.chunks_mut(6 * LANES)) {
            prism_terms_lanes(&state, &pose, group, out, barrier);
        }
        for (e, pr) in prisms.iter().enumerate() {
            let scalar = prism_terms(&state, &pose, pr, barrier);
            for k in 0..6 {
                let (a, b) = (scalar[k], lanes[e * 6 + k]);
                let same = a.iter().flatten().zip(b.iter().flatten());
                assert!(
                    same.clone().all(|(x, y)| x.to_bits() == y.to_bits()),
                    "prism {e} corner {k}: {a:?} vs {b:?}"
                );
            }
        }
    }
}
