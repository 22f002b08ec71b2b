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
