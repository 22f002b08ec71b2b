//! Seeded random streams. Each subsystem draws from its own stream so that, e.g.,
//! turning wind off does not change the UGV's random trajectory.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A deterministic random stream with the few distributions the simulator needs.
#[derive(Clone, Debug)]
pub struct SimRng(ChaCha8Rng);

/// Stream identifiers: one per consumer of randomness.
#[derive(Clone, Copy, Debug)]
pub enum Stream {
    Start = 1,
    Trajectory = 2,
    Wind = 3,
    Perception = 4,
    Controller = 5,
    Camera = 6,
}

impl SimRng {
    pub fn new(seed: u64, stream: Stream) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream as u64);
        Self(rng)
    }
    pub fn from_seed_and_stream(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self(rng)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        if hi <= lo {
            return lo;
        }
        let u: f32 = self.0.random();
        lo + (hi - lo) * u
    }
    /// Standard normal by Box–Muller with libm, identical on every platform.
    pub fn normal(&mut self, mean: f32, std_dev: f32) -> f32 {
        let u1: f64 = 1.0 - self.0.random::<f64>(); // (0, 1]
        let u2: f64 = self.0.random::<f64>();
        let z = libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * core::f64::consts::PI * u2);
        mean + std_dev * z as f32
    }
    pub fn bernoulli(&mut self, p: f32) -> bool {
        self.uniform(0.0, 1.0) < p
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0.random()
    }
}

/// Mixes a base seed with indices into a new well-spread seed (splitmix64).
pub fn derive_seed(base: u64, salt: u64, index: u64) -> u64 {
    let mut z =
        base ^ salt.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
