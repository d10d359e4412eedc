//! The navigator's configuration: the robot of DESIGN.md section 6 and conservative safety margins
//! as defaults, every one configurable from TOML.

use serde::Deserialize;
use vantage_robot::RobotDescription;

/// Everything the navigator reads. Unknown keys are errors; missing keys take the defaults below.
/// The thresholds, the radius and the inflation margin are the robot description's
/// (`robot.occupancy`, `robot.body.radius_m`, `robot.body.clearance_margin_m`,
/// [`NavigatorConfig::apply_robot`]), not keys of the process's configuration.
///
/// Distances to obstacles are measured like [`vantage_grid::inflate`] does: from the centre of
/// the robot's cell to the centre of the nearest occupied cell.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavigatorConfig {
    /// Occupancy values at or below this are free (ROS default 25 of 100).
    #[serde(skip)]
    pub free_at: i8,
    /// Occupancy values at or above this are occupied (ROS default 65); values in between and
    /// negative values are unknown.
    #[serde(skip)]
    pub occupied_at: i8,
    /// Whether paths may cross unknown cells. Off: the robot drives only through known free space.
    pub unknown_is_passable: bool,

    #[serde(skip)]
    pub robot_radius_m: f64,
    /// Paths keep the robot's centre farther than `robot_radius_m + inflation_margin_m` from every
    /// occupied cell.
    #[serde(skip)]
    pub inflation_margin_m: f64,
    /// The A* step cost is `length * (1 + penalty)`; the penalty is `penalty_weight` at the
    /// inflation radius and falls quadratically to 0 at `penalty_distance_m` from obstacles.
    pub penalty_distance_m: f64,
    pub penalty_weight: f64,

    pub max_linear_mps: f64,
    pub max_angular_radps: f64,
    pub max_linear_acc_mps2: f64,
    pub max_angular_acc_radps2: f64,
    /// The time between two ticks: commands change by at most one period's acceleration.
    pub control_period_s: f64,
    /// How long a command takes to act on the pose the navigator sees (pose estimate age plus
    /// the command's hop): the safety check drives this long before it brakes.
    pub latency_s: f64,

    /// Pure pursuit: the lookahead distance is `lookahead_time_s * speed`, within
    /// `[lookahead_min_m, lookahead_max_m]`. The robot slows down near obstacles, so in a
    /// narrow door the lookahead is short and the robot keeps to the path's few passable cells
    /// instead of cutting the corner into the door's jamb.
    pub lookahead_min_m: f64,
    pub lookahead_max_m: f64,
    pub lookahead_time_s: f64,
    /// Above this heading error to the lookahead point the robot stops and turns in place...
    pub turn_in_place_deg: f64,
    /// ...until the error is below this.
    pub turn_resume_deg: f64,
    /// Angular velocity per radian of heading error when turning in place.
    pub heading_gain: f64,
    /// Planned decelerations (goal approach, turns) use this fraction of the acceleration limits,
    /// keeping the rest for the unexpected.
    pub comfort_decel_fraction: f64,
    /// The speed falls off linearly from full at `robot_radius + guard_margin + slow_zone` to
    /// `min_speed_fraction` at `robot_radius + guard_margin` from obstacles.
    pub slow_zone_m: f64,
    pub min_speed_fraction: f64,

    /// The safety check refuses forward motion whose braking arc comes closer than
    /// `robot_radius_m + guard_margin_m` to an occupied cell, unless it does not come closer than
    /// the robot already is. Below the clearance margin, so that the robot drives through the
    /// narrowest doorway it plans through, slowly (see `slow_zone_m`).
    pub guard_margin_m: f64,

    /// The goal is reached within this distance.
    pub goal_tolerance_m: f64,
    /// A goal in an impassable cell is moved to the nearest passable cell within this distance;
    /// when there is none, the goal is unreachable.
    pub goal_search_radius_m: f64,
    /// A heading counts as reached within this angle...
    pub heading_tolerance_deg: f64,
    /// ...held for this long (the 5 Hz camera takes at least one frame).
    pub heading_hold_s: f64,
    /// A heading not reached in this time is skipped.
    pub heading_timeout_s: f64,
    /// The camera head counts as at a view's tilt within this angle (its joint, from odometry).
    pub tilt_tolerance_deg: f64,
    /// The head's rest tilt, radians below the horizontal: `robot.camera.tilt_down_deg`, where
    /// the head points while driving and for a view without a tilt.
    #[serde(skip)]
    pub head_rest_rad: f64,

    /// The smoothed path is resampled at this spacing (0: only the corners).
    pub densify_step_m: f64,
    /// When the robot starts inside the inflation zone (it drifted close to a wall), cells within
    /// this distance of it are usable if their distance to obstacles is at least
    /// `robot_radius_m + escape_clearance_m` (or no less than the robot's own).
    pub escape_radius_m: f64,
    pub escape_clearance_m: f64,
    /// A robot farther than this from its path gets a new one.
    pub max_path_deviation_m: f64,
    /// When a replan for a goal that had a path fails, the robot waits this long for the map to
    /// open again before it reports the goal unreachable.
    pub blocked_wait_s: f64,

    /// Stuck: the remaining path length did not decrease by `stuck_progress_m` in
    /// `stuck_window_s` while driving. The navigator then replans up to `stuck_replans` times,
    /// and reports STUCK after that.
    pub stuck_window_s: f64,
    pub stuck_progress_m: f64,
    pub stuck_replans: u32,
}

impl Default for NavigatorConfig {
    fn default() -> Self {
        NavigatorConfig {
            free_at: RobotDescription::DEFAULT.occupancy.free_at,
            occupied_at: RobotDescription::DEFAULT.occupancy.occupied_at,
            unknown_is_passable: false,
            robot_radius_m: RobotDescription::DEFAULT.body.radius_m,
            inflation_margin_m: RobotDescription::DEFAULT.body.clearance_margin_m,
            penalty_distance_m: 0.8,
            penalty_weight: 3.0,
            max_linear_mps: 0.5,
            max_angular_radps: 1.0,
            max_linear_acc_mps2: 1.0,
            max_angular_acc_radps2: 2.0,
            control_period_s: 0.05,
            latency_s: 0.15,
            lookahead_min_m: 0.15,
            lookahead_max_m: 0.6,
            lookahead_time_s: 1.2,
            turn_in_place_deg: 40.0,
            turn_resume_deg: 15.0,
            heading_gain: 2.0,
            comfort_decel_fraction: 0.5,
            slow_zone_m: 0.35,
            min_speed_fraction: 0.2,
            guard_margin_m: 0.02,
            goal_tolerance_m: 0.15,
            goal_search_radius_m: 0.5,
            heading_tolerance_deg: 5.0,
            heading_hold_s: 0.4,
            heading_timeout_s: 10.0,
            tilt_tolerance_deg: 1.0,
            head_rest_rad: RobotDescription::DEFAULT.camera.tilt_down_rad(),
            densify_step_m: 0.1,
            escape_radius_m: 0.6,
            escape_clearance_m: 0.01,
            max_path_deviation_m: 0.6,
            blocked_wait_s: 3.0,
            stuck_window_s: 8.0,
            stuck_progress_m: 0.1,
            stuck_replans: 1,
        }
    }
}

/// A configuration value that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("navigator.{field} = {value}: {reason}")]
pub struct ConfigError {
    pub field: &'static str,
    pub value: f64,
    pub reason: &'static str,
}

impl NavigatorConfig {
    /// Takes the body, the clearance margin and the occupancy thresholds from the robot
    /// description.
    pub fn apply_robot(&mut self, robot: &RobotDescription) {
        self.free_at = robot.occupancy.free_at;
        self.occupied_at = robot.occupancy.occupied_at;
        self.robot_radius_m = robot.body.radius_m;
        self.inflation_margin_m = robot.body.clearance_margin_m;
        self.head_rest_rad = robot.camera.tilt_down_rad();
    }

    /// The inflation radius: closer than this to an occupied cell is impassable.
    pub fn inflation_radius_m(&self) -> f64 {
        self.robot_radius_m + self.inflation_margin_m
    }

    /// Checks that every value is usable (positive limits, ordered thresholds).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = [
            ("robot_radius_m", self.robot_radius_m),
            ("max_linear_mps", self.max_linear_mps),
            ("max_angular_radps", self.max_angular_radps),
            ("max_linear_acc_mps2", self.max_linear_acc_mps2),
            ("max_angular_acc_radps2", self.max_angular_acc_radps2),
            ("control_period_s", self.control_period_s),
            ("lookahead_min_m", self.lookahead_min_m),
            ("goal_tolerance_m", self.goal_tolerance_m),
            ("heading_tolerance_deg", self.heading_tolerance_deg),
            ("tilt_tolerance_deg", self.tilt_tolerance_deg),
            ("heading_gain", self.heading_gain),
            ("comfort_decel_fraction", self.comfort_decel_fraction),
            ("stuck_window_s", self.stuck_window_s),
        ];
        for (field, value) in positive {
            if !(value > 0.0 && value.is_finite()) {
                return Err(ConfigError { field, value, reason: "must be positive" });
            }
        }
        let non_negative = [
            ("inflation_margin_m", self.inflation_margin_m),
            ("penalty_distance_m", self.penalty_distance_m),
            ("penalty_weight", self.penalty_weight),
            ("latency_s", self.latency_s),
            ("lookahead_time_s", self.lookahead_time_s),
            ("slow_zone_m", self.slow_zone_m),
            ("min_speed_fraction", self.min_speed_fraction),
            ("guard_margin_m", self.guard_margin_m),
            ("goal_search_radius_m", self.goal_search_radius_m),
            ("heading_hold_s", self.heading_hold_s),
            ("heading_timeout_s", self.heading_timeout_s),
            ("densify_step_m", self.densify_step_m),
            ("escape_radius_m", self.escape_radius_m),
            ("escape_clearance_m", self.escape_clearance_m),
            ("max_path_deviation_m", self.max_path_deviation_m),
            ("blocked_wait_s", self.blocked_wait_s),
            ("stuck_progress_m", self.stuck_progress_m),
        ];
        for (field, value) in non_negative {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(ConfigError { field, value, reason: "must be a finite number >= 0" });
            }
        }
        if self.lookahead_max_m < self.lookahead_min_m {
            return Err(ConfigError {
                field: "lookahead_max_m",
                value: self.lookahead_max_m,
                reason: "must be at least lookahead_min_m",
            });
        }
        if !(0.0..=180.0).contains(&self.turn_in_place_deg) {
            return Err(ConfigError {
                field: "turn_in_place_deg",
                value: self.turn_in_place_deg,
                reason: "must lie in [0, 180]",
            });
        }
        if self.turn_resume_deg > self.turn_in_place_deg || self.turn_resume_deg < 0.0 {
            return Err(ConfigError {
                field: "turn_resume_deg",
                value: self.turn_resume_deg,
                reason: "must be within [0, turn_in_place_deg]",
            });
        }
        if self.comfort_decel_fraction > 1.0 {
            return Err(ConfigError {
                field: "comfort_decel_fraction",
                value: self.comfort_decel_fraction,
                reason: "must be at most 1",
            });
        }
        if self.min_speed_fraction > 1.0 {
            return Err(ConfigError {
                field: "min_speed_fraction",
                value: self.min_speed_fraction,
                reason: "must be at most 1",
            });
        }
        if self.free_at >= self.occupied_at {
            return Err(ConfigError {
                field: "free_at",
                value: f64::from(self.free_at),
                reason: "must be below occupied_at",
            });
        }
        Ok(())
    }
}
