//! Guideline 1 of the paper: normalise the model into `[-1, 1]³` and bring the observation
//! to the same scale.
//!
//! A [`Normalisation`] maps `x ↦ (x − centre) · scale`. The model's centre is its bounding-box
//! centre and its scale `s = 1 / max_i |x_i − centre|_∞` — the reciprocal of the largest
//! bounding-box half-extent, so the longest box side spans exactly `[-1, 1]` and every
//! coordinate lies in `[-1, 1]` (the two formulations coincide). The official ECCV code works
//! in metres instead (`models_scale = 0.001`, no per-object scale); this follows the paper's
//! guideline and DESIGN.md. The observation (camera frame) is centred on its own mean `c` — the
//! object's position is unknown before registration — and scaled by the *model's* `s`, so
//! shapes keep their relative size and a rigid motion stays rigid.

use glam::{DMat3, DVec3, Vec3};

use super::{PrepError, check_finite};
use crate::cloud::{self, PointCloud};
use crate::mesh::Mesh;
use crate::transform::RigidTransform;

/// The similarity `x_norm = (x − centre) · scale` (scale > 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Normalisation {
    pub centre: Vec3,
    pub scale: f32,
}

impl Normalisation {
    /// `(p − centre) · scale`.
    pub fn apply_point(&self, p: Vec3) -> Vec3 {
        (p - self.centre) * self.scale
    }

    /// `q / scale + centre`, the inverse of [`Self::apply_point`].
    pub fn invert_point(&self, q: Vec3) -> Vec3 {
        q / self.scale + self.centre
    }

    /// The cloud in normalised coordinates; normals are unchanged (the map is a positive
    /// scaling and a shift).
    pub fn apply(&self, c: &PointCloud) -> PointCloud {
        PointCloud {
            points: c.points.iter().map(|&p| self.apply_point(p)).collect(),
            normals: c.normals.clone(),
        }
    }

    /// The cloud back in original coordinates.
    pub fn invert(&self, c: &PointCloud) -> PointCloud {
        PointCloud {
            points: c.points.iter().map(|&p| self.invert_point(p)).collect(),
            normals: c.normals.clone(),
        }
    }
}

/// Normalisation of a model (guideline 1): bounding-box centre, scale `1 / max half-extent`.
///
/// Errors on an empty slice, a non-finite point, or coincident points (zero extent).
pub fn normalise_model(points: &[Vec3]) -> Result<Normalisation, PrepError> {
    check_finite(points)?;
    let (lo, hi) = cloud::bounds(points).ok_or(PrepError::Empty { what: "model" })?;
    let centre = (lo.as_dvec3() + hi.as_dvec3()) * 0.5;
    let half = ((hi.as_dvec3() - lo.as_dvec3()) * 0.5).max_element();
    if half <= 0.0 || half.is_nan() {
        return Err(PrepError::ZeroExtent { what: "model" });
    }
    Ok(Normalisation {
        centre: centre.as_vec3(),
        scale: (1.0 / half) as f32,
    })
}

/// [`normalise_model`] over a mesh's vertices.
pub fn normalise_mesh(mesh: &Mesh) -> Result<Normalisation, PrepError> {
    normalise_model(&mesh.vertices)
}

/// Normalisation of an observation: its own mean as the centre, the model's scale.
pub fn normalise_target(
    points: &[Vec3],
    model: &Normalisation,
) -> Result<Normalisation, PrepError> {
    check_finite(points)?;
    let centre = cloud::centroid(points).ok_or(PrepError::Empty { what: "target" })?;
    Ok(Normalisation {
        centre,
        scale: model.scale,
    })
}

/// The normalisations of a model and an observation, which share one scale, and the maps of
/// poses between normalised and original frames.
///
/// With `x_n = s (x − m)` (model) and `y_n = s (y − c)` (target), a pose
/// `y_n = R_n x_n + t_n` between normalised clouds is, in original units,
/// `y = R_n x + (c − R_n m + t_n / s)`: the rotation is unchanged and the map stays rigid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairNormalisation {
    model: Normalisation,
    target: Normalisation,
}

impl PairNormalisation {
    /// Normalises `model_points` ([`normalise_model`]) and `target_points`
    /// ([`normalise_target`] with the model's scale).
    pub fn new(model_points: &[Vec3], target_points: &[Vec3]) -> Result<Self, PrepError> {
        let model = normalise_model(model_points)?;
        let target = normalise_target(target_points, &model)?;
        Ok(Self { model, target })
    }

    /// The ablation of guideline 1 ([`super::PrepAblation::shared_scale`] off): the model as
    /// [`normalise_model`], the target on its own mean and scaled by its own extent
    /// (`1 / max |y − c|_∞`), so the clouds no longer share a unit.
    pub fn each_own_scale(
        model_points: &[Vec3],
        target_points: &[Vec3],
    ) -> Result<Self, PrepError> {
        Self::new(model_points, target_points)?.with_own_target_scale(target_points)
    }

    /// From a model normalisation and the target's centre (the scale is the model's).
    pub fn from_parts(model: Normalisation, target_centre: Vec3) -> Self {
        Self {
            model,
            target: Normalisation {
                centre: target_centre,
                scale: model.scale,
            },
        }
    }

    /// The same with the target, on its centre, scaled by its own extent (`1 / max |y −
    /// c|_∞` over `target_points`) instead of the model's scale: the ablation of guideline 1
    /// ([`Self::each_own_scale`] at inference, the training pairs' `PrepAblation`).
    pub fn with_own_target_scale(self, target_points: &[Vec3]) -> Result<Self, PrepError> {
        let half = target_points
            .iter()
            .map(|&p| (p - self.target.centre).abs().max_element())
            .fold(0.0f32, f32::max);
        if !(half > 0.0) {
            return Err(PrepError::ZeroExtent { what: "target" });
        }
        Ok(Self {
            target: Normalisation {
                scale: 1.0 / half,
                ..self.target
            },
            ..self
        })
    }

    pub fn model(&self) -> &Normalisation {
        &self.model
    }

    pub fn target(&self) -> &Normalisation {
        &self.target
    }

    /// `camera_from_model` in original units from `tgtnorm_from_srcnorm`:
    /// `T(c) · S(1/s) · tgtnorm_from_srcnorm · S(s) · T(−m)`, i.e. `R = R_n`,
    /// `t = c − R_n m + t_n / s_t` (computed in f64), `s_t` the target's scale. With one
    /// shared scale (the guideline) the map is exact and rigid; with
    /// [`Self::each_own_scale`] the normalised clouds differ by the scale `s_t / s_m`, which
    /// a rigid pose cannot hold: the rotation and the image of the model's centre are kept.
    pub fn to_original(&self, tgtnorm_from_srcnorm: &RigidTransform) -> RigidTransform {
        let r = tgtnorm_from_srcnorm.rotation.as_dmat3();
        let (m, c, s) = self.parts();
        let t = c - r * m + tgtnorm_from_srcnorm.translation.as_dvec3() / s;
        RigidTransform::new(tgtnorm_from_srcnorm.rotation, t.as_vec3())
    }

    /// The inverse of [`Self::to_original`]: `R_n = R`, `t_n = s_t (t − c + R m)`.
    pub fn to_normalised(&self, camera_from_model: &RigidTransform) -> RigidTransform {
        let r: DMat3 = camera_from_model.rotation.as_dmat3();
        let (m, c, s) = self.parts();
        let t = s * (camera_from_model.translation.as_dvec3() - c + r * m);
        RigidTransform::new(camera_from_model.rotation, t.as_vec3())
    }

    /// The model's centre, the target's centre and the target's scale (the model's, unless
    /// [`Self::each_own_scale`]).
    fn parts(&self) -> (DVec3, DVec3, f64) {
        (
            self.model.centre.as_dvec3(),
            self.target.centre.as_dvec3(),
            self.target.scale as f64,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kabsch::kabsch;
    use proptest::prelude::*;

    fn model_mm() -> Vec<Vec3> {
        (0..200)
            .map(|i| {
                let f = i as f32;
                Vec3::new(
                    40.0 * (f * 0.37).sin() + 12.0,
                    25.0 * (f * 0.71).cos() - 7.0,
                    0.3 * f - 30.0,
                )
            })
            .collect()
    }

    #[test]
    fn model_fits_the_unit_cube() {
        let pts = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(4.0, 2.0, -1.0),
            Vec3::new(2.0, 1.0, 1.0),
        ];
        let n = normalise_model(&pts).unwrap();
        assert_eq!(n.centre, Vec3::new(2.0, 1.0, 0.0));
        assert_eq!(n.scale, 0.5);
        let mapped: Vec<Vec3> = pts.iter().map(|&p| n.apply_point(p)).collect();
        assert_eq!(mapped[0], Vec3::new(-1.0, -0.5, 0.0));
        assert_eq!(mapped[1], Vec3::new(1.0, 0.5, -0.5));
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        assert_eq!(
            normalise_model(&[]),
            Err(PrepError::Empty { what: "model" })
        );
        assert_eq!(
            normalise_model(&[Vec3::ONE; 4]),
            Err(PrepError::ZeroExtent { what: "model" })
        );
        assert_eq!(
            normalise_model(&[Vec3::ONE, Vec3::new(f32::INFINITY, 0.0, 0.0)]),
            Err(PrepError::NonFinite { index: 1 })
        );
        let m = normalise_model(&model_mm()).unwrap();
        assert_eq!(
            normalise_target(&[], &m),
            Err(PrepError::Empty { what: "target" })
        );
        let mesh = Mesh::cuboid(Vec3::new(2.0, 4.0, 8.0));
        assert_eq!(normalise_mesh(&mesh).unwrap().scale, 0.25);
    }

    #[test]
    fn known_pose_round_trips_and_registration_in_normalised_frames_recovers_it() {
        let model = model_mm();
        let truth = RigidTransform::from_axis_angle(
            Vec3::new(1.0, -2.0, 0.5),
            2.8,
            Vec3::new(35.0, -60.0, 950.0),
        );
        let target: Vec<Vec3> = model.iter().map(|&p| truth.apply_point(p)).collect();
        let prep = PairNormalisation::new(&model, &target).unwrap();
        let src_n: Vec<Vec3> = model.iter().map(|&p| prep.model().apply_point(p)).collect();
        let tgt_n: Vec<Vec3> = target
            .iter()
            .map(|&p| prep.target().apply_point(p))
            .collect();

        // The truth expressed in normalised frames maps normalised model points onto
        // normalised target points, and denormalising reproduces the original target.
        let tn = prep.to_normalised(&truth);
        for ((&s, &t), &orig) in src_n.iter().zip(&tgt_n).zip(&target) {
            let moved = tn.apply_point(s);
            assert!((moved - t).length() < 1e-5, "{moved} vs {t}");
            assert!((prep.target().invert_point(moved) - orig).length() < 1e-3);
        }
        // Registering the normalised clouds and mapping back gives the truth.
        let fit = kabsch(&src_n, &tgt_n).unwrap();
        let (rot_deg, dt) = prep.to_original(&fit).difference(&truth);
        assert!(
            rot_deg < 1e-3 && dt < 1e-5 * 950.0,
            "rot {rot_deg}° dt {dt}"
        );
    }

    #[test]
    fn with_each_cloud_on_its_own_scale_the_rotation_and_the_centre_image_map_back() {
        // The target is half of the posed model (its own extent is smaller, so its scale
        // differs from the model's); the truth in normalised frames is then a similarity.
        let model = model_mm();
        let truth = RigidTransform::from_axis_angle(
            Vec3::new(0.2, 1.0, -0.4),
            1.1,
            Vec3::new(5.0, 8.0, 700.0),
        );
        let target: Vec<Vec3> = model
            .iter()
            .map(|&p| truth.apply_point(p))
            .filter(|p| p.x < truth.translation.x)
            .collect();
        let own = PairNormalisation::each_own_scale(&model, &target).unwrap();
        let shared = PairNormalisation::new(&model, &target).unwrap();
        assert_eq!(own.model(), shared.model());
        assert_eq!(own.target().centre, shared.target().centre);
        assert!((own.target().scale - own.model().scale).abs() > 1e-3 * own.model().scale);
        let back = own.to_original(&own.to_normalised(&truth));
        let (rot_deg, dt) = back.difference(&truth);
        assert!(rot_deg < 1e-3 && dt < 1e-3, "rot {rot_deg}° dt {dt}");
        // The normalised truth maps the model centre onto the target frame's image of it.
        let centre = own.model().centre;
        let via = own
            .to_normalised(&truth)
            .apply_point(own.model().apply_point(centre));
        let direct = own.target().apply_point(truth.apply_point(centre));
        assert!((via - direct).length() < 1e-4, "{via} vs {direct}");
        let flat = vec![Vec3::ONE; 5];
        assert_eq!(
            PairNormalisation::each_own_scale(&model, &flat),
            Err(PrepError::ZeroExtent { what: "target" })
        );
    }

    fn arb_pose() -> impl Strategy<Value = RigidTransform> {
        (
            prop::array::uniform3(-1.0f32..1.0),
            -3.1f32..3.1,
            prop::array::uniform3(-1000.0f32..1000.0),
        )
            .prop_filter("axis", |(a, _, _)| Vec3::from(*a).length() > 0.1)
            .prop_map(|(a, ang, t)| RigidTransform::from_axis_angle(a.into(), ang, t.into()))
    }

    proptest! {
        #[test]
        fn pose_maps_are_inverse(
            pose in arb_pose(),
            m in prop::array::uniform3(-100.0f32..100.0),
            c in prop::array::uniform3(-1000.0f32..1000.0),
            inv_s in 1.0f32..500.0,
        ) {
            let prep = PairNormalisation::from_parts(Normalisation { centre: m.into(), scale: 1.0 / inv_s }, c.into());
            let back = prep.to_original(&prep.to_normalised(&pose));
            prop_assert_eq!(back.rotation, pose.rotation);
            prop_assert!((back.translation - pose.translation).length() < 1e-5 * 2000.0);
            // Both maps agree with composing the similarities point by point.
            let tn = prep.to_normalised(&pose);
            let x = Vec3::new(3.0, -7.0, 11.0);
            let direct = prep.target().apply_point(pose.apply_point(x));
            let via = tn.apply_point(prep.model().apply_point(x));
            prop_assert!((direct - via).length() < 1e-4 * (1.0 + direct.length()));
        }

        #[test]
        fn normalise_then_denormalise_is_identity(
            p in prop::array::uniform3(-1000.0f32..1000.0),
            centre in prop::array::uniform3(-100.0f32..100.0),
            scale in 1e-3f32..10.0,
        ) {
            let n = Normalisation { centre: centre.into(), scale };
            let p = Vec3::from(p);
            prop_assert!((n.invert_point(n.apply_point(p)) - p).length() < 1e-5 * (1.0 + p.length()) * 10.0);
        }
    }
}
