//! ICP from many starts, the best by view score, run whole or a slice of starts at a time:
//! `icp-multistart`'s start rotations, the verification of a learned method's hypotheses and
//! the `icp-flips` refinement are each one such search. Run in slices (the npm package's
//! job, [`SLICE`] starts per call), a caller reports progress and honours an abort between
//! slices; run whole ([`StartSearch::run`]), it is the same computation.

use super::refine::{PairIndex, refine_icp_with_index};
use super::{Prepared, RegisterError};
use crate::camera::Viewpoint;
use crate::registration::RegistrationResult;
use crate::transform::RigidTransform;

/// Starts refined per slice by the npm package's job: about 0.1–0.2 s in wasm on an LM-O
/// object (one ICP there is 10–20 ms), so an abort waits no longer than that.
pub const SLICE: usize = 8;

/// What a start whose ICP fails does to the search.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnFailure {
    /// The search fails with that error (a refinement, multi-start ICP).
    Stop,
    /// The start is passed over (verification: a hypothesis ICP cannot take is no answer).
    PassOver,
}

/// The best refinement so far.
#[derive(Clone, Debug, PartialEq)]
pub struct Best {
    /// Its start's index among the search's starts.
    pub index: usize,
    /// Its [`crate::registration::view_score`] at one voxel (−∞ for a score that is not a
    /// number).
    pub score: f32,
    pub result: RegistrationResult,
}

/// [`super::refine_icp`] from each start in turn, keeping the best by
/// [`crate::registration::view_score`] at one voxel (the first of equals); the k-d trees are
/// built once for all starts.
pub struct StartSearch {
    starts: Vec<RigidTransform>,
    next: usize,
    viewpoint: Viewpoint,
    on_failure: OnFailure,
    indices: PairIndex,
    best: Option<Best>,
}

impl StartSearch {
    /// A search over `starts` on `p`'s clouds; errors when the clouds cannot be indexed.
    pub fn new(
        p: &Prepared,
        starts: Vec<RigidTransform>,
        viewpoint: Viewpoint,
        on_failure: OnFailure,
    ) -> Result<Self, RegisterError> {
        Ok(StartSearch {
            indices: PairIndex::build(p)?,
            starts,
            next: 0,
            viewpoint,
            on_failure,
            best: None,
        })
    }

    /// Refines up to `n` more starts (`p` the clouds the search was made on); true when no
    /// start is left.
    pub fn step(&mut self, p: &Prepared, n: usize) -> Result<bool, RegisterError> {
        let end = self.next.saturating_add(n).min(self.starts.len());
        while self.next < end {
            let index = self.next;
            self.next += 1;
            let Some(start) = self.starts.get(index) else {
                break;
            };
            let result = match refine_icp_with_index(p, &self.indices.target, start, self.viewpoint)
            {
                Ok(r) => r,
                Err(_) if self.on_failure == OnFailure::PassOver => continue,
                Err(e) => return Err(e),
            };
            let score = self
                .indices
                .view_score(p, &result.target_from_source, self.viewpoint);
            let score = if score.is_nan() {
                f32::NEG_INFINITY
            } else {
                score
            };
            if self.best.as_ref().is_none_or(|b| score > b.score) {
                self.best = Some(Best {
                    index,
                    score,
                    result,
                });
            }
        }
        Ok(self.is_done())
    }

    /// Every start refined.
    pub fn is_done(&self) -> bool {
        self.next >= self.starts.len()
    }

    /// (starts refined, starts in all).
    pub fn progress(&self) -> (usize, usize) {
        (self.next.min(self.starts.len()), self.starts.len())
    }

    /// The rest of the search; its best refinement (`None` without a start, or when every
    /// start was passed over).
    pub fn run(mut self, p: &Prepared) -> Result<Option<Best>, RegisterError> {
        self.step(p, usize::MAX)?;
        Ok(self.best)
    }

    /// The best refinement of a finished search (see [`StartSearch::run`]).
    pub fn finish(self) -> Option<Best> {
        debug_assert!(self.is_done(), "a search finished with starts left");
        self.best
    }
}

/// The best refinement's result; [`RegisterError::Empty`] with `what` / `when` when there is
/// none (no start).
pub fn required(
    best: Option<Best>,
    what: &'static str,
    when: &'static str,
) -> Result<RegistrationResult, RegisterError> {
    best.map(|b| b.result)
        .ok_or(RegisterError::Empty { what, when })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::PointCloud;
    use crate::register::{RegisterOptions, prepare};
    use glam::{Mat3, Vec3};

    /// A bumpy patch of a sphere seen from the origin, and the model it is a view of.
    fn pair() -> (PointCloud, PointCloud, RigidTransform) {
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let (u, v) = (i as f32 / 39.0 - 0.5, j as f32 / 39.0 - 0.5);
                let z = 0.3 * (u * u + v * v) + 0.05 * (7.0 * u).sin() * (5.0 * v).cos();
                pts.push(Vec3::new(u, v, z));
            }
        }
        let model = PointCloud::new(pts);
        let gt = RigidTransform::new(Mat3::from_rotation_y(0.3), Vec3::new(0.1, 0.0, 2.0));
        let target = model.transformed(&gt);
        (model, target, gt)
    }

    fn starts(gt: &RigidTransform) -> Vec<RigidTransform> {
        (0..20)
            .map(|k| {
                let a = k as f32 * 0.3;
                RigidTransform::new(Mat3::from_rotation_z(a), Vec3::ZERO) * *gt
            })
            .collect()
    }

    #[test]
    fn slices_give_the_whole_search_and_count_their_starts() {
        let (model, target, gt) = pair();
        let p = prepare(&model, &target, &RegisterOptions::default()).unwrap();
        let s = starts(&gt);
        let whole = StartSearch::new(&p, s.clone(), Viewpoint::Origin, OnFailure::Stop)
            .unwrap()
            .run(&p)
            .unwrap()
            .unwrap();
        let mut sliced = StartSearch::new(&p, s, Viewpoint::Origin, OnFailure::Stop).unwrap();
        let mut calls = 0;
        let mut seen = Vec::new();
        while !sliced.step(&p, 3).unwrap() {
            calls += 1;
            seen.push(sliced.progress());
        }
        assert_eq!(
            calls, 6,
            "20 starts in slices of 3: 6 unfinished slices, then the last"
        );
        assert_eq!(seen.first(), Some(&(3, 20)));
        assert_eq!(sliced.progress(), (20, 20));
        let sliced = sliced.finish().unwrap();
        assert_eq!(sliced, whole, "slices must give the same best refinement");
        // Start 0 is the ground truth, which ICP holds (to the voxel grids' resampling of a
        // 1-unit patch): the best is there.
        let best = whole.result.target_from_source;
        let d = best.translation - gt.translation;
        assert!(d.length() < 0.02, "{d}");
        assert!(crate::transform::rotation_error_deg(best.rotation, gt.rotation) < 1.0);
    }

    #[test]
    fn an_empty_search_is_done_and_has_no_best() {
        let (model, target, _) = pair();
        let p = prepare(&model, &target, &RegisterOptions::default()).unwrap();
        let mut s = StartSearch::new(&p, Vec::new(), Viewpoint::Origin, OnFailure::Stop).unwrap();
        assert!(s.is_done());
        assert!(s.step(&p, SLICE).unwrap());
        assert_eq!(s.finish(), None);
    }
}
