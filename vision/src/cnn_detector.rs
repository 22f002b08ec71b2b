//! The learned detector: a single-class, single-shot YOLO-style grid. Four 3x3
//! stride-2 convolutions take the 80x60 frame to a 5x4 grid of 16x15-pixel cells, and a
//! 3x3 head gives each cell seven numbers: the LP's objectness, its (clipped) box centre
//! within the cell, the box's log size, and the LP's *unclipped* projected centre
//! relative to the cell, so that the pipeline can back-project the LP's centre even when
//! the LP fills the image at low altitude. The head's 3x3 over the coarse grid lets
//! each cell see nearly the whole frame (receptive field 63 px), which the unclipped
//! centre needs. About 1.8 MFLOP and 14k parameters per 80x60 frame.

use burn::module::Module;
use burn::nn::conv::Conv2d;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use landing_sim::camera::{Frame, PixelBox};
use landing_sim::rng::{derive_seed, SimRng};
use serde::{Deserialize, Serialize};

use crate::checkpoint::{self, conv, values, Init};
use crate::config::VisionError;
use crate::dataset::Sample;
use crate::detection::{Detection, Detector};
use crate::plain_forward::ConvLayer;
use landing_sim::ConfigError;

const MAGIC: &[u8; 8] = b"LLVDET01";
const WHAT: &str = "detector";
/// Output channels of the four stride-2 convolutions.
pub const CHANNELS: [usize; 4] = [8, 16, 24, 32];
/// Numbers per cell: objectness, box centre (2), log box size (2), unclipped centre (2).
const OUT: usize = 7;
/// The unclipped centre is regressed in cells divided by this (its reach is the image
/// and more), and clamped to +- `UNCLIPPED_CLAMP` of those units in training.
const UNCLIPPED_SCALE_CELLS: f32 = 4.0;
const UNCLIPPED_CLAMP: f32 = 3.0;
/// A frame whose best cell scores less than this has no LP.
pub const DEFAULT_THRESHOLD: f32 = 0.5;
/// The default detector, trained by the command in docs/results.md.
pub const DEFAULT_CHECKPOINT: &[u8] = include_bytes!("../models/detector.bin");

/// The network.
#[derive(Module, Debug)]
pub struct DetectorNet {
    pub c1: Conv2d,
    pub c2: Conv2d,
    pub c3: Conv2d,
    pub c4: Conv2d,
    pub head: Conv2d,
}

impl DetectorNet {
    pub fn new(seed: u64, device: &Device) -> Self {
        let mut rng = SimRng::from_seed_and_stream(derive_seed(seed, 0x6465_7463, 0), 0);
        let [a, b, c, d] = CHANNELS;
        DetectorNet {
            c1: conv(&mut rng, [1, a], 3, 2, 1, Init::He, 0.0, device),
            c2: conv(&mut rng, [a, b], 3, 2, 1, Init::He, 0.0, device),
            c3: conv(&mut rng, [b, c], 3, 2, 1, Init::He, 0.0, device),
            c4: conv(&mut rng, [c, d], 3, 2, 1, Init::He, 0.0, device),
            head: conv(&mut rng, [d, OUT], 3, 1, 1, Init::Normal { std: 0.01 }, 0.0, device),
        }
    }

    /// `[batch, 1, h, w]` -> `[batch, 7, grid_h, grid_w]` (objectness as a logit).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = relu(self.c1.forward(x));
        let x = relu(self.c2.forward(x));
        let x = relu(self.c3.forward(x));
        let x = relu(self.c4.forward(x));
        self.head.forward(x)
    }
}

/// The grid a frame of `w x h` pixels maps to: four halvings, rounding up.
pub fn grid_dims(width_px: u32, height_px: u32) -> (usize, usize) {
    let halve4 = |n: u32| (0..4).fold(n as usize, |n, _| n.div_ceil(2));
    (halve4(width_px), halve4(height_px))
}

/// Pixels as the network sees them: about -1..1.
pub fn normalise_into(frame: &Frame, out: &mut Vec<f32>) {
    out.extend(frame.pixels.iter().map(|&p| p as f32 * (1.0 / 128.0) - 1.0));
}

/// What a checkpoint says of its network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectorHeader {
    pub format_version: u32,
    pub image_width_px: u32,
    pub image_height_px: u32,
    pub channels: [usize; 4],
    pub seed: u64,
    pub steps: usize,
    pub n_frames: usize,
    pub train_s: f32,
}

/// Training settings of [`train`].
#[derive(Clone, Debug)]
pub struct TrainDetectorConfig {
    pub seed: u64,
    pub steps: usize,
    pub batch: usize,
    pub lr: f64,
}

impl Default for TrainDetectorConfig {
    fn default() -> Self {
        Self { seed: 1, steps: 8000, batch: 32, lr: 3e-3 }
    }
}

/// One frame's targets on the grid: objectness, and the six regressed numbers with a
/// mask that is 1 only at the cell holding the box's centre.
fn targets(
    frame: &Frame,
    gw: usize,
    gh: usize,
    obj: &mut [f32],
    reg: &mut [f32],
    mask: &mut [f32],
) {
    let (cw, ch) = (frame.width_px as f32 / gw as f32, frame.height_px as f32 / gh as f32);
    let cells = gw * gh;
    let Some(b) = frame.label.box_px else { return };
    let [bx, by] = b.center_px();
    let (i, j) = (((bx / cw) as usize).min(gw - 1), ((by / ch) as usize).min(gh - 1));
    let k = j * gw + i;
    obj[k] = 1.0;
    let u = frame.label.center_px.unwrap_or([bx, by]);
    let cx = (i as f32 + 0.5) * cw;
    let cy = (j as f32 + 0.5) * ch;
    let t = [
        bx / cw - i as f32,
        by / ch - j as f32,
        (b.width_px().max(0.5) / cw).ln(),
        (b.height_px().max(0.5) / ch).ln(),
        ((u[0] - cx) / cw / UNCLIPPED_SCALE_CELLS).clamp(-UNCLIPPED_CLAMP, UNCLIPPED_CLAMP),
        ((u[1] - cy) / ch / UNCLIPPED_SCALE_CELLS).clamp(-UNCLIPPED_CLAMP, UNCLIPPED_CLAMP),
    ];
    for (c, v) in t.iter().enumerate() {
        reg[c * cells + k] = *v;
        mask[c * cells + k] = 1.0;
    }
}

/// Binary cross-entropy with logits, elementwise: `max(x, 0) - x y + ln(1 + e^-|x|)`.
fn bce_with_logits(x: Tensor<4>, y: Tensor<4>) -> Tensor<4> {
    relu(x.clone()) - x.clone() * y + x.abs().neg().exp().log1p()
}

/// Trains a detector on `samples` (all the same size); the checkpoint's bytes. No
/// frames, or a zero batch, is an error.
pub fn train(
    samples: &[Sample],
    cfg: &TrainDetectorConfig,
    mut log: impl FnMut(usize, f32),
) -> Result<Vec<u8>, VisionError> {
    let start = std::time::Instant::now();
    if samples.is_empty() || cfg.batch == 0 {
        return Err(ConfigError::new("samples", "no frames, or the batch is empty").into());
    }
    let device = Device::flex().autodiff();
    let mut net = DetectorNet::new(cfg.seed, &device);
    let mut optim = AdamConfig::new().init();
    let (w, h) = (samples[0].frame.width_px, samples[0].frame.height_px);
    let (gw, gh) = grid_dims(w, h);
    let cells = gw * gh;
    let mut rng = SimRng::from_seed_and_stream(derive_seed(cfg.seed, 0x6261_7463, 0), 0);
    let bsz = cfg.batch;
    for step in 0..cfg.steps {
        let mut x = Vec::with_capacity(bsz * (w * h) as usize);
        let (mut obj, mut reg, mut mask) =
            (vec![0.0; bsz * cells], vec![0.0; bsz * 6 * cells], vec![0.0; bsz * 6 * cells]);
        for n in 0..bsz {
            let s = &samples[(rng.next_u64() % samples.len() as u64) as usize];
            normalise_into(&s.frame, &mut x);
            targets(
                &s.frame,
                gw,
                gh,
                &mut obj[n * cells..(n + 1) * cells],
                &mut reg[n * 6 * cells..(n + 1) * 6 * cells],
                &mut mask[n * 6 * cells..(n + 1) * 6 * cells],
            );
        }
        let t = |v: Vec<f32>, c: usize| {
            Tensor::<4>::from_data(TensorData::new(v, [bsz, c, gh, gw]), &device)
        };
        let input =
            Tensor::<4>::from_data(TensorData::new(x, [bsz, 1, h as usize, w as usize]), &device);
        let out = net.forward(input);
        let logits = out.clone().slice([0..bsz, 0..1, 0..gh, 0..gw]);
        let pred = out.slice([0..bsz, 1..OUT, 0..gh, 0..gw]);
        let obj_loss = bce_with_logits(logits, t(obj, 1)).sum();
        let diff = (pred - t(reg, 6)) * t(mask, 6);
        let loss = (obj_loss + (diff.clone() * diff).sum().mul_scalar(2.0)).div_scalar(bsz as f64);
        if step % 100 == 0 || step + 1 == cfg.steps {
            log(step, values(loss.clone())[0]);
        }
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        // The rate falls linearly to a tenth by the last step: late steps settle the boxes.
        let lr = cfg.lr * (1.0 - 0.9 * step as f64 / cfg.steps as f64);
        net = optim.step(lr, net, grads);
    }
    let header = DetectorHeader {
        format_version: 1,
        image_width_px: w,
        image_height_px: h,
        channels: CHANNELS,
        seed: cfg.seed,
        steps: cfg.steps,
        n_frames: samples.len(),
        train_s: start.elapsed().as_secs_f32(),
    };
    Ok(checkpoint::write(MAGIC, &header, net.valid()))
}

/// The network's layers as plain loops (`plain_forward`), for inference.
#[derive(Clone, Debug)]
struct PlainNet {
    layers: [ConvLayer; 5],
}

impl PlainNet {
    fn new(net: &DetectorNet) -> Self {
        let l = |c: &Conv2d| ConvLayer::from_burn(c, 1);
        Self { layers: [l(&net.c1), l(&net.c2), l(&net.c3), l(&net.c4), l(&net.head)] }
    }
    fn forward(&self, x: &[f32], h: usize, w: usize, a: &mut Vec<f32>, b: &mut Vec<f32>) {
        a.clear();
        a.extend_from_slice(x);
        let (mut h, mut w) = (h, w);
        for (i, layer) in self.layers.iter().enumerate() {
            (h, w) = layer.forward(a, h, w, i + 1 < self.layers.len(), b);
            std::mem::swap(a, b);
        }
    }
}

/// The detector at inference.
#[derive(Debug)]
pub struct CnnDetector {
    header: DetectorHeader,
    net: DetectorNet,
    plain: PlainNet,
    device: Device,
    pub threshold: f32,
    input: Vec<f32>,
    scratch: [Vec<f32>; 2],
}

impl CnnDetector {
    /// An untrained detector (for tests: it must fail where a trained one passes).
    pub fn untrained(seed: u64, width_px: u32, height_px: u32) -> Self {
        let device = Device::flex();
        let header = DetectorHeader {
            format_version: 1,
            image_width_px: width_px,
            image_height_px: height_px,
            channels: CHANNELS,
            seed,
            steps: 0,
            n_frames: 0,
            train_s: 0.0,
        };
        Self::with_net(header, DetectorNet::new(seed, &device), device)
    }

    fn with_net(header: DetectorHeader, net: DetectorNet, device: Device) -> Self {
        Self {
            header,
            plain: PlainNet::new(&net),
            net,
            device,
            threshold: DEFAULT_THRESHOLD,
            input: Vec::new(),
            scratch: [Vec::new(), Vec::new()],
        }
    }

    /// A detector from a checkpoint written by [`train`]; a foreign, damaged or
    /// mismatched one is a [`VisionError::Checkpoint`] saying what does not fit.
    pub fn from_checkpoint(bytes: &[u8]) -> Result<Self, VisionError> {
        let (header, burnpack) = checkpoint::read::<DetectorHeader>(WHAT, MAGIC, bytes)?;
        if header.format_version != 1 {
            return Err(VisionError::checkpoint(
                WHAT,
                format!("format_version {} is not supported", header.format_version),
            ));
        }
        if header.channels != CHANNELS {
            return Err(VisionError::checkpoint(
                WHAT,
                format!("channels {:?} differ from this build's {CHANNELS:?}", header.channels),
            ));
        }
        if !(8..=4096).contains(&header.image_width_px)
            || !(8..=4096).contains(&header.image_height_px)
        {
            return Err(VisionError::checkpoint(
                WHAT,
                "image_width_px/image_height_px out of range",
            ));
        }
        let device = Device::flex();
        let net = checkpoint::load_into(WHAT, DetectorNet::new(0, &device), burnpack)?;
        Ok(Self::with_net(header, net, device))
    }

    /// The shipped default.
    pub fn default_model() -> Result<Self, VisionError> {
        Self::from_checkpoint(DEFAULT_CHECKPOINT)
    }

    pub fn header(&self) -> &DetectorHeader {
        &self.header
    }

    /// The raw grid for one frame, `[7][grid_h][grid_w]` with objectness as a logit,
    /// from the plain-loop forward pass; in the scratch buffer until the next call.
    pub fn grid(&mut self, frame: &Frame) -> &[f32] {
        self.input.clear();
        normalise_into(frame, &mut self.input);
        let (w, h) = (frame.width_px as usize, frame.height_px as usize);
        let [a, b] = &mut self.scratch;
        self.plain.forward(&self.input, h, w, a, b);
        a
    }

    /// [`grid`](Self::grid) computed by burn (the reference the plain loops are tested
    /// against).
    pub fn grid_burn(&mut self, frame: &Frame) -> Vec<f32> {
        self.input.clear();
        normalise_into(frame, &mut self.input);
        let (w, h) = (frame.width_px as usize, frame.height_px as usize);
        let x =
            Tensor::<4>::from_data(TensorData::new(self.input.clone(), [1, 1, h, w]), &self.device);
        values(self.net.forward(x))
    }
}

/// The best cell of a grid as a detection, if it scores at least `threshold`.
pub fn decode(grid: &[f32], width_px: u32, height_px: u32, threshold: f32) -> Option<Detection> {
    let (gw, gh) = grid_dims(width_px, height_px);
    let cells = gw * gh;
    let (k, &logit) = grid[..cells].iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    let confidence = 1.0 / (1.0 + (-logit).exp());
    if confidence < threshold {
        return None;
    }
    let (w, h) = (width_px as f32, height_px as f32);
    let (cw, ch) = (w / gw as f32, h / gh as f32);
    let (i, j) = ((k % gw) as f32, (k / gw) as f32);
    let g = |c: usize| grid[c * cells + k];
    let (bx, by) = ((i + g(1)) * cw, (j + g(2)) * ch);
    let (bw, bh) = (g(3).clamp(-6.0, 6.0).exp() * cw, g(4).clamp(-6.0, 6.0).exp() * ch);
    let box_px = PixelBox {
        x_min_px: (bx - 0.5 * bw).clamp(0.0, w),
        y_min_px: (by - 0.5 * bh).clamp(0.0, h),
        x_max_px: (bx + 0.5 * bw).clamp(0.0, w),
        y_max_px: (by + 0.5 * bh).clamp(0.0, h),
    };
    let regressed = [
        (i + 0.5) * cw + g(5) * UNCLIPPED_SCALE_CELLS * cw,
        (j + 0.5) * ch + g(6) * UNCLIPPED_SCALE_CELLS * ch,
    ];
    // The box's own centre is the sharper estimate while the whole LP is in view (1.6 px
    // against 5.2 px at 2-4 m on the test set); once the box is cut by the image's edge,
    // only the regressed centre of the whole LP says where it is.
    let clipped = box_px.x_min_px <= 0.0
        || box_px.y_min_px <= 0.0
        || box_px.x_max_px >= w
        || box_px.y_max_px >= h;
    let center_px = if clipped { regressed } else { box_px.center_px() };
    Some(Detection { box_px, center_px, confidence, whole_center: clipped })
}

impl Detector for CnnDetector {
    /// `None` also for a frame of another size than the network was trained on.
    fn detect(&mut self, frame: &Frame) -> Option<Detection> {
        if (frame.width_px, frame.height_px)
            != (self.header.image_width_px, self.header.image_height_px)
        {
            return None;
        }
        let threshold = self.threshold;
        decode(self.grid(frame), frame.width_px, frame.height_px, threshold)
    }
    fn name(&self) -> &'static str {
        "cnn"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{generate, DatasetConfig};
    use crate::eval::iou;
    use landing_sim::SimConfig;

    fn frames(seed: u64, n: usize) -> Vec<Sample> {
        let cfg = DatasetConfig { n_frames: n, ..Default::default() };
        generate(&SimConfig::default(), &cfg, seed).unwrap()
    }

    /// Share of frames with the LP in view where the detector's box overlaps the true
    /// one by IoU >= 0.3, and share of frames without it where it finds something.
    fn hit_rates(det: &mut CnnDetector, test: &[Sample]) -> (f32, f32) {
        let (mut hits, mut seen, mut false_hits, mut empty) = (0, 0, 0, 0);
        for s in test {
            let d = det.detect(&s.frame);
            match s.frame.label.box_px {
                Some(b) => {
                    seen += 1;
                    hits += usize::from(d.is_some_and(|d| iou(&d.box_px, &b) >= 0.3));
                }
                None => {
                    empty += 1;
                    false_hits += usize::from(d.is_some());
                }
            }
        }
        (hits as f32 / seen as f32, false_hits as f32 / empty.max(1) as f32)
    }

    #[test]
    fn a_briefly_trained_detector_finds_the_lp_and_an_untrained_one_does_not() {
        let train_set = frames(11, 64);
        let test = frames(12, 60);
        let cfg = TrainDetectorConfig { seed: 3, steps: 600, batch: 16, lr: 3e-3 };
        let bytes = train(&train_set, &cfg, |_, _| {}).unwrap();
        let mut trained = CnnDetector::from_checkpoint(&bytes).unwrap();
        let mut untrained = CnnDetector::untrained(3, 80, 60);
        let (hit, false_hit) = hit_rates(&mut trained, &test);
        // Where the best cell puts the box, whatever its score: the untrained net's
        // best cell is the chance level.
        (trained.threshold, untrained.threshold) = (0.0, 0.0);
        let (best_hit, _) = hit_rates(&mut trained, &test);
        let (best_hit0, _) = hit_rates(&mut untrained, &test);
        // Measured: 0.22 found at the default threshold, 0.37 by the best cell, 0 false
        // and 0 for the untrained net.
        assert!(hit > 0.1 && false_hit <= 0.2, "trained: {hit} found, {false_hit} false");
        assert!(best_hit >= 0.25, "trained: best cell finds {best_hit}");
        assert!(best_hit0 < 0.1, "untrained: {best_hit0} found");
    }

    #[test]
    fn damaged_or_mismatched_checkpoints_are_errors_naming_what_is_wrong() {
        let device = Device::flex();
        let mut header = CnnDetector::untrained(0, 80, 60).header;
        let good = checkpoint::write(MAGIC, &header, DetectorNet::new(0, &device));
        assert!(CnnDetector::from_checkpoint(&good).is_ok());
        let message = |bytes: &[u8]| match CnnDetector::from_checkpoint(bytes) {
            Err(VisionError::Checkpoint { what, message }) => format!("{what}: {message}"),
            other => panic!("expected a checkpoint error, got {:?}", other.map(|d| d.header)),
        };
        let mut flipped = good.clone();
        flipped[40] ^= 0x10;
        assert!(message(&flipped).contains("checksum"));
        assert!(message(&good[..good.len() / 2]).contains("checksum"));
        assert!(message(b"LLVDEP01rest").contains("magic"));
        assert!(message(&[]).contains("magic"));
        header.channels = [4, 4, 4, 4];
        let other = checkpoint::write(MAGIC, &header, DetectorNet::new(0, &device));
        assert!(message(&other).contains("channels"));
        header.channels = CHANNELS;
        let depth_net = crate::depth_cnn::DepthNet::new(0, &device);
        let wrong = checkpoint::write(MAGIC, &header, depth_net);
        assert!(message(&wrong).contains("weights"), "{}", message(&wrong));
    }

    #[test]
    fn the_plain_forward_pass_equals_burns() {
        let mut det = CnnDetector::untrained(9, 80, 60);
        for s in frames(14, 4) {
            let plain = det.grid(&s.frame).to_vec();
            let reference = det.grid_burn(&s.frame);
            assert_eq!(plain.len(), OUT * 20);
            let worst =
                plain.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
            assert!(worst < 1e-4, "differs by {worst}");
        }
    }

    #[test]
    fn the_shipped_detector_loads_and_finds_the_lp() {
        let mut det = CnnDetector::default_model().unwrap();
        let (hit, false_hit) = hit_rates(&mut det, &frames(13, 60));
        assert!(hit >= 0.75 && false_hit <= 0.2, "{hit} found, {false_hit} false");
        // Another resolution than it was trained on finds nothing rather than garbage.
        let f = Frame {
            width_px: 16,
            height_px: 16,
            pixels: vec![0; 256],
            ..frames(13, 1)[0].frame.clone()
        };
        assert!(det.detect(&f).is_none());
    }
}
