//! What is due: rates on simulated stamps, versions and changes.

use crate::RecorderConfig;
use crate::records::{ComputeRecord, GridRecord, MissionRecord, ObjectsRecord, PoseKind, TourRecord};
use vantage_geometry::Pose3;
use vantage_vocab::ViewpointTriggers;

/// A rate in simulated time: due at the first stamp and then once per period, on a fixed grid
/// of stamps (so that the choice does not drift with the message timing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Every {
    period_ns: u64,
    next_ns: Option<u64>,
    never: bool,
}

impl Every {
    pub fn period_s(period_s: f64) -> Every {
        Every { period_ns: (period_s * 1e9).round() as u64, next_ns: None, never: false }
    }

    /// `hz` per second; 0 never.
    pub fn hz(hz: f64) -> Every {
        if hz > 0.0 { Every::period_s(1.0 / hz) } else { Every { period_ns: 0, next_ns: None, never: true } }
    }

    /// Whether a message stamped `stamp_ns` is due; if so, the next one is due a period later.
    pub fn due(&mut self, stamp_ns: u64) -> bool {
        if self.never || self.next_ns.is_some_and(|next| stamp_ns < next) {
            return false;
        }
        self.next_ns = Some(match self.period_ns {
            0 => stamp_ns + 1,
            p => (stamp_ns / p + 1) * p,
        });
        true
    }
}

/// Decides what the recorder writes: the node asks it about every message it takes.
#[derive(Debug, Clone)]
pub struct Schedule {
    grid: Every,
    last_grid_version: Option<u64>,
    /// The newest grid not yet written.
    pending_grid: Option<GridRecord>,
    scan: Every,
    image: Every,
    cloud_frames: Every,
    poses: [Every; 3],
    last_viewpoints_version: Option<u64>,
    last_mission: Option<MissionRecord>,
    /// The planner's newest mission state, with the viewpoint sets' part filled in from
    /// `sets_state`.
    mission: Option<MissionRecord>,
    sets_state: SetsState,
    last_tour: Option<TourRecord>,
    last_objects: Option<ObjectsRecord>,
    mounts_written: Vec<&'static str>,
    /// Acknowledgements `(tick, stage_id, stage, compute_ns)` of the current tick, held back
    /// until the tick is complete.
    pending_acks: Vec<Ack>,
    /// [`RecorderConfig::compute_times`].
    compute_times: bool,
}

/// One acknowledgement's compute time: `(tick, stage_id, stage, compute_ns)`.
type Ack = (u64, u32, String, u64);

/// The viewpoint sets' part of the mission record: version, last triggers, completion flags.
type SetsState = (u64, Option<ViewpointTriggers>, [bool; 3]);

/// Whether `new` differs from `last` apart from its stamp (`unstamped` clears it); if so it
/// becomes the last.
fn changed<T: Clone + PartialEq>(last: &mut Option<T>, new: &T, unstamped: impl Fn(&T) -> T) -> bool {
    let new = unstamped(new);
    if last.as_ref() == Some(&new) {
        return false;
    }
    *last = Some(new);
    true
}

impl Schedule {
    pub fn new(config: &RecorderConfig) -> Schedule {
        Schedule {
            grid: Every::period_s(config.grid_every_s),
            last_grid_version: None,
            pending_grid: None,
            scan: Every::hz(config.scan_hz),
            image: Every::hz(config.depth_image_hz),
            cloud_frames: Every::hz(config.cloud_frames_hz),
            poses: [Every::hz(config.pose_hz); 3],
            last_viewpoints_version: None,
            last_mission: None,
            mission: None,
            sets_state: (0, None, [false; 3]),
            last_tour: None,
            last_objects: None,
            mounts_written: Vec::new(),
            pending_acks: Vec::new(),
            compute_times: config.compute_times,
        }
    }

    /// The compute times of every tick before `now_tick`, from the acknowledgements taken so
    /// far. A stage may acknowledge the current tick before or after the recorder takes its
    /// inputs, so those are held back until the next call: in lockstep every earlier tick is
    /// complete (the recorder got this tick only after all of them were acknowledged), which
    /// makes each batch, and the file, the same from run to run. The last tick's are dropped.
    /// None without [`RecorderConfig::compute_times`].
    pub fn computes_due(
        &mut self,
        now_tick: u64,
        now_sim_time_ns: u64,
        period_ns: u64,
        acks: impl IntoIterator<Item = Ack>,
    ) -> Vec<ComputeRecord> {
        if !self.compute_times {
            return Vec::new();
        }
        self.pending_acks.extend(acks);
        let (due, held): (Vec<Ack>, Vec<Ack>) = self.pending_acks.drain(..).partition(|a| a.0 < now_tick);
        self.pending_acks = held;
        compute_records(now_tick, now_sim_time_ns, period_ns, due)
    }

    /// A grid of a version not yet written, at most every `grid_every_s`. The node keeps the
    /// newest unwritten grid and asks again on later ticks (and writes it at the end).
    pub fn grid_due(&mut self, version: u64, stamp_ns: u64) -> bool {
        if self.last_grid_version == Some(version) || !self.grid.due(stamp_ns) {
            return false;
        }
        self.last_grid_version = Some(version);
        true
    }

    /// Whether the grid of `version` was already written.
    pub fn grid_written(&self, version: u64) -> bool {
        self.last_grid_version == Some(version)
    }

    /// Whether a grid of `version` is news: neither written nor the one waiting (so the node
    /// copies a grid out of shared memory only then).
    pub fn wants_grid(&self, version: u64) -> bool {
        !self.grid_written(version) && self.pending_grid.as_ref().is_none_or(|p| p.version != version)
    }

    /// Keeps `grid` as the newest unwritten one.
    pub fn offer_grid(&mut self, grid: GridRecord) {
        self.pending_grid = Some(grid);
    }

    /// The waiting grid once it is due, and on the shutdown tick whatever the rate.
    pub fn take_grid(&mut self, shutdown: bool) -> Option<GridRecord> {
        let g = self.pending_grid.as_ref()?;
        let (version, stamp_ns) = (g.version, g.stamp_ns);
        let due = self.grid_due(version, stamp_ns);
        if !due && !shutdown {
            return None;
        }
        self.last_grid_version = Some(version);
        self.pending_grid.take()
    }

    pub fn scan_due(&mut self, stamp_ns: u64) -> bool {
        self.scan.due(stamp_ns)
    }

    /// What a depth frame stamped `stamp_ns` is recorded for: `None` for nothing; else whether
    /// it goes into the depth image, and the camera pose the point cloud is built at when the
    /// cloud is due and `camera` can place the frame (it is asked only then). A cloud frame that
    /// cannot be placed still counts as taken.
    pub fn depth_record(
        &mut self,
        stamp_ns: u64,
        camera: impl FnOnce() -> Option<Pose3>,
    ) -> Option<(bool, Option<Pose3>)> {
        let image = self.image.due(stamp_ns);
        let cloud_camera = if self.cloud_frames.due(stamp_ns) { camera() } else { None };
        (image || cloud_camera.is_some()).then_some((image, cloud_camera))
    }

    pub fn pose_due(&mut self, kind: PoseKind, stamp_ns: u64) -> bool {
        self.poses[kind as usize].due(stamp_ns)
    }

    /// Viewpoint sets are written when their version changes.
    pub fn viewpoints_due(&mut self, version: u64) -> bool {
        let due = self.last_viewpoints_version != Some(version);
        self.last_viewpoints_version = Some(version);
        due
    }

    /// The mission is written when its state changes.
    pub fn mission_due(&mut self, m: &MissionRecord) -> bool {
        changed(&mut self.last_mission, m, |m| MissionRecord { stamp_ns: 0, ..m.clone() })
    }

    /// The viewpoint sets' version, last triggers and completion flags, for the mission record.
    pub fn sets_state(&mut self, version: u64, triggers: Option<ViewpointTriggers>, complete: [bool; 3]) {
        self.sets_state = (version, triggers, complete);
    }

    /// The planner's newest mission state (its sets fields are filled in here).
    pub fn offer_mission(&mut self, m: MissionRecord) {
        self.mission = Some(m);
    }

    /// The mission record with the newest sets state, when it changed (checked every tick: a
    /// change of either part is written).
    pub fn mission_to_write(&mut self) -> Option<MissionRecord> {
        let mut m = self.mission.take()?;
        (m.sets_version, m.triggers, m.complete) = self.sets_state;
        let due = self.mission_due(&m);
        self.mission = Some(m.clone());
        due.then_some(m)
    }

    /// The tour is written when its stops or its target change (the planner publishes it
    /// every tick).
    pub fn tour_due(&mut self, t: &TourRecord) -> bool {
        changed(&mut self.last_tour, t, |t| TourRecord { stamp_ns: 0, ..t.clone() })
    }

    /// The objects are written when one of them changes.
    pub fn objects_due(&mut self, o: &ObjectsRecord) -> bool {
        changed(&mut self.last_objects, o, |o| ObjectsRecord { stamp_ns: 0, ..o.clone() })
    }

    /// A sensor's mount is written once.
    pub fn mount_due(&mut self, frame: &'static str) -> bool {
        let due = !self.mounts_written.contains(&frame);
        if due {
            self.mounts_written.push(frame);
        }
        due
    }
}

/// The compute times of one tick's acknowledgements, each `(tick, stage_id, stage, compute_ns)`
/// of an earlier tick, stamped at that tick's simulated time and sorted in stage order (they
/// arrive in the order the stages finished).
pub fn compute_records(
    now_tick: u64,
    now_sim_time_ns: u64,
    period_ns: u64,
    acks: impl IntoIterator<Item = Ack>,
) -> Vec<ComputeRecord> {
    let mut computes: Vec<ComputeRecord> = acks
        .into_iter()
        .map(|(tick, stage_id, stage, compute_ns)| ComputeRecord {
            stamp_ns: now_sim_time_ns.saturating_sub(now_tick.saturating_sub(tick) * period_ns),
            tick,
            stage_id,
            stage,
            compute_ns,
        })
        .collect();
    computes.sort_by_key(|c| (c.tick, c.stage_id));
    computes
}
