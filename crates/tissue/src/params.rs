//! Every mechanical parameter of the face in one struct, with its unit and default.
//!
//! Units: lengths in millimetres, masses in grams, time in milliseconds. In this system force
//! comes out in newtons (1 g mm / ms^2 = 1 N), stiffness in N/mm and pressure in N/mm^2 (MPa).

use crate::error::{Result, TissueError};

/// Mechanical and numerical parameters of the soft tissue (Lee, Terzopoulos, Waters 1995).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct TissueParams {
    /// Loop subdivision level of the skin surface, 0 to 3. Level 0 is the 468-vertex canonical
    /// mesh. Default 1 (1,790 vertices): the lowest level at which the lids and lips are fine
    /// enough for the anatomy tests, and four times cheaper per step than level 2 (a new
    /// expression's equilibrium takes 0.33 s at level 1 on 2 CPU cores today, 250 iterations,
    /// for the bench's light joy, and 1.4 to 1.8 s, 980 iterations, for the app's joy).
    pub subdivision: u32,
    /// Whether the model's 468 landmarks ([`crate::FaceModel::landmarks`]) are the points of
    /// the skin where MediaPipe's landmark network reads them on the model's own neutral renders
    /// (true), or the canonical mesh's vertices (false); see [`crate::placement`]. Only the
    /// landmarks change, not the mesh or the simulation. Default true.
    pub detector_landmarks: bool,
    /// Thickness of the dermis layer as a fraction of the local soft-tissue depth. Default 0.2.
    pub dermis_fraction: f32,
    /// Largest dermis thickness, mm. Default 2.0.
    pub dermis_max_mm: f32,
    /// Thickness of the muscle layer (fascia to bone) as a fraction of the depth. Default 0.3.
    pub muscle_fraction: f32,
    /// Smallest thickness of the muscle layer, mm, where the tissue is deep enough for it (it
    /// takes at most 0.6 of the depth). Default 1.0. Where the lips curve tightly the depth is
    /// only 2 to 3 mm, and the layer at `muscle_fraction` would be under a millimetre thick:
    /// the mouth corners slide 4 mm and more over the bone when the muscles of the modiolus
    /// pull, and over the curved bone a thinner layer's elements turn inside out.
    pub muscle_min_mm: f32,
    /// Young's modulus of the dermis, low-strain branch, N/mm^2. Default 0.03 (30 kPa): soft
    /// enough that the skin follows the fascia under it instead of bridging over it as a stiff
    /// membrane.
    pub dermis_modulus: f32,
    /// Young's modulus of the subcutaneous fat, N/mm^2. Default 0.03 (30 kPa), the effective
    /// stiffness of fat with its fibrous septa (the retinacula cutis that tie the skin to the
    /// muscles): it carries the fascia's motion up to the skin, and keeps the thin tissue of the
    /// mouth corners from folding when the jaw is open and many muscles pull at once.
    pub fat_modulus: f32,
    /// Young's modulus of the muscle layer (fascia to bone), N/mm^2. Default 0.0015 (1.5 kPa):
    /// the layer stands for the loose sliding plane between the mimetic muscles and the bone, so
    /// it must let the fascia slide several millimetres under a muscle's pull.
    pub muscle_modulus: f32,
    /// Strain above which springs stiffen (the biphasic knee), dimensionless. Default 0.15.
    pub critical_strain: f32,
    /// Ratio beta / alpha of the stiff to the soft branch. Default 6.
    pub stiffening_ratio: f32,
    /// Volume preservation stiffness k1 of every layer, as a multiple of the largest layer
    /// modulus (soft tissue is nearly incompressible, whatever its shear stiffness). Default 2.
    pub volume_stiffness: f32,
    /// Shape term k2 of the volume force (pull of each element node toward its rest offset from
    /// the element centroid), as a multiple of the layer's modulus times the element's mean edge
    /// length, N/mm. Default 0.3: enough to keep strongly sheared prisms (open jaw with many
    /// mouth muscles active) from degenerating, which would stall the equilibrium solver.
    pub shape_stiffness: f32,
    /// Volume ratio `J = V / V_rest` below which an element also meets the volume barrier,
    /// dimensionless. Default 0.5. The volume force of an element is `-k1 (J - 1) grad V` (Lee
    /// et al. 1995); below this a barrier `-k1 barrier_gain (1 - barrier_start / J) grad V` is
    /// added, which grows without bound as the element flattens. Fat is nearly incompressible;
    /// this keeps the thin lip and lid elements from turning inside out when the jaw opens
    /// wide.
    pub barrier_start: f32,
    /// Gain of the volume barrier, in units of the element's k1. Default 4.
    pub barrier_gain: f32,
    /// Volume ratio below which the barrier goes on along its tangent (its value and slope at
    /// this ratio), dimensionless. Default 0.02. So the push back keeps growing as an element
    /// turns over, with a bounded stiffness: when it stopped growing here, joy with the jaw at
    /// 0.2 settled with two muscle-layer prisms at the mouth corners turned inside out (J =
    /// -1.6).
    pub barrier_floor: f32,
    /// Distance from the bone within which a fascia node counts as touching it, mm: there the
    /// parts of its force and velocity that point into the bone are cancelled (skull
    /// non-penetration). Default 0.01.
    pub contact_tolerance_mm: f32,
    /// Distance from its target within which a sphincter's pull fades out linearly, mm, so that
    /// a node at the centre feels no pull in a random direction. Default 1.
    pub sphincter_soft_mm: f32,
    /// Fastest node speed in the dynamics, mm/ms. Default 5 (5 m/s, far above any facial
    /// tissue's): it keeps a jolt of the kinematic jaw from growing into an instability.
    pub max_speed_mm_per_ms: f32,
    /// Largest move of a node in one relaxation iteration, mm. Default 2.
    pub max_relax_step_mm: f32,
    /// Weak restoring force toward the (jaw-posed) rest shape, N/mm per mm^2 of surface.
    /// Default 2e-5.
    pub restore_stiffness: f32,
    /// Tissue density, g/mm^3. Default 1.0e-3 (water).
    pub density: f32,
    /// Mass-proportional damping, 1/ms. Default 0.2 (a 5 ms time constant): soft tissue is
    /// strongly damped, and with less the dynamics turn so sensitive that rounding differences
    /// between the GPU and the CPU twin grow visibly within 100 ms.
    pub damping: f32,
    /// Time step of the dynamic simulation, ms. Default 0.2. Node masses are scaled up where
    /// needed so that the step is stable (mass scaling, as explicit finite-element codes do);
    /// the equilibrium does not depend on mass.
    pub time_step_ms: f32,
    /// Stability margin of the mass scaling: the step is this fraction of the critical step.
    /// Default 0.5.
    pub stability_margin: f32,
    /// Momentum of the equilibrium solver (heavy-ball block-Jacobi relaxation), in [0, 1).
    /// Default 0.92.
    pub relax_momentum: f32,
    /// Converged when the largest scalar Jacobi correction of any node (its force over the
    /// bound on its stiffness, whichever step the solver takes) is below this, and every
    /// node's last move below [`TissueParams::move_tolerance_mm`], at two residual checks in a
    /// row ([`crate::sim::CONVERGED_CHECKS`], [`crate::sim::CHECK_EVERY`] iterations apart), mm.
    /// Default 1e-3.
    /// This bounds the last step, not the distance to the exact equilibrium: where the tissue is
    /// soft (the fascia sliding over the bone at the mouth corners) the solve stops short. From
    /// rest, the bench's light joy stops at most 0.57 mm (skin) from a solve to a hundredth of
    /// both tolerances (`cargo bench -p myoface-tissue`, 2026-12-21), and
    /// `data/expressions/joy.json` 1.04 mm from a solve to 1e-5 mm with the force's correction
    /// alone (3,470 iterations; 1.54 mm when the stop looked at the force alone too); lower the
    /// tolerances where that matters, at the cost of more iterations. Nor is the equilibrium
    /// unique there: the compressed tissue at the mouth corners has more than one. A solve
    /// accelerated by Anderson mixing (tried, not kept) settled to a residual of 3e-6 mm 1.06 mm
    /// from where the plain solve to 2e-5 ends.
    pub residual_tolerance_mm: f32,
    /// Converged also needs every node's move in the last iteration (its step, momentum
    /// included) below this at the same checks, mm. Default 3e-3. A small force alone can
    /// mislead where the tissue is soft: risorius on one side stopped after 140 iterations
    /// 1.02 mm from the solve to 1e-5 mm, while its mirror image went on to 250 and stopped
    /// 0.03 mm from it (the two sides' faces then differed by 1.03 mm); with the moves held to
    /// 3e-3 mm both stop within 0.03 mm of it. Held to 1e-3 mm the light joy of the bench took
    /// 650 iterations instead of 250 and stopped 0.05 mm from the solve to 1e-5 mm instead of
    /// 0.56 (these references looked at the force alone; the bench's, which holds both the
    /// force and the moves to a hundredth, puts the default stop 0.57 mm away).
    pub move_tolerance_mm: f32,
    /// Iteration budget of one equilibrium solve. Default 6000.
    pub max_iterations: u32,
    /// Scale applied to every muscle's maximum force, dimensionless. Default 1.
    pub muscle_force_scale: f32,
}

impl Default for TissueParams {
    fn default() -> Self {
        Self {
            subdivision: 1,
            detector_landmarks: true,
            dermis_fraction: 0.2,
            dermis_max_mm: 2.0,
            muscle_fraction: 0.3,
            muscle_min_mm: 1.0,
            dermis_modulus: 0.03,
            fat_modulus: 0.03,
            muscle_modulus: 0.0015,
            critical_strain: 0.15,
            stiffening_ratio: 6.0,
            volume_stiffness: 2.0,
            shape_stiffness: 0.3,
            barrier_start: 0.5,
            barrier_gain: 4.0,
            barrier_floor: 0.02,
            contact_tolerance_mm: 0.01,
            sphincter_soft_mm: 1.0,
            max_speed_mm_per_ms: 5.0,
            max_relax_step_mm: 2.0,
            restore_stiffness: 2e-5,
            density: 1.0e-3,
            damping: 0.2,
            time_step_ms: 0.2,
            stability_margin: 0.5,
            relax_momentum: 0.92,
            residual_tolerance_mm: 1e-3,
            move_tolerance_mm: 3e-3,
            max_iterations: 6000,
            muscle_force_scale: 1.0,
        }
    }
}

impl TissueParams {
    /// Checks every field's range; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &str, detail: String| {
            Err(TissueError::InvalidParameter {
                name: name.to_string(),
                detail,
            })
        };
        if self.subdivision > 3 {
            return bad("subdivision", format!("{} is above 3", self.subdivision));
        }
        let positive = [
            ("dermis_fraction", self.dermis_fraction),
            ("dermis_max_mm", self.dermis_max_mm),
            ("muscle_fraction", self.muscle_fraction),
            ("dermis_modulus", self.dermis_modulus),
            ("fat_modulus", self.fat_modulus),
            ("muscle_modulus", self.muscle_modulus),
            ("critical_strain", self.critical_strain),
            ("stiffening_ratio", self.stiffening_ratio),
            ("density", self.density),
            ("time_step_ms", self.time_step_ms),
            ("stability_margin", self.stability_margin),
            ("residual_tolerance_mm", self.residual_tolerance_mm),
            ("move_tolerance_mm", self.move_tolerance_mm),
            ("barrier_start", self.barrier_start),
            ("barrier_gain", self.barrier_gain),
            ("barrier_floor", self.barrier_floor),
            ("contact_tolerance_mm", self.contact_tolerance_mm),
            ("sphincter_soft_mm", self.sphincter_soft_mm),
            ("max_speed_mm_per_ms", self.max_speed_mm_per_ms),
            ("max_relax_step_mm", self.max_relax_step_mm),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, format!("{v} must be finite and positive"));
            }
        }
        let non_negative = [
            ("muscle_min_mm", self.muscle_min_mm),
            ("volume_stiffness", self.volume_stiffness),
            ("shape_stiffness", self.shape_stiffness),
            ("restore_stiffness", self.restore_stiffness),
            ("damping", self.damping),
            ("muscle_force_scale", self.muscle_force_scale),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, format!("{v} must be finite and not negative"));
            }
        }
        if self.dermis_fraction + self.muscle_fraction >= 0.95 {
            return bad(
                "muscle_fraction",
                "dermis_fraction + muscle_fraction must leave room for the fat layer".into(),
            );
        }
        if self.stiffening_ratio < 1.0 {
            return bad("stiffening_ratio", "must be at least 1".into());
        }
        if !(0.0..1.0).contains(&self.relax_momentum) {
            return bad(
                "relax_momentum",
                format!("{} is not in [0, 1)", self.relax_momentum),
            );
        }
        if self.stability_margin > 1.0 {
            return bad("stability_margin", "must be at most 1".into());
        }
        if !(self.barrier_floor < self.barrier_start && self.barrier_start <= 1.0) {
            return bad(
                "barrier_start",
                format!(
                    "{} must be at most 1 and above barrier_floor ({})",
                    self.barrier_start, self.barrier_floor
                ),
            );
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be at least 1".into());
        }
        Ok(())
    }
}
