//! Where the robot fits: the floor raster, its clearance regions, and whether a change splits
//! one.

use vantage_grid::{GridGeometry, distance_transform};

use crate::Footprint;

/// The obstacles of the floor (everything standing on it) on a raster: the cells a footprint
/// overlaps (so that no wall thinner than a cell slips between cell centres; lines of sight and
/// areas), and each cell centre's exact distance to the nearest footprint (what is reachable).
#[derive(Debug, Clone)]
pub(crate) struct FloorRaster {
    pub geometry: GridGeometry,
    pub occupied: Vec<bool>,
    /// The distance from each cell centre to the nearest footprint (0 inside one), metres; at
    /// most `horizon_m`.
    pub clearance: Vec<f64>,
    horizon_m: f64,
}

impl FloorRaster {
    /// An empty floor covering `[0, width_m] x [0, height_m]` (a partial last cell is kept), whose
    /// distances are exact up to `horizon_m`.
    pub fn new(width_m: f64, height_m: f64, resolution_m: f64, horizon_m: f64) -> FloorRaster {
        // The slack keeps 20 m / 0.05 m at 400 cells, as the ground-truth raster does.
        let w = (width_m / resolution_m - 1e-9).ceil().max(1.0) as usize;
        let h = (height_m / resolution_m - 1e-9).ceil().max(1.0) as usize;
        let geometry = GridGeometry::new(resolution_m, [0.0, 0.0], w, h);
        FloorRaster { geometry, occupied: vec![false; w * h], clearance: vec![horizon_m; w * h], horizon_m }
    }

    /// The cells that `f` overlaps (more than touches).
    pub fn cells_of(&self, f: &Footprint) -> Vec<usize> {
        let g = &self.geometry;
        let res = g.resolution_m;
        let (lo, hi) = f.aabb();
        let Some((c0, c1, r0, r1)) = self.window(lo, hi) else { return Vec::new() };
        let mut out = Vec::new();
        for row in r0..=r1 {
            for col in c0..=c1 {
                let cell = Footprint { center: g.cell_center(col, row), half_extents: [0.5 * res; 2], yaw_rad: 0.0 };
                if f.penetration(&cell) > 1e-9 {
                    out.push(g.index(col, row));
                }
            }
        }
        out
    }

    /// The columns and rows of the cells that meet the box `[lo, hi]`, clamped to the raster.
    fn window(&self, lo: [f64; 2], hi: [f64; 2]) -> Option<(usize, usize, usize, usize)> {
        let g = &self.geometry;
        let res = g.resolution_m;
        let range = |lo: f64, hi: f64, n: usize| {
            let first = (lo / res).floor().max(0.0);
            let last = ((hi / res).ceil() - 1.0).min(n as f64 - 1.0);
            (first <= last).then_some((first as usize, last as usize))
        };
        let (c0, c1) = range(lo[0], hi[0], g.width)?;
        let (r0, r1) = range(lo[1], hi[1], g.height)?;
        Some((c0, c1, r0, r1))
    }

    pub fn mark(&mut self, f: &Footprint) {
        for i in self.cells_of(f) {
            self.occupied[i] = true;
        }
        let (lo, hi) = f.aabb();
        let e = self.horizon_m;
        let Some((c0, c1, r0, r1)) = self.window([lo[0] - e, lo[1] - e], [hi[0] + e, hi[1] + e]) else { return };
        for row in r0..=r1 {
            for col in c0..=c1 {
                let i = self.geometry.index(col, row);
                let d = f.distance_to_point(self.geometry.cell_center(col, row));
                if d < self.clearance[i] {
                    self.clearance[i] = d;
                }
            }
        }
    }

    /// Marks the cells whose centres lie outside the polygon `poly` (even-odd rule) as occupied,
    /// at distance 0.
    pub fn mark_outside(&mut self, poly: &[[f64; 2]]) {
        let g = self.geometry;
        for i in 0..g.n_cells() {
            let p = g.index_center(i);
            let mut inside = false;
            for k in 0..poly.len() {
                let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                if (a[1] > p[1]) != (b[1] > p[1]) && p[0] < a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]) {
                    inside = !inside;
                }
            }
            if !inside {
                self.occupied[i] = true;
                self.clearance[i] = 0.0;
            }
        }
    }

    /// The distance from each cell centre to the nearest occupied cell's centre, metres.
    pub fn distance(&self) -> Vec<f32> {
        distance_transform(&self.geometry, &self.occupied)
    }

    /// Where a robot centre fits at `radius_m`: the cell centres farther than that from every
    /// footprint.
    pub fn free_at(&self, radius_m: f64) -> Vec<bool> {
        debug_assert!(radius_m < self.horizon_m);
        self.clearance.iter().map(|&d| d > radius_m).collect()
    }
}

/// Whether a cell is free for a robot centre at `clearance_m`, from a distance between cell
/// centres: the complement of `vantage_grid::inflate` (within the radius, tolerance included, is
/// blocked).
pub(crate) fn fits(distance_m: f32, clearance_m: f64) -> bool {
    f64::from(distance_m) > clearance_m + 1e-6
}

/// The connected regions of free cells: 8-connected, a diagonal step needing both cells beside
/// it (the rule of `vantage_grid`'s searches). Label 0 is blocked; regions are numbered from 1
/// in scan order.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Regions {
    pub label: Vec<u32>,
    /// Cells per label (`size[0]` counts blocked cells).
    pub size: Vec<usize>,
}

impl Regions {
    pub fn of(geometry: &GridGeometry, free: &[bool]) -> Regions {
        let (w, h) = (geometry.width as isize, geometry.height as isize);
        let mut label = vec![0u32; free.len()];
        let mut size = vec![free.iter().filter(|f| !**f).count()];
        let mut stack = Vec::new();
        for seed in 0..free.len() {
            if !free[seed] || label[seed] != 0 {
                continue;
            }
            let id = size.len() as u32;
            label[seed] = id;
            stack.push(seed);
            let mut n = 0usize;
            while let Some(i) = stack.pop() {
                n += 1;
                let (c, r) = ((i as isize) % w, (i as isize) / w);
                for (dc, dr) in [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)] {
                    let (nc, nr) = (c + dc, r + dr);
                    if nc < 0 || nr < 0 || nc >= w || nr >= h {
                        continue;
                    }
                    let j = (nr * w + nc) as usize;
                    if !free[j] || label[j] != 0 {
                        continue;
                    }
                    if dc != 0 && dr != 0 && !(free[(r * w + nc) as usize] && free[(nr * w + c) as usize]) {
                        continue;
                    }
                    label[j] = id;
                    stack.push(j);
                }
            }
            size.push(n);
        }
        Regions { label, size }
    }

    /// The label of the largest region (the first in scan order among equals); `None` when every
    /// cell is blocked.
    pub fn largest(&self) -> Option<u32> {
        let mut best: Option<(u32, usize)> = None;
        for (id, &n) in self.size.iter().enumerate().skip(1) {
            if best.is_none_or(|(_, b)| n > b) {
                best = Some((id as u32, n));
            }
        }
        best.map(|(id, _)| id)
    }

    /// Whether some region of `self` falls apart in `after` into two or more pieces of at least
    /// `min_cells` cells each (smaller pieces, pockets behind a new obstacle, are allowed).
    pub fn split_by(&self, after: &Regions, min_cells: usize) -> bool {
        // Cells per (region before, region after), counted over the cells free in both.
        let mut counts: std::collections::BTreeMap<(u32, u32), usize> = std::collections::BTreeMap::new();
        for (&b, &a) in self.label.iter().zip(&after.label) {
            if b != 0 && a != 0 {
                *counts.entry((b, a)).or_insert(0) += 1;
            }
        }
        let mut pieces: std::collections::BTreeMap<u32, usize> = std::collections::BTreeMap::new();
        for ((b, _), n) in counts {
            if n >= min_cells {
                *pieces.entry(b).or_insert(0) += 1;
            }
        }
        pieces.values().any(|&n| n >= 2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry(w: usize, h: usize) -> GridGeometry {
        GridGeometry::new(1.0, [0.0, 0.0], w, h)
    }

    #[test]
    fn regions_match_the_reach_of_the_grid_searches() {
        // Two rooms joined by a diagonal gap that a step cannot take (it cuts two corners), and
        // a third joined by a straight one.
        let rows = ["..#..#..", "..#..#..", "...#.#..", "..#.....", "..#..#.."];
        let (w, h) = (rows[0].len(), rows.len());
        let free: Vec<bool> = rows.iter().rev().flat_map(|r| r.chars().map(|c| c == '.')).collect();
        let g = geometry(w, h);
        let regions = Regions::of(&g, &free);
        let from_start = vantage_grid::dijkstra(&g, &free, &[0], None);
        for (i, d) in from_start.iter().enumerate() {
            assert_eq!(d.is_finite(), free[i] && regions.label[i] == regions.label[0], "cell {i}");
        }
        assert_eq!(regions.size.len() - 1, 2, "{regions:?}");
    }

    #[test]
    fn closing_a_door_splits_a_region_but_a_pocket_does_not() {
        let g = geometry(9, 3);
        let open = vec![true; 27];
        let before = Regions::of(&g, &open);
        let mut door = open.clone();
        for row in 0..3 {
            door[row * 9 + 4] = false;
        }
        assert!(before.split_by(&Regions::of(&g, &door), 3));
        // A pocket of one cell (the corner behind an obstacle) is smaller than the minimum.
        let mut pocket = open.clone();
        for i in [1, 9, 10] {
            pocket[i] = false;
        }
        assert!(!before.split_by(&Regions::of(&g, &pocket), 3));
        assert!(before.split_by(&Regions::of(&g, &pocket), 1));
    }

    #[test]
    fn a_footprint_marks_the_cells_it_overlaps_and_not_those_it_touches() {
        let mut floor = FloorRaster::new(2.0, 1.0, 0.25, 1.0);
        assert_eq!((floor.geometry.width, floor.geometry.height), (8, 4));
        // A thin wall between cell centres: x 0.7..1.3 overlaps columns 2..=5, y 0.45..0.55
        // rows 1 and 2.
        floor.mark(&Footprint { center: [1.0, 0.5], half_extents: [0.3, 0.05], yaw_rad: 0.0 });
        assert_eq!(floor.occupied.iter().filter(|o| **o).count(), 8);
        // Exactly on cell edges: x 0.25..0.5, y 0..0.25 is one cell.
        let mut floor = FloorRaster::new(2.0, 1.0, 0.25, 1.0);
        floor.mark(&Footprint { center: [0.375, 0.125], half_extents: [0.125, 0.125], yaw_rad: 0.0 });
        assert_eq!(floor.occupied.iter().filter(|o| **o).count(), 1);
        assert!(floor.occupied[1]);
        // Distances are exact, not between cell centres: cell (3, 0)'s centre is 0.375 m to the
        // right of the box's edge at x = 0.5.
        assert!((floor.clearance[3] - 0.375).abs() < 1e-12);
        assert_eq!(floor.clearance[1], 0.0);
    }
}
