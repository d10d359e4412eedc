//! The MCAP file and the thread that writes it.

use crate::convert::*;
use crate::foxglove as fg;
use crate::live::LiveView;
use crate::records::{PoseKind, Record};
use crate::schedule::Every;
use crate::{FILE_NAME, RecorderConfig, RecorderError};
use crossbeam::channel::{Receiver, Sender, TrySendError, bounded};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};
use vantage_slam::{DepthView, VoxelConfig, VoxelMap};

/// The topics and schemas of the file, besides one compute channel per stage.
pub const CHANNELS: &[(&str, &str)] = &[
    ("/map/grid", "foxglove.Grid"),
    ("/lrf/scan", "foxglove.LaserScan"),
    ("/rgbd/depth", "foxglove.RawImage"),
    ("/map/points", "foxglove.PointCloud"),
    ("/pose/estimate", "foxglove.PoseInFrame"),
    ("/pose/ground_truth", "foxglove.PoseInFrame"),
    ("/pose/odometry", "foxglove.PoseInFrame"),
    ("/tf", "foxglove.FrameTransform"),
    ("/navigator/path", "foxglove.SceneUpdate"),
    ("/viewpoints", "foxglove.SceneUpdate"),
    ("/planner/tour", "foxglove.SceneUpdate"),
    ("/objects", "foxglove.SceneUpdate"),
    ("/mission", "vantage.Mission"),
];

/// The schema of the compute channels.
pub const COMPUTE_SCHEMA: &str = "vantage.StageCompute";

/// What the writer wrote.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WriterSummary {
    pub messages: u64,
    /// The point cloud's voxels at the end.
    pub voxels: usize,
}

/// The MCAP file being written: channels opened on first use, the point cloud's voxels, and
/// each channel's sequence numbers.
struct McapFile<W: Write + Seek> {
    writer: mcap::Writer<W>,
    schemas: BTreeMap<&'static str, u16>,
    channels: BTreeMap<String, (u16, u32)>,
    voxels: VoxelMap,
    cloud: Every,
    last_cloud_ns: Option<u64>,
    cloud_min_points: u32,
    depth_image_step: usize,
    last_stamp_ns: u64,
    odom_written: bool,
    messages: u64,
    /// The same messages, served to Foxglove clients while the run goes.
    live: Option<LiveView>,
}

type McapResult<T> = Result<T, mcap::McapError>;

impl<W: Write + Seek> McapFile<W> {
    fn new(w: W, config: &RecorderConfig, live: Option<LiveView>) -> McapResult<Self> {
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(config.compression_level)
            // Compression runs on this thread alone: the machine's cores belong to the stages.
            .compression_threads(0)
            .profile("")
            .create(w)?;
        let voxels = VoxelMap::new(&VoxelConfig {
            size_m: config.voxel_size_m,
            max_voxels: 2_000_000,
            min_points_export: config.cloud_min_points,
            pixel_step: config.cloud_pixel_step,
        });
        let mut file = McapFile {
            writer,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            voxels,
            cloud: Every::period_s(config.cloud_every_s),
            last_cloud_ns: None,
            cloud_min_points: config.cloud_min_points,
            depth_image_step: config.depth_image_step,
            last_stamp_ns: 0,
            odom_written: false,
            messages: 0,
            live,
        };
        // Every channel exists from the start, so that the file lists them all even when a
        // pipeline publishes nothing on some.
        for (topic, schema) in CHANNELS {
            file.channel(topic, schema)?;
        }
        Ok(file)
    }

    fn channel(&mut self, topic: &str, schema: &'static str) -> McapResult<(u16, u32)> {
        if let Some(c) = self.channels.get(topic) {
            return Ok(*c);
        }
        let schema_id = match self.schemas.get(schema) {
            Some(id) => *id,
            None => {
                let text = fg::schema(schema).map(|s| s.to_string()).unwrap_or_default();
                let id = self.writer.add_schema(schema, fg::SCHEMA_ENCODING, text.as_bytes())?;
                self.schemas.insert(schema, id);
                id
            }
        };
        let id = self.writer.add_channel(schema_id, topic, fg::MESSAGE_ENCODING, &BTreeMap::new())?;
        self.channels.insert(topic.to_string(), (id, 0));
        if let Some(live) = &mut self.live {
            let text = fg::schema(schema).map(|s| s.to_string()).unwrap_or_default();
            live.open(topic, schema, fg::SCHEMA_ENCODING, text.as_bytes(), fg::MESSAGE_ENCODING)
                .map_err(|e| mcap::McapError::Io(std::io::Error::other(e)))?;
        }
        Ok((id, 0))
    }

    fn write<T: Serialize>(&mut self, topic: &str, schema: &'static str, stamp_ns: u64, msg: &T) -> McapResult<()> {
        let (id, _) = self.channel(topic, schema)?;
        let data = serde_json::to_vec(msg).map_err(|e| mcap::McapError::Io(std::io::Error::other(e)))?;
        let sequence = self.channels.get_mut(topic).map_or(0, |c| {
            c.1 += 1;
            c.1
        });
        let header =
            mcap::records::MessageHeader { channel_id: id, sequence, log_time: stamp_ns, publish_time: stamp_ns };
        self.writer.write_to_known_channel(&header, &data)?;
        if let Some(live) = &self.live {
            live.log(topic, stamp_ns, &data);
        }
        self.messages += 1;
        self.last_stamp_ns = self.last_stamp_ns.max(stamp_ns);
        Ok(())
    }

    fn write_cloud(&mut self, stamp_ns: u64) -> McapResult<()> {
        self.last_cloud_ns = Some(stamp_ns);
        let points = self.voxels.centres(self.cloud_min_points);
        self.write("/map/points", "foxglove.PointCloud", stamp_ns, &cloud_message(stamp_ns, &points))
    }

    fn record(&mut self, r: Record) -> McapResult<()> {
        match r {
            Record::Grid(g) => self.write("/map/grid", "foxglove.Grid", g.stamp_ns, &grid_message(&g)),
            Record::Scan(s) => self.write("/lrf/scan", "foxglove.LaserScan", s.stamp_ns, &scan_message(&s)),
            Record::Depth(d) => {
                if d.image {
                    let image = depth_image_message(&d, self.depth_image_step);
                    self.write("/rgbd/depth", "foxglove.RawImage", d.stamp_ns, &image)?;
                }
                if let Some(camera) = &d.cloud_camera {
                    self.voxels.integrate_depth(&DepthView { pinhole: d.pinhole, depth_m: &d.depth_m }, camera);
                    if self.cloud.due(d.stamp_ns) {
                        self.write_cloud(d.stamp_ns)?;
                    }
                }
                Ok(())
            }
            Record::Pose { kind, stamp_ns, pose } => {
                if kind == PoseKind::Odometry && !self.odom_written {
                    self.odom_written = true;
                    self.write("/tf", "foxglove.FrameTransform", stamp_ns, &odom_transform(stamp_ns))?;
                }
                self.write(kind.topic(), "foxglove.PoseInFrame", stamp_ns, &pose_message(kind, stamp_ns, &pose))?;
                self.write("/tf", "foxglove.FrameTransform", stamp_ns, &pose_transform(kind, stamp_ns, &pose))
            }
            Record::SensorMount { frame, stamp_ns, mount } => {
                self.write("/tf", "foxglove.FrameTransform", stamp_ns, &mount_transform(frame, stamp_ns, &mount))
            }
            Record::Path { stamp_ns, points_m } => {
                self.write("/navigator/path", "foxglove.SceneUpdate", stamp_ns, &path_message(stamp_ns, &points_m))
            }
            Record::Viewpoints(v) => {
                self.write("/viewpoints", "foxglove.SceneUpdate", v.stamp_ns, &viewpoints_message(&v))
            }
            Record::Tour(t) => self.write("/planner/tour", "foxglove.SceneUpdate", t.stamp_ns, &tour_message(&t)),
            Record::Objects(o) => self.write("/objects", "foxglove.SceneUpdate", o.stamp_ns, &objects_message(&o)),
            Record::Mission(m) => self.write("/mission", "vantage.Mission", m.stamp_ns, &mission_message(&m)),
            Record::Compute(computes) => {
                for c in &computes {
                    self.write(&compute_topic(&c.stage), COMPUTE_SCHEMA, c.stamp_ns, &compute_message(c))?;
                }
                Ok(())
            }
        }
    }

    /// The last point cloud (unless one was just written), then the summary.
    fn finish(mut self) -> McapResult<WriterSummary> {
        if !self.voxels.is_empty() && self.last_cloud_ns != Some(self.last_stamp_ns) {
            self.write_cloud(self.last_stamp_ns)?;
        }
        self.writer.finish()?;
        if let Some(live) = self.live.take() {
            live.stop();
        }
        Ok(WriterSummary { messages: self.messages, voxels: self.voxels.len() })
    }
}

/// Writes every record it receives until the sender is dropped, then finishes the file.
pub fn write_records<W: Write + Seek>(
    w: W,
    config: &RecorderConfig,
    live: Option<LiveView>,
    records: impl IntoIterator<Item = Record>,
) -> Result<WriterSummary, mcap::McapError> {
    let mut file = McapFile::new(w, config, live)?;
    for r in records {
        file.record(r)?;
    }
    file.finish()
}

/// `run.mcap` being written by its own thread, fed through a bounded channel.
#[derive(Debug)]
pub struct McapRecorder {
    sender: Option<Sender<Record>>,
    thread: Option<std::thread::JoinHandle<Result<WriterSummary, RecorderError>>>,
    /// How often a record found the queue full and the tick waited for the writer.
    pub n_waits: u64,
}

impl McapRecorder {
    /// Starts writing `path` (through a temporary file, renamed into place at the end), and
    /// serving the same messages on `live` if given.
    pub fn start(path: &Path, config: &RecorderConfig, live: Option<LiveView>) -> Result<McapRecorder, RecorderError> {
        let (sender, receiver): (Sender<Record>, Receiver<Record>) = bounded(config.queue_capacity);
        let (path, config) = (path.to_path_buf(), config.clone());
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || {
                let mut summary = WriterSummary::default();
                vantage_record::write_atomic(&path, |w| {
                    summary = write_records(w, &config, live, receiver.iter()).map_err(std::io::Error::other)?;
                    Ok(())
                })
                .map_err(|e| RecorderError::Write { path: e.path, source: e.cause })?;
                Ok(summary)
            })
            .map_err(|e| RecorderError::Write { path: PathBuf::from(FILE_NAME), source: e })?;
        Ok(McapRecorder { sender: Some(sender), thread: Some(thread), n_waits: 0 })
    }

    /// Queues a record; waits only when the queue is full.
    pub fn send(&mut self, r: Record) -> Result<(), RecorderError> {
        let Some(sender) = &self.sender else { return Err(RecorderError::WriterGone) };
        match sender.try_send(r) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(r)) => {
                self.n_waits += 1;
                sender.send(r).map_err(|_| RecorderError::WriterGone)
            }
            Err(TrySendError::Disconnected(_)) => Err(RecorderError::WriterGone),
        }
    }

    /// Closes the queue, waits for the writer to finish the file, and returns what it wrote.
    pub fn finish(mut self) -> Result<WriterSummary, RecorderError> {
        self.sender = None;
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(RecorderError::WriterPanicked),
            None => Err(RecorderError::WriterGone),
        }
    }
}
