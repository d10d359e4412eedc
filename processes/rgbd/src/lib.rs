//! The simulated RGB-D camera: a pinhole depth image ray cast against the 3D world, with
//! Kinect-like depth noise and a per-pixel object instance id (the stand-in for the colour image
//! a detector would read).
//!
//! Architecture invariant: pure logic. No IPC, no wall clock; the noise comes from a
//! `ChaCha8Rng` seeded from [`RgbdConfig::seed`], one normal draw per pixel whether it has depth
//! or not, so the random stream never depends on the scene.
//!
//! # Frames
//!
//! - The map frame: x east, y north, z up.
//! - The camera's mount frame, the one [`Frame::camera_pose`] places in the map frame: x forward
//!   along the optical axis, y left, z up (the ROS `camera_link` convention). The camera sits
//!   `mount_x_m` ahead of the robot's centre, `height_m` above the floor, and is pitched down by
//!   `tilt_down_rad` about its y axis.
//! - The optical frame of the pixel grid: x right, y down, z forward (the ROS
//!   `camera_optical_frame` convention, OpenCV's). A direction `(x_o, y_o, z_o)` there is
//!   `(z_o, -x_o, -y_o)` in the mount frame.
//!
//! # Pixels and depth
//!
//! Images are row-major from the top-left: pixel `(u, v)` (column, row) is index
//! `v * width + u`, and its centre is at integer coordinates (OpenCV): it looks along
//! `((u - cx) / fx, (v - cy) / fy, 1)` in the optical frame, with `cx = (width - 1) / 2`,
//! `cy = (height - 1) / 2`, `fx = (width / 2) / tan(hfov / 2)`, `fy = (height / 2) / tan(vfov / 2)`,
//! so the image's outer edges span exactly the fields of view.
//!
//! `depth_m` is the z-depth along the optical axis, as a real RGB-D camera reports it (not the
//! length of the ray): a fronto-parallel wall has the same depth in every pixel. 0.0 means no
//! valid depth: nothing was hit, or the hit's true z-depth lies outside
//! `[range_min_m, range_max_m]`. Valid depths carry Gaussian noise of standard deviation
//! `sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2` m (Nguyen, Izadi and Lovell, 2012) and are clamped to
//! the range. `instance` holds [`vantage_world::Part::instance_id`] of the surface seen, 0 for
//! structure (walls, floor, furniture) and wherever the depth is 0.

#![cfg_attr(test, allow(clippy::unwrap_used))]

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use vantage_geometry::{Pose2, Pose3};
use vantage_robot::{ConfigError, RobotDescription, check};
pub use vantage_world::CastPath;
use vantage_world::{PinholeView, World};

pub use vantage_robot::{DepthNoise, Pinhole, mount_to_optical, optical_to_mount};

/// The depth of a pixel without a valid measurement.
pub const NO_DEPTH: f32 = 0.0;

/// Mixed into [`RgbdConfig::seed`] to seed the depth noise.
const NOISE_SEED_SALT: u64 = 0x2B6D_3000_0000_0003;

/// The camera's parameters. Defaults are the RGB-D camera of DESIGN.md section 6.
///
/// The optics, range, mount, noise and rate are the robot description's `robot.camera` table
/// ([`RgbdConfig::apply_robot`]); the process's own TOML configuration holds only
/// `render_threads` (unknown keys are errors).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RgbdConfig {
    #[serde(skip)]
    pub width: usize,
    #[serde(skip)]
    pub height: usize,
    #[serde(skip)]
    pub hfov_rad: f64,
    #[serde(skip)]
    pub vfov_rad: f64,
    #[serde(skip)]
    pub range_min_m: f64,
    #[serde(skip)]
    pub range_max_m: f64,
    /// How far ahead of the robot's centre the camera sits.
    #[serde(skip)]
    pub mount_x_m: f64,
    /// The camera's height above the floor.
    #[serde(skip)]
    pub height_m: f64,
    /// How far the optical axis is pitched below the horizontal.
    #[serde(skip)]
    pub tilt_down_rad: f64,
    #[serde(skip)]
    pub noise: DepthNoise,
    #[serde(skip)]
    pub rate_hz: f64,
    /// The run's seed; the noise seed is derived from it.
    #[serde(skip)]
    pub seed: u64,
    /// Threads that cast a frame's rays (1: the calling thread only). The frame is the same for
    /// any number: the noise is drawn in pixel order before the rays are cast. One by default:
    /// a binned frame takes about a millisecond, and on two cores shared by a lockstep
    /// pipeline a second thread mostly waits for a core (A int seed 1: frame p50 1.0 ms with one
    /// thread, 4.4 ms with two).
    pub render_threads: usize,
}

impl Default for RgbdConfig {
    fn default() -> Self {
        let mut config = RgbdConfig {
            width: 0,
            height: 0,
            hfov_rad: 0.0,
            vfov_rad: 0.0,
            range_min_m: 0.0,
            range_max_m: 0.0,
            mount_x_m: 0.0,
            height_m: 0.0,
            tilt_down_rad: 0.0,
            noise: DepthNoise::NONE,
            rate_hz: 0.0,
            seed: 0,
            render_threads: 1,
        };
        config.apply_robot(&RobotDescription::DEFAULT);
        config
    }
}

impl RgbdConfig {
    /// Takes the camera of the robot description.
    pub fn apply_robot(&mut self, robot: &RobotDescription) {
        let c = &robot.camera;
        self.width = c.width;
        self.height = c.height;
        self.hfov_rad = c.hfov_deg.to_radians();
        self.vfov_rad = c.vfov_deg.to_radians();
        self.range_min_m = c.range_min_m;
        self.range_max_m = c.range_max_m;
        self.mount_x_m = c.mount_x_m;
        self.height_m = c.height_m;
        self.tilt_down_rad = c.tilt_down_deg.to_radians();
        self.noise = c.noise;
        self.rate_hz = c.rate_hz;
    }

    /// Checks every value: the camera with the robot description's rules, and the process's
    /// own `render_threads`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::at_least("render_threads", self.render_threads as u64, 1)?;
        check::at_least("width", self.width as u64, 1)?;
        check::at_least("height", self.height as u64, 1)?;
        for (key, fov) in [("hfov_rad", self.hfov_rad), ("vfov_rad", self.vfov_rad)] {
            if !(fov > 0.0 && fov < std::f64::consts::PI) {
                return Err(ConfigError::new(key, fov, "must lie in (0, pi)"));
            }
        }
        check::non_negative("range_min_m", self.range_min_m)?;
        check::below("range_min_m", self.range_min_m, "range_max_m", self.range_max_m)?;
        check::finite("range_max_m", self.range_max_m)?;
        check::finite("mount_x_m", self.mount_x_m)?;
        check::non_negative("height_m", self.height_m)?;
        check::within("tilt_down_rad", self.tilt_down_rad, -std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2)?;
        check::positive("rate_hz", self.rate_hz)?;
        check::non_negative("noise.base_m", self.noise.base_m)?;
        check::non_negative("noise.quad_per_m", self.noise.quad_per_m)?;
        check::finite("noise.offset_m", self.noise.offset_m)
    }

    /// The pinhole model of the camera's images.
    pub fn pinhole(&self) -> Pinhole {
        Pinhole::from_fov(self.width, self.height, self.hfov_rad, self.vfov_rad, [self.range_min_m, self.range_max_m])
    }

    /// The pinhole intrinsics `(fx, fy, cx, cy)` matching the fields of view.
    pub fn intrinsics(&self) -> (f64, f64, f64, f64) {
        let p = self.pinhole();
        (p.fx, p.fy, p.cx, p.cy)
    }

    /// The camera's mount frame in the map frame for a robot at `robot`. Consumers that must
    /// not read ground truth call this with their own pose estimate.
    pub fn camera_pose(&self, robot: &Pose2) -> Pose3 {
        Pose3::sensor_on_robot(robot, self.mount_x_m, self.height_m, self.tilt_down_rad)
    }
}

/// One depth frame with its instance image, in the layout of the `DepthFrame` message.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// The camera's mount frame (x forward, y left, z up) in the map frame, from the pose the
    /// frame was rendered at (the ground truth, in the simulator).
    pub camera_pose: Pose3,
    pub range_min_m: f64,
    pub range_max_m: f64,
    pub mount_x_m: f64,
    pub mount_z_m: f64,
    pub tilt_down_rad: f64,
    /// Row-major z-depth in metres; [`NO_DEPTH`] where there is no valid measurement.
    pub depth_m: Vec<f32>,
    /// Row-major instance ids: `i + 1` for object `i`, 0 for structure and no depth.
    pub instance: Vec<u16>,
}

impl Frame {
    /// The frame's pinhole camera.
    pub fn pinhole(&self) -> Pinhole {
        Pinhole {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            range_min_m: self.range_min_m,
            range_max_m: self.range_max_m,
        }
    }

    /// The index of pixel `(u, v)` in `depth_m` and `instance`.
    pub fn index(&self, u: usize, v: usize) -> usize {
        v * self.width + u
    }

    pub fn depth_at(&self, u: usize, v: usize) -> f32 {
        self.depth_m.get(self.index(u, v)).copied().unwrap_or(NO_DEPTH)
    }

    pub fn instance_at(&self, u: usize, v: usize) -> u16 {
        self.instance.get(self.index(u, v)).copied().unwrap_or(0)
    }

    /// The unnormalised optical-frame direction `((u - cx) / fx, (v - cy) / fy, 1)` through the
    /// image point `(u, v)` (pixel centres at integers): scaled by a z-depth it is the point.
    pub fn pixel_ray_optical(&self, u: f64, v: f64) -> [f64; 3] {
        self.pinhole().ray(u, v)
    }

    /// The unit map-frame direction of the ray through the image point `(u, v)`.
    pub fn pixel_ray_map(&self, u: f64, v: f64) -> [f64; 3] {
        let d = optical_to_mount(self.pixel_ray_optical(u, v));
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        self.camera_pose.rotate_vector([d[0] / n, d[1] / n, d[2] / n])
    }

    /// The map-frame point seen at pixel `(u, v)`, or `None` without valid depth.
    pub fn point_at(&self, u: usize, v: usize) -> Option<[f64; 3]> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let z = f64::from(self.depth_at(u, v));
        if z <= 0.0 {
            return None;
        }
        Some(self.camera_pose.transform_point(optical_to_mount(self.pinhole().back_project(u as f64, v as f64, z))))
    }

    /// Calls `f(u, v, point, instance)` for every pixel with valid depth, `point` in the map
    /// frame. Faster than [`Frame::point_at`] per pixel: the rotation is computed once.
    pub fn for_each_point(&self, mut f: impl FnMut(usize, usize, [f64; 3], u16)) {
        let m = self.camera_pose.rotation_matrix();
        let t = self.camera_pose.translation;
        let pinhole = self.pinhole();
        for v in 0..self.height {
            for u in 0..self.width {
                let i = self.index(u, v);
                let z = f64::from(self.depth_m.get(i).copied().unwrap_or(NO_DEPTH));
                if z <= 0.0 {
                    continue;
                }
                let p = optical_to_mount(pinhole.back_project(u as f64, v as f64, z));
                let q = mat_vec(&m, p);
                f(u, v, [q[0] + t[0], q[1] + t[1], q[2] + t[2]], self.instance.get(i).copied().unwrap_or(0));
            }
        }
    }

    /// The image point `[u, v]` and z-depth of the map-frame point `p`, or `None` when it is
    /// behind the camera. The point may fall outside the image.
    pub fn project_point(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        let t = self.camera_pose.translation;
        let m = self.camera_pose.rotation_matrix();
        let d = [p[0] - t[0], p[1] - t[1], p[2] - t[2]];
        // The mount-frame coordinates: the transposed rotation.
        let local = [
            m[0][0] * d[0] + m[1][0] * d[1] + m[2][0] * d[2],
            m[0][1] * d[0] + m[1][1] * d[1] + m[2][1] * d[2],
            m[0][2] * d[0] + m[1][2] * d[1] + m[2][2] * d[2],
        ];
        self.pinhole().project(mount_to_optical(local))
    }
}

/// The camera: its configuration, the per-pixel ray table, its noise generator and the buffers
/// a frame is computed in.
#[derive(Debug, Clone)]
pub struct Rgbd {
    config: RgbdConfig,
    /// Per pixel, its ray, row-major.
    rays: Vec<PixelRay>,
    /// The longest of the rays' lengths (a corner pixel's).
    longest_m: f64,
    rng: ChaCha8Rng,
    /// The frame's noise draws, one per pixel.
    noise: Vec<f64>,
    /// The world's boxes binned by image tile for the frame's pose.
    view: PinholeView,
    /// The camera head's tilt now (radians below the horizontal).
    tilt_down_rad: f64,
}

impl Rgbd {
    pub fn new(config: &RgbdConfig) -> Rgbd {
        let pinhole = config.pinhole();
        let mut rays = Vec::with_capacity(config.width * config.height);
        for v in 0..config.height {
            for u in 0..config.width {
                let o = pinhole.ray(u as f64, v as f64);
                let n = (o[0] * o[0] + o[1] * o[1] + 1.0).sqrt();
                let d = optical_to_mount([o[0] / n, o[1] / n, o[2] / n]);
                let z_per_m = 1.0 / n;
                rays.push(PixelRay { dir: d, z_per_m, max_len_m: config.range_max_m / z_per_m + 1e-3 });
            }
        }
        Rgbd {
            config: *config,
            longest_m: rays.iter().map(|r| r.max_len_m).fold(0.0, f64::max),
            rays,
            rng: ChaCha8Rng::seed_from_u64(config.seed ^ NOISE_SEED_SALT),
            noise: Vec::new(),
            view: PinholeView::new(),
            tilt_down_rad: config.tilt_down_rad,
        }
    }

    /// Takes the camera head's tilt (radians below the horizontal): the next frames are
    /// rendered at it. Until the first call, the configuration's `tilt_down_rad`.
    pub fn set_tilt_down(&mut self, tilt_down_rad: f64) {
        self.tilt_down_rad = tilt_down_rad;
    }

    pub fn config(&self) -> &RgbdConfig {
        &self.config
    }

    /// A frame from the robot at `robot` (its true pose).
    pub fn render(&mut self, world: &World, robot: &Pose2) -> Frame {
        let mut frame = Frame {
            width: 0,
            height: 0,
            fx: 0.0,
            fy: 0.0,
            cx: 0.0,
            cy: 0.0,
            camera_pose: self.config.camera_pose(robot),
            range_min_m: 0.0,
            range_max_m: 0.0,
            mount_x_m: 0.0,
            mount_z_m: 0.0,
            tilt_down_rad: 0.0,
            depth_m: Vec::new(),
            instance: Vec::new(),
        };
        self.render_into(world, robot, &mut frame);
        frame
    }

    /// Like [`Rgbd::render`], reusing `out`'s buffers.
    pub fn render_into(&mut self, world: &World, robot: &Pose2, out: &mut Frame) {
        self.render_with(world, robot, out, CastPath::Binned);
    }

    /// Like [`Rgbd::render_into`], casting the rays along `path`.
    pub fn render_with(&mut self, world: &World, robot: &Pose2, out: &mut Frame, path: CastPath) {
        let c = &self.config;
        let pinhole = c.pinhole();
        let pose = Pose3::sensor_on_robot(robot, c.mount_x_m, c.height_m, self.tilt_down_rad);
        *out = Frame {
            width: c.width,
            height: c.height,
            fx: pinhole.fx,
            fy: pinhole.fy,
            cx: pinhole.cx,
            cy: pinhole.cy,
            camera_pose: pose,
            range_min_m: c.range_min_m,
            range_max_m: c.range_max_m,
            mount_x_m: c.mount_x_m,
            mount_z_m: c.height_m,
            tilt_down_rad: self.tilt_down_rad,
            depth_m: std::mem::take(&mut out.depth_m),
            instance: std::mem::take(&mut out.instance),
        };
        let n = self.rays.len();
        out.depth_m.clear();
        out.depth_m.resize(n, NO_DEPTH);
        out.instance.clear();
        out.instance.resize(n, 0);
        self.noise.clear();
        self.noise.extend((0..n).map(|_| -> f64 { StandardNormal.sample(&mut self.rng) }));

        let m = pose.rotation_matrix();
        let origin = pose.translation;
        if path == CastPath::Binned {
            self.view.update(world, &pose, &pinhole, self.longest_m);
        }
        let view = &self.view;
        let width = c.width.max(1);
        // Casts the pixels from index `first` on into the slices.
        let cast = |first: usize, rays: &[PixelRay], noise: &[f64], depth: &mut [f32], instance: &mut [u16]| {
            let (mut u, mut v) = (first % width, first / width);
            for (k, &PixelRay { dir, z_per_m, max_len_m: max_len }) in rays.iter().enumerate() {
                let dir = mat_vec(&m, dir);
                let hit = match path {
                    CastPath::Binned => view.cast(world, u, v, dir, max_len).map(|h| (h.distance_m, h.part)),
                    CastPath::PerRay => world.cast_ray(origin, dir, max_len).map(|h| (h.distance_m, h.part)),
                };
                u += 1;
                if u == width {
                    (u, v) = (0, v + 1);
                }
                if let Some((distance_m, part)) = hit {
                    let z = distance_m * z_per_m;
                    if (c.range_min_m..=c.range_max_m).contains(&z) {
                        let noisy = (z + c.noise.sigma_m(z) * noise[k]).clamp(c.range_min_m, c.range_max_m);
                        depth[k] = noisy as f32;
                        instance[k] = part.instance_id();
                    }
                }
            }
        };
        let chunk = n.div_ceil(c.render_threads.max(1)).max(1);
        std::thread::scope(|scope| {
            let parts = self
                .rays
                .chunks(chunk)
                .zip(self.noise.chunks(chunk))
                .zip(out.depth_m.chunks_mut(chunk).zip(out.instance.chunks_mut(chunk)));
            let mut first = None;
            for (k, ((rays, noise), (depth, instance))) in parts.enumerate() {
                if k == 0 {
                    first = Some((rays, noise, depth, instance));
                } else {
                    scope.spawn(move || cast(k * chunk, rays, noise, depth, instance));
                }
            }
            if let Some((rays, noise, depth, instance)) = first {
                cast(0, rays, noise, depth, instance);
            }
        });
    }
}

/// A pixel's ray in the camera's mount frame.
#[derive(Debug, Clone, Copy)]
struct PixelRay {
    /// The unit direction.
    dir: [f64; 3],
    /// The z-depth per metre along the ray.
    z_per_m: f64,
    /// The longest ray whose z-depth is still in range, plus a little for rounding.
    max_len_m: f64,
}

fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

#[cfg(test)]
mod tests;
