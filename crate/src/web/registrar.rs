//! The registrar: a device and the BPNet weights it runs; it starts registrations
//! ([`WasmJob`]) and fine-tuning ([`WasmTrainer`]).

use std::rc::Rc;

use wasm_bindgen::prelude::*;

use super::convert::{self, Obj, points};
use super::engine;
use super::error::{Code, WebError};
use super::image::mesh_of;
use super::options::{self, MAX_NET_POINTS, MIN_NET_POINTS, net_points_in_range};
use super::types::{RawRegisterOptions, RawTrainOptions};
use super::wasm_job::WasmJob;
use super::wasm_trainer::WasmTrainer;
use super::{job, train};

/// A registrar: a device (CPU, or WebGPU in a browser) and the BPNet weights it runs.
#[wasm_bindgen]
pub struct WasmRegistrar {
    engine: Rc<engine::Engine>,
}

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
        options::check_applicable(method, &o, init.is_some())?;
        let refine = o.refine(def_refine)?;
        let ransac = o.ransac()?;
        let verify = o.verify()?;
        let model = convert::cloud(model, model_normals.as_deref(), "model")?;
        let target = convert::cloud(target, target_normals.as_deref(), "target")?;
        let init = init
            .map(|m| convert::pose(&m, "initCameraFromModel"))
            .transpose()?;
        net_points_in_range(&[("numSource", o.num_source), ("numTarget", o.num_target)])?;
        let draws = options::draws(o.draws)?;
        let opts = crate::register::RegisterOptions {
            method,
            refine,
            voxel_size: o.voxel_size,
            max_correspondence_distance: o.max_correspondence_distance,
            iterations: o.iterations,
            seed: o.seed.unwrap_or(0),
            init,
            viewpoint: o.viewpoint.map(|v| v.0).unwrap_or_default(),
            ransac,
            verify,
        };
        let job = job::Job::new(
            self.engine.clone(),
            model,
            target,
            opts,
            o.num_source,
            o.num_target,
            draws,
        )?;
        Ok(WasmJob::new(job))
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
                if !(MIN_NET_POINTS..=MAX_NET_POINTS).contains(&n) {
                    return Err(WebError::invalid(format!(
                        "{what} has {n} points; the network takes {MIN_NET_POINTS} to {MAX_NET_POINTS}"
                    ))
                    .into());
                }
            }
            net.check_async_device(&engine.device)
                .map_err(super::error::net_error)?;
            // The score map read back, Sinkhorn (or the softmax) on the host: the inference
            // path of `Bpnet::predict`.
            let input = net.pair_input(&s, &t, &engine.device);
            let scores = crate::net::read_f32(net.scores(input))
                .await
                .map_err(|e| WebError::new(Code::Internal, format!("readback: {e}")))?;
            let mut values = net.log_probabilities(&scores, s.len(), t.len());
            crate::net::vector::exp_in_place(&mut values);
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
        net_points_in_range(&[("numSource", o.num_source), ("numTarget", o.num_target)])?;
        let mesh = mesh_of(vertices, triangles)?;
        let job = train::TrainJob::new(self.engine.clone(), mesh, o)?;
        Ok(WasmTrainer::new(job))
    }
}

impl Default for WasmRegistrar {
    fn default() -> Self {
        Self::new()
    }
}
