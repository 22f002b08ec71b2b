//! Workers on a shared PostgreSQL store: `landing-lab serve --max-jobs 0` runs no job itself,
//! three `landing-lab worker` processes (separate processes on this machine, not separate
//! network namespaces) drain a 12-run study while one of them is killed with -9 mid-run.
//! Needs `LANDING_LAB_TEST_POSTGRES` (`scripts/test.sh` sets it); without it the test says
//! it is skipped.

mod common;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{assert_same_as_cli_run, bin, repo_root, temp_dir, Server};
use landing_db::{DatabaseUrl, Db, JobTable};
use serde_json::json;

const EPISODES: u64 = 6;

fn worker(url: &DatabaseUrl, name: &str, log: &std::path::Path) -> Child {
    bin()
        .args(["worker", "--max-jobs", "1", "--lease-s", "3", "--poll-s", "0.2"])
        .args(["--checkpoint-every", "2", "--name", name])
        .env("LANDING_LAB_DATABASE", url.connect_url())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .expect("spawn landing-lab worker")
}

/// `landing-lab serve` on the store `url`, running no job itself.
fn serve_without_jobs(url: &DatabaseUrl) -> Server {
    let mut serve = bin();
    serve
        .args(["serve", "--port", "0", "--max-jobs", "0", "--web-dir"])
        .arg(repo_root().join("web"))
        .env("LANDING_LAB_DATABASE", url.connect_url())
        .env_remove("LANDING_LAB_TOKEN");
    Server::spawn(serve)
}

/// An uninterrupted CLI run of a run's stored config (`run`, as the API shows it), writing
/// under `out`, started: the caller waits for it and compares
/// ([`assert_same_as_cli_run_started`]). Several may run at once.
fn start_cli_run_of(run: &serde_json::Value, out: &std::path::Path) -> Child {
    std::fs::create_dir_all(out).unwrap();
    let cfg_path = out.join("config.json");
    std::fs::write(&cfg_path, run["config"].to_string()).unwrap();
    bin()
        .args(["train", "--quiet", "--config"])
        .arg(&cfg_path)
        .arg("--out")
        .arg(out.join("run"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// Asserts that a run's stored episodes are those of an uninterrupted CLI run of its stored
/// config (`run`, as the API shows it), written under `out`.
fn assert_same_as_cli_run_of(
    stored: &std::collections::BTreeMap<u64, serde_json::Value>,
    run: &serde_json::Value,
    out: &std::path::Path,
) {
    assert_same_as_cli_run_started(stored, run, start_cli_run_of(run, out), out);
}

/// Asserts that a run's stored episodes are those of the CLI run `cli`, started by
/// [`start_cli_run_of`] with the same `out`, once it has ended.
fn assert_same_as_cli_run_started(
    stored: &std::collections::BTreeMap<u64, serde_json::Value>,
    run: &serde_json::Value,
    mut cli: Child,
    out: &std::path::Path,
) {
    let status = cli.wait().unwrap();
    assert!(status.success(), "the CLI run of run {}'s config", run["id"]);
    assert_same_as_cli_run(stored, &out.join("run"));
}

#[test]
fn three_workers_drain_a_study_while_one_is_killed() {
    if common::skip_slow("three_workers_drain_a_study_while_one_is_killed") {
        return;
    }
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let Some(url) = rt.block_on(landing_db::scratch::postgres("workers")).unwrap() else {
        eprintln!("skipped: {} is not set", landing_db::scratch::TEST_POSTGRES_ENV);
        return;
    };
    let dir = temp_dir("workers");
    let server = serve_without_jobs(&url);

    let study = json!({
        "name": "drained by workers",
        "algos": ["td3", "lcs"],
        "scenarios": ["b"],
        "seeds": 6,
        "episodes": EPISODES,
        "config": {"validation": {"every_episodes": 3, "trials_per_speed": 1}},
        "tests": {"speeds_mps": [0.5], "trials": 2, "seed": 3},
    });
    let r = server.post("/api/studies", &study.to_string());
    assert_eq!(r.status, 201, "{}", r.body);
    let study_id = r.json()["id"].as_i64().unwrap();
    // The server runs nothing: the runs wait, queued.
    std::thread::sleep(Duration::from_millis(1500));
    let cells = server.json(&format!("/api/studies/{study_id}/cells"));
    let run_ids: Vec<i64> =
        cells.as_array().unwrap().iter().map(|c| c["run_id"].as_i64().unwrap()).collect();
    assert_eq!(run_ids.len(), 12);
    assert!(cells.as_array().unwrap().iter().all(|c| c["run_status"] == "queued"), "{cells}");

    // A live stream of the last run, which a worker runs: the server follows it in the store.
    let followed = *run_ids.last().unwrap();
    let port = server.port;
    let stream = std::thread::spawn(move || {
        common::read_sse(
            port,
            &format!("/api/runs/{followed}/events"),
            Duration::from_secs(400),
            |name, v| name == "status" && v["status"] == "completed",
        )
    });

    let mut workers: Vec<Option<Child>> = ["w1", "w2", "w3"]
        .iter()
        .map(|name| Some(worker(&url, name, &dir.join(format!("{name}.log")))))
        .collect();

    // Kill w2 once it is mid-run: holding a run with a trainer state stored (every 2
    // episodes) and episodes after it still to come.
    let db = rt.block_on(Db::connect(&url)).unwrap();
    let start = Instant::now();
    let killed_run = loop {
        assert!(start.elapsed() < Duration::from_secs(120), "w2 never got mid-run");
        let mut found = None;
        for &id in &run_ids {
            let holder = rt.block_on(db.claim_holder(JobTable::Run, id)).unwrap();
            let run = rt.block_on(db.get_run(id)).unwrap().unwrap();
            if holder.as_deref() == Some("w2") && (3..EPISODES as u32).contains(&run.episodes_done)
            {
                found = Some((id, run.episodes_done));
            }
        }
        if let Some(found) = found {
            break found;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut w2 = workers[1].take().unwrap();
    w2.kill().unwrap(); // SIGKILL
    w2.wait().unwrap();
    eprintln!("killed w2 during run {} after {} episodes", killed_run.0, killed_run.1);

    let done =
        server.wait_for(&format!("/api/studies/{study_id}"), Duration::from_secs(400), |v| {
            v["status"] != "running"
        });
    assert_eq!(done["status"], "completed", "{done}");
    assert_eq!(
        (done["cells_trained"].as_u64(), done["cells_tested"].as_u64()),
        (Some(12), Some(12))
    );
    assert_eq!(done["cells_failed"], 0, "{done}");

    // Another worker took the killed one's run over after its lease and resumed it.
    let taken_over = server.json(&format!("/api/runs/{}", killed_run.0));
    assert_eq!(taken_over["status"], "completed", "{taken_over}");
    assert_eq!(rt.block_on(db.claim_holder(JobTable::Run, killed_run.0)).unwrap(), None);

    let events = stream.join().unwrap();
    let names: Vec<&str> = events.iter().map(|(name, _)| name.as_str()).collect();
    assert_eq!(names.first(), Some(&"snapshot"), "{names:?}");
    assert_eq!(names.iter().filter(|n| **n == "episode").count() as u64, EPISODES, "{names:?}");
    assert_eq!(events.last().unwrap().1["status"], "completed", "{names:?}");
    // A trainer state and policy every 2 episodes: 3 checkpoint events, in episode order.
    let checkpoints: Vec<u64> = events
        .iter()
        .filter(|(name, _)| name == "checkpoint")
        .map(|(_, v)| v["episode_idx"].as_u64().unwrap())
        .collect();
    assert_eq!(checkpoints, [2, 4, 6], "{names:?}");

    // Every run: each episode stored once, none missing, and the same metrics as an
    // uninterrupted CLI run of its stored config (the twelve CLI runs train at once).
    let runs: Vec<serde_json::Value> =
        run_ids.iter().map(|id| server.json(&format!("/api/runs/{id}"))).collect();
    let cli_runs: Vec<Child> = runs
        .iter()
        .map(|run| start_cli_run_of(run, &dir.join(format!("cli-{}", run["id"]))))
        .collect();
    for (run, cli) in runs.iter().zip(cli_runs) {
        let id = run["id"].as_i64().unwrap();
        assert_eq!(
            (run["status"].as_str(), run["episodes_done"].as_u64()),
            (Some("completed"), Some(EPISODES))
        );
        assert_eq!(rt.block_on(db.count_episodes(id)).unwrap(), EPISODES, "run {id}");
        let stored = server.episodes(id);
        assert_eq!(stored.keys().copied().collect::<Vec<_>>(), (0..EPISODES).collect::<Vec<_>>());
        assert_same_as_cli_run_started(&stored, run, cli, &dir.join(format!("cli-{id}")));
    }

    // SIGTERM: a worker with nothing left stops cleanly.
    let mut w1 = workers[0].take().unwrap();
    let stopped = Command::new("kill").args(["-TERM", &w1.id().to_string()]).status().unwrap();
    assert!(stopped.success());
    let exit = w1.wait().unwrap();
    assert!(exit.success(), "worker w1 after SIGTERM: {exit:?}");
    for w in workers.iter_mut().flatten() {
        w.kill().ok();
        w.wait().ok();
    }
}

#[test]
fn a_worker_refuses_a_sqlite_store_and_a_server_without_jobs_needs_postgres() {
    let dir = temp_dir("workers-bad");
    let out = bin()
        .args(["worker", "--database"])
        .arg(format!("sqlite://{}", dir.join("runs.db").display()))
        .env_remove("LANDING_LAB_DATABASE")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("PostgreSQL store"), "{err}");

    let out = bin()
        .args(["serve", "--port", "0", "--max-jobs", "0", "--db"])
        .arg(dir.join("runs.db"))
        .args(["--web-dir"])
        .arg(repo_root().join("web"))
        .env_remove("LANDING_LAB_DATABASE")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--max-jobs 0 leaves every job to workers"), "{err}");
}

#[test]
fn a_run_whose_worker_loses_its_connections_mid_run_completes_with_the_same_episodes() {
    if common::skip_slow("a_run_whose_worker_loses_its_connections_mid_run") {
        return;
    }
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let Some(url) = rt.block_on(landing_db::scratch::postgres("workers_conn")).unwrap() else {
        eprintln!("skipped: {} is not set", landing_db::scratch::TEST_POSTGRES_ENV);
        return;
    };
    let dir = temp_dir("workers-conn");
    let server = serve_without_jobs(&url);
    let config = json!({"algo": "td3", "scenario": "b", "episodes": 12, "seed": 4});
    let r = server.post("/api/runs", &json!({"config": config}).to_string());
    assert_eq!(r.status, 201, "{}", r.body);
    let id = r.json()["id"].as_i64().unwrap();
    let log = dir.join("w.log");
    let mut w = worker(&url, "w-conn", &log);
    server.wait_for(&format!("/api/runs/{id}"), Duration::from_secs(120), |v| {
        v["episodes_done"].as_u64().unwrap_or(0) >= 3
    });
    // Cut every client connection to the database but psql's own, again and again for 2 s:
    // the worker's writes in flight fail, and its pool connects again. Only clients of this
    // role: an autovacuum worker on the database is the superuser's, which a test role may
    // not terminate.
    for _ in 0..20 {
        let out = Command::new("psql")
            .arg(url.connect_url())
            .args([
                "-qAtc",
                "SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity \
                WHERE datname = current_database() AND pid <> pg_backend_pid() \
                AND backend_type = 'client backend' AND usename = current_user",
            ])
            .output()
            .expect("psql");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        std::thread::sleep(Duration::from_millis(100));
    }
    let run = server.wait_for(&format!("/api/runs/{id}"), Duration::from_secs(180), |v| {
        v["status"] == "completed"
            || v["status"] == "interrupted"
            || (v["status"] == "failed" && v["error_kind"] != "storage")
    });
    assert_eq!(run["status"], "completed", "{run}");
    w.kill().ok();
    w.wait().ok();
    let retried = std::fs::read_to_string(&log).unwrap().contains("queued again");
    eprintln!(
        "the worker {} the run after a storage fault",
        if retried { "queued again" } else { "never had to queue again" }
    );

    let stored = server.episodes(id);
    assert_same_as_cli_run_of(&stored, &run, &dir.join("cli"));
}

#[test]
fn a_worker_leaves_a_run_of_a_newer_build_to_others_and_says_so() {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let Some(url) = rt.block_on(landing_db::scratch::postgres("workers_version")).unwrap() else {
        eprintln!("skipped: {} is not set", landing_db::scratch::TEST_POSTGRES_ENV);
        return;
    };
    let dir = temp_dir("workers-version");
    let db = rt.block_on(Db::connect(&url)).unwrap();
    // A config of a later version than this build writes.
    let run = rt
        .block_on(db.insert_run(&landing_db::NewRun {
            name: "from a newer build".into(),
            algo: "lcs".into(),
            scenario: "b".into(),
            seed: 1,
            config_json: r#"{"version": 999, "algo": "lcs"}"#.into(),
            episodes_total: 3,
            accepts_web_advice: false,
            tags: vec![],
        }))
        .unwrap();
    let log = dir.join("w.log");
    let mut w = worker(&url, "w-old", &log);
    let start = Instant::now();
    let said = loop {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        if text.contains("this worker cannot run it") || start.elapsed() > Duration::from_secs(30) {
            break text;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    std::thread::sleep(Duration::from_millis(1000)); // a few more polls: it does not claim it again
    w.kill().ok();
    w.wait().ok();
    assert!(said.contains(&format!("run {}: this worker cannot run it", run.id)), "{said}");
    let text = std::fs::read_to_string(&log).unwrap();
    assert_eq!(text.matches("this worker cannot run it").count(), 1, "claimed once: {text}");
    let after = rt.block_on(db.get_run(run.id)).unwrap().unwrap();
    assert_eq!(after.status, landing_db::RunStatus::Queued, "left queued for another worker");
    assert_eq!(rt.block_on(db.claim_holder(JobTable::Run, run.id)).unwrap(), None);
}

#[test]
fn a_worker_stopped_by_sigterm_gives_its_run_back_and_another_finishes_it() {
    if common::skip_slow("a_worker_stopped_by_sigterm_gives_its_run_back") {
        return;
    }
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let Some(url) = rt.block_on(landing_db::scratch::postgres("workers_term")).unwrap() else {
        eprintln!("skipped: {} is not set", landing_db::scratch::TEST_POSTGRES_ENV);
        return;
    };
    let dir = temp_dir("workers-term");
    let server = serve_without_jobs(&url);
    let config = json!({"algo": "lcs", "scenario": "b", "episodes": 12, "seed": 8});
    let r = server.post("/api/runs", &json!({"config": config}).to_string());
    assert_eq!(r.status, 201, "{}", r.body);
    let id = r.json()["id"].as_i64().unwrap();
    let mut a = worker(&url, "w-a", &dir.join("a.log"));
    let running = server.wait_for(&format!("/api/runs/{id}"), Duration::from_secs(120), |v| {
        v["episodes_done"].as_u64().unwrap_or(0) >= 3
    });
    assert_eq!(running["worker"], "w-a", "the API names the worker that holds the run: {running}");
    assert!(running["lease_expires_at"].is_string(), "{running}");
    let term = Command::new("kill").args(["-TERM", &a.id().to_string()]).status().unwrap();
    assert!(term.success());
    let exit = a.wait().unwrap();
    assert!(exit.success(), "w-a after SIGTERM: {exit:?}");
    let db = rt.block_on(Db::connect(&url)).unwrap();
    let given_back = rt.block_on(db.get_run(id)).unwrap().unwrap();
    assert!(!given_back.status.is_final(), "given back, not ended: {:?}", given_back.status);
    assert_eq!(rt.block_on(db.claim_holder(JobTable::Run, id)).unwrap(), None);

    let mut b = worker(&url, "w-b", &dir.join("b.log"));
    // Ended, and its claim released (the worker releases it just after storing the end).
    let run = server.wait_for(&format!("/api/runs/{id}"), Duration::from_secs(180), |v| {
        v["status"] != "running" && v["status"] != "queued" && v["worker"].is_null()
    });
    b.kill().ok();
    b.wait().ok();
    assert_eq!(run["status"], "completed", "{run}");
    assert!(run["lease_expires_at"].is_null(), "{run}");
    let stored = server.episodes(id);
    assert_same_as_cli_run_of(&stored, &run, &dir.join("cli"));
}
