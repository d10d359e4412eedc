//! The ROS `map_server` map format, read from the text of its YAML and the bytes of its PGM
//! image; the callers read the files (SLAM's map reader, the environment importer).
//!
//! A pixel's occupancy is `p = (255 - v) / 255` (or `v / 255` when `negate` is 1);
//! `p > occupied_thresh` is occupied (100), `p < free_thresh` free (0), anything else unknown
//! (-1): the `trinary` mode, the default. `mode: scale` keeps in-between values as
//! `99 (p - free_thresh) / (occupied_thresh - free_thresh)`; `mode: raw` takes the pixel value.
//! The origin is the lower-left corner of the bottom-left pixel; its yaw must be 0, since a grid
//! cannot be rotated. Image rows run from the top, so the image's last row is the grid's bottom
//! row.

use std::fmt;

use crate::{Grid, GridGeometry};

/// The fields of a map YAML.
#[derive(Debug, Clone, PartialEq)]
pub struct MapYaml {
    /// The image's file name, relative to the YAML.
    pub image: String,
    /// The line of `image`, for errors reading the image.
    pub image_line: usize,
    pub resolution: f64,
    /// `[x, y, yaw]`; the yaw is 0.
    pub origin: [f64; 3],
    pub negate: bool,
    pub occupied_thresh: f64,
    pub free_thresh: f64,
    pub mode: MapMode,
}

/// How pixel values become cell values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapMode {
    Trinary,
    Scale,
    Raw,
}

/// A greyscale image: one byte per pixel, rows from the top, values scaled to 0..=255.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pgm {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
}

/// A malformed map, naming the file and, for the YAML, the line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MapFormatError {
    Yaml { file: String, line: usize, message: String },
    Image { file: String, message: String },
}

impl fmt::Display for MapFormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MapFormatError::Yaml { file, line, message } => write!(f, "{file}:{line}: {message}"),
            MapFormatError::Image { file, message } => write!(f, "{file}: {message}"),
        }
    }
}

impl std::error::Error for MapFormatError {}

/// Parses a map YAML's text; `file` names it in errors. Keys of other tools are ignored.
pub fn parse_map_yaml(text: &str, file: &str) -> Result<MapYaml, MapFormatError> {
    let err = |line: usize, message: String| MapFormatError::Yaml { file: file.to_string(), line, message };
    let mut image = None;
    let mut resolution = None;
    let mut origin = None;
    let mut negate = None;
    let mut occupied = None;
    let mut free = None;
    let mut mode = MapMode::Trinary;
    let mut last_line = 0;
    let mut thresholds_line = 0;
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
        let number = |what: &str| -> Result<f64, MapFormatError> {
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
                match parts.as_slice() {
                    [Some(x), Some(y), Some(yaw)] if *yaw == 0.0 => origin = Some([*x, *y, *yaw]),
                    [Some(_), Some(_), Some(yaw)] => {
                        return Err(err(n, format!("origin: yaw {yaw} is not supported (must be 0)")));
                    }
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
                    "trinary" => MapMode::Trinary,
                    "scale" => MapMode::Scale,
                    "raw" => MapMode::Raw,
                    _ => return Err(err(n, format!("mode: expected trinary, scale or raw, found {value:?}"))),
                }
            }
            // Fields of other tools are not ours to judge.
            _ => {}
        }
    }
    // A missing field is reported after the last line, where it could have been.
    let missing = |field: &str| err(last_line + 1, format!("missing field `{field}`"));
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
        origin: origin.ok_or_else(|| missing("origin"))?,
        negate: negate.unwrap_or(false),
        occupied_thresh,
        free_thresh,
        mode,
    })
}

/// The header fields of a PGM image, in order.
const PGM_HEADER: [&str; 4] = ["magic", "width", "height", "maxval"];

/// Parses a PGM image (binary P5 or ASCII P2, maxval up to 255, at least one pixel wide and
/// high); `file` names it in errors, each error the field it is about (`magic`, `width`,
/// `height`, `maxval` or `pixels`).
pub fn parse_pgm(bytes: &[u8], file: &str) -> Result<Pgm, MapFormatError> {
    let bad = |message: String| MapFormatError::Image { file: file.to_string(), message };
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
    let (width, height, maxval) = (num(1)?, num(2)?, num(3)?);
    if maxval > 255 {
        return Err(bad(format!("PGM maxval {maxval} is not supported (1..=255)")));
    }
    // The size is checked against the data before anything is sized by it.
    let n =
        width.checked_mul(height).ok_or_else(|| bad(format!("PGM width x height {width} x {height} is too large")))?;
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
            return Err(bad(format!("PGM pixels truncated: {} of {width} x {height} = {n}", data.len())));
        }
        data[..n].iter().map(|v| scale(usize::from(*v))).collect()
    };
    if pixels.len() < n {
        return Err(bad(format!("PGM pixels truncated: {} of {width} x {height} = {n}", pixels.len())));
    }
    Ok(Pgm { width, height, pixels })
}

/// The map as a grid: -1 unknown, 0 free, 100 occupied (in-between values with `mode: scale`
/// or `raw`), cell `(0, 0)` at the YAML's origin.
pub fn decode_map(yaml: &MapYaml, pgm: &Pgm) -> Grid<i8> {
    let (w, h) = (pgm.width, pgm.height);
    let geometry = GridGeometry::new(yaml.resolution, [yaml.origin[0], yaml.origin[1]], w, h);
    let mut grid = Grid::new(geometry, -1i8);
    for row in 0..h {
        for col in 0..w {
            let v = pgm.pixels[(h - 1 - row) * w + col];
            let p = if yaml.negate { f64::from(v) / 255.0 } else { f64::from(255 - v) / 255.0 };
            let value = match yaml.mode {
                MapMode::Raw => v.min(100) as i8,
                _ if p > yaml.occupied_thresh => 100,
                _ if p < yaml.free_thresh => 0,
                MapMode::Trinary => -1,
                MapMode::Scale => (99.0 * (p - yaml.free_thresh) / (yaml.occupied_thresh - yaml.free_thresh))
                    .round()
                    .clamp(0.0, 99.0) as i8,
            };
            grid.cells[geometry.index(col, row)] = value;
        }
    }
    grid
}

#[cfg(test)]
mod tests {
    use super::*;

    const YAML: &str = "image: m.pgm\nresolution: 0.5\norigin: [1.0, -2.0, 0.0]\nnegate: 0\n\
                        occupied_thresh: 0.65\nfree_thresh: 0.196\n";

    #[test]
    fn ascii_pgm_with_comments_reads_like_binary() {
        let pgm = parse_pgm(b"P2\n# a comment\n3 1\n# another\n255\n0 205 254\n", "a.pgm").unwrap();
        assert_eq!((pgm.width, pgm.height, pgm.pixels), (3, 1, vec![0, 205, 254]));
        let pgm = parse_pgm(b"P5 2 1 255\n\x00\xfe", "b.pgm").unwrap();
        assert_eq!(pgm.pixels, vec![0, 254]);
    }

    #[test]
    fn trinary_decoding_puts_the_last_image_row_at_the_bottom() {
        let yaml = parse_map_yaml(YAML, "m.yaml").unwrap();
        let pgm = parse_pgm(b"P5 2 2 255\n\x00\xcd\xfe\xfe", "m.pgm").unwrap();
        let grid = decode_map(&yaml, &pgm);
        assert_eq!(grid.geometry, GridGeometry::new(0.5, [1.0, -2.0], 2, 2));
        // Bottom row (the image's last): free, free; top row: occupied, unknown.
        assert_eq!(grid.cells, vec![0, 0, 100, -1]);
        let negated = MapYaml { negate: true, ..yaml };
        // Negated, grey 205 is p = 0.8: occupied.
        assert_eq!(decode_map(&negated, &pgm).cells, vec![100, 100, 0, 100]);
    }

    #[test]
    fn a_rotated_origin_is_an_error_on_its_line() {
        let text = YAML.replace("[1.0, -2.0, 0.0]", "[1.0, -2.0, 0.5]");
        let e = parse_map_yaml(&text, "m.yaml").unwrap_err().to_string();
        assert_eq!(e, "m.yaml:3: origin: yaw 0.5 is not supported (must be 0)");
    }
}
