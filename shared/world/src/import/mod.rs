//! Importers: real floor plans as environment files.
//!
//! Two sources become a [`Plan`], the walls and the extent in the environment's frame (x east, y
//! north, the origin at the lower-left corner):
//! - a HouseExpo plan ([`houseexpo_plan`]): JSON whose `verts` are the boundary of the free space
//!   in metres, interior walls being thin slits in it. Each edge of the (slightly simplified)
//!   polygon becomes a straight wall lying just outside it.
//! - a ROS `map_server` map ([`rosmap_plan`]): occupied and unknown pixels (unknown is outside
//!   the building) are blocked, and the blocked pixels are covered by few axis-aligned
//!   rectangles, written as `rect` walls.
//!
//! [`import`] then puts the robot at the point farthest from the walls in the largest region
//! where the robot fits with the robot description's clearance, optionally furnishes it
//! ([`FurnishConfig`], seeded and deterministic), writes the environment file's text and parses
//! it back with the format's validator, so that what it returns is what `vantage check-env`
//! accepts. The same input, configuration and seed give the same bytes.
//!
//! "Reachable" everywhere here is the navigator's: on a raster of [`ImportConfig::raster_resolution_m`]
//! (SLAM's cells), a robot centre fits at a cell centre farther than the clearance (radius plus
//! margin, and [`ImportConfig::reach_margin_m`]) from every obstacle of the floor (walls,
//! furniture, floor objects), and the cells where it fits are 8-connected without cutting a
//! blocked corner.
//!
//! [`BENCHMARKS`] are the named environments imported from the reference data, which
//! `Environment::builtin` knows next to A-D.

mod furnish;
mod houseexpo;
mod reach;
mod rects;
mod rosmap;
mod write;

#[cfg(test)]
mod tests;

use std::path::Path;

use vantage_grid::mapfile;
use vantage_robot::RobotDescription;

pub use furnish::{FurnishConfig, ObjectClass, object_catalog};
pub use houseexpo::{HouseExpoConfig, houseexpo_plan};
pub use rects::{CellRect, cover_with_rectangles};
pub use rosmap::rosmap_plan;

use crate::{EnvError, Environment};

/// A floor plan before the robot and the furniture: walls in the environment's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Sentences about the source, written as comments at the top of the file.
    pub source: Vec<String>,
    pub width_m: f64,
    pub height_m: f64,
    pub walls: Vec<PlanWall>,
    /// The building's floor, when the walls leave open floor around it (a polygon, counter-
    /// clockwise): reachability and the free area count only what lies inside.
    pub interior: Option<Vec<[f64; 2]>>,
}

impl Plan {
    fn rounded(mut self) -> Plan {
        let r = |x: f64| (x * 1e6).round() / 1e6 + 0.0;
        let rp = |p: [f64; 2]| [r(p[0]), r(p[1])];
        self.width_m = r(self.width_m);
        if let Some(poly) = &mut self.interior {
            for p in poly.iter_mut() {
                *p = rp(*p);
            }
        }
        self.height_m = r(self.height_m);
        for w in &mut self.walls {
            *w = match *w {
                PlanWall::Segment { a, b, thickness_m } => {
                    PlanWall::Segment { a: rp(a), b: rp(b), thickness_m: r(thickness_m) }
                }
                PlanWall::Rect { min, max } => PlanWall::Rect { min: rp(min), max: rp(max) },
            };
        }
        self
    }
}

/// A wall of a plan, as the file format writes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlanWall {
    /// A straight wall from `a` to `b` (half-thickness caps at both ends).
    Segment { a: [f64; 2], b: [f64; 2], thickness_m: f64 },
    /// An axis-aligned box.
    Rect { min: [f64; 2], max: [f64; 2] },
}

/// What the pipeline can hold today; an imported plan beyond it is an error that says so.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    /// The longest side of a map, metres.
    pub max_side_m: f64,
    /// Where `max_side_m` comes from, for the message (e.g. `slam.max_size_m`).
    pub max_side_source: String,
    /// The most objects.
    pub max_objects: usize,
    /// Where `max_objects` comes from.
    pub max_objects_source: String,
}

impl Default for Limits {
    /// No limits.
    fn default() -> Self {
        Limits {
            max_side_m: f64::INFINITY,
            max_side_source: String::new(),
            max_objects: usize::MAX,
            max_objects_source: String::new(),
        }
    }
}

/// How a plan is imported.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportConfig {
    /// The environment's `name`.
    pub name: String,
    /// Multiplies every length of the plan (walls, doors, rooms), not the furniture's.
    pub scale: f64,
    /// The robot whose clearance decides what is reachable.
    pub robot: RobotDescription,
    /// The cells of the floor raster on which reachability is decided, metres (SLAM's).
    pub raster_resolution_m: f64,
    /// Added to the body's radius and to the clearance where the importer decides what is
    /// reachable, metres. The importer measures exact distances from cell centres to the
    /// footprints; the navigator plans on SLAM's map, where the cell holding a wall's surface
    /// may have its centre half a cell in front of it. Half a cell (0.025 m) keeps what the
    /// importer calls reachable reachable on any such map.
    pub reach_margin_m: f64,
    pub wall_height_m: f64,
    pub houseexpo: HouseExpoConfig,
    /// Furniture and objects; `None` imports the bare plan.
    pub furnish: Option<FurnishConfig>,
    pub limits: Limits,
}

impl Default for ImportConfig {
    fn default() -> Self {
        ImportConfig {
            name: "imported".into(),
            scale: 1.0,
            robot: RobotDescription::DEFAULT,
            raster_resolution_m: 0.05,
            reach_margin_m: 0.025,
            wall_height_m: crate::DEFAULT_WALL_HEIGHT_M,
            houseexpo: HouseExpoConfig::default(),
            furnish: None,
            limits: Limits::default(),
        }
    }
}

impl ImportConfig {
    /// Checks every value; the message names the option.
    pub fn validate(&self) -> Result<(), ImportError> {
        let bad = |message: String| Err(ImportError::Config(message));
        if self.name.trim().is_empty() || self.name.contains(['"', '\\', '\n']) {
            return bad(format!("name: {:?} must be non-empty, without quotes, backslashes or newlines", self.name));
        }
        if !(self.scale.is_finite() && self.scale > 0.0) {
            return bad(format!("scale: must be positive, got {}", self.scale));
        }
        if !(self.raster_resolution_m.is_finite() && self.raster_resolution_m > 0.0) {
            return bad(format!("raster_resolution_m: must be positive, got {}", self.raster_resolution_m));
        }
        if !(self.reach_margin_m.is_finite() && self.reach_margin_m >= 0.0) {
            return bad(format!("reach_margin_m: must be zero or positive, got {}", self.reach_margin_m));
        }
        if !(self.wall_height_m.is_finite() && self.wall_height_m > 0.0) {
            return bad(format!("wall_height_m: must be positive, got {}", self.wall_height_m));
        }
        self.robot.validate().map_err(|e| ImportError::Config(e.to_string()))?;
        self.houseexpo.validate()?;
        if let Some(f) = &self.furnish {
            f.validate()?;
        }
        Ok(())
    }
}

/// What went wrong, naming the file and the line or field where there is one.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The input file is malformed: `file` names it, `message` the line or field.
    #[error("{file}: {message}")]
    Input { file: String, message: String },
    /// A file cannot be read (the message is the system's, once: not also as a source).
    #[error("{file}: {error}")]
    Io { file: String, error: std::io::Error },
    /// A bad option.
    #[error("{0}")]
    Config(String),
    /// The plan cannot be imported as asked (no room for the robot, beyond a capacity).
    #[error("{0}")]
    Plan(String),
    /// The written file fails the format's check: a bug of the importer.
    #[error("the imported environment fails its own check (an importer bug): {0}")]
    Invalid(EnvError),
}

impl From<mapfile::MapFormatError> for ImportError {
    fn from(e: mapfile::MapFormatError) -> ImportError {
        match e {
            mapfile::MapFormatError::Yaml { file, line, message } => {
                ImportError::Input { file: format!("{file}:{line}"), message }
            }
            mapfile::MapFormatError::Image { file, message } => ImportError::Input { file, message },
        }
    }
}

/// An imported environment: the file's text, what it parses to, and figures about it.
#[derive(Debug, Clone)]
pub struct Imported {
    pub text: String,
    pub env: Environment,
    pub stats: ImportStats,
}

/// Figures about an import, for the command's summary and the tests.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ImportStats {
    pub n_walls: usize,
    /// The building's floor: what the robot's body covers wherever it fits (not the slivers
    /// between walls), square metres, before furnishing.
    pub floor_m2: f64,
    /// The regions where the robot fits with its clearance (with at least
    /// [`FurnishConfig::pocket_m2`] of centres), largest first: the floor the body covers from
    /// each, square metres, before furnishing. A room behind a door too narrow for the
    /// clearance is a region of its own.
    pub regions_m2: Vec<f64>,
    /// The same with the body's bare radius: the regions if passages needed no margin.
    pub regions_at_radius_m2: Vec<f64>,
    /// The clearance the regions were computed with, metres: the robot description's and
    /// [`ImportConfig::reach_margin_m`].
    pub clearance_m: f64,
    /// The floor the body covers from the start's region, after furnishing, square metres.
    pub reachable_m2: f64,
    pub n_furniture: usize,
    /// Furniture at least [`FurnishConfig::tall_height_m`]'s lower end high.
    pub n_tall_furniture: usize,
    pub n_objects: usize,
    pub n_objects_on_furniture: usize,
    pub n_objects_on_tall_furniture: usize,
}

/// Reads a HouseExpo JSON file and imports it.
pub fn import_houseexpo_file(path: &Path, cfg: &ImportConfig) -> Result<Imported, ImportError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|error| ImportError::Io { file: file.clone(), error })?;
    let plan = houseexpo_plan(&text, &file_name(path), cfg)?;
    import(plan, cfg)
}

/// Reads a ROS `map_server` map (the YAML and the image its `image` field names) and imports it.
pub fn import_rosmap_file(path: &Path, cfg: &ImportConfig) -> Result<Imported, ImportError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|error| ImportError::Io { file: file.clone(), error })?;
    let yaml = mapfile::parse_map_yaml(&text, &file)?;
    let image_path = path.parent().unwrap_or(Path::new("")).join(&yaml.image);
    let bytes = std::fs::read(&image_path).map_err(|e| ImportError::Input {
        file: file.clone(),
        message: format!("field `image`: cannot read {}: {e}", image_path.display()),
    })?;
    let pgm = mapfile::parse_pgm(&bytes, &image_path.display().to_string())?;
    let grid = mapfile::decode_map(&yaml, &pgm);
    let described = format!(
        "{}, a ROS map_server map ({} x {} px at {} m/px, image {})",
        file_name(path),
        pgm.width,
        pgm.height,
        yaml.resolution,
        yaml.image
    );
    let plan = rosmap_plan(&grid, &described, cfg)?;
    import(plan, cfg)
}

/// The file's name without its folder: what the generated file says it came from (no paths of
/// the machine that imported it).
fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// Places the robot, furnishes, writes and checks the environment.
pub fn import(plan: Plan, cfg: &ImportConfig) -> Result<Imported, ImportError> {
    cfg.validate()?;
    // What the file says, to the micrometre, is what the furniture is placed against.
    let plan = plan.rounded();
    let side = plan.width_m.max(plan.height_m);
    if side > cfg.limits.max_side_m {
        return Err(ImportError::Plan(format!(
            "the plan is {:.1} m x {:.1} m at scale {}: beyond the {} m a side the pipeline holds today ({}); \
             import it at a smaller --scale or raise that capacity",
            plan.width_m, plan.height_m, cfg.scale, cfg.limits.max_side_m, cfg.limits.max_side_source
        )));
    }
    let furnished = furnish::furnish(&plan, cfg)?;
    if furnished.objects.len() > cfg.limits.max_objects {
        return Err(ImportError::Plan(format!(
            "{} objects: more than the {} the pipeline holds today ({}); lower the object density",
            furnished.objects.len(),
            cfg.limits.max_objects,
            cfg.limits.max_objects_source
        )));
    }
    let text = write::environment_toml(&plan, &furnished, cfg);
    let env = Environment::from_toml_str(&text, "the imported environment").map_err(ImportError::Invalid)?;
    Ok(Imported { text, env, stats: furnished.stats })
}

/// Where a named environment comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceKind {
    HouseExpo,
    RosMap,
}

/// A named environment imported from the reference data: the recipe that regenerates its file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Benchmark {
    /// The name `--env` takes, and the file `envs/<name>.toml`.
    pub name: &'static str,
    /// The environment's `name` in the file: what `vantage envs` shows.
    pub title: &'static str,
    /// The input, relative to the reference data folder (`../shared/data`).
    pub input: &'static str,
    pub kind: SourceKind,
    pub scale: f64,
    /// The furnishing seed.
    pub seed: u64,
}

/// The named environments imported from the reference data, at true size.
pub const BENCHMARKS: [Benchmark; 3] = [
    Benchmark {
        name: "houseexpo-0000",
        title: "houseexpo-0000: HouseExpo plan 0000, a flat of four rooms, true size",
        input: "houseexpo/house_expo_room_0000.json",
        kind: SourceKind::HouseExpo,
        scale: 1.0,
        seed: 1,
    },
    Benchmark {
        name: "kth-52",
        title: "kth-52: KTH office floor 50052752, true size",
        input: "rosmaps/kth-50052752.yaml",
        kind: SourceKind::RosMap,
        scale: 1.0,
        seed: 1,
    },
    Benchmark {
        name: "kth-53",
        title: "kth-53: KTH office floor 50052753, true size",
        input: "rosmaps/kth-50052753.yaml",
        kind: SourceKind::RosMap,
        scale: 1.0,
        seed: 1,
    },
];

impl Benchmark {
    /// The import configuration of this environment with `robot`.
    pub fn config(&self, robot: RobotDescription) -> ImportConfig {
        ImportConfig {
            name: self.title.to_string(),
            scale: self.scale,
            robot,
            furnish: Some(FurnishConfig { seed: self.seed, ..FurnishConfig::default() }),
            ..ImportConfig::default()
        }
    }

    /// Imports it from the reference data folder `data_dir`.
    pub fn import(&self, data_dir: &Path, robot: RobotDescription) -> Result<Imported, ImportError> {
        let path = data_dir.join(self.input);
        let cfg = self.config(robot);
        match self.kind {
            SourceKind::HouseExpo => import_houseexpo_file(&path, &cfg),
            SourceKind::RosMap => import_rosmap_file(&path, &cfg),
        }
    }
}
