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

/// Every muscle's parameters by field, with scratch space: the tension pass of each physics
/// step, the curves of [`MuscleParams::fibre`] and [`MuscleParams::force`] as short loops over
/// plain slices, one stage of the curves each, which the compiler turns into vector
/// instructions and the processor overlaps across muscles (one muscle at a time waits on its
/// chain of a square root, two divisions and two exponentials). The same operations in the
/// same order as the scalar functions, so the same figures; a test holds the two equal.
#[derive(Debug, Clone)]
pub struct TensionTable {
    max_force: Vec<f64>,
    tendon_slack: Vec<f64>,
    shortest_along: Vec<f64>,
    height_squared: Vec<f64>,
    inv_optimal_length: Vec<f64>,
    /// Scratch, per muscle: fibre length along the tendon (m), then the normalised fibre
    /// length.
    along: Vec<f64>,
    length: Vec<f64>,
    /// Scratch: normalised fibre velocity, then the force-velocity factor.
    velocity: Vec<f64>,
    /// Scratch: cosine of the pennation angle.
    cos: Vec<f64>,
    /// Scratch: active and passive force-length factors.
    active: Vec<f64>,
    passive: Vec<f64>,
}

impl TensionTable {
    /// The table of these muscles.
    pub fn new(params: &[MuscleParams]) -> Self {
        let field = |get: fn(&MuscleParams) -> f64| params.iter().map(get).collect::<Vec<_>>();
        let n = params.len();
        Self {
            max_force: field(|p| p.max_force),
            tendon_slack: field(|p| p.tendon_slack),
            shortest_along: field(|p| 0.05 * p.optimal_length),
            height_squared: field(|p| p.height * p.height),
            inv_optimal_length: field(|p| p.inv_optimal_length),
            along: vec![0.0; n],
            length: vec![0.0; n],
            velocity: vec![0.0; n],
            cos: vec![0.0; n],
            active: vec![0.0; n],
            passive: vec![0.0; n],
        }
    }

    /// Tendon forces (N) into `out` at activations `activation`, path lengths `length` (m)
    /// and lengthening speeds `speed` (m/s), one per muscle.
    pub fn tensions(&mut self, activation: &[f64], length: &[f64], speed: &[f64], out: &mut [f64]) {
        let n = self.max_force.len();
        let (activation, length, speed, out) =
            (&activation[..n], &length[..n], &speed[..n], &mut out[..n]);
        for m in 0..n {
            self.along[m] = (length[m] - self.tendon_slack[m]).max(self.shortest_along[m]);
        }
        for m in 0..n {
            let along = self.along[m];
            let lf = (along * along + self.height_squared[m]).sqrt();
            let cos = along / lf;
            self.cos[m] = cos;
            self.length[m] = lf * self.inv_optimal_length[m];
            self.velocity[m] =
                speed[m] * cos * self.inv_optimal_length[m] * (1.0 / MAX_CONTRACTION_VELOCITY);
        }
        for v in &mut self.velocity {
            *v = force_velocity(*v);
        }
        for (a, &l) in self.active.iter_mut().zip(&self.length) {
            *a = active_force_length(l);
        }
        for (p, &l) in self.passive.iter_mut().zip(&self.length) {
            *p = passive_force_length(l);
        }
        for m in 0..n {
            let active = activation[m] * self.active[m] * self.velocity[m];
            out[m] = (self.max_force[m] * (active + self.passive[m]) * self.cos[m]).max(0.0);
        }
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
        let mut table = TensionTable::new(&params);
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
