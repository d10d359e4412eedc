//! ROS `map_server` maps: occupied and unknown pixels become rectangles of wall.

use vantage_grid::Grid;
use vantage_grid::occupancy::{CellState, classify};

use super::rects::cover_with_rectangles;
use super::{ImportConfig, ImportError, Plan, PlanWall};

/// The plan of a decoded map (`described` says what it is, for the file's header).
///
/// Cells are classified with the robot description's occupancy thresholds (a `trinary` map's
/// 0, 100 and -1 are free, occupied and unknown whatever they are). The environment keeps the
/// known cells' bounding box, grown by a cell wherever a free cell lies on its edge, so that the
/// free space is closed. Every cell that is not free is blocked (unknown is outside the
/// building), and the blocked cells are covered by rectangles.
pub fn rosmap_plan(grid: &Grid<i8>, described: &str, cfg: &ImportConfig) -> Result<Plan, ImportError> {
    cfg.validate()?;
    let g = &grid.geometry;
    let occupancy = cfg.robot.occupancy;
    let state =
        |col: usize, row: usize| classify(grid.cells[g.index(col, row)], occupancy.free_at, occupancy.occupied_at);
    // Bounding boxes as (col0, row0, col1, row1), inclusive.
    let (mut known, mut free): (Option<[i64; 4]>, Option<[i64; 4]>) = (None, None);
    let extend = |b: &mut Option<[i64; 4]>, c: i64, r: i64| {
        *b = Some(match *b {
            None => [c, r, c, r],
            Some([c0, r0, c1, r1]) => [c0.min(c), r0.min(r), c1.max(c), r1.max(r)],
        });
    };
    let mut n_free = 0usize;
    for row in 0..g.height {
        for col in 0..g.width {
            let s = state(col, row);
            if s != CellState::Unknown {
                extend(&mut known, col as i64, row as i64);
            }
            if s == CellState::Free {
                extend(&mut free, col as i64, row as i64);
                n_free += 1;
            }
        }
    }
    let (Some(known), Some(free)) = (known, free) else {
        return Err(ImportError::Plan(format!("{described}: no free cell: nothing to import")));
    };
    let crop =
        [known[0].min(free[0] - 1), known[1].min(free[1] - 1), known[2].max(free[2] + 1), known[3].max(free[3] + 1)];
    let (w, h) = ((crop[2] - crop[0] + 1) as usize, (crop[3] - crop[1] + 1) as usize);
    let mut blocked = vec![true; w * h];
    for row in 0..h {
        for col in 0..w {
            let (c, r) = (crop[0] + col as i64, crop[1] + row as i64);
            let inside = c >= 0 && r >= 0 && (c as usize) < g.width && (r as usize) < g.height;
            if inside && state(c as usize, r as usize) == CellState::Free {
                blocked[row * w + col] = false;
            }
        }
    }
    let rects = cover_with_rectangles(w, h, &blocked);
    let res = g.resolution_m;
    let at = |cells: usize| cells as f64 * res * cfg.scale;
    let walls = rects
        .iter()
        .map(|r| PlanWall::Rect { min: [at(r.col), at(r.row)], max: [at(r.col + r.width), at(r.row + r.height)] })
        .collect();
    let origin = [g.origin[0] + crop[0] as f64 * res, g.origin[1] + crop[1] as f64 * res];
    Ok(Plan {
        source: vec![
            format!("{described}."),
            format!(
                "Kept {w} x {h} pixels from column {}, row {} (from the bottom); {n_free} free. The occupied and unknown \
                 pixels ({}) are walls: {} rectangles.",
                crop[0],
                crop[1],
                blocked.iter().filter(|b| **b).count(),
                rects.len()
            ),
            format!(
                "The map's point (x, y) is at ({} (x - {}), {} (y - {})).",
                cfg.scale,
                round6(origin[0]),
                cfg.scale,
                round6(origin[1])
            ),
        ],
        width_m: at(w),
        height_m: at(h),
        walls,
        interior: None,
    })
}

fn round6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6 + 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_grid::GridGeometry;

    #[test]
    fn a_room_open_to_the_unknown_is_closed_and_its_walls_are_rectangles() {
        // 6 x 4 cells at 0.5 m: a free room with an occupied west wall; the rest unknown, and the
        // free cells reach the east edge of the image.
        let g = GridGeometry::new(0.5, [-1.0, 2.0], 6, 4);
        let mut grid = Grid::new(g, -1i8);
        for row in 1..3 {
            grid.cells[g.index(1, row)] = 100;
            for col in 2..6 {
                grid.cells[g.index(col, row)] = 0;
            }
        }
        let cfg = ImportConfig { scale: 2.0, ..ImportConfig::default() };
        let plan = rosmap_plan(&grid, "room.yaml", &cfg).unwrap();
        // Columns 1..=6 (one beyond the image), rows 0..=3: 6 x 4 cells of 1 m at scale 2.
        assert_eq!((plan.width_m, plan.height_m), (6.0, 4.0));
        let mut blocked_area = 0.0;
        for w in &plan.walls {
            let PlanWall::Rect { min, max } = w else { panic!("{w:?}") };
            blocked_area += (max[0] - min[0]) * (max[1] - min[1]);
            // No wall covers a free cell (columns 1..5 of the crop, rows 1..3, 1 m cells).
            assert!(max[0] <= 1.0 || min[0] >= 5.0 || max[1] <= 1.0 || min[1] >= 3.0, "{w:?}");
        }
        // The rectangles may overlap, so they cover at least the 16 blocked cells.
        assert!(blocked_area >= 16.0, "{blocked_area}");
        assert!(plan.source[2].contains("(2 (x - -0.5), 2 (y - 2))"), "{:?}", plan.source);
    }

    #[test]
    fn a_map_without_free_cells_is_an_error() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 3, 3);
        let e = rosmap_plan(&Grid::new(g, 100i8), "walls.yaml", &ImportConfig::default()).unwrap_err();
        assert_eq!(e.to_string(), "walls.yaml: no free cell: nothing to import");
    }
}
