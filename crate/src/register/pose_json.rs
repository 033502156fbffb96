//! JSON for `realreg register`: poses with BOP's names (`cam_R_m2c` row-major 9,
//! `cam_t_m2c` 3, in the model's unit), cameras (a BOP `scene_camera.json` entry
//! `{"cam_K": [9], "depth_scale": s}` or BOP's `camera.json` `{fx, fy, cx, cy, depth_scale}`)
//! and registration results. Errors name the input and the key.

use serde_json::{Map, Value, json};

use crate::camera::Intrinsics;
use crate::io::bop::ROTATION_TOLERANCE;
use crate::registration::RegistrationResult;
use crate::transform::RigidTransform;

/// A pose or camera JSON that cannot be used; `input` names the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JsonError {
    #[error("{input}: not valid JSON: {message}")]
    Syntax { input: String, message: String },
    #[error("{input}: expected a JSON object, found {found}")]
    NotAnObject { input: String, found: String },
    #[error("{input}: missing key {key}")]
    Missing { input: String, key: &'static str },
    #[error("{input}: {key}: {message}")]
    Field {
        input: String,
        key: &'static str,
        message: String,
    },
}

/// A camera: intrinsics and the raw-to-metric depth factor (default 1.0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraJson {
    pub intrinsics: Intrinsics,
    pub depth_scale: f32,
}

fn object(text: &str, input: &str) -> Result<Map<String, Value>, JsonError> {
    let v: Value = serde_json::from_str(text).map_err(|e| JsonError::Syntax {
        input: input.to_owned(),
        message: e.to_string(),
    })?;
    match v {
        Value::Object(m) => Ok(m),
        other => Err(JsonError::NotAnObject {
            input: input.to_owned(),
            found: other.to_string().chars().take(40).collect(),
        }),
    }
}

fn numbers(
    m: &Map<String, Value>,
    key: &'static str,
    len: usize,
    input: &str,
) -> Result<Vec<f64>, JsonError> {
    let field = |message: String| JsonError::Field {
        input: input.to_owned(),
        key,
        message,
    };
    let v = m.get(key).ok_or_else(|| JsonError::Missing {
        input: input.to_owned(),
        key,
    })?;
    let arr = v
        .as_array()
        .ok_or_else(|| field(format!("expected an array of {len} numbers, found {v}")))?;
    if arr.len() != len {
        return Err(field(format!("has {} numbers, expected {len}", arr.len())));
    }
    arr.iter()
        .enumerate()
        .map(|(i, x)| {
            x.as_f64()
                .filter(|f| f.is_finite())
                .ok_or_else(|| field(format!("entry {i} is {x}, expected a finite number")))
        })
        .collect()
}

/// `{"cam_R_m2c": [9], "cam_t_m2c": [3]}` (extra keys ignored, so a `scene_gt.json` entry
/// works). The rotation is checked within BOP's tolerance and orthonormalised.
pub fn parse_pose(text: &str, input: &str) -> Result<RigidTransform, JsonError> {
    let m = object(text, input)?;
    let r = numbers(&m, "cam_R_m2c", 9, input)?;
    let t = numbers(&m, "cam_t_m2c", 3, input)?;
    let pose = RigidTransform::from_row_major(&r, &t, ROTATION_TOLERANCE).map_err(|e| {
        JsonError::Field {
            input: input.to_owned(),
            key: "cam_R_m2c",
            message: e.to_string(),
        }
    })?;
    Ok(pose.orthonormalized())
}

/// A camera JSON: `cam_K` (row-major 9) or `fx, fy, cx, cy`; `depth_scale` optional (1.0).
pub fn parse_camera(text: &str, input: &str) -> Result<CameraJson, JsonError> {
    let m = object(text, input)?;
    // A whole BOP scene_camera.json is keyed by image id: say which entry to give.
    if !m.contains_key("cam_K")
        && let Some((id, _)) = m.iter().find(|(_, v)| v.get("cam_K").is_some())
    {
        return Err(JsonError::Field {
            input: input.to_owned(),
            key: "cam_K",
            message: format!(
                "missing; this looks like a BOP scene_camera.json keyed by image id: give one \
                 image's entry, e.g. the object under \"{id}\""
            ),
        });
    }
    let intrinsics = if m.contains_key("cam_K") || !m.contains_key("fx") {
        let k = numbers(&m, "cam_K", 9, input)?;
        Intrinsics::from_k_row_major(&k).map_err(|e| JsonError::Field {
            input: input.to_owned(),
            key: "cam_K",
            message: e.to_string(),
        })?
    } else {
        let mut f = [0.0f32; 4];
        for (slot, key) in f.iter_mut().zip(["fx", "fy", "cx", "cy"]) {
            *slot = scalar(&m, key, input)?.ok_or_else(|| JsonError::Missing {
                input: input.to_owned(),
                key,
            })? as f32;
        }
        Intrinsics::new(f[0], f[1], f[2], f[3])
    };
    let depth_scale = scalar(&m, "depth_scale", input)?.unwrap_or(1.0) as f32;
    if !(depth_scale.is_finite() && depth_scale > 0.0) {
        return Err(JsonError::Field {
            input: input.to_owned(),
            key: "depth_scale",
            message: format!("is {depth_scale}, expected a positive number"),
        });
    }
    Ok(CameraJson {
        intrinsics,
        depth_scale,
    })
}

fn scalar(
    m: &Map<String, Value>,
    key: &'static str,
    input: &str,
) -> Result<Option<f64>, JsonError> {
    match m.get(key) {
        None => Ok(None),
        Some(v) => v
            .as_f64()
            .filter(|x| x.is_finite())
            .map(Some)
            .ok_or_else(|| JsonError::Field {
                input: input.to_owned(),
                key,
                message: format!("is {v}, expected a finite number"),
            }),
    }
}

/// `cam_R_m2c` (row-major 9), `cam_t_m2c` (3) and `matrix` (4×4 column-major 16).
pub fn pose_json(pose: &RigidTransform) -> Map<String, Value> {
    let (r, t) = pose.to_row_major();
    let mut m = Map::new();
    m.insert("cam_R_m2c".into(), json!(r));
    m.insert("cam_t_m2c".into(), json!(t));
    m.insert("matrix".into(), json!(pose.to_cols_array()));
    m
}

/// [`pose_json`] of the result's transform plus `fitness`, `inlier_rmse`, `inliers`,
/// `converged`, `iterations`, `time_ms`.
pub fn result_json(r: &RegistrationResult) -> Map<String, Value> {
    let mut m = pose_json(&r.target_from_source);
    m.insert("fitness".into(), json!(r.fitness));
    m.insert("inlier_rmse".into(), json!(r.inlier_rmse));
    m.insert("inliers".into(), json!(r.inliers));
    m.insert("converged".into(), json!(r.converged));
    m.insert("iterations".into(), json!(r.iterations));
    m.insert("time_ms".into(), json!(r.time_ms));
    m
}

#[cfg(test)]
mod tests;
