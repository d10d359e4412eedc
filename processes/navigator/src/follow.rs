//! Path following: the robot's progress along the path, the pure-pursuit control law with its
//! speed limits, the acceleration limiter and the safety check on the braking arc.

use crate::NavigatorConfig;
use crate::costmap::CostMap;
use vantage_geometry::{Pose2, normalize_angle, point_distance};

/// A path with its cumulative lengths and the segment the robot was last seen on.
#[derive(Debug, Clone)]
pub(crate) struct Track {
    pub points: Vec<[f64; 2]>,
    cum_m: Vec<f64>,
    seg: usize,
}

/// How far ahead of the last segment [`Track::project`] looks for the robot.
const PROJECT_WINDOW_M: f64 = 2.0;

impl Track {
    pub fn new(points: Vec<[f64; 2]>) -> Track {
        let mut cum_m = Vec::with_capacity(points.len());
        let mut total = 0.0;
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                total += point_distance(points[i - 1], *p);
            }
            cum_m.push(total);
        }
        Track { points, cum_m, seg: 0 }
    }

    pub fn length_m(&self) -> f64 {
        self.cum_m.last().copied().unwrap_or(0.0)
    }

    pub fn end(&self) -> [f64; 2] {
        self.points.last().copied().unwrap_or([f64::NAN, f64::NAN])
    }

    /// The segment the robot was last projected on.
    pub fn segment(&self) -> usize {
        self.seg
    }

    /// Projects `p` on the path, searching forward from the last segment (progress never goes
    /// back): the arc length of the projection and the distance from `p` to it.
    pub fn project(&mut self, p: [f64; 2]) -> (f64, f64) {
        if self.points.len() < 2 {
            return (0.0, self.points.first().map_or(0.0, |q| point_distance(*q, p)));
        }
        let s_from = self.cum_m[self.seg];
        let mut best = (f64::INFINITY, self.seg, 0.0);
        for k in self.seg..self.points.len() - 1 {
            if self.cum_m[k] > s_from + PROJECT_WINDOW_M {
                break;
            }
            let (a, b) = (self.points[k], self.points[k + 1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = dx * dx + dy * dy;
            let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let q = [a[0] + t * dx, a[1] + t * dy];
            let d = point_distance(p, q);
            if d < best.0 {
                best = (d, k, t * len2.sqrt());
            }
        }
        self.seg = best.1;
        (self.cum_m[best.1] + best.2, best.0)
    }

    /// The point at arc length `s` (clamped to the path).
    pub fn point_at(&self, s: f64) -> [f64; 2] {
        let n = self.points.len();
        if n < 2 || s >= self.length_m() {
            return self.end();
        }
        let k = self.cum_m.partition_point(|c| *c <= s).clamp(1, n - 1) - 1;
        let (a, b) = (self.points[k], self.points[k + 1]);
        let len = self.cum_m[k + 1] - self.cum_m[k];
        let t = if len > 0.0 { ((s - self.cum_m[k]) / len).clamp(0.0, 1.0) } else { 0.0 };
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    }
}

/// What the control law wants before the limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Desired {
    /// Come to a standstill.
    Stop,
    /// Turn in place at this rate (the linear speed brakes to zero).
    Turn(f64),
    /// Drive forward at this speed on an arc of this curvature (1/m, counter-clockwise positive).
    Arc { speed_mps: f64, curvature: f64 },
}

/// The turn rate towards a heading error: proportional, and no faster than what can still stop
/// at the target with the comfortable deceleration.
pub(crate) fn turn_rate(config: &NavigatorConfig, error_rad: f64) -> f64 {
    let decel = config.comfort_decel_fraction * config.max_angular_acc_radps2;
    let rate = (config.heading_gain * error_rad.abs())
        .min((2.0 * decel * error_rad.abs()).sqrt())
        .min(config.max_angular_radps);
    rate.copysign(error_rad)
}

/// Whether the robot turns in place instead of driving an arc, with hysteresis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) enum TurnLatch {
    #[default]
    Off,
    /// Turning in place until the heading error is below this.
    Until(f64),
}

/// Pure pursuit towards the lookahead point on `track` at arc length `s` ahead of the robot.
pub(crate) fn pursue(
    config: &NavigatorConfig,
    cm: &CostMap,
    pose: &Pose2,
    track: &Track,
    s: f64,
    speed_now: f64,
    latch: &mut TurnLatch,
) -> Desired {
    let here = [pose.x, pose.y];
    let lookahead = (config.lookahead_time_s * speed_now.abs()).clamp(config.lookahead_min_m, config.lookahead_max_m);
    let end = track.end();
    let d_goal = point_distance(here, end);
    let target = if d_goal <= lookahead { end } else { track.point_at(s + lookahead) };
    let d_target = point_distance(here, target).max(1e-6);
    let alpha = normalize_angle((target[1] - pose.y).atan2(target[0] - pose.x) - pose.yaw);

    let tip = config.turn_in_place_deg.to_radians();
    *latch = match *latch {
        TurnLatch::Until(resume) if alpha.abs() < resume => TurnLatch::Off,
        TurnLatch::Off if alpha.abs() > tip => TurnLatch::Until(config.turn_resume_deg.to_radians()),
        other => other,
    };
    if *latch != TurnLatch::Off {
        return Desired::Turn(turn_rate(config, alpha));
    }

    let curvature = 2.0 * alpha.sin() / d_target;
    let mut speed = config.max_linear_mps;
    // Stop at the goal: the remaining path at the comfortable deceleration, with a crawl floor so
    // that the robot always reaches the tolerance disk.
    let decel = config.comfort_decel_fraction * config.max_linear_acc_mps2;
    let to_stop = (track.length_m() - s).max(d_goal) - 0.5 * config.goal_tolerance_m;
    speed = speed.min((2.0 * decel * to_stop.max(0.0)).sqrt().max(0.05));
    // Follow the arc within the turn-rate limit.
    if curvature.abs() > 1e-9 {
        speed = speed.min(config.max_angular_radps / curvature.abs());
    }
    // Slow down as the heading error approaches the turn-in-place angle.
    speed *= 1.0 - 0.6 * (alpha.abs() / tip).min(1.0);
    // Slow down near obstacles, here and a little ahead.
    let clear = cm.dist_at(here).min(cm.dist_at(track.point_at(s + 0.3)));
    let guard = config.robot_radius_m + config.guard_margin_m;
    let frac = if config.slow_zone_m > 0.0 { (clear - guard) / config.slow_zone_m } else { 1.0 };
    speed *= frac.clamp(config.min_speed_fraction, 1.0);
    Desired::Arc { speed_mps: speed, curvature }
}

/// `current` moved towards `target` by at most `max_step`.
pub(crate) fn approach(current: f64, target: f64, max_step: f64) -> f64 {
    let diff = target - current;
    if diff.abs() <= max_step { target } else { current + max_step.copysign(diff) }
}

/// The point at arc length `s` along a circle of curvature `kappa` from `pose`.
fn arc_point(pose: &Pose2, s: f64, kappa: f64) -> [f64; 2] {
    if kappa.abs() < 1e-6 {
        return [pose.x + s * pose.yaw.cos(), pose.y + s * pose.yaw.sin()];
    }
    let th = pose.yaw + kappa * s;
    [pose.x + (th.sin() - pose.yaw.sin()) / kappa, pose.y - (th.cos() - pose.yaw.cos()) / kappa]
}

/// Whether driving `(v, w)` for the latency and then braking at the full deceleration keeps the
/// robot `robot_radius + guard_margin` from occupied cells, or at least no closer than it is.
///
/// Distances are between cell centres, so moving along an obstacle at a constant true distance
/// can lower them by up to a cell. Inside the guard band such a step is allowed as long as it
/// stays at least `robot_radius + escape_clearance` away, the clearance the planner's escape
/// paths keep; otherwise the robot could not follow a path out of the band.
pub(crate) fn motion_is_safe(config: &NavigatorConfig, cm: &CostMap, pose: &Pose2, v: f64, w: f64) -> bool {
    if v <= 1e-6 {
        return true;
    }
    let kappa = w / v;
    let reach = v * (config.latency_s + config.control_period_s) + v * v / (2.0 * config.max_linear_acc_mps2) + 0.02;
    let guard = config.robot_radius_m + config.guard_margin_m;
    let floor = config.robot_radius_m + config.escape_clearance_m;
    let now = cm.dist_at([pose.x, pose.y]);
    let quantum = cm.geometry.resolution_m;
    let step = 0.5 * cm.geometry.resolution_m;
    let n = (reach / step).ceil().max(1.0) as usize;
    (1..=n).all(|k| {
        let d = cm.dist_at(arc_point(pose, reach * k as f64 / n as f64, kappa));
        d >= guard || d >= now - 1e-6 || (d >= floor && d >= now - quantum - 1e-6)
    })
}

/// The command a desire becomes: within the velocity and acceleration limits of the last
/// command, and, when driving forward, slowed down (as much as the deceleration allows) until
/// the braking arc is safe. Returns the command and whether the safety check cut the speed.
pub(crate) fn command(
    config: &NavigatorConfig,
    cm: Option<&CostMap>,
    pose: &Pose2,
    desired: Desired,
    last: (f64, f64),
) -> ((f64, f64), bool) {
    let dt = config.control_period_s;
    let dv = config.max_linear_acc_mps2 * dt;
    let dw = config.max_angular_acc_radps2 * dt;
    let (v_max, w_max) = (config.max_linear_mps, config.max_angular_radps);
    let v_prev = last.0.clamp(-v_max, v_max);
    let w_prev = last.1.clamp(-w_max, w_max);
    let v_floor = approach(v_prev, 0.0, dv);
    let limit_w = |w: f64| approach(w_prev, w.clamp(-w_max, w_max), dw);
    match desired {
        Desired::Stop => ((v_floor, limit_w(0.0)), false),
        Desired::Turn(w) => ((v_floor, limit_w(w)), false),
        Desired::Arc { speed_mps, curvature } => {
            let v = approach(v_prev, speed_mps.clamp(0.0, v_max), dv);
            let Some(cm) = cm else {
                return ((v, limit_w(curvature * v)), false);
            };
            // Candidates from the wanted speed down to the hardest braking, in eight steps.
            let lowest = v_floor.min(v);
            for k in 0..=8 {
                let vk = v + (lowest - v) * f64::from(k) / 8.0;
                let wk = limit_w(curvature * vk);
                if motion_is_safe(config, cm, pose, vk, wk) {
                    return ((vk, wk), k > 0);
                }
            }
            ((lowest, limit_w(curvature * lowest)), true)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_moves_forward_and_point_at_interpolates() {
        let mut t = Track::new(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]);
        assert_eq!(t.length_m(), 2.0);
        let (s, d) = t.project([0.5, 0.1]);
        assert!((s - 0.5).abs() < 1e-12 && (d - 0.1).abs() < 1e-12);
        let (s, _) = t.project([1.1, 0.5]);
        assert!((s - 1.5).abs() < 1e-12);
        assert_eq!(t.segment(), 1);
        // Progress never goes back to the first segment.
        let (s, _) = t.project([0.2, 0.0]);
        assert!(s >= 1.0);
        assert_eq!(t.point_at(0.25), [0.25, 0.0]);
        assert_eq!(t.point_at(1.5), [1.0, 0.5]);
        assert_eq!(t.point_at(9.0), [1.0, 1.0]);
    }

    #[test]
    fn turn_rate_is_proportional_and_bounded() {
        let c = NavigatorConfig::default();
        assert_eq!(turn_rate(&c, 0.0), 0.0);
        assert!((turn_rate(&c, 0.01) - 0.02).abs() < 1e-12);
        assert_eq!(turn_rate(&c, 3.0), 1.0);
        assert_eq!(turn_rate(&c, -3.0), -1.0);
    }

    #[test]
    fn arc_points_lie_on_the_circle() {
        let pose = Pose2::new(1.0, 2.0, 0.3);
        let kappa = 0.5;
        let centre = [1.0 - 0.3f64.sin() / kappa, 2.0 + 0.3f64.cos() / kappa];
        for s in [0.0, 0.5, 1.0, 3.0] {
            let p = arc_point(&pose, s, kappa);
            assert!((point_distance(p, centre) - 1.0 / kappa).abs() < 1e-9);
        }
        let p = arc_point(&pose, 1.0, 0.0);
        assert!((point_distance(p, [1.0, 2.0]) - 1.0).abs() < 1e-12);
    }
}
