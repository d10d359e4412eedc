//! The per-class table: typical size and maximum verification distance of each of the 80 COCO
//! classes, from `data/verification_distances.toml` (its header states the rule; the paper's
//! Table 1 gives laptop 4 m, chair 4 m, potted plant 4 m and vase 3 m).

use std::collections::BTreeMap;
use vantage_world::coco;

/// The built-in table's file name in errors, and its text.
const TABLE_FILE: &str = "data/verification_distances.toml";
const TABLE_TOML: &str = include_str!("../data/verification_distances.toml");

/// The smallest and largest verification distance of the size rule.
pub const RULE_MIN_M: f64 = 1.5;
pub const RULE_MAX_M: f64 = 4.0;
/// The rule's factor: metres of verification distance per metre of `sqrt(side silhouette area)`.
pub const RULE_FACTOR: f64 = 14.0;

/// The size rule for classes the paper does not list:
/// `d_v = clamp(round_to_0.5(14 * sqrt(w * h)), 1.5, 4.0)` with `w` the mean horizontal extent
/// and `h` the height of the class's typical size `[width, depth, height]`.
pub fn verification_distance_rule(size_m: [f64; 3]) -> f64 {
    let silhouette = 0.5 * (size_m[0] + size_m[1]) * size_m[2];
    ((RULE_FACTOR * silhouette.sqrt() * 2.0).round() * 0.5).clamp(RULE_MIN_M, RULE_MAX_M)
}

/// One class of the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassInfo {
    /// `[width, depth, height]` of a typical object of the class, width >= depth.
    pub size_m: [f64; 3],
    /// The maximum verification distance: within it, verification always succeeds.
    pub d_verify_m: f64,
}

impl ClassInfo {
    /// The mean horizontal extent.
    pub fn mean_width_m(&self) -> f64 {
        0.5 * (self.size_m[0] + self.size_m[1])
    }

    /// The thinner horizontal extent: how deep the object typically is along the viewing
    /// direction (flat things such as screens and clocks face the room).
    pub fn depth_m(&self) -> f64 {
        self.size_m[0].min(self.size_m[1])
    }

    /// The area the object typically covers in the image, in square metres at unit distance,
    /// seen from `elevation_rad` above (the side silhouette foreshortened, plus the top face).
    pub fn projected_area_m2(&self, elevation_rad: f64) -> f64 {
        let (s, c) = elevation_rad.abs().min(std::f64::consts::FRAC_PI_2).sin_cos();
        self.mean_width_m() * self.size_m[2] * c + self.size_m[0] * self.size_m[1] * s
    }
}

/// A malformed class table, naming the file and, where it applies, the line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    #[error("{file}: {message}")]
    Syntax { file: String, message: String },
    #[error("{file}:{line}: {message}")]
    Entry { file: String, line: usize, message: String },
    #[error("{file}: no entry for the COCO class {name:?}")]
    Missing { file: String, name: &'static str },
}

/// The table of all 80 classes, indexed by COCO class id.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassTable {
    classes: Vec<ClassInfo>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct TableFile {
    classes: BTreeMap<String, toml::Spanned<Entry>>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    size_m: [f64; 3],
    d_verify_m: f64,
}

impl ClassTable {
    /// The built-in table. It is checked by the tests, so an error here is a bug.
    pub fn builtin() -> Result<ClassTable, TableError> {
        ClassTable::from_toml_str(TABLE_TOML, TABLE_FILE)
    }

    /// Parses and validates a table: every COCO class exactly once (TOML itself rejects a
    /// duplicate key), no unknown name, sizes and distances positive and finite; `file` names it
    /// in errors.
    pub fn from_toml_str(src: &str, file: &str) -> Result<ClassTable, TableError> {
        let parsed: TableFile =
            toml::from_str(src).map_err(|e| TableError::Syntax { file: file.to_string(), message: e.to_string() })?;
        let line_of = |offset: usize| src[..offset.min(src.len())].matches('\n').count() + 1;
        let mut classes: Vec<Option<ClassInfo>> = vec![None; coco::N_CLASSES];
        for (name, entry) in &parsed.classes {
            let line = line_of(entry.span().start);
            let error = |message: String| TableError::Entry { file: file.to_string(), line, message };
            let id = coco::class_id(name).ok_or_else(|| {
                let hint =
                    coco::closest_class_name(name).map(|n| format!(" (did you mean {n:?}?)")).unwrap_or_default();
                error(format!("{name:?} is not a COCO class{hint}"))
            })?;
            let e = entry.get_ref();
            if !e.size_m.iter().all(|s| s.is_finite() && *s > 0.0) {
                return Err(error(format!("{name}: size_m must be three positive lengths, got {:?}", e.size_m)));
            }
            if e.size_m[0] < e.size_m[1] {
                return Err(error(format!("{name}: size_m is [width, depth, height] with width >= depth")));
            }
            if !(e.d_verify_m.is_finite() && e.d_verify_m > 0.0) {
                return Err(error(format!("{name}: d_verify_m must be positive, got {}", e.d_verify_m)));
            }
            classes[usize::from(id)] = Some(ClassInfo { size_m: e.size_m, d_verify_m: e.d_verify_m });
        }
        let classes = classes
            .into_iter()
            .enumerate()
            .map(|(id, c)| {
                c.ok_or_else(|| TableError::Missing {
                    file: file.to_string(),
                    name: coco::class_name(id as u16).unwrap_or("?"),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(ClassTable { classes })
    }

    /// The entry of a class id, `None` beyond the 80 classes.
    pub fn get(&self, class_id: u16) -> Option<&ClassInfo> {
        self.classes.get(usize::from(class_id))
    }

    /// The maximum verification distance of a class id, `None` beyond the 80 classes.
    pub fn d_verify_m(&self, class_id: u16) -> Option<f64> {
        self.get(class_id).map(|c| c.d_verify_m)
    }

    pub fn len(&self) -> usize {
        self.classes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.classes.is_empty()
    }

    /// `(class id, entry)` in id order.
    pub fn iter(&self) -> impl Iterator<Item = (u16, &ClassInfo)> {
        self.classes.iter().enumerate().map(|(i, c)| (i as u16, c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_table_has_every_coco_class_exactly_once() {
        let table = ClassTable::builtin().unwrap();
        assert_eq!(table.len(), coco::N_CLASSES);
        // Exactly once: one line per class name in the file, no other entries.
        let entry_lines: Vec<&str> =
            TABLE_TOML.lines().filter(|l| !l.trim_start().starts_with('#') && l.contains("d_verify_m")).collect();
        assert_eq!(entry_lines.len(), coco::N_CLASSES);
        for name in coco::class_names() {
            let key = if name.contains(' ') { format!("\"{name}\" =") } else { format!("{name} =") };
            let n = entry_lines.iter().filter(|l| l.starts_with(&key)).count();
            assert_eq!(n, 1, "{name}");
        }
    }

    #[test]
    fn paper_table_1_distances_are_kept() {
        let table = ClassTable::builtin().unwrap();
        for (name, d) in [("laptop", 4.0), ("chair", 4.0), ("potted plant", 4.0), ("vase", 3.0)] {
            let id = coco::class_id(name).unwrap();
            assert_eq!(table.d_verify_m(id), Some(d), "{name}");
        }
    }

    #[test]
    fn every_other_class_follows_the_size_rule() {
        let table = ClassTable::builtin().unwrap();
        for (id, c) in table.iter() {
            let name = coco::class_name(id).unwrap();
            assert_eq!(c.d_verify_m, verification_distance_rule(c.size_m), "{name} {:?}", c.size_m);
        }
        // The rule was calibrated so that it reproduces Table 1 from the typical sizes as well.
        assert_eq!(verification_distance_rule([0.35, 0.25, 0.25]), 4.0);
        assert_eq!(verification_distance_rule([0.15, 0.15, 0.3]), 3.0);
        assert_eq!(verification_distance_rule([0.08, 0.08, 0.1]), RULE_MIN_M);
        assert_eq!(verification_distance_rule([2.0, 0.9, 0.85]), RULE_MAX_M);
    }

    #[test]
    fn unknown_class_is_an_error_naming_its_line() {
        let mut src = TABLE_TOML.to_string();
        src.push_str("pottedplant = { size_m = [0.4, 0.4, 0.6], d_verify_m = 4.0 }\n");
        let line = src.lines().count();
        let err = ClassTable::from_toml_str(&src, "t.toml").unwrap_err();
        let text = err.to_string();
        assert!(text.starts_with(&format!("t.toml:{line}:")), "{text}");
        assert!(text.contains("potted plant"), "{text}");
    }

    #[test]
    fn duplicate_missing_and_bad_entries_are_errors() {
        let dup = format!("{TABLE_TOML}chair = {{ size_m = [0.5, 0.5, 0.9], d_verify_m = 4.0 }}\n");
        let err = ClassTable::from_toml_str(&dup, "t.toml").unwrap_err();
        assert!(matches!(err, TableError::Syntax { .. }), "{err}");
        assert!(err.to_string().contains("line"), "{err}");

        let missing: String =
            TABLE_TOML.lines().filter(|l| !l.starts_with("toothbrush")).map(|l| format!("{l}\n")).collect();
        let err = ClassTable::from_toml_str(&missing, "t.toml").unwrap_err();
        assert_eq!(err, TableError::Missing { file: "t.toml".into(), name: "toothbrush" });

        let bad = TABLE_TOML.replace(
            "vase = { size_m = [0.15, 0.15, 0.3], d_verify_m = 3.0 }",
            "vase = { size_m = [0.15, 0.15, 0.3], d_verify_m = -3.0 }",
        );
        assert_ne!(bad, TABLE_TOML);
        let err = ClassTable::from_toml_str(&bad, "t.toml").unwrap_err();
        let line = bad.lines().position(|l| l.starts_with("vase")).unwrap() + 1;
        assert!(err.to_string().starts_with(&format!("t.toml:{line}: vase")), "{err}");
    }
}
