//! The plain-old-data records shared, byte for byte, by the WGSL kernel
//! (`shaders/tissue_step.wgsl`) and its CPU twin (`crate::cpu`).

use bytemuck::{Pod, Zeroable};

/// Marks "no skull node" in [`NodeRecord::skull`].
pub const NO_SKULL: u32 = u32::MAX;

/// Per node: where its springs, elements and muscle entries start in the CSR arrays (a node's
/// range ends where the next node's starts; one extra record closes the last range), the skull
/// node under a fascia node, and its mechanical constants.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct NodeRecord {
    /// First spring of this node in the spring list.
    pub spring_start: u32,
    /// First element reference.
    pub element_start: u32,
    /// First muscle reference.
    pub muscle_start: u32,
    /// The skull node under this fascia node, or [`NO_SKULL`].
    pub skull: u32,
    /// 1 / mass (1/g); 0 marks a kinematic node (skull), which is not integrated.
    pub inv_mass: f32,
    /// Restoring stiffness toward the posed rest position, N/mm.
    pub restore_k: f32,
    /// Unused; keeps the record 32 bytes.
    pub pad0: f32,
    /// Unused.
    pub pad1: f32,
}

/// One spring as seen from one of its nodes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct SpringRecord {
    /// The node at the other end.
    pub other: u32,
    /// Rest length, mm.
    pub rest: f32,
    /// Stiffness below the critical strain, N/mm.
    pub alpha: f32,
    /// Stiffness above it, N/mm.
    pub beta: f32,
}

/// A node's membership in a prism element.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ElementRef {
    /// The element.
    pub element: u32,
    /// Which of its six corners the node is.
    pub corner: u32,
}

/// A prism element: corners 0-2 on the outer surface (counter-clockwise seen from outside),
/// 3-5 the same columns on the inner surface.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Prism {
    /// Node ids of the six corners.
    pub nodes: [u32; 6],
    /// Rest volume, mm^3.
    pub rest_volume: f32,
    /// Volume stiffness k1, N/mm^2.
    pub k1: f32,
    /// Shape stiffness k2, N/mm.
    pub k2: f32,
    /// Sum over the six corners of the length of the volume gradient at rest, mm^2 (the kernel
    /// uses the current sum to bound the element's stiffness; this one scales the edge length).
    pub gradient_sum: f32,
    /// Longest edge at rest, mm: bounds the stiffness that the volume pressure adds through the
    /// curvature of the volume (its second derivative).
    pub longest_edge: f32,
    /// Unused.
    pub pad: u32,
}

/// A node's membership in a muscle's zone of influence.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct MuscleRef {
    /// Muscle index, 0 to 51.
    pub muscle: u32,
    /// Share of the muscle's force this node takes (the shares of one muscle sum to 1).
    pub weight: f32,
}

/// A muscle posed by the jaw and scaled by its activation.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct MuscleRecord {
    /// Origin (linear) or centre (sphincter), mm; `w`: 0 linear, 1 sphincter.
    pub point: [f32; 4],
    /// Major axis (unit); `w`: its semi-axis, mm.
    pub axis_major: [f32; 4],
    /// Minor axis (unit); `w`: its semi-axis, mm.
    pub axis_minor: [f32; 4],
    /// Outward normal (unit); `w`: inward pull weight.
    pub normal: [f32; 4],
    /// `x`: force = activation x maximum force, N; `y`: pull along the major axis; `z`, `w`:
    /// unused.
    pub force: [f32; 4],
}

/// Constants of one kernel dispatch.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct StepUniforms {
    /// Number of nodes.
    pub node_count: u32,
    /// 0: dynamics (semi-implicit Euler), 1: equilibrium relaxation (block Jacobi with momentum).
    pub mode: u32,
    /// The biphasic knee, dimensionless strain.
    pub critical_strain: f32,
    /// Velocity kept from one step to the next: 1 - dt * damping, or the momentum.
    pub velocity_keep: f32,
    /// Time step in dynamics, ms (1 in relaxation).
    pub dt: f32,
    /// `(dt / (2 * stability_margin))^2`, ms^2: a node's mass is at least its current stiffness
    /// times this, so that every step is stable.
    pub mass_per_stiffness: f32,
    /// Largest node speed, mm/ms in dynamics ([`crate::TissueParams::max_speed_mm_per_ms`]);
    /// mm per iteration in relaxation ([`crate::TissueParams::max_relax_step_mm`]).
    pub max_speed: f32,
    /// What a node's move in the last iteration counts for in its residual: in the relaxation
    /// `residual_tolerance_mm / move_tolerance_mm` ([`crate::TissueParams`]), so that one
    /// tolerance bounds both; 0 in dynamics, where the residual is the force's correction alone.
    pub move_weight: f32,
    /// [`crate::TissueParams::barrier_start`].
    pub barrier_start: f32,
    /// [`crate::TissueParams::barrier_gain`].
    pub barrier_gain: f32,
    /// [`crate::TissueParams::barrier_floor`].
    pub barrier_floor: f32,
    /// [`crate::TissueParams::contact_tolerance_mm`], mm.
    pub contact_tolerance: f32,
    /// [`crate::TissueParams::sphincter_soft_mm`], mm.
    pub sphincter_soft: f32,
    /// Unused: a uniform block is a whole number of 16-byte rows.
    pub pad: [f32; 3],
}

/// Modes of [`StepUniforms::mode`].
pub const MODE_DYNAMICS: u32 = 0;
/// Relaxation toward equilibrium.
pub const MODE_RELAX: u32 = 1;
