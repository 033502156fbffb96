//! The pose-regression test: every method on the LM-O frame (scene 2, image 3) gives the pose
//! recorded in `tests/golden/lmo_poses.json` (by `scripts/record-lmo-poses`, the native release
//! build), so a restructuring that should change nothing is checked to change nothing. The
//! same file is the reference of the npm package's wasm test (`pkg/test/lmo_poses.test.mjs`):
//! native and wasm agree within the same tolerance.
//!
//! This debug build runs each row on the objects in [`OBJECTS`] (all eight of every row
//! take minutes unoptimised); `REALREG_LMO_POSES=all` runs every recorded instance. A
//! recorded failure (TEASER++ on object 1) must still fail with the same message.
#![cfg(not(target_arch = "wasm32"))]

use realreg::evaluate::bop::{BopEvalConfig, eval_bop};
use realreg::register::{Method, Refine};
use realreg_tests::lmo_root;
use serde_json::Value;

/// The objects checked per row by default: the glue (11: symmetric, a small view, 1,326
/// points). The npm package's test checks the same file in wasm (all objects but 6 and 8,
/// whose inputs differ there: see `pkg/test/lmo_poses.test.mjs`).
const OBJECTS: [u32; 1] = [11];

/// Largest rotation-matrix entry difference allowed.
pub const ROTATION_TOLERANCE: f32 = 1e-5;
/// Largest translation difference allowed, relative to the recorded translation's length.
pub const TRANSLATION_TOLERANCE: f32 = 1e-5;

fn golden() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/golden/lmo_poses.json");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .expect("an array of numbers")
        .iter()
        .map(|x| x.as_f64().expect("a number") as f32)
        .collect()
}

/// `None` when the pose is within tolerance, else what differs. A missing or non-finite
/// entry is a difference.
fn difference(
    row: &str,
    obj: u32,
    want: (&[f32], &[f32]),
    got: (&[f32], &[f32]),
) -> Option<String> {
    let worst = |a: &[f32], b: &[f32]| {
        if a.len() != b.len() {
            return f32::INFINITY;
        }
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(
                0.0,
                |m: f32, d| if d.is_nan() { f32::INFINITY } else { m.max(d) },
            )
    };
    let norm = want.1.iter().map(|x| x * x).sum::<f32>().sqrt().max(1.0);
    let (dr, dt) = (worst(want.0, got.0), worst(want.1, got.1) / norm);
    let ok = want.0.len() == 9
        && want.1.len() == 3
        && dr <= ROTATION_TOLERANCE
        && dt <= TRANSLATION_TOLERANCE;
    (!ok).then(|| {
        format!(
            "{row}, object {obj}: max |ΔR| {dr:.2e}, max |Δt| / |t| {dt:.2e} (recorded R {:?} t {:?}, now R {:?} t {:?})",
            want.0, want.1, got.0, got.1
        )
    })
}

/// The rows `scripts/record-lmo-poses` records: every method, with the refinements the
/// benchmarks report.
const ROWS: [&str; 16] = [
    "icp",
    "icp-plane",
    "icp-multistart",
    "fgr+icp",
    "ransac+icp",
    "ransac+icp-flips",
    "teaser+icp",
    "ppf",
    "ppf+icp",
    "bpnet",
    "bpnet+icp",
    "bpnet+icp-flips",
    "dcp+icp",
    "prnet+icp",
    "idam+icp",
    "idam-m+icp",
];

fn config(method: Method, refine: Option<Refine>, scene: u32, im: u32, obj: u32) -> BopEvalConfig {
    BopEvalConfig {
        scene: Some(scene),
        im: Some(im),
        obj: Some(obj),
        refine,
        ..BopEvalConfig::new(lmo_root(), method)
    }
}

#[test]
fn every_method_gives_the_recorded_lmo_poses() {
    let all = std::env::var("REALREG_LMO_POSES").is_ok_and(|v| v == "all");
    let golden = golden();
    let rows = golden["rows"].as_array().expect("rows");
    let names: Vec<&str> = rows.iter().map(|r| r["row"].as_str().unwrap()).collect();
    assert_eq!(names, ROWS, "the file records every method's row");
    let mut failures = Vec::new();
    let mut checked = 0;
    for row in rows {
        let name = row["row"].as_str().expect("row name");
        let method: Method = row["method"].as_str().unwrap().parse().unwrap();
        let refine: Option<Refine> = row["refine"].as_str().map(|r| r.parse().unwrap());
        for inst in row["instances"].as_array().expect("instances") {
            let obj = inst["obj_id"].as_u64().unwrap() as u32;
            if !all && !OBJECTS.contains(&obj) {
                continue;
            }
            let (scene, im) = (
                inst["scene_id"].as_u64().unwrap() as u32,
                inst["im_id"].as_u64().unwrap() as u32,
            );
            let started = std::time::Instant::now();
            let e = eval_bop(&config(method, refine, scene, im, obj), &mut |_, _| {})
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            let got = &e.instances[0];
            eprintln!(
                "{name:18} object {obj:2}: {:.1} s",
                started.elapsed().as_secs_f64()
            );
            let want = (floats(&inst["cam_R_m2c"]), floats(&inst["cam_t_m2c"]));
            checked += 1;
            if let Some(d) = difference(
                name,
                obj,
                (&want.0, &want.1),
                (&got.cam_r_m2c, &got.cam_t_m2c),
            ) {
                failures.push(d);
            }
        }
        // A recorded failure must still fail, with the same message.
        for err in row["errors"].as_array().expect("errors") {
            let obj = err["obj_id"].as_u64().unwrap() as u32;
            if !all && !OBJECTS.contains(&obj) {
                continue;
            }
            let (scene, im) = (
                err["scene_id"].as_u64().unwrap() as u32,
                err["im_id"].as_u64().unwrap() as u32,
            );
            let e = eval_bop(&config(method, refine, scene, im, obj), &mut |_, _| {})
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            checked += 1;
            if e.instances[0].error.as_deref() != err["error"].as_str() {
                failures.push(format!(
                    "{name}, object {obj}: recorded the error {:?}, now {:?}",
                    err["error"], e.instances[0].error
                ));
            }
        }
    }
    assert!(checked >= rows.len(), "{checked} poses checked");
    assert!(
        failures.is_empty(),
        "{} of {checked} poses moved (re-record with scripts/record-lmo-poses only if that is meant):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn the_comparison_catches_a_moved_pose() {
    let r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let t = [10.0, -20.0, 800.0];
    assert!(difference("x", 1, (&r, &t), (&r, &t)).is_none());
    let mut r2 = r;
    r2[1] = 2e-5;
    assert!(difference("x", 1, (&r, &t), (&r2, &t)).is_some());
    let t2 = [10.0, -20.0, 800.02];
    assert!(difference("x", 1, (&r, &t), (&r, &t2)).is_some());
    assert!(difference("x", 1, (&r, &t), (&[], &[])).is_some());
    assert!(difference("x", 1, (&r, &t), (&r, &[10.0, -20.0])).is_some());
    assert!(difference("x", 1, (&r, &t), (&r, &[10.0, f32::NAN, 800.0])).is_some());
    let mut r_nan = r;
    r_nan[4] = f32::NAN;
    assert!(difference("x", 1, (&r, &t), (&r_nan, &t)).is_some());
}
