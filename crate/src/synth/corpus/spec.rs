//! Corpus spec strings (the grammar is in the corpus module docs): parsing and printing,
//! and the filesystem forms (`split:`, `dir:`, `file:`), which are errors on wasm32.

use std::path::Path;

use super::{Corpus, CorpusError, MeshSource};
use crate::synth::shapes::ShapeFamily;

/// The accepted spec forms, for error messages.
pub const SPEC_FORMS: &str = "procedural, procedural:<family>, procedural:any, split:<train|test_industrial_cad|test_unseen_categories>[/<folder>], dir:<path>, file:<path>, each optionally followed by :<weight> and joined by commas";

impl Corpus {
    /// A spec that rebuilds this corpus (every entry as its own term with its weight);
    /// `None` if it holds byte sources or a path with a comma, which specs cannot express.
    pub fn to_spec(&self) -> Option<String> {
        let mut terms = Vec::with_capacity(self.entries.len());
        for (source, w) in &self.entries {
            let head = match source {
                MeshSource::Procedural(_) | MeshSource::ProceduralAny => source.name(),
                MeshSource::File(p) => {
                    let p = p.to_str()?;
                    if p.contains(',') {
                        return None;
                    }
                    format!("file:{p}")
                }
                MeshSource::Bytes { .. } => return None,
            };
            terms.push(format!("{head}:{w}"));
        }
        Some(terms.join(","))
    }

    /// Parses a corpus spec (grammar in the module docs); `data_dir` is the shared data
    /// directory holding `meshes/split.json` (or the `meshes` directory itself).
    pub fn from_spec(spec: &str, data_dir: &Path) -> Result<Self, CorpusError> {
        let bad = |reason: String| CorpusError::Spec {
            spec: spec.to_owned(),
            reason,
        };
        if spec.trim().is_empty() {
            return Err(bad("it is empty".to_owned()));
        }
        let mut parts = Vec::new();
        for term in spec.split(',').map(str::trim) {
            let (head, rest) = term.split_once(':').unwrap_or((term, ""));
            let head = head.trim();
            // A trailing ":number" is the weight; procedural's only argument may be one.
            let (arg, weight) = match rest.rsplit_once(':') {
                Some((arg, w)) if w.trim().parse::<f32>().is_ok() => {
                    (arg, w.trim().parse::<f32>().ok())
                }
                _ if head == "procedural" && rest.trim().parse::<f32>().is_ok() => {
                    ("", rest.trim().parse().ok())
                }
                _ => (rest, None),
            };
            let weight = weight.unwrap_or(1.0);
            if !weight.is_finite() || weight < 0.0 {
                return Err(bad(format!(
                    "term {term:?} has weight {weight}; weights must be finite and ≥ 0"
                )));
            }
            let corpus = match (head, arg.trim()) {
                ("procedural", "") => Self::procedural(),
                ("procedural", "any") => Self::new(vec![(MeshSource::ProceduralAny, 1.0)])?,
                ("procedural", family) => {
                    let f = family
                        .parse::<ShapeFamily>()
                        .map_err(|e| bad(e.to_string()))?;
                    Self::new(vec![(MeshSource::Procedural(f), 1.0)])?
                }
                ("split" | "dir" | "file", "") => {
                    return Err(bad(format!(
                        "term {term:?} needs an argument after \"{head}:\""
                    )));
                }
                ("split", name) => native::split(data_dir, name)?,
                ("dir", path) => native::dir(Path::new(path))?,
                ("file", path) => native::file(Path::new(path))?,
                _ => return Err(bad(format!("unknown term {term:?}"))),
            };
            parts.push((corpus, weight));
        }
        // A single term keeps its natural weights (its own weight only has to be positive).
        if let [(_, w)] = parts.as_slice()
            && *w > 0.0
        {
            return Ok(parts.into_iter().map(|(c, _)| c).next().unwrap_or_default());
        }
        Self::blend(parts).map_err(|e| match e {
            CorpusError::AllZeroWeights { .. } => bad("every term has weight 0".to_owned()),
            other => other,
        })
    }
}

/// The filesystem spec forms: real on native targets, errors on wasm32.
mod native {
    use super::*;

    #[cfg(not(target_arch = "wasm32"))]
    pub(super) fn split(data_dir: &Path, name: &str) -> Result<Corpus, CorpusError> {
        Corpus::from_split(data_dir, name)
    }

    #[cfg(not(target_arch = "wasm32"))]
    pub(super) fn dir(path: &Path) -> Result<Corpus, CorpusError> {
        Corpus::from_dir(path, &[])
    }

    #[cfg(not(target_arch = "wasm32"))]
    pub(super) fn file(path: &Path) -> Result<Corpus, CorpusError> {
        Corpus::new(vec![(MeshSource::File(path.to_owned()), 1.0)])
    }

    #[cfg(target_arch = "wasm32")]
    pub(super) fn split(_: &Path, name: &str) -> Result<Corpus, CorpusError> {
        Err(CorpusError::NoFilesystem {
            what: format!("split:{name}"),
        })
    }

    #[cfg(target_arch = "wasm32")]
    pub(super) fn dir(path: &Path) -> Result<Corpus, CorpusError> {
        Err(CorpusError::NoFilesystem {
            what: format!("dir:{}", path.display()),
        })
    }

    #[cfg(target_arch = "wasm32")]
    pub(super) fn file(path: &Path) -> Result<Corpus, CorpusError> {
        Err(CorpusError::NoFilesystem {
            what: format!("file:{}", path.display()),
        })
    }
}

#[cfg(test)]
mod tests {
    #[cfg(not(target_arch = "wasm32"))]
    use super::super::test_support::{data_dir, tetra};
    use super::*;

    #[cfg(not(target_arch = "wasm32"))]
    #[test]
    fn spec_examples_parse_and_round_trip() {
        let data = data_dir();
        let share = |c: &Corpus, pred: &dyn Fn(&MeshSource) -> bool| -> f64 {
            (0..c.len())
                .filter(|&i| c.entries().get(i).is_some_and(|(s, _)| pred(s)))
                .filter_map(|i| c.probability(i))
                .sum()
        };
        let p = Corpus::from_spec("procedural", &data).unwrap();
        assert_eq!(p.entries(), Corpus::procedural().entries());
        let any = Corpus::from_spec("procedural:any", &data).unwrap();
        assert_eq!(any.entries(), &[(MeshSource::ProceduralAny, 1.0)]);
        let two = Corpus::from_spec(" procedural:torus:2 , procedural:union ", &data).unwrap();
        assert_eq!(two.len(), 2);
        assert!((two.probability(0).unwrap() - 2.0 / 3.0).abs() < 1e-6);
        assert_eq!(two.name_of(1).as_deref(), Some("procedural:union"));
        let train = Corpus::from_spec("split:train", &data).unwrap();
        assert!(train.len() > 1000);
        let mix = Corpus::from_spec("procedural:0.3,split:train:0.7", &data).unwrap();
        assert_eq!(mix.len(), 8 + train.len());
        assert!((share(&mix, &|s| !s.is_parsed()) - 0.3).abs() < 1e-5);
        let dir = format!("dir:{}", data.join("meshes/trimesh_models").display());
        assert_eq!(Corpus::from_spec(&dir, &data).unwrap().len(), 29);
        let file = data.join("meshes/trimesh_models/box.STL");
        let one = Corpus::from_spec(&format!("file:{}:0.5", file.display()), &data).unwrap();
        assert_eq!(one.entries(), &[(MeshSource::File(file), 1.0)]);
        // Round trip: every corpus without byte sources prints as a spec that rebuilds it.
        for c in [p, any, two, one, mix] {
            let spec = c.to_spec().unwrap();
            let back = Corpus::from_spec(&spec, &data).unwrap();
            assert_eq!(back.len(), c.len());
            for i in 0..c.len() {
                assert_eq!(back.name_of(i), c.name_of(i));
                let (pb, pc) = (back.probability(i).unwrap(), c.probability(i).unwrap());
                assert!(
                    (pb - pc).abs() < 1e-6 * pc.max(1e-3),
                    "{spec}: entry {i}: {pb} vs {pc}"
                );
            }
        }
        assert_eq!(
            Corpus::new(vec![(tetra("t"), 1.0)]).unwrap().to_spec(),
            None
        );
    }

    #[test]
    fn junk_specs_are_rejected() {
        let data = Path::new("/no/such/data");
        for junk in [
            "",
            " ",
            "foo",
            "procedural:sphere",
            "procedural:-1",
            "procedural:nan",
            "procedural:inf",
            "split:",
            "dir:",
            "file:",
            "procedural,,procedural",
            "procedural:0,procedural:cone:0",
            "mesh:/x.obj",
            "procedural:torus:x:y",
        ] {
            let e = Corpus::from_spec(junk, data).unwrap_err();
            assert!(matches!(e, CorpusError::Spec { .. }), "{junk:?}: {e:?}");
            let msg = e.to_string();
            assert!(
                msg.contains(SPEC_FORMS) && msg.contains(&format!("{junk:?}")),
                "{junk:?}: {msg}"
            );
        }
        let e = Corpus::from_spec("procedural:sphere", data).unwrap_err();
        assert!(e.to_string().contains("cuboid, cylinder, cone"), "{e}");
        // A missing split file is an I/O error naming the path (no filesystem on wasm32).
        let e = Corpus::from_spec("split:train", data).unwrap_err();
        #[cfg(not(target_arch = "wasm32"))]
        assert!(e.to_string().contains("/no/such/data"), "{e}");
        #[cfg(target_arch = "wasm32")]
        assert!(matches!(e, CorpusError::NoFilesystem { .. }), "{e}");
    }
}
