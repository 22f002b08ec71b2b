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
/// the optical axis. The LP's top is an `L x W` rectangle turned in the image by the UGV's
/// heading against the UAV's yaw: its box is `w = s (L c + W n)` by `h = s (L n + W c)`,
/// `c` and `n` the turn's |cos| and |sin|. With the turn known (the track's heading), `s`
/// is the least-squares fit of those two; without it, `sqrt(w h / (L W))`, exact when the
/// LP is aligned or square to the image and 43 % high at 45° (on scenario B's curves the
/// height read 0.25-0.45 m low). The depth becomes Δz through the ray to the box's centre.
#[derive(Clone, Copy, Debug, Default)]
pub struct BoxSizeDepth;

impl DepthEstimator for BoxSizeDepth {
    fn estimate_m(&mut self, _frame: &Frame, d: &Detection, ctx: &DepthContext<'_>) -> f32 {
        let (w_px, h_px) = (d.box_px.width_px().max(1.0), d.box_px.height_px().max(1.0));
        let px_per_m = px_per_m(ctx.camera.lp_size_m(), w_px, h_px, ctx.lp_turn_rad);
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

/// The scale of an `L x W` rectangle whose box is `w x h` pixels, turned by `turn_rad` in
/// the image if known (see [`BoxSizeDepth`]).
fn px_per_m([l, wd]: [f32; 2], w_px: f32, h_px: f32, turn_rad: Option<f32>) -> f32 {
    match turn_rad {
        Some(turn) => {
            let (c, n) = (landing_sim::fmath::cos(turn).abs(), landing_sim::fmath::sin(turn).abs());
            let (a, b) = (l * c + wd * n, l * n + wd * c);
            (w_px * a + h_px * b) / (a * a + b * b)
        }
        None => (w_px * h_px / (l * wd)).sqrt(),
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
    fn the_scale_of_a_turned_lp_does_not_depend_on_its_turn() {
        let (l, w, s) = (0.8f32, 0.6f32, 25.0f32);
        for turn in [0.0f32, 0.3, 0.785, 1.2, 1.571, 2.5, -0.7] {
            let (c, n) = (turn.cos().abs(), turn.sin().abs());
            let got = px_per_m([l, w], s * (l * c + w * n), s * (l * n + w * c), Some(turn));
            assert!((got - s).abs() < 1e-3 * s, "turn {turn}: {got} px/m, not {s}");
        }
        // Without the turn, the area form reads a 45° turn 43 % high.
        let side = s * (l + w) * std::f32::consts::FRAC_1_SQRT_2;
        assert!(px_per_m([l, w], side, side, None) > 1.4 * s);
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
