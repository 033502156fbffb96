//! Software z-buffer rasterisation of triangle meshes with pinhole intrinsics, surface
//! sampling, point-to-surface distances and visibility masks.
//!
//! [`render_depth`] is the entry point; [`Rasterizer`] keeps its buffers between renders.
//! Depth maps hold camera-frame `z` in the mesh's unit with **0.0 for background** (the
//! convention of [`crate::depth::DepthImage`] and of the BOP toolkit).

pub mod raster;
pub mod sample;
pub mod visibility;

pub use raster::Rasterizer;
pub use sample::{SurfaceDistance, sample_surface, sample_surface_with_faces};
pub use visibility::visible_mask;

use crate::camera::Intrinsics;
use crate::depth::Mask;
use crate::mesh::Mesh;
use crate::transform::RigidTransform;

/// Face id of background pixels in [`Rendering::face`].
pub const NO_FACE: u32 = u32::MAX;

/// A rendered depth map: `depth[v * width + u]` is the camera-frame `z` of the nearest
/// surface through the centre of pixel `(u, v)`, or 0.0 where no surface is.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthMap {
    pub width: usize,
    pub height: usize,
    pub depth: Vec<f32>,
}

impl DepthMap {
    /// Depth at pixel (column `u`, row `v`); 0.0 for background and outside the map.
    pub fn get(&self, u: usize, v: usize) -> f32 {
        if u >= self.width {
            return 0.0;
        }
        self.depth.get(v * self.width + u).copied().unwrap_or(0.0)
    }

    /// Number of pixels with a surface.
    pub fn valid_count(&self) -> usize {
        self.depth.iter().filter(|&&d| d > 0.0).count()
    }

    /// The silhouette: pixels with a surface.
    pub fn to_mask(&self) -> Mask {
        Mask {
            width: self.width,
            height: self.height,
            data: self.depth.iter().map(|&d| d > 0.0).collect(),
        }
    }
}

/// A depth map with, per pixel, the index of the visible triangle ([`NO_FACE`] for background).
#[derive(Clone, Debug, PartialEq)]
pub struct Rendering {
    pub depth: DepthMap,
    pub face: Vec<u32>,
}

/// Rendering options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Near clipping plane (camera-frame `z`, the mesh's unit): surface closer than this is
    /// cut away. Default 1e-3 (1 µm for BOP's millimetres, 1 mm for metres).
    pub near: f32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self { near: 1e-3 }
    }
}

/// Renders the depth of `mesh` seen through `k` in a `width × height` image, the mesh posed
/// by `camera_from_model` (`x_cam = R · x_model + t`), with [`RenderOptions::default`].
pub fn render_depth(
    mesh: &Mesh,
    camera_from_model: &RigidTransform,
    k: &Intrinsics,
    width: usize,
    height: usize,
) -> DepthMap {
    let mut r = Rasterizer::new(width, height);
    r.draw(mesh, camera_from_model, k, &RenderOptions::default());
    r.depth_map()
}

/// [`render_depth`] with options, also returning the visible triangle of every pixel.
pub fn render(
    mesh: &Mesh,
    camera_from_model: &RigidTransform,
    k: &Intrinsics,
    width: usize,
    height: usize,
    options: &RenderOptions,
) -> Rendering {
    let mut r = Rasterizer::new(width, height);
    r.draw(mesh, camera_from_model, k, options);
    r.into_rendering()
}

#[cfg(test)]
mod tests;
