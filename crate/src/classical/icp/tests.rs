//! ICP on a real 3DMatch fragment (Open3D's `cloud_bin_0.pcd`, metres, with normals).

/// ICP on a real LM-O frame.
mod lmo;

use glam::Vec3;

use super::*;
use crate::io::load_cloud_file;
use crate::io::test_support::data_file;
use crate::prep::voxel_downsample;
use crate::registration::inlier_stats;

/// The fragment (3,903 points with normals, ~3 m across).
fn fragment() -> PointCloud {
    load_cloud_file(&data_file("open3d_testdata/Feature/cloud_bin_0.pcd")).unwrap()
}

/// A rotation by `deg` about `axis` through `centre`, then `shift`.
fn about(centre: Vec3, axis: Vec3, deg: f32, shift: Vec3) -> RigidTransform {
    RigidTransform::from_translation(centre + shift)
        * RigidTransform::from_axis_angle(axis, deg.to_radians(), Vec3::ZERO)
        * RigidTransform::from_translation(-centre)
}

/// The problem: the target is the whole fragment; the source is its 3 cm voxel
/// downsampling (voxel centroids, not target points: residuals do not vanish at the truth)
/// moved by `truth⁻¹`, so that `truth` maps source onto target. `truth` is 10° about a
/// fixed oblique axis through the centroid plus (3, −2, 4) cm.
fn problem() -> (PointCloud, PointCloud, RigidTransform) {
    let target = fragment();
    let c = target.centroid().unwrap();
    let truth = about(
        c,
        Vec3::new(0.3, -0.5, 0.8),
        10.0,
        Vec3::new(0.03, -0.02, 0.04),
    );
    let source = voxel_downsample(&target, 0.03)
        .unwrap()
        .transformed(&truth.inverse());
    (source, target, truth)
}

fn opts(variant: IcpVariant) -> IcpOptions {
    IcpOptions {
        variant,
        max_iterations: 60,
        ..IcpOptions::new(0.15)
    }
}

#[test]
fn recovers_a_known_perturbation() {
    let (source, target, truth) = problem();
    let index = KdIndex::build(&target.points).unwrap();
    let start = inlier_stats(&source.points, &index, &RigidTransform::IDENTITY, 0.02);
    for variant in [IcpVariant::PointToPoint, IcpVariant::PointToPlane] {
        let r = icp(&source, &target, &RigidTransform::IDENTITY, &opts(variant)).unwrap();
        let (rot_deg, dt) = r.target_from_source.difference(&truth);
        // Measured: point-to-point 0.023° / 0.39 mm, point-to-plane 0.011° / 0.18 mm, from a
        // start with 11% of the points within 2 cm. The bounds leave a 4–5× margin and stay
        // far below the voxel size (3 cm) and the perturbation (10°, 5.4 cm).
        assert!(
            rot_deg < 0.1 && dt < 0.002,
            "{variant:?}: {rot_deg}° {dt} m"
        );
        assert!(start.fitness < 0.2);
        assert!(r.converged, "{variant:?} hit the cap");
        // The reported statistics are those of the returned transform.
        let s = inlier_stats(&source.points, &index, &r.target_from_source, 0.15);
        assert_eq!(s.inliers, r.inliers);
        assert!((s.inlier_rmse - r.inlier_rmse).abs() < 1e-5);
    }
}

#[test]
fn swapping_source_and_target_gives_the_inverse() {
    // Both clouds are the fragment's 3 cm voxel sample, one of them on a grid shifted by
    // half a voxel (different points, same surface), so the problem is symmetric.
    let (_, full, truth) = problem();
    let a = voxel_downsample(&full, 0.03).unwrap();
    let shifted = full.transformed(&RigidTransform::from_translation(Vec3::splat(0.015)));
    let b = voxel_downsample(&shifted, 0.03)
        .unwrap()
        .transformed(&RigidTransform::from_translation(Vec3::splat(-0.015)))
        .transformed(&truth.inverse());
    for variant in [IcpVariant::PointToPoint, IcpVariant::PointToPlane] {
        let o = opts(variant);
        let fwd = icp(&b, &a, &RigidTransform::IDENTITY, &o).unwrap();
        let b_with_normals = crate::prep::estimate_normals(&b, 10, Vec3::ZERO).unwrap();
        let bwd = icp(&a, &b_with_normals, &RigidTransform::IDENTITY, &o).unwrap();
        let (rot_deg, dt) = fwd
            .target_from_source
            .difference(&bwd.target_from_source.inverse());
        eprintln!("{variant:?}: fwd∘bwd {rot_deg:.4}° {:.3} mm", dt * 1000.0);
        // Measured ≤ 0.05° / 0.6 mm: both directions land on the truth within their noise.
        assert!(
            rot_deg < 0.2 && dt < 0.003,
            "{variant:?}: {rot_deg}° {dt} m"
        );
    }
}

#[test]
fn point_to_plane_needs_fewer_iterations() {
    let (source, target, _) = problem();
    let run = |variant| {
        let o = IcpOptions {
            relative_rmse: 1e-4,
            ..opts(variant)
        };
        icp(&source, &target, &RigidTransform::IDENTITY, &o).unwrap()
    };
    let (p2p, p2l) = (run(IcpVariant::PointToPoint), run(IcpVariant::PointToPlane));
    eprintln!(
        "iterations: point {} plane {}",
        p2p.iterations, p2l.iterations
    );
    assert!(p2p.converged && p2l.converged);
    assert!(
        p2l.iterations < p2p.iterations,
        "{} vs {}",
        p2l.iterations,
        p2p.iterations
    );
}

#[test]
fn robust_kernel_tolerates_gross_outliers() {
    // 30% of the source points (every point with index ≡ 0, 3, 6 mod 10) are displaced by
    // 8 cm along a fixed direction: a ghost copy inside the 15 cm correspondence distance.
    let (mut source, target, truth) = problem();
    let ghost = Vec3::new(0.0, 0.08, 0.0);
    for (i, p) in source.points.iter_mut().enumerate() {
        if matches!(i % 10, 0 | 3 | 6) {
            *p += ghost;
        }
    }
    let err = |kernel| {
        let o = IcpOptions {
            kernel,
            ..opts(IcpVariant::PointToPoint)
        };
        let r = icp(&source, &target, &RigidTransform::IDENTITY, &o).unwrap();
        r.target_from_source.difference(&truth)
    };
    let plain = err(RobustKernel::None);
    let huber = err(RobustKernel::Huber { k: 0.02 });
    let tukey = err(RobustKernel::Tukey { k: 0.05 });
    eprintln!("plain {plain:?} huber {huber:?} tukey {tukey:?}");
    // Measured: plain 0.22° / 26 mm (pulled toward the ghost), Huber 0.09° / 7.4 mm,
    // Tukey 0.03° / 1.8 mm (the clean problem gives 0.02° / 0.4 mm).
    assert!(plain.1 > 0.015, "plain ICP was not hurt: {plain:?}");
    assert!(
        huber.1 < 0.5 * plain.1,
        "huber {huber:?} vs plain {plain:?}"
    );
    assert!(tukey.0 < 0.1 && tukey.1 < 0.005, "tukey {tukey:?}");
}

#[test]
fn bad_inputs_are_typed_errors() {
    let (source, target, _) = problem();
    let id = RigidTransform::IDENTITY;
    let o = opts(IcpVariant::PointToPoint);
    let empty = PointCloud::default();
    assert_eq!(
        icp(&empty, &target, &id, &o),
        Err(IcpError::Empty { what: "source" })
    );
    assert_eq!(
        icp(&source, &empty, &id, &o),
        Err(IcpError::Empty { what: "target" })
    );
    let bare = PointCloud::new(target.points.clone());
    assert_eq!(
        icp(&source, &bare, &id, &opts(IcpVariant::PointToPlane)),
        Err(IcpError::MissingTargetNormals)
    );
    assert!(
        icp(&source, &bare, &id, &o).is_ok(),
        "point-to-point needs no normals"
    );
    assert!(matches!(
        icp(&source, &target, &id, &IcpOptions::default()),
        Err(IcpError::BadDistance(d)) if d.is_nan()
    ));
    let tukey = IcpOptions {
        kernel: RobustKernel::Tukey { k: -1.0 },
        ..o
    };
    assert_eq!(
        icp(&source, &target, &id, &tukey),
        Err(IcpError::BadKernel(-1.0))
    );
    let mut nan = source.clone();
    nan.points[7].y = f32::NAN;
    assert_eq!(
        icp(&nan, &target, &id, &o),
        Err(IcpError::NonFinite {
            what: "source",
            index: 7
        })
    );
    let index = KdIndex::build(&source.points).unwrap();
    assert!(matches!(
        icp_with_index(&source, &target, &index, &id, &o),
        Err(IcpError::IndexMismatch { .. })
    ));
}

#[test]
fn far_start_stops_without_panicking() {
    // No correspondence within the distance: nothing to solve, the start is returned.
    let (source, target, _) = problem();
    let far = RigidTransform::from_translation(Vec3::splat(100.0));
    let r = icp(&source, &target, &far, &opts(IcpVariant::PointToPlane)).unwrap();
    assert_eq!((r.iterations, r.inliers, r.converged), (0, 0, false));
    assert_eq!(r.target_from_source, far);
}

#[test]
fn kernel_weights() {
    assert_eq!(RobustKernel::None.weight(5.0), 1.0);
    assert_eq!(RobustKernel::Huber { k: 1.0 }.weight(0.5), 1.0);
    assert_eq!(RobustKernel::Huber { k: 1.0 }.weight(-4.0), 0.25);
    assert_eq!(RobustKernel::Tukey { k: 2.0 }.weight(0.0), 1.0);
    assert!((RobustKernel::Tukey { k: 2.0 }.weight(1.0) - 0.5625).abs() < 1e-6);
    assert_eq!(RobustKernel::Tukey { k: 2.0 }.weight(2.5), 0.0);
}

#[test]
fn reused_answers_equal_fresh_queries_along_a_path() {
    // Source points drift in small, uneven steps (as ICP's transforms do); at every step the
    // listed answer is the grid's (and the k-d tree's within the distance) for every point.
    let target = voxel_downsample(&fragment(), 0.05).unwrap();
    let d = 0.12;
    let grid = RadiusGrid::build(&target.points, d).unwrap();
    let tree = KdIndex::build(&target.points).unwrap();
    let nearest = Nearest {
        grid: Some(&grid),
        tree: &tree,
    };
    let source: Vec<Vec3> = target
        .points
        .iter()
        .step_by(3)
        .map(|p| *p + Vec3::new(0.03, -0.02, 0.01))
        .collect();
    let mut lists = Lists::new(source.len());
    let centre = source.iter().copied().sum::<Vec3>() / source.len() as f32;
    let mut reused = 0;
    for step in 0..25 {
        let motion = about(
            centre,
            Vec3::new(0.3, 1.0, 0.2).normalize(),
            0.4 * step as f32,
            Vec3::splat(0.002 * step as f32),
        );
        for (k, &p) in source.iter().enumerate() {
            let moved = motion.apply_point(p);
            let before = lists.at[k];
            let got = nearest.query(k, moved, &target.points, &mut lists);
            reused += usize::from(lists.at[k] == before && step > 0);
            let want = tree.nearest(moved).filter(|n| n.distance_sq <= d * d);
            assert_eq!(
                got.filter(|n| n.distance_sq <= d * d).map(|n| n.index),
                want.map(|n| n.index),
                "step {step} point {k}"
            );
        }
    }
    assert!(
        reused > source.len() * 5,
        "the lists settle most queries ({reused})"
    );
}
