//! Test fixture: one BOP object instance's scene points and ground truth, for the tests of
//! the methods below `register` (the points `register::bop::load_bop_target` gives).

use super::{BopDataset, BopError};
use crate::cloud::PointCloud;
use crate::depth::{BackprojectOptions, depth_to_points};
use crate::mesh::Mesh;
use crate::transform::RigidTransform;

/// One object instance of a BOP image.
pub(crate) struct ObjectTarget {
    /// Camera-frame points of the object (dataset unit, BOP: mm), no normals.
    pub cloud: PointCloud,
    /// The ground-truth `camera_from_model`, as in `scene_gt.json`.
    pub camera_from_model: RigidTransform,
}

/// Object `obj_id` of image `im_id` in scene `scene_id`: depth × `depth_scale`,
/// back-projected inside the visible mask (BOP's `mask_visib` file, or estimated by
/// rendering `mesh` — the object's model — at the ground-truth pose, as the toolkit does).
pub(crate) fn object_target(
    dataset: &BopDataset,
    scene_id: u32,
    im_id: u32,
    obj_id: u32,
    mesh: &Mesh,
) -> Result<ObjectTarget, BopError> {
    let scene = dataset.scene(scene_id)?;
    let image = scene.image(im_id)?;
    let (gt_idx, object) = image
        .objects
        .iter()
        .enumerate()
        .find(|(_, o)| o.obj_id == obj_id)
        .ok_or_else(|| BopError::Missing {
            path: scene.dir.join("scene_gt.json"),
            what: format!("object {obj_id} in image {im_id}"),
        })?;
    let depth = scene.load_depth(im_id)?;
    let (mask, _) = scene.visible_mask(im_id, gt_idx, &depth, mesh)?;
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
    Ok(ObjectTarget {
        cloud,
        camera_from_model: object.camera_from_model,
    })
}
