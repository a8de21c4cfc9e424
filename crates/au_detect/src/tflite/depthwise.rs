//! The depthwise convolution's kernels (channel multiplier 1): each output channel sums its own
//! channel of the input over the filter's taps, SIMD over channels and dispatched at run time
//! like the matrix product (`gemm`). At a horizontal stride of 1 a row is summed in groups of
//! whole pixels that fill whole vectors, over all taps in registers ([`row_by_taps`]);
//! otherwise pixel by pixel ([`row`]), four vectors of channels at once so the additions of
//! one tap do not wait on each other.

use pulp::{Arch, Simd, WithSimd};

use super::gemm::{activate, load, store};
use super::model::Activation;

/// The widest vector, in floats: the filter's rows are padded to a multiple of it.
const WIDEST: usize = 16;
/// Floats that the stride-1 kernel's pixel groups reach at least: four of the widest vectors.
const GROUP: usize = 4 * WIDEST;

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
    /// Each tap's weights repeated over [`Self::period`] floats, then the bias the same way
    /// (`[taps + 1][period]`): the weights of a group of whole pixels that fills whole
    /// vectors.
    pub repeated: Vec<f32>,
    /// The floats of the fewest whole pixels that fill whole 16-float vectors, repeated
    /// until they are at least four vectors (64 floats: 8 pixels of 8 channels, 4 of 24, 2 of
    /// 72).
    pub period: usize,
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
        let gcd = |mut a: usize, mut b: usize| {
            while b > 0 {
                (a, b) = (b, a % b);
            }
            a
        };
        // The fewest whole pixels that fill whole vectors, taken again until they reach
        // four vectors (more would leave whole rows of a small layer to the border path).
        let whole = WIDEST / gcd(WIDEST, channels.max(1)) * channels.max(1);
        let period = whole * GROUP.div_ceil(whole);
        let rows = w.chunks_exact(channels.max(1)).chain([bias]);
        let repeated = rows
            .flat_map(|row| {
                (0..period).map(move |i| row.get(i % channels.max(1)).copied().unwrap_or(0.0))
            })
            .collect();
        Self {
            channels,
            padded,
            w: pw,
            bias: pb,
            repeated,
            period,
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

/// One output row of a stride-1 depthwise convolution: `runs` lists, for each tap, the run of
/// output pixels it reaches inside the input as (tap index, first output pixel, pixel count,
/// first input pixel index); a tap's run reads consecutive input pixels. The pixels that every
/// run reaches are taken in groups of [`PaddedFilter::period`] floats (whole pixels filling
/// whole vectors, so 8 or 24 channels waste no lanes), each group's sums over all taps kept in
/// registers and stored once; the few border pixels are summed tap by tap.
pub fn row_by_taps(
    x: &[f32],
    runs: &[(usize, usize, usize, usize)],
    f: &PaddedFilter,
    act: Activation,
    out: &mut [f32],
) {
    let op = ByTaps {
        x,
        runs,
        f,
        act,
        out,
    };
    Arch::new().dispatch(op);
}

struct ByTaps<'a> {
    x: &'a [f32],
    runs: &'a [(usize, usize, usize, usize)],
    f: &'a PaddedFilter,
    act: Activation,
    out: &'a mut [f32],
}

impl WithSimd for ByTaps<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
        let ByTaps {
            x,
            runs,
            f,
            act,
            out,
        } = self;
        let c = f.channels;
        if c == 0 {
            return;
        }
        // A group of whole pixels fills whole vectors (a group is `period` floats: four
        // pixels of 16 channels, two of 24, eight of 8), and its weights are the repeated
        // pattern's. Each interior group's sums over all taps stay in registers, four vectors
        // at a time, and are stored once; the borders take the taps one by one.
        let lanes = size_of::<S::f32s>() / size_of::<f32>();
        let period = f.period / lanes;
        let group = f.period / c;
        let (pattern, _) = S::as_simd_f32s(&f.repeated);
        let pixels = out.len() / c;
        let (lo, hi) = interior(runs, pixels);
        let whole = lo + (hi - lo) / group * group;
        let sums = Groups {
            simd,
            x,
            c,
            lanes,
            shift: &(runs.iter())
                .map(|r| r.3.wrapping_sub(r.1).wrapping_mul(c))
                .collect::<Vec<_>>(),
            first_weight: &runs.iter().map(|r| r.0 * period).collect::<Vec<_>>(),
            pattern,
            bias: f.repeated.len() / f.period * period - period,
            act,
        };
        let mut p = lo;
        while p < whole {
            let mut j = 0;
            while j + 4 <= period {
                sums.vectors::<4>(p, j, out);
                j += 4;
            }
            match period - j {
                3 => sums.vectors::<3>(p, j, out),
                2 => sums.vectors::<2>(p, j, out),
                1 => sums.vectors::<1>(p, j, out),
                _ => {}
            }
            p += group;
        }
        // The interior pixels after the last whole group: vector by vector, the last one
        // partial.
        let rest = (hi - whole) * c;
        for j in 0..rest.div_ceil(lanes) {
            sums.partial_vector(whole, j, (rest - j * lanes).min(lanes), out);
        }
        border_pixels(x, runs, f, act, [0..lo, hi..pixels], out);
        if act == Activation::Tanh {
            out.iter_mut().for_each(|v| *v = v.tanh());
        }
    }
}

/// The output pixels that every tap of a row reaches (all its runs cover them), as a range.
fn interior(runs: &[(usize, usize, usize, usize)], pixels: usize) -> (usize, usize) {
    let lo = runs.iter().map(|r| r.1).max().unwrap_or(0);
    let hi = runs
        .iter()
        .map(|r| r.1 + r.2)
        .min()
        .unwrap_or(pixels)
        .max(lo);
    (lo, hi)
}

/// The pixels of `spans` (outside the interior): the bias, then each run's taps that reach
/// them, element by element. Tanh is left to the caller.
fn border_pixels(
    x: &[f32],
    runs: &[(usize, usize, usize, usize)],
    f: &PaddedFilter,
    act: Activation,
    spans: [std::ops::Range<usize>; 2],
    out: &mut [f32],
) {
    let c = f.channels;
    for q in spans.into_iter().flatten() {
        let o = &mut out[q * c..][..c];
        o.copy_from_slice(&f.bias[..c]);
        for &(tap, o0, count, i0) in runs {
            if (o0..o0 + count).contains(&q) {
                let src = &x[(i0 + q - o0) * c..][..c];
                for ((d, &s), &wv) in o.iter_mut().zip(src).zip(&f.w[tap * f.padded..]) {
                    *d += s * wv;
                }
            }
        }
        if act != Activation::Tanh {
            o.iter_mut().for_each(|v| *v = act.apply(*v));
        }
    }
}

/// What the register sums of one row's interior pixel groups share.
struct Groups<'a, S: Simd> {
    simd: S,
    x: &'a [f32],
    c: usize,
    lanes: usize,
    /// Per run: its input for output pixel `p` starts at float `p * c + shift` (wrapping).
    shift: &'a [usize],
    /// Per run: its tap's first pattern vector.
    first_weight: &'a [usize],
    pattern: &'a [S::f32s],
    /// The bias's first pattern vector.
    bias: usize,
    act: Activation,
}

impl<S: Simd> Groups<'_, S> {
    /// Vectors `j..j + NV` of the group of pixels from `p`, over every run's tap (the tanh
    /// activation is left to the caller).
    #[inline(always)]
    fn vectors<const NV: usize>(&self, p: usize, j: usize, out: &mut [f32]) {
        let (simd, lanes) = (self.simd, self.lanes);
        let mut acc: [S::f32s; NV] = std::array::from_fn(|t| self.pattern[self.bias + j + t]);
        let at = p * self.c + j * lanes;
        for (&sh, &fw) in self.shift.iter().zip(self.first_weight) {
            let src = &self.x[at.wrapping_add(sh)..][..NV * lanes];
            let wt = &self.pattern[fw + j..][..NV];
            for t in 0..NV {
                acc[t] = simd.mul_add_e_f32s(load(simd, &src[t * lanes..][..lanes]), wt[t], acc[t]);
            }
        }
        let dst = &mut out[p * self.c + j * lanes..][..NV * lanes];
        for t in 0..NV {
            store(
                simd,
                &mut dst[t * lanes..][..lanes],
                activate(simd, self.act, acc[t]),
            );
        }
    }

    /// The first `len` floats of vector `j` of the group from pixel `p` (the pixels left after
    /// the last whole group; all of them interior), over every run's tap.
    #[inline(always)]
    fn partial_vector(&self, p: usize, j: usize, len: usize, out: &mut [f32]) {
        let (simd, lanes) = (self.simd, self.lanes);
        let mut acc = self.pattern[self.bias + j];
        let at = p * self.c + j * lanes;
        for (&sh, &fw) in self.shift.iter().zip(self.first_weight) {
            let src = &self.x[at.wrapping_add(sh)..][..len];
            acc = simd.mul_add_e_f32s(load(simd, src), self.pattern[fw + j], acc);
        }
        store(simd, &mut out[at..][..len], activate(simd, self.act, acc));
    }
}

struct Row<'a> {
    x: &'a [f32],
    taps: &'a [(usize, usize)],
    starts: &'a [usize],
    f: &'a PaddedFilter,
    act: Activation,
    out: &'a mut [f32],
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
            store(simd, dst, activate(simd, self.act, a));
            if self.act == Activation::Tanh {
                dst.iter_mut().for_each(|o| *o = o.tanh());
            }
        }
    }
}
