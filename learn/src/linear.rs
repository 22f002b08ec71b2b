//! A dense layer, x W + b, optionally followed by a Leaky ReLU, as one differentiable
//! operation whose matrix products write straight into their output.
//!
//! burn-flex's matmul allocates every output zeroed, as a byte vector that its buffer type
//! then copies once more to reach its 64-byte alignment; with Table I's layers at batch 256
//! that zeroing and copying cost about as much as a sixth of a TD3 update (`perf`).
//! This backend extension computes the same products with the same `gemm` call flex makes
//! (same shapes, strides and parameters, one thread), into an `f32` vector that `gemm`
//! fills without reading it, and adds the bias in the same pass order as flex's broadcast
//! add. Its backward pass is burn-autodiff's own linear backward: dx = g W^T and
//! dW = x^T g with the same transposed views, db = flex's `sum_dim` over the rows. Values
//! and gradients equal burn's `Linear` bit for bit (tested below).
//!
//! The Leaky ReLU of Table I's hidden layers rides along. burn 0.22's autodiff backend has
//! none of its own: the backend trait's default lowers it to a comparison, a
//! multiplication and a `mask_where`, and its backward pass to two more masked ops and a
//! sum, a fifth of a TD3 update with these small layers (`perf`). Here the
//! forward applies flex's Leaky ReLU formula (`v >= 0 ? v : slope v`) in the bias pass,
//! and the backward scales the incoming gradient where the output is negative (`slope g`,
//! else `g`) before the products, summing the bias gradient in the same pass: the values of
//! burn's `Linear` followed by its `leaky_relu`, bit for bit (tested below), with one pass
//! over the output forward, one backward, and one graph node fewer. The passes are compiled
//! for AVX-512 too and chosen at run time (the build targets baseline x86-64). Figures:
//! docs/decisions/0026-fused-linear-layer.md.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::Autodiff;
use burn::backend::ops::FloatTensorOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Dispatch, Flex};
use burn::nn::Linear;
use burn::tensor::{Bytes, DType, Shape, Tensor};
use burn_flex::{FlexTensor, Layout};

/// x W + b for a 2-D x, followed by a Leaky ReLU of negative slope `slope` when given.
#[backend_extension(Flex, Autodiff)]
pub trait FusedLinear: burn::backend::Backend {
    fn fused_linear(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        slope: Option<f32>,
    ) -> FloatTensor<Self>;
}

fn dims2(t: &FlexTensor) -> [usize; 2] {
    let s = t.layout().shape();
    assert_eq!(s.num_dims(), 2, "a dense layer takes 2-D tensors");
    [s[0], s[1]]
}

/// `lhs [m, k] x rhs [k, n]`, both f32, any strides: flex's `matmul_2d_strided` without
/// its zeroed, re-aligned output buffer.
fn matmul(lhs: &FlexTensor, rhs: &FlexTensor) -> FlexTensor {
    assert!(lhs.dtype() == DType::F32 && rhs.dtype() == DType::F32, "f32 dense layers");
    let ([m, k], [k_rhs, n]) = (dims2(lhs), dims2(rhs));
    assert_eq!(k, k_rhs, "matmul: inner dimensions must match");
    let (ls, rs) = (lhs.layout().strides(), rhs.layout().strides());
    let (lo, ro) = (lhs.layout().start_offset(), rhs.layout().start_offset());
    let mut out = Vec::new();
    product_into(
        &mut out,
        [m, n, k],
        &lhs.storage::<f32>()[lo..],
        [ls[0], ls[1]],
        &rhs.storage::<f32>()[ro..],
        [rs[0], rs[1]],
    );
    FlexTensor::new(Bytes::from_elems(out), Layout::contiguous(Shape::new([m, n])), DType::F32)
}

/// `lhs [m, k] x rhs [k, n]` into `out` (cleared, then m x n, row-major): the dense layer's
/// one `gemm` call (the parameters flex passes, one thread), also what `bench learn` times.
/// Each operand is given as a slice and the (row, column) strides of its view from the
/// slice's start; panics if a view does not fit in its slice.
pub fn product_into(
    out: &mut Vec<f32>,
    [m, n, k]: [usize; 3],
    lhs: &[f32],
    lhs_strides: [isize; 2],
    rhs: &[f32],
    rhs_strides: [isize; 2],
) {
    let fits = |s: &[f32], [rows, cols]: [usize; 2], [rs, cs]: [isize; 2]| {
        rows == 0
            || cols == 0
            || (rs >= 0
                && cs >= 0
                && (rows - 1) * (rs as usize) + (cols - 1) * (cs as usize) < s.len())
    };
    assert!(
        fits(lhs, [m, k], lhs_strides) && fits(rhs, [k, n], rhs_strides),
        "product_into: an operand's view does not fit its slice"
    );
    out.clear();
    out.reserve(m * n);
    // SAFETY: the views fit their slices (checked above); `dst` is an m x n row-major block
    // of `out`'s capacity. With `read_dst` false, gemm writes every element of `dst` before
    // it reads any (it zeroes `dst` itself when k = 0), so the vector is fully initialised
    // when its length is set.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr(),
            1,
            n as isize,
            false,
            lhs.as_ptr(),
            lhs_strides[1],
            lhs_strides[0],
            rhs.as_ptr(),
            rhs_strides[1],
            rhs_strides[0],
            0.0f32,
            1.0f32,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
        out.set_len(m * n);
    }
}

/// `out += bias` row by row, then `v >= 0 ? v : slope v` when a slope is given: flex's
/// broadcast add and its Leaky ReLU kernel, element by element, in one pass.
#[inline(always)]
fn add_bias_activate_portable(out: &mut [f32], bias: &[f32], slope: Option<f32>) {
    let n = bias.len();
    for row in out.chunks_exact_mut(n) {
        match slope {
            None => {
                for (o, b) in row.iter_mut().zip(bias) {
                    *o += *b;
                }
            }
            Some(s) => {
                for (o, b) in row.iter_mut().zip(bias) {
                    let v = *o + *b;
                    *o = if v >= 0.0 { v } else { s * v };
                }
            }
        }
    }
}

/// The same loop compiled for AVX-512 (the build targets baseline x86-64).
///
/// # Safety
/// The CPU has AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn add_bias_activate_avx512(out: &mut [f32], bias: &[f32], slope: Option<f32>) {
    add_bias_activate_portable(out, bias, slope)
}

fn add_bias_activate(out: &mut [f32], bias: &[f32], slope: Option<f32>) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F.
        return unsafe { add_bias_activate_avx512(out, bias, slope) };
    }
    add_bias_activate_portable(out, bias, slope)
}

/// The Leaky ReLU's backward kernel: `grad` where `output >= 0`, `slope * grad`
/// elsewhere (the output's sign is the input's, slope > 0).
fn leaky_relu_grad(
    output: FloatTensor<Flex>,
    grad: FloatTensor<Flex>,
    slope: f32,
) -> FloatTensor<Flex> {
    let slope64 = slope as f64;
    burn_flex::ops::binary::binary_op(
        output,
        grad,
        move |o: f32, g: f32| if o >= 0.0 { g } else { slope * g },
        move |o: f64, g: f64| if o >= 0.0 { g } else { slope64 * g },
        None,
    )
}

/// [`leaky_relu_grad`] in place on `grad` and, when `sums` is given, the bias gradient in
/// the same pass: `sums[c]` adds the new gradient's column c row after row from zero, as
/// flex's `sum_dim(0)` does. `grad` and `output` are row-major blocks of `sums.len()` (or
/// any) columns.
#[inline(always)]
fn leaky_grad_rows_portable(
    grad: &mut [f32],
    output: &[f32],
    slope: f32,
    sums: Option<&mut [f32]>,
) {
    // flex's kernel, in place.
    let scale = |g: &mut f32, o: f32| *g = if o >= 0.0 { *g } else { slope * *g };
    match sums {
        Some(sums) => {
            let n = sums.len();
            for (grad, output) in grad.chunks_exact_mut(n).zip(output.chunks_exact(n)) {
                for ((g, o), s) in grad.iter_mut().zip(output).zip(sums.iter_mut()) {
                    scale(g, *o);
                    *s += *g;
                }
            }
        }
        None => {
            for (g, o) in grad.iter_mut().zip(output) {
                scale(g, *o);
            }
        }
    }
}

/// The same loop compiled for AVX-512.
///
/// # Safety
/// The CPU has AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn leaky_grad_rows_avx512(
    grad: &mut [f32],
    output: &[f32],
    slope: f32,
    sums: Option<&mut [f32]>,
) {
    leaky_grad_rows_portable(grad, output, slope, sums)
}

fn leaky_grad_rows(grad: &mut [f32], output: &[f32], slope: f32, sums: Option<&mut [f32]>) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F.
        return unsafe { leaky_grad_rows_avx512(grad, output, slope, sums) };
    }
    leaky_grad_rows_portable(grad, output, slope, sums)
}

/// The backward pass through the activation, written over `grad` (its buffer is the
/// consumed gradient's own unless shared), and the bias gradient (when `with_sums`) in one
/// pass, for contiguous f32 blocks of the same shape; otherwise flex's two kernels.
fn leaky_grad_and_bias_grad(
    output: FlexTensor,
    mut grad: FlexTensor,
    slope: f32,
    with_sums: bool,
) -> (FlexTensor, Option<FlexTensor>) {
    let plain = |t: &FlexTensor| t.dtype() == DType::F32 && t.is_contiguous();
    let [m, n] = dims2(&grad);
    if !plain(&output) || !plain(&grad) || dims2(&output) != [m, n] {
        return (leaky_relu_grad(output, grad, slope), None);
    }
    let o = &output.storage::<f32>()[output.layout().start_offset()..][..m * n];
    let start = grad.layout().start_offset();
    let mut sums = with_sums.then(|| vec![0.0f32; n]);
    leaky_grad_rows(
        &mut grad.storage_mut::<f32>()[start..][..m * n],
        o,
        slope,
        sums.as_deref_mut(),
    );
    let db = sums.map(|s| {
        FlexTensor::new(Bytes::from_elems(s), Layout::contiguous(Shape::new([n])), DType::F32)
    });
    (grad, db)
}

impl FusedLinear for Flex {
    fn fused_linear(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        slope: Option<f32>,
    ) -> FloatTensor<Self> {
        let mut out = matmul(&x, &weight);
        let n = dims2(&out)[1];
        let bias = bias.to_contiguous();
        let b = &bias.storage::<f32>()[bias.layout().start_offset()..][..n];
        add_bias_activate(out.storage_mut::<f32>(), b, slope);
        out
    }
}

#[derive(Debug)]
struct LinearBackward;

impl Backward<Flex, 3> for LinearBackward {
    /// The forward's x and W and, when a Leaky ReLU followed, its output and slope.
    type State = (FloatTensor<Flex>, FloatTensor<Flex>, Option<(FloatTensor<Flex>, f32)>);

    fn backward(
        self,
        ops: Ops<Self::State, 3>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let grad = grads.consume::<Flex>(&ops.node);
        let (x, weight, activation) = ops.state;
        let [node_x, node_weight, node_bias] = ops.parents;
        // Through the activation first: the gradient of x W + b (with the bias gradient,
        // its column sums, in the same pass where possible).
        let (grad, db) = match activation {
            Some((output, slope)) => {
                leaky_grad_and_bias_grad(output, grad, slope, node_bias.is_some())
            }
            None => (grad, None),
        };
        if let Some(node) = node_x {
            grads.register::<Flex>(node.id, matmul(&grad, &Flex::float_swap_dims(weight, 0, 1)));
        }
        if let Some(node) = node_weight {
            grads.register::<Flex>(node.id, matmul(&Flex::float_swap_dims(x, 0, 1), &grad));
        }
        if let Some(node) = node_bias {
            let db = db.unwrap_or_else(|| {
                let d_output = dims2(&grad)[1];
                Flex::float_reshape(Flex::float_sum_dim(grad, 0), Shape::new([d_output]))
            });
            grads.register::<Flex>(node.id, db);
        }
    }
}

impl<C: CheckpointStrategy> FusedLinear for Autodiff<Flex, C> {
    fn fused_linear(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        slope: Option<f32>,
    ) -> FloatTensor<Self> {
        match LinearBackward
            .prepare::<C>([x.node(), weight.node(), bias.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let out = Flex::fused_linear(
                    x.primitive().clone(),
                    weight.primitive().clone(),
                    bias.into_primitive(),
                    slope,
                );
                let activation = slope.map(|s| (out.clone(), s));
                prep.finish((x.into_primitive(), weight.into_primitive(), activation), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(Flex::fused_linear(
                x.into_primitive(),
                weight.into_primitive(),
                bias.into_primitive(),
                slope,
            )),
        }
    }
}

/// `layer.forward(x)` for a 2-D x on any of our devices (flex, with or without autodiff).
pub fn linear(layer: &Linear, x: Tensor<2>) -> Tensor<2> {
    dense(layer, x, None)
}

/// `leaky_relu(layer.forward(x), slope)` as one operation (one pass over the output
/// forward, one node in the autodiff graph), with the values and gradients of the two.
pub fn linear_leaky_relu(layer: &Linear, x: Tensor<2>, slope: f64) -> Tensor<2> {
    dense(layer, x, Some(slope as f32))
}

fn dense(layer: &Linear, x: Tensor<2>, slope: Option<f32>) -> Tensor<2> {
    match &layer.bias {
        Some(bias) => Tensor::from_dispatch(<Dispatch as FusedLinear>::fused_linear(
            x.into_dispatch(),
            layer.weight.val().into_dispatch(),
            bias.val().into_dispatch(),
            slope,
        )),
        None => {
            let y = layer.forward(x);
            match slope {
                Some(s) => burn::tensor::activation::leaky_relu(y, s as f64),
                None => y,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use burn::module::Param;
    use burn::nn::Linear;
    use burn::tensor::{Device, Tensor, TensorData};

    /// A [2, 3] times B [3, 2] given as its transpose (a row-major [2, 3] read with
    /// strides (1, 3)), in small integers so that the sums are exact; a view that reaches past
    /// its slice is refused.
    #[test]
    fn product_into_multiplies_strided_views_and_refuses_ones_past_their_slice() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let b_transposed = [1.0, 0.0, -1.0, 2.0, 1.0, 0.0];
        let mut out = vec![9.0; 7];
        super::product_into(&mut out, [2, 2, 3], &a, [3, 1], &b_transposed, [1, 3]);
        assert_eq!(out, [-2.0, 4.0, -2.0, 13.0]);
        let short = std::panic::catch_unwind(|| {
            super::product_into(&mut Vec::new(), [2, 2, 3], &a[..5], [3, 1], &b_transposed, [1, 3])
        });
        assert!(short.is_err());
    }

    fn values(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    fn layer(d_in: usize, d_out: usize, device: &Device) -> Linear {
        let w: Vec<f32> =
            (0..d_in * d_out).map(|i| ((i * 7919 % 211) as f32 - 105.0) / 97.0).collect();
        let b: Vec<f32> = (0..d_out).map(|i| ((i * 31 % 17) as f32 - 8.0) / 13.0).collect();
        Linear {
            weight: Param::from_tensor(Tensor::from_data(
                TensorData::new(w, [d_in, d_out]),
                device,
            )),
            bias: Some(Param::from_tensor(Tensor::<1>::from_data(
                TensorData::new(b, [d_out]),
                device,
            ))),
        }
    }

    /// On the autodiff device, with `layer(d_in, d_out)` and input `x` of `rows` rows:
    /// `forward`'s output and the gradients of a fixed weighted sum of it with respect to x,
    /// W and b.
    #[allow(clippy::type_complexity)]
    fn output_and_gradients(
        x: &[f32],
        [rows, d_in, d_out]: [usize; 3],
        forward: impl Fn(&Linear, Tensor<2>) -> Tensor<2>,
    ) -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>) {
        let dev = Device::flex().autodiff();
        let l = layer(d_in, d_out, &dev);
        let x =
            Tensor::<2>::from_data(TensorData::new(x.to_vec(), [rows, d_in]), &dev).require_grad();
        let y = forward(&l, x.clone());
        let k: Vec<f32> = (0..rows * d_out).map(|i| ((i * 13 % 29) as f32 - 14.0) / 7.0).collect();
        let g = (y.clone() * Tensor::<2>::from_data(TensorData::new(k, [rows, d_out]), &dev))
            .sum()
            .backward();
        (
            values(y.inner()),
            values(x.grad(&g).unwrap()),
            values(l.weight.val().grad(&g).unwrap()),
            l.bias
                .as_ref()
                .unwrap()
                .val()
                .grad(&g)
                .unwrap()
                .into_data()
                .try_to_vec::<f32>()
                .unwrap(),
        )
    }

    /// Values and all three gradients equal burn's `Linear` bit for bit, also for a
    /// transposed (strided) input and for shapes gemm splits into several blocks.
    #[test]
    fn matches_burns_linear_values_and_gradients() {
        for (rows, d_in, d_out) in
            [(1, 6, 150), (16, 9, 200), (64, 200, 150), (257, 150, 1), (3, 75, 3)]
        {
            let x: Vec<f32> =
                (0..rows * d_in).map(|i| ((i * 104729 % 401) as f32 - 200.0) / 113.0).collect();
            let plain = Device::flex();
            let l = layer(d_in, d_out, &plain);
            let xt = Tensor::<2>::from_data(TensorData::new(x.clone(), [rows, d_in]), &plain);
            assert_eq!(
                values(super::linear(&l, xt.clone())),
                values(l.forward(xt.clone())),
                "forward {rows}x{d_in}x{d_out}"
            );
            // A transposed view as input.
            let xv = Tensor::<2>::from_data(TensorData::new(x.clone(), [d_in, rows]), &plain)
                .transpose();
            assert_eq!(
                values(super::linear(&l, xv.clone())),
                values(l.forward(xv)),
                "strided forward {rows}x{d_in}x{d_out}"
            );

            let fused = output_and_gradients(&x, [rows, d_in, d_out], super::linear);
            assert_eq!(
                fused,
                output_and_gradients(&x, [rows, d_in, d_out], |l, x| l.forward(x)),
                "gradients {rows}x{d_in}x{d_out}"
            );
        }
    }

    /// A hidden layer with its Leaky ReLU: values and all three gradients equal burn's
    /// `Linear` followed by burn's `leaky_relu`, bit for bit, with pre-activations at and
    /// around zero, on both devices.
    #[test]
    fn linear_leaky_relu_matches_burns_layer_and_activation() {
        let slope = crate::nets::LEAKY_SLOPE;
        for (rows, d_in, d_out) in [(1, 6, 150), (16, 9, 200), (64, 200, 150), (3, 75, 3)] {
            let x: Vec<f32> =
                (0..rows * d_in).map(|i| ((i * 104729 % 401) as f32 - 200.0) / 113.0).collect();
            let plain = Device::flex();
            let l = layer(d_in, d_out, &plain);
            let xt = Tensor::<2>::from_data(TensorData::new(x.clone(), [rows, d_in]), &plain);
            let reference = burn::tensor::activation::leaky_relu(l.forward(xt.clone()), slope);
            assert_eq!(
                values(super::linear_leaky_relu(&l, xt, slope)),
                values(reference),
                "forward {rows}x{d_in}x{d_out}"
            );

            let shape = [rows, d_in, d_out];
            let fused =
                output_and_gradients(&x, shape, |l, x| super::linear_leaky_relu(l, x, slope));
            let reference = output_and_gradients(&x, shape, |l, x| {
                burn::tensor::activation::leaky_relu(l.forward(x), slope)
            });
            assert!(
                fused.0.iter().any(|v| *v < 0.0) && fused.0.iter().any(|v| *v > 0.0),
                "both branches taken {rows}x{d_in}x{d_out}"
            );
            assert_eq!(fused, reference, "gradients {rows}x{d_in}x{d_out}");
        }
        // Pre-activations exactly at zero and tiny ones of both signs: a 1-input layer with
        // weight 1 and bias 0 passes x through (the product turns -0 into 0, as gemm does).
        let xs = [-2.5f32, -1e-3, -0.0, 0.0, 1e-3, 0.7, 3.0, -40.0];
        let dev = Device::flex().autodiff();
        let identity = |device: &Device| Linear {
            weight: Param::from_tensor(Tensor::from_data(
                TensorData::new(vec![1.0f32], [1, 1]),
                device,
            )),
            bias: Some(Param::from_tensor(Tensor::<1>::from_data(
                TensorData::new(vec![0.0f32], [1]),
                device,
            ))),
        };
        let run = |fused: bool| {
            let l = identity(&dev);
            let x =
                Tensor::<2>::from_data(TensorData::new(xs.to_vec(), [8, 1]), &dev).require_grad();
            let y = if fused {
                super::linear_leaky_relu(&l, x.clone(), slope)
            } else {
                burn::tensor::activation::leaky_relu(l.forward(x.clone()), slope)
            };
            let w = Tensor::<2>::from_data(
                TensorData::new(vec![0.3f32, -1.2, 2.0, 0.5, -0.7, 1.1, 0.9, -3.0], [8, 1]),
                &dev,
            );
            let g = (y.clone() * w).sum().backward();
            (values(y.inner()), values(x.grad(&g).unwrap()))
        };
        let (fused, reference) = (run(true), run(false));
        assert_eq!(fused, reference);
        assert_eq!(fused.1[0], 0.01 * 0.3);
        assert_eq!(fused.1[6], 0.9);
    }
}
