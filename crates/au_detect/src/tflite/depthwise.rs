//! The depthwise convolution's kernel (channel multiplier 1): each output channel sums its own
//! channel of the input over the filter's taps. Written over `pulp`'s SIMD vectors of channels
//! and dispatched at run time like the matrix product (`gemm`); four vectors of channels are
//! summed at once so the additions of one tap do not wait on each other.

use pulp::{Arch, Simd, WithSimd};

use super::gemm::activate;
use super::model::Activation;

/// The widest vector, in floats: the filter's rows are padded to a multiple of it.
const WIDEST: usize = 16;

/// A depthwise filter with its rows padded for the kernel.
#[derive(Debug, Clone)]
pub struct PaddedFilter {
    /// Channels.
    pub channels: usize,
    /// `channels` rounded up to a multiple of 16.
    pub padded: usize,
    /// `[taps][padded]`, zero past `channels`.
    pub w: Vec<f32>,
    /// `[padded]`, zero past `channels`.
    pub bias: Vec<f32>,
}

impl PaddedFilter {
    /// From a `[taps][channels]` filter and a bias of `channels`.
    pub fn new(w: &[f32], channels: usize, bias: &[f32]) -> Self {
        let padded = channels.div_ceil(WIDEST) * WIDEST;
        let taps = w.len() / channels.max(1);
        let mut pw = vec![0.0; taps * padded];
        for (dst, src) in pw.chunks_exact_mut(padded).zip(w.chunks_exact(channels)) {
            dst[..channels].copy_from_slice(src);
        }
        let mut pb = vec![0.0; padded];
        pb[..channels].copy_from_slice(bias);
        Self {
            channels,
            padded,
            w: pw,
            bias: pb,
        }
    }
}

/// One output row: pixel `p` sums the taps `taps[starts[p]..starts[p + 1]]`, each a (tap index,
/// input pixel index) pair, of `x` (`[pixels][channels]`), into `out` (`[pixels][channels]`).
pub fn row(
    x: &[f32],
    taps: &[(usize, usize)],
    starts: &[usize],
    f: &PaddedFilter,
    act: Activation,
    out: &mut [f32],
) {
    Arch::new().dispatch(Row {
        x,
        taps,
        starts,
        f,
        act,
        out,
    });
}

struct Row<'a> {
    x: &'a [f32],
    taps: &'a [(usize, usize)],
    starts: &'a [usize],
    f: &'a PaddedFilter,
    act: Activation,
    out: &'a mut [f32],
}

/// Loads `s` (at most one vector long, shorter at the end of a row) into a vector.
#[inline(always)]
fn load<S: Simd>(simd: S, s: &[f32]) -> S::f32s {
    match S::as_simd_f32s(s) {
        ([v], []) => *v,
        _ => simd.partial_load_f32s(s),
    }
}

impl WithSimd for Row<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
        let Row {
            x,
            taps,
            starts,
            f,
            act,
            out,
        } = self;
        let c = f.channels;
        let lanes = size_of::<S::f32s>() / size_of::<f32>();
        let vectors = f.padded / lanes;
        let used = c.div_ceil(lanes);
        let (w, _) = S::as_simd_f32s(&f.w);
        let (bias, _) = S::as_simd_f32s(&f.bias);
        let k = Kernel {
            simd,
            c,
            lanes,
            vectors,
            w,
            bias,
            act,
        };
        for (p, span) in starts.windows(2).enumerate() {
            let pixel_taps = &taps[span[0]..span[1]];
            let orow = &mut out[p * c..][..c];
            let mut v = 0;
            while v + 4 <= used {
                k.block::<4>(x, pixel_taps, v, orow);
                v += 4;
            }
            while v < used {
                k.block::<1>(x, pixel_taps, v, orow);
                v += 1;
            }
        }
    }
}

/// What the blocks of one row share.
struct Kernel<'a, S: Simd> {
    simd: S,
    c: usize,
    lanes: usize,
    vectors: usize,
    w: &'a [S::f32s],
    bias: &'a [S::f32s],
    act: Activation,
}

impl<S: Simd> Kernel<'_, S> {
    /// Channel vectors `v..v + NB` of one output pixel.
    #[inline(always)]
    fn block<const NB: usize>(
        &self,
        x: &[f32],
        taps: &[(usize, usize)],
        v: usize,
        out: &mut [f32],
    ) {
        let (simd, c, lanes) = (self.simd, self.c, self.lanes);
        let mut acc: [S::f32s; NB] = std::array::from_fn(|j| self.bias[v + j]);
        for &(tap, px) in taps {
            let src = &x[px * c..][..c];
            let wt = &self.w[tap * self.vectors + v..][..NB];
            for j in 0..NB {
                let ch = (v + j) * lanes;
                let xv = load(simd, &src[ch..(ch + lanes).min(c)]);
                acc[j] = simd.mul_add_e_f32s(xv, wt[j], acc[j]);
            }
        }
        for (j, &a) in acc.iter().enumerate() {
            let ch = (v + j) * lanes;
            let dst = &mut out[ch..(ch + lanes).min(c)];
            simd.partial_store_f32s(dst, activate(simd, self.act, a));
            if self.act == Activation::Tanh {
                dst.iter_mut().for_each(|o| *o = o.tanh());
            }
        }
    }
}
