//! Inspection: every generator run on one map, drawn as a PNG in the manner of the paper's
//! Figs. 4, 5 and 7.
//!
//! Colours: free white, occupied black, unknown grey; informative band green tint; frontier
//! cells orange (cells of dropped clusters pale orange); skeleton thin blue, junctions dark blue;
//! candidates yellow; chosen V_c red with thin pink lines to the targets each is responsible
//! for; uncoverable targets purple; V_e magenta; low-confidence objects light blue, their
//! verification disks cyan outlines, V_v cyan with lines to their objects; the robot orange-red.

use crate::coverage::{CoverageLayers, coverage_layers};
use crate::frontier::{frontier_cells, frontiers};
use crate::{
    CoverageResult, CoverageTargets, FrontierCluster, Generator, GeneratorInput, LowConfidenceObject, MapView,
    ObjectReport, PublishedSets, ViewpointConfig, ViewpointError, ViewpointKind,
};
use std::path::Path;
use vantage_geometry::Pose2;
use vantage_grid::Grid;

/// Everything [`draw_png`] draws.
#[derive(Debug, Clone)]
pub struct InspectionLayers {
    /// The map as the generator sees it (cropped to its known part).
    pub view: MapView,
    pub robot: [f64; 2],
    pub frontier_cells: Vec<usize>,
    pub clusters: Vec<FrontierCluster>,
    pub coverage_layers: CoverageLayers,
    pub targets: CoverageTargets,
    /// The V_c generation behind the published V_c: candidates, solver figures, uncoverable
    /// targets.
    pub coverage: Option<CoverageResult>,
    /// The objects still to verify.
    pub objects: Vec<LowConfidenceObject>,
    /// What the generator publishes.
    pub sets: PublishedSets,
}

impl InspectionLayers {
    /// The published viewpoints of one kind.
    pub fn viewpoints(&self, kind: ViewpointKind) -> impl Iterator<Item = &crate::Viewpoint> {
        self.sets.viewpoints.iter().filter(move |v| v.kind == kind)
    }
}

/// What a run's generator publishes when it gets `grid` with the robot at `robot` and these
/// objects: one [`Generator`] step, and, when the free area is under th_f (so the paper's
/// trigger does not fire), a regeneration of V_c and V_v. Nothing is covered yet.
pub fn inspect(
    grid: &Grid<i8>,
    objects: &[ObjectReport],
    robot: [f64; 2],
    cfg: &ViewpointConfig,
) -> Result<InspectionLayers, ViewpointError> {
    let mut generator = Generator::new(cfg)?;
    let input = GeneratorInput {
        grid: Some(grid.clone()),
        objects: Some(objects.to_vec()),
        robot: Some(Pose2 { x: robot[0], y: robot[1], yaw: 0.0 }),
        ..GeneratorInput::default()
    };
    let mut out = generator.step(&input)?;
    if generator.last_coverage().is_none() {
        out = generator.regenerate(robot)?;
    }
    let sets = out.sets.ok_or(ViewpointError::Mismatch("a step with a new grid publishes"))?;
    let (Some(cropped), Some(view), Some(targets)) = (generator.grid(), generator.view(), generator.targets()) else {
        return Err(ViewpointError::Mismatch("a step with a new grid keeps it"));
    };
    Ok(InspectionLayers {
        view: view.clone(),
        robot,
        frontier_cells: frontier_cells(cropped, cfg),
        clusters: frontiers(cropped, cfg),
        coverage_layers: coverage_layers(view, cfg),
        targets: targets.clone(),
        coverage: generator.last_coverage().cloned(),
        objects: generator.low_confidence().to_vec(),
        sets,
    })
}

/// An RGB image, drawn in by the inspection and by the launcher's `mission.png`.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    /// Row-major from the top, 3 bytes a pixel.
    pub rgb: Vec<u8>,
}

type Rgb = [u8; 3];
const WHITE: Rgb = [255, 255, 255];
const BLACK: Rgb = [0, 0, 0];
const GREY: Rgb = [150, 150, 150];
const BAND: Rgb = [196, 236, 196];
const FRONTIER: Rgb = [255, 140, 0];
const FRONTIER_DROPPED: Rgb = [255, 205, 150];
const SKELETON: Rgb = [70, 110, 255];
const JUNCTION: Rgb = [0, 0, 160];
const CANDIDATE: Rgb = [235, 200, 0];
const COVER_LINE: Rgb = [255, 170, 170];
const VC: Rgb = [220, 0, 0];
const UNCOVERABLE: Rgb = [150, 0, 200];
const VE: Rgb = [230, 0, 230];
const OBJECT: Rgb = [120, 190, 255];
const DISK: Rgb = [0, 190, 210];
const VV: Rgb = [0, 200, 220];
const ROBOT: Rgb = [255, 69, 0];

impl Image {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Image {
        Image { width, height, rgb: vec![0; width * height * 3] }
    }

    pub fn pixel(&self, x: usize, y: usize) -> Rgb {
        let k = (y * self.width + x) * 3;
        [self.rgb[k], self.rgb[k + 1], self.rgb[k + 2]]
    }

    /// Sets one pixel; pixels outside the image are ignored.
    pub fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let k = (y as usize * self.width + x as usize) * 3;
            self.rgb[k..k + 3].copy_from_slice(&c);
        }
    }

    /// A filled disk of radius `r` pixels.
    pub fn disk(&mut self, x: i64, y: i64, r: i64, c: Rgb) {
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    self.put(x + dx, y + dy, c);
                }
            }
        }
    }

    /// A circle outline of radius `r` pixels.
    pub fn circle(&mut self, x: i64, y: i64, r: i64, c: Rgb) {
        let n = (8 * r).max(16);
        for k in 0..n {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            self.put(x + (r as f64 * a.cos()).round() as i64, y + (r as f64 * a.sin()).round() as i64, c);
        }
    }

    /// A one-pixel line from `a` to `b`.
    pub fn line(&mut self, a: (i64, i64), b: (i64, i64), c: Rgb) {
        vantage_grid::trace_line(a, b, |x, y| {
            self.put(x, y, c);
            true
        });
    }

    /// Writes the image as an 8-bit RGB PNG to `path` atomically (`vantage_record::write_atomic`:
    /// a temporary file beside it, then a rename), so a reader never sees half an image. The
    /// temporary file is removed on failure; every error names `path`.
    pub fn write_png(&self, path: &Path) -> Result<(), ViewpointError> {
        vantage_record::write_atomic(path, |w| {
            let mut enc = png::Encoder::new(w, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut writer = enc.write_header().map_err(std::io::Error::other)?;
            writer.write_image_data(&self.rgb).map_err(std::io::Error::other)?;
            writer.finish().map_err(std::io::Error::other)
        })?;
        Ok(())
    }
}

/// Renders the layers at `scale` pixels per cell (at least 1).
pub fn render(layers: &InspectionLayers, scale: usize) -> Image {
    let s = scale.max(1);
    let view = &layers.view;
    let g = &view.geometry;
    let mut img = Image::new(g.width * s, g.height * s);
    // Pixel centre of a world point (image rows from the top).
    let px = |p: [f64; 2]| {
        let x = (p[0] - g.origin[0]) / g.resolution_m * s as f64;
        let y = (p[1] - g.origin[1]) / g.resolution_m * s as f64;
        (x.floor() as i64, (g.height * s) as i64 - 1 - y.floor() as i64)
    };
    let fill_cell = |img: &mut Image, i: usize, c: Rgb| {
        let (col, row) = g.cell(i);
        for dy in 0..s {
            for dx in 0..s {
                img.put((col * s + dx) as i64, ((g.height - 1 - row) * s + dy) as i64, c);
            }
        }
    };
    for i in 0..g.n_cells() {
        let c = if view.occupied[i] {
            BLACK
        } else if view.free[i] {
            if layers.coverage_layers.band[i] { BAND } else { WHITE }
        } else {
            GREY
        };
        fill_cell(&mut img, i, c);
    }
    let mut kept = vec![false; g.n_cells()];
    for c in &layers.clusters {
        for &i in &c.cells {
            kept[i] = true;
        }
    }
    for &i in &layers.frontier_cells {
        fill_cell(&mut img, i, if kept[i] { FRONTIER } else { FRONTIER_DROPPED });
    }
    // The skeleton one pixel wide: lines between the centres of neighbouring skeleton cells.
    let skel = &layers.coverage_layers.skeleton;
    for (i, on) in skel.iter().enumerate() {
        if !*on {
            continue;
        }
        let a = px(g.index_center(i));
        img.put(a.0, a.1, SKELETON);
        for (j, _) in g.neighbours8(i) {
            if j > i && skel[j] {
                img.line(a, px(g.index_center(j)), SKELETON);
            }
        }
    }
    let dot = |k: i64| (k * s as i64 / 2).max(k.min(2));
    for v in layers.viewpoints(ViewpointKind::Coverage) {
        let a = px(v.pos);
        for &t in &v.targets {
            img.line(a, px(t), COVER_LINE);
        }
    }
    if let Some(coverage) = &layers.coverage {
        for &k in &coverage.uncoverable {
            if let Some(t) = layers.targets.targets.get(k as usize) {
                let (x, y) = px(t.pos);
                img.disk(x, y, dot(1), UNCOVERABLE);
            }
        }
        for c in &coverage.candidates {
            let (x, y) = px(c.pos);
            img.disk(x, y, dot(2), CANDIDATE);
        }
    }
    for &j in &layers.coverage_layers.junctions {
        let (x, y) = px(g.index_center(j));
        img.disk(x, y, dot(1), JUNCTION);
    }
    for v in layers.viewpoints(ViewpointKind::Coverage) {
        let (x, y) = px(v.pos);
        img.disk(x, y, dot(4), VC);
    }
    for o in &layers.objects {
        let (x, y) = px(o.position);
        img.circle(x, y, (o.verify_distance_m / g.resolution_m * s as f64).round() as i64, DISK);
    }
    for v in layers.viewpoints(ViewpointKind::Verification) {
        let a = px(v.pos);
        for id in &v.objects {
            if let Some(o) = layers.objects.iter().find(|o| o.id == *id) {
                img.line(a, px(o.position), DISK);
            }
        }
        img.disk(a.0, a.1, dot(4), VV);
    }
    for o in &layers.objects {
        let (x, y) = px(o.position);
        img.disk(x, y, dot(3), OBJECT);
    }
    for v in layers.viewpoints(ViewpointKind::Exploration) {
        let (x, y) = px(v.pos);
        img.disk(x, y, dot(5), VE);
    }
    let (x, y) = px(layers.robot);
    img.disk(x, y, dot(4), ROBOT);
    img
}

/// Renders the layers and writes a PNG to `path` atomically (see [`Image::write_png`]).
pub fn draw_png(path: &Path, layers: &InspectionLayers, scale: usize) -> Result<(), ViewpointError> {
    render(layers, scale).write_png(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_grid::GridGeometry;
    use vantage_grid::occupancy::{FREE, OCCUPIED, UNKNOWN};

    fn map() -> Grid<i8> {
        // A 6 x 4 m room, its east half unknown, with a box in the known half.
        let g = GridGeometry::new(0.05, [0.0, 0.0], 120, 80);
        let mut grid = Grid::new(g, FREE);
        for i in 0..g.n_cells() {
            let (c, r) = g.cell(i);
            if c == 0 || r == 0 || r == 79 || ((30..40).contains(&c) && (30..40).contains(&r)) {
                grid.cells[i] = OCCUPIED;
            } else if c >= 80 {
                grid.cells[i] = UNKNOWN;
            }
        }
        grid
    }

    #[test]
    fn inspection_draws_every_layer() {
        let cfg = ViewpointConfig::default();
        let objects = [ObjectReport {
            id: 1,
            position: [1.75, 1.75],
            height_m: 0.8,
            low_confidence: true,
            verified: false,
            verify_distance_m: Some(3.0),
            seen_from_rad: None,
        }];
        let layers = inspect(&map(), &objects, [1.0, 3.0], &cfg).expect("layers");
        assert_eq!(layers.viewpoints(ViewpointKind::Exploration).count(), 1);
        assert!(layers.viewpoints(ViewpointKind::Coverage).count() > 0);
        assert_eq!(layers.viewpoints(ViewpointKind::Verification).count(), 1);
        // The generator's view of the map: cropped to its known part and 20 cells of unknown,
        // which on this map is the whole of it.
        assert_eq!(layers.view.geometry, map().geometry);
        let img = render(&layers, 2);
        assert_eq!((img.width, img.height), (240, 160));
        let has = |c: Rgb| img.rgb.chunks(3).any(|p| p == c);
        for c in [WHITE, BLACK, GREY, BAND, FRONTIER, SKELETON, CANDIDATE, VC, VE, OBJECT, VV, ROBOT] {
            assert!(has(c), "{c:?} missing");
        }
        // Row 0 of the grid is the bottom of the image.
        assert_eq!(img.pixel(100, img.height - 1), BLACK);
        assert_eq!(img.pixel(239, 80), GREY);
    }

    #[test]
    fn the_png_is_written_whole_and_no_temporary_file_is_left() {
        let cfg = ViewpointConfig::default();
        let layers = inspect(&map(), &[], [1.0, 3.0], &cfg).expect("layers");
        let dir = std::env::temp_dir().join(format!("vantage-viewpoints-draw-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("map.png");
        draw_png(&path, &layers, 1).expect("written");
        let bytes = std::fs::read(&path).expect("read back");
        assert_eq!(&bytes[1..4], b"PNG");
        let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).expect("open")));
        let reader = decoder.read_info().expect("a valid png");
        assert_eq!((reader.info().width, reader.info().height), (120, 80));
        let left: Vec<_> = std::fs::read_dir(&dir).expect("list").map(|e| e.expect("entry").file_name()).collect();
        assert_eq!(left.len(), 1, "{left:?}");
        let missing = dir.join("no-such-dir").join("map.png");
        let e = draw_png(&missing, &layers, 1).expect_err("no folder");
        assert!(matches!(&e, ViewpointError::File(f) if f.path == missing), "{e}");
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
