//! Policy checkpoints and the learned controller. A checkpoint is a small
//! container: a JSON header (observation mode, hidden sizes, velocity limits,
//! provenance) and the actor's burnpack record (`burn::store`). It loads from
//! bytes alone, so the same code runs natively and in wasm.

use burn::tensor::{Device, Tensor, TensorData};
use landing_sim::evaluate::Controller;
use landing_sim::perception::PerceptionMode;
use landing_sim::{Action, Observation};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::agent::{load_module, to_vec};
use crate::config::{Algo, ObservationMode, TrainConfig};
use crate::nets::{features, ActionScale, Actor, NetSpec};
use crate::state::{write_container, Container};
use crate::LearnError;

const POLICY_MAGIC: &[u8; 8] = b"LLPOLCY1";

/// The header of a policy checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyHeader {
    pub format_version: u32,
    pub net: NetSpec,
    pub action_scale: ActionScale,
    pub algo: Algo,
    pub seed: u64,
    pub episodes: usize,
    /// The perception the policy was trained with (checkpoints from before it: the exact state).
    #[serde(default)]
    pub perception: PerceptionMode,
}

pub(crate) fn write_checkpoint(
    cfg: &TrainConfig,
    scale: &ActionScale,
    actor_burnpack: &[u8],
) -> Vec<u8> {
    let header = PolicyHeader {
        format_version: 1,
        net: NetSpec { observation: cfg.observation, actor_hidden: cfg.td3.actor_hidden },
        action_scale: *scale,
        algo: cfg.algo,
        seed: cfg.seed,
        episodes: cfg.episodes,
        perception: cfg.perception,
    };
    let h = serde_json::to_vec(&header).expect("serialisable header");
    write_container(POLICY_MAGIC, &[("header", &h), ("actor", actor_burnpack)])
}

/// A trained actor acting as a [`Controller`] (deterministic: no exploration noise).
pub struct PolicyController {
    header: PolicyHeader,
    actor: Actor,
    device: Device,
    prev: [f32; 3],
    input: Vec<f32>,
}

impl PolicyController {
    /// Loads a checkpoint written by [`crate::Trainer::policy_checkpoint`]. A
    /// truncated or foreign file, or weights whose shapes differ from the header's
    /// network, is an error.
    pub fn from_checkpoint(bytes: &[u8]) -> Result<PolicyController, LearnError> {
        let c = Container::parse(bytes, POLICY_MAGIC, "Landing Lab policy checkpoint")?;
        let header: PolicyHeader = serde_json::from_slice(c.get("header")?)
            .map_err(|e| LearnError::Checkpoint(format!("header: {e}")))?;
        if header.format_version != 1 {
            return Err(LearnError::Checkpoint(format!(
                "format version {} is not supported",
                header.format_version
            )));
        }
        let h = header.net.actor_hidden;
        if h.iter().any(|&x| x == 0 || x > 4096) {
            return Err(LearnError::Checkpoint(format!("hidden sizes {h:?} out of range")));
        }
        if header.action_scale.max_mps.iter().any(|&x| !x.is_finite() || x <= 0.0) {
            return Err(LearnError::Checkpoint("action limits must be positive".into()));
        }
        let device = Device::flex();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let actor = Actor::new(&mut rng, header.net.input_dim(), h, &device);
        let actor = load_module(actor, c.get("actor")?).map_err(|e| {
            LearnError::Checkpoint(format!(
                "the weights do not fit the network in the header (input {}, hidden {h:?}, output 3): {e}",
                header.net.input_dim()
            ))
        })?;
        Ok(PolicyController {
            input: Vec::with_capacity(header.net.input_dim()),
            header,
            actor,
            device,
            prev: [0.0; 3],
        })
    }

    pub fn header(&self) -> &PolicyHeader {
        &self.header
    }
    pub fn observation_mode(&self) -> ObservationMode {
        self.header.net.observation
    }

    /// The normalised action for an observation, without touching the controller's memory.
    pub fn normalised_action(&mut self, obs: &Observation, prev: &[f32; 3]) -> [f32; 3] {
        self.input.clear();
        features(self.header.net.observation, &obs.values, prev, &mut self.input);
        let x = Tensor::from_data(
            TensorData::new(self.input.clone(), [1, self.input.len()]),
            &self.device,
        );
        let v = to_vec(self.actor.forward(x));
        [v[0], v[1], v[2]]
    }
}

impl Controller for PolicyController {
    fn reset(&mut self) {
        self.prev = [0.0; 3];
    }
    fn act(&mut self, obs: &Observation) -> Action {
        let prev = self.prev;
        let a = self.normalised_action(obs, &prev);
        let scale = self.header.action_scale;
        self.prev = scale.executed_normalised(a, obs);
        scale.to_action(a, obs)
    }
}
