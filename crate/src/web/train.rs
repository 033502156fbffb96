//! Fine-tuning in the browser: synthetic pairs rendered from the user's own mesh
//! ([`crate::synth::PairGenerator`]) and optimiser steps of [`crate::train::Trainer`] on the
//! registrar's device, one step per call so the JS side reports progress and can abort
//! between steps.
//!
//! On a WebGPU registrar the steps run on burn's CPU device for now: a training step on
//! burn-wgpu in the browser reaches a synchronous readback inside burn (backward/optimiser;
//! the panic "Failed to read tensor data synchronously"), which traps in wasm. The fine-tuned
//! weights are then loaded onto the WebGPU device. [`TrainJob::step_async`] is kept for the
//! day the whole step can be awaited.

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

/// The device the steps run on (see the module docs).
fn train_device(_engine: &Engine) -> burn::tensor::Device {
    crate::net::cpu()
}

impl TrainJob {
    pub fn new(engine: Rc<Engine>, mesh: Mesh, o: TrainOpts) -> WebResult<TrainJob> {
        if o.iters == 0 || o.batch == 0 {
            return Err(WebError::invalid("iters and batch must be at least 1"));
        }
        if mesh.triangles.is_empty() {
            return Err(WebError::invalid(
                "fine-tuning renders the mesh: it needs triangles (a point cloud cannot be rendered)",
            ));
        }
        let d = PairConfig::default();
        let pairs_config = PairConfig {
            num_source: o.num_source.unwrap_or(d.num_source),
            num_target: o.num_target.unwrap_or(d.num_target),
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
        };
        let device = train_device(&engine).autodiff();
        let (trainer, started_from) = match engine.weights_bytes() {
            Some(bytes) if !o.from_scratch => {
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
            _ => (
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

    /// Whether the steps need [`TrainJob::step_async`] (never, while training runs on the CPU
    /// device; see the module docs).
    pub fn needs_async(&self) -> bool {
        false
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

    /// One optimiser step with an asynchronous loss readback (any device).
    pub async fn step_async(&mut self) -> WebResult<JsValue> {
        use burn::optim::GradientsParams;
        self.check_left()?;
        let t = &mut self.trainer;
        let batch = self
            .pairs
            .next_batch(t.config.batch)
            .map_err(|e| train_error(e.into()))?;
        let (input, labels) = crate::train::batch_tensors(&batch, t.net.config().k, &t.device);
        let loss = crate::train::batch_loss(&t.net, input, labels);
        let data = loss
            .clone()
            .into_data_async()
            .await
            .map_err(|e| WebError::new(Code::Internal, format!("loss readback: {e:?}")))?;
        let value = data
            .try_to_vec::<f32>()
            .ok()
            .and_then(|v| v.first().copied())
            .ok_or_else(|| WebError::new(Code::Internal, "loss readback: no value"))?;
        if !value.is_finite() {
            return Err(train_error(TrainError::NonFinite(value, t.iteration)));
        }
        let grads = GradientsParams::from_grads(loss.backward(), &t.net);
        let stand_in = t.net.clone();
        let net = std::mem::replace(&mut t.net, stand_in);
        t.net = t.optim.step(t.config.learning_rate, net, grads);
        t.iteration += 1;
        Ok(self.stats(value))
    }

    /// The fine-tuned weights as a weights file; the registrar uses them from now on.
    pub fn finish(&mut self) -> WebResult<Vec<u8>> {
        let net = self.trainer.inference_net();
        let mut notes = serde_json::Map::new();
        notes.insert("fine_tuned".into(), true.into());
        notes.insert("iterations".into(), self.losses.len().into());
        notes.insert("started_from".into(), self.started_from.clone().into());
        notes.insert("backend".into(), self.engine.backend.name().into());
        if let Some(l) = self.losses.last() {
            notes.insert("last_loss".into(), (*l as f64).into());
        }
        notes.insert("trained_on".into(), "cpu".into());
        let bytes = weights::to_bytes(&net, notes).map_err(super::error::weights_error)?;
        if self.engine.backend == Backend::Cpu {
            let (header, _) = weights::read_header(&bytes).map_err(super::error::weights_error)?;
            self.engine.set_net(net, header, bytes.clone());
        } else {
            // Onto the registrar's (WebGPU) device.
            self.engine.load_weights(&bytes)?;
        }
        Ok(bytes)
    }

    pub fn losses(&self) -> Vec<f32> {
        self.losses.clone()
    }
}
