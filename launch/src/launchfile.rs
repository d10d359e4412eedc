//! Launch files: which processes a pipeline runs, with which commands and configuration.
//!
//! ```toml
//! # launch/drive.toml
//! description = "simulator, sensors and a waypoint driver"
//!
//! [[process]]
//! name = "sim"              # the process named "sim" owns the clock (stage id 0)
//! command = ["sim"]         # a program next to `vantage`, on PATH, or a path with a '/'
//! [process.config]          # written to OUT/config/sim.toml and passed as --config
//! tick_hz = 20
//!
//! [[process]]
//! name = "lrf"
//! command = ["lrf"]
//!
//! [robot.camera]            # the robot description (optional), shared by every process
//! range_max_m = 4.5         # written to OUT/config/robot.toml and passed as --robot
//! ```
//!
//! Before any process starts, [`LaunchFile::check_configs`] validates the robot description and
//! every built-in process's configuration (a built-in name running its built-in command) with
//! that process's own configuration type, so that a bad `--set` fails at once and names its key.
//! A swapped command validates its configuration itself when it starts.

use anyhow::{Context, bail};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use vantage_robot::RobotDescription;

/// The built-in pipelines, by name.
const BUILTIN: &[(&str, &str)] = &[
    ("drive", include_str!("../drive.toml")),
    ("slam", include_str!("../slam.toml")),
    ("semantic", include_str!("../semantic.toml")),
    ("mission", include_str!("../mission.toml")),
];

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    #[serde(default)]
    pub description: String,
    #[serde(rename = "process")]
    pub processes: Vec<ProcessSpec>,
    /// The robot description's keys (`vantage_robot::RobotDescription`); defaults apply to what
    /// it leaves out.
    #[serde(default)]
    pub robot: toml::Table,
    /// Where it came from, for messages.
    #[serde(skip)]
    pub origin: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSpec {
    pub name: String,
    pub command: Vec<String>,
    /// The process's configuration; its keys are the process's own.
    #[serde(default)]
    pub config: toml::Table,
}

/// The stage name that owns the clock.
pub const CLOCK_OWNER: &str = "sim";

impl LaunchFile {
    /// The names of the built-in pipelines.
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTIN.iter().map(|(n, _)| *n).collect()
    }

    /// A built-in pipeline name (`drive`) or a path to a launch file.
    pub fn load(name_or_path: &str) -> anyhow::Result<LaunchFile> {
        if let Some((name, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return Self::parse(text, &format!("built-in pipeline {name}"));
        }
        let path = Path::new(name_or_path);
        let text = std::fs::read_to_string(path).with_context(|| {
            let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
            format!("cannot read launch file {name_or_path} (built-in pipelines: {})", names.join(", "))
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> anyhow::Result<LaunchFile> {
        let mut file: LaunchFile = toml::from_str(text).map_err(|e| {
            let at = e.span().map(|s| line_col(text, s.start)).map(|(l, c)| format!(":{l}:{c}")).unwrap_or_default();
            anyhow::anyhow!("{origin}{at}: {}", e.message())
        })?;
        file.origin = origin.to_string();
        file.validate()?;
        Ok(file)
    }

    fn validate(&self) -> anyhow::Result<()> {
        let origin = &self.origin;
        if self.processes.is_empty() {
            bail!("{origin}: no [[process]] entries");
        }
        if !self.processes.iter().any(|p| p.name == CLOCK_OWNER) {
            bail!("{origin}: no process named \"{CLOCK_OWNER}\": the simulator owns the clock and must be launched");
        }
        for (i, p) in self.processes.iter().enumerate() {
            if p.name.is_empty() || !p.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
                bail!(
                    "{origin}: process {}: name {:?} must be non-empty ASCII letters, digits, '_' or '-'",
                    i + 1,
                    p.name
                );
            }
            if p.command.is_empty() {
                bail!("{origin}: process {:?}: command is empty", p.name);
            }
            if self.processes[..i].iter().any(|q| q.name == p.name) {
                bail!("{origin}: process name {:?} appears twice", p.name);
            }
        }
        if self.processes.len() >= vantage_msg::LAUNCHER_STAGE_ID as usize {
            bail!("{origin}: at most {} processes", vantage_msg::LAUNCHER_STAGE_ID - 1);
        }
        Ok(())
    }

    /// Replaces the command of one process (`--swap NAME=COMMAND`).
    pub fn swap(&mut self, spec: &str) -> anyhow::Result<()> {
        let Some((name, command)) = spec.split_once('=') else {
            bail!("--swap {spec:?}: expected NAME=COMMAND, e.g. --swap lrf=\"./my_lrf --fast\"");
        };
        let words: Vec<String> = command.split_whitespace().map(str::to_string).collect();
        if words.is_empty() {
            bail!("--swap {spec:?}: the command is empty");
        }
        let names: Vec<String> = self.processes.iter().map(|p| p.name.clone()).collect();
        let Some(process) = self.processes.iter_mut().find(|p| p.name == name) else {
            bail!("--swap {spec:?}: no process named {name:?} in {} (it has: {})", self.origin, names.join(", "));
        };
        process.command = words;
        Ok(())
    }

    /// Applies a `--set PROCESS.KEY=VALUE` override: VALUE is read as a TOML value (`25.0`,
    /// `true`, `"text"`, `[1, 2]`), or taken as a string when it is not one.
    pub fn set_from_arg(&mut self, arg: &str) -> anyhow::Result<()> {
        let (path, value) =
            arg.split_once('=').ok_or_else(|| anyhow::anyhow!("--set {arg:?}: expected PROCESS.KEY=VALUE"))?;
        let (process, key) = path
            .trim()
            .split_once('.')
            .filter(|(p, k)| !p.is_empty() && !k.is_empty())
            .ok_or_else(|| anyhow::anyhow!("--set {arg:?}: expected PROCESS.KEY before '='"))?;
        let value = value.trim();
        let parsed = format!("v = {value}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        self.set_config(process, key, parsed).map_err(|e| anyhow::anyhow!("--set {arg:?}: {e}"))
    }

    /// Sets one key of one process's configuration (`--strategy` sets the planner's), or of
    /// the robot description when `process` is `robot`. A dotted key (`paths.snap_radius_m`,
    /// `camera.range_max_m`) sets a key of a nested table.
    pub fn set_config(&mut self, process: &str, key: &str, value: toml::Value) -> anyhow::Result<()> {
        let origin = self.origin.clone();
        if process == ROBOT_TABLE {
            return insert_dotted(&mut self.robot, key, value).map_err(|e| anyhow::anyhow!("robot.{key}: {e}"));
        }
        let Some(p) = self.processes.iter_mut().find(|p| p.name == process) else {
            bail!("{origin} has no process named {process:?} to set {key} on");
        };
        insert_dotted(&mut p.config, key, value).map_err(|e| anyhow::anyhow!("{process}.{key}: {e}"))
    }

    /// The run's robot description: the `[robot]` table over the defaults, validated.
    pub fn robot(&self) -> anyhow::Result<RobotDescription> {
        let robot = RobotDescription::deserialize(toml::Value::Table(self.robot.clone()))
            .map_err(|e| anyhow::anyhow!("{}: {}", self.origin, keyed(ROBOT_TABLE, &e)))?;
        robot.validate().map_err(|e| anyhow::anyhow!("{}: {e}", self.origin))?;
        Ok(robot)
    }

    /// Validates the robot description and the configuration of every built-in process that
    /// runs its built-in command, as that process will when it starts; returns the description.
    /// Keys that moved into the robot description are named with their new place.
    pub fn check_configs(&self) -> anyhow::Result<RobotDescription> {
        let robot = self.robot()?;
        for p in &self.processes {
            if p.command.len() != 1 || p.command[0] != p.name {
                continue;
            }
            let origin = &self.origin;
            for (key, value) in &p.config {
                let nested = value.as_table().into_iter().flatten().map(|(k, _)| format!("{key}.{k}"));
                for key in std::iter::once(key.clone()).chain(nested) {
                    if let Some(new) = vantage_robot::moved_key(&p.name, &key) {
                        bail!(
                            "{origin}: {}.{key} moved to the robot description: set {new} instead \
                             ([robot] table or --set {new}=VALUE)",
                            p.name
                        );
                    }
                }
            }
            check_process_config(&p.name, &p.config, &robot).map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
        }
        Ok(robot)
    }

    /// The stage id of each process: the simulator is 0, the others count from 1 in file order.
    pub fn stage_ids(&self) -> Vec<u32> {
        let mut next = 1;
        self.processes
            .iter()
            .map(|p| {
                if p.name == CLOCK_OWNER {
                    0
                } else {
                    next += 1;
                    next - 1
                }
            })
            .collect()
    }
}

/// The name `--set` and launch files use for the robot description's table.
pub const ROBOT_TABLE: &str = "robot";

/// Inserts `value` at a dotted key, creating the tables on the way.
fn insert_dotted(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let mut parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err("a key part is empty".into());
    }
    let last = parts.pop().unwrap_or_default();
    let mut at = table;
    for part in parts {
        let entry = at.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        at = entry.as_table_mut().ok_or_else(|| format!("{part} is not a table"))?;
    }
    at.insert(last.to_string(), value);
    Ok(())
}

/// Deserialises a configuration table as `T`, naming the process on error.
fn parse<T: serde::de::DeserializeOwned>(name: &str, table: &toml::Table) -> anyhow::Result<T> {
    T::deserialize(toml::Value::Table(table.clone())).map_err(|e| anyhow::anyhow!("{}", keyed(name, &e)))
}

/// A deserialisation error of table `table` as `table.KEY: what`, the key as `--set` writes it
/// (`planner.paths.snap_radius_m`), or `table: what` when it is about the table as a whole.
fn keyed(table: &str, e: &toml::de::Error) -> String {
    // The key path is only in the error's text, as a last line "in `a.b`".
    let text = e.to_string();
    let key = text.trim_end().lines().last().and_then(|l| l.strip_prefix("in `")).and_then(|l| l.strip_suffix('`'));
    match key {
        Some(key) => format!("{table}.{key}: {}", e.message().trim_end()),
        None => format!("{table}: {}", e.message().trim_end()),
    }
}

/// Validates one built-in process's configuration with its library's type, filled from the
/// robot description as its `node.rs` fills it. Names other than the built-in ones pass.
fn check_process_config(name: &str, table: &toml::Table, robot: &RobotDescription) -> anyhow::Result<()> {
    let within = |e: vantage_robot::ConfigError| anyhow::anyhow!("{}", e.within(name));
    match name {
        "sim" => {
            let mut c: vantage_sim::SimConfig = parse(name, table)?;
            c.apply_robot(robot);
            c.validate().map_err(within)
        }
        "lrf" => {
            let mut c: vantage_lrf::LrfConfig = parse(name, table)?;
            c.apply_robot(robot);
            c.validate().map_err(|e| anyhow::anyhow!("{}", e.within("robot.lrf")))?;
            if c.n_beams > vantage_msg::MAX_BEAMS {
                bail!(
                    "robot.lrf.n_beams = {}: must be at most the message's capacity {}",
                    c.n_beams,
                    vantage_msg::MAX_BEAMS
                );
            }
            Ok(())
        }
        "rgbd" => {
            let mut c: vantage_rgbd::RgbdConfig = parse(name, table)?;
            c.apply_robot(robot);
            c.validate().map_err(within)?;
            // Saturating: 2^32 x 2^32 must not wrap around to 0 pixels.
            if c.width.saturating_mul(c.height) > vantage_msg::MAX_PIXELS {
                bail!(
                    "robot.camera: width x height = {}x{} must be at most the message's {} pixels",
                    c.width,
                    c.height,
                    vantage_msg::MAX_PIXELS
                );
            }
            Ok(())
        }
        "driver" => parse::<vantage_driver::DriverConfig>(name, table)?.validate().map_err(within),
        "slam" => Ok(parse::<vantage_slam::SlamConfig>(name, table)?.validate()?),
        "detector" => Ok(parse::<vantage_detector::DetectorConfig>(name, table)?.validate()?),
        "viewpoints" => {
            let mut c: vantage_viewpoints::ViewpointConfig = parse(name, table)?;
            c.apply_robot(robot);
            Ok(c.validate()?)
        }
        "planner" => {
            let mut c: vantage_planner::PlannerConfig = parse(name, table)?;
            c.apply_robot(robot);
            c.validate().map_err(within)
        }
        "navigator" => {
            let mut c: vantage_navigator::NavigatorConfig = parse(name, table)?;
            c.apply_robot(robot);
            Ok(c.validate()?)
        }
        "recorder" => Ok(parse::<vantage_recorder::RecorderConfig>(name, table)?.validate()?),
        _ => Ok(()),
    }
}

/// 1-based line and column of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rfind('\n').map_or(before.chars().count(), |i| before[i + 1..].chars().count()) + 1;
    (line, column)
}

/// Finds the program of a command: a path when it contains '/', else next to the running
/// executable (where cargo puts the workspace's binaries), else on PATH.
pub fn resolve_program(program: &str) -> PathBuf {
    if program.contains('/') {
        return PathBuf::from(program);
    }
    if let Ok(exe) = std::env::current_exe()
        && let Some(dir) = exe.parent()
    {
        let candidate = dir.join(program);
        if candidate.is_file() {
            return candidate;
        }
    }
    PathBuf::from(program)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_drive_pipeline_parses_with_sim_first() {
        let file = LaunchFile::load("drive").expect("drive");
        let names: Vec<&str> = file.processes.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["sim", "lrf", "rgbd", "driver"]);
        assert_eq!(file.stage_ids(), [0, 1, 2, 3]);
    }

    #[test]
    fn set_overrides_take_toml_values_and_name_what_is_wrong() {
        let mut file = LaunchFile::load("mission").expect("mission");
        file.set_from_arg("viewpoints.free_area_growth_m2=50.0").expect("a float");
        file.set_from_arg("planner.strategy=seq").expect("a bare word is a string");
        file.set_from_arg("navigator.unknown_is_passable = true").expect("a bool");
        let config = |name: &str| &file.processes.iter().find(|p| p.name == name).expect("process").config;
        assert_eq!(config("viewpoints")["free_area_growth_m2"], toml::Value::Float(50.0));
        assert_eq!(config("planner")["strategy"], toml::Value::String("seq".into()));
        assert_eq!(config("navigator")["unknown_is_passable"], toml::Value::Boolean(true));
        let err = |arg: &str| file.clone().set_from_arg(arg).expect_err(arg).to_string();
        assert!(err("viewpoints").contains("expected PROCESS.KEY=VALUE"));
        assert!(err(".x=1").contains("expected PROCESS.KEY before '='"));
        assert!(err("mapper.x=1").contains("no process named \"mapper\""));
        let mut nested = LaunchFile::load("mission").expect("mission");
        nested.set_from_arg("planner.paths.snap_radius_m=0.4").expect("a nested key");
        let planner = nested.processes.iter().find(|p| p.name == "planner").expect("planner");
        assert_eq!(planner.config["paths"]["snap_radius_m"], toml::Value::Float(0.4));
    }

    #[test]
    fn unknown_key_is_reported_with_position() {
        let err = LaunchFile::parse("[[process]]\nname = \"sim\"\ncommand = [\"sim\"]\ncolour = 1\n", "x.toml")
            .expect_err("unknown key");
        let msg = err.to_string();
        assert!(msg.starts_with("x.toml:4:1: unknown field `colour`"), "{msg}");
    }

    #[test]
    fn missing_clock_owner_and_duplicate_names_are_rejected() {
        let err =
            LaunchFile::parse("[[process]]\nname = \"lrf\"\ncommand = [\"lrf\"]\n", "y.toml").expect_err("no sim");
        assert!(err.to_string().contains("no process named \"sim\""), "{err}");
        let twice =
            "[[process]]\nname = \"sim\"\ncommand = [\"sim\"]\n[[process]]\nname = \"sim\"\ncommand = [\"sim\"]\n";
        assert!(LaunchFile::parse(twice, "z.toml").is_err());
    }

    #[test]
    fn swap_replaces_one_command_and_names_unknown_processes() {
        let mut file = LaunchFile::load("drive").expect("drive");
        file.swap("lrf=./my_lrf --fast").expect("swap");
        assert_eq!(file.processes[1].command, ["./my_lrf", "--fast"]);
        let err = file.swap("slam=x").expect_err("no slam");
        assert!(err.to_string().contains("no process named \"slam\""), "{err}");
        assert!(file.swap("lrf").is_err());
    }

    #[test]
    fn robot_overrides_reach_the_description_and_bad_values_name_their_key() {
        let mut file = LaunchFile::load("mission").expect("mission");
        assert_eq!(file.check_configs().expect("the built-in mission is valid"), RobotDescription::default());
        file.set_from_arg("robot.camera.range_max_m=6").expect("a nested robot key");
        assert_eq!(file.robot().expect("valid").camera.range_max_m, 6.0);
        let err = |arg: &str| {
            let mut f = LaunchFile::load("mission").expect("mission");
            f.set_from_arg(arg).expect(arg);
            f.check_configs().expect_err(arg).to_string()
        };
        for (arg, expected) in [
            ("robot.lrf.n_beams=0", "robot.lrf.n_beams = 0"),
            ("robot.camera.range_min_m=5", "robot.camera.range_max_m = 4.5"),
            ("robot.camera.colour=1", "unknown field `colour`"),
            ("lrf.n_beams=0", "lrf.n_beams moved to the robot description: set robot.lrf.n_beams"),
            ("rgbd.width=0", "rgbd.width moved to the robot description: set robot.camera.width"),
            ("navigator.inflation_margin_m=0.2", "set robot.body.clearance_margin_m"),
            ("planner.paths.robot_radius_m=0.3", "set robot.body.radius_m"),
            ("sim.tick_hz=0", "sim.tick_hz = 0"),
            ("rgbd.render_threads=0", "rgbd.render_threads = 0"),
            ("planner.time_limit_s=-1", "planner.time_limit_s = -1"),
            ("planner.paths.snap_radius_m=-1", "planner.paths.snap_radius_m = -1"),
            ("navigator.max_linear_mps=-1", "navigator.max_linear_mps = -1"),
            ("viewpoints.free_area_growth_m2=0", "free_area_growth_m2"),
            ("slam.resolution_m=0", "slam.resolution_m"),
            ("detector.th_o=2", "detector.th_o"),
            ("lrf.colour=1", "unknown field `colour`"),
        ] {
            let e = err(arg);
            assert!(e.contains(expected), "--set {arg}: {e} (expected {expected})");
        }
    }

    /// Found by the fuzz tests (`tests/tests/fuzz.rs`): a value of the wrong type named its key
    /// without the process (`in \`paths.snap_radius_m\``). Found by review: a camera of
    /// 2^32 x 2^32 pixels wrapped around to 0 pixels and passed the message's limit.
    #[test]
    fn bad_values_name_their_key_as_set_writes_it_and_huge_cameras_are_refused() {
        let err = |arg: &str| {
            let mut f = LaunchFile::load("mission").expect("mission");
            f.set_from_arg(arg).expect(arg);
            f.check_configs().expect_err(arg).to_string()
        };
        let e = err("planner.paths.snap_radius_m=1e309");
        assert!(e.contains("planner.paths.snap_radius_m: invalid type: string \"1e309\", expected f64"), "{e}");
        let e = err("robot.camera.width=x");
        assert!(e.contains("robot.camera.width: invalid type: string \"x\""), "{e}");
        let mut f = LaunchFile::load("mission").expect("mission");
        f.set_from_arg("robot.camera.width=4294967296").expect("width");
        f.set_from_arg("robot.camera.height=4294967296").expect("height");
        let e = f.check_configs().expect_err("2^64 pixels").to_string();
        assert!(e.contains("robot.camera: width x height = 4294967296x4294967296 must be at most"), "{e}");
    }

    #[test]
    fn a_swapped_command_validates_its_own_configuration() {
        let mut file = LaunchFile::load("drive").expect("drive");
        file.swap("lrf=./my_lrf").expect("swap");
        file.set_from_arg("lrf.n_beams=0").expect("set");
        file.check_configs().expect("the launcher does not know what ./my_lrf accepts");
    }
}
