//! `landing-lab evaluate`: the test protocol of VI-C for a controller.

use anyhow::{bail, Context};
use landing_sim::evaluate::{evaluate, EvalReport, EvalSettings, TestConditions};
use landing_sim::trajectory::{RecordedPath, TrajectoryFile, TrajectoryFileError};
use landing_sim::{Ending, PdLander, SimConfig, TrajectorySpec};
use landing_vision::VisionConfig;

use crate::cli::{ControllerKind, EndingArg, EvaluateArgs};

/// Parses "0,0.2,0.5" into speeds, naming the bad item.
pub fn parse_speeds(text: &str) -> anyhow::Result<Vec<f32>> {
    let mut out = Vec::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let v: f32 = item.parse().with_context(|| format!("--speeds: `{item}` is not a number"))?;
        if !v.is_finite() || !(0.0..=5.0).contains(&v) {
            bail!("--speeds: {v} m/s is outside [0, 5] m/s");
        }
        out.push(v);
    }
    if out.is_empty() {
        bail!("--speeds: give at least one speed");
    }
    Ok(out)
}

/// The `--vision` file's settings, or the defaults.
fn vision_config(path: Option<&std::path::Path>) -> anyhow::Result<VisionConfig> {
    let Some(p) = path else { return Ok(VisionConfig::default()) };
    let text =
        std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
    let cfg: VisionConfig =
        serde_json::from_str(&text).with_context(|| format!("vision config {}", p.display()))?;
    cfg.validate().with_context(|| format!("vision config {}", p.display()))?;
    Ok(cfg)
}

/// `--trajectory FILE`: a `.csv` file is a recorded log replayed relative to its first
/// sample (labelled with the file name); any other file is a list of segments (TOML/JSON).
pub fn load_trajectory(path: &std::path::Path) -> Result<TrajectorySpec, TrajectoryFileError> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        Ok(TrajectorySpec::Recorded(RecordedPath::load(path)?))
    } else {
        Ok(TrajectorySpec::Segments(TrajectoryFile::load(path)?))
    }
}

pub fn load_base_config(path: Option<&std::path::Path>) -> anyhow::Result<SimConfig> {
    match path {
        None => Ok(SimConfig::default()),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read config {}", p.display()))?;
            SimConfig::from_json(&text).with_context(|| format!("config {}", p.display()))
        }
    }
}

pub fn run(args: EvaluateArgs) -> anyhow::Result<()> {
    if args.trials == 0 || args.trials > 100_000 {
        bail!("--trials must be within [1, 100000], got {}", args.trials);
    }
    let mut base = load_base_config(args.config.as_deref())?;
    if let Some(e) = args.ending {
        base.ending = match e {
            EndingArg::Paper => Ending::Paper,
            EndingArg::Contact => Ending::Contact,
        };
    }
    if args.no_wind {
        base.wind.enabled = false;
    }
    let conditions = match (&args.trajectory, args.suite) {
        (Some(path), _) => TestConditions::Trajectory(load_trajectory(path)?),
        (None, Some(suite)) => TestConditions::Suite(suite),
        (None, None) => TestConditions::Speeds(parse_speeds(&args.speeds)?),
    };
    let settings = EvalSettings { conditions, trials: args.trials, seed: args.seed };
    let vision = vision_config(args.vision.as_deref())?;
    let started = std::time::Instant::now();
    let report = match (&args.policy, args.controller) {
        (Some(path), _) => {
            let bytes = std::fs::read(path)
                .with_context(|| format!("cannot read policy {}", path.display()))?;
            let mut policy = landing_learn::PolicyController::from_checkpoint(&bytes)
                .with_context(|| format!("policy {}", path.display()))?;
            let h = policy.header();
            let trained = h.perception;
            let name = format!(
                "{} policy (trained with seed {}, {} episodes, {} observation, {} frame, {})",
                h.algo.as_str(),
                h.seed,
                h.episodes,
                h.net.observation.as_str(),
                h.action_scale.frame.as_str(),
                h.perception
            );
            let perception =
                landing_vision::pipeline::maker(args.perception.unwrap_or(trained), &vision);
            let mut report = evaluate(&base, &mut policy, &name, &settings, perception.as_ref())?;
            report.trained_perception = Some(trained);
            report
        }
        (None, ControllerKind::Pd) => {
            let mut pd = PdLander::new(landing_sim::baseline::PdConfig {
                dt_s: 1.0 / base.control_hz,
                ..Default::default()
            });
            let perception =
                landing_vision::pipeline::maker(args.perception.unwrap_or_default(), &vision);
            evaluate(&base, &mut pd, "pd", &settings, perception.as_ref())?
        }
    };
    print_table(&report);
    let episodes = report.speeds.iter().map(|s| s.trials).sum::<u32>();
    eprintln!(
        "({episodes} episode{} in {:.1} s)",
        if episodes == 1 { "" } else { "s" },
        started.elapsed().as_secs_f64()
    );
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

fn opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{:.*}", digits, x * scale))
}

/// Each condition's name in the tables: its speed when every condition is a distinct
/// constant speed (the paper's tables), else its label (a suite, a trajectory file).
fn condition_names(r: &EvalReport) -> Vec<String> {
    let speeds: Vec<Option<f32>> = r.speeds.iter().map(|s| s.speed_mps).collect();
    let distinct = speeds.iter().enumerate().all(|(i, v)| v.is_some() && !speeds[..i].contains(v));
    r.speeds
        .iter()
        .map(|s| match s.speed_mps {
            Some(v) if distinct => format!("{v:.2}"),
            _ => s.condition.clone(),
        })
        .collect()
}

/// "perception vision", with the training perception when it differs.
pub fn perception_label(r: &EvalReport) -> String {
    match r.trained_perception {
        Some(t) if t != r.perception => {
            format!("perception {} (trained with {t})", r.perception)
        }
        _ => format!("perception {}", r.perception),
    }
}

fn print_table(r: &EvalReport) {
    println!(
        "controller {}  evaluation seed {}  trials/condition {}",
        r.controller, r.seed, r.trials_per_condition
    );
    println!("{}", perception_label(r));
    let names = condition_names(r);
    let w = names.iter().map(String::len).max().unwrap_or(0).max(10);
    println!(
        "{:>w$} {:>9} {:>9} {:>12} {:>6}  outcomes",
        "speed m/s", "success", "time s", "landing cm", "safe"
    );
    for (s, speed) in r.speeds.iter().zip(&names) {
        let outcomes: Vec<String> = s.outcomes.iter().map(|(k, v)| format!("{k}={v}")).collect();
        println!(
            "{:>w$} {:>8.1}% {:>9} {:>12} {:>6}  {}",
            speed,
            100.0 * s.success_rate,
            opt(s.mean_time_s, 1.0, 2),
            opt(s.mean_landing_distance_m, 100.0, 1),
            s.safe_landings,
            outcomes.join(" ")
        );
    }
    println!("mean success rate {:.1}%", 100.0 * r.mean_success_rate);
    print_precision(r);
}

fn ms(m: &Option<landing_sim::evaluate::MeanStd>, scale: f64) -> String {
    m.map_or("-".into(), |m| format!("{:.1} +- {:.1}", m.mean * scale, m.std * scale))
}

/// Table IV (landing points) and Table V (trajectory errors of 10 successful landings), per condition.
fn print_precision(r: &EvalReport) {
    println!(
        "landing points (Table IV), cm: {:>10} {:>16} {:>16} {:>9} {:>7} {:>6}",
        "speed", "|x|", "|y|", "distance", "sigma", "safe"
    );
    for (s, speed) in r.speeds.iter().zip(condition_names(r)) {
        let lp = &s.landing_points;
        println!(
            "{:>41} {:>16} {:>16} {:>9} {:>7} {:>6}",
            speed,
            ms(&lp.abs_x_m, 100.0),
            ms(&lp.abs_y_m, 100.0),
            opt(lp.mean_distance_m, 100.0, 1),
            opt(lp.sigma_m, 100.0, 1),
            lp.safe_landings
        );
    }
    println!("trajectory errors (Table V), cm and cm/s: {:>6} {:>3} {:>14} {:>14} {:>14} {:>14} {:>14} {:>14}", "speed", "n", "|dx|", "|dy|", "distance", "|dvx|", "|dvy|", "speed");
    for (s, speed) in r.speeds.iter().zip(condition_names(r)) {
        match &s.trajectory_errors {
            None => println!("{speed:>48}   - (no successful landing)"),
            Some(t) => {
                let f = |m: &landing_sim::evaluate::MeanStd| {
                    format!("{:.1} +- {:.1}", m.mean * 100.0, m.std * 100.0)
                };
                println!(
                    "{:>48} {:>3} {:>14} {:>14} {:>14} {:>14} {:>14} {:>14}",
                    speed,
                    t.episodes,
                    f(&t.abs_dx_m),
                    f(&t.abs_dy_m),
                    f(&t.distance_m),
                    f(&t.abs_dvx_mps),
                    f(&t.abs_dvy_mps),
                    f(&t.speed_mps)
                );
            }
        }
    }
}
