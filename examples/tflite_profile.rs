//! Where the TFLite interpreter spends its time: per operator kind, for each FaceLandmarker
//! network (`cargo run --release --example tflite_profile`).

use std::collections::BTreeMap;
use std::time::Duration;

use myoface::au_detect::tflite::{Interpreter, Model, Tensor};
use myoface::tissue::assets::ModelBundle;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let bundle = ModelBundle::open_default()?;
    for name in [
        "face_detector",
        "face_landmarks_detector",
        "face_blendshapes",
    ] {
        let model = Model::from_bytes(&bundle.member(&format!("{name}.tflite"))?)?;
        let shape = model.tensors[model.inputs[0]].shape.clone();
        let n: usize = shape.iter().product();
        let input = Tensor::f32(shape, vec![0.5; n]);
        let interp = Interpreter::new(model)?;
        let mut by_kind: BTreeMap<String, (usize, Duration)> = BTreeMap::new();
        for _ in 0..10 {
            interp.run_timed(std::slice::from_ref(&input), &mut |op, d| {
                let kind = format!("{op:?}");
                let kind = if std::env::var_os("DETAIL").is_some() {
                    kind
                } else {
                    kind.split(['(', ' ']).next().unwrap_or("").to_owned()
                };
                let e = by_kind.entry(kind).or_default();
                e.0 += 1;
                e.1 += d;
            })?;
        }
        let total: Duration = by_kind.values().map(|v| v.1).sum();
        println!("{name}: {:.2} ms per run", total.as_secs_f64() * 100.0);
        let mut rows: Vec<_> = by_kind.into_iter().collect();
        rows.sort_by_key(|r| std::cmp::Reverse(r.1.1));
        for (kind, (count, d)) in rows {
            println!(
                "  {kind:<20} {:>4} ops {:>8.3} ms",
                count / 10,
                d.as_secs_f64() * 100.0
            );
        }
    }
    Ok(())
}
