//! Conversions between message fields and the libraries' types, so that each process's
//! `node.rs` stays a thin loop.

use vantage_geometry::{Pose2, Pose3};
use vantage_grid::{Grid, GridGeometry};
use vantage_msg::{DepthFrame, MAX_GRID_CELLS, OccupancyGrid, Pose2Msg};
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_round_trip() {
        let p = Pose2::new(1.0, -2.0, 0.5);
        assert_eq!(pose_from_msg(&pose_to_msg(&p)), p);
    }
}
