//! `realreg train` (BPNet on rendered pairs, in the background with checkpoints and a log)
//! and `realreg bench net` (forward time, FLOPs, parameters, peak memory).

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use realreg::net::bench::bench_forward;
use realreg::net::{BnMode, BpnetConfig, EdgeFeatures, InputConfig, Matcher, Selection};
use realreg::synth::{EulerRange, PairConfig, RotationRange};
use realreg::train::OptimConfig;
use realreg::train::run::{RunConfig, run};
use serde_json::json;

/// Overrides of a size preset's widths, shared by `train`, `bench train` and `bench net`
/// (any override makes the size `custom`; the weights file records the widths).
#[derive(Args, Clone, Debug, Default)]
pub struct WidthArgs {
    /// Override the preset's embedding width d (FF = 2d).
    #[arg(long)]
    emb_dims: Option<usize>,
    /// Override the preset's attention heads.
    #[arg(long)]
    heads: Option<usize>,
    /// Override the preset's DGCNN edge channels, e.g. 32,32,32,64.
    #[arg(long, value_delimiter = ',')]
    edge_channels: Option<Vec<usize>>,
}

impl WidthArgs {
    /// Applies the overrides to `config`.
    pub fn apply(&self, config: &mut BpnetConfig) -> Result<(), String> {
        if let Some(d) = self.emb_dims {
            (config.emb_dims, config.ff_dims) = (d, 2 * d);
            config.size = realreg::net::NetSize::Custom;
        }
        if let Some(h) = self.heads {
            config.heads = h;
            config.size = realreg::net::NetSize::Custom;
        }
        if let Some(e) = &self.edge_channels {
            config.edge_channels = e
                .as_slice()
                .try_into()
                .map_err(|_| "--edge-channels takes four channel counts".to_owned())?;
            config.size = realreg::net::NetSize::Custom;
        }
        Ok(())
    }
}

/// Real-capture effects on rendered targets, shared by `train` and `eval render`: occluders
/// and a depth-sensor model (both off by default, as the reference's clean renders).
#[derive(Args, Clone, Debug, Default)]
pub struct RealismArgs {
    /// Probability that a rendered target is occluded (a half-plane or a disc hiding 20–80 %
    /// of its silhouette, as clutter does on real data). 0: never (the reference).
    #[arg(long, default_value_t = 0.0)]
    occlusion: f32,
    /// Depth-sensor model of the rendered target: none (clean, the reference) | kinect
    /// (depth-dependent noise, 1 mm steps, no return at grazing angles and depth edges,
    /// 0.5 % outliers; `SensorConfig::kinect_like`).
    #[arg(long, default_value = "none")]
    sensor: String,
}

impl RealismArgs {
    pub fn occlusion(&self) -> Result<realreg::synth::OcclusionConfig, String> {
        let o = realreg::synth::OcclusionConfig::with_probability(self.occlusion);
        o.validate()
            .map_err(|_| format!("--occlusion {}: must be in [0, 1]", self.occlusion))?;
        Ok(o)
    }

    pub fn sensor(&self) -> Result<realreg::synth::SensorConfig, String> {
        match self.sensor.as_str() {
            "none" => Ok(realreg::synth::SensorConfig::default()),
            "kinect" => Ok(realreg::synth::SensorConfig::kinect_like()),
            other => Err(format!("--sensor {other:?}: expected none or kinect")),
        }
    }
}

/// The training recipe shared by `train` and `bench train`: network switches and the pairs.
/// The defaults are the recipe of the shipped weights (`crate/weights/MODEL_CARD.md`); the
/// paper's is `--points 1024,768 --edge xyz --sinkhorn-iters 50 --sinkhorn-absorb 10
/// --match-weight 1 --selection hard`.
#[derive(Args, Clone, Debug)]
pub struct RecipeArgs {
    /// Network size: small | reference.
    #[arg(long, default_value = "small")]
    size: String,
    #[command(flatten)]
    widths: WidthArgs,
    /// Source and target points per pair, e.g. 1024,768 (the reference) or 256,192 (the
    /// default; a resumed `train` takes its checkpoint's).
    #[arg(long, value_delimiter = ',')]
    points: Option<Vec<usize>>,
    /// Voxel edge for both clouds, normalised units (default: the reference's 0.0354 scaled
    /// by √(1024 / source points), so the voxel grid keeps about as many cells as points; a
    /// resumed `train` takes its checkpoint's).
    #[arg(long)]
    voxel: Option<f32>,
    /// Label match distance, normalised units (default: 0.05 scaled as the voxel).
    #[arg(long)]
    match_threshold: Option<f32>,
    /// DGCNN's first-layer edge features: xyz (the reference) | invariant (rotation- and
    /// mirror-invariant point-pair features; the default) | chiral (invariant plus a channel
    /// that changes sign in a mirror). `--edge` is the old name. A resumed `train` takes its
    /// checkpoint's.
    #[arg(long = "edge-features", alias = "edge")]
    edge: Option<String>,
    /// Sinkhorn iterations (the reference: 50).
    #[arg(long, default_value_t = 10)]
    sinkhorn_iters: usize,
    /// Absorb Sinkhorn's scalings into the log potentials every N iterations (1: the
    /// reference's log domain, robust to the confident scores a trained network gives; 10:
    /// the faster scaling form, whose training runs here diverged to NaN with invariant edges).
    #[arg(long, default_value_t = 1)]
    sinkhorn_absorb: usize,
    /// Batch norm statistics: current | running (the ablation).
    #[arg(long, default_value = "current")]
    bn: String,
    /// Training rotations: full (the paper's Euler box) | so3 (uniform) | DEG (each Euler
    /// angle uniform in [0, DEG], e.g. 45 for DCP's range).
    #[arg(long, default_value = "full")]
    rotation: String,
    /// Pairs per batch.
    #[arg(long, default_value_t = 8)]
    batch: usize,
    #[command(flatten)]
    realism: RealismArgs,
    /// Data-parallel workers: the batch is cut into this many parts, each part's forward and
    /// backward pass on its own thread, gradients summed; batch norm uses each part's
    /// statistics (so the count is part of the recipe). 1: the whole batch at once.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// Weight of labelled matches against bin labels in the NLL loss (1: the reference).
    #[arg(long, default_value_t = 3.0)]
    match_weight: f32,
    /// Pose from the matching map: hard (the paper) | ransac (RANSAC on the two best rows per
    /// column) | weighted; used by validation and stored in the weights.
    #[arg(long, default_value = "ransac")]
    selection: String,
    /// CPU threads (rayon); default: every core.
    #[arg(long)]
    threads: Option<usize>,
    /// Matching: sinkhorn (BPNet: Sinkhorn with an outlier bin) | softmax (DCP's row softmax).
    #[arg(long, default_value = "sinkhorn")]
    matcher: String,
    /// Training loss: nll (the paper's guideline 3) | pose-mse (DCP's SVD + MSE through a
    /// differentiable Procrustes) | prnet (PRNet's head and its loss: keypoints, hard Gumbel
    /// matching, 3 iterations; use with --bn running --edge-features xyz for the reference) |
    /// idam (IDAM's head and its loss: significance elimination, iterative similarity
    /// convolutions, hybrid weights; the embedding set by --idam-embedding).
    #[arg(long, default_value = "nll")]
    loss: String,
    /// IDAM's embedding with --loss idam: gnn (IDAM's 5-layer GNN on the k = 12 graph of xyz;
    /// sets k = 12 and xyz edges, as the reference) | dgcnn (BPNet's DGCNN with --edge-features
    /// and its k: IDAM-M with --bn current) | fpfh (33 FPFH values per point, computed on the
    /// host, nothing learned before the head; sets the width to 33).
    #[arg(long, default_value = "gnn")]
    idam_embedding: String,
    /// The device of the training steps: cpu | wgpu (builds with the `webgpu` feature:
    /// wgpu's default adapter, Vulkan on Linux; `scripts/train-gpu`).
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Ablation of guideline 1 in the training pairs (the paper's Table 4): the target scaled
    /// by its own extent, not the model's scale (labels from the true correspondences).
    /// Evaluate such a network with the same flag.
    #[arg(long)]
    no_shared_scale: bool,
    /// Ablation of guideline 5 in the training pairs: both clouds subsampled without the voxel
    /// grid. Evaluate such a network with the same flag.
    #[arg(long)]
    no_voxel: bool,
}

/// `--points` when none is given (and no checkpoint is resumed).
const DEFAULT_POINTS: [usize; 2] = [256, 192];

impl RecipeArgs {
    /// `--edge-features` as given, or the default.
    pub fn edge_features(&self) -> &str {
        self.edge.as_deref().unwrap_or("invariant")
    }

    /// The recipe with the network-input flags the command line left out (`--edge-features`,
    /// `--points`, and `--voxel` when `--points` is left out too) taken from `edges` /
    /// `input`, a checkpoint's; the flags taken, as the command line would give them. Flags
    /// that were given stay as they are (a resume refuses them when they differ from the
    /// checkpoint). A checkpoint written before weights files recorded their input reads as
    /// 1024 / 768 points (the header's default).
    pub fn with_network_of(
        &self,
        edges: EdgeFeatures,
        input: &InputConfig,
    ) -> (RecipeArgs, Vec<String>) {
        let mut r = self.clone();
        let mut taken = Vec::new();
        if r.edge.is_none() {
            r.edge = Some(edges.name().to_owned());
            taken.push(format!("--edge-features {}", edges.name()));
        }
        if r.points.is_none() {
            r.points = Some(vec![input.num_source, input.num_target]);
            taken.push(format!(
                "--points {},{}",
                input.num_source, input.num_target
            ));
        }
        // The voxel follows the points unless given: a run that asks for other points gets
        // the voxel of those points, and the refusal names what it asked for.
        if r.voxel.is_none() && self.points.is_none() {
            r.voxel = Some(input.voxel_size);
            taken.push(format!("--voxel {}", input.voxel_size));
        }
        (r, taken)
    }

    /// The network configuration with its input section, and the pair generator settings.
    pub fn build(&self) -> Result<(BpnetConfig, PairConfig), String> {
        let mut net = BpnetConfig::preset(&self.size)
            .ok_or_else(|| format!("--size {:?}: expected small or reference", self.size))?;
        self.widths.apply(&mut net)?;
        net.matcher = match self.matcher.as_str() {
            "sinkhorn" => Matcher::Sinkhorn,
            "softmax" => Matcher::Softmax,
            m => return Err(format!("--matcher {m:?}: expected sinkhorn or softmax")),
        };
        net.bn = match self.bn.as_str() {
            "current" => BnMode::Current,
            "running" => BnMode::Running,
            other => return Err(format!("--bn {other:?}: expected current or running")),
        };
        net.edge_features = parse_edge_features("--edge-features", self.edge_features())?;
        net.selection = parse_selection(&self.selection)?;
        if !(self.match_weight.is_finite() && self.match_weight > 0.0) {
            return Err(format!(
                "--match-weight {}: must be positive",
                self.match_weight
            ));
        }
        if self.sinkhorn_iters == 0 {
            return Err("--sinkhorn-iters must be at least 1".into());
        }
        net.sinkhorn.iterations = self.sinkhorn_iters;
        net.sinkhorn.absorb_every = self.sinkhorn_absorb.max(1);
        let points = self.points.as_deref().unwrap_or(&DEFAULT_POINTS);
        let [n, m] = <[usize; 2]>::try_from(points)
            .map_err(|_| "--points takes two counts, source,target (e.g. 1024,768)".to_owned())?;
        realreg::register::cli::check_points(n, m)?;
        let reference = PairConfig::default();
        let scale = (reference.num_source as f32 / n as f32).sqrt();
        let voxel = self.voxel.unwrap_or(reference.voxel_size * scale);
        let threshold = self
            .match_threshold
            .unwrap_or(reference.match_threshold * scale);
        for (what, v) in [("--voxel", voxel), ("--match-threshold", threshold)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{what} {v}: must be positive"));
            }
        }
        let rotation = match self.rotation.as_str() {
            "full" => RotationRange::Full,
            "so3" => RotationRange::UniformSo3,
            deg => {
                let d: f32 = deg.parse().map_err(|_| {
                    format!("--rotation {deg:?}: expected full, so3 or a maximum angle in degrees")
                })?;
                if !(d > 0.0 && d <= 180.0) {
                    return Err(format!("--rotation {d}: the angle must be in (0, 180]"));
                }
                RotationRange::Euler(EulerRange {
                    lo_deg: [0.0; 3],
                    hi_deg: [d; 3],
                })
            }
        };
        net.input = InputConfig {
            num_source: n,
            num_target: m,
            voxel_size: voxel,
        };
        // Checked here so that `optim` (called after `build`) can take it as parsed.
        let loss = self.loss.parse::<realreg::train::Loss>()?;
        if loss == realreg::train::Loss::Prnet {
            net.prnet = Some(realreg::net::prnet::PrnetConfig::default());
        }
        if loss == realreg::train::Loss::Idam {
            use realreg::net::idam::{IdamConfig, IdamEmbedding};
            let embedding = match self.idam_embedding.as_str() {
                "gnn" => IdamEmbedding::Gnn,
                "dgcnn" => IdamEmbedding::Dgcnn,
                "fpfh" => IdamEmbedding::Fpfh,
                other => {
                    return Err(format!(
                        "--idam-embedding {other:?}: expected gnn, dgcnn or fpfh"
                    ));
                }
            };
            if embedding != IdamEmbedding::Dgcnn {
                net.k = realreg::net::BpnetConfig::idam_small().k;
                net.edge_features = realreg::net::EdgeFeatures::Xyz;
            }
            if embedding == IdamEmbedding::Fpfh {
                net.emb_dims = realreg::net::BpnetConfig::idam_fpfh_small().emb_dims;
            }
            net.idam = Some(IdamConfig {
                embedding,
                ..IdamConfig::default()
            });
        }
        net.validate().map_err(|e| e.to_string())?;
        let pair = PairConfig {
            num_source: n,
            num_target: m,
            voxel_size: voxel,
            match_threshold: threshold,
            min_target_points: (m / 2).max(16),
            rotation,
            occlusion: self.realism.occlusion()?,
            sensor: self.realism.sensor()?,
            ablation: realreg::prep::PrepAblation {
                shared_scale: !self.no_shared_scale,
                voxelise: !self.no_voxel,
            },
            ..PairConfig::default()
        };
        Ok((net, pair))
    }

    /// Sizes rayon's global pool; call before any burn work.
    pub fn set_threads(&self) {
        if let Some(t) = self.threads {
            // SAFETY: called first thing in the command, before any thread is started.
            unsafe { std::env::set_var("RAYON_NUM_THREADS", t.max(1).to_string()) };
        }
    }

    pub fn optim(&self, lr: f64, weight_decay: f64) -> OptimConfig {
        OptimConfig {
            batch: self.batch,
            learning_rate: lr,
            weight_decay,
            match_weight: self.match_weight,
            workers: self.workers.max(1),
            loss: self.loss.parse().unwrap_or_default(), // validated by `build`
        }
    }
}

#[derive(Args)]
pub struct TrainArgs {
    /// Output directory (log.jsonl, checkpoint/, weights.rrw); an existing checkpoint there
    /// is resumed.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    recipe: RecipeArgs,
    /// Stop at this many iterations in total.
    #[arg(long, default_value_t = 30_000)]
    iterations: usize,
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    #[arg(long, default_value_t = 1e-4)]
    weight_decay: f64,
    /// Validate every N iterations on held-out pairs of unseen meshes.
    #[arg(long, default_value_t = 200)]
    validate_every: usize,
    #[arg(long, default_value_t = 48)]
    val_pairs: usize,
    #[arg(long, default_value_t = 50)]
    checkpoint_every: usize,
    /// Keep the weights of every N-th iteration in --out/snapshots/ (for `realreg average`).
    #[arg(long)]
    snapshot_every: Option<usize>,
    #[arg(long, default_value_t = 10)]
    log_every: usize,
    /// Stop (after a checkpoint) when this invocation has run this many seconds.
    #[arg(long)]
    time_limit: Option<f64>,
    /// Shared data directory (meshes/split.json).
    #[arg(long, default_value = "../shared/data")]
    data: PathBuf,
    /// The training meshes: a split of meshes/split.json, or a corpus spec, e.g.
    /// `split:train/dexnet_kit:0.5,procedural:0.5` (see `realreg synth --help`). The LM-O
    /// objects and the test_* meshes must stay out.
    #[arg(long, default_value = "train")]
    corpus: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Start a new run from these weights (fresh optimiser) instead of fresh weights, e.g. to
    /// fine-tune at other --points; ignored when --out holds a checkpoint (it resumes).
    #[arg(long)]
    init: Option<PathBuf>,
}

pub fn train(args: &TrainArgs) -> Result<bool, String> {
    args.recipe.set_threads();
    // A resumed run trains the network of its checkpoint: the input flags left out are its.
    let checkpoint = checkpoint_network(&args.out)?;
    let (recipe, taken) = match &checkpoint {
        Some((edges, input)) => args.recipe.with_network_of(*edges, input),
        None => (args.recipe.clone(), Vec::new()),
    };
    let (net, pair) = recipe.build()?;
    // Named only when the resume goes ahead (`run` refuses a contradicting flag).
    let agrees = checkpoint.is_some_and(|(e, i)| net.edge_features == e && net.input == i);
    if agrees && !taken.is_empty() {
        eprintln!(
            "train: resuming {} with its checkpoint's {}",
            args.out.display(),
            taken.join(" ")
        );
    }
    crate::check_data_dir(&args.data)?;
    let mut cfg = RunConfig::new(args.out.clone(), args.data.clone());
    cfg.net = net;
    cfg.pair = pair;
    cfg.optim = recipe.optim(args.lr, args.weight_decay);
    cfg.iterations = args.iterations;
    cfg.validate_every = args.validate_every.max(1);
    cfg.val_pairs = args.val_pairs;
    cfg.checkpoint_every = args.checkpoint_every.max(1);
    cfg.snapshot_every = args.snapshot_every.map(|n| n.max(1));
    cfg.log_every = args.log_every.max(1);
    cfg.time_limit_s = args.time_limit;
    cfg.seed = args.seed;
    cfg.init = args.init.clone();
    cfg.train_split = args.corpus.clone();
    cfg.device = realreg::net::device_named(&recipe.device)?;
    let mut bar = crate::progress::Progress::new("train", cfg.iterations);
    let total = cfg.iterations;
    let last = run(&cfg, &mut |line| {
        bar.println(&line.to_string());
        if line["kind"] == "step"
            && let Some(it) = line["iteration"].as_u64()
        {
            let msg = format!(
                "loss {:.3}  {:.1} pairs/s",
                line["loss"].as_f64().unwrap_or(f64::NAN),
                line["pairs_per_s"].as_f64().unwrap_or(0.0)
            );
            bar.update(it as usize, total, &msg);
        }
    })
    .map_err(|e| e.to_string())?;
    bar.finish();
    if let Some(v) = last {
        println!("{v}");
    }
    Ok(true)
}

/// The edge features and input of the network in `out/checkpoint`, when there is one (read
/// from its weights file's header).
fn checkpoint_network(
    out: &std::path::Path,
) -> Result<Option<(EdgeFeatures, InputConfig)>, String> {
    let dir = out.join("checkpoint");
    let Some(c) = realreg::train::Checkpoint::read(&dir).map_err(|e| e.to_string())? else {
        return Ok(None);
    };
    let path = c.weights_path(&dir);
    let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let (header, _) = realreg::net::weights::read_header(&bytes)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(Some((header.config.edge_features, header.config.input)))
}

#[derive(Args)]
pub struct AverageArgs {
    /// The averaged weights file to write (atomically; refused when it is one of the inputs).
    #[arg(long)]
    out: PathBuf,
    /// Weights files of one network (the same configuration), e.g. a run's checkpoints.
    #[arg(required = true, num_args = 1..)]
    weights: Vec<PathBuf>,
}

/// `realreg average`: the mean of the given weights files (`realreg::net::average`), with the
/// first file's header notes and the list of inputs in `averaged_from`.
pub fn average(args: &AverageArgs) -> Result<bool, String> {
    use realreg::net::weights;
    let same = |a: &std::path::Path, b: &std::path::Path| {
        a == b || matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
    };
    if let Some(w) = args.weights.iter().find(|w| same(w, &args.out)) {
        return Err(format!("--out {} is one of the inputs", w.display()));
    }
    let device = realreg::net::cpu();
    let mut nets = Vec::with_capacity(args.weights.len());
    let mut notes = serde_json::Map::new();
    for (i, path) in args.weights.iter().enumerate() {
        let (net, header) =
            weights::load(path, None, &device).map_err(|e| format!("{}: {e}", path.display()))?;
        if i == 0 {
            notes = header.notes;
        }
        nets.push(net);
    }
    let mean = realreg::net::average::average(&nets).map_err(|e| match e {
        realreg::net::average::AverageError::Mismatch { index, .. } => {
            format!("{}: {e}", args.weights[index].display())
        }
        e => e.to_string(),
    })?;
    let inputs: Vec<String> = args
        .weights
        .iter()
        .map(|w| w.display().to_string())
        .collect();
    notes.insert("averaged_from".into(), json!(inputs));
    let bytes = weights::to_bytes(&mean, notes).map_err(|e| e.to_string())?;
    weights::save(&args.out, &bytes).map_err(|e| e.to_string())?;
    println!(
        "averaged {} weights files ({} parameters) into {}",
        nets.len(),
        burn::module::Module::num_params(&mean),
        args.out.display()
    );
    Ok(true)
}

#[derive(Args)]
pub struct BenchTrainArgs {
    #[command(flatten)]
    recipe: RecipeArgs,
    /// Timed training steps (after one warm-up); medians are reported.
    #[arg(long, default_value_t = 5)]
    steps: usize,
    /// Shared data directory (meshes/split.json).
    #[arg(long, default_value = "../shared/data")]
    data: PathBuf,
    #[arg(long)]
    json: bool,
}

/// `realreg bench train`: full training steps (forward, NLL, backward, Adam) on rendered
/// pairs of the training split, timed by phase.
pub fn bench_train(args: &BenchTrainArgs) -> Result<bool, String> {
    crate::check_data_dir(&args.data)?;
    args.recipe.set_threads();
    let (net, pair) = args.recipe.build()?;
    let optim = args.recipe.optim(1e-3, 1e-4);
    let device = realreg::net::device_named(&args.recipe.device)?;
    let report =
        realreg::train::bench::bench_train(&net, &pair, optim, &args.data, args.steps, &device)
            .map_err(|e| e.to_string())?;
    let mut v = serde_json::to_value(&report).map_err(|e| e.to_string())?;
    if let Some(o) = v.as_object_mut() {
        o.insert("threads".into(), json!(rayon_threads(args.recipe.threads)));
        o.insert("edge".into(), json!(args.recipe.edge_features()));
        o.insert("peak_rss_mib".into(), json!(peak_rss_mib()));
    }
    if args.json {
        println!("{v}");
    } else {
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        );
    }
    Ok(true)
}

/// `xyz | invariant | chiral` for the option `flag`.
fn parse_edge_features(flag: &str, s: &str) -> Result<EdgeFeatures, String> {
    EdgeFeatures::ALL
        .into_iter()
        .find(|e| e.name() == s)
        .ok_or_else(|| format!("{flag} {s:?}: expected xyz, invariant or chiral"))
}

/// `hard | ransac | weighted`.
pub fn parse_selection(s: &str) -> Result<Selection, String> {
    match s {
        "hard" => Ok(Selection::Hard),
        "ransac" => Ok(Selection::Ransac),
        "weighted" => Ok(Selection::Weighted),
        other => Err(format!(
            "--selection {other:?}: expected hard, ransac or weighted"
        )),
    }
}

fn rayon_threads(asked: Option<usize>) -> usize {
    asked.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

#[derive(Args)]
pub struct BenchNetArgs {
    /// The model: bpnet | dcp.
    #[arg(long, default_value = "bpnet")]
    preset: String,
    /// small | reference.
    #[arg(long, default_value = "small")]
    size: String,
    #[arg(long, default_value_t = 1024)]
    source: usize,
    #[arg(long, default_value_t = 768)]
    target: usize,
    /// Timed forward passes (after one warm-up); the median is reported.
    #[arg(long, default_value_t = 5)]
    repeat: usize,
    /// CPU threads (the figure is one thread).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// softmax | sinkhorn (default: the preset's — BPNet Sinkhorn, DCP softmax).
    #[arg(long)]
    matcher: Option<String>,
    #[command(flatten)]
    widths: WidthArgs,
    /// First-layer edge features: xyz (the preset's) | invariant (the shipped weights').
    #[arg(long, default_value = "xyz")]
    edge_features: String,
    /// Sinkhorn iterations (the preset's 50; the shipped weights use 10 in the log domain).
    #[arg(long)]
    sinkhorn_iters: Option<usize>,
    /// Absorb every N Sinkhorn iterations (the preset's 10; 1 = log domain).
    #[arg(long)]
    sinkhorn_absorb: Option<usize>,
    #[arg(long)]
    json: bool,
}

/// Peak resident memory of this process in MiB (Linux `VmHWM`), if known.
fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The switches of a model preset on top of a size: `bpnet` (Sinkhorn with a bin, current
/// statistics, hard selection) or `dcp` (DCP(v2): the same embedding with a row softmax,
/// running statistics and soft, weighted correspondences — the bundled `dcp-small.rrw`'s).
fn apply_preset(config: &mut BpnetConfig, preset: &str) -> Result<(), String> {
    config.selection = Selection::Hard;
    match preset {
        "bpnet" => {}
        "dcp" => {
            config.matcher = Matcher::Softmax;
            config.bn = realreg::net::BnMode::Running;
            config.selection = Selection::Weighted;
        }
        "prnet" => {
            let sizes = config.clone();
            *config = BpnetConfig {
                input: sizes.input,
                ..BpnetConfig::prnet_small()
            };
            config.size = sizes.size;
            config.edge_channels = sizes.edge_channels;
            config.emb_dims = sizes.emb_dims;
            config.heads = sizes.heads;
            config.ff_dims = sizes.ff_dims;
        }
        "idam" | "idam-m" | "idam-fpfh" => {
            let sizes = config.clone();
            *config = BpnetConfig {
                input: sizes.input,
                ..match preset {
                    "idam" => BpnetConfig::idam_small(),
                    "idam-m" => BpnetConfig::idam_m_small(),
                    _ => BpnetConfig::idam_fpfh_small(),
                }
            };
            config.size = sizes.size;
            config.edge_channels = sizes.edge_channels;
            if preset != "idam-fpfh" {
                config.emb_dims = sizes.emb_dims;
            }
        }
        p => {
            return Err(format!(
                "--preset {p:?}: expected bpnet, dcp, prnet, idam, idam-m or idam-fpfh"
            ));
        }
    }
    Ok(())
}

pub fn bench_net(args: &BenchNetArgs) -> Result<bool, String> {
    // burn's CPU matmul and loops run on rayon's global pool: size it before first use.
    // SAFETY: single-threaded at this point (before any burn call).
    unsafe { std::env::set_var("RAYON_NUM_THREADS", args.threads.max(1).to_string()) };
    let mut config = BpnetConfig::preset(&args.size)
        .ok_or_else(|| format!("--size {:?}: expected small or reference", args.size))?;
    apply_preset(&mut config, &args.preset)?;
    if let Some(m) = &args.matcher {
        config.matcher = match m.as_str() {
            "sinkhorn" => Matcher::Sinkhorn,
            "softmax" => Matcher::Softmax,
            m => return Err(format!("--matcher {m:?}: expected sinkhorn or softmax")),
        };
    }
    args.widths.apply(&mut config)?;
    config.edge_features = parse_edge_features("--edge-features", &args.edge_features)?;
    if let Some(i) = args.sinkhorn_iters {
        config.sinkhorn.iterations = i.max(1);
    }
    if let Some(a) = args.sinkhorn_absorb {
        config.sinkhorn.absorb_every = a.max(1);
    }
    // The k-NN graph needs k + 1 points; weight files hold inputs to MAX_INPUT_POINTS.
    let (min, max) = (config.k + 1, realreg::net::config::MAX_INPUT_POINTS);
    for (flag, n) in [("--source", args.source), ("--target", args.target)] {
        if !(min..=max).contains(&n) {
            return Err(format!(
                "{flag} {n}: takes {min} to {max} points (this network's k-NN graph has k = {})",
                config.k
            ));
        }
    }
    let start = Instant::now();
    let b = bench_forward(&config, args.source, args.target, args.repeat, &mut || {
        start.elapsed().as_secs_f64() * 1e3
    })
    .map_err(|e| e.to_string())?;
    let mut report = serde_json::to_value(&b).map_err(|e| e.to_string())?;
    if let Some(o) = report.as_object_mut() {
        o.insert("preset".into(), json!(args.preset));
        o.insert(
            "matcher".into(),
            json!(match config.matcher {
                Matcher::Sinkhorn => "sinkhorn",
                Matcher::Softmax => "softmax",
            }),
        );
        o.insert("threads".into(), json!(args.threads.max(1)));
        o.insert("peak_rss_mib".into(), json!(peak_rss_mib()));
    }
    if args.json {
        println!("{report}");
    } else {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
        );
    }
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use realreg::net::{BnMode, NetSize};

    #[test]
    fn width_overrides_make_a_custom_size_and_check_their_counts() {
        let mut c = BpnetConfig::small();
        WidthArgs::default().apply(&mut c).unwrap();
        assert_eq!(c, BpnetConfig::small(), "no override changes nothing");
        let w = WidthArgs {
            emb_dims: Some(128),
            heads: Some(2),
            edge_channels: Some(vec![64, 64, 64, 128]),
        };
        w.apply(&mut c).unwrap();
        assert_eq!((c.emb_dims, c.ff_dims, c.heads), (128, 256, 2));
        assert_eq!(c.edge_channels, [64, 64, 64, 128]);
        assert_eq!(c.size, NetSize::Custom);
        let three = WidthArgs {
            edge_channels: Some(vec![8, 8, 8]),
            ..Default::default()
        };
        let e = three.apply(&mut BpnetConfig::small()).unwrap_err();
        assert!(e.contains("--edge-channels takes four"), "{e}");
    }

    #[test]
    fn the_dcp_preset_is_softmax_running_bn_and_weighted() {
        let mut c = BpnetConfig::small();
        apply_preset(&mut c, "dcp").unwrap();
        assert_eq!(
            (c.matcher, c.bn, c.selection),
            (Matcher::Softmax, BnMode::Running, Selection::Weighted)
        );
        let mut b = BpnetConfig::small();
        apply_preset(&mut b, "bpnet").unwrap();
        assert_eq!((b.matcher, b.bn), (Matcher::Sinkhorn, BnMode::Current));
        let e = apply_preset(&mut b, "idem").unwrap_err();
        assert!(
            e.contains("\"idem\"") && e.contains("bpnet, dcp, prnet, idam, idam-m or idam-fpfh"),
            "{e}"
        );
        let mut i = BpnetConfig::small();
        apply_preset(&mut i, "idam").unwrap();
        let head = i.idam.expect("idam head");
        assert_eq!((i.k, i.bn), (12, BnMode::Running));
        assert_eq!(head.embedding, realreg::net::idam::IdamEmbedding::Gnn);
        apply_preset(&mut i, "idam-m").unwrap();
        let head = i.idam.expect("idam-m head");
        assert_eq!((i.k, i.bn), (20, BnMode::Current));
        assert_eq!(head.embedding, realreg::net::idam::IdamEmbedding::Dgcnn);
        apply_preset(&mut i, "idam-fpfh").unwrap();
        let head = i.idam.expect("idam-fpfh head");
        assert_eq!((i.k, i.emb_dims), (12, 33));
        assert_eq!(head.embedding, realreg::net::idam::IdamEmbedding::Fpfh);
        let mut p = BpnetConfig::reference();
        apply_preset(&mut p, "prnet").unwrap();
        assert!(p.prnet.is_some() && p.bn == realreg::net::BnMode::Running);
        assert_eq!((p.emb_dims, p.edge_channels), (512, [64, 64, 128, 256]));
    }

    #[test]
    fn edge_feature_names_round_trip_and_unknown_ones_are_named() {
        for e in EdgeFeatures::ALL {
            assert_eq!(parse_edge_features("--edge-features", e.name()), Ok(e));
        }
        let err = parse_edge_features("--edge-features", "ppf").unwrap_err();
        assert_eq!(
            err,
            "--edge-features \"ppf\": expected xyz, invariant or chiral"
        );
    }

    #[test]
    fn realism_flags_are_off_by_default_and_checked() {
        let off = RealismArgs {
            occlusion: 0.0,
            sensor: "none".into(),
        };
        assert!(!off.occlusion().unwrap().is_active());
        assert!(!off.sensor().unwrap().is_active());
        let on = RealismArgs {
            occlusion: 0.5,
            sensor: "kinect".into(),
        };
        assert_eq!(on.occlusion().unwrap().probability, 0.5);
        assert_eq!(
            on.sensor().unwrap(),
            realreg::synth::SensorConfig::kinect_like()
        );
        let bad = RealismArgs {
            occlusion: 1.5,
            sensor: "lidar".into(),
        };
        let e = bad.occlusion().unwrap_err();
        assert!(e.contains("--occlusion 1.5") && e.contains("[0, 1]"), "{e}");
        let e = bad.sensor().unwrap_err();
        assert!(
            e.contains("\"lidar\"") && e.contains("none or kinect"),
            "{e}"
        );
    }
}
