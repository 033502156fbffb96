//! The boundary's schema, from the Rust types themselves: the error codes, the method and
//! refinement names, every options object's keys and the limits and defaults the facade
//! needs. `pkg/test/schema.test.mjs` compares it with `pkg/src/types.ts` and
//! `pkg/src/errors.ts`, so the TypeScript declarations cannot drift from what the core
//! accepts, and the facade reads its defaults from here ([`boundary_schema`]) instead of
//! repeating them.

use wasm_bindgen::prelude::*;

use super::convert::Obj;
use super::error::Code;
use super::options::{DepthOptions, RegisterOpts, TrainOpts, VisibleMaskOptions, field_names};
use crate::register::{Method, Refine};

fn strings(values: impl IntoIterator<Item = &'static str>) -> JsValue {
    let a = js_sys::Array::new();
    for v in values {
        a.push(&JsValue::from_str(v));
    }
    a.into()
}

/// `{ errorCodes, methods, refinements, options: { register, train, depthToPoints,
/// visibleMask }, limits: { maxNetPoints, modelSamples, maxSurfaceSamples, lowConfidence } }`:
/// the names as the
/// core parses them (camelCase keys).
#[wasm_bindgen(js_name = boundarySchema)]
pub fn boundary_schema() -> JsValue {
    let options = Obj::new()
        .set(
            "register",
            strings(field_names::<RegisterOpts>().iter().copied()),
        )
        .set("train", strings(field_names::<TrainOpts>().iter().copied()))
        .set(
            "depthToPoints",
            strings(field_names::<DepthOptions>().iter().copied()),
        )
        .set(
            "visibleMask",
            strings(field_names::<VisibleMaskOptions>().iter().copied()),
        )
        .done();
    let limits = Obj::new()
        .set("maxNetPoints", super::options::MAX_NET_POINTS as f64)
        .set("modelSamples", crate::register::MODEL_SAMPLES as f64)
        .set(
            "maxSurfaceSamples",
            super::geometry::MAX_SURFACE_SAMPLES as f64,
        )
        .set("lowConfidence", crate::register::LOW_CONFIDENCE as f64)
        .done();
    Obj::new()
        .set("errorCodes", strings(Code::ALL.iter().map(|c| c.as_str())))
        .set("methods", strings(Method::NAMES))
        .set("refinements", strings(Refine::NAMES))
        .set("options", options)
        .set("limits", limits)
        .done()
}
