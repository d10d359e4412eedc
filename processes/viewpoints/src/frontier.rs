//! Exploration viewpoints (paper 4.1): frontier cells, their clusters, and the closest frontier.

use crate::{DistanceField, MapView, ViewpointConfig, ViewpointError};
use vantage_grid::occupancy::{self, CellState};
use vantage_grid::{Grid, GridGeometry};

/// A kept cluster of frontier cells.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontierCluster {
    /// Cell indices, ascending.
    pub cells: Vec<usize>,
    /// The mean of the cell centres.
    pub centroid: [f64; 2],
    /// The frontier cell closest to the centroid: the cluster's exploration candidate.
    pub candidate: usize,
}

/// An exploration candidate with its path distance from the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExplorationCandidate {
    /// Index of the cluster in the list given to [`exploration_viewpoint`].
    pub cluster: usize,
    pub cell: usize,
    pub pos: [f64; 2],
    pub path_distance_m: f64,
}

/// The closest-frontier choice.
#[derive(Debug, Clone, PartialEq)]
pub struct ExplorationResult {
    /// V_e: the reachable candidate nearest the robot by path distance.
    pub ve: Option<ExplorationCandidate>,
    /// Every reachable candidate, nearest first.
    pub reachable: Vec<ExplorationCandidate>,
    /// Clusters whose candidate the robot cannot reach.
    pub unreachable: Vec<usize>,
    /// No reachable candidate is left: exploration is complete.
    pub complete: bool,
}

/// Known free cells with a 4-neighbour that is unknown (cells outside the grid do not count:
/// the map ends there), ascending. With [`ViewpointConfig::ignore_unknown_at_walls`], unknown
/// cells next to an occupied cell do not count either.
pub fn frontier_cells(grid: &Grid<i8>, cfg: &ViewpointConfig) -> Vec<usize> {
    let g = &grid.geometry;
    let (w, h) = (g.width, g.height);
    if grid.cells.len() != g.n_cells() || w == 0 || h == 0 {
        return Vec::new();
    }
    // Unknown and occupied flags with a one-cell border of neither, so neighbours need no
    // bounds test.
    let pw = w + 2;
    let mut unknown = vec![false; pw * (h + 2)];
    let mut occupied = vec![false; pw * (h + 2)];
    for r in 0..h {
        for (c, v) in grid.cells[r * w..(r + 1) * w].iter().enumerate() {
            let state = occupancy::classify(*v, cfg.free_at, cfg.occupied_at);
            unknown[(r + 1) * pw + c + 1] = state == CellState::Unknown;
            occupied[(r + 1) * pw + c + 1] = state == CellState::Occupied;
        }
    }
    if cfg.ignore_unknown_at_walls {
        let near_wall = |p: usize| {
            [p - pw - 1, p - pw, p - pw + 1, p - 1, p + 1, p + pw - 1, p + pw, p + pw + 1].iter().any(|&q| occupied[q])
        };
        let walled: Vec<usize> = (0..h)
            .flat_map(|r| (0..w).map(move |c| (r + 1) * pw + c + 1))
            .filter(|&p| unknown[p] && near_wall(p))
            .collect();
        for p in walled {
            unknown[p] = false;
        }
    }
    let min_cells = (cfg.min_unknown_region_m2 / (g.resolution_m * g.resolution_m)).ceil() as usize;
    if min_cells > 0 {
        drop_small_enclosed_regions(&mut unknown, pw, w, h, min_cells);
    }
    let mut out = Vec::new();
    for r in 0..h {
        for (c, v) in grid.cells[r * w..(r + 1) * w].iter().enumerate() {
            if occupancy::classify(*v, cfg.free_at, cfg.occupied_at) != CellState::Free {
                continue;
            }
            let p = (r + 1) * pw + c + 1;
            if unknown[p - 1] || unknown[p + 1] || unknown[p - pw] || unknown[p + pw] {
                out.push(r * w + c);
            }
        }
    }
    out
}

/// Clears the 4-connected regions of `unknown` (a padded `pw`-wide grid of `w x h` cells) that
/// have fewer than `min_cells` cells and do not touch the grid's edge.
fn drop_small_enclosed_regions(unknown: &mut [bool], pw: usize, w: usize, h: usize, min_cells: usize) {
    let mut seen = vec![false; unknown.len()];
    let mut region = Vec::new();
    let mut stack = Vec::new();
    for start in 0..unknown.len() {
        if !unknown[start] || seen[start] {
            continue;
        }
        region.clear();
        let mut at_edge = false;
        seen[start] = true;
        stack.push(start);
        while let Some(p) = stack.pop() {
            region.push(p);
            let (c, r) = (p % pw, p / pw);
            at_edge |= c == 1 || r == 1 || c == w || r == h;
            for q in [p - 1, p + 1, p - pw, p + pw] {
                if unknown[q] && !seen[q] {
                    seen[q] = true;
                    stack.push(q);
                }
            }
        }
        if !at_edge && region.len() < min_cells {
            for &p in &region {
                unknown[p] = false;
            }
        }
    }
}

/// The frontier clusters of a grid: frontier cells linked when their centres are at most
/// `cluster_distance_m` apart (single linkage), clusters of more than `min_cluster_cells`
/// cells kept, in order of their smallest cell index.
pub fn frontiers(grid: &Grid<i8>, cfg: &ViewpointConfig) -> Vec<FrontierCluster> {
    let cells = frontier_cells(grid, cfg);
    cluster_cells(&grid.geometry, &cells, cfg.cluster_distance_m, cfg.min_cluster_cells)
}

/// Single-linkage clusters of `cells` with link distance `link_m` (centre to centre), those of
/// more than `min_cells` cells, in order of their smallest cell index.
///
/// Works on runs of consecutive cells in a row: two runs `dr` rows apart are linked exactly
/// when their column intervals come within `floor(sqrt(link^2 - dr^2))` columns, so the cost
/// follows the number of runs, not cells times the link disk.
pub fn cluster_cells(g: &GridGeometry, cells: &[usize], link_m: f64, min_cells: usize) -> Vec<FrontierCluster> {
    let mut sorted;
    let cells = if cells.is_sorted_by(|a, b| a < b) {
        cells
    } else {
        sorted = cells.to_vec();
        sorted.sort_unstable();
        sorted.dedup();
        &sorted[..]
    };
    let cells: Vec<usize> = cells.iter().copied().take_while(|&i| i < g.n_cells()).collect();
    if cells.is_empty() {
        return Vec::new();
    }
    let w = g.width;
    let link2 = (link_m / g.resolution_m).powi(2) + 1e-9;
    let reach = link2.sqrt().floor() as usize;
    // The column reach at each row offset.
    let m: Vec<usize> = (0..=reach).map(|dr| (link2 - (dr * dr) as f64).max(0.0).sqrt().floor() as usize).collect();
    // Runs: (row, first col, last col, index of the first cell in `cells`).
    let mut runs: Vec<(usize, usize, usize, usize)> = Vec::new();
    for (k, &i) in cells.iter().enumerate() {
        let (c, r) = (i % w, i / w);
        match runs.last_mut() {
            Some(run) if run.0 == r && run.2 + 1 == c => run.2 = c,
            _ => runs.push((r, c, c, k)),
        }
    }
    // The runs of each row: `row_start[r]..row_start[r + 1]`.
    let mut row_start = vec![0usize; g.height + 1];
    for run in &runs {
        row_start[run.0 + 1] += 1;
    }
    for r in 0..g.height {
        row_start[r + 1] += row_start[r];
    }
    let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let p = parent[x as usize];
            parent[x as usize] = parent[p as usize];
            x = p;
        }
        x
    }
    fn union(parent: &mut [u32], a: u32, b: u32) {
        let (ra, rb) = (find(parent, a), find(parent, b));
        if ra != rb {
            parent[ra.max(rb) as usize] = ra.min(rb);
        }
    }
    for (ka, &(r, a0, a1, _)) in runs.iter().enumerate() {
        // The next run in the same row is the nearest one there.
        if let Some(&(rb, b0, _, _)) = runs.get(ka + 1)
            && rb == r
            && b0 - a1 <= m[0]
        {
            union(&mut parent, ka as u32, ka as u32 + 1);
        }
        for (dr, &reach_c) in m.iter().enumerate().skip(1) {
            let rr = r + dr;
            if rr >= g.height {
                break;
            }
            let row = &runs[row_start[rr]..row_start[rr + 1]];
            // The first run of that row ending at or after a0 - reach, then all starting by a1 + reach.
            let lo = a0.saturating_sub(reach_c);
            let first = row.partition_point(|b| b.2 < lo);
            for (kb, b) in row.iter().enumerate().skip(first) {
                if b.1 > a1 + reach_c {
                    break;
                }
                union(&mut parent, ka as u32, (row_start[rr] + kb) as u32);
            }
        }
    }
    // The run of each cell, in order.
    let mut run_of_cell = Vec::with_capacity(cells.len());
    for (k, run) in runs.iter().enumerate() {
        run_of_cell.extend(std::iter::repeat_n(k as u32, run.2 - run.1 + 1));
    }
    let mut members: Vec<Vec<usize>> = Vec::new();
    let mut cluster_of_root = vec![u32::MAX; runs.len()];
    for (k, &i) in cells.iter().enumerate() {
        let root = find(&mut parent, run_of_cell[k]) as usize;
        if cluster_of_root[root] == u32::MAX {
            cluster_of_root[root] = members.len() as u32;
            members.push(Vec::new());
        }
        members[cluster_of_root[root] as usize].push(i);
    }
    members
        .into_iter()
        .filter(|m| m.len() > min_cells)
        .map(|m| {
            let n = m.len() as f64;
            let (sx, sy) = m.iter().fold((0.0, 0.0), |(sx, sy), &i| {
                let p = g.index_center(i);
                (sx + p[0], sy + p[1])
            });
            let centroid = [sx / n, sy / n];
            let mut candidate = m[0];
            let mut best = f64::INFINITY;
            for &i in &m {
                let p = g.index_center(i);
                let d = (p[0] - centroid[0]).powi(2) + (p[1] - centroid[1]).powi(2);
                if d < best {
                    best = d;
                    candidate = i;
                }
            }
            FrontierCluster { cells: m, centroid, candidate }
        })
        .collect()
}

/// V_e by the closest-frontier strategy: the candidate with the shortest path from the robot.
///
/// A frontier cell lies next to unknown space and often closer to a wall than the robot's
/// radius, so a candidate counts as reached from any passable cell within the robot radius of
/// it: its path distance is the least `field + straight distance` over those cells. A
/// candidate with no such cell is unreachable and never V_e.
///
/// Fails when the field or the clusters come from another grid than `view`.
pub fn exploration_viewpoint(
    view: &MapView,
    field: &DistanceField,
    clusters: &[FrontierCluster],
    cfg: &ViewpointConfig,
) -> Result<ExplorationResult, ViewpointError> {
    field.check(view)?;
    let g = &view.geometry;
    if clusters.iter().any(|c| c.candidate >= g.n_cells()) {
        return Err(ViewpointError::Mismatch("a frontier cluster lies outside the grid"));
    }
    let r = (cfg.robot_radius_m / g.resolution_m).ceil() as i64;
    // The path distance to where the robot's disk touches `cell`, or infinity.
    let reach = |cell: usize| {
        let (cc, cr) = g.cell(cell);
        let mut best = f64::INFINITY;
        for dr in -r..=r {
            for dc in -r..=r {
                let (nc, nr) = (cc as i64 + dc, cr as i64 + dr);
                if !g.contains(nc, nr) {
                    continue;
                }
                let d = field.dist_m[g.index(nc as usize, nr as usize)];
                if !d.is_finite() {
                    continue;
                }
                let straight = (dc as f64).hypot(dr as f64) * g.resolution_m;
                if straight <= cfg.robot_radius_m + 1e-9 {
                    best = best.min(f64::from(d) + straight);
                }
            }
        }
        best
    };
    let mut reachable = Vec::new();
    let mut unreachable = Vec::new();
    for (k, cluster) in clusters.iter().enumerate() {
        // The cell nearest the centroid (the paper's choice) when the robot can reach it; else
        // the reachable cell of the cluster nearest the centroid: a long frontier can have its
        // middle in a gap the robot does not fit through and its ends in the open.
        let mut choice = Some((cluster.candidate, reach(cluster.candidate))).filter(|(_, d)| d.is_finite());
        if choice.is_none() {
            let mut by_centroid: Vec<(f64, usize)> = cluster
                .cells
                .iter()
                .filter(|&&i| i < g.n_cells())
                .map(|&i| {
                    let p = g.index_center(i);
                    ((p[0] - cluster.centroid[0]).hypot(p[1] - cluster.centroid[1]), i)
                })
                .collect();
            by_centroid.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            choice = by_centroid.into_iter().map(|(_, i)| (i, reach(i))).find(|(_, d)| d.is_finite());
        }
        match choice {
            Some((cell, d)) => {
                reachable.push(ExplorationCandidate { cluster: k, cell, pos: g.index_center(cell), path_distance_m: d })
            }
            None => unreachable.push(k),
        }
    }
    reachable.sort_by(|a, b| a.path_distance_m.total_cmp(&b.path_distance_m).then(a.cluster.cmp(&b.cluster)));
    Ok(ExplorationResult { ve: reachable.first().copied(), complete: reachable.is_empty(), reachable, unreachable })
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_grid::occupancy::{FREE, OCCUPIED, UNKNOWN};

    /// A 60 x 60 grid at 0.05 m: free on the left half, unknown on the right.
    fn half_known() -> Grid<i8> {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 60, 60);
        let mut grid = Grid::new(g, UNKNOWN);
        for r in 0..60 {
            for c in 0..30 {
                grid.cells[g.index(c, r)] = FREE;
            }
        }
        grid
    }

    /// Free cells in column 10 at the given rows, each next to unknown space on both sides.
    fn column(rows: std::ops::Range<usize>) -> Grid<i8> {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 20, 60);
        let mut grid = Grid::new(g, UNKNOWN);
        for r in rows {
            grid.cells[g.index(10, r)] = FREE;
        }
        grid
    }

    #[test]
    fn frontier_cells_are_free_cells_next_to_unknown() {
        let grid = half_known();
        let cells = frontier_cells(&grid, &ViewpointConfig::default());
        assert_eq!(cells.len(), 60);
        assert!(cells.iter().all(|&i| grid.geometry.cell(i).0 == 29));
    }

    #[test]
    fn the_inside_of_a_wall_seen_through_gaps_in_its_face_makes_no_frontier() {
        // Free on both sides of a wall three cells thick (rows 29..32) whose middle row the
        // laser never saw; its lower face has one-cell gaps every other cell.
        let g = GridGeometry::new(0.05, [0.0, 0.0], 60, 60);
        let mut grid = Grid::new(g, FREE);
        for c in 0..60 {
            grid.cells[g.index(c, 29)] = if c % 2 == 0 { OCCUPIED } else { FREE };
            grid.cells[g.index(c, 30)] = UNKNOWN;
            grid.cells[g.index(c, 31)] = OCCUPIED;
        }
        let raw = ViewpointConfig { ignore_unknown_at_walls: false, min_unknown_region_m2: 0.0, ..Default::default() };
        assert_eq!(frontiers(&grid, &raw).len(), 1, "the paper's definition sees one long frontier");
        assert!(frontier_cells(&grid, &ViewpointConfig::default()).is_empty());
    }

    #[test]
    fn a_small_enclosed_unknown_region_makes_no_frontier_and_a_large_one_does() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 100, 100);
        let mut grid = Grid::new(g, FREE);
        // A 1 m x 1 m unknown pocket in the middle (the inside of a cabinet with open faces)...
        for r in 40..60 {
            for c in 40..60 {
                grid.cells[g.index(c, r)] = UNKNOWN;
            }
        }
        let cfg = ViewpointConfig::default();
        assert!(frontier_cells(&grid, &cfg).is_empty());
        let keep_all = ViewpointConfig { min_unknown_region_m2: 0.0, ..Default::default() };
        assert_eq!(frontiers(&grid, &keep_all).len(), 1);
        // ...but the same pocket reaching the map's edge is unexplored space.
        for r in 40..60 {
            for c in 60..100 {
                grid.cells[g.index(c, r)] = UNKNOWN;
            }
        }
        assert_eq!(frontiers(&grid, &cfg).len(), 1);
    }

    #[test]
    fn frontier_cluster_of_thirteen_cells_is_dropped_and_fourteen_kept() {
        let cfg = ViewpointConfig::default();
        assert!(frontiers(&column(10..23), &cfg).is_empty(), "13 cells");
        let kept = frontiers(&column(10..24), &cfg);
        assert_eq!(kept.len(), 1, "14 cells");
        assert_eq!(kept[0].cells.len(), 14);
    }

    #[test]
    fn frontier_clusters_0_3_m_apart_stay_separate_and_0_25_m_apart_merge() {
        let cfg = ViewpointConfig::default();
        // Rows 0..20 and 25..45: the nearest cells (19 and 25) are 6 cells = 0.30 m apart.
        let g = GridGeometry::new(0.05, [0.0, 0.0], 20, 60);
        let mut grid = Grid::new(g, UNKNOWN);
        for r in (0..20).chain(25..45) {
            grid.cells[g.index(10, r)] = FREE;
        }
        let clusters = frontiers(&grid, &cfg);
        assert_eq!(clusters.len(), 2);
        assert_eq!((clusters[0].cells.len(), clusters[1].cells.len()), (20, 20));
        // Rows 0..20 and 24..44: 5 cells = 0.25 m apart, linked.
        let mut grid = Grid::new(g, UNKNOWN);
        for r in (0..20).chain(24..44) {
            grid.cells[g.index(10, r)] = FREE;
        }
        assert_eq!(frontiers(&grid, &cfg).len(), 1);
    }

    proptest::proptest! {
        #[test]
        fn clustering_matches_brute_force_single_linkage(
            seed in proptest::prelude::any::<u64>(), density in 0.01f64..0.3, link_cells in 1.0f64..7.0
        ) {
            use rand::{RngExt, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let g = GridGeometry::new(0.05, [0.0, 0.0], 37, 29);
            let cells: Vec<usize> = (0..g.n_cells()).filter(|_| rng.random_bool(density)).collect();
            let link_m = link_cells * 0.05;
            let fast = cluster_cells(&g, &cells, link_m, 0);
            // Brute force: union every pair within the link distance.
            let mut label: Vec<usize> = (0..cells.len()).collect();
            let lim = (link_m / 0.05).powi(2) + 1e-9;
            loop {
                let mut changed = false;
                for a in 0..cells.len() {
                    for b in 0..cells.len() {
                        let ((ca, ra), (cb, rb)) = (g.cell(cells[a]), g.cell(cells[b]));
                        let d2 = (ca as f64 - cb as f64).powi(2) + (ra as f64 - rb as f64).powi(2);
                        if d2 <= lim && label[b] < label[a] {
                            label[a] = label[b];
                            changed = true;
                        }
                    }
                }
                if !changed {
                    break;
                }
            }
            let mut slow: Vec<Vec<usize>> = Vec::new();
            let mut order: Vec<usize> = Vec::new();
            for (k, &l) in label.iter().enumerate() {
                match order.iter().position(|&o| o == l) {
                    Some(p) => slow[p].push(cells[k]),
                    None => {
                        order.push(l);
                        slow.push(vec![cells[k]]);
                    }
                }
            }
            let fast: Vec<Vec<usize>> = fast.into_iter().map(|c| c.cells).collect();
            proptest::prop_assert_eq!(fast, slow);
        }
    }

    #[test]
    fn the_candidate_is_the_frontier_cell_closest_to_the_centroid() {
        let grid = column(10..25);
        let c = &frontiers(&grid, &ViewpointConfig::default())[0];
        assert!((c.centroid[1] - 17.5 * 0.05).abs() < 1e-9);
        assert_eq!(grid.geometry.cell(c.candidate), (10, 17));
    }

    #[test]
    fn the_nearest_reachable_frontier_is_chosen_and_unreachable_ones_are_not() {
        // Free room 0..30 x 0..60 with unknown beyond column 30; a walled-off free pocket with
        // its own frontier in the top-left corner.
        let cfg = ViewpointConfig::default();
        let mut grid = half_known();
        let g = grid.geometry;
        for r in 40..60 {
            for c in 0..20 {
                let wall = r == 40 || c == 19;
                grid.cells[g.index(c, r)] = if wall { OCCUPIED } else { UNKNOWN };
            }
        }
        for r in 46..56 {
            for c in 4..15 {
                grid.cells[g.index(c, r)] = FREE;
            }
        }
        let view = MapView::new(&grid, &cfg).expect("view");
        let field = view.distance_field(g.cell_center(10, 10));
        let clusters = frontiers(&grid, &cfg);
        assert!(clusters.len() >= 2, "{}", clusters.len());
        let result = exploration_viewpoint(&view, &field, &clusters, &cfg).expect("same grid");
        let ve = result.ve.expect("a reachable frontier");
        assert_eq!(g.cell(ve.cell).0, 29, "the boundary to the unknown half");
        assert!(!result.unreachable.is_empty(), "the pocket's frontier");
        assert!(!result.complete);
        for k in &result.unreachable {
            assert!(g.cell(clusters[*k].candidate).1 > 40);
        }
    }

    #[test]
    fn exploration_is_complete_when_no_candidate_is_reachable() {
        let cfg = ViewpointConfig::default();
        let g = GridGeometry::new(0.05, [0.0, 0.0], 40, 40);
        let grid = Grid::new(g, FREE);
        let view = MapView::new(&grid, &cfg).expect("view");
        let field = view.distance_field(g.cell_center(20, 20));
        let clusters = frontiers(&grid, &cfg);
        assert!(clusters.is_empty());
        let result = exploration_viewpoint(&view, &field, &clusters, &cfg).expect("same grid");
        assert!(result.complete && result.ve.is_none());
    }

    #[test]
    fn a_frontier_whose_middle_is_out_of_reach_is_approached_at_its_reachable_part() {
        // Free on the left, unknown from column 30 on. A wall at column 27 from row 15 to 44
        // leaves only a one-cell channel in front of the middle of the frontier.
        let cfg = ViewpointConfig::default();
        let g = GridGeometry::new(0.05, [0.0, 0.0], 60, 60);
        let mut grid = Grid::new(g, UNKNOWN);
        for r in 0..60 {
            for c in 0..30 {
                grid.cells[g.index(c, r)] = if c == 27 && (15..45).contains(&r) { OCCUPIED } else { FREE };
            }
        }
        let view = MapView::new(&grid, &cfg).expect("view");
        let field = view.distance_field(g.cell_center(10, 30));
        let clusters = frontiers(&grid, &cfg);
        assert_eq!(clusters.len(), 1);
        let (_, row) = g.cell(clusters[0].candidate);
        assert!((15..45).contains(&row), "the centroid's cell is behind the wall: row {row}");
        let result = exploration_viewpoint(&view, &field, &clusters, &cfg).expect("same grid");
        let ve = result.ve.expect("the ends of the frontier are reachable");
        let (col, row) = g.cell(ve.cell);
        assert_eq!(col, 29);
        // The robot's disk reaches a frontier cell from up to its radius (5 cells) away, so
        // the cells just inside the wall's ends are the nearest reachable ones.
        assert!(!(17..43).contains(&row) && ve.cell != clusters[0].candidate, "row {row}");
        assert!(!result.complete);
    }
}
