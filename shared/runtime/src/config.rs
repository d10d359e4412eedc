//! The arguments every stage process takes, and loading a stage's TOML configuration.

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};
use vantage_robot::RobotDescription;

/// Arguments common to every stage process. The launcher passes them as flags; each has an
/// environment-variable fallback so that a swapped-in process can read them either way.
#[derive(Debug, Clone, clap::Args)]
pub struct StageArgs {
    /// The run's iceoryx2 prefix: every service of the run carries it.
    #[arg(long, env = "VANTAGE_RUN_PREFIX", default_value = "vantage_")]
    pub run_prefix: String,
    /// The stage's id, its index in the launch file (0 is the simulator).
    #[arg(long, env = "VANTAGE_STAGE_ID", default_value_t = 1)]
    pub stage_id: u32,
    /// The stage's name in the launch file.
    #[arg(long, env = "VANTAGE_STAGE_NAME", default_value = "stage")]
    pub stage_name: String,
    /// The run's seed; each stage derives its own random streams from it.
    #[arg(long, env = "VANTAGE_SEED", default_value_t = 1)]
    pub seed: u64,
    /// A built-in environment name (A-D) or an environment file.
    #[arg(long, env = "VANTAGE_ENV", default_value = "A")]
    pub env: String,
    /// The stage's configuration file (TOML); defaults apply to what it leaves out.
    #[arg(long, env = "VANTAGE_CONFIG")]
    pub config: Option<PathBuf>,
    /// The robot description (TOML, `vantage_robot::RobotDescription`) every process of the run
    /// shares; defaults apply to what it leaves out, and without it the default robot.
    #[arg(long, env = "VANTAGE_ROBOT")]
    pub robot: Option<PathBuf>,
    /// The run's output folder, where a stage may write its own artefacts (a 3D map, say) at
    /// the end of the run. Stages never exchange data through it.
    #[arg(long, env = "VANTAGE_OUT_DIR")]
    pub out_dir: Option<PathBuf>,
    /// Seconds to wait for the first tick before giving up.
    #[arg(long, default_value_t = 60.0)]
    pub start_timeout_s: f64,
}

/// A seed for stream `stream` of the stage named `stage_name` in a run with seed `seed`: the
/// name's FNV-1a hash and the stream number mixed into the run's seed, then SplitMix64's
/// finaliser, so that nearby inputs give unrelated seeds.
pub fn stream_seed(seed: u64, stage_name: &str, stream: u64) -> u64 {
    let name =
        stage_name.bytes().fold(0xCBF2_9CE4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3));
    let mut z = seed ^ name ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl StageArgs {
    /// A seed for one random stream of this stage, distinct per stage and per stream: see
    /// [`stream_seed`]. It follows the stage's name, not its position in the launch file, so
    /// that adding, removing or reordering processes changes no other stage's draws.
    pub fn stream_seed(&self, stream: u64) -> u64 {
        stream_seed(self.seed, &self.stage_name, stream)
    }

    /// The stage's configuration: the file given with `--config`, or `T::default()`.
    pub fn load_config<T: DeserializeOwned + Default>(&self) -> anyhow::Result<T> {
        match &self.config {
            Some(path) => load_config(path),
            None => Ok(T::default()),
        }
    }

    /// The run's robot description: the file given with `--robot`, or the default robot.
    /// It is validated, so that a process never starts with a robot that cannot work.
    pub fn robot(&self) -> anyhow::Result<RobotDescription> {
        let robot = match &self.robot {
            Some(path) => load_config(path)?,
            None => RobotDescription::default(),
        };
        robot.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(robot)
    }
}

/// Reads a TOML configuration file; unknown keys are errors when `T` denies them. Errors name
/// the file and, where the problem has a place, its line and column: `FILE:LINE:COLUMN: what`.
pub fn load_config<T: DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let file = path.display();
    let bytes = std::fs::read(path).map_err(|e| anyhow::anyhow!("{file}: cannot read the configuration: {e}"))?;
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        let (line, column) = line_column(&bytes[..e.valid_up_to()]);
        anyhow::anyhow!("{file}:{line}:{column}: not UTF-8 text")
    })?;
    toml::from_str(text).map_err(|e| {
        let at = e.span().map(|s| line_column(&bytes[..s.start.min(bytes.len())]));
        let at = at.map(|(line, column)| format!(":{line}:{column}")).unwrap_or_default();
        anyhow::anyhow!("{file}{at}: {}", e.message().trim_end())
    })
}

/// The 1-based line and column (in characters) just after `before`, the text before a place.
fn line_column(before: &[u8]) -> (usize, usize) {
    let line_start = before.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
    let line = 1 + before.iter().filter(|b| **b == b'\n').count();
    (line, 1 + String::from_utf8_lossy(&before[line_start..]).chars().count())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Made uniform while fuzzing (`tests/tests/fuzz.rs`): errors gave the line only inside a
    /// multi-line quotation, and none for text that is not UTF-8.
    #[test]
    fn configuration_errors_are_file_line_column_and_what() {
        #[derive(Debug, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct C {
            a: f64,
        }
        let dir = std::env::temp_dir().join(format!("vantage-runtime-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("c.toml");
        for (text, expected) in [
            (&b"a = 1.0\nb = 2\n"[..], ":2:1: unknown field `b`, expected `a`"),
            (b"a = \"x\"\n", ":1:5: invalid type: string \"x\", expected f64"),
            (b"a = 1.0\n# \xe9t\xe9\n", ":2:3: not UTF-8 text"),
        ] {
            std::fs::write(&path, text).expect("write");
            let e = load_config::<C>(&path).expect_err(expected).to_string();
            assert_eq!(e, format!("{}{expected}", path.display()));
        }
        let e = load_config::<C>(&dir.join("none.toml")).expect_err("missing").to_string();
        assert!(e.starts_with(&format!("{}: cannot read", dir.join("none.toml").display())), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn stream_seeds_follow_the_stage_name_not_its_position() {
        assert_eq!(stream_seed(1, "slam", 3), stream_seed(1, "slam", 3));
        let all = [
            stream_seed(1, "slam", 3),
            stream_seed(1, "sim", 3),
            stream_seed(2, "slam", 3),
            stream_seed(1, "slam", 4),
            stream_seed(1, "slaM", 3),
        ];
        for (i, a) in all.iter().enumerate() {
            for b in &all[i + 1..] {
                assert_ne!(a, b);
            }
        }
        use clap::Parser;
        #[derive(Debug, clap::Parser)]
        struct Flags {
            #[command(flatten)]
            stage: StageArgs,
        }
        let at = |id: &str| Flags::parse_from(["x", "--stage-name", "slam", "--stage-id", id, "--seed", "1"]).stage;
        assert_eq!(at("3").stream_seed(3), at("7").stream_seed(3), "the position in the launch file does not count");
        assert_eq!(at("3").stream_seed(3), stream_seed(1, "slam", 3));
    }
}
