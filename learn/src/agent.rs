//! The TD3 learner (II-A, eq. 3-6) with MCTD3's TD-error discriminator (V-A 2,
//! eq. 13) and ACOACH's advised update (V-B, eq. 14): networks, target networks,
//! optimizers and one gradient update on a batch.
//!
//! # The TD-error discriminator (eq. 13), exactly as implemented
//! The text: "taking an action a_t that results in a positive change in the
//! state-value function has the potential to enhance the policy ... If
//! delta_t > 0: increase pi(s_t, a_t)", citing Hasselt et al. That is CACLA's
//! rule (van Hasselt & Wiering 2007): move the actor towards the taken action
//! only on transitions whose TD error is positive. For a deterministic actor,
//! "increase the probability of a_t in s_t" means pulling pi(s_t) towards a_t.
//! So the MCTD3 actor loss is
//!
//!   L = -mean_i Q1(s_i, pi(s_i)) + w * mean|Q1| * mean_i [delta_i > 0] ||pi(s_i) - a_i||^2
//!
//! with delta_i = y_i - Q1(s_i, a_i) from the critic step of the same batch
//! (eq. 3's target), `w` = `mctd3.discriminator_weight`, and mean|Q1| (detached)
//! making the term scale-free as in TD3+BC. Transitions with delta <= 0 add
//! nothing: they do not push the policy towards their action. The positive-TD
//! transitions also get higher PER priorities (|delta|), so they are replayed more.
//!
//! `mctd3.discriminator_mode = "weight"` reads the issue's "transitions with positive
//! TD error get more weight in the update" instead: no pull, but eq. 5's ascent is a
//! weighted mean in which positive-TD states weigh `1 + w` and the others 1,
//!
//!   L = -sum_i c_i Q1(s_i, pi(s_i)) / sum_i c_i,   c_i = 1 + w [delta_i > 0].
//!
//! `mctd3.critic_huber_delta` replaces eq. 4's squared TD error by a Huber loss (same
//! value and gradient inside delta, gradient capped at 2 delta outside), with PER.
//!
//! # ACOACH's update (eq. 14)
//! Every advised step updates the actor at once (Algorithm 2, line 8) with a
//! supervised step towards the smoothed advice a~^e, at learning rate
//! alpha = gain * |A_e| + bias, where |A_e| is the norm of the correction
//! a~^e - pi(s) in normalised units; then the target actor is soft-updated (eq. 6).
//! The advised transition also enters B (and B_v if terminal), so the critics
//! learn from it in the regular updates.

use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::store::ModuleRecord;
use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::adam::FusedAdam;
use crate::config::{DiscriminatorMode, TrainConfig};
use crate::nets::{features, Actor, Critic, ACTION_DIM};
use crate::replay::Transition;
use crate::state::StateError;
use crate::LearnError;

/// Online and target networks with their optimizers.
pub struct Learner {
    pub cfg: TrainConfig,
    pub train_device: Device,
    pub infer_device: Device,
    pub actor: Actor,
    pub critic1: Critic,
    pub critic2: Critic,
    pub actor_target: Actor,
    pub critic1_target: Critic,
    pub critic2_target: Critic,
    /// The actor without autodiff, refreshed after every change, for acting.
    pub actor_infer: Actor,
    pub actor_optim: ModuleOptimizer,
    pub critic1_optim: ModuleOptimizer,
    pub critic2_optim: ModuleOptimizer,
    /// ACOACH's supervised steps get their own Adam moments.
    pub coach_optim: ModuleOptimizer,
    pub updates_done: u64,
}

/// A batch as flat row-major arrays.
pub struct Batch {
    pub n: usize,
    pub s: Vec<f32>,
    pub a: Vec<f32>,
    pub r: Vec<f32>,
    pub s2: Vec<f32>,
    pub not_done: Vec<f32>,
    pub weights: Vec<f32>,
    /// Target policy smoothing noise, already clipped (eq. 3's epsilon).
    pub target_noise: Vec<f32>,
}

impl Batch {
    pub fn with_capacity(n: usize, in_dim: usize) -> Self {
        Batch {
            n: 0,
            s: Vec::with_capacity(n * in_dim),
            a: Vec::with_capacity(n * ACTION_DIM),
            r: Vec::with_capacity(n),
            s2: Vec::with_capacity(n * in_dim),
            not_done: Vec::with_capacity(n),
            weights: Vec::with_capacity(n),
            target_noise: Vec::with_capacity(n * ACTION_DIM),
        }
    }
    pub fn push(&mut self, cfg: &TrainConfig, t: &Transition, weight: f32) {
        let mode = cfg.observation;
        features(mode, &t.obs, &t.prev_action, &mut self.s);
        features(mode, &t.next_obs, &t.action, &mut self.s2);
        self.a.extend_from_slice(&t.action);
        self.r.push(t.reward * cfg.td3.reward_scale as f32);
        self.not_done.push(if t.done { 0.0 } else { 1.0 });
        self.weights.push(weight);
        self.n += 1;
    }
}

/// What one update measured.
#[derive(Clone, Debug, Default)]
pub struct UpdateStats {
    pub td_errors: Vec<f32>,
    pub critic_loss: f32,
    /// The actor's loss (eq. 5, with MCTD3's discriminator term), when the actor stepped.
    pub actor_loss: Option<f32>,
    /// Mean Q1(s, a) over the batch.
    pub mean_q: f32,
}

fn tensor2(data: &[f32], rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data.to_vec(), [rows, cols]), device)
}

pub(crate) fn to_vec(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32 tensor")
}

/// Huber loss on TD errors `e`, scaled to equal `e^2` inside `delta`: `e^2` for
/// `|e| <= delta`, `delta (2 |e| - delta)` outside (gradient `2 delta sign(e)`).
/// burn's `nn::loss::HuberLoss` is half this function, but its masked two-branch form
/// rounds the critics' gradients differently (a 12-episode `lcs` run flies differently from
/// its first episode after updates on), and the runs behind the default were made with this
/// one (docs/decisions/0017-huber-critic-loss.md).
pub(crate) fn huber(e: Tensor<2>, delta: f64) -> Tensor<2> {
    let abs = e.abs();
    let inside = abs.clone().clamp_max(delta);
    inside.clone() * inside.clone() + (abs - inside).mul_scalar(2.0 * delta)
}

/// burn's Adam, computed one pass per parameter (`adam.rs`).
fn adam() -> ModuleOptimizer {
    FusedAdam::default().init()
}

impl Learner {
    pub fn new(cfg: &TrainConfig, rng: &mut ChaCha8Rng) -> Self {
        let infer_device = Device::flex();
        let train_device = Device::flex().autodiff();
        let d = cfg.observation.input_dim();
        let t = &cfg.td3;
        let mut init = ChaCha8Rng::seed_from_u64(rand::Rng::random(rng));
        let actor = Actor::new(&mut init, d, t.actor_hidden, &train_device);
        let critic1 = Critic::new(&mut init, d, t.critic_hidden, &train_device);
        let critic2 = Critic::new(&mut init, d, t.critic_hidden, &train_device);
        Learner {
            cfg: cfg.clone(),
            actor_target: actor.valid(),
            critic1_target: critic1.valid(),
            critic2_target: critic2.valid(),
            actor_infer: actor.valid(),
            actor,
            critic1,
            critic2,
            actor_optim: adam(),
            critic1_optim: adam(),
            critic2_optim: adam(),
            coach_optim: adam(),
            updates_done: 0,
            train_device,
            infer_device,
        }
    }

    pub fn in_dim(&self) -> usize {
        self.cfg.observation.input_dim()
    }

    /// The policy's normalised action for one input row (no noise).
    pub fn act(&self, input: &[f32]) -> [f32; 3] {
        let x = tensor2(input, 1, input.len(), &self.infer_device);
        let v = to_vec(self.actor_infer.forward(x));
        [v[0], v[1], v[2]]
    }

    /// One TD3 update (eq. 3-6); the actor and the targets move every `policy_delay`
    /// updates. `discriminator_weight` is eq. 13's weight now (MCTD3 only).
    #[allow(clippy::manual_is_multiple_of)] // rust-version 1.86 predates u64::is_multiple_of
    pub fn update(&mut self, b: &Batch, discriminator_weight: f64) -> UpdateStats {
        let n = b.n;
        let d = self.in_dim();
        let td3 = &self.cfg.td3;
        let dev = &self.infer_device;
        // eq. 3: y = r + gamma min_i Q'_i(s', pi'(s') + eps), on the plain device.
        let s2 = tensor2(&b.s2, n, d, dev);
        let noise = tensor2(&b.target_noise, n, ACTION_DIM, dev);
        let a2 = (self.actor_target.forward(s2.clone()) + noise).clamp(-1.0, 1.0);
        let sa2 = Critic::join(s2, a2);
        let q1t = self.critic1_target.forward_joined(sa2.clone());
        let q2t = self.critic2_target.forward_joined(sa2);
        let r = tensor2(&b.r, n, 1, dev);
        let nd = tensor2(&b.not_done, n, 1, dev);
        let y = r + nd * q1t.min_pair(q2t).mul_scalar(td3.gamma);

        // eq. 4 with PER's importance weights.
        let tdev = &self.train_device;
        let s = tensor2(&b.s, n, d, tdev);
        let a = tensor2(&b.a, n, ACTION_DIM, tdev);
        let w = tensor2(&b.weights, n, 1, tdev);
        let y_ad = y.autodiff();
        let sa = Critic::join(s.clone(), a.clone());
        let q1 = self.critic1.forward_joined(sa.clone());
        let q2 = self.critic2.forward_joined(sa);
        let e1 = q1.clone() - y_ad.clone();
        let e2 = q2 - y_ad;
        let huber_delta = self.cfg.mctd3.critic_huber_delta.filter(|_| self.cfg.algo.uses_mctd3());
        let loss = match huber_delta {
            None => (w.clone() * e1.clone() * e1.clone()).mean() + (w * e2.clone() * e2).mean(),
            Some(delta) => {
                (w.clone() * huber(e1.clone(), delta)).mean() + (w * huber(e2, delta)).mean()
            }
        };
        let mut grads = loss.backward();
        let g1 = GradientsParams::from_module(&mut grads, &self.critic1);
        let g2 = GradientsParams::from_module(&mut grads, &self.critic2);
        let td = to_vec(e1.inner().neg()); // delta = y - Q1(s, a)
        let critic_loss = loss.inner().into_scalar::<f32>();
        let mean_q = q1.inner().mean().into_scalar::<f32>();
        // Each network moves into its optimizer step (a clone of its target holds the field
        // meanwhile), so that Adam owns the parameter buffers and writes them in place.
        let critic1 = std::mem::replace(&mut self.critic1, self.critic1_target.clone());
        self.critic1 = self.critic1_optim.step(td3.critic1_lr, critic1, g1);
        let critic2 = std::mem::replace(&mut self.critic2, self.critic2_target.clone());
        self.critic2 = self.critic2_optim.step(td3.critic2_lr, critic2, g2);
        self.updates_done += 1;

        let mut actor_loss_value = None;
        if self.updates_done % td3.policy_delay as u64 == 0 {
            // eq. 5: ascend Q1(s, pi(s)); MCTD3 adds the discriminator of eq. 13.
            // The critic's own parameters get no gradient here (only the actor steps), so
            // its weight gradients are never computed.
            let pi = self.actor.forward(s.clone());
            let q = self.critic1.clone().no_grad().forward(s, pi.clone());
            let discriminate = self.cfg.algo.uses_mctd3() && discriminator_weight > 0.0;
            let actor_loss = match self.cfg.mctd3.discriminator_mode {
                DiscriminatorMode::Pull if discriminate => {
                    let mask: Vec<f32> =
                        td.iter().map(|&x| if x > 0.0 { 1.0 } else { 0.0 }).collect();
                    let mask = tensor2(&mask, n, 1, tdev);
                    let scale = q.clone().inner().abs().mean().into_scalar::<f32>() as f64;
                    let diff = pi - a;
                    let bc = (mask * (diff.clone() * diff).sum_dim(1)).mean();
                    q.mean().neg() + bc.mul_scalar(discriminator_weight * scale.max(1e-3))
                }
                DiscriminatorMode::Weight if discriminate => {
                    // A weighted mean, so the step's size does not grow with the share of
                    // positive TD errors.
                    let c: Vec<f32> = td
                        .iter()
                        .map(|&x| if x > 0.0 { 1.0 + discriminator_weight as f32 } else { 1.0 })
                        .collect();
                    let total: f32 = c.iter().sum();
                    let c: Vec<f32> = c.iter().map(|x| x * n as f32 / total).collect();
                    (tensor2(&c, n, 1, tdev) * q).mean().neg()
                }
                _ => q.mean().neg(),
            };
            actor_loss_value = Some(actor_loss.clone().inner().into_scalar::<f32>());
            let grads = actor_loss.backward();
            let ga = GradientsParams::from_grads(grads, &self.actor);
            let actor = self.take_actor();
            self.actor = self.actor_optim.step(self.cfg.td3.actor_lr, actor, ga);
            self.soft_update_targets();
        }
        UpdateStats { td_errors: td, critic_loss, actor_loss: actor_loss_value, mean_q }
    }

    fn soft_update_targets(&mut self) {
        let tau = self.cfg.td3.tau;
        // As in `update`: each target moves into its soft update, which then writes it in place.
        let t = std::mem::replace(&mut self.critic1_target, self.critic1.valid());
        self.critic1_target = t.soft_update(&self.critic1, tau);
        let t = std::mem::replace(&mut self.critic2_target, self.critic2.valid());
        self.critic2_target = t.soft_update(&self.critic2, tau);
        self.soft_update_actor_target();
    }

    /// The actor, moved out of its field for an optimizer step: a clone of the target holds
    /// the field meanwhile, and the inference copy, which shared the actor's buffers, lets
    /// go of them, so that Adam owns them and writes them in place.
    fn take_actor(&mut self) -> Actor {
        self.actor_infer = self.actor_target.clone();
        std::mem::replace(&mut self.actor, self.actor_target.clone())
    }

    /// eq. 6 for the actor after its step; the inference copy follows the new actor first,
    /// so that it no longer shares the target's buffers and the target is written in place.
    fn soft_update_actor_target(&mut self) {
        self.actor_infer = self.actor.valid();
        let t = std::mem::replace(&mut self.actor_target, self.actor.valid());
        self.actor_target = t.soft_update(&self.actor, self.cfg.td3.tau);
    }

    /// ACOACH (eq. 14): one supervised actor step towards the advised action at
    /// alpha = gain |A_e| + bias; returns alpha.
    pub fn coach_update(&mut self, input: &[f32], advised: [f32; 3], policy: [f32; 3]) -> f64 {
        let ac = &self.cfg.acoach;
        let a_e = advised
            .iter()
            .zip(&policy)
            .map(|(x, y)| ((x - y) * (x - y)) as f64)
            .sum::<f64>()
            .sqrt();
        let alpha = ac.gain * a_e + ac.bias;
        let tdev = &self.train_device;
        let s = tensor2(input, 1, input.len(), tdev);
        let target = tensor2(&advised, 1, ACTION_DIM, tdev);
        let diff = self.actor.forward(s) - target;
        let loss = (diff.clone() * diff).sum();
        let grads = GradientsParams::from_grads(loss.backward(), &self.actor);
        let actor = self.take_actor();
        self.actor = self.coach_optim.step(alpha, actor, grads);
        self.soft_update_actor_target();
        alpha
    }

    /// Burnpack bytes of the trained actor, on the plain device.
    pub fn actor_record_bytes(&self) -> Vec<u8> {
        module_bytes(self.actor.valid())
    }

    /// The names of [`sections`](Self::sections), in order.
    pub(crate) fn section_names() -> [&'static str; 10] {
        [
            "actor",
            "critic1",
            "critic2",
            "actor_target",
            "critic1_target",
            "critic2_target",
            "optim_actor",
            "optim_critic1",
            "optim_critic2",
            "optim_coach",
        ]
    }

    pub(crate) fn sections(&self) -> Result<Vec<(&'static str, Vec<u8>)>, LearnError> {
        let optim = |o: &ModuleOptimizer| {
            o.into_bytes().map(|b| b.to_vec()).map_err(|e| LearnError::Record(e.to_string()))
        };
        let data = [
            module_bytes(self.actor.valid()),
            module_bytes(self.critic1.valid()),
            module_bytes(self.critic2.valid()),
            module_bytes(self.actor_target.clone()),
            module_bytes(self.critic1_target.clone()),
            module_bytes(self.critic2_target.clone()),
            optim(&self.actor_optim)?,
            optim(&self.critic1_optim)?,
            optim(&self.critic2_optim)?,
            optim(&self.coach_optim)?,
        ];
        Ok(Self::section_names().into_iter().zip(data).collect())
    }

    /// Rebuilds the learner from saved sections (the network shapes come from `cfg`).
    pub(crate) fn restore(
        cfg: &TrainConfig,
        get: &dyn Fn(&str) -> Result<Vec<u8>, StateError>,
        updates_done: u64,
    ) -> Result<Self, LearnError> {
        let mut dummy = ChaCha8Rng::seed_from_u64(0);
        let mut l = Learner::new(cfg, &mut dummy);
        let train = l.train_device.clone();
        l.actor = load_module(l.actor.valid(), &get("actor")?)?.to_device(&train).train();
        l.critic1 = load_module(l.critic1.valid(), &get("critic1")?)?.to_device(&train).train();
        l.critic2 = load_module(l.critic2.valid(), &get("critic2")?)?.to_device(&train).train();
        l.actor_target = load_module(l.actor_target, &get("actor_target")?)?;
        l.critic1_target = load_module(l.critic1_target, &get("critic1_target")?)?;
        l.critic2_target = load_module(l.critic2_target, &get("critic2_target")?)?;
        let optim = |name: &str| -> Result<ModuleOptimizer, LearnError> {
            adam()
                .from_bytes(burn::tensor::Bytes::from_bytes_vec(get(name)?))
                .map_err(|e| LearnError::Record(format!("{name}: {e}")))
        };
        l.actor_optim = optim("optim_actor")?;
        l.critic1_optim = optim("optim_critic1")?;
        l.critic2_optim = optim("optim_critic2")?;
        l.coach_optim = optim("optim_coach")?;
        l.actor_infer = l.actor.valid();
        l.updates_done = updates_done;
        Ok(l)
    }
}

pub(crate) fn module_bytes<M: Module>(m: M) -> Vec<u8> {
    m.into_record().into_bytes().expect("in-memory burnpack").to_vec()
}

pub(crate) fn load_module<M: Module>(m: M, bytes: &[u8]) -> Result<M, LearnError> {
    let record = ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes.to_vec()))
        .map_err(|e| LearnError::Record(e.to_string()))?;
    m.try_load_record(record).map_err(|e| LearnError::Record(e.to_string()))
}
