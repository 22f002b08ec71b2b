//! `VisionPerception`: camera frame -> detector -> depth -> back-projection -> velocity
//! -> the agent's observation, with the track kept through frames where the LP is not
//! seen.

use landing_sim::camera::{Camera, Frame, SceneState};
use landing_sim::env::{Observation, StepInfo};
use landing_sim::fmath;
use landing_sim::perception::{
    MakePerception, Perception, PerceptionMode, PerceptionSnapshot, RelativeState,
};
use landing_sim::reward::RewardConfig;
use landing_sim::{ConfigError, SimConfig};

use crate::cnn_detector::CnnDetector;
use crate::config::{DepthKind, DetectorKind, VisionConfig};
use crate::depth_cnn::{DepthCnn, OnlineStop};
use crate::detection::{DepthContext, DepthEstimator, Detection, Detector};
use crate::geometry::{self, BoxSizeDepth};
use crate::marker::MarkerDetector;
use crate::velocity::{self, AxisFix, VelocityEstimator};

/// The detector a config names.
pub fn build_detector(cfg: &VisionConfig) -> Result<Box<dyn Detector>, ConfigError> {
    Ok(match cfg.detector {
        DetectorKind::Marker => Box::new(MarkerDetector::new()),
        DetectorKind::Cnn => Box::new(
            CnnDetector::default_model()
                .map_err(|e| ConfigError::new("detector", e.to_string()))?,
        ),
    })
}

/// The depth estimator a config names.
pub fn build_depth(cfg: &VisionConfig) -> Result<Box<dyn DepthEstimator>, ConfigError> {
    Ok(match cfg.depth {
        DepthKind::BoxSize => Box::new(BoxSizeDepth),
        DepthKind::Cnn if cfg.depth_online => Box::new(DepthCnn::online(
            0,
            OnlineStop { error_m: cfg.depth_stop_error_m, streak: cfg.depth_stop_streak },
        )),
        DepthKind::Cnn => Box::new(
            DepthCnn::default_model().map_err(|e| ConfigError::new("depth", e.to_string()))?,
        ),
    })
}

/// The LP top's altitude, filtered over the frames: it does not change (the UGV drives on
/// flat ground), and the UAV knows its own altitude's changes (its navigation), so every
/// depth measurement is one more look at the same number, and Δz is the UAV's altitude
/// less it. Frames whose box cannot give a depth (clipped) keep the estimate.
#[derive(Clone, Copy, Debug)]
struct LpTopAltitude {
    z_m: f32,
    var_m2: f32,
}

/// The track's speed above which its velocity gives the UGV's heading. A reversing UGV
/// points the other way, which turns its rectangle by half a turn: the same box.
const HEADING_MIN_SPEED_MPS: f32 = 0.3;

/// A depth measurement's standard deviation as a share of the depth: the box's size is
/// a few tens of pixels, known to about a pixel, and the LP's turn comes from the track's
/// heading (geometry.rs).
const DEPTH_STD_SHARE: f32 = 0.1;
/// How far the LP top's altitude may wander between frames (a little, for a depth
/// estimator's bias that changes with the height).
const LP_TOP_DRIFT_STD_M: f32 = 0.03;

impl LpTopAltitude {
    /// Folds in the LP top's altitude `z_m` seen with standard deviation `std_m`.
    fn update(this: &mut Option<Self>, z_m: f32, std_m: f32) -> f32 {
        let r = std_m * std_m;
        let next = match *this {
            None => LpTopAltitude { z_m, var_m2: r },
            Some(prev) => {
                let var = prev.var_m2 + LP_TOP_DRIFT_STD_M * LP_TOP_DRIFT_STD_M;
                let k = var / (var + r);
                LpTopAltitude { z_m: prev.z_m + k * (z_m - prev.z_m), var_m2: (1.0 - k) * var }
            }
        };
        *this = Some(next);
        next.z_m
    }
}

pub struct VisionPerception {
    cfg: VisionConfig,
    camera: Camera,
    detector: Box<dyn Detector>,
    depth: Box<dyn DepthEstimator>,
    velocity: Box<dyn VelocityEstimator>,
    seed: u64,
    lp_top: Option<LpTopAltitude>,
    /// The UGV's heading (world yaw) from the track's velocity on the last frame, when it
    /// moved fast enough to tell; it turns the LP in the image, which the box-size depth
    /// needs.
    lp_heading_rad: Option<f32>,
    snapshot: PerceptionSnapshot,
}

impl VisionPerception {
    pub fn new(sim: &SimConfig, cfg: &VisionConfig) -> Result<Self, ConfigError> {
        cfg.validate().map_err(|e| e.within("vision"))?;
        let camera = Camera::new(sim)?;
        Ok(Self::with_stages(
            cfg.clone(),
            camera,
            build_detector(cfg).map_err(|e| e.within("vision"))?,
            build_depth(cfg).map_err(|e| e.within("vision"))?,
        ))
    }

    /// A pipeline with the given detector and depth estimator (for tests and benchmarks).
    pub fn with_stages(
        cfg: VisionConfig,
        camera: Camera,
        detector: Box<dyn Detector>,
        depth: Box<dyn DepthEstimator>,
    ) -> Self {
        let frame = Frame {
            width_px: 0,
            height_px: 0,
            pixels: Vec::new(),
            label: camera.label(&SceneState::default()),
            gain: 1.0,
        };
        Self {
            velocity: velocity::build(&cfg),
            cfg,
            camera,
            detector,
            depth,
            seed: 0,
            lp_top: None,
            lp_heading_rad: None,
            snapshot: PerceptionSnapshot {
                frame,
                detection_px: None,
                detection_confidence: 0.0,
                estimate: RelativeState::default(),
                track_lost: true,
            },
        }
    }

    /// The centre to back-project, per image axis, with its uncertainty: the detector's,
    /// unless the box is cut by an image edge. Cut on one side, the centre lies half the
    /// LP's expected size (from the depth) in from the other side, as uncertain as that
    /// size. `None` where the white box's edges along the axis say nothing of the centre:
    /// cut on both sides (the LP fills the image along it, the UAV is over it), or close
    /// up, where even the LP's shorter side would span the image, so that an edge inside
    /// it is the marker's black (which splits the white in parts), not the LP's. There the
    /// track goes on from its velocity, unless the marker's own centre is in view.
    fn center_px(
        &self,
        d: &Detection,
        height_m: f32,
        rotation: [f32; 4],
    ) -> [Option<AxisCenter>; 2] {
        let std_px = self.cfg.center_std_px;
        if d.whole_center {
            return d.center_px.map(|c| Some(AxisCenter { center_px: c, std_px }));
        }
        let c = self.camera.config();
        let (w, h) = (c.image_width_px as f32, c.image_height_px as f32);
        let m = self.cfg.edge_margin_px;
        let b = &d.box_px;
        let depth = geometry::depth_along_axis_m(&self.camera, rotation, d.center_px, height_m);
        let [l, wd] = self.camera.lp_size_m();
        let half = 0.5 * self.camera.focal_px() / depth;
        let short_side_px = 2.0 * half * l.min(wd);
        let axis = |lo: f32, hi: f32, size: f32, half: f32, center: f32| {
            if short_side_px > size {
                return None;
            }
            let (center_px, spread_px) = match (lo <= m, hi >= size - m) {
                (false, false) => (center, 0.0),
                (true, false) => (hi - half, CUT_SIZE_SHARE * half),
                (false, true) => (lo + half, CUT_SIZE_SHARE * half),
                (true, true) => return None,
            };
            Some(AxisCenter { center_px, std_px: fmath::hypot2(std_px, spread_px) })
        };
        [
            axis(b.x_min_px, b.x_max_px, w, half * l, d.center_px[0]),
            axis(b.y_min_px, b.y_max_px, h, half * wd, d.center_px[1]),
        ]
    }
}

/// The error of a clipped box's reconstructed centre, as a share of the LP's expected
/// half-size: the carried depth that sets that size is a few per cent off.
const CUT_SIZE_SHARE: f32 = 0.1;

/// One image axis's centre of the LP, in pixels, and its standard deviation.
#[derive(Clone, Copy, Debug)]
struct AxisCenter {
    center_px: f32,
    std_px: f32,
}

impl Perception for VisionPerception {
    fn reset(&mut self, seed: u64) {
        self.seed = seed;
        self.lp_top = None;
        self.lp_heading_rad = None;
        self.velocity.reset();
    }

    fn observe(&mut self, info: &StepInfo, reward: &RewardConfig) -> Observation {
        let scene = SceneState::from_info(info);
        self.camera.render_into(&scene, self.seed, info.step_idx, &mut self.snapshot.frame);
        let frame = &self.snapshot.frame;
        let detection = self.detector.detect(frame);
        let uav = &info.uav;
        let rotation = uav.rotation_xyzw;
        let clipped = detection.is_some_and(|d| {
            d.is_clipped(frame.width_px, frame.height_px, self.cfg.edge_margin_px)
        });
        let uav_z_m = uav.position_m[2];
        let carried = self.lp_top.map(|top| uav_z_m - top.z_m);
        // A clipped box understates the LP's size: the estimate is kept instead, once there
        // is one to keep (the first one, clipped, counts four times as uncertain).
        let measurable = detection.filter(|_| !clipped || carried.is_none());
        let height_m = if let Some(d) = measurable {
            let (yaw_c, yaw_s) = yaw_cos_sin(rotation);
            let uav_yaw_rad = fmath::atan2(yaw_s, yaw_c);
            let ctx = DepthContext {
                camera: &self.camera,
                uav_rotation_xyzw: rotation,
                lp_turn_rad: self.lp_heading_rad.map(|h| h - uav_yaw_rad),
            };
            let estimate = self.depth.estimate_m(frame, &d, &ctx);
            self.depth.learn(info.truth.dz_m);
            if estimate.is_finite() {
                let estimate = estimate.clamp(0.0, 50.0);
                let share = if clipped { 4.0 * DEPTH_STD_SHARE } else { DEPTH_STD_SHARE };
                let std_m = (share * estimate).max(0.01);
                uav_z_m - LpTopAltitude::update(&mut self.lp_top, uav_z_m - estimate, std_m)
            } else {
                carried.unwrap_or(0.0)
            }
        } else {
            // Nothing seen yet: the altitude above the ground is the best guess there is.
            carried.unwrap_or(uav_z_m)
        };
        // Each image axis measured gives one world axis when the image is aligned with the
        // world's axes; the UAV holds its yaw, so they are, up to the turn of its attitude:
        // the point is back-projected with the other axis at the image centre's value.
        let mut measured = [None, None];
        let mut covered = false;
        if let Some(d) = detection {
            let c = self.center_px(&d, height_m, rotation);
            covered = c.iter().any(Option::is_none);
            let (w, h) =
                (self.camera.config().image_width_px, self.camera.config().image_height_px);
            let full = [
                c[0].map_or(0.5 * w as f32, |a| a.center_px),
                c[1].map_or(0.5 * h as f32, |a| a.center_px),
            ];
            if let Some(p) =
                geometry::lp_position_world(&self.camera, uav.position_m, rotation, full, height_m)
            {
                // Image x is body forward, image y body right: which world axis each one
                // informs follows the UAV's yaw; a measured image axis measures the world
                // axis closest to it.
                let (yaw_c, yaw_s) = yaw_cos_sin(rotation);
                let forward_is_x = yaw_c.abs() >= yaw_s.abs();
                let world_axis_of =
                    |image_axis: usize| if (image_axis == 0) == forward_is_x { 0 } else { 1 };
                let depth = geometry::depth_along_axis_m(&self.camera, rotation, full, height_m);
                let m_per_px = depth / self.camera.focal_px();
                for (image_axis, axis) in c.iter().enumerate() {
                    let Some(axis) = axis else { continue };
                    let k = world_axis_of(image_axis);
                    measured[k] = Some(AxisFix { position_m: p[k], std_m: axis.std_px * m_per_px });
                }
            }
        }
        let track = self.velocity.update_axes(info.t_s, measured);
        // An LP this close, or covering the image, is in view though nothing measures its centre.
        let track_lost = measured.iter().all(Option::is_none) && !covered;
        // The heading of a slow track is mostly its noise: none then.
        self.lp_heading_rad = track.and_then(|t| {
            let [vx, vy] = t.velocity_mps;
            (vx * vx + vy * vy >= HEADING_MIN_SPEED_MPS * HEADING_MIN_SPEED_MPS)
                .then(|| fmath::atan2(vy, vx))
        });
        let (lp_xy, lp_v) = match track {
            Some(t) => (t.position_m, t.velocity_mps),
            None => ([uav.position_m[0], uav.position_m[1]], [0.0, 0.0]),
        };
        let estimate = RelativeState {
            dx_m: uav.position_m[0] - lp_xy[0],
            dy_m: uav.position_m[1] - lp_xy[1],
            dz_m: height_m,
            dvx_mps: uav.velocity_mps[0] - lp_v[0],
            dvy_mps: uav.velocity_mps[1] - lp_v[1],
            lp_velocity_mps: lp_v,
        };
        // D_t as the paper defines it (eq. 7): -1 when the LP's centre is farther than
        // d_in, here from the estimate, and -1 when the track is lost. A box cut by the
        // image's edge does not raise it by itself: below about 0.7 m the LP is cut while
        // the UAV is still within d_in of its centre (decision 0038), and where the centre
        // nears the edge higher up it is already beyond d_in.
        let d_t = if track_lost {
            -1.0
        } else {
            reward.warning_indicator(estimate.horizontal_distance_m())
        };
        self.snapshot.detection_px = detection.map(|d| d.box_px);
        self.snapshot.detection_confidence = detection.map_or(0.0, |d| d.confidence);
        self.snapshot.estimate = estimate;
        self.snapshot.track_lost = track_lost;
        Observation {
            values: [
                estimate.dx_m,
                estimate.dy_m,
                estimate.dz_m,
                estimate.dvx_mps,
                estimate.dvy_mps,
                d_t,
            ],
            lp_velocity_mps: lp_v,
        }
    }

    fn snapshot(&self) -> Option<&PerceptionSnapshot> {
        Some(&self.snapshot)
    }

    fn name(&self) -> &'static str {
        "vision"
    }
}

/// The cosine and sine of the yaw of a body rotation (x, y, z, w).
fn yaw_cos_sin(q: [f32; 4]) -> (f32, f32) {
    let [x, y, z, w] = q;
    (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z))
}

/// Builds a [`VisionPerception`] for each condition of an evaluation or each
/// environment of a trainer.
#[derive(Clone, Debug, Default)]
pub struct VisionMaker {
    pub cfg: VisionConfig,
}

impl MakePerception for VisionMaker {
    fn make(&self, sim: &SimConfig) -> Result<Box<dyn Perception>, ConfigError> {
        Ok(Box::new(VisionPerception::new(sim, &self.cfg)?))
    }
    fn mode(&self) -> PerceptionMode {
        PerceptionMode::Vision
    }
}

/// The perception a mode names, vision with `cfg`.
pub fn maker(mode: PerceptionMode, cfg: &VisionConfig) -> Box<dyn MakePerception> {
    match mode {
        PerceptionMode::GroundTruth => Box::new(landing_sim::perception::GroundTruth),
        PerceptionMode::Vision => Box::new(VisionMaker { cfg: cfg.clone() }),
    }
}
