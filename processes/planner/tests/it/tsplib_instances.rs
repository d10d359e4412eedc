//! The solver against TSPLIB's known optima (`../shared/data/tsplib`, beside the project).

use vantage_planner::tsp::{ClosedConfig, solve_closed};
use vantage_planner::tsplib::{read_instance, read_tour};

/// Instances and their known optimal closed-tour lengths.
const OPTIMA: [(&str, f64); 5] =
    [("eil51", 426.0), ("berlin52", 7542.0), ("st70", 675.0), ("eil76", 538.0), ("kroA100", 21282.0)];

#[test]
fn optimal_tours_reproduce_the_known_optima_exactly() {
    let Some(dir) = vantage_tests::reference_data("tsplib") else { return };
    for name in ["eil51", "berlin52", "kroA100"] {
        let instance = read_instance(&dir.join(format!("{name}.tsp"))).expect("instance parses");
        let tour = read_tour(&dir.join(format!("{name}.opt.tour")), instance.coords.len()).expect("tour parses");
        let length = instance.distance_matrix().tour_length(&tour, false);
        let optimum = OPTIMA.iter().find(|(n, _)| *n == name).map(|(_, o)| *o).expect("known optimum");
        eprintln!("{name}: optimal tour length {length} (known optimum {optimum})");
        assert_eq!(length, optimum, "{name}");
    }
}

#[test]
fn two_opt_and_or_opt_stay_within_six_percent_of_the_optimum() {
    let Some(dir) = vantage_tests::reference_data("tsplib") else { return };
    for (name, optimum) in OPTIMA {
        let instance = read_instance(&dir.join(format!("{name}.tsp"))).expect("instance parses");
        let m = instance.distance_matrix();
        let n = m.n();
        for n_starts in [1, 10] {
            let tour = solve_closed(&m, &ClosedConfig { n_starts, ..ClosedConfig::default() });
            assert!(vantage_planner::tsp::is_permutation(&tour.order, n));
            assert_eq!(tour.length, m.tour_length(&tour.order, false));
            let gap = 100.0 * (tour.length / optimum - 1.0);
            eprintln!("{name}: n_starts {n_starts:>2}: length {} optimum {optimum} gap {gap:.2}%", tour.length);
            assert!(tour.length >= optimum, "{name}: shorter than the optimum?");
            assert!(gap <= 6.0, "{name}: gap {gap:.2}% with {n_starts} starts");
        }
    }
}
