//! The planner's state machine: which viewpoints each strategy considers, when the tour is
//! re-solved, which target the navigator gets, and when the mission ends (paper 4.3, 5.3).
//!
//! Every tick the planner process calls [`Planner::update`] with the latest viewpoint sets, the
//! robot's pose, the navigator's report and a [`CostModel`] over the current map, and publishes
//! the returned phase, tour and target. Nothing here reads a clock: time is `PlannerInput::time_s`.

use crate::paths::{CostModel, PathCostConfig};
use crate::targets::{GoalTracker, Switch, SwitchCounts};
use crate::tsp::{DistanceMatrix, place_urgent_early, solve_open};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::fmt;
use std::str::FromStr;
use vantage_geometry::{Pose2, point_distance};
pub use vantage_vocab::{MissionPhase, NavState, Termination, ViewpointKind};

/// The mission strategies of the paper's Table 3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// ST_int: one tour over V_e, V_c and V_v.
    #[default]
    Int,
    /// ST_seq: explore (V_e) until exploration is complete, then cover (V_c), then verify (V_v).
    Seq,
    /// ST_int^g: one tour over V_e and V_c; no verification.
    IntGeo,
    /// ST_seq^g: explore, then cover; no verification.
    SeqGeo,
    /// The limit: the map is known from the start (the launcher hands SLAM the ground truth's
    /// map), so there is nothing to explore; one tour over V_c and V_v, exploration viewpoints
    /// never visited and exploration never waited for.
    Oracle,
}

impl Strategy {
    pub const ALL: [Strategy; 5] = [Strategy::Int, Strategy::Seq, Strategy::IntGeo, Strategy::SeqGeo, Strategy::Oracle];

    pub fn name(self) -> &'static str {
        match self {
            Strategy::Int => "int",
            Strategy::Seq => "seq",
            Strategy::IntGeo => "int-geo",
            Strategy::SeqGeo => "seq-geo",
            Strategy::Oracle => "oracle",
        }
    }

    /// True when low-confidence objects must be verified before the mission is complete.
    pub fn verifies(self) -> bool {
        matches!(self, Strategy::Int | Strategy::Seq | Strategy::Oracle)
    }

    /// True when all kinds share one tour.
    pub fn is_integrated(self) -> bool {
        matches!(self, Strategy::Int | Strategy::IntGeo | Strategy::Oracle)
    }

    /// True when the strategy explores: every one but the oracle, whose map is known.
    pub fn explores(self) -> bool {
        self != Strategy::Oracle
    }
}

impl fmt::Display for Strategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown strategy name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown strategy `{0}` (expected int, seq, int-geo, seq-geo or oracle)")]
pub struct UnknownStrategy(pub String);

impl FromStr for Strategy {
    type Err = UnknownStrategy;

    fn from_str(s: &str) -> Result<Strategy, UnknownStrategy> {
        Strategy::ALL.into_iter().find(|st| st.name() == s).ok_or_else(|| UnknownStrategy(s.to_string()))
    }
}

/// A viewpoint offered by the generator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Stable while the viewpoint exists; new viewpoints get new ids.
    pub id: u32,
    pub kind: ViewpointKind,
    /// Map frame, metres.
    pub position: [f64; 2],
    /// The views the robot takes at the viewpoint: the headings it turns to (towards the
    /// coverage targets, or facing the objects to verify) and the camera head's tilt at each
    /// (radians below the horizontal). The navigator takes them before it reports arrival.
    pub headings_rad: Vec<f32>,
    pub tilts_down_rad: Vec<f32>,
    /// For a verification viewpoint: the objects it verifies.
    pub object_ids: Vec<u32>,
}

/// The generator's completion flags.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SetStatus {
    /// The generator has published at least once (before that nothing is known).
    pub generated: bool,
    pub exploration_complete: bool,
    pub coverage_complete: bool,
    pub verification_complete: bool,
}

impl SetStatus {
    fn kind_complete(&self, kind: ViewpointKind) -> bool {
        match kind {
            ViewpointKind::Exploration => self.exploration_complete,
            ViewpointKind::Coverage => self.coverage_complete,
            ViewpointKind::Verification => self.verification_complete,
        }
    }
}

/// What the navigator says about a target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NavOutcome {
    /// At the viewpoint (and turned to its headings).
    Arrived,
    /// No path to the viewpoint.
    Unreachable,
    /// Could not make progress.
    Stuck,
}

impl NavOutcome {
    /// From a navigator state; states that are not an outcome (idle, driving, turning) are
    /// `None`.
    pub fn from_nav_state(state: NavState) -> Option<NavOutcome> {
        match state {
            NavState::Arrived => Some(NavOutcome::Arrived),
            NavState::Unreachable => Some(NavOutcome::Unreachable),
            NavState::Stuck => Some(NavOutcome::Stuck),
            NavState::Idle | NavState::Driving | NavState::Turning => None,
        }
    }
}

/// The navigator's latest report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct NavReport {
    /// The target it is about ([`Target::seq`]).
    pub target_seq: u64,
    pub outcome: NavOutcome,
}

/// Why the tour was re-solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Trigger {
    /// The navigator arrived at the target.
    TargetReached,
    /// A viewpoint set (its version or its completion flags) changed.
    SetChanged,
    /// The navigator could not reach the target; it is blacklisted.
    TargetDropped,
    /// There was no target (nothing reachable); the planner tried again after
    /// `retry_interval_s`.
    Retry,
}

impl Trigger {
    pub const ALL: [Trigger; 4] = [Trigger::TargetReached, Trigger::SetChanged, Trigger::TargetDropped, Trigger::Retry];

    pub fn index(self) -> usize {
        match self {
            Trigger::TargetReached => 0,
            Trigger::SetChanged => 1,
            Trigger::TargetDropped => 2,
            Trigger::Retry => 3,
        }
    }
}

/// The planner's configuration. Unknown keys are errors; missing keys take these defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    pub strategy: Strategy,
    /// The mission ends (not completed, [`Termination::TimeLimit`]) at this simulated time.
    pub time_limit_s: f64,
    /// With nothing left to visit while the generator still reports work to do, the mission
    /// ends ([`Termination::NoReachableGoal`]) after this long.
    pub no_goal_grace_s: f64,
    /// Without a target, the planner re-solves at most this often even when nothing changed
    /// (the robot or the map may have moved).
    pub retry_interval_s: f64,
    /// A dropped target blacklists every viewpoint of its kind within this distance (a dropped
    /// frontier only by its id: the generator offers it again under a new id once the map grew).
    pub blacklist_radius_m: f64,
    /// After a re-solve, a first viewpoint of the same kind within this distance of the current
    /// target (or with its id) is the same target: its `seq` is kept.
    pub same_target_m: f64,
    /// A spot (kind and position within `blacklist_radius_m`) reached this many times is not
    /// offered again, so that a viewpoint the generator keeps re-creating cannot hold the robot.
    pub revisit_limit: u32,
    /// When a set changes, keep the current target (if it still exists and is reachable) and
    /// re-solve only the rest of the tour. The paper re-solves the whole tour; here that made the
    /// target flip between near-equal viewpoints every few seconds as the map grew.
    pub commit_to_target: bool,
    /// A target that leaves the viewpoint sets while the robot is within this distance of it
    /// counts as reached: the generator drops a frontier the robot came near and a verification
    /// viewpoint whose objects got verified on the way, often before the navigator arrives.
    pub reached_radius_m: f64,
    /// A generator completion flag counts (for the phases and the mission's end) once it has
    /// held this long.
    pub phase_settle_s: f64,
    /// In the integrated strategies, every metre the tour travels before it reaches the
    /// exploration viewpoint costs this much more (not in the paper, whose tour is the plain
    /// shortest one: 0). The tour cannot see the unknown space behind V_e, so without it the
    /// robot covers all it knows before it explores on, and the coverage viewpoints it visits
    /// meanwhile were chosen on a smaller map than it could have had.
    pub exploration_delay_weight: f64,
    /// An exploration viewpoint within this distance of an exploration goal's last position is
    /// that goal (see [`crate::targets`]): the generator moves a frontier's viewpoint and renews
    /// its id as the map grows.
    pub goal_match_m: f64,
    /// The cost of abandoning the exploration goal, metres (not in the paper; 0, the default,
    /// turns it off: at 10 m it stopped the back and forth on a large floor but made B's int
    /// mission 24% longer, see the README).
    /// The generator offers one V_e, the nearest frontier; when it offers another goal while the
    /// current one is neither reached nor dropped, its frontier still open on the map and its
    /// path finite, the planner keeps the current goal in the new V_e's place unless the new one
    /// is nearer by more than this. Without it, a frontier that flickered out for a moment sent
    /// the robot across a large floor and back (issue 18).
    pub abandon_cost_m: f64,
    /// How travel costs are computed from the map (used by the planner process to build its
    /// [`crate::GridCost`]).
    pub paths: PathCostConfig,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            strategy: Strategy::Int,
            time_limit_s: 3600.0,
            no_goal_grace_s: 10.0,
            retry_interval_s: 1.0,
            blacklist_radius_m: 0.3,
            same_target_m: 0.3,
            revisit_limit: 3,
            commit_to_target: true,
            reached_radius_m: 1.0,
            phase_settle_s: 5.0,
            exploration_delay_weight: 2.0,
            goal_match_m: 1.0,
            abandon_cost_m: 0.0,
            paths: PathCostConfig::default(),
        }
    }
}

impl PlannerConfig {
    /// Takes the body and the occupancy thresholds from the robot description.
    pub fn apply_robot(&mut self, robot: &vantage_robot::RobotDescription) {
        self.paths.robot_radius_m = robot.body.radius_m;
        self.paths.free_at = robot.occupancy.free_at;
        self.paths.occupied_at = robot.occupancy.occupied_at;
    }

    /// Checks every value; the error names the key as the configuration file writes it.
    pub fn validate(&self) -> Result<(), vantage_robot::ConfigError> {
        use vantage_robot::check::{non_negative, positive};
        positive("time_limit_s", self.time_limit_s)?;
        non_negative("no_goal_grace_s", self.no_goal_grace_s)?;
        positive("retry_interval_s", self.retry_interval_s)?;
        non_negative("blacklist_radius_m", self.blacklist_radius_m)?;
        non_negative("same_target_m", self.same_target_m)?;
        vantage_robot::check::at_least("revisit_limit", u64::from(self.revisit_limit), 1)?;
        non_negative("reached_radius_m", self.reached_radius_m)?;
        non_negative("phase_settle_s", self.phase_settle_s)?;
        non_negative("exploration_delay_weight", self.exploration_delay_weight)?;
        non_negative("goal_match_m", self.goal_match_m)?;
        non_negative("abandon_cost_m", self.abandon_cost_m)?;
        positive("paths.robot_radius_m", self.paths.robot_radius_m)?;
        vantage_robot::check::below(
            "paths.free_at",
            f64::from(self.paths.free_at),
            "paths.occupied_at",
            f64::from(self.paths.occupied_at),
        )?;
        positive("paths.cost_resolution_m", self.paths.cost_resolution_m)?;
        non_negative("paths.snap_radius_m", self.paths.snap_radius_m)
    }
}

/// One tick's input.
pub struct PlannerInput<'a> {
    /// Simulated time, seconds.
    pub time_s: f64,
    pub robot: Pose2,
    /// The current viewpoints of all kinds.
    pub candidates: &'a [Candidate],
    /// Grows whenever any set changes.
    pub sets_version: u64,
    pub status: SetStatus,
    /// The navigator's latest report, if any (reports on other targets are ignored).
    pub nav: Option<NavReport>,
    /// Travel costs over the current map.
    pub cost: &'a dyn CostModel,
}

impl fmt::Debug for PlannerInput<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("PlannerInput")
            .field("time_s", &self.time_s)
            .field("robot", &self.robot)
            .field("n_candidates", &self.candidates.len())
            .field("sets_version", &self.sets_version)
            .field("status", &self.status)
            .field("nav", &self.nav)
            .finish_non_exhaustive()
    }
}

/// The viewpoint the robot drives to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Target {
    /// Grows by one whenever the target changes; the navigator reports against it.
    pub seq: u64,
    pub candidate: Candidate,
}

/// Counts for the run's report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Counters {
    /// Targets reached, by [`ViewpointKind::index`].
    pub n_reached: [u32; 3],
    /// Targets dropped as unreachable or stuck.
    pub n_dropped: u32,
    /// Targets that left the sets before the robot reached them (and were not within
    /// [`PlannerConfig::reached_radius_m`]), by [`ViewpointKind::index`].
    pub n_left: [u32; 3],
    /// Tour re-solves, in total and by [`Trigger::index`].
    pub n_replans: u32,
    pub n_replans_by_trigger: [u32; 4],
    /// The exploration target's switches, abandonments and re-choices ([`crate::targets`]).
    pub exploration: SwitchCounts,
}

/// One tick's output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerOutput {
    pub phase: MissionPhase,
    /// The tour from the robot, in order (the target first).
    pub tour: Vec<Candidate>,
    /// The tour's travel cost from the robot, metres.
    pub tour_length_m: f64,
    pub target: Option<Target>,
    /// Set when the tour was re-solved at this tick.
    pub replanned: Option<Trigger>,
    pub done: bool,
    pub completed: bool,
    /// [`Termination::Running`] until `done`.
    pub termination: Termination,
    pub counters: Counters,
    /// Set when the exploration target became another goal at this tick.
    pub switch: Option<Switch>,
}

/// A spot: a kind and a position.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Spot {
    kind: ViewpointKind,
    position: [f64; 2],
    count: u32,
}

/// The strategy state machine.
#[derive(Debug, Clone)]
pub struct Planner {
    config: PlannerConfig,
    target: Option<Target>,
    tour: Vec<Candidate>,
    tour_length_m: f64,
    /// The last `seq` handed out (0: none yet).
    last_seq: u64,
    /// The last `seq` whose navigator report was acted upon, or that was counted as reached when
    /// it left the sets.
    handled_seq: u64,
    /// The set version and flags the current tour was solved for.
    planned: Option<(u64, SetStatus)>,
    last_solve_s: f64,
    /// Ids never offered again: reached or dropped.
    excluded_ids: HashSet<(ViewpointKind, u32)>,
    /// Dropped spots: never offered again.
    blacklist: Vec<Spot>,
    /// Reached spots with their visit counts.
    visits: Vec<Spot>,
    idle_since_s: Option<f64>,
    /// Since when each completion flag (exploration, coverage, verification) has been set.
    flag_since_s: [Option<f64>; 3],
    /// Why the mission ended, once it is over.
    finished: Option<Termination>,
    counters: Counters,
    goals: GoalTracker,
    /// The current exploration goal's viewpoint as the last tour had it.
    goal_viewpoint: Option<Candidate>,
}

impl Planner {
    pub fn new(config: &PlannerConfig) -> Planner {
        Planner {
            config: config.clone(),
            target: None,
            tour: Vec::new(),
            tour_length_m: 0.0,
            last_seq: 0,
            handled_seq: 0,
            planned: None,
            last_solve_s: f64::NEG_INFINITY,
            excluded_ids: HashSet::new(),
            blacklist: Vec::new(),
            visits: Vec::new(),
            idle_since_s: None,
            flag_since_s: [None; 3],
            finished: None,
            counters: Counters::default(),
            goals: GoalTracker::new(config.goal_match_m),
            goal_viewpoint: None,
        }
    }

    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The flags the phases and the completion follow: a generator flag counts once it has held
    /// for [`PlannerConfig::phase_settle_s`]. The generator can call exploration complete for a
    /// moment (no frontier reachable while the robot stands in the inflation zone, say); taken
    /// at once, that would send a sequential mission to coverage with part of the building
    /// unexplored, or end a mission early. A flag that goes off counts as off at once: a
    /// frontier that reappears is explored again.
    fn phase_status(&mut self, status: SetStatus, time_s: f64) -> SetStatus {
        let flags = [status.exploration_complete, status.coverage_complete, status.verification_complete];
        let settle = self.config.phase_settle_s;
        let mut held = [false; 3];
        for (k, on) in flags.into_iter().enumerate() {
            let since = &mut self.flag_since_s[k];
            *since = if on { Some(since.unwrap_or(time_s)) } else { None };
            held[k] = since.is_some_and(|t| time_s - t >= settle);
        }
        SetStatus {
            generated: status.generated,
            exploration_complete: held[0],
            coverage_complete: held[1],
            verification_complete: held[2],
        }
    }

    /// The mission is complete when exploration (for strategies that explore), coverage and (for
    /// strategies that verify) verification are.
    fn is_complete(&self, status: &SetStatus) -> bool {
        status.generated
            && (status.exploration_complete || !self.config.strategy.explores())
            && status.coverage_complete
            && (status.verification_complete || !self.config.strategy.verifies())
    }

    /// The phase and the kinds the tour may hold.
    fn phase_and_kinds(&self, status: &SetStatus) -> (MissionPhase, Vec<ViewpointKind>) {
        if !status.generated {
            return (MissionPhase::Starting, Vec::new());
        }
        let strategy = self.config.strategy;
        let wanted: Vec<ViewpointKind> = ViewpointKind::ALL
            .iter()
            .copied()
            .filter(|k| *k != ViewpointKind::Verification || strategy.verifies())
            .filter(|k| *k != ViewpointKind::Exploration || strategy.explores())
            .filter(|k| !status.kind_complete(*k))
            .collect();
        if strategy.is_integrated() {
            return (MissionPhase::Integrated, wanted);
        }
        match wanted.first() {
            Some(ViewpointKind::Exploration) => (MissionPhase::Exploring, vec![ViewpointKind::Exploration]),
            Some(ViewpointKind::Coverage) => (MissionPhase::Covering, vec![ViewpointKind::Coverage]),
            Some(ViewpointKind::Verification) => (MissionPhase::Verifying, vec![ViewpointKind::Verification]),
            None => (MissionPhase::Done, Vec::new()),
        }
    }

    fn blacklisted(&self, c: &Candidate) -> bool {
        let r = self.config.blacklist_radius_m;
        self.excluded_ids.contains(&(c.kind, c.id))
            || self.blacklist.iter().any(|s| s.kind == c.kind && point_distance(s.position, c.position) <= r)
            || self.visits.iter().any(|s| {
                s.kind == c.kind && s.count >= self.config.revisit_limit && point_distance(s.position, c.position) <= r
            })
    }

    fn record_visit(&mut self, c: &Candidate) {
        let r = self.config.blacklist_radius_m;
        match self.visits.iter_mut().find(|s| s.kind == c.kind && point_distance(s.position, c.position) <= r) {
            Some(s) => s.count += 1,
            None => self.visits.push(Spot { kind: c.kind, position: c.position, count: 1 }),
        }
    }

    /// Acts on the navigator's report on the current target; returns the trigger it causes.
    fn handle_report(&mut self, nav: Option<NavReport>) -> Option<Trigger> {
        let report = nav?;
        let target = self.target.as_ref()?;
        if report.target_seq != target.seq || report.target_seq <= self.handled_seq {
            return None;
        }
        self.handled_seq = report.target_seq;
        let reached = target.candidate.clone();
        self.target = None;
        self.excluded_ids.insert((reached.kind, reached.id));
        if reached.kind == ViewpointKind::Exploration {
            self.goals.settle(&reached);
        }
        match report.outcome {
            NavOutcome::Arrived => {
                self.counters.n_reached[reached.kind.index()] += 1;
                self.record_visit(&reached);
                Some(Trigger::TargetReached)
            }
            NavOutcome::Unreachable | NavOutcome::Stuck => {
                self.counters.n_dropped += 1;
                // A frontier is the generator's to offer again (under a new id) once the map
                // has grown; other viewpoints are blacklisted where they were.
                if reached.kind != ViewpointKind::Exploration {
                    self.blacklist.push(Spot { kind: reached.kind, position: reached.position, count: 0 });
                }
                Some(Trigger::TargetDropped)
            }
        }
    }

    /// Counts the target as reached when it left the sets near the robot (see
    /// [`PlannerConfig::reached_radius_m`]); returns the trigger it causes. Like an arrival, it
    /// ends the target at once: a target that left the sets before the robot came near, with no
    /// set change since, would otherwise stay the target with the navigator's arrival ignored.
    fn note_target_gone(&mut self, input: &PlannerInput<'_>) -> Option<Trigger> {
        let target = self.target.as_ref()?;
        let c = &target.candidate;
        if target.seq <= self.handled_seq
            || !input.status.generated
            || input.candidates.iter().any(|x| x.kind == c.kind && x.id == c.id)
            || point_distance([input.robot.x, input.robot.y], c.position) > self.config.reached_radius_m
        {
            return None;
        }
        self.handled_seq = target.seq;
        let reached = c.clone();
        self.target = None;
        self.excluded_ids.insert((reached.kind, reached.id));
        self.counters.n_reached[reached.kind.index()] += 1;
        self.record_visit(&reached);
        if reached.kind == ViewpointKind::Exploration {
            self.goals.settle(&reached);
        }
        Some(Trigger::TargetReached)
    }

    /// The target keeps its `seq` but takes the generator's current views: a coverage
    /// viewpoint drops the views whose targets the camera saw on the way.
    fn refresh_target(&mut self, input: &PlannerInput<'_>) {
        let Some(target) = self.target.as_mut() else { return };
        let c = &mut target.candidate;
        if let Some(now) = input.candidates.iter().find(|x| x.kind == c.kind && x.id == c.id)
            && (now.headings_rad != c.headings_rad || now.tilts_down_rad != c.tilts_down_rad)
        {
            c.headings_rad.clone_from(&now.headings_rad);
            c.tilts_down_rad.clone_from(&now.tilts_down_rad);
        }
    }

    /// The exploration goal to keep in place of the V_e the generator offers now, if any: the
    /// goal is neither reached nor dropped, the generator offers another one (not none), the map
    /// still shows a frontier at the goal, its path is finite, and the offered V_e is not nearer
    /// by more than [`PlannerConfig::abandon_cost_m`].
    fn held_goal(&self, input: &PlannerInput<'_>, kinds: &[ViewpointKind]) -> Option<Candidate> {
        let held = self.goal_viewpoint.as_ref()?;
        if self.config.abandon_cost_m <= 0.0
            || !kinds.contains(&ViewpointKind::Exploration)
            || !self.goals.is_current(held)
            || self.blacklisted(held)
        {
            return None;
        }
        let offered = input.candidates.iter().find(|c| c.kind == ViewpointKind::Exploration && !self.blacklisted(c))?;
        if offered.id == held.id
            || self.goals.is_current(offered)
            || !input.cost.frontier_near(held.position, self.config.goal_match_m)
        {
            return None;
        }
        let m = input.cost.distance_matrix(&[[input.robot.x, input.robot.y], held.position, offered.position]);
        let (to_held, to_offered) = (m.get(0, 1), m.get(0, 2));
        // An offered V_e without a path is no nearer.
        let nearer = to_offered + self.config.abandon_cost_m < to_held;
        (to_held.is_finite() && !nearer).then(|| held.clone())
    }

    /// Solves the open tour from the robot over the eligible candidates that the cost model can
    /// reach. Unreachable candidates are left out of this tour (not blacklisted: the map grows);
    /// when none is reachable, the tour is the nearest one alone (the navigator decides).
    /// With `commit`, a still eligible and reachable current target stays first and only the
    /// rest of the tour is re-solved.
    fn solve(&mut self, input: &PlannerInput<'_>, kinds: &[ViewpointKind], commit: Option<(ViewpointKind, u32)>) {
        let eligible: Vec<&Candidate> =
            input.candidates.iter().filter(|c| kinds.contains(&c.kind) && !self.blacklisted(c)).collect();
        let mut points = Vec::with_capacity(eligible.len() + 1);
        points.push([input.robot.x, input.robot.y]);
        points.extend(eligible.iter().map(|c| c.position));
        let full = input.cost.distance_matrix(&points);
        let reachable: Vec<usize> = (1..points.len()).filter(|&j| full.get(0, j).is_finite()).collect();
        if reachable.is_empty() {
            // The travel costs run on a coarser grid than the generator's and the navigator's
            // maps, so a viewpoint they can reach may have no finite cost here. Rather than stop,
            // hand the nearest one to the navigator: it reaches it, or reports it unreachable and
            // it is dropped, so every such attempt settles one viewpoint.
            let nearest = eligible.iter().min_by(|a, b| {
                let (da, db) = (point_distance(points[0], a.position), point_distance(points[0], b.position));
                da.total_cmp(&db).then(a.id.cmp(&b.id))
            });
            self.tour = nearest.map(|c| (*c).clone()).into_iter().collect();
            self.tour_length_m = self.tour.first().map_or(0.0, |c| point_distance(points[0], c.position));
            return;
        }
        let committed = commit
            .and_then(|key| reachable.iter().copied().find(|&j| (eligible[j - 1].kind, eligible[j - 1].id) == key));
        // The tour starts at the robot, or at the committed target.
        let start = committed.unwrap_or(0);
        let nodes: Vec<usize> =
            std::iter::once(start).chain(reachable.iter().copied().filter(|&j| j != start)).collect();
        let m = DistanceMatrix::from_fn(nodes.len(), |i, j| full.get(nodes[i], nodes[j]));
        let mut tour = solve_open(&m);
        if self.config.strategy.is_integrated() {
            let urgent: Vec<bool> =
                nodes.iter().map(|&j| j != 0 && eligible[j - 1].kind == ViewpointKind::Exploration).collect();
            tour.length = place_urgent_early(&m, &mut tour.order, &urgent, self.config.exploration_delay_weight);
        }
        let first_leg = if start == 0 { 0.0 } else { full.get(0, start) };
        let order = tour.order.iter().copied().filter(|&k| nodes[k] != 0);
        self.tour = order.map(|k| eligible[nodes[k] - 1].clone()).collect();
        self.tour_length_m = if self.tour.is_empty() { 0.0 } else { first_leg + tour.length };
    }

    /// Picks the tour's first viewpoint as the target, keeping the current `seq` when it is the
    /// same viewpoint and `keep` allows it.
    fn retarget(&mut self, keep: bool) {
        let Some(first) = self.tour.first() else {
            self.target = None;
            return;
        };
        let handled = self.handled_seq;
        if keep
            && let Some(current) = self.target.as_mut()
            && current.seq > handled
            && current.candidate.kind == first.kind
            && (current.candidate.id == first.id
                || point_distance(current.candidate.position, first.position) <= self.config.same_target_m)
        {
            current.candidate = first.clone();
            return;
        }
        self.last_seq += 1;
        self.target = Some(Target { seq: self.last_seq, candidate: first.clone() });
    }

    fn output(&self, phase: MissionPhase, replanned: Option<Trigger>, switch: Option<Switch>) -> PlannerOutput {
        match self.finished {
            Some(reason) => PlannerOutput {
                phase: MissionPhase::Done,
                tour: Vec::new(),
                tour_length_m: 0.0,
                target: None,
                replanned,
                done: true,
                completed: reason == Termination::Completed,
                termination: reason,
                counters: self.counters,
                switch,
            },
            None => PlannerOutput {
                phase,
                tour: self.tour.clone(),
                tour_length_m: self.tour_length_m,
                target: self.target.clone(),
                replanned,
                done: false,
                completed: false,
                termination: Termination::Running,
                counters: self.counters,
                switch,
            },
        }
    }

    fn finish(&mut self, reason: Termination) {
        self.finished = Some(reason);
        self.target = None;
        self.tour.clear();
        self.tour_length_m = 0.0;
    }

    /// One tick: act on the navigator's report, check completion and the time limit, re-solve
    /// the tour when the target was reached or dropped or a set changed, and pick the target.
    pub fn update(&mut self, input: &PlannerInput<'_>) -> PlannerOutput {
        if self.finished.is_some() {
            return self.output(MissionPhase::Done, None, None);
        }
        let report_trigger = self.handle_report(input.nav).or_else(|| self.note_target_gone(input));
        self.refresh_target(input);
        let status = self.phase_status(input.status, input.time_s);
        if self.is_complete(&status) {
            self.finish(Termination::Completed);
            return self.output(MissionPhase::Done, None, None);
        }
        if input.time_s >= self.config.time_limit_s {
            self.finish(Termination::TimeLimit);
            return self.output(MissionPhase::Done, None, None);
        }
        let (phase, kinds) = self.phase_and_kinds(&status);
        let set_changed = self.planned != Some((input.sets_version, status));
        let trigger = if let Some(t) = report_trigger {
            Some(t)
        } else if set_changed && status.generated {
            Some(Trigger::SetChanged)
        } else if self.target.is_none()
            && status.generated
            && input.time_s - self.last_solve_s >= self.config.retry_interval_s
            && input.candidates.iter().any(|c| kinds.contains(&c.kind) && !self.blacklisted(c))
        {
            Some(Trigger::Retry)
        } else {
            None
        };
        // The current target, if it left the sets unsettled: counted once it is replaced.
        let left = self
            .target
            .as_ref()
            .filter(|t| {
                t.seq > self.handled_seq
                    && !input.candidates.iter().any(|c| c.kind == t.candidate.kind && c.id == t.candidate.id)
            })
            .map(|t| (t.seq, t.candidate.kind));
        let mut switch = None;
        if let Some(t) = trigger {
            let commit = match (t, &self.target) {
                (Trigger::SetChanged, Some(current)) if self.config.commit_to_target => {
                    Some((current.candidate.kind, current.candidate.id))
                }
                _ => None,
            };
            match self.held_goal(input, &kinds) {
                Some(held) => {
                    // The held goal takes the offered V_e's place.
                    let mut candidates: Vec<Candidate> =
                        input.candidates.iter().filter(|c| c.kind != ViewpointKind::Exploration).cloned().collect();
                    candidates.push(held);
                    self.solve(&PlannerInput { candidates: &candidates, ..*input }, &kinds, commit);
                }
                None => self.solve(input, &kinds, commit),
            }
            self.retarget(matches!(t, Trigger::SetChanged | Trigger::Retry));
            self.planned = Some((input.sets_version, status));
            self.last_solve_s = input.time_s;
            self.counters.n_replans += 1;
            self.counters.n_replans_by_trigger[t.index()] += 1;
            if let Some((seq, kind)) = left
                && self.target.as_ref().is_none_or(|now| now.seq != seq)
            {
                self.counters.n_left[kind.index()] += 1;
            }
            let first_frontier = self.tour.iter().find(|c| c.kind == ViewpointKind::Exploration);
            switch = self.goals.observe(first_frontier);
            if let Some(c) = first_frontier {
                self.goal_viewpoint = Some(c.clone());
            }
            self.counters.exploration = self.goals.counts();
        }
        if self.target.is_some() || !status.generated {
            self.idle_since_s = None;
        } else {
            let since = *self.idle_since_s.get_or_insert(input.time_s);
            if input.time_s - since >= self.config.no_goal_grace_s {
                self.finish(Termination::NoReachableGoal);
                return self.output(MissionPhase::Done, trigger, switch);
            }
        }
        self.output(phase, trigger, switch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_final_nav_states_are_outcomes() {
        let outcomes: Vec<(NavState, NavOutcome)> =
            NavState::ALL.iter().filter_map(|&s| NavOutcome::from_nav_state(s).map(|o| (s, o))).collect();
        assert_eq!(
            outcomes,
            [
                (NavState::Arrived, NavOutcome::Arrived),
                (NavState::Unreachable, NavOutcome::Unreachable),
                (NavState::Stuck, NavOutcome::Stuck)
            ]
        );
    }

    #[test]
    fn strategies_parse_from_their_names() {
        for s in Strategy::ALL {
            assert_eq!(s.name().parse::<Strategy>(), Ok(s));
            assert_eq!(s.to_string(), s.name());
        }
        assert_eq!(
            "integrated".parse::<Strategy>().expect_err("unknown").to_string(),
            "unknown strategy `integrated` (expected int, seq, int-geo, seq-geo or oracle)"
        );
    }

    #[test]
    fn bad_planner_values_are_rejected_by_key() {
        type Spoil = fn(&mut PlannerConfig);
        let cases: &[(&str, Spoil)] = &[
            ("time_limit_s = 0", |c| c.time_limit_s = 0.0),
            ("no_goal_grace_s = -1", |c| c.no_goal_grace_s = -1.0),
            ("retry_interval_s = 0", |c| c.retry_interval_s = 0.0),
            ("blacklist_radius_m = NaN", |c| c.blacklist_radius_m = f64::NAN),
            ("same_target_m = -1", |c| c.same_target_m = -1.0),
            ("revisit_limit = 0", |c| c.revisit_limit = 0),
            ("reached_radius_m = -1", |c| c.reached_radius_m = -1.0),
            ("phase_settle_s = -1", |c| c.phase_settle_s = -1.0),
            ("exploration_delay_weight = -1", |c| c.exploration_delay_weight = -1.0),
            ("goal_match_m = -1", |c| c.goal_match_m = -1.0),
            ("abandon_cost_m = -1", |c| c.abandon_cost_m = -1.0),
            ("paths.cost_resolution_m = 0", |c| c.paths.cost_resolution_m = 0.0),
            ("paths.snap_radius_m = -1", |c| c.paths.snap_radius_m = -1.0),
            ("paths.occupied_at = 10", |c| c.paths.occupied_at = 10),
        ];
        PlannerConfig::default().validate().expect("the defaults are valid");
        for (expected, spoil) in cases {
            let mut c = PlannerConfig::default();
            spoil(&mut c);
            let e = c.validate().expect_err(expected).to_string();
            assert!(e.starts_with(expected), "{e} (expected {expected})");
        }
    }
}
