//! `myoface render` as a user runs it (on lavapipe in CI): an expression to a PNG, the head
//! pose read back by `myoface detect` with the same signs, the contact sheet, a ramp as PNG
//! frames and as a video, and bad options refused with exit code 2 without touching an existing
//! output.

mod common;

use common::{myoface, scratch};
use myoface::au_detect::openface::read_csv;

fn render(args: &[&str]) -> std::process::Output {
    let out = myoface(&[&["render"], args].concat());
    assert!(
        out.status.success(),
        "render {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn an_expression_renders_to_a_png_that_differs_from_neutral() {
    let dir = scratch("render", "png");
    let joy = dir.join("joy.png");
    let neutral = dir.join("neutral.png");
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    render(&[
        "--expression",
        "joy",
        "--intensity",
        "0.8",
        "--width",
        "160",
        "--height",
        "128",
        "-o",
        &s(&joy),
    ]);
    render(&["--width", "160", "--height", "128", "-o", &s(&neutral)]);
    let a = image::open(&joy).unwrap().to_rgba8();
    let b = image::open(&neutral).unwrap().to_rgba8();
    assert_eq!(a.dimensions(), (160, 128));
    let differing = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    assert!(
        differing > 100,
        "joy and neutral differ in only {differing} pixels"
    );
    // The face is in the middle, the background at the corners.
    assert_eq!(a.get_pixel(0, 0), &image::Rgba([0x8c, 0x8f, 0x94, 255]));
    assert_ne!(a.get_pixel(80, 64), a.get_pixel(0, 0));
}

#[test]
fn the_head_pose_reads_back_through_detect_with_the_same_signs() {
    let dir = scratch("render", "pose");
    let png = dir.join("turned.png");
    let csv = dir.join("turned.csv");
    render(&[
        "--yaw",
        "20",
        "--pitch",
        "10",
        "--roll",
        "-12",
        "-o",
        png.to_str().unwrap(),
    ]);
    let out = myoface(&["detect", png.to_str().unwrap(), "-o", csv.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = read_csv(&csv).unwrap();
    assert_eq!(rows.len(), 1);
    let (_, r) = rows[0].pose.expect("a pose");
    let deg = r.map(f32::to_degrees);
    println!(
        "read back pose_Rx {:.1}, pose_Ry {:.1}, pose_Rz {:.1} degrees",
        deg[0], deg[1], deg[2]
    );
    for (got, want, name) in [
        (deg[0], 10.0, "pitch"),
        (deg[1], 20.0, "yaw"),
        (deg[2], -12.0, "roll"),
    ] {
        assert!(
            (got - want).abs() <= 6.0,
            "{name}: rendered {want} degrees, read back {got:.1}"
        );
    }
}

#[test]
fn the_sheet_has_a_row_per_expression_and_a_column_per_intensity() {
    let dir = scratch("render", "sheet");
    let sheet = dir.join("sheet.png");
    render(&[
        "--sheet",
        "--width",
        "64",
        "--height",
        "48",
        "-o",
        sheet.to_str().unwrap(),
    ]);
    let img = image::open(&sheet).unwrap();
    // Four columns (neutral, 1/3, 2/3, 1), six rows of a 14-pixel label over a 48-pixel tile.
    assert_eq!((img.width(), img.height()), (4 * 64, 6 * (48 + 14)));
    // Each label is drawn within its tile: the last two columns of every tile's label row have
    // no ink (at 64 pixels a tile "sadness 0 (neutral)" had run into the next). Where a font is
    // installed (the test command installs one), every label has ink.
    let img = img.to_luma8();
    let inked = |x0: u32, x1: u32, row: u32| {
        (x0..x1).any(|x| (row * 62..row * 62 + 14).any(|y| img.get_pixel(x, y)[0] < 160))
    };
    let fonts = std::path::Path::new("/usr/share/fonts/truetype/dejavu").is_dir();
    for row in 0..6 {
        for col in 0..4 {
            let x = col * 64;
            assert!(!inked(x + 62, x + 64, row), "label {row}, {col} runs over");
            assert!(
                !fonts || inked(x, x + 62, row),
                "label {row}, {col} is not drawn"
            );
        }
    }
}

/// A ramp of `expression` over `duration` at 10 frames per second and 64 x 64 into `output`.
fn small_ramp(expression: &str, duration: &str, output: &std::path::Path) {
    render(&[
        "--expression",
        expression,
        "--ramp",
        duration,
        "--fps",
        "10",
        "--width",
        "64",
        "--height",
        "64",
        "-o",
        output.to_str().unwrap(),
    ]);
}

#[test]
fn a_ramp_writes_png_frames_and_a_video() {
    let dir = scratch("render", "ramp");
    let frames = dir.join("frames");
    // The folder's names, hidden ones included, sorted.
    let frame_folder = || {
        let mut names: Vec<String> = std::fs::read_dir(&frames)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        names
    };
    // Surprise's ramp into `frames`; the folder's names.
    let ramp_into_frames = |duration: &str| {
        small_ramp("surprise", duration, &frames);
        frame_folder()
    };
    let names = ramp_into_frames("200ms");
    assert_eq!(
        names,
        ["frame_00000.png", "frame_00001.png", "frame_00002.png"]
    );
    let first = image::open(frames.join(&names[0])).unwrap().to_rgba8();
    let last = image::open(frames.join(&names[2])).unwrap().to_rgba8();
    assert_ne!(
        first.as_raw(),
        last.as_raw(),
        "the face did not move during the ramp"
    );
    // A shorter ramp into the same folder: the longer one's last frame goes, other files stay.
    std::fs::write(frames.join("notes.txt"), "mine").unwrap();
    assert_eq!(
        ramp_into_frames("100ms"),
        ["frame_00000.png", "frame_00001.png", "notes.txt"]
    );
    let video = dir.join("ramp.mp4");
    small_ramp("joy", "0.2s", &video);
    let probe = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=nb_read_frames,width,height",
            "-of",
            "csv=p=0",
        ])
        .arg(&video)
        .output()
        .expect("ffprobe (installed by scripts/setup.sh with ffmpeg)");
    let text = String::from_utf8_lossy(&probe.stdout);
    assert_eq!(text.trim(), "64,64,3", "ffprobe says {text}");
}

/// Ctrl-C during a long ramp (SIGINT to the process, as a terminal sends it): the ramp stops
/// before its next frame with exit code 130 and says so; the hidden folder of frames, or ffmpeg
/// and its partial video, are gone; the folder's own file and an older video are as they were.
/// SIGTERM (`kill`, a batch system's time limit) does the same with exit code 143.
#[test]
fn a_ramp_stopped_by_ctrl_c_or_sigterm_leaves_the_output_as_it_was() {
    let dir = scratch("render", "interrupt");
    let frames = dir.join("frames");
    std::fs::create_dir(&frames).unwrap();
    std::fs::write(frames.join("notes.txt"), "mine").unwrap();
    let video = dir.join("ramp.mp4");
    std::fs::write(&video, "an older video").unwrap();
    let hidden = |folder: &std::path::Path| -> Vec<String> {
        let Ok(entries) = std::fs::read_dir(folder) else {
            return Vec::new();
        };
        entries
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.starts_with('.'))
            .collect()
    };
    // Each output with one press, then the frames with two in quick succession (a second press
    // stops at once, and still removes the hidden folder), and a folder that the run creates,
    // which goes again with either press. Then SIGTERM, once and twice.
    let fresh = dir.join("fresh_frames");
    // Each signal sent, 10 ms apart.
    let runs: [(&std::path::Path, &std::path::Path, &[&str]); 8] = [
        (&frames, &frames, &["INT"]),
        (&video, &dir, &["INT"]),
        (&frames, &frames, &["INT", "INT"]),
        (&fresh, &fresh, &["INT"]),
        (&fresh, &fresh, &["INT", "INT"]),
        (&video, &dir, &["TERM"]),
        (&fresh, &fresh, &["TERM", "TERM"]),
        // A forced stop names, and exits with the code of, the signal that forced it.
        (&video, &dir, &["INT", "TERM"]),
    ];
    for (output, folder, signals) in runs {
        let presses = signals.len();
        let child = std::process::Command::new(env!("CARGO_BIN_EXE_myoface"))
            .args([
                "render",
                "--expression",
                "joy",
                "--ramp",
                "60s",
                "--fps",
                "10",
            ])
            .args(["--width", "64", "--height", "64", "-o"])
            .arg(output)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Until the ramp has begun its frames (its hidden temporary is there; not the probe
        // that checks the folder takes files, which comes before the model is even loaded, so
        // a press then found no ramp to stop and stopped at once).
        let start = std::time::Instant::now();
        while !hidden(folder)
            .iter()
            .any(|n| !n.starts_with(".myoface-write-test-"))
        {
            assert!(start.elapsed().as_secs() < 120, "the ramp did not start");
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        std::thread::sleep(std::time::Duration::from_millis(500));
        // The shell's own `kill` (procps's may not be installed).
        let kills: Vec<String> = signals
            .iter()
            .map(|signal| format!("kill -{signal} {}", child.id()))
            .collect();
        let kill = std::process::Command::new("sh")
            .args(["-c", &kills.join("; sleep 0.01; ")])
            .status()
            .unwrap();
        assert!(kill.success());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let code_and_name = |signal: &str| match signal {
            "INT" => (130, "Ctrl-C"),
            _ => (143, "SIGTERM"),
        };
        // Two signals may stop it either way, as the first reaches the ramp before the second:
        // the first asks the ramp to stop, the second forces the stop.
        let (first, last) = (
            code_and_name(signals[0]),
            code_and_name(signals[presses - 1]),
        );
        let asked = out.status.code() == Some(first.0)
            && stderr.contains(&format!("interrupted by {}", first.1));
        let forced = presses == 2
            && out.status.code() == Some(last.0)
            && stderr.contains(&format!("stopped at once by {}", last.1));
        assert!(
            asked || forced,
            "{signals:?}: {:?} {stderr}",
            out.status.code()
        );
        assert!(
            hidden(folder).is_empty(),
            "left behind: {:?}",
            hidden(folder)
        );
        assert!(
            !fresh.exists(),
            "the folder the run made was left ({presses} presses)"
        );
    }
    let names: Vec<_> = std::fs::read_dir(&frames).unwrap().collect();
    assert_eq!(names.len(), 1, "only notes.txt stays in the frames folder");
    assert_eq!(std::fs::read_to_string(&video).unwrap(), "an older video");
}

#[test]
fn bad_options_exit_2_and_keep_the_existing_output() {
    let dir = scratch("render", "bad");
    let out = dir.join("keep.png");
    std::fs::write(&out, b"previous").unwrap();
    let o = out.to_str().unwrap();
    for (args, needle) in [
        (vec!["--expression", "grumpy"], "unknown expression"),
        (
            vec!["--expression", "joy", "--intensity", "1.5"],
            "--intensity",
        ),
        (vec!["--yaw", "120"], "90 degrees"),
        (vec!["--muscle", "nope=1"], "nope"),
        (vec!["--ramp", "soon"], "--ramp"),
        // A negative duration given with `=` is told so; without it, `-1s` is an option, as
        // `--ramp -o out.mp4` must leave `-o` one.
        (
            vec!["--ramp=-1s"],
            "--ramp -1s: the duration must be above 0",
        ),
        (
            vec!["--ramp", "-o", "x.mp4"],
            "a value is required for '--ramp",
        ),
        // Shorter than a frame's interval (it had been stretched to one).
        (
            vec!["--ramp", "1ms"],
            "--ramp 1ms at --fps 30 is shorter than one frame (33.3 ms)",
        ),
        (
            vec!["--ramp", "0.1s", "--fps", "1.5"],
            "shorter than one frame (666.7 ms)",
        ),
        (vec!["--background", "#12"], "--background"),
        (vec!["--width", "0"], "resolution"),
        // The whole sheet is held to the limit of a single render's side.
        (
            vec!["--sheet", "--width", "4096", "--height", "256"],
            "the sheet would be 16384 x 1728 pixels, more than 8192 a side",
        ),
        (vec!["--msaa", "3"], "MSAA"),
        (vec!["--muscle", "procerus=NaN"], "procerus"),
        // What was typed, not the infinity it parses to.
        (
            vec!["--muscle", "procerus=1e40"],
            "`1e40` is outside [0, 1]",
        ),
        // A negative number without `=` is the option's value, out of its range.
        (
            vec!["--expression", "joy", "--intensity", "-0.5"],
            "--intensity -0.5: expected a value in [0, 1]",
        ),
        // The sheet draws the built-in expressions: a chosen one would be silently ignored.
        (
            vec!["--sheet", "--muscle", "procerus=1"],
            "cannot be used with",
        ),
        (
            vec!["--sheet", "--expression", "joy"],
            "cannot be used with",
        ),
        // Options that would be ignored: an intensity with no expression, a rate with no ramp.
        (vec!["--intensity", "0.5"], "--expression"),
        (vec!["--expression", "joy", "--fps", "10"], "--ramp"),
    ] {
        let r = myoface(&[&["render"], &args[..], &["-o", o]].concat());
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: `{needle}` not in {err}");
    }
    // A ramp into a file that is not a video, refused before the model is loaded (it had been
    // after the model and the GPU were set up).
    let r = myoface(&["render", "--expression", "joy", "--ramp", "2s", "-o", o]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("`.png` is not a video type") && !err.contains("face model"),
        "{err}"
    );
    let weights = dir.join("mine.json");
    std::fs::write(
        &weights,
        r#"{"expression": "mine", "muscles": {"procerus": 2}}"#,
    )
    .unwrap();
    let r = myoface(&[
        "render",
        "--expression-file",
        weights.to_str().unwrap(),
        "-o",
        o,
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("mine.json") && err.contains("outside [0, 1]"),
        "{err}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), b"previous");
    // A ramp into a folder replaces or removes every frame_NNNNN.png in it, so none may be an
    // input or read-only.
    let frames = dir.join("frames");
    std::fs::create_dir(&frames).unwrap();
    let input = frames.join("frame_00003.png");
    std::fs::write(&input, r#"{"zygomaticus_major": 0.5}"#).unwrap();
    let f = frames.to_str().unwrap();
    let ramp = ["render", "--ramp", "1s", "-o", f];
    let r = myoface(&[&ramp[..], &["--activations", input.to_str().unwrap()]].concat());
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("is the --activations"), "{err}");
    std::fs::remove_file(&input).unwrap();
    // A folder named like a frame: the frame's rename onto it would fail halfway.
    let folder = frames.join("frame_00002.png");
    std::fs::create_dir(&folder).unwrap();
    let r = myoface(&[&ramp[..], &["--expression", "joy"]].concat());
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("is a folder named like a ramp's frame"),
        "{err}"
    );
    std::fs::remove_dir(&folder).unwrap();
    let kept = frames.join("frame_00009.png");
    std::fs::write(&kept, "mine").unwrap();
    let mut read_only = std::fs::metadata(&kept).unwrap().permissions();
    read_only.set_readonly(true);
    std::fs::set_permissions(&kept, read_only).unwrap();
    let r = myoface(&[&ramp[..], &["--expression", "joy"]].concat());
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("frame_00009.png: is read-only"), "{err}");
    assert_eq!(std::fs::read(&kept).unwrap(), b"mine");
    // A write that fails (the file-size limit standing in for a full disk) is an error and
    // leaves the old file: the image crate's file writer used to drop that error for a small
    // PNG, which then replaced the old one cut short.
    let r = std::process::Command::new("bash")
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; ulimit -f 1; exec {} render --cpu --subdivision 0 --width 32 \
             --height 32 --msaa 1 -o {o}",
            env!("CARGO_BIN_EXE_myoface")
        ))
        .env("WGPU_BACKEND", "vulkan")
        .env("NODEVICE_SELECT", "1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("could not write") && err.contains("keep.png"),
        "{err}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), b"previous");
    let left: Vec<_> = std::fs::read_dir(&*dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().starts_with('.'))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
    // A folder that takes no file is found before the face is solved.
    let r = myoface(&["render", "-o", "/proc/face.png"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("cannot write into the folder /proc"), "{err}");
}

/// A GPU that runs out of memory for a large image is an error that says so (wgpu's default
/// for such an error was a panic). The GPU's memory is made small here with an address-space
/// limit (`prlimit`, util-linux), under which lavapipe's 8192 x 8192 x 4-sample targets do not
/// fit.
#[test]
fn a_gpu_out_of_memory_is_an_error_not_a_panic() {
    let dir = scratch("render", "oom");
    let out = dir.join("big.png");
    std::fs::write(&out, "an older image").unwrap();
    let o = std::process::Command::new("prlimit")
        .arg("--as=3000000000")
        .arg(env!("CARGO_BIN_EXE_myoface"))
        .args([
            "render",
            "--expression",
            "joy",
            "--cpu",
            "--subdivision",
            "0",
        ])
        .args(["--width", "8192", "--height", "8192", "-o"])
        .arg(&out)
        .output();
    let Ok(o) = o else {
        println!("skipped: prlimit (util-linux) is not installed");
        return;
    };
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("ran out of GPU memory"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "an older image");
}
