//! The neck simulation: the plant at 4 kHz under the controller.

use glam::DVec3;

use crate::NeckError;
use crate::control::{ControlParams, Controller, HeadTarget};
use crate::data::NeckData;
use crate::multibody::JOINTS;
use crate::plant::{Plant, PlantParams, rotation_vector};

/// The most physics steps of one [`Neck::run`]: 1e10, 29 days of simulated time at 4 kHz,
/// about 7 hours of computing at the bench's 100 times real time. A typo in a duration or a
/// step should not start a run of years.
pub const MAX_RUN_STEPS: u64 = 10_000_000_000;

/// The steps (counted from 1) after which [`Neck::run`] hands on a sample, in a run of `steps`
/// steps of `dt` s sampled every `every` s: the step nearest each multiple of `every` (every step
/// if `every` is shorter), and the last. The sample at the start comes before them all.
pub fn sample_steps(steps: usize, every: f64, dt: f64) -> impl Iterator<Item = usize> {
    // The step of sample k (1-based), strictly increasing in k.
    let step_of = move |k: usize| ((k as f64 * every / dt).round() as usize).max(k);
    let mut next = 1;
    (1..=steps).filter(move |&s| {
        let due = s >= step_of(next) || s == steps;
        while step_of(next) <= s {
            next += 1;
        }
        due
    })
}

/// The samples [`Neck::run`] hands on in a run of `duration` s at a step of `dt` s, sampled every
/// `every` s: the one at the start and those of [`sample_steps`].
pub fn sample_count(duration: f64, every: f64, dt: f64) -> usize {
    1 + sample_steps(run_steps(duration, dt) as usize, every, dt).count()
}

/// The physics steps of a run of `duration` s at a step of `dt` s.
fn run_steps(duration: f64, dt: f64) -> f64 {
    (duration / dt).round()
}

/// What the simulation reports at a sample time.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Simulated time, s.
    pub time: f64,
    /// Head orientation (yaw, pitch, roll), rad.
    pub head: [f64; 3],
    /// Each joint's rotation vector (x lateral bending, y axial rotation, z flexion-extension), rad.
    pub joints: [DVec3; JOINTS],
    /// Muscle activations.
    pub activations: Vec<f64>,
}

/// The plant and its controller.
#[derive(Debug, Clone)]
pub struct Neck {
    /// The physical neck.
    pub plant: Plant,
    /// The neuromuscular controller.
    pub controller: Controller,
}

impl Neck {
    /// A neck holding the head upright: the muscles start at the activations that hold the
    /// neutral posture (as a person's do), so the simulation starts without a sag.
    pub fn new(data: &NeckData, plant: PlantParams, control: ControlParams) -> Self {
        let plant = Plant::new(data, plant);
        let mut controller = Controller::new(&plant, control);
        let mut neck = Self {
            plant,
            controller: controller.clone(),
        };
        controller.excitations(&neck.plant);
        neck.plant.activation = controller.excitation.clone();
        neck.controller = controller;
        neck
    }

    /// The shipped model with default settings.
    pub fn default_model() -> Self {
        Self::new(
            &NeckData::default_model(),
            PlantParams::default(),
            ControlParams::default(),
        )
    }

    /// Sets the head target (clamped to the reachable range, which is returned).
    pub fn set_target(&mut self, t: HeadTarget) -> Result<HeadTarget, NeckError> {
        self.controller.set_target(&self.plant, t)
    }

    /// One physics step with its reflex (and voluntary update when due).
    pub fn step(&mut self) {
        self.controller.excitations(&self.plant);
        self.plant.step(&self.controller.excitation);
    }

    /// The current sample.
    pub fn sample(&self) -> Sample {
        Sample {
            time: self.plant.time,
            head: self.plant.head_orientation(),
            joints: std::array::from_fn(|i| rotation_vector(self.plant.state().rotation[i])),
            activations: self.plant.activation.clone(),
        }
    }

    /// Runs for `duration` s, calling `on_sample` at the start, then at the physics step
    /// nearest each multiple of `every` s (every step if `every` is shorter), and at the end.
    /// Fails, naming the time, if a sample (head, joints or activations) is not finite, before
    /// it is handed on, and before any step if a
    /// plant or controller setting is out of its range ([`PlantParams::validate`],
    /// [`ControlParams::validate`]), the duration is not finite or below 0, the period not
    /// above 0, or the run longer than [`MAX_RUN_STEPS`]. ([`Neck::step`] checks nothing.)
    ///
    /// The steps nearest the multiples, rather than every `round(every / dt)` steps: at 3 Hz the
    /// latter put the samples 0.33325 s apart, 0.025 s behind after 100 s, and a last sample at
    /// 0.99975 s of a 1 s run beside the end's.
    pub fn run(
        &mut self,
        duration: f64,
        every: f64,
        mut on_sample: impl FnMut(&Sample),
    ) -> Result<(), NeckError> {
        self.plant.params.validate()?;
        self.controller.params.validate()?;
        if !(duration.is_finite() && duration >= 0.0 && every.is_finite() && every > 0.0) {
            return Err(NeckError::Invalid(format!(
                "a run of {duration} s sampled every {every} s: the duration must be finite and \
                 at least 0, the period finite and above 0"
            )));
        }
        let dt = self.plant.params.dt;
        let steps = run_steps(duration, dt);
        if steps > MAX_RUN_STEPS as f64 {
            return Err(NeckError::Invalid(format!(
                "a run of {duration} s at a step of {dt} s is {steps:e} steps, more than the \
                 {MAX_RUN_STEPS:e} of one run"
            )));
        }
        let steps = steps as usize;
        let mut sampled = sample_steps(steps, every, dt).peekable();
        // Every value a sample hands on, not the head's alone: a NaN activation (a state set
        // by hand) went into the samples while the head was still finite.
        let checked = |sample: Sample| {
            let finite = sample
                .head
                .iter()
                .copied()
                .chain(sample.joints.iter().flat_map(|j| j.to_array()))
                .chain(sample.activations.iter().copied())
                .all(f64::is_finite);
            if finite {
                Ok(sample)
            } else {
                Err(NeckError::Invalid(format!(
                    "the simulation became non-finite at t = {:.4} s",
                    sample.time
                )))
            }
        };
        on_sample(&checked(self.sample())?);
        for s in 1..=steps {
            self.step();
            if sampled.next_if_eq(&s).is_some() {
                on_sample(&checked(self.sample())?);
            }
        }
        Ok(())
    }
}
