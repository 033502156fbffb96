//! The BOP challenge's pose errors and Average Recall (Hodaň et al., BOP 2019–2023;
//! `bop_toolkit_lib/pose_error.py`, `misc.get_symmetry_transformations`, `eval_calc_scores`):
//!
//! - **VSD** (visible surface discrepancy): the model rendered at the estimated and at the
//!   ground-truth pose, visibility masks against the measured depth (δ, the BOP 2019 rule of
//!   [`crate::render::visibility`]), and per tolerance τ the fraction of pixels of the union
//!   of the two masks that are not in both or whose distances differ by τ × diameter or more.
//!   Compared as distance images (along the pixel's ray), as the toolkit does.
//! - **MSSD** (maximum symmetry-aware surface distance): `min over symmetries S of
//!   max over model vertices x of ‖P_est x − P_gt S x‖`, in the model's unit.
//! - **MSPD** (maximum symmetry-aware projection distance): the same in pixels after
//!   projecting with K.
//! - **AR**: the recall of each error over its BOP 2019 thresholds (VSD: τ and θ in 0.05 …
//!   0.5, 100 pairs; MSSD: 0.05 … 0.5 × diameter; MSPD: 5 … 50 px × image width / 640),
//!   averaged; the AR is the mean of the three. Over a dataset with one estimate per
//!   instance, the recall at a threshold is the fraction of instances under it, so the AR is
//!   the mean over instances of [`InstanceRecall`].
//!
//! Symmetries: the identity, each discrete symmetry of `models_info.json`, and each
//! continuous one discretised so that no surface point moves more than 1 % of the diameter
//! between steps (the toolkit's `max_sym_disc_step = 0.01`), combined as the toolkit does.

use glam::{Vec2, Vec3};

use crate::camera::Intrinsics;
use crate::depth::DepthImage;
use crate::io::bop::ModelInfo;
use crate::mesh::Mesh;
use crate::render::render_depth;
use crate::transform::RigidTransform;

/// BOP 2019's VSD misalignment tolerance δ for LM-O and most datasets (mm).
pub const VSD_DELTA_MM: f32 = 15.0;

/// 0.05, 0.10, …, 0.50.
pub fn bop_fractions() -> [f32; 10] {
    std::array::from_fn(|i| 0.05 * (i + 1) as f32)
}

/// The symmetry transformations of an object (model frame), identity first.
pub fn symmetry_transforms(info: &ModelInfo, max_step: f32) -> Vec<RigidTransform> {
    let mut discrete = vec![RigidTransform::IDENTITY];
    discrete.extend(info.symmetries_discrete.iter().copied());
    if info.symmetries_continuous.is_empty() {
        return discrete;
    }
    let steps = (std::f32::consts::PI / max_step).ceil().max(1.0) as usize;
    let mut continuous = Vec::new();
    for s in &info.symmetries_continuous {
        let axis = s.axis.normalize_or(Vec3::Z);
        for i in 0..steps {
            let angle = i as f32 * std::f32::consts::TAU / steps as f32;
            let r = glam::Mat3::from_axis_angle(axis, angle);
            continuous.push(RigidTransform::new(r, s.offset - r * s.offset));
        }
    }
    let mut out = Vec::with_capacity(discrete.len() * continuous.len());
    for d in &discrete {
        for c in &continuous {
            out.push(*c * *d);
        }
    }
    out
}

/// MSSD of `est` against `gt` over `vertices` (model frame), `symmetries` from
/// [`symmetry_transforms`].
pub fn mssd(
    vertices: &[Vec3],
    est: &RigidTransform,
    gt: &RigidTransform,
    symmetries: &[RigidTransform],
) -> f32 {
    symmetries
        .iter()
        .map(|s| {
            let g = *gt * *s;
            vertices
                .iter()
                .map(|&x| (est.apply_point(x) - g.apply_point(x)).length())
                .fold(0.0f32, f32::max)
        })
        .fold(f32::INFINITY, f32::min)
}

/// MSPD (pixels) of `est` against `gt` with intrinsics `k`.
pub fn mspd(
    vertices: &[Vec3],
    est: &RigidTransform,
    gt: &RigidTransform,
    symmetries: &[RigidTransform],
    k: &Intrinsics,
) -> f32 {
    let project = |p: Vec3| -> Option<Vec2> {
        (p.z > 0.0).then(|| Vec2::new(k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy))
    };
    let est_px: Vec<Option<Vec2>> = vertices
        .iter()
        .map(|&x| project(est.apply_point(x)))
        .collect();
    symmetries
        .iter()
        .map(|s| {
            let g = *gt * *s;
            vertices
                .iter()
                .zip(&est_px)
                .map(|(&x, e)| match (e, project(g.apply_point(x))) {
                    (Some(a), Some(b)) => a.distance(b),
                    _ => f32::INFINITY,
                })
                .fold(0.0f32, f32::max)
        })
        .fold(f32::INFINITY, f32::min)
}

/// VSD for each tolerance in `taus` (fractions of `diameter`), BOP 2019 visibility with
/// `delta` (the depth's metric unit, = the mesh's). `depth` × `depth_scale` is the
/// measurement.
#[allow(clippy::too_many_arguments)]
pub fn vsd(
    mesh: &Mesh,
    est: &RigidTransform,
    gt: &RigidTransform,
    depth: &DepthImage,
    depth_scale: f32,
    k: &Intrinsics,
    delta: f32,
    taus: &[f32],
    diameter: f32,
) -> Vec<f32> {
    let (w, h) = (depth.width, depth.height);
    let d_est = render_depth(mesh, est, k, w, h);
    let d_gt = render_depth(mesh, gt, k, w, h);
    let delta = f64::from(delta);
    let (mut union, mut inter) = (0usize, 0usize);
    let mut dists = Vec::new();
    for i in 0..w * h {
        let (ze, zg) = (d_est.depth[i], d_gt.depth[i]);
        if !(ze > 0.0 || zg > 0.0) {
            continue;
        }
        let ray = f64::from(k.ray_length_per_depth((i % w) as f32, (i / w) as f32));
        let raw = depth.data.get(i).copied().unwrap_or(0);
        let test = f64::from(raw) * f64::from(depth_scale) * ray;
        let (de, dg) = (f64::from(ze) * ray, f64::from(zg) * ray);
        let visible = |d: f64| d > 0.0 && (d - test <= delta || raw == 0);
        let vis_gt = visible(dg);
        // The estimate is also visible wherever the ground truth is and it covers the pixel.
        let vis_est = visible(de) || (vis_gt && de > 0.0);
        if vis_gt || vis_est {
            union += 1;
        }
        if vis_gt && vis_est {
            inter += 1;
            dists.push(((de - dg).abs() / f64::from(diameter)) as f32);
        }
    }
    taus.iter()
        .map(|&tau| {
            if union == 0 {
                return 1.0;
            }
            let wrong = dists.iter().filter(|&&d| d >= tau).count();
            (wrong + union - inter) as f32 / union as f32
        })
        .collect()
}

/// The BOP errors of one estimate.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BopErrors {
    /// VSD at τ = 0.05 … 0.5.
    pub vsd: Vec<f32>,
    /// Model unit (mm).
    pub mssd: f32,
    /// Pixels.
    pub mspd: f32,
}

/// The fraction of BOP 2019 thresholds one estimate meets, per error, and their mean.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct InstanceRecall {
    pub vsd: f32,
    pub mssd: f32,
    pub mspd: f32,
    pub ar: f32,
}

impl BopErrors {
    /// Recall over the BOP 2019 thresholds (errors strictly below a threshold are correct).
    pub fn recall(&self, diameter: f32, image_width: usize) -> InstanceRecall {
        let th = bop_fractions();
        let frac = |hits: usize, n: usize| hits as f32 / n.max(1) as f32;
        let vsd = frac(
            self.vsd
                .iter()
                .map(|&e| th.iter().filter(|&&t| e < t).count())
                .sum(),
            self.vsd.len() * th.len(),
        );
        let mssd = frac(
            th.iter().filter(|&&t| self.mssd < t * diameter).count(),
            th.len(),
        );
        let r = image_width as f32 / 640.0;
        let mspd = frac(
            (1..=10).filter(|&i| self.mspd < 5.0 * i as f32 * r).count(),
            10,
        );
        InstanceRecall {
            vsd,
            mssd,
            mspd,
            ar: (vsd + mssd + mspd) / 3.0,
        }
    }
}

/// All three errors of `est` for an object with `info`, measured depth and `k`.
#[allow(clippy::too_many_arguments)]
pub fn bop_errors(
    mesh: &Mesh,
    info: &ModelInfo,
    est: &RigidTransform,
    gt: &RigidTransform,
    depth: &DepthImage,
    depth_scale: f32,
    k: &Intrinsics,
) -> BopErrors {
    let syms = symmetry_transforms(info, 0.01);
    BopErrors {
        vsd: vsd(
            mesh,
            est,
            gt,
            depth,
            depth_scale,
            k,
            VSD_DELTA_MM,
            &bop_fractions(),
            info.diameter,
        ),
        mssd: mssd(&mesh.vertices, est, gt, &syms),
        mspd: mspd(&mesh.vertices, est, gt, &syms, k),
    }
}

#[cfg(test)]
mod tests {
    use glam::Mat3;

    use super::*;
    use crate::io::bop::ContinuousSymmetry;

    fn info(diameter: f32) -> ModelInfo {
        ModelInfo {
            diameter,
            min: Vec3::splat(-0.5),
            size: Vec3::ONE,
            symmetries_discrete: vec![],
            symmetries_continuous: vec![],
        }
    }

    /// A 1 × 1 × 1 cube at z = 10 seen by a 64 × 64 camera, its measured depth exact.
    fn scene() -> (Mesh, RigidTransform, DepthImage, Intrinsics) {
        let k = Intrinsics::new(200.0, 200.0, 32.0, 32.0);
        let cube = Mesh::cuboid(Vec3::ONE);
        let pose = RigidTransform::from_axis_angle(
            Vec3::new(1.0, 2.0, 0.5).normalize(),
            0.4,
            Vec3::new(0.0, 0.0, 10.0),
        );
        let r = render_depth(&cube, &pose, &k, 64, 64);
        let data = r
            .depth
            .iter()
            .map(|&z| {
                if z > 0.0 {
                    (z * 1000.0).round() as u16
                } else {
                    0
                }
            })
            .collect();
        (
            cube,
            pose,
            DepthImage {
                width: 64,
                height: 64,
                data,
            },
            k,
        )
    }

    #[test]
    fn the_ground_truth_scores_full_recall() {
        let (cube, pose, depth, k) = scene();
        let d = 3f32.sqrt();
        let mut i = info(d);
        i.diameter = d;
        let syms = symmetry_transforms(&i, 0.01);
        let v = vsd(
            &cube,
            &pose,
            &pose,
            &depth,
            0.001,
            &k,
            0.015 * 10.0,
            &bop_fractions(),
            d,
        );
        assert!(v.iter().all(|&e| e == 0.0), "{v:?}");
        assert_eq!(mssd(&cube.vertices, &pose, &pose, &syms), 0.0);
        assert!(mspd(&cube.vertices, &pose, &pose, &syms, &k) < 1e-3);
        let e = BopErrors {
            vsd: v,
            mssd: 0.0,
            mspd: 0.0,
        };
        assert_eq!(e.recall(d, 640).ar, 1.0);
    }

    #[test]
    fn a_known_offset_gives_the_expected_errors() {
        let (cube, pose, depth, k) = scene();
        let d = 3f32.sqrt();
        let shift = Vec3::new(0.1, 0.0, 0.0);
        let est = RigidTransform::from_translation(shift) * pose;
        let syms = symmetry_transforms(&info(d), 0.01);
        // A pure translation moves every vertex by |shift|.
        assert!((mssd(&cube.vertices, &est, &pose, &syms) - 0.1).abs() < 1e-5);
        // At z ≈ 10 with f = 200, 0.1 sideways is about 2 px.
        let px = mspd(&cube.vertices, &est, &pose, &syms, &k);
        assert!((1.7..2.4).contains(&px), "{px} px");
        // VSD: the silhouettes overlap partly; the error falls as τ grows and is in (0, 1).
        let v = vsd(
            &cube,
            &est,
            &pose,
            &depth,
            0.001,
            &k,
            0.15,
            &bop_fractions(),
            d,
        );
        assert!(
            v[0] > 0.0 && v[9] < 1.0 && v.windows(2).all(|w| w[1] <= w[0]),
            "{v:?}"
        );
        // MSSD recall: 0.1 < 0.05·d = 0.087? no; < 0.1·d = 0.17: 9 of 10 thresholds.
        let e = BopErrors {
            vsd: v,
            mssd: 0.1,
            mspd: px,
        };
        assert!((e.recall(d, 640).mssd - 0.9).abs() < 1e-6);
        assert_eq!(e.recall(d, 640).mspd, 1.0);
    }

    #[test]
    fn a_pose_off_by_a_symmetry_has_zero_mssd() {
        let (cube, pose, _, k) = scene();
        let flip = RigidTransform::new(Mat3::from_rotation_z(std::f32::consts::PI), Vec3::ZERO);
        let mut i = info(3f32.sqrt());
        let est = pose * flip;
        assert!(mssd(&cube.vertices, &est, &pose, &symmetry_transforms(&i, 0.01)) > 0.5);
        i.symmetries_discrete.push(flip);
        let syms = symmetry_transforms(&i, 0.01);
        assert_eq!(syms.len(), 2);
        assert!(mssd(&cube.vertices, &est, &pose, &syms) < 1e-5);
        assert!(mspd(&cube.vertices, &est, &pose, &syms, &k) < 1e-3);
        // A continuous symmetry about z covers any rotation about z, to the step.
        i.symmetries_discrete.clear();
        i.symmetries_continuous.push(ContinuousSymmetry {
            axis: Vec3::Z,
            offset: Vec3::ZERO,
        });
        let syms = symmetry_transforms(&i, 0.01);
        assert_eq!(syms.len(), 315);
        let est = pose * RigidTransform::new(Mat3::from_rotation_z(1.234), Vec3::ZERO);
        let e = mssd(&cube.vertices, &est, &pose, &syms);
        assert!(e < 0.01 * 3f32.sqrt(), "{e}");
    }
}
