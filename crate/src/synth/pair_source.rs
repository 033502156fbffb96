//! The trait of pair generators: training pairs one after another, or packed in batches.

use super::SynthError;
use super::batch::Batch;
use super::training_pair::TrainingPair;

/// Anything that makes training pairs one after another.
pub trait PairSource {
    /// The next pair.
    fn next_pair(&mut self) -> Result<TrainingPair, SynthError>;

    /// `b` pairs packed into a [`Batch`].
    fn next_batch(&mut self, b: usize) -> Result<Batch, SynthError> {
        let pairs = (0..b)
            .map(|_| self.next_pair())
            .collect::<Result<Vec<_>, _>>()?;
        Batch::from_pairs(&pairs)
    }
}
