//! Checkpoints: the weights file, Adam's state and the loop state, written so that an
//! interrupted save leaves the previous checkpoint intact.
//!
//! A checkpoint directory holds `weights-<I>.rrw` (a [`crate::net::weights`] file, loadable by
//! `realreg register --weights`), `optim-<I>.bpk` (burn's optimiser record) for the iteration
//! `I` it was saved at, and `state.json` ([`Checkpoint`], naming `I`), each written to a
//! temporary file and renamed. `state.json` is written after the two files it names, and the
//! older generations are deleted only after it: a process killed at any moment leaves
//! `state.json` naming a complete pair of files (the new one, or the one before), and a
//! checkpoint without a readable `state.json` is absent. Checkpoints of earlier versions
//! (`weights.rrw`, `optim.bpk`, no generation in `state.json`) still resume.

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
    /// The iteration in the names of this checkpoint's weights and optimiser files
    /// (`None`: the unnumbered names of earlier versions).
    #[serde(default)]
    pub generation: Option<usize>,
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
    crate::io::write_atomic(path, bytes).map_err(io(path))
}

impl Checkpoint {
    /// Saves `trainer` into `dir` (created if needed); returns the state it wrote.
    pub fn save(
        dir: &Path,
        trainer: &Trainer,
        elapsed_s: f64,
        run: serde_json::Map<String, serde_json::Value>,
    ) -> Result<Checkpoint, CheckpointError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let mut notes = run.clone();
        notes.insert("iterations".into(), trainer.iteration.into());
        let state = Checkpoint {
            iteration: trainer.iteration,
            optim: trainer.config,
            elapsed_s,
            run,
            generation: Some(trainer.iteration),
        };
        let w = weights::to_bytes(&trainer.inference_net(), notes).map_err(|e| invalid(dir, e))?;
        write_atomic(&state.weights_path(dir), &w)?;
        let o = trainer.optim.into_bytes().map_err(|e| invalid(dir, e))?;
        write_atomic(&state.optim_path(dir), &o)?;
        let json = serde_json::to_vec_pretty(&state).map_err(|e| invalid(dir, e))?;
        write_atomic(&dir.join("state.json"), &json)?;
        // Only now are the older generations unreferenced.
        let keep = [state.weights_path(dir), state.optim_path(dir)];
        for entry in std::fs::read_dir(dir).map_err(io(dir))?.flatten() {
            let path = entry.path();
            let name = entry.file_name().to_string_lossy().into_owned();
            let generational = (name.starts_with("weights") && name.ends_with(".rrw"))
                || (name.starts_with("optim") && name.ends_with(".bpk"));
            if generational && !keep.contains(&path) {
                let _ = std::fs::remove_file(&path);
            }
        }
        Ok(state)
    }

    fn file(&self, dir: &Path, stem: &str, ext: &str) -> PathBuf {
        match self.generation {
            Some(g) => dir.join(format!("{stem}-{g}.{ext}")),
            None => dir.join(format!("{stem}.{ext}")),
        }
    }

    /// This checkpoint's weights file in `dir`.
    pub fn weights_path(&self, dir: &Path) -> PathBuf {
        self.file(dir, "weights", "rrw")
    }

    /// This checkpoint's optimiser record in `dir`.
    pub fn optim_path(&self, dir: &Path) -> PathBuf {
        self.file(dir, "optim", "bpk")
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
            weights::load(&state.weights_path(dir), None, &device).map_err(|e| invalid(dir, e))?;
        let mut trainer = Trainer::from_net(net, state.optim, device)?;
        let optim_path = state.optim_path(dir);
        let bytes = std::fs::read(&optim_path).map_err(io(&optim_path))?;
        let optim = std::mem::replace(&mut trainer.optim, burn::optim::AdamConfig::new().init());
        trainer.optim = optim
            .from_bytes(Bytes::from_bytes_vec(bytes))
            .map_err(|e| invalid(&optim_path, e))?;
        trainer.iteration = state.iteration;
        Ok((trainer, state))
    }
}
