//! Shortest paths over 8-connected free cells: Dijkstra from many sources (distance fields) and
//! A* between two cells. A step costs its length in metres times `1 + penalty` of the cell it
//! enters, so a per-cell penalty keeps paths away from obstacles.

use crate::{GridGeometry, STEPS8};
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

/// Calls `visit(neighbour, step_cost_m)` for every passable 8-neighbour of `index` that a step
/// reaches without cutting the corner of a blocked cell. A step costs its length in metres times
/// `1 + penalty` of the cell it enters.
#[inline]
fn expand(
    geometry: &GridGeometry,
    passable: &[bool],
    penalty: Option<&[f32]>,
    index: usize,
    mut visit: impl FnMut(usize, f64),
) {
    let (w, h) = (geometry.width as isize, geometry.height as isize);
    let (c, r) = ((index % geometry.width) as isize, (index / geometry.width) as isize);
    for (dc, dr, len) in STEPS8 {
        let (nc, nr) = (c + dc, r + dr);
        if nc < 0 || nr < 0 || nc >= w || nr >= h {
            continue;
        }
        let n = (nr * w + nc) as usize;
        // A diagonal step needs both cells it passes by.
        if !passable[n] || (dc != 0 && dr != 0 && !(passable[(r * w + nc) as usize] && passable[(nr * w + c) as usize]))
        {
            continue;
        }
        let extra = penalty.map_or(0.0, |p| f64::from(p[n]));
        visit(n, len * geometry.resolution_m * (1.0 + extra));
    }
}

/// Path distances in metres from the nearest of `sources` to every passable cell
/// (`f32::INFINITY` where unreachable). Sources that are not passable are ignored.
///
/// Without a penalty the steps cost whole multiples of a unit (straight [`STRAIGHT_UNITS`],
/// diagonal [`DIAGONAL_UNITS`], whose ratio is sqrt(2) within 1e-5), and a bucket queue (Dial's
/// algorithm) replaces the heap: the same shortest paths at a fraction of the cost. With a
/// penalty the steps cost real numbers and a binary heap orders them.
pub fn dijkstra(geometry: &GridGeometry, passable: &[bool], sources: &[usize], penalty: Option<&[f32]>) -> Vec<f32> {
    match penalty {
        None => dijkstra_uniform(geometry, passable, sources),
        Some(p) => dijkstra_heap(geometry, passable, sources, Some(p)),
    }
}

/// A straight step in the units of [`dijkstra`] without a penalty...
pub const STRAIGHT_UNITS: u32 = 169;
/// ...and a diagonal one (239 / 169 = 1.414201, sqrt(2) = 1.414214).
pub const DIAGONAL_UNITS: u32 = 239;

fn dijkstra_uniform(geometry: &GridGeometry, passable: &[bool], sources: &[usize]) -> Vec<f32> {
    const UNREACHED: u32 = u32::MAX;
    let (w, h) = (geometry.width, geometry.height);
    let n_cells = geometry.n_cells();
    // The search runs on a copy padded with one blocked cell on every side, so that the
    // neighbours of a cell are fixed offsets and need no bounds checks.
    let pw = w + 2;
    let padded = |index: usize| (index / w + 1) * pw + index % w + 1;
    let mut open = vec![false; pw * (h + 2)];
    for r in 0..h {
        open[(r + 1) * pw + 1..(r + 1) * pw + 1 + w].copy_from_slice(&passable[r * w..(r + 1) * w]);
    }
    let mut dist = vec![UNREACHED; open.len()];
    // Bucket `d % N` holds the cells at distance `d`; no step is longer than N - 1 units, so the
    // buckets in use never wrap onto each other.
    const N: usize = DIAGONAL_UNITS as usize + 1;
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); N];
    let mut pending = 0usize;
    for &s in sources {
        if s < n_cells && passable[s] {
            let p = padded(s);
            if dist[p] != 0 {
                dist[p] = 0;
                buckets[0].push(p as u32);
                pending += 1;
            }
        }
    }
    let wrap = |slot: usize| if slot >= N { slot - N } else { slot };
    let mut d = 0u32;
    let mut slot = 0usize;
    let mut current = Vec::new();
    while pending > 0 {
        std::mem::swap(&mut current, &mut buckets[slot]);
        pending -= current.len();
        let (straight_slot, diagonal_slot) =
            (wrap(slot + STRAIGHT_UNITS as usize), wrap(slot + DIAGONAL_UNITS as usize));
        let (straight_d, diagonal_d) = (d + STRAIGHT_UNITS, d + DIAGONAL_UNITS);
        for &i in &current {
            let p = i as usize;
            if dist[p] != d {
                continue;
            }
            let (north, south, west, east) = (p + pw, p - pw, p - 1, p + 1);
            let (open_n, open_s, open_w, open_e) = (open[north], open[south], open[west], open[east]);
            for (nb, ok) in [(east, open_e), (west, open_w), (north, open_n), (south, open_s)] {
                if ok && straight_d < dist[nb] {
                    dist[nb] = straight_d;
                    buckets[straight_slot].push(nb as u32);
                    pending += 1;
                }
            }
            // A diagonal step needs both cells it passes by.
            for (nb, ok) in [
                (north + 1, open_n && open_e),
                (north - 1, open_n && open_w),
                (south + 1, open_s && open_e),
                (south - 1, open_s && open_w),
            ] {
                if ok && open[nb] && diagonal_d < dist[nb] {
                    dist[nb] = diagonal_d;
                    buckets[diagonal_slot].push(nb as u32);
                    pending += 1;
                }
            }
        }
        current.clear();
        d += 1;
        slot = wrap(slot + 1);
    }
    // Unpad in place (every row moves towards the front), then convert in place.
    for r in 0..h {
        dist.copy_within((r + 1) * pw + 1..(r + 1) * pw + 1 + w, r * w);
    }
    dist.truncate(n_cells);
    let metres_per_unit = geometry.resolution_m / f64::from(STRAIGHT_UNITS);
    dist.into_iter()
        .map(|u| if u == UNREACHED { f32::INFINITY } else { (f64::from(u) * metres_per_unit) as f32 })
        .collect()
}

fn dijkstra_heap(geometry: &GridGeometry, passable: &[bool], sources: &[usize], penalty: Option<&[f32]>) -> Vec<f32> {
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
        expand(geometry, passable, penalty, index, |n, cost| {
            let d = priority + cost;
            if d < dist[n] {
                dist[n] = d;
                heap.push(Entry { priority: d, index: n });
            }
        });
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
        let g_here = g[index];
        expand(geometry, passable, penalty, index, |nb, cost| {
            let d = g_here + cost;
            if d < g[nb] {
                g[nb] = d;
                parent[nb] = index;
                heap.push(Entry { priority: d + h(nb), index: nb });
            }
        });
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
    fn the_bucket_queue_matches_the_heap_within_the_unit_rounding() {
        // A maze-like grid: every third column walled with gaps at alternating ends.
        let g = GridGeometry::new(0.05, [0.0, 0.0], 61, 40);
        let mut passable = vec![true; g.n_cells()];
        for c in (3..60).step_by(6) {
            for r in 0..40 {
                let gap = if (c / 6) % 2 == 0 { r >= 36 } else { r < 4 };
                passable[g.index(c, r)] = gap || (r * 7 + c) % 11 == 0;
            }
        }
        let sources = [g.index(0, 0), g.index(60, 39)];
        let fast = dijkstra(&g, &passable, &sources, None);
        let exact = dijkstra_heap(&g, &passable, &sources, None);
        for (a, b) in fast.iter().zip(&exact) {
            assert_eq!(a.is_finite(), b.is_finite());
            if a.is_finite() {
                assert!((a - b).abs() <= 1e-5 * b + 1e-6, "{a} vs {b}");
            }
        }
        assert!(fast.iter().filter(|d| d.is_finite()).count() > 1500);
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
