//! The neuromuscular controller of the neck, after Lee and Terzopoulos (2006): a voluntary
//! controller at 25 Hz and a reflex controller at the physics rate.
//!
//! - Target: a head orientation (yaw, pitch, roll relative to the torso, see
//!   [`Plant::head_orientation`]). It is spread over the eight joints in proportion to each
//!   joint's range in that direction (the osim's coupling of the levels), so a single-axis target
//!   is met exactly when every joint is at its share. Beyond the head's range (the sum of the
//!   joints' ranges) a target is clamped to it; a NaN is an error.
//! - Voluntary controller, every 40 ms of simulated time: for the target posture it computes the
//!   muscle lengths there (the reflex setpoints; setpoint strain rates are 0 at a still target)
//!   and the feed-forward activations of least effort that hold the posture: the box-constrained
//!   least squares `min |A a - tau|^2 + effort |a|^2, 0 <= a <= 1`, where `A` maps activations to
//!   joint torques at the target (moment arms times active force capacity) and `tau` is what
//!   gravity, the bushings and the passive muscle forces leave to hold there. Between targets
//!   the setpoints move from the current posture to the target on a minimum-jerk path of
//!   [`ControlParams::movement_time`] (0.25 s), as voluntary movements do.
//! - Reflex controller, every physics step: `u = a_ff + tone + kp e + kd de/dt` for each muscle,
//!   clamped to `[0, 1]`, where `e` is the muscle's strain from its setpoint (length difference
//!   over optimal fibre length). Tone is co-contraction: every muscle's baseline rises (and the
//!   feed-forward is solved with it, so the posture stays), which stiffens the neck through the
//!   muscles' force-length and force-velocity properties. Scaling the reflex gains with tone as
//!   well was tried and made the neck deflect more under a push (measured: a 1 N s forward push
//!   peaked at 1.76 deg with tone 0 and 2.71 deg with tone 0.15 and gains 2.5 times larger,
//!   against 1.61 deg with tone 0.15 alone), because a muscle's stretch reflex spans several
//!   joints and does not map onto the head's orientation alone.
//! - The correction: once a movement has ended, the head's remaining error (the rotation from
//!   the head to the target, as a rotation vector) is integrated into a correction of the
//!   setpoints, each component held to [`ControlParams::max_correction`]. A target is spread as
//!   the rotation vector of the rotation it names (yaw, then pitch, then roll), not as its three
//!   angles taken for one, so a combined target needs less correction.
//! - A known limit: the muscles cannot hold every target of the joints' summed range. A single-axis
//!   yaw stops short at about 51 degrees (yaw 60 ends at 50.5, 8 s in; 54 at 51.6), as do some
//!   combined targets (65, 30, 0 ends 22 degrees off). Without the correction's bound these were
//!   reached for a moment and then lost: the correction wound up to thousands of degrees, most
//!   likely past where more of it turns the head further, and the head fell away into pitch and
//!   roll (yaw 60 ended 4 s later at yaw 3.3, pitch 24.4, roll 9.9). The targets held before are
//!   still held; those measured needed corrections of at most 37 degrees a component (45, -40,
//!   -35). Over 80 random targets (yaw -65 to 65, pitch -60 to 45, roll -40 to 40 degrees, 8 s
//!   each) 58 end within a degree, against 57 before, and the other 22 end 1.5 to 18 degrees off,
//!   against 9.6 to 242 for the other 23 before. A box bound around the head's range (tried before
//!   this one) broke combined targets that need setpoints past it.

use glam::{DQuat, DVec3, EulerRot};

use crate::NeckError;
use crate::multibody::{JOINTS, JointState};
use crate::plant::{Plant, rotation_vector};
use crate::spatial::Force;
use crate::vector::{Isa, dispatch};

/// Controller settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlParams {
    /// Rate of the voluntary controller, Hz. Default 25.
    pub voluntary_rate: f64,
    /// Rate at which the voluntary controller corrects a remaining head error once a movement
    /// has ended (it moves the setpoints by this share of the error per second), 1/s. Default 6.
    pub correction_rate: f64,
    /// Reflex gain on strain: excitation per unit strain. Default 30.
    pub kp: f64,
    /// Reflex gain on strain rate: excitation per unit strain per second. Default 3.
    pub kd: f64,
    /// Co-contraction tone in `[0, 1]`: baseline activation of every muscle. Default 0.02.
    pub tone: f64,
    /// Weight of effort against torque error in the feed-forward solve, (N m)^2. Default 1e-4.
    pub effort: f64,
    /// Duration of the setpoints' minimum-jerk path to a new target, s. Default 0.25.
    pub movement_time: f64,
    /// Largest correction of the head target, per rotation-vector component, rad. Default
    /// 0.698 (40 degrees): the held targets measured needed up to 37, and bounds of 30, 40 and
    /// 50 degrees stopped yaw 60 at 52.3, 50.5 and 47.1 degrees (a larger correction turns the
    /// head less once the setpoints are past the range).
    pub max_correction: f64,
}

impl Default for ControlParams {
    fn default() -> Self {
        Self {
            voluntary_rate: 25.0,
            correction_rate: 6.0,
            kp: 30.0,
            kd: 3.0,
            tone: 0.02,
            effort: 1e-4,
            movement_time: 0.25,
            max_correction: 40f64.to_radians(),
        }
    }
}

impl ControlParams {
    /// Checks every field's range; the error names the field and its range.
    pub fn validate(&self) -> Result<(), NeckError> {
        use Bound::{AboveZero, AtLeastZero, ZeroToOne};
        check_fields(
            "controller",
            &[
                ("voluntary_rate", self.voluntary_rate, AboveZero),
                ("correction_rate", self.correction_rate, AtLeastZero),
                ("kp", self.kp, AtLeastZero),
                ("kd", self.kd, AtLeastZero),
                ("tone", self.tone, ZeroToOne),
                ("effort", self.effort, AtLeastZero),
                ("movement_time", self.movement_time, AboveZero),
                ("max_correction", self.max_correction, AtLeastZero),
            ],
        )
    }
}

/// The range a setting must lie in (and be finite).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Bound {
    AboveZero,
    AtLeastZero,
    ZeroToOne,
    /// Above 0 and at most this.
    AboveZeroTo(f64),
}

impl Bound {
    fn holds(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Self::AboveZero => v > 0.0,
                Self::AtLeastZero => v >= 0.0,
                Self::ZeroToOne => (0.0..=1.0).contains(&v),
                Self::AboveZeroTo(max) => v > 0.0 && v <= max,
            }
    }

    fn text(self) -> String {
        match self {
            Self::AboveZero => "a finite value above 0".into(),
            Self::AtLeastZero => "a finite value of at least 0".into(),
            Self::ZeroToOne => "0 to 1".into(),
            Self::AboveZeroTo(max) => format!("a value above 0 and at most {max}"),
        }
    }
}

/// The first of `checks` (name, value, range) out of its range, as an error naming `what`, the
/// field and the range.
pub(crate) fn check_fields(what: &str, checks: &[(&str, f64, Bound)]) -> Result<(), NeckError> {
    match checks.iter().find(|(_, v, bound)| !bound.holds(*v)) {
        Some((name, v, bound)) => Err(NeckError::Invalid(format!(
            "{what} setting {name} = {v}: expected {}",
            bound.text()
        ))),
        None => Ok(()),
    }
}

/// A head orientation relative to the torso, rad (see [`Plant::head_orientation`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadTarget {
    /// About the vertical; positive turns the face to the left.
    pub yaw: f64,
    /// About the right-pointing axis; positive lifts the face (extension).
    pub pitch: f64,
    /// About the anterior axis; positive tilts the head to the right.
    pub roll: f64,
}

impl HeadTarget {
    /// Upright, facing forward.
    pub const NEUTRAL: HeadTarget = HeadTarget {
        yaw: 0.0,
        pitch: 0.0,
        roll: 0.0,
    };

    /// From degrees.
    pub fn degrees(yaw: f64, pitch: f64, roll: f64) -> Self {
        Self {
            yaw: yaw.to_radians(),
            pitch: pitch.to_radians(),
            roll: roll.to_radians(),
        }
    }

    /// The rotation it names: yaw, then pitch, then roll, intrinsic (as
    /// [`Plant::head_orientation`] reads them).
    pub fn rotation(&self) -> DQuat {
        DQuat::from_euler(EulerRot::YZX, self.yaw, self.pitch, self.roll)
    }
}

/// The controller's state.
#[derive(Debug, Clone)]
pub struct Controller {
    /// Settings.
    pub params: ControlParams,
    target: HeadTarget,
    /// The rotation the target names, relative to the torso.
    target_rotation: DQuat,
    /// The target's joint rotation vectors.
    goal: [DVec3; JOINTS],
    /// Joint rotation vectors where the current movement started.
    start: [DVec3; JOINTS],
    movement_start: f64,
    /// The voluntary correction of the head target (rotation-vector components), rad.
    correction: DVec3,
    /// Feed-forward activations at the target.
    pub feedforward: Vec<f64>,
    /// Setpoint lengths (m).
    setpoint_length: Vec<f64>,
    /// Setpoint rates (m/s).
    setpoint_rate: Vec<f64>,
    next_voluntary: f64,
    /// Voluntary ticks so far.
    voluntary_ticks: u64,
    needs_solve: bool,
    /// The last excitations sent to the muscles.
    pub excitation: Vec<f64>,
}

impl Controller {
    /// A controller holding the head upright.
    pub fn new(plant: &Plant, params: ControlParams) -> Self {
        let n = plant.muscles.len();
        Self {
            params,
            target: HeadTarget::NEUTRAL,
            target_rotation: DQuat::IDENTITY,
            goal: [DVec3::ZERO; JOINTS],
            start: [DVec3::ZERO; JOINTS],
            movement_start: 0.0,
            correction: DVec3::ZERO,
            feedforward: vec![0.0; n],
            setpoint_length: vec![0.0; n],
            setpoint_rate: vec![0.0; n],
            next_voluntary: 0.0,
            voluntary_ticks: 0,
            needs_solve: true,
            excitation: vec![0.0; n],
        }
    }

    /// How many times the voluntary controller has run.
    pub fn voluntary_ticks(&self) -> u64 {
        self.voluntary_ticks
    }

    /// The current target.
    pub fn target(&self) -> HeadTarget {
        self.target
    }

    /// Sets a new target; the voluntary controller takes it up at its next tick. Returns the
    /// target after clamping to the reachable range.
    pub fn set_target(&mut self, plant: &Plant, t: HeadTarget) -> Result<HeadTarget, NeckError> {
        if !(t.yaw.is_finite() && t.pitch.is_finite() && t.roll.is_finite()) {
            return Err(NeckError::Invalid(format!(
                "head target yaw {}, pitch {}, roll {} rad is not finite",
                t.yaw, t.pitch, t.roll
            )));
        }
        let (lo, hi) = head_range(plant);
        // Rotation-vector components: x roll, y yaw, z pitch.
        let want = DVec3::new(t.roll, t.yaw, t.pitch).clamp(lo, hi);
        let clamped = HeadTarget {
            roll: want.x,
            yaw: want.y,
            pitch: want.z,
        };
        self.target_rotation = clamped.rotation();
        self.goal = spread(plant, rotation_vector(self.target_rotation).clamp(lo, hi));
        self.correction = DVec3::ZERO;
        self.start =
            std::array::from_fn(|i| crate::plant::rotation_vector(plant.state().rotation[i]));
        self.movement_start = plant.time;
        self.target = clamped;
        self.needs_solve = true;
        self.next_voluntary = plant.time;
        Ok(clamped)
    }

    /// The voluntary controller's work, when its tick is due.
    fn voluntary(&mut self, plant: &Plant) {
        if self.needs_solve {
            self.feedforward = feedforward(plant, &self.goal, self.params.effort, self.params.tone);
            self.needs_solve = false;
        }
        let h = 1.0 / self.params.voluntary_rate;
        // Once the movement is over, what is left of the head error moves the setpoints.
        if plant.time >= self.movement_start + self.params.movement_time {
            let error = rotation_vector(self.target_rotation * plant.head_rotation().inverse());
            let max = DVec3::splat(self.params.max_correction.max(0.0));
            self.correction =
                (self.correction + error * (self.params.correction_rate * h)).clamp(-max, max);
        }
        let correction = spread(plant, self.correction);
        // Setpoints on the minimum-jerk path, at this tick and a little later for the rate.
        let at = |t: f64| -> JointState {
            let s = ((t - self.movement_start) / self.params.movement_time).clamp(0.0, 1.0);
            let w = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
            let mut js = JointState::default();
            for i in 0..JOINTS {
                let phi = self.start[i] + (self.goal[i] - self.start[i]) * w + correction[i];
                js.rotation[i] = DQuat::from_scaled_axis(phi);
            }
            js
        };
        let (k0, k1) = (
            plant.body.kinematics(&at(plant.time)),
            plant.body.kinematics(&at(plant.time + h)),
        );
        for m in 0..plant.muscles.len() {
            let l0 = plant.muscle_length(&k0, m).0;
            let l1 = plant.muscle_length(&k1, m).0;
            self.setpoint_length[m] = l0;
            self.setpoint_rate[m] = (l1 - l0) / h;
        }
    }

    /// One control step at the physics rate: runs the voluntary controller when due, then the
    /// reflex, and returns the excitations.
    pub fn excitations(&mut self, plant: &Plant) -> &[f64] {
        if plant.time + 1e-12 >= self.next_voluntary {
            self.voluntary(plant);
            self.next_voluntary = plant.time + 1.0 / self.params.voluntary_rate;
            self.voluntary_ticks += 1;
        }
        dispatch(
            Isa::Best,
            Reflex {
                params: &self.params,
                length: &plant.lengths,
                speed: &plant.speeds,
                setpoint_length: &self.setpoint_length,
                setpoint_rate: &self.setpoint_rate,
                inv_optimal_length: plant.inv_optimal_lengths(),
                feedforward: &self.feedforward,
                excitation: &mut self.excitation,
            },
        );
        &self.excitation
    }
}

/// The reflex over every muscle: `u = a_ff + tone + kp e + kd de/dt`, clamped to `[0, 1]`
/// (0 where it is not finite), with the plant's lengths and speeds of its last force
/// evaluation (the current posture). One loop over slices of equal length with no branch,
/// compiled for the instruction set that [`pulp`] finds.
struct Reflex<'a> {
    params: &'a ControlParams,
    length: &'a [f64],
    speed: &'a [f64],
    setpoint_length: &'a [f64],
    setpoint_rate: &'a [f64],
    inv_optimal_length: &'a [f64],
    feedforward: &'a [f64],
    excitation: &'a mut [f64],
}

impl pulp::WithSimd for Reflex<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let n = self.excitation.len();
        let (l, v, l_set, v_set, inv, ff) = (
            &self.length[..n],
            &self.speed[..n],
            &self.setpoint_length[..n],
            &self.setpoint_rate[..n],
            &self.inv_optimal_length[..n],
            &self.feedforward[..n],
        );
        let p = self.params;
        for m in 0..n {
            let e = (l[m] - l_set[m]) * inv[m];
            let de = (v[m] - v_set[m]) * inv[m];
            let u = ff[m] + p.tone + p.kp * e + p.kd * de;
            self.excitation[m] = if u.is_finite() {
                u.clamp(0.0, 1.0)
            } else {
                0.0
            };
        }
    }
}

/// The head's range: sums of the joints' lower and upper limits, as rotation-vector
/// components (x roll, y yaw, z pitch).
pub fn head_range(plant: &Plant) -> (DVec3, DVec3) {
    plant
        .joints
        .iter()
        .fold((DVec3::ZERO, DVec3::ZERO), |(lo, hi), j| {
            (lo + j.lo, hi + j.hi)
        })
}

/// A head rotation (rotation-vector components: x roll, y yaw, z pitch) spread over the joints
/// in proportion to each joint's range in that direction.
fn spread(plant: &Plant, v: DVec3) -> [DVec3; JOINTS] {
    let (lo, hi) = head_range(plant);
    std::array::from_fn(|i| {
        let j = &plant.joints[i];
        DVec3::select(v.cmpge(DVec3::ZERO), v * j.hi / hi, v * j.lo / lo)
    })
}

/// Least-effort activations that hold the joints at rotation vectors `goal` against gravity,
/// the bushings, passive muscle force and the tone's activation of every muscle.
fn feedforward(plant: &Plant, goal: &[DVec3; JOINTS], effort: f64, tone: f64) -> Vec<f64> {
    let n = plant.muscles.len();
    let mut s = JointState::default();
    for i in 0..JOINTS {
        s.rotation[i] = DQuat::from_scaled_axis(goal[i]);
    }
    let k = plant.body.kinematics(&s);
    // Torque the muscles must supply: gravity's bias minus the passive joint torques.
    let bias = plant.body.inverse_dynamics(
        &s,
        &k,
        &[DVec3::ZERO; JOINTS],
        &[Force::default(); JOINTS],
        plant.params.gravity,
    );
    let passive = plant.passive_torques(&s);
    let dof = 3 * JOINTS;
    let mut tau: Vec<f64> = (0..dof)
        .map(|d| bias[d / 3][d % 3] - passive[d / 3][d % 3])
        .collect();
    // Moment arms by central differences of the muscle lengths: generalised force per newton
    // of tension is -dl/dtheta.
    let h = 1e-6;
    let mut arm = vec![0.0; dof * n];
    for d in 0..dof {
        let mut w = DVec3::ZERO;
        w[d % 3] = h;
        let mut plus = s.clone();
        plus.rotation[d / 3] = s.rotation[d / 3] * DQuat::from_scaled_axis(w);
        let mut minus = s.clone();
        minus.rotation[d / 3] = s.rotation[d / 3] * DQuat::from_scaled_axis(-w);
        let (kp, km) = (plant.body.kinematics(&plus), plant.body.kinematics(&minus));
        for m in 0..n {
            arm[d * n + m] =
                -(plant.muscle_length(&kp, m).0 - plant.muscle_length(&km, m).0) / (2.0 * h);
        }
    }
    let mut capacity = vec![0.0; n];
    for m in 0..n {
        let (l, _) = plant.muscle_length(&k, m);
        let params = &plant.muscles[m].params;
        let fibre = params.fibre(l, 0.0);
        capacity[m] = params.active_capacity(&fibre);
        // The passive force and the tone's share of the active force are there anyway.
        let passive_force = params.force(0.0, &fibre) + tone * capacity[m];
        for d in 0..dof {
            tau[d] -= arm[d * n + m] * passive_force;
        }
    }
    // Columns of A: torque per unit activation.
    let a_mat: Vec<f64> = (0..dof * n).map(|i| arm[i] * capacity[i % n]).collect();
    bounded_least_squares(&a_mat, &tau, effort)
}

/// `argmin |A a - tau|^2 + effort |a|^2` over `0 <= a <= 1`, for `A` of `tau.len()` rows and
/// `a.len() / tau.len()` columns (row-major) and `effort > 0`.
///
/// A primal active-set method (Nocedal and Wright, "Numerical Optimization", 2006, section
/// 16.5): from `a = 0`, with every variable held at its bound, each round solves for the free
/// variables with the others held; if that point leaves the box the round steps toward it
/// until the first variable meets a bound and holds that one, otherwise it moves there and
/// frees the held variable whose multiplier most wants it inside. The objective falls every
/// round and the method ends at the optimum after finitely many. The free variables are
/// solved for by `solve_free`, on whichever side of `A_F` is smaller: with no more free
/// muscles than rows (24 joint torques) their own normal equations, otherwise the rows'
/// system `A_F A_F^T + effort I`, either of full rank and so far better conditioned than the
/// normal equations of all 72 muscles. Projected Gauss-Seidel on those, used before, had not
/// converged after 2000 sweeps, and a new target took 10.5 ms; it now takes 0.9 ms (both with
/// the moment arms' finite differences). Should a round's factorisation fail or the rounds
/// run out (neither seen), the last point, always inside the box, is returned.
pub fn bounded_least_squares(a_mat: &[f64], tau: &[f64], effort: f64) -> Vec<f64> {
    let rows = tau.len();
    let n = a_mat.len() / rows;
    let column = |j: usize| (0..rows).map(move |r| a_mat[r * n + j]);
    // Gradient of 1/2 the objective: A^T (A a - tau) + effort a.
    let gradient = |a: &[f64]| -> Vec<f64> {
        let residual: Vec<f64> = (0..rows)
            .map(|r| {
                let row = &a_mat[r * n..(r + 1) * n];
                row.iter().zip(a).map(|(x, y)| x * y).sum::<f64>() - tau[r]
            })
            .collect();
        (0..n)
            .map(|j| column(j).zip(&residual).map(|(x, y)| x * y).sum::<f64>() + effort * a[j])
            .collect()
    };
    let scale = (0..n)
        .map(|j| column(j).zip(tau).map(|(x, y)| x * y).sum::<f64>().abs())
        .fold(effort, f64::max);
    let tolerance = 1e-12 * scale;
    let mut a = vec![0.0; n];
    let mut held = vec![true; n];
    for _ in 0..20 * n {
        let free: Vec<usize> = (0..n).filter(|&j| !held[j]).collect();
        // The held variables' share of A a, and what is left of tau for the free ones.
        let mut rest = tau.to_vec();
        for j in (0..n).filter(|&j| held[j] && a[j] != 0.0) {
            for (r, x) in column(j).enumerate() {
                rest[r] -= x * a[j];
            }
        }
        let mut target = a.clone();
        if !free.is_empty() {
            let Some(solution) = solve_free(a_mat, n, &free, &rest, effort) else {
                return a;
            };
            for (&j, x) in free.iter().zip(solution) {
                target[j] = x;
            }
        }
        // Step toward the target until the first free variable meets a bound.
        let mut step = 1.0;
        let mut blocking = None;
        for &j in &free {
            let (from, to) = (a[j], target[j]);
            let limit = if to < 0.0 {
                from / (from - to)
            } else if to > 1.0 {
                (1.0 - from) / (to - from)
            } else {
                continue;
            };
            if limit < step {
                step = limit;
                blocking = Some(j);
            }
        }
        for &j in &free {
            a[j] += step * (target[j] - a[j]);
        }
        if let Some(j) = blocking {
            a[j] = if target[j] < 0.0 { 0.0 } else { 1.0 };
            held[j] = true;
            continue;
        }
        // At the free optimum: free the held variable whose multiplier is most negative.
        let g = gradient(&a);
        let wants_in = (0..n)
            .filter(|&j| held[j])
            .map(|j| (j, if a[j] == 0.0 { g[j] } else { -g[j] }))
            .filter(|&(_, multiplier)| multiplier < -tolerance)
            .min_by(|x, y| x.1.total_cmp(&y.1));
        match wants_in {
            Some((j, _)) => held[j] = false,
            None => return a,
        }
    }
    a
}

/// `argmin |A_F x - r|^2 + effort |x|^2` over the columns `free` of `A` (`n` columns,
/// row-major), by whichever side's system is smaller and so has full rank: the columns'
/// `(A_F^T A_F + effort I) x = A_F^T r`, or the rows' `x = A_F^T (A_F A_F^T + effort I)^-1 r`.
/// `None` if the factorisation fails.
fn solve_free(a_mat: &[f64], n: usize, free: &[usize], r: &[f64], effort: f64) -> Option<Vec<f64>> {
    let rows = r.len();
    let m = free.len();
    let entry = |row: usize, j: usize| a_mat[row * n + j];
    if m <= rows {
        let mut q = vec![0.0; m * m];
        let mut rhs = vec![0.0; m];
        for (x, &i) in free.iter().enumerate() {
            rhs[x] = (0..rows).map(|row| entry(row, i) * r[row]).sum();
            for (y, &j) in free.iter().enumerate().skip(x) {
                let v: f64 = (0..rows).map(|row| entry(row, i) * entry(row, j)).sum();
                q[x * m + y] = v;
                q[y * m + x] = v;
            }
            q[x * m + x] += effort;
        }
        crate::multibody::solve_spd(&q, &rhs)
    } else {
        let mut q = vec![0.0; rows * rows];
        for x in 0..rows {
            for y in x..rows {
                let v: f64 = free.iter().map(|&j| entry(x, j) * entry(y, j)).sum();
                q[x * rows + y] = v;
                q[y * rows + x] = v;
            }
            q[x * rows + x] += effort;
        }
        let y = crate::multibody::solve_spd(&q, r)?;
        Some(
            free.iter()
                .map(|&j| (0..rows).map(|row| entry(row, j) * y[row]).sum())
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wide `rows x n` matrix, as the feed-forward problem's is (24 joint torques, 72
    /// muscles), and torques to meet; the same every run.
    fn wide_problem(seed: u64, rows: usize, n: usize) -> (Vec<f64>, Vec<f64>) {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let a: Vec<f64> = (0..rows * n).map(|_| rng.random_range(-5.0..5.0)).collect();
        let tau: Vec<f64> = (0..rows).map(|_| rng.random_range(-20.0..20.0)).collect();
        (a, tau)
    }

    /// The bounded least-squares solve meets the optimality conditions: inside the box the
    /// gradient vanishes, at 0 it points up, at 1 down.
    #[test]
    fn bounded_least_squares_meets_the_optimality_conditions() {
        let effort = 1e-4;
        for seed in 0..20 {
            let (rows, n) = (24, 72);
            let (a_mat, tau) = wide_problem(seed, rows, n);
            let a = bounded_least_squares(&a_mat, &tau, effort);
            let residual: Vec<f64> = (0..rows)
                .map(|r| (0..n).map(|j| a_mat[r * n + j] * a[j]).sum::<f64>() - tau[r])
                .collect();
            let mut free = 0;
            for j in 0..n {
                let g = (0..rows)
                    .map(|r| a_mat[r * n + j] * residual[r])
                    .sum::<f64>()
                    + effort * a[j];
                assert!(
                    (0.0..=1.0).contains(&a[j]),
                    "seed {seed}: a[{j}] = {}",
                    a[j]
                );
                let tol = 1e-8;
                if a[j] == 0.0 {
                    assert!(g >= -tol, "seed {seed}: a[{j}] = 0 with gradient {g}");
                } else if a[j] == 1.0 {
                    assert!(g <= tol, "seed {seed}: a[{j}] = 1 with gradient {g}");
                } else {
                    free += 1;
                    assert!(
                        g.abs() <= tol,
                        "seed {seed}: a[{j}] = {} with gradient {g}",
                        a[j]
                    );
                }
            }
            assert!(free > 0, "seed {seed}: some variables end inside the box");
        }
    }

    /// One row, two columns: `min (x + y - 3)^2 + e (x^2 + y^2)` has `x = y = 1` at the
    /// upper bounds; `min (x - y - 0.5)^2 + e |.|^2` has y = 0 and x just under 0.5.
    #[test]
    fn bounded_least_squares_small_cases() {
        let e = 1e-6;
        let a = bounded_least_squares(&[1.0, 1.0], &[3.0], e);
        assert_eq!(a, vec![1.0, 1.0]);
        let a = bounded_least_squares(&[1.0, -1.0], &[0.5], e);
        assert_eq!(a[1], 0.0);
        assert!((a[0] - 0.5 / (1.0 + e)).abs() < 1e-12, "{a:?}");
    }
}
