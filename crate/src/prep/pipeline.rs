//! The guideline-5 pipeline: normalise, voxel-downsample with one voxel size, subsample to
//! fixed sizes (source larger than target), as the official code's `voxelization` does.

use super::{PairNormalisation, PrepError, subsample_exact, voxel_downsample};
use crate::cloud::PointCloud;

/// The paper's guideline-5 pipeline on normalised clouds (reference values from the official
/// code; see DESIGN.md "Reference settings").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrepareConfig {
    /// Voxel edge in *normalised* units (the model spans `[-1, 1]`). Default
    /// `0.05 · √2 / 2 ≈ 0.0354`, the reference `th · √2/2` with `th = 0.05`.
    pub voxel_size: f32,
    /// Points kept in the source (model) cloud. Default 1024.
    pub num_source: usize,
    /// Points kept in the target (observation) cloud. Default 768 (fewer than the source:
    /// guideline 5, the partial view covers part of the model).
    pub num_target: usize,
    /// Seed of the random subsampling (PCG64-MCG; identical on every platform, wasm included).
    pub seed: u64,
    /// Guidelines 1 and 5 as switches, for the ablation of the paper's Table 4 (both on by
    /// default).
    pub ablation: PrepAblation,
    /// Independent subsamplings of the network input per registration (1; 0 reads as 1):
    /// draw `d` uses seed [`PrepareConfig::draw_seed`]`(d)`, and every draw's poses become
    /// hypotheses of the `icp-flips` refinement (multi-hypothesis inference).
    pub draws: usize,
}

impl PrepareConfig {
    /// The subsampling seed of draw `d` (draw 0: `seed` itself).
    pub fn draw_seed(&self, d: usize) -> u64 {
        self.seed
            .wrapping_add((d as u64).wrapping_mul(0xD1B5_4A32_D192_ED03))
    }
}

/// Turning guidelines 1 and 5 off at inference (the paper's Table 4, on real data).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PrepAblation {
    /// Guideline 1: the target scaled with the model's scale (`true`); `false` scales it by
    /// its own extent (each cloud into `[-1, 1]` on its own, the usual ModelNet practice), so
    /// the two clouds no longer share a unit and the pose maps back with the model's scale
    /// dropped ([`PairNormalisation::to_original`]).
    pub shared_scale: bool,
    /// Guideline 5: one voxel grid for both clouds before the subsampling (`true`); `false`
    /// subsamples the normalised clouds directly, so the model's uniform surface samples and
    /// the depth map's view-dependent density stay as they are.
    pub voxelise: bool,
}

impl Default for PrepAblation {
    fn default() -> Self {
        PrepAblation {
            shared_scale: true,
            voxelise: true,
        }
    }
}

impl Default for PrepareConfig {
    fn default() -> Self {
        Self {
            voxel_size: 0.05 * std::f32::consts::FRAC_1_SQRT_2,
            num_source: 1024,
            num_target: 768,
            seed: 0,
            ablation: PrepAblation::default(),
            draws: 1,
        }
    }
}

/// Output of [`prepare_pair`]: fixed-size normalised clouds and the normalisation that maps
/// poses between them back to original units.
#[derive(Clone, Debug, PartialEq)]
pub struct PreparedPair {
    /// `cfg.num_source` model points in the normalised model frame.
    pub source: PointCloud,
    /// `cfg.num_target` observation points in the normalised target frame.
    pub target: PointCloud,
    /// Undo with [`PairNormalisation::to_original`].
    pub normalisation: PairNormalisation,
    /// The voxel size actually used (normalised units): `cfg.voxel_size`, or half of it when
    /// the source had too few voxels (see [`prepare_pair`]).
    pub voxel_size: f32,
}

/// Normalises (guideline 1), voxel-downsamples both clouds with one voxel size and subsamples
/// them to `cfg.num_source` / `cfg.num_target` points (guideline 5).
///
/// `model` is in the model frame, `target` in the camera frame, both in the same unit.
/// The fallbacks follow the official `voxelization`:
/// - if the voxelised source has at most `num_source` points, both clouds are voxelised again
///   at half the voxel size, and the source is padded by resampling when still short
///   ([`subsample_exact`]);
/// - if the voxelised target has fewer than `num_target` points, the target is drawn from the
///   normalised cloud *before* voxelisation (padded when even that is short).
///
/// Errors: empty clouds, a model with zero extent, non-finite points, a bad voxel size.
pub fn prepare_pair(
    model: &PointCloud,
    target: &PointCloud,
    cfg: &PrepareConfig,
) -> Result<PreparedPair, PrepError> {
    if !(cfg.voxel_size.is_finite() && cfg.voxel_size > 0.0) {
        return Err(PrepError::BadVoxelSize(cfg.voxel_size));
    }
    let normalisation = if cfg.ablation.shared_scale {
        PairNormalisation::new(&model.points, &target.points)?
    } else {
        PairNormalisation::each_own_scale(&model.points, &target.points)?
    };
    // Independent streams for the two draws, derived from the one seed.
    let seeds = (cfg.seed, cfg.seed ^ 0x9E37_79B9_7F4A_7C15);
    let (source, target) = (
        normalisation.model().apply(model),
        normalisation.target().apply(target),
    );
    let sizes = (cfg.num_source, cfg.num_target);
    let d = if cfg.ablation.voxelise {
        downsample_pair(&source, &target, cfg.voxel_size, sizes, seeds)?
    } else {
        Downsampled {
            source: subsample_exact(&source, sizes.0, seeds.0)?,
            target: subsample_exact(&target, sizes.1, seeds.1)?,
            source_voxels: source.len(),
            target_voxels: target.len(),
            voxel_size: cfg.voxel_size,
        }
    };
    Ok(PreparedPair {
        source: d.source,
        target: d.target,
        normalisation,
        voxel_size: d.voxel_size,
    })
}

/// Fixed-size clouds from [`downsample_pair`], with the voxel counts before subsampling.
#[derive(Clone, Debug, PartialEq)]
pub struct Downsampled {
    pub source: PointCloud,
    pub target: PointCloud,
    /// Occupied voxels of the source and the target at `voxel_size`.
    pub source_voxels: usize,
    pub target_voxels: usize,
    /// The voxel size actually used (see [`prepare_pair`] for the halving rule).
    pub voxel_size: f32,
}

/// Guideline 5 on already-normalised clouds, with [`prepare_pair`]'s fallbacks: voxelise both
/// with one voxel size (halved for both when the source has at most `sizes.0` voxels), then
/// draw `sizes.0` source and `sizes.1` target points (the target from the un-voxelised cloud
/// when it has fewer voxels), padding by resampling where short. `seeds` drive the two draws.
pub fn downsample_pair(
    source: &PointCloud,
    target: &PointCloud,
    voxel_size: f32,
    (num_source, num_target): (usize, usize),
    (src_seed, tgt_seed): (u64, u64),
) -> Result<Downsampled, PrepError> {
    if !(voxel_size.is_finite() && voxel_size > 0.0) {
        return Err(PrepError::BadVoxelSize(voxel_size));
    }
    let mut voxel_size = voxel_size;
    let mut src_v = voxel_downsample(source, voxel_size)?;
    let mut tgt_v = voxel_downsample(target, voxel_size)?;
    if src_v.len() <= num_source {
        voxel_size *= 0.5;
        src_v = voxel_downsample(source, voxel_size)?;
        tgt_v = voxel_downsample(target, voxel_size)?;
    }
    let pool = if tgt_v.len() < num_target {
        target
    } else {
        &tgt_v
    };
    Ok(Downsampled {
        source: subsample_exact(&src_v, num_source, src_seed)?,
        target: subsample_exact(pool, num_target, tgt_seed)?,
        source_voxels: src_v.len(),
        target_voxels: tgt_v.len(),
        voxel_size,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::knn::KdIndex;
    use crate::prep::plane_crop;
    use crate::transform::RigidTransform;
    use glam::Vec3;

    /// Points on the surface of a 120 × 80 × 40 mm box whose centre is off the origin.
    fn box_surface_mm() -> PointCloud {
        let (h, off) = (Vec3::new(60.0, 40.0, 20.0), Vec3::new(5.0, -3.0, 8.0));
        let mut pts = Vec::new();
        let n = 40;
        for i in 0..=n {
            for j in 0..=n {
                let (u, v) = (
                    2.0 * i as f32 / n as f32 - 1.0,
                    2.0 * j as f32 / n as f32 - 1.0,
                );
                for s in [-1.0, 1.0] {
                    pts.push(off + Vec3::new(s * h.x, u * h.y, v * h.z));
                    pts.push(off + Vec3::new(u * h.x, s * h.y, v * h.z));
                    pts.push(off + Vec3::new(u * h.x, v * h.y, s * h.z));
                }
            }
        }
        PointCloud::new(pts)
    }

    #[test]
    fn defaults_match_the_reference() {
        let c = PrepareConfig::default();
        assert!((c.voxel_size - 0.035_355_34).abs() < 1e-6);
        assert_eq!((c.num_source, c.num_target), (1024, 768));
    }

    #[test]
    fn end_to_end_true_pose_survives_preparation() {
        let model = box_surface_mm();
        let truth = RigidTransform::from_axis_angle(
            Vec3::new(0.3, -1.0, 0.4),
            2.2,
            Vec3::new(30.0, -20.0, 1000.0),
        );
        let posed = model.transformed(&truth);
        let partial = plane_crop(&posed, 0.6, 7).unwrap();
        let cfg = PrepareConfig {
            seed: 3,
            ..Default::default()
        };
        let pair = prepare_pair(&model, &partial, &cfg).unwrap();
        assert_eq!(pair.source.len(), 1024);
        assert_eq!(pair.target.len(), 768);
        // Model fills [-1, 1]; the target is centred.
        let (lo, hi) = pair.source.bounds().unwrap();
        assert!(lo.min_element() >= -1.0 - 1e-5 && hi.max_element() <= 1.0 + 1e-5);
        assert!(
            hi.max_element() > 0.9,
            "the model should nearly fill the cube: {hi}"
        );
        assert!(pair.target.centroid().unwrap().length() < 0.1);

        // The truth in normalised frames aligns the prepared clouds to within a voxel…
        let tn = pair.normalisation.to_normalised(&truth);
        let moved: Vec<Vec3> = pair
            .source
            .points
            .iter()
            .map(|&p| tn.apply_point(p))
            .collect();
        let index = KdIndex::build(&moved).unwrap();
        let worst = pair
            .target
            .points
            .iter()
            .map(|&q| index.nearest(q).unwrap().distance())
            .fold(0.0f32, f32::max);
        assert!(
            worst < 4.0 * pair.voxel_size,
            "worst target residual {worst}"
        );
        // …and maps back to the truth.
        let back = pair.normalisation.to_original(&tn);
        let (rot_deg, dt) = back.difference(&truth);
        assert!(rot_deg < 1e-3 && dt < 1e-3, "rot {rot_deg}° dt {dt} mm");
    }

    #[test]
    fn small_inputs_fall_back_and_pad() {
        let model = box_surface_mm().select(&(0..300).collect::<Vec<_>>());
        let target = model.transformed(&RigidTransform::from_translation(Vec3::new(
            0.0, 0.0, 500.0,
        )));
        let pair = prepare_pair(&model, &target, &PrepareConfig::default()).unwrap();
        assert_eq!(pair.source.len(), 1024);
        assert_eq!(pair.target.len(), 768);
        assert_eq!(pair.voxel_size, PrepareConfig::default().voxel_size * 0.5);
    }

    #[test]
    fn the_ablations_skip_the_voxel_grid_and_the_shared_scale() {
        let model = box_surface_mm();
        let truth = RigidTransform::from_axis_angle(
            Vec3::new(0.3, -1.0, 0.4),
            2.2,
            Vec3::new(30.0, -20.0, 1000.0),
        );
        let partial = plane_crop(&model.transformed(&truth), 0.6, 7).unwrap();
        let base = PrepareConfig {
            seed: 3,
            ..Default::default()
        };
        let off = |shared_scale, voxelise| PrepareConfig {
            ablation: PrepAblation {
                shared_scale,
                voxelise,
            },
            ..base
        };
        let on = prepare_pair(&model, &partial, &base).unwrap();
        let raw = prepare_pair(&model, &partial, &off(true, false)).unwrap();
        assert_eq!((raw.source.len(), raw.target.len()), (1024, 768));
        // Without the grid every kept point is an input point (normalised); with it, voxel
        // centroids, most of which are not.
        let normalised: Vec<Vec3> = on.normalisation.target().apply(&partial).points;
        let is_input = |p: &Vec3| normalised.iter().any(|q| (*q - *p).length() < 1e-6);
        assert!(raw.target.points.iter().all(is_input));
        assert!(on.target.points.iter().filter(|p| !is_input(p)).count() > 100);
        let own = prepare_pair(&model, &partial, &off(false, true)).unwrap();
        // The target on its own scale: its farthest coordinate from its mean is 1.
        let reach = own
            .target
            .points
            .iter()
            .map(|p| p.abs().max_element())
            .fold(0.0f32, f32::max);
        assert!((0.9..=1.0 + 1e-5).contains(&reach), "{reach}");
        let (sm, st) = (
            own.normalisation.model().scale,
            own.normalisation.target().scale,
        );
        assert!((sm - st).abs() > 0.01 * sm, "{sm} vs {st}");
        assert_eq!(own.normalisation.model(), on.normalisation.model());
    }

    #[test]
    fn bad_config_and_input_are_errors() {
        let model = box_surface_mm();
        let cfg = PrepareConfig {
            voxel_size: 0.0,
            ..Default::default()
        };
        assert_eq!(
            prepare_pair(&model, &model, &cfg),
            Err(PrepError::BadVoxelSize(0.0))
        );
        let empty = PointCloud::default();
        assert!(matches!(
            prepare_pair(&model, &empty, &PrepareConfig::default()),
            Err(PrepError::Empty { .. })
        ));
    }
}
