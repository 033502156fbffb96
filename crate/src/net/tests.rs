//! Whole-network tests: shapes, the overfitting check, weights round trips.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Tensor, TensorData};
use glam::Vec3;

use super::*;
use crate::synth::{Corpus, PairConfig, PairGenerator};

use super::test_support::{ready, tiny_config};

fn points(n: usize, phase: f32) -> Vec<Vec3> {
    (0..n)
        .map(|i| {
            let f = i as f32 * 0.37 + phase;
            Vec3::new(f.sin(), (f * 1.7).cos(), (f * 0.3).sin() * 0.5)
        })
        .collect()
}

#[test]
fn forward_shapes_follow_the_matcher() {
    let device = cpu();
    let input = NetInput::pair(
        &points(20, 0.0),
        &points(14, 1.0),
        8,
        EdgeFeatures::Xyz,
        &device,
    );
    let net = tiny_config().init(&device).unwrap();
    assert_eq!(net.forward(input.clone()).dims(), [1, 21, 15]);
    let soft = BpnetConfig {
        matcher: Matcher::Softmax,
        ..tiny_config()
    };
    let net = soft.init(&device).unwrap();
    assert_eq!(net.forward(input).dims(), [1, 20, 14]);
}

#[test]
fn prediction_gives_a_rigid_pose_and_rejects_bad_input() {
    let device = cpu();
    let net = tiny_config().init(&device).unwrap();
    let p = net.predict(&points(30, 0.0), &points(20, 0.5), &device);
    // Random weights may select fewer than 3 pairs; either a pose or a Kabsch error.
    match p {
        Ok(p) => {
            let r = p.target_from_source.rotation;
            assert!((r.determinant() - 1.0).abs() < 1e-4);
            // The kept matches index the fed clouds; hard selection keeps one per column.
            assert!(p.matches.len() <= p.correspondences.max(20));
            assert!(p.matches.iter().all(|&(i, j)| i < 30 && j < 20));
        }
        Err(e) => assert!(matches!(e, NetError::Pose(_)), "{e}"),
    }
    assert!(matches!(
        net.predict(&points(2, 0.0), &points(20, 0.5), &device),
        Err(NetError::TooFewPoints { .. })
    ));
    let mut bad = points(10, 0.0);
    bad[3].x = f32::NAN;
    assert!(matches!(
        net.predict(&bad, &points(20, 0.5), &device),
        Err(NetError::NonFinite)
    ));
}

#[test]
fn a_few_training_steps_on_one_pair_decrease_the_nll() {
    let device = cpu().autodiff();
    device.seed(7);
    let pair_config = PairConfig {
        num_source: 64,
        num_target: 48,
        surface_samples: 1024,
        seed: 3,
        ..PairConfig::default()
    };
    let mut generator = PairGenerator::new(Corpus::procedural(), pair_config).unwrap();
    let batch = generator.next_batch(1).unwrap();
    let (input, labels) = crate::train::batch_tensors(&batch, &tiny_config(), &device);
    let mut net = tiny_config().init(&device).unwrap();
    let mut optim = AdamConfig::new().init();
    let mut losses = Vec::new();
    for _ in 0..12 {
        let loss = loss::nll_loss(net.forward(input.clone()), labels.clone());
        losses.push(loss.clone().into_scalar::<f32>());
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(1e-2, net, grads);
    }
    let (first, last) = (losses[0], *losses.last().unwrap());
    assert!(losses.iter().all(|l| l.is_finite()), "{losses:?}");
    assert!(last < 0.8 * first, "NLL did not decrease: {losses:?}");
    // The trained module works on the plain CPU device too.
    let valid = net.valid();
    let plain = cpu();
    let input = NetInput::pair(
        &points(20, 0.0),
        &points(14, 1.0),
        8,
        EdgeFeatures::Xyz,
        &plain,
    );
    assert_eq!(valid.forward(input).dims(), [1, 21, 15]);
}

#[test]
fn weights_round_trip_and_reject_corruption_and_mismatches() {
    let device = cpu();
    device.seed(11);
    let net = tiny_config().init(&device).unwrap();
    let bytes = weights::to_bytes(&net, Default::default()).unwrap();
    let (loaded, header) = weights::from_bytes(&bytes, Some(&tiny_config()), &device).unwrap();
    assert_eq!(header.params, net.num_params());
    let input = NetInput::pair(
        &points(20, 0.0),
        &points(14, 1.0),
        8,
        EdgeFeatures::Xyz,
        &device,
    );
    let a: Vec<f32> = net.forward(input.clone()).into_data().try_to_vec().unwrap();
    let b: Vec<f32> = loaded.forward(input).into_data().try_to_vec().unwrap();
    assert_eq!(a, b);

    let mut corrupt = bytes.clone();
    let last = corrupt.len() - 5;
    corrupt[last] ^= 0x40;
    assert!(matches!(
        weights::from_bytes(&corrupt, None, &device),
        Err(WeightsError::Checksum { .. })
    ));
    assert!(matches!(
        weights::from_bytes(&bytes[..bytes.len() - 10], None, &device),
        Err(WeightsError::Truncated(_))
    ));
    assert!(matches!(
        weights::from_bytes(b"not weights at all", None, &device),
        Err(WeightsError::BadMagic)
    ));
    // The first 10 bytes of a weights file: truncated, not foreign.
    assert!(matches!(
        weights::from_bytes(&bytes[..10], None, &device),
        Err(WeightsError::Truncated(_))
    ));
    // Bytes after the payload: said as such, not as a truncation.
    let mut longer = bytes.clone();
    longer.extend([0u8; 7]);
    let err = weights::from_bytes(&longer, None, &device).unwrap_err();
    assert!(err.to_string().contains("7 extra bytes"), "{err}");
    let err = weights::from_bytes(&bytes, Some(&BpnetConfig::small()), &device).unwrap_err();
    assert!(matches!(err, WeightsError::Mismatch { .. }), "{err}");
    assert!(err.to_string().contains("small"), "{err}");
}

/// `bytes` (a valid weights file) with its header changed by `edit` and its payload length
/// and checksum made to match again, as a hostile file would be.
fn resealed(bytes: &[u8], edit: impl FnOnce(&mut weights::WeightsHeader)) -> Vec<u8> {
    let (mut header, payload) = weights::read_header(bytes).unwrap();
    edit(&mut header);
    header.payload_len = payload.len();
    header.crc32 = crc32fast::hash(payload);
    let json = serde_json::to_vec(&header).unwrap();
    let mut out = weights::MAGIC.to_vec();
    out.extend((json.len() as u32).to_le_bytes());
    out.extend(json);
    out.extend(payload);
    out
}

#[test]
fn a_header_cannot_size_the_network_beyond_its_payload() {
    for config in [
        tiny_config(),
        BpnetConfig::small(),
        BpnetConfig::reference(),
    ] {
        let params = config.init(&cpu()).unwrap().num_params() as u128;
        let bound = config.min_parameters();
        assert!(
            bound <= params && params < bound + bound / 10 + 2_000,
            "{bound} vs {params}"
        );
    }
    let device = cpu();
    let bytes =
        weights::to_bytes(&tiny_config().init(&device).unwrap(), Default::default()).unwrap();
    // A sealed file claiming d = 2²⁰ (4 TB of attention weights) fails before any allocation.
    let huge = resealed(&bytes, |h| {
        h.config.emb_dims = 1 << 20;
        h.config.ff_dims = 1 << 20;
    });
    let start = std::time::Instant::now();
    let err = weights::from_bytes(&huge, None, &device).unwrap_err();
    assert!(
        matches!(err, WeightsError::Header(_)) && err.to_string().contains("parameters"),
        "{err}"
    );
    assert!(start.elapsed().as_secs_f64() < 0.5);
    let wide_graph = resealed(&bytes, |h| h.config.k = 1 << 30);
    let err = weights::from_bytes(&wide_graph, None, &device).unwrap_err();
    assert!(err.to_string().contains("k must be in"), "{err}");
    // Sizes whose products overflow any integer type, and header-sized input clouds.
    let overflowing = resealed(&bytes, |h| {
        h.config.emb_dims = usize::MAX / 4;
        h.config.heads = 1;
        h.config.edge_channels = [usize::MAX / 2; 4];
    });
    let err = weights::from_bytes(&overflowing, None, &device).unwrap_err();
    assert!(err.to_string().contains("parameters"), "{err}");
    let huge_input = resealed(&bytes, |h| h.config.input.num_source = 100_000);
    let err = weights::from_bytes(&huge_input, None, &device).unwrap_err();
    assert!(err.to_string().contains("points per cloud"), "{err}");
    let lying = resealed(&bytes, |h| h.params += 1);
    let err = weights::from_bytes(&lying, None, &device).unwrap_err();
    assert!(err.to_string().contains("parameters"), "{err}");
    assert!(weights::from_bytes(&resealed(&bytes, |_| ()), None, &device).is_ok());
}

#[test]
fn async_weights_export_equals_the_synchronous_one_also_with_running_statistics() {
    let device = cpu();
    device.seed(5);
    /// Shifts every float tensor, running statistics included, away from its initial value.
    struct Shift;
    impl burn::module::ModuleMapper for Shift {
        fn map_float<const D: usize>(
            &mut self,
            param: burn::module::Param<Tensor<D>>,
        ) -> burn::module::Param<Tensor<D>> {
            let (id, t, _) = param.consume();
            burn::module::Param::initialized(id, t + 0.25)
        }
    }
    for bn in [BnMode::Current, BnMode::Running] {
        let config = BpnetConfig {
            bn,
            ..tiny_config()
        };
        let net = config.init(&device).unwrap().map(&mut Shift);
        let notes: serde_json::Map<_, _> = [("k".to_owned(), 1.into())].into_iter().collect();
        let sync = weights::to_bytes(&net, notes.clone()).unwrap();
        let asynchronous = ready(weights::to_bytes_async(&net, notes)).unwrap();
        assert_eq!(sync.len(), asynchronous.len(), "{bn:?}");
        assert!(sync == asynchronous, "{bn:?}: the exports differ");
    }
}

#[test]
fn ground_truth_scores_give_the_exact_pose_through_sinkhorn_and_hard_selection() {
    // Scores that are large on the GT assignment: Sinkhorn then hard selection keeps exactly
    // those pairs, and Kabsch recovers the pose.
    let source = points(24, 0.2);
    let pose = crate::transform::RigidTransform::new(
        glam::Mat3::from_rotation_y(2.8) * glam::Mat3::from_rotation_x(-1.1),
        Vec3::new(0.2, -0.4, 0.1),
    );
    let perm: Vec<usize> = (0..16).map(|j| (j * 7 + 3) % 24).collect();
    let target: Vec<Vec3> = perm.iter().map(|&i| pose.apply_point(source[i])).collect();
    let (n, m) = (source.len(), target.len());
    let mut s = vec![-5.0f32; n * m];
    for (j, &i) in perm.iter().enumerate() {
        s[i * m + j] = 5.0;
    }
    let device = cpu();
    let scores = Tensor::<3>::from_data(TensorData::new(s, [1, n, m]), &device);
    let log_p = sinkhorn::log_sinkhorn(scores, &SinkhornConfig::default());
    let values: Vec<f32> = log_p.exp().into_data().try_to_vec().unwrap();
    let p = select::MatchProbabilities {
        values,
        n,
        m,
        has_bin: true,
    };
    let matches = select::hard_select(&p, 0.02);
    assert_eq!(matches.len(), m);
    for mt in &matches {
        assert_eq!(perm[mt.target], mt.source);
    }
    let est = select::pose_from_matches(&source, &target, &matches).unwrap();
    let (dr, dt) = est.difference(&pose);
    assert!(dr < 1e-2 && dt < 1e-5, "{dr} {dt}");
}

/// Slow (run with `--release -- --ignored`): the small network at full size (1024 / 768
/// points) overfits one rendered pair well below the loss of an uninformative map.
#[test]
#[ignore]
fn the_small_network_overfits_one_full_size_pair() {
    let device = cpu().autodiff();
    device.seed(1);
    let mut generator = PairGenerator::new(
        Corpus::procedural(),
        PairConfig {
            seed: 5,
            ..PairConfig::default()
        },
    )
    .unwrap();
    let batch = generator.next_batch(1).unwrap();
    let (input, labels) = crate::train::batch_tensors(&batch, &BpnetConfig::small(), &device);
    let mut net = BpnetConfig::small().init(&device).unwrap();
    let mut optim = AdamConfig::new().init();
    let mut losses = Vec::new();
    let steps: usize = std::env::var("REALREG_OVERFIT_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(40);
    for _ in 0..steps {
        let loss = loss::nll_loss(net.forward(input.clone()), labels.clone());
        losses.push(loss.clone().into_scalar::<f32>());
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(1e-3, net, grads);
    }
    eprintln!("losses {losses:?}");
    assert!(*losses.last().unwrap() < 0.6 * losses[0], "{losses:?}");
}
