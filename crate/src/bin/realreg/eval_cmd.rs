//! `realreg eval bop | render | modelnet`: evaluation commands that print tables and write
//! JSON (and, for BOP, the challenge's result CSV).

use std::path::PathBuf;

use clap::{Args, Subcommand};
use realreg::evaluate::bop::{BopEvalConfig, bop_csv, bop_table, eval_bop};
use realreg::evaluate::pairs::{PairEval, eval_pairs, table_header, table_row};
use realreg::net::Bpnet;
use realreg::register::cli::learned_network;
use realreg::register::{Method, NetRef, Refine, RegisterOptions};
use realreg::synth::{
    Corpus, ModelNetConfig, ModelNetGenerator, PairConfig, PairGenerator, RotationRange, Split,
    TrainingPair,
};
use serde_json::json;

use crate::progress::Progress;

#[derive(Subcommand)]
pub enum EvalCommand {
    /// Every annotated instance of a BOP dataset directory (LM-O, LM, TUD-L, HB, YCB-V).
    Bop(EvalBopArgs),
    /// Rendered depth of held-out meshes (`meshes/split.json`), full rotation range.
    Render(EvalRenderArgs),
    /// ModelNet40 unseen categories, partial-to-partial (the paper's table).
    Modelnet(EvalModelnetArgs),
}

#[derive(Args, Clone)]
pub struct MethodArgs {
    /// icp | icp-plane | icp-multistart | fgr | ransac | teaser | ppf | bpnet | dcp | prnet |
    /// idam | idam-m
    #[arg(long)]
    method: String,
    /// Refinement after the method: icp | icp-flips.
    #[arg(long)]
    refine: Option<String>,
    /// Network weights of a learned method (default: the bundled crate/weights/bpnet-small.rrw,
    /// dcp-small.rrw, prnet-small.rrw, idam-small.rrw or idam-m-small.rrw).
    #[arg(long)]
    weights: Option<PathBuf>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the results here as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Override the weights' selection: hard | ransac | weighted.
    #[arg(long)]
    selection: Option<String>,
    /// Network input points, source,target (default: the weights' own).
    #[arg(long)]
    points: Option<String>,
    /// Ablation of guideline 1 (the paper's Table 4): scale the target by its own extent
    /// instead of the model's scale.
    #[arg(long)]
    no_shared_scale: bool,
    /// Ablation of guideline 5: subsample the normalised clouds without the voxel grid.
    #[arg(long)]
    no_voxel: bool,
    /// Independent subsamplings of the network input; every draw's poses are hypotheses of
    /// `--refine icp-flips` (multi-hypothesis inference).
    #[arg(long, default_value_t = 1)]
    draws: usize,
    /// RANSAC's form: lo (local optimisation of the 16 best distinct poses, ranked by view
    /// score when the viewpoint is known; the default) | open3d (Open3D's: the best hypothesis
    /// by fitness).
    #[arg(long)]
    ransac: Option<String>,
    /// How a learned method picks its coarse pose among its hypotheses (its RANSAC poses of
    /// every draw): icp (the one ICP takes to the best view score) | view (the best view
    /// score as it stands) | first (the network's first pose, the paper's single pass).
    /// Default icp.
    #[arg(long)]
    verify: Option<String>,
}

impl MethodArgs {
    fn method(&self) -> Result<Method, String> {
        self.method.parse().map_err(|e| format!("--method: {e}"))
    }

    fn refine(&self) -> Result<Option<Refine>, String> {
        self.refine
            .as_deref()
            .map(|r| r.parse().map_err(|e| format!("--refine: {e}")))
            .transpose()
    }

    fn ransac(&self) -> Result<realreg::register::RansacMode, String> {
        crate::register_cmd::parse_or_default(self.ransac.as_deref(), "--ransac")
    }

    fn verify(&self) -> Result<realreg::register::Verify, String> {
        crate::register_cmd::parse_or_default(self.verify.as_deref(), "--verify")
    }

    fn selection(&self) -> Result<Option<realreg::net::Selection>, String> {
        self.selection
            .as_deref()
            .map(crate::net_cmd::parse_selection)
            .transpose()
    }

    fn ablation(&self) -> realreg::prep::PrepAblation {
        realreg::prep::PrepAblation {
            shared_scale: !self.no_shared_scale,
            voxelise: !self.no_voxel,
        }
    }

    fn points(&self) -> Result<Option<(usize, usize)>, String> {
        self.points
            .as_deref()
            .map(realreg::register::cli::parse_points)
            .transpose()
    }

    /// The network of a learned method and its weights file.
    fn load_net(&self) -> Result<Option<(Bpnet, PathBuf)>, String> {
        learned_network(self.method()?, self.weights.as_deref(), self.selection()?)
    }

    fn label(&self) -> String {
        let mut s = self.method.clone();
        if let Some(r) = &self.refine {
            s.push_str(&format!(" + {r}"));
        }
        if let Some(r) = self.ransac.as_deref().filter(|r| *r != "lo") {
            s.push_str(&format!(" (ransac {r})"));
        }
        if let Ok(v) = self.verify()
            && v != realreg::register::Verify::default()
            && self.method().is_ok_and(|m| m.is_learned())
        {
            s.push_str(&format!(" (verify {v})"));
        }
        s
    }

    /// Checks what can be checked before the evaluation runs, so a mistake costs no run:
    /// flags the method would ignore (refused), the weights file
    /// (loaded once), `--points`, `--draws`, and that the output files' folders exist.
    fn check(&self, outputs: &[Option<&std::path::Path>]) -> Result<(), String> {
        let given = realreg::register::cli::MethodFlags {
            weights: self.weights.is_some(),
            points: self.points.is_some(),
            selection: self.selection.is_some(),
            draws: self.draws,
            verify: self.verify.is_some(),
            ransac: self.ransac.is_some(),
            init: false,
        };
        realreg::register::cli::check_method_flags(self.method()?, given)?;
        if let Some((net, _)) = self.load_net()? {
            realreg::register::cli::net_input(net.config().input, self.points()?)?;
        }
        for p in outputs
            .iter()
            .flatten()
            .chain([&self.json.as_deref()].into_iter().flatten())
        {
            if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty())
                && !dir.is_dir()
            {
                return Err(format!(
                    "cannot write {}: the folder {} does not exist",
                    p.display(),
                    dir.display()
                ));
            }
        }
        Ok(())
    }

    fn write_json(&self, v: &serde_json::Value) -> Result<(), String> {
        if let Some(p) = &self.json {
            let text = serde_json::to_string_pretty(v).map_err(|e| e.to_string())?;
            std::fs::write(p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))?;
        }
        Ok(())
    }
}

#[derive(Args)]
pub struct EvalBopArgs {
    /// BOP dataset root (holds models/ and test/).
    #[arg(long)]
    root: PathBuf,
    #[arg(long)]
    scene: Option<u32>,
    #[arg(long)]
    im: Option<u32>,
    #[arg(long)]
    obj: Option<u32>,
    #[command(flatten)]
    m: MethodArgs,
    /// The paper's real-data protocol: at least --min-points target points and visible
    /// fraction at least --min-visib.
    #[arg(long)]
    paper_filter: bool,
    #[arg(long, default_value_t = 4096)]
    min_points: usize,
    #[arg(long, default_value_t = 0.9)]
    min_visib: f32,
    /// Write the BOP challenge result CSV here.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// A BOP target list: only its objects of its images are evaluated, at most its
    /// inst_count (most visible) instances of each (default: ROOT/test_targets_bop19.json
    /// when the dataset has one).
    #[arg(long, conflicts_with = "all_instances")]
    targets: Option<PathBuf>,
    /// Every annotated instance, whatever the dataset's target list says.
    #[arg(long)]
    all_instances: bool,
}

pub fn eval(cmd: &EvalCommand) -> Result<bool, String> {
    match cmd {
        EvalCommand::Bop(a) => bop(a),
        EvalCommand::Render(a) => render(a),
        EvalCommand::Modelnet(a) => modelnet(a),
    }
}

fn bop(a: &EvalBopArgs) -> Result<bool, String> {
    a.m.check(&[a.csv.as_deref()])?;
    if a.paper_filter && !(0.0..=1.0).contains(&a.min_visib) {
        return Err(format!(
            "--min-visib {}: a visible fraction, 0 to 1",
            a.min_visib
        ));
    }
    let cfg = BopEvalConfig {
        root: a.root.clone(),
        scene: a.scene,
        im: a.im,
        obj: a.obj,
        method: a.m.method()?,
        refine: a.m.refine()?,
        weights: a.m.weights.clone(),
        selection: a.m.selection()?,
        points: a.m.points()?,
        seed: a.m.seed,
        min_target_points: a.paper_filter.then_some(a.min_points),
        min_visib_fract: a.paper_filter.then_some(a.min_visib),
        ablation: a.m.ablation(),
        draws: a.m.draws,
        ransac: a.m.ransac()?,
        verify: a.m.verify()?,
        targets: match (&a.targets, a.all_instances) {
            (Some(t), _) => Some(t.clone()),
            (None, true) => None,
            (None, false) => realreg::evaluate::bop::bop19_targets(&a.root),
        },
    };
    let mut bar = Progress::new("eval bop", 0);
    let e = eval_bop(&cfg, &mut |done, total| bar.update(done, total, ""))?;
    bar.finish();
    if e.instances.is_empty() {
        let f = &e.filters;
        return Err(format!(
            "no instance to evaluate: {} annotated instances match --scene/--im/--obj ({} \
             annotated images have no depth file){}{}",
            f.annotated,
            f.images_without_depth,
            match &cfg.targets {
                Some(t) if f.not_targets > 0 => format!(
                    ", {} are not in the target list {} (--all-instances evaluates them)",
                    f.not_targets,
                    t.display()
                ),
                _ => String::new(),
            },
            if a.paper_filter {
                format!(
                    ", the paper filter removed {} by visibility and {} by target points",
                    f.removed_visib_fract, f.removed_target_points
                )
            } else {
                String::new()
            }
        ));
    }
    if let Some(err) = e
        .instances
        .iter()
        .map(|i| i.error.as_ref())
        .collect::<Option<Vec<_>>>()
    {
        // Every instance failed: a setup problem (e.g. no depth image), not a result.
        return Err(format!(
            "every instance failed ({}); the first: {}",
            err.len(),
            err[0]
        ));
    }
    print!("{}", bop_table(&e));
    if let Some(t) = cfg.targets.as_ref().filter(|_| e.filters.not_targets > 0) {
        println!(
            "target list {}: {} annotated instances not in it were left out (--all-instances \
             evaluates them)",
            t.display(),
            e.filters.not_targets
        );
    }
    if a.paper_filter {
        let f = &e.filters;
        println!(
            "paper filter: {} annotated, {} removed by visib_fract < {}, {} by < {} target points",
            f.annotated, f.removed_visib_fract, a.min_visib, f.removed_target_points, a.min_points
        );
    }
    a.m.write_json(&serde_json::to_value(&e).map_err(|e| e.to_string())?)?;
    if let Some(p) = &a.csv {
        std::fs::write(p, bop_csv(&e)).map_err(|e| format!("cannot write {}: {e}", p.display()))?;
    }
    Ok(true)
}

#[derive(Args)]
pub struct EvalRenderArgs {
    /// Mesh split of `meshes/split.json`: test_unseen_categories | test_industrial_cad | …
    #[arg(long, default_value = "test_unseen_categories")]
    split: String,
    /// Pairs to evaluate.
    #[arg(long, default_value_t = 100)]
    count: usize,
    #[command(flatten)]
    m: MethodArgs,
    #[command(flatten)]
    realism: crate::net_cmd::RealismArgs,
    /// Shared data directory.
    #[arg(long, default_value = "../shared/data")]
    data: PathBuf,
}

fn run_pairs(m: &MethodArgs, pairs: &[TrainingPair], title: &str) -> Result<PairEval, String> {
    let (net, weights) = m.load_net()?.unzip();
    let device = realreg::net::cpu();
    let prepare = net
        .as_ref()
        .map(|n| realreg::register::cli::net_input(n.config().input, m.points()?))
        .transpose()?
        .map(|input| realreg::prep::PrepareConfig {
            ablation: m.ablation(),
            draws: m.draws.max(1),
            ..input.prepare_config(m.seed)
        });
    let net_ref = match (&net, &prepare) {
        (Some(n), Some(p)) => Some(NetRef {
            net: n,
            device: &device,
            prepare: p,
        }),
        _ => None,
    };
    let opts = RegisterOptions {
        method: m.method()?,
        refine: m.refine()?,
        seed: m.seed,
        ransac: m.ransac()?,
        verify: m.verify()?,
        ..Default::default()
    };
    let mut bar = Progress::new(title, pairs.len());
    let e = eval_pairs(pairs, &opts, net_ref, &mut |d, t| bar.update(d, t, ""));
    bar.finish();
    let weights = weights.map(|p| p.display().to_string());
    println!("{}", table_header());
    if m.refine.is_some() {
        println!("{}", table_row(&format!("{} (coarse)", m.method), &e, true));
    }
    println!("{}", table_row(&m.label(), &e, false));
    // ADD-S is in the JSON only: on a whole model cloud it passes nearly any pose near the
    // right place (BENCHMARKS.md), so it says little about symmetric objects here.
    println!(
        "ADD-0.1d of the model cloud: {:.2}{}",
        e.add_ok,
        if m.refine.is_some() {
            format!(" ({:.2} coarse)", e.coarse_add_ok)
        } else {
            String::new()
        }
    );
    println!(
        "{} pairs, median rotation error {:.1}°, median translation error {:.3} (normalised \
         units: the model in [-1, 1]³), {} failures, median {:.0} ms{}",
        e.pairs,
        e.median_rot_err_deg,
        e.median_trans_err,
        e.failures,
        e.median_time_ms,
        weights
            .as_ref()
            .map_or(String::new(), |w| format!(", weights {w}"))
    );
    let mut v = serde_json::to_value(&e).map_err(|e| e.to_string())?;
    if let Some(o) = v.as_object_mut() {
        o.insert("method".into(), json!(m.method));
        o.insert("refine".into(), json!(m.refine));
        o.insert("weights".into(), json!(weights));
        o.insert("protocol".into(), json!(title));
        // Both clouds of a pair live in the model's normalised frame (guideline 1).
        o.insert(
            "translation_unit".into(),
            json!("normalised: the model fitted into [-1, 1]^3"),
        );
    }
    m.write_json(&v)?;
    Ok(e)
}

fn render(a: &EvalRenderArgs) -> Result<bool, String> {
    if a.count == 0 {
        return Err("--count must be at least 1".to_owned());
    }
    crate::check_data_dir(&a.data)?;
    a.m.check(&[])?;
    let corpus = Corpus::from_split(&a.data, &a.split).map_err(|e| e.to_string())?;
    let (corpus, _) = corpus.skip_broken().map_err(|e| e.to_string())?;
    // Observations as dense as the reference's training input; every method prepares them
    // its own way (the network to the input its weights were trained on).
    let cfg = PairConfig {
        rotation: RotationRange::Full,
        seed: a.m.seed ^ 0xE7A1_0000,
        occlusion: a.realism.occlusion()?,
        sensor: a.realism.sensor()?,
        ..PairConfig::default()
    };
    let mut g = PairGenerator::new(corpus, cfg).map_err(|e| e.to_string())?;
    let pairs = (0..a.count)
        .map(|_| g.next_pair())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    run_pairs(&a.m, &pairs, &format!("eval render {}", a.split))?;
    Ok(true)
}

#[derive(Args)]
pub struct EvalModelnetArgs {
    /// 45 (DCP's [0°, 45°] Euler range) | full (the paper's headline table).
    #[arg(long, default_value = "full")]
    range: String,
    #[arg(long, default_value_t = 200)]
    count: usize,
    #[command(flatten)]
    m: MethodArgs,
    /// ModelNet40 directory (modelnet40_normal_resampled layout).
    #[arg(
        long,
        default_value = "../shared/data/modelnet40_normal_resampled_subset"
    )]
    root: PathBuf,
}

fn modelnet(a: &EvalModelnetArgs) -> Result<bool, String> {
    let rotation = match a.range.as_str() {
        "45" => RotationRange::ModelNet45,
        "full" => RotationRange::Full,
        r => return Err(format!("--range {r:?}: expected 45 or full")),
    };
    if a.count == 0 {
        return Err("--count must be at least 1".to_owned());
    }
    a.m.check(&[])?;
    let cfg = ModelNetConfig {
        rotation,
        seed: a.m.seed,
        ..ModelNetConfig::default()
    };
    let g = ModelNetGenerator::open_unseen(&a.root, Split::Test, cfg).map_err(|e| e.to_string())?;
    let pairs = (0..a.count)
        .map(|i| g.pair_at(i))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    run_pairs(&a.m, &pairs, &format!("eval modelnet {}", a.range))?;
    Ok(true)
}
