//! RANSAC on FPFH correspondences, after Open3D's
//! `RegistrationRANSACBasedOnFeatureMatching` / `RegistrationRANSACBasedOnCorrespondence`
//! (`pipelines/registration/Registration.cpp`) and its checkers
//! (`CorrespondenceChecker.cpp`).
//!
//! 1. Correspondences: each source feature's nearest target feature; with `mutual_filter`,
//!    only mutual pairs — unless fewer than `3 · ransac_n` survive, then all (as Open3D).
//! 2. Each hypothesis: `ransac_n` correspondences, Kabsch (point-to-point, no scale), then the
//!    cheap checkers (edge-length similarity, distance of the transformed samples), and only
//!    then the expensive fitness / RMSE against the whole target (`max_correspondence_distance`).
//! 3. Best by fitness, then lower RMSE (Open3D's `IsBetterRANSACThan`). After each
//!    improvement the iteration cap becomes `⌈log(1 − confidence) / log(1 − wⁿ)⌉` with `w`
//!    the fraction of *correspondences* that are inliers under the hypothesis (Open3D's
//!    `EvaluateInlierCorrespondenceRatio`).
//!
//! Departures: single-threaded and seeded (`Pcg64Mcg`); the `ransac_n` samples are distinct
//! (Open3D draws with replacement, which only wastes hypotheses); by default the best
//! hypothesis is refitted on its inliers (`refit_on_inliers`; Open3D ≥ 0.12 returns the
//! 3-point hypothesis itself — set it to false for that).

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::correspondence::match_features;
use super::fpfh::Features;
use crate::cloud::PointCloud;
use crate::kabsch::kabsch;
use crate::knn::{KdIndex, KnnError};
use crate::registration::{InlierStats, RegistrationResult, inlier_stats};
use crate::transform::RigidTransform;

/// RANSAC settings (Open3D's defaults and its example's checkers).
#[derive(Clone, Debug, PartialEq)]
pub struct RansacOptions {
    /// Inlier distance for fitness / RMSE and the distance checker, in the clouds' unit
    /// (Open3D's examples: 1.5 voxels; the default 0.075 suits 0.05 m voxels).
    pub max_correspondence_distance: f32,
    /// Correspondences per hypothesis (≥ 3).
    pub ransac_n: usize,
    /// Edge-length checker similarity in (0, 1] (`None`: off). Open3D example: 0.9.
    pub edge_length_similarity: Option<f32>,
    /// Distance checker with threshold `max_correspondence_distance`.
    pub distance_checker: bool,
    /// Hypothesis cap.
    pub max_iterations: usize,
    /// Early-exit confidence in (0, 1]; 1 uses every iteration.
    pub confidence: f64,
    /// Keep only mutual nearest neighbours in feature space.
    pub mutual_filter: bool,
    /// Refit the best hypothesis by Kabsch on its inlier pairs (each source point and its
    /// nearest target point within `max_correspondence_distance`), kept only when it is no
    /// worse by fitness / RMSE. Open3D ≥ 0.12 returns the 3-point hypothesis itself (off);
    /// the refit removes most of the 3-point noise.
    pub refit_on_inliers: bool,
    pub seed: u64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        Self {
            max_correspondence_distance: 0.075,
            ransac_n: 3,
            edge_length_similarity: Some(0.9),
            distance_checker: true,
            max_iterations: 100_000,
            confidence: 0.999,
            mutual_filter: false,
            refit_on_inliers: true,
            seed: 0,
        }
    }
}

/// Why RANSAC cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RansacError {
    #[error("{what}: {points} points but {features} features")]
    FeatureCount {
        what: &'static str,
        points: usize,
        features: usize,
    },
    #[error("source and target features differ in dimension ({0} vs {1})")]
    DimensionMismatch(usize, usize),
    #[error("max_correspondence_distance must be finite and positive, got {0}")]
    BadDistance(f32),
    #[error("ransac_n must be at least 3, got {0}")]
    BadSampleSize(usize),
    #[error("confidence must be in (0, 1], got {0}")]
    BadConfidence(f64),
    #[error("only {found} correspondences, need at least ransac_n = {needed}")]
    TooFewCorrespondences { found: usize, needed: usize },
    #[error(transparent)]
    Knn(#[from] KnnError),
}

/// Registers `source` to `target` from feature correspondences; the result's transform is
/// `target_from_source`. `iterations` counts hypotheses drawn; `converged` is true when the
/// confidence test ended the loop before `max_iterations`. With no valid hypothesis the
/// result is the identity with its own statistics.
pub fn ransac_fpfh(
    source: &PointCloud,
    target: &PointCloud,
    src_feat: &Features,
    tgt_feat: &Features,
    options: &RansacOptions,
) -> Result<RegistrationResult, RansacError> {
    check_inputs(source, target, src_feat, tgt_feat, options)?;
    let mut corres = if options.mutual_filter {
        match_features(src_feat, tgt_feat, true)
    } else {
        Vec::new()
    };
    if corres.len() < 3 * options.ransac_n {
        corres = match_features(src_feat, tgt_feat, false);
    }
    ransac_correspondences(source, target, &corres, options)
}

/// RANSAC over given `(source, target)` index pairs (Open3D's
/// `RegistrationRANSACBasedOnCorrespondence`); `mutual_filter` is ignored here.
pub fn ransac_correspondences(
    source: &PointCloud,
    target: &PointCloud,
    corres: &[(u32, u32)],
    options: &RansacOptions,
) -> Result<RegistrationResult, RansacError> {
    let n = options.ransac_n;
    if n < 3 {
        return Err(RansacError::BadSampleSize(n));
    }
    let pairs: Vec<(Vec3, Vec3)> = corres
        .iter()
        .filter_map(|&(i, j)| {
            Some((
                *source.points.get(i as usize)?,
                *target.points.get(j as usize)?,
            ))
        })
        .collect();
    if pairs.len() < n {
        return Err(RansacError::TooFewCorrespondences {
            found: pairs.len(),
            needed: n,
        });
    }
    let max_d = options.max_correspondence_distance;
    let target_index = KdIndex::build(&target.points)?;
    let mut rng = Pcg64Mcg::seed_from_u64(options.seed);
    let (mut src_s, mut tgt_s, mut picks) = (
        vec![Vec3::ZERO; n],
        vec![Vec3::ZERO; n],
        Vec::with_capacity(n),
    );
    let mut best: Option<(RigidTransform, InlierStats)> = None;
    let mut cap = options.max_iterations;
    let mut itr = 0;
    while itr < cap {
        itr += 1;
        picks.clear();
        while picks.len() < n {
            let k = rng.random_range(0..pairs.len());
            if !picks.contains(&k) {
                picks.push(k);
            }
        }
        for (slot, &k) in picks.iter().enumerate() {
            if let (Some(s), Some(t), Some(&(a, b))) =
                (src_s.get_mut(slot), tgt_s.get_mut(slot), pairs.get(k))
            {
                (*s, *t) = (a, b);
            }
        }
        if let Some(sim) = options.edge_length_similarity
            && !edge_lengths_similar(&src_s, &tgt_s, sim)
        {
            continue;
        }
        let Ok(t) = kabsch(&src_s, &tgt_s) else {
            continue;
        };
        if options.distance_checker
            && src_s
                .iter()
                .zip(&tgt_s)
                .any(|(&s, &q)| t.apply_point(s).distance(q) > max_d)
        {
            continue;
        }
        let stats = inlier_stats(&source.points, &target_index, &t, max_d);
        let better = best.as_ref().is_none_or(|(_, b)| {
            stats.fitness > b.fitness
                || (stats.fitness == b.fitness && stats.inlier_rmse < b.inlier_rmse)
        });
        if better {
            best = Some((t, stats));
            let max_sq = max_d * max_d;
            let inl = pairs
                .iter()
                .filter(|(s, q)| t.apply_point(*s).distance_squared(*q) <= max_sq)
                .count();
            let w = inl as f64 / pairs.len() as f64;
            let est = (1.0 - options.confidence).ln() / (1.0 - w.powi(n as i32)).ln();
            if est.is_finite() && est >= 0.0 && est < cap as f64 {
                cap = est.ceil() as usize;
            }
        }
    }
    let converged = itr < options.max_iterations;
    if let (true, Some((t, stats))) = (options.refit_on_inliers, best) {
        best = Some(refit(
            &source.points,
            &target.points,
            &target_index,
            t,
            stats,
            max_d,
        ));
    }
    Ok(match best {
        Some((t, stats)) => RegistrationResult::from_transform(t, stats, converged, itr),
        None => {
            let stats = inlier_stats(
                &source.points,
                &target_index,
                &RigidTransform::IDENTITY,
                max_d,
            );
            RegistrationResult::from_transform(RigidTransform::IDENTITY, stats, false, itr)
        }
    })
}

mod checks;
pub use checks::edge_lengths_similar;
use checks::{check_inputs, refit};

#[cfg(test)]
mod tests;
