//! IDAM (Li et al., ECCV 2020, "Iterative Distance-Aware Similarity Matrix Convolution with
//! Mutual-Supervised Point Elimination") as a head on the network's embedding: the learned
//! baseline of the paper's rows "IDAM(GNN)" and, with the guidelines applied (DGCNN
//! embedding, normalisation, voxels, current or running batch norm), "IDAM-M".
//!
//! 1. **Embedding**, computed once: IDAM's GNN ([`Gnn`]: `layers` propagations on the static
//!    k-NN graph (k = 12, the point itself included), each the differences `x_j − x_i` of
//!    the current features → linear, BN, ReLU → linear → max over the neighbours → linear), or
//!    the DGCNN every other network here uses.
//! 2. **Significance** ([`Mlp`] `d → 64 → 32 → 1`) per point; **hard elimination** keeps the
//!    `N · keep_fraction` (1/6) most significant points of each cloud. In training the kept
//!    points are sampled instead ([`training_selection`]): half source points with a
//!    ground-truth neighbour within reach, half without, each paired with its ground-truth
//!    nearest target point, so the true match of kept row `i` is column `i`.
//! 3. **Iterations** (3, weights not shared): per kept pair `(i, j)` the features
//!    `[f_sᵢ, f_tⱼ, ‖sᵢ − tⱼ‖, (sᵢ − tⱼ)/‖sᵢ − tⱼ‖]` (the source as moved so far) → a first
//!    block (`2d + 4 → 32 → 32`) → a second block (`32 → 32 → 1`): similarity logits,
//!    clamped to ±20. **Hybrid elimination**: the first block's maximum over the targets →
//!    `32 → 32 → 1` → sigmoid; weights below their median are zeroed, the rest normalised.
//!    Correspondences are each row's arg-max, the pose a weighted Procrustes (detached: no
//!    gradient through the pose), composed over the iterations.
//!
//! The loss ([`idam_loss`]) is the reference's (`jiahaowork/idam` @766c1b7): per iteration the
//! cross-entropy `−log softmax(Sᵢ)ᵢ` over the rows with a true match, the binary
//! cross-entropy of the weight logits against "the arg-max is the true match", and at the
//! first iteration the mean squared error of each kept point's significance against the
//! (detached) negative entropy of its row's (source) or column's (target) softmax.
//!
//! Departures, each for a reason: the positive radius is `√2 ×` the input voxel (the
//! reference's 0.05 at its resolution; the recipe's label threshold scales the same way);
//! the kept count comes from the smaller cloud (the reference's clouds have equal sizes);
//! the positive / negative sampling is uniform within each group from a seed of the batch
//! (the reference's `np.random.choice` with weights 1 and 1e-5 draws the same way, unseeded).

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::{log_softmax, relu, sigmoid};
use burn::tensor::{Device, Int, Tensor};
use glam::Vec3;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use super::norm::{BatchNorm, NormConfig};
use super::prnet::{compose_all, move_points};

/// Which per-point embedding IDAM's head reads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IdamEmbedding {
    /// IDAM's own graph network ([`Gnn`]) on xyz: the "IDAM(GNN)" row.
    #[default]
    Gnn,
    /// The DGCNN of BPNet (with its edge features): "IDAM(DGCNN)", the embedding of IDAM-M.
    Dgcnn,
    /// FPFH ([`fpfh_embedding`], 33 values, nothing learned): "IDAM(FPFH)".
    Fpfh,
}

impl IdamEmbedding {
    pub fn name(self) -> &'static str {
        match self {
            IdamEmbedding::Gnn => "gnn",
            IdamEmbedding::Dgcnn => "dgcnn",
            IdamEmbedding::Fpfh => "fpfh",
        }
    }
}

/// IDAM's settings (the reference's defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct IdamConfig {
    pub embedding: IdamEmbedding,
    /// Propagation layers of the GNN embedding (5).
    pub gnn_layers: usize,
    /// Points kept per cloud by the hard elimination, as a fraction of the smaller cloud
    /// (1/6).
    pub keep_fraction: f32,
    /// Iterations of similarity → correspondences → pose (3).
    pub iterations: usize,
    /// Width of the similarity and weight blocks (32).
    pub hidden: usize,
    /// [`IdamEmbedding::Fpfh`]'s search radius in the network's (normalised) units.
    #[serde(default = "default_fpfh_radius")]
    pub fpfh_radius: f32,
}

fn default_fpfh_radius() -> f32 {
    FPFH_RADIUS
}

/// FPFH's radius by default: about 4 point spacings of the recipe's 256-point sources on the
/// normalised surface (0.15 apart), the "5 voxels" of Open3D's examples at this density.
pub const FPFH_RADIUS: f32 = 0.6;
/// Neighbours of the normals under the FPFH embedding, and FPFH's own most neighbours.
const FPFH_NORMAL_K: usize = 16;
const FPFH_MAX_NN: usize = 100;
/// FPFH's three 11-bin histograms sum to 200 each (Open3D's convention; 100 or 0 for a point
/// whose neighbours give no histogram); scaled, each sums to 1 (the net's inputs stay near
/// the unit range).
const FPFH_SCALE: f32 = 1.0 / 200.0;

impl Default for IdamConfig {
    fn default() -> Self {
        IdamConfig {
            embedding: IdamEmbedding::Gnn,
            gnn_layers: 5,
            keep_fraction: 1.0 / 6.0,
            iterations: 3,
            hidden: 32,
            fpfh_radius: FPFH_RADIUS,
        }
    }
}

/// The most iterations or GNN layers a configuration may ask for.
pub const MAX_ITERATIONS: usize = 8;

/// Width of the significance network's hidden layers (64, 32: the reference's).
const SIGNIFICANCE: [usize; 2] = [64, 32];

impl IdamConfig {
    /// Points kept per cloud for a pair of `n` source and `m` target points (at least 3).
    pub fn kept(&self, n: usize, m: usize) -> usize {
        let k = (self.keep_fraction * n.min(m) as f32).floor() as usize;
        k.clamp(3.min(n.min(m)), n.min(m))
    }

    pub fn is_valid(&self) -> bool {
        (1..=MAX_ITERATIONS).contains(&self.iterations)
            && (1..=MAX_ITERATIONS).contains(&self.gnn_layers)
            && self.keep_fraction > 0.0
            && self.keep_fraction <= 1.0
            && self.hidden > 0
            && self.fpfh_radius.is_finite()
            && self.fpfh_radius > 0.0
    }

    /// Weight-matrix entries of the head for embedding width `d` (biases and norms on top),
    /// the GNN's included when it is the embedding: a lower bound of its parameters.
    pub fn min_parameters(&self, d: usize) -> u128 {
        let (d, h) = (d as u128, self.hidden as u128);
        let m = |a: u128, b: u128| a.saturating_mul(b);
        let [s1, s2] = SIGNIFICANCE.map(|c| c as u128);
        let significance = m(d, s1) + m(s1, s2) + s2;
        let per_iteration = m(2 * d + 4, h) + 3 * m(h, h) + 2 * h;
        let gnn = match self.embedding {
            IdamEmbedding::Gnn => {
                m(3, d) + 2 * m(d, d) + m(self.gnn_layers as u128 - 1, 3 * m(d, d))
            }
            IdamEmbedding::Dgcnn | IdamEmbedding::Fpfh => 0,
        };
        significance
            .saturating_add(m(self.iterations as u128, per_iteration))
            .saturating_add(gnn)
    }

    /// Multiply-adds of the head on `n` / `m` points with embedding width `d` and `k`
    /// neighbours (the GNN's included when it is the embedding).
    pub fn macs(&self, n: usize, m: usize, d: usize, k: usize) -> f64 {
        let (d, h, kk) = (d as f64, self.hidden as f64, self.kept(n, m) as f64);
        let points = (n + m) as f64;
        let gnn = match self.embedding {
            IdamEmbedding::Gnn => {
                let first = (3.0 * d + d * d) * k as f64 + d * d;
                let rest = (2.0 * d * d) * k as f64 + d * d;
                points * (first + (self.gnn_layers as f64 - 1.0) * rest)
            }
            IdamEmbedding::Dgcnn | IdamEmbedding::Fpfh => 0.0,
        };
        let significance = points * (d * 64.0 + 64.0 * 32.0 + 32.0);
        let pairs = kk * kk * ((2.0 * d + 4.0) * h + 2.0 * h * h + h) + kk * (h * h + h);
        gnn + significance + self.iterations as f64 * pairs
    }
}

/// Linear layers with batch norm and ReLU between them (none after the last): the
/// reference's `Conv1DBlock` / `Conv2DBlock` with 1 × 1 kernels, channels last.
#[derive(Module, Debug)]
pub struct Mlp {
    pub layers: Vec<Linear>,
    pub norms: Vec<BatchNorm>,
}

impl Mlp {
    /// `widths[0] → … → widths[last]`; the hidden layers have no bias (batch norm follows).
    pub fn new(widths: &[usize], norm: &NormConfig, device: &Device) -> Self {
        let last = widths.len().saturating_sub(2);
        let layers = widths
            .windows(2)
            .enumerate()
            .map(|(i, w)| {
                LinearConfig::new(w[0], w[1])
                    .with_bias(i == last)
                    .init(device)
            })
            .collect();
        let norms = widths[1..widths.len() - 1]
            .iter()
            .map(|&c| norm.init(c, device))
            .collect();
        Mlp { layers, norms }
    }

    /// `x`: `[.., C_in]` → `[.., C_out]`.
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        let mut x = x;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if let Some(norm) = self.norms.get(i) {
                x = relu(norm.forward(x));
            }
        }
        x
    }
}

/// One propagation of IDAM's GNN: neighbour differences → `edge` → max over neighbours →
/// `node`.
#[derive(Module, Debug)]
pub struct Propagate {
    pub edge: Mlp,
    pub node: Linear,
}

/// IDAM's graph embedding (see the module docs).
#[derive(Module, Debug)]
pub struct Gnn {
    pub layers: Vec<Propagate>,
}

impl Gnn {
    pub fn new(layers: usize, d: usize, norm: &NormConfig, device: &Device) -> Self {
        let layers = (0..layers)
            .map(|i| Propagate {
                edge: Mlp::new(&[if i == 0 { 3 } else { d }, d, d], norm, device),
                node: LinearConfig::new(d, d).init(device),
            })
            .collect();
        Gnn { layers }
    }

    /// `points` `[B, N, 3]` with their k-NN `graph` `[B, N, k]` → `[B, N, d]`.
    pub fn forward(&self, points: Tensor<3>, graph: Tensor<3, Int>) -> Tensor<3> {
        let k = graph.dims()[2];
        let index = super::dgcnn::neighbour_index(graph);
        let mut x = points;
        for layer in &self.layers {
            let neighbours = super::dgcnn::neighbours(x.clone(), index.clone(), k);
            let edges = neighbours - x.unsqueeze_dim::<4>(2);
            let pooled = layer.edge.forward(edges).max_dim(2).squeeze_dim::<3>(2);
            x = layer.node.forward(pooled);
        }
        x
    }
}

/// IDAM's FPFH embedding: per cloud of `points` `[B, N, 3]`, PCA normals from the
/// [`FPFH_NORMAL_K`] nearest points oriented away from the cloud's centroid (the same rule
/// for the model and the capture, so a rigid motion changes nothing), then FPFH
/// ([`crate::classical::fpfh`]) within `radius` → `[B, N, 33]` scaled by [`FPFH_SCALE`], on
/// the host (nothing here is learned). A cloud too small for normals gets zeros.
pub fn fpfh_embedding(points: Tensor<3>, radius: f32) -> Tensor<3> {
    let device = points.device();
    let [b, n, _] = points.dims();
    let flat = super::host::values(points.detach());
    let dim = crate::classical::fpfh::FPFH_DIM;
    let mut out = vec![0.0f32; b * n * dim];
    for (cloud, dst) in flat
        .chunks_exact(3 * n.max(1))
        .zip(out.chunks_exact_mut(n * dim))
    {
        if let Some(f) = crate::cloud::unflatten(cloud).and_then(|c| cloud_fpfh(&c, radius)) {
            for (o, v) in dst.iter_mut().zip(&f) {
                *o = v * FPFH_SCALE;
            }
        }
    }
    Tensor::from_data(burn::tensor::TensorData::new(out, [b, n, dim]), &device)
}

/// FPFH of one cloud with outward normals; `None` where normals or FPFH cannot be computed.
fn cloud_fpfh(points: &[Vec3], radius: f32) -> Option<Vec<f32>> {
    let cloud = crate::cloud::PointCloud::new(points.to_vec());
    let centroid = cloud.centroid()?;
    let k = FPFH_NORMAL_K.min(points.len());
    let inward = crate::prep::normals::estimate_normals(&cloud, k, centroid).ok()?;
    let outward = crate::cloud::PointCloud {
        normals: inward.normals.map(|n| n.into_iter().map(|v| -v).collect()),
        ..inward
    };
    crate::classical::fpfh::compute_fpfh(&outward, radius, FPFH_MAX_NN)
        .ok()
        .map(|f| f.data)
}

/// One iteration's similarity and weight networks.
#[derive(Module, Debug)]
pub struct SimilarityBlock {
    /// `[f_s, f_t, ‖d‖, d/‖d‖]` → hidden features per pair.
    pub features: Mlp,
    /// Hidden features → the similarity logit.
    pub similarity: Mlp,
    /// The maximum over targets of the hidden features → the weight logit.
    pub weight: Mlp,
}

/// IDAM's head: the GNN (when it is the embedding), the significance network and one
/// similarity block per iteration.
#[derive(Module, Debug)]
pub struct IdamHead {
    pub gnn: Option<Gnn>,
    pub significance: Mlp,
    pub blocks: Vec<SimilarityBlock>,
}

impl IdamHead {
    pub fn new(config: &IdamConfig, d: usize, norm: &NormConfig, device: &Device) -> Self {
        let h = config.hidden;
        let blocks = (0..config.iterations)
            .map(|_| SimilarityBlock {
                features: Mlp::new(&[2 * d + 4, h, h], norm, device),
                similarity: Mlp::new(&[h, h, 1], norm, device),
                weight: Mlp::new(&[h, h, 1], norm, device),
            })
            .collect();
        IdamHead {
            gnn: (config.embedding == IdamEmbedding::Gnn)
                .then(|| Gnn::new(config.gnn_layers, d, norm, device)),
            significance: Mlp::new(&[d, SIGNIFICANCE[0], SIGNIFICANCE[1], 1], norm, device),
            blocks,
        }
    }

    /// Significance per point: `[B, N, d]` → `[B, N]`.
    pub fn significance(&self, features: Tensor<3>) -> Tensor<2> {
        let [b, n, _] = features.dims();
        self.significance.forward(features).reshape([b, n])
    }
}

/// The kept points of both clouds: indices `[B, K]` into the source and the target (in
/// training from [`training_selection`], so that row `i`'s true match is column `i`).
#[derive(Clone, Debug)]
pub struct Kept {
    pub source: Tensor<2, Int>,
    pub target: Tensor<2, Int>,
}

/// The training selection of one pair (see the module docs): `kept` source indices, half of
/// them (as far as there are) points whose ground-truth position `R s + t` lies within
/// `radius` of a target point, the rest points without; each paired with its nearest target
/// point. Returns (source indices, target indices, positive flags).
pub fn training_selection(
    source: &[Vec3],
    target: &[Vec3],
    target_from_source: &crate::transform::RigidTransform,
    radius: f32,
    kept: usize,
    seed: u64,
) -> (Vec<i64>, Vec<i64>, Vec<f32>) {
    // Non-finite targets (never in generated pairs) leave every point without a neighbour.
    let index = crate::knn::KdIndex::build(target).ok();
    let nearest: Vec<(usize, f32)> = source
        .iter()
        .map(|&s| {
            index
                .as_ref()
                .and_then(|index| index.nearest(target_from_source.apply_point(s)))
                .map(|n| (n.index, n.distance()))
                .unwrap_or((0, f32::INFINITY))
        })
        .collect();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let (mut pos, mut neg): (Vec<usize>, Vec<usize>) =
        (0..source.len()).partition(|&i| nearest[i].1 < radius);
    pos.shuffle(&mut rng);
    neg.shuffle(&mut rng);
    let kept = kept.min(source.len());
    let want_pos = kept / 2;
    let take_pos = want_pos.min(pos.len()).max(kept.saturating_sub(neg.len()));
    let chosen: Vec<usize> = pos[..take_pos]
        .iter()
        .chain(&neg[..kept - take_pos])
        .copied()
        .collect();
    let targets = chosen.iter().map(|&i| nearest[i].0 as i64).collect();
    let flags = chosen
        .iter()
        .map(|&i| if nearest[i].1 < radius { 1.0 } else { 0.0 })
        .collect();
    (
        chosen.into_iter().map(|i| i as i64).collect(),
        targets,
        flags,
    )
}

/// One iteration's outputs.
#[derive(Clone, Debug)]
pub struct Iteration {
    /// Similarity logits `[B, K, K]` (rows: kept source points, columns: kept targets).
    pub logits: Tensor<3>,
    /// Weight logits `[B, K]`.
    pub weight_logits: Tensor<2>,
    /// Each row's arg-max column `[B, K]`.
    pub matched: Tensor<2, Int>,
    /// The normalised hybrid weights `[B, K]` (zero below the median).
    pub weights: Tensor<2>,
    /// This iteration's pose (detached), applied to the source as moved so far.
    pub r: Tensor<3>,
    pub t: Tensor<2>,
}

/// `x` `[B, N, C]` at `index` `[B, K]` → `[B, K, C]`.
pub fn take_rows(x: Tensor<3>, index: Tensor<2, Int>) -> Tensor<3> {
    let [b, k] = index.dims();
    let c = x.dims()[2];
    x.gather(1, index.reshape([b, k, 1]).repeat_dim(2, c))
}

/// The hybrid weights from the weight logits: sigmoid, zero below each row's median (the
/// lower median, as `torch.median`), normalised to sum 1.
pub fn hybrid_weights(logits: Tensor<2>) -> Tensor<2> {
    let [b, k] = logits.dims();
    let w = sigmoid(logits);
    let mid = (k - 1) / 2;
    let median = w.clone().sort(1).slice([0..b, mid..mid + 1]);
    let w = w.clone() * w.greater_equal(median).float();
    w.clone() / (w.sum_dim(1) + 1e-8)
}

/// IDAM's iterations on the kept points `source` / `target` `[B, K, 3]` with their
/// embeddings `[B, K, d]`.
pub fn iterate(
    head: &IdamHead,
    source: Tensor<3>,
    target: Tensor<3>,
    f_source: Tensor<3>,
    f_target: Tensor<3>,
) -> Vec<Iteration> {
    let [b, k, d] = f_source.dims();
    let pair_features = Tensor::cat(
        vec![
            f_source.unsqueeze_dim::<4>(2).repeat_dim(2, k),
            f_target.unsqueeze_dim::<4>(1).repeat_dim(1, k),
        ],
        3,
    ); // [B, K, K, 2d]
    let mut moved = source;
    let mut out = Vec::with_capacity(head.blocks.len());
    for block in &head.blocks {
        let diff = moved.clone().unsqueeze_dim::<4>(2) - target.clone().unsqueeze_dim::<4>(1);
        let dist = diff.clone().square().sum_dim(3).sqrt(); // [B, K, K, 1]
        let direction = diff / (dist.clone() + 1e-8);
        let x = Tensor::cat(vec![pair_features.clone(), dist, direction], 3);
        debug_assert_eq!(x.dims()[3], 2 * d + 4);
        let hidden = block.features.forward(x); // [B, K, K, h]
        let h = hidden.dims()[3];
        let weight_logits = block
            .weight
            .forward(hidden.clone().max_dim(2).reshape([b, k, h]))
            .reshape([b, k]);
        let logits = block
            .similarity
            .forward(hidden)
            .reshape([b, k, k])
            .clamp(-20.0, 20.0);
        let matched = logits.clone().detach().argmax(2).reshape([b, k]);
        let weights = hybrid_weights(weight_logits.clone().detach());
        let corr = take_rows(target.clone(), matched.clone());
        let (r, t) = super::procrustes::procrustes(moved.clone().detach(), corr, weights.clone());
        let (r, t) = (r.detach(), t.detach());
        moved = move_points(moved, r.clone(), t.clone());
        out.push(Iteration {
            logits,
            weight_logits,
            matched,
            weights,
            r,
            t,
        });
    }
    out
}

/// The composed pose of the iterations: `[B, 3, 3]`, `[B, 3]`.
pub fn composed_pose(
    iterations: &[Iteration],
    b: usize,
    device: &Device,
) -> (Tensor<3>, Tensor<2>) {
    compose_all(
        b,
        device,
        iterations.iter().map(|it| (it.r.clone(), it.t.clone())),
    )
}

/// Binary cross-entropy with logits, averaged: `max(x, 0) − x y + log(1 + e^{−|x|})`.
fn bce_with_logits(x: Tensor<2>, y: Tensor<2>) -> Tensor<1> {
    (relu(x.clone()) - x.clone() * y + x.abs().neg().exp().log1p()).mean()
}

/// `Σ p log p` of the softmax of `logits` along `dim`, detached: `[B, K, K]` → `[B, K]`.
fn negative_entropy(logits: Tensor<3>, dim: usize) -> Tensor<2> {
    let [b, k, _] = logits.dims();
    let log_p = log_softmax(logits.detach(), dim);
    (log_p.clone().exp() * log_p).sum_dim(dim).reshape([b, k])
}

/// IDAM's loss over its iterations (see the module docs). `positives`: `[B, K]` flags of the
/// rows whose true match is their diagonal; `significance`: the kept points' significance
/// (`[B, K]` source, `[B, K]` target).
pub fn idam_loss(
    iterations: &[Iteration],
    positives: Tensor<2>,
    significance: (Tensor<2>, Tensor<2>),
) -> Tensor<1> {
    let device = positives.device();
    let [b, k] = positives.dims();
    let eye = Tensor::<2, Int>::eye(k, &device).float().reshape([1, k, k]);
    let diagonal_index = Tensor::<1, Int>::arange(0..k as i64, &device)
        .reshape([1, k])
        .repeat_dim(0, b);
    let count = positives.clone().sum().clamp_min(1.0);
    let mut total = Tensor::<1>::zeros([1], &device);
    for (i, it) in iterations.iter().enumerate() {
        if i == 0 {
            let (s_src, s_tgt) = significance.clone();
            let rows = negative_entropy(it.logits.clone(), 2);
            let cols = negative_entropy(it.logits.clone(), 1);
            total = total + (s_src - rows).square().mean() + (s_tgt - cols).square().mean();
        }
        let log_p = log_softmax(it.logits.clone(), 2);
        let diagonal = (log_p * eye.clone()).sum_dim(2).reshape([b, k]);
        let matching = (diagonal * positives.clone()).sum().neg() / count.clone();
        let right = it.matched.clone().equal(diagonal_index.clone()).float();
        total = total + matching + bce_with_logits(it.weight_logits.clone(), right);
    }
    total
}

#[cfg(test)]
mod tests;
