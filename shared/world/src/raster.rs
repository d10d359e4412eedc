//! The ground-truth floor-plan raster.

use crate::world::solids;
use crate::{Environment, Footprint, GroundTruthGrid};

pub fn rasterize(env: &Environment, resolution_m: f64, height_m: f64) -> GroundTruthGrid {
    if !(resolution_m > 0.0 && resolution_m.is_finite()) {
        return GroundTruthGrid {
            resolution_m,
            origin: [0.0, 0.0],
            width: 0,
            height: 0,
            occupied: Vec::new(),
            reachable: Vec::new(),
        };
    }
    // A tiny slack so that 20 m / 0.05 m gives 400 cells, not 401.
    let n_x = (env.width_m / resolution_m - 1e-9).ceil().max(0.0) as usize;
    let n_y = (env.height_m / resolution_m - 1e-9).ceil().max(0.0) as usize;
    let mut grid = GroundTruthGrid {
        resolution_m,
        origin: [0.0, 0.0],
        width: n_x,
        height: n_y,
        occupied: vec![false; n_x * n_y],
        reachable: vec![false; n_x * n_y],
    };
    if n_x == 0 || n_y == 0 {
        return grid;
    }

    for s in solids(env) {
        let (z_lo, z_hi) = (s.center[2] - s.half_extents[2], s.center[2] + s.half_extents[2]);
        if !(z_lo <= height_m && height_m <= z_hi) {
            continue;
        }
        let f = Footprint {
            center: [s.center[0], s.center[1]],
            half_extents: [s.half_extents[0], s.half_extents[1]],
            yaw_rad: s.yaw_rad,
        };
        let (lo, hi) = f.aabb();
        let Some((x0, x1)) = cell_range(lo[0], hi[0], resolution_m, n_x) else {
            continue;
        };
        let Some((y0, y1)) = cell_range(lo[1], hi[1], resolution_m, n_y) else {
            continue;
        };
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                if f.contains(grid.cell_center(ix, iy)) {
                    grid.occupied[iy * n_x + ix] = true;
                }
            }
        }
    }

    // Flood fill from the start cell.
    let start = [env.robot_start.x, env.robot_start.y];
    if let Some((sx, sy)) = grid.cell_of(start) {
        let first = grid.cell_index(sx, sy);
        if !grid.occupied[first] {
            let mut stack = vec![first];
            grid.reachable[first] = true;
            while let Some(i) = stack.pop() {
                let (ix, iy) = (i % n_x, i / n_x);
                let mut visit = |j: usize| {
                    if !grid.occupied[j] && !grid.reachable[j] {
                        grid.reachable[j] = true;
                        stack.push(j);
                    }
                };
                if ix > 0 {
                    visit(i - 1);
                }
                if ix + 1 < n_x {
                    visit(i + 1);
                }
                if iy > 0 {
                    visit(i - n_x);
                }
                if iy + 1 < n_y {
                    visit(i + n_x);
                }
            }
        }
    }
    grid
}

/// The cells whose centres lie in `[lo, hi]` along one axis, clamped to `0..n`.
fn cell_range(lo: f64, hi: f64, res: f64, n: usize) -> Option<(usize, usize)> {
    let first = (lo / res - 0.5).ceil().max(0.0);
    let last = (hi / res - 0.5).floor().min(n as f64 - 1.0);
    (first <= last).then_some((first as usize, last as usize))
}

impl GroundTruthGrid {
    /// The number of cells.
    pub fn n_cells(&self) -> usize {
        self.width * self.height
    }

    /// The row-major index of cell `(ix, iy)`.
    pub fn cell_index(&self, ix: usize, iy: usize) -> usize {
        iy * self.width + ix
    }

    /// The map-frame centre of cell `(ix, iy)`.
    pub fn cell_center(&self, ix: usize, iy: usize) -> [f64; 2] {
        [self.origin[0] + (ix as f64 + 0.5) * self.resolution_m, self.origin[1] + (iy as f64 + 0.5) * self.resolution_m]
    }

    /// The cell containing the map-frame point `p`, or `None` outside the grid.
    pub fn cell_of(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        let fx = ((p[0] - self.origin[0]) / self.resolution_m).floor();
        let fy = ((p[1] - self.origin[1]) / self.resolution_m).floor();
        let inside = fx >= 0.0 && fy >= 0.0 && fx < self.width as f64 && fy < self.height as f64;
        inside.then_some((fx as usize, fy as usize))
    }

    /// Whether the cell containing `p` is occupied; `None` outside the grid.
    pub fn is_occupied_at(&self, p: [f64; 2]) -> Option<bool> {
        let (ix, iy) = self.cell_of(p)?;
        self.occupied.get(self.cell_index(ix, iy)).copied()
    }

    /// Whether the cell containing `p` is reachable free space; `false` outside the grid.
    pub fn is_reachable_at(&self, p: [f64; 2]) -> bool {
        self.cell_of(p).and_then(|(ix, iy)| self.reachable.get(self.cell_index(ix, iy)).copied()).unwrap_or(false)
    }
}
