//! Whole-episode behaviour: the baseline lands, every ending is reachable,
//! the flight controller tracks velocity like a real multicopter, bad input is
//! rejected with a named field.

use landing_sim::evaluate::{evaluate, run_episode, EvalSettings, TestConditions};
use landing_sim::perception::GroundTruth;
use landing_sim::{
    Action, Controller, Ending, EnvError, LandingEnv, Observation, Outcome, PdLander, SimConfig,
};

/// Flies a fixed velocity command.
struct Constant(Action);
impl Controller for Constant {
    fn reset(&mut self) {}
    fn act(&mut self, _: &Observation) -> Action {
        self.0
    }
}

#[test]
fn baseline_lands_at_every_test_speed() {
    let settings = EvalSettings {
        conditions: TestConditions::Speeds(vec![0.0, 0.2, 0.5, 1.0]),
        trials: 10,
        seed: 3,
    };
    let report =
        evaluate(&SimConfig::default(), &mut PdLander::default(), "pd", &settings, &GroundTruth)
            .unwrap();
    assert_eq!(report.speeds.len(), 4);
    for s in &report.speeds {
        assert!(s.success_rate >= 0.9, "{:?}: {:?}", s.speed_mps, s.outcomes);
        assert!(s.mean_landing_distance_m.unwrap() < 0.2);
    }
    assert!(report.mean_success_rate >= 0.9);
    // The report carries the paths of the first successful episodes for the trajectories figure.
    for s in &report.speeds {
        assert_eq!(s.example_trajectories.len(), 3, "{:?}", s.speed_mps);
        for t in &s.example_trajectories {
            let (first, last) = (t.points[0], *t.points.last().unwrap());
            assert!(t.points.len() > 10 && last.t_s > first.t_s);
            // The UAV ends over the LP, which has moved with the UGV's speed.
            assert!(
                (last.uav_m[0] - last.ugv_m[0]).abs() < 0.25
                    && (last.uav_m[1] - last.ugv_m[1]).abs() < 0.25
            );
            let moved = last.ugv_m[0] - first.ugv_m[0];
            assert!((moved - s.speed_mps.unwrap() * (last.t_s - first.t_s)).abs() < 0.2, "{moved}");
        }
    }
}

#[test]
fn baseline_lands_in_scenario_b_with_contact_ending() {
    let cfg = SimConfig { ending: Ending::Contact, ..SimConfig::scenario_b() };
    let mut env = LandingEnv::new(cfg).unwrap();
    let landed = (0..5)
        .filter(|&s| {
            run_episode(&mut env, &mut PdLander::default(), s, false).outcome == Outcome::Landed
        })
        .count();
    assert!(landed >= 4, "{landed}/5");
}

#[test]
fn baseline_lands_on_a_recorded_log_driving_north_far_from_the_origin() {
    // 0.5 m/s north from (100, 50): replayed from the origin heading +x, so the LP's
    // velocity the controller sees must be +x at 0.5 m/s for it to land as on a straight line.
    let mut csv = String::from("t_s,x_m,y_m,yaw_rad\n");
    for i in 0..=40 {
        csv.push_str(&format!("{},100,{},1.5707963267948966\n", i, 50.0 + 0.5 * i as f64));
    }
    let path = landing_sim::trajectory::RecordedPath::from_csv(&csv).unwrap();
    let settings = EvalSettings {
        conditions: TestConditions::Trajectory(landing_sim::TrajectorySpec::Recorded(path)),
        trials: 10,
        seed: 3,
    };
    let report =
        evaluate(&SimConfig::default(), &mut PdLander::default(), "pd", &settings, &GroundTruth)
            .unwrap();
    let s = &report.speeds[0];
    assert!(s.condition.starts_with("recorded log (41 samples"), "{}", s.condition);
    assert!(s.success_rate >= 0.9, "{:?}", s.outcomes);
    for t in &s.example_trajectories {
        let (first, last) = (t.points[0], *t.points.last().unwrap());
        assert!((last.ugv_m[0] - first.ugv_m[0] - 0.5 * (last.t_s - first.t_s)).abs() < 0.05);
        assert!(last.ugv_m[1].abs() < 1e-3);
    }
}

#[test]
fn descending_beside_the_ugv_is_off_center_or_missed() {
    let cfg = SimConfig {
        wind: landing_sim::wind::WindConfig { enabled: false, ..Default::default() },
        ..SimConfig::test_speed(0.0)
    };
    let mut env = LandingEnv::new(cfg.clone()).unwrap();
    // from behind the UGV straight down: lands behind it
    let ep = run_episode(&mut env, &mut Constant(Action::new(-0.3, 0.0, -1.0)), 1, false);
    assert_eq!(ep.outcome, Outcome::OffCenter);
    assert!(!ep.success);
    let mut env = LandingEnv::new(SimConfig { ending: Ending::Contact, ..cfg }).unwrap();
    let ep = run_episode(&mut env, &mut Constant(Action::new(-0.3, 0.0, -1.0)), 1, false);
    assert_eq!(ep.outcome, Outcome::Missed);
}

/// The landing points figure tells the points that landed from those that came down to
/// the LP's height off its centre: a flag per point, true exactly for the successes.
#[test]
fn each_landing_point_says_whether_it_landed() {
    let settings =
        EvalSettings { conditions: TestConditions::Speeds(vec![0.0]), trials: 6, seed: 3 };
    let cfg = SimConfig::default();
    let pd = evaluate(&cfg, &mut PdLander::default(), "pd", &settings, &GroundTruth).unwrap();
    // Straight down from behind the UGV: every episode comes down behind the LP.
    let mut down = Constant(Action::new(-0.3, 0.0, -1.0));
    let off = evaluate(&cfg, &mut down, "down", &settings, &GroundTruth).unwrap();
    for (report, landed) in [(&pd, true), (&off, false)] {
        let s = &report.speeds[0];
        let lp = &s.landing_points;
        assert_eq!(lp.landed.len(), lp.points_m.len());
        assert_eq!(lp.landed.iter().filter(|&&l| l).count() as u32, s.successes);
        assert!(
            !lp.landed.is_empty() && lp.landed.iter().all(|&l| l == landed),
            "{:?}",
            s.outcomes
        );
    }
}

#[test]
fn flying_away_is_lost_and_hovering_times_out() {
    let mut env = LandingEnv::new(SimConfig::test_speed(0.0)).unwrap();
    let ep = run_episode(&mut env, &mut Constant(Action::new(-2.0, 0.0, 0.0)), 1, false);
    assert_eq!(ep.outcome, Outcome::Lost);
    let mut env =
        LandingEnv::new(SimConfig { time_limit_s: 3.0, ..SimConfig::test_speed(0.0) }).unwrap();
    env.reset(1);
    let mut last = None;
    for _ in 0..1000 {
        let r = env.step(Action::default()).unwrap();
        if r.info.outcome.is_some() {
            last = Some(r);
            break;
        }
    }
    let r = last.expect("episode ends at the time limit");
    assert_eq!(r.info.outcome, Some(Outcome::Timeout));
    assert!(r.truncated && !r.terminated);
    assert!((r.info.t_s - 3.0).abs() < 1e-3);
    assert_eq!(env.step(Action::default()), Err(EnvError::EpisodeOver));
}

#[test]
fn landing_on_the_edge_of_the_vehicle_is_hit_edge_or_missed() {
    // Come down over the chassis' side: partly over the LP, centre off it.
    let cfg = SimConfig {
        ending: Ending::Contact,
        wind: landing_sim::wind::WindConfig { enabled: false, ..Default::default() },
        ..SimConfig::test_speed(0.0)
    };
    let mut env = LandingEnv::new(cfg).unwrap();
    struct Edge(PdLander);
    impl Controller for Edge {
        fn reset(&mut self) {
            self.0.reset()
        }
        fn act(&mut self, obs: &Observation) -> Action {
            let mut o = *obs;
            o.values[1] -= 0.42; // aim 0.42 m to the side of the centre line
            let mut a = self.0.act(&o);
            if obs.values[2] < 2.5 {
                a.vz_mps = -0.5;
            }
            a
        }
    }
    let ep = run_episode(&mut env, &mut Edge(PdLander::default()), 2, false);
    assert!(matches!(ep.outcome, Outcome::HitEdge | Outcome::Missed), "{:?}", ep.outcome);
}

#[test]
fn velocity_step_response_has_lag_and_bounded_overshoot() {
    let cfg = SimConfig {
        wind: landing_sim::wind::WindConfig { enabled: false, ..Default::default() },
        time_limit_s: 6.0,
        ..SimConfig::test_speed(0.0)
    };
    let mut env = LandingEnv::new(cfg).unwrap();
    env.reset(0);
    let mut vx = vec![];
    let mut max_tilt: f32 = 0.0;
    let mut last_pos = None;
    for _ in 0..60 {
        let r = env.step(Action::new(1.5, 0.0, 0.0)).unwrap();
        vx.push(r.info.uav.velocity_mps[0]);
        let q = r.info.uav.rotation_xyzw;
        // tilt = angle between body z and world z
        let bz = 1.0 - 2.0 * (q[0] * q[0] + q[1] * q[1]);
        max_tilt = max_tilt.max(bz.clamp(-1.0, 1.0).acos().to_degrees());
        let p = r.info.uav.position_m;
        if let Some(lp) = last_pos {
            let p: [f32; 3] = p;
            let lp: [f32; 3] = lp;
            let step = ((p[0] - lp[0]).powi(2) + (p[1] - lp[1]).powi(2)).sqrt();
            assert!(step < 0.2, "moved {step} m in one 50 ms step: teleported");
        }
        last_pos = Some(p);
    }
    assert!(vx[1] < 0.6, "no lag: {:?}", &vx[..5]); // 0.1 s after the command
    let t90 = vx.iter().position(|&v| v >= 0.9 * 1.5).expect("reaches 90%");
    assert!(t90 > 2 && t90 < 40, "rise time {t90} steps");
    let peak = vx.iter().cloned().fold(0.0, f32::max);
    assert!(peak > 1.5 && peak < 1.5 * 1.35, "overshoot: peak {peak}");
    assert!((vx[59] - 1.5).abs() < 0.1, "settles: {}", vx[59]);
    assert!(max_tilt <= 45.5, "tilt limit: {max_tilt}");
}

#[test]
fn bad_input_names_the_field() {
    let mut cfg = SimConfig::default();
    cfg.wind.max_speed_mps = -1.0;
    let err = LandingEnv::new(cfg).err().expect("rejected").to_string();
    assert!(err.contains("wind.max_speed_mps"), "{err}");
    let cfg = SimConfig { control_hz: 30.0, ..SimConfig::default() }; // 200/30 is not whole
    assert!(LandingEnv::new(cfg).err().unwrap().to_string().contains("control_hz"));
    let err =
        SimConfig::from_json(r#"{"reward": {"d_in_m": 0.2, "bogus": 1}}"#).unwrap_err().to_string();
    assert!(err.contains("bogus"), "{err}");
    let err =
        SimConfig::from_json(r#"{"start": {"behind_max_m": 9.0}}"#).unwrap().validate().map(|_| {
            LandingEnv::new(SimConfig::from_json(r#"{"start": {"behind_max_m": 9.0}}"#).unwrap())
                .err()
        });
    assert!(format!("{err:?}").contains("start"), "{err:?}");
    let mut env = LandingEnv::new(SimConfig::default()).unwrap();
    env.reset(1);
    assert_eq!(env.step(Action::new(f32::NAN, 0.0, 0.0)), Err(EnvError::NonFiniteAction("vx_mps")));
}

#[test]
fn step_result_carries_the_gym_record() {
    let mut env = LandingEnv::new(SimConfig::scenario_b()).unwrap();
    let obs = env.reset(4);
    assert!((obs.values[2] - 3.5).abs() < 1e-3, "starts 3.5 m above the LP: {:?}", obs.values);
    assert!(obs.values[0] < 0.0, "starts behind the UGV");
    let r = env.step(Action::default()).unwrap();
    assert!(!r.terminated && !r.truncated);
    assert_eq!(r.info.step_idx, 1);
    assert!((r.info.t_s - 0.05).abs() < 1e-5);
    let json = serde_json::to_value(&r).unwrap();
    for key in ["observation", "reward", "terminated", "truncated", "info"] {
        assert!(json.get(key).is_some(), "{key}");
    }
    assert_eq!(json["info"]["state_hash"].as_str().unwrap().len(), 16);
}
