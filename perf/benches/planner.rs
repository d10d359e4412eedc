//! The planner's re-solve: the path-distance matrix over the viewpoints (one Dijkstra per
//! viewpoint on the coarsened grid) plus the open tour, on a 400 x 400 grid at 0.05 m (20 m x
//! 20 m: outer walls, a corridor and six rooms with doors). Also the per-map-update cost of
//! building the cost model, and the matrix at full resolution for comparison.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vantage_grid::{Grid, GridGeometry, occupancy};
use vantage_planner::{CostModel, GridCost, PathCostConfig, solve_open};

/// A 20 m x 20 m floor: outer walls, a horizontal corridor at y = 9..11 m and three rooms on
/// each side of it, each with a 1 m door to the corridor.
fn floor() -> Grid<i8> {
    let g = GridGeometry::new(0.05, [0.0, 0.0], 400, 400);
    let mut grid = Grid::new(g, occupancy::FREE);
    let mut wall = |c0: usize, r0: usize, c1: usize, r1: usize| {
        for r in r0..r1 {
            for c in c0..c1 {
                grid.cells[g.index(c, r)] = occupancy::OCCUPIED;
            }
        }
    };
    wall(0, 0, 400, 2);
    wall(0, 398, 400, 400);
    wall(0, 0, 2, 400);
    wall(398, 0, 400, 400);
    // Corridor walls with a door (1 m) into each room.
    for r in [180usize, 220] {
        for room in 0..3 {
            let c0 = room * 133;
            let door = c0 + 60;
            wall(c0, r, door, r + 2);
            wall(door + 20, r, (c0 + 133).min(400), r + 2);
        }
    }
    // Walls between the rooms.
    for room in 1..3 {
        let c = room * 133;
        wall(c, 0, c + 2, 180);
        wall(c, 222, c + 2, 400);
    }
    grid
}

/// `n` viewpoints on passable cells, from a fixed xorshift sequence; the first is the robot.
fn viewpoints(cost: &GridCost, n: usize) -> Vec<[f64; 2]> {
    let coarse = cost.coarse();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut points = Vec::with_capacity(n);
    while points.len() < n {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let p = [1.0 + (state % 1800) as f64 / 100.0, 1.0 + ((state >> 20) % 1800) as f64 / 100.0];
        if coarse.geometry.world_to_index(p).is_some_and(|i| coarse.passable[i]) {
            points.push(p);
        }
    }
    points
}

fn matrix_and_tour(c: &mut Criterion) {
    let grid = floor();
    let cost = GridCost::from_occupancy(&grid, &PathCostConfig::default());
    let mut group = c.benchmark_group("planner_matrix_and_tour");
    for n in [10usize, 20, 30] {
        // The robot plus n viewpoints.
        let points = viewpoints(&cost, n + 1);
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                let m = cost.distance_matrix(black_box(&points));
                black_box(solve_open(&m))
            })
        });
    }
    group.finish();
}

fn cost_model(c: &mut Criterion) {
    let grid = floor();
    let mut group = c.benchmark_group("planner_cost_model");
    group.bench_function("from_occupancy_400x400", |b| {
        b.iter(|| black_box(GridCost::from_occupancy(black_box(&grid), &PathCostConfig::default())))
    });
    group.finish();
}

fn full_resolution(c: &mut Criterion) {
    let grid = floor();
    let config = PathCostConfig { cost_resolution_m: 0.05, ..PathCostConfig::default() };
    let cost = GridCost::from_occupancy(&grid, &config);
    let mut group = c.benchmark_group("planner_matrix_full_resolution");
    group.sample_size(10);
    let n = 10usize;
    let points = viewpoints(&cost, n + 1);
    group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
        b.iter(|| black_box(cost.distance_matrix(black_box(&points))))
    });
    group.finish();
}

criterion_group!(benches, matrix_and_tour, cost_model, full_resolution);
criterion_main!(benches);
