//! The Iris-class quadrotor: physical parameters and its onboard cascaded
//! controller (velocity -> attitude -> body rate -> motor thrusts), in the manner
//! of PX4's `mc_pos_control`, `mc_att_control` and `mc_rate_control`.
//!
//! Sources of the defaults:
//! - mass 1.5 kg, inertia (0.029125, 0.029125, 0.055225) kg m^2, motor time
//!   constants 12.5 ms up / 25 ms down, moment constant 0.016 m, max rotor speed
//!   1100 rad/s with motor constant 5.84e-6 N/(rad/s)^2 (7.07 N per rotor):
//!   PX4 SITL Gazebo `iris.sdf`.
//! - velocity gains MPC_XY_VEL_P_ACC 1.8, _I_ACC 0.4, _D_ACC 0.2; MPC_Z_VEL_P_ACC
//!   4.0, _I_ACC 2.0; tilt limit MPC_TILTMAX_AIR 45 deg; attitude gains MC_ROLL_P
//!   = MC_PITCH_P = 6.5, MC_YAW_P 2.8; rate limits 220 deg/s roll/pitch, 200 deg/s
//!   yaw: PX4 v1.14 parameter defaults.
//! - linear drag 0.25 N s/m horizontal, 0.35 vertical: fitted so that a 45 deg
//!   tilt gives a terminal speed near the Iris's ~12 m/s; rate-loop bandwidth 18 rad/s.

use rapier3d::math::{Rotation, Vector};
use serde::{Deserialize, Serialize};

use crate::config::{check_range, ConfigError};
use crate::fmath;
use crate::GRAVITY_MPS2;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QuadrotorParams {
    pub mass_kg: f32,
    pub inertia_kgm2: [f32; 3],
    /// Distance from the centre to each rotor (X configuration).
    pub arm_length_m: f32,
    pub max_thrust_per_motor_n: f32,
    pub motor_tau_up_s: f32,
    pub motor_tau_down_s: f32,
    /// Rotor drag torque per unit thrust.
    pub moment_constant_m: f32,
    pub drag_xy_ns_per_m: f32,
    pub drag_z_ns_per_m: f32,
    /// Half-extents of the collision box (Iris frame with legs).
    pub half_extents_m: [f32; 3],
    pub vel_p_xy: f32,
    pub vel_i_xy: f32,
    pub vel_d_xy: f32,
    pub vel_p_z: f32,
    pub vel_i_z: f32,
    pub vel_d_z: f32,
    pub max_tilt_deg: f32,
    pub att_p: [f32; 3],
    pub max_rate_rps: [f32; 3],
    pub rate_bandwidth_rps: f32,
    /// Bound on the integral terms' acceleration contribution.
    pub max_integral_mps2: f32,
}

impl Default for QuadrotorParams {
    fn default() -> Self {
        Self {
            mass_kg: 1.5,
            inertia_kgm2: [0.029125, 0.029125, 0.055225],
            arm_length_m: 0.255,
            max_thrust_per_motor_n: 5.84e-6 * 1100.0 * 1100.0,
            motor_tau_up_s: 0.0125,
            motor_tau_down_s: 0.025,
            moment_constant_m: 0.016,
            drag_xy_ns_per_m: 0.25,
            drag_z_ns_per_m: 0.35,
            half_extents_m: [0.25, 0.25, 0.06],
            vel_p_xy: 1.8,
            vel_i_xy: 0.4,
            vel_d_xy: 0.2,
            vel_p_z: 4.0,
            vel_i_z: 2.0,
            vel_d_z: 0.0,
            max_tilt_deg: 45.0,
            att_p: [6.5, 6.5, 2.8],
            max_rate_rps: [3.84, 3.84, 3.49],
            rate_bandwidth_rps: 18.0,
            max_integral_mps2: 3.0,
        }
    }
}

impl QuadrotorParams {
    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        check_range("uav.mass_kg", self.mass_kg, 0.05, 100.0)?;
        for (i, v) in self.inertia_kgm2.iter().enumerate() {
            check_range(&format!("uav.inertia_kgm2[{i}]"), *v, 1e-5, 100.0)?;
        }
        check_range("uav.arm_length_m", self.arm_length_m, 0.02, 5.0)?;
        let hover_per_motor = self.mass_kg * GRAVITY_MPS2 / 4.0;
        // written so that NaN fails too
        if self.max_thrust_per_motor_n.is_nan()
            || self.max_thrust_per_motor_n <= hover_per_motor * 1.1
        {
            return Err(ConfigError::new(
                "uav.max_thrust_per_motor_n",
                format!("must exceed 1.1x the hover thrust per motor ({hover_per_motor:.2} N)"),
            ));
        }
        check_range("uav.max_thrust_per_motor_n", self.max_thrust_per_motor_n, 0.0, 1e4)?;
        check_range("uav.motor_tau_up_s", self.motor_tau_up_s, 0.0, 1.0)?;
        check_range("uav.motor_tau_down_s", self.motor_tau_down_s, 0.0, 1.0)?;
        check_range("uav.moment_constant_m", self.moment_constant_m, 1e-4, 1.0)?;
        check_range("uav.drag_xy_ns_per_m", self.drag_xy_ns_per_m, 0.0, 100.0)?;
        check_range("uav.drag_z_ns_per_m", self.drag_z_ns_per_m, 0.0, 100.0)?;
        for (i, v) in self.half_extents_m.iter().enumerate() {
            check_range(&format!("uav.half_extents_m[{i}]"), *v, 0.005, 5.0)?;
        }
        check_range("uav.vel_p_xy", self.vel_p_xy, 0.0, 100.0)?;
        check_range("uav.vel_i_xy", self.vel_i_xy, 0.0, 100.0)?;
        check_range("uav.vel_d_xy", self.vel_d_xy, 0.0, 100.0)?;
        check_range("uav.vel_p_z", self.vel_p_z, 0.0, 100.0)?;
        check_range("uav.vel_i_z", self.vel_i_z, 0.0, 100.0)?;
        check_range("uav.vel_d_z", self.vel_d_z, 0.0, 100.0)?;
        check_range("uav.max_tilt_deg", self.max_tilt_deg, 1.0, 80.0)?;
        for i in 0..3 {
            check_range(&format!("uav.att_p[{i}]"), self.att_p[i], 0.0, 100.0)?;
            check_range(&format!("uav.max_rate_rps[{i}]"), self.max_rate_rps[i], 0.01, 50.0)?;
        }
        check_range("uav.rate_bandwidth_rps", self.rate_bandwidth_rps, 0.1, 500.0)?;
        check_range("uav.max_integral_mps2", self.max_integral_mps2, 0.0, 50.0)
    }

    /// Rotor positions (body x, y) and spin directions (+1: torque about +z) of the X frame.
    fn rotors(&self) -> [(f32, f32, f32); 4] {
        let l = self.arm_length_m * core::f32::consts::FRAC_1_SQRT_2;
        [(l, -l, 1.0), (-l, l, 1.0), (l, l, -1.0), (-l, -l, -1.0)]
    }
}

/// Rigid-body state the controller reads, all world frame except `angvel_body`.
#[derive(Clone, Copy, Debug)]
pub struct KinematicState {
    pub velocity_mps: Vector,
    pub rotation: Rotation,
    pub angvel_body_rps: Vector,
}

/// Force and torque (world frame) that the rotors and drag apply this step.
#[derive(Clone, Copy, Debug)]
pub struct Wrench {
    pub force_n: Vector,
    pub torque_nm: Vector,
}

/// The onboard controller plus the motors' first-order lag.
#[derive(Clone, Debug)]
pub struct FlightController {
    p: QuadrotorParams,
    vel_integral_mps2: Vector,
    prev_velocity_mps: Option<Vector>,
    accel_filtered_mps2: Vector,
    motor_thrust_n: [f32; 4],
    /// Inverse of the allocation matrix [T, tau_x, tau_y, tau_z] = A f.
    mixer: [[f32; 4]; 4],
    pub yaw_setpoint_rad: f32,
}

impl FlightController {
    pub fn new(p: &QuadrotorParams) -> Self {
        let mut c = FlightController {
            p: p.clone(),
            vel_integral_mps2: Vector::ZERO,
            prev_velocity_mps: None,
            accel_filtered_mps2: Vector::ZERO,
            motor_thrust_n: [0.0; 4],
            mixer: [[0.0; 4]; 4],
            yaw_setpoint_rad: 0.0,
        };
        c.mixer = c.build_mixer();
        c
    }

    fn build_mixer(&self) -> [[f32; 4]; 4] {
        // Closed-form inverse for the symmetric X frame: each rotor takes a quarter
        // of the thrust and contributes to each torque axis with its sign.
        let rotors = self.p.rotors();
        let km = self.p.moment_constant_m;
        let mut m = [[0.0f32; 4]; 4];
        for (i, (x, y, s)) in rotors.iter().enumerate() {
            // tau_x = y f, tau_y = -x f, tau_z = s km f
            m[i] = [0.25, 0.25 / y, -0.25 / x, 0.25 * s / km];
        }
        m
    }

    /// Resets integrators and sets the motors to hover thrust.
    pub fn reset(&mut self, yaw_rad: f32) {
        self.vel_integral_mps2 = Vector::ZERO;
        self.prev_velocity_mps = None;
        self.accel_filtered_mps2 = Vector::ZERO;
        let hover = self.p.mass_kg * GRAVITY_MPS2 / 4.0;
        self.motor_thrust_n = [hover; 4];
        self.yaw_setpoint_rad = yaw_rad;
    }

    pub fn motor_thrusts_n(&self) -> [f32; 4] {
        self.motor_thrust_n
    }

    /// Cuts the motors (after touchdown).
    pub fn disarm(&mut self) {
        self.motor_thrust_n = [0.0; 4];
    }

    /// One controller tick of `dt_s`: tracks `velocity_setpoint_mps` and returns the wrench.
    pub fn update(
        &mut self,
        s: &KinematicState,
        velocity_setpoint_mps: Vector,
        dt_s: f32,
    ) -> Wrench {
        let p = &self.p;
        let g = GRAVITY_MPS2;
        // --- velocity loop (PID on velocity, D on measured acceleration) ---
        let accel = match self.prev_velocity_mps {
            Some(prev) => (s.velocity_mps - prev) / dt_s,
            None => Vector::ZERO,
        };
        self.prev_velocity_mps = Some(s.velocity_mps);
        let alpha = dt_s / (dt_s + 0.02); // 20 ms low-pass on the acceleration estimate
        self.accel_filtered_mps2 += (accel - self.accel_filtered_mps2) * alpha;
        let err = velocity_setpoint_mps - s.velocity_mps;
        let kp = Vector::new(p.vel_p_xy, p.vel_p_xy, p.vel_p_z);
        let ki = Vector::new(p.vel_i_xy, p.vel_i_xy, p.vel_i_z);
        let kd = Vector::new(p.vel_d_xy, p.vel_d_xy, p.vel_d_z);
        self.vel_integral_mps2 += ki * err * dt_s;
        let lim = p.max_integral_mps2;
        self.vel_integral_mps2 =
            self.vel_integral_mps2.clamp(Vector::splat(-lim), Vector::splat(lim));
        let accel_sp = kp * err + self.vel_integral_mps2 - kd * self.accel_filtered_mps2;

        // --- acceleration -> thrust direction, tilt-limited, vertical first ---
        let mut thrust_dir = Vector::new(accel_sp.x, accel_sp.y, (accel_sp.z + g).max(0.2 * g));
        let tan_max = fmath::tan(p.max_tilt_deg.to_radians());
        let horiz = fmath::hypot2(thrust_dir.x, thrust_dir.y);
        if horiz > thrust_dir.z * tan_max {
            let k = thrust_dir.z * tan_max / horiz;
            thrust_dir.x *= k;
            thrust_dir.y *= k;
        }
        let thrust_vec_n = thrust_dir * p.mass_kg;
        let body_z = s.rotation * Vector::Z;
        let max_total = 4.0 * p.max_thrust_per_motor_n;
        let collective_n = thrust_vec_n.dot(body_z).clamp(0.05 * max_total, 0.95 * max_total);

        // --- attitude loop (quaternion error, as PX4's AttitudeControl) ---
        let z_des = thrust_vec_n.normalize();
        let x_c =
            Vector::new(fmath::cos(self.yaw_setpoint_rad), fmath::sin(self.yaw_setpoint_rad), 0.0);
        let y_des = z_des.cross(x_c).normalize();
        let x_des = y_des.cross(z_des);
        let q_des =
            Rotation::from_mat3(&rapier3d::math::Mat3::from_cols(x_des, y_des, z_des)).normalize();
        let mut q_err = s.rotation.inverse() * q_des;
        if q_err.w < 0.0 {
            q_err = -q_err;
        }
        let rate_sp = Vector::new(
            (2.0 * q_err.x * p.att_p[0]).clamp(-p.max_rate_rps[0], p.max_rate_rps[0]),
            (2.0 * q_err.y * p.att_p[1]).clamp(-p.max_rate_rps[1], p.max_rate_rps[1]),
            (2.0 * q_err.z * p.att_p[2]).clamp(-p.max_rate_rps[2], p.max_rate_rps[2]),
        );

        // --- rate loop: torque = I * bandwidth * rate error + gyroscopic term ---
        let inertia = Vector::from(p.inertia_kgm2);
        let w = s.angvel_body_rps;
        let torque_sp = inertia * (rate_sp - w) * p.rate_bandwidth_rps + w.cross(inertia * w);

        // --- mixer with saturation, then first-order motor lag ---
        let cmd = [collective_n, torque_sp.x, torque_sp.y, torque_sp.z];
        for i in 0..4 {
            let row = self.mixer[i];
            let f_cmd = (row[0] * cmd[0] + row[1] * cmd[1] + row[2] * cmd[2] + row[3] * cmd[3])
                .clamp(0.0, p.max_thrust_per_motor_n);
            let tau =
                if f_cmd > self.motor_thrust_n[i] { p.motor_tau_up_s } else { p.motor_tau_down_s };
            self.motor_thrust_n[i] += (f_cmd - self.motor_thrust_n[i]) * (dt_s / (tau + dt_s));
        }
        self.wrench(s)
    }

    /// The wrench of the current motor thrusts plus aerodynamic drag.
    pub fn wrench(&self, s: &KinematicState) -> Wrench {
        let p = &self.p;
        let mut thrust = 0.0;
        let mut torque_body = Vector::ZERO;
        for ((x, y, spin), f) in p.rotors().iter().zip(self.motor_thrust_n) {
            thrust += f;
            torque_body += Vector::new(y * f, -x * f, spin * p.moment_constant_m * f);
        }
        let v = s.velocity_mps;
        let drag = Vector::new(
            -p.drag_xy_ns_per_m * v.x,
            -p.drag_xy_ns_per_m * v.y,
            -p.drag_z_ns_per_m * v.z,
        );
        Wrench {
            force_n: s.rotation * Vector::new(0.0, 0.0, thrust) + drag,
            torque_nm: s.rotation * torque_body,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mixer_inverts_allocation() {
        let c = FlightController::new(&QuadrotorParams::default());
        let p = QuadrotorParams::default();
        let cmd = [14.7f32, 0.1, -0.2, 0.03];
        let f: [f32; 4] = std::array::from_fn(|i| (0..4).map(|j| c.mixer[i][j] * cmd[j]).sum());
        let mut back = [0.0f32; 4];
        for ((x, y, s), fi) in p.rotors().iter().zip(f) {
            back[0] += fi;
            back[1] += y * fi;
            back[2] += -x * fi;
            back[3] += s * p.moment_constant_m * fi;
        }
        for k in 0..4 {
            assert!((back[k] - cmd[k]).abs() < 1e-4, "{back:?} vs {cmd:?}");
        }
    }
}
