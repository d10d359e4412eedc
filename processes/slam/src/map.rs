//! The occupancy map SLAM builds and matches against: a pyramid of log-odds grids at the map
//! resolution and at 2, 4, ... times coarser, all updated by every integrated scan (as in Hector
//! SLAM), so that no derived matching map has to be maintained.
//!
//! A cell holds its log-odds quantised to [`LOG_ODDS_QUANTUM`] in a `u16`: 0 means never
//! observed, `q >= 1` means log-odds `log_odds_min + (q - 1) * LOG_ODDS_QUANTUM`. Clamping is
//! the range of `q`. Tables indexed by `q` give the value the matcher reads and the 0..100
//! occupancy of the published grid, so neither the update nor the matcher computes an
//! exponential.
//!
//! All levels share the origin; the fine level's width and height are multiples of
//! `2^(n_levels - 1)`, so that every level covers exactly the same rectangle. The map grows in
//! chunks when a scan reaches beyond it, up to a maximum size per axis.
//!
//! The origin is chosen so that fine cell *centres* lie on multiples of the resolution. A hit
//! marks the cell containing the endpoint, and the matcher's interpolated map peaks at that
//! cell's centre: a surface on a cell edge, where range noise splits the endpoints between two
//! cells, is the worst case (a bias of half a cell into the wall), a surface through cell
//! centres the best. Buildings and their floor plans put walls on round coordinates: with cell
//! edges there, a 120 s drive through environment A ends about 3 cm off (the whole map moved by
//! half a cell), with cell centres there 0.4 cm. (A mean hit position per cell, read back by the
//! matcher, halved the first, doubled the second and did not help on the Intel log.)

use vantage_grid::{Grid, GridGeometry, trace_line};

/// The resolution of the stored log-odds.
pub const LOG_ODDS_QUANTUM: f64 = 0.01;

/// The value of a never observed cell.
pub(crate) const UNOBSERVED: u16 = 0;

/// How the map is laid out, updated and read: the parts of the configuration the map needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MapParams {
    pub resolution_m: f64,
    pub n_levels: usize,
    pub initial_size_m: f64,
    pub growth_chunk_m: f64,
    pub max_size_m: f64,
    pub log_odds_hit: f64,
    pub log_odds_miss: f64,
    pub log_odds_min: f64,
    pub log_odds_max: f64,
    /// Cells with an occupancy probability at or below this count as free (free area).
    pub free_probability: f64,
}

/// The per-value tables and update steps of the quantised log-odds.
#[derive(Debug, Clone)]
struct Tables {
    /// The value of log-odds 0 (the prior), where a first observation starts.
    q_prior: i32,
    q_max: i32,
    hit: i32,
    miss: i32,
    /// Values at or below this (and not unobserved) are free.
    q_free_max: u16,
    /// What the matcher reads: `max(0, 2 p - 1)`, 0 for unobserved and free cells.
    match_value: Vec<f32>,
    /// The 0..100 occupancy, -1 for unobserved.
    occupancy: Vec<i8>,
}

impl Tables {
    fn new(p: &MapParams) -> Tables {
        let q_of = |l: f64| 1 + ((l - p.log_odds_min) / LOG_ODDS_QUANTUM).round() as i32;
        let q_max = q_of(p.log_odds_max);
        let mut match_value = vec![0.0f32; q_max as usize + 1];
        let mut occupancy = vec![-1i8; q_max as usize + 1];
        let mut q_free_max = 0u16;
        for q in 1..=q_max {
            let l = p.log_odds_min + f64::from(q - 1) * LOG_ODDS_QUANTUM;
            let prob = 1.0 - 1.0 / (1.0 + l.exp());
            match_value[q as usize] = (2.0 * prob - 1.0).max(0.0) as f32;
            occupancy[q as usize] = (100.0 * prob).round().clamp(0.0, 100.0) as i8;
            if prob <= p.free_probability {
                q_free_max = q as u16;
            }
        }
        Tables {
            q_prior: q_of(0.0),
            q_max,
            hit: (p.log_odds_hit / LOG_ODDS_QUANTUM).round() as i32,
            miss: (p.log_odds_miss / LOG_ODDS_QUANTUM).round() as i32,
            q_free_max,
            match_value,
            occupancy,
        }
    }

    fn apply(&self, q: u16, delta: i32) -> u16 {
        let base = if q == UNOBSERVED { self.q_prior } else { i32::from(q) };
        (base + delta).clamp(1, self.q_max) as u16
    }

    fn is_free(&self, q: u16) -> bool {
        q != UNOBSERVED && q <= self.q_free_max
    }
}

/// One level of the pyramid.
#[derive(Debug, Clone)]
pub(crate) struct Level {
    pub geometry: GridGeometry,
    pub cells: Vec<u16>,
    /// The scan that last updated each cell, so that one scan updates a cell at most once.
    stamps: Vec<u32>,
}

impl Level {
    fn new(geometry: GridGeometry) -> Level {
        Level { geometry, cells: vec![UNOBSERVED; geometry.n_cells()], stamps: vec![0; geometry.n_cells()] }
    }
}

/// What a known map says about a cell, in the order in which a coarse cell takes the strongest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Prior {
    Unknown,
    Free,
    Occupied,
}

/// A scan to integrate, in the map frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ScanRays<'a> {
    /// Where the beams start.
    pub origin: [f64; 2],
    /// Endpoints of beams that hit something: the cell is hit, the cells before it are free.
    pub hits: &'a [[f64; 2]],
    /// Endpoints of beams that only clear: every cell up to and including the endpoint is free.
    pub clears: &'a [[f64; 2]],
}

/// The multi-resolution occupancy map.
#[derive(Debug, Clone)]
pub(crate) struct OccupancyMap {
    params: MapParams,
    tables: Tables,
    levels: Vec<Level>,
    /// Fine cells per chunk of growth, a multiple of `align`.
    chunk_cells: usize,
    /// The largest fine width and height, a multiple of `align`.
    max_cells: usize,
    /// `2^(n_levels - 1)`: fine cells per coarsest cell.
    align: usize,
    n_free: usize,
    n_scans: u32,
}

fn round_up(n: usize, multiple: usize) -> usize {
    n.div_ceil(multiple) * multiple
}

/// The first and last column (`columns`) or row of `level` holding an observed cell.
fn observed_span(level: &Level, columns: bool) -> Option<(usize, usize)> {
    let g = level.geometry;
    let (mut first, mut last) = (usize::MAX, 0);
    for (i, q) in level.cells.iter().enumerate() {
        if *q != UNOBSERVED {
            let (c, r) = (i % g.width, i / g.width);
            let k = if columns { c } else { r };
            first = first.min(k);
            last = last.max(k);
        }
    }
    (first != usize::MAX).then_some((first, last))
}

impl OccupancyMap {
    /// A map of `initial_size_m` square centred on `center`, its origin on a multiple of the
    /// coarsest resolution.
    pub fn new(params: &MapParams, center: [f64; 2]) -> OccupancyMap {
        let align = 1usize << (params.n_levels - 1);
        let coarse = params.resolution_m * align as f64;
        let max_cells = ((params.max_size_m / params.resolution_m + 1e-6) as usize / align * align).max(align);
        let chunk_cells = round_up(((params.growth_chunk_m / params.resolution_m).round() as usize).max(1), align);
        let n = round_up(((params.initial_size_m / params.resolution_m).ceil() as usize).max(1), align).min(max_cells);
        let half = 0.5 * n as f64 * params.resolution_m;
        // Cell centres, not cell edges, on multiples of the resolution (see the module doc).
        let shift = 0.5 * params.resolution_m;
        let origin = [
            ((center[0] - half) / coarse).round() * coarse - shift,
            ((center[1] - half) / coarse).round() * coarse - shift,
        ];
        let mut map = OccupancyMap {
            params: *params,
            tables: Tables::new(params),
            levels: Vec::new(),
            chunk_cells,
            max_cells,
            align,
            n_free: 0,
            n_scans: 0,
        };
        map.levels = (0..params.n_levels).map(|l| Level::new(map.level_geometry(origin, n, n, l))).collect();
        map
    }

    fn level_geometry(&self, origin: [f64; 2], width: usize, height: usize, level: usize) -> GridGeometry {
        let f = 1usize << level;
        GridGeometry::new(self.params.resolution_m * f as f64, origin, width / f, height / f)
    }

    pub fn levels(&self) -> &[Level] {
        &self.levels
    }

    pub fn geometry(&self) -> GridGeometry {
        self.levels[0].geometry
    }

    pub fn match_table(&self) -> &[f32] {
        &self.tables.match_value
    }

    pub fn n_free(&self) -> usize {
        self.n_free
    }

    /// The fine level's raw value at a cell (tests).
    #[cfg(test)]
    pub fn raw(&self, col: usize, row: usize) -> u16 {
        let g = self.levels[0].geometry;
        self.levels[0].cells[g.index(col, row)]
    }

    /// The log-odds of a raw value, `None` when unobserved.
    #[cfg(test)]
    pub fn log_odds(&self, q: u16) -> Option<f64> {
        (q != UNOBSERVED).then(|| self.params.log_odds_min + f64::from(q - 1) * LOG_ODDS_QUANTUM)
    }

    /// The fine level as ROS occupancy: -1 unknown, 0..100 the occupancy probability in percent.
    pub fn occupancy(&self) -> Grid<i8> {
        let level = &self.levels[0];
        Grid {
            geometry: level.geometry,
            cells: level.cells.iter().map(|q| self.tables.occupancy[usize::from(*q)]).collect(),
        }
    }

    /// Writes the fine level's occupancy into `out` (exactly `n_cells` long).
    pub fn occupancy_into(&self, out: &mut [i8]) {
        for (o, q) in out.iter_mut().zip(&self.levels[0].cells) {
            *o = self.tables.occupancy[usize::from(*q)];
        }
    }

    /// Grows the map (in chunks, up to the maximum size) so that it contains `[min, max]`.
    /// At the maximum size on an axis, the never observed cells at the far side are given up
    /// (in whole coarse cells) to make room: the map starts as a square centred on the first
    /// pose, and a building as long as the cap, entered at one end, must not lose its far end
    /// to the empty half square behind the start. Returns true when the map changed.
    pub fn ensure_contains(&mut self, min: [f64; 2], max: [f64; 2]) -> bool {
        let g = self.levels[0].geometry;
        let (c0, r0) = g.world_to_cell_unchecked(min);
        let (c1, r1) = g.world_to_cell_unchecked(max);
        let (chunk, align, max_cells) = (self.chunk_cells, self.align, self.max_cells);
        // The new extent on one axis, in the old cells: `[start, end)`.
        let span = |below: i64, above: i64, size: usize, observed: &dyn Fn() -> Option<(usize, usize)>| {
            let lo_need = if below < 0 { round_up((-below) as usize, chunk) } else { 0 };
            let hi_need = if above >= size as i64 { round_up((above - size as i64 + 1) as usize, chunk) } else { 0 };
            // Within the cap: as much as fits, in whole coarse cells, the low side first.
            let room = max_cells.saturating_sub(size);
            let lo = lo_need.min(room) / align * align;
            let hi = hi_need.min(room - lo) / align * align;
            let (mut start, mut end) = (-(lo as i64), (size + hi) as i64);
            let clipped = (hi < hi_need && lo_need == 0) || (lo < lo_need && hi_need == 0);
            if clipped && let Some((first, last)) = observed() {
                if hi < hi_need {
                    let shed = (first / align * align).min(round_up(hi_need - hi, align)) as i64;
                    (start, end) = (start + shed, end + shed);
                } else {
                    let shed = ((size - 1 - last) / align * align).min(round_up(lo_need - lo, align)) as i64;
                    (start, end) = (start - shed, end - shed);
                }
            }
            (start, end)
        };
        let fine = &self.levels[0];
        let (col0, col1) = span(c0, c1, g.width, &|| observed_span(fine, true));
        let (row0, row1) = span(r0, r1, g.height, &|| observed_span(fine, false));
        if (col0, col1, row0, row1) == (0, g.width as i64, 0, g.height as i64) {
            return false;
        }
        let res = self.params.resolution_m;
        let origin = [g.origin[0] + col0 as f64 * res, g.origin[1] + row0 as f64 * res];
        let (width, height) = ((col1 - col0) as usize, (row1 - row0) as usize);
        for l in 0..self.levels.len() {
            let f = 1i64 << l;
            let new_geometry = self.level_geometry(origin, width, height, l);
            let old = &self.levels[l];
            let mut moved = Level::new(new_geometry);
            // Old cell (c, r) is new cell (c - dc, r - dr); the overlap is copied row by row.
            let (dc, dr) = (col0 / f, row0 / f);
            let (ow, oh) = (old.geometry.width as i64, old.geometry.height as i64);
            let (nw, nh) = (new_geometry.width as i64, new_geometry.height as i64);
            let (c_lo, c_hi) = (dc.max(0), (dc + nw).min(ow));
            for row in dr.max(0)..(dr + nh).min(oh) {
                let src = (row * ow + c_lo) as usize;
                let dst = ((row - dr) * nw + c_lo - dc) as usize;
                let n = (c_hi - c_lo).max(0) as usize;
                moved.cells[dst..dst + n].copy_from_slice(&old.cells[src..src + n]);
            }
            self.levels[l] = moved;
        }
        true
    }

    /// Sets every level from a known map (`Prior` per fine cell, row-major like the fine
    /// level): occupied cells at the clamp's top, free cells at its bottom, unknown cells left
    /// unobserved. A coarse cell is occupied when any of its fine cells is, else free when any is.
    pub fn set_prior(&mut self, prior: &[Prior]) {
        let q_max = self.tables.q_max as u16;
        let fine = self.levels[0].geometry;
        for (l, level) in self.levels.iter_mut().enumerate() {
            let f = 1usize << l;
            let g = level.geometry;
            for row in 0..g.height {
                for col in 0..g.width {
                    let mut class = Prior::Unknown;
                    for fr in row * f..(row * f + f).min(fine.height) {
                        for fc in col * f..(col * f + f).min(fine.width) {
                            class = class.max(prior[fine.index(fc, fr)]);
                        }
                    }
                    level.cells[g.index(col, row)] = match class {
                        Prior::Unknown => UNOBSERVED,
                        Prior::Free => 1,
                        Prior::Occupied => q_max,
                    };
                }
            }
        }
        self.n_free = self.levels[0].cells.iter().filter(|q| self.tables.is_free(**q)).count();
    }

    /// Integrates one scan into every level: each cell is updated at most once, hits first.
    pub fn integrate(&mut self, rays: &ScanRays) {
        self.n_scans = self.n_scans.wrapping_add(1).max(1);
        let stamp = self.n_scans;
        let tables = &self.tables;
        for (l, level) in self.levels.iter_mut().enumerate() {
            let g = level.geometry;
            let cells = &mut level.cells;
            let stamps = &mut level.stamps;
            let mut n_free = self.n_free;
            let mut update = |index: usize, delta: i32| {
                if stamps[index] == stamp {
                    return;
                }
                stamps[index] = stamp;
                let old = cells[index];
                let new = tables.apply(old, delta);
                cells[index] = new;
                if l == 0 {
                    n_free = n_free + usize::from(tables.is_free(new)) - usize::from(tables.is_free(old));
                }
            };
            let origin = g.world_to_cell_unchecked(rays.origin);
            for p in rays.hits {
                let (c, r) = g.world_to_cell_unchecked(*p);
                if g.contains(c, r) {
                    update(g.index(c as usize, r as usize), tables.hit);
                }
            }
            for (ends, include_end) in [(rays.hits, false), (rays.clears, true)] {
                for p in ends {
                    let end = g.world_to_cell_unchecked(*p);
                    trace_line(origin, end, |c, r| {
                        if (c, r) == end && !include_end {
                            return false;
                        }
                        if !g.contains(c, r) {
                            // The grid is convex: a ray that has left it does not come back.
                            return false;
                        }
                        update(g.index(c as usize, r as usize), tables.miss);
                        true
                    });
                }
            }
            if l == 0 {
                self.n_free = n_free;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> MapParams {
        MapParams {
            resolution_m: 0.05,
            n_levels: 3,
            initial_size_m: 4.0,
            growth_chunk_m: 1.0,
            max_size_m: 8.0,
            log_odds_hit: 0.85,
            log_odds_miss: -0.4,
            log_odds_min: -2.0,
            log_odds_max: 3.5,
            free_probability: 0.25,
        }
    }

    #[test]
    fn log_odds_are_clamped_at_both_ends() {
        let p = params();
        let mut map = OccupancyMap::new(&p, [0.0, 0.0]);
        let hit = [[1.025, 0.025]];
        for _ in 0..50 {
            map.integrate(&ScanRays { origin: [0.025, 0.025], hits: &hit, clears: &[] });
        }
        let g = map.geometry();
        let (hc, hr) = g.world_to_cell(hit[0]).expect("inside");
        let (fc, fr) = g.world_to_cell([0.525, 0.025]).expect("inside");
        let l_hit = map.log_odds(map.raw(hc, hr)).expect("observed");
        let l_free = map.log_odds(map.raw(fc, fr)).expect("observed");
        assert!((l_hit - p.log_odds_max).abs() < 1e-9, "{l_hit}");
        assert!((l_free - p.log_odds_min).abs() < 1e-9, "{l_free}");
        // One more observation of the opposite kind moves a clamped cell by one step only.
        map.integrate(&ScanRays { origin: [0.025, 0.025], hits: &[], clears: &[[1.5, 0.025]] });
        let l_after = map.log_odds(map.raw(hc, hr)).expect("observed");
        assert!((l_after - (p.log_odds_max + p.log_odds_miss)).abs() < 1e-9, "{l_after}");
        let occupancy = map.occupancy();
        assert_eq!(occupancy.cells[g.index(fc, fr)], 12);
        assert_eq!(*occupancy.get(0, 0).expect("corner"), -1);
    }

    #[test]
    fn a_cell_is_updated_once_per_scan_and_hits_win() {
        let mut map = OccupancyMap::new(&params(), [0.0, 0.0]);
        // Two beams: one ends at the cell the other passes through.
        let hits = [[0.525, 0.025], [1.025, 0.025]];
        map.integrate(&ScanRays { origin: [0.025, 0.025], hits: &hits, clears: &[] });
        let g = map.geometry();
        let (c, r) = g.world_to_cell(hits[0]).expect("inside");
        assert_eq!(map.log_odds(map.raw(c, r)).map(|l| (l * 100.0).round()), Some(85.0));
        let (c, r) = g.world_to_cell([0.275, 0.025]).expect("inside");
        assert_eq!(map.log_odds(map.raw(c, r)).map(|l| (l * 100.0).round()), Some(-40.0));
    }

    #[test]
    fn growth_keeps_content_in_place_and_respects_the_cap() {
        let mut map = OccupancyMap::new(&params(), [0.0, 0.0]);
        let g0 = map.geometry();
        assert_eq!((g0.width, g0.height), (80, 80));
        map.integrate(&ScanRays { origin: [0.0, 0.0], hits: &[[1.0, 1.0]], clears: &[] });
        let before = map.occupancy();
        assert!(map.ensure_contains([-2.5, -1.0], [1.0, 5.0]));
        let g1 = map.geometry();
        assert!(g1.origin[0] <= -2.5 && g1.origin[1] + g1.height as f64 * 0.05 >= 5.0, "{g1:?}");
        assert_eq!(g1.width % 4, 0);
        assert_eq!(map.levels()[2].geometry.width * 4, g1.width);
        let after = map.occupancy();
        assert_eq!(before.at_world([1.0, 1.0]), after.at_world([1.0, 1.0]));
        assert_eq!(after.at_world([1.0, 1.0]), Some(&70));
        // Far beyond the cap: the map stops at 8 m per axis.
        map.ensure_contains([-100.0, -100.0], [100.0, 100.0]);
        let g2 = map.geometry();
        assert_eq!((g2.width, g2.height), (160, 160));
        assert!(!map.ensure_contains([-100.0, -100.0], [100.0, 100.0]));
    }

    #[test]
    fn at_the_cap_the_never_observed_far_side_makes_room() {
        // 4 m centred on the start, at most 8 m: a corridor entered at its west end.
        let mut map = OccupancyMap::new(&params(), [0.0, 0.0]);
        map.integrate(&ScanRays { origin: [0.0, 0.0], hits: &[[-1.0, 0.0]], clears: &[] });
        let hit = map.occupancy().at_world([-1.0, 0.0]).copied();
        assert!(map.ensure_contains([0.0, -1.0], [5.9, 1.0]));
        let g = map.geometry();
        // Grown to the cap eastwards: -2 .. 6 m, nothing given up yet.
        assert_eq!((g.origin[0] + 0.025, g.width), (-2.0, 160));
        // Further east: the unobserved cells west of -1 m go, the observed ones stay in place.
        assert!(map.ensure_contains([0.0, -1.0], [6.9, 1.0]));
        let g = map.geometry();
        assert_eq!(g.width, 160, "still at the cap");
        assert!(g.origin[0] <= -1.0 && g.origin[0] + 160.0 * 0.05 >= 6.9, "{g:?}");
        assert_eq!(map.occupancy().at_world([-1.0, 0.0]).copied(), hit);
        assert_eq!(map.levels()[2].geometry.width * 4, g.width);
        assert!(((g.origin[0] + 0.025) / 0.2 - ((g.origin[0] + 0.025) / 0.2).round()).abs() < 1e-9, "coarse-aligned");
        // Nothing more to give up: the map stays where it is.
        assert!(!map.ensure_contains([-1.0, -1.0], [50.0, 1.0]));
        assert_eq!(map.geometry(), g);
    }
}
