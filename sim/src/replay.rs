//! Re-simulating a recorded episode from its config, seed and action log.
//! Determinism makes this exact: the final state hash of a replay equals the
//! recorder's, on any platform. The server uses it to derive transitions from
//! a browser's episode without trusting any state or reward the browser sent.
//! A replay's cost is known before it starts ([`check_replay_cost`]) and it can be
//! stopped between control steps (the `stop` flag of [`replay_verified_until`]).

use std::sync::atomic::{AtomicBool, Ordering};

use crate::config::{ConfigError, SimConfig};
use crate::env::{Action, EnvError, LandingEnv, Observation, Outcome, StepResult};
use crate::hash::StateHash;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("the action log is empty")]
    Empty,
    #[error("action {index} comes after the episode ended at step {ended_at}")]
    AfterEnd { index: usize, ended_at: usize },
    #[error("action {index}: {source}")]
    Step { index: usize, source: EnvError },
    /// The replay ends in another state than `recorded`. Neither the message nor the
    /// fields hold the hash the replay ends in: a client that sent `recorded` must not
    /// learn the right one by retrying.
    #[error("replayed for {steps} actions, the episode does not end in the given state hash")]
    HashMismatch { steps: usize, recorded: StateHash },
    #[error("replaying this log takes {physics_steps} physics steps (actions times physics_hz / control_hz); at most {limit} are replayed")]
    TooCostly { physics_steps: u64, limit: u64 },
    #[error("the replay was stopped before action {index}")]
    Stopped { index: usize },
}

/// The most physics steps one replay may take: 20,000 control steps at the default
/// 10 physics steps each (1,000 s of flight at 20 Hz, about half a second of one core).
/// A config with a high `physics_hz` or a low `control_hz` gets proportionally fewer
/// control steps.
pub const MAX_REPLAY_PHYSICS_STEPS: u64 = 200_000;

/// Physics steps a replay of `n_actions` control steps takes under `cfg`.
pub fn replay_cost(cfg: &SimConfig, n_actions: usize) -> u64 {
    n_actions as u64 * u64::from(cfg.substeps())
}

/// Validates `cfg` and checks, before any simulation, that replaying `n_actions`
/// under it stays within [`MAX_REPLAY_PHYSICS_STEPS`]; returns the cost.
pub fn check_replay_cost(cfg: &SimConfig, n_actions: usize) -> Result<u64, ReplayError> {
    cfg.validate()?;
    let physics_steps = replay_cost(cfg, n_actions);
    if physics_steps > MAX_REPLAY_PHYSICS_STEPS {
        return Err(ReplayError::TooCostly { physics_steps, limit: MAX_REPLAY_PHYSICS_STEPS });
    }
    Ok(physics_steps)
}

#[derive(Clone, Debug)]
pub struct Replay {
    pub initial_observation: Observation,
    pub steps: Vec<StepResult>,
    pub final_state_hash: StateHash,
    pub outcome: Option<Outcome>,
}

impl Replay {
    /// Checks that the replay ends in the `recorded` final state.
    pub fn check_final_hash(&self, recorded: StateHash) -> Result<(), ReplayError> {
        if self.final_state_hash != recorded {
            return Err(ReplayError::HashMismatch { steps: self.steps.len(), recorded });
        }
        Ok(())
    }
}

/// Replays `actions` (m/s, world frame, as given to `step`) from `seed`.
pub fn replay(cfg: &SimConfig, seed: u64, actions: &[[f32; 3]]) -> Result<Replay, ReplayError> {
    replay_until(cfg, seed, actions, &AtomicBool::new(false))
}

/// [`replay`], stopped with [`ReplayError::Stopped`] before the next control step once
/// `stop` is set (by a caller whose answer is no longer wanted).
pub fn replay_until(
    cfg: &SimConfig,
    seed: u64,
    actions: &[[f32; 3]],
    stop: &AtomicBool,
) -> Result<Replay, ReplayError> {
    replay_seen_until(cfg, seed, actions, &crate::perception::GroundTruth, stop)
}

/// [`replay_until`] where the observations come from `perception` (what the policy saw in
/// a run with vision); the physics, and so the hashes, do not depend on it.
pub fn replay_seen_until(
    cfg: &SimConfig,
    seed: u64,
    actions: &[[f32; 3]],
    perception: &dyn crate::perception::MakePerception,
    stop: &AtomicBool,
) -> Result<Replay, ReplayError> {
    if actions.is_empty() {
        return Err(ReplayError::Empty);
    }
    let mut env = LandingEnv::seen_through(cfg.clone(), perception)?;
    let initial_observation = env.reset(seed);
    let mut steps = Vec::with_capacity(actions.len());
    for (index, a) in actions.iter().enumerate() {
        if env.is_done() {
            return Err(ReplayError::AfterEnd { index, ended_at: index });
        }
        if stop.load(Ordering::Relaxed) {
            return Err(ReplayError::Stopped { index });
        }
        let r = env
            .step(Action::new(a[0], a[1], a[2]))
            .map_err(|source| ReplayError::Step { index, source })?;
        steps.push(r);
    }
    let last = steps.last().map(|s| (s.info.state_hash, s.info.outcome));
    let (final_state_hash, outcome) = last.unwrap_or_default();
    Ok(Replay { initial_observation, steps, final_state_hash, outcome })
}

/// Replays and checks the recorded final hash.
pub fn replay_verified(
    cfg: &SimConfig,
    seed: u64,
    actions: &[[f32; 3]],
    recorded_hash: StateHash,
) -> Result<Replay, ReplayError> {
    replay_verified_until(cfg, seed, actions, recorded_hash, &AtomicBool::new(false))
}

/// [`replay_verified`] that stops once `stop` is set (see [`replay_until`]).
pub fn replay_verified_until(
    cfg: &SimConfig,
    seed: u64,
    actions: &[[f32; 3]],
    recorded_hash: StateHash,
    stop: &AtomicBool,
) -> Result<Replay, ReplayError> {
    let r = replay_until(cfg, seed, actions, stop)?;
    r.check_final_hash(recorded_hash)?;
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::Controller;
    use crate::PdLander;

    #[test]
    fn a_recorded_episode_replays_to_the_same_hash() {
        let cfg = SimConfig::scenario_b();
        let mut env = LandingEnv::new(cfg.clone()).unwrap();
        let mut pd = PdLander::for_env(&env);
        let mut obs = env.reset(12);
        let mut actions = vec![];
        let hash = loop {
            let a = pd.act(&obs);
            actions.push([a.vx_mps, a.vy_mps, a.vz_mps]);
            let r = env.step(a).unwrap();
            obs = r.observation;
            if r.info.outcome.is_some() {
                break r.info.state_hash;
            }
        };
        let r = replay_verified(&cfg, 12, &actions, hash).unwrap();
        assert_eq!(r.steps.len(), actions.len());
        assert!(r.outcome.is_some());
        assert!(matches!(
            replay_verified(&cfg, 13, &actions, hash),
            Err(ReplayError::HashMismatch { .. } | ReplayError::AfterEnd { .. })
        ));
        let mut longer = actions.clone();
        longer.push([0.0; 3]);
        assert!(matches!(replay(&cfg, 12, &longer), Err(ReplayError::AfterEnd { .. })));
        assert_eq!(replay(&cfg, 12, &[]).unwrap_err(), ReplayError::Empty);
        assert!(matches!(
            replay(&cfg, 12, &[[f32::NAN, 0.0, 0.0]]),
            Err(ReplayError::Step { index: 0, .. })
        ));
        let stopped = AtomicBool::new(true);
        assert_eq!(
            replay_verified_until(&cfg, 12, &actions, hash, &stopped).unwrap_err(),
            ReplayError::Stopped { index: 0 }
        );
    }

    #[test]
    fn a_hash_mismatch_never_tells_the_hash_the_replay_ends_in() {
        let cfg = SimConfig::scenario_b();
        let actions = [[0.0, 0.0, -0.5]; 5];
        let replayed = replay(&cfg, 3, &actions).unwrap().final_state_hash;
        let given = StateHash::parse("0123456789abcdef").unwrap();
        assert_ne!(replayed, given);
        let e = replay_verified(&cfg, 3, &actions, given).unwrap_err();
        assert_eq!(e, ReplayError::HashMismatch { steps: 5, recorded: given });
        for text in [e.to_string(), format!("{e:?}")] {
            assert!(!text.contains(&replayed.to_string()), "{text}");
        }
        assert!(e.to_string().contains("5 actions"), "{e}");
    }

    #[test]
    fn a_replay_costs_its_actions_times_the_physics_steps_per_action() {
        let cfg = SimConfig::default(); // 200 Hz physics, 20 Hz control
        assert_eq!(check_replay_cost(&cfg, 20_000), Ok(200_000));
        assert!(matches!(
            check_replay_cost(&cfg, 20_001),
            Err(ReplayError::TooCostly { physics_steps: 200_010, limit: MAX_REPLAY_PHYSICS_STEPS })
        ));
        // The expensive config of a hostile client: 5000 physics steps per action.
        let costly =
            SimConfig { physics_hz: 5000.0, control_hz: 1.0, time_limit_s: 3600.0, ..cfg.clone() };
        assert!(matches!(
            check_replay_cost(&costly, 3600),
            Err(ReplayError::TooCostly { physics_steps: 18_000_000, .. })
        ));
        let bad = SimConfig { control_hz: 0.0, ..cfg };
        assert!(matches!(check_replay_cost(&bad, 1), Err(ReplayError::Config(_))));
    }
}
