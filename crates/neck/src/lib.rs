//! # myoface-neck
//!
//! The head-neck complex of design section 6: the skull on C1 to C7 over a fixed T1, 72
//! Hill-type muscles, a voluntary controller at 25 Hz and a reflex controller at 4 kHz.
//!
//! Not written yet: this crate holds its place in the workspace (see the issue "The head-neck
//! complex"). It has no API so far; nothing here pretends to simulate a neck.
