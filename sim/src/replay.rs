//! Re-simulating a recorded episode from its config, seed and action log.
//! Determinism makes this exact: the final state hash of a replay equals the
//! recorder's, on any platform. The server uses it to derive transitions from
//! a browser's episode without trusting any state or reward the browser sent.

use crate::config::{ConfigError, SimConfig};
use crate::env::{Action, EnvError, LandingEnv, Observation, Outcome, StepResult};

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
    #[error("the replay ends with state hash {replayed}, the recording says {recorded}")]
    HashMismatch { replayed: String, recorded: String },
}

#[derive(Clone, Debug)]
pub struct Replay {
    pub initial_observation: Observation,
    pub steps: Vec<StepResult>,
    pub final_state_hash: String,
    pub outcome: Option<Outcome>,
}

/// Replays `actions` (m/s, world frame, as given to `step`) from `seed`.
pub fn replay(cfg: &SimConfig, seed: u64, actions: &[[f32; 3]]) -> Result<Replay, ReplayError> {
    if actions.is_empty() {
        return Err(ReplayError::Empty);
    }
    let mut env = LandingEnv::new(cfg.clone())?;
    let initial_observation = env.reset(seed);
    let mut steps = Vec::with_capacity(actions.len());
    for (index, a) in actions.iter().enumerate() {
        if env.is_done() {
            return Err(ReplayError::AfterEnd { index, ended_at: index });
        }
        let r = env
            .step(Action::new(a[0], a[1], a[2]))
            .map_err(|source| ReplayError::Step { index, source })?;
        steps.push(r);
    }
    let last = steps.last().map(|s| (s.info.state_hash.clone(), s.info.outcome));
    let (final_state_hash, outcome) = last.unwrap_or_default();
    Ok(Replay { initial_observation, steps, final_state_hash, outcome })
}

/// Replays and checks the recorded final hash.
pub fn replay_verified(
    cfg: &SimConfig,
    seed: u64,
    actions: &[[f32; 3]],
    recorded_hash: &str,
) -> Result<Replay, ReplayError> {
    let r = replay(cfg, seed, actions)?;
    if r.final_state_hash != recorded_hash {
        return Err(ReplayError::HashMismatch {
            replayed: r.final_state_hash,
            recorded: recorded_hash.to_string(),
        });
    }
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
        let r = replay_verified(&cfg, 12, &actions, &hash).unwrap();
        assert_eq!(r.steps.len(), actions.len());
        assert!(r.outcome.is_some());
        assert!(matches!(
            replay_verified(&cfg, 13, &actions, &hash),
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
    }
}
