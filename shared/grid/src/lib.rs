//! Grids in the plane: geometry (cell <-> world), occupancy values, line tracing, the Euclidean
//! distance transform (whole, or capped and kept up to date as cells change), obstacle inflation
//! and shortest paths (Dijkstra, A*) over 8-connected cells, and the ROS `map_server` map format
//! ([`mapfile`], parsed from text and bytes).
//!
//! Architecture invariant: plain data and algorithms, no IPC and no I/O; SLAM, the viewpoint
//! generator and the navigator share these so that "free", "distance" and "reachable" mean the
//! same thing everywhere.

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod clearance;
mod distance;
pub mod mapfile;
mod search;

pub use clearance::{Clearance, MAX_CLEARANCE_CELLS, RowSpan, span_cells};
pub use distance::{distance_transform, inflate};
pub use search::{astar, dijkstra, path_length_m};

/// Occupancy values of a [`Grid<i8>`], as in ROS and the `OccupancyGrid` message.
pub mod occupancy {
    pub const UNKNOWN: i8 = -1;
    pub const FREE: i8 = 0;
    pub const OCCUPIED: i8 = 100;

    /// What a cell value means, given the thresholds (occupied at or above `occupied_at`, free
    /// at or below `free_at`, values in between count as unknown).
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum CellState {
        Unknown,
        Free,
        Occupied,
    }

    pub fn classify(value: i8, free_at: i8, occupied_at: i8) -> CellState {
        if value < 0 {
            CellState::Unknown
        } else if value >= occupied_at {
            CellState::Occupied
        } else if value <= free_at {
            CellState::Free
        } else {
            CellState::Unknown
        }
    }

    /// The smallest window of `grid` that holds every cell with a value (not -1), grown by
    /// `margin` cells on each side and clamped to the grid. Every cost of a map consumer grows with
    /// the cell count, so a large, mostly unknown SLAM grid is worth cropping; results are in world
    /// coordinates and a consumer that keeps state across grids must follow the moving window. The grid itself when no
    /// cell is known.
    pub fn crop_to_known(grid: &crate::Grid<i8>, margin: usize) -> crate::Grid<i8> {
        let g = &grid.geometry;
        let (mut c0, mut r0, mut c1, mut r1) = (usize::MAX, usize::MAX, 0, 0);
        for r in 0..g.height {
            let row = &grid.cells[r * g.width..(r + 1) * g.width];
            if let (Some(first), Some(last)) = (row.iter().position(|v| *v >= 0), row.iter().rposition(|v| *v >= 0)) {
                c0 = c0.min(first);
                c1 = c1.max(last);
                r0 = r0.min(r);
                r1 = r1.max(r);
            }
        }
        if c0 == usize::MAX {
            return grid.clone();
        }
        let (c0, r0) = (c0.saturating_sub(margin), r0.saturating_sub(margin));
        let (c1, r1) = ((c1 + margin).min(g.width - 1), (r1 + margin).min(g.height - 1));
        let (w, h) = (c1 - c0 + 1, r1 - r0 + 1);
        let origin = [g.origin[0] + c0 as f64 * g.resolution_m, g.origin[1] + r0 as f64 * g.resolution_m];
        let mut cells = Vec::with_capacity(w * h);
        for r in r0..=r1 {
            cells.extend_from_slice(&grid.cells[r * g.width + c0..r * g.width + c1 + 1]);
        }
        crate::Grid { geometry: crate::GridGeometry::new(g.resolution_m, origin, w, h), cells }
    }
}

/// The 8 steps to a cell's neighbours, `(d_col, d_row, length in cells)`, edges first.
pub(crate) const STEPS8: [(isize, isize, f64); 8] = [
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, std::f64::consts::SQRT_2),
    (1, -1, std::f64::consts::SQRT_2),
    (-1, 1, std::f64::consts::SQRT_2),
    (-1, -1, std::f64::consts::SQRT_2),
];

/// Where a grid lies: `width x height` square cells of `resolution_m`, cell `(0, 0)` with its
/// lower-left corner at `origin`, rows from the bottom (y grows with the row).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridGeometry {
    pub resolution_m: f64,
    pub origin: [f64; 2],
    pub width: usize,
    pub height: usize,
}

impl GridGeometry {
    pub fn new(resolution_m: f64, origin: [f64; 2], width: usize, height: usize) -> GridGeometry {
        GridGeometry { resolution_m, origin, width, height }
    }

    /// A geometry covering `[min, max]` at `resolution_m`.
    pub fn covering(min: [f64; 2], max: [f64; 2], resolution_m: f64) -> GridGeometry {
        let width = ((max[0] - min[0]) / resolution_m).ceil().max(1.0) as usize;
        let height = ((max[1] - min[1]) / resolution_m).ceil().max(1.0) as usize;
        GridGeometry { resolution_m, origin: min, width, height }
    }

    pub fn n_cells(&self) -> usize {
        self.width * self.height
    }

    pub fn index(&self, col: usize, row: usize) -> usize {
        row * self.width + col
    }

    /// `(col, row)` of an index.
    pub fn cell(&self, index: usize) -> (usize, usize) {
        (index % self.width, index / self.width)
    }

    pub fn contains(&self, col: i64, row: i64) -> bool {
        col >= 0 && row >= 0 && (col as usize) < self.width && (row as usize) < self.height
    }

    /// The (possibly outside) cell that contains a world point.
    pub fn world_to_cell_unchecked(&self, p: [f64; 2]) -> (i64, i64) {
        (
            floor_to_i64((p[0] - self.origin[0]) / self.resolution_m),
            floor_to_i64((p[1] - self.origin[1]) / self.resolution_m),
        )
    }

    /// The cell that contains a world point, if it is inside the grid.
    pub fn world_to_cell(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        let (c, r) = self.world_to_cell_unchecked(p);
        self.contains(c, r).then_some((c as usize, r as usize))
    }

    /// The index of the cell that contains a world point, if inside.
    pub fn world_to_index(&self, p: [f64; 2]) -> Option<usize> {
        self.world_to_cell(p).map(|(c, r)| self.index(c, r))
    }

    pub fn cell_center(&self, col: usize, row: usize) -> [f64; 2] {
        [
            self.origin[0] + (col as f64 + 0.5) * self.resolution_m,
            self.origin[1] + (row as f64 + 0.5) * self.resolution_m,
        ]
    }

    pub fn index_center(&self, index: usize) -> [f64; 2] {
        let (c, r) = self.cell(index);
        self.cell_center(c, r)
    }

    /// The indices of the up to 8 neighbours of a cell, with their step lengths in cells (1 or
    /// sqrt 2).
    pub fn neighbours8(&self, index: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (c, r) = self.cell(index);
        STEPS8.iter().filter_map(move |&(dc, dr, len)| {
            let (nc, nr) = (c as i64 + dc as i64, r as i64 + dr as i64);
            self.contains(nc, nr).then(|| (self.index(nc as usize, nr as usize), len))
        })
    }

    /// The indices of the up to 4 edge neighbours of a cell.
    pub fn neighbours4(&self, index: usize) -> impl Iterator<Item = usize> + '_ {
        self.neighbours8(index).filter(|(_, len)| *len == 1.0).map(|(i, _)| i)
    }
}

/// Values on a grid, row-major from the bottom row.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Grid<T> {
    pub geometry: GridGeometry,
    pub cells: Vec<T>,
}

impl<T: Clone> Grid<T> {
    pub fn new(geometry: GridGeometry, fill: T) -> Grid<T> {
        Grid { geometry, cells: vec![fill; geometry.n_cells()] }
    }

    pub fn get(&self, col: usize, row: usize) -> Option<&T> {
        (col < self.geometry.width && row < self.geometry.height).then(|| &self.cells[self.geometry.index(col, row)])
    }

    /// The value at a world point, if inside.
    pub fn at_world(&self, p: [f64; 2]) -> Option<&T> {
        self.geometry.world_to_index(p).map(|i| &self.cells[i])
    }
}

/// `v.floor() as i64` without a call into libm (the default x86-64 target has no rounding
/// instruction, and cell lookups are in every inner loop): the same value for every input, NaN
/// and the saturating ends included.
#[inline]
pub fn floor_to_i64(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) > v { t.saturating_sub(1) } else { t }
}

/// Visits the cells of the digital line from `a` to `b` (both included, Bresenham), in order,
/// until `visit` returns false. Returns true when the whole line was visited.
pub fn trace_line(a: (i64, i64), b: (i64, i64), mut visit: impl FnMut(i64, i64) -> bool) -> bool {
    let (mut x, mut y) = a;
    let dx = (b.0 - a.0).abs();
    let dy = -(b.1 - a.1).abs();
    let sx = if a.0 < b.0 { 1 } else { -1 };
    let sy = if a.1 < b.1 { 1 } else { -1 };
    let mut err = dx + dy;
    loop {
        if !visit(x, y) {
            return false;
        }
        if (x, y) == b {
            return true;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// True when the straight line between two world points crosses no cell for which `blocked`
/// is true (cells outside the grid are blocked).
pub fn line_of_sight(geometry: &GridGeometry, from: [f64; 2], to: [f64; 2], blocked: impl Fn(usize) -> bool) -> bool {
    let a = geometry.world_to_cell_unchecked(from);
    let b = geometry.world_to_cell_unchecked(to);
    trace_line(a, b, |c, r| geometry.contains(c, r) && !blocked(geometry.index(c as usize, r as usize)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_to_i64_is_floor_then_cast() {
        let special = [0.0, -0.0, 0.5, -0.5, 1.0, -1.0, -1e-300, 2.5e15, -2.5e15, 1e19, -1e19, f64::NAN, f64::INFINITY];
        for v in special.into_iter().chain((-2000..2000).map(|i| f64::from(i) * 0.0137)) {
            assert_eq!(floor_to_i64(v), v.floor() as i64, "{v}");
        }
    }

    #[test]
    fn cropping_keeps_the_known_cells_where_they_were() {
        let g = GridGeometry::new(0.05, [-1.0, 2.0], 50, 40);
        let mut grid = Grid::new(g, occupancy::UNKNOWN);
        grid.cells[g.index(10, 5)] = 0;
        grid.cells[g.index(20, 30)] = 100;
        let cropped = occupancy::crop_to_known(&grid, 2);
        let cg = cropped.geometry;
        assert_eq!((cg.width, cg.height), (15, 30));
        for (c, r, v) in [(10, 5, 0i8), (20, 30, 100)] {
            assert_eq!(cropped.at_world(g.cell_center(c, r)), Some(&v));
        }
        assert_eq!(occupancy::crop_to_known(&grid, 100).geometry, g, "clamped to the grid");
        assert_eq!(occupancy::crop_to_known(&Grid::new(g, occupancy::UNKNOWN), 2), Grid::new(g, occupancy::UNKNOWN));
    }

    use proptest::prelude::*;

    #[test]
    fn trace_line_visits_both_ends_and_is_connected() {
        let mut cells = Vec::new();
        assert!(trace_line((0, 0), (5, 2), |x, y| {
            cells.push((x, y));
            true
        }));
        assert_eq!(cells.first(), Some(&(0, 0)));
        assert_eq!(cells.last(), Some(&(5, 2)));
        assert_eq!(cells.len(), 6);
        for w in cells.windows(2) {
            assert!((w[0].0 - w[1].0).abs() <= 1 && (w[0].1 - w[1].1).abs() <= 1);
        }
        let mut n = 0;
        assert!(!trace_line((0, 0), (9, 0), |_, _| {
            n += 1;
            n < 3
        }));
        assert_eq!(n, 3);
    }

    #[test]
    fn line_of_sight_is_blocked_by_a_wall_cell() {
        let g = GridGeometry::new(0.1, [0.0, 0.0], 20, 20);
        let wall = g.index(10, 5);
        assert!(!line_of_sight(&g, [0.05, 0.55], [1.95, 0.55], |i| i == wall));
        assert!(line_of_sight(&g, [0.05, 1.55], [1.95, 1.55], |i| i == wall));
        assert!(!line_of_sight(&g, [0.05, 0.55], [2.5, 0.55], |_| false), "leaving the grid blocks");
    }

    #[test]
    fn occupancy_values_classify_with_thresholds() {
        use occupancy::*;
        assert_eq!(classify(UNKNOWN, 25, 65), CellState::Unknown);
        assert_eq!(classify(0, 25, 65), CellState::Free);
        assert_eq!(classify(50, 25, 65), CellState::Unknown);
        assert_eq!(classify(100, 25, 65), CellState::Occupied);
    }

    proptest! {
        #[test]
        fn cell_index_and_world_round_trip(col in 0usize..300, row in 0usize..200, ox in -50.0f64..50.0, oy in -50.0f64..50.0) {
            let g = GridGeometry::new(0.05, [ox, oy], 300, 200);
            let i = g.index(col, row);
            prop_assert_eq!(g.cell(i), (col, row));
            prop_assert_eq!(g.world_to_cell(g.cell_center(col, row)), Some((col, row)));
            prop_assert_eq!(g.world_to_index(g.index_center(i)), Some(i));
        }
    }
}
