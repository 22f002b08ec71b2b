use landing_sim::evaluate::{evaluate, EvalSettings, TestConditions};
use landing_sim::*;
fn main() {
    for ending in [Ending::Paper, Ending::Contact] {
        let base = SimConfig { ending, ..SimConfig::default() };
        let t = std::time::Instant::now();
        let r = evaluate(
            &base,
            &mut PdLander::default(),
            "pd",
            &EvalSettings {
                conditions: TestConditions::Speeds(vec![0.0, 0.2, 0.5, 1.0]),
                trials: 50,
                seed: 1,
            },
            &landing_sim::perception::GroundTruth,
        )
        .unwrap();
        for s in &r.speeds {
            println!(
                "{ending:?} {:?} succ {:.2} t {:?} d {:?} safe {} {:?}",
                s.speed_mps,
                s.success_rate,
                s.mean_time_s,
                s.mean_landing_distance_m,
                s.safe_landings,
                s.outcomes
            );
        }
        println!("elapsed {:?}", t.elapsed());
    }
    let mut env = LandingEnv::new(SimConfig::test_speed(0.5)).unwrap();
    let mut c = PdLander::default();
    let mut obs = env.reset(3);
    for i in 0..400 {
        let a = c.act(&obs);
        let r = env.step(a).unwrap();
        if i % 10 == 0 || r.info.outcome.is_some() {
            println!(
                "{i} obs {:?} a {:?} z {:.2} r {:.2} {:?}",
                r.observation.values.map(|v| (v * 100.0).round() / 100.0),
                [a.vx_mps, a.vy_mps, a.vz_mps].map(|v| (v * 100.0).round() / 100.0),
                r.info.uav.position_m[2],
                r.reward,
                r.info.outcome
            );
        }
        obs = r.observation;
        if r.info.outcome.is_some() {
            break;
        }
    }
}
