use landing_sim::*;
use landing_vision::*;
fn main() {
    let sim = SimConfig::test_speed(0.0);
    let p = VisionPerception::new(&sim, &VisionConfig::default()).unwrap();
    let mut env = LandingEnv::with_perception(sim.clone(), Box::new(p)).unwrap();
    let mut pd = PdLander::default();
    pd.reset();
    let mut obs = env.reset(0);
    loop {
        let r = env.step(pd.act(&obs)).unwrap();
        let t = r.info.truth;
        let o = r.observation.values;
        let s = env.perception_snapshot().unwrap();
        if t.dz_m < 1.2 {
            println!("{} dz {:.2}/{:.2} dx {:.3}/{:.3} dy {:.3}/{:.3} lpv {:.2},{:.2} box {:?} lbl {:?} lost {}", r.info.step_idx, t.dz_m, o[2], t.dx_m, o[0], t.dy_m, o[1], r.observation.lp_velocity_mps[0], r.observation.lp_velocity_mps[1], s.detection_px.map(|b| (b.x_min_px, b.y_min_px, b.x_max_px, b.y_max_px)), s.frame.label.center_px.map(|c| (c[0].round(), c[1].round())), s.track_lost);
        }
        obs = r.observation;
        if r.terminated || r.truncated {
            println!("{:?}", r.info.outcome);
            break;
        }
    }
}
