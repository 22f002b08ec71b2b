//! The browser face of the simulator, and the only crate that knows wasm-bindgen:
//! the golden hash (to prove wasm32 == native), a step-rate benchmark, and
//! [`LiveView`], which flies an episode in real time and draws it with three-d into
//! a page's canvas. The page's JavaScript owns the animation loop.

#[cfg(target_arch = "wasm32")]
mod canvas;
mod episode;
mod scene;

use landing_sim::SimConfig;
use wasm_bindgen::prelude::*;

pub use episode::{Hud, LiveEpisode, Pilot};

/// The golden episode's trajectory hash (hex); equal to the native build's by design.
#[wasm_bindgen]
pub fn golden_episode_hash(seed: u64) -> String {
    landing_sim::golden::golden_episode_hash(seed)
}

/// Control steps per second of the baseline flying default-config episodes here.
#[wasm_bindgen]
pub fn bench_steps_per_second(n_steps: u32) -> Result<f64, JsError> {
    episode::bench_steps_per_second(n_steps, now_ms).map_err(|e| JsError::new(&e))
}

/// The page's scenario names, as a JSON `SimConfig`: `a`, `b`, `speed-<m/s>`.
#[wasm_bindgen]
pub fn scenario_config_json(name: &str) -> Result<String, JsError> {
    let config = scenario_config(name).map_err(|e| JsError::new(&e))?;
    serde_json::to_string(&config).map_err(|e| JsError::new(&e.to_string()))
}

fn scenario_config(name: &str) -> Result<SimConfig, String> {
    match name {
        "a" => Ok(SimConfig::scenario_a()),
        "b" => Ok(SimConfig::scenario_b()),
        _ => {
            let speed = name
                .strip_prefix("speed-")
                .and_then(|s| s.parse::<f32>().ok())
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| format!("unknown scenario `{name}`: expected `a`, `b` or `speed-<m/s>`"))?;
            Ok(SimConfig::test_speed(speed))
        }
    }
}

/// A millisecond clock: `performance.now()` where there is one, else `Date.now()`.
fn now_ms() -> f64 {
    let performance = js_sys::Reflect::get(&js_sys::global(), &JsValue::from_str("performance")).ok();
    match performance.and_then(|p| p.dyn_into::<web_sys::Performance>().ok()) {
        Some(p) => p.now(),
        None => js_sys::Date::now(),
    }
}

#[cfg_attr(not(target_arch = "wasm32"), allow(dead_code))]
fn parse_config(json: &str) -> Result<SimConfig, JsError> {
    SimConfig::from_json(json).map_err(|e| JsError::new(&e.to_string()))
}

#[cfg_attr(not(target_arch = "wasm32"), allow(dead_code))]
fn scene_geometry(config: &SimConfig) -> scene::SceneGeometry {
    let u = &config.ugv;
    let c = &config.camera;
    scene::SceneGeometry {
        chassis_length_m: u.chassis_length_m,
        chassis_width_m: u.chassis_width_m,
        chassis_height_m: u.chassis_height_m,
        lp_length_m: u.lp_length_m,
        lp_width_m: u.lp_width_m,
        lp_thickness_m: u.lp_thickness_m,
        safe_zone_fraction: u.safe_zone_fraction,
        camera_half_angle_rad: c.fov_deg.to_radians() * 0.5,
        camera_aspect: c.image_height_px as f32 / c.image_width_px.max(1) as f32,
    }
}

/// A live episode drawn into a canvas (wasm32 only: it needs a browser's WebGL2).
#[cfg(target_arch = "wasm32")]
#[wasm_bindgen]
pub struct LiveView {
    canvas: canvas::CanvasContext,
    scene: scene::Scene,
    orbit: scene::ChaseOrbit,
    episode: LiveEpisode,
}

#[cfg(target_arch = "wasm32")]
#[wasm_bindgen]
impl LiveView {
    /// `config_json` is a serialised `SimConfig`; `"{}"` means the defaults.
    #[wasm_bindgen(constructor)]
    pub fn new(canvas_id: &str, config_json: &str) -> Result<LiveView, JsError> {
        let config = parse_config(config_json)?;
        let canvas = canvas::CanvasContext::from_canvas_id(canvas_id)?;
        let scene = scene::Scene::new(&canvas.context, scene_geometry(&config));
        let episode = LiveEpisode::new(config, 0).map_err(|e| JsError::new(&e))?;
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
        self.episode.set_config(config).map_err(|e| JsError::new(&e))?;
        self.scene.forget_heading();
        Ok(())
    }

    /// Steps the episode by `dt_s` of simulated time (the page scales real time by
    /// its speed factor). `mode` is `baseline` or `keyboard`; the velocity
    /// (world frame, m/s) is used only by `keyboard`. Returns the control steps run.
    pub fn advance(&mut self, dt_s: f64, mode: &str, vx: f32, vy: f32, vz: f32) -> Result<u32, JsError> {
        let pilot = Pilot::parse(mode).map_err(|e| JsError::new(&e))?;
        self.episode.advance(dt_s, pilot, [vx, vy, vz]).map_err(|e| JsError::new(&e))
    }

    pub fn render(&mut self) {
        let info = self.episode.info();
        let frame = scene::SceneFrame {
            uav_position_m: info.uav.position_m,
            uav_rotation_xyzw: info.uav.rotation_xyzw,
            ugv_position_m: info.ugv.position_m,
            ugv_yaw_rad: info.ugv.yaw_rad,
            uav_trail_m: self.episode.uav_trail_m(),
            ugv_trail_m: self.episode.ugv_trail_m(),
        };
        let (width_px, height_px) = self.canvas.size_px();
        self.scene.render(&frame, &self.orbit, width_px, height_px);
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenario_names_map_to_configs() {
        assert_eq!(scenario_config("a").unwrap(), SimConfig::scenario_a());
        assert_eq!(scenario_config("b").unwrap(), SimConfig::scenario_b());
        assert_eq!(scenario_config("speed-0.5").unwrap(), SimConfig::test_speed(0.5));
        assert_eq!(scenario_config("speed-0").unwrap(), SimConfig::test_speed(0.0));
        assert!(scenario_config("speed--1").is_err());
        assert!(scenario_config("c").unwrap_err().contains("`c`"));
    }

    #[test]
    fn every_scenario_config_round_trips_through_json() {
        for name in ["a", "b", "speed-0", "speed-0.2", "speed-0.5", "speed-1.0"] {
            let config = scenario_config(name).unwrap();
            let json = serde_json::to_string(&config).unwrap();
            assert_eq!(SimConfig::from_json(&json).unwrap(), config, "{name}");
        }
        assert_eq!(SimConfig::from_json("{}").unwrap(), SimConfig::default());
    }
}
