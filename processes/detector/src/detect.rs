//! From one depth + instance frame to detections.
//!
//! One pass over the pixels gathers, per instance id, the pixel count and the bounding box. Each
//! instance with at least `min_pixels` pixels and a COCO class becomes a candidate:
//!
//! - **Depth.** The median depth of the instance's own pixels in a `(2w + 1)^2` window around
//!   the box centre (`w = centre_window_px`); when fewer than three of them belong to the
//!   instance (an L-shaped chair, an object seen through a gap), the median over all of the
//!   instance's pixels. The median ignores the few background pixels a noisy edge lets in.
//! - **Position.** The paper localises an object at its box centre's depth (section 5.1): the
//!   ray through the box centre, at that depth, is the visible surface point. A box's front
//!   surface is nearer than its centre, so the point is then moved away from the camera along
//!   the horizontal viewing direction: by `centre_offset_fraction` (0.5) of the class's typical
//!   depth (its thinner horizontal size: 0.25 m for a chair, 0.05 m for a screen), or to the
//!   middle of the horizontal range interval over which the instance's pixels are seen (10th to
//!   90th percentile) when that lies deeper, as for a screen seen obliquely. The camera pose
//!   comes from the estimated robot pose, so the position carries the pose estimate's error.
//! - **Distance.** The horizontal distance from the camera to that position, the distance the
//!   verification disks of section 5.2 are drawn with.
//! - **Visible fraction.** The pixel count over the pixels a typical object of the class would
//!   cover at that depth (`fx * fy * area / z^2`, the area being the side silhouette
//!   foreshortened by the viewing elevation plus the top face), clamped to 1, and multiplied by
//!   `truncation_factor` when the box touches the image border.
//! - **Confidence.** [`ConfidenceModel::confidence`] with a noise draw that mixes a fixed draw per
//!   instance (share `noise_correlation` of the variance) with a fresh draw per frame.
//! - **Class.** The instance's class; beyond the verification distance, with a probability
//!   rising linearly from 0 at `d_v` to `wrong_class_rate` at `2 d_v`, a uniformly drawn other
//!   class, its confidence multiplied by `wrong_class_confidence_factor` and capped at
//!   `false_positive_max_confidence` (below `th_o`): a confusion never verifies an object.
//!
//! Candidates scoring below `detection_threshold` are missed. With probability
//! `false_positive_rate` a frame also gets one false positive: a box of 7 to 17 pixels a side
//! around a random structure pixel with valid depth, of a random class, scoring in
//! `[detection_threshold, false_positive_max_confidence)`, localised like a real detection.
//!
//! Everything is deterministic for a seed and a sequence of frames. The per-frame work is one
//! pass over the pixels plus a pass over each candidate's window; buffers are reused.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use vantage_world::coco;

use crate::camera::{Camera, FrameError, FrameView, Transform};
use crate::classes::{ClassInfo, ClassTable};
use crate::confidence::ConfidenceModel;
use crate::{ConfigError, DetectorConfig};

/// Mixed into [`DetectorConfig::seed`] for the per-frame stream and the per-instance draws.
const FRAME_SEED_SALT: u64 = 0x2B6D_3000_0000_0005;
const INSTANCE_SEED_SALT: u64 = 0x5D37_EC70_0000_0005;

/// The fewest instance pixels in the centre window for its median to be used.
const MIN_WINDOW_PIXELS: usize = 3;

/// A pixel box, bounds inclusive: columns `u0..=u1`, rows `v0..=v1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BoundingBox {
    pub u0: u32,
    pub v0: u32,
    pub u1: u32,
    pub v1: u32,
}

impl BoundingBox {
    /// The centre in image coordinates (pixel centres at integers).
    pub fn centre(&self) -> [f64; 2] {
        [0.5 * f64::from(self.u0 + self.u1), 0.5 * f64::from(self.v0 + self.v1)]
    }

    pub fn width(&self) -> u32 {
        self.u1 - self.u0 + 1
    }

    pub fn height(&self) -> u32 {
        self.v1 - self.v0 + 1
    }

    /// Whether the box touches the border of a `width x height` image.
    pub fn touches_border(&self, width: usize, height: usize) -> bool {
        self.u0 == 0 || self.v0 == 0 || self.u1 as usize + 1 >= width || self.v1 as usize + 1 >= height
    }
}

/// One detected object in one frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Detection {
    /// COCO class id, 0..80 (wrong now and then at long range).
    pub class_id: u16,
    pub confidence: f32,
    pub bbox: BoundingBox,
    pub n_pixels: u32,
    /// The z-depth the object was localised at.
    pub depth_m: f64,
    /// The horizontal distance from the camera to `position_m`.
    pub distance_m: f64,
    /// The estimated object centre in the map frame.
    pub position_m: [f64; 3],
    /// In `[0, 1]`, see the module documentation.
    pub visible_fraction: f64,
    /// The box touches the image border.
    pub truncated: bool,
    /// How far `position_m` may be off because only part of the object is in the image: half
    /// the class's typical width for a truncated box, else 0. Fusion widens its association
    /// gate by this and gives the observation less weight.
    pub position_tolerance_m: f64,
    /// The camera's horizontal position in the map frame when it took the frame.
    pub camera_m: [f64; 2],
    /// The instance id the detection came from, 0 for a false positive. For tests and
    /// diagnostics only: fusion never reads it.
    pub instance: u16,
}

/// Per-instance statistics of one frame.
#[derive(Debug, Clone, Copy)]
struct InstanceStats {
    n: u32,
    u0: u32,
    v0: u32,
    u1: u32,
    v1: u32,
}

impl InstanceStats {
    const EMPTY: InstanceStats = InstanceStats { n: 0, u0: u32::MAX, v0: u32::MAX, u1: 0, v1: 0 };
}

/// The simulated detector: configuration, class table, random streams and reused buffers.
#[derive(Debug, Clone)]
pub struct Detector {
    config: DetectorConfig,
    model: ConfidenceModel,
    classes: ClassTable,
    rng: ChaCha8Rng,
    /// Indexed by instance id; only the entries in `touched` are non-empty.
    stats: Vec<InstanceStats>,
    touched: Vec<u16>,
    depths: Vec<f32>,
    /// The fixed noise draw of each instance id, NaN until first needed.
    instance_noise: Vec<f32>,
}

impl Detector {
    /// A detector with the built-in class table.
    pub fn new(config: &DetectorConfig) -> Result<Detector, ConfigError> {
        Detector::with_classes(config, ClassTable::builtin()?)
    }

    pub fn with_classes(config: &DetectorConfig, classes: ClassTable) -> Result<Detector, ConfigError> {
        config.validate()?;
        Ok(Detector {
            config: *config,
            model: ConfidenceModel::new(config),
            classes,
            rng: ChaCha8Rng::seed_from_u64(config.seed ^ FRAME_SEED_SALT),
            stats: Vec::new(),
            touched: Vec::new(),
            depths: Vec::new(),
            instance_noise: Vec::new(),
        })
    }

    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    pub fn model(&self) -> &ConfidenceModel {
        &self.model
    }

    pub fn classes(&self) -> &ClassTable {
        &self.classes
    }

    /// The detections of one frame, in instance id order, a false positive (if any) last.
    pub fn detect(&mut self, frame: &FrameView) -> Result<Vec<Detection>, FrameError> {
        frame.check()?;
        self.gather(frame);
        let cam = frame.camera;
        let tf = Transform::new(&cam.pose);
        let mut out = Vec::new();
        for k in 0..self.touched.len() {
            let id = self.touched[k];
            let s = self.stats[usize::from(id)];
            if (s.n as usize) < self.config.min_pixels {
                continue;
            }
            let Some((class_id, info)) = frame.class_of(id).and_then(|c| Some((c, *self.classes.get(c)?))) else {
                continue;
            };
            let bbox = BoundingBox { u0: s.u0, v0: s.v0, u1: s.u1, v1: s.v1 };
            let Some(depth) = self.localisation_depth(frame, id, &bbox) else { continue };
            let centre = bbox.centre();
            let visible_mid = self.visible_range_mid(frame, &tf, id, &bbox);
            let position = self.localise(&cam, &tf, centre, depth, &info, visible_mid);
            let distance = cam.horizontal_distance(position);
            let truncated = bbox.touches_border(cam.pinhole.width, cam.pinhole.height);
            let mut visible = visible_fraction(&cam, &tf, position, depth, s.n, &info);
            if truncated {
                visible *= self.config.truncation_factor;
            }

            let fresh: f64 = StandardNormal.sample(&mut self.rng);
            let rho = self.config.noise_correlation;
            let noise = rho.sqrt() * self.instance_noise(id) + (1.0 - rho).sqrt() * fresh;
            let mut confidence = self.model.confidence(distance, info.d_verify_m, visible, noise);

            let x = distance / info.d_verify_m;
            let p_wrong = self.config.wrong_class_rate * (x - 1.0).clamp(0.0, 1.0);
            let mut class_id = class_id;
            if self.rng.random::<f64>() < p_wrong {
                let other = self.rng.random_range(0..coco::N_CLASSES as u16 - 1);
                class_id = if other >= class_id { other + 1 } else { other };
                let weak = f64::from(confidence) * self.config.wrong_class_confidence_factor;
                confidence = weak.min(self.config.false_positive_max_confidence) as f32;
            }
            if f64::from(confidence) < self.config.detection_threshold {
                continue;
            }
            out.push(Detection {
                class_id,
                confidence,
                bbox,
                n_pixels: s.n,
                depth_m: depth,
                distance_m: distance,
                position_m: position,
                visible_fraction: visible,
                truncated,
                position_tolerance_m: if truncated { 0.5 * info.size_m[0] } else { 0.0 },
                camera_m: [cam.pose.translation[0], cam.pose.translation[1]],
                instance: id,
            });
        }
        if self.rng.random::<f64>() < self.config.false_positive_rate
            && let Some(fp) = self.false_positive(frame, &tf)
        {
            out.push(fp);
        }
        Ok(out)
    }

    /// One pass over the pixels: count and bounding box per instance id with valid depth.
    fn gather(&mut self, frame: &FrameView) {
        for &id in &self.touched {
            self.stats[usize::from(id)] = InstanceStats::EMPTY;
        }
        self.touched.clear();
        let width = frame.camera.pinhole.width;
        for (row, (depths, ids)) in
            frame.depth_m.chunks_exact(width).zip(frame.instance.chunks_exact(width)).enumerate()
        {
            for (col, (&z, &id)) in depths.iter().zip(ids).enumerate() {
                if id == 0 || !(z > 0.0 && z.is_finite()) {
                    continue;
                }
                let idx = usize::from(id);
                if idx >= self.stats.len() {
                    self.stats.resize(idx + 1, InstanceStats::EMPTY);
                }
                let s = &mut self.stats[idx];
                if s.n == 0 {
                    self.touched.push(id);
                }
                let (u, v) = (col as u32, row as u32);
                s.n += 1;
                s.u0 = s.u0.min(u);
                s.u1 = s.u1.max(u);
                s.v0 = s.v0.min(v);
                s.v1 = s.v1.max(v);
            }
        }
        self.touched.sort_unstable();
    }

    /// The median depth of the instance's pixels near the box centre, else over the whole box.
    fn localisation_depth(&mut self, frame: &FrameView, id: u16, bbox: &BoundingBox) -> Option<f64> {
        let w = self.config.centre_window_px as i64;
        let [cu, cv] = bbox.centre();
        let (cu, cv) = (cu.round() as i64, cv.round() as i64);
        let window = BoundingBox {
            u0: (cu - w).max(i64::from(bbox.u0)) as u32,
            v0: (cv - w).max(i64::from(bbox.v0)) as u32,
            u1: (cu + w).min(i64::from(bbox.u1)) as u32,
            v1: (cv + w).min(i64::from(bbox.v1)) as u32,
        };
        collect_depths(frame, id, &window, &mut self.depths);
        if self.depths.len() < MIN_WINDOW_PIXELS {
            collect_depths(frame, id, bbox, &mut self.depths);
        }
        median(&mut self.depths)
    }

    /// The object centre: the surface point on the ray through `centre` at z-depth `depth`,
    /// moved away from the camera along the horizontal viewing direction. With `k =
    /// centre_offset_fraction`, its horizontal range `r` becomes
    /// `r + k * max(class depth, 2 * (visible_mid - r))`: for `k = 0.5`, half the class's
    /// depth behind the surface point, or the middle of the visible range interval when the
    /// object visibly extends deeper (a screen seen obliquely, a table top seen from above).
    fn localise(
        &self,
        cam: &Camera,
        tf: &Transform,
        centre: [f64; 2],
        depth: f64,
        info: &ClassInfo,
        visible_mid: Option<f64>,
    ) -> [f64; 3] {
        let mut p = cam.back_project_with(tf, centre[0], centre[1], depth);
        let o = tf.origin();
        let (dx, dy) = (p[0] - o[0], p[1] - o[1]);
        let r = dx.hypot(dy);
        if r > 1e-9 {
            let seen_depth = visible_mid.map_or(0.0, |mid| 2.0 * (mid - r));
            let offset = self.config.centre_offset_fraction * info.depth_m().max(seen_depth);
            p[0] += dx / r * offset;
            p[1] += dy / r * offset;
        }
        p
    }

    /// The middle of the interval of horizontal ranges (10th to 90th percentile) from the camera
    /// to the instance's visible points: how deep the visible part of the object reaches.
    fn visible_range_mid(&mut self, frame: &FrameView, tf: &Transform, id: u16, bbox: &BoundingBox) -> Option<f64> {
        let cam = &frame.camera;
        let o = tf.origin();
        self.depths.clear();
        for v in bbox.v0 as usize..=bbox.v1 as usize {
            let row = v * cam.pinhole.width;
            for u in bbox.u0 as usize..=bbox.u1 as usize {
                let (z, i) = (frame.depth_m[row + u], frame.instance[row + u]);
                if i == id && z > 0.0 && z.is_finite() {
                    let p = cam.back_project_with(tf, u as f64, v as f64, f64::from(z));
                    self.depths.push((p[0] - o[0]).hypot(p[1] - o[1]) as f32);
                }
            }
        }
        if self.depths.is_empty() {
            return None;
        }
        let n = self.depths.len();
        let (lo, hi) = ((n - 1) / 10, (n - 1) - (n - 1) / 10);
        let r_hi = f64::from(*self.depths.select_nth_unstable_by(hi, f32::total_cmp).1);
        let r_lo = f64::from(*self.depths[..=hi].select_nth_unstable_by(lo, f32::total_cmp).1);
        Some(0.5 * (r_lo + r_hi))
    }

    /// The fixed noise draw of an instance, from its own seeded stream: independent of the order
    /// in which instances are first seen.
    fn instance_noise(&mut self, id: u16) -> f64 {
        let idx = usize::from(id);
        if idx >= self.instance_noise.len() {
            self.instance_noise.resize(idx + 1, f32::NAN);
        }
        if self.instance_noise[idx].is_nan() {
            let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed ^ INSTANCE_SEED_SALT ^ u64::from(id));
            let draw: f64 = StandardNormal.sample(&mut rng);
            self.instance_noise[idx] = draw as f32;
        }
        f64::from(self.instance_noise[idx])
    }

    /// A false positive on a random structure pixel with valid depth, or `None` when eight tries
    /// find none (a frame of mostly objects or no depth).
    fn false_positive(&mut self, frame: &FrameView, tf: &Transform) -> Option<Detection> {
        let cam = frame.camera;
        let n = cam.pinhole.width * cam.pinhole.height;
        let class_id = self.rng.random_range(0..coco::N_CLASSES as u16);
        let half = self.rng.random_range(3..=8u32);
        let (lo, hi) = (self.config.detection_threshold, self.config.false_positive_max_confidence);
        let confidence = lo + (hi - lo).max(0.0) * self.rng.random::<f64>();
        for _ in 0..8 {
            let i = self.rng.random_range(0..n);
            let z = frame.depth_m[i];
            if frame.instance[i] != 0 || !(z > 0.0 && z.is_finite()) {
                continue;
            }
            let (u, v) = ((i % cam.pinhole.width) as u32, (i / cam.pinhole.width) as u32);
            let bbox = BoundingBox {
                u0: u.saturating_sub(half),
                v0: v.saturating_sub(half),
                u1: (u + half).min(cam.pinhole.width as u32 - 1),
                v1: (v + half).min(cam.pinhole.height as u32 - 1),
            };
            let info = *self.classes.get(class_id)?;
            let depth = f64::from(z);
            let position = self.localise(&cam, tf, [f64::from(u), f64::from(v)], depth, &info, None);
            let n_pixels = bbox.width() * bbox.height();
            return Some(Detection {
                class_id,
                confidence: confidence as f32,
                bbox,
                n_pixels,
                depth_m: depth,
                distance_m: cam.horizontal_distance(position),
                position_m: position,
                visible_fraction: visible_fraction(&cam, tf, position, depth, n_pixels, &info),
                truncated: bbox.touches_border(cam.pinhole.width, cam.pinhole.height),
                position_tolerance_m: 0.0,
                camera_m: [cam.pose.translation[0], cam.pose.translation[1]],
                instance: 0,
            });
        }
        None
    }
}

/// The share of a typical object's expected pixels that `n_pixels` makes, clamped to 1.
fn visible_fraction(
    cam: &Camera,
    tf: &Transform,
    position: [f64; 3],
    depth: f64,
    n_pixels: u32,
    info: &ClassInfo,
) -> f64 {
    let o = tf.origin();
    let elevation = (o[2] - position[2]).atan2((position[0] - o[0]).hypot(position[1] - o[1]));
    let expected = cam.pinhole.fx * cam.pinhole.fy * info.projected_area_m2(elevation) / (depth * depth);
    if expected > 0.0 { (f64::from(n_pixels) / expected).min(1.0) } else { 1.0 }
}

/// The valid depths of instance `id` inside `window` (bounds inclusive, inside the image).
fn collect_depths(frame: &FrameView, id: u16, window: &BoundingBox, out: &mut Vec<f32>) {
    out.clear();
    let width = frame.camera.pinhole.width;
    for v in window.v0 as usize..=window.v1 as usize {
        let row = v * width;
        for i in row + window.u0 as usize..=row + window.u1 as usize {
            let z = frame.depth_m[i];
            if frame.instance[i] == id && z > 0.0 && z.is_finite() {
                out.push(z);
            }
        }
    }
}

/// The lower median, reordering `xs`; `None` when empty.
fn median(xs: &mut [f32]) -> Option<f64> {
    if xs.is_empty() {
        return None;
    }
    let mid = (xs.len() - 1) / 2;
    let (_, m, _) = xs.select_nth_unstable_by(mid, f32::total_cmp);
    Some(f64::from(*m))
}
