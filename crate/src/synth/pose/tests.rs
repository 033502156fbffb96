use super::*;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

const DEG: f32 = std::f32::consts::PI / 180.0;

fn rotation_angle(r: Mat3) -> f64 {
    let tr = f64::from(r.x_axis.x + r.y_axis.y + r.z_axis.z);
    ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

/// Kolmogorov–Smirnov distance of the rotation angles of `rs` from the Haar law,
/// CDF `F(θ) = (θ − sin θ) / π` (density `(1 − cos θ) / π` on `[0, π]`).
fn ks_to_haar(rs: &[Mat3]) -> f64 {
    let mut angles: Vec<f64> = rs.iter().map(|&r| rotation_angle(r)).collect();
    angles.sort_by(f64::total_cmp);
    let n = angles.len() as f64;
    angles
        .iter()
        .enumerate()
        .map(|(i, &a)| {
            let f = (a - a.sin()) / std::f64::consts::PI;
            (f - i as f64 / n).abs().max((f - (i + 1) as f64 / n).abs())
        })
        .fold(0.0, f64::max)
}

#[test]
fn euler_matches_dcp_matrices_and_order() {
    // DCP's Rx with angle a: [[1,0,0],[0,c,-s],[0,s,c]]; 90° about x takes +y to +z.
    let rx = euler_xyz(Vec3::new(90.0 * DEG, 0.0, 0.0));
    assert!((rx * Vec3::Y - Vec3::Z).length() < 1e-6);
    // Ry: [[c,0,s],[0,1,0],[-s,0,c]]: 90° about y takes +z to +x.
    assert!((euler_xyz(Vec3::new(0.0, 90.0 * DEG, 0.0)) * Vec3::Z - Vec3::X).length() < 1e-6);
    // R = Rx·Ry·Rz turns about z first: x → y (Rz), then y → z (Rx). The other order gives y.
    let r = euler_xyz(Vec3::new(90.0 * DEG, 0.0, 90.0 * DEG));
    assert!((r * Vec3::X - Vec3::Z).length() < 1e-6, "{}", r * Vec3::X);
}

#[test]
fn euler_angles_round_trip() {
    let mut rng = Pcg64Mcg::seed_from_u64(1);
    for _ in 0..500 {
        let a = sample_euler_deg(
            &EulerRange {
                lo_deg: [-179.0, -85.0, -179.0],
                hi_deg: [179.0, 85.0, 179.0],
            },
            &mut rng,
        );
        let back = euler_xyz_angles(euler_xyz(a * DEG)) / DEG;
        assert!(
            (back - a).abs().max_element() < 2e-3 * 180.0,
            "{a} vs {back}"
        );
    }
}

#[test]
fn sampled_angles_stay_in_their_ranges() {
    let mut rng = Pcg64Mcg::seed_from_u64(2);
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for _ in 0..2000 {
        // The angles recovered from the matrix, so the composition is checked too.
        let a = euler_xyz_angles(RotationRange::ModelNet45.sample(&mut rng)) / DEG;
        lo = lo.min(a);
        hi = hi.max(a);
    }
    assert!(
        lo.min_element() > -0.05 && hi.max_element() < 45.05,
        "{lo} {hi}"
    );
    assert!(
        lo.max_element() < 1.0 && hi.min_element() > 44.0,
        "the range is used: {lo} {hi}"
    );
    let full = RotationRange::Full.euler_range().unwrap();
    for _ in 0..2000 {
        let a = sample_euler_deg(&full, &mut rng);
        assert!(
            a.x.abs() <= 180.0 && a.y.abs() <= 90.0 && a.z.abs() <= 180.0,
            "{a}"
        );
    }
    // Translations of the ModelNet protocol.
    let p = PoseSampler::modelnet(RotationRange::ModelNet45);
    for _ in 0..500 {
        assert!(p.sample(&mut rng).translation.abs().max_element() <= 0.5);
    }
}

#[test]
fn shoemake_rotations_are_uniform() {
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    let n = 5000;
    let rs: Vec<Mat3> = (0..n)
        .map(|_| RotationRange::UniformSo3.sample(&mut rng))
        .collect();
    for r in &rs {
        assert!(crate::transform::check_rotation(*r, 1e-5).is_ok());
    }
    // E[R] = 0 for the Haar measure; each entry has standard deviation 1/√3 per sample.
    let mean = rs.iter().fold(Mat3::ZERO, |acc, r| acc + *r) * (1.0 / n as f32);
    let worst = mean
        .to_cols_array()
        .iter()
        .fold(0.0f32, |m, x| m.max(x.abs()));
    assert!(worst < 0.03, "mean rotation entry {worst}");
    // KS critical value at 1% is 1.63 / √n ≈ 0.023.
    let ks = ks_to_haar(&rs);
    assert!(ks < 0.023, "KS distance to (1 − cos θ)/π: {ks}");
    // The test has power: uniform Euler angles over the full box are not Haar-uniform,
    // and the 45° range is far from it.
    let euler: Vec<Mat3> = (0..n)
        .map(|_| RotationRange::Full.sample(&mut rng))
        .collect();
    assert!(
        ks_to_haar(&euler) > 0.03,
        "full Euler KS {}",
        ks_to_haar(&euler)
    );
    let small: Vec<Mat3> = (0..n)
        .map(|_| RotationRange::ModelNet45.sample(&mut rng))
        .collect();
    assert!(ks_to_haar(&small) > 0.3);
}

#[test]
fn same_seed_same_poses() {
    let s = PoseSampler {
        rotation: RotationRange::UniformSo3,
        translation: TranslationRange::MODELNET,
    };
    let a = s.sample(&mut Pcg64Mcg::seed_from_u64(9));
    assert_eq!(a, s.sample(&mut Pcg64Mcg::seed_from_u64(9)));
    assert_ne!(a, s.sample(&mut Pcg64Mcg::seed_from_u64(10)));
}
