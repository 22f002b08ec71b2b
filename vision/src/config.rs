//! `VisionConfig`: which detector, depth estimator and velocity estimator the pipeline
//! uses, and their few parameters, with documented defaults.

use landing_sim::ConfigError;
use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A network checkpoint that cannot be read or does not fit the network.
    #[error("{what} checkpoint: {message}")]
    Checkpoint { what: &'static str, message: String },
}

impl VisionError {
    pub fn checkpoint(what: &'static str, message: impl Into<String>) -> Self {
        VisionError::Checkpoint { what, message: message.into() }
    }
}

/// How the LP is found in a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "kebab-case")]
pub enum DetectorKind {
    /// Brightness threshold on the white LP top and its largest blob (fast, classical).
    #[default]
    Marker,
    /// The YOLO-style grid CNN (`cnn_detector`), the shipped default weights.
    Cnn,
}

impl DetectorKind {
    pub const ALL: &'static [DetectorKind] = &[DetectorKind::Marker, DetectorKind::Cnn];
}

/// How Δz (the UAV's height above the LP) is estimated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "kebab-case")]
pub enum DepthKind {
    /// Pinhole geometry: the LP's known size over its size in pixels.
    #[default]
    BoxSize,
    /// The CNN of IV-A (`depth_cnn`): the shipped default weights, or IV-A's
    /// initialisation trained online when `depth_online` is set.
    Cnn,
}

impl DepthKind {
    pub const ALL: &'static [DepthKind] = &[DepthKind::BoxSize, DepthKind::Cnn];
}

/// How the LP's velocity is estimated from its positions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "kebab-case")]
pub enum VelocityKind {
    /// Eq. 11-12: the difference of two back-projected positions over their interval.
    Difference,
    /// A Kalman filter over the LP's position and velocity (the paper's future work).
    #[default]
    Kalman,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields)]
pub struct VisionConfig {
    pub detector: DetectorKind,
    pub depth: DepthKind,
    pub velocity: VelocityKind,
    /// `difference`: frames between the two positions of eq. 11 (1 is consecutive
    /// frames; more trades latency for less noise).
    #[cfg_attr(feature = "openapi", schema(minimum = 1, maximum = 100))]
    pub velocity_window_frames: u32,
    /// `kalman`: standard deviation of the LP's acceleration (process noise).
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0, maximum = 100.0))]
    pub lp_acceleration_std_mps2: f32,
    /// `kalman`: standard deviation of a detected centre, in pixels (measurement noise,
    /// scaled to metres by the depth).
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0, maximum = 100.0))]
    pub center_std_px: f32,
    /// A box this close to the image's edge counts as clipped: its size no longer gives
    /// the depth, and D_t warns (the LP is leaving the field of view).
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0, maximum = 50.0))]
    pub edge_margin_px: f32,
    /// `depth: cnn`: start from IV-A's initialisation and train online against the
    /// simulator's true height (the paper's way) instead of loading the shipped weights.
    pub depth_online: bool,
    /// Online training stops once the error stays under this...
    pub depth_stop_error_m: f32,
    /// ...for this many estimates in a row (IV-A: 0.2 m, 15 times).
    pub depth_stop_streak: u32,
}

impl Default for VisionConfig {
    fn default() -> Self {
        Self {
            detector: DetectorKind::default(),
            depth: DepthKind::default(),
            velocity: VelocityKind::default(),
            velocity_window_frames: 4,
            lp_acceleration_std_mps2: 1.0,
            center_std_px: 0.5,
            edge_margin_px: 0.5,
            depth_online: false,
            depth_stop_error_m: 0.2,
            depth_stop_streak: 15,
        }
    }
}

impl VisionConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(1..=100).contains(&self.velocity_window_frames) {
            return Err(ConfigError::new("velocity_window_frames", "must be 1-100"));
        }
        for (field, v, max) in [
            ("lp_acceleration_std_mps2", self.lp_acceleration_std_mps2, 100.0),
            ("center_std_px", self.center_std_px, 100.0),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= max) {
                return Err(ConfigError::new(field, format!("must be in (0, {max}]")));
            }
        }
        if !(self.edge_margin_px.is_finite() && (0.0..=50.0).contains(&self.edge_margin_px)) {
            return Err(ConfigError::new("edge_margin_px", "must be in [0, 50]"));
        }
        if !(self.depth_stop_error_m.is_finite() && self.depth_stop_error_m > 0.0) {
            return Err(ConfigError::new("depth_stop_error_m", "must be positive"));
        }
        if !(1..=1_000_000).contains(&self.depth_stop_streak) {
            return Err(ConfigError::new("depth_stop_streak", "must be 1-1000000"));
        }
        Ok(())
    }
}
