//! `landing-lab vision render`: frames of an episode flown by the PD baseline, as the
//! downward camera sees them, written as PNG with the true box of the LP drawn, so a
//! person can look at what a detector will be trained on. `vision dataset`,
//! `train-detector`, `train-depth` and `eval`: the CNNs' data, training and scores.

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use landing_sim::camera::{Camera, Frame, RecordedScene, Visibility};
use landing_sim::{Controller, LandingEnv, PdLander, SimConfig};
use landing_vision::cnn_detector::{self, CnnDetector, TrainDetectorConfig};
use landing_vision::dataset::{self, DatasetConfig};
use landing_vision::depth_cnn::{self, DepthCnn, OnlineStop, TrainDepthConfig};
use landing_vision::detection::{DepthContext, DepthEstimator, Detector};
use landing_vision::eval;
use landing_vision::geometry::BoxSizeDepth;
use landing_vision::marker::MarkerDetector;
use landing_vision::{VisionConfig, VisionPerception};

use crate::cli::{VisionArgs, VisionWhat};

pub fn run(args: VisionArgs) -> anyhow::Result<()> {
    match args.what {
        VisionWhat::Render { seed, out, frames, config, scale } => {
            let cfg = match config {
                Some(p) => {
                    let text = std::fs::read_to_string(&p)
                        .with_context(|| format!("reading {}", p.display()))?;
                    SimConfig::from_json(&text)
                        .with_context(|| format!("config {}", p.display()))?
                }
                None => SimConfig::scenario_b(),
            };
            if frames == 0 {
                anyhow::bail!("--frames must be at least 1");
            }
            if !(1..=16).contains(&scale) {
                anyhow::bail!("--scale must be within [1, 16], got {scale}");
            }
            render(&cfg, seed, frames, scale, &out)
        }
        VisionWhat::Dataset { seed, frames, out } => dataset(seed, frames, &out),
        VisionWhat::TrainDetector { seed, frames, steps, batch, out } => {
            check_counts(frames, steps, batch)?;
            let samples = samples(seed, frames)?;
            let cfg = TrainDetectorConfig { seed, steps, batch, ..Default::default() };
            let bytes = cnn_detector::train(&samples, &cfg, |step, loss| {
                println!("step {step:>5}: loss {loss:.4}");
            })?;
            let d = CnnDetector::from_checkpoint(&bytes)?;
            write_checkpoint(&out, &bytes, d.header().train_s)
        }
        VisionWhat::TrainDepth { seed, online: true, episodes, out, .. } => {
            train_depth_online(seed, episodes, &out)
        }
        VisionWhat::TrainDepth { seed, frames, steps, batch, out, .. } => {
            check_counts(frames, steps, batch)?;
            let samples = samples(seed, frames)?;
            let cfg = TrainDepthConfig { seed, steps, batch };
            let start = std::time::Instant::now();
            let bytes = depth_cnn::train(&samples, &cfg, |step, loss| {
                println!("step {step:>5}: Huber loss (running mean) {loss:.4}");
            })?;
            DepthCnn::from_checkpoint(&bytes)?;
            write_checkpoint(&out, &bytes, start.elapsed().as_secs_f32())
        }
        VisionWhat::Eval { detector, depth, seed, frames } => eval(detector, depth, seed, frames),
    }
}

/// IV-A's online training: the depth net learns from each frame of PD-flown episodes
/// against the true height until its error stays small (`VisionConfig`'s defaults).
fn train_depth_online(seed: u64, episodes: u64, out: &Path) -> anyhow::Result<()> {
    let start = std::time::Instant::now();
    let sim = SimConfig::scenario_b();
    let vision = landing_vision::VisionConfig::default();
    let stop = OnlineStop { error_m: vision.depth_stop_error_m, streak: vision.depth_stop_streak };
    let camera = Camera::new(&sim)?;
    let mut env = LandingEnv::new(sim.clone())?;
    let mut pd = PdLander::for_env(&env);
    let mut detector = CnnDetector::default_model()?;
    let mut depth = DepthCnn::online(seed, stop);
    let mut n_frames = 0;
    let mut episode = 0;
    while episode < episodes && depth.is_learning() {
        let ep_seed = seed.wrapping_mul(1_000_003).wrapping_add(episode);
        for s in landing_sim::camera::record_scenes(&mut env, &mut pd, ep_seed) {
            let frame = camera.render(&s.scene, ep_seed, s.step_idx);
            let Some(d) = detector.detect(&frame) else { continue };
            let ctx = DepthContext {
                camera: &camera,
                uav_rotation_xyzw: s.scene.uav_rotation_xyzw,
                lp_turn_rad: None,
            };
            depth.estimate_m(&frame, &d, &ctx);
            depth.learn(s.height_above_lp_m);
            n_frames += 1;
            if !depth.is_learning() {
                break;
            }
        }
        episode += 1;
        println!("episode {episode}: {n_frames} frames, {} updates", depth.online_steps());
    }
    let train_s = start.elapsed().as_secs_f32();
    println!(
        "{} after {n_frames} frames of {episode} episodes ({} updates)",
        if depth.is_learning() { "still learning" } else { "frozen" },
        depth.online_steps()
    );
    let bytes = depth.to_checkpoint(seed, depth.online_steps(), n_frames, train_s);
    write_checkpoint(out, &bytes, train_s)
}

fn check_counts(frames: usize, steps: usize, batch: usize) -> anyhow::Result<()> {
    if frames == 0 || steps == 0 || !(1..=1024).contains(&batch) {
        anyhow::bail!("--frames and --steps must be at least 1 and --batch within [1, 1024]");
    }
    Ok(())
}

/// The frames of the default camera (scenario B's) drawn from `seed`.
fn samples(seed: u64, n_frames: usize) -> anyhow::Result<Vec<dataset::Sample>> {
    let start = std::time::Instant::now();
    let cfg = DatasetConfig { n_frames, ..Default::default() };
    let s = dataset::generate(&SimConfig::scenario_b(), &cfg, seed)?;
    println!(
        "{n_frames} frames from seed {seed} rendered in {:.1} s",
        start.elapsed().as_secs_f32()
    );
    Ok(s)
}

fn write_checkpoint(out: &Path, bytes: &[u8], train_s: f32) -> anyhow::Result<()> {
    std::fs::write(out, bytes).with_context(|| format!("writing {}", out.display()))?;
    println!("{} ({} bytes), trained in {train_s:.1} s", out.display(), bytes.len());
    Ok(())
}

fn read_file(p: &Path) -> anyhow::Result<Vec<u8>> {
    std::fs::read(p).with_context(|| format!("reading {}", p.display()))
}

fn eval(
    detector: Option<PathBuf>,
    depth: Option<PathBuf>,
    seed: u64,
    n_frames: usize,
) -> anyhow::Result<()> {
    if n_frames == 0 {
        anyhow::bail!("--frames must be at least 1");
    }
    let mut det = match &detector {
        Some(p) => CnnDetector::from_checkpoint(&read_file(p)?)
            .with_context(|| format!("detector {}", p.display()))?,
        None => CnnDetector::default_model()?,
    };
    let dep_bytes = match &depth {
        Some(p) => read_file(p)?,
        None => depth_cnn::DEFAULT_CHECKPOINT.to_vec(),
    };
    let mut dep = DepthCnn::from_checkpoint(&dep_bytes).with_context(|| {
        format!("depth {}", depth.as_ref().map_or("(shipped)".into(), |p| p.display().to_string()))
    })?;
    let sim = SimConfig::scenario_b();
    let camera = Camera::new(&sim)?;
    let samples = samples(seed, n_frames)?;
    println!(
        "detector trained {} steps on {} frames in {:.1} s",
        det.header().steps,
        det.header().n_frames,
        det.header().train_s
    );
    let cnn = eval::evaluate(&camera, &samples, &mut det, Some(&mut dep));
    print!("{}", eval::table("cnn detector + cnn depth", &cnn));
    let cnn_box = eval::evaluate(&camera, &samples, &mut det, Some(&mut BoxSizeDepth));
    print!("{}", eval::table("cnn detector + box-size depth", &cnn_box));
    let mut marker = MarkerDetector::new();
    let m = eval::evaluate(&camera, &samples, &mut marker, Some(&mut BoxSizeDepth));
    print!("{}", eval::table("marker detector + box-size depth (baseline)", &m));
    let m_cnn = eval::evaluate(&camera, &samples, &mut marker, Some(&mut dep));
    print!("{}", eval::table("marker detector + cnn depth", &m_cnn));
    // The same nets' forward passes in burn, for comparison with the plain loops above.
    let start = std::time::Instant::now();
    for s in &samples {
        det.grid_burn(&s.frame);
    }
    let det_us = 1e6 * start.elapsed().as_secs_f64() / samples.len() as f64;
    let boxed: Vec<_> = samples.iter().filter_map(|s| Some((s, s.frame.label.box_px?))).collect();
    let start = std::time::Instant::now();
    for (s, b) in &boxed {
        dep.estimate_box_burn_m(&s.frame, b);
    }
    let dep_us = 1e6 * start.elapsed().as_secs_f64() / boxed.len().max(1) as f64;
    println!(
        "the same forward passes in burn: detector {det_us:.0} us/frame, depth {dep_us:.0} us/box"
    );
    println!("in the loop: the PD baseline flying on the vision estimates, 0.5 m/s, seeds 0-9");
    let stages: [Stages; 3] = [
        ("marker + box-size", Box::new(MarkerDetector::new()), Box::new(BoxSizeDepth)),
        ("cnn + cnn", Box::new(det), Box::new(dep)),
        (
            "marker + cnn depth",
            Box::new(MarkerDetector::new()),
            Box::new(DepthCnn::from_checkpoint(&dep_bytes)?),
        ),
    ];
    for (name, detector, depth) in stages {
        in_loop(name, detector, depth)?;
    }
    Ok(())
}

/// A named detector and depth estimator to fly on.
type Stages = (&'static str, Box<dyn Detector>, Box<dyn DepthEstimator>);

/// Flies the PD baseline on a `VisionPerception` with the given stages and prints the
/// landing rate and the estimate's errors against the truth.
fn in_loop(
    name: &str,
    detector: Box<dyn Detector>,
    depth: Box<dyn DepthEstimator>,
) -> anyhow::Result<()> {
    let sim = SimConfig::test_speed(0.5);
    let camera = Camera::new(&sim)?;
    let p = VisionPerception::with_stages(VisionConfig::default(), camera, detector, depth);
    let mut env = LandingEnv::with_perception(sim, Box::new(p))?;
    let mut pd = PdLander::for_env(&env);
    let (mut landed, mut n, mut xy_err_m, mut z_err_m) = (0, 0usize, 0.0f64, 0.0f64);
    let episodes = 10;
    let start = std::time::Instant::now();
    for seed in 0..episodes {
        pd.reset();
        let mut obs = env.reset(seed);
        loop {
            let r = env.step(pd.act(&obs))?;
            let (o, t) = (r.observation.values, r.info.truth);
            n += 1;
            xy_err_m += (o[0] - t.dx_m).hypot(o[1] - t.dy_m) as f64;
            z_err_m += (o[2] - t.dz_m).abs() as f64;
            if r.terminated || r.truncated {
                landed += usize::from(r.info.outcome == Some(landing_sim::env::Outcome::Landed));
                break;
            }
            obs = r.observation;
        }
    }
    println!(
        "  {name:<20} landed {landed}/{episodes}, position error {:.3} m, height error {:.3} m, {:.0} us per step ({n} steps)",
        xy_err_m / n as f64,
        z_err_m / n as f64,
        1e6 * start.elapsed().as_secs_f64() / n as f64,
    );
    Ok(())
}

/// The frames of a data set as grey PNG files, with their labels and heights.
fn dataset(seed: u64, n_frames: usize, out: &Path) -> anyhow::Result<()> {
    if n_frames == 0 {
        anyhow::bail!("--frames must be at least 1");
    }
    let samples = samples(seed, n_frames)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut labels = Vec::with_capacity(samples.len());
    for (i, s) in samples.iter().enumerate() {
        let name = format!("frame_{i:05}.png");
        let path = out.join(&name);
        let file =
            std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        let mut encoder =
            png::Encoder::new(BufWriter::new(file), s.frame.width_px, s.frame.height_px);
        encoder.set_color(png::ColorType::Grayscale);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&s.frame.pixels)?;
        writer.finish()?;
        labels.push(serde_json::json!({
            "file": name,
            "height_above_lp_m": s.height_m,
            "gain": s.frame.gain,
            "label": s.frame.label,
        }));
    }
    let labels_path = out.join("labels.json");
    std::fs::write(&labels_path, serde_json::to_string_pretty(&labels)? + "\n")
        .with_context(|| format!("writing {}", labels_path.display()))?;
    println!("{} frames and {}", samples.len(), labels_path.display());
    Ok(())
}

/// Picks `n` scenes whose heights are spread evenly from the highest to the lowest.
fn spread_by_height(scenes: &[RecordedScene], n: usize) -> Vec<RecordedScene> {
    let hi = scenes.iter().map(|s| s.height_above_lp_m).fold(f32::NEG_INFINITY, f32::max);
    let lo = scenes.iter().map(|s| s.height_above_lp_m).fold(f32::INFINITY, f32::min);
    let mut picked: Vec<RecordedScene> = Vec::with_capacity(n);
    for k in 0..n {
        let want = if n == 1 { hi } else { hi - (hi - lo) * k as f32 / (n - 1) as f32 };
        let best = scenes
            .iter()
            .filter(|s| picked.iter().all(|p| p.step_idx != s.step_idx))
            .min_by(|a, b| {
                (a.height_above_lp_m - want).abs().total_cmp(&(b.height_above_lp_m - want).abs())
            });
        if let Some(s) = best {
            picked.push(*s);
        }
    }
    picked.sort_by_key(|s| s.step_idx);
    picked
}

fn render(
    cfg: &SimConfig,
    seed: u64,
    n_frames: usize,
    scale: u32,
    out: &Path,
) -> anyhow::Result<()> {
    let camera = Camera::new(cfg)?;
    let mut env = LandingEnv::new(cfg.clone())?;
    let mut pd = PdLander::for_env(&env);
    let scenes = landing_sim::camera::record_scenes(&mut env, &mut pd, seed);
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut labels = Vec::new();
    for s in spread_by_height(&scenes, n_frames) {
        let frame = camera.render(&s.scene, seed, s.step_idx);
        let name = format!("frame_{:04}.png", s.step_idx);
        let path: PathBuf = out.join(&name);
        write_png(&frame, scale, &path)?;
        println!(
            "{}: step {:>3}, {:.2} m above the LP, LP {:?}, box {}",
            path.display(),
            s.step_idx,
            s.height_above_lp_m,
            frame.label.visibility,
            frame.label.box_px.map_or("-".into(), |b| format!(
                "[{:.1}, {:.1}] - [{:.1}, {:.1}] px",
                b.x_min_px, b.y_min_px, b.x_max_px, b.y_max_px
            )),
        );
        labels.push(serde_json::json!({
            "file": name,
            "step_idx": s.step_idx,
            "height_above_lp_m": s.height_above_lp_m,
            "gain": frame.gain,
            "label": frame.label,
            "hash": frame.hash_hex(),
        }));
    }
    let labels_path = out.join("labels.json");
    std::fs::write(&labels_path, serde_json::to_string_pretty(&labels)? + "\n")
        .with_context(|| format!("writing {}", labels_path.display()))?;
    println!(
        "{} frames of {}x{} px (drawn {scale}x) and {}",
        labels.len(),
        camera.config().image_width_px,
        camera.config().image_height_px,
        labels_path.display()
    );
    Ok(())
}

/// The frame in RGB, each pixel drawn as a `scale` x `scale` square, with the true box's
/// outline (red when the whole LP is in view, yellow when clipped) and the projected LP
/// centre (a green cross).
fn annotated_rgb(frame: &Frame, scale: u32) -> (u32, u32, Vec<u8>) {
    let (w, h) = (frame.width_px * scale, frame.height_px * scale);
    let mut rgb = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h {
        for x in 0..w {
            let g = frame.pixel(x / scale, y / scale);
            rgb.extend_from_slice(&[g, g, g]);
        }
    }
    let mut put = |x: i64, y: i64, c: [u8; 3]| {
        if (0..w as i64).contains(&x) && (0..h as i64).contains(&y) {
            let i = 3 * (y as usize * w as usize + x as usize);
            rgb[i..i + 3].copy_from_slice(&c);
        }
    };
    let s = scale as f32;
    if let Some(b) = frame.label.box_px {
        let colour =
            if frame.label.visibility == Visibility::Full { [255, 0, 0] } else { [255, 220, 0] };
        let (x0, y0) = ((b.x_min_px * s) as i64, (b.y_min_px * s) as i64);
        let (x1, y1) = (((b.x_max_px * s).ceil() as i64 - 1), ((b.y_max_px * s).ceil() as i64 - 1));
        for x in x0..=x1 {
            put(x, y0, colour);
            put(x, y1, colour);
        }
        for y in y0..=y1 {
            put(x0, y, colour);
            put(x1, y, colour);
        }
    }
    if let Some([cx, cy]) = frame.label.center_px {
        let (cx, cy) = ((cx * s) as i64, (cy * s) as i64);
        for d in -3..=3 {
            put(cx + d, cy, [0, 255, 0]);
            put(cx, cy + d, [0, 255, 0]);
        }
    }
    (w, h, rgb)
}

fn write_png(frame: &Frame, scale: u32, path: &Path) -> anyhow::Result<()> {
    let (w, h, rgb) = annotated_rgb(frame, scale);
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&rgb)?;
    writer.finish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_spread_from_high_to_low() {
        let scenes: Vec<RecordedScene> = (0..50)
            .map(|i| RecordedScene {
                step_idx: i,
                height_above_lp_m: 3.5 - 0.07 * i as f32,
                scene: Default::default(),
            })
            .collect();
        let picked = spread_by_height(&scenes, 4);
        let steps: Vec<u32> = picked.iter().map(|s| s.step_idx).collect();
        assert_eq!(steps, [0, 16, 33, 49]);
        assert_eq!(spread_by_height(&scenes[..2], 5).len(), 2);
    }
}
