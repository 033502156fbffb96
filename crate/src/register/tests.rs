//! The entry point on a real LM-O object and on its error paths.

use glam::Vec3;

use super::*;
use crate::eval::add;
use crate::io::bop::BopDataset;
use crate::io::test_support::data_dir;
use crate::render::sample_surface;

fn lmo() -> (PointCloud, PointCloud, RigidTransform) {
    let dataset = BopDataset::new(data_dir().join("bop_lmo_sample"));
    let mesh = dataset.load_model(5).unwrap();
    let target = bop::load_bop_target(&dataset, 2, 3, 5, &mesh).unwrap();
    (
        sample_surface(&mesh, 20_000, 0),
        target.cloud,
        target.camera_from_model,
    )
}

/// Every name of `names` parses to the value of `all` at its place and prints back as itself.
fn assert_names_round_trip<T>(names: &[&str], all: &[T])
where
    T: std::str::FromStr<Err = ParseMethodError> + std::fmt::Display + PartialEq + std::fmt::Debug,
{
    assert_eq!(names.len(), all.len());
    for (name, v) in names.iter().zip(all) {
        assert_eq!(name.parse::<T>().as_ref(), Ok(v));
        assert_eq!(v.to_string(), *name);
    }
}

#[test]
fn method_names_parse_and_list_the_accepted_ones() {
    assert_names_round_trip(&Method::NAMES, &Method::ALL);
    assert_eq!("ICP_Plane".parse::<Method>(), Ok(Method::IcpPlane));
    let e = "sift".parse::<Method>().unwrap_err().to_string();
    assert!(
        e.contains("\"sift\"")
            && e.contains(
                "icp, icp-plane, icp-multistart, fgr, ransac, teaser, ppf, bpnet, dcp, prnet, idam, idam-m"
            ),
        "{e}"
    );
    assert_eq!("icp".parse::<Refine>(), Ok(Refine::Icp));
    assert_eq!("ICP_flips".parse::<Refine>(), Ok(Refine::IcpFlips));
    assert_names_round_trip(&Refine::NAMES, &Refine::ALL);
    assert!("fgr".parse::<Refine>().is_err());
    assert_names_round_trip(&RansacMode::NAMES, &RansacMode::ALL);
    assert_names_round_trip(
        &crate::register::Verify::NAMES,
        &crate::register::Verify::ALL,
    );
    let e = "best"
        .parse::<crate::register::Verify>()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("\"best\"") && e.contains("first, view, icp"),
        "{e}"
    );
    assert_eq!(" Open3D ".parse::<RansacMode>(), Ok(RansacMode::Open3d));
    let e = "prosac".parse::<RansacMode>().unwrap_err().to_string();
    assert!(
        e.contains("RANSAC mode \"prosac\"") && e.contains("lo, open3d"),
        "{e}"
    );
}

#[test]
fn icp_from_a_perturbed_gt_on_lmo_improves_and_refines() {
    let (model, target, gt) = lmo();
    let start = RigidTransform::from_translation(Vec3::new(6.0, -4.0, 6.93))
        * gt
        * RigidTransform::from_axis_angle(Vec3::new(1.0, 1.0, 0.3), 5f32.to_radians(), Vec3::ZERO);
    let mut ticks = 0.0;
    let mut clock = || {
        ticks += 1.0;
        ticks
    };
    for method in [Method::Icp, Method::IcpPlane] {
        let opts = RegisterOptions {
            method,
            refine: Some(Refine::Icp),
            init: Some(start),
            ..Default::default()
        };
        let r = register_timed(&model, &target, &opts, &mut clock).unwrap();
        // Default voxel: 0.03 × ~201 mm; ICP distance 3 voxels ≈ 18 mm.
        assert!((r.voxel_size - 6.04).abs() < 0.2, "voxel {}", r.voxel_size);
        assert!((r.max_correspondence_distance - 3.0 * r.voxel_size).abs() < 1e-4);
        assert!(r.model_points > r.target_points && r.target_points > 300);
        let (a0, a1) = (
            add(&model.points, &start, &gt),
            add(&model.points, &r.result.target_from_source, &gt),
        );
        eprintln!(
            "{method}: ADD {a0:.2} → {a1:.2} mm, {} / {} points",
            r.model_points, r.target_points
        );
        assert!(a1 < 0.5 * a0, "{method}: {a0} → {a1}");
        assert!(r.refined.is_some() && r.best().time_ms == 1.0 && r.result.time_ms == 1.0);
    }
}

#[test]
fn unavailable_methods_and_bad_inputs_are_errors() {
    let cloud = PointCloud::new(
        (0..50)
            .map(|i| Vec3::new(i as f32, (i * i % 7) as f32, (i % 5) as f32))
            .collect(),
    );
    for method in [
        Method::Bpnet,
        Method::Dcp,
        Method::Prnet,
        Method::Idam,
        Method::IdamM,
    ] {
        let opts = RegisterOptions {
            method,
            voxel_size: Some(0.5),
            ..Default::default()
        };
        match register(&cloud, &cloud, &opts) {
            Err(RegisterError::MethodUnavailable { method: m, reason }) => {
                assert_eq!(m, method);
                assert!(!reason.is_empty());
            }
            other => panic!("{method}: {other:?}"),
        }
    }
    let empty = PointCloud::default();
    let o = RegisterOptions::default();
    assert!(matches!(
        register(&empty, &cloud, &o),
        Err(RegisterError::Empty { what: "model", .. })
    ));
    assert!(matches!(
        register(&cloud, &empty, &o),
        Err(RegisterError::Empty { what: "target", .. })
    ));
    let bad = RegisterOptions {
        voxel_size: Some(-1.0),
        ..o
    };
    assert!(matches!(
        register(&cloud, &cloud, &bad),
        Err(RegisterError::BadOption {
            name: "voxel_size",
            ..
        })
    ));
    let bad = RegisterOptions {
        max_correspondence_distance: Some(f32::NAN),
        ..o
    };
    assert!(matches!(
        register(&cloud, &cloud, &bad),
        Err(RegisterError::BadOption {
            name: "max_correspondence_distance",
            ..
        })
    ));
    // A voxel of half the model's diameter would leave a handful of points.
    let coarse = RegisterOptions {
        voxel_size: Some(40.0),
        ..o
    };
    let err = register(&cloud, &cloud, &coarse).unwrap_err();
    assert!(
        matches!(err, RegisterError::VoxelTooCoarse { voxel: 40.0, .. }),
        "{err:?}"
    );
    // An iteration count of 0 or past the method's bound is refused before any work, naming
    // both (before, ICP with 0 returned its start and TEASER++ named an internal option).
    for (method, value) in [
        (Method::IcpMultistart, 10_001),
        (Method::Ransac, 1 << 40),
        (Method::Teaser, 0),
    ] {
        let bad = RegisterOptions {
            method,
            iterations: Some(value),
            voxel_size: Some(0.5),
            ..o
        };
        let err = register(&cloud, &cloud, &bad).unwrap_err();
        assert!(
            matches!(err, RegisterError::IterationsOutOfRange { method: m, value: v, max }
                if m == method && v == value && max == method.max_iterations()),
            "{err:?}"
        );
        assert!(err.to_string().contains(method.name()), "{err}");
    }
}

#[test]
fn icp_without_init_aligns_centroids_first() {
    // A shifted copy: the centroid alignment alone solves it, so ICP ends exact.
    let cloud = PointCloud::new(
        (0..400)
            .map(|i| {
                let (x, y) = ((i % 20) as f32 * 0.1, (i / 20) as f32 * 0.1);
                Vec3::new(x, y, (x * 2.0).sin() * 0.3 + (y * 3.0).cos() * 0.2)
            })
            .collect(),
    );
    let shift = RigidTransform::from_translation(Vec3::new(5.0, -3.0, 20.0));
    let target = cloud.transformed(&shift);
    let opts = RegisterOptions {
        voxel_size: Some(0.05),
        ..Default::default()
    };
    let r = register(&cloud, &target, &opts).unwrap();
    let (rot, dt) = r.best().target_from_source.difference(&shift);
    assert!(rot < 0.01 && dt < 1e-3, "{rot}° {dt}");
    assert!(r.best().fitness > 0.99);
}

#[test]
fn cli_run_reports_bop_names_and_gt_errors() {
    use cli::{RegisterArgs, TargetSource, run};
    let root = data_dir().join("bop_lmo_sample");
    let (_, _, gt) = lmo();
    let start = RigidTransform::from_translation(Vec3::new(6.0, -4.0, 6.93))
        * gt
        * RigidTransform::from_axis_angle(Vec3::new(1.0, 1.0, 0.3), 5f32.to_radians(), Vec3::ZERO);
    let init = std::env::temp_dir().join(format!("realreg_init_{}.json", std::process::id()));
    let text = serde_json::Value::Object(pose_json::pose_json(&start)).to_string();
    std::fs::write(&init, text).unwrap();
    let mut args = RegisterArgs {
        model: root.join("models/obj_000005.ply"),
        target: TargetSource::Bop {
            root: root.clone(),
            scene: 2,
            im: 3,
            obj: 5,
            instance: 0,
        },
        init: Some(init.clone()),
        method: Method::Icp,
        refine: None,
        voxel: Some(6.0),
        max_corr: Some(20.0),
        iters: Some(30),
        seed: 0,
        repeat: 2,
        weights: None,
        viewpoint: None,
        ablation: Default::default(),
        draws: 1,
        ransac: Default::default(),
        verify: Default::default(),
        selection: None,
        points: None,
    };
    let mut t = 0.0;
    let out = run(&args, &mut || {
        t += 1.0;
        t
    })
    .unwrap();
    for key in [
        "cam_R_m2c",
        "cam_t_m2c",
        "matrix",
        "fitness",
        "inlier_rmse",
        "inliers",
        "converged",
        "iterations",
        "time_ms",
        "gt",
    ] {
        assert!(out.get(key).is_some(), "{key} missing in {out}");
    }
    let g = &out["gt"];
    let (a0, a1) = (
        g["init"]["add"].as_f64().unwrap(),
        g["add"].as_f64().unwrap(),
    );
    assert!(a1 < 0.5 * a0 && g["add_correct"] == true, "{g}");
    assert!((g["init"]["rotation_deg"].as_f64().unwrap() - 5.0).abs() < 0.05);
    assert!(
        out["timings_ms"].get("fpfh").is_none(),
        "ICP has no FPFH: {out}"
    );
    // An FPFH-based method reports its features' time, part of the method's (RANSAC: FGR
    // finds fewer than 10 correspondences on this frame, now an error).
    args.method = Method::Ransac;
    args.init = None;
    args.iters = None;
    args.repeat = 1;
    let out = run(&args, &mut || {
        t += 1.0;
        t
    })
    .unwrap();
    let times = &out["timings_ms"];
    let (fpfh, method) = (times["fpfh"].as_f64(), times["method"].as_f64());
    assert!(
        fpfh.zip(method).is_some_and(|(f, m)| f >= 1.0 && f <= m),
        "{times}"
    );
    args.method = Method::Bpnet;
    args.weights = Some(root.join("no_such_weights.rrw"));
    let e = run(&args, &mut || 0.0).unwrap_err();
    assert!(e.contains("no_such_weights.rrw"), "{e}");
    args.weights =
        Some(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/net/fixtures/tiny.rrw"));
    args.repeat = 1;
    let out = run(&args, &mut || 0.0).unwrap();
    assert_eq!(out["method"], "bpnet");
    assert!(
        out["weights"].as_str().unwrap().ends_with("tiny.rrw"),
        "{out}"
    );
    assert_eq!(
        out["cam_R_m2c"].as_array().map(|r| r.len()),
        Some(9),
        "{out}"
    );
    args.target = TargetSource::Cloud(root.join("missing.ply"));
    assert!(run(&args, &mut || 0.0).unwrap_err().contains("missing.ply"));
    let _ = std::fs::remove_file(init);
}

#[cfg(feature = "net")]
#[test]
fn bpnet_on_lmo_returns_a_rigid_pose_in_camera_units_and_needs_a_network() {
    use crate::net::{cpu, test_support};
    let (model, target, _) = lmo();
    let opts = RegisterOptions {
        method: Method::Bpnet,
        refine: Some(Refine::Icp),
        ..Default::default()
    };
    let err = register(&model, &target, &opts).unwrap_err();
    assert!(
        matches!(
            err,
            RegisterError::MethodUnavailable {
                method: Method::Bpnet,
                ..
            }
        ),
        "{err}"
    );
    // A small network with fixed weights (the shipped weights' accuracy is measured by the
    // evaluation, not here): the pipeline must give a rigid pose near the observation.
    let device = cpu();
    let net = test_support::network(&device);
    let prepare = crate::prep::PrepareConfig::default();
    let n = NetRef {
        net: &net,
        device: &device,
        prepare: &prepare,
    };
    let r = register_with(&model, &target, &opts, Some(n), &mut || 0.0).unwrap();
    for pose in [r.result.target_from_source, r.best().target_from_source] {
        let rot = pose.rotation;
        assert!((rot.determinant() - 1.0).abs() < 1e-3);
        assert!(
            (rot.transpose() * rot - glam::Mat3::IDENTITY)
                .abs()
                .to_cols_array()
                .iter()
                .all(|e| *e < 1e-3)
        );
        // Guideline 1 maps the pose back to millimetres: the model lands near the target.
        let centre = target.centroid().unwrap();
        let placed = pose.apply_point(model.centroid().unwrap());
        assert!((placed - centre).length() < 150.0, "{placed} vs {centre}");
    }
    assert!(r.refined.is_some());
}

#[test]
fn the_stages_one_at_a_time_give_register_with_bit_for_bit() {
    // BPNet + icp-flips on LM-O, stage by stage as the npm job runs them (the network's
    // prediction handed to coarse_from_prediction, as after an asynchronous readback, then
    // verified).
    use crate::net::{cpu, test_support};
    let (model, target, _) = lmo();
    let opts = RegisterOptions {
        method: Method::Bpnet,
        refine: Some(Refine::IcpFlips),
        ..Default::default()
    };
    let device = cpu();
    let net = test_support::network(&device);
    let input = crate::prep::PrepareConfig::default();
    let n = NetRef {
        net: &net,
        device: &device,
        prepare: &input,
    };
    let whole = register_with(&model, &target, &opts, Some(n), &mut || 0.0).unwrap();

    let p = prepare_for(&model, &target, &opts, Some(&input)).unwrap();
    assert!(prepare(&model, &target, &opts).unwrap().net.is_none());
    let pair = pipeline::network_pair(&p, opts.method).unwrap();
    let prediction = net
        .predict(&pair.source.points, &pair.target.points, &device)
        .unwrap();
    let unverified = pipeline::coarse_from_prediction(&p, opts.method, &prediction).unwrap();
    assert_eq!(unverified.correspondences, Some(prediction.correspondences));
    assert_eq!(unverified.matches.len(), prediction.matches.len());
    assert_eq!(unverified.alternatives.len(), prediction.alternatives.len());
    assert_eq!(
        unverified.alternative_support.len(),
        unverified.alternatives.len()
    );
    let mut coarse = unverified.clone();
    pipeline::verify(&p, &opts, &mut coarse).unwrap();
    assert_eq!(
        coarse,
        pipeline::coarse(&p, &opts, Some(n), &mut || 0.0).unwrap()
    );
    let refined = pipeline::refine(&p, &opts, &coarse).unwrap();
    let staged = pipeline::finish(&p, &opts, coarse, refined, 0.0).unwrap();
    assert_eq!(staged, whole);
    assert!(staged.refined.is_some() && staged.correspondences.is_some());

    // Without the network's pair the learned stage says what is missing.
    let bare = prepare(&model, &target, &opts).unwrap();
    let err = pipeline::coarse(&bare, &opts, Some(n), &mut || 0.0).unwrap_err();
    assert!(err.to_string().contains("prepare_for"), "{err}");
}

#[test]
fn super_fibonacci_rotations_cover_so3() {
    use rand::SeedableRng;
    let starts = super::dispatch::super_fibonacci(super::dispatch::MULTISTART_ROTATIONS);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let mut worst = 0f32;
    for _ in 0..5000 {
        let q = crate::classical::fpfh::test_support::random_rotation(&mut rng);
        let nearest = starts
            .iter()
            .map(|s| 2.0 * s.dot(q).abs().min(1.0).acos().to_degrees())
            .fold(f32::INFINITY, f32::min);
        worst = worst.max(nearest);
    }
    eprintln!("128 super-Fibonacci rotations: farthest of 5000 random rotations {worst:.1}°");
    // Measured 42.4° over 20,000 (numpy); a broken spiral leaves holes of 90° and more.
    assert!(worst < 45.0, "covering radius {worst}°");
}

#[test]
fn multistart_icp_registers_the_lmo_can_without_a_start_pose() {
    let (model, target, gt) = lmo();
    // 10 mm voxels (0.05 d) keep the debug build's 128 ICP runs short.
    let opts = RegisterOptions {
        method: Method::IcpMultistart,
        voxel_size: Some(10.0),
        ..Default::default()
    };
    let r = register(&model, &target, &opts).unwrap();
    let diameter = 201.4;
    let a = add(&model.points, &r.result.target_from_source, &gt);
    let plain = register(&model, &target, &RegisterOptions::default()).unwrap();
    let a0 = add(&model.points, &plain.result.target_from_source, &gt);
    eprintln!("LM-O obj 5: ICP from the centroid ADD {a0:.1} mm, multi-start ICP {a:.1} mm");
    assert!(a < 0.1 * diameter, "multi-start ADD {a}");
    assert_eq!(r.result.iterations, 128);
}

/// Degenerate inputs × every method (issue 13): each cell is a typed error or a result with a
/// finite rigid pose and fitness in [0, 1] — never a panic. The table is printed.
#[cfg(feature = "cli")]
#[test]
fn degenerate_inputs_give_typed_errors_or_finite_poses_for_every_method() {
    use crate::camera::Intrinsics;
    let (model, target, _) = lmo();
    let (net, _) = super::cli::load_network(None, None).unwrap();
    let device = crate::net::cpu();
    let prepare = net.config().input.prepare_config(0);
    let grid = |n: usize, f: &dyn Fn(f32, f32) -> Vec3| -> Vec<Vec3> {
        (0..n * n)
            .map(|i| f((i % n) as f32, (i / n) as f32))
            .collect()
    };
    let _ = Intrinsics::new(1.0, 1.0, 0.0, 0.0);
    let mut nan = target.points.clone();
    nan[7].y = f32::NAN;
    let cases: Vec<(&str, PointCloud, PointCloud)> = vec![
        ("empty target", model.clone(), PointCloud::new(vec![])),
        (
            "one point",
            model.clone(),
            PointCloud::new(vec![Vec3::new(0.0, 0.0, 800.0)]),
        ),
        (
            "identical points",
            model.clone(),
            PointCloud::new(vec![Vec3::new(1.0, 2.0, 800.0); 500]),
        ),
        (
            "collinear target",
            model.clone(),
            PointCloud::new(
                (0..500)
                    .map(|i| Vec3::new(i as f32 * 0.2, 0.0, 800.0))
                    .collect(),
            ),
        ),
        (
            "coplanar target",
            model.clone(),
            PointCloud::new(grid(25, &|x, y| Vec3::new(x * 4.0, y * 4.0, 800.0))),
        ),
        ("NaN coordinate", model.clone(), PointCloud::new(nan)),
        (
            "scene in metres",
            model.clone(),
            PointCloud::new(target.points.iter().map(|p| *p / 1000.0).collect()),
        ),
        (
            "nothing near the model",
            model.clone(),
            PointCloud::new(grid(30, &|x, y| Vec3::new(x * 50.0, y * 50.0, 5000.0))),
        ),
        ("empty model", PointCloud::new(vec![]), target.clone()),
    ];
    let methods = [
        Method::Icp,
        Method::IcpPlane,
        Method::IcpMultistart,
        Method::Fgr,
        Method::Ransac,
        Method::Teaser,
        Method::Ppf,
        Method::Bpnet,
    ];
    let mut table = String::from("| case |");
    for m in methods {
        table.push_str(&format!(" {m} |"));
    }
    table.push('\n');
    for (name, m_cloud, t_cloud) in &cases {
        table.push_str(&format!("| {name} |"));
        for method in methods {
            let opts = RegisterOptions {
                method,
                refine: Some(Refine::Icp),
                iterations: Some(if method == Method::IcpMultistart {
                    8
                } else {
                    200
                }),
                ..Default::default()
            };
            let n = NetRef {
                net: &net,
                device: &device,
                prepare: &prepare,
            };
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                register_with(m_cloud, t_cloud, &opts, Some(n), &mut || 0.0)
            }));
            let cell = match outcome {
                Err(_) => panic!("{name} × {method}: panicked"),
                Ok(Err(e)) => {
                    let s = e.to_string();
                    assert!(!s.is_empty(), "{name} × {method}: an empty error");
                    "error".to_string()
                }
                Ok(Ok(r)) => {
                    let b = r.best();
                    let rot = b.target_from_source.rotation;
                    assert!(
                        rot.is_finite() && (rot.determinant() - 1.0).abs() < 1e-2,
                        "{name} × {method}: not a rotation {rot:?}"
                    );
                    assert!(
                        b.target_from_source.translation.is_finite(),
                        "{name} × {method}"
                    );
                    assert!(
                        (0.0..=1.0).contains(&b.fitness),
                        "{name} × {method}: fitness {}",
                        b.fitness
                    );
                    // No degenerate observation can be the object: every pose is flagged.
                    assert!(
                        r.low_confidence(),
                        "{name} × {method}: confidence {} was expected to be low",
                        r.confidence
                    );
                    let flag = if r.low_confidence() { ", low" } else { "" };
                    format!(
                        "pose, fitness {:.2}, confidence {:.2}{flag}",
                        b.fitness, r.confidence
                    )
                }
            };
            table.push_str(&format!(" {cell} |"));
        }
        table.push('\n');
    }
    eprintln!("{table}");
}

#[test]
fn a_scene_in_metres_against_a_model_in_millimetres_is_named_a_unit_mismatch() {
    let (model, target, gt) = lmo();
    let metres = PointCloud::new(target.points.iter().map(|p| *p / 1000.0).collect());
    for method in [Method::Icp, Method::Ransac, Method::Ppf] {
        let opts = RegisterOptions {
            method,
            ..Default::default()
        };
        let e = register(&model, &metres, &opts).unwrap_err();
        assert!(
            matches!(e, RegisterError::UnitMismatch { ratio, .. } if ratio > 500.0),
            "{method}: {e}"
        );
        assert!(e.to_string().contains("mm vs m"), "{e}");
    }
    // The other way round too; and the right units pass.
    let km = PointCloud::new(target.points.iter().map(|p| *p * 1000.0).collect());
    assert!(matches!(
        register(&model, &km, &RegisterOptions::default()),
        Err(RegisterError::UnitMismatch { .. })
    ));
    assert!(register(&model, &target, &RegisterOptions::default()).is_ok());
    // A few stray points far away do not make the cloud "in another unit": the extent is
    // the central 98 % along each axis (one point at 1e5 mm used to read as 2,376× apart).
    let icp = RegisterOptions {
        method: Method::Icp,
        init: Some(gt),
        ..Default::default()
    };
    let mut stray = target.clone();
    stray.points.push(Vec3::splat(1e5));
    let r = register(&model, &stray, &icp).unwrap();
    let (dr, dt) = r.best().target_from_source.difference(&gt);
    assert!(dr < 5.0 && dt < 10.0, "{dr}° {dt} mm");
    // A room in metres around a model in mm is only ~50× apart, under the extent check: the
    // voxel grid then leaves a few points, and the error says why that probably happened.
    let room: Vec<Vec3> = (0..2000)
        .map(|i| Vec3::new((i % 40) as f32 * 0.08, (i / 40) as f32 * 0.06, 1.0))
        .collect();
    let e = register(&model, &PointCloud::new(room), &icp).unwrap_err();
    assert!(
        matches!(
            e,
            RegisterError::TooFewPoints {
                what: "target",
                given: 2000,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("same unit (mm vs m)"), "{e}");
}

#[test]
fn the_robust_extent_ignores_the_outermost_percent() {
    let mut points: Vec<Vec3> = (0..1000).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect();
    assert!((prepare::robust_extent(&points) - 979.0).abs() < 1.0);
    points.extend([Vec3::splat(1e7); 5]);
    assert!(prepare::robust_extent(&points) < 1000.0);
    // Below 100 points it is the bounding box's diagonal.
    let few = [Vec3::ZERO, Vec3::new(3.0, 4.0, 0.0)];
    assert_eq!(prepare::robust_extent(&few), 5.0);
    assert_eq!(prepare::robust_extent(&[]), 0.0);
}

/// A 200-point cloud and the network preparation of the tiny test networks (48 / 32 points).
#[cfg(feature = "net")]
fn tiny_network_case() -> (PointCloud, crate::prep::PrepareConfig) {
    let cloud = PointCloud::new(crate::net::test_support::wavy_cloud(200, 0.0));
    let prepare = crate::prep::PrepareConfig {
        voxel_size: 0.1,
        num_source: 48,
        num_target: 32,
        seed: 0,
        ablation: Default::default(),
        draws: 1,
    };
    (cloud, prepare)
}

/// Registers `cloud` onto itself with `method` and the network of `n`, which the method must
/// refuse as unavailable, with a reason that mentions `needle`.
#[cfg(feature = "net")]
fn assert_refused(cloud: &PointCloud, method: Method, n: NetRef<'_>, needle: &str) {
    let opts = RegisterOptions {
        method,
        voxel_size: Some(0.05),
        ..Default::default()
    };
    match register_with(cloud, cloud, &opts, Some(n), &mut || 0.0) {
        Err(RegisterError::MethodUnavailable { method: m, reason }) => {
            assert_eq!(m, method);
            assert!(reason.contains(needle), "{method}: {reason}");
        }
        other => panic!("{method}: {other:?}"),
    }
}

#[cfg(feature = "net")]
#[test]
fn dcp_runs_softmax_weights_and_refuses_sinkhorn_ones() {
    let (cloud, prepare) = tiny_network_case();
    let device = crate::net::cpu();
    let opts = RegisterOptions {
        method: Method::Dcp,
        voxel_size: Some(0.05),
        ..Default::default()
    };
    let mut softmax = crate::net::test_support::tiny_config();
    softmax.matcher = crate::net::Matcher::Softmax;
    softmax.selection = crate::net::Selection::Weighted;
    let dcp = softmax.init(&device).unwrap();
    let n = NetRef {
        net: &dcp,
        device: &device,
        prepare: &prepare,
    };
    let r = register_with(&cloud, &cloud, &opts, Some(n), &mut || 0.0).unwrap();
    let pose = r.best().target_from_source;
    assert!(pose.rotation.is_finite() && pose.translation.is_finite());
    let bpnet = crate::net::test_support::tiny_config()
        .init(&device)
        .unwrap();
    let n = NetRef { net: &bpnet, ..n };
    assert_refused(&cloud, Method::Dcp, n, "softmax");
}

#[cfg(feature = "net")]
#[test]
fn prnet_runs_prnet_weights_and_the_other_methods_refuse_them() {
    let (cloud, prepare) = tiny_network_case();
    let device = crate::net::cpu();
    let opts = |method| RegisterOptions {
        method,
        voxel_size: Some(0.05),
        ..Default::default()
    };
    let prnet = crate::net::test_support::tiny_prnet()
        .init(&device)
        .unwrap();
    let n = NetRef {
        net: &prnet,
        device: &device,
        prepare: &prepare,
    };
    let r = register_with(&cloud, &cloud, &opts(Method::Prnet), Some(n), &mut || 0.0).unwrap();
    let pose = r.best().target_from_source;
    assert!(pose.rotation.is_finite() && pose.translation.is_finite());
    // Keypoint matches, in original units, 2/3 of the smaller prepared cloud at most.
    assert!(
        r.correspondences.is_some_and(|c| c > 0 && c <= 32),
        "{:?}",
        r.correspondences
    );
    for method in [Method::Bpnet, Method::Dcp] {
        assert_refused(&cloud, method, n, "--method prnet");
    }
    let bpnet = crate::net::test_support::tiny_config()
        .init(&device)
        .unwrap();
    let n = NetRef { net: &bpnet, ..n };
    assert_refused(&cloud, Method::Prnet, n, "PRNet head");
}

#[cfg(feature = "net")]
#[test]
fn idam_runs_idam_weights_and_the_other_methods_refuse_them() {
    let (cloud, prepare) = tiny_network_case();
    let device = crate::net::cpu();
    let opts = |method| RegisterOptions {
        method,
        voxel_size: Some(0.05),
        ..Default::default()
    };
    let idam = crate::net::test_support::tiny_idam(crate::net::idam::IdamEmbedding::Gnn)
        .init(&device)
        .unwrap();
    let n = NetRef {
        net: &idam,
        device: &device,
        prepare: &prepare,
    };
    for method in [Method::Idam, Method::IdamM] {
        let r = register_with(&cloud, &cloud, &opts(method), Some(n), &mut || 0.0).unwrap();
        let pose = r.best().target_from_source;
        assert!(pose.rotation.is_finite() && pose.translation.is_finite());
        assert!(
            r.correspondences.is_some_and(|c| c > 0),
            "{:?}",
            r.correspondences
        );
    }
    for method in [Method::Bpnet, Method::Dcp, Method::Prnet] {
        assert_refused(&cloud, method, n, "--method idam");
    }
    let bpnet = crate::net::test_support::tiny_config()
        .init(&device)
        .unwrap();
    let n = NetRef { net: &bpnet, ..n };
    assert_refused(&cloud, Method::IdamM, n, "no IDAM head");
}

#[cfg(feature = "net")]
#[test]
fn further_draws_of_the_network_input_add_hypotheses_and_keep_the_first_pose() {
    let (cloud, prepare) = tiny_network_case();
    let device = crate::net::cpu();
    let net = crate::net::test_support::tiny_config()
        .init(&device)
        .unwrap();
    // Without verification the first draw's pose stays the coarse one (with it, any of the
    // hypotheses may be chosen: below).
    let base = RegisterOptions {
        method: Method::Bpnet,
        voxel_size: Some(0.05),
        ..Default::default()
    };
    let coarse_with = |draws: usize, verify| {
        let opts = RegisterOptions { verify, ..base };
        let cfg = crate::prep::PrepareConfig { draws, ..prepare };
        let p = prepare_for(&cloud, &cloud, &opts, Some(&cfg)).unwrap();
        assert_eq!(p.net_draws.len(), draws.max(1) - 1);
        let n = NetRef {
            net: &net,
            device: &device,
            prepare: &cfg,
        };
        (
            pipeline::coarse(&p, &opts, Some(n), &mut || 0.0).unwrap(),
            p,
        )
    };
    let first = crate::register::Verify::First;
    let (one, _) = coarse_with(1, first);
    let (three, p) = coarse_with(3, first);
    assert_eq!(
        one.result.target_from_source,
        three.result.target_from_source
    );
    assert!(three.alternatives.len() >= one.alternatives.len() + 2);
    // The draws are different subsamplings (their own seeds).
    assert_ne!(
        p.net_draws[0].source.points,
        p.net.as_ref().unwrap().source.points
    );
    assert_ne!(p.net_draws[0].source.points, p.net_draws[1].source.points);
    assert_eq!(prepare.draw_seed(0), prepare.seed);
    // Verified, the coarse pose is one of the same hypotheses, and none is lost.
    let (verified, _) = coarse_with(3, crate::register::Verify::Icp);
    let all = |c: &pipeline::Coarse| {
        let mut v: Vec<String> = std::iter::once(&c.result.target_from_source)
            .chain(&c.alternatives)
            .map(|t| format!("{t:?}"))
            .collect();
        v.sort();
        v
    };
    assert_eq!(all(&verified), all(&three));
}

#[cfg(feature = "net")]
#[test]
fn every_hypothesis_keeps_the_matches_it_came_from_through_verification() {
    use crate::net::{cpu, test_support};
    // The fixture network with RANSAC selection on the LM-O object, three draws: many
    // hypotheses. Whichever one verification keeps, the coarse matches are that pose's
    // RANSAC inliers, with its count, and each alternative keeps its own.
    let (model, target, _) = lmo();
    let device = cpu();
    let mut net = test_support::network(&device);
    net.config.selection = crate::net::Selection::Ransac;
    let prepare = crate::prep::PrepareConfig {
        draws: 3,
        ..Default::default()
    };
    let opts = RegisterOptions {
        method: Method::Bpnet,
        ..Default::default()
    };
    let p = prepare_for(&model, &target, &opts, Some(&prepare)).unwrap();
    let n = NetRef {
        net: &net,
        device: &device,
        prepare: &prepare,
    };
    let coarse = pipeline::coarse(&p, &opts, Some(n), &mut || 0.0).unwrap();
    assert_eq!(coarse.alternative_support.len(), coarse.alternatives.len());
    assert!(
        coarse.alternatives.len() >= 2,
        "{}",
        coarse.alternatives.len()
    );
    // RANSAC's inlier distance (1.5 network voxels) in the clouds' unit, with slack for the
    // round trip through the normalisation.
    let scale = p.net.as_ref().unwrap().normalisation.target().scale;
    let inlier = 1.5 * net.config().input.voxel_size / scale * 1.001 + 1e-3;
    let explained = |pose: &RigidTransform, matches: &[(Vec3, Vec3)]| {
        matches
            .iter()
            .all(|(m, c)| (pose.apply_point(*m) - *c).length() <= inlier)
    };
    assert!(!coarse.matches.is_empty());
    assert!(explained(
        &coarse.result.target_from_source,
        &coarse.matches
    ));
    assert!(coarse.correspondences.is_some_and(|c| c >= 3));
    for (pose, h) in coarse.alternatives.iter().zip(&coarse.alternative_support) {
        assert!(!h.matches.is_empty() && explained(pose, &h.matches));
        assert!(h.correspondences.is_some_and(|c| c >= 3));
    }
    let first = RegisterOptions {
        verify: Verify::First,
        ..opts
    };
    let unverified = pipeline::coarse(&p, &first, Some(n), &mut || 0.0).unwrap();
    // The case exercises the swap: verification kept another hypothesis than the first, and
    // the first's matches went with it into the alternatives.
    assert_ne!(
        unverified.result.target_from_source,
        coarse.result.target_from_source
    );
    assert!(!unverified.matches.is_empty());
    assert!(coarse.alternative_support.iter().any(|h| {
        h.matches == unverified.matches && h.correspondences == unverified.correspondences
    }));
}

#[test]
fn poses_nothing_supports_and_inputs_that_determine_none_are_errors() {
    let (model, target, gt) = lmo();
    let icp = RegisterOptions {
        method: Method::Icp,
        ..Default::default()
    };
    // One scene point (here twice) determines no pose: refused after the voxel grid, naming the
    // count (before, BPNet put the model's centre on the point and called it a pose).
    for method in [Method::Icp, Method::Ransac] {
        let one = PointCloud::new(vec![Vec3::new(0.0, 0.0, 900.0); 2]);
        let o = RegisterOptions { method, ..icp };
        let err = register(&model, &one, &o).unwrap_err();
        assert!(
            matches!(
                err,
                RegisterError::TooFewPoints {
                    what: "target",
                    points: 1,
                    min: 3,
                    ..
                }
            ),
            "{method}: {err:?}"
        );
        assert!(
            err.to_string().contains("1 point(s) after the voxel grid"),
            "{err}"
        );
    }
    // Coordinates beyond ±1e9 would overflow f32 arithmetic (the unit check's extent was ∞).
    let far = PointCloud::new(target.points.iter().map(|p| *p * 1e30).collect());
    let err = register(&model, &far, &icp).unwrap_err();
    assert!(
        matches!(
            err,
            RegisterError::CoordinateTooLarge { what: "target", .. }
        ),
        "{err:?}"
    );
    // ICP started 10 m away with 5 mm of reach ends where nothing supports it: an error, not
    // its start pose with fitness 0. From the ground truth the same options register.
    let away = RigidTransform::new(gt.rotation, gt.translation + Vec3::new(10_000.0, 0.0, 0.0));
    let reach = RegisterOptions {
        init: Some(away),
        max_correspondence_distance: Some(5.0),
        refine: None,
        ..icp
    };
    let err = register(&model, &target, &reach).unwrap_err();
    assert!(
        matches!(err, RegisterError::NoSupport { method: Method::Icp, distance } if distance == 5.0),
        "{err:?}"
    );
    assert!(err.to_string().contains("found no pose"), "{err}");
    let from_gt = RegisterOptions {
        init: Some(gt),
        ..reach
    };
    assert!(register(&model, &target, &from_gt).unwrap().result.inliers > 0);
}

/// The ModelNet airplane (mixed winding: 23,477 faces one way, 21,103 the other) against a
/// full scan of itself moved by a known pose, without normals and with no known viewpoint:
/// the global feature methods need outward normals on both sides. Before, the model's
/// samples took each face's winding and the scan's PCA normals pointed at the origin: FGR
/// ended 80–100° off and TEASER++ 87–179°. Now, with no viewpoint, both clouds get the same
/// PCA normals, oriented along the surface and outward (`prep::orient`; the model's face
/// normals are not used then). The face-winding fix (`mesh::winding`, counted here) is what
/// serves the same mesh against a camera view, where the model keeps its samples' normals.
#[test]
fn global_methods_register_a_full_scan_of_a_mesh_with_mixed_winding() {
    let mesh = crate::io::load_mesh_file(
        &data_dir().join("modelnet_off_samples/dataset_samples/airplane/airplane_0003.off"),
    )
    .unwrap();
    let flips = crate::mesh::winding::outward_flips(&mesh);
    let flipped = flips.iter().filter(|f| **f).count();
    assert!(
        flipped > 10_000,
        "{flipped} of {} faces flipped",
        flips.len()
    );
    let model = cli::model_cloud(&mesh, 0);
    let pose = RigidTransform::from_axis_angle(
        Vec3::new(0.3, 1.0, -0.2),
        100f32.to_radians(),
        Vec3::new(100.0, -50.0, 2000.0),
    );
    let scan = PointCloud::new(sample_surface(&mesh, 20_000, 7).transformed(&pose).points);
    for method in [Method::Fgr, Method::Ransac, Method::Teaser] {
        let opts = RegisterOptions {
            method,
            refine: Some(Refine::Icp),
            viewpoint: crate::camera::Viewpoint::Unknown,
            ..Default::default()
        };
        let r = register(&model, &scan, &opts).unwrap();
        let (dr, dt) = r.best().target_from_source.difference(&pose);
        eprintln!("{method}: {dr:.2}° {dt:.1}");
        assert!(dr < 3.0 && dt < 20.0, "{method}: {dr}° {dt}");
    }
}

/// The LM-O models are wound consistently and outward, but for a handful of faces (the
/// can, object 5, has 7 of 38k reversed against their neighbours): the walk keeps the rest.
#[test]
fn the_lmo_models_are_wound_outward_already() {
    let dataset = BopDataset::new(data_dir().join("bop_lmo_sample"));
    for obj in [1, 5, 6, 8, 9, 10, 11, 12] {
        let mesh = dataset.load_model(obj).unwrap();
        let flips = crate::mesh::winding::outward_flips(&mesh);
        let flipped = flips.iter().filter(|f| **f).count();
        assert!(
            flipped * 1000 <= mesh.triangles.len(),
            "object {obj}: {flipped} of {} faces flipped",
            mesh.triangles.len()
        );
    }
}

/// The LM-O can's camera-frame points given as a cloud file (no viewpoint, the CLI's default
/// for files): the mask's stray background puts 17 % of the points behind others, so it is
/// not taken as a view, and the outward vote still turns most normals to the camera (a
/// convex object's visible side); PPF registers it as from the depth image.
#[test]
fn a_camera_frame_cloud_without_a_viewpoint_keeps_camera_facing_normals() {
    let (model, target, gt) = lmo();
    let opts = RegisterOptions {
        method: Method::Ppf,
        viewpoint: crate::camera::Viewpoint::Unknown,
        ..Default::default()
    };
    let p = prepare::prepare(&model, &target, &opts).unwrap();
    let normals = p.target.normals.as_ref().unwrap();
    let facing = p
        .target
        .points
        .iter()
        .zip(normals)
        .filter(|(q, n)| n.dot(-**q) > 0.0)
        .count();
    assert!(
        facing * 100 >= 85 * normals.len(),
        "{facing} of {} normals face the camera",
        normals.len()
    );
    let r = register(&model, &target, &opts).unwrap();
    let (dr, dt) = r.best().target_from_source.difference(&gt);
    assert!(dr < 5.0 && dt < 10.0, "{dr}° {dt} mm");
}
