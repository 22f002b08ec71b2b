//! UGV motion: the kinematic trajectory models of the training scenarios and
//! test conditions (VI-B, VI-C), user-defined trajectories loaded from a
//! small JSON or TOML file of segments, and paths replayed from a recorded log
//! (CSV of time, x, y, yaw; [`recorded`]).
//!
//! The UGV starts at the origin heading +x (ENU). Speeds are along its heading.

use serde::{Deserialize, Serialize};

use crate::config::{check_range, ConfigError};
use crate::fmath;
use crate::rng::{SimRng, Stream};

pub mod recorded;
pub use recorded::{CsvError, PathError, PathSample, RecordedPath, SampleError};

/// Scenario B: curved path with random speed changes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScenarioB {
    /// The speed is redrawn uniformly in [speed_min_mps, speed_max_mps] every `redraw_period_s` (VI-B: 0.2-0.8 m/s, 5 s).
    pub speed_min_mps: f32,
    pub speed_max_mps: f32,
    pub redraw_period_s: f32,
    /// Acceleration used to reach a redrawn speed (Husky tops out near 3 m/s^2).
    pub redraw_accel_mps2: f32,
    /// A sudden change drawn uniformly in [-jump_max_mps, jump_max_mps] every
    /// `jump_period_s`, offset by half a period from the redraws (VI-B: 0.2 m/s, 5 s).
    pub jump_max_mps: f32,
    pub jump_period_s: f32,
    /// The path curves with yaw rate A sin(2 pi t / P + phase), random phase.
    pub yaw_rate_amplitude_rps: f32,
    pub yaw_rate_period_s: f32,
}

impl Default for ScenarioB {
    fn default() -> Self {
        Self {
            speed_min_mps: 0.2,
            speed_max_mps: 0.8,
            redraw_period_s: 5.0,
            redraw_accel_mps2: 1.0,
            jump_max_mps: 0.2,
            jump_period_s: 5.0,
            yaw_rate_amplitude_rps: 0.2,
            yaw_rate_period_s: 20.0,
        }
    }
}

/// How the speed evolves during a segment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SegmentMotion {
    /// Constant speed, set at the segment's start; negative drives in reverse.
    SpeedMps(f32),
    /// Constant acceleration from the speed the segment starts with; the speed does not
    /// cross zero (a UGV going forward brakes to a stop, one in reverse likewise; a change
    /// of direction is a speed segment).
    AccelMps2(f32),
}

/// One piece of a user-defined trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawSegment", into = "RawSegment")]
pub struct Segment {
    pub duration_s: f32,
    pub motion: SegmentMotion,
    pub yaw_rate_rps: f32,
}

/// The file form of a segment: exactly one of `speed_mps` or `accel_mps2`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSegment {
    duration_s: f32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    speed_mps: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    accel_mps2: Option<f32>,
    #[serde(default)]
    yaw_rate_rps: f32,
}

/// A segment that breaks a rule; the message names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SegmentError {
    #[error("duration_s must be within (0, 36000] s, got {0}")]
    Duration(f32),
    #[error("yaw_rate_rps must be within [-3, 3] rad/s, got {0}")]
    YawRate(f32),
    #[error("speed_mps must be within [-5, 5] m/s (negative: in reverse), got {0}")]
    Speed(f32),
    #[error("accel_mps2 must be within [-5, 5] m/s^2, got {0}")]
    Accel(f32),
    #[error("give either speed_mps or accel_mps2, not both")]
    BothMotions,
    #[error("missing field: one of speed_mps or accel_mps2")]
    NoMotion,
}

impl TryFrom<RawSegment> for Segment {
    type Error = SegmentError;
    fn try_from(raw: RawSegment) -> Result<Self, SegmentError> {
        if !raw.duration_s.is_finite() || raw.duration_s <= 0.0 || raw.duration_s > 36_000.0 {
            return Err(SegmentError::Duration(raw.duration_s));
        }
        if !raw.yaw_rate_rps.is_finite() || raw.yaw_rate_rps.abs() > 3.0 {
            return Err(SegmentError::YawRate(raw.yaw_rate_rps));
        }
        let motion = match (raw.speed_mps, raw.accel_mps2) {
            (Some(v), None) => {
                if !v.is_finite() || !(-5.0..=5.0).contains(&v) {
                    return Err(SegmentError::Speed(v));
                }
                SegmentMotion::SpeedMps(v)
            }
            (None, Some(a)) => {
                if !a.is_finite() || a.abs() > 5.0 {
                    return Err(SegmentError::Accel(a));
                }
                SegmentMotion::AccelMps2(a)
            }
            (Some(_), Some(_)) => return Err(SegmentError::BothMotions),
            (None, None) => return Err(SegmentError::NoMotion),
        };
        Ok(Segment { duration_s: raw.duration_s, motion, yaw_rate_rps: raw.yaw_rate_rps })
    }
}

impl From<Segment> for RawSegment {
    fn from(s: Segment) -> Self {
        let (speed_mps, accel_mps2) = match s.motion {
            SegmentMotion::SpeedMps(v) => (Some(v), None),
            SegmentMotion::AccelMps2(a) => (None, Some(a)),
        };
        RawSegment { duration_s: s.duration_s, speed_mps, accel_mps2, yaw_rate_rps: s.yaw_rate_rps }
    }
}

/// A user-defined trajectory file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryFile {
    pub segments: Vec<Segment>,
    /// Start again from the first segment after the last (default: hold the last speed, straight).
    #[serde(default)]
    pub repeat: bool,
}

/// A trajectory file that could not be read; the message names the field and line.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryFileError {
    #[error("cannot read trajectory file {path}: {source}")]
    Io { path: String, source: std::io::Error },
    /// Not a trajectory file: a syntax error, an unknown or missing field, or a wrong
    /// number of segments.
    #[error("trajectory file {path}: {message}")]
    Parse { path: String, message: String },
    /// A segment that breaks a rule, with its index and the line it starts on.
    #[error("trajectory file {path}: segments[{index}]{}: {source}", line_note(*.line))]
    Segment { path: String, index: usize, line: Option<usize>, source: SegmentError },
    /// A recorded log (CSV) that could not be read, with the line and column.
    #[error("trajectory file {path}: {error}")]
    Csv { path: String, error: CsvError },
}

fn line_note(line: Option<usize>) -> String {
    line.map(|l| format!(" (line {l})")).unwrap_or_default()
}

impl TrajectoryFile {
    /// Parses JSON (when the text starts with `{`) or TOML.
    pub fn parse(text: &str, path: &str) -> Result<Self, TrajectoryFileError> {
        let parse_err =
            |message: String| TrajectoryFileError::Parse { path: path.to_string(), message };
        let file: TrajectoryFile = if text.trim_start().starts_with('{') {
            parse_json(text, path)?
        } else {
            parse_toml(text, path)?
        };
        if file.segments.is_empty() {
            return Err(parse_err("segments: at least one segment is required".into()));
        }
        if file.segments.len() > 10_000 {
            return Err(parse_err("segments: at most 10000 segments".into()));
        }
        Ok(file)
    }

    pub fn load(path: &std::path::Path) -> Result<Self, TrajectoryFileError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| TrajectoryFileError::Io { path: shown.clone(), source })?;
        Self::parse(&text, &shown)
    }
}

/// TOML goes through spanned raw segments, so that a bad value inside an array
/// of tables is reported with its own segment's index and line.
fn parse_toml(text: &str, path: &str) -> Result<TrajectoryFile, TrajectoryFileError> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct RawFile {
        segments: Vec<toml::Spanned<RawSegment>>,
        #[serde(default)]
        repeat: bool,
    }
    let raw: RawFile = toml::from_str(text).map_err(|e| TrajectoryFileError::Parse {
        path: path.to_string(),
        message: describe_toml_error(text, &e),
    })?;
    let mut segments = Vec::with_capacity(raw.segments.len());
    for (index, spanned) in raw.segments.into_iter().enumerate() {
        let line = Some(line_of(text, spanned.span().start));
        let seg = Segment::try_from(spanned.into_inner()).map_err(|source| {
            TrajectoryFileError::Segment { path: path.to_string(), index, line, source }
        })?;
        segments.push(seg);
    }
    Ok(TrajectoryFile { segments, repeat: raw.repeat })
}

/// JSON: structural errors come with serde_json's line; range errors of a
/// segment name its index and the line where its object starts.
fn parse_json(text: &str, path: &str) -> Result<TrajectoryFile, TrajectoryFileError> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct RawFile {
        segments: Vec<RawSegment>,
        #[serde(default)]
        repeat: bool,
    }
    let raw: RawFile = serde_json::from_str(text).map_err(|e| TrajectoryFileError::Parse {
        path: path.to_string(),
        message: e.to_string(),
    })?;
    let starts = json_object_starts_at_depth2(text);
    let mut segments = Vec::with_capacity(raw.segments.len());
    for (index, r) in raw.segments.into_iter().enumerate() {
        let line = starts.get(index).map(|&b| line_of(text, b));
        let seg = Segment::try_from(r).map_err(|source| TrajectoryFileError::Segment {
            path: path.to_string(),
            index,
            line,
            source,
        })?;
        segments.push(seg);
    }
    Ok(TrajectoryFile { segments, repeat: raw.repeat })
}

/// Byte offsets of the objects that open at nesting depth 2, i.e. the elements
/// of the root object's only array-of-objects field (`segments`).
fn json_object_starts_at_depth2(text: &str) -> Vec<usize> {
    let (mut depth, mut in_str, mut escaped) = (0usize, false, false);
    let mut starts = Vec::new();
    for (i, ch) in text.char_indices() {
        if in_str {
            match (escaped, ch) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_str = false,
                _ => {}
            }
            continue;
        }
        match ch {
            '"' => in_str = true,
            '{' | '[' => {
                if ch == '{' && depth == 2 {
                    starts.push(i);
                }
                depth += 1;
            }
            '}' | ']' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    starts
}

fn line_of(text: &str, byte: usize) -> usize {
    text[..byte.min(text.len())].matches('\n').count() + 1
}

fn describe_toml_error(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => {
            format!("line {}: {}", line_of(text, span.start), e.message())
        }
        None => e.message().to_string(),
    }
}

/// The UGV's motion model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrajectorySpec {
    /// Straight line at constant speed (scenario A and the test speeds).
    Straight { speed_mps: f32 },
    /// Training scenario B.
    ScenarioB(ScenarioB),
    /// A user-defined list of segments.
    Segments(TrajectoryFile),
    /// A path replayed from a recorded log, relative to its first sample; the UGV stops
    /// after the last sample.
    Recorded(RecordedPath),
}

impl Default for TrajectorySpec {
    fn default() -> Self {
        TrajectorySpec::Straight { speed_mps: 0.2 }
    }
}

impl TrajectorySpec {
    pub fn scenario_b() -> Self {
        TrajectorySpec::ScenarioB(ScenarioB::default())
    }

    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        match self {
            TrajectorySpec::Straight { speed_mps } => {
                check_range("trajectory.speed_mps", *speed_mps, 0.0, 5.0)
            }
            TrajectorySpec::ScenarioB(b) => {
                check_range("trajectory.speed_min_mps", b.speed_min_mps, 0.0, 5.0)?;
                check_range("trajectory.speed_max_mps", b.speed_max_mps, b.speed_min_mps, 5.0)?;
                check_range("trajectory.redraw_period_s", b.redraw_period_s, 0.1, 3600.0)?;
                check_range("trajectory.redraw_accel_mps2", b.redraw_accel_mps2, 0.01, 20.0)?;
                check_range("trajectory.jump_max_mps", b.jump_max_mps, 0.0, 5.0)?;
                check_range("trajectory.jump_period_s", b.jump_period_s, 0.1, 3600.0)?;
                check_range(
                    "trajectory.yaw_rate_amplitude_rps",
                    b.yaw_rate_amplitude_rps,
                    0.0,
                    3.0,
                )?;
                check_range("trajectory.yaw_rate_period_s", b.yaw_rate_period_s, 0.1, 3600.0)
            }
            TrajectorySpec::Segments(f) => {
                if f.segments.is_empty() {
                    return Err(ConfigError::new(
                        "trajectory.segments",
                        "at least one segment is required",
                    ));
                }
                Ok(())
            }
            TrajectorySpec::Recorded(p) => {
                if p.name.as_ref().is_some_and(|n| n.chars().count() > 200) {
                    return Err(ConfigError::new("trajectory.name", "at most 200 characters"));
                }
                p.check().map_err(|e| match e {
                    PathError::Sample { index, rule } => {
                        let field = match rule.field() {
                            Some(f) => format!("trajectory.samples[{index}].{f}"),
                            None => format!("trajectory.samples[{index}]"),
                        };
                        ConfigError::new(field, rule.to_string())
                    }
                    other => ConfigError::new("trajectory.samples", other.to_string()),
                })
            }
        }
    }

    /// The speed at t = 0, used to start the UAV's wind-free world consistently.
    pub fn describe(&self) -> String {
        match self {
            TrajectorySpec::Straight { speed_mps } => format!("straight at {speed_mps} m/s"),
            TrajectorySpec::ScenarioB(b) => {
                format!("scenario B ({}-{} m/s, curved)", b.speed_min_mps, b.speed_max_mps)
            }
            TrajectorySpec::Segments(f) => format!("{} user segments", f.segments.len()),
            TrajectorySpec::Recorded(p) => match &p.name {
                Some(name) => format!("recorded log {name}"),
                None => {
                    format!("recorded log ({} samples, {:.1} s)", p.samples.len(), p.duration_s())
                }
            },
        }
    }
}

/// Planar kinematic state of the UGV.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UgvPlanarState {
    pub x_m: f32,
    pub y_m: f32,
    pub yaw_rad: f32,
    /// Signed speed along the heading (negative: in reverse).
    pub speed_mps: f32,
    pub yaw_rate_rps: f32,
    /// Speed to the left of the heading. Zero for the unicycle models; a recorded log's
    /// course need not follow its heading (slip, a heading sensor apart from the GPS).
    #[serde(default)]
    pub lateral_speed_mps: f32,
}

impl UgvPlanarState {
    /// World-frame (ENU) velocity.
    pub fn velocity_mps(&self) -> (f32, f32) {
        let (c, s) = (fmath::cos(self.yaw_rad), fmath::sin(self.yaw_rad));
        if self.lateral_speed_mps == 0.0 {
            // The unicycle models: exactly the arithmetic they always had.
            (self.speed_mps * c, self.speed_mps * s)
        } else {
            (
                self.speed_mps * c - self.lateral_speed_mps * s,
                self.speed_mps * s + self.lateral_speed_mps * c,
            )
        }
    }
}

/// Integrates a [`TrajectorySpec`] over time (a recorded path: interpolates the log).
#[derive(Clone, Debug)]
pub struct UgvMotion {
    spec: TrajectorySpec,
    state: UgvPlanarState,
    t_s: f32,
    rng: SimRng,
    // scenario B
    target_speed_mps: f32,
    next_redraw_s: f32,
    next_jump_s: f32,
    yaw_phase_rad: f32,
    // segments
    segment_idx: usize,
    segment_t_s: f32,
    // recorded
    replay: Option<recorded::Replay>,
}

impl UgvMotion {
    pub fn new(spec: &TrajectorySpec, seed: u64) -> Self {
        let mut rng = SimRng::new(seed, Stream::Trajectory);
        let mut m = UgvMotion {
            spec: spec.clone(),
            state: UgvPlanarState::default(),
            t_s: 0.0,
            target_speed_mps: 0.0,
            next_redraw_s: 0.0,
            next_jump_s: 0.0,
            yaw_phase_rad: 0.0,
            segment_idx: 0,
            segment_t_s: 0.0,
            replay: None,
            rng: rng.clone(),
        };
        match spec {
            TrajectorySpec::Straight { speed_mps } => m.state.speed_mps = *speed_mps,
            TrajectorySpec::ScenarioB(b) => {
                m.target_speed_mps = rng.uniform(b.speed_min_mps, b.speed_max_mps);
                m.state.speed_mps = m.target_speed_mps;
                m.next_redraw_s = b.redraw_period_s;
                m.next_jump_s = 0.5 * b.jump_period_s;
                m.yaw_phase_rad = rng.uniform(0.0, 2.0 * core::f32::consts::PI);
            }
            TrajectorySpec::Segments(f) => {
                if let Some(SegmentMotion::SpeedMps(v)) = f.segments.first().map(|s| s.motion) {
                    m.state.speed_mps = v;
                }
            }
            TrajectorySpec::Recorded(p) => {
                let (replay, s) = recorded::Replay::new(p);
                m.set_replay_state(&s);
                m.replay = Some(replay);
            }
        }
        m.rng = rng;
        m.state.yaw_rate_rps = m.yaw_rate_at(0.0);
        m
    }

    /// A recorded path's state, its velocity split along and across the heading.
    fn set_replay_state(&mut self, s: &recorded::ReplayState) {
        let (c, sn) = (fmath::cos_f64(s.yaw_rad), fmath::sin_f64(s.yaw_rad));
        self.state = UgvPlanarState {
            x_m: s.x_m as f32,
            y_m: s.y_m as f32,
            yaw_rad: fmath::wrap_angle(fmath::wrap_angle_f64(s.yaw_rad) as f32),
            speed_mps: (s.vx_mps * c + s.vy_mps * sn) as f32,
            yaw_rate_rps: s.yaw_rate_rps as f32,
            lateral_speed_mps: (-s.vx_mps * sn + s.vy_mps * c) as f32,
        };
    }

    pub fn state(&self) -> &UgvPlanarState {
        &self.state
    }

    fn yaw_rate_at(&self, t_s: f32) -> f32 {
        match &self.spec {
            TrajectorySpec::Straight { .. } => 0.0,
            TrajectorySpec::ScenarioB(b) => {
                b.yaw_rate_amplitude_rps
                    * fmath::sin(
                        2.0 * core::f32::consts::PI * t_s / b.yaw_rate_period_s
                            + self.yaw_phase_rad,
                    )
            }
            TrajectorySpec::Segments(f) => {
                f.segments.get(self.segment_idx).map_or(0.0, |s| s.yaw_rate_rps)
            }
            TrajectorySpec::Recorded(_) => self.state.yaw_rate_rps,
        }
    }

    /// Advances by `dt_s` and returns the new state. On a recorded path the velocity and
    /// yaw rate are the finite difference over this step of the interpolated log.
    pub fn step(&mut self, dt_s: f32) -> UgvPlanarState {
        if let Some(replay) = &mut self.replay {
            if dt_s > 0.0 {
                let s = replay.step(f64::from(dt_s));
                self.set_replay_state(&s);
                self.t_s += dt_s;
            }
            return self.state;
        }
        self.update_speed(dt_s);
        let yaw_rate = self.yaw_rate_at(self.t_s);
        self.state.yaw_rate_rps = yaw_rate;
        // Midpoint integration of the unicycle model.
        let yaw_mid = self.state.yaw_rad + 0.5 * yaw_rate * dt_s;
        self.state.x_m += self.state.speed_mps * fmath::cos(yaw_mid) * dt_s;
        self.state.y_m += self.state.speed_mps * fmath::sin(yaw_mid) * dt_s;
        self.state.yaw_rad = fmath::wrap_angle(self.state.yaw_rad + yaw_rate * dt_s);
        self.t_s += dt_s;
        self.state
    }

    fn update_speed(&mut self, dt_s: f32) {
        match &self.spec {
            TrajectorySpec::Straight { speed_mps } => self.state.speed_mps = *speed_mps,
            TrajectorySpec::ScenarioB(b) => {
                let b = b.clone();
                if self.t_s >= self.next_redraw_s {
                    self.target_speed_mps = self.rng.uniform(b.speed_min_mps, b.speed_max_mps);
                    self.next_redraw_s += b.redraw_period_s;
                }
                if self.t_s >= self.next_jump_s {
                    let jump = self.rng.uniform(-b.jump_max_mps, b.jump_max_mps);
                    self.state.speed_mps = (self.state.speed_mps + jump).max(0.0);
                    self.target_speed_mps = (self.target_speed_mps + jump).max(0.0);
                    self.next_jump_s += b.jump_period_s;
                }
                let dv = self.target_speed_mps - self.state.speed_mps;
                let max_dv = b.redraw_accel_mps2 * dt_s;
                self.state.speed_mps += dv.clamp(-max_dv, max_dv);
            }
            TrajectorySpec::Segments(f) => {
                let n = f.segments.len();
                while self.segment_idx < n
                    && self.segment_t_s >= f.segments[self.segment_idx].duration_s
                {
                    self.segment_t_s -= f.segments[self.segment_idx].duration_s;
                    self.segment_idx += 1;
                    if self.segment_idx == n && f.repeat {
                        self.segment_idx = 0;
                    }
                    if let Some(SegmentMotion::SpeedMps(v)) =
                        f.segments.get(self.segment_idx).map(|s| s.motion)
                    {
                        self.state.speed_mps = v;
                    }
                }
                if let Some(seg) = f.segments.get(self.segment_idx) {
                    if let SegmentMotion::AccelMps2(a) = seg.motion {
                        let v = self.state.speed_mps;
                        let next = v + a * dt_s;
                        self.state.speed_mps = if v < 0.0 { next.min(0.0) } else { next.max(0.0) };
                    }
                }
                self.segment_t_s += dt_s;
            }
            // Follows the log in `step`, never through the speed.
            TrajectorySpec::Recorded(_) => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_line_moves_along_x() {
        let mut m = UgvMotion::new(&TrajectorySpec::Straight { speed_mps: 0.5 }, 1);
        for _ in 0..200 {
            m.step(0.01);
        }
        let s = m.state();
        assert!((s.x_m - 1.0).abs() < 1e-4, "{s:?}");
        assert_eq!(s.y_m, 0.0);
    }

    #[test]
    fn scenario_b_speeds_stay_in_range_and_path_curves() {
        let mut m = UgvMotion::new(&TrajectorySpec::scenario_b(), 3);
        let mut min_v = f32::MAX;
        let mut max_v: f32 = 0.0;
        for _ in 0..6000 {
            let s = m.step(0.01);
            min_v = min_v.min(s.speed_mps);
            max_v = max_v.max(s.speed_mps);
        }
        assert!(min_v >= 0.0 && max_v <= 1.0 + 1e-5, "{min_v} {max_v}");
        assert!(max_v - min_v > 0.1, "speed should vary: {min_v}..{max_v}");
        assert!(m.state().y_m.abs() > 0.05, "path should curve");
    }

    #[test]
    fn segments_follow_speed_and_acceleration() {
        let file = TrajectoryFile::parse(
            "[[segments]]\nduration_s = 1.0\nspeed_mps = 1.0\n[[segments]]\nduration_s = 1.0\naccel_mps2 = -0.5\n",
            "t.toml",
        )
        .unwrap();
        let mut m = UgvMotion::new(&TrajectorySpec::Segments(file), 0);
        for _ in 0..200 {
            m.step(0.01);
        }
        // 1 m in the first second, then 1.0 -> 0.5 m/s: 0.75 m more.
        assert!((m.state().x_m - 1.75).abs() < 0.02, "{:?}", m.state());
        assert!((m.state().speed_mps - 0.5).abs() < 0.01);
    }

    #[test]
    fn malformed_files_name_the_field_and_line() {
        let err = TrajectoryFile::parse("[[segments]]\nduration_s = 1.0\nspeed_mps = 0.5\n\n[[segments]]\nduration_s = -2.0\nspeed_mps = 1.0\n", "bad.toml")
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            "trajectory file bad.toml: segments[1] (line 5): duration_s must be within (0, 36000] s, got -2"
        );
        let err = TrajectoryFile::parse(
            "{\"segments\": [\n{\"duration_s\": 1.0, \"speed_mps\": 9.0}\n]}",
            "bad.json",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            err,
            "trajectory file bad.json: segments[0] (line 2): speed_mps must be within [-5, 5] m/s (negative: in reverse), got 9"
        );
        let err =
            TrajectoryFile::parse("[[segments]]\nduration_s = 1.0\nspeed = 1.0\n", "bad.toml")
                .unwrap_err()
                .to_string();
        assert!(err.contains("speed"), "{err}");
        let err = TrajectoryFile::parse("segments = []\n", "empty.toml").unwrap_err().to_string();
        assert!(err.contains("segments"), "{err}");
    }
}
