//! MediaPipe's FaceLandmarker pipeline, step for step, for a still image (and, in `FaceTracker`,
//! for a video's frames): the detector on the letterboxed image, weighted non-maximum suppression,
//! a rotated region per face (rotation from the eye keypoints, 1.5 times the box), the 478-landmark
//! network on that crop, its presence score, the projection back into the image, and the 52
//! blendshapes from 146 of the landmarks.
//!
//! Where MediaPipe's behaviour is an accident rather than a design (the landmark projection is
//! exact only for square regions; OpenCV rounds resampled pixels to 8 bits), it is followed, so
//! the results compare with MediaPipe's own.

use crate::detect::{self, Anchor, AnchorOptions, DecodeOptions, Detection};
use crate::frame::{Border, Frame, RotatedRect};
use crate::tflite::{Interpreter, Model, Tensor, TfliteError};

/// Settings of the landmarker.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkerOptions {
    /// Most faces reported, strongest detections first. Default 4.
    pub max_faces: usize,
    /// Detector confidence a face needs. Default 0.5.
    pub min_detection_confidence: f32,
    /// Landmark-network presence a face needs (strictly above). Default 0.5.
    pub min_presence_confidence: f32,
    /// Overlap above which detections merge. Default 0.5 (MediaPipe's face detector).
    pub min_suppression_iou: f32,
    /// Scale of the detection box to the landmark region. Default 1.5.
    pub region_scale: f32,
}

impl Default for LandmarkerOptions {
    fn default() -> Self {
        Self {
            max_faces: 4,
            min_detection_confidence: 0.5,
            min_presence_confidence: 0.5,
            min_suppression_iou: 0.5,
            region_scale: 1.5,
        }
    }
}

impl LandmarkerOptions {
    /// Each setting in its range: at least one face; confidences and the overlap in [0, 1]; a
    /// region scale finite and above 0. [`FaceLandmarker::detect`] checks them on every call,
    /// since the fields are public: with NaN confidences every comparison is false and every
    /// candidate passed, so a grey image gave four faces.
    pub fn validate(&self) -> Result<(), TfliteError> {
        let bad = |what: String| Err(TfliteError::Setting(what));
        if self.max_faces == 0 {
            return bad("max_faces 0: expected at least 1".into());
        }
        for (name, v) in [
            ("min_detection_confidence", self.min_detection_confidence),
            ("min_presence_confidence", self.min_presence_confidence),
            ("min_suppression_iou", self.min_suppression_iou),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(format!("{name} {v}: expected 0 to 1"));
            }
        }
        if !(self.region_scale.is_finite() && self.region_scale > 0.0) {
            return bad(format!(
                "region_scale {}: expected a finite scale above 0",
                self.region_scale
            ));
        }
        Ok(())
    }
}

/// A rectangle normalised to the image, rotated about its centre (radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormRect {
    /// Centre x, as a fraction of the image width.
    pub x: f32,
    /// Centre y, as a fraction of the image height.
    pub y: f32,
    /// Width, as a fraction of the image width.
    pub width: f32,
    /// Height, as a fraction of the image height.
    pub height: f32,
    /// Rotation.
    pub rotation: f32,
}

/// A face found in an image.
#[derive(Debug, Clone, PartialEq)]
pub struct Face {
    /// The detection (normalised to the image).
    pub detection: Detection,
    /// The region the landmarks were read in.
    pub region: NormRect,
    /// 478 landmarks: x and y as fractions of the image width and height, z in the scale of x.
    pub landmarks: Vec<[f32; 3]>,
    /// The landmark network's presence score in [0, 1].
    pub presence: f32,
    /// The 52 blendshape scores, in the order of [`BLENDSHAPE_NAMES`].
    pub blendshapes: [f32; 52],
}

/// The 52 blendshapes, in the network's output order (ARKit names and `_neutral`).
pub const BLENDSHAPE_NAMES: [&str; 52] = [
    "_neutral",
    "browDownLeft",
    "browDownRight",
    "browInnerUp",
    "browOuterUpLeft",
    "browOuterUpRight",
    "cheekPuff",
    "cheekSquintLeft",
    "cheekSquintRight",
    "eyeBlinkLeft",
    "eyeBlinkRight",
    "eyeLookDownLeft",
    "eyeLookDownRight",
    "eyeLookInLeft",
    "eyeLookInRight",
    "eyeLookOutLeft",
    "eyeLookOutRight",
    "eyeLookUpLeft",
    "eyeLookUpRight",
    "eyeSquintLeft",
    "eyeSquintRight",
    "eyeWideLeft",
    "eyeWideRight",
    "jawForward",
    "jawLeft",
    "jawOpen",
    "jawRight",
    "mouthClose",
    "mouthDimpleLeft",
    "mouthDimpleRight",
    "mouthFrownLeft",
    "mouthFrownRight",
    "mouthFunnel",
    "mouthLeft",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthPucker",
    "mouthRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
    "noseSneerLeft",
    "noseSneerRight",
];

/// The landmarks the blendshape network reads, in its input order.
pub const BLENDSHAPE_LANDMARKS: [usize; 146] = [
    0, 1, 4, 5, 6, 7, 8, 10, 13, 14, 17, 21, 33, 37, 39, 40, 46, 52, 53, 54, 55, 58, 61, 63, 65,
    66, 67, 70, 78, 80, 81, 82, 84, 87, 88, 91, 93, 95, 103, 105, 107, 109, 127, 132, 133, 136,
    144, 145, 146, 148, 149, 150, 152, 153, 154, 155, 157, 158, 159, 160, 161, 162, 163, 168, 172,
    173, 176, 178, 181, 185, 191, 195, 197, 234, 246, 249, 251, 263, 267, 269, 270, 276, 282, 283,
    284, 285, 288, 291, 293, 295, 296, 297, 300, 308, 310, 311, 312, 314, 317, 318, 321, 323, 324,
    332, 334, 336, 338, 356, 361, 362, 365, 373, 374, 375, 377, 378, 379, 380, 381, 382, 384, 385,
    386, 387, 388, 389, 390, 397, 398, 400, 402, 405, 409, 415, 454, 466, 468, 469, 470, 471, 472,
    473, 474, 475, 476, 477,
];

/// Number of landmarks.
pub const LANDMARK_COUNT: usize = 478;

/// The three networks and their settings.
#[derive(Debug, Clone)]
pub struct FaceLandmarker {
    detector: Interpreter,
    landmarks: Interpreter,
    blendshapes: Interpreter,
    anchors: Vec<Anchor>,
    /// Settings.
    pub options: LandmarkerOptions,
}

/// A frame's fields are public, so its bytes may not be its size's: an error, not a panic in
/// the crop.
fn check_frame(frame: &Frame) -> Result<(), TfliteError> {
    let want = frame
        .width
        .checked_mul(frame.height)
        .and_then(|n| n.checked_mul(3));
    if want != Some(frame.rgb.len()) {
        return Err(TfliteError::Shape(format!(
            "a frame of {} x {} pixels with {} bytes of RGB",
            frame.width,
            frame.height,
            frame.rgb.len()
        )));
    }
    Ok(())
}

fn one_output(outputs: &[Tensor], i: usize, what: &str) -> Result<Vec<f32>, TfliteError> {
    outputs
        .get(i)
        .ok_or_else(|| TfliteError::Shape(format!("{what}: missing output {i}")))?
        .as_f32()
        .map(<[f32]>::to_vec)
}

impl FaceLandmarker {
    /// From the three `.tflite` files of `face_landmarker.task`.
    pub fn new(
        detector: &[u8],
        landmarks: &[u8],
        blendshapes: &[u8],
        options: LandmarkerOptions,
    ) -> Result<Self, TfliteError> {
        Ok(Self {
            detector: Interpreter::new(Model::from_bytes(detector)?)?,
            landmarks: Interpreter::new(Model::from_bytes(landmarks)?)?,
            blendshapes: Interpreter::new(Model::from_bytes(blendshapes)?)?,
            anchors: detect::anchors(&AnchorOptions::default()),
            options,
        })
    }

    /// The faces in `frame`, strongest detection first.
    pub fn detect(&self, frame: &Frame) -> Result<Vec<Face>, TfliteError> {
        let mut faces = Vec::new();
        self.check_inputs(frame)?;
        for (d, region) in self.detect_regions_checked(frame)? {
            if let Some(face) = self.landmarks_in_checked(frame, d, region)? {
                faces.push(face);
            }
        }
        Ok(faces)
    }

    /// The detector's faces and their landmark regions, strongest first, at most
    /// [`LandmarkerOptions::max_faces`].
    pub fn detect_regions(&self, frame: &Frame) -> Result<Vec<(Detection, NormRect)>, TfliteError> {
        self.check_inputs(frame)?;
        self.detect_regions_checked(frame)
    }

    /// [`FaceLandmarker::detect_regions`] for a frame and settings already checked.
    fn detect_regions_checked(
        &self,
        frame: &Frame,
    ) -> Result<Vec<(Detection, NormRect)>, TfliteError> {
        let (w, h) = (frame.width as f32, frame.height as f32);
        // The whole image, padded to a centred square (the letterbox), at 128 x 128 in [-1, 1].
        let side = w.max(h);
        let full = RotatedRect {
            cx: w / 2.0,
            cy: h / 2.0,
            width: side,
            height: side,
            rotation: 0.0,
        };
        let input = frame.crop(&full, 128, 128, Border::Zero, [-1.0, 1.0]);
        let out = self
            .detector
            .run(&[Tensor::f32(vec![1, 128, 128, 3], input)])?;
        let (boxes, scores) = (
            one_output(&out, 0, "face detector")?,
            one_output(&out, 1, "face detector")?,
        );
        let decode = DecodeOptions {
            min_score: self.options.min_detection_confidence,
            min_suppression_iou: self.options.min_suppression_iou,
            ..Default::default()
        };
        let mut dets = detect::decode(&boxes, &scores, &self.anchors, &decode);
        dets = detect::weighted_nms(dets, decode.min_suppression_iou);
        dets.truncate(self.options.max_faces);
        let (sx, sy) = (side / w, side / h);
        Ok(dets
            .into_iter()
            .map(|d| {
                let d = unletterbox(&d, sx, sy);
                let region = region_of(&d, w, h, self.options.region_scale);
                (d, region)
            })
            .collect())
    }

    /// The checks of every entry point, once per frame: the settings (public fields) and the
    /// frame's size.
    fn check_inputs(&self, frame: &Frame) -> Result<(), TfliteError> {
        self.options.validate()?;
        check_frame(frame)
    }

    /// The landmark network on one region, then the blendshapes; `None` if no face is present.
    pub fn landmarks_in(
        &self,
        frame: &Frame,
        detection: Detection,
        r: NormRect,
    ) -> Result<Option<Face>, TfliteError> {
        self.check_inputs(frame)?;
        self.landmarks_in_checked(frame, detection, r)
    }

    /// [`FaceLandmarker::landmarks_in`] for a frame and settings already checked
    /// (`check_inputs`), as [`FaceLandmarker::detect`] and the tracker check them once a frame
    /// rather than once a face.
    fn landmarks_in_checked(
        &self,
        frame: &Frame,
        detection: Detection,
        r: NormRect,
    ) -> Result<Option<Face>, TfliteError> {
        let (w, h) = (frame.width as f32, frame.height as f32);
        let rect = RotatedRect {
            cx: r.x * w,
            cy: r.y * h,
            width: r.width * w,
            height: r.height * h,
            rotation: r.rotation,
        };
        if rect.width <= 0.0 || rect.height <= 0.0 {
            return Ok(None);
        }
        let input = frame.crop(&rect, 256, 256, Border::Replicate, [0.0, 1.0]);
        let out = self
            .landmarks
            .run(&[Tensor::f32(vec![1, 256, 256, 3], input)])?;
        let raw = one_output(&out, 0, "landmark network")?;
        let presence_logit = *one_output(&out, 1, "landmark network")?
            .first()
            .ok_or_else(|| TfliteError::Shape("landmark network: empty presence".into()))?;
        let presence = 1.0 / (1.0 + (-presence_logit).exp());
        if presence <= self.options.min_presence_confidence {
            return Ok(None);
        }
        if raw.len() < LANDMARK_COUNT * 3 {
            return Err(TfliteError::Shape(format!(
                "landmark network gave {} values",
                raw.len()
            )));
        }
        let (s, c) = r.rotation.sin_cos();
        let landmarks: Vec<[f32; 3]> = raw
            .chunks_exact(3)
            .take(LANDMARK_COUNT)
            .map(|p| {
                let (x, y) = (p[0] / 256.0 - 0.5, p[1] / 256.0 - 0.5);
                [
                    (c * x - s * y) * r.width + r.x,
                    (s * x + c * y) * r.height + r.y,
                    p[2] / 256.0 * r.width,
                ]
            })
            .collect();
        let subset: Vec<f32> = BLENDSHAPE_LANDMARKS
            .iter()
            .flat_map(|&i| [landmarks[i][0] * w, landmarks[i][1] * h])
            .collect();
        let out = self
            .blendshapes
            .run(&[Tensor::f32(vec![1, 146, 2], subset)])?;
        let scores = one_output(&out, 0, "blendshape network")?;
        if scores.len() != 52 {
            return Err(TfliteError::Shape(format!(
                "blendshape network gave {} scores",
                scores.len()
            )));
        }
        Ok(Some(Face {
            detection,
            region: r,
            landmarks,
            presence,
            blendshapes: std::array::from_fn(|i| scores[i]),
        }))
    }
}

/// A detection in letterboxed-tensor coordinates, in image coordinates (the tensor covered a
/// centred square `sx` image widths wide and `sy` heights tall).
fn unletterbox(d: &Detection, sx: f32, sy: f32) -> Detection {
    let px = |x: f32| 0.5 + (x - 0.5) * sx;
    let py = |y: f32| 0.5 + (y - 0.5) * sy;
    let (x0, y0) = (px(d.xmin), py(d.ymin));
    let (x1, y1) = (px(d.xmin + d.width), py(d.ymin + d.height));
    Detection {
        xmin: x0,
        ymin: y0,
        width: x1 - x0,
        height: y1 - y0,
        keypoints: d.keypoints.map(|[x, y]| [px(x), py(y)]),
        score: d.score,
    }
}

/// The landmark region of a detection: the box centre, rotated so the eyes are level, 1.5 times
/// the box.
fn region_of(d: &Detection, w: f32, h: f32, scale: f32) -> NormRect {
    let [x0, y0] = [d.keypoints[0][0] * w, d.keypoints[0][1] * h];
    let [x1, y1] = [d.keypoints[1][0] * w, d.keypoints[1][1] * h];
    let angle = -(-(y1 - y0)).atan2(x1 - x0);
    let tau = std::f32::consts::TAU;
    let rotation = angle - tau * ((angle + std::f32::consts::PI) / tau).floor();
    NormRect {
        x: d.xmin + d.width / 2.0,
        y: d.ymin + d.height / 2.0,
        width: d.width * scale,
        height: d.height * scale,
        rotation,
    }
}

/// The region to look for a face in the next video frame, from this frame's landmarks
/// (MediaPipe's tracking path): the landmarks' bounding box, rotated so the outer eye corners
/// (33 and 263) are level, made square in pixels and scaled by `scale`.
pub fn region_from_landmarks(landmarks: &[[f32; 3]], w: f32, h: f32, scale: f32) -> NormRect {
    let (mut x0, mut y0, mut x1, mut y1) = (
        f32::INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NEG_INFINITY,
    );
    for p in landmarks {
        x0 = x0.min(p[0]);
        y0 = y0.min(p[1]);
        x1 = x1.max(p[0]);
        y1 = y1.max(p[1]);
    }
    let [ax, ay] = [landmarks[33][0] * w, landmarks[33][1] * h];
    let [bx, by] = [landmarks[263][0] * w, landmarks[263][1] * h];
    let angle = -(-(by - ay)).atan2(bx - ax);
    let tau = std::f32::consts::TAU;
    let rotation = angle - tau * ((angle + std::f32::consts::PI) / tau).floor();
    let long = ((x1 - x0) * w).max((y1 - y0) * h);
    NormRect {
        x: (x0 + x1) / 2.0,
        y: (y0 + y1) / 2.0,
        width: long / w * scale,
        height: long / h * scale,
        rotation,
    }
}

/// Overlap of two regions as axis-aligned boxes (rotation ignored, as MediaPipe's association
/// does).
pub fn region_iou(a: &NormRect, b: &NormRect) -> f32 {
    let (ax0, ay0, ax1, ay1) = (
        a.x - a.width / 2.0,
        a.y - a.height / 2.0,
        a.x + a.width / 2.0,
        a.y + a.height / 2.0,
    );
    let (bx0, by0, bx1, by1) = (
        b.x - b.width / 2.0,
        b.y - b.height / 2.0,
        b.x + b.width / 2.0,
        b.y + b.height / 2.0,
    );
    let iw = (ax1.min(bx1) - ax0.max(bx0)).max(0.0);
    let ih = (ay1.min(by1) - ay0.max(by0)).max(0.0);
    let inter = iw * ih;
    let union = a.width * a.height + b.width * b.height - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// The landmarker over the frames of a video: each frame's detections, plus the regions
/// tracked from the previous frame's landmarks where no detection overlaps them by more than
/// [`FaceTracker::min_tracking_iou`] (MediaPipe's association of the two). While as many faces
/// as [`LandmarkerOptions::max_faces`] are tracked, the detector is not run; a face whose
/// presence drops is no longer tracked, and the detector looks for it again.
///
/// Each face carries a track number ([`FaceTracker::next_tracked`]), so that a person keeps theirs from
/// frame to frame: a tracked face keeps its number, a detection that replaces a tracked region
/// takes that region's, and a new face takes the next unused one (from 0). Two faces whose
/// landmarks' regions overlap by more than `min_tracking_iou` are one face read twice (a
/// tracked region and a detection of the same face that overlap less than that), and only the
/// one with the older track is kept.
#[derive(Debug, Clone)]
pub struct FaceTracker {
    /// Overlap above which a detection replaces a tracked region, in [0, 1). Default 0.5.
    /// [`FaceTracker::next`] refuses NaN and values outside: at 1 or above no detection
    /// would ever replace a tracked region, and each frame's detection of a tracked face
    /// would be reported beside it as a second face.
    pub min_tracking_iou: f32,
    /// The last frame's faces' track numbers and regions from their landmarks.
    previous: Vec<(u32, NormRect)>,
    next_id: u32,
}

impl Default for FaceTracker {
    fn default() -> Self {
        Self {
            min_tracking_iou: 0.5,
            previous: Vec::new(),
            next_id: 0,
        }
    }
}

impl FaceTracker {
    /// The faces of the next frame, in the order of their track numbers.
    pub fn next(&mut self, lm: &FaceLandmarker, frame: &Frame) -> Result<Vec<Face>, TfliteError> {
        Ok(self
            .next_tracked(lm, frame)?
            .into_iter()
            .map(|(_, f)| f)
            .collect())
    }

    /// [`FaceTracker::next`] with each face's track number.
    pub fn next_tracked(
        &mut self,
        lm: &FaceLandmarker,
        frame: &Frame,
    ) -> Result<Vec<(u32, Face)>, TfliteError> {
        let min_iou = self.min_tracking_iou;
        if !(0.0..1.0).contains(&min_iou) {
            return Err(TfliteError::Setting(format!(
                "min_tracking_iou {min_iou} is not in [0, 1)"
            )));
        }
        lm.check_inputs(frame)?;
        let (w, h) = (frame.width as f32, frame.height as f32);
        // As MediaPipe: the detector is skipped while as many faces as wanted are tracked.
        let found = if self.previous.len() >= lm.options.max_faces {
            Vec::new()
        } else {
            lm.detect_regions_checked(frame)?
        };
        let mut regions: Vec<(Option<u32>, Option<Detection>, NormRect)> = Vec::new();
        for (id, prev) in &self.previous {
            if !found.iter().any(|(_, r)| region_iou(prev, r) > min_iou) {
                regions.push((Some(*id), None, *prev));
            }
        }
        for (d, r) in found {
            // The tracked region this detection replaces, if one is left for it.
            let replaced = self
                .previous
                .iter()
                .filter(|(id, p)| {
                    region_iou(p, &r) > min_iou && !regions.iter().any(|(i, ..)| *i == Some(*id))
                })
                .max_by(|a, b| region_iou(&a.1, &r).total_cmp(&region_iou(&b.1, &r)))
                .map(|(id, _)| *id);
            regions.push((replaced, Some(d), r));
        }
        // Known faces first (their tracks in order), then new ones by score: the faces kept
        // when there are more than `max_faces` are the ones already followed.
        regions.sort_by_key(|(id, ..)| id.map_or(u64::MAX, u64::from));
        let mut kept: Vec<(Option<u32>, Face, NormRect)> = Vec::new();
        for (id, d, r) in regions {
            if kept.len() == lm.options.max_faces {
                break;
            }
            let d = d.unwrap_or(Detection {
                xmin: r.x - r.width / 2.0,
                ymin: r.y - r.height / 2.0,
                width: r.width,
                height: r.height,
                keypoints: [[r.x, r.y]; 6],
                score: 1.0,
            });
            let Some(face) = lm.landmarks_in_checked(frame, d, r)? else {
                continue;
            };
            let next = region_from_landmarks(&face.landmarks, w, h, lm.options.region_scale);
            // One face read twice: the one kept before it (an older track) stays, and the
            // place is left for another face.
            if !kept.iter().any(|k| region_iou(&k.2, &next) > min_iou) {
                kept.push((id, face, next));
            }
        }
        let tracked: Vec<(u32, Face, NormRect)> = kept
            .into_iter()
            .map(|(id, face, next)| {
                let id = id.unwrap_or_else(|| {
                    self.next_id += 1;
                    self.next_id - 1
                });
                (id, face, next)
            })
            .collect();
        self.previous = tracked.iter().map(|(id, _, r)| (*id, *r)).collect();
        Ok(tracked.into_iter().map(|(id, f, _)| (id, f)).collect())
    }
}
