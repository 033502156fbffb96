//! Iterative closest point (Besl & McKay 1992; Chen & Medioni 1992), point-to-point and
//! point-to-plane, with optional robust (IRLS) kernels — Open3D's `RegistrationICP`
//! semantics.
//!
//! Each iteration pairs every transformed source point with its nearest target point, kept
//! when closer than [`IcpOptions::max_correspondence_distance`] — an exact query on a grid of
//! cells of that edge ([`crate::knn::RadiusGrid`], built once per call; the k-d tree over the
//! target when its box is too large for a grid) — and solves for the update that best aligns
//! them: weighted Kabsch for point-to-point, the linearised (small-angle) 6×6 normal
//! equations in f64 for point-to-plane. The correspondence pass of the next iteration also
//! yields the fitness and inlier RMSE of the current transform (the same numbers as
//! [`crate::registration::inlier_stats`]), so a result always describes its final transform.
//!
//! Convergence: ICP stops after an update whose fitness change is below
//! [`IcpOptions::relative_fitness`] and whose RMSE change relative to the previous RMSE is
//! below [`IcpOptions::relative_rmse`] (the previous RMSE floored at `1e-3 ×` the
//! correspondence distance, so that an exact fit converges too). Open3D compares the
//! absolute RMSE change (in cloud units) with its `relative_rmse`; the relative test here
//! keeps the default unit-agnostic. Fitness is already a ratio. When an update cannot be
//! computed (fewer than 3 pairs for point-to-point or 6 for point-to-plane, a degenerate
//! configuration, all robust weights zero) ICP stops there and returns the last transform
//! with `converged = false` — Open3D keeps the identity update in that case, which ends in
//! the same place.

mod options;
mod solve;
// Reads ../shared/data: native only (wasm32 has no filesystem).
#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests;

use glam::{DMat3, DVec3, Vec3};

use crate::cloud::PointCloud;
use crate::knn::{KdIndex, RadiusGrid};
use crate::registration::{InlierStats, RegistrationResult};
use crate::transform::RigidTransform;

pub use options::{IcpError, IcpOptions, IcpVariant, RobustKernel};
pub use solve::{Correspondences, point_to_plane_step, point_to_point_step};

/// ICP of `source` onto `target` from `init` (`target_from_source`). Builds the target's
/// k-d tree; use [`icp_with_index`] to reuse one across calls.
pub fn icp(
    source: &PointCloud,
    target: &PointCloud,
    init: &RigidTransform,
    opts: &IcpOptions,
) -> Result<RegistrationResult, IcpError> {
    check_cloud(target, "target")?;
    let index = KdIndex::build(&target.points)?;
    icp_with_index(source, target, &index, init, opts)
}

/// [`icp`] with a prebuilt index over `target.points`.
pub fn icp_with_index(
    source: &PointCloud,
    target: &PointCloud,
    target_index: &KdIndex,
    init: &RigidTransform,
    opts: &IcpOptions,
) -> Result<RegistrationResult, IcpError> {
    check_cloud(source, "source")?;
    check_cloud(target, "target")?;
    if target_index.len() != target.len() {
        return Err(IcpError::IndexMismatch {
            index: target_index.len(),
            target: target.len(),
        });
    }
    let d = opts.max_correspondence_distance;
    if !(d.is_finite() && d > 0.0) {
        return Err(IcpError::BadDistance(d));
    }
    if let Some(k) = opts
        .kernel
        .parameter()
        .filter(|k| !(k.is_finite() && *k > 0.0))
    {
        return Err(IcpError::BadKernel(k));
    }
    let normals = match opts.variant {
        IcpVariant::PointToPoint => None,
        IcpVariant::PointToPlane => Some(
            target
                .normals
                .as_deref()
                .ok_or(IcpError::MissingTargetNormals)?,
        ),
    };

    // The correspondence query on a grid of cells of edge `d` where the target's box allows
    // one (exact: the same pairs as the k-d tree's; `knn::grid`), else the k-d tree.
    let grid = RadiusGrid::build(&target.points, d);
    let nearest = Nearest {
        grid: grid.as_ref(),
        tree: target_index,
    };
    let mut rotation = init.rotation.as_dmat3();
    let mut translation = init.translation.as_dvec3();
    let mut pairs = Correspondences::with_capacity(source.len());
    let mut anchors = Anchors::new(source.len());
    let mut stats = correspond(
        (source, target),
        &nearest,
        (rotation, translation),
        d,
        &mut pairs,
        &mut anchors,
    );
    let (mut iterations, mut converged) = (0, false);
    while iterations < opts.max_iterations {
        let step = match normals {
            None => point_to_point_step(&mut pairs, &opts.kernel),
            Some(n) => point_to_plane_step(&mut pairs, n, &opts.kernel),
        };
        let Some((dr, dt)) = step else { break };
        rotation = dr * rotation;
        translation = dr * translation + dt;
        iterations += 1;
        let next = correspond(
            (source, target),
            &nearest,
            (rotation, translation),
            d,
            &mut pairs,
            &mut anchors,
        );
        let d_fit = (next.fitness - stats.fitness).abs();
        let d_rmse = (next.inlier_rmse - stats.inlier_rmse).abs();
        // RMSE floor 1e-3 · distance: an exact fit (RMSE → 0) converges too.
        let rmse_scale = stats.inlier_rmse.max(1e-3 * d);
        let done = d_fit < opts.relative_fitness && d_rmse <= opts.relative_rmse * rmse_scale;
        stats = next;
        if done {
            converged = true;
            break;
        }
    }
    let transform = RigidTransform {
        rotation: rotation.as_mat3(),
        translation: translation.as_vec3(),
    };
    Ok(RegistrationResult::from_transform(
        transform, stats, converged, iterations,
    ))
}

/// The nearest target point within the correspondence distance: the grid's answer when
/// there is a grid (proven unchanged from the previous one where the point has barely
/// moved, see [`Anchors`]), else the k-d tree's nearest point (the caller applies the
/// distance).
struct Nearest<'a> {
    grid: Option<&'a RadiusGrid>,
    tree: &'a KdIndex,
}

/// Per source point: where its last full grid query was made, the nearest target point found
/// there ([`Anchors::NONE`] without one within the distance) and `others`, a lower bound on
/// the distance of every other target point from that position
/// ([`RadiusGrid::nearest_within_and_margin`]; of every target point when none was within the
/// distance). Once the point has moved by `δ` from its anchor, every other target point is at
/// least `others − δ` away, so while its old nearest point is closer than that (with a
/// relative margin of [`REUSE_MARGIN`] for rounding) it is still the nearest, and while
/// `others − δ` exceeds the distance a point without a match still has none — the same
/// answers as new queries, without them. Near convergence almost every point is settled
/// this way (ICP on the LM-O case: 0.55× the time of querying every point).
struct Anchors {
    at: Vec<Vec3>,
    nearest: Vec<u32>,
    others: Vec<f32>,
}

/// Relative safety margin of the reuse test: far above f32 rounding of the distances.
const REUSE_MARGIN: f32 = 1e-4;

impl Anchors {
    const NONE: u32 = u32::MAX;

    fn new(n: usize) -> Self {
        Anchors {
            at: vec![Vec3::ZERO; n],
            nearest: vec![Self::NONE; n],
            others: vec![0.0; n],
        }
    }
}

impl Nearest<'_> {
    /// The nearest target point to `p`, source point `k` at `p` now.
    fn query(
        &self,
        k: usize,
        p: Vec3,
        targets: &[Vec3],
        anchors: &mut Anchors,
    ) -> Option<crate::knn::Neighbour> {
        let Some(grid) = self.grid else {
            return self.tree.nearest(p);
        };
        let i = anchors.nearest[k];
        let moved = (p - anchors.at[k]).length();
        match targets.get(i as usize) {
            Some(q) => {
                let d_sq = (*q - p).length_squared();
                if (d_sq.sqrt() + moved) * (1.0 + REUSE_MARGIN) < anchors.others[k] {
                    return Some(crate::knn::Neighbour {
                        index: i as usize,
                        distance_sq: d_sq,
                    });
                }
            }
            // Nothing was within the radius, and nothing can have come within it yet.
            None if (grid.radius() + moved) * (1.0 + REUSE_MARGIN) < anchors.others[k] => {
                return None;
            }
            None => {}
        }
        let (found, others_sq) = grid.nearest_within_and_margin(p);
        anchors.at[k] = p;
        anchors.nearest[k] = found.map_or(Anchors::NONE, |n| n.index as u32);
        anchors.others[k] = others_sq.sqrt();
        found
    }
}

/// Refills `pairs` with the correspondences of the transform `(r, t)` and returns its
/// inlier statistics (distance ≤ `max_distance`, as [`crate::registration::inlier_stats`]).
fn correspond(
    (source, target): (&PointCloud, &PointCloud),
    index: &Nearest,
    (r, t): (DMat3, DVec3),
    max_distance: f32,
    pairs: &mut Correspondences,
    anchors: &mut Anchors,
) -> InlierStats {
    pairs.clear();
    let (r32, t32) = (r.as_mat3(), t.as_vec3());
    let max_sq = max_distance * max_distance;
    let mut sum_sq = 0f64;
    for (k, &p) in source.points.iter().enumerate() {
        let moved: Vec3 = r32 * p + t32;
        if let Some(n) = index.query(k, moved, &target.points, anchors)
            && n.distance_sq <= max_sq
            && let Some(&q) = target.points.get(n.index)
        {
            sum_sq += n.distance_sq as f64;
            pairs.push(moved, q, n.index);
        }
    }
    let inliers = pairs.len();
    InlierStats {
        inliers,
        fitness: inliers as f32 / source.len().max(1) as f32,
        inlier_rmse: if inliers == 0 {
            0.0
        } else {
            (sum_sq / inliers as f64).sqrt() as f32
        },
    }
}

fn check_cloud(cloud: &PointCloud, what: &'static str) -> Result<(), IcpError> {
    if cloud.is_empty() {
        return Err(IcpError::Empty { what });
    }
    if let Some(index) = cloud.points.iter().position(|p| !p.is_finite()) {
        return Err(IcpError::NonFinite { what, index });
    }
    if let Some(n) = &cloud.normals
        && n.len() != cloud.len()
    {
        return Err(IcpError::NormalCount {
            what,
            normals: n.len(),
            points: cloud.len(),
        });
    }
    Ok(())
}
