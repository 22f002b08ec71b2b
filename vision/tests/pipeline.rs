//! The vision pipeline in the loop: what it estimates against the truth, what the PD
//! baseline achieves flying on it, the golden episode, and bad input.

use landing_sim::evaluate::{evaluate, EvalSettings, TestConditions};
use landing_sim::{Controller, LandingEnv, PdLander, SimConfig};
use landing_vision::golden::golden_vision_episode_hash;
use landing_vision::{VelocityKind, VisionConfig, VisionMaker, VisionPerception};

/// Estimate errors over PD episodes at `speed_mps`.
struct Errors {
    /// Above 1 m, where the whole LP is in view: position (m), height (m), LP velocity (m/s).
    above: [f64; 3],
    /// Between 0.2 and 1 m, where the LP is cut by the image or fills it: the position's.
    below_position_m: f64,
    /// Between 0.2 and 0.4 m, the last steps before the landing: the position's.
    closest_position_m: f64,
    /// The share of the steps below 1 m whose D_t warns (-1) while the UAV is within d_in
    /// of the LP's centre.
    below_false_warnings: f64,
}

fn errors(speed_mps: f32, velocity: VelocityKind) -> Errors {
    let sim = SimConfig::test_speed(speed_mps);
    let d_in_m = sim.reward.d_in_m;
    let cfg = VisionConfig { velocity, ..VisionConfig::default() };
    let p = VisionPerception::new(&sim, &cfg).unwrap();
    let mut env = LandingEnv::with_perception(sim, Box::new(p)).unwrap();
    let mut pd = PdLander::for_env(&env);
    let (mut n, mut pos, mut height, mut vel) = (0.0, 0.0, 0.0, 0.0);
    let (mut n_below, mut pos_below, mut false_warnings) = (0.0, 0.0, 0.0);
    let (mut n_closest, mut pos_closest) = (0.0, 0.0);
    for seed in 0..4 {
        pd.reset();
        let mut obs = env.reset(seed);
        loop {
            let r = env.step(pd.act(&obs)).unwrap();
            let (t, o) = (r.info.truth, r.observation);
            let position_error = f64::from((o.values[0] - t.dx_m).hypot(o.values[1] - t.dy_m));
            if t.dz_m > 1.0 {
                n += 1.0;
                pos += position_error;
                height += f64::from((o.values[2] - t.dz_m).abs());
                let [vx, vy] = t.lp_velocity_mps;
                vel += f64::from((o.lp_velocity_mps[0] - vx).hypot(o.lp_velocity_mps[1] - vy));
            } else if t.dz_m > 0.2 {
                n_below += 1.0;
                pos_below += position_error;
                if t.dz_m < 0.4 {
                    n_closest += 1.0;
                    pos_closest += position_error;
                }
                if o.values[5] < -0.5 && t.dx_m.hypot(t.dy_m) <= d_in_m {
                    false_warnings += 1.0;
                }
            }
            obs = r.observation;
            if r.terminated || r.truncated {
                break;
            }
        }
    }
    Errors {
        above: [pos / n, height / n, vel / n],
        below_position_m: pos_below / n_below,
        closest_position_m: pos_closest / n_closest,
        below_false_warnings: false_warnings / n_below,
    }
}

#[test]
fn estimates_follow_the_truth_while_the_lp_is_in_view() {
    for velocity in [VelocityKind::Kalman, VelocityKind::Difference] {
        for speed in [0.0, 1.0] {
            let [pos, height, vel] = errors(speed, velocity).above;
            assert!(pos < 0.06, "{velocity:?} {speed} m/s: position error {pos} m");
            assert!(height < 0.15, "{velocity:?} {speed} m/s: height error {height} m");
            assert!(vel < 0.25, "{velocity:?} {speed} m/s: LP velocity error {vel} m/s");
        }
    }
}

/// Below 1 m the LP is cut by the image's edges or fills it: the position is still
/// measured (from the marker, the uncut side, or the interval an LP filling the image
/// allows), and D_t does not warn over the LP. Before those were measured, the position
/// drifted 0.3-0.7 m off at 0.5 m/s and D_t warned on a third of these steps.
#[test]
fn estimates_hold_close_to_the_lp_where_it_fills_the_image() {
    for speed in [0.0, 0.5] {
        let e = errors(speed, VelocityKind::Kalman);
        assert!(e.below_position_m < 0.1, "{speed} m/s: position error {} m", e.below_position_m);
        assert!(
            e.below_false_warnings < 0.05,
            "{speed} m/s: D_t warned over the LP on {:.0} % of the steps",
            100.0 * e.below_false_warnings
        );
    }
}

/// In the last 0.2 m before the landing even the LP's shorter side spans the image, and
/// the marker's black splits the white in parts whose edges are not the LP's: the track
/// goes on from its velocity there instead of measuring them. Measuring them, the estimate
/// was 4.0 / 6.9 / 8.8 cm off on these steps under the PD (0.9 / 3.6 / 1.0 cm since), and
/// 14 cm under a learned policy, which landed off-centre for it.
#[test]
fn the_marker_splitting_the_white_does_not_throw_the_last_steps_off() {
    let closest: Vec<f64> =
        [0.0, 0.5, 1.0].map(|speed| errors(speed, VelocityKind::Kalman).closest_position_m).into();
    eprintln!("position error 0.2-0.4 m above the LP at 0, 0.5, 1.0 m/s: {closest:.4?} m");
    let mean = closest.iter().sum::<f64>() / closest.len() as f64;
    assert!(mean < 0.03 && closest.iter().all(|&e| e < 0.05), "{closest:?}");
}

#[test]
fn the_pd_baseline_lands_on_vision_estimates() {
    let report = evaluate(
        &SimConfig::default(),
        &mut PdLander::default(),
        "pd",
        &EvalSettings { conditions: TestConditions::Speeds(vec![0.5]), trials: 20, seed: 3 },
        &VisionMaker::default(),
    )
    .unwrap();
    assert_eq!(report.perception, landing_sim::perception::PerceptionMode::Vision);
    let s = &report.speeds[0];
    assert!(s.success_rate >= 0.85, "{s:?}");
}

#[test]
fn the_golden_vision_episode_hash_is_stable() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/golden/vision_hash.json"
    ))
    .unwrap();
    let golden: serde_json::Value = serde_json::from_str(&text).unwrap();
    let seed = golden["seed"].as_u64().unwrap();
    assert_eq!(
        golden_vision_episode_hash(seed),
        golden["hash"].as_str().unwrap(),
        "native golden vision hash changed: if intended, update tests/golden/vision_hash.json"
    );
}

#[test]
fn bad_vision_settings_name_their_field() {
    let sim = SimConfig::default();
    let bad = VisionConfig { velocity_window_frames: 0, ..VisionConfig::default() };
    let e = VisionPerception::new(&sim, &bad).err().unwrap();
    assert_eq!(e.field, "vision.velocity_window_frames");
    let bad = VisionConfig { center_std_px: f32::NAN, ..VisionConfig::default() };
    assert_eq!(VisionPerception::new(&sim, &bad).err().unwrap().field, "vision.center_std_px");
    let mut zero = SimConfig::default();
    zero.camera.image_width_px = 0;
    let e = VisionPerception::new(&zero, &VisionConfig::default()).err().unwrap();
    assert!(e.field.starts_with("camera."), "{e:?}");
    // A camera too narrow to see the LP from the start position.
    let mut narrow = SimConfig::default();
    narrow.camera.fov_deg = 20.0;
    let maker = VisionMaker::default();
    let e = landing_sim::perception::MakePerception::make(&maker, &narrow)
        .and_then(|p| LandingEnv::with_perception(narrow.clone(), p).map(|_| ()))
        .err()
        .unwrap();
    assert_eq!(e.field, "start", "{e:?}");
}
