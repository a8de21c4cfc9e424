//! `myoface render`: solve the face for an expression or activation vector and draw it to a PNG,
//! a contact sheet of the six basic expressions, or a ramp (the dynamic simulation from neutral
//! to the expression) as PNG frames or a video.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use image::RgbaImage;
use indicatif::{ProgressBar, ProgressStyle};
use myoface::expressions::{Expression, ExpressionWeights};
use myoface::render::{Camera, HeadPose, RenderOptions, Renderer};
use myoface::tissue::cpu::{CpuSim, Threads};
use myoface::tissue::gpu::GpuSim;
use myoface::tissue::{Simulator, solve_equilibrium};
use myoface::{Activations, FaceModel, GpuContext};

use crate::{ActivationArgs, load_model, usage};

/// Intensities of the contact sheet's columns after neutral.
pub const SHEET_INTENSITIES: [f32; 3] = [1.0 / 3.0, 2.0 / 3.0, 1.0];

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("chosen_expression").args(["expression", "expression_file"])))]
pub struct RenderArgs {
    /// One of the six basic expressions: joy, sadness, surprise, fear, anger, disgust. Its
    /// muscle weights (data/expressions/NAME.json) are scaled by --intensity; --activations,
    /// --muscle and the jaw options are applied on top.
    #[arg(long)]
    expression: Option<String>,
    /// Your own expression weight file, in the format of data/expressions/*.json.
    #[arg(long, value_name = "FILE.json", conflicts_with = "expression")]
    expression_file: Option<PathBuf>,
    /// Intensity of the expression in [0, 1] (given alone, with no expression to scale, it is
    /// refused rather than ignored).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 1.0,
        requires = "chosen_expression"
    )]
    intensity: f32,
    #[command(flatten)]
    activations: ActivationArgs,
    /// Head yaw, degrees; positive turns the face toward the subject's right (viewer's left),
    /// the sign of OpenFace's pose_Ry.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    yaw: f32,
    /// Head pitch, degrees; positive lowers the chin (OpenFace's pose_Rx).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pitch: f32,
    /// Head roll, degrees; positive tilts the left ear toward the left shoulder (pose_Rz).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    roll: f32,
    /// Image width in pixels (a tile's width with --sheet).
    #[arg(long, allow_negative_numbers = true, default_value_t = 512)]
    width: u32,
    /// Image height in pixels (a tile's height with --sheet).
    #[arg(long, allow_negative_numbers = true, default_value_t = 512)]
    height: u32,
    /// MSAA samples, 1 or 4.
    #[arg(long, allow_negative_numbers = true, default_value_t = 4)]
    msaa: u32,
    /// Camera orbit about the vertical axis, degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    camera_yaw: f32,
    /// Camera elevation, degrees, -89 to 89.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    camera_pitch: f32,
    /// Camera distance from the middle of the face, mm, 50 to 100000.
    #[arg(long, allow_negative_numbers = true, default_value_t = Camera::default().distance_mm)]
    distance: f32,
    /// Vertical field of view, degrees, 1 to 150.
    #[arg(long, allow_negative_numbers = true, default_value_t = Camera::default().fov_y_deg)]
    fov: f32,
    /// Background colour: `#rrggbb` or `r,g,b` in 0..1.
    #[arg(long, default_value = "#8c8f94")]
    background: String,
    /// Write one contact sheet: a row per expression, neutral then the expression at
    /// intensities 1/3, 2/3 and 1.
    /// The sheet's expressions are the built-in ones, so the options that choose one
    /// (an expression, a file, an intensity, activations, the jaw) are refused with it rather
    /// than silently ignored.
    #[arg(long, conflicts_with_all = [
        "ramp", "expression", "expression_file", "intensity", "activations", "muscles",
        "jaw_rotation", "jaw_slide", "jaw_twist",
    ])]
    sheet: bool,
    /// Write the dynamic simulation from neutral to the expression over this time (`2s`,
    /// `1500ms`): the activations rise smoothly over the first half and hold. `-o` is a video
    /// (.mp4, .mov, .mkv, .webm, .avi; needs ffmpeg) or a folder for PNG frames.
    #[arg(long, value_name = "DURATION")]
    ramp: Option<String>,
    /// Frames per second of a ramp (refused without --ramp rather than ignored).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 30.0,
        requires = "ramp"
    )]
    fps: f32,
    /// Loop subdivision level of the face, 0 to 3 (default 1).
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(0..=3))]
    subdivision: Option<u32>,
    /// Solve the equilibrium with the CPU twin (the image is still drawn by the GPU).
    #[arg(long)]
    cpu: bool,
    /// Output file (PNG), or for --ramp a video file or folder.
    #[arg(short, long, default_value = "face.png")]
    output: PathBuf,
}

fn parse_background(text: &str) -> Result<[f32; 3]> {
    let bad = || {
        usage(format!(
            "--background {text}: expected #rrggbb or r,g,b with each in 0..1"
        ))
    };
    if let Some(hex) = text.strip_prefix('#') {
        if hex.len() != 6 {
            return Err(bad());
        }
        let c = |i: usize| {
            u8::from_str_radix(&hex[i..i + 2], 16)
                .map(|v| v as f32 / 255.0)
                .map_err(|_| bad())
        };
        return Ok([c(0)?, c(2)?, c(4)?]);
    }
    let parts: Vec<f32> = text
        .split(',')
        .map(|p| p.trim().parse::<f32>().map_err(|_| bad()))
        .collect::<Result<_>>()?;
    match parts[..] {
        [r, g, b] if [r, g, b].iter().all(|v| (0.0..=1.0).contains(v)) => Ok([r, g, b]),
        _ => Err(bad()),
    }
}

/// Parses `2s`, `1500ms` or a plain number of seconds into milliseconds.
pub fn parse_duration_ms(text: &str) -> Result<f32> {
    let t = text.trim();
    let (number, scale) = if let Some(ms) = t.strip_suffix("ms") {
        (ms, 1.0)
    } else if let Some(s) = t.strip_suffix('s') {
        (s, 1000.0)
    } else {
        (t, 1000.0)
    };
    let v: f32 = number.trim().parse().map_err(|_| {
        usage(format!(
            "--ramp {text}: expected a duration such as 2s or 1500ms"
        ))
    })?;
    let ms = v * scale;
    if !(ms.is_finite() && ms > 0.0 && ms <= 60_000.0) {
        return Err(usage(format!(
            "--ramp {text}: the duration must be above 0 and at most 60 s"
        )));
    }
    Ok(ms)
}

fn options(args: &RenderArgs) -> Result<RenderOptions> {
    let o = RenderOptions {
        width: args.width,
        height: args.height,
        msaa_samples: args.msaa,
        camera: Camera {
            yaw_deg: args.camera_yaw,
            pitch_deg: args.camera_pitch,
            distance_mm: args.distance,
            fov_y_deg: args.fov,
            ..Camera::default()
        },
        background: parse_background(&args.background)?,
        ..RenderOptions::default()
    };
    o.validate(MAX_SIDE).map_err(usage)?;
    let (sheet_w, sheet_h) = sheet_size(o.width, o.height);
    if args.sheet && sheet_w.max(sheet_h) > u64::from(MAX_SIDE) {
        return Err(usage(format!(
            "--sheet with tiles of {} x {}: the sheet would be {sheet_w} x {sheet_h} pixels, more \
             than {MAX_SIDE} a side; give a smaller --width and --height (its {} columns and {} \
             rows of tiles, each row under a label of an eighth of its height, at least 14 \
             pixels)",
            o.width,
            o.height,
            1 + SHEET_INTENSITIES.len(),
            Expression::ALL.len()
        )));
    }
    Ok(o)
}

fn weights(args: &RenderArgs) -> Result<Option<ExpressionWeights>> {
    if let Some(path) = &args.expression_file {
        crate::check_small_input_file(path, "--expression-file")?;
        return Ok(Some(ExpressionWeights::load(path).map_err(usage)?));
    }
    args.expression
        .as_deref()
        .map(|name| Expression::from_name(name).map(Expression::weights))
        .transpose()
        .map_err(usage)
}

fn target_activations(args: &RenderArgs) -> Result<Activations> {
    if !(0.0..=1.0).contains(&args.intensity) {
        return Err(usage(format!(
            "--intensity {}: expected a value in [0, 1]",
            args.intensity
        )));
    }
    let base = match weights(args)? {
        Some(w) => w.activations(args.intensity).map_err(usage)?,
        None => Activations::neutral(),
    };
    args.activations.apply(base)
}

/// Writes a PNG through a temporary file (see [`crate::outputs::write_atomically`]), so an
/// existing file is never left half-written.
pub fn save_png(image: &RgbaImage, path: &Path) -> Result<()> {
    let (w, h) = image.dimensions();
    let bytes = crate::outputs::png_bytes(image.as_raw(), w, h, image::ExtendedColorType::Rgba8)?;
    crate::outputs::write_atomically(path, &bytes)
}

/// The GPU kernel or the CPU twin.
enum Sim<'m> {
    Gpu(Box<GpuSim<'m>>),
    Cpu(CpuSim<'m>),
}

/// The face, the GPU and a simulator of either kind.
struct Scene<'m> {
    sim: Sim<'m>,
    renderer: Renderer,
}

impl<'m> Scene<'m> {
    fn new(
        gpu: &GpuContext,
        model: &'m FaceModel,
        options: &RenderOptions,
        cpu: bool,
    ) -> Result<Self> {
        let sim = if cpu {
            Sim::Cpu(CpuSim::new(model, Threads::All))
        } else {
            Sim::Gpu(Box::new(GpuSim::new(gpu, model)?))
        };
        Ok(Self {
            sim,
            renderer: Renderer::new(gpu, model, options)?,
        })
    }

    fn sim(&mut self) -> &mut dyn Simulator {
        match &mut self.sim {
            Sim::Gpu(s) => s.as_mut(),
            Sim::Cpu(s) => s,
        }
    }

    fn solve(&mut self, a: &Activations) -> Result<()> {
        let eq = solve_equilibrium(self.sim(), a)?;
        if !eq.converged {
            bail!(
                "{}; nothing was written",
                eq.failure_message(&self.sim().model().params)
            );
        }
        Ok(())
    }

    fn image(&mut self, head: HeadPose) -> Result<RgbaImage> {
        match &mut self.sim {
            // The GPU simulator's state buffer is drawn in place: no read-back of the state.
            Sim::Gpu(sim) => Ok(self.renderer.render_sim(sim, head)?),
            Sim::Cpu(sim) => {
                let jaw = sim.jaw().unwrap_or_default();
                let state = sim.state()?;
                Ok(self.renderer.render_state(&state, jaw, head)?)
            }
        }
    }
}

pub fn run(args: RenderArgs) -> Result<()> {
    let options = options(&args)?;
    let head = HeadPose {
        yaw_deg: args.yaw,
        pitch_deg: args.pitch,
        roll_deg: args.roll,
    };
    head.validate().map_err(usage)?;
    let target = if args.sheet {
        None
    } else {
        Some(target_activations(&args)?)
    };
    let ramp_ms = args.ramp.as_deref().map(parse_duration_ms).transpose()?;
    if ramp_ms.is_some() && !(args.fps.is_finite() && args.fps >= 1.0 && args.fps <= 240.0) {
        return Err(usage(format!("--fps {}: expected 1 to 240", args.fps)));
    }
    // A ramp is its frames, one a frame's interval after the other: one shorter than an
    // interval would be stretched to it (1 ms at 30 fps had made a video of a 33 ms ramp, 0.1 s
    // at 1.5 fps one of 0.67 s), and a longer one is rounded to whole intervals.
    if ramp_ms.is_some_and(|ms| ms / 1000.0 * args.fps < 1.0) {
        return Err(usage(format!(
            "--ramp {} at --fps {} is shorter than one frame ({:.1} ms); give a longer ramp or a \
             higher --fps",
            args.ramp.as_deref().unwrap_or_default(),
            args.fps,
            1000.0 / args.fps
        )));
    }
    // A ramp writes a video or a folder of PNG frames (which it creates).
    // (A folder created here goes again if the ramp writes nothing into it.)
    let _frames_dir = if ramp_ms.is_none() {
        crate::check_output_file(&args.output, "png", "a PNG image")?;
        None
    } else if args.output.extension().is_some() {
        // Before the model and the GPU are set up, as every output is checked.
        if video_extension(&args.output).is_none() {
            return Err(not_a_video_type(&args.output));
        }
        crate::check_output_folder(&args.output)?;
        None
    } else {
        Some(crate::outputs::check_output_dir(&args.output)?)
    };
    let mut inputs = args.activations.inputs();
    if let Some(file) = &args.expression_file {
        inputs.push(("--expression-file", file));
    }
    crate::outputs::check_distinct(&[("-o", &args.output)], &inputs)?;
    if ramp_ms.is_some() && args.output.extension().is_none() {
        check_ramp_folder(&args.output, &inputs)?;
    }
    let t = Instant::now();
    let (model, params) = load_model(args.subdivision)?;
    // The cause names the problem (no driver, a WGPU_ADAPTER_NAME that matches none, a limit
    // the adapter lacks).
    let gpu = GpuContext::new().context("could not set up the GPU, which the renderer needs")?;
    tell!(
        "myoface: face model at subdivision {} ({} vertices), GPU {} ({:.0?})",
        params.subdivision,
        model.vertex_count(),
        gpu.adapter_info.name,
        t.elapsed()
    );
    if !args.cpu {
        crate::cpu_driver_note(&gpu);
    }
    let mut scene = Scene::new(&gpu, &model, &options, args.cpu)?;
    if args.sheet {
        return sheet(&mut scene, head, &args.output);
    }
    let target = target.expect("set unless --sheet");
    if let Some(ms) = ramp_ms {
        // The frames take long: the first Ctrl-C or SIGTERM stops them tidily (see `interrupt`).
        let _checking = crate::interrupt::checking();
        return crate::interrupt::or_interrupted(ramp(
            &mut scene,
            &target,
            head,
            ms,
            args.fps,
            &args.output,
        ));
    }
    let t = Instant::now();
    scene.solve(&target)?;
    let image = scene.image(head)?;
    save_png(&image, &args.output)?;
    tell!("myoface: solved and drew the face ({:.2?})", t.elapsed());
    crate::say(args.output.display())?;
    Ok(())
}

fn progress(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(&format!("{what} {{bar:40}} {{pos}}/{{len}} {{eta}}"))
            .expect("a valid template"),
    );
    bar
}

/// The most pixels a side of any image `render` writes: a single render, a frame, or the whole
/// contact sheet.
const MAX_SIDE: u32 = 8192;

/// The height of a sheet's label row over tiles `h` pixels high.
fn sheet_label_height(h: u32) -> u32 {
    (h / 8).max(14)
}

/// The contact sheet's size for tiles of `w` x `h`: a column per intensity and neutral, a row
/// (tiles under their labels) per expression.
fn sheet_size(w: u32, h: u32) -> (u64, u64) {
    let cols = 1 + SHEET_INTENSITIES.len() as u64;
    let rows = Expression::ALL.len() as u64;
    (
        cols * u64::from(w),
        rows * u64::from(h + sheet_label_height(h)),
    )
}

fn sheet(scene: &mut Scene<'_>, head: HeadPose, output: &Path) -> Result<()> {
    let (w, h) = (
        scene.renderer.options().width,
        scene.renderer.options().height,
    );
    let label_h = sheet_label_height(h);
    let cols = 1 + SHEET_INTENSITIES.len() as u32;
    let rows = Expression::ALL.len() as u32;
    let (sheet_w, sheet_h) = sheet_size(w, h);
    // At most MAX_SIDE a side (`options` refuses more), so the sides fit a u32.
    let mut sheet = RgbaImage::from_pixel(
        sheet_w as u32,
        sheet_h as u32,
        image::Rgba([255, 255, 255, 255]),
    );
    let bar = progress((1 + rows * (cols - 1)) as u64, "sheet");
    scene.solve(&Activations::neutral())?;
    let neutral = scene.image(head)?;
    bar.inc(1);
    let mut labels = Vec::new();
    for (r, e) in Expression::ALL.into_iter().enumerate() {
        let y = r as u32 * (h + label_h);
        image::imageops::replace(&mut sheet, &neutral, 0, (y + label_h) as i64);
        labels.push((0, y, format!("{} 0 (neutral)", e.name())));
        let weights = e.weights();
        for (c, &s) in SHEET_INTENSITIES.iter().enumerate() {
            scene.solve(&weights.activations(s)?)?;
            let tile = scene.image(head)?;
            let x = (c as u32 + 1) * w;
            image::imageops::replace(&mut sheet, &tile, x as i64, (y + label_h) as i64);
            labels.push((x, y, format!("{} {:.2}", e.name(), s)));
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    draw_labels(&mut sheet, &labels, label_h, w)?;
    save_png(&sheet, output)?;
    crate::say(output.display())?;
    Ok(())
}

/// The smallest font a sheet's labels are drawn in, pixels.
const MIN_LABEL_PX: f64 = 4.0;

/// Writes the labels with plotters (the first system font; none drawn without one), in rows
/// `size` pixels high, each within its tile's `width`: the font is made smaller where the
/// widest label would run into the next tile (at 64 pixels a tile they overlapped).
fn draw_labels(
    sheet: &mut RgbaImage,
    labels: &[(u32, u32, String)],
    size: u32,
    width: u32,
) -> Result<()> {
    use plotters::prelude::*;
    if !crate::register_font() {
        tell!(
            "myoface: no TrueType font found (install fonts-dejavu-core); the sheet has no labels"
        );
        return Ok(());
    }
    let (w, h) = sheet.dimensions();
    let mut rgb: Vec<u8> = sheet.pixels().flat_map(|p| [p[0], p[1], p[2]]).collect();
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        let font_px = size as f64 * 0.7;
        let widest = labels
            .iter()
            .map(|(_, _, text)| {
                root.estimate_text_size(text, &("sans-serif", font_px).into_font().color(&BLACK))
                    .map(|(tw, _)| tw)
            })
            .try_fold(0, |most, tw| tw.map(|tw| most.max(tw)))
            .map_err(|e| anyhow::anyhow!("measuring a label failed: {e}"))?;
        // 6 pixels of margin at the left, as drawn, and 2 at the right.
        let room = f64::from(width.saturating_sub(8).max(1));
        let fitted = if f64::from(widest) > room {
            font_px * room / f64::from(widest)
        } else {
            font_px
        };
        // Below this a label is no text, and at under 8 pixels a tile its margin would already
        // start it in the next tile.
        if fitted < MIN_LABEL_PX {
            tell!(
                "myoface: the sheet's tiles ({width} pixels wide) are too narrow for labels; it \
                 has none"
            );
            return Ok(());
        }
        let style = ("sans-serif", fitted).into_font().color(&BLACK);
        for (x, y, text) in labels {
            root.draw(&Text::new(
                text.clone(),
                (*x as i32 + 6, *y as i32 + (size as i32) / 6),
                style.clone(),
            ))
            .map_err(|e| anyhow::anyhow!("drawing a label failed: {e}"))?;
        }
        root.present()
            .map_err(|e| anyhow::anyhow!("drawing the labels failed: {e}"))?;
    }
    for (p, c) in sheet.pixels_mut().zip(rgb.chunks(3)) {
        *p = image::Rgba([c[0], c[1], c[2], 255]);
    }
    Ok(())
}

const VIDEO_EXTENSIONS: [&str; 5] = ["mp4", "mov", "mkv", "webm", "avi"];

/// The file name of a ramp's frame `index`.
fn frame_name(index: usize) -> String {
    format!("frame_{index:05}.png")
}

/// A ramp's PNG frames: written into a hidden folder inside `dir` and moved into `dir` only
/// when the whole ramp is drawn, so that a ramp that fails leaves the frames of an earlier one
/// as they were. The hidden folder goes when this is dropped.
struct FrameFolder {
    dir: PathBuf,
    staging: PathBuf,
    /// A second signal removes the hidden folder too.
    _forced_stop: crate::interrupt::Temporary,
}

impl FrameFolder {
    fn open(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("could not create the folder {}", dir.display()))?;
        let staging = dir.join(format!(".myoface-{}-frames", std::process::id()));
        let _ = std::fs::remove_dir_all(&staging);
        let forced_stop = crate::interrupt::remove_on_forced_stop(&staging);
        std::fs::create_dir(&staging)
            .with_context(|| format!("could not create the folder {}", staging.display()))?;
        Ok(Self {
            dir: dir.to_owned(),
            staging,
            _forced_stop: forced_stop,
        })
    }

    /// Writes frame `index` into the hidden folder. Straight, with no temporary file and sync
    /// of its own, as `save_png` does for a lone image: the hidden folder is the temporary, and
    /// a write error still fails the ramp.
    fn write(&self, index: usize, image: &RgbaImage) -> Result<()> {
        let (w, h) = image.dimensions();
        let bytes =
            crate::outputs::png_bytes(image.as_raw(), w, h, image::ExtendedColorType::Rgba8)?;
        let path = self.staging.join(frame_name(index));
        std::fs::write(&path, bytes).with_context(|| format!("could not write {}", path.display()))
    }

    /// Moves frames `0..frames` into the folder and removes the ones an earlier, longer ramp
    /// left beyond them.
    fn commit(self, frames: usize) -> Result<PathBuf> {
        let _committing = crate::interrupt::committing();
        for index in 0..frames {
            let (from, to) = (
                self.staging.join(frame_name(index)),
                self.dir.join(frame_name(index)),
            );
            std::fs::rename(&from, &to)
                .with_context(|| format!("could not write {}", to.display()))?;
        }
        remove_stale_frames(&self.dir, frames)?;
        Ok(self.dir.clone())
    }
}

impl Drop for FrameFolder {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.staging);
    }
}

/// Where ramp frames go: PNG files in a folder, or raw RGBA into an ffmpeg encoder.
enum FrameSink {
    Folder(FrameFolder),
    Video(VideoSink),
}

/// ffmpeg encoding into a hidden file beside the video, renamed over it by [`FrameSink::finish`].
struct VideoSink {
    /// None once finished.
    child: Option<std::process::Child>,
    path: PathBuf,
    partial: PathBuf,
    /// A second signal removes the partial file too.
    _forced_stop: crate::interrupt::Temporary,
}

impl Drop for VideoSink {
    /// A ramp that stops before the end (an error, Ctrl-C, SIGTERM) stops ffmpeg, which would
    /// otherwise finish the partial file once its input closes, and removes that file.
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

/// The lower-case extension of a ramp's output, if it is a video's.
fn video_extension(output: &Path) -> Option<String> {
    output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .filter(|e| VIDEO_EXTENSIONS.contains(&e.as_str()))
}

/// The error for a ramp's output that has an extension, but not a video's.
fn not_a_video_type(output: &Path) -> anyhow::Error {
    usage(format!(
        "--ramp -o {}: `.{}` is not a video type ({}); give a folder for PNG frames",
        output.display(),
        output.extension().unwrap_or_default().to_string_lossy(),
        VIDEO_EXTENSIONS.join(", ")
    ))
}

impl FrameSink {
    fn open(output: &Path, w: u32, h: u32, fps: f32) -> Result<Self> {
        match (video_extension(output), output.extension()) {
            (Some(_), _) => {
                if w % 2 == 1 || h % 2 == 1 {
                    // yuv420p halves the colour's resolution, so its sides must be even.
                    tell!(
                        "myoface: the video is {} x {}: its sides must be even, so each frame \
                         of {w} x {h} gets a black row or column at its bottom or right",
                        w.next_multiple_of(2),
                        h.next_multiple_of(2)
                    );
                }
                let partial = crate::outputs::temporary_beside(output, "partial");
                let child = Command::new("ffmpeg")
                    // -xerror: without it ffmpeg 5.1 exits 0 when it cannot finish the file
                    // (a full disk at the trailer), and the broken file would replace the old.
                    .args([
                        "-loglevel",
                        "error",
                        "-xerror",
                        "-y",
                        "-f",
                        "rawvideo",
                        "-pix_fmt",
                        "rgba",
                    ])
                    .args([
                        "-s",
                        &format!("{w}x{h}"),
                        "-r",
                        &format!("{fps}"),
                        "-i",
                        "-",
                    ])
                    .args([
                        "-pix_fmt",
                        "yuv420p",
                        "-vf",
                        "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                    ])
                    .arg(&partial)
                    .stdin(Stdio::piped())
                    .stdout(Stdio::null())
                    .stderr(Stdio::inherit())
                    .spawn()
                    .context(
                        "could not start ffmpeg to write the video; install it (Debian: apt-get \
                         install ffmpeg) or give a folder for PNG frames",
                    )?;
                Ok(Self::Video(VideoSink {
                    child: Some(child),
                    path: output.to_owned(),
                    _forced_stop: crate::interrupt::remove_on_forced_stop(&partial),
                    partial,
                }))
            }
            (None, Some(_)) => Err(not_a_video_type(output)),
            (None, None) => Ok(Self::Folder(FrameFolder::open(output)?)),
        }
    }

    fn push(&mut self, index: usize, image: &RgbaImage) -> Result<()> {
        match self {
            Self::Folder(f) => f.write(index, image),
            Self::Video(v) => v
                .child
                .as_mut()
                .and_then(|c| c.stdin.as_mut())
                .expect("stdin is piped until the end")
                .write_all(image.as_raw())
                .context("ffmpeg stopped taking frames"),
        }
    }

    /// Closes the sink after `frames` frames (numbered from 0).
    fn finish(self, frames: usize) -> Result<PathBuf> {
        match self {
            Self::Folder(f) => f.commit(frames),
            Self::Video(mut v) => {
                let mut child = v.child.take().expect("not finished yet");
                drop(child.stdin.take());
                let status = child.wait().context("waiting for ffmpeg")?;
                if !status.success() {
                    let _ = std::fs::remove_file(&v.partial);
                    bail!("ffmpeg failed ({status}) writing {}", v.path.display());
                }
                let _committing = crate::interrupt::committing();
                std::fs::rename(&v.partial, &v.path)
                    .with_context(|| format!("could not write {}", v.path.display()))?;
                Ok(v.path.clone())
            }
        }
    }
}

/// The index of a ramp frame's file name, `frame_NNNNN.png`.
fn frame_index(name: &std::ffi::OsStr) -> Option<usize> {
    name.to_str()
        .and_then(|n| n.strip_prefix("frame_"))
        .and_then(|n| n.strip_suffix(".png"))
        .filter(|n| n.len() == 5 && n.bytes().all(|b| b.is_ascii_digit()))
        .and_then(|n| n.parse::<usize>().ok())
}

/// Fails before any work when a ramp into `dir` would replace or remove a file it must not: a
/// ramp replaces each `frame_NNNNN.png` of the folder up to its length and removes those past it
/// ([`remove_stale_frames`]), so every such file is an output, and none may be read-only or one
/// of the `inputs`, nor a folder.
fn check_ramp_folder(dir: &Path, inputs: &[(&str, &Path)]) -> Result<()> {
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("could not list {}", dir.display()))?;
    for entry in entries.filter_map(|e| e.ok()) {
        if frame_index(&entry.file_name()).is_none() {
            continue;
        }
        let path = entry.path();
        let kind = entry.file_type().ok();
        if kind.is_some_and(|t| t.is_dir()) {
            // A frame's rename onto it would fail halfway through the ramp's commit.
            return Err(usage(format!(
                "{}: is a folder named like a ramp's frame; move it, or give another folder",
                path.display()
            )));
        }
        // A link is replaced by the frame's rename, and what it points to stays.
        if !kind.is_some_and(|t| t.is_symlink()) {
            crate::outputs::check_distinct(&[("the ramp's frame", &path)], inputs)?;
        }
        if crate::outputs::is_read_only(&path) {
            return Err(usage(format!(
                "{}: is read-only, and a ramp into {} replaces or removes every frame_NNNNN.png \
                 in it; make it writable, or give another folder",
                path.display(),
                dir.display()
            )));
        }
    }
    Ok(())
}

/// Removes the frames `frame_NNNNN.png` numbered `frames` and above that an earlier, longer
/// ramp left in `dir`: beside the new ones they would read as its end. Other files stay.
fn remove_stale_frames(dir: &Path, frames: usize) -> Result<()> {
    let mut removed = 0;
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("could not list {}", dir.display()))?;
    for entry in entries.filter_map(|e| e.ok()) {
        // A folder named like a frame is not one of ours.
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            continue;
        }
        if frame_index(&entry.file_name()).is_some_and(|i| i >= frames) {
            std::fs::remove_file(entry.path())
                .with_context(|| format!("could not remove {}", entry.path().display()))?;
            removed += 1;
        }
    }
    if removed > 0 {
        tell!(
            "myoface: removed {removed} frames of an earlier, longer ramp from {}",
            dir.display()
        );
    }
    Ok(())
}

/// Smooth rise from 0 to 1 over [0, 1].
fn smoothstep(t: f32) -> f32 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn ramp(
    scene: &mut Scene<'_>,
    target: &Activations,
    head: HeadPose,
    duration_ms: f32,
    fps: f32,
    output: &Path,
) -> Result<()> {
    let o = *scene.renderer.options();
    let frames = (duration_ms / 1000.0 * fps).round().max(1.0) as usize;
    let dt = scene.sim().model().params.time_step_ms;
    let mut sink = FrameSink::open(output, o.width, o.height, fps)?;
    scene.solve(&Activations::neutral())?;
    let bar = progress(frames as u64 + 1, "ramp");
    sink.push(0, &scene.image(head)?)?;
    bar.inc(1);
    let neutral = Activations::neutral();
    let mut done_ms = 0.0f32;
    for k in 1..=frames {
        crate::interrupt::check()?;
        let t_ms = k as f32 * 1000.0 / fps;
        let s = smoothstep(t_ms / (0.5 * duration_ms));
        let values: Vec<f32> = neutral
            .as_slice()
            .iter()
            .zip(target.as_slice())
            .map(|(a, b)| a + (b - a) * s)
            .collect();
        let a = Activations::from_slice(&values)?;
        let steps = ((t_ms - done_ms) / dt).round() as u32;
        let r = scene.sim().run_dynamics(steps, &a)?;
        done_ms += steps as f32 * dt;
        if !r.is_finite() {
            bail!("the simulation became unstable at {t_ms:.0} ms");
        }
        sink.push(k, &scene.image(head)?)?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let path = sink.finish(frames + 1)?;
    crate::say(path.display())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ramp's frames replace the folder's only on commit: dropped before (the ramp failed),
    /// the earlier frames stay and the hidden folder goes; committed, the new ones are in and
    /// the earlier ramp's extra frames are gone.
    #[test]
    fn ramp_frames_replace_the_old_ones_only_when_the_ramp_is_done() {
        let dir = std::env::temp_dir().join(format!("myoface-frames-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for i in 0..3 {
            std::fs::write(dir.join(frame_name(i)), format!("old {i}")).unwrap();
        }
        let names = || {
            let mut n: Vec<String> = std::fs::read_dir(&dir)
                .unwrap()
                .map(|e| e.unwrap().file_name().into_string().unwrap())
                .collect();
            n.sort();
            n
        };
        let frame = RgbaImage::from_pixel(4, 4, image::Rgba([10, 20, 30, 255]));
        {
            let folder = FrameFolder::open(&dir).unwrap();
            folder.write(0, &frame).unwrap();
            folder.write(1, &frame).unwrap();
            // Dropped: as when the ramp fails at its third frame.
        }
        assert_eq!(names(), [frame_name(0), frame_name(1), frame_name(2)]);
        assert_eq!(
            std::fs::read_to_string(dir.join(frame_name(0))).unwrap(),
            "old 0"
        );
        let folder = FrameFolder::open(&dir).unwrap();
        folder.write(0, &frame).unwrap();
        folder.write(1, &frame).unwrap();
        folder.commit(2).unwrap();
        assert_eq!(names(), [frame_name(0), frame_name(1)]);
        assert_eq!(
            image::open(dir.join(frame_name(1))).unwrap().to_rgba8(),
            frame
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn durations_and_colours_parse() {
        assert_eq!(parse_duration_ms("2s").unwrap(), 2000.0);
        assert_eq!(parse_duration_ms("1500ms").unwrap(), 1500.0);
        assert_eq!(parse_duration_ms("0.5").unwrap(), 500.0);
        assert!(parse_duration_ms("-1s").is_err());
        assert!(parse_duration_ms("soon").is_err());
        assert_eq!(parse_background("#ff0000").unwrap(), [1.0, 0.0, 0.0]);
        assert_eq!(parse_background("0,0.5,1").unwrap(), [0.0, 0.5, 1.0]);
        assert!(parse_background("#12").is_err());
        assert!(parse_background("2,0,0").is_err());
    }
}
