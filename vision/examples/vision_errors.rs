use landing_sim::evaluate::{evaluate, EvalSettings, TestConditions};
use landing_sim::*;
use landing_vision::*;

fn main() {
    for speed in [0.0f32, 0.2, 0.5, 1.0] {
        let sim = SimConfig::test_speed(speed);
        let cfg = VisionConfig::default();
        let p = VisionPerception::new(&sim, &cfg).unwrap();
        let mut env = LandingEnv::with_perception(sim.clone(), Box::new(p)).unwrap();
        let mut pd = PdLander::default();
        let (mut n, mut ex, mut ez, mut ev, mut lost) = (0, 0.0f64, 0.0f64, 0.0f64, 0);
        let mut bands = [[0.0f64; 4]; 5];
        for seed in 0..5 {
            pd.reset();
            let mut obs = env.reset(seed);
            loop {
                let r = env.step(pd.act(&obs)).unwrap();
                let t = r.info.truth;
                let o = r.observation.values;
                n += 1;
                ex += ((o[0] - t.dx_m).hypot(o[1] - t.dy_m)) as f64;
                ez += (o[2] - t.dz_m).abs() as f64;
                ev += ((r.observation.lp_velocity_mps[0] - t.lp_velocity_mps[0])
                    .hypot(r.observation.lp_velocity_mps[1] - t.lp_velocity_mps[1]))
                    as f64;
                if env.perception_snapshot().unwrap().track_lost {
                    lost += 1;
                }
                let b = (t.dz_m as usize).min(4);
                bands[b][0] += 1.0;
                bands[b][1] += ((o[0] - t.dx_m).hypot(o[1] - t.dy_m)) as f64;
                bands[b][2] += (o[2] - t.dz_m).abs() as f64;
                bands[b][3] += ((r.observation.lp_velocity_mps[0] - t.lp_velocity_mps[0])
                    .hypot(r.observation.lp_velocity_mps[1] - t.lp_velocity_mps[1]))
                    as f64;
                obs = r.observation;
                if r.terminated || r.truncated {
                    break;
                }
            }
        }
        let n = n as f64;
        println!("speed {speed}: pos err {:.3} m, height err {:.3} m, lp vel err {:.3} m/s, lost {lost}/{n}", ex / n, ez / n, ev / n);
        for (i, b) in bands.iter().enumerate() {
            if b[0] > 0.0 {
                println!(
                    "   dz {i}-{}: n {} pos {:.3} h {:.3} v {:.3}",
                    i + 1,
                    b[0],
                    b[1] / b[0],
                    b[2] / b[0],
                    b[3] / b[0]
                );
            }
        }
        if speed > 0.1 {
            continue;
        }
        let rep = evaluate(
            &SimConfig::default(),
            &mut PdLander::default(),
            "pd",
            &EvalSettings { conditions: TestConditions::Speeds(vec![speed]), trials: 50, seed: 1 },
            &VisionMaker { cfg: cfg.clone() },
        )
        .unwrap();
        let s = &rep.speeds[0];
        println!(
            "  pd on vision: success {:.2}, mean dist {:?}, outcomes {:?}",
            s.success_rate, s.mean_landing_distance_m, s.outcomes
        );
    }
}
