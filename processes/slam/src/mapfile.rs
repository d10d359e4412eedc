//! Occupancy maps as ROS `map_server` files: a PGM image (P5, 8 bit) and a YAML description.
//!
//! Writing follows `map_saver`: a cell at or below `free_at` is written 254 (white), at or above
//! `occupied_at` 0 (black), anything else (unknown, or in between) 205 (grey). Image rows run
//! from the top, so the grid's bottom row is the image's last. The YAML holds `image` (the PGM's
//! file name, relative to the YAML), `resolution`, `origin: [x, y, 0.0]` (the lower-left corner
//! of the bottom-left pixel), `negate: 0`, `occupied_thresh` and `free_thresh`.
//!
//! Reading follows `map_server` (the format is parsed by `vantage_grid::mapfile`, which the
//! environment importer shares): a pixel's occupancy is `p = (255 - v) / 255` (or `v / 255` when
//! `negate` is 1); `p > occupied_thresh` is occupied (100), `p < free_thresh` free (0), anything
//! else unknown (-1), the `trinary` mode. `mode: scale` keeps in-between values as
//! `99 (p - free_thresh) / (occupied_thresh - free_thresh)`; `mode: raw` takes the pixel value.
//! The origin's yaw must be 0, since a grid cannot be rotated, and the thresholds must satisfy
//! `0 <= free_thresh < occupied_thresh <= 1`. The image must be a plain file, at least one pixel
//! wide and high. Errors name the YAML and its line (`FILE:LINE: message`; a missing field
//! after the last line), or the image and the PGM field (`magic`, `width`, `height`, `maxval`,
//! `pixels`).
//!
//! Files are written atomically (`vantage_record::write_atomic`): to a temporary file in the
//! same folder, then renamed.

use std::io::Write;
use std::path::{Path, PathBuf};

use vantage_grid::Grid;
use vantage_grid::mapfile::{self, MapFormatError};
use vantage_record::{WriteError, write_atomic};

/// How cell values become pixels, and the thresholds written to the YAML.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapThresholds {
    /// Cells with a value in `0..=free_at` are written free.
    pub free_at: i8,
    /// Cells with a value at or above this are written occupied.
    pub occupied_at: i8,
    /// `occupied_thresh` of the YAML.
    pub occupied_thresh: f64,
    /// `free_thresh` of the YAML.
    pub free_thresh: f64,
}

impl Default for MapThresholds {
    /// The ROS defaults: `map_saver`'s 25 and 65, `map_server`'s 0.65 and 0.196.
    fn default() -> Self {
        let occupancy = vantage_robot::RobotDescription::DEFAULT.occupancy;
        MapThresholds {
            free_at: occupancy.free_at,
            occupied_at: occupancy.occupied_at,
            occupied_thresh: 0.65,
            free_thresh: 0.196,
        }
    }
}

/// Pixel values of the written image.
pub const PIXEL_FREE: u8 = 254;
pub const PIXEL_OCCUPIED: u8 = 0;
pub const PIXEL_UNKNOWN: u8 = 205;

/// An error reading a map, naming the file and, where there is one, the line or field.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}:{line}: {message}")]
    Yaml { file: String, line: usize, message: String },
    #[error("{file}: {message}")]
    Format { file: String, message: String },
}

/// The two files written by [`write_map_yaml_pgm`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapFiles {
    pub pgm: PathBuf,
    pub yaml: PathBuf,
}

/// Writes `<stem>.pgm` and `<stem>.yaml` (`stem` is a path without extension, e.g. `out/map`).
pub fn write_map_yaml_pgm(grid: &Grid<i8>, stem: &Path, thresholds: &MapThresholds) -> Result<MapFiles, WriteError> {
    let g = &grid.geometry;
    let pgm = stem.with_extension("pgm");
    let yaml = stem.with_extension("yaml");
    write_atomic(&pgm, |w| {
        write!(w, "P5\n# vantage occupancy map, {} m/cell\n{} {}\n255\n", g.resolution_m, g.width, g.height)?;
        let mut row_bytes = vec![0u8; g.width];
        for row in (0..g.height).rev() {
            for (col, px) in row_bytes.iter_mut().enumerate() {
                let v = grid.cells[g.index(col, row)];
                *px = if v < 0 {
                    PIXEL_UNKNOWN
                } else if v >= thresholds.occupied_at {
                    PIXEL_OCCUPIED
                } else if v <= thresholds.free_at {
                    PIXEL_FREE
                } else {
                    PIXEL_UNKNOWN
                };
            }
            w.write_all(&row_bytes)?;
        }
        Ok(())
    })?;
    let image = pgm.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    write_atomic(&yaml, |w| {
        write!(
            w,
            "image: {image}\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: 0\noccupied_thresh: {}\nfree_thresh: {}\n",
            g.resolution_m, g.origin[0], g.origin[1], thresholds.occupied_thresh, thresholds.free_thresh
        )
    })?;
    Ok(MapFiles { pgm, yaml })
}

/// Reads a `map_server` map (the YAML and the image it names) as a grid: -1 unknown, 0 free,
/// 100 occupied (in-between values with `mode: scale` or `raw`).
pub fn read_map_yaml(path: &Path) -> Result<Grid<i8>, MapError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| MapError::Io { file: file.clone(), source })?;
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        let line = 1 + bytes[..e.valid_up_to()].iter().filter(|b| **b == b'\n').count();
        MapError::Yaml { file: file.clone(), line, message: "not UTF-8 text".into() }
    })?;
    let yaml = mapfile::parse_map_yaml(text, &file)?;
    let image_path = path.parent().unwrap_or(Path::new("")).join(&yaml.image);
    let image_file = image_path.display().to_string();
    // The image is named by the YAML, so its errors point there too; it must be a plain file
    // (not a device that never ends).
    let image_err = |message: String| MapError::Yaml { file: file.clone(), line: yaml.image_line, message };
    match std::fs::metadata(&image_path) {
        Ok(m) if m.is_file() => {}
        Ok(_) => return Err(image_err(format!("image: {image_file} is not a file"))),
        Err(e) => return Err(image_err(format!("image: cannot read {image_file}: {e}"))),
    }
    let bytes = std::fs::read(&image_path).map_err(|e| image_err(format!("image: cannot read {image_file}: {e}")))?;
    let pgm = mapfile::parse_pgm(&bytes, &image_file)?;
    Ok(mapfile::decode_map(&yaml, &pgm))
}

impl From<MapFormatError> for MapError {
    fn from(e: MapFormatError) -> MapError {
        match e {
            MapFormatError::Yaml { file, line, message } => MapError::Yaml { file, line, message },
            MapFormatError::Image { file, message } => MapError::Format { file, message },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_grid::GridGeometry;

    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> TempDir {
            let dir = std::env::temp_dir().join(format!("vantage_slam_{tag}_{}", std::process::id()));
            std::fs::create_dir_all(&dir).expect("temp dir");
            TempDir(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            std::fs::remove_dir_all(&self.0).ok();
        }
    }

    fn sample_grid() -> Grid<i8> {
        let g = GridGeometry::new(0.05, [-1.25, 2.5], 5, 3);
        let mut grid = Grid::new(g, -1i8);
        // Bottom row: free, occupied, in between, barely free, barely occupied.
        for (col, v) in [0i8, 100, 50, 25, 65].into_iter().enumerate() {
            grid.cells[g.index(col, 0)] = v;
        }
        grid.cells[g.index(4, 2)] = 0;
        grid
    }

    #[test]
    fn pgm_and_yaml_round_trip() {
        let dir = TempDir::new("mapfile");
        let grid = sample_grid();
        let files = write_map_yaml_pgm(&grid, &dir.0.join("map"), &MapThresholds::default()).expect("write");
        assert_eq!(files.pgm, dir.0.join("map.pgm"));
        let yaml = std::fs::read_to_string(&files.yaml).expect("yaml");
        assert!(yaml.contains("image: map.pgm\n") && yaml.contains("origin: [-1.25, 2.5, 0.0]"), "{yaml}");
        assert!(yaml.contains("occupied_thresh: 0.65") && yaml.contains("free_thresh: 0.196"), "{yaml}");
        let pgm = std::fs::read(&files.pgm).expect("pgm");
        // The top image row is the grid's top row: unknown except the last cell.
        let data = &pgm[pgm.len() - 15..];
        assert_eq!(&data[..5], &[205, 205, 205, 205, 254]);
        assert_eq!(&data[10..], &[254, 0, 205, 254, 0]);

        let back = read_map_yaml(&files.yaml).expect("read back");
        assert_eq!(back.geometry, grid.geometry);
        let expected: Vec<i8> = grid
            .cells
            .iter()
            .map(|&v| match v {
                v if v < 0 => -1,
                v if v >= 65 => 100,
                v if v <= 25 => 0,
                _ => -1,
            })
            .collect();
        assert_eq!(back.cells, expected);
        assert!(
            std::fs::read_dir(&dir.0).expect("dir").all(|e| !e
                .expect("entry")
                .file_name()
                .to_string_lossy()
                .contains(".tmp"))
        );
    }

    #[test]
    fn map_errors_name_the_file_and_the_field() {
        let dir = TempDir::new("maperr");
        let yaml = dir.0.join("bad.yaml");
        std::fs::write(&yaml, "image: x.pgm\nresolution: fine\n").expect("write");
        let e = read_map_yaml(&yaml).expect_err("bad resolution").to_string();
        assert!(e.contains("bad.yaml:2:") && e.contains("resolution"), "{e}");
        std::fs::write(&yaml, "image: x.pgm\nresolution: 0.05\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n")
            .expect("write");
        let e = read_map_yaml(&yaml).expect_err("no origin").to_string();
        assert!(e.contains("missing field `origin`"), "{e}");
        std::fs::write(
            &yaml,
            "image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.2\n",
        )
        .expect("write");
        let e = read_map_yaml(&yaml).expect_err("no image").to_string();
        assert!(e.contains("bad.yaml:1: image: cannot read") && e.contains("x.pgm"), "{e}");
        std::fs::write(dir.0.join("x.pgm"), b"P5\n4 4\n255\n\x00\x00").expect("write");
        let e = read_map_yaml(&yaml).expect_err("truncated").to_string();
        assert!(e.contains("x.pgm: PGM pixels truncated: 2 of 4 x 4 = 16"), "{e}");
    }

    /// Found by the fuzz tests (`tests/tests/fuzz.rs`): these errors named no line or field.
    #[test]
    fn every_map_error_names_a_line_or_a_field() {
        let dir = TempDir::new("mapfields");
        let yaml = dir.0.join("m.yaml");
        let good = "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.2\n";
        let cases: [(&[u8], &str); 5] = [
            (b"image: m.pgm\nresolution: 0.05\n\xff\n", "m.yaml:3: not UTF-8 text"),
            (
                b"image: m.pgm\norigin: [0, 0, 0.5]\nresolution: 1\noccupied_thresh: 0.65\nfree_thresh: 0.2\n",
                "m.yaml:2: origin: yaw 0.5",
            ),
            (
                b"image: m.pgm\norigin: [0, 0, 0]\nresolution: 1\noccupied_thresh: 0.2\nfree_thresh: 0.65\n",
                "m.yaml:5: free_thresh 0.65",
            ),
            (
                b"image: m.pgm\norigin: [0, 0, 0]\nresolution: 1\nfree_thresh: 0.2\n",
                "m.yaml:5: missing field `occupied_thresh`",
            ),
            (
                b"image: .\norigin: [0, 0, 0]\nresolution: 1\noccupied_thresh: 0.65\nfree_thresh: 0.2\n",
                "m.yaml:1: image: ",
            ),
        ];
        for (text, expected) in cases {
            std::fs::write(&yaml, text).expect("write");
            let e = read_map_yaml(&yaml).expect_err(expected).to_string();
            assert!(e.starts_with(&format!("{}", dir.0.join(expected).display())), "{e} (expected {expected})");
        }
        std::fs::write(&yaml, good).expect("write");
        for (pgm, field) in [
            (&b"P5 3"[..], "the PGM header ends before its height"),
            (b"P6 3 1 255\n", "not a PGM image (magic \"P6\""),
            (b"P5 x 1 255\n", "PGM width \"x\" is not a positive integer"),
            (b"P5 3 1 65535\n", "PGM maxval 65535"),
            (b"P2 3 1 255\n0 1 x\n", "PGM pixels: value 3 \"x\""),
        ] {
            std::fs::write(dir.0.join("m.pgm"), pgm).expect("write");
            let e = read_map_yaml(&yaml).expect_err(field).to_string();
            assert!(e.contains(&format!("m.pgm: {field}")), "{e} (expected {field})");
        }
    }

    /// Found by review while fuzzing: an image 0 pixels wide and 10^18 high has no pixels to
    /// check against the data, so it passed, and reading it looped over every row.
    #[test]
    fn an_image_without_columns_or_rows_is_refused_at_once() {
        for pgm in [&b"P5 0 1000000000000000000 255\n"[..], b"P5 1000000000000000000 0 255\n", b"P2 0 5 255\n"] {
            let e = vantage_grid::mapfile::parse_pgm(pgm, "z.pgm").expect_err("no pixels").to_string();
            assert!(e.starts_with("z.pgm: PGM ") && e.contains(" 0: must be at least 1"), "{e}");
        }
    }
}
