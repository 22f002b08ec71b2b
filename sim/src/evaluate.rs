//! Running episodes with a controller and the test protocol of VI-C: success
//! rate and time per UGV speed (Table III), landing-point statistics (Table IV)
//! and trajectory errors of successful landings (Table V).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, SimConfig};
use crate::env::{Action, LandingEnv, Observation, Outcome};
use crate::hash::StateHash;
use crate::perception::{DelayedPerception, MakePerception, PerceptionMode};
use crate::rng::derive_seed;
pub use crate::suites::{Condition, Suite};
use crate::trajectory::TrajectorySpec;

/// Anything that maps observations to actions: the baseline, a learned policy, a human.
pub trait Controller {
    fn reset(&mut self);
    fn act(&mut self, obs: &Observation) -> Action;
}

/// Salt of evaluation seeds; training uses a different one, so test episodes
/// never repeat a training episode.
pub const EVAL_SEED_SALT: u64 = 0x7e57_7e57;

/// One recorded step of an episode's trajectory (true values, world frame).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    pub t_s: f32,
    pub uav_m: [f32; 3],
    pub ugv_m: [f32; 3],
    pub rel_m: [f32; 2],
    pub rel_mps: [f32; 2],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    pub seed: u64,
    pub outcome: Outcome,
    pub success: bool,
    pub time_s: f32,
    pub steps: u32,
    pub episode_return: f32,
    pub landing_point_lp_m: Option<[f32; 2]>,
    pub landing_distance_m: Option<f32>,
    pub safe: bool,
    pub final_state_hash: StateHash,
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub trajectory: Vec<TrajectoryPoint>,
    /// Every action given to `step` (m/s, world frame): with the seed and the config,
    /// enough to replay the episode (see [`crate::replay`]). Not part of reports.
    #[serde(skip)]
    pub actions_mps: Vec<[f32; 3]>,
}

/// Runs one episode to its end. `record` keeps the trajectory.
pub fn run_episode(
    env: &mut LandingEnv,
    controller: &mut dyn Controller,
    seed: u64,
    record: bool,
) -> EpisodeSummary {
    controller.reset();
    let mut obs = env.reset(seed);
    let mut ret = 0.0;
    let mut trajectory = Vec::new();
    let mut actions_mps = Vec::new();
    loop {
        let action = controller.act(&obs);
        let r = match env.step(action) {
            Ok(r) => r,
            // A controller that emits NaN ends the episode as a failure.
            Err(_) => {
                return EpisodeSummary {
                    seed,
                    outcome: Outcome::Missed,
                    success: false,
                    time_s: 0.0,
                    steps: 0,
                    episode_return: ret,
                    landing_point_lp_m: None,
                    landing_distance_m: None,
                    safe: false,
                    final_state_hash: env.state_hash(),
                    trajectory,
                    actions_mps,
                }
            }
        };
        actions_mps.push([action.vx_mps, action.vy_mps, action.vz_mps]);
        ret += r.reward;
        if record {
            let i = &r.info;
            trajectory.push(TrajectoryPoint {
                t_s: i.t_s,
                uav_m: i.uav.position_m,
                ugv_m: i.lp_center_m,
                rel_m: [i.truth.dx_m, i.truth.dy_m],
                rel_mps: [i.truth.dvx_mps, i.truth.dvy_mps],
            });
        }
        obs = r.observation;
        if let Some(outcome) = r.info.outcome {
            let g = &env.config().ugv;
            let safe_x = 0.5 * g.lp_length_m * g.safe_zone_fraction;
            let safe_y = 0.5 * g.lp_width_m * g.safe_zone_fraction;
            let p = r.info.landing_point_lp_m;
            let safe = outcome.is_success()
                && p.is_some_and(|p| p[0].abs() <= safe_x && p[1].abs() <= safe_y);
            return EpisodeSummary {
                seed,
                outcome,
                success: outcome.is_success(),
                time_s: r.info.t_s,
                steps: r.info.step_idx,
                episode_return: ret,
                landing_point_lp_m: p,
                landing_distance_m: p.map(|p| (p[0] * p[0] + p[1] * p[1]).sqrt()),
                safe,
                final_state_hash: r.info.state_hash,
                trajectory,
                actions_mps,
            };
        }
    }
}

/// Flies `n_steps` control steps with `controller`, starting a new episode (seeds
/// 0, 1, 2, ...) whenever one ends: the loop the step-rate benchmarks time, natively
/// and in wasm. Returns the number of episodes started.
pub fn fly_steps(
    env: &mut LandingEnv,
    controller: &mut dyn Controller,
    n_steps: u32,
) -> Result<u64, crate::env::EnvError> {
    let mut seed = 0u64;
    let mut obs = env.reset(seed);
    controller.reset();
    for _ in 0..n_steps {
        let r = env.step(controller.act(&obs))?;
        obs = r.observation;
        if r.terminated || r.truncated {
            seed += 1;
            obs = env.reset(seed);
            controller.reset();
        }
    }
    Ok(seed + 1)
}

/// Which UGV motions to test.
#[derive(Clone, Debug)]
pub enum TestConditions {
    /// Constant speeds on a straight line (VI-C: 0, 0.2, 0.5, 1.0 m/s).
    Speeds(Vec<f32>),
    /// One user-defined trajectory.
    Trajectory(TrajectorySpec),
    /// A named benchmark suite's conditions, built on the base config.
    Suite(Suite),
}

impl TestConditions {
    /// Each condition's simulator (a variation of `base`) and observation latency.
    pub fn resolve(&self, base: &SimConfig) -> Vec<Condition> {
        match self {
            TestConditions::Speeds(v) => v.iter().map(|&x| Condition::straight(base, x)).collect(),
            TestConditions::Trajectory(t) => vec![Condition {
                label: t.describe(),
                speed_mps: None,
                sim: SimConfig { trajectory: t.clone(), ..base.clone() },
                latency_steps: 0,
            }],
            TestConditions::Suite(suite) => suite.conditions(base),
        }
    }
}

#[derive(Clone, Debug)]
pub struct EvalSettings {
    pub conditions: TestConditions,
    pub trials: u32,
    pub seed: u64,
}

/// Mean and (population) standard deviation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    pub mean: f64,
    pub std: f64,
}

impl MeanStd {
    pub fn of(xs: &[f64]) -> Option<Self> {
        if xs.is_empty() {
            return None;
        }
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
        Some(MeanStd { mean, std: var.sqrt() })
    }
}

/// Table IV: where the UAV came down, LP frame, over episodes that reached the LP's height.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LandingPointStats {
    pub count: u32,
    pub abs_x_m: Option<MeanStd>,
    pub abs_y_m: Option<MeanStd>,
    pub mean_distance_m: Option<f64>,
    /// Radial standard deviation sqrt(var x + var y) of the points (the 2-sigma circle's sigma).
    pub sigma_m: Option<f64>,
    pub safe_landings: u32,
    pub points_m: Vec<[f32; 2]>,
    /// Per point of `points_m`, whether that episode landed (a success); the others came
    /// down to the LP's height off its centre. Empty in reports stored before it was kept.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub landed: Vec<bool>,
}

/// Table V: errors along the trajectories of up to 10 successful landings.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryErrorStats {
    pub episodes: u32,
    pub abs_dx_m: MeanStd,
    pub abs_dy_m: MeanStd,
    pub distance_m: MeanStd,
    pub abs_dvx_mps: MeanStd,
    pub abs_dvy_mps: MeanStd,
    pub speed_mps: MeanStd,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpeedReport {
    /// The constant UGV speed, or null for a user-defined trajectory.
    pub speed_mps: Option<f32>,
    pub condition: String,
    pub trials: u32,
    pub successes: u32,
    pub success_rate: f64,
    /// Mean episode time of successful landings.
    pub mean_time_s: Option<f64>,
    /// Mean distance of the landing point from the LP centre.
    pub mean_landing_distance_m: Option<f64>,
    pub safe_landings: u32,
    pub mean_return: f64,
    pub outcomes: BTreeMap<String, u32>,
    pub landing_points: LandingPointStats,
    pub trajectory_errors: Option<TrajectoryErrorStats>,
    /// UAV and LP paths of the first successful episodes (the figure of trajectories),
    /// every `TRAJECTORY_SAMPLE_STEPS`-th step plus the last.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub example_trajectories: Vec<ExampleTrajectory>,
}

/// One episode's path for the trajectories figure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExampleTrajectory {
    pub seed: u64,
    pub points: Vec<TrajectoryPoint>,
}

/// Successful episodes per condition whose paths go into the report.
const EXAMPLE_TRAJECTORIES: usize = 3;
/// Every 5th control step (4 Hz at 20 Hz control) is enough for a figure.
const TRAJECTORY_SAMPLE_STEPS: usize = 5;

fn example_trajectories(episodes: &[EpisodeSummary]) -> Vec<ExampleTrajectory> {
    episodes
        .iter()
        .filter(|e| e.success && !e.trajectory.is_empty())
        .take(EXAMPLE_TRAJECTORIES)
        .map(|e| {
            let last = e.trajectory.len() - 1;
            let points = e
                .trajectory
                .iter()
                .enumerate()
                .filter(|(i, _)| i % TRAJECTORY_SAMPLE_STEPS == 0 || *i == last)
                .map(|(_, p)| *p)
                .collect();
            ExampleTrajectory { seed: e.seed, points }
        })
        .collect()
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub controller: String,
    pub seed: u64,
    pub trials_per_condition: u32,
    pub speeds: Vec<SpeedReport>,
    pub mean_success_rate: f64,
    /// Where the controller's observations came from in these tests.
    #[serde(default)]
    pub perception: PerceptionMode,
    /// The perception the policy was trained with, when the caller knows (a policy may be
    /// tested with another one than it learned with; reports say so).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trained_perception: Option<PerceptionMode>,
}

const TABLE_V_EPISODES: usize = 10;

/// Runs the test protocol with `controller` on variations of `base`.
pub fn evaluate(
    base: &SimConfig,
    controller: &mut dyn Controller,
    name: &str,
    s: &EvalSettings,
    perception: &dyn MakePerception,
) -> Result<EvalReport, ConfigError> {
    evaluate_with(base, controller, name, s, perception, &mut |_| {})
}

/// One finished test episode, as [`evaluate_with`] hands it out: enough to store
/// it as a replayable recording.
pub struct TrialRecord<'a> {
    /// Index of the test condition (speed) and of the trial within it.
    pub condition_idx: usize,
    pub trial: u32,
    /// The exact config the episode ran with.
    pub config: &'a SimConfig,
    pub episode: &'a EpisodeSummary,
}

/// [`evaluate`], calling `on_trial` after every episode (to record or to show progress).
pub fn evaluate_with(
    base: &SimConfig,
    controller: &mut dyn Controller,
    name: &str,
    s: &EvalSettings,
    perception: &dyn MakePerception,
    on_trial: &mut dyn FnMut(TrialRecord<'_>),
) -> Result<EvalReport, ConfigError> {
    let mut speeds = Vec::new();
    for (ci, condition) in s.conditions.resolve(base).into_iter().enumerate() {
        let mut seen = perception.make(&condition.sim)?;
        if condition.latency_steps > 0 {
            seen = Box::new(DelayedPerception::new(seen, condition.latency_steps));
        }
        let mut env = LandingEnv::with_perception(condition.sim, seen)?;
        let mut episodes = Vec::with_capacity(s.trials as usize);
        let mut recorded = 0;
        for trial in 0..s.trials {
            let seed = derive_seed(s.seed, EVAL_SEED_SALT, (ci as u64) << 32 | trial as u64);
            let mut ep = run_episode(&mut env, controller, seed, recorded < TABLE_V_EPISODES);
            on_trial(TrialRecord { condition_idx: ci, trial, config: env.config(), episode: &ep });
            ep.actions_mps = Vec::new();
            if ep.success {
                recorded += 1;
            }
            episodes.push(ep);
        }
        speeds.push(summarise(condition.speed_mps, condition.label, &episodes));
    }
    let mean_success_rate = if speeds.is_empty() {
        0.0
    } else {
        speeds.iter().map(|r| r.success_rate).sum::<f64>() / speeds.len() as f64
    };
    Ok(EvalReport {
        controller: name.to_string(),
        seed: s.seed,
        trials_per_condition: s.trials,
        speeds,
        mean_success_rate,
        perception: perception.mode(),
        trained_perception: None,
    })
}

/// Aggregates episodes of one test condition.
pub fn summarise(
    speed_mps: Option<f32>,
    condition: String,
    episodes: &[EpisodeSummary],
) -> SpeedReport {
    let trials = episodes.len() as u32;
    let successes = episodes.iter().filter(|e| e.success).count() as u32;
    let times: Vec<f64> = episodes.iter().filter(|e| e.success).map(|e| e.time_s as f64).collect();
    let mut outcomes = BTreeMap::new();
    for e in episodes {
        *outcomes.entry(e.outcome.as_str().to_string()).or_insert(0) += 1;
    }
    let (points, landed): (Vec<[f32; 2]>, Vec<bool>) =
        episodes.iter().filter_map(|e| e.landing_point_lp_m.map(|p| (p, e.success))).unzip();
    let xs: Vec<f64> = points.iter().map(|p| p[0].abs() as f64).collect();
    let ys: Vec<f64> = points.iter().map(|p| p[1].abs() as f64).collect();
    let dists: Vec<f64> =
        points.iter().map(|p| ((p[0] * p[0] + p[1] * p[1]) as f64).sqrt()).collect();
    let raw_x: Vec<f64> = points.iter().map(|p| p[0] as f64).collect();
    let raw_y: Vec<f64> = points.iter().map(|p| p[1] as f64).collect();
    let sigma = match (MeanStd::of(&raw_x), MeanStd::of(&raw_y)) {
        (Some(a), Some(b)) => Some((a.std * a.std + b.std * b.std).sqrt()),
        _ => None,
    };
    let safe_landings = episodes.iter().filter(|e| e.safe).count() as u32;
    let landing_points = LandingPointStats {
        count: points.len() as u32,
        abs_x_m: MeanStd::of(&xs),
        abs_y_m: MeanStd::of(&ys),
        mean_distance_m: MeanStd::of(&dists).map(|m| m.mean),
        sigma_m: sigma,
        safe_landings,
        points_m: points,
        landed,
    };
    SpeedReport {
        speed_mps,
        condition,
        trials,
        successes,
        success_rate: if trials == 0 { 0.0 } else { successes as f64 / trials as f64 },
        mean_time_s: MeanStd::of(&times).map(|m| m.mean),
        mean_landing_distance_m: landing_points.mean_distance_m,
        safe_landings,
        mean_return: MeanStd::of(
            &episodes.iter().map(|e| e.episode_return as f64).collect::<Vec<_>>(),
        )
        .map_or(0.0, |m| m.mean),
        outcomes,
        landing_points,
        trajectory_errors: trajectory_errors(episodes),
        example_trajectories: example_trajectories(episodes),
    }
}

fn trajectory_errors(episodes: &[EpisodeSummary]) -> Option<TrajectoryErrorStats> {
    let chosen: Vec<&EpisodeSummary> = episodes
        .iter()
        .filter(|e| e.success && !e.trajectory.is_empty())
        .take(TABLE_V_EPISODES)
        .collect();
    if chosen.is_empty() {
        return None;
    }
    let pts: Vec<&TrajectoryPoint> = chosen.iter().flat_map(|e| e.trajectory.iter()).collect();
    let col = |f: &dyn Fn(&TrajectoryPoint) -> f32| {
        MeanStd::of(&pts.iter().map(|p| f(p) as f64).collect::<Vec<_>>()).unwrap_or_default()
    };
    Some(TrajectoryErrorStats {
        episodes: chosen.len() as u32,
        abs_dx_m: col(&|p| p.rel_m[0].abs()),
        abs_dy_m: col(&|p| p.rel_m[1].abs()),
        distance_m: col(&|p| (p.rel_m[0] * p.rel_m[0] + p.rel_m[1] * p.rel_m[1]).sqrt()),
        abs_dvx_mps: col(&|p| p.rel_mps[0].abs()),
        abs_dvy_mps: col(&|p| p.rel_mps[1].abs()),
        speed_mps: col(&|p| (p.rel_mps[0] * p.rel_mps[0] + p.rel_mps[1] * p.rel_mps[1]).sqrt()),
    })
}
