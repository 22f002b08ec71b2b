//! Named benchmark suites: the test conditions every policy or controller can be
//! evaluated on, by name, from the CLI, the API and the dashboard.
//!
//! - `paper`: VI-C's four constant speeds on a straight line.
//! - `hard`: what a real UGV does and the paper's tests leave out: a steady turn, weaving,
//!   stop-and-go, a speed above the trained range, a UGV that reverses, strong gusty wind,
//!   and 150 ms of sensor latency. Each condition changes one thing from the base config,
//!   so a drop in success says which one a controller cannot handle. Chosen so that the
//!   hand-tuned PD baseline, which lands every `paper` episode, no longer does here
//!   (docs/decisions/0035-hard-benchmark-suite.md).

use serde::{Deserialize, Serialize};

use crate::trajectory::{Segment, SegmentMotion, TrajectoryFile};
use crate::wind::WindConfig;
use crate::{SimConfig, TrajectorySpec};

/// A named set of test conditions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Suite {
    Paper,
    Hard,
}

/// One test condition of a suite: the simulator it runs and the observation latency.
#[derive(Clone, Debug, PartialEq)]
pub struct Condition {
    /// What the condition tests, for reports ("turning at 0.5 m/s").
    pub label: String,
    /// The UGV's constant speed, when it has one (the paper's tables are per speed).
    pub speed_mps: Option<f32>,
    pub sim: SimConfig,
    /// Control steps between the truth and what the agent observes.
    pub latency_steps: u32,
}

impl Condition {
    /// A straight line at `speed_mps` on `base`.
    pub fn straight(base: &SimConfig, speed_mps: f32) -> Self {
        let trajectory = TrajectorySpec::Straight { speed_mps };
        Self::on(base, trajectory.describe(), Some(speed_mps), trajectory)
    }

    fn on(
        base: &SimConfig,
        label: String,
        speed_mps: Option<f32>,
        trajectory: TrajectorySpec,
    ) -> Self {
        Self { label, speed_mps, sim: SimConfig { trajectory, ..base.clone() }, latency_steps: 0 }
    }
}

/// The paper's test speeds (VI-C).
pub const PAPER_SPEEDS_MPS: [f32; 4] = [0.0, 0.2, 0.5, 1.0];

/// The speed of the `hard` suite's conditions that do not vary the speed.
const HARD_BASE_SPEED_MPS: f32 = 0.5;

impl Suite {
    pub const ALL: [Suite; 2] = [Suite::Paper, Suite::Hard];

    pub fn as_str(self) -> &'static str {
        match self {
            Suite::Paper => "paper",
            Suite::Hard => "hard",
        }
    }

    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.as_str() == text)
    }

    /// The suite's conditions, each a variation of `base` (its wind, reward, start, ...).
    pub fn conditions(self, base: &SimConfig) -> Vec<Condition> {
        match self {
            Suite::Paper => {
                PAPER_SPEEDS_MPS.iter().map(|&v| Condition::straight(base, v)).collect()
            }
            Suite::Hard => hard_conditions(base),
        }
    }
}

fn segments(repeat: bool, parts: &[(f32, SegmentMotion, f32)]) -> TrajectorySpec {
    TrajectorySpec::Segments(TrajectoryFile {
        segments: parts
            .iter()
            .map(|&(duration_s, motion, yaw_rate_rps)| Segment { duration_s, motion, yaw_rate_rps })
            .collect(),
        repeat,
    })
}

fn hard_conditions(base: &SimConfig) -> Vec<Condition> {
    use SegmentMotion::{AccelMps2, SpeedMps};
    let v = HARD_BASE_SPEED_MPS;
    let mut out = vec![
        // A steady left turn: a circle of 1.4 m radius at 0.5 m/s.
        Condition::on(base, "turning at 0.5 m/s (0.35 rad/s)".into(), None, {
            segments(false, &[(3600.0, SpeedMps(v), 0.35)])
        }),
        // Weaving: the heading swings by +-0.6 rad every 2 s at 0.8 m/s.
        Condition::on(
            base,
            "weaving at 0.8 m/s (+-0.6 rad/s every 2 s)".into(),
            None,
            segments(
                true,
                &[(1.0, SpeedMps(0.8), 0.6), (2.0, SpeedMps(0.8), -0.6), (1.0, SpeedMps(0.8), 0.6)],
            ),
        ),
        // Stop-and-go: 2 s at 1 m/s, brake at 1 m/s^2, stand 2 s, start again at 1 m/s^2.
        Condition::on(
            base,
            "stop-and-go, 0-1 m/s".into(),
            None,
            segments(
                true,
                &[
                    (2.0, SpeedMps(1.0), 0.0),
                    (1.0, AccelMps2(-1.0), 0.0),
                    (2.0, SpeedMps(0.0), 0.0),
                    (1.0, AccelMps2(1.0), 0.0),
                ],
            ),
        ),
        // Above the trained range (scenario B draws 0-1 m/s).
        Condition::straight(base, 1.5),
        // A UGV that backs up: 3 s forward, 3 s in reverse, at 0.5 m/s.
        Condition::on(
            base,
            "reversing, +-0.5 m/s every 3 s".into(),
            None,
            segments(true, &[(3.0, SpeedMps(v), 0.0), (3.0, SpeedMps(-v), 0.0)]),
        ),
    ];
    // Strong, gusty wind: three times VI-A's 0.4 m/s, shorter gusts, shorter calms.
    let mut windy = Condition::straight(base, v);
    windy.label = format!("{}, gusts to 1.2 m/s", windy.label);
    windy.sim.wind = WindConfig {
        enabled: true,
        max_speed_mps: 1.2,
        sigma_mps: 0.8,
        min_gust_s: 0.2,
        max_gust_s: 1.0,
        mean_calm_s: 0.3,
        ..base.wind.clone()
    };
    out.push(windy);
    // Sensor latency: the state as it was 150 ms ago.
    let mut late = Condition::straight(base, v);
    late.latency_steps = libm::roundf(0.15 * base.control_hz).max(1.0) as u32;
    late.label = format!("{}, 150 ms sensor latency", late.label);
    out.push(late);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suites_parse_by_name_and_their_conditions_are_valid_configs() {
        for suite in Suite::ALL {
            assert_eq!(Suite::parse(suite.as_str()), Some(suite));
            for c in suite.conditions(&SimConfig::default()) {
                c.sim.validate().unwrap_or_else(|e| panic!("{}: {e}", c.label));
            }
        }
        assert_eq!(Suite::parse("Hard"), None);
        assert_eq!(Suite::Paper.conditions(&SimConfig::default()).len(), 4);
    }

    #[test]
    fn the_hard_suite_reverses_and_delays() {
        let hard = Suite::Hard.conditions(&SimConfig::default());
        let reversing = hard.iter().find(|c| c.label.starts_with("reversing")).unwrap();
        let mut ugv = crate::trajectory::UgvMotion::new(&reversing.sim.trajectory, 1);
        let mut min_x = f32::MAX;
        for _ in 0..600 {
            min_x = min_x.min(ugv.step(0.01).x_m);
        }
        assert!(ugv.state().x_m < 1.5 - 1e-3, "backs up after 3 s: {:?}", ugv.state());
        assert!(min_x >= 0.0);
        assert!(hard.iter().any(|c| c.latency_steps == 3), "150 ms at 20 Hz");
    }
}
