//! `realreg register`: register a model mesh to an observation and print the pose as JSON
//! (BOP names; see `realreg::register::cli`).
//!
//! ```text
//! realreg register ( --model MESH (.ply .obj .stl .off)
//!         ( --target CLOUD (.ply .pcd) | --depth D.png --camera K.json [--mask M.png] )
//!     | [--model MESH] --bop ROOT --scene S --im I --obj O )
//!     [--init POSE.json] --method icp|icp-plane|icp-multistart|fgr|ransac|teaser|ppf|bpnet|dcp|prnet|idam|idam-m
//!     [--weights W.rrw] [--refine icp] [--voxel V] [--max-corr D] [--iters N] [--seed K] [--repeat N] --json
//! ```

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use realreg::io::bop::BopDataset;
use realreg::register::cli::{RegisterArgs, TargetSource, run};

#[derive(Args)]
pub struct RegisterCliArgs {
    /// Model mesh (.ply .obj .stl .off), in the observation's unit (with --bop, default: the
    /// dataset's models/obj_OOOOOO.ply).
    #[arg(long, required_unless_present = "bop")]
    model: Option<PathBuf>,
    /// Observed cloud (.ply .pcd), camera frame.
    #[arg(long, conflicts_with_all = ["depth", "bop"])]
    target: Option<PathBuf>,
    /// 16-bit depth PNG (with --camera).
    #[arg(long, requires = "camera", conflicts_with = "bop")]
    depth: Option<PathBuf>,
    /// Camera JSON: {"cam_K": [9], "depth_scale": s} (a BOP scene_camera.json entry).
    #[arg(long, requires = "depth")]
    camera: Option<PathBuf>,
    /// Mask PNG for --depth (non-zero pixels are the object).
    #[arg(long, requires = "depth")]
    mask: Option<PathBuf>,
    /// BOP dataset root (with --scene, --im, --obj).
    #[arg(long, requires_all = ["scene", "im", "obj"])]
    bop: Option<PathBuf>,
    #[arg(long, requires = "bop")]
    scene: Option<u32>,
    #[arg(long, requires = "bop")]
    im: Option<u32>,
    #[arg(long, requires = "bop")]
    obj: Option<u32>,
    /// Which of the image's instances of --obj (0: the first, in scene_gt.json's order).
    #[arg(long, requires = "bop", default_value_t = 0)]
    instance: usize,
    /// Start pose {"cam_R_m2c": [9], "cam_t_m2c": [3]} (ICP methods).
    #[arg(long)]
    init: Option<PathBuf>,
    /// icp|icp-plane|icp-multistart|fgr|ransac|teaser|ppf|bpnet|dcp|prnet|idam|idam-m
    #[arg(long)]
    method: String,
    /// Network weights of a learned method (default: the bundled
    /// crate/weights/bpnet-small.rrw or $REALREG_WEIGHTS; for dcp, prnet, idam and idam-m
    /// crate/weights/dcp-small.rrw, prnet-small.rrw, idam-small.rrw, idam-m-small.rrw).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Override the weights' selection (bpnet): hard | ransac | weighted.
    #[arg(long)]
    selection: Option<String>,
    /// Network input points, source,target (bpnet; default: the sizes its weights were
    /// trained at, e.g. 256,192; the voxel scales with √(points)).
    #[arg(long)]
    points: Option<String>,
    /// Refinement after the method: icp | icp-flips.
    #[arg(long)]
    refine: Option<String>,
    /// Where the camera is in the target's frame: origin | unknown | X,Y,Z (default: origin
    /// for depth and BOP targets, unknown for cloud files). The refinement fits the model's
    /// side that faces it.
    #[arg(long, allow_hyphen_values = true)]
    viewpoint: Option<String>,
    /// Independent subsamplings of a learned method's input; every draw's poses are
    /// hypotheses of `--refine icp-flips` (multi-hypothesis inference).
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
    /// Voxel size (model units; default 0.03 × model diameter).
    #[arg(long, allow_negative_numbers = true)]
    voxel: Option<f32>,
    /// Correspondence distance (model units; default from the voxel size).
    #[arg(long, allow_negative_numbers = true)]
    max_corr: Option<f32>,
    /// Iteration cap of the method.
    #[arg(long, allow_negative_numbers = true)]
    iters: Option<usize>,
    /// Seed (surface sampling, randomised methods).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    seed: u64,
    /// Time this many registrations and report the medians.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    repeat: usize,
    /// Print the JSON report (one line).
    #[arg(long)]
    json: bool,
}

pub fn register(args: &RegisterCliArgs) -> Result<bool, String> {
    let target = match (&args.target, &args.depth, &args.bop) {
        (Some(t), None, None) => TargetSource::Cloud(t.clone()),
        (None, Some(d), None) => TargetSource::Depth {
            depth: d.clone(),
            camera: args.camera.clone().ok_or("--depth needs --camera")?,
            mask: args.mask.clone(),
        },
        (None, None, Some(root)) => TargetSource::Bop {
            root: root.clone(),
            scene: args.scene.ok_or("--bop needs --scene")?,
            im: args.im.ok_or("--bop needs --im")?,
            obj: args.obj.ok_or("--bop needs --obj")?,
            instance: args.instance,
        },
        _ => return Err("give exactly one of --target, --depth/--camera, --bop".to_owned()),
    };
    let refine = match &args.refine {
        Some(r) => Some(r.parse().map_err(|e| format!("--refine: {e}"))?),
        None => None,
    };
    let model = match (&args.model, &target) {
        (Some(m), _) => m.clone(),
        (None, TargetSource::Bop { root, obj, .. }) => {
            let path = BopDataset::new(root).model_path(*obj);
            if !path.is_file() {
                return Err(format!(
                    "--bop: the dataset has no model of object {obj} ({} is missing); give --model",
                    path.display()
                ));
            }
            path
        }
        (None, _) => return Err("--model is needed unless --bop names the dataset".to_owned()),
    };
    let lib_args = RegisterArgs {
        model,
        target,
        init: args.init.clone(),
        method: args.method.parse().map_err(|e| format!("--method: {e}"))?,
        refine,
        voxel: args.voxel,
        max_corr: args.max_corr,
        iters: args.iters,
        seed: args.seed,
        repeat: args.repeat,
        weights: args.weights.clone(),
        selection: args
            .selection
            .as_deref()
            .map(crate::net_cmd::parse_selection)
            .transpose()?,
        points: args
            .points
            .as_deref()
            .map(realreg::register::cli::parse_points)
            .transpose()?,
        viewpoint: args
            .viewpoint
            .as_deref()
            .map(realreg::register::cli::parse_viewpoint)
            .transpose()?,
        ablation: Default::default(),
        draws: args.draws,
        ransac: parse_or_default(args.ransac.as_deref(), "--ransac")?,
        verify: parse_or_default(args.verify.as_deref(), "--verify")?,
    };
    realreg::register::cli::check_method_flags(
        lib_args.method,
        realreg::register::cli::MethodFlags {
            verify: args.verify.is_some(),
            ransac: args.ransac.is_some(),
            ..Default::default()
        },
    )?;
    let start = Instant::now();
    let report = run(&lib_args, &mut || start.elapsed().as_secs_f64() * 1e3)?;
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

/// A flag's value parsed, or the type's default when the flag is absent.
pub fn parse_or_default<T>(value: Option<&str>, flag: &str) -> Result<T, String>
where
    T: std::str::FromStr + Default,
    T::Err: std::fmt::Display,
{
    value.map_or(Ok(T::default()), |v| {
        v.parse().map_err(|e| format!("{flag}: {e}"))
    })
}
