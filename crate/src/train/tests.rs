//! Trainer tests: the asynchronous step equals the synchronous one, and a checkpoint resumes
//! the run exactly where it stopped (weights and Adam state).

use glam::Vec3;

use super::*;
use crate::mesh::Mesh;
use crate::net::fixture::{ready, tiny_config};
use crate::net::{cpu, weights};
use crate::synth::{PairConfig, PairGenerator};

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
    let mut v = Collect(Vec::new());
    t.inference_net().visit(&mut v);
    v.0
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn the_asynchronous_step_equals_the_synchronous_one() {
    let (mut a, mut b) = twins();
    let start = params(&a);
    assert_eq!(max_diff(&start, &params(&b)), 0.0);
    let (mut da, mut db) = (pairs(3), pairs(3));
    for _ in 0..2 {
        let (ba, bb) = (da.next_batch(2).unwrap(), db.next_batch(2).unwrap());
        let sa = a.step_on(&ba).unwrap();
        let sb = ready(b.step_on_async(&bb)).unwrap();
        assert_eq!(sa, sb);
    }
    assert_eq!(a.iteration, 2);
    assert!(
        max_diff(&start, &params(&a)) > 0.0,
        "the steps changed the weights"
    );
    assert_eq!(
        max_diff(&params(&a), &params(&b)),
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
        max_diff(&params(&resumed), &before),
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
        max_diff(&after, &before) > 0.0,
        "the step changed the weights"
    );
    let worst = max_diff(&after, &params(&resumed));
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
        max_diff(&params(&fresh_twin), &after) > 1e-6,
        "a fresh optimiser steps differently (so the resumed state mattered)"
    );
    // A corrupted optimiser state is an error naming the file, not a fresh optimiser.
    std::fs::write(dir.join("optim.bpk"), b"broken").unwrap();
    let err = Checkpoint::resume(&dir, &cpu())
        .err()
        .expect("broken state must fail");
    assert!(err.to_string().contains("optim.bpk"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

struct Collect(Vec<f32>);
impl burn::module::ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        self.0
            .extend(param.val().into_data().try_to_vec::<f32>().unwrap());
    }
}
