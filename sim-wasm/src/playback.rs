//! Playback of a recorded episode (a `/replay/<id>` link): re-simulates it from its
//! config, seed and action log with the same simulator code as the server, checks the
//! final-state hash, and serves the frame at any time for drawing. Plain Rust, tested natively.

use landing_sim::perception::{Perception, PerceptionMode, PerceptionSnapshot};
use landing_sim::replay::replay;
use landing_sim::{LandingEnv, SimConfig, StateHash, StepInfo};
use landing_vision::{VisionConfig, VisionPerception};
use serde::Deserialize;

use crate::episode::{CameraView, CameraViewInfo, Hud, Pilot};
use crate::error::ViewError;

/// The fields of `GET /api/recordings/{id}` that playback needs (others are ignored).
#[derive(Deserialize)]
pub struct Recording {
    pub sim_config: SimConfig,
    pub seed: u64,
    pub actions: Vec<[f32; 3]>,
    pub final_state_hash: StateHash,
}

/// One drawable instant: the step's true state plus what the HUD shows.
struct Frame {
    info: StepInfo,
    observation: [f32; 6],
    reward: f32,
    return_sum: f64,
}

pub struct Playback {
    config: SimConfig,
    seed: u64,
    /// Frame 0 is the start state; frame k is the state after step k.
    frames: Vec<Frame>,
    replayed_hash: StateHash,
    recorded_hash: StateHash,
    current: usize,
    /// The vision pipeline run over the episode's frames in order, as far as it was
    /// looked at (its filter needs every frame before the one shown).
    vision: VisionPerception,
    seen: Vec<PerceptionSnapshot>,
}

impl Playback {
    pub fn from_json(json: &str) -> Result<Self, ViewError> {
        let rec: Recording = serde_json::from_str(json).map_err(ViewError::NotARecording)?;
        Self::new(rec)
    }

    pub fn new(rec: Recording) -> Result<Self, ViewError> {
        rec.sim_config.validate()?;
        let r = replay(&rec.sim_config, rec.seed, &rec.actions)?;
        let mut frames = Vec::with_capacity(r.steps.len() + 1);
        let mut start = LandingEnv::new(rec.sim_config.clone())?;
        start.reset(rec.seed);
        let mut vision = VisionPerception::new(&rec.sim_config, &VisionConfig::default())?;
        vision.reset(rec.seed);
        frames.push(Frame {
            info: start.info(),
            observation: r.initial_observation.values,
            reward: 0.0,
            return_sum: 0.0,
        });
        let mut return_sum = 0.0;
        for step in r.steps {
            return_sum += f64::from(step.reward);
            frames.push(Frame {
                info: step.info,
                observation: step.observation.values,
                reward: step.reward,
                return_sum,
            });
        }
        Ok(Self {
            config: rec.sim_config,
            seed: rec.seed,
            frames,
            replayed_hash: r.final_state_hash,
            recorded_hash: rec.final_state_hash,
            current: 0,
            vision,
            seen: Vec::new(),
        })
    }

    /// Runs the vision pipeline with `vision`'s stages and parameters (the recorded run's
    /// own) instead of the defaults (`VisionPerception::new` checks them). The pipeline
    /// starts over from frame 0.
    pub fn set_vision(&mut self, vision: &VisionConfig) -> Result<(), ViewError> {
        let mut pipeline = VisionPerception::new(&self.config, vision)?;
        pipeline.reset(self.seed);
        self.vision = pipeline;
        self.seen.clear();
        Ok(())
    }

    /// What the vision pipeline sees at the current frame (the downward camera's image,
    /// the detection and the estimate), computed through every frame before it once.
    pub fn camera_view(&mut self) -> CameraView<'_> {
        while self.seen.len() <= self.current {
            let info = &self.frames[self.seen.len()].info;
            self.vision.observe(info, &self.config.reward);
            let snapshot = self.vision.snapshot().expect("the vision pipeline keeps one");
            self.seen.push(snapshot.clone());
        }
        let s = &self.seen[self.current];
        CameraView {
            frame: &s.frame,
            detection_px: s.detection_px,
            estimate: Some(s.estimate),
            track_lost: s.track_lost,
        }
    }

    pub fn camera_json(&mut self) -> String {
        CameraViewInfo::of(PerceptionMode::Vision, &self.camera_view()).to_json()
    }

    /// True when the re-simulation ends in the recorded final state.
    pub fn verified(&self) -> bool {
        self.replayed_hash == self.recorded_hash
    }
    pub fn replayed_hash(&self) -> StateHash {
        self.replayed_hash
    }
    pub fn recorded_hash(&self) -> StateHash {
        self.recorded_hash
    }
    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    /// Steps in the episode (frames - 1).
    pub fn steps(&self) -> usize {
        self.frames.len() - 1
    }
    pub fn duration_s(&self) -> f32 {
        self.frames.last().map_or(0.0, |f| f.info.t_s)
    }

    /// Moves to the last frame at or before `t_s` (clamped to the episode).
    pub fn seek(&mut self, t_s: f32) {
        let t = if t_s.is_finite() { t_s } else { 0.0 };
        self.current = self.frames.partition_point(|f| f.info.t_s <= t).saturating_sub(1);
    }
    pub fn current_frame(&self) -> usize {
        self.current
    }
    pub fn info(&self) -> &StepInfo {
        &self.frames[self.current].info
    }
    pub fn current_t_s(&self) -> f32 {
        self.info().t_s
    }

    /// Positions of the UAV and the LP up to the current frame, every `stride` frames.
    pub fn trails_m(&self, stride: usize) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let stride = stride.max(1);
        let upto = &self.frames[..=self.current];
        let mut uav: Vec<[f32; 3]> =
            upto.iter().step_by(stride).map(|f| f.info.uav.position_m).collect();
        let mut ugv: Vec<[f32; 3]> =
            upto.iter().step_by(stride).map(|f| f.info.ugv.position_m).collect();
        uav.push(upto[upto.len() - 1].info.uav.position_m);
        ugv.push(upto[upto.len() - 1].info.ugv.position_m);
        (uav, ugv)
    }

    pub fn hud(&self) -> Hud {
        let f = &self.frames[self.current];
        let done = self.current == self.steps();
        Hud {
            observation: f.observation,
            reward: f.reward,
            return_sum: f.return_sum,
            ..Hud::from_info(
                self.seed,
                Pilot::Replay,
                &f.info,
                self.config.time_limit_s,
                done,
                f.info.outcome.filter(|_| done),
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::LiveEpisode;

    fn flown(seed: u64) -> LiveEpisode {
        let mut ep = LiveEpisode::new(SimConfig::scenario_a(), seed).unwrap();
        for _ in 0..40 {
            ep.advance(1.0, Pilot::Baseline, [0.0; 3]).unwrap();
        }
        assert!(ep.is_done());
        ep
    }

    fn recording_of(ep: &LiveEpisode) -> String {
        // The server's recording row carries the request's config as `sim_config`.
        let mut v: serde_json::Value = serde_json::from_str(&ep.recording_json().unwrap()).unwrap();
        let cfg = v["config"].take();
        v["sim_config"] = cfg;
        v.to_string()
    }

    #[test]
    fn a_live_episode_plays_back_and_verifies() {
        let ep = flown(4);
        let mut p = Playback::from_json(&recording_of(&ep)).unwrap();
        assert!(p.verified(), "{} vs {}", p.replayed_hash(), p.recorded_hash());
        assert_eq!(p.steps() as u32, ep.hud().step_idx);
        assert_eq!(p.current_frame(), 0);
        p.seek(1e9);
        assert_eq!(p.current_frame(), p.steps());
        assert_eq!(p.hud().outcome, ep.hud().outcome);
        assert_eq!(p.info().uav.position_m, ep.info().uav.position_m);
        p.seek(0.5 * p.duration_s());
        let mid = p.current_frame();
        assert!(mid > 0 && mid < p.steps());
        assert!(p.current_t_s() <= 0.5 * p.duration_s());
        let (uav, ugv) = p.trails_m(5);
        assert_eq!(uav.len(), ugv.len());
        assert_eq!(*uav.last().unwrap(), p.info().uav.position_m);
        p.seek(f32::NAN);
        assert_eq!(p.current_frame(), 0);
        // The camera panel: the vision pipeline run up to the frame shown, and again the same.
        p.seek(0.5 * p.duration_s());
        let at_mid: serde_json::Value = serde_json::from_str(&p.camera_json()).unwrap();
        assert!(!at_mid["detection_px"].is_null(), "{at_mid}");
        let est = at_mid["estimate"]["dx_m"].as_f64().unwrap() as f32;
        assert!((est - p.info().truth.dx_m).abs() < 0.2, "{est} vs {}", p.info().truth.dx_m);
        p.seek(0.0);
        let first: serde_json::Value = serde_json::from_str(&p.camera_json()).unwrap();
        p.seek(0.5 * p.duration_s());
        let again: serde_json::Value = serde_json::from_str(&p.camera_json()).unwrap();
        assert_eq!(again, at_mid);
        assert_ne!(first, at_mid);
    }

    #[test]
    fn the_recorded_runs_vision_settings_replace_the_defaults() {
        let rec = recording_of(&flown(3));
        let estimate_at = |vision: Option<VisionConfig>| {
            let mut p = Playback::from_json(&rec).unwrap();
            if let Some(v) = vision {
                p.set_vision(&v).unwrap();
            }
            p.seek(1.5);
            p.camera_view().estimate.unwrap()
        };
        let difference = VisionConfig {
            velocity: landing_vision::VelocityKind::Difference,
            ..Default::default()
        };
        assert_ne!(estimate_at(None), estimate_at(Some(difference)));
        let mut p = Playback::from_json(&rec).unwrap();
        let bad = VisionConfig { velocity_window_frames: 0, ..Default::default() };
        assert!(p.set_vision(&bad).unwrap_err().to_string().contains("velocity_window_frames"));
    }

    #[test]
    fn a_tampered_log_does_not_verify_and_garbage_is_an_error() {
        let ep = flown(5);
        let mut v: serde_json::Value = serde_json::from_str(&recording_of(&ep)).unwrap();
        v["actions"][3][0] = serde_json::json!(1.5);
        let p = Playback::from_json(&v.to_string()).unwrap();
        assert!(!p.verified());
        assert!(Playback::from_json("{}").is_err());
        let mut upper = v.clone();
        upper["final_state_hash"] = serde_json::json!("0123456789ABCDEF");
        assert!(Playback::from_json(&upper.to_string()).is_err(), "a malformed hash");
        assert!(Playback::from_json("not json").is_err());
        v["actions"] = serde_json::json!([]);
        assert!(Playback::from_json(&v.to_string()).is_err());
    }
}
