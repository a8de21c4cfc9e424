//! # myoface-tissue
//!
//! The layered soft-tissue face of myoface (Lee, Terzopoulos and Waters, "Realistic Modeling for
//! Facial Animation", SIGGRAPH 1995), driven by 26 pairs of Waters (1987) muscles and a jaw, and
//! simulated by a WGSL compute kernel (`shaders/tissue_step.wgsl`) with a CPU twin
//! ([`cpu`]) that computes the same numbers.
//!
//! ```no_run
//! use myoface_tissue::{FaceModel, TissueParams, Activations, cpu::{CpuSim, Threads}};
//! let model = FaceModel::load_default(&TissueParams::default())?;
//! let mut sim = CpuSim::new(&model, Threads::All);
//! let mut a = Activations::neutral();
//! a.set("zygomaticus_major", 0.8)?;
//! let eq = myoface_tissue::solve_equilibrium(&mut sim, &a)?;
//! assert!(eq.converged);
//! # Ok::<(), myoface_tissue::TissueError>(())
//! ```
//!
//! Where things live: [`assets`] finds the MediaPipe bundle, [`canonical`] decodes its face
//! mesh, [`surface`] cuts the mouth and eyes open and subdivides, [`depth`] holds the
//! soft-tissue depth table, [`model`] builds layers, elements, springs and muscle zones,
//! [`muscles`] and [`jaw`] define the controls, [`sim`], [`cpu`] and [`gpu`] run it, [`glb`]
//! exports it, [`rigid`] makes the head, neck, eyes and teeth, [`placement`] puts the 468
//! landmarks, carried by the skin, where MediaPipe's landmark network reads them.

pub mod assets;
pub mod canonical;
pub mod cpu;
pub mod depth;
pub mod error;
pub mod glb;
pub mod gpu;
pub mod jaw;
pub mod landmarks;
pub mod layout;
pub mod model;
pub mod muscles;
pub mod params;
pub mod placement;
pub mod prism;
pub mod rigid;
pub mod sim;
pub mod surface;

pub use error::{Result, TissueError};
pub use model::FaceModel;
pub use muscles::{ACTIVATION_LEN, Activations};
pub use params::TissueParams;
pub use sim::{Equilibrium, Simulator, StepMode, simulate, solve_equilibrium};

impl FaceModel {
    /// Builds the model from the bundle found by [`assets::asset_dir`].
    pub fn load_default(params: &TissueParams) -> Result<Self> {
        let bundle = assets::ModelBundle::open_default()?;
        let mesh = canonical::CanonicalMesh::from_bundle(&bundle)?;
        Self::build(&mesh, params)
    }
}
