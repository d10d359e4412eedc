//! The importer end to end on small synthetic plans, checked with the crate's own ground-truth
//! raster and `vantage_grid`'s searches rather than the importer's code.

#![allow(clippy::unwrap_used)]

use vantage_grid::{Grid, GridGeometry, dijkstra, inflate, line_of_sight};

use super::*;
use crate::{Footprint, GroundTruthGrid};

const RES: f64 = 0.05;

/// Two rooms of 6 m x 4 m inside 0.2 m walls, side by side, joined by a door `door_m` wide in
/// the wall between them.
fn two_rooms(door_m: f64) -> Grid<i8> {
    let (w, h) = (248, 88);
    let g = GridGeometry::new(RES, [0.0, 0.0], w, h);
    let mut grid = Grid::new(g, 0i8);
    let door = (door_m / RES).round() as usize;
    let (d0, d1) = (h / 2 - door / 2, h / 2 - door / 2 + door);
    for row in 0..h {
        for col in 0..w {
            let outer = col < 4 || col >= w - 4 || row < 4 || row >= h - 4;
            let between = (122..126).contains(&col) && !(d0..d1).contains(&row);
            if outer || between {
                grid.cells[g.index(col, row)] = 100;
            }
        }
    }
    grid
}

fn furnished(seed: u64, furniture_per_m2: f64) -> ImportConfig {
    ImportConfig {
        name: "rooms".into(),
        furnish: Some(FurnishConfig { seed, furniture_per_m2, ..FurnishConfig::default() }),
        ..ImportConfig::default()
    }
}

fn import_rooms(door_m: f64, cfg: &ImportConfig) -> Imported {
    import(rosmap_plan(&two_rooms(door_m), "rooms.yaml", cfg).unwrap(), cfg).unwrap()
}

/// Where a robot centre can be, with `clearance_m`, on the environment's floor raster, and the
/// path distances to every cell from the start.
fn reach_from_start(env: &Environment, clearance_m: f64) -> (GroundTruthGrid, GridGeometry, Vec<f32>) {
    let truth = GroundTruthGrid::rasterize(env, RES, 0.01);
    let g = GridGeometry::new(RES, [0.0, 0.0], truth.width, truth.height);
    let passable: Vec<bool> = inflate(&g, &truth.occupied, clearance_m).iter().map(|b| !b).collect();
    let start = g.world_to_index([env.robot_start.x, env.robot_start.y]).unwrap();
    let d = dijkstra(&g, &passable, &[start], None);
    (truth, g, d)
}

#[test]
fn the_same_seed_gives_the_same_file_and_another_seed_another() {
    let a = import_rooms(1.2, &furnished(7, 0.05));
    let b = import_rooms(1.2, &furnished(7, 0.05));
    assert_eq!(a.text, b.text);
    let c = import_rooms(1.2, &furnished(8, 0.05));
    assert_ne!(a.text, c.text);
    assert!(a.stats.n_furniture >= 2 && a.stats.n_objects >= 3, "{:?}", a.stats);
}

#[test]
fn dense_furniture_never_closes_the_door() {
    let clearance = RobotDescription::DEFAULT.clearance_m();
    for seed in 1..=4 {
        let imported = import_rooms(1.2, &furnished(seed, 0.3));
        let env = &imported.env;
        assert!(env.furniture.len() >= 6, "seed {seed}: {} pieces", env.furniture.len());
        let (_, g, d) = reach_from_start(env, clearance);
        // Both rooms keep robot positions reachable from the start, whichever it starts in.
        for x in [3.0, 9.3] {
            let reached = (0..g.n_cells()).any(|i| {
                let p = g.index_center(i);
                d[i].is_finite() && (p[0] - x).abs() < 2.5
            });
            assert!(reached, "seed {seed}: the room around x = {x} is cut off");
        }
    }
}

#[test]
fn every_object_has_a_reachable_viewing_position_with_a_line_of_sight() {
    let robot = RobotDescription::DEFAULT;
    let cfg = furnished(3, 0.1);
    let view_m = cfg.furnish.as_ref().unwrap().view_distance_m;
    let imported = import_rooms(1.2, &cfg);
    let env = &imported.env;
    assert!(env.objects.iter().any(|o| o.on.is_some()) && env.objects.iter().any(|o| o.on.is_none()));
    let (truth, g, d) = reach_from_start(env, robot.clearance_m());
    for (k, o) in env.objects.iter().enumerate() {
        let own: Vec<Footprint> =
            std::iter::once(o.footprint()).chain(o.on.map(|i| env.furniture[i].footprint())).collect();
        let blocked = |i: usize| truth.occupied[i] && !own.iter().any(|f| f.contains(g.index_center(i)));
        let seen = (0..g.n_cells()).any(|i| {
            let p = g.index_center(i);
            let dist = (p[0] - o.center[0]).hypot(p[1] - o.center[1]);
            d[i].is_finite()
                && dist >= robot.camera.range_min_m
                && dist <= view_m
                && line_of_sight(&g, p, o.center, blocked)
        });
        assert!(seen, "object {k} ({:?}) has no viewing position", o.class_name());
    }
}

#[test]
fn some_objects_stand_on_tall_furniture() {
    let cfg = ImportConfig {
        furnish: Some(FurnishConfig { seed: 2, furniture_per_m2: 0.15, tall_share: 0.5, ..FurnishConfig::default() }),
        ..ImportConfig::default()
    };
    let env = import_rooms(1.2, &cfg).env;
    let on_tall =
        env.objects.iter().filter(|o| o.on.is_some_and(|i| (1.4..=1.8).contains(&env.furniture[i].height_m))).count();
    assert!(on_tall >= 1, "{:?}", env.objects);
}

#[test]
fn behind_a_door_too_narrow_for_the_clearance_nothing_is_placed() {
    // A door 0.58 m wide: the body (0.5 m, 0.55 m with the margin for the map's cells) passes,
    // the clearance (0.55 m, 0.6 m with the margin) does not.
    let imported = import_rooms(0.58, &furnished(1, 0.1));
    let s = &imported.stats;
    assert_eq!(s.regions_m2.len(), 2, "{s:?}");
    assert_eq!(s.regions_at_radius_m2.len(), 1, "{s:?}");
    let env = &imported.env;
    let west = env.robot_start.x < 6.2;
    for f in &env.furniture {
        assert_eq!(f.center[0] < 6.2, west, "{f:?} is in the other room");
    }
    for o in &env.objects {
        assert_eq!(o.center[0] < 6.2, west, "{o:?} is in the other room");
    }
}

#[test]
fn the_route_crosses_to_the_far_room() {
    let env = import_rooms(1.2, &furnished(1, 0.05)).env;
    assert_eq!(env.route.first(), Some(&[env.robot_start.x, env.robot_start.y]));
    let last = env.route.last().unwrap();
    assert_ne!(last[0] < 6.2, env.robot_start.x < 6.2, "{:?}", env.route);
    // The format's check holds every leg 0.25 m clear; the route keeps the clearance.
    for leg in env.route.windows(2) {
        let c = env.segment_clearance(leg[0], leg[1]);
        assert!(c >= 0.3, "{leg:?}: {c}");
    }
}

#[test]
fn the_start_is_farthest_from_the_walls() {
    let env = import_rooms(1.2, &ImportConfig::default()).env;
    // The middle of either room: 2.1 m from the nearest wall; the cell centres lie on 0.025.
    let c = env.clearance([env.robot_start.x, env.robot_start.y]);
    assert!(c > 1.9, "{c} at {:?}", env.robot_start);
    assert!(env.furniture.is_empty() && env.objects.is_empty());
}

#[test]
fn a_plan_beyond_a_capacity_or_without_room_is_a_clear_error() {
    let cfg = ImportConfig {
        scale: 6.0,
        limits: Limits { max_side_m: 60.0, max_side_source: "slam.max_size_m".into(), ..Limits::default() },
        ..ImportConfig::default()
    };
    let e = import(rosmap_plan(&two_rooms(1.2), "rooms.yaml", &cfg).unwrap(), &cfg).unwrap_err().to_string();
    assert!(e.contains("74.4 m x 26.4 m at scale 6") && e.contains("slam.max_size_m"), "{e}");
    let cfg = ImportConfig { scale: 0.1, ..ImportConfig::default() };
    let e = import(rosmap_plan(&two_rooms(1.2), "rooms.yaml", &cfg).unwrap(), &cfg).unwrap_err().to_string();
    assert!(e.contains("nowhere does the robot fit with its clearance of 0.3 m"), "{e}");
}

#[test]
fn options_are_checked_by_name() {
    let bad = |f: FurnishConfig| ImportConfig { furnish: Some(f), ..ImportConfig::default() }.validate().unwrap_err();
    let e = bad(FurnishConfig { classes: vec!["toaster".into()], ..FurnishConfig::default() }).to_string();
    assert!(e.contains("`toaster` is a COCO class without a typical size here"), "{e}");
    let e = bad(FurnishConfig { classes: vec!["plant".into()], ..FurnishConfig::default() }).to_string();
    assert!(e.contains("`plant` is not a COCO class (did you mean `potted plant`?)"), "{e}");
    let e = bad(FurnishConfig { tall_height_m: [1.8, 1.4], ..FurnishConfig::default() }).to_string();
    assert!(e.starts_with("furnish.tall_height_m"), "{e}");
    let e = ImportConfig { scale: 0.0, ..ImportConfig::default() }.validate().unwrap_err().to_string();
    assert!(e.starts_with("scale: must be positive"), "{e}");
}

#[test]
fn the_named_environments_are_built_in_and_valid() {
    let names: Vec<&str> = BENCHMARKS.iter().map(|b| b.name).collect();
    assert_eq!(names, Environment::benchmark_names());
    for b in &BENCHMARKS {
        let (file, src) = Environment::builtin_source(b.name).unwrap();
        let env = Environment::from_toml_str(src, file).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(env.name, b.title);
        assert!(!env.objects.is_empty() && env.route.len() >= 2, "{}", b.name);
        assert!(src.starts_with(&format!("# {}\n", b.title)), "{} is not an imported file", b.name);
    }
}
