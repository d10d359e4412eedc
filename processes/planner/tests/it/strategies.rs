//! The strategies on scripted viewpoint streams: a small generator that removes viewpoints
//! when they are reached and raises the completion flags, and a navigator that arrives one tick
//! after it is given a target.

use vantage_geometry::Pose2;
use vantage_grid::{Grid, GridGeometry, occupancy};
use vantage_planner::{
    Candidate, CostModel, EuclideanCost, GridCost, MissionPhase, NavOutcome, NavReport, PathCostConfig, Planner,
    PlannerConfig, PlannerInput, PlannerOutput, SetStatus, Strategy, Termination, Trigger, ViewpointKind,
};

fn vp(id: u32, kind: ViewpointKind, x: f64, y: f64) -> Candidate {
    Candidate { id, kind, position: [x, y], headings_rad: vec![0.5], tilts_down_rad: vec![0.3], object_ids: Vec::new() }
}

/// A scripted viewpoint generator.
struct Script {
    /// The exploration viewpoints, offered one at a time (V_e is a single viewpoint).
    frontiers: Vec<Candidate>,
    coverage: Vec<Candidate>,
    verification: Vec<Candidate>,
    version: u64,
}

impl Script {
    fn new(frontiers: Vec<Candidate>, coverage: Vec<Candidate>, verification: Vec<Candidate>) -> Script {
        Script { frontiers, coverage, verification, version: 1 }
    }

    fn candidates(&self) -> Vec<Candidate> {
        self.frontiers.iter().take(1).chain(&self.coverage).chain(&self.verification).cloned().collect()
    }

    fn status(&self) -> SetStatus {
        let explored = self.frontiers.is_empty();
        SetStatus {
            generated: true,
            exploration_complete: explored,
            coverage_complete: explored && self.coverage.is_empty(),
            verification_complete: explored && self.verification.is_empty(),
        }
    }

    /// The robot reached `c`: the generator drops it.
    fn reached(&mut self, c: &Candidate) {
        for set in [&mut self.frontiers, &mut self.coverage, &mut self.verification] {
            if let Some(k) = set.iter().position(|v| v.id == c.id) {
                set.remove(k);
                self.version += 1;
            }
        }
    }
}

/// Which outcome the scripted navigator reports for a target.
type NavRule = dyn Fn(&Candidate) -> NavOutcome;

struct Run {
    outputs: Vec<PlannerOutput>,
    /// The status the planner saw at each tick.
    statuses: Vec<SetStatus>,
}

/// Runs a mission for at most `max_ticks` ticks of 1 s.
fn run(config: &PlannerConfig, script: &mut Script, cost: &dyn CostModel, nav_rule: &NavRule, max_ticks: usize) -> Run {
    let mut planner = Planner::new(config);
    let mut robot = Pose2::new(0.0, 0.0, 0.0);
    let mut nav: Option<NavReport> = None;
    let mut run = Run { outputs: Vec::new(), statuses: Vec::new() };
    for tick in 0..max_ticks {
        let candidates = script.candidates();
        let status = script.status();
        let input = PlannerInput {
            time_s: tick as f64,
            robot,
            candidates: &candidates,
            sets_version: script.version,
            status,
            nav,
            cost,
        };
        let out = planner.update(&input);
        run.statuses.push(status);
        // The navigator: one tick later it has arrived (or given up).
        nav = out.target.as_ref().map(|t| {
            let outcome = nav_rule(&t.candidate);
            if outcome == NavOutcome::Arrived {
                robot = Pose2::new(t.candidate.position[0], t.candidate.position[1], 0.0);
                script.reached(&t.candidate);
            }
            NavReport { target_seq: t.seq, outcome }
        });
        let done = out.done;
        run.outputs.push(out);
        if done {
            break;
        }
    }
    run
}

/// One planner tick over straight-line costs, without a navigator report.
fn update_at(
    planner: &mut Planner,
    time_s: f64,
    robot: Pose2,
    candidates: &[Candidate],
    version: u64,
    status: SetStatus,
) -> PlannerOutput {
    planner.update(&PlannerInput {
        time_s,
        robot,
        candidates,
        sets_version: version,
        status,
        nav: None,
        cost: &EuclideanCost,
    })
}

fn always_arrive(_: &Candidate) -> NavOutcome {
    NavOutcome::Arrived
}

fn config(strategy: Strategy) -> PlannerConfig {
    PlannerConfig { strategy, ..PlannerConfig::default() }
}

/// With an abandonment cost of 10 m (off by default).
fn holding(strategy: Strategy) -> PlannerConfig {
    PlannerConfig { abandon_cost_m: 10.0, ..config(strategy) }
}

/// Three frontiers in a row, coverage viewpoints near the start, verification viewpoints in
/// between.
fn scenario() -> Script {
    Script::new(
        vec![
            vp(1, ViewpointKind::Exploration, 10.0, 0.0),
            vp(2, ViewpointKind::Exploration, 20.0, 0.0),
            vp(3, ViewpointKind::Exploration, 30.0, 0.0),
        ],
        vec![
            vp(10, ViewpointKind::Coverage, 1.0, 1.0),
            vp(11, ViewpointKind::Coverage, 12.0, 1.0),
            vp(12, ViewpointKind::Coverage, 25.0, -1.0),
        ],
        vec![vp(20, ViewpointKind::Verification, 5.0, 0.5), vp(21, ViewpointKind::Verification, 22.0, 0.5)],
    )
}

fn target_kinds(run: &Run) -> Vec<ViewpointKind> {
    let mut kinds = Vec::new();
    let mut last_seq = 0;
    for out in &run.outputs {
        if let Some(t) = &out.target
            && t.seq != last_seq
        {
            last_seq = t.seq;
            kinds.push(t.candidate.kind);
        }
    }
    kinds
}

#[test]
fn seq_explores_then_covers_then_verifies() {
    let mut script = scenario();
    let run = run(&config(Strategy::Seq), &mut script, &EuclideanCost, &always_arrive, 100);
    for (out, status) in run.outputs.iter().zip(&run.statuses) {
        if let Some(t) = &out.target {
            if !status.exploration_complete {
                assert_eq!(t.candidate.kind, ViewpointKind::Exploration, "coverage or verification before exploration");
                assert_eq!(out.phase, MissionPhase::Exploring);
                assert!(out.tour.iter().all(|c| c.kind == ViewpointKind::Exploration));
            } else if !status.coverage_complete {
                assert_eq!(t.candidate.kind, ViewpointKind::Coverage);
                assert_eq!(out.phase, MissionPhase::Covering);
            } else {
                assert_eq!(t.candidate.kind, ViewpointKind::Verification);
                assert_eq!(out.phase, MissionPhase::Verifying);
            }
        }
    }
    use ViewpointKind::*;
    assert_eq!(
        target_kinds(&run),
        vec![Exploration, Exploration, Exploration, Coverage, Coverage, Coverage, Verification, Verification]
    );
    let last = run.outputs.last().expect("ran");
    assert!(last.done && last.completed);
    assert_eq!((last.phase, last.termination), (MissionPhase::Done, Termination::Completed));
    assert_eq!(last.counters.n_reached, [3, 3, 2]);
    assert_eq!(last.counters.n_dropped, 0);
}

#[test]
fn int_mixes_kinds_in_one_tour_from_the_robot() {
    let mut script = scenario();
    let run = run(&config(Strategy::Int), &mut script, &EuclideanCost, &always_arrive, 100);
    let first = &run.outputs[0];
    assert_eq!(first.phase, MissionPhase::Integrated);
    // The first tour holds all three kinds and starts with the viewpoint next to the robot.
    for &kind in ViewpointKind::ALL {
        assert!(first.tour.iter().any(|c| c.kind == kind), "{kind:?} missing from the tour");
    }
    assert_eq!(first.target.as_ref().map(|t| t.candidate.id), Some(10));
    assert_eq!(first.replanned, Some(Trigger::SetChanged));
    // Coverage and verification happen while exploration is still going on.
    let mixed = run.outputs.iter().zip(&run.statuses).any(|(out, status)| {
        !status.exploration_complete
            && out.target.as_ref().is_some_and(|t| t.candidate.kind != ViewpointKind::Exploration)
    });
    assert!(mixed);
    let kinds = target_kinds(&run);
    assert_eq!(kinds.len(), 8);
    assert_ne!(kinds[..3], [ViewpointKind::Exploration; 3]);
    let last = run.outputs.last().expect("ran");
    assert!(last.completed && last.termination == Termination::Completed);
    assert_eq!(last.counters.n_reached, [3, 3, 2]);
    assert!(last.counters.n_replans_by_trigger[Trigger::TargetReached.index()] >= 7);
    // Over the same viewpoints the integrated tour travels less than the sequential one.
    let seq_run = self::run(&config(Strategy::Seq), &mut scenario(), &EuclideanCost, &always_arrive, 100);
    assert!(travelled(&run) < travelled(&seq_run), "{} vs {}", travelled(&run), travelled(&seq_run));
}

/// The straight-line distance through the reached targets, from the origin.
fn travelled(run: &Run) -> f64 {
    let mut at = [0.0, 0.0];
    let mut total = 0.0;
    let mut last_seq = 0;
    for out in &run.outputs {
        if let Some(t) = &out.target
            && t.seq != last_seq
        {
            last_seq = t.seq;
            total += (t.candidate.position[0] - at[0]).hypot(t.candidate.position[1] - at[1]);
            at = t.candidate.position;
        }
    }
    total
}

#[test]
fn geo_strategies_never_target_verification_viewpoints() {
    for strategy in [Strategy::IntGeo, Strategy::SeqGeo] {
        let mut script = scenario();
        let run = run(&config(strategy), &mut script, &EuclideanCost, &always_arrive, 100);
        for out in &run.outputs {
            assert!(out.tour.iter().all(|c| c.kind != ViewpointKind::Verification), "{strategy}");
            assert!(out.target.as_ref().is_none_or(|t| t.candidate.kind != ViewpointKind::Verification), "{strategy}");
        }
        let last = run.outputs.last().expect("ran");
        // Complete although the verification viewpoints were never visited.
        assert!(last.completed, "{strategy}");
        assert!(!script.status().verification_complete);
        assert_eq!(last.counters.n_reached, [3, 3, 0], "{strategy}");
        let phases: Vec<MissionPhase> = run.outputs.iter().map(|o| o.phase).collect();
        if strategy == Strategy::SeqGeo {
            assert!(phases.contains(&MissionPhase::Exploring) && phases.contains(&MissionPhase::Covering));
            assert!(!phases.contains(&MissionPhase::Verifying));
        } else {
            assert!(phases[..phases.len() - 1].iter().all(|p| *p == MissionPhase::Integrated));
        }
    }
}

#[test]
fn a_dropped_target_is_never_picked_again() {
    // Coverage viewpoint 11 cannot be reached; the generator keeps offering it and re-creates it
    // nearby under a new id.
    let mut script = scenario();
    script.coverage.push(vp(13, ViewpointKind::Coverage, 12.1, 1.1));
    let nav_rule = |c: &Candidate| if c.id == 11 || c.id == 13 { NavOutcome::Unreachable } else { NavOutcome::Arrived };
    let run = run(&config(Strategy::Int), &mut script, &EuclideanCost, &nav_rule, 60);
    let targeted: Vec<u32> = run.outputs.iter().filter_map(|o| o.target.as_ref().map(|t| t.candidate.id)).collect();
    let n_11 = run.outputs.iter().filter(|o| o.target.as_ref().is_some_and(|t| t.candidate.id == 11)).count();
    assert_eq!(n_11, 1, "targeted again after the drop: {targeted:?}");
    assert!(!targeted.contains(&13), "a viewpoint at the dropped spot was picked: {targeted:?}");
    assert!(run.outputs.iter().any(|o| o.replanned == Some(Trigger::TargetDropped)));
    let last = run.outputs.last().expect("ran");
    assert_eq!(last.counters.n_dropped, 1);
    // Coverage can never complete: once nothing else is left the mission ends without a goal.
    assert!(last.done && !last.completed);
    assert_eq!(last.termination, Termination::NoReachableGoal);
    assert_eq!(last.counters.n_reached, [3, 2, 2]);
}

#[test]
fn the_time_limit_ends_the_mission_unfinished() {
    let mut script = scenario();
    let config = PlannerConfig { time_limit_s: 4.0, ..config(Strategy::Seq) };
    let run = run(&config, &mut script, &EuclideanCost, &always_arrive, 100);
    assert_eq!(run.outputs.len(), 5);
    let last = run.outputs.last().expect("ran");
    assert!(last.done && !last.completed);
    assert_eq!((last.phase, last.termination), (MissionPhase::Done, Termination::TimeLimit));
    assert!(last.target.is_none() && last.tour.is_empty());
}

#[test]
fn nothing_happens_before_the_generator_has_published() {
    let mut planner = Planner::new(&config(Strategy::Int));
    let input = PlannerInput {
        time_s: 100.0,
        robot: Pose2::default(),
        candidates: &[],
        sets_version: 0,
        status: SetStatus::default(),
        nav: None,
        cost: &EuclideanCost,
    };
    for _ in 0..3 {
        let out = planner.update(&input);
        assert_eq!(out.phase, MissionPhase::Starting);
        assert!(!out.done && out.target.is_none() && out.replanned.is_none());
    }
}

#[test]
fn the_target_seq_changes_only_with_the_target_and_stale_reports_are_ignored() {
    // Without commitment, as in the paper: every set change re-solves the whole tour.
    let mut planner = Planner::new(&PlannerConfig { commit_to_target: false, ..config(Strategy::Int) });
    let status = SetStatus { generated: true, ..SetStatus::default() };
    let robot = Pose2::default();
    let mut c = vec![vp(1, ViewpointKind::Exploration, 5.0, 0.0), vp(2, ViewpointKind::Coverage, 9.0, 0.0)];
    let step = |planner: &mut Planner, c: &[Candidate], version: u64, time_s: f64, nav: Option<NavReport>| {
        planner.update(&PlannerInput {
            time_s,
            robot,
            candidates: c,
            sets_version: version,
            status,
            nav,
            cost: &EuclideanCost,
        })
    };
    let out = step(&mut planner, &c, 1, 0.0, None);
    let seq = out.target.as_ref().map(|t| t.seq).expect("a target");
    // V_e moves a little under a new id: the same target, the same seq, the new position.
    c[0] = vp(3, ViewpointKind::Exploration, 5.1, 0.1);
    let out = step(&mut planner, &c, 2, 1.0, None);
    let t = out.target.expect("a target");
    assert_eq!((t.seq, t.candidate.id, out.replanned), (seq, 3, Some(Trigger::SetChanged)));
    // Nothing changed: no re-solve.
    assert_eq!(step(&mut planner, &c, 2, 2.0, None).replanned, None);
    // A report on an older target is ignored.
    let stale = Some(NavReport { target_seq: seq - 1, outcome: NavOutcome::Arrived });
    let out = step(&mut planner, &c, 2, 3.0, stale);
    assert_eq!((out.replanned, out.counters.n_reached), (None, [0, 0, 0]));
    // A new, nearer viewpoint becomes the target under a new seq.
    c.push(vp(4, ViewpointKind::Verification, 1.0, 0.0));
    let out = step(&mut planner, &c, 3, 4.0, None);
    let t = out.target.expect("a target");
    assert_eq!((t.seq, t.candidate.id), (seq + 1, 4));
    // Arrival: a new target, even though the generator has not removed the reached one yet.
    let arrived = Some(NavReport { target_seq: seq + 1, outcome: NavOutcome::Arrived });
    let out = step(&mut planner, &c, 3, 5.0, arrived);
    let t = out.target.expect("a target");
    assert_eq!((t.seq, t.candidate.id, out.replanned), (seq + 2, 3, Some(Trigger::TargetReached)));
    assert_eq!(out.counters.n_reached, [0, 0, 1]);
    // The same report again changes nothing.
    let out = step(&mut planner, &c, 3, 6.0, arrived);
    assert_eq!((out.replanned, out.counters.n_reached), (None, [0, 0, 1]));
}

#[test]
fn a_viewpoint_the_generator_keeps_recreating_is_visited_at_most_revisit_limit_times() {
    let mut planner = Planner::new(&PlannerConfig { revisit_limit: 2, ..config(Strategy::Int) });
    let status = SetStatus { generated: true, ..SetStatus::default() };
    let mut reached = 0;
    let mut nav = None;
    for tick in 0..20u32 {
        // The same spot under a new id at every tick.
        let c = vec![vp(100 + tick, ViewpointKind::Exploration, 2.0, 0.0)];
        let out = planner.update(&PlannerInput {
            time_s: f64::from(tick),
            robot: Pose2::new(2.0, 0.0, 0.0),
            candidates: &c,
            sets_version: u64::from(tick),
            status,
            nav,
            cost: &EuclideanCost,
        });
        reached = out.counters.n_reached[0];
        nav = out.target.map(|t| NavReport { target_seq: t.seq, outcome: NavOutcome::Arrived });
        if out.done {
            assert_eq!(out.termination, Termination::NoReachableGoal);
            break;
        }
    }
    assert_eq!(reached, 2);
}

/// A 10 m x 6 m room at 0.05 m with a 0.1 m wall at x = 5 m from the floor to y = 5 m, and a
/// closed 2 m box around (8.5, 1.5), through the occupancy pipeline (inflated by the radius).
fn walled_room() -> GridCost {
    let g = GridGeometry::new(0.05, [0.0, 0.0], 200, 120);
    let mut grid = Grid::new(g, occupancy::FREE);
    for r in 0..100 {
        for c in 99..101 {
            grid.cells[g.index(c, r)] = occupancy::OCCUPIED;
        }
    }
    for r in 10..50 {
        for c in 150..190 {
            if !(12..48).contains(&r) || !(152..188).contains(&c) {
                grid.cells[g.index(c, r)] = occupancy::OCCUPIED;
            }
        }
    }
    GridCost::from_occupancy(&grid, &PathCostConfig::default())
}

#[test]
fn path_costs_pick_the_viewpoint_nearer_by_path_and_skip_unreachable_ones() {
    let cost = walled_room();
    let points = [[4.0, 1.0], [6.0, 1.0], [2.0, 1.0], [8.5, 1.5]];
    let m = cost.distance_matrix(&points);
    assert!(m.get(0, 1) > 8.0, "around the wall: {}", m.get(0, 1));
    assert!((m.get(0, 2) - 2.0).abs() < 0.1);
    assert!(m.get(0, 3).is_infinite());
    // Through the wall (2 m) is nearer than back (2 m + a little), but the path is 9 m.
    let c = vec![
        vp(1, ViewpointKind::Coverage, 6.0, 1.0),
        vp(2, ViewpointKind::Coverage, 1.9, 1.0),
        vp(3, ViewpointKind::Coverage, 8.5, 1.5),
    ];
    let mut planner = Planner::new(&config(Strategy::Int));
    let status = SetStatus { generated: true, exploration_complete: true, ..SetStatus::default() };
    let out = planner.update(&PlannerInput {
        time_s: 0.0,
        robot: Pose2::new(4.0, 1.0, 0.0),
        candidates: &c,
        sets_version: 1,
        status,
        nav: None,
        cost: &cost,
    });
    assert_eq!(out.target.map(|t| t.candidate.id), Some(2));
    // The enclosed viewpoint is left out of the tour, not dropped.
    assert_eq!(out.tour.iter().map(|c| c.id).collect::<Vec<_>>(), vec![2, 1]);
    assert_eq!(out.counters.n_dropped, 0);
    assert!(out.tour_length_m > 2.1 + 8.0);
}

#[test]
fn a_set_change_keeps_the_committed_target_and_reorders_the_rest() {
    let mut planner = Planner::new(&config(Strategy::Int));
    let status = SetStatus { generated: true, ..SetStatus::default() };
    let mut c = vec![vp(1, ViewpointKind::Exploration, 5.0, 0.0), vp(2, ViewpointKind::Coverage, 9.0, 0.0)];
    let mut step = |c: &[Candidate], version: u64, time_s: f64| {
        update_at(&mut planner, time_s, Pose2::default(), c, version, status)
    };
    let first = step(&c, 1, 0.0).target.expect("a target");
    assert_eq!(first.candidate.id, 1);
    // A nearer viewpoint appears: the robot keeps going to its target; the newcomer joins the tour.
    c.push(vp(4, ViewpointKind::Verification, 1.0, 0.0));
    let out = step(&c, 2, 1.0);
    let t = out.target.expect("a target");
    assert_eq!((t.seq, t.candidate.id, out.replanned), (first.seq, 1, Some(Trigger::SetChanged)));
    assert_eq!(out.tour.len(), 3);
    assert_eq!(out.tour[0].id, 1);
    // The target leaves the set: the tour is re-solved from the robot.
    c.remove(0);
    let t = step(&c, 3, 2.0).target.expect("a target");
    assert_eq!((t.seq, t.candidate.id), (first.seq + 1, 4));
}

#[test]
fn the_target_takes_the_generators_fewer_headings_without_a_replan() {
    let mut planner = Planner::new(&config(Strategy::Int));
    let status = SetStatus { generated: true, ..SetStatus::default() };
    let mut c = vec![vp(2, ViewpointKind::Coverage, 3.0, 0.0), vp(3, ViewpointKind::Coverage, 9.0, 0.0)];
    c[0].headings_rad = vec![0.5, 2.0, -1.0];
    let first = update_at(&mut planner, 0.0, Pose2::default(), &c, 1, status).target.expect("a target");
    assert_eq!((first.candidate.id, first.candidate.headings_rad.len()), (2, 3));
    // The camera saw two headings' targets on the way: same version, same target, one heading.
    c[0].headings_rad = vec![2.0];
    let out = update_at(&mut planner, 1.0, Pose2::default(), &c, 1, status);
    let t = out.target.expect("a target");
    assert_eq!((t.seq, t.candidate.id, out.replanned), (first.seq, 2, None));
    assert_eq!(t.candidate.headings_rad, vec![2.0]);
}

#[test]
fn with_nothing_reachable_the_nearest_viewpoint_goes_to_the_navigator_which_settles_it() {
    // Only the enclosed box's viewpoints are left: the travel costs cannot reach either, so the
    // planner hands the nearer one to the navigator; reported unreachable, it is dropped and the
    // other one follows, and then nothing is left.
    let cost = walled_room();
    let mut script = Script::new(
        Vec::new(),
        vec![vp(1, ViewpointKind::Coverage, 8.5, 1.5), vp(2, ViewpointKind::Coverage, 8.0, 1.0)],
        Vec::new(),
    );
    let unreachable = |_: &Candidate| NavOutcome::Unreachable;
    let run = run(&config(Strategy::Int), &mut script, &cost, &unreachable, 20);
    let mut targets: Vec<u32> = run.outputs.iter().filter_map(|o| o.target.as_ref().map(|t| t.candidate.id)).collect();
    targets.dedup();
    assert_eq!(targets, vec![2, 1]);
    let last = run.outputs.last().expect("outputs");
    assert_eq!(last.counters.n_dropped, 2);
    assert!(last.done && !last.completed && last.termination == Termination::NoReachableGoal, "{last:?}");
}

#[test]
fn a_target_that_leaves_the_sets_near_the_robot_counts_as_reached() {
    let mut planner = Planner::new(&config(Strategy::Int));
    let status = SetStatus { generated: true, ..SetStatus::default() };
    let mut step = |c: &[Candidate], version: u64, robot: Pose2| {
        update_at(&mut planner, version as f64, robot, c, version, status)
    };
    let c = vec![vp(1, ViewpointKind::Exploration, 5.0, 0.0), vp(2, ViewpointKind::Verification, 9.0, 0.0)];
    let first = step(&c, 1, Pose2::default()).target.expect("a target");
    assert_eq!(first.candidate.id, 1);
    // The frontier goes while the robot is 0.6 m from it: reached, before the navigator said so.
    let out = step(&c[1..], 2, Pose2::new(4.4, 0.0, 0.0));
    assert_eq!(out.counters.n_reached, [1, 0, 0]);
    let second = out.target.expect("the next target");
    assert_eq!((second.candidate.id, second.seq), (2, first.seq + 1));
    assert_eq!(out.counters.n_left, [0, 0, 0]);
    // The object gets verified from 3 m away: the viewpoint goes, but it was not reached; it
    // counts as left on the way.
    let out = step(&[], 3, Pose2::new(6.0, 0.0, 0.0));
    assert_eq!(out.counters.n_reached, [1, 0, 0]);
    assert_eq!(out.counters.n_left, [0, 0, 1]);
    // A frontier that moves on (a new one far from the old) leaves the old one behind.
    let out = step(&[vp(3, ViewpointKind::Exploration, 12.0, 0.0)], 4, Pose2::new(6.0, 0.0, 0.0));
    assert_eq!(out.target.expect("a target").candidate.id, 3);
    let out = step(&[vp(4, ViewpointKind::Exploration, 15.0, 0.0)], 5, Pose2::new(7.0, 0.0, 0.0));
    assert_eq!(out.target.expect("a target").candidate.id, 4);
    assert_eq!((out.counters.n_reached, out.counters.n_left), ([1, 0, 0], [1, 0, 1]));
}

#[test]
fn a_moment_of_exploration_complete_changes_nothing_and_a_reopened_frontier_is_explored_again() {
    let mut planner = Planner::new(&config(Strategy::Seq));
    let cover = vp(10, ViewpointKind::Coverage, 3.0, 0.0);
    let frontier = vp(1, ViewpointKind::Exploration, -4.0, 0.0);
    let explored = SetStatus { generated: true, exploration_complete: true, ..SetStatus::default() };
    let reopened = SetStatus { exploration_complete: false, ..explored };
    let mut step = |c: &[Candidate], version: u64, status: SetStatus| {
        update_at(&mut planner, version as f64, Pose2::default(), c, version, status)
    };
    // A moment of "exploration complete" does not end the exploring phase...
    let out = step(&[frontier.clone(), cover.clone()], 1, explored);
    assert_eq!(out.phase, MissionPhase::Exploring);
    let out = step(&[frontier.clone(), cover.clone()], 2, reopened);
    assert_eq!((out.phase, out.target.map(|t| t.candidate.id)), (MissionPhase::Exploring, Some(1)));
    // ...once it has held for phase_settle_s (5 s), covering begins...
    for version in 3..9 {
        step(std::slice::from_ref(&cover), version, explored);
    }
    let out = step(std::slice::from_ref(&cover), 9, explored);
    assert_eq!((out.phase, out.target.map(|t| t.candidate.id)), (MissionPhase::Covering, Some(10)));
    // ...and a frontier that opens again is explored again.
    let out = step(&[frontier, cover], 10, reopened);
    assert_eq!((out.phase, out.target.map(|t| t.candidate.id)), (MissionPhase::Exploring, Some(1)));
}

#[test]
fn the_oracle_covers_and_verifies_in_one_tour_and_never_explores() {
    // The known map: no frontiers, so coverage and verification are complete once emptied.
    let base = scenario();
    let mut script = Script::new(Vec::new(), base.coverage.clone(), base.verification.clone());
    let run = run(&config(Strategy::Oracle), &mut script, &EuclideanCost, &always_arrive, 100);
    let first = &run.outputs[0];
    assert_eq!(first.phase, MissionPhase::Integrated);
    assert!(first.tour.iter().any(|c| c.kind == ViewpointKind::Coverage));
    assert!(first.tour.iter().any(|c| c.kind == ViewpointKind::Verification));
    assert_eq!(first.tour.len(), 5, "one tour over V_c and V_v");
    let last = run.outputs.last().expect("ran");
    assert!(last.completed && last.termination == Termination::Completed);
    assert_eq!(last.counters.n_reached, [0, 3, 2]);
    // Over the same coverage and verification viewpoints it travels less than int, which also
    // has to explore.
    let int_run = self::run(&config(Strategy::Int), &mut scenario(), &EuclideanCost, &always_arrive, 100);
    assert!(travelled(&run) < travelled(&int_run), "{} vs {}", travelled(&run), travelled(&int_run));

    // A frontier the generator reports anyway is never a target, and the mission does not wait
    // for exploration to complete.
    let mut planner = Planner::new(&config(Strategy::Oracle));
    let stray = vec![vp(1, ViewpointKind::Exploration, 0.5, 0.0), vp(10, ViewpointKind::Coverage, 5.0, 0.0)];
    let status = SetStatus { generated: true, ..SetStatus::default() };
    let robot = Pose2::new(0.0, 0.0, 0.0);
    let out = update_at(&mut planner, 0.0, robot, &stray, 1, status);
    assert_eq!(out.tour.iter().map(|c| c.id).collect::<Vec<_>>(), [10]);
    let done = SetStatus { coverage_complete: true, verification_complete: true, ..status };
    update_at(&mut planner, 1.0, robot, &stray[..1], 2, done);
    let out = update_at(&mut planner, 7.0, robot, &stray[..1], 2, done);
    assert!(out.completed, "{out:?}");
}

/// Two frontiers equally far from a robot in the middle of a corridor; the generator's V_e
/// (the nearest frontier) flips between them under new ids as frontier cells flicker, while the
/// robot creeps towards the first. Returns the exploration targets and the counts.
fn flicker_between_two_frontiers(abandon_cost_m: f64, strategy: Strategy) -> (Vec<f64>, vantage_planner::SwitchCounts) {
    let mut planner = Planner::new(&PlannerConfig { abandon_cost_m, ..config(strategy) });
    let status = SetStatus { generated: true, ..SetStatus::default() };
    let mut chosen = Vec::new();
    let mut last = None;
    for k in 0..12u32 {
        let x = if k % 2 == 0 { -13.5 } else { 13.5 };
        let offered = [vp(1 + k, ViewpointKind::Exploration, x, 0.0), vp(100, ViewpointKind::Coverage, 0.0, 3.0)];
        let robot = Pose2::new(-0.2 * f64::from(k), 0.0, 0.0);
        let out = update_at(&mut planner, f64::from(k), robot, &offered, u64::from(k) + 1, status);
        let frontier = out.tour.iter().find(|c| c.kind == ViewpointKind::Exploration).expect("a frontier");
        chosen.push(frontier.position[0]);
        last = Some(out.counters.exploration);
    }
    (chosen, last.expect("ticks"))
}

#[test]
fn without_an_abandonment_cost_two_equally_distant_frontiers_pull_the_robot_back_and_forth() {
    for strategy in [Strategy::Seq, Strategy::Int] {
        let (chosen, counts) = flicker_between_two_frontiers(0.0, strategy);
        assert!(chosen.windows(2).all(|w| w[0] != w[1]), "{strategy}: {chosen:?}");
        assert_eq!((counts.n_switches, counts.n_abandoned, counts.max_rechosen), (11, 11, 5), "{strategy}");
    }
}

#[test]
fn the_abandonment_cost_holds_the_goal_against_an_equally_distant_frontier() {
    for strategy in [Strategy::Seq, Strategy::Int] {
        let (chosen, counts) = flicker_between_two_frontiers(10.0, strategy);
        assert!(chosen.iter().all(|&x| x == -13.5), "{strategy}: {chosen:?}");
        assert_eq!(counts, vantage_planner::SwitchCounts::default(), "{strategy}");
    }
}

#[test]
fn the_goal_is_abandoned_for_a_much_nearer_frontier_or_once_its_frontier_closed() {
    let mut planner = Planner::new(&holding(Strategy::Seq));
    let status = SetStatus { generated: true, ..SetStatus::default() };
    let robot = Pose2::default();
    let far = vp(1, ViewpointKind::Exploration, 20.0, 0.0);
    let out = update_at(&mut planner, 0.0, robot, std::slice::from_ref(&far), 1, status);
    assert_eq!(out.target.expect("a target").candidate.id, 1);
    // 11 m nearer than the goal (more than abandon_cost_m, 10 m): taken.
    let near = vp(2, ViewpointKind::Exploration, -9.0, 0.0);
    let out = update_at(&mut planner, 1.0, robot, std::slice::from_ref(&near), 2, status);
    let target = out.target.expect("a target");
    assert_eq!((target.candidate.id, out.counters.exploration.n_abandoned), (2, 1));
    // A frontier the robot reached is settled: the next V_e is taken whatever its distance; the
    // first goal, back under a new id, was abandoned before, so it is re-chosen.
    let report = NavReport { target_seq: target.seq, outcome: NavOutcome::Arrived };
    let out = planner.update(&PlannerInput {
        time_s: 2.0,
        robot,
        candidates: &[vp(3, ViewpointKind::Exploration, 20.3, 0.0)],
        sets_version: 3,
        status,
        nav: Some(report),
        cost: &EuclideanCost,
    });
    assert_eq!(out.target.expect("a target").candidate.id, 3);
    assert_eq!((out.counters.exploration.n_abandoned, out.counters.exploration.max_rechosen), (1, 1));
}

/// Travel costs and frontiers over one occupancy grid.
struct OnMap(GridCost, Grid<i8>);

impl OnMap {
    /// An 8 m x 4 m map, known free up to `known_to_m` and unknown beyond.
    fn new(known_to_m: f64) -> OnMap {
        let g = GridGeometry::new(0.1, [0.0, 0.0], 80, 40);
        let mut grid = Grid::new(g, occupancy::UNKNOWN);
        for r in 0..40 {
            for c in 0..((known_to_m / 0.1).round() as usize) {
                grid.cells[g.index(c, r)] = occupancy::FREE;
            }
        }
        OnMap(GridCost::from_occupancy(&grid, &PathCostConfig::default()), grid)
    }
}

impl CostModel for OnMap {
    fn distance_matrix(&self, points: &[[f64; 2]]) -> vantage_planner::DistanceMatrix {
        self.0.distance_matrix(points)
    }

    fn frontier_near(&self, p: [f64; 2], radius_m: f64) -> bool {
        let o = PathCostConfig::default();
        vantage_planner::paths::frontier_near(&self.1, o.free_at, o.occupied_at, p, radius_m)
    }
}

#[test]
fn a_goal_whose_frontier_closed_is_not_held() {
    let (half, all) = (OnMap::new(4.0), OnMap::new(8.0));
    let mut planner = Planner::new(&holding(Strategy::Seq));
    let status = SetStatus { generated: true, ..SetStatus::default() };
    let mut step = |c: Candidate, version: u64, cost: &OnMap| {
        let out = planner.update(&PlannerInput {
            time_s: version as f64,
            robot: Pose2::new(2.0, 2.0, 0.0),
            candidates: &[c],
            sets_version: version,
            status,
            nav: None,
            cost,
        });
        out.target.expect("a target").candidate.id
    };
    // The goal at the frontier (x = 3.95 m) is held against a V_e about as far away...
    assert_eq!(step(vp(1, ViewpointKind::Exploration, 3.95, 2.0), 1, &half), 1);
    assert_eq!(step(vp(2, ViewpointKind::Exploration, 0.5, 2.0), 2, &half), 1);
    // ...until the map shows no frontier there.
    assert_eq!(step(vp(3, ViewpointKind::Exploration, 0.5, 2.0), 3, &all), 3);
}

/// Regression: a target that had left the sets and was then counted as reached near the robot
/// stayed the target, with no set change to re-solve the tour and the navigator's arrival
/// ignored as already handled: the robot stood still (1000 s on D, int, seed 1).
#[test]
fn a_target_reached_after_it_left_the_sets_is_followed_by_the_next_one_at_once() {
    let mut planner = Planner::new(&holding(Strategy::Seq));
    let status = SetStatus { generated: true, ..SetStatus::default() };
    let out = update_at(&mut planner, 0.0, Pose2::default(), &[vp(1, ViewpointKind::Exploration, 5.0, 0.0)], 1, status);
    assert_eq!(out.target.expect("a target").candidate.id, 1);
    // The generator offers a frontier about as far the other way: the goal is held...
    let other = [vp(2, ViewpointKind::Exploration, -6.0, 0.0)];
    let out = update_at(&mut planner, 1.0, Pose2::default(), &other, 2, status);
    assert_eq!(out.target.expect("a target").candidate.id, 1);
    // ...and reached with no set change since: the next target comes in the same tick.
    let out = update_at(&mut planner, 2.0, Pose2::new(4.5, 0.0, 0.0), &other, 2, status);
    assert_eq!((out.replanned, out.target.map(|t| t.candidate.id)), (Some(Trigger::TargetReached), Some(2)));
    assert_eq!(out.counters.n_reached, [1, 0, 0]);
}
