//! `realreg train` (BPNet on rendered pairs, in the background with checkpoints and a log)
//! and `realreg bench net` (forward time, FLOPs, parameters, peak memory).

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use realreg::net::bench::bench_forward;
use realreg::net::{BnMode, BpnetConfig, Matcher, Selection};
use realreg::train::OptimConfig;
use realreg::train::run::{RunConfig, run};
use serde_json::json;

#[derive(Args)]
pub struct TrainArgs {
    /// Output directory (log.jsonl, checkpoint/, weights.rrw); an existing checkpoint there
    /// is resumed.
    #[arg(long)]
    out: PathBuf,
    /// Network size: small | reference.
    #[arg(long, default_value = "small")]
    size: String,
    /// Stop at this many iterations in total.
    #[arg(long, default_value_t = 30_000)]
    iterations: usize,
    /// Pairs per batch.
    #[arg(long, default_value_t = 8)]
    batch: usize,
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    #[arg(long, default_value_t = 1e-4)]
    weight_decay: f64,
    /// Batch norm statistics: current | running (the ablation).
    #[arg(long, default_value = "current")]
    bn: String,
    /// Validate every N iterations on held-out pairs of unseen meshes.
    #[arg(long, default_value_t = 200)]
    validate_every: usize,
    #[arg(long, default_value_t = 48)]
    val_pairs: usize,
    #[arg(long, default_value_t = 50)]
    checkpoint_every: usize,
    #[arg(long, default_value_t = 10)]
    log_every: usize,
    /// Stop (after a checkpoint) when this invocation has run this many seconds.
    #[arg(long)]
    time_limit: Option<f64>,
    /// Shared data directory (meshes/split.json).
    #[arg(long, default_value = "../shared/data")]
    data: PathBuf,
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

pub fn train(args: &TrainArgs) -> Result<bool, String> {
    let mut net = BpnetConfig::preset(&args.size)
        .ok_or_else(|| format!("--size {:?}: expected small or reference", args.size))?;
    net.bn = match args.bn.as_str() {
        "current" => BnMode::Current,
        "running" => BnMode::Running,
        other => return Err(format!("--bn {other:?}: expected current or running")),
    };
    let mut cfg = RunConfig::new(args.out.clone(), args.data.clone());
    cfg.net = net;
    cfg.optim = OptimConfig {
        batch: args.batch,
        learning_rate: args.lr,
        weight_decay: args.weight_decay,
    };
    cfg.iterations = args.iterations;
    cfg.validate_every = args.validate_every.max(1);
    cfg.val_pairs = args.val_pairs;
    cfg.checkpoint_every = args.checkpoint_every.max(1);
    cfg.log_every = args.log_every.max(1);
    cfg.time_limit_s = args.time_limit;
    cfg.seed = args.seed;
    let last = run(&cfg, &mut |line| eprintln!("{line}")).map_err(|e| e.to_string())?;
    if let Some(v) = last {
        println!("{v}");
    }
    Ok(true)
}

#[derive(Args)]
pub struct BenchNetArgs {
    /// The model: bpnet.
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
    /// softmax | sinkhorn.
    #[arg(long, default_value = "sinkhorn")]
    matcher: String,
    /// Override the preset's embedding width d (FF = 2d) — for choosing sizes.
    #[arg(long)]
    emb_dims: Option<usize>,
    /// Override the preset's attention heads.
    #[arg(long)]
    heads: Option<usize>,
    /// Override the preset's DGCNN edge channels, e.g. 32,32,32,64.
    #[arg(long, value_delimiter = ',')]
    edge: Option<Vec<usize>>,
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

pub fn bench_net(args: &BenchNetArgs) -> Result<bool, String> {
    if args.preset != "bpnet" {
        return Err(format!(
            "--preset {:?}: only bpnet is available",
            args.preset
        ));
    }
    // burn's CPU matmul and loops run on rayon's global pool: size it before first use.
    // SAFETY: single-threaded at this point (before any burn call).
    unsafe { std::env::set_var("RAYON_NUM_THREADS", args.threads.max(1).to_string()) };
    let mut config = BpnetConfig::preset(&args.size)
        .ok_or_else(|| format!("--size {:?}: expected small or reference", args.size))?;
    config.matcher = match args.matcher.as_str() {
        "sinkhorn" => Matcher::Sinkhorn,
        "softmax" => Matcher::Softmax,
        m => return Err(format!("--matcher {m:?}: expected sinkhorn or softmax")),
    };
    config.selection = Selection::Hard;
    if let Some(d) = args.emb_dims {
        (config.emb_dims, config.ff_dims) = (d, 2 * d);
        config.size = realreg::net::NetSize::Custom;
    }
    if let Some(h) = args.heads {
        config.heads = h;
        config.size = realreg::net::NetSize::Custom;
    }
    if let Some(e) = &args.edge {
        config.edge_channels = e
            .as_slice()
            .try_into()
            .map_err(|_| "--edge takes four channel counts".to_owned())?;
        config.size = realreg::net::NetSize::Custom;
    }
    let start = Instant::now();
    let b = bench_forward(&config, args.source, args.target, args.repeat, &mut || {
        start.elapsed().as_secs_f64() * 1e3
    })
    .map_err(|e| e.to_string())?;
    let mut report = serde_json::to_value(&b).map_err(|e| e.to_string())?;
    if let Some(o) = report.as_object_mut() {
        o.insert("preset".into(), json!(args.preset));
        o.insert("matcher".into(), json!(args.matcher));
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
