//! Every mesh file under a directory (native only: wasm32 has no filesystem).

use std::path::{Path, PathBuf};

use super::{Corpus, CorpusError, MeshSource};
use crate::io::MeshFormat;

impl Corpus {
    /// Every mesh file under `dir` (recursively, sorted by path, symbolic links followed)
    /// whose extension is one of `extensions` (case-insensitive, with or without the dot;
    /// empty means off, ply, obj and stl), with equal weights. Files are not read here.
    pub fn from_dir(dir: &Path, extensions: &[&str]) -> Result<Self, CorpusError> {
        let mut wanted = Vec::with_capacity(extensions.len());
        for e in extensions {
            let lower = e.trim_start_matches('.').to_ascii_lowercase();
            if MeshFormat::from_extension(&lower).is_none() {
                return Err(CorpusError::UnknownExtension {
                    extension: (*e).to_owned(),
                });
            }
            wanted.push(lower);
        }
        if wanted.is_empty() {
            wanted = ["off", "ply", "obj", "stl"].map(str::to_owned).to_vec();
        }
        let mut files = Vec::new();
        walk(dir, &wanted, 0, &mut files)?;
        files.sort();
        if files.is_empty() {
            return Err(CorpusError::NoMeshes {
                dir: dir.display().to_string(),
                extensions: wanted,
            });
        }
        Self::new(
            files
                .into_iter()
                .map(|p| (MeshSource::File(p), 1.0))
                .collect(),
        )
    }
}

/// Collects mesh files under `dir` (at most 64 directory levels deep).
fn walk(
    dir: &Path,
    wanted: &[String],
    depth: usize,
    out: &mut Vec<PathBuf>,
) -> Result<(), CorpusError> {
    let io_err = |path: &Path, e: std::io::Error| CorpusError::Io {
        path: path.display().to_string(),
        message: format!("cannot list the directory: {e}"),
    };
    for item in std::fs::read_dir(dir).map_err(|e| io_err(dir, e))? {
        let path = item.map_err(|e| io_err(dir, e))?.path();
        if path.is_dir() {
            if depth < 64 {
                walk(&path, wanted, depth + 1, out)?;
            }
        } else if path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| wanted.iter().any(|w| w.eq_ignore_ascii_case(e)))
        {
            out.push(path);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{data_dir, temp_dir};
    use super::*;

    #[test]
    fn from_dir_filters_by_extension() {
        let models = data_dir().join("meshes/trimesh_models");
        let all = Corpus::from_dir(&models, &[]).unwrap();
        assert_eq!(all.len(), 29);
        let stl = Corpus::from_dir(&models, &[".STL"]).unwrap();
        assert!(stl.len() > 5 && stl.len() < 29, "{}", stl.len());
        for (s, _) in stl.entries() {
            assert!(
                s.name().to_ascii_lowercase().ends_with(".stl"),
                "{}",
                s.name()
            );
        }
        let names: Vec<String> = all.entries().iter().map(|(s, _)| s.name()).collect();
        let mut sorted = names.clone();
        sorted.sort();
        assert_eq!(names, sorted);
        let e = Corpus::from_dir(&models, &["txt"]).unwrap_err();
        assert_eq!(
            e,
            CorpusError::UnknownExtension {
                extension: "txt".to_owned()
            }
        );
        let empty = temp_dir("empty");
        assert!(matches!(
            Corpus::from_dir(&empty, &[]),
            Err(CorpusError::NoMeshes { .. })
        ));
        let _ = std::fs::remove_dir_all(&empty);
    }
}
