//! Unweighted set cover: greedy covers with redundancy elimination, and an exact solver.
//!
//! Both the production greedy and the exact solver reduce the instance first (identical elements merged; an element whose
//! sets include all sets of another is dropped, since covering the other covers it; a set whose
//! elements are a subset of another's is dropped; a set that is an element's only one is
//! forced), splits what is left into independent components, and solves each by branch and
//! bound: branch on the sets of the element with the fewest, excluding each set in the later
//! branches, bounded below by a greedy packing of elements no two of which share a set. It
//! gives up (returns `None`) past its limits; it never reads a clock, so the result depends
//! only on the instance and the budget.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The cover used in production when the exact solver does not finish: the exact solver's
/// reductions (identical and dominated elements merged or dropped, dominated sets dropped,
/// sets that are some element's only one forced, repeated until nothing changes), then
/// Chvátal's greedy on what is left (the set covering the most remaining distinct elements,
/// ties to the lowest index), then redundancy elimination. Covers every element `e` with
/// `universe[e]` that some set contains; returns set indices, ascending.
pub fn greedy_set_cover(sets: &[Vec<u32>], universe: &[bool]) -> Vec<usize> {
    let mut red = Reduced::new(sets.len(), distinct_rows(sets, universe));
    red.reduce();
    let mut chosen = red.forced.clone();
    let kernel: Vec<Vec<u32>> = (0..sets.len())
        .map(|s| {
            if red.alive_set[s] {
                red.set_rows[s].iter().copied().filter(|&r| red.alive_row[r as usize]).collect()
            } else {
                Vec::new()
            }
        })
        .collect();
    chosen.extend(chvatal(&kernel, &red.alive_row));
    eliminate_redundant(sets, universe, chosen)
}

/// Chvátal's plain greedy with redundancy elimination, on the instance as given: the textbook
/// baseline, kept to measure what the reductions gain.
pub fn plain_greedy_set_cover(sets: &[Vec<u32>], universe: &[bool]) -> Vec<usize> {
    eliminate_redundant(sets, universe, chvatal(sets, universe))
}

/// Repeatedly the set covering the most uncovered elements of the universe (lazy gains in a
/// heap; ties to the lowest index), until no set covers anything new.
fn chvatal(sets: &[Vec<u32>], universe: &[bool]) -> Vec<usize> {
    let n = universe.len();
    let mut uncovered = universe.to_vec();
    let gain =
        |s: usize, uncovered: &[bool]| sets[s].iter().filter(|&&e| (e as usize) < n && uncovered[e as usize]).count();
    let mut heap: BinaryHeap<(usize, Reverse<usize>)> =
        (0..sets.len()).map(|s| (gain(s, &uncovered), Reverse(s))).filter(|(g, _)| *g > 0).collect();
    let mut chosen = Vec::new();
    while let Some((g, Reverse(s))) = heap.pop() {
        let real = gain(s, &uncovered);
        if real == 0 {
            continue;
        }
        if real < g {
            heap.push((real, Reverse(s)));
            continue;
        }
        chosen.push(s);
        for &e in &sets[s] {
            if (e as usize) < n {
                uncovered[e as usize] = false;
            }
        }
    }
    chosen
}

/// Removes chosen sets whose universe elements are all covered by other chosen sets, smallest
/// first (the later chosen first among equals). Returns the rest, ascending.
fn eliminate_redundant(sets: &[Vec<u32>], universe: &[bool], chosen: Vec<usize>) -> Vec<usize> {
    let n = universe.len();
    let in_universe = |e: u32| (e as usize) < n && universe[e as usize];
    let mut count = vec![0u32; n];
    for &s in &chosen {
        for &e in &sets[s] {
            if in_universe(e) {
                count[e as usize] += 1;
            }
        }
    }
    let mut order: Vec<usize> = (0..chosen.len()).collect();
    order.sort_by_key(|&k| (sets[chosen[k]].len(), Reverse(k)));
    let mut keep = vec![true; chosen.len()];
    for k in order {
        let s = chosen[k];
        if sets[s].iter().filter(|&&e| in_universe(e)).all(|&e| count[e as usize] >= 2) {
            keep[k] = false;
            for &e in &sets[s] {
                if in_universe(e) {
                    count[e as usize] -= 1;
                }
            }
        }
    }
    let mut out: Vec<usize> = chosen.iter().zip(&keep).filter(|(_, k)| **k).map(|(s, _)| *s).collect();
    out.sort_unstable();
    out.dedup();
    out
}

/// For each element of the universe that some set contains, the sets containing it
/// (ascending); identical lists merged.
fn distinct_rows(sets: &[Vec<u32>], universe: &[bool]) -> Vec<Vec<u32>> {
    let n = universe.len();
    let mut rows: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (s, set) in sets.iter().enumerate() {
        for &e in set {
            let e = e as usize;
            if e < n && universe[e] && rows[e].last() != Some(&(s as u32)) {
                rows[e].push(s as u32);
            }
        }
    }
    let mut rows: Vec<Vec<u32>> = rows.into_iter().filter(|r| !r.is_empty()).collect();
    rows.sort();
    rows.dedup();
    rows
}

/// Limits of the exact solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExactBudget {
    /// Distinct elements (after merging identical ones) beyond which it does not start.
    pub max_rows: usize,
    /// Sets beyond which it does not start.
    pub max_sets: usize,
    /// Branch-and-bound nodes over all components.
    pub max_nodes: u64,
}

impl Default for ExactBudget {
    fn default() -> Self {
        ExactBudget { max_rows: 20_000, max_sets: 4_000, max_nodes: 50_000 }
    }
}

/// What the exact solver did.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ExactStats {
    /// Distinct elements after merging identical ones, and after the reductions.
    pub rows_initial: usize,
    pub rows_reduced: usize,
    /// Sets forced by the reductions.
    pub forced: usize,
    /// Independent components of the reduced instance, and the largest (in sets).
    pub components: usize,
    pub largest_component_sets: usize,
    pub nodes: u64,
    /// Components solved to optimality (all of them when the solver finished).
    pub components_solved: usize,
}

/// A minimum cover of the same elements as [`greedy_set_cover`], or `None` past the budget.
pub fn exact_set_cover(sets: &[Vec<u32>], universe: &[bool], budget: &ExactBudget) -> Option<Vec<usize>> {
    exact_set_cover_stats(sets, universe, budget).0
}

/// [`exact_set_cover`] with statistics on the reduction and the search.
pub fn exact_set_cover_stats(
    sets: &[Vec<u32>],
    universe: &[bool],
    budget: &ExactBudget,
) -> (Option<Vec<usize>>, ExactStats) {
    let mut stats = ExactStats::default();
    if sets.len() > budget.max_sets {
        return (None, stats);
    }
    let n_sets = sets.len();
    let rows = distinct_rows(sets, universe);
    stats.rows_initial = rows.len();
    if rows.len() > budget.max_rows {
        return (None, stats);
    }
    let mut reduced = Reduced::new(n_sets, rows);
    reduced.reduce();
    stats.forced = reduced.forced.len();
    stats.rows_reduced = reduced.alive_row.iter().filter(|a| **a).count();

    let components = reduced.components();
    stats.components = components.len();
    stats.largest_component_sets = components.iter().map(|(s, _)| s.len()).max().unwrap_or(0);
    let mut chosen = reduced.forced.clone();
    let mut nodes_left = budget.max_nodes;
    for (comp_sets, comp_rows) in &components {
        match solve_component(&reduced, comp_sets, comp_rows, &mut nodes_left) {
            Some(sol) => {
                chosen.extend(sol);
                stats.components_solved += 1;
            }
            None => {
                stats.nodes = budget.max_nodes;
                return (None, stats);
            }
        }
    }
    stats.nodes = budget.max_nodes - nodes_left;
    chosen.sort_unstable();
    chosen.dedup();
    (Some(chosen), stats)
}

/// The instance during reduction: rows (distinct elements) as lists of sets and as bit masks.
struct Reduced {
    n_sets: usize,
    words: usize,
    rows: Vec<Vec<u32>>,
    row_bits: Vec<u64>,
    set_rows: Vec<Vec<u32>>,
    alive_row: Vec<bool>,
    alive_set: Vec<bool>,
    forced: Vec<usize>,
}

impl Reduced {
    fn new(n_sets: usize, rows: Vec<Vec<u32>>) -> Reduced {
        let words = n_sets.div_ceil(64).max(1);
        let mut row_bits = vec![0u64; rows.len() * words];
        let mut set_rows = vec![Vec::new(); n_sets];
        for (r, row) in rows.iter().enumerate() {
            for &s in row {
                row_bits[r * words + s as usize / 64] |= 1 << (s % 64);
                set_rows[s as usize].push(r as u32);
            }
        }
        Reduced {
            n_sets,
            words,
            alive_row: vec![true; rows.len()],
            alive_set: vec![true; n_sets],
            rows,
            row_bits,
            set_rows,
            forced: Vec::new(),
        }
    }

    fn alive_sets_of(&self, r: usize) -> impl Iterator<Item = u32> + '_ {
        self.rows[r].iter().copied().filter(|&s| self.alive_set[s as usize])
    }

    fn kill_set(&mut self, s: usize) {
        if self.alive_set[s] {
            self.alive_set[s] = false;
            let w = s / 64;
            for &r in &self.set_rows[s] {
                self.row_bits[r as usize * self.words + w] &= !(1 << (s % 64));
            }
        }
    }

    fn reduce(&mut self) {
        let n_rows = self.rows.len();
        let mut mark = vec![0u32; n_rows];
        let mut count = vec![0u32; self.n_sets];
        let mut stamp = 0u32;
        loop {
            let mut changed = false;
            // Forced sets: an element with a single set.
            for r in 0..n_rows {
                if !self.alive_row[r] {
                    continue;
                }
                let (first, second) = {
                    let mut it = self.alive_sets_of(r);
                    (it.next(), it.next())
                };
                if let (Some(s), None) = (first, second) {
                    let s = s as usize;
                    self.forced.push(s);
                    for k in 0..self.set_rows[s].len() {
                        let q = self.set_rows[s][k] as usize;
                        self.alive_row[q] = false;
                    }
                    self.kill_set(s);
                    changed = true;
                }
            }
            // Row domination: if row A's sets are a subset of row B's, covering A covers B.
            let mut order: Vec<usize> = (0..n_rows).filter(|&r| self.alive_row[r]).collect();
            let len = |r: usize, me: &Reduced| {
                me.row_bits[r * me.words..(r + 1) * me.words].iter().map(|w| w.count_ones()).sum::<u32>()
            };
            order.sort_by_key(|&r| (len(r, self), r));
            for &a in &order {
                if !self.alive_row[a] {
                    continue;
                }
                let Some(s0) =
                    self.alive_sets_of(a).min_by_key(|&s| (self.set_rows[s as usize].len(), s)).map(|s| s as usize)
                else {
                    continue;
                };
                let la = len(a, self);
                for k in 0..self.set_rows[s0].len() {
                    let b = self.set_rows[s0][k] as usize;
                    if b == a || !self.alive_row[b] || len(b, self) < la {
                        continue;
                    }
                    let (ra, rb) = (
                        &self.row_bits[a * self.words..][..self.words],
                        &self.row_bits[b * self.words..][..self.words],
                    );
                    let subset = ra.iter().zip(rb).all(|(x, y)| x & !y == 0);
                    // Equal rows were merged, but kills can make two rows equal: keep the lower index.
                    let equal = subset && la == len(b, self);
                    if subset && (!equal || a < b) {
                        self.alive_row[b] = false;
                        changed = true;
                    }
                }
            }
            // Set domination: if set S's live elements are a subset of set T's, drop S.
            for s in 0..self.n_sets {
                if !self.alive_set[s] {
                    continue;
                }
                stamp += 1;
                let mut n_live = 0u32;
                for &r in &self.set_rows[s] {
                    if self.alive_row[r as usize] {
                        n_live += 1;
                        mark[r as usize] = stamp;
                    }
                }
                if n_live == 0 {
                    self.kill_set(s);
                    changed = true;
                    continue;
                }
                let mut touched: Vec<u32> = Vec::new();
                for &r in &self.set_rows[s] {
                    if mark[r as usize] != stamp {
                        continue;
                    }
                    for &t in &self.rows[r as usize] {
                        if t as usize != s && self.alive_set[t as usize] {
                            if count[t as usize] == 0 {
                                touched.push(t);
                            }
                            count[t as usize] += 1;
                        }
                    }
                }
                let mut dominated = false;
                for &t in &touched {
                    if count[t as usize] == n_live {
                        let n_live_t =
                            self.set_rows[t as usize].iter().filter(|&&r| self.alive_row[r as usize]).count();
                        if n_live_t as u32 > n_live || (t as usize) < s {
                            dominated = true;
                        }
                    }
                }
                for &t in &touched {
                    count[t as usize] = 0;
                }
                if dominated {
                    self.kill_set(s);
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
    }

    /// Independent parts of the live instance: (sets, rows) per component.
    fn components(&self) -> Vec<(Vec<usize>, Vec<usize>)> {
        let mut parent: Vec<usize> = (0..self.n_sets).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        for r in 0..self.rows.len() {
            if !self.alive_row[r] {
                continue;
            }
            let mut it = self.alive_sets_of(r);
            if let Some(first) = it.next() {
                for s in it {
                    let (a, b) = (find(&mut parent, first as usize), find(&mut parent, s as usize));
                    if a != b {
                        parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
        let mut index = vec![usize::MAX; self.n_sets];
        let mut comps: Vec<(Vec<usize>, Vec<usize>)> = Vec::new();
        for r in 0..self.rows.len() {
            if !self.alive_row[r] {
                continue;
            }
            let Some(s) = self.alive_sets_of(r).next() else {
                continue;
            };
            let root = find(&mut parent, s as usize);
            if index[root] == usize::MAX {
                index[root] = comps.len();
                comps.push((Vec::new(), Vec::new()));
            }
            comps[index[root]].1.push(r);
        }
        for s in 0..self.n_sets {
            if self.alive_set[s] && self.set_rows[s].iter().any(|&r| self.alive_row[r as usize]) {
                let root = find(&mut parent, s);
                if index[root] != usize::MAX {
                    comps[index[root]].0.push(s);
                }
            }
        }
        comps
    }
}

/// Branch and bound on one component. Returns global set indices, or `None` when the node
/// budget runs out.
fn solve_component(red: &Reduced, sets: &[usize], rows: &[usize], nodes_left: &mut u64) -> Option<Vec<usize>> {
    let n_s = sets.len();
    let n_r = rows.len();
    let mut local_of_set = std::collections::HashMap::with_capacity(n_s);
    for (k, &s) in sets.iter().enumerate() {
        local_of_set.insert(s, k);
    }
    let mut row_of_global = std::collections::HashMap::with_capacity(n_r);
    for (k, &r) in rows.iter().enumerate() {
        row_of_global.insert(r, k);
    }
    let words = n_s.div_ceil(64).max(1);
    let mut row_bits = vec![0u64; n_r * words];
    let mut set_rows: Vec<Vec<u32>> = vec![Vec::new(); n_s];
    for (k, &r) in rows.iter().enumerate() {
        for s in red.alive_sets_of(r) {
            if let Some(&ls) = local_of_set.get(&(s as usize)) {
                row_bits[k * words + ls / 64] |= 1 << (ls % 64);
                set_rows[ls].push(k as u32);
            }
        }
    }
    let sets_as_rows: Vec<Vec<u32>> = set_rows.clone();
    let upper = greedy_set_cover(&sets_as_rows, &vec![true; n_r]);
    let mut bb = Search {
        words,
        row_bits,
        set_rows,
        covered: vec![0u32; n_r],
        excluded: vec![0u64; words],
        order: Vec::new(),
        chosen: Vec::new(),
        best: upper,
        nodes_left: *nodes_left,
    };
    let mut order: Vec<usize> = (0..n_r).collect();
    order.sort_by_key(|&r| (bb.row_len(r), r));
    bb.order = order;
    let done = bb.search();
    *nodes_left = bb.nodes_left;
    if !done {
        return None;
    }
    Some(bb.best.iter().map(|&ls| sets[ls]).collect())
}

struct Search {
    words: usize,
    row_bits: Vec<u64>,
    set_rows: Vec<Vec<u32>>,
    covered: Vec<u32>,
    excluded: Vec<u64>,
    /// Rows by ascending number of sets, for the lower bound.
    order: Vec<usize>,
    chosen: Vec<usize>,
    best: Vec<usize>,
    nodes_left: u64,
}

impl Search {
    fn row(&self, r: usize) -> &[u64] {
        &self.row_bits[r * self.words..(r + 1) * self.words]
    }

    fn row_len(&self, r: usize) -> u32 {
        self.row(r).iter().map(|w| w.count_ones()).sum()
    }

    fn available(&self, r: usize) -> u32 {
        self.row(r).iter().zip(&self.excluded).map(|(w, x)| (w & !x).count_ones()).sum()
    }

    /// Returns false when the budget ran out.
    fn search(&mut self) -> bool {
        if self.nodes_left == 0 {
            return false;
        }
        self.nodes_left -= 1;
        // The uncovered row with the fewest available sets.
        let mut pick: Option<(u32, usize)> = None;
        for r in 0..self.covered.len() {
            if self.covered[r] > 0 {
                continue;
            }
            let a = self.available(r);
            if a == 0 {
                return true;
            }
            if pick.is_none_or(|(pa, _)| a < pa) {
                pick = Some((a, r));
            }
        }
        let Some((_, row)) = pick else {
            if self.chosen.len() < self.best.len() {
                self.best = self.chosen.clone();
            }
            return true;
        };
        if self.chosen.len() + 1 >= self.best.len() {
            return true;
        }
        if self.chosen.len() + self.lower_bound() >= self.best.len() {
            return true;
        }
        let mut branch: Vec<(usize, usize)> = Vec::new();
        for w in 0..self.words {
            let mut bits = self.row(row)[w] & !self.excluded[w];
            while bits != 0 {
                let s = w * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let gain = self.set_rows[s].iter().filter(|&&q| self.covered[q as usize] == 0).count();
                branch.push((gain, s));
            }
        }
        branch.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        let mut excluded_here = Vec::new();
        let mut ok = true;
        for &(_, s) in &branch {
            for k in 0..self.set_rows[s].len() {
                let q = self.set_rows[s][k] as usize;
                self.covered[q] += 1;
            }
            self.chosen.push(s);
            ok = self.search();
            self.chosen.pop();
            for k in 0..self.set_rows[s].len() {
                let q = self.set_rows[s][k] as usize;
                self.covered[q] -= 1;
            }
            if !ok {
                break;
            }
            self.excluded[s / 64] |= 1 << (s % 64);
            excluded_here.push(s);
            if self.chosen.len() + 1 >= self.best.len() {
                break;
            }
        }
        for s in excluded_here {
            self.excluded[s / 64] &= !(1 << (s % 64));
        }
        ok
    }

    /// Uncovered rows no two of which share an available set each need their own set.
    fn lower_bound(&self) -> usize {
        let mut used = vec![0u64; self.words];
        let mut n = 0;
        for &r in &self.order {
            if self.covered[r] > 0 {
                continue;
            }
            let row = self.row(r);
            let disjoint = (0..self.words).all(|w| row[w] & !self.excluded[w] & used[w] == 0);
            if disjoint {
                n += 1;
                for w in 0..self.words {
                    used[w] |= row[w] & !self.excluded[w];
                }
            }
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn covers(sets: &[Vec<u32>], universe: &[bool], chosen: &[usize]) -> bool {
        let coverable: Vec<bool> =
            (0..universe.len()).map(|e| universe[e] && sets.iter().any(|s| s.contains(&(e as u32)))).collect();
        (0..universe.len()).all(|e| !coverable[e] || chosen.iter().any(|&s| sets[s].contains(&(e as u32))))
    }

    /// The optimum by trying every subset (small instances only).
    fn brute_force(sets: &[Vec<u32>], universe: &[bool]) -> usize {
        let mut best = usize::MAX;
        for mask in 0u32..(1 << sets.len()) {
            let chosen: Vec<usize> = (0..sets.len()).filter(|s| mask & (1 << s) != 0).collect();
            if chosen.len() < best && covers(sets, universe, &chosen) {
                best = chosen.len();
            }
        }
        best
    }

    fn random_instance(n_elements: usize, n_sets: usize, density: f64, seed: u64) -> (Vec<Vec<u32>>, Vec<bool>) {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let sets = (0..n_sets).map(|_| (0..n_elements as u32).filter(|_| rng.random_bool(density)).collect()).collect();
        let universe = (0..n_elements).map(|_| rng.random_bool(0.9)).collect();
        (sets, universe)
    }

    #[test]
    fn greedy_covers_drop_redundant_sets() {
        // Plain greedy takes {0, 1, 2, 3} first, then {0, 1, 4} and {2, 3, 5}, which make the
        // first redundant.
        let sets = vec![vec![0, 1, 2, 3], vec![0, 1, 4], vec![2, 3, 5]];
        let universe = vec![true; 6];
        assert_eq!(plain_greedy_set_cover(&sets, &universe), vec![1, 2]);
        assert_eq!(greedy_set_cover(&sets, &universe), vec![1, 2]);
        assert_eq!(exact_set_cover(&sets, &universe, &ExactBudget::default()), Some(vec![1, 2]));
    }

    #[test]
    fn elements_outside_the_universe_or_in_no_set_are_ignored() {
        let sets = vec![vec![0], vec![1, 2]];
        let universe = vec![true, false, true, true];
        assert_eq!(greedy_set_cover(&sets, &universe), vec![0, 1]);
        assert_eq!(greedy_set_cover(&sets, &[false, false, false, true]), Vec::<usize>::new());
        assert_eq!(exact_set_cover(&sets, &[false, false, false, true], &ExactBudget::default()), Some(vec![]));
    }

    #[test]
    fn the_exact_solver_gives_up_past_its_budget() {
        let (sets, universe) = random_instance(60, 40, 0.1, 7);
        let tiny = ExactBudget { max_nodes: 1, ..ExactBudget::default() };
        let (result, stats) = exact_set_cover_stats(&sets, &universe, &tiny);
        if stats.rows_reduced > 0 {
            assert_eq!(result, None);
        }
        let too_many = ExactBudget { max_sets: 10, ..ExactBudget::default() };
        assert_eq!(exact_set_cover(&sets, &universe, &too_many), None);
    }

    proptest! {
        #[test]
        fn set_covers_cover_every_coverable_element_and_exact_is_never_worse(
            n_elements in 1usize..60, n_sets in 1usize..30, density in 0.02f64..0.4, seed in any::<u64>()
        ) {
            let (sets, universe) = random_instance(n_elements, n_sets, density, seed);
            let greedy = greedy_set_cover(&sets, &universe);
            prop_assert!(covers(&sets, &universe, &greedy));
            prop_assert!(covers(&sets, &universe, &plain_greedy_set_cover(&sets, &universe)));
            let exact = exact_set_cover(&sets, &universe, &ExactBudget { max_nodes: 1_000_000, ..ExactBudget::default() });
            let exact = exact.expect("small instances finish");
            prop_assert!(covers(&sets, &universe, &exact));
            prop_assert!(exact.len() <= greedy.len(), "exact {} > greedy {}", exact.len(), greedy.len());
        }

        #[test]
        fn the_exact_cover_is_optimal_on_small_instances(
            n_elements in 1usize..25, n_sets in 1usize..13, density in 0.05f64..0.5, seed in any::<u64>()
        ) {
            let (sets, universe) = random_instance(n_elements, n_sets, density, seed);
            let exact = exact_set_cover(&sets, &universe, &ExactBudget::default()).expect("finishes");
            prop_assert_eq!(exact.len(), brute_force(&sets, &universe));
        }
    }
}
