//! Geometry on typed arrays: depth back-projection, surface samples, the visible mask of a
//! posed mesh, Kabsch and ICP.

use wasm_bindgen::prelude::*;

use super::convert::{self, Obj, points};
use super::error::{self, Code, WebError, with};
use super::image::{back_project, depth_image, intrinsics, mesh_of};
use super::options;
use super::types::{RawDepthOptions, RawSample, RawVisibleMaskOptions};
use crate::cloud;
use crate::kabsch;

/// Back-projects a `width × height` depth image (row-major) with `K` (row-major, 9 numbers);
/// metric depth = raw × `depth_scale`. `mask` (optional, one byte per pixel, non-zero = use)
/// restricts the pixels. Returns camera-frame points, xyz interleaved.
#[wasm_bindgen(js_name = depthToPoints)]
pub fn depth_to_points(
    depth: &[u16],
    width: usize,
    height: usize,
    k: &[f64],
    depth_scale: f32,
    mask: Option<Vec<u8>>,
) -> Result<Vec<f32>, JsValue> {
    let options = options::DepthOptions {
        width,
        height,
        k: k.to_vec(),
        depth_scale,
        erode_mask_px: 0,
        max_distance_from_median: None,
    };
    Ok(back_project(depth, mask, &options)?)
}

/// [`depth_to_points`] with an options object (`RawDepthOptions`).
#[wasm_bindgen(js_name = depthToPointsWith)]
pub fn depth_to_points_with(
    depth: &[u16],
    mask: Option<Vec<u8>>,
    options: RawDepthOptions,
) -> Result<Vec<f32>, JsValue> {
    let options: options::DepthOptions = options::parse_required(options.into(), "depthToPoints")?;
    Ok(back_project(depth, mask, &options)?)
}

/// The most surface samples one call draws (`sampleSurface`, fine-tuning's
/// `surfaceSamples`): about 140 MB of points and normals.
pub const MAX_SURFACE_SAMPLES: usize = 5_000_000;

/// `count` area-weighted surface samples of a mesh (seeded), with their face normals:
/// `{ points, normals }`, xyz interleaved. A mesh without area gives its vertices (no normals).

#[wasm_bindgen(js_name = sampleSurface)]
pub fn sample_surface(
    vertices: &[f32],
    triangles: &[u32],
    count: usize,
    seed: u64,
) -> Result<RawSample, JsValue> {
    let mesh = mesh_of(vertices, triangles)?;
    if mesh.vertices.is_empty() {
        return Err(WebError::invalid("mesh has no vertices").into());
    }
    if count == 0 || count > MAX_SURFACE_SAMPLES {
        return Err(WebError::invalid(format!(
            "count is {count}; it must be in 1..={MAX_SURFACE_SAMPLES}"
        ))
        .into());
    }
    let mut c = crate::render::sample_surface(&mesh, count, seed);
    if c.is_empty() {
        c = mesh.vertex_cloud();
    }
    let normals = c.normals.as_deref().map(cloud::flatten).unwrap_or_default();
    Ok(Obj::new()
        .f32s("points", &c.to_flat())
        .f32s("normals", &normals)
        .done()
        .unchecked_into())
}

/// The visible mask of a mesh posed at `camera_from_model` (column-major 4×4) in a depth
/// image, as the BOP toolkit computes it (render the model, keep its pixels where the
/// measurement is not more than `delta` in front of it, or missing). One byte per pixel.
#[wasm_bindgen(js_name = visibleMask)]
pub fn visible_mask(
    depth: &[u16],
    vertices: &[f32],
    triangles: &[u32],
    camera_from_model: &[f32],
    options: RawVisibleMaskOptions,
) -> Result<Vec<u8>, JsValue> {
    let o: options::VisibleMaskOptions = options::parse_required(options.into(), "visibleMask")?;
    let k = intrinsics(&o.k)?;
    let image = depth_image(depth, o.width, o.height)?;
    let mesh = mesh_of(vertices, triangles)?;
    let pose = convert::pose(camera_from_model, "cameraFromModel")?;
    if !(o.delta.is_finite() && o.delta >= 0.0) {
        return Err(
            WebError::invalid(format!("delta is {}; it must be finite, ≥ 0", o.delta)).into(),
        );
    }
    let mask =
        crate::render::visibility::visible_mask(&image, o.depth_scale, &k, &mesh, &pose, o.delta)
            .map_err(|e| WebError::invalid(e.to_string()))?;
    Ok(mask.data.iter().map(|&b| u8::from(b)).collect())
}

/// The rigid transform `target ≈ R · source + t` of corresponding points (xyz interleaved,
/// same length), optionally weighted; a column-major 4×4 `Float32Array(16)`.
#[wasm_bindgen]
pub fn kabsch(
    source: &[f32],
    target: &[f32],
    weights: Option<Vec<f32>>,
) -> Result<Vec<f32>, JsValue> {
    let (s, t) = (points(source, "source")?, points(target, "target")?);
    let fit = kabsch::weighted_kabsch(&s, &t, weights.as_deref())
        .map_err(with(Code::RegistrationFailed))?;
    Ok(fit.to_cols_array().to_vec())
}

/// Point-to-point (or, with `target_normals`, point-to-plane) ICP of `source` onto `target`
/// (xyz interleaved) from `init` (column-major 4×4), with Open3D's convergence defaults.
/// Returns `[matrix (16, column-major), fitness, inlier_rmse, iterations, converged (0/1)]`.
#[wasm_bindgen]
pub fn icp(
    source: &[f32],
    target: &[f32],
    target_normals: Option<Vec<f32>>,
    init: &[f32],
    max_correspondence_distance: f32,
    max_iterations: usize,
) -> Result<Vec<f32>, JsValue> {
    use crate::classical::icp::{IcpOptions, IcpVariant};
    let source = convert::cloud(source, None, "source")?;
    let target = convert::cloud(target, target_normals.as_deref(), "target")?;
    let variant = if target.normals.is_some() {
        IcpVariant::PointToPlane
    } else {
        IcpVariant::PointToPoint
    };
    let init = convert::pose(init, "init")?;
    let opts = IcpOptions {
        max_iterations,
        variant,
        ..IcpOptions::new(max_correspondence_distance)
    };
    let r = crate::classical::icp::icp(&source, &target, &init, &opts)
        .map_err(|e| error::register_error(e.into()))?;
    let mut out = r.target_from_source.to_cols_array().to_vec();
    out.extend([
        r.fitness,
        r.inlier_rmse,
        r.iterations as f32,
        if r.converged { 1.0 } else { 0.0 },
    ]);
    Ok(out)
}
