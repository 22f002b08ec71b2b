//! Studies through a real `landing-lab serve` process and a real SQLite file: launch a
//! small matrix, follow it to its report, survive a kill -9 mid-study, bad requests,
//! and the `landing-lab study` command.

mod common;

use std::time::Duration;

use common::{bin, repo_root, temp_dir, Server};
use serde_json::{json, Value};

const LONG: Duration = Duration::from_secs(300);

/// 2 algorithms x 1 scenario x 2 seeds of 3 episodes, each policy tested with 2 trials at 2 speeds.
fn small_study(name: &str) -> String {
    json!({
        "name": name,
        "algos": ["td3", "lcs"],
        "scenarios": ["b"],
        "seeds": 2,
        "episodes": 3,
        "config": {"validation": {"every_episodes": 3, "trials_per_speed": 1}},
        "tests": {"speeds_mps": [0.0, 0.5], "trials": 2, "seed": 5},
    })
    .to_string()
}

fn ended(v: &Value) -> bool {
    v["status"] != "running"
}

#[test]
fn a_study_trains_tests_and_reports_its_matrix() {
    let dir = temp_dir("study-flow");
    let server = Server::start(&dir.join("runs.db"), &["--max-jobs", "2"]);
    let r = server.post("/api/studies", &small_study("small <b>"));
    assert_eq!(r.status, 201, "{}", r.body);
    let study = r.json();
    let id = study["id"].as_i64().unwrap();
    assert_eq!(
        (study["status"].as_str(), study["cells_total"].as_u64()),
        (Some("running"), Some(4))
    );
    assert_eq!(server.json("/api/studies").as_array().unwrap().len(), 1);

    let done = server.wait_for(&format!("/api/studies/{id}"), LONG, ended);
    assert_eq!(done["status"], "completed", "{done}");
    assert_eq!((done["cells_trained"].as_u64(), done["cells_tested"].as_u64()), (Some(4), Some(4)));
    assert_eq!(done["cells_failed"], 0);

    let cells = server.json(&format!("/api/studies/{id}/cells"));
    let cells = cells.as_array().unwrap();
    let matrix: Vec<_> =
        cells.iter().map(|c| (c["algo"].as_str().unwrap(), c["seed"].as_u64().unwrap())).collect();
    assert_eq!(matrix, [("td3", 0), ("td3", 1), ("lcs", 0), ("lcs", 1)]);
    for c in cells {
        assert_eq!(c["run_status"], "completed", "{c}");
        assert_eq!(c["evaluation_status"], "completed", "{c}");
        assert!(c["mean_success_rate"].is_number(), "{c}");
        // the cell's test is an ordinary evaluation of its run, with the study's settings,
        // of the policy validation kept
        let ev = server.json(&format!("/api/evaluations/{}", c["evaluation_id"]));
        assert_eq!(ev["run_id"], c["run_id"]);
        assert_eq!(ev["settings"]["trials"], 2);
        assert_eq!(ev["settings"]["seed"], 5);
        assert_eq!(ev["settings"]["checkpoint_source"], "validation");
        let run = server.json(&format!("/api/runs/{}", c["run_id"]));
        assert_eq!(run["episodes_done"], 3);
    }

    let report = server.json(&format!("/api/studies/{id}/report"));
    let text = report.to_string();
    assert!(text.contains("td3") && text.contains("lcs"), "{text}");
    let md = server.get(&format!("/api/studies/{id}/report.md"));
    assert_eq!(md.status, 200);
    assert!(md.headers.to_ascii_lowercase().contains("text/markdown"), "{}", md.headers);
    assert!(md.headers.contains("attachment"), "{}", md.headers);
    assert!(md.body.contains("83.75"), "the paper's figure beside ours: {}", md.body);
    let html = server.get(&format!("/api/studies/{id}/report.html"));
    assert_eq!(html.status, 200);
    assert!(html.body.contains("<svg"), "figures");
    assert!(!html.body.contains("small <b>"), "the name is escaped");
    assert!(html.headers.contains("default-src 'none'"), "{}", html.headers);
    let saved = server.get(&format!("/api/studies/{id}/report.html?download=true"));
    assert!(saved.headers.contains("attachment"), "{}", saved.headers);

    // an ended study cannot be cancelled; deleting it takes its runs, or keeps them
    assert_eq!(server.post(&format!("/api/studies/{id}/cancel"), "").status, 409);
    let run_id = cells[0]["run_id"].as_i64().unwrap();
    let r = server.request("DELETE", &format!("/api/studies/{id}?keep_runs=true"), None);
    assert_eq!(r.status, 204, "{}", r.body);
    assert_eq!(server.get(&format!("/api/studies/{id}")).status, 404);
    assert_eq!(server.get(&format!("/api/runs/{run_id}")).status, 200, "kept");
}

#[test]
fn a_study_cancels_and_refuses_bad_requests() {
    let dir = temp_dir("study-bad");
    let server = Server::start(&dir.join("runs.db"), &["--max-jobs", "1"]);
    for (body, field) in [
        (json!({"seeds": 0}), "seeds"),
        (json!({"algos": ["td4"]}), ""),
        (json!({"sweep": {"grid": {"td3.batch_size": [-5]}}}), "config.td3.batch_size"),
        (json!({"tests": {"trials": 5000}}), "tests.trials"),
        (
            json!({"preset": "paper", "seeds": 100, "sweep": {"grid": {"td3.actor_lr": [0.1, 0.2]}}}),
            "seeds",
        ),
        (json!({"unknown": 1}), ""),
        // PostgreSQL cannot store it; both engines refuse it, naming the field.
        (json!({"name": "a\u{0}b"}), "name"),
        (json!({"config": {"td3": {"label": ["x", "a\u{0}"]}}}), "config.td3.label[1]"),
    ] {
        let r = server.post("/api/studies", &body.to_string());
        assert!(r.status == 422 || r.status == 400, "{body}: {} {}", r.status, r.body);
        let e = r.json();
        assert!(e["error"].as_str().is_some_and(|m| !m.is_empty()), "{}", r.body);
        if !field.is_empty() {
            assert_eq!(e["field"], field, "{body}: {}", r.body);
        }
    }
    assert_eq!(server.json("/api/studies").as_array().unwrap().len(), 0, "nothing stored");
    assert_eq!(
        server.json("/api/runs")["total"],
        0,
        "no run stored: {}",
        server.get("/api/runs").body
    );
    assert_eq!(server.get("/api/studies/12345").status, 404);
    assert_eq!(server.get("/api/studies/12345/report.md").status, 404);

    // a running study: deleting it is refused until it is cancelled
    let body = json!({"algos": ["td3"], "seeds": 3, "episodes": 400}).to_string();
    let id = server.post("/api/studies", &body).json()["id"].as_i64().unwrap();
    assert_eq!(server.request("DELETE", &format!("/api/studies/{id}"), None).status, 409);
    let r = server.post(&format!("/api/studies/{id}/cancel"), "");
    assert_eq!(r.status, 202, "{}", r.body);
    assert_eq!(r.json()["status"], "cancelled");
    for c in server.json(&format!("/api/studies/{id}/cells")).as_array().unwrap() {
        let run = server.wait_for(&format!("/api/runs/{}", c["run_id"]), LONG, |r| {
            r["status"] != "queued" && r["status"] != "running"
        });
        assert_eq!(run["status"], "cancelled", "{run}");
    }
    let r = server.request("DELETE", &format!("/api/studies/{id}"), None);
    assert_eq!(r.status, 204, "{}", r.body);
    assert_eq!(server.json("/api/runs")["total"], 0, "its runs went with it");
}

#[test]
fn a_study_survives_a_kill_9_and_completes_after_the_restart() {
    if common::skip_slow("a_study_survives_a_kill_9_and_completes_after_the_restart") {
        return;
    }
    let dir = temp_dir("study-crash");
    let db = dir.join("runs.db");
    let body = json!({
        "algos": ["td3"], "seeds": 2, "episodes": 8,
        "config": {"validation": {"every_episodes": 4, "trials_per_speed": 1}},
        "tests": {"speeds_mps": [0.5], "trials": 2},
    })
    .to_string();
    let server = Server::start(&db, &["--max-jobs", "1", "--checkpoint-every", "2"]);
    let id = server.post("/api/studies", &body).json()["id"].as_i64().unwrap();
    // killed once the first run is part way through
    server.wait_for(&format!("/api/studies/{id}/cells"), LONG, |cells| {
        cells[0]["episodes_done"].as_u64().is_some_and(|n| n >= 3)
    });
    server.kill9();
    common::assert_db_sound(&db);

    let server = Server::start(&db, &["--max-jobs", "1", "--checkpoint-every", "2"]);
    let done = server.wait_for(&format!("/api/studies/{id}"), LONG, ended);
    assert_eq!(done["status"], "completed", "{done}");
    assert_eq!(done["cells_tested"], 2, "{done}");
    for c in server.json(&format!("/api/studies/{id}/cells")).as_array().unwrap() {
        let eps = server.episodes(c["run_id"].as_i64().unwrap());
        assert_eq!(eps.keys().copied().collect::<Vec<_>>(), (0..8).collect::<Vec<u64>>(), "{c}");
    }
}

#[test]
fn the_study_command_runs_a_study_and_writes_its_report() {
    let dir = temp_dir("study-cli");
    let spec = dir.join("study.json");
    std::fs::write(&spec, small_study("cli")).unwrap();
    let md = dir.join("report.md");
    let html = dir.join("report.html");
    let out = bin()
        .args(["study", "run", "--spec"])
        .arg(&spec)
        .args(["--algos", "lcs", "--seeds", "1", "--port", "0", "--web-dir"])
        .arg(repo_root().join("web"))
        .arg("--db")
        .arg(dir.join("runs.db"))
        .arg("--report-md")
        .arg(&md)
        .arg("--report-html")
        .arg(&html)
        .env_remove("LANDING_LAB_TOKEN")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("study 1: 1 runs queued"), "{stdout}");
    assert!(stdout.contains("/#/studies/1"), "{stdout}");
    assert!(stdout.contains("study 1 completed: 1 of 1 runs tested"), "{stdout}");
    let md = std::fs::read_to_string(&md).unwrap();
    assert!(md.contains("| LCS | b |"), "{md}");
    assert!(md.contains("83.75"), "{md}");
    assert!(std::fs::read_to_string(&html).unwrap().contains("<svg"));

    // a bad option is refused before anything is stored
    let out = bin()
        .args(["study", "paper", "--seeds", "0", "--port", "0", "--db"])
        .arg(dir.join("other.db"))
        .args(["--web-dir"])
        .arg(repo_root().join("web"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("seeds"), "{err}");
}
