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
    let mut hints = Hints(vec![Hints::NONE; source.len()]);
    let mut stats = correspond(
        source,
        target,
        &nearest,
        rotation,
        translation,
        d,
        &mut pairs,
        &mut hints,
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
            source,
            target,
            &nearest,
            rotation,
            translation,
            d,
            &mut pairs,
            &mut hints,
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
/// there is a grid, else the k-d tree's nearest point (the caller applies the distance).
struct Nearest<'a> {
    grid: Option<&'a RadiusGrid>,
    tree: &'a KdIndex,
}

impl Nearest<'_> {
    /// `known`: a target point's index and squared distance to `p` that bound the search
    /// (the grid's answer is the same with or without it).
    fn query(&self, p: Vec3, known: Option<(usize, f32)>) -> Option<crate::knn::Neighbour> {
        match self.grid {
            Some(g) => g.nearest_within_from(p, known),
            None => self.tree.nearest(p),
        }
    }
}

/// Each source point's nearest target point of the previous correspondence pass (`NONE`
/// where it had none within the distance): the next pass starts its search from there.
struct Hints(Vec<u32>);

impl Hints {
    const NONE: u32 = u32::MAX;
}

/// Refills `pairs` with the correspondences of the transform `(r, t)` and returns its
/// inlier statistics (distance ≤ `max_distance`, as [`crate::registration::inlier_stats`]).
fn correspond(
    source: &PointCloud,
    target: &PointCloud,
    index: &Nearest,
    r: DMat3,
    t: DVec3,
    max_distance: f32,
    pairs: &mut Correspondences,
    hints: &mut Hints,
) -> InlierStats {
    pairs.clear();
    let (r32, t32) = (r.as_mat3(), t.as_vec3());
    let max_sq = max_distance * max_distance;
    let mut sum_sq = 0f64;
    for (&p, hint) in source.points.iter().zip(hints.0.iter_mut()) {
        let moved: Vec3 = r32 * p + t32;
        let known = target
            .points
            .get(*hint as usize)
            .map(|q| (*hint as usize, (*q - moved).length_squared()));
        *hint = Hints::NONE;
        if let Some(n) = index.query(moved, known)
            && n.distance_sq <= max_sq
            && let Some(&q) = target.points.get(n.index)
        {
            sum_sq += n.distance_sq as f64;
            pairs.push(moved, q, n.index);
            *hint = n.index as u32;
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
