//! Invariants of the tour improvers and agreement of the exact and heuristic solvers.

use proptest::prelude::*;
use vantage_planner::tsp::{
    DistanceMatrix, held_karp, is_permutation, nearest_neighbour, or_opt, solve_heuristic, solve_open, two_opt,
};

fn points(max: usize) -> impl Strategy<Value = Vec<[f64; 2]>> {
    prop::collection::vec((0.0f64..100.0, 0.0f64..100.0).prop_map(|(x, y)| [x, y]), 1..max)
}

/// All permutations' best open or closed tour, by brute force.
fn brute_force(m: &DistanceMatrix, open: bool) -> f64 {
    fn go(m: &DistanceMatrix, open: bool, order: &mut Vec<usize>, left: &mut Vec<usize>, best: &mut f64) {
        if left.is_empty() {
            *best = best.min(m.tour_length(order, open));
            return;
        }
        for k in 0..left.len() {
            let v = left.remove(k);
            order.push(v);
            go(m, open, order, left, best);
            order.pop();
            left.insert(k, v);
        }
    }
    let mut best = f64::INFINITY;
    go(m, open, &mut vec![0], &mut (1..m.n()).collect(), &mut best);
    best
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn two_opt_never_lengthens_and_returns_a_permutation(pts in points(40), open in any::<bool>(), shuffle in any::<u64>()) {
        let m = DistanceMatrix::euclidean(&pts);
        let n = m.n();
        let mut order: Vec<usize> = (0..n).collect();
        // A deterministic scramble of everything but the start.
        if n > 2 {
            for i in (2..n).rev() {
                let j = 1 + (shuffle.wrapping_mul(i as u64 * 2654435761) as usize) % i;
                order.swap(i, j);
            }
        }
        let before = m.tour_length(&order, open);
        two_opt(&m, &mut order, open);
        prop_assert!(is_permutation(&order, n));
        prop_assert_eq!(order[0], 0);
        let after_two_opt = m.tour_length(&order, open);
        prop_assert!(after_two_opt <= before + 1e-9, "{} > {}", after_two_opt, before);
        or_opt(&m, &mut order, open);
        prop_assert!(is_permutation(&order, n));
        prop_assert_eq!(order[0], 0);
        prop_assert!(m.tour_length(&order, open) <= after_two_opt + 1e-9);
    }

    #[test]
    fn or_opt_never_lengthens_an_asymmetric_tour(n in 2usize..14, seed in any::<u64>(), open in any::<bool>()) {
        let m = DistanceMatrix::from_fn(n, |i, j| {
            if i == j { 0.0 } else { (seed.wrapping_mul(6364136223846793005).wrapping_add(((i * 31 + j) as u64).wrapping_mul(1442695040888963407)) >> 40) as f64 }
        });
        let mut order = nearest_neighbour(&m, 0);
        let before = m.tour_length(&order, open);
        or_opt(&m, &mut order, open);
        let mid = m.tour_length(&order, open);
        prop_assert!(mid <= before);
        two_opt(&m, &mut order, open);
        prop_assert!(is_permutation(&order, n));
        prop_assert!(m.tour_length(&order, open) <= mid);
    }

    #[test]
    fn exact_is_optimal_and_the_heuristic_is_never_better(pts in points(10), open in any::<bool>()) {
        let m = DistanceMatrix::euclidean(&pts);
        let (order, length) = held_karp(&m, open);
        prop_assert!(is_permutation(&order, m.n()));
        prop_assert_eq!(order[0], 0);
        prop_assert!((m.tour_length(&order, open) - length).abs() < 1e-9);
        let brute = brute_force(&m, open);
        prop_assert!((length - brute).abs() < 1e-9, "held-karp {} brute force {}", length, brute);
        let heuristic = solve_heuristic(&m, open);
        prop_assert!(is_permutation(&heuristic.order, m.n()));
        prop_assert!(heuristic.length >= length - 1e-9);
        if open {
            let tour = solve_open(&m);
            prop_assert!((tour.length - length).abs() < 1e-9);
        }
    }
}

#[test]
fn the_heuristic_finds_the_optimum_on_most_small_instances() {
    // Seeded instances of 9 nodes; 2-opt + Or-opt should match Held-Karp on most of them.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 100.0
    };
    let (mut equal, total) = (0, 200);
    for _ in 0..total {
        let pts: Vec<[f64; 2]> = (0..9).map(|_| [next(), next()]).collect();
        let m = DistanceMatrix::euclidean(&pts);
        let (_, exact) = held_karp(&m, true);
        let heuristic = solve_heuristic(&m, true).length;
        assert!(heuristic >= exact - 1e-9);
        if heuristic - exact < 1e-9 {
            equal += 1;
        }
    }
    eprintln!("heuristic optimal on {equal} of {total} open 9-node instances");
    assert!(equal * 10 >= total * 7, "only {equal} of {total}");
}
