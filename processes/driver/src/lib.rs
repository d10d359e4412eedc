//! A waypoint driver: follows a route of waypoints using a pose (in the drive pipeline, the
//! ground truth). It is a test tool that stands where the planner and navigator will stand: it
//! makes the simulator, the sensors and the launcher testable on a known trajectory.
//!
//! The controller turns in place toward the next waypoint when the heading error is large, and
//! otherwise drives forward with a speed that falls off near the waypoint and with the heading
//! error, steering proportionally to the heading error.

use serde::Deserialize;
use vantage_geometry::{Pose2, normalize_angle};

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DriverConfig {
    pub max_linear_mps: f64,
    pub max_angular_radps: f64,
    /// A waypoint counts as reached within this distance.
    pub reach_tolerance_m: f64,
    /// Above this heading error the robot turns in place.
    pub turn_in_place_rad: f64,
    /// Angular velocity per radian of heading error.
    pub heading_gain: f64,
    /// The speed falls off linearly within this distance of the waypoint.
    pub slow_down_m: f64,
    /// The route; when absent, the environment's default route.
    pub route: Option<Vec<[f64; 2]>>,
    /// Passes over the route, every other one backwards along the same waypoints (so a pass
    /// never cuts from the last waypoint to the first); 0: until the run's time limit (a soak).
    pub passes: u32,
}

impl Default for DriverConfig {
    fn default() -> Self {
        DriverConfig {
            max_linear_mps: 0.4,
            max_angular_radps: 1.0,
            reach_tolerance_m: 0.15,
            turn_in_place_rad: 0.5,
            heading_gain: 2.0,
            slow_down_m: 0.4,
            route: None,
            passes: 1,
        }
    }
}

impl DriverConfig {
    /// Checks every value; the error names the key as the configuration file writes it.
    pub fn validate(&self) -> Result<(), vantage_robot::ConfigError> {
        use vantage_robot::check::{finite, positive};
        positive("max_linear_mps", self.max_linear_mps)?;
        positive("max_angular_radps", self.max_angular_radps)?;
        positive("reach_tolerance_m", self.reach_tolerance_m)?;
        vantage_robot::check::within("turn_in_place_rad", self.turn_in_place_rad, 0.0, std::f64::consts::PI)?;
        positive("heading_gain", self.heading_gain)?;
        positive("slow_down_m", self.slow_down_m)?;
        for (i, p) in self.route.iter().flatten().enumerate() {
            finite(&format!("route[{i}][0]"), p[0])?;
            finite(&format!("route[{i}][1]"), p[1])?;
        }
        Ok(())
    }
}

/// One control output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveCommand {
    pub linear_mps: f64,
    pub angular_radps: f64,
    /// How many waypoints are reached so far.
    pub n_reached: usize,
    /// The whole route is driven.
    pub done: bool,
}

#[derive(Debug, Clone)]
pub struct RouteFollower {
    config: DriverConfig,
    route: Vec<[f64; 2]>,
    next: usize,
    /// Passes finished (the route is reversed after each).
    passes_done: u32,
    /// Waypoints reached over all passes.
    reached: usize,
}

impl RouteFollower {
    pub fn new(config: &DriverConfig, route: Vec<[f64; 2]>) -> RouteFollower {
        RouteFollower { config: config.clone(), route, next: 0, passes_done: 0, reached: 0 }
    }

    pub fn route(&self) -> &[[f64; 2]] {
        &self.route
    }

    /// The command for the robot at `pose`.
    pub fn step(&mut self, pose: &Pose2) -> DriveCommand {
        let c = &self.config;
        loop {
            while let Some(wp) = self.route.get(self.next) {
                if (wp[0] - pose.x).hypot(wp[1] - pose.y) > c.reach_tolerance_m {
                    break;
                }
                self.next += 1;
                self.reached += 1;
            }
            let more = c.passes == 0 || self.passes_done + 1 < c.passes;
            if self.next < self.route.len() || !more || self.route.len() < 2 {
                break;
            }
            // The next pass goes back along the same waypoints, from the one just reached.
            self.passes_done += 1;
            self.route.reverse();
            self.next = 1;
        }
        let Some(wp) = self.route.get(self.next) else {
            return DriveCommand { linear_mps: 0.0, angular_radps: 0.0, n_reached: self.reached, done: true };
        };
        let (dx, dy) = (wp[0] - pose.x, wp[1] - pose.y);
        let distance = dx.hypot(dy);
        let error = normalize_angle(dy.atan2(dx) - pose.yaw);
        let angular = (c.heading_gain * error).clamp(-c.max_angular_radps, c.max_angular_radps);
        let linear = if error.abs() > c.turn_in_place_rad {
            0.0
        } else {
            let approach = (distance / c.slow_down_m).clamp(0.25, 1.0);
            c.max_linear_mps * approach * error.cos().max(0.0)
        };
        DriveCommand { linear_mps: linear, angular_radps: angular, n_reached: self.reached, done: false }
    }
}

/// An error in a route file, naming the file and the line (`FILE:LINE: message`; line 0, shown
/// as `FILE: message`, when the file has no waypoint at all).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}{}: {message}", if *line == 0 { String::new() } else { format!(":{line}") })]
pub struct RouteError {
    pub file: String,
    pub line: usize,
    pub message: String,
}

/// Parses a route file: one waypoint `x,y` (metres) a line; blank lines and `#` comments skipped.
pub fn parse_route_csv(text: &str, file: &str) -> Result<Vec<[f64; 2]>, RouteError> {
    let mut route = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let err = |message: String| RouteError { file: file.to_string(), line: i + 1, message };
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != 2 {
            return Err(err(format!("expected `x,y`, found {} fields in {line:?}", fields.len())));
        }
        let mut xy = [0.0; 2];
        for (k, f) in fields.iter().enumerate() {
            xy[k] = f
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(format!("{} = {f:?} is not a finite number", ["x", "y"][k])))?;
        }
        route.push(xy);
    }
    if route.is_empty() {
        return Err(RouteError { file: file.to_string(), line: 0, message: "the route has no waypoints".into() });
    }
    Ok(route)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integrates unicycle kinematics at 20 Hz.
    fn drive(follower: &mut RouteFollower, start: Pose2, max_steps: usize) -> (Pose2, DriveCommand, usize) {
        let mut pose = start;
        let dt = 0.05;
        for step in 0..max_steps {
            let cmd = follower.step(&pose);
            if cmd.done {
                return (pose, cmd, step);
            }
            let yaw = pose.yaw + cmd.angular_radps * dt;
            pose = Pose2::new(pose.x + cmd.linear_mps * dt * yaw.cos(), pose.y + cmd.linear_mps * dt * yaw.sin(), yaw);
        }
        (pose, follower.step(&pose), max_steps)
    }

    #[test]
    fn follower_drives_a_square_route_to_the_end() {
        let route = vec![[2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [0.0, 0.0]];
        let mut f = RouteFollower::new(&DriverConfig::default(), route);
        let (pose, cmd, steps) = drive(&mut f, Pose2::new(0.0, 0.0, 0.0), 10_000);
        assert!(cmd.done, "not done after {steps} steps at {pose:?}");
        assert_eq!(cmd.n_reached, 4);
        assert!(pose.x.hypot(pose.y) <= 0.15 + 1e-9, "{pose:?}");
        // 8 m at 0.4 m/s plus four turns: well under a minute of simulated time.
        assert!(steps < 60 * 20, "{steps} steps");
    }

    #[test]
    fn passes_go_back_and_forth_along_the_route_and_zero_never_ends() {
        let route = vec![[2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        let three = DriverConfig { passes: 3, ..DriverConfig::default() };
        let mut f = RouteFollower::new(&three, route.clone());
        let (pose, cmd, _) = drive(&mut f, Pose2::new(0.0, 0.0, 0.0), 100_000);
        // Out, back, out again: three waypoints, then two, then two; it ends at the far end.
        assert!(cmd.done && cmd.n_reached == 7, "{cmd:?}");
        assert!((pose.x - 0.0).hypot(pose.y - 2.0) <= 0.15 + 1e-9, "{pose:?}");
        let forever = DriverConfig { passes: 0, ..DriverConfig::default() };
        let mut f = RouteFollower::new(&forever, route);
        let (_, cmd, steps) = drive(&mut f, Pose2::new(0.0, 0.0, 0.0), 20 * 600);
        assert!(!cmd.done && steps == 20 * 600 && cmd.n_reached > 20, "{cmd:?}");
    }

    #[test]
    fn follower_turns_in_place_when_facing_away() {
        let mut f = RouteFollower::new(&DriverConfig::default(), vec![[-3.0, 0.0]]);
        let cmd = f.step(&Pose2::new(0.0, 0.0, 0.0));
        assert_eq!(cmd.linear_mps, 0.0);
        assert!(cmd.angular_radps.abs() > 0.9);
    }

    #[test]
    fn route_file_errors_name_the_line() {
        assert_eq!(parse_route_csv("# x,y\n1,2\n\n3.5, 4\n", "r.csv"), Ok(vec![[1.0, 2.0], [3.5, 4.0]]));
        let e = parse_route_csv("1,2\n1;2\n", "r.csv").expect_err("bad line");
        assert_eq!(e.to_string(), "r.csv:2: expected `x,y`, found 1 fields in \"1;2\"");
        let e = parse_route_csv("1,nan\n", "r.csv").expect_err("nan");
        assert_eq!(e.line, 1);
        assert!(e.message.contains("y = \"nan\""), "{e}");
        // Found by the fuzz tests (`tests/tests/fuzz.rs`): this error showed a line 0.
        assert_eq!(
            parse_route_csv("# nothing\n", "r.csv").expect_err("empty").to_string(),
            "r.csv: the route has no waypoints"
        );
    }

    #[test]
    fn bad_driver_values_are_rejected_by_key() {
        type Spoil = fn(&mut DriverConfig);
        let cases: &[(&str, Spoil)] = &[
            ("max_linear_mps = 0", |c| c.max_linear_mps = 0.0),
            ("max_angular_radps = -1", |c| c.max_angular_radps = -1.0),
            ("reach_tolerance_m = 0", |c| c.reach_tolerance_m = 0.0),
            ("turn_in_place_rad = 4", |c| c.turn_in_place_rad = 4.0),
            ("heading_gain = NaN", |c| c.heading_gain = f64::NAN),
            ("slow_down_m = -1", |c| c.slow_down_m = -1.0),
            ("route[1][0] = inf", |c| c.route = Some(vec![[0.0, 0.0], [f64::INFINITY, 1.0]])),
        ];
        DriverConfig::default().validate().expect("the defaults are valid");
        for (expected, spoil) in cases {
            let mut c = DriverConfig::default();
            spoil(&mut c);
            let e = c.validate().expect_err(expected).to_string();
            assert!(e.starts_with(expected), "{e} (expected {expected})");
        }
    }
}
