//! # myoface-au
//!
//! Action units and head pose from photos and videos (design section 8). So far: the TFLite
//! reader and interpreter ([`tflite`]) that runs MediaPipe's FaceLandmarker networks
//! (`face_detector`, `face_landmarks_detector`, `face_blendshapes`), checked against LiteRT's
//! outputs. Face detection, landmarks in the image, blendshapes, head pose, AU estimation and
//! the OpenFace / ARKit CSV files are still to come (see the issue "Read action units and head
//! pose").

pub mod tflite;
