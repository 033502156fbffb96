//! Runs one [`Method`] on prepared clouds.

use super::search::{Best, OnFailure, StartSearch, required};
use super::{Method, Prepared, RegisterError, RegisterOptions};
use crate::classical::correspondence::match_features;
use crate::classical::fgr::{FgrOptions, fgr};
use crate::classical::fpfh::{Features, compute_fpfh};
use crate::classical::icp::{IcpOptions, IcpVariant, icp};
use crate::classical::ppf::{PpfModelOptions, PpfOptions, cached_model, ppf_register};
use crate::classical::ransac::{
    LO_CANDIDATES, LO_REFITS, RansacOptions, RansacScoring, ransac_fpfh,
};
use crate::classical::teaser::{TeaserOptions, teaser_register};
use crate::knn::KdIndex;
use crate::registration::{RegistrationResult, inlier_stats};
use crate::transform::RigidTransform;

/// FPFH radius in voxels (DESIGN: "FPFH radius 5 voxels") and neighbour cap (Open3D's
/// tutorial).
pub const FPFH_RADIUS_VOXELS: f32 = 5.0;
pub const FPFH_MAX_NN: usize = 100;

/// The method's result and, for the FPFH-based methods, the time of their FPFH in ms (by
/// `clock`; 0 without one).
pub(super) fn run(
    p: &Prepared,
    opts: &RegisterOptions,
    clock: &mut dyn FnMut() -> f64,
) -> Result<(RegistrationResult, Option<f64>), RegisterError> {
    let mut fpfh_ms = None;
    let result = run_method(p, opts, &mut |p| {
        let t = clock();
        let f = features(p);
        fpfh_ms = Some(clock() - t);
        f
    })?;
    Ok((result, fpfh_ms))
}

/// [`run`] with `features` computing (and timing) both clouds' FPFH.
fn run_method(
    p: &Prepared,
    opts: &RegisterOptions,
    features: &mut dyn FnMut(&Prepared) -> Result<(Features, Features), RegisterError>,
) -> Result<RegistrationResult, RegisterError> {
    let v = p.voxel_size;
    let dist = |voxels: f32| opts.max_correspondence_distance.unwrap_or(voxels * v);
    match opts.method {
        Method::Icp | Method::IcpPlane => {
            let variant = if opts.method == Method::Icp {
                IcpVariant::PointToPoint
            } else {
                IcpVariant::PointToPlane
            };
            let o = IcpOptions {
                variant,
                max_iterations: opts.iterations.unwrap_or(30),
                ..IcpOptions::new(p.icp_distance)
            };
            let init = opts.init.unwrap_or_else(|| centroid_alignment(p));
            Ok(icp(&p.model, &p.target, &init, &o)?)
        }
        Method::IcpMultistart => multistart_result(multistart_search(p, opts)?.run(p)?, opts),
        Method::Fgr => {
            let (fm, ft) = features(p)?;
            let mut o = FgrOptions {
                maximum_correspondence_distance: dist(0.5) as f64,
                seed: opts.seed,
                ..FgrOptions::default()
            };
            if let Some(n) = opts.iterations {
                o.iteration_number = n;
            }
            Ok(fgr(&p.model, &p.target, &fm, &ft, &o)?)
        }
        Method::Ransac => {
            let (fm, ft) = features(p)?;
            let mut o = RansacOptions {
                max_correspondence_distance: dist(1.5),
                seed: opts.seed,
                ..RansacOptions::default()
            };
            if opts.ransac == super::RansacMode::Lo {
                o.candidates = LO_CANDIDATES;
                o.refit_iterations = LO_REFITS;
                o.scoring = match opts.viewpoint.eye() {
                    Some(eye) => RansacScoring::View { eye: Some(eye) },
                    None => RansacScoring::Fitness,
                };
            }
            if let Some(n) = opts.iterations {
                o.max_iterations = n;
            }
            Ok(ransac_fpfh(&p.model, &p.target, &fm, &ft, &o)?)
        }
        Method::Teaser => {
            let (fm, ft) = features(p)?;
            let pairs = match_features(&fm, &ft, true);
            let pick = |cloud: &crate::cloud::PointCloud, first: bool| -> Vec<glam::Vec3> {
                pairs
                    .iter()
                    .filter_map(|&(a, b)| cloud.points.get(if first { a } else { b } as usize))
                    .copied()
                    .collect()
            };
            let (src, tgt) = (pick(&p.model, true), pick(&p.target, false));
            let noise = dist(1.0);
            let mut o = TeaserOptions::new(noise);
            if let Some(n) = opts.iterations {
                o.rotation_max_iterations = n;
            }
            let s = teaser_register(&src, &tgt, &o)?;
            let index = KdIndex::build(&p.target.points)
                .map_err(crate::prep::PrepError::from)
                .map_err(|source| RegisterError::Prep {
                    what: "target index",
                    source,
                })?;
            let stats = inlier_stats(&p.model.points, &index, &s.target_from_source, noise);
            Ok(RegistrationResult::from_transform(
                s.target_from_source,
                stats,
                s.gnc_converged,
                s.gnc_iterations,
            ))
        }
        Method::Ppf => {
            let table = cached_model(&p.model, &PpfModelOptions::default())?;
            let mut o = PpfOptions {
                eye: opts.viewpoint.eye(),
                ..PpfOptions::default()
            };
            if let Some(n) = opts.iterations {
                o.icp_iterations = n;
            }
            Ok(ppf_register(&table, &p.target, &o)?.result)
        }
        Method::Bpnet => Err(RegisterError::MethodUnavailable {
            method: Method::Bpnet,
            reason: "it needs network weights (CLI: --weights; library: register_with and a \
                     loaded network)"
                .to_owned(),
        }),
        Method::Dcp => Err(RegisterError::MethodUnavailable {
            method: Method::Dcp,
            reason: "it needs DCP network weights (CLI: the bundled crate/weights/dcp-small.rrw \
                     or --weights; library: register_with and a loaded network)"
                .to_owned(),
        }),
        Method::Prnet => Err(RegisterError::MethodUnavailable {
            method: Method::Prnet,
            reason: "it needs PRNet network weights (CLI: the bundled \
                     crate/weights/prnet-small.rrw or --weights; library: register_with and a \
                     loaded network)"
                .to_owned(),
        }),
        Method::Idam | Method::IdamM => Err(RegisterError::MethodUnavailable {
            method: opts.method,
            reason: "it needs IDAM network weights (CLI: the bundled \
                     crate/weights/idam-small.rrw or idam-m-small.rrw, or --weights; library: \
                     register_with and a loaded network)"
                .to_owned(),
        }),
    }
}

/// Start rotations of `icp-multistart` by default: 128 super-Fibonacci rotations leave no
/// rotation farther than 42° from one of them, 99 % within 38° (64: 60° and 49°; 256: 35°
/// and 30°). ICP's basin on the LM-O frame is about 30–45° (BENCHMARKS.md).
pub const MULTISTART_ROTATIONS: usize = 128;

/// [`Method::IcpMultistart`] as a search: the model's centroid on the target's, turned by
/// each of `opts.iterations` (default [`MULTISTART_ROTATIONS`]) rotations spread over SO(3)
/// ([`super_fibonacci`]), each to be refined by [`super::refine_icp`]
/// ([`multistart_result`] keeps the best by [`crate::registration::view_score`] at one voxel).
pub(super) fn multistart_search(
    p: &Prepared,
    opts: &RegisterOptions,
) -> Result<StartSearch, RegisterError> {
    let (cm, ct) = match (p.model.centroid(), p.target.centroid()) {
        (Some(m), Some(t)) => (m, t),
        _ => {
            return Err(RegisterError::Empty {
                what: "model or target",
                when: "",
            });
        }
    };
    let n = opts.iterations.unwrap_or(MULTISTART_ROTATIONS);
    let starts = super_fibonacci(n.max(1))
        .into_iter()
        .map(|q| {
            let r = glam::Mat3::from_quat(q);
            RigidTransform::new(r, ct - r * cm)
        })
        .collect();
    StartSearch::new(p, starts, opts.viewpoint, OnFailure::Stop)
}

/// [`Method::IcpMultistart`]'s result from its search's best; its `iterations` are the
/// starts.
pub(super) fn multistart_result(
    best: Option<Best>,
    opts: &RegisterOptions,
) -> Result<RegistrationResult, RegisterError> {
    let mut r = required(best, "start rotations", "")?;
    r.iterations = opts.iterations.unwrap_or(MULTISTART_ROTATIONS);
    Ok(r)
}

/// `n` unit quaternions spread evenly over SO(3): Alexa's super-Fibonacci spirals (CVPR 2022).
pub fn super_fibonacci(n: usize) -> Vec<glam::Quat> {
    const PHI: f64 = std::f64::consts::SQRT_2;
    const PSI: f64 = 1.533_751_168_755_204_3;
    (0..n)
        .map(|i| {
            let s = i as f64 + 0.5;
            let r = (s / n as f64).sqrt();
            let big_r = (1.0 - s / n as f64).sqrt();
            let alpha = std::f64::consts::TAU * s / PHI;
            let beta = std::f64::consts::TAU * s / PSI;
            glam::Quat::from_xyzw(
                (r * alpha.sin()) as f32,
                (r * alpha.cos()) as f32,
                (big_r * beta.sin()) as f32,
                (big_r * beta.cos()) as f32,
            )
            .normalize()
        })
        .collect()
}

/// FPFH of both prepared clouds (radius [`FPFH_RADIUS_VOXELS`] voxels).
fn features(p: &Prepared) -> Result<(Features, Features), RegisterError> {
    let r = FPFH_RADIUS_VOXELS * p.voxel_size;
    Ok((
        compute_fpfh(&p.model, r, FPFH_MAX_NN)?,
        compute_fpfh(&p.target, r, FPFH_MAX_NN)?,
    ))
}

/// Identity rotation, model centroid onto target centroid.
fn centroid_alignment(p: &Prepared) -> RigidTransform {
    match (p.model.centroid(), p.target.centroid()) {
        (Some(m), Some(t)) => RigidTransform::from_translation(t - m),
        _ => RigidTransform::IDENTITY,
    }
}

/// The shared result of a learned method's pose.
#[cfg(feature = "net")]
pub(crate) fn net_result(p: &Prepared, camera_from_model: RigidTransform) -> RegistrationResult {
    let stats = match KdIndex::build(&p.target.points) {
        Ok(index) => inlier_stats(&p.model.points, &index, &camera_from_model, p.icp_distance),
        Err(_) => Default::default(),
    };
    RegistrationResult::from_transform(camera_from_model, stats, true, 1)
}
