//! The model's hash table: every ordered pair of sampled model points, keyed by its
//! quantised feature, with the reference point and the pair's angle about the reference
//! normal. Built once per model and reused for every scene.

use std::collections::HashMap;

use glam::Vec3;

use super::feature::{LocalFrame, Quantizer, pair_feature};
use super::{PpfError, PpfModelOptions};
use crate::cloud::PointCloud;
use crate::cloud::model_diameter;
use crate::knn::KdIndex;
use crate::prep::voxel_downsample;

/// One model pair: the reference point (index into [`PpfModel::sampled`]) and the angle of
/// the second point about the reference normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Entry {
    pub reference: u32,
    pub angle: f32,
}

/// A model prepared for PPF voting (see [`super`]).
pub struct PpfModel {
    /// The settings it was built with.
    pub options: PpfModelOptions,
    /// The model's diameter, in its unit.
    pub diameter: f32,
    /// The voting points: the model downsampled at `sampling × diameter`, with normals.
    pub sampled: PointCloud,
    /// The model as given (with normals): the points hypotheses are refined and scored with.
    pub dense: PointCloud,
    pub(super) quantizer: Quantizer,
    pub(super) frames: Vec<LocalFrame>,
    pub(super) entries: Vec<Entry>,
    /// Key → range in `entries`.
    pub(super) ranges: HashMap<u32, (u32, u32)>,
    /// k-d tree over `dense.points` (model frame), for scoring.
    pub(super) dense_index: KdIndex,
}

impl std::fmt::Debug for PpfModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PpfModel")
            .field("diameter", &self.diameter)
            .field("sampled", &self.sampled.len())
            .field("pairs", &self.entries.len())
            .field("bins", &self.ranges.len())
            .finish()
    }
}

impl PpfModel {
    /// Builds the table of `model` (which must carry outward normals, as surface samples
    /// of a mesh do).
    pub fn build(model: &PointCloud, options: &PpfModelOptions) -> Result<Self, PpfError> {
        options.validate()?;
        let normals = model.normals.as_ref().ok_or(PpfError::NoNormals("model"))?;
        if model.len() < 3 {
            return Err(PpfError::TooFewPoints {
                what: "model",
                count: model.len(),
            });
        }
        crate::prep::check_finite(&model.points).map_err(|_| PpfError::NonFinite("model"))?;
        if normals.iter().any(|n| !n.is_finite()) {
            return Err(PpfError::NonFinite("model normals"));
        }
        let diameter = model_diameter(&model.points);
        if !(diameter > 0.0) {
            return Err(PpfError::Degenerate("model has zero extent"));
        }
        let step = options.sampling * diameter;
        let mut sampled =
            voxel_downsample(model, step).map_err(|_| PpfError::NonFinite("model"))?;
        if sampled.len() > options.max_model_points {
            let stride = sampled.len().div_ceil(options.max_model_points);
            let keep: Vec<usize> = (0..sampled.len()).step_by(stride).collect();
            sampled = sampled.select(&keep);
        }
        let sn: Vec<Vec3> = sampled
            .normals
            .as_ref()
            .map(|n| n.iter().map(|v| v.normalize_or(Vec3::X)).collect())
            .unwrap_or_default();
        sampled.normals = Some(sn.clone());
        let quantizer = Quantizer {
            distance_step: options.distance_step * diameter,
            angle_step: std::f32::consts::TAU / options.angle_bins as f32,
        };
        let frames: Vec<LocalFrame> = sampled
            .points
            .iter()
            .zip(&sn)
            .map(|(&p, &n)| LocalFrame::new(p, n))
            .collect();
        let n = sampled.len();
        let mut keyed: Vec<(u32, Entry)> = Vec::with_capacity(n * n.saturating_sub(1));
        for (r, frame) in frames.iter().enumerate() {
            let (pr, nr) = (sampled.points[r], sn[r]);
            for (i, (&pi, &ni)) in sampled.points.iter().zip(&sn).enumerate() {
                if i == r {
                    continue;
                }
                let Some(f) = pair_feature(pr, nr, pi, ni) else {
                    continue;
                };
                let entry = Entry {
                    reference: r as u32,
                    angle: frame.angle_of(pi),
                };
                keyed.push((quantizer.key(&f), entry));
            }
        }
        keyed.sort_by_key(|e| e.0);
        let mut ranges = HashMap::new();
        let mut start = 0usize;
        for group in keyed.chunk_by(|a, b| a.0 == b.0) {
            ranges.insert(group[0].0, (start as u32, (start + group.len()) as u32));
            start += group.len();
        }
        let entries = keyed.into_iter().map(|e| e.1).collect();
        let dense_index =
            KdIndex::build(&model.points).map_err(|_| PpfError::NonFinite("model"))?;
        Ok(Self {
            options: *options,
            diameter,
            sampled,
            dense: model.clone(),
            quantizer,
            frames,
            entries,
            ranges,
            dense_index,
        })
    }

    /// The model pairs in the bin of `key`.
    pub(super) fn bin(&self, key: u32) -> &[Entry] {
        match self.ranges.get(&key) {
            Some(&(a, b)) => &self.entries[a as usize..b as usize],
            None => &[],
        }
    }

    /// Pairs in the table.
    pub fn pairs(&self) -> usize {
        self.entries.len()
    }
}
