//! The viewpoint generator's loop, with the paper's timing: V_e on every grid update, V_c when
//! the free area grew by more than th_f since the last generation or exploration became
//! complete, V_v on every new low-confidence object. Between regenerations, viewpoints whose
//! targets the camera has meanwhile covered (or whose objects got verified) are dropped.
//! Coverage is tracked from the camera frames at the estimated pose.

use vantage_detector::ClassTable;
use vantage_geometry::{Pose2, point_distance};
use vantage_grid::Grid;
use vantage_msg::services::{DEPTH, GRID, NAV_STATUS, OBJECTS, ODOMETRY, POSE_ESTIMATE, TOUR, VIEWPOINTS};
use vantage_msg::{MAX_VIEWPOINT_HEADINGS, MAX_VIEWPOINTS, Viewpoint, nav_state, object_flags, viewpoint_kind};
use vantage_runtime::convert::{grid_from_msg, pose_from_msg};
use vantage_runtime::{PoseTracker, Stage, StageArgs};
use vantage_viewpoints::{
    CameraView, CoverageState, CoverageTargets, DistanceField, FrontierCluster, LowConfidenceObject, MapView,
    Regenerator, Triggers, ViewpointConfig, coverage_layers, coverage_viewpoints_with, crop_to_known,
    exploration_viewpoint, frontiers, headings_towards, near_frontiers, verification_viewpoints,
};

/// Cells of unknown margin kept around the known part of the map.
const CROP_MARGIN_CELLS: usize = 20;
/// Exploration cannot be complete before the robot stands in known free space and this much of
/// it is known (the first scans of a run leave the map nearly empty).
const MIN_FREE_AREA_M2: f64 = 2.0;
/// The robot counts as having reached V_e within this distance of it (the navigator may stop
/// up to 0.5 m short of a goal it cannot stand on)...
const ARRIVED_M: f64 = 0.7;
/// ...and frontier candidates within this distance of a reached one are not offered again.
const VISITED_RADIUS_M: f64 = 1.0;
/// A V_e that goes while the robot is within this distance of it counts as visited.
const CLOSED_NEAR_M: f64 = 2.0;
/// A frontier the navigator could not reach is offered again once the free area grew by this.
const RETRY_GROWTH_M2: f64 = 2.0;
/// A dropped target matches a published viewpoint within this distance.
const DROPPED_MATCH_M: f64 = 0.3;
/// A low-confidence object is tried from this many verification viewpoints before it is given
/// up: a viewpoint the robot reached may still not verify it (the object stands behind
/// something the flat map does not show, or its estimate moved).
const VERIFY_ATTEMPTS: usize = 2;
/// An exploration viewpoint within this distance of where it got its id keeps the id.
const SAME_VE_M: f64 = 1.0;
/// Without `cover_while_driving`, a frame covers targets only when the robot moved slower than
/// this since the previous frame.
const STANDING_SPEED_MPS: f64 = 0.05;

/// One published viewpoint, with what it is for.
#[derive(Debug, Clone)]
struct Published {
    id: u32,
    kind: u8,
    pos: [f64; 2],
    headings: Vec<f64>,
    /// Coverage: the targets it was chosen for (world positions).
    targets: Vec<[f64; 2]>,
    /// Verification: the objects it verifies.
    objects: Vec<u32>,
}

#[derive(Debug, Default)]
struct Sets {
    ve: Option<Published>,
    /// With `all_frontiers`: the other frontiers' candidates, nearest first.
    ve_more: Vec<Published>,
    vc: Vec<Published>,
    vv: Vec<Published>,
    exploration_complete: bool,
    /// A coverage generation ran after exploration completed.
    covered_after_exploration: bool,
    /// The objects the last V_v generation found no viewpoint for.
    unverifiable: Vec<u32>,
    /// Targets no viewpoint can cover: those of the last V_c generation that no candidate saw
    /// or only a petty viewpoint did, and the given-up ones.
    uncoverable: Vec<[f64; 2]>,
    /// Targets of coverage viewpoints the robot reached or gave up on without covering them.
    /// Later generations leave them out: a viewpoint was planned for them and did not do.
    given_up: Vec<[f64; 2]>,
}

/// What a V_c generation reads.
struct CoverageInput<'a> {
    view: &'a MapView,
    field: &'a DistanceField,
    targets: &'a CoverageTargets,
    state: &'a CoverageState,
    /// This grid update's frontiers, if it had any.
    clusters: Option<&'a [FrontierCluster]>,
}

/// A V_c generation's figures, for the log.
struct CoverageSummary {
    n_covered: usize,
    n_coverable: usize,
    n_uncoverable: usize,
    n_excluded: usize,
    /// Targets left to viewpoints with fewer than `min_targets_per_viewpoint`.
    n_petty: usize,
}

impl Sets {
    /// Replaces V_c by a cover of the current targets, or with `extend` adds viewpoints for the
    /// targets that none of the current ones is for and keeps those.
    fn generate_coverage(
        &mut self,
        input: &CoverageInput,
        extend: bool,
        next_id: &mut u32,
        cfg: &ViewpointConfig,
    ) -> anyhow::Result<CoverageSummary> {
        let (v, t) = (input.view, input.targets);
        // The given-up targets are left out, and while exploring (when configured) the targets
        // near frontiers, which wait for a later generation.
        let mut excluded = match (input.clusters, self.exploration_complete) {
            (Some(c), false) => near_frontiers(t, c, cfg.defer_near_frontier_m),
            _ => vec![false; t.len()],
        };
        let given_up = CellMarks::new(&self.given_up, v.geometry.resolution_m);
        // An extension covers only the targets that none of the current viewpoints is for.
        let current: &[Published] = if extend { &self.vc } else { &[] };
        let assigned = CellMarks::new(current.iter().flat_map(|vp| vp.targets.iter()), v.geometry.resolution_m);
        for (x, target) in excluded.iter_mut().zip(&t.targets) {
            *x |= given_up.near(target.pos) || assigned.near(target.pos);
        }
        let layers = coverage_layers(v, cfg);
        let result = coverage_viewpoints_with(v, input.field, t, input.state, &layers, &excluded, cfg)?;
        let positions = |indices: &[u32]| -> Vec<[f64; 2]> {
            indices.iter().filter_map(|k| t.targets.get(*k as usize)).map(|t| t.pos).collect()
        };
        if !extend {
            self.vc.clear();
            self.uncoverable.clear();
        }
        // A viewpoint for a handful of targets is not worth a trip (mostly cells the map refined
        // along walls already seen): its targets count as uncoverable.
        let (worth, petty): (Vec<_>, Vec<_>) =
            result.viewpoints.iter().partition(|vp| vp.targets.len() >= cfg.min_targets_per_viewpoint);
        for vp in worth {
            *next_id += 1;
            self.vc.push(Published {
                id: *next_id - 1,
                kind: viewpoint_kind::COVERAGE,
                pos: vp.pos,
                headings: vp.headings_rad.clone(),
                targets: positions(&vp.targets),
                objects: vec![],
            });
        }
        self.uncoverable.extend(positions(&result.uncoverable));
        for vp in &petty {
            self.uncoverable.extend(positions(&vp.targets));
        }
        self.covered_after_exploration |= self.exploration_complete;
        Ok(CoverageSummary {
            n_covered: result.n_covered,
            n_coverable: result.n_coverable,
            n_uncoverable: result.uncoverable.len(),
            n_excluded: result.n_excluded,
            n_petty: petty.iter().map(|vp| vp.targets.len()).sum(),
        })
    }
}

pub fn run(args: &StageArgs) -> anyhow::Result<()> {
    let mut cfg: ViewpointConfig = args.load_config()?;
    cfg.seed = args.stream_seed(5);
    cfg.apply_robot(&args.robot()?);
    cfg.validate()?;
    let classes = ClassTable::builtin()?;
    let mut regen = Regenerator::from_config(&cfg);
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

    let mut next_id = 1u32;
    let mut book = FrontierBook::new(cfg.all_frontiers);
    // The planner's current target (seq, kind, position).
    let mut target: Option<(u64, u8, [f64; 2])> = None;
    let mut handled_seq = 0u64;
    // Verification viewpoints that settled without verifying their objects: (object, spot). An
    // object with VERIFY_ATTEMPTS of them is given up.
    let mut failed_verifications: Vec<(u32, [f64; 2])> = Vec::new();
    let mut retry_verification = false;
    let mut published_flags: Option<(bool, bool)> = None;
    let mut sets = Sets::default();
    let mut grid: Option<Grid<i8>> = None;
    let mut view: Option<MapView> = None;
    let mut targets: Option<CoverageTargets> = None;
    let mut state: Option<CoverageState> = None;
    let mut low_confidence: Vec<LowConfidenceObject> = Vec::new();
    // The pose of the last camera frame (stamp, pose), to tell a standing robot from a driving one.
    let mut last_frame: Option<(u64, Pose2)> = None;
    let mut version = 0u64;
    let mut triggers_fired = [0u64; 5];
    stage.run_loop(|stage, tick| {
        for o in odometry.take(tick)? {
            tracker.add_odometry(o.payload().header.stamp_ns, pose_from_msg(&o.payload().pose));
        }
        for p in poses.take(tick)? {
            tracker.set_estimate(p.payload().header.stamp_ns, pose_from_msg(&p.payload().pose));
        }
        let mut triggers = 0u32;
        // `changed`: publish; `material`: a set changed in a way the planner re-plans for (a
        // viewpoint appeared or went, a generation ran, a flag flipped), which bumps the version.
        let mut changed = false;
        let mut material = false;
        let mut grid_updated = false;
        let mut source_ns = tick.woke_ns;

        if let Some(g) = grids.latest(tick)? {
            source_ns = g.payload().header.source_ns;
            let cropped = crop_to_known(&grid_from_msg(g.payload()), CROP_MARGIN_CELLS);
            let v = MapView::new(&cropped, &cfg)?;
            match &mut state {
                Some(s) => s.rebase(cropped.geometry),
                None => {
                    let cells = cfg.coverage_match_cells(cropped.geometry.resolution_m);
                    state = Some(CoverageState::with_match(cropped.geometry, cells));
                }
            }
            targets = Some(CoverageTargets::extract(&v));
            view = Some(v);
            grid = Some(cropped);
            grid_updated = true;
        }
        // Camera frames mark coverage targets as seen, at the estimated pose of their stamp.
        for f in frames.take(tick)? {
            let f = f.payload();
            let (Some(v), Some(t), Some(s), Some(robot)) =
                (&view, &targets, &mut state, tracker.pose_at(f.header.stamp_ns))
            else {
                continue;
            };
            let previous = last_frame.replace((f.header.stamp_ns, robot));
            if !cfg.cover_while_driving && !standing(previous, (f.header.stamp_ns, robot)) {
                continue;
            }
            let hfov = 2.0 * (0.5 * f64::from(f.width) / f64::from(f.fx)).atan();
            let ahead = robot.transform_point([f64::from(f.mount_x_m), 0.0]);
            let camera = CameraView {
                position: ahead,
                yaw_rad: robot.yaw,
                hfov_rad: hfov,
                range_min_m: f64::from(f.range_min_m),
                range_max_m: f64::from(f.range_max_m),
            };
            if s.observe(v, t, &camera, &cfg) > 0 {
                changed = true;
            }
        }
        if let Some(o) = objects.latest(tick)? {
            low_confidence = o
                .payload()
                .objects()
                .iter()
                .filter(|o| o.flags & object_flags::LOW_CONFIDENCE != 0 && o.flags & object_flags::VERIFIED == 0)
                .filter(|o| !given_up(&failed_verifications, o.id))
                .filter_map(|o| {
                    Some(LowConfidenceObject {
                        id: o.id,
                        position: [o.position_m[0], o.position_m[1]],
                        verify_distance_m: classes.d_verify_m(o.class_id)?,
                        seen_from_rad: Some(f64::from(o.seen_from_rad)),
                        avoid: None,
                    })
                })
                .collect();
            // Objects that got verified leave their viewpoints.
            let open: Vec<u32> = low_confidence.iter().map(|o| o.id).collect();
            let before = sets.vv.len();
            for vp in &mut sets.vv {
                vp.objects.retain(|id| open.contains(id));
            }
            sets.vv.retain(|vp| !vp.objects.is_empty());
            material |= sets.vv.len() != before;
            triggers |= regen.on_objects(&open).0;
        }

        // A target the navigator reached or could not reach is settled here too, so that the
        // completion flags stay true to what the robot can do (the planner never offers it
        // again): a frontier counts as visited; a coverage or verification viewpoint is removed,
        // and the targets it did not get covered count as uncoverable, the objects it did not
        // get verified as given up. A reached viewpoint normally covered its targets already.
        if let Some(t) = tours.latest(tick)?
            && t.payload().has_target != 0
        {
            let t = t.payload();
            target = Some((t.target_seq, t.target.kind, [t.target.x_m, t.target.y_m]));
        }
        if let Some(n) = nav.latest(tick)?
            && let Some((seq, kind, pos)) = target
        {
            let n = n.payload();
            let settled =
                n.state == nav_state::ARRIVED || n.state == nav_state::UNREACHABLE || n.state == nav_state::STUCK;
            if settled && n.target_seq == seq && seq > handled_seq {
                handled_seq = seq;
                let near = |p: [f64; 2]| point_distance(p, pos) <= DROPPED_MATCH_M;
                match kind {
                    viewpoint_kind::EXPLORATION => {
                        // Reached: explored. Out of the navigator's reach: set aside until the map
                        // has grown (a frontier seen through a narrow fan of rays is often behind
                        // a throat that widens once the robot sees more), then offered again
                        // under a new id.
                        let area = view.as_ref().map_or(0.0, |v| v.free_area_m2());
                        eprintln!(
                            "viewpoints: t = {:.1} s  V_e at ({:.2}, {:.2}) {} by the navigator",
                            tick.time_s(),
                            pos[0],
                            pos[1],
                            if n.state == nav_state::ARRIVED { "reached" } else { "set aside" }
                        );
                        if n.state == nav_state::ARRIVED {
                            book.visited.push(pos);
                        } else {
                            book.set_aside(pos, area);
                        }
                        grid_updated |= grid.is_some();
                    }
                    viewpoint_kind::COVERAGE => {
                        let before = sets.vc.len();
                        sets.vc.retain(|vp| {
                            let keep = !near(vp.pos);
                            if !keep {
                                let open =
                                    vp.targets.iter().filter(|p| !state.as_ref().is_some_and(|s| s.is_covered(**p)));
                                sets.given_up.extend(open);
                            }
                            keep
                        });
                        material |= sets.vc.len() != before;
                    }
                    _ => {
                        let before = sets.vv.len();
                        sets.vv.retain(|vp| {
                            let keep = !near(vp.pos);
                            if !keep {
                                // Tried again from elsewhere, up to VERIFY_ATTEMPTS spots.
                                for &id in &vp.objects {
                                    failed_verifications.push((id, vp.pos));
                                    let tries = failed_verifications.iter().filter(|(o, _)| *o == id).count();
                                    let give_up = given_up(&failed_verifications, id);
                                    eprintln!(
                                        "viewpoints: t = {:.1} s  object {id} not verified from ({:.2}, {:.2}) ({tries} of {VERIFY_ATTEMPTS} tries){}",
                                        tick.time_s(),
                                        vp.pos[0],
                                        vp.pos[1],
                                        if give_up { ", given up" } else { "" }
                                    );
                                    retry_verification |= !give_up;
                                }
                            }
                            keep
                        });
                        material |= sets.vv.len() != before;
                    }
                }
            }
        }
        // Every tick: has the robot reached an exploration viewpoint?
        if let Some(robot) = tracker.pose_now() {
            for ve in sets.ve.iter().chain(&sets.ve_more) {
                if point_distance(ve.pos, [robot.x, robot.y]) <= ARRIVED_M && !book.visited.iter().any(|p| point_distance(*p, ve.pos) < 1e-9) {
                    book.visited.push(ve.pos);
                    grid_updated |= grid.is_some();
                }
            }
        }
        if let (Some(g), Some(v), Some(t), Some(s), Some(robot)) = (&grid, &view, &targets, &state, tracker.pose_now())
            && (grid_updated || triggers != 0 || retry_verification)
        {
            // The frontiers need only the grid: they are found on a second thread while the
            // distance field is computed (in lockstep the other stages wait for this one).
            let (field, clusters) = std::thread::scope(|scope| {
                let clusters = grid_updated.then(|| scope.spawn(|| frontiers(g, &cfg)));
                let field = v.distance_field([robot.x, robot.y]);
                (field, clusters.map(|h| h.join()))
            });
            let clusters =
                clusters.transpose().map_err(|_| anyhow::anyhow!("the frontier thread panicked"))?;
            if let Some(clusters) = &clusters {
                // V_e on every grid update.
                let ex = exploration_viewpoint(v, &field, clusters, &cfg)?;
                // A frontier the robot already stood at that is still there (a gap along a wall the
                // laser cannot close) is not offered again: V_e is the nearest reachable candidate
                // away from every visited spot, and exploration is complete when none is left.
                book.retry(v.free_area_m2());
                // Stick to the current frontier while it lasts, so that V_e does not flip between
                // two frontiers at similar distances as the robot moves.
                let near_current = |pos: [f64; 2]| {
                    sets.ve.as_ref().is_some_and(|ve| point_distance(ve.pos, pos) < SAME_VE_M)
                };
                let choice = ex
                    .reachable
                    .iter()
                    .find(|c| book.is_fresh(c.pos) && near_current(c.pos))
                    .or_else(|| ex.reachable.iter().find(|c| book.is_fresh(c.pos)));
                // With `all_frontiers`, every other fresh candidate too (one per metre).
                let mut chosen: Vec<[f64; 2]> = choice.iter().map(|c| c.pos).collect();
                if cfg.all_frontiers {
                    for c in ex.reachable.iter().filter(|c| book.is_fresh(c.pos)) {
                        if chosen.iter().all(|q| point_distance(*q, c.pos) >= SAME_VE_M) {
                            chosen.push(c.pos);
                        }
                    }
                }
                let mut published: Vec<Published> = book
                    .assign_ids(&chosen, &mut next_id)
                    .into_iter()
                    .zip(&chosen)
                    .map(|(id, &pos)| Published {
                        id,
                        kind: viewpoint_kind::EXPLORATION,
                        pos,
                        headings: vec![],
                        targets: vec![],
                        objects: vec![],
                    })
                    .collect();
                let more = if published.len() > 1 { published.split_off(1) } else { Vec::new() };
                let new_ve = published.pop();
                let known = field.seed.is_some() && v.free_area_m2() >= MIN_FREE_AREA_M2;
                let complete = choice.is_none() && known;
                if complete != sets.exploration_complete {
                    eprintln!(
                        "viewpoints: t = {:.1} s  exploration {}: {} frontier clusters, {} out of reach, {} at visited spots",
                        tick.time_s(),
                        if complete { "complete" } else { "reopened" },
                        clusters.len(),
                        ex.unreachable.len(),
                        ex.reachable.iter().filter(|c| !book.is_fresh(c.pos)).count()
                    );
                }
                let new_ids: Vec<u32> = new_ve.iter().chain(&more).map(|p| p.id).collect();
                let old_ids: Vec<u32> = sets.ve.iter().chain(&sets.ve_more).map(|p| p.id).collect();
                // A frontier that closed while the robot was near it was explored, even if the
                // robot did not get within ARRIVED_M; so was one that closed from afar (the laser
                // saw into it: no cell of a cluster is left within SAME_VE_M; the fragments under
                // th_n cells that flicker along a wall do not count). Either way, map noise along
                // a wall must not bring it back and send the robot across the building.
                for old in sets.ve.iter().chain(&sets.ve_more).filter(|p| !new_ids.contains(&p.id)) {
                    let near_robot = point_distance(old.pos, [robot.x, robot.y]) <= CLOSED_NEAR_M;
                    if near_robot
                        || !clusters.iter().flat_map(|c| &c.cells).any(|&cell| {
                            let p = v.geometry.index_center(cell);
                            point_distance(p, old.pos) < SAME_VE_M
                        })
                    {
                        eprintln!(
                            "viewpoints: t = {:.1} s  V_e {} at ({:.2}, {:.2}) explored ({})",
                            tick.time_s(),
                            old.id,
                            old.pos[0],
                            old.pos[1],
                            if near_robot { "closed near the robot" } else { "closed" }
                        );
                        book.visited.push(old.pos);
                    }
                }
                material |= complete != sets.exploration_complete || new_ids != old_ids;
                sets.exploration_complete = complete;
                sets.ve = new_ve;
                sets.ve_more = more;
                triggers |= regen.on_grid_update(v.free_area_m2(), sets.exploration_complete).0;
                changed = true;
            }
            let extend = Triggers(triggers).coverage_extension();
            if Triggers(triggers).coverage() || extend {
                let input = CoverageInput { view: v, field: &field, targets: t, state: s, clusters: clusters.as_deref() };
                let r = sets.generate_coverage(&input, extend, &mut next_id, &cfg)?;
                eprintln!(
                    "viewpoints: t = {:.1} s  V_c generation ({}): {:.1} m² free, {} viewpoints, {} targets covered, {} coverable, {} uncoverable, {} left out (given up, near frontiers, or for the current V_c when extending), {} left to small viewpoints",
                    tick.time_s(),
                    if extend {
                        "extension"
                    } else if sets.exploration_complete {
                        "exploration complete"
                    } else {
                        "free area growth"
                    },
                    v.free_area_m2(),
                    sets.vc.len(),
                    r.n_covered,
                    r.n_coverable,
                    r.n_uncoverable,
                    r.n_excluded,
                    r.n_petty,
                );
                material = true;
            }
            if triggers & vantage_viewpoints::trigger::NEW_LOW_CONFIDENCE_OBJECT != 0 || retry_verification {
                retry_verification = false;
                // Not from where an attempt failed; without the objects given up since the
                // objects message came.
                let open: Vec<LowConfidenceObject> = low_confidence
                    .iter()
                    .filter(|o| !given_up(&failed_verifications, o.id))
                    .map(|o| LowConfidenceObject {
                        avoid: failed_verifications.iter().rev().find(|(id, _)| *id == o.id).map(|(_, p)| *p),
                        ..*o
                    })
                    .collect();
                let result = verification_viewpoints(v, &field, &open, &cfg)?;
                sets.vv = result
                    .viewpoints
                    .iter()
                    .map(|vp| {
                        next_id += 1;
                        Published {
                            id: next_id - 1,
                            kind: viewpoint_kind::VERIFICATION,
                            pos: vp.pos,
                            headings: vp.headings_rad.clone(),
                            targets: vec![],
                            objects: vp.object_ids.clone(),
                        }
                    })
                    .collect();
                sets.unverifiable = result.unverifiable;
                material = true;
            }
            // Coverage viewpoints whose targets the camera meanwhile saw are no longer needed;
            // the others keep only the headings their uncovered targets need (the robot does not
            // turn to a wall it saw on the way). Fewer headings are no re-plan.
            let before = sets.vc.len();
            sets.vc.retain(|vp| vp.targets.iter().any(|p| !s.is_covered(*p)));
            material |= sets.vc.len() != before;
            for vp in &mut sets.vc {
                let open = vp.targets.iter().copied().filter(|p| !s.is_covered(*p));
                let headings = headings_towards(vp.pos, open, cfg.sector_width_rad());
                if headings != vp.headings {
                    vp.headings = headings;
                    changed = true;
                }
            }
        }
        for (i, bit) in [1u32, 2, 4, 8, 16].iter().enumerate() {
            triggers_fired[i] += u64::from(triggers & bit != 0);
        }
        if material {
            version += 1;
        }
        // Not tied to the current exploration flag: a frontier that flickers after exploration
        // completed does not reopen coverage (the sequential strategies never go back).
        let coverage_complete = sets.covered_after_exploration && sets.vc.is_empty();
        let n_unverifiable = still_unverifiable(&low_confidence, &sets.unverifiable);
        let verification_complete = sets.vv.is_empty() && n_unverifiable == low_confidence.len();
        // A flag can flip with nothing else changing (an object given up leaves the list when the
        // next object map comes): the planner, waiting for it, must hear.
        let flags = (coverage_complete, verification_complete);
        if changed || material || published_flags != Some(flags) {
            published_flags = Some(flags);
            // Over the current targets (the map and its targets change): covered ones, and the
            // uncovered ones in or next to the cell of a target found uncoverable or given up; the
            // rest are coverable.
            let (covered, uncoverable, total) = match (&targets, &state, &view) {
                (Some(t), Some(s), Some(v)) => {
                    let marked = CellMarks::new(sets.uncoverable.iter().chain(&sets.given_up), v.geometry.resolution_m);
                    let mut covered = 0u32;
                    let mut uncoverable = 0u32;
                    for target in &t.targets {
                        if s.is_covered(target.pos) {
                            covered += 1;
                        } else if marked.near(target.pos) {
                            uncoverable += 1;
                        }
                    }
                    (covered, uncoverable, t.targets.len() as u32)
                }
                _ => (0, 0, 0),
            };
            out.publish(tick, source_ns, |m| {
                m.triggers = triggers;
                let all = sets.ve.iter().chain(&sets.ve_more).chain(&sets.vc).chain(&sets.vv).take(MAX_VIEWPOINTS);
                let mut n = 0;
                for (dst, p) in m.viewpoints.iter_mut().zip(all) {
                    *dst = to_msg(p);
                    n += 1;
                }
                m.n_viewpoints = n;
                m.version = version;
                m.exploration_complete = u8::from(sets.exploration_complete);
                m.coverage_complete = u8::from(coverage_complete);
                m.verification_complete = u8::from(verification_complete);
                m.n_targets_covered = covered;
                m.n_targets_coverable = total - uncoverable;
                m.n_targets_uncoverable = uncoverable;
                m.n_objects_unverifiable = n_unverifiable as u32;
            })?;
        }
        if tick.shutdown {
            let names =
                ["grid_update", "free_area_growth", "exploration_complete", "new_low_confidence_object", "new_area"];
            for (name, n) in names.iter().zip(triggers_fired)
            {
                stage.report_extra(&format!("trigger_{name}"), n as f64);
            }
        }
        Ok(())
    })
}

/// How many of the objects still to verify the last V_v generation found no viewpoint for (an
/// object verified on the way since then no longer counts).
fn still_unverifiable(low_confidence: &[LowConfidenceObject], unverifiable: &[u32]) -> usize {
    low_confidence.iter().filter(|o| unverifiable.contains(&o.id)).count()
}

/// The robot stood (or turned in place) between two camera frames (stamp, pose): it moved
/// slower than STANDING_SPEED_MPS. The first frame has nothing to compare with and is not.
fn standing(previous: Option<(u64, Pose2)>, now: (u64, Pose2)) -> bool {
    previous.is_some_and(|(stamp, before)| {
        let dt = now.0.saturating_sub(stamp) as f64 * 1e-9;
        dt > 0.0 && point_distance([now.1.x, now.1.y], [before.x, before.y]) <= STANDING_SPEED_MPS * dt
    })
}

/// An object whose verification failed from VERIFY_ATTEMPTS viewpoints is given up.
fn given_up(failed_verifications: &[(u32, [f64; 2])], id: u32) -> bool {
    failed_verifications.iter().filter(|(o, _)| *o == id).count() >= VERIFY_ATTEMPTS
}

/// What the generator remembers of frontiers between grid updates: the exploration viewpoints'
/// ids, the spots explored, and the frontiers the navigator could not reach.
struct FrontierBook {
    /// With `all_frontiers` every frontier keeps an anchor; alone, V_e keeps only its latest.
    all_frontiers: bool,
    /// Each exploration viewpoint's id and where it got it. A viewpoint keeps its id while it
    /// stays within SAME_VE_M of that spot, so that a frontier creeping forward is one viewpoint;
    /// a frontier elsewhere is new.
    anchors: Vec<(u32, [f64; 2])>,
    /// Spots the robot explored: no frontier candidate near one is offered again.
    visited: Vec<[f64; 2]>,
    /// Frontiers the navigator could not reach, with the free area then.
    set_aside: Vec<([f64; 2], f64)>,
}

impl FrontierBook {
    fn new(all_frontiers: bool) -> FrontierBook {
        FrontierBook { all_frontiers, anchors: Vec::new(), visited: Vec::new(), set_aside: Vec::new() }
    }

    /// The navigator could not reach the frontier at `pos`: it is not offered until the free
    /// area grew by RETRY_GROWTH_M2, and then under a new id.
    fn set_aside(&mut self, pos: [f64; 2], free_area_m2: f64) {
        self.set_aside.push((pos, free_area_m2));
        if self.all_frontiers {
            self.anchors.retain(|(_, at)| point_distance(*at, pos) >= SAME_VE_M);
        } else {
            self.anchors.clear();
        }
    }

    /// Offers the set-aside frontiers again once the free area has grown enough.
    fn retry(&mut self, free_area_m2: f64) {
        self.set_aside.retain(|(_, at)| free_area_m2 - at <= RETRY_GROWTH_M2);
    }

    /// Away from every visited and set-aside spot.
    fn is_fresh(&self, pos: [f64; 2]) -> bool {
        self.visited
            .iter()
            .chain(self.set_aside.iter().map(|(p, _)| p))
            .all(|p| point_distance(*p, pos) > VISITED_RADIUS_M)
    }

    /// The ids of exploration viewpoints at `positions`: each takes the id of an unused anchor
    /// within SAME_VE_M, else a new one from `next_id`.
    fn assign_ids(&mut self, positions: &[[f64; 2]], next_id: &mut u32) -> Vec<u32> {
        let mut used: Vec<u32> = Vec::with_capacity(positions.len());
        for &pos in positions {
            let anchored =
                self.anchors.iter().find(|(id, at)| point_distance(*at, pos) < SAME_VE_M && !used.contains(id));
            let id = match anchored {
                Some((id, _)) => *id,
                None => {
                    *next_id += 1;
                    if !self.all_frontiers {
                        self.anchors.clear();
                    }
                    self.anchors.push((*next_id - 1, pos));
                    *next_id - 1
                }
            };
            used.push(id);
        }
        if self.all_frontiers {
            self.anchors.retain(|(id, _)| used.contains(id));
        }
        used
    }
}

/// The cells (of size `resolution_m`) that hold some points, for "in or next to one of them"
/// tests: the map moves by whole cells as it grows, and its walls' free edge by a cell or so.
struct CellMarks {
    resolution_m: f64,
    cells: std::collections::HashSet<(i64, i64)>,
}

impl CellMarks {
    fn new<'a>(points: impl IntoIterator<Item = &'a [f64; 2]>, resolution_m: f64) -> CellMarks {
        CellMarks { resolution_m, cells: points.into_iter().map(|p| cell_of(*p, resolution_m)).collect() }
    }

    /// In or 8-adjacent to a marked cell.
    fn near(&self, p: [f64; 2]) -> bool {
        let (c, r) = cell_of(p, self.resolution_m);
        (-1..=1).any(|dr| (-1..=1).any(|dc| self.cells.contains(&(c + dc, r + dr))))
    }
}

/// The cell of size `resolution_m` (counted from the origin) that holds `p`.
fn cell_of(p: [f64; 2], resolution_m: f64) -> (i64, i64) {
    ((p[0] / resolution_m).floor() as i64, (p[1] / resolution_m).floor() as i64)
}

fn to_msg(p: &Published) -> Viewpoint {
    let mut v = Viewpoint {
        id: p.id,
        kind: p.kind,
        x_m: p.pos[0],
        y_m: p.pos[1],
        n_headings: p.headings.len().min(MAX_VIEWPOINT_HEADINGS) as u8,
        n_objects: p.objects.len().min(MAX_VIEWPOINT_HEADINGS) as u8,
        n_targets: p.targets.len() as u32,
        ..Default::default()
    };
    for (dst, h) in v.headings_rad.iter_mut().zip(&p.headings) {
        *dst = *h as f32;
    }
    for (dst, id) in v.object_ids.iter_mut().zip(&p.objects) {
        *dst = *id;
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_objects_still_to_verify_count_as_unverifiable() {
        let object = |id| LowConfidenceObject {
            id,
            position: [1.0, 2.0],
            verify_distance_m: 3.0,
            seen_from_rad: None,
            avoid: None,
        };
        assert_eq!(still_unverifiable(&[object(3), object(5)], &[5, 9]), 1, "9 was verified on the way");
        assert_eq!(still_unverifiable(&[], &[5]), 0);
        assert_eq!(still_unverifiable(&[object(3)], &[]), 0);
    }

    #[test]
    fn a_frame_counts_as_standing_only_when_the_robot_barely_moved_since_the_last() {
        let at = |x: f64, yaw: f64| Pose2 { x, y: 2.0, yaw };
        let s = 1_000_000_000u64;
        assert!(!standing(None, (s, at(1.0, 0.0))), "the first frame has nothing to compare with");
        assert!(standing(Some((s, at(1.0, 0.0))), (2 * s, at(1.0, 1.5))), "turning in place is standing");
        assert!(standing(Some((s, at(1.0, 0.0))), (2 * s, at(1.04, 0.0))), "0.04 m/s");
        assert!(!standing(Some((s, at(1.0, 0.0))), (s + s / 5, at(1.1, 0.0))), "driving at 0.5 m/s");
        assert!(!standing(Some((s, at(1.0, 0.0))), (s, at(1.0, 0.0))), "no time between the frames");
    }

    #[test]
    fn frontier_ids_follow_their_spot_and_set_aside_frontiers_come_back_later() {
        let mut next_id = 10;
        // Alone: V_e keeps its id while within SAME_VE_M of where it got it.
        let mut book = FrontierBook::new(false);
        assert_eq!(book.assign_ids(&[[0.0, 0.0]], &mut next_id), vec![10]);
        assert_eq!(book.assign_ids(&[[0.6, 0.0]], &mut next_id), vec![10]);
        assert_eq!(book.assign_ids(&[[1.2, 0.0]], &mut next_id), vec![11], "beyond 1 m of its anchor");
        assert_eq!(book.assign_ids(&[], &mut next_id), Vec::<u32>::new());
        assert_eq!(book.assign_ids(&[[1.3, 0.0]], &mut next_id), vec![11], "the anchor outlives a gap");
        book.set_aside([1.3, 0.0], 50.0);
        assert!(!book.is_fresh([1.5, 0.0]) && book.is_fresh([3.0, 0.0]));
        book.retry(51.0);
        assert!(!book.is_fresh([1.5, 0.0]), "the map has not grown enough");
        book.retry(52.5);
        assert!(book.is_fresh([1.5, 0.0]));
        assert_eq!(book.assign_ids(&[[1.3, 0.0]], &mut next_id), vec![12], "offered again under a new id");

        // Every frontier: each keeps its own id, two near one anchor do not share it, and an
        // anchor nobody used is forgotten.
        let mut book = FrontierBook::new(true);
        assert_eq!(book.assign_ids(&[[0.0, 0.0], [5.0, 0.0]], &mut next_id), vec![13, 14]);
        assert_eq!(book.assign_ids(&[[5.2, 0.0], [0.1, 0.0], [0.3, 0.0]], &mut next_id), vec![14, 13, 15]);
        assert_eq!(book.assign_ids(&[[5.2, 0.0]], &mut next_id), vec![14]);
        assert_eq!(book.assign_ids(&[[0.0, 0.0]], &mut next_id), vec![16]);
        book.set_aside([0.0, 0.0], 0.0);
        assert_eq!(book.anchors.len(), 0);
    }

    #[test]
    fn cell_marks_hold_points_and_their_neighbours() {
        let marks = CellMarks::new(&[[1.02, 1.02], [-0.01, 2.0]], 0.05);
        assert!(marks.near([1.02, 1.02]) && marks.near([1.07, 0.97]), "the cell and a neighbour");
        assert!(!marks.near([1.12, 1.02]), "two cells away");
        assert!(marks.near([-0.04, 2.01]), "negative coordinates floor to their own cell");
        assert!(!CellMarks::new(&[], 0.05).near([0.0, 0.0]));
    }
}
