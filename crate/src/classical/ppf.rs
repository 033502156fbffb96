//! Point-pair-feature voting: Drost et al. 2010, "Model Globally, Match Locally", with
//! improvements of Vidal et al. 2018 ("A Method for 6D Pose Estimation of Free-Form Rigid
//! Objects Using Point Pair Features on Range Data").
//!
//! - **Model** ([`PpfModel::build`], once per mesh): the model, with outward normals, is
//!   voxel-downsampled at `sampling × diameter`; every ordered pair of its points goes into a
//!   hash table keyed by the quantised feature `(‖d‖, ∠(n₁,d), ∠(n₂,d), ∠(n₁,n₂))`
//!   (distance step `distance_step × diameter`, angle step `2π / angle_bins`), with the
//!   pair's angle about the first point's normal.
//! - **Voting** ([`ppf_register`]): the scene, with normals toward the camera, is
//!   downsampled with the same step; every `reference_stride`-th scene point pairs with every
//!   scene point within the model's diameter. Each pair looks up its bin and, where a value
//!   lies within a quarter step of a bin edge, the neighbouring bin too (Vidal's neighbour
//!   voting); every model pair found votes for (model point, rotation about the normal).
//!   The accumulator's peak (its angle bins smoothed with their neighbours) gives one pose
//!   per reference point.
//! - **Clustering**: poses within `cluster_rotation_deg` and `cluster_translation ×
//!   diameter` of a better one join its cluster; clusters are ranked by their votes.
//! - **Re-scoring and refinement** (Vidal): the `candidates` best clusters are refined by
//!   point-to-plane ICP and re-scored against the observation: the fraction of the model's
//!   camera-facing points that have an observed point within `score_distance × diameter`,
//!   times the fraction of observed points explained by the model. The best score wins.
//!
//! Lengths in the options are fractions of the model's diameter, so the defaults suit any
//! object size (BOP's objects: 5–30 cm).

mod cache;
mod cluster;
mod feature;
mod model;
// Reads ../shared/data: native only.
#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests;
mod vote;

pub use cache::{MAX_CACHED_PAIRS, cached_model};
pub use feature::{LocalFrame, Quantizer, pair_feature};
pub use model::PpfModel;

use glam::Vec3;

use crate::classical::icp::{IcpOptions, IcpVariant, icp_with_index};
use crate::cloud::PointCloud;
use crate::knn::KdIndex;
use crate::prep::voxel_downsample;
use crate::registration::{RegistrationResult, best_by_score, inlier_stats, view_score};
use crate::transform::RigidTransform;

/// How the model table is built (fractions of the model's diameter).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PpfModelOptions {
    /// Sampling distance of model and scene. Default 0.05 (Drost's τ_d).
    pub sampling: f32,
    /// Distance quantisation step. Default 0.05.
    pub distance_step: f32,
    /// Angle bins over 2π (features and the rotation about the normal). Default 30 (12°).
    pub angle_bins: usize,
    /// More sampled model points than this are thinned evenly (the table holds n² pairs).
    /// Default 2,000.
    pub max_model_points: usize,
}

impl Default for PpfModelOptions {
    fn default() -> Self {
        Self {
            sampling: 0.05,
            distance_step: 0.05,
            angle_bins: 30,
            max_model_points: 2_000,
        }
    }
}

impl PpfModelOptions {
    fn validate(&self) -> Result<(), PpfError> {
        for (name, v) in [
            ("sampling", self.sampling),
            ("distance_step", self.distance_step),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                return Err(PpfError::BadOption { name, value: v });
            }
        }
        if !(4..=360).contains(&self.angle_bins) {
            return Err(PpfError::BadOption {
                name: "angle_bins",
                value: self.angle_bins as f32,
            });
        }
        if !(3..=20_000).contains(&self.max_model_points) {
            return Err(PpfError::BadOption {
                name: "max_model_points",
                value: self.max_model_points as f32,
            });
        }
        Ok(())
    }
}

/// How a scene is matched (lengths as fractions of the model's diameter).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PpfOptions {
    /// Every n-th sampled scene point is a reference point. Default 2.
    pub reference_stride: usize,
    /// Cluster thresholds. Defaults 24° (two angle bins) and 0.1.
    pub cluster_rotation_deg: f32,
    pub cluster_translation: f32,
    /// Clusters refined and re-scored. Default 8.
    pub candidates: usize,
    /// Point-to-plane ICP of each candidate: correspondence distance and iterations.
    /// Defaults 0.1 and 30; 0 iterations skips it.
    pub icp_distance: f32,
    pub icp_iterations: usize,
    /// Inlier distance of the re-scoring. Default 0.03.
    pub score_distance: f32,
    /// The camera centre in the scene's frame (default the origin: a camera-frame scene);
    /// `None`: every model point counts as visible in the refinement and the re-scoring.
    pub eye: Option<Vec3>,
}

impl Default for PpfOptions {
    fn default() -> Self {
        Self {
            reference_stride: 2,
            cluster_rotation_deg: 24.0,
            cluster_translation: 0.1,
            candidates: 8,
            icp_distance: 0.1,
            icp_iterations: 30,
            score_distance: 0.03,
            eye: Some(Vec3::ZERO),
        }
    }
}

/// Why PPF could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PpfError {
    #[error("PPF needs normals on the {0}")]
    NoNormals(&'static str),
    #[error("the {what} has {count} points; PPF needs at least 3")]
    TooFewPoints { what: &'static str, count: usize },
    #[error("the {0} has a non-finite coordinate")]
    NonFinite(&'static str),
    #[error("{0}")]
    Degenerate(&'static str),
    #[error("PPF option {name} = {value} is out of range")]
    BadOption { name: &'static str, value: f32 },
    #[error("no scene pair matched any model pair (is the scene in the model's unit?)")]
    NoVotes,
}

/// What [`ppf_register`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct PpfOutcome {
    /// The best candidate (`scene_from_model`), with inlier statistics at the ICP distance.
    pub result: RegistrationResult,
    /// Its re-scoring value in [0, 1].
    pub score: f32,
    /// Pose hypotheses (one per reference point that got votes) and their clusters.
    pub hypotheses: usize,
    pub clusters: usize,
}

/// Registers `model` to `scene` (camera frame, normals oriented toward the camera):
/// see the module docs.
pub fn ppf_register(
    model: &PpfModel,
    scene: &PointCloud,
    opts: &PpfOptions,
) -> Result<PpfOutcome, PpfError> {
    validate(opts)?;
    if scene.normals.is_none() {
        return Err(PpfError::NoNormals("scene"));
    }
    if scene.len() < 3 {
        return Err(PpfError::TooFewPoints {
            what: "scene",
            count: scene.len(),
        });
    }
    let d = model.diameter;
    let step = model.options.sampling * d;
    let mut sampled = voxel_downsample(scene, step).map_err(|_| PpfError::NonFinite("scene"))?;
    if let Some(n) = sampled.normals.as_mut() {
        n.iter_mut().for_each(|v| *v = v.normalize_or(Vec3::Z));
    }
    let hypotheses = vote::vote(model, &sampled, opts.reference_stride);
    if hypotheses.is_empty() {
        return Err(PpfError::NoVotes);
    }
    let n_hyp = hypotheses.len();
    let clusters = cluster::cluster(
        hypotheses,
        opts.cluster_rotation_deg.to_radians(),
        opts.cluster_translation * d,
    );
    let scene_index = KdIndex::build(&scene.points).map_err(|_| PpfError::NonFinite("scene"))?;
    let eps = opts.score_distance * d;
    let scored = clusters.iter().take(opts.candidates.max(1)).map(|c| {
        let pose = refine(model, scene, &scene_index, &c.pose, opts);
        let s = view_score(
            &model.dense,
            &model.dense_index,
            scene,
            &scene_index,
            &pose,
            eps,
            opts.eye,
        );
        (s, pose)
    });
    let (_, score, pose) = best_by_score(scored).ok_or(PpfError::NoVotes)?;
    let stats = inlier_stats(
        &model.dense.points,
        &scene_index,
        &pose,
        opts.icp_distance * d,
    );
    Ok(PpfOutcome {
        result: RegistrationResult::from_transform(pose, stats, true, n_hyp),
        score,
        hypotheses: n_hyp,
        clusters: clusters.len(),
    })
}

/// Point-to-plane ICP of the model's camera-facing points (under the current pose; ICP
/// of the whole model onto one side of it drifts): at `icp_distance`, then again from
/// there at `score_distance`.
fn refine(
    model: &PpfModel,
    scene: &PointCloud,
    scene_index: &KdIndex,
    start: &RigidTransform,
    opts: &PpfOptions,
) -> RigidTransform {
    let mut pose = *start;
    if opts.icp_iterations == 0 {
        return pose;
    }
    for distance in [opts.icp_distance, opts.score_distance] {
        let facing = model.dense.facing_camera(&pose, opts.eye);
        if facing.len() < 3 {
            break;
        }
        let o = IcpOptions {
            variant: IcpVariant::PointToPlane,
            max_iterations: opts.icp_iterations,
            ..IcpOptions::new(distance * model.diameter)
        };
        if let Ok(r) = icp_with_index(&facing, scene, scene_index, &pose, &o) {
            pose = r.target_from_source;
        }
    }
    pose
}

fn validate(o: &PpfOptions) -> Result<(), PpfError> {
    for (name, v) in [
        ("cluster_rotation_deg", o.cluster_rotation_deg),
        ("cluster_translation", o.cluster_translation),
        ("icp_distance", o.icp_distance),
        ("score_distance", o.score_distance),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(PpfError::BadOption { name, value: v });
        }
    }
    if o.reference_stride == 0 {
        return Err(PpfError::BadOption {
            name: "reference_stride",
            value: 0.0,
        });
    }
    Ok(())
}
