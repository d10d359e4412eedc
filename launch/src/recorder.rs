//! The launcher's recorder: a lockstep participant that reads ground truth, odometry and pose
//! estimates for `trajectory.csv` and the report, the last grid, object map, viewpoint sets, tour
//! and mission state, and the navigator's arrivals for the report and `mission.png`, and ends the
//! run (at a deterministic tick) when the simulated-time limit is reached or the mission says it
//! is done.

use crate::checkpoint::{Checkpoint, CheckpointWriter};
use crate::surfaces::{FrameGeometry, SurfaceCoverage};
use crate::timeline::Timeline;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use vantage_msg::services::{
    CMD_VEL, CONTACT, DEPTH, GRID, GROUND_TRUTH, MISSION, NAV_STATUS, OBJECTS, ODOMETRY, PATH, POSE_ESTIMATE, SCAN,
    TOUR, VIEWPOINTS,
};
use vantage_msg::{
    MapObject, MissionState, NavState, Pose2Msg, PoseSource, StageReport, StopReason, UnknownCode, ViewpointKind,
    ViewpointSets,
};
use vantage_runtime::convert::{camera_pose, pinhole_from_msg, pose_from_msg};
use vantage_runtime::{RunControl, Stage, StageArgs};

/// One row of `trajectory.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow {
    pub tick: u64,
    pub stamp_ns: u64,
    pub time_s: f64,
    pub ground_truth: Pose2Msg,
    pub odometry: Option<Pose2Msg>,
    pub estimate: Option<Pose2Msg>,
}

/// What the recorder shows on the progress line while the run goes on.
#[derive(Debug, Clone, Copy, Default)]
pub struct Progress {
    pub sim_time_s: f64,
    pub tick: u64,
    pub distance_m: f64,
    pub collisions: u32,
}

#[derive(Debug, Clone)]
pub struct RecorderConfig {
    pub max_sim_time_s: f64,
    /// How many objects the environment has (instance ids `1..=n_objects`).
    pub n_objects: usize,
    /// The ground-truth surface samples the camera's frames are scored on.
    pub surfaces: SurfaceCoverage,
    /// Where the run's wall time goes (`trace.json` and each stage's share of the clock).
    pub timeline: Timeline,
    /// `trajectory.csv` is written here every [`CHECKPOINT_EVERY_S`] of simulated time while the
    /// run goes, so that a run whose launcher is killed keeps its trajectory so far.
    pub checkpoint_dir: Option<std::path::PathBuf>,
    /// The map's thresholds: with a checkpoint folder, `map.pgm` + `map.yaml` of the last grid
    /// are written at each checkpoint too.
    pub map_thresholds: vantage_slam::MapThresholds,
}

pub use vantage_runtime::CHECKPOINT_EVERY_S;

/// A ground-truth object counts as seen by the camera when at least this many of its pixels (the
/// detector's default minimum)
/// were within [`SEEN_RANGE_M`] in one frame.
pub const SEEN_MIN_PIXELS: usize = 12;
pub const SEEN_RANGE_M: f32 = 4.0;

/// The last occupancy grid of the run.
#[derive(Debug, Clone, Default)]
pub struct GridSnapshot {
    pub resolution_m: f64,
    pub origin: [f64; 2],
    pub width: usize,
    pub height: usize,
    pub cells: Vec<i8>,
    pub free_area_m2: f64,
    pub version: u64,
}

impl GridSnapshot {
    pub fn to_grid(&self) -> vantage_grid::Grid<i8> {
        vantage_grid::Grid {
            geometry: vantage_grid::GridGeometry::new(self.resolution_m, self.origin, self.width, self.height),
            cells: self.cells.clone(),
        }
    }
}

/// The last viewpoint sets of the run: their counts and flags, and where the viewpoints were.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ViewpointsSummary {
    pub version: u64,
    pub exploration_complete: bool,
    pub coverage_complete: bool,
    pub verification_complete: bool,
    pub n_targets_covered: u32,
    pub n_targets_coverable: u32,
    pub n_targets_uncoverable: u32,
    pub n_objects_unverifiable: u32,
    /// The positions of the viewpoints of every kind, metres.
    pub viewpoints_m: Vec<[f64; 2]>,
}

impl ViewpointsSummary {
    pub fn from_msg(s: &ViewpointSets) -> Self {
        ViewpointsSummary {
            version: s.version,
            exploration_complete: s.exploration_complete != 0,
            coverage_complete: s.coverage_complete != 0,
            verification_complete: s.verification_complete != 0,
            n_targets_covered: s.n_targets_covered,
            n_targets_coverable: s.n_targets_coverable,
            n_targets_uncoverable: s.n_targets_uncoverable,
            n_objects_unverifiable: s.n_objects_unverifiable,
            viewpoints_m: s.viewpoints().iter().map(|v| [v.x_m, v.y_m]).collect(),
        }
    }
}

/// A target replaced while the robot was this close to it counts as visited: the planner's
/// default `reached_radius_m`.
const REACHED_RADIUS_M: f64 = 1.0;

/// A tour target the navigator reported as reached ([`NavState::Arrived`]), or that was replaced
/// while the robot was within [`REACHED_RADIUS_M`] of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisitedViewpoint {
    /// The target's `Tour::target_seq`: each is recorded once.
    pub target_seq: u64,
    /// `None` for a kind code this build does not know.
    pub kind: Option<ViewpointKind>,
    pub position_m: [f64; 2],
    /// When the navigator reported the arrival.
    pub time_s: f64,
}

#[derive(Debug, Clone, Default)]
pub struct Recording {
    pub rows: Vec<TrajectoryRow>,
    pub distance_m: f64,
    pub collisions: u32,
    pub last_tick: u64,
    pub sim_time_s: f64,
    /// The stop reason the recorder asked for, if it asked.
    pub stop_reason: Option<StopReason>,
    pub mission: Option<MissionState>,
    pub report: StageReport,
    /// The last grid, if a mapping stage published one.
    pub grid: Option<GridSnapshot>,
    /// The last object map, if a detector published one.
    pub objects: Option<Vec<MapObject>>,
    /// Per environment object: did the camera see it (see [`SEEN_MIN_PIXELS`])?
    pub seen_by_camera: Vec<bool>,
    /// The pose source of the estimates, if any arrived: `Err` of a code this build does not
    /// know.
    pub pose_source: Option<Result<PoseSource, UnknownCode>>,
    /// The ground-truth surfaces and which the camera saw.
    pub surfaces: Option<SurfaceCoverage>,
    /// The last viewpoint sets, if a viewpoint generator published any.
    pub viewpoints: Option<ViewpointsSummary>,
    /// Whether a planner published a tour.
    pub tour_seen: bool,
    /// The target of the last tour, if it had one.
    pub target_m: Option<[f64; 2]>,
    /// The tour targets the navigator arrived at, in order.
    pub visited: Vec<VisitedViewpoint>,
    pub timeline: Option<Timeline>,
}

/// Runs the recorder until the shutdown tick, or until `abort` is set.
pub fn run(
    args: &StageArgs,
    config: RecorderConfig,
    progress: &Mutex<Progress>,
    abort: &Arc<AtomicBool>,
) -> anyhow::Result<Recording> {
    let mut stage = Stage::new_embedded(args)?;
    anyhow::ensure!(config.n_objects < vantage_msg::MAX_INSTANCES, "too many objects for instance ids");
    let mut control = RunControl::new(&args.run_prefix)?;
    let mut ground_truth = stage.input(&GROUND_TRUTH)?;
    let mut odometry = stage.input(&ODOMETRY)?;
    let mut estimates = stage.input(&POSE_ESTIMATE)?;
    let mut mission = stage.input(&MISSION)?;
    let mut contacts = stage.input(&CONTACT)?;
    let mut depth = stage.input(&DEPTH)?;
    let mut grids = stage.input(&GRID)?;
    let mut objects = stage.input(&OBJECTS)?;
    let mut viewpoints = stage.input(&VIEWPOINTS)?;
    let mut tours = stage.input(&TOUR)?;
    let mut nav_statuses = stage.input(&NAV_STATUS)?;
    // Read only for the timeline: when each was published.
    let mut scans = stage.input(&SCAN)?;
    let mut commands = stage.input(&CMD_VEL)?;
    let mut paths = stage.input(&PATH)?;
    stage.ready()?;
    control.keep_tick_acks();
    let mut timeline = config.timeline;

    let mut rec = Recording { seen_by_camera: vec![false; config.n_objects], ..Default::default() };
    let mut surfaces = config.surfaces.clone();
    let mut gt_by_stamp: BTreeMap<u64, Pose2Msg> = BTreeMap::new();
    let mut pixel_counts = vec![0usize; config.n_objects + 1];
    let mut odom_by_tick: BTreeMap<u64, Pose2Msg> = BTreeMap::new();
    let mut est_by_stamp: BTreeMap<u64, Pose2Msg> = BTreeMap::new();
    let mut last_gt: Option<Pose2Msg> = None;
    // Each tour target by its sequence number: kind and position.
    let mut targets_by_seq: BTreeMap<u64, (Option<ViewpointKind>, [f64; 2])> = BTreeMap::new();
    let keep_waiting = || !abort.load(Ordering::Relaxed);
    let mut next_checkpoint_s = CHECKPOINT_EVERY_S;
    // The rows of `trajectory.csv` handed to the checkpoint writer as settled.
    let mut settled_rows = 0usize;
    let mut checkpoints = match &config.checkpoint_dir {
        Some(dir) => Some(CheckpointWriter::spawn(dir.clone(), CSV_HEADER, config.map_thresholds)?),
        None => None,
    };
    while let Some(tick) = stage.next_tick_while(&keep_waiting)? {
        // The acknowledgements of the last tick first: they close it.
        control.poll()?;
        for ack in control.take_tick_acks() {
            let h = &ack.header;
            timeline.ack(h.stage_id, h.tick, h.tick * tick.period_ns, h.publish_ns, ack.compute_ns);
        }
        timeline.clock(tick.tick, tick.sim_time_ns, tick.clock_start_ns, tick.clock_publish_ns);
        for s in scans.take(&tick)? {
            timeline.message(SCAN.name, &s.payload().header);
        }
        for s in commands.take(&tick)? {
            timeline.message(CMD_VEL.name, &s.payload().header);
        }
        for s in paths.take(&tick)? {
            timeline.message(PATH.name, &s.payload().header);
        }
        for s in odometry.take(&tick)? {
            timeline.message(ODOMETRY.name, &s.payload().header);
            odom_by_tick.insert(s.payload().header.tick, s.payload().pose);
        }
        for s in estimates.take(&tick)? {
            timeline.message(POSE_ESTIMATE.name, &s.payload().header);
            est_by_stamp.insert(s.payload().header.stamp_ns, s.payload().pose);
            rec.pose_source = Some(s.payload().source());
        }
        for frame in depth.take(&tick)? {
            pixel_counts.iter_mut().for_each(|c| *c = 0);
            let f = frame.payload();
            timeline.message(DEPTH.name, &f.header);
            for (d, id) in f.depths().iter().zip(f.instances()) {
                if *id != 0 && *d > 0.0 && *d <= SEEN_RANGE_M && usize::from(*id) <= config.n_objects {
                    pixel_counts[usize::from(*id)] += 1;
                }
            }
            for (i, seen) in rec.seen_by_camera.iter_mut().enumerate() {
                *seen |= pixel_counts[i + 1] >= SEEN_MIN_PIXELS;
            }
            if let Some(gt) = gt_by_stamp.get(&f.header.stamp_ns) {
                let camera = camera_pose(f, &pose_from_msg(gt));
                surfaces.observe(&FrameGeometry { pinhole: pinhole_from_msg(f), depth_m: f.depths(), camera });
            }
        }
        let new_grids = grids.take(&tick)?;
        for g in &new_grids {
            timeline.message(GRID.name, &g.payload().header);
        }
        if let Some(g) = new_grids.last() {
            let g = g.payload();
            rec.grid = Some(GridSnapshot {
                resolution_m: g.resolution_m,
                origin: [g.origin_x_m, g.origin_y_m],
                width: g.width as usize,
                height: g.height as usize,
                cells: g.cells().to_vec(),
                free_area_m2: g.free_area_m2,
                version: g.version,
            });
        }
        let new_objects = objects.take(&tick)?;
        for o in &new_objects {
            timeline.message(OBJECTS.name, &o.payload().header);
        }
        if let Some(o) = new_objects.last() {
            rec.objects = Some(o.payload().objects().to_vec());
        }
        for s in ground_truth.take(&tick)? {
            let gt = s.payload();
            timeline.message(GROUND_TRUTH.name, &gt.header);
            if let Some(prev) = last_gt {
                rec.distance_m += (gt.pose.x_m - prev.x_m).hypot(gt.pose.y_m - prev.y_m);
            }
            last_gt = Some(gt.pose);
            gt_by_stamp.insert(gt.header.stamp_ns, gt.pose);
            rec.collisions = gt.collisions_total;
            rec.rows.push(TrajectoryRow {
                tick: gt.header.tick,
                stamp_ns: gt.header.stamp_ns,
                time_s: gt.header.stamp_ns as f64 * 1e-9,
                ground_truth: gt.pose,
                odometry: None,
                estimate: None,
            });
        }
        for s in contacts.take(&tick)? {
            timeline.message(CONTACT.name, &s.payload().header);
            rec.collisions = rec.collisions.max(s.payload().collisions_total);
        }
        let missions = mission.take(&tick)?;
        for m in &missions {
            timeline.message(MISSION.name, &m.payload().header);
        }
        if let Some(m) = missions.last() {
            rec.mission = Some(*m.payload());
        }
        let sets = viewpoints.take(&tick)?;
        for v in &sets {
            timeline.message(VIEWPOINTS.name, &v.payload().header);
        }
        if let Some(v) = sets.last() {
            rec.viewpoints = Some(ViewpointsSummary::from_msg(v.payload()));
        }
        // Every tour, not only the latest: a target may last a single tick.
        for t in tours.take(&tick)? {
            let t = t.payload();
            timeline.message(TOUR.name, &t.header);
            // A target replaced while the robot was near it was reached, even when the navigator
            // did not get to say so (the planner counts it the same way).
            if let (Some((seq, (kind, position_m))), Some(robot)) = (targets_by_seq.last_key_value(), last_gt)
                && (t.has_target == 0 || t.target_seq != *seq)
                && !rec.visited.iter().any(|v| v.target_seq == *seq)
                && (robot.x_m - position_m[0]).hypot(robot.y_m - position_m[1]) <= REACHED_RADIUS_M
            {
                rec.visited.push(VisitedViewpoint {
                    target_seq: *seq,
                    kind: *kind,
                    position_m: *position_m,
                    time_s: t.header.stamp_ns as f64 * 1e-9,
                });
            }
            rec.tour_seen = true;
            rec.target_m = (t.has_target != 0).then_some([t.target.x_m, t.target.y_m]);
            if t.has_target != 0 {
                targets_by_seq.insert(t.target_seq, (t.target.kind().ok(), [t.target.x_m, t.target.y_m]));
            }
        }
        for n in nav_statuses.take(&tick)? {
            let n = n.payload();
            timeline.message(NAV_STATUS.name, &n.header);
            if n.state() != Ok(NavState::Arrived) || rec.visited.iter().any(|v| v.target_seq == n.target_seq) {
                continue;
            }
            if let Some(&(kind, position_m)) = targets_by_seq.get(&n.target_seq) {
                rec.visited.push(VisitedViewpoint {
                    target_seq: n.target_seq,
                    kind,
                    position_m,
                    time_s: n.header.stamp_ns as f64 * 1e-9,
                });
            }
        }
        rec.last_tick = tick.tick;
        rec.sim_time_s = tick.time_s();
        if let Ok(mut p) = progress.lock() {
            *p = Progress {
                sim_time_s: rec.sim_time_s,
                tick: rec.last_tick,
                distance_m: rec.distance_m,
                collisions: rec.collisions,
            };
        }
        if rec.stop_reason.is_none() && !tick.shutdown {
            let reason = if rec.mission.is_some_and(|m| m.done != 0) {
                Some(StopReason::MissionDone)
            } else if tick.time_s() + 1e-9 >= config.max_sim_time_s {
                Some(StopReason::TimeLimit)
            } else {
                None
            };
            if let Some(reason) = reason {
                control.stop(reason.code())?;
                rec.stop_reason = Some(reason);
            }
        }
        if let Some(writer) = &checkpoints
            && tick.time_s() >= next_checkpoint_s
            && !tick.shutdown
        {
            next_checkpoint_s += CHECKPOINT_EVERY_S;
            // The rows old enough to have their odometry and estimate are formatted once and
            // handed over; only the newest are formatted again, so a checkpoint costs the rows
            // since the last one, not the whole run (the final trajectory is made afresh from
            // every row).
            let settled = rec.rows.len().saturating_sub(SETTLE_ROWS).max(settled_rows);
            let csv = |rows: &[TrajectoryRow]| {
                let mut text = String::new();
                for row in rows {
                    push_csv_row(&mut text, &filled(row, &odom_by_tick, &est_by_stamp));
                }
                text
            };
            let semantic_json = rec.objects.as_ref().and_then(|objects| {
                let semantic = crate::eval::semantic_objects(objects);
                serde_json::to_string_pretty(&vantage_detector::semantic_map_json(&semantic)).ok().map(|j| j + "\n")
            });
            writer.send(Checkpoint {
                settled_rows: csv(&rec.rows[settled_rows..settled]),
                tail: csv(&rec.rows[settled..]),
                grid: rec.grid.as_ref().map(GridSnapshot::to_grid),
                semantic_json,
            });
            settled_rows = settled;
        }
        stage.tick_done(&tick)?;
        if tick.shutdown {
            break;
        }
    }
    // The last checkpoint is written before the run's final outputs, which replace it.
    if let Some(mut writer) = checkpoints.take() {
        writer.finish();
    }
    fill_rows(&mut rec.rows, &odom_by_tick, &est_by_stamp);
    rec.surfaces = Some(surfaces);
    rec.timeline = Some(timeline);
    rec.report = stage.report();
    stage.finish(rec.last_tick)?;
    Ok(rec)
}

/// Joins each row with the odometry of its tick and the estimate of its stamp.
fn fill_rows(rows: &mut [TrajectoryRow], odometry: &BTreeMap<u64, Pose2Msg>, estimates: &BTreeMap<u64, Pose2Msg>) {
    for row in rows {
        *row = filled(row, odometry, estimates);
    }
}

fn filled(
    row: &TrajectoryRow,
    odometry: &BTreeMap<u64, Pose2Msg>,
    estimates: &BTreeMap<u64, Pose2Msg>,
) -> TrajectoryRow {
    TrajectoryRow {
        odometry: odometry.get(&row.tick).copied(),
        estimate: estimates.get(&row.stamp_ns).copied(),
        ..*row
    }
}

/// A checkpoint's rows older than this many ticks have their odometry (one tick late) and their
/// estimate (a scan or two late) and are not formatted again.
const SETTLE_ROWS: usize = 100;

const CSV_HEADER: &str =
    "tick,time_s,gt_x_m,gt_y_m,gt_yaw_rad,odom_x_m,odom_y_m,odom_yaw_rad,est_x_m,est_y_m,est_yaw_rad\n";

/// `trajectory.csv`: one row per tick, fixed decimals so that equal runs give equal bytes.
pub fn trajectory_csv(rows: &[TrajectoryRow]) -> String {
    let mut out = String::from(CSV_HEADER);
    for r in rows {
        push_csv_row(&mut out, r);
    }
    out
}

fn push_csv_row(out: &mut String, r: &TrajectoryRow) {
    use std::fmt::Write as _;
    let pose = |out: &mut String, p: Option<Pose2Msg>| match p {
        Some(p) => write!(out, "{:.6},{:.6},{:.6}", p.x_m, p.y_m, p.yaw_rad),
        None => write!(out, ",,"),
    };
    let _ = write!(out, "{},{:.3},", r.tick, r.time_s);
    let _ = pose(out, Some(r.ground_truth));
    out.push(',');
    let _ = pose(out, r.odometry);
    out.push(',');
    let _ = pose(out, r.estimate);
    out.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_filled_one_by_one_as_checkpoints_do_give_the_whole_trajectory_s_bytes() {
        let p = |x: f64| Pose2Msg { x_m: x, y_m: -x, yaw_rad: 0.1 * x };
        let rows: Vec<TrajectoryRow> = (0..250u64)
            .map(|t| TrajectoryRow {
                tick: t,
                stamp_ns: t * 50_000_000,
                time_s: t as f64 * 0.05,
                ground_truth: p(t as f64),
                odometry: None,
                estimate: None,
            })
            .collect();
        let odometry: BTreeMap<u64, Pose2Msg> = (0..250u64).map(|t| (t, p(t as f64 + 0.5))).collect();
        let estimates: BTreeMap<u64, Pose2Msg> =
            (0..250u64).step_by(2).map(|t| (t * 50_000_000, p(t as f64 + 0.25))).collect();
        let mut whole = rows.clone();
        fill_rows(&mut whole, &odometry, &estimates);
        // A checkpoint's header, settled rows and fresh tail, as the writer joins them.
        let mut text = CSV_HEADER.to_string();
        for row in &rows {
            push_csv_row(&mut text, &filled(row, &odometry, &estimates));
        }
        assert_eq!(text, trajectory_csv(&whole));
        assert!(
            text.lines()
                .nth(2)
                .is_some_and(|l| l == "1,0.050,1.000000,-1.000000,0.100000,1.500000,-1.500000,0.150000,,,")
        );
    }
}
