//! A TFLite model read into the interpreter's own types: tensors (constants dequantised to
//! `f32`, shape tensors kept as `i32`) and the operator list of the first subgraph.

use super::TfliteError;
use super::flatbuf::Table;

/// Element data of a tensor.
#[derive(Debug, Clone, PartialEq)]
pub enum Data {
    /// 32-bit floats (also every dequantised constant).
    F32(Vec<f32>),
    /// 32-bit integers (shapes, axes, paddings, permutations).
    I32(Vec<i32>),
}

impl Data {
    /// Number of elements.
    pub fn len(&self) -> usize {
        match self {
            Self::F32(v) => v.len(),
            Self::I32(v) => v.len(),
        }
    }

    /// Whether there are no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A tensor as declared in the model.
#[derive(Debug, Clone)]
pub struct TensorInfo {
    /// Name in the model.
    pub name: String,
    /// Declared shape.
    pub shape: Vec<usize>,
    /// The constant's data, for weights and shape tensors.
    pub constant: Option<Data>,
}

/// Fused activation of an operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    /// None.
    None,
    /// max(x, 0).
    Relu,
    /// clamp(x, -1, 1).
    ReluN1To1,
    /// clamp(x, 0, 6).
    Relu6,
    /// tanh(x).
    Tanh,
}

impl Activation {
    fn from_code(c: u8) -> Result<Self, TfliteError> {
        Ok(match c {
            0 => Activation::None,
            1 => Activation::Relu,
            2 => Activation::ReluN1To1,
            3 => Activation::Relu6,
            4 => Activation::Tanh,
            other => {
                return Err(TfliteError::Unsupported(format!(
                    "fused activation {other}"
                )));
            }
        })
    }

    /// Applies the activation.
    #[inline]
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Activation::None => x,
            Activation::Relu => x.max(0.0),
            Activation::ReluN1To1 => x.clamp(-1.0, 1.0),
            Activation::Relu6 => x.clamp(0.0, 6.0),
            Activation::Tanh => x.tanh(),
        }
    }
}

/// Padding of convolutions and pools.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Padding {
    /// Output size `ceil(in / stride)`, the input padded evenly (extra at the end).
    Same,
    /// No padding.
    Valid,
}

/// Window settings of a convolution or pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// Padding.
    pub padding: Padding,
    /// Stride along height and width.
    pub stride: [usize; 2],
    /// Dilation along height and width.
    pub dilation: [usize; 2],
}

/// An operator with its options.
#[derive(Debug, Clone, PartialEq)]
pub enum Op {
    /// CONV_2D.
    Conv2d(Window, Activation),
    /// DEPTHWISE_CONV_2D (depth multiplier from the filter shape).
    DepthwiseConv2d(Window, Activation),
    /// MAX_POOL_2D with its filter size.
    MaxPool2d(Window, [usize; 2], Activation),
    /// ADD.
    Add(Activation),
    /// SUB.
    Sub(Activation),
    /// MUL.
    Mul(Activation),
    /// DIV.
    Div(Activation),
    /// SQUARED_DIFFERENCE.
    SquaredDifference,
    /// NEG.
    Neg,
    /// PRELU.
    Prelu,
    /// RELU.
    Relu,
    /// LOGISTIC.
    Logistic,
    /// SQRT.
    Sqrt,
    /// RSQRT.
    Rsqrt,
    /// PAD (with zeros).
    Pad,
    /// CONCATENATION along an axis.
    Concatenation(i32, Activation),
    /// RESHAPE (new shape from the second input, or the options).
    Reshape(Vec<i32>),
    /// TRANSPOSE.
    Transpose,
    /// STRIDED_SLICE with its masks.
    StridedSlice(SliceMasks),
    /// MEAN.
    Mean(bool),
    /// SUM.
    Sum(bool),
    /// DEQUANTIZE (of a non-constant input; constants are folded at load).
    Dequantize,
}

/// The masks of STRIDED_SLICE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SliceMasks {
    /// Bit `i`: ignore `begin[i]`, start at the beginning (or end, for negative strides).
    pub begin: i32,
    /// Bit `i`: ignore `end[i]`, run to the end.
    pub end: i32,
    /// Ellipsis mask (unsupported unless 0).
    pub ellipsis: i32,
    /// New-axis mask (unsupported unless 0).
    pub new_axis: i32,
    /// Bit `i`: take the single index `begin[i]` and drop the axis.
    pub shrink_axis: i32,
    /// `end` is an offset from `begin`.
    pub offset: bool,
}

/// One operator of the graph.
#[derive(Debug, Clone)]
pub struct Node {
    /// The operator.
    pub op: Op,
    /// Input tensor indices (`None` for an omitted optional input).
    pub inputs: Vec<Option<usize>>,
    /// Output tensor indices.
    pub outputs: Vec<usize>,
}

/// A model: the first subgraph, ready to run.
#[derive(Debug, Clone)]
pub struct Model {
    /// Every tensor.
    pub tensors: Vec<TensorInfo>,
    /// Operators in execution order (constant DEQUANTIZE nodes folded away).
    pub nodes: Vec<Node>,
    /// Graph inputs.
    pub inputs: Vec<usize>,
    /// Graph outputs.
    pub outputs: Vec<usize>,
}

// Builtin operator codes (schema.fbs, BuiltinOperator).
const ADD: i32 = 0;
const CONCATENATION: i32 = 2;
const CONV_2D: i32 = 3;
const DEPTHWISE_CONV_2D: i32 = 4;
const DEQUANTIZE: i32 = 6;
const LOGISTIC: i32 = 14;
const MAX_POOL_2D: i32 = 17;
const MUL: i32 = 18;
const RELU: i32 = 19;
const RESHAPE: i32 = 22;
const PAD: i32 = 34;
const TRANSPOSE: i32 = 39;
const MEAN: i32 = 40;
const SUB: i32 = 41;
const DIV: i32 = 42;
const STRIDED_SLICE: i32 = 45;
const PRELU: i32 = 54;
const NEG: i32 = 59;
const SUM: i32 = 74;
const SQRT: i32 = 75;
const RSQRT: i32 = 76;
const SQUARED_DIFFERENCE: i32 = 99;

// Tensor types (schema.fbs, TensorType).
const FLOAT32: u8 = 0;
const FLOAT16: u8 = 1;
const INT32: u8 = 2;

fn window(o: Option<Table>) -> Result<(Window, Table), TfliteError> {
    let o = o.ok_or_else(|| TfliteError::Corrupt("a convolution without options".into()))?;
    let padding = match o.u8(0, 0)? {
        0 => Padding::Same,
        1 => Padding::Valid,
        p => return Err(TfliteError::Unsupported(format!("padding {p}"))),
    };
    let pos = |v: i32| usize::try_from(v.max(1)).unwrap_or(1);
    Ok((
        Window {
            padding,
            stride: [pos(o.i32(2, 1)?), pos(o.i32(1, 1)?)],
            dilation: [1, 1],
        },
        o,
    ))
}

fn act(o: Option<Table>, slot: usize) -> Result<Activation, TfliteError> {
    match o {
        Some(o) => Activation::from_code(o.u8(slot, 0)?),
        None => Ok(Activation::None),
    }
}

impl Model {
    /// Reads a `.tflite` file's bytes.
    pub fn from_bytes(buf: &[u8]) -> Result<Self, TfliteError> {
        if buf.len() < 8 {
            return Err(TfliteError::Corrupt(format!(
                "{} bytes is too short for a TFLite model",
                buf.len()
            )));
        }
        if &buf[4..8] != b"TFL3" {
            return Err(TfliteError::Corrupt(
                "no TFL3 identifier: not a TFLite model".into(),
            ));
        }
        let model = Table::root(buf)?;
        let codes: Vec<i32> = model
            .tables(1)?
            .iter()
            .map(|c| Ok(c.i32(3, 0)?.max(i32::from(c.u8(0, 0)? as i8))))
            .collect::<Result<_, TfliteError>>()?;
        let buffers = model.tables(4)?;
        let subgraph = model
            .tables(2)?
            .into_iter()
            .next()
            .ok_or_else(|| TfliteError::Corrupt("no subgraph".into()))?;

        let mut tensors = Vec::new();
        let mut types = Vec::new();
        for t in subgraph.tables(0)? {
            let shape: Vec<usize> = t
                .i32_vec(0)?
                .iter()
                .map(|&d| usize::try_from(d.max(1)).unwrap_or(1))
                .collect();
            let dtype = t.u8(1, FLOAT32)?;
            let name = t.string(3)?.unwrap_or("").to_owned();
            let buffer = t.u32(2, 0)? as usize;
            let data = match buffers.get(buffer) {
                Some(b) => {
                    let offset = b.u64(1, 0)? as usize;
                    if offset > 1 {
                        let size = b.u64(2, 0)? as usize;
                        buf.get(offset..offset + size)
                    } else {
                        b.bytes(0)?
                    }
                }
                None if buffer == 0 => None,
                None => {
                    return Err(TfliteError::Corrupt(format!(
                        "tensor {name} refers to buffer {buffer}, which does not exist"
                    )));
                }
            };
            let count: usize = shape.iter().product();
            let constant = match data.filter(|d| !d.is_empty()) {
                None => None,
                Some(d) => Some(decode(d, dtype, count, &name)?),
            };
            types.push(dtype);
            tensors.push(TensorInfo {
                name,
                shape,
                constant,
            });
        }
        let tensor_count = tensors.len();
        let index = |v: i32, what: &str| -> Result<Option<usize>, TfliteError> {
            if v < 0 {
                return Ok(None);
            }
            let i = v as usize;
            if i >= tensor_count {
                return Err(TfliteError::Corrupt(format!(
                    "{what} tensor index {i} out of range"
                )));
            }
            Ok(Some(i))
        };
        let inputs = subgraph
            .i32_vec(1)?
            .iter()
            .filter_map(|&v| index(v, "input").transpose())
            .collect::<Result<_, _>>()?;
        let outputs = subgraph
            .i32_vec(2)?
            .iter()
            .filter_map(|&v| index(v, "output").transpose())
            .collect::<Result<_, _>>()?;

        let mut nodes = Vec::new();
        for o in subgraph.tables(3)? {
            let code_index = o.u32(0, 0)? as usize;
            let code = *codes.get(code_index).ok_or_else(|| {
                TfliteError::Corrupt(format!("operator code {code_index} out of range"))
            })?;
            let ins: Vec<Option<usize>> = o
                .i32_vec(1)?
                .iter()
                .map(|&v| index(v, "operator input"))
                .collect::<Result<_, _>>()?;
            let outs: Vec<usize> = o
                .i32_vec(2)?
                .iter()
                .filter_map(|&v| index(v, "operator output").transpose())
                .collect::<Result<_, _>>()?;
            let opts = o.table(4)?;
            let op = match code {
                CONV_2D | DEPTHWISE_CONV_2D => {
                    let (mut w, t) = window(opts)?;
                    let (act_slot, dil_w, dil_h) = if code == CONV_2D {
                        (3, 4, 5)
                    } else {
                        (4, 5, 6)
                    };
                    let pos = |v: i32| usize::try_from(v.max(1)).unwrap_or(1);
                    w.dilation = [pos(t.i32(dil_h, 1)?), pos(t.i32(dil_w, 1)?)];
                    let a = Activation::from_code(t.u8(act_slot, 0)?)?;
                    if code == CONV_2D {
                        Op::Conv2d(w, a)
                    } else {
                        Op::DepthwiseConv2d(w, a)
                    }
                }
                MAX_POOL_2D => {
                    let (w, t) = window(opts)?;
                    let pos = |v: i32| usize::try_from(v.max(1)).unwrap_or(1);
                    let filter = [pos(t.i32(4, 1)?), pos(t.i32(3, 1)?)];
                    Op::MaxPool2d(w, filter, Activation::from_code(t.u8(5, 0)?)?)
                }
                ADD => Op::Add(act(opts, 0)?),
                SUB => Op::Sub(act(opts, 0)?),
                MUL => Op::Mul(act(opts, 0)?),
                DIV => Op::Div(act(opts, 0)?),
                SQUARED_DIFFERENCE => Op::SquaredDifference,
                NEG => Op::Neg,
                PRELU => Op::Prelu,
                RELU => Op::Relu,
                LOGISTIC => Op::Logistic,
                SQRT => Op::Sqrt,
                RSQRT => Op::Rsqrt,
                PAD => Op::Pad,
                CONCATENATION => {
                    Op::Concatenation(opts.map_or(Ok(0), |t| t.i32(0, 0))?, act(opts, 1)?)
                }
                RESHAPE => Op::Reshape(opts.map_or(Ok(Vec::new()), |t| t.i32_vec(0))?),
                TRANSPOSE => Op::Transpose,
                STRIDED_SLICE => {
                    let m = match opts {
                        Some(t) => SliceMasks {
                            begin: t.i32(0, 0)?,
                            end: t.i32(1, 0)?,
                            ellipsis: t.i32(2, 0)?,
                            new_axis: t.i32(3, 0)?,
                            shrink_axis: t.i32(4, 0)?,
                            offset: t.u8(5, 0)? != 0,
                        },
                        None => SliceMasks::default(),
                    };
                    if m.ellipsis != 0 || m.new_axis != 0 {
                        return Err(TfliteError::Unsupported(
                            "STRIDED_SLICE with ellipsis or new-axis masks".into(),
                        ));
                    }
                    Op::StridedSlice(m)
                }
                MEAN | SUM => {
                    let keep = opts.map_or(Ok(0), |t| t.u8(0, 0))? != 0;
                    if code == MEAN {
                        Op::Mean(keep)
                    } else {
                        Op::Sum(keep)
                    }
                }
                DEQUANTIZE => {
                    // A constant's dequantisation is folded: its output becomes the constant.
                    let src = ins.first().copied().flatten();
                    if let (Some(i), Some(&out)) = (src, outs.first())
                        && let Some(c) = tensors[i].constant.clone()
                    {
                        // The constant takes the output's shape, so its size must be that
                        // shape's (the kernels index the data by the shape).
                        let len = c.len();
                        let fits = tensors[out]
                            .shape
                            .iter()
                            .try_fold(1usize, |n, &d| n.checked_mul(d))
                            == Some(len);
                        if !fits {
                            return Err(TfliteError::Corrupt(format!(
                                "DEQUANTIZE of {} gives {len} values to {}, whose shape {:?} \
                                 holds another number",
                                tensors[i].name, tensors[out].name, tensors[out].shape
                            )));
                        }
                        tensors[out].constant = Some(c);
                        continue;
                    }
                    Op::Dequantize
                }
                other => {
                    return Err(TfliteError::Unsupported(format!(
                        "builtin operator {other}"
                    )));
                }
            };
            nodes.push(Node {
                op,
                inputs: ins,
                outputs: outs,
            });
        }
        let _ = types;
        Ok(Model {
            tensors,
            nodes,
            inputs,
            outputs,
        })
    }

    /// The index of the tensor named `name`.
    pub fn tensor_index(&self, name: &str) -> Option<usize> {
        self.tensors.iter().position(|t| t.name == name)
    }
}

fn decode(d: &[u8], dtype: u8, count: usize, name: &str) -> Result<Data, TfliteError> {
    let need = |size: usize| {
        if d.len() == count * size {
            Ok(())
        } else {
            Err(TfliteError::Corrupt(format!(
                "tensor {name}: {} bytes of data for {count} elements",
                d.len()
            )))
        }
    };
    Ok(match dtype {
        FLOAT32 => {
            need(4)?;
            Data::F32(
                d.chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect(),
            )
        }
        FLOAT16 => {
            need(2)?;
            Data::F32(
                d.chunks_exact(2)
                    .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
                    .collect(),
            )
        }
        INT32 => {
            need(4)?;
            Data::I32(
                d.chunks_exact(4)
                    .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect(),
            )
        }
        other => {
            return Err(TfliteError::Unsupported(format!(
                "tensor {name} of type {other}"
            )));
        }
    })
}
