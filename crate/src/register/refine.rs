//! The refinement stage and the confidence of a pose: camera-facing ICP, its multi-start form
//! (the method's hypotheses and the model's principal-axis flips, the best by view score), and
//! the view score at one voxel that every registration reports.

use super::search::{Best, OnFailure, StartSearch, required};
use super::{Prepared, Refine, RegisterError, Verify};
use crate::classical::icp::{IcpError, IcpOptions};
use crate::registration::RegistrationResult;
use crate::transform::RigidTransform;

/// Below this [`confidence`] a pose is flagged low-confidence. Set on held-out rendered pairs
/// (BENCHMARKS.md "Confidence"), not on the LM-O frame.
pub const LOW_CONFIDENCE: f32 = 0.25;

/// How well `camera_from_model` explains the observation, in [0, 1]: the view score
/// ([`crate::registration::view_score`], at one voxel) on the prepared clouds — the share
/// of the model's camera-facing points with an observed point near them, times the share of
/// observed points near the model. 0 when a cloud is empty.
pub fn confidence(
    p: &Prepared,
    camera_from_model: &RigidTransform,
    viewpoint: crate::camera::Viewpoint,
) -> f32 {
    let Ok(indices) = PairIndex::build(p) else {
        return 0.0;
    };
    indices.confidence(p, camera_from_model, viewpoint)
}

/// [`confidence`] of a pose that some scene point supports — a model point within the
/// registration's correspondence distance ([`Prepared::icp_distance`]) of the target; `None`
/// for a pose none supports. One pair of k-d trees serves both (each method's own inlier
/// count is taken at its own distance, so it is not asked).
pub fn supported_confidence(
    p: &Prepared,
    camera_from_model: &RigidTransform,
    viewpoint: crate::camera::Viewpoint,
) -> Result<Option<f32>, RegisterError> {
    let indices = PairIndex::build(p)?;
    let stats = crate::registration::inlier_stats(
        &p.model.points,
        &indices.target,
        camera_from_model,
        p.icp_distance,
    );
    Ok((stats.inliers > 0).then(|| indices.confidence(p, camera_from_model, viewpoint)))
}

/// The k-d trees over a prepared pair's model and target points.
pub(super) struct PairIndex {
    model: crate::knn::KdIndex,
    pub(super) target: crate::knn::KdIndex,
}

impl PairIndex {
    pub(super) fn build(p: &Prepared) -> Result<Self, RegisterError> {
        let index = |points: &[glam::Vec3], what| {
            crate::knn::KdIndex::build(points).map_err(|e| RegisterError::Prep {
                what,
                source: crate::prep::PrepError::from(e),
            })
        };
        Ok(PairIndex {
            model: index(&p.model.points, "model index")?,
            target: index(&p.target.points, "target index")?,
        })
    }

    /// The view score clamped to [0, 1] (0 when it is not finite): [`confidence`].
    fn confidence(
        &self,
        p: &Prepared,
        camera_from_model: &RigidTransform,
        viewpoint: crate::camera::Viewpoint,
    ) -> f32 {
        let s = self.view_score(p, camera_from_model, viewpoint);
        if s.is_finite() {
            s.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// [`crate::registration::view_score`] of `camera_from_model` at one voxel.
    pub(super) fn view_score(
        &self,
        p: &Prepared,
        camera_from_model: &RigidTransform,
        viewpoint: crate::camera::Viewpoint,
    ) -> f32 {
        crate::registration::view_score(
            &p.model,
            &self.model,
            &p.target,
            &self.target,
            camera_from_model,
            p.voxel_size,
            viewpoint.eye(),
        )
    }
}

/// Rounds of [`refine_icp`].
pub const REFINE_ROUNDS: usize = 2;

/// The refinement stage: point-to-point ICP at the ICP distance of the model's points that
/// face the camera under the current pose ([`crate::cloud::PointCloud::facing_camera`]; all points when
/// the model has no normals or the viewpoint is unknown), re-selected after each of [`REFINE_ROUNDS`] rounds. ICP of
/// the whole model onto the one side a camera sees drifts: from the exact pose of a
/// noise-free view of the LM-O driller, whole-model ICP moves 3.4° / 11 mm away.
pub fn refine_icp(
    p: &Prepared,
    start: &RigidTransform,
    viewpoint: crate::camera::Viewpoint,
) -> Result<RegistrationResult, RegisterError> {
    let index = crate::knn::KdIndex::build(&p.target.points).map_err(IcpError::from)?;
    refine_icp_with_index(p, &index, start, viewpoint)
}

/// [`refine_icp`] with a prebuilt index over `p.target.points`.
pub(super) fn refine_icp_with_index(
    p: &Prepared,
    target_index: &crate::knn::KdIndex,
    start: &RigidTransform,
    viewpoint: crate::camera::Viewpoint,
) -> Result<RegistrationResult, RegisterError> {
    let o = IcpOptions::new(p.icp_distance);
    let mut pose = *start;
    let mut last = None;
    let mut iterations = 0;
    for _ in 0..REFINE_ROUNDS {
        let facing = p.model.facing_camera(&pose, viewpoint.eye());
        let source = if facing.len() >= 3 { &facing } else { &p.model };
        let r = crate::classical::icp::icp_with_index(source, &p.target, target_index, &pose, &o)?;
        iterations += r.iterations;
        pose = r.target_from_source;
        last = Some(r);
    }
    let mut r = last.ok_or(RegisterError::Empty {
        what: "model",
        when: " for refinement",
    })?;
    r.iterations = iterations;
    Ok(r)
}

/// The index in `poses` of the hypothesis `how` keeps ([`Verify`]): 0 for [`Verify::First`];
/// otherwise the best by [`crate::registration::view_score`] at one voxel, of the pose as it
/// stands ([`Verify::View`]) or after [`refine_icp`] ([`Verify::Icp`]), the first of equals.
/// A hypothesis whose ICP fails, or whose score is not a number, is passed over; 0 when none
/// scores, `poses` holds fewer than two, or the clouds cannot be indexed.
pub fn verified_hypothesis(
    p: &Prepared,
    poses: &[RigidTransform],
    how: Verify,
    viewpoint: crate::camera::Viewpoint,
) -> Result<usize, RegisterError> {
    Ok(verify_hypotheses(p, poses, how, viewpoint)?.0)
}

/// [`verified_hypothesis`], with the kept hypothesis's [`refine_icp`] when [`Verify::Icp`]
/// computed it (for [`super::pipeline::refine`] to reuse).
pub(crate) fn verify_hypotheses(
    p: &Prepared,
    poses: &[RigidTransform],
    how: Verify,
    viewpoint: crate::camera::Viewpoint,
) -> Result<(usize, Option<RegistrationResult>), RegisterError> {
    if how == Verify::First || poses.len() < 2 {
        return Ok((0, None));
    }
    if how == Verify::Icp {
        return match verification_search(p, poses, viewpoint) {
            Some(search) => Ok(verified(search.run(p)?)),
            None => Ok((0, None)),
        };
    }
    // Clouds the trees cannot take leave the first hypothesis, as the method gave it.
    let Ok(indices) = PairIndex::build(p) else {
        return Ok((0, None));
    };
    let mut best: Option<(f32, usize)> = None;
    for (k, pose) in poses.iter().enumerate() {
        let s = indices.view_score(p, pose, viewpoint);
        if s.is_finite() && best.is_none_or(|(b, _)| s > b) {
            best = Some((s, k));
        }
    }
    Ok((best.map_or(0, |b| b.1), None))
}

/// [`Verify::Icp`]'s search over `poses` (a hypothesis whose ICP fails is passed over);
/// `None` with fewer than two poses or clouds the trees cannot take (the first hypothesis
/// stays, as the method gave it).
pub(super) fn verification_search(
    p: &Prepared,
    poses: &[RigidTransform],
    viewpoint: crate::camera::Viewpoint,
) -> Option<StartSearch> {
    if poses.len() < 2 {
        return None;
    }
    StartSearch::new(p, poses.to_vec(), viewpoint, OnFailure::PassOver).ok()
}

/// The kept hypothesis's index and its refinement from a verification's best; 0 (and none)
/// when no hypothesis scored a finite view score.
pub(super) fn verified(best: Option<Best>) -> (usize, Option<RegistrationResult>) {
    match best {
        Some(b) if b.score.is_finite() => (b.index, Some(b.result)),
        _ => (0, None),
    }
}

/// [`Refine::IcpFlips`]: [`refine_icp`] from `start` and from `start` turned 180° about each
/// principal axis of the model (through its centroid), the best by
/// [`crate::registration::view_score`] at one voxel.
pub fn refine_with_flips(
    p: &Prepared,
    start: &RigidTransform,
    viewpoint: crate::camera::Viewpoint,
) -> Result<RegistrationResult, RegisterError> {
    refine(p, Refine::IcpFlips, start, &[], viewpoint)
}

/// The identity and the 180° turns about the three principal axes of `points` through their
/// centroid (model-frame transforms).
fn principal_flips(points: &[glam::Vec3]) -> Vec<RigidTransform> {
    let mut out = vec![RigidTransform::IDENTITY];
    let Some(c) = crate::cloud::centroid(points) else {
        return out;
    };
    let mut cov = nalgebra::Matrix3::<f64>::zeros();
    for p in points {
        let d = (*p - c).as_dvec3();
        let v = nalgebra::Vector3::new(d.x, d.y, d.z);
        cov += v * v.transpose();
    }
    let eig = cov.symmetric_eigen();
    for k in 0..3 {
        let a = eig.eigenvectors.column(k);
        let axis =
            glam::Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32).normalize_or(glam::Vec3::X);
        let r = glam::Mat3::from_axis_angle(axis, std::f32::consts::PI);
        out.push(RigidTransform::new(r, c - r * c));
    }
    out
}

/// The refinement stage ([`super::pipeline::refine`], run by [`super::register_with`] and the
/// npm package's staged job):
/// [`Refine::Icp`] runs [`refine_icp`] from the method's pose `start`; [`Refine::IcpFlips`]
/// runs [`refine_icp`] from `start`, from each of the method's `alternatives` (a learned
/// method's other hypotheses, [`super::Coarse::alternatives`]; none for the classical
/// methods), and from each of those turned 180° about the model's three principal axes, and
/// keeps the best by [`crate::registration::view_score`].
pub fn refine(
    p: &Prepared,
    how: Refine,
    start: &RigidTransform,
    alternatives: &[RigidTransform],
    viewpoint: crate::camera::Viewpoint,
) -> Result<RegistrationResult, RegisterError> {
    match how {
        Refine::Icp => refine_icp(p, start, viewpoint),
        Refine::IcpFlips => flips_result(flips_search(p, start, alternatives, viewpoint)?.run(p)?),
    }
}

/// [`Refine::IcpFlips`] as a search: from `start`, then each of `alternatives`, each turned
/// by the identity and by the model's [`principal_flips`].
pub(super) fn flips_search(
    p: &Prepared,
    start: &RigidTransform,
    alternatives: &[RigidTransform],
    viewpoint: crate::camera::Viewpoint,
) -> Result<StartSearch, RegisterError> {
    let flips = principal_flips(&p.model.points);
    let starts = std::iter::once(start)
        .chain(alternatives)
        .flat_map(|s| flips.iter().map(move |f| *s * *f))
        .collect();
    StartSearch::new(p, starts, viewpoint, OnFailure::Stop)
}

/// [`Refine::IcpFlips`]'s result from its search's best.
pub(super) fn flips_result(best: Option<Best>) -> Result<RegistrationResult, RegisterError> {
    required(best, "model", " for refinement")
}
