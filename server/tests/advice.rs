//! Recorded episodes and web advice: the server replays every action log with
//! the native simulator and accepts it only when the final-state hash matches.

mod common;

use std::time::Duration;

use common::{temp_dir, Server};
use landing_sim::evaluate::Controller;
use landing_sim::{Action, LandingEnv, PdLander, SimConfig};
use serde_json::json;

/// Flies an episode natively: `pick(step, obs)` gives the action and whether it was advice.
fn fly(
    cfg: &SimConfig,
    seed: u64,
    mut pick: impl FnMut(u32, &landing_sim::Observation) -> (Action, bool),
) -> (Vec<[f32; 3]>, Vec<bool>, String) {
    let mut env = LandingEnv::new(cfg.clone()).unwrap();
    let mut obs = env.reset(seed);
    let (mut actions, mut advised) = (vec![], vec![]);
    for i in 0.. {
        let (a, adv) = pick(i, &obs);
        actions.push([a.vx_mps, a.vy_mps, a.vz_mps]);
        advised.push(adv);
        let r = env.step(a).unwrap();
        obs = r.observation;
        if r.info.outcome.is_some() {
            break;
        }
    }
    (actions, advised, env.state_hash())
}

/// The body of an advised episode from a "user" who gives the PD lander's action as advice on
/// every third step; otherwise half its horizontal command.
fn advised_episode(cfg: &SimConfig, seed: u64, policy_checkpoint_id: i64) -> serde_json::Value {
    let mut pd = PdLander::default();
    let (actions, advised, hash) = fly(cfg, seed, |i, o| {
        let a = pd.act(o);
        if i % 3 == 0 {
            (a, true)
        } else {
            (Action::new(a.vx_mps * 0.5, a.vy_mps * 0.5, a.vz_mps), false)
        }
    });
    json!({"seed": seed, "policy_checkpoint_id": policy_checkpoint_id, "actions": actions, "advised": advised, "final_state_hash": hash})
}

/// The hash the native replay of `actions` ends in.
fn replayed_hash(cfg: &SimConfig, seed: u64, actions: &serde_json::Value) -> String {
    let actions: Vec<[f32; 3]> = serde_json::from_value(actions.clone()).unwrap();
    landing_sim::replay::replay(cfg, seed, &actions).unwrap().final_state_hash
}

#[test]
fn recordings_replay_and_reject_tampering() {
    let dir = temp_dir("recordings");
    let server = Server::start(&dir.join("runs.db"), &[]);
    let cfg = SimConfig::test_speed(0.5);
    let mut pd = PdLander::default();
    let (actions, _, hash) = fly(&cfg, 4, |_, o| (pd.act(o), false));
    let body = json!({"kind": "live", "config": cfg, "seed": 4, "actions": actions, "final_state_hash": hash});
    let r = server.post("/api/recordings", &body.to_string());
    assert_eq!(r.status, 201, "{}", r.body);
    let created = r.json();
    assert_eq!(created["outcome"], "landed");
    let id = created["id"].as_str().unwrap();
    assert_eq!(id.len(), 24);
    let rec = server.json(&format!("/api/recordings/{id}"));
    assert_eq!(rec["seed"], 4);
    assert_eq!(rec["final_state_hash"], hash.as_str());

    let mut tampered = body.clone();
    tampered["actions"][3][0] = json!(1.5);
    let r = server.post("/api/recordings", &tampered.to_string());
    assert_eq!(r.status, 422, "{}", r.body);
    assert!(r.body.contains("does not replay"), "{}", r.body);
    // The hash the tampered log replays to is not given away: a retry with it would pass.
    let tampered_hash = replayed_hash(&cfg, 4, &tampered["actions"]);
    assert_ne!(tampered_hash, hash);
    assert!(!r.body.contains(&tampered_hash), "{}", r.body);
    let mut wrong_seed = body.clone();
    wrong_seed["seed"] = json!(5);
    assert_eq!(server.post("/api/recordings", &wrong_seed.to_string()).status, 422);
    assert_eq!(server.get("/api/recordings/nope").status, 404);
}

#[test]
fn web_advice_is_replayed_counted_and_fed_to_the_run() {
    let dir = temp_dir("advice");
    let server = Server::start(&dir.join("runs.db"), &["--checkpoint-every", "1"]);
    let run = server
        .post("/api/runs", &json!({"accepts_web_advice": true, "config": {"algo": "lcs", "scenario": "b", "episodes": 60, "seed": 3}}).to_string())
        .json();
    let id = run["id"].as_i64().unwrap();
    let closed = server
        .post(
            "/api/runs",
            &json!({"config": {"algo": "td3", "episodes": 60, "seed": 3}}).to_string(),
        )
        .json();
    let ck =
        server.wait_for(&format!("/api/runs/{id}/checkpoints"), Duration::from_secs(120), |v| {
            !v.as_array().unwrap().is_empty()
        });
    let ck_id = ck[0]["id"].as_i64().unwrap();
    assert_eq!(
        server.get(&format!("/api/checkpoints/{ck_id}")).status,
        200,
        "the browser can fetch the policy"
    );
    // The browser flies the run's own simulator, stored in full with the run.
    let cfg: SimConfig = serde_json::from_value(run["config"]["sim"].clone())
        .expect("a run stores its whole sim config");
    // Two users at once.
    let (a, b) = (advised_episode(&cfg, 100, ck_id), advised_episode(&cfg, 101, ck_id));
    let port = server.port;
    let t1 = std::thread::spawn({
        let a = a.to_string();
        move || common::request(port, "POST", &format!("/api/runs/{id}/advice"), Some(&a), &[])
    });
    let t2 = std::thread::spawn({
        let b = b.to_string();
        move || common::request(port, "POST", &format!("/api/runs/{id}/advice"), Some(&b), &[])
    });
    for r in [t1.join().unwrap(), t2.join().unwrap()] {
        assert_eq!(r.status, 202, "{}", r.body);
        let v = r.json();
        assert!(v["advised_steps"].as_u64().unwrap() > 0);
        assert!(v["transitions"].as_u64().unwrap() > 10);
    }
    let counts = server.json(&format!("/api/runs/{id}/advice"));
    assert_eq!(counts["accepted_episodes"], 2);

    // A mismatched hash is rejected and counted as such; a closed run refuses advice.
    let mut bad = a.clone();
    bad["final_state_hash"] = json!("0000000000000000");
    let r = server.post(&format!("/api/runs/{id}/advice"), &bad.to_string());
    assert_eq!(r.status, 422, "{}", r.body);
    assert_eq!(server.json(&format!("/api/runs/{id}/advice"))["rejected_episodes"], 1);
    let r = server.post(&format!("/api/runs/{}/advice", closed["id"]), &a.to_string());
    assert_eq!(r.status, 409, "{}", r.body);
    server.post(&format!("/api/runs/{id}/cancel"), "");
}

/// Advice taken in after the last trainer state is not lost by a crash: the restarted job
/// feeds it again where it was first taken in, so the episodes it recomputes are the ones
/// already stored (which were trained with it).
#[test]
fn advice_survives_a_kill_nine_and_the_resumed_run_recomputes_the_same_episodes() {
    let dir = temp_dir("advice-crash");
    let db = dir.join("runs.db");
    // No trainer state before the end, so the restart recomputes every episode; validation
    // every 2 episodes stores the policy checkpoints that advice is flown with.
    let args = ["--checkpoint-every", "1000"];
    let server = Server::start(&db, &args);
    let config = json!({"algo": "lcs", "scenario": "b", "episodes": 40, "seed": 5, "validation": {"every_episodes": 2, "trials_per_speed": 2}});
    let run = server
        .post("/api/runs", &json!({"accepts_web_advice": true, "config": config}).to_string())
        .json();
    let id = run["id"].as_i64().unwrap();
    let ck =
        server.wait_for(&format!("/api/runs/{id}/checkpoints"), Duration::from_secs(120), |v| {
            !v.as_array().unwrap().is_empty()
        });
    let cfg: SimConfig = serde_json::from_value(run["config"]["sim"].clone()).unwrap();
    let r = server.post(
        &format!("/api/runs/{id}/advice"),
        &advised_episode(&cfg, 200, ck[0]["id"].as_i64().unwrap()).to_string(),
    );
    assert_eq!(r.status, 202, "{}", r.body);
    server.wait_for(&format!("/api/runs/{id}/advice"), Duration::from_secs(60), |v| {
        v["pending_episodes"] == 0
    });
    let fed_at = server.json(&format!("/api/runs/{id}"))["episodes_done"].as_u64().unwrap();
    // Two more episodes trained with the advice in the buffer, then a crash.
    let before =
        server.wait_for(&format!("/api/runs/{id}/episodes"), Duration::from_secs(120), |v| {
            v.as_array().unwrap().len() as u64 >= fed_at + 2
        });
    assert!(
        server.json(&format!("/api/runs/{id}"))["episodes_done"].as_u64().unwrap() < 40,
        "the run finished before the crash"
    );
    server.kill9();

    let server = Server::start(&db, &args);
    let done = server.wait_for(&format!("/api/runs/{id}"), Duration::from_secs(300), |v| {
        v["status"] != "running" && v["status"] != "queued"
    });
    assert_eq!(done["status"], "completed", "{done}");
    let after = server.json(&format!("/api/runs/{id}/episodes"));
    let after: Vec<&serde_json::Value> = after.as_array().unwrap().iter().collect();
    assert_eq!(after.len(), 40);
    for e in before.as_array().unwrap() {
        let i = e["episode_idx"].as_u64().unwrap() as usize;
        assert_eq!(
            after[i]["metrics"], e["metrics"],
            "episode {i} (advice taken in before episode {fed_at}) changed after the restart"
        );
    }
    let counts = server.json(&format!("/api/runs/{id}/advice"));
    assert_eq!(
        (counts["accepted_episodes"].as_u64(), counts["pending_episodes"].as_u64()),
        (Some(1), Some(0)),
        "{counts}"
    );
}
