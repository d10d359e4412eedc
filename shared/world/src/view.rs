//! Shortlists for many rays from one origin: a pinhole camera's frame ([`PinholeView`]) and a
//! laser's horizontal fan ([`FanView`], the same idea with sectors of the turn for tiles).
//!
//! A frame's rays all start at the camera and fan out over a small solid angle, so instead of
//! walking the whole hierarchy once per ray, the view sorts the boxes once per frame into the
//! tiles of the image they may cover (8 x 8 pixels; a box's tiles are those that meet the hull
//! of its projected corners), nearest first. A ray then tries only its tile's boxes: a slab test
//! on a box's grown map-frame bounds first, then the same single-precision box test as
//! [`World::cast_ray`]; it stops at the first box that lies farther than its best hit.
//!
//! The answer is the one [`World::cast_ray`] gives, bit for bit: the box test is the same
//! function of the box and the ray, the floor is the same double-precision plane, and a box is
//! accepted under the same rules (strictly nearer than the best so far, and than the floor).
//! Everything before the box test is conservative: boxes are grown by a millimetre (and tiles by
//! a pixel) before they are binned, bounded or measured, far more than the single-precision error
//! of a cast. Only the order in which boxes are tried differs, which matters only when two boxes
//! of different [`Part`]s are hit at exactly the same distance; then the ray is cast again
//! through the hierarchy, whose order decides as before.

use parry3d::query::Ray;
use vantage_geometry::Pose3;
use vantage_robot::{Pinhole, mount_to_optical};

use crate::world::to_vec;
use crate::{Part, World};

/// The side of a square tile of the image, in pixels.
const TILE_PX: usize = 8;

/// How much a box is grown (on every side) before it is binned and its distance is taken.
const GROW_M: f64 = 1e-3;

/// A box with a corner nearer to the camera's image plane than this (or behind it) covers the
/// whole image: its projection is not bounded by its corners'.
const NEAR_PLANE_M: f64 = 1e-2;

/// The number of sectors a [`FanView`] divides the full turn into.
const FAN_SECTORS: usize = 256;

/// Nearer than this to a box's footprint, a fan's origin sees it in every direction.
const FAN_NEAR_M: f64 = 0.05;

/// How a sensor casts its rays: both give the same answers, bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CastPath {
    /// Each ray tries the boxes its view binned for its direction ([`PinholeView`], [`FanView`]).
    Binned,
    /// Each ray walks the world's whole hierarchy ([`World::cast_ray`]): the reference the tests
    /// and the benchmarks compare [`CastPath::Binned`] with.
    PerRay,
}

/// What a ray of a view hit: the distance along it and the part, as in [`crate::Hit`] (views do
/// not compute normals).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewHit {
    pub distance_m: f64,
    pub part: Part,
}

/// Bins of boxes, each bin's boxes nearest first.
#[derive(Debug, Clone, Default)]
struct Bins {
    /// Bin `b`'s entries are `entries[start[b]..start[b + 1]]`.
    start: Vec<u32>,
    entries: Vec<Entry>,
    /// Per box that may be hit, its entry and its bins: `covered[first..end]`.
    boxes: Vec<(Entry, u32, u32)>,
    covered: Vec<u32>,
}

/// A rectangle of tiles, inclusive: columns `x0..=x1`, rows `y0..=y1`.
#[derive(Debug, Clone, Copy)]
struct BinRect {
    x0: usize,
    x1: usize,
    y0: usize,
    y1: usize,
}

#[derive(Debug, Clone, Copy, Default)]
struct Entry {
    solid: u32,
    /// A lower bound on the distance from the origin to any point of the box.
    near_m: f64,
    /// The grown box's bounds in the map frame: a ray that misses them misses the box.
    lo: [f32; 3],
    hi: [f32; 3],
}

impl Bins {
    fn clear(&mut self) {
        self.boxes.clear();
        self.covered.clear();
    }

    /// Adds the box of `entry` to the bins pushed onto `covered` since `first`.
    fn push(&mut self, entry: Entry, first: usize) {
        if self.covered.len() > first {
            self.boxes.push((entry, first as u32, self.covered.len() as u32));
        }
    }

    /// Sorts the boxes into `n_bins` bins.
    fn fill(&mut self, n_bins: usize) {
        self.start.clear();
        self.start.resize(n_bins + 1, 0);
        for &b in &self.covered {
            self.start[b as usize + 1] += 1;
        }
        for b in 0..n_bins {
            self.start[b + 1] += self.start[b];
        }
        self.entries.clear();
        self.entries.resize(self.start[n_bins] as usize, Entry::default());
        // Boxes go in nearest first (ties by index): each bin is then sorted already.
        self.boxes.sort_by(|a, b| a.0.near_m.total_cmp(&b.0.near_m).then(a.0.solid.cmp(&b.0.solid)));
        let mut next: Vec<u32> = self.start[..n_bins].to_vec();
        for &(entry, first, end) in &self.boxes {
            for &b in &self.covered[first as usize..end as usize] {
                let slot = &mut next[b as usize];
                self.entries[*slot as usize] = entry;
                *slot += 1;
            }
        }
    }

    fn bin(&self, b: usize) -> &[Entry] {
        match (self.start.get(b), self.start.get(b + 1)) {
            (Some(&s), Some(&e)) => self.entries.get(s as usize..e as usize).unwrap_or(&[]),
            _ => &[],
        }
    }
}

/// The corners of box `i` grown by [`GROW_M`], and a lower bound on its distance from `origin`.
fn grown_box(world: &World, i: usize, origin: [f64; 3]) -> Option<([[f64; 3]; 8], f64)> {
    let s = world.solids.get(i)?;
    let (sin, cos) = s.yaw_rad.sin_cos();
    let h = s.half_extents.map(|h| h + GROW_M);
    let mut corners = [[0.0; 3]; 8];
    for (k, c) in corners.iter_mut().enumerate() {
        let sx = if k & 1 == 0 { -h[0] } else { h[0] };
        let sy = if k & 2 == 0 { -h[1] } else { h[1] };
        let sz = if k & 4 == 0 { -h[2] } else { h[2] };
        *c = [s.center[0] + cos * sx - sin * sy, s.center[1] + sin * sx + cos * sy, s.center[2] + sz];
    }
    // The distance in the box's own frame, less the rounding of this arithmetic.
    let d = [origin[0] - s.center[0], origin[1] - s.center[1], origin[2] - s.center[2]];
    let local = [cos * d[0] + sin * d[1], -sin * d[0] + cos * d[1], d[2]];
    let out: f64 = (0..3).map(|a| (local[a].abs() - h[a]).max(0.0).powi(2)).sum();
    Some((corners, (out.sqrt() - GROW_M).max(0.0)))
}

/// An entry holding the map-frame bounds of `corners` (and nothing else yet).
fn bounds_entry(corners: &[[f64; 3]; 8]) -> Entry {
    let mut entry = Entry { lo: [f32::INFINITY; 3], hi: [f32::NEG_INFINITY; 3], ..Entry::default() };
    for c in corners {
        for ((lo, hi), x) in entry.lo.iter_mut().zip(&mut entry.hi).zip(c) {
            (*lo, *hi) = (lo.min(*x as f32), hi.max(*x as f32));
        }
    }
    entry
}

/// The best box hit among a bin's boxes, as [`World::cast_ray`] would find it, or `Err(())` when
/// two boxes of different parts tie for it.
fn best_in(world: &World, bin: &[Entry], ray: &Ray, limit: f32) -> Result<Option<(usize, f32)>, ()> {
    let mut best: Option<(usize, f32)> = None;
    let mut best_cost = limit;
    let mut tie = false;
    let o = ray.origin.to_array();
    let inv = ray.dir.recip().to_array();
    for e in bin {
        if e.near_m > f64::from(best_cost) {
            break;
        }
        // The slab test on the grown bounds first: it passes every box the ray enters before
        // `best_cost` (or at it: a tie) with a millimetre to spare. A zero direction makes
        // NaN slabs only when the origin lies on a bound, outside the box itself; min and max
        // drop the NaN and the test fails, as the box test would.
        let (mut t0, mut t1) = (0.0f32, best_cost);
        for a in 0..3 {
            let (p, q) = ((e.lo[a] - o[a]) * inv[a], (e.hi[a] - o[a]) * inv[a]);
            t0 = t0.max(p.min(q));
            t1 = t1.min(p.max(q));
        }
        if t0 > t1 {
            continue;
        }
        let i = e.solid as usize;
        let Some(toi) = world.fast.get(i).and_then(|b| b.cast(ray, best_cost)) else { continue };
        if toi < best_cost {
            best = Some((i, toi));
            best_cost = toi;
            tie = false;
        } else if let Some((j, t)) = best
            && toi == t
            && world.solids.get(i).map(|s| s.part) != world.solids.get(j).map(|s| s.part)
        {
            tie = true;
        }
    }
    if tie { Err(()) } else { Ok(best) }
}

/// Casts a ray from `origin` against the boxes of `bin` and the floor: [`World::cast_ray`]'s
/// answer without its normal.
fn cast_in(world: &World, bin: &[Entry], origin: [f64; 3], dir: [f64; 3], max_m: f64) -> Option<ViewHit> {
    let (floor, limit) = crate::world::floor_and_limit(origin, dir, max_m)?;
    let ray = Ray::new(to_vec(origin), to_vec(dir));
    match best_in(world, bin, &ray, limit as f32) {
        Ok(Some((i, toi))) => world.solids.get(i).map(|s| ViewHit { distance_m: f64::from(toi), part: s.part }),
        Ok(None) => floor.map(|t| ViewHit { distance_m: t, part: Part::Wall }),
        Err(()) => world.cast_ray(origin, dir, max_m).map(|h| ViewHit { distance_m: h.distance_m, part: h.part }),
    }
}

/// The boxes a pinhole camera may see, binned by tiles of its image: built once per frame with
/// [`PinholeView::update`], then asked once per pixel with [`PinholeView::cast`].
#[derive(Debug, Clone, Default)]
pub struct PinholeView {
    origin: [f64; 3],
    width: usize,
    height: usize,
    tiles_x: usize,
    bins: Bins,
}

impl PinholeView {
    pub fn new() -> PinholeView {
        PinholeView::default()
    }

    /// Bins the boxes of `world` for the camera at `camera` (its mount frame in the map frame:
    /// x forward, y left, z up) with the image `pinhole`, for rays no longer than `max_m`.
    pub fn update(&mut self, world: &World, camera: &Pose3, pinhole: &Pinhole, max_m: f64) {
        let m = camera.rotation_matrix();
        let t = camera.translation;
        self.origin = t;
        self.width = pinhole.width;
        self.height = pinhole.height;
        self.tiles_x = pinhole.width.div_ceil(TILE_PX);
        let tiles_y = pinhole.height.div_ceil(TILE_PX);
        let n_tiles = self.tiles_x * tiles_y;
        self.bins.clear();
        for i in 0..world.solids.len() {
            let Some((corners, near_m)) = grown_box(world, i, t) else { continue };
            let entry = Entry { solid: i as u32, near_m, ..bounds_entry(&corners) };
            // (NaN values, a degenerate camera, bin nothing.)
            if near_m.is_nan() || max_m.is_nan() || near_m > max_m {
                continue;
            }
            // The corners in the optical frame: the transposed rotation, then the axes swapped.
            let optical = corners.map(|p| {
                let d = [p[0] - t[0], p[1] - t[1], p[2] - t[2]];
                mount_to_optical([
                    m[0][0] * d[0] + m[1][0] * d[1] + m[2][0] * d[2],
                    m[0][1] * d[0] + m[1][1] * d[1] + m[2][1] * d[2],
                    m[0][2] * d[0] + m[1][2] * d[1] + m[2][2] * d[2],
                ])
            });
            if optical.iter().all(|o| o[2] < 0.0) {
                // Wholly behind the camera: no ray goes backwards.
                continue;
            }
            let first = self.bins.covered.len();
            if optical.iter().any(|o| o[2] < NEAR_PLANE_M) {
                self.bins.covered.extend(0..n_tiles as u32);
            } else {
                // A convex box in front of the camera projects onto the hull of its corners'
                // images: a pixel sees it only if its centre lies in that hull, and a tile only if
                // its pixel centres, widened by a pixel, meet the hull.
                let points =
                    optical.map(|o| [pinhole.cx + pinhole.fx * o[0] / o[2], pinhole.cy + pinhole.fy * o[1] / o[2]]);
                let (hull, n) = convex_hull(points);
                self.cover(&hull[..n]);
            }
            self.bins.push(entry, first);
        }
        self.bins.fill(n_tiles);
    }

    /// Pushes the tiles whose pixel centres, widened by a pixel, meet the convex polygon `hull`
    /// (counter-clockwise in image coordinates).
    fn cover(&mut self, hull: &[[f64; 2]]) {
        let (mut u0, mut u1, mut v0, mut v1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for p in hull {
            (u0, u1, v0, v1) = (u0.min(p[0]), u1.max(p[0]), v0.min(p[1]), v1.max(p[1]));
        }
        let Some(r) = pixel_rect(u0 - 1.0, u1 + 1.0, v0 - 1.0, v1 + 1.0, self.width, self.height) else { return };
        let tile_px = TILE_PX as f64;
        for ty in r.y0..=r.y1 {
            for tx in r.x0..=r.x1 {
                // The tile's pixel centres, widened by a pixel.
                let x0 = tx as f64 * tile_px - 1.0;
                let y0 = ty as f64 * tile_px - 1.0;
                let (x1, y1) = (x0 + tile_px + 1.0, y0 + tile_px + 1.0);
                let separated = hull.len() >= 3
                    && (0..hull.len()).any(|k| {
                        let (p, q) = (hull[k], hull[(k + 1) % hull.len()]);
                        // Outward normal of the edge p -> q of a counter-clockwise polygon.
                        let n = [q[1] - p[1], p[0] - q[0]];
                        [[x0, y0], [x1, y0], [x0, y1], [x1, y1]]
                            .iter()
                            .all(|c| n[0] * (c[0] - p[0]) + n[1] * (c[1] - p[1]) > 0.0)
                    });
                if !separated {
                    self.bins.covered.push((ty * self.tiles_x + tx) as u32);
                }
            }
        }
    }

    /// The first surface hit by the ray through the centre of pixel `(u, v)` from the camera,
    /// along the unit map-frame vector `dir`, within `max_m` (at most the `max_m` of
    /// [`PinholeView::update`]): the distance and part [`World::cast_ray`] gives for it.
    ///
    /// `dir` must be the pixel's direction (to within a pixel); a pixel outside the image sees
    /// nothing.
    pub fn cast(&self, world: &World, u: usize, v: usize, dir: [f64; 3], max_m: f64) -> Option<ViewHit> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let bin = self.bins.bin((v / TILE_PX) * self.tiles_x + u / TILE_PX);
        cast_in(world, bin, self.origin, dir, max_m)
    }
}

/// The convex hull of `points`, counter-clockwise (Andrew's monotone chain), without repeated
/// or collinear points: `hull[..n]`.
fn convex_hull(mut points: [[f64; 2]; 8]) -> ([[f64; 2]; 16], usize) {
    points.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull = [[0.0; 2]; 16];
    let mut n = 0;
    // The lower chain left to right, then the upper chain right to left.
    for upper in [false, true] {
        let start = n;
        for k in 0..points.len() {
            let p = if upper { points[points.len() - 1 - k] } else { points[k] };
            while n >= start + 2 && cross(hull[n - 2], hull[n - 1], p) <= 0.0 {
                n -= 1;
            }
            hull[n] = p;
            n += 1;
        }
        // The chain's last point starts the next chain (or closes the hull).
        n -= 1;
    }
    (hull, n)
}

/// The tiles covering the pixel centres in `[u0, u1] x [v0, v1]`, or `None` when none of them
/// lies in the image.
fn pixel_rect(u0: f64, u1: f64, v0: f64, v1: f64, width: usize, height: usize) -> Option<BinRect> {
    let (w, h) = (width as f64 - 1.0, height as f64 - 1.0);
    // NaN bounds (a degenerate camera) fail these tests and cover nothing: such rays are NaN too.
    if !(u1 >= 0.0 && v1 >= 0.0 && u0 <= w && v0 <= h) {
        return None;
    }
    let (pu0, pu1) = (u0.max(0.0).ceil() as usize, u1.min(w).floor() as usize);
    let (pv0, pv1) = (v0.max(0.0).ceil() as usize, v1.min(h).floor() as usize);
    if pu0 > pu1 || pv0 > pv1 {
        return None;
    }
    Some(BinRect { x0: pu0 / TILE_PX, x1: pu1 / TILE_PX, y0: pv0 / TILE_PX, y1: pv1 / TILE_PX })
}

/// The boxes that horizontal rays from one origin may hit, binned by sectors of the turn:
/// built once per scan with [`FanView::update`], then asked once per beam with [`FanView::cast`].
#[derive(Debug, Clone, Default)]
pub struct FanView {
    origin: [f64; 3],
    bins: Bins,
}

impl FanView {
    pub fn new() -> FanView {
        FanView::default()
    }

    /// Bins the boxes of `world` for horizontal rays from `origin` no longer than `max_m`.
    pub fn update(&mut self, world: &World, origin: [f64; 3], max_m: f64) {
        self.origin = origin;
        self.bins.clear();
        for i in 0..world.solids.len() {
            let Some((corners, near_m)) = grown_box(world, i, origin) else { continue };
            // (NaN values bin nothing.)
            if near_m.is_nan() || max_m.is_nan() || near_m > max_m {
                continue;
            }
            // Corners 0-3 are the bottom, 4-7 the top: a horizontal ray meets the box only
            // between them.
            if !(corners[0][2] <= origin[2] && origin[2] <= corners[4][2]) {
                continue;
            }
            let entry = Entry { solid: i as u32, near_m, ..bounds_entry(&corners) };
            let first = self.bins.covered.len();
            if near_m < FAN_NEAR_M {
                self.bins.covered.extend(0..FAN_SECTORS as u32);
            } else {
                // Seen from outside, a footprint spans less than half a turn, between the
                // directions of its corners; measured from its centre's direction (in
                // pseudo-angle, see `pseudo_angle`) they do not wrap.
                let c = world.solids[i].center;
                let mid = pseudo_angle(c[0] - origin[0], c[1] - origin[1]);
                let (mut lo, mut hi) = (0.0f64, 0.0f64);
                for p in &corners[..4] {
                    let a = (pseudo_angle(p[0] - origin[0], p[1] - origin[1]) - mid + 6.0).rem_euclid(4.0) - 2.0;
                    (lo, hi) = (lo.min(a), hi.max(a));
                }
                // A sector more on each side covers the rounding.
                let first_sector = ((mid + lo) * FAN_SECTORS as f64 / 4.0).floor() as i64 - 1;
                let last_sector = ((mid + hi) * FAN_SECTORS as f64 / 4.0).floor() as i64 + 1;
                let n = (last_sector - first_sector + 1).min(FAN_SECTORS as i64);
                for k in 0..n {
                    self.bins.covered.push((first_sector + k).rem_euclid(FAN_SECTORS as i64) as u32);
                }
            }
            self.bins.push(entry, first);
        }
        self.bins.fill(FAN_SECTORS);
    }

    /// The first surface hit by the horizontal ray from the origin along the unit map-frame
    /// vector `dir` (its z is 0), within `max_m` (at most the `max_m` of [`FanView::update`]):
    /// the distance and part [`World::cast_ray`] gives for it.
    pub fn cast(&self, world: &World, dir: [f64; 3], max_m: f64) -> Option<ViewHit> {
        // NaN directions land in sector 0 and are refused by the cast.
        let a = pseudo_angle(dir[0], dir[1]);
        let sector = ((a * FAN_SECTORS as f64 / 4.0).floor() as i64).rem_euclid(FAN_SECTORS as i64);
        cast_in(world, self.bins.bin(sector as usize), self.origin, dir, max_m)
    }
}

/// A direction's angle on a cheaper scale: in `[0, 4)`, 0 along +x, 1 along +y, 2 along -x, 3
/// along -y, growing with the angle in between (the diamond angle). The opposite direction is
/// 2 more, modulo 4.
fn pseudo_angle(x: f64, y: f64) -> f64 {
    let r = x.abs() + y.abs();
    if r == 0.0 {
        return 0.0;
    }
    match (x >= 0.0, y >= 0.0) {
        (true, true) => y / r,
        (false, true) => 1.0 - x / r,
        (false, false) => 2.0 - y / r,
        (true, false) => 3.0 + x / r,
    }
}
