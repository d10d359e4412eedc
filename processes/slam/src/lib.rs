//! 2D SLAM from a planar laser and odometry, and a 3D voxel map from depth images.
//!
//! Architecture invariant: pure logic. No IPC, no wall clock, no globals: [`Slam::step`] takes a
//! borrowed scan ([`ScanView`]), the odometry pose and the scan's stamp, and returns the pose
//! estimate; the occupancy grid, the voxel map and the map files are read from [`Slam`] when
//! the caller wants them. The scan's geometry (beam count, first angle, increment, range limits,
//! "no return") comes with every scan, so the simulated 720-beam 360 degree laser and a 180-beam
//! 180 degree SICK (the Intel log) run through the same code.
//!
//! # The map
//!
//! A log-odds occupancy grid at 0.05 m (hit +0.85, miss -0.4, clamped to [-2, 3.5]) with
//! free-space ray tracing (Bresenham, [`vantage_grid::trace_line`]); one scan updates a cell at
//! most once, hits before misses, so grazing beams do not erode walls. The grid starts as a
//! 20 m square centred on the first pose and grows in 6.4 m chunks when a scan reaches beyond
//! it, up to 100 m x 100 m (2000 x 2000 cells, the `OccupancyGrid` message's capacity). At that
//! size the never observed cells on the far side make room (the first square's half behind the
//! start of a 100 m corridor); beams beyond an observed 100 m are clipped at the edge. Next to
//! it, the same scans update a 0.10 m and a 0.20 m grid: the pyramid the matcher descends (the
//! `map` module). A scan is integrated on a thread of its own while the caller goes on; the next
//! scan and every reader of the map wait for it, so the results are those of integrating in turn.
//!
//! # The matcher, and why
//!
//! Scan-to-map Gauss-Newton on the bilinearly interpolated map, coarse to fine over the
//! three levels (Hector SLAM's formulation: minimise `sum (1 - M(T p_i))^2`, where `M` is
//! `max(0, 2 p - 1)` of the occupancy probability `p`, so free and unknown cells do not attract
//! points), preceded by a small correlative search on the coarsest level (+-0.2 m, +-5 degrees,
//! 1 degree steps) whose winner is refined as a second start; the refined pose with the lower
//! cost wins. The odometry prediction enters as a Gaussian prior whose standard deviations
//! follow the odometry's noise model (5 % of the step's translation and rotation, with floors of
//! 1 mm and 0.05 degrees), weighed against the scan by `scan_sigma`.
//!
//! Why this and not the alternatives:
//! - A map that the matcher reads directly needs no derived structure. A likelihood field or a
//!   distance transform must be recomputed where the map changed (a full 400 x 400 transform
//!   alone costs about the 2 ms budget); the pyramid costs 1.75 ray traces per scan instead.
//! - Gauss-Newton on interpolated values gives sub-cell poses: a pure correlative matcher is
//!   limited to its grid of candidates (a cell and a fraction of a degree) unless it is refined
//!   anyway. The correlative search is there for robustness when the prediction is off by more
//!   than the fine level's basin, and costs little on the coarsest level.
//! - Point-to-line ICP against the map would need the map's points and normals, and matches
//!   scan to scan rather than to everything seen so far.
//! - The odometry prior is what a probabilistic filter does with odometry, and it matters on
//!   the Intel log: its reference poses (GMapping's) are not as consistent with the raw scans as
//!   pure scan matching is (our scan-matched relative poses align consecutive scans better than
//!   the reference in 80 % of the pairs), so scan matching alone disagrees with the reference by
//!   about 3 cm per step, while the fused estimate agrees to 1.6 cm.
//!
//! There is no loop closure: the whole map is the reference of every match, which pulls a robot
//! back onto what it mapped before as long as the drift is within the matcher's basin.
//!
//! Measured (release, `cargo test --release -p vantage-slam -- --nocapture`):
//! - Environment A, default route, 120 s, default odometry noise, 5 seeds: ATE 3-4 mm (0.4 cm
//!   without alignment), odometry 5-21 cm (11-41 cm unaligned); free-space IoU 0.989.
//!   Environments B, C, D: 3-4 mm.
//! - Intel log, 5 % odometry noise, 10 seeds: relative error 1.56-1.75 cm and 0.31-0.35
//!   degrees per scan (odometry 2.4 cm and 0.67-0.75 degrees), ATE 0.06-0.20 m (odometry
//!   1.3-6.8 m).
//! - One 720-beam scan (match and update) on a 400 x 400 grid: median 0.55-0.8 ms (the `slam`
//!   bench in `perf/`, on a loaded two-core machine); a 160 x 120 depth image: 0.35 ms.
//! - Not done well: scans only (no odometry) on the Intel log, whose steps are 0.55 m and 18
//!   degrees on average: corridors alias, ATE about 13 m.
//!
//! # The 3D map
//!
//! Depth images are back-projected at the camera pose the caller computes from the estimate
//! (mount frame x forward, y left, z up; optical frame x right, y down, z forward) into a hash
//! map of 0.05 m voxels with point counts, bounded in size, written as a binary PLY
//! ([`voxels`]). Nothing published depends on it, so the stage fills it on a thread of its own
//! ([`DepthWorker`]), off the tick.
//!
//! # Files and evaluation
//!
//! [`mapfile`] writes and reads ROS `map_server` maps (PGM + YAML), [`carmen`] reads CARMEN
//! logs, [`eval`] scores trajectories (relative pose error, ATE after SE(2) alignment) and runs
//! SLAM over a log with seeded odometry noise.

#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod carmen;
pub mod depth_worker;
pub mod eval;
mod map;
pub mod mapfile;
mod matcher;
pub mod voxels;

#[cfg(test)]
mod tests;

use vantage_geometry::{Pose2, Pose3, normalize_angle};
use vantage_grid::{Grid, GridGeometry};
use vantage_msg::MAX_GRID_SIDE_CELLS;

pub use depth_worker::{DepthWorker, DepthWorkerError};
pub use map::LOG_ODDS_QUANTUM;
pub use mapfile::{MapError, MapFiles, MapThresholds, read_map_yaml, write_map_yaml_pgm};
pub use matcher::MatcherConfig;
pub use voxels::{DepthView, VoxelConfig, VoxelMap};

use map::{MapParams, OccupancyMap, Prior, ScanRays};

/// A laser scan, borrowed from wherever it lives (a message, a log record).
///
/// Beam `i` points at `angle_min_rad + i * angle_increment_rad`, counter-clockwise in the sensor
/// frame, whose origin is `mount_x_m` ahead of the robot's centre. A range that is not finite
/// or above `range_max_m` is "no return" (used to clear free space up to
/// [`SlamConfig::no_return_clear_m`] when that is positive); a range below `range_min_m` is
/// invalid and ignored.
#[derive(Debug, Clone, Copy)]
pub struct ScanView<'a> {
    pub angle_min_rad: f64,
    pub angle_increment_rad: f64,
    pub range_min_m: f64,
    pub range_max_m: f64,
    pub ranges_m: &'a [f32],
    pub mount_x_m: f64,
}

/// SLAM's parameters. Read from the process's TOML configuration: every field is optional,
/// unknown keys are errors.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlamConfig {
    /// A known map (a `map_server` YAML) the grid starts from, its frame the map frame: the
    /// oracle's, which the launcher writes from the ground truth (`vantage run --strategy
    /// oracle`). Read by the node ([`mapfile::read_map_yaml`]) and given to [`Slam::with_prior`].
    pub prior_map: Option<std::path::PathBuf>,
    /// Cell size of the occupancy grid.
    pub resolution_m: f64,
    /// The grid starts as a square of this size centred on the first pose...
    pub initial_size_m: f64,
    /// ...and grows by chunks of this size when a scan reaches beyond it...
    pub growth_chunk_m: f64,
    /// ...up to this size per axis (2000 cells at 0.05 m: the `OccupancyGrid` message's limit).
    /// Beyond it, never observed cells on the far side make room; then beams are clipped at the edge.
    pub max_size_m: f64,
    /// Log-odds added to a cell a beam ends in.
    pub log_odds_hit: f64,
    /// Log-odds added to a cell a beam passes through (negative).
    pub log_odds_miss: f64,
    /// Log-odds clamping bounds.
    pub log_odds_min: f64,
    pub log_odds_max: f64,
    /// A cell whose occupancy probability is at or below this counts as free for
    /// [`Slam::free_area_m2`] (ROS's 25 %).
    pub free_threshold: f64,
    /// Returns farther than this are not matched or mapped; their beams clear up to it.
    pub max_range_m: f64,
    /// A beam without return clears free space up to this range (0: not at all). Off by
    /// default: glass and black surfaces give no return too.
    pub no_return_clear_m: f64,
    /// The map is updated when the pose has moved this far since the last update...
    pub min_update_distance_m: f64,
    /// The first this many scans are integrated whatever the motion, so that a robot standing
    /// at its start pose already has free space around it to plan in.
    pub initial_updates: u64,
    /// ...or turned this much.
    pub min_update_angle_rad: f64,
    /// A scan with fewer usable returns than this is not matched (the prediction is used).
    pub min_points: usize,
    /// Whether the odometry prediction is a prior of the match (off: odometry only seeds it).
    pub odometry_prior: bool,
    /// The odometry's noise per step: the root mean square of the translation error is this
    /// fraction of the distance driven (split evenly over x and y)...
    pub odometry_translation_noise: f64,
    /// ...and the rotation error's standard deviation this fraction of the rotation...
    pub odometry_rotation_noise: f64,
    /// ...but at least this per axis...
    pub odometry_min_translation_sigma_m: f64,
    /// ...and this.
    pub odometry_min_rotation_sigma_rad: f64,
    pub matcher: MatcherConfig,
    pub voxels: VoxelConfig,
}

impl Default for SlamConfig {
    fn default() -> Self {
        SlamConfig {
            prior_map: None,
            resolution_m: 0.05,
            initial_size_m: 20.0,
            growth_chunk_m: 6.4,
            max_size_m: 100.0,
            log_odds_hit: 0.85,
            log_odds_miss: -0.4,
            log_odds_min: -2.0,
            log_odds_max: 3.5,
            free_threshold: 0.25,
            max_range_m: 20.0,
            no_return_clear_m: 0.0,
            min_update_distance_m: 0.1,
            initial_updates: 5,
            min_update_angle_rad: 3f64.to_radians(),
            min_points: 20,
            odometry_prior: true,
            odometry_translation_noise: 0.05,
            odometry_rotation_noise: 0.05,
            odometry_min_translation_sigma_m: 0.001,
            odometry_min_rotation_sigma_rad: 0.05f64.to_radians(),
            matcher: MatcherConfig::default(),
            voxels: VoxelConfig::default(),
        }
    }
}

/// A configuration that cannot work, with the field that is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("slam.{field}: {message}")]
pub struct SlamConfigError {
    pub field: &'static str,
    pub message: String,
}

impl SlamConfig {
    pub fn validate(&self) -> Result<(), SlamConfigError> {
        let fail = |field: &'static str, message: &str| Err(SlamConfigError { field, message: message.to_string() });
        let positive = [
            ("resolution_m", self.resolution_m),
            ("initial_size_m", self.initial_size_m),
            ("growth_chunk_m", self.growth_chunk_m),
            ("max_size_m", self.max_size_m),
            ("log_odds_hit", self.log_odds_hit),
            ("log_odds_max", self.log_odds_max),
            ("max_range_m", self.max_range_m),
            ("voxels.size_m", self.voxels.size_m),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return fail(field, &format!("must be a positive number, is {v}"));
            }
        }
        for (field, v) in [("log_odds_miss", self.log_odds_miss), ("log_odds_min", self.log_odds_min)] {
            if !(v.is_finite() && v < 0.0) {
                return fail(field, &format!("must be a negative number, is {v}"));
            }
        }
        if (self.log_odds_max - self.log_odds_min) / LOG_ODDS_QUANTUM > 60_000.0 {
            return fail("log_odds_max", "the clamping range is too wide");
        }
        if !(self.free_threshold > 0.0 && self.free_threshold < 0.5) {
            return fail("free_threshold", "must lie in (0, 0.5)");
        }
        let m = &self.matcher;
        if !(1..=5).contains(&m.n_levels) {
            return fail("matcher.n_levels", "must be 1 to 5");
        }
        let non_negative = [
            ("no_return_clear_m", self.no_return_clear_m),
            ("min_update_distance_m", self.min_update_distance_m),
            ("min_update_angle_rad", self.min_update_angle_rad),
            ("matcher.search_window_m", m.search_window_m),
            ("matcher.search_window_rad", m.search_window_rad),
            ("matcher.search_step_rad", m.search_step_rad),
            ("matcher.min_score", m.min_score),
            ("odometry_translation_noise", self.odometry_translation_noise),
            ("odometry_rotation_noise", self.odometry_rotation_noise),
        ];
        for (field, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return fail(field, &format!("must be a non-negative number, is {v}"));
            }
        }
        for (field, v) in [
            ("odometry_min_translation_sigma_m", self.odometry_min_translation_sigma_m),
            ("odometry_min_rotation_sigma_rad", self.odometry_min_rotation_sigma_rad),
            ("matcher.scan_sigma", m.scan_sigma),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return fail(field, &format!("must be a positive number, is {v}"));
            }
        }
        if m.search_window_rad > 0.0 && m.search_step_rad <= 0.0 {
            return fail("matcher.search_step_rad", "must be positive when the rotation window is");
        }
        if self.max_size_m / self.resolution_m > MAX_GRID_SIDE_CELLS as f64 + 1e-6 {
            // Both keys are named: either may be the one to change.
            let message = format!(
                "{} m at resolution_m {:?} m is more than {MAX_GRID_SIDE_CELLS} cells per axis (the grid message's capacity)",
                self.max_size_m, self.resolution_m
            );
            return fail("max_size_m", &message);
        }
        if m.search_window_m > 5.0 || m.search_window_rad > std::f64::consts::PI {
            return fail("matcher.search_window_m", "the search window is at most 5 m and pi rad");
        }
        Ok(())
    }

    fn map_params(&self) -> MapParams {
        MapParams {
            resolution_m: self.resolution_m,
            n_levels: self.matcher.n_levels,
            initial_size_m: self.initial_size_m,
            growth_chunk_m: self.growth_chunk_m,
            max_size_m: self.max_size_m,
            log_odds_hit: self.log_odds_hit,
            log_odds_miss: self.log_odds_miss,
            log_odds_min: self.log_odds_min,
            log_odds_max: self.log_odds_max,
            free_probability: self.free_threshold,
        }
    }
}

/// What one scan did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlamStep {
    /// The pose estimate of the robot in the map frame.
    pub pose: Pose2,
    /// Row-major covariance of (x, y, yaw) from the matcher (zero for the first scan, and the
    /// prediction's nominal uncertainty when the scan was not matched).
    pub covariance: [f64; 9],
    /// The mean map value under the scan's points at `pose` (0 = nothing matched, about 0.9 =
    /// every point on a well-known wall).
    pub score: f64,
    /// The scan was matched against the map (false for the first scan and for rejected matches).
    pub matched: bool,
    /// The scan was integrated into the map.
    pub map_changed: bool,
}

/// The SLAM state: the occupancy map, the pose estimate and the 3D voxel map.
#[derive(Debug)]
pub struct Slam {
    config: SlamConfig,
    map: std::sync::Mutex<MapSlot>,
    voxels: VoxelMap,
    pose: Pose2,
    last_odometry: Option<Pose2>,
    last_update_pose: Option<Pose2>,
    version: u64,
    n_scans: u64,
    n_matched: u64,
    last_stamp_ns: u64,
    /// The mount offset of the last scan read.
    mount_x_m: f64,
    // Scratch buffers, kept to avoid allocating per scan.
    points: Vec<[f64; 2]>,
    clears_local: Vec<[f64; 2]>,
}

/// The occupancy map, or the thread integrating the last scan into it: nothing reads the map
/// before the next scan or the next grid, so the integration need not hold up the caller.
#[derive(Debug, Default)]
struct MapSlot {
    /// `None` while `integrating` holds it (or before the first scan).
    map: Option<OccupancyMap>,
    integrating: Option<std::thread::JoinHandle<OccupancyMap>>,
}

impl MapSlot {
    /// The map, once any integration has finished.
    fn ready(&mut self) -> &mut Option<OccupancyMap> {
        if let Some(thread) = self.integrating.take() {
            self.map = Some(thread.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)));
        }
        &mut self.map
    }
}

/// The nominal covariance of an unmatched prediction: 10 cm and 2 degrees.
const UNMATCHED_COVARIANCE: [f64; 9] = [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0012];

impl Slam {
    pub fn new(config: &SlamConfig) -> Result<Slam, SlamConfigError> {
        config.validate()?;
        Ok(Slam {
            config: config.clone(),
            map: std::sync::Mutex::new(MapSlot::default()),
            voxels: VoxelMap::new(&config.voxels),
            pose: Pose2::IDENTITY,
            last_odometry: None,
            last_update_pose: None,
            version: 0,
            n_scans: 0,
            n_matched: 0,
            last_stamp_ns: 0,
            mount_x_m: 0.0,
            points: Vec::new(),
            clears_local: Vec::new(),
        })
    }

    /// SLAM starting from a known map (-1 unknown, else 0..100, classified with the
    /// thresholds `free_at` and `occupied_at` as everywhere else): the grid covers it (up to
    /// `max_size_m`) from the start, and the first scan is matched against it. Each fine cell
    /// takes the known map at the centres of its four quarters, occupied when any is, else free
    /// when any is: the two grids' cells need not be aligned, and a wall keeps the cells a laser
    /// hit on its surface would mark.
    pub fn with_prior(
        config: &SlamConfig,
        prior: &Grid<i8>,
        free_at: i8,
        occupied_at: i8,
    ) -> Result<Slam, SlamConfigError> {
        let mut slam = Slam::new(config)?;
        let g = prior.geometry;
        if g.n_cells() == 0 || prior.cells.len() != g.n_cells() {
            return Err(SlamConfigError { field: "prior_map", message: "the known map has no cells".into() });
        }
        let params = config.map_params();
        let (lo, hi) =
            (g.origin, [g.origin[0] + g.width as f64 * g.resolution_m, g.origin[1] + g.height as f64 * g.resolution_m]);
        let mut map = OccupancyMap::new(&params, [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])]);
        map.ensure_contains(lo, hi);
        let fine = map.geometry();
        let quarter = 0.25 * fine.resolution_m;
        let class_at = |p: [f64; 2]| match prior.at_world(p) {
            None => Prior::Unknown,
            Some(v) => match vantage_grid::occupancy::classify(*v, free_at, occupied_at) {
                vantage_grid::occupancy::CellState::Unknown => Prior::Unknown,
                vantage_grid::occupancy::CellState::Free => Prior::Free,
                vantage_grid::occupancy::CellState::Occupied => Prior::Occupied,
            },
        };
        let classes: Vec<Prior> = (0..fine.n_cells())
            .map(|i| {
                let c = fine.index_center(i);
                [[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]]
                    .iter()
                    .map(|[dx, dy]| class_at([c[0] + dx * quarter, c[1] + dy * quarter]))
                    .max()
                    .unwrap_or(Prior::Unknown)
            })
            .collect();
        map.set_prior(&classes);
        slam.map = std::sync::Mutex::new(MapSlot { map: Some(map), integrating: None });
        slam.version = 1;
        Ok(slam)
    }

    pub fn config(&self) -> &SlamConfig {
        &self.config
    }

    /// The current pose estimate (the identity before the first scan).
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    pub fn n_scans(&self) -> u64 {
        self.n_scans
    }

    pub fn n_matched(&self) -> u64 {
        self.n_matched
    }

    /// The stamp of the last scan.
    pub fn last_stamp_ns(&self) -> u64 {
        self.last_stamp_ns
    }

    /// Grows by one whenever the occupancy map changes.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Where the occupancy grid lies (zero cells before the first scan).
    pub fn geometry(&self) -> GridGeometry {
        self.with_map(|map| map.map_or(GridGeometry::new(self.config.resolution_m, [0.0, 0.0], 0, 0), |m| m.geometry()))
    }

    /// Calls `f` with the map, once the last scan's integration has finished.
    fn with_map<R>(&self, f: impl FnOnce(Option<&OccupancyMap>) -> R) -> R {
        let mut slot = self.map.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        f(slot.ready().as_ref())
    }

    /// Splits a scan into robot-frame returns to match and map, and beams that only clear.
    fn read_scan(&mut self, scan: &ScanView) {
        self.points.clear();
        self.clears_local.clear();
        self.mount_x_m = if scan.mount_x_m.is_finite() { scan.mount_x_m } else { 0.0 };
        if !(scan.angle_min_rad.is_finite() && scan.angle_increment_rad.is_finite()) {
            return;
        }
        let c = &self.config;
        let max_range = c.max_range_m.min(scan.range_max_m.max(0.0));
        for (i, &r) in scan.ranges_m.iter().enumerate() {
            let r = f64::from(r);
            let clear_to = if !r.is_finite() || r > scan.range_max_m {
                c.no_return_clear_m.min(c.max_range_m)
            } else if r < scan.range_min_m || r <= 0.0 {
                continue;
            } else if r > max_range {
                max_range
            } else {
                let (s, co) = (scan.angle_min_rad + i as f64 * scan.angle_increment_rad).sin_cos();
                self.points.push([self.mount_x_m + r * co, r * s]);
                continue;
            };
            if clear_to > 0.0 {
                let (s, co) = (scan.angle_min_rad + i as f64 * scan.angle_increment_rad).sin_cos();
                self.clears_local.push([self.mount_x_m + clear_to * co, clear_to * s]);
            }
        }
    }

    /// Processes one scan with the odometry pose at its time (the odometry frame is the map
    /// frame at the start: the first scan puts the robot at its odometry pose).
    ///
    /// Non-finite odometry counts as no motion; a scan with non-finite angles has no returns.
    pub fn step(&mut self, scan: &ScanView, odometry: Pose2, stamp_ns: u64) -> SlamStep {
        let finite = odometry.x.is_finite() && odometry.y.is_finite() && odometry.yaw.is_finite();
        let odometry = if finite { odometry } else { self.last_odometry.unwrap_or(self.pose) };
        self.read_scan(scan);
        self.n_scans += 1;
        self.last_stamp_ns = stamp_ns;
        let motion = self.last_odometry.map(|last| last.between(&odometry));
        let predicted = match motion {
            Some(m) => self.pose.compose(&m),
            None => odometry,
        };
        self.last_odometry = Some(odometry);

        let (mut covariance, mut score, mut matched) = ([0.0; 9], 0.0, false);
        self.pose = predicted;
        let prior = self.prior(predicted, motion.unwrap_or(Pose2::IDENTITY));
        let found = self.with_map(|map| {
            map.map(|map| {
                (self.points.len() >= self.config.min_points)
                    .then(|| matcher::match_scan(map, &self.points, &prior, &self.config.matcher))
            })
        });
        if let Some(found) = found {
            covariance = UNMATCHED_COVARIANCE;
            if let Some(m) = found {
                score = m.score;
                if m.score >= self.config.matcher.min_score {
                    self.pose = m.pose;
                    covariance = m.covariance;
                    matched = true;
                    self.n_matched += 1;
                }
            }
        }

        let due = self.n_scans <= self.config.initial_updates
            || match self.last_update_pose {
                None => true,
                Some(last) => {
                    last.translation_distance(&self.pose) >= self.config.min_update_distance_m
                        || normalize_angle(last.yaw - self.pose.yaw).abs() >= self.config.min_update_angle_rad
                }
            };
        let map_changed = due && (!self.points.is_empty() || !self.clears_local.is_empty());
        if map_changed {
            self.integrate_scan();
        }
        SlamStep { pose: self.pose, covariance, score, matched, map_changed }
    }

    /// The prediction as a prior, with the odometry noise model's standard deviations.
    fn prior(&self, predicted: Pose2, motion: Pose2) -> matcher::Prior {
        let c = &self.config;
        if !c.odometry_prior {
            return matcher::Prior { pose: predicted, information: [0.0; 3] };
        }
        let sigma_t = (c.odometry_translation_noise * motion.x.hypot(motion.y) / std::f64::consts::SQRT_2)
            .max(c.odometry_min_translation_sigma_m);
        let sigma_r = (c.odometry_rotation_noise * motion.yaw.abs()).max(c.odometry_min_rotation_sigma_rad);
        let (it, ir) = (1.0 / (sigma_t * sigma_t), 1.0 / (sigma_r * sigma_r));
        matcher::Prior { pose: predicted, information: [it, it, ir] }
    }

    /// Integrates the last read scan at the current pose, on a thread of its own: the map is
    /// next read by the next scan or grid, which wait for it.
    fn integrate_scan(&mut self) {
        let pose = self.pose;
        let hits: Vec<[f64; 2]> = self.points.iter().map(|p| pose.transform_point(*p)).collect();
        let clears: Vec<[f64; 2]> = self.clears_local.iter().map(|p| pose.transform_point(*p)).collect();
        let origin = pose.transform_point([self.mount_x_m, 0.0]);
        let params = self.config.map_params();
        // A margin, so that the matcher's interpolation and search have room at the edge.
        let margin = 4.0 * self.config.resolution_m * f64::from(1u32 << (self.config.matcher.n_levels - 1));
        let slot = self.map.get_mut().unwrap_or_else(std::sync::PoisonError::into_inner);
        let mut map = slot.ready().take().unwrap_or_else(|| OccupancyMap::new(&params, [pose.x, pose.y]));
        slot.integrating = Some(std::thread::spawn(move || {
            let (mut lo, mut hi) = ([origin[0], origin[1]], [origin[0], origin[1]]);
            for p in hits.iter().chain(&clears) {
                lo = [lo[0].min(p[0]), lo[1].min(p[1])];
                hi = [hi[0].max(p[0]), hi[1].max(p[1])];
            }
            map.ensure_contains([lo[0] - margin, lo[1] - margin], [hi[0] + margin, hi[1] + margin]);
            map.integrate(&ScanRays { origin, hits: &hits, clears: &clears });
            map
        }));
        self.last_update_pose = Some(pose);
        self.version += 1;
    }

    /// Adds a depth image taken from `camera` (the camera's mount frame in the map frame, as
    /// `RgbdConfig::camera_pose` computes it from the estimated robot pose) to the voxel map.
    /// Returns the number of points added.
    pub fn integrate_depth(&mut self, view: &DepthView, camera: &Pose3) -> usize {
        self.voxels.integrate_depth(view, camera)
    }

    pub fn voxels(&self) -> &VoxelMap {
        &self.voxels
    }

    /// Writes the voxel map as `cloud.ply`-style PLY, atomically. Returns the vertex count.
    pub fn write_ply(&self, path: &std::path::Path) -> Result<usize, vantage_record::WriteError> {
        self.voxels.write_ply(path)
    }

    /// The occupancy grid: -1 unknown, 0..100 the occupancy probability in percent.
    pub fn occupancy(&self) -> Grid<i8> {
        let grid = self.with_map(|map| map.map(|m| m.occupancy()));
        grid.unwrap_or_else(|| Grid { geometry: self.geometry(), cells: Vec::new() })
    }

    /// Writes the occupancy grid (-1 unknown, 0..100) row-major from the bottom row into `out`,
    /// for example straight into a message's cell array, and returns its geometry. Writes
    /// nothing and returns `None` when `out` is too small.
    pub fn occupancy_into(&self, out: &mut [i8]) -> Option<GridGeometry> {
        let g = self.geometry();
        let out = out.get_mut(..g.n_cells())?;
        self.with_map(|map| map.map(|m| m.occupancy_into(out)));
        Some(g)
    }

    /// The known free area (cells at or below [`SlamConfig::free_threshold`]).
    pub fn free_area_m2(&self) -> f64 {
        let n = self.with_map(|map| map.map_or(0, |m| m.n_free()));
        n as f64 * self.config.resolution_m * self.config.resolution_m
    }
}
