//! `landing-lab bench vision`: what the downward camera's frames cost on one core, at
//! the default resolution and at the paper's 640x480. Printed, never asserted.

use std::time::Instant;

use landing_sim::camera::{Camera, RecordedScene, SceneState};
use landing_sim::perception::Perception;
use landing_sim::{Controller, LandingEnv, PdLander, SimConfig, StepInfo};
use landing_vision::detection::DepthContext;
use landing_vision::{VisionConfig, VisionPerception};

/// The scenes of a few baseline episodes: the altitudes and poses training sees.
fn scenes() -> anyhow::Result<Vec<RecordedScene>> {
    let cfg = SimConfig::scenario_b();
    let mut env = LandingEnv::new(cfg)?;
    let mut pd = PdLander::for_env(&env);
    let mut all = Vec::new();
    for seed in 0..3 {
        all.extend(landing_sim::camera::record_scenes(&mut env, &mut pd, seed));
    }
    Ok(all)
}

/// Milliseconds per frame rendered (with its label) into a reused buffer.
fn time_render(camera: &Camera, scenes: &[RecordedScene], n_frames: usize) -> f64 {
    let mut frame = camera.render(&scenes[0].scene, 0, 0);
    let start = Instant::now();
    let mut checksum = 0u64;
    for i in 0..n_frames {
        let s = &scenes[i % scenes.len()];
        camera.render_into(&s.scene, 0, i as u32, &mut frame);
        checksum = checksum.wrapping_add(frame.pixels[frame.pixels.len() / 2] as u64);
    }
    let ms = 1e3 * start.elapsed().as_secs_f64() / n_frames as f64;
    std::hint::black_box(checksum);
    ms
}

/// The poses of a few baseline episodes, step by step, as the perception receives them.
fn step_infos() -> anyhow::Result<Vec<StepInfo>> {
    let mut env = LandingEnv::new(SimConfig::scenario_b())?;
    let mut pd = PdLander::for_env(&env);
    let mut infos = Vec::new();
    for seed in 0..3 {
        pd.reset();
        let mut obs = env.reset(seed);
        infos.push(env.info());
        while let Ok(r) = env.step(pd.act(&obs)) {
            infos.push(r.info.clone());
            obs = r.observation;
            if r.terminated || r.truncated {
                break;
            }
        }
    }
    Ok(infos)
}

/// The whole vision pipeline per frame (render, detect, depth, back-projection and
/// velocity), and each stage's share, for every detector and depth estimator.
fn pipeline(n_frames: usize) -> anyhow::Result<()> {
    let infos = step_infos()?;
    let sim = SimConfig::scenario_b();
    let reward = sim.reward.clone();
    println!(
        "vision pipeline at the default resolution, {} steps of 3 baseline episodes:",
        infos.len()
    );
    for cfg in vision_configs() {
        let mut whole = VisionPerception::new(&sim, &cfg)?;
        let camera = Camera::new(&sim)?;
        let mut detector = landing_vision::pipeline::build_detector(&cfg)?;
        let mut depth = landing_vision::pipeline::build_depth(&cfg)?;
        let mut frame = camera.render(&SceneState::from_info(&infos[0]), 0, 0);
        let n = n_frames.max(infos.len());
        // Blocks of the whole pipeline and of its stages alternate, so that the machine's
        // drifting speed weighs on both alike.
        let (mut total_s, mut render_s, mut detect_s, mut depth_s) = (0.0, 0.0, 0.0, 0.0);
        const BLOCK: usize = 100;
        for block in 0..n.div_ceil(BLOCK) {
            let range = block * BLOCK..((block + 1) * BLOCK).min(n);
            let t = Instant::now();
            for i in range.clone() {
                if i % infos.len() == 0 {
                    whole.reset(0);
                }
                std::hint::black_box(whole.observe(&infos[i % infos.len()], &reward));
            }
            total_s += t.elapsed().as_secs_f64();
            for i in range {
                let info = &infos[i % infos.len()];
                let t0 = Instant::now();
                camera.render_into(&SceneState::from_info(info), 0, info.step_idx, &mut frame);
                let t1 = Instant::now();
                let d = detector.detect(&frame);
                let t2 = Instant::now();
                if let Some(d) = &d {
                    let ctx = DepthContext {
                        camera: &camera,
                        uav_rotation_xyzw: info.uav.rotation_xyzw,
                        lp_turn_rad: None,
                    };
                    std::hint::black_box(depth.estimate_m(&frame, d, &ctx));
                }
                let t3 = Instant::now();
                render_s += (t1 - t0).as_secs_f64();
                detect_s += (t2 - t1).as_secs_f64();
                depth_s += (t3 - t2).as_secs_f64();
            }
        }
        let ms = |x: f64| 1e3 * x / n as f64;
        let (total_ms, render_ms, detect_ms, depth_ms) =
            (ms(total_s), ms(render_s), ms(detect_s), ms(depth_s));
        let rest_ms = (total_ms - render_ms - detect_ms - depth_ms).max(0.0);
        let share = |x: f64| 100.0 * x / total_ms;
        println!(
            "{:>32}: {total_ms:>8.4} ms/frame: render {render_ms:.4} ({:.0} %), detect {detect_ms:.4} ({:.0} %), depth {depth_ms:.4} ({:.0} %), back-projection and velocity {rest_ms:.4} ({:.0} %)",
            format!("{} + {} + {}", detector.name(), depth.name(), serde_json::to_value(cfg.velocity)?.as_str().unwrap_or("?")),
            share(render_ms),
            share(detect_ms),
            share(depth_ms),
            share(rest_ms),
        );
    }
    Ok(())
}

/// Every detector and depth estimator the pipeline offers, with the default velocity
/// estimator, and the other velocity estimator once.
fn vision_configs() -> Vec<VisionConfig> {
    use landing_vision::{DepthKind, DetectorKind, VelocityKind};
    let (detectors, depths) = (DetectorKind::ALL, DepthKind::ALL);
    let mut out = Vec::new();
    for &detector in detectors {
        for &depth in depths {
            out.push(VisionConfig { detector, depth, ..VisionConfig::default() });
        }
    }
    out.push(VisionConfig { velocity: VelocityKind::Difference, ..VisionConfig::default() });
    out
}

pub fn run(frames: u32) -> anyhow::Result<()> {
    if cfg!(debug_assertions) {
        eprintln!("warning: debug build; run `cargo run --release -p landing-lab -- bench vision` for real figures");
    }
    let scenes = scenes()?;
    println!(
        "landing-lab bench vision: camera frames rendered on one thread over {} scenes of 3 baseline episodes (scenario B)",
        scenes.len()
    );
    let base = SimConfig::scenario_b();
    let mut rows: Vec<(String, SimConfig, u32)> = Vec::new();
    let mut add = |name: &str, edit: &dyn Fn(&mut SimConfig), n: u32| {
        let mut cfg = base.clone();
        edit(&mut cfg);
        rows.push((name.to_string(), cfg, n));
    };
    let size = |w: u32, h: u32| {
        move |c: &mut SimConfig| (c.camera.image_width_px, c.camera.image_height_px) = (w, h)
    };
    add("default (80x60, noise on)", &|_| {}, frames);
    add("80x60, no noise", &|c| c.camera.noise_std = 0.0, frames);
    add("80x60, motion blur 4 samples", &|c| c.camera.motion_blur_samples = 4, frames / 4);
    add("160x120", &size(160, 120), frames / 4);
    add("640x480 (the paper's)", &size(640, 480), (frames / 64).max(20));
    for (name, cfg, n) in rows {
        let camera = Camera::new(&cfg)?;
        let n = n.max(20) as usize;
        let ms = time_render(&camera, &scenes, n);
        let px = (cfg.camera.image_width_px * cfg.camera.image_height_px) as f64;
        println!(
            "{name:>32}: {ms:>8.4} ms/frame ({:>6.1} ns/pixel, {:>8.0} frames/s) over {n} frames",
            1e6 * ms / px,
            1e3 / ms
        );
    }
    let label_camera = Camera::new(&base)?;
    let start = Instant::now();
    let n = frames.max(1000) as usize;
    let mut visible = 0;
    for i in 0..n {
        visible += label_camera.label(&scenes[i % scenes.len()].scene).box_px.is_some() as u32;
    }
    println!(
        "{:>32}: {:>8.4} ms/frame ({visible} of {n} with the LP in view)",
        "label alone",
        1e3 * start.elapsed().as_secs_f64() / n as f64
    );
    pipeline(frames as usize)?;
    println!("reference: pybullet TinyRenderer, 0.70 ms/frame at 64x48 and 70 ms at 640x480 on one core (shared/design/vision-anchors.md); budget of the whole vision pipeline: 0.5 ms/frame");
    Ok(())
}
