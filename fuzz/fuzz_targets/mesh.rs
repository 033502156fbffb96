//! Every mesh format: the first byte picks OFF, PLY, OBJ or STL, the rest is the file.
#![no_main]
use libfuzzer_sys::fuzz_target;
use realreg::io::{MeshFormat, load_mesh};

fuzz_target!(|data: &[u8]| {
    let Some((&k, bytes)) = data.split_first() else {
        return;
    };
    let format = [
        MeshFormat::Off,
        MeshFormat::Ply,
        MeshFormat::Obj,
        MeshFormat::Stl,
    ][k as usize % 4];
    if let Ok(mesh) = load_mesh(bytes, format, "fuzz") {
        // A loaded mesh is valid: every index in range, every vertex finite.
        let n = mesh.vertices.len() as u32;
        assert!(mesh.triangles.iter().flatten().all(|&i| i < n));
        assert!(mesh.vertices.iter().all(|v| v.is_finite()));
    }
});
