//! The ceiling `bench learn` measures its updates against: this core's f32 FMA peak, and
//! the matrix products of one TD3 update timed alone.
//!
//! Nearly all of a TD3 update's arithmetic is in its matrix products (Table I's layers;
//! the rest is element-wise passes and Adam over some 77,000 parameters). Timing those
//! products alone, with the dense layer's own `gemm` call (same shapes, same strides, one
//! thread) on hot operands, gives the rate that no update making these products with that
//! library can beat; the FMA peak, measured in the same minute, says how busy the machine
//! is and what fraction of the hardware an update uses. Printed, never asserted.

use std::hint::black_box;
use std::time::Instant;

use landing_learn::linear::product_into;
use landing_learn::nets::ACTION_DIM;
use landing_learn::{Td3Config, TrainConfig};

/// One product C[m x n] = A[m x k] B[k x n] as the dense layer computes it, and how
/// often one update makes it.
#[derive(Debug)]
struct Product {
    m: usize,
    n: usize,
    k: usize,
    /// A is the transpose of a row-major [k, m] block (x^T in dW = x^T g).
    lhs_transposed: bool,
    /// B is the transpose of a row-major [n, k] block (W^T in dx = g W^T).
    rhs_transposed: bool,
    per_update: f64,
}

impl Product {
    /// What makes two products the same call: sizes and operand layouts.
    fn call(&self) -> (usize, usize, usize, bool, bool) {
        (self.m, self.n, self.k, self.lhs_transposed, self.rhs_transposed)
    }
}

/// Floating-point operations of one update's `products` (2 per multiply-add).
fn flop(products: &[Product]) -> f64 {
    products.iter().map(|p| 2.0 * (p.m * p.n * p.k) as f64 * p.per_update).sum()
}

/// Forward products of a network with layer widths `dims` at batch `batch`.
fn forward(dims: &[usize], batch: usize, per_update: f64, out: &mut Vec<Product>) {
    for w in dims.windows(2) {
        out.push(Product {
            m: batch,
            n: w[1],
            k: w[0],
            lhs_transposed: false,
            rhs_transposed: false,
            per_update,
        });
    }
}

/// Backward products: dW = x^T g for every layer when `weights`, dx = g W^T for every
/// layer but the first unless `input` (the first layer's input needs no gradient).
fn backward(
    dims: &[usize],
    batch: usize,
    weights: bool,
    input: bool,
    per_update: f64,
    out: &mut Vec<Product>,
) {
    for (i, w) in dims.windows(2).enumerate() {
        if weights {
            out.push(Product {
                m: w[0],
                n: w[1],
                k: batch,
                lhs_transposed: true,
                rhs_transposed: false,
                per_update,
            });
        }
        if i > 0 || input {
            out.push(Product {
                m: batch,
                n: w[0],
                k: w[1],
                lhs_transposed: false,
                rhs_transposed: true,
                per_update,
            });
        }
    }
}

/// The products of one update (`Learner::update`): the targets (target actor, both target
/// critics), both critics forward and backward to their weights, and every
/// `policy_delay`-th update the actor's step, which differentiates Q1 with respect to the
/// action only (the critic's weights get no gradient there).
fn update_products(td3: &Td3Config, input_dim: usize, batch: usize) -> Vec<Product> {
    let actor = [input_dim, td3.actor_hidden[0], td3.actor_hidden[1], ACTION_DIM];
    let critic = [input_dim + ACTION_DIM, td3.critic_hidden[0], td3.critic_hidden[1], 1];
    let actor_share = 1.0 / td3.policy_delay.max(1) as f64;
    let mut p = Vec::new();
    forward(&actor, batch, 1.0, &mut p);
    forward(&critic, batch, 4.0, &mut p);
    backward(&critic, batch, true, false, 2.0, &mut p);
    forward(&actor, batch, actor_share, &mut p);
    forward(&critic, batch, actor_share, &mut p);
    backward(&critic, batch, false, true, actor_share, &mut p);
    backward(&actor, batch, true, false, actor_share, &mut p);
    // The same shape and layout may come from several places: time each once.
    let mut merged: Vec<Product> = Vec::new();
    for q in p {
        match merged.iter_mut().find(|r| r.call() == q.call()) {
            Some(r) => r.per_update += q.per_update,
            None => merged.push(q),
        }
    }
    merged
}

/// Seconds per call of `p` with the dense layer's own product
/// ([`landing_learn::linear::product_into`]): the best of three runs of at least 20 ms each.
fn seconds_per_product(p: &Product) -> f64 {
    let a: Vec<f32> = (0..p.m * p.k).map(|i| (i % 7) as f32 * 0.1 - 0.3).collect();
    let b: Vec<f32> = (0..p.k * p.n).map(|i| (i % 5) as f32 * 0.1 - 0.2).collect();
    let mut c = Vec::with_capacity(p.m * p.n);
    // (row stride, column stride) of each operand's view: row-major, or the transpose of one.
    let a_strides = if p.lhs_transposed { [1, p.m as isize] } else { [p.k as isize, 1] };
    let b_strides = if p.rhs_transposed { [1, p.k as isize] } else { [p.n as isize, 1] };
    let mut call = || product_into(&mut c, [p.m, p.n, p.k], &a, a_strides, &b, b_strides);
    call();
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let start = Instant::now();
        let mut calls = 0u32;
        while start.elapsed().as_secs_f64() < 0.02 {
            call();
            calls += 1;
        }
        best = best.min(start.elapsed().as_secs_f64() / calls as f64);
    }
    black_box(&c);
    best
}

/// Lanes of independent multiply-adds in [`fma_peak_gflops`]'s loop: 12 AVX-512 registers,
/// enough to cover the FMA units' latency on current x86 cores.
const PEAK_LANES: usize = 12 * 16;

#[inline(always)]
fn fma_loop(acc: &mut [f32; PEAK_LANES], iterations: u64) {
    let (b, c) = (black_box(0.999_999f32), black_box(1e-7f32));
    // A local copy, so that the accumulators stay in registers across iterations.
    let mut lanes = *acc;
    for _ in 0..iterations {
        for x in lanes.iter_mut() {
            *x = x.mul_add(b, c);
        }
    }
    *acc = lanes;
}

/// [`fma_loop`] compiled for AVX-512 with FMA.
///
/// # Safety
/// The CPU has AVX-512F and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
unsafe fn fma_loop_avx512(acc: &mut [f32; PEAK_LANES], iterations: u64) {
    fma_loop(acc, iterations)
}

/// [`fma_loop`] compiled for AVX2 with FMA.
///
/// # Safety
/// The CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_loop_avx2(acc: &mut [f32; PEAK_LANES], iterations: u64) {
    fma_loop(acc, iterations)
}

fn fma_loop_best(acc: &mut [f32; PEAK_LANES], iterations: u64) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has AVX-512F and FMA.
            return unsafe { fma_loop_avx512(acc, iterations) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has AVX2 and FMA.
            return unsafe { fma_loop_avx2(acc, iterations) };
        }
    }
    fma_loop(acc, iterations)
}

/// This core's f32 multiply-add rate in GFLOP/s (2 FLOP per multiply-add): the best of
/// three runs of about 50 ms.
fn fma_peak_gflops() -> f64 {
    let mut acc = [0.5f32; PEAK_LANES];
    let iterations = 200_000;
    fma_loop_best(&mut acc, iterations / 10); // warm-up, and the clock up
    let mut best = 0.0f64;
    for _ in 0..3 {
        let start = Instant::now();
        fma_loop_best(&mut acc, iterations);
        let s = start.elapsed().as_secs_f64();
        best = best.max((iterations * PEAK_LANES as u64 * 2) as f64 / s / 1e9);
    }
    black_box(&acc);
    best
}

/// What one update's products cost alone at one batch size.
pub struct ProductsAlone {
    /// Floating-point operations of one update's products.
    pub flop: f64,
    /// Their time alone, seconds per update.
    pub seconds: f64,
}

/// The products of one update of the learner `cfg` describes (its networks, observation and
/// batch size), timed alone.
pub fn products_alone(cfg: &TrainConfig) -> ProductsAlone {
    let products = update_products(&cfg.td3, cfg.observation.input_dim(), cfg.td3.batch_size);
    let seconds = products.iter().map(|p| seconds_per_product(p) * p.per_update).sum();
    ProductsAlone { flop: flop(&products), seconds }
}

/// Prints the core's FMA peak; returns it in GFLOP/s.
pub fn print_peak() -> f64 {
    let peak = fma_peak_gflops();
    println!("  this core's f32 FMA peak: {peak:.0} GFLOP/s (measured now)");
    peak
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The products of one Table I update at batch 256: the FLOP count worked out by hand
    /// (per sample: target actor 12,375 + four critic forwards 4 x 31,950 + two critic
    /// backwards 2 x (31,950 + 30,150) + half an actor step (12,375 + 31,950 + 31,950 +
    /// 23,850) multiply-adds).
    #[test]
    fn one_update_has_the_products_worked_out_by_hand() {
        let td3 = Td3Config::default();
        let products = update_products(&td3, 6, 256);
        let per_sample_macs = 12_375.0
            + 4.0 * 31_950.0
            + 2.0 * (31_950.0 + 30_150.0)
            + 0.5 * (12_375.0 + 31_950.0 + 31_950.0 + 23_850.0);
        assert_eq!(flop(&products), 2.0 * 256.0 * per_sample_macs);
        // The critics' middle layer forward: target x2, online x2, the actor step's half.
        let middle = products.iter().find(|p| p.call() == (256, 150, 200, false, false));
        assert_eq!(middle.map(|p| p.per_update), Some(4.5));
    }
}
