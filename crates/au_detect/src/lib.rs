//! # myoface-au
//!
//! Action units and head pose from photos and videos (design section 8): a TFLite reader and
//! interpreter running MediaPipe's FaceLandmarker networks, and OpenFace / ARKit CSV files.
//!
//! Not written yet: this crate holds its place in the workspace (see the issue "Read action
//! units and head pose"). It has no API so far.
