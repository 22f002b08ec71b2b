//! Leaky ReLU as one differentiable operation.
//!
//! burn 0.22's autodiff backend has no Leaky ReLU of its own: the backend trait's
//! default lowers it to a comparison, a multiplication and a `mask_where`, and its
//! backward pass to two more masked ops and a sum. With Table I's small layers the
//! networks spend a fifth of a TD3 update there (`perf`, session 2). This backend
//! extension keeps flex's single-pass forward kernel and adds a single-pass backward:
//! d out / d x = 1 where the output is >= 0, `slope` elsewhere. The values are the
//! ones of the default lowering, bit for bit (forward: `x >= 0 ? x : slope x`;
//! backward: the gradient, or `slope` times it, plus an exact zero).
//!
//! Only flex is a target (natively and in wasm); on it, inference calls flex's own
//! kernel, training goes through the `Autodiff<Flex>` implementation below.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::Autodiff;
use burn::backend::ops::ActivationOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Dispatch, Flex};
use burn::tensor::Tensor;

/// Leaky ReLU with its own backward pass.
#[backend_extension(Flex, Autodiff)]
pub trait FusedLeakyRelu: burn::backend::Backend {
    fn fused_leaky_relu(x: FloatTensor<Self>, slope: f32) -> FloatTensor<Self>;
}

/// The backward kernel: `grad` where `output >= 0`, `slope * grad` elsewhere.
fn leaky_relu_grad(output: FloatTensor<Flex>, grad: FloatTensor<Flex>, slope: f32) -> FloatTensor<Flex> {
    let slope64 = slope as f64;
    burn_flex::ops::binary::binary_op(
        output,
        grad,
        move |o: f32, g: f32| if o >= 0.0 { g } else { slope * g },
        move |o: f64, g: f64| if o >= 0.0 { g } else { slope64 * g },
        None,
    )
}

impl FusedLeakyRelu for Flex {
    fn fused_leaky_relu(x: FloatTensor<Self>, slope: f32) -> FloatTensor<Self> {
        Flex::leaky_relu(x, slope.into())
    }
}

#[derive(Debug)]
struct LeakyReluBackward {
    slope: f32,
}

impl Backward<Flex, 1> for LeakyReluBackward {
    /// The forward output: its sign is the input's (slope > 0).
    type State = FloatTensor<Flex>;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let grad = grads.consume::<Flex>(&ops.node);
        if let [Some(parent)] = ops.parents {
            grads.register::<Flex>(parent.id, leaky_relu_grad(ops.state, grad, self.slope));
        }
    }
}

impl<C: CheckpointStrategy> FusedLeakyRelu for Autodiff<Flex, C> {
    fn fused_leaky_relu(x: FloatTensor<Self>, slope: f32) -> FloatTensor<Self> {
        let op = LeakyReluBackward { slope };
        match op.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let out = Flex::fused_leaky_relu(x.primitive().clone(), slope);
                prep.finish(out.clone(), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(Flex::fused_leaky_relu(x.into_primitive(), slope)),
        }
    }
}

/// Leaky ReLU of a tensor on any of our devices (flex, with or without autodiff).
pub fn leaky_relu<const D: usize>(x: Tensor<D>, slope: f64) -> Tensor<D> {
    Tensor::from_dispatch(<Dispatch as FusedLeakyRelu>::fused_leaky_relu(x.into_dispatch(), slope as f32))
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Tensor, TensorData};

    /// Values and gradients equal burn's default lowering bit for bit, on both devices.
    #[test]
    fn matches_burns_leaky_relu_values_and_gradients() {
        let xs = [-2.5f32, -1e-3, -0.0, 0.0, 1e-3, 0.7, 3.0, -40.0];
        let w = [0.3f32, -1.2, 2.0, 0.5, -0.7, 1.1, 0.9, -3.0];
        let plain = Device::flex();
        let a = Tensor::<1>::from_data(TensorData::new(xs.to_vec(), [8]), &plain);
        assert_eq!(
            super::leaky_relu(a.clone(), 0.01).into_data().try_to_vec::<f32>().unwrap(),
            burn::tensor::activation::leaky_relu(a, 0.01).into_data().try_to_vec::<f32>().unwrap()
        );
        let dev = Device::flex().autodiff();
        let grad_of = |fused: bool| {
            let x = Tensor::<1>::from_data(TensorData::new(xs.to_vec(), [8]), &dev).require_grad();
            let y = if fused { super::leaky_relu(x.clone(), 0.01) } else { burn::tensor::activation::leaky_relu(x.clone(), 0.01) };
            let loss = (y.clone() * Tensor::<1>::from_data(TensorData::new(w.to_vec(), [8]), &dev)).sum();
            let grads = loss.backward();
            let g = x.grad(&grads).expect("x requires grad").into_data().try_to_vec::<f32>().unwrap();
            (y.inner().into_data().try_to_vec::<f32>().unwrap(), g)
        };
        let (fused, default) = (grad_of(true), grad_of(false));
        assert_eq!(fused, default);
        assert_eq!(fused.1[0], 0.01 * 0.3);
        assert_eq!(fused.1[6], 0.9);
    }
}
