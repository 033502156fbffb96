//! Fine-tuning in the browser: synthetic pairs rendered from the user's own mesh
//! ([`crate::synth::PairGenerator`]) and optimiser steps of [`crate::train::Trainer`] on the
//! registrar's device, one step per call so the JS side reports progress and can abort
//! between steps.
//!
//! The steps run on the registrar's device. On WebGPU every readback is awaited (a
//! synchronous one traps in wasm): the loss in [`TrainJob::step_async`], the parameters in
//! [`TrainJob::finish_async`].

use std::rc::Rc;

use wasm_bindgen::JsValue;

use super::convert::Obj;
use super::engine::{Backend, Engine};
use super::error::{Code, WebError, WebResult};
use super::options::TrainOpts;
use crate::mesh::Mesh;
use crate::net::{BpnetConfig, weights};
use crate::synth::{PairConfig, PairGenerator};
use crate::train::{OptimConfig, TrainError, Trainer};

pub struct TrainJob {
    engine: Rc<Engine>,
    trainer: Trainer,
    pairs: PairGenerator<Mesh>,
    iters: usize,
    losses: Vec<f32>,
    started_from: String,
}

fn train_error(e: TrainError) -> WebError {
    let code = match &e {
        TrainError::Config(_) => Code::InvalidInput,
        _ => Code::TrainingFailed,
    };
    WebError::new(code, format!("fine-tuning: {e}"))
}

/// The most pairs per fine-tuning step: batch × points bounds the memory of a step (at 64
/// pairs of the bundled 256 points, DGCNN's largest activation is about 84 MB).
pub const MAX_BATCH: usize = 64;

/// The trainer's options, each error naming the option (as JS spells it) and its value.
fn check_options(o: &TrainOpts) -> WebResult<()> {
    if o.iters == 0 {
        return Err(WebError::invalid("iters must be at least 1 (found 0)"));
    }
    if !(1..=MAX_BATCH).contains(&o.batch) {
        return Err(WebError::invalid(format!(
            "batch must be 1 to {MAX_BATCH} (found {})",
            o.batch
        )));
    }
    if !(o.learning_rate.is_finite() && o.learning_rate > 0.0) {
        return Err(WebError::invalid(format!(
            "learningRate must be a finite number above 0 (found {})",
            o.learning_rate
        )));
    }
    if !(o.weight_decay.is_finite() && o.weight_decay >= 0.0) {
        return Err(WebError::invalid(format!(
            "weightDecay must be a finite number, 0 or above (found {})",
            o.weight_decay
        )));
    }
    let max = super::geometry::MAX_SURFACE_SAMPLES;
    if let Some(n) = o.surface_samples.filter(|n| !(1..=max).contains(n)) {
        return Err(WebError::invalid(format!(
            "surfaceSamples must be 1 to {max} (found {n})"
        )));
    }
    Ok(())
}

/// The device the steps run on (see the module docs).
fn train_device(engine: &Engine) -> burn::tensor::Device {
    engine.device.clone()
}

impl TrainJob {
    pub fn new(engine: Rc<Engine>, mesh: Mesh, o: TrainOpts) -> WebResult<TrainJob> {
        check_options(&o)?;
        if mesh.triangles.is_empty() {
            return Err(WebError::invalid(
                "fine-tuning renders the mesh: it needs triangles (a point cloud cannot be rendered)",
            ));
        }
        // The weights file it starts from; none from scratch.
        let start = match (o.from_scratch, engine.weights_bytes()) {
            (true, _) => None,
            (false, Some(bytes)) => Some(bytes),
            (false, None) => {
                return Err(WebError::invalid(
                    "this registrar has no weights to fine-tune (it was created with weights: \
                     null): load weights first (loadWeights), or pass fromScratch: true to \
                     train a new small network",
                ));
            }
        };
        let d = PairConfig::default();
        // The pairs the loaded network was trained on (its input section), so fine-tuning
        // continues its recipe: point counts, voxel, and the label distance scaled with it.
        let input = engine.net().map(|n| n.config().input).unwrap_or_default();
        let pairs_config = PairConfig {
            num_source: o.num_source.unwrap_or(input.num_source),
            num_target: o.num_target.unwrap_or(input.num_target),
            voxel_size: input.voxel_size,
            match_threshold: d.match_threshold * input.voxel_size / d.voxel_size,
            surface_samples: o.surface_samples.unwrap_or(d.surface_samples),
            seed: o.seed,
            ..d
        };
        let pairs = PairGenerator::new(mesh, pairs_config)
            .map_err(|e| WebError::invalid(format!("fine-tuning data: {e}")))?;
        let optim = OptimConfig {
            batch: o.batch,
            learning_rate: o.learning_rate,
            weight_decay: o.weight_decay,
            match_weight: 1.0,
            workers: 1,
            loss: crate::train::Loss::Nll,
        };
        let device = train_device(&engine).autodiff();
        if let Some(net) = engine.net().filter(|_| !o.from_scratch) {
            let head = match (&net.config().prnet, &net.config().idam) {
                (Some(_), _) => Some("PRNet"),
                (_, Some(_)) => Some("IDAM"),
                _ => None,
            };
            if let Some(head) = head {
                return Err(WebError::invalid(format!(
                    "fine-tuning trains BPNet (and DCP) weights with the NLL loss; the loaded \
                     weights have {head}'s head: load BPNet weights, or pass fromScratch: true"
                )));
            }
        }
        let (trainer, started_from) = match start {
            Some(bytes) => {
                // Loaded onto the autodiff device from the file (as a checkpoint resumes), so
                // the parameters are tracked leaves.
                let (net, header) = weights::from_bytes(&bytes, None, &device)
                    .map_err(super::error::weights_error)?;
                (
                    Trainer::from_net(net, optim, device).map_err(train_error)?,
                    format!(
                        "loaded weights ({}, crc32 {:08x})",
                        header.preset, header.crc32
                    ),
                )
            }
            None => (
                Trainer::new(&BpnetConfig::small(), optim, &device).map_err(train_error)?,
                "fresh small network".to_owned(),
            ),
        };
        Ok(TrainJob {
            engine,
            trainer,
            pairs,
            iters: o.iters,
            losses: Vec::new(),
            started_from,
        })
    }

    pub fn iters(&self) -> usize {
        self.iters
    }

    pub fn done(&self) -> usize {
        self.losses.len()
    }

    /// Whether the steps and the finish need their `_async` forms (on WebGPU).
    pub fn needs_async(&self) -> bool {
        self.engine.backend != Backend::Cpu
    }

    fn check_left(&self) -> WebResult<()> {
        if self.losses.len() >= self.iters {
            return Err(WebError::new(
                Code::Internal,
                "the fine-tuning has no step left",
            ));
        }
        Ok(())
    }

    fn stats(&mut self, loss: f32) -> JsValue {
        self.losses.push(loss);
        Obj::new()
            .set("iteration", self.losses.len() as f64)
            .set("iters", self.iters as f64)
            .set("loss", loss as f64)
            .done()
    }

    /// One optimiser step with a synchronous loss readback (the CPU device).
    pub fn step(&mut self) -> WebResult<JsValue> {
        self.check_left()?;
        let s = self.trainer.step(&mut self.pairs).map_err(train_error)?;
        Ok(self.stats(s.loss))
    }

    /// One optimiser step with an asynchronous loss readback (required on WebGPU). The
    /// CPU-only build steps synchronously (its readbacks complete at once), which keeps the
    /// asynchronous machinery out of the smaller artifact.
    pub async fn step_async(&mut self) -> WebResult<JsValue> {
        #[cfg(not(feature = "webgpu"))]
        return self.step();
        #[cfg(feature = "webgpu")]
        {
            self.check_left()?;
            let batch = self
                .pairs
                .next_batch(self.trainer.config.batch)
                .map_err(|e| train_error(e.into()))?;
            let s = self
                .trainer
                .step_on_async(&batch)
                .await
                .map_err(train_error)?;
            Ok(self.stats(s.loss))
        }
    }

    fn notes(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut notes = serde_json::Map::new();
        notes.insert("fine_tuned".into(), true.into());
        notes.insert("iterations".into(), self.losses.len().into());
        notes.insert("started_from".into(), self.started_from.clone().into());
        notes.insert("backend".into(), self.engine.backend.name().into());
        if let Some(l) = self.losses.last() {
            notes.insert("last_loss".into(), (*l as f64).into());
        }
        notes
    }

    /// Makes the fine-tuned network (already on the registrar's device) the registrar's,
    /// unless a parameter is not a finite number (a learning rate too large for the data):
    /// then the registrar keeps the weights it had.
    fn install(&self, net: crate::net::Bpnet, bytes: &[u8]) -> WebResult<()> {
        // Read back from the file's bytes on the CPU device, so WebGPU needs no readback.
        let (host, _) = weights::from_bytes(bytes, None, &crate::net::cpu())
            .map_err(super::error::weights_error)?;
        let values = crate::net::average::tensors(&host)
            .map_err(|e| WebError::new(Code::Internal, format!("fine-tuning: {e}")))?;
        if values.iter().flat_map(|(v, _)| v).any(|x| !x.is_finite()) {
            return Err(WebError::new(
                Code::TrainingFailed,
                "fine-tuning: the tuned weights hold values that are not finite numbers (the \
                 learning rate is too large for this data); the registrar keeps its weights",
            ));
        }
        let (header, _) = weights::read_header(bytes).map_err(super::error::weights_error)?;
        self.engine.set_net(net, header, bytes.to_vec());
        Ok(())
    }

    /// The fine-tuned weights as a weights file; the registrar uses them from now on.
    pub fn finish(&mut self) -> WebResult<Vec<u8>> {
        let net = self.trainer.inference_net();
        let bytes = weights::to_bytes(&net, self.notes()).map_err(super::error::weights_error)?;
        self.install(net, &bytes)?;
        Ok(bytes)
    }

    /// [`TrainJob::finish`] with asynchronous parameter readbacks (required on WebGPU; the
    /// CPU-only build finishes synchronously, as in [`TrainJob::step_async`]).
    pub async fn finish_async(&mut self) -> WebResult<Vec<u8>> {
        #[cfg(not(feature = "webgpu"))]
        return self.finish();
        #[cfg(feature = "webgpu")]
        {
            let net = self.trainer.inference_net();
            let bytes = weights::to_bytes_async(&net, self.notes())
                .await
                .map_err(super::error::weights_error)?;
            self.install(net, &bytes)?;
            Ok(bytes)
        }
    }

    pub fn losses(&self) -> Vec<f32> {
        self.losses.clone()
    }
}
