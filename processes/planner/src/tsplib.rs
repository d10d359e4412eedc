//! TSPLIB instances (`NODE_COORD_SECTION`, `EDGE_WEIGHT_TYPE: EUC_2D`) and tours (`.opt.tour`,
//! with a `TOUR_SECTION` or as a bare list of 1-based node ids), for checking the solver against
//! known optima. Every error names the file and the line.

use crate::tsp::{ClosedConfig, DistanceMatrix, Tour, solve_closed};
use std::fmt;
use std::path::{Path, PathBuf};

/// A problem with a TSPLIB file: where (`FILE:LINE: message`; line 0, shown as `FILE: message`,
/// when the file as a whole is wrong, e.g. a keyword is missing) and what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{}: {message}", file.display(), if *line == 0 { String::new() } else { format!(":{line}") })]
pub struct TsplibError {
    pub file: PathBuf,
    pub line: usize,
    pub message: String,
}

impl TsplibError {
    fn new(file: &Path, line: usize, message: impl fmt::Display) -> TsplibError {
        TsplibError { file: file.to_path_buf(), line, message: message.to_string() }
    }
}

/// A symmetric Euclidean instance.
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    pub name: String,
    /// Node `i` is TSPLIB node `i + 1`.
    pub coords: Vec<[f64; 2]>,
}

/// TSPLIB's `EUC_2D` distance: the Euclidean distance rounded to the nearest integer
/// (`nint(sqrt(xd * xd + yd * yd))`).
pub fn euc_2d(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (xd, yd) = (a[0] - b[0], a[1] - b[1]);
    (xd * xd + yd * yd).sqrt().round()
}

impl Instance {
    /// The `EUC_2D` distance matrix.
    pub fn distance_matrix(&self) -> DistanceMatrix {
        DistanceMatrix::from_fn(self.coords.len(), |i, j| euc_2d(self.coords[i], self.coords[j]))
    }
}

fn read(path: &Path) -> Result<String, TsplibError> {
    std::fs::read_to_string(path).map_err(|e| TsplibError::new(path, 0, format!("cannot read: {e}")))
}

/// Splits `KEY : VALUE` (spaces around the colon optional).
fn key_value(line: &str) -> Option<(&str, &str)> {
    let (key, value) = line.split_once(':')?;
    Some((key.trim(), value.trim()))
}

/// Reads a `.tsp` file.
pub fn read_instance(path: &Path) -> Result<Instance, TsplibError> {
    parse_instance(path, &read(path)?)
}

/// Parses the text of a `.tsp` file; `path` only names it in errors.
pub fn parse_instance(path: &Path, text: &str) -> Result<Instance, TsplibError> {
    let err = |line: usize, message: String| TsplibError::new(path, line, message);
    let mut name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut dimension: Option<(usize, usize)> = None;
    let mut weight_type: Option<usize> = None;
    let mut coords: Vec<Option<[f64; 2]>> = Vec::new();
    let mut in_coords = false;
    let mut coords_line = 0;
    for (idx, raw) in text.lines().enumerate() {
        let line_no = idx + 1;
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        if line == "EOF" || line == "-1" {
            break;
        }
        if in_coords {
            if let Some(first) = line.chars().next()
                && (first.is_ascii_digit() || first == '-' || first == '+')
            {
                let fields: Vec<&str> = line.split_whitespace().collect();
                if fields.len() != 3 {
                    return Err(err(line_no, format!("expected `ID X Y`, found `{line}`")));
                }
                let id: usize = fields[0].parse().map_err(|_| err(line_no, format!("bad node id `{}`", fields[0])))?;
                let mut xy = [0.0f64; 2];
                for (v, f) in xy.iter_mut().zip(&fields[1..]) {
                    *v = f.parse().map_err(|_| err(line_no, format!("bad coordinate `{f}`")))?;
                    if !v.is_finite() {
                        return Err(err(line_no, format!("coordinate `{f}` is not finite")));
                    }
                }
                let Some((n, _)) = dimension else {
                    return Err(err(line_no, "NODE_COORD_SECTION before DIMENSION".into()));
                };
                if id == 0 || id > n {
                    return Err(err(line_no, format!("node id {id} outside 1..={n}")));
                }
                if coords[id - 1].replace(xy).is_some() {
                    return Err(err(line_no, format!("node {id} given twice")));
                }
                continue;
            }
            in_coords = false;
        }
        if line.starts_with("NODE_COORD_SECTION") {
            if dimension.is_none() {
                return Err(err(line_no, "NODE_COORD_SECTION before DIMENSION".into()));
            }
            in_coords = true;
            coords_line = line_no;
            continue;
        }
        if let Some(section) = ["EDGE_WEIGHT_SECTION", "DISPLAY_DATA_SECTION", "DEPOT_SECTION", "DEMAND_SECTION"]
            .iter()
            .find(|s| line.starts_with(**s))
        {
            return Err(err(line_no, format!("{section} is not supported (only NODE_COORD_SECTION with EUC_2D)")));
        }
        let Some((key, value)) = key_value(line) else {
            return Err(err(line_no, format!("expected `KEY : VALUE` or a section, found `{line}`")));
        };
        match key {
            "NAME" => name = value.to_string(),
            "TYPE" => {
                if value != "TSP" {
                    return Err(err(line_no, format!("TYPE `{value}` is not supported (only TSP)")));
                }
            }
            "DIMENSION" => {
                let n: usize = value.parse().map_err(|_| err(line_no, format!("bad DIMENSION `{value}`")))?;
                if n == 0 {
                    return Err(err(line_no, "DIMENSION must be positive".into()));
                }
                // Every node needs a line of its own, so the file's size bounds the dimension
                // before anything is sized by it.
                let n_lines = text.lines().count();
                if n > n_lines {
                    return Err(err(
                        line_no,
                        format!("DIMENSION {n} is more nodes than the file has lines ({n_lines})"),
                    ));
                }
                dimension = Some((n, line_no));
                coords = vec![None; n];
            }
            "EDGE_WEIGHT_TYPE" => {
                if value != "EUC_2D" {
                    return Err(err(line_no, format!("EDGE_WEIGHT_TYPE `{value}` is not supported (only EUC_2D)")));
                }
                weight_type = Some(line_no);
            }
            "COMMENT" | "NODE_COORD_TYPE" | "DISPLAY_DATA_TYPE" => {}
            other => return Err(err(line_no, format!("unknown keyword `{other}`"))),
        }
    }
    let Some((n, _)) = dimension else {
        return Err(err(0, "no DIMENSION".into()));
    };
    if weight_type.is_none() {
        return Err(err(0, "no EDGE_WEIGHT_TYPE (only EUC_2D is supported)".into()));
    }
    if coords_line == 0 {
        return Err(err(0, "no NODE_COORD_SECTION".into()));
    }
    let mut out = Vec::with_capacity(n);
    for (i, c) in coords.into_iter().enumerate() {
        match c {
            Some(c) => out.push(c),
            None => return Err(err(coords_line, format!("node {} has no coordinates", i + 1))),
        }
    }
    Ok(Instance { name, coords: out })
}

/// Reads a tour file; returns 0-based node indices.
pub fn read_tour(path: &Path, n: usize) -> Result<Vec<usize>, TsplibError> {
    parse_tour(path, &read(path)?, n)
}

/// Parses a tour over `n` nodes: a `TOUR_SECTION` after `KEY : VALUE` lines, or a bare list of
/// 1-based ids (several per line allowed), ended by `-1`, `EOF` or the end of the file. Returns
/// 0-based indices; every node must appear exactly once.
pub fn parse_tour(path: &Path, text: &str, n: usize) -> Result<Vec<usize>, TsplibError> {
    let err = |line: usize, message: String| TsplibError::new(path, line, message);
    let mut order = Vec::with_capacity(n);
    let mut first_at = vec![0usize; n];
    let mut in_list = false;
    let mut last_line = 0;
    'lines: for (idx, raw) in text.lines().enumerate() {
        let line_no = idx + 1;
        last_line = line_no;
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        if line == "EOF" {
            break;
        }
        if !in_list {
            if line.starts_with("TOUR_SECTION") {
                in_list = true;
                continue;
            }
            if line.chars().next().is_some_and(|c| c.is_ascii_digit() || c == '-') {
                in_list = true;
            } else {
                match key_value(line) {
                    Some(("NAME" | "COMMENT" | "TYPE" | "DIMENSION", _)) => {}
                    Some((key, _)) => return Err(err(line_no, format!("unknown keyword `{key}`"))),
                    None => {
                        return Err(err(line_no, format!("expected `KEY : VALUE` or TOUR_SECTION, found `{line}`")));
                    }
                }
                if let Some(("DIMENSION", value)) = key_value(line) {
                    let d: usize = value.parse().map_err(|_| err(line_no, format!("bad DIMENSION `{value}`")))?;
                    if d != n {
                        return Err(err(line_no, format!("DIMENSION {d} but the instance has {n} nodes")));
                    }
                }
                continue;
            }
        }
        for field in line.split_whitespace() {
            if field == "-1" {
                break 'lines;
            }
            let id: usize = field.parse().map_err(|_| err(line_no, format!("bad node id `{field}`")))?;
            if id == 0 || id > n {
                return Err(err(line_no, format!("node id {id} outside 1..={n}")));
            }
            if first_at[id - 1] != 0 {
                return Err(err(line_no, format!("node {id} visited twice (first on line {})", first_at[id - 1])));
            }
            first_at[id - 1] = line_no;
            order.push(id - 1);
        }
    }
    if order.len() != n {
        return Err(err(last_line.max(1), format!("the tour visits {} of {n} nodes", order.len())));
    }
    Ok(order)
}

/// The result of solving a TSPLIB instance.
#[derive(Debug, Clone, PartialEq)]
pub struct Solved {
    pub instance: Instance,
    pub tour: Tour,
}

/// Reads a `.tsp` file and solves its closed tour.
pub fn solve_file(path: &Path, config: &ClosedConfig) -> Result<Solved, TsplibError> {
    let instance = read_instance(path)?;
    let tour = solve_closed(&instance.distance_matrix(), config);
    Ok(Solved { instance, tour })
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = "NAME : tiny\nTYPE : TSP\nDIMENSION : 4\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n\
                        1 0 0\n2 0 10\n3 10 10\n4 10 0\nEOF\n";

    #[test]
    fn euc_2d_rounds_to_the_nearest_integer() {
        assert_eq!(euc_2d([0.0, 0.0], [3.0, 4.0]), 5.0);
        assert_eq!(euc_2d([0.0, 0.0], [1.0, 1.0]), 1.0);
        assert_eq!(euc_2d([0.0, 0.0], [1.1, 1.1]), 2.0);
    }

    #[test]
    fn a_small_instance_parses_and_solves() {
        let inst = parse_instance(Path::new("tiny.tsp"), TINY).expect("valid");
        assert_eq!(inst.name, "tiny");
        assert_eq!(inst.coords.len(), 4);
        let tour = solve_closed(&inst.distance_matrix(), &ClosedConfig::default());
        assert_eq!(tour.length, 40.0);
    }

    #[test]
    fn other_edge_weight_types_are_rejected_naming_the_line() {
        let text = TINY.replace("EUC_2D", "GEO");
        let e = parse_instance(Path::new("x.tsp"), &text).expect_err("GEO");
        assert_eq!(e.line, 4);
        assert_eq!(e.to_string(), "x.tsp:4: EDGE_WEIGHT_TYPE `GEO` is not supported (only EUC_2D)");
        let text = TINY.replace("NODE_COORD_SECTION", "EDGE_WEIGHT_SECTION");
        assert_eq!(parse_instance(Path::new("x.tsp"), &text).expect_err("matrix").line, 5);
    }

    #[test]
    fn bad_coordinates_and_missing_nodes_are_errors() {
        let e = parse_instance(Path::new("x.tsp"), &TINY.replace("3 10 10", "3 10 ten")).expect_err("bad");
        assert_eq!((e.line, e.message.as_str()), (8, "bad coordinate `ten`"));
        let e = parse_instance(Path::new("x.tsp"), &TINY.replace("3 10 10\n", "")).expect_err("missing");
        assert!(e.message.contains("node 3 has no coordinates"), "{e}");
        let e = parse_instance(Path::new("x.tsp"), &TINY.replace("4 10 0", "9 10 0")).expect_err("range");
        assert_eq!(e.line, 9);
        assert!(parse_instance(Path::new("x.tsp"), "").is_err());
    }

    /// Found by the fuzz tests (`tests/tests/fuzz.rs`): a DIMENSION of 10^12 allocated a slot
    /// per node before a single coordinate was read, and file-wide errors showed line 0.
    #[test]
    fn a_dimension_beyond_the_file_is_an_error_before_any_allocation() {
        for n in ["1000000000000", "18446744073709551615", "11"] {
            let text = TINY.replace("DIMENSION : 4", &format!("DIMENSION : {n}"));
            let e = parse_instance(Path::new("x.tsp"), &text).expect_err(n);
            assert_eq!(e.line, 3, "{e}");
            assert!(e.message.contains("more nodes than the file has lines"), "{e}");
        }
        let e = parse_instance(Path::new("x.tsp"), "NAME : x\n").expect_err("no DIMENSION");
        assert_eq!(e.to_string(), "x.tsp: no DIMENSION");
        assert_eq!(parse_tour(Path::new("t.tour"), "", 3).expect_err("empty").line, 1);
    }

    #[test]
    fn tours_parse_with_a_section_or_as_a_bare_list() {
        let p = Path::new("t.tour");
        let section = "NAME : t\nTYPE : TOUR\nDIMENSION : 4\nTOUR_SECTION\n1\n3\n2\n4\n-1\nEOF\n";
        assert_eq!(parse_tour(p, section, 4), Ok(vec![0, 2, 1, 3]));
        assert_eq!(parse_tour(p, "1 3 2 4\n", 4), Ok(vec![0, 2, 1, 3]));
        assert_eq!(parse_tour(p, "1 3\n2 4 -1\n", 4), Ok(vec![0, 2, 1, 3]));
        assert_eq!(parse_tour(p, "1 3 3 4\n", 4).expect_err("twice").line, 1);
        assert!(parse_tour(p, "1 3 2\nEOF\n", 4).expect_err("short").message.contains("3 of 4"));
        assert!(parse_tour(p, section, 5).is_err());
    }
}
