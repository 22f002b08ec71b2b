//! Web advice (ACOACH, V-B, given from a browser): an advised episode checked against the run
//! it is sent to, and turned into the learner's transitions. Nothing the client reports is
//! taken on trust: the actions are replayed under the run's own simulator config (never one
//! the client chose), the replay must end in the final-state hash the client saw, and every
//! step not marked advised must be the named policy checkpoint's own command. Rewards,
//! observations and |A_e| all come from the replay.

use landing_sim::env::{Action, Outcome};
use landing_sim::replay::{replay_seen_until, ReplayError};
use landing_sim::{SimConfig, StateHash};

use crate::config::TrainConfig;
use crate::nets::{ActionScale, NetSpec};
use crate::policy::PolicyController;
use crate::replay::Transition;
use crate::LearnError;

/// How far (m/s, per component) the action sent for a step not marked advised may be from
/// the policy's command recomputed natively. The simulator is bit-identical across
/// platforms, so the replayed observations are the browser's exactly; what differs is the
/// actor's forward pass, whose matrix products sum in another order (and with or without
/// FMA) in wasm32 than with the native AVX kernels. That is the rounding of one pass, not
/// a drift that accumulates along the episode (the next step's inputs come from the replay,
/// not from the recomputed action): a few f32 ulps of the actor's output times the velocity
/// limit. Measured on five committed policy checkpoints (`docs/results/learning-runs`, 150-75
/// actors, 25,000 steps flown natively, the same inputs through a wasm32 build of
/// `PolicyController` under node): 13-67 % of the output components differ, by at most
/// 1.9e-7 (normalised), 3.9e-7 m/s (native on AVX2+FMA kernels; AVX-512 ones, which sum in
/// yet another order, were not measured). 1e-4 m/s is 250 times that, and physically nothing
/// (2 mm over a 20 s episode), while any real change of a command is far larger.
pub const POLICY_ACTION_TOLERANCE_MPS: f32 = 1e-4;

/// An advised episode as a client reports it.
#[derive(Clone, Copy, Debug)]
pub struct AdviceSubmission<'a> {
    pub seed: u64,
    /// The simulator config the client says it flew; when given, it must equal the run's.
    pub config: Option<&'a SimConfig>,
    /// Executed (vx, vy, vz) per step in m/s, as given to `LandingEnv::step`.
    pub actions: &'a [[f32; 3]],
    /// Per step: whether (smoothed) advice replaced the policy's command.
    pub advised: &'a [bool],
    /// The state hash the client saw after the last step.
    pub final_state_hash: StateHash,
}

/// An advised episode that replayed under the run's simulator and kept to its policy.
#[derive(Clone, Debug)]
pub struct VerifiedAdvice {
    /// One per step, with the replay's observations and rewards and the policy's own action.
    pub transitions: Vec<Transition>,
    pub advised_steps: u32,
    /// Eq. 14's |A_e| (normalised units: the distance between the executed advice and the
    /// policy's action) on each advised step, in step order.
    pub advice_magnitudes: Vec<f32>,
    pub outcome: Outcome,
    /// The largest difference (m/s) between a non-advised step's action and the policy's
    /// recomputed command: how close the client's forward passes came to the native ones.
    pub max_policy_deviation_mps: f32,
}

/// Why an advised episode is refused. The messages name what is wrong and never contain the
/// hash the replay ends in (nor does [`ReplayError::HashMismatch`]), so a client cannot learn
/// it by retrying.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AdviceError {
    #[error(
        "differs from the run's simulator config at `{path}`; advice is replayed under the \
         run's own simulator, so send that config or none"
    )]
    ConfigMismatch { path: String },
    #[error("give 1 to {max} actions (the most steps an episode of this run has), got {given}")]
    ActionCount { given: usize, max: usize },
    #[error("needs one flag per action: {actions} actions, {flags} flags")]
    FlagCount { actions: usize, flags: usize },
    #[error("must be finite numbers")]
    NonFinite { index: usize },
    #[error("not a loadable policy checkpoint: {0}")]
    Checkpoint(LearnError),
    #[error("was not trained with this run's {what}")]
    CheckpointMismatch { what: &'static str },
    /// The run's own stored simulator config does not validate (a server-side fault).
    #[error("the run's simulator config: {0}")]
    RunConfig(landing_sim::ConfigError),
    #[error("does not replay under the run's simulator: {message}")]
    Replay { index: usize, message: String },
    #[error("the episode has not ended after {steps} actions; send a finished episode")]
    Unfinished { steps: usize },
    /// Always a [`ReplayError::HashMismatch`].
    #[error("under the run's simulator: {0}")]
    HashMismatch(ReplayError),
    #[error(
        "step {index} is not marked advised, but its action is {deviation_mps:e} m/s from the \
         policy's command (tolerance {POLICY_ACTION_TOLERANCE_MPS:e} m/s)"
    )]
    NotPolicy { index: usize, deviation_mps: f32 },
}

impl AdviceError {
    /// The field of the submission the error is about (`config`, `actions[3]`, ...).
    pub fn field(&self) -> String {
        match self {
            AdviceError::ConfigMismatch { .. } => "config".into(),
            AdviceError::ActionCount { .. } | AdviceError::Unfinished { .. } => "actions".into(),
            AdviceError::FlagCount { .. } => "advised".into(),
            AdviceError::NonFinite { index }
            | AdviceError::Replay { index, .. }
            | AdviceError::NotPolicy { index, .. } => format!("actions[{index}]"),
            AdviceError::Checkpoint(_) | AdviceError::CheckpointMismatch { .. } => {
                "policy_checkpoint_id".into()
            }
            AdviceError::RunConfig(_) => "run".into(),
            AdviceError::HashMismatch(_) => "final_state_hash".into(),
        }
    }
}

/// The most control steps an episode of `sim` can have: it is truncated at its time limit.
/// A bound, not the exact count (the replay finds that).
pub fn max_episode_steps(sim: &SimConfig) -> usize {
    (f64::from(sim.time_limit_s) * f64::from(sim.control_hz)).ceil() as usize + 1
}

/// Checks an advised episode against the run of `run` (its stored config) and the policy
/// checkpoint it was flown with, and builds its transitions. CPU-bound (one replay and one
/// actor pass per step, ~10 ms for a long episode): call it off an async executor.
pub fn verify(
    run: &TrainConfig,
    checkpoint: &[u8],
    s: &AdviceSubmission<'_>,
) -> Result<VerifiedAdvice, AdviceError> {
    let sim = run.sim_config();
    if let Some(claimed) = s.config {
        if *claimed != sim {
            return Err(AdviceError::ConfigMismatch { path: first_difference(claimed, &sim) });
        }
    }
    sim.validate().map_err(AdviceError::RunConfig)?;
    let max = max_episode_steps(&sim);
    if s.actions.is_empty() || s.actions.len() > max {
        return Err(AdviceError::ActionCount { given: s.actions.len(), max });
    }
    if s.advised.len() != s.actions.len() {
        return Err(AdviceError::FlagCount { actions: s.actions.len(), flags: s.advised.len() });
    }
    if let Some(index) = s.actions.iter().position(|a| a.iter().any(|x| !x.is_finite())) {
        return Err(AdviceError::NonFinite { index });
    }
    let mut policy =
        PolicyController::from_checkpoint(checkpoint).map_err(AdviceError::Checkpoint)?;
    let scale = ActionScale::new(&sim.action_limits, run.action_frame);
    check_checkpoint_fits(policy.header(), run, &scale)?;

    let never = std::sync::atomic::AtomicBool::new(false);
    let perception = run.perception_maker();
    let r = replay_seen_until(&sim, s.seed, s.actions, perception.as_ref(), &never).map_err(
        |e| match e {
            ReplayError::Config(e) => AdviceError::RunConfig(e),
            ReplayError::Empty => AdviceError::ActionCount { given: 0, max },
            // The action count is already bounded by the run's episode length.
            ReplayError::TooCostly { .. } => {
                AdviceError::ActionCount { given: s.actions.len(), max }
            }
            ReplayError::AfterEnd { index, .. }
            | ReplayError::Step { index, .. }
            | ReplayError::Stopped { index } => {
                AdviceError::Replay { index, message: e.to_string() }
            }
            // `replay` does not compare hashes; the check is below, after the ending's.
            e @ ReplayError::HashMismatch { .. } => AdviceError::HashMismatch(e),
        },
    )?;
    let Some(outcome) = r.outcome else {
        return Err(AdviceError::Unfinished { steps: s.actions.len() });
    };
    r.check_final_hash(s.final_state_hash).map_err(AdviceError::HashMismatch)?;

    let mut transitions = Vec::with_capacity(r.steps.len());
    let mut advice_magnitudes = Vec::new();
    let mut max_policy_deviation_mps = 0.0f32;
    let mut obs = r.initial_observation;
    // The previous executed command, normalised: the actor's input in the previous-action
    // mode, computed as the browser's live episode does (`sim-wasm`'s `LiveEpisode::step`).
    let mut prev = [0.0f32; 3];
    for (index, step) in r.steps.iter().enumerate() {
        let policy_action = policy.normalised_action(&obs, &prev);
        // What the browser executes when no advice came (a non-finite output flies as 0).
        let command =
            scale.to_action(policy_action.map(|x| if x.is_finite() { x } else { 0.0 }), &obs);
        let advised = s.advised[index];
        if !advised {
            let sent = s.actions[index];
            let deviation_mps = [command.vx_mps, command.vy_mps, command.vz_mps]
                .iter()
                .zip(sent)
                .map(|(c, a)| (c - a).abs())
                .fold(0.0f32, f32::max);
            // Finite: the sent actions were checked, and the command is clamped to the limits.
            if deviation_mps > POLICY_ACTION_TOLERANCE_MPS {
                return Err(AdviceError::NotPolicy { index, deviation_mps });
            }
            max_policy_deviation_mps = max_policy_deviation_mps.max(deviation_mps);
        }
        let c = step.info.commanded_velocity_mps;
        let action = scale.to_normalised(&Action::new(c[0], c[1], c[2]), &obs);
        if advised {
            let a_e =
                action.iter().zip(&policy_action).map(|(x, y)| (x - y) * (x - y)).sum::<f32>();
            advice_magnitudes.push(a_e.sqrt());
        }
        transitions.push(Transition {
            obs: obs.values,
            prev_action: prev,
            action,
            reward: step.reward,
            next_obs: step.observation.values,
            done: step.terminated || step.truncated,
            advised,
            policy_action,
        });
        prev = action;
        obs = step.observation;
    }
    Ok(VerifiedAdvice {
        transitions,
        advised_steps: advice_magnitudes.len() as u32,
        advice_magnitudes,
        outcome,
        max_policy_deviation_mps,
    })
}

/// A checkpoint of the run has the run's network and velocity limits; anything else was
/// trained elsewhere and its actions mean something else.
fn check_checkpoint_fits(
    header: &crate::policy::PolicyHeader,
    run: &TrainConfig,
    scale: &ActionScale,
) -> Result<(), AdviceError> {
    let net = NetSpec { observation: run.observation, actor_hidden: run.td3.actor_hidden };
    if header.net != net {
        return Err(AdviceError::CheckpointMismatch {
            what: "network (observation, hidden sizes)",
        });
    }
    if header.action_scale != *scale {
        return Err(AdviceError::CheckpointMismatch { what: "action limits and frame" });
    }
    Ok(())
}

/// The first path (`reward.landed_gain`) at which two configs differ, for the error message.
fn first_difference(a: &SimConfig, b: &SimConfig) -> String {
    fn walk(a: &serde_json::Value, b: &serde_json::Value, path: &mut Vec<String>) -> bool {
        use serde_json::Value;
        match (a, b) {
            // Other fields: another kind of thing (a trajectory of another variant).
            (Value::Object(x), Value::Object(y))
                if x.len() != y.len() || x.keys().any(|k| !y.contains_key(k)) =>
            {
                true
            }
            (Value::Object(x), Value::Object(y)) => {
                for (k, va) in x {
                    path.push(k.clone());
                    if walk(va, &y[k], path) {
                        return true;
                    }
                    path.pop();
                }
                false
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
                for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                    path.push(i.to_string());
                    if walk(va, vb, path) {
                        return true;
                    }
                    path.pop();
                }
                false
            }
            _ => a != b,
        }
    }
    let (Ok(a), Ok(b)) = (serde_json::to_value(a), serde_json::to_value(b)) else {
        return "the whole config".into();
    };
    let mut path = Vec::new();
    walk(&a, &b, &mut path);
    if path.is_empty() {
        return "the whole config".into();
    }
    path.join(".")
}

#[cfg(test)]
mod tests {
    use landing_sim::evaluate::Controller;
    use landing_sim::{LandingEnv, PdLander};

    use super::*;
    use crate::tests::tiny;
    use crate::{Algo, Trainer};

    /// A run's config and a policy checkpoint of it, briefly trained.
    fn run_and_checkpoint() -> (TrainConfig, Vec<u8>) {
        let mut cfg = tiny(Algo::Lcs);
        cfg.sim = Some(SimConfig { time_limit_s: 3.0, ..cfg.sim_config() });
        let mut t = Trainer::new(cfg.clone(), crate::default_advisor(&cfg)).unwrap();
        t.run_episode();
        (cfg, t.policy_checkpoint())
    }

    /// An episode flown as the browser flies it: the policy's command, and on every
    /// fourth step from the 5th the PD lander's command as advice.
    fn fly(
        cfg: &TrainConfig,
        checkpoint: &[u8],
        seed: u64,
    ) -> (Vec<[f32; 3]>, Vec<bool>, StateHash) {
        let sim = cfg.sim_config();
        let mut env = LandingEnv::new(sim.clone()).unwrap();
        let mut policy = PolicyController::from_checkpoint(checkpoint).unwrap();
        let scale = policy.header().action_scale;
        let mut pd = PdLander::for_env(&env);
        let mut obs = env.reset(seed);
        let (mut actions, mut advised, mut prev) = (vec![], vec![], [0.0f32; 3]);
        loop {
            let i = actions.len();
            let expert = pd.act(&obs);
            let a = if i >= 4 && i % 4 == 0 {
                expert
            } else {
                scale.to_action(policy.normalised_action(&obs, &prev), &obs)
            };
            actions.push([a.vx_mps, a.vy_mps, a.vz_mps]);
            advised.push(i >= 4 && i % 4 == 0);
            let r = env.step(a).unwrap();
            let c = r.info.commanded_velocity_mps;
            prev = scale.to_normalised(&Action::new(c[0], c[1], c[2]), &obs);
            obs = r.observation;
            if r.terminated || r.truncated {
                return (actions, advised, env.state_hash());
            }
        }
    }

    fn submission<'a>(
        actions: &'a [[f32; 3]],
        advised: &'a [bool],
        hash: StateHash,
    ) -> AdviceSubmission<'a> {
        AdviceSubmission { seed: 21, config: None, actions, advised, final_state_hash: hash }
    }

    fn hash_of(sim: &SimConfig, seed: u64, actions: &[[f32; 3]]) -> StateHash {
        landing_sim::replay::replay(sim, seed, actions).unwrap().final_state_hash
    }

    #[test]
    fn an_honest_episode_is_accepted_with_the_replays_transitions() {
        let (cfg, ck) = run_and_checkpoint();
        let (actions, advised, hash) = fly(&cfg, &ck, 21);
        let v = verify(&cfg, &ck, &submission(&actions, &advised, hash)).unwrap();
        assert_eq!(v.transitions.len(), actions.len());
        let n_advised = advised.iter().filter(|a| **a).count();
        assert!(n_advised > 3, "{n_advised}");
        assert_eq!(v.advised_steps as usize, n_advised);
        assert_eq!(v.advice_magnitudes.len(), n_advised);
        assert!(v.advice_magnitudes.iter().all(|m| m.is_finite() && *m >= 0.0));
        // Natively the recomputed command is the flown one, bit for bit.
        assert_eq!(v.max_policy_deviation_mps, 0.0);
        assert!(v.transitions.last().unwrap().done);
        assert!(v.transitions.iter().zip(&advised).all(|(t, a)| t.advised == *a));
        // The run's own config, sent along, is accepted too.
        let sim = cfg.sim_config();
        let with_config =
            AdviceSubmission { config: Some(&sim), ..submission(&actions, &advised, hash) };
        assert!(verify(&cfg, &ck, &with_config).is_ok());
    }

    #[test]
    fn a_tampered_non_advised_step_is_refused_even_with_a_matching_hash() {
        let (cfg, ck) = run_and_checkpoint();
        let (mut actions, advised, _) = fly(&cfg, &ck, 21);
        let i = 2;
        assert!(!advised[i] && actions.len() > i);
        actions[i][0] += 0.05;
        // The forger recomputes the hash; the replay matches it, the policy does not.
        let hash = hash_of(&cfg.sim_config(), 21, &actions);
        let e = verify(&cfg, &ck, &submission(&actions, &advised, hash)).unwrap_err();
        assert!(matches!(e, AdviceError::NotPolicy { index, .. } if index == i), "{e}");
        assert_eq!(e.field(), format!("actions[{i}]"));
        // Within the tolerance it still counts as the policy's command.
        let (mut actions, advised, _) = fly(&cfg, &ck, 21);
        actions[i][1] += POLICY_ACTION_TOLERANCE_MPS / 4.0;
        let hash = hash_of(&cfg.sim_config(), 21, &actions);
        let v = verify(&cfg, &ck, &submission(&actions, &advised, hash)).unwrap();
        assert!(v.max_policy_deviation_mps > 0.0);
    }

    #[test]
    fn a_wrong_hash_is_refused_without_revealing_the_replayed_one() {
        let (cfg, ck) = run_and_checkpoint();
        let (actions, advised, hash) = fly(&cfg, &ck, 21);
        let given = StateHash::parse("0123456789abcdef").unwrap();
        let e = verify(&cfg, &ck, &submission(&actions, &advised, given)).unwrap_err();
        assert!(matches!(e, AdviceError::HashMismatch(ReplayError::HashMismatch { .. })), "{e}");
        assert_eq!(e.field(), "final_state_hash");
        assert!(e.to_string().contains("does not end in the given state hash"), "{e}");
        assert!(!e.to_string().contains(&hash.to_string()), "{e}");
        assert!(!format!("{e:?}").contains(&hash.to_string()), "{e:?}");
    }

    #[test]
    fn another_simulator_config_is_refused_and_named() {
        let (cfg, ck) = run_and_checkpoint();
        let (actions, advised, hash) = fly(&cfg, &ck, 21);
        let mut sim = cfg.sim_config();
        sim.reward.landed_gain = 1000.0;
        let forged = hash_of(&sim, 21, &actions);
        let s = AdviceSubmission { config: Some(&sim), ..submission(&actions, &advised, forged) };
        let e = verify(&cfg, &ck, &s).unwrap_err();
        assert_eq!(e, AdviceError::ConfigMismatch { path: "reward.landed_gain".into() });
        assert_eq!(e.field(), "config");
        // Without a config the run's is used: the forger's hash does not match it, the
        // honest one does.
        let s = submission(&actions, &advised, forged);
        if forged != hash {
            let e = verify(&cfg, &ck, &s).unwrap_err();
            assert!(matches!(e, AdviceError::HashMismatch(_)), "{e}");
        }
        let other =
            SimConfig { trajectory: SimConfig::scenario_a().trajectory, ..cfg.sim_config() };
        let s = AdviceSubmission { config: Some(&other), ..submission(&actions, &advised, hash) };
        assert!(matches!(
            verify(&cfg, &ck, &s),
            Err(AdviceError::ConfigMismatch { path }) if path == "trajectory"
        ));
    }

    #[test]
    fn malformed_submissions_are_typed_errors() {
        let (cfg, ck) = run_and_checkpoint();
        let (actions, advised, hash) = fly(&cfg, &ck, 21);
        assert!(matches!(
            verify(&cfg, &ck, &submission(&[], &[], hash)),
            Err(AdviceError::ActionCount { given: 0, .. })
        ));
        let e = verify(&cfg, &ck, &submission(&actions, &advised[1..], hash)).unwrap_err();
        assert_eq!(e.field(), "advised");
        let mut nan = actions.clone();
        nan[2][1] = f32::NAN;
        let e = verify(&cfg, &ck, &submission(&nan, &advised, hash)).unwrap_err();
        assert_eq!(e, AdviceError::NonFinite { index: 2 });
        let e = verify(&cfg, &ck, &submission(&actions[..5], &advised[..5], hash)).unwrap_err();
        assert_eq!(e, AdviceError::Unfinished { steps: 5 });
        let mut longer = actions.clone();
        longer.push([0.0; 3]);
        let mut flags = advised.clone();
        flags.push(false);
        let e = verify(&cfg, &ck, &submission(&longer, &flags, hash)).unwrap_err();
        assert!(matches!(e, AdviceError::Replay { index, .. } if index == actions.len()), "{e}");
        let e = verify(&cfg, &b"garbage"[..], &submission(&actions, &advised, hash)).unwrap_err();
        assert_eq!(e.field(), "policy_checkpoint_id");
        // A checkpoint with other velocity limits is another run's.
        let mut other = cfg.clone();
        other.sim.as_mut().unwrap().action_limits.max_horizontal_mps *= 2.0;
        let e = verify(&other, &ck, &submission(&actions, &advised, hash)).unwrap_err();
        assert!(matches!(e, AdviceError::CheckpointMismatch { .. }), "{e}");
    }
}
