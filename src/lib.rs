//! # myoface
//!
//! Transfers facial expressions onto a biomechanical face: this is the embeddable library that
//! ties the component crates together. Today it offers the simulated face
//! ([`tissue`], re-exported from `myoface-tissue`) on the shared GPU context ([`GpuContext`]) and
//! the AU-to-muscle network ([`mlp`], from `myoface-mlp`; its trainer with this crate's `train`
//! feature) and the neuromuscular neck ([`neck`], from `myoface-neck`); the AU detector and the
//! renderer join it as their issues land (see `README.md`).

pub use myoface_au as au_detect;
pub use myoface_mlp as mlp;
pub use myoface_neck as neck;
pub use myoface_tissue as tissue;

pub use myoface_tissue::gpu::GpuContext;
pub use myoface_tissue::{Activations, FaceModel, TissueError, TissueParams};
