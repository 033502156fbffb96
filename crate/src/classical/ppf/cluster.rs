//! Pose clustering (Drost et al. 2010): hypotheses in decreasing order of votes join the
//! first cluster whose seed pose is within the rotation and translation thresholds; a
//! cluster's score is the sum of its votes and its pose the vote-weighted mean.

use glam::{Quat, Vec3};

use super::vote::Hypothesis;
use crate::transform::RigidTransform;

/// A cluster of hypotheses.
#[derive(Clone, Debug)]
pub struct Cluster {
    pub pose: RigidTransform,
    pub votes: u32,
}

/// Clusters `hypotheses`, best first.
pub fn cluster(
    mut hypotheses: Vec<Hypothesis>,
    max_rotation_rad: f32,
    max_translation: f32,
) -> Vec<Cluster> {
    hypotheses.sort_by(|a, b| b.votes.cmp(&a.votes));
    struct Acc {
        seed: RigidTransform,
        q: Quat,
        t: Vec3,
        weight: f32,
        votes: u32,
    }
    let mut clusters: Vec<Acc> = Vec::new();
    for h in hypotheses {
        let hq = Quat::from_mat3(&h.pose.rotation);
        let joined = clusters.iter_mut().find(|c| {
            let (dr, dt) = c.seed.difference(&h.pose);
            dr.to_radians() <= max_rotation_rad && dt <= max_translation
        });
        let w = h.votes as f32;
        match joined {
            Some(c) => {
                let sq = if c.q.dot(hq) < 0.0 { -hq } else { hq };
                c.q = c.q + sq * w;
                c.t += h.pose.translation * w;
                c.weight += w;
                c.votes += h.votes;
            }
            None => clusters.push(Acc {
                seed: h.pose,
                q: hq * w,
                t: h.pose.translation * w,
                weight: w,
                votes: h.votes,
            }),
        }
    }
    let mut out: Vec<Cluster> = clusters
        .into_iter()
        .map(|c| {
            let pose = if c.weight > 0.0 && c.q.length() > 1e-6 {
                RigidTransform::from_quat(c.q.normalize(), c.t / c.weight)
            } else {
                c.seed
            };
            Cluster {
                pose,
                votes: c.votes,
            }
        })
        .collect();
    out.sort_by(|a, b| b.votes.cmp(&a.votes));
    out
}
