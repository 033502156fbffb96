//! File formats: meshes (OFF, PLY, OBJ, STL), point clouds (PLY, PCD), 16-bit depth PNG,
//! BOP scenes.
//!
//! Every reader takes the whole input as bytes plus a name for error messages, never panics,
//! checks header counts against the input size before allocating, and reports problems as a
//! [`FormatError`] naming the input, a [`Location`] and what was expected vs found.
// OWNED BY HELPER A (all but bop.rs, which helper B owns).
pub mod bop;
pub mod depth_png;
pub mod error;
pub mod obj;
pub mod off;
pub mod pcd;
pub mod ply;
pub mod stl;
mod text;

#[cfg(test)]
pub(crate) mod test_support;

use std::path::Path;

pub use depth_png::{
    Mask, read_depth_png, read_depth_png_file, read_mask_png, read_mask_png_file, write_depth_png,
};
pub use error::{FormatError, FormatErrorKind, Location};

use crate::cloud::PointCloud;
use crate::mesh::Mesh;

/// A mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MeshFormat {
    /// Object File Format (`.off`, ModelNet).
    Off,
    /// Stanford polygon format (`.ply`), ASCII or binary.
    Ply,
    /// Wavefront OBJ (`.obj`).
    Obj,
    /// Stereolithography (`.stl`), ASCII or binary.
    Stl,
}

/// A point-cloud file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CloudFormat {
    /// The vertices of a PLY file.
    Ply,
    /// PCL's point-cloud data format (`.pcd`), ASCII or binary.
    Pcd,
}

/// A format name that is not one of the accepted values.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} format {given:?}; expected one of: {}", accepted.join(", "))]
pub struct UnknownFormat {
    /// `"mesh"` or `"cloud"`.
    pub what: &'static str,
    /// The name that was given.
    pub given: String,
    /// The accepted names (lower case).
    pub accepted: &'static [&'static str],
}

const MESH_NAMES: &[&str] = &["off", "ply", "obj", "stl"];
const CLOUD_NAMES: &[&str] = &["ply", "pcd"];

impl MeshFormat {
    /// The format for a file extension (case-insensitive, with or without the dot).
    pub fn from_extension(ext: &str) -> Option<Self> {
        match ext.trim_start_matches('.').to_ascii_lowercase().as_str() {
            "off" => Some(Self::Off),
            "ply" => Some(Self::Ply),
            "obj" => Some(Self::Obj),
            "stl" => Some(Self::Stl),
            _ => None,
        }
    }
}

impl std::str::FromStr for MeshFormat {
    type Err = UnknownFormat;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_extension(s).ok_or_else(|| UnknownFormat {
            what: "mesh",
            given: s.to_owned(),
            accepted: MESH_NAMES,
        })
    }
}

impl CloudFormat {
    /// The format for a file extension (case-insensitive, with or without the dot).
    pub fn from_extension(ext: &str) -> Option<Self> {
        match ext.trim_start_matches('.').to_ascii_lowercase().as_str() {
            "ply" => Some(Self::Ply),
            "pcd" => Some(Self::Pcd),
            _ => None,
        }
    }
}

impl std::str::FromStr for CloudFormat {
    type Err = UnknownFormat;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_extension(s).ok_or_else(|| UnknownFormat {
            what: "cloud",
            given: s.to_owned(),
            accepted: CLOUD_NAMES,
        })
    }
}

/// Parses a mesh from bytes; `name` is used in error messages (a file name or `"<memory>"`).
/// Polygons are fan-triangulated; a PLY without a face element gives a mesh without triangles.
pub fn load_mesh(bytes: &[u8], format: MeshFormat, name: &str) -> Result<Mesh, FormatError> {
    match format {
        MeshFormat::Off => off::read_off(bytes, name),
        MeshFormat::Ply => ply::read_ply_mesh(bytes, name),
        MeshFormat::Obj => obj::read_obj(bytes, name),
        MeshFormat::Stl => stl::read_stl(bytes, name),
    }
}

/// Reads a mesh file, picking the format from its extension.
pub fn load_mesh_file(path: &Path) -> Result<Mesh, FormatError> {
    let name = path.display().to_string();
    let format = extension(path)
        .and_then(MeshFormat::from_extension)
        .ok_or_else(|| unknown_extension(&name, MESH_NAMES))?;
    load_mesh(&read_file(path)?, format, &name)
}

/// Parses a point cloud from bytes: PLY vertices (with `nx ny nz` normals if present; faces are
/// ignored) or PCD (`x y z`, and `normal_x normal_y normal_z` if present).
pub fn load_cloud(
    bytes: &[u8],
    format: CloudFormat,
    name: &str,
) -> Result<PointCloud, FormatError> {
    match format {
        CloudFormat::Ply => ply::read_ply_cloud(bytes, name),
        CloudFormat::Pcd => pcd::read_pcd(bytes, name),
    }
}

/// Reads a `.ply` or `.pcd` point-cloud file.
pub fn load_cloud_file(path: &Path) -> Result<PointCloud, FormatError> {
    let name = path.display().to_string();
    let format = extension(path)
        .and_then(CloudFormat::from_extension)
        .ok_or_else(|| unknown_extension(&name, CLOUD_NAMES))?;
    load_cloud(&read_file(path)?, format, &name)
}

/// Writes `bytes` to `path` atomically: to a temporary file beside it whose name no user
/// file shares (`.{name}.{pid}.tmp`), then renamed over `path`; on failure the temporary file
/// is removed and `path` is as it was. A reader never sees a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    // No files (and no process ids: `process::id` panics there) on wasm32.
    if cfg!(target_arch = "wasm32") {
        return Err(std::io::ErrorKind::Unsupported.into());
    }
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::other("the path names no file"))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.tmp", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let written = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

fn extension(path: &Path) -> Option<&str> {
    path.extension().and_then(|e| e.to_str())
}

fn unknown_extension(name: &str, accepted: &[&str]) -> FormatError {
    FormatError::new(
        name,
        Location::Whole,
        FormatErrorKind::Unsupported,
        format!(
            "expected a file extension among {}, found none that matches",
            accepted.join(", ")
        ),
    )
}

/// Reads a whole file; I/O failures become [`FormatErrorKind::Io`] errors naming the path.
/// (On wasm32 without a filesystem this always fails with an `Io` error.)
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, FormatError> {
    std::fs::read(path).map_err(|e| {
        FormatError::new(
            &path.display().to_string(),
            Location::Whole,
            FormatErrorKind::Io,
            format!("cannot read the file: {e}"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_atomic_replaces_the_file_and_leaves_its_neighbours_alone() {
        let dir = std::env::temp_dir().join(format!("realreg-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        // A file named as the old temporary (`out.tmp`) is a user's file, not ours.
        std::fs::write(dir.join("out.tmp"), b"keep").unwrap();
        write_atomic(&dir.join("out.rrw"), b"one").unwrap();
        write_atomic(&dir.join("out.rrw"), b"two").unwrap();
        assert_eq!(std::fs::read(dir.join("out.rrw")).unwrap(), b"two");
        assert_eq!(std::fs::read(dir.join("out.tmp")).unwrap(), b"keep");
        let mut names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["out.rrw", "out.tmp"], "no temporary file is left");
        // A directory in the way: the error is returned and no temporary file stays.
        std::fs::create_dir_all(dir.join("sub.rrw")).unwrap();
        assert!(write_atomic(&dir.join("sub.rrw"), b"x").is_err());
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 3);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn format_names() {
        assert_eq!(MeshFormat::from_extension("PLY"), Some(MeshFormat::Ply));
        assert_eq!(MeshFormat::from_extension(".Stl"), Some(MeshFormat::Stl));
        assert_eq!(MeshFormat::from_extension("pcd"), None);
        assert_eq!("OBJ".parse::<MeshFormat>(), Ok(MeshFormat::Obj));
        let e = "gltf".parse::<MeshFormat>().unwrap_err();
        assert!(
            e.to_string().contains("off, ply, obj, stl") && e.to_string().contains("gltf"),
            "{e}"
        );
        assert_eq!("pcd".parse::<CloudFormat>(), Ok(CloudFormat::Pcd));
        assert!(
            "off"
                .parse::<CloudFormat>()
                .unwrap_err()
                .to_string()
                .contains("ply, pcd")
        );
    }

    #[test]
    fn load_mesh_dispatches() {
        let off = b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        assert_eq!(
            load_mesh(off, MeshFormat::Off, "m")
                .unwrap()
                .triangles
                .len(),
            1
        );
        assert_eq!(load_mesh(off, MeshFormat::Ply, "m").unwrap_err().file, "m");
    }

    /// Small valid inputs of every format, to be mutated by the no-panic property.
    fn seeds() -> Vec<(Vec<u8>, Option<MeshFormat>, Option<CloudFormat>)> {
        let m = Mesh::cuboid(glam::Vec3::new(1.0, 2.0, 3.0));
        let pcd = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ";
        let mut pcd_bin = format!("{pcd}binary\n").into_bytes();
        pcd_bin.extend((0..6).flat_map(|i| (i as f32).to_le_bytes()));
        let ply_bin = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
        let mut ply_bin = ply_bin.to_vec();
        ply_bin.extend((0..9).flat_map(|i| (i as f32).to_le_bytes()));
        ply_bin.push(3);
        ply_bin.extend([0i32, 1, 2].iter().flat_map(|i| i.to_le_bytes()));
        let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\nf -3 -2 -1\n";
        vec![
            (off::write_off(&m).into_bytes(), Some(MeshFormat::Off), None),
            (ply::write_ply_ascii(&m).into_bytes(), Some(MeshFormat::Ply), Some(CloudFormat::Ply)),
            (ply_bin, Some(MeshFormat::Ply), Some(CloudFormat::Ply)),
            (obj.as_bytes().to_vec(), Some(MeshFormat::Obj), None),
            (stl::write_stl_binary(&m).unwrap(), Some(MeshFormat::Stl), None),
            (b"solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid\n".to_vec(), Some(MeshFormat::Stl), None),
            (format!("{pcd}ascii\n1 2 3\n4 5 6\n").into_bytes(), None, Some(CloudFormat::Pcd)),
            (pcd_bin, None, Some(CloudFormat::Pcd)),
        ]
    }

    proptest::proptest! {
        /// Truncated or byte-mutated inputs of every format give `Ok` or `Err`, never a panic.
        #[test]
        fn loaders_never_panic(
            seed in 0usize..8,
            cut in 0.0f64..1.0,
            edits in proptest::collection::vec((0.0f64..1.0, proptest::prelude::any::<u8>()), 0..6),
        ) {
            let (mut bytes, mesh, cloud) = seeds().swap_remove(seed);
            for (at, b) in edits {
                let i = (at * bytes.len() as f64) as usize;
                if let Some(x) = bytes.get_mut(i) {
                    *x = b;
                }
            }
            bytes.truncate(((1.0 - cut * cut) * bytes.len() as f64).ceil() as usize);
            if let Some(f) = mesh {
                let _ = load_mesh(&bytes, f, "fuzz");
            }
            if let Some(f) = cloud {
                let _ = load_cloud(&bytes, f, "fuzz");
            }
            let _ = read_depth_png(&bytes, "fuzz");
            let _ = read_mask_png(&bytes, "fuzz");
        }
    }

    #[test]
    fn seeds_are_valid() {
        for (bytes, mesh, cloud) in seeds() {
            if let Some(f) = mesh {
                load_mesh(&bytes, f, "seed").unwrap();
            }
            if let Some(f) = cloud {
                load_cloud(&bytes, f, "seed").unwrap();
            }
        }
    }

    #[cfg(not(target_arch = "wasm32"))]
    #[test]
    fn file_loaders_pick_the_format_and_report_io_errors() {
        let d = test_support::data_dir();
        let m = load_mesh_file(
            &d.join("modelnet_off_samples/dataset_samples/bathtub/bathtub_0001.off"),
        )
        .unwrap();
        assert_eq!(m.vertices.len(), 3514);
        let c = load_cloud_file(&d.join("open3d_testdata/Feature/cloud_bin_0.pcd")).unwrap();
        assert_eq!(c.len(), 3903);
        let e = load_mesh_file(&d.join("no_such_file.off")).unwrap_err();
        assert_eq!(e.kind, FormatErrorKind::Io);
        assert!(e.file.ends_with("no_such_file.off"));
        let e = load_mesh_file(&d.join("MANIFEST.md")).unwrap_err();
        assert_eq!(e.kind, FormatErrorKind::Unsupported);
    }
}
