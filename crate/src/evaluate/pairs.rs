//! `realreg eval render` and `realreg eval modelnet`: a method run through the product's
//! registration entry point ([`crate::register::register_with`]) on synthetic pairs with a
//! known pose — rendered depth of held-out meshes, or ModelNet40 partial-to-partial crops —
//! summarised as the paper's accuracy curves (rotation mAP at 5°…30°, translation mAP).

use serde::Serialize;

use crate::eval::metrics::rotation_error_deg;
use crate::register::{NetRef, RegisterOptions, register_with};
use crate::synth::TrainingPair;

/// Rotation thresholds of the paper's tables (degrees).
pub const ROTATION_THRESHOLDS: [f32; 6] = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0];
/// Translation thresholds (normalised units: the model spans `[-1, 1]`; ModelNet: its unit
/// sphere), L2 error.
pub const TRANSLATION_THRESHOLDS: [f32; 4] = [0.01, 0.05, 0.1, 0.2];

#[derive(Clone, Debug, Serialize)]
pub struct PairResult {
    pub rot_err_deg: f32,
    pub trans_err: f32,
    /// Before refinement (the method's own pose).
    pub coarse_rot_err_deg: f32,
    pub coarse_trans_err: f32,
    /// [`crate::register::Registered::confidence`] (0 on error).
    pub confidence: f32,
    pub time_ms: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct PairEval {
    pub pairs: usize,
    pub rotation_map: Vec<(f32, f32)>,
    pub coarse_rotation_map: Vec<(f32, f32)>,
    pub translation_map: Vec<(f32, f32)>,
    pub coarse_translation_map: Vec<(f32, f32)>,
    pub median_rot_err_deg: f32,
    pub median_trans_err: f32,
    pub failures: usize,
    pub median_time_ms: f64,
    pub results: Vec<PairResult>,
}

fn fraction_below(v: &[f32], t: f32) -> f32 {
    v.iter().filter(|&&x| x < t).count() as f32 / v.len().max(1) as f32
}

fn median_f32(mut v: Vec<f32>) -> f32 {
    v.sort_by(f32::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f32::NAN)
}

/// Registers every pair (`source` = model cloud, `target` = observation) and scores the
/// pose against `target_from_source`. `progress(done, total)` after each pair.
pub fn eval_pairs(
    pairs: &[TrainingPair],
    opts: &RegisterOptions,
    net: Option<NetRef<'_>>,
    progress: &mut dyn FnMut(usize, usize),
) -> PairEval {
    let start = std::time::Instant::now();
    let mut clock = || start.elapsed().as_secs_f64() * 1e3;
    let mut results = Vec::with_capacity(pairs.len());
    for (i, p) in pairs.iter().enumerate() {
        let t0 = clock();
        let o = RegisterOptions {
            viewpoint: p.viewpoint,
            ..*opts
        };
        let r = register_with(&p.source, &p.target, &o, net, &mut clock);
        let time_ms = clock() - t0;
        results.push(match r {
            Ok(r) => {
                let gt = &p.target_from_source;
                let best = &r.best().target_from_source;
                let coarse = &r.result.target_from_source;
                PairResult {
                    rot_err_deg: rotation_error_deg(best.rotation, gt.rotation),
                    trans_err: (best.translation - gt.translation).length(),
                    coarse_rot_err_deg: rotation_error_deg(coarse.rotation, gt.rotation),
                    coarse_trans_err: (coarse.translation - gt.translation).length(),
                    confidence: r.confidence,
                    time_ms,
                    error: None,
                }
            }
            Err(e) => PairResult {
                rot_err_deg: 180.0,
                trans_err: f32::INFINITY,
                coarse_rot_err_deg: 180.0,
                coarse_trans_err: f32::INFINITY,
                confidence: 0.0,
                time_ms,
                error: Some(e.to_string()),
            },
        });
        progress(i + 1, pairs.len());
    }
    summarise(results)
}

fn summarise(results: Vec<PairResult>) -> PairEval {
    let rot: Vec<f32> = results.iter().map(|r| r.rot_err_deg).collect();
    let coarse: Vec<f32> = results.iter().map(|r| r.coarse_rot_err_deg).collect();
    let trans: Vec<f32> = results.iter().map(|r| r.trans_err).collect();
    let coarse_trans: Vec<f32> = results.iter().map(|r| r.coarse_trans_err).collect();
    let mut times: Vec<f64> = results.iter().map(|r| r.time_ms).collect();
    times.sort_by(f64::total_cmp);
    PairEval {
        pairs: results.len(),
        rotation_map: ROTATION_THRESHOLDS
            .iter()
            .map(|&t| (t, fraction_below(&rot, t)))
            .collect(),
        coarse_rotation_map: ROTATION_THRESHOLDS
            .iter()
            .map(|&t| (t, fraction_below(&coarse, t)))
            .collect(),
        translation_map: TRANSLATION_THRESHOLDS
            .iter()
            .map(|&t| (t, fraction_below(&trans, t)))
            .collect(),
        coarse_translation_map: TRANSLATION_THRESHOLDS
            .iter()
            .map(|&t| (t, fraction_below(&coarse_trans, t)))
            .collect(),
        median_rot_err_deg: median_f32(rot),
        median_trans_err: median_f32(trans),
        failures: results.iter().filter(|r| r.error.is_some()).count(),
        median_time_ms: times.get(times.len() / 2).copied().unwrap_or(0.0),
        results,
    }
}

/// One row of the paper's table layout: `method | 5° 10° 15° 20° 25° 30° | t thresholds`.
pub fn table_row(label: &str, e: &PairEval, coarse: bool) -> String {
    let (rot, trans) = if coarse {
        (&e.coarse_rotation_map, &e.coarse_translation_map)
    } else {
        (&e.rotation_map, &e.translation_map)
    };
    let mut s = format!("| {label} |");
    for (_, v) in rot {
        s.push_str(&format!(" {v:.2} |"));
    }
    for (_, v) in trans {
        s.push_str(&format!(" {v:.2} |"));
    }
    s
}

/// The header matching [`table_row`].
pub fn table_header() -> String {
    let mut s = String::from("| method |");
    for t in ROTATION_THRESHOLDS {
        s.push_str(&format!(" {t}° |"));
    }
    for t in TRANSLATION_THRESHOLDS {
        s.push_str(&format!(" t<{t} |"));
    }
    s.push('\n');
    s.push_str(&"|---".repeat(1 + ROTATION_THRESHOLDS.len() + TRANSLATION_THRESHOLDS.len()));
    s.push('|');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fractions_and_medians() {
        let r = |rot: f32| PairResult {
            rot_err_deg: rot,
            trans_err: rot / 100.0,
            coarse_rot_err_deg: rot,
            coarse_trans_err: rot / 50.0,
            confidence: 0.5,
            time_ms: 1.0,
            error: None,
        };
        let e = summarise(vec![r(1.0), r(12.0), r(40.0), r(170.0)]);
        assert_eq!(e.rotation_map[0], (5.0, 0.25));
        assert_eq!(e.rotation_map[5], (30.0, 0.5));
        assert_eq!(e.median_rot_err_deg, 40.0);
        assert_eq!(e.translation_map[0], (0.01, 0.0));
        assert_eq!(e.translation_map[2], (0.1, 0.25));
        assert!(table_row("x", &e, false).starts_with("| x | 0.25 | 0.25 | 0.50 |"));
        // The coarse row reads the coarse errors, translation included.
        assert_eq!(e.coarse_translation_map[1], (0.05, 0.25));
        assert_eq!(e.translation_map[1], (0.05, 0.25));
        assert_eq!(e.coarse_translation_map[3], (0.2, 0.25));
        assert_eq!(e.translation_map[3], (0.2, 0.5));
        assert!(table_row("x", &e, true).ends_with("| 0.00 | 0.25 | 0.25 | 0.25 |"));
    }
}
