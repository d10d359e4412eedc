//! The 3D map: depth images back-projected at the estimated camera pose into a sparse set of
//! voxels (the number of points that fell into each), bounded in memory, exported as a binary
//! little-endian PLY of voxel centres. The counts live in dense bricks of 4 x 4 x 4 voxels found
//! through a hash map of brick keys: the points of one image fall into few bricks, so they
//! mostly hit cached memory (a hash map of single voxels missed the cache on nearly every point).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::io::Write;
use std::path::Path;

use vantage_geometry::Pose3;
use vantage_robot::Pinhole;

use vantage_record::{WriteError, write_atomic};

/// A depth image as the `DepthFrame` message carries it: row-major from the top-left, z-depth
/// in metres along the optical axis, 0 (or anything outside `[range_min_m, range_max_m]`, or not
/// finite) for no measurement. Pixel `(u, v)` looks along `((u - cx) / fx, (v - cy) / fy, 1)` in
/// the optical frame (x right, y down, z forward).
#[derive(Debug, Clone, Copy)]
pub struct DepthView<'a> {
    /// The intrinsics and the depth range.
    pub pinhole: Pinhole,
    pub depth_m: &'a [f32],
}

/// The voxel map's parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VoxelConfig {
    /// Edge length of a voxel.
    pub size_m: f64,
    /// The most voxels kept; points in new voxels beyond this are dropped (and counted).
    pub max_voxels: usize,
    /// Only voxels with at least this many points are exported (isolated noise is not).
    pub min_points_export: u32,
    /// Every `pixel_step`-th pixel in each direction is integrated (1: all).
    pub pixel_step: usize,
}

impl Default for VoxelConfig {
    fn default() -> Self {
        VoxelConfig { size_m: 0.05, max_voxels: 4_000_000, min_points_export: 2, pixel_step: 1 }
    }
}

/// A fast hash for packed voxel keys (the splitmix64 finaliser): the keys are not adversarial,
/// and SipHash would cost more than the rest of the integration.
#[derive(Debug, Default, Clone, Copy)]
pub struct VoxelHasher(u64);

impl Hasher for VoxelHasher {
    fn finish(&self) -> u64 {
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
        }
    }

    fn write_u64(&mut self, x: u64) {
        self.0 = self.0.rotate_left(5) ^ x;
    }
}

/// Bits per axis of a packed voxel key: indices in `[-2^20, 2^20)`, ±52 km at 5 cm.
const KEY_BITS: u32 = 21;
const KEY_HALF: i64 = 1 << (KEY_BITS - 1);
const KEY_MASK: u64 = (1 << KEY_BITS) - 1;

fn pack(i: [i64; 3]) -> Option<u64> {
    let mut key = 0u64;
    for (axis, v) in i.iter().enumerate() {
        if !(-KEY_HALF..KEY_HALF).contains(v) {
            return None;
        }
        key |= ((v + KEY_HALF) as u64) << (KEY_BITS * axis as u32);
    }
    Some(key)
}

fn unpack(key: u64) -> [i64; 3] {
    [0, 1, 2].map(|axis| ((key >> (KEY_BITS * axis)) & KEY_MASK) as i64 - KEY_HALF)
}

/// Bits per axis of a voxel's place in its brick: bricks of 4 x 4 x 4 voxels.
const BRICK_BITS: u32 = 2;
const BRICK_VOXELS: usize = 1 << (3 * BRICK_BITS);
/// The bits of a packed voxel key that are its place in its brick.
const IN_BRICK_MASK: u64 = {
    let axis = (1u64 << BRICK_BITS) - 1;
    axis | (axis << KEY_BITS) | (axis << (2 * KEY_BITS))
};

/// A voxel key split into its brick's key (the voxel key with the in-brick bits cleared) and
/// its slot in the brick.
fn split(key: u64) -> (u64, usize) {
    let axis = (1u64 << BRICK_BITS) - 1;
    let slot = (key & axis)
        | (((key >> KEY_BITS) & axis) << BRICK_BITS)
        | (((key >> (2 * KEY_BITS)) & axis) << (2 * BRICK_BITS));
    (key & !IN_BRICK_MASK, slot as usize)
}

/// The voxel key of a slot in a brick (the inverse of [`split`]).
fn join(brick: u64, slot: usize) -> u64 {
    let axis = (1u64 << BRICK_BITS) - 1;
    let s = slot as u64;
    brick | (s & axis) | (((s >> BRICK_BITS) & axis) << KEY_BITS) | (((s >> (2 * BRICK_BITS)) & axis) << (2 * KEY_BITS))
}

/// The sparse voxel map.
#[derive(Debug, Clone)]
pub struct VoxelMap {
    config: VoxelConfig,
    /// Brick key to the brick's index in `counts`.
    bricks: HashMap<u64, u32, BuildHasherDefault<VoxelHasher>>,
    /// Points per voxel, brick by brick (0: the voxel has none).
    counts: Vec<[u32; BRICK_VOXELS]>,
    /// Voxels with at least one point.
    n_voxels: usize,
    n_dropped: u64,
    /// The brick of the last voxel added (key, index), where the next point most likely falls.
    last_brick: Option<(u64, u32)>,
}

impl VoxelMap {
    pub fn new(config: &VoxelConfig) -> VoxelMap {
        VoxelMap {
            config: *config,
            bricks: HashMap::default(),
            counts: Vec::new(),
            n_voxels: 0,
            n_dropped: 0,
            last_brick: None,
        }
    }

    pub fn config(&self) -> &VoxelConfig {
        &self.config
    }

    /// The number of voxels with at least one point.
    pub fn len(&self) -> usize {
        self.n_voxels
    }

    pub fn is_empty(&self) -> bool {
        self.n_voxels == 0
    }

    /// Points dropped because the map was full or they lay beyond the key range.
    pub fn n_dropped(&self) -> u64 {
        self.n_dropped
    }

    /// The voxel index of a map-frame point.
    pub fn voxel_of(&self, p: [f64; 3]) -> [i64; 3] {
        p.map(|v| vantage_grid::floor_to_i64(v / self.config.size_m))
    }

    /// The number of points in the voxel containing `p`.
    pub fn count_at(&self, p: [f64; 3]) -> u32 {
        pack(self.voxel_of(p))
            .and_then(|k| {
                let (brick, slot) = split(k);
                self.bricks.get(&brick).map(|b| self.counts[*b as usize][slot])
            })
            .unwrap_or(0)
    }

    /// Adds one map-frame point. Returns false when it was dropped.
    pub fn insert(&mut self, p: [f64; 3]) -> bool {
        match self.key_of(p) {
            Some(key) => self.add(key, 1) == 1,
            None => false,
        }
    }

    /// The key of a point's voxel, or `None` (counted as dropped) for a point that has none.
    fn key_of(&mut self, p: [f64; 3]) -> Option<u64> {
        let key = if p.iter().all(|v| v.is_finite()) { pack(self.voxel_of(p)) } else { None };
        if key.is_none() {
            self.n_dropped += 1;
        }
        key
    }

    /// Adds `n` points to the voxel `key`; returns how many were added (0 when the map is full).
    fn add(&mut self, key: u64, n: u32) -> u32 {
        let full = self.n_voxels >= self.config.max_voxels;
        let (brick, slot) = split(key);
        let index = match self.last_brick {
            Some((k, i)) if k == brick => Some(i),
            _ => self.bricks.get(&brick).copied(),
        };
        let index = match index {
            Some(i) => i,
            None if full => {
                self.n_dropped += u64::from(n);
                return 0;
            }
            None => {
                let i = self.counts.len() as u32;
                self.counts.push([0; BRICK_VOXELS]);
                self.bricks.insert(brick, i);
                i
            }
        };
        self.last_brick = Some((brick, index));
        let count = &mut self.counts[index as usize][slot];
        if *count > 0 {
            *count = count.saturating_add(n);
        } else if full {
            self.n_dropped += u64::from(n);
            return 0;
        } else {
            *count = n;
            self.n_voxels += 1;
        }
        n
    }

    /// Back-projects a depth image taken from `camera` (the mount frame: x forward, y left, z up,
    /// in the map frame) and adds its points. Returns the number of points added.
    pub fn integrate_depth(&mut self, view: &DepthView, camera: &Pose3) -> usize {
        let m = camera.rotation_matrix();
        let t = camera.translation;
        let step = self.config.pixel_step.max(1);
        let mut n = 0;
        let mut run: Option<(u64, u32)> = None;
        // The horizontal ray slope of each column, the same for every row.
        let slope_x: Vec<f64> =
            (0..view.pinhole.width).map(|u| (u as f64 - view.pinhole.cx) / view.pinhole.fx).collect();
        for v in (0..view.pinhole.height).step_by(step) {
            let yo = (v as f64 - view.pinhole.cy) / view.pinhole.fy;
            for u in (0..view.pinhole.width).step_by(step) {
                let Some(&z) = view.depth_m.get(v * view.pinhole.width + u) else {
                    continue;
                };
                let z = f64::from(z);
                if !(z > 0.0 && z >= view.pinhole.range_min_m && z <= view.pinhole.range_max_m) {
                    continue;
                }
                let xo = slope_x[u];
                // Optical (x right, y down, z forward) to mount (x forward, y left, z up).
                let d = [z, -xo * z, -yo * z];
                let p = [
                    t[0] + m[0][0] * d[0] + m[0][1] * d[1] + m[0][2] * d[2],
                    t[1] + m[1][0] * d[0] + m[1][1] * d[1] + m[1][2] * d[2],
                    t[2] + m[2][0] * d[0] + m[2][1] * d[1] + m[2][2] * d[2],
                ];
                // Neighbouring pixels mostly fall into one voxel: count them together, so that
                // the hash map is visited once per run of them.
                let Some(key) = self.key_of(p) else { continue };
                match run {
                    Some((k, ref mut count)) if k == key => *count += 1,
                    _ => {
                        if let Some((k, count)) = run {
                            n += self.add(k, count) as usize;
                        }
                        run = Some((key, 1));
                    }
                }
            }
        }
        if let Some((k, count)) = run {
            n += self.add(k, count) as usize;
        }
        n
    }

    /// The centres of the voxels with at least `min_points` points, in the order of
    /// [`VoxelMap::for_each_centre`] (not the hash map's).
    pub fn centres(&self, min_points: u32) -> Vec<[f32; 3]> {
        let mut out = Vec::with_capacity(self.n_voxels);
        let pushed: std::io::Result<()> = self.for_each_centre(min_points, |p| {
            out.push(p);
            Ok(())
        });
        pushed.expect("collecting centres does no I/O");
        out
    }

    /// Calls `f` with the centre of every voxel with at least `min_points` points, brick by
    /// brick in key order (a brick's voxels in key order too), so that the order does not
    /// depend on the hash map's. Holds only the sorted brick list, not the centres.
    fn for_each_centre(
        &self,
        min_points: u32,
        mut f: impl FnMut([f32; 3]) -> std::io::Result<()>,
    ) -> std::io::Result<()> {
        let mut bricks: Vec<(u64, u32)> = self.bricks.iter().map(|(k, i)| (*k, *i)).collect();
        bricks.sort_unstable();
        // The slots of a brick in the order of their voxel keys (the same for every brick).
        let mut slots: Vec<usize> = (0..BRICK_VOXELS).collect();
        slots.sort_unstable_by_key(|slot| join(0, *slot));
        let s = self.config.size_m;
        for (brick, index) in bricks {
            let counts = &self.counts[index as usize];
            for slot in &slots {
                let n = counts[*slot];
                if n > 0 && n >= min_points {
                    f(unpack(join(brick, *slot)).map(|i| ((i as f64 + 0.5) * s) as f32))?;
                }
            }
        }
        Ok(())
    }

    /// Writes the exported voxel centres (`min_points_export`) as a binary little-endian PLY
    /// with `float x y z`, atomically (a temporary file renamed into place), streamed: a
    /// checkpoint of a large map allocates nothing in proportion to it. Returns the number of
    /// vertices written.
    pub fn write_ply(&self, path: &Path) -> Result<usize, WriteError> {
        let min_points = self.config.min_points_export;
        let n = self.counts.iter().flatten().filter(|c| **c > 0 && **c >= min_points).count();
        write_atomic(path, |w| {
            write!(
                w,
                "ply\nformat binary_little_endian 1.0\ncomment vantage 3D map: voxel centres, voxel size {} m\n\
                 element vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
                self.config.size_m, n
            )?;
            self.for_each_centre(min_points, |p| {
                for v in p {
                    w.write_all(&v.to_le_bytes())?;
                }
                Ok(())
            })
        })?;
        Ok(n)
    }
}

/// Reads the vertices of a PLY written by [`VoxelMap::write_ply`] (binary little-endian or
/// ASCII, `float x y z` first). For tests and tools.
pub fn read_ply_xyz(path: &Path) -> std::io::Result<Vec<[f32; 3]>> {
    let bytes = std::fs::read(path)?;
    let bad = |m: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, format!("{}: {m}", path.display()));
    let end = bytes.windows(11).position(|w| w == b"end_header\n").ok_or_else(|| bad("no end_header"))? + 11;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| bad("header is not UTF-8"))?;
    let mut n = None;
    let mut binary = None;
    let mut n_props = 0usize;
    for line in header.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        match f.as_slice() {
            ["format", "binary_little_endian", _] => binary = Some(true),
            ["format", "ascii", _] => binary = Some(false),
            ["element", "vertex", k] => n = k.parse::<usize>().ok(),
            ["property", "float", _] => n_props += 1,
            _ => {}
        }
    }
    let n = n.ok_or_else(|| bad("no vertex count"))?;
    if n_props < 3 {
        return Err(bad("fewer than three float properties"));
    }
    let body = &bytes[end..];
    // The count is a number in the file: sized by the data at hand (a vertex is at least six
    // bytes of text), and checked without overflow.
    let mut out = Vec::with_capacity(n.min(body.len() / 6));
    match binary {
        Some(true) => {
            let stride = 4 * n_props;
            if n.checked_mul(stride).is_none_or(|size| body.len() < size) {
                return Err(bad("truncated vertex data"));
            }
            for i in 0..n {
                let f = |k: usize| {
                    let o = i * stride + 4 * k;
                    f32::from_le_bytes([body[o], body[o + 1], body[o + 2], body[o + 3]])
                };
                out.push([f(0), f(1), f(2)]);
            }
        }
        Some(false) => {
            let text = std::str::from_utf8(body).map_err(|_| bad("the vertex data is not UTF-8 text"))?;
            for line in text.lines().take(n) {
                let v: Vec<f32> = line.split_whitespace().take(3).filter_map(|s| s.parse().ok()).collect();
                if v.len() < 3 {
                    return Err(bad("a vertex line has fewer than three numbers"));
                }
                out.push([v[0], v[1], v[2]]);
            }
        }
        None => return Err(bad("unknown format")),
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by the fuzz tests (`tests/tests/fuzz.rs`): a vertex count of 4 x 10^17 reserved
    /// that many vertices before the data was checked; and a count times the stride could wrap
    /// around past the length check.
    #[test]
    fn a_vertex_count_beyond_the_data_is_an_error_not_an_allocation() {
        let dir = std::env::temp_dir().join(format!("vantage_slam_ply_count_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("bad.ply");
        for n in [usize::MAX, usize::MAX / 4 + 1, 1 << 40] {
            let header = format!(
                "ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n\
                 property float z\nend_header\n"
            );
            let mut bytes = header.into_bytes();
            bytes.extend_from_slice(&[0u8; 24]);
            std::fs::write(&path, &bytes).expect("write");
            let e = read_ply_xyz(&path).expect_err("truncated");
            assert!(e.to_string().ends_with("bad.ply: truncated vertex data"), "{e}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn voxel_keys_round_trip_and_reject_far_points() {
        for i in [[0, 0, 0], [-1, 5, -7], [KEY_HALF - 1, -KEY_HALF, 3]] {
            assert_eq!(pack(i).map(unpack), Some(i));
        }
        assert_eq!(pack([KEY_HALF, 0, 0]), None);
    }

    #[test]
    fn the_voxel_map_is_bounded_in_memory() {
        let mut map = VoxelMap::new(&VoxelConfig { max_voxels: 3, ..VoxelConfig::default() });
        for k in 0..5 {
            map.insert([0.1 * k as f64, 0.0, 0.0]);
        }
        assert!(map.insert([0.01, 0.01, 0.01]), "an existing voxel still counts");
        assert_eq!(map.len(), 3);
        assert_eq!(map.n_dropped(), 2);
        assert_eq!(map.count_at([0.02, 0.02, 0.02]), 2);
        assert!(!map.insert([f64::NAN, 0.0, 0.0]));
    }

    #[test]
    fn a_wall_seen_by_the_depth_camera_lands_in_one_voxel_layer() {
        // A camera at 1 m height looking along +x at a wall 2 m away: every pixel has z = 2.
        let (w, h) = (16, 12);
        let depth = vec![2.0f32; w * h];
        let view = DepthView {
            pinhole: Pinhole {
                width: w,
                height: h,
                fx: 10.0,
                fy: 10.0,
                cx: 7.5,
                cy: 5.5,
                range_min_m: 0.5,
                range_max_m: 4.5,
            },
            depth_m: &depth,
        };
        let camera = Pose3 { translation: [0.0, 0.0, 1.0], rotation_wxyz: [1.0, 0.0, 0.0, 0.0] };
        let mut map = VoxelMap::new(&VoxelConfig { min_points_export: 1, ..VoxelConfig::default() });
        assert_eq!(map.integrate_depth(&view, &camera), w * h);
        let centres = map.centres(1);
        assert!(centres.iter().all(|c| (c[0] - 2.025).abs() < 1e-6), "{centres:?}");
        // The top-left pixel looks up and to the left: y > 0, z > 1.
        assert!(centres.iter().any(|c| c[1] > 0.7 && c[2] > 1.5));
        let dir = std::env::temp_dir().join(format!("vantage_slam_ply_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("cloud.ply");
        let n = map.write_ply(&path).expect("write");
        assert_eq!(n, centres.len());
        assert_eq!(read_ply_xyz(&path).expect("read"), centres);
        std::fs::remove_dir_all(&dir).ok();
    }
}
