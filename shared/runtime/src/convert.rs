//! Conversions between message fields and the libraries' types, so that each process's
//! `node.rs` stays a thin loop.

use vantage_geometry::{Pose2, Pose3};
use vantage_grid::{Grid, GridGeometry};
use vantage_msg::{
    DepthFrame, MAX_GRID_CELLS, MAX_VIEWPOINT_HEADINGS, OccupancyGrid, Pose2Msg, Viewpoint, ViewpointKind,
};
use vantage_robot::Pinhole;

pub fn pose_from_msg(p: &Pose2Msg) -> Pose2 {
    Pose2::new(p.x_m, p.y_m, p.yaw_rad)
}

pub fn pose_to_msg(p: &Pose2) -> Pose2Msg {
    Pose2Msg { x_m: p.x, y_m: p.y, yaw_rad: p.yaw }
}

/// The camera's mount frame (x forward, y left, z up) in the map frame, for a robot at `robot`
/// and the mount a depth frame carries. Consumers pass their *estimated* pose.
pub fn camera_pose(frame: &DepthFrame, robot: &Pose2) -> Pose3 {
    Pose3::sensor_on_robot(
        robot,
        f64::from(frame.mount_x_m),
        f64::from(frame.mount_z_m),
        f64::from(frame.tilt_down_rad),
    )
}

/// The pinhole camera of a depth frame: its intrinsics and depth range, as the frame carries
/// them. Every consumer of depth frames reads them through this one conversion.
pub fn pinhole_from_msg(frame: &DepthFrame) -> Pinhole {
    Pinhole {
        width: frame.width as usize,
        height: frame.height as usize,
        fx: f64::from(frame.fx),
        fy: f64::from(frame.fy),
        cx: f64::from(frame.cx),
        cy: f64::from(frame.cy),
        range_min_m: f64::from(frame.range_min_m),
        range_max_m: f64::from(frame.range_max_m),
    }
}

/// The grid of an `OccupancyGrid` message, copied out of shared memory.
pub fn grid_from_msg(m: &OccupancyGrid) -> Grid<i8> {
    let geometry = GridGeometry::new(m.resolution_m, [m.origin_x_m, m.origin_y_m], m.width as usize, m.height as usize);
    Grid { geometry, cells: m.cells().to_vec() }
}

/// Writes a grid into a message. Fails when the grid has more cells than the message holds.
pub fn grid_to_msg(grid: &Grid<i8>, m: &mut OccupancyGrid) -> Result<(), String> {
    let n = grid.cells.len();
    if n > MAX_GRID_CELLS || n != grid.geometry.n_cells() {
        return Err(format!(
            "a {} x {} grid does not fit the message's {MAX_GRID_CELLS} cells",
            grid.geometry.width, grid.geometry.height
        ));
    }
    m.resolution_m = grid.geometry.resolution_m;
    m.origin_x_m = grid.geometry.origin[0];
    m.origin_y_m = grid.geometry.origin[1];
    m.width = grid.geometry.width as u32;
    m.height = grid.geometry.height as u32;
    m.cells[..n].copy_from_slice(&grid.cells);
    Ok(())
}

/// A viewpoint message from its parts: the generator's viewpoints and the planner's tour stops
/// both go through here. `views` are (heading, tilt) pairs. Views and objects beyond the
/// message's `MAX_VIEWPOINT_HEADINGS` are dropped; `n_targets` is the number of coverage
/// targets it sees (0 where unknown).
pub fn viewpoint_to_msg(
    id: u32,
    kind: ViewpointKind,
    position: [f64; 2],
    views: impl IntoIterator<Item = (f32, f32)>,
    object_ids: &[u32],
    n_targets: u32,
) -> Viewpoint {
    let mut v =
        Viewpoint { id, kind: kind.code(), x_m: position[0], y_m: position[1], n_targets, ..Default::default() };
    let mut n_headings = 0u8;
    for ((heading, tilt), (h, t)) in v.headings_rad.iter_mut().zip(v.tilts_down_rad.iter_mut()).zip(views) {
        (*heading, *tilt) = (h, t);
        n_headings += 1;
    }
    v.n_headings = n_headings;
    let n_objects = object_ids.len().min(MAX_VIEWPOINT_HEADINGS);
    v.object_ids[..n_objects].copy_from_slice(&object_ids[..n_objects]);
    v.n_objects = n_objects as u8;
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_round_trip() {
        let p = Pose2::new(1.0, -2.0, 0.5);
        assert_eq!(pose_from_msg(&pose_to_msg(&p)), p);
    }

    #[test]
    fn viewpoint_parts_beyond_the_message_capacity_are_dropped() {
        let headings: Vec<f32> = (0..20).map(|k| k as f32 * 0.1).collect();
        let objects: Vec<u32> = (100..120).collect();
        let views = headings.iter().map(|h| (*h, -h));
        let v = viewpoint_to_msg(7, ViewpointKind::Verification, [1.5, -2.0], views, &objects, 3);
        assert_eq!((v.id, v.kind(), v.x_m, v.y_m, v.n_targets), (7, Ok(ViewpointKind::Verification), 1.5, -2.0, 3));
        assert_eq!(usize::from(v.n_headings), MAX_VIEWPOINT_HEADINGS);
        assert_eq!(usize::from(v.n_objects), MAX_VIEWPOINT_HEADINGS);
        assert_eq!(v.headings_rad[..], headings[..MAX_VIEWPOINT_HEADINGS]);
        assert_eq!(v.tilts_down_rad[3], -headings[3]);
        assert_eq!(v.object_ids[..], objects[..MAX_VIEWPOINT_HEADINGS]);
        let short = viewpoint_to_msg(1, ViewpointKind::Coverage, [0.0, 0.0], [(0.5, 0.2)], &[], 0);
        assert_eq!((short.n_headings, short.n_objects, short.headings_rad[1]), (1, 0, 0.0));
    }
}
