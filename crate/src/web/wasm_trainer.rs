//! Fine-tuning in progress, as JS holds it: one optimiser step per call.

use std::cell::RefCell;
use std::rc::Rc;

use wasm_bindgen::prelude::*;

use super::error::busy;
use super::train;

/// Fine-tuning in progress: `iters` steps, then `finish` for the weights.
#[wasm_bindgen]
pub struct WasmTrainer {
    state: Rc<RefCell<train::TrainJob>>,
}

impl WasmTrainer {
    pub(super) fn new(job: train::TrainJob) -> Self {
        WasmTrainer {
            state: Rc::new(RefCell::new(job)),
        }
    }
}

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
