//! Synthetic training and test data: surface sampling, pose sampling, depth rendering,
//! training pairs with ground-truth assignments, the ModelNet40 protocol, and a mesh corpus
//! (files and procedural shapes). Deterministic for a seed; no threads, no files required.
//!
//! Two protocols produce [`TrainingPair`]s (see DESIGN.md, "Reference settings"):
//! - rendered depth ([`PairGenerator`]): a normalised mesh in a random pose is rendered to a
//!   320×320 depth map ([`render_pair`]), optionally through a sensor model ([`sensor`]), and
//!   back-projected into the target; the source is an area-weighted surface sample; both are
//!   prepared with one voxel size (guidelines 1 and 5 of the paper, arXiv 2111.10399);
//! - ModelNet40 ([`modelnet`]): the DCP/PRNet partial-to-partial protocol of the paper's
//!   Tables 1–4, with the unseen-category split.
//!
//! Labels follow the reference's `build_bijective_label` ([`assign`]). [`Batch`] packs pairs
//! into flat arrays for the network code; [`mod@bench`] measures throughput.

pub mod assign;
pub mod batch;
// Benchmarks: only the CLI (`realreg bench …`) and the wasm `bench` exports compile them.
#[cfg(any(feature = "bench", feature = "cli"))]
pub mod bench;
// Benchmarks: only the CLI (`realreg bench …`) and the wasm `bench` exports compile them.
#[cfg(any(feature = "bench", feature = "cli"))]
pub mod cli;
pub mod corpus;
pub mod modelnet;
pub mod modelnet_pair;
pub mod occlusion;
pub mod pair;
pub mod pair_source;
pub mod pose;
pub mod render_pair;
pub mod sensor;
pub mod shapes;
pub mod source;
pub mod training_pair;
pub mod visible;
pub mod viz;

pub use assign::{Assignment, MATCH_THRESHOLD, ground_truth_assignment};
pub use batch::Batch;
pub use corpus::{Corpus, CorpusError};
pub use modelnet::{ModelNetError, ModelNetShape, Split};
pub use modelnet_pair::{ModelNetConfig, ModelNetGenerator};
pub use occlusion::OcclusionConfig;
pub use pair::{PairConfig, PairGenerator};
pub use pair_source::PairSource;
pub use pose::{EulerRange, PoseSampler, RotationRange, TranslationRange};
pub use render_pair::{CameraConfig, RenderedView, ViewRenderer};
pub use sensor::SensorConfig;
pub use source::MeshProvider;
pub use training_pair::TrainingPair;
pub use visible::SourceVisibility;

/// Area-weighted, seeded surface sampling with per-sample face normals (the one
/// implementation lives in [`crate::render::sample`]).
pub use crate::render::{sample_surface, sample_surface_with_faces};

use crate::io::FormatError;
use crate::knn::KnnError;
use crate::prep::PrepError;

/// Why synthetic data could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SynthError {
    #[error("invalid configuration: {field} {reason}")]
    Config { field: &'static str, reason: String },
    #[error("no usable view in {attempts} poses: the best saw {best_points} points, {needed} needed{}",
        if *.clipped { " (views cut by the image border were rejected)" } else { "" })]
    NoUsableView {
        attempts: usize,
        best_points: usize,
        needed: usize,
        clipped: bool,
    },
    /// A draw asked for an item a source does not have.
    #[error("{what} {index} does not exist: the source has {len}")]
    NoSuchItem {
        what: &'static str,
        index: usize,
        len: usize,
    },
    #[error("degenerate mesh: {0}")]
    DegenerateMesh(String),
    #[error(transparent)]
    Corpus(#[from] CorpusError),
    #[error("batch pairs must share one size: pair {index} is {n}×{m}, pair 0 is {n0}×{m0}")]
    BatchShape {
        index: usize,
        n: usize,
        m: usize,
        n0: usize,
        m0: usize,
    },
    #[error("a batch needs at least one pair")]
    EmptyBatch,
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error(transparent)]
    Prep(#[from] PrepError),
    #[error(transparent)]
    Knn(#[from] KnnError),
    #[error(transparent)]
    ModelNet(#[from] ModelNetError),
    #[error(transparent)]
    Format(#[from] FormatError),
}

/// A `Config` error unless `ok`.
pub(crate) fn check(
    ok: bool,
    field: &'static str,
    reason: impl Into<String>,
) -> Result<(), SynthError> {
    if ok {
        Ok(())
    } else {
        Err(SynthError::Config {
            field,
            reason: reason.into(),
        })
    }
}

#[cfg(test)]
mod tests;
