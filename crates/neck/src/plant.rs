//! The neck as a physical system: the multibody, the passive joints (the osim's bushings plus
//! soft limits) and the muscles, stepped at a fixed rate (4 kHz by default).

use glam::{DMat3, DQuat, DVec3, EulerRot};

use crate::data::{BASE, NeckData};
use crate::multibody::{JOINTS, JointState, Kinematics, Multibody};
use crate::muscle::{ActivationDynamics, Fibre, MuscleParams};
use crate::spatial::{Force, skew};

/// Physical settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantParams {
    /// Physics step, s. Default 0.00025 (4 kHz).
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
    /// Joint positions and velocities.
    pub state: JointState,
    /// Muscle activations in `[0, 1]`.
    pub activation: Vec<f64>,
    /// Simulated time, s.
    pub time: f64,
    /// An external force on the skull at its centre of mass (torso frame, N) and the time it
    /// stops acting.
    pub head_push: Option<(DVec3, f64)>,
    /// The accelerations at the end of the last step, with the state they belong to.
    cached: Option<(JointState, [DVec3; JOINTS])>,
    /// All path points, muscle after muscle: (body index, or `JOINTS` for the torso; the point
    /// in that body's frame).
    points: Vec<(usize, DVec3)>,
    /// Each muscle's (first point, number of points) in `points`.
    spans: Vec<(usize, usize)>,
    /// The muscles' parameters, contiguous.
    params_flat: Vec<MuscleParams>,
    /// Muscle lengths (m) at the last force evaluation: the current posture after a step.
    pub lengths: Vec<f64>,
    /// Muscle lengthening speeds (m/s) at the last force evaluation (at the step's predicted
    /// end velocity).
    pub speeds: Vec<f64>,
}

/// Most points on one muscle path.
pub const MAX_PATH: usize = 16;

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
        let mut points = Vec::new();
        let mut spans = Vec::new();
        for m in &muscles {
            let m: &Muscle = m;
            assert!(
                m.path.len() <= MAX_PATH,
                "muscle {} has over {MAX_PATH} path points",
                m.name
            );
            spans.push((points.len(), m.path.len()));
            points.extend(m.path.iter().map(|a| match *a {
                Anchor::Torso(p) => (JOINTS, p),
                Anchor::Body(i, p) => (i, p),
            }));
        }
        let params_flat: Vec<MuscleParams> = muscles.iter().map(|m| m.params).collect();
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
            points,
            spans,
            params_flat,
            lengths: vec![0.0; n],
            speeds: vec![0.0; n],
        };
        let (mut l, mut v) = (vec![0.0; n], vec![0.0; n]);
        let state = plant.state.clone();
        plant.accelerations(&state, &mut l, &mut v);
        (plant.lengths, plant.speeds) = (l, v);
        plant
    }

    /// Replaces the joint state (positions and velocities) and brings the muscle lengths and
    /// speeds up to date.
    pub fn set_state(&mut self, s: JointState) {
        let n = self.muscles.len();
        let (mut l, mut v) = (vec![0.0; n], vec![0.0; n]);
        self.accelerations(&s, &mut l, &mut v);
        (self.lengths, self.speeds) = (l, v);
        self.state = s;
    }

    /// The shipped model with default settings.
    pub fn default_model() -> Self {
        Self::new(&NeckData::default_model(), PlantParams::default())
    }

    /// Joint torques of the bushings and soft limits (N m, child frames), the stiffness part
    /// the exact gradient of `1/2 sum k phi^2` over the rotation vector `phi`.
    pub fn passive_torques(&self, s: &JointState) -> [DVec3; JOINTS] {
        std::array::from_fn(|i| {
            let j = &self.joints[i];
            let phi = rotation_vector(s.rotation[i]);
            let mut grad = j.stiffness * self.params.stiffness_scale * phi;
            let beyond = phi - phi.clamp(j.lo, j.hi);
            grad += beyond * self.params.limit_stiffness;
            -(right_jacobian_inverse(phi).transpose() * grad)
                - j.damping * self.params.damping_scale * s.velocity[i]
        })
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

    /// Joint accelerations at state `s` with the current activations (no state change). Also
    /// writes every muscle's length and lengthening speed there into `lengths` and `speeds`.
    ///
    /// The muscle pass works in the torso frame: each path point's position and velocity once,
    /// the path's length and speed, the tension, and the pull at each point summed per body as a
    /// force and a moment about the torso origin, turned into body-frame spatial forces once
    /// per body.
    fn accelerations(
        &self,
        s: &JointState,
        lengths: &mut [f64],
        speeds: &mut [f64],
    ) -> [DVec3; JOINTS] {
        let k = self.body.kinematics(s);
        let mut force = [DVec3::ZERO; JOINTS];
        let mut moment = [DVec3::ZERO; JOINTS];
        let mut pos = [DVec3::ZERO; MAX_PATH];
        let mut vel = [DVec3::ZERO; MAX_PATH];
        let mut unit = [DVec3::ZERO; MAX_PATH];
        for (m, &(start, count)) in self.spans.iter().enumerate() {
            let points = &self.points[start..start + count];
            for (j, &(body, p)) in points.iter().enumerate() {
                (pos[j], vel[j]) = if body == JOINTS {
                    (p, DVec3::ZERO)
                } else {
                    let r = k.world_rotation[body] * p;
                    (
                        k.world_origin[body] + r,
                        k.world_linear[body] + k.world_angular[body].cross(r),
                    )
                };
            }
            let (mut len, mut speed) = (0.0, 0.0);
            for j in 0..count - 1 {
                let d = pos[j + 1] - pos[j];
                let l = d.length().max(1e-9);
                unit[j] = d * (1.0 / l);
                len += l;
                speed += unit[j].dot(vel[j + 1] - vel[j]);
            }
            lengths[m] = len;
            speeds[m] = speed;
            if !self.params.muscles {
                continue;
            }
            let params = &self.params_flat[m];
            let t = params.force(self.activation[m], &params.fibre(len, speed));
            if t <= 0.0 {
                continue;
            }
            for (j, &(body, _)) in points.iter().enumerate() {
                if body == JOINTS {
                    continue;
                }
                let mut f = DVec3::ZERO;
                if j + 1 < count {
                    f += unit[j];
                }
                if j > 0 {
                    f -= unit[j - 1];
                }
                let f = f * t;
                force[body] += f;
                moment[body] += pos[j].cross(f);
            }
        }
        let mut f_ext: [Force; JOINTS] = std::array::from_fn(|i| {
            let rt = k.world_rotation[i].transpose();
            Force {
                n: rt * (moment[i] - k.world_origin[i].cross(force[i])),
                f: rt * force[i],
            }
        });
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
    /// start while nothing else has changed the state.
    pub fn step(&mut self, u: &[f64]) {
        let dt = self.params.dt;
        if self.params.muscles {
            for (a, &u) in self.activation.iter_mut().zip(u) {
                *a = self.params.activation.step(*a, u, dt);
            }
        }
        let (mut lengths, mut speeds) = (
            std::mem::take(&mut self.lengths),
            std::mem::take(&mut self.speeds),
        );
        let start = match &self.cached {
            Some((s, a)) if *s == self.state => *a,
            _ => self.accelerations(&self.state, &mut lengths, &mut speeds),
        };
        let mut s = self.state.clone();
        for i in 0..JOINTS {
            s.velocity[i] += start[i] * (0.5 * dt);
            let dq = DQuat::from_scaled_axis(s.velocity[i] * dt);
            s.rotation[i] = (s.rotation[i] * dq).normalize();
        }
        self.time += dt;
        // Velocity-dependent forces (gyroscopic, damping, muscle force-velocity) are taken at
        // the predicted end velocity, which keeps the step second order.
        let half = s.velocity;
        for i in 0..JOINTS {
            s.velocity[i] += start[i] * (0.5 * dt);
        }
        let end = self.accelerations(&s, &mut lengths, &mut speeds);
        (self.lengths, self.speeds) = (lengths, speeds);
        for i in 0..JOINTS {
            s.velocity[i] = half[i] + end[i] * (0.5 * dt);
        }
        if let Some((_, until)) = self.head_push
            && self.time >= until
        {
            self.head_push = None;
        }
        self.state = s;
        self.cached = Some((self.state.clone(), end));
    }

    /// The skull's orientation relative to the torso as (yaw, pitch, roll), rad: intrinsic
    /// rotations about y (vertical; positive turns the face to the left), z (to the right;
    /// positive lifts the face, extension) and x (anterior; positive tilts the head to the
    /// right).
    pub fn head_orientation(&self) -> [f64; 3] {
        let k = self.body.kinematics(&self.state);
        let q = DQuat::from_mat3(&k.world_rotation[JOINTS - 1]);
        let (y, z, x) = q.to_euler(EulerRot::YZX);
        [y, z, x]
    }
}
