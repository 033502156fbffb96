//! Depth and mask PNGs: the first byte picks the reader, the rest is the file.
#![no_main]
use libfuzzer_sys::fuzz_target;
use realreg::io::{read_depth_png, read_mask_png};

fuzz_target!(|data: &[u8]| {
    let Some((&k, bytes)) = data.split_first() else {
        return;
    };
    if k % 2 == 0 {
        if let Ok(d) = read_depth_png(bytes, "fuzz") {
            assert_eq!(d.data.len(), d.width * d.height);
        }
    } else if let Ok(m) = read_mask_png(bytes, "fuzz") {
        assert_eq!(m.data.len(), m.width * m.height);
    }
});
