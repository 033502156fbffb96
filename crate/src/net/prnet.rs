//! PRNet (Wang & Solomon, NeurIPS 2019) as a head on BPNet's embedding: the learned baseline
//! of the paper's Table 5 row "PRNet".
//!
//! Per iteration (3, each on the source as moved by the poses so far):
//! 1. the DGCNN + transformer features of both clouds ([`super::Bpnet::features`]);
//! 2. **keypoints**: per cloud the `K` points of largest feature norm (`K` = 2/3 of the
//!    smaller cloud: PRNet's 512 of 768), with their features;
//! 3. a **temperature** `τ ∈ [0.01, 100]` from `|mean f_src − mean f_tgt|` ([`TemperatureNet`]);
//! 4. **hard Gumbel-softmax** matching of the keypoints on `f_src f_tgtᵀ / √d`: the forward
//!    takes each row's arg-max (plus Gumbel noise while training), the gradient flows through
//!    `softmax((S + g) / τ)` (straight-through);
//! 5. Procrustes on the matched keypoints ([`super::procrustes`], uniform weights), both ways
//!    (source→target and target→source, for the cycle loss); the source is moved by the
//!    source→target pose and the poses compose, `R ← Rᵢ R`, `t ← Rᵢ t + tᵢ`.
//!
//! The loss ([`prnet_loss`]) sums over iterations, discounted by 0.9ⁱ: the pose MSE of the
//! composed pose (DCP's), 0.1 × the cycle consistency `‖R_ab R_ba − I‖² + ‖t_ab + t_ba‖²`,
//! and 0.1 × the feature disparity `mean |mean f_src − mean f_tgt|`.
//!
//! Departures from the reference (`WangYueFt/prnet` @82d466a), each for a reason stated:
//! the temperature MLP has no batch norm (with current statistics, guideline 2, a `[B, d]`
//! batch norm at inference on one pair maps every input to β) and ends in softplus, not ReLU
//! ([`TemperatureNet::forward`]); inference takes the plain
//! arg-max without Gumbel noise (the reference samples noise at test time too, so its poses
//! are random; ours are a function of the input); DGCNN's k-NN graph is the static graph on
//! xyz every network here uses (a rigid motion does not change it).

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::{relu, softmax, softplus};
use burn::tensor::{Device, Int, Tensor, TensorData};
use rand::Rng;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

/// PRNet's settings (the reference's defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrnetConfig {
    /// Keypoints per cloud as a fraction of the smaller cloud (512 of 768: 2/3).
    pub keypoint_fraction: f32,
    /// Iterations of embed → match → Procrustes (3).
    pub iterations: usize,
    /// Weight of iteration `i`'s loss: `discountⁱ` (0.9).
    pub discount: f32,
    /// Weight of the cycle-consistency loss (0.1).
    pub cycle_weight: f32,
    /// Weight of the feature-disparity loss (0.1).
    pub feature_weight: f32,
    /// Hidden width of the temperature MLP (128).
    pub temperature_hidden: usize,
}

impl Default for PrnetConfig {
    fn default() -> Self {
        PrnetConfig {
            keypoint_fraction: 2.0 / 3.0,
            iterations: 3,
            discount: 0.9,
            cycle_weight: 0.1,
            feature_weight: 0.1,
            temperature_hidden: 128,
        }
    }
}

/// The most iterations a configuration may ask for (each is a full forward pass).
pub const MAX_ITERATIONS: usize = 8;

impl PrnetConfig {
    /// Keypoints of a pair with `n` source and `m` target points (at least 3).
    pub fn keypoints(&self, n: usize, m: usize) -> usize {
        let k = (self.keypoint_fraction * n.min(m) as f32).round() as usize;
        k.clamp(3.min(n.min(m)), n.min(m))
    }

    /// Whether the settings make a network.
    pub fn is_valid(&self) -> bool {
        (1..=MAX_ITERATIONS).contains(&self.iterations)
            && self.keypoint_fraction > 0.0
            && self.keypoint_fraction <= 1.0
            && self.discount.is_finite()
            && self.discount > 0.0
            && self.cycle_weight.is_finite()
            && self.feature_weight.is_finite()
            && self.temperature_hidden > 0
    }
}

/// The temperature of the Gumbel softmax from the two clouds' mean keypoint features:
/// `d → h → h → h → 1`, ReLU after the hidden layers, softplus after the last, clamped to
/// `[0.01, 100]`.
#[derive(Module, Debug)]
pub struct TemperatureNet {
    pub layers: Vec<Linear>,
}

impl TemperatureNet {
    pub fn new(d: usize, hidden: usize, device: &Device) -> Self {
        let widths = [d, hidden, hidden, hidden, 1];
        let layers = widths
            .windows(2)
            .map(|w| LinearConfig::new(w[0], w[1]).init(device))
            .collect();
        TemperatureNet { layers }
    }

    /// `disparity`: `[B, d]` → `τ`: `[B, 1]`.
    pub fn forward(&self, disparity: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len().saturating_sub(1);
        let mut x = disparity;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            // The output through softplus, not the reference's ReLU: a ReLU output at zero
            // clamps τ to 0.01, where the softmax saturates and no gradient reaches either
            // the matches or the temperature network.
            x = if i == last { softplus(x, 1.0) } else { relu(x) };
        }
        x.clamp(0.01, 100.0)
    }
}

/// The `k` points of largest feature norm per cloud, with their features and indices.
///
/// # Shapes
/// `points`: `[B, N, 3]`, `features`: `[B, N, d]` → `([B, k, 3], [B, k, d], [B, k])`.
pub fn keypoints(
    points: Tensor<3>,
    features: Tensor<3>,
    k: usize,
) -> (Tensor<3>, Tensor<3>, Tensor<2, Int>) {
    let [b, n, d] = features.dims();
    let norm = features.clone().square().sum_dim(2).reshape([b, n]);
    let order = norm.detach().argsort_descending(1).slice([0..b, 0..k]);
    let take = |x: Tensor<3>, c: usize| {
        let index = order.clone().reshape([b, k, 1]).repeat_dim(2, c);
        x.gather(1, index)
    };
    (take(points, 3), take(features, d), order)
}

/// Hard (straight-through) matching of `from` keypoints onto `to` keypoints: each row's
/// arg-max of `(S + noise) / τ` in the forward, the gradient of the softmax in the backward.
///
/// # Shapes
/// `from_f`: `[B, K, d]`, `to_f`: `[B, K, d]`, `tau`: `[B, 1]`, `noise`: `[B, K, K]` →
/// the one-hot matches `[B, K, K]` and each row's matched index `[B, K]`.
pub fn hard_matches(
    from_f: Tensor<3>,
    to_f: Tensor<3>,
    tau: Tensor<2>,
    noise: Option<Tensor<3>>,
) -> (Tensor<3>, Tensor<2, Int>) {
    let [b, k, d] = from_f.dims();
    let kt = to_f.dims()[1];
    let mut logits = from_f
        .matmul(to_f.swap_dims(1, 2))
        .div_scalar((d as f64).sqrt());
    if let Some(g) = noise {
        logits = logits + g;
    }
    let soft = softmax(logits.clone() / tau.reshape([b, 1, 1]), 2);
    let best = logits.detach().argmax(2).reshape([b, k]);
    let hard = best.clone().one_hot::<3>(kt).float();
    (hard - soft.clone().detach() + soft, best)
}

/// One iteration's poses and its feature disparity.
#[derive(Clone, Debug)]
pub struct Iteration {
    /// Source → target: `[B, 3, 3]`, `[B, 3]` (applied to the source as moved so far).
    pub r_ab: Tensor<3>,
    pub t_ab: Tensor<2>,
    /// Target → source (the cycle loss's other half).
    pub r_ba: Tensor<3>,
    pub t_ba: Tensor<2>,
    /// `|mean f_src − mean f_tgt|` over the keypoints: `[B, d]`.
    pub disparity: Tensor<2>,
    /// Keypoint indices into the clouds (`[B, K]` each) and, per source keypoint, the index
    /// of its matched target keypoint (`[B, K]`).
    pub source_keypoints: Tensor<2, Int>,
    pub target_keypoints: Tensor<2, Int>,
    pub matched: Tensor<2, Int>,
}

/// `x' = R x + t` for every point: `[B, N, 3]`.
pub fn move_points(points: Tensor<3>, r: Tensor<3>, t: Tensor<2>) -> Tensor<3> {
    let b = points.dims()[0];
    points.matmul(r.swap_dims(1, 2)) + t.reshape([b, 1, 3])
}

/// `(R₂, t₂) ∘ (R₁, t₁)`: first 1, then 2.
pub fn compose(
    (r2, t2): (Tensor<3>, Tensor<2>),
    (r1, t1): (Tensor<3>, Tensor<2>),
) -> (Tensor<3>, Tensor<2>) {
    let b = r1.dims()[0];
    let t = r2.clone().matmul(t1.reshape([b, 3, 1])).reshape([b, 3]) + t2;
    (r2.matmul(r1), t)
}

/// The poses `steps` (each applied after the ones before it) composed into one, starting from
/// `b` identities: `[B, 3, 3]`, `[B, 3]`.
pub fn compose_all(
    b: usize,
    device: &Device,
    steps: impl IntoIterator<Item = (Tensor<3>, Tensor<2>)>,
) -> (Tensor<3>, Tensor<2>) {
    steps
        .into_iter()
        .fold(identity(b, device), |pose, step| compose(step, pose))
}

/// `b` identity rotations and zero translations.
pub fn identity(b: usize, device: &Device) -> (Tensor<3>, Tensor<2>) {
    let eye: Vec<f32> = (0..b)
        .flat_map(|_| [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])
        .collect();
    (
        Tensor::from_data(TensorData::new(eye, [b, 3, 3]), device),
        Tensor::zeros([b, 3], device),
    )
}

/// Standard Gumbel noise `−ln(−ln u)` of `shape`, a function of `seed`.
pub fn gumbel_noise(shape: [usize; 3], seed: u64, device: &Device) -> Tensor<3> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let len = shape.iter().product();
    let values: Vec<f32> = (0..len)
        .map(|_| {
            let u: f32 = rng.random_range(1e-6f32..1.0 - 1e-6);
            -(-u.ln()).ln()
        })
        .collect();
    Tensor::from_data(TensorData::new(values, shape), device)
}

/// PRNet's loss over its iterations against the ground truth `(r_gt [B, 3, 3], t_gt [B, 3])`;
/// see the module docs.
pub fn prnet_loss(
    config: &PrnetConfig,
    iterations: &[Iteration],
    r_gt: Tensor<3>,
    t_gt: Tensor<2>,
) -> Tensor<1> {
    let b = r_gt.dims()[0];
    let device = r_gt.device();
    let mut pose = identity(b, &device);
    let mut total = Tensor::<1>::zeros([1], &device);
    let mut weight = 1.0f32;
    let (eye, _) = identity(b, &device);
    for it in iterations {
        pose = compose((it.r_ab.clone(), it.t_ab.clone()), pose);
        let pose_loss = super::procrustes::pose_mse_loss(
            pose.0.clone(),
            pose.1.clone(),
            r_gt.clone(),
            t_gt.clone(),
        );
        let cycle_r = (it.r_ab.clone().matmul(it.r_ba.clone()) - eye.clone())
            .square()
            .reshape([b, 9])
            .mean_dim(1);
        let cycle_t = (it.t_ab.clone() + it.t_ba.clone()).square().mean_dim(1);
        let cycle = (cycle_r + cycle_t).mean();
        let feature = it.disparity.clone().mean();
        let step = pose_loss
            + cycle.mul_scalar(config.cycle_weight)
            + feature.mul_scalar(config.feature_weight);
        total = total + step.mul_scalar(weight);
        weight *= config.discount;
    }
    total
}

#[cfg(test)]
mod tests;
