//! Exact nearest neighbour within a fixed radius on a dense voxel grid: ICP's query.
//!
//! ICP asks one question per source point and iteration: the nearest target point, if it
//! lies within the correspondence distance `r`. With cells of edge `r`, every point within `r`
//! of a query lies in the 3 × 3 × 3 cells around the query's cell, so scanning those cells
//! answers exactly what the k-d tree answers (the nearest point, kept when within `r`), with
//! no tree descent: the points are sorted by cell (a counting sort), each cell is a range of
//! that array, and a query outside the grid's box returns at once. ICP asks instead for the
//! shell around a query ([`RadiusGrid::shell`]: every point a little farther than the
//! nearest), its neighbour list for the next iterations while the point stays close. (Cells
//! of edge r / 2, scanning up to 5 × 5 × 5 of them, were tried: 1.7× slower on the LM-O ICP
//! case — a quarter of the model's points have no neighbour within r and pay for every row.) small_gicp and KISS-ICP use voxel maps for the same reason (theirs
//! are approximate; this one is exact).
//!
//! The grid is dense over the points' bounding box, so it is only built when that box holds
//! at most [`MAX_CELLS`] cells ([`RadiusGrid::build`] returns `None` otherwise and callers
//! keep the k-d tree).

use glam::Vec3;

use super::Neighbour;

/// The most cells a grid may have (8 bytes each for the cell ranges).
pub const MAX_CELLS: usize = 1 << 22;

/// Points bucketed by cells of edge `radius` (see the module docs).
#[derive(Clone, Debug)]
pub struct RadiusGrid {
    radius: f32,
    inv_cell: f32,
    origin: Vec3,
    dims: [usize; 3],
    /// `starts[c] .. starts[c + 1]` indexes `points` / `indices` of cell `c`.
    starts: Vec<u32>,
    points: Vec<Vec3>,
    indices: Vec<u32>,
}

impl RadiusGrid {
    /// The grid of `points` for queries within `radius`; `None` when `radius` is not
    /// positive and finite, a point is not finite, there are no points or more than
    /// `u32::MAX`, or the bounding box would need more than [`MAX_CELLS`] cells.
    pub fn build(points: &[Vec3], radius: f32) -> Option<Self> {
        if !(radius.is_finite() && radius > 0.0)
            || points.is_empty()
            || points.len() > u32::MAX as usize
            || points.iter().any(|p| !p.is_finite())
        {
            return None;
        }
        let (lo, hi) = points.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        // Cells a little larger than the radius, so that rounding in the cell computation can
        // never put a point within the radius two cells away.
        let inv_cell = (1.0 - 1e-5) / radius;
        let extent = ((hi - lo) * inv_cell).floor();
        let mut dims = [0usize; 3];
        let mut cells = 1usize;
        for (d, e) in dims.iter_mut().zip(extent.to_array()) {
            if !(e < MAX_CELLS as f32) {
                return None;
            }
            *d = e as usize + 1;
            cells = cells.checked_mul(*d)?;
        }
        if cells > MAX_CELLS {
            return None;
        }
        let grid = RadiusGrid {
            radius,
            inv_cell,
            origin: lo,
            dims,
            starts: Vec::new(),
            points: Vec::new(),
            indices: Vec::new(),
        };
        let cell_of: Vec<usize> = points
            .iter()
            .map(|p| {
                let [x, y, z] = grid.cell_coords(*p);
                grid.flat(x as usize, y as usize, z as usize)
            })
            .collect();
        let mut starts = vec![0u32; cells + 1];
        for &c in &cell_of {
            starts[c + 1] += 1;
        }
        for c in 0..cells {
            starts[c + 1] += starts[c];
        }
        let mut next = starts.clone();
        let mut sorted = vec![Vec3::ZERO; points.len()];
        let mut indices = vec![0u32; points.len()];
        for (i, (&c, p)) in cell_of.iter().zip(points).enumerate() {
            let slot = next[c] as usize;
            next[c] += 1;
            sorted[slot] = *p;
            indices[slot] = i as u32;
        }
        Some(RadiusGrid {
            starts,
            points: sorted,
            indices,
            ..grid
        })
    }

    pub fn radius(&self) -> f32 {
        self.radius
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Integer cell coordinates of `p` relative to the origin, clamped to one cell beyond
    /// the grid on either side (a query farther out has no cell in reach either way).
    #[inline]
    fn cell_coords(&self, p: Vec3) -> [i64; 3] {
        let c = ((p - self.origin) * self.inv_cell).to_array();
        let mut out = [0i64; 3];
        for ((o, c), n) in out.iter_mut().zip(c).zip(self.dims) {
            // floor without libm's `floorf` call (not inlined on baseline x86-64): truncate,
            // then step down for negative non-integers.
            let c = c.clamp(-2.0, n as f32 + 1.0);
            let t = c as i64;
            *o = if (t as f32) > c { t - 1 } else { t };
        }
        out
    }

    fn flat(&self, x: usize, y: usize, z: usize) -> usize {
        (z * self.dims[1] + y) * self.dims[0] + x
    }

    /// The nearest point to `query` within the grid's radius (inclusive), with its index in
    /// the slice the grid was built from; among equally near points the lowest index.
    pub fn nearest_within(&self, query: Vec3) -> Option<Neighbour> {
        self.scan(query)
    }

    /// Every point near `query` — for a neighbour list that answers later queries from
    /// close by: fills `out` with `(squared distance, index)` of (at least) every point
    /// closer than the returned `reach`, at most `cap` of them, and returns `reach`. The
    /// scan reaches `b + 2·skin` or `radius + skin`, whichever is less (`b`: the nearest
    /// point's distance), cut to the edge of the scanned 3 × 3 × 3 block and, when more
    /// than `cap` points are that near, to the distance of the first one left out. So a
    /// query point `δ` away from `query` whose nearest point within the radius is no
    /// farther than `m` has that point in `out` when `m + δ < reach`. `reach` is 0 for a
    /// query that is not finite.
    pub fn shell(&self, query: Vec3, skin: f32, cap: usize, out: &mut Vec<(f32, u32)>) -> f32 {
        out.clear();
        if !query.is_finite() {
            return 0.0;
        }
        let r = self.radius;
        // The bound only shrinks as nearer points turn up, so a point or cell beyond it when
        // visited is beyond the final one too.
        let bound_for = |best_sq: f32| (best_sq.sqrt() + 2.0 * skin).min(r + skin).powi(2);
        let mut state = (f32::INFINITY, bound_for(f32::INFINITY), out);
        let Some(outside) = self.scan_block(
            query,
            &mut state,
            |s| s.1,
            |s, d, i| {
                if d <= s.1 {
                    s.2.push((d, i));
                    if d < s.0 {
                        s.0 = d;
                        s.1 = bound_for(d);
                    }
                }
            },
        ) else {
            return r; // no cell within one edge
        };
        let (_, bound, out) = state;
        let mut reach_sq = bound.min(outside);
        if out.len() > cap {
            // The `cap` nearest first; the next one bounds the rest.
            out.select_nth_unstable_by(cap, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            reach_sq = reach_sq.min(out[cap].0);
            out.truncate(cap);
        }
        reach_sq.sqrt()
    }

    /// The scan behind [`RadiusGrid::nearest_within`]. `best_i == u32::MAX`: nothing found
    /// yet, so a point at exactly the radius is taken (the radius is inclusive); afterwards
    /// equal distances go to the lower index.
    fn scan(&self, query: Vec3) -> Option<Neighbour> {
        if !query.is_finite() {
            return None;
        }
        let mut best = (self.radius * self.radius, u32::MAX);
        self.scan_block(
            query,
            &mut best,
            |b| b.0,
            |b, d, i| {
                if d < b.0 || (d == b.0 && i < b.1) {
                    *b = (d, i);
                }
            },
        )?;
        (best.1 != u32::MAX).then_some(Neighbour {
            index: best.1 as usize,
            distance_sq: best.0,
        })
    }

    /// Visits the 3 × 3 × 3 block of cells around the finite `query`: the query's own row
    /// first, then only the rows and cells whose slab is no farther than `bound(state)`
    /// (squared, read at each row), calling `visit(state, squared distance, index)` for every
    /// point in them. Returns a lower bound (squared) on the distance of every point not
    /// visited — the block's edge and the skipped cells — or `None` when no cell lies within
    /// one edge of the query.
    #[inline(always)]
    fn scan_block<S>(
        &self,
        query: Vec3,
        state: &mut S,
        bound: impl Fn(&S) -> f32,
        mut visit: impl FnMut(&mut S, f32, u32),
    ) -> Option<f32> {
        let edge = 1.0 / self.inv_cell;
        let rel = ((query - self.origin) * self.inv_cell).to_array();
        let cell = self.cell_coords(query);
        let mut outside = f32::INFINITY;
        // Per axis and offset −1 / 0 / +1: the neighbouring cell's index, if inside the grid,
        // and the squared distance from the query to that cell's slab (a lower bound of the
        // distance to any point in it).
        let mut slabs = [[None::<(usize, f32)>; 3]; 3];
        for a in 0..3 {
            let (ci, n) = (cell[a], self.dims[a] as i64);
            if ci < -1 || ci > n {
                return None;
            }
            let f = rel[a] - ci as f32;
            let gaps = [(f * edge).powi(2), 0.0, ((1.0 - f) * edge).powi(2)];
            outside = outside.min(((f + 1.0) * edge).powi(2).min(((2.0 - f) * edge).powi(2)));
            for (k, o) in [-1i64, 0, 1].into_iter().enumerate() {
                let c = ci + o;
                slabs[a][k] = (0..n).contains(&c).then_some((c as usize, gaps[k]));
            }
        }
        for kz in [1, 0, 2] {
            let Some((z, gz)) = slabs[2][kz] else {
                continue;
            };
            for ky in [1, 0, 2] {
                let Some((y, gy)) = slabs[1][ky] else {
                    continue;
                };
                let row = gz + gy;
                let limit = bound(state);
                let mut xs = slabs[0]
                    .iter()
                    .flatten()
                    .filter(|(_, gx)| {
                        let keep = row + gx <= limit;
                        if !keep {
                            outside = outside.min(row + gx);
                        }
                        keep
                    })
                    .map(|&(x, _)| x);
                let Some(x0) = xs.next() else { continue };
                let x1 = xs.last().unwrap_or(x0);
                // The row's cells x0..=x1 are one contiguous range of the sorted points.
                let (a, b) = (self.flat(x0, y, z), self.flat(x1, y, z));
                let (s, e) = (self.starts[a] as usize, self.starts[b + 1] as usize);
                for (p, &i) in self.points[s..e].iter().zip(&self.indices[s..e]) {
                    visit(state, (*p - query).length_squared(), i);
                }
            }
        }
        Some(outside)
    }
}

#[cfg(test)]
mod tests;
