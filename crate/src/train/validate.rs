//! Validation on held-out pairs: rotation / translation errors and rotation mAP.

use burn::tensor::Device;
use serde::Serialize;

use crate::eval::metrics::rotation_error_deg;
use crate::net::Bpnet;
use crate::synth::TrainingPair;

/// Errors of the network's poses on a set of pairs (normalised units for translation).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ValidationStats {
    pub pairs: usize,
    pub median_rotation_deg: f32,
    pub median_translation: f32,
    /// Fraction of pairs with rotation error under 5°, 10°, 30°.
    pub rotation_map: [f32; 3],
    /// Pairs without a pose (degenerate matches; counted as 180° / ∞ errors).
    pub failures: usize,
    /// Pairs whose hard selection fell back to the most confident columns
    /// ([`crate::net::Prediction::low_confidence`]).
    pub low_confidence: usize,
    pub mean_correspondences: f32,
}

pub const ROTATION_THRESHOLDS_DEG: [f32; 3] = [5.0, 10.0, 30.0];

/// Runs `net` (an inference network on `device`) on every pair.
pub fn validate(net: &Bpnet, pairs: &[TrainingPair], device: &Device) -> ValidationStats {
    let mut rot = Vec::with_capacity(pairs.len());
    let mut trans = Vec::with_capacity(pairs.len());
    let (mut failures, mut corr, mut low) = (0, 0usize, 0);
    for p in pairs {
        match net.predict(&p.source.points, &p.target.points, device) {
            Ok(pred) => {
                rot.push(rotation_error_deg(
                    pred.target_from_source.rotation,
                    p.target_from_source.rotation,
                ));
                trans.push(
                    (pred.target_from_source.translation - p.target_from_source.translation)
                        .length(),
                );
                corr += pred.correspondences;
                low += usize::from(pred.low_confidence);
            }
            Err(_) => {
                failures += 1;
                rot.push(180.0);
                trans.push(f32::INFINITY);
            }
        }
    }
    let n = pairs.len().max(1) as f32;
    let map = ROTATION_THRESHOLDS_DEG.map(|t| rot.iter().filter(|&&r| r < t).count() as f32 / n);
    ValidationStats {
        pairs: pairs.len(),
        median_rotation_deg: median(&mut rot),
        median_translation: median(&mut trans),
        rotation_map: map,
        failures,
        low_confidence: low,
        mean_correspondences: corr as f32 / n,
    }
}

fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return f32::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}
