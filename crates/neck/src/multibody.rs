//! Reduced-coordinate dynamics of the cervical chain: T1 (fixed) - C7 - ... - C1 - skull, eight
//! ball joints of three rotational degrees of freedom.
//!
//! Each body's frame sits at the centre of the joint that carries it, with axes parallel to the
//! osim body frame. A joint's state is the child's orientation relative to its parent (a unit
//! quaternion) and the relative angular velocity in the child's frame, so the joint's motion
//! subspace is the constant `S = [I; 0]`. The forward dynamics are Featherstone's
//! articulated-body algorithm ([`Multibody::forward_dynamics`]); the composite-rigid-body mass
//! matrix and the recursive Newton-Euler bias ([`Multibody::mass_matrix`],
//! [`Multibody::inverse_dynamics`]) are a second method to check it against.

use glam::{DMat3, DQuat, DVec3};

use crate::data::{BASE, NeckData};
use crate::spatial::{
    BlockInertia, Force, Mat6, Motion, Xform, adjugate_symmetric, sub_symmetric_product,
};

/// Number of bodies and joints.
pub const JOINTS: usize = 8;
/// Degrees of freedom.
pub const DOF: usize = 3 * JOINTS;

/// One moving body in its joint-centred frame.
#[derive(Debug, Clone)]
pub struct Body {
    /// Name in the osim.
    pub name: String,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass from the joint centre, m.
    pub com: DVec3,
    /// Rotational inertia about the centre of mass, kg m^2.
    pub inertia_com: DMat3,
    /// Spatial inertia about the frame's origin.
    pub inertia: Mat6,
    /// The same inertia by blocks, for the articulated-body algorithm.
    pub inertia_blocks: BlockInertia,
    /// The joint centre in the parent's frame (the parent's joint-centred frame, or the torso's
    /// spine frame for the first joint), m.
    pub joint_in_parent: DVec3,
    /// The osim's `location_in_child`: subtract it from a point in the osim body frame to get
    /// it in this frame.
    pub origin_in_osim: DVec3,
}

/// The multibody: a chain, body `i`'s parent is `i - 1` (the fixed torso for body 0).
#[derive(Debug, Clone)]
pub struct Multibody {
    /// The bodies from C7 up to the skull.
    pub bodies: Vec<Body>,
    /// Gravity in the torso frame, m/s^2.
    pub gravity: DVec3,
}

/// Joint positions and velocities.
#[derive(Debug, Clone, PartialEq)]
pub struct JointState {
    /// Orientation of each child relative to its parent (child coordinates to parent).
    pub rotation: [DQuat; JOINTS],
    /// Relative angular velocity of each child, in the child's frame, rad/s.
    pub velocity: [DVec3; JOINTS],
}

impl Default for JointState {
    fn default() -> Self {
        Self {
            rotation: [DQuat::IDENTITY; JOINTS],
            velocity: [DVec3::ZERO; JOINTS],
        }
    }
}

/// Where each body is and how it moves.
#[derive(Debug, Clone)]
pub struct Kinematics {
    /// Parent-to-child transforms.
    pub xup: [Xform; JOINTS],
    /// Orientation of each body in the torso frame (body coordinates to torso).
    pub world_rotation: [DMat3; JOINTS],
    /// Position of each body's origin in the torso frame, m.
    pub world_origin: [DVec3; JOINTS],
    /// Spatial velocity of each body, in its own frame.
    pub velocity: [Motion; JOINTS],
    /// Angular velocity of each body in the torso frame, rad/s.
    pub world_angular: [DVec3; JOINTS],
    /// Velocity of each body's origin in the torso frame, m/s.
    pub world_linear: [DVec3; JOINTS],
}

impl Multibody {
    /// The chain of a neck model.
    pub fn new(data: &NeckData) -> Self {
        let mut bodies: Vec<Body> = Vec::with_capacity(JOINTS);
        for (i, (b, j)) in data.bodies.iter().zip(&data.joints).enumerate() {
            let origin_in_osim = DVec3::from_array(j.location_in_child);
            let joint_in_parent = if i == 0 {
                debug_assert_eq!(j.parent, BASE);
                DVec3::from_array(j.location_in_parent)
            } else {
                DVec3::from_array(j.location_in_parent) - bodies[i - 1].origin_in_osim
            };
            let com = DVec3::from_array(b.mass_center) - origin_in_osim;
            let [xx, yy, zz, xy, xz, yz] = b.inertia;
            let inertia_com = DMat3::from_cols_array(&[xx, xy, xz, xy, yy, yz, xz, yz, zz]);
            let inertia = Mat6::rigid_body(b.mass, com, inertia_com);
            bodies.push(Body {
                name: b.name.clone(),
                mass: b.mass,
                com,
                inertia_com,
                inertia,
                inertia_blocks: BlockInertia::from_mat6(&inertia),
                joint_in_parent,
                origin_in_osim,
            });
        }
        Self {
            bodies,
            gravity: DVec3::from_array(data.gravity),
        }
    }

    /// Transforms, world poses and velocities.
    pub fn kinematics(&self, s: &JointState) -> Kinematics {
        let mut k = Kinematics {
            xup: [Xform {
                e: DMat3::IDENTITY,
                r: DVec3::ZERO,
            }; JOINTS],
            world_rotation: [DMat3::IDENTITY; JOINTS],
            world_origin: [DVec3::ZERO; JOINTS],
            velocity: [Motion::default(); JOINTS],
            world_angular: [DVec3::ZERO; JOINTS],
            world_linear: [DVec3::ZERO; JOINTS],
        };
        for i in 0..JOINTS {
            let r = DMat3::from_quat(s.rotation[i]);
            k.xup[i] = Xform {
                e: r.transpose(),
                r: self.bodies[i].joint_in_parent,
            };
            let (pr, po, pv) = if i == 0 {
                (DMat3::IDENTITY, DVec3::ZERO, Motion::default())
            } else {
                (
                    k.world_rotation[i - 1],
                    k.world_origin[i - 1],
                    k.velocity[i - 1],
                )
            };
            k.world_rotation[i] = pr * r;
            k.world_origin[i] = po + pr * self.bodies[i].joint_in_parent;
            k.velocity[i] = k.xup[i].motion(pv)
                + Motion {
                    w: s.velocity[i],
                    v: DVec3::ZERO,
                };
            k.world_angular[i] = k.world_rotation[i] * k.velocity[i].w;
            k.world_linear[i] = k.world_rotation[i] * k.velocity[i].v;
        }
        k
    }

    /// Joint accelerations (rad/s^2, child frames) under joint torques `tau` (N m, child
    /// frames, acting on the child and reacting on the parent) and external forces `f_ext` on
    /// each body (in the body's frame, about its origin), with gravity if `gravity`.
    /// Featherstone's articulated-body algorithm.
    ///
    /// With a ball joint about the frame's origin, `S = [I; 0]`, so `U = I^A S` is the first
    /// block column `[A; B^T]` of the articulated inertia and `D = A`. What the joint passes on
    /// to its parent, `I^A - U D^-1 U^T`, is then zero except its linear block
    /// `C - B^T A^-1 B`: the algorithm carries inertias as 3x3 blocks and never a dense 6x6.
    pub fn forward_dynamics(
        &self,
        s: &JointState,
        k: &Kinematics,
        tau: &[DVec3; JOINTS],
        f_ext: &[Force; JOINTS],
        gravity: bool,
    ) -> [DVec3; JOINTS] {
        let mut c = [Motion::default(); JOINTS];
        let mut pa = [Force::default(); JOINTS];
        for i in 0..JOINTS {
            let (v, qd) = (k.velocity[i], s.velocity[i]);
            // v x [qd; 0]
            c[i] = Motion {
                w: v.w.cross(qd),
                v: v.v.cross(qd),
            };
            let body = &self.bodies[i];
            // The rigid body's momentum I v = [A w + m c x v; m (v - c x w)], then v x* I v.
            let h_n = body.inertia_blocks.a * v.w + body.com.cross(v.v) * body.mass;
            let h_f = (v.v - body.com.cross(v.w)) * body.mass;
            pa[i] = Force {
                n: v.w.cross(h_n) + v.v.cross(h_f) - f_ext[i].n,
                f: v.w.cross(h_f) - f_ext[i].f,
            };
        }
        // The chain has one child per body, so what a child passes on is carried in two
        // variables rather than added into arrays of inertias; the forward pass keeps only the
        // angular blocks A and B and A^-1.
        let mut passed = BlockInertia {
            a: DMat3::ZERO,
            b: DMat3::ZERO,
            c: DMat3::ZERO,
        };
        let mut passed_bias = Force::default();
        let mut angular = [(DMat3::ZERO, DMat3::ZERO); JOINTS];
        let mut d_inv = [DMat3::IDENTITY; JOINTS];
        let mut u = [DVec3::ZERO; JOINTS];
        for i in (0..JOINTS).rev() {
            let ia = self.bodies[i].inertia_blocks.add(&passed);
            let p = pa[i] + passed_bias;
            // A^-1 = adj(A) / det(A): the products with adj(A) go ahead while the division runs.
            let (adj, det) = adjugate_symmetric(&ia.a);
            let inv_det = 1.0 / det;
            d_inv[i] = adj * inv_det;
            angular[i] = (ia.a, ia.b);
            u[i] = tau[i] - p.n;
            if i > 0 {
                // adj(A) B = det A^-1 B: its transpose over det is B^T A^-1, the bottom half
                // of U D^-1.
                let adj_b = adj * ia.b;
                let c_a = sub_symmetric_product(&ia.c, inv_det, &adj_b, &ia.b);
                // p^a = p^A + I^a c + U D^-1 u, with U D^-1 u = [u; B^T A^-1 u]; its moment
                // p^A_n + u is the joint torque itself.
                let (k0, k1, k2) = (adj_b.x_axis, adj_b.y_axis, adj_b.z_axis);
                let bt_d_inv_u = DVec3::new(k0.dot(u[i]), k1.dot(u[i]), k2.dot(u[i])) * inv_det;
                let p_a = Force {
                    n: tau[i],
                    f: p.f + c_a * c[i].v + bt_d_inv_u,
                };
                passed = BlockInertia::linear_to_parent(c_a, &k.xup[i]);
                passed_bias = k.xup[i].force_to_parent(p_a);
            }
        }
        let base_accel = Motion {
            w: DVec3::ZERO,
            v: if gravity { -self.gravity } else { DVec3::ZERO },
        };
        let mut a = base_accel;
        let mut qdd = [DVec3::ZERO; JOINTS];
        for i in 0..JOINTS {
            let a_p = k.xup[i].motion(a) + c[i];
            // U^T a' = the first block row of I^A applied to a'.
            let (ia_a, ia_b) = angular[i];
            qdd[i] = d_inv[i] * (u[i] - ia_a * a_p.w - ia_b * a_p.v);
            a = a_p
                + Motion {
                    w: qdd[i],
                    v: DVec3::ZERO,
                };
        }
        qdd
    }

    /// Joint torques that give accelerations `qdd` (recursive Newton-Euler), with external
    /// forces and optionally gravity; with `qdd = 0` this is the bias `C(q, q') `.
    pub fn inverse_dynamics(
        &self,
        s: &JointState,
        k: &Kinematics,
        qdd: &[DVec3; JOINTS],
        f_ext: &[Force; JOINTS],
        gravity: bool,
    ) -> [DVec3; JOINTS] {
        let mut a = [Motion::default(); JOINTS];
        let mut f = [Force::default(); JOINTS];
        let base_accel = Motion {
            w: DVec3::ZERO,
            v: if gravity { -self.gravity } else { DVec3::ZERO },
        };
        for i in 0..JOINTS {
            let parent = if i == 0 { base_accel } else { a[i - 1] };
            let vj = Motion {
                w: s.velocity[i],
                v: DVec3::ZERO,
            };
            a[i] = k.xup[i].motion(parent)
                + Motion {
                    w: qdd[i],
                    v: DVec3::ZERO,
                }
                + k.velocity[i].cross_motion(vj);
            let inertia = &self.bodies[i].inertia;
            let v = k.velocity[i];
            f[i] = inertia.mul_motion(a[i]) + v.cross_force(inertia.mul_motion(v)) - f_ext[i];
        }
        let mut tau = [DVec3::ZERO; JOINTS];
        for i in (0..JOINTS).rev() {
            tau[i] = f[i].n;
            if i > 0 {
                let fp = k.xup[i].force_to_parent(f[i]);
                f[i - 1] = f[i - 1] + fp;
            }
        }
        tau
    }

    /// The joint-space mass matrix (composite-rigid-body algorithm), `DOF x DOF` row-major.
    pub fn mass_matrix(&self, k: &Kinematics) -> Vec<f64> {
        let mut ic: Vec<Mat6> = self.bodies.iter().map(|b| b.inertia).collect();
        for i in (1..JOINTS).rev() {
            let p = ic[i].to_parent(&k.xup[i]);
            ic[i - 1] = ic[i - 1].add(&p);
        }
        let mut h = vec![0.0; DOF * DOF];
        for i in 0..JOINTS {
            // F = I^c S: three force columns.
            let mut f: [Force; 3] = std::array::from_fn(|col| {
                let mut unit = Motion::default();
                unit.w[col] = 1.0;
                ic[i].mul_motion(unit)
            });
            for (col, fc) in f.iter().enumerate() {
                for row in 0..3 {
                    h[(3 * i + row) * DOF + 3 * i + col] = fc.n[row];
                }
            }
            let mut j = i;
            while j > 0 {
                for fc in f.iter_mut() {
                    *fc = k.xup[j].force_to_parent(*fc);
                }
                j -= 1;
                for (col, fc) in f.iter().enumerate() {
                    for row in 0..3 {
                        h[(3 * j + row) * DOF + 3 * i + col] = fc.n[row];
                        h[(3 * i + col) * DOF + 3 * j + row] = fc.n[row];
                    }
                }
            }
        }
        h
    }

    /// Kinetic energy, J.
    pub fn kinetic_energy(&self, k: &Kinematics) -> f64 {
        (0..JOINTS)
            .map(|i| 0.5 * k.velocity[i].dot(self.bodies[i].inertia.mul_motion(k.velocity[i])))
            .sum()
    }

    /// Gravitational potential energy relative to the torso origin, J.
    pub fn gravity_energy(&self, k: &Kinematics) -> f64 {
        (0..JOINTS)
            .map(|i| {
                let com = k.world_origin[i] + k.world_rotation[i] * self.bodies[i].com;
                -self.bodies[i].mass * self.gravity.dot(com)
            })
            .sum()
    }
}

/// Solves `a x = b` for a symmetric positive definite `n x n` matrix (Cholesky).
pub fn solve_spd(a: &[f64], b: &[f64]) -> Option<Vec<f64>> {
    let n = b.len();
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            if i == j {
                let d = a[i * n + i] - s;
                if d <= 0.0 {
                    return None;
                }
                l[i * n + i] = d.sqrt();
            } else {
                l[i * n + j] = (a[i * n + j] - s) / l[j * n + j];
            }
        }
    }
    let mut y = vec![0.0; n];
    for i in 0..n {
        y[i] = (b[i] - (0..i).map(|k| l[i * n + k] * y[k]).sum::<f64>()) / l[i * n + i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        x[i] = (y[i] - (i + 1..n).map(|k| l[k * n + i] * x[k]).sum::<f64>()) / l[i * n + i];
    }
    Some(x)
}
