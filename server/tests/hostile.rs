//! Hostile clients against a real `landing-lab serve` on loopback: cross-site and
//! DNS-rebinding requests, content types, long paths, large bodies, costly replays,
//! slow and idle sockets, a low open-file limit, and where the token comes from.
//! Every socket goes to 127.0.0.1; every wait is bounded.

mod common;

use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use common::{request, serve_command, temp_dir, Server};
use serde_json::json;

fn long_run(seed: u64) -> String {
    json!({"config": {"algo": "td3", "scenario": "b", "episodes": 400, "seed": seed}}).to_string()
}

#[test]
fn cross_site_and_rebinding_requests_change_nothing() {
    let dir = temp_dir("hostile-origin");
    let server = Server::start(&dir.join("runs.db"), &["--max-jobs", "1"]);
    let port = server.port;
    let r = server.post("/api/runs", &long_run(1));
    assert_eq!(r.status, 201, "{}", r.body);
    let id = r.json()["id"].as_i64().unwrap();
    let cancel = format!("/api/runs/{id}/cancel");
    let own = format!("127.0.0.1:{port}");
    let own_origin = format!("http://{own}");
    let evil_host = format!("evil.example:{port}");
    let evil_origin = format!("http://{evil_host}");
    let refused: [(&[(&str, &str)], u16); 6] = [
        // The issue's probe: a cross-site "simple" request.
        (&[("Content-Type", "text/plain"), ("Origin", "http://evil.example")], 403),
        (&[("Content-Type", "text/plain")], 415),
        (&[("Content-Type", "application/jsonx")], 415),
        (&[("Content-Type", "application/json"), ("Origin", "http://evil.example")], 403),
        (&[("Content-Type", "application/json"), ("Origin", "null")], 403),
        // DNS rebinding: the attacker's name resolves to 127.0.0.1, so Origin matches Host.
        (
            &[("Content-Type", "application/json"), ("Host", &evil_host), ("Origin", &evil_origin)],
            421,
        ),
    ];
    for (headers, want) in refused {
        let r = request(port, "POST", &cancel, None, headers);
        assert_eq!(r.status, want, "{headers:?}: {}", r.body);
        assert!(r.json()["error"].is_string(), "{}", r.body);
    }
    assert_ne!(server.json(&format!("/api/runs/{id}"))["status"], "cancelled");
    // Reading through a rebound name is refused too; the server's own names are fine.
    assert_eq!(request(port, "GET", "/api/health", None, &[("Host", &evil_host)]).status, 421);
    for host in [own.as_str(), &format!("localhost:{port}"), &format!("[::1]:{port}"), "localhost"]
    {
        assert_eq!(
            request(port, "GET", "/api/health", None, &[("Host", host)]).status,
            200,
            "{host}"
        );
    }
    // The dashboard's own request: same origin, JSON.
    let r = request(
        port,
        "POST",
        &cancel,
        None,
        &[("Host", &own), ("Origin", &own_origin), ("Content-Type", "application/json")],
    );
    assert_eq!(r.status, 202, "{}", r.body);
    // The media type's case and parameters do not matter; its name does.
    let r = request(
        port,
        "POST",
        "/api/runs",
        Some(&long_run(2)),
        &[("Content-Type", "Application/JSON; charset=utf-8")],
    );
    assert_eq!(r.status, 201, "{}", r.body);
    server.post(&format!("/api/runs/{}/cancel", r.json()["id"]), "");
}

/// The status line's code of one raw request (the helpers add a JSON type to mutating
/// requests; these must go without one).
fn raw_status(port: u16, request: &str) -> u16 {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut head = [0u8; 12];
    s.read_exact(&mut head).unwrap();
    String::from_utf8_lossy(&head[9..12]).parse().unwrap()
}

#[test]
fn a_request_without_a_body_needs_no_type_and_other_methods_get_405() {
    let dir = temp_dir("hostile-methods");
    let server = Server::start(&dir.join("runs.db"), &["--max-jobs", "1"]);
    let port = server.port;
    let r = server.post("/api/runs", &long_run(3));
    assert_eq!(r.status, 201, "{}", r.body);
    let id = r.json()["id"].as_i64().unwrap();
    let head = "HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n";
    // A body without a type, or with another type and no body, is refused...
    let typeless_body = format!("POST /api/runs {head}Content-Length: 2\r\n\r\n{{}}");
    assert_eq!(raw_status(port, &typeless_body), 415);
    let chunked =
        format!("POST /api/runs {head}Transfer-Encoding: chunked\r\n\r\n2\r\n{{}}\r\n0\r\n\r\n");
    assert_eq!(raw_status(port, &chunked), 415);
    let plain = format!("POST /api/runs/{id}/cancel {head}Content-Type: text/plain\r\n\r\n");
    assert_eq!(raw_status(port, &plain), 415);
    // ...but a cross-site one without a body is still refused for its origin.
    let evil = format!("POST /api/runs/{id}/cancel {head}Origin: http://evil.example\r\n\r\n");
    assert_eq!(raw_status(port, &evil), 403);
    assert_ne!(server.json(&format!("/api/runs/{id}"))["status"], "cancelled");
    // Methods the API does not route are 405, not an access error.
    for (method, path) in [
        ("TRACE", format!("/api/runs/{id}")),
        ("PUT", format!("/api/runs/{id}")),
        ("PATCH", format!("/api/runs/{id}/cancel")),
    ] {
        assert_eq!(raw_status(port, &format!("{method} {path} {head}\r\n")), 405, "{method}");
    }
    // An edit needs its JSON body.
    assert_eq!(raw_status(port, &format!("PATCH /api/runs/{id} {head}\r\n")), 415);
    // A request without a body and without a type, as curl sends it, does its work.
    assert_eq!(raw_status(port, &format!("POST /api/runs/{id}/cancel {head}\r\n")), 202);
    server.wait_for(&format!("/api/runs/{id}"), Duration::from_secs(60), |r| {
        r["status"] == "cancelled"
    });
    assert_eq!(
        raw_status(port, &format!("DELETE /api/runs/{id} {head}Content-Length: 0\r\n\r\n")),
        204
    );
}

#[test]
fn long_paths_big_bodies_and_costly_replays_get_a_4xx_at_once() {
    let dir = temp_dir("hostile-limits");
    let server = Server::start(&dir.join("runs.db"), &[]);
    let long = "a".repeat(256);
    for path in [format!("/{long}"), format!("/api/runs/{long}"), format!("/replay/{long}")] {
        let r = server.get(&path);
        assert_eq!(r.status, 404, "{path}: {}", r.body);
        assert!(r.json()["error"].is_string());
    }
    let r = server.get(&"/a".repeat(1500));
    assert_eq!(r.status, 414, "{}", r.body);
    let big = format!(r#"{{"kind": "live", "seed": 1, "x": "{}"}}"#, "x".repeat(2 << 20));
    assert_eq!(server.post("/api/recordings", &big).status, 413);
    // 3,600 actions at 5000 physics steps each: refused before any simulation.
    let costly = json!({
        "kind": "live",
        "config": {"physics_hz": 5000.0, "control_hz": 1.0, "time_limit_s": 3600.0},
        "seed": 1,
        "actions": vec![[0.0f32; 3]; 3600],
        "final_state_hash": "0123456789abcdef",
    });
    let started = Instant::now();
    let r = server.post("/api/recordings", &costly.to_string());
    assert_eq!(r.status, 422, "{}", r.body);
    assert_eq!(r.json()["field"], "actions");
    assert!(started.elapsed() < Duration::from_secs(5), "took {:?}", started.elapsed());
    assert_eq!(server.get("/api/health").status, 200);
}

#[test]
fn the_token_comes_from_a_file_or_the_environment_not_the_command_line() {
    let dir = temp_dir("hostile-token");
    let token = "file-token-0123456789";
    let file = dir.join("token");
    std::fs::write(&file, format!("{token}\n")).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    let file_arg = file.to_str().unwrap();
    let server = Server::start(&dir.join("runs.db"), &["--token-file", file_arg]);
    let cmdline = std::fs::read(format!("/proc/{}/cmdline", server.child.id())).unwrap_or_default();
    assert!(!String::from_utf8_lossy(&cmdline).contains(token), "the token is not in `ps`");
    assert_eq!(server.json("/api/health")["auth_required"], true);
    assert_eq!(server.post("/api/runs", &long_run(1)).status, 401);
    let bearer = format!("Bearer {token}");
    // With the token, a request needs no same-origin Origin, but it still says JSON.
    let r = request(
        server.port,
        "POST",
        "/api/runs",
        Some(&long_run(1)),
        &[("Authorization", &bearer), ("Content-Type", "text/plain")],
    );
    assert_eq!(r.status, 415);
    let r = request(
        server.port,
        "POST",
        "/api/runs",
        Some(&long_run(1)),
        &[("Authorization", &bearer), ("Origin", "http://tool.example")],
    );
    assert_eq!(r.status, 201, "{}", r.body);
    let id = r.json()["id"].as_i64().unwrap();
    let r = request(
        server.port,
        "POST",
        &format!("/api/runs/{id}/cancel"),
        None,
        &[("Authorization", &bearer)],
    );
    assert_eq!(r.status, 202, "{}", r.body);
    let doc = server.json("/api/openapi.json");
    assert_eq!(doc["components"]["securitySchemes"]["bearer"]["scheme"], "bearer");
    let security = &doc["paths"]["/api/runs"]["post"]["security"];
    assert_eq!(security, &json!([{}, {"bearer": []}]), "the token is optional per server");
    drop(server);

    let mut cmd = serve_command(&dir.join("runs.db"), &[]);
    cmd.env("LANDING_LAB_TOKEN", "env-token-0123456789");
    let server = Server::spawn(cmd);
    assert_eq!(server.post("/api/runs", &long_run(1)).status, 401);
    drop(server);

    let both =
        serve_command(&dir.join("runs.db"), &["--token", "x-0123456789", "--token-file", file_arg])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .unwrap();
    assert!(!both.success(), "--token and --token-file together are refused");
}

/// Reads until the server closes the connection (or `limit` passes); how long it took.
fn time_to_close(
    s: &mut TcpStream,
    limit: Duration,
    mut between: impl FnMut(&mut TcpStream),
) -> Option<Duration> {
    let start = Instant::now();
    s.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let mut buf = [0u8; 4096];
    while start.elapsed() < limit {
        match s.read(&mut buf) {
            Ok(0) => return Some(start.elapsed()),
            Ok(_) => {}
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => between(s),
            Err(_) => return Some(start.elapsed()), // reset
        }
    }
    None
}

fn health_answers_within(port: u16, limit: Duration) {
    let start = Instant::now();
    let r = request(port, "GET", "/api/health", None, &[]);
    assert_eq!(r.status, 200, "{}", r.body);
    assert!(start.elapsed() < limit, "health took {:?}", start.elapsed());
}

#[test]
fn slow_and_idle_clients_are_cut_off_and_do_not_starve_health() {
    let dir = temp_dir("hostile-slow");
    let server = Server::start(
        &dir.join("runs.db"),
        &["--max-connections", "8", "--header-timeout-s", "1", "--max-jobs", "1"],
    );
    let port = server.port;

    // A head sent a line at a time, never finished: closed after the header timeout.
    let mut slow = TcpStream::connect(("127.0.0.1", port)).unwrap();
    slow.write_all(b"GET /api/health HTTP/1.1\r\nHost: localhost\r\n").unwrap();
    let closed = time_to_close(&mut slow, Duration::from_secs(10), |s| {
        let _ = s.write_all(b"X-Slow: 1\r\n");
    });
    assert!(
        closed.is_some_and(|t| t < Duration::from_secs(4)),
        "slow head closed after {closed:?}"
    );

    // A keep-alive connection that asks nothing more: closed after the same timeout.
    let mut idle = TcpStream::connect(("127.0.0.1", port)).unwrap();
    idle.write_all(b"GET /api/health HTTP/1.1\r\nHost: localhost\r\n\r\n").unwrap();
    let mut first = [0u8; 12];
    idle.read_exact(&mut first).unwrap();
    assert_eq!(&first, b"HTTP/1.1 200");
    let closed = time_to_close(&mut idle, Duration::from_secs(10), |_| {});
    assert!(closed.is_some_and(|t| t < Duration::from_secs(4)), "idle closed after {closed:?}");

    // Five times the connection limit in silent and half-sent sockets: health still answers.
    let mut held = Vec::new();
    for i in 0..40 {
        let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
        if i % 2 == 1 {
            s.write_all(b"GET /api/runs HTTP/1.1\r\nHost: loc").unwrap();
        }
        held.push(s);
    }
    for _ in 0..3 {
        health_answers_within(port, Duration::from_secs(3));
    }

    // A live stream is a request in progress: neither timeout nor the limit cuts it. It is
    // the stream of a run that waits in the queue (one job slot), since a final run's ends.
    let running = server.post("/api/runs", &long_run(3)).json()["id"].as_i64().unwrap();
    let id = server.post("/api/runs", &long_run(4)).json()["id"].as_i64().unwrap();
    let mut sse = TcpStream::connect(("127.0.0.1", port)).unwrap();
    write!(sse, "GET /api/runs/{id}/events HTTP/1.1\r\nHost: localhost\r\n\r\n").unwrap();
    let mut head = [0u8; 12];
    sse.read_exact(&mut head).unwrap();
    assert_eq!(&head, b"HTTP/1.1 200");
    for _ in 0..20 {
        held.push(TcpStream::connect(("127.0.0.1", port)).unwrap());
    }
    health_answers_within(port, Duration::from_secs(3));
    let closed = time_to_close(&mut sse, Duration::from_secs(3), |_| {});
    assert_eq!(closed, None, "the live stream stayed open past the header timeout");
    drop(held);
    for run in [id, running] {
        server.post(&format!("/api/runs/{run}/cancel"), "");
    }
}

#[test]
fn a_low_open_file_limit_lowers_the_connection_limit_and_health_still_answers() {
    let dir = temp_dir("hostile-nofile");
    let db = dir.join("runs.db");
    let serve = serve_command(&db, &["--header-timeout-s", "30"]);
    // The same command under `ulimit -n 96`: 32 connections (64 descriptors are kept free).
    let mut cmd = std::process::Command::new("sh");
    cmd.arg("-c").arg(r#"ulimit -n 96 && exec "$0" "$@""#).arg(serve.get_program());
    cmd.args(serve.get_args());
    cmd.env_remove("LANDING_LAB_TOKEN");
    let server = Server::spawn(cmd);
    let mut held = Vec::new();
    for _ in 0..100 {
        held.push(TcpStream::connect(("127.0.0.1", server.port)).unwrap());
    }
    for _ in 0..3 {
        health_answers_within(server.port, Duration::from_secs(3));
    }
    drop(held);
}
