//! The mesh lists of the shared `split.json` (train and the two test splits).

use std::path::Path;

use super::{Corpus, CorpusError, MeshSource};

/// The split names of `split.json`.
pub const SPLITS: [&str; 3] = ["train", "test_industrial_cad", "test_unseen_categories"];

impl Corpus {
    /// The meshes of one list of `split.json` (`"train"`, `"test_industrial_cad"` or
    /// `"test_unseen_categories"`, see [`SPLITS`]), with equal weights; `"train/dexnet_kit"`
    /// keeps only the list's meshes under that top-level folder. `data_dir` is the
    /// shared data directory (`<data_dir>/meshes/split.json`) or the `meshes` directory
    /// itself; listed paths are relative to the directory of `split.json`. Files are not
    /// read here: [`Corpus::validate`] checks them.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn from_split(data_dir: &Path, split: &str) -> Result<Self, CorpusError> {
        let nested = data_dir.join("meshes").join("split.json");
        let path = if nested.is_file() {
            nested
        } else {
            data_dir.join("split.json")
        };
        let text = std::fs::read_to_string(&path).map_err(|e| CorpusError::Io {
            path: path.display().to_string(),
            message: format!(
                "cannot read the split file (looked for meshes/split.json and split.json): {e}"
            ),
        })?;
        let root = path.parent().unwrap_or(data_dir);
        Self::from_split_json(&text, root, split, &path.display().to_string())
    }

    /// [`Corpus::from_split`] from the text of a split file: `{"<split>": ["rel/path", …],
    /// …}` (non-list members such as `"note"` are ignored). `split` may name a folder after a
    /// slash (`"train/dexnet_kit"`): the list's paths under it. Paths are joined to `root`;
    /// `name` is used in errors. Available on every target.
    pub fn from_split_json(
        json: &str,
        root: &Path,
        split: &str,
        name: &str,
    ) -> Result<Self, CorpusError> {
        let malformed = |message: String| CorpusError::SplitFile {
            path: name.to_owned(),
            message,
        };
        let value: serde_json::Value =
            serde_json::from_str(json).map_err(|e| malformed(e.to_string()))?;
        let object = value
            .as_object()
            .ok_or_else(|| malformed("expected a JSON object".to_owned()))?;
        let (split, folder) = match split.split_once('/') {
            Some((s, f)) => (s, Some(f.trim_end_matches('/'))),
            None => (split, None),
        };
        let Some(list) = object.get(split).and_then(|v| v.as_array()) else {
            let available = object
                .iter()
                .filter(|(_, v)| v.is_array())
                .map(|(k, _)| k.clone())
                .collect();
            return Err(CorpusError::UnknownSplit {
                path: name.to_owned(),
                split: split.to_owned(),
                available,
            });
        };
        let mut entries = Vec::with_capacity(list.len());
        for (i, item) in list.iter().enumerate() {
            let rel = item.as_str().ok_or_else(|| {
                malformed(format!("{split}[{i}] is {item}, expected a path string"))
            })?;
            if folder.is_none_or(|f| top_folder(rel) == Some(f)) {
                entries.push((MeshSource::File(root.join(rel)), 1.0));
            }
        }
        if let Some(folder) = folder
            && entries.is_empty()
        {
            let mut available: Vec<&str> = list
                .iter()
                .filter_map(|v| v.as_str().and_then(top_folder))
                .collect();
            available.sort_unstable();
            available.dedup();
            return Err(CorpusError::NoSuchFolder {
                path: name.to_owned(),
                split: split.to_owned(),
                folder: folder.to_owned(),
                available: available.into_iter().map(str::to_owned).collect(),
            });
        }
        Self::new(entries).map_err(|e| match e {
            CorpusError::Empty => malformed(format!("split {split:?} is empty")),
            other => other,
        })
    }
}

/// The first component of a split's relative path (`"dexnet_kit"` of `"dexnet_kit/a.obj"`);
/// `None` for a bare file name.
fn top_folder(rel: &str) -> Option<&str> {
    rel.split_once('/').map(|(head, _)| head)
}

#[cfg(test)]
mod tests {
    #[cfg(not(target_arch = "wasm32"))]
    use rand::SeedableRng;
    #[cfg(not(target_arch = "wasm32"))]
    use rand_pcg::Pcg64Mcg;

    #[cfg(not(target_arch = "wasm32"))]
    use super::super::test_support::data_dir;
    use super::*;

    #[cfg(not(target_arch = "wasm32"))]
    #[test]
    fn from_split_reads_the_shared_mesh_split() {
        let data = data_dir();
        let train = Corpus::from_split(&data, "train").unwrap();
        assert!(train.len() > 1000, "train has {} meshes", train.len());
        for (source, w) in train.entries() {
            assert_eq!(*w, 1.0);
            assert!(
                matches!(source, MeshSource::File(p) if p.is_file()),
                "{source:?} is not a file"
            );
        }
        let mut rng = Pcg64Mcg::seed_from_u64(2);
        for _ in 0..3 {
            let d = train.draw_named(&mut rng).unwrap();
            d.mesh.validate().unwrap();
            assert!(!d.mesh.triangles.is_empty(), "{}", d.name);
            assert!(d.name.contains("meshes"), "{}", d.name);
        }
        // One folder of a split, through a spec too.
        let kit = Corpus::from_spec("split:train/dexnet_kit", &data).unwrap();
        assert!(kit.len() > 100 && kit.len() < train.len(), "{}", kit.len());
        assert!(kit.entries().iter().all(
            |(s, _)| matches!(s, MeshSource::File(p) if p.parent().is_some_and(|d| d.ends_with("dexnet_kit")))
        ));
        // The meshes directory itself works too.
        let cad = Corpus::from_split(&data.join("meshes"), "test_industrial_cad").unwrap();
        assert!(cad.len() > 50, "{}", cad.len());
        assert!(
            Corpus::from_split(&data, "test_unseen_categories")
                .unwrap()
                .len()
                > 80
        );
        let e = Corpus::from_split(&data, "note").unwrap_err();
        assert!(
            matches!(&e, CorpusError::UnknownSplit { available, .. } if available.len() == 3),
            "{e:?}"
        );
        let e = Corpus::from_split(Path::new("/no/such/dir"), "train").unwrap_err();
        assert!(
            matches!(e, CorpusError::Io { .. }) && e.to_string().contains("/no/such/dir"),
            "{e}"
        );
    }

    /// Every mesh of every split parses into a valid mesh with triangles.
    #[cfg(not(target_arch = "wasm32"))]
    #[test]
    fn every_split_mesh_parses() {
        let data = data_dir();
        for split in SPLITS {
            let c = Corpus::from_split(&data, split).unwrap();
            let errors = c.validate();
            assert!(
                errors.is_empty(),
                "{split}: {} broken, first: {:?}",
                errors.len(),
                errors.first()
            );
            assert_eq!(c.cached_count(), c.len());
        }
    }

    #[test]
    fn split_json_errors() {
        let root = Path::new("/r");
        let c = Corpus::from_split_json(
            r#"{"a": ["x.obj", "y/z.ply"], "note": "n"}"#,
            root,
            "a",
            "s",
        )
        .unwrap();
        assert_eq!(
            c.entries().first().map(|e| &e.0),
            Some(&MeshSource::File("/r/x.obj".into()))
        );
        for (json, split) in [
            ("[1]", "a"),
            (r#"{"a": [1]}"#, "a"),
            ("{", "a"),
            (r#"{"a": []}"#, "a"),
        ] {
            let e = Corpus::from_split_json(json, root, split, "s.json").unwrap_err();
            assert!(matches!(e, CorpusError::SplitFile { .. }), "{json}: {e:?}");
            assert!(e.to_string().starts_with("s.json"), "{e}");
        }
        let e = Corpus::from_split_json(r#"{"a": [], "note": "n"}"#, root, "b", "s").unwrap_err();
        assert_eq!(e.to_string(), "s has no split \"b\"; it has: a");
    }

    #[test]
    fn a_split_folder_keeps_the_meshes_under_it() {
        let root = Path::new("/r");
        let json = r#"{"a": ["k/x.obj", "k/y.ply", "kk/z.obj", "w.obj", "m/k/v.obj"]}"#;
        let files = |split: &str| -> Vec<MeshSource> {
            let c = Corpus::from_split_json(json, root, split, "s").unwrap();
            c.entries().iter().map(|e| e.0.clone()).collect()
        };
        let k = vec![
            MeshSource::File("/r/k/x.obj".into()),
            MeshSource::File("/r/k/y.ply".into()),
        ];
        assert_eq!(files("a/k"), k);
        assert_eq!(files("a/k/"), k);
        assert_eq!(files("a").len(), 5);
        let e = Corpus::from_split_json(json, root, "a/q", "s").unwrap_err();
        assert_eq!(
            e.to_string(),
            "s: split \"a\" has no meshes under q/; its folders: k, kk, m"
        );
        let e = Corpus::from_split_json(json, root, "b/k", "s").unwrap_err();
        assert!(matches!(e, CorpusError::UnknownSplit { .. }), "{e:?}");
    }
}
