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
//! 4. Local optimisation (after Chum et al.'s LO-RANSAC): the best hypothesis — or, with
//!    `candidates` > 1, the best of each of that many distinct poses — is refitted by Kabsch on
//!    its inliers up to `refit_iterations` times (a refit is kept only when it scores no
//!    worse), and with several candidates the winner is the best after refitting by
//!    [`RansacScoring`].
//!
//! Departures: single-threaded and seeded (`Pcg64Mcg`); the `ransac_n` samples are distinct
//! (Open3D draws with replacement, which only wastes hypotheses); by default the best
//! hypothesis is refitted once on its inliers (`refit_on_inliers`; Open3D ≥ 0.12 returns the
//! 3-point hypothesis itself — set it to false for that).

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::correspondence::match_features;
use super::fpfh::Features;
use crate::cloud::PointCloud;
use crate::kabsch::kabsch;
use crate::knn::{KnnError, RadiusIndex};
use crate::registration::{InlierStats, RegistrationResult, inlier_stats_with, view_score_with};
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
    /// Refits per candidate when `refit_on_inliers` (≥ 1; each stops early when a refit
    /// does not score better).
    pub refit_iterations: usize,
    /// Distinct poses kept for the local optimisation (≥ 1): the best hypothesis of each;
    /// two poses are one when they differ by under [`SAME_POSE_DEG`] and
    /// [`SAME_POSE_DISTANCES`] × `max_correspondence_distance`.
    pub candidates: usize,
    /// How the refitted candidates are ranked (with one candidate it has nothing to rank).
    pub scoring: RansacScoring,
    pub seed: u64,
}

/// Candidates and refits of realreg's default local optimisation (`realreg register --method
/// ransac`, `--ransac lo`), chosen on held-out rendered pairs (BENCHMARKS.md "RANSAC with
/// local optimisation"): 16 distinct poses × 10 refits lifted rotation mAP@10° + ICP from
/// 0.38 to 0.45 on industrial CAD and 0.51 to 0.54 on unseen categories (300 pairs each);
/// 8 candidates gained less, 32 no more.
pub const LO_CANDIDATES: usize = 16;
pub const LO_REFITS: usize = 10;

/// Candidate poses closer than this many degrees…
pub const SAME_POSE_DEG: f32 = 10.0;
/// …and this many inlier distances are one candidate.
pub const SAME_POSE_DISTANCES: f32 = 2.0;

/// How RANSAC ranks its refitted candidates (the hypotheses themselves are always ranked by
/// fitness, then RMSE).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum RansacScoring {
    /// Fitness (source points with a target point within `max_correspondence_distance`),
    /// then lower RMSE: Open3D's `IsBetterRANSACThan`.
    #[default]
    Fitness,
    /// [`crate::registration::view_score`] at `max_correspondence_distance` with the camera
    /// at `eye` (`None`: every model point counts as facing), then lower RMSE. For a whole
    /// model against one view, fitness cannot tell a pose that shows the observed side from
    /// one that buries half the view inside the model or puts unseen model surface in front
    /// of it; the view score penalises both (Vidal et al. 2018's re-scoring, PPF's here).
    View { eye: Option<Vec3> },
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
            refit_iterations: 1,
            candidates: 1,
            scoring: RansacScoring::Fitness,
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
    let scorer = Scorer::build(source, target, options)?;
    let mut rng = Pcg64Mcg::seed_from_u64(options.seed);
    let (mut src_s, mut tgt_s, mut picks) = (
        vec![Vec3::ZERO; n],
        vec![Vec3::ZERO; n],
        Vec::with_capacity(n),
    );
    let same_distance = SAME_POSE_DISTANCES * max_d;
    // tr(RₐᵀR_b) = 1 + 2 cos θ: the angle test without acos, the cheap distance first.
    let min_trace = 1.0 + 2.0 * SAME_POSE_DEG.to_radians().cos();
    let same = |a: &RigidTransform, b: &RigidTransform| {
        a.translation.distance_squared(b.translation) < same_distance * same_distance
            && a.rotation.x_axis.dot(b.rotation.x_axis)
                + a.rotation.y_axis.dot(b.rotation.y_axis)
                + a.rotation.z_axis.dot(b.rotation.z_axis)
                > min_trace
    };
    let mut top: Vec<(RigidTransform, Score)> = Vec::with_capacity(options.candidates.max(1));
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
        let score = scorer.fitness(&t);
        if offer(&mut top, t, score, options.candidates.max(1), &same) {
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
    if options.refit_on_inliers {
        for c in &mut top {
            *c = local_optimise(&scorer, c.0, c.1, options.refit_iterations.max(1));
        }
    }
    // One candidate has nothing to rank; several are ranked by the scoring.
    let best = match top.len() {
        0 | 1 => top.first().copied(),
        _ => top
            .iter()
            .map(|&(t, fit)| (t, scorer.rank(&t, fit)))
            .reduce(|a, b| if b.1.beats(&a.1) { b } else { a }),
    };
    Ok(match best {
        Some((t, score)) => RegistrationResult::from_transform(t, score.stats, converged, itr),
        None => {
            let stats = scorer.fitness(&RigidTransform::IDENTITY).stats;
            RegistrationResult::from_transform(RigidTransform::IDENTITY, stats, false, itr)
        }
    })
}

/// A hypothesis's rank: the [`RansacScoring`]'s key (fitness or view score), then its
/// inlier statistics (lower RMSE breaks ties; the result reports them).
#[derive(Clone, Copy, Debug)]
struct Score {
    key: f32,
    stats: InlierStats,
}

impl Score {
    fn beats(&self, other: &Score) -> bool {
        self.key > other.key
            || (self.key == other.key && self.stats.inlier_rmse < other.stats.inlier_rmse)
    }

    fn at_least(&self, other: &Score) -> bool {
        self.key > other.key
            || (self.key == other.key && self.stats.inlier_rmse <= other.stats.inlier_rmse)
    }
}

/// Offers hypothesis `t` to `top` (at most `k` distinct poses, best first; a pose `same` as
/// a kept one replaces it only when it beats it). True when `t` became the best.
fn offer(
    top: &mut Vec<(RigidTransform, Score)>,
    t: RigidTransform,
    score: Score,
    k: usize,
    same: &dyn Fn(&RigidTransform, &RigidTransform) -> bool,
) -> bool {
    if let Some(i) = top.iter().position(|(u, _)| same(u, &t)) {
        if !top.get(i).is_some_and(|(_, s)| score.beats(s)) {
            return false;
        }
        top.remove(i);
    } else if top.len() >= k && top.last().is_some_and(|(_, s)| !score.beats(s)) {
        return false;
    }
    let at = top
        .iter()
        .position(|(_, s)| score.beats(s))
        .unwrap_or(top.len());
    top.insert(at, (t, score));
    top.truncate(k);
    at == 0
}

/// What scoring a hypothesis needs: the target's index and, for [`RansacScoring::View`],
/// the source's.
struct Scorer<'a> {
    source: &'a PointCloud,
    target: &'a PointCloud,
    target_index: RadiusIndex,
    view: Option<(RadiusIndex, Option<Vec3>)>,
    max_d: f32,
}

impl<'a> Scorer<'a> {
    fn build(
        source: &'a PointCloud,
        target: &'a PointCloud,
        options: &RansacOptions,
    ) -> Result<Self, RansacError> {
        let max_d = options.max_correspondence_distance;
        let view = match options.scoring {
            RansacScoring::Fitness => None,
            RansacScoring::View { eye } => Some((RadiusIndex::build(&source.points, max_d)?, eye)),
        };
        Ok(Scorer {
            source,
            target,
            target_index: RadiusIndex::build(&target.points, max_d)?,
            view,
            max_d,
        })
    }

    /// Fitness, then RMSE; `inlier(source index, target index)` for each inlier pair.
    fn fitness_with(&self, t: &RigidTransform, inlier: impl FnMut(usize, usize)) -> Score {
        let nearest = |q| self.target_index.nearest_within(q);
        let stats = inlier_stats_with(&self.source.points, nearest, t, self.max_d, inlier);
        Score {
            key: stats.fitness,
            stats,
        }
    }

    /// Fitness, then RMSE.
    fn fitness(&self, t: &RigidTransform) -> Score {
        self.fitness_with(t, |_, _| {})
    }

    /// [`Self::fitness`], with the inlier pairs (source point, its nearest target point) in
    /// `out`.
    fn fitness_and_pairs(&self, t: &RigidTransform, out: &mut checks::Pairs) -> Score {
        out.source.clear();
        out.target.clear();
        let (source, target) = (&self.source.points, &self.target.points);
        self.fitness_with(t, |i, j| {
            if let (Some(&s), Some(&q)) = (source.get(i), target.get(j)) {
                out.source.push(s);
                out.target.push(q);
            }
        })
    }

    /// A refitted candidate's rank by the [`RansacScoring`] (`fit`: its [`Self::fitness`]).
    fn rank(&self, t: &RigidTransform, fit: Score) -> Score {
        let key = match &self.view {
            None => fit.stats.fitness,
            Some((source_index, eye)) => view_score_with(
                self.source,
                |q| source_index.nearest_within(q),
                self.target,
                |q| self.target_index.nearest_within(q),
                t,
                self.max_d,
                *eye,
            ),
        };
        Score {
            key,
            stats: fit.stats,
        }
    }
}

mod checks;
pub use checks::edge_lengths_similar;
use checks::{check_inputs, local_optimise};

#[cfg(test)]
mod tests;
