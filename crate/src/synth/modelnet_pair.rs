//! The ModelNet40 protocol of the paper's Tables 1–4 (DCP `data.py`, PRNet partial crops):
//! a point set normalised into `[-1, 1]³` (guideline 1), 1024 of its points as the source,
//! the same points moved by a random pose as the target, optional independent Gaussian jitter,
//! and on each side independently the 768 points nearest to a random far viewpoint (PRNet's
//! partial-to-partial crop, [`crate::prep::partial_crop_knn`]); both are shuffled. The target
//! is not re-centred: the pose is the drawn `(R, t)`, `t ∈ [-0.5, 0.5]³`, as in DCP/PRNet.

use rand::{Rng, RngCore, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::assign::{MATCH_THRESHOLD, ground_truth_assignment};
use super::modelnet::{ModelNetIndex, Split, read_points_file};
use super::pair_source::PairSource;
use super::pose::{PoseSampler, RotationRange, TranslationRange};
use super::sensor::standard_normal;
use super::training_pair::TrainingPair;
use super::{Batch, SynthError, check};
use crate::cloud::PointCloud;
use crate::prep::{
    Normalisation, PairNormalisation, normalise_model, partial_crop_knn, random_subsample,
};

/// Settings of [`ModelNetGenerator`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelNetConfig {
    /// Rotations. Default [`RotationRange::Full`] (the paper's headline table);
    /// [`RotationRange::ModelNet45`] for DCP's `[0°, 45°]` range.
    pub rotation: RotationRange,
    /// Translations. Default `[-0.5, 0.5]³` (DCP).
    pub translation: TranslationRange,
    /// Points drawn from each shape (without replacement). Default 1024 (DCP's `num_points`;
    /// DCP takes the first 1024 of its 2048 pre-shuffled points, this draws 1024 of 10000).
    pub num_points: usize,
    /// Points kept by each partial crop; `None` for full-to-full pairs. Default `Some(768)`.
    pub num_partial: Option<usize>,
    /// Per-coordinate jitter `clip(σ·N(0,1), ±jitter_clip)` added independently to both clouds.
    /// Default 0 (off); DCP's `gaussian_noise` uses σ = 0.01, clip 0.05.
    pub jitter_sigma: f32,
    pub jitter_clip: f32,
    /// Match distance of the labels. Default 0.05.
    pub match_threshold: f32,
    /// Seed (PCG64-MCG). Default 0.
    pub seed: u64,
}

impl Default for ModelNetConfig {
    fn default() -> Self {
        Self {
            rotation: RotationRange::Full,
            translation: TranslationRange::MODELNET,
            num_points: 1024,
            num_partial: Some(768),
            jitter_sigma: 0.0,
            jitter_clip: 0.05,
            match_threshold: MATCH_THRESHOLD,
            seed: 0,
        }
    }
}

/// ModelNet pairs from a list of point sets (normalised when added).
#[derive(Clone, Debug)]
pub struct ModelNetGenerator {
    /// `(class index, normalised points)` per shape.
    pub shapes: Vec<(usize, PointCloud)>,
    pub config: ModelNetConfig,
    pub rng: Pcg64Mcg,
}

impl ModelNetGenerator {
    /// A generator over `(class index, points)` shapes in any unit (normalised here).
    pub fn new(
        shapes: Vec<(usize, PointCloud)>,
        config: ModelNetConfig,
    ) -> Result<Self, SynthError> {
        check(!shapes.is_empty(), "shapes", "is empty")?;
        check(
            config.num_points > 0 && config.num_partial != Some(0),
            "num_points/num_partial",
            "must be positive",
        )?;
        check(
            config.match_threshold > 0.0,
            "match_threshold",
            "must be positive",
        )?;
        let mut normalised = Vec::with_capacity(shapes.len());
        for (class, cloud) in shapes {
            let n = normalise_model(&cloud.points)?;
            normalised.push((class, n.apply(&cloud)));
        }
        Ok(Self {
            shapes: normalised,
            config,
            rng: Pcg64Mcg::seed_from_u64(config.seed),
        })
    }

    /// Loads the shapes of the unseen-category protocol for `split` from a
    /// `modelnet40_normal_resampled` directory (see [`super::modelnet`]).
    pub fn open_unseen(
        root: &std::path::Path,
        split: Split,
        config: ModelNetConfig,
    ) -> Result<Self, SynthError> {
        let index = ModelNetIndex::open(root)?;
        let mut shapes = Vec::new();
        for s in index.unseen(split) {
            shapes.push((
                s.class_index,
                read_points_file(&root.join(s.relative_path()))?,
            ));
        }
        Self::new(shapes, config)
    }

    /// The next pair, from a uniformly drawn shape.
    pub fn next_pair(&mut self) -> Result<TrainingPair, SynthError> {
        let i = self.rng.random_range(0..self.shapes.len() as u64) as usize;
        pair_of(&self.shapes, &self.config, i, &mut self.rng)
    }

    /// Pair number `item` of a fixed evaluation set: shape `item mod len`, with a random stream
    /// seeded by `(config.seed, item)` only (DCP seeds its test pairs with the item).
    pub fn pair_at(&self, item: usize) -> Result<TrainingPair, SynthError> {
        let seed = self.config.seed ^ (item as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        pair_of(
            &self.shapes,
            &self.config,
            item % self.shapes.len().max(1),
            &mut Pcg64Mcg::seed_from_u64(seed),
        )
    }

    /// `b` pairs as a [`Batch`].
    pub fn next_batch(&mut self, b: usize) -> Result<Batch, SynthError> {
        PairSource::next_batch(self, b)
    }
}

impl PairSource for ModelNetGenerator {
    fn next_pair(&mut self) -> Result<TrainingPair, SynthError> {
        ModelNetGenerator::next_pair(self)
    }
}

/// One pair of shape `shape` drawn with `rng`.
fn pair_of(
    shapes: &[(usize, PointCloud)],
    cfg: &ModelNetConfig,
    shape: usize,
    rng: &mut Pcg64Mcg,
) -> Result<TrainingPair, SynthError> {
    let (_, cloud) = shapes.get(shape).ok_or(SynthError::NoSuchItem {
        what: "shape",
        index: shape,
        len: shapes.len(),
    })?;
    let source = random_subsample(cloud, cfg.num_points, rng.next_u64());
    let pose = PoseSampler {
        rotation: cfg.rotation,
        translation: cfg.translation,
    }
    .sample(rng);
    let mut target = source.transformed(&pose);
    let mut source = source;
    if cfg.jitter_sigma > 0.0 {
        jitter(&mut source, cfg.jitter_sigma, cfg.jitter_clip, rng);
        jitter(&mut target, cfg.jitter_sigma, cfg.jitter_clip, rng);
    }
    let before = source.len();
    if let Some(k) = cfg.num_partial {
        source = partial_crop_knn(&source, k, rng.next_u64())?;
        target = partial_crop_knn(&target, k, rng.next_u64())?;
    }
    let source = random_subsample(&source, source.len(), rng.next_u64());
    let target = random_subsample(&target, target.len(), rng.next_u64());
    let assignment =
        ground_truth_assignment(&source.points, &target.points, &pose, cfg.match_threshold)?;
    let identity = Normalisation {
        centre: glam::Vec3::ZERO,
        scale: 1.0,
    };
    Ok(TrainingPair {
        target_voxels: target.len(),
        source,
        target,
        target_from_source: pose,
        assignment,
        normalisation: PairNormalisation::from_parts(identity, glam::Vec3::ZERO),
        camera_from_model: pose,
        source_voxels: before,
        voxel_size: 0.0,
        viewpoint: crate::camera::Viewpoint::Unknown,
        depth: None,
    })
}

fn jitter(cloud: &mut PointCloud, sigma: f32, clip: f32, rng: &mut Pcg64Mcg) {
    for p in &mut cloud.points {
        for c in [&mut p.x, &mut p.y, &mut p.z] {
            *c += (sigma * standard_normal(rng)).clamp(-clip, clip);
        }
    }
}
