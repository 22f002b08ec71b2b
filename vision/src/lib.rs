//! The Landing Vision System (section IV, Fig. 7): what the UAV knows of the LP comes from
//! its downward camera. Each control step [`VisionPerception`] renders the camera's frame
//! (`landing_sim::camera`), finds the LP in it (a [`Detector`]), estimates the UAV's height
//! above it (a [`DepthEstimator`]), back-projects the box centre through `K^-1` into the
//! world (eq. 11), and estimates the LP's velocity from successive positions (eq. 12, or a
//! Kalman filter). It implements `landing_sim::Perception`, so the environment, the
//! trainer and the evaluations use it like the exact state; rewards and outcomes stay
//! computed from the truth. Knows nothing of RL, HTTP or SQL.
//!
//! What the UAV is assumed to know of itself (its navigation filter, as PX4's in the
//! paper's Gazebo set-up): its attitude, position and velocity in the world frame.

pub mod checkpoint;
pub mod cnn_detector;
pub mod config;
pub mod dataset;
pub mod depth_cnn;
pub mod detection;
pub mod eval;
pub mod geometry;
pub mod golden;
pub mod marker;
pub mod pipeline;
pub mod plain_forward;
pub mod velocity;

pub use config::{DepthKind, DetectorKind, VelocityKind, VisionConfig, VisionError};
pub use detection::{DepthEstimator, Detection, Detector};
pub use pipeline::{VisionMaker, VisionPerception};
