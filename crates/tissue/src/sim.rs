//! What the CPU twin and the GPU simulator have in common: stepping, and the equilibrium solve
//! built on it.

use crate::error::{Result, TissueError};
use crate::layout::{MODE_DYNAMICS, MODE_RELAX, StepUniforms};
use crate::model::FaceModel;
use crate::muscles::Activations;

/// Which update a step applies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepMode {
    /// Semi-implicit Euler with the model's time step, masses and damping.
    Dynamics,
    /// One iteration of the equilibrium solver: block-Jacobi relaxation with heavy-ball
    /// momentum `relax_momentum`. Each node moves by its force times the inverse of its own 3x3
    /// stiffness (springs along and across, the prisms' volume terms along their gradients), so
    /// a node of a thin layer moves along the layer at the pace of its stiffness there, not of
    /// its stiffest direction; a tenth of the scalar stiffness bound is added in every
    /// direction, which keeps a step within ten times the scalar Jacobi step. A node on the
    /// bone takes the step that minimises its quadratic energy without going into the bone, and
    /// keeps its momentum along the bone. When the tissue as a whole moved against its forces in
    /// the last iteration (the power, the sum over the nodes of `f . v`, was negative), every
    /// node starts again from rest: an adaptive restart, global as in FIRE, which keeps the
    /// non-smooth parts (the biphasic knee, the volume barrier) from holding the solver in a
    /// limit cycle. It replaced a restart node by node (each node whose own velocity pointed
    /// against its own force), which also stopped the nodes of a slow, soft mode every time a
    /// stiff neighbour overshot: the six expressions of `data/expressions` took 2,250
    /// iterations from rest with it, 1,700 with the global restart (residual checked every 50
    /// iterations then; see [`CHECK_EVERY`]). The bench's light joy from rest took 2,150
    /// iterations with the scalar Jacobi step, 350 on the GPU and 400 on the twin with the block
    /// step and the restart node by node, 190 with the global restart and the residual checked
    /// every 10 iterations, and takes 250 now that converged also holds the nodes' moves
    /// ([`crate::TissueParams::move_tolerance_mm`]). A start from the solve at level 0, its
    /// displacements carried to level 1 (each new vertex the mean of its edge's two), was
    /// tried and not kept (2026-12-21, on the twin, both cores). The light joy took 330
    /// iterations at level 0 and then 420 at level 1, 1.25 s in all against 0.61 s from rest
    /// (250 iterations). The app's joy took 990 and then 620, 2.08 s against 2.60 s from rest
    /// (980), but ended 3.3 mm from the solve from rest at the skin (the light joy 1.9 mm),
    /// where the equilibrium is soft or not unique (see
    /// [`crate::TissueParams::residual_tolerance_mm`]): a faster start that lands elsewhere.
    Relax,
}

impl StepMode {
    /// The kernel constants of this mode.
    pub fn uniforms(self, model: &FaceModel) -> StepUniforms {
        let p = &model.params;
        let common = StepUniforms {
            node_count: model.node_count() as u32,
            critical_strain: p.critical_strain,
            barrier_start: p.barrier_start,
            barrier_gain: p.barrier_gain,
            barrier_floor: p.barrier_floor,
            contact_tolerance: p.contact_tolerance_mm,
            sphincter_soft: p.sphincter_soft_mm,
            ..Default::default()
        };
        match self {
            Self::Dynamics => StepUniforms {
                mode: MODE_DYNAMICS,
                velocity_keep: 1.0 - p.time_step_ms * p.damping,
                dt: p.time_step_ms,
                mass_per_stiffness: (p.time_step_ms / (2.0 * p.stability_margin)).powi(2),
                max_speed: p.max_speed_mm_per_ms,
                move_weight: 0.0,
                ..common
            },
            Self::Relax => StepUniforms {
                mode: MODE_RELAX,
                velocity_keep: p.relax_momentum,
                dt: 1.0,
                mass_per_stiffness: 1.0,
                max_speed: p.max_relax_step_mm,
                move_weight: p.residual_tolerance_mm / p.move_tolerance_mm,
                ..common
            },
        }
    }
}

/// A face simulator: the CPU twin or the GPU kernel.
pub trait Simulator {
    /// The model simulated.
    fn model(&self) -> &FaceModel;
    /// Sets muscle activations and the jaw pose (the bone nodes move at once).
    fn set_activations(&mut self, activations: &Activations) -> Result<()>;
    /// Runs `steps` steps; returns the largest node residual (mm) of the last one: the force's
    /// scalar correction, and in the relaxation also the node's move weighted as in
    /// [`Equilibrium::residual_mm`]. A residual that is not finite means that the state has
    /// become so (from a state far from any the model can hold, or parameters out of their
    /// stable range) and stays so: a step does not undo itself. [`solve_equilibrium`] and
    /// [`simulate`] put back the state they started from when that happens.
    fn run(&mut self, steps: u32, mode: StepMode) -> Result<f32>;
    /// Positions then velocities (reads back from the GPU).
    fn state(&mut self) -> Result<Vec<[f32; 4]>>;
    /// Replaces the state.
    fn set_state(&mut self, state: &[[f32; 4]]) -> Result<()>;
    /// Sets every velocity to zero.
    fn zero_velocities(&mut self) -> Result<()>;
    /// The jaw pose of the last activations set.
    fn jaw(&self) -> Option<crate::jaw::JawPose>;
    /// The tissue's power in the last relaxation step, the sum over the nodes of `f . v`
    /// (reads back from the GPU): where it is negative, the next relaxation step starts every
    /// node again from rest. 0 after a new state or zeroed velocities.
    fn last_power(&mut self) -> Result<f32>;

    /// Runs `steps` dynamic steps toward `target`. Muscle activations apply at once; the jaw,
    /// which the model moves kinematically, travels toward its target at most
    /// [`JAW_SPEED_PER_MS`] (every [`JAW_CHUNK_STEPS`] steps), as a real jaw does not jump.
    /// Returns the residual of the last step.
    fn run_dynamics(&mut self, steps: u32, target: &Activations) -> Result<f32> {
        let dt = self.model().params.time_step_ms;
        let goal = target.jaw();
        let mut done = 0;
        let mut residual = 0.0;
        while done < steps {
            let chunk = JAW_CHUNK_STEPS.min(steps - done);
            let from = self.jaw().unwrap_or(goal);
            let max = JAW_SPEED_PER_MS * dt * chunk as f32;
            let toward = |a: f32, b: f32| a + (b - a).clamp(-max, max);
            let mut a = target.clone();
            a.set("jaw_rotation", toward(from.rotation, goal.rotation))?;
            a.set("jaw_slide", toward(from.slide, goal.slide))?;
            a.set("jaw_twist", toward(from.twist, goal.twist))?;
            self.set_activations(&a)?;
            residual = self.run(chunk, StepMode::Dynamics)?;
            done += chunk;
        }
        Ok(residual)
    }
}

/// Fastest jaw travel in dynamics, activation units per ms (the full opening in 150 ms).
pub const JAW_SPEED_PER_MS: f32 = 1.0 / 150.0;
/// Steps between two jaw updates in [`Simulator::run_dynamics`].
pub const JAW_CHUNK_STEPS: u32 = 10;

/// The simulator's state, which a solve or a run starts from and puts back if it fails: an
/// error if it is not finite (a run before it became unstable), which would otherwise be
/// reported as a state that could not be put back.
fn finite_state_before(sim: &mut dyn Simulator) -> Result<Vec<[f32; 4]>> {
    let state = sim.state()?;
    if state.iter().flatten().any(|v| !v.is_finite()) {
        return Err(TissueError::Unstable(
            "the simulator's state is not finite before this solve or run (an earlier run \
             became unstable); set a finite state first, such as FaceModel::rest_state"
                .into(),
        ));
    }
    Ok(state)
}

pub(crate) fn check_state_len(model: &FaceModel, state: &[[f32; 4]]) -> Result<()> {
    if state.len() != 2 * model.node_count() {
        return Err(TissueError::InvalidParameter {
            name: "state".into(),
            detail: format!(
                "{} entries, expected {} (positions then velocities)",
                state.len(),
                2 * model.node_count()
            ),
        });
    }
    if state.iter().flatten().any(|v| !v.is_finite()) {
        return Err(TissueError::InvalidParameter {
            name: "state".into(),
            detail: "contains NaN or infinity".into(),
        });
    }
    Ok(())
}

/// How an equilibrium solve ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Equilibrium {
    /// Iterations used.
    pub iterations: u32,
    /// Residual of the last iteration, mm: the largest of the nodes' force corrections and of
    /// their moves, each move scaled by `residual_tolerance_mm / move_tolerance_mm`
    /// ([`crate::TissueParams`]), so that below the residual tolerance means both are within
    /// their tolerances.
    pub residual_mm: f32,
    /// Whether it fell below [`crate::TissueParams::residual_tolerance_mm`] at
    /// [`CONVERGED_CHECKS`] checks in a row within [`crate::TissueParams::max_iterations`].
    pub converged: bool,
}

impl Equilibrium {
    /// What an error message says of a solve that did not converge under `params`: the budget,
    /// the last residual and what converged means (a last residual below the tolerance alone is
    /// not enough: it must stay there at [`CONVERGED_CHECKS`] checks in a row).
    pub fn failure_message(&self, params: &crate::TissueParams) -> String {
        format!(
            "the face did not reach equilibrium within {} iterations: the last residual was \
             {:.2e} mm, and converged means every node's force correction below {:.2e} mm and \
             its move below {:.2e} mm at {} checks in a row, {} iterations apart",
            self.iterations,
            self.residual_mm,
            params.residual_tolerance_mm,
            params.move_tolerance_mm,
            CONVERGED_CHECKS,
            CHECK_EVERY
        )
    }
}

/// The largest jaw change (in activation units) applied at once by [`solve_equilibrium`].
pub const JAW_INCREMENT: f32 = 0.1;
/// Most relaxation iterations after each jaw increment (it stops early once the residual is
/// within ten times the tolerance). They count against
/// [`crate::TissueParams::max_iterations`], as the final relaxation's do, and leave the final
/// relaxation at least [`FINAL_RESERVE`] of it.
pub const JAW_INCREMENT_ITERATIONS: u32 = 500;

/// The iterations of the budget that the jaw's increments leave to the final relaxation: the
/// checks in a row that converged needs ([`CONVERGED_CHECKS`] times [`CHECK_EVERY`]), so that
/// the residual a solve reports is always the final activations'.
pub const FINAL_RESERVE: u32 = CONVERGED_CHECKS * CHECK_EVERY;

/// Iterations between two residual checks of [`solve_equilibrium`]. A check costs the GPU one
/// read-back (a wait for its queue: 0.6 ms on lavapipe, measured with empty steps, against about
/// 33 ms for ten iterations at level 1); checking every 50 iterations overshot the point of
/// convergence by 25 iterations on average, and more after each of a jaw move's increments: the six
/// expressions of `data/expressions` took 1,700 iterations from rest with checks every 50, 1,400
/// with checks every 10 (two in a row below the tolerance, [`CONVERGED_CHECKS`]). The time per
/// iteration is the same either way (measured alternately in one process, on lavapipe and the CPU
/// twin).
pub const CHECK_EVERY: u32 = 10;

/// Residual checks in a row that must fall below the tolerance for [`solve_equilibrium`] to
/// call the face converged. The residual of one iteration can dip below the tolerance while
/// the tissue is still moving: with a single check every 10 iterations, one of the stability
/// test's random activation vectors stopped with an element turned inside out (volume ratio
/// -0.018), which two checks in a row do not.
pub const CONVERGED_CHECKS: u32 = 2;

/// Solves the face to equilibrium for `activations`, starting from the simulator's current state
/// (so consecutive video frames warm-start each other). Velocities are zeroed first. If the
/// state becomes non-finite, the state before the solve is restored and an error returned; a
/// state that is not finite to begin with is an error before any step.
pub fn solve_equilibrium(
    sim: &mut dyn Simulator,
    activations: &Activations,
) -> Result<Equilibrium> {
    let before = finite_state_before(sim)?;
    let p = sim.model().params.clone();
    let mut iterations = 0;
    // Large jaw moves are taken in increments, each relaxed before the next.
    if let Some(last) = sim.jaw() {
        let target = activations.jaw();
        let span = (target.rotation - last.rotation)
            .abs()
            .max((target.slide - last.slide).abs())
            .max((target.twist - last.twist).abs());
        let pieces = (span / JAW_INCREMENT).ceil() as u32;
        for k in 1..pieces {
            let t = k as f32 / pieces as f32;
            let mut a = activations.clone();
            a.set(
                "jaw_rotation",
                last.rotation + (target.rotation - last.rotation) * t,
            )?;
            a.set("jaw_slide", last.slide + (target.slide - last.slide) * t)?;
            a.set("jaw_twist", last.twist + (target.twist - last.twist) * t)?;
            sim.set_activations(&a)?;
            sim.zero_velocities()?;
            // Relax each increment most of the way before the next, leaving the final
            // relaxation at least enough of the budget to be called converged.
            let mut spent = 0;
            while spent < JAW_INCREMENT_ITERATIONS
                && iterations + spent + CHECK_EVERY + FINAL_RESERVE <= p.max_iterations
            {
                let r = sim.run(CHECK_EVERY, StepMode::Relax)?;
                spent += CHECK_EVERY;
                if !r.is_finite() {
                    sim.set_state(&before)?;
                    return Err(TissueError::Unstable(format!(
                        "residual {r} while moving the jaw"
                    )));
                }
                if r < 10.0 * p.residual_tolerance_mm {
                    break;
                }
            }
            iterations += spent;
        }
    }
    sim.set_activations(activations)?;
    sim.zero_velocities()?;
    let mut residual = f32::INFINITY;
    let mut checks_below = 0;
    while iterations < p.max_iterations {
        let batch = CHECK_EVERY.min(p.max_iterations - iterations);
        residual = sim.run(batch, StepMode::Relax)?;
        iterations += batch;
        if !residual.is_finite() {
            sim.set_state(&before)?;
            return Err(TissueError::Unstable(format!(
                "residual {residual} after {iterations} iterations"
            )));
        }
        if residual < p.residual_tolerance_mm {
            checks_below += 1;
            if checks_below == CONVERGED_CHECKS {
                break;
            }
        } else {
            checks_below = 0;
        }
    }
    sim.zero_velocities()?;
    Ok(Equilibrium {
        iterations,
        residual_mm: residual,
        converged: checks_below == CONVERGED_CHECKS,
    })
}

/// Runs the dynamics toward `activations` for `duration_ms` of simulated time, rounded to whole
/// time steps ([`crate::TissueParams::time_step_ms`]; a duration under half a step runs none);
/// fails (keeping the state before) if the state becomes non-finite. A duration that is not
/// finite, below 0, or longer than `u32::MAX` steps is an error before any step. Returns the
/// number of steps.
pub fn simulate(
    sim: &mut dyn Simulator,
    activations: &Activations,
    duration_ms: f32,
) -> Result<u32> {
    let dt = sim.model().params.time_step_ms;
    let steps = (f64::from(duration_ms) / f64::from(dt)).round();
    if !(duration_ms.is_finite() && duration_ms >= 0.0 && steps <= f64::from(u32::MAX)) {
        return Err(TissueError::InvalidParameter {
            name: "duration_ms".into(),
            detail: format!(
                "{duration_ms} ms: expected a finite duration of at least 0 and at most {} \
                 steps of {dt} ms",
                u32::MAX
            ),
        });
    }
    let steps = steps as u32;
    let before = finite_state_before(sim)?;
    let mut done = 0;
    while done < steps {
        let batch = 500.min(steps - done);
        let r = sim.run_dynamics(batch, activations)?;
        done += batch;
        if !r.is_finite() {
            sim.set_state(&before)?;
            return Err(TissueError::Unstable(format!(
                "non-finite force after {done} steps"
            )));
        }
    }
    Ok(steps)
}
