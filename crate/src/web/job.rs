//! One registration, run stage by stage so the JS side can report progress and check an
//! `AbortSignal` between stages (and, in a Worker, let an abort message in).
//!
//! - classical methods (`icp`, `icp-plane`, `icp-multistart`, `fgr`, `ransac`, `teaser`, `ppf`): one stage,
//!   `register` — [`crate::register::register_with`] itself, preparation and refinement
//!   included, so the result is the native one;
//! - `bpnet`: `prepare` (the one-voxel preparation of [`crate::register::prepare`] and the
//!   network's guideline-1/5 preparation), `network` (forward, hard selection, Kabsch;
//!   asynchronous readback on WebGPU), then `refine` (point-to-point ICP on the voxelised
//!   clouds) when asked — the same steps as `register_with`'s BPNet path.

use std::rc::Rc;

use wasm_bindgen::JsValue;

use super::convert::{Obj, now_ms, result_object};
use super::engine::Engine;
use super::error::{Code, WebError, WebResult, register_error};
use crate::cloud::PointCloud;
use crate::register::{Method, Prepared, Refine, RegisterOptions, prepare, register_with};
use crate::registration::RegistrationResult;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Register,
    Prepare,
    Network,
    Refine,
}

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::Register => "register",
            Stage::Prepare => "prepare",
            Stage::Network => "network",
            Stage::Refine => "refine",
        }
    }
}

#[derive(Default)]
struct Timings {
    prepare: f64,
    method: f64,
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
    #[cfg(feature = "net")]
    net_pair: Option<crate::prep::PreparedPair>,
    coarse: Option<RegistrationResult>,
    /// `register_with`'s confidence of the best pose (the one-stage path).
    confidence: Option<f32>,
    /// The network's further hypotheses (camera_from_model), for `icp-flips`.
    alternatives: Vec<crate::transform::RigidTransform>,
    refined: Option<RegistrationResult>,
    correspondences: Option<usize>,
    /// BPNet's kept matches, 6 floats each (see `result`).
    matches: Option<Vec<f32>>,
    voxel_size: f32,
    max_correspondence_distance: f32,
    model_points: usize,
    target_points: usize,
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
    ) -> WebResult<Job> {
        let stages = match opts.method {
            Method::Bpnet => {
                #[cfg(feature = "net")]
                engine.require_net()?;
                let mut s = vec![Stage::Prepare, Stage::Network];
                if opts.refine.is_some() {
                    s.push(Stage::Refine);
                }
                s
            }
            _ => vec![Stage::Register],
        };
        #[cfg(feature = "net")]
        let net_prepare = {
            // The network's own preparation (what its weights were trained on).
            let d = engine
                .net()
                .map(|n| n.config().input.prepare_config(opts.seed))
                .unwrap_or_default();
            let n = |v: Option<usize>, def: usize, what: &str| match v {
                Some(0) => Err(WebError::invalid(format!("{what} must be at least 1"))),
                Some(v) => Ok(v),
                None => Ok(def),
            };
            crate::prep::PrepareConfig {
                num_source: n(num_source, d.num_source, "numSource")?,
                num_target: n(num_target, d.num_target, "numTarget")?,
                seed: opts.seed,
                ..d
            }
        };
        #[cfg(not(feature = "net"))]
        let _ = (num_source, num_target);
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
            #[cfg(feature = "net")]
            net_pair: None,
            coarse: None,
            confidence: None,
            alternatives: Vec::new(),
            refined: None,
            correspondences: None,
            matches: None,
            voxel_size: 0.0,
            max_correspondence_distance: 0.0,
            model_points: 0,
            target_points: 0,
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

    /// Runs the next stage synchronously.
    pub fn run(&mut self) -> WebResult<()> {
        let stage = self.take_stage()?;
        let t0 = now_ms();
        match stage {
            Stage::Register => self.run_register()?,
            Stage::Prepare => self.run_prepare()?,
            Stage::Network => {
                if self.engine.backend != super::engine::Backend::Cpu {
                    self.next -= 1;
                    return Err(WebError::new(
                        Code::Internal,
                        "the network stage on WebGPU must run asynchronously (runAsync)",
                    ));
                }
                #[cfg(feature = "net")]
                self.run_network_cpu()?;
            }
            Stage::Refine => self.run_refine()?,
        }
        self.account(stage, now_ms() - t0);
        Ok(())
    }

    /// Runs the next stage, awaiting the readback where there is one.
    #[cfg(feature = "net")]
    pub async fn run_async(&mut self) -> WebResult<()> {
        if self.next_stage() != Some(Stage::Network) {
            return self.run();
        }
        let stage = self.take_stage()?;
        let t0 = now_ms();
        let net = self.engine.require_net()?;
        let pair = self.net_pair.as_ref().ok_or_else(order)?;
        let p = net
            .predict_async(
                &pair.source.points,
                &pair.target.points,
                &self.engine.device,
            )
            .await
            .map_err(super::error::net_error)?;
        self.finish_network(p)?;
        self.account(stage, now_ms() - t0);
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
            Stage::Network => self.timings.method += ms,
            Stage::Refine => self.timings.refine += ms,
            Stage::Register => {}
        }
    }

    fn run_register(&mut self) -> WebResult<()> {
        let r = register_with(&self.model, &self.target, &self.opts, None, &mut now_ms)
            .map_err(register_error)?;
        self.timings.prepare = r.prepare_ms;
        self.timings.method = r.result.time_ms;
        self.timings.refine = r.refined.as_ref().map_or(0.0, |f| f.time_ms);
        self.voxel_size = r.voxel_size;
        self.max_correspondence_distance = r.max_correspondence_distance;
        self.model_points = r.model_points;
        self.target_points = r.target_points;
        self.confidence = Some(r.confidence);
        self.coarse = Some(r.result);
        self.refined = r.refined;
        Ok(())
    }

    fn run_prepare(&mut self) -> WebResult<()> {
        let p = prepare(&self.model, &self.target, &self.opts).map_err(register_error)?;
        self.voxel_size = p.voxel_size;
        self.max_correspondence_distance = p.icp_distance;
        self.model_points = p.model.len();
        self.target_points = p.target.len();
        #[cfg(feature = "net")]
        {
            let pair = crate::prep::prepare_pair(&self.model, &self.target, &self.net_prepare)
                .map_err(|e| super::error::net_error(e.into()))?;
            self.net_pair = Some(pair);
        }
        self.prepared = Some(p);
        Ok(())
    }

    #[cfg(feature = "net")]
    fn run_network_cpu(&mut self) -> WebResult<()> {
        let net = self.engine.require_net()?;
        let pair = self.net_pair.as_ref().ok_or_else(order)?;
        let p = net
            .predict(
                &pair.source.points,
                &pair.target.points,
                &self.engine.device,
            )
            .map_err(super::error::net_error)?;
        self.finish_network(p)
    }

    /// The pose in original units and its inlier statistics on the voxelised clouds at the
    /// ICP distance (as `register_with`'s BPNet path).
    #[cfg(feature = "net")]
    fn finish_network(&mut self, p: crate::net::Prediction) -> WebResult<()> {
        let pair = self.net_pair.as_ref().ok_or_else(order)?;
        let prepared = self.prepared.as_ref().ok_or_else(order)?;
        let camera_from_model = pair.normalisation.to_original(&p.target_from_source);
        self.coarse = Some(crate::register::net_result(prepared, camera_from_model));
        self.alternatives = p
            .alternatives
            .iter()
            .map(|a| pair.normalisation.to_original(a))
            .collect();
        self.correspondences = Some(p.correspondences);
        // Each kept match as its model-frame source point and camera-frame target point.
        let (m, t) = (pair.normalisation.model(), pair.normalisation.target());
        let mut segments = Vec::with_capacity(p.matches.len() * 6);
        for &(i, j) in &p.matches {
            let (Some(&s), Some(&q)) = (
                pair.source.points.get(i as usize),
                pair.target.points.get(j as usize),
            ) else {
                continue;
            };
            segments.extend_from_slice(&m.invert_point(s).to_array());
            segments.extend_from_slice(&t.invert_point(q).to_array());
        }
        self.matches = Some(segments);
        Ok(())
    }

    fn run_refine(&mut self) -> WebResult<()> {
        let p = self.prepared.as_ref().ok_or_else(order)?;
        let coarse = self.coarse.as_ref().ok_or_else(order)?;
        let (start, view) = (&coarse.target_from_source, self.opts.viewpoint);
        let how = self.opts.refine.unwrap_or(Refine::Icp);
        let r = crate::register::refine(p, how, start, &self.alternatives, view);
        self.refined = Some(r.map_err(register_error)?);
        Ok(())
    }

    /// The result object (after the last stage).
    pub fn result(&self) -> WebResult<JsValue> {
        if self.next_stage().is_some() {
            return Err(WebError::new(
                Code::Internal,
                "the registration has stages left to run",
            ));
        }
        let coarse = self.coarse.as_ref().ok_or_else(order)?;
        let best = self.refined.as_ref().unwrap_or(coarse);
        let confidence = match (self.confidence, &self.prepared) {
            (Some(c), _) => c,
            (None, Some(p)) => {
                crate::register::confidence(p, &best.target_from_source, self.opts.viewpoint)
            }
            (None, None) => 0.0,
        };
        let t = &self.timings;
        let timings = Obj::new()
            .set("prepare", t.prepare)
            .set("method", t.method)
            .set("refine", t.refine)
            .set("total", t.prepare + t.method + t.refine)
            .done();
        let mut o = result_object(best)
            .set("method", self.opts.method.name())
            .set(
                "refine",
                match self.opts.refine {
                    Some(r) => JsValue::from_str(&r.to_string()),
                    None => JsValue::NULL,
                },
            )
            .set("backend", self.engine.backend.name())
            .set("voxelSize", self.voxel_size as f64)
            .set(
                "maxCorrespondenceDistance",
                self.max_correspondence_distance as f64,
            )
            .set("modelPoints", self.model_points as f64)
            .set("targetPoints", self.target_points as f64)
            .set("confidence", confidence as f64)
            .set(
                "lowConfidence",
                confidence < crate::register::LOW_CONFIDENCE,
            )
            .set("timingsMs", timings);
        if let Some(c) = self.correspondences {
            o = o.set("correspondences", c as f64);
        }
        if let Some(m) = &self.matches {
            o = o.f32s("matches", m);
        }
        if self.refined.is_some() {
            o = o.set("coarse", result_object(coarse).done());
        }
        Ok(o.done())
    }
}

fn order() -> WebError {
    WebError::new(Code::Internal, "registration stages ran out of order")
}
