//! The two networks' checkpoint files and their seeded initialisation: an 8-byte magic,
//! a JSON header (what the network is and how it was trained), the module's burnpack
//! record (`burn::store`) and an FNV-1a checksum over all of it. Reads from bytes alone,
//! so the shipped defaults load from `include_bytes!` natively and in wasm.

use burn::module::{Module, Param, ParamId};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Linear, PaddingConfig2d};
use burn::store::ModuleRecord;
use burn::tensor::{Device, Tensor, TensorData};
use landing_sim::rng::SimRng;
use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::config::VisionError;

/// Largest header accepted (a real one is a few hundred bytes).
const MAX_HEADER_BYTES: usize = 1 << 16;

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// `magic | header length (u32 LE) | header JSON | burnpack | checksum (u64 LE)`.
pub fn write<H: Serialize, M: Module>(magic: &[u8; 8], header: &H, module: M) -> Vec<u8> {
    let h = serde_json::to_vec(header).expect("a header of plain fields serialises");
    let record = module.into_record().into_bytes().expect("an in-memory burnpack").to_vec();
    let mut out = Vec::with_capacity(8 + 4 + h.len() + record.len() + 8);
    out.extend_from_slice(magic);
    out.extend_from_slice(&(h.len() as u32).to_le_bytes());
    out.extend_from_slice(&h);
    out.extend_from_slice(&record);
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// The header and the burnpack bytes of a checkpoint written by [`write`].
pub fn read<'a, H: DeserializeOwned>(
    what: &'static str,
    magic: &[u8; 8],
    bytes: &'a [u8],
) -> Result<(H, &'a [u8]), VisionError> {
    if bytes.len() < 8 || &bytes[..8] != magic {
        return Err(VisionError::checkpoint(what, "not a checkpoint of this network (bad magic)"));
    }
    if bytes.len() < 8 + 4 + 8 {
        return Err(VisionError::checkpoint(what, "truncated"));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    let mut sum = [0u8; 8];
    sum.copy_from_slice(tail);
    if fnv1a(body) != u64::from_le_bytes(sum) {
        return Err(VisionError::checkpoint(what, "checksum mismatch (truncated or damaged)"));
    }
    let mut len = [0u8; 4];
    len.copy_from_slice(&body[8..12]);
    let n = u32::from_le_bytes(len) as usize;
    if n > MAX_HEADER_BYTES || 12 + n > body.len() {
        return Err(VisionError::checkpoint(what, format!("header length {n} out of range")));
    }
    let header = serde_json::from_slice(&body[12..12 + n])
        .map_err(|e| VisionError::checkpoint(what, format!("header: {e}")))?;
    Ok((header, &body[12 + n..]))
}

/// `module` with the weights of a burnpack record; shapes that differ are an error.
pub fn load_into<M: Module>(
    what: &'static str,
    module: M,
    burnpack: &[u8],
) -> Result<M, VisionError> {
    let record = ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(burnpack.to_vec()))
        .map_err(|e| VisionError::checkpoint(what, format!("weights: {e}")))?;
    module
        .try_load_record(record)
        .map_err(|e| VisionError::checkpoint(what, format!("weights do not fit the network: {e}")))
}

/// How a layer's weights are drawn (biases are constant).
#[derive(Clone, Copy, Debug)]
pub enum Init {
    /// N(0, std^2), the depth estimator's (IV-A: std 0.01).
    Normal { std: f32 },
    /// N(0, 2 / fan_in): He, for the detector's ReLU layers.
    He,
}

fn draw(rng: &mut SimRng, init: Init, n: usize, fan_in: usize) -> Vec<f32> {
    let std = match init {
        Init::Normal { std } => std,
        Init::He => (2.0 / fan_in as f32).sqrt(),
    };
    (0..n).map(|_| rng.normal(0.0, std)).collect()
}

/// A parameter whose id is drawn from the seeded stream too: burnpack records keep the
/// ids, so a checkpoint's bytes repeat for a seed (burn would draw them at random).
fn param<const D: usize>(rng: &mut SimRng, t: Tensor<D>) -> Param<Tensor<D>> {
    Param::initialized(ParamId::from(rng.next_u64()), t).set_require_grad(true)
}

/// A 3x3 or 5x5 convolution with seeded weights and constant biases.
#[allow(clippy::too_many_arguments)]
pub fn conv(
    rng: &mut SimRng,
    channels: [usize; 2],
    kernel_px: usize,
    stride_px: usize,
    padding_px: usize,
    init: Init,
    bias: f32,
    device: &Device,
) -> Conv2d {
    let p = padding_px;
    let mut c = Conv2dConfig::new(channels, [kernel_px, kernel_px])
        .with_stride([stride_px, stride_px])
        .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
        .init(device);
    let shape = [channels[1], channels[0], kernel_px, kernel_px];
    let fan_in = channels[0] * kernel_px * kernel_px;
    let w = draw(rng, init, shape.iter().product(), fan_in);
    c.weight = param(rng, Tensor::from_data(TensorData::new(w, shape), device));
    c.bias = Some(param(
        rng,
        Tensor::from_data(TensorData::new(vec![bias; channels[1]], [channels[1]]), device),
    ));
    c
}

/// A dense layer with seeded weights and constant biases.
pub fn dense(
    rng: &mut SimRng,
    d_in: usize,
    d_out: usize,
    init: Init,
    bias: f32,
    device: &Device,
) -> Linear {
    let w = draw(rng, init, d_in * d_out, d_in);
    Linear {
        weight: param(rng, Tensor::from_data(TensorData::new(w, [d_in, d_out]), device)),
        bias: Some(param(
            rng,
            Tensor::from_data(TensorData::new(vec![bias; d_out], [d_out]), device),
        )),
    }
}

/// A tensor's values (f32 on the CPU backend).
pub fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32 tensor")
}
