//! Pinhole camera intrinsics (OpenCV convention: +Z forward, +Y down, pixel centres at
//! integer coordinates).
//!
//! A camera-frame point `(x, y, z)` with `z > 0` lands at column `u = fx·x/z + cx` and row
//! `v = fy·y/z + cy`; pixel `(u, v)` is the square `[u − ½, u + ½) × [v − ½, v + ½)`.

use glam::{Vec2, Vec3};

/// Where the camera that saw an observation is, in the observation's frame: what tells
/// the side of a model it can see (ICP refinement, PPF's re-scoring).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Viewpoint {
    /// The frame's origin: the observation is in the camera frame (depth back-projection).
    #[default]
    Origin,
    /// Elsewhere, e.g. `−centre / scale` for a target centred and scaled by guideline 1.
    At(Vec3),
    /// No single camera (merged scans, ModelNet's partial crops): every model point counts.
    Unknown,
}

impl Viewpoint {
    /// The camera centre, when known.
    pub fn eye(self) -> Option<Vec3> {
        match self {
            Self::Origin => Some(Vec3::ZERO),
            Self::At(p) => Some(p),
            Self::Unknown => None,
        }
    }
}

/// `K = [fx, 0, cx; 0, fy, cy; 0, 0, 1]` (focal lengths and principal point in pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

/// A `K` matrix that is not a zero-skew pinhole camera.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    #[error("K has {0} numbers, expected 9 (row-major 3×3)")]
    Length(usize),
    #[error("K has a non-finite entry at index {0}")]
    NonFinite(usize),
    #[error("K has fx = {fx}, fy = {fy}; focal lengths must be positive")]
    NonPositiveFocal { fx: f64, fy: f64 },
    #[error(
        "K[{index}] = {value}, expected 0 (zero skew, pinhole layout [fx,0,cx, 0,fy,cy, 0,0,1])"
    )]
    NotZero { index: usize, value: f64 },
    #[error("K[8] = {0}, expected 1 (last row 0 0 1)")]
    LastRow(f64),
}

impl Intrinsics {
    /// Intrinsics from their four numbers (no validation; see [`Intrinsics::from_k_row_major`]).
    pub fn new(fx: f32, fy: f32, cx: f32, cy: f32) -> Self {
        Self { fx, fy, cx, cy }
    }

    /// From a row-major 3×3 `K` (BOP's `cam_K`). Requires 9 finite numbers, `fx, fy > 0`,
    /// zero skew (`K[1]`, `K[3]`, `K[6]`, `K[7]` within `1e-9·max(fx, fy)` of 0) and
    /// `K[8] = 1` (within 1e-9). A transposed (column-major) `K` fails the last-row check.
    pub fn from_k_row_major(k: &[f64]) -> Result<Self, CameraError> {
        if k.len() != 9 {
            return Err(CameraError::Length(k.len()));
        }
        if let Some(i) = k.iter().position(|x| !x.is_finite()) {
            return Err(CameraError::NonFinite(i));
        }
        let (fx, fy) = (k[0], k[4]);
        if !(fx > 0.0 && fy > 0.0) {
            return Err(CameraError::NonPositiveFocal { fx, fy });
        }
        let tol = 1e-9 * fx.max(fy);
        for index in [1, 3, 6, 7] {
            if k[index].abs() > tol {
                return Err(CameraError::NotZero {
                    index,
                    value: k[index],
                });
            }
        }
        if (k[8] - 1.0).abs() > 1e-9 {
            return Err(CameraError::LastRow(k[8]));
        }
        Ok(Self {
            fx: fx as f32,
            fy: fy as f32,
            cx: k[2] as f32,
            cy: k[5] as f32,
        })
    }

    /// Row-major `K`: `[fx, 0, cx, 0, fy, cy, 0, 0, 1]`.
    pub fn to_k_row_major(&self) -> [f64; 9] {
        let (fx, fy, cx, cy) = (
            self.fx as f64,
            self.fy as f64,
            self.cx as f64,
            self.cy as f64,
        );
        [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]
    }

    /// Pixel coordinates `(u, v)` (column, row) of a camera-frame point; `None` when the
    /// point is not in front of the camera (`z ≤ 0` or non-finite).
    pub fn project(&self, p: Vec3) -> Option<Vec2> {
        if !(p.z > 0.0) {
            return None;
        }
        let uv = Vec2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy);
        uv.is_finite().then_some(uv)
    }

    /// The camera-frame point at pixel `(u, v)` with depth (camera-frame `z`) `depth`.
    pub fn unproject(&self, u: f32, v: f32, depth: f32) -> Vec3 {
        Vec3::new(
            (u - self.cx) / self.fx * depth,
            (v - self.cy) / self.fy * depth,
            depth,
        )
    }

    /// Length of the viewing ray through `(u, v)` per unit of depth: `‖(x/z, y/z, 1)‖`.
    /// Multiply a depth by it to get the distance from the camera centre.
    pub fn ray_length_per_depth(&self, u: f32, v: f32) -> f32 {
        let x = (u - self.cx) / self.fx;
        let y = (v - self.cy) / self.fy;
        (x * x + y * y + 1.0).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LMO_K: [f64; 9] = [
        572.4114, 0.0, 325.2611, 0.0, 573.57043, 242.04899, 0.0, 0.0, 1.0,
    ];

    #[test]
    fn k_round_trip_and_values() {
        let k = Intrinsics::from_k_row_major(&LMO_K).unwrap();
        assert_eq!(k, Intrinsics::new(572.4114, 573.57043, 325.2611, 242.04899));
        let back = k.to_k_row_major();
        for (a, b) in back.iter().zip(&LMO_K) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
    }

    #[test]
    fn rejects_bad_k() {
        let mut t = LMO_K;
        t.swap(2, 6);
        t.swap(5, 7); // transposed
        assert_eq!(
            Intrinsics::from_k_row_major(&t),
            Err(CameraError::NotZero {
                index: 6,
                value: 325.2611
            })
        );
        assert_eq!(
            Intrinsics::from_k_row_major(&LMO_K[..8]),
            Err(CameraError::Length(8))
        );
        let mut s = LMO_K;
        s[1] = 0.5;
        assert!(matches!(
            Intrinsics::from_k_row_major(&s),
            Err(CameraError::NotZero { index: 1, .. })
        ));
        let mut f = LMO_K;
        f[4] = -1.0;
        assert!(matches!(
            Intrinsics::from_k_row_major(&f),
            Err(CameraError::NonPositiveFocal { .. })
        ));
        let mut n = LMO_K;
        n[2] = f64::NAN;
        assert_eq!(
            Intrinsics::from_k_row_major(&n),
            Err(CameraError::NonFinite(2))
        );
        let mut l = LMO_K;
        l[8] = 2.0;
        assert_eq!(
            Intrinsics::from_k_row_major(&l),
            Err(CameraError::LastRow(2.0))
        );
    }

    #[test]
    fn project_known_point_and_round_trip() {
        let k = Intrinsics::new(500.0, 400.0, 320.0, 240.0);
        // x = 0.1, y = −0.2 at z = 2: u = 500·0.05 + 320 = 345, v = 400·(−0.1) + 240 = 200.
        let uv = k.project(Vec3::new(0.1, -0.2, 2.0)).unwrap();
        assert!((uv - Vec2::new(345.0, 200.0)).length() < 1e-4);
        let p = k.unproject(uv.x, uv.y, 2.0);
        assert!((p - Vec3::new(0.1, -0.2, 2.0)).length() < 1e-6);
        assert_eq!(k.project(Vec3::new(1.0, 1.0, 0.0)), None);
        assert_eq!(k.project(Vec3::new(1.0, 1.0, -3.0)), None);
        // +Y down: a point below the optical axis has a larger row.
        assert!(k.project(Vec3::new(0.0, 1.0, 5.0)).unwrap().y > 240.0);
        assert!((k.ray_length_per_depth(320.0, 240.0) - 1.0).abs() < 1e-7);
        let len = k.ray_length_per_depth(345.0, 200.0);
        assert!((len - Vec3::new(0.05, -0.1, 1.0).length()).abs() < 1e-6);
    }
}
