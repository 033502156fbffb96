//! Random poses: the paper's two Euler ranges and uniform SO(3).
//!
//! Euler convention (checked against `WangYueFt/dcp`, `data.py`): DCP draws three angles and
//! builds `R_ab = Rx · Ry · Rz` (the same matrix as scipy's `Rotation.from_euler('zyx',
//! [az, ay, ax])`, which it applies to the points), so a point is turned about `z` first, then
//! `y`, then `x`, all about the fixed axes. [`euler_xyz`] builds that matrix and
//! [`euler_xyz_angles`] inverts it.
//!
//! - [`RotationRange::ModelNet45`]: each angle in `[0°, 45°]` (DCP's `np.pi / factor`, factor
//!   4), with translation in `[-0.5, 0.5]³` — the ModelNet protocol of Tables 1–4 of the paper.
//! - [`RotationRange::Full`]: `x, z ∈ [-180°, 180°]`, `y ∈ [-90°, 90°]` (the `R_min`/`R_max`
//!   of the official ECCV code, `MatchNorm` `utils/data.py`). It covers all of SO(3), but not
//!   uniformly: uniform Euler angles crowd rotations near `y = ±90°`.
//! - [`RotationRange::UniformSo3`]: Haar-uniform rotations from Shoemake's quaternions.

use glam::{Mat3, Quat, Vec3};
use rand::Rng;

use crate::transform::RigidTransform;

/// Per-axis Euler angle bounds in degrees, `lo[i] ≤ angle_i ≤ hi[i]` for `(x, y, z)`,
/// composed as `Rx · Ry · Rz` ([`euler_xyz`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EulerRange {
    pub lo_deg: [f32; 3],
    pub hi_deg: [f32; 3],
}

/// Which rotations a pose sampler draws (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RotationRange {
    /// Each Euler angle uniform in `[0°, 45°]` (DCP / PRNet ModelNet protocol).
    ModelNet45,
    /// `x, z` uniform in `[-180°, 180°]`, `y` in `[-90°, 90°]` (the paper's full range).
    Full,
    /// Uniform on SO(3) (Shoemake 1992, "Uniform random rotations").
    UniformSo3,
    /// Any other per-axis Euler box.
    Euler(EulerRange),
}

impl RotationRange {
    /// The Euler box of this range; `None` for [`RotationRange::UniformSo3`].
    pub fn euler_range(&self) -> Option<EulerRange> {
        match *self {
            Self::ModelNet45 => Some(EulerRange {
                lo_deg: [0.0; 3],
                hi_deg: [45.0; 3],
            }),
            Self::Full => Some(EulerRange {
                lo_deg: [-180.0, -90.0, -180.0],
                hi_deg: [180.0, 90.0, 180.0],
            }),
            Self::UniformSo3 => None,
            Self::Euler(r) => Some(r),
        }
    }

    /// One rotation from this range.
    pub fn sample(&self, rng: &mut impl Rng) -> Mat3 {
        match self.euler_range() {
            Some(r) => euler_xyz(sample_euler_deg(&r, rng) * (std::f32::consts::PI / 180.0)),
            None => Mat3::from_quat(uniform_quat(rng)),
        }
    }
}

/// Euler angles in degrees drawn uniformly from `range` (x, then y, then z).
pub fn sample_euler_deg(range: &EulerRange, rng: &mut impl Rng) -> Vec3 {
    let mut a = [0.0f32; 3];
    for ((v, lo), hi) in a.iter_mut().zip(range.lo_deg).zip(range.hi_deg) {
        *v = uniform(rng, lo, hi);
    }
    Vec3::from_array(a)
}

/// `Rx(a.x) · Ry(a.y) · Rz(a.z)`, angles in radians (DCP's `R_ab`).
pub fn euler_xyz(angles_rad: Vec3) -> Mat3 {
    Mat3::from_rotation_x(angles_rad.x)
        * Mat3::from_rotation_y(angles_rad.y)
        * Mat3::from_rotation_z(angles_rad.z)
}

/// The angles `(x, y, z)` in radians with `euler_xyz(a) = r`, `y ∈ [-90°, 90°]`,
/// `x, z ∈ (-180°, 180°]` (`r[0][2] = sin y`, `tan z = −r01 / r00`, `tan x = −r12 / r22`).
pub fn euler_xyz_angles(r: Mat3) -> Vec3 {
    // glam stores columns: r[row][col] is `<col>_axis.<row>`.
    let y = r.z_axis.x.clamp(-1.0, 1.0).asin();
    let z = (-r.y_axis.x).atan2(r.x_axis.x);
    let x = (-r.z_axis.y).atan2(r.z_axis.z);
    Vec3::new(x, y, z)
}

/// A Haar-uniform unit quaternion (Shoemake): with `u1, u2, u3 ~ U[0, 1)`,
/// `q = (√(1−u1) sin 2πu2, √(1−u1) cos 2πu2, √u1 sin 2πu3, √u1 cos 2πu3)`.
pub fn uniform_quat(rng: &mut impl Rng) -> Quat {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let tau = std::f64::consts::TAU;
    let q = glam::DQuat::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    );
    q.normalize().as_quat()
}

/// Per-axis translation bounds (the unit of the scene: normalised model units here).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TranslationRange {
    pub lo: Vec3,
    pub hi: Vec3,
}

impl TranslationRange {
    /// `[-0.5, 0.5]³`, DCP's ModelNet translations.
    pub const MODELNET: Self = Self {
        lo: Vec3::splat(-0.5),
        hi: Vec3::splat(0.5),
    };

    /// One translation, each axis uniform in its bounds.
    pub fn sample(&self, rng: &mut impl Rng) -> Vec3 {
        Vec3::new(
            uniform(rng, self.lo.x, self.hi.x),
            uniform(rng, self.lo.y, self.hi.y),
            uniform(rng, self.lo.z, self.hi.z),
        )
    }
}

/// A rotation range and a translation range: draws rotation first, then translation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseSampler {
    pub rotation: RotationRange,
    pub translation: TranslationRange,
}

impl PoseSampler {
    /// The ModelNet protocol with the given rotation range and `[-0.5, 0.5]³` translations.
    pub fn modelnet(rotation: RotationRange) -> Self {
        Self {
            rotation,
            translation: TranslationRange::MODELNET,
        }
    }

    /// One pose `b_from_a`.
    pub fn sample(&self, rng: &mut impl Rng) -> RigidTransform {
        let rotation = self.rotation.sample(rng);
        RigidTransform::new(rotation, self.translation.sample(rng))
    }
}

/// `lo + (hi − lo) · u` with `u ~ U[0, 1)` (the same numbers on every platform).
pub(crate) fn uniform(rng: &mut impl Rng, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * rng.random::<f32>()
}

#[cfg(test)]
mod tests;
