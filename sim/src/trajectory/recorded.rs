//! UGV paths replayed from a recorded log: samples of time, position and heading,
//! read from a CSV file or given inline in a config.
//!
//! The path is relative: the log is shifted and rotated so that its first sample is at
//! the origin heading +x at t = 0, where the simulator's UGV starts (ARCHITECTURE.md,
//! "Conventions"), so a log in any map frame (UTM, a local ENU origin) can be replayed.
//! Between samples the position is linear in time and the heading turns along the
//! shortest angle; after the last sample the UGV stops and holds its last pose.
//! Everything is f64 arithmetic with `libm` trigonometry, so a replay is bit-identical
//! on every platform.

use serde::{Deserialize, Serialize};

use crate::fmath;

/// Most samples in one recorded path (a 10 Hz log of almost three hours).
pub const MAX_SAMPLES: usize = 100_000;
/// Longest time between two samples; a longer gap is a hole in the log, not a path.
pub const MAX_GAP_S: f64 = 10.0;
/// Fastest speed two consecutive samples may imply; a faster jump is a glitch in the log
/// (a GPS fix that jumped), not a ground vehicle.
pub const MAX_IMPLIED_SPEED_MPS: f64 = 10.0;

/// One sample of a recorded UGV log: when, where (ENU) and which way it headed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathSample {
    pub t_s: f64,
    pub x_m: f64,
    pub y_m: f64,
    /// Heading from +x (east), counter-clockwise; wrapped or unwrapped, either works.
    pub yaw_rad: f64,
}

/// A UGV path recorded from a real vehicle, followed by interpolation (see the module).
///
/// The samples are kept as given (in the log's own frame and clock); [`Self::relative`]
/// gives the path the simulator follows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedPath {
    /// Where the log came from (its file name), shown in evaluation labels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// At least 2, at most [`MAX_SAMPLES`], in strictly increasing time.
    pub samples: Vec<PathSample>,
}

/// A sample that breaks a rule of [`RecordedPath::check`]; comparisons are with the
/// sample before it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SampleError {
    #[error("not a finite number ({value})")]
    NotFinite { field: &'static str, value: f64 },
    #[error("time is negative ({t_s:?} s)")]
    NegativeTime { t_s: f64 },
    #[error("time goes backwards ({t_s:?} s after {prev_t_s:?} s)")]
    Backwards { t_s: f64, prev_t_s: f64 },
    #[error("time does not advance ({t_s:?} s twice)")]
    Repeated { t_s: f64 },
    #[error("gap of {gap_s:?} s after {prev_t_s:?} s: at most 10 s between samples")]
    Gap { gap_s: f64, prev_t_s: f64 },
    #[error(
        "implied speed {speed_mps:.1} m/s since the sample at {prev_t_s:?} s: at most 10 m/s (a glitch in the log?)"
    )]
    Speed { speed_mps: f64, prev_t_s: f64 },
}

impl SampleError {
    /// The sample's field at fault, where one is (the speed rule blames the pair).
    pub fn field(&self) -> Option<&'static str> {
        match self {
            SampleError::NotFinite { field, .. } => Some(field),
            SampleError::NegativeTime { .. }
            | SampleError::Backwards { .. }
            | SampleError::Repeated { .. }
            | SampleError::Gap { .. } => Some("t_s"),
            SampleError::Speed { .. } => None,
        }
    }
}

/// A recorded path that breaks a rule: the number of samples, or one sample's.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    #[error("at least 2 samples are needed, got {0}")]
    TooFew(usize),
    #[error("at most 100000 samples, got {0}")]
    TooMany(usize),
    /// (`rule`, not `source`: the message already says it, so error chains do not repeat it.)
    #[error("samples[{index}]: {rule}")]
    Sample { index: usize, rule: SampleError },
}

/// A CSV log that could not be read; the message names the line and, for a bad value,
/// the column (as the header spells it).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CsvError {
    #[error("no header line: expected columns t_s,x_m,y_m,yaw_rad (or time,x,y,yaw)")]
    NoHeader,
    #[error("line {line}: the header has no {column} column (or {alias}); the first line that is not blank or a comment names the columns, e.g. t_s,x_m,y_m,yaw_rad")]
    MissingColumn { line: usize, column: &'static str, alias: &'static str },
    #[error("line {line}: column {column} appears twice in the header")]
    DuplicateColumn { line: usize, column: String },
    #[error("line {line}: {found} fields, the header (line {header_line}) has {expected}")]
    FieldCount { line: usize, found: usize, expected: usize, header_line: usize },
    #[error("line {line}: {column}: not a number ({text:?})")]
    NotANumber { line: usize, column: String, text: String },
    #[error("line {line}: {column}: not a finite number ({text})")]
    NotFinite { line: usize, column: String, text: String },
    #[error("line {line}: more than 100000 samples")]
    TooMany { line: usize },
    #[error("at least 2 samples are needed, got {count}")]
    TooFew { count: usize },
    #[error("line {line}: {rule}")]
    Sample { line: usize, rule: SampleError },
}

/// Which field of a line holds which value, and how the header spells it.
struct Header {
    line: usize,
    fields: usize,
    /// (index, name as written) for t_s, x_m, y_m, yaw_rad.
    columns: [(usize, String); 4],
}

/// The accepted names of the four columns, in [`PathSample`] order.
const COLUMNS: [(&str, &str); 4] =
    [("t_s", "time"), ("x_m", "x"), ("y_m", "y"), ("yaw_rad", "yaw")];

impl Header {
    fn parse(line: usize, fields: &[&str]) -> Result<Self, CsvError> {
        let mut found: [Option<(usize, String)>; 4] = Default::default();
        for (i, raw) in fields.iter().enumerate() {
            let name = raw.trim_matches('"').trim();
            let lower = name.to_ascii_lowercase();
            let Some(k) = COLUMNS.iter().position(|(c, a)| lower == *c || lower == *a) else {
                continue; // an extra column, ignored
            };
            if found[k].is_some() {
                return Err(CsvError::DuplicateColumn { line, column: name.to_string() });
            }
            found[k] = Some((i, name.to_string()));
        }
        let mut columns: [(usize, String); 4] = Default::default();
        for (k, slot) in found.into_iter().enumerate() {
            let (column, alias) = COLUMNS[k];
            columns[k] = slot.ok_or(CsvError::MissingColumn { line, column, alias })?;
        }
        Ok(Header { line, fields: fields.len(), columns })
    }

    fn sample(&self, line: usize, fields: &[&str]) -> Result<PathSample, CsvError> {
        if fields.len() != self.fields {
            return Err(CsvError::FieldCount {
                line,
                found: fields.len(),
                expected: self.fields,
                header_line: self.line,
            });
        }
        let mut v = [0.0f64; 4];
        for (k, (i, name)) in self.columns.iter().enumerate() {
            let text = fields[*i];
            let x: f64 = text.parse().map_err(|_| CsvError::NotANumber {
                line,
                column: name.clone(),
                text: text.to_string(),
            })?;
            if !x.is_finite() {
                return Err(CsvError::NotFinite {
                    line,
                    column: name.clone(),
                    text: text.to_string(),
                });
            }
            v[k] = x;
        }
        Ok(PathSample { t_s: v[0], x_m: v[1], y_m: v[2], yaw_rad: v[3] })
    }
}

impl RecordedPath {
    /// Reads a CSV log: a header line naming the columns `t_s,x_m,y_m,yaw_rad` (or
    /// `time,x,y,yaw`; any order, any case; other columns are ignored), then one sample
    /// per line, comma separated. Blank lines and lines starting with `#` are skipped.
    /// The samples must pass [`Self::check`]; errors name the line (and the column).
    pub fn from_csv(text: &str) -> Result<Self, CsvError> {
        let mut header: Option<Header> = None;
        let mut samples = Vec::new();
        let mut sample_lines = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = raw.trim_start_matches('\u{feff}').trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            match &header {
                None => header = Some(Header::parse(line_no, &fields)?),
                Some(h) => {
                    if samples.len() == MAX_SAMPLES {
                        return Err(CsvError::TooMany { line: line_no });
                    }
                    samples.push(h.sample(line_no, &fields)?);
                    sample_lines.push(line_no);
                }
            }
        }
        if header.is_none() {
            return Err(CsvError::NoHeader);
        }
        if samples.len() < 2 {
            return Err(CsvError::TooFew { count: samples.len() });
        }
        let path = RecordedPath { name: None, samples };
        path.check().map_err(|e| match e {
            PathError::Sample { index, rule } => {
                CsvError::Sample { line: sample_lines[index], rule }
            }
            PathError::TooFew(count) => CsvError::TooFew { count },
            PathError::TooMany(_) => {
                CsvError::TooMany { line: sample_lines.last().copied().unwrap_or(0) }
            }
        })?;
        Ok(path)
    }

    /// Reads a CSV log file (see [`Self::from_csv`]), named after its file name.
    pub fn load(path: &std::path::Path) -> Result<Self, super::TrajectoryFileError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| super::TrajectoryFileError::Io { path: shown.clone(), source })?;
        let mut rec = Self::from_csv(&text)
            .map_err(|error| super::TrajectoryFileError::Csv { path: shown.clone(), error })?;
        rec.name = Some(path.file_name().map_or(shown, |n| n.to_string_lossy().into_owned()));
        Ok(rec)
    }

    /// The rules a path must keep: 2 to [`MAX_SAMPLES`] samples of finite values, time
    /// not negative and strictly increasing, at most [`MAX_GAP_S`] between samples, and
    /// no pair implying more than [`MAX_IMPLIED_SPEED_MPS`].
    pub fn check(&self) -> Result<(), PathError> {
        let n = self.samples.len();
        if n < 2 {
            return Err(PathError::TooFew(n));
        }
        if n > MAX_SAMPLES {
            return Err(PathError::TooMany(n));
        }
        let mut prev: Option<&PathSample> = None;
        for (index, s) in self.samples.iter().enumerate() {
            let err = |rule| PathError::Sample { index, rule };
            for (field, value) in
                [("t_s", s.t_s), ("x_m", s.x_m), ("y_m", s.y_m), ("yaw_rad", s.yaw_rad)]
            {
                if !value.is_finite() {
                    return Err(err(SampleError::NotFinite { field, value }));
                }
            }
            if s.t_s < 0.0 {
                return Err(err(SampleError::NegativeTime { t_s: s.t_s }));
            }
            if let Some(p) = prev {
                let dt = s.t_s - p.t_s;
                if dt < 0.0 {
                    return Err(err(SampleError::Backwards { t_s: s.t_s, prev_t_s: p.t_s }));
                }
                if dt == 0.0 {
                    return Err(err(SampleError::Repeated { t_s: s.t_s }));
                }
                if dt > MAX_GAP_S {
                    return Err(err(SampleError::Gap { gap_s: dt, prev_t_s: p.t_s }));
                }
                let speed = (s.x_m - p.x_m).hypot(s.y_m - p.y_m) / dt;
                if speed > MAX_IMPLIED_SPEED_MPS {
                    return Err(err(SampleError::Speed { speed_mps: speed, prev_t_s: p.t_s }));
                }
            }
            prev = Some(s);
        }
        Ok(())
    }

    /// The path in the simulator's frame: shifted and rotated so that the first sample
    /// is at the origin heading +x at t = 0 (headings wrapped to (-pi, pi]).
    pub fn relative(&self) -> RecordedPath {
        let Some(first) = self.samples.first().copied() else { return self.clone() };
        let (c, s) = (fmath::cos_f64(first.yaw_rad), fmath::sin_f64(first.yaw_rad));
        let samples = self
            .samples
            .iter()
            .map(|p| {
                let (dx, dy) = (p.x_m - first.x_m, p.y_m - first.y_m);
                PathSample {
                    t_s: p.t_s - first.t_s,
                    x_m: c * dx + s * dy,
                    y_m: -s * dx + c * dy,
                    yaw_rad: fmath::wrap_angle_f64(p.yaw_rad - first.yaw_rad),
                }
            })
            .collect();
        RecordedPath { name: self.name.clone(), samples }
    }

    /// The pose at `t_s` on the samples as they are (call it on [`Self::relative`] for the
    /// simulator's frame): linear in position, the heading along the shortest angle
    /// (the result is not wrapped); the first pose before the first sample, the last
    /// after the last. `t_s` is this path's field `t_s` (time of the log, not of the episode).
    pub fn pose_at(&self, t_s: f64) -> PathSample {
        let Some(first) = self.samples.first().copied() else {
            return PathSample { t_s, x_m: 0.0, y_m: 0.0, yaw_rad: 0.0 };
        };
        // The first sample after t_s.
        let i = self.samples.partition_point(|p| p.t_s <= t_s);
        let (a, b) = match (i.checked_sub(1), self.samples.get(i)) {
            (None, _) => return PathSample { t_s, ..first },
            (Some(k), None) => return PathSample { t_s, ..self.samples[k] },
            (Some(k), Some(b)) => (self.samples[k], *b),
        };
        let f = (t_s - a.t_s) / (b.t_s - a.t_s);
        PathSample {
            t_s,
            x_m: a.x_m + f * (b.x_m - a.x_m),
            y_m: a.y_m + f * (b.y_m - a.y_m),
            yaw_rad: a.yaw_rad + f * fmath::wrap_angle_f64(b.yaw_rad - a.yaw_rad),
        }
    }

    /// The log's duration (last sample's time minus the first's).
    pub fn duration_s(&self) -> f64 {
        match (self.samples.first(), self.samples.last()) {
            (Some(a), Some(b)) => b.t_s - a.t_s,
            _ => 0.0,
        }
    }
}

/// The state a [`super::UgvMotion`] keeps while replaying a recorded path.
#[derive(Clone, Debug)]
pub(crate) struct Replay {
    /// The path in the simulator's frame.
    path: RecordedPath,
    /// Time since the start of the episode (f64 so that a long log keeps its resolution).
    t_s: f64,
    /// The pose at `t_s`.
    pose: PathSample,
}

/// A replay's kinematic state: pose, world-frame velocity and yaw rate, all f64.
pub(crate) struct ReplayState {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub yaw_rate_rps: f64,
}

impl Replay {
    /// Starts at the first sample, moving as between the first two samples.
    pub fn new(path: &RecordedPath) -> (Self, ReplayState) {
        let path = path.relative();
        let pose = path.pose_at(0.0);
        let (mut vx, mut vy, mut wz) = (0.0, 0.0, 0.0);
        if let [a, b, ..] = path.samples.as_slice() {
            let dt = b.t_s - a.t_s;
            if dt > 0.0 {
                vx = (b.x_m - a.x_m) / dt;
                vy = (b.y_m - a.y_m) / dt;
                wz = fmath::wrap_angle_f64(b.yaw_rad - a.yaw_rad) / dt;
            }
        }
        let state = ReplayState {
            x_m: pose.x_m,
            y_m: pose.y_m,
            yaw_rad: pose.yaw_rad,
            vx_mps: vx,
            vy_mps: vy,
            yaw_rate_rps: wz,
        };
        (Replay { path, t_s: 0.0, pose }, state)
    }

    /// Advances by `dt_s` (> 0): the new pose, and velocity and yaw rate as the finite
    /// difference over this step, so that they agree with the poses the UGV moves through
    /// (zero once the log has ended).
    pub fn step(&mut self, dt_s: f64) -> ReplayState {
        let t_next = self.t_s + dt_s;
        let next = self.path.pose_at(t_next);
        let state = ReplayState {
            x_m: next.x_m,
            y_m: next.y_m,
            yaw_rad: next.yaw_rad,
            vx_mps: (next.x_m - self.pose.x_m) / dt_s,
            vy_mps: (next.y_m - self.pose.y_m) / dt_s,
            yaw_rate_rps: fmath::wrap_angle_f64(next.yaw_rad - self.pose.yaw_rad) / dt_s,
        };
        self.t_s = t_next;
        self.pose = next;
        state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::{TrajectorySpec, UgvMotion};
    use core::f64::consts::{FRAC_PI_2, PI};

    fn sample(t_s: f64, x_m: f64, y_m: f64, yaw_rad: f64) -> PathSample {
        PathSample { t_s, x_m, y_m, yaw_rad }
    }

    fn path(samples: Vec<PathSample>) -> RecordedPath {
        RecordedPath { name: None, samples }
    }

    fn run(p: &RecordedPath, seconds: f32, dt_s: f32) -> UgvMotion {
        let mut m = UgvMotion::new(&TrajectorySpec::Recorded(p.clone()), 0);
        for _ in 0..(seconds / dt_s).round() as usize {
            m.step(dt_s);
        }
        m
    }

    #[test]
    fn interpolates_at_and_between_samples_and_turns_the_short_way() {
        let p = path(vec![sample(0.0, 0.0, 0.0, 3.0), sample(2.0, 2.0, 4.0, -3.0)]);
        assert_eq!(p.pose_at(0.0), sample(0.0, 0.0, 0.0, 3.0));
        let end = p.pose_at(2.0);
        assert_eq!((end.x_m, end.y_m), (2.0, 4.0));
        let mid = p.pose_at(1.0);
        assert_eq!((mid.x_m, mid.y_m), (1.0, 2.0));
        // 3.0 -> -3.0 rad is 0.283 rad counter-clockwise through pi, not 6 rad back.
        assert!((mid.yaw_rad - (3.0 + 0.5 * (2.0 * PI - 6.0))).abs() < 1e-12, "{mid:?}");
        let quarter = p.pose_at(0.5);
        assert_eq!((quarter.x_m, quarter.y_m), (0.5, 1.0));
        // before the first sample and after the last: held
        assert_eq!(p.pose_at(-1.0).x_m, 0.0);
        assert_eq!((p.pose_at(9.0).x_m, p.pose_at(9.0).y_m), (2.0, 4.0));
    }

    #[test]
    fn the_log_is_replayed_from_the_origin_heading_east() {
        // A vehicle at (100, 50) heading north drives 1 m/s north, starting at t = 20 s.
        let p = path(vec![
            sample(20.0, 100.0, 50.0, FRAC_PI_2),
            sample(22.0, 100.0, 52.0, FRAC_PI_2),
            sample(24.0, 100.0, 54.0, FRAC_PI_2),
        ]);
        let rel = p.relative();
        assert_eq!(rel.samples[0], sample(0.0, 0.0, 0.0, 0.0));
        assert!((rel.samples[2].x_m - 4.0).abs() < 1e-12 && rel.samples[2].y_m.abs() < 1e-12);
        let m = UgvMotion::new(&TrajectorySpec::Recorded(p.clone()), 0);
        let s0 = *m.state();
        assert_eq!((s0.x_m, s0.y_m, s0.yaw_rad), (0.0, 0.0, 0.0));
        assert!((s0.speed_mps - 1.0).abs() < 1e-6, "moving from the start: {s0:?}");
        let s = *run(&p, 3.0, 0.01).state();
        assert!((s.x_m - 3.0).abs() < 1e-4 && s.y_m.abs() < 1e-4, "{s:?}");
        assert!(s.yaw_rad.abs() < 1e-6 && (s.speed_mps - 1.0).abs() < 1e-3, "{s:?}");
    }

    #[test]
    fn an_east_going_log_moves_the_lp_along_x_at_its_speed() {
        let samples = (0..=10).map(|i| sample(i as f64, 0.5 * i as f64, 0.0, 0.0)).collect();
        let m = run(&path(samples), 4.0, 0.0025);
        let (vx, vy) = m.state().velocity_mps();
        assert!((vx - 0.5).abs() < 1e-3 && vy.abs() < 1e-6, "({vx}, {vy})");
        assert!((m.state().x_m - 2.0).abs() < 1e-3, "{:?}", m.state());
    }

    #[test]
    fn a_reversing_log_has_a_negative_forward_speed() {
        // Heading east, backing up west at 0.4 m/s.
        let p = path(vec![sample(0.0, 10.0, 0.0, 0.0), sample(5.0, 8.0, 0.0, 0.0)]);
        let s = *run(&p, 2.0, 0.01).state();
        assert!((s.speed_mps + 0.4).abs() < 1e-3, "{s:?}");
        assert!((s.x_m + 0.8).abs() < 1e-3 && s.yaw_rad == 0.0, "{s:?}");
        assert!((s.velocity_mps().0 + 0.4).abs() < 1e-3);
    }

    #[test]
    fn velocity_agrees_with_the_positions_even_when_heading_and_course_differ() {
        // Turns while crabbing sideways: the heading is not the direction of travel.
        let samples: Vec<PathSample> = (0..=20)
            .map(|i| {
                let t = i as f64 * 0.5;
                sample(t, 0.3 * t, 0.1 * t * t, 0.2 * t)
            })
            .collect();
        let p = path(samples);
        let dt = 0.01f32;
        let mut m = UgvMotion::new(&TrajectorySpec::Recorded(p), 0);
        let (mut x, mut y) = (0.0f64, 0.0f64);
        for _ in 0..800 {
            let s = m.step(dt);
            let (vx, vy) = s.velocity_mps();
            x += f64::from(vx) * f64::from(dt);
            y += f64::from(vy) * f64::from(dt);
        }
        let s = m.state();
        assert!(s.lateral_speed_mps.abs() > 0.1, "crabbing: {s:?}");
        assert!((x - f64::from(s.x_m)).abs() < 1e-3 && (y - f64::from(s.y_m)).abs() < 1e-3);
        assert!((s.yaw_rate_rps - 0.2).abs() < 1e-3, "{s:?}");
    }

    #[test]
    fn the_ugv_stops_after_the_last_sample() {
        let p = path(vec![
            sample(0.0, 0.0, 0.0, 0.0),
            sample(1.0, 1.0, 0.0, 0.0),
            sample(2.0, 2.0, 1.0, 0.5),
        ]);
        let s = *run(&p, 5.0, 0.01).state();
        assert!((s.x_m - 2.0).abs() < 1e-5 && (s.y_m - 1.0).abs() < 1e-5, "{s:?}");
        assert_eq!((s.speed_mps, s.lateral_speed_mps, s.yaw_rate_rps), (0.0, 0.0, 0.0));
        assert!((s.yaw_rad - 0.5).abs() < 1e-6);
        assert_eq!(s.velocity_mps(), (0.0, 0.0));
    }

    #[test]
    fn csv_columns_by_name_in_any_order_with_comments_and_extras() {
        let text =
            "\u{feff}# a log\n\nyaw, speed ,TIME,x,y\n0,9,0.0,0,0\n# pause\n0.1,9,1.0,1,0\n\n";
        let p = RecordedPath::from_csv(text).unwrap();
        assert_eq!(p.samples, vec![sample(0.0, 0.0, 0.0, 0.0), sample(1.0, 1.0, 0.0, 0.1)]);
        let p =
            RecordedPath::from_csv("t_s,x_m,y_m,yaw_rad\r\n0,1,2,3\r\n0.5,1.5,2,3\r\n").unwrap();
        assert_eq!(p.samples[1], sample(0.5, 1.5, 2.0, 3.0));
    }

    #[test]
    fn csv_errors_name_the_line_and_column() {
        let h = "t_s,x_m,y_m,yaw_rad\n";
        let err =
            |body: &str| RecordedPath::from_csv(&format!("{h}{body}")).unwrap_err().to_string();
        assert_eq!(err("0,0,0,0\n1,0,0,north\n"), "line 3: yaw_rad: not a number (\"north\")");
        assert_eq!(err("0,0,0,0\n1,0,,0\n"), "line 3: y_m: not a number (\"\")");
        assert_eq!(err("0,0,0,0\n1,inf,0,0\n"), "line 3: x_m: not a finite number (inf)");
        assert_eq!(
            err("5,0,0,0\n12.5,0,0,0\n\n# x\n12.0,0,0,0\n"),
            "line 6: time goes backwards (12.0 s after 12.5 s)"
        );
        assert_eq!(err("0,0,0,0\n0,1,0,0\n"), "line 3: time does not advance (0.0 s twice)");
        assert_eq!(err("-1,0,0,0\n1,0,0,0\n"), "line 2: time is negative (-1.0 s)");
        assert_eq!(
            err("0,0,0,0\n11,0,0,0\n"),
            "line 3: gap of 11.0 s after 0.0 s: at most 10 s between samples"
        );
        assert_eq!(
            err("0,0,0,0\n1,1,0,0\n2,40,0,0\n"),
            "line 4: implied speed 39.0 m/s since the sample at 1.0 s: at most 10 m/s (a glitch in the log?)"
        );
        assert_eq!(err("0,0,0,0\n1,0,0\n"), "line 3: 3 fields, the header (line 1) has 4");
        assert_eq!(err("0,0,0,0\n"), "at least 2 samples are needed, got 1");
        let e = RecordedPath::from_csv("# nothing\n\n").unwrap_err();
        assert_eq!(e, CsvError::NoHeader);
        let e = RecordedPath::from_csv("\ntime,x,yaw\n0,0,0\n").unwrap_err().to_string();
        assert!(e.starts_with("line 2: the header has no y_m column (or y)"), "{e}");
        let e = RecordedPath::from_csv("t_s,time,x,y,yaw\n").unwrap_err().to_string();
        assert_eq!(e, "line 1: column time appears twice in the header");
    }

    #[test]
    fn csv_refuses_more_than_the_sample_limit() {
        let mut text = String::from("t_s,x_m,y_m,yaw_rad\n");
        for i in 0..=MAX_SAMPLES {
            text.push_str(&format!("{}.0,0,0,0\n", i));
        }
        let e = RecordedPath::from_csv(&text).unwrap_err();
        assert_eq!(e, CsvError::TooMany { line: MAX_SAMPLES + 2 });
    }

    #[test]
    fn config_validation_names_the_sample_field() {
        let cfg = |samples: &str| {
            crate::SimConfig::from_json(&format!(
                r#"{{"trajectory": {{"kind": "recorded", "samples": {samples}}}}}"#
            ))
        };
        let ok = cfg(r#"[{"t_s": 0, "x_m": 5, "y_m": 1, "yaw_rad": 0.3},
                         {"t_s": 1, "x_m": 5.5, "y_m": 1, "yaw_rad": 0.3}]"#)
        .unwrap();
        assert!(matches!(ok.trajectory, TrajectorySpec::Recorded(ref p) if p.samples.len() == 2));
        let e = cfg(r#"[{"t_s": 0, "x_m": 0, "y_m": 0, "yaw_rad": 0},
                        {"t_s": 2, "x_m": 0, "y_m": 0, "yaw_rad": 0},
                        {"t_s": 1, "x_m": 0, "y_m": 0, "yaw_rad": 0}]"#)
        .unwrap_err();
        assert_eq!(e.field, "trajectory.samples[2].t_s");
        assert!(e.message.contains("time goes backwards"), "{e}");
        let e = cfg(r#"[{"t_s": 0, "x_m": 0, "y_m": 0, "yaw_rad": 0}]"#).unwrap_err();
        assert_eq!(e.field, "trajectory.samples");
        let e = cfg(r#"[{"t_s": 0, "x_m": 0, "y_m": 0, "yaw_rad": 0},
                        {"t_s": 1, "x_m": 30, "y_m": 0, "yaw_rad": 0}]"#)
        .unwrap_err();
        assert_eq!(e.field, "trajectory.samples[1]");
        assert!(cfg(r#"[{"t_s": 0, "x": 0, "y_m": 0, "yaw_rad": 0}]"#).is_err());
    }
}
