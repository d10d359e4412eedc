//! The planner's loop: viewpoints, grid, pose and the navigator's reports in; the tour, its
//! target and the mission state out, every tick.

use vantage_grid::occupancy::crop_to_known;
use vantage_msg::services::{GRID, MISSION, NAV_STATUS, POSE_ESTIMATE, TOUR, VIEWPOINTS};
use vantage_msg::{MAX_VIEWPOINT_HEADINGS, MAX_VIEWPOINTS, Viewpoint, ViewpointSets};
use vantage_planner::paths::{CostModel, EuclideanCost, LazyGridCost};
use vantage_planner::strategy::{Candidate, NavOutcome, NavReport, Planner, PlannerConfig, PlannerInput, SetStatus};
use vantage_runtime::convert::{grid_from_msg, pose_from_msg};
use vantage_runtime::{Stage, StageArgs};

/// The map is cropped to its known cells plus this margin before travel costs are computed.
const CROP_MARGIN_CELLS: usize = 10;

fn candidates(sets: &ViewpointSets) -> Vec<Candidate> {
    sets.viewpoints()
        .iter()
        .filter_map(|v| {
            Some(Candidate {
                id: v.id,
                kind: v.kind().ok()?,
                position: [v.x_m, v.y_m],
                headings_rad: v.headings_rad[..usize::from(v.n_headings).min(MAX_VIEWPOINT_HEADINGS)].to_vec(),
                object_ids: v.object_ids[..usize::from(v.n_objects).min(MAX_VIEWPOINT_HEADINGS)].to_vec(),
            })
        })
        .collect()
}

fn viewpoint(c: &Candidate) -> Viewpoint {
    let mut v = Viewpoint {
        id: c.id,
        kind: c.kind.code(),
        x_m: c.position[0],
        y_m: c.position[1],
        n_headings: c.headings_rad.len().min(MAX_VIEWPOINT_HEADINGS) as u8,
        n_objects: c.object_ids.len().min(MAX_VIEWPOINT_HEADINGS) as u8,
        ..Default::default()
    };
    for (dst, src) in v.headings_rad.iter_mut().zip(&c.headings_rad) {
        *dst = *src;
    }
    for (dst, src) in v.object_ids.iter_mut().zip(&c.object_ids) {
        *dst = *src;
    }
    v
}

pub fn run(args: &StageArgs) -> anyhow::Result<()> {
    let mut config: PlannerConfig = args.load_config()?;
    config.apply_robot(&args.robot()?);
    config.validate().map_err(|e| anyhow::anyhow!("{}", e.within(&args.stage_name)))?;
    let mut planner = Planner::new(&config);
    let mut stage = Stage::new(args)?;
    let mut viewpoints = stage.input(&VIEWPOINTS)?;
    let mut grids = stage.input(&GRID)?;
    let mut poses = stage.input(&POSE_ESTIMATE)?;
    let mut nav = stage.input(&NAV_STATUS)?;
    let mut tour_out = stage.output(&TOUR)?;
    let mut mission_out = stage.output(&MISSION)?;
    stage.ready()?;

    let mut cands: Vec<Candidate> = Vec::new();
    let mut status = SetStatus::default();
    let mut sets_version = 0u64;
    let mut cost: Option<LazyGridCost> = None;
    let mut grid_version = u64::MAX;
    let mut robot = None;
    let mut nav_report: Option<NavReport> = None;
    let mut source_ns = 0u64;
    let mut last_logged_seq = 0u64;
    let mut logged_done = false;
    let mut had_target = false;
    stage.run_loop(|_, tick| {
        if let Some(s) = viewpoints.latest(tick)? {
            let s = s.payload();
            cands = candidates(s);
            sets_version = s.version;
            status = SetStatus {
                generated: true,
                exploration_complete: s.exploration_complete != 0,
                coverage_complete: s.coverage_complete != 0,
                verification_complete: s.verification_complete != 0,
            };
            source_ns = s.header.source_ns;
        }
        if let Some(g) = grids.latest(tick)? {
            let g = g.payload();
            if g.version != grid_version {
                grid_version = g.version;
                // Unknown cells are impassable: the known part of the map is all the costs need.
                cost = Some(LazyGridCost::new(crop_to_known(&grid_from_msg(g), CROP_MARGIN_CELLS), &config.paths));
            }
        }
        if let Some(p) = poses.latest(tick)? {
            robot = Some(pose_from_msg(&p.payload().pose));
        }
        if let Some(n) = nav.latest(tick)? {
            let n = n.payload();
            nav_report = n
                .state()
                .ok()
                .and_then(NavOutcome::from_nav_state)
                .map(|outcome| NavReport { target_seq: n.target_seq, outcome });
        }
        let Some(robot) = robot else { return Ok(()) };
        let euclidean = EuclideanCost;
        let cost_model: &dyn CostModel = match &cost {
            Some(c) => c,
            None => &euclidean,
        };
        let out = planner.update(&PlannerInput {
            time_s: tick.time_s(),
            robot,
            candidates: &cands,
            sets_version,
            status,
            nav: nav_report,
            cost: cost_model,
        });
        if let Some(t) = &out.target
            && t.seq != last_logged_seq
        {
            last_logged_seq = t.seq;
            eprintln!(
                "planner: t = {:.1} s  target {} = {:?} {} at ({:.2}, {:.2}), tour of {} ({:.1} m), phase {}",
                tick.time_s(),
                t.seq,
                t.candidate.kind,
                t.candidate.id,
                t.candidate.position[0],
                t.candidate.position[1],
                out.tour.len(),
                out.tour_length_m,
                out.phase.code()
            );
        }
        if out.target.is_none() && !out.done && had_target {
            eprintln!(
                "planner: t = {:.1} s  no reachable target among {} viewpoints (exploration {}, coverage {}, verification {} complete)",
                tick.time_s(),
                cands.len(),
                status.exploration_complete,
                status.coverage_complete,
                status.verification_complete
            );
        }
        had_target = out.target.is_some();
        if out.done && !logged_done {
            logged_done = true;
            eprintln!(
                "planner: t = {:.1} s  mission over: termination {}, completed {}",
                tick.time_s(),
                out.termination.code(),
                out.completed
            );
        }
        let source = if source_ns > 0 { source_ns } else { tick.woke_ns };
        tour_out.publish(tick, source, |m| {
            let n = out.tour.len().min(MAX_VIEWPOINTS);
            m.n_stops = n as u32;
            for (dst, c) in m.stops.iter_mut().zip(&out.tour[..n]) {
                *dst = viewpoint(c);
            }
            m.length_m = out.tour_length_m;
            if let Some(t) = &out.target {
                m.has_target = 1;
                m.target_seq = t.seq;
                m.target = viewpoint(&t.candidate);
            }
        })?;
        mission_out.publish(tick, source, |m| {
            m.phase = out.phase.code();
            m.done = u8::from(out.done);
            m.completed = u8::from(out.completed);
            m.termination = out.termination.code();
            m.n_replans = out.counters.n_replans;
            m.n_reached[..3].copy_from_slice(&out.counters.n_reached);
            m.n_dropped = out.counters.n_dropped;
            m.n_left = out.counters.n_left;
            m.n_replans_by_trigger = out.counters.n_replans_by_trigger;
        })?;
        Ok(())
    })
}
