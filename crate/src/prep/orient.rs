//! Consistent normal orientation for a cloud seen from no single viewpoint (a full scan, a
//! merged cloud, a mesh's sample): Hoppe et al.'s propagation over the k-nearest-neighbour
//! graph (SIGGRAPH 1992; Open3D's `OrientNormalsConsistentTangentPlane`), then one sign per
//! connected part so that most normals point away from the part's centroid.
//!
//! PCA normals have no sign. Toward a viewpoint is the right sign for a depth capture, but
//! toward an arbitrary point (say the origin, beside a full scan) flips half of a closed
//! surface, and FPFH — hence FGR, RANSAC and TEASER++ — then describes the two halves
//! differently from the model's outward normals.
//!
//! Propagation: a maximum spanning tree of the graph weighted by `|nᵢ · nⱼ|` (Prim's
//! algorithm: the most parallel neighbours first, so the sign crosses sharp edges last),
//! each normal flipped to agree with its parent's.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use glam::Vec3;

use super::{PrepError, check_finite};
use crate::cloud::PointCloud;
use crate::knn::KdIndex;

/// Neighbours of the propagation graph (Open3D's default for the tangent-plane orientation).
pub const ORIENT_NEIGHBOURS: usize = 10;

/// `cloud` with its normals flipped to be consistent along the surface and, per connected
/// part of the `k`-nearest-neighbour graph, outward (most normals point away from the
/// part's centroid). The points and the normals' lines are unchanged.
///
/// Errors: no normals ([`PrepError::NoNormals`]), `k < 1`, non-finite points.
pub fn orient_consistently(cloud: &PointCloud, k: usize) -> Result<PointCloud, PrepError> {
    let Some(normals) = cloud.normals.as_ref() else {
        return Err(PrepError::NoNormals);
    };
    if k < 1 {
        return Err(PrepError::BadNeighbourCount { k, min: 1 });
    }
    check_finite(&cloud.points)?;
    let points = &cloud.points;
    let index = KdIndex::build(points)?;
    let neighbours: Vec<Vec<usize>> = points
        .iter()
        .map(|&p| {
            index
                .k_nearest(p, k + 1)
                .iter()
                .map(|n| n.index)
                .filter(|&j| j < points.len())
                .collect()
        })
        .collect();
    // The graph is made symmetric: j is i's neighbour or i is j's.
    let mut adjacent = neighbours.clone();
    for (i, list) in neighbours.iter().enumerate() {
        for &j in list {
            if j != i {
                adjacent[j].push(i);
            }
        }
    }
    let mut oriented = normals.clone();
    let mut part = vec![usize::MAX; points.len()];
    let mut parts = 0;
    for seed in 0..points.len() {
        if part[seed] != usize::MAX {
            continue;
        }
        propagate(seed, parts, &adjacent, &mut oriented, &mut part);
        parts += 1;
    }
    outward_per_part(points, &mut oriented, &part, parts);
    Ok(PointCloud {
        points: points.clone(),
        normals: Some(oriented),
    })
}

/// An edge of Prim's frontier: `to` reached from `from` with weight `|n_from · n_to|`.
struct Edge {
    weight: f32,
    from: usize,
    to: usize,
}

impl PartialEq for Edge {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Edge {}
impl PartialOrd for Edge {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Edge {
    /// By weight, then by the indices, so the tree (and the result) is deterministic.
    fn cmp(&self, other: &Self) -> Ordering {
        self.weight
            .total_cmp(&other.weight)
            .then_with(|| other.to.cmp(&self.to))
            .then_with(|| other.from.cmp(&self.from))
    }
}

/// Prim's maximum spanning tree from `seed` over its connected part, flipping each normal
/// reached to agree with the normal it was reached from; marks the part `label`.
fn propagate(
    seed: usize,
    label: usize,
    adjacent: &[Vec<usize>],
    normals: &mut [Vec3],
    part: &mut [usize],
) {
    let mut frontier = BinaryHeap::new();
    let visit =
        |i: usize, normals: &[Vec3], part: &mut [usize], frontier: &mut BinaryHeap<Edge>| {
            part[i] = label;
            for &j in &adjacent[i] {
                if part[j] == usize::MAX {
                    frontier.push(Edge {
                        weight: normals[i].dot(normals[j]).abs(),
                        from: i,
                        to: j,
                    });
                }
            }
        };
    visit(seed, normals, part, &mut frontier);
    while let Some(Edge { from, to, .. }) = frontier.pop() {
        if part[to] != usize::MAX {
            continue;
        }
        if normals[from].dot(normals[to]) < 0.0 {
            normals[to] = -normals[to];
        }
        visit(to, normals, part, &mut frontier);
    }
}

/// Flips every part whose normals mostly point toward its centroid.
fn outward_per_part(points: &[Vec3], normals: &mut [Vec3], part: &[usize], parts: usize) {
    let mut sum = vec![Vec3::ZERO; parts];
    let mut count = vec![0usize; parts];
    for (p, &l) in points.iter().zip(part) {
        sum[l] += *p;
        count[l] += 1;
    }
    let centre: Vec<Vec3> = sum
        .iter()
        .zip(&count)
        .map(|(s, &c)| *s / c.max(1) as f32)
        .collect();
    let mut votes = vec![0i64; parts];
    for ((p, n), &l) in points.iter().zip(normals.iter()).zip(part) {
        let d = n.dot(*p - centre[l]);
        votes[l] += (d > 0.0) as i64 - (d < 0.0) as i64;
    }
    for (n, &l) in normals.iter_mut().zip(part) {
        if votes[l] < 0 {
            *n = -*n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on a sphere with radial normals, every other one flipped.
    fn scrambled_sphere(n: usize) -> PointCloud {
        let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
        let points: Vec<Vec3> = (0..n)
            .map(|i| {
                let y = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
                let r = (1.0 - y * y).sqrt();
                let a = golden * i as f32;
                Vec3::new(r * a.cos(), y, r * a.sin()) + Vec3::new(5.0, -2.0, 30.0)
            })
            .collect();
        let centre = Vec3::new(5.0, -2.0, 30.0);
        let normals = points
            .iter()
            .enumerate()
            .map(|(i, p)| (*p - centre).normalize() * if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        PointCloud::with_normals(points, normals)
    }

    #[test]
    fn a_scrambled_closed_surface_comes_out_outward() {
        let cloud = scrambled_sphere(2000);
        let centre = Vec3::new(5.0, -2.0, 30.0);
        let out = orient_consistently(&cloud, ORIENT_NEIGHBOURS).unwrap();
        assert_eq!(out.points, cloud.points);
        let normals = out.normals.unwrap();
        let inward = cloud
            .points
            .iter()
            .zip(&normals)
            .filter(|(p, n)| n.dot(**p - centre) <= 0.0)
            .count();
        assert_eq!(inward, 0, "{inward} of 2000 normals point inward");
        // Only signs change.
        let lines_kept = normals
            .iter()
            .zip(cloud.normals.as_ref().unwrap())
            .all(|(a, b)| a.dot(*b).abs() > 0.999);
        assert!(lines_kept);
    }

    #[test]
    fn two_separate_parts_are_each_made_outward() {
        let a = scrambled_sphere(800);
        let shift = Vec3::new(100.0, 0.0, 0.0);
        let mut points = a.points.clone();
        let mut normals = a.normals.clone().unwrap();
        points.extend(a.points.iter().map(|p| *p + shift));
        normals.extend(a.normals.as_ref().unwrap().iter().map(|n| -*n));
        let cloud = PointCloud::with_normals(points, normals);
        let out = orient_consistently(&cloud, ORIENT_NEIGHBOURS).unwrap();
        let centres = [Vec3::new(5.0, -2.0, 30.0), Vec3::new(105.0, -2.0, 30.0)];
        let normals = out.normals.unwrap();
        for (i, (p, n)) in out.points.iter().zip(&normals).enumerate() {
            let c = centres[i / 800];
            assert!(n.dot(*p - c) > 0.0, "point {i} points inward");
        }
    }

    #[test]
    fn a_cloud_without_normals_is_refused() {
        let cloud = PointCloud::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y]);
        assert!(matches!(
            orient_consistently(&cloud, ORIENT_NEIGHBOURS),
            Err(PrepError::NoNormals)
        ));
    }
}
