//! The planner's loop: viewpoints, grid, pose and the navigator's status in, converted for
//! [`Session::step`]; the tour, its target and the mission state out, every tick. In real time it
//! also steps when an input arrives, and then publishes only a re-solved tour, a new target or a
//! new phase (the navigator's every status would otherwise bring a tour back). Every decision is
//! the library's; this file converts, logs and records.

use std::path::Path;
use vantage_msg::services::{GRID, MISSION, NAV_STATUS, POSE_ESTIMATE, TOUR, VIEWPOINTS};
use vantage_msg::{MAX_VIEWPOINT_HEADINGS, MAX_VIEWPOINTS, ViewpointSets};
use vantage_planner::{
    Candidate, GridUpdate, NavStatus, PlannerConfig, Recorded, STREAM, STREAM_VERSION, Session, SetStatus, SetsUpdate,
    TickInput,
};
use vantage_record::StreamWriter;
use vantage_runtime::convert::{grid_from_msg, pose_from_msg, viewpoint_to_msg};
use vantage_runtime::{Stage, StageArgs};

/// The environment variable naming the folder that recorded input streams go to.
const RECORD_ENV: &str = "VANTAGE_RECORD_INPUTS";

fn sets_from_msg(sets: &ViewpointSets) -> SetsUpdate {
    let candidates = sets.viewpoints().iter().filter_map(|v| {
        Some(Candidate {
            id: v.id,
            kind: v.kind().ok()?,
            position: [v.x_m, v.y_m],
            headings_rad: v.headings_rad[..usize::from(v.n_headings).min(MAX_VIEWPOINT_HEADINGS)].to_vec(),
            tilts_down_rad: v.tilts_down_rad[..usize::from(v.n_headings).min(MAX_VIEWPOINT_HEADINGS)].to_vec(),
            object_ids: v.object_ids[..usize::from(v.n_objects).min(MAX_VIEWPOINT_HEADINGS)].to_vec(),
        })
    });
    SetsUpdate {
        candidates: candidates.collect(),
        version: sets.version,
        status: SetStatus {
            generated: true,
            exploration_complete: sets.exploration_complete != 0,
            coverage_complete: sets.coverage_complete != 0,
            verification_complete: sets.verification_complete != 0,
        },
    }
}

fn viewpoint(c: &Candidate) -> vantage_msg::Viewpoint {
    let views = c.headings_rad.iter().copied().zip(c.tilts_down_rad.iter().copied());
    viewpoint_to_msg(c.id, c.kind, c.position, views, &c.object_ids, 0)
}

pub fn run(args: &StageArgs) -> anyhow::Result<()> {
    let mut config: PlannerConfig = args.load_config()?;
    let robot = args.robot()?;
    config.apply_robot(&robot);
    config.validate().map_err(|e| anyhow::anyhow!("{}", e.within(&args.stage_name)))?;
    let mut session = Session::new(&config);
    // With VANTAGE_RECORD_INPUTS=DIR, every step goes to DIR/planner.stream for replay tests.
    let mut recording = match std::env::var_os(RECORD_ENV) {
        Some(dir) => {
            let mut w = StreamWriter::create(&Path::new(&dir).join("planner.stream"), STREAM, STREAM_VERSION)?;
            w.write(&Recorded::Config { config: config.clone(), robot })?;
            Some(w)
        }
        None => None,
    };
    let mut stage = Stage::new(args)?;
    let mut viewpoints = stage.input(&VIEWPOINTS)?;
    let mut grids = stage.input(&GRID)?;
    let mut poses = stage.input(&POSE_ESTIMATE)?;
    let mut nav = stage.input(&NAV_STATUS)?;
    let mut tour_out = stage.output(&TOUR)?;
    let mut mission_out = stage.output(&MISSION)?;
    stage.ready()?;

    // The latest viewpoint sets' source stamp, passed on for the latency trace.
    let mut source_ns = 0u64;
    // What the last publication said: target, phase, done.
    let mut published: Option<(Option<u64>, u8, bool)> = None;
    stage.run_loop(|stage, tick| {
        let mut input = TickInput { time_s: tick.time_s(), ..TickInput::default() };
        if let Some(s) = viewpoints.latest(tick)? {
            input.sets = Some(sets_from_msg(s.payload()));
            source_ns = s.payload().header.source_ns;
        }
        if let Some(g) = grids.latest(tick)?
            && session.wants_grid(g.payload().version)
        {
            input.grid = Some(GridUpdate { version: g.payload().version, grid: grid_from_msg(g.payload()) });
        }
        input.robot = poses.latest(tick)?.map(|p| pose_from_msg(&p.payload().pose));
        input.nav = nav
            .latest(tick)?
            .map(|n| NavStatus { target_seq: n.payload().target_seq, state: n.payload().state().ok() });

        let output = session.step(&input);
        for event in &output.events {
            eprintln!("planner: t = {:.1} s  {event}", tick.time_s());
        }
        if let Some(out) = &output.planner
            && let said = (out.target.as_ref().map(|t| t.seq), out.phase.code(), out.done)
            && (tick.by_clock || out.replanned.is_some() || published != Some(said))
        {
            published = Some(said);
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
        }
        if let Some(w) = &mut recording {
            w.write(&Recorded::Step { input, output })?;
        }
        if tick.shutdown {
            if let Some(w) = recording.take() {
                let n = w.n_records();
                eprintln!("planner: {n} records in {}", w.finish()?.display());
            }
            let e = session.counters().exploration;
            stage.report_extra("exploration_target_switches", f64::from(e.n_switches));
            stage.report_extra("exploration_target_abandoned", f64::from(e.n_abandoned));
            stage.report_extra("exploration_target_rechosen", f64::from(e.n_rechosen));
            stage.report_extra("exploration_target_max_rechosen", f64::from(e.max_rechosen));
        }
        Ok(())
    })
}
