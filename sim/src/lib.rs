//! Landing Lab simulator: a quadrotor UAV landing on a moving UGV, on rapier3d,
//! with the landing MDP of the paper (section III).
//!
//! # Frame convention (used everywhere in Landing Lab)
//! The world frame is **ENU**: x east, y north, z up. Distances are metres,
//! times seconds, angles radians, velocities m/s; names carry the unit
//! (`speed_mps`, `dt_s`). Yaw is measured from +x towards +y. The UAV body frame
//! is FLU (x forward, y left, z up). A vector is world-frame unless its name ends
//! in `_body`. Relative quantities are "UAV minus landing platform" (`dx = x_uav - x_lp`).
//!
//! # Determinism
//! Same seed + config + action sequence give a bit-identical trajectory, natively
//! and in wasm32: rapier runs with `enhanced-determinism`, randomness comes from
//! seeded ChaCha streams, and every transcendental function in the loop is from
//! `libm` (see [`fmath`]).
#![forbid(unsafe_code)]

pub mod baseline;
pub mod camera;
pub mod config;
pub mod env;
pub mod evaluate;
pub mod fmath;
pub mod golden;
pub mod hash;
pub mod perception;
pub mod quadrotor;
pub mod replay;
pub mod reward;
pub mod rng;
pub mod suites;
pub mod trajectory;
pub mod wind;
pub mod world;

pub use rapier3d;

pub use baseline::PdLander;
pub use config::{ConfigError, Ending, SimConfig};
pub use env::{
    Action, BodyState, EnvError, LandingEnv, Observation, Outcome, StepInfo, StepResult,
};
pub use evaluate::Controller;
pub use hash::StateHash;
pub use trajectory::TrajectorySpec;

/// Standard gravity, m/s^2.
pub const GRAVITY_MPS2: f32 = 9.81;
