//! Rigid transforms `b_from_a`: `x_b = R · x_a + t`.
//!
//! Names follow the `b_from_a` convention (`camera_from_model` maps model points into the
//! camera frame), so `camera_from_model * model_from_part` reads right to left.

use std::ops::Mul;

use glam::{DMat3, Mat3, Mat4, Quat, Vec3, Vec4};
use nalgebra::Matrix3;

/// A rotation and a translation. The rotation is kept as a matrix; constructors that take
/// arbitrary matrices check (or restore) orthonormality.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidTransform {
    pub rotation: Mat3,
    pub translation: Vec3,
}

/// A matrix that is not a rigid transform.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransformError {
    #[error("rotation is not orthonormal: ‖RᵀR − I‖ = {deviation:.3e} (tolerance {tolerance:.1e})")]
    NotOrthonormal { deviation: f32, tolerance: f32 },
    #[error("rotation has determinant {det:.4}; a proper rotation has +1")]
    Reflection { det: f32 },
    #[error("4×4 matrix has bottom row {row:?}; a rigid transform has [0, 0, 0, 1]")]
    NotAffine { row: [f32; 4] },
    #[error("transform has a non-finite entry")]
    NonFinite,
    #[error("expected {expected} numbers, got {got}")]
    Length { expected: usize, got: usize },
}

impl Default for RigidTransform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl RigidTransform {
    pub const IDENTITY: Self = Self {
        rotation: Mat3::IDENTITY,
        translation: Vec3::ZERO,
    };

    pub fn new(rotation: Mat3, translation: Vec3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    pub fn from_translation(translation: Vec3) -> Self {
        Self {
            rotation: Mat3::IDENTITY,
            translation,
        }
    }

    pub fn from_quat(rotation: Quat, translation: Vec3) -> Self {
        Self {
            rotation: Mat3::from_quat(rotation),
            translation,
        }
    }

    /// Rotation about a unit `axis` by `angle_rad`, then translation.
    pub fn from_axis_angle(axis: Vec3, angle_rad: f32, translation: Vec3) -> Self {
        Self::from_quat(
            Quat::from_axis_angle(axis.normalize(), angle_rad),
            translation,
        )
    }

    /// `R · p + t`.
    pub fn apply_point(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }

    /// `R · v` (directions and normals).
    pub fn apply_vector(&self, v: Vec3) -> Vec3 {
        self.rotation * v
    }

    /// `a_from_b` for `self = b_from_a`.
    pub fn inverse(&self) -> Self {
        let rt = self.rotation.transpose();
        Self {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// The nearest proper rotation to `self.rotation` (polar decomposition), same translation.
    /// Use after accumulating many products, or on slightly skewed input (BOP ground truth).
    pub fn orthonormalized(&self) -> Self {
        Self {
            rotation: nearest_rotation(self.rotation),
            translation: self.translation,
        }
    }

    /// 4×4 homogeneous matrix (glam stores it column-major: the JS/WebGPU layout).
    pub fn to_mat4(&self) -> Mat4 {
        Mat4::from_cols(
            self.rotation.x_axis.extend(0.0),
            self.rotation.y_axis.extend(0.0),
            self.rotation.z_axis.extend(0.0),
            self.translation.extend(1.0),
        )
    }

    /// Column-major `[f32; 16]`, as `Float32Array(16)` at the JS boundary.
    pub fn to_cols_array(&self) -> [f32; 16] {
        self.to_mat4().to_cols_array()
    }

    /// From a 4×4 homogeneous matrix; rejects non-rigid matrices (tolerance on `RᵀR − I`).
    pub fn from_mat4(m: Mat4, tolerance: f32) -> Result<Self, TransformError> {
        let row = m.row(3);
        if !m.is_finite() {
            return Err(TransformError::NonFinite);
        }
        if (row - Vec4::W).abs().max_element() > tolerance {
            return Err(TransformError::NotAffine {
                row: row.to_array(),
            });
        }
        let rotation = Mat3::from_mat4(m);
        check_rotation(rotation, tolerance)?;
        Ok(Self {
            rotation,
            translation: m.w_axis.truncate(),
        })
    }

    /// From a column-major `[f32; 16]` (the JS layout).
    pub fn from_cols_slice(m: &[f32], tolerance: f32) -> Result<Self, TransformError> {
        if m.len() != 16 {
            return Err(TransformError::Length {
                expected: 16,
                got: m.len(),
            });
        }
        Self::from_mat4(Mat4::from_cols_slice(m), tolerance)
    }

    /// From BOP's row-major `R` (9 numbers) and `t` (3), e.g. `cam_R_m2c`, `cam_t_m2c`.
    /// BOP rotations are not exactly orthonormal (LM-O object 8: det 1.0029), so this
    /// checks with `tolerance` and keeps the matrix as given.
    pub fn from_row_major(r: &[f64], t: &[f64], tolerance: f32) -> Result<Self, TransformError> {
        if r.len() != 9 {
            return Err(TransformError::Length {
                expected: 9,
                got: r.len(),
            });
        }
        if t.len() != 3 {
            return Err(TransformError::Length {
                expected: 3,
                got: t.len(),
            });
        }
        let rf: Vec<f32> = r.iter().map(|&x| x as f32).collect();
        // glam's from_cols_slice reads columns; a row-major slice read as columns is Rᵀ.
        let rotation = Mat3::from_cols_slice(&rf).transpose();
        if !rotation.is_finite() || t.iter().any(|x| !x.is_finite()) {
            return Err(TransformError::NonFinite);
        }
        check_rotation(rotation, tolerance)?;
        Ok(Self {
            rotation,
            translation: Vec3::new(t[0] as f32, t[1] as f32, t[2] as f32),
        })
    }

    /// Row-major rotation (9) and translation (3), BOP's layout.
    pub fn to_row_major(&self) -> ([f32; 9], [f32; 3]) {
        (
            self.rotation.transpose().to_cols_array(),
            self.translation.to_array(),
        )
    }

    /// Rotation angle of `self⁻¹ · other` in degrees and translation distance.
    pub fn difference(&self, other: &Self) -> (f32, f32) {
        (
            rotation_error_deg(self.rotation, other.rotation),
            (self.translation - other.translation).length(),
        )
    }
}

/// Checks `‖RᵀR − I‖_max ≤ tolerance` and `det R > 0`.
pub fn check_rotation(r: Mat3, tolerance: f32) -> Result<(), TransformError> {
    let e = r.transpose() * r - Mat3::IDENTITY;
    let deviation = e
        .x_axis
        .abs()
        .max(e.y_axis.abs())
        .max(e.z_axis.abs())
        .max_element();
    if !deviation.is_finite() {
        return Err(TransformError::NonFinite);
    }
    if deviation > tolerance {
        return Err(TransformError::NotOrthonormal {
            deviation,
            tolerance,
        });
    }
    let det = r.determinant();
    if det <= 0.0 {
        return Err(TransformError::Reflection { det });
    }
    Ok(())
}

/// The proper rotation nearest to `m` in the Frobenius norm (polar part of the SVD).
pub fn nearest_rotation(m: Mat3) -> Mat3 {
    let m = m.as_dmat3();
    let a = Matrix3::from_column_slice(&m.to_cols_array());
    let svd = a.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => {
            let d = (u * v_t).determinant().signum();
            let r = u * Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, d)) * v_t;
            DMat3::from_cols_slice(r.as_slice()).as_mat3()
        }
        _ => Mat3::IDENTITY,
    }
}

/// Angle of `M = R̂ᵀ R_gt` in degrees.
///
/// On rotations this equals the paper's `acos(clamp((tr M − 1) / 2))`, but it is computed as
/// `atan2(‖skew(M)‖, (tr M − 1)/2)`, which keeps full precision near 0° (the `acos` form in
/// f32 cannot resolve angles below about 0.03°) and needs no clamping for BOP ground-truth
/// rotations that are not exactly orthonormal (LM-O object 8 has det 1.0029).
pub fn rotation_error_deg(estimate: Mat3, truth: Mat3) -> f32 {
    let m = estimate.as_dmat3().transpose() * truth.as_dmat3();
    let cos = (m.x_axis.x + m.y_axis.y + m.z_axis.z - 1.0) / 2.0;
    let axis = glam::DVec3::new(
        m.y_axis.z - m.z_axis.y,
        m.z_axis.x - m.x_axis.z,
        m.x_axis.y - m.y_axis.x,
    );
    let sin = axis.length() / 2.0;
    sin.atan2(cos).to_degrees() as f32
}

/// `c_from_b * b_from_a = c_from_a`.
impl Mul for RigidTransform {
    type Output = RigidTransform;
    fn mul(self, rhs: RigidTransform) -> RigidTransform {
        RigidTransform {
            rotation: self.rotation * rhs.rotation,
            translation: self.rotation * rhs.translation + self.translation,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn arb_transform() -> impl Strategy<Value = RigidTransform> {
        (
            prop::array::uniform3(-1.0f32..1.0),
            -3.1f32..3.1,
            prop::array::uniform3(-100.0f32..100.0),
        )
            .prop_filter("axis not tiny", |(a, _, _)| Vec3::from(*a).length() > 0.1)
            .prop_map(|(a, angle, t)| RigidTransform::from_axis_angle(a.into(), angle, t.into()))
    }

    proptest! {
        #[test]
        fn inverse_composes_to_identity(a in arb_transform(), p in prop::array::uniform3(-50.0f32..50.0)) {
            let p = Vec3::from(p);
            let back = (a.inverse() * a).apply_point(p);
            prop_assert!((back - p).length() < 1e-3);
        }

        #[test]
        fn composition_matches_sequential_application(
            a in arb_transform(), b in arb_transform(), p in prop::array::uniform3(-50.0f32..50.0)
        ) {
            let p = Vec3::from(p);
            let direct = (b * a).apply_point(p);
            let sequential = b.apply_point(a.apply_point(p));
            prop_assert!((direct - sequential).length() < 1e-3);
        }

        #[test]
        fn mat4_and_row_major_round_trips(a in arb_transform()) {
            let m = RigidTransform::from_cols_slice(&a.to_cols_array(), 1e-4).unwrap();
            prop_assert!((m.rotation - a.rotation).abs_diff_eq(Mat3::ZERO, 1e-6));
            let (r, t) = a.to_row_major();
            let r64: Vec<f64> = r.iter().map(|&x| x as f64).collect();
            let t64: Vec<f64> = t.iter().map(|&x| x as f64).collect();
            let b = RigidTransform::from_row_major(&r64, &t64, 1e-4).unwrap();
            prop_assert!(b.rotation.abs_diff_eq(a.rotation, 1e-6));
            prop_assert!(b.translation.abs_diff_eq(a.translation, 1e-6));
        }
    }

    #[test]
    fn row_major_layout_is_rows() {
        // 90° about z: x → y. Row-major R = [0,-1,0, 1,0,0, 0,0,1].
        let r = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let t = RigidTransform::from_row_major(&r, &[1.0, 2.0, 3.0], 1e-6).unwrap();
        assert!(
            t.apply_point(Vec3::X)
                .abs_diff_eq(Vec3::new(1.0, 3.0, 3.0), 1e-6)
        );
        // Column-major 4x4: translation in the last four numbers.
        assert_eq!(&t.to_cols_array()[12..], &[1.0, 2.0, 3.0, 1.0]);
    }

    #[test]
    fn rejects_non_rigid_matrices() {
        let scaled = Mat4::from_scale(Vec3::splat(2.0));
        assert!(matches!(
            RigidTransform::from_mat4(scaled, 1e-4),
            Err(TransformError::NotOrthonormal { .. })
        ));
        let mirror = Mat4::from_scale(Vec3::new(1.0, 1.0, -1.0));
        assert!(matches!(
            RigidTransform::from_mat4(mirror, 1e-4),
            Err(TransformError::Reflection { .. })
        ));
        let mut proj = Mat4::IDENTITY;
        proj.x_axis.w = 0.5;
        assert!(matches!(
            RigidTransform::from_mat4(proj, 1e-4),
            Err(TransformError::NotAffine { .. })
        ));
        assert!(matches!(
            RigidTransform::from_cols_slice(&[0.0; 15], 1e-4),
            Err(TransformError::Length {
                expected: 16,
                got: 15
            })
        ));
    }

    #[test]
    fn nearest_rotation_fixes_skew() {
        let r = Mat3::from_axis_angle(Vec3::X, 0.3) * 1.003;
        let n = nearest_rotation(r);
        assert!((n.determinant() - 1.0).abs() < 1e-5);
        assert!(n.abs_diff_eq(Mat3::from_axis_angle(Vec3::X, 0.3), 1e-4));
    }

    #[test]
    fn rotation_error_of_known_rotations() {
        let r = Mat3::from_rotation_z(std::f32::consts::FRAC_PI_2);
        assert!((rotation_error_deg(r, Mat3::IDENTITY) - 90.0).abs() < 1e-4);
        assert!((rotation_error_deg(Mat3::IDENTITY, r) - 90.0).abs() < 1e-4);
        let half_turn =
            Mat3::from_axis_angle(Vec3::new(1.0, 1.0, 0.0).normalize(), std::f32::consts::PI);
        assert!((rotation_error_deg(half_turn, Mat3::IDENTITY) - 180.0).abs() < 1e-3);
        let tiny = Mat3::from_rotation_x(1e-3f32.to_radians());
        assert!((rotation_error_deg(tiny, Mat3::IDENTITY) - 1e-3).abs() < 1e-5);
        // A slightly skewed ground truth (det > 1) still gives a finite, tiny error.
        let skewed = Mat3::IDENTITY * 1.001;
        let e = rotation_error_deg(Mat3::IDENTITY, skewed);
        assert!(e.is_finite() && e < 1e-3);
    }
}
