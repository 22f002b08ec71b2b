//! The two learned (or classical) stages of the pipeline and what they exchange.

use landing_sim::camera::{Camera, Frame, PixelBox};

/// The LP found in a frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Detection {
    /// The box around the LP's top as seen (clipped to the image).
    pub box_px: PixelBox,
    /// The detector's best estimate of the LP's centre in the image; the box centre
    /// unless the detector knows better (the marker detector's centroid is sub-pixel).
    pub center_px: [f32; 2],
    /// 0..1; the detector's own score.
    pub confidence: f32,
    /// True when `center_px` is the whole LP's centre even though the box is clipped
    /// (found from the marker, or regressed); false when it is the centre of what is
    /// visible, which the pipeline then corrects or ignores on a clipped axis.
    pub whole_center: bool,
}

impl Detection {
    /// True when the box touches an image edge: the LP is partly out of view, so the
    /// box's size and centre understate the LP's.
    pub fn is_clipped(&self, width_px: u32, height_px: u32, margin_px: f32) -> bool {
        let b = &self.box_px;
        b.x_min_px <= margin_px
            || b.y_min_px <= margin_px
            || b.x_max_px >= width_px as f32 - margin_px
            || b.y_max_px >= height_px as f32 - margin_px
    }
}

/// Finds the LP in a frame (single class, at most one instance).
pub trait Detector: Send {
    fn detect(&mut self, frame: &Frame) -> Option<Detection>;
    fn name(&self) -> &'static str;
}

/// What a depth estimator may use besides the pixels: the camera and the UAV's attitude
/// (from its own IMU).
#[derive(Clone, Copy, Debug)]
pub struct DepthContext<'a> {
    pub camera: &'a Camera,
    pub uav_rotation_xyzw: [f32; 4],
    /// The LP's turn in the image (the UGV's heading less the UAV's yaw), when the track
    /// knows the UGV's heading from its velocity.
    pub lp_turn_rad: Option<f32>,
}

/// Estimates Δz, the height of the UAV's centre above the LP's top (section IV-A).
pub trait DepthEstimator: Send {
    fn estimate_m(&mut self, frame: &Frame, detection: &Detection, ctx: &DepthContext<'_>) -> f32;
    /// Called with the true height after every estimate, for estimators that learn online
    /// (the paper trains its depth CNN this way, during LCS training); others ignore it.
    fn learn(&mut self, _true_height_m: f32) {}
    fn name(&self) -> &'static str;
}
