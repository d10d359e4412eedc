//! Travel costs between viewpoints: path lengths over known free space eroded by the robot's
//! radius, one Dijkstra per viewpoint, on a coarsened copy of the grid.
//!
//! A 400 x 400 grid at 0.05 m costs about 16 ms per Dijkstra here, so a matrix over 30
//! viewpoints would take half a second. A tour only needs costs good enough to order the
//! viewpoints, so the searches run at `cost_resolution_m` (0.25 m by default: 25 times fewer
//! cells). A coarse cell is passable when any of its fine cells is, which keeps doorways open;
//! a blocked band stays closed when it is at least `2 f - 1` fine cells thick for a factor `f`,
//! which inflating occupied cells by the robot's radius guarantees (see
//! [`GridCost::from_occupancy`]). Every cost is at least the straight-line distance, which
//! corrects the coarse grid's shortcuts between nearby points.

use crate::tsp::DistanceMatrix;
use serde::{Deserialize, Serialize};
use std::cell::OnceCell;
use vantage_grid::occupancy::{CellState, classify};
use vantage_grid::{Grid, GridGeometry, dijkstra, inflate};
use vantage_robot::RobotDescription;

/// How travel costs are computed from a grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PathCostConfig {
    /// The robot's radius: occupied cells are inflated by it (`robot.body.radius_m` of the
    /// robot description, not a key of the process's configuration).
    #[serde(skip)]
    pub robot_radius_m: f64,
    /// Occupancy values at or below this are free (`robot.occupancy.free_at`).
    #[serde(skip)]
    pub free_at: i8,
    /// Occupancy values at or above this are occupied (`robot.occupancy.occupied_at`).
    #[serde(skip)]
    pub occupied_at: i8,
    /// The resolution the Dijkstra searches run at (never finer than the grid's).
    pub cost_resolution_m: f64,
    /// A point outside passable space is moved to the nearest passable cell within this
    /// distance; farther than that it is unreachable.
    pub snap_radius_m: f64,
}

impl Default for PathCostConfig {
    fn default() -> Self {
        PathCostConfig {
            robot_radius_m: RobotDescription::DEFAULT.body.radius_m,
            free_at: RobotDescription::DEFAULT.occupancy.free_at,
            occupied_at: RobotDescription::DEFAULT.occupancy.occupied_at,
            cost_resolution_m: 0.25,
            snap_radius_m: 0.5,
        }
    }
}

/// Cells the robot's centre may occupy: known free and farther than `robot_radius_m` from any
/// occupied cell. Unknown cells are not passable, but they are not inflated either, so frontier
/// cells (free next to unknown) stay reachable.
pub fn passable_from_occupancy(grid: &Grid<i8>, robot_radius_m: f64, free_at: i8, occupied_at: i8) -> Vec<bool> {
    let states: Vec<CellState> = grid.cells.iter().map(|&v| classify(v, free_at, occupied_at)).collect();
    let occupied: Vec<bool> = states.iter().map(|s| *s == CellState::Occupied).collect();
    let inflated = inflate(&grid.geometry, &occupied, robot_radius_m);
    states.iter().zip(&inflated).map(|(s, near)| *s == CellState::Free && !near).collect()
}

/// The cell nearest to `p` (by centre distance) among passable cells within `radius_m`, or
/// `None`. The cell containing `p` wins when it is passable.
pub fn snap_to_passable(geometry: &GridGeometry, passable: &[bool], p: [f64; 2], radius_m: f64) -> Option<usize> {
    let (c0, r0) = geometry.world_to_cell_unchecked(p);
    if geometry.contains(c0, r0) && passable[geometry.index(c0 as usize, r0 as usize)] {
        return Some(geometry.index(c0 as usize, r0 as usize));
    }
    let reach = (radius_m / geometry.resolution_m).ceil().max(0.0) as i64;
    let mut best: Option<(f64, usize)> = None;
    for r in r0 - reach..=r0 + reach {
        for c in c0 - reach..=c0 + reach {
            if !geometry.contains(c, r) {
                continue;
            }
            let idx = geometry.index(c as usize, r as usize);
            if !passable[idx] {
                continue;
            }
            let centre = geometry.index_center(idx);
            let d = (centre[0] - p[0]).hypot(centre[1] - p[1]);
            if d <= radius_m && best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, idx));
            }
        }
    }
    best.map(|(_, idx)| idx)
}

/// Path distances between `points` over `passable` cells of `geometry` (8-connected, no corner
/// cutting; `penalty` as in [`vantage_grid::dijkstra`]), one Dijkstra per distinct cell. Points
/// outside passable space are snapped within `snap_radius_m` (adding the snap distance) or are
/// unreachable (`INFINITY`). Every finite cost is at least the straight-line distance.
pub fn path_distance_matrix_snapped(
    geometry: &GridGeometry,
    passable: &[bool],
    penalty: Option<&[f32]>,
    points: &[[f64; 2]],
    snap_radius_m: f64,
) -> DistanceMatrix {
    let n = points.len();
    let snapped: Vec<Option<(usize, f64)>> = points
        .iter()
        .map(|&p| {
            snap_to_passable(geometry, passable, p, snap_radius_m).map(|idx| {
                let (c, r) = geometry.cell(idx);
                let inside = geometry.world_to_cell(p) == Some((c, r));
                let centre = geometry.index_center(idx);
                (idx, if inside { 0.0 } else { (centre[0] - p[0]).hypot(centre[1] - p[1]) })
            })
        })
        .collect();
    let straight = |i: usize, j: usize| (points[i][0] - points[j][0]).hypot(points[i][1] - points[j][1]);
    // raw[i * n + j]: the grid distance between the snapped cells of i and j.
    let mut raw = vec![f64::INFINITY; n * n];
    // The rows filled by a search of their own, with their cells.
    let mut searched: Vec<(usize, usize)> = Vec::new();
    // Without a penalty costs are symmetric: a row whose entries are all known from earlier
    // searches needs no search of its own. Points in one cell share one search.
    let symmetric = penalty.is_none();
    for i in 0..n {
        let Some((src, _)) = snapped[i] else { continue };
        if let Some(&(_, k)) = searched.iter().find(|(cell, _)| *cell == src) {
            raw.copy_within(k * n..(k + 1) * n, i * n);
            continue;
        }
        let known_row = |j: usize| -> Option<Option<f64>> {
            let (cell_j, _) = snapped[j]?;
            if cell_j == src {
                return Some(Some(0.0));
            }
            Some(searched.iter().find(|(cell, _)| *cell == cell_j).map(|&(_, k)| raw[k * n + i]))
        };
        if symmetric && (0..n).all(|j| j == i || known_row(j).is_none_or(|v| v.is_some())) {
            let row: Vec<Option<f64>> = (0..n).map(|j| known_row(j).flatten()).collect();
            for (j, v) in row.into_iter().enumerate() {
                if let Some(v) = v {
                    raw[i * n + j] = v;
                }
            }
            continue;
        }
        let field = dijkstra(geometry, passable, &[src], penalty);
        for j in 0..n {
            if let Some((dst, _)) = snapped[j] {
                raw[i * n + j] = f64::from(field[dst]);
            }
        }
        searched.push((src, i));
    }
    DistanceMatrix::from_fn(n, |i, j| {
        if i == j {
            return 0.0;
        }
        let (Some((_, off_i)), Some((_, off_j))) = (snapped[i], snapped[j]) else { return f64::INFINITY };
        let d = raw[i * n + j];
        if d.is_finite() { (d + off_i + off_j).max(straight(i, j)) } else { f64::INFINITY }
    })
}

/// [`path_distance_matrix_snapped`] with the default snap radius.
pub fn path_distance_matrix(
    geometry: &GridGeometry,
    passable: &[bool],
    penalty: Option<&[f32]>,
    points: &[[f64; 2]],
) -> DistanceMatrix {
    path_distance_matrix_snapped(geometry, passable, penalty, points, PathCostConfig::default().snap_radius_m)
}

/// A passable grid at a coarser resolution: coarse cell `(c, r)` covers fine cells
/// `[c * factor, (c + 1) * factor) x [r * factor, ...)` of the bounding box of the fine passable
/// cells, and is passable when any of them is.
#[derive(Debug, Clone, PartialEq)]
pub struct CoarseGrid {
    pub geometry: GridGeometry,
    pub passable: Vec<bool>,
    pub factor: usize,
}

impl CoarseGrid {
    /// Coarsens by the largest whole factor that keeps the resolution at most
    /// `target_resolution_m` (1 when the grid is already that coarse), cropped to the bounding box
    /// of the passable cells.
    pub fn new(geometry: &GridGeometry, passable: &[bool], target_resolution_m: f64) -> CoarseGrid {
        let factor = ((target_resolution_m / geometry.resolution_m) + 1e-9).floor().max(1.0) as usize;
        let (mut c_min, mut r_min, mut c_max, mut r_max) = (usize::MAX, usize::MAX, 0, 0);
        for (idx, _) in passable.iter().enumerate().filter(|(_, p)| **p) {
            let (c, r) = geometry.cell(idx);
            c_min = c_min.min(c);
            r_min = r_min.min(r);
            c_max = c_max.max(c);
            r_max = r_max.max(r);
        }
        if c_min == usize::MAX {
            // Nothing is passable: one blocked cell.
            return CoarseGrid {
                geometry: GridGeometry::new(geometry.resolution_m * factor as f64, geometry.origin, 1, 1),
                passable: vec![false],
                factor,
            };
        }
        // Align the crop to the factor so coarse cells sit on the fine grid's multiples.
        let (c0, r0) = (c_min / factor * factor, r_min / factor * factor);
        let width = (c_max - c0) / factor + 1;
        let height = (r_max - r0) / factor + 1;
        let res = geometry.resolution_m * factor as f64;
        let origin = [
            geometry.origin[0] + c0 as f64 * geometry.resolution_m,
            geometry.origin[1] + r0 as f64 * geometry.resolution_m,
        ];
        let coarse_geometry = GridGeometry::new(res, origin, width, height);
        let mut coarse = vec![false; width * height];
        for r in r_min..=r_max {
            for c in c_min..=c_max {
                if passable[geometry.index(c, r)] {
                    coarse[((r - r0) / factor) * width + (c - c0) / factor] = true;
                }
            }
        }
        CoarseGrid { geometry: coarse_geometry, passable: coarse, factor }
    }
}

/// Travel costs between points, for the planner's tours.
pub trait CostModel {
    /// The cost matrix between `points` (`INFINITY` for pairs with no path).
    fn distance_matrix(&self, points: &[[f64; 2]]) -> DistanceMatrix;

    /// False when the map shows no frontier cell within `radius_m` of `p`: the frontier there
    /// closed. A model without a map cannot tell and says true.
    fn frontier_near(&self, _p: [f64; 2], _radius_m: f64) -> bool {
        true
    }
}

/// True when a frontier cell (known free, with an unknown 4-neighbour; cells beyond the grid are
/// unknown) lies within `radius_m` of `p`. The generator's definition, without its filters
/// (unknown cells at walls, small enclosed unknown regions), which only make fewer frontiers.
pub fn frontier_near(grid: &Grid<i8>, free_at: i8, occupied_at: i8, p: [f64; 2], radius_m: f64) -> bool {
    let g = &grid.geometry;
    let unknown = |c: i64, r: i64| {
        !g.contains(c, r)
            || classify(grid.cells[g.index(c as usize, r as usize)], free_at, occupied_at) == CellState::Unknown
    };
    let (pc, pr) = g.world_to_cell_unchecked(p);
    let n = (radius_m / g.resolution_m).ceil() as i64 + 1;
    for r in pr - n..=pr + n {
        for c in pc - n..=pc + n {
            if !g.contains(c, r) {
                continue;
            }
            let i = g.index(c as usize, r as usize);
            let centre =
                [g.origin[0] + (c as f64 + 0.5) * g.resolution_m, g.origin[1] + (r as f64 + 0.5) * g.resolution_m];
            if (centre[0] - p[0]).hypot(centre[1] - p[1]) <= radius_m
                && classify(grid.cells[i], free_at, occupied_at) == CellState::Free
                && (unknown(c - 1, r) || unknown(c + 1, r) || unknown(c, r - 1) || unknown(c, r + 1))
            {
                return true;
            }
        }
    }
    false
}

/// Straight-line distances: for scripted tests and for when no map is known yet.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EuclideanCost;

impl CostModel for EuclideanCost {
    fn distance_matrix(&self, points: &[[f64; 2]]) -> DistanceMatrix {
        DistanceMatrix::euclidean(points)
    }
}

/// Path lengths over an occupancy grid's passable cells, at the configured cost resolution.
/// Build one per map update; every tour planned on that map reuses it.
#[derive(Debug, Clone, PartialEq)]
pub struct GridCost {
    coarse: CoarseGrid,
    snap_radius_m: f64,
}

impl GridCost {
    /// From an occupancy grid: known free space eroded by the robot's radius.
    ///
    /// Coarsening by a factor `f` can open a blocked band thinner than `2 f - 1` fine cells. An
    /// occupied cell inflated by the radius `r` blocks at least `2 floor(r / res) + 1` cells, so
    /// the factor is capped at `floor(r / res) + 1` (6 for 0.25 m at 0.05 m).
    pub fn from_occupancy(grid: &Grid<i8>, config: &PathCostConfig) -> GridCost {
        let passable = passable_from_occupancy(grid, config.robot_radius_m, config.free_at, config.occupied_at);
        let res = grid.geometry.resolution_m;
        let max_factor = (config.robot_radius_m / res + 1e-9).floor().max(0.0) + 1.0;
        let capped = PathCostConfig { cost_resolution_m: config.cost_resolution_m.min(max_factor * res), ..*config };
        GridCost::from_passable(&grid.geometry, &passable, &capped)
    }

    /// From cells already known to be passable for the robot's centre. Blocked bands must be at
    /// least `2 f - 1` fine cells thick for a coarsening factor `f` (see [`GridCost::from_occupancy`]).
    pub fn from_passable(geometry: &GridGeometry, passable: &[bool], config: &PathCostConfig) -> GridCost {
        GridCost {
            coarse: CoarseGrid::new(geometry, passable, config.cost_resolution_m),
            snap_radius_m: config.snap_radius_m,
        }
    }

    /// The grid the searches run on.
    pub fn coarse(&self) -> &CoarseGrid {
        &self.coarse
    }
}

impl CostModel for GridCost {
    fn distance_matrix(&self, points: &[[f64; 2]]) -> DistanceMatrix {
        path_distance_matrix_snapped(&self.coarse.geometry, &self.coarse.passable, None, points, self.snap_radius_m)
    }
}

/// A [`GridCost`] built from an occupancy grid on its first use. Maps arrive every second but
/// the planner re-solves only when a target is settled or a viewpoint set changes, so most maps
/// are never needed.
#[derive(Debug, Clone)]
pub struct LazyGridCost {
    grid: Grid<i8>,
    config: PathCostConfig,
    cost: OnceCell<GridCost>,
}

impl LazyGridCost {
    pub fn new(grid: Grid<i8>, config: &PathCostConfig) -> LazyGridCost {
        LazyGridCost { grid, config: *config, cost: OnceCell::new() }
    }

    /// The travel costs, built now if they were not yet.
    pub fn get(&self) -> &GridCost {
        self.cost.get_or_init(|| GridCost::from_occupancy(&self.grid, &self.config))
    }
}

impl CostModel for LazyGridCost {
    fn distance_matrix(&self, points: &[[f64; 2]]) -> DistanceMatrix {
        self.get().distance_matrix(points)
    }

    fn frontier_near(&self, p: [f64; 2], radius_m: f64) -> bool {
        frontier_near(&self.grid, self.config.free_at, self.config.occupied_at, p, radius_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_grid::occupancy::{FREE, OCCUPIED, UNKNOWN};

    #[test]
    fn a_frontier_is_near_where_known_free_space_meets_unknown() {
        // Free on the left half of a 2 m square, unknown on the right, a wall along the bottom.
        let g = GridGeometry::new(0.05, [0.0, 0.0], 40, 40);
        let mut grid = Grid::new(g, UNKNOWN);
        for r in 0..40 {
            for c in 0..20 {
                grid.cells[g.index(c, r)] = if r < 2 { OCCUPIED } else { FREE };
            }
        }
        let near = |p: [f64; 2], radius: f64| frontier_near(&grid, 25, 65, p, radius);
        assert!(near([0.9, 1.0], 0.2), "the edge at x = 1 m");
        assert!(!near([0.5, 1.0], 0.4), "0.5 m from the edge");
        assert!(near([0.5, 1.0], 0.5));
        assert!(!near([0.9, 0.03], 0.06), "the wall is no frontier");
        // The free cells at the grid's border face unknown space beyond it.
        assert!(near([0.3, 1.97], 0.1));
        let cost = LazyGridCost::new(grid.clone(), &PathCostConfig::default());
        assert_eq!(cost.frontier_near([0.5, 1.0], 0.4), near([0.5, 1.0], 0.4));
        assert!(EuclideanCost.frontier_near([0.5, 1.0], 0.0), "no map: cannot tell");
    }

    #[test]
    fn occupied_cells_are_inflated_and_unknown_cells_are_not() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 40, 20);
        let mut grid = Grid::new(g, FREE);
        grid.cells[g.index(10, 10)] = OCCUPIED;
        for r in 0..20 {
            grid.cells[g.index(30, r)] = UNKNOWN;
        }
        let passable = passable_from_occupancy(&grid, 0.25, 25, 65);
        assert!(!passable[g.index(10, 10)] && !passable[g.index(15, 10)] && passable[g.index(16, 10)]);
        assert!(!passable[g.index(30, 5)] && passable[g.index(29, 5)]);
    }

    #[test]
    fn points_in_walls_snap_to_the_nearest_free_cell_or_are_unreachable() {
        let g = GridGeometry::new(0.1, [0.0, 0.0], 20, 10);
        let mut passable = vec![true; g.n_cells()];
        for r in 0..10 {
            for c in 8..12 {
                passable[g.index(c, r)] = false;
            }
        }
        assert_eq!(snap_to_passable(&g, &passable, [0.85, 0.55], 0.3), Some(g.index(7, 5)));
        assert_eq!(snap_to_passable(&g, &passable, [0.35, 0.55], 0.3), Some(g.index(3, 5)));
        let m = path_distance_matrix_snapped(&g, &passable, None, &[[0.35, 0.55], [0.85, 0.55], [1.5, 0.5]], 0.3);
        assert!((m.get(0, 1) - 0.5).abs() < 1e-6, "{}", m.get(0, 1));
        assert!(m.get(0, 2).is_infinite() && m.get(2, 1).is_infinite());
    }

    #[test]
    fn a_wall_makes_path_costs_longer_than_straight_lines() {
        // A 4 m x 2 m room with a wall at x = 2 m open only near the top.
        let g = GridGeometry::new(0.05, [0.0, 0.0], 80, 40);
        let mut passable = vec![true; g.n_cells()];
        for r in 0..32 {
            passable[g.index(40, r)] = false;
        }
        let points = [[1.0, 0.5], [3.0, 0.5], [1.0, 1.8]];
        let m = path_distance_matrix(&g, &passable, None, &points);
        let e = DistanceMatrix::euclidean(&points);
        // Up 1.1 m to the gap and down again: at least 2 * hypot(1.0, 1.1) = 2.97 m.
        assert!(m.get(0, 1) > 2.9, "{} vs {}", m.get(0, 1), e.get(0, 1));
        assert!((m.get(0, 1) - m.get(1, 0)).abs() < 1e-9);
        assert!((m.get(0, 2) - e.get(0, 2)).abs() < 0.05 * e.get(0, 2));
        assert!(m.get(0, 2) >= e.get(0, 2));
    }

    #[test]
    fn coarsening_keeps_a_narrow_door_open_and_a_wall_closed() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 80, 40);
        let mut passable = vec![true; g.n_cells()];
        // A 0.6 m thick wall (an inflated thin wall) with a 0.3 m gap.
        for r in 0..40 {
            for c in 30..42 {
                if !(20..26).contains(&r) {
                    passable[g.index(c, r)] = false;
                }
            }
        }
        let coarse = CoarseGrid::new(&g, &passable, 0.2);
        assert_eq!(coarse.factor, 4);
        assert_eq!((coarse.geometry.width, coarse.geometry.height), (20, 10));
        let cg = &coarse.geometry;
        let a = snap_to_passable(cg, &coarse.passable, [0.5, 0.5], 0.5).expect("left side");
        let b = snap_to_passable(cg, &coarse.passable, [3.5, 0.5], 0.5).expect("right side");
        let d = dijkstra(cg, &coarse.passable, &[a], None);
        assert!(d[b].is_finite());
        for r in 20..26 {
            for c in 30..42 {
                passable[g.index(c, r)] = false;
            }
        }
        let coarse = CoarseGrid::new(&g, &passable, 0.2);
        let d = dijkstra(&coarse.geometry, &coarse.passable, &[a], None);
        assert!(d[b].is_infinite());
    }

    #[test]
    fn coarsening_crops_to_the_passable_cells() {
        let g = GridGeometry::new(0.05, [-5.0, -5.0], 200, 200);
        let mut passable = vec![false; g.n_cells()];
        for r in 101..150 {
            for c in 50..61 {
                passable[g.index(c, r)] = true;
            }
        }
        let coarse = CoarseGrid::new(&g, &passable, 0.2);
        // Aligned to multiples of 4 fine cells: columns 48..64, rows 100..152.
        let o = coarse.geometry.origin;
        assert!((o[0] - (-5.0 + 48.0 * 0.05)).abs() < 1e-9 && (o[1] - (-5.0 + 100.0 * 0.05)).abs() < 1e-9, "{o:?}");
        assert_eq!((coarse.geometry.width, coarse.geometry.height), (4, 13));
        assert!(coarse.passable.iter().all(|p| *p));
        let none = CoarseGrid::new(&g, &vec![false; g.n_cells()], 0.2);
        assert_eq!(none.passable, vec![false]);
    }
}
