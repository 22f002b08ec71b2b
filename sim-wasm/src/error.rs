//! [`ViewError`]: why a browser view could not do what the page asked. It becomes a
//! `JsError` (its message) only at the wasm-bindgen boundary.

use landing_learn::LearnError;
use landing_sim::env::EnvError;
use landing_sim::replay::ReplayError;
use landing_sim::ConfigError;

#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("unknown pilot `{0}`: expected `baseline`, `keyboard` or `policy`")]
    UnknownPilot(String),
    #[error("unknown scenario `{0}`: expected `a`, `b` or `speed-<m/s>`")]
    UnknownScenario(String),
    #[error("unknown perception `{0}`: expected `ground-truth` or `vision`")]
    UnknownPerception(String),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Step(#[from] EnvError),
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// A policy checkpoint that does not load.
    #[error(transparent)]
    Policy(#[from] LearnError),
    #[error("not a recording: {0}")]
    NotARecording(#[source] serde_json::Error),
    #[error("acoach config: {0}")]
    AcoachConfig(#[source] serde_json::Error),
    #[error("vision config: {0}")]
    VisionConfig(#[source] serde_json::Error),
    /// A record that does not serialise (cannot happen with the simulator's types).
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    #[error("checkpoint_id must be a whole number")]
    CheckpointId,
    #[error("the replay pilot cannot fly a live episode")]
    ReplayPilot,
    #[error("no policy checkpoint is loaded")]
    NoPolicy,
    #[error("the keyboard command must be finite")]
    NonFiniteCommand,
    #[error("the episode has not ended yet")]
    NotEnded,
    #[error(
        "another pilot flew part of this episode; only policy-flown episodes can be sent as advice"
    )]
    NotPolicyOnly,
}
