//! Environments: the TOML environment format, the built-in environments A-D, the 3D world built
//! from an environment (parry3d shapes carrying object instance ids and classes), and the
//! ground-truth queries used for evaluation.
//!
//! Architecture invariant: only the simulator, the sensor processes and the evaluator (the
//! launcher) use this crate's geometry. SLAM, detection and planning never see ground truth.
//!
//! The file format is described in the [`format`](mod@format) module. [`Environment`] is the
//! validated plain data; [`World`] adds a bounding-volume hierarchy for ray casting (LRF and
//! RGB-D simulation); [`GroundTruthGrid`] is the floor plan rasterised for evaluation.

#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod coco;
mod footprint;
pub mod format;
pub mod import;
mod raster;
mod view;
mod world;

#[cfg(test)]
mod tests;

use vantage_geometry::Pose2;

pub use format::{DEFAULT_WALL_THICKNESS_M, MAX_EXTENT_M};
pub use view::{CastPath, FanView, PinholeView, ViewHit};
pub use world::Solid;

/// The height of the walls of every environment unless the file says otherwise.
pub const DEFAULT_WALL_HEIGHT_M: f64 = 2.5;

/// The robot radius the validator keeps the start pose and the route clear by.
pub const ROBOT_RADIUS_M: f64 = 0.25;

/// A parsed environment file: plain data, validated, in metres and radians.
#[derive(Debug, Clone, PartialEq)]
pub struct Environment {
    pub name: String,
    pub width_m: f64,
    pub height_m: f64,
    pub robot_start: Pose2,
    pub walls: Vec<Wall>,
    pub furniture: Vec<Furniture>,
    pub objects: Vec<Object>,
    /// The default route for the `driver` process: waypoints in the map frame.
    pub route: Vec<[f64; 2]>,
}

/// A wall: a polyline swept with a thickness, from the floor up to `height_m`.
#[derive(Debug, Clone, PartialEq)]
pub struct Wall {
    pub points: Vec<[f64; 2]>,
    pub thickness_m: f64,
    pub height_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FurnitureKind {
    Table,
    Shelf,
    Cabinet,
    Sofa,
    Bed,
    Desk,
}

/// A piece of furniture: a solid box standing on the floor.
#[derive(Debug, Clone, PartialEq)]
pub struct Furniture {
    pub kind: FurnitureKind,
    pub center: [f64; 2],
    /// Footprint size along the box's own x and y axes.
    pub size: [f64; 2],
    pub height_m: f64,
    pub yaw_rad: f64,
}

/// An object: a box of a COCO class standing on the floor or on top of a piece of furniture.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// The COCO class id: the index into `coco::class_names()`.
    pub class_id: u16,
    pub center: [f64; 2],
    /// Size along x, y and z.
    pub size: [f64; 3],
    pub yaw_rad: f64,
    /// The furniture index it stands on, or `None` for the floor.
    pub on: Option<usize>,
    /// Height of the bottom face above the floor (0 on the floor, the furniture's height on it).
    pub base_z_m: f64,
}

/// An oriented rectangle in the plane: the footprint of something the robot can collide with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    pub center: [f64; 2],
    pub half_extents: [f64; 2],
    pub yaw_rad: f64,
}

/// What a ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    Wall,
    Furniture(usize),
    Object(usize),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub distance_m: f64,
    pub part: Part,
    /// Unit surface normal at the hit, in the map frame.
    pub normal: [f64; 3],
}

impl Part {
    /// The per-pixel instance id of the RGB-D stream: 0 for walls and furniture, `i + 1` for
    /// object `i`.
    pub fn instance_id(&self) -> u16 {
        match self {
            Part::Object(i) => (*i as u16).saturating_add(1),
            _ => 0,
        }
    }
}

/// An error in an environment file, displayed as `FILE:LINE:COLUMN: what is wrong`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}:{column}: {message}")]
pub struct EnvError {
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

impl Environment {
    /// Parses and validates an environment file's text; `file` names it in errors.
    pub fn from_toml_str(src: &str, file: &str) -> Result<Environment, EnvError> {
        format::parse(src, file)
    }

    /// Reads and parses an environment file.
    pub fn load(path: &std::path::Path) -> Result<Environment, EnvError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| EnvError {
            file: file.clone(),
            line: 1,
            column: 1,
            message: format!("cannot read the environment file: {e}"),
        })?;
        // Text that is not UTF-8 is reported where it stops being UTF-8.
        let src = std::str::from_utf8(&bytes).map_err(|e| {
            let before = String::from_utf8_lossy(&bytes[..e.valid_up_to()]);
            let (line, column) = format::line_column(&before, before.len());
            EnvError { file: file.clone(), line, column, message: "not UTF-8 text".into() }
        })?;
        Environment::from_toml_str(src, &file)
    }

    /// A built-in environment by name, or else an environment file by path: how every process
    /// and the launcher read their `--env` argument.
    pub fn resolve(name_or_path: &str) -> Result<Environment, EnvError> {
        if let Some(env) = Environment::builtin(name_or_path) {
            return Ok(env);
        }
        let path = std::path::Path::new(name_or_path);
        if !path.exists() {
            let names: Vec<&str> =
                Environment::builtin_names().iter().chain(Environment::benchmark_names()).copied().collect();
            return Err(EnvError {
                file: name_or_path.to_string(),
                line: 1,
                column: 1,
                message: format!(
                    "no environment {name_or_path:?}: not a built-in ({}) and no such file",
                    names.join(", ")
                ),
            });
        }
        Environment::load(path)
    }

    /// A built-in environment by name (case-insensitive): one of A-D or one of the imported
    /// real plans of [`Environment::benchmark_names`].
    pub fn builtin(name: &str) -> Option<Environment> {
        let (file, src) = Environment::builtin_source(name)?;
        // The built-ins are checked by the tests; a mistake in them is a bug, not bad input.
        Environment::from_toml_str(src, file).ok()
    }

    /// The file name and TOML text of a built-in environment (case-insensitive name).
    pub fn builtin_source(name: &str) -> Option<(&'static str, &'static str)> {
        match name.to_ascii_lowercase().as_str() {
            "a" => Some(("envs/a.toml", include_str!("../envs/a.toml"))),
            "b" => Some(("envs/b.toml", include_str!("../envs/b.toml"))),
            "c" => Some(("envs/c.toml", include_str!("../envs/c.toml"))),
            "d" => Some(("envs/d.toml", include_str!("../envs/d.toml"))),
            "houseexpo-0000" => Some(("envs/houseexpo-0000.toml", include_str!("../envs/houseexpo-0000.toml"))),
            "kth-52" => Some(("envs/kth-52.toml", include_str!("../envs/kth-52.toml"))),
            "kth-53" => Some(("envs/kth-53.toml", include_str!("../envs/kth-53.toml"))),
            _ => None,
        }
    }

    /// The names of the four environments drawn for the paper's experiment, A-D.
    pub fn builtin_names() -> &'static [&'static str] {
        &["A", "B", "C", "D"]
    }

    /// The names of the real floor plans imported from the reference data
    /// ([`import::BENCHMARKS`]), which [`Environment::builtin`] knows too.
    pub fn benchmark_names() -> &'static [&'static str] {
        &["houseexpo-0000", "kth-52", "kth-53"]
    }

    /// Footprints of everything that stands on the floor: wall segments, furniture, floor objects.
    pub fn footprints(&self) -> Vec<Footprint> {
        let walls = self.walls.iter().flat_map(Wall::segment_footprints);
        let furniture = self.furniture.iter().map(Furniture::footprint);
        let floor_objects = self.objects.iter().filter(|o| o.on.is_none()).map(Object::footprint);
        walls.chain(furniture).chain(floor_objects).collect()
    }

    /// Whether `p` lies inside `[0, width_m] x [0, height_m]`.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        (0.0..=self.width_m).contains(&p[0]) && (0.0..=self.height_m).contains(&p[1])
    }

    /// The distance from `p` to the nearest footprint (0 inside one); infinite without any.
    /// Builds the footprints on every call: for many queries, keep [`Environment::footprints`].
    pub fn clearance(&self, p: [f64; 2]) -> f64 {
        self.footprints().iter().map(|f| f.distance_to_point(p)).fold(f64::INFINITY, f64::min)
    }

    /// The distance from the segment `a`-`b` to the nearest footprint (0 when it crosses one).
    pub fn segment_clearance(&self, a: [f64; 2], b: [f64; 2]) -> f64 {
        self.footprints().iter().map(|f| f.distance_to_segment(a, b)).fold(f64::INFINITY, f64::min)
    }

    /// The length of the default route in metres.
    pub fn route_length_m(&self) -> f64 {
        self.route.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum()
    }
}

impl Wall {
    /// The axis-aligned box `[min, max]` as a wall: one segment along the longer side, as thick
    /// as the shorter one (a square is a single point, its box the thickness on either side).
    pub fn from_rect(min: [f64; 2], max: [f64; 2], height_m: f64) -> Wall {
        let (sx, sy) = (max[0] - min[0], max[1] - min[1]);
        let center = [0.5 * (min[0] + max[0]), 0.5 * (min[1] + max[1])];
        let (a, b, thickness_m) = if sx >= sy {
            let h = 0.5 * (sx - sy);
            ([center[0] - h, center[1]], [center[0] + h, center[1]], sy)
        } else {
            let h = 0.5 * (sy - sx);
            ([center[0], center[1] - h], [center[0], center[1] + h], sx)
        };
        Wall { points: vec![a, b], thickness_m, height_m }
    }

    /// The straight segments of the polyline as `(start, end)` pairs.
    pub fn segments(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        self.points.windows(2).map(|w| (w[0], w[1]))
    }

    /// One oriented box per segment: the segment's length plus the thickness (half-thickness
    /// caps at both ends, so polyline corners close) by the thickness.
    pub fn segment_footprints(&self) -> impl Iterator<Item = Footprint> + '_ {
        let half_t = 0.5 * self.thickness_m;
        self.segments().map(move |(a, b)| {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            Footprint {
                center: [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])],
                half_extents: [0.5 * dx.hypot(dy) + half_t, half_t],
                yaw_rad: dy.atan2(dx),
            }
        })
    }
}

impl FurnitureKind {
    pub const ALL: [FurnitureKind; 6] = [
        FurnitureKind::Table,
        FurnitureKind::Shelf,
        FurnitureKind::Cabinet,
        FurnitureKind::Sofa,
        FurnitureKind::Bed,
        FurnitureKind::Desk,
    ];

    /// The name used in environment files.
    pub fn name(&self) -> &'static str {
        match self {
            FurnitureKind::Table => "table",
            FurnitureKind::Shelf => "shelf",
            FurnitureKind::Cabinet => "cabinet",
            FurnitureKind::Sofa => "sofa",
            FurnitureKind::Bed => "bed",
            FurnitureKind::Desk => "desk",
        }
    }

    /// The kind named `name` in an environment file (exact, lower case).
    pub fn from_name(name: &str) -> Option<FurnitureKind> {
        FurnitureKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl Furniture {
    pub fn footprint(&self) -> Footprint {
        Footprint { center: self.center, half_extents: [0.5 * self.size[0], 0.5 * self.size[1]], yaw_rad: self.yaw_rad }
    }
}

impl Object {
    pub fn footprint(&self) -> Footprint {
        Footprint { center: self.center, half_extents: [0.5 * self.size[0], 0.5 * self.size[1]], yaw_rad: self.yaw_rad }
    }

    /// The centre of the object's box in the map frame: its ground-truth position.
    pub fn center_3d(&self) -> [f64; 3] {
        [self.center[0], self.center[1], self.base_z_m + 0.5 * self.size[2]]
    }

    /// The height of the top face above the floor.
    pub fn top_z_m(&self) -> f64 {
        self.base_z_m + self.size[2]
    }

    /// The COCO class name (always `Some` for a validated environment).
    pub fn class_name(&self) -> Option<&'static str> {
        coco::class_name(self.class_id)
    }
}

/// The 3D world built from an environment, for ray casting.
///
/// Walls and furniture are solid boxes from the floor to their height, objects boxes from their
/// base to their top, and the floor is the plane z = 0 (hits on it are reported as
/// [`Part::Wall`]). There is no ceiling. Casting allocates nothing.
#[derive(Debug)]
pub struct World {
    pub env: Environment,
    solids: Vec<Solid>,
    fast: Vec<world::FastBox>,
    bvh: parry3d::partitioning::Bvh,
}

impl World {
    pub fn build(env: &Environment) -> World {
        world::build(env)
    }

    /// The first surface hit by the ray from `origin` along the unit vector `dir`, within `max_m`.
    ///
    /// Boxes are solid: a ray starting inside one hits it at distance 0 (normal `-dir`). Box hits
    /// are computed in single precision (about 1e-5 m at 20 m); floor hits in double precision.
    pub fn cast_ray(&self, origin: [f64; 3], dir: [f64; 3], max_m: f64) -> Option<Hit> {
        self.cast_ray_impl(origin, dir, max_m)
    }

    /// A horizontal ray at height `z` from `origin` along the map-frame angle `angle_rad`.
    pub fn cast_ray_2d(&self, origin: [f64; 2], z: f64, angle_rad: f64, max_m: f64) -> Option<Hit> {
        let (s, c) = angle_rad.sin_cos();
        self.cast_ray_impl([origin[0], origin[1], z], [c, s, 0.0], max_m)
    }

    /// Every box of the world, walls first, then furniture, then objects.
    pub fn solids(&self) -> &[Solid] {
        &self.solids
    }
}

/// A ground-truth occupancy raster of an environment's floor plan.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruthGrid {
    pub resolution_m: f64,
    /// Map-frame coordinates of the lower-left corner of cell (0, 0).
    pub origin: [f64; 2],
    pub width: usize,
    pub height: usize,
    /// Row-major from the bottom row: `true` where the cell is occupied at the LRF's height.
    pub occupied: Vec<bool>,
    /// `true` where the cell is free and reachable from the robot's start (flood fill).
    pub reachable: Vec<bool>,
}

impl GroundTruthGrid {
    /// Rasterises the environment at `resolution_m`, occupancy taken at `height_m` above the floor.
    ///
    /// The grid covers `[0, width_m] x [0, height_m]` from origin `[0, 0]` (a partial last
    /// column or row is kept). A cell is occupied when its centre lies inside the footprint of a
    /// box whose vertical extent contains `height_m`: walls and furniture (floor to top), objects
    /// (base to top). Reachable cells are the free cells 4-connected to the robot's start cell.
    pub fn rasterize(env: &Environment, resolution_m: f64, height_m: f64) -> GroundTruthGrid {
        raster::rasterize(env, resolution_m, height_m)
    }

    /// The reachable free area in square metres.
    pub fn free_area_m2(&self) -> f64 {
        let n = self.reachable.iter().filter(|r| **r).count();
        n as f64 * self.resolution_m * self.resolution_m
    }
}
