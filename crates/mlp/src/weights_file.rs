//! The weight file: safetensors with plain `f32` arrays and JSON strings in the metadata.
//!
//! Tensors: `layers.{k}.weight` `[out, in]` and `layers.{k}.bias` `[out]` for `k = 0..=4`,
//! little-endian `F32`. Metadata (every value a string, as safetensors requires):
//!
//! | key | value |
//! |---|---|
//! | `format` | `myoface-mlp` |
//! | `format_version` | `1` |
//! | `architecture` | `17-100-100-100-100-56 relu` (informative) |
//! | `inputs` | JSON array of the 17 AU names in input order |
//! | `outputs` | JSON array of the 56 output names in order |
//! | `au_mean` | JSON array of 17 numbers: the mean of each input over the training set |
//! | `au_std` | JSON array of 17 positive numbers: its standard deviation |
//! | `au_min`, `au_max` | JSON arrays of 17 numbers: each input's range in the training set (optional: a file without them, written before they were kept, has no range) |
//!
//! The network computes `relu(W x + b)` layer by layer on `x = (aus' - au_mean) / au_std`,
//! where `aus'` is `aus` held to `au_min`..`au_max` (0 for an AU whose `au_std` is at most
//! [`crate::AuNormalization::MIN_STD`], one that never varied in training), the last layer
//! without ReLU. Tensor data is copied out of the file byte by byte, so a file whose
//! data is not 4-byte aligned in memory reads correctly.

use std::collections::HashMap;
use std::path::Path;

use safetensors::{Dtype, SafeTensors, tensor::TensorView};

use crate::{
    AU_COUNT, AU_NAMES, AuNormalization, LAYER_COUNT, LAYER_SIZES, LayerWeights, MlpError, Network,
    OUTPUT_COUNT,
};

/// The `format` metadata value of a myoface network.
pub const FORMAT: &str = "myoface-mlp";
/// The `format_version` this code writes and reads.
pub const FORMAT_VERSION: &str = "1";

fn weight_name(k: usize) -> String {
    format!("layers.{k}.weight")
}
fn bias_name(k: usize) -> String {
    format!("layers.{k}.bias")
}

/// The same safetensors bytes with the header's keys, and those of its metadata, in sorted order.
/// safetensors writes the metadata from a `HashMap`, whose order changes from run to run, so
/// the same network gave files that differed in their header; sorted, the same network always
/// gives the same bytes, and a checksum identifies it. The tensors' offsets count from the end
/// of the header, so the data is kept as it is.
fn sorted_header(bytes: &[u8]) -> Vec<u8> {
    use std::collections::BTreeMap;
    let header_len = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let (header, data) = bytes[8..].split_at(header_len);
    let mut top: BTreeMap<String, serde_json::Value> =
        serde_json::from_slice(header).expect("safetensors wrote a JSON object");
    if let Some(meta) = top.get_mut("__metadata__") {
        let sorted: BTreeMap<String, serde_json::Value> =
            serde_json::from_value(meta.take()).expect("the metadata is an object");
        *meta = serde_json::to_value(sorted).expect("strings serialise");
    }
    let mut text = serde_json::to_string(&top).expect("JSON values serialise");
    // safetensors pads the header with spaces so that the data starts 8-byte aligned.
    while !text.len().is_multiple_of(8) {
        text.push(' ');
    }
    let mut out = Vec::with_capacity(8 + text.len() + data.len());
    out.extend_from_slice(&(text.len() as u64).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    out.extend_from_slice(data);
    out
}

impl Network {
    /// The network as safetensors bytes: the same network always gives the same bytes.
    pub fn to_safetensors(&self) -> Vec<u8> {
        let bytes: Vec<(String, Vec<u8>, Vec<usize>)> = self
            .layers()
            .iter()
            .enumerate()
            .flat_map(|(k, l)| {
                let (inputs, outputs) = (LAYER_SIZES[k], LAYER_SIZES[k + 1]);
                [
                    (weight_name(k), le_bytes(&l.weight), vec![outputs, inputs]),
                    (bias_name(k), le_bytes(&l.bias), vec![outputs]),
                ]
            })
            .collect();
        let views = bytes.iter().map(|(name, data, shape)| {
            let view = TensorView::new(Dtype::F32, shape.clone(), data)
                .expect("shape and data length agree by construction");
            (name.clone(), view)
        });
        let n = self.normalization();
        let metadata = HashMap::from([
            ("format".to_owned(), FORMAT.to_owned()),
            ("format_version".to_owned(), FORMAT_VERSION.to_owned()),
            (
                "architecture".to_owned(),
                "17-100-100-100-100-56 relu".to_owned(),
            ),
            ("inputs".to_owned(), json(&AU_NAMES)),
            ("outputs".to_owned(), json(self.output_names())),
            ("au_mean".to_owned(), json(&n.mean)),
            ("au_std".to_owned(), json(&n.std)),
            ("au_min".to_owned(), json(&n.min)),
            ("au_max".to_owned(), json(&n.max)),
        ]);
        let bytes = safetensors::serialize(views, Some(metadata))
            .expect("a few small tensors and string metadata always serialise");
        sorted_header(&bytes)
    }

    /// Writes the network to `path`. The file is written next to it under a temporary name and
    /// renamed into place, so an existing file is replaced whole or not at all.
    pub fn save(&self, path: &Path) -> Result<(), MlpError> {
        let io = |source| MlpError::Io {
            path: path.to_owned(),
            source,
        };
        myoface_files::write_replacing(path, &self.to_safetensors()).map_err(io)
    }

    /// Reads a network from a weight file.
    pub fn load(path: &Path) -> Result<Self, MlpError> {
        let bytes = std::fs::read(path).map_err(|source| MlpError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_safetensors(&bytes, &path.display().to_string())
    }

    /// Reads a network from safetensors bytes; `origin` names them in errors (a path, say).
    ///
    /// Checks, in this order: the safetensors structure, the metadata, that exactly the ten
    /// tensors are present, each one's dtype and shape, and that every value is finite.
    pub fn from_safetensors(bytes: &[u8], origin: &str) -> Result<Self, MlpError> {
        let not_st = |e: safetensors::SafeTensorError| MlpError::NotSafetensors {
            origin: origin.to_owned(),
            detail: e.to_string(),
        };
        let (_, header) = SafeTensors::read_metadata(bytes).map_err(not_st)?;
        let tensors = SafeTensors::deserialize(bytes).map_err(not_st)?;
        let meta = Metadata {
            origin,
            map: header.metadata().as_ref(),
        };

        let format = meta.string("format")?;
        if format != FORMAT {
            return Err(meta.bad("format", format!("is `{format}`, expected `{FORMAT}`")));
        }
        let version = meta.string("format_version")?;
        if version != FORMAT_VERSION {
            return Err(meta.bad(
                "format_version",
                format!("is `{version}`; this program reads version {FORMAT_VERSION}"),
            ));
        }
        let inputs: Vec<String> = meta.json("inputs")?;
        if inputs != AU_NAMES {
            return Err(meta.bad(
                "inputs",
                format!("is {inputs:?}; the network's input order is {AU_NAMES:?}"),
            ));
        }
        let outputs: Vec<String> = meta.json("outputs")?;
        if outputs.len() != OUTPUT_COUNT {
            return Err(meta.bad(
                "outputs",
                format!("has {} names, expected {OUTPUT_COUNT}", outputs.len()),
            ));
        }
        crate::network::check_output_names(&outputs).map_err(|p| meta.bad("outputs", p))?;
        let mean = meta.array17("au_mean")?;
        let std = meta.array17("au_std")?;
        // Files written before the training range was kept have none: no bound.
        let unbounded = AuNormalization::identity();
        let min = meta.optional_array17("au_min")?.unwrap_or(unbounded.min);
        let max = meta.optional_array17("au_max")?.unwrap_or(unbounded.max);
        let normalization = AuNormalization {
            mean,
            std,
            min,
            max,
        };
        normalization
            .validate()
            .map_err(|p| meta.bad("au_mean/au_std/au_min/au_max", p))?;

        let expected: Vec<String> = (0..LAYER_COUNT)
            .flat_map(|k| [weight_name(k), bias_name(k)])
            .collect();
        for name in tensors.names() {
            if !expected.iter().any(|e| e == name) {
                return Err(MlpError::UnexpectedTensor {
                    origin: origin.to_owned(),
                    name: name.to_owned(),
                });
            }
        }
        let read = |name: String, shape: Vec<usize>| -> Result<Vec<f32>, MlpError> {
            let view = tensors.tensor(&name).map_err(|_| MlpError::MissingTensor {
                origin: origin.to_owned(),
                name: name.clone(),
            })?;
            if view.dtype() != Dtype::F32 {
                return Err(MlpError::WrongDtype {
                    origin: origin.to_owned(),
                    name,
                    found: format!("{:?}", view.dtype()),
                });
            }
            if view.shape() != shape.as_slice() {
                return Err(MlpError::WrongShape {
                    origin: origin.to_owned(),
                    name,
                    found: view.shape().to_vec(),
                    expected: shape,
                });
            }
            // Copied, not reinterpreted: the data need not be aligned.
            let values: Vec<f32> = view
                .data()
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            if let Some(index) = values.iter().position(|v| !v.is_finite()) {
                return Err(MlpError::NonFiniteWeight {
                    origin: origin.to_owned(),
                    name,
                    index,
                    value: values[index],
                });
            }
            Ok(values)
        };
        let mut layers = Vec::with_capacity(LAYER_COUNT);
        for k in 0..LAYER_COUNT {
            let (i, o) = (LAYER_SIZES[k], LAYER_SIZES[k + 1]);
            layers.push(LayerWeights {
                weight: read(weight_name(k), vec![o, i])?,
                bias: read(bias_name(k), vec![o])?,
            });
        }
        Network::from_layers(layers, normalization, outputs)
    }
}

/// The file's metadata, with errors that name the file and key.
struct Metadata<'a> {
    origin: &'a str,
    map: Option<&'a HashMap<String, String>>,
}

impl Metadata<'_> {
    fn bad(&self, key: &str, problem: String) -> MlpError {
        MlpError::BadMetadata {
            origin: self.origin.to_owned(),
            key: key.to_owned(),
            problem,
        }
    }

    fn string(&self, key: &str) -> Result<&str, MlpError> {
        self.map
            .and_then(|m| m.get(key))
            .map(String::as_str)
            .ok_or_else(|| {
                self.bad(
                    key,
                    "is missing (is this a myoface network file?)".to_owned(),
                )
            })
    }

    fn json<T: for<'de> serde::Deserialize<'de>>(&self, key: &str) -> Result<T, MlpError> {
        serde_json::from_str(self.string(key)?)
            .map_err(|e| self.bad(key, format!("is not the expected JSON: {e}")))
    }

    fn array17(&self, key: &str) -> Result<[f32; AU_COUNT], MlpError> {
        let v: Vec<f32> = self.json(key)?;
        v.try_into().map_err(|v: Vec<f32>| {
            self.bad(key, format!("has {} numbers, expected {AU_COUNT}", v.len()))
        })
    }

    /// [`Metadata::array17`] of a key that may be absent.
    fn optional_array17(&self, key: &str) -> Result<Option<[f32; AU_COUNT]>, MlpError> {
        match self.map.and_then(|m| m.get(key)) {
            Some(_) => self.array17(key).map(Some),
            None => Ok(None),
        }
    }
}

fn le_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn json<T: serde::Serialize + ?Sized>(value: &T) -> String {
    serde_json::to_string(value).expect("names and finite numbers serialise")
}
