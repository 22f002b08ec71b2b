//! [`LiveView`]: a live episode drawn into a page's canvas; wasm32 only, since it
//! needs the browser's WebGL2.

use landing_sim::{SimConfig, StepInfo};
use wasm_bindgen::prelude::*;

use landing_sim::perception::PerceptionMode;

use crate::episode::{LiveEpisode, Pilot};
use crate::error::ViewError;
use crate::playback::Playback;
use crate::{canvas, scene};

fn parse_config(json: &str) -> Result<SimConfig, ViewError> {
    Ok(SimConfig::from_json(json)?)
}

pub(crate) fn scene_geometry(config: &SimConfig) -> scene::SceneGeometry {
    let c = &config.camera;
    scene::SceneGeometry {
        ugv: config.ugv.clone(),
        camera_half_angle_rad: c.fov_deg.to_radians() * 0.5,
        camera_aspect: c.image_height_px as f32 / c.image_width_px.max(1) as f32,
    }
}

/// Draws one state (and the trails so far) with the chase camera.
fn draw(
    scene: &mut scene::Scene,
    orbit: &scene::ChaseOrbit,
    canvas: &canvas::CanvasContext,
    info: &StepInfo,
    uav_trail_m: &[[f32; 3]],
    ugv_trail_m: &[[f32; 3]],
) {
    let frame = scene::SceneFrame {
        uav_position_m: info.uav.position_m,
        uav_rotation_xyzw: info.uav.rotation_xyzw,
        ugv_position_m: info.ugv.position_m,
        ugv_yaw_rad: info.ugv.yaw_rad,
        uav_trail_m,
        ugv_trail_m,
    };
    let (width_px, height_px) = canvas.size_px();
    scene.render(&frame, orbit, width_px, height_px);
}

/// A live episode drawn into a canvas.
#[wasm_bindgen]
pub struct LiveView {
    canvas: canvas::CanvasContext,
    scene: scene::Scene,
    orbit: scene::ChaseOrbit,
    episode: LiveEpisode,
}

#[wasm_bindgen]
impl LiveView {
    /// `config_json` is a serialised `SimConfig`; `"{}"` means the defaults.
    #[wasm_bindgen(constructor)]
    pub fn new(canvas_id: &str, config_json: &str) -> Result<LiveView, JsError> {
        let config = parse_config(config_json)?;
        let canvas = canvas::CanvasContext::from_canvas_id(canvas_id)?;
        let scene = scene::Scene::new(&canvas.context, scene_geometry(&config));
        let episode = LiveEpisode::new(config, 0)?;
        Ok(LiveView { canvas, scene, orbit: scene::ChaseOrbit::default(), episode })
    }

    pub fn reset(&mut self, seed: u64) {
        self.episode.reset(seed);
        self.scene.forget_heading();
    }

    /// Replaces the configuration and restarts the episode with the same seed.
    pub fn set_config(&mut self, config_json: &str) -> Result<(), JsError> {
        let config = parse_config(config_json)?;
        self.scene.set_geometry(scene_geometry(&config));
        self.episode.set_config(config)?;
        self.scene.forget_heading();
        Ok(())
    }

    /// Steps the episode by `dt_s` of simulated time (the page scales real time by
    /// its speed factor). `mode` is `baseline` or `keyboard`; the velocity
    /// (world frame, m/s) is used only by `keyboard`. Returns the control steps run.
    pub fn advance(
        &mut self,
        dt_s: f64,
        mode: &str,
        vx: f32,
        vy: f32,
        vz: f32,
    ) -> Result<u32, JsError> {
        let pilot = Pilot::parse(mode)?;
        Ok(self.episode.advance(dt_s, pilot, [vx, vy, vz])?)
    }

    /// `ground-truth` or `vision`: where the pilots' state comes from. Restarts the episode.
    pub fn set_perception(&mut self, name: &str) -> Result<(), JsError> {
        let mode =
            PerceptionMode::parse(name).ok_or_else(|| ViewError::UnknownPerception(name.into()))?;
        self.episode.set_perception(mode)?;
        self.scene.forget_heading();
        Ok(())
    }

    /// The vision pipeline's settings as JSON (a run's `config.vision`; absent fields take
    /// their defaults): the live view flies a linked run with the pipeline it trained on.
    /// Restarts the episode.
    pub fn set_vision_config(&mut self, vision_json: &str) -> Result<(), JsError> {
        self.episode.set_vision(vision_from_json(vision_json)?)?;
        self.scene.forget_heading();
        Ok(())
    }

    /// The vision pipeline's settings in use, as JSON.
    pub fn vision_config_json(&self) -> String {
        serde_json::to_string(self.episode.vision()).unwrap_or_default()
    }

    /// The downward camera's grey image now, row-major from the top-left.
    pub fn camera_pixels(&mut self) -> Vec<u8> {
        self.episode.camera_view().frame.pixels.clone()
    }

    /// The camera image's size, the detected and the true box, and the estimate, as JSON.
    pub fn camera_json(&mut self) -> String {
        self.episode.camera_json()
    }

    pub fn render(&mut self) {
        let e = &self.episode;
        draw(
            &mut self.scene,
            &self.orbit,
            &self.canvas,
            e.info(),
            e.uav_trail_m(),
            e.ugv_trail_m(),
        );
    }

    /// Mouse drag in CSS pixels: orbits the chase camera.
    pub fn orbit(&mut self, dx_px: f32, dy_px: f32) {
        self.orbit.drag(dx_px, dy_px);
    }

    /// Multiplies the chase distance (>1 zooms out).
    pub fn zoom(&mut self, factor: f32) {
        self.orbit.zoom_by(factor);
    }

    /// JSON of [`Hud`]: observation, reward, return, time, outcome (null until the end), speeds.
    pub fn hud_json(&self) -> String {
        self.episode.hud_json()
    }

    /// JSON with the config, seed and every action so far, enough to replay the episode.
    pub fn episode_log_json(&self) -> String {
        self.episode.episode_log_json()
    }

    /// Loads a policy checkpoint's bytes (from `GET /api/checkpoints/{id}`); returns
    /// JSON with its algorithm, episodes and whether it flies now or from the next episode.
    pub fn load_policy(&mut self, bytes: &[u8], checkpoint_id: f64) -> Result<String, JsError> {
        if !(checkpoint_id.is_finite() && checkpoint_id >= 0.0 && checkpoint_id.fract() == 0.0) {
            return Err(ViewError::CheckpointId.into());
        }
        let info = self.episode.load_policy(bytes, checkpoint_id as i64)?;
        Ok(serde_json::to_string(&info)?)
    }

    /// The advised run's ACOACH config (JSON, the `acoach` part of its TrainConfig).
    pub fn set_acoach_json(&mut self, json: &str) -> Result<(), JsError> {
        let acoach = serde_json::from_str(json).map_err(ViewError::AcoachConfig)?;
        self.episode.set_acoach(acoach);
        Ok(())
    }

    /// The finished episode as a `POST /api/recordings` body.
    pub fn recording_json(&self) -> Result<String, JsError> {
        Ok(self.episode.recording_json()?)
    }

    /// The finished policy-flown episode as a `POST /api/runs/{id}/advice` body.
    pub fn advised_episode_json(&self) -> Result<String, JsError> {
        Ok(self.episode.advised_episode_json()?)
    }
}

/// A recorded episode re-simulated and played back into a canvas (`/replay/<id>`).
#[wasm_bindgen]
pub struct ReplayView {
    canvas: canvas::CanvasContext,
    scene: scene::Scene,
    orbit: scene::ChaseOrbit,
    playback: Playback,
}

#[wasm_bindgen]
impl ReplayView {
    /// `recording_json` is the body of `GET /api/recordings/{id}`.
    #[wasm_bindgen(constructor)]
    pub fn new(canvas_id: &str, recording_json: &str) -> Result<ReplayView, JsError> {
        let playback = Playback::from_json(recording_json)?;
        let canvas = canvas::CanvasContext::from_canvas_id(canvas_id)?;
        let scene = scene::Scene::new(&canvas.context, scene_geometry(playback.config()));
        Ok(ReplayView { canvas, scene, orbit: scene::ChaseOrbit::default(), playback })
    }

    /// Whether the re-simulation reproduced the recorded final-state hash.
    pub fn verified(&self) -> bool {
        self.playback.verified()
    }
    pub fn replayed_hash(&self) -> String {
        self.playback.replayed_hash().to_string()
    }
    pub fn recorded_hash(&self) -> String {
        self.playback.recorded_hash().to_string()
    }
    pub fn duration_s(&self) -> f32 {
        self.playback.duration_s()
    }
    pub fn steps(&self) -> u32 {
        self.playback.steps() as u32
    }
    /// Shows the state at `t_s` of simulated time.
    pub fn seek(&mut self, t_s: f32) {
        self.playback.seek(t_s);
    }

    /// The vision pipeline's settings as JSON (the recorded run's `config.vision`; absent
    /// fields take their defaults) for the camera panel.
    pub fn set_vision_config(&mut self, vision_json: &str) -> Result<(), JsError> {
        Ok(self.playback.set_vision(&vision_from_json(vision_json)?)?)
    }

    /// The downward camera's grey image at the current time, through the vision pipeline.
    pub fn camera_pixels(&mut self) -> Vec<u8> {
        self.playback.camera_view().frame.pixels.clone()
    }

    /// The camera image's size, the detected and true boxes and the vision estimate, as JSON.
    pub fn camera_json(&mut self) -> String {
        self.playback.camera_json()
    }
    pub fn current_t_s(&self) -> f32 {
        self.playback.current_t_s()
    }

    pub fn render(&mut self) {
        let (uav_trail_m, ugv_trail_m) = self.playback.trails_m(2);
        draw(
            &mut self.scene,
            &self.orbit,
            &self.canvas,
            self.playback.info(),
            &uav_trail_m,
            &ugv_trail_m,
        );
    }

    pub fn orbit(&mut self, dx_px: f32, dy_px: f32) {
        self.orbit.drag(dx_px, dy_px);
    }
    pub fn zoom(&mut self, factor: f32) {
        self.orbit.zoom_by(factor);
    }
    /// JSON of the HUD at the current frame.
    pub fn hud_json(&self) -> String {
        serde_json::to_string(&self.playback.hud()).expect("the HUD record always serialises")
    }
}

/// A run's `config.vision` as the page hands it over (absent fields take their defaults).
fn vision_from_json(vision_json: &str) -> Result<landing_vision::VisionConfig, ViewError> {
    serde_json::from_str(vision_json).map_err(ViewError::VisionConfig)
}
