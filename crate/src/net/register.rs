//! BPNet as a registration method: the paper's preparation (guidelines 1 and 5) inside, the
//! pose mapped back to the original units.

use burn::tensor::Device;

use super::NetError;
use super::bpnet::{Bpnet, Prediction};
use crate::cloud::PointCloud;
use crate::prep::{PrepareConfig, PreparedPair, prepare_pair};
use crate::transform::RigidTransform;

/// A pose estimate of the network on one model / observation pair.
#[derive(Clone, Debug)]
pub struct NetEstimate {
    /// `camera_from_model` in the original units.
    pub camera_from_model: RigidTransform,
    /// Correspondences that went into Kabsch.
    pub correspondences: usize,
    /// See [`Prediction::low_confidence`].
    pub low_confidence: bool,
    /// Further hypotheses ([`Prediction::alternatives`]), `camera_from_model` in the
    /// original units.
    pub alternatives: Vec<RigidTransform>,
    /// The prepared (normalised, fixed-size) clouds the network saw.
    pub prepared: PreparedPair,
}

fn finish(prepared: PreparedPair, p: Prediction) -> NetEstimate {
    NetEstimate {
        camera_from_model: prepared.normalisation.to_original(&p.target_from_source),
        correspondences: p.correspondences,
        low_confidence: p.low_confidence,
        alternatives: p
            .alternatives
            .iter()
            .map(|a| prepared.normalisation.to_original(a))
            .collect(),
        prepared,
    }
}

/// [`prepare_pair`] (guidelines 1 and 5: the model normalised into [-1, 1], the target
/// centred and scaled with the model's scale, both voxel-downsampled with one voxel size and
/// subsampled to the configured sizes), the forward pass, selection and Kabsch, and the pose in original
/// units (CPU device: synchronous readback).
pub fn estimate(
    net: &Bpnet,
    model: &PointCloud,
    target: &PointCloud,
    cfg: &PrepareConfig,
    device: &Device,
) -> Result<NetEstimate, NetError> {
    let prepared = prepare_pair(model, target, cfg)?;
    let p = net.predict(&prepared.source.points, &prepared.target.points, device)?;
    Ok(finish(prepared, p))
}

/// [`estimate`] with an asynchronous readback (WebGPU).
pub async fn estimate_async(
    net: &Bpnet,
    model: &PointCloud,
    target: &PointCloud,
    cfg: &PrepareConfig,
    device: &Device,
) -> Result<NetEstimate, NetError> {
    let prepared = prepare_pair(model, target, cfg)?;
    let p = net
        .predict_async(&prepared.source.points, &prepared.target.points, device)
        .await?;
    Ok(finish(prepared, p))
}
