//! The Hill-type muscle-tendon unit.
//!
//! - Activation dynamics (Thelen 2003): `da/dt = (u - a) / tau`, with
//!   `tau = tau_act (0.5 + 1.5 a)` while activating (`u > a`) and `tau_deact / (0.5 + 1.5 a)`
//!   while relaxing; `tau_act` 10 ms, `tau_deact` 40 ms ([`ActivationDynamics`]).
//! - Tendon: rigid at its slack length, as the osim model has it (`ignore_tendon_compliance`
//!   for every muscle), so the fibre length follows from the path length: `l_f cos(alpha) =
//!   l_mt - l_ts`, with constant fibre thickness `l_f sin(alpha) = l_opt sin(alpha_opt)`.
//! - Active force-length (Thelen 2003): `f_L = exp(-(l - 1)^2 / 0.45)` of the normalised fibre
//!   length `l = l_f / l_opt`.
//! - Passive force-length (Thelen 2003): `f_PE = (exp(4 (l - 1) / 0.6) - 1) / (exp(4) - 1)` for
//!   `l > 1`, 0 below.
//! - Force-velocity: Hill's hyperbola while shortening, `f_V = (1 + v) / (1 - v / 0.25)`, and
//!   a hyperbola toward 1.5 while lengthening, `f_V = (1.5 v + 0.1) / (v + 0.1)`, of the
//!   normalised fibre velocity `v = v_f / (10 l_opt / s)` (lengthening positive): 1 when
//!   isometric, 0 at full shortening speed, the two branches meeting with the same slope (5).
//!   Rational rather than De Groote's logarithmic curve, which has the same landmarks: the
//!   logarithm was a tenth of the physics step's time.
//! - Tendon force: `F = F_max (a f_L f_V + f_PE) cos(alpha)`, never negative.

use crate::data::MuscleData;
use crate::vector::{Isa, dispatch};

/// Activation time constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActivationDynamics {
    /// Activation time constant, s. Default 0.010.
    pub tau_activation: f64,
    /// Deactivation time constant, s. Default 0.040.
    pub tau_deactivation: f64,
}

impl Default for ActivationDynamics {
    fn default() -> Self {
        Self {
            tau_activation: 0.010,
            tau_deactivation: 0.040,
        }
    }
}

impl ActivationDynamics {
    /// The activation after `dt` seconds of excitation `u` (both in `[0, 1]`), one explicit
    /// step (stable for `dt` well below 5 ms).
    #[inline(always)]
    pub fn step(&self, a: f64, u: f64, dt: f64) -> f64 {
        // `1 / tau` of either case, written as selects so that a loop over muscles vectorises.
        let speed_up = 0.5 + 1.5 * a;
        let activating = 1.0 / (self.tau_activation * speed_up);
        let relaxing = speed_up * (1.0 / self.tau_deactivation);
        let rate = if u > a { activating } else { relaxing };
        let next = (a + dt * (u - a) * rate).clamp(0.0, 1.0);
        // A relaxing muscle's activation decays geometrically toward zero and would, after
        // some minutes of simulated time, reach subnormal numbers, which the processor
        // multiplies a hundred times slower: below 1e-12 it is zero.
        if next < 1e-12 { 0.0 } else { next }
    }

    /// [`ActivationDynamics::step`] for every muscle: `activation[m]` under `excitation[m]`,
    /// on vector instructions.
    pub fn step_all(&self, activation: &mut [f64], excitation: &[f64], dt: f64) {
        dispatch(
            Isa::Best,
            ActivationStep {
                dynamics: self,
                activation,
                excitation,
                dt,
            },
        );
    }
}

struct ActivationStep<'a> {
    dynamics: &'a ActivationDynamics,
    activation: &'a mut [f64],
    excitation: &'a [f64],
    dt: f64,
}

impl pulp::WithSimd for ActivationStep<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        for (a, &u) in self.activation.iter_mut().zip(self.excitation) {
            *a = self.dynamics.step(*a, u, self.dt);
        }
    }
}

/// `e^x` to within two units in the last place, for the curves below.
///
/// Written out rather than the C library's `exp` so that the tension pass's loops over the
/// muscles vectorise: the library calls, two per muscle and step, were a tenth of a physics
/// step. `x = k ln 2 + r` with `k` the nearest integer to `x / ln 2` (found by adding
/// `1.5 * 2^52`, which rounds), `ln 2` split in two so that `k ln 2` is exact (fdlibm's split);
/// `e^r` for `|r| <= ln 2 / 2` by its Taylor series to `r^13` (the remainder is below
/// `5e-18`), and `2^k` written straight into the exponent bits. `x` is first clamped to
/// `[-700, 700]`: `e^-700` is `1e-304`, far below any force here, and nothing here grows to
/// `e^700`. A NaN stays a NaN.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    // ln 2 = LN2_HI + LN2_LO, the first with 21 trailing zero bits so that `k LN2_HI` is exact.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    let x = x.clamp(-700.0, 700.0);
    let shifted = x * std::f64::consts::LOG2_E + SHIFT;
    let k = shifted - SHIFT;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // Horner from 1/13! down to 1/0!.
    let mut p: f64 = 1.0 / 6_227_020_800.0;
    for inv_factorial in [
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        p = p.mul_add(r, inv_factorial);
    }
    let k_bits = shifted.to_bits().wrapping_sub(SHIFT.to_bits());
    p * f64::from_bits(k_bits.wrapping_add(1023) << 52)
}

/// Maximum fibre shortening velocity in optimal lengths per second.
pub const MAX_CONTRACTION_VELOCITY: f64 = 10.0;

/// Active force-length factor.
#[inline(always)]
pub fn active_force_length(l: f64) -> f64 {
    // Multiplications by the reciprocals of the curves' constants rather than divisions: a
    // division costs as much as the rest of a muscle's force.
    const INV_WIDTH: f64 = 1.0 / 0.45;
    exp(-(l - 1.0) * (l - 1.0) * INV_WIDTH)
}

/// Passive force-length factor.
#[inline(always)]
pub fn passive_force_length(l: f64) -> f64 {
    const SHAPE: f64 = 4.0 / 0.6;
    // 1 / (e^4 - 1)
    const SCALE: f64 = 1.0 / 53.598_150_033_144_236;
    if l <= 1.0 {
        0.0
    } else {
        (exp(SHAPE * (l - 1.0)) - 1.0) * SCALE
    }
}

/// Force-velocity factor of the normalised fibre velocity (lengthening positive).
#[inline(always)]
pub fn force_velocity(v: f64) -> f64 {
    let v = v.clamp(-1.0, 1.0);
    // One division for either branch.
    let (num, den) = if v <= 0.0 {
        (1.0 + v, 1.0 - 4.0 * v)
    } else {
        (1.5 * v + 0.1, v + 0.1)
    };
    num / den
}

/// The state of a fibre for a path length and lengthening speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fibre {
    /// Normalised fibre length `l_f / l_opt`.
    pub length: f64,
    /// Normalised fibre velocity (lengthening positive, in units of the maximum speed).
    pub velocity: f64,
    /// Cosine of the pennation angle.
    pub cos_pennation: f64,
}

/// A muscle's constant parameters, as the dynamics use them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleParams {
    /// Maximum isometric force, N.
    pub max_force: f64,
    /// Optimal fibre length, m.
    pub optimal_length: f64,
    /// Tendon slack length, m.
    pub tendon_slack: f64,
    /// `l_opt sin(alpha_opt)`: the fibre's constant height, m.
    pub height: f64,
    /// `1 / l_opt`, 1/m (kept to spare a division per step).
    pub inv_optimal_length: f64,
}

impl MuscleParams {
    /// From the model data.
    pub fn new(m: &MuscleData) -> Self {
        Self {
            max_force: m.max_isometric_force,
            optimal_length: m.optimal_fiber_length,
            tendon_slack: m.tendon_slack_length,
            height: m.optimal_fiber_length * m.pennation_angle.sin(),
            inv_optimal_length: 1.0 / m.optimal_fiber_length,
        }
    }

    /// The fibre for path length `l_mt` (m) lengthening at `v_mt` (m/s).
    #[inline]
    pub fn fibre(&self, l_mt: f64, v_mt: f64) -> Fibre {
        // Fibres never shorter than 5% of optimal along the tendon, so the model stays defined
        // when a path is pushed shorter than its tendon.
        let along = (l_mt - self.tendon_slack).max(0.05 * self.optimal_length);
        let lf = (along * along + self.height * self.height).sqrt();
        let cos = along / lf;
        Fibre {
            length: lf * self.inv_optimal_length,
            velocity: v_mt * cos * self.inv_optimal_length * (1.0 / MAX_CONTRACTION_VELOCITY),
            cos_pennation: cos,
        }
    }

    /// Tendon force, N, at activation `a`.
    #[inline]
    pub fn force(&self, a: f64, f: &Fibre) -> f64 {
        let active = a * active_force_length(f.length) * force_velocity(f.velocity);
        (self.max_force * (active + passive_force_length(f.length)) * f.cos_pennation).max(0.0)
    }

    /// The force at full activation, isometric, minus the passive part: what one unit of
    /// activation adds at this length, N.
    #[inline]
    pub fn active_capacity(&self, f: &Fibre) -> f64 {
        self.max_force * active_force_length(f.length) * f.cos_pennation
    }
}

/// Every muscle's parameters by field: the tension pass of each physics step, the curves of
/// [`MuscleParams::fibre`] and [`MuscleParams::force`] as one loop over plain slices, which
/// runs on vector instructions (AVX-512 or AVX2 + FMA, picked at run time by [`pulp`], else scalar code).
/// The same operations in the same order as the scalar functions, so the same figures; a test
/// holds the two equal.
#[derive(Debug, Clone)]
pub struct TensionTable {
    max_force: Vec<f64>,
    tendon_slack: Vec<f64>,
    shortest_along: Vec<f64>,
    height_squared: Vec<f64>,
    inv_optimal_length: Vec<f64>,
}

impl TensionTable {
    /// The table of these muscles.
    pub fn new(params: &[MuscleParams]) -> Self {
        let field = |get: fn(&MuscleParams) -> f64| params.iter().map(get).collect::<Vec<_>>();
        Self {
            max_force: field(|p| p.max_force),
            tendon_slack: field(|p| p.tendon_slack),
            shortest_along: field(|p| 0.05 * p.optimal_length),
            height_squared: field(|p| p.height * p.height),
            inv_optimal_length: field(|p| p.inv_optimal_length),
        }
    }

    /// Each muscle's `1 / l_opt`, 1/m.
    pub fn inv_optimal_lengths(&self) -> &[f64] {
        &self.inv_optimal_length
    }

    /// Tendon forces (N) into `out` at activations `activation`, path lengths `length` (m)
    /// and lengthening speeds `speed` (m/s), one per muscle.
    pub fn tensions(&self, activation: &[f64], length: &[f64], speed: &[f64], out: &mut [f64]) {
        dispatch(
            Isa::Best,
            TensionPass {
                table: self,
                activation,
                length,
                speed,
                out,
            },
        )
    }

    /// The pass itself: one loop over the muscles with no branch (the curves' cases become
    /// selects), over slices of equal length, so the compiler turns it into vector code for
    /// the instruction set [`pulp`] picks.
    #[inline(always)]
    fn tensions_inline(&self, activation: &[f64], length: &[f64], speed: &[f64], out: &mut [f64]) {
        let n = self.max_force.len();
        let (activation, length, speed, out) =
            (&activation[..n], &length[..n], &speed[..n], &mut out[..n]);
        let (max_force, tendon_slack, shortest_along, height_squared, inv_optimal_length) = (
            &self.max_force[..n],
            &self.tendon_slack[..n],
            &self.shortest_along[..n],
            &self.height_squared[..n],
            &self.inv_optimal_length[..n],
        );
        for m in 0..n {
            let along = (length[m] - tendon_slack[m]).max(shortest_along[m]);
            let lf = (along * along + height_squared[m]).sqrt();
            let cos = along / lf;
            let l = lf * inv_optimal_length[m];
            let v = speed[m] * cos * inv_optimal_length[m] * (1.0 / MAX_CONTRACTION_VELOCITY);
            let active = activation[m] * active_force_length(l) * force_velocity(v);
            out[m] = (max_force[m] * (active + passive_force_length(l)) * cos).max(0.0);
        }
    }
}

struct TensionPass<'a> {
    table: &'a TensionTable,
    activation: &'a [f64],
    length: &'a [f64],
    speed: &'a [f64],
    out: &'a mut [f64],
}

impl pulp::WithSimd for TensionPass<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.table
            .tensions_inline(self.activation, self.length, self.speed, self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The written-out exponential against the C library's over the range the curves use and
    /// beyond, to its clamp, with NaN and the clamp's ends.
    #[test]
    fn exp_matches_the_library_to_two_ulp() {
        let mut x = -700.0;
        while x <= 700.0 {
            let (ours, libm) = (exp(x), x.exp());
            assert!(
                (ours - libm).abs() <= 2.0 * f64::EPSILON * libm,
                "exp({x}) = {ours}, the library's {libm}"
            );
            x += 0.012_345_678_9;
        }
        for x in [0.0, 1e-300, -1e-17, 0.5 * std::f64::consts::LN_2, 1.0] {
            assert!(
                (exp(x) - x.exp()).abs() <= 2.0 * f64::EPSILON * x.exp(),
                "{x}"
            );
        }
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(-1e6), exp(-700.0));
        assert!(exp(-700.0) > 0.0 && exp(700.0).is_finite());
    }

    #[test]
    fn curves_have_their_landmarks() {
        assert!((active_force_length(1.0) - 1.0).abs() < 1e-12);
        assert!(active_force_length(0.5) < 0.6 && active_force_length(1.5) < 0.6);
        assert_eq!(passive_force_length(1.0), 0.0);
        assert!((passive_force_length(1.6) - 1.0).abs() < 1e-12);
        assert!(
            (force_velocity(0.0) - 1.0).abs() < 0.01,
            "{}",
            force_velocity(0.0)
        );
        assert!(force_velocity(-1.0) < 0.02);
        assert!(force_velocity(1.0) > 1.3);
        let d = ActivationDynamics::default();
        let mut a = 0.0;
        for _ in 0..400 {
            a = d.step(a, 1.0, 0.00025);
        }
        assert!(a > 0.99, "activates within 0.1 s: {a}");
    }

    /// The staged tension pass gives the scalar curves' figures, over lengths from slack to
    /// stretched, both branches of the force-velocity curve and pennate fibres.
    #[test]
    fn tension_table_equals_the_scalar_curves() {
        let params: Vec<MuscleParams> = (0..11)
            .map(|i| {
                let lopt = 0.04 + 0.01 * i as f64;
                MuscleParams {
                    max_force: 20.0 + 15.0 * i as f64,
                    optimal_length: lopt,
                    tendon_slack: 0.02 + 0.005 * i as f64,
                    height: lopt * (0.05 * i as f64).sin(),
                    inv_optimal_length: 1.0 / lopt,
                }
            })
            .collect();
        let table = TensionTable::new(&params);
        let mut out = vec![f64::NAN; params.len()];
        for step in 0..200 {
            let x = step as f64;
            let a: Vec<f64> = (0..11).map(|m| ((m as f64 + x) * 0.13).fract()).collect();
            let l: Vec<f64> = (0..11)
                .map(|m| {
                    let p = &params[m];
                    let stretch = ((x * 0.37 + m as f64) * 0.11).fract();
                    p.tendon_slack + p.optimal_length * (0.02 + 1.8 * stretch)
                })
                .collect();
            let v: Vec<f64> = (0..11)
                .map(|m| 0.9 * (x * 0.7 + m as f64 * 1.3).sin())
                .collect();
            table.tensions(&a, &l, &v, &mut out);
            for m in 0..11 {
                let p = &params[m];
                let scalar = p.force(a[m], &p.fibre(l[m], v[m]));
                assert_eq!(out[m], scalar, "muscle {m}, step {step}");
            }
        }
    }
}
