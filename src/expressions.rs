//! The six basic expressions as muscle weight sets `W_e` (design section 5), kept as data files
//! in `data/expressions/*.json` and compiled in. An expression at intensity `s` in [0, 1] sets
//! each listed activation to `w * s` and the jaw's opening to `jaw_rotation * s`; the jaw's
//! slide and twist stay neutral (0.5). The weights were tuned by rendering the expressions and
//! reading them back with the AU detector (see `tests/render_faces.rs`).
//!
//! A file: `{"expression": "joy", "action_units": [6, 12], "muscles": {"zygomaticus_major":
//! 1.0, ...}, "jaw_rotation": 0.15}`. Muscle names are those of
//! [`myoface_tissue::muscles::activation_names`] or a pair's name for both sides, applied in the
//! file's order (so `{"zygomaticus_major": 0.2, "zygomaticus_major_left": 0.9}` sets the left
//! side to 0.9); a name given twice is an error, where JSON readers keep the last silently.

use std::path::Path;

use myoface_tissue::Activations;

use crate::error::{Error, Result};

/// The six basic expressions (Ekman).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Expression {
    /// AU 6 + 12.
    Joy,
    /// AU 1 + 4 + 15.
    Sadness,
    /// AU 1 + 2 + 5 + 26: the frontalis and the lid raiser at 0.6, the jaw dropped to 0.25 of
    /// its range. MediaPipe reads this face's brow raise and opened jaw as smaller than the
    /// model's, and most at yaw +30, where it puts the near side's jaw line and the chin lower
    /// and further round: with the frontalis and the lid raiser at 1.0 and the jaw at 0.4 its
    /// landmarks lay 3.48% of the IOD from the model's there (2.01% from the front, 2.77% at
    /// -30). With these weights (and the jaw's glide of [`myoface_tissue::jaw::JawGeometry`])
    /// 2.76%, 1.93% and 2.41%; it reads jawOpen 0.22 at +30, 0.32 at -30 and 0.37 from the
    /// front (goal 0.2), and browInnerUp 0.48 to 0.69 (goal 0.4). With a pure hinge at the
    /// condyles and the jaw at 0.2 it read jawOpen 0.14 at +30.
    Surprise,
    /// AU 1 + 2 + 4 + 5 + 7 + 20 + 26. Besides the muscles of those units, the weight set pulls
    /// depressor labii inferioris (the lower lip follows the dropping jaw) and buccinator (AU
    /// 14), whose sideways pull on the mouth corners adds to risorius and platysma. The jaw opens
    /// to 0.1: at 0.8 the lips, stretched open, drew the mouth corners 1 mm inward whatever the
    /// lip stretchers did, and the detectors read no mouthStretch once the head shell's jaw line
    /// followed the jaw (what they had read before was that line, left standing in front of the
    /// opened face); at 0.4 the corners moved 2.5 mm outward and mouthStretch rose, until the
    /// head shell met the face along its surface (5b1b602), after which MediaPipe read it below
    /// +0.05 at yaw -30 and 0; at 0.25 the mouth stretches wider and opens less. At 0.15, with
    /// the hinge of then, MediaPipe read mouthStretch rise +0.158, +0.143 and +0.079 at yaw
    /// -30, 0 and +30 (at 0.25: +0.107, +0.077 and +0.085), and its landmarks of the fear
    /// renders lay nearer the model's: the mean over the 21 detector renders fell from 3.10% to
    /// 3.06%. With a lower hinge (the jaw's glide of today moves it the same way), at 0.15 it
    /// read +0.144, +0.114 and +0.080, and the blendshape network on the model's own landmarks
    /// read mouthStretch rise +0.049 from the front (goal +0.05); at 0.1 (the weight now)
    /// MediaPipe reads +0.129, +0.103 and +0.092, and its landmarks lie 2.72, 2.01 and 2.40% of
    /// the IOD from the model's.
    Fear,
    /// AU 4 + 5 + 7 + 23: the brows drawn down and together, the upper lid raised (levator
    /// palpebrae superioris) against the lids' tightening, so that the eyes glare. Without the
    /// lid raiser and with the upper lid's orbicularis at 0.7 the eyes closed to slits, which
    /// MediaPipe read 3.0 to 4.4% of the IOD off the model's landmarks; with it, and the upper
    /// lid's orbicularis at 0.3, 2.6 to 3.7%. The brow lowerers (corrugator, depressor
    /// supercilii, procerus) pull at 0.7: at 1.0 the inner brows came down about 8 mm where
    /// MediaPipe read 3 to 4, and its landmarks lay 2.36, 2.90 and 3.26% of the IOD from the
    /// model's at yaw 0, +30 and -30; at 0.7 2.04, 2.77 and 2.87%, with browDown rising +0.072
    /// to +0.104 (goal +0.05). At 0.5 it rose only +0.040 to +0.053 at -30. Since the solver's
    /// stop also holds the nodes' moves ([`myoface_tissue::TissueParams::move_tolerance_mm`]),
    /// 2.02, 2.74 and 2.85%, and browDown +0.068 to +0.104.
    Anger,
    /// AU 9 + 10 + 15 + 17 (design section 5), and AU 16 (depressor labii inferioris), which the
    /// common table of the basic emotions' units (EMFACS, as the FACS article on Wikipedia gives
    /// it) lists for disgust with 9 and 15: the lower lip drops as the upper lip rises, so the
    /// upper teeth show. Mentalis (AU 17), which lifts the lower lip against it, pulls at
    /// 0.3, and orbicularis oculi's orbital part (AU 6, not one of disgust's units) not at all.
    /// With AU 17 at 0.6, AU 6 at 0.4 and no AU 16, MediaPipe read mouthUpperUp at yaw +30 only
    /// +0.03 above neutral. Levator labii superioris alaeque nasi pulls at 0.6 and nasalis not at
    /// all: with both at 1.0 the nose's sides and the upper lip rose 8 to 9% of the IOD above
    /// where MediaPipe read them, and its landmarks lay 2.97, 2.62 and 3.15% from the model's at
    /// yaw 0, +30 and -30; then 2.75, 2.34 and 2.90%, and mouthUpperUp rose +0.066 at +30
    /// (+0.065 before; +0.05 is the goal). Since the solver's stop also holds the nodes' moves,
    /// 2.78, 2.32 and 2.89%, and mouthUpperUp rises +0.057 at +30. The margin is small:
    /// nasalis 0.3 to 1.0 with the alaeque nasi part at 0.6 read +0.050 to +0.058 there, the
    /// alaeque nasi part 0.8 with nasalis 1.0 +0.049, levator labii superioris 0.8 or zygomaticus
    /// minor 0.7 (with nasalis 0.3) +0.053 and +0.052.
    Disgust,
}

impl Expression {
    /// All six, in the order of the contact sheet.
    pub const ALL: [Expression; 6] = [
        Self::Joy,
        Self::Sadness,
        Self::Surprise,
        Self::Fear,
        Self::Anger,
        Self::Disgust,
    ];

    /// Lower-case name, as on the command line and in the file.
    pub fn name(self) -> &'static str {
        match self {
            Self::Joy => "joy",
            Self::Sadness => "sadness",
            Self::Surprise => "surprise",
            Self::Fear => "fear",
            Self::Anger => "anger",
            Self::Disgust => "disgust",
        }
    }

    /// Parses a name (case-insensitive; "happiness" is joy).
    pub fn from_name(name: &str) -> Result<Self> {
        let lower = name.trim().to_ascii_lowercase();
        let lower = if lower == "happiness" {
            "joy".into()
        } else {
            lower
        };
        Self::ALL
            .into_iter()
            .find(|e| e.name() == lower)
            .ok_or_else(|| {
                Error::InvalidInput(format!(
                    "unknown expression `{name}`: expected one of joy, sadness, surprise, fear, \
                     anger, disgust"
                ))
            })
    }

    fn source(self) -> &'static str {
        match self {
            Self::Joy => include_str!("../data/expressions/joy.json"),
            Self::Sadness => include_str!("../data/expressions/sadness.json"),
            Self::Surprise => include_str!("../data/expressions/surprise.json"),
            Self::Fear => include_str!("../data/expressions/fear.json"),
            Self::Anger => include_str!("../data/expressions/anger.json"),
            Self::Disgust => include_str!("../data/expressions/disgust.json"),
        }
    }

    /// The built-in weight set.
    pub fn weights(self) -> ExpressionWeights {
        ExpressionWeights::parse(self.source(), Path::new(self.name()))
            .expect("the built-in expression files are valid (tested)")
    }
}

/// One weight set `W_e`.
#[derive(Clone, Debug, PartialEq)]
pub struct ExpressionWeights {
    /// The expression's name.
    pub name: String,
    /// The FACS action units it is made of (documentation; not used by the model).
    pub action_units: Vec<u32>,
    /// Activation name and weight in [0, 1].
    pub muscles: Vec<(String, f32)>,
    /// Jaw opening at full intensity, [0, 1].
    pub jaw_rotation: f32,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    expression: String,
    #[serde(default)]
    action_units: Vec<u32>,
    #[serde(deserialize_with = "unique_entries")]
    muscles: Vec<(String, f32)>,
    #[serde(default)]
    jaw_rotation: f32,
}

/// A JSON object's entries in the file's order, for `#[serde(deserialize_with)]`; a key given
/// twice is an error that names it (serde_json's own maps keep the last value silently).
pub fn unique_entries<'de, D, V>(deserializer: D) -> std::result::Result<Vec<(String, V)>, D::Error>
where
    D: serde::Deserializer<'de>,
    V: serde::Deserialize<'de>,
{
    struct Entries<V>(std::marker::PhantomData<V>);
    impl<'de, V: serde::Deserialize<'de>> serde::de::Visitor<'de> for Entries<V> {
        type Value = Vec<(String, V)>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object of names and values")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut map: A,
        ) -> std::result::Result<Self::Value, A::Error> {
            let mut entries: Vec<(String, V)> = Vec::new();
            while let Some((key, value)) = map.next_entry::<String, V>()? {
                if entries.iter().any(|(k, _)| *k == key) {
                    return Err(serde::de::Error::custom(format!("`{key}` is given twice")));
                }
                entries.push((key, value));
            }
            Ok(entries)
        }
    }
    deserializer.deserialize_map(Entries(std::marker::PhantomData))
}

impl ExpressionWeights {
    /// Largest weight file read, bytes: the built-in ones are a few hundred.
    pub const MAX_FILE_BYTES: u64 = 1 << 20;

    /// Reads a weight file: a regular file (a pipe would block, a device such as `/dev/zero`
    /// would be read until memory ran out) of at most [`ExpressionWeights::MAX_FILE_BYTES`].
    pub fn load(path: &Path) -> Result<Self> {
        let err = |detail: String| Error::ExpressionFile {
            path: path.to_owned(),
            detail,
        };
        let meta = std::fs::metadata(path).map_err(|e| err(e.to_string()))?;
        if !meta.is_file() {
            return Err(err("not a regular file".into()));
        }
        if meta.len() > Self::MAX_FILE_BYTES {
            return Err(err(format!(
                "{} bytes, more than the {} a weight file may hold",
                meta.len(),
                Self::MAX_FILE_BYTES
            )));
        }
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        Self::parse(&text, path)
    }

    /// Parses a weight file's text; `path` names it in errors. A byte-order mark before it
    /// (Notepad's) is skipped.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let err = |detail: String| Error::ExpressionFile {
            path: path.to_owned(),
            detail,
        };
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let file: File = serde_json::from_str(text).map_err(|e| err(e.to_string()))?;
        let weights = Self {
            name: file.expression,
            action_units: file.action_units,
            muscles: file.muscles,
            jaw_rotation: file.jaw_rotation,
        };
        // The jaw is not a muscle: its opening is the file's own `jaw_rotation` (which would
        // silently win over one under `muscles`), and a slide or twist scaled by the intensity
        // would move the jaw away from their neutral 0.5 at intensity 0.
        for (name, _) in &weights.muscles {
            let beyond_muscles = Activations::indices_of(name).is_ok_and(|ix| {
                ix.iter()
                    .any(|&i| i >= myoface_tissue::muscles::MUSCLE_COUNT)
            });
            if beyond_muscles {
                return Err(err(format!(
                    "`{name}` under `muscles` is not a muscle: give the jaw's opening as the \
                     top-level `jaw_rotation`; a slide or twist is set with --jaw-slide and \
                     --jaw-twist"
                )));
            }
        }
        // Validate names and ranges by building the full-intensity activations once.
        for (name, w) in weights
            .muscles
            .iter()
            .map(|(n, w)| (n.as_str(), *w))
            .chain([("jaw_rotation", weights.jaw_rotation)])
        {
            if !(0.0..=1.0).contains(&w) {
                return Err(err(format!("weight of `{name}` is {w}, outside [0, 1]")));
            }
        }
        weights.activations(1.0).map_err(|e| err(e.to_string()))?;
        Ok(weights)
    }

    /// The activations at intensity `s` in [0, 1].
    pub fn activations(&self, intensity: f32) -> Result<Activations> {
        if !(0.0..=1.0).contains(&intensity) {
            return Err(Error::InvalidInput(format!(
                "intensity {intensity}: expected a value in [0, 1]"
            )));
        }
        let mut a = Activations::neutral();
        for (name, w) in &self.muscles {
            a.set(name, w * intensity)?;
        }
        a.set("jaw_rotation", self.jaw_rotation * intensity)?;
        Ok(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_file_parses_and_names_itself() {
        for e in Expression::ALL {
            let w = e.weights();
            assert_eq!(w.name, e.name());
            assert!(!w.muscles.is_empty());
            assert_eq!(Expression::from_name(&e.name().to_uppercase()).unwrap(), e);
        }
    }

    #[test]
    fn bad_files_name_the_problem() {
        let p = Path::new("x.json");
        let e = ExpressionWeights::parse(r#"{"expression":"x","muscles":{"nope":1}}"#, p);
        assert!(e.unwrap_err().to_string().contains("nope"));
        let e = ExpressionWeights::parse(r#"{"expression":"x","muscles":{"procerus":1.5}}"#, p);
        assert!(e.unwrap_err().to_string().contains("outside [0, 1]"));
        assert!(ExpressionWeights::parse("{", p).is_err());
        let twice = r#"{"expression":"x","muscles":{"procerus":0.2,"procerus":0.9}}"#;
        let e = ExpressionWeights::parse(twice, p).unwrap_err().to_string();
        assert!(e.contains("`procerus` is given twice"), "{e}");
        assert!(Expression::Joy.weights().activations(f32::NAN).is_err());
        // The jaw under `muscles` would be dropped (the opening) or scaled away from its
        // neutral (slide and twist): refused, naming where it goes.
        for jaw in ["jaw_rotation", "jaw_slide", "jaw_twist", "auxiliary"] {
            let text = format!(r#"{{"expression":"x","muscles":{{"{jaw}":1}}}}"#);
            let e = ExpressionWeights::parse(&text, p).unwrap_err().to_string();
            assert!(e.contains("is not a muscle") && e.contains(jaw), "{e}");
        }
        // Notepad's byte-order mark is skipped; a device or a folder is not read.
        let bom = format!("\u{feff}{}", Expression::Joy.source());
        assert_eq!(
            ExpressionWeights::parse(&bom, p).unwrap(),
            Expression::Joy.weights()
        );
        for not_a_file in ["/dev/zero", "/tmp"] {
            let e = ExpressionWeights::load(Path::new(not_a_file)).unwrap_err();
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
    }

    #[test]
    fn intensity_scales_the_weights() {
        let w = Expression::Surprise.weights();
        let a = w.activations(0.5).unwrap();
        let frontalis = w
            .muscles
            .iter()
            .find(|(name, _)| name == "frontalis_medial")
            .map(|&(_, v)| v)
            .unwrap();
        assert!(frontalis > 0.0);
        for k in Activations::indices_of("frontalis_medial").unwrap() {
            assert!((a.get(k) - 0.5 * frontalis).abs() < 1e-6);
        }
        assert!(w.jaw_rotation > 0.0);
        assert!((a.jaw().rotation - 0.5 * w.jaw_rotation).abs() < 1e-6);
        assert_eq!(a.jaw().slide, 0.5);
    }
}
