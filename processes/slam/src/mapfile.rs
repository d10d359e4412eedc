//! Occupancy maps as ROS `map_server` files: a PGM image (P5, 8 bit) and a YAML description.
//!
//! Writing follows `map_saver`: a cell at or below `free_at` is written 254 (white), at or above
//! `occupied_at` 0 (black), anything else (unknown, or in between) 205 (grey). Image rows run
//! from the top, so the grid's bottom row is the image's last. The YAML holds `image` (the PGM's
//! file name, relative to the YAML), `resolution`, `origin: [x, y, 0.0]` (the lower-left corner
//! of the bottom-left pixel), `negate: 0`, `occupied_thresh` and `free_thresh`.
//!
//! Reading follows `map_server`: a pixel's occupancy is `p = (255 - v) / 255` (or `v / 255` when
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

use vantage_grid::{Grid, GridGeometry};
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

/// The fields of a map YAML.
#[derive(Debug, Clone, PartialEq)]
struct MapYaml {
    image: String,
    /// The line of `image`, for errors reading the image.
    image_line: usize,
    resolution: f64,
    origin: [f64; 3],
    negate: bool,
    occupied_thresh: f64,
    free_thresh: f64,
    mode: Mode,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Trinary,
    Scale,
    Raw,
}

fn parse_yaml(text: &str, file: &str) -> Result<MapYaml, MapError> {
    let err = |line: usize, message: String| MapError::Yaml { file: file.to_string(), line, message };
    let mut image = None;
    let mut resolution = None;
    let mut origin = None;
    let mut negate = None;
    let mut occupied = None;
    let mut free = None;
    let mut origin_line = 0;
    let mut thresholds_line = 0;
    let mut mode = Mode::Trinary;
    let mut last_line = 0;
    for (i, raw) in text.lines().enumerate() {
        let n = i + 1;
        last_line = n;
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(err(n, format!("expected `key: value`, found {line:?}")));
        };
        let (key, value) = (key.trim(), value.trim());
        let unquoted = value.trim_matches(|c| c == '"' || c == '\'');
        let number = |what: &str| -> Result<f64, MapError> {
            value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(n, format!("{what}: {value:?} is not a number")))
        };
        match key {
            "image" => image = Some((unquoted.to_string(), n)),
            "resolution" => {
                let r = number("resolution")?;
                if r <= 0.0 {
                    return Err(err(n, format!("resolution: {r} must be positive")));
                }
                resolution = Some(r);
            }
            "origin" => {
                let inner = value
                    .strip_prefix('[')
                    .and_then(|v| v.strip_suffix(']'))
                    .ok_or_else(|| err(n, format!("origin: expected `[x, y, yaw]`, found {value:?}")))?;
                let parts: Vec<Option<f64>> =
                    inner.split(',').map(|s| s.trim().parse::<f64>().ok().filter(|v| v.is_finite())).collect();
                origin_line = n;
                match parts.as_slice() {
                    [Some(x), Some(y), Some(yaw)] => origin = Some([*x, *y, *yaw]),
                    _ => return Err(err(n, format!("origin: expected three numbers `[x, y, yaw]`, found {value:?}"))),
                }
            }
            "negate" => {
                negate = Some(match value {
                    "0" | "false" => false,
                    "1" | "true" => true,
                    _ => return Err(err(n, format!("negate: expected 0 or 1, found {value:?}"))),
                })
            }
            "occupied_thresh" => {
                occupied = Some(number("occupied_thresh")?);
                thresholds_line = thresholds_line.max(n);
            }
            "free_thresh" => {
                free = Some(number("free_thresh")?);
                thresholds_line = thresholds_line.max(n);
            }
            "mode" => {
                mode = match unquoted {
                    "trinary" => Mode::Trinary,
                    "scale" => Mode::Scale,
                    "raw" => Mode::Raw,
                    _ => return Err(err(n, format!("mode: expected trinary, scale or raw, found {value:?}"))),
                }
            }
            // Fields of other tools are not ours to judge.
            _ => {}
        }
    }
    // A missing field is reported after the last line, where it could have been.
    let missing = |field: &str| err(last_line + 1, format!("missing field `{field}`"));
    let origin = origin.ok_or_else(|| missing("origin"))?;
    if origin[2] != 0.0 {
        return Err(err(origin_line, format!("origin: yaw {} is not supported (must be 0)", origin[2])));
    }
    let (image, image_line) = image.ok_or_else(|| missing("image"))?;
    let occupied_thresh = occupied.ok_or_else(|| missing("occupied_thresh"))?;
    let free_thresh = free.ok_or_else(|| missing("free_thresh"))?;
    if !(0.0..=1.0).contains(&free_thresh) || !(0.0..=1.0).contains(&occupied_thresh) || free_thresh >= occupied_thresh
    {
        let message = format!(
            "free_thresh {free_thresh} and occupied_thresh {occupied_thresh} must satisfy \
             0 <= free_thresh < occupied_thresh <= 1"
        );
        return Err(err(thresholds_line, message));
    }
    Ok(MapYaml {
        image,
        image_line,
        resolution: resolution.ok_or_else(|| missing("resolution"))?,
        origin,
        negate: negate.unwrap_or(false),
        occupied_thresh,
        free_thresh,
        mode,
    })
}

/// The header fields of a PGM image, in order.
const PGM_HEADER: [&str; 4] = ["magic", "width", "height", "maxval"];

/// A PGM image: width, height, maxval, and one byte per pixel, rows from the top. Every error
/// names the field it is about: `magic`, `width`, `height`, `maxval` or `pixels`.
fn parse_pgm(bytes: &[u8], file: &str) -> Result<(usize, usize, Vec<u8>), MapError> {
    let bad = |message: String| MapError::Format { file: file.to_string(), message };
    let mut pos = 0;
    // The header: magic, width, height, maxval, separated by whitespace and `#` comments.
    let mut tokens: Vec<String> = Vec::new();
    while tokens.len() < PGM_HEADER.len() {
        while pos < bytes.len() && (bytes[pos].is_ascii_whitespace() || bytes[pos] == b'#') {
            if bytes[pos] == b'#' {
                while pos < bytes.len() && bytes[pos] != b'\n' {
                    pos += 1;
                }
            } else {
                pos += 1;
            }
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() && bytes[pos] != b'#' {
            pos += 1;
        }
        if start == pos {
            return Err(bad(format!("the PGM header ends before its {}", PGM_HEADER[tokens.len()])));
        }
        tokens.push(String::from_utf8_lossy(&bytes[start..pos]).into_owned());
    }
    let ascii = match tokens[0].as_str() {
        "P5" => false,
        "P2" => true,
        other => return Err(bad(format!("not a PGM image (magic {other:?}; expected P5 or P2)"))),
    };
    let num = |i: usize| {
        let what = PGM_HEADER[i];
        match tokens[i].parse::<usize>() {
            Ok(0) => Err(bad(format!("PGM {what} 0: must be at least 1"))),
            Ok(v) => Ok(v),
            Err(_) => Err(bad(format!("PGM {what} {:?} is not a positive integer", tokens[i]))),
        }
    };
    let (w, h, maxval) = (num(1)?, num(2)?, num(3)?);
    if maxval > 255 {
        return Err(bad(format!("PGM maxval {maxval} is not supported (1..=255)")));
    }
    // The size is checked against the data before anything is sized by it.
    let n = w.checked_mul(h).ok_or_else(|| bad(format!("PGM width x height {w} x {h} is too large")))?;
    let scale = |v: usize| (v.min(maxval) * 255 / maxval) as u8;
    let pixels = if ascii {
        let text = String::from_utf8_lossy(&bytes[pos..]);
        let values: Vec<u8> = text
            .split_whitespace()
            .take(n)
            .enumerate()
            .map(|(i, t)| {
                t.parse::<usize>()
                    .map(scale)
                    .map_err(|_| bad(format!("PGM pixels: value {} {t:?} is not a non-negative integer", i + 1)))
            })
            .collect::<Result<_, _>>()?;
        values
    } else {
        // Exactly one whitespace byte separates the header from the data.
        let data = bytes.get(pos + 1..).unwrap_or(&[]);
        if data.len() < n {
            return Err(bad(format!("PGM pixels truncated: {} of {w} x {h} = {n}", data.len())));
        }
        data[..n].iter().map(|v| scale(usize::from(*v))).collect()
    };
    if pixels.len() < n {
        return Err(bad(format!("PGM pixels truncated: {} of {w} x {h} = {n}", pixels.len())));
    }
    Ok((w, h, pixels))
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
    let yaml = parse_yaml(text, &file)?;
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
    let (w, h, pixels) = parse_pgm(&bytes, &image_file)?;
    let geometry = GridGeometry::new(yaml.resolution, [yaml.origin[0], yaml.origin[1]], w, h);
    let mut grid = Grid::new(geometry, -1i8);
    for row in 0..h {
        for col in 0..w {
            let v = pixels[(h - 1 - row) * w + col];
            let p = if yaml.negate { f64::from(v) / 255.0 } else { f64::from(255 - v) / 255.0 };
            let value = match yaml.mode {
                Mode::Raw => v.min(100) as i8,
                _ if p > yaml.occupied_thresh => 100,
                _ if p < yaml.free_thresh => 0,
                Mode::Trinary => -1,
                Mode::Scale => (99.0 * (p - yaml.free_thresh) / (yaml.occupied_thresh - yaml.free_thresh))
                    .round()
                    .clamp(0.0, 99.0) as i8,
            };
            grid.cells[geometry.index(col, row)] = value;
        }
    }
    Ok(grid)
}

#[cfg(test)]
mod tests {
    use super::*;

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
            let e = parse_pgm(pgm, "z.pgm").expect_err("no pixels").to_string();
            assert!(e.starts_with("z.pgm: PGM ") && e.contains(" 0: must be at least 1"), "{e}");
        }
    }

    #[test]
    fn ascii_pgm_with_comments_reads_like_binary() {
        let (w, h, px) = parse_pgm(b"P2\n# a comment\n3 1\n# another\n255\n0 205 254\n", "a.pgm").expect("parse");
        assert_eq!((w, h, px), (3, 1, vec![0, 205, 254]));
        let (_, _, px) = parse_pgm(b"P5 2 1 255\n\x00\xfe", "b.pgm").expect("parse");
        assert_eq!(px, vec![0, 254]);
    }
}
