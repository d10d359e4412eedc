//! The simulated laser range finder: a planar scan ray cast against the 3D world at the
//! sensor's height, with Gaussian range noise.
//!
//! Architecture invariant: pure logic. No IPC, no wall clock; the noise comes from a
//! `ChaCha8Rng` seeded from [`LrfConfig::seed`], and one normal draw is made per beam whether it
//! hits or not, so the random stream never depends on the scene.
//!
//! Beam `i` points at `angle_min_rad + i * angle_increment_rad` in the sensor frame
//! (counter-clockwise from the robot's heading, the sensor sits `mount_x_m` ahead of the robot's
//! centre and `height_m` above the floor) and is cast horizontally. Its range is the distance to
//! the first surface plus noise, clamped to `[range_min_m, range_max_m]`. A beam that hits
//! nothing within `range_max_m` holds [`NO_RETURN`] (`f32::INFINITY`).

#![cfg_attr(test, allow(clippy::unwrap_used))]

use std::f64::consts::TAU;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use vantage_geometry::Pose2;
use vantage_robot::{ConfigError, LrfDescription, RobotDescription};
use vantage_world::{CastPath, FanView, World};

/// The range of a beam that saw nothing within `range_max_m`.
pub const NO_RETURN: f32 = f32::INFINITY;

/// Mixed into [`LrfConfig::seed`] to seed the range noise.
const NOISE_SEED_SALT: u64 = 0x1A5E_2000_0000_0002;

/// The laser's parameters. Defaults are the LRF of DESIGN.md section 6.
///
/// The geometry, noise and rate are the robot description's `robot.lrf` table
/// ([`LrfConfig::apply_robot`]); the process's own TOML configuration has no keys of its own
/// (unknown keys are errors).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LrfConfig {
    #[serde(skip)]
    pub n_beams: usize,
    /// The angle the beams span. A full circle (2 pi) spaces `n_beams` evenly without repeating
    /// the first beam; a smaller fan puts the last beam at `start_angle_rad + fov_rad`.
    #[serde(skip)]
    pub fov_rad: f64,
    /// The first beam's angle in the sensor frame.
    #[serde(skip)]
    pub start_angle_rad: f64,
    #[serde(skip)]
    pub range_min_m: f64,
    #[serde(skip)]
    pub range_max_m: f64,
    /// Standard deviation of the Gaussian range noise.
    #[serde(skip)]
    pub sigma_m: f64,
    /// How far ahead of the robot's centre the sensor sits.
    #[serde(skip)]
    pub mount_x_m: f64,
    /// The sensor's height above the floor.
    #[serde(skip)]
    pub height_m: f64,
    #[serde(skip)]
    pub rate_hz: f64,
    /// The run's seed; the noise seed is derived from it.
    #[serde(skip)]
    pub seed: u64,
}

impl Default for LrfConfig {
    fn default() -> Self {
        let mut config = LrfConfig {
            n_beams: 0,
            fov_rad: 0.0,
            start_angle_rad: 0.0,
            range_min_m: 0.0,
            range_max_m: 0.0,
            sigma_m: 0.0,
            mount_x_m: 0.0,
            height_m: 0.0,
            rate_hz: 0.0,
            seed: 0,
        };
        config.apply_robot(&RobotDescription::DEFAULT);
        config
    }
}

impl LrfConfig {
    /// Takes the laser of the robot description.
    pub fn apply_robot(&mut self, robot: &RobotDescription) {
        let l = &robot.lrf;
        self.n_beams = l.n_beams;
        self.fov_rad = l.fov_rad;
        self.start_angle_rad = l.start_angle_rad;
        self.range_min_m = l.range_min_m;
        self.range_max_m = l.range_max_m;
        self.sigma_m = l.sigma_m;
        self.mount_x_m = l.mount_x_m;
        self.height_m = l.height_m;
        self.rate_hz = l.rate_hz;
    }

    /// Checks every value, with the robot description's rules for the laser.
    pub fn validate(&self) -> Result<(), ConfigError> {
        LrfDescription {
            n_beams: self.n_beams,
            fov_rad: self.fov_rad,
            start_angle_rad: self.start_angle_rad,
            range_min_m: self.range_min_m,
            range_max_m: self.range_max_m,
            sigma_m: self.sigma_m,
            mount_x_m: self.mount_x_m,
            height_m: self.height_m,
            rate_hz: self.rate_hz,
        }
        .validate()
    }

    /// The angle between neighbouring beams.
    pub fn angle_increment_rad(&self) -> f64 {
        let full_circle = self.fov_rad >= TAU - 1e-9;
        match (self.n_beams, full_circle) {
            (0 | 1, _) => 0.0,
            (n, true) => self.fov_rad / n as f64,
            (n, false) => self.fov_rad / (n - 1) as f64,
        }
    }
}

/// One scan, in the layout of the `LaserScan` message.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scan {
    pub angle_min_rad: f32,
    pub angle_increment_rad: f32,
    pub range_min_m: f32,
    pub range_max_m: f32,
    pub mount_x_m: f32,
    pub mount_z_m: f32,
    /// One range per beam; [`NO_RETURN`] where nothing was hit within `range_max_m`.
    pub ranges_m: Vec<f32>,
}

/// The laser: its configuration, a table of beam directions, its noise generator and the
/// world's boxes binned by direction for the scan's pose.
#[derive(Debug, Clone)]
pub struct Lrf {
    config: LrfConfig,
    /// `(cos, sin)` of each beam's angle in the sensor frame.
    beam_dirs: Vec<(f64, f64)>,
    rng: ChaCha8Rng,
    view: FanView,
}

impl Lrf {
    pub fn new(config: &LrfConfig) -> Lrf {
        let inc = config.angle_increment_rad();
        let beam_dirs = (0..config.n_beams)
            .map(|i| {
                let (s, c) = (config.start_angle_rad + i as f64 * inc).sin_cos();
                (c, s)
            })
            .collect();
        Lrf {
            config: *config,
            beam_dirs,
            rng: ChaCha8Rng::seed_from_u64(config.seed ^ NOISE_SEED_SALT),
            view: FanView::new(),
        }
    }

    pub fn config(&self) -> &LrfConfig {
        &self.config
    }

    /// A scan from the robot at `robot` (its true pose).
    pub fn scan(&mut self, world: &World, robot: &Pose2) -> Scan {
        let mut scan = Scan::default();
        self.scan_into(world, robot, &mut scan);
        scan
    }

    /// Like [`Lrf::scan`], reusing `out`'s buffer.
    pub fn scan_into(&mut self, world: &World, robot: &Pose2, out: &mut Scan) {
        self.scan_with(world, robot, out, CastPath::Binned);
    }

    /// Like [`Lrf::scan_into`], casting the beams along `path` (the same scan either way).
    pub fn scan_with(&mut self, world: &World, robot: &Pose2, out: &mut Scan, path: CastPath) {
        let c = &self.config;
        out.angle_min_rad = c.start_angle_rad as f32;
        out.angle_increment_rad = c.angle_increment_rad() as f32;
        out.range_min_m = c.range_min_m as f32;
        out.range_max_m = c.range_max_m as f32;
        out.mount_x_m = c.mount_x_m as f32;
        out.mount_z_m = c.height_m as f32;
        out.ranges_m.clear();
        out.ranges_m.reserve(self.beam_dirs.len());

        let [ox, oy] = robot.transform_point([c.mount_x_m, 0.0]);
        let origin = [ox, oy, c.height_m];
        if path == CastPath::Binned {
            self.view.update(world, origin, c.range_max_m);
        }
        let (sy, cy) = robot.yaw.sin_cos();
        for &(cb, sb) in &self.beam_dirs {
            let dir = [cy * cb - sy * sb, sy * cb + cy * sb, 0.0];
            let noise: f64 = StandardNormal.sample(&mut self.rng);
            let hit = match path {
                CastPath::Binned => self.view.cast(world, dir, c.range_max_m).map(|h| h.distance_m),
                CastPath::PerRay => world.cast_ray(origin, dir, c.range_max_m).map(|h| h.distance_m),
            };
            let range = match hit {
                Some(distance_m) => (distance_m + c.sigma_m * noise).clamp(c.range_min_m, c.range_max_m) as f32,
                None => NO_RETURN,
            };
            out.ranges_m.push(range);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_world::{DEFAULT_WALL_HEIGHT_M, Environment, Wall};

    /// A single wall along x = `x` from y = -50 to 50, 0.2 m thick: its near face is `x - 0.1`.
    fn wall_world(x: f64) -> World {
        let env = Environment {
            name: "wall".into(),
            width_m: 100.0,
            height_m: 100.0,
            robot_start: Pose2::IDENTITY,
            walls: vec![Wall {
                points: vec![[x, -50.0], [x, 50.0]],
                thickness_m: 0.2,
                height_m: DEFAULT_WALL_HEIGHT_M,
            }],
            furniture: vec![],
            objects: vec![],
            route: vec![],
        };
        World::build(&env)
    }

    fn noiseless() -> LrfConfig {
        LrfConfig { sigma_m: 0.0, ..LrfConfig::default() }
    }

    /// The index of the beam at `angle` (sensor frame) under the default layout.
    fn beam_at(config: &LrfConfig, angle: f64) -> usize {
        let i = ((angle - config.start_angle_rad) / config.angle_increment_rad()).round() as i64;
        i.rem_euclid(config.n_beams as i64) as usize
    }

    #[test]
    fn default_layout_covers_the_circle_once() {
        let c = LrfConfig::default();
        assert!((c.angle_increment_rad() - TAU / 720.0).abs() < 1e-15);
        let fan = LrfConfig { n_beams: 181, fov_rad: std::f64::consts::PI, ..c };
        assert!((fan.angle_increment_rad() - std::f64::consts::PI / 180.0).abs() < 1e-15);
    }

    #[test]
    fn a_wall_ahead_gives_the_distance_forward_and_over_cos_at_30_degrees() {
        let config = noiseless();
        let world = wall_world(3.1);
        let mut lrf = Lrf::new(&config);
        let d = 3.0;
        let at_30 = d / 30f64.to_radians().cos();
        // Facing the wall, and turned left by 90 degrees so that the wall is on the right.
        for (yaw_deg, wall_deg) in [(0.0, 0.0), (90.0f64, -90.0)] {
            let robot = Pose2::new(0.0, 1.0, yaw_deg.to_radians());
            let scan = lrf.scan(&world, &robot);
            assert_eq!(scan.ranges_m.len(), 720);
            let r = |deg: f64| f64::from(scan.ranges_m[beam_at(&config, (wall_deg + deg).to_radians())]);
            assert!((r(0.0) - d).abs() < 1e-4, "{}", r(0.0));
            assert!((r(30.0) - at_30).abs() < 1e-4, "{}", r(30.0));
            assert!((r(-30.0) - at_30).abs() < 1e-4, "{}", r(-30.0));
            // Away from the wall nothing is within range.
            assert_eq!(r(180.0), f64::from(NO_RETURN));
            assert_eq!(r(95.0), f64::from(NO_RETURN));
            assert_eq!(scan.range_max_m, 20.0);
            assert!((scan.mount_z_m - 0.3).abs() < 1e-7);
        }
    }

    #[test]
    fn a_wall_beyond_the_maximum_range_is_no_return() {
        let config = LrfConfig { range_max_m: 5.0, ..noiseless() };
        let mut lrf = Lrf::new(&config);
        let scan = lrf.scan(&wall_world(6.1), &Pose2::IDENTITY);
        assert_eq!(scan.ranges_m[beam_at(&config, 0.0)], NO_RETURN);
        assert!(scan.ranges_m.iter().all(|r| *r == NO_RETURN));
        let near = lrf.scan(&wall_world(4.1), &Pose2::IDENTITY);
        assert!((near.ranges_m[beam_at(&config, 0.0)] - 4.0).abs() < 1e-4);
    }

    #[test]
    fn range_noise_has_the_configured_spread() {
        let config = LrfConfig { seed: 5, ..LrfConfig::default() };
        let world = wall_world(2.1);
        let mut lrf = Lrf::new(&config);
        let forward = beam_at(&config, 0.0);
        let samples: Vec<f64> =
            (0..2000).map(|_| f64::from(lrf.scan(&world, &Pose2::IDENTITY).ranges_m[forward])).collect();
        let n = samples.len() as f64;
        let mean = samples.iter().sum::<f64>() / n;
        let std = (samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        assert!((mean - 2.0).abs() < 0.002, "{mean}");
        assert!((std / config.sigma_m - 1.0).abs() < 0.1, "{std}");
    }

    #[test]
    fn scans_are_reproducible_per_seed() {
        let world = wall_world(2.1);
        let config = LrfConfig { seed: 9, ..LrfConfig::default() };
        let a = Lrf::new(&config).scan(&world, &Pose2::IDENTITY);
        let b = Lrf::new(&config).scan(&world, &Pose2::IDENTITY);
        let c = Lrf::new(&LrfConfig { seed: 10, ..config }).scan(&world, &Pose2::IDENTITY);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn bad_laser_values_are_rejected_by_key() {
        type Spoil = fn(&mut LrfConfig);
        let cases: &[(&str, Spoil)] = &[
            ("n_beams = 0", |c| c.n_beams = 0),
            ("fov_rad = -1", |c| c.fov_rad = -1.0),
            ("fov_rad = 7", |c| c.fov_rad = 7.0),
            ("start_angle_rad = NaN", |c| c.start_angle_rad = f64::NAN),
            ("range_min_m = -1", |c| c.range_min_m = -1.0),
            ("range_max_m = 0.01", |c| c.range_max_m = 0.01),
            ("sigma_m = -0.1", |c| c.sigma_m = -0.1),
            ("height_m = -1", |c| c.height_m = -1.0),
            ("rate_hz = 0", |c| c.rate_hz = 0.0),
        ];
        LrfConfig::default().validate().expect("the defaults are valid");
        for (expected, spoil) in cases {
            let mut c = LrfConfig::default();
            spoil(&mut c);
            let e = c.validate().expect_err(expected).to_string();
            assert!(e.starts_with(expected), "{e} (expected {expected})");
        }
    }

    #[test]
    fn the_laser_is_the_robot_descriptions_and_the_configuration_has_no_keys() {
        assert!(toml::from_str::<LrfConfig>("").is_ok());
        assert!(toml::from_str::<LrfConfig>("n_beams = 360").is_err());
        let mut robot = RobotDescription::default();
        robot.lrf.n_beams = 360;
        let mut c = LrfConfig::default();
        c.apply_robot(&robot);
        assert_eq!(c.n_beams, 360);
        assert_eq!(LrfConfig::default().fov_rad, TAU);
    }

    #[test]
    fn binned_scans_are_bit_identical_to_per_ray_scans_in_the_built_in_environments() {
        use rand::{RngExt, SeedableRng};
        for (name, seed) in [("A", 1u64), ("B", 2), ("C", 3), ("D", 4)] {
            let env = Environment::builtin(name).unwrap();
            let world = World::build(&env);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut poses: Vec<Pose2> = env.route.iter().map(|p| Pose2::new(p[0], p[1], 0.3)).collect();
            for _ in 0..60 {
                let (x, y) = (rng.random_range(0.0..env.width_m), rng.random_range(0.0..env.height_m));
                poses.push(Pose2::new(x, y, rng.random_range(-3.2..3.2)));
            }
            // Against every object and piece of furniture: 5 cm off and at its centre.
            for c in env.objects.iter().map(|o| o.center).chain(env.furniture.iter().map(|f| f.center)) {
                poses.push(Pose2::new(c[0], c[1], 1.0));
                poses.push(Pose2::new(c[0] + 0.05, c[1] - 0.05, -2.0));
            }
            let config = LrfConfig { seed, ..LrfConfig::default() };
            let (mut binned, mut per_ray) = (Lrf::new(&config), Lrf::new(&config));
            let (mut a, mut b) = (Scan::default(), Scan::default());
            let mut n_returns = 0;
            for pose in &poses {
                binned.scan_with(&world, pose, &mut a, CastPath::Binned);
                per_ray.scan_with(&world, pose, &mut b, CastPath::PerRay);
                let bits = |s: &Scan| s.ranges_m.iter().map(|r| r.to_bits()).collect::<Vec<_>>();
                assert!(bits(&a) == bits(&b), "{name} at {pose:?}: the ranges differ");
                n_returns += a.ranges_m.iter().filter(|r| r.is_finite()).count();
            }
            assert!(n_returns > 0, "{name}: no beam returned");
        }
    }
}
