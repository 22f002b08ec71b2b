//! Health and defaults.

use axum::extract::State;
use axum::Json;
use landing_learn::TrainConfig;
use landing_sim::SimConfig;
use serde::Serialize;
use utoipa::ToSchema;

use crate::app::AppState;

#[derive(Serialize, ToSchema)]
pub struct Health {
    /// Always `ok` when the server answers.
    pub status: &'static str,
    /// The server's version.
    pub version: &'static str,
    /// Whether the dashboard's wasm build is in the web directory (the live view needs it).
    pub wasm_built: bool,
    /// Whether mutating requests need the server's bearer token.
    pub auth_required: bool,
}

#[utoipa::path(get, path = "/api/health", tag = "meta", responses((status = 200, body = Health)))]
pub async fn health(State(s): State<AppState>) -> Json<Health> {
    Json(Health {
        status: "ok",
        version: env!("CARGO_PKG_VERSION"),
        wasm_built: s.web_dir.join("pkg").join("sim_wasm_bg.wasm").is_file(),
        auth_required: s.token.is_some(),
    })
}

/// The simulator's and the trainer's default configurations. Serialised from the types
/// (not through `serde_json::Value`, which would widen every f32 to its f64 digits).
#[derive(Serialize, ToSchema)]
pub struct Defaults {
    /// landing-sim's `SimConfig::default()`.
    #[schema(value_type = Object)]
    pub default: SimConfig,
    #[schema(value_type = Object)]
    pub scenario_a: SimConfig,
    #[schema(value_type = Object)]
    pub scenario_b: SimConfig,
    /// The VI-C test speeds.
    pub test_speeds_mps: [f32; 4],
    /// landing-learn's `TrainConfig::default()`.
    #[schema(value_type = Object)]
    pub train: TrainConfig,
}

#[utoipa::path(get, path = "/api/sim/default-config", tag = "meta", responses((status = 200, body = Defaults)))]
pub async fn default_config() -> Json<Defaults> {
    Json(Defaults {
        default: SimConfig::default(),
        scenario_a: SimConfig::scenario_a(),
        scenario_b: SimConfig::scenario_b(),
        test_speeds_mps: landing_sim::suites::PAPER_SPEEDS_MPS,
        train: TrainConfig::default(),
    })
}
