//! Where the meshes of a [`super::PairGenerator`] come from.

use rand::Rng;
use rand_pcg::Pcg64Mcg;

use super::corpus::Corpus;
use super::{SynthError, check};
use crate::mesh::Mesh;

/// Where the meshes of a generator come from.
pub trait MeshProvider {
    /// The next mesh (any unit; it is normalised before use).
    fn draw_mesh(&mut self, rng: &mut Pcg64Mcg) -> Result<Mesh, SynthError>;
}

/// Always the same mesh.
impl MeshProvider for Mesh {
    fn draw_mesh(&mut self, _rng: &mut Pcg64Mcg) -> Result<Mesh, SynthError> {
        Ok(self.clone())
    }
}

/// A uniformly drawn mesh of the list.
impl MeshProvider for Vec<Mesh> {
    fn draw_mesh(&mut self, rng: &mut Pcg64Mcg) -> Result<Mesh, SynthError> {
        let n = self.len();
        check(n > 0, "mesh list", "is empty")?;
        let i = rng.random_range(0..n as u64) as usize;
        self.get(i).cloned().ok_or(SynthError::NoSuchItem {
            what: "mesh",
            index: i,
            len: n,
        })
    }
}

/// A weighted draw from the corpus ([`Corpus::draw`]).
impl MeshProvider for Corpus {
    fn draw_mesh(&mut self, rng: &mut Pcg64Mcg) -> Result<Mesh, SynthError> {
        Ok(self.draw(rng)?)
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;
    use rand::SeedableRng;

    use super::*;

    #[test]
    fn lists_draw_uniformly_and_the_corpus_draws_meshes() {
        let meshes: Vec<Mesh> = (1..=3)
            .map(|i| Mesh::cuboid(Vec3::splat(i as f32)))
            .collect();
        let mut list = meshes.clone();
        let mut rng = Pcg64Mcg::seed_from_u64(0);
        let mut counts = [0usize; 3];
        for _ in 0..3000 {
            let m = list.draw_mesh(&mut rng).unwrap();
            counts[meshes.iter().position(|x| *x == m).unwrap()] += 1;
        }
        assert!(
            counts.iter().all(|&c| (900..1100).contains(&c)),
            "{counts:?}"
        );
        assert!(matches!(
            Vec::<Mesh>::new().draw_mesh(&mut rng),
            Err(SynthError::Config { .. })
        ));
        let mut corpus = Corpus::procedural();
        let m = corpus.draw_mesh(&mut rng).unwrap();
        assert!(m.validate().is_ok() && !m.triangles.is_empty());
    }
}
