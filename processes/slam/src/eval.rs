//! Trajectory metrics and the evaluation of SLAM on a recorded laser log.
//!
//! - Relative pose error between consecutive poses: for each pair, the error motion
//!   `(ref_i^-1 ref_j)^-1 (est_i^-1 est_j)`; its translation norm (metres) and the absolute
//!   value of its rotation (degrees), as mean and sample standard deviation.
//! - Absolute trajectory error: the root mean square of the position differences after the
//!   best-fit rigid motion of the plane (Horn / Umeyama without scale, closed form in 2D) has
//!   mapped the estimate onto the reference.
//!
//! [`run_log`] feeds a CARMEN log's scans to [`Slam`] with odometry made from the log's poses
//! (the reference): each step's relative motion with seeded Gaussian noise.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;
use vantage_geometry::{Pose2, normalize_angle};

use crate::carmen::CarmenLog;
use crate::{ScanView, Slam, SlamConfig, SlamConfigError, SlamStep};

/// Mean and sample standard deviation of the consecutive-pose errors.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RelativePoseError {
    /// The number of pose pairs.
    pub n: usize,
    pub trans_mean_m: f64,
    pub trans_std_m: f64,
    pub rot_mean_deg: f64,
    pub rot_std_deg: f64,
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (0.0, 0.0);
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = if xs.len() > 1 { xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    (mean, var.sqrt())
}

/// The relative pose error between consecutive poses of two equally long trajectories.
pub fn relative_pose_error(reference: &[Pose2], estimate: &[Pose2]) -> RelativePoseError {
    let n = reference.len().min(estimate.len());
    let (mut trans, mut rot) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 1..n {
        let r = reference[i - 1].between(&reference[i]);
        let e = estimate[i - 1].between(&estimate[i]);
        let err = r.between(&e);
        trans.push(err.x.hypot(err.y));
        rot.push(normalize_angle(err.yaw).abs().to_degrees());
    }
    let (trans_mean_m, trans_std_m) = mean_std(&trans);
    let (rot_mean_deg, rot_std_deg) = mean_std(&rot);
    RelativePoseError { n: trans.len(), trans_mean_m, trans_std_m, rot_mean_deg, rot_std_deg }
}

/// The rigid motion `T` minimising `sum |reference_i - T estimate_i|^2` (closed form in 2D:
/// the rotation angle is the argument of the summed complex cross-products of the centred
/// points).
pub fn align_se2(reference: &[[f64; 2]], estimate: &[[f64; 2]]) -> Pose2 {
    use nalgebra::Vector2;
    let n = reference.len().min(estimate.len());
    if n == 0 {
        return Pose2::IDENTITY;
    }
    let v = |p: &[f64; 2]| Vector2::new(p[0], p[1]);
    let cr = reference[..n].iter().map(v).sum::<Vector2<f64>>() / n as f64;
    let ce = estimate[..n].iter().map(v).sum::<Vector2<f64>>() / n as f64;
    let (mut dot, mut cross) = (0.0, 0.0);
    for (r, e) in reference[..n].iter().zip(&estimate[..n]) {
        let (r, e) = (v(r) - cr, v(e) - ce);
        dot += e.dot(&r);
        cross += e.perp(&r);
    }
    let yaw = if dot == 0.0 && cross == 0.0 { 0.0 } else { cross.atan2(dot) };
    let rot = nalgebra::Rotation2::new(yaw);
    let t = cr - rot * ce;
    Pose2::new(t.x, t.y, yaw)
}

/// The absolute trajectory error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AbsoluteTrajectoryError {
    /// RMSE after the best-fit alignment.
    pub rmse_m: f64,
    /// RMSE without alignment (both trajectories in the same frame).
    pub unaligned_rmse_m: f64,
    pub max_m: f64,
    /// The alignment applied to the estimate, as `[x, y, yaw]`.
    pub alignment: [f64; 3],
}

pub fn absolute_trajectory_error(reference: &[Pose2], estimate: &[Pose2]) -> AbsoluteTrajectoryError {
    let n = reference.len().min(estimate.len());
    let xy = |p: &Pose2| [p.x, p.y];
    let r: Vec<[f64; 2]> = reference[..n].iter().map(xy).collect();
    let e: Vec<[f64; 2]> = estimate[..n].iter().map(xy).collect();
    let t = align_se2(&r, &e);
    let rms = |errors: &mut dyn Iterator<Item = f64>| {
        let (sum, count) = errors.fold((0.0, 0usize), |(s, c), d| (s + d * d, c + 1));
        if count == 0 { 0.0 } else { (sum / count as f64).sqrt() }
    };
    let aligned: Vec<f64> = r
        .iter()
        .zip(&e)
        .map(|(a, b)| {
            let q = t.transform_point(*b);
            (a[0] - q[0]).hypot(a[1] - q[1])
        })
        .collect();
    AbsoluteTrajectoryError {
        rmse_m: rms(&mut aligned.iter().copied()),
        unaligned_rmse_m: rms(&mut r.iter().zip(&e).map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))),
        max_m: aligned.iter().copied().fold(0.0, f64::max),
        alignment: [t.x, t.y, t.yaw],
    }
}

/// Both metrics of one trajectory against the reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrajectoryMetrics {
    pub relative: RelativePoseError,
    pub absolute: AbsoluteTrajectoryError,
}

impl TrajectoryMetrics {
    pub fn of(reference: &[Pose2], estimate: &[Pose2]) -> TrajectoryMetrics {
        TrajectoryMetrics {
            relative: relative_pose_error(reference, estimate),
            absolute: absolute_trajectory_error(reference, estimate),
        }
    }
}

/// How [`run_log`] makes odometry and runs SLAM.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRunConfig {
    /// Each step's relative motion gets Gaussian noise whose RMS is this fraction of the step's
    /// translation (split evenly over x and y in the robot frame) and, independently, of its
    /// rotation.
    pub odom_noise_fraction: f64,
    /// A floor for the translation noise's RMS per step, so that standing still is not
    /// noise-free (0: none, as in the 5 % model).
    pub odom_noise_floor_m: f64,
    /// A floor for the rotation noise per step.
    pub odom_noise_floor_rad: f64,
    /// SLAM gets no odometry: each scan is matched from the previous pose, with the wider
    /// search window below and no prior.
    pub scans_only: bool,
    /// SLAM's odometry noise model is set to the one injected (`odom_noise_fraction` and the
    /// floors), as a deployment would configure it for its robot's odometry.
    pub slam_knows_noise: bool,
    /// The matcher's search window in scans-only mode.
    pub scans_only_window_m: f64,
    pub scans_only_window_rad: f64,
    pub seed: u64,
    pub slam: SlamConfig,
}

impl Default for LogRunConfig {
    fn default() -> Self {
        LogRunConfig {
            odom_noise_fraction: 0.05,
            odom_noise_floor_m: 0.0,
            odom_noise_floor_rad: 0.0,
            scans_only: false,
            slam_knows_noise: true,
            scans_only_window_m: 1.2,
            scans_only_window_rad: 40f64.to_radians(),
            seed: 0,
            slam: SlamConfig::default(),
        }
    }
}

/// The content of `slam_eval.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlamEval {
    pub n_scans: usize,
    pub n_matched: u64,
    pub n_map_updates: u64,
    pub odom_noise_fraction: f64,
    pub scans_only: bool,
    pub seed: u64,
    /// SLAM's poses against the log's poses.
    pub slam: TrajectoryMetrics,
    /// The noisy odometry alone against the log's poses (what SLAM was given, unless
    /// `scans_only`).
    pub odometry: TrajectoryMetrics,
    pub map_width: usize,
    pub map_height: usize,
    pub map_resolution_m: f64,
    pub map_origin: [f64; 2],
    pub free_area_m2: f64,
}

/// A finished log run: the evaluation, the trajectories and SLAM's final state (for the map).
#[derive(Debug)]
pub struct LogRun {
    pub eval: SlamEval,
    pub reference: Vec<Pose2>,
    pub odometry: Vec<Pose2>,
    pub estimate: Vec<Pose2>,
    /// What SLAM reported for each scan.
    pub steps: Vec<SlamStep>,
    pub slam: Slam,
}

/// Odometry from the reference: each step's relative motion with seeded Gaussian noise.
pub fn noisy_odometry(reference: &[Pose2], config: &LogRunConfig) -> Vec<Pose2> {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x0D0_1065_EED5_0005);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let mut out = Vec::with_capacity(reference.len());
    let Some(first) = reference.first() else {
        return out;
    };
    let mut pose = *first;
    out.push(pose);
    for w in reference.windows(2) {
        let d = w[0].between(&w[1]);
        let f = config.odom_noise_fraction;
        let sigma_t = (f * d.x.hypot(d.y)).max(config.odom_noise_floor_m) / std::f64::consts::SQRT_2;
        let sigma_r = (f * normalize_angle(d.yaw).abs()).max(config.odom_noise_floor_rad);
        let (n1, n2, n3) = (normal(), normal(), normal());
        let noisy = Pose2::new(d.x + sigma_t * n1, d.y + sigma_t * n2, d.yaw + sigma_r * n3);
        pose = pose.compose(&noisy);
        out.push(pose);
    }
    out
}

/// Runs SLAM over a log's scans and scores it and the odometry against the log's poses.
pub fn run_log(log: &CarmenLog, config: &LogRunConfig) -> Result<LogRun, SlamConfigError> {
    let mut slam_config = config.slam.clone();
    if config.slam_knows_noise {
        slam_config.odometry_translation_noise = config.odom_noise_fraction;
        slam_config.odometry_rotation_noise = config.odom_noise_fraction;
        let floor_t = config.odom_noise_floor_m / std::f64::consts::SQRT_2;
        slam_config.odometry_min_translation_sigma_m = slam_config.odometry_min_translation_sigma_m.max(floor_t);
        slam_config.odometry_min_rotation_sigma_rad =
            slam_config.odometry_min_rotation_sigma_rad.max(config.odom_noise_floor_rad);
    }
    if config.scans_only {
        let m = &mut slam_config.matcher;
        m.search_window_m = m.search_window_m.max(config.scans_only_window_m);
        m.search_window_rad = m.search_window_rad.max(config.scans_only_window_rad);
        slam_config.odometry_prior = false;
    }
    let mut slam = Slam::new(&slam_config)?;
    let reference: Vec<Pose2> = log.scans.iter().map(|s| s.laser_pose).collect();
    let odometry = noisy_odometry(&reference, config);
    let mut estimate = Vec::with_capacity(reference.len());
    let mut steps = Vec::with_capacity(reference.len());
    let mut n_map_updates = 0;
    for (i, scan) in log.scans.iter().enumerate() {
        let view = ScanView {
            angle_min_rad: scan.angle_min_rad,
            angle_increment_rad: scan.angle_increment_rad,
            range_min_m: 0.0,
            range_max_m: f64::from(crate::carmen::NO_RETURN_AT_M),
            ranges_m: &scan.ranges_m,
            mount_x_m: 0.0,
        };
        let odom = if config.scans_only { reference[0] } else { odometry[i] };
        let stamp_ns = (scan.ipc_timestamp_s.max(0.0) * 1e9) as u64;
        let step = slam.step(&view, odom, stamp_ns);
        n_map_updates += u64::from(step.map_changed);
        estimate.push(step.pose);
        steps.push(step);
    }
    let g = slam.geometry();
    let eval = SlamEval {
        n_scans: reference.len(),
        n_matched: slam.n_matched(),
        n_map_updates,
        odom_noise_fraction: config.odom_noise_fraction,
        scans_only: config.scans_only,
        seed: config.seed,
        slam: TrajectoryMetrics::of(&reference, &estimate),
        odometry: TrajectoryMetrics::of(&reference, &odometry),
        map_width: g.width,
        map_height: g.height,
        map_resolution_m: g.resolution_m,
        map_origin: g.origin,
        free_area_m2: slam.free_area_m2(),
    };
    Ok(LogRun { eval, reference, odometry, estimate, steps, slam })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn alignment_undoes_any_rigid_motion(
            x in -50.0f64..50.0, y in -50.0f64..50.0, yaw in -3.1f64..3.1,
            pts in prop::collection::vec((-20.0f64..20.0, -20.0f64..20.0, -3.1f64..3.1), 3..40),
        ) {
            let reference: Vec<Pose2> = pts.iter().map(|&(a, b, c)| Pose2::new(a, b, c)).collect();
            let t = Pose2::new(x, y, yaw);
            let moved: Vec<Pose2> = reference.iter().map(|p| t.compose(p)).collect();
            let ate = absolute_trajectory_error(&reference, &moved);
            prop_assert!(ate.rmse_m < 1e-6, "{:?}", ate);
            prop_assert!(relative_pose_error(&reference, &moved).trans_mean_m < 1e-6);
        }
    }

    #[test]
    fn alignment_recovers_a_rigid_motion_and_ate_is_zero_after_it() {
        let reference: Vec<Pose2> =
            (0..50).map(|i| Pose2::new(0.1 * i as f64, (0.2 * i as f64).sin(), 0.05 * i as f64)).collect();
        let t = Pose2::new(3.0, -1.0, 0.7);
        let moved: Vec<Pose2> = reference.iter().map(|p| t.compose(p)).collect();
        let ate = absolute_trajectory_error(&reference, &moved);
        assert!(ate.rmse_m < 1e-9, "{ate:?}");
        assert!(ate.unaligned_rmse_m > 1.0);
        // The alignment maps the estimate back: its inverse is `t`.
        let back = Pose2::new(ate.alignment[0], ate.alignment[1], ate.alignment[2]).compose(&t);
        assert!(back.x.abs() < 1e-9 && back.y.abs() < 1e-9 && back.yaw.abs() < 1e-9, "{back:?}");
        // A rigid motion changes no relative pose.
        let rpe = relative_pose_error(&reference, &moved);
        assert_eq!(rpe.n, 49);
        assert!(rpe.trans_mean_m < 1e-9 && rpe.rot_mean_deg < 1e-9, "{rpe:?}");
    }

    #[test]
    fn relative_error_of_a_known_perturbation() {
        let reference: Vec<Pose2> = (0..3).map(|i| Pose2::new(i as f64, 0.0, 0.0)).collect();
        let estimate = vec![reference[0], Pose2::new(1.1, 0.0, 0.0), Pose2::new(2.1, 0.0, 2f64.to_radians())];
        let rpe = relative_pose_error(&reference, &estimate);
        assert!((rpe.trans_mean_m - 0.05).abs() < 1e-12, "{rpe:?}");
        assert!((rpe.rot_mean_deg - 1.0).abs() < 1e-9, "{rpe:?}");
    }

    #[test]
    fn noisy_odometry_has_the_configured_spread_and_is_seeded() {
        let reference: Vec<Pose2> = (0..4001).map(|i| Pose2::new(0.5 * i as f64, 0.0, 0.0)).collect();
        let config = LogRunConfig { seed: 3, ..LogRunConfig::default() };
        let odo = noisy_odometry(&reference, &config);
        assert_eq!(odo, noisy_odometry(&reference, &config));
        assert_ne!(odo, noisy_odometry(&reference, &LogRunConfig { seed: 4, ..config.clone() }));
        let errors: Vec<f64> = odo
            .windows(2)
            .zip(reference.windows(2))
            .map(|(o, r)| {
                let e = r[0].between(&r[1]).between(&o[0].between(&o[1]));
                e.x * e.x + e.y * e.y
            })
            .collect();
        let rms = (errors.iter().sum::<f64>() / errors.len() as f64).sqrt();
        assert!((rms / (0.05 * 0.5) - 1.0).abs() < 0.05, "{rms}");
        let exact = noisy_odometry(&reference, &LogRunConfig { odom_noise_fraction: 0.0, ..config });
        assert_eq!(exact.last(), reference.last());
    }
}
