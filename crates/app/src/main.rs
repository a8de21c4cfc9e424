//! The `myoface` command-line program.
//!
//! Exit codes: 0 ok, 1 the work failed, 2 bad usage (including invalid activation values), 130
//! stopped by Ctrl-C and 143 by SIGTERM (see `interrupt`).
//!
//! Messages to the user go to standard error through [`tell!`], what a command produces
//! (the names of the files written, the muscle list) to standard output through [`say`].

/// `eprintln!` that never panics: a message to a standard error that cannot be written (a full
/// device, a terminal that has gone) is dropped, and the command ends as it would have.
/// `eprintln!` panicked there, turning an exit code of 0, 1 or 2 into 101 and, in a signal's
/// handler, ending the thread with a stop begun.
macro_rules! tell {
    ($($message:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($message)*);
    }};
}

mod detect;
mod interrupt;
mod neck;
mod outputs;
mod render;
mod train;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use myoface::tissue::cpu::{CpuSim, Threads};
use myoface::tissue::gpu::GpuSim;
use myoface::tissue::{Simulator, glb, muscles, solve_equilibrium};
use myoface::{Activations, FaceModel, GpuContext, TissueParams};
pub(crate) use outputs::{check_output_file, check_output_folder};

#[derive(Parser)]
#[command(
    name = "myoface",
    version,
    about = "Facial expressions on a biomechanical face"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve the face to equilibrium for a set of muscle activations and write it as glTF (.glb).
    ///
    /// Activations start neutral (all muscles relaxed, jaw closed and centred). A JSON file
    /// (`--activations`) is applied first, then `--muscle` and the jaw options. Names are
    /// muscle pairs (both sides), `{pair}_left` / `{pair}_right`, or the jaw controls; see
    /// `--list-muscles`.
    Sim(SimArgs),
    /// Train the AU-to-muscle network on (AUs, activations) pairs and write its weights.
    ///
    /// Writes the weights (safetensors: plain f32 arrays that numpy reads), the loss curve as
    /// CSV and as a PNG plot. Defaults are design section 7's: MSE, Adam at 0.01 (decayed by a
    /// cosine to 0 unless `--schedule constant`), batch 32, 100 epochs, 10% held out.
    Train(train::TrainArgs),
    /// Turn the head to a target with the neuromuscular neck and write the time series.
    ///
    /// The neck: the skull on C1 to C7 over a fixed T1, 72 Hill-type muscles, a voluntary
    /// controller at 25 Hz and a reflex controller at 4 kHz. Writes a CSV of the head's
    /// orientation, the joint rotations and the muscle activations over time, and with
    /// `--plot` a PNG of the head's angles.
    Neck(neck::NeckArgs),
    /// Read the action units and head pose of the faces in photos and videos into an
    /// OpenFace-style CSV.
    ///
    /// Runs MediaPipe's FaceLandmarker networks on the project's own TFLite interpreter: face
    /// detection, 478 landmarks, 52 blendshapes, head pose, and 17 AU intensities (0-5) with
    /// presence flags. Every row names its input file. An input that cannot be read is reported
    /// and the others are still written (exit code 1).
    Detect(detect::DetectArgs),
    /// Draw the face for an expression or a set of activations to a PNG, a contact sheet of
    /// the six basic expressions (--sheet), or a ramp from neutral as frames or a video (--ramp).
    ///
    /// The face is solved to equilibrium on the GPU (or with --cpu the CPU twin) and drawn by
    /// the wgpu rasteriser straight from the simulation's buffer, with the head turned by
    /// --yaw/--pitch/--roll.
    Render(Box<render::RenderArgs>),
}

/// Activation options shared by `sim` and `render`: a JSON file first, then `--muscle` and the
/// jaw options on top.
#[derive(clap::Args)]
pub(crate) struct ActivationArgs {
    /// JSON file: an array of the 56 values, or an object mapping names (a pair's name sets both
    /// sides) to values, applied in the file's order; a name given twice is an error.
    #[arg(long, value_name = "FILE.json")]
    activations: Option<PathBuf>,
    /// A muscle activation in [0, 1], e.g. `zygomaticus_major=0.8`; may be repeated, setting
    /// each value once (a pair's name sets both sides).
    #[arg(long = "muscle", value_name = "NAME=VALUE")]
    muscles: Vec<String>,
    /// Jaw opening in [0, 1] (1 = 26 degrees).
    #[arg(long, allow_negative_numbers = true)]
    jaw_rotation: Option<f32>,
    /// Jaw protrusion in [0, 1], 0.5 neutral.
    #[arg(long, allow_negative_numbers = true)]
    jaw_slide: Option<f32>,
    /// Jaw lateral deviation in [0, 1], 0.5 neutral.
    #[arg(long, allow_negative_numbers = true)]
    jaw_twist: Option<f32>,
}

#[derive(clap::Args)]
struct SimArgs {
    #[command(flatten)]
    activations: ActivationArgs,
    /// Loop subdivision level of the face, 0 to 3 (default 1).
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(0..=3))]
    subdivision: Option<u32>,
    /// Solve with the CPU twin instead of the GPU kernel.
    #[arg(long)]
    cpu: bool,
    /// Output file.
    #[arg(short, long, default_value = "face.glb")]
    output: PathBuf,
    /// Print the names of the 56 activations and exit (given alone: an option beside it would
    /// be ignored).
    #[arg(long, exclusive = true)]
    list_muscles: bool,
}

/// An error that is the user's input, not the program's work: exit code 2.
#[derive(Debug)]
struct UsageError(String);
impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for UsageError {}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        // A log line that standard error cannot take is dropped, as `tell!` drops a message:
        // tracing-subscriber reports such a failure with `eprintln!`, which panics there.
        .log_internal_errors(false)
        .init();
    let cli = Cli::parse();
    interrupt::install();
    let result = match cli.command {
        Command::Sim(args) => sim(args),
        Command::Train(args) => train::run(args),
        Command::Neck(args) => neck::run(args),
        Command::Detect(args) => detect::run(args),
        Command::Render(args) => render::run(*args),
    };
    interrupt::claim_the_exit();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tell!("error: {}", message(&e));
            if e.downcast_ref::<UsageError>().is_some() {
                ExitCode::from(2)
            } else if e.downcast_ref::<interrupt::Interrupted>().is_some() {
                ExitCode::from(interrupt::exit_code())
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// Registers the plots' font ([`myoface::mlp::train::register_font`]) and warns, once, when
/// the font that `MYOFACE_FONT` names could not be used: the user chose it.
pub(crate) fn register_font() -> bool {
    static WARNED: std::sync::Once = std::sync::Once::new();
    let found = myoface::mlp::train::register_font();
    if let Some(problem) = myoface::mlp::train::chosen_font_problem() {
        WARNED.call_once(|| {
            tell!(
                "myoface: warning: {problem}; {}",
                if found {
                    "a system font is used instead"
                } else {
                    "no other font was found either"
                }
            )
        });
    }
    found
}

/// An error and its causes, `outer: cause: ...`, each cause left out where the message before
/// it already ends with it: the libraries' errors show their cause in their own text and give
/// it as their source as well, and `{:#}` printed it twice ("No space left on device" twice
/// after a failed write).
fn message(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !(text == cause || text.ends_with(&format!(": {cause}"))) {
            text = format!("{text}: {cause}");
        }
    }
    text
}

/// The face model at a subdivision level (the default when `None`); a bad level is a usage
/// error.
pub(crate) fn load_model(subdivision: Option<u32>) -> Result<(FaceModel, TissueParams)> {
    let mut params = TissueParams::default();
    if let Some(level) = subdivision {
        params.subdivision = level;
    }
    params.validate().map_err(usage)?;
    Ok((FaceModel::load_default(&params)?, params))
}

/// Fails before any work when an input file (`what`, e.g. `--data`) is missing or is not a
/// regular file: a device such as /dev/zero would be read until memory runs out. A usage error.
pub(crate) fn check_input_file(path: &std::path::Path, what: &str) -> Result<()> {
    if path.is_file() {
        Ok(())
    } else if path.exists() {
        Err(usage(format!(
            "{what} {}: not a regular file",
            path.display()
        )))
    } else {
        Err(usage(format!("{what} {}: no such file", path.display())))
    }
}

/// The most a small JSON input (an activation vector, an expression's weights: a few hundred
/// bytes) may hold, bytes: anything larger is another file given by mistake, refused before it
/// is read into memory.
pub(crate) const SMALL_INPUT_MAX_BYTES: u64 = 1 << 20;

/// [`check_input_file`], and at most [`SMALL_INPUT_MAX_BYTES`] long.
pub(crate) fn check_small_input_file(path: &std::path::Path, what: &str) -> Result<()> {
    check_input_file(path, what)?;
    let len = std::fs::metadata(path)
        .with_context(|| format!("could not read {what} {}", path.display()))?
        .len();
    if len > SMALL_INPUT_MAX_BYTES {
        return Err(usage(format!(
            "{what} {}: {len} bytes, more than the {SMALL_INPUT_MAX_BYTES} such a file may \
             hold; is it the right file?",
            path.display()
        )));
    }
    Ok(())
}

/// Prints a line of the program's output on standard output: the names of the files written,
/// or the muscle list. A reader that has gone away (`| head -1`) is no error, since everything
/// is written; any other failure (`> /dev/full`) is an error that names it, where `println!`
/// would panic.
pub(crate) fn say(line: impl std::fmt::Display) -> Result<()> {
    use std::io::Write;
    match writeln!(std::io::stdout(), "{line}") {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::anyhow!("could not write to standard output: {e}"))
        }
        _ => Ok(()),
    }
}

pub(crate) fn usage(e: impl std::fmt::Display) -> anyhow::Error {
    UsageError(e.to_string()).into()
}

impl ActivationArgs {
    /// The activations: `base`, then the file, `--muscle` and the jaw options applied on top.
    pub(crate) fn apply(&self, base: Activations) -> Result<Activations> {
        activations_from(self, base)
    }

    /// The inputs these options read, as [`outputs::check_distinct`] takes them.
    pub(crate) fn inputs(&self) -> Vec<(&'static str, &std::path::Path)> {
        self.activations
            .iter()
            .map(|p| ("--activations file", p.as_path()))
            .collect()
    }
}

/// An activation read from JSON as `f32`, when it lies in [0, 1]; otherwise bad usage that
/// shows the number as JSON writes it, not as `f32` (1e39 is 1e+39, not infinity).
fn in_unit_range(
    v: f64,
    written: &serde_json::Value,
    what: impl FnOnce() -> String,
) -> Result<f32> {
    // In f32, as the face holds it: 1.0000000001 is 1.
    if (0.0..=1.0).contains(&(v as f32)) {
        Ok(v as f32)
    } else {
        Err(usage(format!("{} is {written}, outside [0, 1]", what())))
    }
}

fn activations_from(args: &ActivationArgs, base: Activations) -> Result<Activations> {
    let mut a = base;
    if let Some(path) = &args.activations {
        check_small_input_file(path, "--activations")?;
        let bytes = std::fs::read(path)
            .with_context(|| format!("could not read the activations file {}", path.display()))?;
        // A file's content that is not text is bad usage (exit code 2), as bad JSON is.
        let text = String::from_utf8(bytes).map_err(|e| {
            usage(format!(
                "{} is not UTF-8 text (from byte offset {} on); save it as UTF-8",
                path.display(),
                e.utf8_error().valid_up_to()
            ))
        })?;
        // Notepad's byte-order mark is not JSON, but it is not the user's mistake either.
        let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
        let json: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| usage(format!("{} is not valid JSON: {e}", path.display())))?;
        match json {
            serde_json::Value::Array(values) => {
                let v: Vec<f32> = values
                    .iter()
                    .enumerate()
                    .map(|(i, x)| {
                        let name = muscles::activation_name(i)
                            .map(|n| format!(" ({n})"))
                            .unwrap_or_default();
                        let f = x.as_f64().ok_or_else(|| {
                            usage(format!(
                                "{}: value {i}{name} is {x}, not a number",
                                path.display()
                            ))
                        })?;
                        in_unit_range(f, x, || format!("{}: value {i}{name}", path.display()))
                    })
                    .collect::<Result<_>>()?;
                a = Activations::from_slice(&v)
                    .map_err(|e| usage(format!("{}: {e}", path.display())))?;
            }
            serde_json::Value::Object(_) => {
                // Read again as entries: the map above kept only the last of a name given twice.
                #[derive(serde::Deserialize)]
                struct Entries(
                    #[serde(deserialize_with = "myoface::expressions::unique_entries")]
                    Vec<(String, serde_json::Value)>,
                );
                let Entries(entries) = serde_json::from_str(text)
                    .map_err(|e| usage(format!("{}: {e}", path.display())))?;
                for (name, value) in entries {
                    let v = value.as_f64().ok_or_else(|| {
                        usage(format!(
                            "{}: value of `{name}` is not a number",
                            path.display()
                        ))
                    })?;
                    // The name first, then the value as the file gives it.
                    Activations::indices_of(&name)
                        .map_err(|e| usage(format!("{}: {e}", path.display())))?;
                    let v = in_unit_range(v, &value, || {
                        format!("{}: value of `{name}`", path.display())
                    })?;
                    a.set(&name, v)
                        .map_err(|e| usage(format!("{}: {e}", path.display())))?;
                }
            }
            _ => {
                return Err(usage(format!(
                    "{}: expected an array of 56 numbers or an object of name: value",
                    path.display()
                )));
            }
        }
    }
    // What --muscle has set, by index: a value given twice (directly or through a pair's
    // name) would be a guess at which was meant, as a name twice in --activations is.
    let mut set_by_option: Vec<(usize, &str)> = Vec::new();
    for m in &args.muscles {
        let (name, text) = m
            .split_once('=')
            .filter(|(name, _)| !name.trim().is_empty())
            .ok_or_else(|| usage(format!("--muscle {m}: expected NAME=VALUE")))?;
        let value: f32 = text
            .trim()
            .parse()
            .map_err(|_| usage(format!("--muscle {m}: `{text}` is not a number")))?;
        // The name first; then a value out of range as it was typed (1e40 parses to infinity,
        // 1e38 prints with 39 digits). NaN is `set`'s to refuse.
        let indices = Activations::indices_of(name.trim()).map_err(usage)?;
        for i in indices {
            if let Some((_, before)) = set_by_option.iter().find(|(j, _)| *j == i) {
                return Err(usage(format!(
                    "--muscle {m}: {} is already set by --muscle {before}",
                    muscles::activation_name(i).unwrap_or_default()
                )));
            }
            set_by_option.push((i, m));
        }
        if !value.is_nan() && !(0.0..=1.0).contains(&value) {
            return Err(usage(format!(
                "--muscle {m}: `{}` is outside [0, 1]",
                text.trim()
            )));
        }
        a.set(name.trim(), value).map_err(usage)?;
    }
    for (name, v) in [
        ("jaw_rotation", args.jaw_rotation),
        ("jaw_slide", args.jaw_slide),
        ("jaw_twist", args.jaw_twist),
    ] {
        if let Some(v) = v {
            let i = Activations::indices_of(name).map_err(usage)?[0];
            if let Some((_, m)) = set_by_option.iter().find(|(j, _)| *j == i) {
                return Err(usage(format!(
                    "--{} and --muscle {m} both set {name}; give one",
                    name.replace('_', "-")
                )));
            }
            a.set(name, v).map_err(usage)?;
        }
    }
    Ok(a)
}

/// Says so when the equilibrium is about to be solved by a GPU driver that runs on the CPU,
/// where the CPU twin is faster.
pub(crate) fn cpu_driver_note(gpu: &GpuContext) {
    if gpu.is_cpu_driver() {
        tell!(
            "myoface: note: {} is a Vulkan driver that runs on the CPU; here `--cpu` (the CPU \
             twin) solves the face faster (2 to 6 times on the machines we measured)",
            gpu.adapter_info.name
        );
    }
}

fn sim(args: SimArgs) -> Result<()> {
    if args.list_muscles {
        for (i, name) in muscles::activation_names().iter().enumerate() {
            let aus = muscles::MUSCLES
                .get(i / 2)
                .filter(|_| i < muscles::MUSCLE_COUNT)
                .map(|m| format!("  AU {:?}", m.action_units))
                .unwrap_or_default();
            crate::say(format_args!("{i:2} {name}{aus}"))?;
        }
        return Ok(());
    }
    let activations = args.activations.apply(Activations::neutral())?;
    check_output_file(&args.output, "glb", "binary glTF")?;
    outputs::check_distinct(&[("-o", &args.output)], &args.activations.inputs())?;
    let t = Instant::now();
    let (model, params) = load_model(args.subdivision)?;
    tell!(
        "myoface: face model at subdivision {}: {} vertices, {} nodes, {} springs ({:.0?})",
        params.subdivision,
        model.vertex_count(),
        model.node_count(),
        model.unique_springs,
        t.elapsed()
    );
    let t = Instant::now();
    let (eq, state, device) = if args.cpu {
        let mut sim = CpuSim::new(&model, Threads::All);
        let eq = solve_equilibrium(&mut sim, &activations)?;
        (eq, sim.state()?, "CPU twin".to_string())
    } else {
        // The cause names the problem (no driver, a WGPU_ADAPTER_NAME that matches none, a
        // limit the adapter lacks).
        let gpu = GpuContext::new()
            .context("could not set up the GPU (--cpu runs the CPU twin instead)")?;
        let name = gpu.adapter_info.name.clone();
        cpu_driver_note(&gpu);
        let mut sim = GpuSim::new(&gpu, &model)?;
        let eq = solve_equilibrium(&mut sim, &activations)?;
        (eq, sim.state()?, format!("GPU ({name})"))
    };
    tell!(
        "myoface: equilibrium on {device}: {} iterations, residual {:.2e} mm, {:.2?}",
        eq.iterations,
        eq.residual_mm,
        t.elapsed()
    );
    if !eq.converged {
        bail!("{}; nothing was written", eq.failure_message(&params));
    }
    // The renderer's skin texture, so that a viewer paints the skin as `myoface render` does.
    let size = myoface::render::SKIN_TEXTURE_SIZE;
    let texels = myoface::render::skin_texture::paint(&model.surface.uvs, size);
    let skin = outputs::png_bytes(&texels, size, size, image::ExtendedColorType::Rgba8)?;
    glb::write_glb(&model, &state, activations.jaw(), Some(&skin), &args.output)?;
    crate::say(args.output.display())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_already_in_the_message_is_not_repeated() {
        let io = std::io::Error::new(std::io::ErrorKind::StorageFull, "No space left on device");
        let e = anyhow::Error::new(myoface::mlp::MlpError::Io {
            path: "staged.safetensors".into(),
            source: io,
        })
        .context("could not write w.safetensors");
        assert_eq!(
            message(&e),
            "could not write w.safetensors: staged.safetensors: No space left on device"
        );
        // A cause that the message does not show yet is still given.
        let e = anyhow::anyhow!("disk full").context("could not write w.safetensors");
        assert_eq!(message(&e), "could not write w.safetensors: disk full");
    }
}
