//! Storage faults: the database lives on a small tmpfs that fills up during training.
//! The run fails for a storage fault (`error_kind` `storage`), reads keep working,
//! and once space returns the run resumes from its last trainer state: first through
//! `POST /api/runs/{id}/resume`, then, after a second fault and a kill, by itself at
//! start-up. Its episodes then equal an uninterrupted CLI run's, and the file is sound.
//! Needs root to mount the tmpfs; says so and passes without it.

mod common;

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{assert_db_sound, assert_same_as_cli_run, bin, temp_dir, Server};
use serde_json::json;

const EPISODES: u64 = 9;
const LONG: Duration = Duration::from_secs(120);
/// Space left free after a fill: room for episode rows and status changes, not for a
/// trainer state (over a megabyte after three episodes).
const HEADROOM_BYTES: usize = 256 << 10;

/// A tmpfs mounted for this test, unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(at: &Path, size: &str) -> Option<Tmpfs> {
        std::fs::create_dir_all(at).ok()?;
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(at)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        ok.then(|| Tmpfs(at.to_path_buf()))
    }

    /// Fills the file system but for `HEADROOM_BYTES`; returns the filler's path.
    fn fill(&self) -> PathBuf {
        let reserve = self.0.join("reserve");
        std::fs::write(&reserve, vec![1u8; HEADROOM_BYTES]).unwrap();
        let filler = self.0.join("filler");
        let mut f = File::create(&filler).unwrap();
        for chunk in [1 << 20, 4 << 10, 512] {
            let block = vec![1u8; chunk];
            while f.write_all(&block).is_ok() {}
        }
        let _ = f.sync_all();
        std::fs::remove_file(&reserve).unwrap();
        filler
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

/// Waits until `n` episodes are stored (so the trainer state checkpointed before the
/// last of them is too), then fills the disk.
fn fill_after_episodes(s: &Server, disk: &Tmpfs, id: i64, n: u64) -> PathBuf {
    s.wait_for(&format!("/api/runs/{id}"), LONG, |r| {
        r["episodes_done"].as_u64().unwrap() >= n
            || !matches!(r["status"].as_str(), Some("running" | "queued"))
    });
    disk.fill()
}

fn wait_for_storage_failure(s: &Server, id: i64) -> serde_json::Value {
    let run = s.wait_for(&format!("/api/runs/{id}"), LONG, |r| {
        !matches!(r["status"].as_str(), Some("running" | "queued"))
    });
    assert_eq!(run["status"], "failed", "{run}");
    assert_eq!(run["error_kind"], "storage", "{run}");
    assert!(run["error"].as_str().unwrap().contains("full"), "{run}");
    eprintln!("failed after {} episodes: {}", run["episodes_done"], run["error"]);
    run
}

#[test]
fn a_run_failed_for_a_full_disk_resumes_and_loses_nothing() {
    let dir = temp_dir("storage");
    let Some(disk) = Tmpfs::mount(&dir.join("disk"), "32m") else {
        eprintln!("skipped: cannot mount a tmpfs here (needs root and mount permission)");
        return;
    };
    let config = json!({"algo": "td3", "scenario": "b", "episodes": EPISODES, "seed": 5,
        "validation": {"every_episodes": 0}});
    // The uninterrupted run to compare with, alongside.
    let cfg_path = dir.join("config.json");
    std::fs::write(&cfg_path, config.to_string()).unwrap();
    let cli_out = dir.join("cli-run");
    let mut cli = bin()
        .args(["train", "--quiet", "--config"])
        .arg(&cfg_path)
        .arg("--out")
        .arg(&cli_out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();

    let db = disk.0.join("runs.db");
    let args = ["--checkpoint-every", "3", "--max-jobs", "1"];
    let s = Server::start(&db, &args);
    let r = s.post("/api/runs", &json!({"config": config}).to_string());
    assert_eq!(r.status, 201, "{}", r.body);
    let id = r.json()["id"].as_i64().unwrap();

    // First fault: the disk fills after the first trainer state (3 episodes); the next
    // one (6) does not fit.
    let filler = fill_after_episodes(&s, &disk, id, 4);
    wait_for_storage_failure(&s, id);
    let before = s.episodes(id);
    assert!(!before.is_empty());
    assert_eq!(s.post(&format!("/api/runs/{id}/cancel"), "").status, 409);
    std::fs::remove_file(&filler).unwrap();
    let r = s.post(&format!("/api/runs/{id}/resume"), "");
    assert_eq!(r.status, 202, "{}", r.body);
    assert_eq!(r.json()["error_kind"], serde_json::Value::Null);
    assert_eq!(s.post(&format!("/api/runs/{id}/resume"), "").status, 409, "resumed once");

    // Second fault (the last trainer state, 9, does not fit), then a kill: the restarted
    // server resumes the run by itself.
    let filler = fill_after_episodes(&s, &disk, id, 7);
    wait_for_storage_failure(&s, id);
    let before_kill = s.episodes(id);
    s.kill9();
    std::fs::remove_file(&filler).unwrap();
    let s = Server::start(&db, &args);
    let run = s.wait_for(&format!("/api/runs/{id}"), LONG, |r| {
        !matches!(r["status"].as_str(), Some("running" | "queued"))
    });
    assert_eq!(run["status"], "completed", "{run}");
    assert_eq!(run["episodes_done"], EPISODES);
    let stored = s.episodes(id);
    assert_eq!(stored.len() as u64, EPISODES);
    for (idx, m) in before.iter().chain(&before_kill) {
        assert_eq!(stored.get(idx), Some(m), "episode {idx} stored before a fault changed");
    }
    drop(s);

    assert_db_sound(&db);

    assert!(cli.wait().unwrap().success());
    assert_same_as_cli_run(&stored, &cli_out);
}
