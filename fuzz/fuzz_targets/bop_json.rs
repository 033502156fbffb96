//! BOP JSON: the input holds scene_camera.json, scene_gt.json and scene_gt_info.json
//! separated by 0xFF bytes (a missing third part: no info file), and is also read whole as
//! models_info.json.
#![no_main]
use std::path::Path;

use libfuzzer_sys::fuzz_target;
use realreg::io::bop::{parse_models_info, parse_scene};

fuzz_target!(|data: &[u8]| {
    let dir = Path::new("fuzz");
    let _ = parse_models_info(&dir.join("models_info.json"), data);
    let mut parts = data.split(|&b| b == 0xFF);
    let (Some(camera), Some(gt)) = (parts.next(), parts.next()) else {
        return;
    };
    let _ = parse_scene(dir, camera, gt, parts.next());
});
