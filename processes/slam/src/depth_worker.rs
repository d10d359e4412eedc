//! The voxel map filled on a thread of its own. Nothing that SLAM publishes depends on the 3D
//! map (it is written to `cloud.ply`), so a depth frame need not hold up the tick that brought
//! it: frames are queued in order and integrated while the stage goes on, and the map is the
//! same as integrating them one after another.

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender, SyncSender, channel, sync_channel};
use std::thread::JoinHandle;

use vantage_geometry::Pose3;
use vantage_record::WriteError;
use vantage_robot::Pinhole;

use crate::voxels::{DepthView, VoxelMap};

/// Frames queued before [`DepthWorker::integrate`] waits for the thread.
const QUEUE_FRAMES: usize = 8;

#[derive(Debug, thiserror::Error)]
pub enum DepthWorkerError {
    #[error("the depth integration thread stopped")]
    Stopped,
    #[error("cannot start the depth integration thread: {0}")]
    Spawn(std::io::Error),
}

#[derive(Debug)]
enum Job {
    Frame { pinhole: Pinhole, depth_m: Vec<f32>, camera: Pose3 },
    WritePly { path: PathBuf },
}

/// What the thread hands back at the end: the map and the depth points integrated.
type Finished = (VoxelMap, usize);

/// A [`VoxelMap`] behind a queue of depth frames, integrated on a thread in the order given.
#[derive(Debug)]
pub struct DepthWorker {
    jobs: Option<SyncSender<Job>>,
    /// The outcomes of the queued writes, in order.
    written: Receiver<Result<usize, WriteError>>,
    thread: Option<JoinHandle<Finished>>,
}

impl DepthWorker {
    /// Starts the thread with `map` (usually empty).
    pub fn new(map: VoxelMap) -> Result<DepthWorker, DepthWorkerError> {
        let (jobs, queue) = sync_channel(QUEUE_FRAMES);
        let (outcomes, written) = channel();
        let thread = std::thread::Builder::new()
            .name("slam-depth".into())
            .spawn(move || work(map, queue, outcomes))
            .map_err(DepthWorkerError::Spawn)?;
        Ok(DepthWorker { jobs: Some(jobs), written, thread: Some(thread) })
    }

    /// Queues a frame (the depth image is copied); waits only while the queue is full.
    pub fn integrate(&self, view: &DepthView, camera: &Pose3) -> Result<(), DepthWorkerError> {
        let job = Job::Frame { pinhole: view.pinhole, depth_m: view.depth_m.to_vec(), camera: *camera };
        self.send(job)
    }

    /// Queues writing the map as it will be after every frame queued so far (see
    /// [`VoxelMap::write_ply`]); the caller does not wait for the disk. The outcome comes from
    /// [`DepthWorker::written`].
    pub fn queue_write_ply(&self, path: &std::path::Path) -> Result<(), DepthWorkerError> {
        self.send(Job::WritePly { path: path.to_path_buf() })
    }

    /// The outcomes of the queued writes finished since the last call (the points written, or
    /// the error), in order.
    pub fn written(&self) -> Vec<Result<usize, WriteError>> {
        self.written.try_iter().collect()
    }

    /// Waits for every queued frame and returns the map with the number of depth points it took;
    /// the worker takes no frames after it.
    pub fn finish(&mut self) -> Result<Finished, DepthWorkerError> {
        self.jobs = None;
        self.thread.take().ok_or(DepthWorkerError::Stopped)?.join().map_err(|_| DepthWorkerError::Stopped)
    }

    fn send(&self, job: Job) -> Result<(), DepthWorkerError> {
        self.jobs.as_ref().ok_or(DepthWorkerError::Stopped)?.send(job).map_err(|_| DepthWorkerError::Stopped)
    }
}

impl Drop for DepthWorker {
    fn drop(&mut self) {
        // Closing the queue ends the thread once it has emptied it.
        self.jobs = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

fn work(mut map: VoxelMap, queue: Receiver<Job>, written: Sender<Result<usize, WriteError>>) -> Finished {
    let mut n_points = 0usize;
    for job in queue {
        match job {
            Job::Frame { pinhole, depth_m, camera } => {
                n_points += map.integrate_depth(&DepthView { pinhole, depth_m: &depth_m }, &camera);
            }
            Job::WritePly { path } => {
                // Nobody listening any more: the worker is being dropped.
                let _ = written.send(map.write_ply(&path));
            }
        }
    }
    (map, n_points)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::voxels::VoxelConfig;
    use vantage_geometry::Pose2;

    #[test]
    fn the_worker_builds_the_map_that_integrating_in_turn_builds() {
        let pinhole =
            Pinhole { width: 16, height: 12, fx: 10.0, fy: 10.0, cx: 8.0, cy: 6.0, range_min_m: 0.2, range_max_m: 5.0 };
        let config = VoxelConfig::default();
        let (mut direct, mut worker) =
            (VoxelMap::new(&config), DepthWorker::new(VoxelMap::new(&config)).expect("started"));
        let mut n_direct = 0;
        for k in 0..20 {
            let depth_m: Vec<f32> = (0..16 * 12).map(|i| 0.5 + ((i * 7 + k * 13) % 40) as f32 * 0.1).collect();
            let camera =
                Pose3::sensor_on_robot(&Pose2::new(0.1 * k as f64, -0.05 * k as f64, 0.3 * k as f64), 0.1, 1.2, 0.3);
            let view = DepthView { pinhole, depth_m: &depth_m };
            n_direct += direct.integrate_depth(&view, &camera);
            worker.integrate(&view, &camera).expect("queued");
        }
        let dir = std::env::temp_dir().join(format!("vantage-depth-worker-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temporary directory");
        worker.queue_write_ply(&dir.join("cloud.ply")).expect("queued");
        let (map, n_points) = worker.finish().expect("finished");
        let outcomes = worker.written();
        assert_eq!(outcomes.len(), 1);
        let n_written = *outcomes[0].as_ref().expect("written");
        assert!(matches!(worker.finish(), Err(DepthWorkerError::Stopped)));
        assert_eq!(n_points, n_direct);
        assert!(n_points > 0 && !map.is_empty());
        assert_eq!(map.centres(1), direct.centres(1));
        assert_eq!(n_written, direct.write_ply(&dir.join("direct.ply")).expect("written"));
        assert_eq!(
            std::fs::read(dir.join("cloud.ply")).expect("read"),
            std::fs::read(dir.join("direct.ply")).expect("read")
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
