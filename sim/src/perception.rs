//! How the state reaches the agent. [`ExactPerception`] passes the true relative state
//! through; the paper's Landing Vision System (section IV: camera, detector, depth CNN,
//! velocity estimator) implements [`Perception`] in the crate `landing-vision`. Nothing
//! downstream may assume the observation is exact: rewards and outcomes are
//! always computed from the truth inside the environment.

use crate::config::{ConfigError, SimConfig};
use crate::env::{Observation, StepInfo};
use crate::reward::RewardConfig;

/// The true relative state of the UAV with respect to the LP centre, world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RelativeState {
    pub dx_m: f32,
    pub dy_m: f32,
    /// Height of the UAV's centre above the LP's top surface.
    pub dz_m: f32,
    pub dvx_mps: f32,
    pub dvy_mps: f32,
    /// The LP's own horizontal velocity (world frame).
    pub lp_velocity_mps: [f32; 2],
}

impl RelativeState {
    pub fn horizontal_distance_m(&self) -> f32 {
        crate::fmath::hypot2(self.dx_m, self.dy_m)
    }
    pub fn horizontal_speed_mps(&self) -> f32 {
        crate::fmath::hypot2(self.dvx_mps, self.dvy_mps)
    }
}

/// Where the agent's state comes from: the simulator's truth, or the Landing Vision
/// System (camera, detector, depth estimator, velocity estimator; crate `landing-vision`).
/// Rewards and outcomes are computed from the truth either way.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum PerceptionMode {
    #[default]
    GroundTruth,
    Vision,
}

impl PerceptionMode {
    pub const ALL: [PerceptionMode; 2] = [PerceptionMode::GroundTruth, PerceptionMode::Vision];
    pub fn as_str(self) -> &'static str {
        match self {
            PerceptionMode::GroundTruth => "ground-truth",
            PerceptionMode::Vision => "vision",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.as_str() == s)
    }
}

impl std::fmt::Display for PerceptionMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What a perception saw in its last observation, for views and reports: the camera
/// frame, the detected box and the estimated state beside the truth.
#[derive(Clone, Debug, PartialEq)]
pub struct PerceptionSnapshot {
    pub frame: crate::camera::Frame,
    /// The detector's box, `None` when it found nothing.
    pub detection_px: Option<crate::camera::PixelBox>,
    pub detection_confidence: f32,
    /// The state estimate handed to the agent.
    pub estimate: RelativeState,
    /// True while the LP is not detected and the estimate is predicted.
    pub track_lost: bool,
}

pub trait Perception: Send {
    /// Called at the start of each episode with the episode's seed.
    fn reset(&mut self, _seed: u64) {}
    /// Turns what happened (the true poses in `info`) into what the agent sees.
    fn observe(&mut self, info: &StepInfo, reward: &RewardConfig) -> Observation;
    /// The last observation's camera frame and estimates, if it has any.
    fn snapshot(&self) -> Option<&PerceptionSnapshot> {
        None
    }
    /// A short name for reports ("ground-truth", "vision", ...).
    fn name(&self) -> &'static str;
}

/// Builds the perception of each test condition (a condition may change the camera's
/// scene, e.g. the UGV's path), so evaluations can run with any perception.
pub trait MakePerception: Sync {
    fn make(&self, sim: &SimConfig) -> Result<Box<dyn Perception>, ConfigError>;
    fn mode(&self) -> PerceptionMode;
}

/// [`MakePerception`] for the exact state.
#[derive(Clone, Copy, Debug, Default)]
pub struct GroundTruth;

impl MakePerception for GroundTruth {
    fn make(&self, _sim: &SimConfig) -> Result<Box<dyn Perception>, ConfigError> {
        Ok(Box::new(ExactPerception))
    }
    fn mode(&self) -> PerceptionMode {
        PerceptionMode::GroundTruth
    }
}

/// The true relative state, as an observation (D_t from the true distance).
#[derive(Clone, Copy, Debug, Default)]
pub struct ExactPerception;

impl Perception for ExactPerception {
    fn observe(&mut self, info: &StepInfo, reward: &RewardConfig) -> Observation {
        let t = &info.truth;
        let d_t = reward.warning_indicator(t.horizontal_distance_m());
        Observation {
            values: [t.dx_m, t.dy_m, t.dz_m, t.dvx_mps, t.dvy_mps, d_t],
            lp_velocity_mps: t.lp_velocity_mps,
        }
    }
    fn name(&self) -> &'static str {
        "ground-truth"
    }
}

/// Another perception's observation as it was `delay_steps` control steps ago: a sensor
/// and estimator latency (at 20 Hz, 3 steps are 150 ms). Until that many steps have
/// passed, the first observation of the episode is repeated. The LP velocity is delayed
/// with the rest.
pub struct DelayedPerception {
    inner: Box<dyn Perception>,
    delay_steps: usize,
    /// The last `delay_steps + 1` observations, oldest first.
    recent: std::collections::VecDeque<Observation>,
}

impl DelayedPerception {
    pub fn new(inner: Box<dyn Perception>, delay_steps: u32) -> Self {
        let delay_steps = delay_steps as usize;
        Self {
            inner,
            delay_steps,
            recent: std::collections::VecDeque::with_capacity(delay_steps + 1),
        }
    }
}

impl Perception for DelayedPerception {
    fn reset(&mut self, seed: u64) {
        self.inner.reset(seed);
        self.recent.clear();
    }

    fn observe(&mut self, info: &StepInfo, reward: &RewardConfig) -> Observation {
        let now = self.inner.observe(info, reward);
        if self.recent.len() == self.delay_steps + 1 {
            self.recent.pop_front();
        }
        self.recent.push_back(now);
        *self.recent.front().expect("just pushed")
    }
    fn snapshot(&self) -> Option<&PerceptionSnapshot> {
        self.inner.snapshot()
    }
    fn name(&self) -> &'static str {
        self.inner.name()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(dx_m: f32) -> StepInfo {
        let mut env = crate::env::LandingEnv::new(SimConfig::default()).unwrap();
        env.reset(0);
        let mut info = env.info();
        info.truth = RelativeState { dx_m, ..Default::default() };
        info
    }

    #[test]
    fn a_delayed_perception_returns_the_state_of_n_steps_ago() {
        let reward = RewardConfig::default();
        let mut p = DelayedPerception::new(Box::new(ExactPerception), 2);
        p.reset(0);
        let seen: Vec<f32> = (0..5).map(|i| p.observe(&at(i as f32), &reward).values[0]).collect();
        assert_eq!(seen, [0.0, 0.0, 0.0, 1.0, 2.0]);
        p.reset(1);
        assert_eq!(p.observe(&at(9.0), &reward).values[0], 9.0);
        let mut none = DelayedPerception::new(Box::new(ExactPerception), 0);
        assert_eq!(none.observe(&at(4.0), &reward).values[0], 4.0);
        assert_eq!(none.observe(&at(5.0), &reward).values[0], 5.0);
    }
}
