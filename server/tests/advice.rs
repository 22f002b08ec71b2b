//! Recorded episodes and web advice: the server replays every action log with
//! the native simulator and accepts it only when the final-state hash matches.

mod common;

use std::time::Duration;

use common::{temp_dir, Server};
use landing_learn::PolicyController;
use landing_sim::evaluate::Controller;
use landing_sim::{Action, LandingEnv, PdLander, SimConfig, TrajectorySpec};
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
    (actions, advised, env.state_hash().to_string())
}

/// Flies an episode as the browser's live view does: the policy checkpoint's own command on
/// every step, except where `advise(step, obs)` gives the (already smoothed) advice.
fn fly_policy(
    cfg: &SimConfig,
    seed: u64,
    checkpoint: &[u8],
    mut advise: impl FnMut(u32, &landing_sim::Observation) -> Option<Action>,
) -> (Vec<[f32; 3]>, Vec<bool>, String) {
    let mut policy = PolicyController::from_checkpoint(checkpoint).unwrap();
    let scale = policy.header().action_scale;
    let mut env = LandingEnv::new(cfg.clone()).unwrap();
    let mut obs = env.reset(seed);
    let (mut actions, mut advised, mut prev) = (vec![], vec![], [0.0f32; 3]);
    for i in 0.. {
        let advice = advise(i, &obs);
        let a =
            advice.unwrap_or_else(|| scale.to_action(policy.normalised_action(&obs, &prev), &obs));
        actions.push([a.vx_mps, a.vy_mps, a.vz_mps]);
        advised.push(advice.is_some());
        let r = env.step(a).unwrap();
        let c = r.info.commanded_velocity_mps;
        prev = scale.to_normalised(&Action::new(c[0], c[1], c[2]), &obs);
        obs = r.observation;
        if r.terminated || r.truncated {
            break;
        }
    }
    (actions, advised, env.state_hash().to_string())
}

/// The body of an advised episode from a "user" who gives the PD lander's action as advice on
/// every third step; the policy flies the others.
fn advised_episode(
    cfg: &SimConfig,
    seed: u64,
    checkpoint: &[u8],
    policy_checkpoint_id: i64,
) -> serde_json::Value {
    let mut pd = PdLander::default();
    let (actions, advised, hash) = fly_policy(cfg, seed, checkpoint, |i, o| {
        let a = pd.act(o);
        (i % 3 == 0).then_some(a)
    });
    json!({"seed": seed, "policy_checkpoint_id": policy_checkpoint_id, "actions": actions, "advised": advised, "final_state_hash": hash})
}

/// The hash the native replay of `actions` ends in.
fn replayed_hash(cfg: &SimConfig, seed: u64, actions: &serde_json::Value) -> String {
    let actions: Vec<[f32; 3]> = serde_json::from_value(actions.clone()).unwrap();
    landing_sim::replay::replay(cfg, seed, &actions).unwrap().final_state_hash.to_string()
}

/// Starts a run that takes web advice and waits for its first policy checkpoint: the run's
/// id, its stored simulator config, the checkpoint's id and bytes.
fn advised_run(server: &Server, config: serde_json::Value) -> (i64, SimConfig, i64, Vec<u8>) {
    let r = server
        .post("/api/runs", &json!({"accepts_web_advice": true, "config": config}).to_string());
    assert_eq!(r.status, 201, "{}", r.body);
    let run = r.json();
    let id = run["id"].as_i64().unwrap();
    let ck =
        server.wait_for(&format!("/api/runs/{id}/checkpoints"), Duration::from_secs(120), |v| {
            !v.as_array().unwrap().is_empty()
        });
    let ck_id = ck[0]["id"].as_i64().unwrap();
    // The browser flies the run's own simulator, stored in full with the run.
    let cfg: SimConfig = serde_json::from_value(run["config"]["sim"].clone())
        .expect("a run stores its whole sim config");
    (id, cfg, ck_id, server.get_bytes(&format!("/api/checkpoints/{ck_id}")))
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
    // A malformed hash is refused as such, before any replay: 16 lowercase hex digits.
    for bad in [hash.to_uppercase(), hash[1..].to_string(), format!("{}g", &hash[1..])] {
        let mut body = body.clone();
        body["final_state_hash"] = json!(bad);
        let r = server.post("/api/recordings", &body.to_string());
        assert_eq!(r.status, 422, "{bad}: {}", r.body);
        assert_eq!(r.json()["field"], "final_state_hash", "{}", r.body);
        assert!(r.body.contains("16 lowercase hex digits"), "{}", r.body);
    }
    let mut body = body.clone();
    body["final_state_hash"] = json!(12);
    assert_eq!(
        server.post("/api/recordings", &body.to_string()).json()["field"],
        "final_state_hash"
    );
    // A recording id is 24 lowercase hex digits; another one is refused, a missing one not found.
    for bad in ["nope", "0123456789ABCDEF01234567", &id[1..]] {
        let r = server.get(&format!("/api/recordings/{bad}"));
        assert_eq!(r.status, 422, "{bad}: {}", r.body);
        assert_eq!(r.json()["field"], "id", "{}", r.body);
        assert!(r.body.contains("24 lowercase hex digits"), "{}", r.body);
    }
    assert_eq!(server.get(&format!("/api/recordings/{}", "0".repeat(24))).status, 404);
}

#[test]
fn web_advice_is_replayed_counted_and_fed_to_the_run() {
    let dir = temp_dir("advice");
    let server = Server::start(&dir.join("runs.db"), &["--checkpoint-every", "1"]);
    let (id, cfg, ck_id, ck) =
        advised_run(&server, json!({"algo": "lcs", "scenario": "b", "episodes": 60, "seed": 3}));
    let closed = server
        .post(
            "/api/runs",
            &json!({"config": {"algo": "td3", "episodes": 60, "seed": 3}}).to_string(),
        )
        .json();
    // Two users at once.
    let (a, b) = (advised_episode(&cfg, 100, &ck, ck_id), advised_episode(&cfg, 101, &ck, ck_id));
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

/// Advice is replayed under the run's own simulator and must keep to its policy: each way of
/// poisoning a run found so far is refused with a 422 naming the field, counted as rejected and
/// never fed to the trainer; the honest episode, with or without the run's config, is accepted.
#[test]
fn forged_advice_is_refused_and_not_counted() {
    let dir = temp_dir("advice-forged");
    let server = Server::start(&dir.join("runs.db"), &["--checkpoint-every", "1"]);
    let (id, cfg, ck_id, ck) =
        advised_run(&server, json!({"algo": "lcs", "scenario": "a", "episodes": 400, "seed": 8}));
    let advice = format!("/api/runs/{id}/advice");
    let refused = |body: &serde_json::Value, field: &str| {
        let r = server.post(&advice, &body.to_string());
        assert_eq!(r.status, 422, "{}", r.body);
        assert_eq!(r.json()["field"], field, "{}", r.body);
        r.body
    };
    let honest = advised_episode(&cfg, 300, &ck, ck_id);
    let true_hash = honest["final_state_hash"].as_str().unwrap().to_string();

    // 1. The run's own actions, with a landing reward of 1000 in the config sent along.
    let mut gain = cfg.clone();
    gain.reward.landed_gain = 1000.0;
    let mut body = honest.clone();
    body["config"] = json!(gain);
    body["final_state_hash"] = json!(replayed_hash(&gain, 300, &honest["actions"]));
    let msg = refused(&body, "config");
    assert!(msg.contains("reward.landed_gain"), "{msg}");

    // 2. A world of its own: 0.3 m above the pad, the UGV parked, no wind; flown by the
    //    policy there, so every non-advised step is the policy's.
    let mut own = cfg.clone();
    own.start.height_above_lp_m = 0.3;
    (own.start.behind_min_m, own.start.behind_max_m, own.start.lateral_max_m) = (0.0, 0.0, 0.0);
    own.trajectory = TrajectorySpec::Straight { speed_mps: 0.0 };
    own.wind.enabled = false;
    let (actions, advised, hash) = fly_policy(&own, 301, &ck, |_, _| None);
    let mut body = json!({"seed": 301, "config": own, "policy_checkpoint_id": ck_id, "actions": actions, "advised": advised, "final_state_hash": hash});
    refused(&body, "config");
    // Without the config it replays under the run's world, where it does not end that way.
    body.as_object_mut().unwrap().remove("config");
    let r = server.post(&advice, &body.to_string());
    assert_eq!(r.status, 422, "{}", r.body);

    // 3. Scenario B's world on a scenario-A run.
    let mut b = SimConfig::scenario_b();
    b.reward = cfg.reward.clone();
    let (actions, advised, hash) = fly_policy(&b, 302, &ck, |_, _| None);
    let body = json!({"seed": 302, "config": b, "policy_checkpoint_id": ck_id, "actions": actions, "advised": advised, "final_state_hash": hash});
    let msg = refused(&body, "config");
    assert!(msg.contains("`trajectory`"), "{msg}");

    // 4. A step not marked advised that is not the policy's command, with the hash the
    //    altered actions really replay to.
    let flags: Vec<bool> = serde_json::from_value(honest["advised"].clone()).unwrap();
    let step = (1..flags.len()).find(|&i| !flags[i]).unwrap();
    let mut body = honest.clone();
    let vx = body["actions"][step][0].as_f64().unwrap();
    body["actions"][step][0] = json!(vx + 0.05);
    body["final_state_hash"] = json!(replayed_hash(&cfg, 300, &body["actions"]));
    let msg = refused(&body, &format!("actions[{step}]"));
    assert!(msg.contains("not marked advised"), "{msg}");

    // 5. A wrong hash: the answer does not give the right one away.
    let mut body = honest.clone();
    body["final_state_hash"] = json!("0123456789abcdef");
    let msg = refused(&body, "final_state_hash");
    assert!(!msg.contains(&true_hash), "{msg}");
    assert!(msg.contains("does not end in the given state hash"), "{msg}");
    // The true hash in upper case is malformed, not a mismatch (and not an episode).
    body["final_state_hash"] = json!(true_hash.to_uppercase());
    let msg = refused(&body, "final_state_hash");
    assert!(msg.contains("lowercase hex"), "{msg}");

    // Shape errors name their field (and are not episodes).
    let mut body = honest.clone();
    body["seed"] = json!(-1);
    refused(&body, "seed");
    let mut body = honest.clone();
    body["policy_checkpoint_id"] = json!(ck_id + 1_000_000);
    refused(&body, "policy_checkpoint_id");

    let counts = server.json(&advice);
    assert_eq!(
        (counts["accepted_episodes"].as_u64(), counts["rejected_episodes"].as_u64()),
        (Some(0), Some(6)),
        "{counts}"
    );

    // The honest episode, without a config and with the run's own.
    let r = server.post(&advice, &honest.to_string());
    assert_eq!(r.status, 202, "{}", r.body);
    let mut with_config = honest.clone();
    with_config["config"] = json!(cfg);
    let r = server.post(&advice, &with_config.to_string());
    assert_eq!(r.status, 202, "{}", r.body);
    assert_eq!(r.json()["accepted_episodes"], 2);
    let counts = server.json(&advice);
    assert_eq!(
        (counts["accepted_episodes"].as_u64(), counts["rejected_episodes"].as_u64()),
        (Some(2), Some(6)),
        "{counts}"
    );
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
    let (id, cfg, ck_id, ck) = advised_run(&server, config);
    let r = server.post(
        &format!("/api/runs/{id}/advice"),
        &advised_episode(&cfg, 200, &ck, ck_id).to_string(),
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

/// Advice for a run that a worker trains on another machine reaches its trainer through the
/// store: the server that accepts it runs no job (`--max-jobs 0`), the worker reads it before
/// an episode and marks it taken in. Needs `LANDING_LAB_TEST_POSTGRES` (else skipped).
#[test]
fn advice_reaches_a_run_that_a_worker_trains() {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let Some(url) = rt.block_on(landing_db::scratch::postgres("advice_worker")).unwrap() else {
        eprintln!("skipped: {} is not set", landing_db::scratch::TEST_POSTGRES_ENV);
        return;
    };
    let dir = temp_dir("advice-worker");
    let mut serve = common::bin();
    serve
        .args(["serve", "--port", "0", "--max-jobs", "0", "--web-dir"])
        .arg(common::repo_root().join("web"))
        .env("LANDING_LAB_DATABASE", url.connect_url())
        .env_remove("LANDING_LAB_TOKEN");
    let server = Server::spawn(serve);
    let mut worker = common::bin()
        .args(["worker", "--max-jobs", "1", "--poll-s", "0.2", "--checkpoint-every", "1"])
        .env("LANDING_LAB_DATABASE", url.connect_url())
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(dir.join("worker.log")).unwrap())
        .spawn()
        .unwrap();
    let config = json!({"algo": "lcs", "scenario": "b", "episodes": 60, "seed": 3});
    let (id, cfg, ck_id, ck) = advised_run(&server, config);
    let r = server.post(
        &format!("/api/runs/{id}/advice"),
        &advised_episode(&cfg, 300, &ck, ck_id).to_string(),
    );
    assert_eq!(r.status, 202, "{}", r.body);
    let counts = server.wait_for(&format!("/api/runs/{id}/advice"), Duration::from_secs(60), |v| {
        v["pending_episodes"] == 0
    });
    assert_eq!(counts["accepted_episodes"], 1, "{counts}");
    let log = std::fs::read_to_string(dir.join("worker.log")).unwrap();
    assert!(log.contains("taking in 1 advised episodes"), "the worker's trainer took it in: {log}");
    server.post(&format!("/api/runs/{id}/cancel"), "");
    worker.kill().ok();
    worker.wait().ok();
}
