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
//! - [`openface`]: per-frame AU records and OpenFace-style CSV files (written and read).
//!
//! - [`video`]: video frames through an `ffmpeg` subprocess; [`landmarker::FaceTracker`]
//!   carries faces from frame to frame.
//!
//! Still to come (see the issue "Read action units and head pose"): ARKit blendshape CSV files.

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
