//! Model-point distances: ADD, ADD-S (ADI), the model diameter and the `0.1 · diameter`
//! correctness test used for the paper's real-data tables (BOP protocol, Hinterstoisser et al.).

use glam::{DMat3, DVec3, Vec3};

use super::EvalError;
use super::metrics::{rotation_error_deg, translation_error};
pub use crate::cloud::model_diameter;
use crate::knn::KdIndex;
use crate::transform::RigidTransform;

/// Fraction of the diameter under which ADD / ADD-S counts as correct (ADD-0.1d).
pub const ADD_FRACTION: f32 = 0.1;

/// ADD: mean over model points of `‖(R̂ p + t̂) − (R p + t)‖`.
///
/// Computed as `‖(R̂ − R) p + (t̂ − t)‖` in f64, so large camera-frame translations (BOP: ~1 m
/// in mm) cost no precision. Returns NaN for empty `model_points` (which then fails
/// [`is_correct_add`]).
pub fn add(model_points: &[Vec3], est: &RigidTransform, gt: &RigidTransform) -> f32 {
    if model_points.is_empty() {
        return f32::NAN;
    }
    let dr: DMat3 = est.rotation.as_dmat3() - gt.rotation.as_dmat3();
    let dt: DVec3 = est.translation.as_dvec3() - gt.translation.as_dvec3();
    let sum: f64 = model_points
        .iter()
        .map(|p| (dr * p.as_dvec3() + dt).length())
        .sum();
    (sum / model_points.len() as f64) as f32
}

/// ADD-S (BOP's ADI): mean over ground-truth-posed points of the distance to the *nearest*
/// estimate-posed point — invariant to the object's symmetries.
///
/// The nearest-neighbour search runs in the model frame (`‖R p_i + t − R̂ p_j − t̂‖ =
/// ‖R̂ᵀ(R p_i + t − t̂) − p_j‖` for a rotation `R̂`) with [`KdIndex`], `O(n log n)`.
/// Errors on empty or non-finite model points.
pub fn add_s(
    model_points: &[Vec3],
    est: &RigidTransform,
    gt: &RigidTransform,
) -> Result<f32, EvalError> {
    if model_points.is_empty() {
        return Err(EvalError::Empty {
            what: "model points",
        });
    }
    let index = KdIndex::build(model_points)?;
    let est_rt = est.rotation.as_dmat3().transpose();
    let (r, t, t_est) = (
        gt.rotation.as_dmat3(),
        gt.translation.as_dvec3(),
        est.translation.as_dvec3(),
    );
    let mut sum = 0.0f64;
    for p in model_points {
        let q = est_rt * (r * p.as_dvec3() + t - t_est);
        let q32 = q.as_vec3();
        // A non-finite pose gives a non-finite query: report NaN rather than a bogus distance.
        let d = match index.nearest(q32) {
            Some(n) if q32.is_finite() => {
                let nearest = model_points.get(n.index).copied().unwrap_or(q32);
                (q - nearest.as_dvec3()).length()
            }
            _ => f64::NAN,
        };
        sum += d;
    }
    Ok((sum / model_points.len() as f64) as f32)
}

/// `add < fraction · diameter` (the paper and BOP use `fraction = 0.1`, [`ADD_FRACTION`]).
/// NaN never counts as correct.
pub fn is_correct_add(add: f32, diameter: f32, fraction: f32) -> bool {
    add < fraction * diameter
}

/// All errors of one pose estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseErrors {
    /// [`rotation_error_deg`] of the rotations.
    pub rotation_deg: f32,
    /// `‖t̂ − t_gt‖`, in the unit of the model.
    pub translation: f32,
    /// ADD, or ADD-S when `symmetric`.
    pub add: f32,
    /// Whether `add` is ADD-S.
    pub symmetric: bool,
    /// `add < 0.1 · diameter`.
    pub correct: bool,
}

/// Rotation and translation errors, ADD (or ADD-S for a `symmetric` object) and ADD-0.1d
/// correctness of `est` against `gt`. `diameter` is the model's (e.g. BOP `models_info`, or
/// [`model_diameter`]). Errors on empty or non-finite model points.
pub fn evaluate_pose(
    model_points: &[Vec3],
    diameter: f32,
    est: &RigidTransform,
    gt: &RigidTransform,
    symmetric: bool,
) -> Result<PoseErrors, EvalError> {
    if model_points.is_empty() {
        return Err(EvalError::Empty {
            what: "model points",
        });
    }
    let add = if symmetric {
        add_s(model_points, est, gt)?
    } else {
        add(model_points, est, gt)
    };
    Ok(PoseErrors {
        rotation_deg: rotation_error_deg(est.rotation, gt.rotation),
        translation: translation_error(est.translation, gt.translation),
        add,
        symmetric,
        correct: is_correct_add(add, diameter, ADD_FRACTION),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn circle(n: usize, radius: f32) -> Vec<Vec3> {
        (0..n)
            .map(|i| {
                let a = std::f32::consts::TAU * i as f32 / n as f32;
                Vec3::new(radius * a.cos(), radius * a.sin(), 0.0)
            })
            .collect()
    }

    fn some_pose() -> RigidTransform {
        RigidTransform::from_axis_angle(
            Vec3::new(0.2, 1.0, -0.3),
            1.1,
            Vec3::new(40.0, -25.0, 900.0),
        )
    }

    #[test]
    fn add_of_a_pure_translation_is_its_length() {
        let pts = circle(50, 30.0);
        let gt = some_pose();
        let est = RigidTransform::new(gt.rotation, gt.translation + Vec3::new(3.0, 4.0, 0.0));
        assert!((add(&pts, &est, &gt) - 5.0).abs() < 1e-4);
        assert!(add_s(&pts, &est, &gt).unwrap() <= 5.0 + 1e-4);
        assert_eq!(add(&pts, &gt, &gt), 0.0);
        assert!(add(&[], &gt, &gt).is_nan());
    }

    #[test]
    fn add_s_ignores_the_symmetry_that_add_penalises() {
        let pts = circle(360, 50.0);
        let gt = some_pose();
        // Rotating about the circle's axis by 90° maps the point set onto itself.
        let est =
            gt * RigidTransform::from_axis_angle(Vec3::Z, std::f32::consts::FRAC_PI_2, Vec3::ZERO);
        let a = add(&pts, &est, &gt);
        let s = add_s(&pts, &est, &gt).unwrap();
        assert!((a - 50.0 * 2f32.sqrt()).abs() < 1e-2, "ADD {a}");
        assert!(s < 1e-3, "ADD-S {s}");
        let d = model_diameter(&pts);
        let sym = evaluate_pose(&pts, d, &est, &gt, true).unwrap();
        let asym = evaluate_pose(&pts, d, &est, &gt, false).unwrap();
        assert!(sym.correct && !asym.correct);
        assert!((sym.rotation_deg - 90.0).abs() < 1e-3 && sym.translation < 1e-3);
        assert!(!asym.symmetric && asym.add == a);
        assert!(matches!(
            add_s(&[], &est, &gt),
            Err(EvalError::Empty { .. })
        ));
        assert!(evaluate_pose(&[], d, &est, &gt, false).is_err());
    }

    #[test]
    fn correctness_threshold() {
        assert!(is_correct_add(9.9, 100.0, 0.1));
        assert!(!is_correct_add(10.0, 100.0, 0.1));
        assert!(!is_correct_add(f32::NAN, 100.0, 0.1));
    }

    #[test]
    fn diameter_of_known_shapes() {
        let mut cube = Vec::new();
        for i in 0..8 {
            cube.push(
                Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32) * 2.0,
            );
        }
        cube.push(Vec3::ONE);
        assert!((model_diameter(&cube) - 2.0 * 3f32.sqrt()).abs() < 1e-6);
        assert!((model_diameter(&circle(100, 3.0)) - 6.0).abs() < 1e-5);
        assert_eq!(model_diameter(&[Vec3::ONE]), 0.0);
        assert_eq!(model_diameter(&[]), 0.0);
    }

    proptest! {
        #[test]
        fn diameter_matches_brute_force(pts in prop::collection::vec(prop::array::uniform3(-10.0f32..10.0), 2..120)) {
            let pts: Vec<Vec3> = pts.into_iter().map(Vec3::from).collect();
            let mut brute = 0.0f32;
            for a in &pts {
                for b in &pts {
                    brute = brute.max(a.distance(*b));
                }
            }
            prop_assert!((model_diameter(&pts) - brute).abs() < 1e-4);
        }

        #[test]
        fn add_s_never_exceeds_add(
            axis in prop::array::uniform3(-1.0f32..1.0), angle in -3.0f32..3.0,
            dt in prop::array::uniform3(-5.0f32..5.0),
        ) {
            prop_assume!(Vec3::from(axis).length() > 0.1);
            let pts: Vec<Vec3> = (0..60).map(|i| {
                let f = i as f32;
                Vec3::new((f * 0.9).sin() * 8.0, (f * 0.4).cos() * 5.0, f * 0.2)
            }).collect();
            let gt = some_pose();
            let est = RigidTransform::from_axis_angle(axis.into(), angle, Vec3::from(dt)) * gt;
            let (a, s) = (add(&pts, &est, &gt), add_s(&pts, &est, &gt).unwrap());
            prop_assert!(s <= a + 1e-3, "ADD-S {} > ADD {}", s, a);
        }
    }
}
