//! Why a corpus could not be built or a mesh not drawn.

use super::SPEC_FORMS;
use crate::io::FormatError;
use crate::mesh::MeshError;

/// Why a corpus could not be built or a mesh not drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CorpusError {
    /// No entries.
    #[error("the corpus has no entries")]
    Empty,
    /// A weight that is negative or not finite.
    #[error("entry {index} ({name}) has weight {weight}; weights must be finite and ≥ 0")]
    InvalidWeight {
        /// Entry index.
        index: usize,
        /// The entry's name.
        name: String,
        /// The weight given.
        weight: f32,
    },
    /// Every weight is zero.
    #[error("all {count} corpus weights are zero")]
    AllZeroWeights {
        /// Number of entries.
        count: usize,
    },
    /// A mesh file or byte source that does not parse (the error names the file).
    #[error(transparent)]
    Format(#[from] FormatError),
    /// A parsed mesh that breaks the mesh invariants.
    #[error("{name}: {source}")]
    InvalidMesh {
        /// The source's name.
        name: String,
        /// What is wrong.
        source: MeshError,
    },
    /// A parsed mesh without triangles.
    #[error("{name}: the mesh has no triangles")]
    NoTriangles {
        /// The source's name.
        name: String,
    },
    /// A directory or split file that cannot be read.
    #[error("{path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// What failed.
        message: String,
    },
    /// A malformed `split.json`.
    #[error("{path}: malformed split file: {message}")]
    SplitFile {
        /// The path.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A split name that is not a list in `split.json`.
    #[error("{path} has no split {split:?}; it has: {}", available.join(", "))]
    UnknownSplit {
        /// The split file.
        path: String,
        /// The name asked for.
        split: String,
        /// The lists it has.
        available: Vec<String>,
    },
    /// A split folder (`split:train/FOLDER`) that holds none of the split's meshes.
    #[error("{path}: split {split:?} has no meshes under {folder}/; its folders: {}", available.join(", "))]
    NoSuchFolder {
        /// The split file.
        path: String,
        /// The split.
        split: String,
        /// The folder asked for.
        folder: String,
        /// The top-level folders the split has.
        available: Vec<String>,
    },
    /// A directory without mesh files.
    #[error("{dir}: no mesh files with extension {}", extensions.join(", "))]
    NoMeshes {
        /// The directory.
        dir: String,
        /// The extensions looked for.
        extensions: Vec<String>,
    },
    /// An extension that is not a mesh format.
    #[error("{extension:?} is not a mesh file extension; expected off, ply, obj or stl")]
    UnknownExtension {
        /// The extension given.
        extension: String,
    },
    /// A spec string that does not parse.
    #[error("corpus spec {spec:?}: {reason}; accepted forms: {SPEC_FORMS}")]
    Spec {
        /// The whole spec.
        spec: String,
        /// What is wrong.
        reason: String,
    },
    /// A filesystem source on a target without a filesystem.
    #[error(
        "{what} needs a filesystem, which this target (wasm32) does not have; use bytes sources"
    )]
    NoFilesystem {
        /// The source asked for.
        what: String,
    },
}
