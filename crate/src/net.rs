//! The learned registration network (BPNet) on burn's device-agnostic tensors: the same code
//! runs on the CPU device (native, wasm, node) and on wgpu/WebGPU.
//!
//! The forward reads like the paper — [`dgcnn`] embedding → [`transformer`] → score map →
//! [`sinkhorn`] (outlier bin) → [`select`] (hard selection) → Kabsch — with the paper's
//! guidelines as switches in [`config::BpnetConfig`]: batch norm with current statistics
//! ([`norm`]), the NLL loss ([`loss`]), Sinkhorn vs softmax, hard vs weighted selection.
//! Tensors are channels-last (`[B, N, C]`); selection and Kabsch run on the host after one
//! readback. Weights travel as [`weights`] files (a header naming the preset, sizes and a
//! checksum, then burn's record).

pub mod average;
// Benchmarks: only the CLI (`realreg bench …`) and the wasm `bench` exports compile them.
#[cfg(any(feature = "bench", feature = "cli"))]
pub mod bench;
pub mod bpnet;
pub mod config;
pub mod dgcnn;
pub mod host;
pub mod idam;
pub mod invariant;
pub mod loss;
pub mod norm;
pub mod prnet;
pub mod procrustes;
pub mod select;
pub mod sinkhorn;
#[cfg(test)]
pub(crate) mod test_support;
pub mod transformer;
pub mod vector;
pub mod weights;

pub use bpnet::{Bpnet, NetInput, Prediction, Support};
pub use config::{
    BnMode, BpnetConfig, ConfigError, EdgeFeatures, InputConfig, Matcher, NetSize, Selection,
    SinkhornConfig,
};
pub use weights::{WeightsError, WeightsHeader};

use crate::kabsch::KabschError;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NetError {
    #[error("invalid network configuration: {0}")]
    Config(#[from] ConfigError),
    #[error(
        "the network needs at least 3 source and 3 target points (got {source_points} and {target_points})"
    )]
    TooFewPoints {
        source_points: usize,
        target_points: usize,
    },
    #[error("input has a non-finite coordinate")]
    NonFinite,
    #[error("reading the matching probabilities back failed: {0}")]
    Readback(String),
    #[error("no pose from the selected correspondences: {0}")]
    Pose(#[from] KabschError),
    #[error(transparent)]
    Weights(#[from] WeightsError),
    #[error("preparing the clouds failed: {0}")]
    Prep(#[from] crate::prep::PrepError),
    #[error("{0} runs on the CPU device only (use the cpu backend)")]
    CpuOnly(&'static str),
}

/// The CPU device every build has.
pub fn cpu() -> burn::tensor::Device {
    burn::tensor::Device::flex()
}

/// The device a command line names: `cpu` (burn's CPU backend) or, in native builds with the
/// `webgpu` feature, `wgpu` (wgpu's default adapter — Vulkan on Linux: a GPU, or Mesa's
/// lavapipe on a machine without one), initialised here so that a missing adapter is an
/// error and not a panic at the first tensor.
pub fn device_named(name: &str) -> Result<burn::tensor::Device, String> {
    match name {
        "cpu" => Ok(cpu()),
        #[cfg(all(feature = "webgpu", not(target_arch = "wasm32")))]
        "wgpu" => burn::tensor::Device::wgpu_options()
            .init()
            .map_err(|e| format!("--device wgpu: no usable wgpu adapter ({e})")),
        #[cfg(not(all(feature = "webgpu", not(target_arch = "wasm32"))))]
        "wgpu" => Err(
            "--device wgpu: this build has no GPU device (build with --features \
                       cli,webgpu, as scripts/train-gpu does)"
                .into(),
        ),
        other => Err(format!("--device {other:?}: expected cpu or wgpu")),
    }
}

/// The values of `tensor`, read back to the host without blocking (required on WebGPU in a
/// browser, where a synchronous readback traps); the error is the readback's message.
pub async fn read_f32<const D: usize>(tensor: burn::tensor::Tensor<D>) -> Result<Vec<f32>, String> {
    let data = tensor
        .into_data_async()
        .await
        .map_err(|e| format!("{e:?}"))?;
    data.try_to_vec::<f32>().map_err(|e| format!("{e:?}"))
}

#[cfg(test)]
mod tests;
