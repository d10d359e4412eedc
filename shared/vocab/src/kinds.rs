//! The wire enums.

use crate::wire_enum;

wire_enum! {
    /// The kind of a viewpoint (`Viewpoint::kind`).
    pub enum ViewpointKind: u8 {
        /// V_e: the exploration viewpoint (a frontier).
        Exploration = 1 => "exploration",
        /// V_c: a coverage viewpoint (sees informative-region targets).
        Coverage = 2 => "coverage",
        /// V_v: a verification viewpoint (near low-confidence objects).
        Verification = 3 => "verification",
    }
}

impl ViewpointKind {
    /// The position in per-kind counters such as `MissionState::n_reached` (exploration,
    /// coverage, verification).
    pub const fn index(self) -> usize {
        match self {
            ViewpointKind::Exploration => 0,
            ViewpointKind::Coverage => 1,
            ViewpointKind::Verification => 2,
        }
    }
}

wire_enum! {
    /// The navigator's state (`NavStatus::state`).
    pub enum NavState: u8 {
        /// No goal.
        Idle = 0 => "idle",
        /// Driving to the goal (or waiting for a map to plan on).
        Driving = 1 => "driving",
        /// At the goal, turning through its headings.
        Turning = 2 => "turning",
        /// At the goal and turned through its headings.
        Arrived = 3 => "arrived",
        /// No path to the goal (or to a passable cell near it).
        Unreachable = 4 => "unreachable",
        /// No progress even after a replan.
        Stuck = 5 => "stuck",
    }
}

impl NavState {
    /// True for the states that settle the current goal (arrived, unreachable, stuck): they hold
    /// until a goal with a new sequence number arrives.
    pub const fn is_final(self) -> bool {
        matches!(self, NavState::Arrived | NavState::Unreachable | NavState::Stuck)
    }
}

wire_enum! {
    /// The mission's phase (`MissionState::phase`).
    pub enum MissionPhase: u8 {
        /// The viewpoint generator has not published yet.
        Starting = 0 => "starting",
        /// The sequential strategies' first phase: exploration viewpoints only.
        Exploring = 1 => "exploring",
        /// The sequential strategies' second phase: coverage viewpoints only.
        Covering = 2 => "covering",
        /// The sequential strategy's last phase: verification viewpoints only.
        Verifying = 3 => "verifying",
        /// Exploration, coverage and verification together (the integrated strategies).
        Integrated = 4 => "integrated",
        /// The test driver follows its waypoint route.
        Route = 5 => "route",
        /// The mission is over.
        Done = 6 => "done",
    }
}

wire_enum! {
    /// Why a mission ended (`MissionState::termination`).
    pub enum Termination: u32 {
        /// It has not ended.
        Running = 0 => "running",
        /// Everything was done.
        Completed = 1 => "completed",
        /// The mission's time limit was reached.
        TimeLimit = 2 => "time_limit",
        /// No target was reachable for the planner's grace period.
        NoReachableGoal = 3 => "no_reachable_goal",
    }
}

wire_enum! {
    /// Why a run was stopped (`Control::reason` of a stop command).
    pub enum StopReason: u32 {
        /// Not stopped (the reason of a start command).
        None = 0 => "none",
        /// The mission (or the driver's route) is done.
        MissionDone = 1 => "mission_done",
        /// The simulated-time limit was reached.
        TimeLimit = 2 => "time_limit",
        /// The user interrupted the run.
        Interrupted = 3 => "interrupted",
        /// A process died.
        ProcessFailed = 4 => "process_failed",
    }
}

wire_enum! {
    /// Where a pose estimate comes from (`PoseEstimate::source`).
    pub enum PoseSource: u8 {
        /// Scan matching against the map (the normal case).
        Slam = 0 => "slam",
        /// The simulator's ground truth, passed through for ablations.
        GroundTruth = 1 => "ground_truth",
        /// Odometry alone.
        Odometry = 2 => "odometry",
    }
}
