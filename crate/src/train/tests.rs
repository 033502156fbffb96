//! Trainer tests: the asynchronous step equals the synchronous one, and a checkpoint resumes
//! the run exactly where it stopped (weights and Adam state).

use glam::Vec3;

use super::*;
use crate::mesh::Mesh;
use crate::net::test_support::{max_abs_diff, ready, tiny_config};
use crate::net::{cpu, weights};
use crate::synth::{PairConfig, PairGenerator};
use run::RunConfig;

fn pairs(seed: u64) -> PairGenerator<Mesh> {
    let cfg = PairConfig {
        num_source: 48,
        num_target: 32,
        min_target_points: 32,
        surface_samples: 512,
        seed,
        ..Default::default()
    };
    PairGenerator::new(Mesh::cuboid(Vec3::new(1.0, 0.6, 0.3)), cfg).unwrap()
}

const OPTIM: OptimConfig = OptimConfig {
    batch: 2,
    learning_rate: 1e-3,
    weight_decay: 1e-4,
    match_weight: 1.0,
    workers: 1,
    loss: Loss::Nll,
};

/// Two trainers with the same fresh weights (the second loaded from the first's file, as a
/// checkpoint resumes) and fresh optimisers.
fn twins() -> (Trainer, Trainer) {
    let a = Trainer::new(&tiny_config(), OPTIM, &cpu()).unwrap();
    let bytes = weights::to_bytes(&a.inference_net(), Default::default()).unwrap();
    let device = cpu().autodiff();
    let net = weights::from_bytes(&bytes, None, &device).unwrap().0;
    (a, Trainer::from_net(net, OPTIM, device).unwrap())
}

/// Every float parameter value (running statistics included), in module order.
fn params(t: &Trainer) -> Vec<f32> {
    params_of(&t.inference_net())
}

#[test]
fn data_parallel_steps_equal_the_same_parts_one_after_the_other() {
    let workers = OptimConfig {
        batch: 4,
        workers: 2,
        ..OPTIM
    };
    let (mut a, mut b) = twins();
    (a.config, b.config) = (workers, workers);
    let (mut da, mut db) = (pairs(5), pairs(5));
    for _ in 0..2 {
        let (ba, bb) = (da.next_batch(4).unwrap(), db.next_batch(4).unwrap());
        let sa = a.step_on(&ba).unwrap();
        let sb = b.step_parts(&bb, false).unwrap();
        assert_eq!(sa, sb, "threads do not change the step");
    }
    assert_eq!(max_abs_diff(&params(&a), &params(&b)), 0.0);

    // The loss is the share-weighted sum of the parts' losses: here the mean of two halves,
    // each measured alone by a one-worker trainer with the same weights.
    let (mut c, _) = twins();
    let mut d = pairs(9);
    let batch = d.next_batch(4).unwrap();
    let halves: Vec<f32> = batch
        .split(2)
        .iter()
        .map(|h| c.loss_on(h).into_scalar())
        .collect();
    c.config = workers;
    let s = c.step_on(&batch).unwrap();
    let mean = (halves[0] + halves[1]) / 2.0;
    assert!(
        (s.loss - mean).abs() < 1e-5 * mean.abs(),
        "{} vs {mean}",
        s.loss
    );
}

#[test]
fn dcp_style_pose_mse_training_fits_one_batch() {
    // DCP's head: row softmax, soft correspondences, differentiable Procrustes, MSE on (R, t).
    let mut net = tiny_config();
    net.matcher = crate::net::Matcher::Softmax;
    let optim = OptimConfig {
        loss: Loss::PoseMse,
        learning_rate: 3e-3,
        ..OPTIM
    };
    let mut t = Trainer::new(&net, optim, &cpu()).unwrap();
    let batch = pairs(4).next_batch(2).unwrap();
    let first = t.step_on(&batch).unwrap().loss;
    let mut last = first;
    for _ in 0..60 {
        last = t.step_on(&batch).unwrap().loss;
    }
    assert!(first.is_finite() && last.is_finite());
    assert!(last < 0.5 * first, "pose MSE {first} → {last}");
}

#[test]
fn prnet_training_fits_one_batch_and_needs_its_head() {
    // PRNet's head: keypoints, hard Gumbel matching, 3 iterations, its discounted loss.
    let net = crate::net::test_support::tiny_prnet();
    let optim = OptimConfig {
        loss: Loss::Prnet,
        learning_rate: 1e-3,
        ..OPTIM
    };
    let mut t = Trainer::seeded(&net, optim, &cpu(), 1).unwrap();
    let batch = pairs(4).next_batch(2).unwrap();
    // Hard matching makes single steps noisy: the means of the first 5 and the last 10 of
    // 150 steps.
    let losses: Vec<f32> = (0..150).map(|_| t.step_on(&batch).unwrap().loss).collect();
    let mean = |l: &[f32]| l.iter().sum::<f32>() / l.len() as f32;
    let (first, last) = (mean(&losses[..5]), mean(&losses[140..]));
    assert!(losses.iter().all(|l| l.is_finite()), "{losses:?}");
    assert!(last < 0.6 * first, "PRNet loss {first} → {last}");
    // The loss and the head go together.
    let e = Trainer::new(&tiny_config(), optim, &cpu()).err().unwrap();
    assert!(e.to_string().contains("PRNet's head"), "{e}");
    let e = Trainer::new(&net, OPTIM, &cpu()).err().unwrap();
    assert!(e.to_string().contains("PRNet's head"), "{e}");
}

#[test]
fn idam_training_fits_one_batch_and_needs_its_head() {
    // IDAM's head on both embeddings: sampled kept points, similarity convolutions, its loss.
    use crate::net::idam::IdamEmbedding;
    for embedding in [
        IdamEmbedding::Gnn,
        IdamEmbedding::Dgcnn,
        IdamEmbedding::Fpfh,
    ] {
        let net = crate::net::test_support::tiny_idam(embedding);
        let optim = OptimConfig {
            loss: Loss::Idam,
            learning_rate: 3e-3,
            ..OPTIM
        };
        let mut t = Trainer::seeded(&net, optim, &cpu(), 1).unwrap();
        let batch = pairs(4).next_batch(2).unwrap();
        let losses: Vec<f32> = (0..80).map(|_| t.step_on(&batch).unwrap().loss).collect();
        let mean = |l: &[f32]| l.iter().sum::<f32>() / l.len() as f32;
        let (first, last) = (mean(&losses[..5]), mean(&losses[70..]));
        assert!(losses.iter().all(|l| l.is_finite()), "{losses:?}");
        assert!(
            last < 0.6 * first,
            "IDAM ({embedding:?}) loss {first} → {last}"
        );
        let e = Trainer::new(&tiny_config(), optim, &cpu()).err().unwrap();
        assert!(e.to_string().contains("IDAM's head"), "{e}");
        let e = Trainer::new(&net, OPTIM, &cpu()).err().unwrap();
        assert!(e.to_string().contains("IDAM's head"), "{e}");
    }
}

#[test]
fn the_asynchronous_step_equals_the_synchronous_one() {
    let (mut a, mut b) = twins();
    let start = params(&a);
    assert_eq!(max_abs_diff(&start, &params(&b)), 0.0);
    let (mut da, mut db) = (pairs(3), pairs(3));
    for _ in 0..2 {
        let (ba, bb) = (da.next_batch(2).unwrap(), db.next_batch(2).unwrap());
        let sa = a.step_on(&ba).unwrap();
        let sb = ready(b.step_on_async(&bb)).unwrap();
        assert_eq!(sa, sb);
    }
    assert_eq!(a.iteration, 2);
    assert!(
        max_abs_diff(&start, &params(&a)) > 0.0,
        "the steps changed the weights"
    );
    assert_eq!(
        max_abs_diff(&params(&a), &params(&b)),
        0.0,
        "and changed them alike"
    );
}

#[test]
fn a_checkpoint_resumes_with_the_same_weights_and_optimiser_state() {
    let dir = std::env::temp_dir().join(format!("realreg-ckpt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut data = pairs(5);
    let mut straight = Trainer::new(&tiny_config(), OPTIM, &cpu()).unwrap();
    straight.step(&mut data).unwrap();
    let before = params(&straight);
    Checkpoint::save(&dir, &straight, 1.5, Default::default()).unwrap();
    let (mut resumed, state) = Checkpoint::resume(&dir, &cpu()).unwrap();
    assert_eq!((state.iteration, state.elapsed_s), (1, 1.5));
    assert_eq!((resumed.iteration, resumed.config), (1, OPTIM));
    assert_eq!(
        max_abs_diff(&params(&resumed), &before),
        0.0,
        "the weights come back"
    );
    // The next step (Adam with its moments from the first) is the same from either; a fresh
    // optimiser would take a different one.
    let batch = data.next_batch(OPTIM.batch).unwrap();
    let s1 = straight.step_on(&batch).unwrap();
    let s2 = resumed.step_on(&batch).unwrap();
    assert_eq!(s1.iteration, 2);
    assert!(
        (s1.loss - s2.loss).abs() <= 1e-6,
        "{} vs {}",
        s1.loss,
        s2.loss
    );
    let after = params(&straight);
    assert!(
        max_abs_diff(&after, &before) > 0.0,
        "the step changed the weights"
    );
    let worst = max_abs_diff(&after, &params(&resumed));
    assert!(
        worst <= 1e-6,
        "parameters differ by {worst} after the resumed step"
    );
    let mut fresh_twin = Checkpoint::resume(&dir, &cpu()).unwrap().0;
    fresh_twin.optim = burn::optim::AdamConfig::new()
        .with_weight_decay(Some(burn::optim::decay::WeightDecayConfig::new(1e-4)))
        .init();
    fresh_twin.step_on(&batch).unwrap();
    assert!(
        max_abs_diff(&params(&fresh_twin), &after) > 1e-6,
        "a fresh optimiser steps differently (so the resumed state mattered)"
    );
    // A corrupted optimiser state is an error naming the file, not a fresh optimiser.
    let optim = Checkpoint::read(&dir).unwrap().unwrap().optim_path(&dir);
    std::fs::write(&optim, b"broken").unwrap();
    let err = Checkpoint::resume(&dir, &cpu())
        .err()
        .expect("broken state must fail");
    let name = optim.file_name().unwrap().to_string_lossy().into_owned();
    assert!(err.to_string().contains(&name), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_save_interrupted_before_its_state_file_leaves_the_previous_checkpoint_whole() {
    let dir = std::env::temp_dir().join(format!("realreg-ckpt-gen-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut data = pairs(6);
    let mut t = Trainer::new(&tiny_config(), OPTIM, &cpu()).unwrap();
    t.step(&mut data).unwrap();
    Checkpoint::save(&dir, &t, 1.0, Default::default()).unwrap();
    let first = params(&t);
    t.step(&mut data).unwrap();
    Checkpoint::save(&dir, &t, 2.0, Default::default()).unwrap();
    let names = |dir: &std::path::Path| {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(
        names(&dir),
        ["optim-2.bpk", "state.json", "weights-2.rrw"],
        "the older generation is gone once the new state names the new files"
    );
    // A process killed after writing generation 3's files but before its state.json: the
    // checkpoint is still generation 2, complete.
    t.step(&mut data).unwrap();
    let at_two = Checkpoint::read(&dir).unwrap().unwrap();
    std::fs::copy(at_two.weights_path(&dir), dir.join("weights-3.rrw")).unwrap();
    std::fs::write(dir.join("optim-3.bpk"), b"half written").unwrap();
    let (resumed, state) = Checkpoint::resume(&dir, &cpu()).unwrap();
    assert_eq!((state.iteration, resumed.iteration), (2, 2));
    // Killed after state.json's temporary file but before its rename: the same.
    std::fs::write(dir.join("state.tmp"), b"{\"iteration\": 3").unwrap();
    assert_eq!(Checkpoint::read(&dir).unwrap().unwrap().iteration, 2);
    assert!(max_abs_diff(&params(&resumed), &first) > 0.0);
    // A checkpoint of the earlier layout (unnumbered files, no generation) still resumes.
    let legacy = dir.join("legacy");
    std::fs::create_dir_all(&legacy).unwrap();
    std::fs::copy(at_two.weights_path(&dir), legacy.join("weights.rrw")).unwrap();
    std::fs::copy(at_two.optim_path(&dir), legacy.join("optim.bpk")).unwrap();
    let mut old = serde_json::to_value(&at_two).unwrap();
    old.as_object_mut().unwrap().remove("generation");
    std::fs::write(legacy.join("state.json"), old.to_string()).unwrap();
    let (back, _) = Checkpoint::resume(&legacy, &cpu()).unwrap();
    assert_eq!(max_abs_diff(&params(&back), &params(&resumed)), 0.0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A tiny run on procedural meshes (no data files), `iterations` in total.
fn tiny_run(
    out: &std::path::Path,
    iterations: usize,
    edges: crate::net::EdgeFeatures,
) -> RunConfig {
    let mut net = tiny_config();
    net.edge_features = edges;
    net.input = crate::net::InputConfig {
        num_source: 48,
        num_target: 32,
        voxel_size: 0.1,
    };
    let mut cfg = RunConfig::new(out.to_path_buf(), std::path::PathBuf::from("."));
    cfg.net = net;
    cfg.optim = OPTIM;
    cfg.iterations = iterations;
    cfg.pair = PairConfig {
        num_source: 48,
        num_target: 32,
        min_target_points: 16,
        surface_samples: 512,
        voxel_size: 0.1,
        ..Default::default()
    };
    cfg.train_split = "procedural".into();
    cfg.val_split = "procedural".into();
    cfg.val_pairs = 2;
    cfg.validate_every = 1000;
    cfg.checkpoint_every = 5;
    cfg.log_every = 1;
    cfg.seed = 7;
    cfg
}

fn step_losses(out: &std::path::Path) -> Vec<(u64, f64)> {
    std::fs::read_to_string(out.join("log.jsonl"))
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v["kind"] == "step")
        .map(|v| {
            (
                v["iteration"].as_u64().unwrap(),
                v["loss"].as_f64().unwrap(),
            )
        })
        .collect()
}

#[test]
fn twenty_iterations_stopped_and_resumed_for_twenty_equal_forty_straight() {
    for edges in [
        crate::net::EdgeFeatures::Xyz,
        crate::net::EdgeFeatures::Invariant,
    ] {
        let base =
            std::env::temp_dir().join(format!("realreg-resume-{}-{edges:?}", std::process::id()));
        let (a, b) = (base.join("straight"), base.join("resumed"));
        let _ = std::fs::remove_dir_all(&base);
        // Both runs start from one weights file: fresh weights come from the device's
        // random stream, which the tests running beside this one draw from too.
        std::fs::create_dir_all(&base).unwrap();
        let init = base.join("init.rrw");
        let cfg = tiny_run(&a, 40, edges);
        let net = cfg.net.init(&cpu()).unwrap();
        std::fs::write(&init, weights::to_bytes(&net, Default::default()).unwrap()).unwrap();
        let from = |out: &std::path::Path, iterations| RunConfig {
            init: Some(init.clone()),
            ..tiny_run(out, iterations, edges)
        };
        run::run(&from(&a, 40), &mut |_| {}).unwrap();
        run::run(&from(&b, 20), &mut |_| {}).unwrap();
        run::run(&from(&b, 40), &mut |_| {}).unwrap();
        let (la, lb) = (step_losses(&a), step_losses(&b));
        assert_eq!(la.len(), 40);
        assert_eq!(
            lb.len(),
            40,
            "the resumed run logs iterations 21..40 after 1..20"
        );
        for ((ia, x), (ib, y)) in la.iter().zip(&lb) {
            assert_eq!(ia, ib);
            assert!(
                (x - y).abs() <= 1e-5 * x.abs().max(1.0),
                "iteration {ia}: {x} vs {y}"
            );
        }
        assert!(
            la[39].1 < la[0].1,
            "the loss went down: {:?}",
            (la[0], la[39])
        );
        let wa = std::fs::read(a.join("weights.rrw")).unwrap();
        let wb = std::fs::read(b.join("weights.rrw")).unwrap();
        let (na, _) = weights::from_bytes(&wa, None, &cpu()).unwrap();
        let (nb, _) = weights::from_bytes(&wb, None, &cpu()).unwrap();
        let (pa, pb) = (params_of(&na), params_of(&nb));
        assert!(
            max_abs_diff(&pa, &pb) <= 1e-5,
            "final weights differ by {}",
            max_abs_diff(&pa, &pb)
        );
        let _ = std::fs::remove_dir_all(&base);
    }
}

/// Every float value of `net`, in module order.
fn params_of(net: &crate::net::Bpnet) -> Vec<f32> {
    let tensors = crate::net::average::tensors(net).unwrap();
    tensors.into_iter().flat_map(|(values, _)| values).collect()
}

#[test]
fn resuming_with_other_network_settings_names_the_checkpoints_flags_and_keeps_the_run() {
    let out = std::env::temp_dir().join(format!("realreg-mismatch-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    run::run(
        &tiny_run(&out, 5, crate::net::EdgeFeatures::Chiral),
        &mut |_| {},
    )
    .unwrap();
    let before = (
        std::fs::read(out.join("log.jsonl")).unwrap(),
        std::fs::read(out.join("checkpoint/state.json")).unwrap(),
    );
    let err = run::run(
        &tiny_run(&out, 10, crate::net::EdgeFeatures::Invariant),
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("`--edge-features chiral --points 48,32 --voxel 0.1`")
            && err.contains("asks for `--edge-features invariant"),
        "{err}"
    );
    let after = (
        std::fs::read(out.join("log.jsonl")).unwrap(),
        std::fs::read(out.join("checkpoint/state.json")).unwrap(),
    );
    assert!(before == after, "a refused resume changed the run's files");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_training_corpus_with_a_held_out_mesh_is_refused_before_anything_is_written() {
    let root = std::env::temp_dir().join(format!("realreg-held-out-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(root.join("meshes/kit")).unwrap();
    let tetra = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    for name in ["a.obj", "b.obj"] {
        std::fs::write(root.join("meshes/kit").join(name), tetra).unwrap();
    }
    std::fs::write(
        root.join("meshes/split.json"),
        r#"{"train": ["kit/a.obj"], "test_unseen_categories": ["kit/b.obj"]}"#,
    )
    .unwrap();
    let out = root.join("run");
    let mut cfg = tiny_run(&out, 2, crate::net::EdgeFeatures::Invariant);
    cfg.data_dir = root.clone();
    // The held-out file named through another path (`..`) is still found.
    let other = root.join("meshes/kit/../kit/b.obj");
    cfg.train_split = format!("split:train,file:{}", other.display());
    let err = run::run(&cfg, &mut |_| {}).unwrap_err().to_string();
    assert!(
        err.contains("held-out split \"test_unseen_categories\"") && err.contains("b.obj"),
        "{err}"
    );
    assert!(!out.exists(), "a refused run wrote {}", out.display());
    // A BOP dataset's object models (their folder holds models_info.json) are refused too.
    std::fs::create_dir_all(root.join("bop/models")).unwrap();
    std::fs::write(root.join("bop/models/obj_000001.obj"), tetra).unwrap();
    std::fs::write(root.join("bop/models/models_info.json"), "{}").unwrap();
    cfg.train_split = format!("split:train,dir:{}", root.join("bop/models").display());
    let err = run::run(&cfg, &mut |_| {}).unwrap_err().to_string();
    assert!(
        err.contains("object model of a BOP dataset") && err.contains("obj_000001.obj"),
        "{err}"
    );
    assert!(!out.exists(), "a refused run wrote {}", out.display());
    // The split's own training folder passes the check.
    cfg.train_split = "split:train/kit".into();
    let train = run::corpus(&cfg, &cfg.train_split).unwrap();
    assert_eq!(train.len(), 1);
    run::refuse_held_out(&train, &cfg).unwrap();
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn snapshots_keep_the_weights_of_every_nth_iteration_and_average() {
    let out = std::env::temp_dir().join(format!("realreg-snapshots-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let cfg = RunConfig {
        snapshot_every: Some(4),
        checkpoint_every: 3,
        ..tiny_run(&out, 10, crate::net::EdgeFeatures::Invariant)
    };
    run::run(&cfg, &mut |_| {}).unwrap();
    let mut names: Vec<String> = std::fs::read_dir(out.join("snapshots"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["weights-000004.rrw", "weights-000008.rrw"]);
    let load = |name: &str| {
        let bytes = std::fs::read(out.join("snapshots").join(name)).unwrap();
        weights::from_bytes(&bytes, None, &cpu()).unwrap().0
    };
    let (a, b) = (load(&names[0]), load(&names[1]));
    let (pa, pb) = (params_of(&a), params_of(&b));
    assert!(max_abs_diff(&pa, &pb) > 0.0, "training moved no weight");
    let mean = crate::net::average::average(&[a, b]).unwrap();
    let mid: Vec<f32> = pa.iter().zip(&pb).map(|(x, y)| 0.5 * (x + y)).collect();
    assert!(max_abs_diff(&params_of(&mean), &mid) < 1e-6);
    let _ = std::fs::remove_dir_all(&out);
}

/// The log lines of one kind in `out/log.jsonl`.
fn log_lines(out: &std::path::Path, kind: &str) -> Vec<serde_json::Value> {
    std::fs::read_to_string(out.join("log.jsonl"))
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v["kind"] == kind)
        .collect()
}

#[test]
fn changed_settings_lists_what_differs_from_the_checkpoints_run() {
    let before = serde_json::json!({"train_split": "train", "learning_rate": 1e-3, "seed": 0});
    let now = serde_json::json!({"train_split": "split:train/ycb", "learning_rate": 1e-3,
                                 "seed": 0, "occlusion": 0.5});
    let changed = run::changed_settings(before.as_object().unwrap(), now.as_object().unwrap());
    assert_eq!(
        serde_json::Value::Object(changed),
        serde_json::json!({"train_split": {"checkpoint": "train", "now": "split:train/ycb"}}),
        "a setting the checkpoint does not record (occlusion here) is not a change"
    );
}

#[test]
fn a_resume_on_another_corpus_says_so_in_the_log_and_keeps_where_the_run_started() {
    let base = std::env::temp_dir().join(format!("realreg-resume-corpus-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).unwrap();
    let edges = crate::net::EdgeFeatures::Invariant;
    let out = base.join("run");
    let init = base.join("init.rrw");
    let first = tiny_run(&out, 3, edges);
    let net = first.net.init(&cpu()).unwrap();
    std::fs::write(&init, weights::to_bytes(&net, Default::default()).unwrap()).unwrap();
    run::run(
        &RunConfig {
            init: Some(init.clone()),
            ..first
        },
        &mut |_| {},
    )
    .unwrap();
    assert!(
        log_lines(&out, "resume").is_empty(),
        "a fresh run is not a resume"
    );

    // Resumed on one procedural family, without repeating --init.
    let mut second = tiny_run(&out, 6, edges);
    second.train_split = "procedural:torus".into();
    let mut seen = Vec::new();
    run::run(&second, &mut |v| seen.push(v.clone())).unwrap();
    let resume = log_lines(&out, "resume");
    assert_eq!(resume.len(), 1);
    assert_eq!(resume[0]["iteration"], 3);
    assert_eq!(
        resume[0]["changed"],
        serde_json::json!({"train_split": {"checkpoint": "procedural", "now": "procedural:torus"}}),
    );
    assert!(
        seen.iter().any(|v| v["kind"] == "resume"),
        "the progress callback sees it"
    );
    let starts = log_lines(&out, "start");
    assert_eq!(starts[1]["config"]["init"], init.display().to_string());
    assert_eq!(starts[1]["config"]["train_split"], "procedural:torus");

    // A third invocation on the same corpus changes nothing.
    let mut third = tiny_run(&out, 8, edges);
    third.train_split = "procedural:torus".into();
    run::run(&third, &mut |_| {}).unwrap();
    assert_eq!(
        log_lines(&out, "resume")[1]["changed"],
        serde_json::json!({})
    );
    let _ = std::fs::remove_dir_all(&base);
}
