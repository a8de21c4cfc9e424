//! Runs a [`Model`]: operators in order over an arena of tensors.

use std::borrow::Cow;

use super::TfliteError;
use super::model::{Data, Model, Op};
use super::ops::{self, PackedConv, PackedDepthwise};

/// A tensor value.
#[derive(Debug, Clone, PartialEq)]
pub struct Tensor {
    /// Shape.
    pub shape: Vec<usize>,
    /// Elements.
    pub data: Data,
}

impl Tensor {
    /// An `f32` tensor.
    pub fn f32(shape: Vec<usize>, data: Vec<f32>) -> Self {
        Self {
            shape,
            data: Data::F32(data),
        }
    }

    /// The `f32` elements (an error for an integer tensor).
    pub fn as_f32(&self) -> Result<&[f32], TfliteError> {
        match &self.data {
            Data::F32(v) => Ok(v),
            Data::I32(_) => Err(TfliteError::Shape(
                "expected a float tensor, got int32".into(),
            )),
        }
    }

    fn as_i32(&self) -> Result<&[i32], TfliteError> {
        match &self.data {
            Data::I32(v) => Ok(v),
            Data::F32(_) => Err(TfliteError::Shape(
                "expected an int32 tensor, got float".into(),
            )),
        }
    }
}

/// Filters repacked once per model.
#[derive(Debug, Clone)]
enum Prepared {
    None,
    Conv(PackedConv),
    Depthwise(PackedDepthwise),
}

/// A model ready to run many times.
#[derive(Debug, Clone)]
pub struct Interpreter {
    model: Model,
    prepared: Vec<Prepared>,
    /// The constant tensors, made once; a run borrows them.
    constants: Vec<Option<Tensor>>,
}

impl Interpreter {
    /// Prepares `model` (repacks the convolution filters).
    pub fn new(model: Model) -> Result<Self, TfliteError> {
        let mut prepared = Vec::with_capacity(model.nodes.len());
        for node in &model.nodes {
            let constant = |k: usize| -> Result<(&[f32], &[usize]), TfliteError> {
                let i = node.inputs.get(k).copied().flatten().ok_or_else(|| {
                    TfliteError::Shape(format!("{:?} is missing input {k}", node.op))
                })?;
                let t = &model.tensors[i];
                match &t.constant {
                    Some(Data::F32(v)) => Ok((v, &t.shape)),
                    _ => Err(TfliteError::Unsupported(format!(
                        "{:?} with a non-constant filter {}",
                        node.op, t.name
                    ))),
                }
            };
            let bias = |k: usize| {
                node.inputs.get(k).copied().flatten().and_then(|i| {
                    match &model.tensors[i].constant {
                        Some(Data::F32(v)) => Some(v.as_slice()),
                        _ => None,
                    }
                })
            };
            prepared.push(match node.op {
                Op::Conv2d(..) => {
                    let (w, s) = constant(1)?;
                    Prepared::Conv(PackedConv::new(w, s, bias(2))?)
                }
                Op::DepthwiseConv2d(..) => {
                    let (w, s) = constant(1)?;
                    let [1, kh, kw, cout] = *s else {
                        return Err(TfliteError::Shape(format!("depthwise filter shape {s:?}")));
                    };
                    // The multiplier from the declared input channels; the kernel checks the
                    // actual input against it.
                    let cin = node
                        .inputs
                        .first()
                        .copied()
                        .flatten()
                        .and_then(|i| model.tensors[i].shape.get(3).copied())
                        .unwrap_or(cout)
                        .max(1);
                    Prepared::Depthwise(PackedDepthwise {
                        cout,
                        mult: (cout / cin).max(1),
                        k: [kh, kw],
                        w: w.to_vec(),
                        bias: bias(2).map_or_else(|| vec![0.0; cout], <[f32]>::to_vec),
                    })
                }
                _ => Prepared::None,
            });
        }
        let constants = model
            .tensors
            .iter()
            .map(|t| {
                t.constant.as_ref().map(|c| Tensor {
                    shape: t.shape.clone(),
                    data: c.clone(),
                })
            })
            .collect();
        Ok(Self {
            model,
            prepared,
            constants,
        })
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Runs the model on `inputs` (one per graph input, in order) and returns the graph outputs.
    pub fn run(&self, inputs: &[Tensor]) -> Result<Vec<Tensor>, TfliteError> {
        self.run_timed(inputs, &mut |_, _| {})
    }

    /// As [`Interpreter::run`], reporting each operator and the time it took (for profiling).
    pub fn run_timed(
        &self,
        inputs: &[Tensor],
        on_node: &mut dyn FnMut(&Op, std::time::Duration),
    ) -> Result<Vec<Tensor>, TfliteError> {
        let m = &self.model;
        if inputs.len() != m.inputs.len() {
            return Err(TfliteError::Shape(format!(
                "the model takes {} inputs, {} given",
                m.inputs.len(),
                inputs.len()
            )));
        }
        // Constants and inputs are borrowed; only computed tensors are owned.
        let mut values: Vec<Option<Cow<'_, Tensor>>> = self
            .constants
            .iter()
            .map(|c| c.as_ref().map(Cow::Borrowed))
            .collect();
        for (&i, t) in m.inputs.iter().zip(inputs) {
            let want = &m.tensors[i].shape;
            let count: usize = t.shape.iter().product();
            if &t.shape != want || t.as_f32()?.len() != count {
                return Err(TfliteError::Shape(format!(
                    "input {} has shape {:?}, the model wants {want:?}",
                    m.tensors[i].name, t.shape
                )));
            }
            values[i] = Some(Cow::Borrowed(t));
        }
        for (node, prep) in m.nodes.iter().zip(&self.prepared) {
            let started = std::time::Instant::now();
            let get = |k: usize| -> Result<&Tensor, TfliteError> {
                let i = node.inputs.get(k).copied().flatten().ok_or_else(|| {
                    TfliteError::Shape(format!("{:?} is missing input {k}", node.op))
                })?;
                values[i].as_deref().ok_or_else(|| {
                    TfliteError::Shape(format!(
                        "tensor {} is used before it is computed",
                        m.tensors[i].name
                    ))
                })
            };
            let x = get(0)?;
            let unary = |f: fn(f32) -> f32| -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
                Ok((x.as_f32()?.iter().map(|&v| f(v)).collect(), x.shape.clone()))
            };
            let (data, shape) = match (&node.op, prep) {
                (Op::Conv2d(w, a), Prepared::Conv(f)) => {
                    ops::conv2d(x.as_f32()?, &x.shape, f, *w, *a)?
                }
                (Op::DepthwiseConv2d(w, a), Prepared::Depthwise(f)) => {
                    ops::depthwise(x.as_f32()?, &x.shape, f, *w, *a)?
                }
                (Op::MaxPool2d(w, k, a), _) => ops::max_pool(x.as_f32()?, &x.shape, *w, *k, *a)?,
                (Op::Add(a), _) => {
                    let y = get(1)?;
                    let a = *a;
                    ops::binary(x.as_f32()?, &x.shape, y.as_f32()?, &y.shape, move |p, q| {
                        a.apply(p + q)
                    })?
                }
                (Op::Sub(a), _) => {
                    let y = get(1)?;
                    let a = *a;
                    ops::binary(x.as_f32()?, &x.shape, y.as_f32()?, &y.shape, move |p, q| {
                        a.apply(p - q)
                    })?
                }
                (Op::Mul(a), _) => {
                    let y = get(1)?;
                    let a = *a;
                    ops::binary(x.as_f32()?, &x.shape, y.as_f32()?, &y.shape, move |p, q| {
                        a.apply(p * q)
                    })?
                }
                (Op::Div(a), _) => {
                    let y = get(1)?;
                    let a = *a;
                    ops::binary(x.as_f32()?, &x.shape, y.as_f32()?, &y.shape, move |p, q| {
                        a.apply(p / q)
                    })?
                }
                (Op::SquaredDifference, _) => {
                    let y = get(1)?;
                    ops::binary(x.as_f32()?, &x.shape, y.as_f32()?, &y.shape, |p, q| {
                        (p - q) * (p - q)
                    })?
                }
                (Op::Prelu, _) => {
                    let y = get(1)?;
                    ops::binary(x.as_f32()?, &x.shape, y.as_f32()?, &y.shape, |p, q| {
                        if p >= 0.0 { p } else { p * q }
                    })?
                }
                (Op::Neg, _) => unary(|v| -v)?,
                (Op::Relu, _) => unary(|v| v.max(0.0))?,
                (Op::Logistic, _) => unary(|v| 1.0 / (1.0 + (-v).exp()))?,
                (Op::Sqrt, _) => unary(f32::sqrt)?,
                (Op::Rsqrt, _) => unary(|v| 1.0 / v.sqrt())?,
                (Op::Dequantize, _) => unary(|v| v)?,
                (Op::Pad, _) => ops::pad(x.as_f32()?, &x.shape, get(1)?.as_i32()?)?,
                (Op::Concatenation(axis, a), _) => {
                    let parts: Vec<(&[f32], &[usize])> = (0..node.inputs.len())
                        .map(|k| {
                            let t = get(k)?;
                            Ok((t.as_f32()?, t.shape.as_slice()))
                        })
                        .collect::<Result<_, TfliteError>>()?;
                    let (mut d, s) = ops::concat(&parts, *axis)?;
                    if *a != super::model::Activation::None {
                        d.iter_mut().for_each(|v| *v = a.apply(*v));
                    }
                    (d, s)
                }
                (Op::Reshape(opt), _) => {
                    let target: Vec<i32> = match node.inputs.get(1).copied().flatten() {
                        Some(_) => get(1)?.as_i32()?.to_vec(),
                        None => opt.clone(),
                    };
                    let count: usize = x.shape.iter().product();
                    let known: usize = target
                        .iter()
                        .filter(|&&d| d > 0)
                        .map(|&d| d as usize)
                        .product();
                    let shape: Vec<usize> = target
                        .iter()
                        .map(|&d| {
                            if d < 0 {
                                count / known.max(1)
                            } else {
                                d as usize
                            }
                        })
                        .collect();
                    if shape.iter().product::<usize>() != count {
                        return Err(TfliteError::Shape(format!(
                            "cannot reshape {:?} to {target:?}",
                            x.shape
                        )));
                    }
                    (x.as_f32()?.to_vec(), shape)
                }
                (Op::Transpose, _) => ops::transpose(x.as_f32()?, &x.shape, get(1)?.as_i32()?)?,
                (Op::StridedSlice(masks), _) => ops::strided_slice(
                    x.as_f32()?,
                    &x.shape,
                    get(1)?.as_i32()?,
                    get(2)?.as_i32()?,
                    get(3)?.as_i32()?,
                    *masks,
                )?,
                (Op::Mean(keep), _) => {
                    ops::reduce(x.as_f32()?, &x.shape, get(1)?.as_i32()?, *keep, true)?
                }
                (Op::Sum(keep), _) => {
                    ops::reduce(x.as_f32()?, &x.shape, get(1)?.as_i32()?, *keep, false)?
                }
                (op, _) => {
                    return Err(TfliteError::Unsupported(format!(
                        "{op:?} without its prepared filter"
                    )));
                }
            };
            let out = *node
                .outputs
                .first()
                .ok_or_else(|| TfliteError::Shape(format!("{:?} has no output", node.op)))?;
            values[out] = Some(Cow::Owned(Tensor::f32(shape, data)));
            on_node(&node.op, started.elapsed());
        }
        m.outputs
            .iter()
            .map(|&i| {
                values[i].take().map(Cow::into_owned).ok_or_else(|| {
                    TfliteError::Shape(format!("output {} was never computed", m.tensors[i].name))
                })
            })
            .collect()
    }
}
