//! The launcher's periodic checkpoints of `trajectory.csv`, `map.pgm` + `map.yaml` and
//! `semantic_map.json`, written on a thread of their own. The launcher acknowledges ticks like a
//! stage, and a two-hour run's trajectory is 20 MB, rewritten whole (a temporary file, then a
//! rename) at every checkpoint: done on the tick, that made the launcher's tick grow with the
//! run's length (0.13 to 0.21 ms in a two-hour soak). The tick now formats only the rows since
//! the last checkpoint and hands them over.

use crossbeam::channel::{Sender, bounded};
use std::io::Write as _;
use std::path::PathBuf;
use std::thread::JoinHandle;
use vantage_grid::Grid;
use vantage_slam::MapThresholds;

/// One checkpoint's outputs.
#[derive(Debug)]
pub struct Checkpoint {
    /// The trajectory's rows settled since the last checkpoint (they will not change), as CSV
    /// lines.
    pub settled_rows: String,
    /// The newest rows, not settled yet (formatted again at the next checkpoint), as CSV lines.
    pub tail: String,
    pub grid: Option<Grid<i8>>,
    pub semantic_json: Option<String>,
}

/// The writer thread and the queue to it.
#[derive(Debug)]
pub struct CheckpointWriter {
    queue: Option<Sender<Checkpoint>>,
    thread: Option<JoinHandle<()>>,
}

impl CheckpointWriter {
    /// A writer into `dir`, whose `trajectory.csv` starts with `header`.
    pub fn spawn(dir: PathBuf, header: &'static str, thresholds: MapThresholds) -> std::io::Result<CheckpointWriter> {
        // One checkpoint waits while the one before is written; a tick waits only behind two.
        let (queue, checkpoints) = bounded::<Checkpoint>(1);
        let thread = std::thread::Builder::new().name("checkpoints".into()).spawn(move || {
            let mut settled = String::from(header);
            for c in checkpoints {
                settled.push_str(&c.settled_rows);
                write(&dir, &settled, &c, &thresholds);
            }
        })?;
        Ok(CheckpointWriter { queue: Some(queue), thread: Some(thread) })
    }

    /// Hands a checkpoint to the writer.
    pub fn send(&self, checkpoint: Checkpoint) {
        if let Some(queue) = &self.queue {
            // The writer only stops when the queue closes, so the send cannot fail.
            let _ = queue.send(checkpoint);
        }
    }

    /// Writes what is queued and stops the thread. The run's final outputs come after this, so
    /// that no late checkpoint replaces them.
    pub fn finish(&mut self) {
        self.queue.take();
        if let Some(thread) = self.thread.take()
            && thread.join().is_err()
        {
            eprintln!("[vantage] checkpoint: the writer thread panicked");
        }
    }
}

impl Drop for CheckpointWriter {
    fn drop(&mut self) {
        self.finish();
    }
}

/// Writes one checkpoint's files, each whole; a failure is reported and the run goes on.
fn write(dir: &std::path::Path, settled: &str, c: &Checkpoint, thresholds: &MapThresholds) {
    let written = vantage_runtime::write_atomic(&dir.join("trajectory.csv"), |w| {
        w.write_all(settled.as_bytes())?;
        w.write_all(c.tail.as_bytes())
    });
    if let Err(e) = written {
        eprintln!("[vantage] checkpoint: {e}");
    }
    if let Some(g) = &c.grid
        && let Err(e) = vantage_slam::write_map_yaml_pgm(g, &dir.join("map"), thresholds)
    {
        eprintln!("[vantage] checkpoint: cannot write the map: {e}");
    }
    if let Some(json) = &c.semantic_json {
        let path = dir.join("semantic_map.json");
        if let Err(e) = vantage_runtime::write_atomic(&path, |w| w.write_all(json.as_bytes())) {
            eprintln!("[vantage] checkpoint: cannot write semantic_map.json: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoints_accumulate_the_settled_rows_and_replace_the_tail() {
        let dir = std::env::temp_dir().join(format!("vantage_checkpoint_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let mut writer = CheckpointWriter::spawn(dir.clone(), "h\n", MapThresholds::default()).expect("spawn");
        let rows = |settled: &str, tail: &str| Checkpoint {
            settled_rows: settled.into(),
            tail: tail.into(),
            grid: None,
            semantic_json: Some("{}\n".into()),
        };
        writer.send(rows("1\n", "2?\n"));
        writer.send(rows("2\n3\n", "4?\n"));
        writer.finish();
        assert_eq!(std::fs::read_to_string(dir.join("trajectory.csv")).expect("trajectory"), "h\n1\n2\n3\n4?\n");
        assert_eq!(std::fs::read_to_string(dir.join("semantic_map.json")).expect("semantic map"), "{}\n");
        let names: Vec<String> = std::fs::read_dir(&dir)
            .expect("list")
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        assert!(!names.iter().any(|n| n.ends_with(".tmp")), "{names:?}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
