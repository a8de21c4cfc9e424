//! The operators, NHWC `f32`. Convolutions keep their filters repacked as `[kh][kw][cin][cout]`
//! (depthwise: `[kh][kw][c]`) so the innermost loop runs over contiguous output channels, which
//! the compiler vectorises; output rows are shared out over rayon's threads.

use rayon::prelude::*;

use super::TfliteError;
use super::depthwise::{self as depthwise_kernel, PaddedFilter};
use super::gemm::{self, Epilogue, PackedMatrix};
use super::model::{Activation, Padding, SliceMasks, Window};

/// Output size and leading padding of one spatial axis (TFLite's `ComputePaddingHeightWidth`).
pub fn out_and_pad(
    input: usize,
    filter: usize,
    stride: usize,
    dilation: usize,
    p: Padding,
) -> (usize, usize) {
    let eff = (filter - 1) * dilation + 1;
    match p {
        Padding::Same => {
            let out = input.div_ceil(stride);
            let total = ((out - 1) * stride + eff).saturating_sub(input);
            (out, total / 2)
        }
        Padding::Valid => ((input.saturating_sub(eff)) / stride + 1, 0),
    }
}

/// A convolution filter repacked for the kernel.
#[derive(Debug, Clone)]
pub struct PackedConv {
    /// Output channels.
    pub cout: usize,
    /// Input channels.
    pub cin: usize,
    /// Kernel height and width.
    pub k: [usize; 2],
    /// The weights as a matrix `[kh * kw * cin][cout]` (rows in `[kh][kw][cin]` order) with
    /// the bias (zeros without one), padded for the matrix-product kernel.
    pub matrix: PackedMatrix,
}

impl PackedConv {
    /// From a TFLite `[cout, kh, kw, cin]` filter.
    pub fn new(filter: &[f32], shape: &[usize], bias: Option<&[f32]>) -> Result<Self, TfliteError> {
        let [cout, kh, kw, cin] = shape else {
            return Err(TfliteError::Shape(format!("conv filter shape {shape:?}")));
        };
        let (cout, kh, kw, cin) = (*cout, *kh, *kw, *cin);
        let mut w = vec![0.0; filter.len()];
        for o in 0..cout {
            for y in 0..kh {
                for x in 0..kw {
                    for i in 0..cin {
                        w[((y * kw + x) * cin + i) * cout + o] =
                            filter[((o * kh + y) * kw + x) * cin + i];
                    }
                }
            }
        }
        let bias = bias.map_or_else(|| vec![0.0; cout], <[f32]>::to_vec);
        Ok(Self {
            cout,
            cin,
            k: [kh, kw],
            matrix: PackedMatrix::new(&w, kh * kw * cin, cout, &bias),
        })
    }
}

/// The sliding-window geometry of a convolution or pool over an `[n, h, w, c]` input.
struct Geometry {
    h: usize,
    w: usize,
    k: [usize; 2],
    stride: [usize; 2],
    dilation: [usize; 2],
    /// Leading padding (top, left).
    pad: [usize; 2],
    /// Output height and width.
    out: [usize; 2],
}

impl Geometry {
    fn new(h: usize, w: usize, k: [usize; 2], win: Window) -> Self {
        let (oh, pt) = out_and_pad(h, k[0], win.stride[0], win.dilation[0], win.padding);
        let (ow, pl) = out_and_pad(w, k[1], win.stride[1], win.dilation[1], win.padding);
        Self {
            h,
            w,
            k,
            stride: win.stride,
            dilation: win.dilation,
            pad: [pt, pl],
            out: [oh, ow],
        }
    }

    /// Calls `f(tap, pixel)` for each filter tap (`ky * kw + kx`) of output pixel `(oy, ox)` of
    /// image `b` that falls inside the input, with the input pixel's index (`(b * h + iy) * w +
    /// ix`); taps in the padding are skipped.
    #[inline(always)]
    fn for_each_tap(&self, b: usize, oy: usize, ox: usize, mut f: impl FnMut(usize, usize)) {
        for ky in 0..self.k[0] {
            let iy = (oy * self.stride[0] + ky * self.dilation[0]) as isize - self.pad[0] as isize;
            if iy < 0 || iy >= self.h as isize {
                continue;
            }
            for kx in 0..self.k[1] {
                let ix =
                    (ox * self.stride[1] + kx * self.dilation[1]) as isize - self.pad[1] as isize;
                if ix < 0 || ix >= self.w as isize {
                    continue;
                }
                f(
                    ky * self.k[1] + kx,
                    (b * self.h + iy as usize) * self.w + ix as usize,
                );
            }
        }
    }
}

/// CONV_2D on an `[n, h, w, cin]` input, with what follows it folded in (`epilogue`: its
/// residual, when there is one, is the whole output's).
pub fn conv2d(
    x: &[f32],
    shape: &[usize],
    f: &PackedConv,
    win: Window,
    epilogue: Epilogue<'_>,
) -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
    let [n, h, w, c] = *shape else {
        return Err(TfliteError::Shape(format!("conv input {shape:?}")));
    };
    if c != f.cin {
        return Err(TfliteError::Shape(format!(
            "conv input has {c} channels, filter {}",
            f.cin
        )));
    }
    let g = Geometry::new(h, w, f.k, win);
    let [oh, ow] = g.out;
    let co = f.cout;
    if let Some((r, _)) = epilogue.residual
        && r.len() != n * oh * ow * co
    {
        return Err(TfliteError::Shape(format!(
            "a residual of {} values for a convolution output of {:?}",
            r.len(),
            [n, oh, ow, co]
        )));
    }
    if f.k == [1, 1] && win.stride == [1, 1] {
        return Ok((pointwise(x, n * h * w, f, epilogue), vec![n, h, w, f.cout]));
    }
    let taps = f.k[0] * f.k[1] * c;
    let mut out = vec![0.0; n * oh * ow * co];
    // One output row at a time: its patches side by side (zeros where a tap falls in the
    // padding), then one matrix product with the filter.
    out.par_chunks_mut(ow * co)
        .enumerate()
        .for_each_init(Vec::new, |patches, (row, orow)| {
            let (b, oy) = (row / oh, row % oh);
            patches.clear();
            patches.resize(ow * taps, 0.0);
            for ox in 0..ow {
                let patch = &mut patches[ox * taps..][..taps];
                g.for_each_tap(b, oy, ox, |tap, px| {
                    patch[tap * c..][..c].copy_from_slice(&x[px * c..][..c]);
                });
            }
            gemm::matmul(
                patches,
                ow,
                &f.matrix,
                rows_of(epilogue, row * ow * co, orow.len()),
                orow,
            );
        });
    Ok((out, vec![n, oh, ow, co]))
}

/// A 1x1 convolution: one matrix product `[pixels, cin] x [cin, cout]`, in blocks of pixels
/// shared out over the threads.
fn pointwise(x: &[f32], pixels: usize, f: &PackedConv, epilogue: Epilogue<'_>) -> Vec<f32> {
    let (ci, co) = (f.cin, f.cout);
    let mut out = vec![0.0; pixels * co];
    let rows_per_task = 64;
    out.par_chunks_mut(rows_per_task * co)
        .zip(x.par_chunks(rows_per_task * ci))
        .enumerate()
        .for_each(|(task, (o, xs))| {
            let e = rows_of(epilogue, task * rows_per_task * co, o.len());
            gemm::matmul(xs, xs.len() / ci, &f.matrix, e, o)
        });
    out
}

/// The epilogue of the output values `start..start + len` (the residual's matching part).
fn rows_of(e: Epilogue<'_>, start: usize, len: usize) -> Epilogue<'_> {
    Epilogue {
        residual: e.residual.map(|(r, act)| (&r[start..][..len], act)),
        ..e
    }
}

/// A depthwise filter repacked for the kernel.
#[derive(Debug, Clone)]
pub struct PackedDepthwise {
    /// Output channels (input channels times the multiplier).
    pub cout: usize,
    /// Depth multiplier.
    pub mult: usize,
    /// Kernel height and width.
    pub k: [usize; 2],
    /// `[kh][kw][cout]` (TFLite's layout already).
    pub w: Vec<f32>,
    /// `[cout]`.
    pub bias: Vec<f32>,
    /// With a multiplier of 1, the filter padded for the SIMD kernel.
    pub padded: Option<PaddedFilter>,
}

impl PackedDepthwise {
    /// From TFLite's `[1, kh, kw, cout]` filter data and a bias of `cout`.
    pub fn new(cout: usize, mult: usize, k: [usize; 2], w: Vec<f32>, bias: Vec<f32>) -> Self {
        let padded = (mult == 1).then(|| PaddedFilter::new(&w, cout, &bias));
        Self {
            cout,
            mult,
            k,
            w,
            bias,
            padded,
        }
    }
}

/// DEPTHWISE_CONV_2D.
pub fn depthwise(
    x: &[f32],
    shape: &[usize],
    f: &PackedDepthwise,
    win: Window,
    act: Activation,
) -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
    let [n, h, w, c] = *shape else {
        return Err(TfliteError::Shape(format!("depthwise input {shape:?}")));
    };
    if c * f.mult != f.cout {
        return Err(TfliteError::Shape(format!(
            "depthwise input has {c} channels for {} outputs",
            f.cout
        )));
    }
    let g = Geometry::new(h, w, f.k, win);
    let [oh, ow] = g.out;
    let co = f.cout;
    let mut out = vec![0.0; n * oh * ow * co];
    out.par_chunks_mut(ow * co)
        .enumerate()
        .for_each(|(row, orow)| {
            let (b, oy) = (row / oh, row % oh);
            let mut taps = Vec::with_capacity(f.k[0] * f.k[1]);
            if let Some(pf) = &f.padded {
                // The whole row's taps, pixel after pixel, then one kernel call.
                let mut starts = Vec::with_capacity(ow + 1);
                starts.push(0);
                for ox in 0..ow {
                    g.for_each_tap(b, oy, ox, |tap, px| taps.push((tap, px)));
                    starts.push(taps.len());
                }
                depthwise_kernel::row(x, &taps, &starts, pf, act, orow);
                return;
            }
            for ox in 0..ow {
                let acc = &mut orow[ox * co..(ox + 1) * co];
                taps.clear();
                g.for_each_tap(b, oy, ox, |tap, px| taps.push((tap, px)));
                // A channel multiplier above 1 (none of the FaceLandmarker networks has one).
                acc.copy_from_slice(&f.bias);
                for &(tap, px) in &taps {
                    let src = &x[px * c..][..c];
                    let wk = &f.w[tap * co..][..co];
                    for (o, (a, &wv)) in acc.iter_mut().zip(wk).enumerate() {
                        *a += src[o / f.mult] * wv;
                    }
                }
                for a in acc.iter_mut() {
                    *a = act.apply(*a);
                }
            }
        });
    Ok((out, vec![n, oh, ow, co]))
}

/// MAX_POOL_2D (padding cells are ignored).
pub fn max_pool(
    x: &[f32],
    shape: &[usize],
    win: Window,
    k: [usize; 2],
    act: Activation,
) -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
    let [n, h, w, c] = *shape else {
        return Err(TfliteError::Shape(format!("pool input {shape:?}")));
    };
    let g = Geometry::new(
        h,
        w,
        k,
        Window {
            dilation: [1, 1],
            ..win
        },
    );
    let [oh, ow] = g.out;
    let mut out = vec![f32::NEG_INFINITY; n * oh * ow * c];
    for b in 0..n {
        for oy in 0..oh {
            for ox in 0..ow {
                let o = &mut out[((b * oh + oy) * ow + ox) * c..][..c];
                g.for_each_tap(b, oy, ox, |_, px| {
                    for (v, &s) in o.iter_mut().zip(&x[px * c..][..c]) {
                        *v = v.max(s);
                    }
                });
                for v in o.iter_mut() {
                    *v = act.apply(*v);
                }
            }
        }
    }
    Ok((out, vec![n, oh, ow, c]))
}

/// Steps a row-major multi-index to the next element (the last axis fastest); wraps to zeros
/// after the last element.
#[inline]
fn next_index(idx: &mut [usize], dims: &[usize]) {
    for d in (0..dims.len()).rev() {
        idx[d] += 1;
        if idx[d] < dims[d] {
            return;
        }
        idx[d] = 0;
    }
}

/// Numpy broadcasting of two shapes.
pub fn broadcast_shape(a: &[usize], b: &[usize]) -> Result<Vec<usize>, TfliteError> {
    let r = a.len().max(b.len());
    let at = |s: &[usize], i: usize| {
        if i + s.len() >= r {
            s[i + s.len() - r]
        } else {
            1
        }
    };
    (0..r)
        .map(|i| {
            let (x, y) = (at(a, i), at(b, i));
            if x == y || y == 1 {
                Ok(x)
            } else if x == 1 {
                Ok(y)
            } else {
                Err(TfliteError::Shape(format!(
                    "cannot broadcast {a:?} with {b:?}"
                )))
            }
        })
        .collect()
}

/// Strides of `s` broadcast to `out` (0 on broadcast axes).
fn broadcast_strides(s: &[usize], out: &[usize]) -> Vec<usize> {
    let r = out.len();
    let mut strides = vec![0; r];
    let mut acc = 1;
    for i in (0..r).rev() {
        let d = if i + s.len() >= r {
            s[i + s.len() - r]
        } else {
            1
        };
        strides[i] = if d == 1 { 0 } else { acc };
        acc *= d;
    }
    strides
}

/// An elementwise binary operation with broadcasting.
pub fn binary(
    a: &[f32],
    sa: &[usize],
    b: &[f32],
    sb: &[usize],
    f: impl Fn(f32, f32) -> f32 + Sync,
) -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
    let shape = broadcast_shape(sa, sb)?;
    let count: usize = shape.iter().product();
    if sa == sb {
        return Ok((a.iter().zip(b).map(|(&x, &y)| f(x, y)).collect(), shape));
    }
    if b.len() == 1 {
        return Ok((a.iter().map(|&x| f(x, b[0])).collect(), shape));
    }
    if a.len() == 1 {
        return Ok((b.iter().map(|&y| f(a[0], y)).collect(), shape));
    }
    let last = *shape.last().unwrap_or(&1);
    if a.len() == count && b.len() == last && sb.last() == Some(&last) {
        // A per-channel operand (bias, scale).
        let mut out = Vec::with_capacity(count);
        for chunk in a.chunks_exact(last) {
            out.extend(chunk.iter().zip(b).map(|(&x, &y)| f(x, y)));
        }
        return Ok((out, shape));
    }
    let (ta, tb) = (broadcast_strides(sa, &shape), broadcast_strides(sb, &shape));
    let mut idx = vec![0usize; shape.len()];
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let (mut ia, mut ib) = (0, 0);
        for d in 0..shape.len() {
            ia += idx[d] * ta[d];
            ib += idx[d] * tb[d];
        }
        out.push(f(a[ia], b[ib]));
        next_index(&mut idx, &shape);
    }
    Ok((out, shape))
}

/// PAD with zeros; `pads` is `[rank, 2]` (before, after).
pub fn pad(
    x: &[f32],
    shape: &[usize],
    pads: &[i32],
) -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
    let r = shape.len();
    if pads.len() != 2 * r || pads.iter().any(|&p| p < 0) {
        return Err(TfliteError::Shape(format!(
            "paddings {pads:?} for shape {shape:?}"
        )));
    }
    let out_shape: Vec<usize> = (0..r)
        .map(|i| shape[i] + pads[2 * i] as usize + pads[2 * i + 1] as usize)
        .collect();
    let mut out = vec![0.0; out_shape.iter().product()];
    let inner = shape[r - 1];
    let rows = x.len() / inner.max(1);
    let mut idx = vec![0usize; r.saturating_sub(1)];
    for row in 0..rows {
        let mut o = 0;
        for d in 0..r - 1 {
            o = o * out_shape[d] + idx[d] + pads[2 * d] as usize;
        }
        o = o * out_shape[r - 1] + pads[2 * (r - 1)] as usize;
        out[o..o + inner].copy_from_slice(&x[row * inner..(row + 1) * inner]);
        next_index(&mut idx, &shape[..r - 1]);
    }
    Ok((out, out_shape))
}

/// CONCATENATION along `axis`.
pub fn concat(
    parts: &[(&[f32], &[usize])],
    axis: i32,
) -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
    let first = parts
        .first()
        .ok_or_else(|| TfliteError::Shape("empty concatenation".into()))?
        .1;
    let r = first.len();
    let axis = if axis < 0 { axis + r as i32 } else { axis } as usize;
    if axis >= r {
        return Err(TfliteError::Shape(format!(
            "concatenation axis {axis} of rank {r}"
        )));
    }
    let outer: usize = first[..axis].iter().product();
    let mut shape = first.to_vec();
    shape[axis] = parts.iter().map(|p| p.1[axis]).sum();
    for p in parts {
        if p.1.len() != r || (0..r).any(|d| d != axis && p.1[d] != first[d]) {
            return Err(TfliteError::Shape(format!(
                "concatenating {:?} with {first:?}",
                p.1
            )));
        }
    }
    let mut out = Vec::with_capacity(shape.iter().product());
    for o in 0..outer {
        for (data, s) in parts {
            let block: usize = s[axis..].iter().product();
            out.extend_from_slice(&data[o * block..(o + 1) * block]);
        }
    }
    Ok((out, shape))
}

/// TRANSPOSE by `perm`.
pub fn transpose(
    x: &[f32],
    shape: &[usize],
    perm: &[i32],
) -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
    let r = shape.len();
    if perm.len() != r {
        return Err(TfliteError::Shape(format!(
            "permutation {perm:?} of shape {shape:?}"
        )));
    }
    let perm: Vec<usize> = perm.iter().map(|&p| p as usize).collect();
    let out_shape: Vec<usize> = perm.iter().map(|&p| shape[p]).collect();
    let mut in_strides = vec![1; r];
    for d in (0..r.saturating_sub(1)).rev() {
        in_strides[d] = in_strides[d + 1] * shape[d + 1];
    }
    let count = x.len();
    let mut out = Vec::with_capacity(count);
    let mut idx = vec![0usize; r];
    for _ in 0..count {
        let src: usize = (0..r).map(|d| idx[d] * in_strides[perm[d]]).sum();
        out.push(x[src]);
        next_index(&mut idx, &out_shape);
    }
    Ok((out, out_shape))
}

/// STRIDED_SLICE.
pub fn strided_slice(
    x: &[f32],
    shape: &[usize],
    begin: &[i32],
    end: &[i32],
    strides: &[i32],
    m: SliceMasks,
) -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
    let r = shape.len();
    if begin.len() > r || end.len() != begin.len() || strides.len() != begin.len() {
        return Err(TfliteError::Shape(
            "strided slice parameters do not fit the input".into(),
        ));
    }
    let mut starts = vec![0i64; r];
    let mut counts = vec![0usize; r];
    let mut steps = vec![1i64; r];
    let mut keep = vec![true; r];
    for d in 0..r {
        let dim = shape[d] as i64;
        if d >= begin.len() {
            counts[d] = shape[d];
            continue;
        }
        let s = strides[d] as i64;
        if s == 0 {
            return Err(TfliteError::Shape("strided slice with stride 0".into()));
        }
        let norm = |v: i64| if v < 0 { v + dim } else { v };
        let mut b = if m.begin >> d & 1 == 1 {
            if s > 0 { 0 } else { dim - 1 }
        } else {
            norm(begin[d] as i64)
        };
        let mut e = if m.end >> d & 1 == 1 {
            if s > 0 { dim } else { -1 }
        } else if m.offset {
            b + end[d] as i64
        } else {
            norm(end[d] as i64)
        };
        if m.shrink_axis >> d & 1 == 1 {
            b = norm(begin[d] as i64);
            e = b + 1;
            keep[d] = false;
        }
        let (b, e) = if s > 0 {
            (b.clamp(0, dim), e.clamp(0, dim))
        } else {
            (b.clamp(-1, dim - 1), e.clamp(-1, dim - 1))
        };
        let n = if s > 0 {
            (e - b + s - 1).max(0) / s
        } else {
            (b - e - s - 1).max(0) / -s
        };
        starts[d] = b;
        counts[d] = n as usize;
        steps[d] = s;
    }
    let mut in_strides = vec![1i64; r];
    for d in (0..r.saturating_sub(1)).rev() {
        in_strides[d] = in_strides[d + 1] * shape[d + 1] as i64;
    }
    let total: usize = counts.iter().product();
    let mut out = Vec::with_capacity(total);
    let mut idx = vec![0usize; r];
    for _ in 0..total {
        let src: i64 = (0..r)
            .map(|d| (starts[d] + idx[d] as i64 * steps[d]) * in_strides[d])
            .sum();
        out.push(x[src as usize]);
        next_index(&mut idx, &counts);
    }
    let out_shape = (0..r).filter(|&d| keep[d]).map(|d| counts[d]).collect();
    Ok((out, out_shape))
}

/// MEAN (or SUM with `mean` false) over `axes`.
pub fn reduce(
    x: &[f32],
    shape: &[usize],
    axes: &[i32],
    keep_dims: bool,
    mean: bool,
) -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
    let r = shape.len();
    let mut reduced = vec![false; r];
    for &a in axes {
        let a = if a < 0 { a + r as i32 } else { a };
        if a < 0 || a as usize >= r {
            return Err(TfliteError::Shape(format!(
                "reduction axis {a} of rank {r}"
            )));
        }
        reduced[a as usize] = true;
    }
    let kept_shape: Vec<usize> = (0..r)
        .map(|d| if reduced[d] { 1 } else { shape[d] })
        .collect();
    let count: usize = kept_shape.iter().product();
    let mut out = vec![0f64; count];
    let mut idx = vec![0usize; r];
    for &v in x {
        let mut o = 0;
        for d in 0..r {
            o = o * kept_shape[d] + if reduced[d] { 0 } else { idx[d] };
        }
        out[o] += f64::from(v);
        next_index(&mut idx, shape);
    }
    let n = (x.len() / count.max(1)).max(1) as f64;
    let out: Vec<f32> = out
        .iter()
        .map(|&s| if mean { (s / n) as f32 } else { s as f32 })
        .collect();
    let shape = if keep_dims {
        kept_shape
    } else {
        (0..r).filter(|&d| !reduced[d]).map(|d| shape[d]).collect()
    };
    Ok((out, shape))
}
