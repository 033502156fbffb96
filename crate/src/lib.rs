//! # realreg
//!
//! 3D object registration on real depth data: given an object's CAD mesh and a depth
//! capture, estimate the rigid pose `camera_from_model` of the object in the camera frame.
//! This crate is the Rust core (native and WebAssembly) of the system described in
//! *"What Stops Learning-based 3D Registration from Working in the Real World?"*
//! (Dang et al., arXiv 2111.10399).
//!
//! Conventions: `x_cam = R · x_model + t` (`camera_from_model`); OpenCV pinhole camera
//! (+Z forward, +Y down), `K` row-major; the library is unit-agnostic, but model and
//! observation must share a unit (BOP: millimetres).
//!
//! Module map:
//! - [`cloud`], [`mesh`], [`transform`], [`kabsch`], [`knn`]: the geometry core;
//! - [`camera`], [`depth`]: pinhole intrinsics, depth images and back-projection;
//! - [`prep`]: guidelines 1 and 5 of the paper (normalisation, voxel downsampling), crops, normals;
//! - [`io`]: mesh and cloud formats, 16-bit depth PNG, BOP scenes;
//! - [`render`]: a z-buffer rasteriser for depth maps and visibility masks;
//! - [`synth`]: synthetic training and test data (rendered depth pairs, ModelNet protocol, corpus);
//! - [`registration`], [`classical`]: the shared result type; ICP, FPFH, RANSAC, FGR, TEASER++;
//! - [`net`]: BPNet on burn (current-statistics batch norm, DGCNN, transformer, Sinkhorn with
//!   an outlier bin, hard selection, NLL loss, weights);
//! - [`eval`]: pose-error metrics.

pub mod camera;
pub mod classical;
pub mod cloud;
pub mod depth;
pub mod eval;
pub mod io;
pub mod kabsch;
pub mod knn;
pub mod mesh;
#[cfg(feature = "net")]
pub mod net;
pub mod prep;
pub mod register;
pub mod registration;
pub mod render;
pub mod synth;
#[cfg(feature = "net")]
pub mod train;
pub mod transform;

#[cfg(target_arch = "wasm32")]
mod web;

pub use cloud::PointCloud;
pub use mesh::Mesh;
pub use transform::RigidTransform;

#[cfg(all(test, target_arch = "wasm32"))]
mod wasm_tests;
