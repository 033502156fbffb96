//! Tests of rendered-depth pairs and batches.

use glam::Vec3;

use super::*;
use crate::mesh::Mesh;
use crate::synth::{
    CameraConfig, Corpus, MATCH_THRESHOLD, MeshProvider, SourceVisibility, SynthError,
};

fn small_config(seed: u64) -> PairConfig {
    PairConfig {
        surface_samples: 2048,
        num_source: 512,
        num_target: 384,
        min_target_points: 384,
        seed,
        ..Default::default()
    }
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn same_seed_same_batch_bitwise() {
    let make = |seed| {
        PairGenerator::new(Corpus::procedural(), small_config(seed))
            .unwrap()
            .next_batch(2)
            .unwrap()
    };
    let (a, b, c) = (make(7), make(7), make(8));
    assert_eq!((a.batch, a.n, a.m), (2, 512, 384));
    assert_eq!(a.source.len(), 2 * 512 * 3);
    assert_eq!(a.labels.len(), 2 * 513 * 385);
    for (x, y) in [
        (&a.source, &b.source),
        (&a.target, &b.target),
        (&a.labels, &b.labels),
        (&a.rotation, &b.rotation),
        (&a.translation, &b.translation),
    ] {
        assert_eq!(bits(x), bits(y));
    }
    assert_ne!(bits(&a.source), bits(&c.source));
}

#[test]
fn rendered_pairs_have_consistent_ground_truth() {
    let mut g = PairGenerator::new(
        vec![Mesh::cuboid(Vec3::new(3.0, 2.0, 1.0))],
        small_config(3),
    )
    .unwrap();
    let p = g.next_pair().unwrap();
    assert_eq!((p.source.len(), p.target.len()), (512, 384));
    // The true pose puts the target on the posed model surface (voxel centroids of planar
    // patches stay on their plane; those mixing two faces sit within a voxel of them).
    let box_mesh = Mesh::cuboid(Vec3::new(3.0, 2.0, 1.0));
    let norm = crate::prep::normalise_mesh(&box_mesh).unwrap();
    let model = Mesh {
        vertices: box_mesh
            .vertices
            .iter()
            .map(|&v| norm.apply_point(v))
            .collect(),
        ..box_mesh
    };
    let surface =
        crate::render::SurfaceDistance::new(&model.transformed(&p.target_from_source), 20_000, 1)
            .unwrap();
    let mut d: Vec<f32> = p
        .target
        .points
        .iter()
        .map(|&q| surface.distance(q).unwrap())
        .collect();
    d.sort_by(f32::total_cmp);
    assert!(
        d[d.len() / 2] < 1e-4 && d[d.len() - 1] < p.voxel_size,
        "median {} max {}",
        d[d.len() / 2],
        d[d.len() - 1]
    );
    let moved: Vec<Vec3> = p
        .source
        .points
        .iter()
        .map(|&s| p.target_from_source.apply_point(s))
        .collect();
    // Labels: matches are within the threshold; each row and column sums to one with the bin.
    for (i, j) in p.assignment.pairs() {
        assert!(moved[i].distance(p.target.points[j]) < MATCH_THRESHOLD);
    }
    assert!(
        p.assignment.matches() > 60,
        "{} matches",
        p.assignment.matches()
    );
    // The pose maps back to the scene, and the target is centred.
    let back = p.normalisation.to_original(&p.target_from_source);
    assert!(back.translation.distance(p.camera_from_model.translation) < 1e-4);
    assert!(p.target.centroid().unwrap().length() < 0.1);
    assert!((10.0..11.0).contains(&p.camera_from_model.translation.z));
}

#[test]
fn training_pairs_without_guidelines_1_and_5() {
    let pair = |ablation| {
        let config = PairConfig {
            ablation,
            ..small_config(5)
        };
        PairGenerator::new(vec![Mesh::cuboid(Vec3::new(3.0, 2.0, 1.0))], config)
            .unwrap()
            .next_pair()
            .unwrap()
    };
    let on = pair(crate::prep::PrepAblation::default());
    // Guideline 1 off: the same view and source; the target scaled by its own extent before
    // the voxels (as `--no-shared-scale` prepares it at inference); labels still the true
    // correspondences, in the shared unit.
    let own = pair(crate::prep::PrepAblation {
        shared_scale: false,
        voxelise: true,
    });
    assert_eq!(own.source, on.source);
    assert_eq!(own.target_from_source, on.target_from_source);
    let extent = |c: &crate::cloud::PointCloud| {
        c.points
            .iter()
            .map(|p| p.abs().max_element())
            .fold(0.0f32, f32::max)
    };
    let (e_own, e_on) = (extent(&own.target), extent(&on.target));
    assert!(e_own <= 1.0 + 1e-5 && e_own > 0.8, "{e_own}");
    assert!(
        (e_on - e_own).abs() > 0.05,
        "the units differ: {e_on} vs {e_own}"
    );
    // The raw view's extent, recovered from the two: labels hold once scaled back.
    let moved: Vec<Vec3> = own
        .source
        .points
        .iter()
        .map(|&s| own.target_from_source.apply_point(s))
        .collect();
    assert!(
        own.assignment.matches() > 30,
        "{}",
        own.assignment.matches()
    );
    let half = {
        // The own-unit target is the shared one divided by the raw view's half extent: find
        // that factor from a matched pair's geometry (all pairs must agree within a voxel).
        let mut r: Vec<f32> = own
            .assignment
            .pairs()
            .map(|(i, j)| moved[i].length() / own.target.points[j].length().max(1e-6))
            .collect();
        r.sort_by(f32::total_cmp);
        r[r.len() / 2]
    };
    for (i, j) in own.assignment.pairs() {
        assert!(moved[i].distance(own.target.points[j] * half) < MATCH_THRESHOLD + 0.02);
    }
    // Guideline 5 off: the raw samples and view points drawn directly, labels still true.
    let raw = pair(crate::prep::PrepAblation {
        shared_scale: true,
        voxelise: false,
    });
    assert!(
        raw.source_voxels > on.source_voxels,
        "{} vs {}",
        raw.source_voxels,
        on.source_voxels
    );
    let moved: Vec<Vec3> = raw
        .source
        .points
        .iter()
        .map(|&s| raw.target_from_source.apply_point(s))
        .collect();
    for (i, j) in raw.assignment.pairs() {
        assert!(moved[i].distance(raw.target.points[j]) < MATCH_THRESHOLD);
    }
    assert!(
        raw.assignment.matches() > 30,
        "{}",
        raw.assignment.matches()
    );
}

#[test]
fn unusable_views_are_retried_then_reported() {
    let cfg = PairConfig {
        min_target_points: 1_000_000,
        max_attempts: 3,
        ..small_config(1)
    };
    let mut g = PairGenerator::new(Mesh::cuboid(Vec3::ONE), cfg).unwrap();
    match g.next_pair() {
        Err(SynthError::NoUsableView {
            attempts: 3,
            best_points,
            needed: 1_000_000,
            ..
        }) => assert!(best_points > 1000),
        other => panic!("{other:?}"),
    }
    // Objects pushed to the image border are rejected as clipped.
    let mut cam = CameraConfig::default();
    cam.placement.lo.x = 3.0;
    cam.placement.hi.x = 3.0;
    let mut g = PairGenerator::new(
        Mesh::cuboid(Vec3::ONE),
        PairConfig {
            camera: cam,
            max_attempts: 2,
            ..small_config(1)
        },
    )
    .unwrap();
    assert!(matches!(
        g.next_pair(),
        Err(SynthError::NoUsableView { clipped: true, .. })
    ));
    assert!(
        PairGenerator::new(
            Mesh::cuboid(Vec3::ONE),
            PairConfig {
                num_source: 0,
                ..Default::default()
            }
        )
        .is_err()
    );
}

/// The generator in WebAssembly (run by `wasm-bindgen-test-runner`, see scripts/test).
#[cfg(target_arch = "wasm32")]
mod wasm {
    use wasm_bindgen_test::wasm_bindgen_test;

    use super::*;

    #[wasm_bindgen_test]
    fn pairs_and_batches_in_wasm() {
        let make = || {
            PairGenerator::new(Corpus::procedural(), small_config(7))
                .unwrap()
                .next_batch(2)
                .unwrap()
        };
        let (a, b) = (make(), make());
        assert_eq!((a.batch, a.n, a.m), (2, 512, 384));
        assert_eq!(bits(&a.labels), bits(&b.labels));
        assert!(a.labels.iter().sum::<f32>() > 2.0 * 384.0);
    }
}

#[test]
fn sources_of_unions_skip_inner_faces_by_default() {
    // Two overlapping boxes as one mesh: inner faces inside the other box.
    let a = Mesh::cuboid(Vec3::new(2.0, 1.0, 1.0));
    let b = a.transformed(&crate::transform::RigidTransform::from_translation(
        Vec3::new(0.5, 0.5, 0.2),
    ));
    let offset = a.vertices.len() as u32;
    let mut union = a.clone();
    union.vertices.extend(b.vertices);
    union
        .triangles
        .extend(b.triangles.iter().map(|t| t.map(|i| i + offset)));
    let norm = crate::prep::normalise_mesh(&union).unwrap();
    let deep_inside = |p: Vec3| {
        let q = norm.invert_point(p);
        let d = |c: Vec3| -((q - c).abs() - Vec3::new(1.0, 0.5, 0.5)).max_element();
        d(Vec3::ZERO).max(d(Vec3::new(0.5, 0.5, 0.2))) > 0.03
    };
    let count = |visibility| {
        let cfg = PairConfig {
            source_visibility: visibility,
            ..small_config(2)
        };
        let p = PairGenerator::new(union.clone(), cfg)
            .unwrap()
            .next_pair()
            .unwrap();
        p.source.points.iter().filter(|&&s| deep_inside(s)).count()
    };
    let (auto, all) = (
        count(SourceVisibility::default()),
        count(SourceVisibility::All),
    );
    assert!(all > 40, "uniform samples reach the inner faces: {all}");
    assert!(
        auto * 20 < all,
        "visibility filter: {auto} deep samples left of {all}"
    );
}

/// Hands out a flat (zero-extent) mesh first, then a box.
struct FlatThenBox(usize);

impl MeshProvider for FlatThenBox {
    fn draw_mesh(&mut self, _rng: &mut rand_pcg::Pcg64Mcg) -> Result<Mesh, SynthError> {
        self.0 += 1;
        Ok(if self.0 == 1 {
            Mesh::new(vec![Vec3::ZERO; 3], vec![[0, 1, 2]]).unwrap()
        } else {
            Mesh::cuboid(Vec3::ONE)
        })
    }
}

#[test]
fn degenerate_meshes_are_replaced_by_new_draws() {
    let mut g = PairGenerator::new(FlatThenBox(0), small_config(4)).unwrap();
    assert!(g.next_pair().is_ok());
    assert_eq!(g.corpus.0, 2);
    let mut once = PairGenerator::new(
        FlatThenBox(0),
        PairConfig {
            max_meshes: 1,
            ..small_config(4)
        },
    )
    .unwrap();
    assert!(matches!(
        once.next_pair(),
        Err(SynthError::DegenerateMesh(_))
    ));
}

#[test]
fn occluded_pairs_lose_the_chosen_share_and_keep_true_labels() {
    let config = |occlusion| PairConfig {
        keep_depth: true,
        min_target_points: 64,
        occlusion,
        ..small_config(11)
    };
    let half = crate::synth::OcclusionConfig {
        probability: 1.0,
        min_hidden: 0.5,
        max_hidden: 0.5,
    };
    let mesh = || vec![Mesh::cuboid(Vec3::new(3.0, 2.0, 1.0))];
    let clean = PairGenerator::new(mesh(), config(Default::default()))
        .unwrap()
        .next_pair()
        .unwrap();
    let cut = PairGenerator::new(mesh(), config(half))
        .unwrap()
        .next_pair()
        .unwrap();
    // The pose is drawn before the occluder: the same view, half of its readings gone.
    assert_eq!(cut.camera_from_model, clean.camera_from_model);
    let seen = |p: &crate::synth::TrainingPair| p.depth.as_ref().unwrap().valid_count();
    let n = seen(&clean);
    assert_eq!(seen(&cut), n - (0.5 * n as f32).round() as usize);
    assert!(cut.target_voxels < clean.target_voxels);
    let moved = |s: Vec3| cut.target_from_source.apply_point(s);
    for (i, j) in cut.assignment.pairs() {
        assert!(moved(cut.source.points[i]).distance(cut.target.points[j]) < MATCH_THRESHOLD);
    }
    assert!(
        cut.assignment.matches() > 20,
        "{}",
        cut.assignment.matches()
    );
}
