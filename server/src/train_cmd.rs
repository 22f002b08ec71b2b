//! `landing-lab train`: one training run on the simulator, written to a directory
//! (config.json, metrics.jsonl, policy.llp, policy_best.llp; state.bin on request).

use std::io::Write;
use std::time::Instant;

use anyhow::{bail, Context};
use landing_learn::{default_advisor, Scenario, TrainConfig, Trainer};

use crate::cli::TrainArgs;

/// File names inside `--out`.
pub const CONFIG_FILE: &str = "config.json";
pub const METRICS_FILE: &str = "metrics.jsonl";
pub const POLICY_FILE: &str = "policy.llp";
/// The best policy by validation (`validation` in the config), when validation ran.
pub const BEST_POLICY_FILE: &str = "policy_best.llp";
pub const STATE_FILE: &str = "state.bin";

/// Turns the parsed arguments into a validated config (parsing never trains).
pub fn build_config(args: &TrainArgs) -> anyhow::Result<TrainConfig> {
    let scenario = args.scenario.map(Scenario::from);
    let mut cfg = match &args.config {
        None => TrainConfig::default(),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read {}", p.display()))?;
            let what = || format!("training config {}", p.display());
            let mut value: serde_json::Value = serde_json::from_str(&text).with_context(what)?;
            TrainConfig::resolve_user_json(&mut value, scenario).with_context(what)?;
            serde_json::from_value(value).with_context(what)?
        }
    };
    if let Some(algo) = args.algo {
        cfg.algo = algo.into();
    }
    if let Some(scenario) = scenario {
        cfg.scenario = scenario;
    }
    if let Some(episodes) = args.episodes {
        cfg.episodes = episodes;
    }
    if let Some(seed) = args.seed {
        cfg.seed = seed;
    }
    if let Some(o) = args.observation {
        cfg.observation = o.into();
    }
    if let Some(f) = args.action_frame {
        cfg.action_frame = f.into();
    }
    cfg.validate()?;
    Ok(cfg.with_resolved_sim())
}

fn progress(done: usize, total: usize, success_window: f64, started: &Instant) {
    let width = 30;
    let filled = done * width / total.max(1);
    let bar: String = "#".repeat(filled) + &"-".repeat(width - filled);
    eprint!(
        "\r[{bar}] {done}/{total} episodes | success (last 20) {:>5.1}% | {:.0} s",
        100.0 * success_window,
        started.elapsed().as_secs_f64()
    );
    let _ = std::io::stderr().flush();
}

pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    let cfg = build_config(&args)?;
    if args.out.exists() && !args.out.is_dir() {
        bail!("--out {} exists and is not a directory", args.out.display());
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    std::fs::write(args.out.join(CONFIG_FILE), serde_json::to_string_pretty(&cfg)?)?;
    let metrics_path = args.out.join(METRICS_FILE);
    let mut metrics = std::io::BufWriter::new(
        std::fs::File::create(&metrics_path)
            .with_context(|| format!("cannot create {}", metrics_path.display()))?,
    );
    let mut trainer = Trainer::new(cfg.clone(), default_advisor(&cfg))?;
    let started = Instant::now();
    let mut recent = std::collections::VecDeque::new();
    let mut first_80: Option<usize> = None;
    while !trainer.is_finished() {
        let m = trainer.run_episode();
        serde_json::to_writer(&mut metrics, &m)?;
        metrics.write_all(b"\n")?;
        recent.push_back(m.success);
        if recent.len() > 20 {
            recent.pop_front();
        }
        let rate = recent.iter().filter(|s| **s).count() as f64 / recent.len() as f64;
        if first_80.is_none() && recent.len() == 20 && rate >= 0.8 {
            first_80 = Some(m.episode_idx + 1);
        }
        if !args.quiet {
            progress(trainer.episodes_done(), cfg.episodes, rate, &started);
        }
    }
    if !args.quiet {
        eprintln!();
    }
    metrics.flush()?;
    std::fs::write(args.out.join(POLICY_FILE), trainer.policy_checkpoint())?;
    if let Some(best) = trainer.best_policy() {
        std::fs::write(args.out.join(BEST_POLICY_FILE), &best.checkpoint)?;
        println!(
            "best policy by validation: after {} episodes, {:.1} % mean validation success{} -> {}",
            best.episodes,
            100.0 * best.mean_success_rate,
            best.mean_landing_distance_m
                .map(|d| format!(", {:.1} cm mean landing distance", 100.0 * d))
                .unwrap_or_default(),
            args.out.join(BEST_POLICY_FILE).display()
        );
    }
    if args.save_state {
        std::fs::write(args.out.join(STATE_FILE), trainer.save_state())?;
    }
    println!(
        "trained {} on scenario {}, seed {}: {} episodes, {} updates in {:.1} s; 80% success over 20 episodes first reached at episode {}",
        cfg.algo.as_str(),
        cfg.scenario.as_str(),
        cfg.seed,
        cfg.episodes,
        trainer.updates_done(),
        started.elapsed().as_secs_f64(),
        first_80.map_or("never".to_string(), |e| e.to_string())
    );
    println!("wrote {}", args.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use crate::cli::{Cli, Command};

    fn parse(args: &[&str]) -> Command {
        Cli::try_parse_from(std::iter::once("landing-lab").chain(args.iter().copied()))
            .expect("valid arguments")
            .command
    }

    #[test]
    fn train_writes_its_files_and_evaluate_loads_the_policy_but_rejects_a_corrupt_one() {
        let dir =
            std::env::temp_dir().join(format!("landing-lab-train-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let cfg = dir.join("tiny.json");
        std::fs::write(
            &cfg,
            r#"{"sim":{"time_limit_s":2.0},"td3":{"actor_hidden":[16,8],"critic_hidden":[16,8],"batch_size":8,"min_buffer":16,"updates_per_episode":4,"updates_per_step":0.0}}"#,
        )
        .unwrap();
        let out = dir.join("run");
        let (cfg_s, out_s) = (cfg.to_str().unwrap(), out.to_str().unwrap());
        let Command::Train(a) = parse(&[
            "train",
            "--algo",
            "lcs",
            "--episodes",
            "3",
            "--seed",
            "4",
            "--config",
            cfg_s,
            "--out",
            out_s,
            "--quiet",
        ]) else {
            panic!("not a train command")
        };
        super::run(a).unwrap();
        let metrics = std::fs::read_to_string(out.join(super::METRICS_FILE)).unwrap();
        assert_eq!(metrics.lines().count(), 3);
        let written: landing_learn::TrainConfig =
            serde_json::from_str(&std::fs::read_to_string(out.join(super::CONFIG_FILE)).unwrap())
                .unwrap();
        assert_eq!((written.seed, written.episodes, written.td3.actor_hidden), (4, 3, [16, 8]));
        // the partial `sim` object changed the time limit of scenario B, not the scenario
        let sim = written.sim_config();
        assert_eq!(sim.time_limit_s, 2.0);
        assert!(
            matches!(sim.trajectory, landing_sim::trajectory::TrajectorySpec::ScenarioB(_)),
            "{:?}",
            sim.trajectory
        );

        let policy = out.join(super::POLICY_FILE);
        let Command::Evaluate(e) = parse(&[
            "evaluate",
            "--policy",
            policy.to_str().unwrap(),
            "--trials",
            "1",
            "--speeds",
            "0.5",
        ]) else {
            panic!("not an evaluate command")
        };
        crate::evaluate_cmd::run(e).unwrap();

        let corrupt = dir.join("corrupt.llp");
        let mut bytes = std::fs::read(&policy).unwrap();
        bytes.truncate(bytes.len() / 2);
        std::fs::write(&corrupt, bytes).unwrap();
        let Command::Evaluate(e) =
            parse(&["evaluate", "--policy", corrupt.to_str().unwrap(), "--trials", "1"])
        else {
            panic!("not an evaluate command")
        };
        let err = format!("{:#}", crate::evaluate_cmd::run(e).unwrap_err());
        assert!(err.contains("invalid") && err.contains("checkpoint"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_training_config_names_the_field() {
        let Command::Train(a) =
            parse(&["train", "--episodes", "0", "--out", "/nonexistent/never-created"])
        else {
            panic!()
        };
        let err = format!("{:#}", super::run(a).unwrap_err());
        assert!(err.contains("`episodes`"), "{err}");
    }
}
