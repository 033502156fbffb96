//! One registration, run stage by stage so the JS side can report progress and check an
//! `AbortSignal` between stages (and, in a Worker, let an abort message in). The stages are
//! [`crate::register::pipeline`]'s, the ones `register_with` runs in one go:
//!
//! - classical methods (`icp`, `icp-plane`, `icp-multistart`, `fgr`, `ransac`, `teaser`, `ppf`):
//!   `prepare` ([`crate::register::prepare_for`]: the voxelised clouds), `method`
//!   ([`crate::register::pipeline::coarse`]: the method itself) and `refine` when asked;
//! - `bpnet`, `dcp` (the learned methods; `dcp` runs softmax-matcher weights and refuses
//!   BPNet's): `prepare` ([`crate::register::prepare_for`]: the method clouds and the network's
//!   pair), `network` (forward, selection, Kabsch — asynchronous readback on WebGPU — then
//!   [`crate::register::pipeline::coarse_from_prediction`]), `verify`
//!   ([`crate::register::pipeline::verify`]: the hypothesis the scene supports best; left out
//!   under `verify: "first"`), and `refine` when asked.
//!
//! A stage that refines many ICP starts — `icp-multistart`'s method, `verify` under
//! `verify: "icp"`, `refine: "icp-flips"` — runs a slice of [`SLICE`] starts per call
//! ([`crate::register::search::StartSearch`]), so the abort is checked between slices too
//! and [`Job::stage_progress`] says how far the stage is.

use std::rc::Rc;

use wasm_bindgen::JsValue;

use super::convert::{Obj, now_ms, result_object};
use super::engine::Engine;
use super::error::{Code, WebError, WebResult, register_error};
use crate::cloud::PointCloud;
use crate::register::search::{SLICE, StartSearch};
use crate::register::{Coarse, Prepared, RegisterOptions, pipeline, prepare_for};
use crate::registration::RegistrationResult;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Prepare,
    /// A classical method's own run.
    Method,
    Network,
    Verify,
    Refine,
}

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::Method => "method",
            Stage::Prepare => "prepare",
            Stage::Network => "network",
            Stage::Verify => "verify",
            Stage::Refine => "refine",
        }
    }
}

#[derive(Default)]
struct Timings {
    prepare: f64,
    /// The coarse stages: `method` (classical), or `network` and `verify` (learned).
    method: f64,
    /// The `verify` stage alone (part of `method`), when it ran.
    verify: Option<f64>,
    refine: f64,
}

pub struct Job {
    engine: Rc<Engine>,
    model: PointCloud,
    target: PointCloud,
    opts: RegisterOptions,
    #[cfg(feature = "net")]
    net_prepare: crate::prep::PrepareConfig,
    stages: Vec<Stage>,
    next: usize,
    prepared: Option<Prepared>,
    coarse: Option<Coarse>,
    refined: Option<RegistrationResult>,
    /// The current stage's search over ICP starts, while it has starts left.
    search: Option<StartSearch>,
    /// A stage failed: the job has no result.
    failed: bool,
    timings: Timings,
}

impl Job {
    pub fn new(
        engine: Rc<Engine>,
        model: PointCloud,
        target: PointCloud,
        opts: RegisterOptions,
        num_source: Option<usize>,
        num_target: Option<usize>,
        draws: usize,
    ) -> WebResult<Job> {
        let stages = match opts.method {
            m if m.is_learned() => {
                #[cfg(feature = "net")]
                engine.require_net()?;
                let mut s = vec![Stage::Prepare, Stage::Network];
                if opts.verify != crate::register::Verify::First {
                    s.push(Stage::Verify);
                }
                if opts.refine.is_some() {
                    s.push(Stage::Refine);
                }
                s
            }
            _ => {
                let mut s = vec![Stage::Prepare, Stage::Method];
                if opts.refine.is_some() {
                    s.push(Stage::Refine);
                }
                s
            }
        };
        #[cfg(feature = "net")]
        let net_prepare = {
            // The network's own preparation (what its weights were trained on).
            let d = engine
                .net()
                .map(|n| n.config().input.prepare_config(opts.seed))
                .unwrap_or_default();
            // The sizes' range is the caller's to check (`options::net_points_in_range`).
            crate::prep::PrepareConfig {
                num_source: num_source.unwrap_or(d.num_source),
                num_target: num_target.unwrap_or(d.num_target),
                seed: opts.seed,
                draws,
                ..d
            }
        };
        #[cfg(not(feature = "net"))]
        let _ = (num_source, num_target, draws);
        Ok(Job {
            engine,
            model,
            target,
            opts,
            #[cfg(feature = "net")]
            net_prepare,
            stages,
            next: 0,
            prepared: None,
            coarse: None,
            refined: None,
            search: None,
            failed: false,
            timings: Timings::default(),
        })
    }

    pub fn stage_names(&self) -> Vec<String> {
        self.stages.iter().map(|s| s.name().to_owned()).collect()
    }

    pub fn next_stage(&self) -> Option<Stage> {
        self.stages.get(self.next).copied()
    }

    /// Whether the next stage must run through [`Job::run_async`] (a readback on WebGPU).
    pub fn next_needs_async(&self) -> bool {
        self.next_stage() == Some(Stage::Network)
            && self.engine.backend != super::engine::Backend::Cpu
    }

    /// Runs the next stage synchronously, or one slice of it (a search over ICP starts);
    /// true when the stage is finished (the next call runs the stage after it).
    pub fn run(&mut self) -> WebResult<bool> {
        let stage = self
            .next_stage()
            .ok_or_else(|| WebError::new(Code::Internal, "the registration has no stage left"))?;
        let t0 = now_ms();
        let finished = match stage {
            Stage::Prepare => self.run_prepare().map(|()| true),
            Stage::Method => self.run_method(),
            Stage::Network => {
                if self.engine.backend != super::engine::Backend::Cpu {
                    return Err(WebError::new(
                        Code::Internal,
                        "the network stage on WebGPU must run asynchronously (runAsync)",
                    ));
                }
                #[cfg(feature = "net")]
                let ran = self.run_network_cpu().map(|()| true);
                #[cfg(not(feature = "net"))]
                let ran = Ok(true);
                ran
            }
            Stage::Verify => self.run_verify(),
            Stage::Refine => self.run_refine(),
        };
        match finished {
            Ok(true) => self.next += 1,
            Ok(false) => {}
            Err(_) => self.fail(),
        }
        let finished = finished?;
        self.account(stage, now_ms() - t0);
        Ok(finished)
    }

    /// A failed stage ends the job: no stage is left, no search, and [`Job::result`] refuses.
    fn fail(&mut self) {
        self.failed = true;
        self.next = self.stages.len();
        self.search = None;
    }

    /// How far the current stage's search over ICP starts is: (starts refined, starts in
    /// all); `None` when the stage is not one, or has not begun.
    pub fn stage_progress(&self) -> Option<(usize, usize)> {
        self.search.as_ref().map(StartSearch::progress)
    }

    /// Runs the next stage, awaiting the readback where there is one.
    #[cfg(feature = "net")]
    pub async fn run_async(&mut self) -> WebResult<bool> {
        if self.next_stage() != Some(Stage::Network) {
            return self.run();
        }
        let stage = self.take_stage()?;
        let t0 = now_ms();
        if let Err(e) = self.run_network_async().await {
            self.fail();
            return Err(e);
        }
        self.account(stage, now_ms() - t0);
        Ok(true)
    }

    /// Every draw through the network with an asynchronous readback.
    #[cfg(feature = "net")]
    async fn run_network_async(&mut self) -> WebResult<()> {
        let net = self.engine.require_net()?;
        pipeline::check_network(self.opts.method, &net).map_err(register_error)?;
        for d in 0..self.draws() {
            let pair = self.draw_pair(d)?;
            let p = net
                .predict_async(
                    &pair.source.points,
                    &pair.target.points,
                    &self.engine.device,
                )
                .await
                .map_err(super::error::net_error)?;
            self.take_prediction(d, &p)?;
        }
        Ok(())
    }

    fn take_stage(&mut self) -> WebResult<Stage> {
        let s = self
            .next_stage()
            .ok_or_else(|| WebError::new(Code::Internal, "the registration has no stage left"))?;
        self.next += 1;
        Ok(s)
    }

    fn account(&mut self, stage: Stage, ms: f64) {
        match stage {
            Stage::Prepare => self.timings.prepare += ms,
            Stage::Network | Stage::Method => self.timings.method += ms,
            Stage::Verify => {
                self.timings.method += ms;
                *self.timings.verify.get_or_insert(0.0) += ms;
            }
            Stage::Refine => self.timings.refine += ms,
        }
    }

    fn run_prepare(&mut self) -> WebResult<()> {
        // The network's input only for the learned methods (a classical one prepares only its
        // own clouds, as `register_with` does without a network).
        #[cfg(feature = "net")]
        let net = self.opts.method.is_learned().then_some(&self.net_prepare);
        #[cfg(not(feature = "net"))]
        let net = None;
        let p = prepare_for(&self.model, &self.target, &self.opts, net).map_err(register_error)?;
        self.prepared = Some(p);
        Ok(())
    }

    /// A classical method on the prepared clouds (its FPFH timed with the page's clock);
    /// `icp-multistart` a slice of its starts per call.
    fn run_method(&mut self) -> WebResult<bool> {
        let p = self.prepared.as_ref().ok_or_else(order)?;
        if self.search.is_none() {
            self.search = pipeline::coarse_search(p, &self.opts).map_err(register_error)?;
            if self.search.is_none() {
                let coarse =
                    pipeline::coarse(p, &self.opts, None, &mut now_ms).map_err(register_error)?;
                self.coarse = Some(coarse);
                return Ok(true);
            }
        }
        let Some(search) = self.slice()? else {
            return Ok(false);
        };
        let coarse = pipeline::coarse_from_search(&self.opts, search).map_err(register_error)?;
        self.coarse = Some(coarse);
        Ok(true)
    }

    /// One slice of the current stage's search; the search once it has no start left.
    fn slice(&mut self) -> WebResult<Option<StartSearch>> {
        let p = self.prepared.as_ref().ok_or_else(order)?;
        let search = self.search.as_mut().ok_or_else(order)?;
        if search.step(p, SLICE).map_err(register_error)? {
            Ok(self.search.take())
        } else {
            Ok(None)
        }
    }

    #[cfg(feature = "net")]
    fn network_pair(&self) -> WebResult<&crate::prep::PreparedPair> {
        let p = self.prepared.as_ref().ok_or_else(order)?;
        pipeline::network_pair(p, self.opts.method).map_err(register_error)
    }

    #[cfg(feature = "net")]
    fn run_network_cpu(&mut self) -> WebResult<()> {
        let net = self.engine.require_net()?;
        pipeline::check_network(self.opts.method, &net).map_err(register_error)?;
        for d in 0..self.draws() {
            let pair = self.draw_pair(d)?;
            let p = net
                .predict(
                    &pair.source.points,
                    &pair.target.points,
                    &self.engine.device,
                )
                .map_err(super::error::net_error)?;
            self.take_prediction(d, &p)?;
        }
        Ok(())
    }

    /// Draws of the network input: the first and [`Prepared::net_draws`].
    #[cfg(feature = "net")]
    fn draws(&self) -> usize {
        1 + self.prepared.as_ref().map_or(0, |p| p.net_draws.len())
    }

    /// The network input of draw `d` (0: [`Job::network_pair`]).
    #[cfg(feature = "net")]
    fn draw_pair(&self, d: usize) -> WebResult<&crate::prep::PreparedPair> {
        match d.checked_sub(1) {
            None => self.network_pair(),
            Some(i) => {
                let p = self.prepared.as_ref().ok_or_else(order)?;
                p.net_draws.get(i).ok_or_else(order)
            }
        }
    }

    /// Draw `d`'s prediction: the coarse result (draw 0, [`Job::finish_network`]), then
    /// further hypotheses ([`pipeline::add_draw`]).
    #[cfg(feature = "net")]
    fn take_prediction(&mut self, d: usize, p: &crate::net::Prediction) -> WebResult<()> {
        match d.checked_sub(1) {
            None => self.finish_network(p)?,
            Some(i) => {
                let prepared = self.prepared.as_ref().ok_or_else(order)?;
                let coarse = self.coarse.as_mut().ok_or_else(order)?;
                let pair = prepared.net_draws.get(i).ok_or_else(order)?;
                pipeline::add_draw(coarse, pair, p);
            }
        }
        Ok(())
    }

    #[cfg(feature = "net")]
    fn finish_network(&mut self, p: &crate::net::Prediction) -> WebResult<()> {
        let prepared = self.prepared.as_ref().ok_or_else(order)?;
        let coarse = pipeline::coarse_from_prediction(prepared, self.opts.method, p)
            .map_err(register_error)?;
        self.coarse = Some(coarse);
        Ok(())
    }

    /// The hypothesis of every draw's that [`pipeline::verify`] keeps becomes the coarse pose
    /// (under `verify: "icp"`, a slice of the hypotheses' refinements per call).
    fn run_verify(&mut self) -> WebResult<bool> {
        let p = self.prepared.as_ref().ok_or_else(order)?;
        if self.search.is_none() {
            let coarse = self.coarse.as_mut().ok_or_else(order)?;
            self.search = pipeline::verify_search(p, &self.opts, coarse);
            if self.search.is_none() {
                pipeline::verify(p, &self.opts, coarse).map_err(register_error)?;
                return Ok(true);
            }
        }
        let Some(search) = self.slice()? else {
            return Ok(false);
        };
        let p = self.prepared.as_ref().ok_or_else(order)?;
        let coarse = self.coarse.as_mut().ok_or_else(order)?;
        pipeline::verify_from_search(p, coarse, search);
        Ok(true)
    }

    /// The refinement (under `refine: "icp-flips"`, a slice of its starts per call).
    fn run_refine(&mut self) -> WebResult<bool> {
        let p = self.prepared.as_ref().ok_or_else(order)?;
        let coarse = self.coarse.as_ref().ok_or_else(order)?;
        if self.search.is_none() {
            self.search = pipeline::refine_search(p, &self.opts, coarse).map_err(register_error)?;
            if self.search.is_none() {
                self.refined = pipeline::refine(p, &self.opts, coarse).map_err(register_error)?;
                return Ok(true);
            }
        }
        let Some(search) = self.slice()? else {
            return Ok(false);
        };
        self.refined = Some(pipeline::refine_from_search(search).map_err(register_error)?);
        Ok(true)
    }

    /// The result object (after the last stage).
    pub fn result(&self) -> WebResult<JsValue> {
        if self.failed {
            return Err(WebError::new(
                Code::Internal,
                "the registration has no result: one of its stages failed",
            ));
        }
        if self.next_stage().is_some() {
            return Err(WebError::new(
                Code::Internal,
                "the registration has stages left to run",
            ));
        }
        let p = self.prepared.as_ref().ok_or_else(order)?;
        let coarse = self.coarse.clone().ok_or_else(order)?;
        let r = &pipeline::finish(p, &self.opts, coarse, self.refined.clone(), 0.0)
            .map_err(register_error)?;
        let confidence = r.confidence;
        let t = &self.timings;
        let mut timings = Obj::new()
            .set("prepare", t.prepare)
            .set("method", t.method)
            .set("refine", t.refine)
            .set("total", t.prepare + t.method + t.refine);
        if let Some(fpfh) = r.fpfh_ms {
            timings = timings.set("fpfh", fpfh); // part of `method`
        }
        if let Some(verify) = t.verify {
            timings = timings.set("verify", verify); // part of `method`
        }
        let timings = timings.done();
        let mut o = result_object(r.best())
            .set("method", self.opts.method.name())
            .set(
                "refine",
                match self.opts.refine {
                    Some(r) => JsValue::from_str(&r.to_string()),
                    None => JsValue::NULL,
                },
            )
            .set("backend", self.engine.backend.name())
            .set("voxelSize", r.voxel_size as f64)
            .set(
                "maxCorrespondenceDistance",
                r.max_correspondence_distance as f64,
            )
            .set("modelPoints", r.model_points as f64)
            .set("targetPoints", r.target_points as f64)
            .set("confidence", confidence as f64)
            .set("lowConfidence", r.low_confidence())
            .set("timingsMs", timings);
        if let Some(c) = r.correspondences {
            o = o.set("correspondences", c as f64);
            // Each kept match as its model-frame source point and camera-frame target point.
            let segments: Vec<f32> = r
                .matches
                .iter()
                .flat_map(|(s, q)| s.to_array().into_iter().chain(q.to_array()))
                .collect();
            o = o.f32s("matches", &segments);
        }
        if r.refined.is_some() {
            o = o.set("coarse", result_object(&r.result).done());
        }
        Ok(o.done())
    }
}

fn order() -> WebError {
    WebError::new(Code::Internal, "registration stages ran out of order")
}
