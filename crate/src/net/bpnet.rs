//! BPNet: embed → transformer → score → Sinkhorn → select → Kabsch.

use burn::module::Module;
use burn::tensor::activation::{log_softmax, relu};
use burn::tensor::{Device, Int, Tensor, TensorData};
use glam::Vec3;

use super::NetError;
use super::config::EdgeFeatures;
use super::config::{BpnetConfig, Matcher, Selection};
use super::dgcnn::{Dgcnn, graph_tensors};
use super::select::{
    MatchProbabilities, candidate_matches, hard_select_at_least, pose_from_matches,
    ransac_hypotheses, weighted_pose,
};
use super::sinkhorn::{log_sinkhorn, log_sinkhorn_host, log_softmax_host};
use super::vector;

/// Hard selection falls back to the most confident columns below this many matches.
pub const MIN_MATCHES: usize = 16;

/// Held while a network's parameters are drawn ([`BpnetConfig::init`], [`Bpnet::seeded`]).
static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Pose hypotheses of RANSAC selection, the first included ([`Prediction::alternatives`]).
pub const HYPOTHESES: usize = 8;

/// Identity rotation, source centroid onto target centroid.
fn centroid_alignment(source: &[Vec3], target: &[Vec3]) -> RigidTransform {
    let mean = |p: &[Vec3]| p.iter().copied().sum::<Vec3>() / p.len().max(1) as f32;
    RigidTransform::from_translation(mean(target) - mean(source))
}
use super::idam::{self, IdamHead};
use super::prnet::{self, Iteration, TemperatureNet};
use super::transformer::Transformer;
use crate::transform::RigidTransform;

#[derive(Module, Debug)]
pub struct Bpnet {
    /// DGCNN; `None` only for IDAM(GNN), whose head carries its own embedding.
    pub embed: Option<Dgcnn>,
    /// The transformer; `None` for IDAM (its head matches the embeddings directly).
    pub pointer: Option<Transformer>,
    /// PRNet's temperature network (`config.prnet` set, [`super::prnet`]); `None` otherwise,
    /// so BPNet's and DCP's records are unchanged.
    pub temperature: Option<TemperatureNet>,
    /// IDAM's head (`config.idam` set, [`super::idam`]); `None` otherwise.
    pub idam: Option<IdamHead>,
    /// Sizes and switches (not persisted in the record: weight files carry them in their
    /// header).
    #[module(skip)]
    pub config: BpnetConfig,
}

/// IDAM's forward ([`Bpnet::idam_forward`]).
#[derive(Clone, Debug)]
pub struct IdamOutput {
    pub iterations: Vec<idam::Iteration>,
    pub kept: idam::Kept,
    /// The kept points' significance: `[B, K]` source, `[B, K]` target.
    pub significance: (Tensor<2>, Tensor<2>),
}

/// The network's input: a batch of source and target clouds with their static k-NN graphs
/// (computed on the host, so no device readback is needed).
#[derive(Clone, Debug)]
pub struct NetInput {
    /// `[B, N, 3]`
    pub source: Tensor<3>,
    /// `[B, M, 3]`
    pub target: Tensor<3>,
    /// `[B, N, k]`
    pub source_graph: Tensor<3, Int>,
    /// `[B, M, k]`
    pub target_graph: Tensor<3, Int>,
    /// Precomputed first-layer edge features `[B, N, k, C]` / `[B, M, k, C]` for
    /// [`EdgeFeatures::Invariant`]; `None` for the reference's xyz edges.
    pub source_edges: Option<Tensor<4>>,
    pub target_edges: Option<Tensor<4>>,
}

impl NetInput {
    /// Clouds of equal sizes (all sources `N` points, all targets `M`), flattened xyz, with
    /// their k-NN graphs and the edge features `edges` asks for.
    pub fn from_flat(
        source: &[f32],
        target: &[f32],
        batch: usize,
        k: usize,
        edges: EdgeFeatures,
        device: &Device,
    ) -> Self {
        let (n, m) = (
            source.len() / 3 / batch.max(1),
            target.len() / 3 / batch.max(1),
        );
        let clouds = |flat: &[f32], len: usize| -> Vec<Vec<Vec3>> {
            flat.chunks_exact(3 * len.max(1))
                .map(|c| {
                    c.chunks_exact(3)
                        .map(|p| Vec3::new(p[0], p[1], p[2]))
                        .collect()
                })
                .collect()
        };
        let (sc, tc) = (clouds(source, n), clouds(target, m));
        let graph = |c: &[Vec<Vec3>], len: usize| {
            let refs: Vec<&[Vec3]> = c.iter().map(|v| v.as_slice()).collect();
            graph_tensors(&refs, k.min(len.max(1)), edges, device)
        };
        let (source_graph, source_edges) = graph(&sc, n);
        let (target_graph, target_edges) = graph(&tc, m);
        NetInput {
            source: Tensor::from_data(TensorData::new(source.to_vec(), [batch, n, 3]), device),
            target: Tensor::from_data(TensorData::new(target.to_vec(), [batch, m, 3]), device),
            source_graph,
            target_graph,
            source_edges,
            target_edges,
        }
    }

    /// One pair.
    pub fn pair(
        source: &[Vec3],
        target: &[Vec3],
        k: usize,
        edges: EdgeFeatures,
        device: &Device,
    ) -> Self {
        let flat = |p: &[Vec3]| -> Vec<f32> { p.iter().flat_map(|v| v.to_array()).collect() };
        Self::from_flat(&flat(source), &flat(target), 1, k, edges, device)
    }
}

/// The matches a pose hypothesis came from ([`Prediction::alternative_support`]).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Support {
    /// Correspondences that went into the pose (RANSAC's inlier count).
    pub correspondences: usize,
    /// (source index, target index) into the fed clouds, as [`Prediction::matches`].
    pub matches: Vec<(u32, u32)>,
}

/// What one pair's forward pass gives after selection and Kabsch.
#[derive(Clone, Debug)]
pub struct Prediction {
    /// `target_from_source` in the clouds' frame (normalised units when fed prepared clouds).
    pub target_from_source: RigidTransform,
    /// Correspondences that went into Kabsch (hard: kept columns; weighted: source rows
    /// with positive weight).
    pub correspondences: usize,
    /// Hard selection kept fewer than [`MIN_MATCHES`] columns above its threshold, so the
    /// pose comes from the most confident columns instead (see
    /// [`super::select::hard_select_at_least`]): treat it as a rough initial guess.
    pub low_confidence: bool,
    /// The matches the pose came from, as (source index, target index) into the fed clouds:
    /// hard selection's kept columns, RANSAC's inlier candidates; empty for weighted
    /// selection (every row contributes) and for the centroid fallback.
    pub matches: Vec<(u32, u32)>,
    /// Further pose hypotheses (`target_from_source`, same frame), most inliers first: with
    /// RANSAC selection, the sequential RANSAC poses on the candidates the pose above does
    /// not explain (up to [`HYPOTHESES`] in all, each with at least [`MIN_MATCHES`]
    /// inliers, [`super::select::ransac_hypotheses`]); empty for the other selections.
    pub alternatives: Vec<RigidTransform>,
    /// What each of [`Prediction::alternatives`] came from, in the same order: the
    /// candidates it explains among those the poses before it leave (the set sequential
    /// RANSAC fitted it on), and RANSAC's inlier count for it.
    pub alternative_support: Vec<Support>,
    pub probabilities: MatchProbabilities,
}

impl Bpnet {
    /// Fresh weights ([`BpnetConfig::init`]), drawn while no other network in this process
    /// is being initialised (the device's random stream is shared by every thread).
    pub(super) fn init(config: &BpnetConfig, device: &Device) -> Result<Self, NetError> {
        let _one_at_a_time = INIT.lock().unwrap_or_else(|e| e.into_inner());
        Self::build(config, device)
    }

    /// Fresh weights that are a function of `seed` alone: the device's stream is seeded and
    /// drawn from while no other network in this process is being initialised (the stream is
    /// per device, shared by every thread).
    pub fn seeded(config: &BpnetConfig, device: &Device, seed: u64) -> Result<Self, NetError> {
        let _one_at_a_time = INIT.lock().unwrap_or_else(|e| e.into_inner());
        device.seed(seed);
        Self::build(config, device)
    }

    fn build(config: &BpnetConfig, device: &Device) -> Result<Self, NetError> {
        config.validate()?;
        Ok(Bpnet {
            embed: config.has_dgcnn().then(|| config.dgcnn().init(device)),
            pointer: config
                .has_transformer()
                .then(|| config.transformer().init(device)),
            temperature: config
                .prnet
                .map(|p| TemperatureNet::new(config.emb_dims, p.temperature_hidden, device)),
            idam: config
                .idam
                .map(|c| IdamHead::new(&c, config.emb_dims, &config.norm(), device)),
            config: config.clone(),
        })
    }

    pub fn config(&self) -> &BpnetConfig {
        &self.config
    }

    /// The network as the paper reads, to the log matching probabilities (the tensor version
    /// training differentiates; inference reads [`Bpnet::scores`] back and runs
    /// [`Bpnet::log_probabilities`] on the host):
    /// DGCNN embedding → transformer → score map → Sinkhorn with an outlier bin (guideline 4;
    /// batch norm with current statistics throughout, guideline 2).
    ///
    /// # Shapes
    /// - `input`: source `[B, N, 3]`, target `[B, M, 3]` (normalised, guideline 1; voxelised
    ///   with one voxel and `N > M`, guideline 5) with their k-NN graphs `[B, N, k]`, `[B, M, k]`
    /// - output: Sinkhorn `[B, N + 1, M + 1]` (the bins last) or softmax `[B, N, M]`
    pub fn forward(&self, input: NetInput) -> Tensor<3> {
        let scores = self.scores(input);
        match self.config().matcher {
            Matcher::Sinkhorn => log_sinkhorn(scores, &self.config().sinkhorn),
            Matcher::Softmax => log_softmax(scores, 2),
        }
    }

    /// The score map `S = f_src f_tgtᵀ / √d` of the final features ([`Bpnet::features`]).
    ///
    /// # Shapes
    /// `input` as [`Bpnet::forward`] → `[B, N, M]`.
    pub fn scores(&self, input: NetInput) -> Tensor<3> {
        let (src, tgt) = self.features(input);
        let d = src.dims()[2] as f64;
        src.matmul(tgt.swap_dims(1, 2)).div_scalar(d.sqrt())
    }

    /// Final per-point features `relu(emb + Δ)`: the DGCNN embedding of each cloud (batch
    /// norm sees each cloud's batch separately, as the reference, which embeds them in two
    /// calls) plus the transformer's residual of each cloud decoded against the other.
    ///
    /// # Shapes
    /// `input` as [`Bpnet::forward`] → `([B, N, d], [B, M, d])`.
    pub fn features(&self, input: NetInput) -> (Tensor<3>, Tensor<3>) {
        let (src, tgt) = self.embeddings(input);
        match &self.pointer {
            Some(pointer) => {
                let (d_src, d_tgt) = pointer.forward(src.clone(), tgt.clone());
                (relu(src + d_src), relu(tgt + d_tgt))
            }
            None => (src, tgt),
        }
    }

    /// The per-point embeddings before the transformer: DGCNN's, or IDAM's GNN's.
    ///
    /// # Shapes
    /// `input` as [`Bpnet::forward`] → `([B, N, d], [B, M, d])`.
    pub fn embeddings(&self, input: NetInput) -> (Tensor<3>, Tensor<3>) {
        if let Some(c) = self.config().idam
            && c.embedding == idam::IdamEmbedding::Fpfh
        {
            return (
                idam::fpfh_embedding(input.source, c.fpfh_radius),
                idam::fpfh_embedding(input.target, c.fpfh_radius),
            );
        }
        let gnn = self.idam.as_ref().and_then(|h| h.gnn.as_ref());
        match (gnn, &self.embed) {
            (Some(gnn), _) => (
                gnn.forward(input.source, input.source_graph),
                gnn.forward(input.target, input.target_graph),
            ),
            (None, Some(embed)) => (
                embed.forward(input.source, input.source_graph, input.source_edges),
                embed.forward(input.target, input.target_graph, input.target_edges),
            ),
            // `BpnetConfig::validate` gives every other network DGCNN or IDAM's GNN.
            (None, None) => unreachable!("a network without an embedding"),
        }
    }

    /// Reads one parameter back, so that every lazy operation before it has run (timing).
    pub fn sync(&self) {
        if let Some(embed) = &self.embed {
            let _ = embed.norm5.gamma.val().into_data();
        } else if let Some(head) = &self.idam {
            let _ = head.significance.layers[0].weight.val().into_data();
        }
    }

    /// The log matching probabilities of one pair from its read-back score map (`n × m`,
    /// [`Bpnet::scores`]): Sinkhorn or the row softmax on the host, with vectorised
    /// exponentials — what inference runs on every device; `forward` is the tensor version
    /// training differentiates.
    pub fn log_probabilities(&self, scores: &[f32], n: usize, m: usize) -> Vec<f32> {
        match self.config().matcher {
            Matcher::Sinkhorn => log_sinkhorn_host(scores, n, m, &self.config().sinkhorn),
            Matcher::Softmax => log_softmax_host(scores, n, m),
        }
    }

    /// The input of one pair with this network's `k`.
    pub fn pair_input(&self, source: &[Vec3], target: &[Vec3], device: &Device) -> NetInput {
        let c = self.config();
        NetInput::pair(source, target, c.k, c.edge_features, device)
    }

    /// Selection and Kabsch on the log probabilities ([`Bpnet::log_probabilities`]).
    pub fn finish(
        &self,
        source: &[Vec3],
        target: &[Vec3],
        mut values: Vec<f32>,
    ) -> Result<Prediction, NetError> {
        let config = self.config();
        vector::exp_in_place(&mut values);
        let probabilities = MatchProbabilities {
            values,
            n: source.len(),
            m: target.len(),
            has_bin: config.matcher == Matcher::Sinkhorn,
        };
        let mut low_confidence = false;
        let mut kept: Vec<(u32, u32)> = Vec::new();
        let mut alternatives = Vec::new();
        let mut alternative_support = Vec::new();
        let (target_from_source, correspondences) = match config.selection {
            Selection::Hard => {
                let (matches, fallback) =
                    hard_select_at_least(&probabilities, config.hard_threshold, MIN_MATCHES);
                low_confidence = fallback;
                match pose_from_matches(source, target, &matches) {
                    Ok(pose) => {
                        kept = matches
                            .iter()
                            .map(|m| (m.source as u32, m.target as u32))
                            .collect();
                        (pose, matches.len())
                    }
                    // An uninformative map (e.g. untrained weights): the centroid alignment,
                    // flagged, so a refinement can still start from it.
                    Err(_) if fallback => (centroid_alignment(source, target), 0),
                    Err(e) => return Err(e.into()),
                }
            }
            Selection::Ransac => {
                let candidates = candidate_matches(&probabilities, 2);
                let inlier = 1.5 * config.input.voxel_size;
                let hypotheses = ransac_hypotheses(
                    source,
                    target,
                    &candidates,
                    inlier,
                    0,
                    HYPOTHESES,
                    MIN_MATCHES,
                );
                match hypotheses.as_deref() {
                    Ok([(pose, inliers), rest @ ..]) => {
                        let (pose, inliers) = (*pose, *inliers);
                        // Each pose's matches: the candidates it explains among those the
                        // poses before it leave, as sequential RANSAC split them.
                        let mut left = candidates.clone();
                        let mut take = |pose: &RigidTransform| -> Vec<(u32, u32)> {
                            let (mine, rest): (Vec<_>, Vec<_>) =
                                std::mem::take(&mut left).into_iter().partition(|m| {
                                    (pose.apply_point(source[m.source]) - target[m.target]).length()
                                        <= inlier
                                });
                            left = rest;
                            mine.iter()
                                .map(|m| (m.source as u32, m.target as u32))
                                .collect()
                        };
                        kept = take(&pose);
                        alternatives = rest.iter().map(|(pose, _)| *pose).collect();
                        alternative_support = rest
                            .iter()
                            .map(|(pose, inliers)| Support {
                                correspondences: *inliers,
                                matches: take(pose),
                            })
                            .collect();
                        low_confidence = inliers < MIN_MATCHES;
                        (pose, inliers)
                    }
                    Ok([]) | Err(_) => {
                        low_confidence = true;
                        (centroid_alignment(source, target), 0)
                    }
                }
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
            low_confidence,
            matches: kept,
            alternatives,
            alternative_support,
            probabilities,
        })
    }

    /// PRNet's iterations ([`super::prnet`]) on `input`, the source moved by each pose in
    /// turn; Gumbel noise drawn from `noise_seed` (training) or none (inference). Empty when
    /// the network has no PRNet head.
    pub fn prnet_iterations(&self, input: NetInput, noise_seed: Option<u64>) -> Vec<Iteration> {
        let (Some(cfg), Some(temperature)) = (self.config().prnet, self.temperature.as_ref())
        else {
            return Vec::new();
        };
        let [b, n, _] = input.source.dims();
        let m = input.target.dims()[1];
        let k = cfg.keypoints(n, m);
        let device = input.source.device();
        let mut source = input.source.clone();
        let mut out = Vec::with_capacity(cfg.iterations);
        for i in 0..cfg.iterations {
            let step = NetInput {
                source: source.clone(),
                ..input.clone()
            };
            let (fs, ft) = self.features(step);
            let d = fs.dims()[2];
            let (ps, fsk, source_keypoints) = prnet::keypoints(source.clone(), fs, k);
            let (pt, ftk, target_keypoints) = prnet::keypoints(input.target.clone(), ft, k);
            let disparity = (fsk.clone().mean_dim(1) - ftk.clone().mean_dim(1))
                .abs()
                .reshape([b, d]);
            let tau = temperature.forward(disparity.clone());
            let noise = |j: u64| {
                noise_seed.map(|s| {
                    let seed = s ^ (2 * i as u64 + j + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                    prnet::gumbel_noise([b, k, k], seed, &device)
                })
            };
            let (ab, matched) =
                prnet::hard_matches(fsk.clone(), ftk.clone(), tau.clone(), noise(0));
            let (ba, _) = prnet::hard_matches(ftk, fsk, tau, noise(1));
            let ones = Tensor::<2>::ones([b, k], &device);
            let (r_ab, t_ab) =
                super::procrustes::procrustes(ps.clone(), ab.matmul(pt.clone()), ones.clone());
            let (r_ba, t_ba) = super::procrustes::procrustes(pt, ba.matmul(ps), ones);
            source = prnet::move_points(source, r_ab.clone(), t_ab.clone());
            out.push(Iteration {
                r_ab,
                t_ab,
                r_ba,
                t_ba,
                disparity,
                source_keypoints,
                target_keypoints,
                matched,
            });
        }
        out
    }

    /// IDAM's forward ([`super::idam`]) on `input`: the embeddings, the significance, the
    /// kept points (`kept` from [`super::idam::training_selection`] in training, else the
    /// most significant of each cloud) and the iterations. `None` without IDAM's head.
    pub fn idam_forward(&self, input: NetInput, kept: Option<idam::Kept>) -> Option<IdamOutput> {
        let (Some(cfg), Some(head)) = (self.config().idam, self.idam.as_ref()) else {
            return None;
        };
        let [b, n, _] = input.source.dims();
        let m = input.target.dims()[1];
        let (source, target) = (input.source.clone(), input.target.clone());
        let (fs, ft) = self.embeddings(input);
        let (sig_s, sig_t) = (head.significance(fs.clone()), head.significance(ft.clone()));
        let kept = kept.unwrap_or_else(|| {
            let k = cfg.kept(n, m);
            idam::Kept {
                source: sig_s.clone().detach().argtopk(k, 1).reshape([b, k]),
                target: sig_t.clone().detach().argtopk(k, 1).reshape([b, k]),
            }
        });
        let significance = (
            sig_s.gather(1, kept.source.clone()),
            sig_t.gather(1, kept.target.clone()),
        );
        let iterations = idam::iterate(
            head,
            idam::take_rows(source, kept.source.clone()),
            idam::take_rows(target, kept.target.clone()),
            idam::take_rows(fs, kept.source.clone()),
            idam::take_rows(ft, kept.target.clone()),
        );
        Some(IdamOutput {
            iterations,
            kept,
            significance,
        })
    }

    /// One pair's IDAM result packed for a single readback: the composed `R` (9, row-major)
    /// and `t` (3), then per kept source point its index, its matched target index and its
    /// final weight (`K` each): `[1, 12 + 3K]`.
    fn idam_packed(&self, input: NetInput) -> Tensor<2> {
        let device = input.source.device();
        let Some(out) = self.idam_forward(input, None) else {
            return Tensor::zeros([1, 0], &device);
        };
        let (r, t) = idam::composed_pose(&out.iterations, 1, &device);
        let mut parts = vec![r.reshape([1, 9]), t];
        if let Some(last) = out.iterations.last() {
            let targets = out.kept.target.clone().gather(1, last.matched.clone());
            parts.push(out.kept.source.clone().float());
            parts.push(targets.float());
            parts.push(last.weights.clone());
        }
        Tensor::cat(parts, 1)
    }

    /// One pair's PRNet result packed for a single readback: the composed `R` (9, row-major)
    /// and `t` (3), then the last iteration's source keypoint indices and their matched
    /// target indices (`K` each): `[1, 12 + 2K]`.
    fn prnet_packed(&self, input: NetInput) -> Tensor<2> {
        let device = input.source.device();
        let iterations = self.prnet_iterations(input, None);
        let steps = iterations
            .iter()
            .map(|it| (it.r_ab.clone(), it.t_ab.clone()));
        let pose = prnet::compose_all(1, &device, steps);
        let mut parts = vec![pose.0.reshape([1, 9]), pose.1];
        if let Some(last) = iterations.last() {
            let targets = last
                .target_keypoints
                .clone()
                .gather(1, last.matched.clone());
            parts.push(last.source_keypoints.clone().float());
            parts.push(targets.float());
        }
        Tensor::cat(parts, 1)
    }

    /// The prediction from [`Bpnet::prnet_packed`]'s or [`Bpnet::idam_packed`]'s values
    /// (`columns`: 2 index columns, or 3 with IDAM's weights, whose zero rows are dropped).
    fn finish_packed(
        &self,
        source: &[Vec3],
        target: &[Vec3],
        packed: &[f32],
        columns: usize,
    ) -> Result<Prediction, NetError> {
        let bad = || NetError::Readback(format!("a pose result of {} values", packed.len()));
        if packed.len() < 12 || (packed.len() - 12) % columns != 0 {
            return Err(bad());
        }
        // Row-major `R`: the columns of its transpose.
        let r = glam::Mat3::from_cols_slice(&packed[..9]).transpose();
        let t = Vec3::from_slice(&packed[9..12]);
        if !(r.is_finite() && t.is_finite()) {
            return Err(NetError::NonFinite);
        }
        let k = (packed.len() - 12) / columns;
        let matches: Vec<(u32, u32)> = (0..k)
            .filter(|&i| columns < 3 || packed[12 + 2 * k + i] > 0.0)
            .map(|i| (packed[12 + i] as u32, packed[12 + k + i] as u32))
            .filter(|&(i, j)| (i as usize) < source.len() && (j as usize) < target.len())
            .collect();
        let pose = RigidTransform::new(r, t);
        Ok(Prediction {
            target_from_source: pose,
            correspondences: matches.len(),
            low_confidence: matches.len() < MIN_MATCHES,
            matches,
            alternatives: Vec::new(),
            alternative_support: Vec::new(),
            probabilities: MatchProbabilities {
                values: Vec::new(),
                n: 0,
                m: 0,
                has_bin: false,
            },
        })
    }

    /// PRNet's or IDAM's packed result with its index columns; `None` for the score-map
    /// networks (BPNet, DCP).
    fn packed_head(
        &self,
        source: &[Vec3],
        target: &[Vec3],
        device: &Device,
    ) -> Option<(Tensor<2>, usize)> {
        let c = self.config();
        if c.prnet.is_some() {
            Some((
                self.prnet_packed(self.pair_input(source, target, device)),
                2,
            ))
        } else if c.idam.is_some() {
            Some((self.idam_packed(self.pair_input(source, target, device)), 3))
        } else {
            None
        }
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
        if let Some((packed, columns)) = self.packed_head(source, target, device) {
            let packed = packed
                .into_data()
                .try_to_vec::<f32>()
                .map_err(|e| NetError::Readback(format!("{e:?}")))?;
            return self.finish_packed(source, target, &packed, columns);
        }
        let scores = self
            .scores(self.pair_input(source, target, device))
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| NetError::Readback(format!("{e:?}")))?;
        let values = self.log_probabilities(&scores, source.len(), target.len());
        self.finish(source, target, values)
    }

    /// Whether this network can run on `device` without a synchronous readback (which traps
    /// on WebGPU in a browser): IDAM(FPFH) computes its embedding on the host, so it needs the
    /// CPU device.
    pub fn check_async_device(&self, device: &Device) -> Result<(), NetError> {
        if self
            .config()
            .idam
            .is_some_and(|c| c.embedding == idam::IdamEmbedding::Fpfh)
            && *device != super::cpu()
        {
            return Err(NetError::CpuOnly(
                "IDAM(FPFH) (FPFH is computed on the host)",
            ));
        }
        Ok(())
    }

    /// One pair with an asynchronous readback (required on WebGPU in the browser).
    pub async fn predict_async(
        &self,
        source: &[Vec3],
        target: &[Vec3],
        device: &Device,
    ) -> Result<Prediction, NetError> {
        Self::check_input(source, target)?;
        self.check_async_device(device)?;
        if let Some((packed, columns)) = self.packed_head(source, target, device) {
            let packed = super::read_f32(packed).await.map_err(NetError::Readback)?;
            return self.finish_packed(source, target, &packed, columns);
        }
        let scores = super::read_f32(self.scores(self.pair_input(source, target, device)))
            .await
            .map_err(NetError::Readback)?;
        let values = self.log_probabilities(&scores, source.len(), target.len());
        self.finish(source, target, values)
    }
}
