//! BPNet: embed → transformer → score → Sinkhorn → select → Kabsch.

use burn::module::Module;
use burn::tensor::activation::{log_softmax, relu};
use burn::tensor::{Device, Tensor, TensorData};
use glam::Vec3;

use super::NetError;
use super::config::{BpnetConfig, Matcher, Selection};
use super::dgcnn::Dgcnn;
use super::select::{MatchProbabilities, hard_select, pose_from_matches, weighted_pose};
use super::sinkhorn::log_sinkhorn;
use super::transformer::Transformer;
use crate::transform::RigidTransform;

#[derive(Module, Debug)]
pub struct Bpnet {
    pub embed: Dgcnn,
    pub pointer: Transformer,
    /// Sizes and switches (not persisted in the record: weight files carry them in their
    /// header).
    #[module(skip)]
    pub config: BpnetConfig,
}

/// What one pair's forward pass gives after selection and Kabsch.
#[derive(Clone, Debug)]
pub struct Prediction {
    /// `target_from_source` in the clouds' frame (normalised units when fed prepared clouds).
    pub target_from_source: RigidTransform,
    /// Correspondences that went into Kabsch (hard: kept columns; weighted: source rows
    /// with positive weight).
    pub correspondences: usize,
    pub probabilities: MatchProbabilities,
}

impl Bpnet {
    /// Fresh weights (burn's default initialisers: PyTorch's for linear layers).
    pub fn new(config: &BpnetConfig, device: &Device) -> Result<Self, NetError> {
        config.validate().map_err(NetError::Config)?;
        Ok(Bpnet {
            embed: Dgcnn::new(config, device),
            pointer: Transformer::new(config, device),
            config: config.clone(),
        })
    }

    pub fn config(&self) -> &BpnetConfig {
        &self.config
    }

    /// Final per-point features: `relu(emb + Δ)` for source `[B, N, 3]` and target
    /// `[B, M, 3]` → `([B, N, d], [B, M, d])`. Batch norm sees each cloud's batch separately.
    pub fn features(&self, source: Tensor<3>, target: Tensor<3>) -> (Tensor<3>, Tensor<3>) {
        let src = self.embed.forward(source);
        let tgt = self.embed.forward(target);
        let (d_src, d_tgt) = self.pointer.forward(src.clone(), tgt.clone());
        (relu(src + d_src), relu(tgt + d_tgt))
    }

    /// `S = f_src f_tgtᵀ / √d`: `[B, N, M]`.
    pub fn scores(&self, source: Tensor<3>, target: Tensor<3>) -> Tensor<3> {
        let (src, tgt) = self.features(source, target);
        let d = src.dims()[2] as f64;
        src.matmul(tgt.swap_dims(1, 2)).div_scalar(d.sqrt())
    }

    /// Log matching probabilities: Sinkhorn `[B, N + 1, M + 1]` (bins last) or softmax
    /// `[B, N, M]`.
    pub fn forward(&self, source: Tensor<3>, target: Tensor<3>) -> Tensor<3> {
        let scores = self.scores(source, target);
        match self.config().matcher {
            Matcher::Sinkhorn => log_sinkhorn(scores, &self.config().sinkhorn),
            Matcher::Softmax => log_softmax(scores, 2),
        }
    }

    /// The input tensors of one pair, `[1, N, 3]` and `[1, M, 3]`.
    pub fn pair_tensors(
        source: &[Vec3],
        target: &[Vec3],
        device: &Device,
    ) -> (Tensor<3>, Tensor<3>) {
        let t = |p: &[Vec3]| {
            let flat: Vec<f32> = p.iter().flat_map(|v| v.to_array()).collect();
            Tensor::<3>::from_data(TensorData::new(flat, [1, p.len(), 3]), device)
        };
        (t(source), t(target))
    }

    /// Selection and Kabsch on read-back probabilities.
    pub fn finish(
        &self,
        source: &[Vec3],
        target: &[Vec3],
        values: Vec<f32>,
    ) -> Result<Prediction, NetError> {
        let config = self.config();
        let probabilities = MatchProbabilities {
            values: values.into_iter().map(f32::exp).collect(),
            n: source.len(),
            m: target.len(),
            has_bin: config.matcher == Matcher::Sinkhorn,
        };
        let (target_from_source, correspondences) = match config.selection {
            Selection::Hard => {
                let matches = hard_select(&probabilities, config.hard_threshold);
                (pose_from_matches(source, target, &matches)?, matches.len())
            }
            Selection::Weighted => {
                let used = (0..probabilities.n)
                    .filter(|&i| (0..probabilities.m).any(|j| probabilities.get(i, j) > 0.0))
                    .count();
                (weighted_pose(source, target, &probabilities)?, used)
            }
        };
        Ok(Prediction {
            target_from_source,
            correspondences,
            probabilities,
        })
    }

    fn check_input(source: &[Vec3], target: &[Vec3]) -> Result<(), NetError> {
        if source.len() < 3 || target.len() < 3 {
            return Err(NetError::TooFewPoints {
                source_points: source.len(),
                target_points: target.len(),
            });
        }
        if source.iter().chain(target).any(|p| !p.is_finite()) {
            return Err(NetError::NonFinite);
        }
        Ok(())
    }

    /// One pair on a device with synchronous readback (the CPU device).
    pub fn predict(
        &self,
        source: &[Vec3],
        target: &[Vec3],
        device: &Device,
    ) -> Result<Prediction, NetError> {
        Self::check_input(source, target)?;
        let (s, t) = Self::pair_tensors(source, target, device);
        let data = self.forward(s, t).into_data();
        let values = data
            .try_to_vec::<f32>()
            .map_err(|e| NetError::Readback(format!("{e:?}")))?;
        self.finish(source, target, values)
    }

    /// One pair with an asynchronous readback (required on WebGPU in the browser).
    pub async fn predict_async(
        &self,
        source: &[Vec3],
        target: &[Vec3],
        device: &Device,
    ) -> Result<Prediction, NetError> {
        Self::check_input(source, target)?;
        let (s, t) = Self::pair_tensors(source, target, device);
        let data = self
            .forward(s, t)
            .into_data_async()
            .await
            .map_err(|e| NetError::Readback(format!("{e:?}")))?;
        let values = data
            .try_to_vec::<f32>()
            .map_err(|e| NetError::Readback(format!("{e:?}")))?;
        self.finish(source, target, values)
    }
}
