//! What every generator reads from one occupancy grid: cell states, clearance, where the robot
//! fits, and path distances from the robot.

use crate::{ViewpointConfig, ViewpointError};
use vantage_grid::occupancy::{self, CellState};
use vantage_grid::{Clearance, Grid, GridGeometry, dijkstra, span_cells};

/// One occupancy grid classified once for all generators.
#[derive(Debug, Clone, PartialEq)]
pub struct MapView {
    pub geometry: GridGeometry,
    /// Known free cells.
    pub free: Vec<bool>,
    /// Known occupied cells.
    pub occupied: Vec<bool>,
    /// Distance to the nearest occupied cell centre, exact up to the largest distance a rule
    /// compares it with (see [`clearance_cap_m`]).
    clearance: Clearance,
    /// Free cells the robot's centre may pass: clearance above the path clearance (the robot
    /// radius and the navigator's margin). Paths, the skeleton and reachability use these.
    pub passable: Vec<bool>,
    /// Passable cells that also keep the viewpoint margin: where coverage and verification
    /// viewpoints may be placed.
    pub placeable: Vec<bool>,
}

/// The largest clearance any rule of the view compares with: the path clearance, the viewpoint
/// clearance and the informative band. Beyond it the view keeps no exact distance.
pub fn clearance_cap_m(cfg: &ViewpointConfig) -> f64 {
    cfg.path_clearance_m().max(cfg.viewpoint_clearance_m()).max(cfg.informative_band_m)
}

impl MapView {
    /// Classifies `grid` with the configured thresholds. Fails on an invalid configuration or
    /// a grid whose cell count does not match its geometry.
    pub fn new(grid: &Grid<i8>, cfg: &ViewpointConfig) -> Result<MapView, ViewpointError> {
        cfg.validate()?;
        let geometry = grid.geometry;
        if grid.cells.len() != geometry.n_cells() {
            return Err(ViewpointError::GridSize { expected: geometry.n_cells(), got: grid.cells.len() });
        }
        if !(geometry.resolution_m > 0.0 && geometry.resolution_m.is_finite()) {
            return Err(ViewpointError::Config(format!("grid resolution {} is not positive", geometry.resolution_m)));
        }
        let n = geometry.n_cells();
        let mut free = vec![false; n];
        let mut occupied = vec![false; n];
        for (i, v) in grid.cells.iter().enumerate() {
            match occupancy::classify(*v, cfg.free_at, cfg.occupied_at) {
                CellState::Free => free[i] = true,
                CellState::Occupied => occupied[i] = true,
                CellState::Unknown => {}
            }
        }
        let clearance = Clearance::new(&geometry, &occupied, Clearance::cells_for(&geometry, clearance_cap_m(cfg)));
        let mut view =
            MapView { geometry, free, occupied, clearance, passable: vec![false; n], placeable: vec![false; n] };
        let (radius, margin) = thresholds(cfg);
        for i in 0..n {
            view.classify_reach(i, radius, margin);
        }
        Ok(view)
    }

    /// Follows the grid from `previous`, the grid this view was made from (with `cfg`), to
    /// `grid` of the same geometry: only the cells whose state changed, and the clearance around
    /// the occupied ones, are recomputed. The result equals `MapView::new(grid, cfg)`. Returns the
    /// cells whose state (free, occupied, unknown) changed, in ascending order.
    pub fn update(
        &mut self,
        previous: &Grid<i8>,
        grid: &Grid<i8>,
        cfg: &ViewpointConfig,
    ) -> Result<Vec<usize>, ViewpointError> {
        let n = self.geometry.n_cells();
        if previous.geometry != self.geometry || grid.geometry != self.geometry {
            return Err(ViewpointError::Mismatch("a view follows only a grid of its own geometry"));
        }
        if grid.cells.len() != n || previous.cells.len() != n {
            return Err(ViewpointError::GridSize { expected: n, got: grid.cells.len().min(previous.cells.len()) });
        }
        let mut changed = Vec::new();
        let mut sites_changed = Vec::new();
        for (i, (new, old)) in grid.cells.iter().zip(&previous.cells).enumerate() {
            if new == old {
                continue;
            }
            let state = occupancy::classify(*new, cfg.free_at, cfg.occupied_at);
            let (free, occupied) = (state == CellState::Free, state == CellState::Occupied);
            if free == self.free[i] && occupied == self.occupied[i] {
                continue;
            }
            if occupied != self.occupied[i] {
                sites_changed.push(i);
            }
            self.free[i] = free;
            self.occupied[i] = occupied;
            changed.push(i);
        }
        let spans = self.clearance.update(&self.occupied, &sites_changed);
        let (radius, margin) = thresholds(cfg);
        for i in changed.iter().copied().chain(span_cells(self.geometry.width, &spans)) {
            self.classify_reach(i, radius, margin);
        }
        Ok(changed)
    }

    /// Metres from each cell centre to the nearest occupied cell centre, exact up to
    /// [`clearance_cap_m`] (and a cell more) and `f32::INFINITY` beyond it.
    pub fn clearance_m(&self) -> &[f32] {
        self.clearance.dist_m()
    }

    /// Passable and placeable for cell `i`, from its state and clearance.
    fn classify_reach(&mut self, i: usize, radius: f64, margin: f64) {
        let d = f64::from(self.clearance.dist_m()[i]);
        self.passable[i] = self.free[i] && d > radius;
        self.placeable[i] = self.passable[i] && d > margin;
    }

    /// The known free area in square metres (the quantity th_f is compared against).
    pub fn free_area_m2(&self) -> f64 {
        let r = self.geometry.resolution_m;
        self.free.iter().filter(|f| **f).count() as f64 * r * r
    }

    /// True when the cell is neither free nor occupied.
    pub fn is_unknown(&self, index: usize) -> bool {
        !self.free[index] && !self.occupied[index]
    }

    /// Path distances from the robot over passable cells.
    ///
    /// The robot's own cell may lie inside the inflation (it stands close to a wall, or the
    /// pose estimate puts it there): the field is then seeded from the nearest passable cell
    /// within one metre that the straight line from the robot reaches over non-occupied cells.
    pub fn distance_field(&self, robot: [f64; 2]) -> DistanceField {
        let seed = self.seed_cell(robot, 1.0);
        let dist_m = match seed {
            Some(s) => dijkstra(&self.geometry, &self.passable, &[s], None),
            None => vec![f32::INFINITY; self.geometry.n_cells()],
        };
        DistanceField { geometry: self.geometry, robot, seed, dist_m }
    }

    /// The passable cell nearest to `p` within `radius_m`, reached from `p` by a straight
    /// line over non-occupied cells.
    pub fn seed_cell(&self, p: [f64; 2], radius_m: f64) -> Option<usize> {
        let g = &self.geometry;
        let (pc, pr) = g.world_to_cell_unchecked(p);
        if g.contains(pc, pr) {
            let i = g.index(pc as usize, pr as usize);
            if self.passable[i] {
                return Some(i);
            }
        }
        let r = (radius_m / g.resolution_m).ceil() as i64;
        let mut best: Option<(f64, usize)> = None;
        for dr in -r..=r {
            for dc in -r..=r {
                let (c, rr) = (pc + dc, pr + dr);
                if !g.contains(c, rr) {
                    continue;
                }
                let i = g.index(c as usize, rr as usize);
                if !self.passable[i] {
                    continue;
                }
                let q = g.index_center(i);
                let d = (q[0] - p[0]).hypot(q[1] - p[1]);
                if d > radius_m || best.is_some_and(|(bd, _)| bd <= d) {
                    continue;
                }
                let clear = vantage_grid::trace_line((pc, pr), (c, rr), |x, y| {
                    !g.contains(x, y) || !self.occupied[g.index(x as usize, y as usize)]
                });
                if clear {
                    best = Some((d, i));
                }
            }
        }
        best.map(|(_, i)| i)
    }
}

/// The clearances a cell must exceed to be passable and placeable. The same tolerance as
/// `vantage_grid::inflate`: a cell at exactly the radius is blocked.
fn thresholds(cfg: &ViewpointConfig) -> (f64, f64) {
    (cfg.path_clearance_m() + 1e-6, cfg.viewpoint_clearance_m() + 1e-6)
}

/// Path distances from the robot over the passable cells of a [`MapView`].
#[derive(Debug, Clone)]
pub struct DistanceField {
    /// The geometry of the view it was computed on.
    pub geometry: GridGeometry,
    pub robot: [f64; 2],
    /// The cell the field grows from (`None`: no passable cell near the robot, nothing is
    /// reachable).
    pub seed: Option<usize>,
    /// Metres from the seed to each cell, `f32::INFINITY` where unreachable.
    pub dist_m: Vec<f32>,
}

impl DistanceField {
    /// `Err` unless the field was computed on a view with `view`'s geometry.
    pub fn check(&self, view: &MapView) -> Result<(), ViewpointError> {
        if self.geometry != view.geometry || self.dist_m.len() != view.geometry.n_cells() {
            return Err(ViewpointError::Mismatch("the distance field was computed on another grid"));
        }
        Ok(())
    }

    pub fn is_reachable(&self, index: usize) -> bool {
        self.dist_m.get(index).is_some_and(|d| d.is_finite())
    }
}

/// A map of `Grid<i8>` values from a mask of reachable free cells: reachable cells free, every
/// other cell occupied. This is the "everything known" map of a ground-truth raster (its
/// unreachable free pockets are solid, so it has no frontier).
pub fn occupancy_from_reachable(geometry: GridGeometry, reachable: &[bool]) -> Grid<i8> {
    let mut grid = Grid::new(geometry, occupancy::OCCUPIED);
    for (v, r) in grid.cells.iter_mut().zip(reachable) {
        if *r {
            *v = occupancy::FREE;
        }
    }
    grid
}

/// How far the bearing from `from` to `p` is off `heading`, radians in `[0, pi]`: within half a
/// sector of [`headings_towards`]'s heading, `p` is in that heading's sector.
pub fn off_heading(from: [f64; 2], heading: f64, p: [f64; 2]) -> f64 {
    vantage_geometry::normalize_angle((p[1] - from[1]).atan2(p[0] - from[0]) - heading).abs()
}

/// The headings from `from` that bring every one of `points` into a sector of `sector_rad`:
/// [`sector_headings`] of their bearings, at most [`crate::MAX_HEADINGS`]. The one rule for the
/// headings of coverage and verification viewpoints.
pub fn headings_towards(from: [f64; 2], points: impl IntoIterator<Item = [f64; 2]>, sector_rad: f64) -> Vec<f64> {
    let bearings: Vec<f64> = points.into_iter().map(|q| (q[1] - from[1]).atan2(q[0] - from[0])).collect();
    sector_headings(&bearings, sector_rad, crate::MAX_HEADINGS)
}

/// The headings (radians, in `(-pi, pi]`) of the fewest sectors of width `sector_rad` that
/// contain every bearing, each heading the centre of its sector, at most `max_headings` of
/// them (when more would be needed, the sectors holding the most bearings are kept).
///
/// Optimal for points on a circle: every sector can start at a bearing, so the best cover is
/// the best of the greedy covers that start at each bearing.
pub fn sector_headings(bearings: &[f64], sector_rad: f64, max_headings: usize) -> Vec<f64> {
    use std::f64::consts::TAU;
    if bearings.is_empty() || max_headings == 0 {
        return Vec::new();
    }
    let mut a: Vec<f64> = bearings.iter().map(|b| b.rem_euclid(TAU)).collect();
    a.sort_by(f64::total_cmp);
    a.dedup_by(|x, y| (*x - *y).abs() < 1e-12);
    let n = a.len();
    // The bearings twice around, so that a sector starting at any bearing reads forwards.
    let b: Vec<f64> = a.iter().copied().chain(a.iter().map(|x| x + TAU)).collect();
    // The greedy sectors from start `s`: (first, last) indices into `b`, stopping once there
    // are `limit` of them.
    let sectors_from = |s: usize, limit: usize| {
        let mut out = Vec::new();
        let mut pos = s;
        while pos < s + n && out.len() < limit {
            let end = b[pos] + sector_rad + 1e-12;
            let next = pos + b[pos..s + n].partition_point(|&x| x <= end);
            out.push((pos, next - 1));
            pos = next;
        }
        (out, pos >= s + n)
    };
    let mut best: Option<(usize, usize)> = None;
    for s in 0..n {
        let limit = best.map_or(usize::MAX, |(count, _)| count - 1);
        if limit == 0 {
            break;
        }
        let (sectors, done) = sectors_from(s, limit);
        if done {
            best = Some((sectors.len(), s));
        }
    }
    let Some((_, start)) = best else {
        return Vec::new();
    };
    let mut sectors: Vec<(usize, usize)> = sectors_from(start, usize::MAX).0;
    if sectors.len() > max_headings {
        sectors.sort_by_key(|&(first, last)| std::cmp::Reverse(last - first));
        sectors.truncate(max_headings);
    }
    sectors.iter().map(|&(first, last)| vantage_geometry::normalize_angle(0.5 * (b[first] + b[last]))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sector_headings_cover_every_bearing_with_the_fewest_sectors() {
        let w = 54f64.to_radians();
        assert!(sector_headings(&[], w, 8).is_empty());
        let h = sector_headings(&[0.1], w, 8);
        assert_eq!(h.len(), 1);
        assert!((h[0] - 0.1).abs() < 1e-9);
        // Bearings around +-pi go into one sector across the wrap.
        let h = sector_headings(&[3.1, -3.1], w, 8);
        assert_eq!(h.len(), 1);
        assert!((h[0].abs() - std::f64::consts::PI).abs() < 0.01, "{h:?}");
        // Four bearings 90 degrees apart need four sectors.
        let b: Vec<f64> = (0..4).map(|i| f64::from(i) * std::f64::consts::FRAC_PI_2).collect();
        assert_eq!(sector_headings(&b, w, 8).len(), 4);
        assert_eq!(sector_headings(&b, w, 2).len(), 2);
        // Evenly spread bearings all around need ceil(360 / 54) = 7 sectors.
        let b: Vec<f64> = (0..360).map(|i| f64::from(i).to_radians()).collect();
        let h = sector_headings(&b, w, 8);
        assert_eq!(h.len(), 7);
        for x in &b {
            assert!(h.iter().any(|c| vantage_geometry::normalize_angle(x - c).abs() <= 0.5 * w + 1e-9));
        }
    }

    proptest::proptest! {
        #[test]
        fn sector_headings_put_every_bearing_in_a_sector(
            bearings in proptest::collection::vec(-4.0f64..4.0, 1..60), width in 0.2f64..2.5
        ) {
            let h = sector_headings(&bearings, width, 64);
            proptest::prop_assert!(!h.is_empty());
            for b in &bearings {
                proptest::prop_assert!(h.iter().any(|c| vantage_geometry::normalize_angle(b - c).abs() <= 0.5 * width + 1e-9));
            }
            // Never more than the greedy cover from the smallest bearing.
            let mut a: Vec<f64> = bearings.iter().map(|b| b.rem_euclid(std::f64::consts::TAU)).collect();
            a.sort_by(f64::total_cmp);
            let (mut n, mut start) = (1, a[0]);
            for x in &a {
                if x - start > width + 1e-12 {
                    n += 1;
                    start = *x;
                }
            }
            proptest::prop_assert!(h.len() <= n);
        }
    }

    #[test]
    fn a_robot_inside_the_inflation_is_seeded_from_the_nearest_passable_cell() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 40, 40);
        let mut grid = Grid::new(g, 0i8);
        for r in 0..40 {
            grid.cells[g.index(0, r)] = 100;
        }
        let view = MapView::new(&grid, &ViewpointConfig::default()).expect("view");
        let robot = g.cell_center(2, 20);
        assert!(!view.passable[g.index(2, 20)]);
        let field = view.distance_field(robot);
        let seed = field.seed.expect("seeded");
        assert!(view.passable[seed]);
        // Column 6 is the first 0.30 m from the wall, beyond the 0.275 m path clearance.
        assert_eq!(g.cell(seed), (6, 20));
        assert!(field.is_reachable(g.index(30, 30)));
    }

    /// A grid of rooms: blocks of 4 x 4 cells of one state each (free most, then occupied, then
    /// unknown), with single cells of every value sprinkled in.
    fn blocky(g: &GridGeometry, seed: u64) -> Grid<i8> {
        let hash =
            |k: u64| (seed ^ k).wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(29).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        let values = [0i8, 0, 0, 0, 0, 100, 100, -1, 60, 30];
        let mut grid = Grid::new(*g, 0i8);
        for i in 0..g.n_cells() {
            let (c, r) = g.cell(i);
            let block = hash(((r / 4) * 1000 + c / 4) as u64);
            let cell = hash(1 << 40 | i as u64);
            let v = if cell % 13 == 0 { cell >> 8 } else { block >> 8 };
            grid.cells[i] = values[(v % values.len() as u64) as usize];
        }
        grid
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        #[test]
        fn a_view_and_its_targets_follow_a_changed_grid_as_if_made_anew(
            w in 1usize..70, h in 1usize..70, seed in proptest::prelude::any::<u64>(),
            edits in proptest::collection::vec((0usize..4900, 0usize..4, 0usize..12, 0usize..12), 0..12),
        ) {
            let cfg = ViewpointConfig::default();
            let g = GridGeometry::new(0.05, [1.0, -2.0], w, h);
            let before = blocky(&g, seed);
            let mut view = MapView::new(&before, &cfg).expect("view");
            let mut targets = crate::CoverageTargets::extract(&view);
            // Rectangles and single cells set to one state: walls appear, rooms open, cells flicker.
            let mut after = before.clone();
            for (at, value, dw, dh) in edits {
                let (c0, r0) = ((at % 70) % w, (at / 70) % h);
                for r in r0..(r0 + dh).min(h) {
                    for c in c0..(c0 + dw).min(w) {
                        after.cells[g.index(c, r)] = [0i8, 100, -1, 60][value];
                    }
                }
            }
            let changed = view.update(&before, &after, &cfg).expect("same geometry");
            targets.update(&view, &changed).expect("same geometry");
            let fresh = MapView::new(&after, &cfg).expect("view");
            proptest::prop_assert_eq!(&view, &fresh);
            proptest::prop_assert_eq!(&targets, &crate::CoverageTargets::extract(&fresh));
            for (i, (a, b)) in before.cells.iter().zip(&after.cells).enumerate() {
                let state = |v: i8| vantage_grid::occupancy::classify(v, cfg.free_at, cfg.occupied_at);
                proptest::prop_assert_eq!(changed.contains(&i), state(*a) != state(*b));
            }
        }
    }

    #[test]
    fn a_view_follows_only_a_grid_of_its_own_geometry() {
        let cfg = ViewpointConfig::default();
        let g = GridGeometry::new(0.05, [0.0, 0.0], 8, 8);
        let grid = blocky(&g, 3);
        let mut view = MapView::new(&grid, &cfg).expect("view");
        let other = blocky(&GridGeometry::new(0.05, [0.05, 0.0], 8, 8), 3);
        assert!(matches!(view.update(&grid, &other, &cfg), Err(ViewpointError::Mismatch(_))));
        let mut targets = crate::CoverageTargets::extract(&MapView::new(&other, &cfg).expect("view"));
        assert!(matches!(targets.update(&view, &[0]), Err(ViewpointError::Mismatch(_))));
    }

    #[test]
    fn a_grid_of_the_wrong_size_is_an_error() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 4, 4);
        let grid = Grid { geometry: g, cells: vec![0i8; 15] };
        assert!(matches!(
            MapView::new(&grid, &ViewpointConfig::default()),
            Err(ViewpointError::GridSize { expected: 16, got: 15 })
        ));
    }
}
