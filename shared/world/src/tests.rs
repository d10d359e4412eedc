//! Crate-level tests: the file format's errors, the built-in environments, ray casting and the
//! ground-truth raster.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeSet;
use std::f64::consts::{FRAC_PI_6, SQRT_2};

use proptest::prelude::*;

use super::*;
use crate::footprint::point_segment_distance;

/// A 10 m x 8 m room with 0.2 m outer walls; the robot starts at (1, 1). Nine lines, so text
/// appended to it starts on line 10.
const ROOM: &str = "name = \"room\"
width_m = 10
height_m = 8
[robot_start]
x = 1
y = 1
[[walls]]
points = [[0, 0], [10, 0], [10, 8], [0, 8], [0, 0]]
thickness_m = 0.2
";

/// A table with id `t` at (5, 4), 1 m x 1 m, on lines 10-15.
const TABLE: &str = "[[furniture]]
id = \"t\"
kind = \"table\"
center = [5, 4]
size = [1, 1]
height_m = 0.75
";

fn parse(src: &str) -> Result<Environment, EnvError> {
    Environment::from_toml_str(src, "test.toml")
}

/// Parses `src`, expecting an error at `line`:`column` whose message contains every one of
/// `fragments`.
fn expect_error(src: &str, line: usize, column: usize, fragments: &[&str]) -> EnvError {
    let e = parse(src).expect_err("the file should be rejected");
    assert_eq!((e.line, e.column), (line, column), "wrong position for: {e}");
    for f in fragments {
        assert!(e.message.contains(f), "message {:?} lacks {f:?}", e.message);
    }
    assert!(e.to_string().starts_with(&format!("test.toml:{line}:{column}: ")), "{e}");
    e
}

/// The room with a route line inserted before `[robot_start]` (route on line 4, the rest
/// shifted by one).
fn room_with_route(route: &str, extra: &str) -> String {
    let (head, tail) = ROOM.split_at(ROOM.find("[robot_start]").expect("room has a start"));
    format!("{head}route = {route}\n{tail}{extra}")
}

// ---- The format: well-formed files ------------------------------------------------------------

#[test]
fn minimal_room_parses_with_defaults() {
    let env = parse(&format!("{ROOM}{TABLE}")).unwrap();
    assert_eq!(env.name, "room");
    assert_eq!((env.width_m, env.height_m), (10.0, 8.0));
    assert_eq!(env.robot_start, Pose2::new(1.0, 1.0, 0.0));
    assert_eq!(env.walls.len(), 1);
    assert_eq!(env.walls[0].height_m, DEFAULT_WALL_HEIGHT_M);
    assert_eq!(env.walls[0].thickness_m, 0.2);
    assert_eq!(env.furniture[0].kind, FurnitureKind::Table);
    assert_eq!(env.furniture[0].yaw_rad, 0.0);
    assert!(env.route.is_empty());
}

#[test]
fn wall_thickness_defaults_to_a_tenth_of_a_metre() {
    let env = parse(&format!("{ROOM}[[walls]]\npoints = [[5, 0], [5, 3]]\n")).unwrap();
    assert_eq!(env.walls[1].thickness_m, DEFAULT_WALL_THICKNESS_M);
    assert_eq!(env.walls[1].thickness_m, 0.1);
}

#[test]
fn rect_walls_are_the_boxes_they_name() {
    let src = format!(
        "{ROOM}[[walls]]\nrect = [[2, 1], [2.5, 4]]\n[[walls]]\nrect = [[6, 6], [6.05, 6.05]]\nheight_m = 1\n\
         [[walls]]\nrect = [[7, 2], [9, 2.2]]\n"
    );
    let env = parse(&src).unwrap();
    let boxes: Vec<Footprint> =
        env.walls[1..].iter().flat_map(|w| w.segment_footprints().collect::<Vec<_>>()).collect();
    assert_eq!(boxes.len(), 3);
    for (f, (min, max)) in
        boxes.iter().zip([([2.0, 1.0], [2.5, 4.0]), ([6.0, 6.0], [6.05, 6.05]), ([7.0, 2.0], [9.0, 2.2])])
    {
        let (lo, hi) = f.aabb();
        for k in 0..2 {
            assert!((lo[k] - min[k]).abs() < 1e-12 && (hi[k] - max[k]).abs() < 1e-12, "{f:?} is not {min:?}-{max:?}");
        }
    }
    assert_eq!(env.walls[2].height_m, 1.0);
    assert_eq!(env.walls[1].thickness_m, 0.5);
}

#[test]
fn rect_walls_reject_thickness_inverted_corners_and_both_forms() {
    let e = expect_error(
        &format!("{ROOM}[[walls]]\nrect = [[2, 1], [2.5, 4]]\nthickness_m = 0.2\n"),
        12,
        15,
        &["`thickness_m` applies to `points` walls"],
    );
    assert!(e.message.starts_with("wall 2"), "{e}");
    expect_error(
        &format!("{ROOM}[[walls]]\nrect = [[2, 1], [1.5, 4]]\n"),
        11,
        17,
        &["must lie above and to the right of (2, 1)"],
    );
    expect_error(&format!("{ROOM}[[walls]]\nrect = [[2, 1]]\n"), 11, 8, &["two corners, got 1"]);
    expect_error(&format!("{ROOM}[[walls]]\nrect = [[2, 1], [12, 4]]\n"), 11, 17, &["corner (12, 4) is outside"]);
    expect_error(
        &format!("{ROOM}[[walls]]\npoints = [[1, 1], [2, 1]]\nrect = [[2, 1], [3, 4]]\n"),
        12,
        8,
        &["both `points` and `rect`"],
    );
    expect_error(&format!("{ROOM}[[walls]]\nheight_m = 2\n"), 10, 1, &["wall 2 needs `points"]);
}

#[test]
fn object_on_furniture_stands_on_its_top() {
    let src = format!(
        "{ROOM}{TABLE}[[objects]]\nclass = \"laptop\"\non = \"t\"\ncenter = [5, 4]\nsize = [0.35, 0.25, 0.25]\nyaw_deg = 90\n\
         [[objects]]\nclass = \"chair\"\ncenter = [3, 4]\nsize = [0.5, 0.5, 0.9]\n"
    );
    let env = parse(&src).unwrap();
    let laptop = &env.objects[0];
    assert_eq!(laptop.on, Some(0));
    assert_eq!(laptop.base_z_m, 0.75);
    assert_eq!(laptop.class_name(), Some("laptop"));
    assert!((laptop.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert!((laptop.center_3d()[2] - 0.875).abs() < 1e-12);
    assert!((laptop.top_z_m() - 1.0).abs() < 1e-12);
    let chair = &env.objects[1];
    assert_eq!((chair.on, chair.base_z_m), (None, 0.0));
    // Footprints: four wall segments, the table, the chair; not the laptop.
    assert_eq!(env.footprints().len(), 6);
}

#[test]
fn documented_example_parses() {
    // The example in the `format` module's documentation, taken from the source itself.
    let source = include_str!("format.rs");
    let start = source.find("//! ```toml\n").expect("the doc has a toml example") + "//! ```toml\n".len();
    let end = start + source[start..].find("//! ```\n").expect("the example ends");
    let example: String = source[start..end]
        .lines()
        .map(|l| l.strip_prefix("//!").unwrap_or(l).strip_prefix(' ').unwrap_or(""))
        .map(|l| format!("{l}\n"))
        .collect();
    let env = Environment::from_toml_str(&example, "example.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(env.objects.len(), 3);
    assert_eq!(env.furniture.len(), 2);
    assert_eq!(env.route.len(), 3);
}

#[test]
fn missing_file_is_reported_with_its_path() {
    let e = Environment::load(std::path::Path::new("/nonexistent/env.toml")).unwrap_err();
    assert_eq!(e.file, "/nonexistent/env.toml");
    assert!(e.message.contains("cannot read"), "{e}");
}

#[test]
fn load_reads_a_file_from_disk() {
    let path = std::env::temp_dir().join(format!("vantage-world-load-{}.toml", std::process::id()));
    std::fs::write(&path, format!("{ROOM}{TABLE}")).unwrap();
    let env = Environment::load(&path);
    std::fs::remove_file(&path).unwrap();
    assert_eq!(env.unwrap().furniture.len(), 1);
}

// ---- The format: every kind of mistake, with its position ------------------------------------

#[test]
fn unknown_key_is_reported_with_line_and_column() {
    let src = format!("{ROOM}{TABLE}colour = \"red\"\n");
    let e = expect_error(&src, 16, 1, &["unknown key `colour`", "allowed keys:", "`kind`", "`yaw_deg`"]);
    assert!(!e.message.contains("field"), "{e}");
}

#[test]
fn unknown_top_level_key_lists_the_allowed_keys() {
    let src = ROOM.replace("height_m = 8\n", "height_m = 8\ndepth_m = 3\n");
    expect_error(&src, 4, 1, &["unknown key `depth_m`", "`width_m`", "`route`", "`objects`"]);
}

#[test]
fn wrong_type_is_reported_at_the_value() {
    let src = format!("{ROOM}{}", TABLE.replace("height_m = 0.75", "height_m = \"tall\""));
    expect_error(&src, 15, 12, &["invalid type", "\"tall\"", "expected a number"]);
}

#[test]
fn missing_key_names_the_key_and_its_table() {
    let src = format!("{ROOM}{}", TABLE.replace("height_m = 0.75\n", ""));
    expect_error(&src, 10, 1, &["missing key `height_m`", "[[furniture]]"]);
}

#[test]
fn missing_top_level_key_is_reported_at_the_start() {
    let src = ROOM.replace("width_m = 10\n", "");
    expect_error(&src, 1, 1, &["missing key `width_m`"]);
}

#[test]
fn syntax_error_is_reported_with_line_and_column() {
    let src = ROOM.replace("y = 1\n", "y = \n");
    let e = parse(&src).unwrap_err();
    assert_eq!(e.line, 6, "{e}");
    assert!(e.column >= 4, "{e}");
}

#[test]
fn point_with_three_numbers_is_rejected() {
    let src = format!("{ROOM}{}", TABLE.replace("center = [5, 4]", "center = [5, 4, 1]"));
    expect_error(&src, 13, 10, &["center must be [x, y]", "got 3"]);
}

#[test]
fn unknown_coco_class_suggests_the_closest_name() {
    let src = format!("{ROOM}[[objects]]\nclass = \"pottedplant\"\ncenter = [5, 4]\nsize = [0.4, 0.4, 0.6]\n");
    expect_error(&src, 11, 9, &["`pottedplant`", "not one of the 80 COCO classes", "did you mean `potted plant`?"]);
}

#[test]
fn unknown_furniture_kind_lists_the_kinds() {
    let src = format!("{ROOM}{}", TABLE.replace("kind = \"table\"", "kind = \"chair\""));
    expect_error(&src, 12, 8, &["unknown furniture kind `chair`", "table, shelf, cabinet, sofa, bed, desk"]);
}

#[test]
fn unknown_furniture_id_in_on_lists_known_ids() {
    let src = format!(
        "{ROOM}{TABLE}[[objects]]\nclass = \"laptop\"\non = \"desk\"\ncenter = [5, 4]\nsize = [0.35, 0.25, 0.25]\n"
    );
    expect_error(&src, 18, 6, &["unknown furniture id `desk`", "known ids: t"]);
}

#[test]
fn duplicate_furniture_id_is_rejected() {
    let second = TABLE.replace("center = [5, 4]", "center = [8, 4]");
    let src = format!("{ROOM}{TABLE}{second}");
    expect_error(&src, 17, 6, &["duplicate furniture id `t`", "furniture 1"]);
}

#[test]
fn wall_point_outside_the_bounds_is_reported_at_the_point() {
    let src = format!("{ROOM}[[walls]]\npoints = [[0, 0], [10.5, 0]]\n");
    expect_error(&src, 11, 19, &["wall 2 point 2 (10.5, 0)", "outside the environment [0, 10] x [0, 8]"]);
}

#[test]
fn wall_with_one_point_is_rejected() {
    let src = format!("{ROOM}[[walls]]\npoints = [[1, 1]]\n");
    expect_error(&src, 11, 10, &["at least 2 points"]);
}

#[test]
fn furniture_outside_the_bounds_is_reported_at_its_center() {
    let src = format!("{ROOM}{}", TABLE.replace("center = [5, 4]", "center = [9.8, 4]"));
    expect_error(&src, 13, 10, &["table at (9.8, 4)", "outside the environment"]);
}

#[test]
fn overlapping_furniture_is_rejected() {
    let second = "[[furniture]]\nkind = \"desk\"\ncenter = [5.5, 4.2]\nsize = [1, 1]\nheight_m = 0.75\n";
    let src = format!("{ROOM}{TABLE}{second}");
    expect_error(&src, 18, 10, &["desk at (5.5, 4.2) overlaps furniture 1 (`t`, a table)"]);
}

#[test]
fn rotated_furniture_overlap_uses_oriented_boxes() {
    // A 1 m square turned 45 degrees reaches 0.707 m from its centre along x: at x = 6.6 it
    // misses the table's axis-aligned box (which ends at 5.5) ...
    let clear = "[[furniture]]\nkind = \"cabinet\"\ncenter = [6.3, 4]\nsize = [1, 1]\nheight_m = 1\nyaw_deg = 45\n";
    let env = parse(&format!("{ROOM}{TABLE}{clear}")).expect("clear of the table");
    assert_eq!(env.furniture.len(), 2);
    // ... at x = 6.1 it does not, although the unrotated square would just touch.
    let overlapping = clear.replace("6.3", "6.1");
    expect_error(&format!("{ROOM}{TABLE}{overlapping}"), 18, 10, &["overlaps furniture 1"]);
}

#[test]
fn touching_furniture_is_accepted() {
    let second = "[[furniture]]\nkind = \"desk\"\ncenter = [6, 4]\nsize = [1, 1]\nheight_m = 0.75\n";
    let against_wall = "[[furniture]]\nkind = \"shelf\"\ncenter = [0.3, 4]\nsize = [0.4, 1]\nheight_m = 1.8\n";
    let env = parse(&format!("{ROOM}{TABLE}{second}{against_wall}")).unwrap();
    assert_eq!(env.furniture.len(), 3);
}

#[test]
fn furniture_overlapping_a_wall_is_rejected() {
    let shelf = "[[furniture]]\nkind = \"shelf\"\ncenter = [0.25, 4]\nsize = [0.4, 1]\nheight_m = 1.8\n";
    expect_error(&format!("{ROOM}{shelf}"), 12, 10, &["shelf at (0.25, 4) overlaps wall 1 by 0.050 m"]);
}

#[test]
fn non_positive_size_is_rejected() {
    let src = format!("{ROOM}{}", TABLE.replace("size = [1, 1]", "size = [1, 0]"));
    expect_error(&src, 14, 8, &["size must be positive in every dimension", "[1, 0]"]);
    let src = format!("{ROOM}{}", TABLE.replace("height_m = 0.75", "height_m = -1"));
    expect_error(&src, 15, 12, &["height_m must be positive, got -1"]);
    let src = format!("{ROOM}[[objects]]\nclass = \"vase\"\ncenter = [5, 4]\nsize = [0.1, 0.1, 0]\n");
    expect_error(&src, 13, 8, &["size must be positive"]);
    let src = ROOM.replace("width_m = 10", "width_m = 0");
    expect_error(&src, 2, 11, &["width_m must be positive, got 0"]);
}

#[test]
fn object_not_fitting_on_its_furniture_is_rejected() {
    let src =
        format!("{ROOM}{TABLE}[[objects]]\nclass = \"vase\"\non = \"t\"\ncenter = [5.45, 4]\nsize = [0.2, 0.2, 0.3]\n");
    expect_error(&src, 19, 10, &["vase at (5.45, 4)", "does not fit on top of furniture 1 (`t`, a table)"]);
}

#[test]
fn floor_object_overlapping_furniture_is_rejected() {
    let src = format!("{ROOM}{TABLE}[[objects]]\nclass = \"chair\"\ncenter = [5.6, 4]\nsize = [0.5, 0.5, 0.9]\n");
    expect_error(&src, 18, 10, &["chair on the floor at (5.6, 4) overlaps furniture 1 (`t`, a table)"]);
}

#[test]
fn floor_object_overlapping_a_wall_is_rejected() {
    let src = format!("{ROOM}[[objects]]\nclass = \"potted plant\"\ncenter = [0.2, 4]\nsize = [0.4, 0.4, 0.6]\n");
    expect_error(&src, 12, 10, &["potted plant on the floor at (0.2, 4) overlaps wall 1"]);
}

#[test]
fn floor_objects_overlapping_each_other_are_rejected() {
    let chair = "[[objects]]\nclass = \"chair\"\ncenter = [3, 4]\nsize = [0.5, 0.5, 0.9]\n";
    let src = format!("{ROOM}{chair}{}", chair.replace("[3, 4]", "[3.3, 4]"));
    expect_error(&src, 16, 10, &["overlaps object 1 (chair)"]);
}

#[test]
fn robot_start_inside_an_obstacle_is_rejected() {
    let src = ROOM.replace("x = 1\n", "x = 0.3\n");
    expect_error(&src, 5, 5, &["robot start (0.3, 1) is inside an obstacle", "wall 1", "0.200 m", "radius 0.25"]);
}

#[test]
fn robot_start_outside_the_bounds_is_rejected() {
    let src = ROOM.replace("y = 1\n", "y = 9\n");
    expect_error(&src, 5, 5, &["robot start (1, 9) is outside the environment"]);
}

#[test]
fn route_waypoint_outside_the_bounds_is_rejected() {
    let src = room_with_route("[[1, 1], [11, 1]]", "");
    expect_error(&src, 4, 18, &["route waypoint 2 (11, 1) is outside the environment"]);
}

#[test]
fn route_waypoint_inside_an_obstacle_is_rejected() {
    let src = room_with_route("[[1, 1], [2, 2], [5, 4.6]]", TABLE);
    expect_error(&src, 4, 26, &["route waypoint 3 (5, 4.6) is inside an obstacle", "furniture 1 (`t`, a table)"]);
}

#[test]
fn route_leg_through_an_obstacle_is_rejected() {
    let src = room_with_route("[[1, 4], [9, 4]]", TABLE);
    expect_error(&src, 4, 18, &["route leg from waypoint 1 (1, 4) to waypoint 2 (9, 4)", "furniture 1"]);
}

#[test]
fn route_in_free_space_is_kept() {
    let env = parse(&room_with_route("[[1, 1], [9, 1], [9, 7]]", TABLE)).unwrap();
    assert_eq!(env.route, vec![[1.0, 1.0], [9.0, 1.0], [9.0, 7.0]]);
    assert!((env.route_length_m() - 14.0).abs() < 1e-12);
}

#[test]
fn columns_count_characters_not_bytes() {
    let src =
        ROOM.replace("name = \"room\"", "name = \"Raum für Tests\"").replace("y = 1\n", "y = 1 # größer\nz = 2\n");
    expect_error(&src, 7, 1, &["unknown key `z`"]);
    // "é" is two bytes and one character: the "=" at byte 3 is in column 3.
    assert_eq!(format::line_column("é = x", 3), (1, 3));
}

// ---- Built-in environments -------------------------------------------------------------------

fn builtins() -> Vec<(&'static str, Environment)> {
    Environment::builtin_names()
        .iter()
        .map(|&n| {
            let (file, src) = Environment::builtin_source(n).unwrap();
            (n, Environment::from_toml_str(src, file).unwrap_or_else(|e| panic!("{e}")))
        })
        .collect()
}

#[test]
fn builtins_are_found_case_insensitively() {
    for name in ["A", "b", "C", "d"] {
        let env = Environment::builtin(name).unwrap();
        assert!(env.name.starts_with(&name.to_uppercase()), "{}", env.name);
    }
    assert!(Environment::builtin("E").is_none());
}

#[test]
fn builtins_are_twenty_metres_square_with_enough_objects_and_classes() {
    for (name, env) in builtins() {
        assert_eq!((env.width_m, env.height_m), (20.0, 20.0), "{name}");
        assert!(env.objects.len() >= 10, "{name}: {} objects", env.objects.len());
        let classes: BTreeSet<u16> = env.objects.iter().map(|o| o.class_id).collect();
        assert!(classes.len() >= 6, "{name}: {} classes", classes.len());
        let on_furniture = env.objects.iter().filter(|o| o.on.is_some()).count();
        assert!(on_furniture >= 5 && on_furniture < env.objects.len(), "{name}: objects on furniture and floor");
        assert!(env.furniture.len() >= 8, "{name}");
    }
}

#[test]
fn builtins_contain_the_paper_objects() {
    for (name, env) in builtins() {
        for class in ["laptop", "chair", "potted plant", "vase"] {
            let id = coco::class_id(class).unwrap();
            assert!(env.objects.iter().any(|o| o.class_id == id), "{name} has no {class}");
        }
    }
}

#[test]
fn builtin_layouts_are_distinct() {
    let grids: Vec<GroundTruthGrid> =
        builtins().iter().map(|(_, env)| GroundTruthGrid::rasterize(env, 0.1, 0.3)).collect();
    for i in 0..grids.len() {
        for j in i + 1..grids.len() {
            let differing = grids[i].occupied.iter().zip(&grids[j].occupied).filter(|(a, b)| a != b).count();
            // Walls alone cover about 5% of the cells; distinct layouts differ in a good share.
            assert!(differing > grids[i].n_cells() / 25, "{i} and {j} differ in only {differing} cells");
        }
    }
}

#[test]
fn builtin_robot_starts_have_clearance() {
    for (name, env) in builtins() {
        let c = env.clearance([env.robot_start.x, env.robot_start.y]);
        assert!(c >= 0.45, "{name}: start clearance {c}");
        assert_eq!(env.route.first(), Some(&[env.robot_start.x, env.robot_start.y]), "{name}");
    }
}

#[test]
fn builtin_route_legs_are_straight_and_clear_by_045_m() {
    for (name, env) in builtins() {
        let footprints = env.footprints();
        assert!(env.route.len() >= 5, "{name}");
        for (i, leg) in env.route.windows(2).enumerate() {
            let clearance =
                footprints.iter().map(|f| f.distance_to_segment(leg[0], leg[1])).fold(f64::INFINITY, f64::min);
            assert!(
                clearance >= 0.45,
                "{name}: leg {} {:?} -> {:?} has clearance {clearance:.3} m",
                i + 1,
                leg[0],
                leg[1]
            );
        }
    }
}

#[test]
fn builtin_routes_pass_every_object_and_take_two_to_four_minutes() {
    for (name, env) in builtins() {
        for (i, o) in env.objects.iter().enumerate() {
            let d = env
                .route
                .windows(2)
                .map(|w| point_segment_distance(o.center, w[0], w[1]))
                .fold(f64::INFINITY, f64::min);
            assert!(d <= 2.5, "{name}: object {} ({:?}) is {d:.2} m from the route", i + 1, o.class_name());
        }
        let seconds = env.route_length_m() / 0.4;
        assert!((120.0..=240.0).contains(&seconds), "{name}: route takes {seconds:.0} s at 0.4 m/s");
    }
}

#[test]
fn builtin_routes_come_near_every_reachable_cell() {
    // A room the route skipped would leave cells far from it: rooms are at most 10 m across.
    for (name, env) in builtins() {
        let grid = GroundTruthGrid::rasterize(&env, 0.25, 0.3);
        for iy in 0..grid.height {
            for ix in 0..grid.width {
                if grid.reachable[grid.cell_index(ix, iy)] {
                    let p = grid.cell_center(ix, iy);
                    let d = env
                        .route
                        .windows(2)
                        .map(|w| point_segment_distance(p, w[0], w[1]))
                        .fold(f64::INFINITY, f64::min);
                    assert!(d <= 5.5, "{name}: reachable cell {p:?} is {d:.2} m from the route");
                }
            }
        }
    }
}

#[test]
fn builtin_free_space_is_one_connected_region() {
    // Every free cell inside the outer walls is reachable from the start: no sealed rooms.
    for (name, env) in builtins() {
        let grid = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
        let free = grid.occupied.iter().filter(|o| !**o).count();
        let reachable = grid.reachable.iter().filter(|r| **r).count();
        assert_eq!(free, reachable, "{name}");
        let area = grid.free_area_m2();
        assert!((300.0..380.0).contains(&area), "{name}: {area} m2");
    }
}

// ---- Footprints ------------------------------------------------------------------------------

#[test]
fn wall_segments_get_half_thickness_caps() {
    let wall = Wall { points: vec![[1.0, 1.0], [5.0, 1.0], [5.0, 4.0]], thickness_m: 0.2, height_m: 2.5 };
    let f: Vec<Footprint> = wall.segment_footprints().collect();
    assert_eq!(f.len(), 2);
    assert_eq!(f[0].center, [3.0, 1.0]);
    assert!((f[0].half_extents[0] - 2.1).abs() < 1e-12 && (f[0].half_extents[1] - 0.1).abs() < 1e-12);
    // The corner (5.1, 0.9) is covered by the first segment's cap, closing the corner.
    assert!(f[0].contains([5.1, 0.9]));
    assert!((f[1].yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert!(f[1].contains([5.05, 4.05]));
}

// ---- Ray casting -----------------------------------------------------------------------------

fn room_world(extra: &str) -> World {
    World::build(&parse(&format!("{ROOM}{extra}")).unwrap())
}

fn close(a: [f64; 3], b: [f64; 3]) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-4)
}

#[test]
fn ray_hits_a_wall_at_the_hand_computed_distance() {
    let world = room_world("");
    // From (5, 4) east: the outer wall's inner face is at x = 10 - 0.1.
    let hit = world.cast_ray([5.0, 4.0, 0.3], [1.0, 0.0, 0.0], 20.0).unwrap();
    assert!((hit.distance_m - 4.9).abs() < 1e-4, "{hit:?}");
    assert_eq!(hit.part, Part::Wall);
    assert!(close(hit.normal, [-1.0, 0.0, 0.0]), "{hit:?}");
    assert_eq!(hit.part.instance_id(), 0);
    // The same ray, too short.
    assert!(world.cast_ray([5.0, 4.0, 0.3], [1.0, 0.0, 0.0], 4.8).is_none());
    // The 2D convenience: south from (5, 4) the face is at y = 0.1.
    let hit = world.cast_ray_2d([5.0, 4.0], 0.3, -std::f64::consts::FRAC_PI_2, 20.0).unwrap();
    assert!((hit.distance_m - 3.9).abs() < 1e-4, "{hit:?}");
    assert!(close(hit.normal, [0.0, 1.0, 0.0]), "{hit:?}");
}

#[test]
fn ray_over_a_wall_escapes() {
    let world = room_world("");
    assert!(world.cast_ray([5.0, 4.0, 3.0], [1.0, 0.0, 0.0], 50.0).is_none());
    assert!(world.cast_ray([5.0, 4.0, 1.0], [0.0, 0.0, 1.0], 50.0).is_none());
}

#[test]
fn ray_hits_a_rotated_box_with_its_part_and_normal() {
    // A 1 m cabinet at (5, 6) turned 30 degrees. A ray north from (5, 3) meets the face whose
    // outward normal points at -60 degrees, 0.5 / cos(30 deg) before the centre.
    let cabinet = "[[furniture]]\nkind = \"cabinet\"\ncenter = [5, 6]\nsize = [1, 1]\nheight_m = 1\nyaw_deg = 30\n";
    let world = room_world(cabinet);
    let hit = world.cast_ray([5.0, 3.0, 0.3], [0.0, 1.0, 0.0], 20.0).unwrap();
    let expected = 3.0 - 0.5 / FRAC_PI_6.cos();
    assert!((hit.distance_m - expected).abs() < 1e-4, "{hit:?}, expected {expected}");
    assert_eq!(hit.part, Part::Furniture(0));
    let n = (-FRAC_PI_6 * 2.0).sin_cos();
    assert!(close(hit.normal, [n.1, n.0, 0.0]), "{hit:?}");
    // Above the cabinet the ray passes on to the north wall's face at y = 7.9.
    let hit = world.cast_ray([5.0, 3.0, 1.2], [0.0, 1.0, 0.0], 20.0).unwrap();
    assert_eq!(hit.part, Part::Wall);
    assert!((hit.distance_m - 4.9).abs() < 1e-4, "{hit:?}");
}

#[test]
fn ray_from_above_hits_the_object_on_a_table() {
    let vase = "[[objects]]\nclass = \"vase\"\non = \"t\"\ncenter = [5, 4]\nsize = [0.2, 0.2, 0.3]\n";
    let world = room_world(&format!("{TABLE}{vase}"));
    let down = [0.0, 0.0, -1.0];
    let hit = world.cast_ray([5.0, 4.0, 2.0], down, 10.0).unwrap();
    assert_eq!(hit.part, Part::Object(0));
    assert_eq!(hit.part.instance_id(), 1);
    assert!((hit.distance_m - (2.0 - 1.05)).abs() < 1e-4, "{hit:?}");
    assert!(close(hit.normal, [0.0, 0.0, 1.0]), "{hit:?}");
    // Beside the vase, the table top.
    let hit = world.cast_ray([5.0, 4.4, 2.0], down, 10.0).unwrap();
    assert_eq!(hit.part, Part::Furniture(0));
    assert!((hit.distance_m - 1.25).abs() < 1e-4, "{hit:?}");
    // From the west at vase height: the vase's west face at x = 4.9.
    let hit = world.cast_ray([2.0, 4.0, 0.9], [1.0, 0.0, 0.0], 10.0).unwrap();
    assert_eq!(hit.part, Part::Object(0));
    assert!((hit.distance_m - 2.9).abs() < 1e-4, "{hit:?}");
    assert!(close(hit.normal, [-1.0, 0.0, 0.0]), "{hit:?}");
}

#[test]
fn downward_ray_hits_the_floor_at_the_expected_distance() {
    let world = room_world("");
    let d = [1.0 / SQRT_2, 0.0, -1.0 / SQRT_2];
    let hit = world.cast_ray([3.0, 3.0, 1.2], d, 10.0).unwrap();
    assert!((hit.distance_m - 1.2 * SQRT_2).abs() < 1e-9, "{hit:?}");
    assert_eq!(hit.part, Part::Wall);
    assert_eq!(hit.normal, [0.0, 0.0, 1.0]);
    assert!(world.cast_ray([3.0, 3.0, 1.2], d, 1.0).is_none());
}

/// The nearest hit by brute force in double precision (slab test per box, floor plane).
fn brute_force(world: &World, o: [f64; 3], d: [f64; 3], max_m: f64) -> Option<(f64, Part)> {
    let mut best: Option<(f64, Part)> = None;
    if d[2] < 0.0 && o[2] >= 0.0 && -o[2] / d[2] <= max_m {
        best = Some((-o[2] / d[2], Part::Wall));
    }
    for s in world.solids() {
        let (sn, cs) = s.yaw_rad.sin_cos();
        let p = [o[0] - s.center[0], o[1] - s.center[1], o[2] - s.center[2]];
        let lo = [cs * p[0] + sn * p[1], -sn * p[0] + cs * p[1], p[2]];
        let ld = [cs * d[0] + sn * d[1], -sn * d[0] + cs * d[1], d[2]];
        let (mut t0, mut t1) = (0.0f64, max_m);
        let mut hit = true;
        for k in 0..3 {
            let h = s.half_extents[k];
            if ld[k].abs() < 1e-12 {
                if lo[k].abs() > h {
                    hit = false;
                }
            } else {
                let (a, b) = ((-h - lo[k]) / ld[k], (h - lo[k]) / ld[k]);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
        }
        if hit && t0 <= t1 && best.is_none_or(|(t, _)| t0 < t) {
            best = Some((t0, s.part));
        }
    }
    best
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn bvh_ray_cast_agrees_with_brute_force(
        x in 0.3f64..19.7, y in 0.3f64..19.7, z in 0.05f64..2.0,
        azimuth in -3.2f64..3.2, elevation in -1.2f64..0.6,
    ) {
        let world = World::build(&Environment::builtin("A").unwrap());
        let d = [elevation.cos() * azimuth.cos(), elevation.cos() * azimuth.sin(), elevation.sin()];
        let fast = world.cast_ray([x, y, z], d, 25.0);
        let slow = brute_force(&world, [x, y, z], d, 25.0);
        match (fast, slow) {
            (Some(h), Some((t, _))) => prop_assert!((h.distance_m - t).abs() < 2e-3, "{h:?} vs {t}"),
            (None, None) => {}
            (f, s) => prop_assert!(false, "bvh {f:?} vs brute force {s:?}"),
        }
        if let Some(h) = fast {
            let n = h.normal;
            prop_assert!(((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() < 1e-4);
        }
    }
}

/// Every pixel of a camera at `camera` with image `pinhole`: the view's answer and
/// [`World::cast_ray`]'s, distance bits and part.
fn view_agrees_with_cast_ray(
    world: &World,
    camera: &vantage_geometry::Pose3,
    pinhole: &vantage_robot::Pinhole,
    max_m: f64,
) -> Result<usize, String> {
    let mut view = PinholeView::new();
    view.update(world, camera, pinhole, max_m);
    let mut n_hits = 0;
    for v in 0..pinhole.height {
        for u in 0..pinhole.width {
            let o = pinhole.ray(u as f64, v as f64);
            let n = (o[0] * o[0] + o[1] * o[1] + 1.0).sqrt();
            let dir = camera.rotate_vector(vantage_robot::optical_to_mount([o[0] / n, o[1] / n, 1.0 / n]));
            let a = view.cast(world, u, v, dir, max_m);
            let b = world.cast_ray(camera.translation, dir, max_m);
            let key = |h: Option<(f64, Part)>| h.map(|(d, p)| (d.to_bits(), p));
            if key(a.map(|h| (h.distance_m, h.part))) != key(b.map(|h| (h.distance_m, h.part))) {
                return Err(format!("pixel ({u}, {v}) from {camera:?}: view {a:?}, cast_ray {b:?}"));
            }
            n_hits += usize::from(a.is_some());
        }
    }
    Ok(n_hits)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(60))]

    /// Odd image sizes (partial tiles), fields of view up to 150 degrees, any pitch and height
    /// (inside boxes and under the floor too): the view gives cast_ray's answer, bit for bit.
    #[test]
    fn pinhole_view_casts_agree_with_cast_ray_bit_for_bit(
        env in 0usize..4, x in -0.5f64..20.5, y in -0.5f64..20.5, z in -0.2f64..2.8,
        yaw in -3.2f64..3.2, tilt in -1.5f64..1.5, width in 1usize..50, height in 1usize..40,
        hfov in 0.2f64..2.6, vfov in 0.2f64..2.6, max_m in 0.5f64..25.0,
    ) {
        let world = World::build(&Environment::builtin(["A", "B", "C", "D"][env]).unwrap());
        let mut camera = vantage_geometry::Pose3::sensor_on_robot(&Pose2::new(x, y, yaw), 0.0, z, tilt);
        camera.translation[2] = z;
        let pinhole = vantage_robot::Pinhole::from_fov(width, height, hfov, vfov, [0.1, max_m]);
        let r = view_agrees_with_cast_ray(&world, &camera, &pinhole, max_m);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

#[test]
fn pinhole_view_sees_what_cast_ray_sees_from_the_default_camera_along_every_route() {
    let pinhole = vantage_robot::Pinhole::from_fov(160, 120, 58f64.to_radians(), 45f64.to_radians(), [0.5, 4.5]);
    for name in Environment::builtin_names() {
        let env = Environment::builtin(name).unwrap();
        let world = World::build(&env);
        let mut n_hits = 0;
        for w in env.route.windows(2) {
            let yaw = (w[1][1] - w[0][1]).atan2(w[1][0] - w[0][0]);
            let camera = vantage_geometry::Pose3::sensor_on_robot(
                &Pose2::new(w[0][0], w[0][1], yaw),
                0.0,
                1.2,
                20f64.to_radians(),
            );
            n_hits += view_agrees_with_cast_ray(&world, &camera, &pinhole, 6.0).unwrap();
        }
        assert!(n_hits > 0, "{name}: nothing seen");
    }
}

/// Two boxes of different parts that a ray enters at exactly the same distance: the view
/// resolves the tie as the hierarchy does, whichever that is.
#[test]
fn pinhole_view_resolves_exact_ties_as_cast_ray_does() {
    let mut env = Environment::builtin("A").unwrap();
    let t = env.furniture[0].clone();
    env.objects.push(Object {
        class_id: 41,
        center: t.center,
        size: [t.size[0], t.size[1], t.height_m + 0.2],
        yaw_rad: t.yaw_rad,
        on: None,
        base_z_m: 0.0,
    });
    let world = World::build(&env);
    let pinhole = vantage_robot::Pinhole::from_fov(160, 120, 58f64.to_radians(), 45f64.to_radians(), [0.5, 4.5]);
    let table = world.solids().iter().position(|s| s.part == Part::Furniture(0)).unwrap();
    let object = world.solids().len() - 1;
    let mut n_ties = 0;
    for k in 0..8 {
        let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
        let robot = Pose2::new(t.center[0] - 1.5 * a.cos(), t.center[1] - 1.5 * a.sin(), a);
        let camera = vantage_geometry::Pose3::sensor_on_robot(&robot, 0.0, 1.2, 20f64.to_radians());
        view_agrees_with_cast_ray(&world, &camera, &pinhole, 6.0).unwrap();
        // The ties are real: rays that enter the table and the object at one distance.
        for v in 0..pinhole.height {
            for u in 0..pinhole.width {
                let o = pinhole.ray(u as f64, v as f64);
                let dir = camera.rotate_vector(vantage_robot::optical_to_mount(o));
                let n = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
                let ray = parry3d::query::Ray::new(
                    world::to_vec(camera.translation),
                    world::to_vec([dir[0] / n, dir[1] / n, dir[2] / n]),
                );
                let (p, q) = (world.fast[table].cast(&ray, 10.0), world.fast[object].cast(&ray, 10.0));
                n_ties += usize::from(p.is_some() && p == q);
            }
        }
    }
    assert!(n_ties > 100, "{n_ties} ties");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Anywhere (inside boxes too), at any height including the tops of the furniture and
    /// objects, in every direction: the fan view gives cast_ray's answer, bit for bit.
    #[test]
    fn fan_view_casts_agree_with_cast_ray_bit_for_bit(
        env in 0usize..4, x in -0.5f64..20.5, y in -0.5f64..20.5, z in 0.0f64..2.8,
        on_a_top in proptest::option::of(0usize..40), max_m in 0.1f64..25.0, n_beams in 1usize..400,
    ) {
        let world = World::build(&Environment::builtin(["A", "B", "C", "D"][env]).unwrap());
        let tops: Vec<f64> = world.solids().iter().map(|s| s.center[2] + s.half_extents[2]).collect();
        let z = on_a_top.map_or(z, |k| tops[k % tops.len()]);
        let mut view = FanView::new();
        view.update(&world, [x, y, z], max_m);
        for k in 0..n_beams {
            let (s, c) = (k as f64 * std::f64::consts::TAU / n_beams as f64 - 3.0).sin_cos();
            let a = view.cast(&world, [c, s, 0.0], max_m);
            let b = world.cast_ray([x, y, z], [c, s, 0.0], max_m);
            let key = |h: Option<(f64, Part)>| h.map(|(d, p)| (d.to_bits(), p));
            prop_assert!(
                key(a.map(|h| (h.distance_m, h.part))) == key(b.map(|h| (h.distance_m, h.part))),
                "beam {k} of {n_beams} from {:?}: view {a:?}, cast_ray {b:?}", [x, y, z]
            );
        }
    }
}

#[test]
fn world_has_one_solid_per_segment_piece_and_object() {
    let env = Environment::builtin("C").unwrap();
    let world = World::build(&env);
    let n_segments: usize = env.walls.iter().map(|w| w.points.len() - 1).sum();
    assert_eq!(world.solids().len(), n_segments + env.furniture.len() + env.objects.len());
    assert_eq!(world.env, env);
}

// ---- Ground-truth raster ---------------------------------------------------------------------

#[test]
fn rasterize_of_a_simple_room_gives_the_expected_free_area() {
    let env = parse(&format!("{ROOM}{TABLE}")).unwrap();
    let grid = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
    assert_eq!((grid.width, grid.height), (200, 160));
    // Inside the walls 9.8 m x 7.8 m, minus the 1 m x 1 m table.
    let expected = 9.8 * 7.8 - 1.0;
    let tolerance = 2.0 * (9.8 + 7.8 + 2.0) * 0.05;
    let area = grid.free_area_m2();
    assert!((area - expected).abs() <= tolerance, "{area} vs {expected}");
    assert_eq!(grid.is_occupied_at([5.0, 4.0]), Some(true));
    assert_eq!(grid.is_occupied_at([3.0, 4.0]), Some(false));
    assert_eq!(grid.is_occupied_at([10.5, 4.0]), None);
    assert!(grid.is_reachable_at([3.0, 4.0]));
    assert!(!grid.is_reachable_at([0.05, 4.0]));
}

#[test]
fn rasterize_takes_occupancy_at_the_given_height() {
    let low_table = TABLE.replace("height_m = 0.75", "height_m = 0.45");
    let vase = "[[objects]]\nclass = \"vase\"\non = \"t\"\ncenter = [5, 4]\nsize = [0.2, 0.2, 0.3]\n";
    let env = parse(&format!("{ROOM}{low_table}{vase}")).unwrap();
    let at = |z: f64| GroundTruthGrid::rasterize(&env, 0.05, z);
    assert_eq!(at(0.3).is_occupied_at([5.3, 4.0]), Some(true));
    assert_eq!(at(0.6).is_occupied_at([5.3, 4.0]), Some(false));
    // The vase (0.45 m to 0.75 m) is in the slice at 0.6 m but not above it.
    assert_eq!(at(0.6).is_occupied_at([5.0, 4.0]), Some(true));
    assert_eq!(at(1.0).is_occupied_at([5.0, 4.0]), Some(false));
}

#[test]
fn sealed_room_is_not_reachable() {
    let closet = "[[walls]]\npoints = [[6, 0], [6, 3], [10, 3]]\n";
    let env = parse(&format!("{ROOM}{closet}")).unwrap();
    let grid = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
    assert!(!grid.is_reachable_at([8.0, 1.5]));
    assert_eq!(grid.is_occupied_at([8.0, 1.5]), Some(false));
    // The closet's inside is x 6.05-9.9, y 0.1-2.95; its walls (with caps) cover x 5.95-6.05 for
    // y 0.1-3.05 and y 2.95-3.05 for x 5.95-9.9, overlapping in a 0.1 m square.
    let closet_area = 3.85 * 2.85;
    let walls_area = 0.1 * 2.95 + 0.1 * 3.95 - 0.01;
    let expected = 9.8 * 7.8 - closet_area - walls_area;
    // Every face lies on a cell boundary, so the count is exact up to rounding.
    assert!((grid.free_area_m2() - expected).abs() < 0.01, "{} vs {expected}", grid.free_area_m2());
}

#[test]
fn bad_resolution_gives_an_empty_grid() {
    let env = parse(ROOM).unwrap();
    let grid = GroundTruthGrid::rasterize(&env, 0.0, 0.3);
    assert_eq!(grid.n_cells(), 0);
    assert_eq!(grid.free_area_m2(), 0.0);
}

proptest! {
    #[test]
    fn raster_index_and_world_round_trip(ix in 0usize..400, iy in 0usize..300, fx in 0.0f64..1.0, fy in 0.0f64..1.0) {
        let grid = GroundTruthGrid {
            resolution_m: 0.05,
            origin: [0.0, 0.0],
            width: 400,
            height: 300,
            occupied: vec![false; 400 * 300],
            reachable: vec![false; 400 * 300],
        };
        prop_assert_eq!(grid.cell_of(grid.cell_center(ix, iy)), Some((ix, iy)));
        let p = [(ix as f64 + fx) * 0.05, (iy as f64 + fy) * 0.05];
        if let Some((jx, jy)) = grid.cell_of(p) {
            let c = grid.cell_center(jx, jy);
            prop_assert!((c[0] - p[0]).abs() <= 0.025 + 1e-9 && (c[1] - p[1]).abs() <= 0.025 + 1e-9);
            prop_assert!(grid.cell_index(jx, jy) < grid.n_cells());
        }
    }
}

/// Found by the fuzz tests (`tests/tests/fuzz.rs`): any extent was accepted, and every raster
/// of the floor is sized by it (`width_m = 65536` asked the evaluator's 5 cm raster for 524 MB).
#[test]
fn an_extent_beyond_the_limit_is_an_error_before_any_raster() {
    let src = ROOM.replace("width_m = 10\n", "width_m = 1e12\n");
    expect_error(&src, 2, 11, &["width_m must be at most 250 m, got 1000000000000"]);
    let src = ROOM.replace("height_m = 8\n", "height_m = 250.5\n");
    expect_error(&src, 3, 12, &["height_m must be at most 250 m"]);
}

/// Seen while fuzzing: a file that is not UTF-8 was reported at line 1, column 1, wherever the
/// bad byte was.
#[test]
fn text_that_is_not_utf8_is_reported_where_it_breaks() {
    let dir = std::env::temp_dir().join(format!("vantage-world-utf8-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    let mut bytes = ROOM.as_bytes().to_vec();
    bytes.splice(ROOM.find("x = 1").unwrap() + 4..ROOM.find("x = 1").unwrap() + 4, [0xC3u8, b' ']);
    std::fs::write(&path, &bytes).unwrap();
    let e = Environment::load(&path).unwrap_err();
    assert_eq!((e.line, e.column, e.message.as_str()), (5, 5, "not UTF-8 text"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
