//! `myoface train` as a user runs it: the weights, the loss curve files and bad data.

use myoface::mlp::train::Dataset;
use myoface::mlp::train::model::Params;
use myoface::mlp::{AU_COUNT, AuNormalization, Network, OUTPUT_COUNT};
use myoface::tissue::muscles;
use rand::{RngExt, SeedableRng};

mod common;

use common::myoface;

fn scratch(name: &str) -> common::Scratch {
    common::scratch("train", name)
}

/// Pairs from a random teacher (its outputs squashed into [0, 1]), with the face's activation
/// names as columns.
fn write_pairs(path: &std::path::Path, pairs: usize) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let names = muscles::activation_names();
    let teacher = Network::from_layers(
        Params::<f32>::he_uniform(&mut rng).to_layer_weights(),
        AuNormalization::identity(),
        names.clone(),
    )
    .unwrap();
    let aus: Vec<f32> = (0..pairs * AU_COUNT)
        .map(|_| rng.random_range(0.0..5.0))
        .collect();
    let mut targets = vec![0.0; pairs * OUTPUT_COUNT];
    teacher.infer_batch(&aus, &mut targets).unwrap();
    // Activations lie in [0, 1], as `train` requires: the teacher's outputs squashed.
    for t in &mut targets {
        *t = 1.0 / (1.0 + (-*t).exp());
    }
    Dataset::new(aus, targets, names)
        .unwrap()
        .write_csv(path)
        .unwrap();
}

#[test]
fn train_writes_weights_and_loss_curves() {
    let dir = scratch("ok");
    let data = dir.join("pairs.csv");
    write_pairs(&data, 400);
    let out = dir.join("net.safetensors");
    let o = myoface(&[
        "train",
        "--data",
        data.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--epochs",
        "3",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("training on 400 pairs"), "{stderr}");
    assert!(!stderr.contains("did not vary"), "{stderr}");
    let net = Network::load(&out).unwrap();
    assert_eq!(net.output_names(), muscles::activation_names());

    let csv = std::fs::read_to_string(dir.join("net.loss.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "epoch,train_mse,validation_mse");
    assert_eq!(lines.len(), 4, "{csv}");
    for line in &lines[1..] {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        assert!(v[1] > 0.0 && v[2] > 0.0, "{line}");
    }
    let png = image::open(dir.join("net.loss.png")).unwrap().to_rgb8();
    assert_eq!(png.dimensions(), (800, 500));
    let coloured = png.pixels().filter(|p| p[2] > 150 && p[0] < 100).count();
    assert!(
        coloured > 100,
        "the training curve (blue) is drawn: {coloured} pixels"
    );

    // A font the user chose that cannot be used is named in a warning, not skipped in silence.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_myoface"))
        .env("MYOFACE_FONT", dir.join("missing.ttf"))
        .args(["train", "--data", data.to_str().unwrap(), "-o"])
        .arg(dir.join("font.safetensors"))
        .args(["--epochs", "1"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("missing.ttf could not be read")
            && stderr.matches("MYOFACE_FONT=").count() == 1,
        "{stderr}"
    );
}

/// Runs `myoface train --data DATA -o OUT EXTRA...`.
fn train(data: &std::path::Path, out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let args = [
        &[
            "train",
            "--data",
            data.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ][..],
        extra,
    ]
    .concat();
    myoface(&args)
}

/// Runs `myoface train --data DATA -o OUT EXTRA...` and checks that it is refused as bad
/// usage (exit 2) with every one of `expected` in its message.
fn refused(data: &std::path::Path, out: &std::path::Path, extra: &[&str], expected: &[&str]) {
    let o = train(data, out, extra);
    let stderr = String::from_utf8_lossy(&o.stderr);
    let args = (data, out, extra);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
    for e in expected {
        assert!(stderr.contains(e), "{args:?}: `{e}` not in {stderr}");
    }
}

#[test]
fn bad_data_is_a_usage_error_and_keeps_existing_weights() {
    let dir = scratch("bad");
    let out = dir.join("net.safetensors");
    std::fs::write(&out, b"previous weights").unwrap();

    let data = dir.join("missing_column.csv");
    std::fs::write(&data, "AU01,AU02\n1,2\n").unwrap();
    refused(&data, &out, &[], &["no column `AU04`"]);

    let data = dir.join("nan.csv");
    write_pairs(&data, 20);
    let text = std::fs::read_to_string(&data).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[3] = lines[3].replacen(|c: char| c.is_ascii_digit(), "x", 1);
    std::fs::write(&data, lines.join("\n")).unwrap();
    refused(&data, &out, &[], &["line 4, column `AU01`"]);
    refused(
        std::path::Path::new("/nonexistent.csv"),
        &out,
        &[],
        &["/nonexistent.csv"],
    );

    // Values off their scale: an AU above 5 (FACS runs 0 to 5), an activation below 0.
    let good = dir.join("good.csv");
    write_pairs(&good, 20);
    let text = std::fs::read_to_string(&good).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let last = header.len() - 1;
    for (column, value, expected) in [
        (0, "7", "`7` is not a finite number in [0, 5]"),
        (last, "-0.5", "`-0.5` is not a finite number in [0, 1]"),
    ] {
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let mut cells: Vec<String> = lines[2].split(',').map(String::from).collect();
        cells[column] = value.into();
        lines[2] = cells.join(",");
        let data = dir.join("off_scale.csv");
        std::fs::write(&data, lines.join("\n")).unwrap();
        let at = format!("line 3, column `{}`", header[column]);
        refused(&data, &out, &[], &[&at, expected]);
    }

    // Windows line ends and blank lines do not shift the line a bad value is reported on (the
    // csv crate's own count was one short per CRLF and per blank line).
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[3] = lines[3].replacen(|c: char| c.is_ascii_digit(), "x", 1);
    let data = dir.join("crlf.csv");
    std::fs::write(&data, lines.join("\r\n")).unwrap();
    refused(&data, &out, &[], &["line 4, column `AU01`"]);
    std::fs::write(&data, lines.join("\r")).unwrap();
    refused(&data, &out, &[], &["line 4, column `AU01`"]);
    let mut blank = lines.clone();
    blank.insert(1, String::new());
    blank.insert(1, String::new());
    std::fs::write(&data, blank.join("\r\n")).unwrap();
    refused(&data, &out, &[], &["line 6, column `AU01`"]);
    let mut short = text.lines().map(String::from).collect::<Vec<_>>();
    short[4] = short[4].rsplit_once(',').unwrap().0.to_owned();
    std::fs::write(&data, short.join("\r\n")).unwrap();
    refused(&data, &out, &[], &["line 5 has", "fields, the header"]);
    // A column that is not read may hold any bytes (a Latin-1 note); a line of spaces is
    // blank; a byte-order mark is not part of the first name; UTF-16 is named as such.
    let noted: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| format!("{l},{}", if i == 0 { "note" } else { "caf\u{e9}" }))
        .collect();
    let mut latin1 = vec![0xef, 0xbb, 0xbf];
    latin1.extend(noted.join("\n").replace('\u{e9}', "\u{1}").bytes());
    for b in latin1.iter_mut().filter(|b| **b == 1) {
        *b = 0xe9;
    }
    latin1.extend_from_slice(b"\n   \n");
    std::fs::write(&data, &latin1).unwrap();
    let o = train(&data, &dir.join("latin1.safetensors"), &["--epochs", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let utf16: Vec<u8> = [0xff, 0xfe]
        .into_iter()
        .chain(text.encode_utf16().flat_map(u16::to_le_bytes))
        .collect();
    std::fs::write(&data, utf16).unwrap();
    refused(
        &data,
        &out,
        &[],
        &["the file is UTF-16 text; save it as UTF-8"],
    );
    // An empty file, and a single pair.
    std::fs::write(&data, "\n").unwrap();
    refused(&data, &out, &[], &["the file is empty"]);
    let one: Vec<&str> = text.lines().take(2).collect();
    std::fs::write(&data, one.join("\n")).unwrap();
    refused(
        &data,
        &out,
        &[],
        &["the data holds 1 pair; training needs at least 2"],
    );

    // Two columns for one AU: which to train on would be a guess.
    let both = dir.join("both.csv");
    let with_r: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| format!("{l},{}", if i == 0 { "AU01_r" } else { "1" }))
        .collect();
    std::fs::write(&both, with_r.join("\n")).unwrap();
    refused(
        &both,
        &out,
        &[],
        &["the columns `AU01` and `AU01_r` both give `AU01`; keep one"],
    );
    // OpenFace's `_r` names, in any case, are AU columns.
    let lower = dir.join("lower.csv");
    std::fs::write(&lower, text.replacen("AU01", "au01_r", 1)).unwrap();
    let o = train(&lower, &dir.join("lower.safetensors"), &["--epochs", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // A validation share that leaves one pair to train on.
    refused(
        &good,
        &out,
        &["--validation", "0.96"],
        &["holds out 19 of the 20 pairs and leaves 1 to train on"],
    );

    // A loss curve that is the data, or not named .csv: refused before training.
    let as_png = dir.join("loss.png");
    for (loss_csv, expected) in [
        (&good, "is the --data file"),
        (&out, "so the name must end in .csv"),
        (&as_png, "so the name must end in .csv"),
    ] {
        refused(
            &good,
            &out,
            &["--loss-csv", loss_csv.to_str().unwrap()],
            &[expected],
        );
    }
    // A batch bigger than the data is the whole of it, and says so.
    let full = dir.join("full.safetensors");
    let o = train(&good, &full, &["--epochs", "2", "--batch-size", "10000000"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("each step takes all 18 (full batch)"),
        "{stderr}"
    );
    // A run that diverges failed (exit code 1), which is not bad usage, and keeps the weights.
    let o = train(&good, &out, &["--learning-rate", "1e10", "--epochs", "5"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("training diverged"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&good).unwrap(), text);
    assert_eq!(std::fs::read(&out).unwrap(), b"previous weights");
}

/// AUs that take one value in every pair (a detector that never saw them) are named after
/// training: the network cannot read them.
#[test]
fn aus_that_never_vary_are_named() {
    let dir = scratch("constant");
    let data = dir.join("pairs.csv");
    write_pairs(&data, 60);
    let mut pairs = Dataset::read_csv(&data, &muscles::activation_names()).unwrap();
    for row in pairs.aus.chunks_exact_mut(AU_COUNT) {
        row[2] = 0.0; // AU04
        row[AU_COUNT - 1] = 1.5; // AU45
    }
    pairs.write_csv(&data).unwrap();
    let out = dir.join("net.safetensors");
    let o = train(&data, &out, &["--epochs", "2"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains(
            "AU04, AU45 did not vary in the pairs trained on, so the network ignores them"
        ),
        "{stderr}"
    );
}
