//! Planning: the goal cell (or the nearest passable cell within the search radius), A* with the
//! obstacle penalty, string pulling under line of sight and densification; and the check of a
//! path against a newer map.

use crate::NavigatorConfig;
use crate::costmap::CostMap;
use std::collections::VecDeque;
use vantage_geometry::point_distance;
use vantage_grid::{GridGeometry, astar};

/// Why no path was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PlanFailure {
    /// The robot is outside the grid.
    StartOutside,
    /// No passable cell within the goal search radius.
    GoalBlocked,
    /// The goal is passable but not connected to the robot.
    NoPath,
}

/// The cells a plan from `robot` may use: the passable cells, plus the escape cells around the
/// robot (see [`NavigatorConfig::escape_radius_m`]) and the robot's own cell.
pub(crate) fn plan_passable(cm: &CostMap, config: &NavigatorConfig, robot: [f64; 2]) -> Option<(Vec<bool>, usize)> {
    let g = &cm.geometry;
    let start = g.world_to_index(robot)?;
    let mut passable = cm.passable.clone();
    let (sc, sr) = g.cell(start);
    let reach = (config.escape_radius_m / g.resolution_m).ceil() as i64;
    for dr in -reach..=reach {
        for dc in -reach..=reach {
            let (c, r) = (sc as i64 + dc, sr as i64 + dr);
            if g.contains(c, r) {
                let i = g.index(c as usize, r as usize);
                if !passable[i] && escape_cell_ok(cm, config, robot, start, i) {
                    passable[i] = true;
                }
            }
        }
    }
    passable[start] = true;
    Some((passable, start))
}

/// Whether an impassable cell may be used to leave the inflation zone from the robot's cell.
fn escape_cell_ok(cm: &CostMap, config: &NavigatorConfig, robot: [f64; 2], robot_cell: usize, i: usize) -> bool {
    if i == robot_cell {
        return true;
    }
    let c = cm.geometry.index_center(i);
    if (c[0] - robot[0]).hypot(c[1] - robot[1]) > config.escape_radius_m || !cm.known_free[i] {
        return false;
    }
    let needed = (config.robot_radius_m + config.escape_clearance_m).min(f64::from(cm.dist_m()[robot_cell]));
    f64::from(cm.dist_m()[i]) >= needed
}

/// A path from `robot` to `goal` (or to the nearest passable cell within the search radius):
/// world points, the first the robot's position, the last the goal reached; and whether it
/// reaches the goal. With `approach`, a goal no path reaches is replaced by the reachable cell
/// nearest it, when that is nearer the goal than the robot by `goal_search_radius_m`; the
/// path then does not reach the goal.
pub(crate) fn plan_path(
    cm: &CostMap,
    config: &NavigatorConfig,
    robot: [f64; 2],
    goal: [f64; 2],
    approach: bool,
) -> Result<(Vec<[f64; 2]>, bool), PlanFailure> {
    let (passable, start) = plan_passable(cm, config, robot).ok_or(PlanFailure::StartOutside)?;
    let candidates = goal_candidates(cm, config, &passable, goal);
    let failure = if candidates.is_empty() { PlanFailure::GoalBlocked } else { PlanFailure::NoPath };
    for (cell, end) in candidates {
        if let Some(points) = path_to(cm, config, &passable, robot, start, cell, end) {
            return Ok((points, true));
        }
    }
    if approach && let Some(cell) = nearest_reachable(cm, &passable, start, goal) {
        let end = cm.geometry.index_center(cell);
        let gain = point_distance(robot, goal) - point_distance(end, goal);
        if gain > config.goal_search_radius_m
            && let Some(points) = path_to(cm, config, &passable, robot, start, cell, end)
        {
            return Ok((points, false));
        }
    }
    Err(failure)
}

/// A* from the robot's cell to `cell`, ending at `end`, string-pulled and densified.
fn path_to(
    cm: &CostMap,
    config: &NavigatorConfig,
    passable: &[bool],
    robot: [f64; 2],
    start: usize,
    cell: usize,
    end: [f64; 2],
) -> Option<Vec<[f64; 2]>> {
    let g = &cm.geometry;
    let cells = astar(g, passable, Some(&cm.penalty), start, cell)?;
    let mut points: Vec<[f64; 2]> = cells.iter().map(|i| g.index_center(*i)).collect();
    // The robot and the goal lie in the first and last cells.
    points[0] = robot;
    let last = points.len() - 1;
    points[last] = end;
    let mut points = string_pull(cm, config, passable, &cells, &points);
    if points.len() == 1 {
        points.push(end);
    }
    Some(densify(&points, config.densify_step_m))
}

/// The passable cell connected to `start` (8-connected) whose centre is nearest `goal`; ties go
/// to the lower index.
fn nearest_reachable(cm: &CostMap, passable: &[bool], start: usize, goal: [f64; 2]) -> Option<usize> {
    let g = &cm.geometry;
    let mut seen = vec![false; g.n_cells()];
    let mut queue = VecDeque::from([start]);
    seen[start] = true;
    let mut best: Option<(f64, usize)> = None;
    while let Some(i) = queue.pop_front() {
        let d = point_distance(g.index_center(i), goal);
        if best.is_none_or(|(bd, bi)| d < bd || (d == bd && i < bi)) {
            best = Some((d, i));
        }
        for (j, _) in g.neighbours8(i) {
            if passable[j] && !seen[j] {
                seen[j] = true;
                queue.push_back(j);
            }
        }
    }
    best.map(|(_, i)| i)
}

/// The cells to aim for, best first, each with the point to end at: the goal's own cell when it
/// is passable, else the nearest passable cell of each group of passable cells within the
/// search radius (a group beyond a wall may be unreachable while another is not).
fn goal_candidates(
    cm: &CostMap,
    config: &NavigatorConfig,
    passable: &[bool],
    goal: [f64; 2],
) -> Vec<(usize, [f64; 2])> {
    let g = &cm.geometry;
    if let Some(i) = g.world_to_index(goal)
        && passable[i]
    {
        return vec![(i, goal)];
    }
    let (gc, gr) = g.world_to_cell_unchecked(goal);
    let reach = (config.goal_search_radius_m / g.resolution_m).ceil() as i64 + 1;
    let side = (2 * reach + 1) as usize;
    // Window-local flags: in the search disk and passable; visited by the grouping.
    let mut inside = vec![false; side * side];
    let mut dist = vec![f64::INFINITY; side * side];
    for dr in -reach..=reach {
        for dc in -reach..=reach {
            let (c, r) = (gc + dc, gr + dr);
            if !g.contains(c, r) {
                continue;
            }
            let i = g.index(c as usize, r as usize);
            let p = g.index_center(i);
            let d = (p[0] - goal[0]).hypot(p[1] - goal[1]);
            if passable[i] && d <= config.goal_search_radius_m {
                let w = ((dr + reach) as usize) * side + (dc + reach) as usize;
                inside[w] = true;
                dist[w] = d;
            }
        }
    }
    let mut groups: Vec<(f64, usize)> = Vec::new();
    let mut seen = vec![false; side * side];
    for w0 in 0..side * side {
        if !inside[w0] || seen[w0] {
            continue;
        }
        let mut best = (dist[w0], w0);
        let mut queue = VecDeque::from([w0]);
        seen[w0] = true;
        while let Some(w) = queue.pop_front() {
            if dist[w] < best.0 || (dist[w] == best.0 && w < best.1) {
                best = (dist[w], w);
            }
            let (wc, wr) = ((w % side) as i64, (w / side) as i64);
            for (dc, dr) in [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)] {
                let (nc, nr) = (wc + dc, wr + dr);
                if nc < 0 || nr < 0 || nc >= side as i64 || nr >= side as i64 {
                    continue;
                }
                let nw = nr as usize * side + nc as usize;
                if inside[nw] && !seen[nw] {
                    seen[nw] = true;
                    queue.push_back(nw);
                }
            }
        }
        groups.push(best);
    }
    groups.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    groups
        .into_iter()
        .take(4)
        .map(|(_, w)| {
            let (c, r) = (gc + (w % side) as i64 - reach, gr + (w / side) as i64 - reach);
            let i = g.index(c as usize, r as usize);
            (i, g.index_center(i))
        })
        .collect()
}

/// String pulling: from each corner, the farthest later point of the path in line of sight
/// (every cell the straight segment touches is usable) over cells no closer to obstacles than
/// the A* path came on that stretch (up to `penalty_distance_m`, less one cell), so that a
/// shortcut keeps the clearance the penalty bought.
fn string_pull(
    cm: &CostMap,
    config: &NavigatorConfig,
    passable: &[bool],
    cells: &[usize],
    points: &[[f64; 2]],
) -> Vec<[f64; 2]> {
    let g = &cm.geometry;
    let far = config.penalty_distance_m as f32;
    let slack = g.resolution_m as f32;
    let dist = cm.dist_m();
    let mut corners = vec![points[0]];
    let mut anchor = 0;
    while anchor + 1 < cells.len() {
        let mut best = anchor + 1;
        let mut min_dist = dist[cells[anchor]].min(dist[cells[anchor + 1]]).min(far);
        for (j, &cell) in cells.iter().enumerate().skip(anchor + 2) {
            min_dist = min_dist.min(dist[cell]);
            let limit = min_dist - slack;
            let clear = segment_cells(g, points[anchor], points[j], |i| passable[i] && dist[i] >= limit);
            if !clear {
                break;
            }
            best = j;
        }
        corners.push(points[best]);
        anchor = best;
    }
    corners
}

/// Visits every cell the straight segment from `a` to `b` touches (both cells where it passes
/// exactly through a cell corner), in order, until `usable` returns false or the segment leaves
/// the grid. Returns true when every cell was usable. Unlike a Bresenham line, the cells of a
/// part of a segment are a subset of the segment's cells, so a path checked once stays valid
/// under any resampling.
pub(crate) fn segment_cells(g: &GridGeometry, a: [f64; 2], b: [f64; 2], mut usable: impl FnMut(usize) -> bool) -> bool {
    let res = g.resolution_m;
    let (ax, ay) = ((a[0] - g.origin[0]) / res, (a[1] - g.origin[1]) / res);
    let (bx, by) = ((b[0] - g.origin[0]) / res, (b[1] - g.origin[1]) / res);
    let (dx, dy) = (bx - ax, by - ay);
    let mut visit = |c: i64, r: i64| g.contains(c, r) && usable(g.index(c as usize, r as usize));
    let (mut c, mut r) = (ax.floor() as i64, ay.floor() as i64);
    if !visit(c, r) {
        return false;
    }
    let axis = |d: f64, from: f64, cell: i64| -> (i64, f64, f64) {
        if d > 0.0 {
            (1, (cell as f64 + 1.0 - from) / d, 1.0 / d)
        } else if d < 0.0 {
            (-1, (from - cell as f64) / -d, -1.0 / d)
        } else {
            (0, f64::INFINITY, f64::INFINITY)
        }
    };
    let (step_c, mut t_c, dt_c) = axis(dx, ax, c);
    let (step_r, mut t_r, dt_r) = axis(dy, ay, r);
    const EPS: f64 = 1e-9;
    loop {
        let t = t_c.min(t_r);
        if t > 1.0 {
            return true;
        }
        if (t_c - t_r).abs() <= EPS {
            // Through a corner: both side cells, then the diagonal one.
            if !visit(c + step_c, r) || !visit(c, r + step_r) {
                return false;
            }
            c += step_c;
            r += step_r;
            t_c += dt_c;
            t_r += dt_r;
        } else if t_c < t_r {
            c += step_c;
            t_c += dt_c;
        } else {
            r += step_r;
            t_r += dt_r;
        }
        if !visit(c, r) {
            return false;
        }
    }
}

/// Inserts points so that no two consecutive points are farther apart than `step_m` (0: none).
fn densify(points: &[[f64; 2]], step_m: f64) -> Vec<[f64; 2]> {
    if step_m <= 0.0 || points.len() < 2 {
        return points.to_vec();
    }
    let mut out = vec![points[0]];
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = (len / step_m).ceil().max(1.0) as usize;
        for k in 1..=n {
            let t = k as f64 / n as f64;
            out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
    }
    out
}

/// Whether the path from segment `from_seg` on crosses a cell a plan from `robot` could not use
/// now (newly occupied, inflated or unknown), or leaves the grid.
pub(crate) fn path_blocked(
    cm: &CostMap,
    config: &NavigatorConfig,
    robot: [f64; 2],
    path: &[[f64; 2]],
    from_seg: usize,
) -> bool {
    let g = &cm.geometry;
    let robot_cell = g.world_to_index(robot);
    let usable = |i: usize| cm.passable[i] || robot_cell.is_some_and(|rc| escape_cell_ok(cm, config, robot, rc, i));
    path.windows(2).skip(from_seg).any(|w| !segment_cells(g, w[0], w[1], usable))
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_grid::occupancy::{FREE, OCCUPIED};
    use vantage_grid::{Grid, GridGeometry};

    /// A 6 m x 4 m room (5 cm cells) with a 1 m x 1 m block in the middle.
    fn room_with_block() -> Grid<i8> {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 120, 80);
        let mut grid = Grid::new(g, FREE);
        for r in 0..80 {
            for c in 0..120 {
                let border = c == 0 || r == 0 || c == 119 || r == 79;
                let block = (50..70).contains(&c) && (30..50).contains(&r);
                if border || block {
                    grid.cells[g.index(c, r)] = OCCUPIED;
                }
            }
        }
        grid
    }

    #[test]
    fn path_goes_around_the_block_with_clearance() {
        let cfg = NavigatorConfig::default();
        let cm = CostMap::build(&room_with_block(), 1, &cfg);
        let path = plan_path(&cm, &cfg, [1.0, 2.0], [5.0, 2.0], false).expect("path").0;
        assert_eq!(path.first(), Some(&[1.0, 2.0]));
        assert_eq!(path.last(), Some(&[5.0, 2.0]));
        for p in &path {
            assert!(cm.dist_at(*p) > cfg.inflation_radius_m(), "{p:?} too close: {}", cm.dist_at(*p));
        }
        for w in path.windows(2) {
            assert!((w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) <= cfg.densify_step_m + 1e-9);
        }
        assert!(!path_blocked(&cm, &cfg, [1.0, 2.0], &path, 0));
    }

    #[test]
    fn a_goal_inside_the_block_moves_to_a_passable_cell_only_when_near_its_edge() {
        let cfg = NavigatorConfig::default();
        let cm = CostMap::build(&room_with_block(), 1, &cfg);
        // 0.2 m inside the inflation zone east of the block (which ends at x = 3.5).
        let path = plan_path(&cm, &cfg, [1.0, 2.0], [3.7, 2.0], false).expect("moved goal").0;
        let end = path[path.len() - 1];
        assert!((end[0] - 3.7).hypot(end[1] - 2.0) <= cfg.goal_search_radius_m);
        assert!(cm.passable[cm.geometry.world_to_index(end).expect("inside")]);
        // The block's centre is 0.5 m from its edge, 0.87 m from the nearest passable cell.
        assert_eq!(plan_path(&cm, &cfg, [1.0, 2.0], [3.0, 2.0], false), Err(PlanFailure::GoalBlocked));
    }

    #[test]
    fn a_robot_that_drifted_into_the_inflation_zone_can_still_plan() {
        let cfg = NavigatorConfig::default();
        let cm = CostMap::build(&room_with_block(), 1, &cfg);
        // 0.23 m from the south wall (whose cells end at y = 0.05), inside the 0.275 m inflation.
        let robot = [1.0, 0.28];
        assert!(!cm.passable[cm.geometry.world_to_index(robot).expect("inside")]);
        let path = plan_path(&cm, &cfg, robot, [5.0, 3.0], false).expect("escape").0;
        assert!(!path_blocked(&cm, &cfg, robot, &path, 0));
    }

    fn cells_of(g: &GridGeometry, a: [f64; 2], b: [f64; 2]) -> Vec<usize> {
        let mut cells = Vec::new();
        segment_cells(g, a, b, |i| {
            cells.push(i);
            true
        });
        cells
    }

    #[test]
    fn segment_cells_include_both_sides_of_a_corner_crossing() {
        let g = GridGeometry::new(1.0, [0.0, 0.0], 4, 4);
        let cells = cells_of(&g, [0.5, 0.5], [2.5, 2.5]);
        let expected: Vec<usize> =
            [(0, 0), (1, 0), (0, 1), (1, 1), (2, 1), (1, 2), (2, 2)].iter().map(|(c, r)| g.index(*c, *r)).collect();
        assert_eq!(cells, expected);
        assert_eq!(cells_of(&g, [0.5, 0.5], [3.5, 0.7]).len(), 4);
        assert!(!segment_cells(&g, [0.5, 0.5], [4.5, 0.5], |_| true), "leaving the grid");
    }

    proptest::proptest! {
        #[test]
        fn a_part_of_a_segment_touches_no_cell_the_segment_does_not(
            ax in 0.0f64..3.0, ay in 0.0f64..3.0, bx in 0.0f64..3.0, by in 0.0f64..3.0, t0 in 0.0f64..1.0, t1 in 0.0f64..1.0,
        ) {
            let g = GridGeometry::new(0.05, [0.0, 0.0], 60, 60);
            let whole = cells_of(&g, [ax, ay], [bx, by]);
            let (t0, t1) = (t0.min(t1), t0.max(t1));
            let at = |t: f64| [ax + t * (bx - ax), ay + t * (by - ay)];
            for c in cells_of(&g, at(t0), at(t1)) {
                proptest::prop_assert!(whole.contains(&c));
            }
            for w in whole.windows(2) {
                let (p, q) = (g.cell(w[0]), g.cell(w[1]));
                proptest::prop_assert!(p.0.abs_diff(q.0) + p.1.abs_diff(q.1) <= 2);
            }
        }
    }

    #[test]
    fn string_pulling_keeps_a_straight_run_as_one_segment() {
        let cfg = NavigatorConfig { densify_step_m: 0.0, ..NavigatorConfig::default() };
        let cm = CostMap::build(&room_with_block(), 1, &cfg);
        // y = 0.75 is 0.7 m from the wall and 0.75 m from the block: no penalty to avoid.
        let path = plan_path(&cm, &cfg, [1.0, 0.75], [5.0, 0.75], false).expect("path").0;
        assert_eq!(path.len(), 2, "{path:?}");
    }
}
