//! Shortest paths over 8-connected free cells: Dijkstra from many sources (distance fields) and
//! A* between two cells. A step costs its length in metres times `1 + penalty` of the cell it
//! enters, so a per-cell penalty keeps paths away from obstacles.

use crate::GridGeometry;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    priority: f64,
    index: usize,
}

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // A min-heap on priority; ties broken by index so that results are deterministic.
        other.priority.total_cmp(&self.priority).then_with(|| other.index.cmp(&self.index))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

fn step_cost(geometry: &GridGeometry, len_cells: f64, penalty: Option<&[f32]>, to: usize) -> f64 {
    let extra = penalty.map_or(0.0, |p| f64::from(p[to]));
    len_cells * geometry.resolution_m * (1.0 + extra)
}

/// True when an 8-connected step from `from` to `to` does not cut the corner of a blocked cell.
fn corner_free(geometry: &GridGeometry, passable: &[bool], from: usize, to: usize) -> bool {
    let (fc, fr) = geometry.cell(from);
    let (tc, tr) = geometry.cell(to);
    if fc == tc || fr == tr {
        return true;
    }
    passable[geometry.index(tc, fr)] && passable[geometry.index(fc, tr)]
}

/// Path distances in metres from the nearest of `sources` to every passable cell
/// (`f32::INFINITY` where unreachable). Sources that are not passable are ignored.
pub fn dijkstra(geometry: &GridGeometry, passable: &[bool], sources: &[usize], penalty: Option<&[f32]>) -> Vec<f32> {
    let mut dist = vec![f64::INFINITY; geometry.n_cells()];
    let mut heap = BinaryHeap::new();
    for &s in sources {
        if s < dist.len() && passable[s] {
            dist[s] = 0.0;
            heap.push(Entry { priority: 0.0, index: s });
        }
    }
    while let Some(Entry { priority, index }) = heap.pop() {
        if priority > dist[index] {
            continue;
        }
        for (n, len) in geometry.neighbours8(index) {
            if !passable[n] || !corner_free(geometry, passable, index, n) {
                continue;
            }
            let d = priority + step_cost(geometry, len, penalty, n);
            if d < dist[n] {
                dist[n] = d;
                heap.push(Entry { priority: d, index: n });
            }
        }
    }
    dist.into_iter().map(|d| d as f32).collect()
}

/// The cheapest path of cells from `start` to `goal` (both included), or `None` when the goal
/// cannot be reached.
pub fn astar(
    geometry: &GridGeometry,
    passable: &[bool],
    penalty: Option<&[f32]>,
    start: usize,
    goal: usize,
) -> Option<Vec<usize>> {
    let n = geometry.n_cells();
    if start >= n || goal >= n || !passable[start] || !passable[goal] {
        return None;
    }
    let goal_xy = geometry.index_center(goal);
    let h = |i: usize| {
        let p = geometry.index_center(i);
        (p[0] - goal_xy[0]).hypot(p[1] - goal_xy[1])
    };
    let mut g = vec![f64::INFINITY; n];
    let mut parent = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    g[start] = 0.0;
    heap.push(Entry { priority: h(start), index: start });
    while let Some(Entry { priority, index }) = heap.pop() {
        if index == goal {
            let mut path = vec![goal];
            let mut at = goal;
            while at != start {
                at = parent[at];
                path.push(at);
            }
            path.reverse();
            return Some(path);
        }
        if priority > g[index] + h(index) + 1e-9 {
            continue;
        }
        for (nb, len) in geometry.neighbours8(index) {
            if !passable[nb] || !corner_free(geometry, passable, index, nb) {
                continue;
            }
            let d = g[index] + step_cost(geometry, len, penalty, nb);
            if d < g[nb] {
                g[nb] = d;
                parent[nb] = index;
                heap.push(Entry { priority: d + h(nb), index: nb });
            }
        }
    }
    None
}

/// The length in metres of a path of cells.
pub fn path_length_m(geometry: &GridGeometry, path: &[usize]) -> f64 {
    path.windows(2)
        .map(|w| {
            let (a, b) = (geometry.index_center(w[0]), geometry.index_center(w[1]));
            (a[0] - b[0]).hypot(a[1] - b[1])
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 20 x 10 grid with a wall at column 10 from row 0 to row 7 (a gap at the top).
    fn walled() -> (GridGeometry, Vec<bool>) {
        let g = GridGeometry::new(0.1, [0.0, 0.0], 20, 10);
        let mut passable = vec![true; g.n_cells()];
        for r in 0..8 {
            passable[g.index(10, r)] = false;
        }
        (g, passable)
    }

    #[test]
    fn dijkstra_goes_around_the_wall() {
        let (g, passable) = walled();
        let d = dijkstra(&g, &passable, &[g.index(5, 0)], None);
        assert_eq!(d[g.index(5, 0)], 0.0);
        assert!((d[g.index(8, 0)] - 0.3).abs() < 1e-6);
        // Around the top of the wall: longer than the straight 1.0 m.
        assert!(d[g.index(15, 0)] > 1.3, "{}", d[g.index(15, 0)]);
        assert!(d[g.index(10, 3)].is_infinite());
    }

    #[test]
    fn astar_finds_the_same_length_as_dijkstra_and_reports_unreachable_goals() {
        let (g, mut passable) = walled();
        let (s, t) = (g.index(5, 0), g.index(15, 0));
        let path = astar(&g, &passable, None, s, t).expect("reachable");
        assert_eq!(path.first(), Some(&s));
        assert_eq!(path.last(), Some(&t));
        let d = dijkstra(&g, &passable, &[s], None);
        assert!((path_length_m(&g, &path) as f32 - d[t]).abs() < 1e-4);
        for r in 8..10 {
            passable[g.index(10, r)] = false;
        }
        assert_eq!(astar(&g, &passable, None, s, t), None);
    }

    #[test]
    fn a_penalty_pushes_the_path_away_from_expensive_cells() {
        let g = GridGeometry::new(0.1, [0.0, 0.0], 10, 5);
        let passable = vec![true; g.n_cells()];
        let mut penalty = vec![0.0f32; g.n_cells()];
        for c in 1..9 {
            penalty[g.index(c, 2)] = 10.0;
        }
        let path = astar(&g, &passable, Some(&penalty), g.index(0, 2), g.index(9, 2)).expect("path");
        assert!(path.iter().filter(|i| g.cell(**i).1 == 2).count() <= 3, "{path:?}");
    }
}
