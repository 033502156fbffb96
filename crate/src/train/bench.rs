//! Training throughput (`realreg bench train`): full steps — forward, NLL, backward, Adam —
//! on rendered pairs of the training split, timed by phase. Pairs are made before timing
//! (pair generation runs beside training in a real run and is reported there as `data_s`).

use std::path::Path;
use std::time::Instant;

use burn::optim::GradientsParams;
use serde::Serialize;

use super::{OptimConfig, TrainError, Trainer};
use crate::net::BpnetConfig;
use crate::synth::{Corpus, PairConfig, PairGenerator};

/// Medians over the timed steps, milliseconds.
#[derive(Clone, Debug, Serialize)]
pub struct TrainBench {
    pub pairs_per_s: f64,
    pub step_ms: f64,
    /// Host inputs (k-NN graphs, invariant edge features) and the forward pass with the loss.
    /// The phases are timed with one worker only (`null` with several, whose phases
    /// overlap on their threads).
    pub forward_ms: Option<f64>,
    pub backward_ms: Option<f64>,
    pub optimizer_ms: Option<f64>,
    /// Rendering and labelling one batch (not part of `step_ms`).
    pub data_ms_per_batch: f64,
    pub points: [usize; 2],
    pub batch: usize,
    /// [`OptimConfig::workers`].
    pub workers: usize,
    pub steps: usize,
    pub loss_first: f32,
    pub params: usize,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied()
}

/// Times `steps` training steps (after one warm-up) of a fresh `net` on batches of
/// `optim.batch` rendered pairs of `data_dir`'s `train` split.
pub fn bench_train(
    net: &BpnetConfig,
    pair: &PairConfig,
    optim: OptimConfig,
    data_dir: &Path,
    steps: usize,
    device: &burn::tensor::Device,
) -> Result<TrainBench, TrainError> {
    let corpus =
        Corpus::from_split(data_dir, "train").map_err(|e| TrainError::Config(e.to_string()))?;
    let mut data = PairGenerator::new(corpus, *pair)?;
    let steps = steps.max(1);
    let t0 = Instant::now();
    let batches = (0..=steps)
        .map(|_| data.next_batch(optim.batch))
        .collect::<Result<Vec<_>, _>>()?;
    let data_ms = t0.elapsed().as_secs_f64() * 1e3 / batches.len() as f64;
    let device = device.clone();
    device.seed(0);
    let mut trainer = Trainer::new(net, optim, &device)?;
    let params = burn::module::Module::num_params(&trainer.net);
    let (mut fwd, mut bwd, mut opt, mut total) = (vec![], vec![], vec![], vec![]);
    let mut loss_first = f32::NAN;
    if optim.workers > 1 {
        for (i, batch) in batches.iter().enumerate() {
            let t = Instant::now();
            let s = trainer.step_on(batch)?;
            trainer.net.sync();
            if i == 0 {
                loss_first = s.loss;
            } else {
                total.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
    } else {
        for (i, batch) in batches.iter().enumerate() {
            let t = Instant::now();
            let loss = super::loss_of(&trainer.net, &optim, batch, &trainer.device);
            let value: f32 = loss.clone().into_scalar();
            let t_fwd = t.elapsed().as_secs_f64();
            if !value.is_finite() {
                return Err(TrainError::NonFinite(value, i));
            }
            let grads = GradientsParams::from_grads(loss.backward(), &trainer.net);
            let t_bwd = t.elapsed().as_secs_f64();
            trainer.net = trainer
                .optim
                .step(optim.learning_rate, trainer.net.clone(), grads);
            // The step is lazy on no device here, but read one parameter to be sure it ran.
            trainer.net.sync();
            let t_all = t.elapsed().as_secs_f64();
            if i == 0 {
                loss_first = value;
                continue;
            }
            fwd.push(t_fwd * 1e3);
            bwd.push((t_bwd - t_fwd) * 1e3);
            opt.push((t_all - t_bwd) * 1e3);
            total.push(t_all * 1e3);
        }
    }
    let step_ms = median(total).unwrap_or(f64::NAN);
    Ok(TrainBench {
        pairs_per_s: optim.batch as f64 / (step_ms / 1e3),
        step_ms,
        forward_ms: median(fwd),
        backward_ms: median(bwd),
        optimizer_ms: median(opt),
        workers: optim.workers,
        data_ms_per_batch: data_ms,
        points: [pair.num_source, pair.num_target],
        batch: optim.batch,
        steps,
        loss_first,
        params,
    })
}
