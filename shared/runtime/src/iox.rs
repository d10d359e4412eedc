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

/// What [`clean_run`] found and removed for one run prefix.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CleanReport {
    pub prefix: String,
    /// Dead nodes whose stale resources iceoryx2 removed.
    pub dead_nodes: usize,
    /// Nodes still alive (then nothing else is removed).
    pub alive_nodes: usize,
    /// Files of the prefix removed after the dead nodes' cleanup.
    pub files: usize,
}

/// Cleans the iceoryx2 resources of the run with `prefix`: iceoryx2's own dead-node cleanup
/// first, then, when no node of the run is alive, every file left that carries the prefix.
pub fn clean_run(prefix: &str) -> anyhow::Result<CleanReport> {
    let config = iox_config(prefix)?;
    let mut report = CleanReport { prefix: prefix.to_string(), ..Default::default() };
    let mut failures = Vec::new();
    Node::<ipc::Service>::list(&config, |state| {
        match state {
            NodeState::Alive(_) => report.alive_nodes += 1,
            NodeState::Dead(view) => match view.blocking_remove_stale_resources(std::time::Duration::from_secs(1)) {
                Ok(()) => report.dead_nodes += 1,
                Err(e) => failures.push(format!("{e:?}")),
            },
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow::anyhow!("cannot list the nodes of run {prefix}: {e:?}"))?;
    anyhow::ensure!(failures.is_empty(), "cannot clean a dead node of run {prefix}: {}", failures.join(", "));
    if report.alive_nodes == 0 {
        report.files = cleanup_run(prefix);
    }
    Ok(report)
}

/// The prefixes of the launcher's runs (`vtg<pid>_<n>_`) that have files in shared memory or
/// under iceoryx2's root, with the launcher's pid, sorted.
pub fn launcher_run_prefixes() -> Vec<(String, u32)> {
    let root = Config::default().global.root_path().to_string();
    let mut files = Vec::new();
    for dir in ["/dev/shm".to_string(), root] {
        collect_prefixed(StdPath::new(&dir), "vtg", &mut files);
    }
    let mut prefixes: Vec<(String, u32)> = files
        .iter()
        .filter_map(|p| p.file_name()?.to_str().and_then(launcher_prefix_of).map(|(s, pid)| (s.to_string(), pid)))
        .collect();
    prefixes.sort();
    prefixes.dedup();
    prefixes
}

/// `vtg<pid>_<digits>_` at the start of a file name, and the pid.
fn launcher_prefix_of(name: &str) -> Option<(&str, u32)> {
    let mut parts = name.strip_prefix("vtg")?.splitn(3, '_');
    let (pid, n) = (parts.next()?, parts.next()?);
    parts.next()?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !(digits(pid) && digits(n)) {
        return None;
    }
    Some((&name[..3 + pid.len() + 1 + n.len() + 1], pid.parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn launcher_prefixes_are_read_from_file_names() {
        assert_eq!(
            launcher_prefix_of("vtg4859_318324427379_9204dd_node.0_10_0.global_mgmt"),
            Some(("vtg4859_318324427379_", 4859))
        );
        assert_eq!(launcher_prefix_of("vtgprobe_9204dd_node"), None);
        assert_eq!(launcher_prefix_of("iox2_9204dd_node"), None);
        assert_eq!(launcher_prefix_of("vtg12_x_"), None);
    }
}
