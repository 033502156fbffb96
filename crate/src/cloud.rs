//! Point clouds: positions with optional per-point normals.

use glam::{DVec3, Vec3};

use crate::transform::RigidTransform;

/// A set of 3D points, optionally with one unit normal per point.
///
/// Invariant: when `normals` is `Some`, it has exactly `points.len()` entries.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    pub points: Vec<Vec3>,
    pub normals: Option<Vec<Vec3>>,
}

impl PointCloud {
    /// A cloud of positions only.
    pub fn new(points: Vec<Vec3>) -> Self {
        Self {
            points,
            normals: None,
        }
    }

    /// A cloud with normals.
    ///
    /// # Panics
    /// If the two vectors differ in length (a programming error, not an input error).
    pub fn with_normals(points: Vec<Vec3>, normals: Vec<Vec3>) -> Self {
        assert_eq!(points.len(), normals.len(), "one normal per point");
        Self {
            points,
            normals: Some(normals),
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Mean of the points; `None` for an empty cloud.
    pub fn centroid(&self) -> Option<Vec3> {
        centroid(&self.points)
    }

    /// Axis-aligned bounds `(min, max)`; `None` for an empty cloud.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        bounds(&self.points)
    }

    /// The points at `indices`, normals carried along.
    pub fn select(&self, indices: &[usize]) -> PointCloud {
        PointCloud {
            points: indices.iter().map(|&i| self.points[i]).collect(),
            normals: self
                .normals
                .as_ref()
                .map(|n| indices.iter().map(|&i| n[i]).collect()),
        }
    }

    /// The points whose normals face a camera at `eye` (frame `c`) when this cloud is moved
    /// by `c_from_self` (`n · (p − eye) < 0` there): the side of a model a depth camera can
    /// see, less self-occlusion. A cloud without normals, or no `eye`, returns it whole.
    pub fn facing_camera(&self, c_from_self: &RigidTransform, eye: Option<Vec3>) -> PointCloud {
        let Some(eye) = eye else {
            return self.clone();
        };
        let Some(normals) = self.normals.as_ref() else {
            return self.clone();
        };
        let keep: Vec<usize> = (0..self.len())
            .filter(|&i| {
                let p = c_from_self.apply_point(self.points[i]);
                c_from_self.apply_vector(normals[i]).dot(p - eye) < 0.0
            })
            .collect();
        self.select(&keep)
    }

    /// This cloud moved by `b_from_a` (points and normals), expressed in frame `b`.
    pub fn transformed(&self, b_from_a: &RigidTransform) -> PointCloud {
        PointCloud {
            points: self
                .points
                .iter()
                .map(|&p| b_from_a.apply_point(p))
                .collect(),
            normals: self
                .normals
                .as_ref()
                .map(|n| n.iter().map(|&v| b_from_a.apply_vector(v)).collect()),
        }
    }

    /// Points as a flat `[x0, y0, z0, x1, …]` array (the JS boundary layout).
    pub fn to_flat(&self) -> Vec<f32> {
        flatten(&self.points)
    }
}

/// Mean of `points`; `None` when empty.
pub fn centroid(points: &[Vec3]) -> Option<Vec3> {
    if points.is_empty() {
        return None;
    }
    // Accumulate in f64: clouds in millimetres with 10^5 points lose digits in f32.
    let sum = points
        .iter()
        .fold(glam::DVec3::ZERO, |acc, p| acc + p.as_dvec3());
    Some((sum / points.len() as f64).as_vec3())
}

/// Axis-aligned bounds `(min, max)`; `None` when empty.
pub fn bounds(points: &[Vec3]) -> Option<(Vec3, Vec3)> {
    let first = *points.first()?;
    Some(
        points
            .iter()
            .fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))),
    )
}

/// `[x0, y0, z0, x1, …]` from points.
pub fn flatten(points: &[Vec3]) -> Vec<f32> {
    points.iter().flat_map(|p| p.to_array()).collect()
}

/// Points from `[x0, y0, z0, x1, …]`; `None` when the length is not a multiple of 3.
pub fn unflatten(xyz: &[f32]) -> Option<Vec<Vec3>> {
    if xyz.len() % 3 != 0 {
        return None;
    }
    Some(xyz.chunks_exact(3).map(Vec3::from_slice).collect())
}

/// Largest distance between two of `points` (0 for fewer than two).
///
/// Exact up to float rounding: pairs are visited in order of decreasing distance from the
/// centroid and pruned with `‖a − b‖ ≤ ‖a − c‖ + ‖b − c‖` against the best distance so far
/// (seeded by two farthest-point sweeps). Typically near-linear after the `O(n log n)` sort;
/// the worst case (points on a sphere about their centroid) is the full `O(n²)`, fine for a
/// few thousand points. BOP's `models_info.json` diameters are the same quantity over the
/// mesh vertices.
pub fn model_diameter(points: &[Vec3]) -> f32 {
    if points.len() < 2 {
        return 0.0;
    }
    let pts: Vec<DVec3> = points.iter().map(|p| p.as_dvec3()).collect();
    let centre = pts.iter().copied().sum::<DVec3>() / pts.len() as f64;
    let farthest_from = |a: DVec3| {
        pts.iter().copied().fold((0.0f64, a), |best, p| {
            let d = p.distance(a);
            if d > best.0 { (d, p) } else { best }
        })
    };
    let (_, a) = farthest_from(pts.first().copied().unwrap_or(centre));
    let (mut best, b) = farthest_from(a);
    best = best.max(farthest_from(b).0);

    let mut by_radius: Vec<(f64, DVec3)> = pts.iter().map(|&p| (p.distance(centre), p)).collect();
    by_radius.sort_by(|x, y| y.0.total_cmp(&x.0));
    let slack = 1.0 + 1e-9;
    for (i, &(ri, pi)) in by_radius.iter().enumerate() {
        if 2.0 * ri * slack <= best {
            break;
        }
        for &(rj, pj) in by_radius.iter().skip(i + 1) {
            if (ri + rj) * slack <= best {
                break;
            }
            best = best.max(pi.distance(pj));
        }
    }
    best as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centroid_and_bounds_of_a_box() {
        let pts = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(2.0, 4.0, -6.0)];
        assert_eq!(centroid(&pts), Some(Vec3::new(1.0, 2.0, -3.0)));
        assert_eq!(
            bounds(&pts),
            Some((Vec3::new(0.0, 0.0, -6.0), Vec3::new(2.0, 4.0, 0.0)))
        );
        assert_eq!(centroid(&[]), None);
        assert_eq!(bounds(&[]), None);
    }

    #[test]
    fn flat_round_trip_and_bad_length() {
        let pts = vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 6.0)];
        assert_eq!(unflatten(&flatten(&pts)).unwrap(), pts);
        assert!(unflatten(&[1.0, 2.0]).is_none());
    }

    #[test]
    fn select_carries_normals() {
        let c = PointCloud::with_normals(vec![Vec3::X, Vec3::Y], vec![Vec3::Z, -Vec3::Z]);
        let s = c.select(&[1]);
        assert_eq!(s.points, vec![Vec3::Y]);
        assert_eq!(s.normals, Some(vec![-Vec3::Z]));
    }
}
