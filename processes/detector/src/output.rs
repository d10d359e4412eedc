//! `semantic_map.json`: the objects of the map (confirmed), one record each.

use crate::fusion::SemanticObject;

/// One object of `semantic_map.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SemanticMapEntry {
    pub id: u32,
    /// The COCO class name.
    pub class: String,
    pub class_id: u16,
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub best_confidence: f32,
    pub first_confidence: f32,
    pub low_confidence: bool,
    pub verified: bool,
    pub n_observations: u32,
    /// Simulated time of the first observation, in seconds.
    pub first_seen_s: f64,
    /// Simulated time of verification in seconds, `null` while unverified.
    pub verified_s: Option<f64>,
}

/// The whole of `semantic_map.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SemanticMapFile {
    pub objects: Vec<SemanticMapEntry>,
}

impl From<&SemanticObject> for SemanticMapEntry {
    fn from(o: &SemanticObject) -> Self {
        SemanticMapEntry {
            id: o.id,
            class: vantage_world::coco::class_name(o.class_id).unwrap_or("unknown").to_string(),
            class_id: o.class_id,
            x: o.position_m[0],
            y: o.position_m[1],
            z: o.position_m[2],
            best_confidence: o.best_confidence,
            first_confidence: o.first_confidence,
            low_confidence: o.low_confidence,
            verified: o.verified,
            n_observations: o.n_observations,
            first_seen_s: o.first_seen_ns as f64 * 1e-9,
            verified_s: o.verified_ns.map(|t| t as f64 * 1e-9),
        }
    }
}

impl SemanticMapFile {
    /// The file's content for `objects`; tentative and rejected objects are left out.
    pub fn new(objects: &[SemanticObject]) -> SemanticMapFile {
        SemanticMapFile { objects: objects.iter().filter(|o| o.in_map()).map(SemanticMapEntry::from).collect() }
    }
}

/// `semantic_map.json` for `objects` (tentative and rejected ones left out): `{"objects": [...]}`.
pub fn semantic_map_json(objects: &[SemanticObject]) -> serde_json::Value {
    serde_json::to_value(SemanticMapFile::new(objects)).unwrap_or(serde_json::Value::Null)
}
