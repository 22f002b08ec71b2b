//! Where a policy's vision estimates go wrong: the signed error of the estimated position
//! and velocity (LP frame, x along the UGV's heading) by height above the LP, the share of
//! steps with the track lost, and where the UAV came down, while a stored policy flies the
//! paper's straight test line on the chosen perception.
//!
//! `cargo run --example vision_errors_by_height -- POLICY.llp [vision|ground-truth] [EPISODES] [SPEEDS]`
//! (speeds comma-separated, default 0,0.5,1).

use std::collections::BTreeMap;
use std::error::Error;

use landing_learn::PolicyController;
use landing_sim::evaluate::Controller;
use landing_sim::perception::PerceptionMode;
use landing_sim::{LandingEnv, SimConfig};

/// Height bands (m above the LP's top).
const BANDS_M: [f32; 7] = [0.0, 0.3, 0.5, 0.7, 1.0, 2.0, f32::INFINITY];

#[derive(Default)]
struct Band {
    steps: f64,
    /// Signed sums: position x, y (m), height (m), velocity x, y (m/s); then |x|, |y| (m).
    sums: [f64; 7],
    lost: f64,
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .ok_or("usage: vision_errors_by_height POLICY.llp [PERCEPTION] [EPISODES] [SPEEDS]")?;
    let bytes = std::fs::read(path)?;
    let mode_name = args.get(2).map_or("vision", String::as_str);
    let mode = PerceptionMode::parse(mode_name)
        .ok_or_else(|| format!("unknown perception {mode_name:?}"))?;
    let episodes: u64 = args.get(3).map_or(Ok(30), |s| s.parse())?;
    let speeds: Vec<f32> = match args.get(4) {
        Some(s) => s.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => vec![0.0, 0.5, 1.0],
    };
    for speed_mps in speeds {
        let sim = SimConfig::test_speed(speed_mps);
        let maker = landing_vision::pipeline::maker(mode, &landing_vision::VisionConfig::default());
        let mut env = LandingEnv::seen_through(sim, maker.as_ref())?;
        let mut policy = PolicyController::from_checkpoint(&bytes)?;
        let mut bands: Vec<Band> = (1..BANDS_M.len()).map(|_| Band::default()).collect();
        let (mut landings, mut landing_sum) = (0.0, [0.0f64; 2]);
        let mut outcomes = BTreeMap::new();
        for seed in 0..episodes {
            policy.reset();
            let mut obs = env.reset(1000 + seed);
            loop {
                let r = env.step(policy.act(&obs))?;
                let (t, o) = (r.info.truth, r.observation.values);
                let (s, c) = r.info.ugv.yaw_rad.sin_cos();
                let lp_frame = |x: f32, y: f32| [c * x + s * y, -s * x + c * y];
                let p = lp_frame(o[0] - t.dx_m, o[1] - t.dy_m);
                let v = lp_frame(o[3] - t.dvx_mps, o[4] - t.dvy_mps);
                let i = BANDS_M.windows(2).position(|w| t.dz_m < w[1]).unwrap_or(0);
                let b = &mut bands[i];
                b.steps += 1.0;
                for (sum, x) in b.sums.iter_mut().zip([
                    p[0],
                    p[1],
                    o[2] - t.dz_m,
                    v[0],
                    v[1],
                    p[0].abs(),
                    p[1].abs(),
                ]) {
                    *sum += f64::from(x);
                }
                if env.perception_snapshot().is_some_and(|snap| snap.track_lost) {
                    b.lost += 1.0;
                }
                if let Some(point) = r.info.landing_point_lp_m {
                    landings += 1.0;
                    landing_sum[0] += f64::from(point[0]);
                    landing_sum[1] += f64::from(point[1]);
                }
                obs = r.observation;
                if r.terminated || r.truncated {
                    let outcome = r.info.outcome.map_or("none", |o| o.as_str());
                    *outcomes.entry(outcome).or_insert(0) += 1;
                    break;
                }
            }
        }
        println!("{speed_mps} m/s, {mode}: {outcomes:?}");
        if landings > 0.0 {
            let [x, y] = landing_sum.map(|s| 100.0 * s / landings);
            println!("  mean landing point (LP frame): x {x:+.1} cm, y {y:+.1} cm");
        }
        println!("  height band   steps  error x / y (cm)   |x| / |y| (cm)  height (cm)  velocity x / y (cm/s)  lost");
        for (w, b) in BANDS_M.windows(2).zip(&bands).filter(|(_, b)| b.steps > 0.0) {
            let m = b.sums.map(|s| 100.0 * s / b.steps);
            println!(
                "  {:>4.1}-{:<4.1} m  {:>6}  {:+6.1} / {:+6.1}    {:5.1} / {:5.1}     {:+6.1}      {:+6.1} / {:+6.1}      {:.2}",
                w[0], w[1], b.steps, m[0], m[1], m[5], m[6], m[2], m[3], m[4], b.lost / b.steps
            );
        }
    }
    Ok(())
}
