//! End-to-end tests of the real `landing-lab` binary: evaluate's JSON, bad
//! input, and `serve` on a loopback port.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_landing-lab"))
}

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("landing-lab-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn evaluate_writes_the_report_json() {
    let out = tmp("eval.json");
    let status = bin()
        .args([
            "evaluate",
            "--controller",
            "pd",
            "--speeds",
            "0,0.5,1.0",
            "--trials",
            "6",
            "--seed",
            "11",
            "--json",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let speeds = v["speeds"].as_array().unwrap();
    assert_eq!(speeds.len(), 3);
    for (s, want) in speeds.iter().zip([0.0, 0.5, 1.0]) {
        assert!((s["speed_mps"].as_f64().unwrap() - want).abs() < 1e-6);
        for key in ["success_rate", "mean_time_s", "mean_landing_distance_m", "safe_landings"] {
            assert!(s[key].is_number(), "{key} in {s}");
        }
    }
    assert!(v["mean_success_rate"].as_f64().unwrap() > 0.8);
    // Same seed, same report.
    let out2 = tmp("eval2.json");
    bin()
        .args(["evaluate", "--speeds", "0,0.5,1.0", "--trials", "6", "--seed", "11", "--json"])
        .arg(&out2)
        .status()
        .unwrap();
    assert_eq!(std::fs::read_to_string(&out).unwrap(), std::fs::read_to_string(&out2).unwrap());
}

#[test]
fn evaluate_on_a_trajectory_file() {
    let path = tmp("traj.toml");
    std::fs::write(&path, "[[segments]]\nduration_s = 4\nspeed_mps = 0.3\n\n[[segments]]\nduration_s = 6\naccel_mps2 = 0.1\nyaw_rate_rps = 0.1\n").unwrap();
    let out = tmp("traj.json");
    let status = bin()
        .args(["evaluate", "--trials", "4", "--trajectory"])
        .arg(&path)
        .arg("--json")
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["speeds"].as_array().unwrap().len(), 1);
    assert!(v["speeds"][0]["speed_mps"].is_null());
}

#[test]
fn evaluate_on_a_recorded_csv_log() {
    let dir = tmp("recorded");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("my-ugv.csv");
    // Recorded in a map frame heading north-east at 0.4 m/s, with an extra column.
    let mut csv = String::from("# from the rover\ntime,x,y,yaw,fix\n");
    for i in 0..=30 {
        let d = 0.4 * i as f64 / std::f64::consts::SQRT_2;
        csv.push_str(&format!("{},{},{},0.785398,3\n", 100 + i, 500.0 + d, 20.0 + d));
    }
    std::fs::write(&path, csv).unwrap();
    let out = bin()
        .args(["evaluate", "--controller", "pd", "--trials", "2", "--trajectory"])
        .arg(&path)
        .output()
        .unwrap();
    let (stdout, stderr) =
        (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stderr}");
    assert!(stdout.contains("recorded log my-ugv.csv"), "{stdout}");
    assert!(stdout.contains("mean success rate"), "{stdout}");
    // A bad line is named with its column.
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "t_s,x_m,y_m,yaw_rad\n0,0,0,0\n1,0.5,0,0\n2,1,0,east\n").unwrap();
    let out = bin().args(["evaluate", "--trials", "1", "--trajectory"]).arg(&bad).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("line 4: yaw_rad: not a number"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let bad = tmp("bad.toml");
    std::fs::write(&bad, "[[segments]]\nduration_s = 2\nspeed_mps = 0.3\n\n[[segments]]\nduration_s = 2\nspeed_mps = -7\n").unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["evaluate".into(), "--speeds".into(), "0,fast".into()], "--speeds"),
        (vec!["evaluate".into(), "--speeds".into(), "9".into()], "--speeds"),
        (vec!["evaluate".into(), "--trials".into(), "0".into()], "--trials"),
        (vec!["evaluate".into(), "--trajectory".into(), bad.display().to_string()], "line 5"),
        (
            vec!["evaluate".into(), "--trajectory".into(), "/nonexistent/file.toml".into()],
            "cannot read",
        ),
    ];
    for (args, needle) in cases {
        let out = bin().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        assert!(stderr.contains(needle), "{args:?}: stderr {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    let cfg = tmp("cfg.json");
    std::fs::write(&cfg, r#"{"wind": {"max_speed_mps": -3}}"#).unwrap();
    let out = bin().args(["evaluate", "--trials", "1", "--config"]).arg(&cfg).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("wind.max_speed_mps"));
}

fn http_get(port: u16, path: &str) -> (u16, String) {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n").unwrap();
    let mut buf = String::new();
    s.read_to_string(&mut buf).unwrap();
    let status = buf.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let body = buf.split_once("\r\n\r\n").map(|(_, b)| b.to_string()).unwrap_or_default();
    (status, body)
}

#[test]
fn serve_answers_on_loopback() {
    let mut child = bin()
        .args(["serve", "--port", "0", "--web-dir"])
        .arg(repo_root().join("web"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let port: u16 = line
        .trim()
        .rsplit(':')
        .next()
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("bad line {line:?}"));
    assert!(line.contains("127.0.0.1"), "binds loopback by default: {line}");
    let (status, body) = http_get(port, "/");
    assert_eq!(status, 200);
    assert!(body.contains("Landing Lab"), "the dashboard is served at /");
    let (status, body) = http_get(port, "/live.html");
    assert_eq!(status, 200);
    assert!(body.contains("<canvas"), "the live view is served");
    let (status, body) = http_get(port, "/api/health");
    assert_eq!(status, 200);
    assert!(body.contains("\"ok\""));
    let (status, body) = http_get(port, "/api/sim/default-config");
    assert_eq!(status, 200);
    assert!(body.contains("physics_hz"));
    let (status, body) = http_get(port, "/api/nope");
    assert_eq!(status, 404);
    assert!(body.contains("error"), "JSON error, not HTML: {body}");
    child.kill().ok();
    child.wait().ok();
}

#[test]
fn serve_refuses_a_missing_web_dir() {
    let out = bin().args(["serve", "--port", "0", "--web-dir", "/nonexistent"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("index.html"));
}

#[test]
fn logs_get_plain_lines_and_help_states_the_defaults() {
    // stderr is a pipe here, as in a log: progress as lines, no `\r` frames.
    let out_dir = tmp("train-log");
    let out = bin()
        .args([
            "train",
            "--algo",
            "td3",
            "--scenario",
            "a",
            "--episodes",
            "2",
            "--seed",
            "3",
            "--out",
        ])
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (stdout, stderr) =
        (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(!stderr.contains('\r'), "progress frames in a log: {stderr:?}");
    assert!(stderr.contains("2/2 episodes | success (last 20)"), "{stderr:?}");
    assert!(stdout.contains("80% success over 20 episodes never reached"), "{stdout}");
    // evaluate --policy: the training seed and the evaluation seed, each named once.
    let out = bin()
        .args(["evaluate", "--speeds", "0", "--trials", "1", "--seed", "11", "--policy"])
        .arg(out_dir.join("policy.llp"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("trained with seed 3") && stdout.contains("evaluation seed 11"),
        "{stdout}"
    );
    assert_eq!(stdout.matches("seed").count(), 2, "{stdout}");

    let help = String::from_utf8_lossy(&bin().args(["train", "--help"]).output().unwrap().stdout)
        .to_string();
    for want in ["policy_best.llp", "else previous_action", "else platform"] {
        assert!(help.contains(want), "train --help lacks {want:?}:\n{help}");
    }

    // The server's log, written to a pipe, has no colour codes.
    let mut child = bin()
        .args(["serve", "--port", "0", "--web-dir"])
        .arg(repo_root().join("web"))
        .arg("--db")
        .arg(tmp("log.db"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    // The start-up log lines follow the listening line (after a warning when web/pkg is not
    // built yet, as on a fresh clone): give them a moment before stopping the server.
    std::thread::sleep(std::time::Duration::from_secs(2));
    child.kill().ok();
    let mut log = String::new();
    child.stderr.take().unwrap().read_to_string(&mut log).unwrap();
    child.wait().ok();
    assert!(log.contains("INFO"), "{log:?}");
    assert!(!log.contains('\u{1b}'), "ANSI codes in the log: {log:?}");
}

#[test]
fn vision_trains_a_depth_net_and_refuses_a_damaged_checkpoint_by_name() {
    let net = tmp("depth.bin");
    let status = bin()
        .args(["vision", "train-depth", "--frames", "40", "--steps", "5", "--out"])
        .arg(&net)
        .status()
        .unwrap();
    assert!(status.success());
    let mut bytes = std::fs::read(&net).unwrap();
    assert!(bytes.len() < 1 << 20);
    let n = bytes.len();
    bytes[n / 2] ^= 0x40;
    let damaged = tmp("damaged-depth.bin");
    std::fs::write(&damaged, &bytes).unwrap();
    for (flag, file, what) in
        [("--depth", &damaged, "depth checkpoint"), ("--detector", &net, "detector checkpoint")]
    {
        let out =
            bin().args(["vision", "eval", "--frames", "10", flag]).arg(file).output().unwrap();
        assert!(!out.status.success());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(what), "{stderr}");
    }
}

#[test]
fn vision_render_writes_pngs_and_their_labels() {
    let dir = tmp("frames");
    let _ = std::fs::remove_dir_all(&dir);
    let status = bin()
        .args(["vision", "render", "--seed", "3", "--frames", "3", "--out"])
        .arg(&dir)
        .status()
        .unwrap();
    assert!(status.success());
    let labels: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("labels.json")).unwrap()).unwrap();
    let labels = labels.as_array().unwrap();
    assert_eq!(labels.len(), 3);
    for l in labels {
        let png = std::fs::read(dir.join(l["file"].as_str().unwrap())).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{l}");
        assert!(l["label"]["visibility"].is_string(), "{l}");
    }
    // Spread from the start height down to the end of the descent.
    let first = labels[0]["height_above_lp_m"].as_f64().unwrap();
    let last = labels[2]["height_above_lp_m"].as_f64().unwrap();
    assert!(first > 3.0 && last < 0.5, "{first} .. {last}");

    // A camera that cannot exist is refused, naming the field.
    let cfg = tmp("bad-camera.json");
    std::fs::write(&cfg, r#"{"camera": {"image_width_px": 0}}"#).unwrap();
    let out = bin()
        .args(["vision", "render", "--out"])
        .arg(&dir)
        .arg("--config")
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("camera.image_width_px"), "{stderr}");
}
