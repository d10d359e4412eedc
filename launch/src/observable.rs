//! The honest denominators of the scores: what this robot can reach and what its camera can see
//! at all, from ground truth.
//!
//! - **Reachable**: the cells where the robot's centre may stand with its planning clearance
//!   (the robot description's radius plus margin), connected to the start as the planners connect
//!   cells (8-neighbours, no corner cutting), and the floor its body sweeps from them (every free
//!   cell within the clearance of such a centre). A closet behind a door narrower than twice the
//!   clearance is free floor, but not reachable.
//! - **Observable**: a surface sample or an object is observable when some reachable centre,
//!   sampled every [`POSE_STEP_M`], puts the camera (its height, mount and one of the tilts its
//!   head can take; the robot turns to face the sample, so the horizontal field of view never
//!   excludes it) where the sample lies within the vertical field of view, within the depth
//!   range, within the incidence limit, and with nothing in between (a ray cast against the
//!   world). For the paper's fixed camera, walls above about 1.4 m and the tops of tall furniture
//!   are not observable; the default tilting head sees them: what no pose can see does not count
//!   against the planner.
//!
//! Decides only; the report writer converts.

use crate::surfaces::SurfacePoint;
use vantage_grid::{GridGeometry, dijkstra, distance_transform};
use vantage_robot::RobotDescription;
use vantage_world::{Environment, GroundTruthGrid, World};

/// Candidate robot positions for the observability oracle are the reachable centres on this
/// lattice, metres.
pub const POSE_STEP_M: f64 = 0.25;

/// Where the robot can be, on the ground-truth raster.
#[derive(Debug, Clone)]
pub struct Reach {
    pub geometry: GridGeometry,
    /// Cells where the robot's centre may stand, connected to the start.
    pub centres: Vec<bool>,
    /// Free cells within the clearance of a reachable centre: the floor the robot reaches.
    pub floor: Vec<bool>,
}

impl Reach {
    /// With the planning clearance `clearance_m` (radius plus margin), from the environment's
    /// start (or the nearest cell with that clearance within 1 m, when the start itself is too
    /// close to a wall).
    pub fn new(truth: &GroundTruthGrid, env: &Environment, clearance_m: f64) -> Reach {
        let geometry = GridGeometry::new(truth.resolution_m, truth.origin, truth.width, truth.height);
        let clearance = distance_transform(&geometry, &truth.occupied);
        // The same tolerance as the grid crate's inflation: a cell at exactly the clearance is blocked.
        let limit = clearance_m + 1e-6;
        let passable: Vec<bool> =
            truth.reachable.iter().zip(&clearance).map(|(r, d)| *r && f64::from(*d) > limit).collect();
        let start = [env.robot_start.x, env.robot_start.y];
        let centres = match nearest(&geometry, &passable, start, 1.0) {
            Some(s) => dijkstra(&geometry, &passable, &[s], None).iter().map(|d| d.is_finite()).collect(),
            None => vec![false; geometry.n_cells()],
        };
        let to_centre = distance_transform(&geometry, &centres);
        let floor = truth.reachable.iter().zip(&to_centre).map(|(r, d)| *r && f64::from(*d) <= limit).collect();
        Reach { geometry, centres, floor }
    }

    /// The reachable floor, m².
    pub fn floor_m2(&self) -> f64 {
        let r = self.geometry.resolution_m;
        self.floor.iter().filter(|f| **f).count() as f64 * r * r
    }

    /// True when the point lies on a cell of the reachable floor.
    pub fn is_floor_at(&self, p: [f64; 2]) -> bool {
        self.geometry.world_to_cell(p).is_some_and(|(c, r)| self.floor[self.geometry.index(c, r)])
    }

    /// The reachable centres on the [`POSE_STEP_M`] lattice, as map-frame points.
    fn lattice(&self) -> Vec<[f64; 2]> {
        let k = ((POSE_STEP_M / self.geometry.resolution_m).round() as usize).max(1);
        (0..self.geometry.n_cells())
            .filter(|&i| self.centres[i])
            .filter(|&i| {
                let (c, r) = self.geometry.cell(i);
                c % k == 0 && r % k == 0
            })
            .map(|i| self.geometry.index_center(i))
            .collect()
    }
}

/// The cell of `passable` nearest to `p` within `radius_m`.
fn nearest(g: &GridGeometry, passable: &[bool], p: [f64; 2], radius_m: f64) -> Option<usize> {
    (0..g.n_cells())
        .filter(|&i| passable[i])
        .map(|i| {
            let q = g.index_center(i);
            ((q[0] - p[0]).hypot(q[1] - p[1]), i)
        })
        .filter(|(d, _)| *d <= radius_m)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, i)| i)
}

/// The camera's geometry as the oracle uses it.
#[derive(Debug, Clone, Copy)]
struct Camera {
    height_m: f64,
    mount_x_m: f64,
    /// The tilts the head can take, radians below the horizontal (one for a fixed camera).
    tilt_range_rad: [f64; 2],
    half_vfov_rad: f64,
    range_min_m: f64,
    range_max_m: f64,
    cos_max_incidence: f64,
}

/// Which samples some reachable pose of the robot's camera sees.
#[derive(Debug)]
pub struct Oracle<'a> {
    world: &'a World,
    camera: Camera,
    poses: Vec<[f64; 2]>,
}

impl<'a> Oracle<'a> {
    pub fn new(world: &'a World, reach: &Reach, robot: &RobotDescription) -> Oracle<'a> {
        let c = &robot.camera;
        let camera = Camera {
            height_m: c.height_m,
            mount_x_m: c.mount_x_m,
            tilt_range_rad: c.tilt_range_rad(),
            half_vfov_rad: 0.5 * c.vfov_deg.to_radians(),
            range_min_m: c.range_min_m,
            range_max_m: c.range_max_m,
            cos_max_incidence: c.max_incidence_deg.to_radians().cos(),
        };
        Oracle { world, camera, poses: reach.lattice() }
    }

    /// True when some reachable pose sees `point` (with outward normal `normal`).
    pub fn sees(&self, point: [f64; 3], normal: [f64; 3]) -> bool {
        let cam = &self.camera;
        // The camera never sees farther horizontally than its range plus its mount offset.
        let steepest = cam.tilt_range_rad[0].abs().max(cam.tilt_range_rad[1].abs());
        let reach_m = cam.range_max_m / steepest.cos().max(1e-3) + cam.mount_x_m.abs();
        self.poses.iter().any(|c| {
            let (dx, dy) = (point[0] - c[0], point[1] - c[1]);
            let d = dx.hypot(dy);
            if d > reach_m || d < 1e-9 {
                return false;
            }
            // Facing the sample: the camera sits its mount offset along the bearing.
            let eye = [c[0] + cam.mount_x_m * dx / d, c[1] + cam.mount_x_m * dy / d, cam.height_m];
            let v = [point[0] - eye[0], point[1] - eye[1], point[2] - eye[2]];
            let horizontal = v[0].hypot(v[1]);
            // The head tilts to bring the sample as near the middle of the view as it can.
            let elevation = v[2].atan2(horizontal);
            let tilt = (-elevation).clamp(cam.tilt_range_rad[0], cam.tilt_range_rad[1]);
            if (elevation + tilt).abs() > cam.half_vfov_rad {
                return false;
            }
            let z = horizontal * tilt.cos() - v[2] * tilt.sin();
            if z < cam.range_min_m || z > cam.range_max_m {
                return false;
            }
            let dist = (horizontal * horizontal + v[2] * v[2]).sqrt();
            let facing = -(v[0] * normal[0] + v[1] * normal[1] + v[2] * normal[2]) / dist;
            if facing < cam.cos_max_incidence {
                return false;
            }
            let dir = [v[0] / dist, v[1] / dist, v[2] / dist];
            // The evaluator's occlusion tolerance (a sample lies on the surface it belongs to).
            let tolerance = 0.05 + 0.03 * z;
            self.world.cast_ray(eye, dir, dist).is_none_or(|hit| hit.distance_m >= dist - tolerance)
        })
    }

    /// The observable surface samples.
    pub fn surfaces(&self, points: &[SurfacePoint]) -> Vec<bool> {
        points.iter().map(|p| self.sees(p.position, p.normal)).collect()
    }

    /// The observable objects, in the environment's order: some pose sees the centre of the
    /// object's top or of one of its four sides.
    pub fn objects(&self, env: &Environment) -> Vec<bool> {
        env.objects
            .iter()
            .map(|o| {
                let [cx, cy] = o.center;
                let (s, c) = o.yaw_rad.sin_cos();
                let (hx, hy) = (0.5 * o.size[0], 0.5 * o.size[1]);
                let mid = o.base_z_m + 0.5 * o.size[2];
                let top = ([cx, cy, o.base_z_m + o.size[2]], [0.0, 0.0, 1.0]);
                let sides = [(hx, 0.0, c, s), (-hx, 0.0, -c, -s), (0.0, hy, -s, c), (0.0, -hy, s, -c)]
                    .map(|(lx, ly, nx, ny)| ([cx + c * lx - s * ly, cy + s * lx + c * ly, mid], [nx, ny, 0.0]));
                std::iter::once(top).chain(sides).any(|(p, n)| self.sees(p, n))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surfaces::{SurfaceCoverage, SurfaceKind, ViewLimits};

    fn a() -> (Environment, GroundTruthGrid, World) {
        let env = Environment::builtin("A").expect("A");
        let truth = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
        let world = World::build(&env);
        (env, truth, world)
    }

    #[test]
    fn the_reachable_floor_shrinks_with_the_clearance_and_never_exceeds_the_connected_free_floor() {
        let (env, truth, _) = a();
        let robot = RobotDescription::DEFAULT;
        let bare = Reach::new(&truth, &env, robot.body.radius_m);
        let planned = Reach::new(&truth, &env, robot.clearance_m());
        // Clearances a few cells apart (a half-cell apart, the floor, which reaches the clearance
        // around the centres, may grow by a ring of cells while the centres shrink by none).
        let wider = Reach::new(&truth, &env, 0.4);
        let wide = Reach::new(&truth, &env, 1.0);
        assert!(wider.floor_m2() <= bare.floor_m2() + 1e-9 && wide.floor_m2() < wider.floor_m2());
        for r in [&bare, &planned] {
            assert!(r.floor_m2() <= truth.free_area_m2() + 1e-9);
        }
        assert!(planned.floor_m2() > 0.8 * truth.free_area_m2(), "{} of {}", planned.floor_m2(), truth.free_area_m2());
        assert!(planned.is_floor_at([env.robot_start.x, env.robot_start.y]));
        // A clearance no room has leaves nothing reachable.
        assert_eq!(Reach::new(&truth, &env, 10.0).floor_m2(), 0.0);
    }

    #[test]
    fn high_wall_samples_are_observable_only_for_a_camera_that_looks_up() {
        let (env, truth, world) = a();
        let mut robot = RobotDescription::DEFAULT;
        robot.camera.head.enabled = false;
        let reach = Reach::new(&truth, &env, robot.clearance_m());
        let oracle = Oracle::new(&world, &reach, &robot);
        let cov = SurfaceCoverage::sample(&env, &truth, ViewLimits::default());
        let observable = oracle.surfaces(&cov.points);
        let share = |low: f64, high: f64| {
            let sel: Vec<bool> = cov
                .points
                .iter()
                .zip(&observable)
                .filter(|(p, _)| p.kind == SurfaceKind::Wall && p.position[2] >= low && p.position[2] < high)
                .map(|(_, o)| *o)
                .collect();
            sel.iter().filter(|o| **o).count() as f64 / sel.len().max(1) as f64
        };
        // The camera at 1.2 m, tilted 20° down with a 45° vertical field: its upper edge rises
        // 2.5°, so within 4.5 m nothing above about 1.4 m.
        assert_eq!(share(1.5, 2.0), 0.0);
        assert!(share(0.1, 1.0) > 0.9, "{}", share(0.1, 1.0));
        // Tilted up by the robot description, the high samples come into view.
        let mut up = robot;
        up.camera.tilt_down_deg = -10.0;
        let oracle_up = Oracle::new(&world, &reach, &up);
        assert!(cov.points.iter().any(|p| p.position[2] >= 1.5 && oracle_up.sees(p.position, p.normal)));
        // The default head tilts 30° up and 45° down: most of the walls, high and low.
        let head = Oracle::new(&world, &reach, &RobotDescription::DEFAULT);
        let seen = |lo: f64, hi: f64| {
            let sel: Vec<&SurfacePoint> = cov
                .points
                .iter()
                .filter(|p| p.kind == SurfaceKind::Wall && p.position[2] >= lo && p.position[2] < hi)
                .collect();
            sel.iter().filter(|p| head.sees(p.position, p.normal)).count() as f64 / sel.len().max(1) as f64
        };
        assert!(seen(1.5, 2.0) > 0.8 && seen(0.1, 1.0) > 0.9, "{} {}", seen(1.5, 2.0), seen(0.1, 1.0));
    }

    #[test]
    fn every_object_of_a_is_observable_and_one_sealed_in_furniture_height_is_not() {
        let (env, truth, world) = a();
        let robot = RobotDescription::DEFAULT;
        let reach = Reach::new(&truth, &env, robot.clearance_m());
        let oracle = Oracle::new(&world, &reach, &robot);
        assert!(oracle.objects(&env).iter().all(|o| *o), "{:?}", oracle.objects(&env));
        // An object lifted to 2.5 m is out of every view of the fixed camera, not of the head's;
        // one lifted to 8 m out of both.
        let mut lifted = env.clone();
        lifted.objects[0].base_z_m = 2.5;
        let world = World::build(&lifted);
        let mut fixed = robot;
        fixed.camera.head.enabled = false;
        assert!(!Oracle::new(&world, &reach, &fixed).objects(&lifted)[0]);
        assert!(Oracle::new(&world, &reach, &robot).objects(&lifted)[0]);
        lifted.objects[0].base_z_m = 8.0;
        let world = World::build(&lifted);
        assert!(!Oracle::new(&world, &reach, &robot).objects(&lifted)[0]);
    }
}
