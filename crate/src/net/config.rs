//! The network's configuration: sizes, the ablation switches, and the two named presets.

use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use super::NetError;
use super::bpnet::Bpnet;
use super::dgcnn::DgcnnConfig;
use super::idam::{IdamConfig, IdamEmbedding};
use super::norm::NormConfig;
use super::prnet::PrnetConfig;
use super::transformer::TransformerConfig;

/// How batch norm normalises (guideline 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BnMode {
    /// Statistics of the batch being normalised, in training and in inference (the paper's
    /// guideline; PyTorch `track_running_stats=False`).
    Current,
    /// The usual behaviour: batch statistics while training (updating running averages),
    /// running averages at inference. Kept for the ablation.
    Running,
}

/// How the score map becomes matching probabilities.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Matcher {
    /// DCP's row softmax over target points (no outlier bin).
    Softmax,
    /// Log-domain Sinkhorn with an outlier row and column (BPNet).
    Sinkhorn,
}

/// How correspondences are chosen from the matching probabilities before Kabsch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Selection {
    /// Soft correspondences (probability-weighted target points) and weighted SVD (DCP,
    /// RPM-Net).
    Weighted,
    /// Per target column, the arg-max row (bin included); kept when not the bin and above a
    /// threshold; plain Kabsch on the kept pairs (BPNet).
    Hard,
    /// Per target column, the two most probable source rows (bin ignored) as candidate
    /// matches, then RANSAC on them (3-point hypotheses, edge-length check, inliers within
    /// 1.5 input voxels, refit on the inliers): the network's matches through the robust
    /// estimator that learned descriptors use in practice. An extension, not the paper's.
    Ransac,
}

/// What DGCNN's first edge convolution sees.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EdgeFeatures {
    /// The reference's `[x_j, x_i]` (raw xyz: rotations must be learned from data).
    #[default]
    Xyz,
    /// Rotation-invariant point-pair features of each edge ([`super::invariant`]): the whole
    /// network becomes invariant to the pose of either cloud.
    Invariant,
    /// The invariant features and a chirality channel that changes sign under a reflection
    /// ([`super::invariant::chiral_edge_features`]): invariant to rotations, not to mirrors.
    Chiral,
}

impl EdgeFeatures {
    /// Every kind, in the order the command line lists them.
    pub const ALL: [EdgeFeatures; 3] = [Self::Xyz, Self::Invariant, Self::Chiral];

    /// Input channels of the first edge convolution.
    pub fn channels(self) -> usize {
        match self {
            EdgeFeatures::Xyz => 6,
            EdgeFeatures::Invariant => super::invariant::CHANNELS,
            EdgeFeatures::Chiral => super::invariant::CHIRAL_CHANNELS,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            EdgeFeatures::Xyz => "xyz",
            EdgeFeatures::Invariant => "invariant",
            EdgeFeatures::Chiral => "chiral",
        }
    }
}

/// The named sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NetSize {
    /// The paper's network: DGCNN 64-64-128-256, d = 512, FF 1024.
    Reference,
    /// For the browser and CPU training: about 1/10 of the reference FLOPs.
    Small,
    /// Anything else (sizes set by hand).
    Custom,
}

impl NetSize {
    pub fn name(self) -> &'static str {
        match self {
            NetSize::Reference => "reference",
            NetSize::Small => "small",
            NetSize::Custom => "custom",
        }
    }
}

/// Log-domain Sinkhorn settings (the reference's `optimal_transport_layer`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SinkhornConfig {
    /// Iterations (50).
    pub iterations: usize,
    /// Entropic temperature λ: scores are divided by it and the log-marginals multiplied by it
    /// (0.5).
    pub lambda: f32,
    /// The fixed score of every outlier-bin entry (0.01; not divided by λ, as the reference).
    pub bin_score: f32,
    /// Absorb the scalings into the log potentials every this many iterations (10); 1 runs
    /// the reference's log-domain loop ([`super::sinkhorn::log_sinkhorn`]).
    #[serde(default = "default_absorb_every")]
    pub absorb_every: usize,
}

fn default_absorb_every() -> usize {
    10
}

impl Default for SinkhornConfig {
    fn default() -> Self {
        SinkhornConfig {
            iterations: 50,
            lambda: 0.5,
            bin_score: 0.01,
            absorb_every: default_absorb_every(),
        }
    }
}

/// The preparation (guideline 5) a network was trained with, and so expects at inference:
/// point counts and the voxel size in normalised units. Weight files carry it; files written
/// before it existed read as the reference's 1024 / 768 points and voxel `0.05 · √2/2`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputConfig {
    pub num_source: usize,
    pub num_target: usize,
    pub voxel_size: f32,
}

impl Default for InputConfig {
    fn default() -> Self {
        InputConfig {
            num_source: 1024,
            num_target: 768,
            voxel_size: 0.05 * std::f32::consts::FRAC_1_SQRT_2,
        }
    }
}

impl InputConfig {
    /// The same input at `num_source` / `num_target` points, the voxel scaled by
    /// `√(self.num_source / num_source)` so the voxel grid keeps about as many cells as
    /// points (the rule the training recipe scales the reference's voxel by). The network's
    /// invariant edge features are scale-free, so weights run at other sizes; the sizes they
    /// were trained at stay the default.
    pub fn with_points(&self, num_source: usize, num_target: usize) -> InputConfig {
        let scale = (self.num_source as f32 / num_source.max(1) as f32).sqrt();
        InputConfig {
            num_source,
            num_target,
            voxel_size: self.voxel_size * scale,
        }
    }

    /// The preparation for this network input with a subsampling `seed`.
    pub fn prepare_config(&self, seed: u64) -> crate::prep::PrepareConfig {
        crate::prep::PrepareConfig {
            voxel_size: self.voxel_size,
            num_source: self.num_source,
            num_target: self.num_target,
            seed,
            ablation: Default::default(),
            draws: 1,
        }
    }
}

/// The largest k-NN graph a configuration may ask for (the paper: 20). The graph tensors
/// are `[B, N, k]` and DGCNN's edge features `[B, N, k, C]`: k is bounded so that a weights
/// header cannot size them.
pub const MAX_K: usize = 128;

/// Why a [`BpnetConfig`] does not make a network ([`BpnetConfig::validate`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("k must be in 1..={MAX_K} (found {k})")]
    K { k: usize },
    #[error("channel counts must be positive")]
    ZeroChannels,
    #[error("heads ({heads}) must divide emb_dims ({emb_dims})")]
    Heads { heads: usize, emb_dims: usize },
    #[error("sinkhorn needs iterations > 0, a positive lambda and a finite bin score")]
    Sinkhorn,
    #[error(
        "input needs {MIN_INPUT_POINTS} to {MAX_INPUT_POINTS} points per cloud and a positive voxel size"
    )]
    Input,
    #[error("hard_threshold must be in [0, 1) (found {value})")]
    HardThreshold { value: f32 },
    #[error(
        "prnet needs 1 to {} iterations, a keypoint fraction in (0, 1], finite weights and a positive hidden width",
        super::prnet::MAX_ITERATIONS
    )]
    Prnet,
    #[error(
        "idam needs 1 to {max} iterations and GNN layers, a kept fraction in (0, 1], a positive hidden width and FPFH radius, no PRNet head, xyz edges for its GNN, and emb_dims 33 for its FPFH embedding",
        max = super::idam::MAX_ITERATIONS
    )]
    Idam,
}

/// The most points per cloud a configuration's input may name (the npm package's bound on
/// `numSource` / `numTarget` too): the input clouds are padded to these sizes and the
/// attention is quadratic in them, so a weights header cannot make them large.
pub const MAX_INPUT_POINTS: usize = 4096;

/// The fewest points per cloud of a network's input (a pose needs three matches).
pub const MIN_INPUT_POINTS: usize = 3;

/// BPNet's configuration. `Default` is [`BpnetConfig::small`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BpnetConfig {
    /// Which preset these sizes came from (recorded in weight headers).
    pub size: NetSize,
    /// Neighbours of the static k-NN graph on xyz (20).
    pub k: usize,
    /// Output channels of DGCNN's four edge convolutions (reference 64, 64, 128, 256).
    pub edge_channels: [usize; 4],
    /// Embedding width `d` after the concatenation (reference 512).
    pub emb_dims: usize,
    /// Attention heads (4); must divide `emb_dims`.
    pub heads: usize,
    /// Hidden width of the transformer's feed-forward (reference 1024 = 2d).
    pub ff_dims: usize,
    pub bn: BnMode,
    /// DGCNN's first-layer input (default, and in weight files written before the switch
    /// existed: [`EdgeFeatures::Xyz`]).
    #[serde(default)]
    pub edge_features: EdgeFeatures,
    /// The clouds the network was trained on (and is fed at inference by default).
    #[serde(default)]
    pub input: InputConfig,
    pub matcher: Matcher,
    pub selection: Selection,
    pub sinkhorn: SinkhornConfig,
    /// Hard selection keeps a column whose best probability exceeds this (0.02).
    pub hard_threshold: f32,
    /// Batch-norm epsilon (1e-5, PyTorch's).
    pub bn_eps: f64,
    /// Running-statistics momentum (0.1) for [`BnMode::Running`].
    pub bn_momentum: f64,
    /// PRNet's head ([`super::prnet`]: keypoints, Gumbel matching, iterations) instead of
    /// the matcher and selection above; `None` (the default, and in weight files written
    /// before PRNet existed) for BPNet and DCP.
    #[serde(default)]
    pub prnet: Option<PrnetConfig>,
    /// IDAM's head ([`super::idam`]: significance elimination, iterative similarity
    /// convolutions, hybrid weights) on the DGCNN or IDAM's GNN embedding, without the
    /// transformer; `None` (the default, and in files written before IDAM existed) otherwise.
    #[serde(default)]
    pub idam: Option<IdamConfig>,
}

impl Default for BpnetConfig {
    fn default() -> Self {
        Self::small()
    }
}

impl BpnetConfig {
    /// The paper's sizes (`Dangzheng/MatchNorm_release`): ~34 GFLOPs per 1024/768 pair.
    pub fn reference() -> Self {
        BpnetConfig {
            size: NetSize::Reference,
            k: 20,
            edge_channels: [64, 64, 128, 256],
            emb_dims: 512,
            heads: 4,
            ff_dims: 1024,
            bn: BnMode::Current,
            edge_features: EdgeFeatures::Xyz,
            input: InputConfig::default(),
            matcher: Matcher::Sinkhorn,
            selection: Selection::Hard,
            sinkhorn: SinkhornConfig::default(),
            hard_threshold: 0.02,
            bn_eps: 1e-5,
            bn_momentum: 0.1,
            prnet: None,
            idam: None,
        }
    }

    /// The browser / CPU-training size: DGCNN 32-32-32-64, d = 64, one attention head, FF 128
    /// — 2.2 GFLOPs per 1024/768 pair, 1/15 of the reference. Chosen by measurement
    /// (`BENCHMARKS.md`, `realreg bench net --emb-dims/--heads/--edge-channels`): at these sizes the
    /// attention's softmax over `L²` scores per head, not the matrix products, dominates the
    /// CPU time, so one head halves the forward time where d = 96 → 64 changes little.
    pub fn small() -> Self {
        BpnetConfig {
            size: NetSize::Small,
            edge_channels: [32, 32, 32, 64],
            emb_dims: 64,
            heads: 1,
            ff_dims: 128,
            ..Self::reference()
        }
    }

    /// PRNet's baseline at the small sizes: xyz edges and running-statistics batch norm as
    /// the reference, its keypoint / Gumbel / iterative head ([`super::prnet`]); the row
    /// softmax stands for its score map where one is asked for (`matchProbabilities`).
    pub fn prnet_small() -> Self {
        BpnetConfig {
            bn: BnMode::Running,
            matcher: Matcher::Softmax,
            selection: Selection::Weighted,
            prnet: Some(PrnetConfig::default()),
            ..Self::small()
        }
    }

    /// IDAM(GNN) at the small sizes, as the reference: its 5-layer, 64-channel GNN on the
    /// k = 12 graph of xyz, running-statistics batch norm, its head ([`super::idam`]).
    pub fn idam_small() -> Self {
        BpnetConfig {
            k: 12,
            bn: BnMode::Running,
            edge_features: EdgeFeatures::Xyz,
            matcher: Matcher::Softmax,
            selection: Selection::Weighted,
            idam: Some(IdamConfig::default()),
            ..Self::small()
        }
    }

    /// IDAM-M: IDAM's head with the paper's guidelines — the DGCNN embedding (the small
    /// sizes, BPNet's rotation-invariant edges), current-statistics batch norm, and the
    /// normalised, voxelised input every network here gets.
    pub fn idam_m_small() -> Self {
        BpnetConfig {
            edge_features: EdgeFeatures::Invariant,
            matcher: Matcher::Softmax,
            selection: Selection::Weighted,
            idam: Some(IdamConfig {
                embedding: IdamEmbedding::Dgcnn,
                ..IdamConfig::default()
            }),
            ..Self::small()
        }
    }

    /// IDAM(FPFH): IDAM's head on FPFH features (33 values, computed on the host), otherwise
    /// as [`BpnetConfig::idam_small`].
    pub fn idam_fpfh_small() -> Self {
        BpnetConfig {
            emb_dims: crate::classical::fpfh::FPFH_DIM,
            idam: Some(IdamConfig {
                embedding: IdamEmbedding::Fpfh,
                ..IdamConfig::default()
            }),
            ..Self::idam_small()
        }
    }

    /// Whether the network has the DGCNN embedding (all but IDAM(GNN) and IDAM(FPFH)).
    pub fn has_dgcnn(&self) -> bool {
        self.idam
            .is_none_or(|c| c.embedding == IdamEmbedding::Dgcnn)
    }

    /// Whether the network has the transformer (all but IDAM).
    pub fn has_transformer(&self) -> bool {
        self.idam.is_none()
    }

    /// A preset by name (`reference` | `small`).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "reference" => Some(Self::reference()),
            "small" => Some(Self::small()),
            _ => None,
        }
    }

    /// The weight matrices' entries of the network these sizes build (DGCNN's edge
    /// convolutions and its last projection, three attention blocks of four `d × d`
    /// projections, two feed-forwards): a lower bound of [`burn::module::Module::num_params`]
    /// (biases and norms come on top), computed without allocating. A weights file must
    /// carry at least 4 bytes for each of them, so a header cannot make the loader build a
    /// network larger than its payload.
    pub fn min_parameters(&self) -> u128 {
        // Saturating: a hostile header's sizes must not wrap the bound to something small.
        let mul = |a: u128, b: u128| a.saturating_mul(b);
        let mut c_in = self.edge_features.channels() as u128;
        let mut total = 0u128;
        let mut concat = 0u128;
        for &c in &self.edge_channels {
            total = total.saturating_add(mul(c_in, c as u128));
            concat = concat.saturating_add(c as u128);
            c_in = c as u128;
        }
        let (d, ff) = (self.emb_dims as u128, self.ff_dims as u128);
        let temperature = self.prnet.map_or(0, |p| {
            let h = p.temperature_hidden as u128;
            mul(d, h)
                .saturating_add(mul(2, mul(h, h)))
                .saturating_add(h)
        });
        if !self.has_dgcnn() {
            total = 0;
        } else {
            total = total.saturating_add(mul(concat, d));
        }
        if self.has_transformer() {
            total = total
                .saturating_add(mul(12, mul(d, d)))
                .saturating_add(mul(4, mul(d, ff)));
        }
        let idam = self.idam.map_or(0, |c| c.min_parameters(self.emb_dims));
        total.saturating_add(temperature).saturating_add(idam)
    }

    /// Fresh weights for these sizes on `device` (burn's default initialisers: PyTorch's for
    /// linear layers), drawn from the device's random stream ([`Bpnet::seeded`] for weights
    /// that are a function of a seed).
    pub fn init(&self, device: &Device) -> Result<Bpnet, NetError> {
        Bpnet::init(self, device)
    }

    /// DGCNN's part of these sizes.
    pub fn dgcnn(&self) -> DgcnnConfig {
        DgcnnConfig {
            k: self.k,
            edge_features: self.edge_features,
            edge_channels: self.edge_channels,
            emb_dims: self.emb_dims,
            norm: self.norm(),
        }
    }

    /// The transformer's part.
    pub fn transformer(&self) -> TransformerConfig {
        TransformerConfig {
            d: self.emb_dims,
            heads: self.heads,
            ff: self.ff_dims,
        }
    }

    /// Every batch norm's switch and constants.
    pub fn norm(&self) -> NormConfig {
        NormConfig {
            mode: self.bn,
            epsilon: self.bn_eps,
            momentum: self.bn_momentum,
        }
    }

    /// Width of DGCNN's concatenated per-layer maxima.
    pub fn concat_dims(&self) -> usize {
        self.edge_channels.iter().sum()
    }

    /// Checks the sizes make a network.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(1..=MAX_K).contains(&self.k) {
            return Err(ConfigError::K { k: self.k });
        }
        if self.edge_channels.contains(&0) || self.emb_dims == 0 || self.ff_dims == 0 {
            return Err(ConfigError::ZeroChannels);
        }
        if self.has_transformer() && (self.heads == 0 || self.emb_dims % self.heads != 0) {
            return Err(ConfigError::Heads {
                heads: self.heads,
                emb_dims: self.emb_dims,
            });
        }
        let s = &self.sinkhorn;
        if s.iterations == 0
            || !(s.lambda.is_finite() && s.lambda > 0.0)
            || !s.bin_score.is_finite()
        {
            return Err(ConfigError::Sinkhorn);
        }
        let i = &self.input;
        let points = MIN_INPUT_POINTS..=MAX_INPUT_POINTS;
        if !points.contains(&i.num_source)
            || !points.contains(&i.num_target)
            || !(i.voxel_size.is_finite() && i.voxel_size > 0.0)
        {
            return Err(ConfigError::Input);
        }
        if !(0.0..1.0).contains(&self.hard_threshold) {
            return Err(ConfigError::HardThreshold {
                value: self.hard_threshold,
            });
        }
        if self.prnet.is_some_and(|p| !p.is_valid()) {
            return Err(ConfigError::Prnet);
        }
        if let Some(c) = self.idam {
            let gnn_edges =
                c.embedding == IdamEmbedding::Gnn && self.edge_features != EdgeFeatures::Xyz;
            let fpfh_width = c.embedding == IdamEmbedding::Fpfh
                && self.emb_dims != crate::classical::fpfh::FPFH_DIM;
            if !c.is_valid() || self.prnet.is_some() || gnn_edges || fpfh_width {
                return Err(ConfigError::Idam);
            }
        }
        Ok(())
    }

    /// Floating-point operations (2 per multiply-add) of one forward pass on `n` source and
    /// `m` target points, counting the matrix products (edge convolutions, projections,
    /// attention, feed-forward, score map) and 4 per entry per Sinkhorn half-iteration.
    pub fn flops(&self, n: usize, m: usize) -> f64 {
        let (d, ff, k) = (self.emb_dims as f64, self.ff_dims as f64, self.k as f64);
        let mut macs = 0.0;
        for p in [n as f64, m as f64] {
            let mut c_in = self.edge_features.channels() as f64;
            let mut edge = 0.0;
            for &c in &self.edge_channels {
                edge += c_in * c as f64;
                c_in = c as f64;
            }
            macs += edge * k * p + self.concat_dims() as f64 * d * p;
        }
        let embedding = macs;
        // One direction: encoder over `x` (memory), decoder over `y`.
        let direction = |x: f64, y: f64| {
            let encoder = 4.0 * d * d * x + 2.0 * x * x * d + 2.0 * d * ff * x;
            let decoder = 4.0 * d * d * y
                + 2.0 * y * y * d
                + 2.0 * d * d * y
                + 2.0 * d * d * x
                + 2.0 * y * x * d
                + 2.0 * d * ff * y;
            encoder + decoder
        };
        let (nf, mf) = (n as f64, m as f64);
        macs += direction(nf, mf) + direction(mf, nf);
        macs += nf * mf * d;
        let matcher = match self.matcher {
            // Two matrix-vector products per iteration, one exp per absorption.
            Matcher::Sinkhorn => {
                let absorb = self.sinkhorn.absorb_every.max(1) as f64;
                let it = self.sinkhorn.iterations as f64;
                (nf + 1.0) * (mf + 1.0) * (4.0 * it + 4.0 * it / absorb)
            }
            Matcher::Softmax => 4.0 * nf * mf,
        };
        if let Some(c) = self.idam {
            // The embedding (DGCNN's part of `macs` when it is IDAM's) and the head.
            let dgcnn = if self.has_dgcnn() { embedding } else { 0.0 };
            return 2.0 * (dgcnn + c.macs(n, m, self.emb_dims, self.k));
        }
        match self.prnet {
            // Each iteration is a full embedding; its keypoint map replaces the matcher.
            Some(p) => {
                let k = p.keypoints(n, m) as f64;
                p.iterations as f64 * (2.0 * macs + 2.0 * 2.0 * k * k * (d + 4.0))
            }
            None => 2.0 * macs + matcher,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_is_about_a_tenth_of_the_reference() {
        let r = BpnetConfig::reference().flops(1024, 768);
        let s = BpnetConfig::small().flops(1024, 768);
        assert!((33e9..35e9).contains(&r), "reference {r}");
        assert!(r / s >= 10.0, "ratio {}", r / s);
    }

    #[test]
    fn validation_names_the_problem() {
        let mut c = BpnetConfig::small();
        c.heads = 5;
        assert_eq!(
            c.validate(),
            Err(ConfigError::Heads {
                heads: 5,
                emb_dims: 64
            })
        );
        assert!(c.validate().unwrap_err().to_string().contains("heads"));
        assert!(BpnetConfig::reference().validate().is_ok());
        assert_eq!(BpnetConfig::preset("small"), Some(BpnetConfig::small()));
        assert_eq!(BpnetConfig::preset("huge"), None);
    }
}
