//! `myoface neck`: turns the head to a target with the neuromuscular neck and writes the time
//! series (and a plot of it).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use myoface::neck::control::{ControlParams, HeadTarget};
use myoface::neck::data::NeckData;
use myoface::neck::multibody::JOINTS;
use myoface::neck::plant::PlantParams;
use myoface::neck::sim::{Neck, Sample, sample_count};
use plotters::prelude::*;

use crate::usage;

#[derive(clap::Args)]
pub struct NeckArgs {
    /// Head target in degrees relative to the torso, e.g. `yaw=30,pitch=-10`: yaw turns the
    /// face to the left, pitch lifts it (negative bows the head), roll tilts the head to the
    /// right. These are the anatomical signs of the neck model, each the opposite of `render
    /// --yaw/--pitch/--roll` and of the pose_Ry, pose_Rx and pose_Rz that `detect` writes,
    /// which follow OpenFace: negate those to aim the neck. Missing angles are 0; a target
    /// beyond the neck's range is clamped to it. The muscles do not hold every target of that
    /// range: a yaw with little pitch or roll stops short at about 51 degrees (yaw=60 is at
    /// 51.0 after 2 s and 50.5 after 8), while combined targets reach further
    /// (yaw=60,pitch=-55,roll=35 is held).
    #[arg(long, default_value = "yaw=0,pitch=0,roll=0")]
    target: String,
    /// Simulated time, s: at least one physics step (0.25 ms), at most 600.
    #[arg(long, allow_negative_numbers = true, default_value_t = 2.0)]
    duration: f64,
    /// Rows of the trace per simulated second, at most 4000 (the physics rate), and at most
    /// 1,000,000 rows in all. Each row is at the physics step nearest its time, so a rate that does
    /// not divide 4000 gives rows up to half a step off its grid, and the last row is at the end.
    #[arg(long, allow_negative_numbers = true, default_value_t = 200.0)]
    sample_rate: f64,
    /// Co-contraction tone in [0, 1] (baseline activation of every muscle).
    #[arg(long, allow_negative_numbers = true, default_value_t = ControlParams::default().tone)]
    tone: f64,
    /// The time series as CSV: time, head yaw/pitch/roll, each joint's rotation, each muscle's
    /// activation.
    #[arg(short, long, default_value = "neck.csv")]
    output: PathBuf,
    /// Also draw the head's angles against time into this PNG.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
}

fn parse_target(text: &str) -> Result<HeadTarget> {
    let (mut yaw, mut pitch, mut roll) = (0.0, 0.0, 0.0);
    let mut given: Vec<&str> = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, value) = part
            .split_once('=')
            .ok_or_else(|| usage(format!("--target {text}: `{part}` is not NAME=DEGREES")))?;
        let v: f64 = value
            .trim()
            .parse()
            .map_err(|_| usage(format!("--target: `{value}` is not a number")))?;
        if !v.is_finite() {
            return Err(usage(format!(
                "--target: {name} = {v} is not a finite angle"
            )));
        }
        if given.contains(&name.trim()) {
            return Err(usage(format!(
                "--target {text}: {} is given twice",
                name.trim()
            )));
        }
        given.push(name.trim());
        match name.trim() {
            "yaw" => yaw = v,
            "pitch" => pitch = v,
            "roll" => roll = v,
            other => {
                return Err(usage(format!(
                    "--target: unknown angle `{other}` (use yaw, pitch, roll)"
                )));
            }
        }
    }
    // An empty target (a shell variable left unset) would have been a run toward neutral.
    if given.is_empty() {
        return Err(usage(format!(
            "--target `{text}` names no angle: give one or more of yaw, pitch and roll, such as \
             yaw=30,pitch=-10 (an angle left out is 0)"
        )));
    }
    Ok(HeadTarget::degrees(yaw, pitch, roll))
}

/// Most rows of a trace: just under 250 s at the physics rate (the row at 0 s counts). A row
/// is about 800 bytes of CSV, and the rows are held in memory until the end (120 s at 4000 per
/// s, 480,000 rows, took 770 MB).
const MAX_ROWS: usize = 1_000_000;

/// A number as a message shows it: in exponent form where the plain one would run long
/// (1e308 has 309 digits).
fn shown(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-3..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// An angle in radians as the summaries show it, in degrees to a tenth: a value that rounds to
/// zero is shown as 0.0, not -0.0.
fn shown_degrees(radians: f64) -> f64 {
    let tenths = (radians.to_degrees() * 10.0).round();
    if tenths == 0.0 { 0.0 } else { tenths / 10.0 }
}

/// The yaw, in degrees, past which a yaw with little pitch or roll is not held (see
/// `--target`'s help).
const HELD_YAW_DEG: f64 = 51.0;

/// What the run says when the head ends more than a degree from its target (`head` in radians,
/// yaw, pitch, roll): which angle is furthest off, and why that may be. The muscles' limit is
/// named only for a yaw target past [`HELD_YAW_DEG`]; otherwise the run was too short.
fn far_from_target_note(target: HeadTarget, head: [f64; 3]) -> Option<String> {
    let (axis, wanted, off) = [
        ("yaw", target.yaw, head[0]),
        ("pitch", target.pitch, head[1]),
        ("roll", target.roll, head[2]),
    ]
    .into_iter()
    .map(|(axis, t, h)| (axis, shown_degrees(t), (t - h).abs().to_degrees()))
    .fold(
        ("yaw", 0.0, 0.0),
        |far, a| if a.2 > far.2 { a } else { far },
    );
    if off <= 1.0 {
        return None;
    }
    let why = if axis == "yaw" && wanted.abs() > HELD_YAW_DEG {
        format!(
            "the muscles do not hold a yaw past about {HELD_YAW_DEG:.0} degrees with little \
             pitch or roll (see `myoface neck --help`), or the run is too short for the head to \
             get there"
        )
    } else {
        "the run is too short for the head to get there; a longer --duration lets it".into()
    };
    Some(format!(
        "the head ends {off:.1} deg from its target's {axis} of {wanted:.1} deg: {why}"
    ))
}

pub fn run(args: NeckArgs) -> Result<()> {
    let target = parse_target(&args.target)?;
    // At least one physics step: a shorter run is rounded to none, and writes the start alone.
    let dt = PlantParams::default().dt;
    if !(args.duration >= dt && args.duration.is_finite() && args.duration <= 600.0) {
        return Err(usage(format!(
            "--duration {}: expected at least one physics step ({dt} s) and at most 600 s",
            shown(args.duration)
        )));
    }
    if !(args.sample_rate > 0.0 && args.sample_rate <= 4000.0) {
        return Err(usage(format!(
            "--sample-rate {}: expected more than 0 and at most 4000 per s",
            shown(args.sample_rate)
        )));
    }
    // The rows are kept in memory and written at the end: a bound on them bounds both. The
    // row at the start and one at each sample the run hands on (counted as the run counts
    // them: the end's is one more where the last sampling time falls short of it).
    let rows = sample_count(args.duration, 1.0 / args.sample_rate, dt);
    if rows > MAX_ROWS {
        return Err(usage(format!(
            "--duration {} s at --sample-rate {} per s is {rows} rows, more than the {MAX_ROWS} \
             a trace may hold (about {} MB of CSV, held in memory until written); lower one of \
             them",
            args.duration,
            args.sample_rate,
            MAX_ROWS * 800 / 1_000_000
        )));
    }
    if !(0.0..=1.0).contains(&args.tone) {
        return Err(usage(format!("--tone {}: expected 0 to 1", args.tone)));
    }
    crate::check_output_file(&args.output, "csv", "a CSV trace")?;
    if let Some(plot) = &args.plot {
        crate::check_output_file(plot, "png", "a PNG image")?;
    }
    let data = NeckData::default_model();
    let control = ControlParams {
        tone: args.tone,
        ..Default::default()
    };
    let mut neck = Neck::new(&data, PlantParams::default(), control);
    let set = neck.set_target(target).map_err(usage)?;
    if set != target {
        tell!(
            "myoface: target clamped to the neck's range: yaw {:.1}, pitch {:.1}, roll {:.1} deg",
            shown_degrees(set.yaw),
            shown_degrees(set.pitch),
            shown_degrees(set.roll)
        );
    }
    let mut samples: Vec<Sample> = Vec::new();
    let t = std::time::Instant::now();
    neck.run(args.duration, 1.0 / args.sample_rate, |s| {
        samples.push(s.clone())
    })?;
    let last = samples.last().expect("at least the first sample");
    tell!(
        "myoface: {:.2} s simulated in {:.2?}; head at yaw {:.1}, pitch {:.1}, roll {:.1} deg",
        args.duration,
        t.elapsed(),
        shown_degrees(last.head[0]),
        shown_degrees(last.head[1]),
        shown_degrees(last.head[2])
    );
    if let Some(note) = far_from_target_note(set, last.head) {
        tell!("myoface: note: {note}");
    }
    let muscles: Vec<&str> = data.muscles.iter().map(|m| m.name.as_str()).collect();
    let joints: Vec<&str> = data.joints.iter().map(|j| j.name.as_str()).collect();
    // Both are written before either replaces what was there.
    let mut staged = crate::outputs::Staged::default();
    write_csv(&staged.stage(&args.output), &samples, &joints, &muscles)
        .with_context(|| format!("could not write {}", args.output.display()))?;
    let labelled = match &args.plot {
        Some(png) => Some(
            plot(&staged.stage(png), &samples, set)
                .with_context(|| format!("could not write {}", png.display()))?,
        ),
        None => None,
    };
    staged.commit()?;
    crate::say(args.output.display())?;
    if let Some(png) = &args.plot {
        if labelled == Some(false) {
            tell!(
                "myoface: warning: no TrueType font found, so {} has no text; install \
                 fonts-dejavu-core or set MYOFACE_FONT",
                png.display()
            );
        }
        crate::say(png.display())?;
    }
    Ok(())
}

fn write_csv(path: &Path, samples: &[Sample], joints: &[&str], muscles: &[&str]) -> Result<()> {
    let mut text = String::from("time_s,head_yaw_deg,head_pitch_deg,head_roll_deg");
    for j in joints.iter().take(JOINTS) {
        for axis in ["x", "y", "z"] {
            text.push_str(&format!(",{j}_{axis}_deg"));
        }
    }
    for m in muscles {
        text.push_str(&format!(",act_{m}"));
    }
    text.push('\n');
    for s in samples {
        text.push_str(&format!("{:.6}", s.time));
        for h in s.head {
            text.push_str(&format!(",{:.4}", h.to_degrees()));
        }
        for j in &s.joints {
            for v in j.to_array() {
                text.push_str(&format!(",{:.4}", v.to_degrees()));
            }
        }
        for a in &s.activations {
            text.push_str(&format!(",{a:.5}"));
        }
        text.push('\n');
    }
    crate::outputs::write_atomically(path, text.as_bytes())
}

/// Head yaw, pitch and roll against time, with the target as dashed lines, drawn into `path`.
/// Where the plot's time axis ends: at the last sample (a run of one 0.25 ms step had been
/// drawn on an axis to 1 ms), or at 1 ms for a trace of no time at all.
fn time_axis_end(samples: &[Sample]) -> f64 {
    samples
        .last()
        .map(|s| s.time)
        .filter(|&t| t > 0.0)
        .unwrap_or(1e-3)
}

fn plot(path: &Path, samples: &[Sample], target: HeadTarget) -> Result<bool> {
    let with_text = crate::register_font();
    let (w, h) = (900u32, 500u32);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("drawing {}: {e}", path.display());
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let t_end = time_axis_end(samples);
        let deg = |v: f64| v.to_degrees();
        let values = samples.iter().flat_map(|s| s.head.map(deg)).chain([
            deg(target.yaw),
            deg(target.pitch),
            deg(target.roll),
        ]);
        let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        let pad = ((hi - lo) * 0.1).max(2.0);
        let mut builder = ChartBuilder::on(&root);
        builder.margin(12);
        if with_text {
            builder
                .caption("Head orientation", ("sans-serif", 22))
                .x_label_area_size(42)
                .y_label_area_size(56);
        }
        let mut chart = builder
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
            .map_err(|e| err(&e))?;
        let mut mesh = chart.configure_mesh();
        if with_text {
            mesh.x_desc("time (s)").y_desc("angle (degrees)");
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw().map_err(|e| err(&e))?;
        let colours = [BLUE, RED, RGBColor(0, 150, 0)];
        let goals = [target.yaw, target.pitch, target.roll];
        for (k, name) in ["yaw", "pitch", "roll"].iter().enumerate() {
            let c = colours[k];
            let series = chart
                .draw_series(LineSeries::new(
                    samples.iter().map(|s| (s.time, deg(s.head[k]))),
                    c.stroke_width(2),
                ))
                .map_err(|e| err(&e))?;
            if with_text {
                series.label(*name).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
            }
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, deg(goals[k])), (t_end, deg(goals[k]))],
                    6,
                    4,
                    c.stroke_width(1),
                ))
                .map_err(|e| err(&e))?;
        }
        if with_text {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
    }
    let image = image::RgbImage::from_raw(w, h, rgb).context("image buffer")?;
    let bytes = crate::outputs::png_bytes(image.as_raw(), w, h, image::ExtendedColorType::Rgb8)?;
    crate::outputs::write_atomically(path, &bytes)?;
    Ok(with_text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_time_axis_ends_at_the_last_sample() {
        let at = |time: f64| Sample {
            time,
            head: [0.0; 3],
            joints: Default::default(),
            activations: Vec::new(),
        };
        assert_eq!(time_axis_end(&[at(0.0), at(0.00025)]), 0.00025);
        assert_eq!(time_axis_end(&[at(0.0), at(2.0)]), 2.0);
        assert_eq!(time_axis_end(&[at(0.0)]), 1e-3);
        assert_eq!(time_axis_end(&[]), 1e-3);
    }

    #[test]
    fn the_far_from_target_note_names_the_angle_and_its_likely_reason() {
        let deg = f64::to_radians;
        // A yaw past what the muscles hold.
        let note = far_from_target_note(HeadTarget::degrees(60.0, 0.0, 0.0), [deg(51.0), 0.0, 0.0])
            .expect("9 degrees off");
        assert!(
            note.contains("9.0 deg from its target's yaw of 60.0 deg"),
            "{note}"
        );
        assert!(note.contains("do not hold a yaw past about 51"), "{note}");
        // A pitch that a short run has not reached: no word of the yaw's limit.
        let note = far_from_target_note(HeadTarget::degrees(0.0, 30.0, 0.0), [0.0, deg(1.9), 0.0])
            .expect("28 degrees off");
        assert!(
            note.contains("from its target's pitch of 30.0 deg"),
            "{note}"
        );
        assert!(note.contains("too short") && !note.contains("51"), "{note}");
        // Within a degree: nothing to say.
        let near = far_from_target_note(
            HeadTarget::degrees(20.0, 0.0, -10.0),
            [deg(19.5), 0.0, deg(-10.4)],
        );
        assert_eq!(near, None);
    }

    #[test]
    fn angles_that_round_to_zero_are_shown_without_a_sign() {
        assert_eq!(format!("{:.1}", shown_degrees(-0.0004)), "0.0");
        assert_eq!(
            format!("{:.1}", shown_degrees(f64::to_radians(-0.2))),
            "-0.2"
        );
        assert_eq!(
            format!("{:.1}", shown_degrees(f64::to_radians(51.04))),
            "51.0"
        );
    }
}
