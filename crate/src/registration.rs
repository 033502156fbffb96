//! The one result type every registration method returns, and the inlier statistics that
//! fill it (Open3D's `EvaluateRegistration`), so coarse → fine chaining and benchmark rows
//! are uniform.

use glam::Vec3;

use crate::knn::KdIndex;
use crate::transform::RigidTransform;

/// What a registration method found.
///
/// `target_from_source` maps source (model) points into the target (camera) frame; for a
/// model registered to an observation it is `camera_from_model`.
#[derive(Clone, Debug, PartialEq)]
pub struct RegistrationResult {
    pub target_from_source: RigidTransform,
    /// Whether the method's own convergence test passed (false: it stopped at its cap).
    pub converged: bool,
    /// Iterations (ICP, FGR, GNC) or hypotheses (RANSAC) used.
    pub iterations: usize,
    /// Source points with a target point within the inlier distance after the transform.
    pub inliers: usize,
    /// `inliers / source points` (Open3D's fitness), in [0, 1].
    pub fitness: f32,
    /// Root-mean-square distance over the inliers, in the clouds' unit.
    pub inlier_rmse: f32,
    /// Wall time of the registration itself in milliseconds, when the caller measured it
    /// (0 otherwise; the core has no clock on wasm32).
    pub time_ms: f64,
}

/// Inlier statistics of a transform: the inputs of [`RegistrationResult`]'s last fields.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InlierStats {
    pub inliers: usize,
    pub fitness: f32,
    pub inlier_rmse: f32,
}

/// Counts source points whose nearest target point (after `target_from_source`) lies within
/// `max_distance`, and their RMSE (0 when there are none). `target_index` indexes the target.
pub fn inlier_stats(
    source: &[Vec3],
    target_index: &KdIndex,
    target_from_source: &RigidTransform,
    max_distance: f32,
) -> InlierStats {
    let nearest = |q| target_index.nearest(q);
    inlier_stats_with(source, nearest, target_from_source, max_distance, |_, _| {})
}

/// [`inlier_stats`] with any nearest-neighbour lookup of the target (one that may answer
/// `None` beyond `max_distance`, e.g. [`crate::knn::RadiusIndex`]), calling
/// `inlier(source index, target index)` for each inlier pair in source order (RANSAC's
/// refits reuse the pass's pairs).
pub fn inlier_stats_with(
    source: &[Vec3],
    nearest: impl Fn(Vec3) -> Option<crate::knn::Neighbour>,
    target_from_source: &RigidTransform,
    max_distance: f32,
    mut inlier: impl FnMut(usize, usize),
) -> InlierStats {
    let max_sq = max_distance * max_distance;
    let (mut inliers, mut sum_sq) = (0usize, 0f64);
    for (i, &p) in source.iter().enumerate() {
        if let Some(n) = nearest(target_from_source.apply_point(p)) {
            if n.distance_sq <= max_sq {
                inliers += 1;
                sum_sq += n.distance_sq as f64;
                inlier(i, n.index);
            }
        }
    }
    let fitness = if source.is_empty() {
        0.0
    } else {
        inliers as f32 / source.len() as f32
    };
    let inlier_rmse = if inliers == 0 {
        0.0
    } else {
        (sum_sq / inliers as f64).sqrt() as f32
    };
    InlierStats {
        inliers,
        fitness,
        inlier_rmse,
    }
}

/// A view-dependent score of `scene_from_model` in [0, 1] (after Vidal et al. 2018's
/// re-scoring): (model points facing a camera at `eye` with an observed point within `eps`)
/// / (those points), times (observed points within `eps` of the model) / (observed points).
/// Without normals or an `eye`, every model point counts as facing. `model_index` indexes
/// `model.points` (model frame), `scene_index` `scene.points`.
pub fn view_score(
    model: &crate::cloud::PointCloud,
    model_index: &KdIndex,
    scene: &crate::cloud::PointCloud,
    scene_index: &KdIndex,
    scene_from_model: &RigidTransform,
    eps: f32,
    eye: Option<Vec3>,
) -> f32 {
    view_score_with(
        model,
        |q| model_index.nearest(q),
        scene,
        |q| scene_index.nearest(q),
        scene_from_model,
        eps,
        eye,
    )
}

/// [`view_score`] with any nearest-neighbour lookups of the model (model frame) and the
/// scene (ones that may answer `None` beyond `eps`, e.g. [`crate::knn::RadiusIndex`]).
pub fn view_score_with(
    model: &crate::cloud::PointCloud,
    model_nearest: impl Fn(Vec3) -> Option<crate::knn::Neighbour>,
    scene: &crate::cloud::PointCloud,
    scene_nearest: impl Fn(Vec3) -> Option<crate::knn::Neighbour>,
    scene_from_model: &RigidTransform,
    eps: f32,
    eye: Option<Vec3>,
) -> f32 {
    let eps_sq = eps * eps;
    let (mut facing, mut matched) = (0usize, 0usize);
    for (i, &p) in model.points.iter().enumerate() {
        let pc = scene_from_model.apply_point(p);
        let n = model.normals.as_ref().and_then(|n| n.get(i));
        if let (Some(e), Some(&n)) = (eye, n) {
            if scene_from_model.apply_vector(n).dot(pc - e) >= 0.0 {
                continue;
            }
        }
        facing += 1;
        if scene_nearest(pc).is_some_and(|nb| nb.distance_sq <= eps_sq) {
            matched += 1;
        }
    }
    if facing == 0 || scene.is_empty() {
        return 0.0;
    }
    let model_from_scene = scene_from_model.inverse();
    let explained = scene
        .points
        .iter()
        .filter(|&&s| {
            model_nearest(model_from_scene.apply_point(s))
                .is_some_and(|nb| nb.distance_sq <= eps_sq)
        })
        .count();
    (matched as f32 / facing as f32) * (explained as f32 / scene.len() as f32)
}

/// The best of `scored` by its score, as (position, score, item): the first of equals, and
/// a score that is not a number counts as the lowest (below every number, so it never blocks
/// a later candidate). `None` when `scored` is empty. The one rule of every "refine each
/// candidate, keep the best by view score" loop (hypothesis verification, multi-start ICP,
/// PPF's re-scoring).
pub fn best_by_score<T>(scored: impl IntoIterator<Item = (f32, T)>) -> Option<(usize, f32, T)> {
    let mut best: Option<(usize, f32, T)> = None;
    for (index, (s, item)) in scored.into_iter().enumerate() {
        let s = if s.is_nan() { f32::NEG_INFINITY } else { s };
        if best.as_ref().is_none_or(|b| s > b.1) {
            best = Some((index, s, item));
        }
    }
    best
}

impl RegistrationResult {
    /// A result for `transform` with statistics from [`inlier_stats`].
    pub fn from_transform(
        target_from_source: RigidTransform,
        stats: InlierStats,
        converged: bool,
        iterations: usize,
    ) -> Self {
        Self {
            target_from_source,
            converged,
            iterations,
            inliers: stats.inliers,
            fitness: stats.fitness,
            inlier_rmse: stats.inlier_rmse,
            time_ms: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_count_inliers_and_rmse() {
        let target = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
        let index = KdIndex::build(&target).unwrap();
        // Shifted by 0.1 in z: every point is 0.1 from its twin; one far outlier.
        let source = vec![
            Vec3::new(0.0, 0.0, 0.1),
            Vec3::new(1.0, 0.0, 0.1),
            Vec3::splat(9.0),
        ];
        let s = inlier_stats(&source, &index, &RigidTransform::IDENTITY, 0.2);
        assert_eq!(s.inliers, 2);
        assert!((s.fitness - 2.0 / 3.0).abs() < 1e-6);
        assert!((s.inlier_rmse - 0.1).abs() < 1e-6);
        let shift = RigidTransform::from_translation(Vec3::new(0.0, 0.0, -0.1));
        let s = inlier_stats(&source, &index, &shift, 0.2);
        assert!(s.inlier_rmse < 1e-6);
        let none = inlier_stats(&[], &index, &shift, 0.2);
        assert_eq!(
            (none.inliers, none.fitness, none.inlier_rmse),
            (0, 0.0, 0.0)
        );
    }

    #[test]
    fn best_by_score_keeps_the_first_of_equals_and_ranks_nan_lowest() {
        assert_eq!(best_by_score(Vec::<(f32, char)>::new()), None);
        let b = best_by_score([(0.5, 'a'), (0.7, 'b'), (0.7, 'c'), (0.1, 'd')]);
        assert_eq!(b, Some((1, 0.7, 'b')));
        // A NaN first score does not block the later ones, and loses to every number.
        let b = best_by_score([(f32::NAN, 'a'), (0.2, 'b')]);
        assert_eq!(b, Some((1, 0.2, 'b')));
        let b = best_by_score([(f32::NAN, 'a'), (f32::NAN, 'b')]).unwrap();
        assert_eq!((b.0, b.2), (0, 'a'));
        assert_eq!(b.1, f32::NEG_INFINITY);
    }
}
