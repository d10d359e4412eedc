//! Surface tops: how high the surfaces around the coverage targets reach, as far as the camera's
//! depth frames have shown it, and where a tilting camera head must look up.
//!
//! The flat map says where a wall or a piece of furniture stands, not how tall it is. Each depth
//! frame adds its points: a cell keeps the highest point that fell into it (`top`) and how high
//! the upper edge of the view reached above the cell in the frames that put a point there
//! (`reach`: the camera's height plus the horizontal distance times the tangent of the upper
//! edge's elevation). A surface whose points stop short of what the view could see has a known
//! top (a 0.75 m table seen from 2 m by the camera at 1.2 m); a surface that still filled the
//! view's upper edge (a wall, a 1.6 m shelf) is *open*: something may stand on it, or it goes on
//! up, and a coverage viewpoint looks up at it with the head ([`up_tilt`]). With the paper's
//! fixed camera nothing is tracked and no surface is open.

use crate::CameraHead;
use crate::map::off_heading;
use vantage_grid::GridGeometry;
use vantage_robot::{Pinhole, optical_to_mount};

/// Heights are kept in steps of this, up to 255 steps (5.1 m); 0 is the floor or nothing seen.
const STEP_M: f64 = 0.02;

/// The camera of one frame, for the heights: where it is and how high its view reaches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewReach {
    /// The optical centre in the map frame (x, y, height above the floor).
    pub origin: [f64; 3],
    /// The elevation of the view's upper edge above the horizontal, radians.
    pub upper_edge_rad: f64,
}

impl ViewReach {
    /// How high the view's upper edge is at horizontal distance `d_m` from the camera.
    pub fn height_at(&self, d_m: f64) -> f64 {
        if self.upper_edge_rad >= std::f64::consts::FRAC_PI_2 - 1e-6 {
            return f64::INFINITY;
        }
        self.origin[2] + d_m * self.upper_edge_rad.tan()
    }
}

/// The tops of the surfaces seen so far, per cell of one grid geometry.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceTops {
    geometry: GridGeometry,
    top: Vec<u8>,
    reach: Vec<u8>,
    /// A top counts as seen when a view reached this many steps above it...
    margin_steps: u8,
    /// ...or this high.
    cap_steps: u8,
}

fn steps(h_m: f64) -> u8 {
    if h_m.is_nan() { 0 } else { (h_m / STEP_M).round().clamp(0.0, 255.0) as u8 }
}

impl SurfaceTops {
    /// Nothing seen on `geometry`; a top counts as seen once a view reached `margin_m` above it
    /// or `cap_m` high (nothing above that is looked for).
    pub fn new(geometry: GridGeometry, margin_m: f64, cap_m: f64) -> SurfaceTops {
        let n = geometry.n_cells();
        SurfaceTops {
            geometry,
            top: vec![0; n],
            reach: vec![0; n],
            margin_steps: steps(margin_m).max(1),
            cap_steps: steps(cap_m).max(1),
        }
    }

    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }

    /// Moves what was seen onto another grid geometry (the map was resized or moved); cells
    /// that fall together keep the highest of each.
    pub fn rebase(&mut self, geometry: GridGeometry) {
        if geometry == self.geometry {
            return;
        }
        let (margin_m, cap_m) = (f64::from(self.margin_steps) * STEP_M, f64::from(self.cap_steps) * STEP_M);
        let old = std::mem::replace(self, SurfaceTops::new(geometry, margin_m, cap_m));
        for i in 0..old.top.len() {
            if (old.top[i] > 0 || old.reach[i] > 0)
                && let Some(j) = geometry.world_to_index(old.geometry.index_center(i))
            {
                self.top[j] = self.top[j].max(old.top[i]);
                self.reach[j] = self.reach[j].max(old.reach[i]);
            }
        }
    }

    /// Takes the points of one frame (map frame) seen by `view`. Returns how many cells opened
    /// or closed.
    pub fn observe(&mut self, view: &ViewReach, points: impl IntoIterator<Item = [f64; 3]>) -> usize {
        let mut flipped = 0;
        for p in points {
            let Some(i) = self.geometry.world_to_index([p[0], p[1]]) else { continue };
            let was_open = self.is_open(i);
            let d = (p[0] - view.origin[0]).hypot(p[1] - view.origin[1]);
            self.top[i] = self.top[i].max(steps(p[2]));
            self.reach[i] = self.reach[i].max(steps(view.height_at(d)));
            flipped += usize::from(was_open != self.is_open(i));
        }
        flipped
    }

    /// How high a view must reach over a surface whose top is `top_m` for the top to count as
    /// seen: the margin above it, or the cap.
    pub fn needed_m(&self, top_m: f64) -> f64 {
        (top_m + f64::from(self.margin_steps) * STEP_M).min(f64::from(self.cap_steps) * STEP_M)
    }

    /// Whether the surface in cell `i` is open: a point above the floor fell in it, and no view
    /// that saw the cell reached the margin above its highest point, or the cap.
    pub fn is_open(&self, i: usize) -> bool {
        let top = self.top[i];
        let needed = (u16::from(top) + u16::from(self.margin_steps)).min(u16::from(self.cap_steps));
        top > 0 && u16::from(self.reach[i]) < needed
    }

    /// The highest point seen in cell `i`, metres (`None`: nothing above the floor).
    pub fn top_m(&self, i: usize) -> Option<f64> {
        (self.top[i] > 0).then(|| f64::from(self.top[i]) * STEP_M)
    }

    /// The highest open top within `m` cells (Chebyshev) of the cell holding `p`, metres; `None`
    /// when no surface there is open.
    pub fn open_top_near(&self, p: [f64; 2], m: i64) -> Option<f64> {
        let g = &self.geometry;
        let (c, r) = g.world_to_cell_unchecked(p);
        let mut best: Option<f64> = None;
        for rr in r - m..=r + m {
            for cc in c - m..=c + m {
                if g.contains(cc, rr) {
                    let i = g.index(cc as usize, rr as usize);
                    if self.is_open(i) {
                        let top = f64::from(self.top[i]) * STEP_M;
                        best = Some(best.map_or(top, |b: f64| b.max(top)));
                    }
                }
            }
        }
        best
    }
}

/// The depth points of a frame that can tell a surface's height: every `step`-th pixel in each
/// direction with a depth within the camera's range, in the camera's mount frame (x forward,
/// y left, z up) in whole millimetres, leaving out those on the floor (below one height step, with the camera
/// `height_m` high and tilted `tilt_down_rad`), which change no top. `depth_m` is row-major from
/// the top-left.
pub fn surface_points(
    depth_m: &[f32],
    pinhole: &Pinhole,
    height_m: f64,
    tilt_down_rad: f64,
    step: usize,
) -> Vec<[i16; 3]> {
    let (s, c) = tilt_down_rad.sin_cos();
    let mut points = Vec::new();
    for v in (0..pinhole.height).step_by(step.max(1)) {
        for u in (0..pinhole.width).step_by(step.max(1)) {
            let z = f64::from(depth_m.get(v * pinhole.width + u).copied().unwrap_or(0.0));
            if !(z >= pinhole.range_min_m.max(1e-6) && z <= pinhole.range_max_m) {
                continue;
            }
            let p = optical_to_mount(pinhole.back_project(u as f64, v as f64, z));
            // Pitched down by the tilt about the mount's y axis.
            let above_floor = height_m - s * p[0] + c * p[2];
            if above_floor >= STEP_M {
                points.push(p.map(|x| (x * 1000.0).round().clamp(-32767.0, 32767.0) as i16));
            }
        }
    }
    points
}

/// The camera head's tilt (radians below the horizontal, within `range_rad`) for a view that
/// looks up at open surfaces: its upper edge reaches `look_up_to_m` at the nearest of them,
/// `d_min_m` away (and so at all farther ones), seen from a camera at `camera_height_m`; rounded
/// up to a whole 5 degrees, so that the view stays put while the surfaces it is for change by a
/// few centimetres. When even the head's most upward tilt does not reach that high, that tilt.
pub fn up_tilt(d_min_m: f64, camera_height_m: f64, vfov_rad: f64, look_up_to_m: f64, range_rad: [f64; 2]) -> f64 {
    let edge = (look_up_to_m - camera_height_m).atan2(d_min_m.max(1e-3));
    let tilt = 0.5 * vfov_rad - edge;
    ((tilt / UP_TILT_STEP_RAD).floor() * UP_TILT_STEP_RAD).clamp(range_rad[0], range_rad[1])
}

/// Up tilts are multiples of this (5 degrees).
const UP_TILT_STEP_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// The tilt (radians below the horizontal, within `range_rad`) that puts a point `height_m`
/// high at horizontal distance `d_m` in the middle of the view of a camera at `camera_height_m`.
pub fn aim_tilt(d_m: f64, height_m: f64, camera_height_m: f64, range_rad: [f64; 2]) -> f64 {
    (camera_height_m - height_m).atan2(d_m.max(1e-3)).clamp(range_rad[0], range_rad[1])
}

/// For each of `headings` from `from`, the head's tilt aimed at the points in its sector
/// (`sector_rad` wide): the mean of [`aim_tilt`] over them (the nearest point by bearing when
/// none lies in it). `points` are (position, height) pairs; with none, or a head that does not
/// tilt, the rest tilt.
pub fn aim_tilts(
    from: [f64; 2],
    headings: &[f64],
    points: &[([f64; 2], f64)],
    sector_rad: f64,
    head: &CameraHead,
) -> Vec<f64> {
    let aimed = |&(p, z): &([f64; 2], f64)| {
        let d = (p[0] - from[0]).hypot(p[1] - from[1]);
        aim_tilt(d, z, head.height_m, head.range_rad)
    };
    let off = |h: f64, p: [f64; 2]| off_heading(from, h, p);
    headings
        .iter()
        .map(|&h| {
            if points.is_empty() || head.range_rad[1] <= head.range_rad[0] {
                return head.rest_rad;
            }
            let inside: Vec<f64> =
                points.iter().filter(|(p, _)| off(h, *p) <= 0.5 * sector_rad + 1e-9).map(aimed).collect();
            if inside.is_empty() {
                let nearest = points.iter().min_by(|a, b| off(h, a.0).total_cmp(&off(h, b.0)));
                return nearest.map_or(head.rest_rad, aimed);
            }
            inside.iter().sum::<f64>() / inside.len() as f64
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry() -> GridGeometry {
        GridGeometry { resolution_m: 0.05, origin: [0.0, 0.0], width: 100, height: 100 }
    }

    /// A wall face at x = 3 m from y = 1 to 4 m, `height_m` tall, as the points a frame from
    /// the origin at 1.2 m sees of it up to its view's upper edge.
    fn wall_points(view: &ViewReach, height_m: f64) -> Vec<[f64; 3]> {
        let mut points = Vec::new();
        for k in 0..60 {
            let y = 1.0 + 0.05 * f64::from(k);
            let d = (3.0f64 - view.origin[0]).hypot(y - view.origin[1]);
            let up_to = height_m.min(view.height_at(d));
            let mut z = 0.0;
            while z <= up_to {
                points.push([3.0, y, z]);
                z += 0.04;
            }
        }
        points
    }

    #[test]
    fn a_low_surface_closes_and_a_tall_one_stays_open_until_a_view_reaches_over_it() {
        let mut tops = SurfaceTops::new(geometry(), 0.1, 3.0);
        // The default camera: 1.2 m high, 20 degrees down, 45 degree vertical field: the upper
        // edge 2.5 degrees up reaches about 1.33 m at 3 m.
        let rest = ViewReach { origin: [0.0, 2.0, 1.2], upper_edge_rad: 2.5f64.to_radians() };
        let cell = geometry().world_to_index([3.0, 2.5]).unwrap();
        tops.observe(&rest, wall_points(&rest, 0.75));
        assert!(!tops.is_open(cell), "a 0.75 m table seen whole");
        let mut tops = SurfaceTops::new(geometry(), 0.1, 3.0);
        tops.observe(&rest, wall_points(&rest, 2.5));
        assert!(tops.is_open(cell), "a 2.5 m wall filled the view's upper edge");
        let top = tops.open_top_near([3.0, 2.5], 1).unwrap();
        assert!((top - 1.32).abs() < 0.05, "{top}");
        // The head tilted 30 degrees up: its upper edge at 52.5 degrees is far above 2.5 m at 3 m.
        let up = ViewReach { origin: [0.0, 2.0, 1.2], upper_edge_rad: 52.5f64.to_radians() };
        assert!(tops.observe(&up, wall_points(&up, 2.5)) > 0, "cells closed");
        assert!(!tops.is_open(cell));
        assert!((tops.top_m(cell).unwrap() - 2.5).abs() < 0.05);
        assert_eq!(tops.open_top_near([3.0, 2.5], 1), None);
        // Looked at up to 2 m only: a view that reached 2 m closes a 2.5 m wall.
        let mut capped = SurfaceTops::new(geometry(), 0.1, 2.0);
        capped.observe(&rest, wall_points(&rest, 2.5));
        assert!(capped.is_open(cell));
        let half_up = ViewReach { origin: [0.0, 2.0, 1.2], upper_edge_rad: 15f64.to_radians() };
        capped.observe(&half_up, wall_points(&half_up, 2.5));
        assert!(!capped.is_open(cell), "1.2 m + 3 m x tan 15 degrees = 2.0 m");
    }

    #[test]
    fn surface_points_leave_out_the_floor_and_what_is_out_of_range() {
        let pinhole = Pinhole::from_fov(4, 4, 1.0, 1.0, [0.5, 4.5]);
        // Rows 0-1 see a wall 2 m ahead, rows 2-3 the floor, one pixel nothing.
        let (h, tilt): (f64, f64) = (1.2, 0.35);
        let mut depth = vec![0.0f32; 16];
        for u in 0..4 {
            depth[u] = 2.0;
            depth[4 + u] = 2.0;
            for v in 2..4 {
                // The floor's z-depth for this pixel: the ray's drop per unit depth, pitched.
                let r = pinhole.ray(u as f64, v as f64);
                let (s, c) = tilt.sin_cos();
                let drop = r[1] * c + s;
                depth[v * 4 + u] = (h / drop) as f32;
            }
        }
        depth[5] = 9.0;
        let points = surface_points(&depth, &pinhole, h, tilt, 1);
        assert_eq!(points.len(), 7, "{points:?}");
        assert!(points.iter().all(|p| p[0] == 2000), "the wall at a z-depth of 2 m");
        assert_eq!(surface_points(&depth, &pinhole, h, tilt, 2).len(), 2);
    }

    #[test]
    fn floor_points_and_cells_outside_the_grid_change_nothing() {
        let mut tops = SurfaceTops::new(geometry(), 0.1, 3.0);
        let view = ViewReach { origin: [1.0, 1.0, 1.2], upper_edge_rad: 0.0 };
        tops.observe(&view, [[2.0, 2.0, 0.001], [-3.0, 1.0, 1.2], [1.0, 99.0, 2.0]]);
        assert!((0..geometry().n_cells()).all(|i| !tops.is_open(i) && tops.top_m(i).is_none()));
    }

    #[test]
    fn rebasing_keeps_the_tops_in_place() {
        let mut tops = SurfaceTops::new(geometry(), 0.1, 3.0);
        let view = ViewReach { origin: [0.0, 2.0, 1.2], upper_edge_rad: 0.0 };
        tops.observe(&view, [[3.0, 2.0, 1.2]]);
        assert!(tops.open_top_near([3.0, 2.0], 0).is_some());
        let moved = GridGeometry { resolution_m: 0.05, origin: [-2.0, -1.0], width: 200, height: 150 };
        tops.rebase(moved);
        assert_eq!(tops.geometry(), &moved);
        assert_eq!(tops.open_top_near([3.0, 2.0], 0), Some(1.2));
    }

    #[test]
    fn tilts_follow_the_heights_within_the_head_range() {
        let range = [(-30f64).to_radians(), 45f64.to_radians()];
        let vfov = 45f64.to_radians();
        // Up to 2 m from 1 m away: the upper edge at 38.7 degrees, the tilt 16.2 degrees up,
        // 20 in whole steps; from 0.5 m the head's limit.
        let t = up_tilt(1.0, 1.2, vfov, 2.0, range);
        assert!((t.to_degrees() + 20.0).abs() < 1e-9, "{}", t.to_degrees());
        assert_eq!(up_tilt(0.5, 1.2, vfov, 2.0, range), range[0]);
        // From 4 m the view hardly tilts: the edge 11.3 degrees up, the tilt 11.2 down, 10 in steps.
        assert!((up_tilt(4.0, 1.2, vfov, 2.0, range).to_degrees() - 10.0).abs() < 1e-9);
        // Aiming: an object on the floor 1.2 m away is 45 degrees down; one at 1.2 m straight ahead.
        assert!((aim_tilt(1.2, 0.0, 1.2, range) - 45f64.to_radians()).abs() < 1e-9);
        assert_eq!(aim_tilt(2.0, 1.2, 1.2, range), 0.0);
        assert_eq!(aim_tilt(0.5, 3.0, 1.2, range), range[0]);
        // The fixed camera: one tilt.
        let fixed = [0.35, 0.35];
        assert_eq!(up_tilt(3.0, 1.2, vfov, 2.0, fixed), 0.35);
    }

    #[test]
    fn each_heading_aims_at_its_own_objects() {
        let head = CameraHead { height_m: 1.2, vfov_rad: 0.785, rest_rad: 0.35, range_rad: [-0.52, 0.785] };
        // A cup on a 1.6 m shelf 2 m east (aimed up), a ball on the floor 2 m north (aimed down).
        let objects = [([2.0, 0.0], 1.7), ([0.0, 2.0], 0.1)];
        let headings = [0.0, std::f64::consts::FRAC_PI_2, std::f64::consts::PI];
        let t = aim_tilts([0.0, 0.0], &headings, &objects, 0.9, &head);
        assert!((t[0] - (-0.5f64).atan2(2.0)).abs() < 1e-9, "{t:?}");
        assert!((t[1] - 1.1f64.atan2(2.0)).abs() < 1e-9, "{t:?}");
        // No object in the third sector: the nearest by bearing (north, then east by index).
        assert!((t[2] - t[1]).abs() < 1e-9 || (t[2] - t[0]).abs() < 1e-9);
        let fixed = CameraHead { range_rad: [0.35, 0.35], ..head };
        assert_eq!(aim_tilts([0.0, 0.0], &headings, &objects, 0.9, &fixed), vec![0.35; 3]);
        assert_eq!(aim_tilts([0.0, 0.0], &headings, &[], 0.9, &head), vec![0.35; 3]);
    }
}
