//! Point clouds: the first byte picks PLY or PCD, the rest is the file.
#![no_main]
use libfuzzer_sys::fuzz_target;
use realreg::io::{CloudFormat, load_cloud};

fuzz_target!(|data: &[u8]| {
    let Some((&k, bytes)) = data.split_first() else {
        return;
    };
    let format = [CloudFormat::Ply, CloudFormat::Pcd][k as usize % 2];
    if let Ok(c) = load_cloud(bytes, format, "fuzz") {
        if let Some(n) = &c.normals {
            assert_eq!(n.len(), c.points.len());
        }
    }
});
