//! The training pair and the guideline-5 preparation of both clouds to fixed sizes.

use super::assign::Assignment;
use crate::cloud::PointCloud;
use crate::prep::{PairNormalisation, PrepError};
use crate::render::DepthMap;
use crate::transform::RigidTransform;

/// One source/target pair with its ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingPair {
    /// `N` model points in the normalised model frame (with normals when known).
    pub source: PointCloud,
    /// `M` observed points in the normalised target frame (with normals when known).
    pub target: PointCloud,
    /// The true pose between the two clouds: `target ≈ R · source + t`, normalised units (the
    /// shared unit: with [`crate::prep::PrepAblation::shared_scale`] off the target is then
    /// scaled by its own extent — `normalisation` and this pose stay those of the shared unit
    /// — and no rigid pose maps one cloud onto the other).
    pub target_from_source: RigidTransform,
    /// Ground-truth matches and outliers ([`super::assign`]).
    pub assignment: Assignment,
    /// Maps `target_from_source` back to [`Self::camera_from_model`]
    /// ([`PairNormalisation::to_original`]).
    pub normalisation: PairNormalisation,
    /// The pose in the scene: (normalised) model → camera for rendered pairs; equal to
    /// `target_from_source` for the ModelNet protocol.
    pub camera_from_model: RigidTransform,
    /// Source / target points after voxelisation, before the fixed-size draw (for ModelNet:
    /// the points before the partial crop / after it).
    pub source_voxels: usize,
    pub target_voxels: usize,
    /// The voxel size used (normalised units; 0 when not voxelised).
    pub voxel_size: f32,
    /// Where the camera is in the target's (normalised) frame; unknown for ModelNet's crops.
    pub viewpoint: crate::camera::Viewpoint,
    /// The rendered depth map, when the generator keeps it (`PairConfig::keep_depth`).
    pub depth: Option<DepthMap>,
}

/// Output of [`prepare_fixed`].
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Fixed {
    pub source: PointCloud,
    pub target: PointCloud,
    pub source_voxels: usize,
    pub target_voxels: usize,
    pub voxel_size: f32,
}

/// Sizes and the voxel of [`prepare_fixed`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct FixedSizes {
    pub voxel_size: f32,
    pub num_source: usize,
    pub num_target: usize,
}

/// The chain of [`crate::prep::prepare_pair`] with a given normalisation, also reporting the
/// voxel counts: normalise both clouds with `prep`, voxelise both with one voxel size
/// (halved for both when the source has at most `num_source` voxels), draw `num_source`
/// source voxels and `num_target` target voxels (from the un-voxelised target when it has
/// fewer voxels), padding by resampling where short. `seeds` drive the two draws.
pub(crate) fn prepare_fixed(
    model: &PointCloud,
    target: &PointCloud,
    prep: &PairNormalisation,
    sizes: FixedSizes,
    seeds: (u64, u64),
    voxelise: bool,
) -> Result<Fixed, PrepError> {
    let (model, target) = (prep.model().apply(model), prep.target().apply(target));
    let counts = (sizes.num_source, sizes.num_target);
    let d = if voxelise {
        crate::prep::downsample_pair(&model, &target, sizes.voxel_size, counts, seeds)?
    } else {
        // Guideline 5 off: the raw points drawn to the fixed sizes.
        crate::prep::Downsampled {
            source: crate::prep::subsample_exact(&model, counts.0, seeds.0)?,
            target: crate::prep::subsample_exact(&target, counts.1, seeds.1)?,
            source_voxels: model.len(),
            target_voxels: target.len(),
            voxel_size: sizes.voxel_size,
        }
    };
    Ok(Fixed {
        source: d.source,
        target: d.target,
        source_voxels: d.source_voxels,
        target_voxels: d.target_voxels,
        voxel_size: d.voxel_size,
    })
}
