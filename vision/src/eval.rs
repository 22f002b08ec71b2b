//! Scores of a detector and a depth estimator on labelled frames: precision and recall
//! (a detection is right when its box overlaps the true one by IoU >= 0.5), mean IoU,
//! the box centre's and the LP centre's errors in pixels, false detections on frames
//! without the LP, and the depth error, by altitude band; and the time each stage takes.

use std::time::Instant;

use landing_sim::camera::{Camera, PixelBox};

use crate::dataset::{Sample, HEIGHT_BANDS_M};
use crate::detection::{DepthContext, DepthEstimator, Detector};

/// IoU at or above which a detection counts as the LP.
pub const IOU_MATCH: f32 = 0.5;

pub fn iou(a: &PixelBox, b: &PixelBox) -> f32 {
    let w = (a.x_max_px.min(b.x_max_px) - a.x_min_px.max(b.x_min_px)).max(0.0);
    let h = (a.y_max_px.min(b.y_max_px) - a.y_min_px.max(b.y_min_px)).max(0.0);
    let inter = w * h;
    let union = a.width_px() * a.height_px() + b.width_px() * b.height_px() - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// Sums over the frames of one altitude band.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BandScores {
    /// Frames in which some of the LP is in view.
    pub n_visible: usize,
    pub n_detected: usize,
    pub true_positives: usize,
    pub false_positives: usize,
    pub iou_sum: f32,
    pub box_center_err_px_sum: f32,
    pub lp_center_err_px_sum: f32,
    pub depth_abs_err_m_sum: f32,
    pub n_depth: usize,
}

impl BandScores {
    fn add(&mut self, o: &BandScores) {
        self.n_visible += o.n_visible;
        self.n_detected += o.n_detected;
        self.true_positives += o.true_positives;
        self.false_positives += o.false_positives;
        self.iou_sum += o.iou_sum;
        self.box_center_err_px_sum += o.box_center_err_px_sum;
        self.lp_center_err_px_sum += o.lp_center_err_px_sum;
        self.depth_abs_err_m_sum += o.depth_abs_err_m_sum;
        self.n_depth += o.n_depth;
    }
    pub fn precision(&self) -> f32 {
        self.true_positives as f32 / (self.true_positives + self.false_positives).max(1) as f32
    }
    pub fn recall(&self) -> f32 {
        self.true_positives as f32 / self.n_visible.max(1) as f32
    }
    /// Over frames with the LP in view and a detection.
    pub fn mean_iou(&self) -> f32 {
        self.iou_sum / self.n_detected.max(1) as f32
    }
    pub fn box_center_err_px(&self) -> f32 {
        self.box_center_err_px_sum / self.n_detected.max(1) as f32
    }
    pub fn lp_center_err_px(&self) -> f32 {
        self.lp_center_err_px_sum / self.n_detected.max(1) as f32
    }
    pub fn depth_err_m(&self) -> f32 {
        self.depth_abs_err_m_sum / self.n_depth.max(1) as f32
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scores {
    pub bands: [BandScores; 3],
    pub n_no_lp: usize,
    /// Detections on frames without the LP.
    pub false_detections_no_lp: usize,
    pub detect_us_per_frame: f32,
    pub depth_us_per_frame: f32,
}

impl Scores {
    /// All bands together (false detections on no-LP frames count against precision).
    pub fn total(&self) -> BandScores {
        let mut t = BandScores::default();
        for b in &self.bands {
            t.add(b);
        }
        t.false_positives += self.false_detections_no_lp;
        t
    }
}

/// Runs `detector` on every frame and `depth` on every detection of the LP.
pub fn evaluate(
    camera: &Camera,
    samples: &[Sample],
    detector: &mut dyn Detector,
    mut depth: Option<&mut dyn DepthEstimator>,
) -> Scores {
    let mut s = Scores::default();
    let (mut detect_s, mut depth_s, mut n_depth) = (0.0f64, 0.0f64, 0usize);
    for sample in samples {
        let t0 = Instant::now();
        let det = detector.detect(&sample.frame);
        detect_s += t0.elapsed().as_secs_f64();
        let label = &sample.frame.label;
        let Some(truth) = label.box_px else {
            s.n_no_lp += 1;
            s.false_detections_no_lp += usize::from(det.is_some());
            continue;
        };
        let band = &mut s.bands[crate::dataset::band_of(sample.height_m)];
        band.n_visible += 1;
        let Some(d) = det else { continue };
        band.n_detected += 1;
        let overlap = iou(&d.box_px, &truth);
        band.iou_sum += overlap;
        if overlap >= IOU_MATCH {
            band.true_positives += 1;
        } else {
            band.false_positives += 1;
        }
        let dist = |a: [f32; 2], b: [f32; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        band.box_center_err_px_sum += dist(d.box_px.center_px(), truth.center_px());
        band.lp_center_err_px_sum +=
            dist(d.center_px, label.center_px.unwrap_or(truth.center_px()));
        if let Some(est) = depth.as_deref_mut() {
            let ctx = DepthContext {
                camera,
                uav_rotation_xyzw: sample.scene.uav_rotation_xyzw,
                lp_turn_rad: None,
            };
            let t0 = Instant::now();
            let h = est.estimate_m(&sample.frame, &d, &ctx);
            depth_s += t0.elapsed().as_secs_f64();
            n_depth += 1;
            band.depth_abs_err_m_sum += (h - sample.height_m).abs();
            band.n_depth += 1;
        }
    }
    s.detect_us_per_frame = (1e6 * detect_s / samples.len().max(1) as f64) as f32;
    s.depth_us_per_frame = (1e6 * depth_s / n_depth.max(1) as f64) as f32;
    s
}

/// The scores as a table, one row per band and one for all frames.
pub fn table(name: &str, s: &Scores) -> String {
    let mut out = format!(
        "{name}: detect {:.0} us/frame, depth {:.0} us/detection; {} of {} frames without the LP detected (false)\n",
        s.detect_us_per_frame, s.depth_us_per_frame, s.false_detections_no_lp, s.n_no_lp
    );
    out += "  band (m)   frames  precision  recall  mean IoU  box-centre err px  LP-centre err px  depth err m\n";
    let total = s.total();
    let names =
        HEIGHT_BANDS_M.iter().map(|(lo, hi)| format!("{lo:.1}-{hi:.0}")).chain(["all".to_string()]);
    for (n, b) in names.zip(s.bands.iter().chain([&total])) {
        out += &format!(
            "  {n:<9} {:>7}  {:>9.3}  {:>6.3}  {:>8.3}  {:>17.2}  {:>16.2}  {:>11}\n",
            b.n_visible,
            b.precision(),
            b.recall(),
            b.mean_iou(),
            b.box_center_err_px(),
            b.lp_center_err_px(),
            if b.n_depth > 0 { format!("{:.3}", b.depth_err_m()) } else { "-".into() },
        );
    }
    out
}
