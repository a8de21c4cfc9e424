//! The TFLite interpreter of `myoface-au` against LiteRT: each of the three FaceLandmarker
//! networks run on the real inputs of `../shared/golden/tensors` gives every output within 1e-3
//! of the reference's largest magnitude (issue "Read action units", must-show 1).
//!
//! Needs the model bundle (fetched by `scripts/setup.sh`) and `../shared/golden/tensors` (or
//! `MYOFACE_SHARED`); without the tensors the test says so and passes.

#[path = "support/shared.rs"]
mod shared;

use std::path::PathBuf;

use myoface::au_detect::tflite::{Interpreter, Model, Tensor};
use myoface::tissue::assets::ModelBundle;

fn golden_dir() -> Option<PathBuf> {
    shared::shared_with(&["golden/tensors"]).map(|d| d.join("golden/tensors"))
}

fn npy(path: &std::path::Path) -> (Vec<usize>, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape = npy.shape().iter().map(|&d| d as usize).collect();
    let data = npy.into_vec::<f32>().unwrap();
    (shape, data)
}

fn check(network: &str, outputs: &[&str]) {
    let Some(dir) = golden_dir() else { return };
    let bundle = ModelBundle::open_default().unwrap_or_else(|e| panic!("{e}"));
    let bytes = bundle.member(&format!("{network}.tflite")).unwrap();
    let model = Model::from_bytes(&bytes).unwrap_or_else(|e| panic!("{network}: {e}"));
    let interp = Interpreter::new(model).unwrap_or_else(|e| panic!("{network}: {e}"));
    let (shape, data) = npy(&dir.join(format!("{network}.input.npy")));
    let t = std::time::Instant::now();
    let got = interp
        .run(&[Tensor::f32(shape, data)])
        .unwrap_or_else(|e| panic!("{network}: {e}"));
    let elapsed = t.elapsed();
    assert_eq!(got.len(), outputs.len());
    for (g, name) in got.iter().zip(outputs) {
        let (want_shape, want) = npy(&dir.join(format!("{network}.output.{name}.npy")));
        let g_data = g.as_f32().unwrap();
        assert_eq!(
            g_data.len(),
            want.len(),
            "{network} {name}: {:?} vs {want_shape:?}",
            g.shape
        );
        let scale = want.iter().fold(0f32, |m, v| m.max(v.abs()));
        let worst = g_data
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        println!(
            "{network} {name}: worst difference {worst:.3e}, largest magnitude {scale:.3} ({:.2e} of it); run {elapsed:.0?}",
            worst / scale
        );
        assert!(
            worst <= 1e-3 * scale,
            "{network} {name}: {worst} > 1e-3 * {scale}"
        );
    }
}

/// Folding the ADD, RELU and PRELU after a convolution into it changes nothing but rounding:
/// each network's outputs, folded and unfolded, on the same input. Needs only the bundle.
#[test]
fn folded_nodes_give_the_unfolded_outputs() {
    let bundle = ModelBundle::open_default().unwrap_or_else(|e| panic!("{e}"));
    for network in [
        "face_detector",
        "face_landmarks_detector",
        "face_blendshapes",
    ] {
        let bytes = bundle.member(&format!("{network}.tflite")).unwrap();
        let folded = Interpreter::new(Model::from_bytes(&bytes).unwrap()).unwrap();
        let plain = Interpreter::unfolded(Model::from_bytes(&bytes).unwrap()).unwrap();
        let info = &folded.model().tensors[folded.model().inputs[0]];
        let n: usize = info.shape.iter().product();
        let input = Tensor::f32(
            info.shape.clone(),
            (0..n)
                .map(|i| ((i * 7919) % 1000) as f32 / 1000.0)
                .collect(),
        );
        let (a, b) = (
            folded.run(std::slice::from_ref(&input)).unwrap(),
            plain.run(std::slice::from_ref(&input)).unwrap(),
        );
        for (x, y) in a.iter().zip(&b) {
            let (x, y) = (x.as_f32().unwrap(), y.as_f32().unwrap());
            let scale = y.iter().fold(1e-6f32, |m, v| m.max(v.abs()));
            let worst = x
                .iter()
                .zip(y)
                .map(|(p, q)| (p - q).abs())
                .fold(0f32, f32::max);
            assert!(worst <= 1e-5 * scale, "{network}: {worst} of {scale}");
        }
        // The second run writes its convolutions into the first run's buffers (recycled,
        // not zeroed), and a different input first leaves other values in them.
        let other = Tensor::f32(info.shape.clone(), vec![0.25; n]);
        folded.run(std::slice::from_ref(&other)).unwrap();
        assert_eq!(
            folded.run(std::slice::from_ref(&input)).unwrap(),
            a,
            "{network}: a run on recycled buffers differs"
        );
        println!("{network}: {} nodes folded", folded.folded_nodes());
        if network != "face_blendshapes" {
            assert!(folded.folded_nodes() > 0, "{network}: nothing folded");
        }
    }
}

#[test]
fn face_detector_matches_litert() {
    check("face_detector", &["regressors", "classificators"]);
}

#[test]
fn face_landmarks_detector_matches_litert() {
    check(
        "face_landmarks_detector",
        &["Identity", "Identity_1", "Identity_2"],
    );
}

#[test]
fn face_blendshapes_matches_litert() {
    check("face_blendshapes", &["StatefulPartitionedCall_0"]);
}

#[test]
fn truncated_or_corrupt_model_files_are_errors() {
    let bundle = ModelBundle::open_default().unwrap_or_else(|e| panic!("{e}"));
    let bytes = bundle.member("face_detector.tflite").unwrap();
    for len in [
        0,
        7,
        100,
        bytes.len() / 3,
        bytes.len() / 2,
        bytes.len() * 9 / 10,
    ] {
        match Model::from_bytes(&bytes[..len]) {
            Ok(_) => panic!(
                "a model truncated to {len} of {} bytes was read",
                bytes.len()
            ),
            Err(e) => assert!(e.to_string().contains("corrupt TFLite model"), "{len}: {e}"),
        }
    }
    let mut not_tflite = bytes.clone();
    not_tflite[4..8].copy_from_slice(b"ABCD");
    let e = Model::from_bytes(&not_tflite).unwrap_err();
    assert!(e.to_string().contains("not a TFLite model"), "{e}");
    // Flipped bytes anywhere: an error or a model, never a panic.
    let mut rejected = 0;
    for k in 0..300usize {
        let mut b = bytes.clone();
        let at = (k * 7919 * 31) % (b.len() / 8);
        b[at] ^= 0xA5;
        rejected += usize::from(Model::from_bytes(&b).is_err());
    }
    println!("{rejected} of 300 single-byte corruptions in the first eighth were rejected");
}

/// Parses `bytes`, prepares the interpreter and runs it once on an input of 0.5 everywhere.
fn parse_prepare_run(bytes: &[u8]) -> Result<(), myoface::au_detect::tflite::TfliteError> {
    let model = Model::from_bytes(bytes)?;
    let inputs: Vec<Tensor> = model
        .inputs
        .iter()
        .map(|&i| {
            let shape = model.tensors[i].shape.clone();
            // A flipped input shape is refused here, not allocated.
            let n = myoface::au_detect::tflite::ops::checked_elements(&shape)?;
            Ok(Tensor::f32(shape, vec![0.5; n]))
        })
        .collect::<Result<_, myoface::au_detect::tflite::TfliteError>>()?;
    Interpreter::new(model)?.run(&inputs).map(drop)
}

/// A corrupt model that still parses is refused when it is prepared or run, and never panics
/// or aborts on an allocation: each of these single flipped bytes of the verified bundle's
/// networks did one or the other (a constant's DEQUANTIZE given a larger shape, a convolution's
/// bias swapped for another tensor, a width of 16.7 million pixels, a transpose's axis past
/// the rank), and a sweep of flipped bytes over every network runs to an answer or an error.
#[test]
fn corrupt_models_are_errors_when_prepared_or_run() {
    let bundle = ModelBundle::open_default().unwrap_or_else(|e| panic!("{e}"));
    let known = [
        ("face_detector.tflite", 209_812, 0x80u8),
        ("face_detector.tflite", 215_424, 0x10),
        ("face_detector.tflite", 198_802, 0xff),
        ("face_landmarks_detector.tflite", 2_466_768, 0x10),
        ("face_landmarks_detector.tflite", 2_468_257, 0x80),
        // A TRANSPOSE's permutation with an axis past the rank (found by a review).
        ("face_blendshapes.tflite", 5_156, 0x10),
        ("face_blendshapes.tflite", 5_159, 0x80),
    ];
    for (name, at, flip) in known {
        let mut bytes = bundle.member(name).unwrap();
        bytes[at] ^= flip;
        let outcome = std::panic::catch_unwind(|| parse_prepare_run(&bytes));
        match outcome {
            Ok(Err(e)) => println!("{name}, byte {at} ^ {flip:#x}: {e}"),
            Ok(Ok(())) => panic!("{name} with byte {at} ^ {flip:#x} ran as if it were whole"),
            Err(_) => panic!("{name} with byte {at} ^ {flip:#x} panicked"),
        }
    }
    for name in [
        "face_detector.tflite",
        "face_landmarks_detector.tflite",
        "face_blendshapes.tflite",
    ] {
        let original = bundle.member(name).unwrap();
        let mut errors = 0;
        for k in 0..150usize {
            let mut bytes = original.clone();
            let at = k.wrapping_mul(2_654_435_761) % bytes.len();
            bytes[at] ^= [0xA5u8, 0x01, 0x80, 0xFF, 0x10][k % 5];
            match std::panic::catch_unwind(|| parse_prepare_run(&bytes)) {
                Ok(r) => errors += usize::from(r.is_err()),
                Err(_) => panic!("{name} with byte {at} flipped panicked"),
            }
        }
        println!("{name}: {errors} of 150 flipped bytes gave an error, none a panic");
    }
}
