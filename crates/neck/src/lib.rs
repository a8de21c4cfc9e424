//! # myoface-neck
//!
//! The head-neck complex of design section 6: the skull on C1 to C7 over a fixed T1, eight
//! joints of three rotational degrees of freedom with passive stiffness, damping and limits,
//! gravity, and 72 Hill-type muscles, after Lee and Terzopoulos, "Heads Up!" (2006), with the
//! figures of the OpenSim model of Mortensen, Vasavada and Merryweather (2018).
//!
//! - [`data`]: the model's figures (`data/neck_model.json`), converted once from the osim file
//!   by [`osim::convert`] (`cargo run --release -p myoface-neck --example convert_osim`).
//! - [`multibody`]: reduced-coordinate dynamics, the articulated-body algorithm, with the
//!   composite-rigid-body mass matrix as a second method.
//! - [`spatial`]: the 6D vector algebra underneath.
//! - [`muscle`]: the Hill-type muscle-tendon unit and its curves.
//! - [`paths`]: the muscle paths' lengths, speeds and pull on the bodies, every step, on
//!   vector lanes.
//! - [`plant`]: the physical neck (bodies, passive joints, muscles) stepped at 4 kHz; its
//!   joints' passive torques on vector lanes in a private module, `passive`.
//! - [`control`]: the voluntary (25 Hz) and reflex (4 kHz) controllers.
//! - [`sim`]: the two together ([`sim::Neck`]), with samples for traces.

// Loops over joint indices mirror the algorithms' notation (Featherstone's `for i = 1 to n`).
#![allow(clippy::needless_range_loop)]

pub mod control;
pub mod data;
pub mod multibody;
pub mod muscle;
pub mod osim;
mod passive;
pub mod paths;
pub mod plant;
pub mod sim;
pub mod spatial;
mod vector;

/// An error of the neck crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NeckError {
    /// The osim file could not be converted.
    #[error("osim conversion: {0}")]
    Osim(String),
    /// The model data is invalid.
    #[error("neck model: {0}")]
    Model(String),
    /// A target or parameter is invalid.
    #[error("{0}")]
    Invalid(String),
}
