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
fn the_shell_holds_every_point_closer_than_its_reach() {
    let points = cloud(2_500, 8, 1.0);
    for (radius, skin, cap) in [(0.04, 0.006, 12), (0.15, 0.02, 12), (0.5, 0.1, 4)] {
        let grid = RadiusGrid::build(&points, radius).unwrap();
        let mut out = Vec::new();
        let mut listed = 0;
        for q in cloud(300, 9, 1.3) {
            let reach = grid.shell(q, skin, cap, &mut out);
            assert!(out.len() <= cap);
            assert!(reach <= radius + skin + 1e-6, "reach {reach}");
            for (i, p) in points.iter().enumerate() {
                let d = (*p - q).length_squared();
                let entry = out.iter().find(|(_, j)| *j as usize == i);
                if d.sqrt() < reach {
                    assert_eq!(
                        entry.map(|e| e.0),
                        Some(d),
                        "point {i} at {d} within {reach}"
                    );
                }
            }
            // The nearest point within the radius is the list's nearest (when the list
            // reaches past it), as the grid answers.
            let want = grid.nearest_within(q);
            if let Some(n) = want.filter(|n| n.distance_sq.sqrt() < reach) {
                let best = out
                    .iter()
                    .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                    .unwrap();
                assert_eq!((best.1 as usize, best.0), (n.index, n.distance_sq));
            }
            listed += out.len();
        }
        assert!(listed > 0, "some query lists a point (r {radius})");
    }
    let grid = RadiusGrid::build(&points, 0.1).unwrap();
    let mut out = vec![(1.0, 1)];
    assert_eq!(grid.shell(Vec3::splat(f32::NAN), 0.01, 8, &mut out), 0.0);
    assert!(out.is_empty());
}
