//! `realreg`: the native command-line tool (feature `cli`).
//!
//! `realreg bop-check [--data DIR] [--scene N] [--image N]` checks a BOP frame's ground
//! truth against its measured depth (see `realreg::io::bop::check_gt_alignment`) and exits
//! 0 when every object with visib_fract above the threshold passes, 1 when one fails, and
//! 2 on an error (printed, never a panic).
//!
//! `realreg synth --protocol render|modelnet [--corpus SPEC] [--count N] [--seed K]
//! [--png OUT.png] [--json]` makes synthetic training pairs on one thread, prints their
//! throughput and writes the first pair's depth map and clouds (`realreg::synth::cli`).
//!
//! `realreg register --model MESH (--target CLOUD | --depth D.png --camera K.json [--mask
//! M.png] | --bop ROOT --scene S --im I --obj O) [--init POSE.json] --method NAME [--refine
//! icp] [--voxel V] [--max-corr D] [--iters N] [--seed K] [--repeat N] --json` registers a
//! model to an observation and prints the pose as JSON (`register_cmd`, `realreg::register::cli`);
//! `--method bpnet [--weights W.rrw]` runs the network.
//!
//! `realreg train --out DIR [--size small|reference] [--iterations N] [--batch B] …` trains
//! BPNet on rendered pairs, resuming from `DIR/checkpoint` (`net_cmd`, `realreg::train::run`);
//! `realreg bench net --preset bpnet --size small|reference --json` times one forward pass.
//!
//! `realreg average --out W.rrw A.rrw B.rrw …` writes the element-wise mean of weights files of
//! one network (`realreg::net::average`).

mod eval_cmd;
mod net_cmd;
mod plot_cmd;
mod ppf_cmd;
mod progress;
mod register_cmd;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::{Args, Parser, Subcommand};
use realreg::io::bop::{
    BopDataset, GtCheck, GtCheckOptions, MaskSource, Verdict, check_gt_alignment,
};

#[derive(Parser)]
#[command(
    name = "realreg",
    version,
    about = "3D object registration on real depth data"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Check a BOP frame's ground-truth poses against its depth image.
    BopCheck(BopCheckArgs),
    /// Make synthetic training pairs and report their throughput (one thread).
    Synth(SynthCliArgs),
    /// Register a model mesh to an observation; print the pose (BOP names) as JSON.
    Register(register_cmd::RegisterCliArgs),
    /// Train BPNet on rendered pairs (checkpoints, resume, log.jsonl in --out).
    Train(net_cmd::TrainArgs),
    /// Benchmarks: `bench net` (forward time, FLOPs, parameters, peak memory), `bench train`,
    /// `bench ppf`.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Draw a training log's loss and validation curves (PNG or SVG).
    Plot(plot_cmd::PlotArgs),
    /// Average weights files of one network (e.g. a run's checkpoints) into one.
    Average(net_cmd::AverageArgs),
    /// Evaluation tables: `eval bop`, `eval render`, `eval modelnet`.
    #[command(subcommand)]
    Eval(eval_cmd::EvalCommand),
}

#[derive(Subcommand)]
enum BenchCommand {
    /// One forward pass of the network on 1024 source / 768 target points.
    Net(net_cmd::BenchNetArgs),
    /// Full training steps (forward, NLL, backward, Adam) on rendered pairs, by phase.
    Train(net_cmd::BenchTrainArgs),
    /// PPF per object of a BOP image: model-table build and matching timed separately.
    Ppf(ppf_cmd::BenchPpfArgs),
}

#[derive(Args)]
struct SynthCliArgs {
    /// render (depth maps of corpus meshes) or modelnet (ModelNet40 partial-to-partial).
    #[arg(long, default_value = "render")]
    protocol: String,
    /// Mesh corpus spec (render protocol), e.g. procedural, split:train, dir:PATH.
    #[arg(long, default_value = "procedural")]
    corpus: String,
    /// Pairs to make.
    #[arg(long, default_value_t = 100)]
    count: usize,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the first pair's depth map here (8-bit PNG) and its clouds beside it
    /// (OUT.src.ply, OUT.tgt.ply).
    #[arg(long)]
    png: Option<PathBuf>,
    /// Print one JSON line instead of text.
    #[arg(long)]
    json: bool,
    /// Shared data directory (corpus splits, ModelNet subset).
    #[arg(long, default_value = "../shared/data")]
    data: PathBuf,
}

#[derive(Args)]
struct BopCheckArgs {
    /// BOP dataset root (holds models/ and test/).
    #[arg(long, default_value = "../shared/data/bop_lmo_sample")]
    data: PathBuf,
    /// Scene id.
    #[arg(long, default_value_t = 2)]
    scene: u32,
    /// Image id.
    #[arg(long, default_value_t = 3)]
    image: u32,
    /// Objects pass with a median target-to-surface distance below this (mm).
    #[arg(long, default_value_t = 5.0)]
    max_median_mm: f32,
    /// Objects with visib_fract at or below this are reported but not judged.
    #[arg(long, default_value_t = 0.9)]
    min_visib_fract: f32,
    /// Surface samples per model for the distance queries.
    #[arg(long, default_value_t = 100_000)]
    surface_samples: usize,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::BopCheck(args) => bop_check(&args),
        Command::Synth(args) => synth(&args),
        Command::Register(args) => register_cmd::register(&args),
        Command::Train(args) => net_cmd::train(&args),
        Command::Bench(BenchCommand::Net(args)) => net_cmd::bench_net(&args),
        Command::Bench(BenchCommand::Train(args)) => net_cmd::bench_train(&args),
        Command::Bench(BenchCommand::Ppf(args)) => ppf_cmd::bench_ppf(&args),
        Command::Eval(cmd) => eval_cmd::eval(&cmd),
        Command::Plot(args) => plot_cmd::plot(&args),
        Command::Average(args) => net_cmd::average(&args),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
    }
}

/// `--data DIR` must be a folder: the default `../shared/data` is relative to the current one,
/// so a command run from elsewhere otherwise reports a missing `split.json` deep inside it.
pub(crate) fn check_data_dir(dir: &std::path::Path) -> Result<(), String> {
    if dir.is_dir() {
        Ok(())
    } else {
        Err(format!(
            "--data {}: no such folder (the shared data directory; the default ../shared/data \
             is relative to the current folder)",
            dir.display()
        ))
    }
}

fn synth(args: &SynthCliArgs) -> Result<bool, String> {
    use realreg::synth::cli::{SynthArgs, run};
    let synth_args = SynthArgs {
        protocol: args.protocol.parse().map_err(|e| format!("{e}"))?,
        corpus: args.corpus.clone(),
        count: args.count,
        seed: args.seed,
        png: args.png.clone(),
        data_dir: args.data.clone(),
        modelnet_dir: None,
    };
    let start = Instant::now();
    let summary =
        run(&synth_args, &mut || start.elapsed().as_secs_f64()).map_err(|e| e.to_string())?;
    println!(
        "{}",
        if args.json {
            summary.to_json()
        } else {
            summary.to_text()
        }
    );
    Ok(true)
}

fn bop_check(args: &BopCheckArgs) -> Result<bool, String> {
    if !args.data.is_dir() {
        return Err(format!(
            "BOP dataset directory {} does not exist (pass --data DIR)",
            args.data.display()
        ));
    }
    if args.surface_samples == 0 {
        return Err("--surface-samples must be at least 1".to_owned());
    }
    if !(args.max_median_mm.is_finite() && args.max_median_mm > 0.0) {
        return Err(format!(
            "--max-median-mm {}: must be a finite number above 0",
            args.max_median_mm
        ));
    }
    let dataset = BopDataset::new(&args.data);
    let options = GtCheckOptions {
        surface_samples: args.surface_samples,
        max_median: args.max_median_mm,
        min_visib_fract: args.min_visib_fract,
        ..Default::default()
    };
    let start = Instant::now();
    let check = check_gt_alignment(&dataset, args.scene, args.image, &options)
        .map_err(|e| e.to_string())?;
    let elapsed = start.elapsed();
    print_loaded(&dataset, &check);
    let passed = print_table(&check, &options);
    println!(
        "checked {} objects in {:.2} s",
        check.objects.len(),
        elapsed.as_secs_f64()
    );
    Ok(passed)
}

fn print_loaded(dataset: &BopDataset, check: &GtCheck) {
    let k = check.camera;
    println!("dataset   {}", dataset.root.display());
    println!(
        "scene {} image {}: {}×{} depth, {} valid pixels ({:.1}%), depth_scale {}",
        check.scene_id,
        check.im_id,
        check.width,
        check.height,
        check.valid_depth_pixels,
        100.0 * check.valid_depth_pixels as f64 / (check.width * check.height).max(1) as f64,
        check.depth_scale
    );
    println!("K         fx {} fy {} cx {} cy {}", k.fx, k.fy, k.cx, k.cy);
    println!();
    println!(
        "{:>4} {:>6} {:>9} {:>7} {:>9} {:>10} {:>8} {:>8} {:>8} {:>8}  mask",
        "gt",
        "obj_id",
        "diam mm",
        "visib",
        "triangles",
        "silhouette",
        "BOP all",
        "mask px",
        "BOP vis",
        "points"
    );
    for o in &check.objects {
        let source = match &o.mask_source {
            MaskSource::File(p) => format!("file {}", p.display()),
            MaskSource::Estimated => "estimated (no mask_visib)".to_owned(),
        };
        let diameter = o
            .diameter
            .map_or_else(|| "-".to_owned(), |d| format!("{d:.1}"));
        let gt = |f: fn(&realreg::io::bop::GtInfo) -> u64| {
            o.gt_info
                .as_ref()
                .map_or_else(|| "-".to_owned(), |i| f(i).to_string())
        };
        println!(
            "{:>4} {:>6} {:>9} {:>7.3} {:>9} {:>10} {:>8} {:>8} {:>8} {:>8}  {source}",
            o.gt_idx,
            o.obj_id,
            diameter,
            o.visib_fract,
            o.triangles,
            o.silhouette_pixels,
            gt(|i| i.px_count_all),
            o.mask_pixels,
            gt(|i| i.px_count_visib),
            o.stats.target_points
        );
    }
}

/// Prints the verdicts; true when the image passes.
fn print_table(check: &GtCheck, options: &GtCheckOptions) -> bool {
    println!();
    println!(
        "ground-truth check: median distance of back-projected depth (visible mask) to the posed model surface"
    );
    println!(
        "{:>6} {:>7} {:>8} {:>12} {:>10}  verdict",
        "obj_id", "visib", "points", "median mm", "p90 mm"
    );
    let mm = |d: Option<f32>| d.map_or_else(|| "-".to_owned(), |d| format!("{d:.2}"));
    for o in &check.objects {
        let verdict = match o.verdict {
            Verdict::Pass => "PASS".to_owned(),
            Verdict::Fail => format!("FAIL (median ≥ {} mm)", options.max_median),
            Verdict::NotJudged => format!("- (visib ≤ {})", options.min_visib_fract),
        };
        println!(
            "{:>6} {:>7.3} {:>8} {:>12} {:>10}  {verdict}",
            o.obj_id,
            o.visib_fract,
            o.stats.target_points,
            mm(o.stats.median_distance),
            mm(o.stats.p90_distance)
        );
    }
    let judged = check
        .objects
        .iter()
        .filter(|o| o.verdict != Verdict::NotJudged)
        .count();
    let failed = check
        .objects
        .iter()
        .filter(|o| o.verdict == Verdict::Fail)
        .count();
    let passed = check.passed();
    println!();
    if passed {
        println!(
            "PASS: {judged} judged objects, all with median < {} mm",
            options.max_median
        );
    } else if judged == 0 {
        println!(
            "FAIL: no object has visib_fract > {}",
            options.min_visib_fract
        );
    } else {
        println!(
            "FAIL: {failed} of {judged} judged objects have median ≥ {} mm",
            options.max_median
        );
    }
    passed
}
