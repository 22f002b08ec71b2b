//! Landing Lab's Landing Control System (paper sections II-A, V, VI-A/B): TD3,
//! MCTD3 (prioritized replay, mandatory sampling, TD-error discriminator) and
//! ACOACH (corrective advice with eq. 15's smoother and eq. 14's adaptive rate),
//! on burn 0.22, trained on `landing-sim`.
//!
//! Architecture invariant: this crate knows neither HTTP, JSON-over-the-wire nor
//! SQL; it is an API boundary used by the server's job runner and the CLI.
//!
//! # Interface for the server and the command line
//! - [`TrainConfig`] (serde, `Default`, [`TrainConfig::validate`] -> [`ConfigError`]
//!   naming the field): algorithm (`td3`, `td3-acoach`, `mctd3`, `lcs`), scenario,
//!   episodes, seed, observation mode, optional [`landing_sim::SimConfig`] override,
//!   and the [`Td3Config`], [`Mctd3Config`], [`AcoachConfig`] sub-configs with the
//!   paper's values (see [`config`] for the sources and the resolved inconsistencies).
//! - [`Trainer::new`]`(cfg, advisor)`; [`Trainer::run_episode`] runs one episode and
//!   its updates and returns [`EpisodeMetrics`]; [`Trainer::episodes_done`];
//!   [`Trainer::is_finished`].
//! - [`Trainer::save_state`] -> bytes holding everything (networks, targets,
//!   optimizer moments, both buffers with priorities, RNG state, counters);
//!   [`Trainer::resume`]`(cfg, advisor, &bytes)` continues bit-for-bit (tested).
//! - [`Trainer::policy_checkpoint`] -> actor-only bytes (a JSON header and the
//!   burnpack record); [`PolicyController::from_checkpoint`] loads them from bytes
//!   (natively or in wasm) and implements [`landing_sim::evaluate::Controller`].
//!   A corrupt checkpoint or weights of other shapes give [`LearnError`], never a panic.
//! - [`Advisor`] (per step, may return a corrective action) with [`NoAdvisor`],
//!   [`ScriptedAdvisor`] (a simulated expert: sparse, delayed, noisy PD corrections
//!   for the first `acoach.advised_episodes` episodes) and [`ChannelAdvisor`]
//!   (fed through an `std::sync::mpsc` channel). Advice is used only by the
//!   `td3-acoach` and `lcs` algorithms.
//! - [`advice::verify`] checks an advised episode from a browser against its run (replayed
//!   under the run's own simulator, the reported hash, every non-advised step equal to the
//!   policy checkpoint's command) and gives its [`Transition`]s, or an [`AdviceError`];
//!   [`Trainer::ingest_advised_transitions`] feeds them into B/B_v and ACOACH.
//!
//! [`Trainer`] is `Send`. Training episode seeds use [`trainer::TRAIN_SEED_SALT`],
//! which differs from [`landing_sim::evaluate::EVAL_SEED_SALT`].
//!
//! # Determinism
//! Everything random comes from seeded ChaCha streams (weights are initialised
//! from our own stream, not burn's global RNG) and the flex backend runs on one
//! thread, so the same config and seed give the same run.

pub mod adam;
pub mod advice;
pub mod advisor;
pub mod agent;
pub mod config;
pub mod driver;
pub mod linear;
pub mod nets;
pub mod policy;
pub mod replay;
pub mod state;
pub mod stored_config;
pub mod trainer;

pub use advice::{AdviceError, AdviceSubmission, VerifiedAdvice, POLICY_ACTION_TOLERANCE_MPS};
pub use advisor::{
    gaussian, ActionSmoother, AdviceRequest, Advisor, ChannelAdvisor, NoAdvisor, ScriptedAdvisor,
};
pub use config::{
    AcoachConfig, ActionFrame, Algo, ConfigError, DiscriminatorMode, Mctd3Config, ObservationMode,
    Scenario, Td3Config, TrainConfig, ValidationConfig,
};
pub use driver::{drive, DriveEnd, DriveOptions, RunSink};
pub use policy::{PolicyController, PolicyHeader};
pub use replay::Transition;
pub use trainer::{BestPolicy, EpisodeMetrics, PhaseTimes, Trainer};

/// Errors of the learning crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LearnError {
    /// A bad field of the training config, or of its simulator's (`sim.`...).
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("invalid policy checkpoint: {0}")]
    Checkpoint(String),
    #[error("invalid trainer state: {0}")]
    State(String),
    #[error("burn record: {0}")]
    Record(String),
    #[error("invalid data: {0}")]
    Format(#[from] state::StateError),
}

/// The advisor a run of `cfg` gets by default: the scripted expert for the
/// ACOACH algorithms, none otherwise.
pub fn default_advisor(cfg: &TrainConfig) -> Box<dyn Advisor + Send> {
    if cfg.algo.uses_acoach() {
        let dt = 1.0 / cfg.sim_config().control_hz;
        Box::new(ScriptedAdvisor::new(
            &cfg.acoach,
            landing_sim::rng::derive_seed(cfg.seed, 0xad_71ce, 0),
            dt,
        ))
    } else {
        Box::new(NoAdvisor)
    }
}

#[cfg(test)]
mod tests;
