//! `landing-lab train`: one training run on the simulator, written to a directory
//! (config.json, metrics.jsonl, policy.llp, policy_best.llp; state.bin on request).

use std::collections::VecDeque;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use landing_learn::{
    default_advisor, drive, BestPolicy, DriveOptions, EpisodeMetrics, RunSink, Scenario,
    TrainConfig, Trainer,
};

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
            let value: serde_json::Value = serde_json::from_str(&text).with_context(what)?;
            crate::user_config::parse(value, scenario).with_context(what)?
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
    if let Some(p) = args.perception {
        cfg.perception = p;
    }
    cfg.validate()?;
    Ok(cfg.with_resolved_sim())
}

/// The CLI's [`RunSink`]: metrics to `metrics.jsonl` as they come, the best policy to
/// `policy_best.llp` whenever validation keeps a new one, the last policy (and on request the
/// trainer state) after the last episode, and a progress line on stderr.
struct FileSink {
    out: PathBuf,
    metrics: std::io::BufWriter<std::fs::File>,
    save_state: bool,
    quiet: bool,
    episodes: usize,
    started: Instant,
    /// Successes of the last 20 episodes.
    recent: VecDeque<bool>,
    /// The episode count at which the success over 20 episodes first reached 80 %.
    first_80: Option<usize>,
    /// A terminal gets a bar redrawn in place; a log gets plain lines.
    stderr_is_terminal: bool,
}

impl FileSink {
    fn create(
        out: &Path,
        cfg: &TrainConfig,
        save_state: bool,
        quiet: bool,
    ) -> anyhow::Result<Self> {
        if out.exists() && !out.is_dir() {
            bail!("--out {} exists and is not a directory", out.display());
        }
        std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
        std::fs::write(out.join(CONFIG_FILE), serde_json::to_string_pretty(&cfg.to_stored())?)?;
        let path = out.join(METRICS_FILE);
        let file = std::fs::File::create(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        Ok(FileSink {
            out: out.to_path_buf(),
            metrics: std::io::BufWriter::new(file),
            save_state,
            quiet,
            episodes: cfg.episodes,
            started: Instant::now(),
            recent: VecDeque::new(),
            first_80: None,
            stderr_is_terminal: std::io::stderr().is_terminal(),
        })
    }

    fn success_rate(&self) -> f64 {
        self.recent.iter().filter(|s| **s).count() as f64 / self.recent.len().max(1) as f64
    }

    /// A bar redrawn in place on a terminal; where stderr is a file or a pipe (a log), a
    /// plain line every 10 % of the episodes instead, so that no `\r` frames pile up in it.
    fn progress(&self, done: usize) {
        if !self.stderr_is_terminal {
            let step = self.episodes.div_ceil(10).max(1);
            if done.is_multiple_of(step) || done == self.episodes {
                eprintln!(
                    "{done}/{} episodes | success (last 20) {:.1}% | {:.0} s",
                    self.episodes,
                    100.0 * self.success_rate(),
                    self.started.elapsed().as_secs_f64()
                );
            }
            return;
        }
        let width = 30;
        let filled = done * width / self.episodes.max(1);
        let bar: String = "#".repeat(filled) + &"-".repeat(width - filled);
        eprint!(
            "\r[{bar}] {done}/{} episodes | success (last 20) {:>5.1}% | {:.0} s",
            self.episodes,
            100.0 * self.success_rate(),
            self.started.elapsed().as_secs_f64()
        );
        let _ = std::io::stderr().flush();
    }
}

impl RunSink for FileSink {
    type Error = anyhow::Error;

    fn episode(&mut self, m: &EpisodeMetrics) -> anyhow::Result<()> {
        serde_json::to_writer(&mut self.metrics, m)?;
        self.metrics.write_all(b"\n")?;
        self.recent.push_back(m.success);
        if self.recent.len() > 20 {
            self.recent.pop_front();
        }
        if self.first_80.is_none() && self.recent.len() == 20 && self.success_rate() >= 0.8 {
            self.first_80 = Some(m.episode_idx + 1);
        }
        if !self.quiet {
            self.progress(m.episode_idx + 1);
        }
        Ok(())
    }

    fn best_policy(&mut self, best: &BestPolicy) -> anyhow::Result<()> {
        std::fs::write(self.out.join(BEST_POLICY_FILE), &best.checkpoint)?;
        Ok(())
    }

    fn checkpoint(&mut self, trainer: &Trainer) -> anyhow::Result<()> {
        self.metrics.flush()?;
        std::fs::write(self.out.join(POLICY_FILE), trainer.policy_checkpoint())?;
        if self.save_state {
            std::fs::write(self.out.join(STATE_FILE), trainer.save_state())?;
        }
        Ok(())
    }
}

pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    let cfg = build_config(&args)?;
    let mut sink = FileSink::create(&args.out, &cfg, args.save_state, args.quiet)?;
    let mut trainer = Trainer::new(cfg.clone(), default_advisor(&cfg))?;
    // Files are written after the last episode only (`checkpoint_every: None`); the best
    // policy whenever validation keeps one.
    drive(&mut trainer, &mut sink, DriveOptions::default())?;
    if !args.quiet && sink.stderr_is_terminal {
        eprintln!(); // ends the bar's line
    }
    if let Some(best) = trainer.best_policy() {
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
    let first_80 = match sink.first_80 {
        Some(e) => format!("first reached at episode {e}"),
        None => "never reached".to_string(),
    };
    println!(
        "trained {} on scenario {}, seed {}: {} episodes, {} updates in {:.1} s; 80% success over 20 episodes {first_80}",
        cfg.algo.as_str(),
        cfg.scenario.as_str(),
        cfg.seed,
        cfg.episodes,
        trainer.updates_done(),
        sink.started.elapsed().as_secs_f64(),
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
        let written = std::fs::read_to_string(out.join(super::CONFIG_FILE)).unwrap();
        let written =
            landing_learn::TrainConfig::from_stored(serde_json::from_str(&written).unwrap())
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
