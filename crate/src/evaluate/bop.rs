//! `realreg eval bop`: every annotated instance of a BOP dataset directory registered with one
//! method, scored against the ground truth (rotation / translation error, ADD or ADD-S for
//! symmetric objects, correct at 0.1 · diameter), with the paper's real-data filter as an
//! option, the results as JSON and as a BOP result CSV.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::Value;

use crate::io::bop::BopDataset;
use crate::register::cli::{RegisterArgs, TargetSource, learned_network, run_with};
use crate::register::{Method, Refine};

/// What to evaluate.
#[derive(Clone, Debug)]
pub struct BopEvalConfig {
    pub root: PathBuf,
    pub scene: Option<u32>,
    pub im: Option<u32>,
    pub obj: Option<u32>,
    pub method: Method,
    pub refine: Option<Refine>,
    pub weights: Option<PathBuf>,
    /// Overrides the weights' selection.
    pub selection: Option<crate::net::Selection>,
    /// Overrides the weights' input sizes (source, target).
    pub points: Option<(usize, usize)>,
    pub seed: u64,
    /// The paper's real-data protocol: keep instances with at least this many target points…
    pub min_target_points: Option<usize>,
    /// …and a visible fraction at least this.
    pub min_visib_fract: Option<f32>,
    /// Guidelines 1 and 5 switched off at inference (the paper's Table 4).
    pub ablation: crate::prep::PrepAblation,
    /// Draws of the network input (multi-hypothesis inference; 1 by default).
    pub draws: usize,
    /// Which form of RANSAC `ransac` runs.
    pub ransac: crate::register::RansacMode,
    /// How a learned method picks its coarse pose among its hypotheses.
    pub verify: crate::register::Verify,
    /// A BOP target list (`test_targets_bop19.json`: `scene_id`, `im_id`, `obj_id`,
    /// `inst_count`): only the listed objects of the listed images are evaluated, at most
    /// `inst_count` instances of each (the most visible: the toolkit instead keeps the
    /// `inst_count` best-scored estimates and matches them to ground truths visible at least
    /// 10 %; registering each ground-truth instance, this is the nearest equivalent).
    /// `None`: every annotated instance.
    pub targets: Option<PathBuf>,
}

/// The BOP 2019 target list of a dataset root, when it has one.
pub fn bop19_targets(root: &Path) -> Option<PathBuf> {
    Some(root.join("test_targets_bop19.json")).filter(|p| p.is_file())
}

/// (scene, image, object) → instance count of a BOP target list.
type Targets = std::collections::BTreeMap<(u32, u32, u32), usize>;

fn read_targets(path: &Path) -> Result<Targets, String> {
    let name = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{name}: {e}"))?;
    let list: Value = serde_json::from_str(&text).map_err(|e| format!("{name}: {e}"))?;
    let list = list
        .as_array()
        .ok_or_else(|| format!("{name}: expected a list of targets"))?;
    let mut targets = Targets::new();
    for (k, t) in list.iter().enumerate() {
        let field = |f: &str| {
            t[f].as_u64()
                .ok_or_else(|| format!("{name}: target {k}: {f} is not a non-negative integer"))
        };
        let key = (
            field("scene_id")? as u32,
            field("im_id")? as u32,
            field("obj_id")? as u32,
        );
        *targets.entry(key).or_default() += field("inst_count")? as usize;
    }
    Ok(targets)
}

impl BopEvalConfig {
    /// Every annotated instance under `root` with `method`: no refinement, the method's
    /// bundled weights as stored, seed 0, no instance filter.
    pub fn new(root: PathBuf, method: Method) -> Self {
        BopEvalConfig {
            root,
            scene: None,
            im: None,
            obj: None,
            method,
            refine: None,
            weights: None,
            selection: None,
            points: None,
            seed: 0,
            min_target_points: None,
            min_visib_fract: None,
            ablation: Default::default(),
            draws: 1,
            ransac: Default::default(),
            verify: Default::default(),
            targets: None,
        }
    }
}

/// One registered instance.
#[derive(Clone, Debug, Serialize)]
pub struct BopInstance {
    pub scene_id: u32,
    pub im_id: u32,
    pub obj_id: u32,
    /// Which of the image's instances of the object (0: the first; in the JSON only when
    /// not 0): the ground truth it is scored against.
    #[serde(skip_serializing_if = "is_zero")]
    pub instance: usize,
    /// Row-major 3 × 3.
    #[serde(rename = "cam_R_m2c")]
    pub cam_r_m2c: Vec<f32>,
    /// Dataset unit (BOP: mm).
    pub cam_t_m2c: Vec<f32>,
    pub rot_err_deg: f32,
    pub trans_err: f32,
    /// ADD, or ADD-S for objects the dataset marks symmetric.
    pub add: f32,
    pub symmetric: bool,
    pub diameter: f32,
    pub add_ok: bool,
    pub time_ms: f64,
    /// Points of the observation (the depth inside the visible mask), before preparation; 0
    /// when the registration failed.
    pub scene_points: usize,
    /// [`crate::register::Registered::confidence`] of the pose (0 for a failed
    /// registration); the BOP CSV's `score`.
    pub confidence: f32,
    /// BOP's VSD (τ = 0.05 … 0.5), MSSD (mm) and MSPD (px) ([`crate::eval::bop_errors`]), when
    /// the dataset's models_info lists the object.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bop: Option<crate::eval::bop_errors::BopErrors>,
    /// Their recall over BOP 2019's thresholds (0 for a failed registration).
    pub recall: crate::eval::bop_errors::InstanceRecall,
    /// A registration error (the instance counts as wrong).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// Instances removed by each filter of the paper's protocol.
#[derive(Clone, Debug, Default, Serialize)]
pub struct FilterCounts {
    /// Annotated images left out because their depth file is absent.
    pub images_without_depth: usize,
    pub annotated: usize,
    /// Instances left out because the target list does not name them (their image or
    /// object is not listed, or more instances are annotated than it counts).
    pub not_targets: usize,
    pub removed_visib_fract: usize,
    pub removed_target_points: usize,
    pub evaluated: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct BopEval {
    pub method: String,
    pub refine: Option<String>,
    pub weights: Option<String>,
    pub instances: Vec<BopInstance>,
    pub filters: FilterCounts,
    pub correct: usize,
    /// BOP's Average Recall over the instances: VSD, MSSD, MSPD and their mean (the
    /// leaderboard's AR).
    pub ar_vsd: f32,
    pub ar_mssd: f32,
    pub ar_mspd: f32,
    pub ar: f32,
    pub median_rot_err_deg: f32,
    /// The paper's real-data accuracy curves over the instances (a failed instance misses
    /// every threshold): (degrees, share) at 5° … 30°, and (mm, share) of `‖t̂ − t‖` at
    /// 5 … 150 mm (0.5 … 15 cm; `eval::metrics`).
    pub rotation_map: Vec<(f32, f32)>,
    pub translation_map: Vec<(f32, f32)>,
    pub median_time_ms: f64,
}

/// Whether `instance` (of `obj_id`, in the image's order) is among the `count` most visible
/// of its object's instances (ties: the earlier first).
fn most_visible(
    image: &crate::io::bop::SceneImage,
    obj_id: u32,
    instance: usize,
    count: usize,
) -> bool {
    let visib = |o: &crate::io::bop::GtObject| o.info.as_ref().map_or(0.0, |i| i.visib_fract);
    let mut order: Vec<(usize, f32)> = image
        .instances_of(obj_id)
        .map(|(_, o)| visib(o))
        .enumerate()
        .collect();
    order.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    order.iter().take(count).any(|&(k, _)| k == instance)
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

fn numeric_dirs(dir: &Path) -> Result<Vec<u32>, String> {
    let rd = std::fs::read_dir(dir).map_err(|e| format!("cannot list {}: {e}", dir.display()))?;
    let mut ids: Vec<u32> = rd
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .filter_map(|e| e.file_name().to_str().and_then(|s| s.parse().ok()))
        .collect();
    ids.sort();
    Ok(ids)
}

fn f32s(v: &Value) -> Vec<f32> {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|x| x.as_f64())
                .map(|x| x as f32)
                .collect()
        })
        .unwrap_or_default()
}

/// Runs the evaluation; `progress(done, total)` after each instance.
pub fn eval_bop(
    cfg: &BopEvalConfig,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<BopEval, String> {
    let ds = BopDataset::new(&cfg.root);
    let scenes = match cfg.scene {
        Some(s) => vec![s],
        None => numeric_dirs(&cfg.root.join(&ds.split))?,
    };
    let targets = cfg.targets.as_deref().map(read_targets).transpose()?;
    // (scene, image, object) of every annotated instance that passes the filters.
    let mut todo = Vec::new();
    let mut filters = FilterCounts::default();
    for s in scenes {
        let scene = ds.scene(s).map_err(|e| e.to_string())?;
        for (&im, image) in &scene.images {
            if cfg.im.is_some_and(|i| i != im) {
                continue;
            }
            // A directory may hold the annotations of a whole scene and the depth of a few
            // images (the LM-O sample): every image with depth is evaluated, the rest counted.
            if cfg.im.is_none() && !scene.depth_path(im).is_file() {
                filters.images_without_depth += 1;
                continue;
            }
            // The instance number of each annotation among the image's instances of its object.
            let mut seen = std::collections::BTreeMap::<u32, usize>::new();
            for o in &image.objects {
                let instance = {
                    let n = seen.entry(o.obj_id).or_default();
                    *n += 1;
                    *n - 1
                };
                if cfg.obj.is_some_and(|i| i != o.obj_id) {
                    continue;
                }
                filters.annotated += 1;
                if let Some(t) = &targets {
                    let count = t.get(&(s, im, o.obj_id)).copied().unwrap_or(0);
                    if !most_visible(image, o.obj_id, instance, count) {
                        filters.not_targets += 1;
                        continue;
                    }
                }
                if let Some(min) = cfg.min_visib_fract {
                    let v = o.info.as_ref().map_or(0.0, |i| i.visib_fract);
                    if v < min {
                        filters.removed_visib_fract += 1;
                        continue;
                    }
                }
                if let Some(min) = cfg.min_target_points {
                    let mesh = ds.load_model(o.obj_id).map_err(|e| e.to_string())?;
                    let t = crate::register::bop::load_bop_instance(
                        &ds, s, im, o.obj_id, instance, &mesh,
                    )
                    .map_err(|e| e.to_string())?;
                    if t.cloud.len() < min {
                        filters.removed_target_points += 1;
                        continue;
                    }
                }
                todo.push((s, im, o.obj_id, instance));
            }
        }
    }
    filters.evaluated = todo.len();
    // Without models_info.json there are no diameters and symmetries: no BOP errors.
    let models_info = ds.models_info().unwrap_or_default();
    let start = std::time::Instant::now();
    let mut clock = || start.elapsed().as_secs_f64() * 1e3;
    let mut instances = Vec::with_capacity(todo.len());
    // Loaded once for every instance.
    let net = learned_network(cfg.method, cfg.weights.as_deref(), cfg.selection)?;
    for (n, &(scene_id, im_id, obj_id, instance)) in todo.iter().enumerate() {
        let args = RegisterArgs {
            model: ds.model_path(obj_id),
            target: TargetSource::Bop {
                root: cfg.root.clone(),
                scene: scene_id,
                im: im_id,
                obj: obj_id,
                instance,
            },
            init: None,
            method: cfg.method,
            refine: cfg.refine,
            voxel: None,
            max_corr: None,
            iters: None,
            seed: cfg.seed,
            repeat: 1,
            weights: cfg.weights.clone(),
            selection: cfg.selection,
            points: cfg.points,
            viewpoint: None,
            ablation: cfg.ablation,
            draws: cfg.draws,
            ransac: cfg.ransac,
            verify: cfg.verify,
        };
        let inst = match run_with(&args, net.as_ref(), &mut clock) {
            Ok(v) => {
                let g = &v["gt"];
                let symmetric = g["symmetric"].as_bool().unwrap_or(false);
                let add = if symmetric { &g["add_s"] } else { &g["add"] };
                BopInstance {
                    scene_id,
                    im_id,
                    obj_id,
                    instance,
                    cam_r_m2c: f32s(&v["cam_R_m2c"]),
                    cam_t_m2c: f32s(&v["cam_t_m2c"]),
                    rot_err_deg: g["rotation_deg"].as_f64().unwrap_or(f64::NAN) as f32,
                    trans_err: g["translation"].as_f64().unwrap_or(f64::NAN) as f32,
                    add: add.as_f64().unwrap_or(f64::NAN) as f32,
                    symmetric,
                    diameter: g["diameter"].as_f64().unwrap_or(f64::NAN) as f32,
                    add_ok: g["correct"].as_bool().unwrap_or(false),
                    time_ms: v["time_ms"].as_f64().unwrap_or(0.0),
                    scene_points: v["scene_points"].as_u64().unwrap_or(0) as usize,
                    confidence: v["confidence"].as_f64().unwrap_or(0.0) as f32,
                    bop: None,
                    recall: Default::default(),
                    error: None,
                }
            }
            Err(e) => BopInstance {
                scene_id,
                im_id,
                obj_id,
                instance,
                cam_r_m2c: vec![],
                cam_t_m2c: vec![],
                rot_err_deg: f32::NAN,
                trans_err: f32::NAN,
                add: f32::NAN,
                symmetric: false,
                diameter: f32::NAN,
                add_ok: false,
                time_ms: 0.0,
                scene_points: 0,
                confidence: 0.0,
                bop: None,
                recall: Default::default(),
                error: Some(e),
            },
        };
        let mut inst = inst;
        if inst.error.is_none() {
            if let Some((errors, recall)) = instance_bop_errors(&ds, &models_info, &inst)? {
                inst.bop = Some(errors);
                inst.recall = recall;
            }
        }
        instances.push(inst);
        progress(n + 1, todo.len());
    }
    let mut rot: Vec<f32> = instances
        .iter()
        .map(|i| {
            if i.rot_err_deg.is_nan() {
                180.0
            } else {
                i.rot_err_deg
            }
        })
        .collect();
    rot.sort_by(f32::total_cmp);
    let mut times: Vec<f64> = instances.iter().map(|i| i.time_ms).collect();
    times.sort_by(f64::total_cmp);
    let trans: Vec<f32> = instances.iter().map(|i| i.trans_err).collect();
    // NaN (a failed instance) misses every threshold.
    use crate::eval::metrics::{
        ROTATION_THRESHOLDS_DEG, TRANSLATION_THRESHOLDS_MM, accuracy_curve,
    };
    let rotation_map = accuracy_curve(&rot, &ROTATION_THRESHOLDS_DEG);
    let translation_map = accuracy_curve(&trans, &TRANSLATION_THRESHOLDS_MM);
    let weights = crate::register::cli::weights_path(cfg.method, cfg.weights.as_deref())
        .map(|p| p.display().to_string());
    let mean = |f: &dyn Fn(&BopInstance) -> f32| {
        instances.iter().map(f).sum::<f32>() / instances.len().max(1) as f32
    };
    let (ar_vsd, ar_mssd, ar_mspd, ar) = (
        mean(&|i| i.recall.vsd),
        mean(&|i| i.recall.mssd),
        mean(&|i| i.recall.mspd),
        mean(&|i| i.recall.ar),
    );
    Ok(BopEval {
        ar_vsd,
        ar_mssd,
        ar_mspd,
        ar,
        method: cfg.method.name().to_string(),
        refine: cfg.refine.map(|r| r.to_string()),
        weights,
        correct: instances.iter().filter(|i| i.add_ok).count(),
        median_rot_err_deg: rot.get(rot.len() / 2).copied().unwrap_or(f32::NAN),
        median_time_ms: times.get(times.len() / 2).copied().unwrap_or(0.0),
        rotation_map,
        translation_map,
        instances,
        filters,
    })
}

/// VSD, MSSD and MSPD of a registered instance (its pose from the JSON fields) and their
/// recall.
fn instance_bop_errors(
    ds: &BopDataset,
    models_info: &std::collections::BTreeMap<u32, crate::io::bop::ModelInfo>,
    inst: &BopInstance,
) -> Result<
    Option<(
        crate::eval::bop_errors::BopErrors,
        crate::eval::bop_errors::InstanceRecall,
    )>,
    String,
> {
    let Some(info) = models_info.get(&inst.obj_id) else {
        return Ok(None);
    };
    let r: Vec<f64> = inst.cam_r_m2c.iter().map(|&x| f64::from(x)).collect();
    let t: Vec<f64> = inst.cam_t_m2c.iter().map(|&x| f64::from(x)).collect();
    let est = crate::transform::RigidTransform::from_row_major(&r, &t, 1e-3).map_err(|e| {
        format!(
            "instance {}/{}/{}: {e}",
            inst.scene_id, inst.im_id, inst.obj_id
        )
    })?;
    let scene = ds.scene(inst.scene_id).map_err(|e| e.to_string())?;
    let image = scene.image(inst.im_id).map_err(|e| e.to_string())?;
    let Some((_, gt)) = image.instances_of(inst.obj_id).nth(inst.instance) else {
        return Ok(None);
    };
    let depth = scene.load_depth(inst.im_id).map_err(|e| e.to_string())?;
    let mesh = ds.load_model(inst.obj_id).map_err(|e| e.to_string())?;
    let errors = crate::eval::bop_errors::bop_errors(
        &mesh,
        info,
        &est,
        &gt.camera_from_model,
        &depth,
        image.depth_scale,
        &image.camera,
    );
    let recall = errors.recall(info.diameter, depth.width);
    Ok(Some((errors, recall)))
}

/// The BOP challenge result CSV (`scene_id,im_id,obj_id,score,R,t,time`; score = the pose's
/// confidence, R row-major and t space-separated; time in seconds). Failed instances are left
/// out.
pub fn bop_csv(eval: &BopEval) -> String {
    let mut s = String::from("scene_id,im_id,obj_id,score,R,t,time\n");
    let join = |v: &[f32]| {
        v.iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    for i in eval.instances.iter().filter(|i| i.error.is_none()) {
        s.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            i.scene_id,
            i.im_id,
            i.obj_id,
            i.confidence,
            join(&i.cam_r_m2c),
            join(&i.cam_t_m2c),
            i.time_ms / 1e3
        ));
    }
    s
}

/// An instance's object in the table: its id, and `#k` for the k-th instance (k > 0) of an
/// object the image shows several times.
fn object_label(i: &BopInstance) -> String {
    match i.instance {
        0 => i.obj_id.to_string(),
        k => format!("{}#{k}", i.obj_id),
    }
}

/// The per-instance table.
pub fn bop_table(eval: &BopEval) -> String {
    let mut s = format!(
        "{:>5} {:>5} {:>4} {:>9} {:>10} {:>10} {:>4} {:>4} {:>9} {:>8} {:>6} {:>8}\n",
        "scene",
        "im",
        "obj",
        "rot °",
        "trans",
        "ADD(-S)",
        "sym",
        "ok",
        "MSSD",
        "MSPD px",
        "AR",
        "ms"
    );
    for i in &eval.instances {
        match &i.error {
            None => s.push_str(&format!(
                "{:>5} {:>5} {:>4} {:>9.1} {:>10.1} {:>10.1} {:>4} {:>4} {:>9.1} {:>8.1} {:>6.2} {:>8.0}\n",
                i.scene_id,
                i.im_id,
                object_label(i),
                i.rot_err_deg,
                i.trans_err,
                i.add,
                if i.symmetric { "S" } else { "" },
                if i.add_ok { "✓" } else { "✗" },
                i.bop.as_ref().map_or(f32::NAN, |b| b.mssd),
                i.bop.as_ref().map_or(f32::NAN, |b| b.mspd),
                i.recall.ar,
                i.time_ms
            )),
            Some(e) => s.push_str(&format!(
                "{:>5} {:>5} {:>4} error: {e}\n",
                i.scene_id,
                i.im_id,
                object_label(i)
            )),
        }
    }
    s.push_str(&format!(
        "BOP AR {:.3} (VSD {:.3}, MSSD {:.3}, MSPD {:.3})\n",
        eval.ar, eval.ar_vsd, eval.ar_mssd, eval.ar_mspd
    ));
    let curve_text = |m: &[(f32, f32)], unit: &str| {
        m.iter()
            .map(|(t, v)| format!("{t}{unit} {v:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    s.push_str(&format!(
        "rotation mAP {}; translation mAP {}\n",
        curve_text(&eval.rotation_map, "°"),
        curve_text(&eval.translation_map, " mm")
    ));
    s.push_str(&format!(
        "ADD(-S)-0.1d: {}/{}  method {}{}{}\n",
        eval.correct,
        eval.instances.len(),
        eval.method,
        eval.refine
            .as_ref()
            .map_or(String::new(), |r| format!(" + {r}")),
        eval.weights
            .as_ref()
            .map_or(String::new(), |w| format!("  weights {w}"))
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_support::data_dir;

    fn config(method: Method) -> BopEvalConfig {
        BopEvalConfig::new(data_dir().join("bop_lmo_sample"), method)
    }

    #[test]
    fn every_lmo_instance_is_scored_and_written_as_bop_csv() {
        let mut calls = 0;
        let e = eval_bop(&config(Method::Icp), &mut |done, total| {
            calls += 1;
            assert_eq!(total, 8);
            assert_eq!(done, calls);
        })
        .unwrap();
        assert_eq!(
            e.instances.len(),
            8,
            "LM-O scene 2 image 3 annotates 8 objects"
        );
        assert!(
            e.filters.images_without_depth > 100,
            "the sample ships one depth image"
        );
        let mut ids: Vec<u32> = e.instances.iter().map(|i| i.obj_id).collect();
        ids.sort();
        assert_eq!(ids, vec![1, 5, 6, 8, 9, 10, 11, 12]);
        // The depth inside the estimated visible mask of the can (tests/lmo_ground_truth.rs).
        let can = e.instances.iter().find(|i| i.obj_id == 5).unwrap();
        assert_eq!(can.scene_points, 4134);
        for i in &e.instances {
            assert!(i.error.is_none(), "{:?}", i.error);
            assert_eq!((i.cam_r_m2c.len(), i.cam_t_m2c.len()), (9, 3));
            assert_eq!(i.add_ok, i.add < 0.1 * i.diameter, "object {}", i.obj_id);
            assert!(i.scene_points > 100, "object {}: scene points", i.obj_id);
            assert_eq!(
                i.symmetric,
                [10, 11].contains(&i.obj_id),
                "models_info symmetries"
            );
        }
        assert_eq!(e.correct, e.instances.iter().filter(|i| i.add_ok).count());
        // BOP errors for every instance (models_info lists all 8); a pose ADD calls
        // correct is within MSSD's largest threshold, and the AR is the mean of the three.
        for i in &e.instances {
            let b = i.bop.as_ref().expect("BOP errors");
            assert_eq!(b.vsd.len(), 10);
            if i.add_ok && !i.symmetric {
                assert!(
                    b.mssd >= i.add && i.recall.mssd > 0.0,
                    "object {}",
                    i.obj_id
                );
            }
        }
        let mean_ar = (e.ar_vsd + e.ar_mssd + e.ar_mspd) / 3.0;
        assert!((e.ar - mean_ar).abs() < 1e-5 && (0.0..=1.0).contains(&e.ar));
        assert!(bop_table(&e).contains("BOP AR"));
        let csv = bop_csv(&e);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 9);
        assert_eq!(lines[0], "scene_id,im_id,obj_id,score,R,t,time");
        let fields: Vec<&str> = lines[1].split(',').collect();
        assert_eq!(fields.len(), 7);
        assert_eq!(fields[4].split(' ').count(), 9);
        let score: f32 = fields[3].parse().unwrap();
        assert!((0.0..=1.0).contains(&score), "score = confidence: {score}");
        assert!(bop_table(&e).contains("ADD(-S)-0.1d:"));
        // The accuracy curves: shares of the 8 instances, rising with the threshold, each
        // the count of errors below it.
        assert_eq!(e.rotation_map.len(), 6);
        assert_eq!(e.translation_map[0].0, 5.0);
        assert_eq!(e.translation_map[5].0, 150.0);
        for w in e
            .rotation_map
            .windows(2)
            .chain(e.translation_map.windows(2))
        {
            assert!(w[0].1 <= w[1].1, "{w:?}");
        }
        let below = e.instances.iter().filter(|i| i.rot_err_deg < 30.0).count();
        assert_eq!(e.rotation_map[5], (30.0, below as f32 / 8.0));
        let below = e.instances.iter().filter(|i| i.trans_err < 20.0).count();
        assert_eq!(e.translation_map[2], (20.0, below as f32 / 8.0));
        assert!(
            bop_table(&e).contains("rotation mAP 5° "),
            "{}",
            bop_table(&e)
        );
    }

    #[test]
    fn the_paper_filter_counts_what_it_removes() {
        let mut c = config(Method::Icp);
        c.obj = Some(5);
        c.min_visib_fract = Some(0.9);
        c.min_target_points = Some(1_000_000);
        let e = eval_bop(&c, &mut |_, _| {}).unwrap();
        let f = &e.filters;
        assert_eq!(f.annotated, 1);
        assert_eq!(f.removed_visib_fract + f.removed_target_points, 1);
        assert_eq!(f.evaluated, 0);
        assert!(e.instances.is_empty());
        // A dataset directory without test/ names the path.
        let mut bad = config(Method::Icp);
        bad.root = data_dir().join("no_such_dataset");
        let err = eval_bop(&bad, &mut |_, _| {}).unwrap_err();
        assert!(err.contains("no_such_dataset"), "{err}");
    }

    /// A copy of the LM-O frame's image 3 whose `scene_gt.json` shows the can (object 5)
    /// twice: first 250 mm to the side of where it is, then where it is.
    fn two_cans() -> PathBuf {
        let src = data_dir().join("bop_lmo_sample");
        let root = std::env::temp_dir().join(format!("realreg_two_cans_{}", std::process::id()));
        let scene = root.join("test/000002");
        std::fs::create_dir_all(scene.join("depth")).unwrap();
        std::os::unix::fs::symlink(src.join("models"), root.join("models")).ok();
        let from = src.join("test/000002");
        std::fs::copy(
            from.join("depth/000003.png"),
            scene.join("depth/000003.png"),
        )
        .unwrap();
        std::fs::copy(
            from.join("scene_camera.json"),
            scene.join("scene_camera.json"),
        )
        .unwrap();
        let read = |f: &str| -> Value {
            serde_json::from_str(&std::fs::read_to_string(from.join(f)).unwrap()).unwrap()
        };
        let (gt, info) = (read("scene_gt.json"), read("scene_gt_info.json"));
        let k = gt["3"]
            .as_array()
            .unwrap()
            .iter()
            .position(|o| o["obj_id"] == 5)
            .unwrap();
        let can = gt["3"][k].clone();
        let mut aside = can.clone();
        aside["cam_t_m2c"][0] = serde_json::json!(can["cam_t_m2c"][0].as_f64().unwrap() + 250.0);
        let write = |f: &str, v: Value| std::fs::write(scene.join(f), v.to_string()).unwrap();
        write("scene_gt.json", serde_json::json!({ "3": [aside, can] }));
        // The one aside is barely visible (for the target list's "most visible" rule).
        let i = info["3"][k].clone();
        let mut hidden = i.clone();
        hidden["visib_fract"] = serde_json::json!(0.05);
        write(
            "scene_gt_info.json",
            serde_json::json!({ "3": [hidden, i] }),
        );
        root
    }

    #[test]
    fn each_instance_of_an_object_is_scored_against_its_own_ground_truth() {
        let root = two_cans();
        let ds = BopDataset::new(&root);
        let mesh = ds.load_model(5).unwrap();
        let original = BopDataset::new(data_dir().join("bop_lmo_sample"));
        let can = crate::register::bop::load_bop_target(&original, 2, 3, 5, &mesh).unwrap();
        let second = crate::register::bop::load_bop_instance(&ds, 2, 3, 5, 1, &mesh).unwrap();
        assert_eq!(second.gt_idx, 1);
        assert_eq!(second.camera_from_model, can.camera_from_model);
        assert_eq!(second.cloud.points, can.cloud.points);
        let first = crate::register::bop::load_bop_target(&ds, 2, 3, 5, &mesh).unwrap();
        assert_eq!(first.gt_idx, 0);
        assert_ne!(first.camera_from_model, can.camera_from_model);
        let e = crate::register::bop::load_bop_instance(&ds, 2, 3, 5, 2, &mesh).unwrap_err();
        let e = e.to_string();
        assert!(
            e.contains("instance 2 of object 5 in image 3 (it shows 2"),
            "{e}"
        );
        // eval bop registers both and scores each against its own pose: the second as the
        // can of the original frame.
        let mut c = config(Method::Icp);
        c.obj = Some(5);
        let want = eval_bop(&c, &mut |_, _| {}).unwrap();
        c.root = root.clone();
        let got = eval_bop(&c, &mut |_, _| {}).unwrap();
        let instances: Vec<usize> = got.instances.iter().map(|i| i.instance).collect();
        assert_eq!(instances, [0, 1]);
        let (w, g) = (&want.instances[0], &got.instances[1]);
        assert_eq!(
            (g.cam_r_m2c.clone(), g.cam_t_m2c.clone()),
            (w.cam_r_m2c.clone(), w.cam_t_m2c.clone())
        );
        assert_eq!(
            (g.rot_err_deg, g.add, g.recall.ar),
            (w.rot_err_deg, w.add, w.recall.ar)
        );
        let json = serde_json::to_value(&got).unwrap();
        assert!(json["instances"][0].get("instance").is_none());
        assert_eq!(json["instances"][1]["instance"], 1);
        assert!(bop_table(&got).contains(" 5#1 "), "{}", bop_table(&got));
        // A target list counting one can: the more visible one is evaluated, the other is
        // counted out; an object it does not list is left out.
        let list = root.join("targets.json");
        let targets = |v: Value| std::fs::write(&list, v.to_string()).unwrap();
        targets(serde_json::json!([{"scene_id": 2, "im_id": 3, "obj_id": 5, "inst_count": 1}]));
        c.targets = Some(list.clone());
        let got = eval_bop(&c, &mut |_, _| {}).unwrap();
        let instances: Vec<usize> = got.instances.iter().map(|i| i.instance).collect();
        assert_eq!((instances, got.filters.not_targets), (vec![1], 1));
        targets(serde_json::json!([{"scene_id": 2, "im_id": 3, "obj_id": 8, "inst_count": 1}]));
        let got = eval_bop(&c, &mut |_, _| {}).unwrap();
        assert_eq!((got.instances.len(), got.filters.not_targets), (0, 2));
        targets(serde_json::json!([{"scene_id": 2, "im_id": 3, "obj_id": 5}]));
        let e = eval_bop(&c, &mut |_, _| {}).unwrap_err();
        assert!(e.contains("targets.json: target 0: inst_count"), "{e}");
        std::fs::remove_dir_all(&root).ok();
    }
}
