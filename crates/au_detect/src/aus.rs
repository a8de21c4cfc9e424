//! Action-unit intensities on OpenFace's 0-5 scale from a face's blendshapes and landmarks.
//!
//! The mapping (design section 8): each AU is the blendshape (or the mean of the left and right
//! blendshapes) that describes the same movement, times 5; AU25 (lips part) is read from the
//! landmarks, the gap between the inner lips (landmarks 13 and 14) over the distance between
//! the pupils (468 and 473), with a gap of 0.6 of that distance (a mouth wide open) as intensity
//! 5. An AU is present (`_c` = 1) from intensity 1 up.
//!
//! Two movements are told apart by the smile, `g = clamp((smile - 0.2) / 0.3, 0, 1)` with `smile`
//! the mean of mouthSmileLeft/Right: in a smile the narrowing of the eyes (eyeSquint) is the
//! cheek raiser pushing the lower lids up (AU06), otherwise it is the lids tightening (AU07); and
//! the rise of the upper lip (mouthUpperUp) is the corners' pull (AU12), not the upper-lip
//! raiser (AU10). So AU06 = 5 max(cheekSquint, g eyeSquint), AU07 = 5 (1 - g) eyeSquint,
//! AU10 = 5 (1 - g) mouthUpperUp. (MediaPipe's cheekSquint itself stays near 0 in smiles: 0.00 on
//! `pyfeat/single_face.jpg`, whose eyeSquint is 0.49.) These choices were made looking at the
//! real photos of the tests (a smile, a surprised and an angry face).
//!
//! | AU | movement | from |
//! |---|---|---|
//! | AU01 | inner brow raiser | browInnerUp |
//! | AU02 | outer brow raiser | browOuterUp L/R |
//! | AU04 | brow lowerer | browDown L/R |
//! | AU05 | upper lid raiser | eyeWide L/R |
//! | AU06 | cheek raiser | cheekSquint L/R, or eyeSquint in a smile |
//! | AU07 | lid tightener | eyeSquint L/R outside a smile |
//! | AU09 | nose wrinkler | noseSneer L/R |
//! | AU10 | upper lip raiser | mouthUpperUp L/R outside a smile |
//! | AU12 | lip corner puller | mouthSmile L/R |
//! | AU14 | dimpler | mouthDimple L/R |
//! | AU15 | lip corner depressor | mouthFrown L/R |
//! | AU17 | chin raiser | mouthShrugLower |
//! | AU20 | lip stretcher | mouthStretch L/R |
//! | AU23 | lip tightener | mouthPress L/R |
//! | AU25 | lips part | inner-lip gap (landmarks) |
//! | AU26 | jaw drop | jawOpen |
//! | AU45 | blink | eyeBlink L/R |

use crate::landmarker::{BLENDSHAPE_NAMES, Face};

/// The 17 AUs, in the order of OpenFace's intensity columns.
pub const AU_NAMES: [&str; 17] = [
    "AU01", "AU02", "AU04", "AU05", "AU06", "AU07", "AU09", "AU10", "AU12", "AU14", "AU15", "AU17",
    "AU20", "AU23", "AU25", "AU26", "AU45",
];

/// Intensity at which an AU counts as present.
pub const PRESENCE_THRESHOLD: f32 = 1.0;

/// Inner-lip gap, as a fraction of the inter-pupil distance, that reads as AU25 at intensity 5.
pub const FULL_LIP_GAP: f32 = 0.6;

/// The blendshapes each AU averages (none for AU25).
const SOURCES: [&[&str]; 17] = [
    &["browInnerUp"],
    &["browOuterUpLeft", "browOuterUpRight"],
    &["browDownLeft", "browDownRight"],
    &["eyeWideLeft", "eyeWideRight"],
    &["cheekSquintLeft", "cheekSquintRight"],
    &["eyeSquintLeft", "eyeSquintRight"],
    &["noseSneerLeft", "noseSneerRight"],
    &["mouthUpperUpLeft", "mouthUpperUpRight"],
    &["mouthSmileLeft", "mouthSmileRight"],
    &["mouthDimpleLeft", "mouthDimpleRight"],
    &["mouthFrownLeft", "mouthFrownRight"],
    &["mouthShrugLower"],
    &["mouthStretchLeft", "mouthStretchRight"],
    &["mouthPressLeft", "mouthPressRight"],
    &[],
    &["jawOpen"],
    &["eyeBlinkLeft", "eyeBlinkRight"],
];

/// AU intensities of a face, 0 to 5, in [`AU_NAMES`] order. `width` and `height` are the image's
/// (landmarks are normalised to it).
///
/// # Panics
///
/// If the face has fewer than the landmarker's 478 landmarks (the irises' centres, 468 and
/// 473, set the scale).
pub fn intensities(face: &Face, width: f32, height: f32) -> [f32; 17] {
    assert!(
        face.landmarks.len() >= 478,
        "a face of {} landmarks; the landmarker gives 478",
        face.landmarks.len()
    );
    let px = |i: usize| [face.landmarks[i][0] * width, face.landmarks[i][1] * height];
    let dist = |a: [f32; 2], b: [f32; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let iod = dist(px(468), px(473)).max(1e-6);
    from_blendshapes(&face.blendshapes, Some(dist(px(13), px(14)) / iod))
}

/// AU intensities from blendshapes alone (in [`BLENDSHAPE_NAMES`] order) and, when known, the
/// inner-lip gap over the inter-pupil distance. Without the gap (ARKit files), AU25 is read as
/// `jawOpen - mouthClose` (the jaw open with the lips not held together), times 5. A NaN score
/// (or gap) gives NaN for the AUs read from it: the landmarker's scores are never NaN, and a
/// file's are checked where it is read.
pub fn from_blendshapes(blendshapes: &[f32; 52], lip_gap_over_iod: Option<f32>) -> [f32; 17] {
    let score = |name: &str| {
        let i = BLENDSHAPE_NAMES
            .iter()
            .position(|n| *n == name)
            .expect("known blendshape");
        blendshapes[i]
    };
    let mean =
        |k: usize| SOURCES[k].iter().map(|n| score(n)).sum::<f32>() / SOURCES[k].len() as f32;
    let smile = mean(8);
    let g = ((smile - 0.2) / 0.3).clamp(0.0, 1.0);
    let eye_squint = mean(5);
    std::array::from_fn(|k| {
        let v = if k == 4 {
            mean(4).max(g * eye_squint)
        } else if k == 5 {
            (1.0 - g) * eye_squint
        } else if k == 7 {
            (1.0 - g) * mean(7)
        } else if SOURCES[k].is_empty() {
            match lip_gap_over_iod {
                Some(gap) => gap / FULL_LIP_GAP,
                None => score("jawOpen") - score("mouthClose"),
            }
        } else {
            mean(k)
        };
        (5.0 * v).clamp(0.0, 5.0)
    })
}

/// Presence flags: 1 where the intensity is at least [`PRESENCE_THRESHOLD`].
pub fn presence(intensity: &[f32; 17]) -> [u8; 17] {
    intensity.map(|v| u8::from(v >= PRESENCE_THRESHOLD))
}
