//! The viewpoint generator as one state machine: [`Generator::step`] takes what arrived in one
//! tick (a grid, camera frames, the object map, the planner's target, the navigator's report,
//! the robot's pose) and returns the sets to publish, with the events worth logging.
//!
//! Timing follows the paper (4.3, 5.3): V_e on every grid update, V_c on th_f of growth or when
//! exploration completes, V_v on every new low-confidence object. Between generations the sets
//! shrink as the camera covers targets and objects get verified, and the targets the navigator
//! reached or gave up on are settled, so that the completion flags stay true to what the robot
//! can do. The rules that are not in the paper are documented where they are decided.

use crate::heights::{ViewReach, up_tilt};
use crate::map::off_heading;
use crate::{
    COVERAGE_TRIGGERS, CameraView, CoverageResult, CoverageState, CoverageTargets, DistanceField, FrontierCluster,
    LowConfidenceObject, MapView, Regenerator, VerticalView, ViewpointConfig, ViewpointError, coverage_layers,
    coverage_viewpoints_with, crop_to_known, exploration_viewpoint, frontiers, headings_towards,
    verification_viewpoints,
};
use serde::{Deserialize, Serialize};
use std::fmt;
use vantage_geometry::{Pose2, Pose3, point_distance};
use vantage_grid::Grid;
use vantage_robot::RobotDescription;
pub use vantage_vocab::{NavState, ViewpointKind, ViewpointTriggers};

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
/// A settled target matches a published viewpoint within this distance.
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

/// One camera frame, at the robot's estimated pose at its stamp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraFrame {
    pub stamp_ns: u64,
    pub robot: Pose2,
    /// The camera's distance ahead of the robot's centre, its height above the floor and its
    /// tilt (radians below the horizontal) when the frame was taken.
    pub mount_x_m: f64,
    pub height_m: f64,
    pub tilt_down_rad: f64,
    pub hfov_rad: f64,
    pub vfov_rad: f64,
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// The frame's surface points ([`crate::heights::surface_points`]: every
    /// `depth_sample_step`-th pixel, in millimetres in the camera's mount frame, x forward, y
    /// left, z up): the surface tops' input. Empty for a fixed camera.
    pub points_mm: Vec<[i16; 3]>,
}

/// One object of the detector's map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObjectReport {
    pub id: u32,
    pub position: [f64; 2],
    /// The height of its centre above the floor.
    pub height_m: f64,
    /// First seen below th_o.
    pub low_confidence: bool,
    /// Some observation reached th_o.
    pub verified: bool,
    /// The class's maximum verification distance; `None` for a class without one.
    pub verify_distance_m: Option<f64>,
    /// The bearing from the object to the camera of its most confident sighting, when known.
    pub seen_from_rad: Option<f64>,
}

/// The planner's current target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TourTarget {
    pub seq: u64,
    pub kind: ViewpointKind,
    pub pos: [f64; 2],
}

/// The navigator's latest report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavReport {
    /// The target it is about ([`TourTarget::seq`]).
    pub target_seq: u64,
    pub state: NavState,
}

/// What arrived in one tick. Everything is optional: a tick may bring nothing new.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GeneratorInput {
    /// Simulated time, for the events.
    pub time_s: f64,
    /// The latest occupancy grid, when a new one came.
    pub grid: Option<Grid<i8>>,
    /// The camera frames of this tick whose pose is known, in order.
    pub frames: Vec<CameraFrame>,
    /// The latest object map, when a new one came.
    pub objects: Option<Vec<ObjectReport>>,
    /// The planner's latest target, when it published one.
    pub target: Option<TourTarget>,
    /// The navigator's latest report, when a new one came.
    pub nav: Option<NavReport>,
    /// The robot's estimated pose now.
    pub robot: Option<Pose2>,
}

/// One viewpoint as the generator publishes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Viewpoint {
    /// Stable while the viewpoint exists; a new viewpoint gets a new id.
    pub id: u32,
    pub kind: ViewpointKind,
    pub pos: [f64; 2],
    /// The views to take there: the headings to turn to and the head's tilt at each (radians
    /// below the horizontal; a heading may come twice, looking straight and up).
    pub headings_rad: Vec<f64>,
    pub tilts_down_rad: Vec<f64>,
    /// Coverage: the targets it was chosen for (world positions).
    pub targets: Vec<[f64; 2]>,
    /// Verification: the objects it verifies.
    pub objects: Vec<u32>,
}

/// The sets and figures to publish.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PublishedSets {
    /// The regeneration rules that fired this tick.
    pub triggers: ViewpointTriggers,
    /// V_e, then V_c, then V_v.
    pub viewpoints: Vec<Viewpoint>,
    /// Bumped on every material change (a viewpoint appeared or went, a generation ran, a flag
    /// flipped), not when V_e moves or a coverage viewpoint loses headings.
    pub version: u64,
    pub exploration_complete: bool,
    pub coverage_complete: bool,
    pub verification_complete: bool,
    pub n_targets_covered: u32,
    pub n_targets_coverable: u32,
    pub n_targets_uncoverable: u32,
    pub n_objects_unverifiable: u32,
}

/// Why a V_c generation ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CoverageCause {
    /// The free area grew by th_f.
    FreeAreaGrowth,
    /// Exploration became complete.
    ExplorationComplete,
    /// The V_c extension (`incremental_growth_m2`).
    Extension,
}

/// Something worth a line in the log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Event {
    /// The navigator settled an exploration target: reached it, or could not (set aside).
    FrontierSettled { pos: [f64; 2], reached: bool },
    /// A verification viewpoint settled without verifying one of its objects.
    VerificationFailed { object: u32, from: [f64; 2], tries: usize, given_up: bool },
    /// Exploration became complete, or reopened.
    Exploration { complete: bool, n_clusters: usize, n_unreachable: usize, n_at_visited: usize },
    /// A V_e went and counts as explored.
    FrontierExplored { id: u32, pos: [f64; 2], near_robot: bool },
    /// V_c was generated or extended.
    Coverage {
        cause: CoverageCause,
        free_area_m2: f64,
        n_viewpoints: usize,
        n_covered: usize,
        n_coverable: usize,
        n_uncoverable: usize,
        n_excluded: usize,
        n_petty: usize,
    },
}

impl fmt::Display for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Event::FrontierSettled { pos, reached } => write!(
                f,
                "V_e at ({:.2}, {:.2}) {} by the navigator",
                pos[0],
                pos[1],
                if *reached { "reached" } else { "set aside" }
            ),
            Event::VerificationFailed { object, from, tries, given_up } => write!(
                f,
                "object {object} not verified from ({:.2}, {:.2}) ({tries} of {VERIFY_ATTEMPTS} tries){}",
                from[0],
                from[1],
                if *given_up { ", given up" } else { "" }
            ),
            Event::Exploration { complete, n_clusters, n_unreachable, n_at_visited } => write!(
                f,
                "exploration {}: {n_clusters} frontier clusters, {n_unreachable} out of reach, {n_at_visited} at visited spots",
                if *complete { "complete" } else { "reopened" },
            ),
            Event::FrontierExplored { id, pos, near_robot } => write!(
                f,
                "V_e {id} at ({:.2}, {:.2}) explored ({})",
                pos[0],
                pos[1],
                if *near_robot { "closed near the robot" } else { "closed" }
            ),
            Event::Coverage {
                cause,
                free_area_m2,
                n_viewpoints,
                n_covered,
                n_coverable,
                n_uncoverable,
                n_excluded,
                n_petty,
            } => write!(
                f,
                "V_c generation ({}): {free_area_m2:.1} m² free, {n_viewpoints} viewpoints, {n_covered} targets covered, {n_coverable} coverable, {n_uncoverable} uncoverable, {n_excluded} left out (given up, or for the current V_c when extending), {n_petty} left to small viewpoints",
                match cause {
                    CoverageCause::Extension => "extension",
                    CoverageCause::ExplorationComplete => "exploration complete",
                    CoverageCause::FreeAreaGrowth => "free area growth",
                },
            ),
        }
    }
}

/// What one step returns.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GeneratorOutput {
    /// The sets, when there is something to publish.
    pub sets: Option<PublishedSets>,
    pub events: Vec<Event>,
}

/// The name of the generator's recorded input stream (`vantage_record`).
pub const STREAM: &str = "viewpoints";
/// Its format version: bump it whenever [`Recorded`] or a type inside it changes.
pub const STREAM_VERSION: u32 = 4;

/// One record of the generator's stream: first its configuration (with the robot description
/// applied to it), then one step per tick, its input and what it returned. Replaying the inputs
/// through a new [`Generator`] must give the same outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Recorded {
    Config { config: ViewpointConfig, robot: Box<RobotDescription> },
    Step { input: GeneratorInput, output: GeneratorOutput },
}

/// The current sets and what the generator concluded about their targets.
#[derive(Debug, Default)]
struct Sets {
    ve: Option<Viewpoint>,
    vc: Vec<Viewpoint>,
    vv: Vec<Viewpoint>,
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

/// The current map and what is derived from it.
#[derive(Debug)]
struct MapState {
    grid: Grid<i8>,
    view: MapView,
    targets: CoverageTargets,
}

/// The viewpoint generator: all its state between ticks.
#[derive(Debug)]
pub struct Generator {
    cfg: ViewpointConfig,
    regen: Regenerator,
    book: FrontierBook,
    sets: Sets,
    map: Option<MapState>,
    coverage: Option<CoverageState>,
    low_confidence: Vec<LowConfidenceObject>,
    /// The planner's current target.
    target: Option<TourTarget>,
    /// The highest target sequence number already settled.
    handled_seq: u64,
    /// Verification viewpoints that settled without verifying their objects: (object, spot).
    /// An object with VERIFY_ATTEMPTS of them is given up.
    failed_verifications: Vec<(u32, [f64; 2])>,
    retry_verification: bool,
    published_flags: Option<(bool, bool)>,
    /// The pose of the last camera frame (stamp, pose), to tell a standing robot from a driving one.
    last_frame: Option<(u64, Pose2)>,
    next_id: u32,
    version: u64,
    /// How often each trigger fired, in the order of `ViewpointTriggers::ALL`.
    triggers_fired: Vec<u64>,
    /// The last V_c generation's result, for inspection.
    last_coverage: Option<CoverageResult>,
}

/// What a step has decided so far about publishing.
#[derive(Debug, Default)]
struct StepFlags {
    triggers: ViewpointTriggers,
    /// Publish.
    changed: bool,
    /// A set changed in a way the planner re-plans for: bumps the version.
    material: bool,
    grid_updated: bool,
}

impl Generator {
    /// A generator with nothing known yet. The configuration must be valid.
    pub fn new(cfg: &ViewpointConfig) -> Result<Generator, ViewpointError> {
        cfg.validate()?;
        Ok(Generator {
            cfg: cfg.clone(),
            regen: Regenerator::from_config(cfg),
            book: FrontierBook::default(),
            sets: Sets::default(),
            map: None,
            coverage: None,
            low_confidence: Vec::new(),
            target: None,
            handled_seq: 0,
            failed_verifications: Vec::new(),
            retry_verification: false,
            published_flags: None,
            last_frame: None,
            next_id: 1,
            version: 0,
            triggers_fired: vec![0; ViewpointTriggers::ALL.len()],
            last_coverage: None,
        })
    }

    /// How often each trigger fired, by name.
    pub fn trigger_counts(&self) -> Vec<(&'static str, u64)> {
        ViewpointTriggers::ALL
            .iter()
            .filter_map(|t| t.names().next())
            .zip(self.triggers_fired.iter().copied())
            .collect()
    }

    /// The current map (cropped to its known part), once a grid came.
    pub fn grid(&self) -> Option<&Grid<i8>> {
        self.map.as_ref().map(|m| &m.grid)
    }

    /// The current map's view, once a grid came.
    pub fn view(&self) -> Option<&MapView> {
        self.map.as_ref().map(|m| &m.view)
    }

    /// The current map's coverage targets, once a grid came.
    pub fn targets(&self) -> Option<&CoverageTargets> {
        self.map.as_ref().map(|m| &m.targets)
    }

    /// The last V_c generation's result (candidates, solver figures, uncoverable targets).
    pub fn last_coverage(&self) -> Option<&CoverageResult> {
        self.last_coverage.as_ref()
    }

    /// The objects still to verify.
    pub fn low_confidence(&self) -> &[LowConfidenceObject] {
        &self.low_confidence
    }

    /// Regenerates V_c and V_v now from `robot`, as on th_f's growth (or on completion, when
    /// exploration is complete) and a new low-confidence object, and returns what is published.
    /// A run never calls this; it is for inspecting what the generator would publish for a
    /// map on which the paper's triggers have not fired (less than th_f of free area).
    pub fn regenerate(&mut self, robot: [f64; 2]) -> Result<GeneratorOutput, ViewpointError> {
        let coverage = if self.sets.exploration_complete {
            ViewpointTriggers::EXPLORATION_COMPLETE
        } else {
            ViewpointTriggers::FREE_AREA_GROWTH
        };
        let mut flags = StepFlags {
            triggers: coverage | ViewpointTriggers::NEW_LOW_CONFIDENCE_OBJECT,
            changed: true,
            material: true,
            ..StepFlags::default()
        };
        let mut events = Vec::new();
        self.generate(robot, &mut flags, &mut events)?;
        self.version += 1;
        let sets = self.publication(&flags);
        Ok(GeneratorOutput { sets, events })
    }

    /// One tick.
    pub fn step(&mut self, input: &GeneratorInput) -> Result<GeneratorOutput, ViewpointError> {
        let mut flags = StepFlags::default();
        let mut events = Vec::new();
        if let Some(grid) = &input.grid {
            self.take_grid(grid)?;
            flags.grid_updated = true;
        }
        for frame in &input.frames {
            flags.changed |= self.observe(frame);
        }
        if let Some(objects) = &input.objects {
            self.take_objects(objects, &mut flags);
        }
        if let Some(t) = input.target {
            self.target = Some(t);
        }
        if let Some(n) = input.nav {
            self.settle(n, &mut flags, &mut events);
        }
        // Every tick: has the robot reached the exploration viewpoint?
        if let (Some(robot), Some(ve)) = (input.robot, &self.sets.ve)
            && point_distance(ve.pos, [robot.x, robot.y]) <= ARRIVED_M
            && !self.book.visited.iter().any(|p| point_distance(*p, ve.pos) < 1e-9)
        {
            self.book.visited.push(ve.pos);
            flags.grid_updated |= self.map.is_some();
        }
        if let Some(robot) = input.robot
            && self.map.is_some()
            && (flags.grid_updated || !flags.triggers.is_empty() || self.retry_verification)
        {
            self.generate([robot.x, robot.y], &mut flags, &mut events)?;
        }
        for (n, t) in self.triggers_fired.iter_mut().zip(ViewpointTriggers::ALL) {
            *n += u64::from(flags.triggers.contains(*t));
        }
        if flags.material {
            self.version += 1;
        }
        let sets = self.publication(&flags);
        Ok(GeneratorOutput { sets, events })
    }

    /// A new grid: cropped to its known part, classified, its coverage targets extracted. When
    /// the known part kept its window (between two grids most cells keep their state), the view
    /// and the targets follow the changed cells instead of being made anew.
    fn take_grid(&mut self, grid: &Grid<i8>) -> Result<(), ViewpointError> {
        let cropped = crop_to_known(grid, CROP_MARGIN_CELLS);
        if let Some(map) = self.map.as_mut().filter(|m| m.grid.geometry == cropped.geometry) {
            let changed = map.view.update(&map.grid, &cropped, &self.cfg)?;
            map.targets.update(&map.view, &changed)?;
            map.grid = cropped;
            return Ok(());
        }
        let view = MapView::new(&cropped, &self.cfg)?;
        match &mut self.coverage {
            Some(s) => s.rebase(cropped.geometry),
            None => {
                let cells = self.cfg.coverage_match_cells(cropped.geometry.resolution_m);
                let mut state = CoverageState::with_match(cropped.geometry, cells);
                if self.cfg.tilting() {
                    state.track_tops(self.cfg.top_margin_m, self.cfg.look_up_to_m);
                }
                self.coverage = Some(state);
            }
        }
        let targets = CoverageTargets::extract(&view);
        self.map = Some(MapState { grid: cropped, view, targets });
        Ok(())
    }

    /// A camera frame marks the coverage targets it saw, and its depth points the surface
    /// tops. True when it covered new targets or opened or closed a surface's top.
    fn observe(&mut self, frame: &CameraFrame) -> bool {
        let (Some(map), Some(state)) = (&self.map, &mut self.coverage) else {
            return false;
        };
        let previous = self.last_frame.replace((frame.stamp_ns, frame.robot));
        if !self.cfg.cover_while_driving && !standing(previous, (frame.stamp_ns, frame.robot)) {
            return false;
        }
        // The surface tops first: the frame's targets are looked up at against them.
        let mut flipped = 0;
        let upper_edge_rad = 0.5 * frame.vfov_rad - frame.tilt_down_rad;
        if !frame.points_mm.is_empty() {
            let pose = Pose3::sensor_on_robot(&frame.robot, frame.mount_x_m, frame.height_m, frame.tilt_down_rad);
            let view = ViewReach { origin: pose.translation, upper_edge_rad };
            let (m, t) = (pose.rotation_matrix(), pose.translation);
            let points = frame.points_mm.iter().map(|p| {
                let p = p.map(|x| f64::from(x) * 1e-3);
                [0, 1, 2].map(|r| m[r][0] * p[0] + m[r][1] * p[1] + m[r][2] * p[2] + t[r])
            });
            flipped = state.observe_tops(&view, points);
        }
        let camera = CameraView {
            position: frame.robot.transform_point([frame.mount_x_m, 0.0]),
            yaw_rad: frame.robot.yaw,
            hfov_rad: frame.hfov_rad,
            range_min_m: frame.range_min_m,
            range_max_m: frame.range_max_m,
            vertical: self.cfg.tilting().then(|| VerticalView {
                height_m: frame.height_m,
                upper_edge_rad,
                highest_edge_rad: 0.5 * frame.vfov_rad - self.cfg.camera.range_rad[0],
            }),
        };
        let newly = state.observe(&map.view, &map.targets, &camera, &self.cfg);
        newly > 0 || flipped > 0
    }

    /// A new object map: the objects still to verify; verified ones leave their viewpoints.
    fn take_objects(&mut self, objects: &[ObjectReport], flags: &mut StepFlags) {
        let failed = &self.failed_verifications;
        self.low_confidence = objects
            .iter()
            .filter(|o| o.low_confidence && !o.verified)
            .filter(|o| !given_up(failed, o.id))
            .filter_map(|o| {
                Some(LowConfidenceObject {
                    id: o.id,
                    position: o.position,
                    height_m: o.height_m,
                    verify_distance_m: o.verify_distance_m?,
                    seen_from_rad: o.seen_from_rad,
                    avoid: None,
                })
            })
            .collect();
        let open: Vec<u32> = self.low_confidence.iter().map(|o| o.id).collect();
        let before = self.sets.vv.len();
        for vp in &mut self.sets.vv {
            vp.objects.retain(|id| open.contains(id));
        }
        self.sets.vv.retain(|vp| !vp.objects.is_empty());
        flags.material |= self.sets.vv.len() != before;
        flags.triggers |= self.regen.on_objects(&open);
    }

    /// A target the navigator reached or could not reach is settled here too, so that the
    /// completion flags stay true to what the robot can do (the planner never offers it again):
    /// a frontier counts as visited, or is set aside; a coverage or verification viewpoint is
    /// removed, and the targets it did not get covered count as given up, the objects it did
    /// not get verified are tried once more from elsewhere, then given up. A reached viewpoint
    /// normally covered its targets already.
    fn settle(&mut self, nav: NavReport, flags: &mut StepFlags, events: &mut Vec<Event>) {
        let Some(target) = self.target else { return };
        if !nav.state.is_final() || nav.target_seq != target.seq || target.seq <= self.handled_seq {
            return;
        }
        self.handled_seq = target.seq;
        let near = |p: [f64; 2]| point_distance(p, target.pos) <= DROPPED_MATCH_M;
        match target.kind {
            ViewpointKind::Exploration => {
                // Out of the navigator's reach: set aside until the map has grown (a frontier seen
                // through a narrow fan of rays is often behind a throat that widens once the robot
                // sees more), then offered again under a new id.
                let reached = nav.state == NavState::Arrived;
                events.push(Event::FrontierSettled { pos: target.pos, reached });
                if reached {
                    self.book.visited.push(target.pos);
                } else {
                    let area = self.map.as_ref().map_or(0.0, |m| m.view.free_area_m2());
                    self.book.set_aside(target.pos, area);
                }
                flags.grid_updated |= self.map.is_some();
            }
            ViewpointKind::Coverage => {
                let before = self.sets.vc.len();
                let state = self.coverage.as_ref();
                let given_up = &mut self.sets.given_up;
                self.sets.vc.retain(|vp| {
                    let keep = !near(vp.pos);
                    if !keep {
                        given_up.extend(vp.targets.iter().filter(|p| !state.is_some_and(|s| s.is_covered(**p))));
                    }
                    keep
                });
                flags.material |= self.sets.vc.len() != before;
            }
            ViewpointKind::Verification => {
                let before = self.sets.vv.len();
                let failed = &mut self.failed_verifications;
                let mut retry = false;
                self.sets.vv.retain(|vp| {
                    let keep = !near(vp.pos);
                    if !keep {
                        for &id in &vp.objects {
                            failed.push((id, vp.pos));
                            let tries = failed.iter().filter(|(o, _)| *o == id).count();
                            let give_up = given_up(failed, id);
                            events.push(Event::VerificationFailed {
                                object: id,
                                from: vp.pos,
                                tries,
                                given_up: give_up,
                            });
                            retry |= !give_up;
                        }
                    }
                    keep
                });
                self.retry_verification |= retry;
                flags.material |= self.sets.vv.len() != before;
            }
        }
    }

    /// The generations this tick calls for, on the current map from the robot's position.
    fn generate(
        &mut self,
        robot: [f64; 2],
        flags: &mut StepFlags,
        events: &mut Vec<Event>,
    ) -> Result<(), ViewpointError> {
        let Some(map) = self.map.take() else { return Ok(()) };
        let result = self.generate_on(&map, robot, flags, events);
        self.map = Some(map);
        result
    }

    fn generate_on(
        &mut self,
        map: &MapState,
        robot: [f64; 2],
        flags: &mut StepFlags,
        events: &mut Vec<Event>,
    ) -> Result<(), ViewpointError> {
        let cfg = &self.cfg;
        let v = &map.view;
        // The frontiers need only the grid: they are found on a second thread while the distance
        // field is computed (in lockstep the other stages wait for this one).
        let (field, clusters) = std::thread::scope(|scope| {
            let clusters = flags.grid_updated.then(|| scope.spawn(|| frontiers(&map.grid, cfg)));
            let field = v.distance_field(robot);
            (field, clusters.map(|h| h.join()))
        });
        let clusters = clusters.transpose().map_err(|_| ViewpointError::Panicked("the frontier search"))?;
        if let Some(clusters) = &clusters {
            self.update_exploration(v, &field, clusters, robot, flags, events)?;
        }
        let extend = flags.triggers.contains(ViewpointTriggers::NEW_AREA);
        if flags.triggers.intersects(COVERAGE_TRIGGERS) || extend {
            let Some(state) = &self.coverage else { return Ok(()) };
            let cause = if extend {
                CoverageCause::Extension
            } else if self.sets.exploration_complete {
                CoverageCause::ExplorationComplete
            } else {
                CoverageCause::FreeAreaGrowth
            };
            let (r, n_petty) =
                self.sets.generate_coverage(v, &field, &map.targets, state, extend, &mut self.next_id, &self.cfg)?;
            events.push(Event::Coverage {
                cause,
                free_area_m2: v.free_area_m2(),
                n_viewpoints: self.sets.vc.len(),
                n_covered: r.n_covered,
                n_coverable: r.n_coverable,
                n_uncoverable: r.uncoverable.len(),
                n_excluded: r.n_excluded,
                n_petty,
            });
            self.last_coverage = Some(r);
            flags.material = true;
        }
        if flags.triggers.contains(ViewpointTriggers::NEW_LOW_CONFIDENCE_OBJECT) || self.retry_verification {
            self.retry_verification = false;
            self.generate_verification(v, &field)?;
            flags.material = true;
        }
        let Some(state) = &self.coverage else { return Ok(()) };
        // Coverage viewpoints whose targets the camera meanwhile covered are no longer needed;
        // the others keep only the views their uncovered targets need (the robot does not turn
        // to a wall it saw on the way). Fewer views are no re-plan.
        let before = self.sets.vc.len();
        self.sets.vc.retain(|vp| vp.targets.iter().any(|p| !state.is_covered(*p)));
        flags.material |= self.sets.vc.len() != before;
        for vp in &mut self.sets.vc {
            let views = coverage_views(vp.pos, &vp.targets, state, &self.cfg);
            if views != (vp.headings_rad.clone(), vp.tilts_down_rad.clone()) {
                (vp.headings_rad, vp.tilts_down_rad) = views;
                flags.changed = true;
            }
        }
        Ok(())
    }

    /// V_e on every grid update: the nearest reachable frontier candidate away from every
    /// visited and set-aside spot, sticking to the current one while it lasts; exploration is
    /// complete when none is left.
    fn update_exploration(
        &mut self,
        v: &MapView,
        field: &DistanceField,
        clusters: &[FrontierCluster],
        robot: [f64; 2],
        flags: &mut StepFlags,
        events: &mut Vec<Event>,
    ) -> Result<(), ViewpointError> {
        let ex = exploration_viewpoint(v, field, clusters, &self.cfg)?;
        // A frontier the robot already stood at that is still there (a gap along a wall the
        // laser cannot close) is not offered again.
        self.book.retry(v.free_area_m2());
        // Stick to the current frontier while it lasts, so that V_e does not flip between two
        // frontiers at similar distances as the robot moves.
        let current = self.sets.ve.as_ref().map(|ve| ve.pos);
        let near_current = |pos: [f64; 2]| current.is_some_and(|at| point_distance(at, pos) < SAME_VE_M);
        let choice = ex
            .reachable
            .iter()
            .find(|c| self.book.is_fresh(c.pos) && near_current(c.pos))
            .or_else(|| ex.reachable.iter().find(|c| self.book.is_fresh(c.pos)))
            .map(|c| c.pos);
        let new_ve = choice.map(|pos| Viewpoint {
            id: self.book.id_for(pos, &mut self.next_id),
            kind: ViewpointKind::Exploration,
            pos,
            headings_rad: vec![],
            tilts_down_rad: vec![],
            targets: vec![],
            objects: vec![],
        });
        let known = field.seed.is_some() && v.free_area_m2() >= MIN_FREE_AREA_M2;
        let complete = choice.is_none() && known;
        if complete != self.sets.exploration_complete {
            events.push(Event::Exploration {
                complete,
                n_clusters: clusters.len(),
                n_unreachable: ex.unreachable.len(),
                n_at_visited: ex.reachable.iter().filter(|c| !self.book.is_fresh(c.pos)).count(),
            });
        }
        let new_id = new_ve.as_ref().map(|p| p.id);
        let old_id = self.sets.ve.as_ref().map(|p| p.id);
        // A frontier that closed while the robot was near it was explored, even if the robot did
        // not get within ARRIVED_M; so was one that closed from afar (the laser saw into it: no
        // cell of a cluster is left within SAME_VE_M; the fragments under th_n cells that flicker
        // along a wall do not count). Either way, map noise along a wall must not bring it back
        // and send the robot across the building.
        if let Some(old) = self.sets.ve.as_ref().filter(|p| Some(p.id) != new_id) {
            let near_robot = point_distance(old.pos, robot) <= CLOSED_NEAR_M;
            let closed = !clusters
                .iter()
                .flat_map(|c| &c.cells)
                .any(|&cell| point_distance(v.geometry.index_center(cell), old.pos) < SAME_VE_M);
            if near_robot || closed {
                events.push(Event::FrontierExplored { id: old.id, pos: old.pos, near_robot });
                self.book.visited.push(old.pos);
            }
        }
        flags.material |= complete != self.sets.exploration_complete || new_id != old_id;
        self.sets.exploration_complete = complete;
        self.sets.ve = new_ve;
        flags.triggers |= self.regen.on_grid_update(v.free_area_m2(), complete);
        flags.changed = true;
        Ok(())
    }

    /// V_v for the objects still to verify, not from where an attempt failed and without the
    /// objects given up since the object map came.
    fn generate_verification(&mut self, v: &MapView, field: &DistanceField) -> Result<(), ViewpointError> {
        let failed = &self.failed_verifications;
        let open: Vec<LowConfidenceObject> = self
            .low_confidence
            .iter()
            .filter(|o| !given_up(failed, o.id))
            .map(|o| LowConfidenceObject {
                avoid: failed.iter().rev().find(|(id, _)| *id == o.id).map(|(_, p)| *p),
                ..*o
            })
            .collect();
        let result = verification_viewpoints(v, field, &open, &self.cfg)?;
        let next_id = &mut self.next_id;
        self.sets.vv = result
            .viewpoints
            .iter()
            .map(|vp| Viewpoint {
                id: take_id(next_id),
                kind: ViewpointKind::Verification,
                pos: vp.pos,
                headings_rad: vp.headings_rad.clone(),
                tilts_down_rad: vp.tilts_down_rad.clone(),
                targets: vec![],
                objects: vp.object_ids.clone(),
            })
            .collect();
        self.sets.unverifiable = result.unverifiable;
        Ok(())
    }

    /// The sets to publish, when something changed or a completion flag flipped: a flag can flip
    /// with nothing else changing (an object given up leaves the list when the next object map
    /// comes), and the planner, waiting for it, must hear.
    fn publication(&mut self, flags: &StepFlags) -> Option<PublishedSets> {
        let sets = &self.sets;
        // Not tied to the current exploration flag: a frontier that flickers after exploration
        // completed does not reopen coverage (the sequential strategies never go back).
        let coverage_complete = sets.covered_after_exploration && sets.vc.is_empty();
        let n_unverifiable = still_unverifiable(&self.low_confidence, &sets.unverifiable);
        let verification_complete = sets.vv.is_empty() && n_unverifiable == self.low_confidence.len();
        let completion = (coverage_complete, verification_complete);
        if !(flags.changed || flags.material || self.published_flags != Some(completion)) {
            return None;
        }
        self.published_flags = Some(completion);
        // Over the current targets (the map and its targets change): covered ones, and the
        // uncovered ones in or next to the cell of a target found uncoverable or given up; the
        // rest are coverable.
        let (covered, uncoverable, total) = match (&self.map, &self.coverage) {
            (Some(map), Some(s)) => {
                let marked =
                    CellMarks::new(sets.uncoverable.iter().chain(&sets.given_up), map.view.geometry.resolution_m);
                let mut covered = 0u32;
                let mut uncoverable = 0u32;
                for target in &map.targets.targets {
                    if s.is_covered(target.pos) {
                        covered += 1;
                    } else if marked.near(target.pos) {
                        uncoverable += 1;
                    }
                }
                (covered, uncoverable, map.targets.targets.len() as u32)
            }
            _ => (0, 0, 0),
        };
        Some(PublishedSets {
            triggers: flags.triggers,
            viewpoints: sets.ve.iter().chain(&sets.vc).chain(&sets.vv).cloned().collect(),
            version: self.version,
            exploration_complete: sets.exploration_complete,
            coverage_complete,
            verification_complete,
            n_targets_covered: covered,
            n_targets_coverable: total - uncoverable,
            n_targets_uncoverable: uncoverable,
            n_objects_unverifiable: n_unverifiable as u32,
        })
    }
}

impl Sets {
    /// Replaces V_c by a cover of the current targets, or with `extend` adds viewpoints for the
    /// targets that none of the current ones is for and keeps those.
    #[allow(clippy::too_many_arguments)]
    fn generate_coverage(
        &mut self,
        v: &MapView,
        field: &DistanceField,
        t: &CoverageTargets,
        state: &CoverageState,
        extend: bool,
        next_id: &mut u32,
        cfg: &ViewpointConfig,
    ) -> Result<(CoverageResult, usize), ViewpointError> {
        // The given-up targets are left out, and when extending those a current viewpoint is for.
        let given_up = CellMarks::new(&self.given_up, v.geometry.resolution_m);
        let current: &[Viewpoint] = if extend { &self.vc } else { &[] };
        let assigned = CellMarks::new(current.iter().flat_map(|vp| vp.targets.iter()), v.geometry.resolution_m);
        let excluded: Vec<bool> =
            t.targets.iter().map(|target| given_up.near(target.pos) || assigned.near(target.pos)).collect();
        let layers = coverage_layers(v, cfg);
        let result = coverage_viewpoints_with(v, field, t, state, &layers, &excluded, cfg)?;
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
            let targets = positions(&vp.targets);
            let (headings_rad, tilts_down_rad) = coverage_views(vp.pos, &targets, state, cfg);
            self.vc.push(Viewpoint {
                id: take_id(next_id),
                kind: ViewpointKind::Coverage,
                pos: vp.pos,
                headings_rad,
                tilts_down_rad,
                targets,
                objects: vec![],
            });
        }
        self.uncoverable.extend(positions(&result.uncoverable));
        for vp in &petty {
            self.uncoverable.extend(positions(&vp.targets));
        }
        self.covered_after_exploration |= self.exploration_complete;
        let n_petty = petty.iter().map(|vp| vp.targets.len()).sum();
        Ok((result, n_petty))
    }
}

/// The views a coverage viewpoint at `pos` takes of those of its `targets` not covered yet.
/// With the fixed camera: a heading at the rest tilt for each sector of the targets not seen yet.
/// With a tilting head, for each sector of the targets not covered (not seen yet, or with an
/// open top): a view at the rest tilt when some target in it is not seen yet, then one looking
/// up to `look_up_to_m` ([`up_tilt`]; a target not seen yet is expected to go on above the rest
/// view, and its up view goes once the rest view shows its top). At most [`crate::MAX_HEADINGS`]
/// sectors.
fn coverage_views(
    pos: [f64; 2],
    targets: &[[f64; 2]],
    state: &CoverageState,
    cfg: &ViewpointConfig,
) -> (Vec<f64>, Vec<f64>) {
    let sector = cfg.sector_width_rad();
    let head = &cfg.camera;
    if !cfg.tilting() {
        let headings = headings_towards(pos, targets.iter().copied().filter(|p| !state.is_seen(*p)), sector);
        let tilts = vec![head.rest_rad; headings.len()];
        return (headings, tilts);
    }
    // (position, seen)
    let open: Vec<([f64; 2], bool)> =
        targets.iter().filter(|p| !state.is_covered(**p)).map(|p| (*p, state.is_seen(*p))).collect();
    let (mut headings, mut tilts) = (Vec::new(), Vec::new());
    for h in headings_towards(pos, open.iter().map(|(p, _)| *p), sector) {
        let inside: Vec<&([f64; 2], bool)> =
            open.iter().filter(|(p, _)| off_heading(pos, h, *p) <= 0.5 * sector + 1e-9).collect();
        if inside.iter().any(|(_, seen)| !seen) {
            headings.push(h);
            tilts.push(head.rest_rad);
        }
        let nearest = inside.iter().map(|(p, _)| point_distance(pos, *p)).fold(f64::INFINITY, f64::min);
        headings.push(h);
        tilts.push(up_tilt(nearest, head.height_m, head.vfov_rad, cfg.look_up_to_m, head.range_rad));
    }
    (headings, tilts)
}

/// The next id, counted up.
fn take_id(next_id: &mut u32) -> u32 {
    *next_id += 1;
    *next_id - 1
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

/// What the generator remembers of frontiers between grid updates: V_e's id and where it got
/// it, the spots explored, and the frontiers the navigator could not reach.
#[derive(Debug, Default)]
struct FrontierBook {
    /// V_e's id and where it got it. V_e keeps its id while it stays within SAME_VE_M of that
    /// spot, so that a frontier creeping forward is one viewpoint; a frontier elsewhere is new.
    anchor: Option<(u32, [f64; 2])>,
    /// Spots the robot explored: no frontier candidate near one is offered again.
    visited: Vec<[f64; 2]>,
    /// Frontiers the navigator could not reach, with the free area then.
    set_aside: Vec<([f64; 2], f64)>,
}

impl FrontierBook {
    /// The navigator could not reach the frontier at `pos`: it is not offered until the free
    /// area grew by RETRY_GROWTH_M2, and then under a new id.
    fn set_aside(&mut self, pos: [f64; 2], free_area_m2: f64) {
        self.set_aside.push((pos, free_area_m2));
        self.anchor = None;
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

    /// The id of V_e at `pos`: the anchor's within SAME_VE_M, else a new one from `next_id`.
    fn id_for(&mut self, pos: [f64; 2], next_id: &mut u32) -> u32 {
        match self.anchor {
            Some((id, at)) if point_distance(at, pos) < SAME_VE_M => id,
            _ => {
                let id = take_id(next_id);
                self.anchor = Some((id, pos));
                id
            }
        }
    }
}

/// The cells (of size `resolution_m`) that hold some points, for "in or next to one of them"
/// tests: the map moves by whole cells as it grows, and its walls' free edge by a cell or so.
struct CellMarks {
    resolution_m: f64,
    /// Ascending, without repeats.
    cells: Vec<(i64, i64)>,
}

impl CellMarks {
    fn new<'a>(points: impl IntoIterator<Item = &'a [f64; 2]>, resolution_m: f64) -> CellMarks {
        let mut cells: Vec<(i64, i64)> = points.into_iter().map(|p| cell_of(*p, resolution_m)).collect();
        cells.sort_unstable();
        cells.dedup();
        CellMarks { resolution_m, cells }
    }

    /// In or 8-adjacent to a marked cell.
    fn near(&self, p: [f64; 2]) -> bool {
        if self.cells.is_empty() {
            return false;
        }
        let (c, r) = cell_of(p, self.resolution_m);
        (-1..=1).any(|dr| (-1..=1).any(|dc| self.cells.binary_search(&(c + dc, r + dr)).is_ok()))
    }
}

/// The cell of size `resolution_m` (counted from the origin) that holds `p`.
fn cell_of(p: [f64; 2], resolution_m: f64) -> (i64, i64) {
    ((p[0] / resolution_m).floor() as i64, (p[1] / resolution_m).floor() as i64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_objects_still_to_verify_count_as_unverifiable() {
        let object = |id| LowConfidenceObject {
            id,
            position: [1.0, 2.0],
            height_m: 0.8,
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
        // V_e keeps its id while within SAME_VE_M of where it got it.
        let mut book = FrontierBook::default();
        assert_eq!(book.id_for([0.0, 0.0], &mut next_id), 10);
        assert_eq!(book.id_for([0.6, 0.0], &mut next_id), 10);
        assert_eq!(book.id_for([1.2, 0.0], &mut next_id), 11, "beyond 1 m of its anchor");
        assert_eq!(book.id_for([1.3, 0.0], &mut next_id), 11, "the anchor moved to where the new id was given");
        book.set_aside([1.3, 0.0], 50.0);
        assert!(!book.is_fresh([1.5, 0.0]) && book.is_fresh([3.0, 0.0]));
        book.retry(51.0);
        assert!(!book.is_fresh([1.5, 0.0]), "the map has not grown enough");
        book.retry(52.5);
        assert!(book.is_fresh([1.5, 0.0]));
        assert_eq!(book.id_for([1.3, 0.0], &mut next_id), 12, "offered again under a new id");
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
