//! The joints' passive torques (the osim's bushings plus soft limits) for all eight joints at
//! once, one joint per vector lane.
//!
//! Per joint, with `phi` the rotation vector of the joint's quaternion: the stiffness torque
//! is the exact gradient of `1/2 sum k phi^2` (plus the soft limits' `1/2 k_lim |phi -
//! clamp(phi)|^2`) taken through `J_r^-1(phi)^T`, and damping acts on the joint's angular
//! velocity ([`crate::plant::Plant::passive_torques`]). The scalar form,
//! [`crate::plant::rotation_vector_and_coefficient`] with the C library's `atan2`, was an
//! eighth of a physics step; here the eight joints share one square root, two divisions and
//! an arctangent written out as a polynomial:
//!
//! - `atan2(s, w)` for `s, w >= 0` (the quaternion's vector length and scalar part, after
//!   turning it to `w >= 0`): the smaller over the larger of the two is `x` in `[0, 1]`; above
//!   `tan(pi/8)`, `atan(x) = pi/4 + atan((x - 1) / (x + 1))`, both ratios formed as one
//!   division; then `atan(y) = y P(y^2)` for `|y| <= tan(pi/8)`, `P` of degree 12 from a
//!   Chebyshev interpolation (`crates/neck/scripts/atan_coefficients.py` prints the
//!   coefficients and their largest relative error in f64, 1.6e-16).

use glam::DVec3;

use crate::multibody::{JOINTS, JointState};
use crate::plant::JointPassive;
use crate::vector::{Isa, Vec3s, cross, dispatch};

/// `P` from the highest power of `y^2` down (see the module docs).
const ATAN_COEFFICIENTS: [f64; 13] = [
    0.015113765096600925,
    -0.03338782450121195,
    0.04499500728984032,
    -0.05217312574061591,
    0.05876834004614161,
    -0.06666205259976526,
    0.07692281099937744,
    -0.09090908059031191,
    0.11111111085322109,
    -0.1428571428532971,
    0.19999999999997015,
    -0.33333333333333326,
    1.0,
];

/// Eight values, one per joint, cache-line aligned for whole-vector loads.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
struct Lanes([f64; JOINTS]);

/// Three axes of lanes.
type Lanes3 = [Lanes; 3];

fn by_axis(v: impl Fn(usize) -> DVec3) -> Lanes3 {
    let mut out = [Lanes::default(); 3];
    for joint in 0..JOINTS {
        let v = v(joint);
        for (axis, lanes) in out.iter_mut().enumerate() {
            lanes.0[joint] = v[axis];
        }
    }
    out
}

/// The scales of [`crate::plant::PlantParams`] that the torques use.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Scales {
    pub stiffness: f64,
    pub damping: f64,
    pub limit_stiffness: f64,
}

/// Every joint's passive torque (N m, child frame) at state `s`, on the instruction set `isa`.
pub(crate) fn passive_torques(
    isa: Isa,
    joints: &[JointPassive],
    scales: Scales,
    s: &JointState,
) -> [DVec3; JOINTS] {
    let quaternion = {
        let mut q = [Lanes::default(); 4];
        for (joint, r) in s.rotation.iter().enumerate() {
            for (component, value) in r.to_array().into_iter().enumerate() {
                q[component].0[joint] = value;
            }
        }
        q
    };
    let mut torque = [Lanes::default(); 3];
    dispatch(
        isa,
        Torques {
            quaternion: &quaternion,
            velocity: &by_axis(|j| s.velocity[j]),
            stiffness: &by_axis(|j| joints[j].stiffness * scales.stiffness),
            damping: &by_axis(|j| joints[j].damping * scales.damping),
            lo: &by_axis(|j| joints[j].lo),
            hi: &by_axis(|j| joints[j].hi),
            limit_stiffness: scales.limit_stiffness,
            torque: &mut torque,
        },
    );
    std::array::from_fn(|j| DVec3::new(torque[0].0[j], torque[1].0[j], torque[2].0[j]))
}

struct Torques<'a> {
    quaternion: &'a [Lanes; 4],
    velocity: &'a Lanes3,
    stiffness: &'a Lanes3,
    damping: &'a Lanes3,
    lo: &'a Lanes3,
    hi: &'a Lanes3,
    limit_stiffness: f64,
    torque: &'a mut Lanes3,
}

/// Chunk `c` of three axes of lanes as native vectors.
#[inline(always)]
fn load3<S: pulp::Simd>(a: &Lanes3, c: usize) -> Vec3s<S> {
    [
        S::as_simd_f64s(&a[0].0).0[c],
        S::as_simd_f64s(&a[1].0).0[c],
        S::as_simd_f64s(&a[2].0).0[c],
    ]
}

/// `atan2(s, w)` for `s, w >= 0` (see the module docs).
#[inline(always)]
fn atan2_nonnegative<S: pulp::Simd>(simd: S, s: S::f64s, w: S::f64s) -> S::f64s {
    let swap = simd.greater_than_f64s(s, w);
    let (small, large) = (simd.select_f64s(swap, w, s), simd.select_f64s(swap, s, w));
    // small / large above tan(pi/8): reduce by pi/4.
    let tan_eighth = simd.splat_f64s(std::f64::consts::SQRT_2 - 1.0);
    let reduce = simd.greater_than_f64s(small, simd.mul_f64s(tan_eighth, large));
    let num = simd.select_f64s(reduce, simd.sub_f64s(small, large), small);
    let den = simd.select_f64s(reduce, simd.add_f64s(small, large), large);
    let y = simd.div_f64s(num, den);
    let z = simd.mul_f64s(y, y);
    let mut p = simd.splat_f64s(ATAN_COEFFICIENTS[0]);
    for &coefficient in &ATAN_COEFFICIENTS[1..] {
        p = simd.mul_add_e_f64s(p, z, simd.splat_f64s(coefficient));
    }
    let at = simd.mul_f64s(y, p);
    let at = simd.select_f64s(
        reduce,
        simd.add_f64s(at, simd.splat_f64s(std::f64::consts::FRAC_PI_4)),
        at,
    );
    simd.select_f64s(
        swap,
        simd.sub_f64s(simd.splat_f64s(std::f64::consts::FRAC_PI_2), at),
        at,
    )
}

impl pulp::WithSimd for Torques<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let zero = simd.splat_f64s(0.0);
        let half = simd.splat_f64s(0.5);
        let limit = simd.splat_f64s(self.limit_stiffness);
        let chunks = S::as_simd_f64s(&self.quaternion[0].0).0.len();
        for c in 0..chunks {
            let q = [
                S::as_simd_f64s(&self.quaternion[0].0).0[c],
                S::as_simd_f64s(&self.quaternion[1].0).0[c],
                S::as_simd_f64s(&self.quaternion[2].0).0[c],
                S::as_simd_f64s(&self.quaternion[3].0).0[c],
            ];
            // q and -q are the same rotation: take the one with w >= 0.
            let flip = simd.less_than_f64s(q[3], zero);
            let q = [
                simd.select_f64s(flip, simd.neg_f64s(q[0]), q[0]),
                simd.select_f64s(flip, simd.neg_f64s(q[1]), q[1]),
                simd.select_f64s(flip, simd.neg_f64s(q[2]), q[2]),
                simd.select_f64s(flip, simd.neg_f64s(q[3]), q[3]),
            ];
            let s2 = simd.mul_add_e_f64s(
                q[2],
                q[2],
                simd.mul_add_e_f64s(q[1], q[1], simd.mul_f64s(q[0], q[0])),
            );
            let s = simd.sqrt_f64s(s2);
            let h = atan2_nonnegative(simd, s, q[3]);
            let t = simd.add_f64s(h, h);
            let t2 = simd.mul_f64s(t, t);
            // As in rotation_vector_and_coefficient: one division for t / s and the
            // coefficient c of J_r^-1; below t = 1e-4 their series (t / s = 2 h / sin h with
            // h = t / 2, and c = 1/12 + t^2 / 720).
            let small = simd.less_than_f64s(t, simd.splat_f64s(1e-4));
            let inv = simd.div_f64s(simd.splat_f64s(1.0), simd.mul_f64s(s, t2));
            let ratio_series =
                simd.mul_add_e_f64s(t2, simd.splat_f64s(2.0 / 24.0), simd.splat_f64s(2.0));
            let ratio = simd.select_f64s(
                small,
                ratio_series,
                simd.mul_f64s(simd.mul_f64s(t2, t), inv),
            );
            let c_series = simd.mul_add_e_f64s(
                t2,
                simd.splat_f64s(1.0 / 720.0),
                simd.splat_f64s(1.0 / 12.0),
            );
            let c_general = simd.mul_f64s(
                inv,
                simd.sub_f64s(s, simd.mul_f64s(half, simd.mul_f64s(q[3], t))),
            );
            let coefficient = simd.select_f64s(small, c_series, c_general);
            let phi = [
                simd.mul_f64s(q[0], ratio),
                simd.mul_f64s(q[1], ratio),
                simd.mul_f64s(q[2], ratio),
            ];
            let (k, d) = (load3::<S>(self.stiffness, c), load3::<S>(self.damping, c));
            let (lo, hi) = (load3::<S>(self.lo, c), load3::<S>(self.hi, c));
            let v = load3::<S>(self.velocity, c);
            let mut grad = [zero; 3];
            for axis in 0..3 {
                let clamped = simd.min_f64s(simd.max_f64s(phi[axis], lo[axis]), hi[axis]);
                let beyond = simd.sub_f64s(phi[axis], clamped);
                grad[axis] = simd.mul_add_e_f64s(beyond, limit, simd.mul_f64s(k[axis], phi[axis]));
            }
            // J_r^-1(phi)^T g = g - phi x g / 2 + c phi x (phi x g).
            let pg = cross(simd, phi, grad);
            let ppg = cross(simd, phi, pg);
            for (axis, out) in self.torque.iter_mut().enumerate() {
                let jt = simd.mul_add_e_f64s(
                    ppg[axis],
                    coefficient,
                    simd.sub_f64s(grad[axis], simd.mul_f64s(pg[axis], half)),
                );
                let damping = simd.mul_f64s(d[axis], v[axis]);
                S::as_mut_simd_f64s(&mut out.0).0[c] = simd.neg_f64s(simd.add_f64s(jt, damping));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The written-out arctangent against the C library's over the quarter circle it serves
    /// (both reductions and the swap), to within two units in the last place of the angle.
    #[test]
    fn arctangent_matches_the_library() {
        let simd = pulp::Scalar::new();
        for i in 0..=100_000 {
            let angle = std::f64::consts::FRAC_PI_2 * i as f64 / 100_000.0;
            let (s, w) = (angle.sin(), angle.cos());
            let (ours, libm) = (atan2_nonnegative(simd, s, w), s.atan2(w));
            assert!(
                (ours - libm).abs() <= 2.0 * f64::EPSILON * libm.max(f64::MIN_POSITIVE),
                "atan2({s}, {w}) = {ours}, the library's {libm}"
            );
        }
        assert_eq!(atan2_nonnegative(simd, 0.0, 1.0), 0.0);
    }
}
