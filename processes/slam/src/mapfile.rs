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
//! The origin's yaw must be 0, since a grid cannot be rotated.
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
            "image" => image = Some(unquoted.to_string()),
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
            "occupied_thresh" => occupied = Some(number("occupied_thresh")?),
            "free_thresh" => free = Some(number("free_thresh")?),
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
    let missing = |field: &str| err(last_line, format!("missing field `{field}`"));
    let origin = origin.ok_or_else(|| missing("origin"))?;
    if origin[2] != 0.0 {
        return Err(MapError::Yaml {
            file: file.to_string(),
            line: 0,
            message: format!("origin: yaw {} is not supported (must be 0)", origin[2]),
        });
    }
    Ok(MapYaml {
        image: image.ok_or_else(|| missing("image"))?,
        resolution: resolution.ok_or_else(|| missing("resolution"))?,
        origin,
        negate: negate.unwrap_or(false),
        occupied_thresh: occupied.ok_or_else(|| missing("occupied_thresh"))?,
        free_thresh: free.ok_or_else(|| missing("free_thresh"))?,
        mode,
    })
}

/// A PGM image: width, height, maxval, and one byte per pixel, rows from the top.
fn parse_pgm(bytes: &[u8], file: &str) -> Result<(usize, usize, Vec<u8>), MapError> {
    let bad = |message: String| MapError::Format { file: file.to_string(), message };
    let mut pos = 0;
    // The header: magic, width, height, maxval, separated by whitespace and `#` comments.
    let mut tokens: Vec<String> = Vec::new();
    while tokens.len() < 4 {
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
            return Err(bad("truncated PGM header".into()));
        }
        tokens.push(String::from_utf8_lossy(&bytes[start..pos]).into_owned());
    }
    let ascii = match tokens[0].as_str() {
        "P5" => false,
        "P2" => true,
        other => return Err(bad(format!("not a PGM image (magic {other:?}; expected P5 or P2)"))),
    };
    let num = |i: usize, what: &str| {
        tokens[i].parse::<usize>().map_err(|_| bad(format!("PGM {what} {:?} is not a number", tokens[i])))
    };
    let (w, h, maxval) = (num(1, "width")?, num(2, "height")?, num(3, "maxval")?);
    if maxval == 0 || maxval > 255 {
        return Err(bad(format!("PGM maxval {maxval} is not supported (1..=255)")));
    }
    let n = w.checked_mul(h).ok_or_else(|| bad("PGM size overflows".into()))?;
    let scale = |v: usize| (v.min(maxval) * 255 / maxval) as u8;
    let pixels = if ascii {
        let text = String::from_utf8_lossy(&bytes[pos..]);
        let values: Vec<u8> = text
            .split_whitespace()
            .take(n)
            .map(|t| t.parse::<usize>().map(scale))
            .collect::<Result<_, _>>()
            .map_err(|_| bad("PGM pixel values are not numbers".into()))?;
        values
    } else {
        // Exactly one whitespace byte separates the header from the data.
        let data = bytes.get(pos + 1..).unwrap_or(&[]);
        if data.len() < n {
            return Err(bad(format!("PGM data truncated: {} of {n} pixels", data.len())));
        }
        data[..n].iter().map(|v| scale(usize::from(*v))).collect()
    };
    if pixels.len() < n {
        return Err(bad(format!("PGM data truncated: {} of {n} pixels", pixels.len())));
    }
    Ok((w, h, pixels))
}

/// Reads a `map_server` map (the YAML and the image it names) as a grid: -1 unknown, 0 free,
/// 100 occupied (in-between values with `mode: scale` or `raw`).
pub fn read_map_yaml(path: &Path) -> Result<Grid<i8>, MapError> {
    let file = path.display().to_string();
    let io = |file: &str, source| MapError::Io { file: file.to_string(), source };
    let text = std::fs::read_to_string(path).map_err(|e| io(&file, e))?;
    let yaml = parse_yaml(&text, &file)?;
    let image_path = path.parent().unwrap_or(Path::new("")).join(&yaml.image);
    let image_file = image_path.display().to_string();
    let bytes = std::fs::read(&image_path).map_err(|e| io(&image_file, e))?;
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
        assert!(e.contains("x.pgm"), "{e}");
        std::fs::write(dir.0.join("x.pgm"), b"P5\n4 4\n255\n\x00\x00").expect("write");
        let e = read_map_yaml(&yaml).expect_err("truncated").to_string();
        assert!(e.contains("x.pgm") && e.contains("truncated"), "{e}");
    }

    #[test]
    fn ascii_pgm_with_comments_reads_like_binary() {
        let (w, h, px) = parse_pgm(b"P2\n# a comment\n3 1\n# another\n255\n0 205 254\n", "a.pgm").expect("parse");
        assert_eq!((w, h, px), (3, 1, vec![0, 205, 254]));
        let (_, _, px) = parse_pgm(b"P5 2 1 255\n\x00\xfe", "b.pgm").expect("parse");
        assert_eq!(px, vec![0, 254]);
    }
}
