//! `vantage import`: the flags of the importers, turned into `vantage_world::import`'s
//! configuration; the library decides everything.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use vantage_runtime::write_atomic;
use vantage_world::FurnitureKind;
use vantage_world::import::{self, FurnishConfig, ImportConfig, Imported, Limits};

#[derive(Debug, clap::Subcommand)]
pub enum ImportCmd {
    /// A HouseExpo plan (JSON: `verts`, the free space's boundary polygon in metres).
    Houseexpo(ImportArgs),
    /// A ROS map_server map (the YAML; it names its PGM image): occupied and unknown pixels
    /// become rectangles of wall.
    Rosmap(ImportArgs),
    /// Import the named environments (houseexpo-0000, kth-52, kth-53) again from the reference
    /// data, into shared/world/envs: what to run after a change to the importer or the robot's
    /// clearance.
    Benchmarks {
        /// The reference data folder.
        #[arg(long, default_value = "../shared/data")]
        data: PathBuf,
        /// Where the files go.
        #[arg(long, default_value = "shared/world/envs")]
        out: PathBuf,
    },
}

#[derive(Debug, clap::Args)]
pub struct ImportArgs {
    pub file: PathBuf,
    /// Multiplies every length of the plan (doors, rooms), not the furniture's.
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Furnish with this seed (without it, the bare plan).
    #[arg(long, value_name = "SEED")]
    pub furnish: Option<u64>,
    /// The environment file [default: FILE's stem with .toml, in the current folder].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The environment's name [default: FILE's stem].
    #[arg(long)]
    pub name: Option<String>,
    /// Pieces of furniture per square metre of the floor the robot reaches.
    #[arg(long, default_value_t = FurnishConfig::default().furniture_per_m2)]
    pub furniture_per_m2: f64,
    /// Objects per square metre of the floor the robot reaches.
    #[arg(long, default_value_t = FurnishConfig::default().objects_per_m2)]
    pub objects_per_m2: f64,
    /// Kinds of furniture, comma-separated [default: table,desk,shelf,cabinet,sofa].
    #[arg(long, value_delimiter = ',', value_parser = FurnitureKind::ALL.map(|k| k.name()))]
    pub kinds: Vec<String>,
    /// Object classes, comma-separated COCO names [default: all the importer has sizes for].
    #[arg(long, value_delimiter = ',')]
    pub classes: Vec<String>,
    /// The share of the furniture that is tall.
    #[arg(long, default_value_t = FurnishConfig::default().tall_share)]
    pub tall_share: f64,
    /// The height range of tall furniture, `LOW,HIGH` in metres.
    #[arg(long, value_parser = crate::parse_xy, default_value = "1.4,1.8")]
    pub tall_height: [f64; 2],
    /// The share of the objects on the floor (the others stand on furniture).
    #[arg(long, default_value_t = FurnishConfig::default().floor_share)]
    pub floor_share: f64,
    /// Of the objects on furniture, the share on tall furniture.
    #[arg(long, default_value_t = FurnishConfig::default().tall_object_share)]
    pub tall_object_share: f64,
}

/// What the pipeline holds today: SLAM's largest map and the object map's capacity.
fn limits() -> Limits {
    Limits {
        max_side_m: vantage_slam::SlamConfig::default().max_size_m,
        max_side_source: "slam.max_size_m".into(),
        max_objects: vantage_msg::MAX_OBJECTS,
        max_objects_source: "the ObjectMap message's MAX_OBJECTS".into(),
    }
}

fn config(args: &ImportArgs) -> ImportConfig {
    let stem = args.file.file_stem().map_or_else(|| "imported".into(), |s| s.to_string_lossy().into_owned());
    let defaults = FurnishConfig::default();
    let furnish = args.furnish.map(|seed| FurnishConfig {
        seed,
        furniture_per_m2: args.furniture_per_m2,
        objects_per_m2: args.objects_per_m2,
        kinds: if args.kinds.is_empty() {
            defaults.kinds.clone()
        } else {
            args.kinds.iter().filter_map(|k| FurnitureKind::from_name(k)).collect()
        },
        classes: if args.classes.is_empty() { defaults.classes.clone() } else { args.classes.clone() },
        tall_share: args.tall_share,
        tall_height_m: args.tall_height,
        floor_share: args.floor_share,
        tall_object_share: args.tall_object_share,
        ..defaults.clone()
    });
    ImportConfig {
        name: args.name.clone().unwrap_or(stem),
        scale: args.scale,
        furnish,
        limits: limits(),
        ..ImportConfig::default()
    }
}

pub fn run(cmd: ImportCmd) -> anyhow::Result<i32> {
    match cmd {
        ImportCmd::Houseexpo(args) => {
            let cfg = config(&args);
            let imported = import::import_houseexpo_file(&args.file, &cfg)?;
            write(&imported, &out_path(&args))
        }
        ImportCmd::Rosmap(args) => {
            let cfg = config(&args);
            let imported = import::import_rosmap_file(&args.file, &cfg)?;
            write(&imported, &out_path(&args))
        }
        ImportCmd::Benchmarks { data, out } => {
            for b in &import::BENCHMARKS {
                let imported = b
                    .import(&data, vantage_robot::RobotDescription::DEFAULT)
                    .with_context(|| format!("importing {} from {}", b.name, data.join(b.input).display()))?;
                write(&imported, &out.join(format!("{}.toml", b.name)))?;
            }
            Ok(0)
        }
    }
}

fn out_path(args: &ImportArgs) -> PathBuf {
    args.out.clone().unwrap_or_else(|| {
        let stem = args.file.file_stem().map_or_else(|| "imported".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from(format!("{stem}.toml"))
    })
}

fn write(imported: &Imported, out: &Path) -> anyhow::Result<i32> {
    write_atomic(out, |w| w.write_all(imported.text.as_bytes()))?;
    let s = &imported.stats;
    let share = if s.floor_m2 > 0.0 { 100.0 * s.reachable_m2 / s.floor_m2 } else { 0.0 };
    eprintln!(
        "[vantage] {}: {} ({:.1} m x {:.1} m): {} walls; {} regions where the robot fits with its clearance of {:.3} m ({} \
         with its bare radius), the start's floor {:.1} of {:.1} m² ({share:.0}%); {} furniture ({} tall), {} objects \
         ({} on furniture, {} on tall)",
        out.display(),
        imported.env.name,
        imported.env.width_m,
        imported.env.height_m,
        s.n_walls,
        s.regions_m2.len(),
        s.clearance_m,
        s.regions_at_radius_m2.len(),
        s.reachable_m2,
        s.floor_m2,
        s.n_furniture,
        s.n_tall_furniture,
        s.n_objects,
        s.n_objects_on_furniture,
        s.n_objects_on_tall_furniture
    );
    Ok(0)
}
