//! The golden episode and frames whose hashes must be identical natively and in wasm32.
//! The episode exercises scenario B with wind (paper ending) and a contact-ending landing.

use crate::baseline::PdLander;
use crate::camera::{Camera, SceneState};
use crate::config::{Ending, SimConfig};
use crate::env::LandingEnv;
use crate::evaluate::run_episode;
use crate::fmath;
use crate::hash::StateHasher;

/// Hex hash over two full baseline episodes from `seed`.
pub fn golden_episode_hash(seed: u64) -> String {
    let mut h = StateHasher::default();
    let configs = [
        SimConfig::scenario_b(),
        SimConfig { ending: Ending::Contact, ..SimConfig::test_speed(0.5) },
    ];
    for cfg in configs {
        let mut env = LandingEnv::new(cfg).expect("default configs are valid");
        let mut pd = PdLander::for_env(&env);
        let ep = run_episode(&mut env, &mut pd, seed, false);
        for b in ep.final_state_hash.to_string().bytes() {
            h.write_u32(b as u32);
        }
        h.write_u32(ep.steps);
    }
    h.hex()
}

/// Hex hash over three frames: the start of a scenario B episode from `seed` (default
/// camera, noise and exposure on), a low, rolled and pitched view of the LP with motion
/// blur, and the same at 640x480 (the paper's camera), so that every path of the renderer
/// is in it.
pub fn golden_frame_hash(seed: u64) -> String {
    let mut h = StateHasher::default();
    let cfg = SimConfig::scenario_b();
    let mut env = LandingEnv::new(cfg.clone()).expect("default configs are valid");
    env.reset(seed);
    let start = SceneState::from_info(&env.info());
    Camera::new(&cfg).expect("default camera is valid").render(&start, seed, 0).write_hash(&mut h);

    let (roll, pitch) = (0.12f32, -0.08f32);
    let (sr, cr) = (fmath::sin(0.5 * roll), fmath::cos(0.5 * roll));
    let (sp, cp) = (fmath::sin(0.5 * pitch), fmath::cos(0.5 * pitch));
    // q = q_pitch(y) * q_roll(x)
    let low = SceneState {
        uav_position_m: [0.15, -0.1, cfg.ugv.lp_top_z_m() + 0.9],
        uav_rotation_xyzw: [cp * sr, sp * cr, -sp * sr, cp * cr],
        uav_velocity_mps: [0.6, 0.2, -0.4],
        ugv_position_m: [0.05, 0.02],
        ugv_yaw_rad: 0.3,
        ugv_velocity_mps: [0.5, 0.15],
    };
    let mut blurred = cfg.clone();
    blurred.camera.motion_blur_samples = 4;
    blurred.camera.exposure_s = 0.04;
    Camera::new(&blurred).expect("valid camera").render(&low, seed, 1).write_hash(&mut h);
    blurred.camera.image_width_px = 640;
    blurred.camera.image_height_px = 480;
    Camera::new(&blurred).expect("valid camera").render(&low, seed, 2).write_hash(&mut h);
    h.hex()
}
