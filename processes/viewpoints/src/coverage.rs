//! Coverage viewpoints (paper 4.2): targets on the free-space boundary, the rules under which a
//! camera sees one, candidate viewpoints, the set cover, and the coverage actually achieved.
//!
//! Visibility is planar, on the grid: a viewpoint sees a target when the distance between their
//! cell centres is within the camera's measurable range, the digital line between the cells
//! crosses only free cells, and the angle between that line and the target's normal is at most
//! `max_incidence_deg`. The camera's horizontal field of view does not limit what a viewpoint
//! sees: the robot turns there, and each viewpoint carries the headings (sectors no wider than
//! the field of view) that bring all its targets into view. A real frame ([`CoverageState::observe`])
//! is limited by the field of view.

use crate::heights::{SurfaceTops, ViewReach};
use crate::map::headings_towards;
use crate::setcover::{ExactBudget, exact_set_cover, greedy_set_cover, plain_greedy_set_cover};
use crate::skeleton::{junctions, skeleton};
use crate::{DistanceField, MapView, ViewpointConfig, ViewpointError};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vantage_geometry::normalize_angle;
use vantage_grid::{GridGeometry, trace_line};

/// A coverage target: a free cell on the free-space boundary (4-adjacent to an occupied cell)
/// standing for the surface patch of the wall or furniture behind it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverageTarget {
    pub cell: usize,
    pub pos: [f64; 2],
    /// Unit outward normal (from the obstacle into free space), from the occupied cells within
    /// two cells. Zero when they cancel out (a one-cell gap between obstacles): the incidence
    /// limit then does not apply.
    pub normal: [f32; 2],
}

/// The targets of one map, with a tile index for range queries.
#[derive(Debug, Clone, PartialEq)]
pub struct CoverageTargets {
    pub geometry: GridGeometry,
    /// Ascending by cell index.
    pub targets: Vec<CoverageTarget>,
    tiles: Tiles,
}

const TILE: usize = 16;

#[derive(Debug, Clone, PartialEq)]
struct Tiles {
    n_x: usize,
    n_y: usize,
    /// Start of each tile's run in `items` (compressed rows).
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Tiles {
    fn build(g: &GridGeometry, targets: &[CoverageTarget]) -> Tiles {
        let (n_x, n_y) = (g.width.div_ceil(TILE).max(1), g.height.div_ceil(TILE).max(1));
        let tile_of = |t: &CoverageTarget| {
            let (c, r) = g.cell(t.cell);
            (r / TILE) * n_x + c / TILE
        };
        let mut count = vec![0u32; n_x * n_y + 1];
        for t in targets {
            count[tile_of(t) + 1] += 1;
        }
        for k in 1..count.len() {
            count[k] += count[k - 1];
        }
        let start = count.clone();
        let mut fill = count;
        let mut items = vec![0u32; targets.len()];
        for (k, t) in targets.iter().enumerate() {
            let tile = tile_of(t);
            items[fill[tile] as usize] = k as u32;
            fill[tile] += 1;
        }
        Tiles { n_x, n_y, start, items }
    }

    /// Calls `f` with every target index in the tiles overlapping the cell box.
    fn for_each_in_box(&self, c0: i64, r0: i64, c1: i64, r1: i64, mut f: impl FnMut(u32)) {
        let tx0 = (c0.max(0) as usize) / TILE;
        let ty0 = (r0.max(0) as usize) / TILE;
        let tx1 = ((c1.max(0) as usize) / TILE).min(self.n_x - 1);
        let ty1 = ((r1.max(0) as usize) / TILE).min(self.n_y - 1);
        for ty in ty0..=ty1 {
            for tx in tx0..=tx1 {
                let k = ty * self.n_x + tx;
                for &t in &self.items[self.start[k] as usize..self.start[k + 1] as usize] {
                    f(t);
                }
            }
        }
    }
}

impl CoverageTargets {
    /// The targets of a map: free cells with an occupied edge neighbour, with their normals.
    pub fn extract(view: &MapView) -> CoverageTargets {
        let g = view.geometry;
        let offsets = normal_offsets();
        let targets = (0..g.n_cells()).filter_map(|i| target_at(view, &offsets, i)).collect::<Vec<_>>();
        let tiles = Tiles::build(&g, &targets);
        CoverageTargets { geometry: g, targets, tiles }
    }

    /// Follows `view` after [`MapView::update`] changed the state of the cells `changed`: a
    /// target depends only on the cells within two of it, so only those around a change are
    /// looked at again. The result equals `CoverageTargets::extract(view)`.
    pub fn update(&mut self, view: &MapView, changed: &[usize]) -> Result<(), ViewpointError> {
        let g = view.geometry;
        if g != self.geometry {
            return Err(ViewpointError::Mismatch("the targets follow only a view of their own geometry"));
        }
        if changed.is_empty() {
            return Ok(());
        }
        let (w, h) = (g.width as i64, g.height as i64);
        let mut around: Vec<usize> = Vec::with_capacity(changed.len() * 25);
        for &i in changed {
            let (c, r) = ((i % g.width) as i64, (i / g.width) as i64);
            for rr in (r - 2).max(0)..=(r + 2).min(h - 1) {
                for cc in (c - 2).max(0)..=(c + 2).min(w - 1) {
                    around.push((rr * w + cc) as usize);
                }
            }
        }
        around.sort_unstable();
        around.dedup();
        let offsets = normal_offsets();
        let fresh: Vec<CoverageTarget> = around.iter().filter_map(|&i| target_at(view, &offsets, i)).collect();
        // Both lists ascend by cell: keep the old targets away from the changes, merge in the
        // fresh ones.
        let mut merged = Vec::with_capacity(self.targets.len() + fresh.len());
        let (mut a, mut f) = (0usize, 0usize);
        for t in &self.targets {
            while a < around.len() && around[a] < t.cell {
                a += 1;
            }
            if around.get(a) == Some(&t.cell) {
                continue;
            }
            while f < fresh.len() && fresh[f].cell < t.cell {
                merged.push(fresh[f]);
                f += 1;
            }
            merged.push(*t);
        }
        merged.extend_from_slice(&fresh[f..]);
        self.tiles = Tiles::build(&g, &merged);
        self.targets = merged;
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.targets.len()
    }

    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }
}

/// The unit vectors towards the cells within sqrt(5) cells, in the order a target's normal sums
/// them (rows, then columns).
fn normal_offsets() -> Vec<(i64, i64, f64, f64)> {
    let mut offsets = Vec::with_capacity(20);
    for dr in -2i64..=2 {
        for dc in -2i64..=2 {
            if (dc == 0 && dr == 0) || dc * dc + dr * dr > 5 {
                continue;
            }
            let len = (dc as f64).hypot(dr as f64);
            offsets.push((dc, dr, dc as f64 / len, dr as f64 / len));
        }
    }
    offsets
}

/// The target at cell `i`: a free cell with an occupied edge neighbour, its normal from the
/// occupied cells at `offsets` ([`normal_offsets`]).
fn target_at(view: &MapView, offsets: &[(i64, i64, f64, f64)], i: usize) -> Option<CoverageTarget> {
    let g = &view.geometry;
    if !view.free[i] {
        return None;
    }
    let (w, h) = (g.width as i64, g.height as i64);
    let (c, r) = g.cell(i);
    let (ci, ri) = (c as i64, r as i64);
    let next_to_occupied = (c > 0 && view.occupied[i - 1])
        || (ci + 1 < w && view.occupied[i + 1])
        || (r > 0 && view.occupied[i - g.width])
        || (ri + 1 < h && view.occupied[i + g.width]);
    if !next_to_occupied {
        return None;
    }
    let (mut nx, mut ny) = (0.0f64, 0.0f64);
    for &(dc, dr, ux, uy) in offsets {
        let (oc, or) = (ci + dc, ri + dr);
        if oc < 0 || or < 0 || oc >= w || or >= h {
            continue;
        }
        if view.occupied[(or * w + oc) as usize] {
            nx -= ux;
            ny -= uy;
        }
    }
    let len = nx.hypot(ny);
    let normal = if len > 1e-6 { [(nx / len) as f32, (ny / len) as f32] } else { [0.0, 0.0] };
    Some(CoverageTarget { cell: i, pos: g.index_center(i), normal })
}

/// The visibility rules in cell units.
#[derive(Debug, Clone, Copy)]
struct Rules {
    rmin2: f64,
    rmax2: f64,
    rmax_cells: i64,
    cos_max: f64,
}

impl Rules {
    fn new(g: &GridGeometry, cfg: &ViewpointConfig) -> Rules {
        Rules::with_range(g, cfg, cfg.camera_range_min_m, cfg.camera_range_max_m)
    }

    fn with_range(g: &GridGeometry, cfg: &ViewpointConfig, min_m: f64, max_m: f64) -> Rules {
        let res = g.resolution_m;
        Rules {
            rmin2: (min_m / res).powi(2) - 1e-9,
            rmax2: (max_m / res).powi(2) + 1e-9,
            rmax_cells: (max_m / res).ceil() as i64,
            cos_max: cfg.max_incidence_deg.to_radians().cos() - 1e-9,
        }
    }

    /// Range and incidence for a viewer `(dc, dr)` cells from the target (viewer - target).
    fn geometry_ok(&self, dc: i64, dr: i64, normal: [f32; 2]) -> bool {
        let d2 = (dc * dc + dr * dr) as f64;
        if d2 < self.rmin2 || d2 > self.rmax2 {
            return false;
        }
        if normal == [0.0, 0.0] {
            return true;
        }
        let dot = f64::from(normal[0]) * dc as f64 + f64::from(normal[1]) * dr as f64;
        dot >= self.cos_max * d2.sqrt()
    }
}

/// True when the digital line from `from` to `to` crosses only free cells (the first cell, where
/// the viewer stands, is not tested).
fn clear_line(g: &GridGeometry, free: &[bool], from: (i64, i64), to: (i64, i64)) -> bool {
    let w = g.width as i64;
    let mut first = true;
    trace_line(from, to, |c, r| {
        if first {
            first = false;
            return true;
        }
        g.contains(c, r) && free[(r * w + c) as usize]
    })
}

/// Whether a viewer standing in cell `from` sees `target` under the coverage rules (range,
/// line of sight over free cells, incidence). The one predicate behind every visibility set.
pub fn target_visible(view: &MapView, from: usize, target: &CoverageTarget, cfg: &ViewpointConfig) -> bool {
    let g = &view.geometry;
    let rules = Rules::new(g, cfg);
    visible_with(g, &view.free, &rules, g.cell(from), target)
}

fn visible_with(g: &GridGeometry, free: &[bool], rules: &Rules, from: (usize, usize), t: &CoverageTarget) -> bool {
    let (tc, tr) = g.cell(t.cell);
    let (dc, dr) = (from.0 as i64 - tc as i64, from.1 as i64 - tr as i64);
    rules.geometry_ok(dc, dr, t.normal) && clear_line(g, free, (from.0 as i64, from.1 as i64), (tc as i64, tr as i64))
}

/// The visibility sets: for each viewer cell, the indices (ascending) of the targets it sees,
/// among those with `include[k]` (all when `None`).
pub fn visibility(
    view: &MapView,
    targets: &CoverageTargets,
    viewers: &[usize],
    include: Option<&[bool]>,
    cfg: &ViewpointConfig,
) -> Vec<Vec<u32>> {
    let g = &view.geometry;
    let rules = Rules::new(g, cfg);
    viewers
        .iter()
        .map(|&v| {
            let (vc, vr) = g.cell(v);
            let (c, r) = (vc as i64, vr as i64);
            let mut seen = Vec::new();
            targets.tiles.for_each_in_box(
                c - rules.rmax_cells,
                r - rules.rmax_cells,
                c + rules.rmax_cells,
                r + rules.rmax_cells,
                |k| {
                    if include.is_some_and(|inc| !inc[k as usize]) {
                        return;
                    }
                    if visible_with(g, &view.free, &rules, (vc, vr), &targets.targets[k as usize]) {
                        seen.push(k);
                    }
                },
            );
            seen.sort_unstable();
            seen
        })
        .collect()
}

/// Informative regions: known free cells within `informative_band_m` of an occupied cell.
pub fn informative_band(view: &MapView, cfg: &ViewpointConfig) -> Vec<bool> {
    let band = cfg.informative_band_m as f32 + 1e-6;
    view.free.iter().zip(view.clearance_m()).map(|(f, d)| *f && *d <= band).collect()
}

/// Where a coverage candidate came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CandidateKind {
    /// A junction of the skeleton (V'_c_can).
    Junction,
    /// An auxiliary candidate sampled on the skeleton.
    Skeleton,
    /// An auxiliary candidate sampled in the informative band.
    Band,
    /// An auxiliary candidate placed along the normal of a target no other candidate sees.
    Targeted,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverageCandidate {
    pub cell: usize,
    pub pos: [f64; 2],
    pub kind: CandidateKind,
}

/// The skeleton of the free space eroded by the robot radius (the passable cells), the
/// informative band and the skeleton's junctions.
#[derive(Debug, Clone)]
pub struct CoverageLayers {
    pub band: Vec<bool>,
    pub skeleton: Vec<bool>,
    pub junctions: Vec<usize>,
}

pub fn coverage_layers(view: &MapView, cfg: &ViewpointConfig) -> CoverageLayers {
    let skel = skeleton(&view.geometry, &view.passable);
    let js = junctions(&view.geometry, &skel);
    CoverageLayers { band: informative_band(view, cfg), skeleton: skel, junctions: js }
}

/// The candidate viewpoints: the skeleton's junctions, then `n_auxiliary` cells sampled (seeded)
/// half on the skeleton and half in the informative band. Every candidate is placeable (clear of
/// obstacles by the radius and the margin) and reachable from the robot; a junction that is not
/// placeable moves to the nearest placeable cell within 0.25 m, or is dropped. Sampled
/// candidates keep `candidate_spacing_m` from every other candidate.
pub fn coverage_candidates(
    view: &MapView,
    field: &DistanceField,
    layers: &CoverageLayers,
    cfg: &ViewpointConfig,
) -> Vec<CoverageCandidate> {
    let g = &view.geometry;
    let ok = |i: usize| view.placeable[i] && field.is_reachable(i);
    let mut out: Vec<CoverageCandidate> = Vec::new();
    let mut taken = vec![false; g.n_cells()];
    let shift = (0.25 / g.resolution_m).ceil() as i64;
    for &j in &layers.junctions {
        let cell = if ok(j) {
            Some(j)
        } else {
            let (jc, jr) = g.cell(j);
            let mut best: Option<(i64, usize)> = None;
            for dr in -shift..=shift {
                for dc in -shift..=shift {
                    let (c, r) = (jc as i64 + dc, jr as i64 + dr);
                    let d2 = dc * dc + dr * dr;
                    if d2 > shift * shift || !g.contains(c, r) {
                        continue;
                    }
                    let i = g.index(c as usize, r as usize);
                    if ok(i) && best.is_none_or(|(bd, bi)| (d2, i) < (bd, bi)) {
                        best = Some((d2, i));
                    }
                }
            }
            best.map(|(_, i)| i)
        };
        if let Some(c) = cell
            && !taken[c]
        {
            taken[c] = true;
            out.push(CoverageCandidate { cell: c, pos: g.index_center(c), kind: CandidateKind::Junction });
        }
    }
    let skeleton_pool: Vec<usize> = (0..g.n_cells()).filter(|&i| layers.skeleton[i] && ok(i)).collect();
    let band_pool: Vec<usize> = (0..g.n_cells()).filter(|&i| layers.band[i] && ok(i)).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let n_skeleton = cfg.n_auxiliary / 2;
    let spacing2 = cfg.candidate_spacing_m * cfg.candidate_spacing_m;
    for (pool, n, kind) in [
        (&skeleton_pool, n_skeleton, CandidateKind::Skeleton),
        (&band_pool, cfg.n_auxiliary - n_skeleton, CandidateKind::Band),
    ] {
        if pool.is_empty() {
            continue;
        }
        let mut added = 0;
        let mut attempts = 0;
        while added < n && attempts < 30 * n {
            attempts += 1;
            let c = pool[rng.random_range(0..pool.len())];
            if taken[c] {
                continue;
            }
            let p = g.index_center(c);
            if out.iter().any(|o| (o.pos[0] - p[0]).powi(2) + (o.pos[1] - p[1]).powi(2) < spacing2) {
                continue;
            }
            taken[c] = true;
            out.push(CoverageCandidate { cell: c, pos: p, kind });
            added += 1;
        }
    }
    out
}

/// What a set of real camera frames has covered, keyed by cell so that it survives target
/// re-extraction when the map grows. A target counts as seen when a seen cell lies within
/// `match_cells` of its cell (Chebyshev distance; 1 by default): a surface that the map moves
/// by a few cells stays seen. With a tilting camera ([`CoverageState::track_tops`]) a seen
/// target is covered once no surface within `match_cells` is open ([`SurfaceTops`]); otherwise
/// seen is covered.
#[derive(Debug, Clone, PartialEq)]
pub struct CoverageState {
    geometry: GridGeometry,
    seen: Vec<bool>,
    /// Cells with a seen cell within `match_cells`: what [`CoverageState::is_seen`] asks,
    /// kept as cells are seen.
    near_seen: Vec<bool>,
    match_cells: i64,
    tops: Option<SurfaceTops>,
    /// Cells with a target that a frame looked up at (see [`CoverageState::observe`]), and the
    /// cells within `match_cells` of one.
    looked_up: Vec<bool>,
    near_looked_up: Vec<bool>,
}

/// The camera of one frame, in the plane: where it is, where it looks, what it measures. Take
/// the position and yaw from the camera's pose at the estimated robot pose
/// (`RgbdConfig::camera_pose`), never from ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    pub position: [f64; 2],
    pub yaw_rad: f64,
    pub hfov_rad: f64,
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// How high the view reaches, for a tilting head.
    pub vertical: Option<VerticalView>,
}

/// The upper edge of a tilting head's view: the camera's height, the elevation of the edge
/// above the horizontal in this frame, and at the head's most upward tilt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerticalView {
    pub height_m: f64,
    pub upper_edge_rad: f64,
    pub highest_edge_rad: f64,
}

impl CoverageState {
    pub fn new(geometry: GridGeometry) -> CoverageState {
        CoverageState::with_match(geometry, 1)
    }

    /// A state whose targets count as covered when a seen cell lies within `match_cells`.
    pub fn with_match(geometry: GridGeometry, match_cells: usize) -> CoverageState {
        let n = geometry.n_cells();
        CoverageState {
            geometry,
            seen: vec![false; n],
            near_seen: vec![false; n],
            match_cells: match_cells as i64,
            tops: None,
            looked_up: vec![false; n],
            near_looked_up: vec![false; n],
        }
    }

    /// Tracks the surfaces' tops from here on (a tilting camera): a top counts as seen once a
    /// view reached `margin_m` above it or `cap_m` high.
    pub fn track_tops(&mut self, margin_m: f64, cap_m: f64) {
        self.tops = Some(SurfaceTops::new(self.geometry, margin_m, cap_m));
    }

    /// The surface tops, when tracked.
    pub fn tops(&self) -> Option<&SurfaceTops> {
        self.tops.as_ref()
    }

    /// Takes one frame's depth points (map frame) into the surface tops, when tracked. Returns
    /// how many cells' surfaces opened or closed.
    pub fn observe_tops(&mut self, view: &ViewReach, points: impl IntoIterator<Item = [f64; 3]>) -> usize {
        self.tops.as_mut().map_or(0, |tops| tops.observe(view, points))
    }

    /// The highest open surface top near the target at `p`, when tops are tracked and one is.
    pub fn open_top_near(&self, p: [f64; 2]) -> Option<f64> {
        self.tops.as_ref()?.open_top_near(p, self.match_cells)
    }

    /// Moves the seen cells onto another grid geometry (the map was resized or moved).
    pub fn rebase(&mut self, geometry: GridGeometry) {
        if geometry == self.geometry {
            return;
        }
        let mut old = std::mem::replace(self, CoverageState::with_match(geometry, self.match_cells.max(0) as usize));
        for (i, s) in old.seen.iter().enumerate() {
            if *s && let Some(j) = geometry.world_to_index(old.geometry.index_center(i)) {
                self.see(j);
            }
        }
        for (i, s) in old.looked_up.iter().enumerate() {
            if *s && let Some(j) = geometry.world_to_index(old.geometry.index_center(i)) {
                self.look_up(j);
            }
        }
        if let Some(mut tops) = old.tops.take() {
            tops.rebase(geometry);
            self.tops = Some(tops);
        }
    }

    /// Marks the cell containing `p` as seen.
    pub fn mark(&mut self, p: [f64; 2]) {
        if let Some(i) = self.geometry.world_to_index(p) {
            self.see(i);
        }
    }

    /// Marks cell `i` as seen, and the cells within `match_cells` of it as near a seen one.
    fn see(&mut self, i: usize) {
        if !self.seen[i] {
            self.seen[i] = true;
            mark_near(&self.geometry, self.match_cells, i, &mut self.near_seen);
        }
    }

    /// Marks cell `i` as looked up at, and the cells within `match_cells` of it.
    fn look_up(&mut self, i: usize) {
        if !self.looked_up[i] {
            self.looked_up[i] = true;
            mark_near(&self.geometry, self.match_cells, i, &mut self.near_looked_up);
        }
    }

    /// The number of cells marked seen.
    pub fn n_seen(&self) -> usize {
        self.seen.iter().filter(|s| **s).count()
    }

    /// Whether the target at world point `p` is covered: seen, and with tracked tops, looked up
    /// at or with no open surface near it.
    pub fn is_covered(&self, p: [f64; 2]) -> bool {
        self.is_seen(p) && (self.tops.is_none() || self.looked_up_near(p) || self.open_top_near(p).is_none())
    }

    /// Whether a frame looked up at a target within `match_cells` of the cell holding `p`.
    fn looked_up_near(&self, p: [f64; 2]) -> bool {
        self.geometry.world_to_index(p).is_some_and(|i| self.near_looked_up[i])
    }

    /// Whether the target at world point `p` was seen: a seen cell lies within `match_cells` of
    /// its cell.
    pub fn is_seen(&self, p: [f64; 2]) -> bool {
        let g = &self.geometry;
        let (c, r) = g.world_to_cell_unchecked(p);
        if g.contains(c, r) {
            return self.near_seen[g.index(c as usize, r as usize)];
        }
        // Outside the grid, the seen cells within reach inside it.
        let m = self.match_cells;
        (-m..=m).any(|dr| {
            (-m..=m).any(|dc| g.contains(c + dc, r + dr) && self.seen[g.index((c + dc) as usize, (r + dr) as usize)])
        })
    }

    /// Covered flags for every target.
    pub fn covered(&self, targets: &CoverageTargets) -> Vec<bool> {
        targets.targets.iter().map(|t| self.is_covered(t.pos)).collect()
    }

    /// Marks every target the frame saw: within the camera's range and horizontal field of
    /// view, in line of sight, at an incidence within the limit. With tracked tops, a seen target
    /// with an open surface near it is also looked up at when the view's upper edge reached,
    /// at the target's distance, what the tops ask ([`SurfaceTops::needed_m`]) or as high as the
    /// head can look from there. Returns how many targets this frame covered that were not
    /// covered before.
    pub fn observe(
        &mut self,
        view: &MapView,
        targets: &CoverageTargets,
        camera: &CameraView,
        cfg: &ViewpointConfig,
    ) -> usize {
        self.rebase(view.geometry);
        let g = &view.geometry;
        let Some((vc, vr)) = g.world_to_cell(camera.position) else {
            return 0;
        };
        let rules = Rules::with_range(g, cfg, camera.range_min_m, camera.range_max_m);
        let half = 0.5 * camera.hfov_rad + 1e-9;
        let (c, r) = (vc as i64, vr as i64);
        let mut newly = 0;
        let mut hits = Vec::new();
        targets.tiles.for_each_in_box(
            c - rules.rmax_cells,
            r - rules.rmax_cells,
            c + rules.rmax_cells,
            r + rules.rmax_cells,
            |k| {
                let t = &targets.targets[k as usize];
                let bearing = (t.pos[1] - camera.position[1]).atan2(t.pos[0] - camera.position[0]);
                if normalize_angle(bearing - camera.yaw_rad).abs() <= half
                    && visible_with(g, &view.free, &rules, (vc, vr), t)
                {
                    hits.push(k);
                }
            },
        );
        for k in hits {
            let t = &targets.targets[k as usize];
            let was_covered = self.is_covered(t.pos);
            self.see(t.cell);
            if let (Some(tops), Some(vertical)) = (&self.tops, &camera.vertical)
                && let Some(top) = tops.open_top_near(t.pos, self.match_cells)
            {
                let d = (t.pos[0] - camera.position[0]).hypot(t.pos[1] - camera.position[1]);
                let reach = |edge: f64| vertical.height_m + d * edge.tan();
                if reach(vertical.upper_edge_rad) + 1e-6 >= tops.needed_m(top).min(reach(vertical.highest_edge_rad)) {
                    self.look_up(t.cell);
                }
            }
            newly += usize::from(!was_covered && self.is_covered(t.pos));
        }
        newly
    }
}

/// Marks the cells within `m` (Chebyshev) of cell `i`.
fn mark_near(g: &GridGeometry, m: i64, i: usize, near: &mut [bool]) {
    let (c, r) = g.cell(i);
    let m = m.max(0) as usize;
    for rr in r.saturating_sub(m)..=(r + m).min(g.height - 1) {
        near[rr * g.width + c.saturating_sub(m)..=rr * g.width + (c + m).min(g.width - 1)].fill(true);
    }
}

/// A chosen coverage viewpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct CoverageViewpoint {
    /// Index into [`CoverageResult::candidates`].
    pub candidate: usize,
    pub cell: usize,
    pub pos: [f64; 2],
    /// Headings that bring every assigned target into the field of view (at most
    /// [`crate::MAX_HEADINGS`]).
    pub headings_rad: Vec<f64>,
    /// The targets this viewpoint is responsible for (each coverable target is assigned to
    /// the nearest chosen viewpoint that sees it), ascending.
    pub targets: Vec<u32>,
}

/// One generation of V_c. The counts partition the targets: covered + coverable + uncoverable.
#[derive(Debug, Clone, PartialEq)]
pub struct CoverageResult {
    pub viewpoints: Vec<CoverageViewpoint>,
    pub candidates: Vec<CoverageCandidate>,
    pub n_targets: usize,
    /// Already seen by a camera frame.
    pub n_covered: usize,
    /// Not covered yet, and seen by at least one candidate: V_c covers all of these.
    pub n_coverable: usize,
    /// Not covered yet, and seen by no candidate.
    pub n_uncoverable: usize,
    /// Indices of the uncoverable targets.
    pub uncoverable: Vec<u32>,
    /// Not covered yet, and left out of this generation by the caller (given up on, or already
    /// assigned to a current viewpoint when V_c is extended).
    pub n_excluded: usize,
    /// Viewpoints of the greedy cover (reductions, greedy, redundancy elimination).
    pub greedy_count: usize,
    /// Viewpoints of Chvátal's plain greedy with redundancy elimination, for comparison.
    pub plain_greedy_count: usize,
    /// Viewpoints of the exact cover, when the solver ran and finished.
    pub exact_count: Option<usize>,
    /// No coverable target is left.
    pub complete: bool,
}

/// V_c: a minimum set of candidates that sees every coverable target not yet covered.
///
/// The greedy cover is the baseline; when `exact_solver` is set and the exact solver finishes
/// within its limits, its cover replaces the greedy one. Fails when the field or the targets
/// come from another grid than `view`.
pub fn coverage_viewpoints(
    view: &MapView,
    field: &DistanceField,
    targets: &CoverageTargets,
    state: &CoverageState,
    cfg: &ViewpointConfig,
) -> Result<CoverageResult, ViewpointError> {
    let layers = coverage_layers(view, cfg);
    coverage_viewpoints_with(view, field, targets, state, &layers, &[], cfg)
}

/// [`coverage_viewpoints`] with the skeleton layers already computed (by [`coverage_layers`]
/// on the same view), leaving out the targets `excluded` marks (indexed like the targets;
/// empty leaves out none).
pub fn coverage_viewpoints_with(
    view: &MapView,
    field: &DistanceField,
    targets: &CoverageTargets,
    state: &CoverageState,
    layers: &CoverageLayers,
    excluded: &[bool],
    cfg: &ViewpointConfig,
) -> Result<CoverageResult, ViewpointError> {
    field.check(view)?;
    let n_cells = view.geometry.n_cells();
    if targets.geometry != view.geometry {
        return Err(ViewpointError::Mismatch("the coverage targets were extracted from another grid"));
    }
    if layers.skeleton.len() != n_cells
        || layers.band.len() != n_cells
        || layers.junctions.iter().any(|&j| j >= n_cells)
    {
        return Err(ViewpointError::Mismatch("the coverage layers were computed on another grid"));
    }
    if !excluded.is_empty() && excluded.len() != targets.len() {
        return Err(ViewpointError::Mismatch("the excluded mask does not match the coverage targets"));
    }
    let covered = state.covered(targets);
    let is_excluded = |k: usize| excluded.get(k).copied().unwrap_or(false);
    let uncovered: Vec<bool> = covered.iter().enumerate().map(|(k, c)| !c && !is_excluded(k)).collect();
    let n_excluded = covered.iter().enumerate().filter(|&(k, c)| !c && is_excluded(k)).count();
    let mut candidates = coverage_candidates(view, field, layers, cfg);
    let cells: Vec<usize> = candidates.iter().map(|c| c.cell).collect();
    let mut sets = visibility(view, targets, &cells, Some(&uncovered), cfg);

    let n = targets.len();
    let mut seen_by_any = vec![false; n];
    for s in &sets {
        for &k in s {
            seen_by_any[k as usize] = true;
        }
    }
    add_targeted_candidates(view, field, targets, &uncovered, &mut seen_by_any, &mut candidates, &mut sets, cfg);

    let universe: Vec<bool> = (0..n).map(|k| uncovered[k] && seen_by_any[k]).collect();
    let greedy = greedy_set_cover(&sets, &universe);
    let plain_greedy_count = plain_greedy_set_cover(&sets, &universe).len();
    let exact = if cfg.exact_solver {
        let budget = ExactBudget {
            max_rows: cfg.exact_max_rows,
            max_sets: cfg.exact_max_sets,
            max_nodes: cfg.exact_node_budget,
        };
        exact_set_cover(&sets, &universe, &budget)
    } else {
        None
    };
    let greedy_count = greedy.len();
    let exact_count = exact.as_ref().map(Vec::len);
    let chosen = match exact {
        Some(e) if e.len() <= greedy.len() => e,
        _ => greedy,
    };

    // Each coverable target goes to the nearest chosen viewpoint that sees it.
    let mut assigned: Vec<Vec<u32>> = vec![Vec::new(); chosen.len()];
    let mut best = vec![(f64::INFINITY, usize::MAX); n];
    for (slot, &s) in chosen.iter().enumerate() {
        let p = candidates[s].pos;
        for &k in &sets[s] {
            let q = targets.targets[k as usize].pos;
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            if d < best[k as usize].0 {
                best[k as usize] = (d, slot);
            }
        }
    }
    for (k, (_, slot)) in best.iter().enumerate() {
        if universe[k] && *slot != usize::MAX {
            assigned[*slot].push(k as u32);
        }
    }
    let sector = cfg.sector_width_rad();
    let viewpoints = chosen
        .iter()
        .zip(assigned)
        .map(|(&s, ts)| {
            let c = &candidates[s];
            CoverageViewpoint {
                candidate: s,
                cell: c.cell,
                pos: c.pos,
                headings_rad: headings_towards(c.pos, ts.iter().map(|&k| targets.targets[k as usize].pos), sector),
                targets: ts,
            }
        })
        .collect();
    let n_covered = covered.iter().filter(|c| **c).count();
    let n_coverable = universe.iter().filter(|u| **u).count();
    let uncoverable: Vec<u32> = (0..n).filter(|&k| uncovered[k] && !seen_by_any[k]).map(|k| k as u32).collect();
    Ok(CoverageResult {
        viewpoints,
        candidates,
        n_targets: n,
        n_covered,
        n_coverable,
        n_uncoverable: uncoverable.len(),
        uncoverable,
        n_excluded,
        greedy_count,
        plain_greedy_count,
        exact_count,
        complete: n_coverable == 0,
    })
}

/// For targets no candidate sees, tries placeable reachable cells along the target's normal
/// (0.7 to 3.5 m out, up to 70 degrees either side) and adds the first that sees it, with its
/// full visibility set, up to `n_repair_max` candidates.
#[allow(clippy::too_many_arguments)]
fn add_targeted_candidates(
    view: &MapView,
    field: &DistanceField,
    targets: &CoverageTargets,
    uncovered: &[bool],
    seen_by_any: &mut [bool],
    candidates: &mut Vec<CoverageCandidate>,
    sets: &mut Vec<Vec<u32>>,
    cfg: &ViewpointConfig,
) {
    const DISTANCES_M: [f64; 7] = [1.0, 1.5, 0.7, 2.0, 2.5, 3.0, 3.5];
    const ANGLES_DEG: [f64; 7] = [0.0, 25.0, -25.0, 50.0, -50.0, 70.0, -70.0];
    let g = &view.geometry;
    let rules = Rules::new(g, cfg);
    let mut added = 0;
    for k in 0..targets.len() {
        if added >= cfg.n_repair_max {
            break;
        }
        if !uncovered[k] || seen_by_any[k] {
            continue;
        }
        let t = &targets.targets[k];
        let base = if t.normal == [0.0, 0.0] { 0.0 } else { f64::from(t.normal[1]).atan2(f64::from(t.normal[0])) };
        let angles: Vec<f64> = if t.normal == [0.0, 0.0] {
            (0..8).map(|i| f64::from(i) * std::f64::consts::FRAC_PI_4).collect()
        } else {
            ANGLES_DEG.iter().map(|a| base + a.to_radians()).collect()
        };
        let mut found = None;
        'search: for d in DISTANCES_M {
            if d < cfg.camera_range_min_m || d > cfg.camera_range_max_m {
                continue;
            }
            for &a in &angles {
                let p = [t.pos[0] + d * a.cos(), t.pos[1] + d * a.sin()];
                let Some(cell) = g.world_to_index(p) else {
                    continue;
                };
                if view.placeable[cell]
                    && field.is_reachable(cell)
                    && visible_with(g, &view.free, &rules, g.cell(cell), t)
                {
                    found = Some(cell);
                    break 'search;
                }
            }
        }
        let Some(cell) = found else {
            continue;
        };
        let set = visibility(view, targets, &[cell], Some(uncovered), cfg).pop().unwrap_or_default();
        for &j in &set {
            seen_by_any[j as usize] = true;
        }
        candidates.push(CoverageCandidate { cell, pos: g.index_center(cell), kind: CandidateKind::Targeted });
        sets.push(set);
        added += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MAX_HEADINGS;
    use vantage_grid::Grid;
    use vantage_grid::occupancy::{FREE, OCCUPIED};

    /// A 6 x 6 m room (walls one cell thick) with an optional pillar.
    fn room(pillar: bool) -> Grid<i8> {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 120, 120);
        let mut grid = Grid::new(g, FREE);
        for i in 0..g.n_cells() {
            let (c, r) = g.cell(i);
            let wall = c == 0 || r == 0 || c == 119 || r == 119;
            let post = pillar && (58..62).contains(&c) && (58..62).contains(&r);
            if wall || post {
                grid.cells[i] = OCCUPIED;
            }
        }
        grid
    }

    fn target_at(targets: &CoverageTargets, g: &GridGeometry, c: usize, r: usize) -> CoverageTarget {
        *targets.targets.iter().find(|t| t.cell == g.index(c, r)).expect("a target there")
    }

    #[test]
    fn targets_lie_on_the_boundary_with_outward_normals() {
        let cfg = ViewpointConfig::default();
        let view = MapView::new(&room(false), &cfg).expect("view");
        let targets = CoverageTargets::extract(&view);
        let g = view.geometry;
        assert_eq!(targets.len(), 4 * 118 - 4);
        let t = target_at(&targets, &g, 60, 1);
        assert!((t.normal[0]).abs() < 1e-6 && (t.normal[1] - 1.0).abs() < 1e-6, "{:?}", t.normal);
        let t = target_at(&targets, &g, 118, 60);
        assert!((t.normal[0] + 1.0).abs() < 1e-6, "{:?}", t.normal);
        let corner = target_at(&targets, &g, 1, 1);
        assert!((corner.normal[0] - corner.normal[1]).abs() < 1e-6 && corner.normal[0] > 0.0);
    }

    #[test]
    fn visibility_honours_range_occlusion_and_the_incidence_limit() {
        let cfg = ViewpointConfig::default();
        let view = MapView::new(&room(false), &cfg).expect("view");
        let targets = CoverageTargets::extract(&view);
        let g = view.geometry;
        // The south wall's target at column 60 (y = 0.075 m), normal +y.
        let t = target_at(&targets, &g, 60, 1);
        let at = |c: usize, r: usize| target_visible(&view, g.index(c, r), &t, &cfg);
        assert!(at(60, 20), "straight in front, 0.95 m");
        assert!(!at(60, 5), "closer than the minimum range");
        // Range: 4.5 m = 90 cells.
        assert!(at(60, 91), "4.5 m");
        assert!(!at(60, 92), "beyond 4.5 m");
        // Incidence: 10 cells above the wall, an offset of 10 tan(80 deg) = 56.7 cells is the limit.
        assert!(at(60 + 55, 11), "inside 80 degrees");
        assert!(!at(60 + 58, 11), "beyond 80 degrees");

        // Occlusion: a pillar at columns and rows 58..62.
        let view = MapView::new(&room(true), &cfg).expect("view");
        let targets = CoverageTargets::extract(&view);
        let t = target_at(&targets, &g, 60, 1);
        let at = |c: usize, r: usize| target_visible(&view, g.index(c, r), &t, &cfg);
        assert!(at(60, 56), "just in front of the pillar");
        assert!(!at(60, 80), "behind the pillar");
        assert!(at(70, 80), "beside the pillar's shadow");
    }

    #[test]
    fn a_frame_covers_only_what_its_field_of_view_saw() {
        let cfg = ViewpointConfig::default();
        let view = MapView::new(&room(false), &cfg).expect("view");
        let targets = CoverageTargets::extract(&view);
        let g = view.geometry;
        let mut state = CoverageState::new(g);
        let camera = CameraView {
            position: g.cell_center(60, 40),
            yaw_rad: -std::f64::consts::FRAC_PI_2,
            hfov_rad: 58f64.to_radians(),
            range_min_m: 0.5,
            range_max_m: 4.5,
            vertical: None,
        };
        let newly = state.observe(&view, &targets, &camera, &cfg);
        assert!(newly > 0);
        let covered = state.covered(&targets);
        let south = target_at(&targets, &g, 60, 1);
        assert!(state.is_covered(south.pos));
        let north = target_at(&targets, &g, 60, 118);
        assert!(!state.is_covered(north.pos), "behind the camera");
        // Every covered target is on the south wall within the field of view (or next to one).
        for (t, c) in targets.targets.iter().zip(&covered) {
            if *c {
                assert!(g.cell(t.cell).1 <= 2, "{:?}", g.cell(t.cell));
            }
        }
        assert_eq!(state.observe(&view, &targets, &camera, &cfg), 0, "nothing new the second time");
    }

    /// Issue 18: with a tilting head, the south wall seen at the rest tilt, its points filling
    /// the view's upper edge, is open: seen but not covered. A frame looking up to 2 m covers
    /// it; one looking up too little does not.
    #[test]
    fn an_open_wall_is_covered_once_a_frame_looked_up_at_it() {
        let cfg = ViewpointConfig::default();
        let view = MapView::new(&room(false), &cfg).expect("view");
        let targets = CoverageTargets::extract(&view);
        let g = view.geometry;
        let mut state = CoverageState::with_match(g, 3);
        state.track_tops(cfg.top_margin_m, cfg.look_up_to_m);
        let position = g.cell_center(60, 40);
        let edge = |tilt_down: f64| 0.5 * cfg.camera.vfov_rad - tilt_down;
        let camera = |tilt_down: f64| CameraView {
            position,
            yaw_rad: -std::f64::consts::FRAC_PI_2,
            hfov_rad: 58f64.to_radians(),
            range_min_m: 0.5,
            range_max_m: 4.5,
            vertical: Some(VerticalView {
                height_m: 1.2,
                upper_edge_rad: edge(tilt_down),
                highest_edge_rad: edge(cfg.camera.range_rad[0]),
            }),
        };
        // The wall's face (y = 0.05 m) up to where each view's upper edge meets it.
        let wall = |tilt_down: f64| {
            let reach = ViewReach { origin: [position[0], position[1], 1.2], upper_edge_rad: edge(tilt_down) };
            let mut points = Vec::new();
            for k in -20..=20 {
                let x = position[0] + 0.05 * f64::from(k);
                let top = reach.height_at((x - position[0]).hypot(position[1] - 0.05)).min(2.5);
                points.extend((0..=(top / 0.05) as usize).map(|j| [x, 0.05, 0.05 * j as f64]));
            }
            (reach, points)
        };
        let south = target_at(&targets, &g, 60, 1).pos;
        let (reach, points) = wall(cfg.camera.rest_rad);
        assert!(state.observe_tops(&reach, points) > 0);
        state.observe(&view, &targets, &camera(cfg.camera.rest_rad), &cfg);
        assert!(state.is_seen(south) && !state.is_covered(south), "open: {:?}", state.open_top_near(south));
        // 2 m from the wall, 9.7 degrees down reaches 1.64 m there: not enough.
        let (reach, points) = wall(0.17);
        state.observe_tops(&reach, points);
        state.observe(&view, &targets, &camera(0.17), &cfg);
        assert!(!state.is_covered(south));
        // Looking up to 2 m covers it, measured at the target even where no depth point fell.
        let tilt = crate::heights::up_tilt(2.0, 1.2, cfg.camera.vfov_rad, cfg.look_up_to_m, cfg.camera.range_rad);
        let mut looked = state.clone();
        assert!(looked.observe(&view, &targets, &camera(tilt), &cfg) > 0);
        assert!(looked.is_covered(south) && looked.open_top_near(south).is_some());
        // And the wall's points up to 2 m close its top.
        let (reach, points) = wall(tilt);
        assert!(state.observe_tops(&reach, points) > 0);
        assert!(state.is_covered(south) && state.open_top_near(south).is_none());
        // A fixed camera covers what it sees.
        let mut fixed = CoverageState::with_match(g, 3);
        fixed.observe(&view, &targets, &camera(cfg.camera.rest_rad), &cfg);
        assert!(fixed.is_covered(south));
    }

    #[test]
    fn targets_hidden_in_a_bent_slot_are_reported_uncoverable() {
        let cfg = ViewpointConfig::default();
        let mut grid = room(false);
        let g = grid.geometry;
        // A solid block on the east wall with an L-shaped slot two cells wide: in from the west
        // at rows 60-61, then north at columns 110-111 up to row 75.
        for r in 40..90 {
            for c in 100..119 {
                let leg1 = (60..62).contains(&r) && (100..112).contains(&c);
                let leg2 = (60..76).contains(&r) && (110..112).contains(&c);
                grid.cells[g.index(c, r)] = if leg1 || leg2 { FREE } else { OCCUPIED };
            }
        }
        let view = MapView::new(&grid, &cfg).expect("view");
        let targets = CoverageTargets::extract(&view);
        let field = view.distance_field(g.cell_center(30, 30));
        let result = coverage_viewpoints(&view, &field, &targets, &CoverageState::new(g), &cfg).expect("same grid");
        let hidden: Vec<usize> = (0..targets.len())
            .filter(|&k| {
                let (c, r) = g.cell(targets.targets[k].cell);
                (70..76).contains(&r) && (110..112).contains(&c)
            })
            .collect();
        assert!(!hidden.is_empty());
        for k in hidden {
            assert!(result.uncoverable.contains(&(k as u32)), "target {k} at {:?}", targets.targets[k].pos);
        }
        assert_eq!(result.n_uncoverable, result.uncoverable.len());
        assert!(!result.complete);
    }

    #[test]
    fn inputs_from_another_grid_are_an_error_not_a_panic() {
        let cfg = ViewpointConfig::default();
        let view = MapView::new(&room(false), &cfg).expect("view");
        let small = MapView::new(&Grid::new(GridGeometry::new(0.05, [0.0, 0.0], 10, 10), FREE), &cfg).expect("view");
        let field = view.distance_field([1.0, 1.0]);
        let targets = CoverageTargets::extract(&view);
        let state = CoverageState::new(view.geometry);
        let other_field = small.distance_field([0.2, 0.2]);
        let other_targets = CoverageTargets::extract(&small);
        assert!(matches!(
            coverage_viewpoints(&view, &other_field, &targets, &state, &cfg),
            Err(ViewpointError::Mismatch(_))
        ));
        assert!(matches!(
            coverage_viewpoints(&view, &field, &other_targets, &state, &cfg),
            Err(ViewpointError::Mismatch(_))
        ));
        assert!(crate::verification_viewpoints(&small, &field, &[], &cfg).is_err());
        assert!(crate::exploration_viewpoint(&small, &field, &[], &cfg).is_err());
    }

    #[test]
    fn a_wider_match_counts_targets_a_few_cells_from_a_seen_one() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 40, 40);
        let cfg = ViewpointConfig::default();
        let cells = cfg.coverage_match_cells(g.resolution_m);
        assert_eq!(cells, 3, "0.15 m at 0.05 m");
        assert_eq!(ViewpointConfig { coverage_match_m: 0.0, ..cfg }.coverage_match_cells(0.05), 1);
        let mut state = CoverageState::with_match(g, cells);
        state.mark(g.cell_center(20, 20));
        assert!(state.is_covered(g.cell_center(23, 17)));
        assert!(!state.is_covered(g.cell_center(24, 20)));
        assert!(!CoverageState::new(g).is_covered(g.cell_center(20, 20)));
        // The match survives a grown map.
        let mut narrow = CoverageState::new(g);
        narrow.mark(g.cell_center(20, 20));
        assert!(!narrow.is_covered(g.cell_center(22, 20)));
        state.rebase(GridGeometry::new(0.05, [-1.0, -1.0], 80, 80));
        assert!(state.is_covered(g.cell_center(23, 20)));
    }

    proptest::proptest! {
        #[test]
        fn a_target_is_covered_when_a_seen_cell_lies_within_the_match(
            w in 1usize..20, h in 1usize..20, m in 0usize..4,
            marks in proptest::collection::vec((-0.3f64..1.3, -0.3f64..1.3), 0..12),
            queries in proptest::collection::vec((-0.5f64..1.5, -0.5f64..1.5), 1..40),
        ) {
            let g = GridGeometry::new(0.05, [0.0, 0.0], w, h);
            let mut state = CoverageState::with_match(g, m);
            let mut seen = Vec::new();
            for (x, y) in marks {
                let p = [x * w as f64 * 0.05, y * h as f64 * 0.05];
                state.mark(p);
                seen.extend(g.world_to_index(p));
            }
            for (x, y) in queries {
                let p = [x * w as f64 * 0.05, y * h as f64 * 0.05];
                let (c, r) = g.world_to_cell_unchecked(p);
                let expected = seen.iter().any(|&i| {
                    let (sc, sr) = g.cell(i);
                    (sc as i64 - c).abs() <= m as i64 && (sr as i64 - r).abs() <= m as i64
                });
                proptest::prop_assert_eq!(state.is_covered(p), expected, "{:?} in {}x{}, match {}", p, w, h, m);
            }
        }
    }

    #[test]
    fn coverage_state_survives_a_grown_map() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 40, 40);
        let mut state = CoverageState::new(g);
        state.mark([1.0, 1.0]);
        let bigger = GridGeometry::new(0.05, [-1.0, -1.0], 80, 80);
        state.rebase(bigger);
        assert!(state.is_covered([1.0, 1.0]));
        assert!(state.is_covered([1.04, 1.0]), "the neighbouring cell");
        assert!(!state.is_covered([1.2, 1.0]));
    }

    #[test]
    fn coverage_viewpoints_in_a_room_cover_every_coverable_target() {
        let cfg = ViewpointConfig::default();
        let view = MapView::new(&room(true), &cfg).expect("view");
        let targets = CoverageTargets::extract(&view);
        let g = view.geometry;
        let field = view.distance_field(g.cell_center(20, 20));
        let state = CoverageState::new(g);
        let result = coverage_viewpoints(&view, &field, &targets, &state, &cfg).expect("same grid");
        assert_eq!(result.n_targets, result.n_covered + result.n_coverable + result.n_uncoverable);
        assert!(result.n_coverable > 0 && !result.viewpoints.is_empty());
        let uncoverable: std::collections::HashSet<u32> = result.uncoverable.iter().copied().collect();
        for (k, t) in targets.targets.iter().enumerate() {
            if uncoverable.contains(&(k as u32)) {
                continue;
            }
            assert!(
                result.viewpoints.iter().any(|v| target_visible(&view, v.cell, t, &cfg)),
                "target {k} at {:?} is not covered",
                t.pos
            );
        }
        for v in &result.viewpoints {
            assert!(view.placeable[v.cell] && field.is_reachable(v.cell));
            assert!(!v.headings_rad.is_empty() && v.headings_rad.len() <= MAX_HEADINGS);
            // Every assigned target is within half a sector of a heading.
            for &k in &v.targets {
                let q = targets.targets[k as usize].pos;
                let b = (q[1] - v.pos[1]).atan2(q[0] - v.pos[0]);
                let half = 0.5 * cfg.sector_width_rad() + 1e-9;
                assert!(v.headings_rad.iter().any(|h| normalize_angle(b - h).abs() <= half));
            }
        }
        // With the state marking every target covered, coverage is complete.
        let mut all = CoverageState::new(g);
        for t in &targets.targets {
            all.mark(t.pos);
        }
        let done = coverage_viewpoints(&view, &field, &targets, &all, &cfg).expect("same grid");
        assert!(done.complete && done.viewpoints.is_empty() && done.n_covered == done.n_targets);
    }
    #[test]
    fn excluded_targets_get_no_viewpoint_and_are_counted_apart() {
        let cfg = ViewpointConfig::default();
        let grid = room(false);
        let g = grid.geometry;
        let view = MapView::new(&grid, &cfg).expect("view");
        let targets = CoverageTargets::extract(&view);
        // The targets in the room's east half are left out (as given-up ones would be).
        let excluded: Vec<bool> = targets.targets.iter().map(|t| t.pos[0] > 4.0).collect();
        let field = view.distance_field(g.cell_center(20, 20));
        let state = CoverageState::new(g);
        let layers = coverage_layers(&view, &cfg);
        let result = coverage_viewpoints_with(&view, &field, &targets, &state, &layers, &excluded, &cfg).expect("same");
        let n_excluded = excluded.iter().filter(|d| **d).count();
        assert!(n_excluded > 0 && result.n_excluded == n_excluded);
        assert_eq!(result.n_targets, result.n_covered + result.n_coverable + result.n_uncoverable + n_excluded);
        for v in &result.viewpoints {
            assert!(v.targets.iter().all(|&k| !excluded[k as usize]), "a viewpoint for an excluded target");
        }
        assert!(result.uncoverable.iter().all(|&k| !excluded[k as usize]));
        // Without the mask the same targets are covered in this generation.
        let all = coverage_viewpoints_with(&view, &field, &targets, &state, &layers, &[], &cfg).expect("same");
        assert_eq!(all.n_excluded, 0);
        assert!(all.n_coverable > result.n_coverable);
        assert!(coverage_viewpoints_with(&view, &field, &targets, &state, &layers, &[true], &cfg).is_err());
    }
}
