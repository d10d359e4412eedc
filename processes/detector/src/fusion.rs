//! Fusing detections into the semantic map (paper 5.1).
//!
//! - **Association.** Each frame, detections and objects (tentative or confirmed) of the same class
//!   are paired when their horizontal distance is at most `association_distance_m` (plus the
//!   detection's `position_tolerance_m` when its box is cut by the image border); pairs are
//!   taken greedily, nearest first, one detection per object and one object per detection (two
//!   boxes in one frame are two objects). The distance is horizontal because the height of a
//!   box-centre estimate varies with the viewing angle much more than its plan position, and
//!   objects of one class are hardly ever stacked.
//! - **Fusion.** The position is the mean of the observations weighted by `1 / max(d, 0.5 m)^2`,
//!   `d` the observation's distance: depth noise and the angular error of the pose both grow
//!   with distance. A truncated box's centre is not the object's, so its weight is quartered. The object counts its observations and keeps the best and the first
//!   confidence.
//! - **Verification.** An object first seen below `th_o` is a low-confidence object that needs
//!   verification; it is verified (at that observation's time) once any observation reaches
//!   `th_o`. An object first seen at or above `th_o` is verified at once. While verification
//!   is off ([`SemanticMap::set_verifying`]: a sequential mission's mapping phases), later
//!   observations fuse and count but do not verify.
//! - **Confirmation.** A new object is [`ObjectStatus::Tentative`] until it has been observed
//!   `min_observations` times (2) or verified; only then does it enter the map (the outputs, the
//!   message, the evaluation). A real detector's false positives flicker: they hardly ever recur
//!   at the same place with the same class, while a real object is seen in frame after frame.
//!   False positives never reach `th_o`, so a false positive seen once never enters the map.
//! - **Rejection.** [`SemanticMap::record_misses`] counts, for each unverified object, the frames
//!   that looked at it from within its verification distance with a clear line of sight and did
//!   not detect it; after `reject_after_misses` of them it is rejected. Rejected objects keep
//!   their id but no longer associate or appear in the outputs.
//! - **Capacity.** At most [`MAX_OBJECTS`] confirmed objects (the message's capacity); an object
//!   that would be confirmed beyond it is dropped (rejected) and counted.

use crate::camera::{FrameError, FrameView, Transform};
use crate::classes::ClassTable;
use crate::detect::Detection;
use crate::{DetectorConfig, MAX_OBJECTS};
use vantage_vocab::MissionPhase;

/// Where an object stands in the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectStatus {
    /// Seen fewer than `min_observations` times and never verified: not in the map yet.
    Tentative,
    /// Part of the map.
    Confirmed,
    /// Looked at closely and not found (or dropped at capacity): not part of the map.
    Rejected,
}

/// One object of the semantic map: the fields of the `ObjectMap` message's `MapObject`, plus
/// its status.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SemanticObject {
    pub id: u32,
    /// COCO class id, 0..80.
    pub class_id: u16,
    /// The fused centre in the map frame.
    pub position_m: [f64; 3],
    pub n_observations: u32,
    pub best_confidence: f32,
    pub first_confidence: f32,
    /// The first observation was below `th_o`: the object needs verification.
    pub low_confidence: bool,
    /// Some observation reached `th_o`.
    pub verified: bool,
    /// Simulated time of the first observation.
    pub first_seen_ns: u64,
    /// Simulated time of the first observation at or above `th_o`.
    pub verified_ns: Option<u64>,
    pub status: ObjectStatus,
    /// Where the camera stood (map frame, horizontal) for the most confident observation: a side
    /// from which the object is in sight. Verification viewpoints are sought on that side.
    #[serde(skip)]
    pub seen_from_m: [f64; 2],
}

impl SemanticObject {
    /// Whether the object is part of the map (confirmed).
    pub fn in_map(&self) -> bool {
        self.status == ObjectStatus::Confirmed
    }

    /// The bearing from the object to where the camera stood for its most confident observation.
    pub fn seen_from_rad(&self) -> f64 {
        (self.seen_from_m[1] - self.position_m[1]).atan2(self.seen_from_m[0] - self.position_m[0])
    }
}

/// The fusion state of an object that the outputs do not carry.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Track {
    weight: f64,
    last_seen_ns: u64,
    n_misses: u32,
}

/// What one [`SemanticMap::update`] changed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct UpdateSummary {
    /// Ids of the objects that entered the map (were confirmed), in detection order.
    pub new_objects: Vec<u32>,
    /// The subset of `new_objects` still unverified: new verification targets.
    pub new_low_confidence: Vec<u32>,
    /// Objects already in the map that reached `th_o` in this update.
    pub newly_verified: Vec<u32>,
    /// Objects dropped because the map was full.
    pub n_dropped: usize,
}

/// The fused object map.
#[derive(Debug, Clone, PartialEq)]
pub struct SemanticMap {
    th_o: f32,
    min_observations: u32,
    association_distance_m: f64,
    reject_after_misses: u32,
    occlusion_margin_m: f64,
    /// `DetectorConfig::verify_while_mapping`.
    verify_while_mapping: bool,
    /// Observations may verify objects (see [`SemanticMap::set_verifying`]).
    verifying: bool,
    objects: Vec<SemanticObject>,
    tracks: Vec<Track>,
    n_confirmed: usize,
    n_dropped: usize,
    version: u64,
}

/// Observations nearer than this weigh as if they were this far.
const MIN_WEIGHT_DISTANCE_M: f64 = 0.5;

/// The weight of an observation whose box is cut by the image border, relative to a whole one.
const TRUNCATED_WEIGHT: f64 = 0.25;

/// An object whose image point lies closer than this to the border is not looked at squarely.
const MISS_BORDER_PX: f64 = 2.0;

impl SemanticMap {
    pub fn new(config: &DetectorConfig) -> SemanticMap {
        SemanticMap {
            th_o: config.th_o as f32,
            min_observations: config.min_observations,
            association_distance_m: config.association_distance_m,
            reject_after_misses: config.reject_after_misses,
            occlusion_margin_m: config.occlusion_margin_m,
            verify_while_mapping: config.verify_while_mapping,
            verifying: true,
            objects: Vec::new(),
            tracks: Vec::new(),
            n_confirmed: 0,
            n_dropped: 0,
            version: 0,
        }
    }

    /// Every object ever created, tentative and rejected ones included, in id order (ids are
    /// indices).
    pub fn objects(&self) -> &[SemanticObject] {
        &self.objects
    }

    /// The objects that are part of the map (confirmed): what the `ObjectMap` message carries.
    pub fn confirmed(&self) -> impl Iterator<Item = &SemanticObject> {
        self.objects.iter().filter(|o| o.in_map())
    }

    pub fn get(&self, id: u32) -> Option<&SemanticObject> {
        self.objects.get(id as usize)
    }

    /// The number of confirmed objects, at most [`MAX_OBJECTS`].
    pub fn n_confirmed(&self) -> usize {
        self.n_confirmed
    }

    /// New objects dropped so far because the map was full.
    pub fn n_dropped(&self) -> usize {
        self.n_dropped
    }

    /// Grows by one whenever the content changes.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// The planner's mission phase (`None` without a planner, or for a code this build does not
    /// know): a sequential mission verifies the low-confidence objects only after its geometric
    /// mapping (paper 6.2), so while it explores or covers, observations do not verify (unless
    /// `verify_while_mapping`). Every other phase verifies.
    pub fn set_phase(&mut self, phase: Option<MissionPhase>) {
        let mapping = matches!(phase, Some(MissionPhase::Exploring | MissionPhase::Covering));
        self.set_verifying(self.verify_while_mapping || !mapping);
    }

    /// Whether later observations verify low-confidence objects (on when the map is made).
    /// Off, they still fuse, count and confirm; an object first seen at or above `th_o` is still
    /// verified at once, since that is a detection, not a second look.
    pub fn set_verifying(&mut self, on: bool) {
        self.verifying = on;
    }

    /// Fuses one frame's detections, observed at simulated time `time_ns`.
    pub fn update(&mut self, detections: &[Detection], time_ns: u64) -> UpdateSummary {
        let mut summary = UpdateSummary::default();
        if detections.is_empty() {
            return summary;
        }
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (d_idx, d) in detections.iter().enumerate() {
            for (o_idx, o) in self.objects.iter().enumerate() {
                if o.status == ObjectStatus::Rejected || o.class_id != d.class_id {
                    continue;
                }
                let dist = (o.position_m[0] - d.position_m[0]).hypot(o.position_m[1] - d.position_m[1]);
                if dist <= self.association_distance_m + d.position_tolerance_m {
                    pairs.push((dist, d_idx, o_idx));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut object_of: Vec<Option<usize>> = vec![None; detections.len()];
        let mut taken = vec![false; self.objects.len()];
        for (_, d_idx, o_idx) in pairs {
            if object_of[d_idx].is_none() && !taken[o_idx] {
                object_of[d_idx] = Some(o_idx);
                taken[o_idx] = true;
            }
        }
        for (d, o_idx) in detections.iter().zip(object_of) {
            match o_idx {
                Some(o_idx) => self.fuse(o_idx, d, time_ns, &mut summary),
                None => self.create(d, time_ns, &mut summary),
            }
        }
        self.version += 1;
        summary
    }

    fn fuse(&mut self, o_idx: usize, d: &Detection, time_ns: u64, summary: &mut UpdateSummary) {
        let (o, t) = (&mut self.objects[o_idx], &mut self.tracks[o_idx]);
        let w = observation_weight(d);
        let total = t.weight + w;
        for (p, q) in o.position_m.iter_mut().zip(d.position_m) {
            *p = (*p * t.weight + q * w) / total;
        }
        t.weight = total;
        t.last_seen_ns = time_ns;
        t.n_misses = 0;
        o.n_observations += 1;
        if d.confidence > o.best_confidence {
            o.best_confidence = d.confidence;
            o.seen_from_m = d.camera_m;
        }
        if !o.verified && self.verifying && d.confidence >= self.th_o {
            o.verified = true;
            o.verified_ns = Some(time_ns);
            if o.in_map() {
                summary.newly_verified.push(o.id);
            }
        }
        if o.status == ObjectStatus::Tentative && (o.verified || o.n_observations >= self.min_observations) {
            self.confirm(o_idx, summary);
        }
    }

    fn create(&mut self, d: &Detection, time_ns: u64, summary: &mut UpdateSummary) {
        let id = self.objects.len() as u32;
        let verified = d.confidence >= self.th_o;
        self.objects.push(SemanticObject {
            id,
            class_id: d.class_id,
            position_m: d.position_m,
            n_observations: 1,
            best_confidence: d.confidence,
            first_confidence: d.confidence,
            low_confidence: !verified,
            verified,
            first_seen_ns: time_ns,
            verified_ns: verified.then_some(time_ns),
            status: ObjectStatus::Tentative,
            seen_from_m: d.camera_m,
        });
        self.tracks.push(Track { weight: observation_weight(d), last_seen_ns: time_ns, n_misses: 0 });
        if verified || self.min_observations <= 1 {
            self.confirm(id as usize, summary);
        }
    }

    /// A tentative object enters the map, or is dropped when the map is full.
    fn confirm(&mut self, o_idx: usize, summary: &mut UpdateSummary) {
        let o = &mut self.objects[o_idx];
        if self.n_confirmed >= MAX_OBJECTS {
            o.status = ObjectStatus::Rejected;
            self.n_dropped += 1;
            summary.n_dropped += 1;
            return;
        }
        o.status = ObjectStatus::Confirmed;
        self.n_confirmed += 1;
        summary.new_objects.push(o.id);
        if !o.verified {
            summary.new_low_confidence.push(o.id);
        }
    }

    /// After [`SemanticMap::update`] with the same frame: counts a miss for every unverified
    /// object not seen at `time_ns` that the frame looks at squarely (its centre projects inside
    /// the image, away from the border, within the depth range), from within its class's
    /// verification distance, with a clear line of sight (the measured depth there is not nearer
    /// than the object's front by more than `occlusion_margin_m`; no depth at all counts as
    /// clear: a real object there would have returned one). Returns the ids rejected now.
    pub fn record_misses(
        &mut self,
        frame: &FrameView,
        classes: &ClassTable,
        time_ns: u64,
    ) -> Result<Vec<u32>, FrameError> {
        frame.check()?;
        let cam = frame.camera;
        let tf = Transform::new(&cam.pose);
        let mut rejected = Vec::new();
        for (o, t) in self.objects.iter_mut().zip(&mut self.tracks) {
            if o.verified || o.status == ObjectStatus::Rejected || t.last_seen_ns == time_ns {
                continue;
            }
            let Some(info) = classes.get(o.class_id) else { continue };
            if cam.horizontal_distance(o.position_m) > info.d_verify_m {
                continue;
            }
            let Some([u, v, z]) = cam.project_with(&tf, o.position_m) else { continue };
            let inside = |x: f64, n: usize| x >= MISS_BORDER_PX && x <= n as f64 - 1.0 - MISS_BORDER_PX;
            if !inside(u, cam.pinhole.width)
                || !inside(v, cam.pinhole.height)
                || z < cam.pinhole.range_min_m
                || z > cam.pinhole.range_max_m
            {
                continue;
            }
            let (u, v) = (u.round() as usize, v.round() as usize);
            let mut nearest = f64::INFINITY;
            for vv in v - 1..=v + 1 {
                for uu in u - 1..=u + 1 {
                    let d = frame.depth_m[vv * cam.pinhole.width + uu];
                    if d > 0.0 && d.is_finite() {
                        nearest = nearest.min(f64::from(d));
                    }
                }
            }
            if nearest < z - 0.5 * info.depth_m() - self.occlusion_margin_m {
                continue;
            }
            t.n_misses += 1;
            if t.n_misses >= self.reject_after_misses {
                if o.in_map() {
                    self.n_confirmed -= 1;
                }
                o.status = ObjectStatus::Rejected;
                rejected.push(o.id);
            }
        }
        if !rejected.is_empty() {
            self.version += 1;
        }
        Ok(rejected)
    }
}

fn observation_weight(d: &Detection) -> f64 {
    let r = if d.distance_m.is_finite() { d.distance_m.max(MIN_WEIGHT_DISTANCE_M) } else { 1e6 };
    let partial = if d.position_tolerance_m > 0.0 { TRUNCATED_WEIGHT } else { 1.0 };
    partial / (r * r)
}
