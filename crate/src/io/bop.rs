//! BOP datasets (<https://bop.felk.cvut.cz>, "scenewise" layout): cameras, ground-truth
//! poses and visibility, model info, models, depth images and visible masks.
//!
//! Layout read here (`split` is `test` unless set otherwise):
//! ```text
//! {root}/models/models_info.json            diameter, min_*, size_*, symmetries_*
//! {root}/models/obj_{obj:06}.ply            full-resolution models (rendering, as the toolkit)
//! {root}/models_eval/obj_{obj:06}.ply       decimated models (ADD, MSSD)
//! {root}/{split}/{scene:06}/scene_camera.json   per image: cam_K (row-major 9), depth_scale
//! {root}/{split}/{scene:06}/scene_gt.json       per image: [{cam_R_m2c, cam_t_m2c, obj_id}]
//! {root}/{split}/{scene:06}/scene_gt_info.json  per image: [{bbox_obj, …, visib_fract}] (optional)
//! {root}/{split}/{scene:06}/depth/{im:06}.png
//! {root}/{split}/{scene:06}/mask_visib/{im:06}_{gt_idx:06}.png  (optional)
//! ```
//! Ground-truth rotations are not exactly orthonormal (LM-O object 8 has det 1.0029): they
//! are accepted within [`ROTATION_TOLERANCE`] and kept as given.

mod check;
mod json;
mod models_info;
mod scene;
mod target;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::Vec3;

pub use crate::render::visibility::{VisibMode, Visibility, visibility, visible_mask};
pub use check::{
    AlignmentStats, GtCheck, GtCheckOptions, ObjectCheck, Verdict, alignment_stats,
    check_gt_alignment, posed_surface,
};
pub use scene::estimate_visibility;
pub use target::{BopTarget, load_bop_instance, load_bop_target};

use crate::camera::Intrinsics;
use crate::io::FormatError;
use crate::mesh::Mesh;
use crate::transform::RigidTransform;

/// Tolerance on `‖RᵀR − I‖_max` for ground-truth rotations and symmetry transforms.
pub const ROTATION_TOLERANCE: f32 = 1e-2;

/// The BOP toolkit's visibility tolerance δ in millimetres (`calc_gt_info.py`).
pub const BOP_VISIB_DELTA_MM: f32 = 15.0;

/// A BOP file that cannot be read or does not hold what the layout promises. Every variant
/// names the file, and field errors the JSON location (image, object, key).
#[derive(Debug, thiserror::Error)]
pub enum BopError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not valid JSON: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{path}: {location}: {message}")]
    Field {
        path: PathBuf,
        location: String,
        message: String,
    },
    #[error("{path}: has no entry for {what}")]
    Missing { path: PathBuf, what: String },
    #[error(transparent)]
    Format(#[from] FormatError),
    #[error("{context}: {source}")]
    Depth {
        context: String,
        source: crate::depth::DepthError,
    },
    #[error("{context}: {message}")]
    Other { context: String, message: String },
    /// The model given for an object is far larger or smaller than the dataset's own
    /// (`models_info.json`'s box): almost always a model in another unit (BOP is in mm).
    #[error(
        "the model given for object {obj_id} spans {given} but the dataset's spans {dataset} \
         ({path}): {ratio:.0}× apart — is the model in the dataset's unit (BOP: mm)?"
    )]
    ModelUnit {
        obj_id: u32,
        given: f32,
        dataset: f32,
        ratio: f32,
        path: PathBuf,
    },
}

/// A model whose bounding-box diagonal differs from the dataset's own by more than this
/// factor either way is refused ([`BopError::ModelUnit`]): mm vs m is 1000×, a model of the
/// same object in the same unit is within a few per cent.
pub const MODEL_UNIT_RATIO: f32 = 10.0;

/// Which mask a visible mask came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MaskSource {
    /// Read from `mask_visib/` (BOP's own).
    File(PathBuf),
    /// Estimated by rendering the model at the ground-truth pose (see [`crate::render::visibility`]).
    Estimated,
}

/// A BOP dataset on disk.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BopDataset {
    pub root: PathBuf,
    /// The split folder, e.g. `test` (default) or `train_pbr`.
    pub split: String,
}

/// One scene: every image that `scene_camera.json` lists, with its ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct BopScene {
    pub dir: PathBuf,
    pub scene_id: u32,
    pub images: BTreeMap<u32, SceneImage>,
}

/// One image of a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneImage {
    pub im_id: u32,
    pub camera: Intrinsics,
    /// Metric depth (mm) = raw depth × `depth_scale`.
    pub depth_scale: f32,
    /// The annotated objects, in `scene_gt.json` order (the `gt_idx` of mask file names).
    pub objects: Vec<GtObject>,
}

impl SceneImage {
    /// The image's instances of object `obj_id` with their index in [`SceneImage::objects`]
    /// (the `gt_idx`), in `scene_gt.json`'s order: the `k`-th is instance `k` of the object.
    pub fn instances_of(&self, obj_id: u32) -> impl Iterator<Item = (usize, &GtObject)> {
        self.objects
            .iter()
            .enumerate()
            .filter(move |(_, o)| o.obj_id == obj_id)
    }
}

/// One ground-truth object instance.
#[derive(Clone, Debug, PartialEq)]
pub struct GtObject {
    pub obj_id: u32,
    /// `x_cam = R · x_model + t` in mm, `R` kept exactly as in the file.
    pub camera_from_model: RigidTransform,
    /// From `scene_gt_info.json`, when that file exists.
    pub info: Option<GtInfo>,
}

/// `scene_gt_info.json` entry; boxes are `[x, y, width, height]` in pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct GtInfo {
    pub bbox_obj: [i64; 4],
    pub bbox_visib: [i64; 4],
    pub px_count_all: u64,
    pub px_count_valid: u64,
    pub px_count_visib: u64,
    pub visib_fract: f32,
}

/// `models_info.json` entry (mm).
#[derive(Clone, Debug, PartialEq)]
pub struct ModelInfo {
    pub diameter: f32,
    pub min: Vec3,
    pub size: Vec3,
    /// Discrete symmetries as model-frame transforms (from 4×4 row-major matrices).
    pub symmetries_discrete: Vec<RigidTransform>,
    pub symmetries_continuous: Vec<ContinuousSymmetry>,
}

/// A continuous rotational symmetry about `axis` through `offset` (model frame, mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContinuousSymmetry {
    pub axis: Vec3,
    pub offset: Vec3,
}

impl BopDataset {
    /// The dataset at `root`, split `test`.
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self {
            root: root.into(),
            split: "test".to_owned(),
        }
    }

    pub fn models_info_path(&self) -> PathBuf {
        self.root.join("models").join("models_info.json")
    }

    /// `models/obj_{obj_id:06}.ply`.
    pub fn model_path(&self, obj_id: u32) -> PathBuf {
        self.root
            .join("models")
            .join(format!("obj_{obj_id:06}.ply"))
    }

    /// `models_eval/obj_{obj_id:06}.ply`.
    pub fn model_eval_path(&self, obj_id: u32) -> PathBuf {
        self.root
            .join("models_eval")
            .join(format!("obj_{obj_id:06}.ply"))
    }

    /// Reads `models/models_info.json`, keyed by object id.
    pub fn models_info(&self) -> Result<BTreeMap<u32, ModelInfo>, BopError> {
        let path = self.models_info_path();
        models_info::parse_models_info(&path, &json::read_json(&path)?)
    }

    /// The full-resolution model of `obj_id`.
    pub fn load_model(&self, obj_id: u32) -> Result<Mesh, BopError> {
        Ok(crate::io::load_mesh_file(&self.model_path(obj_id))?)
    }

    /// The decimated evaluation model of `obj_id`.
    pub fn load_model_eval(&self, obj_id: u32) -> Result<Mesh, BopError> {
        Ok(crate::io::load_mesh_file(&self.model_eval_path(obj_id))?)
    }

    /// `{root}/{split}/{scene_id:06}`.
    pub fn scene_dir(&self, scene_id: u32) -> PathBuf {
        self.root.join(&self.split).join(format!("{scene_id:06}"))
    }

    /// Reads a scene's `scene_camera.json`, `scene_gt.json` and, if present,
    /// `scene_gt_info.json`.
    pub fn scene(&self, scene_id: u32) -> Result<BopScene, BopError> {
        let dir = self.scene_dir(scene_id);
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read(&path).map_err(|source| BopError::Io { path, source })
        };
        let info_path = dir.join("scene_gt_info.json");
        let info = if info_path.exists() {
            Some(read("scene_gt_info.json")?)
        } else {
            None
        };
        let images = parse_scene(
            &dir,
            &read("scene_camera.json")?,
            &read("scene_gt.json")?,
            info.as_deref(),
        )?;
        Ok(BopScene {
            dir,
            scene_id,
            images,
        })
    }
}

/// The images of a scene from the bytes of its `scene_camera.json`, `scene_gt.json` and
/// optional `scene_gt_info.json` (errors name the files under `dir`).
pub fn parse_scene(
    dir: &Path,
    camera: &[u8],
    gt: &[u8],
    gt_info: Option<&[u8]>,
) -> Result<BTreeMap<u32, SceneImage>, BopError> {
    let cam_path = dir.join("scene_camera.json");
    let gt_path = dir.join("scene_gt.json");
    let info_path = dir.join("scene_gt_info.json");
    let mut images = json::parse_scene_camera(&cam_path, &json::json_bytes(&cam_path, camera)?)?;
    let info = match gt_info {
        Some(b) => Some(json::parse_scene_gt_info(
            &info_path,
            &json::json_bytes(&info_path, b)?,
        )?),
        None => None,
    };
    json::parse_scene_gt(
        &gt_path,
        &json::json_bytes(&gt_path, gt)?,
        &mut images,
        info.as_ref(),
        &info_path,
    )?;
    Ok(images)
}

/// `models_info.json` from its bytes (errors name `path`).
pub fn parse_models_info(path: &Path, bytes: &[u8]) -> Result<BTreeMap<u32, ModelInfo>, BopError> {
    models_info::parse_models_info(path, &json::json_bytes(path, bytes)?)
}

#[cfg(test)]
mod tests;
