//! ModelNet40 point sets (`modelnet40_normal_resampled`: `<class>/<class>_NNNN.txt`, one point
//! `x,y,z,nx,ny,nz` per line) and the split files: the class list
//! (`modelnet40_shape_names.txt`, one class per line, in label order) and the official
//! train/test split (`<shape> train|test` per line, `#` comments; `subset_split_derived.txt`
//! in `../shared/data/modelnet40_normal_resampled_subset`).
//!
//! The unseen-category protocol (DCP `data.py`, `unseen=True`; the paper's Tables 1–4) trains on
//! the train split of the first 20 classes (labels `< 20`) and tests on the test split of the
//! last 20. Parsing works on bytes (wasm) and on files (native); errors name file and line.

use std::path::Path;

use glam::Vec3;

use crate::cloud::PointCloud;

/// A malformed or unreadable ModelNet file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelNetError {
    #[error("{file}:{line}: {message}")]
    Parse {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{file}: {message}")]
    Io { file: String, message: String },
    #[error("{file}: no points")]
    Empty { file: String },
    #[error("{file}:{line}: shape {shape:?} belongs to no class of the class list")]
    UnknownClass {
        file: String,
        line: usize,
        shape: String,
    },
}

/// The official split a shape belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Split {
    Train,
    Test,
}

/// One shape of the split file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelNetShape {
    /// E.g. `airplane_0126`.
    pub name: String,
    /// E.g. `airplane`.
    pub class: String,
    /// Position of the class in the class list (0–39).
    pub class_index: usize,
    pub split: Split,
}

impl ModelNetShape {
    /// `<class>/<name>.txt`, relative to the dataset root.
    pub fn relative_path(&self) -> String {
        format!("{}/{}.txt", self.class, self.name)
    }

    /// Whether the unseen-category protocol uses this shape in `split`: train shapes of the
    /// first 20 classes, test shapes of the last 20.
    pub fn in_unseen_protocol(&self, split: Split) -> bool {
        self.split == split && (self.class_index < 20) == (split == Split::Train)
    }
}

fn text<'a>(bytes: &'a [u8], file: &str) -> Result<&'a str, ModelNetError> {
    std::str::from_utf8(bytes).map_err(|e| ModelNetError::Parse {
        file: file.to_owned(),
        line: bytes
            .get(..e.valid_up_to())
            .unwrap_or(bytes)
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1,
        message: "not UTF-8 text".to_owned(),
    })
}

/// Parses a point-set file: every non-empty line `x,y,z` or `x,y,z,nx,ny,nz` (all lines
/// alike; commas and/or spaces separate). Six columns give a cloud with normals.
pub fn parse_points(bytes: &[u8], file: &str) -> Result<PointCloud, ModelNetError> {
    let text = text(bytes, file)?;
    let err = |line: usize, message: String| ModelNetError::Parse {
        file: file.to_owned(),
        line,
        message,
    };
    let (mut points, mut normals) = (Vec::new(), Vec::new());
    let mut columns = None;
    let mut values = [0.0f32; 6];
    for (i, line) in text.lines().enumerate() {
        let mut n = 0;
        for field in line.split([',', ' ', '\t']).filter(|f| !f.is_empty()) {
            let v: f32 = field
                .parse()
                .map_err(|_| err(i + 1, format!("{field:?} is not a number")))?;
            if !v.is_finite() {
                return Err(err(i + 1, format!("{field:?} is not finite")));
            }
            *values
                .get_mut(n)
                .ok_or_else(|| err(i + 1, "more than 6 values".to_owned()))? = v;
            n += 1;
        }
        if n == 0 {
            continue;
        }
        match columns {
            None if n == 3 || n == 6 => columns = Some(n),
            None => return Err(err(i + 1, format!("{n} values, expected 3 or 6"))),
            Some(c) if c != n => {
                return Err(err(i + 1, format!("{n} values, the lines before have {c}")));
            }
            Some(_) => {}
        }
        points.push(Vec3::new(values[0], values[1], values[2]));
        if n == 6 {
            normals.push(Vec3::new(values[3], values[4], values[5]));
        }
    }
    if points.is_empty() {
        return Err(ModelNetError::Empty {
            file: file.to_owned(),
        });
    }
    let normals = (normals.len() == points.len()).then_some(normals);
    Ok(PointCloud { points, normals })
}

/// Reads and parses a point-set file ([`parse_points`]).
pub fn read_points_file(path: &Path) -> Result<PointCloud, ModelNetError> {
    parse_points(&read(path)?, &path.display().to_string())
}

fn read(path: &Path) -> Result<Vec<u8>, ModelNetError> {
    std::fs::read(path).map_err(|e| ModelNetError::Io {
        file: path.display().to_string(),
        message: e.to_string(),
    })
}

/// The class list and the shapes of a split file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelNetIndex {
    pub classes: Vec<String>,
    pub shapes: Vec<ModelNetShape>,
}

impl ModelNetIndex {
    /// From the bytes of the class list and the split file (names for error messages).
    pub fn from_bytes(
        class_list: (&[u8], &str),
        split: (&[u8], &str),
    ) -> Result<Self, ModelNetError> {
        let classes: Vec<String> = text(class_list.0, class_list.1)?
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .map(str::to_owned)
            .collect();
        let file = split.1;
        let mut shapes = Vec::new();
        for (i, line) in text(split.0, file)?.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let err = |message: String| ModelNetError::Parse {
                file: file.to_owned(),
                line: i + 1,
                message,
            };
            let mut fields = line.split_whitespace();
            let (Some(name), Some(which), None) = (fields.next(), fields.next(), fields.next())
            else {
                return Err(err(format!("{line:?} is not `<shape> train|test`")));
            };
            let split = match which {
                "train" => Split::Train,
                "test" => Split::Test,
                other => return Err(err(format!("split {other:?} is neither train nor test"))),
            };
            let class = name.rsplit_once('_').map(|(c, _)| c).unwrap_or("");
            let Some(class_index) = classes.iter().position(|c| c == class) else {
                return Err(ModelNetError::UnknownClass {
                    file: file.to_owned(),
                    line: i + 1,
                    shape: name.to_owned(),
                });
            };
            shapes.push(ModelNetShape {
                name: name.to_owned(),
                class: class.to_owned(),
                class_index,
                split,
            });
        }
        Ok(Self { classes, shapes })
    }

    /// Reads `modelnet40_shape_names.txt` and `subset_split_derived.txt` under `root`.
    pub fn open(root: &Path) -> Result<Self, ModelNetError> {
        let (c, s) = (
            root.join("modelnet40_shape_names.txt"),
            root.join("subset_split_derived.txt"),
        );
        let (cb, sb) = (read(&c)?, read(&s)?);
        Self::from_bytes(
            (&cb, &c.display().to_string()),
            (&sb, &s.display().to_string()),
        )
    }

    /// The shapes of the unseen-category protocol for `split` ([`ModelNetShape::in_unseen_protocol`]).
    pub fn unseen(&self, split: Split) -> impl Iterator<Item = &ModelNetShape> {
        self.shapes
            .iter()
            .filter(move |s| s.in_unseen_protocol(split))
    }
}

#[cfg(test)]
mod tests;
