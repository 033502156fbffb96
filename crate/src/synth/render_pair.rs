//! Rendering the target of a training pair: a (normalised) mesh in a random pose in front of a
//! pinhole camera, z-buffered ([`crate::render::Rasterizer`]), passed through a
//! [`SensorConfig`] and back-projected into a camera-frame cloud.
//!
//! Camera defaults (DESIGN.md "Reference settings": 320×320 depth maps, the object ~10–11
//! model units away): the reference code places BOP objects at `t ∈ [-30, 30]² × [1000,
//! 1100]` mm; in units of 100 mm that is `[-0.3, 0.3]² × [10, 11]`, the default placement.
//! `fx = fy = 600` px is the largest focal length for which every model normalised into
//! `[-1, 1]³` (bounding radius ≤ √3) stays inside the image at every default placement:
//! `(0.3 + √3) / (10 − √3) · 600 ≈ 148 < 160` px. A typical normalised object then spans
//! about 100–170 of the 320 pixels, and a pixel covers ~0.017 units at depth 10, about half
//! the default voxel (0.035), so voxelisation, not the image, sets the target density.

use glam::Vec3;
use rand::Rng;

use super::pose::TranslationRange;
use super::sensor::SensorConfig;
use crate::camera::Intrinsics;
use crate::cloud::PointCloud;
use crate::mesh::Mesh;
use crate::render::{DepthMap, NO_FACE, Rasterizer, RenderOptions};
use crate::transform::RigidTransform;

/// The virtual camera and where objects are placed in front of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraConfig {
    /// Image size in pixels. Default 320 × 320 (the reference's depth maps).
    pub width: usize,
    pub height: usize,
    /// Focal lengths in pixels. Default 600 (see the module docs).
    pub fx: f32,
    pub fy: f32,
    /// Principal point in pixels. Default 159.5, the image centre (pixel centres are integers).
    pub cx: f32,
    pub cy: f32,
    /// Near clipping plane (scene units). Default 0.1.
    pub near: f32,
    /// Object translations `camera_from_model.t`, per axis (scene units). Default
    /// `[-0.3, 0.3] × [-0.3, 0.3] × [10, 11]`.
    pub placement: TranslationRange,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            width: 320,
            height: 320,
            fx: 600.0,
            fy: 600.0,
            cx: 159.5,
            cy: 159.5,
            near: 0.1,
            placement: TranslationRange {
                lo: Vec3::new(-0.3, -0.3, 10.0),
                hi: Vec3::new(0.3, 0.3, 11.0),
            },
        }
    }
}

impl CameraConfig {
    /// The pinhole intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics::new(self.fx, self.fy, self.cx, self.cy)
    }
}

/// One simulated capture.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderedView {
    /// The depth map after the sensor model (camera-frame `z`, 0 = no reading).
    pub depth: DepthMap,
    /// The back-projected readings, camera frame, row-major pixel order, with the unit normal
    /// of the visible triangle turned toward the camera.
    pub cloud: PointCloud,
    /// The pixel `(u, v)` of every point.
    pub pixels: Vec<(u32, u32)>,
    /// Pixels that saw the surface before the sensor model dropped any.
    pub silhouette_pixels: usize,
    /// Whether the silhouette reaches the image border (the object may be cut off).
    pub touches_border: bool,
}

/// Renders views with one reusable z-buffer (no allocation of the buffer per view).
#[derive(Clone, Debug)]
pub struct ViewRenderer {
    camera: CameraConfig,
    raster: Rasterizer,
    normals: Vec<Vec3>,
}

impl ViewRenderer {
    pub fn new(camera: CameraConfig) -> Self {
        Self {
            camera,
            raster: Rasterizer::new(camera.width, camera.height),
            normals: Vec::new(),
        }
    }

    pub fn camera(&self) -> &CameraConfig {
        &self.camera
    }

    /// Renders `mesh` posed by `camera_from_model`, applies `sensor` (drawing its noise from
    /// `rng`) and back-projects the readings.
    pub fn render(
        &mut self,
        mesh: &Mesh,
        camera_from_model: &RigidTransform,
        sensor: &SensorConfig,
        rng: &mut impl Rng,
    ) -> RenderedView {
        let k = self.camera.intrinsics();
        let (w, h) = (self.camera.width, self.camera.height);
        self.raster.clear();
        self.raster.draw(
            mesh,
            camera_from_model,
            &k,
            &RenderOptions {
                near: self.camera.near,
            },
        );
        let mut depth = self.raster.depth_map();
        let face = self.raster.face_ids();
        self.normals.clear();
        self.normals.extend(mesh.triangles.iter().map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices.get(i as usize).copied().unwrap_or(Vec3::ZERO));
            camera_from_model
                .apply_vector((b - a).cross(c - a))
                .normalize_or_zero()
        }));
        let silhouette_pixels = depth.valid_count();
        let touches_border = (0..w)
            .any(|u| depth.get(u, 0) > 0.0 || depth.get(u, h.saturating_sub(1)) > 0.0)
            || (0..h).any(|v| depth.get(0, v) > 0.0 || depth.get(w.saturating_sub(1), v) > 0.0);
        if sensor.is_active() {
            let keep = sensor.keep_mask(&depth.depth, w, face, &self.normals, &k);
            sensor.corrupt(&mut depth.depth, &keep, rng);
        }
        let mut points = Vec::with_capacity(depth.valid_count());
        let mut normals = Vec::with_capacity(points.capacity());
        let mut pixels = Vec::with_capacity(points.capacity());
        let covered = depth
            .depth
            .iter()
            .zip(face)
            .map(|(&z, &f)| if f == NO_FACE { 0.0 } else { z });
        for (pixel, p) in crate::depth::backproject(w, covered, &k) {
            let f = face[pixel.index];
            let n = self.normals.get(f as usize).copied().unwrap_or(Vec3::ZERO);
            points.push(p);
            normals.push(if n.dot(p) > 0.0 { -n } else { n });
            pixels.push((pixel.u, pixel.v));
        }
        let cloud = PointCloud {
            points,
            normals: Some(normals),
        };
        RenderedView {
            depth,
            cloud,
            pixels,
            silhouette_pixels,
            touches_border,
        }
    }
}
