//! The planner process's state between ticks, as a library type: [`Session::step`] takes what
//! came in at one tick (new viewpoint sets, a new map, the pose, the navigator's status) and
//! returns what to publish and what to log. It keeps the latest of each input, builds the travel
//! costs of the latest map (lazily, on the map cropped to its known cells), owns the [`Planner`]
//! and calls [`Planner::update`]. The process only converts messages for it.

use crate::paths::{CostModel, EuclideanCost, LazyGridCost};
use crate::strategy::{
    Candidate, Counters, MissionPhase, NavOutcome, NavReport, NavState, Planner, PlannerConfig, PlannerInput,
    PlannerOutput, SetStatus, Termination, ViewpointKind,
};
use crate::targets::{Previous, Switch};
use serde::{Deserialize, Serialize};
use std::fmt;
use vantage_geometry::Pose2;
use vantage_grid::Grid;
use vantage_grid::occupancy::crop_to_known;
use vantage_robot::RobotDescription;

/// The map is cropped to its known cells plus this margin before travel costs are computed.
pub const CROP_MARGIN_CELLS: usize = 10;

/// New viewpoint sets from the generator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetsUpdate {
    /// The viewpoints of all kinds.
    pub candidates: Vec<Candidate>,
    /// Grows whenever any set changes.
    pub version: u64,
    /// The completion flags (`generated` is true once any sets came).
    pub status: SetStatus,
}

/// A new occupancy grid with its version.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridUpdate {
    pub version: u64,
    pub grid: Grid<i8>,
}

/// The navigator's latest status message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct NavStatus {
    /// The target it is about ([`crate::Target::seq`]).
    pub target_seq: u64,
    /// Its state; `None` for a state code this build does not know, which, like every state that
    /// is not an outcome, clears the previous outcome.
    pub state: Option<NavState>,
}

/// What came in at one tick; every field but the time is `None` when nothing new came.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TickInput {
    /// Simulated time, seconds.
    pub time_s: f64,
    pub sets: Option<SetsUpdate>,
    /// A map whose version differs from the last one ([`Session::wants_grid`]); a map of the same
    /// version is ignored.
    pub grid: Option<GridUpdate>,
    /// The robot's estimated pose.
    pub robot: Option<Pose2>,
    pub nav: Option<NavStatus>,
}

/// What one tick returns.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TickOutput {
    /// The phase, tour and target to publish; `None` until the robot's pose is known (nothing
    /// is published before that).
    pub planner: Option<PlannerOutput>,
    /// What to log, in order.
    pub events: Vec<Event>,
}

/// Something worth a line in the log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Event {
    /// A new target (a new `seq`).
    TargetChosen {
        seq: u64,
        kind: ViewpointKind,
        id: u32,
        position: [f64; 2],
        n_tour: usize,
        tour_length_m: f64,
        phase: MissionPhase,
    },
    /// The exploration target became another goal ([`crate::targets`]).
    ExplorationTargetSwitched(Switch),
    /// The planner had a target at the previous tick and has none now, with the mission not
    /// over.
    NoReachableTarget { n_viewpoints: usize, status: SetStatus },
    /// The mission ended (logged once).
    MissionOver { termination: Termination, completed: bool },
}

impl fmt::Display for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Event::TargetChosen { seq, kind, id, position, n_tour, tour_length_m, phase } => write!(
                f,
                "target {seq} = {kind:?} {id} at ({:.2}, {:.2}), tour of {n_tour} ({tour_length_m:.1} m), phase {}",
                position[0],
                position[1],
                phase.code()
            ),
            Event::ExplorationTargetSwitched(s) => {
                write!(
                    f,
                    "exploration target: goal {} = Exploration {} at ({:.2}, {:.2})",
                    s.to, s.id, s.position[0], s.position[1]
                )?;
                if s.rechosen > 0 {
                    write!(f, ", re-chosen after abandonment {} times", s.rechosen)?;
                }
                match (s.from, s.previous) {
                    (Some((goal, p)), previous) => {
                        let what = match previous {
                            Previous::Abandoned => "abandoned",
                            Previous::Settled | Previous::None => "reached or dropped",
                        };
                        write!(f, "; goal {goal} at ({:.2}, {:.2}) {what}", p[0], p[1])
                    }
                    (None, _) => f.write_str("; the first"),
                }
            }
            Event::NoReachableTarget { n_viewpoints, status } => write!(
                f,
                "no reachable target among {n_viewpoints} viewpoints (exploration {}, coverage {}, verification {} complete)",
                status.exploration_complete, status.coverage_complete, status.verification_complete
            ),
            Event::MissionOver { termination, completed } => {
                write!(f, "mission over: termination {}, completed {completed}", termination.code())
            }
        }
    }
}

/// The name of the planner's recorded stream (`shared/record`).
pub const STREAM: &str = "planner";
/// Its format version: bump it whenever [`Recorded`] or a type inside it changes.
pub const STREAM_VERSION: u32 = 3;

/// One record of the planner's stream: first its configuration and the robot description (the
/// configuration's robot fields are not serialized: apply the description again on replay), then
/// one step per tick, its input and what it returned. Replaying the inputs through a new
/// [`Session`] must return the same outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Recorded {
    Config { config: PlannerConfig, robot: RobotDescription },
    Step { input: TickInput, output: TickOutput },
}

/// The planner process's state between ticks.
#[derive(Debug, Clone)]
pub struct Session {
    planner: Planner,
    candidates: Vec<Candidate>,
    status: SetStatus,
    sets_version: u64,
    /// The travel costs of the latest map and that map's version.
    cost: Option<(u64, LazyGridCost)>,
    robot: Option<Pose2>,
    nav: Option<NavReport>,
    /// The last target `seq` logged.
    last_logged_seq: u64,
    logged_done: bool,
    had_target: bool,
}

impl Session {
    /// A session planning with `config` (the robot description already applied).
    pub fn new(config: &PlannerConfig) -> Session {
        Session {
            planner: Planner::new(config),
            candidates: Vec::new(),
            status: SetStatus::default(),
            sets_version: 0,
            cost: None,
            robot: None,
            nav: None,
            last_logged_seq: 0,
            logged_done: false,
            had_target: false,
        }
    }

    /// The planner's counts so far.
    pub fn counters(&self) -> Counters {
        self.planner.counters()
    }

    /// True when a map of `version` would be new: the caller need not convert it otherwise.
    pub fn wants_grid(&self, version: u64) -> bool {
        self.cost.as_ref().is_none_or(|(v, _)| *v != version)
    }

    /// One tick: keep what came in, then (once the robot's pose is known) update the planner.
    pub fn step(&mut self, input: &TickInput) -> TickOutput {
        if let Some(sets) = &input.sets {
            self.candidates.clone_from(&sets.candidates);
            self.sets_version = sets.version;
            self.status = sets.status;
        }
        if let Some(g) = &input.grid
            && self.wants_grid(g.version)
        {
            // Unknown cells are impassable: the known part of the map is all the costs need.
            let cropped = crop_to_known(&g.grid, CROP_MARGIN_CELLS);
            self.cost = Some((g.version, LazyGridCost::new(cropped, &self.planner.config().paths)));
        }
        if let Some(p) = input.robot {
            self.robot = Some(p);
        }
        if let Some(n) = input.nav {
            self.nav = n
                .state
                .and_then(NavOutcome::from_nav_state)
                .map(|outcome| NavReport { target_seq: n.target_seq, outcome });
        }
        let Some(robot) = self.robot else { return TickOutput::default() };
        let euclidean = EuclideanCost;
        let cost: &dyn CostModel = match &self.cost {
            Some((_, c)) => c,
            None => &euclidean,
        };
        let out = self.planner.update(&PlannerInput {
            time_s: input.time_s,
            robot,
            candidates: &self.candidates,
            sets_version: self.sets_version,
            status: self.status,
            nav: self.nav,
            cost,
        });
        let mut events: Vec<Event> = out.switch.iter().cloned().map(Event::ExplorationTargetSwitched).collect();
        if let Some(t) = &out.target
            && t.seq != self.last_logged_seq
        {
            self.last_logged_seq = t.seq;
            events.push(Event::TargetChosen {
                seq: t.seq,
                kind: t.candidate.kind,
                id: t.candidate.id,
                position: t.candidate.position,
                n_tour: out.tour.len(),
                tour_length_m: out.tour_length_m,
                phase: out.phase,
            });
        }
        if out.target.is_none() && !out.done && self.had_target {
            events.push(Event::NoReachableTarget { n_viewpoints: self.candidates.len(), status: self.status });
        }
        self.had_target = out.target.is_some();
        if out.done && !self.logged_done {
            self.logged_done = true;
            events.push(Event::MissionOver { termination: out.termination, completed: out.completed });
        }
        TickOutput { planner: Some(out), events }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_grid::GridGeometry;
    use vantage_grid::occupancy::FREE;

    fn frontier(id: u32, x: f64) -> Candidate {
        Candidate {
            id,
            kind: ViewpointKind::Exploration,
            position: [x, 0.0],
            headings_rad: vec![0.0],
            tilts_down_rad: vec![0.0],
            object_ids: vec![],
        }
    }

    fn sets(candidates: Vec<Candidate>, version: u64) -> SetsUpdate {
        SetsUpdate { candidates, version, status: SetStatus { generated: true, ..SetStatus::default() } }
    }

    #[test]
    fn nothing_is_planned_before_the_pose_is_known() {
        let mut s = Session::new(&PlannerConfig::default());
        let out =
            s.step(&TickInput { time_s: 0.1, sets: Some(sets(vec![frontier(1, 2.0)], 1)), ..TickInput::default() });
        assert_eq!(out, TickOutput::default());
        let out = s.step(&TickInput { time_s: 0.2, robot: Some(Pose2::new(0.0, 0.0, 0.0)), ..TickInput::default() });
        let target = out.planner.and_then(|p| p.target).map(|t| t.candidate.id);
        assert_eq!(target, Some(1), "the sets of the earlier tick were kept");
    }

    #[test]
    fn a_new_target_is_logged_once_and_its_loss_once() {
        let mut s = Session::new(&PlannerConfig::default());
        let robot = Some(Pose2::new(0.0, 0.0, 0.0));
        let first = s.step(&TickInput {
            time_s: 0.0,
            sets: Some(sets(vec![frontier(1, 2.0)], 1)),
            robot,
            ..TickInput::default()
        });
        assert!(
            matches!(
                first.events[..],
                [
                    Event::ExplorationTargetSwitched(Switch { to: 1, id: 1, .. }),
                    Event::TargetChosen { seq: 1, id: 1, .. }
                ]
            ),
            "{:?}",
            first.events
        );
        let again = s.step(&TickInput { time_s: 0.1, ..TickInput::default() });
        assert!(again.events.is_empty(), "{:?}", again.events);
        let gone = s.step(&TickInput { time_s: 0.2, sets: Some(sets(vec![], 2)), ..TickInput::default() });
        assert!(matches!(gone.events[..], [Event::NoReachableTarget { n_viewpoints: 0, .. }]), "{:?}", gone.events);
        let still = s.step(&TickInput { time_s: 0.3, ..TickInput::default() });
        assert!(still.events.is_empty(), "{:?}", still.events);
    }

    #[test]
    fn a_map_of_the_same_version_is_not_wanted_again() {
        let mut s = Session::new(&PlannerConfig::default());
        assert!(s.wants_grid(0));
        let grid = Grid::new(GridGeometry::new(0.05, [0.0, 0.0], 20, 20), FREE);
        s.step(&TickInput { time_s: 0.0, grid: Some(GridUpdate { version: 4, grid }), ..TickInput::default() });
        assert!(!s.wants_grid(4) && s.wants_grid(5));
    }

    #[test]
    fn events_read_as_the_log_always_did() {
        let target = Event::TargetChosen {
            seq: 3,
            kind: ViewpointKind::Coverage,
            id: 17,
            position: [1.234, -0.5],
            n_tour: 5,
            tour_length_m: 12.34,
            phase: MissionPhase::Integrated,
        };
        let code = MissionPhase::Integrated.code();
        assert_eq!(
            target.to_string(),
            format!("target 3 = Coverage 17 at (1.23, -0.50), tour of 5 (12.3 m), phase {code}")
        );
        let status = SetStatus { generated: true, exploration_complete: true, ..SetStatus::default() };
        assert_eq!(
            Event::NoReachableTarget { n_viewpoints: 4, status }.to_string(),
            "no reachable target among 4 viewpoints (exploration true, coverage false, verification false complete)"
        );
        let switch = Switch {
            from: Some((2, [-13.5, 4.0])),
            previous: Previous::Abandoned,
            to: 1,
            id: 31,
            position: [13.52, 4.0],
            rechosen: 2,
        };
        assert_eq!(
            Event::ExplorationTargetSwitched(switch).to_string(),
            "exploration target: goal 1 = Exploration 31 at (13.52, 4.00), re-chosen after abandonment 2 times; goal 2 \
             at (-13.50, 4.00) abandoned"
        );
        let over = Event::MissionOver { termination: Termination::Completed, completed: true };
        assert_eq!(
            over.to_string(),
            format!("mission over: termination {}, completed true", Termination::Completed.code())
        );
    }
}
