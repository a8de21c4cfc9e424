//! # myoface-mlp
//!
//! The AU-to-muscle network of design section 7 (17 -> 4 x 100 ReLU -> 56), its hand-written
//! inference, its trainer and its safetensors weight files.
//!
//! Not written yet: this crate holds its place in the workspace (see the issue "The
//! AU-to-muscle network"). It has no API so far.
