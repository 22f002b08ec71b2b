//! A hand-tuned, non-learned landing controller: the reference every learned
//! policy is compared with. It sees only the 6-D observation, like the agent.
//!
//! Horizontal: PD on relative position and velocity plus a feed-forward estimate
//! of the UGV's velocity (the UAV knows what it commanded; the observed relative
//! velocity gives the rest). Vertical: descend only while over the LP and slow,
//! faster when high, slower near the platform; climb back if it drifts off low.

use serde::{Deserialize, Serialize};

use crate::env::{Action, Observation};
use crate::evaluate::Controller;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PdConfig {
    pub kp_per_s: f32,
    pub kd: f32,
    /// Time constant of the UGV-velocity estimate.
    pub ff_tau_s: f32,
    /// Horizontal distance under which descent is allowed: gate_base_m + gate_per_m * dz.
    pub gate_base_m: f32,
    pub gate_per_m: f32,
    pub max_descent_mps: f32,
    pub min_descent_mps: f32,
    pub descent_per_m: f32,
    /// Relative speed above which the descent pauses.
    pub max_relative_speed_mps: f32,
    /// Control period the estimate integrates with (the env's control dt).
    pub dt_s: f32,
}

impl Default for PdConfig {
    fn default() -> Self {
        Self {
            kp_per_s: 1.2,
            kd: 0.35,
            ff_tau_s: 0.4,
            gate_base_m: 0.12,
            gate_per_m: 0.2,
            max_descent_mps: 0.9,
            min_descent_mps: 0.35,
            descent_per_m: 0.35,
            max_relative_speed_mps: 0.5,
            dt_s: 0.05,
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct PdLander {
    pub cfg: PdConfig,
    ugv_velocity_estimate_mps: [f32; 2],
    last_command_mps: [f32; 2],
    started: bool,
}

impl PdLander {
    pub fn new(cfg: PdConfig) -> Self {
        Self { cfg, ..Self::default() }
    }
    /// The default gains, integrating at the env's control period.
    pub fn for_env(env: &crate::LandingEnv) -> Self {
        Self::new(PdConfig { dt_s: env.control_dt_s(), ..PdConfig::default() })
    }
}

impl Controller for PdLander {
    fn reset(&mut self) {
        self.ugv_velocity_estimate_mps = [0.0; 2];
        self.last_command_mps = [0.0; 2];
        self.started = false;
    }

    fn act(&mut self, obs: &Observation) -> Action {
        // The UAV's velocity is approximated by its last command (the velocity loop tracks it).
        self.act_knowing_uav_velocity(obs, self.last_command_mps)
    }
}

impl PdLander {
    /// The PD law when the UAV's horizontal velocity is known some other way,
    /// e.g. an advisor that sees which command was actually executed.
    pub fn act_knowing_uav_velocity(
        &mut self,
        obs: &Observation,
        uav_velocity_mps: [f32; 2],
    ) -> Action {
        let c = &self.cfg;
        let [dx, dy, dz, dvx, dvy, _] = obs.values;
        // UGV velocity = UAV velocity - relative velocity.
        let raw = [uav_velocity_mps[0] - dvx, uav_velocity_mps[1] - dvy];
        if self.started {
            let k = c.dt_s / (c.ff_tau_s + c.dt_s);
            for (est, raw) in self.ugv_velocity_estimate_mps.iter_mut().zip(raw) {
                *est += (raw - *est) * k;
            }
        } else {
            self.started = true;
        }
        let ff = self.ugv_velocity_estimate_mps;
        let vx = ff[0] - c.kp_per_s * dx - c.kd * dvx;
        let vy = ff[1] - c.kp_per_s * dy - c.kd * dvy;
        self.last_command_mps = [vx, vy];

        let d = (dx * dx + dy * dy).sqrt();
        let dv = (dvx * dvx + dvy * dvy).sqrt();
        let gate = c.gate_base_m + c.gate_per_m * dz.max(0.0);
        let vz = if d <= gate && dv <= c.max_relative_speed_mps {
            -(c.descent_per_m * dz).clamp(c.min_descent_mps, c.max_descent_mps)
        } else if dz < 0.8 && d > gate * 1.5 {
            0.3
        } else {
            0.0
        };
        Action::new(vx, vy, vz)
    }
}
