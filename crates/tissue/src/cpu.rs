//! The CPU twin of `shaders/tissue_step.wgsl`: the same two passes (prism terms, then the node
//! step) in the same order of operations, so that the two can be compared number for number.
//! The prism pass is in [`crate::prism`], eight prisms at a time. It runs on one thread or on
//! all (rayon), and is a complete simulator in its own right.

use crate::error::Result;
use crate::layout::{MODE_RELAX, MuscleRecord, NO_SKULL, StepUniforms};
use crate::model::FaceModel;
use crate::muscles::Activations;
pub use crate::prism::prism_terms;
use crate::prism::{Barrier, CornerTerms, LANES, add, dot, length, prism_terms_lanes, scale, sub};
use crate::sim::{Simulator, StepMode};

/// The relaxation's block step adds this fraction of the scalar stiffness bound to every
/// direction of the node's 3x3 stiffness, so no step is more than ten times the scalar one.
const BLOCK_FLOOR: f32 = 0.1;

type V3 = [f32; 3];

#[inline]
fn xyz(a: [f32; 4]) -> V3 {
    [a[0], a[1], a[2]]
}

/// A symmetric 3x3 matrix: the diagonal (xx, yy, zz) and the rest (xy, xz, yz).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sym3 {
    /// xx, yy, zz.
    pub diagonal: V3,
    /// xy, xz, yz.
    pub off: V3,
}

impl Sym3 {
    fn add_isotropic(&mut self, s: f32) {
        self.diagonal = add(self.diagonal, [s; 3]);
    }

    /// Adds `w a a^T`.
    fn add_outer(&mut self, a: V3, w: f32) {
        self.diagonal = add(
            self.diagonal,
            scale([a[0] * a[0], a[1] * a[1], a[2] * a[2]], w),
        );
        self.off = add(self.off, scale([a[0] * a[1], a[0] * a[2], a[1] * a[2]], w));
    }

    /// Solves `self x = b` by the adjugate (as the kernel's `sym3_solve`); `None` when the
    /// matrix is not positive definite enough to trust.
    pub fn solve(&self, b: V3) -> Option<V3> {
        let [a, e, i] = self.diagonal;
        let [bb, c, f] = self.off;
        let c00 = e * i - f * f;
        let c01 = c * f - bb * i;
        let c02 = bb * f - e * c;
        let c11 = a * i - c * c;
        let c12 = bb * c - a * f;
        let c22 = a * e - bb * bb;
        let det = a * c00 + bb * c01 + c * c02;
        let x = scale(
            [
                c00 * b[0] + c01 * b[1] + c02 * b[2],
                c01 * b[0] + c11 * b[1] + c12 * b[2],
                c02 * b[0] + c12 * b[1] + c22 * b[2],
            ],
            1.0 / det,
        );
        (det > 0.0 && x.iter().all(|v| v.abs() < 1e30)).then_some(x)
    }
}

/// The relaxation's move of one node (as the kernel's `relax_step`): the block-Jacobi step
/// `h^-1 f`; on the bone, the step that minimises the node's quadratic energy without going
/// into it; the scalar step `f / diag` where the block is not to be trusted.
fn relax_step(h: Sym3, diag: f32, f: V3, f_free: V3, on_bone: bool, bone_normal: V3) -> V3 {
    let mut h = h;
    h.add_isotropic(BLOCK_FLOOR * diag);
    let scalar = scale(f, 1.0 / diag);
    let Some(mut step) = h.solve(if on_bone { f_free } else { f }) else {
        return scalar;
    };
    let inward = dot(step, bone_normal);
    if on_bone && inward < 0.0 {
        let Some(across) = h.solve(bone_normal) else {
            return scalar;
        };
        let stiff = dot(across, bone_normal);
        if stiff <= 0.0 {
            return scalar;
        }
        step = sub(step, scale(across, inward / stiff));
    }
    step
}

/// The read-only inputs of one step.
pub struct StepInputs<'a> {
    /// Dispatch constants.
    pub uniforms: StepUniforms,
    /// Positions then velocities.
    pub state_in: &'a [[f32; 4]],
    /// Posed rest positions then bone normals.
    pub pose: &'a [[f32; 4]],
    /// The model's CSR arrays.
    pub model: &'a FaceModel,
    /// Posed, activated muscles.
    pub muscles: &'a [MuscleRecord],
    /// Per prism and corner, from [`prism_terms`]: force (xyz) and scalar stiffness bound (w);
    /// then the stiffness as an isotropic part (w) plus the outer product of a vector (xyz).
    pub element_terms: &'a [CornerTerms],
    /// The power of the tissue in the last relaxation step, from [`power_sum`]: where it is
    /// negative, every node of this relaxation step starts again from rest.
    pub last_power: f32,
}

/// What one step does to one node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeUpdate {
    /// The new position (w 0).
    pub position: [f32; 4],
    /// The new velocity; w holds the inverse mass of the step (0 in the relaxation).
    pub velocity: [f32; 4],
    /// The node's residual, mm: its scalar Jacobi correction |f| / diag, and in the relaxation
    /// the larger of that and its move times [`StepUniforms::move_weight`] (NaN if either is).
    pub residual: f32,
    /// The node's power `f . v` in the relaxation (its force on its velocity before the step),
    /// 0 in the dynamics and on the bone.
    pub power: f32,
}

/// Invocations of the kernel's `power_sum`: the sum runs in this many strided partial sums.
pub const POWER_LANES: usize = 64;

/// The tissue's power, the sum of the nodes' `f . v`, in the order of the kernel's
/// `power_sum`: [`POWER_LANES`] strided partial sums, then a pairwise tree over them, so that
/// the twin's sum and the kernel's are the same number.
pub fn power_sum(node_power: &[f32]) -> f32 {
    let mut partial = [0.0f32; POWER_LANES];
    for (t, p) in partial.iter_mut().enumerate() {
        *p = node_power
            .iter()
            .skip(t)
            .step_by(POWER_LANES)
            .fold(0.0, |a, &b| a + b);
    }
    let mut half = POWER_LANES / 2;
    while half > 0 {
        for t in 0..half {
            partial[t] += partial[t + half];
        }
        half /= 2;
    }
    partial[0]
}

/// The step of node `i`.
pub fn step_node(inp: &StepInputs<'_>, i: usize) -> NodeUpdate {
    let u = &inp.uniforms;
    let n = u.node_count as usize;
    let m = inp.model;
    let state_in = inp.state_in;
    let pose = inp.pose;
    let node = m.nodes[i];
    let next = m.nodes[i + 1];
    let x = xyz(state_in[i]);
    let mut v = xyz(state_in[n + i]);
    if node.inv_mass == 0.0 {
        return NodeUpdate {
            position: state_in[i],
            velocity: [0.0; 4],
            residual: 0.0,
            power: 0.0,
        };
    }
    let mut f = [0.0f32; 3];
    let mut diag = 0.0f32;
    let mut h = Sym3::default();
    // Only the relaxation needs the matrix.
    let relax = u.mode == MODE_RELAX;

    for sp in &m.springs[node.spring_start as usize..next.spring_start as usize] {
        let d = sub(xyz(state_in[sp.other as usize]), x);
        let len = length(d);
        if len > 1e-9 {
            let stretch = len - sp.rest;
            let mut mag = sp.alpha * stretch;
            let mut k = sp.alpha;
            if stretch > u.critical_strain * sp.rest {
                mag = sp.alpha * u.critical_strain * sp.rest
                    + sp.beta * (stretch - u.critical_strain * sp.rest);
                k = sp.beta;
            }
            f = add(f, scale(d, mag / len));
            let across = mag.abs() / len;
            diag += k.max(across);
            if relax {
                h.add_isotropic(across);
                h.add_outer(d, (k - across) / (len * len));
            }
        }
    }

    for r in &m.element_refs[node.element_start as usize..next.element_start as usize] {
        let [t, k] = inp.element_terms[r.element as usize * 6 + r.corner as usize];
        f = add(f, xyz(t));
        diag += t[3];
        if relax {
            h.add_isotropic(k[3]);
            h.add_outer(xyz(k), 1.0);
        }
    }

    f = add(f, scale(sub(xyz(pose[i]), x), node.restore_k));
    diag += node.restore_k;
    h.add_isotropic(node.restore_k);

    for r in &m.muscle_refs[node.muscle_start as usize..next.muscle_start as usize] {
        let mu = inp.muscles[r.muscle as usize];
        let force = mu.force[0] * r.weight;
        if force == 0.0 {
            continue;
        }
        if mu.point[3] == 0.0 {
            let d = sub(xyz(mu.point), x);
            let len = length(d);
            if len > 1e-6 {
                f = add(f, scale(d, force / len));
            }
        } else {
            let q = sub(x, xyz(mu.point));
            let qu = dot(q, xyz(mu.axis_major)) * mu.force[1];
            let qv = dot(q, xyz(mu.axis_minor));
            let inplane = (qu * qu + qv * qv).sqrt();
            let dir = scale(
                add(scale(xyz(mu.axis_major), qu), scale(xyz(mu.axis_minor), qv)),
                -1.0 / inplane.max(u.sphincter_soft),
            );
            f = add(
                f,
                scale(sub(dir, scale(xyz(mu.normal), mu.normal[3])), force),
            );
        }
    }

    let mut on_bone = false;
    let f_free = f;
    let mut bone_point = [0.0f32; 3];
    let mut bone_normal = [0.0f32; 3];
    if node.skull != NO_SKULL {
        bone_point = xyz(state_in[node.skull as usize]);
        bone_normal = xyz(pose[n + node.skull as usize]);
        on_bone = dot(sub(x, bone_point), bone_normal) <= u.contact_tolerance;
        if on_bone {
            let fn_ = dot(f, bone_normal);
            if fn_ < 0.0 {
                f = sub(f, scale(bone_normal, fn_));
            }
            let vn = dot(v, bone_normal);
            if vn < 0.0 {
                v = sub(v, scale(bone_normal, vn));
            }
        }
    }

    let inv_m = node.inv_mass.min(1.0 / (diag * u.mass_per_stiffness));
    let last_inv_m = state_in[n + i][3];
    if !relax && last_inv_m > 0.0 {
        v = scale(v, (inv_m / last_inv_m).min(1.0));
    }
    let mut kept_inv_m = inv_m;
    let mut power = 0.0;
    if relax {
        kept_inv_m = 0.0;
        power = dot(f, v);
        if inp.last_power < 0.0 {
            v = [0.0; 3];
        }
        let step = relax_step(h, diag, f, f_free, on_bone, bone_normal);
        v = add(scale(v, u.velocity_keep), step);
    } else {
        v = add(scale(v, u.velocity_keep), scale(f, u.dt * inv_m));
    }
    let speed = length(v);
    if speed > u.max_speed {
        v = scale(v, u.max_speed / speed);
    }
    // As the kernel: the larger of the force's correction and the weighted move, NaN winning.
    let correction = length(f) / diag;
    let moved = length(v) * u.move_weight;
    let residual = if correction.is_nan() || moved.is_nan() {
        f32::NAN
    } else {
        correction.max(moved)
    };
    let mut x_new = add(x, scale(v, u.dt));
    if node.skull != NO_SKULL {
        let depth = dot(sub(x_new, bone_point), bone_normal);
        if depth < 0.0 {
            x_new = sub(x_new, scale(bone_normal, depth));
        }
    }
    NodeUpdate {
        position: [x_new[0], x_new[1], x_new[2], 0.0],
        velocity: [v[0], v[1], v[2], kept_inv_m],
        residual,
        power,
    }
}

/// How many threads the CPU twin uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Threads {
    /// The calling thread only.
    One,
    /// Rayon's global pool.
    All,
}

/// The CPU simulator.
pub struct CpuSim<'m> {
    model: &'m FaceModel,
    state: Vec<[f32; 4]>,
    next: Vec<[f32; 4]>,
    pose: Vec<[f32; 4]>,
    muscles: Vec<MuscleRecord>,
    residuals: Vec<f32>,
    /// Each node's power in the last step (relaxation only).
    node_power: Vec<f32>,
    /// The tissue's power in the last relaxation step (see [`StepInputs::last_power`]).
    last_power: f32,
    element_terms: Vec<CornerTerms>,
    threads: Threads,
    jaw: crate::jaw::JawPose,
}

impl<'m> CpuSim<'m> {
    /// A simulator at rest with neutral activations.
    pub fn new(model: &'m FaceModel, threads: Threads) -> Self {
        let state = model.rest_state();
        let a = Activations::neutral();
        let (rest, normals) = model.pose(a.jaw());
        let mut pose = rest;
        pose.extend(normals);
        Self {
            model,
            next: state.clone(),
            state,
            pose,
            muscles: model.muscle_records(&a),
            residuals: vec![0.0; model.node_count()],
            node_power: vec![0.0; model.node_count()],
            last_power: 0.0,
            element_terms: vec![[[0.0; 4]; 2]; model.prisms.len() * 6],
            threads,
            jaw: a.jaw(),
        }
    }

    fn step_once(&mut self, uniforms: StepUniforms) -> f32 {
        let n = self.model.node_count();
        let (state, pose, prisms) = (&self.state, &self.pose, &self.model.prisms);
        let barrier = Barrier::of(&self.model.params);
        match self.threads {
            Threads::One => {
                let groups = self.element_terms.chunks_mut(6 * LANES);
                for (out, group) in groups.zip(prisms.chunks(LANES)) {
                    prism_terms_lanes(state, pose, group, out, barrier);
                }
            }
            Threads::All => {
                use rayon::prelude::*;
                self.element_terms
                    .par_chunks_mut(6 * LANES)
                    .zip(prisms.par_chunks(LANES))
                    .for_each(|(out, group)| prism_terms_lanes(state, pose, group, out, barrier));
            }
        }
        let inputs = StepInputs {
            uniforms,
            state_in: &self.state,
            pose: &self.pose,
            model: self.model,
            muscles: &self.muscles,
            element_terms: &self.element_terms,
            last_power: self.last_power,
        };
        let (pos_out, vel_out) = self.next.split_at_mut(n);
        // As the kernel: only the relaxation's power sum reads the nodes' power.
        let relax = uniforms.mode == MODE_RELAX;
        let store =
            |u: NodeUpdate, p: &mut [f32; 4], v: &mut [f32; 4], r: &mut f32, w: &mut f32| {
                *p = u.position;
                *v = u.velocity;
                *r = u.residual;
                if relax {
                    *w = u.power;
                }
            };
        match self.threads {
            Threads::One => {
                for i in 0..n {
                    store(
                        step_node(&inputs, i),
                        &mut pos_out[i],
                        &mut vel_out[i],
                        &mut self.residuals[i],
                        &mut self.node_power[i],
                    );
                }
            }
            Threads::All => {
                use rayon::prelude::*;
                const CHUNK: usize = 256;
                pos_out
                    .par_chunks_mut(CHUNK)
                    .zip(vel_out.par_chunks_mut(CHUNK))
                    .zip(self.residuals.par_chunks_mut(CHUNK))
                    .zip(self.node_power.par_chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(|(c, (((p, v), r), w))| {
                        for k in 0..p.len() {
                            let u = step_node(&inputs, c * CHUNK + k);
                            store(u, &mut p[k], &mut v[k], &mut r[k], &mut w[k]);
                        }
                    });
            }
        }
        std::mem::swap(&mut self.state, &mut self.next);
        // As the kernel's `power_sum`, which runs after the relaxation's steps only.
        if relax {
            self.last_power = power_sum(&self.node_power);
        }
        // NaN wins, as the GPU's atomic maximum over the bit patterns does.
        self.residuals.iter().fold(0.0f32, |a, &b| {
            if b.is_nan() || a.is_nan() {
                f32::NAN
            } else {
                a.max(b)
            }
        })
    }
}

impl Simulator for CpuSim<'_> {
    fn model(&self) -> &FaceModel {
        self.model
    }

    fn set_activations(&mut self, activations: &Activations) -> Result<()> {
        let m = self.model;
        let n = m.node_count();
        if activations.jaw() != self.jaw {
            // As shaders/tissue_shift.wgsl.
            let shift = m.jaw_shift(self.jaw, activations.jaw());
            for (s, d) in self.state[..n].iter_mut().zip(&shift) {
                *s = [s[0] + d[0], s[1] + d[1], s[2] + d[2], 0.0];
            }
            self.jaw = activations.jaw();
            let (rest, normals) = m.pose(self.jaw);
            self.pose[..n].copy_from_slice(&rest);
            self.pose[n..].copy_from_slice(&normals);
        }
        // The bone nodes are where the jaw puts them, whatever state was set.
        let bone_start = m.node(crate::model::BONE, 0);
        self.state[bone_start..n].copy_from_slice(&self.pose[bone_start..n]);
        self.muscles = m.muscle_records(activations);
        Ok(())
    }

    fn run(&mut self, steps: u32, mode: StepMode) -> Result<f32> {
        let uniforms = mode.uniforms(self.model);
        let mut residual = 0.0;
        for _ in 0..steps {
            residual = self.step_once(uniforms);
        }
        Ok(residual)
    }

    fn state(&mut self) -> Result<Vec<[f32; 4]>> {
        Ok(self.state.clone())
    }

    fn set_state(&mut self, state: &[[f32; 4]]) -> Result<()> {
        crate::sim::check_state_len(self.model, state)?;
        self.state.copy_from_slice(state);
        self.last_power = 0.0;
        Ok(())
    }

    fn jaw(&self) -> Option<crate::jaw::JawPose> {
        Some(self.jaw)
    }

    fn last_power(&mut self) -> Result<f32> {
        Ok(self.last_power)
    }

    fn zero_velocities(&mut self) -> Result<()> {
        let n = self.model.node_count();
        self.state[n..].fill([0.0; 4]);
        self.last_power = 0.0;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_sum_is_the_sum_in_the_kernels_order() {
        // Fewer values than lanes, a whole number of lanes, and a ragged tail.
        for n in [0usize, 5, 64, 1000, 7161] {
            let values: Vec<f32> = (0..n)
                .map(|i| ((i * 37 % 101) as f32 - 50.0) * 1e-3)
                .collect();
            let plain: f64 = values.iter().map(|&v| v as f64).sum();
            let sum = power_sum(&values);
            assert!(
                (sum as f64 - plain).abs() <= 1e-5 * (1.0 + plain.abs()),
                "{n} values: {sum} against {plain}"
            );
        }
        // The order is fixed: strided partial sums, then the tree (1e8 + 1 - 1e8 in f32 is 0,
        // while lane 0 gets 1e8 and -1e8 and lane 1 gets the 1).
        let mut v = vec![0.0f32; 2 * POWER_LANES];
        v[0] = 1e8;
        v[POWER_LANES] = -1e8;
        v[1] = 1.0;
        assert_eq!(power_sum(&v), 1.0);
    }
}
