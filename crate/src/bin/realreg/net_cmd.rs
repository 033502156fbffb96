//! `realreg train` (BPNet on rendered pairs, in the background with checkpoints and a log)
//! and `realreg bench net` (forward time, FLOPs, parameters, peak memory).

use std::path::PathBuf;
use std::time::Instant;

use burn::module::Module;
use clap::Args;
use glam::Vec3;
use realreg::net::{BnMode, Bpnet, BpnetConfig, Matcher, Selection, cpu};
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
    #[arg(long)]
    json: bool,
}

/// Points on a unit-ish blob (deterministic): timing does not depend on the values.
fn blob(n: usize, phase: f32) -> Vec<Vec3> {
    (0..n)
        .map(|i| {
            let f = i as f32 * 0.618_034 + phase;
            let z = 2.0 * ((i as f32 + 0.5) / n as f32) - 1.0;
            let r = (1.0 - z * z).sqrt();
            Vec3::new(r * (f * 6.283).cos(), r * (f * 6.283).sin(), z)
        })
        .collect()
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
    let device = cpu();
    device.seed(0);
    let net = Bpnet::new(&config, &device).map_err(|e| e.to_string())?;
    let (s, t) = (blob(args.source, 0.0), blob(args.target, 0.3));
    let (st, tt) = Bpnet::pair_tensors(&s, &t, &device);
    let mut times = Vec::new();
    for i in 0..=args.repeat.max(1) {
        let t0 = Instant::now();
        let out = net.forward(st.clone(), tt.clone());
        let _ = out.into_data();
        if i > 0 {
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(f64::total_cmp);
    let forward_ms = times[times.len() / 2];
    let flops = config.flops(args.source, args.target);
    let report = json!({
        "preset": args.preset, "size": args.size, "matcher": args.matcher,
        "forward_ms": forward_ms,
        "forward_ms_min": times[0],
        "gflops_per_pair": flops / 1e9,
        "gflops_per_s": flops / 1e9 / (forward_ms / 1e3),
        "params": net.num_params(),
        "peak_rss_mib": peak_rss_mib(),
        "threads": args.threads.max(1),
        "points": [args.source, args.target],
        "repeat": times.len(),
    });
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
