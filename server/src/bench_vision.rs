//! `landing-lab bench vision`: what the downward camera's frames cost on one core, at
//! the default resolution and at the paper's 640x480. Printed, never asserted.

use std::time::Instant;

use landing_sim::camera::{Camera, RecordedScene};
use landing_sim::{LandingEnv, PdLander, SimConfig};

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
    println!("reference: pybullet TinyRenderer, 0.70 ms/frame at 64x48 and 70 ms at 640x480 on one core (shared/design/vision-anchors.md); budget of the whole vision pipeline: 0.5 ms/frame");
    Ok(())
}
