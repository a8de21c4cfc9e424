//! The 26 bilateral muscle pairs of the face (Waters 1987 geometry, forces on the fascia nodes as
//! in Lee et al. 1995) and the 56-value activation vector.
//!
//! Each muscle is defined once, for the subject's left side (+x); the right side is its mirror.
//! Attachments are landmark ids (a centroid of several) plus an offset in millimetres, so they
//! survive subdivision. Forces are totals: a muscle's maximum force in newtons is spread over
//! the nodes of its zone of influence by weights that sum to one, so the face responds the
//! same way at every subdivision level.

use crate::error::{Result, TissueError};

/// Number of muscle pairs.
pub const MUSCLE_PAIRS: usize = 26;
/// Number of muscle activations (left then right of each pair).
pub const MUSCLE_COUNT: usize = 2 * MUSCLE_PAIRS;
/// Length of the activation vector: 52 muscles, jaw rotation, slide, twist, auxiliary.
pub const ACTIVATION_LEN: usize = MUSCLE_COUNT + 4;
/// Index of jaw rotation in the activation vector.
pub const JAW_ROTATION: usize = MUSCLE_COUNT;
/// Index of jaw slide (protrusion).
pub const JAW_SLIDE: usize = MUSCLE_COUNT + 1;
/// Index of jaw twist (lateral deviation).
pub const JAW_TWIST: usize = MUSCLE_COUNT + 2;
/// Index of the auxiliary value (carried, not used by the face).
pub const AUXILIARY: usize = MUSCLE_COUNT + 3;

/// Which bone an attachment is fixed to: the skull stays put, the mandible follows the jaw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bone {
    /// Cranium and maxilla.
    Skull,
    /// The lower jaw.
    Mandible,
}

/// A point given by landmarks: the centroid of their rest positions plus an offset, mm.
#[derive(Clone, Copy, Debug)]
pub struct Anchor {
    /// Landmark ids (left side).
    pub landmarks: &'static [u32],
    /// Offset added to the centroid, mm (left side; mirrored for the right).
    pub offset: [f32; 3],
}

const fn at(landmarks: &'static [u32], offset: [f32; 3]) -> Anchor {
    Anchor { landmarks, offset }
}

/// Which part of a sphincter's ellipse the muscle acts on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Half {
    /// All of it.
    Both,
    /// Above the major axis (upper lid, upper lip).
    Above,
    /// Below it.
    Below,
}

/// The geometry of one muscle.
#[derive(Clone, Copy, Debug)]
pub enum MuscleShape {
    /// A linear muscle (Waters 1987): nodes in a cone about the line from the bony origin to the
    /// insertion are pulled toward the origin, with angular fall-off `cos(theta / half_angle *
    /// pi/2)` and radial fall-off that peaks at the insertion and reaches zero `reach_mm` beyond
    /// it.
    Linear {
        /// Bony origin, the point the muscle pulls toward.
        origin: Anchor,
        /// Insertion in the soft tissue.
        insertion: Anchor,
        /// Half angle of the zone of influence, degrees.
        half_angle_deg: f32,
        /// How far beyond the insertion the zone reaches, mm.
        reach_mm: f32,
    },
    /// A sphincter: nodes in an elliptical ring about a centre are pulled toward it (or toward its
    /// major axis when `pull_major` is 0), with a pull that is constant until it comes within
    /// 1 mm of the target and then falls linearly, so that a lid can close completely.
    Sphincter {
        /// Centre of the ellipse.
        centre: Anchor,
        /// A point on the major axis, giving its direction.
        major_axis_toward: Anchor,
        /// Semi-axis along the major axis, mm.
        radius_major: f32,
        /// Semi-axis along the minor axis, mm.
        radius_minor: f32,
        /// Elliptical radius (in semi-axes) inside which the muscle does not act. 0 for a disc.
        inner: f32,
        /// Elliptical radius where the weight has fallen to zero (full weight up to 1).
        outer: f32,
        /// Part of the ellipse acted on.
        half: Half,
        /// Weight of the pull along the major axis, 0 to 1.
        pull_major: f32,
        /// Pull into the face (toward the teeth), relative to the in-plane pull.
        pull_inward: f32,
    },
}

/// One muscle pair of the table in the design.
#[derive(Clone, Copy, Debug)]
pub struct MuscleSpec {
    /// Snake-case name of the pair; the activations are `{name}_left` and `{name}_right`.
    pub name: &'static str,
    /// The FACS action units the muscle produces.
    pub action_units: &'static [u32],
    /// Geometry, left side.
    pub shape: MuscleShape,
    /// The bone the origin (or centre) moves with.
    pub bone: Bone,
    /// Maximum total force of one side, N.
    pub max_force: f32,
}

const fn linear(
    origin: Anchor,
    insertion: Anchor,
    half_angle_deg: f32,
    reach_mm: f32,
) -> MuscleShape {
    MuscleShape::Linear {
        origin,
        insertion,
        half_angle_deg,
        reach_mm,
    }
}

/// Left-eye centre (between the lid corners 263 and 362). The palpebral parts pull the lids to
/// lines 1 mm past this centre, so that the lids meet even though each pull fades out within
/// a millimetre of its line.
const EYE_CORNERS: &[u32] = &[263, 362];
const MOUTH_MIDDLE: &[u32] = &[13, 14];

/// The 26 muscle pairs in the order of the design's table.
///
/// A linear muscle pulls each node of its zone straight toward its origin point, so the origin
/// sets the line of action. Origins of the long muscles (frontalis, zygomaticus major) lie about
/// at the level of the skin, so that the pull at the insertion runs along the face rather than
/// into it; origins of short muscles whose zone could otherwise reach them (mentalis,
/// incisivus labii) lie beneath the bone or across the midline, where the pull direction of a
/// node is always defined. Forces are of the order of ten newtons: what the soft-tissue moduli
/// of [`crate::TissueParams`] need for displacements of a few millimetres (they were tuned by
/// the anatomy tests in `tests/anatomy.rs`, which state the displacements aimed at). Zygomaticus
/// major has 45 N, so that a full smile reads as one to a face detector (the renderer's tests);
/// 60 N made the GPU and CPU relaxations part, 85 N inverted elements. The brow lowerers
/// (corrugator 25.2 N, depressor supercilii 22.4 N, procerus 16.8 N) are twice, and orbicularis
/// oculi's orbital part (25 N) one and a half times, their first figures, so that anger's
/// lowered brows read to MediaPipe at 30 degrees of yaw. The upper lip's elevators are the
/// strongest: levator labii superioris 63 N, levator labii superioris alaeque nasi and
/// zygomaticus minor 33.6 N (4.5 and 3 times their first figures). At the first figures a full
/// AU10 lifted the upper lip 0.8 to 2.3 mm, too little to show the upper teeth, and MediaPipe's
/// mouthUpperUp rose by at most 0.03 in disgust; at these it lifts it 2.6 to 5.3 mm. Risorius has
/// 28 N, twice its first figure, so that fear's stretched lips read to a face detector with the
/// jaw open. A risorius of 28-56 N with platysma at 28-40 N, levator labii superioris at 35-50
/// N and the smile's at 60 N, all at once, turned muscle-layer elements at the mouth inside out
/// in the stability test.
pub const MUSCLES: [MuscleSpec; MUSCLE_PAIRS] = [
    MuscleSpec {
        name: "frontalis_medial",
        action_units: &[1],
        shape: linear(
            at(&[338], [-4.0, 35.0, -6.0]),
            at(&[336], [0.0, 2.0, 0.0]),
            22.0,
            14.0,
        ),
        bone: Bone::Skull,
        max_force: 30.8,
    },
    MuscleSpec {
        name: "frontalis_lateral",
        action_units: &[2],
        shape: linear(
            at(&[297], [5.0, 35.0, -6.0]),
            at(&[334], [0.0, 2.0, 0.0]),
            22.0,
            14.0,
        ),
        bone: Bone::Skull,
        max_force: 25.2,
    },
    MuscleSpec {
        name: "corrugator_supercilii",
        action_units: &[4],
        shape: linear(
            at(&[168], [7.0, 6.0, -8.0]),
            at(&[296], [0.0, 0.0, -2.0]),
            25.0,
            8.0,
        ),
        bone: Bone::Skull,
        max_force: 25.2,
    },
    MuscleSpec {
        name: "depressor_supercilii",
        action_units: &[4],
        shape: linear(
            at(&[6], [6.0, -2.0, -6.0]),
            at(&[285], [0.0, 0.0, -1.0]),
            20.0,
            8.0,
        ),
        bone: Bone::Skull,
        max_force: 22.4,
    },
    MuscleSpec {
        name: "procerus",
        action_units: &[4, 9],
        shape: linear(
            at(&[6], [3.0, -6.0, -5.0]),
            at(&[9], [4.0, 0.0, -1.0]),
            20.0,
            10.0,
        ),
        bone: Bone::Skull,
        max_force: 16.8,
    },
    MuscleSpec {
        name: "orbicularis_oculi_orbital",
        action_units: &[6],
        shape: MuscleShape::Sphincter {
            centre: at(EYE_CORNERS, [0.0, 0.0, 0.0]),
            major_axis_toward: at(&[263], [0.0, 0.0, 0.0]),
            radius_major: 24.0,
            radius_minor: 20.0,
            inner: 0.55,
            outer: 1.4,
            half: Half::Both,
            pull_major: 1.0,
            pull_inward: 0.0,
        },
        bone: Bone::Skull,
        max_force: 25.0,
    },
    MuscleSpec {
        name: "orbicularis_oculi_palpebral_upper",
        action_units: &[7, 45],
        shape: MuscleShape::Sphincter {
            centre: at(EYE_CORNERS, [0.0, -1.0, 0.0]),
            major_axis_toward: at(&[263], [0.0, 0.0, 0.0]),
            radius_major: 14.0,
            radius_minor: 9.0,
            inner: 0.0,
            outer: 1.3,
            half: Half::Above,
            pull_major: 0.0,
            pull_inward: 0.2,
        },
        bone: Bone::Skull,
        max_force: 14.0,
    },
    MuscleSpec {
        name: "orbicularis_oculi_palpebral_lower",
        action_units: &[7],
        shape: MuscleShape::Sphincter {
            centre: at(EYE_CORNERS, [0.0, 1.0, 0.0]),
            major_axis_toward: at(&[263], [0.0, 0.0, 0.0]),
            radius_major: 14.0,
            radius_minor: 7.0,
            inner: 0.0,
            outer: 1.3,
            half: Half::Below,
            pull_major: 0.0,
            pull_inward: 0.0,
        },
        bone: Bone::Skull,
        max_force: 12.0,
    },
    MuscleSpec {
        name: "levator_palpebrae_superioris",
        action_units: &[5],
        shape: linear(
            at(&[386], [0.0, 15.0, -12.0]),
            at(&[386], [0.0, 1.0, 0.0]),
            14.0,
            8.0,
        ),
        bone: Bone::Skull,
        max_force: 4.2,
    },
    MuscleSpec {
        name: "levator_labii_superioris_alaeque_nasi",
        action_units: &[9],
        shape: linear(
            at(&[464], [0.0, 4.0, -3.0]),
            at(&[460], [0.0, 0.0, -1.0]),
            16.0,
            8.0,
        ),
        bone: Bone::Skull,
        max_force: 33.6,
    },
    MuscleSpec {
        name: "nasalis",
        action_units: &[9],
        shape: linear(
            at(&[197], [4.0, 4.0, -4.0]),
            at(&[279], [0.0, -2.0, -1.0]),
            20.0,
            6.0,
        ),
        bone: Bone::Skull,
        max_force: 7.0,
    },
    MuscleSpec {
        name: "levator_labii_superioris",
        action_units: &[10],
        shape: linear(
            at(&[450], [0.0, -3.0, -6.0]),
            at(&[269], [0.0, 0.0, -1.0]),
            14.0,
            6.0,
        ),
        bone: Bone::Skull,
        max_force: 63.0,
    },
    MuscleSpec {
        name: "zygomaticus_minor",
        action_units: &[10, 11],
        shape: linear(
            at(&[347], [2.0, -2.0, -7.0]),
            at(&[270], [0.0, 0.0, -1.0]),
            14.0,
            6.0,
        ),
        bone: Bone::Skull,
        max_force: 33.6,
    },
    MuscleSpec {
        name: "zygomaticus_major",
        action_units: &[12],
        shape: linear(
            at(&[345], [0.0, -3.0, 8.0]),
            at(&[291], [2.0, 0.0, -2.0]),
            16.0,
            8.0,
        ),
        bone: Bone::Skull,
        max_force: 45.0,
    },
    MuscleSpec {
        name: "levator_anguli_oris",
        action_units: &[13],
        shape: linear(
            at(&[425], [-8.0, 0.0, -10.0]),
            at(&[291], [0.0, 0.0, -2.0]),
            16.0,
            6.0,
        ),
        bone: Bone::Skull,
        max_force: 9.8,
    },
    MuscleSpec {
        name: "risorius",
        action_units: &[20],
        // From the masseteric fascia level with the mouth corner (over landmark 435), so that
        // it draws the corner sideways; an origin above and behind the jaw angle (361) drew it
        // mostly back into the face.
        shape: linear(
            at(&[435], [-6.0, -2.0, 14.0]),
            at(&[291], [2.0, 0.0, -2.0]),
            14.0,
            6.0,
        ),
        bone: Bone::Skull,
        max_force: 28.0,
    },
    MuscleSpec {
        name: "buccinator",
        action_units: &[14],
        shape: linear(
            at(&[434], [8.0, 3.0, -20.0]),
            at(&[291], [1.0, 0.0, -3.0]),
            14.0,
            6.0,
        ),
        bone: Bone::Skull,
        max_force: 14.0,
    },
    MuscleSpec {
        name: "depressor_anguli_oris",
        action_units: &[15],
        shape: linear(
            at(&[378], [0.0, 5.0, 2.0]),
            at(&[291], [1.0, 0.0, -2.0]),
            16.0,
            8.0,
        ),
        bone: Bone::Mandible,
        max_force: 22.4,
    },
    MuscleSpec {
        name: "depressor_labii_inferioris",
        action_units: &[16, 25],
        shape: linear(
            at(&[400], [0.0, 8.0, 0.0]),
            at(&[405], [0.0, 0.0, -1.0]),
            16.0,
            6.0,
        ),
        bone: Bone::Mandible,
        max_force: 11.2,
    },
    MuscleSpec {
        name: "mentalis",
        action_units: &[17],
        shape: linear(
            at(&[18], [6.0, -2.0, -15.0]),
            at(&[199], [6.0, 0.0, -1.0]),
            25.0,
            6.0,
        ),
        bone: Bone::Mandible,
        max_force: 7.0,
    },
    MuscleSpec {
        name: "platysma",
        action_units: &[20],
        shape: linear(
            at(&[379], [5.0, -60.0, -10.0]),
            at(&[434], [0.0, 0.0, -2.0]),
            18.0,
            10.0,
        ),
        bone: Bone::Skull,
        max_force: 14.0,
    },
    MuscleSpec {
        name: "orbicularis_oris_peripheral_upper",
        action_units: &[23, 24],
        shape: MuscleShape::Sphincter {
            centre: at(MOUTH_MIDDLE, [0.0, 0.0, 0.0]),
            major_axis_toward: at(&[308], [0.0, 0.0, 0.0]),
            radius_major: 30.0,
            radius_minor: 16.0,
            inner: 0.0,
            outer: 1.3,
            half: Half::Above,
            pull_major: 1.0,
            pull_inward: 0.0,
        },
        bone: Bone::Skull,
        max_force: 11.2,
    },
    MuscleSpec {
        name: "orbicularis_oris_peripheral_lower",
        action_units: &[23, 24],
        shape: MuscleShape::Sphincter {
            centre: at(MOUTH_MIDDLE, [0.0, 0.0, 0.0]),
            major_axis_toward: at(&[308], [0.0, 0.0, 0.0]),
            radius_major: 30.0,
            radius_minor: 16.0,
            inner: 0.0,
            outer: 1.3,
            half: Half::Below,
            pull_major: 1.0,
            pull_inward: 0.0,
        },
        bone: Bone::Mandible,
        max_force: 11.2,
    },
    MuscleSpec {
        name: "orbicularis_oris_marginal_upper",
        action_units: &[22, 28],
        shape: MuscleShape::Sphincter {
            centre: at(MOUTH_MIDDLE, [0.0, 0.0, -4.0]),
            major_axis_toward: at(&[308], [0.0, 0.0, -4.0]),
            radius_major: 26.0,
            radius_minor: 9.0,
            inner: 0.0,
            outer: 1.3,
            half: Half::Above,
            pull_major: 0.6,
            pull_inward: 0.8,
        },
        bone: Bone::Skull,
        max_force: 8.4,
    },
    MuscleSpec {
        name: "orbicularis_oris_marginal_lower",
        action_units: &[22, 28],
        shape: MuscleShape::Sphincter {
            centre: at(MOUTH_MIDDLE, [0.0, 0.0, -4.0]),
            major_axis_toward: at(&[308], [0.0, 0.0, -4.0]),
            radius_major: 26.0,
            radius_minor: 9.0,
            inner: 0.0,
            outer: 1.3,
            half: Half::Below,
            pull_major: 0.6,
            pull_inward: 0.8,
        },
        bone: Bone::Mandible,
        max_force: 8.4,
    },
    MuscleSpec {
        name: "incisivus_labii",
        action_units: &[18],
        shape: linear(
            at(&[267], [-19.0, -9.0, -16.0]),
            at(&[291], [0.0, 0.0, -1.0]),
            16.0,
            6.0,
        ),
        bone: Bone::Skull,
        max_force: 2.8,
    },
];

/// The name of activation `i` of the 56-value vector.
pub fn activation_name(i: usize) -> Option<String> {
    match i {
        i if i < MUSCLE_COUNT => {
            let side = if i % 2 == 0 { "left" } else { "right" };
            Some(format!("{}_{side}", MUSCLES[i / 2].name))
        }
        JAW_ROTATION => Some("jaw_rotation".into()),
        JAW_SLIDE => Some("jaw_slide".into()),
        JAW_TWIST => Some("jaw_twist".into()),
        AUXILIARY => Some("auxiliary".into()),
        _ => None,
    }
}

/// All 56 names in order.
pub fn activation_names() -> Vec<String> {
    (0..ACTIVATION_LEN)
        .map(|i| activation_name(i).expect("in range"))
        .collect()
}

/// The 56-value activation vector: 52 muscle activations in [0, 1] (left then right of each
/// pair, in the design's table order), then jaw rotation in [0, 1] (0 closed, 1 fully open),
/// jaw slide and jaw twist in [0, 1] with 0.5 neutral (0 / 1: fully retruded / protruded, fully
/// to the right / left), and an auxiliary value that the face does not use.
///
/// Values are checked on construction: NaN or infinity is an error; finite values outside
/// [0, 1] are an error too, unless built with [`Activations::from_slice_clamped`], which clamps
/// them and says so in its result.
#[derive(Clone, Debug, PartialEq)]
pub struct Activations {
    values: [f32; ACTIVATION_LEN],
}

impl Default for Activations {
    fn default() -> Self {
        Self::neutral()
    }
}

impl Activations {
    /// All muscles relaxed, jaw closed and centred.
    pub fn neutral() -> Self {
        let mut values = [0.0; ACTIVATION_LEN];
        values[JAW_SLIDE] = 0.5;
        values[JAW_TWIST] = 0.5;
        Self { values }
    }

    /// Checks and wraps a 56-value slice.
    pub fn from_slice(values: &[f32]) -> Result<Self> {
        if values.len() != ACTIVATION_LEN {
            return Err(TissueError::InvalidActivations(format!(
                "{} values given, expected {ACTIVATION_LEN} (52 muscles, jaw rotation, jaw \
                 slide, jaw twist, auxiliary)",
                values.len()
            )));
        }
        let mut out = [0.0; ACTIVATION_LEN];
        for (i, &v) in values.iter().enumerate() {
            check_value(i, v)?;
            out[i] = v;
        }
        Ok(Self { values: out })
    }

    /// Like [`Activations::from_slice`] but clamps finite values into [0, 1]; returns how many
    /// were clamped. NaN and infinity are still errors.
    pub fn from_slice_clamped(values: &[f32]) -> Result<(Self, usize)> {
        if values.len() != ACTIVATION_LEN {
            return Self::from_slice(values).map(|a| (a, 0));
        }
        let mut clamped = 0;
        let mut out = [0.0; ACTIVATION_LEN];
        for (i, &v) in values.iter().enumerate() {
            if !v.is_finite() {
                check_value(i, v)?;
            }
            let c = v.clamp(0.0, 1.0);
            clamped += usize::from(c != v);
            out[i] = c;
        }
        Ok((Self { values: out }, clamped))
    }

    /// Sets a value by name: `{pair}_left`, `{pair}_right`, a pair name (both sides), or
    /// `jaw_rotation`, `jaw_slide`, `jaw_twist`, `auxiliary`.
    pub fn set(&mut self, name: &str, value: f32) -> Result<()> {
        let indices = Self::indices_of(name)?;
        for &i in &indices {
            check_value(i, value)?;
        }
        for i in indices {
            self.values[i] = value;
        }
        Ok(())
    }

    /// The vector indices a name refers to.
    pub fn indices_of(name: &str) -> Result<Vec<usize>> {
        if let Some(i) = (0..ACTIVATION_LEN).find(|&i| activation_name(i).as_deref() == Some(name))
        {
            return Ok(vec![i]);
        }
        if let Some(p) = MUSCLES.iter().position(|m| m.name == name) {
            return Ok(vec![2 * p, 2 * p + 1]);
        }
        let close: Vec<&str> = MUSCLES
            .iter()
            .map(|m| m.name)
            .filter(|n| n.contains(name) || name.contains(n))
            .collect();
        let hint = if close.is_empty() {
            "see `myoface sim --list-muscles`".to_string()
        } else {
            format!("did you mean {}?", close.join(", "))
        };
        Err(TissueError::InvalidActivations(format!(
            "unknown muscle or jaw control `{name}`: {hint}"
        )))
    }

    /// The 56 values.
    pub fn as_slice(&self) -> &[f32] {
        &self.values
    }

    /// Value `i`.
    ///
    /// # Panics
    ///
    /// If `i` is [`ACTIVATION_LEN`] or more.
    pub fn get(&self, i: usize) -> f32 {
        self.values[i]
    }

    /// The 52 muscle activations.
    pub fn muscles(&self) -> &[f32] {
        &self.values[..MUSCLE_COUNT]
    }

    /// The jaw pose this vector asks for.
    pub fn jaw(&self) -> crate::jaw::JawPose {
        crate::jaw::JawPose {
            rotation: self.values[JAW_ROTATION],
            slide: self.values[JAW_SLIDE],
            twist: self.values[JAW_TWIST],
        }
    }
}

fn check_value(i: usize, v: f32) -> Result<()> {
    let name = activation_name(i).unwrap_or_default();
    if !v.is_finite() {
        return Err(TissueError::InvalidActivations(format!(
            "{name} (index {i}) is {v}; every value must be a finite number in [0, 1]"
        )));
    }
    if !(0.0..=1.0).contains(&v) {
        return Err(TissueError::InvalidActivations(format!(
            "{name} (index {i}) is {v}, outside [0, 1]"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Design section 5's table of muscles, row by row, with the action units each produces
    /// (the lid raiser's "5 (its relaxation: 43, 45)" is AU 5: 43 and 45 are its absence).
    const DESIGN_TABLE: [(&str, &[u32]); MUSCLE_PAIRS] = [
        ("frontalis_medial", &[1]),
        ("frontalis_lateral", &[2]),
        ("corrugator_supercilii", &[4]),
        ("depressor_supercilii", &[4]),
        ("procerus", &[4, 9]),
        ("orbicularis_oculi_orbital", &[6]),
        ("orbicularis_oculi_palpebral_upper", &[7, 45]),
        ("orbicularis_oculi_palpebral_lower", &[7]),
        ("levator_palpebrae_superioris", &[5]),
        ("levator_labii_superioris_alaeque_nasi", &[9]),
        ("nasalis", &[9]),
        ("levator_labii_superioris", &[10]),
        ("zygomaticus_minor", &[10, 11]),
        ("zygomaticus_major", &[12]),
        ("levator_anguli_oris", &[13]),
        ("risorius", &[20]),
        ("buccinator", &[14]),
        ("depressor_anguli_oris", &[15]),
        ("depressor_labii_inferioris", &[16, 25]),
        ("mentalis", &[17]),
        ("platysma", &[20]),
        ("orbicularis_oris_peripheral_upper", &[23, 24]),
        ("orbicularis_oris_peripheral_lower", &[23, 24]),
        ("orbicularis_oris_marginal_upper", &[22, 28]),
        ("orbicularis_oris_marginal_lower", &[22, 28]),
        ("incisivus_labii", &[18]),
    ];

    #[test]
    fn the_muscles_are_the_design_tables_rows_in_order() {
        for (k, (spec, (name, aus))) in MUSCLES.iter().zip(DESIGN_TABLE).enumerate() {
            assert_eq!((spec.name, spec.action_units), (name, aus), "row {}", k + 1);
        }
    }

    #[test]
    fn the_activation_vector_is_left_then_right_of_each_pair_then_the_jaw() {
        let mut expected: Vec<String> = DESIGN_TABLE
            .iter()
            .flat_map(|(name, _)| [format!("{name}_left"), format!("{name}_right")])
            .collect();
        expected.extend(["jaw_rotation", "jaw_slide", "jaw_twist", "auxiliary"].map(String::from));
        assert_eq!(activation_names(), expected);
        // Each name sets its own slot and no other; a pair's name sets both of its sides.
        for (i, name) in expected.iter().enumerate() {
            let mut a = Activations::neutral();
            let before = a.as_slice().to_vec();
            a.set(name, 0.25).unwrap();
            for (j, (&v, &b)) in a.as_slice().iter().zip(&before).enumerate() {
                assert_eq!(v, if j == i { 0.25 } else { b }, "{name}: slot {j}");
            }
        }
        for (k, (name, _)) in DESIGN_TABLE.iter().enumerate() {
            assert_eq!(
                Activations::indices_of(name).unwrap(),
                vec![2 * k, 2 * k + 1]
            );
        }
    }
}
