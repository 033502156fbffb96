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
//! ([`register_with`]): `bpnet` (Sinkhorn weights), `dcp` (weights trained with the
//! softmax matcher and the pose loss), `prnet` (weights with PRNet's head), `idam` and
//! `idam-m` (weights with IDAM's head); without one, or with weights of another kind, they
//! answer [`RegisterError::MethodUnavailable`]; nothing falls back silently to another
//! method.

pub mod bop;
// The CLI's library side: files, and network weights for `--method bpnet`.
#[cfg(all(feature = "net", not(target_arch = "wasm32")))]
pub mod cli;
mod dispatch;
mod method;
pub mod pipeline;
pub mod pose_json;
mod prepare;
mod refine;
pub mod search;
// Reads ../shared/data: native only (wasm32 has no filesystem).
#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests;

pub use method::{Method, ParseMethodError, RansacMode, Refine, Verify};
pub use pipeline::{Coarse, HypothesisMatches};
pub use prepare::{Prepared, prepare, prepare_for};
pub use refine::{
    LOW_CONFIDENCE, REFINE_ROUNDS, confidence, refine, refine_icp, refine_with_flips,
    supported_confidence, verified_hypothesis,
};

use crate::classical::fgr::FgrError;
use crate::classical::fpfh::FpfhError;
use crate::classical::icp::IcpError;
use crate::classical::ppf::PpfError;
use crate::classical::ransac::RansacError;
use crate::classical::teaser::TeaserError;
use crate::cloud::PointCloud;
use crate::prep::PrepError;
use crate::registration::RegistrationResult;
use crate::transform::RigidTransform;

/// Surface samples drawn from the model mesh before voxel downsampling.
pub const MODEL_SAMPLES: usize = 50_000;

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
    /// Which form of RANSAC `ransac` runs (default local optimisation).
    pub ransac: RansacMode,
    /// How a learned method picks its coarse pose among its hypotheses (default
    /// [`Verify::Icp`]: the one ICP takes to the best view score).
    pub verify: Verify,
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
    /// Fewer than [`prepare::MIN_PREPARED_POINTS`] points left after the voxel grid: no pose
    /// is determined by them.
    #[error(
        "the {what} has {points} point(s) after the voxel grid of {voxel} (of {given} given); \
         at least {min} are needed to determine a pose{}",
        too_few_points_hint(what, *points, *given)
    )]
    TooFewPoints {
        what: &'static str,
        points: usize,
        /// Its points before the voxel grid.
        given: usize,
        voxel: f32,
        min: usize,
    },
    /// A coordinate beyond [`prepare::MAX_COORDINATE`] (in any unit, far beyond any scene a
    /// depth camera sees): the arithmetic of registration would overflow `f32`.
    #[error(
        "the {what} has a coordinate of {value:e}, beyond ±{max:e}: is it in the right unit, \
         or corrupted?"
    )]
    CoordinateTooLarge {
        what: &'static str,
        value: f32,
        max: f32,
    },
    /// The method ended at a pose that no scene point supports: no model point lies within
    /// the correspondence distance of the scene there, so the pose says nothing.
    #[error(
        "{method} found no pose: at the pose it ended at, no model point lies within the \
         correspondence distance {distance} (maxCorrespondenceDistance) of a scene point"
    )]
    NoSupport { method: Method, distance: f32 },
    /// A voxel above [`prepare::MAX_VOXEL_FRACTION_OF_DIAMETER`] of the model's diameter: a
    /// handful of points would be left, and any pose would fit them.
    #[error(
        "the voxel size {voxel} is more than {max_fraction} × the model's diameter {diameter}: \
         too few points would be left to register (the default is 0.03 × the diameter)"
    )]
    VoxelTooCoarse {
        voxel: f32,
        diameter: f32,
        max_fraction: f32,
    },
    /// [`RegisterOptions::iterations`] of 0 or above [`Method::max_iterations`].
    #[error("iterations is {value}; {method} takes 1 to {max}")]
    IterationsOutOfRange {
        method: Method,
        value: usize,
        max: usize,
    },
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

/// Many points in a few voxels: the voxel (from the model's size) is far larger than the
/// cloud, which is almost always a unit mismatch the extent check let through (a whole room
/// scanned in m around a model in mm is only ~50× apart).
/// Only the target's: the model's voxel comes from its own diameter.
fn too_few_points_hint(what: &str, points: usize, given: usize) -> &'static str {
    if what == "target" && given >= 100 * points.max(1) {
        " — so many points in so few voxels: are both clouds in the same unit (mm vs m), or \
         is the voxel size too large?"
    } else {
        ""
    }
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
    /// The FPFH-based methods' feature time in ms, part of the method's `time_ms`
    /// ([`pipeline::Coarse::fpfh_ms`]).
    pub fpfh_ms: Option<f64>,
    /// [`confidence`] of the best pose.
    pub confidence: f32,
    /// A learned method's correspondences that went into its pose ([`Coarse::correspondences`]).
    pub correspondences: Option<usize>,
    /// A learned method's kept matches ([`Coarse::matches`]).
    pub matches: Vec<(glam::Vec3, glam::Vec3)>,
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

impl NetRef<'_> {
    /// The network's input configuration ([`prepare_for`]).
    pub fn input(&self) -> Option<&crate::prep::PrepareConfig> {
        #[cfg(feature = "net")]
        return Some(self.prepare);
        #[cfg(not(feature = "net"))]
        None
    }
}

/// [`register_timed`] with a network for the learned methods (`bpnet`, `dcp`); without one
/// they answer [`RegisterError::MethodUnavailable`]. The stages of [`pipeline`] in one go.
pub fn register_with(
    model: &PointCloud,
    target: &PointCloud,
    opts: &RegisterOptions,
    net: Option<NetRef<'_>>,
    clock: &mut dyn FnMut() -> f64,
) -> Result<Registered, RegisterError> {
    let t0 = clock();
    let p = prepare_for(model, target, opts, net.as_ref().and_then(NetRef::input))?;
    let t1 = clock();
    let mut coarse = pipeline::coarse(&p, opts, net, clock)?;
    let t2 = clock();
    coarse.result.time_ms = t2 - t1;
    let refined = pipeline::refine(&p, opts, &coarse)?.map(|mut r| {
        r.time_ms = clock() - t2;
        r
    });
    pipeline::finish(&p, opts, coarse, refined, t1 - t0)
}
