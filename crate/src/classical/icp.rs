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

use glam::{DMat3, DVec3, Vec3, Vec4};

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
    let mut lists = Lists::new(source.len());
    let mut stats = correspond(
        (source, target),
        &nearest,
        (rotation, translation),
        d,
        &mut pairs,
        &mut lists,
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
            &mut lists,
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
/// there is a grid (from the point's neighbour list while it provably holds the answer, see
/// [`Lists`]), else the k-d tree's nearest point (the caller applies the distance).
struct Nearest<'a> {
    grid: Option<&'a RadiusGrid>,
    tree: &'a KdIndex,
}

/// A neighbour list per source point (the Verlet lists of molecular dynamics): where its last
/// grid scan was made (`at`), the target points found near there
/// ([`RadiusGrid::shell`]: every point closer than `reach`, at most [`LIST_CAP`]) — while
/// the point stays close to `at`, its nearest target point is in the list and a scan of a
/// few points replaces the grid's. With `δ` the distance moved and `m` the nearest listed
/// point's distance, any target point within `min(m, radius)` of the point now lies within
/// `min(m, radius) + δ` of `at`; while that is less than `reach` (with a relative margin of
/// [`REUSE_MARGIN`] for rounding) the list holds the answer, ties included — the same
/// answers as new queries. ICP on the LM-O case (2,382 source points, 30 iterations) scans
/// the grid 10,327 times for 73,935 queries (27,295 when only the nearest point was kept);
/// the list scans are four-lane vector code without branches.
struct Lists {
    at: Vec<Vec3>,
    reach: Vec<f32>,
    /// The listed points by coordinate (x, y, z rows, for the vector unit) and their
    /// indices; unused slots at infinity with index `u32::MAX`, so every list is scanned in
    /// full, without branches.
    points: Vec<[[Vec4; LANES]; 3]>,
    indices: Vec<[u32; LIST_CAP]>,
    scratch: Vec<(f32, u32)>,
}

/// Relative safety margin of the reuse test: far above f32 rounding of the distances.
const REUSE_MARGIN: f32 = 1e-4;
/// The most target points a list holds: two 4-lane vectors per coordinate.
const LIST_CAP: usize = 8;
const LANES: usize = LIST_CAP / 4;
/// How far past the nearest point a list reaches, as a share of the correspondence
/// distance (the scan reaches `nearest + 2 · skin` or `radius + skin`).
const LIST_SKIN: f32 = 0.15;

impl Lists {
    fn new(n: usize) -> Self {
        Lists {
            at: vec![Vec3::ZERO; n],
            reach: vec![0.0; n],
            points: vec![[[Vec4::INFINITY; LANES]; 3]; n],
            indices: vec![[u32::MAX; LIST_CAP]; n],
            scratch: Vec::with_capacity(64),
        }
    }

    /// The least `(squared distance, index)` from `p` over list `k` — the grid's tie rule
    /// (`(∞, u32::MAX)` for an empty list).
    #[inline(always)]
    fn nearest(&self, k: usize, p: Vec3) -> (f32, u32) {
        let (Some([xs, ys, zs]), Some(indices)) = (self.points.get(k), self.indices.get(k)) else {
            return (f32::INFINITY, u32::MAX);
        };
        let (px, py, pz) = (Vec4::splat(p.x), Vec4::splat(p.y), Vec4::splat(p.z));
        let d: [Vec4; LANES] = std::array::from_fn(|j| {
            let (dx, dy, dz) = (xs[j] - px, ys[j] - py, zs[j] - pz);
            dx * dx + dy * dy + dz * dz
        });
        let best_d = d[1..].iter().fold(d[0], |m, v| m.min(*v)).min_element();
        // The lowest index at that distance (one lane but for exact ties).
        let mut best_i = u32::MAX;
        for (j, v) in d.iter().enumerate() {
            let mut mask = v.cmpeq(Vec4::splat(best_d)).bitmask();
            while mask != 0 {
                let lane = mask.trailing_zeros() as usize;
                best_i = best_i.min(indices[4 * j + lane]);
                mask &= mask - 1;
            }
        }
        (best_d, best_i)
    }

    /// Makes list `k` the grid's shell around `p` (in `scratch`).
    fn refill(&mut self, k: usize, p: Vec3, reach: f32, targets: &[Vec3]) {
        self.at[k] = p;
        self.reach[k] = reach;
        let (points, indices) = (&mut self.points[k], &mut self.indices[k]);
        *points = [[Vec4::INFINITY; LANES]; 3];
        *indices = [u32::MAX; LIST_CAP];
        for (j, &(_, i)) in self.scratch.iter().enumerate().take(LIST_CAP) {
            if let Some(q) = targets.get(i as usize) {
                let (v, lane) = (j / 4, j % 4);
                (points[0][v][lane], points[1][v][lane], points[2][v][lane]) = (q.x, q.y, q.z);
                indices[j] = i;
            }
        }
    }
}

impl Nearest<'_> {
    /// The nearest target point to `p` within the grid's radius (any distance from the k-d
    /// tree), source point `k` at `p` now.
    fn query(
        &self,
        k: usize,
        p: Vec3,
        targets: &[Vec3],
        lists: &mut Lists,
    ) -> Option<crate::knn::Neighbour> {
        let Some(grid) = self.grid else {
            return self.tree.nearest(p);
        };
        let r = grid.radius();
        let within = |(d, i): (f32, u32)| {
            (d <= r * r).then_some(crate::knn::Neighbour {
                index: i as usize,
                distance_sq: d,
            })
        };
        let moved = (p - lists.at[k]).length();
        let best = lists.nearest(k, p);
        if (best.0.sqrt().min(r) + moved) * (1.0 + REUSE_MARGIN) < lists.reach[k] {
            return within(best);
        }
        let reach = grid.shell(p, LIST_SKIN * r, LIST_CAP, &mut lists.scratch);
        lists.refill(k, p, reach, targets);
        within(lists.nearest(k, p))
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
    lists: &mut Lists,
) -> InlierStats {
    pairs.clear();
    let (r32, t32) = (r.as_mat3(), t.as_vec3());
    let max_sq = max_distance * max_distance;
    let mut sum_sq = 0f64;
    for (k, &p) in source.points.iter().enumerate() {
        let moved: Vec3 = r32 * p + t32;
        if let Some(n) = index.query(k, moved, &target.points, lists)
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
