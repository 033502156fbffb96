//! The native training driver: rendered-depth pairs from a mesh corpus split, validation on
//! held-out pairs of another split, a JSON-lines log, checkpoints and resume.
//!
//! Files in `out/`: `log.jsonl` (one object per line: `{"kind": "step" | "val" | "start",
//! …}`), `checkpoint/` ([`Checkpoint`]), `weights.rrw`, the latest weights (a copy of
//! the checkpoint's, for `realreg register --weights`), and with
//! [`RunConfig::snapshot_every`] `snapshots/weights-NNNNNN.rrw`, the weights at every such
//! iteration (kept, for weight averaging: `realreg average`, [`crate::net::average`]).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::{Value, json};

use super::{Checkpoint, OptimConfig, TrainError, Trainer, validate};
use crate::net::{BpnetConfig, cpu};
use crate::synth::{Corpus, PairConfig, PairGenerator, TrainingPair};

/// A training run.
#[derive(Clone, Debug)]
pub struct RunConfig {
    pub out: PathBuf,
    pub net: BpnetConfig,
    pub optim: OptimConfig,
    /// Stop after this many iterations in total (resumes count the earlier ones).
    pub iterations: usize,
    /// Pair generation (full rotation range, 1024 / 768 points by default).
    pub pair: PairConfig,
    /// Shared data directory and the `meshes/split.json` lists for training and validation.
    pub data_dir: PathBuf,
    pub train_split: String,
    pub val_split: String,
    pub val_pairs: usize,
    pub validate_every: usize,
    pub checkpoint_every: usize,
    /// Keep a copy of the weights every this many iterations in `out/snapshots/`; `None`: none.
    pub snapshot_every: Option<usize>,
    pub log_every: usize,
    pub seed: u64,
    /// Stop after this many seconds of this invocation (checkpointing first); `None`: no limit.
    pub time_limit_s: Option<f64>,
    /// Start a new run (no checkpoint in `out` yet) from these weights instead of fresh ones,
    /// with a fresh optimiser: fine-tuning, e.g. at another input size. Their sizes and edge
    /// features must be the run's; the run's input (points, voxel) replaces theirs.
    pub init: Option<PathBuf>,
    /// The device the steps run on ([`cpu`] by default; `realreg train --device`).
    pub device: burn::tensor::Device,
}

impl RunConfig {
    pub fn new(out: PathBuf, data_dir: PathBuf) -> Self {
        RunConfig {
            out,
            net: BpnetConfig::small(),
            optim: OptimConfig::default(),
            iterations: 30_000,
            pair: PairConfig::default(),
            data_dir,
            train_split: "train".into(),
            val_split: "test_unseen_categories".into(),
            val_pairs: 48,
            validate_every: 200,
            checkpoint_every: 50,
            snapshot_every: None,
            log_every: 10,
            seed: 0,
            time_limit_s: None,
            init: None,
            device: cpu(),
        }
    }
}

struct Log(std::fs::File);

impl Log {
    fn open(path: &Path) -> Result<Self, TrainError> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| TrainError::Config(format!("cannot open log {}: {e}", path.display())))?;
        Ok(Log(f))
    }

    fn write(&mut self, v: Value) {
        let _ = writeln!(self.0, "{v}");
        let _ = self.0.flush();
    }
}

/// A split name of `meshes/split.json`, or any corpus spec (`procedural`, `split:NAME`,
/// `dir:PATH`, see [`Corpus::from_spec`]).
pub(super) fn corpus(cfg: &RunConfig, split: &str) -> Result<Corpus, TrainError> {
    let c = if split == "procedural" || split.contains(':') {
        Corpus::from_spec(split, &cfg.data_dir)
    } else {
        Corpus::from_split(&cfg.data_dir, split)
    }
    .map_err(|e| TrainError::Config(e.to_string()))?;
    let (c, _broken) = c
        .skip_broken()
        .map_err(|e| TrainError::Config(e.to_string()))?;
    Ok(c)
}

/// Refuses a training corpus that holds a mesh of the validation split or of a `test_*` list
/// of `split.json` (held-out meshes must stay out of training). Files are compared by their
/// canonical paths; without a `split.json` in the data directory there is nothing to check.
pub(super) fn refuse_held_out(train: &Corpus, cfg: &RunConfig) -> Result<(), TrainError> {
    use crate::synth::corpus::MeshSource;
    use std::collections::HashMap;
    let canonical = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_owned());
    let mut held_out = HashMap::new();
    let lists: std::collections::BTreeSet<&str> = crate::synth::corpus::SPLITS
        .iter()
        .copied()
        .filter(|s| s.starts_with("test"))
        .chain([cfg.val_split.as_str()])
        .collect();
    for split in lists {
        let Ok(c) = Corpus::from_split(&cfg.data_dir, split) else {
            continue;
        };
        for (source, _) in c.entries() {
            if let MeshSource::File(p) = source {
                held_out.insert(canonical(p), split.to_owned());
            }
        }
    }
    for (source, _) in train.entries() {
        let MeshSource::File(p) = source else {
            continue;
        };
        if let Some(split) = held_out.get(&canonical(p)) {
            return Err(TrainError::Config(format!(
                "the training corpus {:?} holds {}, a mesh of the held-out split {split:?}; \
                 held-out meshes must stay out of training",
                cfg.train_split,
                p.display()
            )));
        }
        // A BOP dataset's object models (models/, models_eval/: their folder holds
        // models_info.json) are what `eval bop` measures, e.g. the LM-O objects.
        if let Some(dir) = p.parent()
            && dir.join("models_info.json").is_file()
        {
            return Err(TrainError::Config(format!(
                "the training corpus {:?} holds {}, an object model of a BOP dataset ({} \
                 holds models_info.json); evaluation objects must stay out of training",
                cfg.train_split,
                p.display(),
                dir.display()
            )));
        }
    }
    Ok(())
}

/// Held-out pairs of unseen meshes (fixed seed: the same set across resumes), always in the
/// full rotation range whatever range the run trains on, and clean (no occluders, no sensor
/// model) whatever the run trains with, so that every run's curve is on the same pairs.
fn validation_pairs(cfg: &RunConfig) -> Result<Vec<TrainingPair>, TrainError> {
    let pair = PairConfig {
        seed: cfg.seed ^ 0x5EED_0F_5A11,
        rotation: crate::synth::RotationRange::Full,
        occlusion: Default::default(),
        sensor: Default::default(),
        ..cfg.pair
    };
    let mut g = PairGenerator::new(corpus(cfg, &cfg.val_split)?, pair)?;
    (0..cfg.val_pairs).map(|_| Ok(g.next_pair()?)).collect()
}

/// Copies the checkpoint's weights to `out/snapshots/weights-{it:06}.rrw` through
/// [`crate::net::weights::save`] (written beside and renamed, so a killed run never leaves a
/// partial snapshot).
fn save_snapshot(weights: &Path, out: &Path, it: usize) -> Result<(), TrainError> {
    let to = out.join("snapshots").join(format!("weights-{it:06}.rrw"));
    let bytes = std::fs::read(weights)
        .map_err(|e| TrainError::Snapshot(format!("{}: {e}", weights.display())))?;
    crate::net::weights::save(&to, &bytes).map_err(|e| TrainError::Snapshot(e.to_string()))
}

/// The settings of `now` whose value differs from the checkpoint's run (`before`), each as
/// `{"checkpoint": old, "now": new}`; a setting the checkpoint does not record (an older
/// version's) is not reported.
pub(super) fn changed_settings(
    before: &serde_json::Map<String, Value>,
    now: &serde_json::Map<String, Value>,
) -> serde_json::Map<String, Value> {
    now.iter()
        .filter_map(|(k, v)| {
            let old = before.get(k)?;
            (old != v).then(|| (k.clone(), json!({"checkpoint": old, "now": v})))
        })
        .collect()
}

/// The `realreg train` flags that fix a network's input: what a resume must repeat.
fn network_flags(edges: crate::net::EdgeFeatures, input: &crate::net::InputConfig) -> String {
    format!(
        "--edge-features {} --points {},{} --voxel {}",
        edges.name(),
        input.num_source,
        input.num_target,
        input.voxel_size
    )
}

/// Trains until `cfg.iterations` (resuming from `out/checkpoint` when present). `progress`
/// gets every log line. Returns the last validation.
pub fn run(cfg: &RunConfig, progress: &mut dyn FnMut(&Value)) -> Result<Option<Value>, TrainError> {
    // Checked before anything is written: a refused corpus or setting leaves `out` as it was.
    cfg.optim.check()?;
    let train_corpus = corpus(cfg, &cfg.train_split)?;
    refuse_held_out(&train_corpus, cfg)?;
    std::fs::create_dir_all(&cfg.out)
        .map_err(|e| TrainError::Config(format!("cannot create {}: {e}", cfg.out.display())))?;
    let ckpt_dir = cfg.out.join("checkpoint");
    let device = cfg.device.clone();
    let (mut trainer, elapsed0, resumed_run) = match Checkpoint::read(&ckpt_dir)? {
        Some(_) => {
            let (mut t, state) = Checkpoint::resume(&ckpt_dir, &device)?;
            if t.net.config().edge_features != cfg.net.edge_features
                || t.net.config().input != cfg.net.input
            {
                return Err(TrainError::Config(format!(
                    "{} holds a network trained with `{}`; this run asks for `{}`: resume with \
                     the checkpoint's settings, or use another --out",
                    ckpt_dir.display(),
                    network_flags(t.net.config().edge_features, &t.net.config().input),
                    network_flags(cfg.net.edge_features, &cfg.net.input),
                )));
            }
            // The command line sets the schedule of this invocation (batch, learning rate).
            t.config = cfg.optim;
            (t, state.elapsed_s, Some(state.run))
        }
        None => match &cfg.init {
            Some(path) => (init_from(path, cfg, &device)?, 0.0, None),
            // Fresh weights are a function of the seed, so a resumed run can equal a
            // straight one.
            None => (
                Trainer::seeded(&cfg.net, cfg.optim, &device, cfg.seed)?,
                0.0,
                None,
            ),
        },
    };
    let mut log = Log::open(&cfg.out.join("log.jsonl"))?;
    let mut emit = |log: &mut Log, v: Value| {
        progress(&v);
        log.write(v);
    };
    let mut run_meta: serde_json::Map<String, Value> = json!({
        "seed": cfg.seed,
        "train_split": cfg.train_split,
        "val_split": cfg.val_split,
        "batch": cfg.optim.batch,
        "points": [cfg.pair.num_source, cfg.pair.num_target],
        "voxel_size": cfg.pair.voxel_size,
        "match_threshold": cfg.pair.match_threshold,
        "rotation": format!("{:?}", cfg.pair.rotation),
        "edge_features": trainer.net.config().edge_features.name(),
        "sinkhorn_iterations": trainer.net.config().sinkhorn.iterations,
        "learning_rate": cfg.optim.learning_rate,
        "match_weight": cfg.optim.match_weight,
        "selection": format!("{:?}", trainer.net.config().selection),
        "preset": trainer.net.config().size.name(),
        "workers": cfg.optim.workers,
        "loss": cfg.optim.loss.name(),
        "matcher": format!("{:?}", trainer.net.config().matcher),
        "init": cfg.init.as_ref().map(|p| p.display().to_string()),
        "shared_scale": cfg.pair.ablation.shared_scale,
        "voxelise": cfg.pair.ablation.voxelise,
        "occlusion": cfg.pair.occlusion.probability,
        "sensor": cfg.pair.sensor.is_active(),
    })
    .as_object()
    .cloned()
    .unwrap_or_default();
    // Where the run started is the checkpoint's to say: a resume ignores `--init`.
    if let Some(init) = resumed_run.as_ref().and_then(|r| r.get("init")) {
        run_meta.insert("init".into(), init.clone());
    }
    emit(
        &mut log,
        json!({"kind": "start", "iteration": trainer.iteration, "config": run_meta,
               "threads": rayon_threads(), "device": format!("{:?}", device)}),
    );
    if let Some(before) = &resumed_run {
        // A resume may change the data or the schedule on purpose (a curriculum, a lower
        // learning rate); the log says what changed, so the run's history stays readable.
        emit(
            &mut log,
            json!({"kind": "resume", "iteration": trainer.iteration,
                   "changed": changed_settings(before, &run_meta)}),
        );
    }
    let pair = PairConfig {
        seed: cfg.seed,
        ..cfg.pair
    };
    let data = PairGenerator::new(train_corpus, pair)?;
    let val = validation_pairs(cfg)?;
    // Pairs are made on a second thread while the step runs (the step barely uses a second
    // core at these sizes); each batch is a function of (seed, iteration) only, so a resumed
    // run draws the batches the straight run would have drawn, whatever the timing.
    let batches = prefetch(
        data,
        cfg.seed,
        cfg.optim.batch,
        trainer.iteration..cfg.iterations,
    );
    let start = Instant::now();
    let (mut window_loss, mut window_n, mut window_t) = (0.0f64, 0usize, Instant::now());
    let mut data_s = 0.0f64;
    let mut last_val = None;
    while trainer.iteration < cfg.iterations {
        let t_data = Instant::now();
        let batch = batches
            .recv()
            .map_err(|_| TrainError::Config("the pair generator thread stopped".into()))??;
        data_s += t_data.elapsed().as_secs_f64();
        let s = trainer.step_on(&batch)?;
        window_loss += s.loss as f64;
        window_n += 1;
        let it = trainer.iteration;
        let elapsed = elapsed0 + start.elapsed().as_secs_f64();
        if it % cfg.log_every == 0 {
            let dt = window_t.elapsed().as_secs_f64();
            emit(
                &mut log,
                json!({"kind": "step", "iteration": it, "loss": window_loss / window_n as f64,
                       "matched_fraction": s.matched_fraction,
                       "iters_per_s": window_n as f64 / dt,
                       "pairs_per_s": (window_n * cfg.optim.batch) as f64 / dt,
                       "data_s": data_s, "elapsed_s": elapsed}),
            );
            (window_loss, window_n, window_t, data_s) = (0.0, 0, Instant::now(), 0.0);
        }
        let out_of_time = cfg
            .time_limit_s
            .is_some_and(|l| start.elapsed().as_secs_f64() >= l);
        let snapshot = cfg.snapshot_every.is_some_and(|n| it % n.max(1) == 0);
        if it % cfg.checkpoint_every == 0 || it == cfg.iterations || out_of_time || snapshot {
            let saved = Checkpoint::save(&ckpt_dir, &trainer, elapsed, run_meta.clone())?;
            let weights = saved.weights_path(&ckpt_dir);
            let _ = std::fs::copy(&weights, cfg.out.join("weights.rrw"));
            if snapshot {
                save_snapshot(&weights, &cfg.out, it)?;
            }
        }
        if it % cfg.validate_every == 0 || it == cfg.iterations {
            let t = Instant::now();
            let v = validate(&trainer.inference_net(), &val, &device);
            let mut obj = json!({"kind": "val", "iteration": it, "elapsed_s": elapsed,
                                 "val_s": t.elapsed().as_secs_f64()});
            if let (Some(o), Ok(Value::Object(stats))) =
                (obj.as_object_mut(), serde_json::to_value(&v))
            {
                o.extend(stats);
            }
            emit(&mut log, obj.clone());
            last_val = Some(obj);
        }
        if out_of_time {
            break;
        }
    }
    Ok(last_val)
}

/// A trainer whose network starts from the weights file `path` ([`RunConfig::init`]).
fn init_from(
    path: &Path,
    cfg: &RunConfig,
    device: &burn::tensor::Device,
) -> Result<Trainer, TrainError> {
    let bytes = std::fs::read(path)
        .map_err(|e| TrainError::Config(format!("--init {}: {e}", path.display())))?;
    let device = super::autodiff(device);
    let (net, header) = crate::net::weights::from_bytes(&bytes, Some(&cfg.net), &device)
        .map_err(|e| TrainError::Config(format!("--init {}: {e}", path.display())))?;
    if header.config.edge_features != cfg.net.edge_features {
        return Err(TrainError::Config(format!(
            "--init {}: its network has {:?} edge features; this run asks for {:?}",
            path.display(),
            header.config.edge_features,
            cfg.net.edge_features
        )));
    }
    Trainer::from_net(net, cfg.optim, device)
}

/// Batches for `iterations`, made on their own thread, two ahead of the consumer; the thread
/// ends when the receiver is dropped or after the last iteration (or the first error).
fn prefetch(
    mut data: PairGenerator,
    seed: u64,
    batch: usize,
    iterations: std::ops::Range<usize>,
) -> std::sync::mpsc::Receiver<Result<crate::synth::Batch, crate::synth::SynthError>> {
    let (tx, rx) = std::sync::mpsc::sync_channel(2);
    std::thread::spawn(move || {
        for it in iterations {
            data.rng = batch_rng(seed, it);
            let b = data.next_batch(batch);
            let failed = b.is_err();
            if tx.send(b).is_err() || failed {
                break;
            }
        }
    });
    rx
}

/// The random stream of the batch drawn at `iteration` of a run seeded `seed`.
fn batch_rng(seed: u64, iteration: usize) -> rand_pcg::Pcg64Mcg {
    use rand::SeedableRng;
    let mix = (seed ^ 0xB47C_0000_0000_0000)
        .wrapping_add((iteration as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    rand_pcg::Pcg64Mcg::seed_from_u64(mix)
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
