use super::*;
use crate::classical::fpfh::test_support::*;

fn options() -> RansacOptions {
    RansacOptions {
        max_correspondence_distance: 1.5 * VOXEL,
        seed: 11,
        ..Default::default()
    }
}

/// Rotation error (degrees) and translation error (m) of `t` against `truth`.
fn errors(t: &RigidTransform, truth: &RigidTransform) -> (f32, f32) {
    t.difference(truth)
}

#[test]
fn recovers_a_full_rotation_pose_and_its_inverse() {
    let (source, target, pose) = pose_pair(21);
    let (fs, ft) = (features(&source), features(&target));
    let r = ransac_fpfh(&source, &target, &fs, &ft, &options()).unwrap();
    let (dr, dt) = errors(&r.target_from_source, &pose);
    eprintln!(
        "ransac: rot {dr:.2}° t {dt:.4} m, fitness {:.3}, {} iterations",
        r.fitness, r.iterations
    );
    // Thresholds: 3° and 2 voxels (0.1 m); a wrong pose is off by tens of degrees.
    assert!(dr < 3.0 && dt < 2.0 * VOXEL, "rot {dr}° t {dt}");
    let back = ransac_fpfh(&target, &source, &ft, &fs, &options()).unwrap();
    let (br, bt) = errors(&back.target_from_source, &pose.inverse());
    eprintln!("swapped: rot {br:.2}° t {bt:.4} m");
    assert!(br < 3.0 && bt < 2.0 * VOXEL, "swapped: rot {br}° t {bt}");
}

#[test]
fn deterministic_for_a_seed() {
    let (source, target, _) = pose_pair(22);
    let (fs, ft) = (features(&source), features(&target));
    let o = RansacOptions {
        max_iterations: 2000,
        ..options()
    };
    let a = ransac_fpfh(&source, &target, &fs, &ft, &o).unwrap();
    let b = ransac_fpfh(&source, &target, &fs, &ft, &o).unwrap();
    assert_eq!(a, b);
}

#[test]
fn real_fragments_do_not_panic() {
    let (s, t) = (downsample(&fragment(0)), downsample(&fragment(1)));
    let (fs, ft) = (features(&s), features(&t));
    let r = ransac_fpfh(&s, &t, &fs, &ft, &options()).unwrap();
    let (dr, dt) = errors(&r.target_from_source, &RigidTransform::IDENTITY);
    eprintln!(
        "bin0→bin1 ransac: rot {dr:.2}° t {dt:.4}, fitness {:.3} rmse {:.4}, {} its",
        r.fitness, r.inlier_rmse, r.iterations
    );
}

#[test]
fn checkers_and_errors() {
    let s = [Vec3::ZERO, Vec3::X, Vec3::Y];
    assert!(edge_lengths_similar(&s, &s, 0.9));
    assert!(!edge_lengths_similar(
        &s,
        &[Vec3::ZERO, Vec3::X * 2.0, Vec3::Y],
        0.9
    ));
    let c = PointCloud::new(s.to_vec());
    let f = Features {
        dim: 33,
        data: vec![0.0; 66],
    };
    assert!(matches!(
        ransac_fpfh(&c, &c, &f, &f, &options()),
        Err(RansacError::FeatureCount { .. })
    ));
    let f3 = Features {
        dim: 33,
        data: vec![0.0; 99],
    };
    let bad = RansacOptions {
        ransac_n: 2,
        ..options()
    };
    assert_eq!(
        ransac_fpfh(&c, &c, &f3, &f3, &bad),
        Err(RansacError::BadSampleSize(2))
    );
}

fn local(scoring: RansacScoring) -> RansacOptions {
    RansacOptions {
        candidates: LO_CANDIDATES,
        refit_iterations: LO_REFITS,
        scoring,
        max_iterations: 3000,
        ..options()
    }
}

#[test]
fn local_optimisation_by_fitness_never_scores_below_the_plain_best() {
    // The hypotheses and the iteration cap are the plain run's; the plain best is the first
    // candidate, refitted at least as often, and the pick is the best by fitness.
    for seed in [23, 24] {
        let (source, target, pose) = pose_pair(seed);
        let (fs, ft) = (features(&source), features(&target));
        let plain_opts = RansacOptions {
            max_iterations: 3000,
            ..options()
        };
        let plain = ransac_fpfh(&source, &target, &fs, &ft, &plain_opts).unwrap();
        let lo = ransac_fpfh(&source, &target, &fs, &ft, &local(RansacScoring::Fitness)).unwrap();
        assert_eq!(lo.iterations, plain.iterations, "same hypotheses, same cap");
        assert!(
            lo.fitness >= plain.fitness,
            "seed {seed}: {} < {}",
            lo.fitness,
            plain.fitness
        );
        let (dr, dt) = errors(&lo.target_from_source, &pose);
        assert!(
            dr < 3.0 && dt < 2.0 * VOXEL,
            "seed {seed}: rot {dr}° t {dt}"
        );
    }
}

#[test]
fn local_optimisation_ranked_by_view_score_recovers_the_pose() {
    let (source, target, pose) = pose_pair(25);
    let (fs, ft) = (features(&source), features(&target));
    let r = ransac_fpfh(
        &source,
        &target,
        &fs,
        &ft,
        &local(RansacScoring::View { eye: None }),
    )
    .unwrap();
    let (dr, dt) = errors(&r.target_from_source, &pose);
    assert!(dr < 3.0 && dt < 2.0 * VOXEL, "rot {dr}° t {dt}");
}

#[test]
fn candidates_stay_distinct_best_first() {
    let score = |key: f32| Score {
        key,
        stats: InlierStats {
            inliers: 0,
            fitness: key,
            inlier_rmse: 1.0,
        },
    };
    let turn =
        |deg: f32| RigidTransform::new(glam::Mat3::from_rotation_z(deg.to_radians()), Vec3::ZERO);
    let same = |a: &RigidTransform, b: &RigidTransform| a.difference(b).0 < SAME_POSE_DEG;
    let mut top = Vec::new();
    assert!(offer(&mut top, turn(0.0), score(0.5), 3, &same));
    // Within 10° of the kept pose and worse: not kept; better: replaces it, best again.
    assert!(!offer(&mut top, turn(4.0), score(0.4), 3, &same));
    assert!(offer(&mut top, turn(4.0), score(0.6), 3, &same));
    assert_eq!(top.len(), 1);
    // Distinct poses fill the list best first; a worse one than all of a full list is dropped.
    assert!(!offer(&mut top, turn(90.0), score(0.3), 3, &same));
    assert!(!offer(&mut top, turn(180.0), score(0.2), 3, &same));
    assert!(!offer(&mut top, turn(-90.0), score(0.1), 3, &same));
    let keys: Vec<f32> = top.iter().map(|(_, s)| s.key).collect();
    assert_eq!(keys, [0.6, 0.3, 0.2]);
    assert!(offer(&mut top, turn(-90.0), score(0.9), 3, &same));
    let keys: Vec<f32> = top.iter().map(|(_, s)| s.key).collect();
    assert_eq!(keys, [0.9, 0.6, 0.3], "the full list drops its worst");
}
