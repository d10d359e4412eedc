//! The simulated object detector (a stand-in for YOLOv2 over the 80 COCO classes, paper section
//! 5.1) and the fused semantic map it feeds (paper 5.1-5.2).
//!
//! Architecture invariant: pure logic. No IPC, no wall clock, no ground truth: the detector reads
//! only a depth frame, its per-pixel instance ids with their classes (what the colour image would
//! show) and the camera pose computed from the *estimated* robot pose. Every random draw comes from
//! a `ChaCha8Rng` seeded from [`DetectorConfig::seed`]. `vantage_world` is used for the COCO class
//! names only.
//!
//! # One frame
//!
//! 1. [`Detector::detect`] turns a [`FrameView`] into [`Detection`]s: every object instance with
//!    at least [`DetectorConfig::min_pixels`] pixels gets a bounding box, a class, a confidence
//!    from the [`ConfidenceModel`] and a map-frame position (see [`detect`](mod@detect)); a few
//!    seeded false positives are added.
//! 2. [`SemanticMap::update`] fuses the detections into map objects (see [`fusion`]).
//!    New objects stay tentative until seen twice or verified.
//! 3. [`SemanticMap::record_misses`] rejects unverified objects that the camera looks straight
//!    at, within their verification distance, without detecting them: the negative outcome of a
//!    verification (a false positive, or a duplicate from a badly localised far sighting).
//!
//! The outputs are the objects of the map ([`semantic_map_json`] writes `semantic_map.json`) and,
//! for the evaluator, [`evaluate`] scores them against ground truth supplied by the caller.
//!
//! # For the process wrapper
//!
//! A `DepthFrame` message maps onto a [`FrameView`] field by field (`instance_class` is the
//! message's slice, `NO_CLASS` included); the camera pose is `Pose3::sensor_on_robot` of the
//! *estimated* robot pose with the message's mount. The `ObjectMap` message carries
//! [`SemanticMap::confirmed`] (at most [`MAX_OBJECTS`]) with `flags` from `low_confidence` and
//! `verified`, `verified_ns` 0 for `None`, and `version` from [`SemanticMap::version`].

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod camera;
pub mod classes;
mod confidence;
pub mod detect;
pub mod evaluation;
pub mod fusion;
mod output;

#[cfg(test)]
mod tests;

pub use camera::{Camera, FrameError, FrameView};
pub use classes::{ClassInfo, ClassTable, TableError};
pub use confidence::ConfidenceModel;
pub use detect::{BoundingBox, Detection, Detector};
pub use evaluation::{MATCH_DISTANCE_M, ObjectsReport, evaluate};
pub use fusion::{ObjectStatus, SemanticMap, SemanticObject, UpdateSummary};
pub use output::{SemanticMapEntry, SemanticMapFile, semantic_map_json};

/// `FrameView::instance_class` of an instance id that names no object (the message's `NO_CLASS`).
pub const NO_CLASS: u16 = u16::MAX;

/// The most objects a map holds (confirmed ones): the capacity of the `ObjectMap` message.
pub const MAX_OBJECTS: usize = 256;

/// The detector's parameters. Paper values are defaults; the rest are chosen so that the model
/// behaves like a detector (see [`ConfidenceModel`]).
/// Read from the process's TOML configuration: every field is optional, unknown keys are errors.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorConfig {
    /// The confidence that splits high from low confidence (paper: th_o = 0.5). An object first
    /// seen below it needs verification; any observation at or above it verifies the object.
    pub th_o: f64,
    /// The fewest pixels an instance must cover to be detected at all. The depth frame stands
    /// in for a colour image of four times its resolution in each direction (the Kinect's
    /// 640 x 480 against 160 x 120), so 12 pixels here are a 14 x 14 pixel box there, about the
    /// smallest object YOLOv2 finds.
    pub min_pixels: usize,
    /// The visible fraction from which the verification guarantee holds: inside its verification
    /// distance, an object at least this visible always scores `>= th_o`.
    pub min_visible_fraction: f64,
    /// The visible fraction of an instance whose box touches the image border is multiplied by
    /// this: a truncated object is only partly seen, however many pixels it covers.
    pub truncation_factor: f64,
    /// Detections below this confidence are dropped (the detector missed the object).
    pub detection_threshold: f64,
    /// The mean confidence of a fully visible object close to the camera.
    pub peak_confidence: f64,
    /// The mean confidence of a fully visible object at its verification distance `d_v`.
    pub mean_confidence_at_dv: f64,
    /// The mean confidence of a fully visible object at twice its verification distance.
    pub mean_confidence_at_2dv: f64,
    /// No detection scores above this.
    pub max_confidence: f64,
    /// The standard deviation of the confidence noise.
    pub noise_sigma: f64,
    /// The share of the noise variance that is fixed per object instance (how hard that object
    /// is to recognise), the rest being drawn afresh each frame. Without it, a far object seen in
    /// many frames would sooner or later be verified from afar by luck.
    pub noise_correlation: f64,
    /// The probability that a detection gets a wrong class, reached at twice the verification
    /// distance and beyond; it grows linearly from 0 at the verification distance.
    pub wrong_class_rate: f64,
    /// The confidence of a wrong-class detection is multiplied by this and capped at
    /// `false_positive_max_confidence`: confusions are weak and never verify an object.
    pub wrong_class_confidence_factor: f64,
    /// The expected number of false positives per frame (at most one is drawn per frame).
    pub false_positive_rate: f64,
    /// False positives score uniformly in `[detection_threshold, false_positive_max_confidence)`;
    /// keep it below `th_o` so that a false positive never verifies itself.
    pub false_positive_max_confidence: f64,
    /// A new object enters the map once observed this often (or at once when verified): a
    /// false positive, which flickers, stays out.
    pub min_observations: u32,
    /// A detection joins the nearest object of its class (tentative or confirmed) within this
    /// horizontal distance.
    pub association_distance_m: f64,
    /// The half-width in pixels of the window around the box centre whose median instance depth
    /// localises the object (2 gives a 5 x 5 window).
    pub centre_window_px: usize,
    /// The localised surface point is moved along the horizontal viewing direction by this
    /// fraction of the object's depth: the class's typical thinner horizontal size, or the depth
    /// over which the instance is visibly seen if larger (0.5: to the object's centre; 0: stay on
    /// the visible surface).
    pub centre_offset_fraction: f64,
    /// An unverified object is rejected after this many frames that looked at it within its
    /// verification distance, with a clear line of sight, without detecting it.
    pub reject_after_misses: u32,
    /// A measured depth this much nearer than an object's expected depth means the line of sight
    /// to it is blocked: such a frame is not a miss.
    pub occlusion_margin_m: f64,
    /// Verify objects in every mission phase. False (the default) follows the paper's ST_seq,
    /// which does the geometric mapping (exploration, then coverage) and then, in another round,
    /// verifies the low-confidence objects found on the way (paper 6.2): while the planner
    /// reports the sequential exploring or covering phase, observations fuse and count but do
    /// not verify. The integrated strategies, and pipelines without a planner, verify always.
    pub verify_while_mapping: bool,
    /// The run's seed; the detector's random stream is derived from it.
    pub seed: u64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            th_o: 0.5,
            min_pixels: 12,
            min_visible_fraction: 0.5,
            truncation_factor: 0.7,
            detection_threshold: 0.2,
            peak_confidence: 0.95,
            mean_confidence_at_dv: 0.78,
            mean_confidence_at_2dv: 0.42,
            max_confidence: 0.99,
            noise_sigma: 0.1,
            noise_correlation: 0.5,
            wrong_class_rate: 0.1,
            wrong_class_confidence_factor: 0.6,
            false_positive_rate: 0.01,
            false_positive_max_confidence: 0.45,
            min_observations: 2,
            association_distance_m: 0.5,
            centre_window_px: 2,
            centre_offset_fraction: 0.5,
            reject_after_misses: 3,
            occlusion_margin_m: 0.3,
            verify_while_mapping: false,
            seed: 0,
        }
    }
}

/// A detector configuration value out of its range, or a broken class table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("detector.{field}: {message}")]
    Invalid { field: &'static str, message: String },
    #[error(transparent)]
    Table(#[from] TableError),
}

impl DetectorConfig {
    /// Checks every value's range; the first problem is the error.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let unit = |field: &'static str, v: f64| -> Result<(), ConfigError> {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(ConfigError::Invalid { field, message: format!("must lie in [0, 1], got {v}") })
            }
        };
        let non_negative = |field: &'static str, v: f64| -> Result<(), ConfigError> {
            if v >= 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(ConfigError::Invalid { field, message: format!("must be finite and >= 0, got {v}") })
            }
        };
        unit("th_o", self.th_o)?;
        unit("min_visible_fraction", self.min_visible_fraction)?;
        unit("truncation_factor", self.truncation_factor)?;
        unit("detection_threshold", self.detection_threshold)?;
        unit("peak_confidence", self.peak_confidence)?;
        unit("mean_confidence_at_dv", self.mean_confidence_at_dv)?;
        unit("mean_confidence_at_2dv", self.mean_confidence_at_2dv)?;
        unit("max_confidence", self.max_confidence)?;
        unit("noise_correlation", self.noise_correlation)?;
        unit("wrong_class_rate", self.wrong_class_rate)?;
        unit("wrong_class_confidence_factor", self.wrong_class_confidence_factor)?;
        unit("false_positive_rate", self.false_positive_rate)?;
        unit("false_positive_max_confidence", self.false_positive_max_confidence)?;
        non_negative("noise_sigma", self.noise_sigma)?;
        non_negative("association_distance_m", self.association_distance_m)?;
        non_negative("centre_offset_fraction", self.centre_offset_fraction)?;
        non_negative("occlusion_margin_m", self.occlusion_margin_m)?;
        if !(self.peak_confidence > self.mean_confidence_at_dv
            && self.mean_confidence_at_dv > self.mean_confidence_at_2dv
            && self.mean_confidence_at_2dv > 0.0)
        {
            return Err(ConfigError::Invalid {
                field: "mean_confidence_at_dv",
                message: format!(
                    "need peak_confidence > mean_confidence_at_dv > mean_confidence_at_2dv > 0, got {} > {} > {}",
                    self.peak_confidence, self.mean_confidence_at_dv, self.mean_confidence_at_2dv
                ),
            });
        }
        if self.max_confidence < self.th_o {
            return Err(ConfigError::Invalid {
                field: "max_confidence",
                message: format!("must be at least th_o = {}, got {}", self.th_o, self.max_confidence),
            });
        }
        if self.false_positive_max_confidence < self.detection_threshold {
            return Err(ConfigError::Invalid {
                field: "false_positive_max_confidence",
                message: format!(
                    "must be at least detection_threshold = {}, got {}",
                    self.detection_threshold, self.false_positive_max_confidence
                ),
            });
        }
        if self.min_pixels == 0 {
            return Err(ConfigError::Invalid { field: "min_pixels", message: "must be at least 1".into() });
        }
        if self.reject_after_misses == 0 {
            return Err(ConfigError::Invalid { field: "reject_after_misses", message: "must be at least 1".into() });
        }
        Ok(())
    }
}
