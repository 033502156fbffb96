//! The point-pair feature of Drost et al. (2010), its quantisation, and the local frame
//! in which the rotation about the reference normal is measured.

use glam::{Quat, Vec3};

/// `F(m₁, m₂) = (‖d‖, ∠(n₁, d), ∠(n₂, d), ∠(n₁, n₂))` with `d = m₂ − m₁`; `None` when the
/// points coincide.
pub fn pair_feature(p1: Vec3, n1: Vec3, p2: Vec3, n2: Vec3) -> Option<[f32; 4]> {
    let d = p2 - p1;
    let dist = d.length();
    if !(dist > 1e-12) {
        return None;
    }
    let dn = d / dist;
    Some([dist, angle(n1, dn), angle(n2, dn), angle(n1, n2)])
}

fn angle(a: Vec3, b: Vec3) -> f32 {
    a.dot(b).clamp(-1.0, 1.0).acos()
}

/// Quantisation of features into hash keys: a distance step and an angle step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quantizer {
    pub distance_step: f32,
    pub angle_step: f32,
}

/// Values closer than this fraction of a step to a bin edge also vote in the neighbouring
/// bin (Vidal et al. 2018's neighbour voting against quantisation noise).
const EDGE: f32 = 0.25;

impl Quantizer {
    /// Bins per angle (angles lie in [0, π]).
    fn angle_bins(&self) -> u32 {
        (std::f32::consts::PI / self.angle_step).floor() as u32 + 1
    }

    fn pack(&self, q: [u32; 4]) -> u32 {
        let a = self.angle_bins() + 1;
        ((q[0] * a + q[1]) * a + q[2]) * a + q[3]
    }

    fn scaled(&self, f: &[f32; 4]) -> [f32; 4] {
        [
            f[0] / self.distance_step,
            f[1] / self.angle_step,
            f[2] / self.angle_step,
            f[3] / self.angle_step,
        ]
    }

    /// The key of the bin that holds `f`.
    pub fn key(&self, f: &[f32; 4]) -> u32 {
        let s = self.scaled(f);
        self.pack(s.map(|x| x.max(0.0) as u32))
    }

    /// The key of `f`'s bin and, per dimension where `f` lies near a bin edge, the
    /// neighbouring bins (1 to 16 keys), written into `out`.
    pub fn keys_with_neighbours(&self, f: &[f32; 4], out: &mut Vec<u32>) {
        out.clear();
        let s = self.scaled(f);
        let mut options = [[0u32; 2]; 4];
        let mut counts = [1usize; 4];
        for (d, &x) in s.iter().enumerate() {
            let x = x.max(0.0);
            let q = x as u32;
            let frac = x - q as f32;
            options[d][0] = q;
            if frac < EDGE && q > 0 {
                options[d][1] = q - 1;
                counts[d] = 2;
            } else if frac > 1.0 - EDGE {
                options[d][1] = q + 1;
                counts[d] = 2;
            }
        }
        for a in 0..counts[0] {
            for b in 0..counts[1] {
                for c in 0..counts[2] {
                    for e in 0..counts[3] {
                        out.push(self.pack([
                            options[0][a],
                            options[1][b],
                            options[2][c],
                            options[3][e],
                        ]));
                    }
                }
            }
        }
    }
}

/// The local frame of an oriented point: `x ↦ R (x − p)` with `R n = +x`.
#[derive(Clone, Copy, Debug)]
pub struct LocalFrame {
    pub rotation: Quat,
    pub origin: Vec3,
}

impl LocalFrame {
    pub fn new(p: Vec3, n: Vec3) -> Self {
        Self {
            rotation: Quat::from_rotation_arc(n.normalize_or(Vec3::X), Vec3::X),
            origin: p,
        }
    }

    /// The angle of `x` about the frame's x axis, `atan2(z, y)` in the frame.
    pub fn angle_of(&self, x: Vec3) -> f32 {
        let v = self.rotation * (x - self.origin);
        v.z.atan2(v.y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feature_is_invariant_to_rigid_motion() {
        let (p1, n1) = (Vec3::new(0.1, 0.2, 0.3), Vec3::new(0.0, 0.6, 0.8));
        let (p2, n2) = (Vec3::new(-0.4, 0.5, 0.1), Vec3::new(1.0, 0.0, 0.0));
        let f = pair_feature(p1, n1, p2, n2).unwrap();
        let q = Quat::from_axis_angle(Vec3::new(1.0, 2.0, -0.5).normalize(), 2.1);
        let t = Vec3::new(3.0, -1.0, 0.5);
        let g = pair_feature(q * p1 + t, q * n1, q * p2 + t, q * n2).unwrap();
        for (a, b) in f.iter().zip(&g) {
            assert!((a - b).abs() < 1e-5, "{f:?} vs {g:?}");
        }
        assert!(pair_feature(p1, n1, p1, n2).is_none());
    }

    #[test]
    fn neighbour_keys_include_the_own_bin_and_cover_edges() {
        let q = Quantizer {
            distance_step: 0.1,
            angle_step: 12f32.to_radians(),
        };
        let mut keys = Vec::new();
        // Mid-bin in every dimension: one key.
        let mid = [
            0.15,
            18f32.to_radians(),
            30f32.to_radians(),
            90f32.to_radians(),
        ];
        q.keys_with_neighbours(&mid, &mut keys);
        assert_eq!(keys, vec![q.key(&mid)]);
        // Near an edge in the distance: the value just across the edge shares a key.
        let near = [0.198, mid[1], mid[2], mid[3]];
        let across = [0.201, mid[1], mid[2], mid[3]];
        q.keys_with_neighbours(&near, &mut keys);
        assert_eq!(keys.len(), 2);
        assert!(keys.contains(&q.key(&near)) && keys.contains(&q.key(&across)));
        // Distinct bins give distinct keys (no packing collision at the maximum angle).
        let a = q.key(&[0.05, 0.0, 0.0, std::f32::consts::PI]);
        let b = q.key(&[0.05, 0.0, 12.1f32.to_radians(), 0.0]);
        assert_ne!(a, b);
    }

    #[test]
    fn frame_angle_measures_rotation_about_the_normal() {
        let (p, n) = (Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.0, 0.0, 1.0));
        let f = LocalFrame::new(p, n);
        let x = p + Vec3::new(0.5, 0.2, 0.1);
        // Rotating x about the normal through p by φ adds φ to its angle.
        let phi = 0.7f32;
        let r = Quat::from_axis_angle(n, phi);
        let y = p + r * (x - p);
        let d = f.angle_of(y) - f.angle_of(x);
        let d = (d + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU) - std::f32::consts::PI;
        assert!((d - phi).abs() < 1e-5, "{d}");
    }
}
