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

#[test]
fn a_recorded_path_replays_bit_identically() {
    use landing_sim::trajectory::RecordedPath;
    use landing_sim::TrajectorySpec;
    // A log in a map frame far from the origin: a curve, a pause, then backing up.
    let mut csv = String::from("time,x,y,yaw,fix\n");
    for i in 0..=60 {
        let t = 0.5 * i as f64;
        let (x, y, yaw) = if t <= 20.0 {
            (4000.0 + 0.5 * t, 2500.0 + 0.01 * t * t, 1.0 + 0.02 * t)
        } else {
            (4010.0 - 0.2 * (t - 20.0), 2504.0, 1.4)
        };
        csv.push_str(&format!("{t},{x},{y},{yaw},3\n"));
    }
    let path = RecordedPath::from_csv(&csv).expect("a valid log");
    let cfg = SimConfig { trajectory: TrajectorySpec::Recorded(path), ..SimConfig::default() };
    let run = || {
        let mut env = LandingEnv::new(cfg.clone()).unwrap();
        run_episode(&mut env, &mut PdLander::default(), 7, true)
    };
    let (a, b) = (run(), run());
    assert_eq!(a.final_state_hash, b.final_state_hash);
    assert_eq!(a, b);
    assert!(a.steps > 10, "{a:?}");
}
