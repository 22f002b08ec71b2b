//! The LP's velocity from its back-projected positions (section IV-B).
//!
//! Eq. 12 reads `v = d / Δt · S / sqrt(f² + 1)`, with `d` the distance between two
//! positions in the world frame. Our positions are already metres (eq. 11 with `K` in
//! pixels and Δz in metres), so the scale `S` (pixels per metre) and the lens term are the
//! unit conversion of an image-plane distance, which this form does not need: `v = d / Δt`,
//! and the components come from the displacement's direction (the paper's "sine and
//! cosine theorems"). The UAV's own motion is compensated because the positions are in the
//! world frame, taken with the UAV's own position (decision 0036).

use crate::config::{VelocityKind, VisionConfig};

/// Turns a sequence of (possibly missing) LP positions into velocity estimates.
pub trait VelocityEstimator: Send {
    fn reset(&mut self);
    /// One frame at time `t_s`: the measured LP position (world x, y) if the LP was seen,
    /// with the standard deviation of that measurement. Returns the LP's estimated
    /// position and velocity after it.
    fn update(&mut self, t_s: f32, measured: Option<([f32; 2], f32)>) -> Option<LpTrack>;
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LpTrack {
    pub position_m: [f32; 2],
    pub velocity_mps: [f32; 2],
}

pub fn build(cfg: &VisionConfig) -> Box<dyn VelocityEstimator> {
    match cfg.velocity {
        VelocityKind::Difference => Box::new(FrameDifference::new(cfg.velocity_window_frames)),
        VelocityKind::Kalman => Box::new(KalmanTrack::new(cfg.lp_acceleration_std_mps2)),
    }
}

/// Eq. 11-12: the displacement between the newest position and the one `window` frames
/// before it, over their time interval. Positions missing (LP not seen) are predicted
/// with the last velocity.
#[derive(Clone, Debug)]
pub struct FrameDifference {
    window: usize,
    /// The last `window + 1` (time, position) pairs, oldest first.
    recent: std::collections::VecDeque<(f32, [f32; 2])>,
    velocity_mps: [f32; 2],
}

impl FrameDifference {
    pub fn new(window_frames: u32) -> Self {
        let window = window_frames.max(1) as usize;
        Self {
            window,
            recent: std::collections::VecDeque::with_capacity(window + 1),
            velocity_mps: [0.0; 2],
        }
    }
}

impl VelocityEstimator for FrameDifference {
    fn reset(&mut self) {
        self.recent.clear();
        self.velocity_mps = [0.0; 2];
    }

    fn update(&mut self, t_s: f32, measured: Option<([f32; 2], f32)>) -> Option<LpTrack> {
        let position = match measured {
            Some((p, _)) => p,
            None => {
                let &(t0, p0) = self.recent.back()?;
                let dt = t_s - t0;
                [p0[0] + self.velocity_mps[0] * dt, p0[1] + self.velocity_mps[1] * dt]
            }
        };
        if self.recent.len() == self.window + 1 {
            self.recent.pop_front();
        }
        self.recent.push_back((t_s, position));
        if measured.is_some() && self.recent.len() >= 2 {
            let (t0, p0) = self.recent[0];
            let dt = t_s - t0;
            if dt > 1e-4 {
                self.velocity_mps = [(position[0] - p0[0]) / dt, (position[1] - p0[1]) / dt];
            }
        }
        Some(LpTrack { position_m: position, velocity_mps: self.velocity_mps })
    }
}

/// A Kalman filter over the LP's (x, y, vx, vy) with a constant-velocity model, each axis
/// on its own (they share nothing under this model). The measurement is the back-projected
/// position, so it is linear in the state and the extended filter the paper suggests
/// reduces to this one; the measurement's noise grows with the depth.
#[derive(Clone, Debug)]
pub struct KalmanTrack {
    acceleration_std_mps2: f32,
    t_s: f32,
    /// Per axis: position, velocity, and the covariance [[pp, pv], [pv, vv]].
    axes: Option<[AxisState; 2]>,
}

#[derive(Clone, Copy, Debug)]
struct AxisState {
    p: f32,
    v: f32,
    pp: f32,
    pv: f32,
    vv: f32,
}

/// The LP's speed before any information: up to about 1.5 m/s.
const INITIAL_VELOCITY_STD_MPS: f32 = 1.0;

impl AxisState {
    fn predict(&mut self, dt: f32, q: f32) {
        self.p += self.v * dt;
        // P = F P F^T + Q with F = [[1, dt], [0, 1]], Q from a white acceleration.
        let (pp, pv, vv) = (self.pp, self.pv, self.vv);
        self.pp = pp + 2.0 * dt * pv + dt * dt * vv + q * dt * dt * dt * dt / 4.0;
        self.pv = pv + dt * vv + q * dt * dt * dt / 2.0;
        self.vv = vv + q * dt * dt;
    }

    fn correct(&mut self, z: f32, r: f32) {
        let s = self.pp + r;
        let (kp, kv) = (self.pp / s, self.pv / s);
        let innovation = z - self.p;
        self.p += kp * innovation;
        self.v += kv * innovation;
        let (pp, pv, vv) = (self.pp, self.pv, self.vv);
        self.pp = (1.0 - kp) * pp;
        self.pv = (1.0 - kp) * pv;
        self.vv = vv - kv * pv;
    }
}

impl KalmanTrack {
    pub fn new(acceleration_std_mps2: f32) -> Self {
        Self { acceleration_std_mps2, t_s: 0.0, axes: None }
    }
}

impl VelocityEstimator for KalmanTrack {
    fn reset(&mut self) {
        self.axes = None;
    }

    fn update(&mut self, t_s: f32, measured: Option<([f32; 2], f32)>) -> Option<LpTrack> {
        let q = self.acceleration_std_mps2 * self.acceleration_std_mps2;
        match (&mut self.axes, measured) {
            (None, None) => return None,
            (None, Some((z, std))) => {
                let r = std * std;
                let axis = |p: f32| AxisState {
                    p,
                    v: 0.0,
                    pp: r,
                    pv: 0.0,
                    vv: INITIAL_VELOCITY_STD_MPS * INITIAL_VELOCITY_STD_MPS,
                };
                self.axes = Some([axis(z[0]), axis(z[1])]);
            }
            (Some(axes), m) => {
                let dt = (t_s - self.t_s).max(0.0);
                for (i, a) in axes.iter_mut().enumerate() {
                    a.predict(dt, q);
                    if let Some((z, std)) = m {
                        a.correct(z[i], std * std);
                    }
                }
            }
        }
        self.t_s = t_s;
        let [x, y] = self.axes?;
        Some(LpTrack { position_m: [x.p, y.p], velocity_mps: [x.v, y.v] })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An LP moving at (0.5, -0.2) m/s, seen every 0.05 s with a deterministic wobble.
    fn measurements(n: usize) -> Vec<(f32, [f32; 2])> {
        (0..n)
            .map(|i| {
                let t = i as f32 * 0.05;
                let wobble = if i % 2 == 0 { 0.01 } else { -0.01 };
                (t, [1.0 + 0.5 * t + wobble, -0.2 * t - wobble])
            })
            .collect()
    }

    fn final_velocity(est: &mut dyn VelocityEstimator, gaps: bool) -> [f32; 2] {
        let mut last = [f32::NAN; 2];
        for (i, (t, p)) in measurements(80).into_iter().enumerate() {
            let seen = !(gaps && (30..45).contains(&i));
            last = est.update(t, seen.then_some((p, 0.01))).unwrap().velocity_mps;
        }
        last
    }

    #[test]
    fn both_estimators_find_a_constant_velocity_through_noise_and_gaps() {
        for gaps in [false, true] {
            let mut diff = FrameDifference::new(4);
            let mut kalman = KalmanTrack::new(1.0);
            for v in [final_velocity(&mut diff, gaps), final_velocity(&mut kalman, gaps)] {
                assert!((v[0] - 0.5).abs() < 0.12 && (v[1] + 0.2).abs() < 0.12, "{v:?}");
            }
        }
    }

    #[test]
    fn a_lost_track_is_predicted_along_the_last_velocity() {
        let mut k = KalmanTrack::new(1.0);
        for (t, p) in measurements(40) {
            k.update(t, Some((p, 0.01)));
        }
        let predicted = k.update(2.5, None).unwrap().position_m;
        assert!((predicted[0] - (1.0 + 0.5 * 2.5)).abs() < 0.1, "{predicted:?}");
        assert!(FrameDifference::new(2).update(0.0, None).is_none());
        assert!(KalmanTrack::new(1.0).update(0.0, None).is_none());
    }
}
