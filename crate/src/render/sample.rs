//! Area-weighted surface sampling and point-to-surface distances.

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::cloud::PointCloud;
use crate::knn::{KdIndex, KnnError};
use crate::mesh::Mesh;

/// `n` points drawn uniformly (area-weighted) from the surface of `mesh`, each with the
/// unit normal of its triangle, outward ([`crate::mesh::winding::outward_flips`]: the
/// triangle's winding, reversed where it disagrees with the surface's). Deterministic for a
/// given `seed` (PCG64-MCG). A mesh without area gives an empty cloud.
pub fn sample_surface(mesh: &Mesh, n: usize, seed: u64) -> PointCloud {
    sample_surface_with_faces(mesh, n, seed).0
}

/// [`sample_surface`], also returning the triangle index of every sample.
pub fn sample_surface_with_faces(mesh: &Mesh, n: usize, seed: u64) -> (PointCloud, Vec<u32>) {
    let corners = |t: &[u32; 3]| -> Option<[Vec3; 3]> {
        let [a, b, c] = t.map(|i| mesh.vertices.get(i as usize).copied());
        Some([a?, b?, c?])
    };
    // Cumulative areas in f64, so 10⁵ small triangles do not lose the last ones.
    let mut cumulative = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0f64;
    for t in &mesh.triangles {
        let area = corners(t).map_or(0.0, |[a, b, c]| {
            0.5 * f64::from((b - a).cross(c - a).length())
        });
        total += if area.is_finite() { area } else { 0.0 };
        cumulative.push(total);
    }
    if !(total > 0.0) || n == 0 {
        return (PointCloud::with_normals(Vec::new(), Vec::new()), Vec::new());
    }
    // Normals outward even where the mesh's winding is not (ModelNet's exports).
    let flips = crate::mesh::winding::outward_flips(mesh);
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let (mut points, mut normals, mut faces) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    while points.len() < n {
        let r = rng.random::<f64>() * total;
        // First triangle whose cumulative area exceeds r: never a zero-area one.
        let t = cumulative
            .partition_point(|&c| c <= r)
            .min(cumulative.len() - 1);
        let Some([a, b, c]) = mesh.triangles.get(t).and_then(corners) else {
            continue;
        };
        let (r1, r2) = (rng.random::<f32>(), rng.random::<f32>());
        let s = r1.sqrt();
        points.push(a * (1.0 - s) + b * (s * (1.0 - r2)) + c * (s * r2));
        let side = if flips[t] { -1.0 } else { 1.0 };
        normals.push((b - a).cross(c - a).normalize_or_zero() * side);
        faces.push(t as u32);
    }
    (PointCloud::with_normals(points, normals), faces)
}

/// Exact distances from points to a mesh surface: a dense surface sample indexed by a k-d
/// tree proposes candidate triangles (those of the `candidates` nearest samples), and the
/// exact point-to-triangle distance is taken over them. The result is never more than the
/// distance to the nearest sample and, with a dense sample, equals the true distance.
#[derive(Debug)]
pub struct SurfaceDistance {
    triangles: Vec<[Vec3; 3]>,
    faces: Vec<u32>,
    index: KdIndex,
    candidates: usize,
}

impl SurfaceDistance {
    /// Indexes `mesh` (in the frame the queries will be in) with `samples` surface samples.
    pub fn new(mesh: &Mesh, samples: usize, seed: u64) -> Result<Self, KnnError> {
        let (cloud, faces) = sample_surface_with_faces(mesh, samples, seed);
        let index = KdIndex::build(&cloud.points)?;
        let triangles = mesh
            .triangles
            .iter()
            .map(|t| t.map(|i| mesh.vertices.get(i as usize).copied().unwrap_or(Vec3::ZERO)))
            .collect();
        Ok(Self {
            triangles,
            faces,
            index,
            candidates: 8,
        })
    }

    /// Distance from `p` to the surface; `None` for a mesh without area.
    pub fn distance(&self, p: Vec3) -> Option<f32> {
        let near = self.index.k_nearest(p, self.candidates);
        let first = near.first()?;
        let mut best = first.distance();
        for n in &near {
            let tri = self
                .faces
                .get(n.index)
                .and_then(|&f| self.triangles.get(f as usize));
            if let Some(&[a, b, c]) = tri {
                best = best.min(point_triangle_distance(p, a, b, c));
            }
        }
        Some(best)
    }
}

/// Distance from `p` to the closest point of triangle `abc` (Ericson, *Real-Time Collision
/// Detection*, §5.1.5). Degenerate triangles fall back to the nearest edge.
pub fn point_triangle_distance(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> f32 {
    (p - closest_point_on_triangle(p, a, b, c)).length()
}

fn closest_point_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = va + vb + vc;
    if !(denom.abs() > 0.0) {
        // Degenerate (collinear corners): nearest of the three edges.
        let seg = |s: Vec3, e: Vec3| {
            let d = e - s;
            let f = if d.length_squared() > 0.0 {
                ((p - s).dot(d) / d.length_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            s + d * f
        };
        let cands = [seg(a, b), seg(b, c), seg(c, a)];
        return cands
            .into_iter()
            .min_by(|x, y| p.distance_squared(*x).total_cmp(&p.distance_squared(*y)))
            .unwrap_or(a);
    }
    let (v, w) = (vb / denom, vc / denom);
    a + ab * v + ac * w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_lie_on_the_surface_and_are_area_weighted() {
        let cube = Mesh::cuboid(Vec3::new(1.0, 2.0, 4.0));
        let (cloud, faces) = sample_surface_with_faces(&cube, 20_000, 7);
        assert_eq!(cloud.len(), 20_000);
        assert_eq!(sample_surface(&cube, 20_000, 7), cloud, "deterministic");
        assert_ne!(sample_surface(&cube, 100, 8).points, cloud.points[..100]);
        let h = Vec3::new(0.5, 1.0, 2.0);
        let on_faces = |p: Vec3| {
            ((p.abs() - h).abs().min_element() < 1e-5) && (p.abs() - h).max_element() < 1e-5
        };
        assert!(cloud.points.iter().all(|&p| on_faces(p)));
        // ±x faces have area 2·(2·4) = 16 of the total 2·(2 + 4 + 8) = 28.
        let on_x = cloud
            .points
            .iter()
            .filter(|p| (p.x.abs() - 0.5).abs() < 1e-6)
            .count() as f32;
        assert!((on_x / 20_000.0 - 16.0 / 28.0).abs() < 0.015, "{on_x}");
        // Normals are the outward face normals of the sampled triangles.
        let normals = cloud.normals.as_ref().unwrap();
        for ((p, n), &f) in cloud.points.iter().zip(normals).zip(&faces).take(200) {
            assert!(n.dot(*p) > 0.0 && (n.length() - 1.0).abs() < 1e-5 && f < 12);
        }
    }

    #[test]
    fn point_triangle_distance_regions() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X * 2.0, Vec3::Y * 2.0);
        assert!((point_triangle_distance(Vec3::new(0.5, 0.5, 3.0), a, b, c) - 3.0).abs() < 1e-6);
        assert!(
            (point_triangle_distance(Vec3::new(-1.0, -1.0, 0.0), a, b, c) - 2f32.sqrt()).abs()
                < 1e-6
        );
        assert!((point_triangle_distance(Vec3::new(1.0, -2.0, 0.0), a, b, c) - 2.0).abs() < 1e-6);
        assert!(
            (point_triangle_distance(Vec3::new(2.0, 2.0, 0.0), a, b, c) - 2f32.sqrt()).abs() < 1e-6
        );
        assert!(
            (point_triangle_distance(Vec3::new(3.0, 0.0, 0.0), a, b, Vec3::X) - 1.0).abs() < 1e-6
        );
    }

    #[test]
    fn surface_distance_to_a_cube() {
        let cube = Mesh::cuboid(Vec3::ONE);
        let sd = SurfaceDistance::new(&cube, 2_000, 1).unwrap();
        for (p, want) in [
            (Vec3::new(0.1, 0.2, 0.8), 0.3),
            (Vec3::new(0.0, 0.0, 0.0), 0.5),
            (Vec3::new(1.5, 1.5, 0.0), 2f32.sqrt()),
            (Vec3::new(0.2, -0.1, -0.5), 0.0),
        ] {
            let d = sd.distance(p).unwrap();
            assert!((d - want).abs() < 1e-5, "{p}: {d} vs {want}");
        }
        let empty = SurfaceDistance::new(&Mesh::default(), 10, 1).unwrap();
        assert_eq!(empty.distance(Vec3::ZERO), None);
    }
}
