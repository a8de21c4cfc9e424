//! # myoface
//!
//! Transfers facial expressions onto a biomechanical face: this is the embeddable library that
//! ties the component crates together. It offers the simulated face ([`tissue`], re-exported
//! from `myoface-tissue`) on the shared GPU context ([`GpuContext`]), the renderer that draws it
//! ([`render`]), the six basic expressions as muscle weight sets ([`expressions`]), the
//! AU-to-muscle network ([`mlp`], from `myoface-mlp`; its trainer with this crate's `train`
//! feature), the neuromuscular neck ([`neck`], from `myoface-neck`) and the AU detector
//! ([`au_detect`], from `myoface-au`).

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
