//! What the navigator derives from an occupancy grid: the distance to the nearest occupied cell,
//! the passable cells (outside the inflation radius, known unless configured otherwise) and the
//! A* penalty that keeps paths away from obstacles.

use crate::NavigatorConfig;
use vantage_grid::occupancy::{CellState, classify};
use vantage_grid::{Grid, GridGeometry, distance_transform};

#[derive(Debug, Clone)]
pub(crate) struct CostMap {
    pub geometry: GridGeometry,
    pub version: u64,
    /// Metres from each cell centre to the nearest occupied cell centre (infinite without any).
    pub dist_m: Vec<f32>,
    /// Not occupied and (unless unknown space is passable) not unknown.
    pub known_free: Vec<bool>,
    /// `known_free` and farther than the inflation radius from every occupied cell.
    pub passable: Vec<bool>,
    /// The A* penalty per cell (see [`NavigatorConfig::penalty_weight`]).
    pub penalty: Vec<f32>,
}

impl CostMap {
    pub fn build(grid: &Grid<i8>, version: u64, config: &NavigatorConfig) -> CostMap {
        let geometry = grid.geometry;
        let n = geometry.n_cells().min(grid.cells.len());
        let states: Vec<CellState> =
            (0..geometry.n_cells())
                .map(|i| {
                    if i < n { classify(grid.cells[i], config.free_at, config.occupied_at) } else { CellState::Unknown }
                })
                .collect();
        let occupied: Vec<bool> = states.iter().map(|s| *s == CellState::Occupied).collect();
        let dist_m = distance_transform(&geometry, &occupied);
        let known_free: Vec<bool> = states
            .iter()
            .map(|s| *s == CellState::Free || (config.unknown_is_passable && *s == CellState::Unknown))
            .collect();
        let r_infl = config.inflation_radius_m();
        // The same tolerance as `vantage_grid::inflate`: a cell at exactly the radius is inflated.
        let passable: Vec<bool> =
            dist_m.iter().zip(&known_free).map(|(d, free)| *free && f64::from(*d) > r_infl + 1e-6).collect();
        let penalty = dist_m.iter().map(|d| penalty_at(f64::from(*d), config) as f32).collect();
        CostMap { geometry, version, dist_m, known_free, passable, penalty }
    }

    /// The distance to obstacles of the cell containing `p`; infinite outside the grid (the grid
    /// is all the navigator knows of the world, and outside it nothing is known to be occupied).
    pub fn dist_at(&self, p: [f64; 2]) -> f64 {
        self.geometry.world_to_index(p).map_or(f64::INFINITY, |i| f64::from(self.dist_m[i]))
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
    fn penalty_falls_off_with_distance() {
        let cfg = NavigatorConfig::default();
        let at_inflation = penalty_at(cfg.inflation_radius_m(), &cfg);
        assert!((at_inflation - cfg.penalty_weight).abs() < 1e-9);
        assert!(penalty_at(0.1, &cfg) > at_inflation);
        assert!(penalty_at(0.6, &cfg) < at_inflation && penalty_at(0.6, &cfg) > 0.0);
        assert_eq!(penalty_at(cfg.penalty_distance_m, &cfg), 0.0);
    }
}
