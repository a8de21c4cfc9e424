//! The dense-layer kernel of inference.
//!
//! A layer is stored transposed (`wt[k][o]`, input-major) with its output width padded to a
//! multiple of [`LANES`] with zero columns, and zero bias there, so a padded unit is always 0
//! and the next layer's rows for it are zero too. The kernel computes a tile of `S` samples by
//! `C * LANES` outputs in registers: for every input `k` it loads `C * LANES` weights once and
//! multiply-adds them into each sample's accumulators. Written with fixed-size arrays so the
//! compiler vectorises the lanes with the baseline instruction set (SSE2 on x86-64, NEON on
//! aarch64), without `unsafe` or intrinsics.

/// Vector lanes of a tile column: 8 `f32` (two SSE or NEON registers, one AVX register).
pub(crate) const LANES: usize = 8;

/// `n` rounded up to a multiple of [`LANES`].
pub(crate) const fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// One dense layer in the inference layout.
#[derive(Debug, Clone)]
pub(crate) struct PackedLayer {
    /// Rows of `wt`: the layer's input width as laid out at run time (the previous layer's
    /// padded width, or the true input count for the first layer).
    pub rows: usize,
    /// Padded output width (a multiple of [`LANES`]).
    pub width: usize,
    /// Transposed weights, `rows * width`, zero in padded rows and columns.
    pub wt: Vec<f32>,
    /// Bias, `width`, zero in padded columns.
    pub bias: Vec<f32>,
    /// Whether the layer applies ReLU.
    pub relu: bool,
}

impl PackedLayer {
    /// Packs a `[outputs, inputs]` row-major weight matrix whose inputs are laid out with
    /// `rows >= inputs` values per sample.
    pub fn pack(weight: &[f32], bias: &[f32], inputs: usize, rows: usize, relu: bool) -> Self {
        let outputs = bias.len();
        debug_assert_eq!(weight.len(), outputs * inputs);
        let width = padded(outputs);
        let mut wt = vec![0.0; rows * width];
        for o in 0..outputs {
            for k in 0..inputs {
                wt[k * width + o] = weight[o * inputs + k];
            }
        }
        let mut b = vec![0.0; width];
        b[..outputs].copy_from_slice(bias);
        Self {
            rows,
            width,
            wt,
            bias: b,
            relu,
        }
    }

    /// `y[s] = act(bias + x[s] * W^T)` for `n` samples; `x` holds `rows` values per sample and
    /// `y` holds `width`. Tiles of `S` samples by `C` columns of [`LANES`], with one-sample and
    /// one-column tiles for the remainders.
    #[inline]
    pub fn forward<const S: usize, const C: usize>(&self, x: &[f32], n: usize, y: &mut [f32]) {
        debug_assert!(x.len() >= n * self.rows && y.len() >= n * self.width);
        let mut s = 0;
        while s + S <= n {
            self.columns::<S, C>(x, s, y);
            s += S;
        }
        while s < n {
            self.columns::<1, C>(x, s, y);
            s += 1;
        }
    }

    #[inline(always)]
    fn columns<const S: usize, const C: usize>(&self, x: &[f32], s0: usize, y: &mut [f32]) {
        let mut o = 0;
        while o + C * LANES <= self.width {
            self.tile::<S, C>(x, s0, o, y);
            o += C * LANES;
        }
        while o < self.width {
            self.tile::<S, 1>(x, s0, o, y);
            o += LANES;
        }
    }

    /// Samples `s0..s0 + S`, outputs `o0..o0 + C * LANES`.
    #[inline(always)]
    fn tile<const S: usize, const C: usize>(&self, x: &[f32], s0: usize, o0: usize, y: &mut [f32]) {
        let rows = self.rows;
        let xs: [&[f32]; S] = std::array::from_fn(|s| &x[(s0 + s) * rows..][..rows]);
        let mut acc = [[[0f32; LANES]; C]; S];
        for a in acc.iter_mut() {
            for (c, col) in a.iter_mut().enumerate() {
                col.copy_from_slice(&self.bias[o0 + c * LANES..][..LANES]);
            }
        }
        for (k, w_row) in self.wt.chunks_exact(self.width).enumerate() {
            let w = &w_row[o0..][..C * LANES];
            for s in 0..S {
                let xk = xs[s][k];
                for c in 0..C {
                    for l in 0..LANES {
                        acc[s][c][l] += xk * w[c * LANES + l];
                    }
                }
            }
        }
        for (s, a) in acc.iter().enumerate() {
            let out = &mut y[(s0 + s) * self.width + o0..][..C * LANES];
            for c in 0..C {
                for l in 0..LANES {
                    let v = a[c][l];
                    // Not `v.max(0.0)`, which turns a NaN (an overflow upstream) into 0.
                    out[c * LANES + l] = if self.relu && v < 0.0 { 0.0 } else { v };
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tiled kernel equals the textbook loop for every tile shape and remainder.
    #[test]
    fn tiles_equal_the_plain_loop() {
        let (inputs, outputs, n) = (13, 21, 7);
        let weight: Vec<f32> = (0..inputs * outputs)
            .map(|i| ((i * 37 % 19) as f32 - 9.0) * 0.1)
            .collect();
        let bias: Vec<f32> = (0..outputs).map(|o| o as f32 * 0.05 - 0.5).collect();
        let x: Vec<f32> = (0..n * inputs)
            .map(|i| ((i * 11 % 7) as f32 - 3.0) * 0.3)
            .collect();
        let layer = PackedLayer::pack(&weight, &bias, inputs, inputs, true);
        let mut y = vec![f32::NAN; n * layer.width];
        layer.forward::<4, 2>(&x, n, &mut y);
        let mut y1 = vec![f32::NAN; n * layer.width];
        layer.forward::<1, 4>(&x, n, &mut y1);
        for s in 0..n {
            for o in 0..layer.width {
                let want = if o < outputs {
                    let z = bias[o]
                        + (0..inputs)
                            .map(|k| weight[o * inputs + k] * x[s * inputs + k])
                            .sum::<f32>();
                    z.max(0.0)
                } else {
                    0.0
                };
                assert!((y[s * layer.width + o] - want).abs() < 1e-5);
                assert!((y1[s * layer.width + o] - want).abs() < 1e-5);
            }
        }
    }
}
