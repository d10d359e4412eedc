//! The viewpoint generator's loop: messages in, converted for [`Generator::step`], its sets out.
//! Every decision is the library's; this file converts and logs.

use std::path::Path;
use vantage_detector::ClassTable;
use vantage_msg::services::{DEPTH, GRID, NAV_STATUS, OBJECTS, ODOMETRY, POSE_ESTIMATE, TOUR, VIEWPOINTS};
use vantage_msg::{ObjectFlags, Viewpoint as ViewpointMsg};
use vantage_record::StreamWriter;
use vantage_runtime::convert::{grid_from_msg, pinhole_from_msg, pose_from_msg, viewpoint_to_msg};
use vantage_runtime::{PoseTracker, Stage, StageArgs};
use vantage_viewpoints::{
    CameraFrame, Generator, GeneratorInput, NavReport, ObjectReport, Recorded, STREAM, STREAM_VERSION, TourTarget,
    Viewpoint, ViewpointConfig, heights::surface_points,
};

/// The environment variable naming the folder that recorded input streams go to.
const RECORD_ENV: &str = "VANTAGE_RECORD_INPUTS";

pub fn run(args: &StageArgs) -> anyhow::Result<()> {
    let mut cfg: ViewpointConfig = args.load_config()?;
    cfg.seed = args.stream_seed(5);
    let robot = args.robot()?;
    cfg.apply_robot(&robot);
    let mut generator = Generator::new(&cfg)?;
    // With VANTAGE_RECORD_INPUTS=DIR, every step goes to DIR/viewpoints.stream for replay tests.
    let mut recording = match std::env::var_os(RECORD_ENV) {
        Some(dir) => {
            let mut w = StreamWriter::create(&Path::new(&dir).join("viewpoints.stream"), STREAM, STREAM_VERSION)?;
            w.write(&Recorded::Config { config: cfg.clone(), robot: Box::new(robot) })?;
            Some(w)
        }
        None => None,
    };
    let classes = ClassTable::builtin()?;
    let mut tracker = PoseTracker::new(200);

    let mut stage = Stage::new(args)?;
    let mut grids = stage.input(&GRID)?;
    let mut poses = stage.input(&POSE_ESTIMATE)?;
    let mut odometry = stage.input(&ODOMETRY)?;
    let mut objects = stage.input(&OBJECTS)?;
    let mut frames = stage.input(&DEPTH)?;
    let mut tours = stage.input(&TOUR)?;
    let mut nav = stage.input(&NAV_STATUS)?;
    let mut out = stage.output(&VIEWPOINTS)?;
    stage.ready()?;

    stage.run_loop(|stage, tick| {
        for o in odometry.take(tick)? {
            tracker.add_odometry(o.payload().header.stamp_ns, pose_from_msg(&o.payload().pose));
        }
        for p in poses.take(tick)? {
            tracker.set_estimate(p.payload().header.stamp_ns, pose_from_msg(&p.payload().pose));
        }
        let mut input = GeneratorInput { time_s: tick.time_s(), ..GeneratorInput::default() };
        let mut source_ns = tick.woke_ns;
        if let Some(g) = grids.latest(tick)? {
            source_ns = g.payload().header.source_ns;
            input.grid = Some(grid_from_msg(g.payload()));
        }
        // Camera frames at the estimated pose of their stamp.
        for f in frames.take(tick)? {
            let f = f.payload();
            if let Some(robot) = tracker.pose_at(f.header.stamp_ns) {
                let camera = pinhole_from_msg(f);
                // Only a tilting head plans from the surfaces' heights.
                let (height_m, tilt_down_rad) = (f64::from(f.mount_z_m), f64::from(f.tilt_down_rad));
                let points_mm = if cfg.tilting() {
                    surface_points(f.depths(), &camera, height_m, tilt_down_rad, cfg.depth_sample_step)
                } else {
                    Vec::new()
                };
                input.frames.push(CameraFrame {
                    stamp_ns: f.header.stamp_ns,
                    robot,
                    mount_x_m: f64::from(f.mount_x_m),
                    height_m,
                    tilt_down_rad,
                    hfov_rad: camera.hfov_rad(),
                    vfov_rad: camera.vfov_rad(),
                    range_min_m: camera.range_min_m,
                    range_max_m: camera.range_max_m,
                    points_mm,
                });
            }
        }
        if let Some(o) = objects.latest(tick)? {
            let reports = o.payload().objects().iter().map(|o| {
                let flags = ObjectFlags::from_bits_truncate(o.flags);
                ObjectReport {
                    id: o.id,
                    position: [o.position_m[0], o.position_m[1]],
                    height_m: o.position_m[2],
                    low_confidence: flags.contains(ObjectFlags::LOW_CONFIDENCE),
                    verified: flags.contains(ObjectFlags::VERIFIED),
                    verify_distance_m: classes.d_verify_m(o.class_id),
                    seen_from_rad: Some(f64::from(o.seen_from_rad)),
                }
            });
            input.objects = Some(reports.collect());
        }
        if let Some(t) = tours.latest(tick)?
            && t.payload().has_target != 0
        {
            let t = t.payload();
            input.target = t.target.kind().ok().map(|kind| TourTarget {
                seq: t.target_seq,
                kind,
                pos: [t.target.x_m, t.target.y_m],
            });
        }
        if let Some(n) = nav.latest(tick)? {
            let n = n.payload();
            input.nav = n.state().ok().map(|state| NavReport { target_seq: n.target_seq, state });
        }
        input.robot = tracker.pose_now();

        let output = generator.step(&input)?;
        for event in &output.events {
            eprintln!("viewpoints: t = {:.1} s  {event}", tick.time_s());
        }
        if let Some(sets) = &output.sets {
            out.publish(tick, source_ns, |m| {
                m.triggers = sets.triggers.bits();
                let mut n = 0;
                for (dst, p) in m.viewpoints.iter_mut().zip(&sets.viewpoints) {
                    *dst = to_msg(p);
                    n += 1;
                }
                m.n_viewpoints = n;
                m.version = sets.version;
                m.exploration_complete = u8::from(sets.exploration_complete);
                m.coverage_complete = u8::from(sets.coverage_complete);
                m.verification_complete = u8::from(sets.verification_complete);
                m.n_targets_covered = sets.n_targets_covered;
                m.n_targets_coverable = sets.n_targets_coverable;
                m.n_targets_uncoverable = sets.n_targets_uncoverable;
                m.n_objects_unverifiable = sets.n_objects_unverifiable;
            })?;
        }
        if let Some(w) = &mut recording {
            w.write(&Recorded::Step { input, output })?;
        }
        if tick.shutdown {
            if let Some(w) = recording.take() {
                let n = w.n_records();
                eprintln!("viewpoints: {n} records in {}", w.finish()?.display());
            }
            for (name, n) in generator.trigger_counts() {
                stage.report_extra(&format!("trigger_{name}"), n as f64);
            }
        }
        Ok(())
    })
}

fn to_msg(p: &Viewpoint) -> ViewpointMsg {
    let views = p.headings_rad.iter().zip(&p.tilts_down_rad).map(|(h, t)| (*h as f32, *t as f32));
    viewpoint_to_msg(p.id, p.kind, p.pos, views, &p.objects, p.targets.len() as u32)
}
