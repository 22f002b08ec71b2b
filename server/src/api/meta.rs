//! Health and defaults.

use axum::extract::State;
use axum::Json;
use landing_sim::SimConfig;
use serde_json::json;

use crate::app::AppState;

#[utoipa::path(get, path = "/api/health", tag = "meta", responses((status = 200, body = Object)))]
pub async fn health(State(s): State<AppState>) -> Json<serde_json::Value> {
    Json(json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "wasm_built": s.web_dir.join("pkg").is_dir(),
        "auth_required": s.token.is_some(),
    }))
}

/// The simulator's and the trainer's default configurations.
#[utoipa::path(get, path = "/api/sim/default-config", tag = "meta", responses((status = 200, body = Object)))]
pub async fn default_config() -> Json<serde_json::Value> {
    Json(json!({
        "default": SimConfig::default(),
        "scenario_a": SimConfig::scenario_a(),
        "scenario_b": SimConfig::scenario_b(),
        "test_speeds_mps": [0.0, 0.2, 0.5, 1.0],
        "train": landing_learn::TrainConfig::default(),
    }))
}
