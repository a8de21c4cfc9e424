//! The two AU normalisations: the network's own standardisation (statistics of its training
//! set, stored in the weight file) and the per-sequence min-max the pipeline applies to a video.

use crate::{AU_COUNT, AU_NAMES, MlpError};

/// Per-AU standardisation applied to the network's inputs: each AU is first held to the range
/// it had in training (`min` to `max`), then `x' = (x - mean) / std`, and 0 for an AU that never
/// varied in training (`std` at most [`AuNormalization::MIN_STD`]).
///
/// The range keeps the network from extrapolating: an AU that barely varied in training has a
/// tiny deviation, and a new value far outside what it took there was scaled into thousands
/// (one at 0 in 300 pairs but once 0.02, deviation 0.00115: AU = 5 became 4,337). Held to its
/// training range, that AU's input is at most what the network was trained on.
///
/// Computed from the training split by the trainer and stored in the weight file's metadata
/// (`au_mean`, `au_std`, `au_min`, `au_max`), so a network always sees inputs scaled as in
/// training.
#[derive(Debug, Clone, PartialEq)]
pub struct AuNormalization {
    /// Mean of each AU over the training set, in the units of the training inputs.
    pub mean: [f32; AU_COUNT],
    /// Standard deviation of each AU over the training set; strictly positive.
    pub std: [f32; AU_COUNT],
    /// Smallest value of each AU in the training set: an input below it is taken as it.
    /// `-f32::MAX` where no range is known (a weight file written before the range was kept).
    pub min: [f32; AU_COUNT],
    /// Largest value of each AU in the training set: an input above it is taken as it.
    /// `f32::MAX` where no range is known.
    pub max: [f32; AU_COUNT],
}

impl AuNormalization {
    /// Smallest standard deviation stored, in the units of the training inputs: an AU that
    /// varied less than this in the training set (a thousandth of a unit, on OpenFace's 0-5
    /// scale or the per-sequence 0-1) gets this, and [`AuNormalization::apply`] gives it 0
    /// whatever its value. The network learnt nothing from it, and dividing by its deviation
    /// instead scaled a new value into weights never trained on it: a network trained with
    /// AU45 always 0 (deviation floored at 1e-6 then) gave activations of -2.0e5 to 2.7e5 for
    /// AU45 = 5, and one trained on 300 pairs with AU45 0 but once 0.001 (deviation 6e-5)
    /// gave activations of up to 2,685 for AUs all 5.
    pub const MIN_STD: f32 = 1e-3;

    /// The AUs that varied by at most [`AuNormalization::MIN_STD`] in the training set, which
    /// [`AuNormalization::apply`] gives 0 whatever their value: the network ignores them.
    pub fn ignored_aus(&self) -> Vec<&'static str> {
        (0..AU_COUNT)
            .filter(|&k| self.is_ignored(k))
            .map(|k| AU_NAMES[k])
            .collect()
    }

    /// Whether AU `k` varied by at most [`AuNormalization::MIN_STD`] in the training set (or
    /// has a deviation that is no number, in a hand-made normalisation).
    fn is_ignored(&self, k: usize) -> bool {
        self.std[k].is_nan() || self.std[k] <= Self::MIN_STD
    }

    /// No scaling: mean 0, standard deviation 1, no range.
    pub fn identity() -> Self {
        Self {
            mean: [0.0; AU_COUNT],
            std: [1.0; AU_COUNT],
            min: [-f32::MAX; AU_COUNT],
            max: [f32::MAX; AU_COUNT],
        }
    }

    /// Mean, (population) standard deviation and range of each AU over `samples` (row-major,
    /// [`AU_COUNT`] values per sample). Accumulates in `f64`.
    pub fn from_samples(samples: &[f32]) -> Result<Self, MlpError> {
        if samples.is_empty() || !samples.len().is_multiple_of(AU_COUNT) {
            return Err(MlpError::BadLength {
                what: "AU samples",
                found: samples.len(),
                per_sample: AU_COUNT,
            });
        }
        check_finite(samples)?;
        let n = (samples.len() / AU_COUNT) as f64;
        let mut sum = [0f64; AU_COUNT];
        let mut sum_sq = [0f64; AU_COUNT];
        for row in samples.chunks_exact(AU_COUNT) {
            for k in 0..AU_COUNT {
                sum[k] += f64::from(row[k]);
            }
        }
        let mean: [f64; AU_COUNT] = std::array::from_fn(|k| sum[k] / n);
        for row in samples.chunks_exact(AU_COUNT) {
            for k in 0..AU_COUNT {
                sum_sq[k] += (f64::from(row[k]) - mean[k]).powi(2);
            }
        }
        let mut min = [f32::INFINITY; AU_COUNT];
        let mut max = [f32::NEG_INFINITY; AU_COUNT];
        for row in samples.chunks_exact(AU_COUNT) {
            for k in 0..AU_COUNT {
                min[k] = min[k].min(row[k]);
                max[k] = max[k].max(row[k]);
            }
        }
        Ok(Self {
            mean: std::array::from_fn(|k| mean[k] as f32),
            std: std::array::from_fn(|k| ((sum_sq[k] / n).sqrt() as f32).max(Self::MIN_STD)),
            min,
            max,
        })
    }

    /// Checks that every statistic is finite and every deviation positive.
    pub(crate) fn validate(&self) -> Result<(), String> {
        for ((name, mean), std) in AU_NAMES.iter().zip(self.mean).zip(self.std) {
            if !mean.is_finite() {
                return Err(format!("mean of {name} is {mean}"));
            }
            if !(std.is_finite() && std > 0.0) {
                return Err(format!(
                    "standard deviation of {name} is {std} (must be finite and positive)"
                ));
            }
        }
        for ((name, min), max) in AU_NAMES.iter().zip(self.min).zip(self.max) {
            if !(min.is_finite() && max.is_finite() && min <= max) {
                return Err(format!(
                    "the range of {name} is {min} to {max} (must be finite, the least first)"
                ));
            }
        }
        Ok(())
    }

    /// Standardises one sample in place: held to the training range, then scaled (0 for an
    /// AU that never varied in training: its deviation at most [`AuNormalization::MIN_STD`]).
    #[inline]
    pub fn apply(&self, aus: &mut [f32; AU_COUNT]) {
        for (k, a) in aus.iter_mut().enumerate() {
            // max then min, not `clamp`, which would panic on a hand-made range the wrong way.
            let held = a.max(self.min[k]).min(self.max[k]);
            *a = if self.is_ignored(k) {
                0.0
            } else {
                (held - self.mean[k]) / self.std[k]
            };
        }
    }
}

/// Per-sequence normalisation of AU intensities: each AU is mapped by min-max over all frames of
/// the sequence to `[0, 1]`, so that a person's range of movement, not their resting face or the
/// detector's offset for them, sets the scale.
///
/// An AU that does not change over the sequence (including a one-frame sequence) maps to 0: it
/// shows no movement. A NaN or infinite value is an error naming the frame and AU, and leaves the
/// frames unchanged.
pub fn normalize_sequence(frames: &mut [[f32; AU_COUNT]]) -> Result<(), MlpError> {
    for (sample, frame) in frames.iter().enumerate() {
        if let Some(k) = frame.iter().position(|v| !v.is_finite()) {
            return Err(MlpError::NonFiniteInput {
                sample,
                au: AU_NAMES[k],
                value: frame[k],
            });
        }
    }
    for k in 0..AU_COUNT {
        let (lo, hi) = frames
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), f| {
                (lo.min(f[k]), hi.max(f[k]))
            });
        // In f64: the range of values near f32's limits overflows f32.
        let (lo, range) = (f64::from(lo), f64::from(hi) - f64::from(lo));
        for f in frames.iter_mut() {
            f[k] = if range > 0.0 {
                ((f64::from(f[k]) - lo) / range).clamp(0.0, 1.0) as f32
            } else {
                0.0
            };
        }
    }
    Ok(())
}

/// The first non-finite value of a row-major AU buffer, as an error.
pub(crate) fn check_finite(samples: &[f32]) -> Result<(), MlpError> {
    match samples.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(MlpError::NonFiniteInput {
            sample: i / AU_COUNT,
            au: AU_NAMES[i % AU_COUNT],
            value: samples[i],
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_min_max_maps_each_au_to_unit_range() {
        let mut frames = [[0.0; AU_COUNT]; 3];
        frames[0][0] = 1.0;
        frames[1][0] = 3.0;
        frames[2][0] = 2.0;
        frames[1][5] = 4.0; // one frame moves AU07
        for f in &mut frames {
            f[16] = 2.5; // AU45 constant
        }
        normalize_sequence(&mut frames).unwrap();
        assert_eq!([frames[0][0], frames[1][0], frames[2][0]], [0.0, 1.0, 0.5]);
        assert_eq!([frames[0][5], frames[1][5], frames[2][5]], [0.0, 1.0, 0.0]);
        assert!(frames.iter().all(|f| f[16] == 0.0));
    }

    #[test]
    fn sequence_at_the_limits_of_f32_maps_to_unit_range() {
        let mut frames = [[0.0; AU_COUNT]; 3];
        frames[0][2] = -3e38;
        frames[1][2] = 3e38;
        normalize_sequence(&mut frames).unwrap();
        assert_eq!([frames[0][2], frames[1][2], frames[2][2]], [0.0, 1.0, 0.5]);
    }

    #[test]
    fn sequence_with_nan_is_an_error_and_unchanged() {
        let mut frames = [[1.0; AU_COUNT]; 2];
        frames[1][3] = f32::NAN;
        let before = frames;
        let err = normalize_sequence(&mut frames).unwrap_err().to_string();
        assert!(err.contains("input 1, AU05"), "{err}");
        assert_eq!(frames[0], before[0]);
    }

    #[test]
    fn statistics_of_samples() {
        let mut s = vec![0.0f32; 2 * AU_COUNT];
        s[0] = 1.0;
        s[AU_COUNT] = 3.0;
        let n = AuNormalization::from_samples(&s).unwrap();
        assert_eq!(n.mean[0], 2.0);
        assert_eq!(n.std[0], 1.0);
        assert_eq!(n.std[1], AuNormalization::MIN_STD);
        assert!(AuNormalization::from_samples(&s[..5]).is_err());
        // AU 1 never varied: whatever it is later, the network sees 0. AU 0 ran from 1 to 3
        // in training: 5 is taken as 3.
        let mut x = [5.0f32; AU_COUNT];
        n.apply(&mut x);
        assert_eq!((x[0], x[1]), (1.0, 0.0));
        let mut x = [2.5f32; AU_COUNT];
        n.apply(&mut x);
        assert_eq!(x[0], 0.5);
        // An AU that barely varied (once 0.001 in 300 samples, deviation 6e-5) counts as one
        // that never did: scaling by its deviation took 5 to 86,000.
        let mut s = vec![0.0f32; 300 * AU_COUNT];
        s[7 * AU_COUNT + 16] = 0.001;
        let n = AuNormalization::from_samples(&s).unwrap();
        assert_eq!(n.std[16], AuNormalization::MIN_STD);
        let mut x = [5.0f32; AU_COUNT];
        n.apply(&mut x);
        assert_eq!(x[16], 0.0);
        // Just above the floor (once 0.02, deviation 0.00115), a new value is held to the
        // training range first: AU = 5 is taken as 0.02, not scaled to 4,337.
        s[7 * AU_COUNT + 16] = 0.02;
        let n = AuNormalization::from_samples(&s).unwrap();
        assert!(n.std[16] > AuNormalization::MIN_STD);
        assert_eq!((n.min[16], n.max[16]), (0.0, 0.02));
        let mut x = [5.0f32; AU_COUNT];
        n.apply(&mut x);
        let at_max = (0.02 - n.mean[16]) / n.std[16];
        assert_eq!(x[16], at_max);
        assert!(
            x[16] < 18.0,
            "at most what the network saw in training: {}",
            x[16]
        );
    }
}
