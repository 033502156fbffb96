//! The registration entry point with arbitrary clouds and options (every classical method;
//! the learned ones need weights and answer "unavailable" here).
#![no_main]
use arbitrary::Arbitrary;
use glam::Vec3;
use libfuzzer_sys::fuzz_target;
use realreg::cloud::PointCloud;
use realreg::register::{Method, Refine, RegisterOptions, register};
use realreg::transform::RigidTransform;

#[derive(Arbitrary, Debug)]
struct Input {
    model: Vec<[f32; 3]>,
    target: Vec<[f32; 3]>,
    normals: bool,
    method: u8,
    refine: u8,
    voxel: Option<f32>,
    distance: Option<f32>,
    iterations: Option<u8>,
    seed: u64,
    init: Option<([f32; 4], [f32; 3])>,
}

fn cloud(p: &[[f32; 3]], normals: bool) -> PointCloud {
    // At most 400 points: the fuzzer looks for wrong answers and crashes, not for slowness
    // of big inputs (documented bounds are tested elsewhere).
    let points: Vec<Vec3> = p.iter().take(400).map(|&a| Vec3::from_array(a)).collect();
    if normals {
        let n = points.iter().map(|v| v.normalize_or(Vec3::Z)).collect();
        PointCloud::with_normals(points, n)
    } else {
        PointCloud::new(points)
    }
}

fuzz_target!(|input: Input| {
    let method = Method::ALL[input.method as usize % Method::ALL.len()];
    let refine = match input.refine % 3 {
        0 => None,
        1 => Some(Refine::Icp),
        _ => Some(Refine::IcpFlips),
    };
    let init = input.init.map(|(q, t)| {
        let q = glam::Quat::from_array(q);
        let q = if q.is_finite() && q.length() > 1e-3 {
            q.normalize()
        } else {
            glam::Quat::IDENTITY
        };
        RigidTransform::from_quat(q, Vec3::from_array(t))
    });
    let opts = RegisterOptions {
        method,
        refine,
        voxel_size: input.voxel,
        max_correspondence_distance: input.distance,
        // Small caps keep one input well under the fuzzer's time limit.
        iterations: Some(input.iterations.map_or(10, |i| i as usize % 50 + 1)),
        seed: input.seed,
        init,
        ..Default::default()
    };
    let (m, t) = (
        cloud(&input.model, input.normals),
        cloud(&input.target, input.normals),
    );
    if let Ok(r) = register(&m, &t, &opts) {
        let best = r.best();
        assert!(best.fitness.is_finite() && (0.0..=1.0).contains(&best.fitness));
        let rot = best.target_from_source.rotation;
        assert!(
            (rot.determinant() - 1.0).abs() < 1e-2 || !rot.is_finite(),
            "{rot:?}"
        );
    }
});
