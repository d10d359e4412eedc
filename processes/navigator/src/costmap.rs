//! What the navigator derives from an occupancy grid: the distance to the nearest occupied cell,
//! the passable cells (outside the inflation radius, known unless configured otherwise) and the
//! A* penalty that keeps paths away from obstacles. A new version of a grid of the same geometry
//! is followed through its changed cells.

use crate::NavigatorConfig;
use vantage_grid::occupancy::{CellState, classify};
use vantage_grid::{Clearance, Grid, GridGeometry, span_cells};

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CostMap {
    pub geometry: GridGeometry,
    pub version: u64,
    /// The grid's values the costs were computed from.
    cells: Vec<i8>,
    /// Metres from each cell centre to the nearest occupied cell centre, exact up to
    /// [`clearance_cap_m`] and infinite beyond (and without any).
    clearance: Clearance,
    /// Known occupied cells.
    occupied: Vec<bool>,
    /// Not occupied and (unless unknown space is passable) not unknown.
    pub known_free: Vec<bool>,
    /// `known_free` and farther than the inflation radius from every occupied cell.
    pub passable: Vec<bool>,
    /// The A* penalty per cell (see [`NavigatorConfig::penalty_weight`]).
    pub penalty: Vec<f32>,
}

/// The largest distance to obstacles that any rule of the navigator tells apart from a larger
/// one: the inflation radius, the end of the slow zone, the penalty's reach and the escape
/// clearance. Beyond it the cost map keeps no exact distance.
pub(crate) fn clearance_cap_m(config: &NavigatorConfig) -> f64 {
    let guard = config.robot_radius_m + config.guard_margin_m;
    config
        .inflation_radius_m()
        .max(guard + config.slow_zone_m.max(0.0))
        .max(config.penalty_distance_m)
        .max(config.robot_radius_m + config.escape_clearance_m)
}

impl CostMap {
    pub fn build(grid: &Grid<i8>, version: u64, config: &NavigatorConfig) -> CostMap {
        let geometry = grid.geometry;
        let n = geometry.n_cells();
        // Cells missing from a short grid count as unknown.
        let cells: Vec<i8> = (0..n).map(|i| grid.cells.get(i).copied().unwrap_or(-1)).collect();
        let occupied: Vec<bool> =
            cells.iter().map(|v| classify(*v, config.free_at, config.occupied_at) == CellState::Occupied).collect();
        let clearance = Clearance::new(&geometry, &occupied, Clearance::cells_for(&geometry, clearance_cap_m(config)));
        let mut cm = CostMap {
            geometry,
            version,
            cells,
            clearance,
            occupied,
            known_free: vec![false; n],
            passable: vec![false; n],
            penalty: vec![0.0; n],
        };
        for i in 0..n {
            cm.derive(i, config);
        }
        cm
    }

    /// Follows a new version of the grid of the same geometry: only the cells whose value
    /// changed, and the distances around the occupied ones, are recomputed; the result equals
    /// [`CostMap::build`]'s. False (and nothing changed) for a grid of another geometry.
    pub fn update(&mut self, grid: &Grid<i8>, version: u64, config: &NavigatorConfig) -> bool {
        if grid.geometry != self.geometry || grid.cells.len() != self.cells.len() {
            return false;
        }
        let mut changed = Vec::new();
        let mut sites_changed = Vec::new();
        for (i, (new, old)) in grid.cells.iter().zip(&mut self.cells).enumerate() {
            if new == old {
                continue;
            }
            *old = *new;
            changed.push(i);
            let occupied = classify(*new, config.free_at, config.occupied_at) == CellState::Occupied;
            if occupied != self.occupied[i] {
                self.occupied[i] = occupied;
                sites_changed.push(i);
            }
        }
        let spans = self.clearance.update(&self.occupied, &sites_changed);
        for i in changed.into_iter().chain(span_cells(self.geometry.width, &spans)) {
            self.derive(i, config);
        }
        self.version = version;
        true
    }

    /// Metres from each cell centre to the nearest occupied cell centre (see [`CostMap`]).
    pub fn dist_m(&self) -> &[f32] {
        self.clearance.dist_m()
    }

    /// Known-free, passable and the penalty of cell `i`, from its value and clearance.
    fn derive(&mut self, i: usize, config: &NavigatorConfig) {
        let state = classify(self.cells[i], config.free_at, config.occupied_at);
        let d = f64::from(self.clearance.dist_m()[i]);
        self.known_free[i] = state == CellState::Free || (config.unknown_is_passable && state == CellState::Unknown);
        // The same tolerance as `vantage_grid::inflate`: a cell at exactly the radius is inflated.
        self.passable[i] = self.known_free[i] && d > config.inflation_radius_m() + 1e-6;
        self.penalty[i] = penalty_at(d, config) as f32;
    }

    /// The distance to obstacles of the cell containing `p`; infinite outside the grid (the grid
    /// is all the navigator knows of the world, and outside it nothing is known to be occupied).
    pub fn dist_at(&self, p: [f64; 2]) -> f64 {
        self.geometry.world_to_index(p).map_or(f64::INFINITY, |i| f64::from(self.dist_m()[i]))
    }
}

/// `weight * ((D - d) / (D - r_infl))^2` below `D = penalty_distance_m`, growing on inside the
/// inflation zone (so that an escape from it goes straight out), 0 beyond `D`.
fn penalty_at(d: f64, config: &NavigatorConfig) -> f64 {
    let far = config.penalty_distance_m;
    let r_infl = config.inflation_radius_m();
    if d >= far || config.penalty_weight <= 0.0 {
        return 0.0;
    }
    let span = (far - r_infl).max(1e-3);
    let x = ((far - d) / span).min(4.0);
    config.penalty_weight * x * x
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_grid::occupancy::{FREE, OCCUPIED, UNKNOWN};

    #[test]
    fn cells_near_obstacles_and_unknown_cells_are_not_passable() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 40, 20);
        let mut grid = Grid::new(g, FREE);
        grid.cells[g.index(5, 10)] = OCCUPIED;
        grid.cells[g.index(30, 10)] = UNKNOWN;
        let cfg = NavigatorConfig::default();
        let cm = CostMap::build(&grid, 3, &cfg);
        assert_eq!(cm.version, 3);
        // 0.25 m = 5 cells from the obstacle is inside the 0.275 m inflation, 6 cells is out.
        assert!(!cm.passable[g.index(10, 10)]);
        assert!(cm.passable[g.index(11, 10)]);
        assert!(!cm.passable[g.index(30, 10)] && cm.passable[g.index(31, 10)]);
        assert!(cm.penalty[g.index(11, 10)] > cm.penalty[g.index(20, 10)]);
        assert_eq!(cm.penalty[g.index(39, 0)], 0.0);
        assert!(cm.dist_at([-1.0, 0.0]).is_infinite());
    }

    #[test]
    fn a_new_version_of_the_grid_gives_the_costs_built_afresh() {
        let g = GridGeometry::new(0.05, [2.0, -1.0], 90, 70);
        let hash = |k: u64| k.wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(31).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        // Rooms of 5 x 5 cells of one value each, with single cells of any value among them.
        let values = [FREE, FREE, FREE, FREE, OCCUPIED, UNKNOWN, 40, 80];
        let grid_of = |seed: u64| {
            let mut grid = Grid::new(g, FREE);
            for i in 0..g.n_cells() {
                let (c, r) = g.cell(i);
                let v = if hash(seed ^ i as u64) % 11 == 0 {
                    hash(i as u64)
                } else {
                    hash(seed ^ (1 << 40) ^ (r / 5 * 100 + c / 5) as u64)
                };
                grid.cells[i] = values[(v % values.len() as u64) as usize];
            }
            grid
        };
        for unknown_is_passable in [false, true] {
            let cfg = NavigatorConfig { unknown_is_passable, ..NavigatorConfig::default() };
            let mut grid = grid_of(1);
            let mut cm = CostMap::build(&grid, 1, &cfg);
            for version in 2..8u64 {
                // A wall appears, a room opens, cells flicker.
                for k in 0..40u64 {
                    let i = (hash(version * 1000 + k) % g.n_cells() as u64) as usize;
                    let (c, r) = g.cell(i);
                    for (dc, dr) in [(0, 0), (1, 0), (0, 1), (2, 0), (3, 0)].iter().take(1 + (k % 5) as usize) {
                        if g.contains(c as i64 + dc, r as i64 + dr) {
                            grid.cells[g.index(c + *dc as usize, r + *dr as usize)] = values[(k % 8) as usize];
                        }
                    }
                }
                assert!(cm.update(&grid, version, &cfg));
                assert_eq!(cm, CostMap::build(&grid, version, &cfg), "version {version}");
            }
            let other = Grid::new(GridGeometry::new(0.05, [0.0, 0.0], 90, 70), FREE);
            assert!(!cm.update(&other, 9, &cfg));
            assert_eq!(cm.version, 7);
        }
    }

    #[test]
    fn penalty_falls_off_with_distance() {
        let cfg = NavigatorConfig::default();
        let at_inflation = penalty_at(cfg.inflation_radius_m(), &cfg);
        assert!((at_inflation - cfg.penalty_weight).abs() < 1e-9);
        assert!(penalty_at(0.1, &cfg) > at_inflation);
        assert!(penalty_at(0.6, &cfg) < at_inflation && penalty_at(0.6, &cfg) > 0.0);
        assert_eq!(penalty_at(cfg.penalty_distance_m, &cfg), 0.0);
    }
}
