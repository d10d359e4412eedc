//! The navigator's costs: one control tick without a map change (the 1 ms bar), a tick that
//! plans 10 m through environment A, and taking a new map (distance transform, inflation,
//! penalty) over map sizes.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vantage_navigator::{Goal, Grid, GridGeometry, Navigator, NavigatorConfig, Pose2};
use vantage_world::{Environment, GroundTruthGrid};

/// Environment A's floor plan at 5 cm: 400 x 400 cells, 0 free and 100 occupied.
fn env_a_grid() -> Grid<i8> {
    let env = Environment::builtin("A").expect("environment A is built in");
    let gt = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
    let geometry = GridGeometry::new(gt.resolution_m, gt.origin, gt.width, gt.height);
    Grid { geometry, cells: gt.occupied.iter().map(|o| if *o { 100 } else { 0 }).collect() }
}

/// A square map of `n x n` cells at 5 cm: a border, seeded boxes, unknown outside a disk.
fn synthetic_grid(n: usize) -> Grid<i8> {
    let geometry = GridGeometry::new(0.05, [0.0, 0.0], n, n);
    let mut grid = Grid::new(geometry, 0i8);
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut next = |m: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % m as u64) as usize
    };
    for _ in 0..n / 8 {
        let (c, r, w, h) = (next(n), next(n), 4 + next(30), 4 + next(30));
        for rr in r..(r + h).min(n) {
            for cc in c..(c + w).min(n) {
                grid.cells[geometry.index(cc, rr)] = 100;
            }
        }
    }
    let half = n as f64 / 2.0;
    for i in 0..geometry.n_cells() {
        let (c, r) = geometry.cell(i);
        if c == 0 || r == 0 || c + 1 == n || r + 1 == n {
            grid.cells[i] = 100;
        } else if (c as f64 - half).hypot(r as f64 - half) > 0.9 * half {
            grid.cells[i] = -1;
        }
    }
    grid
}

const START: [f64; 2] = [1.5, 9.25];
const GOAL: [f64; 2] = [11.5, 9.25];

fn tick(c: &mut Criterion) {
    let grid = env_a_grid();
    let mut nav = Navigator::new(&NavigatorConfig::default());
    nav.set_map(&grid, 1);
    nav.set_goal(Goal { seq: 1, position: GOAL, headings: vec![0.0], tilts: vec![], approach: false });
    let pose = Pose2::new(START[0], START[1], 0.0);
    // The first tick plans; the rest follow the path (time stands still, so nobody is stuck).
    assert!(nav.tick(pose, 0.0).path.is_some());
    c.bench_function("navigator_tick", |b| b.iter(|| black_box(nav.tick(black_box(pose), 1.0))));
}

fn plan(c: &mut Criterion) {
    let grid = env_a_grid();
    let mut nav = Navigator::new(&NavigatorConfig::default());
    nav.set_map(&grid, 1);
    let pose = Pose2::new(START[0], START[1], 0.0);
    let mut seq = 0;
    let mut group = c.benchmark_group("navigator_plan");
    group.sample_size(30);
    group.bench_function("10m_env_a", |b| {
        b.iter(|| {
            seq += 1;
            nav.set_goal(Goal { seq, position: GOAL, headings: vec![], tilts: vec![], approach: false });
            black_box(nav.tick(pose, 0.0))
        })
    });
    group.finish();
}

fn set_map(c: &mut Criterion) {
    let mut group = c.benchmark_group("navigator_set_map");
    group.sample_size(20);
    let mut version = 0;
    for n in [200usize, 400, 800] {
        let grid = synthetic_grid(n);
        let mut nav = Navigator::new(&NavigatorConfig::default());
        group.bench_with_input(BenchmarkId::from_parameter(format!("{n}x{n}")), &n, |b, _| {
            b.iter(|| {
                version += 1;
                nav.set_map(black_box(&grid), version);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, tick, plan, set_map);
criterion_main!(benches);
