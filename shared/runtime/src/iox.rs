//! iceoryx2 configuration per run, the run's shared-memory files, and the monotonic clock.

use iceoryx2::prelude::*;
use std::path::{Path as StdPath, PathBuf};

/// The iceoryx2 configuration of a run: every file the run creates carries `prefix`, so runs
/// (and parallel tests) never see each other's services.
pub fn iox_config(prefix: &str) -> anyhow::Result<Config> {
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|e| anyhow::anyhow!("invalid iceoryx2 prefix {prefix:?}: {e:?}"))?;
    Ok(config)
}

/// The files of a run's shared memory and service directories (those whose name starts with the
/// run's prefix), in `/dev/shm` and under iceoryx2's root path.
pub fn run_files(prefix: &str) -> Vec<PathBuf> {
    let root = Config::default().global.root_path().to_string();
    let mut found = Vec::new();
    for dir in ["/dev/shm".to_string(), root] {
        collect_prefixed(StdPath::new(&dir), prefix, &mut found);
    }
    found
}

fn collect_prefixed(dir: &StdPath, prefix: &str, found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        if name.to_string_lossy().starts_with(prefix) {
            found.push(path);
        } else if path.is_dir() {
            collect_prefixed(&path, prefix, found);
        }
    }
}

/// Removes every file of the run with this prefix; returns how many were removed.
pub fn cleanup_run(prefix: &str) -> usize {
    run_files(prefix)
        .into_iter()
        .filter(|p| if p.is_dir() { std::fs::remove_dir_all(p).is_ok() } else { std::fs::remove_file(p).is_ok() })
        .count()
}

/// The machine's monotonic clock in nanoseconds, comparable between processes.
pub fn monotonic_ns() -> u64 {
    use iceoryx2_bb_posix::clock::{ClockType, Time};
    Time::now_with_clock(ClockType::Monotonic).map(|t| t.as_duration().as_nanos() as u64).unwrap_or(0)
}

/// Creates an iceoryx2 node of the run with this prefix.
pub fn node(prefix: &str, name: &str) -> anyhow::Result<Node<ipc::Service>> {
    let config = iox_config(prefix)?;
    let node_name: NodeName = name.try_into().map_err(|e| anyhow::anyhow!("invalid node name {name:?}: {e:?}"))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("cannot create iceoryx2 node: {e:?}"))
}
