//! Training and test frames rendered and labelled by the simulator's own camera: scenes
//! drawn directly as `SceneState`s from a seed, at heights of 0.2-4 m above the LP, with
//! random attitude tilts and yaws, the LP anywhere from the image centre to partly out of
//! view, and a share of frames without the LP at all. The same seed gives the same frames.

use landing_sim::camera::{Camera, Frame, SceneState, Visibility};
use landing_sim::rng::{derive_seed, SimRng};
use landing_sim::SimConfig;

/// Salt of the scene stream (separates it from every other use of a seed).
const SCENE_SALT: u64 = 0x7363_656e; // "scen"

/// The altitude bands results are reported in (height of the UAV's centre above the LP's
/// top, metres): the frames are drawn evenly across them.
pub const HEIGHT_BANDS_M: [(f32, f32); 3] = [(0.2, 1.0), (1.0, 2.0), (2.0, 4.0)];

/// What frames to draw.
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetConfig {
    pub n_frames: usize,
    /// Share of frames in which the LP is nowhere in view.
    pub no_lp_fraction: f32,
    /// Roll and pitch are drawn uniformly in +-this.
    pub max_tilt_rad: f32,
    /// The LP's centre is placed up to this many half-footprints from the point below
    /// the camera: beyond 1, part of it (or all) leaves the image.
    pub max_offset_footprints: f32,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self { n_frames: 2000, no_lp_fraction: 0.15, max_tilt_rad: 0.3, max_offset_footprints: 1.2 }
    }
}

/// One frame and the truth it was rendered from.
#[derive(Clone, Debug)]
pub struct Sample {
    pub frame: Frame,
    /// Height of the UAV's centre above the LP's top (the depth estimator's target).
    pub height_m: f32,
    /// The poses it was rendered from (the UAV's attitude is known to the depth stage).
    pub scene: SceneState,
}

impl Sample {
    /// Index into [`HEIGHT_BANDS_M`].
    pub fn band(&self) -> usize {
        band_of(self.height_m)
    }
}

pub fn band_of(height_m: f32) -> usize {
    HEIGHT_BANDS_M.iter().position(|&(_, hi)| height_m < hi).unwrap_or(HEIGHT_BANDS_M.len() - 1)
}

/// Rotation about a body axis, as (x, y, z, w).
fn about(axis: [f32; 3], angle_rad: f32) -> [f32; 4] {
    let (s, c) = (0.5 * angle_rad).sin_cos();
    [axis[0] * s, axis[1] * s, axis[2] * s, c]
}

fn quat_mul(a: [f32; 4], b: [f32; 4]) -> [f32; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

/// `cfg.n_frames` frames from `seed`, rendered with `sim`'s camera and LP.
pub fn generate(
    sim: &SimConfig,
    cfg: &DatasetConfig,
    seed: u64,
) -> Result<Vec<Sample>, landing_sim::ConfigError> {
    let camera = Camera::new(sim)?;
    let lp_top_z_m = sim.ugv.lp_top_z_m();
    let mut rng = SimRng::from_seed_and_stream(derive_seed(seed, SCENE_SALT, 0), 0);
    let mut out = Vec::with_capacity(cfg.n_frames);
    for i in 0..cfg.n_frames {
        let (lo, hi) = HEIGHT_BANDS_M[i % HEIGHT_BANDS_M.len()];
        let want_lp = rng.uniform(0.0, 1.0) >= cfg.no_lp_fraction;
        // Redraw until the frame shows (or hides) the LP as wanted; a few tries suffice.
        let mut last = None;
        for _ in 0..20 {
            let height_m = rng.uniform(lo, hi);
            let yaw = rng.uniform(-std::f32::consts::PI, std::f32::consts::PI);
            let roll = rng.uniform(-cfg.max_tilt_rad, cfg.max_tilt_rad);
            let pitch = rng.uniform(-cfg.max_tilt_rad, cfg.max_tilt_rad);
            let rotation = quat_mul(
                about([0.0, 0.0, 1.0], yaw),
                quat_mul(about([0.0, 1.0, 0.0], pitch), about([1.0, 0.0, 0.0], roll)),
            );
            let (hx, hy) = sim.camera.footprint_half_extents_m(height_m);
            let reach = if want_lp { cfg.max_offset_footprints } else { 4.0 };
            let (ox, oy) = (rng.uniform(-reach, reach) * hx, rng.uniform(-reach, reach) * hy);
            let ugv_xy = [rng.uniform(-20.0, 20.0), rng.uniform(-20.0, 20.0)];
            let scene = SceneState {
                uav_position_m: [ugv_xy[0] + ox, ugv_xy[1] + oy, lp_top_z_m + height_m],
                uav_rotation_xyzw: rotation,
                ugv_position_m: ugv_xy,
                ugv_yaw_rad: rng.uniform(-std::f32::consts::PI, std::f32::consts::PI),
                ..SceneState::default()
            };
            let label = camera.label(&scene);
            last = Some((scene, height_m));
            if (label.visibility != Visibility::None) == want_lp {
                break;
            }
        }
        let (scene, height_m) = last.expect("at least one draw");
        let frame = camera.render(&scene, derive_seed(seed, SCENE_SALT, 1 + i as u64), 0);
        out.push(Sample { frame, height_m, scene });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_deterministic_and_cover_the_bands_with_and_without_the_lp() {
        let sim = SimConfig::default();
        let cfg = DatasetConfig { n_frames: 60, ..Default::default() };
        let a = generate(&sim, &cfg, 7).unwrap();
        let b = generate(&sim, &cfg, 7).unwrap();
        assert!(a.iter().zip(&b).all(|(x, y)| x.frame == y.frame && x.height_m == y.height_m));
        let none = a.iter().filter(|s| s.frame.label.visibility == Visibility::None).count();
        let partial = a.iter().filter(|s| s.frame.label.visibility == Visibility::Partial).count();
        assert!((3..=20).contains(&none), "{none} frames without the LP");
        assert!(partial >= 3, "{partial} partial frames");
        for band in 0..3 {
            assert!(a.iter().filter(|s| s.band() == band).count() >= 15);
        }
        assert!(a.iter().all(|s| (0.2..=4.0).contains(&s.height_m)));
    }
}
