//! The three-d scene of the live view: ground, UGV with its landing pad, UAV, trails,
//! the downward camera's frustum and a chase camera. It knows nothing of the simulation
//! but the UGV's sizes: it draws whatever [`SceneFrame`] it is given, in the world frame
//! (ENU, z up, metres).

use landing_sim::config::UgvGeometry;
use three_d::*;

/// Everything the scene needs to draw one frame.
pub struct SceneFrame<'a> {
    pub uav_position_m: [f32; 3],
    pub uav_rotation_xyzw: [f32; 4],
    pub ugv_position_m: [f32; 3],
    pub ugv_yaw_rad: f32,
    pub uav_trail_m: &'a [[f32; 3]],
    pub ugv_trail_m: &'a [[f32; 3]],
}

/// Sizes the scene takes from the simulator's configuration.
#[derive(Clone, Debug)]
pub struct SceneGeometry {
    /// The UGV and its landing pad (chassis, pad, safe zone).
    pub ugv: UgvGeometry,
    /// Half of the downward camera's full horizontal field of view (along body x).
    pub camera_half_angle_rad: f32,
    /// Image height over width: the footprint's body-y half-extent is the x one times this.
    pub camera_aspect: f32,
}

/// The mouse-driven orbit of the chase camera around the UGV.
#[derive(Clone, Copy, Debug)]
pub struct ChaseOrbit {
    /// Azimuth relative to "behind the UGV".
    pub yaw_offset_rad: f32,
    /// Elevation above the horizon.
    pub pitch_rad: f32,
    /// Multiplies the automatic distance (which grows with the UAV-UGV separation).
    pub zoom: f32,
}

impl Default for ChaseOrbit {
    fn default() -> Self {
        Self { yaw_offset_rad: 0.5, pitch_rad: 0.45, zoom: 1.0 }
    }
}

impl ChaseOrbit {
    /// Turns pixel drags into angles; pitch stays between just above the ground and
    /// just short of straight down so the up vector never degenerates.
    pub fn drag(&mut self, dx_px: f32, dy_px: f32) {
        self.yaw_offset_rad -= dx_px * 0.008;
        self.pitch_rad = (self.pitch_rad + dy_px * 0.006).clamp(0.05, 1.5);
    }

    pub fn zoom_by(&mut self, factor: f32) {
        self.zoom = (self.zoom * factor).clamp(0.2, 8.0);
    }
}

const GROUND_HALF_SIZE_M: f32 = 60.0;
/// The grid stops short of the horizon, where thin lines only alias into moire.
const GRID_HALF_SIZE_M: f32 = 20.0;
const GRID_SPACING_M: f32 = 1.0;
const LINE_RADIUS_M: f32 = 0.012;
const TRAIL_RADIUS_M: f32 = 0.012;
const UAV_ARM_M: f32 = 0.17;
const UAV_ROTOR_RADIUS_M: f32 = 0.1;

pub struct Scene {
    context: Context,
    camera: Camera,
    ambient: AmbientLight,
    sun: DirectionalLight,
    ground: Gm<Mesh, ColorMaterial>,
    grid: Gm<InstancedMesh, ColorMaterial>,
    ugv_chassis: Gm<Mesh, PhysicalMaterial>,
    ugv_wheels: Gm<InstancedMesh, PhysicalMaterial>,
    ugv_wheel_caps: Gm<InstancedMesh, PhysicalMaterial>,
    landing_pad: Gm<Mesh, PhysicalMaterial>,
    safe_zone: Gm<InstancedMesh, ColorMaterial>,
    uav_body: Gm<Mesh, PhysicalMaterial>,
    uav_arms: Gm<InstancedMesh, PhysicalMaterial>,
    uav_rotors: Gm<InstancedMesh, ColorMaterial>,
    uav_trail: Gm<InstancedMesh, ColorMaterial>,
    ugv_trail: Gm<InstancedMesh, ColorMaterial>,
    frustum: Gm<InstancedMesh, ColorMaterial>,
    geometry: SceneGeometry,
    uav_trail_len: usize,
    ugv_trail_len: usize,
    /// Smoothed UGV heading the chase camera follows, so turns do not whip the view.
    chase_yaw_rad: Option<f32>,
}

fn wheel_radius_m(g: &UgvGeometry) -> f32 {
    (g.chassis_height_m * 0.42).max(0.05)
}

fn vec3_of(p: [f32; 3]) -> Vec3 {
    vec3(p[0], p[1], p[2])
}

fn lit(context: &Context, albedo: Srgba, roughness: f32, metallic: f32) -> PhysicalMaterial {
    PhysicalMaterial::new_opaque(
        context,
        &CpuMaterial { albedo, roughness, metallic, ..Default::default() },
    )
}

fn unlit(context: &Context, color: Srgba) -> ColorMaterial {
    ColorMaterial::new_opaque(context, &CpuMaterial { albedo: color, ..Default::default() })
}

/// A box centred at `center` with the given full sizes, in a unit cube's frame.
fn box_transform(center: Vec3, size: Vec3) -> Mat4 {
    Mat4::from_translation(center)
        * Mat4::from_nonuniform_scale(size.x / 2.0, size.y / 2.0, size.z / 2.0)
}

/// The transform that turns three-d's unit cylinder (x in [0,1], radius 1) into a rod
/// from `a` to `b`.
fn segment_transform(a: Vec3, b: Vec3, radius_m: f32) -> Mat4 {
    let d = b - a;
    let length = d.magnitude();
    if length < 1e-6 {
        return Mat4::from_translation(a) * Mat4::from_scale(0.0);
    }
    let rotation: Mat4 = Quat::from_arc(Vec3::unit_x(), d / length, Some(Vec3::unit_z())).into();
    Mat4::from_translation(a) * rotation * Mat4::from_nonuniform_scale(length, radius_m, radius_m)
}

fn rods(segments: &[(Vec3, Vec3)], radius_m: f32) -> Instances {
    Instances {
        transformations: segments.iter().map(|&(a, b)| segment_transform(a, b, radius_m)).collect(),
        ..Default::default()
    }
}

/// Rods joining consecutive points of a trail.
fn strip(points: &[[f32; 3]], radius_m: f32) -> Instances {
    let segments: Vec<(Vec3, Vec3)> =
        points.windows(2).map(|w| (vec3_of(w[0]), vec3_of(w[1]))).collect();
    rods(&segments, radius_m)
}

/// The four edges of an axis-aligned rectangle in the plane z = `z`.
fn rectangle(half_x: f32, half_y: f32, z: f32) -> Vec<(Vec3, Vec3)> {
    let c = [
        vec3(-half_x, -half_y, z),
        vec3(half_x, -half_y, z),
        vec3(half_x, half_y, z),
        vec3(-half_x, half_y, z),
    ];
    (0..4).map(|i| (c[i], c[(i + 1) % 4])).collect()
}

fn grid_lines() -> Vec<(Vec3, Vec3)> {
    let n = (GRID_HALF_SIZE_M / GRID_SPACING_M) as i32;
    let h = GRID_HALF_SIZE_M;
    let mut lines = Vec::new();
    for i in -n..=n {
        let c = i as f32 * GRID_SPACING_M;
        lines.push((vec3(c, -h, 0.002), vec3(c, h, 0.002)));
        lines.push((vec3(-h, c, 0.002), vec3(h, c, 0.002)));
    }
    lines
}

impl Scene {
    pub fn new(context: &Context, geometry: SceneGeometry) -> Self {
        let camera = Camera::new_perspective(
            Viewport::new_at_origo(1, 1),
            vec3(-4.0, -2.0, 3.0),
            vec3(0.0, 0.0, 0.0),
            Vec3::unit_z(),
            degrees(50.0),
            0.05,
            400.0,
        );
        let ambient = AmbientLight::new(context, 0.45, Srgba::WHITE);
        let sun = DirectionalLight::new(context, 2.2, Srgba::WHITE, vec3(-0.4, 0.3, -1.0));

        // Unlit: a flat plane under a directional light is one colour anyway, and the
        // ground covers most pixels, where a PBR shader is the frame's main cost.
        let mut ground = Gm::new(
            Mesh::new(context, &CpuMesh::square()),
            unlit(context, Srgba::new(150, 170, 140, 255)),
        );
        ground.set_transformation(Mat4::from_scale(GROUND_HALF_SIZE_M));

        let grid = Gm::new(
            InstancedMesh::new(context, &rods(&grid_lines(), LINE_RADIUS_M), &CpuMesh::cylinder(4)),
            unlit(context, Srgba::new(88, 102, 84, 255)),
        );

        let ugv_chassis = Gm::new(
            Mesh::new(context, &CpuMesh::cube()),
            lit(context, Srgba::new(52, 84, 150, 255), 0.6, 0.2),
        );
        let ugv_wheels = Gm::new(
            InstancedMesh::new(context, &Instances::default(), &CpuMesh::cylinder(16)),
            lit(context, Srgba::new(30, 30, 30, 255), 0.9, 0.0),
        );
        let ugv_wheel_caps = Gm::new(
            InstancedMesh::new(context, &Instances::default(), &CpuMesh::circle(16)),
            lit(context, Srgba::new(45, 45, 45, 255), 0.9, 0.0),
        );
        let landing_pad = Gm::new(
            Mesh::new(context, &CpuMesh::cube()),
            lit(context, Srgba::new(240, 140, 30, 255), 0.7, 0.0),
        );
        let safe_zone = Gm::new(
            InstancedMesh::new(context, &Instances::default(), &CpuMesh::cylinder(4)),
            unlit(context, Srgba::new(20, 200, 70, 255)),
        );

        let uav_body = Gm::new(
            Mesh::new(context, &CpuMesh::cube()),
            lit(context, Srgba::new(200, 30, 40, 255), 0.5, 0.3),
        );
        let uav_arms = Gm::new(
            InstancedMesh::new(context, &Instances::default(), &CpuMesh::cylinder(8)),
            lit(context, Srgba::new(60, 60, 66, 255), 0.6, 0.4),
        );
        let uav_rotors = Gm::new(
            InstancedMesh::new(context, &Instances::default(), &CpuMesh::circle(24)),
            unlit(context, Srgba::new(40, 40, 48, 255)),
        );

        let uav_trail = Gm::new(
            InstancedMesh::new(context, &Instances::default(), &CpuMesh::cylinder(4)),
            unlit(context, Srgba::new(230, 50, 60, 255)),
        );
        let ugv_trail = Gm::new(
            InstancedMesh::new(context, &Instances::default(), &CpuMesh::cylinder(4)),
            unlit(context, Srgba::new(40, 90, 220, 255)),
        );
        let frustum = Gm::new(
            InstancedMesh::new(context, &Instances::default(), &CpuMesh::cylinder(4)),
            unlit(context, Srgba::new(250, 220, 40, 255)),
        );

        let mut scene = Self {
            context: context.clone(),
            camera,
            ambient,
            sun,
            ground,
            grid,
            ugv_chassis,
            ugv_wheels,
            ugv_wheel_caps,
            landing_pad,
            safe_zone,
            uav_body,
            uav_arms,
            uav_rotors,
            uav_trail,
            ugv_trail,
            frustum,
            geometry: geometry.clone(),
            uav_trail_len: 0,
            ugv_trail_len: 0,
            chase_yaw_rad: None,
        };
        scene.set_geometry(geometry);
        scene
    }

    /// Rebuilds the parts whose shape depends on the configuration.
    pub fn set_geometry(&mut self, geometry: SceneGeometry) {
        self.geometry = geometry;
        let g = self.geometry.ugv.clone();
        let (half_l, half_w) = (g.chassis_length_m / 2.0, g.chassis_width_m / 2.0);
        let wheel_radius_m = wheel_radius_m(&g);
        let wheel_width_m = 0.07;
        let mut wheels = Vec::new();
        for sx in [-1.0f32, 1.0] {
            for sy in [-1.0f32, 1.0] {
                let centre =
                    vec3(sx * half_l * 0.7, sy * (half_w + wheel_width_m / 2.0), wheel_radius_m);
                let a = centre - vec3(0.0, wheel_width_m / 2.0, 0.0);
                let b = centre + vec3(0.0, wheel_width_m / 2.0, 0.0);
                wheels.push((a, b));
            }
        }
        self.ugv_wheels.set_instances(&rods(&wheels, wheel_radius_m));
        // Discs closing both ends of each wheel's tube (circles face +z; turn them to face y).
        let caps: Vec<Mat4> = wheels
            .iter()
            .flat_map(|&(a, b)| [a, b])
            .map(|c| {
                Mat4::from_translation(c)
                    * Mat4::from_angle_x(degrees(90.0))
                    * Mat4::from_scale(wheel_radius_m)
            })
            .collect();
        self.ugv_wheel_caps
            .set_instances(&Instances { transformations: caps, ..Default::default() });

        let lp_top = self.lp_top_m();
        let f = g.safe_zone_fraction;
        let outline = rectangle(g.lp_length_m * f / 2.0, g.lp_width_m * f / 2.0, lp_top + 0.004);
        self.safe_zone.set_instances(&rods(&outline, 0.012));

        let arms: Vec<(Vec3, Vec3)> = [(1.0f32, 1.0f32), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
            .iter()
            .map(|&(sx, sy)| (Vec3::zero(), vec3(sx * UAV_ARM_M, sy * UAV_ARM_M, 0.0)))
            .collect();
        self.uav_arms.set_instances(&rods(&arms, 0.012));
        let rotors: Vec<Mat4> = arms
            .iter()
            .map(|&(_, tip)| {
                Mat4::from_translation(tip + vec3(0.0, 0.0, 0.03))
                    * Mat4::from_scale(UAV_ROTOR_RADIUS_M)
            })
            .collect();
        self.uav_rotors.set_instances(&Instances { transformations: rotors, ..Default::default() });
    }

    /// Height of the landing pad's surface above the ground.
    fn lp_top_m(&self) -> f32 {
        self.geometry.ugv.lp_top_z_m()
    }

    /// Makes the chase camera jump to the UGV's heading on the next frame (after a reset).
    pub fn forget_heading(&mut self) {
        self.chase_yaw_rad = None;
    }

    pub fn render(
        &mut self,
        frame: &SceneFrame,
        orbit: &ChaseOrbit,
        width_px: u32,
        height_px: u32,
    ) {
        let g = self.geometry.ugv.clone();
        let (camera_half_angle_rad, camera_aspect) =
            (self.geometry.camera_half_angle_rad, self.geometry.camera_aspect);
        let ugv_pos = vec3_of(frame.ugv_position_m);
        let uav_pos = vec3_of(frame.uav_position_m);
        let q = frame.uav_rotation_xyzw;
        let uav_rotation = Quat::new(q[3], q[0], q[1], q[2]);
        let ugv_pose = Mat4::from_translation(vec3(ugv_pos.x, ugv_pos.y, 0.0))
            * Mat4::from_angle_z(radians(frame.ugv_yaw_rad));
        let uav_pose = Mat4::from_translation(uav_pos) * Mat4::from(uav_rotation);

        // The simulator's chassis is a box from the ground up; wheels are decoration
        // on its sides. The pad is a thin slab on top.
        self.ugv_chassis.set_transformation(
            ugv_pose
                * box_transform(
                    vec3(0.0, 0.0, g.chassis_height_m / 2.0),
                    vec3(g.chassis_length_m, g.chassis_width_m, g.chassis_height_m),
                ),
        );
        self.landing_pad.set_transformation(
            ugv_pose
                * box_transform(
                    vec3(0.0, 0.0, g.chassis_height_m + g.lp_thickness_m / 2.0),
                    vec3(g.lp_length_m, g.lp_width_m, g.lp_thickness_m),
                ),
        );
        self.ugv_wheels.set_transformation(ugv_pose);
        self.ugv_wheel_caps.set_transformation(ugv_pose);
        self.safe_zone.set_transformation(ugv_pose);

        self.uav_body
            .set_transformation(uav_pose * box_transform(Vec3::zero(), vec3(0.16, 0.12, 0.06)));
        self.uav_arms.set_transformation(uav_pose);
        self.uav_rotors.set_transformation(uav_pose);

        if frame.uav_trail_m.len() != self.uav_trail_len {
            self.uav_trail_len = frame.uav_trail_m.len();
            self.uav_trail.set_instances(&strip(frame.uav_trail_m, TRAIL_RADIUS_M));
        }
        if frame.ugv_trail_m.len() != self.ugv_trail_len {
            self.ugv_trail_len = frame.ugv_trail_m.len();
            let lifted: Vec<[f32; 3]> =
                frame.ugv_trail_m.iter().map(|p| [p[0], p[1], 0.01]).collect();
            self.ugv_trail.set_instances(&strip(&lifted, TRAIL_RADIUS_M));
        }
        self.frustum.set_instances(&rods(
            &frustum_edges(uav_pos, uav_rotation, camera_half_angle_rad, camera_aspect),
            0.008,
        ));

        // Ground and grid travel with the UGV in whole grid cells, so the grid looks
        // fixed to the world however far the UGV drives.
        let cell = |v: f32| (v / GRID_SPACING_M).round() * GRID_SPACING_M;
        let ground_centre = vec3(cell(ugv_pos.x), cell(ugv_pos.y), 0.0);
        self.ground.set_transformation(
            Mat4::from_translation(ground_centre) * Mat4::from_scale(GROUND_HALF_SIZE_M),
        );
        self.grid.set_transformation(Mat4::from_translation(ground_centre));

        self.place_camera(uav_pos, ugv_pos, frame.ugv_yaw_rad, orbit, width_px, height_px);

        let screen = RenderTarget::screen(&self.context, width_px, height_px);
        screen.clear(ClearState::color_and_depth(0.70, 0.80, 0.90, 1.0, 1.0));
        let mut objects: Vec<&dyn Object> = vec![
            &self.ground,
            &self.grid,
            &self.ugv_chassis,
            &self.ugv_wheels,
            &self.ugv_wheel_caps,
            &self.landing_pad,
            &self.safe_zone,
            &self.uav_body,
            &self.uav_arms,
            &self.uav_rotors,
            &self.frustum,
        ];
        if self.uav_trail_len >= 2 {
            objects.push(&self.uav_trail);
        }
        if self.ugv_trail_len >= 2 {
            objects.push(&self.ugv_trail);
        }
        screen.render(&self.camera, objects, &[&self.ambient, &self.sun]);
    }

    /// Chase camera: behind the UGV (following its smoothed heading), looking at a point
    /// between the UGV and the UAV, far enough back that both stay in view.
    fn place_camera(
        &mut self,
        uav: Vec3,
        ugv: Vec3,
        ugv_yaw_rad: f32,
        orbit: &ChaseOrbit,
        width_px: u32,
        height_px: u32,
    ) {
        let yaw = match self.chase_yaw_rad {
            None => ugv_yaw_rad,
            Some(prev) => {
                let mut d = ugv_yaw_rad - prev;
                while d > std::f32::consts::PI {
                    d -= 2.0 * std::f32::consts::PI;
                }
                while d < -std::f32::consts::PI {
                    d += 2.0 * std::f32::consts::PI;
                }
                prev + d * 0.05
            }
        };
        self.chase_yaw_rad = Some(yaw);
        let ugv_ground = vec3(ugv.x, ugv.y, 0.3);
        let target = ugv_ground + (uav - ugv_ground) * 0.45;
        let separation = (uav - ugv_ground).magnitude();
        let distance = (3.0 + separation * 1.3).min(60.0) * orbit.zoom;
        let azimuth = yaw + std::f32::consts::PI + orbit.yaw_offset_rad;
        let offset = vec3(
            orbit.pitch_rad.cos() * azimuth.cos(),
            orbit.pitch_rad.cos() * azimuth.sin(),
            orbit.pitch_rad.sin(),
        ) * distance;
        self.camera.set_viewport(Viewport::new_at_origo(width_px.max(1), height_px.max(1)));
        self.camera.set_view(target + offset, target, Vec3::unit_z());
    }
}

/// The edges of the downward camera's view pyramid: four rays from the UAV to where
/// they meet the ground (or 30 m out when they point above the horizon), and the
/// footprint joining those points.
fn frustum_edges(
    apex: Vec3,
    rotation: Quat,
    half_angle_rad: f32,
    aspect: f32,
) -> Vec<(Vec3, Vec3)> {
    let tx = half_angle_rad.tan();
    let ty = tx * aspect;
    let corners_body =
        [vec3(tx, ty, -1.0), vec3(tx, -ty, -1.0), vec3(-tx, -ty, -1.0), vec3(-tx, ty, -1.0)];
    let ends: Vec<Vec3> = corners_body
        .iter()
        .map(|&c| {
            let dir = rotation.rotate_vector(c).normalize();
            let reach = if dir.z < -1e-3 { (apex.z / -dir.z).min(30.0) } else { 30.0 };
            apex + dir * reach.max(0.0)
        })
        .collect();
    let mut edges: Vec<(Vec3, Vec3)> = ends.iter().map(|&e| (apex, e)).collect();
    for i in 0..4 {
        edges.push((ends[i] + vec3(0.0, 0.0, 0.01), ends[(i + 1) % 4] + vec3(0.0, 0.0, 0.01)));
    }
    edges
}
