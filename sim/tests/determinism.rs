//! Same seed, config and actions give a bit-identical trajectory; the golden
//! hashes (episode and camera frames) are shared with the wasm32 test
//! (tests/wasm/golden.test.mjs).

use landing_sim::evaluate::run_episode;
use landing_sim::golden::{golden_episode_hash, golden_frame_hash};
use landing_sim::{Action, LandingEnv, PdLander, SimConfig};

fn golden_file() -> serde_json::Value {
    read_golden("episode_hash.json")
}

fn read_golden(name: &str) -> serde_json::Value {
    let path = format!("{}/../tests/golden/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).expect("golden file is JSON")
}

#[test]
fn golden_hash_matches_the_committed_value() {
    let golden = golden_file();
    let seed = golden["seed"].as_u64().expect("seed");
    let want = golden["hash"].as_str().expect("hash");
    let got = golden_episode_hash(seed);
    assert_eq!(got, want, "native golden hash changed: if the change to the simulation is intended, update tests/golden/episode_hash.json");
}

#[test]
fn golden_frame_hash_matches_the_committed_value() {
    let golden = read_golden("frame_hash.json");
    let seed = golden["seed"].as_u64().expect("seed");
    let want = golden["hash"].as_str().expect("hash");
    let got = golden_frame_hash(seed);
    assert_eq!(got, want, "native golden frame hash changed: if the change to the renderer is intended, update tests/golden/frame_hash.json");
}

#[test]
fn same_seed_same_trajectory_different_seed_different() {
    let run = |seed| {
        let mut env = LandingEnv::new(SimConfig::scenario_b()).unwrap();
        run_episode(&mut env, &mut PdLander::default(), seed, true)
    };
    let a = run(42);
    let b = run(42);
    assert_eq!(a, b);
    let c = run(43);
    assert_ne!(a.final_state_hash, c.final_state_hash);
}

#[test]
fn reset_reuses_the_env_without_leaking_state() {
    let mut env = LandingEnv::new(SimConfig::scenario_b()).unwrap();
    let first = run_episode(&mut env, &mut PdLander::default(), 5, false);
    run_episode(&mut env, &mut PdLander::default(), 6, false);
    let again = run_episode(&mut env, &mut PdLander::default(), 5, false);
    assert_eq!(first, again);
}

#[test]
fn same_action_sequence_same_hash() {
    let actions: Vec<Action> = (0..120)
        .map(|i| {
            let t = i as f32 * 0.05;
            Action::new(0.5 * libm::sinf(t), 0.3 * libm::cosf(1.3 * t), -0.2)
        })
        .collect();
    let run = || {
        let mut env = LandingEnv::new(SimConfig::scenario_a()).unwrap();
        env.reset(9);
        let mut last = landing_sim::StateHash::default();
        for a in &actions {
            match env.step(*a) {
                Ok(r) => {
                    last = r.info.state_hash;
                    if r.info.outcome.is_some() {
                        break;
                    }
                }
                Err(e) => panic!("{e}"),
            }
        }
        last
    };
    assert_eq!(run(), run());
}
