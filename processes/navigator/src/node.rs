//! The navigator's loop. The pose estimate arrives a tick or two after the scan it was computed
//! from; the navigator moves it forward by the odometry since that scan (the usual map-odom
//! correction), so that it steers from where the robot is now. It steers on every clock tick and,
//! in real time, also as soon as a new estimate arrives; a map or a tour alone does not make it
//! steer again within a tick (its status would wake the planner, whose tour would wake it).

use vantage_grid::occupancy::crop_to_known;
use vantage_msg::services::{CMD_VEL, GRID, NAV_STATUS, ODOMETRY, PATH, POSE_ESTIMATE, TOUR};
use vantage_msg::{MAX_PATH_POINTS, MAX_VIEWPOINT_HEADINGS, ViewpointKind};
use vantage_navigator::{Goal, Navigator, NavigatorConfig};
use vantage_runtime::convert::{grid_from_msg, pose_from_msg, pose_to_msg};
use vantage_runtime::{PoseTracker, Stage, StageArgs};

/// How many odometry poses to keep for moving an estimate forward (10 s at 20 Hz).
const ODOM_HISTORY: usize = 200;
/// Unless unknown space is passable, the map is cropped to its known cells plus this margin:
/// unknown cells are then neither passable nor obstacles, and the cost map's work grows with
/// the cell count.
const CROP_MARGIN_CELLS: usize = 10;

pub fn run(args: &StageArgs) -> anyhow::Result<()> {
    let mut config: NavigatorConfig = args.load_config()?;
    config.apply_robot(&args.robot()?);
    config.validate()?;
    let mut navigator = Navigator::new(&config);
    let mut stage = Stage::new(args)?;
    let mut tours = stage.input(&TOUR)?;
    let mut grids = stage.input(&GRID)?;
    let mut poses = stage.input(&POSE_ESTIMATE)?;
    let mut odometry = stage.input(&ODOMETRY)?;
    let mut cmd_out = stage.output(&CMD_VEL)?;
    let mut path_out = stage.output(&PATH)?;
    let mut status_out = stage.output(&NAV_STATUS)?;
    stage.ready()?;

    let mut tracker = PoseTracker::new(ODOM_HISTORY);
    let (mut pose_source_ns, mut odometry_source_ns) = (0, 0);
    let mut last_logged = None;
    stage.run_loop(|_, tick| {
        for o in odometry.take(tick)? {
            tracker.add_odometry(o.payload().header.stamp_ns, pose_from_msg(&o.payload().pose));
            odometry_source_ns = o.payload().header.source_ns;
            navigator.set_head(o.payload().head_tilt_down_rad);
        }
        if let Some(g) = grids.latest(tick)? {
            let g = g.payload();
            let grid = grid_from_msg(g);
            let grid = if config.unknown_is_passable { grid } else { crop_to_known(&grid, CROP_MARGIN_CELLS) };
            navigator.set_map(&grid, g.version);
        }
        let mut new_pose = false;
        if let Some(p) = poses.latest(tick)? {
            let p = p.payload();
            tracker.set_estimate(p.header.stamp_ns, pose_from_msg(&p.pose));
            pose_source_ns = p.header.source_ns;
            new_pose = true;
        }
        if let Some(t) = tours.latest(tick)? {
            let t = t.payload();
            if t.has_target != 0 {
                let n = usize::from(t.target.n_headings).min(MAX_VIEWPOINT_HEADINGS);
                navigator.set_goal(Goal {
                    seq: t.target_seq,
                    position: [t.target.x_m, t.target.y_m],
                    headings: t.target.headings_rad[..n].iter().map(|h| f64::from(*h)).collect(),
                    tilts: t.target.tilts_down_rad[..n].iter().map(|t| f64::from(*t)).collect(),
                    approach: t.target.kind() == Ok(ViewpointKind::Exploration),
                });
            } else {
                navigator.clear_goal();
            }
        }
        let Some(pose) = tracker.pose_now().filter(|_| tick.by_clock || new_pose) else { return Ok(()) };
        let out = navigator.tick(pose, tick.time_s());
        if Some((out.goal_seq, out.state)) != last_logged {
            last_logged = Some((out.goal_seq, out.state));
            eprintln!(
                "navigator: t = {:.1} s  goal {} state {} at ({:.2}, {:.2})",
                tick.time_s(),
                out.goal_seq,
                out.state.code(),
                pose.x,
                pose.y
            );
        }
        // The reading that steered this command: a new pose (the laser chain), or else the
        // odometry that moved the last pose on (the laser runs slower than the control loop).
        let steered_by = if new_pose { pose_source_ns } else { odometry_source_ns.max(pose_source_ns) };
        let source = if steered_by > 0 { steered_by } else { tick.woke_ns };
        cmd_out.publish(tick, source, |m| {
            m.linear_mps = out.cmd.0;
            m.angular_radps = out.cmd.1;
            m.head_tilt_down_rad = out.head_tilt_down_rad;
            m.head = 1;
        })?;
        if let Some(path) = &out.path {
            path_out.publish(tick, source, |m| {
                let n = path.len().min(MAX_PATH_POINTS);
                m.target_seq = out.goal_seq;
                m.n_points = n as u32;
                for (dst, p) in m.points.iter_mut().zip(&path[..n]) {
                    *dst = [p[0] as f32, p[1] as f32];
                }
                m.length_m = path.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum();
            })?;
        }
        status_out.publish(tick, source, |m| {
            m.target_seq = out.goal_seq;
            m.state = out.state.code();
            m.pose = pose_to_msg(&pose);
            m.n_replans = out.n_replans;
        })?;
        Ok(())
    })
}
