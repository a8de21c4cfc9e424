//! # myoface-au
//!
//! Action units and head pose from photos and videos (design section 8). So far:
//! - [`tflite`]: the TFLite reader and interpreter that runs MediaPipe's FaceLandmarker networks
//!   (`face_detector`, `face_landmarks_detector`, `face_blendshapes`), checked against LiteRT's
//!   outputs;
//! - [`frame`]: images and rotated crops resampled as MediaPipe does;
//! - [`detect`]: BlazeFace anchors, decoding and weighted non-maximum suppression;
//! - [`landmarker`]: the still-image pipeline from detections to 478 landmarks and 52
//!   blendshapes per face.
//!
//! - [`aus`]: the 17 AU intensities and presence flags from blendshapes and landmarks;
//! - [`pose`]: head pose by MediaPipe's geometry pipeline (weighted Procrustes of the canonical
//!   face), reported like OpenFace;
//! - [`openface`]: per-frame AU records, OpenFace-style CSV files (written and read) and ARKit
//!   blendshape CSV files (Live Link Face; read).
//!
//! - [`video`]: video frames through an `ffmpeg` subprocess; [`landmarker::FaceTracker`]
//!   carries faces from frame to frame.

// Index loops over matrix rows and columns mirror the formulas they implement.
#![allow(clippy::needless_range_loop)]

pub mod aus;
pub mod detect;
pub mod frame;
pub mod landmarker;
pub mod openface;
pub mod pose;
pub mod tflite;
pub mod video;
