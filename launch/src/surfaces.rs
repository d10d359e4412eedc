//! The 3D coverage figure: points sampled on the surfaces the mission should capture (the faces
//! of the walls below 2 m and the tops of the furniture), and which of them the camera really saw
//! within its range and incidence limit (`robot.camera` of the run's robot description: 0.5-4.5 m
//! and 80° by default), from the frames it took at the true poses.

use vantage_geometry::Pose3;
use vantage_robot::{CameraDescription, Pinhole, RobotDescription, mount_to_optical};
use vantage_world::{Environment, GroundTruthGrid};

/// Sample spacing along surfaces, metres.
const STEP_M: f64 = 0.2;
/// Wall points from this height...
const WALL_LOW_M: f64 = 0.1;
/// ...up to below this height.
const WALL_HIGH_M: f64 = 2.0;
/// How far off a wall face a sample must be free space, to count as a face the robot can see.
const FACE_PROBE_M: f64 = 0.1;

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum SurfaceKind {
    Wall,
    FurnitureTop,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    pub position: [f64; 3],
    pub normal: [f64; 3],
    pub kind: SurfaceKind,
}

/// The camera limits a sample must meet to count as seen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewLimits {
    pub range_min_m: f64,
    pub range_max_m: f64,
    pub max_incidence_rad: f64,
}

impl ViewLimits {
    /// The limits of the robot description's camera: its depth range and incidence limit.
    pub fn of_camera(camera: &CameraDescription) -> ViewLimits {
        ViewLimits {
            range_min_m: camera.range_min_m,
            range_max_m: camera.range_max_m,
            max_incidence_rad: camera.max_incidence_deg.to_radians(),
        }
    }
}

impl Default for ViewLimits {
    /// The default robot's camera.
    fn default() -> Self {
        ViewLimits::of_camera(&RobotDescription::DEFAULT.camera)
    }
}

/// A depth frame as the evaluator reads it.
#[derive(Debug, Clone, Copy)]
pub struct FrameGeometry<'a> {
    /// The frame's intrinsics (its own depth range is not used: the limits are the evaluator's).
    pub pinhole: Pinhole,
    pub depth_m: &'a [f32],
    /// The camera's mount frame in the map frame, at the true pose.
    pub camera: Pose3,
}

#[derive(Debug, Clone)]
pub struct SurfaceCoverage {
    pub points: Vec<SurfacePoint>,
    pub seen: Vec<bool>,
    limits: ViewLimits,
}

#[derive(Debug, Clone, serde::Serialize, PartialEq)]
pub struct Coverage3d {
    pub n_points: usize,
    pub n_seen: usize,
    pub share_seen: f64,
    pub wall_share_seen: f64,
    pub furniture_top_share_seen: f64,
    /// The samples some reachable pose of the camera sees (see `observable::Oracle`), and the
    /// shares of them seen: 3D coverage over what can be covered at all.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n_observable: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub share_of_observable_seen: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall_share_of_observable_seen: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub furniture_top_share_of_observable_seen: Option<f64>,
}

impl SurfaceCoverage {
    /// Samples the environment's wall faces that border reachable free space, and its furniture
    /// tops.
    pub fn sample(env: &Environment, truth: &GroundTruthGrid, limits: ViewLimits) -> SurfaceCoverage {
        let mut points = Vec::new();
        for wall in &env.walls {
            let half_t = 0.5 * wall.thickness_m;
            for (a, b) in wall.segments() {
                let len = (b[0] - a[0]).hypot(b[1] - a[1]);
                if len < 1e-9 {
                    continue;
                }
                let (ux, uy) = ((b[0] - a[0]) / len, (b[1] - a[1]) / len);
                for side in [1.0, -1.0] {
                    let n = [-uy * side, ux * side];
                    let n_along = (len / STEP_M).floor() as usize;
                    for i in 0..=n_along {
                        let t = (i as f64 * STEP_M).min(len);
                        let base = [a[0] + ux * t + n[0] * half_t, a[1] + uy * t + n[1] * half_t];
                        let probe = [base[0] + n[0] * FACE_PROBE_M, base[1] + n[1] * FACE_PROBE_M];
                        if !truth.is_reachable_at(probe) {
                            continue;
                        }
                        let mut z = WALL_LOW_M;
                        while z < WALL_HIGH_M.min(wall.height_m) {
                            points.push(SurfacePoint {
                                position: [base[0], base[1], z],
                                normal: [n[0], n[1], 0.0],
                                kind: SurfaceKind::Wall,
                            });
                            z += STEP_M;
                        }
                    }
                }
            }
        }
        for f in &env.furniture {
            let fp = f.footprint();
            let (hx, hy) = (fp.half_extents[0], fp.half_extents[1]);
            let (s, c) = fp.yaw_rad.sin_cos();
            let nx = ((2.0 * hx) / STEP_M).floor().max(1.0) as usize;
            let ny = ((2.0 * hy) / STEP_M).floor().max(1.0) as usize;
            for i in 0..nx {
                for j in 0..ny {
                    let lx = -hx + (i as f64 + 0.5) * (2.0 * hx / nx as f64);
                    let ly = -hy + (j as f64 + 0.5) * (2.0 * hy / ny as f64);
                    let p = [fp.center[0] + c * lx - s * ly, fp.center[1] + s * lx + c * ly];
                    points.push(SurfacePoint {
                        position: [p[0], p[1], f.height_m],
                        normal: [0.0, 0.0, 1.0],
                        kind: SurfaceKind::FurnitureTop,
                    });
                }
            }
        }
        let seen = vec![false; points.len()];
        SurfaceCoverage { points, seen, limits }
    }

    /// Marks the samples a frame saw: in the image, within range, not behind what the depth
    /// image shows at that pixel, and at most the incidence limit from the surface normal.
    pub fn observe(&mut self, frame: &FrameGeometry) {
        let iso = frame.camera.to_nalgebra();
        let inv = iso.inverse();
        let eye = iso.translation.vector;
        let cos_max = self.limits.max_incidence_rad.cos();
        for (point, seen) in self.points.iter().zip(self.seen.iter_mut()) {
            if *seen {
                continue;
            }
            let p = nalgebra::Point3::new(point.position[0], point.position[1], point.position[2]);
            let m = inv * p;
            let optical = mount_to_optical([m.x, m.y, m.z]);
            let z = optical[2];
            if z < self.limits.range_min_m || z > self.limits.range_max_m {
                continue;
            }
            let Some([u, v, _]) = frame.pinhole.project(optical) else { continue };
            let (ui, vi) = (u.round(), v.round());
            if ui < 0.0 || vi < 0.0 || ui >= frame.pinhole.width as f64 || vi >= frame.pinhole.height as f64 {
                continue;
            }
            let Some(&d) = frame.depth_m.get(frame.pinhole.index(ui as usize, vi as usize)) else { continue };
            let d = f64::from(d);
            // Occluded when the image shows something clearly nearer; a surface sample lies on
            // the surface, so allow for depth noise and the pixel's footprint.
            if d <= 0.0 || d < z - (0.05 + 0.03 * z) {
                continue;
            }
            let to_eye = eye - p.coords;
            let dist = to_eye.norm();
            let n = nalgebra::Vector3::new(point.normal[0], point.normal[1], point.normal[2]);
            if dist <= 0.0 || to_eye.dot(&n) / dist < cos_max {
                continue;
            }
            *seen = true;
        }
    }

    /// The shares seen, over every sample and, given which samples are `observable`, over those.
    pub fn summary(&self, observable: Option<&[bool]>) -> Coverage3d {
        let share = |kind: Option<SurfaceKind>, only: Option<&[bool]>| {
            let sel: Vec<bool> = self
                .points
                .iter()
                .zip(&self.seen)
                .enumerate()
                .filter(|(i, (p, _))| {
                    kind.is_none_or(|k| p.kind == k) && only.is_none_or(|o| o.get(*i).copied().unwrap_or(false))
                })
                .map(|(_, (_, s))| *s)
                .collect();
            if sel.is_empty() { 0.0 } else { sel.iter().filter(|s| **s).count() as f64 / sel.len() as f64 }
        };
        Coverage3d {
            n_points: self.points.len(),
            n_seen: self.seen.iter().filter(|s| **s).count(),
            share_seen: share(None, None),
            wall_share_seen: share(Some(SurfaceKind::Wall), None),
            furniture_top_share_seen: share(Some(SurfaceKind::FurnitureTop), None),
            n_observable: observable.map(|o| o.iter().filter(|v| **v).count()),
            share_of_observable_seen: observable.map(|o| share(None, Some(o))),
            wall_share_of_observable_seen: observable.map(|o| share(Some(SurfaceKind::Wall), Some(o))),
            furniture_top_share_of_observable_seen: observable.map(|o| share(Some(SurfaceKind::FurnitureTop), Some(o))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_rgbd::{Rgbd, RgbdConfig};
    use vantage_world::World;

    fn geometry<'a>(frame: &vantage_rgbd::Frame, depth_m: &'a [f32]) -> FrameGeometry<'a> {
        FrameGeometry { pinhole: frame.pinhole(), depth_m, camera: frame.camera_pose }
    }

    #[test]
    fn a_frame_facing_a_wall_sees_its_points_and_none_behind_the_robot() {
        let env = Environment::builtin("A").expect("A");
        let truth = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
        let mut cov = SurfaceCoverage::sample(&env, &truth, ViewLimits::default());
        assert!(cov.points.len() > 1000, "{}", cov.points.len());
        let world = World::build(&env);
        let config = RgbdConfig { noise: vantage_rgbd::DepthNoise::NONE, ..RgbdConfig::default() };
        let mut rgbd = Rgbd::new(&config);
        let frame = rgbd.render(&world, &env.robot_start);
        cov.observe(&geometry(&frame, &frame.depth_m));
        let s = cov.summary(None);
        assert!(s.n_seen > 10, "one frame should see some surface: {s:?}");
        for (p, seen) in cov.points.iter().zip(&cov.seen) {
            if *seen {
                let r = env.robot_start;
                let ahead = (p.position[0] - r.x) * r.yaw.cos() + (p.position[1] - r.y) * r.yaw.sin();
                assert!(ahead > 0.0, "a point behind the camera was seen: {p:?}");
            }
        }
        // A frame without valid depth sees nothing.
        let mut fresh = SurfaceCoverage::sample(&env, &truth, ViewLimits::default());
        let blank = vec![0.0; frame.depth_m.len()];
        fresh.observe(&geometry(&frame, &blank));
        assert_eq!(fresh.summary(None).n_seen, 0);
    }

    #[test]
    fn the_camera_range_of_the_robot_description_sets_what_counts_as_seen() {
        let env = Environment::builtin("A").expect("A");
        let truth = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
        let world = World::build(&env);
        let config = RgbdConfig { noise: vantage_rgbd::DepthNoise::NONE, ..RgbdConfig::default() };
        let frame = Rgbd::new(&config).render(&world, &env.robot_start);
        let seen_with = |set: Option<&str>| {
            let mut launch = crate::launchfile::LaunchFile::load("mission").expect("mission");
            if let Some(set) = set {
                launch.set_from_arg(set).expect("set");
            }
            let robot = launch.check_configs().expect("valid");
            let mut cov = SurfaceCoverage::sample(&env, &truth, ViewLimits::of_camera(&robot.camera));
            cov.observe(&geometry(&frame, &frame.depth_m));
            cov.summary(None).n_seen
        };
        let default = seen_with(None);
        assert_eq!(
            ViewLimits::default(),
            ViewLimits { range_min_m: 0.5, range_max_m: 4.5, max_incidence_rad: 80f64.to_radians() }
        );
        let near = seen_with(Some("robot.camera.range_max_m=2"));
        assert!(near < default, "a 2 m camera range scores fewer points: {near} against {default}");
        let grazing = seen_with(Some("robot.camera.max_incidence_deg=30"));
        assert!(grazing < default, "a 30 degree incidence limit scores fewer points: {grazing} against {default}");
    }
}
