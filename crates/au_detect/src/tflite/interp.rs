//! Runs a [`Model`]: operators in order over an arena of tensors.

use std::borrow::Cow;

use super::TfliteError;
use super::gemm::Epilogue;
use super::model::{Activation, Data, Model, Op};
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

/// What a run does at a node, after the nodes that follow a convolution are folded into it.
#[derive(Debug, Clone)]
enum Step {
    /// Runs the node as it is.
    Run,
    /// Folded into an earlier convolution: nothing to do.
    Skip,
    /// A convolution that also does what came after it (see [`Folded`]).
    Fold(Folded),
}

/// The nodes after a convolution that it does itself as it stores each output value, so their
/// tensors are never written or read back: an ADD of a residual computed earlier (with the
/// ADD's activation) and then a RELU or a PRELU with constant per-channel slopes. The pattern
/// of MobileNet-style blocks, most of the networks' elementwise passes. Only a chain whose
/// intermediate tensors have no other reader (and are no graph output) is folded.
#[derive(Debug, Clone)]
struct Folded {
    /// The convolution node. The chain runs where the ADD was when the residual is computed
    /// after the convolution (a channel PAD of the shortcut, in the detector), else where the
    /// convolution was.
    conv: usize,
    /// The convolution's own activation (a RELU right after it lands here).
    act: Activation,
    /// The residual tensor and the activation after the addition.
    residual: Option<(usize, Activation)>,
    /// PRELU slopes, padded to the kernel's row length.
    prelu: Option<Vec<f32>>,
    /// The tensor the chain's last node writes.
    output: usize,
}

/// Finds the chains [`Folded`] describes.
fn fold_plan(model: &Model, prepared: &[Prepared]) -> Vec<Step> {
    let tensors = model.tensors.len();
    let mut readers = vec![0usize; tensors];
    let mut reader = vec![usize::MAX; tensors];
    let mut producer = vec![None; tensors];
    for (i, node) in model.nodes.iter().enumerate() {
        for &t in node.inputs.iter().flatten() {
            readers[t] += 1;
            reader[t] = i;
        }
        for &t in &node.outputs {
            producer[t] = Some(i);
        }
    }
    for &t in &model.outputs {
        readers[t] += 1;
    }
    // The sole reader of `t`, if it has exactly one and `t` is no graph output.
    let sole = |t: usize| (readers[t] == 1 && reader[t] != usize::MAX).then(|| reader[t]);
    let out = |i: usize| model.nodes[i].outputs.first().copied();
    let mut steps = vec![Step::Run; model.nodes.len()];
    for (i, node) in model.nodes.iter().enumerate() {
        let (Op::Conv2d(_, act), Prepared::Conv(f)) = (&node.op, &prepared[i]) else {
            continue;
        };
        let Some(mut t) = out(i) else { continue };
        let mut fold = Folded {
            conv: i,
            act: *act,
            residual: None,
            prelu: None,
            output: t,
        };
        let mut absorbed = Vec::new();
        // Where the chain runs.
        let mut at = i;
        if fold.act == Activation::None
            && let Some(j) = sole(t)
            && let Op::Add(add_act) = model.nodes[j].op
            && add_act != Activation::Tanh
            && let [Some(a), Some(b)] = model.nodes[j].inputs[..]
        {
            let other = if a == t { b } else { a };
            if other != t && model.tensors[other].shape == model.tensors[t].shape {
                fold.residual = Some((other, add_act));
                absorbed.push(j);
                if producer[other].is_some_and(|p| p > i) {
                    at = j;
                }
                if let Some(o) = out(j) {
                    t = o;
                }
            }
        }
        let last_act = fold.residual.map_or(fold.act, |r| r.1);
        if last_act == Activation::None
            && let Some(k) = sole(t)
            && let Some(o) = out(k)
        {
            match model.nodes[k].op {
                Op::Relu => {
                    match &mut fold.residual {
                        Some(r) => r.1 = Activation::Relu,
                        None => fold.act = Activation::Relu,
                    }
                    absorbed.push(k);
                    t = o;
                }
                Op::Prelu => {
                    let slopes = model.nodes[k]
                        .inputs
                        .get(1)
                        .copied()
                        .flatten()
                        .and_then(|a| match &model.tensors[a].constant {
                            Some(Data::F32(v)) if v.len() == f.cout => Some(v.clone()),
                            _ => None,
                        });
                    if let Some(mut slopes) = slopes {
                        slopes.resize(f.matrix.padded, 0.0);
                        fold.prelu = Some(slopes);
                        absorbed.push(k);
                        t = o;
                    }
                }
                _ => {}
            }
        }
        if !absorbed.is_empty() {
            fold.output = t;
            steps[i] = Step::Skip;
            for j in absorbed {
                steps[j] = Step::Skip;
            }
            steps[at] = Step::Fold(fold);
        }
    }
    steps
}

/// A model ready to run many times.
#[derive(Debug, Clone)]
pub struct Interpreter {
    model: Model,
    prepared: Vec<Prepared>,
    steps: Vec<Step>,
    /// For each node, the computed tensors it is the last to read: dropped after it runs, so
    /// a run's memory is reused by the next operators instead of each output being fresh
    /// pages from the kernel (a quarter of the time went to page faults before).
    frees: Vec<Vec<usize>>,
    /// The constant tensors, made once; a run borrows them.
    constants: Vec<Option<Tensor>>,
    /// For each tensor, whether a convolution, a max pool or a pad writes it (its elements
    /// then go to [`Pool`]).
    pooled: Vec<bool>,
    /// Those operators' output buffers, kept from one run to the next.
    recycled: Recycled,
}

impl Interpreter {
    /// Prepares `model`: repacks the convolution filters and folds into a convolution the
    /// nodes after it (an ADD of a residual, then a RELU or a PRELU with constant slopes) when
    /// nothing else reads the tensors between.
    pub fn new(model: Model) -> Result<Self, TfliteError> {
        Self::prepare(model, true)
    }

    /// As [`Interpreter::new`] but runs every node on its own, nothing folded: the reference
    /// that the folding is tested against.
    pub fn unfolded(model: Model) -> Result<Self, TfliteError> {
        Self::prepare(model, false)
    }

    /// How many nodes are folded into the convolutions before them.
    pub fn folded_nodes(&self) -> usize {
        self.steps
            .iter()
            .filter(|s| matches!(s, Step::Skip))
            .count()
    }

    fn prepare(model: Model, fold: bool) -> Result<Self, TfliteError> {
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
                    Prepared::Depthwise(PackedDepthwise::new(
                        cout,
                        (cout / cin).max(1),
                        [kh, kw],
                        w.to_vec(),
                        bias(2).map_or_else(|| vec![0.0; cout], <[f32]>::to_vec),
                    )?)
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
        let steps = if fold {
            fold_plan(&model, &prepared)
        } else {
            vec![Step::Run; model.nodes.len()]
        };
        // A folded chain reads its convolution's inputs where it runs.
        let mut last_reader = vec![None; model.tensors.len()];
        for (i, (node, step)) in model.nodes.iter().zip(&steps).enumerate() {
            let mut reads: Vec<usize> = node.inputs.iter().flatten().copied().collect();
            if let Step::Fold(fold) = step {
                reads.extend(model.nodes[fold.conv].inputs.iter().flatten());
            }
            for t in reads {
                last_reader[t] = Some(last_reader[t].map_or(i, |l: usize| l.max(i)));
            }
        }
        let mut frees = vec![Vec::new(); model.nodes.len()];
        for (t, last) in last_reader.iter().enumerate() {
            let computed = model.tensors[t].constant.is_none() && !model.inputs.contains(&t);
            if let Some(i) = *last
                && computed
                && !model.outputs.contains(&t)
            {
                frees[i].push(t);
            }
        }
        let mut pooled = vec![false; model.tensors.len()];
        for (node, step) in model.nodes.iter().zip(&steps) {
            match step {
                Step::Fold(fold) => pooled[fold.output] = true,
                Step::Run
                    if matches!(
                        node.op,
                        Op::Conv2d(..) | Op::DepthwiseConv2d(..) | Op::MaxPool2d(..) | Op::Pad
                    ) =>
                {
                    node.outputs.iter().for_each(|&t| pooled[t] = true)
                }
                _ => {}
            }
        }
        Ok(Self {
            model,
            prepared,
            steps,
            frees,
            constants,
            pooled,
            recycled: Recycled::default(),
        })
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Elements of tensor `t` by the model's shape (0 when a dimension is unknown).
    fn elements(&self, t: usize) -> usize {
        self.model.tensors[t].shape.iter().product()
    }

    /// Elements of `node`'s first output.
    fn output_elements(&self, node: &super::model::Node) -> usize {
        node.outputs.first().map_or(0, |&t| self.elements(t))
    }

    /// A convolution with the nodes folded into it: reads its input and the residual from
    /// `values` and writes the chain's last output there.
    fn run_folded(
        &self,
        fold: &Folded,
        values: &mut [Option<Cow<'_, Tensor>>],
        pool: &mut Pool,
    ) -> Result<(), TfliteError> {
        let m = &self.model;
        let node = &m.nodes[fold.conv];
        let (Op::Conv2d(win, _), Prepared::Conv(f)) = (&node.op, &self.prepared[fold.conv]) else {
            return Err(TfliteError::Unsupported(format!(
                "{:?} folded as a convolution",
                node.op
            )));
        };
        let get = |t: Option<usize>| -> Result<&Tensor, TfliteError> {
            let t =
                t.ok_or_else(|| TfliteError::Shape(format!("{:?} is missing input 0", node.op)))?;
            values[t].as_deref().ok_or_else(|| {
                TfliteError::Shape(format!(
                    "tensor {} is used before it is computed",
                    m.tensors[t].name
                ))
            })
        };
        let x = get(node.inputs.first().copied().flatten())?;
        let residual = match fold.residual {
            Some((r, act)) => Some((get(Some(r))?, act)),
            None => None,
        };
        let epilogue = Epilogue {
            act: fold.act,
            residual: residual
                .map(|(t, act)| t.as_f32().map(|v| (v, act)))
                .transpose()?,
            prelu: fold.prelu.as_deref(),
        };
        let buffer = pool.take(self.elements(fold.output));
        let (data, shape) = ops::conv2d(x.as_f32()?, &x.shape, f, *win, epilogue, buffer)?;
        if let Some((t, _)) = residual
            && t.shape != shape
        {
            return Err(TfliteError::Shape(format!(
                "residual {:?} added to a convolution output {shape:?}",
                t.shape
            )));
        }
        values[fold.output] = Some(Cow::Owned(Tensor::f32(shape, data)));
        Ok(())
    }

    /// Runs the model on `inputs` (one per graph input, in order) and returns the graph outputs.
    ///
    /// The whole run happens on one of rayon's threads: each operator's parallel loop then
    /// shares out its rows directly, instead of first being handed over from the caller's
    /// thread, which cost more than the small layers themselves (two threads were slower than
    /// one).
    pub fn run(&self, inputs: &[Tensor]) -> Result<Vec<Tensor>, TfliteError> {
        rayon::scope(|_| self.run_timed(inputs, &mut |_, _| {}))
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
        let mut pool = self.recycled.take();
        for (index, ((node, prep), step)) in m
            .nodes
            .iter()
            .zip(&self.prepared)
            .zip(&self.steps)
            .enumerate()
        {
            if index > 0 {
                for &t in &self.frees[index - 1] {
                    let value = values[t].take();
                    if self.pooled[t] {
                        pool.give(value);
                    }
                }
            }
            if let Step::Skip = step {
                continue;
            }
            let started = std::time::Instant::now();
            if let Step::Fold(fold) = step {
                self.run_folded(fold, &mut values, &mut pool)?;
                on_node(&m.nodes[fold.conv].op, started.elapsed());
                continue;
            }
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
                    let buffer = pool.take(self.output_elements(node));
                    ops::conv2d(x.as_f32()?, &x.shape, f, *w, Epilogue::act(*a), buffer)?
                }
                (Op::DepthwiseConv2d(w, a), Prepared::Depthwise(f)) => {
                    let buffer = pool.take(self.output_elements(node));
                    ops::depthwise(x.as_f32()?, &x.shape, f, *w, *a, buffer)?
                }
                (Op::MaxPool2d(w, k, a), _) => {
                    let buffer = pool.take(self.output_elements(node));
                    ops::max_pool(x.as_f32()?, &x.shape, *w, *k, *a, buffer)?
                }
                (Op::Add(a), _) => arithmetic(x, get(1)?, *a, |p, q| p + q)?,
                (Op::Sub(a), _) => arithmetic(x, get(1)?, *a, |p, q| p - q)?,
                (Op::Mul(a), _) => arithmetic(x, get(1)?, *a, |p, q| p * q)?,
                (Op::Div(a), _) => arithmetic(x, get(1)?, *a, |p, q| p / q)?,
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
                (Op::Pad, _) => {
                    let buffer = pool.take(self.output_elements(node));
                    ops::pad(x.as_f32()?, &x.shape, get(1)?.as_i32()?, buffer)?
                }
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
        let outputs = m
            .outputs
            .iter()
            .map(|&i| {
                values[i].take().map(Cow::into_owned).ok_or_else(|| {
                    TfliteError::Shape(format!("output {} was never computed", m.tensors[i].name))
                })
            })
            .collect();
        for (value, &pooled) in values.into_iter().zip(&self.pooled) {
            if pooled {
                pool.give(value);
            }
        }
        self.recycled.put_back(pool);
        outputs
    }
}

/// An elementwise ADD, SUB, MUL or DIV of `x` and `y` (broadcast), then `act`. Without an
/// activation the loop vectorises; a match on the activation per element stops it.
fn arithmetic(
    x: &Tensor,
    y: &Tensor,
    act: Activation,
    f: impl Fn(f32, f32) -> f32 + Sync + Copy,
) -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
    let (a, b) = (x.as_f32()?, y.as_f32()?);
    match act {
        Activation::None => ops::binary(a, &x.shape, b, &y.shape, f),
        act => ops::binary(a, &x.shape, b, &y.shape, move |p, q| act.apply(f(p, q))),
    }
}

/// The elements of the outputs of convolutions, max pools and pads that a run has dropped,
/// handed to those that come after (in this run or the next) as their outputs: they write
/// every element, so a recycled buffer needs no zeroing and is memory the process already has
/// (a fresh zeroed vector per output took a tenth of the landmark network's time).
#[derive(Default)]
struct Pool {
    free: Vec<Vec<f32>>,
}

impl Pool {
    /// Keeps a dropped tensor's elements, if the run owned them.
    fn give(&mut self, value: Option<Cow<'_, Tensor>>) {
        if let Some(Cow::Owned(Tensor {
            data: Data::F32(v), ..
        })) = value
        {
            self.free.push(v);
        }
    }

    /// The smallest kept buffer that holds `len` elements without growing, else an empty one.
    fn take(&mut self, len: usize) -> Vec<f32> {
        let best = (self.free.iter().enumerate())
            .filter(|(_, v)| v.capacity() >= len)
            .min_by_key(|(_, v)| v.capacity())
            .map(|(i, _)| i);
        best.map_or_else(Vec::new, |i| self.free.swap_remove(i))
    }
}

/// The [`Pool`] an interpreter keeps between runs. Runs at the same time each take what is
/// there when they start (the others start empty); a clone starts empty.
#[derive(Default)]
struct Recycled(std::sync::Mutex<Pool>);

impl Recycled {
    fn take(&self) -> Pool {
        self.0
            .lock()
            .map(|mut p| std::mem::take(&mut *p))
            .unwrap_or_default()
    }

    fn put_back(&self, pool: Pool) {
        if let Ok(mut p) = self.0.lock() {
            p.free.extend(pool.free);
        }
    }
}

impl Clone for Recycled {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl std::fmt::Debug for Recycled {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Recycled")
    }
}
