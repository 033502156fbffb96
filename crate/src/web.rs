//! The wasm-bindgen surface: the only file that knows about JS. Large buffers cross as typed
//! arrays (`Float32Array` xyz interleaved, `Uint16Array` depth, `Uint8Array` mask); poses as a
//! column-major `Float32Array(16)`; options objects are camelCase with defaults and reject
//! unknown fields. Every error is a JS `Error` with a stable `code` ([`error::Code`]); nothing
//! here panics on bad input.
//!
//! The npm package (`pkg/`) wraps this raw surface in a typed facade (`Registrar`,
//! `loadMesh`, `depthToPoints`, the Worker wrapper); the helpers live in `web/`.

mod convert;
#[cfg(feature = "net")]
mod engine;
mod error;
mod image;
#[cfg(feature = "net")]
mod job;
mod options;
mod schema;
#[cfg(feature = "net")]
mod train;

use std::cell::RefCell;
use std::rc::Rc;

use wasm_bindgen::prelude::*;

use crate::cloud;
use crate::io::{self, CloudFormat, MeshFormat};
use crate::kabsch;
use convert::{Obj, points};
use error::{Code, WebError, format_error, with};
use image::{back_project, depth_image, intrinsics, mesh_of};

/// The most points (and pairs per fine-tuning batch) the network takes from JS: a bound that
/// keeps one forward pass within a browser tab's memory.
pub const MAX_NET_POINTS: usize = 4096;

/// [`WebError`] (INVALID_INPUT) naming the first option above [`MAX_NET_POINTS`].
fn at_most_net_points(options: &[(&str, Option<usize>)]) -> Result<(), WebError> {
    match options
        .iter()
        .find(|(_, v)| v.is_some_and(|v| v > MAX_NET_POINTS))
    {
        Some((name, _)) => Err(WebError::invalid(format!(
            "{name} must be at most {MAX_NET_POINTS}"
        ))),
        None => Ok(()),
    }
}

#[wasm_bindgen(start)]
fn start() {
    console_error_panic_hook::set_once();
}

#[wasm_bindgen(typescript_custom_section)]
const TS_TYPES: &'static str = r#"
/** Options of `depthToPointsWith` (lengths in the depth's metric unit). */
export interface RawDepthOptions {
  width: number;
  height: number;
  /** Row-major 3×3 pinhole intrinsics `[fx,0,cx, 0,fy,cy, 0,0,1]`. */
  K: ArrayLike<number>;
  /** Metric depth = raw × depthScale (default 1; BOP: millimetres). */
  depthScale?: number;
  erodeMaskPx?: number;
  maxDistanceFromMedian?: number | null;
}
/** Options of `visibleMask`. */
export interface RawVisibleMaskOptions {
  width: number;
  height: number;
  K: ArrayLike<number>;
  depthScale?: number;
  /** Visibility tolerance in the depth's metric unit (default 15, BOP's millimetres). */
  delta?: number;
}
/** Options of `WasmRegistrar.begin`. */
export interface RawRegisterOptions {
  method?: string;
  refine?: string;
  seed?: number;
  voxelSize?: number;
  maxCorrespondenceDistance?: number;
  iterations?: number;
  numSource?: number;
  numTarget?: number;
}
/** Options of `WasmRegistrar.trainer`. */
export interface RawTrainOptions {
  iters?: number;
  batch?: number;
  seed?: number;
  learningRate?: number;
  weightDecay?: number;
  numSource?: number;
  numTarget?: number;
  surfaceSamples?: number;
  fromScratch?: boolean;
}
export interface RawImage<T> { width: number; height: number; data: T }
export interface RawSample { points: Float32Array; normals: Float32Array }
"#;

#[wasm_bindgen]
extern "C" {
    #[wasm_bindgen(typescript_type = "RawDepthOptions")]
    pub type RawDepthOptions;
    #[wasm_bindgen(typescript_type = "RawVisibleMaskOptions")]
    pub type RawVisibleMaskOptions;
    #[wasm_bindgen(typescript_type = "RawRegisterOptions | undefined")]
    pub type RawRegisterOptions;
    #[wasm_bindgen(typescript_type = "RawTrainOptions | undefined")]
    pub type RawTrainOptions;
    #[wasm_bindgen(typescript_type = "RawImage<Uint16Array>")]
    pub type RawDepthImage;
    #[wasm_bindgen(typescript_type = "RawImage<Uint8Array>")]
    pub type RawMaskImage;
    #[wasm_bindgen(typescript_type = "RawSample")]
    pub type RawSample;
}

/// A parsed triangle mesh.
#[wasm_bindgen]
pub struct WasmMesh {
    inner: crate::Mesh,
}

#[wasm_bindgen]
impl WasmMesh {
    /// Vertex positions, xyz interleaved.
    #[wasm_bindgen(getter)]
    pub fn vertices(&self) -> Vec<f32> {
        cloud::flatten(&self.inner.vertices)
    }

    /// Triangle vertex indices, three per triangle.
    #[wasm_bindgen(getter)]
    pub fn triangles(&self) -> Vec<u32> {
        self.inner.triangles.iter().flatten().copied().collect()
    }

    #[wasm_bindgen(getter, js_name = vertexCount)]
    pub fn vertex_count(&self) -> usize {
        self.inner.vertices.len()
    }

    #[wasm_bindgen(getter, js_name = triangleCount)]
    pub fn triangle_count(&self) -> usize {
        self.inner.triangles.len()
    }
}

/// Parses a mesh (`format`: "off", "ply", "obj" or "stl").
#[wasm_bindgen(js_name = loadMesh)]
pub fn load_mesh(bytes: &[u8], format: &str) -> Result<WasmMesh, JsValue> {
    let format: MeshFormat = format.parse().map_err(with(Code::UnknownMethod))?;
    let inner = io::load_mesh(bytes, format, "<bytes>").map_err(format_error)?;
    Ok(WasmMesh { inner })
}

/// Parses a point cloud (`format`: "ply" or "pcd") into xyz interleaved.
#[wasm_bindgen(js_name = loadCloud)]
pub fn load_cloud(bytes: &[u8], format: &str) -> Result<Vec<f32>, JsValue> {
    let format: CloudFormat = format.parse().map_err(with(Code::UnknownMethod))?;
    Ok(io::load_cloud(bytes, format, "<bytes>")
        .map_err(format_error)?
        .to_flat())
}

/// A 16-bit depth PNG: `{ width, height, data: Uint16Array }` (raw values, row-major).
#[wasm_bindgen(js_name = readDepthPng)]
pub fn read_depth_png(bytes: &[u8]) -> Result<RawDepthImage, JsValue> {
    let d = io::read_depth_png(bytes, "<bytes>").map_err(format_error)?;
    Ok(Obj::new()
        .set("width", d.width as f64)
        .set("height", d.height as f64)
        .set("data", js_sys::Uint16Array::from(&d.data[..]))
        .done()
        .unchecked_into())
}

/// A mask PNG: `{ width, height, data: Uint8Array }` (1 = set).
#[wasm_bindgen(js_name = readMaskPng)]
pub fn read_mask_png(bytes: &[u8]) -> Result<RawMaskImage, JsValue> {
    let m = io::read_mask_png(bytes, "<bytes>").map_err(format_error)?;
    let data: Vec<u8> = m.data.iter().map(|&b| u8::from(b)).collect();
    Ok(Obj::new()
        .set("width", m.width as f64)
        .set("height", m.height as f64)
        .set("data", js_sys::Uint8Array::from(&data[..]))
        .done()
        .unchecked_into())
}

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
    if count == 0 || count > 5_000_000 {
        return Err(
            WebError::invalid(format!("count is {count}; it must be in 1..=5000000")).into(),
        );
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

/// Throughput of synthetic training pairs (rendered-depth protocol, reference sizes, procedural
/// corpus, one thread): makes `count` pairs from `seed` (a BigInt) and returns
/// `realreg::synth::bench::BenchReport` as JSON, timed with `Date.now()`.
#[cfg(feature = "bench")]
#[wasm_bindgen(js_name = benchSynth)]
pub fn bench_synth(count: usize, seed: u64) -> Result<String, JsValue> {
    let mut clock = || js_sys::Date::now() / 1000.0;
    let config = crate::synth::PairConfig::default();
    Ok(crate::synth::bench::run(&config, count, seed, &mut clock)
        .map_err(with(Code::InvalidInput))?
        .to_json())
}

/// BPNet's forward time on one pair (1024 source / 768 target points, freshly initialised
/// `size` = `small` | `reference`, one thread): `realreg::net::bench::ForwardBench` as JSON,
/// timed with `Date.now()` (the median of `repeat` passes after a warm-up).
#[cfg(all(feature = "net", feature = "bench"))]
#[wasm_bindgen(js_name = benchNet)]
pub fn bench_net(size: &str, repeat: usize) -> Result<String, JsValue> {
    let config = crate::net::BpnetConfig::preset(size).ok_or_else(|| {
        JsValue::from(WebError::invalid(format!(
            "size {size:?}: expected small or reference"
        )))
    })?;
    let mut clock = js_sys::Date::now;
    let b = crate::net::bench::bench_forward(&config, 1024, 768, repeat, &mut clock)
        .map_err(with(Code::InvalidInput))?;
    serde_json::to_string(&b).map_err(|e| JsValue::from_str(&e.to_string()))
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

/// The ICP timing case of `realreg::classical::bench` on a PCD file's bytes, timed with
/// `performance.now()` (falling back to `Date.now()`); returns its report as JSON.
#[cfg(feature = "bench")]
#[wasm_bindgen(js_name = benchIcp)]
pub fn bench_icp(pcd: &[u8], voxel: f32, repeat: usize) -> Result<String, JsValue> {
    let report = crate::classical::bench::run_icp_case(pcd, voxel, repeat, &mut convert::now_ms)
        .map_err(|e| WebError::invalid(e))?;
    Ok(report.to_json())
}

/// Whether this build carries the WebGPU backend (the separate, larger artifact).
#[wasm_bindgen(js_name = webgpuCompiled)]
pub fn webgpu_compiled() -> bool {
    cfg!(feature = "webgpu")
}

/// A registrar: a device (CPU, or WebGPU in a browser) and the BPNet weights it runs.
#[cfg(feature = "net")]
#[wasm_bindgen]
pub struct WasmRegistrar {
    engine: Rc<engine::Engine>,
}

#[cfg(feature = "net")]
fn busy() -> JsValue {
    WebError::new(
        Code::Busy,
        "this object is running an asynchronous call; await it first",
    )
    .into()
}

#[cfg(feature = "net")]
fn header_object(h: &crate::net::WeightsHeader) -> JsValue {
    let notes = serde_json::Value::Object(h.notes.clone()).to_string();
    Obj::new()
        .set("model", h.model.as_str())
        .set("preset", h.preset.as_str())
        .set("params", h.params as f64)
        .set("bytes", h.payload_len as f64)
        .set("crc32", h.crc32 as f64)
        .set(
            "notes",
            js_sys::JSON::parse(&notes).unwrap_or(JsValue::NULL),
        )
        .done()
}

#[cfg(feature = "net")]
#[wasm_bindgen]
impl WasmRegistrar {
    /// A registrar on burn's CPU device, without weights.
    #[wasm_bindgen(constructor)]
    pub fn new() -> WasmRegistrar {
        WasmRegistrar {
            engine: engine::Engine::cpu(),
        }
    }

    /// A registrar on the browser's WebGPU device (asynchronous initialisation); rejects with
    /// `BACKEND_UNAVAILABLE` where there is none or in a build without WebGPU.
    #[wasm_bindgen(js_name = createWebgpu)]
    pub fn create_webgpu() -> js_sys::Promise {
        wasm_bindgen_futures::future_to_promise(async move {
            #[cfg(feature = "webgpu")]
            {
                let engine = engine::Engine::webgpu().await?;
                Ok(JsValue::from(WasmRegistrar { engine }))
            }
            #[cfg(not(feature = "webgpu"))]
            {
                Err(WebError::new(
                    Code::BackendUnavailable,
                    "this build has no WebGPU backend (load the package's webgpu artifact)",
                )
                .into())
            }
        })
    }

    /// `"cpu"` or `"webgpu"`.
    #[wasm_bindgen(getter)]
    pub fn backend(&self) -> String {
        self.engine.backend.name().to_owned()
    }

    /// Loads a weights file (replacing the current network); returns its header.
    #[wasm_bindgen(js_name = loadWeights)]
    pub fn load_weights(&self, bytes: &[u8]) -> Result<JsValue, JsValue> {
        let h = self.engine.load_weights(bytes)?;
        Ok(header_object(&h))
    }

    #[wasm_bindgen(js_name = unloadWeights)]
    pub fn unload_weights(&self) {
        self.engine.unload();
    }

    /// The loaded weights' header (`null` without weights).
    #[wasm_bindgen(getter, js_name = weightsInfo)]
    pub fn weights_info(&self) -> JsValue {
        self.engine
            .header()
            .map_or(JsValue::NULL, |h| header_object(&h))
    }

    /// Starts a registration of `model` (model frame) to `target` (camera frame). `init`
    /// (column-major 4×4) is the ICP methods' start pose. `default_method` applies when the
    /// options name none (`register`: "bpnet" with ICP refinement; `refinePose`: "icp").
    #[allow(clippy::too_many_arguments)]
    pub fn begin(
        &self,
        model: &[f32],
        model_normals: Option<Vec<f32>>,
        target: &[f32],
        target_normals: Option<Vec<f32>>,
        init: Option<Vec<f32>>,
        options: RawRegisterOptions,
        default_method: &str,
    ) -> Result<WasmJob, JsValue> {
        let o: options::RegisterOpts = options::parse(options.into(), "register")?;
        let (def_method, def_refine) = match default_method {
            "refine" => (crate::register::Method::Icp, None),
            _ => (
                crate::register::Method::Bpnet,
                Some(crate::register::Refine::Icp),
            ),
        };
        let method = o.method(def_method)?;
        let refine = o.refine(def_refine)?;
        let model = convert::cloud(model, model_normals.as_deref(), "model")?;
        let target = convert::cloud(target, target_normals.as_deref(), "target")?;
        let init = init
            .map(|m| convert::pose(&m, "initCameraFromModel"))
            .transpose()?;
        at_most_net_points(&[("numSource", o.num_source), ("numTarget", o.num_target)])?;
        let opts = crate::register::RegisterOptions {
            method,
            refine,
            voxel_size: o.voxel_size,
            max_correspondence_distance: o.max_correspondence_distance,
            iterations: o.iterations,
            seed: o.seed.unwrap_or(0),
            init,
            viewpoint: Default::default(),
        };
        let job = job::Job::new(
            self.engine.clone(),
            model,
            target,
            opts,
            o.num_source,
            o.num_target,
        )?;
        Ok(WasmJob {
            state: Rc::new(RefCell::new(job)),
        })
    }

    /// The network's matching probabilities for two clouds as fed (normalised units, 3 to 4096
    /// points each): `{ values: Float32Array, rows, cols }`, `(N + 1) × (M + 1)` row-major
    /// with the outlier bins last (Sinkhorn). Asynchronous readback on every device.
    #[wasm_bindgen(js_name = matchProbabilities)]
    pub fn match_probabilities(&self, source: Vec<f32>, target: Vec<f32>) -> js_sys::Promise {
        let engine = self.engine.clone();
        wasm_bindgen_futures::future_to_promise(async move {
            let net = engine.require_net()?;
            let s = points(&source, "source")?;
            let t = points(&target, "target")?;
            for (what, n) in [("source", s.len()), ("target", t.len())] {
                if !(3..=MAX_NET_POINTS).contains(&n) {
                    return Err(WebError::invalid(format!(
                        "{what} has {n} points; the network takes 3 to {MAX_NET_POINTS}"
                    ))
                    .into());
                }
            }
            let input = net.pair_input(&s, &t, &engine.device);
            let values: Vec<f32> = crate::net::read_f32(net.forward(input))
                .await
                .map_err(|e| WebError::new(Code::Internal, format!("readback: {e}")))?
                .into_iter()
                .map(f32::exp)
                .collect();
            // Sinkhorn: (N + 1) × (M + 1) with the bins; softmax: N × M.
            let (rows, cols) = if values.len() == (s.len() + 1) * (t.len() + 1) {
                (s.len() + 1, t.len() + 1)
            } else {
                (s.len(), t.len())
            };
            Ok(Obj::new()
                .f32s("values", &values)
                .set("rows", rows as f64)
                .set("cols", cols as f64)
                .done())
        })
    }

    /// Starts fine-tuning on synthetic pairs rendered from a mesh (`RawTrainOptions`).
    pub fn trainer(
        &self,
        vertices: &[f32],
        triangles: &[u32],
        options: RawTrainOptions,
    ) -> Result<WasmTrainer, JsValue> {
        let o: options::TrainOpts = options::parse(options.into(), "trainer")?;
        at_most_net_points(&[
            ("numSource", o.num_source),
            ("numTarget", o.num_target),
            ("batch", Some(o.batch)),
        ])?;
        let mesh = mesh_of(vertices, triangles)?;
        let job = train::TrainJob::new(self.engine.clone(), mesh, o)?;
        Ok(WasmTrainer {
            state: Rc::new(RefCell::new(job)),
        })
    }
}

#[cfg(feature = "net")]
impl Default for WasmRegistrar {
    fn default() -> Self {
        Self::new()
    }
}

/// A registration in progress: run its stages in order, then read the result.
#[cfg(feature = "net")]
#[wasm_bindgen]
pub struct WasmJob {
    state: Rc<RefCell<job::Job>>,
}

#[cfg(feature = "net")]
#[wasm_bindgen]
impl WasmJob {
    /// The stage names, in order.
    pub fn stages(&self) -> Result<Vec<String>, JsValue> {
        Ok(self.state.try_borrow().map_err(|_| busy())?.stage_names())
    }

    /// The next stage's name (`undefined` when done).
    #[wasm_bindgen(js_name = nextStage)]
    pub fn next_stage(&self) -> Result<Option<String>, JsValue> {
        let job = self.state.try_borrow().map_err(|_| busy())?;
        Ok(job.next_stage().map(|s| s.name().to_owned()))
    }

    /// Whether the next stage must go through `runAsync` (a readback on WebGPU).
    #[wasm_bindgen(js_name = needsAsync)]
    pub fn needs_async(&self) -> Result<bool, JsValue> {
        Ok(self
            .state
            .try_borrow()
            .map_err(|_| busy())?
            .next_needs_async())
    }

    /// Runs the next stage.
    pub fn run(&self) -> Result<(), JsValue> {
        let mut job = self.state.try_borrow_mut().map_err(|_| busy())?;
        Ok(job.run()?)
    }

    /// Runs the next stage, awaiting its readback.
    #[wasm_bindgen(js_name = runAsync)]
    pub fn run_async(&self) -> js_sys::Promise {
        let state = self.state.clone();
        wasm_bindgen_futures::future_to_promise(async move {
            let mut job = state.try_borrow_mut().map_err(|_| busy())?;
            job.run_async().await?;
            Ok(JsValue::UNDEFINED)
        })
    }

    /// The result (after the last stage).
    pub fn result(&self) -> Result<JsValue, JsValue> {
        Ok(self.state.try_borrow().map_err(|_| busy())?.result()?)
    }
}

/// Fine-tuning in progress: `iters` steps, then `finish` for the weights.
#[cfg(feature = "net")]
#[wasm_bindgen]
pub struct WasmTrainer {
    state: Rc<RefCell<train::TrainJob>>,
}

#[cfg(feature = "net")]
#[wasm_bindgen]
impl WasmTrainer {
    #[wasm_bindgen(getter)]
    pub fn iters(&self) -> Result<usize, JsValue> {
        Ok(self.state.try_borrow().map_err(|_| busy())?.iters())
    }

    /// Steps done so far.
    #[wasm_bindgen(getter)]
    pub fn done(&self) -> Result<usize, JsValue> {
        Ok(self.state.try_borrow().map_err(|_| busy())?.done())
    }

    #[wasm_bindgen(js_name = needsAsync)]
    pub fn needs_async(&self) -> Result<bool, JsValue> {
        Ok(self.state.try_borrow().map_err(|_| busy())?.needs_async())
    }

    /// One step (CPU): `{ iteration, iters, loss }`.
    pub fn step(&self) -> Result<JsValue, JsValue> {
        Ok(self.state.try_borrow_mut().map_err(|_| busy())?.step()?)
    }

    /// One step with an asynchronous loss readback (required on WebGPU).
    #[wasm_bindgen(js_name = stepAsync)]
    pub fn step_async(&self) -> js_sys::Promise {
        let state = self.state.clone();
        wasm_bindgen_futures::future_to_promise(async move {
            let mut job = state.try_borrow_mut().map_err(|_| busy())?;
            Ok(job.step_async().await?)
        })
    }

    /// The losses of the steps so far.
    pub fn losses(&self) -> Result<Vec<f32>, JsValue> {
        Ok(self.state.try_borrow().map_err(|_| busy())?.losses())
    }

    /// The fine-tuned weights file; the registrar that made this trainer uses them from now on.
    pub fn finish(&self) -> Result<Vec<u8>, JsValue> {
        Ok(self.state.try_borrow_mut().map_err(|_| busy())?.finish()?)
    }

    /// `finish` with asynchronous parameter readbacks (required on WebGPU).
    #[wasm_bindgen(js_name = finishAsync)]
    pub fn finish_async(&self) -> js_sys::Promise {
        let state = self.state.clone();
        wasm_bindgen_futures::future_to_promise(async move {
            let mut job = state.try_borrow_mut().map_err(|_| busy())?;
            let bytes = job.finish_async().await?;
            Ok(js_sys::Uint8Array::from(bytes.as_slice()).into())
        })
    }
}
