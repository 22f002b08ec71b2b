//! The golden vision episode, whose hash must be identical natively and in wasm32: the PD
//! baseline flies scenario B from the vision pipeline's estimates, and every observation
//! it received (the camera frame, the detection, the depth, the velocity filter) is in
//! the hash, with the episode's final state hash.

use landing_sim::evaluate::Controller;
use landing_sim::hash::StateHasher;
use landing_sim::{LandingEnv, PdLander, SimConfig};

use crate::{VisionConfig, VisionPerception};

/// Hex hash of one vision episode from `seed` on scenario B, for each velocity estimator.
pub fn golden_vision_episode_hash(seed: u64) -> String {
    let mut h = StateHasher::default();
    for velocity in [crate::VelocityKind::Kalman, crate::VelocityKind::Difference] {
        let sim = SimConfig::scenario_b();
        let cfg = VisionConfig { velocity, ..VisionConfig::default() };
        let perception = VisionPerception::new(&sim, &cfg).expect("default configs are valid");
        let mut env = LandingEnv::with_perception(sim, Box::new(perception))
            .expect("default configs are valid");
        let mut pd = PdLander::for_env(&env);
        pd.reset();
        let mut obs = env.reset(seed);
        h.write_f32s(&obs.values);
        while let Ok(r) = env.step(pd.act(&obs)) {
            h.write_f32s(&r.observation.values);
            h.write_f32s(&r.observation.lp_velocity_mps);
            obs = r.observation;
            if r.terminated || r.truncated {
                h.write_u32(r.info.step_idx);
                for b in r.info.state_hash.to_string().bytes() {
                    h.write_u32(b as u32);
                }
                break;
            }
        }
    }
    h.hex()
}
