//! Weighted Kabsch / Procrustes: the rigid transform that best maps source points onto
//! target points in the weighted least-squares sense, with the reflection fix.
//!
//! With centroids `μ_s, μ_t` and `H = Σ wᵢ (sᵢ − μ_s)(tᵢ − μ_t)ᵀ = U Σ Vᵀ`, the rotation is
//! `R = V · diag(1, 1, d) · Uᵀ`, `d = sign det(V Uᵀ)` (Umeyama 1991, eq. 39–40), and
//! `t = μ_t − R μ_s`. The 3×3 SVD is nalgebra's, in f64.

use glam::{DMat3, DVec3, Vec3};
use nalgebra::Matrix3;

use crate::transform::RigidTransform;
pub use crate::transform::nearest_rotation;

/// Why a rigid fit is not determined by the input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KabschError {
    #[error("source has {source_len} points but target has {target_len}")]
    LengthMismatch {
        source_len: usize,
        target_len: usize,
    },
    #[error("{weights} weights for {points} point pairs")]
    WeightCount { weights: usize, points: usize },
    #[error("need at least 3 point pairs with positive weight, got {0}")]
    TooFewPoints(usize),
    #[error("weight {index} is {value}; weights must be finite and non-negative")]
    BadWeight { index: usize, value: f32 },
    #[error("all weights are zero")]
    ZeroWeights,
    #[error("points are collinear or coincident: the rotation about their line is undetermined")]
    Degenerate,
    #[error("input has a non-finite coordinate")]
    NonFinite,
}

/// Unweighted fit: `target_from_source` with `target ≈ R · source + t`.
pub fn kabsch(source: &[Vec3], target: &[Vec3]) -> Result<RigidTransform, KabschError> {
    weighted_kabsch(source, target, None)
}

/// Weighted fit. `weights`, when given, has one non-negative entry per pair; pairs with
/// zero weight are ignored. Errors on fewer than 3 weighted pairs, all-zero weights, and
/// collinear configurations.
pub fn weighted_kabsch(
    source: &[Vec3],
    target: &[Vec3],
    weights: Option<&[f32]>,
) -> Result<RigidTransform, KabschError> {
    if source.len() != target.len() {
        return Err(KabschError::LengthMismatch {
            source_len: source.len(),
            target_len: target.len(),
        });
    }
    if let Some(w) = weights {
        if w.len() != source.len() {
            return Err(KabschError::WeightCount {
                weights: w.len(),
                points: source.len(),
            });
        }
        if let Some((index, &value)) = w
            .iter()
            .enumerate()
            .find(|(_, x)| !x.is_finite() || **x < 0.0)
        {
            return Err(KabschError::BadWeight { index, value });
        }
    }
    if source.iter().chain(target).any(|p| !p.is_finite()) {
        return Err(KabschError::NonFinite);
    }
    let weight = |i: usize| weights.map_or(1.0, |w| w[i] as f64);
    let active = (0..source.len()).filter(|&i| weight(i) > 0.0).count();
    if weights.is_some() && active == 0 && !source.is_empty() {
        return Err(KabschError::ZeroWeights);
    }
    if active < 3 {
        return Err(KabschError::TooFewPoints(active));
    }

    let total: f64 = (0..source.len()).map(weight).sum();
    let (mut mu_s, mut mu_t) = (DVec3::ZERO, DVec3::ZERO);
    for i in 0..source.len() {
        mu_s += weight(i) * source[i].as_dvec3();
        mu_t += weight(i) * target[i].as_dvec3();
    }
    mu_s /= total;
    mu_t /= total;

    let mut h = Matrix3::<f64>::zeros();
    let mut spread = 0.0;
    for i in 0..source.len() {
        let w = weight(i);
        let s = source[i].as_dvec3() - mu_s;
        let t = target[i].as_dvec3() - mu_t;
        spread += w * (s.length_squared() + t.length_squared());
        h += w
            * nalgebra::Vector3::new(s.x, s.y, s.z)
            * nalgebra::Vector3::new(t.x, t.y, t.z).transpose();
    }

    let svd = h.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(KabschError::Degenerate);
    };
    let mut sv: Vec<f64> = svd.singular_values.iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    // The second singular value vanishes when all points lie on a line (or a point).
    if sv[0] <= f64::EPSILON * spread.max(1e-300) || sv[1] <= 1e-9 * sv[0] {
        return Err(KabschError::Degenerate);
    }
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, d)) * u.transpose();
    let rotation = DMat3::from_cols_slice(r.as_slice());
    let translation = mu_t - rotation * mu_s;
    Ok(RigidTransform {
        rotation: rotation.as_mat3(),
        translation: translation.as_vec3(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud() -> Vec<Vec3> {
        (0..20)
            .map(|i| {
                let f = i as f32;
                Vec3::new((f * 1.3).sin() * 2.0, (f * 0.7).cos(), f * 0.1 - 1.0)
            })
            .collect()
    }

    #[test]
    fn recovers_a_known_transform() {
        let truth = RigidTransform::from_axis_angle(
            Vec3::new(1.0, 2.0, -0.5),
            2.5,
            Vec3::new(0.3, -4.0, 10.0),
        );
        let src = cloud();
        let tgt: Vec<Vec3> = src.iter().map(|&p| truth.apply_point(p)).collect();
        let fit = kabsch(&src, &tgt).unwrap();
        let (rot_deg, dt) = fit.difference(&truth);
        assert!(rot_deg < 1e-3 && dt < 1e-4, "rot {rot_deg}° t {dt}");
    }

    #[test]
    fn three_points_are_enough() {
        let truth = RigidTransform::from_axis_angle(Vec3::Z, 1.0, Vec3::new(1.0, 0.0, 0.0));
        let src = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let tgt = src.map(|p| truth.apply_point(p));
        let (rot_deg, dt) = kabsch(&src, &tgt).unwrap().difference(&truth);
        assert!(rot_deg < 1e-3 && dt < 1e-5);
    }

    #[test]
    fn never_returns_a_reflection() {
        // Target is the source mirrored in z: the best proper rotation has det +1.
        let src = cloud();
        let tgt: Vec<Vec3> = src.iter().map(|p| Vec3::new(p.x, p.y, -p.z)).collect();
        let fit = kabsch(&src, &tgt).unwrap();
        assert!((fit.rotation.determinant() - 1.0).abs() < 1e-5);
    }

    #[test]
    fn weights_select_the_inliers() {
        let truth = RigidTransform::from_axis_angle(Vec3::Y, 0.4, Vec3::new(0.0, 1.0, 0.0));
        let src = cloud();
        let mut tgt: Vec<Vec3> = src.iter().map(|&p| truth.apply_point(p)).collect();
        let mut w = vec![1.0; src.len()];
        for i in 0..5 {
            tgt[i] += Vec3::splat(50.0);
            w[i] = 0.0;
        }
        let (rot_deg, dt) = weighted_kabsch(&src, &tgt, Some(&w))
            .unwrap()
            .difference(&truth);
        assert!(rot_deg < 1e-3 && dt < 1e-4);
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        let line: Vec<Vec3> = (0..10).map(|i| Vec3::X * i as f32).collect();
        assert_eq!(kabsch(&line, &line), Err(KabschError::Degenerate));
        let same = vec![Vec3::ONE; 5];
        assert_eq!(kabsch(&same, &same), Err(KabschError::Degenerate));
        let src = cloud();
        assert_eq!(
            weighted_kabsch(&src, &src, Some(&vec![0.0; 20])),
            Err(KabschError::ZeroWeights)
        );
        assert_eq!(
            kabsch(&src[..2], &src[..2]),
            Err(KabschError::TooFewPoints(2))
        );
        assert!(matches!(
            kabsch(&src, &src[..3]),
            Err(KabschError::LengthMismatch { .. })
        ));
        let mut w = vec![1.0; 20];
        w[3] = -1.0;
        assert!(matches!(
            weighted_kabsch(&src, &src, Some(&w)),
            Err(KabschError::BadWeight { index: 3, .. })
        ));
        let mut nan = src.clone();
        nan[0].x = f32::NAN;
        assert_eq!(kabsch(&nan, &src), Err(KabschError::NonFinite));
    }
}
