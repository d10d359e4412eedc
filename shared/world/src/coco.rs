//! The 80 COCO class names with their ids (0..80), in the official spelling.

/// The class list, one name a line, id = line index.
const COCO_NAMES_TXT: &str = include_str!("../data/coco.names");

/// The number of COCO classes.
pub const N_CLASSES: usize = 80;

/// All class names, index = class id.
pub fn class_names() -> Vec<&'static str> {
    COCO_NAMES_TXT.lines().map(str::trim).filter(|l| !l.is_empty()).collect()
}

/// The id of a class name (exact, official spelling), or `None`.
pub fn class_id(name: &str) -> Option<u16> {
    COCO_NAMES_TXT.lines().map(str::trim).filter(|l| !l.is_empty()).position(|n| n == name).map(|i| i as u16)
}

/// The name of a class id, or `None` when out of range.
pub fn class_name(id: u16) -> Option<&'static str> {
    COCO_NAMES_TXT.lines().map(str::trim).filter(|l| !l.is_empty()).nth(usize::from(id))
}

/// The class name closest to a misspelt `name`, for error messages: a few common aliases
/// (Pascal VOC spellings such as `pottedplant`, `tvmonitor`, `sofa`), else the name with the
/// smallest edit distance when that distance is small compared with the name's length.
pub fn closest_class_name(name: &str) -> Option<&'static str> {
    let key: String = name.to_lowercase().chars().filter(|c| c.is_alphanumeric()).collect();
    let alias = match key.as_str() {
        "tvmonitor" | "television" | "monitor" => Some("tv"),
        "sofa" => Some("couch"),
        "diningtable" | "table" => Some("dining table"),
        "motorbike" => Some("motorcycle"),
        "aeroplane" | "plane" => Some("airplane"),
        "plant" => Some("potted plant"),
        "phone" | "mobilephone" | "cellphone" => Some("cell phone"),
        _ => None,
    };
    if alias.is_some() {
        return alias;
    }
    let (best, distance) = class_names()
        .into_iter()
        .map(|n| {
            let k: String = n.chars().filter(|c| c.is_alphanumeric()).collect();
            (n, edit_distance(&key, &k))
        })
        .min_by_key(|&(_, d)| d)?;
    let limit = (key.chars().count() / 3).max(1);
    (distance <= limit).then_some(best)
}

/// Levenshtein distance over characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitution = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = substitution.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_has_eighty_classes_with_paper_objects() {
        assert_eq!(class_names().len(), N_CLASSES);
        for name in ["laptop", "chair", "potted plant", "vase"] {
            let id = class_id(name).expect(name);
            assert_eq!(class_name(id), Some(name));
        }
        assert_eq!(class_id("person"), Some(0));
        assert_eq!(class_id("pottedplant"), None);
    }

    #[test]
    fn misspelt_names_get_a_suggestion() {
        assert_eq!(closest_class_name("pottedplant"), Some("potted plant"));
        assert_eq!(closest_class_name("Potted_Plant"), Some("potted plant"));
        assert_eq!(closest_class_name("laptpo"), Some("laptop"));
        assert_eq!(closest_class_name("tvmonitor"), Some("tv"));
        assert_eq!(closest_class_name("qqqqqqqq"), None);
    }

    #[test]
    fn coco_names_match_reference() {
        let Some(path) = vantage_tests::reference_data("coco.names") else { return };
        let reference = std::fs::read_to_string(&path).expect("the reference COCO names are readable");
        let reference: Vec<&str> = reference.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
        assert_eq!(class_names(), reference, "data/coco.names differs from {}", path.display());
    }
}
