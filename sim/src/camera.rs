//! The downward camera's images: a deterministic CPU ray caster of the scene (textured
//! ground, the UGV's chassis, the landing platform with its marker), exposure changes,
//! sensor noise and optional motion blur, and the true box of the LP in pixels, the
//! label a detector trains on.
//!
//! The scene is two boxes on a plane, so each pixel's ray is intersected with them by
//! hand (decision 0033). Everything is done in the UGV's frame, where both boxes are
//! axis-aligned and the ground is still `z = 0`. Only `+ - * /` and casts touch
//! a pixel, all correctly rounded under IEEE-754, and the rotations come from
//! [`crate::fmath`]; so a frame is bit-identical natively and in wasm32 (the golden frame
//! hash checks it).
//!
//! Camera frame: x along the image's rows (left to right), y down the image, z along the
//! optical axis. Mounted under the body: camera x = body x (forward), camera y = body -y
//! (right), camera z = body -z (down).

use crate::config::{CameraConfig, ConfigError, SimConfig, UgvGeometry};
use crate::env::StepInfo;
use crate::fmath;
use crate::hash::StateHasher;
use crate::rng::{derive_seed, SimRng, Stream};

/// Salts that separate the camera's seeds from other uses of an episode's seed.
const TEXTURE_SALT: u64 = 0x7465_7874; // "text"
const NOISE_SALT: u64 = 0x6e6f_6973; // "nois"

/// Ground texture: tiles of this side get their own brightness, and finer cells a
/// small variation, so that the ground moves visibly under the camera.
const TILE_M: f32 = 0.5;
const CELL_M: f32 = 0.125;

/// Albedos (fraction of full scale at gain 1 under the sun).
const CHASSIS_ALBEDO: f32 = 0.16;
const LP_WHITE_ALBEDO: f32 = 0.95;
const LP_BLACK_ALBEDO: f32 = 0.05;
const LP_SIDE_ALBEDO: f32 = 0.55;
const SKY_RADIANCE: f32 = 0.9;

/// Light: ambient share plus a sun from this direction (world frame, towards the sun).
const AMBIENT: f32 = 0.35;
const SUN_DIR: [f32; 3] = [0.30, 0.20, 0.932_737_9]; // unit length

/// The marker on the LP's top, in metres from its centre along the LP's length (x) and
/// width (y): an H (two legs along x, a crossbar) inside a square ring, black on white.
/// Both are within the 0.6 m width of the default LP and scale with nothing: a smaller LP
/// shows less of them.
const MARKER_RING_OUTER_M: f32 = 0.25;
const MARKER_RING_INNER_M: f32 = 0.21;
const MARKER_H_HALF_LENGTH_M: f32 = 0.16;
const MARKER_H_LEG_INNER_M: f32 = 0.08;
const MARKER_H_LEG_OUTER_M: f32 = 0.14;
const MARKER_H_BAR_HALF_M: f32 = 0.025;

/// The true poses a frame is rendered from (world frame, ENU).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SceneState {
    pub uav_position_m: [f32; 3],
    pub uav_rotation_xyzw: [f32; 4],
    pub uav_velocity_mps: [f32; 3],
    pub ugv_position_m: [f32; 2],
    pub ugv_yaw_rad: f32,
    pub ugv_velocity_mps: [f32; 2],
}

impl SceneState {
    pub fn from_info(info: &StepInfo) -> Self {
        Self {
            uav_position_m: info.uav.position_m,
            uav_rotation_xyzw: info.uav.rotation_xyzw,
            uav_velocity_mps: info.uav.velocity_mps,
            ugv_position_m: [info.ugv.position_m[0], info.ugv.position_m[1]],
            ugv_yaw_rad: info.ugv.yaw_rad,
            ugv_velocity_mps: [info.ugv.velocity_mps[0], info.ugv.velocity_mps[1]],
        }
    }
}

/// How much of the LP's top the image holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Visibility {
    Full,
    Partial,
    None,
}

/// An axis-aligned box in continuous pixel coordinates: (0, 0) is the top-left corner of
/// the top-left pixel, (width, height) the bottom-right corner of the last one.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PixelBox {
    pub x_min_px: f32,
    pub y_min_px: f32,
    pub x_max_px: f32,
    pub y_max_px: f32,
}

impl PixelBox {
    pub fn center_px(&self) -> [f32; 2] {
        [0.5 * (self.x_min_px + self.x_max_px), 0.5 * (self.y_min_px + self.y_max_px)]
    }
    pub fn width_px(&self) -> f32 {
        self.x_max_px - self.x_min_px
    }
    pub fn height_px(&self) -> f32 {
        self.y_max_px - self.y_min_px
    }
}

/// The truth about the LP in one frame: what a detector should find.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LpLabel {
    pub visibility: Visibility,
    /// The box around the projected corners of the LP's top, clipped to the image;
    /// `None` when none of it is in the image (or a corner is behind the camera).
    pub box_px: Option<PixelBox>,
    /// The projection of the LP's top centre, unclipped (it may lie outside the image);
    /// `None` when it is behind the camera.
    pub center_px: Option<[f32; 2]>,
    /// Depth of the LP's top centre along the optical axis.
    pub depth_m: f32,
}

/// A grey-level image, row-major from the top-left, one byte per pixel, and its label.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub width_px: u32,
    pub height_px: u32,
    pub pixels: Vec<u8>,
    pub label: LpLabel,
    /// The exposure gain this frame was drawn with.
    pub gain: f32,
}

impl Frame {
    pub fn pixel(&self, x: u32, y: u32) -> u8 {
        self.pixels[(y * self.width_px + x) as usize]
    }

    /// Hex FNV-1a hash of the size, the pixels and the label's bit patterns.
    pub fn hash_hex(&self) -> String {
        let mut h = StateHasher::default();
        self.write_hash(&mut h);
        h.hex()
    }

    pub fn write_hash(&self, h: &mut StateHasher) {
        h.write_u32(self.width_px);
        h.write_u32(self.height_px);
        for chunk in self.pixels.chunks(4) {
            let mut word = [0u8; 4];
            word[..chunk.len()].copy_from_slice(chunk);
            h.write_u32(u32::from_le_bytes(word));
        }
        let l = &self.label;
        h.write_u32(l.visibility as u32);
        if let Some(b) = l.box_px {
            h.write_f32s(&[b.x_min_px, b.y_min_px, b.x_max_px, b.y_max_px]);
        }
        if let Some(c) = l.center_px {
            h.write_f32s(&c);
        }
        h.write_f32(l.depth_m);
        h.write_f32(self.gain);
    }
}

type Vec3 = [f32; 3];

fn dot(a: Vec3, b: Vec3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Columns of a rotation matrix: `m[i]` is where the source frame's axis i points.
type Mat3 = [Vec3; 3];

fn mat_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// The transpose times `v`: the inverse rotation.
fn mat_t_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

/// Body-to-world rotation of a unit quaternion (x, y, z, w), as columns.
fn quat_columns(q: [f32; 4]) -> Mat3 {
    let [x, y, z, w] = q;
    [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)],
        [2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)],
        [2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)],
    ]
}

/// An axis-aligned box in the UGV's frame.
#[derive(Clone, Copy, Debug)]
struct Aabb {
    lo: Vec3,
    hi: Vec3,
}

/// What a ray hit first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Surface {
    Sky,
    Ground,
    Chassis,
    Lp,
}

impl Aabb {
    /// Entry distance and the axis of the entered face, for a ray from `o` along `d`
    /// (with `inv` = 1/d), if it enters the box ahead of the origin.
    fn enter(&self, o: Vec3, inv: Vec3) -> Option<(f32, usize)> {
        let mut t_near = f32::NEG_INFINITY;
        let mut t_far = f32::INFINITY;
        let mut axis = 2;
        for i in 0..3 {
            let t0 = (self.lo[i] - o[i]) * inv[i];
            let t1 = (self.hi[i] - o[i]) * inv[i];
            let (a, b) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
            // A ray parallel to a slab gives NaN or infinities: outside the slab never
            // enters, inside it leaves the bounds as they are.
            if a.is_nan() || b.is_nan() {
                if o[i] < self.lo[i] || o[i] > self.hi[i] {
                    return None;
                }
                continue;
            }
            if a > t_near {
                t_near = a;
                axis = i;
            }
            if b < t_far {
                t_far = b;
            }
        }
        (t_near <= t_far && t_near > 0.0).then_some((t_near, axis))
    }
}

/// The camera: its intrinsics and where it sits, and the scene it looks at.
#[derive(Clone, Debug)]
pub struct Camera {
    cfg: CameraConfig,
    geometry: UgvGeometry,
    /// Camera position in the body frame (under the body's centre).
    mount_body_m: Vec3,
    focal_px: f32,
    chassis: Aabb,
    lp: Aabb,
    /// Both boxes together: a ray that misses it hits the ground.
    ugv_bounds: Aabb,
}

impl Camera {
    /// The camera of `sim`, fixed at the bottom of the UAV's body box.
    pub fn new(sim: &SimConfig) -> Result<Self, ConfigError> {
        sim.camera.validate()?;
        let g = sim.ugv.clone();
        let (hl, hw) = (0.5 * g.chassis_length_m, 0.5 * g.chassis_width_m);
        let chassis = Aabb { lo: [-hl, -hw, 0.0], hi: [hl, hw, g.chassis_height_m] };
        let (pl, pw) = (0.5 * g.lp_length_m, 0.5 * g.lp_width_m);
        let lp = Aabb { lo: [-pl, -pw, g.chassis_height_m], hi: [pl, pw, g.lp_top_z_m()] };
        let ugv_bounds = Aabb {
            lo: [-hl.max(pl), -hw.max(pw), 0.0],
            hi: [hl.max(pl), hw.max(pw), g.lp_top_z_m()],
        };
        Ok(Self {
            focal_px: sim.camera.focal_px(),
            cfg: sim.camera.clone(),
            mount_body_m: [0.0, 0.0, -sim.uav.half_extents_m[2]],
            geometry: g,
            chassis,
            lp,
            ugv_bounds,
        })
    }

    pub fn config(&self) -> &CameraConfig {
        &self.cfg
    }
    pub fn focal_px(&self) -> f32 {
        self.focal_px
    }
    /// Width of the LP's top, along the UGV's heading and across it.
    pub fn lp_size_m(&self) -> [f32; 2] {
        [self.geometry.lp_length_m, self.geometry.lp_width_m]
    }

    /// The camera's position relative to the UAV's centre and the direction of the ray
    /// through pixel `(u, v)` (continuous coordinates), both in the world frame, for a
    /// body attitude `uav_rotation_xyzw`; the ray is `K^-1 [u v 1]` rotated to the world,
    /// so its camera-frame depth component is 1 (eq. 11 of the paper).
    pub fn pixel_ray_world(
        &self,
        uav_rotation_xyzw: [f32; 4],
        u_px: f32,
        v_px: f32,
    ) -> (Vec3, Vec3) {
        let body = quat_columns(uav_rotation_xyzw);
        let cam_world: Mat3 = [body[0], neg(body[1]), neg(body[2])];
        let [cx, cy] = self.principal_point_px();
        let ray = [(u_px - cx) / self.focal_px, (v_px - cy) / self.focal_px, 1.0];
        (mat_vec(&body, self.mount_body_m), mat_vec(&cam_world, ray))
    }

    pub fn principal_point_px(&self) -> [f32; 2] {
        [0.5 * self.cfg.image_width_px as f32, 0.5 * self.cfg.image_height_px as f32]
    }

    /// The camera's pose in the UGV's frame: its position, and its axes as columns.
    fn pose_in_ugv(&self, s: &SceneState, shift_s: f32) -> (Vec3, Mat3) {
        let body = quat_columns(s.uav_rotation_xyzw);
        let cam_world: Mat3 = [body[0], neg(body[1]), neg(body[2])];
        let mount = mat_vec(&body, self.mount_body_m);
        let (c, sn) = (fmath::cos(s.ugv_yaw_rad), fmath::sin(s.ugv_yaw_rad));
        let ugv_x = s.ugv_position_m[0] + s.ugv_velocity_mps[0] * shift_s;
        let ugv_y = s.ugv_position_m[1] + s.ugv_velocity_mps[1] * shift_s;
        let rel = [
            s.uav_position_m[0] + s.uav_velocity_mps[0] * shift_s + mount[0] - ugv_x,
            s.uav_position_m[1] + s.uav_velocity_mps[1] * shift_s + mount[1] - ugv_y,
            s.uav_position_m[2] + s.uav_velocity_mps[2] * shift_s + mount[2],
        ];
        // World to UGV: rotate by -yaw about z.
        let to_ugv = |v: Vec3| [c * v[0] + sn * v[1], -sn * v[0] + c * v[1], v[2]];
        (to_ugv(rel), [to_ugv(cam_world[0]), to_ugv(cam_world[1]), to_ugv(cam_world[2])])
    }

    /// Where a point of the UGV's frame lands in the image (unclipped), with its depth.
    fn project_ugv(&self, origin: Vec3, axes: &Mat3, p: Vec3) -> Option<([f32; 2], f32)> {
        let pc = mat_t_vec(axes, [p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]]);
        if pc[2] <= 1e-4 {
            return None;
        }
        let [cx, cy] = self.principal_point_px();
        Some(([cx + self.focal_px * pc[0] / pc[2], cy + self.focal_px * pc[1] / pc[2]], pc[2]))
    }

    /// The true label of the LP in a frame rendered from `s`.
    pub fn label(&self, s: &SceneState) -> LpLabel {
        let (origin, axes) = self.pose_in_ugv(s, 0.0);
        let z = self.geometry.lp_top_z_m();
        let (pl, pw) = (0.5 * self.geometry.lp_length_m, 0.5 * self.geometry.lp_width_m);
        let center = self.project_ugv(origin, &axes, [0.0, 0.0, z]);
        let (w, h) = (self.cfg.image_width_px as f32, self.cfg.image_height_px as f32);
        let mut b = PixelBox {
            x_min_px: f32::INFINITY,
            y_min_px: f32::INFINITY,
            x_max_px: f32::NEG_INFINITY,
            y_max_px: f32::NEG_INFINITY,
        };
        let mut all_in_front = true;
        for corner in [[-pl, -pw, z], [pl, -pw, z], [pl, pw, z], [-pl, pw, z]] {
            match self.project_ugv(origin, &axes, corner) {
                Some(([u, v], _)) => {
                    b.x_min_px = b.x_min_px.min(u);
                    b.y_min_px = b.y_min_px.min(v);
                    b.x_max_px = b.x_max_px.max(u);
                    b.y_max_px = b.y_max_px.max(v);
                }
                None => all_in_front = false,
            }
        }
        let inside = all_in_front
            && b.x_min_px >= 0.0
            && b.y_min_px >= 0.0
            && b.x_max_px <= w
            && b.y_max_px <= h;
        let clipped = PixelBox {
            x_min_px: b.x_min_px.clamp(0.0, w),
            y_min_px: b.y_min_px.clamp(0.0, h),
            x_max_px: b.x_max_px.clamp(0.0, w),
            y_max_px: b.y_max_px.clamp(0.0, h),
        };
        let overlaps = all_in_front && clipped.width_px() > 0.0 && clipped.height_px() > 0.0;
        let (visibility, box_px) = if inside {
            (Visibility::Full, Some(b))
        } else if overlaps {
            (Visibility::Partial, Some(clipped))
        } else {
            (Visibility::None, None)
        };
        LpLabel {
            visibility,
            box_px,
            center_px: center.map(|(c, _)| c),
            depth_m: center.map_or(0.0, |(_, d)| d),
        }
    }

    /// Renders the frame `frame_idx` of the episode `episode_seed` from `s`: the ground's
    /// texture comes from the episode's seed (the same in every frame), the exposure gain
    /// and the noise from the frame's own seed.
    pub fn render(&self, s: &SceneState, episode_seed: u64, frame_idx: u32) -> Frame {
        let mut frame = Frame {
            width_px: 0,
            height_px: 0,
            pixels: Vec::new(),
            label: self.label(s),
            gain: 1.0,
        };
        self.render_into(s, episode_seed, frame_idx, &mut frame);
        frame
    }

    /// [`Camera::render`] into an existing frame, reusing its pixel buffer.
    pub fn render_into(&self, s: &SceneState, episode_seed: u64, frame_idx: u32, out: &mut Frame) {
        let (w, h) = (self.cfg.image_width_px, self.cfg.image_height_px);
        let n = (w * h) as usize;
        let texture_seed = derive_seed(episode_seed, TEXTURE_SALT, 0);
        let mut rng = SimRng::from_seed_and_stream(
            derive_seed(episode_seed, NOISE_SALT, frame_idx as u64),
            Stream::Camera as u64,
        );
        let gain = rng.uniform(self.cfg.gain_min, self.cfg.gain_max);
        let samples = self.cfg.motion_blur_samples.max(1);
        let mut radiance = vec![0.0f32; n];
        for k in 0..samples {
            let shift_s = if samples == 1 {
                0.0
            } else {
                self.cfg.exposure_s * (k as f32 / (samples - 1) as f32 - 0.5)
            };
            self.add_radiance(s, shift_s, texture_seed, &mut radiance);
        }
        let scale = 255.0 * gain / samples as f32;
        let noise = 255.0 * self.cfg.noise_std;
        out.width_px = w;
        out.height_px = h;
        out.pixels.clear();
        out.pixels.reserve(n);
        for r in radiance {
            let mut v = r * scale;
            if noise > 0.0 {
                v += noise * approx_standard_normal(&mut rng);
            }
            // Round half up, saturating at black and white.
            out.pixels.push((v + 0.5).clamp(0.0, 255.0) as u8);
        }
        out.label = self.label(s);
        out.gain = gain;
    }

    /// Adds one render's radiance (at gain 1) from the poses shifted by `shift_s` of motion.
    fn add_radiance(&self, s: &SceneState, shift_s: f32, texture_seed: u64, out: &mut [f32]) {
        let (origin, axes) = self.pose_in_ugv(s, shift_s);
        let (c, sn) = (fmath::cos(s.ugv_yaw_rad), fmath::sin(s.ugv_yaw_rad));
        let ugv_x = s.ugv_position_m[0] + s.ugv_velocity_mps[0] * shift_s;
        let ugv_y = s.ugv_position_m[1] + s.ugv_velocity_mps[1] * shift_s;
        // The sun in the UGV's frame, and the shade of each face the boxes show.
        let sun = [c * SUN_DIR[0] + sn * SUN_DIR[1], -sn * SUN_DIR[0] + c * SUN_DIR[1], SUN_DIR[2]];
        let shade = |axis: usize, d: Vec3| -> f32 {
            // The entered face's normal points against the ray along its axis.
            let sign = if d[axis] > 0.0 { -1.0 } else { 1.0 };
            AMBIENT + (1.0 - AMBIENT) * (sign * sun[axis]).max(0.0)
        };
        let ground_shade = AMBIENT + (1.0 - AMBIENT) * SUN_DIR[2];
        let (w, h) = (self.cfg.image_width_px, self.cfg.image_height_px);
        let [cx, cy] = self.principal_point_px();
        let inv_f = 1.0 / self.focal_px;
        // Only rays through the UGV's box on screen can hit it; the others hit the ground
        // (or the sky) and skip the box tests, which most pixels would pay otherwise.
        let [col_lo, row_lo, col_hi, row_hi] = self.ugv_screen_rect(origin, &axes);
        let mut i = 0;
        for row in 0..h {
            let yn = (row as f32 + 0.5 - cy) * inv_f;
            let row_near_ugv = row >= row_lo && row < row_hi;
            for col in 0..w {
                let xn = (col as f32 + 0.5 - cx) * inv_f;
                let d = mat_vec(&axes, [xn, yn, 1.0]);
                let mut hit = (Surface::Sky, f32::INFINITY, 2);
                if d[2] < 0.0 {
                    hit = (Surface::Ground, -origin[2] * (1.0 / d[2]), 2);
                }
                if row_near_ugv && col >= col_lo && col < col_hi {
                    let inv = [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]];
                    if let Some((t, axis)) = self.chassis.enter(origin, inv) {
                        if t < hit.1 {
                            hit = (Surface::Chassis, t, axis);
                        }
                    }
                    if let Some((t, axis)) = self.lp.enter(origin, inv) {
                        if t < hit.1 {
                            hit = (Surface::Lp, t, axis);
                        }
                    }
                }
                let (surface, t, axis) = hit;
                let p = [origin[0] + t * d[0], origin[1] + t * d[1], origin[2] + t * d[2]];
                out[i] += match surface {
                    Surface::Sky => SKY_RADIANCE,
                    Surface::Ground => {
                        let gx = ugv_x + c * p[0] - sn * p[1];
                        let gy = ugv_y + sn * p[0] + c * p[1];
                        ground_shade * ground_albedo(texture_seed, gx, gy)
                    }
                    Surface::Chassis => shade(axis, d) * CHASSIS_ALBEDO,
                    Surface::Lp if axis == 2 && d[2] < 0.0 => {
                        ground_shade * marker_albedo(p[0], p[1])
                    }
                    Surface::Lp => shade(axis, d) * LP_SIDE_ALBEDO,
                };
                i += 1;
            }
        }
    }

    /// Columns and rows `[col_lo, row_lo, col_hi, row_hi)` whose pixel centres may see the
    /// UGV: the bounds of its box's projected corners (the projection of a box in front of
    /// the camera lies within them), a pixel wider each way; the whole image when a corner
    /// is behind the camera.
    fn ugv_screen_rect(&self, origin: Vec3, axes: &Mat3) -> [u32; 4] {
        let (w, h) = (self.cfg.image_width_px, self.cfg.image_height_px);
        let (lo, hi) = (self.ugv_bounds.lo, self.ugv_bounds.hi);
        let (mut u_lo, mut v_lo, mut u_hi, mut v_hi) =
            (f32::INFINITY, f32::INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY);
        for k in 0..8 {
            let corner = [
                if k & 1 == 0 { lo[0] } else { hi[0] },
                if k & 2 == 0 { lo[1] } else { hi[1] },
                if k & 4 == 0 { lo[2] } else { hi[2] },
            ];
            let Some(([u, v], _)) = self.project_ugv(origin, axes, corner) else {
                return [0, 0, w, h];
            };
            (u_lo, v_lo, u_hi, v_hi) = (u_lo.min(u), v_lo.min(v), u_hi.max(u), v_hi.max(v));
        }
        let to_index =
            |x: f32, n: u32| (x.clamp(-1.0, n as f32 + 1.0) as i64).clamp(0, n as i64) as u32;
        [
            to_index(u_lo - 1.0, w),
            to_index(v_lo - 1.0, h),
            to_index(u_hi + 2.0, w),
            to_index(v_hi + 2.0, h),
        ]
    }
}

/// One frame's worth of an episode: the control step it was taken at and the poses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordedScene {
    pub step_idx: u32,
    /// Height of the UAV's centre above the LP's top.
    pub height_above_lp_m: f32,
    pub scene: SceneState,
}

/// Flies one episode from `seed` with `controller` and keeps the scene after the reset and
/// after every control step: frames to render, e.g. for `landing-lab vision render`.
pub fn record_scenes(
    env: &mut crate::env::LandingEnv,
    controller: &mut dyn crate::evaluate::Controller,
    seed: u64,
) -> Vec<RecordedScene> {
    controller.reset();
    let mut obs = env.reset(seed);
    let keep = |info: &StepInfo| RecordedScene {
        step_idx: info.step_idx,
        height_above_lp_m: info.truth.dz_m,
        scene: SceneState::from_info(info),
    };
    let mut scenes = vec![keep(&env.info())];
    while let Ok(r) = env.step(controller.act(&obs)) {
        scenes.push(keep(&r.info));
        if r.terminated || r.truncated {
            break;
        }
        obs = r.observation;
    }
    scenes
}

fn neg(v: Vec3) -> Vec3 {
    [-v[0], -v[1], -v[2]]
}

/// The LP top's albedo at (x, y) metres from its centre: the H and the ring are black.
fn marker_albedo(x: f32, y: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let ring = ax.max(ay);
    let in_ring = (MARKER_RING_INNER_M..=MARKER_RING_OUTER_M).contains(&ring);
    let in_legs =
        ax <= MARKER_H_HALF_LENGTH_M && (MARKER_H_LEG_INNER_M..=MARKER_H_LEG_OUTER_M).contains(&ay);
    let in_bar = ax <= MARKER_H_BAR_HALF_M && ay <= MARKER_H_LEG_INNER_M;
    if in_ring || in_legs || in_bar {
        LP_BLACK_ALBEDO
    } else {
        LP_WHITE_ALBEDO
    }
}

/// Integer hash of a grid cell to [0, 1).
fn cell_unit(seed: u64, ix: i32, iy: i32) -> f32 {
    let v = derive_seed(seed, ix as u32 as u64, iy as u32 as u64);
    (v >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

/// The floor of `x` as an integer, exact for |x| < 2^31 (a cast truncates towards zero,
/// so negative non-integers step down one); the cells of ground this far out look alike.
fn floor_i32(x: f32) -> i32 {
    let i = x as i32;
    if (i as f32) > x {
        i - 1
    } else {
        i
    }
}

/// Procedural ground: a checker of tiles with random brightness and finer cells.
fn ground_albedo(seed: u64, x: f32, y: f32) -> f32 {
    let (tx, ty) = (floor_i32(x / TILE_M), floor_i32(y / TILE_M));
    let (fx, fy) = (floor_i32(x / CELL_M), floor_i32(y / CELL_M));
    let checker = if (tx + ty) & 1 == 0 { 0.05 } else { 0.0 };
    0.28 + checker + 0.22 * cell_unit(seed, tx, ty) + 0.08 * cell_unit(seed ^ 1, fx, fy)
}

/// A standard normal, near enough for sensor noise and far cheaper than Box–Muller:
/// the sum of four 16-bit uniforms (Irwin–Hall), centred and scaled to unit variance.
fn approx_standard_normal(rng: &mut SimRng) -> f32 {
    let bits = rng.next_u64();
    let mut sum = 0u32;
    for k in 0..4 {
        sum += ((bits >> (16 * k)) & 0xffff) as u32;
    }
    // Each uniform has variance 1/12 of 65536^2; four of them 1/3; +2 centres the sum.
    let centred = (sum as f32 + 2.0) / 65536.0 - 2.0;
    centred * 1.732_050_8
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level_scene(height_m: f32) -> (SimConfig, SceneState) {
        let cfg = SimConfig::default();
        let z = cfg.ugv.lp_top_z_m() + height_m + cfg.uav.half_extents_m[2];
        let s = SceneState {
            uav_position_m: [0.0, 0.0, z],
            uav_rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
            ..SceneState::default()
        };
        (cfg, s)
    }

    #[test]
    fn the_boxes_centre_is_the_projection_of_the_lp_centre() {
        let (cfg, mut s) = level_scene(2.0);
        let cam = Camera::new(&cfg).unwrap();
        // Off-centre, yawed UGV, level camera: the LP's top is parallel to the image.
        s.ugv_position_m = [0.4, -0.3];
        s.ugv_yaw_rad = 0.6;
        let label = cam.label(&s);
        assert_eq!(label.visibility, Visibility::Full);
        let b = label.box_px.unwrap().center_px();
        let c = label.center_px.unwrap();
        assert!((b[0] - c[0]).abs() < 1e-3 && (b[1] - c[1]).abs() < 1e-3, "{b:?} vs {c:?}");
        // Straight below: the image centre, 2 m deep.
        let (_, s0) = level_scene(2.0);
        let l0 = cam.label(&s0);
        assert_eq!(l0.center_px.unwrap(), [40.0, 30.0]);
        assert!((l0.depth_m - 2.0).abs() < 1e-5);
        // The UGV east of the UAV is to the image's right (body x is forward, image x).
        s.ugv_yaw_rad = 0.0;
        s.ugv_position_m = [0.5, 0.0];
        assert!(cam.label(&s).center_px.unwrap()[0] > 40.0);
        // ...and north (body left) is up the image.
        s.ugv_position_m = [0.0, 0.5];
        assert!(cam.label(&s).center_px.unwrap()[1] < 30.0);
    }

    #[test]
    fn rolling_the_uav_shifts_the_image() {
        let (cfg, level) = level_scene(2.0);
        let cam = Camera::new(&cfg).unwrap();
        let roll = 0.1f32;
        let mut rolled = level;
        rolled.uav_rotation_xyzw = [fmath::sin(0.5 * roll), 0.0, 0.0, fmath::cos(0.5 * roll)];
        let (a, b) = (cam.label(&level).center_px.unwrap(), cam.label(&rolled).center_px.unwrap());
        // Rolling right (about body x, the left side up) turns the camera towards the
        // body's left, so the point below moves down the image (towards the body's
        // right) by about f tan(roll).
        let want = cam.focal_px() * fmath::tan(roll);
        assert!((b[1] - a[1] - want).abs() < 1.0, "{a:?} -> {b:?}, want a shift of {want}");
        assert!((a[0] - b[0]).abs() < 1e-3);
        assert_ne!(cam.render(&level, 1, 0).pixels, cam.render(&rolled, 1, 0).pixels);
    }

    #[test]
    fn the_lp_and_its_marker_are_seen_from_above() {
        let (mut cfg, s) = level_scene(1.0);
        cfg.camera.noise_std = 0.0;
        (cfg.camera.gain_min, cfg.camera.gain_max) = (1.0, 1.0);
        let cam = Camera::new(&cfg).unwrap();
        let f = cam.render(&s, 3, 0);
        assert_eq!(f.pixels.len(), 80 * 60);
        let b = f.label.box_px.unwrap();
        // White plate between the ring and the edge, black H leg, darker ground far out.
        let focal = cam.focal_px();
        let px =
            |x_m: f32, y_m: f32| f.pixel((40.0 + focal * x_m) as u32, (30.0 - focal * y_m) as u32);
        assert!(px(0.0, 0.27) > 200, "plate {}", px(0.0, 0.27));
        assert!(px(0.0, 0.11) < 40, "H leg {}", px(0.0, 0.11));
        assert!(f.pixel(0, 0) < 180 && f.pixel(0, 0) > 40);
        assert!(b.x_min_px > 0.0 && b.x_max_px < 80.0);
    }

    #[test]
    fn frames_are_deterministic_and_noise_differs_by_frame() {
        let (cfg, s) = level_scene(3.0);
        let cam = Camera::new(&cfg).unwrap();
        assert_eq!(cam.render(&s, 5, 2), cam.render(&s, 5, 2));
        assert_ne!(cam.render(&s, 5, 2).pixels, cam.render(&s, 5, 3).pixels);
        // Another episode, another ground.
        assert_ne!(cam.render(&s, 6, 2).pixels, cam.render(&s, 5, 2).pixels);
    }

    #[test]
    fn the_lp_out_of_view_is_labelled_none_and_at_the_edge_partial() {
        let (cfg, mut s) = level_scene(1.0);
        let cam = Camera::new(&cfg).unwrap();
        s.ugv_position_m = [20.0, 0.0];
        let far = cam.label(&s);
        assert_eq!((far.visibility, far.box_px), (Visibility::None, None));
        s.ugv_position_m = [0.85, 0.0]; // the footprint reaches 0.84 m ahead
        let edge = cam.label(&s);
        assert_eq!(edge.visibility, Visibility::Partial);
        assert_eq!(edge.box_px.unwrap().x_max_px, 80.0);
    }

    #[test]
    fn motion_blur_smears_a_moving_scene() {
        let (mut cfg, mut s) = level_scene(1.0);
        cfg.camera.noise_std = 0.0;
        (cfg.camera.gain_min, cfg.camera.gain_max) = (1.0, 1.0);
        s.uav_velocity_mps = [2.0, 0.0, 0.0];
        let sharp = Camera::new(&cfg).unwrap().render(&s, 1, 0);
        cfg.camera.motion_blur_samples = 5;
        cfg.camera.exposure_s = 0.05;
        let blurred = Camera::new(&cfg).unwrap().render(&s, 1, 0);
        assert_ne!(sharp.pixels, blurred.pixels);
        assert_eq!(sharp.label, blurred.label);
    }

    #[test]
    fn bad_cameras_are_refused_by_field() {
        type Spoil = fn(&mut CameraConfig);
        let cases: [(&str, Spoil); 6] = [
            ("camera.image_width_px", |c| c.image_width_px = 0),
            ("camera.image_height_px", |c| c.image_height_px = 0),
            ("camera.image_width_px", |c| c.image_width_px = 100_000),
            ("camera.fov_deg", |c| c.fov_deg = 0.0),
            ("camera.gain_max", |c| c.gain_max = 0.5),
            ("camera.motion_blur_samples", |c| c.motion_blur_samples = 0),
        ];
        for (field, spoil) in cases {
            let mut cfg = SimConfig::default();
            spoil(&mut cfg.camera);
            assert_eq!(Camera::new(&cfg).unwrap_err().field, field);
            assert_eq!(cfg.validate().unwrap_err().field, field);
        }
        let mut cfg = SimConfig::default();
        cfg.camera.noise_std = f32::NAN;
        assert_eq!(cfg.validate().unwrap_err().field, "camera.noise_std");
    }

    #[test]
    fn a_config_stored_before_the_camera_grew_reads_with_todays_defaults() {
        let old = r#"{"camera": {"fov_deg": 80.0, "image_width_px": 640, "image_height_px": 480}}"#;
        let cfg = SimConfig::from_json(old).unwrap();
        assert_eq!((cfg.camera.image_width_px, cfg.camera.image_height_px), (640, 480));
        assert_eq!(cfg.camera.noise_std, CameraConfig::default().noise_std);
    }
}
