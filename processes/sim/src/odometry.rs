//! The wheel-odometry error model: what the robot's encoders report about the motion it really
//! made.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use vantage_geometry::Pose2;

use crate::Twist;

/// Parameters of the odometry error model (see [`Odometry`]). Zero everywhere gives perfect
/// odometry.
/// Read from the process's TOML configuration: every field is optional, unknown keys are errors.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometryNoise {
    /// Random walk of the travelled distance: standard deviation of the distance error after
    /// one metre, in m/√m (the variance grows linearly with the distance).
    pub dist_noise_m_per_sqrt_m: f64,
    /// Random walk of the heading caused by turning, in rad/√rad.
    pub rot_noise_rad_per_sqrt_rad: f64,
    /// Random walk of the heading caused by driving (wheel slip), in rad/√m.
    pub rot_noise_rad_per_sqrt_m: f64,
    /// Standard deviation of the run's constant relative error of the wheel radius: every
    /// distance is scaled by `1 + b_s` with `b_s` drawn once per run.
    pub dist_scale_std: f64,
    /// Standard deviation of the run's constant relative error of the effective wheel base:
    /// every rotation is scaled by `1 + b_w` with `b_w` drawn once per run.
    pub rot_scale_std: f64,
    /// Stationary standard deviation of the heading drift per metre driven (unequal wheel radii
    /// that change slowly with load and floor), in rad/m.
    pub heading_drift_std_rad_per_m: f64,
    /// Correlation length of that drift (an Ornstein-Uhlenbeck process over the distance
    /// driven), in metres.
    pub heading_drift_correlation_m: f64,
}

impl Default for OdometryNoise {
    fn default() -> Self {
        OdometryNoise {
            dist_noise_m_per_sqrt_m: 0.01,
            rot_noise_rad_per_sqrt_rad: 0.01,
            rot_noise_rad_per_sqrt_m: 0.002,
            dist_scale_std: 0.005,
            rot_scale_std: 0.005,
            heading_drift_std_rad_per_m: 0.0015,
            heading_drift_correlation_m: 30.0,
        }
    }
}

impl OdometryNoise {
    /// Checks every value: standard deviations and drift are finite and at least zero, the
    /// correlation length positive.
    pub fn validate(&self) -> Result<(), vantage_robot::ConfigError> {
        use vantage_robot::check::{non_negative, positive};
        non_negative("dist_noise_m_per_sqrt_m", self.dist_noise_m_per_sqrt_m)?;
        non_negative("rot_noise_rad_per_sqrt_rad", self.rot_noise_rad_per_sqrt_rad)?;
        non_negative("rot_noise_rad_per_sqrt_m", self.rot_noise_rad_per_sqrt_m)?;
        non_negative("dist_scale_std", self.dist_scale_std)?;
        non_negative("rot_scale_std", self.rot_scale_std)?;
        non_negative("heading_drift_std_rad_per_m", self.heading_drift_std_rad_per_m)?;
        positive("heading_drift_correlation_m", self.heading_drift_correlation_m)
    }

    /// Perfect odometry.
    pub const NONE: OdometryNoise = OdometryNoise {
        dist_noise_m_per_sqrt_m: 0.0,
        rot_noise_rad_per_sqrt_rad: 0.0,
        rot_noise_rad_per_sqrt_m: 0.0,
        dist_scale_std: 0.0,
        rot_scale_std: 0.0,
        heading_drift_std_rad_per_m: 0.0,
        heading_drift_correlation_m: 30.0,
    };
}

/// Dead reckoning from noisy wheel increments.
///
/// Each tick the true motion in the robot frame, forward distance `s` and rotation `phi`, is
/// corrupted as
///
/// ```text
/// s'   = s (1 + b_s) + n1 * a_s * sqrt(|s|)
/// phi' = phi (1 + b_w) + d * s + n2 * a_r * sqrt(|phi|) + n3 * a_rs * sqrt(|s|)
/// ```
///
/// with `n1..n3` standard normal draws, `b_s`, `b_w` drawn once per run, and `d` a heading drift
/// per metre that follows an Ornstein-Uhlenbeck process over the distance driven (a fourth draw
/// per tick). Four draws are made every tick, moving or not, so the random stream does not depend
/// on the motion. Because the random-walk variances grow with distance and angle rather than per
/// tick, the error does not depend on the tick rate. The corrupted increments are integrated
/// along an arc from the start pose.
///
/// With the defaults ([`OdometryNoise::default`]: `a_s` 0.01 m/√m, `a_r` 0.01 rad/√rad, `a_rs`
/// 0.002 rad/√m, `b_s` and `b_w` 0.5 %, drift 0.0015 rad/m with a 30 m correlation length), a
/// 120 s loop of 46 m at 0.4 m/s ends with a median position error of about 0.55 m (worst of 40
/// seeds 1.6 m) and a median heading error of about 3 degrees (worst 10.6 degrees): see the test
/// `odometry_drifts_visibly_over_a_two_minute_route`.
#[derive(Debug, Clone)]
pub struct Odometry {
    noise: OdometryNoise,
    rng: ChaCha8Rng,
    dist_scale_bias: f64,
    rot_scale_bias: f64,
    heading_drift_rad_per_m: f64,
    pose: Pose2,
}

impl Odometry {
    pub fn new(start: Pose2, noise: &OdometryNoise, seed: u64) -> Odometry {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
        let dist_scale_bias = noise.dist_scale_std * normal();
        let rot_scale_bias = noise.rot_scale_std * normal();
        let heading_drift_rad_per_m = noise.heading_drift_std_rad_per_m * normal();
        Odometry { noise: *noise, rng, dist_scale_bias, rot_scale_bias, heading_drift_rad_per_m, pose: start }
    }

    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Integrates one tick of true motion (`dist_m` forward, `rot_rad` counter-clockwise) and
    /// returns the measured twist over the tick of length `dt_s`.
    pub fn update(&mut self, dist_m: f64, rot_rad: f64, dt_s: f64) -> Twist {
        let n = &self.noise;
        let n1: f64 = StandardNormal.sample(&mut self.rng);
        let n2: f64 = StandardNormal.sample(&mut self.rng);
        let n3: f64 = StandardNormal.sample(&mut self.rng);
        let n4: f64 = StandardNormal.sample(&mut self.rng);

        let s_abs = dist_m.abs();
        let s = dist_m * (1.0 + self.dist_scale_bias) + n1 * n.dist_noise_m_per_sqrt_m * s_abs.sqrt();
        let phi = rot_rad * (1.0 + self.rot_scale_bias)
            + self.heading_drift_rad_per_m * dist_m
            + n2 * n.rot_noise_rad_per_sqrt_rad * rot_rad.abs().sqrt()
            + n3 * n.rot_noise_rad_per_sqrt_m * s_abs.sqrt();

        // The drift decorrelates over the distance driven (exact OU discretisation).
        if n.heading_drift_correlation_m > 0.0 && s_abs > 0.0 {
            let a = (-s_abs / n.heading_drift_correlation_m).exp();
            self.heading_drift_rad_per_m =
                a * self.heading_drift_rad_per_m + (1.0 - a * a).sqrt() * n.heading_drift_std_rad_per_m * n4;
        }

        self.pose = self.pose.compose(&arc_motion(s, phi));
        if dt_s > 0.0 { Twist { linear_mps: s / dt_s, angular_radps: phi / dt_s } } else { Twist::default() }
    }
}

/// The motion, in the robot's frame, of driving `dist_m` along a circular arc while turning by
/// `rot_rad`.
pub(crate) fn arc_motion(dist_m: f64, rot_rad: f64) -> Pose2 {
    let half = 0.5 * rot_rad;
    let chord = dist_m * sinc(half);
    Pose2::new(chord * half.cos(), chord * half.sin(), rot_rad)
}

/// `sin(x) / x`, 1 at 0.
pub(crate) fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-6 { 1.0 - x * x / 6.0 } else { x.sin() / x }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drives `n_ticks` straight at 0.5 m/s at 20 Hz and returns the odometry's final pose.
    fn drive_straight(noise: &OdometryNoise, seed: u64, n_ticks: usize) -> Pose2 {
        let mut odo = Odometry::new(Pose2::IDENTITY, noise, seed);
        for _ in 0..n_ticks {
            odo.update(0.025, 0.0, 0.05);
        }
        odo.pose()
    }

    fn mean_std(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    }

    #[test]
    fn arc_motion_of_a_quarter_circle_ends_on_the_circle() {
        let r = 2.0;
        let m = arc_motion(r * std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
        assert!((m.x - r).abs() < 1e-12 && (m.y - r).abs() < 1e-12, "{m:?}");
    }

    #[test]
    fn perfect_odometry_integrates_the_true_motion() {
        let p = drive_straight(&OdometryNoise::NONE, 1, 80);
        assert!((p.x - 2.0).abs() < 1e-12 && p.y.abs() < 1e-12 && p.yaw.abs() < 1e-12);
    }

    #[test]
    fn distance_error_is_unbiased_and_its_spread_grows_with_distance() {
        let noise = OdometryNoise::default();
        let n_runs = 400;
        let errors = |n_ticks: usize, dist: f64| -> Vec<f64> {
            (0..n_runs).map(|seed| drive_straight(&noise, seed, n_ticks).x - dist).collect()
        };
        let (mean_5, std_5) = mean_std(&errors(200, 5.0));
        let (mean_20, std_20) = mean_std(&errors(800, 20.0));
        // Along-track std: sqrt(a_s^2 d + (std_bs d)^2), plus the cosine loss of heading error.
        let expected_20 = (0.01f64.powi(2) * 20.0 + (0.005f64 * 20.0).powi(2)).sqrt();
        assert!(mean_5.abs() < 4.0 * std_5 / (n_runs as f64).sqrt(), "{mean_5} {std_5}");
        assert!(mean_20.abs() < 4.0 * std_20 / (n_runs as f64).sqrt() + 0.01, "{mean_20} {std_20}");
        assert!(std_20 > 2.0 * std_5, "{std_5} {std_20}");
        assert!((std_20 / expected_20 - 1.0).abs() < 0.25, "{std_20} vs {expected_20}");
    }

    #[test]
    fn heading_error_is_unbiased_and_grows_with_distance() {
        let noise = OdometryNoise::default();
        let yaws =
            |n_ticks: usize| -> Vec<f64> { (0..300).map(|seed| drive_straight(&noise, seed, n_ticks).yaw).collect() };
        let (mean_5, std_5) = mean_std(&yaws(200));
        let (mean_20, std_20) = mean_std(&yaws(800));
        assert!(mean_5.abs() < 4.0 * std_5 / 300f64.sqrt());
        assert!(mean_20.abs() < 4.0 * std_20 / 300f64.sqrt());
        assert!(std_20 > 2.0 * std_5, "{std_5} {std_20}");
    }

    #[test]
    fn same_seed_gives_identical_odometry_and_another_seed_differs() {
        let noise = OdometryNoise::default();
        assert_eq!(drive_straight(&noise, 7, 100), drive_straight(&noise, 7, 100));
        assert_ne!(drive_straight(&noise, 7, 100), drive_straight(&noise, 8, 100));
    }
}
