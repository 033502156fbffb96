//! Voting: each scene reference point pairs with every scene point within the model's
//! diameter; each pair's feature looks up the model pairs of the same (or a neighbouring)
//! bin, and each model pair votes for (model reference point, rotation about the normal)
//! in the reference point's accumulator. The peak is one pose hypothesis.

use glam::{Quat, Vec3};

use super::feature::{LocalFrame, pair_feature};
use super::model::PpfModel;
use crate::cloud::PointCloud;
use crate::knn::KdIndex;
use crate::transform::RigidTransform;

/// One hypothesis: a `scene_from_model` pose and its votes.
#[derive(Clone, Copy, Debug)]
pub struct Hypothesis {
    pub pose: RigidTransform,
    pub votes: u32,
}

/// The hypotheses of every `stride`-th scene point (`scene` has unit normals).
pub fn vote(model: &PpfModel, scene: &PointCloud, stride: usize) -> Vec<Hypothesis> {
    let Some(normals) = scene.normals.as_ref() else {
        return Vec::new();
    };
    let Ok(index) = KdIndex::build(&scene.points) else {
        return Vec::new();
    };
    let bins = model.options.angle_bins;
    let n_model = model.sampled.len();
    let mut acc = vec![0u32; n_model * bins];
    let mut keys = Vec::with_capacity(16);
    let mut out = Vec::new();
    let radius = model.diameter;
    // φ = θ_s − θ_m lies in (−2π, 2π): one wrap brings φ + π into [0, 2π).
    let per_rad = bins as f32 / std::f32::consts::TAU;
    let bin_of = |phi: f32| -> usize {
        let mut u = phi + std::f32::consts::PI;
        if u < 0.0 {
            u += std::f32::consts::TAU;
        } else if u >= std::f32::consts::TAU {
            u -= std::f32::consts::TAU;
        }
        ((u * per_rad) as usize).min(bins - 1)
    };
    for r in (0..scene.len()).step_by(stride.max(1)) {
        let (pr, nr) = (scene.points[r], normals[r]);
        let frame = LocalFrame::new(pr, nr);
        acc.iter_mut().for_each(|a| *a = 0);
        let mut any = false;
        for nb in index.within_radius(pr, radius) {
            if nb.index == r {
                continue;
            }
            let (pi, ni) = (scene.points[nb.index], normals[nb.index]);
            let Some(f) = pair_feature(pr, nr, pi, ni) else {
                continue;
            };
            let angle_s = frame.angle_of(pi);
            model.quantizer.keys_with_neighbours(&f, &mut keys);
            for &key in &keys {
                for e in model.bin(key) {
                    let b = bin_of(angle_s - e.angle);
                    acc[e.reference as usize * bins + b] += 1;
                    any = true;
                }
            }
        }
        if !any {
            continue;
        }
        let (best, votes) = peak(&acc, bins);
        let (m, b) = (best / bins, best % bins);
        let phi = -std::f32::consts::PI + (b as f32 + 0.5) * std::f32::consts::TAU / bins as f32;
        out.push(Hypothesis {
            pose: pose_from(&frame, &model.frames[m], phi),
            votes,
        });
    }
    out
}

/// The accumulator cell with the most votes, counting its two neighbouring angle bins
/// (circularly) with half weight, and its own count.
fn peak(acc: &[u32], bins: usize) -> (usize, u32) {
    let mut best = (0usize, 0u32, 0u32);
    for (row, cells) in acc.chunks_exact(bins).enumerate() {
        for b in 0..bins {
            let c = cells[b];
            if c == 0 {
                continue;
            }
            let s = 2 * c + cells[(b + 1) % bins] + cells[(b + bins - 1) % bins];
            if s > best.1 {
                best = (row * bins + b, s, c);
            }
        }
    }
    (best.0, best.2)
}

/// `scene_from_model = T_s⁻¹ · Rx(φ) · T_m` for the scene and model reference frames.
fn pose_from(scene: &LocalFrame, model: &LocalFrame, phi: f32) -> RigidTransform {
    let q: Quat =
        (scene.rotation.inverse() * Quat::from_rotation_x(phi) * model.rotation).normalize();
    let t: Vec3 = scene.origin - q * model.origin;
    RigidTransform::from_quat(q, t)
}
