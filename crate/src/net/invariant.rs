//! Rotation-invariant edge features for DGCNN's first layer (the `edge = invariant` switch).
//!
//! The reference's edge feature `[x_j, x_i]` is raw xyz: DGCNN is then not rotation
//! invariant, and the full rotation range has to be learned from data (what the paper's ~1M
//! training pairs buy; `BENCHMARKS.md` "Why the first run plateaued"). This module replaces
//! it by point-pair-feature-like quantities of each edge `(i, j)` of the static k-NN graph,
//! computed on the host from the points and the graph alone (no normals needed from the
//! caller: the same for a rendered view, a real depth capture and a mesh sample):
//!
//! | channel | value |
//! |---|---|
//! | 0 | `‖x_j − x_i‖ / s_i` |
//! | 1 | `|n_i · d̂|` (angle of the edge to the tangent plane at `i`) |
//! | 2 | `|n_j · d̂|` |
//! | 3 | `|n_i · n_j|` |
//! | 4, 5 | surface variation `λ₃ / (λ₁ + λ₂ + λ₃)` at `i` and at `j` |
//! | 6 | `s_j / s_i` |
//! | 7 | `‖x_j − m_i‖ / s_i`, the neighbour's distance to the centroid of `i`'s neighbourhood |
//!
//! | 8 (`edge = chiral` only) | `(n_i × n_j') · d̂`, `n_j' = n_j · sign(n_i · n_j)`: the twist of the normal field along the edge |
//!
//! Channels 0–7 are also unchanged by a **reflection**, so on an object with a mirror plane a
//! point and its mirror image get the same descriptor by construction (the coarse errors of
//! the network trained on them lean to flips: `BENCHMARKS.md` "Occluded, noisy renders").
//! Channel 8 is the one that changes sign under a reflection: a triple product of the edge
//! and the two normals, with the normals' common sign cancelling in the cross product and
//! their relative sign fixed by `n_i · n_j ≥ 0` (neighbours on a smooth surface), so it needs
//! no orientation convention either. It is zero along principal directions and on spheres
//! and planes (which are mirror symmetric at every point) and signed where the normals twist.
//!
//! Lengths are divided by the neighbourhood spread `s_i = √(λ₁ + λ₂ + λ₃)`, so the features
//! do not depend on the sampling density either: a source sampled on the whole surface and
//! a target of a partial view have different point spacings (guideline 5 fixes the voxel,
//! not the spacing after subsampling).
//! `n` is the PCA normal of a point's k neighbours (sign-free: only absolute cosines are
//! used, so no orientation convention is needed), `λ` the covariance eigenvalues. Every
//! channel is unchanged by any rotation and translation of the cloud (tested), so every
//! later layer — edge convolutions, attention, the score map — is too, and the matcher only
//! has to learn descriptors, not the rotation group.

use glam::{DVec3, Vec3};
use nalgebra::Matrix3;

/// Channels per edge (`edge = invariant`).
pub const CHANNELS: usize = 8;

/// Channels per edge with the chirality channel (`edge = chiral`).
pub const CHIRAL_CHANNELS: usize = CHANNELS + 1;

/// Per-point local geometry: unit normal (sign arbitrary), surface variation, spread, centroid.
#[derive(Clone, Copy, Debug)]
struct Local {
    normal: DVec3,
    variation: f64,
    spread: f64,
    centroid: DVec3,
}

fn local_geometry(points: &[DVec3], neighbours: &[i64]) -> Local {
    let nb = || neighbours.iter().map(|&j| points[j as usize]);
    let count = neighbours.len().max(1) as f64;
    let centroid = nb().sum::<DVec3>() / count;
    let mut cov = Matrix3::<f64>::zeros();
    for q in nb() {
        let d = q - centroid;
        let v = nalgebra::Vector3::new(d.x, d.y, d.z);
        cov += v * v.transpose();
    }
    cov /= count;
    let trace = cov.trace();
    if !(trace > 1e-18) {
        return Local {
            normal: DVec3::ZERO,
            variation: 0.0,
            spread: 0.0,
            centroid,
        };
    }
    let eig = cov.symmetric_eigen();
    let (i_min, l_min) = eig
        .eigenvalues
        .iter()
        .copied()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, 0.0));
    let col = eig.eigenvectors.column(i_min);
    let normal = DVec3::new(col.x, col.y, col.z)
        .try_normalize()
        .unwrap_or(DVec3::ZERO);
    Local {
        normal,
        variation: (l_min.max(0.0) / trace).clamp(0.0, 1.0 / 3.0),
        spread: trace.sqrt(),
        centroid,
    }
}

/// The invariant edge features of one cloud, `[N, k, CHANNELS]` row-major, from its k-NN
/// `graph` (`[N, k]`, as [`super::dgcnn::host_knn_graph`] returns it). Indices out of range
/// (not produced by the graph builder) are treated as self-loops.
pub fn invariant_edge_features(points: &[Vec3], graph: &[i64], k: usize) -> Vec<f32> {
    edge_features_of(points, graph, k, false)
}

/// [`invariant_edge_features`] with the chirality channel 8 appended to every edge:
/// `[N, k, CHIRAL_CHANNELS]` row-major. Unchanged by rotations, translations and scale; its
/// last channel changes sign under a reflection.
pub fn chiral_edge_features(points: &[Vec3], graph: &[i64], k: usize) -> Vec<f32> {
    edge_features_of(points, graph, k, true)
}

fn edge_features_of(points: &[Vec3], graph: &[i64], k: usize, chiral: bool) -> Vec<f32> {
    let n = points.len();
    let p: Vec<DVec3> = points.iter().map(|v| v.as_dvec3()).collect();
    let safe = |i: usize, j: i64| -> usize {
        if j >= 0 && (j as usize) < n {
            j as usize
        } else {
            i
        }
    };
    let rows: Vec<Vec<i64>> = (0..n)
        .map(|i| {
            graph[i * k..(i + 1) * k]
                .iter()
                .map(|&j| safe(i, j) as i64)
                .collect()
        })
        .collect();
    let local: Vec<Local> = rows.iter().map(|r| local_geometry(&p, r)).collect();
    let channels = if chiral { CHIRAL_CHANNELS } else { CHANNELS };
    let mut out = Vec::with_capacity(n * k * channels);
    for i in 0..n {
        let li = local[i];
        for &j in &rows[i] {
            let j = j as usize;
            let lj = local[j];
            let d = p[j] - p[i];
            let len = d.length();
            let dir = if len > 1e-12 { d / len } else { DVec3::ZERO };
            let inv_s = if li.spread > 1e-12 {
                1.0 / li.spread
            } else {
                0.0
            };
            out.extend([
                (len * inv_s) as f32,
                li.normal.dot(dir).abs() as f32,
                lj.normal.dot(dir).abs() as f32,
                li.normal.dot(lj.normal).abs() as f32,
                li.variation as f32,
                lj.variation as f32,
                (lj.spread * inv_s).min(100.0) as f32,
                ((p[j] - li.centroid).length() * inv_s) as f32,
            ]);
            if chiral {
                let nj = if li.normal.dot(lj.normal) < 0.0 {
                    -lj.normal
                } else {
                    lj.normal
                };
                out.push(li.normal.cross(nj).dot(dir) as f32);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::dgcnn::host_knn_graph;
    use crate::net::test_support::max_abs_diff;
    use glam::Quat;

    fn blob(n: usize) -> Vec<Vec3> {
        (0..n)
            .map(|i| {
                let f = i as f32 * 0.61;
                let (u, v) = (f.sin() * 1.3, (f * 0.37).cos() * 2.1);
                Vec3::new(u.cos() * v.sin(), u.sin() * v.sin(), 0.6 * v.cos())
            })
            .collect()
    }

    #[test]
    fn features_do_not_change_under_a_rigid_motion() {
        let pts = blob(200);
        let k = 12;
        let graph = host_knn_graph(&pts, k);
        let a = invariant_edge_features(&pts, &graph, k);
        let q = Quat::from_axis_angle(Vec3::new(0.3, -0.8, 0.5).normalize(), 2.4);
        let moved: Vec<Vec3> = pts
            .iter()
            .map(|&p| q * p + Vec3::new(3.0, -1.0, 7.0))
            .collect();
        // Same graph (distances are preserved; ties aside, the k-d tree agrees).
        let b = invariant_edge_features(&moved, &graph, k);
        assert_eq!(a.len(), 200 * k * CHANNELS);
        let worst = max_abs_diff(&a, &b);
        assert!(worst < 1e-4, "largest change {worst}");
    }

    #[test]
    fn chiral_features_do_not_change_under_a_rigid_motion_and_flip_sign_in_a_mirror() {
        // A twisted surface (a helicoid-like sheet), so the normals twist along edges.
        let pts: Vec<Vec3> = (0..300)
            .map(|i| {
                let (u, v) = ((i % 20) as f32 * 0.1, (i / 20) as f32 * 0.1 - 0.7);
                Vec3::new(
                    v * (2.0 * u).cos(),
                    v * (2.0 * u).sin(),
                    0.8 * u + 0.1 * v * v,
                )
            })
            .collect();
        let k = 10;
        let graph = host_knn_graph(&pts, k);
        let a = chiral_edge_features(&pts, &graph, k);
        assert_eq!(a.len(), 300 * k * CHIRAL_CHANNELS);
        // The first eight channels are the invariant features.
        let plain = invariant_edge_features(&pts, &graph, k);
        for (e, p) in a.chunks(CHIRAL_CHANNELS).zip(plain.chunks(CHANNELS)) {
            assert_eq!(&e[..CHANNELS], p);
        }
        let q = Quat::from_axis_angle(Vec3::new(-0.2, 0.9, 0.4).normalize(), 1.9);
        let moved: Vec<Vec3> = pts
            .iter()
            .map(|&p| q * p + Vec3::new(-2.0, 4.0, 1.0))
            .collect();
        let b = chiral_edge_features(&moved, &graph, k);
        let worst = max_abs_diff(&a, &b);
        assert!(worst < 1e-4, "largest change under a rotation {worst}");
        // A mirror (x -> -x): channels 0-7 stay, channel 8 changes sign.
        let mirrored: Vec<Vec3> = pts.iter().map(|&p| Vec3::new(-p.x, p.y, p.z)).collect();
        let m = chiral_edge_features(&mirrored, &graph, k);
        let mut largest_twist = 0.0f32;
        for (e, f) in a.chunks(CHIRAL_CHANNELS).zip(m.chunks(CHIRAL_CHANNELS)) {
            for c in 0..CHANNELS {
                assert!(
                    (e[c] - f[c]).abs() < 1e-4,
                    "channel {c} changed in the mirror"
                );
            }
            assert!(
                (e[CHANNELS] + f[CHANNELS]).abs() < 1e-4,
                "twist kept its sign"
            );
            largest_twist = largest_twist.max(e[CHANNELS].abs());
        }
        assert!(
            largest_twist > 0.01,
            "a twisted sheet has no twist: {largest_twist}"
        );
    }

    #[test]
    fn features_do_not_change_with_scale() {
        let pts = blob(150);
        let k = 10;
        let graph = host_knn_graph(&pts, k);
        let a = invariant_edge_features(&pts, &graph, k);
        let scaled: Vec<Vec3> = pts.iter().map(|&p| p * 3.7).collect();
        let b = invariant_edge_features(&scaled, &graph, k);
        let worst = max_abs_diff(&a, &b);
        assert!(worst < 1e-4, "largest change {worst}");
    }

    #[test]
    fn a_plane_has_zero_variation_no_twist_and_edges_in_the_tangent_plane() {
        let pts: Vec<Vec3> = (0..100)
            .map(|i| Vec3::new((i % 10) as f32 * 0.1, (i / 10) as f32 * 0.1, 0.0))
            .collect();
        let k = 8;
        let graph = host_knn_graph(&pts, k);
        let f = invariant_edge_features(&pts, &graph, k);
        for e in f.chunks(CHANNELS) {
            assert!(e[1] < 1e-5 && e[2] < 1e-5, "edge leaves the plane: {e:?}");
            assert!((e[3] - 1.0).abs() < 1e-5, "normals differ: {e:?}");
            assert!(e[4] < 1e-6 && e[5] < 1e-6);
        }
        // Nor do the normals twist: the chirality channel is zero.
        let chiral = chiral_edge_features(&pts, &graph, k);
        let worst = chiral
            .chunks(CHIRAL_CHANNELS)
            .map(|e| e[CHANNELS].abs())
            .fold(0.0, f32::max);
        assert!(worst < 1e-6, "twist on a plane {worst}");
    }

    #[test]
    fn coincident_points_give_finite_features() {
        let pts = vec![Vec3::ONE; 10];
        let k = 4;
        let f = invariant_edge_features(&pts, &host_knn_graph(&pts, k), k);
        assert!(f.iter().all(|v| v.is_finite()));
    }
}
