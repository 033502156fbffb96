//! Depth images, pixel masks and their back-projection to point clouds.

use glam::Vec3;

use crate::camera::Intrinsics;
use crate::cloud::PointCloud;

/// A depth image of `width × height` raw sensor values, row-major (row 0 at the top);
/// metric depth = `raw × depth_scale` (BOP: millimetres with depth_scale 1.0). 0 = no reading.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u16>,
}

impl DepthImage {
    /// Checks that `data` holds exactly `width × height` values.
    pub fn check_len(&self) -> Result<(), DepthError> {
        // `checked_mul`: on wasm32 a 65536 × 65536 image would wrap to 0 pixels.
        if self.width.checked_mul(self.height) != Some(self.data.len()) {
            return Err(DepthError::DataLength {
                width: self.width,
                height: self.height,
                len: self.data.len(),
            });
        }
        Ok(())
    }
}

/// A binary mask (e.g. a BOP visibility mask), row-major like
/// [`DepthImage`]: `data[v * width + u]`, `true` = set. Re-exported as `io::Mask` (with its
/// PNG reader, [`crate::io::read_mask_png`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mask {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width × height` pixels, row-major.
    pub data: Vec<bool>,
}

impl Mask {
    /// A mask with every pixel set to `value`.
    pub fn filled(width: usize, height: usize, value: bool) -> Self {
        Self {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// Number of set pixels.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b).count()
    }

    /// Whether pixel (column `u`, row `v`) is set; `false` outside the mask.
    pub fn get(&self, u: usize, v: usize) -> bool {
        u < self.width && self.data.get(v * self.width + u).copied().unwrap_or(false)
    }
}

/// Why a depth image could not be back-projected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DepthError {
    #[error("depth image is {width}×{height} but holds {len} values (expected {})", width.saturating_mul(*height))]
    DataLength {
        width: usize,
        height: usize,
        len: usize,
    },
    #[error("mask is {mask_width}×{mask_height} but the depth image is {width}×{height}")]
    MaskSize {
        mask_width: usize,
        mask_height: usize,
        width: usize,
        height: usize,
    },
    #[error("mask is {width}×{height} but holds {len} values")]
    MaskLength {
        width: usize,
        height: usize,
        len: usize,
    },
    #[error("depth_scale is {0}; it must be finite and positive")]
    BadScale(f32),
}

/// Options of [`depth_to_points`]. Units: `depth_scale` converts raw values into the
/// metric unit of the output; `max_distance_from_median` is in that metric unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BackprojectOptions<'a> {
    /// Metric depth = raw × `depth_scale`. Default 1.0 (BOP: raw values are millimetres).
    pub depth_scale: f32,
    /// Only pixels set in this mask are used (same size as the image). Default `None`: all.
    pub mask: Option<&'a Mask>,
    /// Erode the mask by a `(2r+1)×(2r+1)` square before use (see [`erode`]). Default 0.
    pub erode_mask_px: u32,
    /// Drop points whose depth differs from the median depth of the kept points by more than
    /// this (the reference code uses the object's half extent). Default `None`: keep all.
    pub max_distance_from_median: Option<f32>,
}

impl Default for BackprojectOptions<'_> {
    fn default() -> Self {
        Self {
            depth_scale: 1.0,
            mask: None,
            erode_mask_px: 0,
            max_distance_from_median: None,
        }
    }
}

/// A back-projected cloud and, per point, the pixel `(u, v)` (column, row) it came from.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Backprojection {
    pub cloud: PointCloud,
    pub pixels: Vec<(u32, u32)>,
}

/// Back-projects a depth image into a camera-frame cloud (one point per used pixel, in
/// row-major pixel order). Zero depth is always skipped.
pub fn depth_to_points(
    depth: &DepthImage,
    k: &Intrinsics,
    options: &BackprojectOptions<'_>,
) -> Result<PointCloud, DepthError> {
    depth_to_points_with_pixels(depth, k, options).map(|b| b.cloud)
}

/// A pixel of a depth image: column `u`, row `v`, and its row-major index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pixel {
    pub u: u32,
    pub v: u32,
    pub index: usize,
}

/// The camera-frame point of every pixel whose metric depth is valid (finite and positive),
/// for a row-major image `width` pixels wide: the one back-projection of real depth
/// ([`depth_to_points`]: raw × scale, masked) and rendered depth (`synth`'s views of
/// [`crate::render::DepthMap`]).
pub fn backproject<'a>(
    width: usize,
    metric_depth: impl IntoIterator<Item = f32> + 'a,
    k: &'a Intrinsics,
) -> impl Iterator<Item = (Pixel, Vec3)> + 'a {
    let w = width.max(1);
    metric_depth
        .into_iter()
        .enumerate()
        .filter(|(_, z)| z.is_finite() && *z > 0.0)
        .map(move |(i, z)| {
            let (u, v) = (i % w, i / w);
            let pixel = Pixel {
                u: u as u32,
                v: v as u32,
                index: i,
            };
            (pixel, k.unproject(u as f32, v as f32, z))
        })
}

/// [`depth_to_points`], also returning the source pixel of every point.
pub fn depth_to_points_with_pixels(
    depth: &DepthImage,
    k: &Intrinsics,
    options: &BackprojectOptions<'_>,
) -> Result<Backprojection, DepthError> {
    depth.check_len()?;
    let (w, h) = (depth.width, depth.height);
    let scale = options.depth_scale;
    if !(scale.is_finite() && scale > 0.0) {
        return Err(DepthError::BadScale(scale));
    }
    let eroded;
    let mask = match options.mask {
        Some(m) => {
            check_mask(m, w, h)?;
            if options.erode_mask_px > 0 {
                eroded = erode(m, options.erode_mask_px);
                Some(&eroded.data)
            } else {
                Some(&m.data)
            }
        }
        None => None,
    };
    let mut out = Backprojection::default();
    let metric = depth.data.iter().enumerate().map(|(i, &raw)| {
        let masked_out = mask.is_some_and(|m| !m.get(i).copied().unwrap_or(false));
        if raw == 0 || masked_out {
            0.0
        } else {
            raw as f32 * scale
        }
    });
    for (pixel, p) in backproject(w, metric, k) {
        out.cloud.points.push(p);
        out.pixels.push((pixel.u, pixel.v));
    }
    if let Some(max_dev) = options.max_distance_from_median
        && let Some(med) = median(out.cloud.points.iter().map(|p| p.z).collect())
    {
        let keep = |p: &Vec3| (p.z - med).abs() <= max_dev;
        let flags: Vec<bool> = out.cloud.points.iter().map(keep).collect();
        let mut it = flags.iter();
        out.pixels.retain(|_| it.next().copied().unwrap_or(false));
        out.cloud.points.retain(keep);
    }
    Ok(out)
}

/// A warning when the intrinsics' principal point lies outside a `width`×`height` image: the
/// camera and the image probably do not belong together (a camera file of another
/// resolution, a resized image). Not an error: the intrinsics of a crop can put it anywhere.
pub fn principal_point_warning(k: &Intrinsics, width: usize, height: usize) -> Option<String> {
    let inside = |c: f32, size: usize| (0.0..=size as f32).contains(&c);
    (!(inside(k.cx, width) && inside(k.cy, height))).then(|| {
        format!(
            "the camera's principal point ({}, {}) lies outside the {width}×{height} depth \
             image: do the intrinsics belong to this image (same resolution)? Unless it is a \
             crop, the points are placed wrongly",
            k.cx, k.cy
        )
    })
}

fn check_mask(m: &Mask, width: usize, height: usize) -> Result<(), DepthError> {
    if m.width != width || m.height != height {
        return Err(DepthError::MaskSize {
            mask_width: m.width,
            mask_height: m.height,
            width,
            height,
        });
    }
    if m.data.len() != m.width * m.height {
        return Err(DepthError::MaskLength {
            width: m.width,
            height: m.height,
            len: m.data.len(),
        });
    }
    Ok(())
}

/// The element of rank ⌊n/2⌋ (the upper median for even `n`); `None` when empty.
pub fn median(mut values: Vec<f32>) -> Option<f32> {
    if values.is_empty() {
        return None;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f32::total_cmp);
    Some(*m)
}

/// Erosion by a `(2r+1)×(2r+1)` square: a pixel stays set when every pixel within
/// Chebyshev distance `radius_px` that lies inside the image is set. Pixels outside the
/// image count as set (OpenCV's `erode` border), so the image border does not erode.
/// O(pixels) for any radius. A mask whose data length is wrong comes back all unset (with
/// the length it had).
pub fn erode(mask: &Mask, radius_px: u32) -> Mask {
    let (w, h) = (mask.width, mask.height);
    if w.checked_mul(h) != Some(mask.data.len()) {
        return Mask {
            data: vec![false; mask.data.len()],
            ..*mask
        };
    }
    if radius_px == 0 || w == 0 || h == 0 {
        return mask.clone();
    }
    let r = radius_px as usize;
    // Horizontal pass, then vertical, each with running counts of unset pixels.
    let rows = min_filter_1d(&mask.data, w, h, r, 1, w);
    let data = min_filter_1d(&rows, h, w, r, w, 1);
    Mask {
        width: w,
        height: h,
        data,
    }
}

/// 1-D erosion of `lines` lines of `len` pixels; element `j` of line `l` is at
/// `l * line_stride + j * step`.
fn min_filter_1d(
    src: &[bool],
    len: usize,
    lines: usize,
    r: usize,
    step: usize,
    line_stride: usize,
) -> Vec<bool> {
    let mut out = vec![false; src.len()];
    let mut unset_prefix = vec![0u32; len + 1];
    for l in 0..lines {
        let base = l * line_stride;
        for j in 0..len {
            let set = src.get(base + j * step).copied().unwrap_or(false);
            unset_prefix[j + 1] = unset_prefix[j] + u32::from(!set);
        }
        for j in 0..len {
            let lo = j.saturating_sub(r);
            let hi = j.saturating_add(r).saturating_add(1).min(len);
            if let Some(o) = out.get_mut(base + j * step) {
                *o = unset_prefix[hi] == unset_prefix[lo];
            }
        }
    }
    out
}

#[cfg(test)]
mod tests;
