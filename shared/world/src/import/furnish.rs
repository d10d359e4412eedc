//! The robot's start and seeded furniture and objects, placed where the robot can reach them and
//! where they block no passage.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::reach::{FloorRaster, Regions, fits};
use super::{ImportConfig, ImportError, ImportStats, Plan, PlanWall};
use crate::{Footprint, FurnitureKind, Wall, coco};

/// What furniture and objects to place, and how many.
#[derive(Debug, Clone, PartialEq)]
pub struct FurnishConfig {
    /// Seeds every random choice: the same seed, plan and configuration give the same file.
    pub seed: u64,
    /// Pieces of furniture per square metre of the floor the robot reaches.
    pub furniture_per_m2: f64,
    /// Objects per square metre of the floor the robot reaches.
    pub objects_per_m2: f64,
    /// The kinds of furniture drawn from.
    pub kinds: Vec<FurnitureKind>,
    /// The object classes drawn from: names of [`object_catalog`].
    pub classes: Vec<String>,
    /// The share of the furniture that is tall (shelves and cabinets `tall_height_m` high).
    pub tall_share: f64,
    /// The height range of tall furniture, metres.
    pub tall_height_m: [f64; 2],
    /// The share of the objects that stand on the floor; the others stand on furniture.
    pub floor_share: f64,
    /// Of the objects on furniture, the share on tall furniture (when there is some).
    pub tall_object_share: f64,
    /// An object's viewing positions: where the robot's centre reaches, at least the camera's
    /// minimum range and at most this far from the object, with a clear line across the floor
    /// plan (the piece it stands on aside). Every object has one.
    pub view_distance_m: f64,
    /// Furniture may cut a region's pieces smaller than this off it (square metres of robot
    /// centres, the corner behind a cabinet); a larger piece is a blocked passage.
    pub pocket_m2: f64,
    /// Space kept between pieces of furniture and floor objects, metres.
    pub gap_m: f64,
    /// How far a piece moves to stand against a wall, metres.
    pub snap_m: f64,
}

impl Default for FurnishConfig {
    fn default() -> Self {
        FurnishConfig {
            seed: 1,
            furniture_per_m2: 0.05,
            objects_per_m2: 0.08,
            kinds: vec![
                FurnitureKind::Table,
                FurnitureKind::Desk,
                FurnitureKind::Shelf,
                FurnitureKind::Cabinet,
                FurnitureKind::Sofa,
            ],
            classes: OBJECTS.iter().map(|c| c.name.to_string()).collect(),
            tall_share: 0.3,
            tall_height_m: [1.4, 1.8],
            floor_share: 0.25,
            tall_object_share: 0.35,
            view_distance_m: 1.5,
            pocket_m2: 0.5,
            gap_m: 0.1,
            snap_m: 0.8,
        }
    }
}

impl FurnishConfig {
    pub fn validate(&self) -> Result<(), ImportError> {
        let bad = |message: String| Err(ImportError::Config(format!("furnish.{message}")));
        for (key, v) in [("furniture_per_m2", self.furniture_per_m2), ("objects_per_m2", self.objects_per_m2)] {
            if !(v.is_finite() && (0.0..=2.0).contains(&v)) {
                return bad(format!("{key}: must be between 0 and 2 per square metre, got {v}"));
            }
        }
        for (key, v) in [
            ("tall_share", self.tall_share),
            ("floor_share", self.floor_share),
            ("tall_object_share", self.tall_object_share),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return bad(format!("{key}: must be a share between 0 and 1, got {v}"));
            }
        }
        let [lo, hi] = self.tall_height_m;
        if !(lo.is_finite() && hi.is_finite() && 0.2 <= lo && lo <= hi && hi <= 2.4) {
            return bad(format!("tall_height_m: must be [low, high] with 0.2 <= low <= high <= 2.4, got [{lo}, {hi}]"));
        }
        for (key, v) in [("view_distance_m", self.view_distance_m), ("snap_m", self.snap_m)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{key}: must be positive, got {v}"));
            }
        }
        for (key, v) in [("pocket_m2", self.pocket_m2), ("gap_m", self.gap_m)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{key}: must be zero or positive, got {v}"));
            }
        }
        if self.kinds.is_empty() && self.furniture_per_m2 > 0.0 {
            return bad("kinds: needs at least one kind of furniture".into());
        }
        if self.classes.is_empty() && self.objects_per_m2 > 0.0 {
            return bad("classes: needs at least one object class".into());
        }
        for c in &self.classes {
            if object_class(c).is_none() {
                let known: Vec<&str> = OBJECTS.iter().map(|o| o.name).collect();
                let what = if coco::class_id(c).is_some() {
                    format!("`{c}` is a COCO class without a typical size here")
                } else {
                    let hint =
                        coco::closest_class_name(c).map(|n| format!(" (did you mean `{n}`?)")).unwrap_or_default();
                    format!("`{c}` is not a COCO class{hint}")
                };
                return bad(format!("classes: {what}; the classes with sizes are {}", known.join(", ")));
            }
        }
        Ok(())
    }
}

/// An object class the importer can place, with a typical size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectClass {
    /// The COCO name.
    pub name: &'static str,
    /// `[sx, sy, sz]`, metres.
    pub size_m: [f64; 3],
    pub on_floor: bool,
    pub on_furniture: bool,
}

/// The classes the importer places, with the sizes of the built-in environments.
pub fn object_catalog() -> &'static [ObjectClass] {
    &OBJECTS
}

const fn class(name: &'static str, size_m: [f64; 3], on_floor: bool, on_furniture: bool) -> ObjectClass {
    ObjectClass { name, size_m, on_floor, on_furniture }
}

const OBJECTS: [ObjectClass; 15] = [
    class("laptop", [0.35, 0.25, 0.25], false, true),
    class("book", [0.22, 0.15, 0.04], false, true),
    class("bottle", [0.07, 0.07, 0.25], false, true),
    class("bowl", [0.2, 0.2, 0.08], false, true),
    class("clock", [0.3, 0.08, 0.3], false, true),
    class("cup", [0.08, 0.08, 0.1], false, true),
    class("keyboard", [0.45, 0.15, 0.03], false, true),
    class("microwave", [0.5, 0.35, 0.3], false, true),
    class("teddy bear", [0.3, 0.25, 0.35], false, true),
    class("tv", [1.0, 0.1, 0.6], false, true),
    class("vase", [0.15, 0.15, 0.3], false, true),
    class("potted plant", [0.4, 0.4, 0.6], true, true),
    class("chair", [0.5, 0.5, 0.9], true, false),
    class("suitcase", [0.4, 0.25, 0.65], true, false),
    class("backpack", [0.3, 0.2, 0.45], true, false),
];

fn object_class(name: &str) -> Option<&'static ObjectClass> {
    OBJECTS.iter().find(|c| c.name == name)
}

/// Size ranges of a kind of furniture, metres: `[min, max]` of its length, depth and height.
struct PieceShape {
    length: [f64; 2],
    depth: [f64; 2],
    height: [f64; 2],
    can_be_tall: bool,
}

fn shape(kind: FurnitureKind) -> PieceShape {
    let s = |length, depth, height, can_be_tall| PieceShape { length, depth, height, can_be_tall };
    match kind {
        FurnitureKind::Table => s([0.8, 1.8], [0.6, 1.0], [0.45, 0.75], false),
        FurnitureKind::Desk => s([1.2, 1.6], [0.6, 0.8], [0.75, 0.75], false),
        FurnitureKind::Shelf => s([0.8, 2.0], [0.35, 0.5], [0.9, 1.1], true),
        FurnitureKind::Cabinet => s([0.5, 1.6], [0.45, 0.6], [0.6, 1.0], true),
        FurnitureKind::Sofa => s([1.6, 2.4], [0.8, 0.95], [0.8, 0.8], false),
        FurnitureKind::Bed => s([1.9, 2.1], [0.9, 1.6], [0.5, 0.5], false),
    }
}

/// A placed piece of furniture (axis-aligned).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Piece {
    pub id: String,
    pub kind: FurnitureKind,
    pub center: [f64; 2],
    pub size: [f64; 2],
    pub height_m: f64,
}

/// A placed object (axis-aligned), on the floor or on piece `on`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Item {
    pub class: &'static str,
    pub center: [f64; 2],
    pub size: [f64; 3],
    pub on: Option<usize>,
}

/// The robot's start, the furniture and the objects of a plan.
#[derive(Debug, Clone)]
pub(crate) struct Furnished {
    pub start: [f64; 2],
    /// The driver's route: from the start to the reachable point farthest from it by path.
    pub route: Vec<[f64; 2]>,
    pub furniture: Vec<Piece>,
    pub objects: Vec<Item>,
    pub stats: ImportStats,
}

fn boxed(center: [f64; 2], size: [f64; 2]) -> Footprint {
    Footprint { center, half_extents: [0.5 * size[0], 0.5 * size[1]], yaw_rad: 0.0 }
}

/// The walls of a plan as the format builds them.
pub(crate) fn plan_walls(plan: &Plan, height_m: f64) -> Vec<Wall> {
    plan.walls
        .iter()
        .map(|w| match *w {
            PlanWall::Segment { a, b, thickness_m } => Wall { points: vec![a, b], thickness_m, height_m },
            PlanWall::Rect { min, max } => Wall::from_rect(min, max, height_m),
        })
        .collect()
}

/// Metres to whole millimetres, the grid every placed coordinate lies on.
fn mm(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0 + 0.0
}

/// A draw from `[lo, hi]` on a centimetre grid.
fn draw_cm(rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]) -> f64 {
    let (a, b) = ((lo * 100.0).round() as u32, (hi * 100.0).round() as u32);
    f64::from(rng.random_range(a..=b.max(a))) / 100.0
}

/// True with probability `p`, in thousandths.
fn chance(rng: &mut ChaCha8Rng, p: f64) -> bool {
    rng.random_range(0u32..1000) < (p * 1000.0).round() as u32
}

/// One of `n` things.
fn pick(rng: &mut ChaCha8Rng, n: usize) -> usize {
    rng.random_range(0..n as u32) as usize
}

/// The floor while it is furnished: the raster of everything on it, its regions at the body's
/// radius and at the clearance, and the start's region.
struct Floor {
    width_m: f64,
    height_m: f64,
    raster: FloorRaster,
    /// Everything on the floor, for exact overlap checks.
    walls: Vec<Footprint>,
    pieces: Vec<Footprint>,
    floor_items: Vec<Footprint>,
    /// The radii at which no region may split: the bare body and the clearance.
    radii: [f64; 2],
    regions: [Regions; 2],
    start: [f64; 2],
    start_cell: usize,
    /// The cells of the start's region at the clearance, in index order.
    reach: Vec<usize>,
    pocket_cells: usize,
    /// The camera's minimum range: the nearest a viewing position may be.
    view_min_m: f64,
}

impl Floor {
    /// The walls' floor, and the start: the cell farthest from the walls in the largest region
    /// where the robot fits with its clearance.
    fn new(plan: &Plan, walls: &[Wall], cfg: &ImportConfig, pocket_m2: f64) -> Result<Floor, ImportError> {
        let res = cfg.raster_resolution_m;
        let radii = [cfg.robot.body.radius_m + cfg.reach_margin_m, cfg.robot.clearance_m() + cfg.reach_margin_m];
        let mut raster = FloorRaster::new(plan.width_m, plan.height_m, res, radii[1] + 2.0 * res);
        let wall_boxes: Vec<Footprint> = walls.iter().flat_map(Wall::segment_footprints).collect();
        for f in &wall_boxes {
            raster.mark(f);
        }
        if let Some(poly) = &plan.interior {
            raster.mark_outside(poly);
        }
        let regions = radii.map(|r| Regions::of(&raster.geometry, &raster.free_at(r)));
        let d = raster.distance();
        let Some(largest) = regions[1].largest() else {
            return Err(ImportError::Plan(format!(
                "nowhere does the robot fit with its clearance of {} m (radius {} m, margin {} m, and {} m for the \
                 map's cells): every passage of the plan at scale {} is narrower than {} m; import it at a larger \
                 --scale",
                super::write::num(radii[1]),
                cfg.robot.body.radius_m,
                cfg.robot.body.clearance_margin_m,
                cfg.reach_margin_m,
                cfg.scale,
                super::write::num(2.0 * radii[1])
            )));
        };
        // The farthest from the walls, the first in scan order among equals.
        let mut start_cell = 0;
        let mut best = f32::NEG_INFINITY;
        for (i, (&label, &dist)) in regions[1].label.iter().zip(&d).enumerate() {
            if label == largest && dist > best {
                (start_cell, best) = (i, dist);
            }
        }
        let c = raster.geometry.index_center(start_cell);
        let mut floor = Floor {
            width_m: plan.width_m,
            height_m: plan.height_m,
            raster,
            walls: wall_boxes,
            pieces: Vec::new(),
            floor_items: Vec::new(),
            radii,
            regions,
            start: [mm(c[0]), mm(c[1])],
            start_cell,
            reach: Vec::new(),
            pocket_cells: ((pocket_m2 / (res * res)).ceil() as usize).max(1),
            view_min_m: cfg.robot.camera.range_min_m,
        };
        floor.update_reach();
        Ok(floor)
    }

    fn regions_of(&self, raster: &FloorRaster) -> [Regions; 2] {
        self.radii.map(|r| Regions::of(&raster.geometry, &raster.free_at(r)))
    }

    fn update_reach(&mut self) {
        let label = &self.regions[1].label;
        let id = label[self.start_cell];
        self.reach = (0..label.len()).filter(|&i| id != 0 && label[i] == id).collect();
    }

    /// Whether `f` stands clear of everything placed (walls may be touched; furniture and floor
    /// objects keep `gap_m`), inside the environment, and away from the start.
    fn clear(&self, f: &Footprint, gap_m: f64) -> bool {
        let (lo, hi) = f.aabb();
        if lo[0] < 0.0 || lo[1] < 0.0 || hi[0] > self.width_m || hi[1] > self.height_m {
            return false;
        }
        if f.distance_to_point(self.start) < self.radii[1] + 0.3 {
            return false;
        }
        let near = |o: &&Footprint| {
            let (a, b) = o.aabb();
            a[0] <= hi[0] + gap_m && b[0] >= lo[0] - gap_m && a[1] <= hi[1] + gap_m && b[1] >= lo[1] - gap_m
        };
        self.walls.iter().filter(near).all(|o| f.penetration(o) <= 0.0)
            && self.pieces.iter().chain(&self.floor_items).filter(near).all(|o| f.penetration(o) <= -gap_m)
    }

    /// Puts `f` on the floor if it splits no region (at the body's radius or at the clearance)
    /// into pieces larger than a pocket; returns whether it did.
    fn try_stand(&mut self, f: &Footprint) -> bool {
        let mut raster = self.raster.clone();
        raster.mark(f);
        let after = self.regions_of(&raster);
        if self.regions.iter().zip(&after).any(|(before, after)| before.split_by(after, self.pocket_cells)) {
            return false;
        }
        if after[1].label[self.start_cell] == 0 {
            return false;
        }
        self.raster = raster;
        self.regions = after;
        self.update_reach();
        true
    }

    /// Whether the robot has a viewing position for an object with footprint `target`, standing
    /// on `support` or on the floor: a cell of the start's region between the camera's minimum
    /// range and `view_m` from its centre, with a straight line to it that crosses no obstacle
    /// cell but the object's and its support's.
    fn viewable(&self, target: &Footprint, support: Option<&Footprint>, view_m: f64) -> bool {
        let g = &self.raster.geometry;
        let mut own = self.raster.cells_of(target);
        if let Some(s) = support {
            own.extend(self.raster.cells_of(s));
        }
        own.sort_unstable();
        let blocked = |i: usize| self.raster.occupied[i] && own.binary_search(&i).is_err();
        let c = target.center;
        let reach_label = self.regions[1].label[self.start_cell];
        let n = (view_m / g.resolution_m).ceil() as i64 + 1;
        let (cc, cr) = g.world_to_cell_unchecked(c);
        for dr in -n..=n {
            for dc in -n..=n {
                let (col, row) = (cc + dc, cr + dr);
                if !g.contains(col, row) {
                    continue;
                }
                let i = g.index(col as usize, row as usize);
                if reach_label == 0 || self.regions[1].label[i] != reach_label {
                    continue;
                }
                let p = g.index_center(i);
                let d = (p[0] - c[0]).hypot(p[1] - c[1]);
                if d < self.view_min_m || d > view_m {
                    continue;
                }
                if vantage_grid::line_of_sight(g, p, c, blocked) {
                    return true;
                }
            }
        }
        false
    }

    /// The shortest path from the start to the cell of its region farthest from it by path,
    /// pulled straight: each leg stays on the region's cells, so it keeps the clearance.
    fn route(&self) -> Vec<[f64; 2]> {
        let g = &self.raster.geometry;
        let mut passable = vec![false; g.n_cells()];
        for &i in &self.reach {
            passable[i] = true;
        }
        let d = vantage_grid::dijkstra(g, &passable, &[self.start_cell], None);
        let mut far = self.start_cell;
        for (i, &di) in d.iter().enumerate() {
            if di.is_finite() && di > d[far] {
                far = i;
            }
        }
        let Some(path) = vantage_grid::astar(g, &passable, None, self.start_cell, far) else {
            return vec![self.start];
        };
        let point = |i: usize| {
            let c = g.index_center(i);
            [mm(c[0]), mm(c[1])]
        };
        let mut route = vec![self.start];
        let mut at = 0;
        while at + 1 < path.len() {
            let from = point(path[at]);
            let mut next = at + 1;
            for j in (at + 2..path.len()).rev() {
                if vantage_grid::line_of_sight(g, from, point(path[j]), |i| !passable[i]) {
                    next = j;
                    break;
                }
            }
            route.push(point(path[next]));
            at = next;
        }
        route
    }

    /// A centre in the start's region.
    fn draw_reachable(&self, rng: &mut ChaCha8Rng) -> Option<[f64; 2]> {
        if self.reach.is_empty() {
            return None;
        }
        let c = self.raster.geometry.index_center(self.reach[pick(rng, self.reach.len())]);
        Some([mm(c[0]), mm(c[1])])
    }

    /// How far a box with half extents `half` at `center` can move along `dir` (a unit axis)
    /// before its edge meets an obstacle cell, within `max_m`: the edge of the first occupied
    /// cell in its strip (negative when one already lies inside the box).
    fn room_along(&self, center: [f64; 2], half: [f64; 2], dir: [i64; 2], max_m: f64) -> Option<f64> {
        let g = &self.raster.geometry;
        let res = g.resolution_m;
        let axis = if dir[0] != 0 { 0 } else { 1 };
        let across = 1 - axis;
        let cells = |lo: f64, hi: f64| ((lo / res - 0.5).ceil() as i64, (hi / res - 0.5).floor() as i64);
        let (a0, a1) = cells(center[across] - half[across], center[across] + half[across]);
        let sign = (dir[0] + dir[1]) as f64;
        let edge = center[axis] + sign * half[axis];
        // From the centre outwards, so that an obstacle inside the box is found too.
        let (first, last) = if sign > 0.0 {
            cells(center[axis], edge + max_m)
        } else {
            let (lo, hi) = cells(edge - max_m, center[axis]);
            (hi, lo)
        };
        let step = if sign > 0.0 { 1 } else { -1 };
        let mut k = first;
        while (sign > 0.0 && k <= last) || (sign < 0.0 && k >= last) {
            for a in a0..=a1 {
                let (col, row) = if axis == 0 { (k, a) } else { (a, k) };
                if g.contains(col, row) && self.raster.occupied[g.index(col as usize, row as usize)] {
                    // The obstacle's edge: half a cell before the occupied cell's centre.
                    let wall = (k as f64 + 0.5) * res - sign * 0.5 * res;
                    return Some(sign * (wall - edge));
                }
            }
            k += step;
        }
        None
    }
}

/// Places the start, the furniture and the objects.
pub(crate) fn furnish(plan: &Plan, cfg: &ImportConfig) -> Result<Furnished, ImportError> {
    let walls = plan_walls(plan, cfg.wall_height_m);
    let fc = cfg.furnish.clone().unwrap_or(FurnishConfig {
        furniture_per_m2: 0.0,
        objects_per_m2: 0.0,
        ..FurnishConfig::default()
    });
    let mut floor = Floor::new(plan, &walls, cfg, fc.pocket_m2)?;
    let floor_area_m2 = floor_m2(&floor);
    let reach_m2 = reachable_floor_m2(&floor);
    let regions_at_clearance_m2 = regions_m2(&floor, 1);
    let regions_at_radius_m2 = regions_m2(&floor, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(fc.seed);
    let mut pieces: Vec<Piece> = Vec::new();
    let mut items: Vec<Item> = Vec::new();
    if cfg.furnish.is_some() {
        place_furniture(&mut floor, &fc, reach_m2, &mut rng, &mut pieces);
        place_objects(&mut floor, &fc, reach_m2, &mut rng, &pieces, &mut items);
    }
    // Later floor objects may hide earlier objects: every object must still have a viewing
    // position on the finished floor, else it goes.
    let mut floor = rebuild(plan, &walls, cfg, &fc, floor.start, &pieces, &items)?;
    loop {
        let before = items.len();
        let piece_boxes: Vec<Footprint> = pieces.iter().map(|p| boxed(p.center, p.size)).collect();
        items.retain(|o| {
            let support = o.on.map(|i| &piece_boxes[i]);
            floor.viewable(&boxed(o.center, [o.size[0], o.size[1]]), support, fc.view_distance_m)
        });
        if items.len() == before {
            break;
        }
        floor = rebuild(plan, &walls, cfg, &fc, floor.start, &pieces, &items)?;
    }
    let tall = |p: &Piece| p.height_m >= fc.tall_height_m[0];
    let stats = ImportStats {
        n_walls: walls.len(),
        floor_m2: floor_area_m2,
        regions_m2: regions_at_clearance_m2,
        regions_at_radius_m2,
        clearance_m: cfg.robot.clearance_m() + cfg.reach_margin_m,
        reachable_m2: reachable_floor_m2(&floor),
        n_furniture: pieces.len(),
        n_tall_furniture: pieces.iter().filter(|p| tall(p)).count(),
        n_objects: items.len(),
        n_objects_on_furniture: items.iter().filter(|o| o.on.is_some()).count(),
        n_objects_on_tall_furniture: items.iter().filter(|o| o.on.is_some_and(|i| tall(&pieces[i]))).count(),
    };
    let route = floor.route();
    Ok(Furnished { start: floor.start, route, furniture: pieces, objects: items, stats })
}

/// The floor with everything placed, from scratch.
fn rebuild(
    plan: &Plan,
    walls: &[Wall],
    cfg: &ImportConfig,
    fc: &FurnishConfig,
    start: [f64; 2],
    pieces: &[Piece],
    items: &[Item],
) -> Result<Floor, ImportError> {
    let mut floor = Floor::new(plan, walls, cfg, fc.pocket_m2)?;
    floor.pieces = pieces.iter().map(|p| boxed(p.center, p.size)).collect();
    floor.floor_items =
        items.iter().filter(|o| o.on.is_none()).map(|o| boxed(o.center, [o.size[0], o.size[1]])).collect();
    for f in floor.pieces.iter().chain(&floor.floor_items) {
        floor.raster.mark(f);
    }
    floor.regions = floor.regions_of(&floor.raster);
    // The start chosen on the bare plan stays.
    floor.start = start;
    if let Some(i) = floor.raster.geometry.world_to_index(start) {
        floor.start_cell = i;
    }
    floor.update_reach();
    Ok(floor)
}

/// The floor the robot's body covers from the centres `sites`: the free cells within its radius
/// of one, square metres.
fn swept_m2(floor: &Floor, sites: &[bool]) -> f64 {
    let g = &floor.raster.geometry;
    let d = vantage_grid::distance_transform(g, sites);
    let n = d.iter().zip(&floor.raster.occupied).filter(|(d, occ)| !**occ && !fits(**d, floor.radii[0])).count();
    n as f64 * g.resolution_m * g.resolution_m
}

/// The floor the body covers anywhere it fits: the building's floor without the slivers
/// between walls.
fn floor_m2(floor: &Floor) -> f64 {
    let sites: Vec<bool> = floor.regions[0].label.iter().map(|l| *l != 0).collect();
    swept_m2(floor, &sites)
}

/// The floor the body covers from the start's region at the clearance.
fn reachable_floor_m2(floor: &Floor) -> f64 {
    let mut sites = vec![false; floor.raster.geometry.n_cells()];
    for &i in &floor.reach {
        sites[i] = true;
    }
    swept_m2(floor, &sites)
}

/// The floor the body covers from each region at `radius_idx`'s radius with at least a pocket
/// of centres, largest first, square metres.
fn regions_m2(floor: &Floor, radius_idx: usize) -> Vec<f64> {
    let regions = &floor.regions[radius_idx];
    let big: Vec<u32> =
        (1..regions.size.len() as u32).filter(|&id| regions.size[id as usize] >= floor.pocket_cells).collect();
    let mut out: Vec<f64> = big
        .iter()
        .map(|&id| {
            let sites: Vec<bool> = regions.label.iter().map(|l| *l == id).collect();
            swept_m2(floor, &sites)
        })
        .collect();
    out.sort_unstable_by(|a, b| b.total_cmp(a));
    out
}

fn place_furniture(
    floor: &mut Floor,
    fc: &FurnishConfig,
    reach_m2: f64,
    rng: &mut ChaCha8Rng,
    pieces: &mut Vec<Piece>,
) {
    let target = (fc.furniture_per_m2 * reach_m2).round() as usize;
    let tall_kinds: Vec<FurnitureKind> = fc.kinds.iter().copied().filter(|k| shape(*k).can_be_tall).collect();
    let mut attempts = 0;
    while pieces.len() < target && attempts < 40 * target + 40 {
        attempts += 1;
        let tall = !tall_kinds.is_empty() && chance(rng, fc.tall_share);
        let kind = if tall { tall_kinds[pick(rng, tall_kinds.len())] } else { fc.kinds[pick(rng, fc.kinds.len())] };
        let s = shape(kind);
        let (length, depth) = (draw_cm(rng, s.length), draw_cm(rng, s.depth));
        let height_m = draw_cm(rng, if tall { fc.tall_height_m } else { s.height });
        let Some(center) = floor.draw_reachable(rng) else { return };
        let along_x = chance(rng, 0.5);
        let Some((center, size)) = against_wall(floor, center, [length, depth], along_x, fc) else { continue };
        let f = boxed(center, size);
        if !floor.clear(&f, fc.gap_m) || !floor.try_stand(&f) {
            continue;
        }
        floor.pieces.push(f);
        let n_kind = pieces.iter().filter(|p| p.kind == kind).count() + 1;
        pieces.push(Piece { id: format!("{}_{n_kind}", kind.name()), kind, center, size, height_m });
    }
}

/// Where a piece `length x depth` drawn at `center` stands: its back against the nearest wall
/// within `snap_m` (its long side along it), else where it was drawn, long side along x or y as
/// `along_x` says.
fn against_wall(
    floor: &Floor,
    center: [f64; 2],
    [length, depth]: [f64; 2],
    along_x: bool,
    fc: &FurnishConfig,
) -> Option<([f64; 2], [f64; 2])> {
    let mut best: Option<(f64, [f64; 2], [f64; 2])> = None;
    for (size, dirs) in [([length, depth], [[0, 1], [0, -1]]), ([depth, length], [[1, 0], [-1, 0]])] {
        let half = [0.5 * size[0], 0.5 * size[1]];
        for dir in dirs {
            let Some(room) = floor.room_along(center, half, dir, fc.snap_m) else { continue };
            // Negative room: something is inside the box already; it moves back out, a little.
            if room < -half[0].min(half[1]) || room > fc.snap_m {
                continue;
            }
            // 5 mm short of the wall: what the raster says and where the wall is may differ
            // by the rounding of the file's numbers.
            let shift = room - 0.005;
            let moved = [mm(center[0] + dir[0] as f64 * shift), mm(center[1] + dir[1] as f64 * shift)];
            if best.is_none_or(|(b, _, _)| room.abs() < b) {
                best = Some((room.abs(), moved, size));
            }
        }
    }
    match best {
        Some((_, c, size)) => Some((c, size)),
        None => Some((center, if along_x { [length, depth] } else { [depth, length] })),
    }
}

fn place_objects(
    floor: &mut Floor,
    fc: &FurnishConfig,
    reach_m2: f64,
    rng: &mut ChaCha8Rng,
    pieces: &[Piece],
    items: &mut Vec<Item>,
) {
    let target = (fc.objects_per_m2 * reach_m2).round() as usize;
    let classes: Vec<&'static ObjectClass> = fc.classes.iter().filter_map(|c| object_class(c)).collect();
    let on_top: Vec<&'static ObjectClass> = classes.iter().copied().filter(|c| c.on_furniture).collect();
    let on_floor: Vec<&'static ObjectClass> = classes.iter().copied().filter(|c| c.on_floor).collect();
    let tall: Vec<usize> = (0..pieces.len()).filter(|&i| pieces[i].height_m >= fc.tall_height_m[0]).collect();
    let low: Vec<usize> = (0..pieces.len()).filter(|&i| pieces[i].height_m < fc.tall_height_m[0]).collect();
    // How many of each: on the floor, on tall furniture, on low furniture; what cannot go on
    // furniture (there is none, or no class for it) goes on the floor, and the other way round.
    let mut n_floor = (fc.floor_share * target as f64).round() as usize;
    if on_top.is_empty() || pieces.is_empty() {
        n_floor = target;
    }
    if on_floor.is_empty() {
        n_floor = 0;
    }
    let n_top = target - n_floor;
    let n_tall = if tall.is_empty() {
        0
    } else if low.is_empty() {
        n_top
    } else {
        (fc.tall_object_share * n_top as f64).round() as usize
    };
    for (n, supports) in [(n_tall, &tall), (n_top - n_tall, &low)] {
        let goal = items.len() + n;
        let mut attempts = 0;
        while items.len() < goal && attempts < 40 * n + 40 && !supports.is_empty() && !on_top.is_empty() {
            attempts += 1;
            let pi = supports[pick(rng, supports.len())];
            if let Some(item) = on_piece(floor, fc, rng, pieces, pi, &on_top, items) {
                items.push(item);
            }
        }
    }
    let goal = items.len() + n_floor;
    let mut attempts = 0;
    while items.len() < goal && attempts < 40 * n_floor + 40 {
        attempts += 1;
        let class = on_floor[pick(rng, on_floor.len())];
        let Some(center) = floor.draw_reachable(rng) else { return };
        let size = if chance(rng, 0.5) { class.size_m } else { [class.size_m[1], class.size_m[0], class.size_m[2]] };
        let f = boxed(center, [size[0], size[1]]);
        if !floor.clear(&f, fc.gap_m) || !floor.viewable(&f, None, fc.view_distance_m) || !floor.try_stand(&f) {
            continue;
        }
        floor.floor_items.push(f);
        items.push(Item { class: class.name, center, size, on: None });
    }
}

/// An object of one of `classes` on top of piece `pi`, clear of the objects already there and
/// with a viewing position; `None` when the draw does not fit.
fn on_piece(
    floor: &Floor,
    fc: &FurnishConfig,
    rng: &mut ChaCha8Rng,
    pieces: &[Piece],
    pi: usize,
    classes: &[&'static ObjectClass],
    items: &[Item],
) -> Option<Item> {
    let piece = &pieces[pi];
    let class = classes[pick(rng, classes.len())];
    // Turned to fit when it must, at random when it may either way; 2 cm from the edges.
    let fits_as = |s: [f64; 3]| s[0] + 0.04 <= piece.size[0] && s[1] + 0.04 <= piece.size[1];
    let turned = [class.size_m[1], class.size_m[0], class.size_m[2]];
    let size = match (fits_as(class.size_m), fits_as(turned)) {
        (true, true) => {
            if chance(rng, 0.5) {
                class.size_m
            } else {
                turned
            }
        }
        (true, false) => class.size_m,
        (false, true) => turned,
        (false, false) => return None,
    };
    let mut offset = |k: usize| {
        let n = ((0.5 * (piece.size[k] - size[k]) - 0.02) * 1000.0).floor() as i64;
        (i64::from(rng.random_range(0..=(2 * n) as u32)) - n) as f64 / 1000.0
    };
    let center = [mm(piece.center[0] + offset(0)), mm(piece.center[1] + offset(1))];
    let f = boxed(center, [size[0], size[1]]);
    let crowded = items
        .iter()
        .filter(|o| o.on == Some(pi))
        .any(|o| f.penetration(&boxed(o.center, [o.size[0], o.size[1]])) > -0.02);
    if crowded || !floor.viewable(&f, Some(&boxed(piece.center, piece.size)), fc.view_distance_m) {
        return None;
    }
    Some(Item { class: class.name, center, size, on: Some(pi) })
}
