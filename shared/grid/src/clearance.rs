//! Distances to the nearest site up to a cap, kept up to date as sites come and go: a map that
//! changes in a few cells between updates recomputes only the rows and columns around them.
//!
//! The transform is [`crate::distance_transform`]'s (a column pass, then the lower envelope of
//! parabolas along each row), with both passes cut off at `max_cells`: a column's distance to
//! its nearest site is kept only up to the cap, and a cell's distance only up to the cap. So a
//! change of one site can alter distances only within `max_cells` rows of it in its column, and
//! those only within `max_cells` columns along their rows.

use crate::GridGeometry;
use crate::distance::edt_1d;

/// No site within the cap in the column.
const NONE: u16 = u16::MAX;

/// The largest cap in cells (the column distances are kept in 16 bits).
pub const MAX_CLEARANCE_CELLS: usize = 4096;

/// Distances in metres from each cell centre to the nearest site, the same as
/// [`crate::distance_transform`] up to `max_cells` cells (centre to centre) and
/// `f32::INFINITY` beyond.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearance {
    geometry: GridGeometry,
    max_cells: usize,
    /// Rows to the nearest site in the same column, `NONE` beyond `max_cells`.
    gap: Vec<u16>,
    dist_m: Vec<f32>,
}

/// A part of a row whose distances were recomputed: `(row, first column, end column)`.
pub type RowSpan = (usize, usize, usize);

/// The cells of `spans` on a grid `width` cells wide, as row-major indices.
pub fn span_cells(width: usize, spans: &[RowSpan]) -> impl Iterator<Item = usize> + '_ {
    spans.iter().flat_map(move |&(r, lo, hi)| r * width + lo..r * width + hi)
}

/// The scratch space of the row pass, sized for a whole row.
struct RowScratch {
    f: Vec<i64>,
    out: Vec<i64>,
    sites: Vec<usize>,
    v: Vec<usize>,
    z: Vec<(i64, i64)>,
}

impl RowScratch {
    fn new(width: usize) -> RowScratch {
        RowScratch {
            f: vec![0; width],
            out: vec![0; width],
            sites: Vec::with_capacity(width),
            v: vec![0; width],
            z: vec![(0, 1); width + 1],
        }
    }
}

impl Clearance {
    /// The cap that keeps every distance up to `max_m` exact: one cell more than `max_m` spans,
    /// at most [`MAX_CLEARANCE_CELLS`].
    pub fn cells_for(geometry: &GridGeometry, max_m: f64) -> usize {
        let cells = (max_m.max(0.0) / geometry.resolution_m).ceil();
        if cells.is_finite() { (cells as usize + 1).min(MAX_CLEARANCE_CELLS) } else { MAX_CLEARANCE_CELLS }
    }

    /// The distances to the cells where `is_site` is true, up to `max_cells` (at most
    /// [`MAX_CLEARANCE_CELLS`]).
    pub fn new(geometry: &GridGeometry, is_site: &[bool], max_cells: usize) -> Clearance {
        let (w, h) = (geometry.width, geometry.height);
        let max_cells = max_cells.min(MAX_CLEARANCE_CELLS);
        let mut clearance =
            Clearance { geometry: *geometry, max_cells, gap: vec![NONE; w * h], dist_m: vec![f32::INFINITY; w * h] };
        if w == 0 || h == 0 {
            return clearance;
        }
        let m = max_cells;
        // Rows to the nearest site in the column: below (the forward sweep), then above.
        let mut last = vec![usize::MAX; w];
        for r in 0..h {
            for c in 0..w {
                if is_site[r * w + c] {
                    last[c] = r;
                }
                if last[c] != usize::MAX && r - last[c] <= m {
                    clearance.gap[r * w + c] = (r - last[c]) as u16;
                }
            }
        }
        last.fill(usize::MAX);
        for r in (0..h).rev() {
            for c in 0..w {
                if is_site[r * w + c] {
                    last[c] = r;
                }
                if last[c] != usize::MAX && last[c] - r <= m {
                    let g = &mut clearance.gap[r * w + c];
                    *g = (*g).min((last[c] - r) as u16);
                }
            }
        }
        let mut scratch = RowScratch::new(w);
        for r in 0..h {
            clearance.recompute_row(r, 0, w, &mut scratch);
        }
        clearance
    }

    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }

    pub fn max_cells(&self) -> usize {
        self.max_cells
    }

    /// Metres to the nearest site per cell, `f32::INFINITY` beyond the cap.
    pub fn dist_m(&self) -> &[f32] {
        &self.dist_m
    }

    /// Follows a change of sites: `is_site` is the new state, `changed` every cell whose state
    /// differs from the one the distances were computed for. Returns the parts of rows whose
    /// distances were recomputed (every cell whose distance changed is in one); afterwards the
    /// distances equal [`Clearance::new`]'s for `is_site`.
    pub fn update(&mut self, is_site: &[bool], changed: &[usize]) -> Vec<RowSpan> {
        let (w, h) = (self.geometry.width, self.geometry.height);
        let m = self.max_cells;
        let mut by_column: Vec<(usize, usize)> =
            changed.iter().filter(|&&i| i < w * h).map(|&i| (i % w, i / w)).collect();
        by_column.sort_unstable();
        by_column.dedup();
        // The columns' distances change only within `m` rows of a changed site; each row that
        // changed keeps the range of its changed columns.
        let mut dirty: Vec<(usize, usize, usize)> = Vec::new();
        let (mut column, mut intervals) = (Vec::new(), Vec::new());
        let mut k = 0;
        while k < by_column.len() {
            let c = by_column[k].0;
            intervals.clear();
            while let Some(&(_, r)) = by_column.get(k).filter(|(kc, _)| *kc == c) {
                let (a, b) = (r.saturating_sub(m), (r + m).min(h - 1));
                match intervals.last_mut() {
                    Some((_, last_b)) if a <= *last_b + 1 => *last_b = b.max(*last_b),
                    _ => intervals.push((a, b)),
                }
                k += 1;
            }
            for &(a, b) in &intervals {
                self.recompute_column(is_site, c, a, b, &mut column);
                for (q, g) in (a..=b).zip(&column) {
                    if self.gap[q * w + c] != *g {
                        self.gap[q * w + c] = *g;
                        dirty.push((q, c, c));
                    }
                }
            }
        }
        dirty.sort_unstable();
        let mut rows: Vec<(usize, usize, usize)> = Vec::new();
        for (r, c0, c1) in dirty {
            match rows.last_mut() {
                Some(last) if last.0 == r => last.2 = last.2.max(c1),
                _ => rows.push((r, c0, c1)),
            }
        }
        // Along a row a column's change reaches `m` columns either way.
        let mut scratch = RowScratch::new(w);
        let mut spans = Vec::with_capacity(rows.len());
        for (r, c0, c1) in rows {
            let (lo, hi) = (c0.saturating_sub(m), (c1 + m + 1).min(w));
            self.recompute_row(r, lo, hi, &mut scratch);
            spans.push((r, lo, hi));
        }
        spans
    }

    /// The capped distances to the nearest site in column `c` for rows `a..=b`, into `out`.
    fn recompute_column(&self, is_site: &[bool], c: usize, a: usize, b: usize, out: &mut Vec<u16>) {
        let (w, h) = (self.geometry.width, self.geometry.height);
        let m = self.max_cells;
        out.clear();
        out.resize(b - a + 1, NONE);
        // A site farther than `m` rows from every row of `a..=b` cannot count.
        let (lo, hi) = (a.saturating_sub(m), (b + m).min(h - 1));
        let mut last = usize::MAX;
        for q in lo..=hi {
            if is_site[q * w + c] {
                last = q;
            }
            if q >= a && q <= b && last != usize::MAX && q - last <= m {
                out[q - a] = (q - last) as u16;
            }
        }
        last = usize::MAX;
        for q in (lo..=hi).rev() {
            if is_site[q * w + c] {
                last = q;
            }
            if q >= a && q <= b && last != usize::MAX && last - q <= m {
                out[q - a] = out[q - a].min((last - q) as u16);
            }
        }
    }

    /// Recomputes the distances of row `r` in columns `lo..hi` from the column distances within
    /// `m` columns of them: any site within the cap of a cell of the span is among them.
    fn recompute_row(&mut self, r: usize, lo: usize, hi: usize, s: &mut RowScratch) {
        let w = self.geometry.width;
        let m = self.max_cells;
        let (a, b) = (lo.saturating_sub(m), (hi + m).min(w));
        s.sites.clear();
        for c in a..b {
            let g = self.gap[r * w + c];
            if g != NONE {
                s.f[c - a] = i64::from(g) * i64::from(g);
                s.sites.push(c - a);
            }
        }
        let row = &mut self.dist_m[r * w + lo..r * w + hi];
        if s.sites.is_empty() {
            row.fill(f32::INFINITY);
            return;
        }
        edt_1d(&s.f[..b - a], &s.sites, &mut s.out[..b - a], &mut s.v, &mut s.z);
        let cap2 = (m * m) as i64;
        let resolution_m = self.geometry.resolution_m;
        for (dst, d2) in row.iter_mut().zip(&s.out[lo - a..hi - a]) {
            *dst = if *d2 > cap2 { f32::INFINITY } else { ((*d2 as f64).sqrt() * resolution_m) as f32 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance_transform;
    use proptest::prelude::*;

    fn sites_of(w: usize, h: usize, seed: u64, one_in: u64) -> Vec<bool> {
        (0..w * h)
            .map(|i| {
                let x =
                    seed.wrapping_mul(6364136223846793005).wrapping_add((i as u64).wrapping_mul(1442695040888963407));
                (x >> 40).is_multiple_of(one_in)
            })
            .collect()
    }

    #[test]
    fn up_to_the_cap_the_distances_are_the_transform_s_and_infinite_beyond() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 60, 45);
        let sites = sites_of(60, 45, 7, 97);
        let full = distance_transform(&g, &sites);
        let capped = Clearance::new(&g, &sites, 6);
        for (a, b) in full.iter().zip(capped.dist_m()) {
            if f64::from(*a) <= 6.0 * 0.05 + 1e-6 {
                assert_eq!(a, b);
            } else {
                assert!(b.is_infinite(), "{a} became {b}");
            }
        }
        assert!(capped.dist_m().iter().any(|d| d.is_infinite()) && capped.dist_m().iter().any(|d| *d > 0.2));
        assert!((7..=8).contains(&Clearance::cells_for(&g, 0.3)));
    }

    proptest! {
        #[test]
        fn an_update_gives_the_distances_computed_afresh(
            w in 1usize..40, h in 1usize..40, seed in any::<u64>(), flips in proptest::collection::vec(any::<u32>(), 0..30),
            max_cells in 1usize..9,
        ) {
            let g = GridGeometry::new(0.05, [0.0, 0.0], w, h);
            let mut sites = sites_of(w, h, seed, 23);
            let mut clearance = Clearance::new(&g, &sites, max_cells);
            let changed: Vec<usize> = flips.iter().map(|f| *f as usize % (w * h)).collect();
            for &i in &changed {
                sites[i] = !sites[i];
            }
            // A cell flipped twice is unchanged, and listed: the update must not care.
            let before = clearance.dist_m().to_vec();
            let spans = clearance.update(&sites, &changed);
            let fresh = Clearance::new(&g, &sites, max_cells);
            prop_assert_eq!(clearance.dist_m(), fresh.dist_m());
            prop_assert_eq!(&clearance, &fresh);
            for (i, (a, b)) in before.iter().zip(fresh.dist_m()).enumerate() {
                if a != b {
                    let (c, r) = (i % w, i / w);
                    prop_assert!(spans.iter().any(|&(sr, lo, hi)| sr == r && lo <= c && c < hi));
                }
            }
        }
    }
}
