//! The golden episode whose hash must be identical natively and in wasm32.
//! It exercises scenario B with wind (paper ending) and a contact-ending landing.

use crate::baseline::PdLander;
use crate::config::{Ending, SimConfig};
use crate::env::LandingEnv;
use crate::evaluate::run_episode;
use crate::hash::StateHasher;

/// Hex hash over two full baseline episodes from `seed`.
pub fn golden_episode_hash(seed: u64) -> String {
    let mut h = StateHasher::default();
    let configs = [
        SimConfig::scenario_b(),
        SimConfig { ending: Ending::Contact, ..SimConfig::test_speed(0.5) },
    ];
    for cfg in configs {
        let mut env = LandingEnv::new(cfg).expect("default configs are valid");
        let mut pd = PdLander::for_env(&env);
        let ep = run_episode(&mut env, &mut pd, seed, false);
        for b in ep.final_state_hash.to_string().bytes() {
            h.write_u32(b as u32);
        }
        h.write_u32(ep.steps);
    }
    h.hex()
}
