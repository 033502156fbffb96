//! Training BPNet on synthetic pairs made on the fly (rendered depth targets, surface-sampled
//! sources), with the NLL loss (guideline 3), Adam, validation on held-out pairs, and
//! checkpoints that a run resumes from.
//!
//! [`Trainer`] is the loop's state and works on any [`PairSource`] and device (the native
//! CLI trains on the CPU device with rayon; the browser fine-tunes on its own mesh). The
//! native driver with its log and checkpoint files is [`run`].

// Files: native only (the browser keeps its weights as bytes).
#[cfg(not(target_arch = "wasm32"))]
mod checkpoint;
mod validate;

#[cfg(not(target_arch = "wasm32"))]
// Benchmarks: only the CLI (`realreg bench …`) and the wasm `bench` exports compile them.
#[cfg(any(feature = "bench", feature = "cli"))]
pub mod bench;
#[cfg(not(target_arch = "wasm32"))]
pub mod run;
#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests;

#[cfg(not(target_arch = "wasm32"))]
pub use checkpoint::{Checkpoint, CheckpointError};
pub use validate::{ValidationStats, validate};

use burn::module::Module;
use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsAccumulator, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Int, Tensor, TensorData};
use glam::Vec3;
use serde::{Deserialize, Serialize};

pub use crate::net::NetInput;
use crate::net::loss::nll_loss;
use crate::net::{Bpnet, BpnetConfig, Matcher, NetError};
use crate::synth::{Batch, PairSource, SynthError};

impl OptimConfig {
    /// The batch (at least 1) and the learning rate (a finite number above 0), each refusal
    /// naming the setting and its value.
    pub fn check(&self) -> Result<(), TrainError> {
        if self.batch == 0 {
            return Err(TrainError::Config(
                "batch is 0; it must be at least 1".into(),
            ));
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(TrainError::Config(format!(
                "the learning rate is {}; it must be a finite number above 0",
                self.learning_rate
            )));
        }
        Ok(())
    }
}

/// Optimiser and schedule. Defaults: the reference's Adam (lr 1e-3, weight decay 1e-4),
/// batch 8 (the reference's 32 does not fit CPU memory with 50 Sinkhorn iterations).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimConfig {
    pub batch: usize,
    pub learning_rate: f64,
    pub weight_decay: f64,
    /// Weight of the labelled matches relative to the bin labels in the NLL loss (1: the
    /// reference's plain mean). Partial-to-full pairs label most rows and many columns as
    /// outliers, so with weight 1 the bin entries dominate the loss early on.
    #[serde(default = "default_match_weight")]
    pub match_weight: f32,
    /// Data-parallel workers: each step cuts the batch into this many parts
    /// ([`Batch::split`]) whose forward and backward passes run on their own threads, and
    /// sums their gradients (each part's loss weighted by its share of the batch) before one
    /// Adam step. Batch norm then uses each part's current statistics ("ghost" batches of
    /// `batch / workers` pairs), so the result depends on this count: it is part of the
    /// recipe. 1: the whole batch on the calling thread.
    #[serde(default = "default_workers")]
    pub workers: usize,
    /// The training loss (default the paper's NLL on the matching map).
    #[serde(default)]
    pub loss: Loss,
}

/// What a step minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Loss {
    /// NLL on the matching probabilities against the ground-truth assignment (guideline 3).
    #[default]
    Nll,
    /// DCP's "SVD + MSE": each source point's soft correspondence (the probability-weighted
    /// mean of the target points, the bin left out) and its mass as weight, a differentiable
    /// Procrustes ([`crate::net::procrustes`]), then `‖RᵀR_gt − I‖² + ‖t − t_gt‖²`. The
    /// ablation the paper's guideline 3 argues against.
    PoseMse,
    /// PRNet's loss over its iterations ([`crate::net::prnet::prnet_loss`]: discounted pose
    /// MSE, cycle consistency, feature disparity) for a network with PRNet's head.
    Prnet,
    /// IDAM's loss ([`crate::net::idam::idam_loss`]: matching cross-entropy, weight BCE,
    /// significance MSE) for a network with IDAM's head, on points sampled from the ground
    /// truth ([`crate::net::idam::training_selection`]).
    Idam,
}

impl Loss {
    pub fn name(self) -> &'static str {
        match self {
            Loss::Nll => "nll",
            Loss::PoseMse => "pose-mse",
            Loss::Prnet => "prnet",
            Loss::Idam => "idam",
        }
    }
}

impl std::str::FromStr for Loss {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "nll" => Ok(Loss::Nll),
            "pose-mse" | "mse" => Ok(Loss::PoseMse),
            "prnet" => Ok(Loss::Prnet),
            "idam" => Ok(Loss::Idam),
            other => Err(format!(
                "loss {other:?}: expected nll, pose-mse, prnet or idam"
            )),
        }
    }
}

fn default_workers() -> usize {
    1
}

fn default_match_weight() -> f32 {
    1.0
}

impl Default for OptimConfig {
    fn default() -> Self {
        OptimConfig {
            batch: 8,
            learning_rate: 1e-3,
            weight_decay: 1e-4,
            match_weight: 1.0,
            workers: 1,
            loss: Loss::Nll,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("training data: {0}")]
    Data(#[from] SynthError),
    #[error(transparent)]
    Net(#[from] NetError),
    #[error("the loss became {0} at iteration {1}")]
    NonFinite(f32, usize),
    #[cfg(not(target_arch = "wasm32"))]
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("bad training option: {0}")]
    Config(String),
    #[error("writing a weights snapshot: {0}")]
    Snapshot(String),
    #[error("reading the loss back from the device: {0}")]
    Readback(String),
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StepStats {
    pub iteration: usize,
    pub loss: f32,
    /// Labelled (non-bin) matches per target point in the batch: how learnable it is.
    pub matched_fraction: f32,
}

/// The batch's network input (clouds and k-NN graphs) and labels `[B, N+1, M+1]`.
pub fn batch_tensors(
    batch: &Batch,
    config: &BpnetConfig,
    device: &Device,
) -> (NetInput, Tensor<3>) {
    weighted_batch_tensors(batch, config, 1.0, device)
}

/// [`batch_tensors`] with the labelled matches (not the bin entries) weighted `match_weight`.
pub fn weighted_batch_tensors(
    batch: &Batch,
    config: &BpnetConfig,
    match_weight: f32,
    device: &Device,
) -> (NetInput, Tensor<3>) {
    let (b, n, m) = (batch.batch, batch.n, batch.m);
    let input = batch_input(batch, config, device);
    let mut values = batch.labels.clone();
    if match_weight != 1.0 {
        let cols = m + 1;
        for (k, v) in values.iter_mut().enumerate() {
            let (i, j) = ((k / cols) % (n + 1), k % cols);
            if i < n && j < m {
                *v *= match_weight;
            }
        }
    }
    let labels = Tensor::<3>::from_data(TensorData::new(values, [b, n + 1, m + 1]), device);
    (input, labels)
}

/// The batch's network input: its clouds and their k-NN graphs.
pub fn batch_input(batch: &Batch, config: &BpnetConfig, device: &Device) -> NetInput {
    NetInput::from_flat(
        &batch.source,
        &batch.target,
        batch.batch,
        config.k,
        config.edge_features,
        device,
    )
}

/// The loss of a batch for either matcher (softmax: the `N × M` block of the labels).
pub fn batch_loss(net: &Bpnet, input: NetInput, labels: Tensor<3>) -> Tensor<1> {
    let log_p = net.forward(input);
    let labels = match net.config().matcher {
        Matcher::Sinkhorn => labels,
        Matcher::Softmax => {
            let [b, r, c] = labels.dims();
            labels.slice([0..b, 0..r - 1, 0..c - 1])
        }
    };
    nll_loss(log_p, labels)
}

/// The training loss of `batch` ([`OptimConfig::loss`]; NLL with the labelled matches
/// weighted `match_weight`).
fn loss_of(net: &Bpnet, config: &OptimConfig, batch: &Batch, device: &Device) -> Tensor<1> {
    match config.loss {
        Loss::Nll => {
            let (input, labels) =
                weighted_batch_tensors(batch, net.config(), config.match_weight, device);
            batch_loss(net, input, labels)
        }
        // No label map: the pose loss needs only the ground-truth poses.
        Loss::PoseMse => {
            pose_mse_batch_loss(net, batch_input(batch, net.config(), device), batch, device)
        }
        Loss::Prnet => {
            prnet_batch_loss(net, batch_input(batch, net.config(), device), batch, device)
        }
        Loss::Idam => idam_batch_loss(net, batch_input(batch, net.config(), device), batch, device),
    }
}

/// A seed that is a function of the batch (its ground-truth poses), so a resumed run draws
/// what a straight one does.
fn batch_seed(batch: &Batch) -> u64 {
    batch
        .rotation
        .iter()
        .chain(&batch.translation)
        .fold(0xCBF2_9CE4_8422_2325u64, |h, v| {
            (h ^ u64::from(v.to_bits())).wrapping_mul(0x0000_0100_0000_01B3)
        })
}

/// [`Loss::Idam`] of a batch: the kept points sampled from each pair's ground truth (within
/// `√2 ×` the input voxel: the reference's 0.05 at its resolution), then IDAM's loss.
pub fn idam_batch_loss(net: &Bpnet, input: NetInput, batch: &Batch, device: &Device) -> Tensor<1> {
    let (b, n, m) = (batch.batch, batch.n, batch.m);
    // `Trainer::from_net` refuses the idam loss without IDAM's head.
    let config = net.config().idam.unwrap_or_default();
    let kept = config.kept(n, m);
    let radius = std::f32::consts::SQRT_2 * net.config().input.voxel_size;
    let seed = batch_seed(batch);
    // The slices are whole points (the batch's shapes are checked when it is packed).
    let points = |flat: &[f32]| crate::cloud::unflatten(flat).unwrap_or_default();
    let (mut src, mut tgt, mut pos) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..b {
        // Row-major `R`: the columns of its transpose.
        let truth = crate::transform::RigidTransform::new(
            glam::Mat3::from_cols_slice(&batch.rotation[9 * i..9 * i + 9]).transpose(),
            Vec3::from_slice(&batch.translation[3 * i..3 * i + 3]),
        );
        let (s, tt, p) = crate::net::idam::training_selection(
            &points(&batch.source[3 * n * i..3 * n * (i + 1)]),
            &points(&batch.target[3 * m * i..3 * m * (i + 1)]),
            &truth,
            radius,
            kept,
            seed.wrapping_add(i as u64),
        );
        src.extend(s);
        tgt.extend(tt);
        pos.extend(p);
    }
    let index = |v: Vec<i64>| Tensor::<2, Int>::from_data(TensorData::new(v, [b, kept]), device);
    let positives = Tensor::<2>::from_data(TensorData::new(pos, [b, kept]), device);
    let selection = crate::net::idam::Kept {
        source: index(src),
        target: index(tgt),
    };
    match net.idam_forward(input, Some(selection)) {
        Some(out) => crate::net::idam::idam_loss(&out.iterations, positives, out.significance),
        None => Tensor::zeros([1], device),
    }
}

/// [`Loss::Prnet`] of a batch, its Gumbel noise a function of the batch (so a resumed run
/// equals a straight one).
pub fn prnet_batch_loss(net: &Bpnet, input: NetInput, batch: &Batch, device: &Device) -> Tensor<1> {
    let b = batch.batch;
    // `Trainer::from_net` refuses the prnet loss without PRNet's head.
    let config = net.config().prnet.unwrap_or_default();
    let seed = batch_seed(batch);
    let iterations = net.prnet_iterations(input, Some(seed));
    let r_gt = Tensor::<3>::from_data(TensorData::new(batch.rotation.clone(), [b, 3, 3]), device);
    let t_gt = Tensor::<2>::from_data(TensorData::new(batch.translation.clone(), [b, 3]), device);
    crate::net::prnet::prnet_loss(&config, &iterations, r_gt, t_gt)
}

/// [`Loss::PoseMse`] of a batch.
pub fn pose_mse_batch_loss(
    net: &Bpnet,
    input: NetInput,
    batch: &Batch,
    device: &Device,
) -> Tensor<1> {
    let (b, n, m) = (batch.batch, batch.n, batch.m);
    let source = input.source.clone();
    let target = input.target.clone();
    let p = net.forward(input).exp().slice([0..b, 0..n, 0..m]);
    let mass = p.clone().sum_dim(2); // [B, N, 1]
    let soft = p.matmul(target) / mass.clone().clamp_min(1e-9);
    let (r, t) = crate::net::procrustes::procrustes(source, soft, mass.reshape([b, n]));
    let r_gt = Tensor::<3>::from_data(TensorData::new(batch.rotation.clone(), [b, 3, 3]), device);
    let t_gt = Tensor::<2>::from_data(TensorData::new(batch.translation.clone(), [b, 3]), device);
    crate::net::procrustes::pose_mse_loss(r, t, r_gt, t_gt)
}

/// Maps every float parameter to a fresh autodiff leaf with the same id and value.
struct FreshLeaves;

impl burn::module::ModuleMapper for FreshLeaves {
    fn map_float<const D: usize>(
        &mut self,
        param: burn::module::Param<Tensor<D>>,
    ) -> burn::module::Param<Tensor<D>> {
        let grad = param.is_require_grad();
        param.map(|t| t.detach().set_require_grad(grad))
    }
}

/// `device` as an autodiff device (itself when it is one already).
pub(crate) fn autodiff(device: &Device) -> Device {
    if device.is_autodiff() {
        device.clone()
    } else {
        device.clone().autodiff()
    }
}

/// The training loop's state: the network (on an autodiff device), Adam, the iteration.
pub struct Trainer {
    pub net: Bpnet,
    pub optim: ModuleOptimizer,
    pub config: OptimConfig,
    pub iteration: usize,
    pub device: Device,
}

impl Trainer {
    /// Fresh weights on `device` (made autodiff here if it is not).
    pub fn new(
        net: &BpnetConfig,
        config: OptimConfig,
        device: &Device,
    ) -> Result<Self, TrainError> {
        let device = autodiff(device);
        let net = net.init(&device)?;
        Self::from_net(net, config, device)
    }

    /// [`Trainer::new`] with weights that are a function of `seed` ([`Bpnet::seeded`]).
    pub fn seeded(
        net: &BpnetConfig,
        config: OptimConfig,
        device: &Device,
        seed: u64,
    ) -> Result<Self, TrainError> {
        let device = autodiff(device);
        let net = Bpnet::seeded(net, &device, seed)?;
        Self::from_net(net, config, device)
    }

    /// Continue training `net`, whose parameters must already live on the autodiff `device`
    /// (build or load it there: moving parameters with `to_device` would make them outputs of
    /// a graph node that the first backward pass consumes).
    pub fn from_net(net: Bpnet, config: OptimConfig, device: Device) -> Result<Self, TrainError> {
        config.check()?;
        if (config.loss == Loss::Prnet) != net.config().prnet.is_some() {
            return Err(TrainError::Config(
                "the prnet loss trains a network with PRNet's head, and only that".into(),
            ));
        }
        if (config.loss == Loss::Idam) != net.config().idam.is_some() {
            return Err(TrainError::Config(
                "the idam loss trains a network with IDAM's head, and only that".into(),
            ));
        }
        let adam = AdamConfig::new().with_weight_decay(if config.weight_decay > 0.0 {
            Some(WeightDecayConfig::new(config.weight_decay as f32))
        } else {
            None
        });
        Ok(Trainer {
            net,
            optim: adam.init(),
            config,
            iteration: 0,
            device,
        })
    }

    /// One optimiser step on `batch` (a synchronous loss readback).
    pub fn step_on(&mut self, batch: &Batch) -> Result<StepStats, TrainError> {
        if self.config.workers > 1 && batch.batch > 1 {
            return self.step_parts(batch, cfg!(not(target_arch = "wasm32")));
        }
        let loss = self.loss_on(batch);
        let value: f32 = loss.clone().into_scalar();
        let grads = GradientsParams::from_grads(loss.backward(), &self.net);
        self.apply(batch, grads, value)
    }

    /// [`Trainer::step_on`] with [`OptimConfig::workers`] parts of the batch, natively each on
    /// a thread of the rayon pool the kernels use (wasm32: one after the other, the same
    /// sums); the parts' gradients are summed in part order (deterministic).
    fn step_parts(&mut self, batch: &Batch, parallel: bool) -> Result<StepStats, TrainError> {
        let parts = batch.split(self.config.workers);
        let total = batch.batch as f32;
        let this = &*self;
        let part_grads = |part: &Batch| {
            // Each worker's own leaves (same parameter ids, new autodiff nodes), so the
            // workers' graphs stay apart: burn's autodiff merges graphs that share a node
            // and holds a graph's lock through its whole backward pass.
            let net = this.net.clone().map(&mut FreshLeaves);
            let share = part.batch as f32 / total;
            let loss = loss_of(&net, &this.config, part, &this.device).mul_scalar(share);
            let value: f32 = loss.clone().into_scalar();
            (value, GradientsParams::from_grads(loss.backward(), &net))
        };
        #[cfg(not(target_arch = "wasm32"))]
        let results: Vec<(f32, GradientsParams)> = if parallel {
            use rayon::prelude::*;
            parts.par_iter().map(part_grads).collect()
        } else {
            parts.iter().map(part_grads).collect()
        };
        #[cfg(target_arch = "wasm32")]
        let results: Vec<(f32, GradientsParams)> = {
            let _ = parallel;
            parts.iter().map(part_grads).collect()
        };
        let mut acc = GradientsAccumulator::<Bpnet>::new();
        let mut value = 0.0f32;
        for (v, g) in results {
            value += v;
            acc.accumulate(&self.net, g);
        }
        self.apply(batch, acc.grads(), value)
    }

    /// [`Trainer::step_on`] with the loss read back asynchronously: the form for devices
    /// whose readbacks must be awaited (burn-wgpu in a browser).
    pub async fn step_on_async(&mut self, batch: &Batch) -> Result<StepStats, TrainError> {
        let loss = self.loss_on(batch);
        let value = crate::net::read_f32(loss.clone())
            .await
            .map_err(TrainError::Readback)?
            .first()
            .copied()
            .ok_or_else(|| TrainError::Readback("an empty loss tensor".into()))?;
        let grads = GradientsParams::from_grads(loss.backward(), &self.net);
        self.apply(batch, grads, value)
    }

    fn loss_on(&self, batch: &Batch) -> Tensor<1> {
        loss_of(&self.net, &self.config, batch, &self.device)
    }

    /// The optimiser step with the gradients of `batch`'s loss, whose value is `value`.
    fn apply(
        &mut self,
        batch: &Batch,
        grads: GradientsParams,
        value: f32,
    ) -> Result<StepStats, TrainError> {
        if !value.is_finite() {
            return Err(TrainError::NonFinite(value, self.iteration));
        }
        // A module clone shares its parameter handles; the optimiser returns the updated one.
        self.net = self
            .optim
            .step(self.config.learning_rate, self.net.clone(), grads);
        self.iteration += 1;
        // Label mass per pair = matches + unmatched rows + unmatched columns = N + M − matches.
        let matched = batch.labels.iter().sum::<f32>();
        let (b, n, m) = (batch.batch as f32, batch.n as f32, batch.m as f32);
        let matches = ((n + m) * b - matched).max(0.0);
        Ok(StepStats {
            iteration: self.iteration,
            loss: value,
            matched_fraction: matches / (m * b).max(1.0),
        })
    }

    /// Draws a batch from `data` and steps.
    pub fn step<S: PairSource>(&mut self, data: &mut S) -> Result<StepStats, TrainError> {
        let batch = data.next_batch(self.config.batch)?;
        self.step_on(&batch)
    }

    /// The network for inference (no autodiff).
    pub fn inference_net(&self) -> Bpnet {
        self.net.valid()
    }
}
