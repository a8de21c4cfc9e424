//! `myoface sim` as a user runs it: output, exit codes and error messages.

use std::process::{Command, Output};

mod common;
#[path = "../../../tests/support/gltf_validator.rs"]
mod gltf_validator;
#[path = "../../../tests/support/shared.rs"]
mod shared;

fn myoface(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_myoface"));
    cmd.args(args)
        .env("WGPU_BACKEND", "vulkan")
        .env("NODEVICE_SELECT", "1");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("the binary runs")
}

/// `myoface sim --cpu --subdivision 0 -o OUT` at rest: the quickest solve that writes a `.glb`.
fn quick_sim(out: &std::path::Path, env: &[(&str, &str)]) -> Output {
    myoface(
        &[
            "sim",
            "--cpu",
            "--subdivision",
            "0",
            "-o",
            out.to_str().unwrap(),
        ],
        env,
    )
}

fn scratch(name: &str) -> common::Scratch {
    common::scratch("cli", name)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts that a command is a usage error saying `expected`, refused before it loaded anything
/// (the model, the detector, the data: the commands' progress lines start with `myoface:`).
fn assert_refused_at_once(args: &[&str], expected: &str) {
    let o = myoface(args, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(expected), "{args:?}: {err}");
    assert!(!err.contains("myoface:"), "{args:?}: {err}");
}

#[test]
fn sim_writes_a_glb_that_gltf_reads() {
    let dir = scratch("ok");
    let out = dir.join("smile.glb");
    let json = dir.join("a.json");
    // With a byte-order mark before it, as Notepad saves a file.
    std::fs::write(
        &json,
        "\u{feff}{\"zygomaticus_major\": 0.6, \"jaw_rotation\": 0.2}",
    )
    .unwrap();
    let o = myoface(
        &[
            "sim",
            "--subdivision",
            "0",
            "--activations",
            json.to_str().unwrap(),
            "--muscle",
            "orbicularis_oculi_orbital_left=0.3",
            "-o",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("equilibrium on GPU"), "{}", stderr(&o));
    // On lavapipe (adapter "llvmpipe") the CLI points at the faster CPU twin.
    assert_eq!(
        stderr(&o).contains("runs on the CPU; here `--cpu`"),
        stderr(&o).contains("GPU (llvmpipe"),
        "{}",
        stderr(&o)
    );
    let (doc, buffers, images) = gltf::import(&out).expect("valid glTF");
    let face = doc.meshes().find(|m| m.name() == Some("face")).unwrap();
    let prim = face.primitives().next().unwrap();
    assert_eq!(prim.get(&gltf::Semantic::Positions).unwrap().count(), 468);
    // The skin's colour is the renderer's skin texture, through the skin's UVs.
    let texture = prim
        .material()
        .pbr_metallic_roughness()
        .base_color_texture()
        .expect("the skin texture");
    let image = &images[texture.texture().source().index()];
    assert_eq!((image.width, image.height), (1024, 1024));
    assert_eq!(image.format, gltf::image::Format::R8G8B8A8);
    // Read as glTF reads it (v = 0 on the image's first row): the inner lips (13, 14) on the
    // red of the lips, the cheeks (50, 280) and the forehead (151) on skin.
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    let uvs: Vec<[f32; 2]> = reader.read_tex_coords(0).unwrap().into_f32().collect();
    let texel = |vertex: usize| {
        let [u, v] = uvs[vertex];
        let (x, y) = ((u * 1024.0) as usize, (v * 1024.0) as usize);
        let at = (y.min(1023) * 1024 + x.min(1023)) * 4;
        [0, 1, 2].map(|k| f32::from(image.pixels[at + k]))
    };
    for lip in [13, 14] {
        let [r, g, b] = texel(lip);
        assert!(r > 1.5 * g && r > 1.5 * b, "lip {lip}: {r} {g} {b}");
    }
    for skin in [50, 280, 151] {
        let [r, g, b] = texel(skin);
        assert!(r > g && g > b && g > 0.7 * r, "skin {skin}: {r} {g} {b}");
    }
    if let Some(validator) = gltf_validator::installed() {
        let (errors, warnings, lines) = gltf_validator::validate(&validator, &out);
        assert_eq!((errors, warnings), (0, 0), "{lines:#?}");
        assert!(lines.is_empty(), "nothing unused or odd either: {lines:#?}");
    }
    // The CPU twin gives the same topology through --cpu: the same meshes with the same vertex
    // and index counts (the file sizes may differ by the digits of the bounds).
    let out_cpu = dir.join("cpu.glb");
    let o = quick_sim(&out_cpu, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("--cpu"), "{}", stderr(&o));
    let topology = |path: &std::path::Path| -> Vec<(String, usize, usize)> {
        let (doc, _, _) = gltf::import(path).unwrap();
        doc.meshes()
            .flat_map(|m| {
                let name = m.name().unwrap_or_default().to_string();
                m.primitives()
                    .map(|p| {
                        let vertices = p.get(&gltf::Semantic::Positions).unwrap().count();
                        let indices = p.indices().map_or(0, |a| a.count());
                        (name.clone(), vertices, indices)
                    })
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    assert_eq!(topology(&out_cpu), topology(&out));
}

/// The other two ways in: a file holding the whole 56-value vector, and `--jaw-rotation` over
/// it; without `-o` the result is `face.glb` in the working folder.
#[test]
fn sim_takes_a_56_value_file_and_the_jaw_option_and_writes_face_glb_here() {
    let dir = scratch("array");
    let json = dir.join("vector.json");
    // Every muscle at rest, the jaw closed, slide and twist neutral.
    let mut v = vec![0.0f32; 56];
    v[53] = 0.5;
    v[54] = 0.5;
    std::fs::write(&json, serde_json::to_string(&v).unwrap()).unwrap();
    // The inner lips' gap (13 above, 14 below) in the face.glb that a run in `dir` writes,
    // in mm (glTF's unit is the metre).
    let lip_gap = |jaw: &[&str]| -> f32 {
        let o = Command::new(env!("CARGO_BIN_EXE_myoface"))
            .args(["sim", "--cpu", "--subdivision", "0", "--activations"])
            .arg(&json)
            .args(jaw)
            .current_dir(&dir)
            .output()
            .expect("the binary runs");
        assert!(o.status.success(), "{jaw:?}: {}", stderr(&o));
        let (doc, buffers, _) = gltf::import(dir.join("face.glb")).expect("face.glb, valid glTF");
        let face = doc.meshes().find(|m| m.name() == Some("face")).unwrap();
        let primitive = face.primitives().next().unwrap();
        let p: Vec<[f32; 3]> = primitive
            .reader(|b| Some(&buffers[b.index()]))
            .read_positions()
            .unwrap()
            .collect();
        1000.0
            * (0..3)
                .map(|k| (p[13][k] - p[14][k]).powi(2))
                .sum::<f32>()
                .sqrt()
    };
    let closed = lip_gap(&[]);
    let open = lip_gap(&["--jaw-rotation", "0.6"]);
    println!(
        "inner lips {closed:.2} mm apart from the file alone, {open:.2} mm with the jaw option"
    );
    assert!(
        open > closed + 5.0,
        "lips {closed} mm apart, {open} mm with the jaw option"
    );
}

#[test]
fn bad_activations_are_usage_errors_and_write_nothing() {
    let dir = scratch("bad");
    let out = dir.join("face.glb");
    std::fs::write(&out, b"keep me").unwrap();
    let o_str = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["sim", "--muscle", "zygomatic=0.5", "-o", o_str],
            "unknown muscle",
        ),
        (
            vec!["sim", "--muscle", "zygomaticus_major=1.5", "-o", o_str],
            "outside [0, 1]",
        ),
        // The name before the value, and the value as typed.
        (
            vec!["sim", "--muscle", "zygomatic=1e40", "-o", o_str],
            "unknown muscle",
        ),
        (
            vec!["sim", "--muscle", "zygomaticus_major=1e38", "-o", o_str],
            "`1e38` is outside [0, 1]",
        ),
        (
            vec!["sim", "--muscle", "zygomaticus_major=nan", "-o", o_str],
            "finite number",
        ),
        (
            vec!["sim", "--muscle", "zygomaticus_major", "-o", o_str],
            "NAME=VALUE",
        ),
        // A value set twice is a guess at which was meant.
        (
            vec![
                "sim",
                "--muscle",
                "zygomaticus_major=0.1",
                "--muscle",
                "zygomaticus_major_left=0.9",
                "-o",
                o_str,
            ],
            "zygomaticus_major_left is already set by --muscle zygomaticus_major=0.1",
        ),
        (
            vec![
                "sim",
                "--muscle",
                "jaw_rotation=0.5",
                "--jaw-rotation",
                "0.2",
                "-o",
                o_str,
            ],
            "--jaw-rotation and --muscle jaw_rotation=0.5 both set jaw_rotation",
        ),
        // No name at all is a missing name, not a misspelt one.
        (
            vec!["sim", "--muscle", "=0.5", "-o", o_str],
            "--muscle =0.5: expected NAME=VALUE",
        ),
        (
            vec!["sim", "--jaw-rotation", "2", "-o", o_str],
            "jaw_rotation",
        ),
        (
            vec!["sim", "--subdivision", "7", "-o", o_str],
            "subdivision",
        ),
    ];
    for (args, expected) in cases {
        let o = myoface(&args, &[]);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expected), "{args:?}: {}", stderr(&o));
    }
    let json = dir.join("short.json");
    std::fs::write(&json, "[0.1, 0.2]").unwrap();
    let o = myoface(
        &["sim", "--activations", json.to_str().unwrap(), "-o", o_str],
        &[],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("2 values given, expected 56"),
        "{}",
        stderr(&o)
    );
    // A missing file, a device and a file far too large for an activation vector are refused
    // before reading (/dev/zero would fill memory).
    let large = dir.join("large.json");
    std::fs::File::create(&large)
        .unwrap()
        .set_len(2 << 20)
        .unwrap();
    for (file, expected) in [
        ("/dev/zero", "not a regular file"),
        ("/nonexistent.json", "no such file"),
        (
            large.to_str().unwrap(),
            "2097152 bytes, more than the 1048576",
        ),
    ] {
        let o = myoface(&["sim", "--activations", file, "-o", o_str], &[]);
        assert_eq!(o.status.code(), Some(2), "{file}: {}", stderr(&o));
        assert!(stderr(&o).contains(expected), "{file}: {}", stderr(&o));
    }
    // A read-only output is kept as it is, and said to be.
    let kept = dir.join("kept.glb");
    std::fs::write(&kept, "mine").unwrap();
    let mut readonly = std::fs::metadata(&kept).unwrap().permissions();
    readonly.set_readonly(true);
    std::fs::set_permissions(&kept, readonly).unwrap();
    let o = myoface(&["sim", "-o", kept.to_str().unwrap()], &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is read-only"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&kept).unwrap(), "mine");
    // The output may not be the input it was read from (an input oddly named .glb).
    let odd = dir.join("activations.glb");
    std::fs::write(&odd, "{}").unwrap();
    let o = myoface(
        &[
            "sim",
            "--activations",
            odd.to_str().unwrap(),
            "-o",
            odd.to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("is the --activations file"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read_to_string(&odd).unwrap(), "{}");
    // An activations file `text` is refused as bad usage, with `expected` in the message.
    let refused_file = |text: &str, expected: &str| {
        std::fs::write(&json, text).unwrap();
        let o = myoface(
            &["sim", "--activations", json.to_str().unwrap(), "-o", o_str],
            &[],
        );
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(expected), "{}", stderr(&o));
    };
    // A name given twice: JSON readers keep the last silently, so which was meant is a guess.
    refused_file(
        r#"{"procerus": 0.2, "procerus": 0.9}"#,
        "`procerus` is given twice",
    );
    // A value out of range as the file writes it, under the name it gives (1e39 is finite in
    // JSON and infinite as f32; a pair's name was reported as its left side).
    refused_file(
        r#"{"zygomaticus_major": 1e39}"#,
        "value of `zygomaticus_major` is 1e+39, outside [0, 1]",
    );
    refused_file(
        r#"{"zygomaticus_major": -0.1}"#,
        "value of `zygomaticus_major` is -0.1, outside [0, 1]",
    );
    let mut values = vec!["0".to_string(); 56];
    values[3] = "2.5".into();
    refused_file(
        &format!("[{}]", values.join(",")),
        "value 3 (frontalis_lateral_right) is 2.5, outside [0, 1]",
    );
    // A value that is not a number is named as such (it used to read as NaN).
    let mut values = vec!["0".to_string(); 56];
    values[3] = "\"x\"".into();
    refused_file(
        &format!("[{}]", values.join(",")),
        "value 3 (frontalis_lateral_right) is \"x\", not a number",
    );
    // Text that is not UTF-8 is bad usage too, saying so (it was a read error, exit code 1).
    std::fs::write(&json, b"{\"procerus\": 0.2, \"caf\xe9\": 1}").unwrap();
    let o = myoface(
        &["sim", "--activations", json.to_str().unwrap(), "-o", o_str],
        &[],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("is not UTF-8 text (from byte offset 22 on)"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        b"keep me",
        "nothing already written is lost"
    );
}

/// An image output must be named `.png`, a model `.glb` and trained weights `.safetensors`: a
/// PNG written under `.jpg`, or binary glTF under `.gltf`, would mislead the tools that open
/// them. Checked before any work.
#[test]
fn an_output_named_for_another_format_is_refused_before_any_work() {
    let dir = scratch("extension");
    let at = |name: &str| dir.join(name).to_str().unwrap().to_owned();
    let [jpg, gltf, bare, csv, net] = ["f.jpg", "f.gltf", "face", "n.csv", "n.safetensors"].map(at);
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["sim", "-o", &gltf], ".glb"),
        (vec!["sim", "-o", &bare], ".glb"),
        (vec!["render", "--expression", "joy", "-o", &jpg], ".png"),
        (vec!["render", "--sheet", "-o", &bare], ".png"),
        (vec!["neck", "-o", &csv, "--plot", &jpg], ".png"),
        (vec!["train", "--data", &csv, "-o", &bare], ".safetensors"),
        (
            vec!["train", "--data", &csv, "-o", &net, "--loss-png", &jpg],
            ".png",
        ),
    ];
    for (args, ext) in cases {
        assert_refused_at_once(&args, &format!("must end in {ext}"));
    }
    assert_eq!(
        std::fs::read_dir(&*dir).unwrap().count(),
        0,
        "nothing written"
    );
}

/// Every command checks its outputs' folders before it starts: a missing folder found only when
/// the files are written would cost the whole run.
#[test]
fn an_output_in_a_missing_folder_is_refused_before_any_work() {
    let dir = scratch("missing-folder");
    let missing = dir.join("no such folder");
    let at = |name: &str| missing.join(name).to_str().unwrap().to_owned();
    let [glb, png, mp4, csv, net] = ["f.glb", "f.png", "f.mp4", "f.csv", "n.safetensors"].map(at);
    let (kept, kept_net) = (dir.join("kept.csv"), dir.join("kept.safetensors"));
    let (kept, kept_net) = (kept.to_str().unwrap(), kept_net.to_str().unwrap());
    let photo = dir.join("photo.png");
    image::RgbImage::new(8, 8).save(&photo).unwrap();
    let data = dir.join("data.csv");
    std::fs::write(&data, "not read").unwrap();
    let cases: Vec<Vec<&str>> = vec![
        vec!["sim", "-o", &glb],
        vec!["render", "--expression", "joy", "-o", &png],
        vec!["render", "--expression", "joy", "--ramp", "1s", "-o", &mp4],
        vec!["neck", "-o", &csv],
        vec!["neck", "-o", kept, "--plot", &png],
        vec!["detect", photo.to_str().unwrap(), "-o", &csv],
        vec!["train", "--data", data.to_str().unwrap(), "-o", &net],
        vec![
            "train",
            "--data",
            data.to_str().unwrap(),
            "-o",
            kept_net,
            "--loss-png",
            &png,
        ],
    ];
    for args in cases {
        assert_refused_at_once(
            &args,
            &format!("the folder {} does not exist", missing.display()),
        );
    }
    assert!(!missing.exists());
    assert!(!std::path::Path::new(kept).exists() && !std::path::Path::new(kept_net).exists());
    // A negative level is out of range, not an unknown argument.
    for command in ["sim", "render"] {
        assert_refused_at_once(&[command, "--subdivision", "-1"], "-1 is not in 0..=3");
    }
}

#[test]
fn missing_or_corrupt_assets_name_the_fix() {
    let dir = scratch("assets");
    let out = dir.join("face.glb");
    let o = myoface(
        &["sim", "-o", out.to_str().unwrap()],
        &[("MYOFACE_ASSETS", dir.to_str().unwrap())],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("fetch-assets.sh"), "{}", stderr(&o));
    std::fs::write(dir.join("face_landmarker.task"), b"PK\x03\x04 truncated").unwrap();
    let o = myoface(
        &["sim", "-o", out.to_str().unwrap()],
        &[("MYOFACE_ASSETS", dir.to_str().unwrap())],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("corrupt"), "{}", stderr(&o));
    assert!(!out.exists());
    // An empty MYOFACE_ASSETS counts as unset: the cache folder is used, not the current one
    // (which here holds the corrupt bundle).
    let cache = dir.join("cache");
    std::fs::create_dir_all(cache.join("myoface/assets")).unwrap();
    let real = myoface::tissue::assets::asset_dir().join("face_landmarker.task");
    std::fs::copy(&real, cache.join("myoface/assets/face_landmarker.task")).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_myoface"))
        .args(["sim", "--cpu", "--subdivision", "0", "-o", "face.glb"])
        .current_dir(&*dir)
        .env("MYOFACE_ASSETS", "")
        .env("XDG_CACHE_HOME", &cache)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.is_file());
    // A good copy in MYOFACE_ASSETS is what is read, with no bundle in the cache folder.
    let own = dir.join("own");
    let empty_cache = dir.join("empty-cache");
    std::fs::create_dir_all(&own).unwrap();
    std::fs::create_dir_all(&empty_cache).unwrap();
    std::fs::copy(&real, own.join("face_landmarker.task")).unwrap();
    let own_out = dir.join("own.glb");
    let o = quick_sim(
        &own_out,
        &[
            ("MYOFACE_ASSETS", own.to_str().unwrap()),
            ("XDG_CACHE_HOME", empty_cache.to_str().unwrap()),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(own_out.is_file());
}

#[test]
fn list_muscles_names_all_56_values() {
    let o = myoface(&["sim", "--list-muscles"], &[]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(text.lines().count(), 56);
    assert!(text.contains("zygomaticus_major_left") && text.contains("jaw_twist"));
    // With an option beside it, which it would ignore: bad usage.
    let o = myoface(&["sim", "--list-muscles", "--muscle", "foo=1"], &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
}

/// What the program prints on standard output (here the muscle list) cannot be written: to a
/// full device it is an error that says so, exit code 1; to a reader that has gone away it is
/// none, since everything else is done. (`println!` had panicked in both, exit code 101.)
#[test]
fn standard_output_that_cannot_be_written_is_no_panic() {
    let run = |stdout: std::process::Stdio| {
        Command::new(env!("CARGO_BIN_EXE_myoface"))
            .args(["sim", "--list-muscles"])
            .stdout(stdout)
            .output()
            .expect("the binary runs")
    };
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    let o = run(full.into());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("could not write to standard output") && !err.contains("panicked"),
        "{err}"
    );
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = run(writer.into());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.is_empty(), "{err}");
}

/// Messages to a standard error that cannot be written (a full device) are dropped, and the
/// command ends as it would have: bad usage with exit code 2, a solve with 0 and its file.
/// (`eprintln!` had panicked, exit code 101, and the panic's own message was lost.)
#[test]
fn standard_error_that_cannot_be_written_is_no_panic() {
    let dir = scratch("stderr-full");
    let out = dir.join("face.glb");
    let run = |args: &[&str]| {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .expect("/dev/full");
        Command::new(env!("CARGO_BIN_EXE_myoface"))
            .args(args)
            .env("WGPU_BACKEND", "vulkan")
            .stderr(full)
            .output()
            .expect("the binary runs")
    };
    let o = run(&[
        "sim",
        "--cpu",
        "--muscle",
        "nope=1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists());
    let o = run(&[
        "sim",
        "--cpu",
        "--subdivision",
        "0",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0));
    assert!(out.is_file());
    assert_eq!(
        String::from_utf8_lossy(&o.stdout).trim(),
        out.to_str().unwrap()
    );
}

/// `WGPU_ADAPTER_NAME` that no adapter's name holds is an error that names the variable and
/// the adapters there are (wgpu's own lookup panics, exit code 101), and nothing is written.
#[test]
fn an_adapter_name_that_matches_none_is_an_error() {
    let dir = scratch("adapter-name");
    let out = dir.join("face.glb");
    let o = myoface(
        &["sim", "--subdivision", "0", "-o", out.to_str().unwrap()],
        &[("WGPU_ADAPTER_NAME", "no-such-adapter")],
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("WGPU_ADAPTER_NAME is \"no-such-adapter\"")
            && err.contains("the adapters here are")
            && !err.contains("panicked"),
        "{err}"
    );
    assert!(!out.exists());
    // An empty name counts as unset: the default adapter.
    let o = myoface(
        &["sim", "--subdivision", "0", "-o", out.to_str().unwrap()],
        &[("WGPU_ADAPTER_NAME", "")],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.is_file());
}
