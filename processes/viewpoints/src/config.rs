//! The generator's configuration: paper values as defaults, every one configurable from TOML.

use crate::ViewpointError;
use serde::{Deserialize, Serialize};
use vantage_robot::RobotDescription;

/// The default robot, whose values the defaults below take.
const ROBOT: RobotDescription = RobotDescription::DEFAULT;

/// Everything the viewpoint generators read. Unknown keys are errors; missing keys take the
/// defaults below (the paper's values where the paper gives one). The thresholds, the camera's
/// range, field of view and incidence limit, the radius and the path margin are the robot
/// description's ([`ViewpointConfig::apply_robot`]), not keys of the process's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViewpointConfig {
    /// Occupancy values at or below this are free (ROS default 25 of 100).
    #[serde(skip)]
    pub free_at: i8,
    /// Occupancy values at or above this are occupied (ROS default 65); values in between and
    /// negative values are unknown.
    #[serde(skip)]
    pub occupied_at: i8,

    /// th_d: frontier cells whose centres are at most this far apart belong to one cluster.
    pub cluster_distance_m: f64,
    /// th_n: a frontier cluster is kept when it has more than this many cells.
    pub min_cluster_cells: usize,
    /// Unknown cells 8-adjacent to an occupied cell do not make frontiers (not in the paper).
    /// They are mostly the inside of walls, which the laser never sees but reaches through the
    /// gaps grazing rays leave in a wall's face; counted, they make frontiers that no viewpoint
    /// can close, and exploration never completes. Off: the paper's plain definition.
    pub ignore_unknown_at_walls: bool,
    /// A connected unknown region (after the rule above) smaller than this that does not reach
    /// the map's edge does not make frontiers either (not in the paper): it is the inside of a
    /// piece of furniture, whose faces the laser sees but never its inside. 0 keeps them all.
    pub min_unknown_region_m2: f64,

    /// Informative regions: known free space within this distance of the free-space boundary.
    pub informative_band_m: f64,
    /// The camera's measurable range (planar distance to a target).
    #[serde(skip)]
    pub camera_range_min_m: f64,
    #[serde(skip)]
    pub camera_range_max_m: f64,
    /// The camera's horizontal field of view: a coverage viewpoint's headings are sectors of at
    /// most this width.
    #[serde(skip)]
    pub camera_hfov_deg: f64,
    /// A target is seen only when the angle between the line of sight and its normal is at
    /// most this.
    #[serde(skip)]
    pub max_incidence_deg: f64,
    /// Headings are chosen so that every target lies at least this far inside the field of view.
    pub heading_margin_deg: f64,
    /// The camera head (`robot.camera`): the camera's height, its vertical field of view, its
    /// rest tilt and the tilts it can take (both the rest tilt for the fixed camera), radians
    /// below the horizontal.
    #[serde(skip)]
    pub camera: CameraHead,
    /// With a tilting head, a surface's top counts as seen once a frame's view reached this far
    /// above its highest point (see `heights`)...
    pub top_margin_m: f64,
    /// ...or this high: what stands higher is not looked for. Until then its targets are not
    /// covered and their viewpoints look up. 2 m: the tops of shelves and what stands on them
    /// (objects on 1.8 m furniture reach about 2.1 m, and a view that reaches 2 m above the
    /// shelf's edge sees over it); from 1 m away the head sees a wall up to 2.3 m.
    pub look_up_to_m: f64,
    /// Every this many pixels of a depth frame, in each direction, go into the surface tops.
    pub depth_sample_step: usize,

    /// The robot's radius.
    #[serde(skip)]
    pub robot_radius_m: f64,
    /// Paths, reachability and the skeleton keep the robot's centre farther than the radius plus
    /// this from obstacles (not in the paper). It is the navigator's inflation margin: with less,
    /// the generator offers viewpoints beyond gaps the navigator will not drive through (a door
    /// first seen at a grazing angle), and the robot leaves for other work when it finds out.
    #[serde(skip)]
    pub path_margin_m: f64,
    /// Extra clearance (beyond the radius) a coverage or verification viewpoint keeps from
    /// obstacles.
    pub viewpoint_margin_m: f64,

    /// Auxiliary coverage candidates sampled at random (seeded): half in the informative band,
    /// half on the skeleton.
    pub n_auxiliary: usize,
    /// Sampled candidates keep at least this distance from every other candidate.
    pub candidate_spacing_m: f64,
    /// The most targeted candidates added for targets no other candidate sees (placed along
    /// the target's normal); 0 disables them.
    pub n_repair_max: usize,

    /// th_f: V_c is regenerated when the free area grew by more than this since the last
    /// generation.
    pub free_area_growth_m2: f64,
    /// V_c is also regenerated when exploration becomes complete: the first time, and again
    /// only when the free area grew by more than this since the last generation (not in the
    /// paper). A frontier that flickers open and shut along a wall would otherwise reshuffle
    /// V_c each time it shuts. 0 regenerates on every completion.
    pub recompletion_growth_m2: f64,
    /// A target counts as covered when the camera saw a target cell within this distance of it
    /// (not in the paper; the grid's cell, 0.05 m, is the least). As the map refines, the free
    /// edge along a wall moves by a few cells (grazing laser rays fill in the cells in front of
    /// it over many scans), and the new edge cell stands for the surface the camera saw.
    pub coverage_match_m: f64,
    /// While exploring, when the free area grew by more than this since the last V_c generation
    /// or extension, V_c is extended: the targets that no current coverage viewpoint is for get
    /// viewpoints of their own, and the current ones stay (not in the paper; 0 disables it).
    /// With th_f alone a room the robot explores gets its viewpoints only once 100 m² more are
    /// known, when the robot has left it, and the integrated strategies came back for every
    /// room: on D (twelve rooms on a ring corridor) int-geo drove 14-17% farther than seq-geo.
    pub incremental_growth_m2: f64,
    /// The generator process publishes only coverage viewpoints with at least this many targets
    /// (not in the paper): after the first covers, regenerations find a few cells here and there
    /// that the map added along walls already seen, and a trip across the building for each is
    /// what made missions long. Their targets count as uncoverable. 1 keeps every viewpoint.
    pub min_targets_per_viewpoint: usize,

    /// Camera frames taken while the robot drives count as coverage (not in the paper, which
    /// measures at its viewpoints). Off: only frames taken while the robot stands (turning in
    /// place is standing) cover targets.
    pub cover_while_driving: bool,

    /// Run the exact set-cover solver after the greedy one and use its cover when it finishes.
    pub exact_solver: bool,
    /// The exact solver gives up (and the greedy cover is used) on reduced instances with more
    /// rows (distinct target visibility patterns) or more candidates than this...
    pub exact_max_rows: usize,
    pub exact_max_sets: usize,
    /// ...or after this many branch-and-bound nodes in total.
    pub exact_node_budget: u64,

    /// Seed of the auxiliary sampling.
    pub seed: u64,

    /// A verification viewpoint is at least this far from the object (the camera is tilted
    /// down and cannot see low objects closer; never below the camera's minimum range).
    pub verify_min_distance_m: f64,
    /// A verification viewpoint lies at least this far inside the object's verification distance
    /// (not in the paper): the navigator stops a little short of a goal and the object's estimated
    /// position is off by some centimetres, and a viewpoint on the disk's rim then verifies
    /// nothing. On D (seed 1) a chair stayed unverified from 4.05 m against its 4 m.
    pub verify_inside_m: f64,
    /// The line of sight to an object may cross occupied cells over at most this length at its
    /// end: the object stands on a table or shelf whose edge the 1.2 m high camera looks over.
    pub object_los_slack_m: f64,
}

impl Default for ViewpointConfig {
    fn default() -> Self {
        ViewpointConfig {
            free_at: ROBOT.occupancy.free_at,
            occupied_at: ROBOT.occupancy.occupied_at,
            cluster_distance_m: 0.25,
            min_cluster_cells: 13,
            ignore_unknown_at_walls: true,
            min_unknown_region_m2: 3.0,
            informative_band_m: 1.0,
            camera_range_min_m: ROBOT.camera.range_min_m,
            camera_range_max_m: ROBOT.camera.range_max_m,
            camera_hfov_deg: ROBOT.camera.hfov_deg,
            max_incidence_deg: ROBOT.camera.max_incidence_deg,
            heading_margin_deg: 2.0,
            camera: CameraHead::of(&ROBOT),
            top_margin_m: 0.1,
            look_up_to_m: 2.0,
            depth_sample_step: 4,
            robot_radius_m: ROBOT.body.radius_m,
            path_margin_m: ROBOT.body.clearance_margin_m,
            viewpoint_margin_m: 0.1,
            n_auxiliary: 200,
            candidate_spacing_m: 0.5,
            n_repair_max: 120,
            free_area_growth_m2: 100.0,
            recompletion_growth_m2: 5.0,
            coverage_match_m: 0.15,
            incremental_growth_m2: 25.0,
            min_targets_per_viewpoint: 8,
            cover_while_driving: true,
            exact_solver: true,
            exact_max_rows: 20_000,
            exact_max_sets: 4_000,
            exact_node_budget: 50_000,
            seed: 0,
            verify_min_distance_m: 0.8,
            verify_inside_m: 0.3,
            object_los_slack_m: 0.6,
        }
    }
}

/// The camera's head as the viewpoints plan it (see `ViewpointConfig::camera`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraHead {
    pub height_m: f64,
    pub vfov_rad: f64,
    pub rest_rad: f64,
    pub range_rad: [f64; 2],
}

impl CameraHead {
    pub fn of(robot: &RobotDescription) -> CameraHead {
        CameraHead {
            height_m: robot.camera.height_m,
            vfov_rad: robot.camera.vfov_rad(),
            rest_rad: robot.camera.tilt_down_rad(),
            range_rad: robot.camera.tilt_range_rad(),
        }
    }
}

impl Default for CameraHead {
    fn default() -> Self {
        CameraHead::of(&ROBOT)
    }
}

impl ViewpointConfig {
    /// Takes the occupancy thresholds, the camera's range, field of view and incidence limit,
    /// the radius and the clearance margin (the navigator's inflation margin) from the robot
    /// description.
    pub fn apply_robot(&mut self, robot: &RobotDescription) {
        self.free_at = robot.occupancy.free_at;
        self.occupied_at = robot.occupancy.occupied_at;
        self.camera_range_min_m = robot.camera.range_min_m;
        self.camera_range_max_m = robot.camera.range_max_m;
        self.camera_hfov_deg = robot.camera.hfov_deg;
        self.max_incidence_deg = robot.camera.max_incidence_deg;
        self.robot_radius_m = robot.body.radius_m;
        self.path_margin_m = robot.body.clearance_margin_m;
        self.camera = CameraHead::of(robot);
    }

    /// Checks that the values make sense together.
    pub fn validate(&self) -> Result<(), ViewpointError> {
        let bad = |what: &str| Err(ViewpointError::Config(what.to_string()));
        if !(0 <= self.free_at && self.free_at < self.occupied_at && self.occupied_at <= 100) {
            return bad("thresholds must satisfy 0 <= free_at < occupied_at <= 100");
        }
        let positive = [
            ("cluster_distance_m", self.cluster_distance_m),
            ("informative_band_m", self.informative_band_m),
            ("camera_range_max_m", self.camera_range_max_m),
            ("camera_hfov_deg", self.camera_hfov_deg),
            ("robot_radius_m", self.robot_radius_m),
            ("free_area_growth_m2", self.free_area_growth_m2),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return bad(&format!("{name} must be positive and finite, got {v}"));
            }
        }
        let non_negative = [
            ("camera_range_min_m", self.camera_range_min_m),
            ("heading_margin_deg", self.heading_margin_deg),
            ("path_margin_m", self.path_margin_m),
            ("viewpoint_margin_m", self.viewpoint_margin_m),
            ("candidate_spacing_m", self.candidate_spacing_m),
            ("verify_min_distance_m", self.verify_min_distance_m),
            ("verify_inside_m", self.verify_inside_m),
            ("object_los_slack_m", self.object_los_slack_m),
            ("min_unknown_region_m2", self.min_unknown_region_m2),
            ("recompletion_growth_m2", self.recompletion_growth_m2),
            ("coverage_match_m", self.coverage_match_m),
            ("incremental_growth_m2", self.incremental_growth_m2),
            ("top_margin_m", self.top_margin_m),
        ];
        if !(self.look_up_to_m > 0.0 && self.look_up_to_m <= 5.0) {
            return bad(&format!("look_up_to_m must be in (0, 5], got {}", self.look_up_to_m));
        }
        for (name, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(&format!("{name} must be non-negative and finite, got {v}"));
            }
        }
        if self.depth_sample_step == 0 {
            return bad("depth_sample_step must be at least 1");
        }
        if self.camera_range_min_m >= self.camera_range_max_m {
            return bad("camera_range_min_m must be below camera_range_max_m");
        }
        if !(self.max_incidence_deg > 0.0 && self.max_incidence_deg <= 90.0) {
            return bad("max_incidence_deg must be in (0, 90]");
        }
        if self.camera_hfov_deg > 360.0 || 2.0 * self.heading_margin_deg >= self.camera_hfov_deg {
            return bad("camera_hfov_deg must be at most 360 and wider than twice heading_margin_deg");
        }
        Ok(())
    }

    /// The clearance paths keep from obstacles: the radius plus the path margin.
    pub fn path_clearance_m(&self) -> f64 {
        self.robot_radius_m + self.path_margin_m
    }

    /// The clearance a viewpoint keeps from obstacles: the radius plus the viewpoint margin (and
    /// never less than the path clearance, since a viewpoint must be reachable).
    pub fn viewpoint_clearance_m(&self) -> f64 {
        (self.robot_radius_m + self.viewpoint_margin_m).max(self.path_clearance_m())
    }

    /// Whether the camera tilts: surface tops are tracked and viewpoints plan tilts.
    pub fn tilting(&self) -> bool {
        self.camera.range_rad[1] > self.camera.range_rad[0]
    }

    /// [`ViewpointConfig::coverage_match_m`] in cells of `resolution_m` (at least 1).
    pub fn coverage_match_cells(&self, resolution_m: f64) -> usize {
        ((self.coverage_match_m / resolution_m + 1e-6).floor() as usize).max(1)
    }

    /// The width of one heading sector: the field of view less the margin on both sides.
    pub fn sector_width_rad(&self) -> f64 {
        (self.camera_hfov_deg - 2.0 * self.heading_margin_deg).to_radians()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers_values_and_valid() {
        let c = ViewpointConfig::default();
        assert_eq!((c.cluster_distance_m, c.min_cluster_cells), (0.25, 13));
        assert_eq!((c.informative_band_m, c.max_incidence_deg, c.free_area_growth_m2), (1.0, 80.0, 100.0));
        assert_eq!((c.camera_range_min_m, c.camera_range_max_m, c.camera_hfov_deg), (0.5, 4.5, 58.0));
        c.validate().expect("defaults are valid");
    }

    #[test]
    fn toml_overrides_defaults_and_unknown_keys_are_errors() {
        let c: ViewpointConfig = toml::from_str("min_cluster_cells = 20\nseed = 7").expect("valid");
        assert_eq!((c.min_cluster_cells, c.seed, c.cluster_distance_m), (20, 7, 0.25));
        let e = toml::from_str::<ViewpointConfig>("th_n = 20").expect_err("unknown key");
        assert!(e.to_string().contains("th_n"), "{e}");
    }

    #[test]
    fn bad_values_are_reported_by_name() {
        let c = ViewpointConfig { robot_radius_m: -1.0, ..ViewpointConfig::default() };
        let e = c.validate().expect_err("negative radius");
        assert!(e.to_string().contains("robot_radius_m"), "{e}");
        let c = ViewpointConfig { free_at: 70, ..ViewpointConfig::default() };
        let e = c.validate().expect_err("free above occupied");
        assert!(e.to_string().contains("free_at < occupied_at"), "{e}");
        let c = ViewpointConfig { camera_range_min_m: 5.0, ..ViewpointConfig::default() };
        let e = c.validate().expect_err("the minimum range above the maximum");
        assert!(e.to_string().contains("camera_range_min_m must be below camera_range_max_m"), "{e}");
    }
}
