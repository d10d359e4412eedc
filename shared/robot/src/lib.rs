//! The robot description: the body, the occupancy thresholds every map reader shares, the laser
//! and the camera, defined once for every process and for the evaluator.
//!
//! Architecture invariant: plain data and the pinhole camera model. No I/O, no transport; each
//! process's `node.rs` fills its library configuration from the description, and the launcher
//! writes the run's description to `OUT/config/robot.toml` and scores with it. A value that
//! must agree between processes (the radius, the clearance, the thresholds, the camera's range)
//! lives here and nowhere else.
//!
//! In a launch file the description is the optional `[robot]` table (`[robot.body]`,
//! `[robot.occupancy]`, `[robot.lrf]`, `[robot.camera]`); every key is optional, unknown keys are
//! errors, and `vantage run --set robot.camera.range_max_m=6` overrides one.

#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod check;
mod pinhole;

pub use check::ConfigError;
pub use pinhole::{Pinhole, mount_to_optical, optical_to_mount};

use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// The whole robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotDescription {
    pub body: Body,
    pub occupancy: Occupancy,
    pub lrf: LrfDescription,
    pub camera: CameraDescription,
}

/// The round body and the clearance paths keep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Body {
    /// The body's radius: the simulator's collider, the planner's inflation.
    pub radius_m: f64,
    /// The least clearance paths keep beyond the radius, the one rule of what the robot passes:
    /// the navigator inflates obstacles by `radius_m + clearance_margin_m` (and slows down and
    /// keeps farther where there is room), and the viewpoint generator plans and checks
    /// reachability with the same clearance, so that it offers nothing the navigator will not
    /// drive to. Distances run between cell centres, so a doorway passes when it is at least
    /// [`RobotDescription::narrowest_passage_m`] wide in the map: 0.60 m with 0.05 m cells by
    /// default. A real building's 0.70 m door passes even when SLAM's map narrows it by a cell
    /// on each side (laser returns grazing a door's jamb scatter into the opening).
    pub clearance_margin_m: f64,
}

/// What occupancy values mean (ROS's `map_saver` defaults): at or below `free_at` free, at or
/// above `occupied_at` occupied, in between unknown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Occupancy {
    pub free_at: i8,
    pub occupied_at: i8,
}

/// The planar laser range finder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LrfDescription {
    pub n_beams: usize,
    /// The angle the beams span. A full circle (2 pi) spaces `n_beams` evenly without repeating
    /// the first beam; a smaller fan puts the last beam at `start_angle_rad + fov_rad`.
    pub fov_rad: f64,
    /// The first beam's angle in the sensor frame (counter-clockwise from the heading).
    pub start_angle_rad: f64,
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// Standard deviation of the Gaussian range noise.
    pub sigma_m: f64,
    /// How far ahead of the robot's centre the sensor sits.
    pub mount_x_m: f64,
    /// The sensor's height above the floor (the evaluator's ground-truth map is cut there).
    pub height_m: f64,
    pub rate_hz: f64,
}

/// The axial depth noise model `sigma(z) = base_m + quad_per_m * (z - offset_m)^2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthNoise {
    pub base_m: f64,
    pub quad_per_m: f64,
    pub offset_m: f64,
}

impl Default for DepthNoise {
    fn default() -> Self {
        DepthNoise::KINECT
    }
}

impl DepthNoise {
    /// The Kinect v1 model of Nguyen, Izadi and Lovell (2012), for surfaces facing the camera.
    pub const KINECT: DepthNoise = DepthNoise { base_m: 0.0012, quad_per_m: 0.0019, offset_m: 0.4 };
    /// Exact depth.
    pub const NONE: DepthNoise = DepthNoise { base_m: 0.0, quad_per_m: 0.0, offset_m: 0.0 };

    /// The standard deviation at z-depth `z_m`.
    pub fn sigma_m(&self, z_m: f64) -> f64 {
        self.base_m + self.quad_per_m * (z_m - self.offset_m).powi(2)
    }
}

/// The RGB-D camera.
///
/// The default tilt of 20 degrees with the 45 degree vertical field of view sees from 2.5 degrees
/// above the horizon to 42.5 degrees below it: the tops of 0.75 m tables and the objects on them
/// from about 1 m to beyond 3 m, and the floor from 1.3 m on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraDescription {
    pub width: usize,
    pub height: usize,
    pub hfov_deg: f64,
    pub vfov_deg: f64,
    /// The range of valid z-depths: the camera measures nothing outside it, and nothing outside
    /// it counts as covered or verified.
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// How far ahead of the robot's centre the camera sits.
    pub mount_x_m: f64,
    /// The camera's height above the floor.
    pub height_m: f64,
    /// How far the optical axis is pitched below the horizontal: the fixed camera's tilt, and
    /// the head's rest tilt (where it points while the robot drives).
    pub tilt_down_deg: f64,
    pub rate_hz: f64,
    /// A surface seen at more than this angle from its normal does not count as covered.
    pub max_incidence_deg: f64,
    pub noise: DepthNoise,
    pub head: Head,
}

/// The camera's head. It tilts; it does not pan, the robot turns in place instead (the paper's
/// headings). A head that is not `enabled` is the paper's fixed camera at `tilt_down_deg`.
///
/// Tilts are degrees below the horizontal, so a negative tilt looks up. The default range,
/// 30 degrees up to 45 down, with the 45 degree vertical field of view sees from 52.5 degrees
/// above the horizon: the top of a 1.8 m shelf from 1.6 m away and more, the floor at the
/// robot's feet from 1 m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Head {
    pub enabled: bool,
    /// The most upward tilt (the smallest tilt down).
    pub tilt_down_min_deg: f64,
    /// The most downward tilt.
    pub tilt_down_max_deg: f64,
    /// How fast the head tilts.
    pub tilt_speed_deg_s: f64,
}

impl RobotDescription {
    /// The robot of DESIGN.md section 6.
    pub const DEFAULT: RobotDescription = RobotDescription {
        body: Body { radius_m: 0.25, clearance_margin_m: 0.025 },
        occupancy: Occupancy { free_at: 25, occupied_at: 65 },
        lrf: LrfDescription {
            n_beams: 720,
            fov_rad: TAU,
            start_angle_rad: -PI,
            range_min_m: 0.05,
            range_max_m: 20.0,
            sigma_m: 0.01,
            mount_x_m: 0.0,
            height_m: 0.3,
            rate_hz: 10.0,
        },
        camera: CameraDescription {
            width: 160,
            height: 120,
            hfov_deg: 58.0,
            vfov_deg: 45.0,
            range_min_m: 0.5,
            range_max_m: 4.5,
            mount_x_m: 0.0,
            height_m: 1.2,
            tilt_down_deg: 20.0,
            rate_hz: 5.0,
            max_incidence_deg: 80.0,
            noise: DepthNoise::KINECT,
            head: Head { enabled: true, tilt_down_min_deg: -30.0, tilt_down_max_deg: 45.0, tilt_speed_deg_s: 60.0 },
        },
    };

    /// Checks every value; the error names the key as `robot.<table>.<key>`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.body.validate().map_err(|e| e.within("robot.body"))?;
        self.occupancy.validate().map_err(|e| e.within("robot.occupancy"))?;
        self.lrf.validate().map_err(|e| e.within("robot.lrf"))?;
        self.camera.validate().map_err(|e| e.within("robot.camera"))
    }

    /// The clearance paths keep from obstacles: the radius plus the clearance margin.
    pub fn clearance_m(&self) -> f64 {
        self.body.radius_m + self.body.clearance_margin_m
    }

    /// The narrowest doorway paths pass on a grid of `resolution_m` cells: twice the clearance
    /// plus a cell (the free cells between a door's two occupied edge cells must hold one whose
    /// centre is farther than the clearance from both).
    pub fn narrowest_passage_m(&self, resolution_m: f64) -> f64 {
        2.0 * self.clearance_m() + resolution_m
    }
}

impl Default for RobotDescription {
    fn default() -> Self {
        RobotDescription::DEFAULT
    }
}

impl Default for Body {
    fn default() -> Self {
        RobotDescription::DEFAULT.body
    }
}

impl Default for Occupancy {
    fn default() -> Self {
        RobotDescription::DEFAULT.occupancy
    }
}

impl Default for LrfDescription {
    fn default() -> Self {
        RobotDescription::DEFAULT.lrf
    }
}

impl Default for CameraDescription {
    fn default() -> Self {
        RobotDescription::DEFAULT.camera
    }
}

impl Default for Head {
    fn default() -> Self {
        RobotDescription::DEFAULT.camera.head
    }
}

impl Body {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive("radius_m", self.radius_m)?;
        check::non_negative("clearance_margin_m", self.clearance_margin_m)
    }
}

impl Occupancy {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::within("free_at", f64::from(self.free_at), 0.0, 99.0)?;
        check::within("occupied_at", f64::from(self.occupied_at), 1.0, 100.0)?;
        check::below("free_at", f64::from(self.free_at), "occupied_at", f64::from(self.occupied_at))
    }
}

impl LrfDescription {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::at_least("n_beams", self.n_beams as u64, 1)?;
        if !(self.fov_rad > 0.0 && self.fov_rad <= TAU + 1e-9) {
            return Err(ConfigError::new("fov_rad", self.fov_rad, "must lie in (0, 2 pi]"));
        }
        check::finite("start_angle_rad", self.start_angle_rad)?;
        check::non_negative("range_min_m", self.range_min_m)?;
        check::positive("range_max_m", self.range_max_m)?;
        check::below("range_min_m", self.range_min_m, "range_max_m", self.range_max_m)?;
        check::non_negative("sigma_m", self.sigma_m)?;
        check::finite("mount_x_m", self.mount_x_m)?;
        check::non_negative("height_m", self.height_m)?;
        check::positive("rate_hz", self.rate_hz)
    }
}

impl CameraDescription {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::at_least("width", self.width as u64, 1)?;
        check::at_least("height", self.height as u64, 1)?;
        for (key, fov) in [("hfov_deg", self.hfov_deg), ("vfov_deg", self.vfov_deg)] {
            if !(fov > 0.0 && fov < 180.0) {
                return Err(ConfigError::new(key, fov, "must lie in (0, 180)"));
            }
        }
        check::non_negative("range_min_m", self.range_min_m)?;
        check::positive("range_max_m", self.range_max_m)?;
        check::below("range_min_m", self.range_min_m, "range_max_m", self.range_max_m)?;
        check::finite("mount_x_m", self.mount_x_m)?;
        check::non_negative("height_m", self.height_m)?;
        check::within("tilt_down_deg", self.tilt_down_deg, -90.0, 90.0)?;
        check::positive("rate_hz", self.rate_hz)?;
        if !(self.max_incidence_deg > 0.0 && self.max_incidence_deg <= 90.0) {
            return Err(ConfigError::new("max_incidence_deg", self.max_incidence_deg, "must lie in (0, 90]"));
        }
        check::non_negative("noise.base_m", self.noise.base_m)?;
        check::non_negative("noise.quad_per_m", self.noise.quad_per_m)?;
        check::finite("noise.offset_m", self.noise.offset_m)?;
        let h = &self.head;
        check::within("head.tilt_down_min_deg", h.tilt_down_min_deg, -90.0, 90.0)?;
        check::within("head.tilt_down_max_deg", h.tilt_down_max_deg, -90.0, 90.0)?;
        check::positive("head.tilt_speed_deg_s", h.tilt_speed_deg_s)?;
        if h.enabled && !(h.tilt_down_min_deg <= self.tilt_down_deg && self.tilt_down_deg <= h.tilt_down_max_deg) {
            return Err(ConfigError::new(
                "tilt_down_deg",
                self.tilt_down_deg,
                format!("must lie within the head's range [{}, {}]", h.tilt_down_min_deg, h.tilt_down_max_deg),
            ));
        }
        Ok(())
    }

    /// The tilts (radians down) the camera can take: the head's range, or the fixed tilt.
    pub fn tilt_range_rad(&self) -> [f64; 2] {
        if self.head.enabled {
            [self.head.tilt_down_min_deg.to_radians(), self.head.tilt_down_max_deg.to_radians()]
        } else {
            [self.tilt_down_rad(); 2]
        }
    }

    /// How far the head tilts per second, radians (0 for the fixed camera).
    pub fn tilt_speed_radps(&self) -> f64 {
        if self.head.enabled { self.head.tilt_speed_deg_s.to_radians() } else { 0.0 }
    }

    /// What the report says of the camera.
    pub fn mount_name(&self) -> String {
        if self.head.enabled {
            format!(
                "tilting head, {} to {} deg down at {} deg/s, rest {} deg",
                self.head.tilt_down_min_deg,
                self.head.tilt_down_max_deg,
                self.head.tilt_speed_deg_s,
                self.tilt_down_deg
            )
        } else {
            format!("fixed, {} deg down", self.tilt_down_deg)
        }
    }

    /// The vertical field of view in radians.
    pub fn vfov_rad(&self) -> f64 {
        self.vfov_deg.to_radians()
    }

    /// The horizontal field of view in radians.
    pub fn hfov_rad(&self) -> f64 {
        self.hfov_deg.to_radians()
    }

    /// How far the optical axis is pitched below the horizontal, in radians.
    pub fn tilt_down_rad(&self) -> f64 {
        self.tilt_down_deg.to_radians()
    }

    /// The pinhole model of the camera's images.
    pub fn pinhole(&self) -> Pinhole {
        Pinhole::from_fov(
            self.width,
            self.height,
            self.hfov_deg.to_radians(),
            self.vfov_deg.to_radians(),
            [self.range_min_m, self.range_max_m],
        )
    }
}

/// Keys that a process's configuration held before the description took them over, with the
/// description's key that replaces each: `(process, old key, new key)`.
pub const MOVED_KEYS: &[(&str, &str, &str)] = &[
    ("sim", "robot_radius_m", "robot.body.radius_m"),
    ("lrf", "n_beams", "robot.lrf.n_beams"),
    ("lrf", "fov_rad", "robot.lrf.fov_rad"),
    ("lrf", "start_angle_rad", "robot.lrf.start_angle_rad"),
    ("lrf", "range_min_m", "robot.lrf.range_min_m"),
    ("lrf", "range_max_m", "robot.lrf.range_max_m"),
    ("lrf", "sigma_m", "robot.lrf.sigma_m"),
    ("lrf", "mount_x_m", "robot.lrf.mount_x_m"),
    ("lrf", "height_m", "robot.lrf.height_m"),
    ("lrf", "rate_hz", "robot.lrf.rate_hz"),
    ("rgbd", "width", "robot.camera.width"),
    ("rgbd", "height", "robot.camera.height"),
    ("rgbd", "hfov_rad", "robot.camera.hfov_deg"),
    ("rgbd", "vfov_rad", "robot.camera.vfov_deg"),
    ("rgbd", "range_min_m", "robot.camera.range_min_m"),
    ("rgbd", "range_max_m", "robot.camera.range_max_m"),
    ("rgbd", "mount_x_m", "robot.camera.mount_x_m"),
    ("rgbd", "height_m", "robot.camera.height_m"),
    ("rgbd", "tilt_down_rad", "robot.camera.tilt_down_deg"),
    ("rgbd", "noise", "robot.camera.noise"),
    ("rgbd", "rate_hz", "robot.camera.rate_hz"),
    ("viewpoints", "free_at", "robot.occupancy.free_at"),
    ("viewpoints", "occupied_at", "robot.occupancy.occupied_at"),
    ("viewpoints", "camera_range_min_m", "robot.camera.range_min_m"),
    ("viewpoints", "camera_range_max_m", "robot.camera.range_max_m"),
    ("viewpoints", "camera_hfov_deg", "robot.camera.hfov_deg"),
    ("viewpoints", "max_incidence_deg", "robot.camera.max_incidence_deg"),
    ("viewpoints", "robot_radius_m", "robot.body.radius_m"),
    ("viewpoints", "path_margin_m", "robot.body.clearance_margin_m"),
    ("planner", "paths.robot_radius_m", "robot.body.radius_m"),
    ("planner", "paths.free_at", "robot.occupancy.free_at"),
    ("planner", "paths.occupied_at", "robot.occupancy.occupied_at"),
    ("navigator", "free_at", "robot.occupancy.free_at"),
    ("navigator", "occupied_at", "robot.occupancy.occupied_at"),
    ("navigator", "robot_radius_m", "robot.body.radius_m"),
    ("navigator", "inflation_margin_m", "robot.body.clearance_margin_m"),
];

/// The description's key that replaced `process.key`, if that key moved here.
pub fn moved_key(process: &str, key: &str) -> Option<&'static str> {
    MOVED_KEYS.iter().find(|(p, k, _)| *p == process && *k == key).map(|(_, _, new)| *new)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_round_trips_through_toml_exactly() {
        let d = RobotDescription::default();
        d.validate().expect("valid");
        let text = toml::to_string(&d).expect("serialise");
        let back: RobotDescription = toml::from_str(&text).expect("parse");
        assert_eq!(back, d);
    }

    #[test]
    fn partial_tables_keep_the_other_defaults_and_unknown_keys_are_errors() {
        let d: RobotDescription = toml::from_str("[camera]\nrange_max_m = 6.0\n").expect("parse");
        assert_eq!(d.camera.range_max_m, 6.0);
        assert_eq!(d.camera.width, 160);
        assert_eq!(d.lrf, RobotDescription::DEFAULT.lrf);
        assert!(toml::from_str::<RobotDescription>("[camera]\nrange_max = 6.0\n").is_err());
    }

    #[test]
    fn bad_values_are_named_with_their_table() {
        type Spoil = fn(&mut RobotDescription);
        let cases: &[(&str, Spoil)] = &[
            ("robot.body.radius_m = 0", |d| d.body.radius_m = 0.0),
            ("robot.body.clearance_margin_m = -1", |d| d.body.clearance_margin_m = -1.0),
            ("robot.occupancy.occupied_at = 20", |d| d.occupancy.occupied_at = 20),
            ("robot.occupancy.free_at = -1", |d| d.occupancy.free_at = -1),
            ("robot.lrf.n_beams = 0", |d| d.lrf.n_beams = 0),
            ("robot.lrf.fov_rad = -1", |d| d.lrf.fov_rad = -1.0),
            ("robot.lrf.range_max_m = 0.01", |d| d.lrf.range_max_m = 0.01),
            ("robot.lrf.rate_hz = 0", |d| d.lrf.rate_hz = 0.0),
            ("robot.lrf.sigma_m = NaN", |d| d.lrf.sigma_m = f64::NAN),
            ("robot.camera.width = 0", |d| d.camera.width = 0),
            ("robot.camera.hfov_deg = 180", |d| d.camera.hfov_deg = 180.0),
            ("robot.camera.range_max_m = 0.4", |d| d.camera.range_max_m = 0.4),
            ("robot.camera.tilt_down_deg = 95", |d| d.camera.tilt_down_deg = 95.0),
            ("robot.camera.max_incidence_deg = 0", |d| d.camera.max_incidence_deg = 0.0),
            ("robot.camera.noise.base_m = -0.1", |d| d.camera.noise.base_m = -0.1),
            ("robot.camera.head.tilt_speed_deg_s = 0", |d| d.camera.head.tilt_speed_deg_s = 0.0),
            ("robot.camera.tilt_down_deg = 50: must lie within the head's range", |d| d.camera.tilt_down_deg = 50.0),
        ];
        for (expected, spoil) in cases {
            let mut d = RobotDescription::default();
            spoil(&mut d);
            let e = d.validate().expect_err(expected).to_string();
            assert!(e.starts_with(expected), "{e} (expected {expected})");
        }
    }

    /// Issue 18: real buildings' doors are 0.70-0.75 m clear; the default robot must pass them,
    /// also when the map shows them a cell narrower on each side.
    #[test]
    fn the_default_robot_passes_a_doorway_of_0_70_m_mapped_narrower() {
        let narrowest = RobotDescription::DEFAULT.narrowest_passage_m(0.05);
        assert!((narrowest - 0.60).abs() < 1e-9 && narrowest <= 0.70 - 2.0 * 0.05 + 1e-9, "{narrowest}");
    }

    #[test]
    fn default_camera_gives_the_rendered_intrinsics() {
        let p = RobotDescription::DEFAULT.camera.pinhole();
        assert_eq!(p.fx, 0.5 * 160.0 / (0.5 * 58f64.to_radians()).tan());
        assert_eq!((p.range_min_m, p.range_max_m), (0.5, 4.5));
    }

    #[test]
    fn moved_keys_point_into_the_description() {
        assert_eq!(moved_key("lrf", "n_beams"), Some("robot.lrf.n_beams"));
        assert_eq!(moved_key("navigator", "inflation_margin_m"), Some("robot.body.clearance_margin_m"));
        assert_eq!(moved_key("navigator", "max_linear_mps"), None);
    }
}
