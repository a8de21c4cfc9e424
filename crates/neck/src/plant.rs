//! The neck as a physical system: the multibody, the passive joints (the osim's bushings plus
//! soft limits) and the muscles, stepped at a fixed rate (4 kHz by default).

use glam::{DMat3, DQuat, DVec3, EulerRot};

use crate::data::{BASE, NeckData};
use crate::multibody::{JOINTS, JointState, Kinematics, Multibody};
use crate::muscle::{ActivationDynamics, Fibre, MuscleParams, TensionTable};
use crate::paths::{PathPoint, PathTable};
use crate::spatial::{Force, skew};
use crate::vector::Isa;

/// Physical settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantParams {
    /// Physics step, s. Default 0.00025 (4 kHz); at most [`PlantParams::MAX_DT`].
    pub dt: f64,
    /// Whether gravity acts. Default true.
    pub gravity: bool,
    /// Scale of the bushings' joint damping (0 turns damping off). Default 1.
    pub damping_scale: f64,
    /// Scale of the bushings' joint stiffness. Default 1.
    pub stiffness_scale: f64,
    /// Stiffness of the soft joint limits beyond each joint's range, N m/rad. Default 50.
    pub limit_stiffness: f64,
    /// Whether muscles act (passive and active force). Default true.
    pub muscles: bool,
    /// Activation time constants.
    pub activation: ActivationDynamics,
}

impl PlantParams {
    /// The longest physics step, s (500 Hz): the explicit integration of the stiff neck holds a
    /// 30 degree yaw with it (`crates/neck/tests/control.rs`), while a hostile pass found 5 ms
    /// diverge and 0.1 to 1 s end with the head past its range, nowhere near the target, with
    /// no error.
    pub const MAX_DT: f64 = 0.002;

    /// Checks every field's range; the error names the field and its range.
    pub fn validate(&self) -> Result<(), crate::NeckError> {
        use crate::control::Bound::{AboveZero, AboveZeroTo, AtLeastZero};
        let a = &self.activation;
        crate::control::check_fields(
            "plant",
            &[
                ("dt", self.dt, AboveZeroTo(Self::MAX_DT)),
                ("damping_scale", self.damping_scale, AtLeastZero),
                ("stiffness_scale", self.stiffness_scale, AtLeastZero),
                ("limit_stiffness", self.limit_stiffness, AtLeastZero),
                ("tau_activation", a.tau_activation, AboveZero),
                ("tau_deactivation", a.tau_deactivation, AboveZero),
            ],
        )
    }
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            dt: 0.00025,
            gravity: true,
            damping_scale: 1.0,
            stiffness_scale: 1.0,
            limit_stiffness: 50.0,
            muscles: true,
            activation: ActivationDynamics::default(),
        }
    }
}

/// Where a muscle point is fixed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Anchor {
    /// On the fixed torso, at this point of the torso frame, m.
    Torso(DVec3),
    /// On body `.0`, at `.1` in its joint-centred frame, m.
    Body(usize, DVec3),
}

/// A muscle: its parameters and path.
#[derive(Debug, Clone)]
pub struct Muscle {
    /// Name in the osim.
    pub name: String,
    /// Parameters.
    pub params: MuscleParams,
    /// Path points from origin to insertion.
    pub path: Vec<Anchor>,
}

/// A muscle's geometry and force at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MuscleState {
    /// Path length, m.
    pub length: f64,
    /// Lengthening speed, m/s.
    pub speed: f64,
    /// Tendon force, N.
    pub force: f64,
}

/// Passive figures of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointPassive {
    /// Stiffness about x, y, z, N m/rad.
    pub stiffness: DVec3,
    /// Damping about x, y, z, N m s/rad.
    pub damping: DVec3,
    /// Lower limits of the rotation vector's components, rad.
    pub lo: DVec3,
    /// Upper limits, rad.
    pub hi: DVec3,
}

/// The plant: model, parameters and state.
#[derive(Debug, Clone)]
pub struct Plant {
    /// The rigid chain.
    pub body: Multibody,
    /// The 72 muscles.
    pub muscles: Vec<Muscle>,
    /// The eight joints' passive figures.
    pub joints: Vec<JointPassive>,
    /// Settings.
    pub params: PlantParams,
    /// Joint positions and velocities ([`Plant::state`]; written only by [`Plant::step`] and
    /// [`Plant::set_state`], so that the accelerations a step ends with can start the next).
    state: JointState,
    /// Muscle activations in `[0, 1]`.
    pub activation: Vec<f64>,
    /// Simulated time, s.
    pub time: f64,
    /// An external force on the skull at its centre of mass (torso frame, N) and the time it
    /// stops acting.
    pub head_push: Option<(DVec3, f64)>,
    /// The accelerations at the end of the last step, at the present state.
    cached: Option<[DVec3; JOINTS]>,
    /// The muscle paths as the per-step pass reads them.
    paths: PathTable,
    /// Muscle lengths (m) at the last force evaluation: the current posture after a step.
    pub lengths: Vec<f64>,
    /// Muscle lengthening speeds (m/s) at the last force evaluation (at the step's predicted
    /// end velocity).
    pub speeds: Vec<f64>,
}

/// The rotation vector of a unit quaternion (its logarithm), rad.
pub fn rotation_vector(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let s = q.xyz().length();
    if s < 1e-12 {
        return 2.0 * q.xyz();
    }
    let angle = 2.0 * s.atan2(q.w);
    q.xyz() * (angle / s)
}

/// `J_r^-1(phi)`: maps the body angular velocity of `exp(phi)` to `d phi / dt`.
pub fn right_jacobian_inverse(phi: DVec3) -> DMat3 {
    let t = phi.length();
    let px = skew(phi);
    let c = if t < 1e-4 {
        1.0 / 12.0 + t * t / 720.0
    } else {
        1.0 / (t * t) - (1.0 + t.cos()) / (2.0 * t * t.sin())
    };
    DMat3::IDENTITY + px * 0.5 + px * px * c
}

/// The rotation vector `phi` of a unit quaternion and `J_r^-1(phi)` together, with one
/// arctangent and no sine or cosine (see [`rotation_vector_and_coefficient`]).
pub fn rotation_vector_and_jacobian(q: DQuat) -> (DVec3, DMat3) {
    let (phi, c) = rotation_vector_and_coefficient(q);
    let px = skew(phi);
    (phi, DMat3::IDENTITY + px * 0.5 + px * px * c)
}

/// The rotation vector `phi` of a unit quaternion and the coefficient `c` of
/// `J_r^-1(phi) = I + [phi]x / 2 + c [phi]x^2`, with one arctangent and no sine or cosine:
/// with `t` the angle and `(w, v)` the quaternion, `(1 + cos t) / sin t = cot(t / 2) = w / |v|`.
pub fn rotation_vector_and_coefficient(q: DQuat) -> (DVec3, f64) {
    let q = if q.w < 0.0 { -q } else { q };
    let s = q.xyz().length();
    let t = 2.0 * s.atan2(q.w);
    if t < 1e-4 {
        let phi = if s < 1e-12 {
            2.0 * q.xyz()
        } else {
            q.xyz() * (t / s)
        };
        return (phi, 1.0 / 12.0 + t * t / 720.0);
    }
    // One division for both: with inv = 1 / (s t^2), t / s = t^3 inv and
    // 1 / t^2 - w / (2 s t) = inv (s - w t / 2).
    let inv = 1.0 / (s * t * t);
    (q.xyz() * (t * t * t * inv), inv * (s - 0.5 * q.w * t))
}

/// `J_r^-1(phi)^T g` for `J_r^-1 = I + [phi]x / 2 + c [phi]x^2`, by cross products
/// (`[phi]x` is antisymmetric and its square symmetric): `g - phi x g / 2 + c phi x (phi x g)`.
#[inline]
pub fn jacobian_inverse_transpose_times(phi: DVec3, c: f64, g: DVec3) -> DVec3 {
    let pg = phi.cross(g);
    g - pg * 0.5 + phi.cross(pg) * c
}

/// A product of unit quaternions brought back to unit length: one Newton step for
/// `1 / |q|`, `q (3 - |q|^2) / 2`, which is exact to rounding while `|q|^2 - 1` is of the
/// order of rounding, as it is after a product of unit quaternions, and spares a square root
/// and a division per joint and step. [`Plant::set_state`] normalises what it is given.
#[inline]
pub fn renormalized(q: DQuat) -> DQuat {
    q * (1.5 - 0.5 * q.length_squared())
}

/// The unit quaternion `exp(v / 2)` of a rotation vector `v` (rad): `(sin(h) v / |v|, cos h)`
/// with `h = |v| / 2`. A physics step turns a joint by far less than 0.01 rad, where the
/// series to `h^6` are exact to rounding (the next terms are below `1e-20`) and spare a
/// square root, a sine and a cosine; larger turns take the trigonometric form.
#[inline]
pub fn quat_from_rotation_vector(v: DVec3) -> DQuat {
    let h2 = 0.25 * v.length_squared();
    if h2 < 1e-4 {
        // sin(h) / h and cos(h), their Taylor series in h^2 (Horner).
        let sinc = 1.0 - h2 / 6.0 * (1.0 - h2 / 20.0 * (1.0 - h2 / 42.0));
        let cos = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0 * (1.0 - h2 / 30.0 * (1.0 - h2 / 56.0)));
        let xyz = v * (0.5 * sinc);
        DQuat::from_xyzw(xyz.x, xyz.y, xyz.z, cos)
    } else {
        DQuat::from_scaled_axis(v)
    }
}

impl Plant {
    /// A plant of the model `data`, at rest in the neutral posture, muscles relaxed.
    pub fn new(data: &NeckData, params: PlantParams) -> Self {
        let body = Multibody::new(data);
        let muscles: Vec<Muscle> = data
            .muscles
            .iter()
            .map(|m| Muscle {
                name: m.name.clone(),
                params: MuscleParams::new(m),
                path: m
                    .path
                    .iter()
                    .map(|p| {
                        let loc = DVec3::from_array(p.location);
                        if p.body == BASE {
                            Anchor::Torso(loc)
                        } else {
                            let i = data
                                .bodies
                                .iter()
                                .position(|b| b.name == p.body)
                                .expect("validated body name");
                            Anchor::Body(i, loc - body.bodies[i].origin_in_osim)
                        }
                    })
                    .collect(),
            })
            .collect();
        let joints = data
            .joints
            .iter()
            .map(|j| JointPassive {
                stiffness: DVec3::from_array(j.stiffness),
                damping: DVec3::from_array(j.damping),
                lo: DVec3::from_array(j.range_min),
                hi: DVec3::from_array(j.range_max),
            })
            .collect();
        let n = data.muscles.len();
        let points: Vec<Vec<PathPoint>> = muscles
            .iter()
            .map(|m| {
                m.path
                    .iter()
                    .map(|a| match *a {
                        Anchor::Torso(p) => (JOINTS, p),
                        Anchor::Body(i, p) => (i, p),
                    })
                    .collect()
            })
            .collect();
        let tensions = TensionTable::new(&muscles.iter().map(|m| m.params).collect::<Vec<_>>());
        let paths = PathTable::new(&points, tensions);
        let mut plant = Self {
            body,
            muscles,
            joints,
            params,
            state: JointState::default(),
            activation: vec![0.0; n],
            time: 0.0,
            head_push: None,
            cached: None,
            paths,
            lengths: vec![0.0; n],
            speeds: vec![0.0; n],
        };
        let state = plant.state.clone();
        plant.set_state(state);
        plant
    }

    /// Replaces the joint state (positions and velocities; the rotations are normalised) and
    /// brings the muscle lengths and speeds up to date.
    pub fn set_state(&mut self, mut s: JointState) {
        for r in &mut s.rotation {
            *r = r.normalize();
        }
        self.cached = Some(self.accelerations(&s));
        self.state = s;
    }

    /// Joint positions and velocities.
    pub fn state(&self) -> &JointState {
        &self.state
    }

    /// Each muscle's `1 / l_opt`, 1/m, as one slice.
    pub fn inv_optimal_lengths(&self) -> &[f64] {
        self.paths.tensions.inv_optimal_lengths()
    }

    /// The shipped model with default settings.
    pub fn default_model() -> Self {
        Self::new(&NeckData::default_model(), PlantParams::default())
    }

    /// Joint torques of the bushings and soft limits (N m, child frames), the stiffness part
    /// the exact gradient of `1/2 sum k phi^2` over the rotation vector `phi`.
    pub fn passive_torques(&self, s: &JointState) -> [DVec3; JOINTS] {
        self.passive_torques_on(Isa::Best, s)
    }

    /// [`Plant::passive_torques`] on the instruction set `isa`.
    fn passive_torques_on(&self, isa: Isa, s: &JointState) -> [DVec3; JOINTS] {
        crate::passive::passive_torques(
            isa,
            &self.joints,
            crate::passive::Scales {
                stiffness: self.params.stiffness_scale,
                damping: self.params.damping_scale,
                limit_stiffness: self.params.limit_stiffness,
            },
            s,
        )
    }

    /// Elastic energy of the bushings and limits, J.
    pub fn elastic_energy(&self, s: &JointState) -> f64 {
        (0..JOINTS)
            .map(|i| {
                let j = &self.joints[i];
                let phi = rotation_vector(s.rotation[i]);
                let beyond = phi - phi.clamp(j.lo, j.hi);
                0.5 * (j.stiffness * self.params.stiffness_scale).dot(phi * phi)
                    + 0.5 * self.params.limit_stiffness * beyond.length_squared()
            })
            .sum()
    }

    /// Total mechanical energy (kinetic, elastic and, with gravity on, gravitational), J.
    pub fn energy(&self) -> f64 {
        let k = self.body.kinematics(&self.state);
        let g = if self.params.gravity {
            self.body.gravity_energy(&k)
        } else {
            0.0
        };
        self.body.kinetic_energy(&k) + self.elastic_energy(&self.state) + g
    }

    /// World position and velocity (torso frame) of an anchor.
    fn point(&self, k: &Kinematics, a: Anchor) -> (DVec3, DVec3) {
        match a {
            Anchor::Torso(p) => (p, DVec3::ZERO),
            Anchor::Body(i, p) => {
                let v = k.velocity[i];
                (
                    k.world_origin[i] + k.world_rotation[i] * p,
                    k.world_rotation[i] * (v.v + v.w.cross(p)),
                )
            }
        }
    }

    /// Length and lengthening speed of muscle `m`.
    pub fn muscle_length(&self, k: &Kinematics, m: usize) -> (f64, f64) {
        let path = &self.muscles[m].path;
        let (mut len, mut speed) = (0.0, 0.0);
        let (mut p0, mut v0) = self.point(k, path[0]);
        for &a in &path[1..] {
            let (p1, v1) = self.point(k, a);
            let d = p1 - p0;
            let l = d.length();
            len += l;
            speed += d.dot(v1 - v0) / l.max(1e-9);
            (p0, v0) = (p1, v1);
        }
        (len, speed)
    }

    /// Every muscle's length, speed and force at the current state and activations.
    pub fn muscle_states(&self, k: &Kinematics) -> Vec<MuscleState> {
        (0..self.muscles.len())
            .map(|m| {
                let (length, speed) = self.muscle_length(k, m);
                let fibre: Fibre = self.muscles[m].params.fibre(length, speed);
                MuscleState {
                    length,
                    speed,
                    force: self.muscles[m].params.force(self.activation[m], &fibre),
                }
            })
            .collect()
    }

    /// The muscles' pull on each body at kinematics `k` with the current activations: spatial
    /// forces in the body's frame about its origin (see [`crate::paths`]). Also writes every
    /// muscle's length and lengthening speed into [`Plant::lengths`] and [`Plant::speeds`].
    pub fn muscle_forces(&mut self, k: &Kinematics) -> [Force; JOINTS] {
        self.paths.forces(
            Isa::Best,
            k,
            &self.activation,
            &mut self.lengths,
            &mut self.speeds,
            self.params.muscles,
        )
    }

    /// Joint accelerations at state `s` with the current activations (no change to the
    /// state; the muscle lengths and speeds are those at `s` afterwards).
    fn accelerations(&mut self, s: &JointState) -> [DVec3; JOINTS] {
        let k = self.body.kinematics(s);
        let mut f_ext = self.muscle_forces(&k);
        if let Some((push, until)) = self.head_push
            && self.time < until
        {
            let head = JOINTS - 1;
            let fb = k.world_rotation[head].transpose() * push;
            let c = self.body.bodies[head].com;
            f_ext[head] = f_ext[head]
                + Force {
                    n: c.cross(fb),
                    f: fb,
                };
        }
        let tau = self.passive_torques(s);
        self.body
            .forward_dynamics(s, &k, &tau, &f_ext, self.params.gravity)
    }

    /// One physics step under muscle excitations `u` (one per muscle, in `[0, 1]`).
    ///
    /// Activations follow their dynamics first; then a kick-drift-kick (velocity Verlet) step:
    /// half a velocity step with the accelerations at the step's start, the rotations by the
    /// exponential map of the half-step velocities, and the other half with the accelerations
    /// at the new posture (velocity-dependent forces taken at the end velocities predicted from
    /// the start accelerations, which keeps the step second order). One
    /// articulated-body pass per step: the end accelerations are kept for the next step's
    /// start (the state changes only through a step or [`Plant::set_state`], which clears
    /// them); the activations of the new step enter at its end.
    pub fn step(&mut self, u: &[f64]) {
        let dt = self.params.dt;
        if self.params.muscles {
            self.params.activation.step_all(&mut self.activation, u, dt);
        }
        let start = match self.cached.take() {
            Some(a) => a,
            None => self.accelerations(&self.state.clone()),
        };
        let mut s = self.state.clone();
        for i in 0..JOINTS {
            s.velocity[i] += start[i] * (0.5 * dt);
            let dq = quat_from_rotation_vector(s.velocity[i] * dt);
            s.rotation[i] = renormalized(s.rotation[i] * dq);
        }
        self.time += dt;
        // Velocity-dependent forces (gyroscopic, damping, muscle force-velocity) are taken at
        // the predicted end velocity, which keeps the step second order.
        let half = s.velocity;
        for i in 0..JOINTS {
            s.velocity[i] += start[i] * (0.5 * dt);
        }
        let end = self.accelerations(&s);
        for i in 0..JOINTS {
            s.velocity[i] = half[i] + end[i] * (0.5 * dt);
        }
        if let Some((_, until)) = self.head_push
            && self.time >= until
        {
            self.head_push = None;
        }
        self.state = s;
        self.cached = Some(end);
    }

    /// The skull's orientation relative to the torso as (yaw, pitch, roll), rad: intrinsic
    /// rotations about y (vertical; positive turns the face to the left), z (to the right;
    /// positive lifts the face, extension) and x (anterior; positive tilts the head to the
    /// right).
    pub fn head_orientation(&self) -> [f64; 3] {
        let (y, z, x) = self.head_rotation().to_euler(EulerRot::YZX);
        [y, z, x]
    }

    /// The skull's rotation relative to the torso.
    pub fn head_rotation(&self) -> DQuat {
        let k = self.body.kinematics(&self.state);
        DQuat::from_mat3(&k.world_rotation[JOINTS - 1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A posture and motion away from rest, the same every run.
    fn moving_state(seed: u32) -> JointState {
        let mut s = JointState::default();
        for i in 0..JOINTS {
            let x = (seed as f64 + 1.0) * (i as f64 + 1.0);
            s.rotation[i] = DQuat::from_scaled_axis(
                DVec3::new(x.sin(), (1.3 * x).cos(), (0.7 * x).sin()) * 0.1,
            );
            s.velocity[i] = DVec3::new((2.1 * x).cos(), (0.4 * x).sin(), (1.7 * x).cos()) * 2.0;
        }
        s
    }

    #[test]
    fn shared_arctangent_gives_the_rotation_vector_and_its_jacobian() {
        for seed in 0..50 {
            let q = moving_state(seed).rotation[seed as usize % JOINTS];
            let q = DQuat::from_scaled_axis(rotation_vector(q) * (seed as f64 * 0.07));
            let (phi, jr) = rotation_vector_and_jacobian(q);
            assert!((phi - rotation_vector(q)).length() < 1e-14);
            let reference = right_jacobian_inverse(rotation_vector(q));
            assert!(
                (jr - reference)
                    .to_cols_array()
                    .iter()
                    .all(|d| d.abs() < 1e-9),
                "seed {seed}"
            );
        }
    }

    #[test]
    fn matrix_free_jacobian_product_and_series_exponential_match_the_plain_forms() {
        for seed in 0..50 {
            let x = seed as f64;
            let phi = DVec3::new(x.sin(), (1.7 * x).cos(), (0.3 * x).sin()) * (0.02 * x);
            let g = DVec3::new((2.3 * x).cos(), 1.0 - 0.1 * x, (0.9 * x).sin());
            let q = DQuat::from_scaled_axis(phi);
            let (p, c) = rotation_vector_and_coefficient(q);
            let plain = rotation_vector_and_jacobian(q).1.transpose() * g;
            let fast = jacobian_inverse_transpose_times(p, c, g);
            assert!((plain - fast).length() < 1e-12 * g.length(), "seed {seed}");
            // Turns from a physics step's size up to where the series hands over.
            let v = phi * (10f64).powf(-(seed % 5) as f64) * 0.1;
            let (fast, plain) = (quat_from_rotation_vector(v), DQuat::from_scaled_axis(v));
            assert!(
                (fast - plain).length() < 4e-16,
                "seed {seed}: {fast} against {plain}"
            );
        }
    }

    /// A long chain of small turns, renormalised by the Newton step after each product, stays
    /// a unit quaternion to rounding.
    #[test]
    fn newton_renormalisation_keeps_unit_length() {
        let mut q = DQuat::IDENTITY;
        for k in 0..100_000 {
            let x = k as f64;
            let v = DVec3::new(x.sin(), (0.3 * x).cos(), (1.7 * x).sin()) * 2e-3;
            q = renormalized(q * quat_from_rotation_vector(v));
        }
        assert!((q.length() - 1.0).abs() < 1e-15, "|q| = {}", q.length());
    }

    /// [`Plant::passive_torques`] joint by joint with the C library's `atan2`: the reference
    /// that the vector form is held to.
    fn passive_torques_scalar(plant: &Plant, s: &JointState) -> [DVec3; JOINTS] {
        std::array::from_fn(|i| {
            let j = &plant.joints[i];
            let (phi, c) = rotation_vector_and_coefficient(s.rotation[i]);
            let mut grad = j.stiffness * plant.params.stiffness_scale * phi;
            let beyond = phi - phi.clamp(j.lo, j.hi);
            grad += beyond * plant.params.limit_stiffness;
            -jacobian_inverse_transpose_times(phi, c, grad)
                - j.damping * plant.params.damping_scale * s.velocity[i]
        })
    }

    /// The joints' passive torques on vector lanes against the scalar form, over postures from
    /// rest to beyond the limits (both arctangent ranges and the small-angle series), with
    /// quaternions of either sign.
    #[test]
    fn vector_passive_torques_match_the_scalar_form() {
        let plant = Plant::default_model();
        for seed in 0..200 {
            let mut s = moving_state(seed);
            let scale = [0.0, 1e-6, 1e-3, 0.3, 1.0, 3.0, 10.0, 25.0][seed as usize % 8];
            for i in 0..JOINTS {
                let v = rotation_vector(s.rotation[i]) * scale;
                let q = DQuat::from_scaled_axis(v);
                s.rotation[i] = if (seed + i as u32).is_multiple_of(3) {
                    -q
                } else {
                    q
                };
            }
            let (fast, reference) = (
                plant.passive_torques(&s),
                passive_torques_scalar(&plant, &s),
            );
            for i in 0..JOINTS {
                let tolerance = 1e-12 * reference[i].length().max(1.0);
                assert!(
                    (fast[i] - reference[i]).length() < tolerance,
                    "seed {seed}, joint {i}: {} against {}",
                    fast[i],
                    reference[i]
                );
            }
        }
    }

    /// The vector passes give the same figures on every instruction set they may run on
    /// (AVX-512 where this machine has it, AVX2, scalar code), to rounding: the lanes are
    /// split differently and fused multiply-adds round once.
    #[test]
    fn vector_passes_agree_across_instruction_sets() {
        let mut plant = Plant::default_model();
        let n = plant.muscles.len();
        plant.activation = (0..n).map(|m| (m as f64 * 0.61).fract()).collect();
        for seed in 0..5 {
            let s = moving_state(seed);
            let k = plant.body.kinematics(&s);
            let mut results = Vec::new();
            for isa in [Isa::Best, Isa::Avx2, Isa::Scalar] {
                let (mut lengths, mut speeds) = (vec![0.0; n], vec![0.0; n]);
                let activation = plant.activation.clone();
                let f = plant
                    .paths
                    .forces(isa, &k, &activation, &mut lengths, &mut speeds, true);
                results.push((f, lengths, speeds, plant.passive_torques_on(isa, &s)));
            }
            let (f0, l0, v0, t0) = &results[0];
            for (f, l, v, t) in &results[1..] {
                for m in 0..n {
                    assert!((l[m] - l0[m]).abs() < 1e-13, "seed {seed}: length {m}");
                    assert!((v[m] - v0[m]).abs() < 1e-12, "seed {seed}: speed {m}");
                }
                for i in 0..JOINTS {
                    let close =
                        |a: DVec3, b: DVec3| (a - b).length() <= 1e-10 * b.length().max(1.0);
                    assert!(
                        close(f[i].f, f0[i].f) && close(f[i].n, f0[i].n),
                        "seed {seed}: body {i}"
                    );
                    assert!(
                        close(t[i], t0[i]),
                        "seed {seed}: joint {i}: {} against {}",
                        t[i],
                        t0[i]
                    );
                }
            }
        }
    }

    /// The flattened force pass against the plain per-muscle path walk: the same lengths and
    /// speeds, and the power its body forces deliver equals minus the sum of tension times
    /// lengthening speed, which pins the generalised forces for every velocity.
    #[test]
    fn muscle_pass_matches_the_path_walk_and_balances_power() {
        let mut plant = Plant::default_model();
        plant.activation = (0..plant.muscles.len())
            .map(|m| (m as f64 * 0.37).fract())
            .collect();
        for seed in 0..5 {
            let s = moving_state(seed);
            let k = plant.body.kinematics(&s);
            let f = plant.muscle_forces(&k);
            let reference = plant.muscle_states(&k);
            let mut power_of_tension = 0.0;
            for (m, r) in reference.iter().enumerate() {
                assert!((plant.lengths[m] - r.length).abs() < 1e-12, "length {m}");
                assert!((plant.speeds[m] - r.speed).abs() < 1e-12, "speed {m}");
                power_of_tension -= r.force * r.speed;
            }
            let power: f64 = (0..JOINTS).map(|i| k.velocity[i].dot(f[i])).sum();
            assert!(
                (power - power_of_tension).abs() < 1e-9 * power_of_tension.abs().max(1.0),
                "seed {seed}: {power} W against {power_of_tension} W"
            );
        }
    }
}
