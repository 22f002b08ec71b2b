//! The one training loop all four algorithms share: an episode on the
//! simulator (exploration, advice, ACOACH updates), then the TD3/MCTD3 updates;
//! plus saving and resuming everything it holds.

use landing_sim::perception::{ExactPerception, Perception as _};
use landing_sim::rng::derive_seed;
use landing_sim::{Action, LandingEnv, Outcome, StateHash};
use rand::distr::Bernoulli;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::advisor::{gaussian, ActionSmoother, AdviceRequest, Advisor};
use crate::agent::{Batch, Learner, UpdateStats};
use crate::config::TrainConfig;
use crate::nets::{features, ActionScale};
use crate::policy::PolicyController;
use crate::replay::{ReplayBuffer, Transition};
use crate::state::{write_container, Container, Reader, Writer};
use crate::LearnError;

/// Salt of training episode seeds; differs from [`landing_sim::evaluate::EVAL_SEED_SALT`],
/// so no test episode repeats a training episode.
pub const TRAIN_SEED_SALT: u64 = 0x7a1_7a1;
const _: () = assert!(TRAIN_SEED_SALT != landing_sim::evaluate::EVAL_SEED_SALT);

const STATE_MAGIC: &[u8; 8] = b"LLTRAIN1";
/// Prefix of the saved sections of the learner at the best validation.
const BEST_LEARNER_PREFIX: &str = "best_learner.";

/// What one training episode did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    pub episode_idx: usize,
    pub seed: u64,
    pub episode_return: f32,
    pub success: bool,
    pub outcome: Outcome,
    /// Where the UAV came down in the LP frame (x along the UGV's heading), if it reached the LP's height.
    pub landing_point_lp_m: Option<[f32; 2]>,
    pub landing_distance_m: Option<f32>,
    pub time_s: f32,
    pub steps: u32,
    pub advised_steps: u32,
    /// Gradient updates after this episode (TD3/MCTD3; ACOACH steps are counted in `advised_steps`).
    pub updates: u32,
    pub updates_total: u64,
    pub mean_critic_loss: Option<f32>,
    /// Mean actor loss over this episode's policy updates (every `td3.policy_delay`-th).
    #[serde(default)]
    pub mean_actor_loss: Option<f32>,
    /// Mean Q1(s, a) over this episode's update batches.
    #[serde(default)]
    pub mean_q: Option<f32>,
    /// Mean |TD error| (|y - Q1(s, a)|) over this episode's update batches.
    #[serde(default)]
    pub mean_abs_td_error: Option<f32>,
    /// After validation episodes: the policy's mean success over the validation speeds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation_success_rate: Option<f64>,
    /// After validation episodes: the mean landing distance over the validation's landings
    /// (weighted by landings per speed; none if it landed none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation_landing_distance_m: Option<f64>,
    /// That validation fell `validation.rollback_drop` below the best and the learner went
    /// back to its state at the best validation.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub rolled_back: bool,
    /// The executed commands (m/s, as given to the simulator) and the final state
    /// hash: with `seed` and the run's sim config, a replayable recording of the
    /// episode. Kept out of metrics.jsonl.
    #[serde(skip)]
    pub actions_mps: Vec<[f32; 3]>,
    #[serde(skip)]
    pub final_state_hash: StateHash,
}

/// Sums over one episode's updates, for its mean losses, Q and TD error.
#[derive(Default)]
struct UpdateSums {
    updates: u32,
    actor_updates: u32,
    critic_loss: f32,
    actor_loss: f32,
    q: f32,
    abs_td_error: f32,
}

impl UpdateSums {
    fn add(&mut self, s: &UpdateStats) {
        self.updates += 1;
        self.critic_loss += s.critic_loss;
        self.q += s.mean_q;
        let n = s.td_errors.len().max(1) as f32;
        self.abs_td_error += s.td_errors.iter().map(|e| e.abs()).sum::<f32>() / n;
        if let Some(a) = s.actor_loss {
            self.actor_updates += 1;
            self.actor_loss += a;
        }
    }

    fn mean(&self, sum: f32, n: u32) -> Option<f32> {
        (n > 0).then(|| sum / n as f32)
    }
}

/// Serialised counters and random state.
#[derive(Serialize, Deserialize)]
struct Meta {
    version: u32,
    /// Stored with its own version (`stored_config`), so an old state resumes as trained.
    #[serde(with = "crate::stored_config")]
    config: TrainConfig,
    episodes_done: usize,
    total_steps: u64,
    updates_done: u64,
    rng: ChaCha8Rng,
    /// Absent from states saved before it existed; then the best's success stands in.
    #[serde(default)]
    highest_validation_success: Option<f64>,
}

/// A training run in progress. `Send`: the server runs it on a worker thread.
pub struct Trainer {
    cfg: TrainConfig,
    env: LandingEnv,
    learner: Learner,
    buffer: ReplayBuffer,
    mandatory: Option<ReplayBuffer>,
    rng: ChaCha8Rng,
    advisor: Box<dyn Advisor + Send>,
    scale: ActionScale,
    smoother: ActionSmoother,
    episodes_done: usize,
    total_steps: u64,
    best: Option<BestPolicy>,
    /// The learner's sections at the best validation, kept when `validation.rollback_drop` > 0.
    best_learner: Option<Vec<(&'static str, Vec<u8>)>>,
    /// The highest mean validation success so far (`validation.success_tolerance`).
    highest_validation_success: f64,
    /// Wall time per phase, when asked for ([`Trainer::time_phases`]).
    phase_times: Option<PhaseTimes>,
}

/// Where a trainer's wall time went: flying the training episodes (policy forward
/// passes, advice, physics), the gradient updates after them, and validation. Native
/// only: `std::time::Instant` has no clock on wasm32.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    pub episodes_s: f64,
    pub updates_s: f64,
    pub validation_s: f64,
}

/// A phase's clock: `Some(start)` when timing, nothing on wasm32 or when not asked.
#[derive(Clone, Copy)]
struct PhaseClock(#[cfg(not(target_arch = "wasm32"))] Option<std::time::Instant>);

impl PhaseClock {
    fn start(on: bool) -> PhaseClock {
        #[cfg(not(target_arch = "wasm32"))]
        return PhaseClock(on.then(std::time::Instant::now));
        #[cfg(target_arch = "wasm32")]
        {
            let _ = on;
            PhaseClock()
        }
    }

    fn seconds(self) -> f64 {
        #[cfg(not(target_arch = "wasm32"))]
        return self.0.map_or(0.0, |t| t.elapsed().as_secs_f64());
        #[cfg(target_arch = "wasm32")]
        0.0
    }
}

/// The best policy by validation so far.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BestPolicy {
    /// Episodes trained when it was validated.
    pub episodes: usize,
    pub mean_success_rate: f64,
    /// Mean landing distance over the validation landings (tie-break: smaller is better).
    pub mean_landing_distance_m: Option<f64>,
    #[serde(skip)]
    pub checkpoint: Vec<u8>,
}

impl BestPolicy {
    /// Whether this validated policy replaces `best`, given the highest validation success
    /// seen so far (this one included) and `validation.success_tolerance`: success rates
    /// within the tolerance of the highest count as equal and the smaller mean landing
    /// distance decides; a best that falls out of that band is replaced. With a tolerance
    /// of 0: the higher success wins, the distance breaks exact ties.
    fn replaces(&self, best: &BestPolicy, highest_success: f64, tolerance: f64) -> bool {
        let d = |b: &BestPolicy| b.mean_landing_distance_m.unwrap_or(f64::INFINITY);
        let floor = highest_success - tolerance;
        best.mean_success_rate < floor || (self.mean_success_rate >= floor && d(self) < d(best))
    }
}

/// What one validation found.
#[derive(Clone, Copy, Debug)]
struct Validation {
    success_rate: f64,
    landing_distance_m: Option<f64>,
    rolled_back: bool,
}

/// Salt of validation seeds: neither training's nor the test protocol's.
pub const VALIDATION_SEED_SALT: u64 = 0x0007_a11d;
const _: () = assert!(
    VALIDATION_SEED_SALT != TRAIN_SEED_SALT
        && VALIDATION_SEED_SALT != landing_sim::evaluate::EVAL_SEED_SALT
);

fn new_buffers(cfg: &TrainConfig) -> (ReplayBuffer, Option<ReplayBuffer>) {
    if cfg.algo.uses_mctd3() {
        let m = &cfg.mctd3;
        (
            ReplayBuffer::prioritized(cfg.td3.buffer_size, m.per_alpha, m.per_epsilon),
            Some(ReplayBuffer::uniform(m.bv_size)),
        )
    } else {
        (ReplayBuffer::uniform(cfg.td3.buffer_size), None)
    }
}

/// The training environment: the run's simulator, seen through the run's perception.
fn new_env(cfg: &TrainConfig) -> Result<LandingEnv, LearnError> {
    Ok(LandingEnv::seen_through(cfg.sim_config(), cfg.perception_maker().as_ref())
        .map_err(|e| e.within("sim"))?)
}

impl Trainer {
    pub fn new(cfg: TrainConfig, advisor: Box<dyn Advisor + Send>) -> Result<Trainer, LearnError> {
        cfg.validate()?;
        let env = new_env(&cfg)?;
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(cfg.seed, TRAIN_SEED_SALT, u64::MAX));
        let learner = Learner::new(&cfg, &mut rng);
        let (buffer, mandatory) = new_buffers(&cfg);
        let scale = ActionScale::new(&env.config().action_limits, cfg.action_frame);
        Ok(Trainer {
            cfg,
            env,
            learner,
            buffer,
            mandatory,
            rng,
            advisor,
            scale,
            smoother: ActionSmoother::default(),
            episodes_done: 0,
            total_steps: 0,
            best_learner: None,
            highest_validation_success: 0.0,
            best: None,
            phase_times: None,
        })
    }

    pub fn config(&self) -> &TrainConfig {
        &self.cfg
    }
    /// The best policy by validation so far (none before the first validation, or with validation off).
    pub fn best_policy(&self) -> Option<&BestPolicy> {
        self.best.as_ref()
    }

    /// Flies the current policy on the validation episodes; keeps it if it is the best so
    /// far, or rolls the learner back to the best (`validation.rollback_drop`). Returns the
    /// mean success, the mean landing distance and whether it rolled back.
    fn validate(&mut self) -> Validation {
        let v = &self.cfg.validation;
        let settings = landing_sim::evaluate::EvalSettings {
            conditions: landing_sim::evaluate::TestConditions::Speeds(v.speeds_mps.clone()),
            trials: v.trials_per_speed,
            seed: derive_seed(self.cfg.seed, VALIDATION_SEED_SALT, 0),
        };
        let checkpoint = self.policy_checkpoint();
        let mut policy = PolicyController::from_checkpoint(&checkpoint)
            .expect("a checkpoint just written loads");
        let report = landing_sim::evaluate::evaluate(
            &landing_sim::SimConfig::default(),
            &mut policy,
            "validation",
            &settings,
            self.cfg.perception_maker().as_ref(),
        )
        .expect("the default config is valid");
        let landed: Vec<(f64, u32)> = report
            .speeds
            .iter()
            .filter_map(|r| r.mean_landing_distance_m.map(|d| (d, r.successes)))
            .collect();
        let n: u32 = landed.iter().map(|x| x.1).sum();
        let candidate = BestPolicy {
            episodes: self.episodes_done,
            mean_success_rate: report.mean_success_rate,
            mean_landing_distance_m: (n > 0)
                .then(|| landed.iter().map(|(d, k)| d * f64::from(*k)).sum::<f64>() / f64::from(n)),
            checkpoint,
        };
        let landing_distance_m = candidate.mean_landing_distance_m;
        let drop = self.cfg.validation.rollback_drop;
        let mut rolled_back = false;
        self.highest_validation_success =
            self.highest_validation_success.max(candidate.mean_success_rate);
        let (highest, tolerance) =
            (self.highest_validation_success, self.cfg.validation.success_tolerance);
        if self.best.as_ref().is_none_or(|b| candidate.replaces(b, highest, tolerance)) {
            self.best = Some(candidate);
            if drop > 0.0 {
                self.best_learner =
                    Some(self.learner.sections().expect("in-memory optimizer records"));
            }
        } else if let (Some(best), Some(saved)) = (&self.best, &self.best_learner) {
            if drop > 0.0 && report.mean_success_rate < best.mean_success_rate - drop {
                let get =
                    |name: &str| {
                        saved.iter().find(|(n, _)| *n == name).map(|(_, d)| d.clone()).ok_or_else(
                            || crate::state::StateError::MissingSection(name.to_string()),
                        )
                    };
                self.learner = Learner::restore(&self.cfg, &get, self.learner.updates_done)
                    .expect("sections this learner wrote load");
                rolled_back = true;
            }
        }
        Validation { success_rate: report.mean_success_rate, landing_distance_m, rolled_back }
    }
    pub fn episodes_done(&self) -> usize {
        self.episodes_done
    }
    pub fn is_finished(&self) -> bool {
        self.episodes_done >= self.cfg.episodes
    }
    pub fn updates_done(&self) -> u64 {
        self.learner.updates_done
    }
    pub fn buffer_len(&self) -> usize {
        self.buffer.len()
    }
    pub fn mandatory_len(&self) -> usize {
        self.mandatory.as_ref().map_or(0, ReplayBuffer::len)
    }

    fn normal(&mut self, std: f64) -> f32 {
        gaussian(&mut self.rng, std)
    }

    fn input(&self, state: &[f32; 6], prev: &[f32; 3]) -> Vec<f32> {
        let mut v = Vec::with_capacity(self.learner.in_dim());
        features(self.cfg.observation, state, prev, &mut v);
        v
    }

    /// Stores a transition in B, and `bv_copies` copies of a terminal one in B_v (V-A 1).
    fn store(&mut self, t: Transition) {
        self.buffer.push(t);
        if t.done {
            if let Some(bv) = &mut self.mandatory {
                for _ in 0..self.cfg.mctd3.bv_copies {
                    bv.push(t);
                }
            }
        }
    }

    /// Starts timing the phases of every episode from now on ([`Trainer::phase_times`]).
    pub fn time_phases(&mut self) {
        self.phase_times.get_or_insert_with(PhaseTimes::default);
    }

    /// The wall time per phase since [`Trainer::time_phases`] (None when not timing).
    pub fn phase_times(&self) -> Option<PhaseTimes> {
        self.phase_times
    }

    /// Runs one episode plus its updates.
    #[allow(clippy::manual_is_multiple_of)] // rust-version 1.86 predates usize::is_multiple_of
    pub fn run_episode(&mut self) -> EpisodeMetrics {
        let timing = self.phase_times.is_some();
        let clock = PhaseClock::start(timing);
        let episode_idx = self.episodes_done;
        let seed = derive_seed(self.cfg.seed, TRAIN_SEED_SALT, episode_idx as u64);
        let mut obs = self.env.reset(seed);
        let acoach = self.cfg.algo.uses_acoach();
        // What a person watching the flight sees, for the advisor: the truth, whatever the
        // agent's perception (on ground truth, the agent's own observation). After the
        // first step it comes from each step's own info.
        let reward_cfg = self.env.config().reward.clone();
        let mut scene =
            if acoach { ExactPerception.observe(&self.env.info(), &reward_cfg) } else { obs };
        if acoach {
            self.advisor.begin_episode(episode_idx);
        }
        self.smoother.reset();
        let random = episode_idx < self.cfg.td3.random_episodes;
        let exploration_std = self.cfg.td3.exploration_std_at(episode_idx, self.cfg.episodes);
        let take_off_height_m = self.env.config().start.height_above_lp_m;
        let mut prev = [0.0f32; 3];
        let mut prev_executed = Action::default();
        let (mut ret, mut advised_steps, mut step_idx) = (0.0f32, 0u32, 0u32);
        let mut actions_mps = Vec::new();
        let last = loop {
            let input = self.input(&obs.values, &prev);
            let policy: [f32; 3] = if random {
                std::array::from_fn(|_| self.rng.random_range(-1.0f32..1.0))
            } else {
                let a = self.learner.act(&input);
                std::array::from_fn(|i| (a[i] + self.normal(exploration_std)).clamp(-1.0, 1.0))
            };
            let advice = if acoach {
                let req = AdviceRequest {
                    episode_idx,
                    step_idx,
                    observation: obs,
                    scene,
                    policy_action: self.scale.to_action(policy, &obs),
                    previous_executed: prev_executed,
                };
                self.advisor.advise(&req).filter(|a| {
                    a.vx_mps.is_finite() && a.vy_mps.is_finite() && a.vz_mps.is_finite()
                })
            } else {
                None
            };
            let noise = self.normal(self.cfg.acoach.smoother_sigma);
            let advice = advice.map(|a| self.scale.to_normalised(&a, &obs));
            let smoothed = self.smoother.smooth(
                &self.cfg.acoach,
                advice,
                obs.values[2],
                take_off_height_m,
                noise,
            );
            // A diverged network (NaN weights) must not take the worker thread down.
            let action = smoothed.unwrap_or(policy).map(|x| if x.is_finite() { x } else { 0.0 });
            let executed = self.scale.to_action(action, &obs);
            actions_mps.push([executed.vx_mps, executed.vy_mps, executed.vz_mps]);
            let r =
                self.env.step(executed).expect("the episode is running and the action is finite");
            let done = r.terminated || r.truncated;
            let t = Transition {
                obs: obs.values,
                prev_action: prev,
                action,
                reward: r.reward,
                next_obs: r.observation.values,
                done,
                advised: smoothed.is_some(),
                policy_action: policy,
            };
            self.store(t);
            if smoothed.is_some() {
                advised_steps += 1;
                self.learner.coach_update(&input, action, policy);
            }
            ret += r.reward;
            self.total_steps += 1;
            prev = self.scale.executed_normalised(action, &obs);
            prev_executed = executed;
            if acoach {
                scene = ExactPerception.observe(&r.info, &reward_cfg);
            }
            obs = r.observation;
            step_idx += 1;
            if done {
                break r;
            }
        };
        let episode_s = clock.seconds();
        let clock = PhaseClock::start(timing);
        let (updates, sums) = self.train_after_episode(last.info.step_idx);
        let updates_s = clock.seconds();
        self.episodes_done += 1;
        let every = self.cfg.validation.every_episodes;
        let clock = PhaseClock::start(timing);
        let validation = (every > 0 && (self.episodes_done % every == 0 || self.is_finished()))
            .then(|| self.validate());
        if let Some(t) = &mut self.phase_times {
            t.episodes_s += episode_s;
            t.updates_s += updates_s;
            t.validation_s += clock.seconds();
        }
        let outcome = last.info.outcome.expect("terminal step has an outcome");
        let p = last.info.landing_point_lp_m;
        EpisodeMetrics {
            episode_idx,
            seed,
            episode_return: ret,
            success: outcome.is_success(),
            outcome,
            landing_point_lp_m: p,
            landing_distance_m: p.map(|p| (p[0] * p[0] + p[1] * p[1]).sqrt()),
            time_s: last.info.t_s,
            steps: last.info.step_idx,
            advised_steps,
            updates,
            updates_total: self.learner.updates_done,
            mean_critic_loss: sums.mean(sums.critic_loss, sums.updates),
            mean_actor_loss: sums.mean(sums.actor_loss, sums.actor_updates),
            mean_q: sums.mean(sums.q, sums.updates),
            mean_abs_td_error: sums.mean(sums.abs_td_error, sums.updates),
            validation_success_rate: validation.map(|v| v.success_rate),
            validation_landing_distance_m: validation.and_then(|v| v.landing_distance_m),
            rolled_back: validation.is_some_and(|v| v.rolled_back),
            actions_mps,
            final_state_hash: last.info.state_hash,
        }
    }

    /// Number of updates after an episode of `steps` steps.
    fn updates_for(&self, steps: u32) -> usize {
        let t = &self.cfg.td3;
        t.updates_per_episode + libm::round(t.updates_per_step * steps as f64) as usize
    }

    fn train_after_episode(&mut self, steps: u32) -> (u32, UpdateSums) {
        let mut sums = UpdateSums::default();
        if self.buffer.len() < self.cfg.td3.min_buffer {
            return (0, sums);
        }
        let n_updates = self.updates_for(steps);
        for _ in 0..n_updates {
            sums.add(&self.one_update());
        }
        (n_updates as u32, sums)
    }

    /// Draws a batch from B (PER under MCTD3) and B_v, updates, and feeds the TD errors back.
    pub fn one_update(&mut self) -> UpdateStats {
        let cfg = &self.cfg;
        let n = cfg.td3.batch_size;
        let n_v = match &self.mandatory {
            Some(bv) if !bv.is_empty() => libm::round(cfg.mctd3.bv_fraction * n as f64) as usize,
            _ => 0,
        };
        let progress = (self.episodes_done as f64 / cfg.episodes.max(1) as f64).min(1.0);
        let beta = cfg.mctd3.per_beta_start + (1.0 - cfg.mctd3.per_beta_start) * progress;
        let drawn = self.buffer.sample(n - n_v, beta, &mut self.rng);
        let drawn_v = self
            .mandatory
            .as_ref()
            .filter(|_| n_v > 0)
            .map(|bv| bv.sample(n_v, 1.0, &mut self.rng));
        let mut batch = Batch::with_capacity(n, self.learner.in_dim());
        // MCTD3 reflects drawn transitions (`mctd3.mirror_probability`); PER's priority of the
        // stored one then takes the reflected copy's TD error. No draw at all without
        // reflection, so such runs keep their random stream.
        let mirror = (cfg.algo.uses_mctd3() && cfg.mctd3.mirror_probability > 0.0)
            .then(|| Bernoulli::new(cfg.mctd3.mirror_probability).expect("validated to [0, 1]"));
        let mut push = |batch: &mut Batch, t: &Transition, w: f32| match mirror {
            Some(coin) if self.rng.sample(coin) => batch.push(cfg, &t.mirrored_y(), w),
            _ => batch.push(cfg, t, w),
        };
        for (&i, &w) in drawn.indices.iter().zip(&drawn.weights) {
            push(&mut batch, self.buffer.get(i), w);
        }
        if let (Some(dv), Some(bv)) = (&drawn_v, &self.mandatory) {
            for &i in &dv.indices {
                push(&mut batch, bv.get(i), 1.0);
            }
        }
        let (std, clip) = (self.cfg.td3.target_noise_std, self.cfg.td3.target_noise_clip as f32);
        for _ in 0..batch.n * 3 {
            let e = self.normal(std).clamp(-clip, clip);
            batch.target_noise.push(e);
        }
        let weight = self.cfg.mctd3.discriminator_weight_at(self.episodes_done);
        let stats = self.learner.update(&batch, weight);
        self.buffer.update_priorities(&drawn.indices, &stats.td_errors[..drawn.indices.len()]);
        stats
    }

    /// Feeds externally recorded transitions (e.g. a browser episode replayed
    /// natively) into the run: all go to B (terminal ones to B_v too), and every
    /// advised one gets ACOACH's update (eq. 14). Returns the number of ACOACH updates.
    pub fn ingest_advised_transitions(&mut self, transitions: &[Transition]) -> usize {
        let mut coached = 0;
        for t in transitions {
            let ok = t
                .obs
                .iter()
                .chain(&t.next_obs)
                .chain(&t.action)
                .chain(&t.prev_action)
                .chain(&t.policy_action)
                .all(|x| x.is_finite())
                && t.reward.is_finite();
            if !ok {
                continue;
            }
            let mut t = *t;
            for a in [&mut t.action, &mut t.prev_action, &mut t.policy_action] {
                for x in a.iter_mut() {
                    *x = x.clamp(-1.0, 1.0);
                }
            }
            self.store(t);
            if t.advised {
                let input = self.input(&t.obs, &t.prev_action);
                self.learner.coach_update(&input, t.action, t.policy_action);
                coached += 1;
            }
        }
        coached
    }

    /// The trained actor as a policy checkpoint (see [`crate::policy`]).
    pub fn policy_checkpoint(&self) -> Vec<u8> {
        crate::policy::write_checkpoint(&self.cfg, &self.scale, &self.learner.actor_record_bytes())
    }

    /// The actor's bare burnpack record (no header); for tests and tools.
    pub fn learner_actor_bytes(&self) -> Vec<u8> {
        self.learner.actor_record_bytes()
    }

    /// Everything needed to continue the run bit-for-bit: networks, targets,
    /// optimizer moments, both buffers with priorities, random state, counters.
    pub fn save_state(&self) -> Vec<u8> {
        let meta = Meta {
            version: 1,
            config: self.cfg.clone(),
            episodes_done: self.episodes_done,
            total_steps: self.total_steps,
            updates_done: self.learner.updates_done,
            rng: self.rng.clone(),
            highest_validation_success: Some(self.highest_validation_success),
        };
        let meta = serde_json::to_vec(&meta).expect("serialisable meta");
        let mut bw = Writer::default();
        self.buffer.write(&mut bw);
        let b = bw.into_bytes();
        let mut vw = Writer::default();
        match &self.mandatory {
            None => vw.u8(0),
            Some(bv) => {
                vw.u8(1);
                bv.write(&mut vw);
            }
        }
        let bv = vw.into_bytes();
        let nets = self.learner.sections().expect("in-memory optimizer records");
        let mut sections: Vec<(&str, &[u8])> =
            vec![("meta", &meta), ("buffer", &b), ("mandatory", &bv)];
        sections.extend(nets.iter().map(|(n, d)| (*n, d.as_slice())));
        let best_meta = self.best.as_ref().map(|b| serde_json::to_vec(b).expect("serialisable"));
        if let (Some(b), Some(m)) = (&self.best, &best_meta) {
            sections.push(("best_meta", m));
            sections.push(("best_policy", &b.checkpoint));
        }
        let best_learner: Vec<(String, &[u8])> = self
            .best_learner
            .iter()
            .flatten()
            .map(|(n, d)| (format!("{BEST_LEARNER_PREFIX}{n}"), d.as_slice()))
            .collect();
        sections.extend(best_learner.iter().map(|(n, d)| (n.as_str(), *d)));
        write_container(STATE_MAGIC, &sections)
    }

    /// Continues a run saved by [`save_state`](Self::save_state). `cfg` must equal
    /// the saved config except for `episodes`, which may grow.
    pub fn resume(
        cfg: TrainConfig,
        advisor: Box<dyn Advisor + Send>,
        bytes: &[u8],
    ) -> Result<Trainer, LearnError> {
        cfg.validate()?;
        let c = Container::parse(bytes, STATE_MAGIC, "Landing Lab trainer state")?;
        let meta: Meta = serde_json::from_slice(c.get("meta")?)
            .map_err(|e| LearnError::State(format!("meta: {e}")))?;
        let saved = TrainConfig { episodes: cfg.episodes, ..meta.config.clone() };
        if saved != cfg {
            return Err(LearnError::State(
                "the state was saved with a different training config".into(),
            ));
        }
        let buffer = ReplayBuffer::read(&mut Reader::new(c.get("buffer")?))?;
        let mut r = Reader::new(c.get("mandatory")?);
        let mandatory = match r.u8()? {
            0 => None,
            _ => Some(ReplayBuffer::read(&mut r)?),
        };
        let get = |name: &str| c.get(name).map(<[u8]>::to_vec);
        let learner = Learner::restore(&cfg, &get, meta.updates_done)?;
        let env = new_env(&cfg)?;
        let scale = ActionScale::new(&env.config().action_limits, cfg.action_frame);
        let best = match (c.get("best_meta"), c.get("best_policy")) {
            (Ok(m), Ok(p)) => {
                let mut b: BestPolicy = serde_json::from_slice(m)
                    .map_err(|e| LearnError::State(format!("best_meta: {e}")))?;
                PolicyController::from_checkpoint(p)?;
                b.checkpoint = p.to_vec();
                Some(b)
            }
            _ => None,
        };
        // The learner at the best validation (rollback on): the same sections, prefixed.
        let best_learner = match c.get(&format!("{BEST_LEARNER_PREFIX}actor")) {
            Ok(_) => Some(
                Learner::section_names()
                    .iter()
                    .map(|n| c.get(&format!("{BEST_LEARNER_PREFIX}{n}")).map(|d| (*n, d.to_vec())))
                    .collect::<Result<Vec<_>, _>>()?,
            ),
            Err(_) => None,
        };
        let highest_validation_success = meta
            .highest_validation_success
            .or(best.as_ref().map(|b| b.mean_success_rate))
            .unwrap_or(0.0);
        Ok(Trainer {
            phase_times: None,
            best,
            best_learner,
            highest_validation_success,
            cfg,
            env,
            learner,
            buffer,
            mandatory,
            rng: meta.rng,
            advisor,
            scale,
            smoother: ActionSmoother::default(),
            episodes_done: meta.episodes_done,
            total_steps: meta.total_steps,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Algo, ValidationConfig};

    #[test]
    fn the_best_policy_is_the_closest_lander_within_the_success_tolerance() {
        let p = |rate: f64, d: Option<f64>| BestPolicy {
            episodes: 0,
            mean_success_rate: rate,
            mean_landing_distance_m: d,
            checkpoint: vec![],
        };
        let best = p(1.0, Some(0.14));
        // tolerance 0: success first, distance only on a tie
        assert!(!p(0.975, Some(0.03)).replaces(&best, 1.0, 0.0));
        assert!(p(1.0, Some(0.03)).replaces(&best, 1.0, 0.0));
        assert!(!p(1.0, None).replaces(&best, 1.0, 0.0));
        assert!(p(0.5, None).replaces(&p(0.4, Some(0.01)), 0.5, 0.0));
        // tolerance 0.025: 97.5 % ties with 100 %, the closer one wins; 95 % does not
        assert!(p(0.975, Some(0.03)).replaces(&best, 1.0, 0.025));
        assert!(!p(0.95, Some(0.01)).replaces(&best, 1.0, 0.025));
        // no drifting down: the band hangs from the highest success seen, not from the best
        let kept = p(0.975, Some(0.03));
        assert!(!p(0.96, Some(0.01)).replaces(&kept, 1.0, 0.025));
        // a new high leaves the old best out of the band
        assert!(p(1.0, Some(0.2)).replaces(&p(0.9, Some(0.01)), 1.0, 0.025));
    }

    #[test]
    fn a_validation_far_below_the_best_rolls_the_learner_back_and_a_resume_keeps_the_snapshot() {
        let mut cfg = crate::tests::tiny(Algo::Lcs);
        cfg.validation = ValidationConfig {
            every_episodes: 1,
            trials_per_speed: 1,
            speeds_mps: vec![0.5],
            rollback_drop: 0.1,
            ..ValidationConfig::default()
        };
        let mut t = Trainer::new(cfg.clone(), crate::default_advisor(&cfg)).unwrap();
        let probe = vec![0.2; t.learner.in_dim()];
        assert!(!t.run_episode().rolled_back);
        let at_best = t.learner.act(&probe);
        assert!(t.best_learner.is_some(), "the first validation is a best and is kept");
        // Pretend the best was far better than anything the tiny run can do.
        t.best.as_mut().unwrap().mean_success_rate = 1.0;
        t.highest_validation_success = 1.0;
        let m = t.run_episode();
        assert!(m.updates > 0 && m.rolled_back, "{m:?}");
        assert_eq!(t.learner.act(&probe), at_best, "the learner is back at the best validation");

        let resumed =
            Trainer::resume(cfg.clone(), crate::default_advisor(&cfg), &t.save_state()).unwrap();
        assert_eq!(resumed.best_learner, t.best_learner);
        // Off (the default): nothing is kept.
        let mut cfg = crate::tests::tiny(Algo::Lcs);
        cfg.validation = ValidationConfig {
            every_episodes: 1,
            trials_per_speed: 1,
            speeds_mps: vec![0.5],
            ..ValidationConfig::default()
        };
        let mut off = Trainer::new(cfg.clone(), crate::default_advisor(&cfg)).unwrap();
        off.run_episode();
        assert!(off.best.is_some() && off.best_learner.is_none());
    }
}
