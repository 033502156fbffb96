//! The model tables of the last models registered, so a caller that registers one mesh to
//! many observations (a labelling tool, `realreg eval bop`, the demo) builds its table once.
//! Keyed by the model cloud's contents (points and normals, bit for bit) and the options;
//! the oldest tables are dropped beyond [`MAX_CACHED_PAIRS`] pairs in total (~8 bytes each).

use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex};

use super::{PpfError, PpfModel, PpfModelOptions};
use crate::cloud::PointCloud;

/// Total model pairs kept (about 64 MB).
pub const MAX_CACHED_PAIRS: usize = 8_000_000;

static CACHE: Mutex<Vec<(u64, Arc<PpfModel>)>> = Mutex::new(Vec::new());

/// The table of `model` for `options`: from the cache, or built and cached.
pub fn cached_model(
    model: &PointCloud,
    options: &PpfModelOptions,
) -> Result<Arc<PpfModel>, PpfError> {
    let key = key(model, options);
    if let Ok(cache) = CACHE.lock() {
        if let Some((_, m)) = cache.iter().find(|(k, m)| *k == key && m.dense == *model) {
            return Ok(m.clone());
        }
    }
    let built = Arc::new(PpfModel::build(model, options)?);
    if let Ok(mut cache) = CACHE.lock() {
        cache.push((key, built.clone()));
        while cache.len() > 1
            && cache.iter().map(|(_, m)| m.pairs()).sum::<usize>() > MAX_CACHED_PAIRS
        {
            cache.remove(0);
        }
    }
    Ok(built)
}

fn key(model: &PointCloud, o: &PpfModelOptions) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for p in &model.points {
        p.to_array().map(f32::to_bits).hash(&mut h);
    }
    if let Some(n) = &model.normals {
        for v in n {
            v.to_array().map(f32::to_bits).hash(&mut h);
        }
    }
    (
        o.sampling.to_bits(),
        o.distance_step.to_bits(),
        o.angle_bins,
        o.max_model_points,
    )
        .hash(&mut h);
    h.finish()
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;

    #[test]
    fn one_table_per_model_and_options() {
        let pts: Vec<Vec3> = (0..200)
            .map(|i| {
                let a = i as f32 * 0.37;
                Vec3::new(a.cos(), a.sin(), (i as f32 * 0.11).sin())
            })
            .collect();
        let normals: Vec<Vec3> = pts.iter().map(|p| p.normalize()).collect();
        let model = PointCloud::with_normals(pts, normals);
        let o = PpfModelOptions::default();
        let a = cached_model(&model, &o).unwrap();
        let b = cached_model(&model, &o).unwrap();
        assert!(Arc::ptr_eq(&a, &b), "the same model reuses its table");
        let coarser = PpfModelOptions { sampling: 0.1, ..o };
        let c = cached_model(&model, &coarser).unwrap();
        assert!(!Arc::ptr_eq(&a, &c), "other options, another table");
        let mut moved = model.clone();
        moved.points[0].x += 1e-3;
        let d = cached_model(&moved, &o).unwrap();
        assert!(!Arc::ptr_eq(&a, &d), "other points, another table");
    }
}
