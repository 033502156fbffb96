//! Shared test fixtures for the FPFH / RANSAC / FGR tests: Open3D's real 3DMatch-style
//! fragments (`open3d_testdata/Feature/cloud_bin_{0,1}.pcd`, with normals), full-SO(3)
//! poses and noise.

use std::path::PathBuf;

use glam::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::{Features, compute_fpfh};
use crate::cloud::PointCloud;
use crate::prep::voxel_downsample;
use crate::transform::RigidTransform;

/// Voxel used in the tests (m; 0.075 keeps debug-build tests fast: ~1,300 points); FPFH radius is 5 voxels, max 100 neighbours (Open3D's
/// global-registration tutorial).
pub const VOXEL: f32 = 0.075;

pub fn fragment_path(i: u32) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!(
        "../../shared/data/open3d_testdata/Feature/cloud_bin_{i}.pcd"
    ))
}

/// The full-resolution fragment `i` (3,903 / 3,458 points with normals).
pub fn fragment(i: u32) -> PointCloud {
    crate::io::load_cloud_file(&fragment_path(i)).expect("test fragment loads")
}

pub fn downsample(c: &PointCloud) -> PointCloud {
    voxel_downsample(c, VOXEL).expect("voxel downsample")
}

pub fn features(c: &PointCloud) -> Features {
    compute_fpfh(c, 5.0 * VOXEL, 100).expect("fpfh")
}

/// A uniformly random rotation (full SO(3)): a uniform point of the unit 4-ball, normalised.
pub fn random_rotation(rng: &mut Pcg64Mcg) -> Quat {
    loop {
        let v = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let w: f32 = rng.random_range(-1.0..1.0);
        let q = Quat::from_xyzw(v.x, v.y, v.z, w);
        let n = q.length();
        if n > 0.1 && n <= 1.0 {
            break q.normalize();
        }
    }
}

/// A uniformly random rotation (full SO(3)) and a translation of up to 1 m per axis.
pub fn random_pose(rng: &mut Pcg64Mcg) -> RigidTransform {
    let q = random_rotation(rng);
    let t = Vec3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    RigidTransform::from_quat(q, t)
}

/// `c` moved by `pose`, with Gaussian-ish (sum of uniforms) noise of std `sigma` per axis
/// on the points, then voxel-downsampled on its own grid (so the samples differ too).
pub fn moved_noisy_copy(
    c: &PointCloud,
    pose: &RigidTransform,
    sigma: f32,
    seed: u64,
) -> PointCloud {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut m = c.transformed(pose);
    // Sum of 3 uniforms on [-a, a] has variance a²: a = sigma.
    for p in &mut m.points {
        let mut n = || (0..3).map(|_| rng.random_range(-sigma..sigma)).sum::<f32>();
        *p += Vec3::new(n(), n(), n());
    }
    downsample(&m)
}

/// Source (downsampled fragment 0), its noisy moved copy, and the pose target_from_source.
pub fn pose_pair(seed: u64) -> (PointCloud, PointCloud, RigidTransform) {
    let full = fragment(0);
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let pose = random_pose(&mut rng);
    let target = moved_noisy_copy(&full, &pose, 0.005, seed + 1);
    (downsample(&full), target, pose)
}
