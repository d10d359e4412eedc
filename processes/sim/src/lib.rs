//! The robot simulator: a differential-drive robot in a rapier2d world of static obstacles,
//! advanced in fixed ticks, with noisy wheel odometry and collision counting.
//!
//! Architecture invariant: pure logic. No IPC, no wall clock, no globals; every random draw comes
//! from a `ChaCha8Rng` seeded from [`SimConfig::seed`], so a run is a function of the
//! environment, the configuration, the seed and the command sequence.
//!
//! The body model: the robot is a ball collider of [`SimConfig::robot_radius_m`] on a
//! kinematic (position-based) rapier body; walls, furniture and floor objects are fixed cuboid
//! colliders built from [`Environment::footprints`]. Each tick the commanded velocity is clamped
//! to the limits and acceleration-limited, turned into the arc the wheels would drive, and that
//! displacement is resolved against the obstacles by rapier's `KinematicCharacterController`
//! (shape casts with a small skin, sliding along what it hits), so the robot can never enter an
//! obstacle. Rotation is never blocked (the body is round). A collision is the *start* of a
//! contact: the robot comes within [`SimConfig::contact_distance_m`] of an obstacle's surface
//! after having been farther than [`SimConfig::contact_release_m`] from every obstacle. A
//! sustained push or a slide along a wall counts once.
//!
//! Blocked motion: the motors keep following the (limited) command while the body is held by an
//! obstacle; the true twist and the odometry report the forward motion the body really made
//! (the wheels roll with it), so a robot sliding sideways along a wall sees only the forward part
//! of its slide. The odometry frame is the map frame at tick 0: odometry starts at the true start
//! pose and then drifts; the error model is documented on [`Odometry`].

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod odometry;

pub use odometry::{Odometry, OdometryNoise};

use rapier2d::control::{CharacterLength, KinematicCharacterController};
use rapier2d::prelude::*;
use vantage_geometry::Pose2;
use vantage_robot::{ConfigError, RobotDescription, check};
use vantage_world::{Environment, Footprint};

/// Mixed into [`SimConfig::seed`] to seed the odometry noise.
const ODOMETRY_SEED_SALT: u64 = 0x0D0D_0E7E_5EED_0001;

/// The simulator's parameters. Defaults are the robot of DESIGN.md section 6.
/// Read from the process's TOML configuration: every field is optional, unknown keys are errors.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    pub tick_hz: f64,
    /// The body's radius: `robot.body.radius_m` of the robot description, not a key of the
    /// process's configuration.
    #[serde(skip)]
    pub robot_radius_m: f64,
    pub max_lin_mps: f64,
    pub max_ang_radps: f64,
    pub max_lin_acc_mps2: f64,
    pub max_ang_acc_radps2: f64,
    /// The gap the character controller keeps between the robot and what it hits.
    pub skin_m: f64,
    /// Surface distance at or below which the robot is in contact with an obstacle.
    pub contact_distance_m: f64,
    /// Surface distance beyond which a contact ends (hysteresis, so that sliding along a wall
    /// with numerical jitter does not count many collisions).
    pub contact_release_m: f64,
    pub odometry_noise: OdometryNoise,
    /// The run's seed; per-component seeds are derived from it.
    pub seed: u64,
    /// The camera head: `robot.camera` of the robot description, not keys of the process's
    /// configuration.
    #[serde(skip)]
    pub head: HeadModel,
}

/// The camera head's joint: where it rests, how far and how fast it tilts (radians below the
/// horizontal). A fixed camera has a range of one tilt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadModel {
    pub rest_rad: f64,
    pub range_rad: [f64; 2],
    pub speed_radps: f64,
}

impl HeadModel {
    /// The head of `robot`'s camera.
    pub fn of(robot: &RobotDescription) -> HeadModel {
        HeadModel {
            rest_rad: robot.camera.tilt_down_rad(),
            range_rad: robot.camera.tilt_range_rad(),
            speed_radps: robot.camera.tilt_speed_radps(),
        }
    }
}

impl Default for HeadModel {
    fn default() -> Self {
        HeadModel::of(&RobotDescription::DEFAULT)
    }
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            tick_hz: 20.0,
            robot_radius_m: RobotDescription::DEFAULT.body.radius_m,
            max_lin_mps: 0.5,
            max_ang_radps: 1.0,
            max_lin_acc_mps2: 1.0,
            max_ang_acc_radps2: 2.0,
            skin_m: 0.005,
            contact_distance_m: 0.01,
            contact_release_m: 0.03,
            odometry_noise: OdometryNoise::default(),
            seed: 0,
            head: HeadModel::default(),
        }
    }
}

impl SimConfig {
    pub fn dt_s(&self) -> f64 {
        1.0 / self.tick_hz
    }

    /// Takes the body from the robot description.
    pub fn apply_robot(&mut self, robot: &RobotDescription) {
        self.robot_radius_m = robot.body.radius_m;
        self.head = HeadModel::of(robot);
    }

    /// Checks every value; the error names the key as the configuration file writes it.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::within("tick_hz", self.tick_hz, 1e-3, 1000.0)?;
        check::positive("robot_radius_m", self.robot_radius_m)?;
        check::positive("max_lin_mps", self.max_lin_mps)?;
        check::positive("max_ang_radps", self.max_ang_radps)?;
        check::positive("max_lin_acc_mps2", self.max_lin_acc_mps2)?;
        check::positive("max_ang_acc_radps2", self.max_ang_acc_radps2)?;
        check::non_negative("skin_m", self.skin_m)?;
        check::non_negative("contact_distance_m", self.contact_distance_m)?;
        check::non_negative("contact_release_m", self.contact_release_m)?;
        if self.contact_release_m < self.contact_distance_m {
            return Err(ConfigError::new(
                "contact_release_m",
                self.contact_release_m,
                format!("must be at least contact_distance_m ({})", self.contact_distance_m),
            ));
        }
        self.odometry_noise.validate().map_err(|e| e.within("odometry_noise"))
    }
}

/// A differential-drive velocity command: forward speed and counter-clockwise turn rate, and
/// where the camera head is to tilt (radians below the horizontal; `None`: to its rest tilt).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VelocityCmd {
    pub linear_mps: f64,
    pub angular_radps: f64,
    pub head_tilt_down_rad: Option<f64>,
}

/// A planar velocity in the robot's frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    pub linear_mps: f64,
    pub angular_radps: f64,
}

/// The simulator's state at the end of a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimStep {
    /// Ticks completed since the start (0 before the first step).
    pub tick: u64,
    /// Simulated time, `tick / tick_hz`.
    pub time_s: f64,
    /// The true pose in the map frame. Only sensors and the evaluator may read it.
    pub ground_truth: Pose2,
    /// The true velocity over the tick (after limits and obstacles).
    pub true_twist: Twist,
    /// The dead-reckoned pose in the odometry frame, which is the map frame at tick 0.
    pub odometry: Pose2,
    /// The velocity the wheel encoders measured over the tick.
    pub odom_twist: Twist,
    pub collisions_total: u32,
    /// A collision started during this tick.
    pub new_collision: bool,
    /// The robot touches an obstacle at the end of this tick.
    pub in_contact: bool,
    /// The camera head's tilt at the end of this tick (radians below the horizontal).
    pub head_tilt_down_rad: f64,
}

/// The simulated robot and its world.
pub struct Sim {
    config: SimConfig,
    world: PhysicsWorld,
    robot: RigidBodyHandle,
    controller: KinematicCharacterController,
    robot_shape: Ball,
    contact_shape: Ball,
    release_shape: Ball,
    pose: Pose2,
    /// The velocity the motors run at: the command after limits, whatever the obstacles do.
    wheel_twist: Twist,
    /// The velocity the body really had over the last tick.
    twist: Twist,
    odometry: Odometry,
    odom_twist: Twist,
    tick: u64,
    collisions_total: u32,
    new_collision: bool,
    in_contact: bool,
    head_tilt_down_rad: f64,
}

impl std::fmt::Debug for Sim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sim")
            .field("config", &self.config)
            .field("n_colliders", &self.world.colliders.len())
            .field("state", &self.state())
            .finish_non_exhaustive()
    }
}

impl Sim {
    /// A robot at the environment's start pose among its walls, furniture and floor objects.
    pub fn new(env: &Environment, config: &SimConfig) -> Sim {
        Sim::with_obstacles(&env.footprints(), env.robot_start, config)
    }

    /// A robot at `start` among the given obstacle footprints.
    pub fn with_obstacles(obstacles: &[Footprint], start: Pose2, config: &SimConfig) -> Sim {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        world.integration_parameters.dt = config.dt_s() as f32;

        for fp in obstacles {
            let hx = fp.half_extents[0].max(1e-4) as f32;
            let hy = fp.half_extents[1].max(1e-4) as f32;
            let pose = Pose2::new(fp.center[0], fp.center[1], fp.yaw_rad).to_glam();
            world.insert_collider(ColliderBuilder::cuboid(hx, hy).position(pose), None);
        }

        let radius = config.robot_radius_m as f32;
        let (robot, _) = world
            .insert(RigidBodyBuilder::kinematic_position_based().pose(start.to_glam()), ColliderBuilder::ball(radius));
        // Builds the broad phase so that the first tick's queries see the obstacles.
        world.step();

        let controller = KinematicCharacterController {
            offset: CharacterLength::Absolute(config.skin_m as f32),
            slide: true,
            autostep: None,
            snap_to_ground: None,
            // The world is seen from above: there is no floor or slope, every surface is a wall
            // to slide along. These two angles switch the controller's slope logic off.
            max_slope_climb_angle: 10.0,
            min_slope_slide_angle: -10.0,
            ..KinematicCharacterController::default()
        };

        let odometry = Odometry::new(start, &config.odometry_noise, config.seed ^ ODOMETRY_SEED_SALT);
        let mut sim = Sim {
            config: *config,
            world,
            robot,
            controller,
            robot_shape: Ball::new(radius),
            contact_shape: Ball::new((config.robot_radius_m + config.contact_distance_m) as f32),
            release_shape: Ball::new((config.robot_radius_m + config.contact_release_m) as f32),
            pose: start,
            wheel_twist: Twist::default(),
            twist: Twist::default(),
            odometry,
            odom_twist: Twist::default(),
            tick: 0,
            collisions_total: 0,
            new_collision: false,
            in_contact: false,
            head_tilt_down_rad: config.head.rest_rad,
        };
        // Starting against an obstacle is a contact but not a collision.
        sim.in_contact = sim.touches(&sim.contact_shape);
        sim
    }

    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The state after the last tick (tick 0: the start).
    pub fn state(&self) -> SimStep {
        SimStep {
            tick: self.tick,
            time_s: self.tick as f64 / self.config.tick_hz,
            ground_truth: self.pose,
            true_twist: self.twist,
            odometry: self.odometry.pose(),
            odom_twist: self.odom_twist,
            collisions_total: self.collisions_total,
            new_collision: self.new_collision,
            in_contact: self.in_contact,
            head_tilt_down_rad: self.head_tilt_down_rad,
        }
    }

    /// Advances the simulation by one tick under `cmd`. Non-finite commands count as zero (a
    /// non-finite tilt as the rest tilt); the head turns at its speed towards the commanded tilt
    /// clamped to its range.
    pub fn step(&mut self, cmd: VelocityCmd) -> SimStep {
        let c = &self.config;
        let dt = c.dt_s();
        let head = &c.head;
        let tilt = cmd.head_tilt_down_rad.filter(|t| t.is_finite()).unwrap_or(head.rest_rad);
        let tilt = tilt.clamp(head.range_rad[0], head.range_rad[1]);
        self.head_tilt_down_rad = approach(self.head_tilt_down_rad, tilt, head.speed_radps * dt);
        let target_v = finite_or_zero(cmd.linear_mps).clamp(-c.max_lin_mps, c.max_lin_mps);
        let target_w = finite_or_zero(cmd.angular_radps).clamp(-c.max_ang_radps, c.max_ang_radps);
        let dv_max = c.max_lin_acc_mps2 * dt;
        let dw_max = c.max_ang_acc_radps2 * dt;
        let v = approach(self.wheel_twist.linear_mps, target_v, dv_max);
        let w = approach(self.wheel_twist.angular_radps, target_w, dw_max);
        self.wheel_twist = Twist { linear_mps: v, angular_radps: w };

        // The arc the wheels drive this tick, as a chord in the map frame.
        let rot = w * dt;
        let desired = self.pose.compose(&odometry::arc_motion(v * dt, rot));
        let chord_dir = self.pose.yaw + 0.5 * rot;
        let (dx, dy) = (desired.x - self.pose.x, desired.y - self.pose.y);

        let (mut moved_x, mut moved_y) = self.resolve_motion(dx, dy);
        let blocked = (moved_x - dx).hypot(moved_y - dy) > 1e-6;
        if !blocked {
            // Keeps the free motion exact in double precision; rapier works in single.
            (moved_x, moved_y) = (dx, dy);
        }
        // The forward distance actually driven: the part of the realised displacement along the
        // chord, scaled back from chord to arc length. Sliding sideways along a wall is motion
        // the encoders cannot see.
        let along = moved_x * chord_dir.cos() + moved_y * chord_dir.sin();
        let dist = along / odometry::sinc(0.5 * rot);

        self.pose = Pose2::new(self.pose.x + moved_x, self.pose.y + moved_y, self.pose.yaw + rot);
        self.twist = Twist { linear_mps: if blocked { dist / dt } else { v }, angular_radps: w };
        if let Some(body) = self.world.bodies.get_mut(self.robot) {
            body.set_next_kinematic_position(self.pose.to_glam());
        }
        self.world.step();

        self.odom_twist = self.odometry.update(dist, rot, dt);

        let was_in_contact = self.in_contact;
        self.in_contact =
            if was_in_contact { self.touches(&self.release_shape) } else { self.touches(&self.contact_shape) };
        self.new_collision = self.in_contact && !was_in_contact;
        if self.new_collision {
            self.collisions_total = self.collisions_total.saturating_add(1);
        }
        self.tick += 1;
        self.state()
    }

    /// The part of the displacement `(dx, dy)` the robot can make without entering an obstacle.
    fn resolve_motion(&self, dx: f64, dy: f64) -> (f64, f64) {
        let queries = self.world.query_pipeline_with_filter(QueryFilter::default().exclude_rigid_body(self.robot));
        let movement = self.controller.move_shape(
            self.config.dt_s() as f32,
            &queries,
            &self.robot_shape,
            &self.pose.to_glam(),
            Vector::new(dx as f32, dy as f32),
            |_| {},
        );
        (f64::from(movement.translation.x), f64::from(movement.translation.y))
    }

    /// Whether `shape`, centred on the robot, overlaps any obstacle.
    fn touches(&self, shape: &Ball) -> bool {
        let filter = QueryFilter::default().exclude_rigid_body(self.robot);
        self.world.intersect_shape(self.pose.to_glam(), shape, filter).next().is_some()
    }
}

/// `current` moved towards `target` by at most `max_step`, landing on it exactly when in reach.
fn approach(current: f64, target: f64, max_step: f64) -> f64 {
    let diff = target - current;
    // The tolerance absorbs rounding of repeated steps (0.4 - 8 x 0.05 is not exactly 0).
    if diff.abs() <= max_step * (1.0 + 1e-9) { target } else { current + max_step.copysign(diff) }
}

fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

#[cfg(test)]
mod tests;
