//! Regression tests for the generator's rules that are not in the paper, each named after what
//! broke without it (ARCHITECTURE.md, "Departures from the paper"). They drive a [`Generator`]
//! through scripted ticks on small synthetic maps; each fails when its rule is removed.
#![allow(clippy::unwrap_used)]

use vantage_geometry::Pose2;
use vantage_grid::occupancy::{FREE, OCCUPIED, UNKNOWN};
use vantage_grid::{Grid, GridGeometry};
use vantage_viewpoints::{
    Event, Generator, GeneratorInput, GeneratorOutput, NavReport, NavState, ObjectReport, PublishedSets, TourTarget,
    Viewpoint, ViewpointConfig, ViewpointKind,
};

const RES: f64 = 0.05;

/// A `width_m` x `height_m` building with walls all round, known up to `known_until_x`
/// (the rest unknown, without its walls: the robot has not seen them yet).
fn building(width_m: f64, height_m: f64, known_until_x: f64) -> Grid<i8> {
    let (w, h) = ((width_m / RES).round() as usize, (height_m / RES).round() as usize);
    let g = GridGeometry::new(RES, [0.0, 0.0], w, h);
    let mut grid = Grid::new(g, FREE);
    for i in 0..g.n_cells() {
        let (c, r) = g.cell(i);
        let p = g.index_center(i);
        grid.cells[i] = if p[0] >= known_until_x {
            UNKNOWN
        } else if c == 0 || r == 0 || c == w - 1 || r == h - 1 {
            OCCUPIED
        } else {
            FREE
        };
    }
    grid
}

fn robot_at(x: f64, y: f64) -> Option<Pose2> {
    Some(Pose2 { x, y, yaw: 0.0 })
}

fn sets(out: &GeneratorOutput) -> &PublishedSets {
    out.sets.as_ref().expect("the step published")
}

fn of_kind(out: &GeneratorOutput, kind: ViewpointKind) -> Vec<Viewpoint> {
    sets(out).viewpoints.iter().filter(|v| v.kind == kind).cloned().collect()
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The navigator settles the target `seq` at `vp`.
fn settle(vp: &Viewpoint, seq: u64, state: NavState, robot: Option<Pose2>) -> GeneratorInput {
    GeneratorInput {
        target: Some(TourTarget { seq, kind: vp.kind, pos: vp.pos }),
        nav: Some(NavReport { target_seq: seq, state }),
        robot,
        ..GeneratorInput::default()
    }
}

fn grid_tick(grid: Grid<i8>, robot: Option<Pose2>) -> GeneratorInput {
    GeneratorInput { grid: Some(grid), robot, ..GeneratorInput::default() }
}

/// On D a frontier seen through a narrow fan of rays lay behind a throat the navigator could not
/// yet pass; counted as visited, it ended exploration with half the building unknown. A frontier
/// the navigator gives up on is set aside until the free area grew by 2 m², then offered again
/// under a new id.
#[test]
fn a_frontier_the_navigator_gave_up_on_comes_back_under_a_new_id_once_the_map_grew() {
    let mut g = Generator::new(&ViewpointConfig::default()).unwrap();
    let robot = robot_at(1.0, 3.0);
    let out = g.step(&grid_tick(building(8.0, 6.0, 5.0), robot)).unwrap();
    let ve = of_kind(&out, ViewpointKind::Exploration);
    assert_eq!(ve.len(), 1, "{:?}", sets(&out));
    let ve = ve[0].clone();
    assert!((ve.pos[0] - 4.9).abs() < 0.5, "V_e on the frontier at x = 5 m: {:?}", ve.pos);

    let out = g.step(&settle(&ve, 1, NavState::Unreachable, robot)).unwrap();
    assert!(out.events.contains(&Event::FrontierSettled { pos: ve.pos, reached: false }), "{:?}", out.events);
    assert!(of_kind(&out, ViewpointKind::Exploration).is_empty(), "set aside");

    // 1.2 m² more is not enough...
    let out = g.step(&grid_tick(building(8.0, 6.0, 5.2), robot)).unwrap();
    assert!(of_kind(&out, ViewpointKind::Exploration).is_empty(), "still set aside");
    // ...3 m² more is.
    let out = g.step(&grid_tick(building(8.0, 6.0, 5.5), robot)).unwrap();
    let again = of_kind(&out, ViewpointKind::Exploration);
    assert_eq!(again.len(), 1, "offered again");
    assert!(distance(again[0].pos, ve.pos) < 1.0 && again[0].id != ve.id, "{:?} against {:?}", again[0], ve);
}

/// The contrast: a frontier the robot reached counts as visited and is not offered again when
/// the map grows, so that a gap along a wall the laser cannot close does not keep exploration open.
#[test]
fn a_reached_frontier_is_not_offered_again() {
    let mut g = Generator::new(&ViewpointConfig::default()).unwrap();
    let robot = robot_at(1.0, 3.0);
    let out = g.step(&grid_tick(building(8.0, 6.0, 5.0), robot)).unwrap();
    let ve = of_kind(&out, ViewpointKind::Exploration)[0].clone();
    g.step(&settle(&ve, 1, NavState::Arrived, robot)).unwrap();
    let out = g.step(&grid_tick(building(8.0, 6.0, 5.5), robot)).unwrap();
    assert!(of_kind(&out, ViewpointKind::Exploration).is_empty());
    assert!(sets(&out).exploration_complete);
}

fn low_confidence_object(id: u32, x: f64, y: f64) -> ObjectReport {
    ObjectReport {
        id,
        position: [x, y],
        height_m: 0.8,
        low_confidence: true,
        verified: false,
        verify_distance_m: Some(3.0),
        seen_from_rad: None,
    }
}

/// On D a chair behind a desk failed from the viewpoint the flat map showed clear. A verification
/// viewpoint that settles without verifying its object is tried once more, at least 1.5 m away,
/// then the object is given up; verification then completes (on the next object map), and the
/// flag is published although nothing else changed.
#[test]
fn an_object_not_verified_is_tried_once_more_from_elsewhere_then_given_up() {
    let mut g = Generator::new(&ViewpointConfig::default()).unwrap();
    let robot = robot_at(1.0, 1.0);
    let objects = vec![low_confidence_object(7, 4.0, 4.0)];
    let first = GeneratorInput { objects: Some(objects.clone()), ..grid_tick(building(8.0, 8.0, 99.0), robot) };
    let out = g.step(&first).unwrap();
    let vv = of_kind(&out, ViewpointKind::Verification);
    assert_eq!(vv.len(), 1, "{:?}", sets(&out));
    assert!(!sets(&out).verification_complete);

    let out = g.step(&settle(&vv[0], 1, NavState::Arrived, robot)).unwrap();
    let failed = Event::VerificationFailed { object: 7, from: vv[0].pos, tries: 1, given_up: false };
    assert!(out.events.contains(&failed), "{:?}", out.events);
    let retry = of_kind(&out, ViewpointKind::Verification);
    assert_eq!(retry.len(), 1, "a second viewpoint");
    assert!(distance(retry[0].pos, vv[0].pos) >= 1.5, "{:?} against {:?}", retry[0].pos, vv[0].pos);
    assert_eq!(retry[0].objects, vec![7]);

    let out = g.step(&settle(&retry[0], 2, NavState::Arrived, robot)).unwrap();
    let given_up = Event::VerificationFailed { object: 7, from: retry[0].pos, tries: 2, given_up: true };
    assert!(out.events.contains(&given_up), "{:?}", out.events);
    assert!(of_kind(&out, ViewpointKind::Verification).is_empty());

    let out = g.step(&GeneratorInput { objects: Some(objects), robot, ..GeneratorInput::default() }).unwrap();
    assert!(sets(&out).verification_complete, "given up, so verification is complete");
    let out = g.step(&GeneratorInput { robot, ..GeneratorInput::default() }).unwrap();
    assert!(out.sets.is_none(), "nothing changed since");
}

/// With th_f alone a room the robot explored got its coverage viewpoints only once 100 m² more
/// were known, when the robot had left it (D int-geo drove 14-17% farther than seq-geo). While
/// exploring, V_c is extended after 25 m² of growth, and the current viewpoints stay.
#[test]
fn while_exploring_coverage_is_extended_before_th_f_and_the_current_viewpoints_stay() {
    let robot = robot_at(1.0, 3.0);
    let mut g = Generator::new(&ViewpointConfig::default()).unwrap();
    let out = g.step(&grid_tick(building(16.0, 6.0, 5.0), robot)).unwrap();
    let first = of_kind(&out, ViewpointKind::Coverage);
    assert!(!first.is_empty(), "30 m² known, under th_f = 100 m²: extended anyway");
    let out = g.step(&grid_tick(building(16.0, 6.0, 10.0), robot)).unwrap();
    let second = of_kind(&out, ViewpointKind::Coverage);
    assert!(out.events.iter().any(|e| matches!(e, Event::Coverage { .. })));
    for vp in &first {
        assert!(second.iter().any(|v| v.id == vp.id), "viewpoint {} was replaced", vp.id);
    }
    assert!(second.len() > first.len(), "the new room got viewpoints of its own");

    let off = ViewpointConfig { incremental_growth_m2: 0.0, ..ViewpointConfig::default() };
    let mut g = Generator::new(&off).unwrap();
    let out = g.step(&grid_tick(building(16.0, 6.0, 5.0), robot)).unwrap();
    assert!(of_kind(&out, ViewpointKind::Coverage).is_empty(), "without the extension, nothing before th_f");
}

/// A coverage viewpoint the robot reached (or gave up on) without covering its targets goes, and
/// its targets count as uncoverable: later generations leave them out, so the coverage flag
/// can complete (a viewpoint was planned for them and did not do). Every published viewpoint has
/// at least `min_targets_per_viewpoint` targets: regenerations found a few cells here and there
/// along walls already seen, and a trip across the building for each made missions long.
#[test]
fn targets_a_reached_coverage_viewpoint_left_uncovered_are_left_out_later() {
    let cfg = ViewpointConfig::default();
    let robot = robot_at(1.0, 1.0);
    let mut g = Generator::new(&cfg).unwrap();
    let out = g.step(&grid_tick(building(8.0, 8.0, 99.0), robot)).unwrap();
    assert!(sets(&out).exploration_complete);
    let vc = of_kind(&out, ViewpointKind::Coverage);
    assert!(vc.len() >= 2, "{vc:?}");
    assert!(vc.iter().all(|v| v.targets.len() >= cfg.min_targets_per_viewpoint));
    let uncoverable_before = sets(&out).n_targets_uncoverable;

    // Reached with no camera frame: nothing got covered.
    let out = g.step(&settle(&vc[0], 1, NavState::Arrived, robot)).unwrap();
    let left = of_kind(&out, ViewpointKind::Coverage);
    assert!(left.iter().all(|v| v.id != vc[0].id));
    let s = sets(&out);
    assert!(s.n_targets_uncoverable >= uncoverable_before + vc[0].targets.len() as u32, "{s:?}");

    let out = g.regenerate([1.0, 1.0]).unwrap();
    for v in of_kind(&out, ViewpointKind::Coverage) {
        let shared = v.targets.iter().filter(|t| vc[0].targets.iter().any(|u| distance(**t, *u) < 0.01)).count();
        assert_eq!(shared, 0, "viewpoint {} is for a given-up target", v.id);
    }
}
