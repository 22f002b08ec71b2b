//! How the state reaches the agent. The paper's Landing Vision System (section
//! IV: camera, detector, depth CNN, velocity estimator) plugs in here; for now
//! [`ExactPerception`] passes the true relative state through. Nothing
//! downstream may assume the observation is exact: rewards and outcomes are
//! always computed from the truth inside the environment.

use crate::env::Observation;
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

pub trait Perception: Send {
    /// Called at the start of each episode with the episode's seed.
    fn reset(&mut self, _seed: u64) {}
    /// Turns the truth into what the agent sees.
    fn observe(&mut self, truth: &RelativeState, reward: &RewardConfig) -> Observation;
}

/// The true relative state, as an observation (D_t from the true distance).
#[derive(Clone, Copy, Debug, Default)]
pub struct ExactPerception;

impl Perception for ExactPerception {
    fn observe(&mut self, t: &RelativeState, reward: &RewardConfig) -> Observation {
        let d_t = reward.warning_indicator(t.horizontal_distance_m());
        Observation {
            values: [t.dx_m, t.dy_m, t.dz_m, t.dvx_mps, t.dvy_mps, d_t],
            lp_velocity_mps: t.lp_velocity_mps,
        }
    }
}

/// The true state as it was `delay_steps` control steps ago: a sensor and estimator
/// latency (at 20 Hz, 3 steps are 150 ms). Until that many steps have passed, the first
/// observation of the episode is repeated. The LP velocity is delayed with the rest.
#[derive(Clone, Debug)]
pub struct DelayedPerception {
    delay_steps: usize,
    /// The last `delay_steps + 1` observations, oldest first.
    recent: std::collections::VecDeque<Observation>,
}

impl DelayedPerception {
    pub fn new(delay_steps: u32) -> Self {
        let delay_steps = delay_steps as usize;
        Self { delay_steps, recent: std::collections::VecDeque::with_capacity(delay_steps + 1) }
    }
}

impl Perception for DelayedPerception {
    fn reset(&mut self, _seed: u64) {
        self.recent.clear();
    }

    fn observe(&mut self, truth: &RelativeState, reward: &RewardConfig) -> Observation {
        let now = ExactPerception.observe(truth, reward);
        if self.recent.len() == self.delay_steps + 1 {
            self.recent.pop_front();
        }
        self.recent.push_back(now);
        *self.recent.front().expect("just pushed")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(dx_m: f32) -> RelativeState {
        RelativeState { dx_m, ..Default::default() }
    }

    #[test]
    fn a_delayed_perception_returns_the_state_of_n_steps_ago() {
        let reward = RewardConfig::default();
        let mut p = DelayedPerception::new(2);
        p.reset(0);
        let seen: Vec<f32> = (0..5).map(|i| p.observe(&at(i as f32), &reward).values[0]).collect();
        assert_eq!(seen, [0.0, 0.0, 0.0, 1.0, 2.0]);
        p.reset(1);
        assert_eq!(p.observe(&at(9.0), &reward).values[0], 9.0);
        let mut none = DelayedPerception::new(0);
        assert_eq!(none.observe(&at(4.0), &reward).values[0], 4.0);
        assert_eq!(none.observe(&at(5.0), &reward).values[0], 5.0);
    }
}
