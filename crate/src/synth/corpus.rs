//! A weighted list of mesh sources (files, in-memory bytes, procedural families) to draw
//! training meshes from.
//!
//! [`Corpus::procedural`] (the [`Default`]) needs no files and works in WebAssembly; the
//! file-based constructors ([`Corpus::from_dir`], [`Corpus::from_split`]) are native only.
//! [`Corpus::draw`] picks an entry with probability proportional to its weight and returns
//! its mesh: procedural entries are generated anew from the RNG (normalised to a unit
//! bounding box, see [`shapes::generate`]); file and byte entries are returned in their own
//! units, as parsed.
//!
//! **Caching.** A file (or byte) entry is parsed on its first draw and the result, mesh or
//! error, is kept in the corpus (one `OnceLock` per entry), so every file is read at most
//! once. Nothing is read at construction; memory grows with the set of files drawn so far,
//! up to the parsed size of all of them: 12 bytes per triangle and 12 per vertex (24 with
//! normals), about 15 MB for the 1,195 meshes of the shared `train` split. A draw clones
//! the cached mesh. [`Corpus::validate`] parses everything up front (a warm cache), and
//! [`Corpus::skip_broken`] drops the entries that fail, reporting them. The corpus is
//! `Send + Sync`; draws from several threads share the cache.
//!
//! # Spec strings
//! [`Corpus::from_spec`] reads the corpus option of the command line:
//! ```text
//! spec   := term ( "," term )*
//! term   := source ( ":" weight )?          weight: a finite number ≥ 0, default 1
//! source := "procedural"                    every family, equal weights
//!         | "procedural:" family            one family (cuboid, cylinder, cone, torus,
//!                                           superquadric, extrusion, revolution, union)
//!         | "procedural:any"                one entry drawing a random family per draw
//!         | "split:" name ( "/" folder )?   a list of <data_dir>/meshes/split.json
//!                                           (train, test_industrial_cad, test_unseen_categories);
//!                                           with a folder, its meshes under that folder
//!         | "dir:" path                     every .off/.ply/.obj/.stl file under path
//!         | "file:" path                    one mesh file
//! ```
//! A term's weight is shared equally by the entries it expands to (a spec of a single term
//! keeps its entries' own weights, 1 each), so in
//! `procedural:0.3,split:train:0.7` 30% of the draws are procedural (each family 3.75%) and
//! 70% are training files (each file 0.7/1195). A trailing `:number` is always read as a
//! weight; paths are used as given (relative ones against the current directory) and may
//! not contain commas. Examples: `procedural`, `split:train`,
//! `dir:/data/meshes`, `procedural:torus:2,procedural:union`, `procedural:0.3,split:train:0.7`,
//! `split:train/dexnet_kit:0.5,split:train/pybullet_random_urdfs:0.5`.
//! The filesystem forms (`split:`, `dir:`, `file:`) are errors on wasm32.

mod cache;
#[cfg(not(target_arch = "wasm32"))]
mod dir;
mod error;
mod source;
mod spec;
mod split;

pub use error::CorpusError;
pub use source::MeshSource;
pub use spec::SPEC_FORMS;
pub use split::SPLITS;

use std::fmt;
use std::sync::OnceLock;

use rand::Rng;

use super::shapes::{self, ShapeFamily};
use crate::mesh::Mesh;
use cache::Cached;

/// What [`Corpus::draw_named`] drew.
#[derive(Clone, Debug, PartialEq)]
pub struct Drawn {
    /// The mesh.
    pub mesh: Mesh,
    /// The entry's index in [`Corpus::entries`].
    pub entry: usize,
    /// What was drawn: the file or bytes name, or `procedural:<family>` (for
    /// [`MeshSource::ProceduralAny`], the family actually drawn).
    pub name: String,
}

/// A weighted list of mesh sources with a parse cache (see the module docs).
#[derive(Clone)]
pub struct Corpus {
    entries: Vec<(MeshSource, f32)>,
    /// Cumulative weights, in f64 so that thousands of small weights add up exactly enough.
    cumulative: Vec<f64>,
    /// The last entry with a positive weight (the fallback of a pick at the very top).
    last_positive: usize,
    cache: Vec<Cached>,
}

impl fmt::Debug for Corpus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Corpus")
            .field("entries", &self.entries.len())
            .field("total_weight", &self.total_weight())
            .field("cached", &self.cached_count())
            .finish()
    }
}

impl Default for Corpus {
    /// [`Corpus::procedural`].
    fn default() -> Self {
        Self::procedural()
    }
}

impl Corpus {
    /// A corpus of `(source, weight)` entries. Weights must be finite and ≥ 0 with at least
    /// one positive; they need not sum to 1.
    pub fn new(entries: Vec<(MeshSource, f32)>) -> Result<Self, CorpusError> {
        let cache = entries.iter().map(|_| OnceLock::new()).collect();
        Self::with_cache(entries, cache)
    }

    fn with_cache(
        entries: Vec<(MeshSource, f32)>,
        cache: Vec<Cached>,
    ) -> Result<Self, CorpusError> {
        if entries.is_empty() {
            return Err(CorpusError::Empty);
        }
        let mut cumulative = Vec::with_capacity(entries.len());
        let mut total = 0.0f64;
        let mut last_positive = None;
        for (index, (source, weight)) in entries.iter().enumerate() {
            if !weight.is_finite() || *weight < 0.0 {
                return Err(CorpusError::InvalidWeight {
                    index,
                    name: source.name(),
                    weight: *weight,
                });
            }
            if *weight > 0.0 {
                last_positive = Some(index);
            }
            total += f64::from(*weight);
            cumulative.push(total);
        }
        let last_positive = last_positive.ok_or(CorpusError::AllZeroWeights {
            count: entries.len(),
        })?;
        Ok(Self {
            entries,
            cumulative,
            last_positive,
            cache,
        })
    }

    /// Every procedural family with equal weights (the default; no files needed).
    pub fn procedural() -> Self {
        let entries = ShapeFamily::ALL
            .map(|f| (MeshSource::Procedural(f), 1.0))
            .to_vec();
        Self {
            cumulative: (1..=entries.len()).map(|i| i as f64).collect(),
            last_positive: entries.len().saturating_sub(1),
            cache: entries.iter().map(|_| OnceLock::new()).collect(),
            entries,
        }
    }

    /// The entries and their weights.
    pub fn entries(&self) -> &[(MeshSource, f32)] {
        &self.entries
    }

    /// The number of entries (never 0).
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Always false: a corpus has at least one entry.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The sum of the weights.
    pub fn total_weight(&self) -> f64 {
        self.cumulative.last().copied().unwrap_or(0.0)
    }

    /// The probability that a draw picks `entry`.
    pub fn probability(&self, entry: usize) -> Option<f64> {
        let (_, w) = self.entries.get(entry)?;
        Some(f64::from(*w) / self.total_weight())
    }

    /// The name of `entry` (see [`MeshSource::name`]).
    pub fn name_of(&self, entry: usize) -> Option<String> {
        self.entries.get(entry).map(|(s, _)| s.name())
    }

    /// An entry index drawn with probability proportional to its weight (one `f64` from
    /// `rng`); zero-weight entries are never picked.
    pub fn pick<R: Rng + ?Sized>(&self, rng: &mut R) -> usize {
        let r = rng.random::<f64>() * self.total_weight();
        let i = self.cumulative.partition_point(|&c| c <= r);
        if i < self.entries.len() {
            i
        } else {
            self.last_positive
        }
    }

    /// A mesh drawn by weight (see [`Corpus::draw_named`]).
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<Mesh, CorpusError> {
        self.draw_named(rng).map(|d| d.mesh)
    }

    /// A mesh drawn by weight, with the entry and the name of what was drawn. Parsed
    /// meshes are cloned out of the cache; a file that fails to parse gives its error (the
    /// same error again on later draws of it).
    pub fn draw_named<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<Drawn, CorpusError> {
        let entry = self.pick(rng);
        let (mesh, name) = self.mesh_of(entry, rng)?;
        Ok(Drawn { mesh, entry, name })
    }

    /// The mesh of `entry` and the name of what it gave: a fresh shape from `rng` for a
    /// procedural entry, the (cached) parsed mesh otherwise. An index out of range gives
    /// [`CorpusError::Empty`].
    pub fn mesh_of<R: Rng + ?Sized>(
        &self,
        entry: usize,
        rng: &mut R,
    ) -> Result<(Mesh, String), CorpusError> {
        let (source, _) = self.entries.get(entry).ok_or(CorpusError::Empty)?;
        match source {
            MeshSource::Procedural(f) => Ok((shapes::generate(*f, rng), format!("procedural:{f}"))),
            MeshSource::ProceduralAny => {
                let f = ShapeFamily::random(rng);
                Ok((shapes::generate(f, rng), format!("procedural:{f}")))
            }
            MeshSource::File(_) | MeshSource::Bytes { .. } => {
                let mesh = self.parsed(entry)?;
                Ok((Mesh::clone(&mesh), source.name()))
            }
        }
    }

    /// Several corpora in one: each part's weights are rescaled so that they sum to the
    /// part's weight (the share of draws it gets, relative to the other parts). Caches are
    /// kept.
    pub fn blend(parts: Vec<(Corpus, f32)>) -> Result<Self, CorpusError> {
        let mut entries = Vec::new();
        let mut cache = Vec::new();
        for (index, (corpus, share)) in parts.into_iter().enumerate() {
            if !share.is_finite() || share < 0.0 {
                let name = format!("blend part of {} entries", corpus.len());
                return Err(CorpusError::InvalidWeight {
                    index,
                    name,
                    weight: share,
                });
            }
            let total = corpus.total_weight();
            for ((source, w), cell) in corpus.entries.into_iter().zip(corpus.cache) {
                entries.push((source, (f64::from(w) / total * f64::from(share)) as f32));
                cache.push(cell);
            }
        }
        Self::with_cache(entries, cache)
    }

    /// Procedural shapes for a fraction `procedural_weight ∈ [0, 1]` of the draws and
    /// `files` (with its own relative weights) for the rest.
    pub fn mixed(procedural_weight: f32, files: Corpus) -> Result<Self, CorpusError> {
        if !(0.0..=1.0).contains(&procedural_weight) {
            let name = "procedural fraction (must be in [0, 1])".to_owned();
            return Err(CorpusError::InvalidWeight {
                index: 0,
                name,
                weight: procedural_weight,
            });
        }
        Self::blend(vec![
            (Self::procedural(), procedural_weight),
            (files, 1.0 - procedural_weight),
        ])
    }
}

#[cfg(test)]
mod test_support;

#[cfg(test)]
mod tests;
