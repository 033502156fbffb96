//! Runs one [`Method`] on prepared clouds.

use super::{Method, Prepared, RegisterError, RegisterOptions};
use crate::classical::correspondence::match_features;
use crate::classical::fgr::{FgrOptions, fgr};
use crate::classical::fpfh::{Features, compute_fpfh};
use crate::classical::icp::{IcpOptions, IcpVariant, icp};
use crate::classical::ppf::{PpfModelOptions, PpfOptions, cached_model, ppf_register};
use crate::classical::ransac::{RansacOptions, ransac_fpfh};
use crate::classical::teaser::{TeaserOptions, teaser_register};
use crate::knn::KdIndex;
use crate::registration::{RegistrationResult, inlier_stats};
use crate::transform::RigidTransform;

/// FPFH radius in voxels (DESIGN: "FPFH radius 5 voxels") and neighbour cap (Open3D's
/// tutorial).
pub const FPFH_RADIUS_VOXELS: f32 = 5.0;
pub const FPFH_MAX_NN: usize = 100;

pub(super) fn run(
    p: &Prepared,
    opts: &RegisterOptions,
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
        m @ (Method::Dcp | Method::Prnet | Method::Idam) => Err(RegisterError::MethodUnavailable {
            method: m,
            reason: "the learned baselines come with a later issue".to_owned(),
        }),
    }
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

/// BPNet on the raw clouds (it prepares them itself: guidelines 1 and 5); the inlier
/// statistics on the prepared (voxelised) clouds, at the ICP distance.
#[cfg(feature = "net")]
pub(super) fn run_net(
    model: &crate::cloud::PointCloud,
    target: &crate::cloud::PointCloud,
    p: &Prepared,
    n: super::NetRef<'_>,
) -> Result<RegistrationResult, RegisterError> {
    let est =
        crate::net::register::estimate(n.net, model, target, n.prepare, n.device).map_err(|e| {
            RegisterError::Net {
                method: Method::Bpnet,
                message: e.to_string(),
            }
        })?;
    Ok(net_result(p, est.camera_from_model))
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
