use burn::tensor::{Device, Tensor, TensorData};
use glam::{Mat3, Quat, Vec3};

use super::*;
use crate::net::prnet::identity;
use crate::net::test_support::{max_abs_diff, tiny_idam, wavy_cloud as cloud};
use crate::net::{Bpnet, BpnetConfig, ConfigError, EdgeFeatures, NetInput};

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec().unwrap()
}

#[test]
fn the_gnn_embedding_has_its_width_and_ignores_translations() {
    let device = Device::flex();
    let net = Bpnet::seeded(&tiny_idam(IdamEmbedding::Gnn), &device, 2).unwrap();
    assert!(net.embed.is_none() && net.pointer.is_none());
    let s = cloud(30, 0.0);
    let shifted: Vec<Vec3> = s.iter().map(|&p| p + Vec3::new(3.0, -1.0, 0.5)).collect();
    let input = |c: &[Vec3]| NetInput::pair(c, c, 8, EdgeFeatures::Xyz, &device);
    let (a, _) = net.embeddings(input(&s));
    let (b, _) = net.embeddings(input(&shifted));
    assert_eq!(a.dims(), [1, 30, 16]);
    // Every layer reads differences of its input: the embedding is translation-invariant.
    let (a, b) = (values(a), values(b));
    let worst = max_abs_diff(&a, &b);
    assert!(worst < 1e-3, "max |Δ| {worst}");
}

#[test]
fn hybrid_weights_drop_the_rows_below_the_median_and_sum_to_one() {
    let device = Device::flex();
    // sigmoid is monotone: logits 0, 3, −2, 1 → the lower median is the 2nd smallest (0).
    let logits = Tensor::<2>::from_data(
        TensorData::new(vec![0.0f32, 3.0, -2.0, 1.0], [1, 4]),
        &device,
    );
    let w = values(hybrid_weights(logits));
    assert_eq!(w[2], 0.0, "{w:?}");
    assert!(w[0] > 0.0 && w[1] > w[3] && w[3] > w[0], "{w:?}");
    assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-5, "{w:?}");
}

#[test]
fn the_training_selection_pairs_half_true_matches_with_their_nearest_targets() {
    // The target is the source's first 40 points moved by a known pose; points 40.. of the
    // source have no true match nearby.
    let source = cloud(60, 0.0);
    let (r, t) = (
        Mat3::from_quat(Quat::from_rotation_z(0.8)),
        Vec3::new(0.2, 0.0, -0.1),
    );
    let far: Vec<Vec3> = source.iter().map(|&p| p * 4.0).collect();
    let source: Vec<Vec3> = source[..40].iter().chain(&far[40..]).copied().collect();
    let target: Vec<Vec3> = source[..40].iter().map(|&p| r * p + t).collect();
    let truth = crate::transform::RigidTransform::new(r, t);
    let (src, tgt, pos) = training_selection(&source, &target, &truth, 0.05, 10, 7);
    assert_eq!((src.len(), tgt.len(), pos.len()), (10, 10, 10));
    for i in 0..10 {
        let (s, j) = (src[i] as usize, tgt[i] as usize);
        if i < 5 {
            // Positives first: the point itself, whose nearest target is its own image.
            assert!(s < 40 && j == s && pos[i] == 1.0, "{i}: {s} → {j}");
        } else {
            assert!(s >= 40 && pos[i] == 0.0, "{i}: {s}");
        }
    }
    let mut unique = src.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), 10, "sampled without replacement");
    // A function of the seed.
    assert_eq!(
        training_selection(&source, &target, &truth, 0.05, 10, 7).0,
        src
    );
    assert_ne!(
        training_selection(&source, &target, &truth, 0.05, 10, 8).0,
        src
    );
    // Too few positives: the rest are negatives (and the other way round).
    let (_, _, pos) = training_selection(&source, &target, &truth, 0.05, 30, 1);
    assert_eq!(pos.iter().filter(|&&p| p == 1.0).count(), 15);
    let (_, _, pos) = training_selection(&source[..42], &target, &truth, 0.05, 10, 1);
    assert_eq!(pos.iter().filter(|&&p| p == 1.0).count(), 8);
}

#[test]
fn an_idam_network_predicts_a_rotation_from_its_weighted_matches() {
    let device = Device::flex();
    for embedding in [
        IdamEmbedding::Gnn,
        IdamEmbedding::Dgcnn,
        IdamEmbedding::Fpfh,
    ] {
        let net = Bpnet::seeded(&tiny_idam(embedding), &device, 3).unwrap();
        assert_eq!(net.embed.is_some(), embedding == IdamEmbedding::Dgcnn);
        let (s, t) = (cloud(60, 0.0), cloud(48, 0.4));
        let p = net.predict(&s, &t, &device).unwrap();
        let r = p.target_from_source.rotation;
        assert!((r * r.transpose()).abs_diff_eq(Mat3::IDENTITY, 1e-4));
        assert!((r.determinant() - 1.0).abs() < 1e-4);
        // 1/6 of the smaller cloud's 48 points kept; the weights keep those at or above
        // their median (at least half).
        assert!((4..=8).contains(&p.matches.len()), "{}", p.matches.len());
        assert!(
            p.matches
                .iter()
                .all(|&(i, j)| (i as usize) < 60 && (j as usize) < 48)
        );
        let q = net.predict(&s, &t, &device).unwrap();
        assert_eq!(p.target_from_source, q.target_from_source);
        let out = net
            .idam_forward(net.pair_input(&s, &t, &device), None)
            .unwrap();
        assert_eq!(out.iterations.len(), 3);
        assert_eq!(out.kept.source.dims(), [1, 8]);
    }
}

#[test]
fn the_loss_vanishes_when_every_kept_row_is_confidently_matched() {
    let device = Device::flex();
    let k = 4;
    let eye: Vec<f32> = (0..k * k)
        .map(|i| if i / k == i % k { 20.0 } else { -20.0 })
        .collect();
    let logits = Tensor::<3>::from_data(TensorData::new(eye, [1, k, k]), &device);
    let matched = logits.clone().argmax(2).reshape([1, k]);
    let (r, t) = identity(1, &device);
    let it = Iteration {
        logits: logits.clone(),
        weight_logits: Tensor::<2>::ones([1, k], &device).mul_scalar(30.0),
        matched,
        weights: Tensor::<2>::ones([1, k], &device).div_scalar(k as f64),
        r,
        t,
    };
    let positives = Tensor::<2>::ones([1, k], &device);
    let entropy = |dim| negative_entropy(logits.clone(), dim);
    let loss: f32 = idam_loss(
        &[it.clone(), it.clone()],
        positives.clone(),
        (entropy(2), entropy(1)),
    )
    .into_scalar();
    assert!(loss.abs() < 1e-4, "{loss}");
    // A wrong significance costs its squared error; a row matched off the diagonal costs
    // its cross-entropy (40) and a weight logit that claims it is right (30).
    let wrong = (Tensor::<2>::ones([1, k], &device), entropy(1));
    let l: f32 = idam_loss(std::slice::from_ref(&it), positives.clone(), wrong).into_scalar();
    assert!((l - 1.0).abs() < 1e-3, "{l}");
    let mut swapped = values(logits.clone());
    swapped.swap(0, 1);
    let off = Tensor::<3>::from_data(TensorData::new(swapped, [1, k, k]), &device);
    let bad = Iteration {
        matched: off.clone().argmax(2).reshape([1, k]),
        logits: off,
        ..it
    };
    let own = (
        negative_entropy(bad.logits.clone(), 2),
        negative_entropy(bad.logits.clone(), 1),
    );
    let l: f32 = idam_loss(&[bad], positives, own).into_scalar();
    assert!((l - (40.0 / 4.0 + 30.0 / 4.0)).abs() < 0.1, "{l}");
}

#[test]
fn the_config_is_checked_and_old_headers_read_without_the_head() {
    let mut gnn_invariant = tiny_idam(IdamEmbedding::Gnn);
    gnn_invariant.edge_features = EdgeFeatures::Invariant;
    assert_eq!(gnn_invariant.validate(), Err(ConfigError::Idam));
    let mut zero = tiny_idam(IdamEmbedding::Dgcnn);
    zero.idam = zero.idam.map(|c| IdamConfig { iterations: 0, ..c });
    assert!(
        zero.validate()
            .unwrap_err()
            .to_string()
            .contains("iterations")
    );
    assert!(BpnetConfig::idam_small().validate().is_ok());
    assert!(BpnetConfig::idam_m_small().validate().is_ok());
    assert!(BpnetConfig::idam_fpfh_small().validate().is_ok());
    // FPFH's width is 33, and its radius positive.
    let wide = BpnetConfig {
        emb_dims: 64,
        ..BpnetConfig::idam_fpfh_small()
    };
    assert_eq!(wide.validate(), Err(ConfigError::Idam));
    let mut flat = BpnetConfig::idam_fpfh_small();
    flat.idam = flat.idam.map(|c| IdamConfig {
        fpfh_radius: 0.0,
        ..c
    });
    assert_eq!(flat.validate(), Err(ConfigError::Idam));
    // Headers written before the FPFH radius existed read with its default.
    let mut json = serde_json::to_value(BpnetConfig::idam_small()).unwrap();
    json["idam"].as_object_mut().unwrap().remove("fpfh_radius");
    let back: BpnetConfig = serde_json::from_value(json).unwrap();
    assert_eq!(back, BpnetConfig::idam_small());
    let mut json = serde_json::to_value(BpnetConfig::small()).unwrap();
    json.as_object_mut().unwrap().remove("idam");
    let back: BpnetConfig = serde_json::from_value(json).unwrap();
    assert_eq!(back, BpnetConfig::small());
}

#[test]
fn idam_weights_round_trip_and_bound_their_parameters() {
    let device = Device::flex();
    for config in [
        tiny_idam(IdamEmbedding::Gnn),
        tiny_idam(IdamEmbedding::Dgcnn),
        tiny_idam(IdamEmbedding::Fpfh),
        BpnetConfig::idam_small(),
        BpnetConfig::idam_m_small(),
        BpnetConfig::idam_fpfh_small(),
    ] {
        let net = Bpnet::seeded(&config, &device, 5).unwrap();
        let params = burn::module::Module::num_params(&net) as u128;
        let bound = config.min_parameters();
        assert!(
            bound <= params && params < bound + bound / 5 + 2_000,
            "{bound} vs {params}"
        );
        let bytes = crate::net::weights::to_bytes(&net, Default::default()).unwrap();
        let (back, _) = crate::net::weights::from_bytes(&bytes, None, &device).unwrap();
        assert_eq!(back.config().idam, config.idam);
        let (s, t) = (cloud(60, 0.0), cloud(48, 0.4));
        let a = net.predict(&s, &t, &device).unwrap();
        let b = back.predict(&s, &t, &device).unwrap();
        assert_eq!(a.target_from_source, b.target_from_source);
        assert_eq!(a.matches, b.matches);
    }
}

#[test]
fn the_fpfh_embedding_is_fpfh_of_outward_normals_and_ignores_a_rigid_motion() {
    let device = Device::flex();
    // An ellipsoid's surface (Fibonacci points): well-defined normals everywhere.
    let pts: Vec<Vec3> = (0..120)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / 120.0;
            let (r, phi) = ((1.0 - z * z).sqrt(), i as f32 * 2.399_963);
            Vec3::new(r * phi.cos(), 0.6 * r * phi.sin(), 0.8 * z)
        })
        .collect();
    let motion = crate::transform::RigidTransform {
        rotation: Mat3::from_rotation_y(1.1) * Mat3::from_rotation_x(-0.4),
        translation: glam::Vec3::new(0.3, -0.2, 0.5),
    };
    let moved: Vec<Vec3> = pts.iter().map(|p| motion.apply_point(*p)).collect();
    let tensor = |p: &[Vec3]| {
        Tensor::<3>::from_data(
            TensorData::new(crate::cloud::flatten(p), [1, p.len(), 3]),
            &device,
        )
    };
    let radius = 0.8;
    let a = crate::net::host::values(fpfh_embedding(tensor(&pts), radius));
    let b = crate::net::host::values(fpfh_embedding(tensor(&moved), radius));
    assert_eq!(a.len(), 120 * crate::classical::fpfh::FPFH_DIM);
    // Each point's three histograms sum to 200 each, scaled to 1.
    for f in a.chunks(crate::classical::fpfh::BINS) {
        let total: f32 = f.iter().sum();
        assert!((total - 1.0).abs() < 1e-3, "{total}");
    }
    let worst = max_abs_diff(&a, &b);
    assert!(worst < 1e-3, "max |Δ| {worst} under a rigid motion");
    // A cloud too small for normals gives zeros, not an error.
    let two = crate::net::host::values(fpfh_embedding(tensor(&pts[..2]), radius));
    assert!(two.iter().all(|v| *v == 0.0));
}
