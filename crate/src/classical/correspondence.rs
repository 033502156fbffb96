//! Correspondences in feature space: each source feature's nearest target feature
//! (Euclidean, as Open3D's `KDTreeFlann` over `Feature`), optionally kept only when mutual
//! (Open3D's `mutual_filter` in `RegistrationRANSACBasedOnFeatureMatching`, and FGR's cross
//! check).
//!
//! Search: a kiddo `ImmutableKdTree<f32, 33>` for 33-D features (exact nearest neighbour;
//! FPFH vectors have a low intrinsic dimension, so the tree prunes well), with an exact
//! brute-force scan as the fallback for other dimensions or when the tree cannot be built.
//! Ties are broken toward the lower index in the brute force; the tree may pick either.

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::fpfh::{FPFH_DIM, Features};

/// Index of each query feature's nearest feature in `base` (`None` when `base` is empty or the
/// dimensions differ).
pub fn nearest_features(queries: &Features, base: &Features) -> Vec<Option<u32>> {
    if queries.dim != base.dim || base.is_empty() {
        return vec![None; queries.len()];
    }
    if base.dim == FPFH_DIM
        && let Some(found) = nearest_kdtree(queries, base)
    {
        return found;
    }
    nearest_brute_force(queries, base)
}

fn nearest_kdtree(queries: &Features, base: &Features) -> Option<Vec<Option<u32>>> {
    if base
        .data
        .iter()
        .chain(&queries.data)
        .any(|x| !x.is_finite())
        || base.len() > u32::MAX as usize
    {
        return None;
    }
    let rows: Vec<[f32; FPFH_DIM]> = base
        .data
        .chunks_exact(FPFH_DIM)
        .filter_map(|c| <[f32; FPFH_DIM]>::try_from(c).ok())
        .collect();
    let tree: ImmutableKdTree<f32, FPFH_DIM> = ImmutableKdTree::new_from_slice(&rows).ok()?;
    Some(
        queries
            .data
            .chunks_exact(FPFH_DIM)
            .map(|c| {
                let q = <[f32; FPFH_DIM]>::try_from(c).ok()?;
                let r = tree
                    .query(&q)
                    .nearest_one::<SquaredEuclidean<f32>>()
                    .execute();
                Some(r.item as u32)
            })
            .collect(),
    )
}

/// Exact nearest neighbours by a full scan (O(n·m·dim)); rows are padded to a multiple of
/// 8 lanes so the distance loop vectorises.
pub fn nearest_brute_force(queries: &Features, base: &Features) -> Vec<Option<u32>> {
    let dim = base.dim;
    if queries.dim != dim || dim == 0 {
        return vec![None; queries.len()];
    }
    let padded = dim.div_ceil(LANES) * LANES;
    let pad = |f: &Features| -> Vec<[f32; LANES]> {
        let mut out = vec![[0.0; LANES]; f.len() * padded / LANES];
        for (row, dst) in f
            .data
            .chunks_exact(dim)
            .zip(out.chunks_exact_mut(padded / LANES))
        {
            for (k, &v) in row.iter().enumerate() {
                if let Some(slot) = dst.get_mut(k / LANES).and_then(|l| l.get_mut(k % LANES)) {
                    *slot = v;
                }
            }
        }
        out
    };
    let (q, b) = (pad(queries), pad(base));
    let step = padded / LANES;
    q.chunks_exact(step)
        .map(|qr| {
            let mut best: Option<(f32, u32)> = None;
            for (j, br) in b.chunks_exact(step).enumerate() {
                let mut acc = [0f32; LANES];
                for (x, y) in qr.iter().zip(br) {
                    for l in 0..LANES {
                        let d = x[l] - y[l];
                        acc[l] += d * d;
                    }
                }
                let d: f32 = acc.iter().sum();
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, j as u32));
                }
            }
            best.map(|(_, j)| j)
        })
        .collect()
}

const LANES: usize = 8;

/// Pairs `(source index, target index)`: every source feature with its nearest target
/// feature, in source order; with `mutual`, only pairs where the target's nearest source
/// feature is the same source point.
pub fn match_features(src: &Features, tgt: &Features, mutual: bool) -> Vec<(u32, u32)> {
    let forward = nearest_features(src, tgt);
    let backward = if mutual {
        nearest_features(tgt, src)
    } else {
        Vec::new()
    };
    forward
        .iter()
        .enumerate()
        .filter_map(|(i, j)| {
            let (i, j) = (i as u32, (*j)?);
            let keep = !mutual || backward.get(j as usize).copied().flatten() == Some(i);
            keep.then_some((i, j))
        })
        .collect()
}

#[cfg(test)]
mod tests;
