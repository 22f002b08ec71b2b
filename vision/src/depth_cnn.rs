//! The Depth Estimator of section IV-A as written: the detected box and ten pixels
//! around it are cropped and resized to a fixed 32x32 input; two 5x5 convolutions of
//! ten channels, each followed by ReLU and a 2x2 subsampling; one fully connected output,
//! the height of the UAV's centre above the LP's top. Weights N(0, 0.01), biases 0.1;
//! SGD with momentum 0.9 and learning rate 1e-3 on the Huber loss. It trains offline on
//! rendered frames, or online (`VisionConfig::depth_online`) against the simulator's true
//! height until its error stays under `depth_stop_error_m` for `depth_stop_streak`
//! estimates in a row, then freezes.
//!
//! The fixed ten-pixel margin is what keeps the scale: after resizing, a far LP is a
//! small patch inside a wide margin, a near one nearly fills the input.

use burn::module::Module;
use burn::nn::conv::Conv2d;
use burn::nn::loss::{HuberLossConfig, Reduction};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::Linear;
use burn::optim::momentum::MomentumConfig;
use burn::optim::{GradientsParams, ModuleOptimizer, SgdConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use landing_sim::camera::{Frame, PixelBox};
use landing_sim::rng::{derive_seed, SimRng};
use serde::{Deserialize, Serialize};

use crate::checkpoint::{self, conv, dense, values, Init};
use crate::config::VisionError;
use crate::dataset::Sample;
use crate::detection::{DepthContext, DepthEstimator, Detection};
use crate::plain_forward::{max_pool_2x2, ConvLayer, DenseLayer};
use landing_sim::ConfigError;

const MAGIC: &[u8; 8] = b"LLVDEP01";
const WHAT: &str = "depth";
/// IV-A: the box and a ten-pixel region around it.
pub const ROI_MARGIN_PX: f32 = 10.0;
/// The fixed input side the ROI is resized to.
pub const INPUT_PX: usize = 32;
/// IV-A: ten channels, 5x5 kernels.
pub const CHANNELS: usize = 10;
const KERNEL_PX: usize = 5;
/// Side of the last feature map: a valid 5x5 convolution takes 4 px, a 2x2 pooling
/// halves (rounding down): (32 - 4) / 2 = 14, (14 - 4) / 2 = 5.
const FEATURE_PX: usize = conv_out(conv_out(INPUT_PX) / 2) / 2;

const fn conv_out(side_px: usize) -> usize {
    side_px - KERNEL_PX + 1
}
/// IV-A's optimiser and initialisation.
pub const LEARNING_RATE: f64 = 1e-3;
pub const MOMENTUM: f64 = 0.9;
pub const WEIGHT_STD: f32 = 0.01;
pub const BIAS_INIT: f32 = 0.1;
/// Huber's bound between the quadratic and linear parts, metres (its usual 1).
const HUBER_DELTA_M: f32 = 1.0;
/// The default depth net, trained by the command in docs/results.md.
pub const DEFAULT_CHECKPOINT: &[u8] = include_bytes!("../models/depth.bin");

#[derive(Module, Debug)]
pub struct DepthNet {
    pub c1: Conv2d,
    pub c2: Conv2d,
    pub pool: MaxPool2d,
    pub fc: Linear,
}

impl DepthNet {
    pub fn new(seed: u64, device: &Device) -> Self {
        let mut rng = SimRng::from_seed_and_stream(derive_seed(seed, 0x6465_7074, 0), 0);
        let init = Init::Normal { std: WEIGHT_STD };
        DepthNet {
            c1: conv(&mut rng, [1, CHANNELS], KERNEL_PX, 1, 0, init, BIAS_INIT, device),
            c2: conv(&mut rng, [CHANNELS, CHANNELS], KERNEL_PX, 1, 0, init, BIAS_INIT, device),
            pool: MaxPool2dConfig::new([2, 2]).init(),
            fc: dense(&mut rng, CHANNELS * FEATURE_PX * FEATURE_PX, 1, init, BIAS_INIT, device),
        }
    }

    /// `[batch, 1, 32, 32]` -> `[batch, 1]` metres.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        let x = self.pool.forward(relu(self.c1.forward(x)));
        let x = self.pool.forward(relu(self.c2.forward(x)));
        let [b, c, h, w] = x.dims();
        self.fc.forward(x.reshape([b, c * h * w]))
    }
}

/// The ROI (box plus the margin, within the image) resized bilinearly to 32x32, as
/// `p / 128 - 1`, appended to `out`.
pub fn roi_input(frame: &Frame, b: &PixelBox, out: &mut Vec<f32>) {
    let (w, h) = (frame.width_px as f32, frame.height_px as f32);
    let x0 = (b.x_min_px - ROI_MARGIN_PX).clamp(0.0, w - 1.0);
    let y0 = (b.y_min_px - ROI_MARGIN_PX).clamp(0.0, h - 1.0);
    let x1 = (b.x_max_px + ROI_MARGIN_PX).clamp(x0 + 1.0, w);
    let y1 = (b.y_max_px + ROI_MARGIN_PX).clamp(y0 + 1.0, h);
    let (sx, sy) = ((x1 - x0) / INPUT_PX as f32, (y1 - y0) / INPUT_PX as f32);
    let at = |x: usize, y: usize| frame.pixels[y * frame.width_px as usize + x] as f32;
    for r in 0..INPUT_PX {
        // Sample at the output pixel's centre, in the source's pixel-centre coordinates.
        let v = (y0 + (r as f32 + 0.5) * sy - 0.5).clamp(0.0, h - 1.0);
        let (v0, fv) = (v as usize, v.fract());
        let v1 = (v0 + 1).min(frame.height_px as usize - 1);
        for c in 0..INPUT_PX {
            let u = (x0 + (c as f32 + 0.5) * sx - 0.5).clamp(0.0, w - 1.0);
            let (u0, fu) = (u as usize, u.fract());
            let u1 = (u0 + 1).min(frame.width_px as usize - 1);
            let top = at(u0, v0) * (1.0 - fu) + at(u1, v0) * fu;
            let bottom = at(u0, v1) * (1.0 - fu) + at(u1, v1) * fu;
            out.push((top * (1.0 - fv) + bottom * fv) * (1.0 / 128.0) - 1.0);
        }
    }
}

/// What a checkpoint says of its network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DepthHeader {
    pub format_version: u32,
    pub input_px: usize,
    pub channels: usize,
    pub roi_margin_px: f32,
    pub seed: u64,
    pub steps: usize,
    pub batch: usize,
    pub n_frames: usize,
    pub train_s: f32,
}

/// Offline training settings of [`train`] (the optimiser is IV-A's).
#[derive(Clone, Debug)]
pub struct TrainDepthConfig {
    pub seed: u64,
    pub steps: usize,
    pub batch: usize,
}

impl Default for TrainDepthConfig {
    fn default() -> Self {
        Self { seed: 1, steps: 6000, batch: 16 }
    }
}

fn sgd() -> ModuleOptimizer {
    SgdConfig::new()
        .with_momentum(Some(MomentumConfig { momentum: MOMENTUM, dampening: 0.0, nesterov: false }))
        .init()
}

/// One SGD step on a batch of ROI inputs; the batch's mean Huber loss.
fn sgd_step(
    net: DepthNet,
    optim: &mut ModuleOptimizer,
    x: Vec<f32>,
    heights_m: Vec<f32>,
    device: &Device,
) -> (DepthNet, f32) {
    let n = heights_m.len();
    let input = Tensor::<4>::from_data(TensorData::new(x, [n, 1, INPUT_PX, INPUT_PX]), device);
    let target = Tensor::<2>::from_data(TensorData::new(heights_m, [n, 1]), device);
    let loss = HuberLossConfig::new(HUBER_DELTA_M).init().forward(
        net.forward(input),
        target,
        Reduction::Mean,
    );
    let l = values(loss.clone())[0];
    let grads = GradientsParams::from_grads(loss.backward(), &net);
    (optim.step(LEARNING_RATE, net, grads), l)
}

/// Trains on the frames of `samples` that show the LP, cropped at their true boxes
/// jittered by up to 2 px (a detector's boxes are not exact); the checkpoint's bytes.
/// No frame with the LP, or a zero batch, is an error.
pub fn train(
    samples: &[Sample],
    cfg: &TrainDepthConfig,
    mut log: impl FnMut(usize, f32),
) -> Result<Vec<u8>, VisionError> {
    let start = std::time::Instant::now();
    let device = Device::flex().autodiff();
    let mut net = DepthNet::new(cfg.seed, &device);
    let mut optim = sgd();
    let seen: Vec<&Sample> = samples.iter().filter(|s| s.frame.label.box_px.is_some()).collect();
    if seen.is_empty() || cfg.batch == 0 {
        return Err(
            ConfigError::new("samples", "no frame shows the LP, or the batch is empty").into()
        );
    }
    let mut rng = SimRng::from_seed_and_stream(derive_seed(cfg.seed, 0x6261_7464, 0), 0);
    let mut running = 0.0;
    for step in 0..cfg.steps {
        let mut x = Vec::with_capacity(cfg.batch * INPUT_PX * INPUT_PX);
        let mut y = Vec::with_capacity(cfg.batch);
        for _ in 0..cfg.batch {
            let s = seen[(rng.next_u64() % seen.len() as u64) as usize];
            let mut b = s.frame.label.box_px.expect("filtered on a box");
            let mut j = || rng.uniform(-2.0, 2.0);
            (b.x_min_px, b.y_min_px, b.x_max_px, b.y_max_px) =
                (b.x_min_px + j(), b.y_min_px + j(), b.x_max_px + j(), b.y_max_px + j());
            roi_input(&s.frame, &b, &mut x);
            y.push(s.height_m);
        }
        let (next, l) = sgd_step(net, &mut optim, x, y, &device);
        net = next;
        running = if step == 0 { l } else { 0.99 * running + 0.01 * l };
        if step % 500 == 0 || step + 1 == cfg.steps {
            log(step, running);
        }
    }
    let header = DepthHeader {
        format_version: 1,
        input_px: INPUT_PX,
        channels: CHANNELS,
        roi_margin_px: ROI_MARGIN_PX,
        seed: cfg.seed,
        steps: cfg.steps,
        batch: cfg.batch,
        n_frames: seen.len(),
        train_s: start.elapsed().as_secs_f32(),
    };
    Ok(checkpoint::write(MAGIC, &header, net.valid()))
}

/// When online training stops (IV-A: an error under 0.2 m fifteen times in a row).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnlineStop {
    pub error_m: f32,
    pub streak: u32,
}

/// Online training's state: the optimiser, the last input, the streak so far.
struct Online {
    optim: ModuleOptimizer,
    stop: OnlineStop,
    last: Option<(Vec<f32>, f32)>,
    streak: u32,
}

/// The frozen network's layers as plain loops (`plain_forward`), for inference.
#[derive(Clone, Debug)]
struct PlainNet {
    c1: ConvLayer,
    c2: ConvLayer,
    fc: DenseLayer,
}

impl PlainNet {
    fn new(net: &DepthNet) -> Self {
        Self {
            c1: ConvLayer::from_burn(&net.c1, 0),
            c2: ConvLayer::from_burn(&net.c2, 0),
            fc: DenseLayer::from_burn(&net.fc),
        }
    }
    fn forward(&self, x: &[f32], a: &mut Vec<f32>, b: &mut Vec<f32>) -> f32 {
        let (h, w) = self.c1.forward(x, INPUT_PX, INPUT_PX, true, a);
        let (h, w) = max_pool_2x2(a, CHANNELS, h, w, b);
        let (h, w) = self.c2.forward(b, h, w, true, a);
        max_pool_2x2(a, CHANNELS, h, w, b);
        self.fc.forward(b, a);
        a[0]
    }
}

/// The depth estimator at inference, and while it learns online.
pub struct DepthCnn {
    net: DepthNet,
    device: Device,
    online: Option<Online>,
    /// Set once the net is frozen: inference runs in plain loops.
    plain: Option<PlainNet>,
    /// Online updates made (kept after freezing).
    online_steps: usize,
    input: Vec<f32>,
    scratch: [Vec<f32>; 2],
}

impl std::fmt::Debug for DepthCnn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DepthCnn").field("learning", &self.online.is_some()).finish()
    }
}

impl DepthCnn {
    /// IV-A's initialisation, learning online until `stop` holds.
    pub fn online(seed: u64, stop: OnlineStop) -> Self {
        let device = Device::flex().autodiff();
        Self {
            net: DepthNet::new(seed, &device),
            device,
            online: Some(Online { optim: sgd(), stop, last: None, streak: 0 }),
            online_steps: 0,
            plain: None,
            input: Vec::new(),
            scratch: [Vec::new(), Vec::new()],
        }
    }

    /// An untrained, frozen net (for tests).
    pub fn untrained(seed: u64) -> Self {
        let device = Device::flex();
        Self::frozen(DepthNet::new(seed, &device), device)
    }

    /// A frozen net from a checkpoint written by [`train`]; a foreign, damaged or
    /// mismatched one is a [`VisionError::Checkpoint`] saying what does not fit.
    pub fn from_checkpoint(bytes: &[u8]) -> Result<Self, VisionError> {
        let (h, burnpack) = checkpoint::read::<DepthHeader>(WHAT, MAGIC, bytes)?;
        if h.format_version != 1 {
            return Err(VisionError::checkpoint(
                WHAT,
                format!("format_version {} is not supported", h.format_version),
            ));
        }
        if (h.input_px, h.channels) != (INPUT_PX, CHANNELS) || h.roi_margin_px != ROI_MARGIN_PX {
            return Err(VisionError::checkpoint(
                WHAT,
                format!(
                    "input_px {} / channels {} / roi_margin_px {} differ from this build's {INPUT_PX} / {CHANNELS} / {ROI_MARGIN_PX}",
                    h.input_px, h.channels, h.roi_margin_px
                ),
            ));
        }
        let device = Device::flex();
        let net = checkpoint::load_into(WHAT, DepthNet::new(0, &device), burnpack)?;
        Ok(Self::frozen(net, device))
    }

    pub fn default_model() -> Result<Self, VisionError> {
        Self::from_checkpoint(DEFAULT_CHECKPOINT)
    }

    fn frozen(net: DepthNet, device: Device) -> Self {
        Self {
            plain: Some(PlainNet::new(&net)),
            net,
            device,
            online: None,
            online_steps: 0,
            input: Vec::new(),
            scratch: [Vec::new(), Vec::new()],
        }
    }

    /// The height for a box computed by burn (the reference of the plain loops).
    pub fn estimate_box_burn_m(&mut self, frame: &Frame, b: &PixelBox) -> f32 {
        self.input.clear();
        roi_input(frame, b, &mut self.input);
        let x = Tensor::<4>::from_data(
            TensorData::new(self.input.clone(), [1, 1, INPUT_PX, INPUT_PX]),
            &self.device,
        );
        values(self.net.forward(x))[0]
    }

    /// The net as a checkpoint (as [`train`] writes it), e.g. after online training.
    pub fn to_checkpoint(&self, seed: u64, steps: usize, n_frames: usize, train_s: f32) -> Vec<u8> {
        let header = DepthHeader {
            format_version: 1,
            input_px: INPUT_PX,
            channels: CHANNELS,
            roi_margin_px: ROI_MARGIN_PX,
            seed,
            steps,
            batch: 1,
            n_frames,
            train_s,
        };
        checkpoint::write(MAGIC, &header, self.net.clone().valid())
    }

    /// Still learning online.
    pub fn is_learning(&self) -> bool {
        self.online.is_some()
    }
    /// Online updates made so far.
    pub fn online_steps(&self) -> usize {
        self.online_steps
    }

    /// The height for a box in a frame.
    pub fn estimate_box_m(&mut self, frame: &Frame, b: &PixelBox) -> f32 {
        self.input.clear();
        roi_input(frame, b, &mut self.input);
        if let Some(p) = &self.plain {
            let [a, s] = &mut self.scratch;
            return p.forward(&self.input, a, s);
        }
        let x = Tensor::<4>::from_data(
            TensorData::new(self.input.clone(), [1, 1, INPUT_PX, INPUT_PX]),
            &self.device,
        );
        let h = values(self.net.forward(x))[0];
        if let Some(o) = &mut self.online {
            o.last = Some((self.input.clone(), h));
        }
        h
    }
}

impl DepthEstimator for DepthCnn {
    fn estimate_m(&mut self, frame: &Frame, d: &Detection, _ctx: &DepthContext<'_>) -> f32 {
        self.estimate_box_m(frame, &d.box_px)
    }

    /// One SGD step on the last estimate's input against the true height, unless the
    /// last `streak` errors were all under the bound: then the net freezes.
    fn learn(&mut self, true_height_m: f32) {
        let Some(o) = &mut self.online else { return };
        let Some((x, estimate_m)) = o.last.take() else { return };
        if (estimate_m - true_height_m).abs() < o.stop.error_m {
            o.streak += 1;
        } else {
            o.streak = 0;
        }
        if o.streak >= o.stop.streak {
            self.online = None;
            let net = std::mem::replace(&mut self.net, DepthNet::new(0, &Device::flex()));
            self.net = net.valid();
            self.device = Device::flex();
            self.plain = Some(PlainNet::new(&self.net));
            return;
        }
        self.online_steps += 1;
        let net = std::mem::replace(&mut self.net, DepthNet::new(0, &self.device));
        let (net, _) = sgd_step(net, &mut o.optim, x, vec![true_height_m], &self.device);
        self.net = net;
    }

    fn name(&self) -> &'static str {
        "cnn"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{generate, DatasetConfig};
    use landing_sim::SimConfig;

    fn frames(seed: u64, n: usize) -> Vec<Sample> {
        let cfg = DatasetConfig { n_frames: n, no_lp_fraction: 0.0, ..Default::default() };
        generate(&SimConfig::default(), &cfg, seed).unwrap()
    }

    fn mean_abs_err_m(net: &mut DepthCnn, test: &[Sample]) -> f32 {
        let errs: Vec<f32> = test
            .iter()
            .filter_map(|s| {
                Some((net.estimate_box_m(&s.frame, &s.frame.label.box_px?) - s.height_m).abs())
            })
            .collect();
        errs.iter().sum::<f32>() / errs.len() as f32
    }

    #[test]
    fn a_briefly_trained_depth_net_beats_a_constant_and_an_untrained_one_does_not() {
        let train_set = frames(21, 96);
        let test = frames(22, 60);
        let bytes =
            train(&train_set, &TrainDepthConfig { seed: 4, steps: 3000, batch: 8 }, |_, _| {})
                .unwrap();
        let mut trained = DepthCnn::from_checkpoint(&bytes).unwrap();
        let mean_m = train_set.iter().map(|s| s.height_m).sum::<f32>() / train_set.len() as f32;
        let constant_err_m =
            test.iter().map(|s| (s.height_m - mean_m).abs()).sum::<f32>() / test.len() as f32;
        let err_m = mean_abs_err_m(&mut trained, &test);
        let err0_m = mean_abs_err_m(&mut DepthCnn::untrained(4), &test);
        assert!(err_m < 0.85 * constant_err_m, "trained {err_m} m vs constant {constant_err_m} m");
        assert!(err0_m >= constant_err_m, "untrained {err0_m} m vs constant {constant_err_m} m");
    }

    #[test]
    fn the_plain_forward_pass_equals_burns() {
        // Weights larger than IV-A's start, so that every layer matters.
        let device = Device::flex();
        let mut rng = SimRng::from_seed_and_stream(5, 0);
        let mut net = DepthNet::new(6, &device);
        net.c1 = conv(&mut rng, [1, CHANNELS], KERNEL_PX, 1, 0, Init::He, 0.1, &device);
        net.c2 = conv(&mut rng, [CHANNELS, CHANNELS], KERNEL_PX, 1, 0, Init::He, 0.1, &device);
        net.fc = dense(&mut rng, CHANNELS * FEATURE_PX * FEATURE_PX, 1, Init::He, 0.1, &device);
        let mut d = DepthCnn::frozen(net, device);
        for s in frames(25, 4) {
            let b = s.frame.label.box_px.unwrap();
            let (plain, reference) =
                (d.estimate_box_m(&s.frame, &b), d.estimate_box_burn_m(&s.frame, &b));
            assert!(
                (plain - reference).abs() < 1e-4 * reference.abs().max(1.0),
                "{plain} vs {reference}"
            );
        }
    }

    #[test]
    fn online_training_learns_until_the_error_stays_small_then_freezes() {
        let s = &frames(23, 3)[0];
        let b = s.frame.label.box_px.unwrap();
        // Never small enough: it keeps learning and its estimate moves to the truth.
        let mut net = DepthCnn::online(5, OnlineStop { error_m: 1e-6, streak: 15 });
        let first_m = net.estimate_box_m(&s.frame, &b);
        for _ in 0..200 {
            net.estimate_box_m(&s.frame, &b);
            net.learn(s.height_m);
        }
        let last_m = net.estimate_box_m(&s.frame, &b);
        assert!(net.is_learning() && net.online_steps() == 200);
        assert!(
            (last_m - s.height_m).abs() < 0.5 * (first_m - s.height_m).abs(),
            "{first_m} -> {last_m}"
        );
        // A loose bound: three estimates inside it in a row, and it stops.
        let mut net = DepthCnn::online(5, OnlineStop { error_m: 100.0, streak: 3 });
        for _ in 0..3 {
            assert!(net.is_learning());
            net.estimate_box_m(&s.frame, &b);
            net.learn(s.height_m);
        }
        assert!(!net.is_learning());
        assert_eq!(net.estimate_box_m(&s.frame, &b), net.estimate_box_m(&s.frame, &b));
    }

    #[test]
    fn the_config_names_the_cnns_and_builds_them() {
        use crate::config::{DepthKind, DetectorKind, VisionConfig};
        let cfg: VisionConfig =
            serde_json::from_str(r#"{"detector": "cnn", "depth": "cnn", "depth_online": true}"#)
                .unwrap();
        assert_eq!((cfg.detector, cfg.depth), (DetectorKind::Cnn, DepthKind::Cnn));
        assert_eq!((cfg.depth_stop_error_m, cfg.depth_stop_streak), (0.2, 15));
        assert_eq!(crate::pipeline::build_detector(&cfg).unwrap().name(), "cnn");
        assert_eq!(crate::pipeline::build_depth(&cfg).unwrap().name(), "cnn");
        let frozen = VisionConfig { depth_online: false, ..cfg.clone() };
        assert_eq!(crate::pipeline::build_depth(&frozen).unwrap().name(), "cnn");
        for (bad, field) in [
            (VisionConfig { depth_stop_error_m: 0.0, ..cfg.clone() }, "depth_stop_error_m"),
            (VisionConfig { depth_stop_streak: 0, ..cfg.clone() }, "depth_stop_streak"),
        ] {
            assert_eq!(bad.validate().unwrap_err().field, field);
        }
    }

    #[test]
    fn damaged_or_mismatched_checkpoints_are_errors_and_the_shipped_one_loads() {
        let device = Device::flex();
        let header = DepthHeader {
            format_version: 1,
            input_px: 16,
            channels: CHANNELS,
            roi_margin_px: ROI_MARGIN_PX,
            seed: 0,
            steps: 0,
            batch: 1,
            n_frames: 0,
            train_s: 0.0,
        };
        let message = |bytes: &[u8]| match DepthCnn::from_checkpoint(bytes) {
            Err(VisionError::Checkpoint { what, message }) => format!("{what}: {message}"),
            other => panic!("expected a checkpoint error, got {other:?}"),
        };
        let small = checkpoint::write(MAGIC, &header, DepthNet::new(0, &device));
        assert!(message(&small).contains("input_px"));
        let mut bad = checkpoint::write(
            MAGIC,
            &DepthHeader { input_px: INPUT_PX, ..header },
            DepthNet::new(0, &device),
        );
        assert!(DepthCnn::from_checkpoint(&bad).is_ok());
        let n = bad.len();
        bad[n - 20] ^= 1;
        assert!(message(&bad).contains("checksum"));
        assert!(message(crate::cnn_detector::DEFAULT_CHECKPOINT).contains("magic"));
        let mut shipped = DepthCnn::default_model().unwrap();
        let test = frames(24, 30);
        assert!(mean_abs_err_m(&mut shipped, &test) < 0.5);
    }
}
