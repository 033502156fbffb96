use glam::Vec3;
use rand::{Rng, SeedableRng};

use super::*;
use crate::knn::KdIndex;

fn cloud(n: usize, seed: u64, scale: f32) -> Vec<Vec3> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ) * scale
        })
        .collect()
}

#[test]
fn answers_exactly_what_the_kd_tree_answers() {
    let points = cloud(2_000, 1, 1.0);
    let tree = KdIndex::build(&points).unwrap();
    for radius in [0.02, 0.05, 0.2, 1.0, 5.0] {
        let grid = RadiusGrid::build(&points, radius).unwrap();
        assert_eq!(grid.len(), points.len());
        // Queries inside, near and far outside the box.
        for q in cloud(500, 2, 1.6) {
            let want = tree.nearest(q).filter(|n| n.distance_sq <= radius * radius);
            let got = grid.nearest_within(q);
            assert_eq!(
                got.map(|n| n.index),
                want.map(|n| n.index),
                "r {radius} q {q}"
            );
            assert_eq!(got.map(|n| n.distance_sq), want.map(|n| n.distance_sq));
        }
    }
}

#[test]
fn the_radius_is_inclusive_and_ties_go_to_the_lowest_index() {
    let points = vec![
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(-1.0, 0.0, 0.0),
        Vec3::ZERO,
    ];
    let grid = RadiusGrid::build(&points[..2], 1.0).unwrap();
    // Both at exactly the radius from the origin.
    assert_eq!(grid.nearest_within(Vec3::ZERO).map(|n| n.index), Some(0));
    assert_eq!(grid.nearest_within(Vec3::new(0.0, 1.01, 0.0)), None);
    let grid = RadiusGrid::build(&points, 0.5).unwrap();
    let n = grid.nearest_within(Vec3::new(0.1, 0.0, 0.0)).unwrap();
    assert_eq!((n.index, n.distance_sq), (2, 0.1f32 * 0.1));
    assert_eq!(grid.nearest_within(Vec3::splat(f32::NAN)), None);
    assert_eq!(grid.nearest_within(Vec3::splat(1e30)), None);
}

#[test]
fn refuses_what_it_cannot_grid() {
    let p = cloud(10, 3, 1.0);
    assert!(RadiusGrid::build(&[], 0.1).is_none());
    assert!(RadiusGrid::build(&p, 0.0).is_none());
    assert!(RadiusGrid::build(&p, f32::NAN).is_none());
    assert!(RadiusGrid::build(&[Vec3::ZERO, Vec3::splat(f32::INFINITY)], 0.1).is_none());
    // 2 / 1e-4 = 20,000 cells per axis: far above MAX_CELLS.
    assert!(RadiusGrid::build(&p, 1e-4).is_none());
    // One point, one cell.
    let one = RadiusGrid::build(&[Vec3::ONE], 0.1).unwrap();
    assert_eq!(one.nearest_within(Vec3::ONE).map(|n| n.index), Some(0));
}

#[test]
fn the_margin_bounds_every_other_point_and_the_answer_is_unchanged() {
    let points = cloud(2_500, 6, 1.0);
    for radius in [0.04, 0.15, 0.5] {
        let grid = RadiusGrid::build(&points, radius).unwrap();
        for q in cloud(300, 7, 1.3) {
            let (got, others_sq) = grid.nearest_within_and_margin(q);
            let want = grid.nearest_within(q);
            assert_eq!(
                got.map(|n| n.index),
                want.map(|n| n.index),
                "r {radius} q {q}"
            );
            assert_eq!(got.map(|n| n.distance_sq), want.map(|n| n.distance_sq));
            assert!(others_sq >= radius * radius * (1.0 - 1e-6) || got.is_some());
            for (i, p) in points.iter().enumerate() {
                if got.is_some_and(|n| n.index == i) {
                    continue;
                }
                let d = (*p - q).length_squared();
                assert!(
                    d >= others_sq,
                    "r {radius} q {q}: point {i} at {d} < bound {others_sq}"
                );
            }
        }
    }
}
