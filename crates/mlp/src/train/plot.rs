//! The loss curve of a training run, as CSV and as a PNG plot.
//!
//! The plot's text (title, axis names, numbers, legend) needs a TrueType font. It is looked for in
//! `$MYOFACE_FONT`, then at the usual places of DejaVu Sans and Liberation Sans on Linux
//! (Debian: `fonts-dejavu-core`, which `scripts/setup.sh` installs) and of Arial on macOS and
//! Windows. Without one the curves and grid are still drawn and [`LossCurve::write_png`]
//! reports that the text is missing, so the caller can say so.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

/// Training and validation loss per epoch.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LossCurve {
    /// Epoch numbers, from 1.
    pub epochs: Vec<usize>,
    /// Mean squared error over each epoch's mini-batches (taken as the weights moved).
    pub train: Vec<f64>,
    /// Mean squared error over the validation split after each epoch; `None` without a split.
    pub validation: Vec<Option<f64>>,
}

/// The plot or CSV could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// Writing the file failed.
    #[error("{path}: {detail}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What failed.
        detail: String,
    },
    /// There is nothing to plot.
    #[error("the loss curve is empty")]
    Empty,
}

impl LossCurve {
    /// Appends one epoch.
    pub fn push(&mut self, epoch: usize, train: f64, validation: Option<f64>) {
        self.epochs.push(epoch);
        self.train.push(train);
        self.validation.push(validation);
    }

    /// Writes `epoch,train_mse,validation_mse` rows (the last column empty without a split).
    pub fn write_csv(&self, path: &Path) -> Result<(), PlotError> {
        let mut text = String::from("epoch,train_mse,validation_mse\n");
        for ((e, t), v) in self.epochs.iter().zip(&self.train).zip(&self.validation) {
            let v = v.map(|v| format!("{v:e}")).unwrap_or_default();
            text.push_str(&format!("{e},{t:e},{v}\n"));
        }
        write_atomically(path, text.as_bytes())
    }

    /// Draws both curves on a logarithmic loss axis into a `width` x `height` PNG. Returns
    /// whether the text could be drawn (see the module docs on fonts).
    pub fn write_png(&self, path: &Path, width: u32, height: u32) -> Result<bool, PlotError> {
        if self.epochs.is_empty() {
            return Err(PlotError::Empty);
        }
        let err = |detail: String| PlotError::Write {
            path: path.to_owned(),
            detail,
        };
        let with_text = register_font();
        let mut rgb = vec![255u8; width as usize * height as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
            let values = self
                .train
                .iter()
                .chain(self.validation.iter().flatten())
                .copied()
                .filter(|v| *v > 0.0 && v.is_finite());
            let (lo, hi) = values.fold((f64::INFINITY, 0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
            let (lo, hi) = if lo.is_finite() && hi > lo {
                (lo * 0.8, hi * 1.25)
            } else {
                (1e-6, 1.0)
            };
            let last = *self.epochs.last().expect("not empty");
            let mut builder = ChartBuilder::on(&root);
            builder.margin(12);
            if with_text {
                builder
                    .caption("Training loss", ("sans-serif", 22))
                    .x_label_area_size(42)
                    .y_label_area_size(72);
            }
            let mut chart = builder
                .build_cartesian_2d(
                    1usize..last.max(2),
                    LossAxis {
                        log10: (lo.log10()..hi.log10()).into(),
                        ticks: loss_ticks(lo, hi),
                    },
                )
                .map_err(|e| err(e.to_string()))?;
            let mut mesh = chart.configure_mesh();
            if with_text {
                mesh.x_desc("epoch")
                    .y_desc("mean squared error")
                    .y_labels(8)
                    .y_label_formatter(&|v| tick_label(10f64.powf(*v)));
            } else {
                mesh.disable_axes().x_labels(0).y_labels(0);
            }
            mesh.draw().map_err(|e| err(e.to_string()))?;
            // The loss axis is log10 of the error, labelled with the error itself.
            let log = |v: f64| v.max(lo).log10();
            let train = self
                .epochs
                .iter()
                .copied()
                .zip(self.train.iter().map(|&v| log(v)));
            let series = chart
                .draw_series(LineSeries::new(train, BLUE.stroke_width(2)))
                .map_err(|e| err(e.to_string()))?;
            if with_text {
                series.label("training").legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2))
                });
            }
            let val: Vec<(usize, f64)> = self
                .epochs
                .iter()
                .zip(&self.validation)
                .filter_map(|(&e, v)| v.map(|v| (e, log(v))))
                .collect();
            if !val.is_empty() {
                let series = chart
                    .draw_series(LineSeries::new(val, RED.stroke_width(2)))
                    .map_err(|e| err(e.to_string()))?;
                if with_text {
                    series.label("validation").legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2))
                    });
                }
            }
            if with_text {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .map_err(|e| err(e.to_string()))?;
            }
            root.present().map_err(|e| err(e.to_string()))?;
        }
        let image = image::RgbImage::from_raw(width, height, rgb)
            .ok_or_else(|| err("image buffer size".into()))?;
        let mut png = Vec::new();
        image
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .map_err(|e| err(e.to_string()))?;
        write_atomically(path, &png)?;
        Ok(with_text)
    }
}

/// The loss axis' ticks, as log10 of the error: round errors within `lo..hi`, from the
/// coarsest set that gives at least four (the powers of ten, 1, 2 and 5 times them, then
/// mantissas in steps of 1, 0.5, 0.2 and 0.1), where the ticks had been evenly spaced in log10,
/// at errors such as 7.1e-2, 7.9e-2 and 8.9e-2.
fn loss_ticks(lo: f64, hi: f64) -> Vec<f64> {
    // Mantissas in tenths (10 is 1.0), coarsest first.
    let sets: [Vec<u32>; 6] = [
        vec![10],
        vec![10, 20, 50],
        (10..100).step_by(10).collect(),
        (10..100).step_by(5).collect(),
        (10..100).step_by(2).collect(),
        (10..100).collect(),
    ];
    let ticks = |tenths: &[u32]| -> Vec<f64> {
        let (first, last) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        (first..=last)
            .flat_map(|e| {
                tenths
                    .iter()
                    .map(move |&t| f64::from(t) / 10.0 * 10f64.powi(e))
            })
            .filter(|v| (lo..=hi).contains(v))
            .map(f64::log10)
            .collect()
    };
    let mut found = Vec::new();
    for set in &sets {
        found = ticks(set);
        if found.len() >= 4 {
            break;
        }
    }
    found
}

/// The loss axis: log10 of the error, mapped as plotters maps an `f64` range, with the ticks of
/// [`loss_ticks`] (plotters' `with_key_points` does not take an `f64` range's labels).
struct LossAxis {
    log10: plotters::coord::types::RangedCoordf64,
    ticks: Vec<f64>,
}

impl plotters::coord::ranged1d::Ranged for LossAxis {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.log10.map(value, limit)
    }

    fn key_points<Hint: plotters::coord::ranged1d::KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        // The ticks' lines only: no lighter lines between them. At most as many as the mesh
        // asks for (none for `y_labels(0)`), every k-th of them where there are more (a curve
        // over many decades).
        let most = hint.max_num_points();
        if hint.weight().allow_light_points() || most == 0 {
            return Vec::new();
        }
        let every = self.ticks.len().div_ceil(most).max(1);
        self.ticks.iter().copied().step_by(every).collect()
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.log10.range()
    }
}

/// An error at a tick, with the mantissa's one decimal only where it has one: `2e-3`, `1.2e-1`.
fn tick_label(v: f64) -> String {
    let exponent = v.log10().floor() as i32;
    let tenths = (v / 10f64.powi(exponent) * 10.0).round() as u32;
    // A mantissa that rounds to 10.0 belongs to the next power.
    let (tenths, exponent) = if tenths >= 100 {
        (tenths / 10, exponent + 1)
    } else {
        (tenths, exponent)
    };
    if tenths % 10 == 0 {
        format!("{}e{exponent}", tenths / 10)
    } else {
        format!("{}.{}e{exponent}", tenths / 10, tenths % 10)
    }
}

/// Registers the first TrueType font found (see the module docs) as plotters' `sans-serif`,
/// once per process; returns whether there is one. Other plots of the program use it too.
pub fn register_font() -> bool {
    font_search().0
}

/// Why the font that `MYOFACE_FONT` names was not taken (it could not be read, or is not a
/// font plotters can use), if it is set and was not: the user chose it, so a program should
/// say so rather than fall back in silence.
pub fn chosen_font_problem() -> Option<String> {
    font_search().1.clone()
}

fn font_search() -> &'static (bool, Option<String>) {
    static FOUND: OnceLock<(bool, Option<String>)> = OnceLock::new();
    FOUND.get_or_init(|| {
        let chosen = std::env::var_os("MYOFACE_FONT").map(PathBuf::from);
        let mut problem = None;
        if let Some(path) = &chosen {
            match std::fs::read(path) {
                Ok(bytes) => {
                    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                    match plotters::style::register_font("sans-serif", FontStyle::Normal, bytes) {
                        Ok(()) => return (true, None),
                        Err(_) => {
                            problem = Some(format!(
                                "MYOFACE_FONT={} is not a TrueType font",
                                path.display()
                            ))
                        }
                    }
                }
                Err(e) => {
                    problem = Some(format!(
                        "MYOFACE_FONT={} could not be read: {e}",
                        path.display()
                    ))
                }
            }
        }
        let candidates = std::iter::empty::<PathBuf>().chain(
            [
                "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/TTF/DejaVuSans.ttf",
                "/usr/share/fonts/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
                "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
                "/System/Library/Fonts/Supplemental/Arial.ttf",
                "C:\\Windows\\Fonts\\arial.ttf",
            ]
            .map(PathBuf::from),
        );
        for path in candidates {
            if let Ok(bytes) = std::fs::read(&path) {
                // Plotters keeps fonts for the life of the process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return (true, problem);
                }
            }
        }
        (false, problem)
    })
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), PlotError> {
    let err = |e: std::io::Error| PlotError::Write {
        path: path.to_owned(),
        detail: e.to_string(),
    };
    myoface_files::write_replacing(path, bytes).map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn errors(lo: f64, hi: f64) -> Vec<String> {
        loss_ticks(lo, hi)
            .into_iter()
            .map(|t| tick_label(10f64.powf(t)))
            .collect()
    }

    #[test]
    fn the_loss_axis_has_round_ticks() {
        // Two decades: 1, 2 and 5 times the powers of ten; more: the powers alone.
        assert_eq!(
            errors(7e-4, 9e-2),
            ["1e-3", "2e-3", "5e-3", "1e-2", "2e-2", "5e-2"]
        );
        let wide = errors(5e-5, 2.0);
        assert_eq!(wide, ["1e-4", "1e-3", "1e-2", "1e-1", "1e0"]);
        // Within a decade: whole mantissas, then tenths.
        assert_eq!(
            errors(2.5e-2, 8.5e-2),
            ["3e-2", "4e-2", "5e-2", "6e-2", "7e-2", "8e-2"]
        );
        assert_eq!(errors(0.0866, 0.168), ["9e-2", "9.5e-2", "1e-1", "1.5e-1"]);
        assert_eq!(errors(0.11, 0.125), ["1.1e-1", "1.2e-1"]);
        assert_eq!(tick_label(0.099999999), "1e-1");
        // Thirty decades: at most the 8 labels the plot asks for, and none where it asks for 0.
        use plotters::coord::ranged1d::Ranged;
        let axis = LossAxis {
            log10: (-30.0..1.0).into(),
            ticks: loss_ticks(1e-30, 10.0),
        };
        assert!(axis.ticks.len() >= 30, "{:?}", axis.ticks);
        let shown = axis.key_points(plotters::coord::ranged1d::BoldPoints(8));
        assert!(shown.len() <= 8 && shown.len() >= 6, "{shown:?}");
        assert!(
            axis.key_points(plotters::coord::ranged1d::BoldPoints(0))
                .is_empty()
        );
    }
}
