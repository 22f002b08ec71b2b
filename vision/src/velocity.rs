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
    /// Like [`VelocityEstimator::update`] with a measurement and an uncertainty of its own
    /// per world axis, and maybe only some axes measured. Estimators without per-axis
    /// updates take the larger uncertainty, and a partial measurement as none.
    fn update_axes(&mut self, t_s: f32, measured: [Option<AxisFix>; 2]) -> Option<LpTrack> {
        match measured {
            [Some(x), Some(y)] => {
                self.update(t_s, Some(([x.position_m, y.position_m], x.std_m.max(y.std_m))))
            }
            _ => self.update(t_s, None),
        }
    }
}

/// The LP's position along one world axis as measured in a frame, and its standard
/// deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisFix {
    pub position_m: f32,
    pub std_m: f32,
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
    rejected: [u32; 2],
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

    /// Folds in a measurement unless it is an outlier (a wrong blob, a misjudged
    /// clipped box): more than [`GATE_SIGMAS`] from the prediction. Returns whether it
    /// was used.
    fn correct(&mut self, z: f32, r: f32) -> bool {
        let s = self.pp + r;
        if (z - self.p) * (z - self.p) > GATE_SIGMAS * GATE_SIGMAS * s {
            return false;
        }
        let (kp, kv) = (self.pp / s, self.pv / s);
        let innovation = z - self.p;
        self.p += kp * innovation;
        self.v += kv * innovation;
        let (pp, pv, vv) = (self.pp, self.pv, self.vv);
        self.pp = (1.0 - kp) * pp;
        self.pv = (1.0 - kp) * pv;
        self.vv = vv - kv * pv;
        true
    }
}

/// Measurements farther than this many standard deviations from the prediction are
/// rejected, and after [`MAX_REJECTED`] rejections in a row on an axis the filter takes
/// the measurement as truth again (the track was wrong, not the measurements).
const GATE_SIGMAS: f32 = 4.0;
const MAX_REJECTED: u32 = 4;

impl KalmanTrack {
    pub fn new(acceleration_std_mps2: f32) -> Self {
        Self { acceleration_std_mps2, t_s: 0.0, axes: None, rejected: [0; 2] }
    }
}

impl VelocityEstimator for KalmanTrack {
    fn reset(&mut self) {
        self.axes = None;
        self.rejected = [0; 2];
    }

    fn update(&mut self, t_s: f32, measured: Option<([f32; 2], f32)>) -> Option<LpTrack> {
        match measured {
            Some((z, std_m)) => {
                self.update_axes(t_s, z.map(|position_m| Some(AxisFix { position_m, std_m })))
            }
            None => self.update_axes(t_s, [None, None]),
        }
    }

    fn update_axes(&mut self, t_s: f32, measured: [Option<AxisFix>; 2]) -> Option<LpTrack> {
        let q = self.acceleration_std_mps2 * self.acceleration_std_mps2;
        match (&mut self.axes, measured) {
            // The track starts with a full measurement.
            (None, [Some(x), Some(y)]) => {
                let axis = |z: AxisFix| AxisState {
                    p: z.position_m,
                    v: 0.0,
                    pp: z.std_m * z.std_m,
                    pv: 0.0,
                    vv: INITIAL_VELOCITY_STD_MPS * INITIAL_VELOCITY_STD_MPS,
                };
                self.axes = Some([axis(x), axis(y)]);
            }
            (None, _) => return None,
            (Some(axes), _) => {
                let dt = (t_s - self.t_s).max(0.0);
                for ((a, z), rejected) in axes.iter_mut().zip(measured).zip(&mut self.rejected) {
                    a.predict(dt, q);
                    let Some(z) = z else { continue };
                    let r = z.std_m * z.std_m;
                    if a.correct(z.position_m, r) {
                        *rejected = 0;
                    } else {
                        *rejected += 1;
                        if *rejected >= MAX_REJECTED {
                            *a = AxisState { p: z.position_m, pp: r, ..*a };
                            *rejected = 0;
                        }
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
