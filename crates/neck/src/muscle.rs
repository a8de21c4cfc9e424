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
    #[inline]
    pub fn step(&self, a: f64, u: f64, dt: f64) -> f64 {
        let tau = if u > a {
            self.tau_activation * (0.5 + 1.5 * a)
        } else {
            self.tau_deactivation / (0.5 + 1.5 * a)
        };
        let next = (a + dt * (u - a) / tau).clamp(0.0, 1.0);
        // A relaxing muscle's activation decays geometrically toward zero and would, after
        // some minutes of simulated time, reach subnormal numbers, which the processor
        // multiplies a hundred times slower: below 1e-12 it is zero.
        if next < 1e-12 { 0.0 } else { next }
    }
}

/// Maximum fibre shortening velocity in optimal lengths per second.
pub const MAX_CONTRACTION_VELOCITY: f64 = 10.0;

/// Active force-length factor.
#[inline]
pub fn active_force_length(l: f64) -> f64 {
    // Multiplications by the reciprocals of the curves' constants rather than divisions: a
    // division costs as much as the rest of a muscle's force.
    const INV_WIDTH: f64 = 1.0 / 0.45;
    (-(l - 1.0) * (l - 1.0) * INV_WIDTH).exp()
}

/// Passive force-length factor.
#[inline]
pub fn passive_force_length(l: f64) -> f64 {
    const SHAPE: f64 = 4.0 / 0.6;
    // 1 / (e^4 - 1)
    const SCALE: f64 = 1.0 / 53.598_150_033_144_236;
    if l <= 1.0 {
        0.0
    } else {
        ((SHAPE * (l - 1.0)).exp() - 1.0) * SCALE
    }
}

/// Force-velocity factor of the normalised fibre velocity (lengthening positive).
#[inline]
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
