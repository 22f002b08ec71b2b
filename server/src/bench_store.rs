//! `landing-lab bench store`: what the run store costs per training episode, on each store
//! given, alternated in one run (this machine's speed drifts: compare side by side).

use std::time::Instant;

use anyhow::Context;
use landing_db::{DatabaseUrl, Db, NewRecording, NewRun, RecordingId, RecordingKind};

/// Steps of each stored recording: about a scenario-B episode's length at 20 Hz.
const RECORDING_STEPS: usize = 400;

pub fn run(databases: Vec<DatabaseUrl>, episodes: u32, rounds: u32) -> anyhow::Result<()> {
    let scratch =
        std::env::temp_dir().join(format!("landing-lab-bench-store-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    let stores = if databases.is_empty() {
        vec![DatabaseUrl::Sqlite(scratch.join("bench.db"))]
    } else {
        databases
    };
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let result = rt.block_on(async {
        let mut dbs = Vec::new();
        for url in &stores {
            let db = Db::connect(url).await.with_context(|| format!("cannot open {url}"))?;
            dbs.push((url.to_string(), db));
        }
        println!(
            "landing-lab bench store: {episodes} training episodes per round, each with a \
             {RECORDING_STEPS}-step recording, one transaction each (as training stores them), \
             {rounds} rounds alternating {} store(s)",
            dbs.len()
        );
        let mut figures: Vec<Vec<(f64, f64)>> = vec![Vec::new(); dbs.len()];
        for round in 0..rounds {
            for (i, (_, db)) in dbs.iter().enumerate() {
                figures[i].push(time_round(db, episodes, round).await?);
            }
        }
        for ((name, db), rounds) in dbs.iter().zip(&figures) {
            let median = |pick: fn(&(f64, f64)) -> f64| {
                let mut v: Vec<f64> = rounds.iter().map(pick).collect();
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            println!(
                "{name}: store {:.2} ms/episode (median of {} rounds; {}), read back {:.2} ms per 100 episodes",
                median(|r| r.0),
                rounds.len(),
                rounds.iter().map(|r| format!("{:.2}", r.0)).collect::<Vec<_>>().join(" / "),
                median(|r| r.1),
            );
            db.close().await;
        }
        anyhow::Ok(())
    });
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

/// One round on one store: (ms to store an episode, ms to read 100 back). The run it
/// writes is deleted after.
async fn time_round(db: &Db, episodes: u32, round: u32) -> anyhow::Result<(f64, f64)> {
    let run = db
        .insert_run(&NewRun {
            name: format!("bench store round {round}"),
            algo: "lcs".into(),
            scenario: "b".into(),
            seed: round as u64,
            config_json: "{}".into(),
            episodes_total: episodes,
            accepts_web_advice: false,
            tags: vec!["bench".into()],
        })
        .await?;
    let actions_json = serde_json::to_string(
        &(0..RECORDING_STEPS)
            .map(|i| [0.001 * i as f32, -0.25, 0.125 + 1e-4 * i as f32])
            .collect::<Vec<_>>(),
    )?;
    let metrics_json = serde_json::json!({
        "episode": 0, "return": -12.5, "success": true, "steps": RECORDING_STEPS,
        "landing_distance_m": 0.031, "advised_steps": 0, "actor_loss": 0.5, "critic_loss": 0.25,
        "q_mean": 3.5, "td_error": 0.125, "updates": 12_000, "wall_s": 1.5,
    })
    .to_string();
    let start = Instant::now();
    for idx in 0..episodes {
        let mut bits = [0u8; 12];
        bits[..8].copy_from_slice(&(run.id as u64).to_le_bytes());
        bits[8..].copy_from_slice(&idx.to_le_bytes());
        let recording = NewRecording {
            id: RecordingId::from_bits(bits),
            run_id: Some(run.id),
            kind: RecordingKind::Training,
            seed: idx as u64,
            sim_config_json: "{}".into(),
            policy_checkpoint_id: None,
            actions_json: actions_json.clone(),
            final_state_hash: "0".repeat(16),
            outcome: Some("landed".into()),
            episode_idx: Some(idx),
            evaluation_id: None,
        };
        db.insert_episode(run.id, idx, -12.5, true, &metrics_json, Some(&recording)).await?;
    }
    let store_ms = 1e3 * start.elapsed().as_secs_f64() / episodes as f64;
    let start = Instant::now();
    let read = db.list_episodes(run.id, 0, 100).await?;
    let read_ms = 1e3 * start.elapsed().as_secs_f64() * 100.0 / read.len().max(1) as f64;
    db.delete_run(run.id).await?;
    Ok((store_ms, read_ms))
}
