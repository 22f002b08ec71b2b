//! The paper's published test figures (section VI-C, Tables III, IV and V), to
//! print beside ours. All are for policies trained in scenario B and tested at
//! UGV speeds 0, 0.2, 0.5 and 1.0 m/s, 100 trials each. Stored in SI units
//! (m, m/s, rates in [0, 1]); the paper prints cm, cm/s and percent.
//!
//! **Reading of Table V.** The extracted text of Table V is garbled: the header
//! has six columns (distance error x, y, total; velocity error x, y, total) but
//! each row has eight cells, and some "±" came out as "+". Our reading, checked
//! against the numbers themselves: cells 1, 2, 5 and 6 are the x and y
//! mean ± std; cell 4 (resp. 8) is the total mean, which is exactly
//! sqrt(mean_x² + mean_y²) (TD3: sqrt(64.3² + 38.1²) = 74.7; LCS: 27.3, which
//! the text calls LCS's "average distance error of 27.3 cm"); cell 3 (resp. 7)
//! is the total's spread, exactly sqrt(std_x² + std_y²) (TD3: sqrt(48.6² +
//! 35.4²) = 60.1). So the totals are "74.7 ± 60.1" and so on. The velocity
//! errors are labelled cm but are cm/s; LCS's velocity total 21.27 is the text's
//! "21.3". Table IV's totals and sigma follow the same rule (TD3: sqrt(26.1² +
//! 15.8²) = 30.5, sqrt(29.3² + 13.7²) = 32.3), so our tables also give that
//! "paper-style" total next to our mean Euclidean distance.

use landing_sim::evaluate::MeanStd;
use serde::{Deserialize, Serialize};

/// The speeds of the paper's test protocol (m/s).
pub const TEST_SPEEDS_MPS: [f32; 4] = [0.0, 0.2, 0.5, 1.0];
/// Trials per speed in the paper's tests.
pub const TRIALS_PER_SPEED: u32 = 100;
/// The scenario the tested policies were trained in.
pub const SCENARIO: &str = "b";

/// One success rate the paper's text gives for one speed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperSpeedSuccess {
    pub speed_mps: f32,
    pub success_rate: f64,
    /// The text says "approximately".
    pub approximate: bool,
}

/// Table IV: landing points at 0.5 m/s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperLanding {
    pub abs_x_m: MeanStd,
    pub abs_y_m: MeanStd,
    /// sqrt(mean_x² + mean_y²), as the paper computes its total.
    pub total_m: f64,
    pub sigma_m: f64,
    /// Safe landings of 100 trials; the paper leaves TD3's cell empty.
    pub safe_landings: Option<u32>,
}

/// Table V: errors along 10 successful trajectories at 0.5 m/s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperTrajectory {
    pub abs_dx_m: MeanStd,
    pub abs_dy_m: MeanStd,
    /// sqrt(mean_x² + mean_y²) ± sqrt(std_x² + std_y²) (see the module doc).
    pub distance_m: MeanStd,
    pub abs_dvx_mps: MeanStd,
    pub abs_dvy_mps: MeanStd,
    pub velocity_mps: MeanStd,
}

/// The paper's figures for one algorithm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperRow {
    /// Our algorithm key ("td3", "td3-acoach", "lcs").
    pub algo: String,
    /// The paper's name ("TD3", "TD3+ACOACH", "LCS").
    pub name: String,
    pub scenario: String,
    pub trials_per_speed: u32,
    /// Table III: success over all four speeds.
    pub mean_success_rate: f64,
    /// Table III: mean time of the landings.
    pub mean_time_s: f64,
    /// Per-speed success rates the text gives (Fig. 12 is not tabulated).
    pub success_by_speed: Vec<PaperSpeedSuccess>,
    pub landing: PaperLanding,
    pub trajectory: PaperTrajectory,
}

fn ms(mean_cm: f64, std_cm: f64) -> MeanStd {
    MeanStd { mean: mean_cm / 100.0, std: std_cm / 100.0 }
}

fn speed(speed_mps: f32, pct: f64, approximate: bool) -> PaperSpeedSuccess {
    PaperSpeedSuccess { speed_mps, success_rate: pct / 100.0, approximate }
}

/// All three rows, in the paper's order (TD3, TD3+ACOACH, LCS).
pub fn rows() -> Vec<PaperRow> {
    let row = |algo: &str, name: &str, success_pct: f64, time_s: f64| PaperRow {
        algo: algo.into(),
        name: name.into(),
        scenario: SCENARIO.into(),
        trials_per_speed: TRIALS_PER_SPEED,
        mean_success_rate: success_pct / 100.0,
        mean_time_s: time_s,
        success_by_speed: Vec::new(),
        landing: PaperLanding {
            abs_x_m: MeanStd::default(),
            abs_y_m: MeanStd::default(),
            total_m: 0.0,
            sigma_m: 0.0,
            safe_landings: None,
        },
        trajectory: PaperTrajectory {
            abs_dx_m: MeanStd::default(),
            abs_dy_m: MeanStd::default(),
            distance_m: MeanStd::default(),
            abs_dvx_mps: MeanStd::default(),
            abs_dvy_mps: MeanStd::default(),
            velocity_mps: MeanStd::default(),
        },
    };
    let mut td3 = row("td3", "TD3", 58.75, 6.741);
    td3.success_by_speed = vec![speed(0.5, 49.0, false)];
    td3.landing = PaperLanding {
        abs_x_m: ms(26.1, 29.3),
        abs_y_m: ms(15.8, 13.7),
        total_m: 0.305,
        sigma_m: 0.323,
        safe_landings: None,
    };
    td3.trajectory = PaperTrajectory {
        abs_dx_m: ms(64.3, 48.6),
        abs_dy_m: ms(38.1, 35.4),
        distance_m: ms(74.7, 60.1),
        abs_dvx_mps: ms(40.2, 58.6),
        abs_dvy_mps: ms(25.8, 31.9),
        velocity_mps: ms(47.8, 66.7),
    };
    let mut acoach = row("td3-acoach", "TD3+ACOACH", 68.50, 7.198);
    acoach.success_by_speed = vec![speed(0.5, 60.0, true)];
    acoach.landing = PaperLanding {
        abs_x_m: ms(17.6, 19.8),
        abs_y_m: ms(17.6, 14.7),
        total_m: 0.248,
        sigma_m: 0.245,
        safe_landings: Some(62),
    };
    acoach.trajectory = PaperTrajectory {
        abs_dx_m: ms(44.9, 28.5),
        abs_dy_m: ms(27.8, 19.6),
        distance_m: ms(52.8, 34.4),
        abs_dvx_mps: ms(26.1, 35.3),
        abs_dvy_mps: ms(20.3, 28.1),
        velocity_mps: ms(33.1, 45.1),
    };
    let mut lcs = row("lcs", "LCS", 83.75, 7.489);
    lcs.success_by_speed = vec![speed(0.5, 77.0, false), speed(1.0, 62.0, false)];
    lcs.landing = PaperLanding {
        abs_x_m: ms(6.5, 12.1),
        abs_y_m: ms(8.2, 14.1),
        total_m: 0.105,
        sigma_m: 0.186,
        safe_landings: Some(84),
    };
    lcs.trajectory = PaperTrajectory {
        abs_dx_m: ms(21.7, 16.8),
        abs_dy_m: ms(16.5, 9.2),
        distance_m: ms(27.3, 19.2),
        abs_dvx_mps: ms(17.7, 23.9),
        abs_dvy_mps: ms(11.8, 17.4),
        velocity_mps: ms(21.27, 29.6),
    };
    vec![td3, acoach, lcs]
}

/// The paper's row for one of our algorithm keys, if the paper has one.
pub fn row(algo: &str) -> Option<PaperRow> {
    rows().into_iter().find(|r| r.algo == algo)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reading of the garbled tables: totals are sqrt(x² + y²) of the parts.
    #[test]
    fn totals_follow_the_reading() {
        for r in rows() {
            let t = &r.trajectory;
            let hyp = |a: f64, b: f64| (a * a + b * b).sqrt();
            assert!((hyp(t.abs_dx_m.mean, t.abs_dy_m.mean) - t.distance_m.mean).abs() < 0.0015);
            assert!((hyp(t.abs_dx_m.std, t.abs_dy_m.std) - t.distance_m.std).abs() < 0.0025);
            assert!(
                (hyp(t.abs_dvx_mps.mean, t.abs_dvy_mps.mean) - t.velocity_mps.mean).abs() < 0.0015
            );
            assert!(
                (hyp(t.abs_dvx_mps.std, t.abs_dvy_mps.std) - t.velocity_mps.std).abs() < 0.0015
            );
            let l = &r.landing;
            assert!((hyp(l.abs_x_m.mean, l.abs_y_m.mean) - l.total_m).abs() < 0.0015, "{}", r.algo);
        }
        assert_eq!(row("lcs").map(|r| r.mean_success_rate), Some(0.8375));
        assert!(row("mctd3").is_none());
    }
}
