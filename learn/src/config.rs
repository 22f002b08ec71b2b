//! The training configuration: one struct per subsystem, with the paper's
//! values (Table II, VI-B) as defaults and the source of each in a comment.
//!
//! Where a default departs from the paper or fills a gap in it, its field says so
//! and names the decision record in `docs/decisions/` that holds the reasons and
//! the evidence. The departures from Table II: the discount (0.99 where Table II
//! repeats tau's 5e-3), the updates (N_update = 100 per episode plus
//! `updates_per_step`), the batch (64 where Table II says 16 and VI-B 32) and the
//! actor and critic-1 learning rates; see [`Td3Config`].

use landing_sim::perception::{MakePerception, PerceptionMode};
/// An invalid value, named by its dotted path (`td3.batch_size`, `sim.control_hz`): the
/// simulator's error type, so that a training config and its `sim` share one.
pub use landing_sim::ConfigError;
use landing_sim::SimConfig;
use landing_vision::VisionConfig;
use serde::{Deserialize, Serialize};

fn check_f(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if !v.is_finite() || v < lo || v > hi {
        return Err(ConfigError::new(field, format!("must be within [{lo}, {hi}], got {v}")));
    }
    Ok(())
}

fn check_u(field: &str, v: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    if v < lo || v > hi {
        return Err(ConfigError::new(field, format!("must be within [{lo}, {hi}], got {v}")));
    }
    Ok(())
}

/// The four training algorithms of VI-B.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// Plain TD3 (II-A) with a uniform replay buffer.
    Td3,
    /// TD3 with ACOACH (V-B) during the advised episodes.
    Td3Acoach,
    /// MCTD3 (V-A): PER, the mandatory-sampling buffer B_v and the TD-error discriminator.
    Mctd3,
    /// The Landing Control System: MCTD3 + ACOACH.
    #[default]
    Lcs,
}

impl Algo {
    pub fn uses_mctd3(self) -> bool {
        matches!(self, Algo::Mctd3 | Algo::Lcs)
    }
    pub fn uses_acoach(self) -> bool {
        matches!(self, Algo::Td3Acoach | Algo::Lcs)
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Algo::Td3 => "td3",
            Algo::Td3Acoach => "td3-acoach",
            Algo::Mctd3 => "mctd3",
            Algo::Lcs => "lcs",
        }
    }
    pub fn parse(text: &str) -> Option<Self> {
        [Algo::Td3, Algo::Td3Acoach, Algo::Mctd3, Algo::Lcs]
            .into_iter()
            .find(|a| a.as_str() == text)
    }
}

/// Training scenario of VI-B.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    /// Straight line at 0.2 m/s.
    A,
    /// Curved, speed changing in [0.2, 0.8] m/s.
    #[default]
    B,
}

/// The factor on eq. 9's landing reward that training uses (`reward.landed_gain`; the
/// simulator's own default is the paper's 1). Ours: eq. 7-8 pay up to ~2 per step for
/// hovering near the LP centre at any height, worth more at gamma 0.99 than the at most 50
/// of a landing; with 4 a centred landing is worth ~200 while the -200 of a failure stays.
/// See docs/decisions/0014-landed-gain-4.md.
pub const TRAINING_LANDED_GAIN: f32 = 4.0;

impl Scenario {
    /// The simulator a run of this scenario trains on: the paper's scenario, with
    /// [`TRAINING_LANDED_GAIN`] on the landing reward.
    pub fn sim_config(self) -> SimConfig {
        let mut sim = match self {
            Scenario::A => SimConfig::scenario_a(),
            Scenario::B => SimConfig::scenario_b(),
        };
        sim.reward.landed_gain = TRAINING_LANDED_GAIN;
        sim
    }
    /// The name on the wire and in output (serde's): `a`, `b`.
    pub fn as_str(self) -> &'static str {
        match self {
            Scenario::A => "a",
            Scenario::B => "b",
        }
    }
}

/// What the networks see besides the paper's 6-D state.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObservationMode {
    /// The paper's 6-D state (III-1) only: actor 6-150-75-3, critics 9-200-150-1 (Table I).
    Paper,
    /// The 6-D state plus the previous executed action (normalised): 9-D. The
    /// state has no memory of the UGV's speed, so a memoryless policy following a
    /// 1 m/s UGV must hold a position offset; the previous command gives it the
    /// feed-forward the PD baseline computes internally. Actor 9-150-75-3, critics 12-200-150-1.
    /// Ours; see docs/decisions/0015-observation-previous-action.md.
    #[default]
    PreviousAction,
}

impl ObservationMode {
    pub fn input_dim(self) -> usize {
        match self {
            ObservationMode::Paper => 6,
            ObservationMode::PreviousAction => 9,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            ObservationMode::Paper => "paper",
            ObservationMode::PreviousAction => "previous_action",
        }
    }
}

/// The frame the actor's velocity command is expressed in ([`TrainConfig::default`] trains
/// in `Platform`).
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionFrame {
    /// The world frame (III-2, the paper's): the command is the UAV's velocity.
    World,
    /// Relative to the LP (ours): the command is the UAV's velocity minus the LP's, and the
    /// observation's `lp_velocity_mps` turns it back into a world command (on the aircraft:
    /// its own velocity estimate minus the state's relative velocity, or the vision system's
    /// velocity estimator; exact in simulation). Following a UGV at any constant speed is then
    /// the same task: in the world frame a memoryless actor must learn a feed-forward gain of
    /// exactly 1 from its previous command, and short of it lags a moving LP in proportion to
    /// its speed. See docs/decisions/0016-action-frame-platform.md.
    Platform,
}

impl ActionFrame {
    pub fn as_str(self) -> &'static str {
        match self {
            ActionFrame::World => "world",
            ActionFrame::Platform => "platform",
        }
    }
}

/// Network sizes (Table I) and TD3 (II-A, Table II, VI-B).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Td3Config {
    /// Actor hidden layers: Table I, 150 and 75.
    pub actor_hidden: [usize; 2],
    /// Critic hidden layers: Table I, 200 and 150.
    pub critic_hidden: [usize; 2],
    /// Discount: TD3's 0.99. Table II's 5e-3 is read as a copy of tau: a discount that small
    /// cannot carry the landing reward back over an approach. See
    /// docs/decisions/0001-discount-0.99.md.
    pub gamma: f64,
    /// Soft-update rate of eq. 6: Table II, 5e-3.
    pub tau: f64,
    /// Actor learning rate: 1e-5, ours (Table II alpha: 1e-4, at which the policy gradient of
    /// a still-untrained critic erases what ACOACH taught once the advice stops).
    /// See docs/decisions/0004-learning-rates.md.
    pub actor_lr: f64,
    /// Critic 1 learning rate. Table II alpha_1 is 1e-4 and alpha_2 1e-3; we use 1e-3
    /// for both (Q1 drives the actor, so it must be the better-trained one). See
    /// docs/decisions/0004-learning-rates.md.
    pub critic1_lr: f64,
    /// Critic 2 learning rate: Table II alpha_2, 1e-3.
    pub critic2_lr: f64,
    /// Mini-batch: 64, ours (VI-B says 32, Table II 16), with the same number of updates.
    /// See docs/decisions/0003-batch-size-64.md.
    pub batch_size: usize,
    /// Updates after every episode: Table II N_update, 100 (VI-B's 10 per landing are too
    /// few to learn from scratch).
    pub updates_per_episode: usize,
    /// Extra updates per environment step of the finished episode (0.5 doubles the
    /// data reuse of a ~150-step episode). Ours, not the paper's; see
    /// docs/decisions/0002-updates-per-episode-and-per-step.md.
    pub updates_per_step: f64,
    /// Policy (and target) update delay: Table II N_policy, 2.
    pub policy_delay: usize,
    /// Exploration noise std: Table II N_t / VI-B, 0.2, in the policy's normalised action
    /// space [-1, 1]^3 (0.4 m/s horizontally); see docs/decisions/0005-exploration-noise.md.
    pub exploration_std: f64,
    /// When set, the exploration std falls linearly from `exploration_std` to this over the
    /// run's episodes (ours; unset = constant, the paper's, and the default).
    pub exploration_final_std: Option<f64>,
    /// Target policy smoothing noise std and clip: TD3's 0.2 and 0.5.
    pub target_noise_std: f64,
    pub target_noise_clip: f64,
    /// Rewards are multiplied by this before the critics see them (ours: eq. 9's
    /// +-200 terminal rewards make Q values of several hundred, which slows Adam's
    /// critics; scaling changes no optimal policy; docs/decisions/0006-reward-scale.md).
    pub reward_scale: f64,
    /// Replay buffer B size: Table II N, 1.6e5.
    pub buffer_size: usize,
    /// Episodes with uniformly random actions before the policy acts (ours; 0 = none).
    pub random_episodes: usize,
    /// Transitions needed in B before updates start.
    pub min_buffer: usize,
}

impl Td3Config {
    /// The exploration std after `episodes_done` of `episodes` episodes.
    pub fn exploration_std_at(&self, episodes_done: usize, episodes: usize) -> f64 {
        match self.exploration_final_std {
            None => self.exploration_std,
            Some(end) => {
                let progress = (episodes_done as f64 / episodes.max(1) as f64).min(1.0);
                self.exploration_std + (end - self.exploration_std) * progress
            }
        }
    }
}

impl Default for Td3Config {
    fn default() -> Self {
        Self {
            actor_hidden: [150, 75],
            critic_hidden: [200, 150],
            gamma: 0.99,
            tau: 5e-3,
            actor_lr: 1e-5,
            critic1_lr: 1e-3,
            critic2_lr: 1e-3,
            batch_size: 64,
            updates_per_episode: 100,
            updates_per_step: 0.5,
            policy_delay: 2,
            exploration_std: 0.2,
            exploration_final_std: None,
            target_noise_std: 0.2,
            target_noise_clip: 0.5,
            reward_scale: 0.1,
            buffer_size: 160_000,
            random_episodes: 0,
            min_buffer: 256,
        }
    }
}

/// How eq. 13's "if delta_t > 0: increase pi(s_t, a_t)" acts on the actor (see `agent.rs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DiscriminatorMode {
    /// CACLA's reading: pull pi(s_t) towards the replayed a_t on positive-TD transitions.
    #[default]
    Pull,
    /// The positive-TD transitions' states weigh `1 + weight` in the actor's Q ascent
    /// (eq. 5), the others 1: no pull towards replayed actions.
    Weight,
}

/// MCTD3 (V-A).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Mctd3Config {
    /// Size of the mandatory-sampling buffer B_v: Table II N_v, 1.6e3.
    pub bv_size: usize,
    /// Copies of each terminal transition put into B_v: Table II N_Bv, 5.
    pub bv_copies: usize,
    /// Share of each batch drawn from B_v (the text: "drawn from both buffers"; the share is
    /// ours, 0.1: B_v holds only terminal transitions, and with a quarter of every batch
    /// drawn from it LCS collapsed more often). See
    /// docs/decisions/0009-mandatory-sampling-share.md.
    pub bv_fraction: f64,
    /// PER exponents (Schaul et al. 2016, the paper's [11]): beta annealed from 0.4 to 1 as
    /// there; alpha 0.3 instead of their 0.6 (docs/decisions/0010-per-alpha-0.3.md).
    pub per_alpha: f64,
    pub per_beta_start: f64,
    /// Added to |TD error| so no transition gets zero priority.
    pub per_epsilon: f64,
    /// When set, the critics' loss is a Huber loss on the TD error with this threshold
    /// (scaled reward units): `e^2` inside, `delta (2 |e| - delta)` outside, so no
    /// transition's gradient exceeds 2 delta. PER's authors (the paper's [11]) trained with
    /// DQN's error clipping, which this is; PER replays the largest TD errors most, and
    /// squared they dominate the critics' steps. Unset = eq. 4's squared error. Ours, 0.3;
    /// see docs/decisions/0017-huber-critic-loss.md.
    pub critic_huber_delta: Option<f64>,
    /// Weight of the TD-error discriminator (eq. 13) in the actor loss, relative to
    /// the mean |Q| of the batch (0.4 would be TD3+BC's alpha of 2.5); ours, 2.0.
    /// See docs/decisions/0008-td-error-discriminator-pull.md.
    pub discriminator_weight: f64,
    /// What that weight does: pull (the default) or weigh the actor's update.
    pub discriminator_mode: DiscriminatorMode,
    /// The discriminator's weight falls linearly to `discriminator_final_weight` over this
    /// many episodes (0: constant). Ours, 200: a pull towards replayed actions steadies early
    /// learning, but at full weight throughout it anchors the policy to the noisy commands it
    /// has replayed (docs/decisions/0018-discriminator-annealing.md).
    pub discriminator_anneal_episodes: usize,
    /// Where the annealed weight ends (0: the pull vanishes). Ours, 0.5: without any pull the
    /// actor can drift away from landing once the weight is gone, and with commands relative to
    /// the LP a floor does not hold the policy below what a fast UGV needs (1.0 m/s is the same
    /// task as 0). See docs/decisions/0019-discriminator-floor.md.
    pub discriminator_final_weight: f64,
    /// Each transition drawn into a mini-batch is reflected y -> -y (`Transition::mirrored_y`)
    /// with this probability (ours, 0.5; 0 = never, the paper's). Scenario B and the test runs
    /// are mirror-symmetric, the networks are not: without it each `lcs` policy lands with its
    /// own sideways offset. MCTD3's only, like the Huber loss and the floor. See
    /// docs/decisions/0020-mirror-reflection-mctd3.md. Stored configs of version 1 were made
    /// without reflection (`stored_config`).
    pub mirror_probability: f64,
}

impl Mctd3Config {
    /// `discriminator_weight` after `episodes_done` episodes, annealed over
    /// `discriminator_anneal_episodes` towards `discriminator_final_weight` (constant when that is 0).
    pub fn discriminator_weight_at(&self, episodes_done: usize) -> f64 {
        if self.discriminator_anneal_episodes == 0 {
            return self.discriminator_weight;
        }
        let remaining =
            (1.0 - episodes_done as f64 / self.discriminator_anneal_episodes as f64).max(0.0);
        self.discriminator_final_weight
            + (self.discriminator_weight - self.discriminator_final_weight) * remaining
    }
}

impl Default for Mctd3Config {
    fn default() -> Self {
        Self {
            bv_size: 1_600,
            bv_copies: 5,
            bv_fraction: 0.1,
            per_alpha: 0.3,
            per_beta_start: 0.4,
            per_epsilon: 1e-3,
            critic_huber_delta: Some(0.3),
            discriminator_weight: 2.0,
            discriminator_mode: DiscriminatorMode::Pull,
            discriminator_anneal_episodes: 200,
            discriminator_final_weight: 0.5,
            mirror_probability: 0.5,
        }
    }
}

/// ACOACH (V-B, Algorithm 2) and the scripted expert.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AcoachConfig {
    /// Eq. 14: alpha = gain * |A_e| + bias. `bias` is "the default value of the
    /// learning rate": the actor's, 1e-4 (Table II).
    pub bias: f64,
    /// Eq. 14's scale of |A_e| (the correction's norm in normalised action units); ours.
    /// See docs/decisions/0011-acoach-actor-step.md.
    pub gain: f64,
    /// Eq. 15's xi ~ N(mu, sigma^2); the paper gives no values. Ours, mu 0 and sigma 0.1:
    /// a mean above 0 amplifies consecutive corrections (docs/decisions/0012-action-smoother.md).
    pub smoother_mu: f64,
    pub smoother_sigma: f64,
    /// Eq. 15's eta ~ dz / H, kept at least this large so advice near the LP still
    /// acts (ours, 0.7; docs/decisions/0012-action-smoother.md).
    pub eta_min: f64,
    /// Episodes with advice: VI-B, "the initial ten training episodes".
    pub advised_episodes: usize,
    /// Scripted expert: it corrects only when the policy's command differs from its
    /// own by more than this (m/s, any axis), as a person corrects what looks wrong...
    pub expert_threshold_mps: f64,
    /// ...and then only on this fraction of such steps (sparse).
    pub expert_rate: f64,
    /// Scripted expert: reaction delay, control steps (0.15 s at 20 Hz; much later, the
    /// delayed PD law oscillates). See docs/decisions/0013-scripted-expert.md.
    pub expert_delay_steps: usize,
    /// Scripted expert: std of the noise on its commands, m/s.
    pub expert_noise_mps: f64,
}

impl Default for AcoachConfig {
    fn default() -> Self {
        Self {
            bias: 1e-4,
            gain: 1e-3,
            smoother_mu: 0.0,
            smoother_sigma: 0.1,
            eta_min: 0.7,
            advised_episodes: 10,
            expert_threshold_mps: 0.15,
            expert_rate: 0.6,
            expert_delay_steps: 3,
            expert_noise_mps: 0.1,
        }
    }
}

/// Everything that defines a training run. Same config + seed give the same run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    pub algo: Algo,
    pub scenario: Scenario,
    pub episodes: usize,
    pub seed: u64,
    pub observation: ObservationMode,
    /// The frame of the actor's velocity command: `platform` by default (ours; `world` is the
    /// paper's, see docs/decisions/0016-action-frame-platform.md). Stored configs of version 1
    /// trained in the world frame (`stored_config`).
    pub action_frame: ActionFrame,
    /// Where the agent's state comes from: `ground-truth` (the simulator's exact relative
    /// state) or `vision` (the Landing Vision System of section IV, configured by `vision`).
    /// Rewards and outcomes are computed from the truth either way.
    pub perception: PerceptionMode,
    pub vision: VisionConfig,
    /// Replaces the scenario's simulator config when set.
    pub sim: Option<SimConfig>,
    pub td3: Td3Config,
    pub mctd3: Mctd3Config,
    pub acoach: AcoachConfig,
    pub validation: ValidationConfig,
}

/// Model selection (ours, not the paper's): every `every_episodes` episodes the
/// current policy flies `trials_per_speed` noise-free episodes at each of
/// `speeds_mps` (the VI-C conditions) on validation seeds, which share no episode
/// with training (`TRAIN_SEED_SALT`) or testing (`EVAL_SEED_SALT` with the test
/// seed); the best policy so far is kept as well as the last one. Training curves of
/// TD3-family learners often peak and then fall; the last policy is what the paper reports.
/// See docs/decisions/0021-validation-and-best-policy.md.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ValidationConfig {
    /// 0 turns validation off.
    pub every_episodes: usize,
    pub trials_per_speed: u32,
    pub speeds_mps: Vec<f32>,
    /// Roll back on collapse (ours; 0 = off): when a validation's mean success falls more
    /// than this below the best's, the networks, target networks and optimizer moments go
    /// back to what they were at the best validation; the replay buffers, the counters and
    /// the random streams carry on, so training continues from the best policy with the
    /// experience gathered since. Off by default: docs/decisions/0023-no-rollback.md.
    pub rollback_drop: f64,
    /// Validation success rates this close to the highest one seen count as equal when the
    /// best policy is chosen, and the smaller mean landing distance decides (ours; 0 = the
    /// highest success wins, distance only breaks exact ties). Default 0.025: 20 trials at 4
    /// speeds resolve success to 1.25 %, and its noise is about 2.5 % near 95 %
    /// (docs/decisions/0022-validation-success-tolerance.md).
    pub success_tolerance: f64,
}

impl Default for ValidationConfig {
    fn default() -> Self {
        // Every 10 episodes with 20 trials per speed: with 10 trials the choice of the best
        // policy is noisy (docs/decisions/0021-validation-and-best-policy.md).
        Self {
            every_episodes: 10,
            trials_per_speed: 20,
            speeds_mps: landing_sim::suites::PAPER_SPEEDS_MPS.to_vec(),
            rollback_drop: 0.0,
            success_tolerance: 0.025,
        }
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            algo: Algo::Lcs,
            scenario: Scenario::B,
            // Table II T, VI-B: 400 episodes per trial.
            episodes: 400,
            seed: 0,
            observation: ObservationMode::default(),
            action_frame: ActionFrame::Platform,
            perception: PerceptionMode::GroundTruth,
            vision: VisionConfig::default(),
            sim: None,
            td3: Td3Config::default(),
            mctd3: Mctd3Config::default(),
            acoach: AcoachConfig::default(),
            validation: ValidationConfig::default(),
        }
    }
}

impl TrainConfig {
    /// What builds the run's perception (for its environments, validations and replays).
    pub fn perception_maker(&self) -> Box<dyn MakePerception> {
        landing_vision::pipeline::maker(self.perception, &self.vision)
    }

    /// The simulator config the run trains on.
    pub fn sim_config(&self) -> SimConfig {
        self.sim.clone().unwrap_or_else(|| self.scenario.sim_config())
    }

    /// The same config with `sim` filled in from the scenario when it is absent, so the
    /// config says in full what the run trains on: what the CLI writes to `config.json` and
    /// the server stores with a run (the browser flies a run's own `sim`), and what a later
    /// change of a scenario default cannot alter.
    pub fn with_resolved_sim(mut self) -> Self {
        if self.sim.is_none() {
            self.sim = Some(self.scenario.sim_config());
        }
        self
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        check_u("episodes", self.episodes, 1, 1_000_000)?;
        let v = &self.validation;
        check_u("validation.every_episodes", v.every_episodes, 0, 1_000_000)?;
        check_u("validation.trials_per_speed", v.trials_per_speed as usize, 1, 1000)?;
        check_f("validation.rollback_drop", v.rollback_drop, 0.0, 1.0)?;
        check_f("validation.success_tolerance", v.success_tolerance, 0.0, 1.0)?;
        if v.speeds_mps.is_empty() || v.speeds_mps.len() > 20 {
            return Err(ConfigError::new("validation.speeds_mps", "give 1 to 20 speeds"));
        }
        for (i, x) in v.speeds_mps.iter().enumerate() {
            if !x.is_finite() || !(0.0..=5.0).contains(x) {
                return Err(ConfigError::new(
                    format!("validation.speeds_mps[{i}]"),
                    format!("must be within [0, 5] m/s, got {x}"),
                ));
            }
        }
        if let Some(sim) = &self.sim {
            sim.validate().map_err(|e| e.within("sim"))?;
        }
        self.vision.validate().map_err(|e| e.within("vision"))?;
        let t = &self.td3;
        for (i, h) in t.actor_hidden.iter().enumerate() {
            check_u(&format!("td3.actor_hidden[{i}]"), *h, 1, 4096)?;
        }
        for (i, h) in t.critic_hidden.iter().enumerate() {
            check_u(&format!("td3.critic_hidden[{i}]"), *h, 1, 4096)?;
        }
        check_f("td3.gamma", t.gamma, 0.0, 1.0)?;
        check_f("td3.tau", t.tau, 0.0, 1.0)?;
        check_f("td3.actor_lr", t.actor_lr, 0.0, 1.0)?;
        check_f("td3.critic1_lr", t.critic1_lr, 0.0, 1.0)?;
        check_f("td3.critic2_lr", t.critic2_lr, 0.0, 1.0)?;
        check_u("td3.batch_size", t.batch_size, 1, 65_536)?;
        check_u("td3.updates_per_episode", t.updates_per_episode, 0, 1_000_000)?;
        check_f("td3.updates_per_step", t.updates_per_step, 0.0, 100.0)?;
        check_u("td3.policy_delay", t.policy_delay, 1, 1000)?;
        check_f("td3.exploration_std", t.exploration_std, 0.0, 10.0)?;
        if let Some(x) = t.exploration_final_std {
            check_f("td3.exploration_final_std", x, 0.0, 10.0)?;
        }
        check_f("td3.target_noise_std", t.target_noise_std, 0.0, 10.0)?;
        check_f("td3.target_noise_clip", t.target_noise_clip, 0.0, 10.0)?;
        check_f("td3.reward_scale", t.reward_scale, 1e-6, 1e3)?;
        check_u("td3.buffer_size", t.buffer_size, 1, 10_000_000)?;
        check_u("td3.random_episodes", t.random_episodes, 0, 1_000_000)?;
        check_u("td3.min_buffer", t.min_buffer, 1, t.buffer_size.max(1))?;
        let m = &self.mctd3;
        check_u("mctd3.bv_size", m.bv_size, 1, 10_000_000)?;
        check_u("mctd3.bv_copies", m.bv_copies, 0, 1000)?;
        check_f("mctd3.bv_fraction", m.bv_fraction, 0.0, 1.0)?;
        check_f("mctd3.per_alpha", m.per_alpha, 0.0, 1.0)?;
        check_f("mctd3.per_beta_start", m.per_beta_start, 0.0, 1.0)?;
        check_f("mctd3.per_epsilon", m.per_epsilon, 1e-12, 10.0)?;
        check_f("mctd3.discriminator_weight", m.discriminator_weight, 0.0, 100.0)?;
        check_u(
            "mctd3.discriminator_anneal_episodes",
            m.discriminator_anneal_episodes,
            0,
            1_000_000,
        )?;
        check_f("mctd3.discriminator_final_weight", m.discriminator_final_weight, 0.0, 100.0)?;
        check_f("mctd3.mirror_probability", m.mirror_probability, 0.0, 1.0)?;
        if let Some(x) = m.critic_huber_delta {
            check_f("mctd3.critic_huber_delta", x, 1e-6, 1e6)?;
        }
        let a = &self.acoach;
        check_f("acoach.bias", a.bias, 0.0, 1.0)?;
        check_f("acoach.gain", a.gain, 0.0, 1.0)?;
        check_f("acoach.smoother_mu", a.smoother_mu, -10.0, 10.0)?;
        check_f("acoach.smoother_sigma", a.smoother_sigma, 0.0, 10.0)?;
        check_f("acoach.eta_min", a.eta_min, 0.0, 1.0)?;
        check_u("acoach.advised_episodes", a.advised_episodes, 0, 1_000_000)?;
        check_f("acoach.expert_threshold_mps", a.expert_threshold_mps, 0.0, 100.0)?;
        check_f("acoach.expert_rate", a.expert_rate, 0.0, 1.0)?;
        check_u("acoach.expert_delay_steps", a.expert_delay_steps, 0, 1000)?;
        check_f("acoach.expert_noise_mps", a.expert_noise_mps, 0.0, 10.0)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip_through_json() {
        let cfg = TrainConfig::default();
        cfg.validate().unwrap();
        let text = serde_json::to_string(&cfg).unwrap();
        let back: TrainConfig = serde_json::from_str(&text).unwrap();
        assert_eq!(back, cfg);
        assert!(text.contains("\"algo\":\"lcs\""));
    }

    #[test]
    fn validation_names_the_field() {
        let mut cfg = TrainConfig::default();
        cfg.td3.batch_size = 0;
        assert_eq!(cfg.validate().unwrap_err().field, "td3.batch_size");
        let mut cfg = TrainConfig::default();
        cfg.mctd3.bv_fraction = 1.5;
        assert_eq!(cfg.validate().unwrap_err().field, "mctd3.bv_fraction");
        let mut cfg = TrainConfig::default();
        let mut sim = SimConfig::scenario_b();
        sim.control_hz = 0.0;
        cfg.sim = Some(sim);
        assert_eq!(cfg.validate().unwrap_err().field, "sim.control_hz");
    }

    #[test]
    fn exploration_noise_is_constant_unless_a_final_std_is_set() {
        let mut t = Td3Config::default();
        assert_eq!((t.exploration_std_at(0, 400), t.exploration_std_at(399, 400)), (0.2, 0.2));
        t.exploration_final_std = Some(0.05);
        assert_eq!(t.exploration_std_at(0, 400), 0.2);
        assert!((t.exploration_std_at(200, 400) - 0.125).abs() < 1e-12);
        assert!((t.exploration_std_at(400, 400) - 0.05).abs() < 1e-12);
        t.exploration_final_std = Some(-1.0);
        assert_eq!(
            TrainConfig { td3: t, ..TrainConfig::default() }.validate().unwrap_err().field,
            "td3.exploration_final_std"
        );
    }

    #[test]
    fn algo_names_parse() {
        for a in [Algo::Td3, Algo::Td3Acoach, Algo::Mctd3, Algo::Lcs] {
            assert_eq!(Algo::parse(a.as_str()), Some(a));
        }
        assert_eq!(Algo::parse("ppo"), None);
    }
}
