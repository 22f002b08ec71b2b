//! One live episode: the environment, who flies it, real-time pacing, the HUD record
//! and the log of actions. Plain Rust (no wasm-bindgen, no GL), so it is tested natively.

use landing_sim::baseline::PdConfig;
use landing_sim::{
    Action, BodyState, Controller, LandingEnv, Observation, Outcome, PdLander, SimConfig, StepInfo,
};
use serde::Serialize;

/// Trail points are kept at this spacing in simulated time.
const TRAIL_SAMPLE_S: f32 = 0.1;
/// Longest trail kept per body (a 5-minute episode at the spacing above).
const TRAIL_MAX_POINTS: usize = 3000;
/// At most this much simulated time is stepped per `advance`, so a slow frame never
/// turns into an ever-growing backlog.
const MAX_ADVANCE_S: f64 = 2.0;

/// Who chooses the action.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pilot {
    /// The hand-tuned PD controller of `landing_sim::baseline`.
    Baseline,
    /// The velocity command given by the page (keyboard).
    Keyboard,
}

impl Pilot {
    pub fn parse(name: &str) -> Result<Self, String> {
        match name {
            "baseline" => Ok(Pilot::Baseline),
            "keyboard" => Ok(Pilot::Keyboard),
            other => Err(format!(
                "unknown pilot `{other}`: expected `baseline` or `keyboard`"
            )),
        }
    }
}

/// The panel's view of the episode, serialised for the page.
#[derive(Clone, Debug, Serialize)]
pub struct Hud {
    pub seed: u64,
    pub pilot: Pilot,
    pub t_s: f32,
    pub step_idx: u32,
    /// (dx, dy, dz, dvx, dvy, D_t) as the agent sees it.
    pub observation: [f32; 6],
    pub reward: f32,
    #[serde(rename = "return")]
    pub return_sum: f64,
    pub done: bool,
    pub outcome: Option<Outcome>,
    /// `None` until the episode ends.
    pub success: Option<bool>,
    pub uav: BodyState,
    pub ugv: BodyState,
    pub uav_speed_mps: f32,
    pub ugv_speed_mps: f32,
    pub commanded_velocity_mps: [f32; 3],
    pub wind_mps: [f32; 3],
    pub time_limit_s: f32,
}

/// What replays the episode: the config, the seed and every action in order.
#[derive(Serialize)]
struct EpisodeLog<'a> {
    config: &'a SimConfig,
    seed: u64,
    control_dt_s: f32,
    /// (vx, vy, vz) in m/s, world frame, as given to `LandingEnv::step` (before clipping).
    actions: &'a [[f32; 3]],
    outcome: Option<Outcome>,
}

pub struct LiveEpisode {
    config: SimConfig,
    env: LandingEnv,
    baseline: PdLander,
    seed: u64,
    observation: Observation,
    /// The true state after the last step (or the reconstructed start state after a reset).
    info: StepInfo,
    last_reward: f32,
    return_sum: f64,
    outcome: Option<Outcome>,
    done: bool,
    last_pilot: Pilot,
    /// Real time not yet turned into control steps.
    backlog_s: f64,
    actions: Vec<[f32; 3]>,
    uav_trail_m: Vec<[f32; 3]>,
    ugv_trail_m: Vec<[f32; 3]>,
    last_trail_t_s: f32,
}

fn baseline_for(env: &LandingEnv) -> PdLander {
    // The PD's velocity estimate integrates with the env's control period.
    PdLander::new(PdConfig {
        dt_s: env.control_dt_s(),
        ..PdConfig::default()
    })
}

fn norm3(v: [f32; 3]) -> f32 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

impl LiveEpisode {
    pub fn new(config: SimConfig, seed: u64) -> Result<Self, String> {
        let env = LandingEnv::new(config.clone()).map_err(|e| e.to_string())?;
        let baseline = baseline_for(&env);
        let mut episode = Self {
            config,
            env,
            baseline,
            seed,
            observation: Observation::default(),
            info: StepInfo::default(),
            last_reward: 0.0,
            return_sum: 0.0,
            outcome: None,
            done: false,
            last_pilot: Pilot::Baseline,
            backlog_s: 0.0,
            actions: Vec::new(),
            uav_trail_m: Vec::new(),
            ugv_trail_m: Vec::new(),
            last_trail_t_s: 0.0,
        };
        episode.reset(seed);
        Ok(episode)
    }

    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Replaces the configuration and restarts with the current seed.
    pub fn set_config(&mut self, config: SimConfig) -> Result<(), String> {
        self.env = LandingEnv::new(config.clone()).map_err(|e| e.to_string())?;
        self.baseline = baseline_for(&self.env);
        self.config = config;
        self.reset(self.seed);
        Ok(())
    }

    pub fn reset(&mut self, seed: u64) {
        self.seed = seed;
        self.observation = self.env.reset(seed);
        self.baseline.reset();
        self.info = start_info(&self.config, &self.observation);
        self.last_reward = 0.0;
        self.return_sum = 0.0;
        self.outcome = None;
        self.done = false;
        self.backlog_s = 0.0;
        self.actions.clear();
        self.uav_trail_m.clear();
        self.ugv_trail_m.clear();
        self.uav_trail_m.push(self.info.uav.position_m);
        self.ugv_trail_m.push(self.info.ugv.position_m);
        self.last_trail_t_s = 0.0;
    }

    /// Runs as many control steps as `dt_s` of (already speed-scaled) time holds.
    /// Returns the number of steps taken.
    pub fn advance(
        &mut self,
        dt_s: f64,
        pilot: Pilot,
        keyboard_mps: [f32; 3],
    ) -> Result<u32, String> {
        self.last_pilot = pilot;
        if self.done || dt_s.is_nan() || dt_s <= 0.0 {
            return Ok(0);
        }
        let control_dt_s = f64::from(self.env.control_dt_s());
        self.backlog_s = (self.backlog_s + dt_s).min(MAX_ADVANCE_S);
        let mut n_steps = 0;
        while self.backlog_s >= control_dt_s && !self.done {
            self.backlog_s -= control_dt_s;
            // The baseline runs every step, even while the keyboard flies, so its
            // velocity estimate is warm when the pilot switches back.
            let baseline_action = self.baseline.act(&self.observation);
            let action = match pilot {
                Pilot::Baseline => baseline_action,
                Pilot::Keyboard => Action::new(keyboard_mps[0], keyboard_mps[1], keyboard_mps[2]),
            };
            self.step(action)?;
            n_steps += 1;
        }
        if self.done {
            self.backlog_s = 0.0;
        }
        Ok(n_steps)
    }

    fn step(&mut self, action: Action) -> Result<(), String> {
        let result = self.env.step(action).map_err(|e| e.to_string())?;
        self.actions
            .push([action.vx_mps, action.vy_mps, action.vz_mps]);
        self.observation = result.observation;
        self.last_reward = result.reward;
        self.return_sum += f64::from(result.reward);
        self.done = result.terminated || result.truncated;
        self.outcome = result.info.outcome;
        self.info = result.info;
        if self.info.t_s - self.last_trail_t_s >= TRAIL_SAMPLE_S - 1e-4 || self.done {
            self.last_trail_t_s = self.info.t_s;
            push_capped(&mut self.uav_trail_m, self.info.uav.position_m);
            push_capped(&mut self.ugv_trail_m, self.info.ugv.position_m);
        }
        Ok(())
    }

    pub fn info(&self) -> &StepInfo {
        &self.info
    }
    pub fn uav_trail_m(&self) -> &[[f32; 3]] {
        &self.uav_trail_m
    }
    pub fn ugv_trail_m(&self) -> &[[f32; 3]] {
        &self.ugv_trail_m
    }
    pub fn is_done(&self) -> bool {
        self.done
    }

    pub fn hud(&self) -> Hud {
        let i = &self.info;
        Hud {
            seed: self.seed,
            pilot: self.last_pilot,
            t_s: i.t_s,
            step_idx: i.step_idx,
            observation: self.observation.values,
            reward: self.last_reward,
            return_sum: self.return_sum,
            done: self.done,
            outcome: self.outcome,
            success: self
                .done
                .then(|| self.outcome.is_some_and(|o| o.is_success())),
            uav: i.uav,
            ugv: i.ugv,
            uav_speed_mps: norm3(i.uav.velocity_mps),
            ugv_speed_mps: norm3(i.ugv.velocity_mps),
            commanded_velocity_mps: i.commanded_velocity_mps,
            wind_mps: i.wind_mps,
            time_limit_s: self.config.time_limit_s,
        }
    }

    pub fn hud_json(&self) -> String {
        serde_json::to_string(&self.hud()).expect("the HUD record always serialises")
    }

    pub fn episode_log_json(&self) -> String {
        let log = EpisodeLog {
            config: &self.config,
            seed: self.seed,
            control_dt_s: self.env.control_dt_s(),
            actions: &self.actions,
            outcome: self.outcome,
        };
        serde_json::to_string(&log).expect("the episode log always serialises")
    }
}

fn push_capped(trail: &mut Vec<[f32; 3]>, p: [f32; 3]) {
    if trail.len() >= TRAIL_MAX_POINTS {
        trail.remove(0);
    }
    trail.push(p);
}

/// The start state, rebuilt from the reset observation: `LandingEnv::reset` returns
/// only the observation, and every trajectory starts at the origin heading +x, with
/// the UAV level and facing the UGV's heading.
fn start_info(config: &SimConfig, obs: &Observation) -> StepInfo {
    let [dx, dy, dz, ..] = obs.values;
    let lp_top_z_m = config.ugv.lp_top_z_m();
    StepInfo {
        uav: BodyState {
            position_m: [dx, dy, lp_top_z_m + dz],
            rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
            ..Default::default()
        },
        ugv: BodyState {
            rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
            ..Default::default()
        },
        lp_center_m: [0.0, 0.0, lp_top_z_m],
        ..Default::default()
    }
}

/// Control steps per second of wall-clock time (`now_ms` is a millisecond clock)
/// for the baseline flying default-config episodes back to back.
pub fn bench_steps_per_second(n_steps: u32, now_ms: impl Fn() -> f64) -> Result<f64, String> {
    let mut env = LandingEnv::new(SimConfig::default()).map_err(|e| e.to_string())?;
    let mut pilot = baseline_for(&env);
    let mut seed = 0u64;
    let mut obs = env.reset(seed);
    let start_ms = now_ms();
    for _ in 0..n_steps {
        let result = env.step(pilot.act(&obs)).map_err(|e| e.to_string())?;
        obs = result.observation;
        if result.terminated || result.truncated {
            seed += 1;
            obs = env.reset(seed);
            pilot.reset();
        }
    }
    let elapsed_s = (now_ms() - start_ms) / 1000.0;
    Ok(f64::from(n_steps) / elapsed_s.max(1e-9))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pilot_names_parse_and_unknown_names_are_errors() {
        assert_eq!(Pilot::parse("baseline"), Ok(Pilot::Baseline));
        assert_eq!(Pilot::parse("keyboard"), Ok(Pilot::Keyboard));
        let err = Pilot::parse("autopilot").unwrap_err();
        assert!(err.contains("autopilot"), "{err}");
    }

    #[test]
    fn advance_steps_in_whole_control_periods_and_carries_the_rest() {
        let mut ep = LiveEpisode::new(SimConfig::scenario_a(), 3).unwrap();
        let dt = f64::from(1.0 / ep.config().control_hz);
        assert_eq!(ep.advance(dt * 2.5, Pilot::Baseline, [0.0; 3]).unwrap(), 2);
        assert_eq!(ep.advance(dt * 0.6, Pilot::Baseline, [0.0; 3]).unwrap(), 1);
        assert_eq!(ep.hud().step_idx, 3);
        assert_eq!(ep.advance(0.0, Pilot::Baseline, [0.0; 3]).unwrap(), 0);
    }

    #[test]
    fn baseline_finishes_an_episode_with_an_outcome() {
        let mut ep = LiveEpisode::new(SimConfig::scenario_a(), 1).unwrap();
        let limit_s = f64::from(ep.config().time_limit_s);
        for _ in 0..(limit_s as usize + 5) {
            ep.advance(1.0, Pilot::Baseline, [0.0; 3]).unwrap();
        }
        let hud = ep.hud();
        assert!(hud.done, "episode still running at t = {}", hud.t_s);
        assert!(hud.outcome.is_some());
        assert_eq!(hud.success, Some(hud.outcome.unwrap().is_success()));
        assert!(ep.uav_trail_m().len() > 2);
        // The log replays: same seed, same actions, same outcome.
        let log: serde_json::Value = serde_json::from_str(&ep.episode_log_json()).unwrap();
        let actions = log["actions"].as_array().unwrap();
        assert_eq!(actions.len() as u32, hud.step_idx);
        let mut env = LandingEnv::new(SimConfig::scenario_a()).unwrap();
        env.reset(1);
        let mut last = None;
        for a in actions {
            let a: [f32; 3] = serde_json::from_value(a.clone()).unwrap();
            last = Some(env.step(Action::new(a[0], a[1], a[2])).unwrap());
        }
        assert_eq!(last.unwrap().info.outcome, hud.outcome);
    }

    #[test]
    fn keyboard_command_reaches_the_env_clipped() {
        let mut ep = LiveEpisode::new(SimConfig::default(), 0).unwrap();
        let dt = f64::from(1.0 / ep.config().control_hz);
        ep.advance(dt, Pilot::Keyboard, [1.0, -0.5, 50.0]).unwrap();
        let hud = ep.hud();
        assert_eq!(hud.pilot, Pilot::Keyboard);
        let max_vz = ep.config().action_limits.max_vertical_mps;
        assert_eq!(hud.commanded_velocity_mps, [1.0, -0.5, max_vz]);
    }

    #[test]
    fn start_state_matches_the_first_step_closely() {
        let mut ep = LiveEpisode::new(SimConfig::scenario_a(), 5).unwrap();
        let start = ep.info().uav.position_m;
        let dt = f64::from(1.0 / ep.config().control_hz);
        ep.advance(dt, Pilot::Keyboard, [0.0; 3]).unwrap();
        let after = ep.info().uav.position_m;
        for k in 0..3 {
            assert!(
                (start[k] - after[k]).abs() < 0.1,
                "axis {k}: {start:?} vs {after:?}"
            );
        }
    }

    #[test]
    fn invalid_config_is_an_error_not_a_panic() {
        let cfg = SimConfig {
            control_hz: 0.0,
            ..SimConfig::default()
        };
        assert!(LiveEpisode::new(cfg, 0).is_err());
    }

    #[test]
    fn bench_counts_steps() {
        // A fake clock that advances 0.5 s per reading: 50 steps in 0.5 s.
        let clock = std::cell::Cell::new(0.0f64);
        let rate = bench_steps_per_second(50, || {
            let t = clock.get();
            clock.set(t + 500.0);
            t
        })
        .unwrap();
        assert!((rate - 100.0).abs() < 1e-9, "{rate}");
    }
}
