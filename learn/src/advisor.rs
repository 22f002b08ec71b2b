//! Corrective advice (ACOACH, V-B): who may replace the policy's action at a step.
//! [`NoAdvisor`] never does; [`ScriptedAdvisor`] is a simulated human expert for
//! reproducible experiments; [`ChannelAdvisor`] takes actions sent from outside
//! (the server connects web users to it).

use std::collections::VecDeque;
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};

use landing_sim::baseline::{PdConfig, PdLander};
use landing_sim::evaluate::Controller as _;
use landing_sim::rng::derive_seed;
use landing_sim::{Action, Observation};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::AcoachConfig;

/// What an advisor sees at a step.
#[derive(Clone, Copy, Debug)]
pub struct AdviceRequest {
    pub episode_idx: usize,
    pub step_idx: u32,
    pub observation: Observation,
    /// The true relative state, as a person watching the UAV and the UGV sees it: equal to
    /// `observation` on ground truth; with `vision` the agent's observation is the
    /// pipeline's estimate, and this is what the scripted expert reacts to.
    pub scene: Observation,
    /// The velocity command the policy proposes for this step (exploration included).
    pub policy_action: Action,
    /// The command executed on the previous step (zero on the first).
    pub previous_executed: Action,
}

/// Per step, may return a corrective action a^e_t that replaces the policy's
/// (after eq. 15's smoother).
pub trait Advisor {
    /// Called before the first step of every episode.
    fn begin_episode(&mut self, _episode_idx: usize) {}
    fn advise(&mut self, req: &AdviceRequest) -> Option<Action>;
}

/// Never advises (TD3 and MCTD3 runs, or an LCS run without an expert).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoAdvisor;

impl Advisor for NoAdvisor {
    fn advise(&mut self, _req: &AdviceRequest) -> Option<Action> {
        None
    }
}

/// Salt of the scripted expert's per-episode random stream.
const EXPERT_SEED_SALT: u64 = 0xe4_9e27;

/// A simulated operator (VI-B: an expert guided the UAV "for the initial ten
/// training episodes" through a keyboard). It flies the PD landing law of
/// [`landing_sim::baseline`] on what a person watching the flight sees (the true state,
/// [`AdviceRequest::scene`], whatever the agent's perception), but like a person: it reacts to what it saw
/// `expert_delay_steps` ago, corrects only when the policy's command is off by
/// more than `expert_threshold_mps`, and then only on a fraction `expert_rate`
/// of those steps, and its commands carry Gaussian noise. Its randomness is reseeded from
/// (seed, episode) at every episode, so a resumed run advises identically.
pub struct ScriptedAdvisor {
    cfg: AcoachConfig,
    pd: PdLander,
    seed: u64,
    episode_idx: usize,
    rng: ChaCha8Rng,
    seen: VecDeque<(Observation, Action)>,
}

impl ScriptedAdvisor {
    pub fn new(cfg: &AcoachConfig, seed: u64, control_dt_s: f32) -> Self {
        Self {
            cfg: cfg.clone(),
            pd: PdLander::new(PdConfig { dt_s: control_dt_s, ..PdConfig::default() }),
            seed,
            episode_idx: 0,
            rng: ChaCha8Rng::seed_from_u64(seed),
            seen: VecDeque::new(),
        }
    }

    fn normal(&mut self, std: f64) -> f32 {
        gaussian(&mut self.rng, std)
    }

    /// The PD law on a (delayed) observation, with a UGV-velocity estimate built
    /// from the commands actually executed.
    fn expert_command(&mut self, obs: &Observation, executed_before: &Action) -> Action {
        self.pd.act_knowing_uav_velocity(obs, [executed_before.vx_mps, executed_before.vy_mps])
    }
}

impl Advisor for ScriptedAdvisor {
    fn begin_episode(&mut self, episode_idx: usize) {
        self.episode_idx = episode_idx;
        self.rng =
            ChaCha8Rng::seed_from_u64(derive_seed(self.seed, EXPERT_SEED_SALT, episode_idx as u64));
        self.seen.clear();
        self.pd.reset();
    }

    fn advise(&mut self, req: &AdviceRequest) -> Option<Action> {
        if self.episode_idx >= self.cfg.advised_episodes {
            return None;
        }
        self.seen.push_back((req.scene, req.previous_executed));
        if self.seen.len() <= self.cfg.expert_delay_steps {
            return None; // still reacting
        }
        let (obs, executed_before) = self.seen.pop_front().expect("non-empty");
        let cmd = self.expert_command(&obs, &executed_before);
        let p = req.policy_action;
        let off = [cmd.vx_mps - p.vx_mps, cmd.vy_mps - p.vy_mps, cmd.vz_mps - p.vz_mps];
        let looks_wrong = off.iter().any(|x| x.abs() as f64 > self.cfg.expert_threshold_mps);
        // Draw every step, so the stream does not depend on what the policy did.
        let speaks = self.rng.random_bool(self.cfg.expert_rate);
        if !(looks_wrong && speaks) {
            return None;
        }
        let n = self.cfg.expert_noise_mps;
        Some(Action::new(
            cmd.vx_mps + self.normal(n),
            cmd.vy_mps + self.normal(n),
            cmd.vz_mps + self.normal(n),
        ))
    }
}

/// Advice sent from outside through a channel; the latest message that arrived
/// since the previous step is used, at most once.
pub struct ChannelAdvisor {
    rx: Receiver<Action>,
}

impl ChannelAdvisor {
    /// The advisor and the sender that feeds it. Dropping the sender just stops the advice.
    pub fn channel() -> (ChannelAdvisor, Sender<Action>) {
        let (tx, rx) = mpsc::channel();
        (ChannelAdvisor { rx }, tx)
    }
}

impl Advisor for ChannelAdvisor {
    fn advise(&mut self, _req: &AdviceRequest) -> Option<Action> {
        let mut latest = None;
        loop {
            match self.rx.try_recv() {
                Ok(a) => latest = Some(a),
                Err(TryRecvError::Empty) | Err(TryRecvError::Disconnected) => return latest,
            }
        }
    }
}

/// A draw of N(0, std^2) (Box-Muller with `libm`, so it is the same on every platform).
pub fn gaussian(rng: &mut impl Rng, std: f64) -> f32 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (std * libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(std::f64::consts::TAU * u2)) as f32
}

/// Eq. 15's action smoother: a~^e = eta (a^e_t + xi/2 (a^e_{t-1} + a^e_{t-2})),
/// eta ~ dz / H (kept >= eta_min), xi ~ N(mu, sigma^2); a^e_{t-k} is 0 on steps
/// without advice. Works in normalised action units; the result is clipped to [-1, 1].
#[derive(Clone, Debug, Default)]
pub struct ActionSmoother {
    history: [[f32; 3]; 2],
}

impl ActionSmoother {
    pub fn reset(&mut self) {
        self.history = [[0.0; 3]; 2];
    }
    /// Eq. 15 with a run's ACOACH settings: eta = dz / H clamped to [eta_min, 1], xi =
    /// mu + `noise` (`noise` ~ N(0, sigma^2), drawn by the caller from its own stream).
    /// What the trainer and the browser's live view both apply to advice.
    pub fn smooth(
        &mut self,
        cfg: &AcoachConfig,
        advice: Option<[f32; 3]>,
        dz_m: f32,
        take_off_height_m: f32,
        noise: f32,
    ) -> Option<[f32; 3]> {
        let eta = (dz_m / take_off_height_m).clamp(cfg.eta_min as f32, 1.0);
        self.step(advice, eta, cfg.smoother_mu as f32 + noise)
    }

    /// Shifts the history on a step; returns the smoothed action when advice came.
    pub fn step(&mut self, advice: Option<[f32; 3]>, eta: f32, xi: f32) -> Option<[f32; 3]> {
        let [h1, h2] = self.history;
        let out = advice.map(|a| {
            std::array::from_fn(|i| (eta * (a[i] + 0.5 * xi * (h1[i] + h2[i]))).clamp(-1.0, 1.0))
        });
        self.history = [advice.unwrap_or([0.0; 3]), h1];
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn req(episode_idx: usize, step_idx: u32) -> AdviceRequest {
        let observation =
            Observation { values: [1.0, 0.5, 3.0, 0.0, 0.0, -1.0], ..Default::default() };
        AdviceRequest {
            episode_idx,
            step_idx,
            observation,
            scene: observation,
            policy_action: Action::default(),
            previous_executed: Action::default(),
        }
    }

    #[test]
    fn scripted_expert_is_sparse_delayed_and_stops_after_n_episodes() {
        let cfg = AcoachConfig::default();
        let mut a = ScriptedAdvisor::new(&cfg, 7, 0.05);
        a.begin_episode(0);
        let advice: Vec<Option<Action>> = (0..200).map(|t| a.advise(&req(0, t))).collect();
        assert!(advice[..cfg.expert_delay_steps].iter().all(Option::is_none));
        let n = advice.iter().filter(|x| x.is_some()).count();
        assert!((60..140).contains(&n), "{n} advised steps of 200");
        // the expert pulls towards the LP: dx > 0 -> vx < 0
        assert!(advice.iter().flatten().all(|x| x.vx_mps < 0.0));
        a.begin_episode(cfg.advised_episodes);
        assert!((0..50).all(|t| a.advise(&req(cfg.advised_episodes, t)).is_none()));
        // reseeded per episode: the same episode advises the same way again
        a.begin_episode(0);
        let again: Vec<Option<Action>> = (0..200).map(|t| a.advise(&req(0, t))).collect();
        assert_eq!(advice, again);
    }

    #[test]
    fn scripted_expert_reacts_to_the_scene_not_to_the_agents_estimate() {
        let cfg = AcoachConfig::default();
        let mut a = ScriptedAdvisor::new(&cfg, 7, 0.05);
        a.begin_episode(0);
        // The agent's estimate says the LP is behind (dx < 0); the scene, ahead (dx > 0).
        let mut r = req(0, 0);
        r.observation.values[0] = -1.0;
        let advice: Vec<Action> =
            (0..200).filter_map(|t| a.advise(&AdviceRequest { step_idx: t, ..r })).collect();
        assert!(!advice.is_empty());
        assert!(advice.iter().all(|x| x.vx_mps < 0.0), "it follows the scene's dx > 0");
    }

    #[test]
    fn channel_advisor_takes_the_latest_message_once() {
        let (mut a, tx) = ChannelAdvisor::channel();
        assert!(a.advise(&req(0, 0)).is_none());
        tx.send(Action::new(1.0, 0.0, 0.0)).unwrap();
        tx.send(Action::new(0.0, 2.0, 0.0)).unwrap();
        assert_eq!(a.advise(&req(0, 1)), Some(Action::new(0.0, 2.0, 0.0)));
        assert!(a.advise(&req(0, 2)).is_none());
        drop(tx);
        assert!(a.advise(&req(0, 3)).is_none());
    }

    #[test]
    fn smoother_follows_eq15() {
        let mut s = ActionSmoother::default();
        assert_eq!(s.step(Some([0.2, 0.0, 0.0]), 1.0, 1.0), Some([0.2, 0.0, 0.0]));
        assert_eq!(s.step(None, 1.0, 1.0), None);
        // a_t = 0.1, a_{t-1} = 0 (no advice), a_{t-2} = 0.2: 0.5 (0.1 + 0.5 * 0.2) = 0.1
        let out = s.step(Some([0.1, 0.0, 0.0]), 0.5, 1.0).unwrap();
        assert!((out[0] - 0.1).abs() < 1e-6);
    }
}
