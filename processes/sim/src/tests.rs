use super::*;
use std::f64::consts::PI;

fn noiseless() -> SimConfig {
    SimConfig { odometry_noise: OdometryNoise::NONE, ..SimConfig::default() }
}

fn cmd(linear_mps: f64, angular_radps: f64) -> VelocityCmd {
    VelocityCmd { linear_mps, angular_radps, head_tilt_down_rad: None }
}

/// A wall whose near face is the line x = 1.9, from y = -2 to y = 2.
fn wall_at_x_1_9() -> Vec<Footprint> {
    vec![Footprint { center: [2.0, 0.0], half_extents: [0.1, 2.0], yaw_rad: 0.0 }]
}

fn run(sim: &mut Sim, c: VelocityCmd, n_ticks: usize) -> SimStep {
    let mut last = sim.state();
    for _ in 0..n_ticks {
        last = sim.step(c);
    }
    last
}

#[test]
fn driving_straight_two_metres_reaches_the_expected_pose() {
    let mut sim = Sim::with_obstacles(&[], Pose2::IDENTITY, &noiseless());
    // 8 ticks accelerating to 0.4 m/s (0.09 m), 92 ticks at 0.4 m/s (1.84 m), 8 ticks braking
    // (0.07 m): 2 m in all.
    run(&mut sim, cmd(0.4, 0.0), 100);
    let end = run(&mut sim, cmd(0.0, 0.0), 8);
    assert_eq!(end.tick, 108);
    assert!((end.time_s - 5.4).abs() < 1e-12);
    assert!((end.ground_truth.x - 2.0).abs() < 1e-9, "{end:?}");
    assert!(end.ground_truth.y.abs() < 1e-12 && end.ground_truth.yaw.abs() < 1e-12);
    assert_eq!(end.true_twist, Twist::default());
    assert!(end.odometry.translation_distance(&end.ground_truth) < 1e-9);
    assert_eq!(end.collisions_total, 0);
    assert!(!end.in_contact);
}

#[test]
fn turning_in_place_rotates_without_moving() {
    let start = Pose2::new(1.0, -1.0, 0.5);
    let mut sim = Sim::with_obstacles(&[], start, &noiseless());
    // 10 ticks accelerating (0.275 rad), 20 at 1 rad/s (1.0 rad), 10 braking (0.225 rad).
    run(&mut sim, cmd(0.0, 1.0), 30);
    let end = run(&mut sim, cmd(0.0, 0.0), 10);
    assert!((end.ground_truth.yaw - 2.0).abs() < 1e-9, "{end:?}");
    assert!(end.ground_truth.translation_distance(&start) < 1e-12);
    assert!((end.odometry.yaw - 2.0).abs() < 1e-9);
}

#[test]
fn commands_are_clamped_and_acceleration_limited() {
    let config = noiseless();
    let mut sim = Sim::with_obstacles(&[], Pose2::IDENTITY, &config);
    let mut prev = Twist::default();
    let commands = [cmd(3.0, 5.0), cmd(-3.0, -5.0), cmd(0.2, 0.0), cmd(f64::NAN, f64::INFINITY)];
    for c in commands {
        for _ in 0..30 {
            let s = sim.step(c);
            let t = s.true_twist;
            assert!((t.linear_mps - prev.linear_mps).abs() <= config.max_lin_acc_mps2 * 0.05 + 1e-12);
            assert!((t.angular_radps - prev.angular_radps).abs() <= config.max_ang_acc_radps2 * 0.05 + 1e-12);
            assert!(t.linear_mps.abs() <= config.max_lin_mps + 1e-12);
            assert!(t.angular_radps.abs() <= config.max_ang_radps + 1e-12);
            prev = t;
        }
        let target = if c.linear_mps.is_finite() { c.linear_mps.clamp(-0.5, 0.5) } else { 0.0 };
        assert!((prev.linear_mps - target).abs() < 1e-12, "{c:?} -> {prev:?}");
    }
    // From rest, the first tick reaches exactly one acceleration step.
    let mut fresh = Sim::with_obstacles(&[], Pose2::IDENTITY, &config);
    let first = fresh.step(cmd(0.5, 1.0));
    assert!((first.true_twist.linear_mps - 0.05).abs() < 1e-12);
    assert!((first.true_twist.angular_radps - 0.1).abs() < 1e-12);
}

#[test]
fn driving_into_a_wall_stops_at_the_wall_and_counts_one_collision() {
    let config = noiseless();
    let mut sim = Sim::with_obstacles(&wall_at_x_1_9(), Pose2::IDENTITY, &config);
    let mut n_new = 0;
    let mut max_x = f64::MIN;
    for _ in 0..300 {
        let s = sim.step(cmd(0.5, 0.0));
        n_new += usize::from(s.new_collision);
        max_x = max_x.max(s.ground_truth.x);
    }
    let s = sim.state();
    let gap = 1.9 - s.ground_truth.x;
    assert!(max_x <= 1.9 - config.robot_radius_m + 1e-4, "{max_x}");
    assert!(gap >= config.robot_radius_m - 1e-4 && gap <= config.robot_radius_m + 0.01, "{gap}");
    assert_eq!((n_new, s.collisions_total), (1, 1));
    assert!(s.in_contact);
    // Pushing against the wall does not move the robot, and the encoders see it standing.
    assert!(s.true_twist.linear_mps.abs() < 0.06, "{s:?}");
    assert!(s.odometry.x <= max_x + 1e-6);

    // Backing off ends the contact; a second push is a second collision.
    let back = run(&mut sim, cmd(-0.3, 0.0), 20);
    assert!(!back.in_contact && back.collisions_total == 1, "{back:?}");
    let again = run(&mut sim, cmd(0.5, 0.0), 60);
    assert!(again.in_contact);
    assert_eq!(again.collisions_total, 2);
}

#[test]
fn sliding_along_a_wall_counts_one_collision_and_never_enters_it() {
    let config = noiseless();
    let start = Pose2::new(1.0, -1.5, PI / 6.0);
    let mut sim = Sim::with_obstacles(&wall_at_x_1_9(), start, &config);
    let mut last = sim.state();
    for _ in 0..200 {
        last = sim.step(cmd(0.5, 0.0));
        assert!(last.ground_truth.x <= 1.9 - config.robot_radius_m + 1e-4, "{last:?}");
    }
    assert_eq!(last.collisions_total, 1);
    assert!(last.in_contact);
    // It slid north along the wall with the tangential part of its motion.
    assert!(last.ground_truth.y > 0.5, "{last:?}");
}

#[test]
fn starting_against_a_wall_is_a_contact_but_not_a_collision() {
    let start = Pose2::new(1.9 - 0.25 - 0.005, 0.0, 0.0);
    let mut sim = Sim::with_obstacles(&wall_at_x_1_9(), start, &noiseless());
    assert!(sim.state().in_contact);
    let s = sim.step(cmd(0.5, 0.0));
    assert_eq!(s.collisions_total, 0);
}

/// Drives a loop through the corners of a 10 m x 14 m rectangle at about 0.4 m/s for `n_ticks`,
/// steering on the ground truth, and returns the trajectory.
fn drive_rectangle(config: &SimConfig, n_ticks: usize) -> Vec<SimStep> {
    let corners = [[0.0, 0.0], [10.0, 0.0], [10.0, 14.0], [0.0, 14.0]];
    let mut sim = Sim::with_obstacles(&[], Pose2::new(0.0, 0.0, 0.0), config);
    let mut target = 1;
    let mut out = Vec::with_capacity(n_ticks);
    for _ in 0..n_ticks {
        let p = sim.state().ground_truth;
        let [tx, ty] = corners[target];
        if (tx - p.x).hypot(ty - p.y) < 0.2 {
            target = (target + 1) % corners.len();
        }
        let [tx, ty] = corners[target];
        let err = vantage_geometry::normalize_angle((ty - p.y).atan2(tx - p.x) - p.yaw);
        let v = if err.abs() < 0.3 { 0.4 } else { 0.0 };
        out.push(sim.step(cmd(v, 2.0 * err)));
    }
    out
}

#[test]
fn same_seed_gives_the_same_run_and_another_seed_other_odometry() {
    let config = SimConfig { seed: 11, ..SimConfig::default() };
    let a = drive_rectangle(&config, 400);
    let b = drive_rectangle(&config, 400);
    assert_eq!(a, b);
    let c = drive_rectangle(&SimConfig { seed: 12, ..config }, 400);
    let (a_end, c_end) = (a[a.len() - 1], c[c.len() - 1]);
    assert_eq!(a_end.ground_truth, c_end.ground_truth);
    assert_ne!(a_end.odometry, c_end.odometry);
}

#[test]
fn odometry_drifts_visibly_over_a_two_minute_route() {
    let n_runs = 40;
    let mut pos_errors = Vec::new();
    let mut yaw_errors = Vec::new();
    let mut distance = 0.0;
    for seed in 0..n_runs {
        let traj = drive_rectangle(&SimConfig { seed, ..SimConfig::default() }, 2400);
        let end = traj[traj.len() - 1];
        distance = traj.windows(2).map(|w| w[0].ground_truth.translation_distance(&w[1].ground_truth)).sum();
        pos_errors.push(end.odometry.translation_distance(&end.ground_truth));
        yaw_errors.push(vantage_geometry::normalize_angle(end.odometry.yaw - end.ground_truth.yaw).abs());
    }
    pos_errors.sort_by(f64::total_cmp);
    yaw_errors.sort_by(f64::total_cmp);
    let median_pos = pos_errors[pos_errors.len() / 2];
    let median_yaw_deg = yaw_errors[yaw_errors.len() / 2].to_degrees();
    println!(
        "120 s route, {distance:.1} m: position error median {median_pos:.2} m (max {:.2}), \
         heading error median {median_yaw_deg:.2} deg (max {:.2})",
        pos_errors[pos_errors.len() - 1],
        yaw_errors[yaw_errors.len() - 1].to_degrees()
    );
    assert!(distance > 40.0, "{distance}");
    assert!((0.3..=1.5).contains(&median_pos), "{median_pos}");
    assert!((0.5..=6.0).contains(&median_yaw_deg), "{median_yaw_deg}");
}

/// A 6 m x 4 m room with a table (and a cup on it) and a box on the floor.
fn room() -> Environment {
    use vantage_world::{Furniture, FurnitureKind, Object, Wall};
    Environment {
        name: "room".into(),
        width_m: 6.0,
        height_m: 4.0,
        robot_start: Pose2::new(1.0, 1.0, 0.0),
        walls: vec![Wall {
            points: vec![[0.0, 0.0], [6.0, 0.0], [6.0, 4.0], [0.0, 4.0], [0.0, 0.0]],
            thickness_m: 0.1,
            height_m: 2.5,
        }],
        furniture: vec![Furniture {
            kind: FurnitureKind::Table,
            center: [3.0, 3.0],
            size: [1.2, 0.8],
            height_m: 0.75,
            yaw_rad: 0.0,
        }],
        objects: vec![
            Object {
                class_id: 41,
                center: [3.0, 3.0],
                size: [0.1, 0.1, 0.1],
                yaw_rad: 0.0,
                on: Some(0),
                base_z_m: 0.75,
            },
            Object { class_id: 56, center: [4.0, 1.0], size: [0.4, 0.4, 0.8], yaw_rad: 0.0, on: None, base_z_m: 0.0 },
        ],
        route: vec![],
    }
}

#[test]
fn a_floor_object_of_the_environment_is_an_obstacle() {
    let env = room();
    let config = noiseless();
    let mut sim = Sim::new(&env, &config);
    assert_eq!(sim.state().ground_truth, env.robot_start);
    let end = run(&mut sim, cmd(0.5, 0.0), 200);
    // The box at x = 4 (front face at 3.8) stops the robot well before the far wall.
    assert!(end.ground_truth.x < 4.0 - 0.2 - 0.25 + 0.01, "{end:?}");
    assert!(end.ground_truth.x > 3.0, "{end:?}");
    assert_eq!(end.collisions_total, 1);
}

#[test]
fn the_room_walls_keep_the_robot_inside() {
    let mut sim = Sim::new(&room(), &noiseless());
    let mut last = sim.state();
    // Circling with a large radius presses the robot against the walls again and again.
    for _ in 0..2000 {
        last = sim.step(cmd(0.5, 0.15));
        let p = last.ground_truth;
        assert!(p.x >= 0.05 + 0.25 - 1e-4 && p.x <= 5.95 - 0.25 + 1e-4, "{p:?}");
        assert!(p.y >= 0.05 + 0.25 - 1e-4 && p.y <= 3.95 - 0.25 + 1e-4, "{p:?}");
    }
    assert!(last.collisions_total >= 1);
}

#[test]
fn wandering_through_builtin_environments_never_enters_an_obstacle() {
    for name in Environment::builtin_names() {
        let env = Environment::builtin(name).expect("built-in environment");
        let config = SimConfig { seed: 1, ..SimConfig::default() };
        let mut sim = Sim::new(&env, &config);
        let mut last = sim.state();
        // Long arcs that alternate direction sweep the robot into walls and furniture.
        for k in 0..2400u64 {
            let turn = if (k / 200) % 2 == 0 { 0.3 } else { -0.45 };
            last = sim.step(cmd(0.5, turn));
            let p = last.ground_truth;
            let clearance = env.clearance([p.x, p.y]);
            assert!(clearance >= config.robot_radius_m - 1e-3, "{name} tick {k}: {p:?} clearance {clearance}");
        }
        assert!(last.collisions_total >= 1, "{name}: {last:?}");
    }
}

#[test]
fn bad_configuration_values_are_rejected_by_key() {
    type Spoil = fn(&mut SimConfig);
    let cases: &[(&str, Spoil)] = &[
        ("tick_hz = 0", |c| c.tick_hz = 0.0),
        ("tick_hz = 5000", |c| c.tick_hz = 5000.0),
        ("max_lin_mps = -1", |c| c.max_lin_mps = -1.0),
        ("max_ang_radps = 0", |c| c.max_ang_radps = 0.0),
        ("max_lin_acc_mps2 = NaN", |c| c.max_lin_acc_mps2 = f64::NAN),
        ("max_ang_acc_radps2 = inf", |c| c.max_ang_acc_radps2 = f64::INFINITY),
        ("skin_m = -0.1", |c| c.skin_m = -0.1),
        ("contact_release_m = 0.001", |c| c.contact_release_m = 0.001),
        ("odometry_noise.dist_scale_std = -1", |c| c.odometry_noise.dist_scale_std = -1.0),
        ("odometry_noise.heading_drift_correlation_m = 0", |c| c.odometry_noise.heading_drift_correlation_m = 0.0),
    ];
    SimConfig::default().validate().expect("the defaults are valid");
    for (expected, spoil) in cases {
        let mut c = SimConfig::default();
        spoil(&mut c);
        let e = c.validate().expect_err(expected).within("sim").to_string();
        assert!(e.starts_with(&format!("sim.{expected}")), "{e} (expected sim.{expected})");
    }
}

#[test]
fn the_radius_comes_from_the_robot_description_not_the_configuration() {
    assert!(toml::from_str::<SimConfig>("robot_radius_m = 0.3").is_err());
    let mut robot = vantage_robot::RobotDescription::default();
    robot.body.radius_m = 0.3;
    let mut c = SimConfig::default();
    c.apply_robot(&robot);
    assert_eq!(c.robot_radius_m, 0.3);
}

/// Issue 18: the camera head turns at its speed towards the commanded tilt, within its range,
/// back to rest without a command; a fixed camera never moves.
#[test]
fn the_head_tilts_at_its_speed_within_its_range() {
    let cfg = noiseless();
    let head = cfg.head;
    let mut sim = Sim::with_obstacles(&[], Pose2::IDENTITY, &cfg);
    assert_eq!(sim.state().head_tilt_down_rad, head.rest_rad);
    let up = VelocityCmd { head_tilt_down_rad: Some(-2.0), ..cmd(0.0, 0.0) };
    let one = sim.step(up).head_tilt_down_rad;
    assert!((head.rest_rad - one - head.speed_radps * cfg.dt_s()).abs() < 1e-12, "{one}");
    let end = run(&mut sim, up, 100);
    assert_eq!(end.head_tilt_down_rad, head.range_rad[0], "clamped to the most upward tilt");
    let back = run(&mut sim, cmd(0.0, 0.0), 100);
    assert_eq!(back.head_tilt_down_rad, head.rest_rad);
    let nan = VelocityCmd { head_tilt_down_rad: Some(f64::NAN), ..cmd(0.0, 0.0) };
    assert_eq!(sim.step(nan).head_tilt_down_rad, head.rest_rad);
    let mut robot = RobotDescription::DEFAULT;
    robot.camera.head.enabled = false;
    let mut fixed_cfg = noiseless();
    fixed_cfg.apply_robot(&robot);
    let mut fixed = Sim::with_obstacles(&[], Pose2::IDENTITY, &fixed_cfg);
    assert_eq!(run(&mut fixed, up, 50).head_tilt_down_rad, robot.camera.tilt_down_rad());
}
