//! Nearest-neighbour search over 3D points, backed by kiddo's immutable k-d tree, and an
//! exact fixed-radius grid for ICP's nearest-within-distance query ([`grid`]).

pub mod grid;
pub use grid::RadiusGrid;

use std::num::NonZeroUsize;

use glam::Vec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};

/// Why a search index could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KnnError {
    #[error("point {index} has a non-finite coordinate; a k-d tree needs finite points")]
    NonFinite { index: usize },
    #[error("cannot index {0} points (at most u32::MAX)")]
    TooMany(usize),
    #[error("k-d tree construction failed: {0}")]
    Construction(String),
}

/// One neighbour: its index in the indexed cloud and its squared distance to the query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    pub index: usize,
    pub distance_sq: f32,
}

impl Neighbour {
    fn new(item: u32, distance_sq: f32) -> Self {
        Self {
            index: item as usize,
            distance_sq,
        }
    }

    pub fn distance(&self) -> f32 {
        self.distance_sq.sqrt()
    }
}

/// A static k-d tree over a point set. Indices refer to the slice it was built from.
pub struct KdIndex {
    tree: Option<ImmutableKdTree<f32, 3>>,
    len: usize,
}

impl std::fmt::Debug for KdIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KdIndex").field("len", &self.len).finish()
    }
}

impl KdIndex {
    /// Builds the index. An empty slice gives an index whose queries return nothing.
    pub fn build(points: &[Vec3]) -> Result<Self, KnnError> {
        if let Some(index) = points.iter().position(|p| !p.is_finite()) {
            return Err(KnnError::NonFinite { index });
        }
        if points.len() > u32::MAX as usize {
            return Err(KnnError::TooMany(points.len()));
        }
        if points.is_empty() {
            return Ok(Self { tree: None, len: 0 });
        }
        let coords: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
        let tree = ImmutableKdTree::new_from_slice(&coords)
            .map_err(|e| KnnError::Construction(format!("{e:?}")))?;
        Ok(Self {
            tree: Some(tree),
            len: points.len(),
        })
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The nearest indexed point to `query`; `None` when the index is empty.
    pub fn nearest(&self, query: Vec3) -> Option<Neighbour> {
        let tree = self.tree.as_ref()?;
        let r = tree
            .query(&query.to_array())
            .nearest_one::<SquaredEuclidean<f32>>()
            .execute();
        Some(Neighbour::new(r.item, r.distance))
    }

    /// Up to `k` nearest points, closest first.
    pub fn k_nearest(&self, query: Vec3, k: usize) -> Vec<Neighbour> {
        let (Some(tree), Some(k)) = (self.tree.as_ref(), NonZeroUsize::new(k)) else {
            return Vec::new();
        };
        tree.query(&query.to_array())
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .execute()
            .into_iter()
            .map(|r| Neighbour::new(r.item, r.distance))
            .collect()
    }

    /// All points within `radius` (inclusive) of `query`, closest first.
    pub fn within_radius(&self, query: Vec3, radius: f32) -> Vec<Neighbour> {
        let Some(tree) = self.tree.as_ref() else {
            return Vec::new();
        };
        if !(radius >= 0.0) {
            return Vec::new();
        }
        tree.query(&query.to_array())
            .within::<SquaredEuclidean<f32>>(radius * radius)
            .execute()
            .into_iter()
            .map(|r| Neighbour::new(r.item, r.distance))
            .collect()
    }

    /// Up to `k` nearest points within `radius`, closest first (hybrid search).
    pub fn k_nearest_within(&self, query: Vec3, k: usize, radius: f32) -> Vec<Neighbour> {
        let r2 = radius * radius;
        let mut v = self.k_nearest(query, k);
        v.retain(|n| n.distance_sq <= r2);
        v
    }
}

/// The nearest point within a fixed radius (inclusive): a [`RadiusGrid`] when the points'
/// box allows one, else the k-d tree's nearest point kept when within the radius. Both give
/// the same distance; among equally near points the grid gives the lowest index.
pub enum RadiusIndex {
    Grid(RadiusGrid),
    Tree { tree: KdIndex, radius_sq: f32 },
}

impl RadiusIndex {
    /// The index of `points` for queries within `radius` (positive and finite for a grid).
    pub fn build(points: &[Vec3], radius: f32) -> Result<Self, KnnError> {
        match RadiusGrid::build(points, radius) {
            Some(g) => Ok(Self::Grid(g)),
            None => Ok(Self::Tree {
                tree: KdIndex::build(points)?,
                radius_sq: radius * radius,
            }),
        }
    }

    /// The nearest point to `query` within the radius.
    #[inline]
    pub fn nearest_within(&self, query: Vec3) -> Option<Neighbour> {
        match self {
            Self::Grid(g) => g.nearest_within(query),
            Self::Tree { tree, radius_sq } => {
                tree.nearest(query).filter(|n| n.distance_sq <= *radius_sq)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Vec<Vec3> {
        let mut v = Vec::new();
        for x in 0..5 {
            for y in 0..5 {
                for z in 0..5 {
                    v.push(Vec3::new(x as f32, y as f32, z as f32));
                }
            }
        }
        v
    }

    fn brute_force(points: &[Vec3], q: Vec3, k: usize) -> Vec<f32> {
        let mut d: Vec<f32> = points.iter().map(|p| p.distance_squared(q)).collect();
        d.sort_by(f32::total_cmp);
        d.truncate(k);
        d
    }

    #[test]
    fn matches_brute_force() {
        let pts = grid();
        let idx = KdIndex::build(&pts).unwrap();
        for q in [
            Vec3::new(0.2, 3.7, 1.1),
            Vec3::new(-3.0, 10.0, 2.0),
            Vec3::splat(2.5),
        ] {
            let got: Vec<f32> = idx.k_nearest(q, 7).iter().map(|n| n.distance_sq).collect();
            let want = brute_force(&pts, q, 7);
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-4);
            }
            let n = idx.nearest(q).unwrap();
            assert!((n.distance_sq - want[0]).abs() < 1e-4);
            assert!((pts[n.index].distance_squared(q) - n.distance_sq).abs() < 1e-4);
        }
    }

    #[test]
    fn radius_search_counts() {
        let idx = KdIndex::build(&grid()).unwrap();
        // Centre of the grid: itself + 6 face neighbours at distance 1.
        assert_eq!(idx.within_radius(Vec3::splat(2.0), 1.0).len(), 7);
        assert_eq!(idx.within_radius(Vec3::splat(2.0), 0.5).len(), 1);
        assert_eq!(idx.k_nearest_within(Vec3::splat(2.0), 3, 1.0).len(), 3);
    }

    #[test]
    fn empty_and_bad_input() {
        let idx = KdIndex::build(&[]).unwrap();
        assert!(idx.nearest(Vec3::ZERO).is_none());
        assert!(idx.k_nearest(Vec3::ZERO, 3).is_empty());
        assert_eq!(
            KdIndex::build(&[Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0)]).unwrap_err(),
            KnnError::NonFinite { index: 1 }
        );
    }

    #[test]
    fn radius_index_grid_and_tree_answer_alike() {
        // 0.6 on the unit lattice: some queries have a point in reach, some none.
        let pts = grid();
        let r = 0.6;
        let g = RadiusIndex::build(&pts, r).unwrap();
        assert!(matches!(g, RadiusIndex::Grid(_)));
        // A lattice 1e9 wide needs far too many cells of 0.6: the tree answers.
        let far = [pts.clone(), vec![Vec3::splat(1e9)]].concat();
        let t = RadiusIndex::build(&far, r).unwrap();
        assert!(matches!(t, RadiusIndex::Tree { .. }));
        let mut within = 0;
        for i in 0..300 {
            let f = i as f32;
            let q = Vec3::new((f * 0.37) % 5.5, (f * 0.61) % 5.5, (f * 0.83) % 5.5) - 0.25;
            let want = brute_force(&pts, q, 1)[0];
            let (a, b) = (g.nearest_within(q), t.nearest_within(q));
            assert_eq!(a.map(|n| n.distance_sq), b.map(|n| n.distance_sq), "{q}");
            match a {
                Some(n) => {
                    within += 1;
                    assert!(n.distance_sq <= r * r && (n.distance_sq - want).abs() < 1e-6);
                }
                None => assert!(want > r * r, "{q}: {want}"),
            }
        }
        assert!(
            within > 30 && within < 270,
            "both cases exercised: {within}"
        );
    }
}
