//! `myoface train`: fits the AU-to-muscle network to (AUs, activations) pairs.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use myoface::mlp::MlpError;
use myoface::mlp::train::{DataError, Dataset, LrSchedule, TrainConfig, train};
use myoface::tissue::muscles;

use crate::usage;

#[derive(clap::Args)]
pub struct TrainArgs {
    /// CSV of training pairs: a header row, then one pair per row. AU columns `AU01`..`AU45`
    /// (or OpenFace's `AU01_r`..) and one column per activation, named as `myoface sim
    /// --list-muscles` prints them; other columns are ignored.
    #[arg(long, value_name = "PAIRS.csv")]
    data: PathBuf,
    /// The weight file to write (safetensors).
    #[arg(short, long, value_name = "WEIGHTS.safetensors")]
    output: PathBuf,
    /// Passes over the training pairs.
    #[arg(long, allow_negative_numbers = true, default_value_t = 100)]
    epochs: usize,
    /// Pairs per Adam step.
    #[arg(long, allow_negative_numbers = true, default_value_t = 32)]
    batch_size: usize,
    /// Adam's (initial) step size.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.01)]
    learning_rate: f64,
    /// `cosine` (decay to 0 over the run) or `constant`.
    #[arg(long, default_value = "cosine")]
    schedule: String,
    /// Share of the pairs held out for validation, in [0, 1).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.1)]
    validation: f64,
    /// Seed of the split, the initial weights and the shuffles.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0)]
    seed: u64,
    /// Loss curve as CSV [default: the output's name with `.loss.csv`].
    #[arg(long, value_name = "FILE.csv")]
    loss_csv: Option<PathBuf>,
    /// Loss curve as a PNG plot [default: the output's name with `.loss.png`].
    #[arg(long, value_name = "FILE.png")]
    loss_png: Option<PathBuf>,
}

fn sibling(output: &Path, suffix: &str) -> PathBuf {
    let stem = output.file_stem().unwrap_or_default().to_string_lossy();
    output.with_file_name(format!("{stem}{suffix}"))
}

pub fn run(args: TrainArgs) -> Result<()> {
    let schedule = match args.schedule.as_str() {
        "cosine" => LrSchedule::Cosine {
            final_fraction: 0.0,
        },
        "constant" => LrSchedule::Constant,
        other => {
            return Err(usage(format!(
                "--schedule {other}: expected `cosine` or `constant`"
            )));
        }
    };
    let config = TrainConfig {
        epochs: args.epochs,
        batch_size: args.batch_size,
        learning_rate: args.learning_rate,
        schedule,
        validation_fraction: args.validation,
        seed: args.seed,
        ..TrainConfig::default()
    };
    let csv = args
        .loss_csv
        .clone()
        .unwrap_or_else(|| sibling(&args.output, ".loss.csv"));
    let png = args
        .loss_png
        .clone()
        .unwrap_or_else(|| sibling(&args.output, ".loss.png"));
    crate::check_output_file(&args.output, "safetensors", "safetensors weights")?;
    crate::check_output_file(&csv, "csv", "the loss curve as CSV")?;
    crate::check_output_file(&png, "png", "a PNG image")?;
    crate::outputs::check_distinct(
        &[
            ("-o", &args.output),
            ("--loss-csv", &csv),
            ("--loss-png", &png),
        ],
        &[("--data file", &args.data)],
    )?;
    crate::check_input_file(&args.data, "--data")?;
    let names = muscles::activation_names();
    let data = Dataset::read_csv(&args.data, &names).map_err(|e| match e {
        DataError::Io { .. } => anyhow::Error::from(e),
        other => usage(format!("{other:#}")),
    })?;
    // Before the notes below, which assume settings in range.
    config
        .validate(data.len())
        .map_err(|e| usage(e.to_string()))?;
    let (held_out, trained_on) = config.split(data.len());
    let batch = config.batch_for(data.len());
    if batch < config.batch_size {
        tell!(
            "myoface: --batch-size {} is more than the {trained_on} pairs trained on; each step \
             takes all {batch} (full batch)",
            config.batch_size
        );
    }
    tell!(
        "myoface: training on {} pairs from {} ({held_out} held out), {} epochs of batch {batch}",
        data.len(),
        args.data.display(),
        config.epochs,
    );
    let bar = ProgressBar::new(config.epochs as u64).with_style(
        ProgressStyle::with_template("{bar:40} epoch {pos}/{len} {msg} [{elapsed} < {eta}]")
            .expect("valid template"),
    );
    let t = Instant::now();
    let trained = train(&data, &config, |epoch, curve| {
        let i = epoch - 1;
        let val = curve.validation[i]
            .map(|v| format!(", validation {v:.3e}"))
            .unwrap_or_default();
        bar.set_message(format!("train MSE {:.3e}{val}", curve.train[i]));
        bar.set_position(epoch as u64);
    })
    .map_err(|e| match e {
        // Settings out of range are bad usage; a run that diverged failed (exit code 1).
        MlpError::InvalidTrainingSettings(_) => usage(e.to_string()),
        other => anyhow::Error::from(other),
    })?;
    bar.finish_and_clear();
    let curve = &trained.curve;
    tell!(
        "myoface: trained in {:.1?}: train MSE {:.3e}{}",
        t.elapsed(),
        curve.train.last().copied().unwrap_or(f64::NAN),
        curve
            .validation
            .last()
            .copied()
            .flatten()
            .map(|v| format!(", validation MSE {v:.3e}"))
            .unwrap_or_default()
    );
    // An AU that never varied is one the network cannot read: the user may have meant to
    // train on it (a column of zeros from a detector that missed it).
    let ignored = trained.network.normalization().ignored_aus();
    if !ignored.is_empty() {
        tell!(
            "myoface: note: {} did not vary in the pairs trained on, so the network ignores {}",
            ignored.join(", "),
            if ignored.len() == 1 { "it" } else { "them" }
        );
    }
    // All three are written before any replaces what was there: a plot that fails does not
    // leave new weights beside an old curve.
    let mut staged = crate::outputs::Staged::default();
    trained
        .network
        .save(&staged.stage(&args.output))
        .with_context(|| format!("could not write {}", args.output.display()))?;
    curve
        .write_csv(&staged.stage(&csv))
        .with_context(|| format!("could not write {}", csv.display()))?;
    // The plot's font, with a warning if the one MYOFACE_FONT names is no use.
    crate::register_font();
    let labelled = curve
        .write_png(&staged.stage(&png), 800, 500)
        .with_context(|| format!("could not draw the loss plot {}", png.display()))?;
    staged.commit()?;
    if !labelled {
        tell!(
            "myoface: warning: no TrueType font found, so {} has no text; install \
             fonts-dejavu-core or set MYOFACE_FONT to a .ttf file",
            png.display()
        );
    }
    crate::say(args.output.display())?;
    crate::say(csv.display())?;
    crate::say(png.display())?;
    Ok(())
}
