//! Helpers shared by the end-to-end tests: a real `landing-lab serve` process
//! on a loopback port with a fresh database, and a minimal HTTP/1.1 client.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// True when slow tests are to be skipped (`bash scripts/test.sh --quick` sets
/// `LANDING_LAB_QUICK`); the test then says so on stderr and returns.
pub fn skip_slow(test: &str) -> bool {
    let skip = std::env::var_os("LANDING_LAB_QUICK").is_some_and(|v| !v.is_empty() && v != "0");
    if skip {
        eprintln!("skipping the slow test {test}: LANDING_LAB_QUICK is set");
    }
    skip
}

pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_landing-lab"))
}

pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A fresh directory for one test, removed when the test passes and kept (for a look)
/// when it fails.
pub fn temp_dir(name: &str) -> TestDir {
    let dir = std::env::temp_dir().join(format!("landing-lab-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    TestDir(dir)
}

/// See [`temp_dir`]. Declared before the servers that write into it, it outlives them.
pub struct TestDir(PathBuf);

impl std::ops::Deref for TestDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TestDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TestDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("kept the failed test's directory {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// The variable choosing the engine of the servers these tests start: unset or `sqlite`,
/// a SQLite file at each database path a test names; `postgres`, a fresh database on the
/// server that `LANDING_LAB_TEST_POSTGRES` names, one per such path (`scripts/test.sh` runs
/// the storage-touching server tests once per engine).
pub const TEST_ENGINE_ENV: &str = "LANDING_LAB_TEST_ENGINE";

fn on_postgres() -> bool {
    match std::env::var(TEST_ENGINE_ENV).as_deref() {
        Err(_) | Ok("") | Ok("sqlite") => false,
        Ok("postgres") => true,
        Ok(other) => panic!("{TEST_ENGINE_ENV}={other}: give sqlite or postgres"),
    }
}

/// The store behind a test's database path: the SQLite file itself, or (on PostgreSQL) the
/// database made for that path the first time it was named, so that a test restarting its
/// server on the same path finds its runs again.
pub fn store_for(db: &Path) -> landing_db::DatabaseUrl {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    static STORES: Mutex<BTreeMap<PathBuf, landing_db::DatabaseUrl>> = Mutex::new(BTreeMap::new());
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    if !on_postgres() {
        return landing_db::DatabaseUrl::Sqlite(db.to_path_buf());
    }
    let mut stores = STORES.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(url) = stores.get(db) {
        return url.clone();
    }
    let name = format!("srv{}", NEXT.fetch_add(1, Ordering::SeqCst));
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let url = rt.block_on(landing_db::scratch::postgres(&name)).unwrap().unwrap_or_else(|| {
        panic!("{TEST_ENGINE_ENV}=postgres needs {}", landing_db::scratch::TEST_POSTGRES_ENV)
    });
    stores.insert(db.to_path_buf(), url.clone());
    url
}

/// Asserts that the store a test's server wrote is sound, with that server stopped: on
/// SQLite the file's integrity check; on PostgreSQL that it opens at the current migration
/// (the server keeps its own consistency).
pub fn assert_db_sound(path: &Path) {
    let store = store_for(path);
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let check = rt.block_on(async {
        let db = landing_db::Db::connect(&store).await.unwrap();
        match db.engine() {
            landing_db::Engine::Sqlite => db.integrity_check().await.unwrap(),
            landing_db::Engine::Postgres => "ok".to_string(),
        }
    });
    assert_eq!(check, "ok", "the integrity check of {store}");
}

/// Asserts that a run's stored episodes (index -> metrics, [`Server::episodes`]) are those of
/// the CLI run that wrote `cli_out` (its `metrics.jsonl`), episode by episode.
pub fn assert_same_as_cli_run(stored: &BTreeMap<u64, serde_json::Value>, cli_out: &Path) {
    let lines = std::fs::read_to_string(cli_out.join("metrics.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), stored.len(), "episodes of the CLI run");
    for (i, line) in lines.lines().enumerate() {
        let cli: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(stored.get(&(i as u64)), Some(&cli), "episode {i}: stored and CLI run differ");
    }
}

pub struct Server {
    pub child: Child,
    pub port: u16,
}

/// `landing-lab serve` on a free loopback port with a database (see [`store_for`]) and
/// extra arguments.
pub fn serve_command(db: &Path, extra: &[&str]) -> Command {
    let mut cmd = bin();
    cmd.args(["serve", "--port", "0", "--web-dir"]).arg(repo_root().join("web"));
    match store_for(db) {
        landing_db::DatabaseUrl::Sqlite(path) => {
            cmd.arg("--db").arg(path).env_remove("LANDING_LAB_DATABASE")
        }
        url @ landing_db::DatabaseUrl::Postgres(_) => {
            cmd.env("LANDING_LAB_DATABASE", url.connect_url())
        }
    };
    cmd.args(extra).env_remove("LANDING_LAB_TOKEN");
    cmd
}

impl Server {
    pub fn start(db: &Path, extra: &[&str]) -> Server {
        Server::spawn(serve_command(db, extra))
    }

    /// Starts a server from a command that prints the listening line, as `serve` does.
    pub fn spawn(mut cmd: Command) -> Server {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn landing-lab serve");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let port = line
            .trim()
            .rsplit(':')
            .next()
            .and_then(|p| p.parse().ok())
            .unwrap_or_else(|| panic!("no port in {line:?}"));
        Server { child, port }
    }

    pub fn request(&self, method: &str, path: &str, body: Option<&str>) -> Response {
        request(self.port, method, path, body, &[])
    }
    pub fn get(&self, path: &str) -> Response {
        self.request("GET", path, None)
    }
    pub fn post(&self, path: &str, body: &str) -> Response {
        self.request("POST", path, Some(body))
    }
    /// A binary body (a checkpoint); panics unless the status is 200.
    pub fn get_bytes(&self, path: &str) -> Vec<u8> {
        let (status, _, body) = request_bytes(self.port, "GET", path, None, &[]);
        assert_eq!(status, 200, "GET {path}: {}", String::from_utf8_lossy(&body));
        body
    }
    pub fn json(&self, path: &str) -> serde_json::Value {
        let r = self.get(path);
        assert_eq!(r.status, 200, "GET {path}: {}", r.body);
        r.json()
    }

    /// Polls `path` until `pred` holds (or panics after `timeout`).
    pub fn wait_for(
        &self,
        path: &str,
        timeout: Duration,
        pred: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        let start = Instant::now();
        loop {
            let v = self.json(path);
            if pred(&v) {
                return v;
            }
            assert!(start.elapsed() < timeout, "timed out waiting on {path}: {v}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The run's stored episodes: episode index -> metrics.
    pub fn episodes(&self, run_id: i64) -> BTreeMap<u64, serde_json::Value> {
        self.json(&format!("/api/runs/{run_id}/episodes"))
            .as_array()
            .unwrap()
            .iter()
            .map(|e| (e["episode_idx"].as_u64().unwrap(), e["metrics"].clone()))
            .collect()
    }

    pub fn kill9(mut self) {
        self.child.kill().ok(); // SIGKILL
        self.child.wait().ok();
        std::mem::forget(self);
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.child.kill().ok();
        self.child.wait().ok();
    }
}

#[derive(Debug)]
pub struct Response {
    pub status: u16,
    pub headers: String,
    pub body: String,
}

impl Response {
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.body))
    }
}

pub fn request(
    port: u16,
    method: &str,
    path: &str,
    body: Option<&str>,
    headers: &[(&str, &str)],
) -> Response {
    let (status, head, body) = request_bytes(port, method, path, body, headers);
    Response { status, headers: head, body: String::from_utf8_lossy(&body).to_string() }
}

/// The same, with the body as bytes (a checkpoint): status, head, body.
pub fn request_bytes(
    port: u16,
    method: &str,
    path: &str,
    body: Option<&str>,
    headers: &[(&str, &str)],
) -> (u16, String, Vec<u8>) {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut req = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\n");
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        req.push_str("Host: localhost\r\n");
    }
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    // As the dashboard does: every mutating request says JSON, with a body or without.
    let mutating = !matches!(method, "GET" | "HEAD" | "OPTIONS");
    if (body.is_some() || mutating)
        && !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("content-type"))
    {
        req.push_str("Content-Type: application/json\r\n");
    }
    if let Some(b) = body {
        req.push_str(&format!("Content-Length: {}\r\n\r\n{b}", b.len()));
    } else {
        req.push_str("\r\n");
    }
    s.write_all(req.as_bytes()).unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n");
    let (head, body) = match split {
        Some(i) => (&raw[..i], &raw[i + 4..]),
        None => (&raw[..], &[][..]),
    };
    let head = String::from_utf8_lossy(head).to_string();
    let status = head.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let body = if head.to_ascii_lowercase().contains("transfer-encoding: chunked") {
        dechunk(body)
    } else {
        body.to_vec()
    };
    (status, head, body)
}

fn dechunk(mut s: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(i) = s.windows(2).position(|w| w == b"\r\n") {
        let len = String::from_utf8_lossy(&s[..i]);
        let n = usize::from_str_radix(len.trim(), 16).unwrap_or(0);
        let rest = &s[i + 2..];
        if n == 0 || rest.len() < n {
            break;
        }
        out.extend_from_slice(&rest[..n]);
        s = rest[n..].strip_prefix(b"\r\n").unwrap_or(&rest[n..]);
    }
    out
}

/// Reads server-sent events from `path` until `stop` returns true for an event.
/// Returns the (event, data) pairs seen.
pub fn read_sse(
    port: u16,
    path: &str,
    timeout: Duration,
    stop: impl Fn(&str, &serde_json::Value) -> bool,
) -> Vec<(String, serde_json::Value)> {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(timeout)).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: localhost\r\nAccept: text/event-stream\r\n\r\n")
        .unwrap();
    let reader = BufReader::new(s);
    let start = Instant::now();
    let mut events = Vec::new();
    let mut name = String::new();
    for line in reader.lines() {
        let Ok(line) = line else { break };
        if let Some(n) = line.strip_prefix("event: ") {
            name = n.trim().to_string();
        } else if let Some(d) = line.strip_prefix("data: ") {
            let v: serde_json::Value =
                serde_json::from_str(d.trim()).unwrap_or(serde_json::Value::Null);
            let done = stop(&name, &v);
            events.push((name.clone(), v));
            if done {
                break;
            }
        }
        assert!(start.elapsed() < timeout, "SSE timed out after {} events", events.len());
    }
    events
}
