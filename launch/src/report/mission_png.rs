//! `mission.png`: the end of a mission drawn in the manner of the paper's Figs. 8 and 9.
//!
//! Colours: free white, occupied black, unknown grey (the thresholds of `map.pgm`); the robot's
//! path red (the SLAM estimate when there was one, else the ground truth); the objects of the
//! final object map purple squares, pale while unverified; the viewpoints of the last viewpoint
//! sets yellow dots; the tour targets the robot reached blue dots; the current target a
//! yellow dot inside a green circle. Only the known part of the grid is drawn, with a margin.

use crate::recorder::{GridSnapshot, Recording};
use std::path::Path;
use vantage_grid::occupancy::{self, CellState, classify};
use vantage_grid::{Grid, GridGeometry};
use vantage_msg::ObjectFlags;
use vantage_viewpoints::Image;

type Rgb = [u8; 3];
pub const FREE: Rgb = [255, 255, 255];
pub const OCCUPIED: Rgb = [0, 0, 0];
pub const UNKNOWN: Rgb = [150, 150, 150];
pub const PATH: Rgb = [220, 0, 0];
pub const OBJECT_VERIFIED: Rgb = [130, 0, 180];
pub const OBJECT_UNVERIFIED: Rgb = [210, 160, 240];
pub const VIEWPOINT: Rgb = [235, 200, 0];
pub const VISITED: Rgb = [0, 70, 255];
pub const TARGET_RING: Rgb = [0, 170, 0];

/// Cells of known grid drawn around the known part.
const MARGIN_CELLS: usize = 10;
/// The larger side of the image is about this many pixels (at 1 to 4 pixels a cell).
const TARGET_SIDE_PX: usize = 1600;
const MAX_SCALE: usize = 4;
/// The largest side of the area drawn around the path when the grid has no cells.
const MAX_CANVAS_CELLS: usize = 2 * TARGET_SIDE_PX;
/// The cell size of the area drawn when the grid has none.
const FALLBACK_RESOLUTION_M: f64 = 0.05;
/// Sizes on the map, metres.
const PATH_HALF_WIDTH_M: f64 = 0.015;
const DOT_RADIUS_M: f64 = 0.1;
const TARGET_RING_RADIUS_M: f64 = 0.3;
const OBJECT_HALF_SIZE_M: f64 = 0.08;

/// An object of the final object map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PictureObject {
    pub position_m: [f64; 2],
    pub verified: bool,
}

/// What `mission.png` shows, in map coordinates.
#[derive(Debug, Clone)]
pub struct MissionPicture<'a> {
    pub grid: &'a GridSnapshot,
    pub path_m: Vec<[f64; 2]>,
    pub objects: Vec<PictureObject>,
    /// The viewpoints of the last viewpoint sets.
    pub viewpoints_m: &'a [[f64; 2]],
    /// The tour targets the robot reached (see `recorder::VisitedViewpoint`).
    pub visited_m: Vec<[f64; 2]>,
    pub target_m: Option<[f64; 2]>,
}

impl<'a> MissionPicture<'a> {
    /// The picture of a run, if it had a planner (a tour arrived) and a grid.
    pub fn from_recording(rec: &'a Recording) -> Option<Self> {
        let grid = rec.grid.as_ref().filter(|_| rec.tour_seen)?;
        let estimated: Vec<[f64; 2]> = rec.rows.iter().filter_map(|r| r.estimate).map(|p| [p.x_m, p.y_m]).collect();
        let path_m = if estimated.is_empty() {
            rec.rows.iter().map(|r| [r.ground_truth.x_m, r.ground_truth.y_m]).collect()
        } else {
            estimated
        };
        let objects = rec
            .objects
            .iter()
            .flatten()
            .map(|o| PictureObject {
                position_m: [o.position_m[0], o.position_m[1]],
                verified: ObjectFlags::from_bits_truncate(o.flags).contains(ObjectFlags::VERIFIED),
            })
            .collect();
        Some(MissionPicture {
            grid,
            path_m,
            objects,
            viewpoints_m: rec.viewpoints.as_ref().map_or(&[], |v| v.viewpoints_m.as_slice()),
            visited_m: rec.visited.iter().map(|v| v.position_m).collect(),
            target_m: rec.target_m,
        })
    }

    /// The part of the map the picture shows: the known part of the grid with a margin, or,
    /// when the grid has no cells yet (a run that stopped before SLAM mapped anything), an
    /// unknown area around what else there is to draw.
    fn canvas(&self) -> Grid<i8> {
        let g = self.grid;
        if g.width > 0 && g.height > 0 && g.cells.len() == g.width * g.height {
            let full = Grid {
                geometry: GridGeometry::new(g.resolution_m, g.origin, g.width, g.height),
                cells: g.cells.clone(),
            };
            return vantage_viewpoints::crop_to_known(&full, MARGIN_CELLS);
        }
        let resolution_m =
            if g.resolution_m.is_finite() && g.resolution_m > 0.0 { g.resolution_m } else { FALLBACK_RESOLUTION_M };
        let points: Vec<[f64; 2]> = (self.path_m.iter().copied())
            .chain(self.objects.iter().map(|o| o.position_m))
            .chain(self.viewpoints_m.iter().copied())
            .chain(self.visited_m.iter().copied())
            .chain(self.target_m)
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points.iter().chain(points.is_empty().then_some(&g.origin)) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        // The margin on every side; the far corner at most MAX_CANVAS_CELLS from the near one.
        let margin_m = MARGIN_CELLS as f64 * resolution_m;
        let min = [lo[0] - margin_m, lo[1] - margin_m];
        let max_side_m = MAX_CANVAS_CELLS as f64 * resolution_m;
        let max = [(hi[0] + margin_m).min(min[0] + max_side_m), (hi[1] + margin_m).min(min[1] + max_side_m)];
        Grid::new(GridGeometry::covering(min, max, resolution_m), occupancy::UNKNOWN)
    }

    /// Draws the picture.
    pub fn render(&self) -> Image {
        let known = self.canvas();
        let geo = known.geometry;
        let s = (TARGET_SIDE_PX / geo.width.max(geo.height).max(1)).clamp(1, MAX_SCALE);
        let mut img = Image::new(geo.width * s, geo.height * s);
        let thresholds = vantage_slam::MapThresholds::default();
        for (i, v) in known.cells.iter().enumerate() {
            let c = match classify(*v, thresholds.free_at, thresholds.occupied_at) {
                CellState::Free => FREE,
                CellState::Occupied => OCCUPIED,
                CellState::Unknown => UNKNOWN,
            };
            let (col, row) = geo.cell(i);
            for dy in 0..s {
                for dx in 0..s {
                    img.put((col * s + dx) as i64, ((geo.height - 1 - row) * s + dy) as i64, c);
                }
            }
        }
        // The pixel of a map point; image rows from the top.
        let px = |p: [f64; 2]| {
            let x = (p[0] - geo.origin[0]) / geo.resolution_m * s as f64;
            let y = (p[1] - geo.origin[1]) / geo.resolution_m * s as f64;
            (x.floor() as i64, (geo.height * s) as i64 - 1 - y.floor() as i64)
        };
        let radius = |m: f64| (m / geo.resolution_m * s as f64).round() as i64;
        let path_r = radius(PATH_HALF_WIDTH_M);
        for pair in self.path_m.windows(2) {
            vantage_grid::trace_line(px(pair[0]), px(pair[1]), |x, y| {
                img.disk(x, y, path_r, PATH);
                true
            });
        }
        let half = radius(OBJECT_HALF_SIZE_M).max(1);
        for o in &self.objects {
            let (x, y) = px(o.position_m);
            let c = if o.verified { OBJECT_VERIFIED } else { OBJECT_UNVERIFIED };
            for dy in -half..=half {
                for dx in -half..=half {
                    img.put(x + dx, y + dy, c);
                }
            }
        }
        let dot = radius(DOT_RADIUS_M).max(1);
        for &v in self.viewpoints_m {
            let (x, y) = px(v);
            img.disk(x, y, dot, VIEWPOINT);
        }
        for &v in &self.visited_m {
            let (x, y) = px(v);
            img.disk(x, y, dot, VISITED);
        }
        if let Some(t) = self.target_m {
            let (x, y) = px(t);
            img.disk(x, y, dot, VIEWPOINT);
            let ring = radius(TARGET_RING_RADIUS_M).max(dot + 2);
            for r in ring - s as i64..=ring {
                img.circle(x, y, r, TARGET_RING);
            }
        }
        img
    }

    /// Draws the picture and writes it to `path` as a PNG (a temporary file, then a rename).
    pub fn write_png(&self, path: &Path) -> anyhow::Result<()> {
        Ok(self.render().write_png(path)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recorder::{TrajectoryRow, ViewpointsSummary, VisitedViewpoint};
    use vantage_grid::occupancy;
    use vantage_msg::{MapObject, Pose2Msg, ViewpointKind};

    /// A 6 x 4 m room seen whole inside a larger unknown grid: its walls occupied, a strip of
    /// its east side unknown.
    fn room() -> GridSnapshot {
        let (width, height) = (160, 120);
        let mut cells = vec![occupancy::UNKNOWN; width * height];
        for r in 20..=100 {
            for c in 20..=140 {
                let wall = r == 20 || r == 100 || c == 20 || c == 140;
                cells[r * width + c] = if wall {
                    occupancy::OCCUPIED
                } else if c > 120 {
                    occupancy::UNKNOWN
                } else {
                    occupancy::FREE
                };
            }
        }
        GridSnapshot { resolution_m: 0.05, origin: [-1.0, -1.0], width, height, cells, free_area_m2: 0.0, version: 1 }
    }

    fn row(tick: u64, x: f64, y: f64, estimate: bool) -> TrajectoryRow {
        let pose = Pose2Msg { x_m: x, y_m: y, yaw_rad: 0.0 };
        TrajectoryRow {
            tick,
            stamp_ns: tick * 50_000_000,
            time_s: tick as f64 * 0.05,
            ground_truth: Pose2Msg { y_m: y + 1.0, ..pose },
            odometry: None,
            estimate: estimate.then_some(pose),
        }
    }

    fn recording() -> Recording {
        Recording {
            // An L-shaped path: east along y = 1, then north along x = 3.
            rows: (0..=40)
                .map(|k| {
                    row(k, 0.5 + 2.5 * (k.min(20) as f64 / 20.0), 1.0 + 2.0 * (k.max(20) - 20) as f64 / 20.0, true)
                })
                .collect(),
            grid: Some(room()),
            tour_seen: true,
            viewpoints: Some(ViewpointsSummary { viewpoints_m: vec![[4.5, 2.5], [1.0, 2.5]], ..Default::default() }),
            visited: vec![VisitedViewpoint {
                target_seq: 1,
                kind: Some(ViewpointKind::Coverage),
                position_m: [1.5, 0.5],
                time_s: 3.0,
            }],
            target_m: Some([4.5, 2.5]),
            objects: Some(vec![
                MapObject { position_m: [2.0, 2.0, 0.5], flags: ObjectFlags::VERIFIED.bits(), ..Default::default() },
                MapObject { position_m: [1.0, 1.5, 0.5], ..Default::default() },
            ]),
            ..Default::default()
        }
    }

    #[test]
    fn mission_picture_draws_map_path_viewpoints_target_and_objects() {
        let rec = recording();
        let pic = MissionPicture::from_recording(&rec).expect("a picture");
        assert_eq!(pic.path_m.len(), 41, "the estimate, not the ground truth");
        assert_eq!(pic.path_m[0], [0.5, 1.0]);
        let img = pic.render();
        // The known part (cells 20..=140 x 20..=100) and 10 cells each side, at 1600 / 141 = 11
        // clamped to 4 pixels a cell.
        assert_eq!((img.width, img.height), (141 * 4, 101 * 4));
        let has = |c: Rgb| img.rgb.chunks(3).any(|p| p == c);
        for c in [FREE, OCCUPIED, UNKNOWN, PATH, OBJECT_VERIFIED, OBJECT_UNVERIFIED, VIEWPOINT, VISITED, TARGET_RING] {
            assert!(has(c), "{c:?} missing");
        }
        // A map point's pixel: the crop starts at cell 10, i.e. x = y = -0.5 m; rows from the top.
        let pixel = |p: [f64; 2]| {
            let x = ((p[0] + 0.5) / 0.05 * 4.0).floor() as usize;
            let y = img.height - 1 - ((p[1] + 0.5) / 0.05 * 4.0).floor() as usize;
            img.pixel(x, y)
        };
        assert_eq!(pixel([2.5, 1.0]), PATH);
        assert_eq!(pixel([3.0, 2.0]), PATH);
        assert_eq!(pixel([1.5, 0.5]), VISITED);
        assert_eq!(pixel([1.0, 2.5]), VIEWPOINT);
        assert_eq!(pixel([4.5, 2.5]), VIEWPOINT);
        assert_eq!(pixel([4.5 + 0.29, 2.5]), TARGET_RING);
        assert_eq!(pixel([2.0, 2.0]), OBJECT_VERIFIED);
        assert_eq!(pixel([0.5, 3.0]), FREE);
        assert_eq!(pixel([5.5, 1.0]), UNKNOWN);
        assert_eq!(pixel([0.02, 3.0]), OCCUPIED);
    }

    #[test]
    fn mission_picture_falls_back_to_the_ground_truth_and_needs_a_tour_and_a_grid() {
        let mut rec = recording();
        for r in &mut rec.rows {
            r.estimate = None;
        }
        let pic = MissionPicture::from_recording(&rec).expect("a picture");
        assert_eq!(pic.path_m[0], [0.5, 2.0]);
        rec.tour_seen = false;
        assert!(MissionPicture::from_recording(&rec).is_none(), "no planner, no picture");
        rec.tour_seen = true;
        rec.grid = None;
        assert!(MissionPicture::from_recording(&rec).is_none(), "no grid, no picture");
    }

    /// The grid SLAM publishes before it has mapped anything: no cells at all.
    fn empty_grid() -> GridSnapshot {
        GridSnapshot { resolution_m: 0.05, origin: [0.0, 0.0], width: 0, height: 0, ..Default::default() }
    }

    #[test]
    fn mission_picture_of_an_empty_map_draws_the_rest_on_unknown_ground() {
        let mut rec = recording();
        rec.grid = Some(empty_grid());
        let pic = MissionPicture::from_recording(&rec).expect("a picture");
        let img = pic.render();
        // Everything drawn lies in x 0.5..4.5 m, y 0.5..3 m: with the 0.5 m margin the canvas
        // starts at the origin, at 4 pixels a cell.
        assert!(img.width >= 100 * 4 && img.height >= 70 * 4, "{} x {}", img.width, img.height);
        let pixel = |p: [f64; 2]| {
            img.pixel((p[0] / 0.05 * 4.0).floor() as usize, img.height - 1 - (p[1] / 0.05 * 4.0).floor() as usize)
        };
        assert_eq!(pixel([2.5, 1.0]), PATH);
        assert_eq!(pixel([1.0, 2.5]), VIEWPOINT);
        assert_eq!(pixel([1.5, 0.5]), VISITED);
        assert_eq!(pixel([2.0, 2.0]), OBJECT_VERIFIED);
        assert_eq!(pixel([0.1, 3.3]), UNKNOWN);
        assert!(!img.rgb.chunks(3).any(|p| p == FREE || p == OCCUPIED), "no map, no free or occupied cells");
        let dir = std::env::temp_dir().join(format!("vantage-mission-png-empty-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        pic.write_png(&dir.join("mission.png")).expect("an empty map is drawn too");
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn mission_picture_with_nothing_to_draw_is_an_unknown_square_around_the_origin() {
        let rec = Recording { grid: Some(empty_grid()), tour_seen: true, ..Default::default() };
        let img = MissionPicture::from_recording(&rec).expect("a picture").render();
        // 10 cells of margin each side of the origin at 4 pixels a cell.
        assert_eq!((img.width, img.height), (80, 80));
        assert!(img.rgb.chunks(3).all(|p| p == UNKNOWN));
    }

    #[test]
    fn mission_picture_of_a_one_cell_map_shows_that_cell() {
        let mut rec = recording();
        let mut grid = empty_grid();
        (grid.width, grid.height, grid.cells) = (1, 1, vec![occupancy::FREE]);
        rec.grid = Some(grid);
        let img = MissionPicture::from_recording(&rec).expect("a picture").render();
        assert_eq!((img.width, img.height), (4, 4));
        assert_eq!(img.pixel(0, 3), FREE);
    }

    #[test]
    fn mission_png_is_a_valid_png_and_a_failure_names_the_file() {
        let rec = recording();
        let pic = MissionPicture::from_recording(&rec).expect("a picture");
        let dir = std::env::temp_dir().join(format!("vantage-mission-png-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("mission.png");
        pic.write_png(&path).expect("written");
        let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).expect("open")));
        let mut reader = decoder.read_info().expect("a valid png");
        assert_eq!((reader.info().width, reader.info().height), (141 * 4, 101 * 4));
        let mut buf = vec![0; reader.output_buffer_size().expect("size")];
        let frame = reader.next_frame(&mut buf).expect("decoded");
        assert_eq!(buf[..frame.buffer_size()], pic.render().rgb[..], "the file holds the rendered image");
        let left: Vec<_> = std::fs::read_dir(&dir).expect("list").map(|e| e.expect("entry").file_name()).collect();
        assert_eq!(left.len(), 1, "{left:?}");
        let missing = dir.join("no-such-dir").join("mission.png");
        let message = format!("{:#}", pic.write_png(&missing).expect_err("no folder"));
        assert!(message.contains("no-such-dir/mission.png"), "{message}");
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
