//! Rendered-depth training pairs (the paper's synthetic training data, DESIGN.md "Data flow"):
//! a mesh from a corpus is normalised into `[-1, 1]³` (guideline 1), sampled on its surface
//! (the source), posed at random in front of the camera and rendered (the target); both clouds
//! are voxelised with one voxel size and drawn to fixed sizes (guideline 5), and the labels
//! come from the true pose.

use rand::{RngCore, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::assign::{MATCH_THRESHOLD, ground_truth_assignment};
use super::corpus::Corpus;
use super::occlusion::OcclusionConfig;
use super::pair_source::PairSource;
use super::pose::{PoseSampler, RotationRange};
use super::render_pair::{CameraConfig, RenderedView, ViewRenderer};
use super::sensor::SensorConfig;
use super::source::MeshProvider;
use super::training_pair::{FixedSizes, TrainingPair, prepare_fixed};
use super::visible::{SourceVisibility, connected_pieces, visible_from_around};
use super::{Batch, SynthError, check};
use crate::mesh::Mesh;
use crate::prep::{Normalisation, PairNormalisation, PrepAblation, normalise_mesh};
use crate::render::sample_surface;

/// Image size of the visibility renders of [`SourceVisibility`] (pixels a side).
const VISIBILITY_RESOLUTION: usize = 128;

/// Settings of [`PairGenerator`]; defaults are the reference settings (DESIGN.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairConfig {
    /// Camera, image size and object placement (see [`CameraConfig`]).
    pub camera: CameraConfig,
    /// Sensor model of the target. Default: none (clean render, as the reference).
    pub sensor: SensorConfig,
    /// Occluders cut into the target ([`super::occlusion`]). Default: none (the reference).
    pub occlusion: OcclusionConfig,
    /// Rotations of the object. Default [`RotationRange::Full`], the reference's Euler box
    /// (x, z in ±180°, y in ±90°); [`RotationRange::UniformSo3`] for Haar-uniform poses.
    pub rotation: RotationRange,
    /// Area-weighted surface samples of the model before voxelisation. Default 4096.
    pub surface_samples: usize,
    /// Which samples the source keeps. Default [`SourceVisibility::Auto`] with 12 views: meshes
    /// of several pieces lose the samples on their inner faces ([`super::visible`]).
    pub source_visibility: SourceVisibility,
    /// One voxel edge for both clouds, normalised units. Default `0.05 · √2/2 ≈ 0.0354`.
    pub voxel_size: f32,
    /// Source points per pair. Default 1024.
    pub num_source: usize,
    /// Target points per pair. Default 768.
    pub num_target: usize,
    /// Match distance of the labels, normalised units. Default 0.05 (the reference's `--th`).
    pub match_threshold: f32,
    /// A view is used only when it back-projects at least this many points. Default 384 (half
    /// the target; shorter targets are padded by resampling, as the reference does).
    pub min_target_points: usize,
    /// Reject views whose silhouette touches the image border. Default true.
    pub reject_clipped: bool,
    /// Poses tried per mesh before giving it up. Default 10.
    pub max_attempts: usize,
    /// Meshes tried per pair (each with `max_attempts` poses) before
    /// [`SynthError::NoUsableView`]; a degenerate mesh also counts as one. Default 5.
    pub max_meshes: usize,
    /// Keep the depth map in [`TrainingPair::depth`]. Default false.
    pub keep_depth: bool,
    /// Seed of the generator (PCG64-MCG; the same pairs on every platform). Default 0.
    pub seed: u64,
    /// Guidelines 1 and 5 as switches, for training the paper's Table 4 rows without them
    /// (default both on). Without the shared scale the target is scaled by its own extent —
    /// the network sees two clouds in different units — while the labels and
    /// [`TrainingPair::target_from_source`] stay in the shared unit (the true
    /// correspondences); without voxels both clouds are drawn from their raw points.
    pub ablation: PrepAblation,
}

impl Default for PairConfig {
    fn default() -> Self {
        Self {
            camera: CameraConfig::default(),
            sensor: SensorConfig::default(),
            occlusion: OcclusionConfig::default(),
            rotation: RotationRange::Full,
            surface_samples: 4096,
            source_visibility: SourceVisibility::default(),
            voxel_size: 0.05 * std::f32::consts::FRAC_1_SQRT_2,
            num_source: 1024,
            num_target: 768,
            match_threshold: MATCH_THRESHOLD,
            min_target_points: 384,
            reject_clipped: true,
            max_attempts: 10,
            max_meshes: 5,
            keep_depth: false,
            seed: 0,
            ablation: PrepAblation::default(),
        }
    }
}

impl PairConfig {
    /// Checks the sizes and thresholds.
    pub fn validate(&self) -> Result<(), SynthError> {
        let c = &self.camera;
        check(
            c.width > 0 && c.height > 0,
            "camera.width/height",
            "must be positive",
        )?;
        check(
            c.fx > 0.0 && c.fy > 0.0 && c.fx.is_finite() && c.fy.is_finite(),
            "camera.fx/fy",
            "must be finite and positive",
        )?;
        check(
            c.placement.lo.z > c.near,
            "camera.placement",
            "must put objects beyond the near plane",
        )?;
        check(
            self.surface_samples > 0,
            "surface_samples",
            "must be positive",
        )?;
        check(
            self.num_source > 0 && self.num_target > 0,
            "num_source/num_target",
            "must be positive",
        )?;
        check(
            self.voxel_size.is_finite() && self.voxel_size > 0.0,
            "voxel_size",
            "must be finite and positive",
        )?;
        check(
            self.match_threshold > 0.0,
            "match_threshold",
            "must be positive",
        )?;
        self.occlusion.validate()?;
        check(
            self.max_attempts > 0 && self.max_meshes > 0,
            "max_attempts/max_meshes",
            "must be at least 1",
        )
    }
}

/// Makes rendered-depth training pairs from a mesh source; deterministic for `config.seed`.
#[derive(Clone, Debug)]
pub struct PairGenerator<S = Corpus> {
    pub corpus: S,
    pub config: PairConfig,
    pub rng: Pcg64Mcg,
    renderer: ViewRenderer,
}

impl<S: MeshProvider> PairGenerator<S> {
    /// A generator over `corpus`, seeded with `config.seed`.
    pub fn new(corpus: S, config: PairConfig) -> Result<Self, SynthError> {
        config.validate()?;
        let rng = Pcg64Mcg::seed_from_u64(config.seed);
        Ok(Self {
            corpus,
            config,
            rng,
            renderer: ViewRenderer::new(config.camera),
        })
    }

    /// The next pair: draws a mesh and tries up to `max_attempts` poses until a view is usable;
    /// a mesh without a usable view (too thin, too small) or without surface is replaced by a
    /// new draw, up to `max_meshes` meshes.
    pub fn next_pair(&mut self) -> Result<TrainingPair, SynthError> {
        let mut last = SynthError::Config {
            field: "max_meshes",
            reason: "must be at least 1".into(),
        };
        for _ in 0..self.config.max_meshes {
            let mesh = self.corpus.draw_mesh(&mut self.rng)?;
            match self.pair_from_mesh(&mesh) {
                Err(e @ (SynthError::NoUsableView { .. } | SynthError::DegenerateMesh(_))) => {
                    last = e
                }
                other => return other,
            }
        }
        Err(last)
    }

    /// `b` pairs as a [`Batch`].
    pub fn next_batch(&mut self, b: usize) -> Result<Batch, SynthError> {
        PairSource::next_batch(self, b)
    }

    /// A pair of the given mesh (any unit; normalised here), using this generator's random stream.
    pub fn pair_from_mesh(&mut self, mesh: &Mesh) -> Result<TrainingPair, SynthError> {
        let cfg = self.config;
        cfg.validate()?;
        if *self.renderer.camera() != cfg.camera {
            self.renderer = ViewRenderer::new(cfg.camera); // `config` is public: follow it
        }
        let norm = normalise_mesh(mesh).map_err(|e| SynthError::DegenerateMesh(e.to_string()))?;
        let vertices = mesh.vertices.iter().map(|&p| norm.apply_point(p)).collect();
        let model = Mesh {
            vertices,
            triangles: mesh.triangles.clone(),
            vertex_normals: None,
        };
        let mut source = sample_surface(&model, cfg.surface_samples, self.rng.next_u64());
        let views = match cfg.source_visibility {
            SourceVisibility::All => 0,
            SourceVisibility::Visible { views } => views,
            SourceVisibility::Auto { views } if connected_pieces(&model) > 1 => views,
            SourceVisibility::Auto { .. } => 0,
        };
        if views > 0 {
            let seen = visible_from_around(&model, &source.points, views, VISIBILITY_RESOLUTION);
            let keep: Vec<usize> = (0..seen.len())
                .filter(|&i| seen.get(i) == Some(&true))
                .collect();
            source = source.select(&keep);
        }
        if source.is_empty() {
            return Err(SynthError::DegenerateMesh(
                "no (visible) surface area".into(),
            ));
        }
        let poses = PoseSampler {
            rotation: cfg.rotation,
            translation: cfg.camera.placement,
        };
        let (mut best, mut clipped) = (0, false);
        let mut found: Option<(RenderedView, _)> = None;
        for _ in 0..cfg.max_attempts {
            let pose = poses.sample(&mut self.rng);
            let mut view = self
                .renderer
                .render(&model, &pose, &cfg.sensor, &mut self.rng);
            cfg.occlusion.apply(&mut view, &mut self.rng);
            let cut = cfg.reject_clipped && view.touches_border;
            clipped |= cut;
            best = best.max(view.cloud.len());
            if !cut && view.cloud.len() >= cfg.min_target_points.max(1) {
                found = Some((view, pose));
                break;
            }
        }
        let Some((view, camera_from_model)) = found else {
            let e = SynthError::NoUsableView {
                attempts: cfg.max_attempts,
                best_points: best,
                needed: cfg.min_target_points,
                clipped,
            };
            return Err(e);
        };
        // The mesh is normalised already: the model's normalisation is the identity, the
        // target is centred on its mean with the model's scale (DESIGN.md, guideline 1).
        let centre = view.cloud.centroid().unwrap_or_default();
        let prep = PairNormalisation::from_parts(
            Normalisation {
                centre: glam::Vec3::ZERO,
                scale: 1.0,
            },
            centre,
        );
        let sizes = FixedSizes {
            voxel_size: cfg.voxel_size,
            num_source: cfg.num_source,
            num_target: cfg.num_target,
        };
        let seeds = (self.rng.next_u64(), self.rng.next_u64());
        // Guideline 1 off: the target into [-1, 1] by its own extent before the voxels, as
        // `PairNormalisation::each_own_scale` prepares it at inference (`--no-shared-scale`).
        let input = if cfg.ablation.shared_scale {
            prep
        } else {
            prep.with_own_target_scale(&view.cloud.points)?
        };
        let fixed = prepare_fixed(
            &source,
            &view.cloud,
            &input,
            sizes,
            seeds,
            cfg.ablation.voxelise,
        )?;
        let target_from_source = prep.to_normalised(&camera_from_model);
        // Labels from the true correspondences, in the shared unit (both units are centred
        // on the view's centroid: they differ by the ratio of the scales).
        let to_shared = prep.target().scale / input.target().scale;
        let shared_target: Vec<glam::Vec3> =
            fixed.target.points.iter().map(|&p| p * to_shared).collect();
        let assignment = ground_truth_assignment(
            &fixed.source.points,
            &shared_target,
            &target_from_source,
            cfg.match_threshold,
        )?;
        let viewpoint = input.target().apply_point(glam::Vec3::ZERO);
        Ok(TrainingPair {
            source: fixed.source,
            target: fixed.target,
            target_from_source,
            assignment,
            normalisation: prep,
            camera_from_model,
            source_voxels: fixed.source_voxels,
            target_voxels: fixed.target_voxels,
            voxel_size: fixed.voxel_size,
            viewpoint: crate::camera::Viewpoint::At(viewpoint),
            depth: cfg.keep_depth.then_some(view.depth),
        })
    }
}

impl<S: MeshProvider> PairSource for PairGenerator<S> {
    fn next_pair(&mut self) -> Result<TrainingPair, SynthError> {
        PairGenerator::next_pair(self)
    }
}

#[cfg(test)]
mod tests;
