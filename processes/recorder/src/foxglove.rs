//! Foxglove's message schemas, written as JSON Schema for JSON-encoded MCAP channels, and the
//! messages themselves as serde types. Field names and enum values follow Foxglove's published
//! schemas (`foxglove.Grid`, `foxglove.LaserScan`, ...), so that Foxglove opens the channels with
//! its own panels. Byte fields travel as base64 strings, timestamps as `{sec, nsec}`.

use serde::Serialize;
use serde_json::{Value, json};

/// The MCAP schema encoding and message encoding of every channel.
pub const SCHEMA_ENCODING: &str = "jsonschema";
pub const MESSAGE_ENCODING: &str = "json";

/// A point in time: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Time {
    pub sec: u32,
    pub nsec: u32,
}

impl Time {
    /// The time of a stamp in nanoseconds. Simulated stamps fit in `u32` seconds (136 years).
    pub fn from_ns(ns: u64) -> Time {
        Time { sec: u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX), nsec: (ns % 1_000_000_000) as u32 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector2 {
    pub x: f64,
    pub y: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    pub const IDENTITY: Quaternion = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 };

    /// A rotation by `yaw` about +z.
    pub fn from_yaw(yaw: f64) -> Quaternion {
        let (s, c) = (yaw * 0.5).sin_cos();
        Quaternion { x: 0.0, y: 0.0, z: s, w: c }
    }

    /// From `[w, x, y, z]` (`vantage_geometry::Pose3::rotation_wxyz`).
    pub fn from_wxyz(q: [f64; 4]) -> Quaternion {
        Quaternion { x: q[1], y: q[2], z: q[3], w: q[0] }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

impl Pose {
    pub const IDENTITY: Pose = Pose { position: Vector3 { x: 0.0, y: 0.0, z: 0.0 }, orientation: Quaternion::IDENTITY };

    /// A pose on the floor plane.
    pub fn planar(x: f64, y: f64, yaw: f64) -> Pose {
        Pose { position: Vector3 { x, y, z: 0.0 }, orientation: Quaternion::from_yaw(yaw) }
    }

    pub fn at(x: f64, y: f64, z: f64) -> Pose {
        Pose { position: Vector3 { x, y, z }, orientation: Quaternion::IDENTITY }
    }
}

/// A colour, each component in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    pub fn rgb(c: [u8; 3]) -> Color {
        Color { r: f64::from(c[0]) / 255.0, g: f64::from(c[1]) / 255.0, b: f64::from(c[2]) / 255.0, a: 1.0 }
    }
}

/// `foxglove.PackedElementField`'s numeric types.
pub mod numeric_type {
    pub const INT8: u32 = 2;
    pub const FLOAT32: u32 = 7;
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PackedElementField {
    pub name: String,
    pub offset: u32,
    /// A [`numeric_type`].
    #[serde(rename = "type")]
    pub numeric_type: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grid {
    pub timestamp: Time,
    pub frame_id: String,
    /// The grid's corner of cell (0, 0); columns along +x, rows along +y.
    pub pose: Pose,
    pub column_count: u32,
    pub cell_size: Vector2,
    pub row_stride: u32,
    pub cell_stride: u32,
    pub fields: Vec<PackedElementField>,
    /// Base64.
    pub data: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LaserScan {
    pub timestamp: Time,
    pub frame_id: String,
    pub pose: Pose,
    pub start_angle: f64,
    pub end_angle: f64,
    pub ranges: Vec<f64>,
    pub intensities: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RawImage {
    pub timestamp: Time,
    pub frame_id: String,
    pub width: u32,
    pub height: u32,
    pub encoding: String,
    pub step: u32,
    /// Base64.
    pub data: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointCloud {
    pub timestamp: Time,
    pub frame_id: String,
    pub pose: Pose,
    pub point_stride: u32,
    pub fields: Vec<PackedElementField>,
    /// Base64.
    pub data: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseInFrame {
    pub timestamp: Time,
    pub frame_id: String,
    pub pose: Pose,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    pub timestamp: Time,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `foxglove.SceneEntityDeletion`'s types.
pub mod deletion_type {
    pub const ALL: u32 = 1;
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntityDeletion {
    pub timestamp: Time,
    #[serde(rename = "type")]
    pub deletion_type: u32,
    pub id: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpherePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CubePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.LinePrimitive`'s types.
pub mod line_type {
    pub const LINE_STRIP: u32 = 0;
    pub const LINE_LIST: u32 = 2;
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePrimitive {
    /// A [`line_type`].
    #[serde(rename = "type")]
    pub line_type: u32,
    pub pose: Pose,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Vector3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextPrimitive {
    pub pose: Pose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Duration {
    pub sec: i32,
    pub nsec: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    /// Zero: until replaced.
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    /// Primitives of kinds the recorder does not draw: always empty, and present because a
    /// JSON message has no defaults for missing fields.
    pub arrows: Vec<Value>,
    pub cubes: Vec<CubePrimitive>,
    pub spheres: Vec<SpherePrimitive>,
    pub cylinders: Vec<Value>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: Vec<Value>,
    pub texts: Vec<TextPrimitive>,
    pub models: Vec<Value>,
}

impl SceneEntity {
    /// An empty entity in `frame_id` that lasts until it is replaced.
    pub fn new(timestamp: Time, frame_id: &str, id: String) -> SceneEntity {
        SceneEntity {
            timestamp,
            frame_id: frame_id.into(),
            id,
            lifetime: Duration { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneUpdate {
    pub deletions: Vec<SceneEntityDeletion>,
    pub entities: Vec<SceneEntity>,
}

// ---- The schemas. ----

fn object(title: &str, properties: Value) -> Value {
    json!({ "type": "object", "title": title, "properties": properties })
}

fn number() -> Value {
    json!({ "type": "number" })
}

fn integer() -> Value {
    json!({ "type": "integer", "minimum": 0 })
}

fn string() -> Value {
    json!({ "type": "string" })
}

fn boolean() -> Value {
    json!({ "type": "boolean" })
}

fn bytes() -> Value {
    json!({ "type": "string", "contentEncoding": "base64" })
}

fn array(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

fn enumeration(title: &str, values: &[(&str, u32)]) -> Value {
    let one_of: Vec<Value> = values.iter().map(|(name, v)| json!({ "title": name, "const": v })).collect();
    json!({ "title": title, "oneOf": one_of })
}

fn time() -> Value {
    object("time", json!({ "sec": integer(), "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 } }))
}

fn duration() -> Value {
    object("duration", json!({ "sec": { "type": "integer" }, "nsec": { "type": "integer", "minimum": 0 } }))
}

fn vector2() -> Value {
    object("foxglove.Vector2", json!({ "x": number(), "y": number() }))
}

fn vector3(title: &str) -> Value {
    object(title, json!({ "x": number(), "y": number(), "z": number() }))
}

fn quaternion() -> Value {
    object("foxglove.Quaternion", json!({ "x": number(), "y": number(), "z": number(), "w": number() }))
}

fn pose() -> Value {
    object("foxglove.Pose", json!({ "position": vector3("foxglove.Vector3"), "orientation": quaternion() }))
}

fn color() -> Value {
    object("foxglove.Color", json!({ "r": number(), "g": number(), "b": number(), "a": number() }))
}

fn packed_element_field() -> Value {
    let numeric = enumeration(
        "foxglove.NumericType",
        &[
            ("UNKNOWN", 0),
            ("UINT8", 1),
            ("INT8", 2),
            ("UINT16", 3),
            ("INT16", 4),
            ("UINT32", 5),
            ("INT32", 6),
            ("FLOAT32", 7),
            ("FLOAT64", 8),
        ],
    );
    object("foxglove.PackedElementField", json!({ "name": string(), "offset": integer(), "type": numeric }))
}

fn top(name: &str, properties: Value) -> Value {
    let mut schema = object(name, properties);
    schema["$comment"] = json!("vantage's JSON Schema of the Foxglove message of this name");
    schema
}

fn scene_entity() -> Value {
    let primitive =
        |title: &str| object(title, json!({ "pose": pose(), "size": vector3("foxglove.Vector3"), "color": color() }));
    let line_type = enumeration("foxglove.LineType", &[("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)]);
    let line = object(
        "foxglove.LinePrimitive",
        json!({
            "type": line_type,
            "pose": pose(),
            "thickness": number(),
            "scale_invariant": boolean(),
            "points": array(vector3("foxglove.Point3")),
            "color": color(),
            "colors": array(color()),
            "indices": array(integer()),
        }),
    );
    let text = object(
        "foxglove.TextPrimitive",
        json!({
            "pose": pose(),
            "billboard": boolean(),
            "font_size": number(),
            "scale_invariant": boolean(),
            "color": color(),
            "text": string(),
        }),
    );
    object(
        "foxglove.SceneEntity",
        json!({
            "timestamp": time(),
            "frame_id": string(),
            "id": string(),
            "lifetime": duration(),
            "frame_locked": boolean(),
            "metadata": array(object("foxglove.KeyValuePair", json!({ "key": string(), "value": string() }))),
            "arrows": array(json!({ "type": "object", "title": "foxglove.ArrowPrimitive" })),
            "cubes": array(primitive("foxglove.CubePrimitive")),
            "spheres": array(primitive("foxglove.SpherePrimitive")),
            "cylinders": array(json!({ "type": "object", "title": "foxglove.CylinderPrimitive" })),
            "lines": array(line),
            "triangles": array(json!({ "type": "object", "title": "foxglove.TriangleListPrimitive" })),
            "texts": array(text),
            "models": array(json!({ "type": "object", "title": "foxglove.ModelPrimitive" })),
        }),
    )
}

/// The JSON Schema of a Foxglove message by its schema name, or of one of vantage's own JSON
/// channels (`vantage.*`); `None` for a name this recorder does not write.
pub fn schema(name: &str) -> Option<Value> {
    let stamped = |extra: Value| {
        let mut p = json!({ "timestamp": time(), "frame_id": string() });
        if let (Some(p), Some(extra)) = (p.as_object_mut(), extra.as_object()) {
            p.extend(extra.clone());
        }
        p
    };
    let s = match name {
        "foxglove.Grid" => top(
            name,
            stamped(json!({
                "pose": pose(),
                "column_count": integer(),
                "cell_size": vector2(),
                "row_stride": integer(),
                "cell_stride": integer(),
                "fields": array(packed_element_field()),
                "data": bytes(),
            })),
        ),
        "foxglove.LaserScan" => top(
            name,
            stamped(json!({
                "pose": pose(),
                "start_angle": number(),
                "end_angle": number(),
                "ranges": array(number()),
                "intensities": array(number()),
            })),
        ),
        "foxglove.RawImage" => top(
            name,
            stamped(json!({
                "width": integer(),
                "height": integer(),
                "encoding": string(),
                "step": integer(),
                "data": bytes(),
            })),
        ),
        "foxglove.PointCloud" => top(
            name,
            stamped(json!({
                "pose": pose(),
                "point_stride": integer(),
                "fields": array(packed_element_field()),
                "data": bytes(),
            })),
        ),
        "foxglove.PoseInFrame" => top(name, stamped(json!({ "pose": pose() }))),
        "foxglove.FrameTransform" => top(
            name,
            json!({
                "timestamp": time(),
                "parent_frame_id": string(),
                "child_frame_id": string(),
                "translation": vector3("foxglove.Vector3"),
                "rotation": quaternion(),
            }),
        ),
        "foxglove.SceneUpdate" => {
            let deletion_type = enumeration("foxglove.SceneEntityDeletionType", &[("MATCHING_ID", 0), ("ALL", 1)]);
            top(
                name,
                json!({
                    "deletions": array(object(
                        "foxglove.SceneEntityDeletion",
                        json!({ "timestamp": time(), "type": deletion_type, "id": string() }),
                    )),
                    "entities": array(scene_entity()),
                }),
            )
        }
        "vantage.Mission" => object(
            name,
            json!({
                "timestamp": time(),
                "phase": string(),
                "done": boolean(),
                "completed": boolean(),
                "termination": string(),
                "n_replans": integer(),
                "n_reached": object("vantage.ByKind", json!({
                    "exploration": integer(), "coverage": integer(), "verification": integer(), "route": integer(),
                })),
                "n_dropped": integer(),
                "sets_version": integer(),
                "triggers": array(string()),
                "exploration_complete": boolean(),
                "coverage_complete": boolean(),
                "verification_complete": boolean(),
            }),
        ),
        "vantage.StageCompute" => object(
            name,
            json!({
                "timestamp": time(),
                "tick": integer(),
                "stage_id": integer(),
                "stage": string(),
                "compute_ms": number(),
            }),
        ),
        _ => return None,
    };
    Some(s)
}

/// Base64 (the standard alphabet, padded), as JSON carries Foxglove's byte fields.
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], chunk.get(1).copied().unwrap_or(0), chunk.get(2).copied().unwrap_or(0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(char::from(ALPHABET[((n >> shift) & 63) as usize]));
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_standard_test_vectors() {
        for (input, expected) in
            [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("foobar", "Zm9vYmFy")]
        {
            assert_eq!(base64(input.as_bytes()), expected, "{input:?}");
        }
        assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
    }

    #[test]
    fn every_message_type_has_a_schema_naming_its_fields() {
        let grid = serde_json::to_value(Grid {
            timestamp: Time::from_ns(1_500_000_000),
            frame_id: "map".into(),
            pose: Pose::IDENTITY,
            column_count: 1,
            cell_size: Vector2 { x: 0.05, y: 0.05 },
            row_stride: 1,
            cell_stride: 1,
            fields: vec![],
            data: String::new(),
        })
        .expect("serialises");
        let grid_schema = schema("foxglove.Grid").expect("a schema");
        let fields = |v: &Value| -> Vec<String> {
            let mut k: Vec<String> = v.as_object().map(|o| o.keys().cloned().collect()).unwrap_or_default();
            k.sort();
            k
        };
        assert_eq!(fields(&grid), fields(&grid_schema["properties"]));
        assert_eq!(grid["timestamp"], json!({ "sec": 1, "nsec": 500_000_000 }));
        for name in [
            "foxglove.LaserScan",
            "foxglove.RawImage",
            "foxglove.PointCloud",
            "foxglove.PoseInFrame",
            "foxglove.FrameTransform",
            "foxglove.SceneUpdate",
            "vantage.Mission",
            "vantage.StageCompute",
        ] {
            let s = schema(name).expect("a schema");
            assert_eq!(s["title"], name);
            assert_eq!(s["type"], "object");
        }
        assert!(schema("foxglove.Nope").is_none());
        let entity = serde_json::to_value(SceneEntity::new(Time::from_ns(0), "map", "x".into())).expect("serialises");
        let update = schema("foxglove.SceneUpdate").expect("a schema");
        assert_eq!(fields(&entity), fields(&update["properties"]["entities"]["items"]["properties"]));
    }

    #[test]
    fn yaw_quaternion_is_a_unit_rotation_about_z() {
        let q = Quaternion::from_yaw(std::f64::consts::FRAC_PI_2);
        assert!((q.z - 0.5f64.sqrt()).abs() < 1e-12 && (q.w - 0.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(q.x, 0.0);
    }
}
