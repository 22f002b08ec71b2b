//! The REST API of a real `landing-lab serve` process, over loopback, against
//! a real SQLite file: create, watch (SSE), cancel, evaluate, compare, delete,
//! bad input, auth, and the OpenAPI document.

mod common;

use std::time::Duration;

use common::{read_sse, request, temp_dir, Server};
use serde_json::json;

const LONG: Duration = Duration::from_secs(120);

fn small_run(algo: &str, seed: u64, episodes: u32) -> String {
    json!({"name": format!("{algo}-{seed}"), "tags": ["test", algo], "config": {"algo": algo, "scenario": "b", "episodes": episodes, "seed": seed}})
        .to_string()
}

#[test]
fn create_watch_evaluate_compare_delete() {
    let dir = temp_dir("api-flow");
    let server = Server::start(&dir.join("runs.db"), &["--checkpoint-every", "2"]);

    let r = server.post("/api/runs", &small_run("td3", 1, 4));
    assert_eq!(r.status, 201, "{}", r.body);
    let run = r.json();
    let id = run["id"].as_i64().unwrap();
    assert_eq!(run["algo"], "td3");

    // Watch it live until it completes.
    let events = read_sse(server.port, &format!("/api/runs/{id}/events"), LONG, |name, v| {
        name == "status" && v["status"] == "completed"
    });
    assert_eq!(events[0].0, "snapshot");
    let episodes: Vec<_> = events.iter().filter(|(n, _)| n == "episode").collect();
    assert!(!episodes.is_empty(), "episode events arrive: {events:?}");
    assert!(events.iter().any(|(n, _)| n == "checkpoint"));
    // Validation (on by default; it runs when the last episode ends) keeps a best policy.
    let best_event = events
        .iter()
        .find(|(n, _)| n == "best_policy")
        .map(|(_, v)| v.clone())
        .expect("a best_policy event");
    assert_eq!(best_event["episode_idx"], 4);
    assert!(best_event["validation_success_rate"].is_number(), "{best_event}");

    let run = server.json(&format!("/api/runs/{id}"));
    assert_eq!(run["status"], "completed");
    assert_eq!(run["episodes_done"], 4);
    assert!(run["recent_success_rate"].is_number(), "{run}");
    let eps = server.json(&format!("/api/runs/{id}/episodes"));
    assert_eq!(eps.as_array().unwrap().len(), 4);
    let page = server.json(&format!("/api/runs/{id}/episodes?offset=2&limit=1"));
    assert_eq!(page[0]["episode_idx"], 2);
    let cks = server.json(&format!("/api/runs/{id}/checkpoints"));
    let last_ck = cks.as_array().unwrap().last().unwrap()["id"].as_i64().unwrap();
    let bytes = server.get(&format!("/api/checkpoints/{last_ck}"));
    assert_eq!(bytes.status, 200);
    assert!(bytes.headers.contains("application/octet-stream"));
    let mut sources: Vec<_> = cks
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["source"].as_str().unwrap(), c["episode_idx"].as_u64().unwrap()))
        .collect();
    sources.sort();
    assert_eq!(sources, [("periodic", 2), ("periodic", 4), ("validation", 4)]);
    let best_id = best_event["checkpoint_id"].as_i64().unwrap();
    let best = cks.as_array().unwrap().iter().find(|c| c["source"] == "validation").unwrap();
    assert_eq!(best["id"].as_i64(), Some(best_id));
    assert_eq!(best["validation_success_rate"], best_event["validation_success_rate"]);

    // Evaluate the best policy by validation (the default is the latest periodic one).
    let body = json!({"speeds_mps": [0.0, 0.5], "trials": 2, "seed": 3, "checkpoint_id": best_id})
        .to_string();
    let r = server.post(&format!("/api/runs/{id}/evaluations"), &body);
    assert_eq!(r.status, 202, "{}", r.body);
    let eval_id = r.json()["id"].as_i64().unwrap();
    let ev = server.wait_for(&format!("/api/evaluations/{eval_id}"), LONG, |v| {
        v["status"] == "completed" || v["status"] == "failed"
    });
    assert_eq!(ev["status"], "completed", "{ev}");
    assert_eq!(ev["checkpoint_id"].as_i64(), Some(best_id));
    assert_eq!(ev["report"]["speeds"].as_array().unwrap().len(), 2);
    assert!(ev["report"]["mean_success_rate"].is_number());
    assert_eq!(server.json(&format!("/api/runs/{id}/evaluations")).as_array().unwrap().len(), 1);

    // Every training episode and every test trial is a replay link that re-simulates exactly.
    let trials = server.json(&format!("/api/evaluations/{eval_id}/recordings"));
    let trial_idx: Vec<_> =
        trials.as_array().unwrap().iter().map(|t| t["episode_idx"].as_u64().unwrap()).collect();
    assert_eq!(trial_idx, [0, 1, 2, 3]);
    let links =
        eps.as_array().unwrap().iter().map(|e| e["recording_id"].as_str().unwrap().to_string());
    for rid in links
        .chain(trials.as_array().unwrap().iter().map(|t| t["id"].as_str().unwrap().to_string()))
    {
        assert_eq!(rid.len(), 24, "{rid}");
        let rec = server.json(&format!("/api/recordings/{rid}"));
        let cfg = landing_sim::SimConfig::from_json(&rec["sim_config"].to_string()).unwrap();
        let actions: Vec<[f32; 3]> = serde_json::from_value(rec["actions"].clone()).unwrap();
        let replayed = landing_sim::replay::replay_verified(
            &cfg,
            rec["seed"].as_u64().unwrap(),
            &actions,
            rec["final_state_hash"].as_str().unwrap().parse().unwrap(),
        )
        .unwrap_or_else(|e| panic!("{} recording {rid}: {e}", rec["kind"]));
        assert_eq!(
            replayed.outcome.map(|o| o.as_str().to_string()).as_deref(),
            rec["outcome"].as_str()
        );
    }
    assert_eq!(server.get("/api/evaluations/999/recordings").status, 404);

    // A named suite: one trial of each condition of the hard suite, each labelled.
    let r =
        server.post(&format!("/api/runs/{id}/evaluations"), r#"{"suite": "hard", "trials": 1}"#);
    assert_eq!(r.status, 202, "{}", r.body);
    let hard_id = r.json()["id"].as_i64().unwrap();
    let hard = server.wait_for(&format!("/api/evaluations/{hard_id}"), LONG, |v| {
        v["status"] == "completed" || v["status"] == "failed"
    });
    assert_eq!(hard["status"], "completed", "{hard}");
    assert_eq!(hard["settings"]["suite"], "hard");
    let labels: Vec<&str> = hard["report"]["speeds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["condition"].as_str().unwrap())
        .collect();
    assert_eq!(labels.len(), 7, "{labels:?}");
    for want in ["turning", "weaving", "stop-and-go", "reversing", "gusts", "latency"] {
        assert!(labels.iter().any(|l| l.contains(want)), "{want} in {labels:?}");
    }
    let r = server
        .post(&format!("/api/runs/{id}/evaluations"), r#"{"suite": "hard", "speeds_mps": [0.5]}"#);
    assert_eq!((r.status, r.json()["field"].as_str()), (422, Some("suite")), "{}", r.body);
    // The policy trained on the truth, tested on the camera: allowed, and the report says both.
    let r = server.post(
        &format!("/api/runs/{id}/evaluations"),
        r#"{"perception": "vision", "speeds_mps": [0.5], "trials": 2}"#,
    );
    assert_eq!(r.status, 202, "{}", r.body);
    let seen_id = r.json()["id"].as_i64().unwrap();
    let seen = server.wait_for(&format!("/api/evaluations/{seen_id}"), LONG, |v| {
        v["status"] == "completed" || v["status"] == "failed"
    });
    assert_eq!(seen["status"], "completed", "{seen}");
    assert_eq!(seen["settings"]["perception"], "vision");
    assert_eq!(seen["report"]["perception"], "vision");
    assert_eq!(seen["report"]["trained_perception"], "ground-truth");
    assert_eq!(hard["report"]["perception"], "ground-truth", "the run's own by default");
    let r = server.post(&format!("/api/runs/{id}/evaluations"), r#"{"perception": "lidar"}"#);
    assert_eq!((r.status, r.json()["field"].as_str()), (422, Some("perception")), "{}", r.body);
    let run = server.get(&format!("/api/runs/{id}")).json();
    assert_eq!(run["config"]["perception"], "ground-truth");
    assert_eq!(run["config"]["version"], 3);
    // A run that sees through the camera trains, and its evaluations fly on vision.
    let body = json!({"name": "vision", "config": {"algo": "td3", "scenario": "b", "episodes": 2, "seed": 5,
        "perception": "vision", "vision": {"velocity": "difference"}, "validation": {"every_episodes": 0}}});
    let r = server.post("/api/runs", &body.to_string());
    assert_eq!(r.status, 201, "{}", r.body);
    let vid = r.json()["id"].as_i64().unwrap();
    let done = server.wait_for(&format!("/api/runs/{vid}"), LONG, |v| {
        ["completed", "failed"].contains(&v["status"].as_str().unwrap_or(""))
    });
    assert_eq!(done["status"], "completed", "{done}");
    assert_eq!(done["config"]["vision"]["velocity"], "difference");
    let r = server
        .post(&format!("/api/runs/{vid}/evaluations"), r#"{"speeds_mps": [0.2], "trials": 1}"#);
    assert_eq!(r.status, 202, "{}", r.body);
    let ev_id = r.json()["id"].as_i64().unwrap();
    let ev = server.wait_for(&format!("/api/evaluations/{ev_id}"), LONG, |v| {
        v["status"] == "completed" || v["status"] == "failed"
    });
    assert_eq!(
        (ev["report"]["perception"].as_str(), ev["report"]["trained_perception"].as_str()),
        (Some("vision"), Some("vision")),
        "{ev}"
    );
    // f32 settings read back as written, not widened to 0.20000000298023224.
    let raw = server.get(&format!("/api/evaluations/{ev_id}")).body;
    assert!(raw.contains(r#""speeds_mps":[0.2]"#), "{raw}");
    let bad = json!({"config": {"perception": "vision", "vision": {"velocity_window_frames": 0}}});
    let r = server.post("/api/runs", &bad.to_string());
    assert_eq!(
        (r.status, r.json()["field"].as_str()),
        (422, Some("config.vision.velocity_window_frames")),
        "{}",
        r.body
    );
    // The replay page is served for any recording id; the id alone names the episode.
    let page = server.get("/replay/0123456789abcdef01234567");
    assert_eq!(page.status, 200);
    assert!(page.body.contains("replay.js"), "{}", page.body);

    // A second seed, then compare the group and the runs one by one.
    let id2 = server.post("/api/runs", &small_run("td3", 2, 4)).json()["id"].as_i64().unwrap();
    server.wait_for(&format!("/api/runs/{id2}"), LONG, |v| v["status"] == "completed");
    let cmp = server.json(&format!("/api/compare?groups={id},{id2};{id}"));
    let groups = cmp["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 2);
    assert_eq!(groups[0]["episodes"][0]["n"], 2);
    assert!(groups[0]["episodes"][0]["return_ci95"].is_number());
    assert!(groups[1]["episodes"][0]["return_ci95"].is_null());

    // Filters and paging.
    let list = server.json("/api/runs?algo=td3&status=completed&tag=test&limit=1");
    assert_eq!(list["total"], 2);
    assert_eq!(list["runs"].as_array().unwrap().len(), 1);
    assert_eq!(server.json("/api/runs?algo=lcs")["total"], 0);

    // Delete.
    assert_eq!(server.request("DELETE", &format!("/api/runs/{id2}"), None).status, 204);
    assert_eq!(server.get(&format!("/api/runs/{id2}")).status, 404);
}

#[test]
fn cancel_a_running_run() {
    let dir = temp_dir("api-cancel");
    let server = Server::start(&dir.join("runs.db"), &["--max-jobs", "1"]);
    let id = server.post("/api/runs", &small_run("lcs", 5, 400)).json()["id"].as_i64().unwrap();
    // With one job slot, a second run waits in the queue; cancelling it is immediate.
    let queued = server.post("/api/runs", &small_run("td3", 6, 400)).json();
    assert_eq!(queued["status"], "queued");
    let r = server.post(&format!("/api/runs/{}/cancel", queued["id"]), "");
    assert_eq!(r.json()["status"], "cancelled", "{}", r.body);
    server.wait_for(&format!("/api/runs/{id}"), LONG, |v| {
        v["episodes_done"].as_u64().unwrap_or(0) >= 1
    });
    let r = server.post(&format!("/api/runs/{id}/cancel"), "");
    assert_eq!(r.status, 202, "{}", r.body);
    let run = server.wait_for(&format!("/api/runs/{id}"), LONG, |v| v["status"] == "cancelled");
    assert!(run["episodes_done"].as_u64().unwrap() < 400);
    let r = server.post(&format!("/api/runs/{id}/cancel"), "");
    assert_eq!(r.status, 409, "cancelling twice is a conflict: {}", r.body);
}

/// An SSE connection (asking the server to close it when the response ends), read line by
/// line: `event`/`data` pairs, and whether the stream ended (rather than timed out).
struct SseReader {
    lines: std::io::Lines<std::io::BufReader<std::net::TcpStream>>,
    name: String,
}

impl SseReader {
    fn open(port: u16, path: &str, timeout: Duration) -> SseReader {
        use std::io::{BufRead, Write};
        let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
        s.set_read_timeout(Some(timeout)).unwrap();
        write!(s, "GET {path} HTTP/1.1\r\nHost: localhost\r\nAccept: text/event-stream\r\nConnection: close\r\n\r\n").unwrap();
        SseReader { lines: std::io::BufReader::new(s).lines(), name: String::new() }
    }

    /// The next event, `Ok(None)` when the stream ended, `Err` when nothing came in time.
    /// Keep-alive comments every 15 s do not count as events: `deadline` bounds the wait.
    fn next(&mut self) -> Result<Option<(String, serde_json::Value)>, std::io::Error> {
        let deadline = std::time::Instant::now() + Duration::from_secs(30);
        for line in self.lines.by_ref() {
            let line = line?;
            if std::time::Instant::now() > deadline {
                return Err(std::io::Error::new(std::io::ErrorKind::TimedOut, "no event in 30 s"));
            }
            if let Some(n) = line.strip_prefix("event: ") {
                self.name = n.trim().to_string();
            } else if let Some(d) = line.strip_prefix("data: ") {
                let v = serde_json::from_str(d.trim()).unwrap_or(serde_json::Value::Null);
                return Ok(Some((self.name.clone(), v)));
            }
        }
        Ok(None)
    }
}

#[test]
fn the_event_stream_of_a_final_run_ends() {
    let dir = temp_dir("api-sse-end");
    let server = Server::start(&dir.join("runs.db"), &["--max-jobs", "1"]);
    let running = server.post("/api/runs", &small_run("td3", 7, 400)).json();
    let queued = server.post("/api/runs", &small_run("td3", 8, 400)).json();
    assert_eq!(queued["status"], "queued");
    let id = queued["id"].as_i64().unwrap();
    let path = format!("/api/runs/{id}/events");
    // Watched while it finishes (a cancel of a queued run is immediate): the final status
    // event comes, then the stream ends.
    let t0 = std::time::Instant::now();
    let mut sse = SseReader::open(server.port, &path, Duration::from_secs(30));
    let (name, snapshot) = sse.next().unwrap().unwrap();
    eprintln!("snapshot after {:?}", t0.elapsed());
    assert_eq!((name.as_str(), &snapshot["status"]), ("snapshot", &json!("queued")));
    let r = server.post(&format!("/api/runs/{id}/cancel"), "");
    assert_eq!(r.json()["status"], "cancelled", "{}", r.body);
    let (name, last) = sse.next().expect("the final status arrives in time").unwrap();
    assert_eq!((name.as_str(), &last["status"]), ("status", &json!("cancelled")));
    assert!(sse.next().expect("the stream ends, not times out").is_none());
    eprintln!("first stream ended after {:?}", t0.elapsed());
    // Opened on the finished run: the snapshot, then the end.
    let mut sse = SseReader::open(server.port, &path, Duration::from_secs(30));
    let (name, snapshot) = sse.next().unwrap().unwrap();
    assert_eq!((name.as_str(), &snapshot["status"]), ("snapshot", &json!("cancelled")));
    assert!(sse.next().expect("the stream ends, not times out").is_none());
    eprintln!("second stream ended after {:?}", t0.elapsed());
    server.post(&format!("/api/runs/{}/cancel", running["id"]), "");
}

#[test]
fn bad_input_gets_4xx_with_a_message() {
    let dir = temp_dir("api-bad");
    let server = Server::start(&dir.join("runs.db"), &[]);
    let cases: Vec<(&str, &str, &str, u16, &str)> = vec![
        ("POST", "/api/runs", r#"{"config": {"algo": "sarsa"}}"#, 422, "config.algo"),
        ("POST", "/api/runs", r#"{"config": {"episodes": -5}}"#, 422, "config.episodes"),
        ("POST", "/api/runs", r#"{"config": {"episodes": 0}}"#, 422, "episodes"),
        ("POST", "/api/runs", r#"{"config": {"td3": {"tau": 7.0}}}"#, 422, "config.td3"),
        ("POST", "/api/runs", r#"{"config": {}, "colour": "red"}"#, 422, "colour"),
        ("POST", "/api/runs", r#"{"config": "#, 400, "invalid JSON"),
        ("POST", "/api/runs", r#"{"tags": ["", "x"], "config": {}}"#, 422, "tags[0]"),
        (
            "POST",
            "/api/runs",
            r#"{"config": {"scenario": "c", "sim": {}}}"#,
            422,
            "config.scenario",
        ),
        (
            "POST",
            "/api/runs",
            r#"{"config": {"sim": {"reward": {"landed_gain": -1}}}}"#,
            422,
            "landed_gain",
        ),
        ("GET", "/api/runs?status=sleeping", "", 400, "status"),
        ("POST", "/api/recordings", r#"{"kind": "training"}"#, 422, "kind"),
        ("GET", "/api/runs?limit=0", "", 400, "limit"),
        ("GET", "/api/runs/abc", "", 400, "path"),
        ("GET", "/api/runs/999", "", 404, "run 999"),
        ("POST", "/api/runs/999/cancel", "", 404, "run 999"),
        ("GET", "/api/compare?groups=1,x", "", 400, "groups"),
        ("GET", "/api/compare?groups=424242", "", 404, "run 424242"),
        ("POST", "/api/runs/999/evaluations", "{}", 404, "run 999"),
        ("GET", "/api/no/such/thing", "", 404, "not found"),
    ];
    for (method, path, body, want, needle) in cases {
        let r =
            server.request(method, path, (!body.is_empty() || method == "POST").then_some(body));
        assert_eq!(r.status, want, "{method} {path} {body}: {}", r.body);
        let v = r.json();
        assert!(
            v["error"].as_str().unwrap().contains(needle)
                || v["field"].as_str().unwrap_or("").contains(needle),
            "{method} {path}: {v}"
        );
    }
    // Not JSON at all, and too large.
    let r = request(
        server.port,
        "POST",
        "/api/runs",
        Some("algo=td3"),
        &[("Content-Type", "text/plain")],
    );
    assert_eq!(r.status, 415);
    let big = format!(r#"{{"name": "{}", "config": {{}}}}"#, "x".repeat(2 << 20));
    let r = server.post("/api/runs", &big);
    assert_eq!(r.status, 413, "{}", r.body);
    // An evaluation needs a checkpoint.
    let id = server.post("/api/runs", &small_run("td3", 9, 400)).json()["id"].as_i64().unwrap();
    server.post(&format!("/api/runs/{id}/cancel"), "");
    // A partial `sim` object changes the scenario's simulator, it does not replace it.
    let r = server.post("/api/runs", r#"{"config": {"scenario": "b", "episodes": 400, "sim": {"reward": {"landed_gain": 3.0}}}}"#);
    assert_eq!(r.status, 201, "{}", r.body);
    let partial = r.json()["id"].as_i64().unwrap();
    server.post(&format!("/api/runs/{partial}/cancel"), "");
    let stored = server.json(&format!("/api/runs/{partial}"));
    assert_eq!(stored["config"]["sim"]["trajectory"]["kind"], "scenario_b", "{stored}");
    assert_eq!(stored["config"]["sim"]["reward"]["landed_gain"], 3.0);
    let r = server.post(&format!("/api/runs/{id}/evaluations"), r#"{"trials": 5000}"#);
    assert_eq!(r.status, 422, "{}", r.body);
}

#[test]
fn token_guards_mutating_endpoints() {
    let dir = temp_dir("api-token");
    let server = Server::start(&dir.join("runs.db"), &["--token", "s3cret-token"]);
    assert_eq!(server.get("/api/runs").status, 200, "reads stay open");
    let r = server.post("/api/runs", &small_run("td3", 1, 2));
    assert_eq!(r.status, 401);
    assert!(r.json()["error"].as_str().unwrap().contains("token"));
    let r = request(
        server.port,
        "POST",
        "/api/runs",
        Some(&small_run("td3", 1, 2)),
        &[("Authorization", "Bearer wrong-token")],
    );
    assert_eq!(r.status, 401);
    let r = request(
        server.port,
        "POST",
        "/api/runs",
        Some(&small_run("td3", 1, 2)),
        &[("Authorization", "Bearer s3cret-token")],
    );
    assert_eq!(r.status, 201, "{}", r.body);
}

#[test]
fn openapi_document_covers_the_routes() {
    let dir = temp_dir("api-openapi");
    let server = Server::start(&dir.join("runs.db"), &[]);
    let doc = server.json("/api/openapi.json");
    assert!(doc["openapi"].as_str().unwrap().starts_with('3'));
    let paths = doc["paths"].as_object().unwrap();
    let expected = [
        ("/api/runs", "post"),
        ("/api/runs", "get"),
        ("/api/runs/{id}", "get"),
        ("/api/runs/{id}", "delete"),
        ("/api/runs/{id}", "patch"),
        ("/api/runs/{id}/config.json", "get"),
        ("/api/runs/{id}/metrics.csv", "get"),
        ("/api/runs/{id}/metrics.jsonl", "get"),
        ("/api/runs/{id}/episodes", "get"),
        ("/api/runs/{id}/checkpoints", "get"),
        ("/api/checkpoints/{id}", "get"),
        ("/api/runs/{id}/cancel", "post"),
        ("/api/runs/{id}/resume", "post"),
        ("/api/runs/{id}/events", "get"),
        ("/api/runs/{id}/evaluations", "post"),
        ("/api/runs/{id}/evaluations", "get"),
        ("/api/evaluations/{id}", "get"),
        ("/api/evaluations/{id}/recordings", "get"),
        ("/api/recordings", "post"),
        ("/api/recordings/{id}", "get"),
        ("/api/runs/{id}/advice", "post"),
        ("/api/runs/{id}/advice", "get"),
        ("/api/compare", "get"),
        ("/api/health", "get"),
        ("/api/studies", "post"),
        ("/api/studies", "get"),
        ("/api/studies/{id}", "get"),
        ("/api/studies/{id}", "delete"),
        ("/api/studies/{id}/cells", "get"),
        ("/api/studies/{id}/cancel", "post"),
        ("/api/studies/{id}/report", "get"),
        ("/api/studies/{id}/report.md", "get"),
        ("/api/studies/{id}/report.html", "get"),
    ];
    for (path, method) in expected {
        assert!(
            paths.get(path).and_then(|p| p.get(method)).is_some(),
            "{method} {path} missing from the document"
        );
    }
    // Every documented operation answers something other than the API's 404 for unknown endpoints.
    for (path, ops) in paths {
        for method in ops.as_object().unwrap().keys() {
            let concrete = path.replace("{id}", "1");
            let body = (method == "post" || method == "patch").then_some("{}");
            let r = server.request(
                &method.to_uppercase(),
                &format!("{concrete}{}", if path == "/api/compare" { "?groups=1" } else { "" }),
                body,
            );
            if concrete.ends_with("/events") {
                continue;
            }
            assert!(
                !r.body.contains("API endpoint not found"),
                "{method} {path} is documented but not routed"
            );
        }
    }
    let schemas = &doc["components"]["schemas"];
    assert!(schemas["CreateRun"].is_object());
    // Every reference resolves (a schema left out of the components is skipped by clients).
    let text = doc.to_string();
    for reference in text.split("\"#/components/schemas/").skip(1) {
        let name = reference.split('"').next().unwrap();
        assert!(
            schemas[name].is_object(),
            "#/components/schemas/{name} is referenced, not defined"
        );
    }
    // The stored rows' enums are documented with the values the JSON carries.
    for (name, value) in [
        ("RunStatus", "interrupted"),
        ("CheckpointKind", "trainer_state"),
        ("CheckpointSource", "validation"),
        ("RecordingKind", "advised"),
        ("ClientRecordingKind", "live"),
    ] {
        let values = schemas[name]["enum"].as_array();
        assert!(values.is_some_and(|v| v.iter().any(|x| x == value)), "{name}: {}", schemas[name]);
    }
}

#[test]
fn edit_search_and_download_a_run() {
    let dir = temp_dir("api-tracking");
    let db = dir.join("runs.db");
    let server = Server::start(&db, &["--checkpoint-every", "2"]);
    let id = server.post("/api/runs", &small_run("td3", 11, 2)).json()["id"].as_i64().unwrap();
    let other = server.post("/api/runs", &small_run("td3", 12, 400)).json()["id"].as_i64().unwrap();
    server.post(&format!("/api/runs/{other}/cancel"), "");
    server.wait_for(&format!("/api/runs/{id}"), LONG, |v| v["status"] == "completed");
    let path = format!("/api/runs/{id}");

    // An edit changes what it names and leaves the rest.
    let body = json!({"name": "Gusty sweep", "tags": ["sweep", "gusts"], "notes": "wind to 1.2 m/s\nsecond line"});
    let r = server.request("PATCH", &path, Some(&body.to_string()));
    assert_eq!(r.status, 200, "{}", r.body);
    let run = r.json();
    assert_eq!(
        (run["name"].as_str(), run["notes"].as_str()),
        (Some("Gusty sweep"), Some("wind to 1.2 m/s\nsecond line"))
    );
    assert_eq!(run["tags"], json!(["gusts", "sweep"]));
    assert_eq!(run["status"], "completed");
    let r = server.request("PATCH", &path, Some(r#"{"notes": "short", "name": null}"#));
    assert_eq!((r.status, r.json()["name"].as_str()), (200, Some("Gusty sweep")), "{}", r.body);
    assert_eq!(r.json()["tags"], json!(["gusts", "sweep"]));

    // Bad edits name the field; nothing changes.
    let long_notes = json!({"notes": "n".repeat(10_001)}).to_string();
    let long_tags =
        json!({"tags": (0..21).map(|i| format!("t{i}")).collect::<Vec<_>>()}).to_string();
    let cases: Vec<(&str, &str)> = vec![
        (r#"{"name": "   "}"#, "name"),
        (r#"{"name": 5}"#, "name"),
        (r#"{"name": "a\u0000b"}"#, "name"),
        (r#"{"notes": "a\u0000b"}"#, "notes"),
        (&long_notes, "notes"),
        (r#"{"tags": ["ok", ""]}"#, "tags[1]"),
        (r#"{"tags": ["a\u0007b"]}"#, "tags[0]"),
        (&long_tags, "tags"),
        (r#"{"colour": "red"}"#, "colour"),
    ];
    for (body, field) in cases {
        let r = server.request("PATCH", &path, Some(body));
        assert_eq!(
            (r.status, r.json()["field"].as_str()),
            (422, Some(field)),
            "{body}: {}",
            r.body
        );
    }
    assert_eq!(server.request("PATCH", &path, Some(r#"{"name": "#)).status, 400);
    let r = server.request("PATCH", "/api/runs/424242", Some(r#"{"name": "x"}"#));
    assert_eq!(r.status, 404, "{}", r.body);
    assert!(r.json()["error"].as_str().unwrap().contains("run 424242"));
    let r = request(server.port, "PATCH", &path, Some("name=x"), &[("Content-Type", "text/plain")]);
    assert_eq!(r.status, 415);
    assert_eq!(server.json(&path)["notes"], "short");

    // Search by name or notes, in any case, with the tag filter.
    let ids = |q: &str| -> Vec<i64> {
        server.json(&format!("/api/runs?{q}"))["runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["id"].as_i64().unwrap())
            .collect()
    };
    assert_eq!(ids("q=GUSTY"), [id]);
    assert_eq!(ids("q=short"), [id], "notes");
    assert_eq!(ids("q=td3-12"), [other]);
    assert_eq!(ids("q=sweep&tag=gusts"), [id]);
    assert!(ids("q=sweep&tag=test").is_empty(), "its tags were replaced");
    assert_eq!(ids("tag=test"), [other]);
    assert!(ids("q=%25").is_empty());
    assert_eq!(server.get("/api/runs?q=").status, 400);
    let r = server.get("/api/runs?tag=a%00b");
    assert_eq!(r.status, 400, "{}", r.body);
    assert!(
        r.json()["error"].as_str().unwrap().contains("tag must not contain a NUL"),
        "{}",
        r.body
    );

    // Downloads: config, metrics as CSV and JSON lines, a checkpoint, each an attachment.
    let r = server.get(&format!("{path}/config.json"));
    assert_eq!(r.status, 200);
    assert!(
        r.headers.contains(&format!("attachment; filename=\"run-{id}-config.json\"")),
        "{}",
        r.headers
    );
    assert_eq!(r.json(), server.json(&path)["config"]);
    let r = server.get(&format!("{path}/metrics.csv"));
    assert_eq!(r.status, 200);
    assert!(
        r.headers.contains("text/csv") && r.headers.contains(&format!("run-{id}-metrics.csv")),
        "{}",
        r.headers
    );
    let lines: Vec<&str> = r.body.lines().collect();
    assert_eq!(lines.len(), 3, "{}", r.body);
    let header: Vec<&str> = lines[0].split(',').collect();
    for col in [
        "episode_idx",
        "episode_return",
        "success",
        "outcome",
        "updates",
        "mean_critic_loss",
        "mean_actor_loss",
        "mean_q",
        "mean_abs_td_error",
        "recording_id",
    ] {
        assert!(header.contains(&col), "{col} in {header:?}");
    }
    assert!(lines[1].starts_with("0,") && lines[2].starts_with("1,"));
    let r = server.get(&format!("{path}/metrics.jsonl"));
    assert!(
        r.headers.contains("application/x-ndjson")
            && r.headers.contains(&format!("run-{id}-metrics.jsonl"))
    );
    let steps: Vec<serde_json::Value> =
        r.body.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let eps = server.json(&format!("{path}/episodes"));
    assert_eq!(steps.len(), 2);
    for (s, e) in steps.iter().zip(eps.as_array().unwrap()) {
        assert_eq!(s["_step"], e["episode_idx"]);
        assert_eq!(s["episode_return"], e["episode_return"]);
        assert_eq!(s["updates"], e["metrics"]["updates"]);
    }
    for bad in ["config.json", "metrics.csv", "metrics.jsonl"] {
        assert_eq!(server.get(&format!("/api/runs/424242/{bad}")).status, 404);
    }
    let ck = server.json(&format!("{path}/checkpoints"))[0].clone();
    let r = server.get(&format!("/api/checkpoints/{}", ck["id"]));
    assert!(
        r.headers.contains(&format!(
            "filename=\"run-{id}-policy-{}-episode-{}.llp\"",
            ck["id"], ck["episode_idx"]
        )),
        "{}",
        r.headers
    );

    // The edit is stored.
    drop(server);
    let server = Server::start(&db, &[]);
    let run = server.json(&path);
    assert_eq!((run["name"].as_str(), run["notes"].as_str()), (Some("Gusty sweep"), Some("short")));
}
