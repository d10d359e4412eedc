//! Scan-to-map matching: a small correlative search on the coarsest level of the map pyramid,
//! then Gauss-Newton refinement from coarse to fine on the bilinearly interpolated map (Hector
//! SLAM's objective, `sum (1 - M(T p))^2 / scan_sigma^2`, plus the odometry prediction as a
//! Gaussian prior, with backtracking when a step does not lower the cost).

use nalgebra::{Matrix3, Vector3};
use vantage_geometry::{Pose2, normalize_angle};

use crate::map::{Level, OccupancyMap};

/// The matcher's parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatcherConfig {
    /// Levels of the map pyramid (the map resolution and each coarser level twice the last).
    pub n_levels: usize,
    /// Gauss-Newton iterations per level, at most.
    pub max_iterations: usize,
    /// Half-width of the correlative search's translation window around the prediction, metres;
    /// 0 searches translation only at the prediction.
    pub search_window_m: f64,
    /// Half-width of the search's rotation window, radians; 0 with a zero translation window
    /// switches the search off.
    pub search_window_rad: f64,
    /// Angle step of the search.
    pub search_step_rad: f64,
    /// A match whose mean map value over the scan's points is below this is rejected, and the
    /// prediction is used instead.
    pub min_score: f64,
    /// The standard deviation of one point's residual `1 - M`, which weighs the scan against
    /// the odometry prior (larger: the odometry counts more). It is larger than the residuals'
    /// scatter because neighbouring beams' residuals are far from independent.
    pub scan_sigma: f64,
}

impl Default for MatcherConfig {
    fn default() -> Self {
        MatcherConfig {
            n_levels: 3,
            max_iterations: 10,
            search_window_m: 0.2,
            search_window_rad: 5f64.to_radians(),
            search_step_rad: 1f64.to_radians(),
            min_score: 0.03,
            scan_sigma: 1.0,
        }
    }
}

/// The prediction as a Gaussian prior: its information (inverse variance) on x, y (per square
/// metre) and yaw (per square radian); zero information switches it off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Prior {
    pub pose: Pose2,
    pub information: [f64; 3],
}

/// What matching found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MatchResult {
    pub pose: Pose2,
    /// The mean fine-level map value over the points at `pose` (0..about 0.94).
    pub score: f64,
    /// Row-major covariance of (x, y, yaw).
    pub covariance: [f64; 9],
}

/// The map value and its gradient (per metre) at a point, bilinearly interpolated between cell
/// centres; zero outside the level.
#[inline]
fn interpolate(level: &Level, table: &[f32], x: f64, y: f64) -> (f64, f64, f64) {
    let g = &level.geometry;
    let u = (x - g.origin[0]) / g.resolution_m - 0.5;
    let v = (y - g.origin[1]) / g.resolution_m - 0.5;
    let (c, r) = (vantage_grid::floor_to_i64(u), vantage_grid::floor_to_i64(v));
    // floor(u) as a float: `c` converted back, or `u` itself when it is whole (that keeps the
    // sign of a zero as `floor` does).
    let whole = |x: f64, i: i64| if i as f64 == x { x } else { i as f64 };
    let (u0, v0) = (whole(u, c), whole(v, r));
    if c < 0 || r < 0 || c + 1 >= g.width as i64 || r + 1 >= g.height as i64 {
        return (0.0, 0.0, 0.0);
    }
    let (fu, fv) = (u - u0, v - v0);
    let i = r as usize * g.width + c as usize;
    let cells = &level.cells;
    let at = |j: usize| f64::from(table[usize::from(cells[j])]);
    let (m00, m10, m01, m11) = (at(i), at(i + 1), at(i + g.width), at(i + g.width + 1));
    let value = (1.0 - fv) * ((1.0 - fu) * m00 + fu * m10) + fv * ((1.0 - fu) * m01 + fu * m11);
    let du = (1.0 - fv) * (m10 - m00) + fv * (m11 - m01);
    let dv = (1.0 - fu) * (m01 - m00) + fu * (m11 - m10);
    (value, du / g.resolution_m, dv / g.resolution_m)
}

/// The mean interpolated value of the points at `pose` on a level.
fn mean_value(level: &Level, table: &[f32], points: &[[f64; 2]], pose: &Pose2) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let (s, c) = pose.yaw.sin_cos();
    let sum: f64 = points
        .iter()
        .map(|p| interpolate(level, table, pose.x + c * p[0] - s * p[1], pose.y + s * p[0] + c * p[1]).0)
        .sum();
    sum / points.len() as f64
}

/// The exhaustive search of the window around `predicted` on one level: rotations by
/// `step_rad`, translations by whole cells, scored by the nearest cell's value. Ties go to the
/// candidate found first, and candidates are visited outward from the prediction.
fn correlative_search(
    level: &Level,
    table: &[f32],
    points: &[[f64; 2]],
    predicted: &Pose2,
    config: &MatcherConfig,
) -> Pose2 {
    let g = &level.geometry;
    let n_t = (config.search_window_m / g.resolution_m).ceil().max(0.0) as i64;
    let step = config.search_step_rad.max(1e-4);
    let n_r = (config.search_window_rad / step).ceil().max(0.0) as i64;
    let (w, h) = (g.width as i64, g.height as i64);
    let mut offsets: Vec<(i64, i64)> = (-n_t..=n_t).flat_map(|dy| (-n_t..=n_t).map(move |dx| (dx, dy))).collect();
    offsets.sort_by_key(|&(dx, dy)| dx * dx + dy * dy);
    let mut rotations: Vec<i64> = (-n_r..=n_r).collect();
    rotations.sort_by_key(|k| k.abs());
    let mut cells: Vec<(i64, i64)> = Vec::with_capacity(points.len());
    let mut best = (f64::NEG_INFINITY, *predicted);
    for k in rotations {
        let yaw = predicted.yaw + k as f64 * step;
        let (s, c) = yaw.sin_cos();
        cells.clear();
        cells.extend(points.iter().map(|p| {
            g.world_to_cell_unchecked([predicted.x + c * p[0] - s * p[1], predicted.y + s * p[0] + c * p[1]])
        }));
        for &(dx, dy) in &offsets {
            let mut sum = 0.0f32;
            for &(col, row) in &cells {
                let (col, row) = (col + dx, row + dy);
                if col >= 0 && row >= 0 && col < w && row < h {
                    sum += table[usize::from(level.cells[(row * w + col) as usize])];
                }
            }
            let score = f64::from(sum);
            if score > best.0 + 1e-6 {
                let p =
                    Pose2::new(predicted.x + dx as f64 * g.resolution_m, predicted.y + dy as f64 * g.resolution_m, yaw);
                best = (score, p);
            }
        }
    }
    best.1
}

/// The cost of the points at `pose` on a level, with the normal equations of a Gauss-Newton
/// step: `(cost, H, b)` with the step solving `H d = b`.
fn linearize(
    level: &Level,
    table: &[f32],
    points: &[[f64; 2]],
    pose: &Pose2,
    prior: &Prior,
    config: &MatcherConfig,
) -> (f64, Matrix3<f64>, Vector3<f64>) {
    let (s, c) = pose.yaw.sin_cos();
    let mut h = Matrix3::zeros();
    let mut b = Vector3::zeros();
    let mut cost = 0.0;
    for p in points {
        let (rx, ry) = (c * p[0] - s * p[1], s * p[0] + c * p[1]);
        let (m, dx, dy) = interpolate(level, table, pose.x + rx, pose.y + ry);
        let e = 1.0 - m;
        cost += e * e;
        if dx == 0.0 && dy == 0.0 {
            continue;
        }
        let j = Vector3::new(dx, dy, -dx * ry + dy * rx);
        h += j * j.transpose();
        b += j * e;
    }
    // The prior in units of the scan's cost.
    let s2 = config.scan_sigma * config.scan_sigma;
    let (wt, wr) = (prior.information[0] * s2, prior.information[2] * s2);
    let p = &prior.pose;
    let d = Vector3::new(pose.x - p.x, pose.y - p.y, normalize_angle(pose.yaw - p.yaw));
    cost += wt * (d.x * d.x + d.y * d.y) + wr * d.z * d.z;
    h[(0, 0)] += wt;
    h[(1, 1)] += wt;
    h[(2, 2)] += wr;
    b -= Vector3::new(wt * d.x, wt * d.y, wr * d.z);
    (cost, h, b)
}

fn apply(pose: &Pose2, step: &Vector3<f64>) -> Pose2 {
    Pose2::new(pose.x + step.x, pose.y + step.y, pose.yaw + step.z)
}

/// Gauss-Newton on one level from `start`. Returns the pose and its cost.
fn refine(
    level: &Level,
    table: &[f32],
    points: &[[f64; 2]],
    start: Pose2,
    prior: &Prior,
    config: &MatcherConfig,
) -> (Pose2, f64) {
    let res = level.geometry.resolution_m;
    let mut pose = start;
    let (mut best_cost, mut h, mut b) = linearize(level, table, points, &pose, prior, config);
    for _ in 0..config.max_iterations {
        let Some(step) = h.cholesky().map(|ch| ch.solve(&b)) else {
            break;
        };
        // A step longer than a cell or 0.2 rad leaves the region where the linearisation holds.
        let scale = (res / step.x.hypot(step.y).max(1e-12)).min(0.2 / step.z.abs().max(1e-12)).min(1.0);
        let mut step = step * scale;
        let mut accepted = false;
        for _ in 0..4 {
            let candidate = apply(&pose, &step);
            let (cost, h2, b2) = linearize(level, table, points, &candidate, prior, config);
            if cost <= best_cost {
                (pose, best_cost, h, b) = (candidate, cost, h2, b2);
                accepted = true;
                break;
            }
            step *= 0.5;
        }
        if !accepted || (step.x.hypot(step.y) < 1e-4 * res && step.z.abs() < 1e-5) {
            break;
        }
    }
    (pose, best_cost)
}

/// Matches robot-frame `points` against the map, starting from the prior's pose. The
/// correlative search's best pose is a second start; of the two refined poses the one with the
/// lower cost wins.
pub(crate) fn match_scan(
    map: &OccupancyMap,
    points: &[[f64; 2]],
    prior: &Prior,
    config: &MatcherConfig,
) -> MatchResult {
    let levels = map.levels();
    let table = map.match_table();
    let predicted = prior.pose;
    let mut candidates = vec![predicted];
    if config.search_window_m > 0.0 || config.search_window_rad > 0.0 {
        let coarsest = &levels[levels.len() - 1];
        let found = correlative_search(coarsest, table, points, &predicted, config);
        if found != predicted {
            candidates.push(found);
        }
    }
    let mut best: Option<(f64, Pose2)> = None;
    for start in candidates {
        let (mut pose, mut cost) = (start, f64::INFINITY);
        for level in levels.iter().rev() {
            (pose, cost) = refine(level, table, points, pose, prior, config);
        }
        if best.is_none_or(|(c, _)| cost < c) {
            best = Some((cost, pose));
        }
    }
    let pose = best.map_or(predicted, |(_, p)| p);
    MatchResult {
        pose,
        score: mean_value(&levels[0], table, points, &pose),
        covariance: covariance(&levels[0], table, points, &pose, prior, config),
    }
}

/// The Gauss-Newton estimate of the covariance at the solution: the residual variance times
/// the inverse of the normal matrix.
fn covariance(
    level: &Level,
    table: &[f32],
    points: &[[f64; 2]],
    pose: &Pose2,
    prior: &Prior,
    config: &MatcherConfig,
) -> [f64; 9] {
    // The normal matrix is in units of the scan's cost, whose residuals have variance
    // `scan_sigma^2`.
    let (_, h, _) = linearize(level, table, points, pose, prior, config);
    let inv = h.try_inverse().unwrap_or_else(|| Matrix3::identity() * 1e6);
    let cov = inv * (config.scan_sigma * config.scan_sigma);
    let mut out = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            out[r * 3 + c] = cov[(r, c)];
        }
    }
    out
}
