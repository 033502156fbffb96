//! RANSAC's checkers, final refit and input validation.

use glam::Vec3;

use super::{RansacError, RansacOptions, Score, Scorer};
use crate::classical::fpfh::Features;
use crate::cloud::PointCloud;
use crate::kabsch::kabsch;
use crate::transform::RigidTransform;

/// Local optimisation of one candidate: Kabsch on the inlier pairs of `t`, up to
/// `iterations` times; a refit replaces the pose only when it scores no worse, and the loop
/// stops at the first that does not, or when fitness and RMSE change by under
/// [`REFIT_TOLERANCE`] (relative). One nearest-neighbour pass per refit: the pass that scores
/// a refit also collects the next one's pairs.
pub(super) fn local_optimise(
    scorer: &Scorer<'_>,
    t: RigidTransform,
    score: Score,
    iterations: usize,
) -> (RigidTransform, Score) {
    let (mut t, mut score) = (t, score);
    let (mut pairs, mut next) = (Pairs::default(), Pairs::default());
    scorer.fitness_and_pairs(&t, &mut pairs);
    for _ in 0..iterations {
        let Ok(r) = kabsch(&pairs.source, &pairs.target) else {
            break;
        };
        let rs = scorer.fitness_and_pairs(&r, &mut next);
        if !rs.at_least(&score) {
            break;
        }
        let (a, b) = (score.stats, rs.stats);
        let settled = (b.fitness - a.fitness).abs() <= REFIT_TOLERANCE * a.fitness
            && (b.inlier_rmse - a.inlier_rmse).abs() <= REFIT_TOLERANCE * a.inlier_rmse;
        (t, score) = (r, rs);
        std::mem::swap(&mut pairs, &mut next);
        if settled {
            break;
        }
    }
    (t, score)
}

/// Relative change of fitness and RMSE under which the refits stop (ICP's 1e-6).
pub const REFIT_TOLERANCE: f32 = 1e-6;

/// The inlier pairs of a pose, as Kabsch takes them.
#[derive(Default)]
pub(super) struct Pairs {
    pub source: Vec<Vec3>,
    pub target: Vec<Vec3>,
}

/// Open3D's `CorrespondenceCheckerBasedOnEdgeLength`: every pair of sampled points has
/// source and target edge lengths within a factor `similarity` of each other.
pub fn edge_lengths_similar(src: &[Vec3], tgt: &[Vec3], similarity: f32) -> bool {
    for (a, (sa, ta)) in src.iter().zip(tgt).enumerate() {
        for (sb, tb) in src.iter().zip(tgt).skip(a + 1) {
            let (ds, dt) = (sa.distance(*sb), ta.distance(*tb));
            if ds < dt * similarity || dt < ds * similarity {
                return false;
            }
        }
    }
    true
}

pub(super) fn check_inputs(
    source: &PointCloud,
    target: &PointCloud,
    src_feat: &Features,
    tgt_feat: &Features,
    options: &RansacOptions,
) -> Result<(), RansacError> {
    for (what, c, f) in [("source", source, src_feat), ("target", target, tgt_feat)] {
        if c.len() != f.len() {
            return Err(RansacError::FeatureCount {
                what,
                points: c.len(),
                features: f.len(),
            });
        }
    }
    if src_feat.dim != tgt_feat.dim {
        return Err(RansacError::DimensionMismatch(src_feat.dim, tgt_feat.dim));
    }
    let d = options.max_correspondence_distance;
    if !(d.is_finite() && d > 0.0) {
        return Err(RansacError::BadDistance(d));
    }
    if options.ransac_n < 3 {
        return Err(RansacError::BadSampleSize(options.ransac_n));
    }
    if !(options.confidence > 0.0 && options.confidence <= 1.0) {
        return Err(RansacError::BadConfidence(options.confidence));
    }
    Ok(())
}
