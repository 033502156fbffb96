//! Parsing of the BOP JSON files with error messages that name the file, the entry and
//! the key (e.g. `scene_gt.json: image 3, object 2: cam_R_m2c has 8 numbers, expected 9`).

use std::collections::BTreeMap;
use std::path::Path;

use glam::Vec3;
use serde_json::{Map, Value};

use super::{BopError, GtInfo, GtObject, ROTATION_TOLERANCE, SceneImage};
use crate::camera::Intrinsics;
use crate::transform::RigidTransform;

/// Reads and parses a JSON file.
pub(super) fn read_json(path: &Path) -> Result<Value, BopError> {
    let bytes = std::fs::read(path).map_err(|source| BopError::Io {
        path: path.to_owned(),
        source,
    })?;
    json_bytes(path, &bytes)
}

/// Parses JSON bytes that came from `path` (named in errors).
pub(super) fn json_bytes(path: &Path, bytes: &[u8]) -> Result<Value, BopError> {
    serde_json::from_slice(bytes).map_err(|source| BopError::Json {
        path: path.to_owned(),
        source,
    })
}

/// Where in a file: builds [`BopError::Field`]s.
pub(super) struct At<'a> {
    pub(super) path: &'a Path,
    pub(super) location: String,
}

impl At<'_> {
    pub(super) fn err(&self, message: impl Into<String>) -> BopError {
        BopError::Field {
            path: self.path.to_owned(),
            location: self.location.clone(),
            message: message.into(),
        }
    }

    pub(super) fn field<'v>(
        &self,
        obj: &'v Map<String, Value>,
        key: &str,
    ) -> Result<&'v Value, BopError> {
        obj.get(key)
            .ok_or_else(|| self.err(format!("missing key {key}")))
    }

    pub(super) fn number(&self, obj: &Map<String, Value>, key: &str) -> Result<f64, BopError> {
        let v = self.field(obj, key)?;
        v.as_f64()
            .ok_or_else(|| self.err(format!("{key} is {}, expected a number", kind(v))))
    }

    pub(super) fn count(&self, obj: &Map<String, Value>, key: &str) -> Result<u64, BopError> {
        let v = self.field(obj, key)?;
        v.as_u64()
            .ok_or_else(|| self.err(format!("{key} is {v}, expected a non-negative integer")))
    }

    pub(super) fn numbers(
        &self,
        v: &Value,
        key: &str,
        expected: usize,
    ) -> Result<Vec<f64>, BopError> {
        let arr = v
            .as_array()
            .ok_or_else(|| self.err(format!("{key} is {}, expected an array", kind(v))))?;
        if arr.len() != expected {
            return Err(self.err(format!(
                "{key} has {} numbers, expected {expected}",
                arr.len()
            )));
        }
        arr.iter()
            .enumerate()
            .map(|(i, x)| {
                x.as_f64().ok_or_else(|| {
                    self.err(format!("{key}[{i}] is {}, expected a number", kind(x)))
                })
            })
            .collect()
    }

    pub(super) fn numbers_at(
        &self,
        obj: &Map<String, Value>,
        key: &str,
        expected: usize,
    ) -> Result<Vec<f64>, BopError> {
        self.numbers(self.field(obj, key)?, key, expected)
    }
}

pub(super) fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// The top-level object `{ "<id>": … }` as `(id, value)` pairs.
pub(super) fn entries<'v>(
    path: &Path,
    root: &'v Value,
    what: &str,
) -> Result<Vec<(u32, &'v Value)>, BopError> {
    let top = At {
        path,
        location: "top level".to_owned(),
    };
    let obj = root.as_object().ok_or_else(|| {
        top.err(format!(
            "is {}, expected an object keyed by {what} id",
            kind(root)
        ))
    })?;
    obj.iter()
        .map(|(k, v)| {
            k.parse::<u32>()
                .map(|id| (id, v))
                .map_err(|_| top.err(format!("key {k:?} is not an {what} id")))
        })
        .collect()
}

pub(super) fn as_object<'v>(at: &At<'_>, v: &'v Value) -> Result<&'v Map<String, Value>, BopError> {
    v.as_object()
        .ok_or_else(|| at.err(format!("is {}, expected an object", kind(v))))
}

pub(super) fn as_array<'v>(at: &At<'_>, v: &'v Value) -> Result<&'v Vec<Value>, BopError> {
    v.as_array()
        .ok_or_else(|| at.err(format!("is {}, expected an array", kind(v))))
}

pub(super) fn vec3(v: &[f64]) -> Vec3 {
    Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

/// `scene_camera.json`: images with their camera and no objects yet.
pub(super) fn parse_scene_camera(
    path: &Path,
    root: &Value,
) -> Result<BTreeMap<u32, SceneImage>, BopError> {
    let mut images = BTreeMap::new();
    for (im_id, v) in entries(path, root, "image")? {
        let at = At {
            path,
            location: format!("image {im_id}"),
        };
        let obj = as_object(&at, v)?;
        let k = at.numbers_at(obj, "cam_K", 9)?;
        let camera = Intrinsics::from_k_row_major(&k).map_err(|e| at.err(format!("cam_K: {e}")))?;
        let depth_scale = at.number(obj, "depth_scale")? as f32;
        if !(depth_scale.is_finite() && depth_scale > 0.0) {
            return Err(at.err(format!(
                "depth_scale is {depth_scale}, expected a positive number"
            )));
        }
        images.insert(
            im_id,
            SceneImage {
                im_id,
                camera,
                depth_scale,
                objects: Vec::new(),
            },
        );
    }
    Ok(images)
}

/// `scene_gt_info.json`: per image, one entry per ground-truth object.
pub(super) fn parse_scene_gt_info(
    path: &Path,
    root: &Value,
) -> Result<BTreeMap<u32, Vec<GtInfo>>, BopError> {
    let mut out = BTreeMap::new();
    for (im_id, v) in entries(path, root, "image")? {
        let list = as_array(
            &At {
                path,
                location: format!("image {im_id}"),
            },
            v,
        )?;
        let mut infos = Vec::with_capacity(list.len());
        for (i, e) in list.iter().enumerate() {
            let at = At {
                path,
                location: format!("image {im_id}, object {i}"),
            };
            let obj = as_object(&at, e)?;
            let bbox = |key: &str| -> Result<[i64; 4], BopError> {
                let b = at.numbers_at(obj, key, 4)?;
                Ok([b[0] as i64, b[1] as i64, b[2] as i64, b[3] as i64])
            };
            infos.push(GtInfo {
                bbox_obj: bbox("bbox_obj")?,
                bbox_visib: bbox("bbox_visib")?,
                px_count_all: at.count(obj, "px_count_all")?,
                px_count_valid: at.count(obj, "px_count_valid")?,
                px_count_visib: at.count(obj, "px_count_visib")?,
                visib_fract: at.number(obj, "visib_fract")? as f32,
            });
        }
        out.insert(im_id, infos);
    }
    Ok(out)
}

/// `scene_gt.json`: fills the objects of `images` (and their info, when given).
pub(super) fn parse_scene_gt(
    path: &Path,
    root: &Value,
    images: &mut BTreeMap<u32, SceneImage>,
    infos: Option<&BTreeMap<u32, Vec<GtInfo>>>,
    info_path: &Path,
) -> Result<(), BopError> {
    for (im_id, v) in entries(path, root, "image")? {
        let image_at = At {
            path,
            location: format!("image {im_id}"),
        };
        let list = as_array(&image_at, v)?;
        let image_infos = match infos {
            Some(all) => {
                let i = all.get(&im_id).ok_or_else(|| BopError::Missing {
                    path: info_path.to_owned(),
                    what: format!("image {im_id}"),
                })?;
                if i.len() != list.len() {
                    let at = At {
                        path: info_path,
                        location: format!("image {im_id}"),
                    };
                    return Err(at.err(format!(
                        "has {} objects but scene_gt.json has {}",
                        i.len(),
                        list.len()
                    )));
                }
                Some(i)
            }
            None => None,
        };
        let mut objects = Vec::with_capacity(list.len());
        for (i, e) in list.iter().enumerate() {
            let at = At {
                path,
                location: format!("image {im_id}, object {i}"),
            };
            let obj = as_object(&at, e)?;
            let r = at.numbers_at(obj, "cam_R_m2c", 9)?;
            let t = at.numbers_at(obj, "cam_t_m2c", 3)?;
            let obj_id = u32::try_from(at.count(obj, "obj_id")?)
                .map_err(|_| at.err("obj_id does not fit in 32 bits"))?;
            let camera_from_model = RigidTransform::from_row_major(&r, &t, ROTATION_TOLERANCE)
                .map_err(|e| at.err(format!("cam_R_m2c/cam_t_m2c: {e}")))?;
            let info = image_infos.and_then(|infos| infos.get(i)).cloned();
            objects.push(GtObject {
                obj_id,
                camera_from_model,
                info,
            });
        }
        let image = images
            .get_mut(&im_id)
            .ok_or_else(|| image_at.err("has ground truth but no camera in scene_camera.json"))?;
        image.objects = objects;
    }
    Ok(())
}
