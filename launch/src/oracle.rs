//! The oracle (`vantage run --strategy oracle`): the one run in which ground truth reaches a
//! process that is not the simulator, a sensor or the evaluator. Before the processes start the
//! launcher, which rasterises the ground truth for the evaluation anyway, writes that raster as
//! a known map into the run's folder (`oracle/known_map.yaml` and `.pgm`) and points SLAM's
//! `prior_map` at it. SLAM starts from it and keeps matching and mapping as always, so the
//! viewpoint generator finds no frontier and computes V_c on the whole building at once, and the
//! planner's oracle strategy solves one tour over V_c and V_v. Nothing else is given: the
//! objects are still detected by the camera (recall is measured) and V_v still comes from those
//! detections, and the camera really has to see every surface (coverage is measured).

use crate::launchfile::LaunchFile;
use anyhow::Context;
use std::path::{Path, PathBuf};
use vantage_grid::{Grid, GridGeometry};
use vantage_world::GroundTruthGrid;

/// The planner's strategy that gets the known map.
pub const ORACLE: &str = "oracle";

/// The known map's files in the run's folder, without the extension.
pub const KNOWN_MAP_STEM: &str = "oracle/known_map";

/// The process that starts from the known map, and its key.
const SLAM_PROCESS: &str = "slam";
const PRIOR_KEY: &str = "prior_map";

/// The known map of an environment: the reachable floor free (0), walls, furniture and objects
/// at the laser's height occupied (100), everything else (outside the building, enclosed
/// pockets) unknown (-1), as a robot that had mapped every room would have it.
pub fn known_map(truth: &GroundTruthGrid) -> Grid<i8> {
    let cells = truth
        .occupied
        .iter()
        .zip(&truth.reachable)
        .map(|(&occupied, &reachable)| match (occupied, reachable) {
            (true, _) => 100,
            (false, true) => 0,
            (false, false) => -1,
        })
        .collect();
    Grid { geometry: GridGeometry::new(truth.resolution_m, truth.origin, truth.width, truth.height), cells }
}

/// True when the pipeline's planner runs the oracle strategy.
pub fn is_oracle(launch: &LaunchFile) -> bool {
    launch
        .processes
        .iter()
        .find(|p| p.name == "planner")
        .and_then(|p| p.config.get("strategy"))
        .and_then(|v| v.as_str())
        == Some(ORACLE)
}

/// For an oracle run: writes the known map into `out` and sets SLAM's `prior_map` to it;
/// returns the YAML's path. Other runs are left alone (`None`). An oracle pipeline without SLAM,
/// or whose SLAM already has a `prior_map`, is an error.
pub fn prepare(
    launch: &mut LaunchFile,
    out: &Path,
    truth: &GroundTruthGrid,
    thresholds: &vantage_slam::MapThresholds,
) -> anyhow::Result<Option<PathBuf>> {
    if !is_oracle(launch) {
        return Ok(None);
    }
    let Some(slam) = launch.processes.iter().find(|p| p.name == SLAM_PROCESS) else {
        anyhow::bail!("strategy {ORACLE}: the pipeline has no {SLAM_PROCESS} process to give the known map to");
    };
    if slam.config.contains_key(PRIOR_KEY) {
        anyhow::bail!(
            "strategy {ORACLE}: {SLAM_PROCESS}.{PRIOR_KEY} is set already; the oracle gives its own known map"
        );
    }
    let stem = out.join(KNOWN_MAP_STEM);
    if let Some(dir) = stem.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let files = vantage_slam::write_map_yaml_pgm(&known_map(truth), &stem, thresholds)
        .with_context(|| format!("cannot write the known map {}", stem.display()))?;
    let path = files.yaml.display().to_string();
    launch.set_config(SLAM_PROCESS, PRIOR_KEY, toml::Value::String(path))?;
    Ok(Some(files.yaml))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_oracle_gets_the_known_map_and_slam_reads_it_back_as_written() {
        let env = vantage_world::Environment::builtin("A").expect("A");
        let truth = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
        let out = std::env::temp_dir().join(format!("vantage-oracle-test-{}", std::process::id()));
        let thresholds = vantage_slam::MapThresholds::default();
        let mut int = LaunchFile::load("mission").expect("mission");
        assert!(prepare(&mut int, &out, &truth, &thresholds).expect("int").is_none());
        assert!(!out.exists(), "nothing is written for a strategy that explores");

        let mut oracle = LaunchFile::load("mission").expect("mission");
        oracle.set_config("planner", "strategy", toml::Value::String(ORACLE.into())).expect("set");
        let yaml = prepare(&mut oracle, &out, &truth, &thresholds).expect("oracle").expect("a known map");
        assert_eq!(yaml, out.join("oracle/known_map.yaml"));
        let slam = oracle.processes.iter().find(|p| p.name == "slam").expect("slam");
        assert_eq!(slam.config.get("prior_map").and_then(|v| v.as_str()), Some(yaml.display().to_string().as_str()));
        oracle.check_configs().expect("the oracle's configuration is valid");
        let read = vantage_slam::read_map_yaml(&yaml).expect("read back");
        assert_eq!(read, known_map(&truth));
        let free = read.cells.iter().filter(|v| **v == 0).count() as f64 * 0.05 * 0.05;
        assert!((free - truth.free_area_m2()).abs() < 1e-9);
        assert!(read.cells.contains(&100));

        // Given twice, or to a pipeline without SLAM, it is refused.
        let e = prepare(&mut oracle, &out, &truth, &thresholds).expect_err("twice");
        assert!(e.to_string().contains("slam.prior_map is set already"), "{e}");
        let mut no_slam = oracle.clone();
        no_slam.processes.retain(|p| p.name != "slam");
        let e = prepare(&mut no_slam, &out, &truth, &thresholds).expect_err("no slam");
        assert!(e.to_string().contains("no slam process"), "{e}");
        std::fs::remove_dir_all(&out).expect("clean up");
    }
}
