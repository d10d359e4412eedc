//! Behaviour of the navigator on synthetic grids with an ideal unicycle (no obstacles in the
//! body model: the map is the world). Runs with the simulator in the loop are in `tests/`.

use super::*;
use proptest::prelude::*;
use vantage_grid::GridGeometry;
use vantage_grid::occupancy::{FREE, OCCUPIED};

const DT: f64 = 0.05;

/// A `w x h` metre room at 5 cm with walls one cell thick, and `boxes` (min, max corners) filled.
fn room(w: f64, h: f64, boxes: &[([f64; 2], [f64; 2])]) -> Grid<i8> {
    let g = GridGeometry::covering([0.0, 0.0], [w, h], 0.05);
    let mut grid = Grid::new(g, FREE);
    for i in 0..g.n_cells() {
        let (c, r) = g.cell(i);
        let p = g.index_center(i);
        let border = c == 0 || r == 0 || c + 1 == g.width || r + 1 == g.height;
        let boxed = boxes.iter().any(|(lo, hi)| p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1]);
        if border || boxed {
            grid.cells[i] = OCCUPIED;
        }
    }
    grid
}

/// Integrates the commands as a unicycle with the given pose each tick; stops at a terminal
/// state. Returns the final pose, the last output and the time.
fn run(
    nav: &mut Navigator,
    start: Pose2,
    max_s: f64,
    mut on_tick: impl FnMut(&mut Navigator, f64, &Pose2),
) -> (Pose2, NavOutput, f64) {
    let mut pose = start;
    let mut t = 0.0;
    let mut out = nav.tick(pose, t);
    while t < max_s {
        if out.state.is_final() {
            break;
        }
        let (v, w) = out.cmd;
        let yaw = pose.yaw + 0.5 * w * DT;
        pose = Pose2::new(pose.x + v * DT * yaw.cos(), pose.y + v * DT * yaw.sin(), pose.yaw + w * DT);
        t += DT;
        on_tick(nav, t, &pose);
        out = nav.tick(pose, t);
    }
    (pose, out, t)
}

#[test]
fn default_config_is_valid_and_parses_from_toml_with_unknown_keys_rejected() {
    assert_eq!(NavigatorConfig::default().validate(), Ok(()));
    let bad = NavigatorConfig { lookahead_max_m: 0.1, ..NavigatorConfig::default() };
    assert_eq!(bad.validate().map_err(|e| e.field), Err("lookahead_max_m"));
    let bad = NavigatorConfig { max_linear_mps: 0.0, ..NavigatorConfig::default() };
    assert!(bad.validate().expect_err("zero speed").to_string().contains("max_linear_mps"));
    let mut cfg: NavigatorConfig = toml::from_str("max_linear_mps = 0.4\n").expect("valid");
    let mut robot = vantage_robot::RobotDescription::default();
    robot.body.clearance_margin_m = 0.15;
    cfg.apply_robot(&robot);
    assert_eq!(cfg.inflation_radius_m(), 0.4);
    assert_eq!(cfg.max_linear_mps, 0.4);
    // The clearance is the robot description's, not a key of the navigator's configuration.
    assert!(toml::from_str::<NavigatorConfig>("inflation_margin_m = 0.15\n").is_err());
    assert_eq!(cfg.goal_tolerance_m, NavigatorConfig::default().goal_tolerance_m);
    let err = toml::from_str::<NavigatorConfig>("inflation_radius = 0.4\n").expect_err("unknown key");
    assert!(err.to_string().contains("inflation_radius"), "{err}");
}

#[test]
fn without_a_goal_the_navigator_is_idle_and_still() {
    let mut nav = Navigator::new(&NavigatorConfig::default());
    let out = nav.tick(Pose2::new(1.0, 1.0, 0.0), 0.0);
    assert_eq!((out.state, out.cmd, out.goal_seq), (NavState::Idle, (0.0, 0.0), 0));
}

#[test]
fn without_a_map_the_navigator_waits() {
    let mut nav = Navigator::new(&NavigatorConfig::default());
    nav.set_goal(Goal { seq: 1, position: [3.0, 1.0], headings: vec![], tilts: vec![], approach: false });
    let out = nav.tick(Pose2::new(1.0, 1.0, 0.0), 0.0);
    assert_eq!((out.state, out.cmd, out.goal_seq), (NavState::Driving, (0.0, 0.0), 1));
}

#[test]
fn a_second_step_at_the_same_time_replaces_the_command_instead_of_accelerating_again() {
    let grid = room(6.0, 4.0, &[]);
    let cfg = NavigatorConfig::default();
    let mut once = Navigator::new(&cfg);
    once.set_map(&grid, 1);
    once.set_goal(Goal { seq: 1, position: [5.0, 2.0], headings: vec![], tilts: vec![], approach: false });
    let mut twice = once.clone();
    let pose = Pose2::new(1.0, 2.0, 0.0);
    for i in 0..4 {
        let t = i as f64 * DT;
        let a = once.tick(pose, t);
        twice.tick(pose, t);
        let b = twice.tick(pose, t);
        assert_eq!(a.cmd, b.cmd, "step {i}");
    }
    assert!(once.tick(pose, 4.0 * DT).cmd.0 > 0.0, "the robot drives off");
}

#[test]
fn reaches_a_goal_behind_a_block_and_turns_to_its_headings() {
    let grid = room(6.0, 4.0, &[([2.5, 1.0], [3.5, 3.0])]);
    let cfg = NavigatorConfig::default();
    let mut nav = Navigator::new(&cfg);
    nav.set_map(&grid, 1);
    let headings = vec![1.5, -2.0];
    nav.set_goal(Goal { seq: 7, position: [5.0, 2.0], headings: headings.clone(), tilts: vec![], approach: false });
    let mut seen = Vec::new();
    let mut last_state = NavState::Driving;
    let mut turning_at = Vec::new();
    let cm = CostMap::build(&grid, 1, &cfg);
    let mut pose = Pose2::new(1.0, 2.0, 0.0);
    let mut t = 0.0;
    for _ in 0..2000 {
        let out = nav.tick(pose, t);
        if out.state == NavState::Turning {
            turning_at.push(pose.yaw);
        }
        if out.state != last_state {
            seen.push(out.state);
            last_state = out.state;
        }
        if out.state == NavState::Arrived {
            break;
        }
        assert!(cm.dist_at([pose.x, pose.y]) > cfg.robot_radius_m + 0.05, "too close at {pose:?}");
        let (v, w) = out.cmd;
        let yaw = pose.yaw + 0.5 * w * DT;
        pose = Pose2::new(pose.x + v * DT * yaw.cos(), pose.y + v * DT * yaw.sin(), pose.yaw + w * DT);
        t += DT;
    }
    assert_eq!(seen, vec![NavState::Turning, NavState::Arrived], "at {pose:?} after {t} s");
    assert!((pose.x - 5.0).hypot(pose.y - 2.0) <= cfg.goal_tolerance_m + 0.05, "{pose:?}");
    for h in headings {
        let tol = cfg.heading_tolerance_deg.to_radians();
        let n_near = turning_at.iter().filter(|y| normalize_angle(**y - h).abs() <= tol).count();
        assert!(n_near as f64 * DT >= cfg.heading_hold_s - 1e-9, "held {h} for {n_near} ticks");
    }
    assert!(t < 40.0, "{t} s");
}

#[test]
fn headings_dropped_while_turning_are_not_turned_to() {
    let grid = room(4.0, 4.0, &[]);
    let cfg = NavigatorConfig::default();
    let mut nav = Navigator::new(&cfg);
    nav.set_map(&grid, 1);
    // At the goal facing east: 0.5 rad first (nearest), then 3.0; 3.0 is dropped once the
    // robot turns, and the same goal with a new heading list takes -1.0 instead.
    let goal = |headings: Vec<f64>| Goal { seq: 4, position: [2.0, 2.0], headings, tilts: vec![], approach: false };
    nav.set_goal(goal(vec![0.5, 3.0]));
    let mut updated = false;
    let mut yaws = Vec::new();
    let (pose, out, _) = run(&mut nav, Pose2::new(2.0, 2.0, 0.0), 30.0, |nav, t, pose| {
        yaws.push(pose.yaw);
        if !updated && t > 0.5 {
            updated = true;
            nav.set_goal(goal(vec![0.5, -1.0]));
        }
    });
    assert_eq!(out.state, NavState::Arrived, "{pose:?}");
    let tol = cfg.heading_tolerance_deg.to_radians();
    assert!(yaws.iter().any(|y| normalize_angle(y - 0.5).abs() <= tol), "0.5 kept");
    assert!(yaws.iter().any(|y| normalize_angle(y + 1.0).abs() <= tol), "-1.0 taken");
    assert!(yaws.iter().all(|y| normalize_angle(y - 3.0).abs() > 1.0), "3.0 dropped: {yaws:?}");
}

#[test]
fn an_exploration_goal_out_of_reach_is_approached_then_reported_unreachable() {
    // A wall with no door between the robot and the goal: the goal is approached up to the wall.
    let grid = room(8.0, 4.0, &[([5.0, 0.0], [5.05, 4.0])]);
    let cfg = NavigatorConfig::default();
    let mut nav = Navigator::new(&cfg);
    nav.set_map(&grid, 1);
    nav.set_goal(Goal { seq: 1, position: [6.5, 2.0], headings: vec![0.0], tilts: vec![], approach: true });
    let mut states = Vec::new();
    let (pose, out, _) = run(&mut nav, Pose2::new(1.0, 2.0, 0.0), 60.0, |nav, _, _| states.push(nav.state()));
    assert_eq!(out.state, NavState::Unreachable, "{pose:?}");
    assert!(states.contains(&NavState::Driving) && !states.contains(&NavState::Turning), "{states:?}");
    assert!(pose.x > 4.0 && pose.x < 5.0, "stopped before the wall: {pose:?}");
    // Already as near as it gets: unreachable at once.
    nav.set_goal(Goal { seq: 2, position: [6.5, 2.0], headings: vec![0.0], tilts: vec![], approach: true });
    assert_eq!(nav.tick(pose, 60.0).state, NavState::Unreachable);
}

#[test]
fn a_goal_in_a_closed_room_is_unreachable() {
    // A closed 1.5 m x 1.5 m room in the east of the room.
    let walls = [
        ([4.0, 1.0], [4.05, 2.55]),
        ([4.0, 1.0], [5.55, 1.05]),
        ([5.5, 1.0], [5.55, 2.55]),
        ([4.0, 2.5], [5.55, 2.55]),
    ];
    let grid = room(6.0, 4.0, &walls);
    let mut nav = Navigator::new(&NavigatorConfig::default());
    nav.set_map(&grid, 1);
    nav.set_goal(Goal { seq: 1, position: [4.8, 1.8], headings: vec![0.0], tilts: vec![], approach: false });
    let out = nav.tick(Pose2::new(1.0, 2.0, 0.0), 0.0);
    assert_eq!(out.state, NavState::Unreachable);
    assert_eq!(out.cmd, (0.0, 0.0));
    // It stays unreachable until a new goal comes.
    assert_eq!(nav.tick(Pose2::new(1.0, 2.0, 0.0), 0.05).state, NavState::Unreachable);
    nav.set_goal(Goal { seq: 2, position: [2.0, 3.0], headings: vec![], tilts: vec![], approach: false });
    assert_eq!(nav.tick(Pose2::new(1.0, 2.0, 0.0), 0.1).state, NavState::Driving);
}

#[test]
fn a_goal_deep_inside_an_obstacle_is_unreachable_and_one_near_its_edge_is_not() {
    let grid = room(6.0, 4.0, &[([2.5, 1.0], [4.5, 3.0])]);
    let mut nav = Navigator::new(&NavigatorConfig::default());
    nav.set_map(&grid, 1);
    nav.set_goal(Goal { seq: 1, position: [3.5, 2.0], headings: vec![], tilts: vec![], approach: false });
    assert_eq!(nav.tick(Pose2::new(1.0, 2.0, 0.0), 0.0).state, NavState::Unreachable);
    // 0.1 m inside the block's edge: the nearest passable cell is 0.47 m away.
    nav.set_goal(Goal { seq: 2, position: [2.6, 2.0], headings: vec![], tilts: vec![], approach: false });
    let out = nav.tick(Pose2::new(1.0, 2.0, 0.0), 0.05);
    assert_eq!(out.state, NavState::Driving);
    let path = out.path.expect("planned");
    let end = path[path.len() - 1];
    assert!((end[0] - 2.6).hypot(end[1] - 2.0) <= 0.5, "{end:?}");
    // And a goal outside the grid.
    nav.set_goal(Goal { seq: 3, position: [30.0, 2.0], headings: vec![], tilts: vec![], approach: false });
    assert_eq!(nav.tick(Pose2::new(1.0, 2.0, 0.0), 0.1).state, NavState::Unreachable);
}

#[test]
fn replans_when_a_new_obstacle_blocks_the_path() {
    let cfg = NavigatorConfig::default();
    let mut nav = Navigator::new(&cfg);
    nav.set_map(&room(8.0, 4.0, &[]), 1);
    nav.set_goal(Goal { seq: 1, position: [7.0, 2.0], headings: vec![], tilts: vec![], approach: false });
    let blocked = room(8.0, 4.0, &[([3.5, 1.2], [4.5, 2.8])]);
    let cm = CostMap::build(&blocked, 2, &cfg);
    let mut min_dist = f64::INFINITY;
    let (pose, out, t) = run(&mut nav, Pose2::new(1.0, 2.0, 0.0), 60.0, |nav, t, pose| {
        if t > 1.0 {
            nav.set_map(&blocked, 2);
        }
        min_dist = min_dist.min(cm.dist_at([pose.x, pose.y]));
    });
    assert_eq!(out.state, NavState::Arrived, "at {pose:?} after {t} s");
    assert_eq!(out.n_replans, 1);
    // The path it followed avoids the block.
    assert!(min_dist > cfg.robot_radius_m + cfg.guard_margin_m, "{min_dist}");
}

#[test]
fn a_replanned_path_goes_around_the_new_obstacle() {
    let cfg = NavigatorConfig::default();
    let mut nav = Navigator::new(&cfg);
    nav.set_map(&room(8.0, 4.0, &[]), 1);
    nav.set_goal(Goal { seq: 1, position: [7.0, 2.0], headings: vec![], tilts: vec![], approach: false });
    let first = nav.tick(Pose2::new(1.0, 2.0, 0.0), 0.0).path.expect("first plan");
    let blocked = room(8.0, 4.0, &[([3.5, 1.2], [4.5, 2.8])]);
    nav.set_map(&blocked, 1);
    assert_eq!(nav.tick(Pose2::new(1.0, 2.0, 0.0), 0.05).path, None, "same version: no change");
    nav.set_map(&blocked, 2);
    let out = nav.tick(Pose2::new(1.0, 2.0, 0.0), 0.1);
    let second = out.path.expect("replanned");
    assert_eq!(out.n_replans, 1);
    assert_ne!(first, second);
    let cm = CostMap::build(&blocked, 2, &cfg);
    assert!(second.iter().all(|p| cm.dist_at(*p) > cfg.inflation_radius_m()));
}

#[test]
fn a_robot_that_makes_no_progress_replans_once_then_reports_stuck() {
    let cfg = NavigatorConfig::default();
    let mut nav = Navigator::new(&cfg);
    nav.set_map(&room(8.0, 4.0, &[]), 1);
    nav.set_goal(Goal { seq: 1, position: [7.0, 2.0], headings: vec![], tilts: vec![], approach: false });
    // The wheels spin but the pose never changes.
    let pose = Pose2::new(1.0, 2.0, 0.0);
    let mut t = 0.0;
    let mut stuck_at = None;
    let mut n_paths = 0;
    while t < 60.0 {
        let out = nav.tick(pose, t);
        n_paths += usize::from(out.path.as_ref().is_some_and(|p| !p.is_empty()));
        if out.state == NavState::Stuck {
            stuck_at = Some((t, out.n_replans));
            break;
        }
        assert_eq!(out.state, NavState::Driving);
        t += DT;
    }
    let (t, n_replans) = stuck_at.expect("stuck reported");
    assert_eq!(n_replans, 1);
    assert_eq!(n_paths, 2);
    assert!(t > 2.0 * cfg.stuck_window_s && t < 2.0 * cfg.stuck_window_s + 1.0, "{t}");
    // Stuck holds the robot still.
    let out = nav.tick(pose, t + DT);
    assert_eq!(out.state, NavState::Stuck);
}

#[test]
fn replans_on_a_map_that_keeps_changing_do_not_hide_a_robot_that_does_not_move() {
    let cfg = NavigatorConfig::default();
    let mut nav = Navigator::new(&cfg);
    // Blocks alternately the north and the south way past x = 4, so every map blocks the last path.
    let north = room(8.0, 4.0, &[([3.5, 1.6], [4.5, 4.0])]);
    let south = room(8.0, 4.0, &[([3.5, 0.0], [4.5, 2.4])]);
    nav.set_goal(Goal { seq: 1, position: [7.0, 2.0], headings: vec![], tilts: vec![], approach: false });
    let pose = Pose2::new(1.0, 2.0, 0.0);
    let mut t = 0.0;
    let mut out = None;
    for k in 0..2000u64 {
        nav.set_map(if k % 2 == 0 { &north } else { &south }, k + 1);
        let o = nav.tick(pose, t);
        if o.state != NavState::Driving {
            out = Some((o, t));
            break;
        }
        t += DT;
    }
    let (o, t) = out.expect("a terminal state");
    assert_eq!(o.state, NavState::Stuck);
    assert!(o.n_replans > 100, "{}", o.n_replans);
    assert!(t < 2.0 * cfg.stuck_window_s + 1.0, "{t}");
}

#[test]
fn a_goal_that_gets_cut_off_while_driving_becomes_unreachable_after_the_wait() {
    let cfg = NavigatorConfig::default();
    let mut nav = Navigator::new(&cfg);
    nav.set_map(&room(8.0, 4.0, &[]), 1);
    nav.set_goal(Goal { seq: 1, position: [7.0, 2.0], headings: vec![], tilts: vec![], approach: false });
    let wall = room(8.0, 4.0, &[([4.0, 0.0], [4.1, 4.0])]);
    let (_, out, t) = run(&mut nav, Pose2::new(1.0, 2.0, 0.0), 30.0, |nav, t, _| {
        if t > 1.0 {
            nav.set_map(&wall, 2);
        }
    });
    assert_eq!(out.state, NavState::Unreachable);
    assert!(t >= 1.0 + cfg.blocked_wait_s && t < 1.5 + cfg.blocked_wait_s, "{t}");
}

#[test]
fn a_robot_close_to_a_wall_first_turns_away_then_escapes() {
    let cfg = NavigatorConfig::default();
    let mut nav = Navigator::new(&cfg);
    let grid = room(6.0, 4.0, &[]);
    nav.set_map(&grid, 1);
    let cm = CostMap::build(&grid, 1, &cfg);
    // 0.3 m from the south wall's cells, facing it.
    let start = Pose2::new(2.0, 0.33, -std::f64::consts::FRAC_PI_2);
    nav.set_goal(Goal { seq: 1, position: [2.0, 3.0], headings: vec![], tilts: vec![], approach: false });
    let mut min_dist = f64::INFINITY;
    let (pose, out, _) = run(&mut nav, start, 30.0, |_, _, pose| min_dist = min_dist.min(cm.dist_at([pose.x, pose.y])));
    assert_eq!(out.state, NavState::Arrived, "{pose:?}");
    assert!(min_dist > 0.25);
}

#[test]
fn a_new_goal_replaces_the_old_one_and_the_same_seq_is_ignored() {
    let mut nav = Navigator::new(&NavigatorConfig::default());
    nav.set_map(&room(6.0, 4.0, &[]), 1);
    nav.set_goal(Goal { seq: 1, position: [5.0, 2.0], headings: vec![], tilts: vec![], approach: false });
    let a = nav.tick(Pose2::new(1.0, 2.0, 0.0), 0.0);
    assert_eq!(a.path.as_ref().and_then(|p| p.last().copied()), Some([5.0, 2.0]));
    nav.set_goal(Goal { seq: 1, position: [1.0, 3.0], headings: vec![], tilts: vec![], approach: false });
    assert_eq!(nav.goal().map(|g| g.position), Some([5.0, 2.0]));
    nav.set_goal(Goal { seq: 2, position: [1.0, 3.0], headings: vec![], tilts: vec![], approach: false });
    let b = nav.tick(Pose2::new(1.0, 2.0, 0.0), 0.05);
    assert_eq!(b.goal_seq, 2);
    assert_eq!(b.path.as_ref().and_then(|p| p.last().copied()), Some([1.0, 3.0]));
    assert_eq!(b.n_replans, 0, "a plan for a new goal is not a replan");
}

fn limits_hold(cfg: &NavigatorConfig, prev: (f64, f64), cmd: (f64, f64)) -> Result<(), String> {
    let eps = 1e-9;
    let dv = cfg.max_linear_acc_mps2 * cfg.control_period_s;
    let dw = cfg.max_angular_acc_radps2 * cfg.control_period_s;
    if !(cmd.0.abs() <= cfg.max_linear_mps + eps && cmd.1.abs() <= cfg.max_angular_radps + eps) {
        return Err(format!("{cmd:?} beyond the velocity limits"));
    }
    if !((cmd.0 - prev.0).abs() <= dv + eps && (cmd.1 - prev.1).abs() <= dw + eps) {
        return Err(format!("{prev:?} -> {cmd:?} beyond the acceleration limits"));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Whatever the poses (here: jumping at random, as a bad estimate would), goals and goal
    /// changes, commands stay within the velocity and acceleration limits.
    #[test]
    fn commands_stay_within_the_limits(
        poses in prop::collection::vec((0.3f64..5.7, 0.3f64..3.7, -3.2f64..3.2), 1..8),
        goals in prop::collection::vec((0.3f64..5.7, 0.3f64..3.7), 1..3),
        ticks_per_pose in 5usize..40,
    ) {
        let cfg = NavigatorConfig::default();
        let mut nav = Navigator::new(&cfg);
        nav.set_map(&room(6.0, 4.0, &[([2.5, 1.0], [3.5, 3.0])]), 1);
        let mut prev = (0.0, 0.0);
        let mut t = 0.0;
        for (k, (x, y, yaw)) in poses.iter().enumerate() {
            let (gx, gy) = goals[k % goals.len()];
            nav.set_goal(Goal { seq: (k % goals.len()) as u64 + 1, position: [gx, gy], headings: vec![*yaw], tilts: vec![], approach: false });
            let mut pose = Pose2::new(*x, *y, *yaw);
            for _ in 0..ticks_per_pose {
                let out = nav.tick(pose, t);
                limits_hold(&cfg, prev, out.cmd).map_err(TestCaseError::fail)?;
                prev = out.cmd;
                let (v, w) = out.cmd;
                pose = Pose2::new(pose.x + v * DT * pose.yaw.cos(), pose.y + v * DT * pose.yaw.sin(), pose.yaw + w * DT);
                t += DT;
            }
        }
        // Dropping the goal brakes within the limits too.
        nav.clear_goal();
        for _ in 0..20 {
            let out = nav.tick(Pose2::new(1.0, 1.0, 0.0), t);
            limits_hold(&cfg, prev, out.cmd).map_err(TestCaseError::fail)?;
            prev = out.cmd;
            t += DT;
        }
        prop_assert_eq!(prev, (0.0, 0.0));
    }
}

/// Issue 18: a view is a heading and a tilt of the camera head. While driving the head rests;
/// at the goal the navigator sends each view's tilt and holds a view only once the head's joint
/// reports it, so a view looking up at the same heading as one looking straight takes its own
/// hold.
#[test]
fn views_tilt_the_head_and_are_held_only_once_it_is_there() {
    let grid = room(4.0, 4.0, &[]);
    let cfg = NavigatorConfig::default();
    let rest = cfg.head_rest_rad;
    let mut nav = Navigator::new(&cfg);
    nav.set_map(&grid, 1);
    let up = -0.4;
    nav.set_goal(Goal {
        seq: 1,
        position: [2.5, 2.0],
        headings: vec![0.0, 0.0],
        tilts: vec![rest, up],
        approach: false,
    });
    // The head turns at 1 rad/s towards what is commanded, reported a tick late.
    let (mut pose, mut head, mut t) = (Pose2::new(1.5, 2.0, 0.0), rest, 0.0);
    let mut held_up_for = 0.0;
    let mut commanded = Vec::new();
    for _ in 0..600 {
        nav.set_head(head);
        let out = nav.tick(pose, t);
        if out.state == NavState::Arrived {
            break;
        }
        if out.state == NavState::Driving {
            assert_eq!(out.head_tilt_down_rad, rest, "the head rests while driving");
        }
        if commanded.last() != Some(&out.head_tilt_down_rad) {
            commanded.push(out.head_tilt_down_rad);
        }
        if (head - up).abs() <= cfg.tilt_tolerance_deg.to_radians() {
            held_up_for += DT;
        }
        head += (out.head_tilt_down_rad - head).clamp(-DT, DT);
        let (v, w) = out.cmd;
        pose = Pose2::new(pose.x + v * DT * pose.yaw.cos(), pose.y + v * DT * pose.yaw.sin(), pose.yaw + w * DT);
        t += DT;
    }
    assert_eq!(nav.state(), NavState::Arrived, "after {t} s");
    assert_eq!(commanded, vec![rest, up], "straight first (the head is there), then up");
    assert!(held_up_for >= cfg.heading_hold_s - 1e-9, "held up for {held_up_for} s");
    // A head that never gets there: the view times out like a heading.
    let mut stuck = Navigator::new(&cfg);
    stuck.set_map(&grid, 1);
    stuck.set_goal(Goal { seq: 2, position: [2.0, 2.0], headings: vec![0.0], tilts: vec![up], approach: false });
    stuck.set_head(rest);
    let mut t = 0.0;
    while stuck.tick(Pose2::new(2.0, 2.0, 0.0), t).state != NavState::Arrived && t < 30.0 {
        t += DT;
    }
    assert!((cfg.heading_timeout_s..cfg.heading_timeout_s + 1.0).contains(&t), "{t} s");
}
