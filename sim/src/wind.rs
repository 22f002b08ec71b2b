//! Wind (VI-A): a continuous Gaussian disturbance added to the UAV's commanded
//! velocity. It is a sequence of gusts; each lasts at most `max_gust_s`, has a
//! Gaussian amplitude clipped to `max_speed_mps`, and a raised-cosine envelope
//! so the disturbance is continuous in time. Calm gaps between gusts are
//! exponentially distributed.

use serde::{Deserialize, Serialize};

use crate::config::{check_range, ConfigError};
use crate::fmath;
use crate::rng::{SimRng, Stream};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindConfig {
    pub enabled: bool,
    /// Largest magnitude of the disturbance (VI-A: 0.4 m/s).
    pub max_speed_mps: f32,
    /// Per-axis standard deviation of a gust's amplitude before clipping.
    pub sigma_mps: f32,
    /// Gust durations are uniform in [min_gust_s, max_gust_s] (VI-A: at most 2 s).
    pub min_gust_s: f32,
    pub max_gust_s: f32,
    /// Mean of the calm gap between gusts.
    pub mean_calm_s: f32,
    /// Vertical amplitude relative to horizontal.
    pub vertical_scale: f32,
}

impl Default for WindConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            max_speed_mps: 0.4,
            sigma_mps: 0.25,
            min_gust_s: 0.3,
            max_gust_s: 2.0,
            mean_calm_s: 0.5,
            vertical_scale: 0.3,
        }
    }
}

impl WindConfig {
    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        check_range("wind.max_speed_mps", self.max_speed_mps, 0.0, 10.0)?;
        check_range("wind.sigma_mps", self.sigma_mps, 0.0, 10.0)?;
        check_range("wind.min_gust_s", self.min_gust_s, 0.01, 60.0)?;
        check_range("wind.max_gust_s", self.max_gust_s, self.min_gust_s, 60.0)?;
        check_range("wind.mean_calm_s", self.mean_calm_s, 0.0, 600.0)?;
        check_range("wind.vertical_scale", self.vertical_scale, 0.0, 1.0)
    }
}

/// The wind process of one episode.
#[derive(Clone, Debug)]
pub struct WindProcess {
    cfg: WindConfig,
    rng: SimRng,
    gust_start_s: f32,
    gust_duration_s: f32,
    amplitude_mps: [f32; 3],
}

impl WindProcess {
    pub fn new(cfg: &WindConfig, seed: u64) -> Self {
        let mut w = WindProcess {
            cfg: cfg.clone(),
            rng: SimRng::new(seed, Stream::Wind),
            gust_start_s: 0.0,
            gust_duration_s: 0.0,
            amplitude_mps: [0.0; 3],
        };
        w.draw_gust(0.0);
        w
    }

    fn draw_gust(&mut self, after_s: f32) {
        // exponential calm gap: -mean ln(u)
        let u = self.rng.uniform(1e-6, 1.0);
        let calm = -self.cfg.mean_calm_s * libm::logf(u);
        self.gust_start_s = after_s + calm;
        self.gust_duration_s = self.rng.uniform(self.cfg.min_gust_s, self.cfg.max_gust_s);
        let s = self.cfg.sigma_mps;
        let mut a = [
            self.rng.normal(0.0, s),
            self.rng.normal(0.0, s),
            self.rng.normal(0.0, s * self.cfg.vertical_scale),
        ];
        let norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        if norm > self.cfg.max_speed_mps && norm > 0.0 {
            let k = self.cfg.max_speed_mps / norm;
            a.iter_mut().for_each(|c| *c *= k);
        }
        self.amplitude_mps = a;
    }

    /// The disturbance at time `t_s`; call with non-decreasing times.
    pub fn sample(&mut self, t_s: f32) -> [f32; 3] {
        if !self.cfg.enabled {
            return [0.0; 3];
        }
        while t_s >= self.gust_start_s + self.gust_duration_s {
            let end = self.gust_start_s + self.gust_duration_s;
            self.draw_gust(end);
        }
        if t_s < self.gust_start_s {
            return [0.0; 3];
        }
        let phase = (t_s - self.gust_start_s) / self.gust_duration_s;
        let envelope = 0.5 * (1.0 - fmath::cos(2.0 * core::f32::consts::PI * phase));
        self.amplitude_mps.map(|a| a * envelope)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounded_continuous_and_gusty() {
        let mut w = WindProcess::new(&WindConfig::default(), 11);
        let mut prev = [0.0f32; 3];
        let mut max_norm: f32 = 0.0;
        let mut nonzero = 0;
        let dt = 0.005;
        for i in 0..20_000 {
            let v = w.sample(i as f32 * dt);
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            max_norm = max_norm.max(n);
            if n > 1e-3 {
                nonzero += 1;
            }
            let jump = ((v[0] - prev[0]).powi(2) + (v[1] - prev[1]).powi(2)).sqrt();
            assert!(jump < 0.02, "wind must be continuous, jumped {jump} at step {i}");
            prev = v;
        }
        assert!(max_norm <= 0.4 + 1e-5, "{max_norm}");
        assert!(max_norm > 0.1);
        assert!(nonzero > 5_000 && nonzero < 19_000, "{nonzero}");
    }

    #[test]
    fn disabled_is_zero() {
        let cfg = WindConfig { enabled: false, ..WindConfig::default() };
        let mut w = WindProcess::new(&cfg, 1);
        assert_eq!(w.sample(1.0), [0.0; 3]);
    }
}
