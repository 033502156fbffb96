//! Fast Global Registration (Zhou, Park, Koltun, ECCV 2016), after Open3D's
//! `FastGlobalRegistrationBasedOnFeatureMatching` (`FastGlobalRegistration.cpp`, itself a
//! port of the authors' code).
//!
//! 1. Normalisation: both clouds are centred on their own means; unless
//!    `use_absolute_scale`, both are divided by the largest centred norm of either cloud.
//! 2. Correspondences (Open3D's `AdvancedMatching`): mutual nearest neighbours in feature
//!    space (the cross check of the forward and backward matches), then the tuple test:
//!    up to `100 · |K|` random triples, a triple kept when all three edge-length ratios lie
//!    in `(tuple_scale, 1/tuple_scale)`, until `maximum_tuple_count` triples; the kept
//!    triples' pairs (with repeats, which act as weights) are the correspondences.
//! 3. Optimisation: Geman–McClure `ρ(x) = μx²/(μ + x²)` through the line process
//!    `l = (μ/(μ + ‖r‖²))²`, one Gauss–Newton step of the weighted 6×6 system (small-angle
//!    rotation `Rz·Ry·Rx` and translation, nalgebra f64 Cholesky) per iteration, and μ ÷
//!    `division_factor` every 4 iterations while `μ > maximum_correspondence_distance`.
//!
//! **μ schedule — Open3D vs the paper.** The paper starts with `μ = D²` (D the surface
//! diameter) and decreases it to `δ²` (δ the correspondence distance). Open3D (and the
//! authors' released code) start at `par = scale_start`, which is **1** in the normalised
//! frame (the largest radius is 1, so D ≈ 2 and the paper's start would be ≈ 4), or the
//! unsquared scale with `use_absolute_scale`; and the floor compares μ with the *unsquared*
//! `maximum_correspondence_distance`, so μ stops near 0.025 (≈ 0.16² in radius units), not
//! at 0.025². We follow Open3D deliberately: its behaviour is what the paper's FGR baseline
//! and our Open3D measurements ran, and the looser floor keeps more correspondences in
//! play (the result is meant to be refined by ICP).
//!
//! Departures: the source moves onto the target (Open3D moves the target and inverts at the
//! end — the same objective); the tuple test uses a seeded `Pcg64Mcg`; with fewer than
//! [`MIN_CORRESPONDENCES`] correspondences Open3D returns the identity as if it were a pose,
//! where we return [`FgrError::TooFewCorrespondences`] (as TEASER++ and ICP say they found
//! nothing). The final statistics use
//! `maximum_correspondence_distance` in the clouds' unit, as Open3D's `EvaluateRegistration`.

use glam::{DVec3, Vec3};

use super::correspondence::match_features;
use super::fpfh::Features;
use crate::cloud::PointCloud;
use crate::knn::{KdIndex, KnnError};
use crate::registration::{RegistrationResult, inlier_stats};
use crate::transform::RigidTransform;

/// FGR settings (Open3D's `FastGlobalRegistrationOption` defaults).
#[derive(Clone, Debug, PartialEq)]
pub struct FgrOptions {
    /// Divisor of μ in graduated non-convexity (every 4 iterations).
    pub division_factor: f64,
    /// Work in the clouds' own unit instead of the normalised frame (μ starts at the scale).
    pub use_absolute_scale: bool,
    /// Graduated non-convexity on/off.
    pub decrease_mu: bool,
    /// Floor of μ's schedule (normalised frame, compared unsquared as in Open3D) and the
    /// inlier distance of the final statistics (clouds' unit).
    pub maximum_correspondence_distance: f64,
    pub iteration_number: usize,
    /// Tuple test edge-length ratio in (0, 1).
    pub tuple_scale: f64,
    pub maximum_tuple_count: usize,
    /// Run the tuple test (Open3D ≥ 0.16 `tuple_test`); off: all mutual matches.
    pub tuple_test: bool,
    pub seed: u64,
}

impl Default for FgrOptions {
    fn default() -> Self {
        Self {
            division_factor: 1.4,
            use_absolute_scale: false,
            decrease_mu: true,
            maximum_correspondence_distance: 0.025,
            iteration_number: 64,
            tuple_scale: 0.95,
            maximum_tuple_count: 1000,
            tuple_test: true,
            seed: 0,
        }
    }
}

/// Why FGR cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FgrError {
    #[error("{what}: {points} points but {features} features")]
    FeatureCount {
        what: &'static str,
        points: usize,
        features: usize,
    },
    #[error("source and target features differ in dimension ({0} vs {1})")]
    DimensionMismatch(usize, usize),
    #[error("{what} is empty")]
    Empty { what: &'static str },
    #[error("invalid option {name} = {value}")]
    BadOption { name: &'static str, value: f64 },
    #[error("clouds have zero extent: no scale to normalise by")]
    ZeroExtent,
    /// Fewer than [`MIN_CORRESPONDENCES`] feature matches survived the mutual check and
    /// the tuple test: no pose can be estimated from them.
    #[error(
        "FGR found no pose: {found} feature correspondence(s) survived the mutual check and \
         the tuple test, at least {min} are needed (the two clouds' FPFH features hardly \
         match: common for a noisy partial view against a whole model; RANSAC or PPF may \
         still register it)"
    )]
    TooFewCorrespondences { found: usize, min: usize },
    #[error(transparent)]
    Knn(#[from] KnnError),
}

/// The fewest correspondences FGR optimises over (Open3D's threshold).
pub const MIN_CORRESPONDENCES: usize = 10;

/// Registers `source` to `target`; the result's transform is `target_from_source`.
/// [`FgrError::TooFewCorrespondences`] when fewer than [`MIN_CORRESPONDENCES`] survived.
pub fn fgr(
    source: &PointCloud,
    target: &PointCloud,
    src_feat: &Features,
    tgt_feat: &Features,
    options: &FgrOptions,
) -> Result<RegistrationResult, FgrError> {
    check_inputs(source, target, src_feat, tgt_feat, options)?;
    let (ms, mt) = (mean(&source.points), mean(&target.points));
    let max_norm = |pts: &[Vec3], m: DVec3| {
        pts.iter()
            .map(|p| (p.as_dvec3() - m).length())
            .fold(0.0, f64::max)
    };
    let scale = max_norm(&source.points, ms).max(max_norm(&target.points, mt));
    if !(scale > 0.0 && scale.is_finite()) {
        return Err(FgrError::ZeroExtent);
    }
    let (scale_global, mu_start) = if options.use_absolute_scale {
        (1.0, scale)
    } else {
        (scale, 1.0)
    };
    let norm = |pts: &[Vec3], m: DVec3| -> Vec<DVec3> {
        pts.iter()
            .map(|p| (p.as_dvec3() - m) / scale_global)
            .collect()
    };
    let (src, tgt) = (norm(&source.points, ms), norm(&target.points, mt));

    let mut corres = match_features(src_feat, tgt_feat, true);
    if options.tuple_test {
        corres = tuple_test(&src, &tgt, &corres, options);
    }
    if corres.len() < MIN_CORRESPONDENCES {
        return Err(FgrError::TooFewCorrespondences {
            found: corres.len(),
            min: MIN_CORRESPONDENCES,
        });
    }
    let (rotation, translation) = optimise(&src, &tgt, &corres, mu_start, options);
    // t' = R s' + τ with s' = (s − m_s)/S, t' = (t − m_t)/S  ⇒  t = R s + m_t − R m_s + S τ.
    let t_full = mt - rotation * ms + translation * scale_global;
    let transform = RigidTransform::new(rotation.as_mat3(), t_full.as_vec3()).orthonormalized();
    let index = KdIndex::build(&target.points)?;
    let stats = inlier_stats(
        &source.points,
        &index,
        &transform,
        options.maximum_correspondence_distance as f32,
    );
    Ok(RegistrationResult::from_transform(
        transform,
        stats,
        true,
        options.iteration_number,
    ))
}

fn mean(points: &[Vec3]) -> DVec3 {
    points.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / points.len().max(1) as f64
}

fn check_inputs(
    source: &PointCloud,
    target: &PointCloud,
    src_feat: &Features,
    tgt_feat: &Features,
    o: &FgrOptions,
) -> Result<(), FgrError> {
    for (what, c, f) in [("source", source, src_feat), ("target", target, tgt_feat)] {
        if c.is_empty() {
            return Err(FgrError::Empty { what });
        }
        if c.len() != f.len() {
            return Err(FgrError::FeatureCount {
                what,
                points: c.len(),
                features: f.len(),
            });
        }
    }
    if src_feat.dim != tgt_feat.dim {
        return Err(FgrError::DimensionMismatch(src_feat.dim, tgt_feat.dim));
    }
    let checks = [
        (
            "division_factor",
            o.division_factor,
            o.division_factor > 1.0,
        ),
        (
            "maximum_correspondence_distance",
            o.maximum_correspondence_distance,
            o.maximum_correspondence_distance > 0.0,
        ),
        (
            "tuple_scale",
            o.tuple_scale,
            o.tuple_scale > 0.0 && o.tuple_scale < 1.0,
        ),
    ];
    for (name, value, ok) in checks {
        if !(ok && value.is_finite()) {
            return Err(FgrError::BadOption { name, value });
        }
    }
    Ok(())
}

mod solve;
use solve::{optimise, tuple_test};

#[cfg(test)]
mod tests;
