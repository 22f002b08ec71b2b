//! The rapier world: ground, the UGV (kinematic) with its landing platform, and
//! the UAV (dynamic). Only this module touches rapier's sets and pipeline.

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;

use crate::config::SimConfig;
use crate::quadrotor::Wrench;
use crate::trajectory::UgvPlanarState;
use crate::GRAVITY_MPS2;

/// Which colliders the UAV touches after a physics step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Contacts {
    pub lp: bool,
    pub chassis: bool,
    pub ground: bool,
}

impl Contacts {
    pub fn any(&self) -> bool {
        self.lp || self.chassis || self.ground
    }
}

pub struct SimWorld {
    pw: PhysicsWorld,
    uav: RigidBodyHandle,
    ugv: RigidBodyHandle,
    uav_collider: ColliderHandle,
    lp_collider: ColliderHandle,
    chassis_collider: ColliderHandle,
    ground_collider: ColliderHandle,
}

fn ugv_pose(s: &UgvPlanarState) -> Pose {
    Pose::from_parts(Vector::new(s.x_m, s.y_m, 0.0), Rotation::from_rotation_z(s.yaw_rad))
}

impl SimWorld {
    /// Builds the world with the UGV at `ugv` and the UAV at rest at `uav_position_m`.
    pub fn new(
        cfg: &SimConfig,
        ugv: &UgvPlanarState,
        uav_position_m: Vector,
        uav_yaw_rad: f32,
    ) -> Self {
        let mut pw = PhysicsWorld::new();
        pw.gravity = Vector::new(0.0, 0.0, -GRAVITY_MPS2);
        pw.integration_parameters.dt = 1.0 / cfg.physics_hz;

        let ground = pw.colliders.insert(
            ColliderBuilder::cuboid(200.0, 200.0, 0.5)
                .translation(Vector::new(0.0, 0.0, -0.5))
                .friction(0.8)
                .build(),
        );

        let g = &cfg.ugv;
        let ugv_body = pw
            .bodies
            .insert(RigidBodyBuilder::kinematic_position_based().pose(ugv_pose(ugv)).build());
        let chassis = ColliderBuilder::cuboid(
            0.5 * g.chassis_length_m,
            0.5 * g.chassis_width_m,
            0.5 * g.chassis_height_m,
        )
        .translation(Vector::new(0.0, 0.0, 0.5 * g.chassis_height_m))
        .friction(0.8)
        .build();
        let chassis = pw.colliders.insert_with_parent(chassis, ugv_body, &mut pw.bodies);
        let lp = ColliderBuilder::cuboid(
            0.5 * g.lp_length_m,
            0.5 * g.lp_width_m,
            0.5 * g.lp_thickness_m,
        )
        .translation(Vector::new(0.0, 0.0, g.chassis_height_m + 0.5 * g.lp_thickness_m))
        .friction(1.0)
        .build();
        let lp = pw.colliders.insert_with_parent(lp, ugv_body, &mut pw.bodies);

        let q = &cfg.uav;
        let uav_body = pw.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(uav_position_m, Rotation::from_rotation_z(uav_yaw_rad)))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    q.mass_kg,
                    Vector::from(q.inertia_kgm2),
                ))
                .can_sleep(false)
                .build(),
        );
        let [hx, hy, hz] = q.half_extents_m;
        let uav_col =
            ColliderBuilder::cuboid(hx, hy, hz).density(0.0).friction(0.8).restitution(0.1).build();
        let uav_col = pw.colliders.insert_with_parent(uav_col, uav_body, &mut pw.bodies);

        SimWorld {
            pw,
            uav: uav_body,
            ugv: ugv_body,
            uav_collider: uav_col,
            lp_collider: lp,
            chassis_collider: chassis,
            ground_collider: ground,
        }
    }

    pub fn uav(&self) -> &RigidBody {
        &self.pw.bodies[self.uav]
    }
    pub fn ugv(&self) -> &RigidBody {
        &self.pw.bodies[self.ugv]
    }

    /// Applies the UAV's wrench, moves the UGV to its next pose, and steps physics once.
    pub fn step(&mut self, wrench: &Wrench, ugv_next: &UgvPlanarState) {
        let body = &mut self.pw.bodies[self.uav];
        body.reset_forces(false);
        body.reset_torques(false);
        body.add_force(wrench.force_n, true);
        body.add_torque(wrench.torque_nm, true);
        self.pw.bodies[self.ugv].set_next_kinematic_position(ugv_pose(ugv_next));
        self.pw.step();
    }

    pub fn contacts(&self) -> Contacts {
        let touching = |other: ColliderHandle| {
            self.pw
                .narrow_phase
                .contact_pair(self.uav_collider, other)
                .is_some_and(|pair| pair.has_any_active_contact())
        };
        Contacts {
            lp: touching(self.lp_collider),
            chassis: touching(self.chassis_collider),
            ground: touching(self.ground_collider),
        }
    }
}
