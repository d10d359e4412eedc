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
//! ```

use anyhow::{Context, bail};
use serde::Deserialize;
use std::path::{Path, PathBuf};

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
        self.set_config(process, key, parsed)
    }

    /// Sets one key of one process's configuration (`--strategy` sets the planner's).
    pub fn set_config(&mut self, process: &str, key: &str, value: toml::Value) -> anyhow::Result<()> {
        let origin = self.origin.clone();
        let Some(p) = self.processes.iter_mut().find(|p| p.name == process) else {
            bail!("{origin} has no process named {process:?} to set {key} on");
        };
        p.config.insert(key.to_string(), value);
        Ok(())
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
}
