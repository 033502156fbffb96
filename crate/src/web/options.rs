//! Options objects at the JS boundary: camelCase, defaults, unknown fields rejected
//! (serde-wasm-bindgen). Large buffers never travel inside them. The TypeScript shapes are in
//! the typescript custom section of `web/types.rs` (the facade re-exports friendlier ones).

use serde::Deserialize;
use wasm_bindgen::{JsCast, JsValue};

use super::error::{Code, WebError, WebResult};
use crate::register::{Method, Refine};

/// The most points (and pairs per fine-tuning batch) the network takes from JS: a bound that
/// keeps one forward pass within a browser tab's memory — the one a weights header's input
/// sizes are held to as well ([`crate::net::config::MAX_INPUT_POINTS`]).
#[cfg(feature = "net")]
pub const MAX_NET_POINTS: usize = crate::net::config::MAX_INPUT_POINTS;
#[cfg(not(feature = "net"))]
pub const MAX_NET_POINTS: usize = 4096;

/// The fewest points per cloud the network takes from JS
/// ([`crate::net::config::MIN_INPUT_POINTS`]).
#[cfg(feature = "net")]
pub const MIN_NET_POINTS: usize = crate::net::config::MIN_INPUT_POINTS;
#[cfg(not(feature = "net"))]
pub const MIN_NET_POINTS: usize = 3;

/// [`WebError`] (INVALID_INPUT) naming the first option outside [`MIN_NET_POINTS`] to
/// [`MAX_NET_POINTS`], and its value.
pub fn net_points_in_range(options: &[(&str, Option<usize>)]) -> Result<(), WebError> {
    let range = MIN_NET_POINTS..=MAX_NET_POINTS;
    match options
        .iter()
        .find_map(|(name, v)| v.filter(|v| !range.contains(v)).map(|v| (name, v)))
    {
        Some((name, v)) => Err(WebError::invalid(format!(
            "{name} must be {MIN_NET_POINTS} to {MAX_NET_POINTS} (found {v})"
        ))),
        None => Ok(()),
    }
}

/// The `draws` option: 1 when absent, else 1 to [`MAX_DRAWS`].
pub fn draws(value: Option<usize>) -> Result<usize, WebError> {
    match value {
        None => Ok(1),
        Some(d @ 1..=MAX_DRAWS) => Ok(d),
        Some(d) => Err(WebError::invalid(format!(
            "draws must be 1 to {MAX_DRAWS} (found {d})"
        ))),
    }
}

/// Reads an options object; `undefined` / `null` give the defaults.
pub fn parse<T: for<'de> Deserialize<'de> + Default>(value: JsValue, what: &str) -> WebResult<T> {
    if value.is_undefined() || value.is_null() {
        return Ok(T::default());
    }
    parse_required(value, what)
}

/// Reads an options object that has required fields. serde-wasm-bindgen reads a struct by
/// looking up its own field names, so `deny_unknown_fields` never sees the others: the keys
/// are checked here against the struct's (renamed) fields first.
pub fn parse_required<T: for<'de> Deserialize<'de>>(value: JsValue, what: &str) -> WebResult<T> {
    if value.is_undefined() || value.is_null() {
        return Err(WebError::invalid(format!("{what} needs an options object")));
    }
    if !value.is_object() || js_sys::Array::is_array(&value) {
        return Err(WebError::invalid(format!(
            "{what} options must be an object"
        )));
    }
    let fields = field_names::<T>();
    let keys = js_sys::Object::keys(value.unchecked_ref::<js_sys::Object>());
    for key in keys.iter().filter_map(|k| k.as_string()) {
        if !fields.contains(&key.as_str()) {
            return Err(WebError::invalid(format!(
                "{what} options: unknown field `{key}`, expected one of {}",
                fields.join(", ")
            )));
        }
    }
    // serde-wasm-bindgen's own errors do not say which field they are about: the path does.
    serde_path_to_error::deserialize(serde_wasm_bindgen::Deserializer::from(value)).map_err(|e| {
        let path = e.path().to_string();
        // Its Display is a JS Error's: "Error: invalid type …".
        let inner = e.into_inner().to_string();
        let inner = inner.strip_prefix("Error: ").unwrap_or(&inner);
        match path.as_str() {
            "" | "." => WebError::invalid(format!("{what} options: {inner}")),
            _ => WebError::invalid(format!("{what} options: {path}: {inner}")),
        }
    })
}

/// The field names serde's derive gives a struct (after renaming), read by asking the
/// derived `Deserialize` to deserialize from a deserializer that only records them.
pub(super) fn field_names<T: for<'de> Deserialize<'de>>() -> &'static [&'static str] {
    struct Fields<'a>(&'a mut &'static [&'static str]);
    #[derive(Debug)]
    struct Stop;
    impl std::fmt::Display for Stop {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("field names recorded")
        }
    }
    impl std::error::Error for Stop {}
    impl serde::de::Error for Stop {
        fn custom<M: std::fmt::Display>(_: M) -> Self {
            Stop
        }
    }
    impl<'de> serde::Deserializer<'de> for Fields<'_> {
        type Error = Stop;
        fn deserialize_any<V: serde::de::Visitor<'de>>(self, _: V) -> Result<V::Value, Stop> {
            Err(Stop)
        }
        fn deserialize_struct<V: serde::de::Visitor<'de>>(
            self,
            _: &'static str,
            fields: &'static [&'static str],
            _: V,
        ) -> Result<V::Value, Stop> {
            *self.0 = fields;
            Err(Stop)
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
            byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map enum
            identifier ignored_any
        }
    }
    let mut fields: &'static [&'static str] = &[];
    let _ = T::deserialize(Fields(&mut fields));
    fields
}

/// Options of `depthToPoints`.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct DepthOptions {
    pub width: usize,
    pub height: usize,
    /// Row-major 3×3 pinhole intrinsics.
    #[serde(rename = "K")]
    pub k: Vec<f64>,
    #[serde(default = "one")]
    pub depth_scale: f32,
    #[serde(default)]
    pub erode_mask_px: u32,
    #[serde(default)]
    pub max_distance_from_median: Option<f32>,
}

fn one() -> f32 {
    1.0
}

/// Options of `visibleMask` (BOP toolkit's rule, δ in the depth's metric unit).
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct VisibleMaskOptions {
    pub width: usize,
    pub height: usize,
    #[serde(rename = "K")]
    pub k: Vec<f64>,
    #[serde(default = "one")]
    pub depth_scale: f32,
    /// Default 15 (BOP: millimetres).
    #[serde(default = "fifteen")]
    pub delta: f32,
}

fn fifteen() -> f32 {
    15.0
}

/// Options of `Registrar.register` / `refinePose` (the facade strips `onProgress`, `signal`
/// and passes the start pose separately).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct RegisterOpts {
    /// `icp`, `icp-plane`, `icp-multistart`, `fgr`, `ransac`, `teaser`, `ppf`, `bpnet`, `dcp`,
    /// `prnet`, `idam`, `idam-m` (the learned ones run the registrar's weights).
    pub method: Option<String>,
    /// `"icp"`, `"icp-flips"`, or `"none"` / `null` for no refinement.
    #[serde(default)]
    pub refine: Option<String>,
    pub seed: Option<u64>,
    pub voxel_size: Option<f32>,
    pub max_correspondence_distance: Option<f32>,
    pub iterations: Option<usize>,
    /// BPNet's input sizes after preparation (defaults 1024 / 768).
    pub num_source: Option<usize>,
    pub num_target: Option<usize>,
    /// Independent subsamplings of a learned method's input (1 to [`MAX_DRAWS`]; default 1):
    /// every draw's poses are hypotheses of the `icp-flips` refinement.
    pub draws: Option<usize>,
    /// `"lo"` (default: local optimisation of the 16 best distinct poses) or `"open3d"`
    /// (Open3D's RANSAC: the best hypothesis by fitness).
    pub ransac: Option<String>,
    /// How a learned method picks its coarse pose among its hypotheses: `"icp"` (default: the
    /// one ICP takes to the best view score), `"view"` (the best view score as it stands) or
    /// `"first"` (the network's first pose, the paper's single pass).
    pub verify: Option<String>,
    /// Where the camera that saw the scene is, in the scene's frame (default `"origin"`).
    pub viewpoint: Option<ViewpointOpt>,
}

/// The `viewpoint` option: `"origin"` (the default: the scene is in the camera frame, as a
/// depth capture's points are), `"unknown"` (no single camera — merged scans, a cloud in a
/// world frame: normals are oriented along the surface, and the refinement fits the whole
/// model rather than its camera-facing side) or `[x, y, z]`, the camera centre in the
/// scene's frame and unit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ViewpointOpt(pub crate::camera::Viewpoint);

impl<'de> Deserialize<'de> for ViewpointOpt {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use crate::camera::Viewpoint;
        use serde::de::{self, Unexpected};
        struct Visitor;
        impl<'de> de::Visitor<'de> for Visitor {
            type Value = ViewpointOpt;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("\"origin\", \"unknown\" or an [x, y, z] array of finite numbers")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<ViewpointOpt, E> {
                match s {
                    "origin" => Ok(ViewpointOpt(Viewpoint::Origin)),
                    "unknown" => Ok(ViewpointOpt(Viewpoint::Unknown)),
                    _ => Err(E::invalid_value(Unexpected::Str(s), &self)),
                }
            }
            fn visit_seq<A: de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<ViewpointOpt, A::Error> {
                let mut given = [0.0f64; 3];
                for (k, c) in given.iter_mut().enumerate() {
                    *c = seq
                        .next_element::<f64>()?
                        .ok_or_else(|| de::Error::invalid_length(k, &self))?;
                }
                let mut len = 3;
                while seq.next_element::<de::IgnoredAny>()?.is_some() {
                    len += 1;
                }
                if len != 3 {
                    return Err(de::Error::invalid_length(len, &self));
                }
                let eye = given.map(|c| c as f32);
                if !eye.iter().all(|c| c.is_finite()) {
                    return Err(de::Error::custom(format!(
                        "{given:?} has a coordinate that is not a finite number (or is beyond \
                         f32's range)"
                    )));
                }
                Ok(ViewpointOpt(Viewpoint::At(glam::Vec3::from_array(eye))))
            }
        }
        d.deserialize_any(Visitor)
    }
}

/// The most draws of the network input one registration may ask for.
pub const MAX_DRAWS: usize = crate::prep::MAX_DRAWS;

impl RegisterOpts {
    /// The method; `default` when none is given.
    pub fn method(&self, default: Method) -> WebResult<Method> {
        match &self.method {
            None => Ok(default),
            Some(name) => name
                .parse()
                .map_err(|e: crate::register::ParseMethodError| {
                    WebError::new(Code::UnknownMethod, e.to_string())
                }),
        }
    }

    /// The form of RANSAC (`lo` when absent).
    pub fn ransac(&self) -> WebResult<crate::register::RansacMode> {
        named_or_default(self.ransac.as_deref())
    }

    /// The hypothesis verification (`icp` when absent).
    pub fn verify(&self) -> WebResult<crate::register::Verify> {
        named_or_default(self.verify.as_deref())
    }

    /// The refinement; `default` when the field is absent.
    pub fn refine(&self, default: Option<Refine>) -> WebResult<Option<Refine>> {
        match self.refine.as_deref() {
            None => Ok(default),
            Some("none") => Ok(None),
            Some("") => Err(WebError::new(
                Code::UnknownMethod,
                "refine is an empty string: give \"icp\", \"icp-flips\" or \"none\"",
            )),
            Some(name) => name
                .parse()
                .map(Some)
                .map_err(|e: crate::register::ParseMethodError| {
                    WebError::new(Code::UnknownMethod, e.to_string())
                }),
        }
    }
}

/// Options that only some methods read, given with one that does not read them, are refused
/// rather than ignored (`init`: whether a start pose was given).
pub fn check_applicable(method: Method, o: &RegisterOpts, init: bool) -> WebResult<()> {
    method
        .refuse_learned_options(&[
            (o.num_source.is_some(), "numSource"),
            (o.num_target.is_some(), "numTarget"),
            (o.draws.is_some(), "draws"),
            (o.verify.is_some(), "verify"),
        ])
        .map_err(WebError::invalid)?;
    method
        .refuse_ransac_form(o.ransac.is_some(), "ransac")
        .and_then(|()| {
            method.refuse_start_pose(
                init,
                "initCameraFromModel",
                "refinePose, or method \"icp\", refines a pose",
            )
        })
        .map_err(WebError::invalid)
}

/// The value named `name` (its type's default when absent); an unknown name is invalid input.
fn named_or_default<T>(name: Option<&str>) -> WebResult<T>
where
    T: std::str::FromStr<Err = crate::register::ParseMethodError> + Default,
{
    name.map_or(Ok(T::default()), |n| {
        n.parse()
            .map_err(|e: crate::register::ParseMethodError| WebError::invalid(e.to_string()))
    })
}

/// Options of `Registrar.trainer` (the facade passes the mesh arrays separately).
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct TrainOpts {
    /// Optimiser steps (default 20).
    #[serde(default = "twenty")]
    pub iters: usize,
    /// Pairs per step (default 4).
    #[serde(default = "four")]
    pub batch: usize,
    #[serde(default)]
    pub seed: u64,
    /// Adam's learning rate (default 1e-4: fine-tuning).
    #[serde(default = "small_lr")]
    pub learning_rate: f64,
    #[serde(default = "decay")]
    pub weight_decay: f64,
    /// Source / target points per pair (defaults 1024 / 768).
    pub num_source: Option<usize>,
    pub num_target: Option<usize>,
    /// Surface samples per pair before voxelisation (default 4096).
    pub surface_samples: Option<usize>,
    /// Start from fresh weights instead of the loaded ones (default false).
    #[serde(default)]
    pub from_scratch: bool,
}

impl Default for TrainOpts {
    fn default() -> Self {
        TrainOpts {
            iters: twenty(),
            batch: four(),
            seed: 0,
            learning_rate: small_lr(),
            weight_decay: decay(),
            num_source: None,
            num_target: None,
            surface_samples: None,
            from_scratch: false,
        }
    }
}

fn twenty() -> usize {
    20
}
fn four() -> usize {
    4
}
fn small_lr() -> f64 {
    1e-4
}
fn decay() -> f64 {
    1e-4
}
