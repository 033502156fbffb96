//! Where a corpus entry's mesh comes from, and the parsing of file and byte sources.

use std::fmt;
use std::path::PathBuf;
use std::sync::Arc;

use super::CorpusError;
use crate::io::{self, MeshFormat};
use crate::mesh::Mesh;
use crate::synth::shapes::ShapeFamily;

/// Where a corpus entry's mesh comes from.
#[derive(Clone, PartialEq)]
pub enum MeshSource {
    /// A fresh random shape of one family per draw.
    Procedural(ShapeFamily),
    /// A fresh random shape of a family drawn uniformly per draw.
    ProceduralAny,
    /// A mesh file; the format comes from its extension.
    File(PathBuf),
    /// A mesh file's bytes (e.g. fetched in a browser).
    Bytes {
        /// Name for logs and errors.
        name: String,
        /// The format of `bytes`.
        format: MeshFormat,
        /// The file contents.
        bytes: Arc<[u8]>,
    },
}

impl MeshSource {
    /// A short name: `procedural:<family>`, `procedural:any`, the path, or the bytes' name.
    pub fn name(&self) -> String {
        match self {
            MeshSource::Procedural(f) => format!("procedural:{f}"),
            MeshSource::ProceduralAny => "procedural:any".to_owned(),
            MeshSource::File(path) => path.display().to_string(),
            MeshSource::Bytes { name, .. } => name.clone(),
        }
    }

    /// Whether the mesh is parsed (and cached) rather than generated.
    pub fn is_parsed(&self) -> bool {
        matches!(self, MeshSource::File(_) | MeshSource::Bytes { .. })
    }
}

impl fmt::Debug for MeshSource {
    /// Like a derived `Debug`, but byte sources show their length instead of the bytes.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MeshSource::Procedural(family) => f.debug_tuple("Procedural").field(family).finish(),
            MeshSource::ProceduralAny => f.write_str("ProceduralAny"),
            MeshSource::File(path) => f.debug_tuple("File").field(path).finish(),
            MeshSource::Bytes {
                name,
                format,
                bytes,
            } => f
                .debug_struct("Bytes")
                .field("name", name)
                .field("format", format)
                .field("len", &bytes.len())
                .finish(),
        }
    }
}

/// Parses and checks a file or bytes source.
pub(super) fn parse(source: &MeshSource) -> Result<Mesh, CorpusError> {
    let mesh = match source {
        MeshSource::File(path) => io::load_mesh_file(path)?,
        MeshSource::Bytes {
            name,
            format,
            bytes,
        } => io::load_mesh(bytes, *format, name)?,
        MeshSource::Procedural(_) | MeshSource::ProceduralAny => {
            return Err(CorpusError::NoTriangles {
                name: source.name(),
            });
        }
    };
    mesh.validate().map_err(|e| CorpusError::InvalidMesh {
        name: source.name(),
        source: e,
    })?;
    if mesh.triangles.is_empty() {
        return Err(CorpusError::NoTriangles {
            name: source.name(),
        });
    }
    Ok(mesh)
}
