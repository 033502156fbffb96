//! PPF on synthetic views of an LM-O mesh (full-SO(3) poses, PCA normals, noise), on the
//! real LM-O frame, and on its error paths.

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::*;
use crate::classical::fpfh::test_support::random_rotation;
use crate::io::bop::BopDataset;
use crate::io::test_support::data_dir;
use crate::prep::estimate_normals;
use crate::render::sample_surface;

fn lmo() -> BopDataset {
    BopDataset::new(data_dir().join("bop_lmo_sample"))
}

/// Model samples of LM-O object `obj` (mm, outward normals), prepared as `register` does.
fn model_cloud(obj: u32) -> PointCloud {
    let mesh = lmo().load_model(obj).unwrap();
    let s = sample_surface(&mesh, 20_000, 3);
    let d = crate::eval::model_diameter(&voxel_downsample(&s, 5.0).unwrap().points);
    voxel_downsample(&s, 0.03 * d).unwrap()
}

/// The camera-facing part of `model` under `pose`, with Gaussian noise of `sigma` and PCA
/// normals toward the camera (what a depth camera gives, less self-occlusion).
fn view(model: &PointCloud, pose: &RigidTransform, sigma: f32, rng: &mut Pcg64Mcg) -> PointCloud {
    let moved = model.transformed(pose);
    let normals = moved.normals.as_ref().unwrap();
    let points: Vec<Vec3> = moved
        .points
        .iter()
        .zip(normals)
        .filter(|(p, n)| n.dot(**p) < -0.1 * p.length())
        .map(|(&p, _)| {
            let g = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            p + g * sigma
        })
        .collect();
    estimate_normals(&PointCloud::new(points), 30, Vec3::ZERO).unwrap()
}

#[test]
fn recovers_full_rotation_poses_of_a_partial_noisy_view() {
    let model = model_cloud(8);
    let t0 = std::time::Instant::now();
    let table = PpfModel::build(&model, &PpfModelOptions::default()).unwrap();
    eprintln!("table: {table:?} in {:?}", t0.elapsed());
    let d = table.diameter;
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let mut ok = 0;
    for trial in 0..4 {
        let pose =
            RigidTransform::from_quat(random_rotation(&mut rng), Vec3::new(20.0, -10.0, 3.0 * d));
        let scene = view(&model, &pose, 0.005 * d, &mut rng);
        let t0 = std::time::Instant::now();
        let out = ppf_register(&table, &scene, &PpfOptions::default()).unwrap();
        let (dr, dt) = out.result.target_from_source.difference(&pose);
        eprintln!(
            "trial {trial}: {} scene points, rot {dr:.2}° t {dt:.2} mm (d {d:.0}), score {:.3}, \
             {} hypotheses / {} clusters, {:?}",
            scene.len(),
            out.score,
            out.hypotheses,
            out.clusters,
            t0.elapsed()
        );
        if dr < 2.0 && dt < 0.01 * d {
            ok += 1;
        }
    }
    // Measured: 0.16–0.34° and ≤ 0.6 mm in all four; a wrong pose is off by tens of
    // degrees. Allow one miss in four.
    assert!(ok >= 3, "{ok}/4 recovered");
}

#[test]
fn registers_the_real_lmo_can_within_add_tenth_diameter() {
    use crate::register::{Method, RegisterOptions, register};
    let dataset = lmo();
    let mesh = dataset.load_model(5).unwrap();
    let target = crate::io::bop::load_bop_target(&dataset, 2, 3, 5, &mesh).unwrap();
    let model = sample_surface(&mesh, 20_000, 0);
    let opts = RegisterOptions {
        method: Method::Ppf,
        ..Default::default()
    };
    let r = register(&model, &target.cloud, &opts).unwrap();
    let diameter = crate::eval::model_diameter(&voxel_downsample(&model, 2.0).unwrap().points);
    let add = crate::eval::add(
        &model.points,
        &r.result.target_from_source,
        &target.camera_from_model,
    );
    let (dr, dt) = r
        .result
        .target_from_source
        .difference(&target.camera_from_model);
    eprintln!("LM-O obj 5: rot {dr:.2}° t {dt:.2} mm, ADD {add:.2} mm (d {diameter:.0})");
    assert!(add < 0.1 * diameter, "ADD {add} ≥ 0.1 × {diameter}");
}

#[test]
fn bad_inputs_give_typed_errors() {
    let cube: Vec<Vec3> = (0..64)
        .map(|i| Vec3::new((i % 4) as f32, ((i / 4) % 4) as f32, (i / 16) as f32))
        .collect();
    let normals = vec![Vec3::Z; cube.len()];
    let model = PointCloud::with_normals(cube.clone(), normals.clone());
    assert_eq!(
        PpfModel::build(&PointCloud::new(cube.clone()), &PpfModelOptions::default()).unwrap_err(),
        PpfError::NoNormals("model")
    );
    let two = PointCloud::with_normals(cube[..2].to_vec(), normals[..2].to_vec());
    assert!(matches!(
        PpfModel::build(&two, &PpfModelOptions::default()),
        Err(PpfError::TooFewPoints { count: 2, .. })
    ));
    let mut nan = model.clone();
    nan.points[3].x = f32::NAN;
    assert!(PpfModel::build(&nan, &PpfModelOptions::default()).is_err());
    let bad = PpfModelOptions {
        sampling: 0.0,
        ..Default::default()
    };
    assert!(matches!(
        PpfModel::build(&model, &bad),
        Err(PpfError::BadOption {
            name: "sampling",
            ..
        })
    ));
    let same = PointCloud::with_normals(vec![Vec3::ONE; 10], vec![Vec3::Z; 10]);
    assert!(matches!(
        PpfModel::build(&same, &PpfModelOptions::default()),
        Err(PpfError::Degenerate(_))
    ));
    let table = PpfModel::build(&model, &PpfModelOptions::default()).unwrap();
    assert_eq!(
        ppf_register(
            &table,
            &PointCloud::new(cube.clone()),
            &PpfOptions::default()
        )
        .unwrap_err(),
        PpfError::NoNormals("scene")
    );
    let stride0 = PpfOptions {
        reference_stride: 0,
        ..Default::default()
    };
    assert!(ppf_register(&table, &model, &stride0).is_err());
    // A scene 1000× larger than the model (m vs mm): no pair fits, a clear error.
    let huge = PointCloud::with_normals(cube.iter().map(|p| *p * 1000.0).collect(), normals);
    assert_eq!(
        ppf_register(&table, &huge, &PpfOptions::default()).unwrap_err(),
        PpfError::NoVotes
    );
}

/// A refinement problem: the view of `model_cloud(8)` under a seeded random rotation at
/// `(x, y, 3 × diameter)` with `noise` × diameter, prepared as `register` does (voxel
/// 0.03 d, ICP distance 0.09 d); with the true pose and the diameter.
fn refinement_problem(
    seed: u64,
    x: f32,
    y: f32,
    noise: f32,
) -> (crate::register::Prepared, RigidTransform, f32) {
    let model = model_cloud(8);
    let d = crate::eval::model_diameter(&model.points);
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let pose = RigidTransform::from_quat(random_rotation(&mut rng), Vec3::new(x, y, 3.0 * d));
    let scene = view(&model, &pose, noise * d, &mut rng);
    let p = crate::register::Prepared {
        model,
        target: scene,
        voxel_size: 0.03 * d,
        icp_distance: 0.09 * d,
        net: None,
        net_draws: Vec::new(),
    };
    (p, pose, d)
}

#[test]
fn refinement_fits_the_camera_facing_side_and_whole_model_icp_drifts() {
    use crate::camera::Viewpoint;
    use crate::register::refine_icp;
    let (p, pose, d) = refinement_problem(5, 20.0, -10.0, 0.0);
    let facing = refine_icp(&p, &pose, Viewpoint::Origin).unwrap();
    let whole = refine_icp(&p, &pose, Viewpoint::Unknown).unwrap();
    let (fr, ft) = facing.target_from_source.difference(&pose);
    let (wr, wt) = whole.target_from_source.difference(&pose);
    eprintln!(
        "from the exact pose: facing side {fr:.2}° {ft:.2} mm, whole model {wr:.2}° {wt:.2} mm"
    );
    assert!(fr < 0.5 && ft < 0.005 * d, "facing: {fr}° {ft}");
    assert!(
        wr > 1.0,
        "whole-model ICP was expected to drift on a one-sided view: {wr}°"
    );
}

#[test]
fn flip_hypotheses_recover_a_pose_turned_half_way_round() {
    use crate::camera::Viewpoint;
    use crate::register::{refine_icp, refine_with_flips};
    let (p, pose, d) = refinement_problem(9, -15.0, 5.0, 0.002);
    // The ground truth turned 180° about the model's longest axis through its centroid.
    let c = p.model.centroid().unwrap();
    let (lo, hi) = p.model.bounds().unwrap();
    let e = hi - lo;
    let axis = if e.x >= e.y && e.x >= e.z {
        Vec3::X
    } else if e.y >= e.z {
        Vec3::Y
    } else {
        Vec3::Z
    };
    let r = glam::Mat3::from_axis_angle(axis, std::f32::consts::PI);
    let start = pose * RigidTransform::new(r, c - r * c);
    let plain = refine_icp(&p, &start, Viewpoint::Origin).unwrap();
    let flips = refine_with_flips(&p, &start, Viewpoint::Origin).unwrap();
    let (pr, _) = plain.target_from_source.difference(&pose);
    let (fr, ft) = flips.target_from_source.difference(&pose);
    eprintln!("from the flipped pose: ICP {pr:.1}°, with flips {fr:.2}° {ft:.2} mm");
    assert!(
        pr > 20.0,
        "plain ICP was expected to stay in the flipped basin: {pr}°"
    );
    assert!(fr < 2.0 && ft < 0.01 * d, "flips: {fr}° {ft}");
}

#[test]
fn icp_flips_choose_among_the_methods_alternative_hypotheses() {
    use crate::camera::Viewpoint;
    use crate::register::{Refine, refine};
    let (p, pose, d) = refinement_problem(21, 10.0, -5.0, 0.002);
    // The method's pose is 90° off about an oblique axis (ICP and its flips end 10° off, in a local minimum); its second
    // hypothesis is 10° off. Only the refinement that looks at the alternatives recovers it.
    let c = p.model.centroid().unwrap();
    let turn = |axis: Vec3, deg: f32| {
        let r = glam::Mat3::from_axis_angle(axis.normalize(), deg.to_radians());
        pose * RigidTransform::new(r, c - r * c)
    };
    let start = turn(Vec3::new(1.0, 2.0, -0.5), 90.0);
    let alternative = turn(Vec3::new(-0.3, 1.0, 0.8), 10.0);
    let without = refine(&p, Refine::IcpFlips, &start, &[], Viewpoint::Origin).unwrap();
    let with = refine(
        &p,
        Refine::IcpFlips,
        &start,
        &[alternative],
        Viewpoint::Origin,
    )
    .unwrap();
    let icp = refine(&p, Refine::Icp, &start, &[alternative], Viewpoint::Origin).unwrap();
    let (wr, wt) = with.target_from_source.difference(&pose);
    let (nr, _) = without.target_from_source.difference(&pose);
    let (ir, _) = icp.target_from_source.difference(&pose);
    eprintln!("alternatives: {wr:.2}° {wt:.2}; without {nr:.1}°; plain icp {ir:.1}°");
    assert!(
        wr < 2.0 && wt < 0.01 * d,
        "with the alternative: {wr}° {wt}"
    );
    assert!(nr > 5.0, "the start's flips were expected to miss: {nr}°");
    assert!(ir > 5.0, "plain icp refines the method's pose only: {ir}°");
}

#[test]
fn verification_keeps_the_hypothesis_icp_takes_to_the_best_view_and_keeps_the_others() {
    use crate::camera::Viewpoint;
    use crate::register::{
        Coarse, HypothesisMatches, RegisterOptions, Verify, pipeline, verified_hypothesis,
    };
    use crate::registration::{InlierStats, RegistrationResult};
    // As above: the first hypothesis 90° off (ICP stays in a local minimum), a later one 10° off.
    let (p, pose, _) = refinement_problem(21, 10.0, -5.0, 0.002);
    let c = p.model.centroid().unwrap();
    let turn = |axis: Vec3, deg: f32| {
        let r = glam::Mat3::from_axis_angle(axis.normalize(), deg.to_radians());
        pose * RigidTransform::new(r, c - r * c)
    };
    let first = turn(Vec3::new(1.0, 2.0, -0.5), 90.0);
    let decoy = turn(Vec3::new(0.2, -1.0, 0.4), 120.0);
    let near = turn(Vec3::new(-0.3, 1.0, 0.8), 10.0);
    let poses = [first, decoy, near];
    let choose = |how| verified_hypothesis(&p, &poses, how, Viewpoint::Origin).unwrap();
    assert_eq!(choose(Verify::First), 0);
    assert_eq!(choose(Verify::View), 2);
    assert_eq!(choose(Verify::Icp), 2);
    // One hypothesis, or none to choose from: the first.
    assert_eq!(
        verified_hypothesis(&p, &poses[..1], Verify::Icp, Viewpoint::Origin).unwrap(),
        0
    );

    let result = |t| RegistrationResult::from_transform(t, InlierStats::default(), true, 1);
    // Each hypothesis with its own matches (stand-ins: one, two and three of them) and
    // correspondence count (10, 20, 30).
    let matches = |n: usize| vec![(Vec3::X, Vec3::Y); n];
    let support = |n: usize| HypothesisMatches {
        correspondences: Some(10 * n),
        matches: matches(n),
    };
    let coarse = Coarse {
        result: result(first),
        alternatives: vec![decoy, near],
        alternative_support: vec![support(2), support(3)],
        correspondences: Some(10),
        matches: matches(1),
        fpfh_ms: None,
        verified: None,
    };
    let verified = |verify| {
        let mut k = coarse.clone();
        let opts = RegisterOptions {
            verify,
            ..Default::default()
        };
        pipeline::verify(&p, &opts, &mut k).unwrap();
        k
    };
    assert_eq!(verified(Verify::First), coarse);
    let k = verified(Verify::Icp);
    assert_eq!(k.result.target_from_source, near);
    // The first pose takes the chosen one's place: icp-flips starts from the same set. The
    // matches travel with their hypothesis.
    assert_eq!(k.alternatives, vec![decoy, first]);
    assert_eq!(k.matches, matches(3));
    assert_eq!(k.correspondences, Some(30));
    assert_eq!(k.alternative_support, vec![support(2), support(1)]);
    // The coarse pose is the hypothesis itself, with its inlier statistics recomputed.
    assert!(k.result.fitness > 0.0);
    // Verification keeps the kept hypothesis's ICP, which is what `--refine icp` computes
    // from it: the refinement reuses it (and equals a fresh one); `view` keeps none.
    let fresh = crate::register::refine_icp(&p, &near, Viewpoint::Origin).unwrap();
    assert_eq!(k.verified.as_ref(), Some(&fresh));
    assert_eq!(verified(Verify::View).verified, None);
    let refine = |coarse: &Coarse, how| {
        let opts = RegisterOptions {
            refine: Some(how),
            ..Default::default()
        };
        pipeline::refine(&p, &opts, coarse).unwrap().unwrap()
    };
    let without = Coarse {
        verified: None,
        ..k.clone()
    };
    use crate::register::Refine;
    assert_eq!(refine(&k, Refine::Icp), refine(&without, Refine::Icp));
    assert_eq!(refine(&k, Refine::Icp), fresh);
    // icp-flips starts from every hypothesis and flip, as before.
    assert_eq!(
        refine(&k, Refine::IcpFlips),
        refine(&without, Refine::IcpFlips)
    );
}
