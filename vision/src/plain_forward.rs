//! Plain-Rust forward passes of the two trained networks for one frame: inference copies
//! the trained weights into these direct loops (only `+` and `*`, in a fixed order), so a
//! frame's result does not depend on which gemm kernel burn picks for the CPU (decision
//! 0037); training stays in burn, and tests check the two agree.

use burn::nn::conv::Conv2d;
use burn::nn::Linear;

use crate::checkpoint::values;

/// A 2-D convolution over one `[channels][h][w]` image, with its bias.
#[derive(Clone, Debug)]
pub struct ConvLayer {
    /// `[out][in][k][k]`.
    weight: Vec<f32>,
    bias: Vec<f32>,
    c_in: usize,
    c_out: usize,
    kernel_px: usize,
    stride_px: usize,
    padding_px: usize,
}

impl ConvLayer {
    pub fn from_burn(c: &Conv2d, padding_px: usize) -> Self {
        let [c_out, c_in, k, _] = c.weight.val().dims();
        Self {
            weight: values(c.weight.val()),
            bias: c.bias.as_ref().map_or(vec![0.0; c_out], |b| values(b.val())),
            c_in,
            c_out,
            kernel_px: k,
            stride_px: c.stride[0],
            padding_px,
        }
    }

    /// `x` is `[c_in][h][w]`; writes `[c_out][oh][ow]` into `out` (ReLU'd when asked)
    /// and returns `(oh, ow)`. Each output position's input patch is gathered once
    /// (zeros outside the image), then every channel is one contiguous dot product
    /// with it, which the compiler vectorises.
    pub fn forward(
        &self,
        x: &[f32],
        h: usize,
        w: usize,
        relu: bool,
        out: &mut Vec<f32>,
    ) -> (usize, usize) {
        let (k, s, p) = (self.kernel_px, self.stride_px, self.padding_px);
        let oh = (h + 2 * p - k) / s + 1;
        let ow = (w + 2 * p - k) / s + 1;
        let patch_len = self.c_in * k * k;
        let mut patch = vec![0.0f32; patch_len];
        out.clear();
        out.resize(self.c_out * oh * ow, 0.0);
        for oy in 0..oh {
            for ox in 0..ow {
                let mut i = 0;
                for ic in 0..self.c_in {
                    for ky in 0..k {
                        let iy = (oy * s + ky) as isize - p as isize;
                        for kx in 0..k {
                            let ix = (ox * s + kx) as isize - p as isize;
                            patch[i] =
                                if iy >= 0 && ix >= 0 && (iy as usize) < h && (ix as usize) < w {
                                    x[(ic * h + iy as usize) * w + ix as usize]
                                } else {
                                    0.0
                                };
                            i += 1;
                        }
                    }
                }
                for oc in 0..self.c_out {
                    let wrow = &self.weight[oc * patch_len..(oc + 1) * patch_len];
                    let v = self.bias[oc] + dot(wrow, &patch);
                    out[(oc * oh + oy) * ow + ox] = if relu { v.max(0.0) } else { v };
                }
            }
        }
        (oh, ow)
    }
}

/// A dot product in eight independent lanes (so that it vectorises without
/// reassociating a single running sum).
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for j in 0..8 {
            acc[j] += x[j] * y[j];
        }
    }
    let mut sum = acc.iter().sum::<f32>();
    for (x, y) in ra.iter().zip(rb) {
        sum += x * y;
    }
    sum
}

/// 2x2 max pooling of `[c][h][w]` (floor), into `out`; returns `(h / 2, w / 2)`.
pub fn max_pool_2x2(x: &[f32], c: usize, h: usize, w: usize, out: &mut Vec<f32>) -> (usize, usize) {
    let (oh, ow) = (h / 2, w / 2);
    out.clear();
    for ch in 0..c {
        let xi = &x[ch * h * w..];
        for oy in 0..oh {
            for ox in 0..ow {
                let (a, b) = (xi[2 * oy * w + 2 * ox], xi[2 * oy * w + 2 * ox + 1]);
                let (c2, d) = (xi[(2 * oy + 1) * w + 2 * ox], xi[(2 * oy + 1) * w + 2 * ox + 1]);
                out.push(a.max(b).max(c2.max(d)));
            }
        }
    }
    (oh, ow)
}

/// A dense layer `y = x W + b` (burn's layout: `W` is `[in][out]`).
#[derive(Clone, Debug)]
pub struct DenseLayer {
    weight: Vec<f32>,
    bias: Vec<f32>,
    d_out: usize,
}

impl DenseLayer {
    pub fn from_burn(l: &Linear) -> Self {
        let [_, d_out] = l.weight.val().dims();
        Self {
            weight: values(l.weight.val()),
            bias: l.bias.as_ref().map_or(vec![0.0; d_out], |b| values(b.val())),
            d_out,
        }
    }
    pub fn forward(&self, x: &[f32], out: &mut Vec<f32>) {
        out.clear();
        out.extend_from_slice(&self.bias);
        for (i, &xi) in x.iter().enumerate() {
            let row = &self.weight[i * self.d_out..(i + 1) * self.d_out];
            for (o, wv) in out.iter_mut().zip(row) {
                *o += xi * wv;
            }
        }
    }
}
