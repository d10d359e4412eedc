//! The navigator: takes the current target (a viewpoint: a position and the headings to turn to
//! there), the occupancy grid and the pose estimate, and produces a path and velocity commands,
//! and reports arrival, unreachable targets and a robot that makes no progress.
//!
//! Architecture invariant: pure logic. No IPC, no wall clock, no randomness; time comes in as an
//! argument, so a run is a function of the inputs.
//!
//! - Map ([`Navigator::set_map`], only when the version changes): cells are classified with the
//!   occupancy thresholds; the distance transform of the occupied cells gives each cell's
//!   distance to obstacles. Passable: known free (unknown space is not passable by default) and
//!   farther than the inflation radius (robot radius + margin) from every occupied cell. The A*
//!   penalty grows quadratically towards obstacles within `penalty_distance_m`.
//! - Plan: A* ([`vantage_grid::astar`]) from the robot's cell to the goal's cell; a goal in an
//!   impassable cell moves to the nearest passable cell within `goal_search_radius_m`, otherwise
//!   the goal is UNREACHABLE. A robot that drifted into the inflation zone may use the cells
//!   around it that still keep it off the obstacles, so its plan leads straight out. The cell path
//!   is string-pulled (line of sight over every cell a shortcut touches, none of them closer to
//!   obstacles than the A* path came on that stretch) and densified.
//! - Replan: when a new map blocks the rest of the path (newly occupied, inflated or unknown
//!   cells), when the robot is farther than `max_path_deviation_m` from it, and once when stuck.
//!   A failed replan waits up to `blocked_wait_s` for the map to open before UNREACHABLE.
//! - Follow: pure pursuit to a point `lookahead` ahead on the path (the lookahead grows with the
//!   speed); above `turn_in_place_deg` of heading error the robot turns in place. The speed is
//!   limited by the distance to the goal (comfortable deceleration), the turn-rate limit on the
//!   arc, the heading error and the distance to obstacles.
//! - Limits and safety: every command is within the velocity limits and one control period's
//!   acceleration of the previous command. Forward motion is checked on its braking arc (the
//!   latency, then full deceleration): it must keep `robot_radius + guard_margin` from occupied
//!   cells or at least not come closer than the robot already is; otherwise the speed is cut
//!   (as far as the deceleration allows) and the robot turns in place towards its path.
//! - Arrival: within `goal_tolerance_m` of the path's end the robot stops and takes the
//!   requested views, nearest heading first: it turns to the view's heading and tilts the camera
//!   head to its tilt, and holds both for `heading_hold_s` within `heading_tolerance_deg` and
//!   `tilt_tolerance_deg` (the head's joint as odometry reports it); then ARRIVED. Otherwise the
//!   head is sent to its rest tilt.
//! - Stuck: the remaining path length did not shrink by `stuck_progress_m` in `stuck_window_s`:
//!   replan (up to `stuck_replans` times), then STUCK.
//!
//! ARRIVED, UNREACHABLE and STUCK hold (with the robot braking to a stop) until a goal with a
//! new sequence number arrives.

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod config;
mod costmap;
mod follow;
mod plan;

pub use config::{ConfigError, NavigatorConfig};
// The types of the API, so that callers need not depend on the crates that define them.
pub use vantage_geometry::Pose2;
pub use vantage_grid::{Grid, GridGeometry};
pub use vantage_vocab::NavState;

use costmap::CostMap;
use follow::{Desired, Track, TurnLatch, pursue, turn_rate};
use vantage_geometry::{normalize_angle, point_distance};

/// A target: where to go and the views to take there: the headings (radians, map frame) to turn
/// to, and for each the camera head's tilt (radians below the horizontal).
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// A new sequence number replaces the current goal; the same one is ignored.
    pub seq: u64,
    pub position: [f64; 2],
    pub headings: Vec<f64>,
    /// The tilt of each heading's view; a heading without one (a shorter list) or with a
    /// non-finite one takes the head's rest tilt.
    pub tilts: Vec<f64>,
    /// An exploration goal: when no path reaches it, the robot drives to the reachable cell
    /// nearest it (if that is more than `goal_search_radius_m` nearer than the robot) and
    /// reports UNREACHABLE there. A frontier
    /// seen through a narrow fan of rays lies behind a gap the map does not yet show passable;
    /// coming closer shows more of it.
    pub approach: bool,
}

/// One tick's output.
#[derive(Debug, Clone, PartialEq)]
pub struct NavOutput {
    /// `(linear_mps, angular_radps)`, within the velocity and acceleration limits.
    pub cmd: (f64, f64),
    /// Where the camera head is to tilt (radians below the horizontal).
    pub head_tilt_down_rad: f64,
    pub state: NavState,
    /// The new path when the navigator (re)planned this tick; `Some` of an empty path when it
    /// dropped its path (blocked, unreachable).
    pub path: Option<Vec<[f64; 2]>>,
    /// Plans made beyond the first for each goal, over the navigator's life.
    pub n_replans: u32,
    /// The current goal's sequence number (0 without a goal).
    pub goal_seq: u64,
}

#[derive(Debug, Clone, PartialEq)]
enum Phase {
    Idle,
    Driving,
    Turning(Turning),
    Arrived,
    Unreachable,
    Stuck,
}

/// A view to take at the goal: a heading and the head's tilt.
#[derive(Debug, Clone, Copy, PartialEq)]
struct View {
    heading: f64,
    tilt: f64,
}

#[derive(Debug, Clone, PartialEq)]
struct Turning {
    /// Views still to take.
    todo: Vec<View>,
    /// The view being taken and since when, and since when it is held within tolerance.
    current: Option<(View, f64)>,
    hold_since: Option<f64>,
}

/// What the navigator keeps about the current goal while driving.
#[derive(Debug, Clone, Default)]
struct Drive {
    track: Option<Track>,
    n_plans: u32,
    /// The path was dropped (blocked) at this time; replans are retried on map changes.
    blocked_since: Option<f64>,
    /// The last progress: time and remaining path length then.
    progress: (f64, f64),
    n_stuck_replans: u32,
    latch: TurnLatch,
    /// The track ends short of an exploration goal it cannot reach (see [`Goal::approach`]).
    approaching: bool,
}

/// The navigator. See the crate documentation for the method.
#[derive(Debug, Clone)]
pub struct Navigator {
    config: NavigatorConfig,
    costmap: Option<CostMap>,
    /// A map arrived that the current path was not checked against.
    map_dirty: bool,
    goal: Option<Goal>,
    phase: Phase,
    drive: Drive,
    last_cmd: (f64, f64),
    /// The command of the last step at an earlier time: the acceleration limits apply from it,
    /// so a second step at the same time (an input's wake-up in real time) replaces the first
    /// command instead of accelerating twice.
    prev_cmd: (f64, f64),
    last_time_s: Option<f64>,
    n_replans: u32,
    /// The head's tilt as its joint last reported it (`None`: no report, taken as reached).
    head_tilt: Option<f64>,
}

impl Navigator {
    pub fn new(config: &NavigatorConfig) -> Navigator {
        Navigator {
            config: config.clone(),
            costmap: None,
            map_dirty: false,
            goal: None,
            phase: Phase::Idle,
            drive: Drive::default(),
            last_cmd: (0.0, 0.0),
            prev_cmd: (0.0, 0.0),
            last_time_s: None,
            n_replans: 0,
            head_tilt: None,
        }
    }

    pub fn config(&self) -> &NavigatorConfig {
        &self.config
    }

    /// Takes a new map. The costs are recomputed only when `version` (or the grid's geometry)
    /// changed, and for a grid of the same geometry only around its changed cells.
    pub fn set_map(&mut self, grid: &Grid<i8>, version: u64) {
        if self.costmap.as_ref().is_some_and(|cm| cm.geometry == grid.geometry && cm.version == version) {
            return;
        }
        // `update` refuses a grid of another geometry.
        if !self.costmap.as_mut().is_some_and(|cm| cm.update(grid, version, &self.config)) {
            self.costmap = Some(CostMap::build(grid, version, &self.config));
        }
        self.map_dirty = true;
    }

    /// Sets the target. A goal with the sequence number of the current one is ignored.
    pub fn set_goal(&mut self, goal: Goal) {
        if let Some(current) = self.goal.as_mut()
            && current.seq == goal.seq
        {
            // The same target with other views (the planner drops those no longer needed):
            // turning goes on through the new ones, nearest first.
            if current.headings != goal.headings || current.tilts != goal.tilts {
                current.headings = goal.headings;
                current.tilts = goal.tilts;
                let views = goal_views(current, self.config.head_rest_rad);
                if let Phase::Turning(turning) = &mut self.phase {
                    turning.retarget(views);
                }
            }
            return;
        }
        self.goal = Some(goal);
        self.phase = Phase::Driving;
        self.drive = Drive::default();
    }

    /// Drops the goal: the robot brakes to a stop and the state is IDLE.
    pub fn clear_goal(&mut self) {
        self.goal = None;
        self.phase = Phase::Idle;
        self.drive = Drive::default();
    }

    pub fn goal(&self) -> Option<&Goal> {
        self.goal.as_ref()
    }

    /// Takes the camera head's tilt as its joint reports it (radians below the horizontal).
    pub fn set_head(&mut self, tilt_down_rad: f64) {
        self.head_tilt = tilt_down_rad.is_finite().then_some(tilt_down_rad);
    }

    /// The current path, if any.
    pub fn path(&self) -> Option<&[[f64; 2]]> {
        self.drive.track.as_ref().map(|t| t.points.as_slice())
    }

    pub fn state(&self) -> NavState {
        match self.phase {
            Phase::Idle => NavState::Idle,
            Phase::Driving => NavState::Driving,
            Phase::Turning(_) => NavState::Turning,
            Phase::Arrived => NavState::Arrived,
            Phase::Unreachable => NavState::Unreachable,
            Phase::Stuck => NavState::Stuck,
        }
    }

    /// One control step for the robot at `pose` (the estimate) at simulated time `time_s`.
    pub fn tick(&mut self, pose: Pose2, time_s: f64) -> NavOutput {
        if self.last_time_s != Some(time_s) {
            self.prev_cmd = self.last_cmd;
            self.last_time_s = Some(time_s);
        }
        let mut path_out = None;
        let finite = pose.x.is_finite() && pose.y.is_finite() && pose.yaw.is_finite() && time_s.is_finite();
        let was_driving = self.phase == Phase::Driving;
        let desired = if !finite {
            Desired::Stop
        } else {
            if was_driving {
                self.drive_step(&pose, time_s, &mut path_out);
            }
            match self.state() {
                NavState::Driving => self.follow(&pose),
                NavState::Turning => self.turn_step(&pose, time_s),
                _ => Desired::Stop,
            }
        };
        let (cmd, cut) = follow::command(&self.config, self.costmap.as_ref(), &pose, desired, self.prev_cmd);
        if cut && cmd.0 < 0.02 && self.phase == Phase::Driving {
            // The safety check holds the robot: face the path before driving on.
            self.drive.latch = TurnLatch::Until(0.05);
        }
        self.last_cmd = cmd;
        if was_driving {
            self.map_dirty = false;
        }
        let head_tilt_down_rad = match &self.phase {
            Phase::Turning(Turning { current: Some((view, _)), .. }) => view.tilt,
            _ => self.config.head_rest_rad,
        };
        NavOutput {
            cmd,
            head_tilt_down_rad,
            state: self.state(),
            path: path_out,
            n_replans: self.n_replans,
            goal_seq: self.goal.as_ref().map_or(0, |g| g.seq),
        }
    }

    /// Plans, replans and checks arrival and progress; may change the phase.
    fn drive_step(&mut self, pose: &Pose2, time_s: f64, path_out: &mut Option<Vec<[f64; 2]>>) {
        let Some(goal) = &self.goal else {
            self.phase = Phase::Idle;
            return;
        };
        let here = [pose.x, pose.y];
        let cfg = &self.config;
        if self.drive.track.is_none() && point_distance(here, goal.position) <= cfg.goal_tolerance_m {
            self.phase = turning_phase(goal, cfg.head_rest_rad);
            return;
        }
        let Some(cm) = &self.costmap else {
            return;
        };

        let mut replan = match &mut self.drive.track {
            None => {
                if let Some(since) = self.drive.blocked_since
                    && time_s - since >= cfg.blocked_wait_s
                {
                    self.phase = Phase::Unreachable;
                    return;
                }
                self.drive.n_plans == 0 || self.map_dirty
            }
            Some(track) => {
                let (_, deviation) = track.project(here);
                deviation > cfg.max_path_deviation_m
                    || (self.map_dirty && plan::path_blocked(cm, cfg, here, &track.points, track.segment()))
            }
        };
        // Progress since the last checkpoint on the current path.
        let mut progress_m = 0.0;
        let mut stuck_replan = false;
        if let Some(track) = &mut self.drive.track {
            let (s, _) = track.project(here);
            let remaining = track.length_m() - s;
            if !replan && point_distance(here, track.end()) <= cfg.goal_tolerance_m {
                self.phase =
                    if self.drive.approaching { Phase::Unreachable } else { turning_phase(goal, cfg.head_rest_rad) };
                return;
            }
            progress_m = (self.drive.progress.1 - remaining).max(0.0);
            if progress_m > cfg.stuck_progress_m {
                self.drive.progress = (time_s, remaining);
                progress_m = 0.0;
            } else if time_s - self.drive.progress.0 > cfg.stuck_window_s {
                if self.drive.n_stuck_replans >= cfg.stuck_replans {
                    self.drive.track = None;
                    *path_out = Some(Vec::new());
                    self.phase = Phase::Stuck;
                    return;
                }
                self.drive.n_stuck_replans += 1;
                stuck_replan = true;
                replan = true;
            }
        }
        if !replan {
            return;
        }

        match plan::plan_path(cm, cfg, here, goal.position, goal.approach) {
            Ok((points, reaches_goal)) => {
                self.drive.approaching = !reaches_goal;
                if self.drive.n_plans > 0 {
                    self.n_replans = self.n_replans.saturating_add(1);
                }
                let track = Track::new(points);
                // A replan does not restart the stuck clock (a map that keeps changing must not
                // hide a robot that does not move): the progress made so far carries over. The
                // first plan and a replan because of no progress start it.
                self.drive.progress = if self.drive.n_plans == 0 || stuck_replan {
                    (time_s, track.length_m())
                } else {
                    (self.drive.progress.0, track.length_m() + progress_m)
                };
                self.drive.n_plans += 1;
                self.drive.blocked_since = None;
                self.drive.latch = TurnLatch::Off;
                *path_out = Some(track.points.clone());
                self.drive.track = Some(track);
            }
            Err(_) if self.drive.n_plans == 0 => {
                *path_out = Some(Vec::new());
                self.phase = Phase::Unreachable;
            }
            Err(_) => {
                if self.drive.track.take().is_some() {
                    *path_out = Some(Vec::new());
                }
                let since = *self.drive.blocked_since.get_or_insert(time_s);
                if time_s - since >= cfg.blocked_wait_s {
                    self.phase = Phase::Unreachable;
                }
            }
        }
    }

    /// The control law while driving.
    fn follow(&mut self, pose: &Pose2) -> Desired {
        let (Some(cm), Some(track)) = (&self.costmap, &mut self.drive.track) else {
            return Desired::Stop;
        };
        let (s, _) = track.project([pose.x, pose.y]);
        pursue(&self.config, cm, pose, track, s, self.prev_cmd.0, &mut self.drive.latch)
    }

    /// Turning through the headings at the goal.
    fn turn_step(&mut self, pose: &Pose2, time_s: f64) -> Desired {
        let Phase::Turning(turning) = &mut self.phase else {
            return Desired::Stop;
        };
        match turning.step(&self.config, pose, self.head_tilt, time_s) {
            Some(desired) => desired,
            None => {
                self.phase = Phase::Arrived;
                Desired::Stop
            }
        }
    }
}

/// The goal's views with a finite heading, each with its tilt (the rest tilt where it has none).
fn goal_views(goal: &Goal, rest: f64) -> Vec<View> {
    let tilt = |k: usize| goal.tilts.get(k).copied().filter(|t| t.is_finite()).unwrap_or(rest);
    let views = goal.headings.iter().enumerate().map(|(k, h)| View { heading: *h, tilt: tilt(k) });
    views.filter(|v| v.heading.is_finite()).collect()
}

fn turning_phase(goal: &Goal, rest: f64) -> Phase {
    Phase::Turning(Turning { todo: goal_views(goal, rest), current: None, hold_since: None })
}

impl View {
    /// The same view, within a thousandth of a radian.
    fn same(&self, other: &View) -> bool {
        normalize_angle(self.heading - other.heading).abs() < 1e-3 && (self.tilt - other.tilt).abs() < 1e-3
    }
}

impl Turning {
    /// Takes new views. The view being taken stays when it is among them, so that its hold
    /// goes on.
    fn retarget(&mut self, mut todo: Vec<View>) {
        if let Some((current, _)) = self.current {
            match todo.iter().position(|v| v.same(&current)) {
                Some(i) => {
                    todo.remove(i);
                }
                None => {
                    self.current = None;
                    self.hold_since = None;
                }
            }
        }
        self.todo = todo;
    }

    /// The turn towards the current view, or `None` when every view is taken. `head` is the
    /// head's reported tilt (`None`: taken as at the view's).
    fn step(&mut self, cfg: &NavigatorConfig, pose: &Pose2, head: Option<f64>, time_s: f64) -> Option<Desired> {
        let tol = cfg.heading_tolerance_deg.to_radians();
        let tilt_tol = cfg.tilt_tolerance_deg.to_radians();
        loop {
            let (view, since) = match self.current {
                Some(c) => c,
                None => {
                    // The nearest view still to take: by heading, then by tilt.
                    let tilt_error = |v: &View| head.map_or(0.0, |t| (v.tilt - t).abs());
                    let (i, _) = self.todo.iter().enumerate().min_by(|a, b| {
                        let da = normalize_angle(a.1.heading - pose.yaw).abs();
                        let db = normalize_angle(b.1.heading - pose.yaw).abs();
                        da.total_cmp(&db).then(tilt_error(a.1).total_cmp(&tilt_error(b.1))).then(a.0.cmp(&b.0))
                    })?;
                    let v = self.todo.remove(i);
                    self.current = Some((v, time_s));
                    self.hold_since = None;
                    (v, time_s)
                }
            };
            let error = normalize_angle(view.heading - pose.yaw);
            let tilted = head.is_none_or(|t| (view.tilt - t).abs() <= tilt_tol);
            if error.abs() <= tol && tilted {
                let held = *self.hold_since.get_or_insert(time_s);
                if time_s - held < cfg.heading_hold_s {
                    return Some(Desired::Turn(turn_rate(cfg, error)));
                }
            } else {
                if error.abs() > 2.0 * tol {
                    self.hold_since = None;
                }
                if time_s - since < cfg.heading_timeout_s {
                    return Some(Desired::Turn(turn_rate(cfg, error)));
                }
            }
            // Held long enough, or timed out: the next heading.
            self.current = None;
        }
    }
}

#[cfg(test)]
mod tests;
