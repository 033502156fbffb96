//! A registration in progress, as JS holds it: its stages run one call at a time.

use std::cell::RefCell;
use std::rc::Rc;

use wasm_bindgen::prelude::*;

use super::error::busy;
use super::job;

/// A registration in progress: run its stages in order, then read the result.
#[wasm_bindgen]
pub struct WasmJob {
    state: Rc<RefCell<job::Job>>,
}

impl WasmJob {
    pub(super) fn new(job: job::Job) -> Self {
        WasmJob {
            state: Rc::new(RefCell::new(job)),
        }
    }
}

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

    /// Runs the next stage, or one slice of a stage that refines many ICP starts; true when
    /// the stage is finished.
    pub fn run(&self) -> Result<bool, JsValue> {
        let mut job = self.state.try_borrow_mut().map_err(|_| busy())?;
        Ok(job.run()?)
    }

    /// Runs the next stage (or slice), awaiting its readback; resolves to whether the stage
    /// is finished.
    #[wasm_bindgen(js_name = runAsync)]
    pub fn run_async(&self) -> js_sys::Promise {
        let state = self.state.clone();
        wasm_bindgen_futures::future_to_promise(async move {
            let mut job = state.try_borrow_mut().map_err(|_| busy())?;
            Ok(JsValue::from_bool(job.run_async().await?))
        })
    }

    /// How far the current stage is when it refines many ICP starts: `[refined, total]`;
    /// `undefined` for the other stages.
    #[wasm_bindgen(js_name = stageProgress)]
    pub fn stage_progress(&self) -> Result<Option<Vec<u32>>, JsValue> {
        let job = self.state.try_borrow().map_err(|_| busy())?;
        Ok(job
            .stage_progress()
            .map(|(done, total)| vec![done as u32, total as u32]))
    }

    /// The result (after the last stage).
    pub fn result(&self) -> Result<JsValue, JsValue> {
        Ok(self.state.try_borrow().map_err(|_| busy())?.result()?)
    }
}
