//! The operators, NHWC `f32`. Every convolution is a matrix product (`gemm`): a 1x1 over the
//! pixels, a larger kernel per output row, read straight from the input where all its taps fall
//! inside it and from copied patches (zeros in the padding) at the borders; a depthwise convolution
//! adds each tap's run of pixels to an output row (`depthwise`). Both kernels are SIMD over output
//! channels, chosen at run time. Output rows are shared out over rayon's threads in tasks of at
//! least about 100,000 multiply-adds.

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
        let want = checked_elements(&[cout, kh, kw, cin])?;
        check_filter("conv", filter.len(), want, shape, bias, cout)?;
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

/// A filter's data must fill its shape and a bias must have one value per output channel
/// (a model whose tensors were mixed up by corruption has neither).
fn check_filter(
    what: &str,
    len: usize,
    want: usize,
    shape: &[usize],
    bias: Option<&[f32]>,
    cout: usize,
) -> Result<(), TfliteError> {
    if len != want {
        return Err(TfliteError::Shape(format!(
            "{what} filter of shape {shape:?} with {len} values"
        )));
    }
    if let Some(b) = bias
        && b.len() != cout
    {
        return Err(TfliteError::Shape(format!(
            "{what} bias of {} values for {cout} output channels",
            b.len()
        )));
    }
    Ok(())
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

    /// Whether every tap of output pixel (`oy`, `ox`) falls inside the input (none in the
    /// padding).
    fn inside(&self, oy: usize, ox: usize) -> bool {
        let fits = |o: usize, axis: usize, size: usize| {
            let first = o * self.stride[axis];
            let last = first + (self.k[axis] - 1) * self.dilation[axis];
            first >= self.pad[axis] && last - self.pad[axis] < size
        };
        fits(oy, 0, self.h) && fits(ox, 1, self.w)
    }

    /// With a horizontal stride of 1: calls `f(tap, first output pixel, count, first input
    /// pixel)` for each tap of output row `oy` of image `b`, with the run of output pixels whose
    /// tap falls inside the input (those read consecutive input pixels).
    fn for_each_run(&self, b: usize, oy: usize, mut f: impl FnMut(usize, usize, usize, usize)) {
        debug_assert_eq!(self.stride[1], 1);
        let ow = self.out[1] as isize;
        for ky in 0..self.k[0] {
            let iy = (oy * self.stride[0] + ky * self.dilation[0]) as isize - self.pad[0] as isize;
            if iy < 0 || iy >= self.h as isize {
                continue;
            }
            for kx in 0..self.k[1] {
                let off = (kx * self.dilation[1]) as isize - self.pad[1] as isize;
                let first = (-off).max(0);
                let end = ow.min(self.w as isize - off);
                if end > first {
                    let input = (b * self.h + iy as usize) * self.w + (first + off) as usize;
                    f(
                        ky * self.k[1] + kx,
                        first as usize,
                        (end - first) as usize,
                        input,
                    );
                }
            }
        }
    }

    /// With a horizontal dilation of 1: calls `f(first tap, first input pixel, count)` for each
    /// kernel row of output pixel `(oy, ox)` of image `b`, with its taps that fall inside the
    /// input (consecutive taps reading consecutive pixels).
    fn for_each_kernel_row(
        &self,
        b: usize,
        oy: usize,
        ox: usize,
        mut f: impl FnMut(usize, usize, usize),
    ) {
        debug_assert_eq!(self.dilation[1], 1);
        let top = (oy * self.stride[0]) as isize - self.pad[0] as isize;
        let left = (ox * self.stride[1]) as isize - self.pad[1] as isize;
        let columns = taps_inside(left, 1, self.k[1], self.w);
        if columns.is_empty() {
            return;
        }
        for ky in taps_inside(top, self.dilation[0], self.k[0], self.h) {
            let iy = top + (ky * self.dilation[0]) as isize;
            let px = (b * self.h + iy as usize) * self.w + (left + columns.start as isize) as usize;
            f(ky * self.k[1] + columns.start, px, columns.len());
        }
    }

    /// Calls `f(tap, pixel)` for each filter tap (`ky * kw + kx`) of output pixel `(oy, ox)` of
    /// image `b` that falls inside the input, with the input pixel's index (`(b * h + iy) * w +
    /// ix`); taps in the padding are not visited, so a window far larger than the input (a pool
    /// of 2^31 taps, from a corrupt model) costs what the input's pixels do.
    #[inline(always)]
    fn for_each_tap(&self, b: usize, oy: usize, ox: usize, mut f: impl FnMut(usize, usize)) {
        let top = (oy * self.stride[0]) as isize - self.pad[0] as isize;
        let left = (ox * self.stride[1]) as isize - self.pad[1] as isize;
        for ky in taps_inside(top, self.dilation[0], self.k[0], self.h) {
            let iy = top + (ky * self.dilation[0]) as isize;
            for kx in taps_inside(left, self.dilation[1], self.k[1], self.w) {
                let ix = left + (kx * self.dilation[1]) as isize;
                f(
                    ky * self.k[1] + kx,
                    (b * self.h + iy as usize) * self.w + ix as usize,
                );
            }
        }
    }
}

/// The taps `t` in `0..k` whose pixel `first + t * step` lies in `0..len` (`step` at least 1).
fn taps_inside(first: isize, step: usize, k: usize, len: usize) -> std::ops::Range<usize> {
    let (step, k) = (step.max(1) as isize, k as isize);
    // The first tap at or past pixel 0, and the first at or past pixel `len`.
    let at_or_past = |pixel: isize| ((pixel - first).max(0) + step - 1) / step;
    let from = at_or_past(0).min(k);
    let to = at_or_past(len as isize).min(k);
    from as usize..to.max(from) as usize
}

/// CONV_2D on an `[n, h, w, cin]` input, with what follows it folded in (`epilogue`: its
/// residual, when there is one, is the whole output's).
///
/// `buffer` becomes the output: a tensor's elements that are no longer needed (or an empty
/// vector). Every element is written, so its old values do not matter and are not zeroed.
pub fn conv2d(
    x: &[f32],
    shape: &[usize],
    f: &PackedConv,
    win: Window,
    epilogue: Epilogue<'_>,
    buffer: Vec<f32>,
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
        let out = output_buffer(buffer, &[n, h, w, f.cout])?;
        return Ok((pointwise(x, f, epilogue, out), vec![n, h, w, f.cout]));
    }
    let taps = f.k[0] * f.k[1] * c;
    let mut out = output_buffer(buffer, &[n, oh, ow, co])?;
    // Where the taps of an output pixel sit in the input, from the pixel's first tap, as
    // runs of consecutive floats (a kernel row without dilation is one run): the filter
    // matrix's rows, in [kh][kw][cin] order.
    let mut segments: Vec<(usize, usize)> = Vec::new();
    for ky in 0..f.k[0] {
        for kx in 0..f.k[1] {
            let at = (ky * g.dilation[0] * w + kx * g.dilation[1]) * c;
            match segments.last_mut() {
                Some((offset, len)) if *offset + *len == at => *len += c,
                _ => segments.push((at, c)),
            }
        }
    }
    // One output row at a time. The pixels whose taps all fall inside the input are one
    // product read straight from the input at those offsets; the few at the borders, with
    // taps in the padding, have their patches copied side by side (zeros in the padding)
    // for a product of their own. Copying every patch cost more than the product at 3 input
    // channels.
    out.par_chunks_mut(ow * co)
        .with_min_len(rows_per_task(ow * taps * co))
        .enumerate()
        .for_each_init(
            || (Vec::new(), Vec::new()),
            |(patches, starts), (row, orow)| {
                let (b, oy) = (row / oh, row % oh);
                let lo = (0..ow).find(|&ox| g.inside(oy, ox)).unwrap_or(ow);
                let hi = (lo..ow).find(|&ox| !g.inside(oy, ox)).unwrap_or(ow);
                if lo < hi {
                    starts.clear();
                    let iy = oy * g.stride[0] - g.pad[0];
                    starts.extend(
                        (lo..hi).map(|ox| ((b * h + iy) * w + ox * g.stride[1] - g.pad[1]) * c),
                    );
                    gemm::matmul_gathered(
                        x,
                        starts,
                        &segments,
                        &f.matrix,
                        rows_of(epilogue, (row * ow + lo) * co, (hi - lo) * co),
                        &mut orow[lo * co..hi * co],
                    );
                }
                for span in [0..lo, hi.max(lo)..ow] {
                    if span.is_empty() {
                        continue;
                    }
                    let count = span.len();
                    patches.clear();
                    patches.resize(count * taps, 0.0);
                    for (k, ox) in span.clone().enumerate() {
                        let patch = &mut patches[k * taps..][..taps];
                        if g.dilation[1] == 1 {
                            // The taps of one kernel row read neighbouring input pixels.
                            g.for_each_kernel_row(b, oy, ox, |first_tap, px, run| {
                                copy_short(
                                    &mut patch[first_tap * c..][..run * c],
                                    &x[px * c..][..run * c],
                                );
                            });
                        } else {
                            g.for_each_tap(b, oy, ox, |tap, px| {
                                copy_short(&mut patch[tap * c..][..c], &x[px * c..][..c]);
                            });
                        }
                    }
                    gemm::matmul(
                        patches,
                        count,
                        &f.matrix,
                        rows_of(epilogue, (row * ow + span.start) * co, count * co),
                        &mut orow[span.start * co..span.end * co],
                    );
                }
            },
        );
    Ok((out, vec![n, oh, ow, co]))
}

/// Copies a short run (a few pixels of a few channels): in blocks of four written out, since
/// the library copy a `copy_from_slice` becomes costs more than the copy at this length.
#[inline(always)]
fn copy_short(dst: &mut [f32], src: &[f32]) {
    let mut d = dst.chunks_exact_mut(4);
    let mut s = src.chunks_exact(4);
    for (d, s) in (&mut d).zip(&mut s) {
        let s: [f32; 4] = [s[0], s[1], s[2], s[3]];
        d.copy_from_slice(&s);
    }
    for (d, &s) in d.into_remainder().iter_mut().zip(s.remainder()) {
        *d = s;
    }
}

/// The most elements an operator's output may have: 2^26 (256 MiB of `f32`), 91 times the
/// largest tensor that MediaPipe's three networks declare (a 1434 x 2 x 2 x 128 filter of the
/// landmark network). A corrupt shape or padding asks for more (a flipped byte of the detector
/// made a 16.7-million-pixel-wide output), and the allocation would abort the process.
pub const MAX_TENSOR_ELEMENTS: usize = 1 << 26;

/// The number of elements of a tensor of shape `dims`, if it is within
/// [`MAX_TENSOR_ELEMENTS`].
pub fn checked_elements(dims: &[usize]) -> Result<usize, TfliteError> {
    dims.iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .filter(|&n| n <= MAX_TENSOR_ELEMENTS)
        .ok_or_else(|| {
            TfliteError::Shape(format!(
                "an output of shape {dims:?} is above the interpreter's limit of \
                 {MAX_TENSOR_ELEMENTS} elements"
            ))
        })
}

/// `buffer` made the size of `dims` for an operator that writes every element: its old values
/// stay (only a part that grows is zeroed), so a recycled tensor costs no pass over memory.
fn output_buffer(mut buffer: Vec<f32>, dims: &[usize]) -> Result<Vec<f32>, TfliteError> {
    let len = checked_elements(dims)?;
    if buffer.len() >= len {
        buffer.truncate(len);
    } else {
        buffer.resize(len, 0.0);
    }
    Ok(buffer)
}

/// How many rows (of `work` multiply-adds each) one task of a parallel loop takes: enough
/// for about 100,000 multiply-adds, so that a small layer is not shared out in pieces that
/// cost more to hand over than to compute (two threads were slower than one on the
/// detector).
fn rows_per_task(work: usize) -> usize {
    (100_000 / work.max(1)).max(1)
}

/// A 1x1 convolution: one matrix product `[pixels, cin] x [cin, cout]`, in blocks of pixels
/// shared out over the threads.
fn pointwise(x: &[f32], f: &PackedConv, epilogue: Epilogue<'_>, mut out: Vec<f32>) -> Vec<f32> {
    let (ci, co) = (f.cin, f.cout);
    let rows_per_task = rows_per_task(ci * co).max(64);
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
    pub fn new(
        cout: usize,
        mult: usize,
        k: [usize; 2],
        w: Vec<f32>,
        bias: Vec<f32>,
    ) -> Result<Self, TfliteError> {
        let shape = [1, k[0], k[1], cout];
        let want = checked_elements(&shape)?;
        check_filter("depthwise", w.len(), want, &shape, Some(&bias), cout)?;
        let padded = (mult == 1).then(|| PaddedFilter::new(&w, cout, &bias));
        Ok(Self {
            cout,
            mult,
            k,
            w,
            bias,
            padded,
        })
    }
}

/// DEPTHWISE_CONV_2D.
///
/// `buffer` becomes the output, as in [`conv2d`].
pub fn depthwise(
    x: &[f32],
    shape: &[usize],
    f: &PackedDepthwise,
    win: Window,
    act: Activation,
    buffer: Vec<f32>,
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
    let mut out = output_buffer(buffer, &[n, oh, ow, co])?;
    out.par_chunks_mut(ow * co)
        .with_min_len(rows_per_task(ow * co * f.k[0] * f.k[1]))
        .enumerate()
        .for_each(|(row, orow)| {
            let (b, oy) = (row / oh, row % oh);
            let mut taps = Vec::with_capacity(f.k[0] * f.k[1]);
            if let Some(pf) = &f.padded
                && g.stride[1] == 1
            {
                let mut runs = Vec::with_capacity(f.k[0] * f.k[1]);
                g.for_each_run(b, oy, |tap, o0, count, i0| runs.push((tap, o0, count, i0)));
                depthwise_kernel::row_by_taps(x, &runs, pf, act, orow);
                return;
            }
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
///
/// `buffer` becomes the output, as in [`conv2d`].
pub fn max_pool(
    x: &[f32],
    shape: &[usize],
    win: Window,
    k: [usize; 2],
    act: Activation,
    buffer: Vec<f32>,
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
    let mut out = output_buffer(buffer, &[n, oh, ow, c])?;
    out.fill(f32::NEG_INFINITY);
    // Output rows in parallel. `if s > v` (not `f32::max`, whose NaN rule costs a blend per
    // element) is one vector maximum; a NaN input is passed over, as TFLite's comparison does.
    out.par_chunks_mut(ow * c)
        .with_min_len(rows_per_task(
            (ow * c).saturating_mul(k[0].saturating_mul(k[1])),
        ))
        .enumerate()
        .for_each(|(row, orow)| {
            let (b, oy) = (row / oh, row % oh);
            for (ox, o) in orow.chunks_exact_mut(c).enumerate() {
                g.for_each_tap(b, oy, ox, |_, px| {
                    for (v, &s) in o.iter_mut().zip(&x[px * c..][..c]) {
                        *v = if s > *v { s } else { *v };
                    }
                });
            }
            if act != Activation::None {
                orow.iter_mut().for_each(|v| *v = act.apply(*v));
            }
        });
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
    let count = checked_elements(&shape)?;
    if sa == sb {
        return Ok((a.iter().zip(b).map(|(&x, &y)| f(x, y)).collect(), shape));
    }
    if b.len() == 1 {
        return Ok((a.iter().map(|&x| f(x, b[0])).collect(), shape));
    }
    if a.len() == 1 {
        return Ok((b.iter().map(|&y| f(a[0], y)).collect(), shape));
    }
    // The broadcasts the networks use, without the general index walk: an operand that
    // repeats along the leading axes (a bias, a scale: its shape is the output's trailing
    // axes) or that is constant along the trailing axes (a mean over the last axis: its shape
    // is the output's leading axes, then ones).
    let trailing = |s: &[usize]| {
        let s = &s[s.iter().take_while(|&&d| d == 1).count()..];
        shape.ends_with(s)
    };
    let leading = |s: &[usize]| {
        // Aligned to the output's rank by leading ones, as broadcasting does.
        let Some(pad) = shape.len().checked_sub(s.len()) else {
            return false;
        };
        let s: Vec<usize> = std::iter::repeat_n(1, pad)
            .chain(s.iter().copied())
            .collect();
        let kept = s.len() - s.iter().rev().take_while(|&&d| d == 1).count();
        s[..kept] == shape[..kept]
    };
    // An outer product: one operand constant along the trailing axes, the other spanning
    // just those axes (a per-row scale times a per-column one).
    if !a.is_empty() && !b.is_empty() && a.len() * b.len() == count {
        if leading(sa) && trailing(sb) {
            let mut out = Vec::with_capacity(count);
            for &x in a {
                out.extend(b.iter().map(|&y| f(x, y)));
            }
            return Ok((out, shape));
        }
        if trailing(sa) && leading(sb) {
            let mut out = Vec::with_capacity(count);
            for &y in b {
                out.extend(a.iter().map(|&x| f(x, y)));
            }
            return Ok((out, shape));
        }
    }
    if a.len() == count && !b.is_empty() {
        if trailing(sb) {
            let mut out = Vec::with_capacity(count);
            for chunk in a.chunks_exact(b.len()) {
                out.extend(chunk.iter().zip(b).map(|(&x, &y)| f(x, y)));
            }
            return Ok((out, shape));
        }
        if leading(sb) {
            let run = count / b.len();
            let mut out = Vec::with_capacity(count);
            for (chunk, &y) in a.chunks_exact(run).zip(b) {
                out.extend(chunk.iter().map(|&x| f(x, y)));
            }
            return Ok((out, shape));
        }
    }
    if b.len() == count && !a.is_empty() {
        if trailing(sa) {
            let mut out = Vec::with_capacity(count);
            for chunk in b.chunks_exact(a.len()) {
                out.extend(chunk.iter().zip(a).map(|(&y, &x)| f(x, y)));
            }
            return Ok((out, shape));
        }
        if leading(sa) {
            let run = count / a.len();
            let mut out = Vec::with_capacity(count);
            for (chunk, &x) in b.chunks_exact(run).zip(a) {
                out.extend(chunk.iter().map(|&y| f(x, y)));
            }
            return Ok((out, shape));
        }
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
///
/// `buffer` becomes the output, as in [`conv2d`].
pub fn pad(
    x: &[f32],
    shape: &[usize],
    pads: &[i32],
    buffer: Vec<f32>,
) -> Result<(Vec<f32>, Vec<usize>), TfliteError> {
    let r = shape.len();
    if r == 0 || pads.len() != 2 * r || pads.iter().any(|&p| p < 0) {
        return Err(TfliteError::Shape(format!(
            "paddings {pads:?} for shape {shape:?}"
        )));
    }
    let out_shape: Vec<usize> = (0..r)
        .map(|i| shape[i] + pads[2 * i] as usize + pads[2 * i + 1] as usize)
        .collect();
    let mut out = output_buffer(buffer, &out_shape)?;
    let inner = shape[r - 1];
    if r > 0 && pads[..2 * (r - 1)].iter().all(|&p| p == 0) {
        // Only the channels padded (the widened shortcuts): pixel after pixel, each element
        // written once.
        let (before, width) = (pads[2 * (r - 1)] as usize, out_shape[r - 1]);
        for (dst, src) in out
            .chunks_exact_mut(width)
            .zip(x.chunks_exact(inner.max(1)))
        {
            dst[..before].fill(0.0);
            copy_short(&mut dst[before..before + inner], src);
            dst[before + inner..].fill(0.0);
        }
        return Ok((out, out_shape));
    }
    out.fill(0.0);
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
    let mut seen = vec![false; r];
    let is_permutation = perm.len() == r
        && perm.iter().all(|&p| {
            usize::try_from(p)
                .ok()
                .filter(|&p| p < r)
                .is_some_and(|p| !std::mem::replace(&mut seen[p], true))
        });
    if !is_permutation {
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
    if r == 0 || count == 0 {
        out.extend_from_slice(x);
        return Ok((out, out_shape));
    }
    // The odometer over all output axes but the last; along the last, a strided run.
    let (outer_shape, inner) = (&out_shape[..r - 1], out_shape[r - 1]);
    let inner_stride = in_strides[perm[r - 1]];
    let mut idx = vec![0usize; r - 1];
    for _ in 0..count / inner.max(1) {
        let base: usize = (0..r - 1).map(|d| idx[d] * in_strides[perm[d]]).sum();
        out.extend((0..inner).map(|j| x[base + j * inner_stride]));
        next_index(&mut idx, outer_shape);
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
    let first = reduced.iter().position(|&d| d);
    let last = reduced.iter().rposition(|&d| d);
    if let (Some(first), Some(last)) = (first, last)
        && reduced[first..=last].iter().all(|&d| d)
    {
        // Contiguous reduced axes: the input is [outer, reduced, inner].
        let inner: usize = shape[last + 1..].iter().product();
        let span: usize = shape[first..=last].iter().product();
        for (o, block) in x.chunks_exact((span * inner).max(1)).enumerate() {
            if inner == 1 {
                // The last axes: eight running sums (they vectorise; one would be a chain
                // of dependent additions), added together at the end.
                let mut lanes = [0f64; 8];
                let mut chunks = block.chunks_exact(8);
                for c in &mut chunks {
                    for (s, &v) in lanes.iter_mut().zip(c) {
                        *s += f64::from(v);
                    }
                }
                let rest: f64 = chunks.remainder().iter().map(|&v| f64::from(v)).sum();
                out[o] = lanes.iter().sum::<f64>() + rest;
                continue;
            }
            let sums = &mut out[o * inner..][..inner];
            for run in block.chunks_exact(inner.max(1)) {
                for (s, &v) in sums.iter_mut().zip(run) {
                    *s += f64::from(v);
                }
            }
        }
    } else {
        let mut idx = vec![0usize; r];
        for &v in x {
            let mut o = 0;
            for d in 0..r {
                o = o * kept_shape[d] + if reduced[d] { 0 } else { idx[d] };
            }
            out[o] += f64::from(v);
            next_index(&mut idx, shape);
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn value(i: usize, salt: usize) -> f32 {
        (((i * 7919 + salt * 104_729) % 2000) as f32 / 1000.0) - 1.0
    }

    /// A pool window far larger than its input (2^31 taps across, as a corrupt model's options
    /// can give) visits only the taps inside it: it takes as long as a window just covering the
    /// input, and gives the same maxima. (It visited every tap, 2^31 per output, and hung.)
    #[test]
    fn a_huge_pool_window_costs_only_the_taps_inside_the_input() {
        let shape = [1, 3, 5, 2];
        let x: Vec<f32> = (0..30).map(|i| value(i, 3)).collect();
        let win = Window {
            stride: [1, 1],
            dilation: [1, 1],
            padding: Padding::Same,
        };
        let start = std::time::Instant::now();
        let (huge, huge_shape) =
            max_pool(&x, &shape, win, [1, 1 << 31], Activation::None, Vec::new()).unwrap();
        assert!(start.elapsed() < std::time::Duration::from_secs(5));
        let (covering, covering_shape) =
            max_pool(&x, &shape, win, [1, 11], Activation::None, Vec::new()).unwrap();
        assert_eq!(huge_shape, covering_shape);
        assert_eq!(huge, covering);
        // Each row's maximum per channel, in every output pixel of that row.
        for (row, out) in huge.chunks_exact(10).enumerate() {
            for ch in 0..2 {
                let want = (0..5)
                    .map(|x_| x[(row * 5 + x_) * 2 + ch])
                    .fold(f32::NEG_INFINITY, f32::max);
                assert!(out.iter().skip(ch).step_by(2).all(|&v| v == want));
            }
        }
    }

    #[test]
    fn the_taps_inside_an_input_are_those_whose_pixel_is_in_it() {
        for first in -7isize..7 {
            for step in 1..4 {
                for k in 0..6 {
                    for len in 0..6 {
                        let want: Vec<usize> = (0..k)
                            .filter(|&t| (0..len as isize).contains(&(first + (t * step) as isize)))
                            .collect();
                        let got: Vec<usize> = taps_inside(first, step, k, len).collect();
                        assert_eq!(got, want, "first {first} step {step} k {k} len {len}");
                    }
                }
            }
        }
    }

    /// Both depthwise kernels (runs of taps at a horizontal stride of 1, pixel by pixel
    /// otherwise) against the convolution written out, with channels that fill whole vectors
    /// and channels that do not, both paddings and a dilation.
    /// The broadcast shortcuts against the general index walk.
    #[test]
    fn broadcasts_match_the_index_walk() {
        let cases: [(&[usize], &[usize]); 11] = [
            (&[1, 1, 97, 1], &[64]),
            (&[5], &[1, 3, 1]),
            (&[64, 1], &[1, 64, 97]),
            (&[1, 64, 97], &[64, 1]),
            (&[2, 3, 4], &[4]),
            (&[2, 3, 4], &[1, 3, 4]),
            (&[2, 3, 4], &[2, 3, 1]),
            (&[2, 3, 4], &[2, 1, 1]),
            (&[2, 1, 4], &[2, 3, 4]),
            (&[3, 1], &[3, 5]),
            (&[2, 3, 4], &[1, 3, 1]),
        ];
        for (sa, sb) in cases {
            let a: Vec<f32> = (0..sa.iter().product()).map(|i| value(i, 1)).collect();
            let b: Vec<f32> = (0..sb.iter().product()).map(|i| value(i, 2)).collect();
            let f = |x: f32, y: f32| 3.0 * x - y;
            let (got, shape) = binary(&a, sa, &b, sb, f).unwrap();
            let (ta, tb) = (broadcast_strides(sa, &shape), broadcast_strides(sb, &shape));
            let mut idx = vec![0usize; shape.len()];
            for (n, &g) in got.iter().enumerate() {
                let ia: usize = idx.iter().zip(&ta).map(|(i, t)| i * t).sum();
                let ib: usize = idx.iter().zip(&tb).map(|(i, t)| i * t).sum();
                assert_eq!(g, f(a[ia], b[ib]), "{sa:?} with {sb:?} at {n}");
                next_index(&mut idx, &shape);
            }
        }
    }

    /// Reductions over contiguous axes (the shortcut) and over separated ones (the index
    /// walk) against sums written out; a transpose against its definition.
    #[test]
    fn reductions_and_transposes_match_their_definitions() {
        let shape = [2usize, 3, 4, 5];
        let x: Vec<f32> = (0..120).map(|i| value(i, 7)).collect();
        let at = |i: [usize; 4]| x[((i[0] * 3 + i[1]) * 4 + i[2]) * 5 + i[3]];
        for axes in [vec![3], vec![1, 2], vec![0], vec![1, 3], vec![0, 1, 2, 3]] {
            let (got, out_shape) = reduce(&x, &shape, &axes, true, true).unwrap();
            let dims: Vec<usize> = (0..4)
                .map(|d| {
                    if axes.contains(&(d as i32)) {
                        1
                    } else {
                        shape[d]
                    }
                })
                .collect();
            assert_eq!(out_shape, dims);
            let n: usize = axes.iter().map(|&a| shape[a as usize]).product();
            let mut idx = [0usize; 4];
            for (k, &g) in got.iter().enumerate() {
                let mut sum = 0.0f64;
                for i0 in 0..shape[0] {
                    for i1 in 0..shape[1] {
                        for i2 in 0..shape[2] {
                            for i3 in 0..shape[3] {
                                let i = [i0, i1, i2, i3];
                                if (0..4).all(|d| axes.contains(&(d as i32)) || i[d] == idx[d]) {
                                    sum += f64::from(at(i));
                                }
                            }
                        }
                    }
                }
                assert!(
                    (g - (sum / n as f64) as f32).abs() < 1e-6,
                    "{axes:?} at {k}"
                );
                next_index(&mut idx, &dims);
            }
        }
        let (t, ts) = transpose(&x, &shape, &[2, 0, 3, 1]).unwrap();
        assert_eq!(ts, vec![4, 2, 5, 3]);
        let mut idx = [0usize; 4];
        for &v in &t {
            assert_eq!(v, at([idx[1], idx[3], idx[0], idx[2]]));
            next_index(&mut idx, &ts);
        }
    }

    /// The convolution (a 1x1 as one product, larger kernels read from the input at the
    /// kernel rows' offsets, border pixels through copied patches) against the sum written
    /// out.
    #[test]
    fn conv2d_matches_the_direct_sum() {
        for (case, &(h, w, c, k, co, stride, dilation, padding)) in [
            (9, 11, 3, 3, 16, 2, 1, Padding::Same),
            (8, 7, 5, 5, 24, 2, 1, Padding::Same),
            (7, 6, 4, 2, 9, 2, 1, Padding::Valid),
            (9, 9, 3, 3, 8, 1, 2, Padding::Same),
            (5, 6, 7, 1, 33, 1, 1, Padding::Valid),
            (5, 6, 16, 1, 8, 1, 1, Padding::Valid),
        ]
        .iter()
        .enumerate()
        {
            let x: Vec<f32> = (0..2 * h * w * c).map(|i| value(i, 1)).collect();
            // TFLite's [cout, kh, kw, cin] layout.
            let filt: Vec<f32> = (0..co * k * k * c).map(|i| value(i, 2) * 0.5).collect();
            let bias: Vec<f32> = (0..co).map(|i| value(i, 3)).collect();
            let f = PackedConv::new(&filt, &[co, k, k, c], Some(&bias)).unwrap();
            let win = Window {
                padding,
                stride: [stride, stride],
                dilation: [dilation, dilation],
            };
            // A recycled output buffer: every element must be written over its NaN.
            let stale = vec![f32::NAN; 3 * h * w * co];
            let (got, shape) = conv2d(
                &x,
                &[2, h, w, c],
                &f,
                win,
                Epilogue::act(Activation::None),
                stale,
            )
            .unwrap();
            let (oh, pt) = out_and_pad(h, k, stride, dilation, padding);
            let (ow, pl) = out_and_pad(w, k, stride, dilation, padding);
            assert_eq!(shape, vec![2, oh, ow, co]);
            for b in 0..2 {
                for oy in 0..oh {
                    for ox in 0..ow {
                        for o in 0..co {
                            let mut s = f64::from(bias[o]);
                            for ky in 0..k {
                                for kx in 0..k {
                                    let iy = (oy * stride + ky * dilation) as isize - pt as isize;
                                    let ix = (ox * stride + kx * dilation) as isize - pl as isize;
                                    if iy < 0 || ix < 0 || iy as usize >= h || ix as usize >= w {
                                        continue;
                                    }
                                    let px = (b * h + iy as usize) * w + ix as usize;
                                    for i in 0..c {
                                        s += f64::from(x[px * c + i])
                                            * f64::from(filt[((o * k + ky) * k + kx) * c + i]);
                                    }
                                }
                            }
                            let at = ((b * oh + oy) * ow + ox) * co + o;
                            assert!(
                                (f64::from(got[at]) - s).abs() < 1e-4,
                                "case {case} at {b},{oy},{ox},{o}: {} vs {s}",
                                got[at]
                            );
                        }
                    }
                }
            }
        }
    }

    /// Padding the channels only (the shortcut) and padding other axes give the zeros around
    /// the input where they belong.
    #[test]
    fn pad_puts_the_input_inside_zeros() {
        let x: Vec<f32> = (0..2 * 3 * 5).map(|i| value(i, 9)).collect();
        for pads in [[0, 0, 0, 0, 2, 3], [1, 0, 0, 2, 0, 1], [0, 0, 0, 0, 0, 0]] {
            let (got, shape) = pad(&x, &[2, 3, 5], &pads, vec![f32::NAN; 400]).unwrap();
            let want_shape: Vec<usize> = (0..3)
                .map(|d| [2, 3, 5][d] + (pads[2 * d] + pads[2 * d + 1]) as usize)
                .collect();
            assert_eq!(shape, want_shape);
            let mut idx = [0usize; 3];
            for &g in &got {
                let inside: Option<usize> = (0..3)
                    .map(|d| {
                        idx[d]
                            .checked_sub(pads[2 * d] as usize)
                            .filter(|&i| i < [2, 3, 5][d])
                    })
                    .collect::<Option<Vec<_>>>()
                    .map(|i| (i[0] * 3 + i[1]) * 5 + i[2]);
                assert_eq!(g, inside.map_or(0.0, |i| x[i]), "{pads:?} at {idx:?}");
                next_index(&mut idx, &shape);
            }
        }
    }

    #[test]
    fn depthwise_matches_the_direct_sum() {
        for (case, &(h, w, c, k, stride, dilation, padding)) in [
            (7, 9, 8, 3, 1, 1, Padding::Same),
            (6, 5, 12, 3, 1, 1, Padding::Valid),
            (9, 8, 24, 5, 1, 2, Padding::Same),
            (8, 8, 16, 3, 2, 1, Padding::Same),
            (5, 7, 3, 3, 1, 1, Padding::Same),
            (6, 7, 4, 3, 1, 1, Padding::Same),
            (6, 9, 64, 3, 1, 1, Padding::Same),
            (5, 6, 16, 3, 1, 1, Padding::Valid),
        ]
        .iter()
        .enumerate()
        {
            let x: Vec<f32> = (0..2 * h * w * c).map(|i| value(i, 1)).collect();
            let filt: Vec<f32> = (0..k * k * c).map(|i| value(i, 2)).collect();
            let bias: Vec<f32> = (0..c).map(|i| value(i, 3)).collect();
            let f = PackedDepthwise::new(c, 1, [k, k], filt.clone(), bias.clone()).unwrap();
            let win = Window {
                padding,
                stride: [stride, stride],
                dilation: [dilation, dilation],
            };
            let stale = vec![f32::NAN; 3 * h * w * c];
            let (got, shape) =
                depthwise(&x, &[2, h, w, c], &f, win, Activation::Relu6, stale).unwrap();
            let (oh, pt) = out_and_pad(h, k, stride, dilation, padding);
            let (ow, pl) = out_and_pad(w, k, stride, dilation, padding);
            assert_eq!(shape, vec![2, oh, ow, c]);
            for b in 0..2 {
                for oy in 0..oh {
                    for ox in 0..ow {
                        for ch in 0..c {
                            let mut s = bias[ch];
                            for ky in 0..k {
                                for kx in 0..k {
                                    let iy = (oy * stride + ky * dilation) as isize - pt as isize;
                                    let ix = (ox * stride + kx * dilation) as isize - pl as isize;
                                    if iy >= 0 && ix >= 0 && (iy as usize) < h && (ix as usize) < w
                                    {
                                        let px = (b * h + iy as usize) * w + ix as usize;
                                        s += x[px * c + ch] * filt[(ky * k + kx) * c + ch];
                                    }
                                }
                            }
                            let want = s.clamp(0.0, 6.0);
                            let at = ((b * oh + oy) * ow + ox) * c + ch;
                            assert!(
                                (got[at] - want).abs() < 1e-5,
                                "case {case} at {b},{oy},{ox},{ch}: {} vs {want}",
                                got[at]
                            );
                        }
                    }
                }
            }
        }
    }
}
