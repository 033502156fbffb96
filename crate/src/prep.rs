//! Preparation of source and target clouds (guidelines 1 and 5 of the paper), crops and
//! normals.
//!
//! - [`normalise`]: guideline 1 — the model is fitted into `[-1, 1]³`, the observation is
//!   centred on its own mean and scaled with the *model's* scale; poses found between the
//!   normalised clouds map back to `camera_from_model` in original units.
//! - [`voxel`]: guideline 5 — one voxel grid size for both clouds.
//! - [`subsample`]: random subsets of a fixed size (with padding), farthest-point sampling.
//! - [`crop`]: PRNet-style (k nearest to a far viewpoint) and RPM-Net-style (half-space)
//!   partial crops for synthetic training pairs.
//! - [`normals`]: PCA normals oriented toward a viewpoint.
//! - [`orient`]: consistent outward normals for a cloud seen from no single viewpoint.
//!
//! [`prepare_pair`] ([`pipeline`]) chains normalisation, voxelisation and subsampling the way the official
//! code (`Dangzheng/MatchNorm_release`, `utils/utils.py::voxelization`) does.

/// The most draws of the network input one registration may ask for
/// ([`PrepareConfig::draws`]; the CLI's `--draws` and the npm package's `draws`): each is a
/// network pass and a round of hypothesis refinements.
pub const MAX_DRAWS: usize = 16;

pub mod crop;
pub mod normalise;
pub mod normals;
pub mod orient;
pub mod pipeline;
pub mod subsample;
pub mod voxel;

pub use crop::{partial_crop_knn, partial_crop_knn_from, plane_crop, plane_crop_with_normal};
pub use normalise::{
    Normalisation, PairNormalisation, normalise_mesh, normalise_model, normalise_target,
};
pub use normals::estimate_normals;
pub use orient::orient_consistently;
pub use pipeline::{
    Downsampled, PrepAblation, PrepareConfig, PreparedPair, downsample_pair, prepare_pair,
};
pub use subsample::{farthest_point_sample, random_subsample, subsample_exact};
pub use voxel::voxel_downsample;

use crate::knn::KnnError;

/// Why a preparation step cannot run on its input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PrepError {
    #[error("{what} is empty")]
    Empty { what: &'static str },
    #[error("{what} has zero extent: all points coincide, no scale can be derived")]
    ZeroExtent { what: &'static str },
    #[error("point {index} has a non-finite coordinate")]
    NonFinite { index: usize },
    #[error("voxel size must be finite and positive, got {0}")]
    BadVoxelSize(f32),
    #[error("keep ratio must be in (0, 1], got {0}")]
    BadKeepRatio(f32),
    #[error("need at least {needed} points, got {got}")]
    TooFewPoints { needed: usize, got: usize },
    #[error("neighbourhood size k = {k} is too small (need at least {min})")]
    BadNeighbourCount { k: usize, min: usize },
    #[error("direction {0:?} is zero or non-finite")]
    BadDirection([f32; 3]),
    #[error("the cloud has no normals to orient")]
    NoNormals,
    #[error(transparent)]
    Knn(#[from] KnnError),
}

/// Returns the index of the first non-finite point, as an error.
pub(crate) fn check_finite(points: &[glam::Vec3]) -> Result<(), PrepError> {
    match points.iter().position(|p| !p.is_finite()) {
        Some(index) => Err(PrepError::NonFinite { index }),
        None => Ok(()),
    }
}
