//! The simulator's configuration: one struct per subsystem, with documented
//! defaults, and validation that names the offending field.

use serde::{Deserialize, Serialize};

use crate::quadrotor::QuadrotorParams;
use crate::reward::RewardConfig;
use crate::trajectory::TrajectorySpec;
use crate::wind::WindConfig;

/// An invalid configuration value, named by its dotted path (`wind.max_speed_mps`); the
/// one configuration error of the simulator and of the configs that hold a `SimConfig`
/// (`landing_learn` re-exports it: `td3.batch_size`, `sim.control_hz`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid config field `{field}`: {message}")]
pub struct ConfigError {
    pub field: String,
    pub message: String,
}

impl ConfigError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { field: field.into(), message: message.into() }
    }

    /// The same error for a config held under `parent`: `control_hz` becomes `sim.control_hz`.
    pub fn within(self, parent: &str) -> Self {
        Self { field: format!("{parent}.{}", self.field), message: self.message }
    }
}

/// Checks `lo <= value <= hi` (and finiteness) for a named field.
pub(crate) fn check_range(field: &str, value: f32, lo: f32, hi: f32) -> Result<(), ConfigError> {
    if !value.is_finite() || value < lo || value > hi {
        return Err(ConfigError::new(field, format!("must be within [{lo}, {hi}], got {value}")));
    }
    Ok(())
}

/// How an episode ends near the platform.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// As in the paper (VI-B): stop when the UAV is `reward.h_m` above the LP;
    /// success when within `reward.d_in_m` of its centre (PX4's landing mode
    /// is assumed to do the last 0.2 m).
    #[default]
    Paper,
    /// Fly the last 0.2 m too; rapier contacts decide whether the UAV rests on
    /// the LP, hit the vehicle's edge or missed it.
    Contact,
}

/// Husky-sized UGV carrying the landing platform. Dimensions: Clearpath Husky A200
/// data sheet (990 x 670 x 390 mm); LP 0.8 m x 0.6 m (paper VI-C).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UgvGeometry {
    pub chassis_length_m: f32,
    pub chassis_width_m: f32,
    pub chassis_height_m: f32,
    pub lp_length_m: f32,
    pub lp_width_m: f32,
    pub lp_thickness_m: f32,
    /// Fraction of the LP's length and width that counts as the safe zone (VI-C: 75 %).
    pub safe_zone_fraction: f32,
}

impl Default for UgvGeometry {
    fn default() -> Self {
        Self {
            chassis_length_m: 0.99,
            chassis_width_m: 0.67,
            chassis_height_m: 0.39,
            lp_length_m: 0.8,
            lp_width_m: 0.6,
            lp_thickness_m: 0.02,
            safe_zone_fraction: 0.75,
        }
    }
}

impl UgvGeometry {
    /// Height of the LP's top surface above the ground.
    pub fn lp_top_z_m(&self) -> f32 {
        self.chassis_height_m + self.lp_thickness_m
    }
    fn validate(&self) -> Result<(), ConfigError> {
        check_range("ugv.chassis_length_m", self.chassis_length_m, 0.1, 10.0)?;
        check_range("ugv.chassis_width_m", self.chassis_width_m, 0.1, 10.0)?;
        check_range("ugv.chassis_height_m", self.chassis_height_m, 0.05, 5.0)?;
        check_range("ugv.lp_length_m", self.lp_length_m, 0.05, self.chassis_length_m.max(0.05))?;
        check_range("ugv.lp_width_m", self.lp_width_m, 0.05, self.chassis_width_m.max(0.05))?;
        check_range("ugv.lp_thickness_m", self.lp_thickness_m, 0.001, 0.5)?;
        check_range("ugv.safe_zone_fraction", self.safe_zone_fraction, 0.05, 1.0)
    }
}

/// Downward pinhole camera, fixed under the UAV's body (VI-A), so that roll and pitch
/// move the image as in flight. The image's width runs along the body's forward axis
/// (x), its rows from the body's left to its right; square pixels, the principal point
/// at the image centre. [`crate::camera`] renders what it sees.
///
/// Every field has a serde default, so a stored config written before a field existed
/// reads with today's value; nothing but the renderer reads the fields added with it.
/// The default resolution is small to keep training fast (decision 0033); the paper's
/// camera was 640x480.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// Full horizontal field of view (along the image's width, the body's forward axis).
    pub fov_deg: f32,
    pub image_width_px: u32,
    pub image_height_px: u32,
    /// Frames per second (the control rate, 20 Hz, gives one frame per decision).
    pub frame_rate_hz: f32,
    /// Exposure gain, drawn uniformly per frame from `[gain_min, gain_max]`: lighting and
    /// auto-exposure changes. 1 is the nominal exposure.
    pub gain_min: f32,
    pub gain_max: f32,
    /// Standard deviation of the per-pixel sensor noise, as a fraction of full scale
    /// (0.02 is about 5 of 255 grey levels).
    pub noise_std: f32,
    /// Renders averaged over the exposure for motion blur; 1 is no blur.
    pub motion_blur_samples: u32,
    /// Shutter time the blur samples span, centred on the frame's instant.
    pub exposure_s: f32,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            fov_deg: 80.0,
            image_width_px: 80,
            image_height_px: 60,
            frame_rate_hz: 20.0,
            gain_min: 0.75,
            gain_max: 1.25,
            noise_std: 0.02,
            motion_blur_samples: 1,
            exposure_s: 0.01,
        }
    }
}

/// Largest image side accepted: far above the paper's 640x480, small enough that a
/// frame buffer cannot exhaust memory.
pub const MAX_IMAGE_SIDE_PX: u32 = 4096;

impl CameraConfig {
    /// Half-extents (x along body forward, y along body left) of the ground
    /// footprint seen from `height_m` with the camera pointing straight down.
    pub fn footprint_half_extents_m(&self, height_m: f32) -> (f32, f32) {
        let half_h = crate::fmath::tan(self.fov_deg.to_radians() * 0.5) * height_m;
        let aspect = self.image_height_px as f32 / self.image_width_px.max(1) as f32;
        (half_h, half_h * aspect)
    }
    /// Focal length in pixels (the same along both image axes).
    pub fn focal_px(&self) -> f32 {
        0.5 * self.image_width_px as f32 / crate::fmath::tan(self.fov_deg.to_radians() * 0.5)
    }
    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        check_range("camera.fov_deg", self.fov_deg, 10.0, 170.0)?;
        for (field, side) in [
            ("camera.image_width_px", self.image_width_px),
            ("camera.image_height_px", self.image_height_px),
        ] {
            if !(8..=MAX_IMAGE_SIDE_PX).contains(&side) {
                return Err(ConfigError::new(
                    field,
                    format!("must be within [8, {MAX_IMAGE_SIDE_PX}] pixels, got {side}"),
                ));
            }
        }
        check_range("camera.frame_rate_hz", self.frame_rate_hz, 1.0, 1000.0)?;
        check_range("camera.gain_min", self.gain_min, 0.05, 10.0)?;
        check_range("camera.gain_max", self.gain_max, self.gain_min, 10.0)?;
        check_range("camera.noise_std", self.noise_std, 0.0, 0.5)?;
        if !(1..=16).contains(&self.motion_blur_samples) {
            return Err(ConfigError::new(
                "camera.motion_blur_samples",
                format!("must be within [1, 16], got {}", self.motion_blur_samples),
            ));
        }
        check_range("camera.exposure_s", self.exposure_s, 0.0, 0.5)
    }
}

/// Where the UAV starts (VI-B): 3.5 m above the UGV, behind it on the same
/// side, with a random offset that keeps the LP in the camera's view.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StartConfig {
    /// Height of the UAV above the LP's top surface.
    pub height_above_lp_m: f32,
    /// Distance behind the LP centre along the UGV's heading, drawn uniformly.
    pub behind_min_m: f32,
    pub behind_max_m: f32,
    /// Lateral offset, drawn uniformly in [-lateral_max_m, lateral_max_m].
    pub lateral_max_m: f32,
}

impl Default for StartConfig {
    fn default() -> Self {
        Self { height_above_lp_m: 3.5, behind_min_m: 0.5, behind_max_m: 1.5, lateral_max_m: 0.6 }
    }
}

/// Limits of the velocity action (the reference velocity sent to the UAV's
/// velocity controller). Larger commands are clipped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActionLimits {
    /// Per-axis limit on vx and vy (PX4 MPC_XY_VEL_MAX is 12 m/s; landing needs far less).
    pub max_horizontal_mps: f32,
    /// Limit on |vz| (PX4 MPC_Z_VEL_MAX_DN is 1 m/s).
    pub max_vertical_mps: f32,
}

impl Default for ActionLimits {
    fn default() -> Self {
        Self { max_horizontal_mps: 2.0, max_vertical_mps: 1.0 }
    }
}

/// Everything that defines a simulated world and its MDP.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Rapier integration rate.
    pub physics_hz: f32,
    /// Agent decision rate; must divide `physics_hz`.
    pub control_hz: f32,
    /// Episodes longer than this are truncated.
    pub time_limit_s: f32,
    pub trajectory: TrajectorySpec,
    pub ugv: UgvGeometry,
    pub uav: QuadrotorParams,
    pub camera: CameraConfig,
    pub wind: WindConfig,
    pub reward: RewardConfig,
    pub start: StartConfig,
    pub action_limits: ActionLimits,
    pub ending: Ending,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            physics_hz: 200.0,
            control_hz: 20.0,
            time_limit_s: 30.0,
            trajectory: TrajectorySpec::default(),
            ugv: UgvGeometry::default(),
            uav: QuadrotorParams::default(),
            camera: CameraConfig::default(),
            wind: WindConfig::default(),
            reward: RewardConfig::default(),
            start: StartConfig::default(),
            action_limits: ActionLimits::default(),
            ending: Ending::Paper,
        }
    }
}

impl SimConfig {
    /// Training scenario A (VI-B 1): straight line at 0.2 m/s, wind on.
    pub fn scenario_a() -> Self {
        Self { trajectory: TrajectorySpec::Straight { speed_mps: 0.2 }, ..Self::default() }
    }
    /// Training scenario B (VI-B 2): curved, speed redrawn in [0.2, 0.8] m/s every
    /// 5 s plus sudden changes in [-0.2, 0.2] m/s every 5 s, wind on.
    pub fn scenario_b() -> Self {
        Self { trajectory: TrajectorySpec::scenario_b(), ..Self::default() }
    }
    /// A test condition of VI-C: constant UGV speed on a straight line.
    pub fn test_speed(speed_mps: f32) -> Self {
        Self { trajectory: TrajectorySpec::Straight { speed_mps }, ..Self::default() }
    }

    /// Physics steps per control step.
    pub fn substeps(&self) -> u32 {
        libm::roundf(self.physics_hz / self.control_hz) as u32
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("physics_hz", self.physics_hz, 20.0, 5000.0)?;
        check_range("control_hz", self.control_hz, 1.0, self.physics_hz)?;
        let ratio = self.physics_hz / self.control_hz;
        if (ratio - libm::roundf(ratio)).abs() > 1e-4 {
            return Err(ConfigError::new(
                "control_hz",
                format!("must divide physics_hz ({}) into a whole number of physics steps, got ratio {ratio}", self.physics_hz),
            ));
        }
        check_range("time_limit_s", self.time_limit_s, 0.1, 3600.0)?;
        self.trajectory.validate()?;
        self.ugv.validate()?;
        self.uav.validate()?;
        self.camera.validate()?;
        self.wind.validate()?;
        self.reward.validate()?;
        check_range("start.height_above_lp_m", self.start.height_above_lp_m, 0.3, 50.0)?;
        check_range("start.behind_min_m", self.start.behind_min_m, -20.0, 20.0)?;
        check_range("start.behind_max_m", self.start.behind_max_m, self.start.behind_min_m, 20.0)?;
        check_range("start.lateral_max_m", self.start.lateral_max_m, 0.0, 20.0)?;
        check_range(
            "action_limits.max_horizontal_mps",
            self.action_limits.max_horizontal_mps,
            0.05,
            20.0,
        )?;
        check_range(
            "action_limits.max_vertical_mps",
            self.action_limits.max_vertical_mps,
            0.05,
            10.0,
        )?;
        Ok(())
    }

    /// Parses a JSON config; unknown fields and out-of-range values are errors.
    pub fn from_json(text: &str) -> Result<Self, ConfigError> {
        let cfg: SimConfig =
            serde_json::from_str(text).map_err(|e| ConfigError::new("<json>", e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }
}
