//! The benchmark exports (feature `bench`) for `scripts/bench-*`; left out of the npm
//! package's artifacts.

use wasm_bindgen::prelude::*;

use super::convert;
use super::error::{Code, WebError, with};

/// Throughput of synthetic training pairs (rendered-depth protocol, reference sizes, procedural
/// corpus, one thread): makes `count` pairs from `seed` (a BigInt) and returns
/// `realreg::synth::bench::BenchReport` as JSON, timed with `Date.now()`.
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
#[cfg(feature = "net")]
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

/// The ICP timing case of `realreg::classical::bench` on a PCD file's bytes, timed with
/// `performance.now()` (falling back to `Date.now()`); returns its report as JSON.
#[wasm_bindgen(js_name = benchIcp)]
pub fn bench_icp(pcd: &[u8], voxel: f32, repeat: usize) -> Result<String, JsValue> {
    let report = crate::classical::bench::run_icp_case(pcd, voxel, repeat, &mut convert::now_ms)
        .map_err(|e| WebError::invalid(e))?;
    Ok(report.to_json())
}
