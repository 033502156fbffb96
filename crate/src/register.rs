//! The registration entry point: one call that prepares a model and an observation, runs a
//! method by name, and optionally refines with ICP.
//!
//! Preparation ([`prepare`]): both clouds are voxel-downsampled with one voxel size
//! (guideline 5; default `0.03 × model diameter`, the measured anchors' setting). Normals
//! are computed only for methods that need them (point-to-plane ICP: the target; FPFH-based
//! FGR, RANSAC, TEASER++: both) and only where a cloud has none: PCA over 30 neighbours
//! ([`crate::prep::estimate_normals`]), the target's oriented toward the camera origin, the
//! model's outward (away from its centroid — right for the convex-ish parts of a surface;
//! surface samples of a mesh already carry outward face normals and keep them).
//!
//! Methods ([`Method`]): `icp`, `icp-plane` (from [`RegisterOptions::init`], or from the
//! centroid alignment — identity rotation, model centroid on target centroid — without one),
//! `icp-multistart` (the refinement's camera-facing ICP from 128 rotations about the centroid
//! alignment covering SO(3), the best by view score; `iterations` sets the count),
//! `fgr`, `ransac` (FPFH with radius 5 voxels and 100 neighbours), `teaser` (FPFH mutual
//! matches, noise bound = 1 voxel), `ppf` (point-pair-feature voting with its defaults,
//! [`crate::classical::ppf`]; the model's table is built on its first registration and
//! reused while the same prepared model comes back, [`crate::classical::ppf::cached_model`]).
//! Global methods ignore `init`. The learned methods run with a network
//! ([`register_with`]): `bpnet` (Sinkhorn weights) and `dcp` (weights trained with the
//! softmax matcher and the pose loss); without one, and for `prnet` and `idam` (not built
//! yet), they answer [`RegisterError::MethodUnavailable`]; nothing falls back silently to
//! another method.

pub mod bop;
// The CLI's library side: files, and network weights for `--method bpnet`.
#[cfg(all(feature = "net", not(target_arch = "wasm32")))]
pub mod cli;
mod dispatch;
mod method;
pub mod pose_json;
mod prepare;
// Reads ../shared/data: native only (wasm32 has no filesystem).
#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests;

#[cfg(all(feature = "net", target_arch = "wasm32"))]
pub(crate) use dispatch::net_result;
pub use method::{Method, ParseMethodError, Refine};
pub use prepare::{Prepared, prepare};

use crate::classical::fgr::FgrError;
use crate::classical::fpfh::FpfhError;
use crate::classical::icp::{IcpError, IcpOptions};
use crate::classical::ppf::PpfError;
use crate::classical::ransac::RansacError;
use crate::classical::teaser::TeaserError;
use crate::cloud::PointCloud;
use crate::prep::PrepError;
use crate::registration::RegistrationResult;
use crate::transform::RigidTransform;

/// Options of [`register`]. Lengths are in the clouds' (shared) unit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RegisterOptions {
    /// Default [`Method::Icp`].
    pub method: Method,
    /// ICP refinement after the method (default none).
    pub refine: Option<Refine>,
    /// Voxel edge for both clouds. Default `None`: `0.03 ×` the model's diameter.
    pub voxel_size: Option<f32>,
    /// Correspondence / inlier distance of every stage. Default `None`, per stage from the
    /// voxel `v`: ICP and refinement `3v` (≈ the reference 20 mm on LM-O at 6–7 mm voxels),
    /// RANSAC `1.5v` and FGR `0.5v` (Open3D's tutorials), TEASER++'s noise bound `v`.
    pub max_correspondence_distance: Option<f32>,
    /// Iteration cap of the method (ICP 30, FGR 64, RANSAC 100 000 hypotheses, TEASER++'s
    /// GNC 100 by default); the refinement keeps ICP's 30.
    pub iterations: Option<usize>,
    /// Seed of randomised methods (RANSAC, FGR's tuple test). Default 0.
    pub seed: u64,
    /// Start pose `target_from_source` (`camera_from_model`) of the ICP methods.
    pub init: Option<RigidTransform>,
    /// Where the camera is in the target's frame. Default the origin (a camera-frame
    /// observation); the refinement and PPF's re-scoring use the model's side facing it.
    pub viewpoint: crate::camera::Viewpoint,
}

/// Why [`register`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegisterError {
    #[error("method {method} is not available: {reason}")]
    MethodUnavailable { method: Method, reason: String },
    #[error("{what} is empty{when}")]
    Empty {
        what: &'static str,
        when: &'static str,
    },
    #[error("{name} is {value}; it must be finite and positive")]
    BadOption { name: &'static str, value: f32 },
    /// The target's extent and the model's size differ by more than
    /// [`prepare::UNIT_MISMATCH_RATIO`] either way: almost always one cloud in mm and the
    /// other in m.
    #[error(
        "the target spans {target_extent} and the model {model_diameter} (model units): {ratio:.0}× apart — are they in the same unit (mm vs m)?"
    )]
    UnitMismatch {
        model_diameter: f32,
        target_extent: f32,
        ratio: f32,
    },
    #[error("{what}: {source}")]
    Prep {
        what: &'static str,
        source: PrepError,
    },
    #[error(transparent)]
    Icp(#[from] IcpError),
    #[error(transparent)]
    Fpfh(#[from] FpfhError),
    #[error(transparent)]
    Fgr(#[from] FgrError),
    #[error(transparent)]
    Ransac(#[from] RansacError),
    #[error(transparent)]
    Teaser(#[from] TeaserError),
    #[error(transparent)]
    Ppf(#[from] PpfError),
    /// The learned method failed (preparation, forward pass, or too few selected matches).
    #[cfg(feature = "net")]
    #[error("{method}: {source}")]
    Net {
        method: Method,
        source: crate::net::NetError,
    },
}

/// What [`register`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Registered {
    /// The method's result (`target_from_source` = `camera_from_model`).
    pub result: RegistrationResult,
    /// The ICP refinement's result, when asked for.
    pub refined: Option<RegistrationResult>,
    /// The voxel size and the ICP / refinement distance that were used.
    pub voxel_size: f32,
    pub max_correspondence_distance: f32,
    /// Points after preparation.
    pub model_points: usize,
    pub target_points: usize,
    /// Preparation time in ms (0 without a clock).
    pub prepare_ms: f64,
    /// [`confidence`] of the best pose.
    pub confidence: f32,
}

impl Registered {
    /// The refined result when there is one, else the method's.
    pub fn best(&self) -> &RegistrationResult {
        self.refined.as_ref().unwrap_or(&self.result)
    }

    /// [`Registered::confidence`] below [`LOW_CONFIDENCE`]: a pose to check by eye.
    pub fn low_confidence(&self) -> bool {
        self.confidence < LOW_CONFIDENCE
    }
}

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
    let s = indices.view_score(p, camera_from_model, viewpoint);
    if s.is_finite() {
        s.clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// The k-d trees over a prepared pair's model and target points.
struct PairIndex {
    model: crate::knn::KdIndex,
    target: crate::knn::KdIndex,
}

impl PairIndex {
    fn build(p: &Prepared) -> Result<Self, RegisterError> {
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

    /// [`crate::registration::view_score`] of `camera_from_model` at one voxel.
    fn view_score(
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
/// face the camera under the current pose ([`PointCloud::facing_camera`]; all points when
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
fn refine_icp_with_index(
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

/// [`refine_icp`] from each of `starts`, the best by [`crate::registration::view_score`] at
/// one voxel (the k-d trees built once for all starts); [`RegisterError::Empty`] with
/// `what` / `when` when there is no start. Serves [`Refine::IcpFlips`] and
/// [`Method::IcpMultistart`].
pub(crate) fn best_refinement(
    p: &Prepared,
    starts: impl IntoIterator<Item = RigidTransform>,
    viewpoint: crate::camera::Viewpoint,
    what: &'static str,
    when: &'static str,
) -> Result<RegistrationResult, RegisterError> {
    let indices = PairIndex::build(p)?;
    let mut best: Option<(f32, RegistrationResult)> = None;
    for start in starts {
        let r = refine_icp_with_index(p, &indices.target, &start, viewpoint)?;
        let s = indices.view_score(p, &r.target_from_source, viewpoint);
        if best.as_ref().is_none_or(|(b, _)| s > *b) {
            best = Some((s, r));
        }
    }
    best.map(|b| b.1).ok_or(RegisterError::Empty { what, when })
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

/// The refinement stage of [`register_with`] (and of the npm package's staged job):
/// [`Refine::Icp`] runs [`refine_icp`] from the method's pose `start`; [`Refine::IcpFlips`]
/// runs [`refine_icp`] from `start`, from each of the method's `alternatives` (BPNet's
/// further RANSAC hypotheses, [`crate::net::Prediction::alternatives`]; none for the
/// classical methods), and from each of those turned 180° about the model's three principal
/// axes, and keeps the best by [`crate::registration::view_score`].
pub fn refine(
    p: &Prepared,
    how: Refine,
    start: &RigidTransform,
    alternatives: &[RigidTransform],
    viewpoint: crate::camera::Viewpoint,
) -> Result<RegistrationResult, RegisterError> {
    match how {
        Refine::Icp => refine_icp(p, start, viewpoint),
        Refine::IcpFlips => {
            let flips = principal_flips(&p.model.points);
            let starts = std::iter::once(start)
                .chain(alternatives)
                .flat_map(|s| flips.iter().map(move |f| *s * *f));
            best_refinement(p, starts, viewpoint, "model", " for refinement")
        }
    }
}

/// Registers `model` (model frame) to `target` (camera frame): see the module docs.
pub fn register(
    model: &PointCloud,
    target: &PointCloud,
    opts: &RegisterOptions,
) -> Result<Registered, RegisterError> {
    register_timed(model, target, opts, &mut || 0.0)
}

/// [`register`] with a clock (milliseconds, any origin) that fills the `time_ms` of each
/// stage and [`Registered::prepare_ms`]; natively `|| start.elapsed().as_secs_f64() * 1e3`.
pub fn register_timed(
    model: &PointCloud,
    target: &PointCloud,
    opts: &RegisterOptions,
    clock: &mut dyn FnMut() -> f64,
) -> Result<Registered, RegisterError> {
    register_with(model, target, opts, None, clock)
}

/// A learned network for [`register_with`]: BPNet and the device it runs on.
#[cfg(feature = "net")]
#[derive(Clone, Copy)]
pub struct NetRef<'a> {
    pub net: &'a crate::net::Bpnet,
    pub device: &'a burn::tensor::Device,
    /// Guideline-5 preparation of the network's input (normalised units).
    pub prepare: &'a crate::prep::PrepareConfig,
}

#[cfg(not(feature = "net"))]
#[derive(Clone, Copy)]
pub struct NetRef<'a>(std::marker::PhantomData<&'a ()>);

/// [`register_timed`] with a network for the learned methods (`bpnet`). Without one, the
/// learned methods answer [`RegisterError::MethodUnavailable`].
pub fn register_with(
    model: &PointCloud,
    target: &PointCloud,
    opts: &RegisterOptions,
    net: Option<NetRef<'_>>,
    clock: &mut dyn FnMut() -> f64,
) -> Result<Registered, RegisterError> {
    let t0 = clock();
    let p = prepare(model, target, opts)?;
    let t1 = clock();
    let (mut result, alternatives) = match (opts.method, net) {
        #[cfg(feature = "net")]
        (m @ (Method::Bpnet | Method::Dcp), Some(n)) => dispatch::run_net(model, target, &p, n, m)?,
        _ => (dispatch::run(&p, opts)?, Vec::new()),
    };
    let t2 = clock();
    result.time_ms = t2 - t1;
    let refined = match opts.refine {
        None => None,
        Some(how) => {
            let mut r = refine(
                &p,
                how,
                &result.target_from_source,
                &alternatives,
                opts.viewpoint,
            )?;
            r.time_ms = clock() - t2;
            Some(r)
        }
    };
    let best = refined.as_ref().unwrap_or(&result);
    let confidence = confidence(&p, &best.target_from_source, opts.viewpoint);
    Ok(Registered {
        confidence,
        result,
        refined,
        voxel_size: p.voxel_size,
        max_correspondence_distance: p.icp_distance,
        model_points: p.model.len(),
        target_points: p.target.len(),
        prepare_ms: t1 - t0,
    })
}
