//! Synthetic cells for the tests: evaluation reports built by hand.

use std::collections::BTreeMap;

use landing_sim::evaluate::{
    EvalReport, ExampleTrajectory, LandingPointStats, MeanStd, SpeedReport, TrajectoryErrorStats,
    TrajectoryPoint,
};

use crate::CellResult;

/// A test condition at `speed` with `successes` of 100 trials.
pub fn speed_report(speed: f32, successes: u32, spread_m: f64) -> SpeedReport {
    let trials = 100;
    let n = successes.max(1) as usize;
    let points: Vec<[f32; 2]> = (0..n)
        .map(|i| {
            let a = i as f32 * 0.7;
            [spread_m as f32 * a.cos(), 0.5 * spread_m as f32 * a.sin()]
        })
        .collect();
    let ms = |mean: f64, std: f64| MeanStd { mean, std };
    SpeedReport {
        speed_mps: Some(speed),
        condition: format!("straight {speed} m/s"),
        trials,
        successes,
        success_rate: successes as f64 / trials as f64,
        mean_time_s: (successes > 0).then_some(7.0 + speed as f64),
        mean_landing_distance_m: Some(spread_m),
        safe_landings: successes * 8 / 10,
        mean_return: 10.0,
        outcomes: BTreeMap::new(),
        landing_points: LandingPointStats {
            count: points.len() as u32,
            abs_x_m: Some(ms(0.6 * spread_m, 0.5 * spread_m)),
            abs_y_m: Some(ms(0.3 * spread_m, 0.25 * spread_m)),
            mean_distance_m: Some(0.7 * spread_m),
            sigma_m: Some(0.6 * spread_m),
            safe_landings: successes * 8 / 10,
            points_m: points,
            // Every fifth came down off the centre.
            landed: (0..n).map(|i| i % 5 != 4).collect(),
        },
        trajectory_errors: Some(TrajectoryErrorStats {
            episodes: 10,
            abs_dx_m: ms(0.2, 0.1),
            abs_dy_m: ms(0.15, 0.1),
            distance_m: ms(0.27, 0.12),
            abs_dvx_mps: ms(0.18, 0.2),
            abs_dvy_mps: ms(0.12, 0.15),
            speed_mps: ms(0.22, 0.2),
        }),
        example_trajectories: if speed == 0.5 {
            vec![ExampleTrajectory {
                seed: 1,
                points: (0..20)
                    .map(|i| {
                        let t = i as f32 * 0.25;
                        TrajectoryPoint {
                            t_s: t,
                            uav_m: [t * 0.6 - 1.0, 0.3 - 0.05 * t, 4.0 - 0.8 * t],
                            ugv_m: [t * 0.5, 0.0, 0.3],
                            rel_m: [0.0, 0.0],
                            rel_mps: [0.0, 0.0],
                        }
                    })
                    .collect(),
            }]
        } else {
            Vec::new()
        },
    }
}

/// An evaluation at the paper's four speeds, success falling with speed from `base` %.
pub fn eval(base: u32, spread_m: f64) -> EvalReport {
    let speeds: Vec<SpeedReport> = [(0.0f32, 0u32), (0.2, 5), (0.5, 15), (1.0, 30)]
        .iter()
        .map(|&(v, drop)| speed_report(v, base.saturating_sub(drop), spread_m))
        .collect();
    let mean_success_rate = speeds.iter().map(|s| s.success_rate).sum::<f64>() / 4.0;
    EvalReport {
        controller: "policy".into(),
        seed: 0,
        trials_per_condition: 100,
        speeds,
        mean_success_rate,
        perception: Default::default(),
        trained_perception: None,
    }
}

/// A tested cell; `base` is its success in % at 0 m/s.
pub fn cell(algo: &str, variant: &str, seed: u64, base: Option<u32>) -> CellResult {
    let episodes =
        (0..60).map(|i| (i as f64 + seed as f64, (i + seed as usize) % 3 == 0 || i > 40)).collect();
    CellResult {
        algo: algo.into(),
        scenario: "b".into(),
        variant: variant.into(),
        seed,
        run_id: 100 + seed as i64,
        run_status: if base.is_some() { "completed" } else { "running" }.into(),
        episodes,
        evaluation: base.map(|b| eval(b, 0.1 + 0.01 * seed as f64)),
    }
}

/// A small study: lcs clearly better than td3-acoach, td3 equal to td3-acoach up to
/// seed noise, one mctd3 seed, and an untested td3 cell.
pub fn study() -> Vec<CellResult> {
    let mut cells = Vec::new();
    for seed in 0..4u64 {
        cells.push(cell("lcs", "", seed, Some(95 + (seed as u32 % 2))));
        cells.push(cell("td3-acoach", "", seed, Some(70 + 2 * (seed as u32 % 2))));
        cells.push(cell("td3", "", seed, Some(70 + 2 * ((seed as u32 + 1) % 2))));
    }
    cells.push(cell("mctd3", "", 0, Some(80)));
    cells.push(cell("td3", "", 9, None));
    cells
}
