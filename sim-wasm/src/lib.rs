//! The browser face of the simulator, and the only crate that knows wasm-bindgen:
//! the golden hashes of an episode and of camera frames (to prove wasm32 == native), a step-rate benchmark, and
//! `LiveView` (wasm32 only), which flies an episode in real time and draws it with three-d into
//! a page's canvas. The page's JavaScript owns the animation loop.
#![forbid(unsafe_code)]

#[cfg(target_arch = "wasm32")]
mod canvas;
mod episode;
mod error;
#[cfg(target_arch = "wasm32")]
mod live_view;
mod playback;
#[cfg(target_arch = "wasm32")]
mod scene;

use landing_sim::SimConfig;
use wasm_bindgen::prelude::*;

pub use episode::{Hud, LiveEpisode, Pilot, PolicyInfo};
pub use error::ViewError;
#[cfg(target_arch = "wasm32")]
pub use live_view::{LiveView, ReplayView};
pub use playback::Playback;

/// The golden episode's trajectory hash (hex); equal to the native build's by design.
#[wasm_bindgen]
pub fn golden_episode_hash(seed: u64) -> String {
    landing_sim::golden::golden_episode_hash(seed)
}

/// The golden vision episode's hash (hex): frames, detections, depth and velocity
/// estimates; equal to the native build's by design.
#[wasm_bindgen]
pub fn golden_vision_episode_hash(seed: u64) -> String {
    landing_vision::golden::golden_vision_episode_hash(seed)
}

/// The golden camera frames' hash (hex); equal to the native build's by design.
#[wasm_bindgen]
pub fn golden_frame_hash(seed: u64) -> String {
    landing_sim::golden::golden_frame_hash(seed)
}

/// Control steps per second of the baseline flying default-config episodes here.
#[wasm_bindgen]
pub fn bench_steps_per_second(n_steps: u32) -> Result<f64, JsError> {
    Ok(episode::bench_steps_per_second(n_steps, now_ms)?)
}

/// Control steps per second here with a policy checkpoint (its bytes) flying.
#[wasm_bindgen]
pub fn bench_policy_steps_per_second(checkpoint: &[u8], n_steps: u32) -> Result<f64, JsError> {
    Ok(episode::bench_policy_steps_per_second(checkpoint, n_steps, now_ms)?)
}

/// The page's scenario names, as a JSON `SimConfig`: `a`, `b`, `speed-<m/s>`.
#[wasm_bindgen]
pub fn scenario_config_json(name: &str) -> Result<String, JsError> {
    Ok(serde_json::to_string(&scenario_config(name)?)?)
}

fn scenario_config(name: &str) -> Result<SimConfig, ViewError> {
    match name {
        "a" => Ok(SimConfig::scenario_a()),
        "b" => Ok(SimConfig::scenario_b()),
        _ => {
            let speed = name
                .strip_prefix("speed-")
                .and_then(|s| s.parse::<f32>().ok())
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| ViewError::UnknownScenario(name.to_string()))?;
            Ok(SimConfig::test_speed(speed))
        }
    }
}

/// A millisecond clock: `performance.now()` where there is one (browsers, node), else `Date.now()`.
fn now_ms() -> f64 {
    let performance = js_sys::Reflect::get(&js_sys::global(), &JsValue::from_str("performance"))
        .ok()
        .filter(|p| p.is_object());
    let now = performance.as_ref().and_then(|p| {
        let f = js_sys::Reflect::get(p, &JsValue::from_str("now"))
            .ok()?
            .dyn_into::<js_sys::Function>()
            .ok()?;
        f.call0(p).ok()?.as_f64()
    });
    now.unwrap_or_else(js_sys::Date::now)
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
        assert!(scenario_config("c").unwrap_err().to_string().contains("`c`"));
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
