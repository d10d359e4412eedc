//! Travelling-salesman tours over a distance matrix: nearest neighbour, 2-opt and Or-opt
//! improvement, and the exact Held-Karp dynamic programme for small instances.
//!
//! Tours are orders of node indices. An *open* tour starts at node `order[0]` and ends anywhere
//! (the robot does not come back); a *closed* tour returns from its last node to its first.
//! Unreachable pairs are `f64::INFINITY` in the matrix; the solvers replace them internally by a
//! cost larger than any tour without them, so that they use as few of them as they can and the
//! arithmetic stays finite. Every function here is deterministic.

/// Pairwise travel costs between `n` nodes, row-major (`get(i, j)` is the cost from `i` to `j`).
/// Asymmetric matrices are allowed; `f64::INFINITY` marks an unreachable pair.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceMatrix {
    n: usize,
    costs: Vec<f64>,
}

impl DistanceMatrix {
    /// An `n x n` matrix with zeros on the diagonal and `INFINITY` elsewhere.
    pub fn new(n: usize) -> DistanceMatrix {
        let mut costs = vec![f64::INFINITY; n * n];
        for i in 0..n {
            costs[i * n + i] = 0.0;
        }
        DistanceMatrix { n, costs }
    }

    /// A matrix whose entry `(i, j)` is `cost(i, j)`.
    pub fn from_fn(n: usize, mut cost: impl FnMut(usize, usize) -> f64) -> DistanceMatrix {
        let mut costs = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                costs.push(cost(i, j));
            }
        }
        DistanceMatrix { n, costs }
    }

    /// Euclidean distances between points.
    pub fn euclidean(points: &[[f64; 2]]) -> DistanceMatrix {
        DistanceMatrix::from_fn(points.len(), |i, j| (points[i][0] - points[j][0]).hypot(points[i][1] - points[j][1]))
    }

    pub fn n(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.costs[i * self.n + j]
    }

    pub fn set(&mut self, i: usize, j: usize, cost: f64) {
        self.costs[i * self.n + j] = cost;
    }

    /// The length of a tour (open: without the closing edge). `INFINITY` when it uses an
    /// unreachable pair.
    pub fn tour_length(&self, order: &[usize], open: bool) -> f64 {
        let mut length: f64 = order.windows(2).map(|w| self.get(w[0], w[1])).sum();
        if !open && order.len() > 1 {
            length += self.get(order[order.len() - 1], order[0]);
        }
        length
    }
}

/// A solved tour: the order of node indices and its length in the matrix's units.
#[derive(Debug, Clone, PartialEq)]
pub struct Tour {
    pub order: Vec<usize>,
    pub length: f64,
}

/// The largest instance [`held_karp`] accepts (2^13 * 13 states).
pub const HELD_KARP_MAX_NODES: usize = 13;

/// The largest open instance [`solve_open`] solves exactly.
pub const EXACT_MAX_NODES: usize = 12;

/// The solvers' view of a matrix: unreachable (infinite or NaN) entries replaced by one finite
/// cost larger than any tour made of reachable pairs.
struct Costs {
    n: usize,
    c: Vec<f64>,
}

impl Costs {
    fn new(m: &DistanceMatrix) -> Costs {
        let finite_sum: f64 = m.costs.iter().filter(|c| c.is_finite()).map(|c| c.abs()).sum();
        let unreachable = 2.0 * finite_sum + 1.0;
        let c = m.costs.iter().map(|&c| if c.is_finite() { c } else { unreachable }).collect();
        Costs { n: m.n, c }
    }

    #[inline]
    fn at(&self, i: usize, j: usize) -> f64 {
        self.c[i * self.n + j]
    }

    fn length(&self, order: &[usize], open: bool) -> f64 {
        let mut length: f64 = order.windows(2).map(|w| self.at(w[0], w[1])).sum();
        if !open && order.len() > 1 {
            length += self.at(order[order.len() - 1], order[0]);
        }
        length
    }
}

/// The smallest decrease of a tour's length that counts as an improvement: it keeps the local
/// searches from cycling on rounding noise.
fn min_gain(costs: &Costs, order: &[usize], open: bool) -> f64 {
    1e-12 * (1.0 + costs.length(order, open).abs())
}

/// The nearest-neighbour tour from `start` over every node: always to the closest unvisited node
/// (ties to the lower index).
pub fn nearest_neighbour(m: &DistanceMatrix, start: usize) -> Vec<usize> {
    let n = m.n();
    if n == 0 {
        return Vec::new();
    }
    let costs = Costs::new(m);
    let start = start.min(n - 1);
    let mut visited = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut at = start;
    visited[at] = true;
    order.push(at);
    for _ in 1..n {
        let mut best = usize::MAX;
        let mut best_cost = f64::INFINITY;
        for (j, &seen) in visited.iter().enumerate() {
            if !seen && (best == usize::MAX || costs.at(at, j) < best_cost) {
                best = j;
                best_cost = costs.at(at, j);
            }
        }
        visited[best] = true;
        order.push(best);
        at = best;
    }
    order
}

/// Improves a tour by 2-opt moves (reversing a stretch) until none shortens it. Never lengthens
/// the tour; the result is a permutation of the input. For an open tour `order[0]` stays first
/// and the end is free; for a closed tour `order[0]` also stays first (a closed tour's rotation
/// does not matter). Returns true when the tour changed.
pub fn two_opt(m: &DistanceMatrix, order: &mut [usize], open: bool) -> bool {
    let costs = Costs::new(m);
    two_opt_with(&costs, order, open)
}

fn two_opt_with(costs: &Costs, order: &mut [usize], open: bool) -> bool {
    let n = order.len();
    if n < 3 {
        return false;
    }
    let eps = min_gain(costs, order, open);
    // fwd[k] / bwd[k]: the cost of the first k edges of the path order[0..], forwards and
    // backwards, so a stretch's reversal costs O(1) to evaluate even for asymmetric costs.
    let mut fwd = vec![0.0; n];
    let mut bwd = vec![0.0; n];
    let prefix = |order: &[usize], fwd: &mut [f64], bwd: &mut [f64]| {
        for k in 1..order.len() {
            fwd[k] = fwd[k - 1] + costs.at(order[k - 1], order[k]);
            bwd[k] = bwd[k - 1] + costs.at(order[k], order[k - 1]);
        }
    };
    prefix(order, &mut fwd, &mut bwd);
    let mut changed = false;
    let mut improved = true;
    while improved {
        improved = false;
        for i in 0..n - 1 {
            let (a, b) = (order[i], order[i + 1]);
            for j in i + 1..n {
                // Reverse order[i + 1..=j]: edges (a, b) and (c, d) become (a, c) and (b, d).
                let c = order[j];
                let next = if j + 1 < n {
                    Some(order[j + 1])
                } else if open {
                    None
                } else {
                    Some(order[0])
                };
                let inner_old = fwd[j] - fwd[i + 1];
                let inner_new = bwd[j] - bwd[i + 1];
                let mut delta = costs.at(a, c) - costs.at(a, b) + inner_new - inner_old;
                if let Some(d) = next {
                    delta += costs.at(b, d) - costs.at(c, d);
                }
                if delta < -eps {
                    order[i + 1..=j].reverse();
                    prefix(order, &mut fwd, &mut bwd);
                    improved = true;
                    changed = true;
                    break;
                }
            }
            if improved {
                break;
            }
        }
    }
    changed
}

/// The longest stretch [`or_opt`] moves.
const OR_OPT_MAX_SEGMENT: usize = 3;

/// Improves a tour by Or-opt moves (moving a stretch of 1 to 3 nodes elsewhere, possibly
/// reversed) until none shortens it. Never lengthens the tour and keeps `order[0]` first; for an
/// open tour a stretch may also move to the free end. Returns true when the tour changed.
pub fn or_opt(m: &DistanceMatrix, order: &mut Vec<usize>, open: bool) -> bool {
    let costs = Costs::new(m);
    or_opt_with(&costs, order, open)
}

fn or_opt_with(costs: &Costs, order: &mut Vec<usize>, open: bool) -> bool {
    let n = order.len();
    if n < 3 {
        return false;
    }
    let eps = min_gain(costs, order, open);
    let mut changed = false;
    'restart: loop {
        for len in 1..=OR_OPT_MAX_SEGMENT.min(n - 2) {
            for s in 1..=n - len {
                let e = s + len - 1;
                let (a, b) = (order[s], order[e]);
                let p = order[s - 1];
                let q = if e + 1 < n {
                    Some(order[e + 1])
                } else if open {
                    None
                } else {
                    Some(order[0])
                };
                let inner_fwd: f64 = (s..e).map(|k| costs.at(order[k], order[k + 1])).sum();
                let inner_bwd: f64 = (s..e).map(|k| costs.at(order[k + 1], order[k])).sum();
                // What taking the stretch out saves.
                let removal = costs.at(p, a) + q.map_or(0.0, |q| costs.at(b, q) - costs.at(p, q));
                // Insert between order[k] and order[k + 1] (or after the last node of an open
                // tour), for every edge that does not touch the stretch.
                let mut best: Option<(f64, usize, bool)> = None;
                for k in 0..n {
                    if (s - 1..=e).contains(&k) {
                        continue;
                    }
                    let x = order[k];
                    let y = if k + 1 < n {
                        Some(order[k + 1])
                    } else if open {
                        None
                    } else {
                        Some(order[0])
                    };
                    let base = y.map_or(0.0, |y| costs.at(x, y));
                    let forward = costs.at(x, a) + inner_fwd + y.map_or(0.0, |y| costs.at(b, y)) - base;
                    let backward = costs.at(x, b) + inner_bwd + y.map_or(0.0, |y| costs.at(a, y)) - base;
                    for (added, reversed) in [(forward, false), (backward, true)] {
                        let delta = added - inner_fwd - removal;
                        if delta < -eps && best.is_none_or(|(d, _, _)| delta < d) {
                            best = Some((delta, k, reversed));
                        }
                    }
                }
                if let Some((_, k, reversed)) = best {
                    let mut stretch: Vec<usize> = order[s..=e].to_vec();
                    if reversed {
                        stretch.reverse();
                    }
                    let rest: Vec<usize> = order[..s].iter().chain(&order[e + 1..]).copied().collect();
                    // Position of order[k] in `rest`.
                    let at = if k < s { k } else { k - len };
                    let mut next = Vec::with_capacity(n);
                    next.extend_from_slice(&rest[..=at]);
                    next.extend_from_slice(&stretch);
                    next.extend_from_slice(&rest[at + 1..]);
                    *order = next;
                    changed = true;
                    continue 'restart;
                }
            }
        }
        return changed;
    }
}

/// 2-opt and Or-opt in turn until neither improves the tour.
pub fn improve(m: &DistanceMatrix, order: &mut Vec<usize>, open: bool) {
    let costs = Costs::new(m);
    improve_with(&costs, order, open);
}

fn improve_with(costs: &Costs, order: &mut Vec<usize>, open: bool) {
    loop {
        two_opt_with(costs, order, open);
        if !or_opt_with(costs, order, open) {
            break;
        }
    }
}

/// The optimal tour by the Held-Karp dynamic programme over subsets, for at most
/// [`HELD_KARP_MAX_NODES`] nodes (larger instances fall back to [`solve_heuristic`]). An open tour
/// starts at node 0 and ends anywhere; a closed tour starts and ends at node 0. Deterministic:
/// ties keep the first choice found.
pub fn held_karp(m: &DistanceMatrix, open: bool) -> (Vec<usize>, f64) {
    let n = m.n();
    if n == 0 {
        return (Vec::new(), 0.0);
    }
    if n > HELD_KARP_MAX_NODES {
        let tour = solve_heuristic(m, open);
        return (tour.order, tour.length);
    }
    if n == 1 {
        return (vec![0], 0.0);
    }
    let costs = Costs::new(m);
    // Subsets of nodes 1..n as bits 0..n-1; best[set][last] is the cheapest path from node 0
    // through exactly `set`, ending at node last + 1.
    let k = n - 1;
    let n_sets = 1usize << k;
    let mut best = vec![f64::INFINITY; n_sets * k];
    let mut parent = vec![u8::MAX; n_sets * k];
    for last in 0..k {
        best[(1 << last) * k + last] = costs.at(0, last + 1);
    }
    for set in 1..n_sets {
        for last in 0..k {
            if set & (1 << last) == 0 {
                continue;
            }
            let here = best[set * k + last];
            if !here.is_finite() {
                continue;
            }
            for next in 0..k {
                if set & (1 << next) != 0 {
                    continue;
                }
                let to = set | (1 << next);
                let cost = here + costs.at(last + 1, next + 1);
                if cost < best[to * k + next] {
                    best[to * k + next] = cost;
                    parent[to * k + next] = last as u8;
                }
            }
        }
    }
    let full = n_sets - 1;
    let mut end = 0;
    let mut end_cost = f64::INFINITY;
    for last in 0..k {
        let closing = if open { 0.0 } else { costs.at(last + 1, 0) };
        let cost = best[full * k + last] + closing;
        if cost < end_cost {
            end_cost = cost;
            end = last;
        }
    }
    let mut order = Vec::with_capacity(n);
    let mut set = full;
    let mut last = end;
    loop {
        order.push(last + 1);
        let p = parent[set * k + last];
        set &= !(1 << last);
        if p == u8::MAX {
            break;
        }
        last = usize::from(p);
    }
    order.push(0);
    order.reverse();
    let length = m.tour_length(&order, open);
    (order, length)
}

/// Nearest neighbour from node 0, then 2-opt and Or-opt until neither improves.
pub fn solve_heuristic(m: &DistanceMatrix, open: bool) -> Tour {
    let costs = Costs::new(m);
    let mut order = nearest_neighbour(m, 0);
    improve_with(&costs, &mut order, open);
    let length = m.tour_length(&order, open);
    Tour { order, length }
}

/// The open tour from node 0 (the robot) over every node: exact for up to [`EXACT_MAX_NODES`]
/// nodes, else nearest neighbour + 2-opt + Or-opt iterated until no improvement.
pub fn solve_open(m: &DistanceMatrix) -> Tour {
    if m.n() <= EXACT_MAX_NODES {
        let (order, length) = held_karp(m, true);
        Tour { order, length }
    } else {
        solve_heuristic(m, true)
    }
}

/// Moves the `urgent` nodes of an open tour (one at a time) to the place that minimises the
/// tour's length plus `weight` times the distance travelled before the first urgent node is
/// reached; node `order[0]` stays first. With `weight` 0 the tour is returned as it is. Returns
/// the new order's length (without the weighted term).
///
/// An exploration viewpoint is a point in the tour, but the unknown space behind it is work the
/// tour cannot see: every metre the robot covers before going there is done on a smaller map
/// than it could have had.
pub fn place_urgent_early(m: &DistanceMatrix, order: &mut Vec<usize>, urgent: &[bool], weight: f64) -> f64 {
    if weight <= 0.0 || order.len() <= 2 {
        return m.tour_length(order, true);
    }
    let costs = Costs::new(m);
    let objective = |o: &[usize]| {
        let mut travelled = 0.0;
        let mut arrival = None;
        for w in o.windows(2) {
            travelled += costs.at(w[0], w[1]);
            if arrival.is_none() && urgent[w[1]] {
                arrival = Some(travelled);
            }
        }
        travelled + weight * arrival.unwrap_or(0.0)
    };
    for node in order.clone().into_iter().skip(1).filter(|&k| urgent[k]) {
        let mut best = (objective(order), order.clone());
        let from = order.iter().position(|&k| k == node).expect("the node is in the tour");
        let mut rest = order.clone();
        rest.remove(from);
        for at in 1..=rest.len() {
            let mut candidate = rest.clone();
            candidate.insert(at, node);
            let cost = objective(&candidate);
            if cost < best.0 - min_gain(&costs, &candidate, true) {
                best = (cost, candidate);
            }
        }
        *order = best.1;
    }
    m.tour_length(order, true)
}

/// Options of [`solve_closed`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClosedConfig {
    /// Solve exactly (Held-Karp) up to this many nodes (at most [`HELD_KARP_MAX_NODES`]).
    pub exact_max_nodes: usize,
    /// Run the heuristic from the nearest-neighbour tours of this many start nodes (spread evenly
    /// over the nodes) and keep the best; 1 is plain NN + 2-opt + Or-opt from node 0. The
    /// default, 10, takes about 15 ms on kroA100 (release build).
    pub n_starts: usize,
}

impl Default for ClosedConfig {
    fn default() -> Self {
        ClosedConfig { exact_max_nodes: HELD_KARP_MAX_NODES, n_starts: 10 }
    }
}

/// A closed tour over every node (the TSPLIB problem), rotated to start at node 0.
pub fn solve_closed(m: &DistanceMatrix, config: &ClosedConfig) -> Tour {
    let n = m.n();
    if n <= config.exact_max_nodes.min(HELD_KARP_MAX_NODES) {
        let (order, length) = held_karp(m, false);
        return Tour { order, length };
    }
    let costs = Costs::new(m);
    let n_starts = config.n_starts.clamp(1, n);
    let mut best: Option<(f64, Vec<usize>)> = None;
    for s in 0..n_starts {
        let start = s * n / n_starts;
        let mut order = nearest_neighbour(m, start);
        improve_with(&costs, &mut order, false);
        let length = costs.length(&order, false);
        if best.as_ref().is_none_or(|(b, _)| length < *b) {
            best = Some((length, order));
        }
    }
    let mut order = best.map(|(_, o)| o).unwrap_or_default();
    if let Some(zero) = order.iter().position(|&i| i == 0) {
        order.rotate_left(zero);
    }
    let length = m.tour_length(&order, false);
    Tour { order, length }
}

/// True when `order` holds each of `0..n` exactly once.
pub fn is_permutation(order: &[usize], n: usize) -> bool {
    let mut seen = vec![false; n];
    order.len() == n && order.iter().all(|&i| i < n && !std::mem::replace(&mut seen[i], true))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> DistanceMatrix {
        DistanceMatrix::euclidean(&[[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    }

    #[test]
    fn nearest_neighbour_visits_every_node_once_from_the_start() {
        let m = square();
        let order = nearest_neighbour(&m, 2);
        assert_eq!(order[0], 2);
        assert!(is_permutation(&order, 4));
        assert!(nearest_neighbour(&DistanceMatrix::new(0), 0).is_empty());
    }

    #[test]
    fn two_opt_uncrosses_a_crossed_square() {
        let m = square();
        let mut order = vec![0, 1, 2, 3];
        assert!((m.tour_length(&order, false) - (2.0 + 2.0 * 2f64.sqrt())).abs() < 1e-12);
        assert!(two_opt(&m, &mut order, false));
        assert!((m.tour_length(&order, false) - 4.0).abs() < 1e-12, "{order:?}");
        assert_eq!(order[0], 0);
    }

    #[test]
    fn open_two_opt_keeps_the_start_and_frees_the_end() {
        // On a line, from the middle: the best open tour goes to one end, then the other.
        let m = DistanceMatrix::euclidean(&[[5.0, 0.0], [0.0, 0.0], [6.0, 0.0], [10.0, 0.0], [4.0, 0.0]]);
        let mut order = vec![0, 1, 2, 3, 4];
        two_opt(&m, &mut order, true);
        or_opt(&m, &mut order, true);
        assert_eq!(order[0], 0);
        assert!((m.tour_length(&order, true) - 15.0).abs() < 1e-12, "{order:?}");
    }

    #[test]
    fn or_opt_moves_a_stray_node_into_place() {
        let pts: Vec<[f64; 2]> = (0..8).map(|i| [f64::from(i), 0.0]).collect();
        let m = DistanceMatrix::euclidean(&pts);
        let mut order = vec![0, 1, 5, 2, 3, 4, 6, 7];
        assert!(or_opt(&m, &mut order, true));
        assert_eq!(order, (0..8).collect::<Vec<_>>());
    }

    #[test]
    fn held_karp_finds_the_open_and_closed_optima_of_a_line() {
        let m = DistanceMatrix::euclidean(&[[0.0, 0.0], [3.0, 0.0], [1.0, 0.0], [2.0, 0.0]]);
        let (order, length) = held_karp(&m, true);
        assert_eq!(order, vec![0, 2, 3, 1]);
        assert!((length - 3.0).abs() < 1e-12);
        let (order, length) = held_karp(&m, false);
        assert!((length - 6.0).abs() < 1e-12, "{order:?}");
        assert_eq!(held_karp(&DistanceMatrix::new(1), true), (vec![0], 0.0));
        assert_eq!(held_karp(&DistanceMatrix::new(0), false), (vec![], 0.0));
    }

    #[test]
    fn unreachable_pairs_are_used_only_when_there_is_no_other_way() {
        // Node 3 can be reached only from node 2.
        let pts = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [0.5, 0.5]];
        let mut m = DistanceMatrix::euclidean(&pts);
        for i in [0, 1, 4] {
            m.set(i, 3, f64::INFINITY);
            m.set(3, i, f64::INFINITY);
        }
        let (exact, length) = held_karp(&m, true);
        assert!(length.is_finite(), "{exact:?}");
        assert_eq!(exact.last(), Some(&3));
        let heuristic = solve_heuristic(&m, true);
        assert!(heuristic.length.is_finite(), "{heuristic:?}");
        // An isolated node makes every tour infinite, but the tour is still a permutation.
        m.set(2, 3, f64::INFINITY);
        m.set(3, 2, f64::INFINITY);
        let tour = solve_open(&m);
        assert!(is_permutation(&tour.order, 5) && tour.length.is_infinite());
    }

    #[test]
    fn asymmetric_costs_are_respected_by_two_opt() {
        // Going 0 -> 1 -> 2 -> 3 is cheap; every backwards step is expensive.
        let m = DistanceMatrix::from_fn(4, |i, j| {
            if j == i + 1 {
                1.0
            } else if i == j {
                0.0
            } else {
                10.0
            }
        });
        let mut order = vec![0, 1, 2, 3];
        assert!(!two_opt(&m, &mut order, true));
        assert_eq!(order, vec![0, 1, 2, 3]);
    }

    #[test]
    fn an_urgent_node_moves_forward_only_when_its_delay_costs_enough() {
        // From 0 at the origin: 1 and 2 to the west, the urgent 3 to the east. The shortest open
        // tour goes west first and ends in the east; with weight its delay outweighs the detour.
        let m = DistanceMatrix::euclidean(&[[0.0, 0.0], [-1.0, 0.0], [-2.0, 0.0], [3.0, 0.0]]);
        let urgent = [false, false, false, true];
        let mut order = vec![0, 1, 2, 3];
        assert_eq!(solve_open(&m).length, 7.0, "west first is shortest");
        let length = place_urgent_early(&m, &mut order, &urgent, 0.0);
        assert_eq!((order.clone(), length), (vec![0, 1, 2, 3], 7.0));
        // East first: 3 + 5 = 8 travelled, arrival 3; west first: 7 travelled, arrival 7.
        let length = place_urgent_early(&m, &mut order, &urgent, 0.2);
        assert_eq!(order, vec![0, 1, 2, 3], "1 m more for 4 m earlier is not worth it at 0.2");
        assert_eq!(length, 7.0);
        let length = place_urgent_early(&m, &mut order, &urgent, 0.5);
        assert_eq!((order.clone(), length), (vec![0, 3, 1, 2], 8.0));
        assert!(is_permutation(&order, 4));
    }
}
