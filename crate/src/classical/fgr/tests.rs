use super::*;
use crate::classical::fpfh::test_support::*;

#[test]
fn recovers_a_full_rotation_pose_and_its_inverse() {
    let (source, target, pose) = pose_pair(31);
    let (fs, ft) = (features(&source), features(&target));
    let r = fgr(&source, &target, &fs, &ft, &FgrOptions::default()).unwrap();
    let (dr, dt) = r.target_from_source.difference(&pose);
    eprintln!("fgr: rot {dr:.2}° t {dt:.4} m, fitness {:.3}", r.fitness);
    // Thresholds: 3° and 2 voxels (0.1 m).
    assert!(
        r.converged && dr < 3.0 && dt < 2.0 * VOXEL,
        "rot {dr}° t {dt}"
    );
    let back = fgr(&target, &source, &ft, &fs, &FgrOptions::default()).unwrap();
    let (br, bt) = back.target_from_source.difference(&pose.inverse());
    eprintln!("swapped: rot {br:.2}° t {bt:.4} m");
    assert!(br < 3.0 && bt < 2.0 * VOXEL, "swapped: rot {br}° t {bt}");
}

#[test]
fn real_fragments_do_not_panic() {
    let (s, t) = (downsample(&fragment(0)), downsample(&fragment(1)));
    let (fs, ft) = (features(&s), features(&t));
    let r = fgr(&s, &t, &fs, &ft, &FgrOptions::default()).unwrap();
    let (dr, dt) = r.target_from_source.difference(&RigidTransform::IDENTITY);
    eprintln!(
        "bin0→bin1 fgr: rot {dr:.2}° t {dt:.4}, fitness {:.3} rmse {:.4}",
        r.fitness, r.inlier_rmse
    );
}

#[test]
fn too_few_matches_and_bad_options_are_errors() {
    let c = PointCloud::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y]);
    let f = Features {
        dim: 33,
        data: (0..99).map(|x| x as f32).collect(),
    };
    // Three mutual matches: below Open3D's minimum of 10 (without the tuple test, which
    // would repeat the three pairs up to 3,000 times).
    // Open3D returns the identity here as if it were a pose; we say there is none.
    let r = fgr(
        &c,
        &c,
        &f,
        &f,
        &FgrOptions {
            tuple_test: false,
            ..Default::default()
        },
    );
    assert_eq!(
        r,
        Err(FgrError::TooFewCorrespondences {
            found: 3,
            min: MIN_CORRESPONDENCES
        })
    );
    let bad = FgrOptions {
        tuple_scale: 1.5,
        ..Default::default()
    };
    assert!(matches!(
        fgr(&c, &c, &f, &f, &bad),
        Err(FgrError::BadOption {
            name: "tuple_scale",
            ..
        })
    ));
    let empty = PointCloud::default();
    let none = Features {
        dim: 33,
        data: vec![],
    };
    assert!(matches!(
        fgr(&empty, &c, &none, &f, &FgrOptions::default()),
        Err(FgrError::Empty { .. })
    ));
}
