//! `landing-lab bench api`: p50/p99 latency and errors of the read endpoints
//! at a fixed request rate while two training jobs run. It starts this same
//! binary as a server on a loopback port with a scratch database, launches two
//! `lcs` runs through the API, and drives an open-loop load: each request is
//! timed from its scheduled send time, so a slow server cannot hide queueing.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context};
use landing_db::DatabaseUrl;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

async fn http(
    port: u16,
    method: &str,
    path: &str,
    body: Option<&str>,
) -> anyhow::Result<(u16, String)> {
    let mut s = tokio::net::TcpStream::connect(("127.0.0.1", port)).await?;
    let req = match body {
        Some(b) => format!(
            "{method} {path} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{b}",
            b.len()
        ),
        None => format!("{method} {path} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n"),
    };
    s.write_all(req.as_bytes()).await?;
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).await?;
    let text = String::from_utf8_lossy(&buf).to_string();
    let status = text.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    Ok((status, text.split_once("\r\n\r\n").map(|(_, b)| b.to_string()).unwrap_or_default()))
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((p / 100.0) * (sorted.len() - 1) as f64).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// `database`: the store the server uses (default a scratch SQLite file); its runs stay.
/// `workers`: the two training jobs run on that many `landing-lab worker` processes (on a
/// PostgreSQL store) instead of in the server.
pub fn run(
    rate: u32,
    seconds: u32,
    web_dir: &Path,
    database: Option<&DatabaseUrl>,
    workers: usize,
) -> anyhow::Result<()> {
    if rate == 0 || rate > 20_000 || seconds == 0 || seconds > 600 {
        bail!("--rate must be within [1, 20000] and --seconds within [1, 600]");
    }
    if workers > 0 && database.is_none_or(|u| u.engine() != landing_db::Engine::Postgres) {
        bail!("--workers needs a PostgreSQL store (--database postgres://...)");
    }
    let dir = std::env::temp_dir().join(format!("landing-lab-bench-api-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let exe = std::env::current_exe()?;
    let mut cmd = Command::new(&exe);
    let server_jobs = if workers > 0 { "0" } else { "2" };
    cmd.args(["serve", "--port", "0", "--max-jobs", server_jobs, "--web-dir"]).arg(web_dir);
    match database {
        Some(url) => cmd.env("LANDING_LAB_DATABASE", url.connect_url()),
        None => cmd.arg("--db").arg(dir.join("bench.db")).env_remove("LANDING_LAB_DATABASE"),
    };
    let store = database.map_or_else(|| "a scratch SQLite file".to_string(), |u| u.to_string());
    println!(
        "landing-lab bench api: the server on {store}, training {}",
        if workers > 0 {
            format!("on {workers} worker process(es)")
        } else {
            "in the server".into()
        }
    );
    let mut worker_procs = Vec::new();
    if let Some(url) = database.filter(|_| workers > 0) {
        for k in 0..workers {
            let w = Command::new(&exe)
                .args(["worker", "--max-jobs", "1", "--poll-s", "0.2", "--name"])
                .arg(format!("bench-api-w{k}"))
                .env("LANDING_LAB_DATABASE", url.connect_url())
                .env("RUST_LOG", "warn")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .context("cannot start a worker")?;
            worker_procs.push(w);
        }
    }
    let mut child = cmd
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .context("cannot start the server")?;
    let mut line = String::new();
    BufReader::new(child.stdout.take().context("no stdout")?).read_line(&mut line)?;
    let port: u16 = line
        .trim()
        .rsplit(':')
        .next()
        .and_then(|p| p.parse().ok())
        .with_context(|| format!("unexpected server line {line:?}"))?;
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()?;
    let result = rt.block_on(load(port, rate, seconds));
    child.kill().ok();
    child.wait().ok();
    for mut w in worker_procs {
        w.kill().ok();
        w.wait().ok();
    }
    let _ = std::fs::remove_dir_all(&dir);
    result
}

async fn load(port: u16, rate: u32, seconds: u32) -> anyhow::Result<()> {
    let mut ids = Vec::new();
    for seed in [1, 2] {
        let body = format!(
            r#"{{"name": "bench {seed}", "config": {{"algo": "lcs", "scenario": "b", "episodes": 400, "seed": {seed}}}}}"#
        );
        let (status, text) = http(port, "POST", "/api/runs", Some(&body)).await?;
        if status != 201 {
            bail!("cannot create a training run: {status} {text}");
        }
        let v: serde_json::Value = serde_json::from_str(&text)?;
        ids.push(v["id"].as_i64().context("run id")?);
    }
    tokio::time::sleep(Duration::from_secs(2)).await; // let both jobs get going
    let paths = [
        "/api/runs".to_string(),
        format!("/api/runs/{}", ids[0]),
        format!("/api/runs/{}/episodes?limit=100", ids[1]),
        "/api/health".to_string(),
    ];
    let total = rate as usize * seconds as usize;
    let period = Duration::from_secs_f64(1.0 / rate as f64);
    let start = tokio::time::Instant::now();
    let mut handles = Vec::with_capacity(total);
    for k in 0..total {
        let scheduled = start + period * k as u32;
        tokio::time::sleep_until(scheduled).await;
        let path = paths[k % paths.len()].clone();
        handles.push(tokio::spawn(async move {
            let r =
                tokio::time::timeout(Duration::from_secs(10), http(port, "GET", &path, None)).await;
            let ok = matches!(r, Ok(Ok((200, _))));
            (scheduled.elapsed().as_secs_f64() * 1e3, ok)
        }));
    }
    let mut latencies = Vec::with_capacity(total);
    let mut errors = 0;
    for h in handles {
        let (ms, ok) = h.await?;
        if ok {
            latencies.push(ms);
        } else {
            errors += 1;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    latencies.sort_by(|a, b| a.total_cmp(b));
    let (_, runs) = http(port, "GET", "/api/runs", None).await?;
    let runs: serde_json::Value = serde_json::from_str(&runs)?;
    let progress: Vec<String> = runs["runs"]
        .as_array()
        .map(|rs| {
            rs.iter()
                .map(|r| {
                    format!(
                        "run {} {} {}/{}",
                        r["id"], r["status"], r["episodes_done"], r["episodes_total"]
                    )
                })
                .collect()
        })
        .unwrap_or_default();
    println!("landing-lab bench api: {total} GETs at {rate}/s over {seconds} s (open loop), endpoints {}", paths.join(", "));
    println!("  while training: {}", progress.join("; "));
    println!(
        "  latency ms: p50 {:.2}  p90 {:.2}  p99 {:.2}  max {:.2} | errors {errors} | wall {wall:.1} s",
        percentile(&latencies, 50.0),
        percentile(&latencies, 90.0),
        percentile(&latencies, 99.0),
        latencies.last().copied().unwrap_or(f64::NAN)
    );
    Ok(())
}
