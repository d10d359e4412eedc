//! The planner: travelling-salesman tours over the viewpoints (paper 4.3, 5.3) and the mission
//! strategies `int`, `seq`, `int-geo`, `seq-geo` and the `oracle` (the map known, nothing to explore).
//!
//! - [`tsp`]: distance matrices, nearest neighbour, 2-opt, Or-opt, Held-Karp.
//! - [`tsplib`]: TSPLIB instances and tours, to check the solver against known optima.
//! - [`paths`]: travel costs as path lengths over known free space inflated by the robot radius.
//! - [`strategy`]: the [`Planner`] state machine: phases, re-solving, targets, termination.
//! - [`targets`]: exploration goals across re-solves: switches, abandonments, re-choices.
//! - [`session`]: the [`Session`], the planner process's state between ticks (the latest sets,
//!   map, pose and navigator outcome, the map's travel costs, what to log) over plain inputs and
//!   outputs ([`TickInput`], [`TickOutput`]), recorded as the stream [`STREAM`] for replay tests;
//!   the process only converts messages for it.
//!
//! Architecture invariant: pure logic. No IPC, no clock (time is an input), no randomness; the
//! same inputs give the same tours.

#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod paths;
pub mod session;
pub mod strategy;
pub mod targets;
pub mod tsp;
pub mod tsplib;

pub use paths::{
    CostModel, EuclideanCost, GridCost, LazyGridCost, PathCostConfig, passable_from_occupancy, path_distance_matrix,
};
pub use session::{
    CROP_MARGIN_CELLS, Event, GridUpdate, NavStatus, Recorded, STREAM, STREAM_VERSION, Session, SetsUpdate, TickInput,
    TickOutput,
};
pub use strategy::{
    Candidate, Counters, MissionPhase, NavOutcome, NavReport, NavState, Planner, PlannerConfig, PlannerInput,
    PlannerOutput, SetStatus, Strategy, Target, Termination, Trigger, ViewpointKind,
};
pub use targets::{GoalTracker, Previous, Switch, SwitchCounts};
pub use tsp::{
    DistanceMatrix, Tour, held_karp, nearest_neighbour, or_opt, place_urgent_early, solve_closed, solve_open, two_opt,
};
