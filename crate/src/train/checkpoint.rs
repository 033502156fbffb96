//! Checkpoints: the weights file, Adam's state and the loop state, written so that an
//! interrupted save leaves the previous checkpoint intact.
//!
//! A checkpoint directory holds `weights.rrw` (a [`crate::net::weights`] file, loadable by
//! `realreg register --weights`), `optim.bpk` (burn's optimiser record) and `state.json`
//! ([`Checkpoint`]), written last: a checkpoint without a readable `state.json` is absent.

use std::path::{Path, PathBuf};

use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use super::{OptimConfig, Trainer};
use crate::net::weights;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub iteration: usize,
    pub optim: OptimConfig,
    /// Seconds of training so far (across resumes).
    pub elapsed_s: f64,
    /// Free-form run metadata (seed, data).
    #[serde(default)]
    pub run: serde_json::Map<String, serde_json::Value>,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("checkpoint {path}: {message}")]
    Io { path: String, message: String },
    #[error("checkpoint {path}: {message}")]
    Invalid { path: String, message: String },
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> CheckpointError + '_ {
    move |e| CheckpointError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn invalid(path: &Path, message: impl ToString) -> CheckpointError {
    CheckpointError::Invalid {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    let tmp: PathBuf = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(io(path))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

impl Checkpoint {
    /// Saves `trainer` into `dir` (created if needed).
    pub fn save(
        dir: &Path,
        trainer: &Trainer,
        elapsed_s: f64,
        run: serde_json::Map<String, serde_json::Value>,
    ) -> Result<(), CheckpointError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let mut notes = run.clone();
        notes.insert("iterations".into(), trainer.iteration.into());
        let w = weights::to_bytes(&trainer.inference_net(), notes).map_err(|e| invalid(dir, e))?;
        write_atomic(&dir.join("weights.rrw"), &w)?;
        let o = trainer.optim.into_bytes().map_err(|e| invalid(dir, e))?;
        write_atomic(&dir.join("optim.bpk"), &o)?;
        let state = Checkpoint {
            iteration: trainer.iteration,
            optim: trainer.config,
            elapsed_s,
            run,
        };
        let json = serde_json::to_vec_pretty(&state).map_err(|e| invalid(dir, e))?;
        write_atomic(&dir.join("state.json"), &json)
    }

    /// The checkpoint in `dir`, if there is one.
    pub fn read(dir: &Path) -> Result<Option<Checkpoint>, CheckpointError> {
        let path = dir.join("state.json");
        if !path.is_file() {
            return Ok(None);
        }
        let text = std::fs::read(&path).map_err(io(&path))?;
        serde_json::from_slice(&text)
            .map(Some)
            .map_err(|e| invalid(&path, e))
    }

    /// Restores a trainer from `dir` onto `device` (made autodiff).
    pub fn resume(
        dir: &Path,
        device: &burn::tensor::Device,
    ) -> Result<(Trainer, Checkpoint), super::TrainError> {
        let state = Self::read(dir)?.ok_or_else(|| invalid(dir, "no state.json"))?;
        let device = device.clone().autodiff();
        let (net, _) =
            weights::load(&dir.join("weights.rrw"), None, &device).map_err(|e| invalid(dir, e))?;
        let mut trainer = Trainer::from_net(net, state.optim, device)?;
        let optim_path = dir.join("optim.bpk");
        let bytes = std::fs::read(&optim_path).map_err(io(&optim_path))?;
        let optim = std::mem::replace(&mut trainer.optim, burn::optim::AdamConfig::new().init());
        trainer.optim = optim
            .from_bytes(Bytes::from_bytes_vec(bytes))
            .map_err(|e| invalid(&optim_path, e))?;
        trainer.iteration = state.iteration;
        Ok((trainer, state))
    }
}
