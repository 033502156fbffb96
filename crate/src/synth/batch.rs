//! Batches of training pairs as flat, row-major arrays (ready to become tensors).

use super::SynthError;
use super::training_pair::TrainingPair;
use crate::cloud::flatten;

/// `batch` pairs of `n` source and `m` target points.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Batch {
    /// `batch × n × 3` source points (normalised model frame).
    pub source: Vec<f32>,
    /// `batch × m × 3` target points (normalised target frame).
    pub target: Vec<f32>,
    /// `batch × (n + 1) × (m + 1)` label maps with the outlier bin row and column
    /// ([`super::Assignment::assignment_matrix`]), the input of the NLL loss.
    pub labels: Vec<f32>,
    /// `batch × 9`: `R` of `target_from_source`, row-major.
    pub rotation: Vec<f32>,
    /// `batch × 3`: `t` of `target_from_source`.
    pub translation: Vec<f32>,
    pub batch: usize,
    pub n: usize,
    pub m: usize,
}

impl Batch {
    /// Packs `pairs`, which must all have the sizes of the first (and assignments of the same
    /// shape as their clouds).
    pub fn from_pairs(pairs: &[TrainingPair]) -> Result<Self, SynthError> {
        let first = pairs.first().ok_or(SynthError::EmptyBatch)?;
        let (n, m) = (first.source.len(), first.target.len());
        for (index, p) in pairs.iter().enumerate() {
            let (pn, pm) = (p.source.len(), p.target.len());
            if (pn, pm) != (n, m) || (p.assignment.n(), p.assignment.m()) != (n, m) {
                return Err(SynthError::BatchShape {
                    index,
                    n: pn,
                    m: pm,
                    n0: n,
                    m0: m,
                });
            }
        }
        let b = pairs.len();
        let label_len = (n + 1) * (m + 1);
        let mut out = Batch {
            source: Vec::with_capacity(b * n * 3),
            target: Vec::with_capacity(b * m * 3),
            labels: vec![0.0; b * label_len],
            rotation: Vec::with_capacity(b * 9),
            translation: Vec::with_capacity(b * 3),
            batch: b,
            n,
            m,
        };
        for (p, labels) in pairs
            .iter()
            .zip(out.labels.chunks_exact_mut(label_len.max(1)))
        {
            out.source.extend(flatten(&p.source.points));
            out.target.extend(flatten(&p.target.points));
            p.assignment.write_matrix(labels);
            let (r, t) = p.target_from_source.to_row_major();
            out.rotation.extend(r);
            out.translation.extend(t);
        }
        Ok(out)
    }

    /// The batch cut into `parts` consecutive groups of pairs, as equal as can be (the first
    /// `batch % parts` one pair larger); fewer groups when there are fewer pairs, none empty.
    pub fn split(&self, parts: usize) -> Vec<Batch> {
        let parts = parts.clamp(1, self.batch.max(1));
        let (base, extra) = (self.batch / parts, self.batch % parts);
        let (n, m) = (self.n, self.m);
        let label_len = (n + 1) * (m + 1);
        let mut out = Vec::with_capacity(parts);
        let mut first = 0;
        for k in 0..parts {
            let b = base + usize::from(k < extra);
            let r = first..first + b;
            out.push(Batch {
                source: self.source[r.start * n * 3..r.end * n * 3].to_vec(),
                target: self.target[r.start * m * 3..r.end * m * 3].to_vec(),
                labels: self.labels[r.start * label_len..r.end * label_len].to_vec(),
                rotation: self.rotation[r.start * 9..r.end * 9].to_vec(),
                translation: self.translation[r.start * 3..r.end * 3].to_vec(),
                batch: b,
                n,
                m,
            });
            first = r.end;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::cloud::PointCloud;
    use crate::prep::{Normalisation, PairNormalisation};
    use crate::synth::Assignment;
    use crate::transform::RigidTransform;

    fn pair(n: usize, m: usize, matches: &[(usize, usize)]) -> TrainingPair {
        let cloud = |k: usize| PointCloud::new((0..k).map(|i| Vec3::splat(i as f32)).collect());
        let pose = RigidTransform::from_axis_angle(Vec3::Z, 0.5, Vec3::new(1.0, 2.0, 3.0));
        TrainingPair {
            source: cloud(n),
            target: cloud(m),
            target_from_source: pose,
            assignment: Assignment::from_pairs(n, m, matches.iter().copied()),
            normalisation: PairNormalisation::from_parts(
                Normalisation {
                    centre: Vec3::ZERO,
                    scale: 1.0,
                },
                Vec3::ZERO,
            ),
            camera_from_model: pose,
            source_voxels: n,
            target_voxels: m,
            voxel_size: 0.0,
            viewpoint: crate::camera::Viewpoint::Unknown,
            depth: None,
        }
    }

    #[test]
    fn packs_row_major_arrays_and_checks_shapes() {
        let b = Batch::from_pairs(&[pair(3, 2, &[(0, 1)]), pair(3, 2, &[(2, 0), (1, 0)])]).unwrap();
        assert_eq!((b.batch, b.n, b.m), (2, 3, 2));
        assert_eq!(b.source.len(), 18);
        assert_eq!(&b.target[3..6], &[1.0, 1.0, 1.0]);
        // Pair 1: (2, 0) matched, (1, 0) ignored (column 0 taken); rows 0, 1 and column 1 in the bin.
        #[rustfmt::skip]
        let second = [
            0.0, 0.0, 1.0,
            0.0, 0.0, 1.0,
            1.0, 0.0, 0.0,
            0.0, 1.0, 0.0,
        ];
        assert_eq!(&b.labels[12..], &second);
        assert_eq!(b.labels[1], 1.0);
        let (r, t) = pair(1, 1, &[]).target_from_source.to_row_major();
        assert_eq!((&b.rotation[9..], &b.translation[3..]), (&r[..], &t[..]));
        assert_eq!(Batch::from_pairs(&[]), Err(SynthError::EmptyBatch));
        let mixed = Batch::from_pairs(&[pair(3, 2, &[]), pair(3, 3, &[])]);
        assert_eq!(
            mixed,
            Err(SynthError::BatchShape {
                index: 1,
                n: 3,
                m: 3,
                n0: 3,
                m0: 2
            })
        );
    }

    #[test]
    fn split_parts_pack_as_their_pairs_would() {
        let pairs: Vec<TrainingPair> = (0..5).map(|k| pair(3, 2, &[(k % 3, k % 2)])).collect();
        let whole = Batch::from_pairs(&pairs).unwrap();
        let parts = whole.split(2);
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0], Batch::from_pairs(&pairs[..3]).unwrap());
        assert_eq!(parts[1], Batch::from_pairs(&pairs[3..]).unwrap());
        assert_eq!(whole.split(1), vec![whole.clone()]);
        // More parts than pairs: one pair each; zero parts: the whole batch.
        assert_eq!(whole.split(9).len(), 5);
        assert!(whole.split(9).iter().all(|b| b.batch == 1));
        assert_eq!(whole.split(0), vec![whole]);
    }
}
