//! The actor and critic networks of Table I, defined once: the device a module
//! is created on picks the backend (`Device::flex()` for inference natively and
//! in wasm, `Device::flex().autodiff()` for training).

use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::activation::tanh;
use burn::tensor::{Device, Tensor, TensorData};
use landing_sim::config::ActionLimits;
use landing_sim::{Action, Observation};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::adam::lerp;
use crate::config::{ActionFrame, ObservationMode};
use crate::linear::{linear, linear_leaky_relu};

/// Negative slope of the Leaky ReLU of Table I (its usual value; the paper gives none).
pub const LEAKY_SLOPE: f64 = 0.01;
/// The action is 3-D (III-2): vx, vy, vz.
pub const ACTION_DIM: usize = 3;

/// Actor: state -> normalised action in [-1, 1]^3 (Table I: 6-150-75-3, Leaky ReLU, tanh).
#[derive(Module, Debug)]
pub struct Actor {
    pub fc1: Linear,
    pub fc2: Linear,
    pub out: Linear,
}

/// Critic: (state, action) -> Q (Table I: 9-200-150-1, Leaky ReLU).
#[derive(Module, Debug)]
pub struct Critic {
    pub fc1: Linear,
    pub fc2: Linear,
    pub out: Linear,
}

/// The shapes of the networks, as written in a checkpoint's header.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct NetSpec {
    pub observation: ObservationMode,
    pub actor_hidden: [usize; 2],
}

impl NetSpec {
    pub fn input_dim(&self) -> usize {
        self.observation.input_dim()
    }
}

/// A dense layer with PyTorch's default initialisation, U(-1/sqrt(fan_in), 1/sqrt(fan_in)),
/// drawn from our own seeded stream so a run is reproducible without burn's global RNG.
fn dense(
    rng: &mut ChaCha8Rng,
    d_in: usize,
    d_out: usize,
    bound: Option<f32>,
    device: &Device,
) -> Linear {
    let k = bound.unwrap_or(1.0 / (d_in as f32).sqrt());
    let w: Vec<f32> = (0..d_in * d_out).map(|_| rng.random_range(-k..k)).collect();
    let b: Vec<f32> = (0..d_out).map(|_| rng.random_range(-k..k)).collect();
    Linear {
        weight: Param::from_tensor(Tensor::from_data(TensorData::new(w, [d_in, d_out]), device)),
        bias: Some(Param::from_tensor(Tensor::from_data(TensorData::new(b, [d_out]), device))),
    }
}

impl Actor {
    pub fn new(
        rng: &mut ChaCha8Rng,
        input_dim: usize,
        hidden: [usize; 2],
        device: &Device,
    ) -> Self {
        Actor {
            fc1: dense(rng, input_dim, hidden[0], None, device),
            fc2: dense(rng, hidden[0], hidden[1], None, device),
            // Small last layer (DDPG's 3e-3): the first policy hovers instead of diving.
            out: dense(rng, hidden[1], ACTION_DIM, Some(3e-3), device),
        }
    }

    /// `[batch, input_dim]` -> `[batch, 3]` in [-1, 1].
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let x = linear_leaky_relu(&self.fc1, x, LEAKY_SLOPE);
        let x = linear_leaky_relu(&self.fc2, x, LEAKY_SLOPE);
        tanh(linear(&self.out, x))
    }

    /// Shapes of the parameters, for error messages.
    pub fn dims(&self) -> (usize, [usize; 2]) {
        let [d_in, h1] = self.fc1.weight.val().dims();
        let [_, h2] = self.fc2.weight.val().dims();
        (d_in, [h1, h2])
    }
}

impl Critic {
    pub fn new(
        rng: &mut ChaCha8Rng,
        input_dim: usize,
        hidden: [usize; 2],
        device: &Device,
    ) -> Self {
        Critic {
            fc1: dense(rng, input_dim + ACTION_DIM, hidden[0], None, device),
            fc2: dense(rng, hidden[0], hidden[1], None, device),
            out: dense(rng, hidden[1], 1, None, device),
        }
    }

    /// `[batch, input_dim]`, `[batch, 3]` -> `[batch, 1]`.
    pub fn forward(&self, s: Tensor<2>, a: Tensor<2>) -> Tensor<2> {
        self.forward_joined(Self::join(s, a))
    }

    /// The critic's input `[batch, input_dim + 3]`: state and action side by side (made once
    /// when both critics see the same pair).
    pub fn join(s: Tensor<2>, a: Tensor<2>) -> Tensor<2> {
        Tensor::cat(vec![s, a], 1)
    }

    /// [`forward`](Self::forward) on an input made by [`join`](Self::join).
    pub fn forward_joined(&self, x: Tensor<2>) -> Tensor<2> {
        let x = linear_leaky_relu(&self.fc1, x, LEAKY_SLOPE);
        let x = linear_leaky_relu(&self.fc2, x, LEAKY_SLOPE);
        linear(&self.out, x)
    }
}

/// theta' <- tau theta + (1 - tau) theta' (eq. 6), keeping the target's parameter ids.
/// `online` may live on the autodiff device; the target stays on the plain one.
fn soft_linear(target: Linear, online: &Linear, tau: f64) -> Linear {
    let (wid, w, _) = target.weight.consume();
    let weight = Param::initialized(wid, lerp(w, online.weight.val().inner(), tau));
    let bias = match (target.bias, &online.bias) {
        (Some(tb), Some(ob)) => {
            let (bid, b, _) = tb.consume();
            Some(Param::initialized(bid, lerp(b, ob.val().inner(), tau)))
        }
        (b, _) => b,
    };
    Linear { weight, bias }
}

impl Actor {
    pub fn soft_update(self, online: &Actor, tau: f64) -> Actor {
        Actor {
            fc1: soft_linear(self.fc1, &online.fc1, tau),
            fc2: soft_linear(self.fc2, &online.fc2, tau),
            out: soft_linear(self.out, &online.out, tau),
        }
    }
}

impl Critic {
    pub fn soft_update(self, online: &Critic, tau: f64) -> Critic {
        Critic {
            fc1: soft_linear(self.fc1, &online.fc1, tau),
            fc2: soft_linear(self.fc2, &online.fc2, tau),
            out: soft_linear(self.out, &online.out, tau),
        }
    }
}

/// The one place where normalised actions in [-1, 1]^3 meet the simulator's velocity
/// commands: the velocity limits scale them, and in [`ActionFrame::Platform`] the LP's
/// velocity is added and the sum clipped to the limits, as the simulator clips it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionScale {
    pub max_mps: [f32; 3],
    /// Absent in checkpoints made before the option existed: the world frame.
    #[serde(default = "world_frame")]
    pub frame: ActionFrame,
}

fn world_frame() -> ActionFrame {
    ActionFrame::World
}

impl ActionScale {
    pub fn new(l: &ActionLimits, frame: ActionFrame) -> Self {
        Self { max_mps: [l.max_horizontal_mps, l.max_horizontal_mps, l.max_vertical_mps], frame }
    }
    /// The velocity the LP adds to a command seen from `obs`: zero in the world frame.
    fn offset_mps(&self, obs: &Observation) -> [f32; 3] {
        match self.frame {
            ActionFrame::World => [0.0; 3],
            ActionFrame::Platform => [obs.lp_velocity_mps[0], obs.lp_velocity_mps[1], 0.0],
        }
    }
    /// The velocity command for normalised action `a` taken on observation `obs`.
    pub fn to_action(&self, a: [f32; 3], obs: &Observation) -> Action {
        let o = self.offset_mps(obs);
        let v: [f32; 3] = std::array::from_fn(|i| {
            (a[i] * self.max_mps[i] + o[i]).clamp(-self.max_mps[i], self.max_mps[i])
        });
        Action::new(v[0], v[1], v[2])
    }
    /// Normalises (and clips) a velocity command given on observation `obs`.
    pub fn to_normalised(&self, a: &Action, obs: &Observation) -> [f32; 3] {
        let o = self.offset_mps(obs);
        self.delta_to_normalised([a.vx_mps - o[0], a.vy_mps - o[1], a.vz_mps - o[2]])
    }
    /// Normalises (and clips) a change of velocity command, e.g. a user's correction.
    pub fn delta_to_normalised(&self, d_mps: [f32; 3]) -> [f32; 3] {
        std::array::from_fn(|i| (d_mps[i] / self.max_mps[i]).clamp(-1.0, 1.0))
    }
    /// Normalised action `a`, taken on `obs`, as the next step's input sees it (the
    /// previous action of [`ObservationMode::PreviousAction`]): `a` itself in the world
    /// frame; in the platform frame the command after the limits' clip, relative to the LP.
    pub fn executed_normalised(&self, a: [f32; 3], obs: &Observation) -> [f32; 3] {
        match self.frame {
            ActionFrame::World => a,
            ActionFrame::Platform => self.to_normalised(&self.to_action(a, obs), obs),
        }
    }
}

/// The network input for an observation's 6-D state (`Observation::values`), plus the
/// previous executed normalised action in [`ObservationMode::PreviousAction`].
pub fn features(
    mode: ObservationMode,
    state: &[f32; 6],
    prev_action: &[f32; 3],
    out: &mut Vec<f32>,
) {
    out.extend_from_slice(state);
    if mode == ObservationMode::PreviousAction {
        out.extend_from_slice(prev_action);
    }
}
