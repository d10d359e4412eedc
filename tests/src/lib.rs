//! End-to-end tests that start the real processes through the launcher (see `tests/`), the
//! one helper every test that reads the reference data uses: [`reference_data`], and the
//! mutation fuzzing of every reader of outside input: [`fuzz`] (its tests are `tests/fuzz.rs`).
//!
//! The end-to-end tests need the workspace's binaries next to the test executable's profile
//! folder: build them first with `cargo build --release --workspace --bins` (the README's test
//! command does).

use std::io::Write;
use std::path::{Path, PathBuf};

pub mod fuzz;

/// The recorded input stream `name` in the repository's `tests/streams` (see its README), which
/// the libraries' replay tests read. It is part of the repository, so it is never skipped.
pub fn recorded_stream(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("streams").join(name)
}

/// The reference data folder, `../shared/data` beside the repository: TSPLIB instances, the
/// CARMEN laser logs, HouseExpo, the KTH ROS maps and the COCO names.
pub fn reference_data_dir() -> PathBuf {
    let repository = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap_or(Path::new(".."));
    repository.parent().unwrap_or(Path::new("..")).join("shared").join("data")
}

/// The path of `relative` (e.g. `"tsplib"` or `"carmen/intel-corrected.log.gz"`) in the
/// reference data folder, for a test that needs it. When it is absent, the test fails under CI
/// (the environment variable `CI` is `true`), since it must not pass without its data;
/// otherwise this prints that the test is skipped and which path is missing, and returns `None`.
///
/// Use it as `let Some(path) = vantage_tests::reference_data("tsplib") else { return };`.
pub fn reference_data(relative: &str) -> Option<PathBuf> {
    let test = std::thread::current().name().unwrap_or("a test").to_string();
    present_or_skip(&reference_data_dir().join(relative), &test, under_ci())
}

/// Whether the tests run under CI: `CI` is `true` (or `1`), as CI services set it.
pub fn under_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v.eq_ignore_ascii_case("true") || v == "1")
}

/// `Some(path)` if it exists; else a panic under CI, or a printed skip and `None`.
fn present_or_skip(path: &Path, test: &str, ci: bool) -> Option<PathBuf> {
    if path.exists() {
        return Some(path.to_path_buf());
    }
    if ci {
        panic!(
            "{test} needs the reference data {}, which is absent; under CI (CI=true) it must not pass \
             without it",
            path.display()
        );
    }
    // Straight to the standard error, past the test harness's capture, so that the skip shows.
    let _ = writeln!(
        std::io::stderr().lock(),
        "skipped {test}: the reference data {} is absent (it lives in ../shared/data beside the repository)",
        path.display()
    );
    None
}

/// The pids of the processes whose command line mentions `needle` (from Linux's `/proc`), for
/// the end-to-end tests that find, kill or wait for a run's processes.
pub fn pids_with(needle: &str) -> Vec<u32> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").expect("/proc is readable").flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        if let Ok(cmdline) = std::fs::read(entry.path().join("cmdline"))
            && String::from_utf8_lossy(&cmdline).contains(needle)
        {
            pids.push(pid);
        }
    }
    pids
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn present_reference_data_is_returned_whatever_the_ci_flag() {
        let here = Path::new(env!("CARGO_MANIFEST_DIR"));
        assert_eq!(present_or_skip(here, "t", false).as_deref(), Some(here));
        assert_eq!(present_or_skip(here, "t", true).as_deref(), Some(here));
    }

    #[test]
    fn absent_reference_data_skips_outside_ci() {
        assert_eq!(present_or_skip(Path::new("/no/such/reference/data"), "t", false), None);
    }

    #[test]
    #[should_panic(expected = "t needs the reference data /no/such/reference/data, which is absent")]
    fn absent_reference_data_fails_under_ci() {
        present_or_skip(Path::new("/no/such/reference/data"), "t", true);
    }

    #[test]
    fn the_reference_data_folder_is_beside_the_repository() {
        let repository = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the repository");
        let dir = reference_data_dir();
        assert_eq!(dir.parent().and_then(Path::parent), repository.parent());
        assert!(dir.ends_with("shared/data"), "{}", dir.display());
    }
}
