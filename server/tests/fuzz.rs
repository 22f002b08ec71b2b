//! Generated bad input against the real server: random JSON bodies built from
//! the API's own field names, random query strings and path segments. Nothing
//! may answer 5xx, and the server must stay up. The generator is seeded (the
//! seed is printed) so a failure can be replayed.

mod common;

use common::{temp_dir, Server};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde_json::{json, Map, Value};

const KEYS: &[&str] = &[
    "name",
    "tags",
    "accepts_web_advice",
    "config",
    "algo",
    "scenario",
    "episodes",
    "seed",
    "observation",
    "sim",
    "td3",
    "mctd3",
    "acoach",
    "tau",
    "gamma",
    "batch_size",
    "physics_hz",
    "control_hz",
    "wind",
    "max_speed_mps",
    "trajectory",
    "kind",
    "speed_mps",
    "speeds_mps",
    "trials",
    "checkpoint_id",
    "reward",
    "d_in_m",
    "bogus",
    "",
];

fn value(rng: &mut StdRng, depth: u32) -> Value {
    match rng.random_range(0..10) {
        0 => Value::Null,
        1 => json!(rng.random_bool(0.5)),
        2 => json!(rng.random_range(-1_000_000i64..1_000_000)),
        3 => json!([1e308, -1e308, 0.0, -0.0, 1e-320, 3.5][rng.random_range(0..6)]),
        4 => json!(
            [
                "td3",
                "lcs",
                "mctd3",
                "td3-acoach",
                "b",
                "a",
                "",
                "\u{0}",
                "🚁",
                "x".repeat(300).as_str()
            ][rng.random_range(0..10)]
        ),
        5 => json!(u64::MAX),
        6 | 7 if depth < 4 => {
            let mut m = Map::new();
            for _ in 0..rng.random_range(0..5) {
                m.insert(KEYS[rng.random_range(0..KEYS.len())].to_string(), value(rng, depth + 1));
            }
            Value::Object(m)
        }
        8 if depth < 4 => {
            Value::Array((0..rng.random_range(0..4)).map(|_| value(rng, depth + 1)).collect())
        }
        _ => json!(rng.random_range(0u32..500)),
    }
}

fn body(rng: &mut StdRng) -> String {
    let v = value(rng, 0);
    let text = v.to_string();
    match rng.random_range(0..6) {
        0 => {
            // truncated JSON, cut on a character boundary
            let mut cut = text.len() / 2;
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            text[..cut].to_string()
        }
        1 => format!("{{\"config\": {text}}}"),
        _ => text,
    }
}

const QUERY_WORDS: &[&str] =
    &["status", "algo", "scenario", "tag", "limit", "offset", "groups", "x"];
const QUERY_VALUES: &[&str] = &[
    "-1",
    "0",
    "1",
    "99999999999999999999",
    "running",
    "1,2;3",
    ";;",
    "%00",
    "%ZZ",
    "a b",
    "",
    "1e9",
];

fn query(rng: &mut StdRng) -> String {
    let n = rng.random_range(0..4);
    let parts: Vec<String> = (0..n)
        .map(|_| {
            format!(
                "{}={}",
                QUERY_WORDS[rng.random_range(0..QUERY_WORDS.len())],
                QUERY_VALUES[rng.random_range(0..QUERY_VALUES.len())]
            )
        })
        .collect();
    parts.join("&").replace(' ', "%20")
}

#[test]
fn random_input_never_gets_a_5xx() {
    if common::skip_slow("random_input_never_gets_a_5xx") {
        return;
    }
    let seed: u64 =
        std::env::var("FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos()
                as u64
        });
    eprintln!("fuzz seed {seed} (set FUZZ_SEED to replay)");
    let mut rng = StdRng::seed_from_u64(seed);
    let dir = temp_dir("fuzz");
    let server = Server::start(&dir.join("runs.db"), &["--max-jobs", "1"]);
    let ids = ["1", "0", "-1", "abc", "99999999999999999999", "1.5", "%20"];
    for i in 0..400 {
        let id = ids[rng.random_range(0..ids.len())];
        let (method, path, b) = match rng.random_range(0..8) {
            0..=2 => ("POST", "/api/runs".to_string(), Some(body(&mut rng))),
            3 => ("POST", format!("/api/runs/{id}/evaluations"), Some(body(&mut rng))),
            4 => ("GET", format!("/api/runs?{}", query(&mut rng)), None),
            5 => ("GET", format!("/api/compare?{}", query(&mut rng)), None),
            6 => ("GET", format!("/api/runs/{id}/episodes?{}", query(&mut rng)), None),
            _ => (
                ["POST", "DELETE", "GET"][rng.random_range(0..3)],
                format!(
                    "/api/runs/{id}{}",
                    ["", "/cancel", "/checkpoints"][rng.random_range(0..3)]
                ),
                None,
            ),
        };
        let r = server.request(method, &path, b.as_deref());
        assert!(
            r.status >= 200 && r.status < 500,
            "request {i}: {method} {path} {b:?} -> {} {}",
            r.status,
            r.body
        );
        if r.status >= 400 && !r.body.is_empty() {
            assert!(r.body.starts_with('{'), "{method} {path}: error bodies are JSON: {}", r.body);
        }
    }
    assert_eq!(server.get("/api/health").status, 200, "server survived");
    // Cancel whatever valid runs the generator created, so the process ends quickly.
    for run in server.json("/api/runs?limit=500")["runs"].as_array().unwrap() {
        server.post(&format!("/api/runs/{}/cancel", run["id"]), "");
    }
}
