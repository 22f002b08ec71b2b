//! Crash safety: `kill -9` the server mid-training several times at random
//! points, restart it on the same database each time; afterwards the file is
//! sound, every episode acknowledged before a kill is still there unchanged, the
//! run finishes, and its metrics equal an uninterrupted CLI run of the same
//! config and seed (resume is exact, and the API and the CLI share the library).

mod common;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use common::{assert_db_sound, assert_same_as_cli_run, bin, read_sse, temp_dir, Server};
use rand::{Rng, SeedableRng};

const EPISODES: u64 = 30;

#[test]
fn kill_nine_mid_training_loses_nothing() {
    if common::skip_slow("kill_nine_mid_training_loses_nothing") {
        return;
    }
    let dir = temp_dir("crash");
    let db = dir.join("runs.db");
    let config =
        serde_json::json!({"algo": "td3", "scenario": "b", "episodes": EPISODES, "seed": 21});
    let seed: u64 =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos()
            as u64;
    eprintln!("kill schedule seed {seed}");
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);

    let server = Server::start(&db, &["--checkpoint-every", "4"]);
    let r = server.post("/api/runs", &serde_json::json!({"config": config}).to_string());
    assert_eq!(r.status, 201, "{}", r.body);
    let id = r.json()["id"].as_i64().unwrap();

    // Episodes acknowledged to a client (seen on the live stream) before each kill.
    let mut acknowledged: BTreeMap<u64, serde_json::Value> = BTreeMap::new();
    let mut server = Some(server);
    for kill in 0..3 {
        let s = server.take().unwrap();
        let wait_for = rng.random_range(2..=7);
        let seen = std::cell::Cell::new(0);
        let events = read_sse(
            s.port,
            &format!("/api/runs/{id}/events"),
            Duration::from_secs(120),
            |name, v| {
                if name == "episode" {
                    seen.set(seen.get() + 1);
                }
                seen.get() >= wait_for || (name == "status" && v["status"] == "completed")
            },
        );
        for (name, v) in &events {
            if name == "episode" {
                let m = v["metrics"].clone();
                acknowledged.insert(m["episode_idx"].as_u64().unwrap(), m);
            }
        }
        std::thread::sleep(Duration::from_millis(rng.random_range(0..400)));
        eprintln!("kill {kill}: after {} acknowledged episodes", acknowledged.len());
        s.kill9();
        server = Some(Server::start(&db, &["--checkpoint-every", "4"]));
    }
    let s = server.take().unwrap();
    let start = Instant::now();
    let run = loop {
        let run = s.json(&format!("/api/runs/{id}"));
        if run["status"] != "running" && run["status"] != "queued" {
            break run;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "run never finished: {run}");
        std::thread::sleep(Duration::from_millis(200));
    };
    assert_eq!(run["status"], "completed", "{run}");
    assert_eq!(run["episodes_done"], EPISODES);
    let stored = s.episodes(id);
    assert_eq!(stored.len() as u64, EPISODES);
    for (idx, m) in &acknowledged {
        assert_eq!(stored.get(idx), Some(m), "acknowledged episode {idx} changed or vanished");
    }
    drop(s);

    assert_db_sound(&db);

    // Same config and seed through the CLI: the same metrics, episode by episode.
    let cfg_path = dir.join("config.json");
    std::fs::write(&cfg_path, config.to_string()).unwrap();
    let out = dir.join("cli-run");
    let status = bin()
        .args(["train", "--quiet", "--config"])
        .arg(&cfg_path)
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    assert_same_as_cli_run(&stored, &out);
}
