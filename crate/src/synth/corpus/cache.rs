//! The parse cache: one `OnceLock` per entry, filled on the entry's first draw (see the
//! corpus module docs, "Caching").

use std::sync::{Arc, OnceLock};

use super::source::parse;
use super::{Corpus, CorpusError};
use crate::mesh::Mesh;

pub(super) type Cached = OnceLock<Result<Arc<Mesh>, CorpusError>>;

impl Corpus {
    /// The number of parsed entries whose result (mesh or error) is cached.
    pub fn cached_count(&self) -> usize {
        self.cache.iter().filter(|c| c.get().is_some()).count()
    }

    /// The parsed mesh of a file or bytes entry, from the cache (parsing it on first use).
    /// Procedural entries give `None`.
    pub fn parsed_mesh(&self, entry: usize) -> Option<Result<Arc<Mesh>, CorpusError>> {
        let (source, _) = self.entries.get(entry)?;
        source.is_parsed().then(|| self.parsed(entry))
    }

    pub(super) fn parsed(&self, entry: usize) -> Result<Arc<Mesh>, CorpusError> {
        let (Some((source, _)), Some(cell)) = (self.entries.get(entry), self.cache.get(entry))
        else {
            return Err(CorpusError::Empty);
        };
        cell.get_or_init(|| parse(source).map(Arc::new)).clone()
    }

    /// Parses every file and bytes entry now (warming the cache) and returns the errors,
    /// in entry order; empty when every entry is usable.
    pub fn validate(&self) -> Vec<CorpusError> {
        (0..self.entries.len())
            .filter_map(|i| self.parsed_mesh(i).and_then(Result::err))
            .collect()
    }

    /// This corpus without the file and bytes entries that fail to parse (the cache of the
    /// others is kept, warm), and the errors of those dropped. Fails if no entry with a
    /// positive weight is left.
    pub fn skip_broken(self) -> Result<(Self, Vec<CorpusError>), CorpusError> {
        let broken: Vec<Option<CorpusError>> = (0..self.entries.len())
            .map(|i| self.parsed_mesh(i).and_then(Result::err))
            .collect();
        let mut errors = Vec::new();
        let mut entries = Vec::with_capacity(self.entries.len());
        let mut cache = Vec::with_capacity(self.entries.len());
        for ((entry, cell), error) in self.entries.into_iter().zip(self.cache).zip(broken) {
            match error {
                Some(e) => errors.push(e),
                None => {
                    entries.push(entry);
                    cache.push(cell);
                }
            }
        }
        Ok((Self::with_cache(entries, cache)?, errors))
    }
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    #[cfg(not(target_arch = "wasm32"))]
    use super::super::test_support::temp_dir;
    use super::super::test_support::tetra;
    use super::*;
    use crate::io::{FormatErrorKind, MeshFormat};
    use crate::synth::corpus::MeshSource;

    fn junk(name: &str) -> MeshSource {
        MeshSource::Bytes {
            name: name.to_owned(),
            format: MeshFormat::Ply,
            bytes: Arc::from(&b"not a ply"[..]),
        }
    }

    #[test]
    fn broken_sources_are_named_and_can_be_skipped() {
        let missing = PathBuf::from("/definitely/not/here.obj");
        let c = Corpus::new(vec![
            (tetra("good"), 1.0),
            (junk("junk.ply"), 1.0),
            (MeshSource::File(missing.clone()), 1.0),
        ])
        .unwrap();
        let e = c.mesh_of(1, &mut Pcg64Mcg::seed_from_u64(0)).unwrap_err();
        assert!(e.to_string().contains("junk.ply"), "{e}");
        let e = c.mesh_of(2, &mut Pcg64Mcg::seed_from_u64(0)).unwrap_err();
        assert!(
            matches!(&e, CorpusError::Format(f) if f.kind == FormatErrorKind::Io),
            "{e:?}"
        );
        assert!(e.to_string().contains("/definitely/not/here.obj"), "{e}");
        assert_eq!(c.validate().len(), 2);
        let (kept, errors) = c.skip_broken().unwrap();
        assert_eq!(errors.len(), 2);
        assert_eq!(kept.len(), 1);
        assert_eq!(kept.name_of(0).as_deref(), Some("good"));
        assert_eq!(kept.cached_count(), 1, "the cache survives skip_broken");
        // Nothing usable left is an error.
        let only_broken = Corpus::new(vec![(junk("j"), 1.0)]).unwrap();
        assert_eq!(only_broken.skip_broken().unwrap_err(), CorpusError::Empty);
        // A mesh without faces is rejected with its name.
        let points = MeshSource::Bytes {
            name: "points.off".to_owned(),
            format: MeshFormat::Off,
            bytes: Arc::from(&b"OFF\n1 0 0\n0 0 0\n"[..]),
        };
        let e = Corpus::new(vec![(points, 1.0)])
            .unwrap()
            .draw(&mut Pcg64Mcg::seed_from_u64(0))
            .unwrap_err();
        assert_eq!(
            e,
            CorpusError::NoTriangles {
                name: "points.off".to_owned()
            }
        );
    }

    #[cfg(not(target_arch = "wasm32"))]
    #[test]
    fn a_file_is_read_once() {
        let dir = temp_dir("once");
        let path = dir.join("box.off");
        std::fs::write(
            &path,
            crate::io::off::write_off(&Mesh::cuboid(glam::Vec3::ONE)),
        )
        .unwrap();
        let c = Corpus::from_dir(&dir, &[]).unwrap();
        let mut rng = Pcg64Mcg::seed_from_u64(0);
        let first = c.draw(&mut rng).unwrap();
        std::fs::remove_file(&path).unwrap();
        let again = c.draw(&mut rng).unwrap();
        assert_eq!(first, again, "the second draw must come from the cache");
        assert_eq!(first.triangles.len(), 12);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
