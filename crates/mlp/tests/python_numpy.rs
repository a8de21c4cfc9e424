//! The weight file is plain arrays: `python/myoface_mlp.py`, with numpy alone, reads it,
//! reproduces the Rust inference on 100 inputs, and writes a file that Rust reads back.
//!
//! Needs `python3` with numpy (`scripts/setup.sh` installs Debian's `python3-numpy`); the test
//! fails, saying so, when they are missing.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use myoface_mlp::{AU_COUNT, AuNormalization, Network, OUTPUT_COUNT};

fn script() -> PathBuf {
    Path::new(
        &std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()),
    )
    .join("python/myoface_mlp.py")
}

/// The script's run with `args`.
fn python_output(args: &[&Path]) -> std::process::Output {
    Command::new("python3")
        .arg(script())
        .args(args)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run python3 ({e}); install it with numpy: apt-get install python3-numpy")
        })
}

fn python(args: &[&Path]) {
    let out = python_output(args);
    assert!(
        out.status.success(),
        "python3 {} failed (is numpy installed? apt-get install python3-numpy):\n{}",
        script().display(),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn write_f32(path: &Path, values: &[f32]) {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

fn read_f32(path: &Path) -> Vec<f32> {
    std::fs::read(path)
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect()
}

#[test]
fn numpy_reads_the_file_and_reproduces_the_inference() {
    let dir = std::env::temp_dir().join(format!("myoface-mlp-py-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // AU04 never varied in this network's training: both sides give it 0.
    let random = common::random_network(21);
    let mut normalization = random.normalization().clone();
    normalization.std[3] = AuNormalization::MIN_STD;
    let net = Network::from_layers(
        random.layers().to_vec(),
        normalization,
        random.output_names().to_vec(),
    )
    .unwrap();
    let weights = dir.join("weights.safetensors");
    net.save(&weights).unwrap();

    let n = 100;
    let aus = common::random_aus(22, n);
    let mut rust = vec![0f32; n * OUTPUT_COUNT];
    net.infer_batch(&aus, &mut rust).unwrap();
    let (inputs, outputs) = (dir.join("aus.f32"), dir.join("out.f32"));
    write_f32(&inputs, &aus);
    python(&[Path::new("infer"), &weights, &inputs, &outputs]);
    let numpy = read_f32(&outputs);
    assert_eq!(numpy.len(), n * OUTPUT_COUNT);
    let worst = rust
        .iter()
        .zip(&numpy)
        .map(|(r, p)| (r - p).abs() / p.abs().max(1.0))
        .fold(0f32, f32::max);
    let scale = numpy.iter().map(|v| v.abs()).fold(0f32, f32::max);
    println!("worst difference {worst:.2e} (relative to max(1, |y|)); outputs up to {scale:.2}");
    assert!(worst <= 1e-5, "numpy and Rust differ by {worst:e}");

    // And the other way: numpy writes, Rust reads the same network. It replaces a file as the
    // Rust writer does: whole, with the replaced file's permissions, and no temporary left.
    let copy = dir.join("copy.safetensors");
    std::fs::write(&copy, "older").unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&copy, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    python(&[Path::new("copy"), &weights, &copy]);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&copy).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "the replaced file's permissions");
    }
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!names.iter().any(|n| n.ends_with(".partial")), "{names:?}");
    let back = Network::load(&copy).unwrap();
    assert_eq!(back.layers(), net.layers());
    assert_eq!(back.normalization(), net.normalization());
    assert_eq!(back.output_names(), net.output_names());
    let one: [f32; AU_COUNT] = aus[..AU_COUNT].try_into().unwrap();
    assert_eq!(back.infer(&one).unwrap(), net.infer(&one).unwrap());
    std::fs::remove_dir_all(&dir).ok();
}

/// numpy refuses what Rust refuses, naming the file and the problem with exit code 1, and
/// writes nothing over an older output: a file cut short, one with bytes after its tensors,
/// one whose tensor is another shape; and AUs that are not whole rows of 17. (It had read all
/// three files, broadcasting the wrong bias over every output, and dropped the odd bytes.)
#[test]
fn numpy_refuses_what_rust_refuses() {
    let dir = std::env::temp_dir().join(format!("myoface-mlp-py-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let weights = dir.join("weights.safetensors");
    common::random_network(23).save(&weights).unwrap();
    let bytes = std::fs::read(&weights).unwrap();
    let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&bytes[8..8 + header_len]).unwrap();
    // The last layer's bias declared as [1, 56]: the same bytes, another shape.
    let reshaped = header.replacen("\"shape\":[56]", "\"shape\":[1,56]", 1);
    assert_ne!(
        reshaped, header,
        "the header names the bias's shape as [56]"
    );
    let mut other_shape = (reshaped.len() as u64).to_le_bytes().to_vec();
    other_shape.extend(reshaped.as_bytes());
    other_shape.extend(&bytes[8 + header_len..]);
    // A file of the same bytes under another header.
    let with_header = |header: &str| {
        let mut file = (header.len() as u64).to_le_bytes().to_vec();
        file.extend(header.as_bytes());
        file.extend(&bytes[8 + header_len..]);
        file
    };
    let mut edited: serde_json::Value = serde_json::from_str(header).unwrap();
    edited["layers.4.bias"]["shape"] = serde_json::json!([56.0]);
    let float_shape = edited.to_string();
    let mut edited: serde_json::Value = serde_json::from_str(header).unwrap();
    let mean = edited["__metadata__"]["au_mean"]
        .as_str()
        .unwrap()
        .to_owned();
    let huge = format!("[1{}{}", "0".repeat(400), &mean[mean.find(',').unwrap()..]);
    edited["__metadata__"]["au_mean"] = serde_json::Value::String(huge);
    let huge_mean = edited.to_string();
    let cases: [(&str, Vec<u8>, &str); 6] = [
        (
            "short",
            bytes[..bytes.len() - 100].to_vec(),
            "the tensors end at byte",
        ),
        (
            "trailing",
            [&bytes[..], &[0; 64]].concat(),
            "the tensors end at byte",
        ),
        ("shape", other_shape, "has shape [1, 56], expected [56]"),
        // Each of these had escaped as a Python exception of another kind, with a traceback.
        ("float-shape", with_header(&float_shape), "has shape [56.0]"),
        (
            "huge-mean",
            with_header(&huge_mean),
            "`au_mean` holds a value that is not finite",
        ),
        (
            "deep",
            with_header(&"[".repeat(100_000)),
            "the header is not JSON",
        ),
    ];
    let copy = dir.join("copy.safetensors");
    for (name, file_bytes, says) in cases {
        let file = dir.join(format!("{name}.safetensors"));
        std::fs::write(&file, file_bytes).unwrap();
        assert!(Network::load(&file).is_err(), "{name}: Rust refuses it");
        std::fs::write(&copy, "older").unwrap();
        let out = python_output(&[Path::new("copy"), &file, &copy]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains(file.to_str().unwrap())
                && err.contains(says)
                && !err.contains("Traceback"),
            "{name}: {err}"
        );
        assert_eq!(std::fs::read_to_string(&copy).unwrap(), "older", "{name}");
    }
    let (inputs, outputs) = (dir.join("odd.f32"), dir.join("out.f32"));
    write_f32(&inputs, &[0.5; 20]);
    let out = python_output(&[Path::new("infer"), &weights, &inputs, &outputs]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("80 bytes, not whole rows of 17 float32"),
        "{err}"
    );
    assert!(!outputs.exists());
    std::fs::remove_dir_all(&dir).ok();
}
