//! # myoface
//!
//! Transfers facial expressions onto a biomechanical face: this is the embeddable library that
//! ties the component crates together. It offers the simulated face ([`tissue`], re-exported
//! from `myoface-tissue`) on the shared GPU context ([`GpuContext`]), the renderer that draws it
//! ([`render`]), the six basic expressions as muscle weight sets ([`expressions`]), the
//! AU-to-muscle network ([`mlp`], from `myoface-mlp`; its trainer with this crate's `train`
//! feature), the neuromuscular neck ([`neck`], from `myoface-neck`) and the AU detector
//! ([`au_detect`], from `myoface-au`).
//!
//! A smile, solved to equilibrium on the CPU twin and written as glTF:
//!
//! ```no_run
//! use myoface::expressions::Expression;
//! use myoface::tissue::cpu::{CpuSim, Threads};
//! use myoface::tissue::{Simulator, glb, solve_equilibrium};
//! use myoface::{FaceModel, TissueParams};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // The face at the default subdivision, built from MediaPipe's bundle (`bash
//! // scripts/fetch-assets.sh` fetches it; `MYOFACE_ASSETS` names a folder with your own copy).
//! let model = FaceModel::load_default(&TissueParams::default())?;
//! // `myoface::tissue::gpu::GpuSim::new(&GpuContext::new()?, &model)?` runs the same step on
//! // the GPU, and `render::Renderer` draws its state without a read-back.
//! let mut sim = CpuSim::new(&model, Threads::All);
//! let joy = Expression::Joy.weights().activations(0.8)?;
//! let eq = solve_equilibrium(&mut sim, &joy)?;
//! if !eq.converged {
//!     return Err(eq.failure_message(&model.params).into());
//! }
//! glb::write_glb(&model, &sim.state()?, joy.jaw(), None, "joy.glb".as_ref())?;
//! # Ok(())
//! # }
//! ```

pub mod error;
pub mod expressions;
pub mod render;

pub use myoface_au as au_detect;
pub use myoface_mlp as mlp;
pub use myoface_neck as neck;
pub use myoface_tissue as tissue;

pub use error::{Error, Result};
pub use myoface_tissue::gpu::GpuContext;
pub use myoface_tissue::{Activations, FaceModel, TissueError, TissueParams};
