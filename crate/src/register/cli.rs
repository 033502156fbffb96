//! The library side of `realreg register`: load the model and the target (a cloud file, a
//! depth image with a camera, or a BOP object instance), register `repeat` times with a
//! caller's clock, and build the JSON report (BOP pose names, see [`super::pose_json`]).
//!
//! The model cloud is an area-weighted surface sample of the mesh ([`MODEL_SAMPLES`]
//! points, seeded with `--seed`, with face normals), or the mesh vertices when the mesh has
//! no area (a point-cloud PLY). Ground-truth errors (`--bop`) use the mesh vertices.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value, json};

use super::pose_json::{parse_camera, parse_pose, result_json};
use super::{Method, Refine, RegisterError, RegisterOptions, Registered, register_with};
use crate::cloud::PointCloud;
use crate::depth::{BackprojectOptions, depth_to_points, median};
use crate::eval::{evaluate_pose, model_diameter};
use crate::io::bop::BopDataset;
use crate::mesh::Mesh;
use crate::render::sample_surface;
use crate::transform::RigidTransform;

pub use super::MODEL_SAMPLES;

/// Where the observation comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum TargetSource {
    /// A `.ply` / `.pcd` cloud in the model's unit.
    Cloud(PathBuf),
    /// A 16-bit depth PNG, a camera JSON and an optional mask PNG.
    Depth {
        depth: PathBuf,
        camera: PathBuf,
        mask: Option<PathBuf>,
    },
    /// A BOP object instance (visible mask from the ground truth when `mask_visib` is absent).
    Bop {
        root: PathBuf,
        scene: u32,
        im: u32,
        obj: u32,
        /// Which of the image's instances of `obj`, in `scene_gt.json`'s order (0: the first;
        /// datasets such as T-LESS show one object several times in an image).
        instance: usize,
    },
}

/// Arguments of `realreg register`.
#[derive(Clone, Debug, PartialEq)]
pub struct RegisterArgs {
    pub model: PathBuf,
    pub target: TargetSource,
    pub init: Option<PathBuf>,
    pub method: Method,
    pub refine: Option<Refine>,
    pub voxel: Option<f32>,
    pub max_corr: Option<f32>,
    pub iters: Option<usize>,
    pub seed: u64,
    /// Registrations to time (≥ 1); the report has the median times.
    pub repeat: usize,
    /// Network weights of the learned methods (default: the bundled
    /// [`crate::net::weights::default_path`]).
    pub weights: Option<PathBuf>,
    /// Overrides the selection stored in the weights (`hard`, `ransac`, `weighted`).
    pub selection: Option<crate::net::Selection>,
    /// Network input sizes (source, target) instead of the weights' own
    /// ([`crate::net::InputConfig::with_points`]).
    pub points: Option<(usize, usize)>,
    /// Where the camera is in the target's frame; `None`: the origin for depth and BOP
    /// targets (back-projected in the camera frame), unknown for cloud files.
    pub viewpoint: Option<crate::camera::Viewpoint>,
    /// Guidelines 1 and 5 switched off for the network's input (the paper's Table 4).
    pub ablation: crate::prep::PrepAblation,
    /// Draws of the network input ([`crate::prep::PrepareConfig::draws`]; 0 reads as 1).
    pub draws: usize,
    /// Which form of RANSAC `ransac` runs.
    pub ransac: super::RansacMode,
    /// How a learned method picks its coarse pose among its hypotheses.
    pub verify: super::Verify,
}

/// Parses `--viewpoint`: `origin`, `unknown`, or `X,Y,Z` (the target's unit).
pub fn parse_viewpoint(s: &str) -> Result<crate::camera::Viewpoint, String> {
    use crate::camera::Viewpoint;
    match s.trim().to_ascii_lowercase().as_str() {
        "origin" => Ok(Viewpoint::Origin),
        "unknown" => Ok(Viewpoint::Unknown),
        other => {
            let v: Vec<f32> = other
                .split(',')
                .map(|x| x.trim().parse::<f32>())
                .collect::<Result<_, _>>()
                .map_err(|_| format!("--viewpoint {s:?}: expected origin, unknown or X,Y,Z"))?;
            match v[..] {
                [x, y, z] if v.iter().all(|c| c.is_finite()) => {
                    Ok(Viewpoint::At(glam::Vec3::new(x, y, z)))
                }
                _ => Err(format!(
                    "--viewpoint {s:?}: expected origin, unknown or X,Y,Z"
                )),
            }
        }
    }
}

/// The network input: the weights' own, or `points` = (source, target) with the voxel
/// scaled to match; each count 16 to [`crate::net::config::MAX_INPUT_POINTS`].
pub fn net_input(
    weights: crate::net::InputConfig,
    points: Option<(usize, usize)>,
) -> Result<crate::net::InputConfig, String> {
    match points {
        None => Ok(weights),
        Some((n, m)) => {
            check_points(n, m)?;
            Ok(weights.with_points(n, m))
        }
    }
}

/// `--points N,M`: each count 16 (enough for the k-NN graph and a pose) to
/// [`crate::net::config::MAX_INPUT_POINTS`] (the bound weight files hold their input to: past
/// it the attention's N² memory outgrows a browser tab, and a CPU pass takes minutes).
pub fn check_points(n: usize, m: usize) -> Result<(), String> {
    let max = crate::net::config::MAX_INPUT_POINTS;
    if (16..=max).contains(&n) && (16..=max).contains(&m) {
        Ok(())
    } else {
        Err(format!(
            "--points {n},{m}: each cloud takes 16 to {max} points"
        ))
    }
}

/// `--draws N`: 1 to [`crate::prep::MAX_DRAWS`] (0 reads as 1).
pub fn check_draws(draws: usize) -> Result<(), String> {
    let max = crate::prep::MAX_DRAWS;
    if draws <= max {
        Ok(())
    } else {
        Err(format!("--draws {draws}: takes 1 to {max}"))
    }
}

/// Which of the method-specific flags a command line gave (`register` and `eval`).
#[derive(Clone, Copy, Debug, Default)]
pub struct MethodFlags {
    pub weights: bool,
    pub points: bool,
    pub selection: bool,
    pub draws: usize,
    /// `--verify` (a learned method's hypothesis choice).
    pub verify: bool,
    /// `--ransac` (RANSAC's form).
    pub ransac: bool,
    /// `--init` (ICP's start pose).
    pub init: bool,
}

/// Flags the method would ignore are refused (the learned methods' with a classical one,
/// `--ransac` with another method than ransac, `--init` with a method that finds its own
/// start), and `--draws` is bounded.
pub fn check_method_flags(method: Method, given: MethodFlags) -> Result<(), String> {
    check_draws(given.draws)?;
    method.refuse_learned_options(&[
        (given.weights, "--weights"),
        (given.points, "--points"),
        (given.selection, "--selection"),
        (given.draws > 1, "--draws"),
        (given.verify, "--verify"),
    ])?;
    method.refuse_ransac_form(given.ransac, "--ransac")?;
    method.refuse_start_pose(
        given.init,
        "--init",
        "--method icp --init P refines a pose; --refine icp refines the method's",
    )
}

/// A registration error with the options named as the command line spells them.
fn cli_error(e: RegisterError) -> String {
    match e {
        RegisterError::BadOption { name, value } => {
            let flag = match name {
                "voxel_size" => "--voxel",
                "max_correspondence_distance" => "--max-corr",
                other => other,
            };
            format!("{flag} is {value}; it must be finite and positive")
        }
        RegisterError::IterationsOutOfRange { method, value, max } => {
            format!("--iters {value}: {method} takes 1 to {max}")
        }
        e => e.to_string(),
    }
}

/// Why a target came out empty, naming its input.
fn empty_target(source: &TargetSource) -> String {
    match source {
        TargetSource::Cloud(p) => format!(
            "{}: the cloud has no points with finite coordinates",
            p.display()
        ),
        TargetSource::Depth { depth, mask, .. } => match mask {
            Some(m) => format!(
                "{}: no pixel has a depth reading under the mask {}",
                depth.display(),
                m.display()
            ),
            None => format!("{}: no pixel has a depth reading", depth.display()),
        },
        TargetSource::Bop {
            scene,
            im,
            obj,
            instance,
            ..
        } => format!(
            "scene {scene}, image {im}, object {obj}{}: no depth reading under the object's \
             visible mask",
            if *instance > 0 {
                format!(" (instance {instance})")
            } else {
                String::new()
            }
        ),
    }
}

/// Parses `--points N,M`.
pub fn parse_points(s: &str) -> Result<(usize, usize), String> {
    let v: Vec<usize> = s
        .split(',')
        .map(|x| x.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            format!("--points {s:?}: expected two counts, source,target (e.g. 512,384)")
        })?;
    match v[..] {
        [n, m] => Ok((n, m)),
        _ => Err(format!(
            "--points {s:?}: expected two counts, source,target (e.g. 512,384)"
        )),
    }
}

/// Loads, registers and reports. `clock` returns milliseconds (natively from `Instant`).
pub fn run(args: &RegisterArgs, clock: &mut dyn FnMut() -> f64) -> Result<Value, String> {
    run_with(args, None, clock)
}

/// A learned method's network and the weights file it came from ([`load_network`]).
pub type LoadedNet = (crate::net::Bpnet, PathBuf);

/// [`run`] with the learned method's network already loaded (`net`, as [`load_network`] of
/// `args`' weights and selection gives it: an evaluation loads it once for all its
/// instances); `None` loads it here when the method has one.
pub fn run_with(
    args: &RegisterArgs,
    net: Option<&LoadedNet>,
    clock: &mut dyn FnMut() -> f64,
) -> Result<Value, String> {
    if args.repeat == 0 {
        return Err("--repeat 0: takes 1 or more registrations".to_owned());
    }
    let given = MethodFlags {
        weights: args.weights.is_some(),
        points: args.points.is_some(),
        selection: args.selection.is_some(),
        draws: args.draws,
        init: args.init.is_some(),
        // The front end checks the flags it parsed into defaults (`--verify`, `--ransac`).
        ..Default::default()
    };
    check_method_flags(args.method, given)?;
    let mesh = crate::io::load_mesh_file(&args.model).map_err(|e| e.to_string())?;
    if mesh.vertices.is_empty() {
        return Err(format!(
            "{}: the mesh has no vertices",
            args.model.display()
        ));
    }
    let model = model_cloud(&mesh, args.seed);
    let (target, gt, warnings) = load_target(&args.target, &mesh)?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    if target.is_empty() {
        return Err(empty_target(&args.target));
    }
    let init = match &args.init {
        Some(p) => {
            Some(parse_pose(&read(p)?, &p.display().to_string()).map_err(|e| e.to_string())?)
        }
        None => None,
    };
    let opts = RegisterOptions {
        method: args.method,
        refine: args.refine,
        voxel_size: args.voxel,
        max_correspondence_distance: args.max_corr,
        iterations: args.iters,
        seed: args.seed,
        init,
        viewpoint: args.viewpoint.unwrap_or(match args.target {
            TargetSource::Cloud(_) => crate::camera::Viewpoint::Unknown,
            _ => crate::camera::Viewpoint::Origin,
        }),
        ransac: args.ransac,
        verify: args.verify,
    };
    let loaded = match net {
        Some(_) => None,
        None => learned_network(args.method, args.weights.as_deref(), args.selection)?,
    };
    let net = net.or(loaded.as_ref());
    // The network's own preparation (its weights say what it was trained on).
    let prepare = match net {
        Some((n, _)) => crate::prep::PrepareConfig {
            ablation: args.ablation,
            draws: args.draws.max(1),
            ..net_input(n.config().input, args.points)?.prepare_config(args.seed)
        },
        None => crate::prep::PrepareConfig {
            seed: args.seed,
            ..Default::default()
        },
    };
    let device = crate::net::cpu();
    let net_ref = net.map(|(n, _)| super::NetRef {
        net: n,
        device: &device,
        prepare: &prepare,
    });
    let (mut total, mut stage, mut fine, mut fpfh) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut last: Option<Registered> = None;
    for _ in 0..args.repeat.max(1) {
        let t0 = clock();
        let r = register_with(&model, &target, &opts, net_ref, clock).map_err(cli_error)?;
        total.push(clock() - t0);
        stage.push(r.result.time_ms);
        fine.push(r.refined.as_ref().map_or(0.0, |f| f.time_ms));
        fpfh.extend(r.fpfh_ms);
        last = Some(r);
    }
    let r = last.ok_or("no registration ran")?;
    let mut out = result_json(r.best());
    let med = |v: Vec<f64>| median(v.into_iter().map(|x| x as f32).collect()).unwrap_or(0.0) as f64;
    out.insert("time_ms".into(), json!(med(total)));
    out.insert("method".into(), json!(args.method.name()));
    out.insert("refine".into(), json!(args.refine.map(|r| r.to_string())));
    out.insert("repeat".into(), json!(args.repeat.max(1)));
    if let Some((_, path)) = net {
        out.insert("weights".into(), json!(path.display().to_string()));
    }
    out.insert("voxel_size".into(), json!(r.voxel_size));
    out.insert(
        "max_correspondence_distance".into(),
        json!(r.max_correspondence_distance),
    );
    out.insert("confidence".into(), json!(r.confidence));
    out.insert("low_confidence".into(), json!(r.low_confidence()));
    out.insert("model_points".into(), json!(r.model_points));
    out.insert("target_points".into(), json!(r.target_points));
    // The observation's points as given (`target_points` counts them after the voxel
    // downsampling of preparation), e.g. for the paper's ≥ 4,096-point filter.
    out.insert("scene_points".into(), json!(target.len()));
    if !warnings.is_empty() {
        out.insert("warnings".into(), json!(warnings));
    }
    let mut timings = json!({"prepare": r.prepare_ms, "method": med(stage), "refine": med(fine)});
    if !fpfh.is_empty() {
        // Part of "method": the FPFH-based methods' features.
        timings["fpfh"] = json!(med(fpfh));
    }
    out.insert("timings_ms".into(), timings);
    if r.refined.is_some() {
        out.insert("coarse".into(), Value::Object(result_json(&r.result)));
    }
    if let Some(gt) = gt {
        let mut g = gt_errors(&mesh, &gt, &r.best().target_from_source)?;
        if r.refined.is_some() {
            let c = gt_errors(&mesh, &gt, &r.result.target_from_source)?;
            g.insert("coarse".into(), Value::Object(c));
        }
        if let Some(i) = &init {
            g.insert("init".into(), Value::Object(gt_errors(&mesh, &gt, i)?));
        }
        out.insert("gt".into(), Value::Object(g));
    }
    Ok(Value::Object(out))
}

/// The weights file a learned method runs: `weights`, else the bundled file for `method`
/// (BPNet's or DCP's); `None` for the methods without a network.
pub fn weights_path(method: Method, weights: Option<&Path>) -> Option<PathBuf> {
    let bundled = match method {
        Method::Bpnet => crate::net::weights::default_path,
        Method::Dcp => crate::net::weights::default_dcp_path,
        Method::Prnet => crate::net::weights::default_prnet_path,
        Method::Idam => crate::net::weights::default_idam_path,
        Method::IdamM => crate::net::weights::default_idam_m_path,
        _ => return None,
    };
    Some(weights.map_or_else(bundled, Path::to_path_buf))
}

/// The network `method` runs ([`weights_path`], [`load_network`]); `None` for the methods
/// without one.
pub fn learned_network(
    method: Method,
    weights: Option<&Path>,
    selection: Option<crate::net::Selection>,
) -> Result<Option<LoadedNet>, String> {
    weights_path(method, weights)
        .map(|path| load_network(Some(&path), selection))
        .transpose()
}

/// The network of `weights` (default: the bundled [`crate::net::weights::default_path`]) on
/// the CPU device, with `selection` overriding the one stored in the file; and its path.
pub fn load_network(
    weights: Option<&Path>,
    selection: Option<crate::net::Selection>,
) -> Result<LoadedNet, String> {
    let path = weights.map_or_else(crate::net::weights::default_path, Path::to_path_buf);
    let (mut net, _) = crate::net::weights::load(&path, None, &crate::net::cpu())
        .map_err(|e| format!("{e} (weights {})", path.display()))?;
    if let Some(s) = selection {
        net.config.selection = s;
    }
    Ok((net, path))
}

/// The ground truth of a BOP target: pose, diameter (models_info or computed), symmetry.
struct Gt {
    pose: RigidTransform,
    diameter: f32,
    symmetric: bool,
}

fn gt_errors(mesh: &Mesh, gt: &Gt, est: &RigidTransform) -> Result<Map<String, Value>, String> {
    let e = evaluate_pose(&mesh.vertices, gt.diameter, est, &gt.pose, false)
        .map_err(|e| e.to_string())?;
    let s = evaluate_pose(&mesh.vertices, gt.diameter, est, &gt.pose, true)
        .map_err(|e| e.to_string())?;
    let mut m = Map::new();
    m.insert("rotation_deg".into(), json!(e.rotation_deg));
    m.insert("translation".into(), json!(e.translation));
    m.insert("add".into(), json!(e.add));
    m.insert("add_s".into(), json!(s.add));
    m.insert("diameter".into(), json!(gt.diameter));
    m.insert("symmetric".into(), json!(gt.symmetric));
    m.insert("add_correct".into(), json!(e.correct));
    m.insert("add_s_correct".into(), json!(s.correct));
    m.insert(
        "correct".into(),
        json!(if gt.symmetric { s.correct } else { e.correct }),
    );
    Ok(m)
}

/// The model cloud: a surface sample, or the vertices of a mesh without area.
pub fn model_cloud(mesh: &Mesh, seed: u64) -> PointCloud {
    let sample = sample_surface(mesh, MODEL_SAMPLES, seed);
    if sample.is_empty() {
        mesh.vertex_cloud()
    } else {
        sample
    }
}

fn read(path: &Path) -> Result<String, String> {
    std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

/// The observation, its ground truth (a BOP instance) and warnings about it.
type LoadedTarget = (PointCloud, Option<Gt>, Vec<String>);

fn load_target(source: &TargetSource, mesh: &Mesh) -> Result<LoadedTarget, String> {
    match source {
        TargetSource::Cloud(p) => {
            let c = crate::io::load_cloud_file(p).map_err(|e| e.to_string())?;
            Ok((c, None, Vec::new()))
        }
        TargetSource::Depth {
            depth,
            camera,
            mask,
        } => {
            let d = crate::io::read_depth_png_file(depth).map_err(|e| e.to_string())?;
            let cam = parse_camera(&read(camera)?, &camera.display().to_string())
                .map_err(|e| e.to_string())?;
            let m = match mask {
                Some(p) => Some(crate::io::read_mask_png_file(p).map_err(|e| e.to_string())?),
                None => None,
            };
            let opts = BackprojectOptions {
                depth_scale: cam.depth_scale,
                mask: m.as_ref(),
                ..Default::default()
            };
            let c = depth_to_points(&d, &cam.intrinsics, &opts).map_err(|e| match mask {
                Some(m) => format!("{} with the mask {}: {e}", depth.display(), m.display()),
                None => format!("{}: {e}", depth.display()),
            })?;
            let warnings =
                crate::depth::principal_point_warning(&cam.intrinsics, d.width, d.height)
                    .map(|w| format!("{}: {w}", depth.display()))
                    .into_iter()
                    .collect();
            Ok((c, None, warnings))
        }
        TargetSource::Bop {
            root,
            scene,
            im,
            obj,
            instance,
        } => {
            let ds = BopDataset::new(root);
            let t = super::bop::load_bop_instance(&ds, *scene, *im, *obj, *instance, mesh)
                .map_err(|e| e.to_string())?;
            let diameter = t.diameter.unwrap_or_else(|| model_diameter(&mesh.vertices));
            let gt = Gt {
                pose: t.camera_from_model,
                diameter,
                symmetric: t.symmetric,
            };
            Ok((t.cloud, Some(gt), Vec::new()))
        }
    }
}
