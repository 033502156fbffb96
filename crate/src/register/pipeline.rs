//! One registration in stages — [`super::prepare_for`] → [`coarse`] (a learned method's
//! ends in [`verify`]) → [`refine`] → [`finish`]. [`super::register_with`] runs them in one
//! go; the npm package's job runs them one at a time (progress between stages, an
//! `AbortSignal` checked, and on WebGPU the network's readback awaited:
//! [`coarse_from_prediction`] after [`crate::net::Bpnet::predict_async`]).

use glam::Vec3;

use super::refine::supported_confidence;
use super::search::StartSearch;
use super::{Method, NetRef, Prepared, RegisterError, RegisterOptions, Registered, dispatch};
use crate::registration::RegistrationResult;
use crate::transform::RigidTransform;

/// What the method found, before refinement.
#[derive(Clone, Debug, PartialEq)]
pub struct Coarse {
    /// The method's pose (`camera_from_model`) and its inlier statistics on the prepared
    /// clouds at the ICP distance.
    pub result: RegistrationResult,
    /// Further hypotheses (`camera_from_model`) the [`super::Refine::IcpFlips`] refinement
    /// also starts from: a learned method's other RANSAC poses and every further draw's
    /// poses (after [`verify`], the first draw's pose among them when another was kept);
    /// none for the classical methods.
    pub alternatives: Vec<RigidTransform>,
    /// What each of [`Coarse::alternatives`] came from, in the same order (as
    /// [`Coarse::correspondences`] and [`Coarse::matches`] for the pose).
    pub alternative_support: Vec<HypothesisMatches>,
    /// A learned method's correspondences that went into its pose.
    pub correspondences: Option<usize>,
    /// A learned method's kept matches as (model-frame point, camera-frame point): the ones
    /// its pose came from.
    pub matches: Vec<(Vec3, Vec3)>,
    /// The FPFH-based methods' feature time in ms (part of the stage's; 0 without a clock).
    pub fpfh_ms: Option<f64>,
    /// [`super::refine_icp`] of [`Coarse::result`]'s pose, when [`verify`] computed it
    /// ([`super::Verify::Icp`]): the [`super::Refine::Icp`] refinement, which [`refine`]
    /// reuses rather than computing it again.
    pub verified: Option<RegistrationResult>,
}

/// The matches a hypothesis of [`Coarse`] came from, and their count.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HypothesisMatches {
    pub correspondences: Option<usize>,
    /// (model-frame point, camera-frame point), as [`Coarse::matches`].
    pub matches: Vec<(Vec3, Vec3)>,
}

impl Coarse {
    fn classical((result, fpfh_ms): (RegistrationResult, Option<f64>)) -> Self {
        Coarse {
            result,
            alternatives: Vec::new(),
            alternative_support: Vec::new(),
            correspondences: None,
            matches: Vec::new(),
            fpfh_ms,
            verified: None,
        }
    }
}

/// The coarse stage: the method of `opts` on the prepared clouds; the learned methods on
/// [`Prepared::net`] with `net` (CPU device: a synchronous readback). `clock` (ms) times the
/// FPFH of the methods that use it ([`Coarse::fpfh_ms`]).
pub fn coarse(
    p: &Prepared,
    opts: &RegisterOptions,
    net: Option<NetRef<'_>>,
    clock: &mut dyn FnMut() -> f64,
) -> Result<Coarse, RegisterError> {
    match (opts.method.is_learned(), net) {
        #[cfg(feature = "net")]
        (true, Some(n)) => {
            check_network(opts.method, n.net)?;
            let predict = |pair: &crate::prep::PreparedPair| {
                n.net
                    .predict(&pair.source.points, &pair.target.points, n.device)
                    .map_err(|source| RegisterError::Net {
                        method: opts.method,
                        source,
                    })
            };
            let mut coarse =
                coarse_from_prediction(p, opts.method, &predict(network_pair(p, opts.method)?)?)?;
            for pair in &p.net_draws {
                add_draw(&mut coarse, pair, &predict(pair)?);
            }
            verify(p, opts, &mut coarse)?;
            Ok(coarse)
        }
        _ => {
            #[cfg(not(feature = "net"))]
            let _ = net;
            Ok(Coarse::classical(dispatch::run(p, opts, clock)?))
        }
    }
}

/// The network's input of a learned method's registration: [`Prepared::net`].
pub fn network_pair(
    p: &Prepared,
    method: Method,
) -> Result<&crate::prep::PreparedPair, RegisterError> {
    p.net
        .as_ref()
        .ok_or_else(|| RegisterError::MethodUnavailable {
            method,
            reason: "the clouds were prepared without the network's input configuration \
                     (prepare_for with the network's PrepareConfig)"
                .to_owned(),
        })
}

/// DCP runs softmax-matcher weights, PRNet weights with PRNet's head, IDAM and IDAM-M weights
/// with IDAM's head, BPNet the rest: any other pairing is refused.
#[cfg(feature = "net")]
pub fn check_network(method: Method, net: &crate::net::Bpnet) -> Result<(), RegisterError> {
    let softmax = net.config().matcher == crate::net::Matcher::Softmax;
    let prnet = net.config().prnet.is_some();
    let idam = net.config().idam.is_some();
    let refuse = |reason: &str| {
        Err(RegisterError::MethodUnavailable {
            method,
            reason: reason.to_owned(),
        })
    };
    match method {
        Method::Bpnet | Method::Dcp | Method::Prnet if idam => {
            refuse("these weights are an IDAM network; run them with --method idam or idam-m")
        }
        Method::Prnet if !prnet => {
            refuse("these weights have no PRNet head; prnet runs weights trained with --loss prnet")
        }
        Method::Idam | Method::IdamM if !idam => refuse(
            "these weights have no IDAM head; idam and idam-m run weights trained with --loss idam",
        ),
        Method::Bpnet | Method::Dcp | Method::Idam | Method::IdamM if prnet => {
            refuse("these weights are a PRNet network; run them with --method prnet")
        }
        Method::Dcp if !softmax => refuse(
            "these weights are a Sinkhorn (BPNet) network; dcp runs weights trained with \
             --matcher softmax --loss pose-mse",
        ),
        _ => Ok(()),
    }
}

/// The coarse stage of a learned method from the network's prediction on [`Prepared::net`]:
/// the pose and hypotheses in original units, the inlier statistics on the prepared clouds.
#[cfg(feature = "net")]
pub fn coarse_from_prediction(
    p: &Prepared,
    method: Method,
    prediction: &crate::net::Prediction,
) -> Result<Coarse, RegisterError> {
    let pair = network_pair(p, method)?;
    let to_original = |pose| pair.normalisation.to_original(pose);
    Ok(Coarse {
        result: dispatch::net_result(p, to_original(&prediction.target_from_source)),
        alternatives: prediction.alternatives.iter().map(to_original).collect(),
        alternative_support: alternative_support(pair, prediction),
        correspondences: Some(prediction.correspondences),
        matches: original_matches(pair, &prediction.matches),
        fpfh_ms: None,
        verified: None,
    })
}

/// Matches as (source index, target index) into `pair`'s clouds, as (model-frame point,
/// camera-frame point) in original units; indices outside the clouds are dropped.
#[cfg(feature = "net")]
fn original_matches(pair: &crate::prep::PreparedPair, matches: &[(u32, u32)]) -> Vec<(Vec3, Vec3)> {
    let (m, t) = (pair.normalisation.model(), pair.normalisation.target());
    matches
        .iter()
        .filter_map(|&(i, j)| {
            let s = pair.source.points.get(i as usize)?;
            let q = pair.target.points.get(j as usize)?;
            Some((m.invert_point(*s), t.invert_point(*q)))
        })
        .collect()
}

/// What each of the prediction's alternatives came from, in original units, one per
/// alternative (empty where the prediction has none for it).
#[cfg(feature = "net")]
fn alternative_support(
    pair: &crate::prep::PreparedPair,
    prediction: &crate::net::Prediction,
) -> Vec<HypothesisMatches> {
    (0..prediction.alternatives.len())
        .map(|k| match prediction.alternative_support.get(k) {
            Some(s) => HypothesisMatches {
                correspondences: Some(s.correspondences),
                matches: original_matches(pair, &s.matches),
            },
            None => HypothesisMatches::default(),
        })
        .collect()
}

/// A further draw's prediction (on `pair`, one of [`Prepared::net_draws`]) into `coarse`:
/// its pose and its hypotheses, in original units, with their matches, become further
/// hypotheses (the first draw's pose stays the coarse result until [`verify`]).
#[cfg(feature = "net")]
pub fn add_draw(
    coarse: &mut Coarse,
    pair: &crate::prep::PreparedPair,
    prediction: &crate::net::Prediction,
) {
    let to_original = |pose| pair.normalisation.to_original(pose);
    let poses = std::iter::once(&prediction.target_from_source).chain(&prediction.alternatives);
    coarse.alternatives.extend(poses.map(to_original));
    coarse.alternative_support.push(HypothesisMatches {
        correspondences: Some(prediction.correspondences),
        matches: original_matches(pair, &prediction.matches),
    });
    coarse
        .alternative_support
        .extend(alternative_support(pair, prediction));
    debug_assert_eq!(coarse.alternative_support.len(), coarse.alternatives.len());
}

/// The last step of a learned method's coarse stage, once every draw is in
/// ([`add_draw`]): the hypothesis [`super::verified_hypothesis`] keeps by `opts.verify`
/// becomes the coarse result, with its matches and their count, and the first pose (with
/// its own) takes its place among the alternatives: the set the `icp-flips` refinement
/// starts from is unchanged (its order is not, so equal view scores may resolve otherwise).
/// Under [`super::Verify::Icp`] the kept hypothesis's ICP refinement is kept too
/// ([`Coarse::verified`]).
pub fn verify(
    p: &Prepared,
    opts: &RegisterOptions,
    coarse: &mut Coarse,
) -> Result<(), RegisterError> {
    let kept =
        super::refine::verify_hypotheses(p, &hypotheses(coarse), opts.verify, opts.viewpoint)?;
    keep(p, coarse, kept);
    Ok(())
}

/// The coarse pose, then its alternatives: the hypotheses [`verify`] chooses from.
fn hypotheses(coarse: &Coarse) -> Vec<RigidTransform> {
    let mut poses = Vec::with_capacity(1 + coarse.alternatives.len());
    poses.push(coarse.result.target_from_source);
    poses.extend_from_slice(&coarse.alternatives);
    poses
}

/// Makes hypothesis `k` of [`hypotheses`] the coarse result (its refinement, when
/// verification computed one, kept in [`Coarse::verified`]).
fn keep(p: &Prepared, coarse: &mut Coarse, (k, refined): (usize, Option<RegistrationResult>)) {
    coarse.verified = refined;
    let Some(i) = k.checked_sub(1) else {
        return;
    };
    let Some(&chosen) = coarse.alternatives.get(i) else {
        return;
    };
    if let Some(slot) = coarse.alternatives.get_mut(i) {
        *slot = coarse.result.target_from_source;
    }
    coarse.result = dispatch::net_result(p, chosen);
    debug_assert_eq!(coarse.alternative_support.len(), coarse.alternatives.len());
    if let Some(h) = coarse.alternative_support.get_mut(i) {
        std::mem::swap(&mut h.matches, &mut coarse.matches);
        std::mem::swap(&mut h.correspondences, &mut coarse.correspondences);
    }
}

/// [`verify`] as a search over ICP starts ([`StartSearch`], the npm package's job runs it in
/// slices) where it is one: [`super::Verify::Icp`] with two or more hypotheses; `None`
/// otherwise ([`verify`] runs the rest).
pub fn verify_search(p: &Prepared, opts: &RegisterOptions, coarse: &Coarse) -> Option<StartSearch> {
    if opts.verify != super::Verify::Icp {
        return None;
    }
    super::refine::verification_search(p, &hypotheses(coarse), opts.viewpoint)
}

/// [`verify`]'s outcome from a finished [`verify_search`].
pub fn verify_from_search(p: &Prepared, coarse: &mut Coarse, search: StartSearch) {
    keep(p, coarse, super::refine::verified(search.finish()));
}

/// The refinement stage: [`super::refine`] from the coarse pose and its hypotheses when
/// `opts.refine` asks for one ([`super::Refine::Icp`]: [`Coarse::verified`] when verification
/// computed it, the same refinement).
pub fn refine(
    p: &Prepared,
    opts: &RegisterOptions,
    coarse: &Coarse,
) -> Result<Option<RegistrationResult>, RegisterError> {
    if let (Some(super::Refine::Icp), Some(r)) = (opts.refine, &coarse.verified) {
        return Ok(Some(r.clone()));
    }
    opts.refine
        .map(|how| {
            super::refine(
                p,
                how,
                &coarse.result.target_from_source,
                &coarse.alternatives,
                opts.viewpoint,
            )
        })
        .transpose()
}

/// The refinement as a search over ICP starts ([`StartSearch`], the npm package's job runs it
/// in slices) where it is one: [`super::Refine::IcpFlips`]; `None` otherwise ([`refine`]).
pub fn refine_search(
    p: &Prepared,
    opts: &RegisterOptions,
    coarse: &Coarse,
) -> Result<Option<StartSearch>, RegisterError> {
    if opts.refine != Some(super::Refine::IcpFlips) {
        return Ok(None);
    }
    super::refine::flips_search(
        p,
        &coarse.result.target_from_source,
        &coarse.alternatives,
        opts.viewpoint,
    )
    .map(Some)
}

/// [`refine`]'s result from a finished [`refine_search`].
pub fn refine_from_search(search: StartSearch) -> Result<RegistrationResult, RegisterError> {
    super::refine::flips_result(search.finish())
}

/// The classical coarse stage as a search over ICP starts ([`StartSearch`], the npm package's
/// job runs it in slices) for the method that is one, `icp-multistart`; `None` for the others
/// ([`coarse`]).
pub fn coarse_search(
    p: &Prepared,
    opts: &RegisterOptions,
) -> Result<Option<StartSearch>, RegisterError> {
    match opts.method {
        Method::IcpMultistart => dispatch::multistart_search(p, opts).map(Some),
        _ => Ok(None),
    }
}

/// [`coarse`]'s result from a finished [`coarse_search`].
pub fn coarse_from_search(
    opts: &RegisterOptions,
    search: StartSearch,
) -> Result<Coarse, RegisterError> {
    let result = dispatch::multistart_result(search.finish(), opts)?;
    Ok(Coarse::classical((result, None)))
}

/// The last stage: the result, with the [`confidence`] of the best pose;
/// [`RegisterError::NoSupport`] when no scene point supports that pose (no inlier at the
/// correspondence distance: a RANSAC that found no consensus, an ICP start with no scene
/// point within reach).
pub fn finish(
    p: &Prepared,
    opts: &RegisterOptions,
    coarse: Coarse,
    refined: Option<RegistrationResult>,
    prepare_ms: f64,
) -> Result<Registered, RegisterError> {
    let best = refined.as_ref().unwrap_or(&coarse.result);
    let confidence = supported_confidence(p, &best.target_from_source, opts.viewpoint)?.ok_or(
        RegisterError::NoSupport {
            method: opts.method,
            distance: p.icp_distance,
        },
    )?;
    Ok(Registered {
        confidence,
        result: coarse.result,
        refined,
        voxel_size: p.voxel_size,
        max_correspondence_distance: p.icp_distance,
        model_points: p.model.len(),
        target_points: p.target.len(),
        prepare_ms,
        fpfh_ms: coarse.fpfh_ms,
        correspondences: coarse.correspondences,
        matches: coarse.matches,
    })
}
