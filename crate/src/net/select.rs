//! Correspondence selection and the pose (guideline 4), on the host: the probabilities are
//! read back once (asynchronously on WebGPU) and everything after is plain Rust.

use glam::Vec3;

use crate::kabsch::{KabschError, weighted_kabsch};
use crate::transform::RigidTransform;

/// Matching probabilities of one pair, row-major: `rows × cols`, where for Sinkhorn the last
/// row and column are the outlier bin (`rows = N + 1`, `cols = M + 1`) and for the softmax
/// matcher there is no bin (`N × M`).
#[derive(Clone, Debug, PartialEq)]
pub struct MatchProbabilities {
    pub values: Vec<f32>,
    pub n: usize,
    pub m: usize,
    pub has_bin: bool,
}

impl MatchProbabilities {
    pub fn cols(&self) -> usize {
        self.m + usize::from(self.has_bin)
    }

    pub fn rows(&self) -> usize {
        self.n + usize::from(self.has_bin)
    }

    pub fn get(&self, i: usize, j: usize) -> f32 {
        self.values[i * self.cols() + j]
    }
}

/// One selected correspondence: source row `source`, target column `target`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Match {
    pub source: usize,
    pub target: usize,
    pub probability: f32,
}

/// BPNet's hard selection: for each target column `j`, the arg-max row over all rows (the bin
/// row included); kept when it is not the bin and its probability exceeds `threshold`.
pub fn hard_select(p: &MatchProbabilities, threshold: f32) -> Vec<Match> {
    let mut out = Vec::new();
    for j in 0..p.m {
        let mut best = (0usize, f32::NEG_INFINITY);
        for i in 0..p.rows() {
            let v = p.get(i, j);
            if v > best.1 {
                best = (i, v);
            }
        }
        let (i, v) = best;
        if i < p.n && v > threshold {
            out.push(Match {
                source: i,
                target: j,
                probability: v,
            });
        }
    }
    out
}

/// [`hard_select`], or — when it keeps fewer than `min_keep` columns (an untrained or
/// uncertain network that sends every column to the bin) — up to `min_keep` pairs taken
/// greedily by non-bin probability, each source row and target column used once. The second
/// value says whether the fallback was used.
pub fn hard_select_at_least(
    p: &MatchProbabilities,
    threshold: f32,
    min_keep: usize,
) -> (Vec<Match>, bool) {
    let kept = hard_select(p, threshold);
    if kept.len() >= min_keep {
        return (kept, false);
    }
    let mut all: Vec<Match> = (0..p.n)
        .flat_map(|i| {
            (0..p.m).map(move |j| Match {
                source: i,
                target: j,
                probability: p.get(i, j),
            })
        })
        .collect();
    all.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    let (mut rows, mut cols) = (vec![false; p.n], vec![false; p.m]);
    let mut out = Vec::with_capacity(min_keep);
    for m in all {
        if out.len() == min_keep {
            break;
        }
        if !rows[m.source] && !cols[m.target] {
            rows[m.source] = true;
            cols[m.target] = true;
            out.push(m);
        }
    }
    (out, true)
}

/// Candidate matches for a robust estimator: for each target column, its `per_column` most
/// probable source rows (the bin ignored), most probable first overall.
pub fn candidate_matches(p: &MatchProbabilities, per_column: usize) -> Vec<Match> {
    let mut out = Vec::with_capacity(p.m * per_column);
    let mut column: Vec<(usize, f32)> = Vec::with_capacity(p.n);
    for j in 0..p.m {
        column.clear();
        column.extend((0..p.n).map(|i| (i, p.get(i, j))));
        let k = per_column.min(column.len());
        if k == 0 {
            continue;
        }
        column.select_nth_unstable_by(k - 1, |a, b| b.1.total_cmp(&a.1));
        out.extend(column[..k].iter().map(|&(i, v)| Match {
            source: i,
            target: j,
            probability: v,
        }));
    }
    out.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    out
}

/// RANSAC on candidate matches: `target_from_source`, and its inlier count (source points
/// with a target point within `inlier_distance`).
pub fn ransac_pose(
    source: &[Vec3],
    target: &[Vec3],
    candidates: &[Match],
    inlier_distance: f32,
    seed: u64,
) -> Result<(RigidTransform, usize), crate::classical::ransac::RansacError> {
    use crate::classical::ransac::{RansacOptions, ransac_correspondences};
    use crate::cloud::PointCloud;
    let corres: Vec<(u32, u32)> = candidates
        .iter()
        .map(|m| (m.source as u32, m.target as u32))
        .collect();
    let opts = RansacOptions {
        max_correspondence_distance: inlier_distance,
        max_iterations: 5000,
        confidence: 0.999,
        seed,
        ..Default::default()
    };
    let r = ransac_correspondences(
        &PointCloud::new(source.to_vec()),
        &PointCloud::new(target.to_vec()),
        &corres,
        &opts,
    )?;
    Ok((r.target_from_source, r.inliers))
}

/// Sequential RANSAC: [`ransac_pose`] on `candidates`, then again on the candidates the
/// poses found so far do not explain (farther than `inlier_distance` under each), up to
/// `max` poses, most inliers first; a later pose is kept only with at least `min_inliers`
/// inliers. The first is [`ransac_pose`]'s own answer. A symmetric part or a repeated
/// structure gives a score map with several consistent match sets: each becomes a pose
/// hypothesis that a verification stage (view score after ICP) can choose from.
pub fn ransac_hypotheses(
    source: &[Vec3],
    target: &[Vec3],
    candidates: &[Match],
    inlier_distance: f32,
    seed: u64,
    max: usize,
    min_inliers: usize,
) -> Result<Vec<(RigidTransform, usize)>, crate::classical::ransac::RansacError> {
    let explained = |pose: &RigidTransform, m: &Match| {
        (pose.apply_point(source[m.source]) - target[m.target]).length() <= inlier_distance
    };
    let first = ransac_pose(source, target, candidates, inlier_distance, seed)?;
    let mut out = vec![first];
    let mut left: Vec<Match> = candidates.to_vec();
    while out.len() < max {
        let Some(last) = out.last() else { break };
        left.retain(|m| !explained(&last.0, m));
        if left.len() < 3 {
            break;
        }
        match ransac_pose(
            source,
            target,
            &left,
            inlier_distance,
            seed + out.len() as u64,
        ) {
            Ok(h) if h.1 >= min_inliers => out.push(h),
            _ => break,
        }
    }
    Ok(out)
}

/// Kabsch on the hard matches: `target_from_source`.
pub fn pose_from_matches(
    source: &[Vec3],
    target: &[Vec3],
    matches: &[Match],
) -> Result<RigidTransform, KabschError> {
    let s: Vec<Vec3> = matches.iter().map(|m| source[m.source]).collect();
    let t: Vec<Vec3> = matches.iter().map(|m| target[m.target]).collect();
    weighted_kabsch(&s, &t, None)
}

/// DCP / RPM-Net's weighted selection: each source point's soft correspondence
/// `Σ_j P_ij t_j / Σ_j P_ij` (bin excluded), weighted by `Σ_j P_ij`, then weighted Kabsch.
pub fn weighted_pose(
    source: &[Vec3],
    target: &[Vec3],
    p: &MatchProbabilities,
) -> Result<RigidTransform, KabschError> {
    let mut soft = Vec::with_capacity(p.n);
    let mut weights = Vec::with_capacity(p.n);
    for i in 0..p.n {
        let row = &p.values[i * p.cols()..i * p.cols() + p.m];
        let w: f32 = row.iter().sum();
        let sum = row
            .iter()
            .zip(target)
            .fold(Vec3::ZERO, |acc, (&pij, &t)| acc + t * pij);
        soft.push(if w > 0.0 { sum / w } else { Vec3::ZERO });
        weights.push(w.max(0.0));
    }
    weighted_kabsch(&source[..p.n], &soft, Some(&weights))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn probs(values: Vec<f32>, n: usize, m: usize) -> MatchProbabilities {
        MatchProbabilities {
            values,
            n,
            m,
            has_bin: true,
        }
    }

    #[test]
    fn hard_selection_drops_bin_assigned_and_low_score_columns() {
        // N = 2, M = 3 (+ bins). Column 0 → row 1 (0.9), column 1 → the bin (0.6),
        // column 2 → row 0 but only 0.01 < 0.02.
        #[rustfmt::skip]
        let p = probs(vec![
            0.05, 0.1, 0.01, 0.0,
            0.9,  0.2, 0.005, 0.0,
            0.05, 0.6, 0.004, 0.0,
        ], 2, 3);
        let m = hard_select(&p, 0.02);
        assert_eq!(
            m,
            vec![Match {
                source: 1,
                target: 0,
                probability: 0.9
            }]
        );
        assert_eq!(hard_select(&p, 0.0).len(), 2);
        // Fewer than 3 kept: the best real row of the 3 most confident columns instead.
        let (m, fallback) = hard_select_at_least(&p, 0.02, 3);
        assert!(fallback);
        let picked: Vec<(usize, usize)> = m.iter().map(|m| (m.source, m.target)).collect();
        // Greedy, one use per row and column: (1, 0) at 0.9, then (0, 1) at 0.1.
        assert_eq!(picked, vec![(1, 0), (0, 1)]);
        assert!(!hard_select_at_least(&p, 0.0, 2).1);
    }

    fn cloud() -> Vec<Vec3> {
        (0..12)
            .map(|i| {
                let f = i as f32;
                Vec3::new((f * 0.7).sin(), (f * 1.3).cos(), f * 0.1 - 0.5)
            })
            .collect()
    }

    #[test]
    fn kabsch_on_the_ground_truth_assignment_recovers_the_pose_exactly() {
        let source = cloud();
        let pose = RigidTransform::new(
            glam::Mat3::from_quat(Quat::from_euler(glam::EulerRot::ZYX, 2.5, -0.7, 1.9)),
            Vec3::new(0.3, -0.2, 0.9),
        );
        // Target: a permutation of the transformed source plus two outliers.
        let perm: Vec<usize> = (0..12).map(|i| (i * 5) % 12).collect();
        let mut target: Vec<Vec3> = perm.iter().map(|&i| pose.apply_point(source[i])).collect();
        target.push(Vec3::splat(9.0));
        target.push(Vec3::splat(-9.0));
        let (n, m) = (source.len(), target.len());
        let mut values = vec![0.0f32; (n + 1) * (m + 1)];
        for (j, &i) in perm.iter().enumerate() {
            values[i * (m + 1) + j] = 1.0;
        }
        values[n * (m + 1) + 12] = 1.0;
        values[n * (m + 1) + 13] = 1.0;
        let p = probs(values, n, m);
        let matches = hard_select(&p, 0.02);
        assert_eq!(matches.len(), 12);
        let est = pose_from_matches(&source, &target, &matches).unwrap();
        let (dr, dt) = est.difference(&pose);
        assert!(dr < 1e-2 && dt < 1e-5, "{dr} {dt}");
        let est = weighted_pose(&source, &target, &p).unwrap();
        let (dr, dt) = est.difference(&pose);
        assert!(dr < 1e-2 && dt < 1e-5, "weighted: {dr} {dt}");
    }

    /// `n` points on a wavy, non-degenerate curve.
    fn wavy(n: usize) -> Vec<Vec3> {
        (0..n)
            .map(|i| {
                let f = i as f32;
                Vec3::new((f * 0.7).sin(), (f * 1.3).cos(), (f * 0.37).sin() * 0.8)
            })
            .collect()
    }

    #[test]
    fn ransac_on_candidates_recovers_the_pose_with_most_candidates_wrong() {
        // 60 source points; per target column the true row has probability 0.3 and a wrong
        // row 0.5, so the best candidate is wrong everywhere and only the second is right.
        let source = wavy(60);
        let pose = RigidTransform::new(
            glam::Mat3::from_quat(Quat::from_euler(glam::EulerRot::ZYX, 2.9, 1.2, -2.2)),
            Vec3::new(0.4, 0.1, -0.3),
        );
        let perm: Vec<usize> = (0..40).map(|j| (j * 7 + 3) % 60).collect();
        let target: Vec<Vec3> = perm.iter().map(|&i| pose.apply_point(source[i])).collect();
        let (n, m) = (source.len(), target.len());
        let mut values = vec![0.0f32; (n + 1) * (m + 1)];
        for (j, &i) in perm.iter().enumerate() {
            values[i * (m + 1) + j] = 0.3;
            values[((i + 17) % n) * (m + 1) + j] = 0.5;
        }
        let p = probs(values, n, m);
        let hard = pose_from_matches(&source, &target, &hard_select(&p, 0.02)).unwrap();
        assert!(hard.difference(&pose).0 > 0.2, "hard selection is fooled");
        let c = candidate_matches(&p, 2);
        assert_eq!(c.len(), 2 * m);
        let (est, inliers) = ransac_pose(&source, &target, &c, 0.01, 3).unwrap();
        let (dr, dt) = est.difference(&pose);
        assert!(dr < 1e-3 && dt < 1e-3, "{dr} {dt}");
        assert_eq!(inliers, 40);
    }

    #[test]
    fn sequential_ransac_finds_both_poses_of_a_two_way_ambiguous_map() {
        // Half of the target columns are the source under pose A, the other half under
        // pose B; each column's only candidate is its true row. One RANSAC answers one pose;
        // the sequential hypotheses give both, the larger set first.
        let source = wavy(80);
        let a = RigidTransform::new(
            glam::Mat3::from_quat(Quat::from_euler(glam::EulerRot::ZYX, 0.4, -0.3, 1.1)),
            Vec3::new(0.2, 0.0, 0.5),
        );
        let b = RigidTransform::new(
            glam::Mat3::from_quat(Quat::from_euler(glam::EulerRot::ZYX, 2.6, 0.9, -1.7)),
            Vec3::new(-0.4, 0.3, 0.1),
        );
        let rows: Vec<usize> = (0..50).map(|j| (j * 3 + 1) % 80).collect();
        let target: Vec<Vec3> = rows
            .iter()
            .enumerate()
            .map(|(j, &i)| if j < 30 { a } else { b }.apply_point(source[i]))
            .collect();
        let candidates: Vec<Match> = rows
            .iter()
            .enumerate()
            .map(|(j, &i)| Match {
                source: i,
                target: j,
                probability: 0.5,
            })
            .collect();
        let h = ransac_hypotheses(&source, &target, &candidates, 0.01, 0, 4, 10).unwrap();
        assert_eq!(h.len(), 2, "two consistent sets, nothing left after them");
        let (dr, dt) = h[0].0.difference(&a);
        assert!(dr < 1e-3 && dt < 1e-3, "first = the larger set: {dr} {dt}");
        let (dr, dt) = h[1].0.difference(&b);
        assert!(dr < 1e-3 && dt < 1e-3, "second = the other: {dr} {dt}");
        assert_eq!(
            ransac_hypotheses(&source, &target, &candidates, 0.01, 0, 1, 10)
                .unwrap()
                .len(),
            1
        );
        // A minimum above the second set's size keeps only the first.
        assert_eq!(
            ransac_hypotheses(&source, &target, &candidates, 0.01, 0, 4, 25)
                .unwrap()
                .len(),
            1
        );
    }
}
