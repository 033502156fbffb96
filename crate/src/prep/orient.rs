//! Consistent normal orientation for a cloud seen from no single viewpoint (a full scan, a
//! merged cloud, a mesh's sample): Hoppe et al.'s propagation over the k-nearest-neighbour
//! graph (SIGGRAPH 1992; Open3D's `OrientNormalsConsistentTangentPlane`), then one sign per
//! connected part, so that most normals point away from the part's centroid — unless the
//! cloud looks like a view from a given eye (a camera-frame capture saved as a file: every
//! surface a camera sees faces it), when each normal simply faces the eye.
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

/// `cloud` with its normals facing `eye` when the cloud [`looks_like_a_view`] from it; else
/// flipped to be consistent along the surface and, per connected part of the
/// `k`-nearest-neighbour graph, outward ([`inward_parts`]). The points and the normals'
/// lines are unchanged.
///
/// Errors: no normals ([`PrepError::NoNormals`]), `k < 1`, non-finite points.
pub fn orient_consistently(
    cloud: &PointCloud,
    k: usize,
    eye: Option<Vec3>,
) -> Result<PointCloud, PrepError> {
    let Some(normals) = cloud.normals.as_ref() else {
        return Err(PrepError::NoNormals);
    };
    if k < 1 {
        return Err(PrepError::BadNeighbourCount { k, min: 1 });
    }
    check_finite(&cloud.points)?;
    let points = &cloud.points;
    // A view is decided for the whole cloud, by occlusion (a flat fragment of a full scan
    // faces any point off its plane with one sign, so the normals cannot tell); its normals
    // need no propagation.
    if let Some(e) = eye.filter(|e| looks_like_a_view(points, *e)) {
        let toward = |(n, p): (&Vec3, &Vec3)| if n.dot(e - *p) < 0.0 { -*n } else { *n };
        return Ok(PointCloud {
            points: points.clone(),
            normals: Some(normals.iter().zip(points).map(toward).collect()),
        });
    }
    let index = KdIndex::build(points)?;
    // Itself and k others, at most every point.
    let k = k.min(points.len());
    let neighbours: Vec<Vec<usize>> = points
        .iter()
        .map(|&p| {
            index
                .k_nearest(p, k.saturating_add(1))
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
    let inward = inward_parts(points, &oriented, &part, parts);
    for (n, &l) in oriented.iter_mut().zip(&part) {
        if inward[l] {
            *n = -*n;
        }
    }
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

/// A cloud is taken as a view from `eye` when fewer than this share of its points lie behind
/// another along the rays from `eye` ([`looks_like_a_view`]): a camera sees one layer (a
/// tabletop), a whole object seen from outside has two (about half behind). Strict: a flat
/// object's full scan seen edge-on has few points behind, and a cloud wrongly taken as a view
/// gets half its normals inward, while a view taken as an object only falls back to the
/// outward vote (the LM-O can's masked points, 17 % behind with the mask's stray background:
/// 87 % of its normals still face the camera).
pub const MAX_OCCLUDED: f32 = 0.1;

/// Whether `points` could all have been seen from `eye`: every point within 80° of their mean
/// direction from `eye` (a camera's field of view), and fewer than [`MAX_OCCLUDED`] of them
/// more than 5 % of the cloud's extent behind the nearest point in their direction (a
/// z-buffer over the gnomonic projection, about 8 points per cell).
pub fn looks_like_a_view(points: &[Vec3], eye: Vec3) -> bool {
    let dirs: Vec<(Vec3, f32)> = points
        .iter()
        .filter_map(|p| {
            let v = *p - eye;
            let r = v.length();
            (r > 0.0).then(|| (v / r, r))
        })
        .collect();
    let Some(axis) = dirs.iter().map(|(d, _)| *d).sum::<Vec3>().try_normalize() else {
        return false;
    };
    let min_cos = 10f32.to_radians().sin(); // 80° from the axis
    if dirs.len() < 16 || dirs.iter().any(|(d, _)| d.dot(axis) < min_cos) {
        return false;
    }
    let (e1, e2) = axis.any_orthonormal_pair();
    let uv: Vec<(f32, f32)> = dirs
        .iter()
        .map(|(d, _)| (d.dot(e1) / d.dot(axis), d.dot(e2) / d.dot(axis)))
        .collect();
    let (mut lo, mut hi) = (
        (f32::INFINITY, f32::INFINITY),
        (f32::NEG_INFINITY, f32::NEG_INFINITY),
    );
    for &(u, v) in &uv {
        lo = (lo.0.min(u), lo.1.min(v));
        hi = (hi.0.max(u), hi.1.max(v));
    }
    let side = ((dirs.len() / 8).max(1) as f32).sqrt().ceil() as usize;
    let cell = |(u, v): (f32, f32)| {
        let at = |x: f32, a: f32, b: f32| {
            let t = if b > a { (x - a) / (b - a) } else { 0.0 };
            ((t * side as f32) as usize).min(side - 1)
        };
        at(u, lo.0, hi.0) * side + at(v, lo.1, hi.1)
    };
    let mut nearest = vec![f32::INFINITY; side * side];
    for (&c, (_, r)) in uv.iter().zip(&dirs) {
        let k = cell(c);
        nearest[k] = nearest[k].min(*r);
    }
    // Behind by more than 5 % of the extent and 3 cell widths at that range: a surface seen at
    // a grazing angle (a cylinder's sides) falls that steeply across a cell, a back layer lies
    // a whole thickness behind.
    let extent = crate::cloud::bounds(points).map_or(0.0, |(a, b)| (b - a).length());
    let width = ((hi.0 - lo.0).max(hi.1 - lo.1) / side as f32).max(0.0);
    let behind = uv
        .iter()
        .zip(&dirs)
        .filter(|(c, (_, r))| {
            let front = nearest[cell(**c)];
            *r > front + (0.05 * extent).max(3.0 * width * front)
        })
        .count();
    (behind as f32) < MAX_OCCLUDED * dirs.len() as f32
}

/// Per part, whether most of its propagated normals point toward the part's centroid (then
/// the part is flipped; a fragment's own centroid: a convex leg of a bed is outward about its
/// own centre, not the bed's).
fn inward_parts(points: &[Vec3], normals: &[Vec3], part: &[usize], parts: usize) -> Vec<bool> {
    let mut sum = vec![Vec3::ZERO; parts];
    let mut count = vec![0usize; parts];
    for (p, &l) in points.iter().zip(part) {
        sum[l] += *p;
        count[l] += 1;
    }
    let centre: Vec<Vec3> = (0..parts)
        .map(|l| sum[l] / count[l].max(1) as f32)
        .collect();
    let mut outward = vec![0i64; parts];
    for ((p, n), &l) in points.iter().zip(normals).zip(part) {
        let d = n.dot(*p - centre[l]);
        outward[l] += (d > 0.0) as i64 - (d < 0.0) as i64;
    }
    outward.iter().map(|&v| v < 0).collect()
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
        let out = orient_consistently(&cloud, ORIENT_NEIGHBOURS, None).unwrap();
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
        let out = orient_consistently(&cloud, ORIENT_NEIGHBOURS, None).unwrap();
        let centres = [Vec3::new(5.0, -2.0, 30.0), Vec3::new(105.0, -2.0, 30.0)];
        let normals = out.normals.unwrap();
        for (i, (p, n)) in out.points.iter().zip(&normals).enumerate() {
            let c = centres[i / 800];
            assert!(n.dot(*p - c) > 0.0, "point {i} points inward");
        }
    }

    /// A tabletop seen from the origin (a plane at z = 5 with a dome on it), its normals
    /// scrambled: every one ends toward the eye, although the plane's outward vote is a toss.
    #[test]
    fn a_view_from_the_eye_faces_the_eye_and_a_surface_around_it_does_not() {
        let mut points = Vec::new();
        let mut normals = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                let (x, y) = (i as f32 / 30.0 - 1.0, j as f32 / 30.0 - 1.0);
                let r2 = x * x + y * y;
                // The dome: height 0.3 · (1 − r²/0.25) toward the eye inside r = 0.5.
                let (z, n) = if r2 < 0.25 {
                    let h = 0.3 * (1.0 - r2 / 0.25);
                    (5.0 - h, Vec3::new(-2.4 * x, -2.4 * y, 1.0).normalize())
                } else {
                    (5.0, Vec3::Z)
                };
                points.push(Vec3::new(x, y, z));
                normals.push(if (i + j) % 3 == 0 { n } else { -n });
            }
        }
        let cloud = PointCloud::with_normals(points, normals);
        let out = orient_consistently(&cloud, ORIENT_NEIGHBOURS, Some(Vec3::ZERO)).unwrap();
        let away = out
            .points
            .iter()
            .zip(out.normals.as_ref().unwrap())
            .filter(|(p, n)| n.dot(-**p) <= 0.0)
            .count();
        assert_eq!(away, 0, "{away} of 3600 normals face away from the eye");
        // A closed surface around the eye is no view from it: outward, not toward it.
        let sphere = scrambled_sphere(2000);
        let centre = Vec3::new(5.0, -2.0, 30.0);
        let out = orient_consistently(&sphere, ORIENT_NEIGHBOURS, Some(centre)).unwrap();
        let inward = out
            .points
            .iter()
            .zip(out.normals.as_ref().unwrap())
            .filter(|(p, n)| n.dot(**p - centre) <= 0.0)
            .count();
        assert_eq!(inward, 0);
    }

    #[test]
    fn a_view_is_one_layer_a_whole_object_is_two() {
        // The sphere from 30 radii away: its back half lies behind its front half.
        let sphere = scrambled_sphere(2000);
        assert!(!looks_like_a_view(&sphere.points, Vec3::ZERO));
        // Its front half alone is one layer.
        let front: Vec<Vec3> = sphere
            .points
            .iter()
            .copied()
            .filter(|p| (*p - Vec3::new(5.0, -2.0, 30.0)).dot(-*p) > 0.0)
            .collect();
        assert!(looks_like_a_view(&front, Vec3::ZERO));
        // An eye inside the cloud sees no single view.
        assert!(!looks_like_a_view(&front, Vec3::new(5.0, -2.0, 30.0)));
    }

    #[test]
    fn a_k_beyond_the_cloud_is_clamped() {
        let cloud = scrambled_sphere(50);
        assert!(orient_consistently(&cloud, usize::MAX, None).is_ok());
    }

    #[test]
    fn a_cloud_without_normals_is_refused() {
        let cloud = PointCloud::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y]);
        assert!(matches!(
            orient_consistently(&cloud, ORIENT_NEIGHBOURS, None),
            Err(PrepError::NoNormals)
        ));
    }
}
