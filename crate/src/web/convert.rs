//! Typed arrays in, JS objects out: the checks every buffer gets at the boundary (length a
//! multiple of 3, finite coordinates, non-empty where it must be) and the result objects.

use glam::Vec3;
use wasm_bindgen::JsValue;

use super::error::{WebError, WebResult};
use crate::cloud::{self, PointCloud};
use crate::registration::RegistrationResult;
use crate::transform::RigidTransform;

/// Points from an xyz-interleaved array; `what` names the argument in the error.
pub fn points(xyz: &[f32], what: &str) -> WebResult<Vec<Vec3>> {
    let pts = cloud::unflatten(xyz).ok_or_else(|| {
        WebError::invalid(format!(
            "{what} has {} numbers, not a multiple of 3",
            xyz.len()
        ))
    })?;
    if let Some(i) = xyz.iter().position(|v| !v.is_finite()) {
        return Err(WebError::invalid(format!(
            "{what}: point {} has a non-finite coordinate ({})",
            i / 3,
            xyz[i]
        )));
    }
    Ok(pts)
}

/// A non-empty cloud with optional normals (same count as the points).
pub fn cloud(xyz: &[f32], normals: Option<&[f32]>, what: &str) -> WebResult<PointCloud> {
    let pts = points(xyz, what)?;
    if pts.is_empty() {
        return Err(WebError::invalid(format!("{what} is empty")));
    }
    match normals {
        None => Ok(PointCloud::new(pts)),
        Some(n) => {
            let n = points(n, &format!("{what} normals"))?;
            if n.len() != pts.len() {
                return Err(WebError::invalid(format!(
                    "{what} has {} normals for {} points",
                    n.len(),
                    pts.len()
                )));
            }
            Ok(PointCloud::with_normals(pts, n))
        }
    }
}

/// A rigid `camera_from_model` from a column-major 4×4.
pub fn pose(m: &[f32], what: &str) -> WebResult<RigidTransform> {
    if m.len() != 16 {
        return Err(WebError::invalid(format!(
            "{what} has {} numbers; a column-major 4×4 matrix has 16",
            m.len()
        )));
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(WebError::invalid(format!("{what} has a non-finite entry")));
    }
    RigidTransform::from_cols_slice(m, 1e-3).map_err(|e| WebError::invalid(format!("{what}: {e}")))
}

/// Milliseconds from `performance.now()` (falling back to `Date.now()`).
pub fn now_ms() -> f64 {
    let global = js_sys::global();
    let perf = js_sys::Reflect::get(&global, &"performance".into()).unwrap_or(JsValue::UNDEFINED);
    if !perf.is_undefined() {
        if let Ok(f) = js_sys::Reflect::get(&perf, &"now".into()) {
            if let Some(f) = wasm_bindgen::JsCast::dyn_ref::<js_sys::Function>(&f) {
                if let Some(v) = f.call0(&perf).ok().and_then(|v| v.as_f64()) {
                    return v;
                }
            }
        }
    }
    js_sys::Date::now()
}

/// A small helper for building plain JS objects.
pub struct Obj(pub js_sys::Object);

impl Obj {
    pub fn new() -> Self {
        Obj(js_sys::Object::new())
    }

    pub fn set(self, key: &str, value: impl Into<JsValue>) -> Self {
        let _ = js_sys::Reflect::set(&self.0, &key.into(), &value.into());
        self
    }

    pub fn f32s(self, key: &str, values: &[f32]) -> Self {
        let a = js_sys::Float32Array::from(values);
        self.set(key, a)
    }

    pub fn numbers(self, key: &str, values: &[f32]) -> Self {
        let a = js_sys::Array::new();
        for &v in values {
            a.push(&JsValue::from_f64(v as f64));
        }
        self.set(key, a)
    }

    pub fn done(self) -> JsValue {
        self.0.into()
    }
}

impl Default for Obj {
    fn default() -> Self {
        Self::new()
    }
}

/// The pose fields shared by results: `cameraFromModel` (column-major `Float32Array(16)`),
/// `rotation` (row-major 9, BOP `cam_R_m2c`), `translation` (3, BOP `cam_t_m2c`).
pub fn pose_fields(o: Obj, t: &RigidTransform) -> Obj {
    let (r, tr) = t.to_row_major();
    o.f32s("cameraFromModel", &t.to_cols_array())
        .numbers("rotation", &r)
        .numbers("translation", &tr)
}

/// One stage's result as a JS object.
pub fn result_object(r: &RegistrationResult) -> Obj {
    pose_fields(Obj::new(), &r.target_from_source)
        .set("fitness", r.fitness as f64)
        .set("inlierRmse", r.inlier_rmse as f64)
        .set("inliers", r.inliers as f64)
        .set("converged", r.converged)
        .set("iterations", r.iterations as f64)
}
