//! The target of one BOP object instance: its scene points (depth back-projected inside the
//! visible mask) and its ground truth, for `realreg register --bop`, `eval bop` and the tests.

use super::{BopDataset, BopError, MaskSource};
use crate::cloud::PointCloud;
use crate::depth::{BackprojectOptions, depth_to_points};
use crate::mesh::Mesh;
use crate::transform::RigidTransform;

/// One object instance of a BOP image.
#[derive(Clone, Debug, PartialEq)]
pub struct BopTarget {
    /// Camera-frame points of the object (dataset unit, BOP: mm), no normals.
    pub cloud: PointCloud,
    /// The ground-truth `camera_from_model`, as in `scene_gt.json`.
    pub camera_from_model: RigidTransform,
    /// Index of the instance in the image's `scene_gt.json` list.
    pub gt_idx: usize,
    /// `mask_visib/` file, or estimated from the ground truth when the file is absent.
    pub mask_source: MaskSource,
    /// From `models/models_info.json` when that file lists the object.
    pub diameter: Option<f32>,
    /// Whether `models_info.json` lists symmetries for the object (use ADD-S).
    pub symmetric: bool,
}

/// Loads object `obj_id` of image `im_id` in scene `scene_id`: depth × `depth_scale`,
/// back-projected inside the visible mask (BOP's `mask_visib` file, or estimated by
/// rendering `mesh` — the object's model — at the ground-truth pose, as the toolkit does).
/// The image's first instance of the object ([`load_bop_instance`] for the others).
pub fn load_bop_target(
    dataset: &BopDataset,
    scene_id: u32,
    im_id: u32,
    obj_id: u32,
    mesh: &Mesh,
) -> Result<BopTarget, BopError> {
    load_bop_instance(dataset, scene_id, im_id, obj_id, 0, mesh)
}

/// [`load_bop_target`] for the `instance`-th instance (0-based, in `scene_gt.json`'s order)
/// of `obj_id` in the image.
pub fn load_bop_instance(
    dataset: &BopDataset,
    scene_id: u32,
    im_id: u32,
    obj_id: u32,
    instance: usize,
    mesh: &Mesh,
) -> Result<BopTarget, BopError> {
    let scene = dataset.scene(scene_id)?;
    let image = scene.image(im_id)?;
    let (gt_idx, object) = image.instances_of(obj_id).nth(instance).ok_or_else(|| {
        let shown: Vec<String> = image.objects.iter().map(|o| o.obj_id.to_string()).collect();
        let what = match image.instances_of(obj_id).count() {
            0 => format!(
                "object {obj_id} in image {im_id} (it shows objects {})",
                shown.join(", ")
            ),
            n => format!(
                "instance {instance} of object {obj_id} in image {im_id} (it shows {n}, \
                 numbered from 0)"
            ),
        };
        BopError::Missing {
            path: scene.dir.join("scene_gt.json"),
            what,
        }
    })?;
    let info = dataset
        .models_info()
        .ok()
        .and_then(|m| m.get(&obj_id).cloned());
    if let Some(i) = &info {
        check_model_unit(dataset, obj_id, i, mesh)?;
    }
    let depth = scene.load_depth(im_id)?;
    let (mask, mask_source) = scene.visible_mask(im_id, gt_idx, &depth, mesh)?;
    let opts = BackprojectOptions {
        depth_scale: image.depth_scale,
        mask: Some(&mask),
        ..Default::default()
    };
    let cloud =
        depth_to_points(&depth, &image.camera, &opts).map_err(|source| BopError::Depth {
            context: format!("image {im_id}, object {obj_id}: back-projection"),
            source,
        })?;
    Ok(BopTarget {
        cloud,
        camera_from_model: object.camera_from_model,
        gt_idx,
        mask_source,
        diameter: info.as_ref().map(|i| i.diameter),
        symmetric: info.as_ref().is_some_and(|i| {
            !i.symmetries_discrete.is_empty() || !i.symmetries_continuous.is_empty()
        }),
    })
}

/// [`BopError::ModelUnit`] when `mesh`'s bounding box and the dataset's box for the object
/// (`models_info.json`'s `size`) are more than [`super::MODEL_UNIT_RATIO`] apart: the
/// visible mask is estimated by rendering `mesh` at the ground truth (in the dataset's unit),
/// so a model in metres would find no depth under a mask a thousandth of the object's size.
fn check_model_unit(
    dataset: &BopDataset,
    obj_id: u32,
    info: &super::ModelInfo,
    mesh: &Mesh,
) -> Result<(), BopError> {
    let Some((lo, hi)) = mesh.bounds() else {
        return Ok(());
    };
    let (given, expected) = ((hi - lo).length(), info.size.length());
    if !(given > 0.0 && expected > 0.0 && given.is_finite()) {
        return Ok(());
    }
    let ratio = (given / expected).max(expected / given);
    if ratio > super::MODEL_UNIT_RATIO {
        return Err(BopError::ModelUnit {
            obj_id,
            given,
            dataset: expected,
            ratio,
            path: dataset.models_info_path(),
        });
    }
    Ok(())
}
