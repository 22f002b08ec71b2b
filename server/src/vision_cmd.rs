//! `landing-lab vision render`: frames of an episode flown by the PD baseline, as the
//! downward camera sees them, written as PNG with the true box of the LP drawn, so a
//! person can look at what a detector will be trained on.

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use landing_sim::camera::{Camera, Frame, RecordedScene, Visibility};
use landing_sim::{LandingEnv, PdLander, SimConfig};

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
    }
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
