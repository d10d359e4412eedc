//! The navigator with the simulator in the loop: the simulator's body model (velocity and
//! acceleration limits, collisions counted at contact) against a ground-truth map, with the pose
//! the navigator sees two ticks old and a few centimetres off, as a SLAM estimate would be.

use vantage_geometry::{Pose2, normalize_angle};
use vantage_grid::occupancy::UNKNOWN;
use vantage_grid::occupancy::{FREE, OCCUPIED};
use vantage_grid::{Grid, GridGeometry, dijkstra, inflate, trace_line};
use vantage_navigator::{Goal, NavOutput, NavState, Navigator, NavigatorConfig};
use vantage_sim::{Sim, SimConfig, VelocityCmd};
use vantage_world::{Environment, Footprint, GroundTruthGrid};

const RESOLUTION_M: f64 = 0.05;

/// The ground-truth occupancy at 5 cm: occupied where anything stands at the LRF's height or
/// just above the floor (so the map holds everything the simulator's body can hit).
fn ground_truth_map(env: &Environment) -> Grid<i8> {
    let lrf = GroundTruthGrid::rasterize(env, RESOLUTION_M, 0.3);
    let low = GroundTruthGrid::rasterize(env, RESOLUTION_M, 0.05);
    let g = GridGeometry::new(lrf.resolution_m, lrf.origin, lrf.width, lrf.height);
    let cells = lrf.occupied.iter().zip(&low.occupied).map(|(a, b)| if *a || *b { OCCUPIED } else { FREE }).collect();
    Grid { geometry: g, cells }
}

fn clearance(footprints: &[Footprint], p: [f64; 2]) -> f64 {
    footprints.iter().map(|f| f.distance_to_point(p)).fold(f64::INFINITY, f64::min)
}

/// A slowly varying estimate error of up to 3 cm and 1 degree.
fn estimate(truth: Pose2, t: f64) -> Pose2 {
    Pose2::new(
        truth.x + 0.02 * (0.31 * t).sin() + 0.01 * (1.7 * t).cos(),
        truth.y + 0.02 * (0.23 * t).cos() - 0.01 * (1.3 * t).sin(),
        truth.yaw + 0.015 * (0.5 * t).sin(),
    )
}

#[derive(Debug)]
struct Leg {
    final_state: NavState,
    time_s: f64,
    distance_m: f64,
    collisions: u32,
    min_clearance_m: f64,
    /// Yaw (true) at every tick the navigator reported TURNING.
    turning_yaws: Vec<f64>,
    last: Option<NavOutput>,
}

/// Drives until the navigator reports a terminal state or `max_s` passes. `on_tick` may change
/// the map the navigator sees (given the true pose).
fn drive(
    sim: &mut Sim,
    nav: &mut Navigator,
    footprints: &[Footprint],
    max_s: f64,
    mut on_tick: impl FnMut(&mut Navigator, &Pose2),
) -> Leg {
    let start = sim.state();
    let mut leg = Leg {
        final_state: NavState::Idle,
        time_s: 0.0,
        distance_m: 0.0,
        collisions: 0,
        min_clearance_m: f64::INFINITY,
        turning_yaws: Vec::new(),
        last: None,
    };
    let mut seen = std::collections::VecDeque::from([start.ground_truth, start.ground_truth]);
    let mut prev = start.ground_truth;
    loop {
        let now = sim.state();
        let truth = now.ground_truth;
        on_tick(nav, &truth);
        // The navigator sees the pose of two ticks ago.
        seen.push_back(truth);
        let old = seen.pop_front().unwrap_or(truth);
        nav.set_head(now.head_tilt_down_rad);
        let out = nav.tick(estimate(old, now.time_s), now.time_s);
        if out.state == NavState::Turning {
            leg.turning_yaws.push(truth.yaw);
        }
        let done = out.state.is_final();
        leg.final_state = out.state;
        let cmd = VelocityCmd {
            linear_mps: out.cmd.0,
            angular_radps: out.cmd.1,
            head_tilt_down_rad: Some(out.head_tilt_down_rad),
        };
        leg.last = Some(out);
        if done || now.time_s - start.time_s > max_s {
            break;
        }
        let step = sim.step(cmd);
        leg.distance_m += step.ground_truth.translation_distance(&prev);
        prev = step.ground_truth;
        leg.min_clearance_m = leg.min_clearance_m.min(clearance(footprints, [prev.x, prev.y]) - 0.25);
    }
    let end = sim.state();
    leg.time_s = end.time_s - start.time_s;
    leg.collisions = end.collisions_total - start.collisions_total;
    leg
}

/// An 8 m x 5 m room with a 2 m x 1.6 m cabinet in the middle.
fn room_env(with_cabinet: bool) -> Environment {
    let mut src = String::from(
        "name = \"room\"\nwidth_m = 8.0\nheight_m = 5.0\n\n[robot_start]\nx = 1.0\ny = 2.5\nyaw_deg = 0.0\n\n\
         [[walls]]\npoints = [[0, 0], [8, 0], [8, 5], [0, 5], [0, 0]]\nthickness_m = 0.2\n",
    );
    if with_cabinet {
        src.push_str("\n[[furniture]]\nkind = \"cabinet\"\ncenter = [4.0, 2.5]\nsize = [2.0, 1.6]\nheight_m = 1.0\n");
    }
    Environment::from_toml_str(&src, "room.toml").expect("valid environment")
}

#[test]
fn reaches_a_goal_around_an_obstacle_and_turns_to_its_headings() {
    let env = room_env(true);
    let footprints = env.footprints();
    let cfg = NavigatorConfig::default();
    let mut sim = Sim::new(&env, &SimConfig::default());
    let mut nav = Navigator::new(&cfg);
    nav.set_map(&ground_truth_map(&env), 1);
    let headings = vec![std::f64::consts::FRAC_PI_2, -2.5];
    nav.set_goal(Goal { seq: 1, position: [7.0, 2.5], headings: headings.clone(), tilts: vec![], approach: false });
    let leg = drive(&mut sim, &mut nav, &footprints, 120.0, |_, _| {});
    let end = sim.state().ground_truth;
    eprintln!(
        "around the cabinet: {:.1} s, {:.2} m, min clearance {:.3} m, end {end:?}",
        leg.time_s, leg.distance_m, leg.min_clearance_m
    );
    assert_eq!(leg.final_state, NavState::Arrived);
    assert_eq!(leg.collisions, 0);
    assert!((end.x - 7.0).hypot(end.y - 2.5) <= cfg.goal_tolerance_m + 0.05, "{end:?}");
    // Around, not through: the cabinet spans y 1.7-3.3 and the straight line is y = 2.5.
    assert!(leg.distance_m > 6.5, "{}", leg.distance_m);
    let tol = cfg.heading_tolerance_deg.to_radians() + 0.02;
    for h in headings {
        let n = leg.turning_yaws.iter().filter(|y| normalize_angle(**y - h).abs() <= tol).count();
        assert!(n as f64 * 0.05 >= cfg.heading_hold_s - 0.06, "heading {h}: {n} ticks");
    }
}

#[test]
fn replans_around_an_obstacle_the_map_learns_about_on_the_way() {
    let env = room_env(true);
    let footprints = env.footprints();
    let mut sim = Sim::new(&env, &SimConfig::default());
    let mut nav = Navigator::new(&NavigatorConfig::default());
    nav.set_map(&ground_truth_map(&room_env(false)), 1);
    let full_map = ground_truth_map(&env);
    nav.set_goal(Goal { seq: 1, position: [7.0, 2.5], headings: vec![], tilts: vec![], approach: false });
    let mut first_path = None;
    let leg = drive(&mut sim, &mut nav, &footprints, 120.0, |nav, truth| {
        if first_path.is_none() {
            first_path = nav.path().map(<[[f64; 2]]>::to_vec);
        }
        // The cabinet's face is at x = 3: it is seen from 1.5 m away.
        if truth.x > 1.5 {
            nav.set_map(&full_map, 2);
        }
    });
    let last = leg.last.as_ref().expect("ticked");
    eprintln!("replanned: {:.1} s, {:.2} m, {} replans", leg.time_s, leg.distance_m, last.n_replans);
    assert_eq!(leg.final_state, NavState::Arrived);
    assert_eq!(leg.collisions, 0);
    assert!(last.n_replans >= 1);
    assert!(first_path.is_some_and(|p| p.iter().all(|q| (q[1] - 2.5).abs() < 0.05)), "the first path was straight");
}

/// A seeded generator for goals (splitmix64).
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    fn angle(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU - std::f64::consts::PI
    }
}

/// Visits `n_goals` random goals (at least `min_clearance_m` from anything, reachable for the
/// inflated robot when they are outside the inflation zone, or from a cell within the goal
/// search radius when inside) with two random headings each. Returns (time, distance,
/// collisions, replans).
fn random_goals(env_name: &str, n_goals: usize, min_clearance_m: f64, seed: u64) -> (f64, f64, u32, u32) {
    let env = Environment::builtin(env_name).expect("built in");
    let footprints = env.footprints();
    let cfg = NavigatorConfig::default();
    let map = ground_truth_map(&env);
    let g = map.geometry;
    let occupied: Vec<bool> = map.cells.iter().map(|c| *c == OCCUPIED).collect();
    let passable: Vec<bool> = inflate(&g, &occupied, cfg.inflation_radius_m()).iter().map(|b| !b).collect();
    let start = g.world_to_index([env.robot_start.x, env.robot_start.y]).expect("start inside");
    let reach = dijkstra(&g, &passable, &[start], None);
    let far: Vec<bool> = inflate(&g, &occupied, min_clearance_m).iter().map(|b| !b).collect();
    // Reachable, or near (within 0.3 m) a reachable cell.
    let near_reach = inflate(&g, &reach.iter().map(|d| d.is_finite()).collect::<Vec<_>>(), 0.3);
    let candidates: Vec<usize> = (0..g.n_cells()).filter(|i| near_reach[*i] && far[*i]).collect();
    assert!(candidates.len() > 1000);

    let mut rng = Rng(seed);
    let mut sim = Sim::new(&env, &SimConfig { seed, ..SimConfig::default() });
    let mut nav = Navigator::new(&cfg);
    nav.set_map(&map, 1);
    let (mut time_s, mut distance_m, mut collisions) = (0.0, 0.0, 0);
    for k in 0..n_goals {
        let goal = g.index_center(candidates[rng.below(candidates.len())]);
        let headings = vec![rng.angle(), rng.angle()];
        nav.set_goal(Goal { seq: k as u64 + 1, position: goal, headings, tilts: vec![], approach: false });
        let leg = drive(&mut sim, &mut nav, &footprints, 300.0, |_, _| {});
        let end = sim.state().ground_truth;
        eprintln!(
            "{env_name} goal {k} at ({:.2}, {:.2}): state {} after {:.1} s, {:.1} m, {} collisions, min clearance {:.3} m",
            goal[0], goal[1], leg.final_state, leg.time_s, leg.distance_m, leg.collisions, leg.min_clearance_m
        );
        assert_eq!(leg.final_state, NavState::Arrived, "{env_name} goal {k} {goal:?}, robot at {end:?}");
        let slack = if far_from_inflation(&passable, &g, goal) { 0.06 } else { cfg.goal_search_radius_m };
        assert!((end.x - goal[0]).hypot(end.y - goal[1]) <= cfg.goal_tolerance_m + slack);
        time_s += leg.time_s;
        distance_m += leg.distance_m;
        collisions += leg.collisions;
    }
    let n_replans = nav.tick(sim.state().ground_truth, sim.state().time_s).n_replans;
    (time_s, distance_m, collisions, n_replans)
}

fn far_from_inflation(passable: &[bool], g: &GridGeometry, p: [f64; 2]) -> bool {
    g.world_to_index(p).is_some_and(|i| passable[i])
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn visits_ten_random_goals_in_environment_a_without_collisions() {
    let (time_s, distance_m, collisions, n_replans) = random_goals("A", 10, 0.5, 1);
    eprintln!("A, 10 goals: {time_s:.1} s, {distance_m:.1} m, {collisions} collisions, {n_replans} replans");
    assert_eq!(collisions, 0);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn visits_random_goals_in_environments_b_to_d_without_collisions() {
    // Goals as close as 0.3 m to obstacles, as verification viewpoints facing objects may be:
    // inside the inflation zone, so they move to the nearest passable cell.
    for (name, seed) in [("B", 2), ("C", 3), ("D", 4)] {
        let (time_s, distance_m, collisions, n_replans) = random_goals(name, 10, 0.3, seed);
        eprintln!("{name}, 10 goals: {time_s:.1} s, {distance_m:.1} m, {collisions} collisions, {n_replans} replans");
        assert_eq!(collisions, 0, "{name}");
    }
}

/// A map that grows as a 360-degree range finder would see it (720 beams, 8 m) from the true
/// pose: cells along each beam become free, the cell it stops at occupied.
struct GrowingMap {
    truth: Grid<i8>,
    known: Grid<i8>,
    version: u64,
}

impl GrowingMap {
    fn new(truth: Grid<i8>) -> GrowingMap {
        let known = Grid::new(truth.geometry, UNKNOWN);
        GrowingMap { truth, known, version: 0 }
    }

    fn sense(&mut self, pose: &Pose2) {
        let g = self.truth.geometry;
        let from = g.world_to_cell_unchecked([pose.x, pose.y]);
        for k in 0..720 {
            let a = k as f64 * std::f64::consts::TAU / 720.0;
            let to = g.world_to_cell_unchecked([pose.x + 8.0 * a.cos(), pose.y + 8.0 * a.sin()]);
            trace_line(from, to, |c, r| {
                if !g.contains(c, r) {
                    return false;
                }
                let i = g.index(c as usize, r as usize);
                self.known.cells[i] = self.truth.cells[i];
                self.truth.cells[i] != OCCUPIED
            });
        }
        self.version += 1;
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn drives_to_goals_in_a_map_that_grows_on_the_way_in_environment_a() {
    let env = Environment::builtin("A").expect("built in");
    let footprints = env.footprints();
    let cfg = NavigatorConfig::default();
    let mut map = GrowingMap::new(ground_truth_map(&env));
    let g = map.truth.geometry;
    let mut sim = Sim::new(&env, &SimConfig { seed: 5, ..SimConfig::default() });
    let mut nav = Navigator::new(&cfg);
    let mut rng = Rng(5);
    map.sense(&sim.state().ground_truth);
    let (mut time_s, mut distance_m, mut collisions, mut n_arrived, mut n_unreachable) = (0.0, 0.0, 0, 0, 0);
    let mut n_replans = 0;
    let mut tick = 0u64;
    for k in 0..15 {
        // A goal in known free space 0.5 m from known obstacles, reachable for the inflated robot
        // through known space: what a viewpoint generator would hand over.
        let occupied: Vec<bool> = map.known.cells.iter().map(|c| *c == OCCUPIED).collect();
        let free = |i: usize| map.known.cells[i] == FREE;
        let inflated = inflate(&g, &occupied, cfg.inflation_radius_m());
        let passable: Vec<bool> = (0..g.n_cells()).map(|i| free(i) && !inflated[i]).collect();
        let here = sim.state().ground_truth;
        let start = g.world_to_index([here.x, here.y]).expect("inside");
        let reach = dijkstra(&g, &passable, &[start], None);
        let far = inflate(&g, &occupied, 0.5);
        let candidates: Vec<usize> =
            (0..g.n_cells()).filter(|i| reach[*i].is_finite() && reach[*i] > 2.0 && !far[*i]).collect();
        if candidates.is_empty() {
            break;
        }
        let goal = g.index_center(candidates[rng.below(candidates.len())]);
        nav.set_goal(Goal { seq: k + 1, position: goal, headings: vec![rng.angle()], tilts: vec![], approach: false });
        let leg = drive(&mut sim, &mut nav, &footprints, 300.0, |nav, truth| {
            if tick.is_multiple_of(10) {
                map.sense(truth);
                nav.set_map(&map.known, map.version);
            }
            tick += 1;
        });
        eprintln!(
            "growing A goal {k} at ({:.2}, {:.2}): state {} after {:.1} s, {:.1} m, {} collisions, min clearance {:.3} m",
            goal[0], goal[1], leg.final_state, leg.time_s, leg.distance_m, leg.collisions, leg.min_clearance_m
        );
        time_s += leg.time_s;
        distance_m += leg.distance_m;
        collisions += leg.collisions;
        n_arrived += usize::from(leg.final_state == NavState::Arrived);
        n_unreachable += usize::from(leg.final_state == NavState::Unreachable);
        n_replans = leg.last.as_ref().map_or(n_replans, |o| o.n_replans);
    }
    let known = map.known.cells.iter().filter(|c| **c != UNKNOWN).count() as f64 * g.resolution_m * g.resolution_m;
    eprintln!(
        "growing A: {time_s:.1} s, {distance_m:.1} m, {collisions} collisions, {n_arrived} arrived, {n_unreachable} unreachable, {n_replans} replans, {known:.0} m2 known"
    );
    assert_eq!(collisions, 0);
    assert!(n_arrived >= 13, "{n_arrived} of 15 arrived");
}
