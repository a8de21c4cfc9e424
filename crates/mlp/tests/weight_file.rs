//! The weight file: a round trip, unaligned buffers, and bad files that give clear errors.

mod common;

use std::collections::HashMap;

use myoface_mlp::{AU_COUNT, AuNormalization, MlpError, Network};
use safetensors::Dtype;
use safetensors::tensor::TensorView;

/// Rebuilds a valid file's tensors and metadata with `edit` applied, as safetensors bytes.
fn rewrite(
    net: &Network,
    edit: impl FnOnce(&mut Vec<(String, Dtype, Vec<usize>, Vec<u8>)>, &mut HashMap<String, String>),
) -> Vec<u8> {
    let bytes = net.to_safetensors();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let mut tensors: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = st
        .tensors()
        .into_iter()
        .map(|(n, v)| (n, v.dtype(), v.shape().to_vec(), v.data().to_vec()))
        .collect();
    let mut metadata = meta.metadata().clone().unwrap();
    edit(&mut tensors, &mut metadata);
    let views: Vec<(String, TensorView)> = tensors
        .iter()
        .map(|(n, d, s, b)| (n.clone(), TensorView::new(*d, s.clone(), b).unwrap()))
        .collect();
    safetensors::serialize(views, Some(metadata)).unwrap()
}

fn load_err(bytes: &[u8]) -> String {
    let e = Network::from_safetensors(bytes, "test.safetensors").unwrap_err();
    let text = e.to_string();
    assert!(
        text.starts_with("test.safetensors"),
        "error names the file: {text}"
    );
    text
}

#[test]
fn round_trip_is_exact() {
    let net = common::random_network(1);
    let back = Network::from_safetensors(&net.to_safetensors(), "memory").unwrap();
    assert_eq!(back.layers(), net.layers());
    assert_eq!(back.normalization(), net.normalization());
    assert_eq!(back.output_names(), net.output_names());

    let dir = std::env::temp_dir().join(format!("myoface-mlp-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("w.safetensors");
    net.save(&path).unwrap();
    assert_eq!(Network::load(&path).unwrap().layers(), net.layers());
    std::fs::remove_dir_all(&dir).ok();
    // A file written before the training range was kept reads with no range.
    let older = rewrite(&net, |_, m| {
        m.remove("au_min");
        m.remove("au_max");
    });
    let back = Network::from_safetensors(&older, "older").unwrap();
    let unbounded = AuNormalization::identity();
    assert_eq!(back.normalization().min, unbounded.min);
    assert_eq!(back.normalization().max, unbounded.max);
    assert_eq!(back.normalization().mean, net.normalization().mean);
}

#[test]
fn the_same_network_gives_the_same_bytes() {
    // The metadata went out in a HashMap's order, which changes with every map (and run).
    let net = common::random_network(2);
    let first = net.to_safetensors();
    for _ in 0..8 {
        assert_eq!(net.to_safetensors(), first);
    }
    let header_len = u64::from_le_bytes(first[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&first[8..8 + header_len]).unwrap();
    let keys = [
        "\"__metadata__\"",
        "\"layers.0.bias\"",
        "\"layers.4.weight\"",
    ];
    let at: Vec<usize> = keys.iter().map(|k| header.find(k).unwrap()).collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "{header}");
    let meta = [
        "\"architecture\"",
        "\"au_mean\"",
        "\"au_std\"",
        "\"format\"",
        "\"outputs\"",
    ];
    let at: Vec<usize> = meta.iter().map(|k| header.find(k).unwrap()).collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "{header}");
    assert_eq!((8 + header_len) % 8, 0);
    assert_eq!(
        Network::from_safetensors(&first, "x").unwrap().layers(),
        net.layers()
    );
}

#[test]
fn unaligned_buffer_reads_the_same() {
    let net = common::random_network(2);
    let bytes = net.to_safetensors();
    for shift in 1..4 {
        let mut shifted = vec![0u8; shift];
        shifted.extend_from_slice(&bytes);
        let back = Network::from_safetensors(&shifted[shift..], "shifted").unwrap();
        assert_eq!(back.layers(), net.layers(), "shift {shift}");
    }
}

#[test]
fn truncated_file_is_an_error() {
    let bytes = common::random_network(3).to_safetensors();
    for len in [0, 5, 100, bytes.len() / 2, bytes.len() - 1] {
        let e = load_err(&bytes[..len]);
        assert!(e.contains("not a valid safetensors file"), "{len}: {e}");
    }
}

#[test]
fn wrong_shape_is_an_error() {
    let net = common::random_network(4);
    let bytes = rewrite(&net, |t, _| {
        let w = t.iter_mut().find(|t| t.0 == "layers.1.weight").unwrap();
        w.2 = vec![50, 200]; // same size, wrong shape
    });
    let e = load_err(&bytes);
    assert!(
        e.contains("`layers.1.weight` has shape [50, 200], expected [100, 100]"),
        "{e}"
    );

    let bytes = rewrite(&net, |t, _| {
        let w = t.iter_mut().find(|t| t.0 == "layers.4.bias").unwrap();
        w.2 = vec![55];
        w.3.truncate(55 * 4);
    });
    let e = load_err(&bytes);
    assert!(
        e.contains("`layers.4.bias` has shape [55], expected [56]"),
        "{e}"
    );
}

#[test]
fn missing_and_unexpected_tensors_are_errors() {
    let net = common::random_network(5);
    let bytes = rewrite(&net, |t, _| t.retain(|t| t.0 != "layers.2.bias"));
    let e = load_err(&bytes);
    assert!(e.contains("tensor `layers.2.bias` is missing"), "{e}");

    let bytes = rewrite(&net, |t, _| {
        t.push(("extra".into(), Dtype::F32, vec![1], vec![0; 4]));
    });
    let e = load_err(&bytes);
    assert!(e.contains("unexpected tensor `extra`"), "{e}");
}

#[test]
fn wrong_dtype_is_an_error() {
    let net = common::random_network(6);
    let bytes = rewrite(&net, |t, _| {
        let b = t.iter_mut().find(|t| t.0 == "layers.0.bias").unwrap();
        b.1 = Dtype::F64;
        b.3 = vec![0; 100 * 8];
    });
    let e = load_err(&bytes);
    assert!(e.contains("`layers.0.bias` is F64, expected F32"), "{e}");
}

#[test]
fn nan_weights_are_an_error() {
    let net = common::random_network(7);
    for bad in [f32::NAN, f32::INFINITY] {
        let bytes = rewrite(&net, |t, _| {
            let w = t.iter_mut().find(|t| t.0 == "layers.3.weight").unwrap();
            w.3[40..44].copy_from_slice(&bad.to_le_bytes());
        });
        let e = load_err(&bytes);
        assert!(e.contains("`layers.3.weight` element 10 is"), "{e}");
        assert!(e.contains("must be finite"), "{e}");
    }
}

#[test]
fn bad_metadata_is_an_error() {
    let net = common::random_network(8);
    let range = |v: &str| format!("[{}]", vec![v; 17].join(","));
    let (low, high) = (range("9"), range("-1"));
    let cases: [(&str, Option<&str>, &str); 7] = [
        // A range the wrong way round; one of the wrong length.
        ("au_min", Some(&low), "the range of AU01 is 9 to"),
        ("au_max", Some(&high), "the range of AU01 is"),
        ("au_std", None, "metadata `au_std`: is missing"),
        (
            "au_mean",
            Some("[1, 2]"),
            "metadata `au_mean`: has 2 numbers, expected 17",
        ),
        (
            "au_std",
            Some(&format!("[{}]", ["0"; 17].join(","))),
            "standard deviation of AU01 is 0",
        ),
        (
            "inputs",
            Some("[\"AU02\"]"),
            "metadata `inputs`: is [\"AU02\"]",
        ),
        (
            "format",
            Some("something-else"),
            "metadata `format`: is `something-else`",
        ),
    ];
    for (key, value, expected) in cases {
        let bytes = rewrite(&net, |_, m| match value {
            Some(v) => {
                m.insert(key.into(), v.into());
            }
            None => {
                m.remove(key);
            }
        });
        let e = load_err(&bytes);
        assert!(e.contains(expected), "{key}: {e}");
    }
}

#[test]
fn missing_file_and_nan_input_are_errors() {
    let e = Network::load(std::path::Path::new("/nonexistent/w.safetensors")).unwrap_err();
    assert!(matches!(e, MlpError::Io { .. }), "{e}");
    assert!(e.to_string().contains("/nonexistent/w.safetensors"), "{e}");

    let net = common::random_network(9);
    let mut aus = [1.0f32; AU_COUNT];
    aus[8] = f32::NAN;
    let e = net.infer(&aus).unwrap_err().to_string();
    assert!(e.contains("AU12"), "{e}");
    let mut batch = vec![1.0f32; 3 * AU_COUNT];
    batch[2 * AU_COUNT + 16] = f32::INFINITY;
    let mut out = vec![0.0; 3 * 56];
    let e = net.infer_batch(&batch, &mut out).unwrap_err().to_string();
    assert!(e.contains("input 2, AU45"), "{e}");
    let e = net
        .infer_batch(&batch[..20], &mut out)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a multiple of 17"), "{e}");
}

#[test]
fn overflowing_weights_and_repeated_names_are_errors() {
    // Finite weights that overflow f32 on an ordinary input: an error naming the output, on
    // every path (ReLU had turned the NaN into 0, and the outputs looked plausible).
    let net = common::random_network(11);
    let mut layers = net.layers().to_vec();
    layers[0].weight.fill(3e38);
    let huge = Network::from_layers(
        layers,
        net.normalization().clone(),
        net.output_names().to_vec(),
    )
    .unwrap();
    let aus = [5.0f32; AU_COUNT];
    let e = huge.infer(&aus).unwrap_err();
    assert!(
        matches!(e, MlpError::NonFiniteOutput { sample: 0, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("overflow"), "{e}");
    let batch: Vec<f32> = (0..200 * AU_COUNT).map(|i| (i % 6) as f32).collect();
    let mut out = vec![0.0; 200 * 56];
    assert!(huge.infer_batch(&batch, &mut out).is_err());
    assert!(huge.infer_batch_parallel(&batch, &mut out).is_err());
    // A caller maps outputs by name: a repeated or empty name is refused.
    for (k, name) in [(1, net.output_names()[0].clone()), (5, " ".to_owned())] {
        let mut names = net.output_names().to_vec();
        names[k] = name;
        let bytes = rewrite(&net, |_, m| {
            m.insert("outputs".into(), serde_json::to_string(&names).unwrap());
        });
        let e = load_err(&bytes);
        assert!(e.contains("both named") || e.contains("empty name"), "{e}");
    }
}

#[test]
fn parallel_batch_equals_one_core_and_single() {
    let net = common::random_network(10);
    let n = 3000;
    let aus = common::random_aus(11, n);
    let (mut a, mut b) = (vec![0.0; n * 56], vec![0.0; n * 56]);
    net.infer_batch(&aus, &mut a).unwrap();
    net.infer_batch_parallel(&aus, &mut b).unwrap();
    assert_eq!(a, b);
    for i in [0, 1, 63, 64, 2999] {
        let x: [f32; AU_COUNT] = aus[i * AU_COUNT..][..AU_COUNT].try_into().unwrap();
        let y = net.infer(&x).unwrap();
        for o in 0..56 {
            approx::assert_relative_eq!(y[o], a[i * 56 + o], max_relative = 1e-5, epsilon = 1e-5);
        }
    }
}
