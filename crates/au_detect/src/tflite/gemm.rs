//! The matrix product under every convolution: `out = act(bias + a w)` for `a` `[rows, k]` and
//! `w` `[k, cout]`. A 1x1 convolution is one such product over the image's pixels; a larger
//! kernel is one per output row, its rows read straight from the input at the kernel rows'
//! offsets ([`matmul_gathered`]) or, at the borders, from copied patches (see `ops::conv2d`).
//!
//! The kernel is written once over `pulp`'s SIMD vectors and dispatched at run time to the
//! widest instruction set the processor has (AVX-512, AVX2 with FMA, or else `pulp`'s scalar
//! code: its x86 dispatch has no SSE2 level), so the build stays portable. The weights are
//! packed once, when the model is prepared, into column blocks of 16 outputs
//! (`[block][k][16]`, zero past `cout`), which the kernel reads front to back. A tile keeps
//! four rows by one block in registers (eight rows by two blocks when a block is a single
//! 16-float vector, so each broadcast input also serves two multiply-adds), so each weight
//! vector loaded serves several rows; a product of fewer rows than a tile streams the weights
//! once per row. The epilogue (activation, residual, PRELU) is decided once per tile.

use pulp::{Arch, Simd, WithSimd};

use super::model::Activation;

/// Rows per tile.
const ROWS: usize = 4;
/// The widest vector, in floats: the weights' rows are padded to a multiple of it.
const WIDEST: usize = 16;

/// The weights and bias of a matrix product, padded for the kernel.
#[derive(Debug, Clone)]
pub struct PackedMatrix {
    /// Inner dimension (input channels times kernel taps).
    pub k: usize,
    /// Output channels.
    pub cout: usize,
    /// `cout` rounded up to a multiple of 16.
    pub padded: usize,
    /// Column blocks of 16 outputs, `[padded / 16][k][16]`, zero past `cout`: the kernel reads
    /// one block's weights front to back.
    pub w: Vec<f32>,
    /// `[padded]`, zero past `cout`.
    pub bias: Vec<f32>,
}

impl PackedMatrix {
    /// From weights `w` `[k][cout]` (row-major) and a bias of `cout`.
    pub fn new(w: &[f32], k: usize, cout: usize, bias: &[f32]) -> Self {
        assert_eq!(w.len(), k * cout, "weights of {k} x {cout}");
        assert_eq!(bias.len(), cout, "bias of {cout}");
        let padded = cout.div_ceil(WIDEST) * WIDEST;
        let mut pw = vec![0.0; k * padded];
        for (i, src) in w.chunks_exact(cout).enumerate() {
            for (c, &v) in src.iter().enumerate() {
                pw[((c / WIDEST) * k + i) * WIDEST + c % WIDEST] = v;
            }
        }
        let mut pb = vec![0.0; padded];
        pb[..cout].copy_from_slice(bias);
        Self {
            k,
            cout,
            padded,
            w: pw,
            bias: pb,
        }
    }
}

/// What the kernel does to each output before it stores it, in this order: the product's own
/// fused activation; a residual added (the same shape as the output) and that addition's
/// activation; a PRELU with per-channel slopes. The nodes after a convolution that the
/// interpreter folds into it (see `interp`), so their tensors are never written.
#[derive(Debug, Clone, Copy)]
pub struct Epilogue<'a> {
    /// The product's fused activation.
    pub act: Activation,
    /// `[rows, cout]` added, with the activation after it.
    pub residual: Option<(&'a [f32], Activation)>,
    /// PRELU slopes, one per output channel, padded to [`PackedMatrix::padded`].
    pub prelu: Option<&'a [f32]>,
}

impl Epilogue<'_> {
    /// Just the fused activation.
    pub fn act(act: Activation) -> Self {
        Self {
            act,
            residual: None,
            prelu: None,
        }
    }
}

/// `out[r][c] = epilogue(bias[c] + sum_i a[r][i] w[i][c])` for the `rows` rows of `a`
/// (`[rows, k]`), into `out` (`[rows, cout]`), with the best instruction set of this processor.
pub fn matmul(a: &[f32], rows: usize, m: &PackedMatrix, epilogue: Epilogue<'_>, out: &mut [f32]) {
    dispatch(MatMul {
        a: Rows::Dense(a),
        rows,
        m,
        epilogue,
        out,
    });
}

/// Runs a product on the best instruction set. Eight outputs fill an 8-float vector: whole
/// stores instead of masked ones. (With more outputs, 24 or 72, the 16-float kernel with one
/// masked vector is as fast or faster.)
fn dispatch(op: MatMul<'_>) {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    if op.m.cout == 8
        && let Some(v3) = pulp::x86::V3::try_new()
    {
        return pulp::Simd::vectorize(v3, op);
    }
    Arch::new().dispatch(op);
}

/// As [`matmul`] with row `r` of `a` read from `x` as the runs `x[starts[r] + offset..][..len]`
/// of `segments` (`(offset, len)`, together `m.k` long) one after the other: the product of a
/// convolution straight from its input (every output pixel's kernel rows lie at the same
/// offsets from its first tap), with no patches copied.
pub fn matmul_gathered(
    x: &[f32],
    starts: &[usize],
    segments: &[(usize, usize)],
    m: &PackedMatrix,
    epilogue: Epilogue<'_>,
    out: &mut [f32],
) {
    dispatch(MatMul {
        a: Rows::Gathered {
            x,
            starts,
            segments,
        },
        rows: starts.len(),
        m,
        epilogue,
        out,
    });
}

/// Where a product's rows come from.
#[derive(Clone, Copy)]
enum Rows<'a> {
    /// Row `r` is `a[r * k..][..k]`.
    Dense(&'a [f32]),
    /// Row `r` is the runs `x[starts[r] + offset..][..len]` of `segments`, one after another.
    Gathered {
        x: &'a [f32],
        starts: &'a [usize],
        segments: &'a [(usize, usize)],
    },
}

/// One matrix product, as `pulp` dispatches it.
struct MatMul<'a> {
    a: Rows<'a>,
    rows: usize,
    m: &'a PackedMatrix,
    epilogue: Epilogue<'a>,
    out: &'a mut [f32],
}

impl WithSimd for MatMul<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
        let MatMul {
            a,
            rows,
            m,
            epilogue,
            out,
        } = self;
        match a {
            Rows::Dense(a) => assert!(a.len() >= rows * m.k),
            Rows::Gathered {
                x,
                starts,
                segments,
            } => {
                let k: usize = segments.iter().map(|s| s.1).sum();
                assert_eq!(k, m.k, "segments as long as a row of the weights");
                let reach = segments.iter().map(|s| s.0 + s.1).max().unwrap_or(0);
                let last = starts.iter().max().map_or(0, |s| s + reach);
                assert!(last <= x.len(), "rows reach {last} of {} inputs", x.len());
            }
        }
        assert!(out.len() >= rows * m.cout);
        if let Some((r, _)) = epilogue.residual {
            assert!(r.len() >= rows * m.cout, "residual of {rows} x {}", m.cout);
        }
        if let Some(p) = epilogue.prelu {
            assert_eq!(p.len(), m.padded, "PRELU slopes padded to {}", m.padded);
        }
        let lanes = size_of::<S::f32s>() / size_of::<f32>();
        let (bias, _) = S::as_simd_f32s(&m.bias);
        let t = Tile {
            simd,
            m,
            bias,
            prelu: epilogue.prelu.map(|p| S::as_simd_f32s(p).0),
            lanes,
            epilogue,
        };
        // Vectors per 16-output block, a constant of each instruction set.
        let tanh = epilogue.act == Activation::Tanh;
        match (lanes, tanh) {
            (16, false) => t.run::<1, false>(a, rows, out),
            (16, true) => t.run::<1, true>(a, rows, out),
            (8, false) => t.run::<2, false>(a, rows, out),
            (8, true) => t.run::<2, true>(a, rows, out),
            (4, false) => t.run::<4, false>(a, rows, out),
            (4, true) => t.run::<4, true>(a, rows, out),
            (2, false) => t.run::<8, false>(a, rows, out),
            (2, true) => t.run::<8, true>(a, rows, out),
            (1, false) => t.run::<16, false>(a, rows, out),
            (1, true) => t.run::<16, true>(a, rows, out),
            // No instruction set has vectors of another width that divides 16 floats.
            (other, _) => unreachable!("pulp vectors of {other} floats"),
        }
    }
}

/// What every tile of one product shares.
struct Tile<'a, S: Simd> {
    simd: S,
    m: &'a PackedMatrix,
    bias: &'a [S::f32s],
    prelu: Option<&'a [S::f32s]>,
    /// Floats per vector.
    lanes: usize,
    epilogue: Epilogue<'a>,
}

impl<S: Simd> Tile<'_, S> {
    /// Output block `b`'s packed weights: `k` rows of 16.
    #[inline(always)]
    fn block_weights(&self, b: usize) -> &[f32] {
        let k = self.m.k;
        &self.m.w[b * k * WIDEST..][..k * WIDEST]
    }

    /// The index of output block `b`'s first vector (blocks are 16 outputs, `lanes` a vector).
    #[inline(always)]
    fn first_vector(&self, b: usize) -> usize {
        b * (WIDEST / self.lanes)
    }

    /// Output block `b`'s bias vectors, the sums' starting values.
    #[inline(always)]
    fn block_bias<const NB: usize>(&self, b: usize) -> [S::f32s; NB] {
        let first = self.first_vector(b);
        std::array::from_fn(|j| self.bias[first + j])
    }

    /// The whole product, `NB` vectors making a block of 16 outputs.
    #[inline(always)]
    fn run<const NB: usize, const TANH: bool>(&self, a: Rows<'_>, rows: usize, out: &mut [f32]) {
        match a {
            Rows::Dense(a) => self.run_dense::<NB, TANH>(a, rows, out),
            Rows::Gathered {
                x,
                starts,
                segments,
            } => self.run_gathered::<NB, TANH>(x, starts, segments, out),
        }
    }

    /// The product of gathered rows: tiles as in [`Self::run_dense`].
    #[inline(always)]
    fn run_gathered<const NB: usize, const TANH: bool>(
        &self,
        x: &[f32],
        starts: &[usize],
        segments: &[(usize, usize)],
        out: &mut [f32],
    ) {
        let blocks = self.m.cout.div_ceil(WIDEST);
        let half = |b: usize| NB > 1 && self.m.cout - b * WIDEST <= self.lanes;
        let rows = starts.len();
        let mut r = 0;
        if NB == 1 {
            while r + 2 * ROWS <= rows {
                // Two blocks at a time, as in the dense product.
                let mut b = 0;
                while b + 2 <= blocks {
                    self.gathered_two_blocks::<TANH>(x, &starts[r..], segments, b, r, out);
                    b += 2;
                }
                if b < blocks {
                    self.gathered::<{ 2 * ROWS }, 1, TANH>(x, &starts[r..], segments, b, r, out);
                }
                r += 2 * ROWS;
            }
        }
        while r + ROWS <= rows {
            for b in 0..blocks {
                if half(b) {
                    self.gathered::<ROWS, 1, TANH>(x, &starts[r..], segments, b, r, out);
                } else {
                    self.gathered::<ROWS, NB, TANH>(x, &starts[r..], segments, b, r, out);
                }
            }
            r += ROWS;
        }
        while r < rows {
            for b in 0..blocks {
                if half(b) {
                    self.gathered::<1, 1, TANH>(x, &starts[r..], segments, b, r, out);
                } else {
                    self.gathered::<1, NB, TANH>(x, &starts[r..], segments, b, r, out);
                }
            }
            r += 1;
        }
    }

    /// Output blocks `b` and `b + 1` (one vector each) of the eight gathered rows from `r`.
    #[inline(always)]
    fn gathered_two_blocks<const TANH: bool>(
        &self,
        x: &[f32],
        starts: &[usize],
        segments: &[(usize, usize)],
        b: usize,
        r: usize,
        out: &mut [f32],
    ) {
        const T: usize = 2 * ROWS;
        let (w0, w1) = (self.block_weights(b), self.block_weights(b + 1));
        let mut acc = [[self.bias[b]; T], [self.bias[b + 1]; T]];
        let mut done = 0;
        for &(offset, len) in segments {
            let x: [&[f32]; T] = std::array::from_fn(|t| &x[starts[t] + offset..][..len]);
            let (u, v) = (
                &w0[done * WIDEST..][..len * WIDEST],
                &w1[done * WIDEST..][..len * WIDEST],
            );
            self.add_eight_rows_two_blocks(x, u, v, &mut acc);
            done += len;
        }
        let [acc0, acc1] = acc;
        self.emit_rows::<T, TANH>(acc0, r, b, out);
        self.emit_rows::<T, TANH>(acc1, r, b + 1, out);
    }

    /// Output block `b` of the `T` gathered rows from `r` (whose starts begin `starts`).
    #[inline(always)]
    fn gathered<const T: usize, const NB: usize, const TANH: bool>(
        &self,
        x: &[f32],
        starts: &[usize],
        segments: &[(usize, usize)],
        b: usize,
        r: usize,
        out: &mut [f32],
    ) {
        let simd = self.simd;
        let weights = self.block_weights(b);
        let mut acc: [[S::f32s; NB]; T] = [self.block_bias(b); T];
        let mut done = 0;
        for &(offset, len) in segments {
            let rows: [&[f32]; T] = std::array::from_fn(|t| &x[starts[t] + offset..][..len]);
            let w = weights[done * WIDEST..][..len * WIDEST].chunks_exact(WIDEST);
            for (i, w) in w.enumerate() {
                let (w, _) = S::as_simd_f32s(w);
                for t in 0..T {
                    let xi = simd.splat_f32s(rows[t][i]);
                    for j in 0..NB {
                        acc[t][j] = simd.mul_add_e_f32s(xi, w[j], acc[t][j]);
                    }
                }
            }
            done += len;
        }
        for j in 0..NB {
            self.emit_rows::<T, TANH>(acc.map(|row| row[j]), r, self.first_vector(b) + j, out);
        }
    }

    /// The product of dense rows, `NB` vectors making a block of 16 outputs.
    #[inline(always)]
    fn run_dense<const NB: usize, const TANH: bool>(
        &self,
        a: &[f32],
        rows: usize,
        out: &mut [f32],
    ) {
        let k = self.m.k;
        let blocks = self.m.cout.div_ceil(WIDEST);
        // A block with outputs for one vector only (8 outputs on AVX2: a layer of 8, the
        // last 8 of 24) is done as one vector, not two of which one is padding.
        let half = |b: usize| NB > 1 && self.m.cout - b * WIDEST <= self.lanes;
        let mut r = 0;
        // With 16-float vectors (AVX-512) a block is one vector: eight rows at a time keep
        // eight sums in flight, as many as the multiply-adds' latency needs.
        if NB == 1 && blocks == 1 {
            while r + 2 * ROWS <= rows {
                let x: [&[f32]; 2 * ROWS] = std::array::from_fn(|t| &a[(r + t) * k..][..k]);
                self.eight_rows::<TANH>(x, 0, r, out);
                r += 2 * ROWS;
            }
        } else if NB == 1 {
            while r + 2 * ROWS <= rows {
                let x: [&[f32]; 2 * ROWS] = std::array::from_fn(|t| &a[(r + t) * k..][..k]);
                // Two blocks at a time: each broadcast input then serves two multiply-adds,
                // which halves the loads per multiply-add.
                let mut b = 0;
                while b + 2 <= blocks {
                    self.eight_rows_two_blocks::<TANH>(x, b, r, out);
                    b += 2;
                }
                if b < blocks {
                    self.eight_rows::<TANH>(x, b, r, out);
                }
                r += 2 * ROWS;
            }
        }
        while r + ROWS <= rows {
            let x: [&[f32]; ROWS] = std::array::from_fn(|t| &a[(r + t) * k..][..k]);
            for b in 0..blocks {
                if half(b) {
                    self.four_rows::<1, TANH>(x, b, r, out);
                } else {
                    self.four_rows::<NB, TANH>(x, b, r, out);
                }
            }
            r += ROWS;
        }
        // The rows left over (or a product of few rows: the weights then stream through once
        // per row, block after block).
        while r < rows {
            for b in 0..blocks {
                if half(b) {
                    self.one_row::<1, TANH>(&a[r * k..][..k], b, r, out);
                } else {
                    self.one_row::<NB, TANH>(&a[r * k..][..k], b, r, out);
                }
            }
            r += 1;
        }
    }

    /// Output block `b` of row `r`.
    #[inline(always)]
    fn one_row<const NB: usize, const TANH: bool>(
        &self,
        x: &[f32],
        b: usize,
        r: usize,
        out: &mut [f32],
    ) {
        let simd = self.simd;
        let weights = self.block_weights(b);
        let mut acc: [S::f32s; NB] = self.block_bias(b);
        for (&xi, w) in x.iter().zip(weights.chunks_exact(WIDEST)) {
            let (w, _) = S::as_simd_f32s(w);
            let xi = simd.splat_f32s(xi);
            for j in 0..NB {
                acc[j] = simd.mul_add_e_f32s(xi, w[j], acc[j]);
            }
        }
        for (j, &value) in acc.iter().enumerate() {
            self.emit_rows::<1, TANH>([value], r, self.first_vector(b) + j, out);
        }
    }

    /// Output block `b` of rows `r..r + 4`: each weight vector serves four rows. The rows and
    /// the block's weights are walked by zipped iterators, so the loop has no index checks.
    #[inline(always)]
    fn four_rows<const NB: usize, const TANH: bool>(
        &self,
        x: [&[f32]; ROWS],
        b: usize,
        r: usize,
        out: &mut [f32],
    ) {
        let simd = self.simd;
        let weights = self.block_weights(b);
        let mut acc: [[S::f32s; NB]; ROWS] = [self.block_bias(b); ROWS];
        let inputs = x[0].iter().zip(x[1]).zip(x[2].iter().zip(x[3]));
        for (((&x0, &x1), (&x2, &x3)), w) in inputs.zip(weights.chunks_exact(WIDEST)) {
            let (w, _) = S::as_simd_f32s(w);
            for (t, xi) in [x0, x1, x2, x3].into_iter().enumerate() {
                let xi = simd.splat_f32s(xi);
                for j in 0..NB {
                    acc[t][j] = simd.mul_add_e_f32s(xi, w[j], acc[t][j]);
                }
            }
        }
        for j in 0..NB {
            self.emit_rows::<ROWS, TANH>(acc.map(|row| row[j]), r, self.first_vector(b) + j, out);
        }
    }

    /// Output block `b` (one vector) of rows `r..r + 8`.
    #[inline(always)]
    fn eight_rows<const TANH: bool>(
        &self,
        x: [&[f32]; 2 * ROWS],
        b: usize,
        r: usize,
        out: &mut [f32],
    ) {
        let simd = self.simd;
        let weights = self.block_weights(b);
        let [bias] = self.block_bias::<1>(b);
        let mut acc: [S::f32s; 2 * ROWS] = [bias; 2 * ROWS];
        let low = x[0].iter().zip(x[1]).zip(x[2].iter().zip(x[3]));
        let high = x[4].iter().zip(x[5]).zip(x[6].iter().zip(x[7]));
        for ((((&x0, &x1), (&x2, &x3)), ((&x4, &x5), (&x6, &x7))), w) in
            low.zip(high).zip(weights.chunks_exact(WIDEST))
        {
            let (w, _) = S::as_simd_f32s(w);
            for (t, xi) in [x0, x1, x2, x3, x4, x5, x6, x7].into_iter().enumerate() {
                acc[t] = simd.mul_add_e_f32s(simd.splat_f32s(xi), w[0], acc[t]);
            }
        }
        self.emit_rows::<{ 2 * ROWS }, TANH>(acc, r, self.first_vector(b), out);
    }

    /// Output blocks `b` and `b + 1` (one vector each) of rows `r..r + 8`.
    #[inline(always)]
    fn eight_rows_two_blocks<const TANH: bool>(
        &self,
        x: [&[f32]; 2 * ROWS],
        b: usize,
        r: usize,
        out: &mut [f32],
    ) {
        let (w0, w1) = (self.block_weights(b), self.block_weights(b + 1));
        let mut acc = [[self.bias[b]; 2 * ROWS], [self.bias[b + 1]; 2 * ROWS]];
        self.add_eight_rows_two_blocks(x, w0, w1, &mut acc);
        let [acc0, acc1] = acc;
        self.emit_rows::<{ 2 * ROWS }, TANH>(acc0, r, b, out);
        self.emit_rows::<{ 2 * ROWS }, TANH>(acc1, r, b + 1, out);
    }

    /// Adds to the sums of two output blocks (`acc`, one vector per row each) the products of
    /// the eight rows `x` with those blocks' weights `u` and `v` (`[x.len()][16]` each); the
    /// rows are walked by zipped iterators, with no index checks.
    #[inline(always)]
    fn add_eight_rows_two_blocks(
        &self,
        x: [&[f32]; 2 * ROWS],
        u: &[f32],
        v: &[f32],
        acc: &mut [[S::f32s; 2 * ROWS]; 2],
    ) {
        let simd = self.simd;
        let low = x[0].iter().zip(x[1]).zip(x[2].iter().zip(x[3]));
        let high = x[4].iter().zip(x[5]).zip(x[6].iter().zip(x[7]));
        let weights = u.chunks_exact(WIDEST).zip(v.chunks_exact(WIDEST));
        for ((((&x0, &x1), (&x2, &x3)), ((&x4, &x5), (&x6, &x7))), (u, v)) in
            low.zip(high).zip(weights)
        {
            let (u, _) = S::as_simd_f32s(u);
            let (v, _) = S::as_simd_f32s(v);
            for (t, xi) in [x0, x1, x2, x3, x4, x5, x6, x7].into_iter().enumerate() {
                let xi = simd.splat_f32s(xi);
                acc[0][t] = simd.mul_add_e_f32s(xi, u[0], acc[0][t]);
                acc[1][t] = simd.mul_add_e_f32s(xi, v[0], acc[1][t]);
            }
        }
    }

    /// The epilogue and stores of output vector `v` of the `R` rows from `r`, with one decision
    /// per tile instead of one per row: with few inputs per output (8 or 16 channels) the
    /// per-row branches cost more than the multiply-adds. `TANH` (the product's activation is
    /// tanh, element by element through memory) is a constant, so that the other products'
    /// sums stay in registers.
    #[inline(always)]
    fn emit_rows<const R: usize, const TANH: bool>(
        &self,
        mut acc: [S::f32s; R],
        r: usize,
        v: usize,
        out: &mut [f32],
    ) {
        let simd = self.simd;
        let cout = self.m.cout;
        let c0 = v * self.lanes;
        if c0 >= cout {
            return;
        }
        let len = (cout - c0).min(self.lanes);
        let e = &self.epilogue;
        activate_all(simd, e.act, &mut acc);
        if TANH {
            for a in &mut acc {
                let mut lanes = [0f32; WIDEST];
                store(simd, &mut lanes[..self.lanes], *a);
                lanes.iter_mut().for_each(|x| *x = x.tanh());
                *a = load(simd, &lanes[..self.lanes]);
            }
        }
        if let Some((res, act)) = e.residual {
            for (t, a) in acc.iter_mut().enumerate() {
                *a = simd.add_f32s(*a, load(simd, &res[(r + t) * cout + c0..][..len]));
            }
            activate_all(simd, act, &mut acc);
        }
        if let Some(slopes) = self.prelu {
            let zero = simd.splat_f32s(0.0);
            let s = slopes[v];
            for a in &mut acc {
                *a = simd.mul_add_e_f32s(s, simd.min_f32s(*a, zero), simd.max_f32s(*a, zero));
            }
        }
        for (t, &value) in acc.iter().enumerate() {
            store(simd, &mut out[(r + t) * cout + c0..][..len], value);
        }
    }
}

/// Loads `s` (one vector long, or shorter at the end of a row) into a vector: a plain load
/// when it is whole (`pulp`'s partial loads are masked, and slower).
#[inline(always)]
pub(crate) fn load<S: Simd>(simd: S, s: &[f32]) -> S::f32s {
    match S::as_simd_f32s(s) {
        ([v], []) => *v,
        _ => simd.partial_load_f32s(s),
    }
}

/// Stores `v` into `s` (one vector long, or shorter), as [`load`].
#[inline(always)]
pub(crate) fn store<S: Simd>(simd: S, s: &mut [f32], v: S::f32s) {
    match S::as_mut_simd_f32s(s) {
        ([d], []) => *d = v,
        _ => simd.partial_store_f32s(s, v),
    }
}

/// [`activate`] on every vector of `x`, the activation matched once.
#[inline(always)]
fn activate_all<S: Simd, const R: usize>(simd: S, act: Activation, x: &mut [S::f32s; R]) {
    match act {
        Activation::None | Activation::Tanh => {}
        Activation::Relu => x
            .iter_mut()
            .for_each(|v| *v = activate(simd, Activation::Relu, *v)),
        Activation::ReluN1To1 => x
            .iter_mut()
            .for_each(|v| *v = activate(simd, Activation::ReluN1To1, *v)),
        Activation::Relu6 => x
            .iter_mut()
            .for_each(|v| *v = activate(simd, Activation::Relu6, *v)),
    }
}

/// The fused activation on a vector (tanh is left to the caller, element by element).
#[inline(always)]
pub(crate) fn activate<S: Simd>(simd: S, act: Activation, x: S::f32s) -> S::f32s {
    match act {
        Activation::None | Activation::Tanh => x,
        Activation::Relu => simd.max_f32s(x, simd.splat_f32s(0.0)),
        Activation::ReluN1To1 => simd.min_f32s(
            simd.max_f32s(x, simd.splat_f32s(-1.0)),
            simd.splat_f32s(1.0),
        ),
        Activation::Relu6 => {
            simd.min_f32s(simd.max_f32s(x, simd.splat_f32s(0.0)), simd.splat_f32s(6.0))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference(
        a: &[f32],
        rows: usize,
        w: &[f32],
        k: usize,
        cout: usize,
        bias: &[f32],
        act: Activation,
    ) -> Vec<f32> {
        let mut out = vec![0.0; rows * cout];
        for r in 0..rows {
            for c in 0..cout {
                let mut s = bias[c] as f64;
                for i in 0..k {
                    s += a[r * k + i] as f64 * w[i * cout + c] as f64;
                }
                out[r * cout + c] = act.apply(s as f32);
            }
        }
        out
    }

    /// The dispatched kernel and its plain scalar version against a double-precision product,
    /// over shapes that leave partial tiles of rows and of channels.
    #[test]
    fn matmul_matches_the_plain_product() {
        let acts = [
            Activation::None,
            Activation::Relu,
            Activation::Relu6,
            Activation::ReluN1To1,
            Activation::Tanh,
        ];
        for (case, &(rows, k, cout)) in [
            (1, 1, 1),
            (7, 3, 5),
            (9, 16, 24),
            (13, 27, 40),
            (64, 32, 17),
            (5, 130, 33),
            (21, 16, 8),
            (11, 8, 16),
        ]
        .iter()
        .enumerate()
        {
            let value =
                |i: usize, s: usize| (((i * 7919 + s * 104_729) % 2000) as f32 / 1000.0) - 1.0;
            let a: Vec<f32> = (0..rows * k).map(|i| value(i, 1)).collect();
            let w: Vec<f32> = (0..k * cout).map(|i| value(i, 2) * 0.3).collect();
            let bias: Vec<f32> = (0..cout).map(|i| value(i, 3)).collect();
            let act = acts[case % acts.len()];
            let m = PackedMatrix::new(&w, k, cout, &bias);
            let want = reference(&a, rows, &w, k, cout, &bias, act);
            // With and without the residual and PRELU epilogue.
            let residual: Vec<f32> = (0..rows * cout).map(|i| value(i, 4)).collect();
            let mut slopes: Vec<f32> = (0..cout).map(|i| 0.1 + value(i, 5).abs() * 0.2).collect();
            let want_fused: Vec<f32> = want
                .iter()
                .zip(&residual)
                .enumerate()
                .map(|(i, (&y, &r))| {
                    let z = y + r;
                    if z >= 0.0 { z } else { z * slopes[i % cout] }
                })
                .collect();
            slopes.resize(m.padded, 0.0);
            let fused = Epilogue {
                act,
                residual: Some((&residual, Activation::None)),
                prelu: Some(&slopes),
            };
            let mut fast = vec![f32::NAN; rows * cout];
            matmul(&a, rows, &m, Epilogue::act(act), &mut fast);
            let mut fast_fused = vec![f32::NAN; rows * cout];
            matmul(&a, rows, &m, fused, &mut fast_fused);
            // The same rows gathered from a wider layout: three values between rows.
            let stride = k + 3;
            let mut x = vec![f32::NAN; rows * stride + 1];
            for r in 0..rows {
                x[1 + r * stride..][..k].copy_from_slice(&a[r * k..][..k]);
            }
            let starts: Vec<usize> = (0..rows).map(|r| 1 + r * stride).collect();
            // Split into runs of at most 5, as a kernel's rows would be.
            let segments: Vec<(usize, usize)> =
                (0..k).step_by(5).map(|o| (o, 5.min(k - o))).collect();
            let mut gathered = vec![f32::NAN; rows * cout];
            matmul_gathered(&x, &starts, &segments, &m, fused, &mut gathered);
            assert_eq!(gathered, fast_fused, "case {case}: gathered rows");
            let mut scalar = vec![f32::NAN; rows * cout];
            MatMul {
                a: Rows::Dense(&a),
                rows,
                m: &m,
                epilogue: Epilogue::act(act),
                out: &mut scalar,
            }
            .with_simd(pulp::Scalar::new());
            for (i, &r) in want.iter().enumerate() {
                let tol = 1e-5 * (k as f32).sqrt().max(1.0);
                assert!(
                    (fast[i] - r).abs() <= tol,
                    "case {case} [{i}]: {} vs {r}",
                    fast[i]
                );
                assert!(
                    (scalar[i] - r).abs() <= tol,
                    "case {case} [{i}] scalar: {} vs {r}",
                    scalar[i]
                );
                let f = want_fused[i];
                assert!(
                    (fast_fused[i] - f).abs() <= 2.0 * tol,
                    "case {case} [{i}] fused: {} vs {f}",
                    fast_fused[i]
                );
            }
        }
    }
}
