//! Adam and the soft target update (eq. 6), one pass over each parameter.
//!
//! burn's `Adam` composes its step from 13 element-wise tensor ops per parameter
//! (moments, bias correction, square root, division, update), each a separate pass
//! with its own allocation; with Table I's networks that is most of a TD3 update's
//! memory traffic at small batches. [`FusedAdam`] computes the same step in one loop
//! per parameter (in place where the buffers are not shared), with the same f32
//! operations in the same order, so its results equal burn's bit for bit (tested
//! below). Its state is burn's [`AdamState`], so optimizer records written by either
//! load in the other. [`lerp`] is eq. 6's `tau online + (1 - tau) target` as one pass.

use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Dispatch, ExtensionType, Flex};
use burn::optim::{AdamState, AdaptiveMomentumState, LearningRate, ModuleOptimizer, Optimizer};
use burn::tensor::{DType, Device, Tensor};

/// burn's `AdamConfig` defaults (beta_1, beta_2, epsilon), which Table II does not change.
pub const BETA_1: f32 = 0.9;
pub const BETA_2: f32 = 0.999;
pub const EPSILON: f32 = 1e-5;

/// A parameter with its gradient and Adam moments.
#[derive(ExtensionType)]
pub struct AdamTensors<B: burn::backend::Backend> {
    pub param: FloatTensor<B>,
    pub grad: FloatTensor<B>,
    pub moment_1: FloatTensor<B>,
    pub moment_2: FloatTensor<B>,
}

/// The updated parameter and moments.
#[derive(ExtensionType)]
pub struct AdamUpdated<B: burn::backend::Backend> {
    pub param: FloatTensor<B>,
    pub moment_1: FloatTensor<B>,
    pub moment_2: FloatTensor<B>,
}

/// The scalars of one step (bias corrections precomputed, as burn does).
#[derive(Clone, Copy, Debug)]
pub struct AdamScalars {
    pub lr: f32,
    pub beta_1: f32,
    pub beta_2: f32,
    /// sqrt(1 - beta_2^t) / (1 - beta_1^t)
    pub combined_factor: f32,
    /// epsilon * sqrt(1 - beta_2^t)
    pub epsilon_corrected: f32,
}

#[backend_extension(Flex)]
pub trait FusedAdamOps: burn::backend::Backend {
    fn adam_step(#[extension_type] t: AdamTensors<Self>, k: AdamScalars) -> AdamUpdated<Self>;
    /// `target (1 - tau) + online tau`, element-wise.
    fn lerp(target: FloatTensor<Self>, online: FloatTensor<Self>, tau: f64) -> FloatTensor<Self>;
}

/// `t` itself if its buffer holds exactly its elements in order, else a contiguous copy.
fn owned_contiguous(t: FloatTensor<Flex>) -> FloatTensor<Flex> {
    let whole = t.is_contiguous()
        && t.layout().start_offset() == 0
        && t.bytes().len() == t.layout().num_elements() * t.dtype().size();
    if whole {
        t
    } else {
        t.to_contiguous()
    }
}

impl FusedAdamOps for Flex {
    fn adam_step(t: AdamTensors<Self>, k: AdamScalars) -> AdamUpdated<Self> {
        assert_eq!(t.param.dtype(), DType::F32, "FusedAdam handles f32 parameters");
        let grad = t.grad.to_contiguous();
        let g = grad.as_slice::<f32>().expect("contiguous f32 gradient");
        // Each tensor moves in as it is when its buffer is exactly its elements (else a
        // contiguous copy); `storage_mut` then writes in place, copying first only if the
        // buffer is shared. (flex's `to_contiguous` takes `&self` and hands back a second
        // handle to the same buffer, which made every step copy every parameter.)
        let (mut p, mut m, mut v) =
            (owned_contiguous(t.param), owned_contiguous(t.moment_1), owned_contiguous(t.moment_2));
        let (ps, ms, vs) = (p.storage_mut::<f32>(), m.storage_mut::<f32>(), v.storage_mut::<f32>());
        assert!(
            ps.len() == g.len() && ms.len() == g.len() && vs.len() == g.len(),
            "Adam tensors of one shape"
        );
        let (f1, f2) = (1.0 - k.beta_1, 1.0 - k.beta_2);
        for i in 0..g.len() {
            let gi = g[i];
            // burn: m = m * b1 + g * (1 - b1); v = v * b2 + g^2 * (1 - b2)
            let mi = ms[i] * k.beta_1 + gi * f1;
            let vi = vs[i] * k.beta_2 + (gi * gi) * f2;
            // burn: (m * c) / (sqrt(v) + eps'), times lr, subtracted
            let step = (mi * k.combined_factor) / (vi.sqrt() + k.epsilon_corrected);
            ps[i] -= step * k.lr;
            ms[i] = mi;
            vs[i] = vi;
        }
        AdamUpdated { param: p, moment_1: m, moment_2: v }
    }

    fn lerp(target: FloatTensor<Self>, online: FloatTensor<Self>, tau: f64) -> FloatTensor<Self> {
        // burn's mul_scalar casts the f64 scalar to the element type first.
        let (keep, take) = ((1.0 - tau) as f32, tau as f32);
        burn_flex::ops::binary::binary_op(
            target,
            online,
            move |t: f32, o: f32| t * keep + o * take,
            move |t: f64, o: f64| t * (1.0 - tau) + o * tau,
            None,
        )
    }
}

/// `target (1 - tau) + online tau` (eq. 6) in one pass; both on the plain flex device.
pub fn lerp<const D: usize>(target: Tensor<D>, online: Tensor<D>, tau: f64) -> Tensor<D> {
    Tensor::from_dispatch(<Dispatch as FusedAdamOps>::lerp(
        target.into_dispatch(),
        online.into_dispatch(),
        tau,
    ))
}

/// Adam (Kingma & Ba) with burn's defaults and burn's arithmetic, one pass per parameter.
#[derive(Clone, Copy, Debug)]
pub struct FusedAdam {
    pub beta_1: f32,
    pub beta_2: f32,
    pub epsilon: f32,
}

impl Default for FusedAdam {
    fn default() -> Self {
        Self { beta_1: BETA_1, beta_2: BETA_2, epsilon: EPSILON }
    }
}

impl FusedAdam {
    pub fn init(self) -> ModuleOptimizer {
        ModuleOptimizer::from(self)
    }
}

impl Optimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        // No state yet: zero moments give burn's first step exactly (0 * b + x = x).
        let (time, m, v) = match state {
            Some(s) => (s.momentum.time + 1, s.momentum.moment_1, s.momentum.moment_2),
            None => (1, grad.zeros_like(), grad.zeros_like()),
        };
        let bias_correction2_sqrt = (1.0 - self.beta_2.powi(time as i32)).sqrt();
        let k = AdamScalars {
            lr: lr as f32,
            beta_1: self.beta_1,
            beta_2: self.beta_2,
            combined_factor: bias_correction2_sqrt / (1.0 - self.beta_1.powi(time as i32)),
            epsilon_corrected: self.epsilon * bias_correction2_sqrt,
        };
        let out = <Dispatch as FusedAdamOps>::adam_step(
            AdamTensors {
                param: tensor.into_dispatch(),
                grad: grad.into_dispatch(),
                moment_1: m.into_dispatch(),
                moment_2: v.into_dispatch(),
            },
            k,
        );
        let state = AdamState::new(AdaptiveMomentumState::new(
            time,
            Tensor::from_dispatch(out.moment_1),
            Tensor::from_dispatch(out.moment_2),
        ));
        (Tensor::from_dispatch(out.param), Some(state))
    }

    fn to_device<const D: usize>(mut state: Self::State<D>, device: &Device) -> Self::State<D> {
        state.momentum = state.momentum.to_device(device);
        state
    }
}

#[cfg(test)]
mod tests {
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::tensor::{Device, Tensor, TensorData};

    fn values(l: &Linear) -> Vec<f32> {
        let mut v = l.weight.val().inner().into_data().try_to_vec::<f32>().unwrap();
        v.extend(l.bias.as_ref().unwrap().val().inner().into_data().try_to_vec::<f32>().unwrap());
        v
    }

    /// Five steps of FusedAdam and of burn's Adam from the same start: equal bit for
    /// bit, and the state of one loads into the other.
    #[test]
    fn equals_burns_adam_and_shares_its_records() {
        let dev = Device::flex().autodiff();
        let start = LinearConfig::new(4, 3).init(&dev);
        let x = Tensor::<2>::from_data(
            TensorData::new((0..8).map(|i| i as f32 * 0.37 - 1.1).collect::<Vec<_>>(), [2, 4]),
            &dev,
        );
        let run = |mut optim: burn::optim::ModuleOptimizer, steps: usize| {
            let mut m = start.clone();
            for i in 0..steps {
                let y = m.forward(x.clone());
                let loss = (y.clone() * y).sum().mul_scalar(1.0 + i as f64);
                let g = GradientsParams::from_grads(loss.backward(), &m);
                m = optim.step(1e-2, m, g);
            }
            (m, optim)
        };
        let (fused, fused_optim) = run(super::FusedAdam::default().init(), 5);
        let (burn, _) = run(AdamConfig::new().init(), 5);
        assert_eq!(values(&fused), values(&burn));
        assert_ne!(values(&fused), values(&start));
        // a record written by FusedAdam resumes in burn's Adam, with the same result
        let bytes = fused_optim.into_bytes().unwrap();
        let mut resumed = AdamConfig::new().init().from_bytes(bytes).unwrap();
        let mut continued = fused_optim.clone();
        let y = fused.forward(x.clone());
        let g = GradientsParams::from_grads((y.clone() * y).sum().backward(), &fused);
        let y2 = fused.forward(x.clone());
        let g2 = GradientsParams::from_grads((y2.clone() * y2).sum().backward(), &fused);
        assert_eq!(
            values(&continued.step(1e-2, fused.clone(), g)),
            values(&resumed.step(1e-2, fused.clone(), g2))
        );
    }

    #[test]
    fn lerp_is_eq6() {
        let dev = Device::flex();
        let t = Tensor::<1>::from_data(TensorData::new(vec![1.0f32, -2.0, 4.0], [3]), &dev);
        let o = Tensor::<1>::from_data(TensorData::new(vec![3.0f32, 0.0, 4.0], [3]), &dev);
        let expected = t.clone().mul_scalar(1.0 - 0.25) + o.clone().mul_scalar(0.25);
        assert_eq!(
            super::lerp(t, o, 0.25).into_data().try_to_vec::<f32>().unwrap(),
            expected.into_data().try_to_vec::<f32>().unwrap()
        );
    }
}
