//! One live episode: the environment, who flies it (the PD baseline, the keyboard, or
//! a run's policy checkpoint with the user's ACOACH advice), real-time pacing, the HUD
//! record and the log of actions. Plain Rust (no wasm-bindgen, no GL), so it is tested natively.

use landing_learn::{AcoachConfig, ActionSmoother, Algo, ObservationMode, PolicyController};
use landing_sim::baseline::PdConfig;
use landing_sim::camera::{Camera, Frame, PixelBox, SceneState};
use landing_sim::perception::{PerceptionMode, RelativeState};
use landing_sim::{
    Action, BodyState, Controller, LandingEnv, Observation, Outcome, PdLander, SimConfig,
    StateHash, StepInfo,
};
use landing_vision::VisionConfig;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::error::ViewError;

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
    /// A run's policy checkpoint; the page's keys are ACOACH advice on top of it.
    Policy,
    /// A recorded episode played back (never flies a live episode).
    Replay,
}

impl Pilot {
    /// The page's pilot names (the replay pilot is never asked for).
    pub fn parse(name: &str) -> Result<Self, ViewError> {
        match name {
            "baseline" => Ok(Pilot::Baseline),
            "keyboard" => Ok(Pilot::Keyboard),
            "policy" => Ok(Pilot::Policy),
            other => Err(ViewError::UnknownPilot(other.to_string())),
        }
    }
}

/// A loaded policy checkpoint and the server's id for it.
struct LoadedPolicy {
    controller: PolicyController,
    checkpoint_id: i64,
}

/// What the page learns about a checkpoint it loads.
#[derive(Clone, Debug, Serialize)]
pub struct PolicyInfo {
    pub checkpoint_id: i64,
    pub algo: Algo,
    pub episodes: usize,
    pub observation: ObservationMode,
    /// False when it waits for the current episode to end.
    pub active: bool,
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
    /// The true relative state, beside what the agent sees (they differ with vision).
    pub truth: RelativeState,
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
    /// The policy checkpoint flying this episode (policy pilot).
    pub policy_checkpoint_id: Option<i64>,
    /// A newer checkpoint is loaded and takes over at the next episode.
    pub policy_pending: bool,
    /// Whether advice replaced the policy's action on the last step.
    pub advice_active: bool,
    pub advised_steps: u32,
    /// True while every step so far was flown by the policy (an advised episode
    /// can go to the server only then).
    pub policy_only: bool,
}

impl Hud {
    /// The fields that come from the true state of one instant; the agent's view
    /// (observation, reward, return) and the policy fields are left empty for the caller.
    pub(crate) fn from_info(
        seed: u64,
        pilot: Pilot,
        i: &StepInfo,
        time_limit_s: f32,
        done: bool,
        outcome: Option<Outcome>,
    ) -> Hud {
        Hud {
            seed,
            pilot,
            t_s: i.t_s,
            step_idx: i.step_idx,
            observation: [0.0; 6],
            truth: i.truth,
            reward: 0.0,
            return_sum: 0.0,
            done,
            outcome,
            success: done.then(|| outcome.is_some_and(|o| o.is_success())),
            uav: i.uav,
            ugv: i.ugv,
            uav_speed_mps: norm3(i.uav.velocity_mps),
            ugv_speed_mps: norm3(i.ugv.velocity_mps),
            commanded_velocity_mps: i.commanded_velocity_mps,
            wind_mps: i.wind_mps,
            time_limit_s,
            policy_checkpoint_id: None,
            policy_pending: false,
            advice_active: false,
            advised_steps: 0,
            policy_only: false,
        }
    }
}

/// An advised episode, in the shape of the server's `POST /api/runs/{id}/advice`.
#[derive(Serialize)]
struct AdvisedEpisodeLog<'a> {
    seed: u64,
    config: &'a SimConfig,
    policy_checkpoint_id: i64,
    actions: &'a [[f32; 3]],
    advised: &'a [bool],
    final_state_hash: StateHash,
}

/// A finished episode, in the shape of the server's `POST /api/recordings`.
#[derive(Serialize)]
struct RecordingLog<'a> {
    kind: &'static str,
    config: &'a SimConfig,
    seed: u64,
    actions: &'a [[f32; 3]],
    final_state_hash: StateHash,
    #[serde(skip_serializing_if = "Option::is_none")]
    policy_checkpoint_id: Option<i64>,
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
    final_state_hash: StateHash,
}

pub struct LiveEpisode {
    config: SimConfig,
    /// Where the pilots' state comes from; the vision pipeline runs in the page.
    perception: PerceptionMode,
    /// The pipeline's stages and parameters (a linked run's own, or the defaults).
    vision: VisionConfig,
    env: LandingEnv,
    /// Renders the camera image for the view when the perception has none of its own.
    camera: Camera,
    /// The frame `camera_view` last rendered, and the step it shows.
    shown_frame: Option<(u32, Frame)>,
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
    policy: Option<LoadedPolicy>,
    /// A checkpoint loaded mid-episode, swapped in at the next reset.
    pending_policy: Option<LoadedPolicy>,
    /// ACOACH settings of the advised run (eq. 15's smoother).
    acoach: AcoachConfig,
    smoother: ActionSmoother,
    /// Eq. 15's xi stream, reseeded from the episode seed.
    xi_rng: ChaCha8Rng,
    /// Per step: whether advice replaced the policy's action.
    advised: Vec<bool>,
    policy_only: bool,
    /// The last executed command, normalised: the policy's previous-action input.
    prev_normalised: [f32; 3],
}

/// Salt of the smoother's xi stream (the page's own; the server never needs it, since
/// it receives the executed actions).
const XI_SEED_SALT: u64 = 0x5e_0071;

/// The environment of `config` seen through `perception` (with `vision`'s pipeline when
/// that is the vision one).
fn new_env(
    config: &SimConfig,
    perception: PerceptionMode,
    vision: &VisionConfig,
) -> Result<LandingEnv, ViewError> {
    let maker = landing_vision::pipeline::maker(perception, vision);
    Ok(LandingEnv::seen_through(config.clone(), maker.as_ref())?)
}

/// The camera's image and what the pipeline made of it, for the page.
pub struct CameraView<'a> {
    pub frame: &'a Frame,
    pub detection_px: Option<PixelBox>,
    pub estimate: Option<RelativeState>,
    pub track_lost: bool,
}

/// [`CameraView`] without the pixels, as JSON for the page.
#[derive(Serialize)]
pub(crate) struct CameraViewInfo {
    perception: PerceptionMode,
    width_px: u32,
    height_px: u32,
    detection_px: Option<PixelBox>,
    true_box_px: Option<PixelBox>,
    estimate: Option<RelativeState>,
    track_lost: bool,
}

impl CameraViewInfo {
    pub(crate) fn of(perception: PerceptionMode, v: &CameraView<'_>) -> Self {
        Self {
            perception,
            width_px: v.frame.width_px,
            height_px: v.frame.height_px,
            detection_px: v.detection_px,
            true_box_px: v.frame.label.box_px,
            estimate: v.estimate,
            track_lost: v.track_lost,
        }
    }

    pub(crate) fn to_json(&self) -> String {
        serde_json::to_string(self).expect("the camera record always serialises")
    }
}

fn baseline_for(env: &LandingEnv) -> PdLander {
    // The PD's velocity estimate integrates with the env's control period.
    PdLander::new(PdConfig { dt_s: env.control_dt_s(), ..PdConfig::default() })
}

fn norm3(v: [f32; 3]) -> f32 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

impl LiveEpisode {
    pub fn new(config: SimConfig, seed: u64) -> Result<Self, ViewError> {
        let perception = PerceptionMode::GroundTruth;
        let vision = VisionConfig::default();
        let env = new_env(&config, perception, &vision)?;
        let baseline = baseline_for(&env);
        let mut episode = Self {
            camera: Camera::new(&config)?,
            shown_frame: None,
            config,
            perception,
            vision,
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
            policy: None,
            pending_policy: None,
            acoach: AcoachConfig::default(),
            smoother: ActionSmoother::default(),
            xi_rng: ChaCha8Rng::seed_from_u64(0),
            advised: Vec::new(),
            policy_only: true,
            prev_normalised: [0.0; 3],
        };
        episode.reset(seed);
        Ok(episode)
    }

    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Replaces the configuration and restarts with the current seed.
    pub fn set_config(&mut self, config: SimConfig) -> Result<(), ViewError> {
        self.env = new_env(&config, self.perception, &self.vision)?;
        self.camera = Camera::new(&config)?;
        self.baseline = baseline_for(&self.env);
        self.config = config;
        self.reset(self.seed);
        Ok(())
    }

    /// Switches between the exact state and the vision pipeline, and restarts the episode.
    pub fn set_perception(&mut self, perception: PerceptionMode) -> Result<(), ViewError> {
        self.env = new_env(&self.config, perception, &self.vision)?;
        self.perception = perception;
        self.reset(self.seed);
        Ok(())
    }

    /// Sets the vision pipeline's stages and parameters (checked first) and restarts.
    pub fn set_vision(&mut self, vision: VisionConfig) -> Result<(), ViewError> {
        vision.validate()?;
        self.env = new_env(&self.config, self.perception, &vision)?;
        self.vision = vision;
        self.reset(self.seed);
        Ok(())
    }

    pub fn vision(&self) -> &VisionConfig {
        &self.vision
    }

    pub fn perception(&self) -> PerceptionMode {
        self.perception
    }

    /// The camera image's size, the detected and the true box, and the estimate, as JSON.
    pub fn camera_json(&mut self) -> String {
        let perception = self.perception;
        CameraViewInfo::of(perception, &self.camera_view()).to_json()
    }

    /// What the downward camera shows now: the vision pipeline's own frame, detection and
    /// estimate, or (with the exact state) a frame rendered for the view alone.
    pub fn camera_view(&mut self) -> CameraView<'_> {
        if let Some(s) = self.env.perception_snapshot() {
            return CameraView {
                frame: &s.frame,
                detection_px: s.detection_px,
                estimate: Some(s.estimate),
                track_lost: s.track_lost,
            };
        }
        let step = self.info.step_idx;
        if self.shown_frame.as_ref().is_none_or(|(k, _)| *k != step) {
            let scene = SceneState::from_info(&self.info);
            self.shown_frame = Some((step, self.camera.render(&scene, self.seed, step)));
        }
        let (_, frame) = self.shown_frame.as_ref().expect("just rendered");
        CameraView { frame, detection_px: None, estimate: None, track_lost: false }
    }

    /// Loads a policy checkpoint (the bytes of `GET /api/checkpoints/{id}`). It flies
    /// at once if the episode has not started, else from the next episode on.
    pub fn load_policy(
        &mut self,
        bytes: &[u8],
        checkpoint_id: i64,
    ) -> Result<PolicyInfo, ViewError> {
        let controller = PolicyController::from_checkpoint(bytes)?;
        let h = controller.header();
        let mut info = PolicyInfo {
            checkpoint_id,
            algo: h.algo,
            episodes: h.episodes,
            observation: h.net.observation,
            active: false,
        };
        let loaded = LoadedPolicy { controller, checkpoint_id };
        if self.actions.is_empty() {
            self.policy = Some(loaded);
            self.pending_policy = None;
            info.active = true;
        } else {
            self.pending_policy = Some(loaded);
        }
        Ok(info)
    }

    /// Sets eq. 15's smoother parameters from a run's ACOACH config (JSON; missing
    /// fields take the library's defaults).
    pub fn set_acoach(&mut self, acoach: AcoachConfig) {
        self.acoach = acoach;
    }

    pub fn reset(&mut self, seed: u64) {
        self.seed = seed;
        self.observation = self.env.reset(seed);
        self.baseline.reset();
        if let Some(p) = self.pending_policy.take() {
            self.policy = Some(p);
        }
        self.smoother.reset();
        self.xi_rng =
            ChaCha8Rng::seed_from_u64(landing_sim::rng::derive_seed(seed, XI_SEED_SALT, 0));
        self.advised.clear();
        self.policy_only = true;
        self.prev_normalised = [0.0; 3];
        // The true start (the observation may be an estimate).
        self.info = self.env.info();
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
    /// `keyboard_mps` is the command (keyboard pilot) or the user's correction on top
    /// of the policy's command (policy pilot; zero means no advice). Returns the
    /// number of steps taken.
    pub fn advance(
        &mut self,
        dt_s: f64,
        pilot: Pilot,
        keyboard_mps: [f32; 3],
    ) -> Result<u32, ViewError> {
        if pilot == Pilot::Replay {
            return Err(ViewError::ReplayPilot);
        }
        if pilot == Pilot::Policy && self.policy.is_none() {
            return Err(ViewError::NoPolicy);
        }
        if keyboard_mps.iter().any(|v| !v.is_finite()) {
            return Err(ViewError::NonFiniteCommand);
        }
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
            let (action, advised) = match pilot {
                Pilot::Policy => self.policy_action(keyboard_mps),
                Pilot::Keyboard => {
                    (Action::new(keyboard_mps[0], keyboard_mps[1], keyboard_mps[2]), false)
                }
                Pilot::Baseline | Pilot::Replay => (baseline_action, false),
            };
            self.policy_only &= pilot == Pilot::Policy;
            self.step(action)?;
            self.advised.push(advised);
            n_steps += 1;
        }
        if self.done {
            self.backlog_s = 0.0;
        }
        Ok(n_steps)
    }

    /// The policy's command, or ACOACH advice (policy command + the user's correction)
    /// through eq. 15's smoother, exactly as `landing_learn::Trainer` applies advice.
    fn policy_action(&mut self, correction_mps: [f32; 3]) -> (Action, bool) {
        let Some(policy) = self.policy.as_mut() else {
            return (Action::default(), false);
        };
        let scale = policy.controller.header().action_scale;
        let proposed =
            policy.controller.normalised_action(&self.observation, &self.prev_normalised);
        let advice = (correction_mps != [0.0; 3]).then(|| {
            let c = scale.delta_to_normalised(correction_mps);
            std::array::from_fn(|i| (proposed[i] + c[i]).clamp(-1.0, 1.0))
        });
        let noise = landing_learn::gaussian(&mut self.xi_rng, self.acoach.smoother_sigma);
        let take_off_height_m = self.config.start.height_above_lp_m;
        let smoothed = self.smoother.smooth(
            &self.acoach,
            advice,
            self.observation.values[2],
            take_off_height_m,
            noise,
        );
        let normalised = smoothed.unwrap_or(proposed).map(|x| if x.is_finite() { x } else { 0.0 });
        (scale.to_action(normalised, &self.observation), smoothed.is_some())
    }

    fn step(&mut self, action: Action) -> Result<(), ViewError> {
        let result = self.env.step(action)?;
        self.actions.push([action.vx_mps, action.vy_mps, action.vz_mps]);
        let commanded_on = std::mem::replace(&mut self.observation, result.observation);
        self.last_reward = result.reward;
        self.return_sum += f64::from(result.reward);
        self.done = result.terminated || result.truncated;
        self.outcome = result.info.outcome;
        self.info = result.info;
        if let Some(p) = &self.policy {
            let c = self.info.commanded_velocity_mps;
            self.prev_normalised = p
                .controller
                .header()
                .action_scale
                .to_normalised(&Action::new(c[0], c[1], c[2]), &commanded_on);
        }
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
        Hud {
            observation: self.observation.values,
            reward: self.last_reward,
            return_sum: self.return_sum,
            policy_checkpoint_id: self.policy.as_ref().map(|p| p.checkpoint_id),
            policy_pending: self.pending_policy.is_some(),
            advice_active: self.advised.last().copied().unwrap_or(false),
            advised_steps: self.advised.iter().filter(|a| **a).count() as u32,
            policy_only: self.policy_only && self.policy.is_some(),
            ..Hud::from_info(
                self.seed,
                self.last_pilot,
                &self.info,
                self.config.time_limit_s,
                self.done,
                self.outcome,
            )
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
            final_state_hash: self.info.state_hash,
        };
        serde_json::to_string(&log).expect("the episode log always serialises")
    }

    /// The finished episode as a `POST /api/recordings` body (kind `live`).
    pub fn recording_json(&self) -> Result<String, ViewError> {
        if !self.done {
            return Err(ViewError::NotEnded);
        }
        let log = RecordingLog {
            kind: "live",
            config: &self.config,
            seed: self.seed,
            actions: &self.actions,
            final_state_hash: self.info.state_hash,
            policy_checkpoint_id: self
                .policy
                .as_ref()
                .filter(|_| self.policy_only)
                .map(|p| p.checkpoint_id),
        };
        Ok(serde_json::to_string(&log)?)
    }

    /// The finished, policy-flown episode as a `POST /api/runs/{id}/advice` body.
    pub fn advised_episode_json(&self) -> Result<String, ViewError> {
        let policy = self.policy.as_ref().ok_or(ViewError::NoPolicy)?;
        if !self.done {
            return Err(ViewError::NotEnded);
        }
        if !self.policy_only {
            return Err(ViewError::NotPolicyOnly);
        }
        let log = AdvisedEpisodeLog {
            seed: self.seed,
            config: &self.config,
            policy_checkpoint_id: policy.checkpoint_id,
            actions: &self.actions,
            advised: &self.advised,
            final_state_hash: self.info.state_hash,
        };
        Ok(serde_json::to_string(&log)?)
    }
}

fn push_capped(trail: &mut Vec<[f32; 3]>, p: [f32; 3]) {
    if trail.len() >= TRAIL_MAX_POINTS {
        trail.remove(0);
    }
    trail.push(p);
}

/// Control steps per second of wall-clock time (`now_ms` is a millisecond clock)
/// for the baseline flying default-config episodes back to back.
pub fn bench_steps_per_second(n_steps: u32, now_ms: impl Fn() -> f64) -> Result<f64, ViewError> {
    let env = LandingEnv::new(SimConfig::default())?;
    let mut pilot = baseline_for(&env);
    bench_with(env, &mut pilot, n_steps, now_ms)
}

/// The same with a policy checkpoint flying (simulation + one actor forward pass per step).
pub fn bench_policy_steps_per_second(
    checkpoint: &[u8],
    n_steps: u32,
    now_ms: impl Fn() -> f64,
) -> Result<f64, ViewError> {
    let env = LandingEnv::new(SimConfig::default())?;
    let mut policy = PolicyController::from_checkpoint(checkpoint)?;
    bench_with(env, &mut policy, n_steps, now_ms)
}

fn bench_with(
    mut env: LandingEnv,
    pilot: &mut dyn Controller,
    n_steps: u32,
    now_ms: impl Fn() -> f64,
) -> Result<f64, ViewError> {
    let start_ms = now_ms();
    landing_sim::evaluate::fly_steps(&mut env, pilot, n_steps)?;
    let elapsed_s = (now_ms() - start_ms) / 1000.0;
    Ok(f64::from(n_steps) / elapsed_s.max(1e-9))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pilot_names_parse_and_unknown_names_are_errors() {
        assert_eq!(Pilot::parse("baseline").unwrap(), Pilot::Baseline);
        assert_eq!(Pilot::parse("keyboard").unwrap(), Pilot::Keyboard);
        let err = Pilot::parse("autopilot").unwrap_err().to_string();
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
    fn the_vision_mode_shows_the_pipelines_frame_detection_and_estimate() {
        let mut ep = LiveEpisode::new(SimConfig::scenario_a(), 2).unwrap();
        let truth: serde_json::Value = serde_json::from_str(&ep.camera_json()).unwrap();
        assert_eq!(truth["perception"], "ground-truth");
        assert!(truth["estimate"].is_null() && truth["detection_px"].is_null());
        assert!(!truth["true_box_px"].is_null(), "the LP is in view at the start: {truth}");
        ep.set_perception(PerceptionMode::Vision).unwrap();
        ep.advance(1.0, Pilot::Baseline, [0.0; 3]).unwrap();
        let seen: serde_json::Value = serde_json::from_str(&ep.camera_json()).unwrap();
        assert_eq!(seen["perception"], "vision");
        assert!(!seen["detection_px"].is_null(), "{seen}");
        let (hud, est) = (ep.hud(), &seen["estimate"]);
        let dx = est["dx_m"].as_f64().unwrap() as f32;
        assert_eq!(hud.observation[0], dx, "the pilots fly the estimate");
        assert!((dx - hud.truth.dx_m).abs() < 0.2, "{dx} vs {}", hud.truth.dx_m);
        let (w, h) = (seen["width_px"].as_u64().unwrap(), seen["height_px"].as_u64().unwrap());
        assert_eq!(ep.camera_view().frame.pixels.len() as u64, w * h);
    }

    #[test]
    fn a_runs_vision_settings_change_the_estimate_and_bad_ones_are_refused() {
        let flown = |vision: Option<VisionConfig>| {
            let mut ep = LiveEpisode::new(SimConfig::scenario_a(), 2).unwrap();
            ep.set_perception(PerceptionMode::Vision).unwrap();
            if let Some(v) = vision {
                ep.set_vision(v).unwrap();
            }
            ep.advance(1.5, Pilot::Baseline, [0.0; 3]).unwrap();
            ep.hud().observation
        };
        let difference = VisionConfig {
            velocity: landing_vision::VelocityKind::Difference,
            ..Default::default()
        };
        assert_ne!(flown(None), flown(Some(difference)), "the velocity stage is the run's");
        let mut ep = LiveEpisode::new(SimConfig::scenario_a(), 2).unwrap();
        let bad = VisionConfig { velocity_window_frames: 0, ..Default::default() };
        let err = ep.set_vision(bad).unwrap_err().to_string();
        assert!(err.contains("velocity_window_frames"), "{err}");
        assert_eq!(ep.vision(), &VisionConfig::default(), "a refused config changes nothing");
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
            assert!((start[k] - after[k]).abs() < 0.1, "axis {k}: {start:?} vs {after:?}");
        }
    }

    /// A small, barely trained policy checkpoint (what matters is that it loads and flies).
    fn checkpoint() -> Vec<u8> {
        use landing_learn::{Algo, TrainConfig, Trainer};
        let mut cfg =
            TrainConfig { algo: Algo::Td3, episodes: 1, seed: 2, ..TrainConfig::default() };
        cfg.sim = Some(SimConfig { time_limit_s: 1.0, ..SimConfig::scenario_a() });
        cfg.td3.actor_hidden = [8, 8];
        cfg.td3.critic_hidden = [8, 8];
        let mut t = Trainer::new(cfg.clone(), landing_learn::default_advisor(&cfg)).unwrap();
        t.run_episode();
        t.policy_checkpoint()
    }

    #[test]
    fn policy_pilot_flies_the_checkpoint_and_advice_goes_through_the_smoother() {
        let bytes = checkpoint();
        let mut ep =
            LiveEpisode::new(SimConfig { time_limit_s: 3.0, ..SimConfig::scenario_a() }, 9)
                .unwrap();
        assert!(ep.advance(1.0, Pilot::Policy, [0.0; 3]).is_err(), "no policy yet");
        let info = ep.load_policy(&bytes, 42).unwrap();
        assert!(info.active && info.algo == Algo::Td3);
        assert!(ep.load_policy(b"garbage", 43).is_err());
        let dt = f64::from(1.0 / ep.config().control_hz);
        // 10 steps of the policy alone, 10 with a forward correction, then to the end.
        ep.advance(dt * 10.0 + 1e-9, Pilot::Policy, [0.0; 3]).unwrap();
        assert!(!ep.hud().advice_active);
        ep.advance(dt * 10.0, Pilot::Policy, [0.5, 0.0, 0.0]).unwrap();
        assert!(ep.hud().advice_active);
        assert_eq!(ep.hud().advised_steps, 10);
        // A newer checkpoint waits for the next episode.
        assert!(!ep.load_policy(&bytes, 44).unwrap().active);
        assert!(ep.hud().policy_pending);
        while !ep.is_done() {
            ep.advance(1.0, Pilot::Policy, [0.0; 3]).unwrap();
        }
        let hud = ep.hud();
        assert_eq!((hud.policy_checkpoint_id, hud.policy_only), (Some(42), true));
        let body: serde_json::Value =
            serde_json::from_str(&ep.advised_episode_json().unwrap()).unwrap();
        let actions: Vec<[f32; 3]> = serde_json::from_value(body["actions"].clone()).unwrap();
        let advised: Vec<bool> = serde_json::from_value(body["advised"].clone()).unwrap();
        assert_eq!(actions.len(), advised.len());
        assert_eq!(advised.iter().filter(|a| **a).count(), 10);
        assert!(advised[10..20].iter().all(|a| *a) && !advised[9] && !advised[20]);
        assert_eq!(body["policy_checkpoint_id"], 42);
        // What the server does: replay natively, verify the hash, recompute the policy's
        // actions; on steps without advice they are the executed ones.
        let r = landing_sim::replay::replay_verified(
            ep.config(),
            9,
            &actions,
            body["final_state_hash"].as_str().unwrap().parse().unwrap(),
        )
        .unwrap();
        let mut policy = PolicyController::from_checkpoint(&bytes).unwrap();
        let scale = policy.header().action_scale;
        let (mut obs, mut prev) = (r.initial_observation, [0.0f32; 3]);
        for (i, step) in r.steps.iter().enumerate() {
            let proposed = policy.normalised_action(&obs, &prev);
            let executed = scale
                .to_normalised(&Action::new(actions[i][0], actions[i][1], actions[i][2]), &obs);
            let same = (0..3).all(|k| (proposed[k] - executed[k]).abs() < 1e-6);
            assert_eq!(same, !advised[i], "step {i}: {proposed:?} vs {executed:?}");
            let c = step.info.commanded_velocity_mps;
            prev = scale.to_normalised(&Action::new(c[0], c[1], c[2]), &obs);
            obs = step.observation;
        }
        // The next episode flies the pending checkpoint.
        ep.reset(10);
        assert_eq!(ep.hud().policy_checkpoint_id, Some(44));
        assert!(ep.advised_episode_json().is_err(), "not finished");
    }

    #[test]
    fn an_episode_with_another_pilot_is_not_sent_as_advice() {
        let mut ep =
            LiveEpisode::new(SimConfig { time_limit_s: 2.0, ..SimConfig::scenario_a() }, 3)
                .unwrap();
        ep.load_policy(&checkpoint(), 1).unwrap();
        ep.advance(0.2, Pilot::Baseline, [0.0; 3]).unwrap();
        while !ep.is_done() {
            ep.advance(1.0, Pilot::Policy, [0.0; 3]).unwrap();
        }
        assert!(!ep.hud().policy_only);
        assert!(ep.advised_episode_json().unwrap_err().to_string().contains("another pilot"));
        // It is still a recording (without a policy version).
        let rec: serde_json::Value = serde_json::from_str(&ep.recording_json().unwrap()).unwrap();
        assert_eq!(rec["kind"], "live");
        assert!(rec.get("policy_checkpoint_id").is_none());
    }

    #[test]
    fn invalid_config_is_an_error_not_a_panic() {
        let cfg = SimConfig { control_hz: 0.0, ..SimConfig::default() };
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
