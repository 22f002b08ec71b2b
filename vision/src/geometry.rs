//! From pixels to metres: eq. 11's back-projection `P_C = Δz K^-1 [u v 1]^T`, taken
//! through the UAV's attitude into the world frame, and the pinhole depth of a box of
//! known size.
//!
//! Eq. 11 scales the ray by Δz, which is the point's depth only for a level camera. Here
//! the ray through the pixel is rotated into the world first and cut with the LP top's
//! plane, Δz below the UAV's centre: the same point when the camera is level, the right
//! one when the UAV rolls or pitches (docs/decisions/0036).

use landing_sim::camera::{Camera, Frame};

use crate::detection::{DepthContext, DepthEstimator, Detection};

/// The LP's centre in the world (x, y) seen at `center_px` from a UAV at `uav_position_m`
/// with attitude `uav_rotation_xyzw`, `height_m` above the LP's top; `None` when the ray
/// does not go down.
pub fn lp_position_world(
    camera: &Camera,
    uav_position_m: [f32; 3],
    uav_rotation_xyzw: [f32; 4],
    center_px: [f32; 2],
    height_m: f32,
) -> Option<[f32; 2]> {
    let (mount, ray) = camera.pixel_ray_world(uav_rotation_xyzw, center_px[0], center_px[1]);
    if ray[2] > -1e-3 {
        return None;
    }
    // The plane is `height_m` below the UAV's centre; the camera `mount[2]` above it.
    let t = (-height_m - mount[2]) / ray[2];
    if t <= 0.0 {
        return None;
    }
    Some([uav_position_m[0] + mount[0] + t * ray[0], uav_position_m[1] + mount[1] + t * ray[1]])
}

/// Depth along the optical axis of the point at `center_px` on the LP's plane,
/// `height_m` below the UAV's centre.
pub fn depth_along_axis_m(
    camera: &Camera,
    uav_rotation_xyzw: [f32; 4],
    center_px: [f32; 2],
    height_m: f32,
) -> f32 {
    let (mount, ray) = camera.pixel_ray_world(uav_rotation_xyzw, center_px[0], center_px[1]);
    ((height_m + mount[2]) / (-ray[2]).max(1e-3)).max(1e-3)
}

/// The classical depth estimator: a box of `s` pixels per metre is `f / s` away along
/// the optical axis, and the LP's top is `L x W`, so `s = sqrt(w h / (L W))` (exact
/// when the LP is aligned with the image, slightly high when it is turned). The depth
/// becomes Δz through the ray to the box's centre.
#[derive(Clone, Copy, Debug, Default)]
pub struct BoxSizeDepth;

impl DepthEstimator for BoxSizeDepth {
    fn estimate_m(&mut self, _frame: &Frame, d: &Detection, ctx: &DepthContext<'_>) -> f32 {
        let [l, w] = ctx.camera.lp_size_m();
        let area_px = (d.box_px.width_px() * d.box_px.height_px()).max(1.0);
        let px_per_m = (area_px / (l * w)).sqrt();
        let depth = ctx.camera.focal_px() / px_per_m;
        let (mount, ray) =
            ctx.camera.pixel_ray_world(ctx.uav_rotation_xyzw, d.center_px[0], d.center_px[1]);
        // The point is `depth * ray` from the camera (the ray's axial component is 1).
        -depth * ray[2] - mount[2]
    }
    fn name(&self) -> &'static str {
        "box-size"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use landing_sim::camera::SceneState;
    use landing_sim::SimConfig;

    /// Rotation about a world axis by `angle_rad`, as (x, y, z, w).
    fn about(axis: [f32; 3], angle_rad: f32) -> [f32; 4] {
        let (s, c) = (0.5 * angle_rad).sin_cos();
        [axis[0] * s, axis[1] * s, axis[2] * s, c]
    }

    #[test]
    fn the_true_centre_back_projects_onto_the_lp_whatever_the_attitude() {
        let sim = SimConfig::default();
        let camera = Camera::new(&sim).unwrap();
        let lp_top_z = sim.ugv.lp_top_z_m();
        for (rotation, ugv_xy, yaw) in [
            ([0.0, 0.0, 0.0, 1.0], [0.3, -0.2], 0.0),
            (about([1.0, 0.0, 0.0], 0.2), [1.0, 0.5], 0.4),
            (about([0.0, 1.0, 0.0], -0.25), [-0.5, 0.2], -1.0),
            (about([0.0, 0.0, 1.0], 0.7), [0.2, 0.2], 0.3),
        ] {
            let uav = [0.1, -0.3, lp_top_z + 2.5];
            let scene = SceneState {
                uav_position_m: uav,
                uav_rotation_xyzw: rotation,
                ugv_position_m: ugv_xy,
                ugv_yaw_rad: yaw,
                ..Default::default()
            };
            let center = camera.label(&scene).center_px.unwrap();
            let p = lp_position_world(&camera, uav, rotation, center, 2.5).unwrap();
            let err = (p[0] - ugv_xy[0]).hypot(p[1] - ugv_xy[1]);
            assert!(err < 1e-3, "{rotation:?}: {p:?} vs {ugv_xy:?}");
        }
    }
}
