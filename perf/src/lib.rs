//! Benchmarks (`benches/`, criterion), the transport latency harness (`src/bin/latency.rs`) and
//! the large-floor budgets (`src/bin/scale.rs`); below, the maps they share.
//!
//! Performance targets are measured here and reported in issue notes; tests never assert on time.

use vantage_grid::Grid;
use vantage_grid::occupancy::{FREE, OCCUPIED};

/// `n >= 2` points evenly along a polyline (by waypoint index, interpolated).
pub fn along(route: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|k| {
            let t = k as f64 * (route.len() - 1) as f64 / (n - 1) as f64;
            let (i, f) = (t.floor() as usize, t.fract());
            let (a, b) = (route[i], route[(i + 1).min(route.len() - 1)]);
            [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
        })
        .collect()
}

/// A laser scan as SLAM's map would take it, into `map`: 720 beams of 8 m from `p`, free up to
/// the first occupied cell of `known`, which becomes occupied.
pub fn scan_into(map: &mut Grid<i8>, known: &Grid<i8>, p: [f64; 2]) {
    let g = known.geometry;
    let Some((pc, pr)) = g.world_to_cell(p) else { return };
    let range = 8.0 / g.resolution_m;
    for beam in 0..720 {
        let angle = beam as f64 * std::f64::consts::TAU / 720.0;
        let end = (pc as i64 + (range * angle.cos()) as i64, pr as i64 + (range * angle.sin()) as i64);
        vantage_grid::trace_line((pc as i64, pr as i64), end, |c, r| {
            if !g.contains(c, r) {
                return false;
            }
            let idx = g.index(c as usize, r as usize);
            if known.cells[idx] == OCCUPIED {
                map.cells[idx] = OCCUPIED;
                return false;
            }
            map.cells[idx] = FREE;
            true
        });
    }
}
