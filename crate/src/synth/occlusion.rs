//! Occluders cut into a rendered view, as the other objects of a cluttered scene cut into the
//! target on real data (LM-O's objects are 20–100 % visible; the paper's renders are never
//! occluded).
//!
//! An occluder hides a chosen fraction of the silhouette's pixels exactly: either a half-plane
//! (an object in front covering one side; direction uniform in the image plane) or a disc
//! around a random silhouette pixel (an object in front of the middle). Both rank the pixels
//! by one scalar (the signed distance along the direction, the distance to the centre) and
//! hide the first `fraction · n`, so the hidden share does not depend on the silhouette's
//! shape. Off by default ([`OcclusionConfig::default`] draws no random numbers), so pairs made
//! without it are the pairs they always were.

use rand::Rng;

use super::pose::uniform;
use super::render_pair::RenderedView;
use super::{SynthError, check};

/// How often and how much a view is occluded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OcclusionConfig {
    /// Probability that a view gets an occluder. Default 0 (off).
    pub probability: f32,
    /// The hidden fraction of the silhouette, uniform in `[min_hidden, max_hidden]`. Default
    /// `[0.2, 0.8]`: most of LM-O's annotated instances are 20–100 % visible.
    pub min_hidden: f32,
    pub max_hidden: f32,
}

impl Default for OcclusionConfig {
    fn default() -> Self {
        Self {
            probability: 0.0,
            min_hidden: 0.2,
            max_hidden: 0.8,
        }
    }
}

/// The occluder's shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Occluder {
    /// Hides the pixels with the smallest `u·cos θ + v·sin θ`.
    HalfPlane { angle: f32 },
    /// Hides the pixels nearest to `(u, v)`.
    Disc { u: f32, v: f32 },
}

impl OcclusionConfig {
    /// Occluders with probability `p` and the default hidden range.
    pub fn with_probability(p: f32) -> Self {
        Self {
            probability: p,
            ..Self::default()
        }
    }

    pub fn is_active(&self) -> bool {
        self.probability > 0.0
    }

    /// Checks the probability and the range.
    pub fn validate(&self) -> Result<(), SynthError> {
        check(
            (0.0..=1.0).contains(&self.probability),
            "occlusion.probability",
            "must be in [0, 1]",
        )?;
        check(
            0.0 <= self.min_hidden && self.min_hidden <= self.max_hidden && self.max_hidden < 1.0,
            "occlusion.min_hidden/max_hidden",
            "must satisfy 0 <= min <= max < 1",
        )
    }

    /// Draws whether `view` is occluded and by what, and applies it: the hidden points leave
    /// the cloud (and their pixels the depth map). Returns the occluder and the hidden
    /// fraction, or `None` (nothing drawn when the config is off).
    pub fn apply(&self, view: &mut RenderedView, rng: &mut impl Rng) -> Option<(Occluder, f32)> {
        if !self.is_active() || view.pixels.is_empty() || rng.random::<f32>() >= self.probability {
            return None;
        }
        let fraction = uniform(rng, self.min_hidden, self.max_hidden);
        let occluder = if rng.random::<bool>() {
            Occluder::HalfPlane {
                angle: uniform(rng, 0.0, std::f32::consts::TAU),
            }
        } else {
            let (u, v) = view.pixels[rng.random_range(0..view.pixels.len())];
            Occluder::Disc {
                u: u as f32,
                v: v as f32,
            }
        };
        let keep = visible_after(&view.pixels, occluder, fraction);
        hide(view, &keep);
        Some((occluder, fraction))
    }
}

/// Which of `pixels` stay visible when `occluder` hides `fraction` of them (the lowest ranked
/// `round(fraction · n)`; ties broken by pixel order, so the result is deterministic).
pub fn visible_after(pixels: &[(u32, u32)], occluder: Occluder, fraction: f32) -> Vec<bool> {
    let rank = |&(u, v): &(u32, u32)| -> f32 {
        let (u, v) = (u as f32, v as f32);
        match occluder {
            Occluder::HalfPlane { angle } => u * angle.cos() + v * angle.sin(),
            Occluder::Disc { u: cu, v: cv } => (u - cu).hypot(v - cv),
        }
    };
    let mut order: Vec<usize> = (0..pixels.len()).collect();
    order.sort_by(|&a, &b| {
        rank(&pixels[a])
            .total_cmp(&rank(&pixels[b]))
            .then(a.cmp(&b))
    });
    let hidden =
        ((fraction.clamp(0.0, 1.0) * pixels.len() as f32).round() as usize).min(pixels.len());
    let mut keep = vec![true; pixels.len()];
    for &i in &order[..hidden] {
        keep[i] = false;
    }
    keep
}

/// Removes the points with `keep[i] == false` from the view's cloud and pixels and clears
/// their depth readings.
fn hide(view: &mut RenderedView, keep: &[bool]) {
    let width = view.depth.width;
    for (&(u, v), _) in view.pixels.iter().zip(keep).filter(|(_, k)| !**k) {
        if let Some(z) = view.depth.depth.get_mut(v as usize * width + u as usize) {
            *z = 0.0;
        }
    }
    let kept: Vec<usize> = (0..keep.len()).filter(|&i| keep[i]).collect();
    view.cloud = view.cloud.select(&kept);
    view.pixels = kept.iter().map(|&i| view.pixels[i]).collect();
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn square(n: u32) -> Vec<(u32, u32)> {
        (0..n).flat_map(|v| (0..n).map(move |u| (u, v))).collect()
    }

    #[test]
    fn half_plane_hides_the_chosen_share_on_the_chosen_side() {
        let px = square(20);
        // angle 0: rank by u, so the hidden pixels are the left columns.
        let keep = visible_after(&px, Occluder::HalfPlane { angle: 0.0 }, 0.25);
        assert_eq!(keep.iter().filter(|&&k| !k).count(), 100);
        for (&(u, _), &k) in px.iter().zip(&keep) {
            assert_eq!(k, u >= 5, "pixel column {u}");
        }
    }

    #[test]
    fn disc_hides_the_pixels_nearest_its_centre() {
        let px = square(21);
        let keep = visible_after(&px, Occluder::Disc { u: 10.0, v: 10.0 }, 0.1);
        let hidden: Vec<_> = px.iter().zip(&keep).filter(|(_, k)| !**k).collect();
        assert_eq!(hidden.len(), 44); // round(0.1 · 441)
        let worst_hidden = hidden
            .iter()
            .map(|((u, v), _)| (*u as f32 - 10.0).hypot(*v as f32 - 10.0))
            .fold(0.0, f32::max);
        let best_kept = px
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|((u, v), _)| (*u as f32 - 10.0).hypot(*v as f32 - 10.0))
            .fold(f32::INFINITY, f32::min);
        assert!(worst_hidden <= best_kept, "{worst_hidden} > {best_kept}");
    }

    #[test]
    fn config_is_checked_and_off_draws_nothing() {
        assert!(OcclusionConfig::with_probability(1.5).validate().is_err());
        let bad = OcclusionConfig {
            min_hidden: 0.6,
            max_hidden: 0.4,
            ..OcclusionConfig::with_probability(0.5)
        };
        assert!(bad.validate().is_err());
        assert!(OcclusionConfig::with_probability(0.5).validate().is_ok());
        let mut a = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let b = a.clone();
        let mut view = RenderedView {
            depth: crate::render::DepthMap {
                width: 2,
                height: 1,
                depth: vec![1.0, 1.0],
            },
            cloud: crate::cloud::PointCloud {
                points: vec![glam::Vec3::Z, glam::Vec3::Z],
                normals: None,
            },
            pixels: vec![(0, 0), (1, 0)],
            silhouette_pixels: 2,
            touches_border: false,
        };
        assert!(
            OcclusionConfig::default()
                .apply(&mut view, &mut a)
                .is_none()
        );
        assert_eq!(a, b, "the off config drew random numbers");
        assert_eq!(view.cloud.len(), 2);
    }
}
