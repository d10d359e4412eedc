//! Verification viewpoints (paper 5.2): for low-confidence objects, the point of their
//! verification regions (disks of the class's verification distance) nearest the robot.
//!
//! A cell can verify an object when it is placeable (clear of obstacles by the robot radius
//! and the margin), reachable from the robot, between `verify_min_distance_m` (never below the
//! camera's minimum range) and the verification distance less `verify_inside_m` (never beyond
//! the camera's maximum range) from the object, and in line of sight of it. The line of sight
//! is cast from the object outwards to every cell on the square around the disk: it may start
//! inside occupied cells for at most `object_los_slack_m` (the table or shelf the object stands
//! on, which the camera looks over), and must then cross only free cells. Every cell of the
//! square lies on one of these digital lines, so no cell is missed. When the object's
//! seen-from bearing is known, only cells within 90° of it verify: the support's slack would
//! otherwise let the line pass through a wall behind a shelf, and put the viewpoint in the next
//! room.
//!
//! Objects are grouped greedily: the object whose nearest verifying cell is closest to the
//! robot opens a group, and each other object (nearest to it first) joins when the cells that
//! verify every member still include one. The viewpoint is the member-verifying cell with the
//! shortest path from the robot (path distance, not Euclidean: a point behind a wall is not
//! near). An object no cell can verify is reported as unverifiable.

use crate::heights::aim_tilts;
use crate::map::headings_towards;
use crate::{DistanceField, MAX_HEADINGS, MapView, ViewpointConfig, ViewpointError};
use vantage_geometry::point_distance;
use vantage_grid::trace_line;

/// An object that needs verification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowConfidenceObject {
    pub id: u32,
    /// Estimated position in the map frame.
    pub position: [f64; 2],
    /// The estimated height of its centre above the floor: the head aims at it.
    pub height_m: f64,
    /// The class's maximum verification distance (laptop 4 m, vase 3 m, ...).
    pub verify_distance_m: f64,
    /// The bearing from the object to a camera that saw it, when known: only cells on that side
    /// (within 90° of it) verify the object. The map is flat, so a line of sight that starts in
    /// the object's support may also pass through the wall it stands against; the side it was
    /// seen from is free of that wall.
    pub seen_from_rad: Option<f64>,
    /// A spot from which a verification failed: cells within [`AVOID_RADIUS_M`] of it do not
    /// verify the object, nor (with a bearing) cells more than [`RETRY_CONE_RAD`] off it.
    pub avoid: Option<[f64; 2]>,
}

/// See [`LowConfidenceObject::avoid`].
pub const AVOID_RADIUS_M: f64 = 1.5;
/// A retry (an object with [`LowConfidenceObject::avoid`]) is verified only from cells within
/// this angle of its seen-from bearing, the direction of its most confident sighting: the first
/// try failed from somewhere the flat map said was clear.
pub const RETRY_CONE_RAD: f64 = std::f64::consts::FRAC_PI_6;

/// A verification viewpoint and the objects it verifies.
#[derive(Debug, Clone, PartialEq)]
pub struct VerificationViewpoint {
    pub cell: usize,
    pub pos: [f64; 2],
    /// At most [`MAX_HEADINGS`] objects.
    pub object_ids: Vec<u32>,
    /// Headings that bring every object into the field of view (one when they fit together),
    /// and the head's tilt at each, aimed at the heights of its objects.
    pub headings_rad: Vec<f64>,
    pub tilts_down_rad: Vec<f64>,
    pub path_distance_m: f64,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct VerificationResult {
    pub viewpoints: Vec<VerificationViewpoint>,
    /// Objects that no reachable, placeable cell within their verification distance sees.
    pub unverifiable: Vec<u32>,
}

impl VerificationResult {
    /// No object needs verifying any more (every one has been verified or is unverifiable).
    pub fn is_empty(&self) -> bool {
        self.viewpoints.is_empty()
    }
}

/// The cells (ascending) from which `object` can be verified. Fails when the field was
/// computed on another grid.
pub fn verifying_cells(
    view: &MapView,
    field: &DistanceField,
    object: &LowConfidenceObject,
    cfg: &ViewpointConfig,
) -> Result<Vec<usize>, ViewpointError> {
    field.check(view)?;
    Ok(cells_verifying(view, field, object, cfg))
}

fn cells_verifying(
    view: &MapView,
    field: &DistanceField,
    object: &LowConfidenceObject,
    cfg: &ViewpointConfig,
) -> Vec<usize> {
    let g = &view.geometry;
    let res = g.resolution_m;
    let max_m = (object.verify_distance_m - cfg.verify_inside_m).min(cfg.camera_range_max_m);
    let min_m = cfg.verify_min_distance_m.max(cfg.camera_range_min_m);
    if !(max_m > 0.0 && max_m.is_finite() && object.position.iter().all(|v| v.is_finite())) || min_m > max_m {
        return Vec::new();
    }
    let (oc, or) = g.world_to_cell_unchecked(object.position);
    let rad = (max_m / res).ceil() as i64 + 1;
    let side = (2 * rad + 1) as usize;
    // Per cell of the box around the object: 0 not reached, 1 reached, 2 reached and verifying.
    let mut hit = vec![0u8; side * side];
    let (min2, max2) = ((min_m / res).powi(2), (max_m / res).powi(2));
    let slack2 = (cfg.object_los_slack_m / res).powi(2);
    // Distances from the object's true position, not its cell centre.
    let (fx, fy) = ((object.position[0] - g.origin[0]) / res - 0.5, (object.position[1] - g.origin[1]) / res - 0.5);
    let facing = object.seen_from_rad.filter(|b| b.is_finite()).map(|b| (b.cos(), b.sin()));
    let avoid = object.avoid;
    // A retry looks from near the direction of the most confident sighting.
    let min_cos = if avoid.is_some() { RETRY_CONE_RAD.cos() } else { 0.0 };
    let mut cast = |tc: i64, tr: i64| {
        let mut in_free = false;
        trace_line((oc, or), (tc, tr), |c, r| {
            let (dc, dr) = (c - oc, r - or);
            if dc * dc + dr * dr > (rad * rad) {
                return false;
            }
            if !g.contains(c, r) {
                return false;
            }
            let i = g.index(c as usize, r as usize);
            if !view.free[i] {
                // Blocked: allowed only before the line has entered free space, near the object.
                let d2 = (c as f64 - fx).powi(2) + (r as f64 - fy).powi(2);
                return !in_free && d2 <= slack2;
            }
            in_free = true;
            let k = (dr + rad) as usize * side + (dc + rad) as usize;
            if hit[k] == 0 {
                let (dx, dy) = (c as f64 - fx, r as f64 - fy);
                let d2 = dx * dx + dy * dy;
                let on_seen_side = facing.is_none_or(|(ux, uy)| dx * ux + dy * uy >= min_cos * d2.sqrt());
                let away = avoid.is_none_or(|a| point_distance(g.index_center(i), a) > AVOID_RADIUS_M);
                let ok = d2 >= min2 && d2 <= max2 && on_seen_side && away && view.placeable[i] && field.is_reachable(i);
                hit[k] = if ok { 2 } else { 1 };
            }
            true
        });
    };
    for k in -rad..=rad {
        cast(oc + k, or - rad);
        cast(oc + k, or + rad);
        cast(oc - rad, or + k);
        cast(oc + rad, or + k);
    }
    // Row by row through the box: ascending cell indices without a sort.
    let mut out = Vec::new();
    for dr in -rad..=rad {
        for dc in -rad..=rad {
            if hit[(dr + rad) as usize * side + (dc + rad) as usize] == 2 {
                out.push(g.index((oc + dc) as usize, (or + dr) as usize));
            }
        }
    }
    out
}

/// V_v for the given low-confidence objects (the caller passes those not verified yet).
/// Fails when the field was computed on another grid.
pub fn verification_viewpoints(
    view: &MapView,
    field: &DistanceField,
    objects: &[LowConfidenceObject],
    cfg: &ViewpointConfig,
) -> Result<VerificationResult, ViewpointError> {
    field.check(view)?;
    let g = &view.geometry;
    let cells: Vec<Vec<usize>> = objects.iter().map(|o| cells_verifying(view, field, o, cfg)).collect();
    let nearest =
        |cs: &[usize]| cs.iter().map(|&i| (field.dist_m[i], i)).min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut unverifiable = Vec::new();
    let mut order: Vec<(f32, usize)> = Vec::new();
    for (k, cs) in cells.iter().enumerate() {
        match nearest(cs) {
            Some((d, _)) => order.push((d, k)),
            None => unverifiable.push(objects[k].id),
        }
    }
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(objects[a.1].id.cmp(&objects[b.1].id)));
    let n_cells = g.n_cells();
    let sets: Vec<CellSet> = cells.iter().map(|cs| CellSet::from_cells(n_cells, cs)).collect();
    let mut grouped = vec![false; objects.len()];
    let mut viewpoints = Vec::new();
    let sector = cfg.sector_width_rad();
    for &(_, seed) in &order {
        if grouped[seed] {
            continue;
        }
        grouped[seed] = true;
        let mut members = vec![seed];
        let mut common = sets[seed].clone();
        let p = objects[seed].position;
        let mut others: Vec<(f64, usize)> = order
            .iter()
            .filter(|(_, k)| !grouped[*k])
            .map(|&(_, k)| ((objects[k].position[0] - p[0]).hypot(objects[k].position[1] - p[1]), k))
            .collect();
        others.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (_, k) in others {
            if members.len() >= MAX_HEADINGS {
                break;
            }
            let q = objects[k].position;
            let disks_meet = members.iter().all(|&m| {
                let o = &objects[m];
                (o.position[0] - q[0]).hypot(o.position[1] - q[1]) <= o.verify_distance_m + objects[k].verify_distance_m
            });
            if !disks_meet {
                continue;
            }
            let both = common.intersect(&sets[k]);
            if !both.is_empty() {
                common = both;
                members.push(k);
                grouped[k] = true;
            }
        }
        let common: Vec<usize> = common.cells().collect();
        let Some((d, cell)) = nearest(&common) else {
            continue;
        };
        let pos = g.index_center(cell);
        let mut object_ids: Vec<u32> = members.iter().map(|&m| objects[m].id).collect();
        object_ids.sort_unstable();
        let headings_rad = headings_towards(pos, members.iter().map(|&m| objects[m].position), sector);
        let aims: Vec<([f64; 2], f64)> = members.iter().map(|&m| (objects[m].position, objects[m].height_m)).collect();
        viewpoints.push(VerificationViewpoint {
            cell,
            pos,
            object_ids,
            tilts_down_rad: aim_tilts(pos, &headings_rad, &aims, sector, &cfg.camera),
            headings_rad,
            path_distance_m: f64::from(d),
        });
    }
    unverifiable.sort_unstable();
    Ok(VerificationResult { viewpoints, unverifiable })
}

/// A set of grid cells as a bit mask over the words `offset..offset + words.len()` of the
/// grid (the rest empty): intersections cost a few thousand word operations at most.
#[derive(Debug, Clone)]
struct CellSet {
    offset: usize,
    words: Vec<u64>,
}

impl CellSet {
    /// From ascending cell indices.
    fn from_cells(n_cells: usize, cells: &[usize]) -> CellSet {
        let (Some(&first), Some(&last)) = (cells.first(), cells.last()) else {
            return CellSet { offset: 0, words: Vec::new() };
        };
        let offset = first / 64;
        let mut words = vec![0u64; last / 64 + 1 - offset];
        for &c in cells.iter().filter(|&&c| c < n_cells) {
            words[c / 64 - offset] |= 1 << (c % 64);
        }
        CellSet { offset, words }
    }

    fn is_empty(&self) -> bool {
        self.words.iter().all(|w| *w == 0)
    }

    fn intersect(&self, other: &CellSet) -> CellSet {
        let lo = self.offset.max(other.offset);
        let hi = (self.offset + self.words.len()).min(other.offset + other.words.len());
        if lo >= hi {
            return CellSet { offset: 0, words: Vec::new() };
        }
        let words = (lo..hi).map(|w| self.words[w - self.offset] & other.words[w - other.offset]).collect();
        CellSet { offset: lo, words }
    }

    /// The cells, ascending.
    fn cells(&self) -> impl Iterator<Item = usize> + '_ {
        self.words.iter().enumerate().flat_map(move |(k, &w)| {
            let base = (self.offset + k) * 64;
            let mut bits = w;
            std::iter::from_fn(move || {
                (bits != 0).then(|| {
                    let b = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    base + b
                })
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_grid::occupancy::{FREE, OCCUPIED};
    use vantage_grid::{Grid, GridGeometry};

    /// Sets the cells whose centres `inside` holds to `value`.
    fn paint(grid: &mut Grid<i8>, value: i8, inside: impl Fn([f64; 2]) -> bool) {
        for i in 0..grid.geometry.n_cells() {
            if inside(grid.geometry.index_center(i)) {
                grid.cells[i] = value;
            }
        }
    }

    /// A 10 x 6 m room; a table (occupied) at x 6.0-6.8, y 2.6-3.4.
    fn room() -> Grid<i8> {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 200, 120);
        let mut grid = Grid::new(g, FREE);
        for i in 0..g.n_cells() {
            let (c, r) = g.cell(i);
            let p = g.index_center(i);
            let wall = c == 0 || r == 0 || c == 199 || r == 119;
            let table = (6.0..6.8).contains(&p[0]) && (2.6..3.4).contains(&p[1]);
            if wall || table {
                grid.cells[i] = OCCUPIED;
            }
        }
        grid
    }

    fn intersect_sorted(a: &[usize], b: &[usize]) -> Vec<usize> {
        let (mut i, mut j) = (0, 0);
        let mut out = Vec::new();
        while i < a.len() && j < b.len() {
            match a[i].cmp(&b[j]) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    out.push(a[i]);
                    i += 1;
                    j += 1;
                }
            }
        }
        out
    }

    fn obj(id: u32, x: f64, y: f64, d: f64) -> LowConfidenceObject {
        LowConfidenceObject {
            id,
            position: [x, y],
            height_m: 0.4,
            verify_distance_m: d,
            seen_from_rad: None,
            avoid: None,
        }
    }

    #[test]
    fn the_viewpoint_for_overlapping_disks_is_inside_every_disk_and_nearest_the_robot() {
        let cfg = ViewpointConfig::default();
        let view = MapView::new(&room(), &cfg).expect("view");
        let g = view.geometry;
        let robot = [1.0, 1.0];
        let field = view.distance_field(robot);
        // A laptop on the table and a vase on the floor 2 m away: disks of 4 m and 3 m overlap.
        let objects = [obj(7, 6.4, 3.0, 4.0), obj(9, 8.4, 3.0, 3.0)];
        let result = verification_viewpoints(&view, &field, &objects, &cfg).expect("same grid");
        assert!(result.unverifiable.is_empty());
        assert_eq!(result.viewpoints.len(), 1, "{:?}", result.viewpoints);
        let v = &result.viewpoints[0];
        assert_eq!(v.object_ids, vec![7, 9]);
        for o in &objects {
            let d = (v.pos[0] - o.position[0]).hypot(v.pos[1] - o.position[1]);
            assert!(d <= o.verify_distance_m + 1e-9 && d >= cfg.verify_min_distance_m - 1e-9, "{d}");
        }
        // Nearest: no cell verifying both objects has a shorter path from the robot.
        let a = verifying_cells(&view, &field, &objects[0], &cfg).expect("same grid");
        let b = verifying_cells(&view, &field, &objects[1], &cfg).expect("same grid");
        for i in intersect_sorted(&a, &b) {
            assert!(field.dist_m[i] >= field.dist_m[v.cell], "{:?} is nearer", g.index_center(i));
        }
        assert!(view.placeable[v.cell]);
        // Both objects are within one field of view: a single heading.
        assert_eq!(v.headings_rad.len(), 1);
        // Alone, the laptop's viewpoint is nearer the robot than the common one.
        let alone = verification_viewpoints(&view, &field, &objects[..1], &cfg).expect("same grid");
        assert!(alone.viewpoints[0].path_distance_m < v.path_distance_m);
    }

    #[test]
    fn disjoint_disks_give_one_viewpoint_each_and_an_object_behind_walls_is_unverifiable() {
        let cfg = ViewpointConfig::default();
        let mut grid = room();
        // A closed box around (8.5, 5.0): walls on all sides, no free cell inside sees it.
        paint(&mut grid, OCCUPIED, |p| (7.9..9.1).contains(&p[0]) && (4.4..5.6).contains(&p[1]));
        paint(&mut grid, FREE, |p| (8.0..9.0).contains(&p[0]) && (4.5..5.5).contains(&p[1]));
        let view = MapView::new(&grid, &cfg).expect("view");
        let field = view.distance_field([1.0, 1.0]);
        let objects = [obj(1, 1.5, 4.5, 1.5), obj(2, 8.0, 1.0, 1.5), obj(3, 8.5, 5.0, 3.0), obj(4, 30.0, 30.0, 3.0)];
        let result = verification_viewpoints(&view, &field, &objects, &cfg).expect("same grid");
        assert_eq!(result.unverifiable, vec![3, 4]);
        assert_eq!(result.viewpoints.len(), 2);
        assert_eq!(result.viewpoints[0].object_ids, vec![1], "the nearer one first");
        assert_eq!(result.viewpoints[1].object_ids, vec![2]);
    }

    #[test]
    fn a_verifying_cell_sees_the_object_over_its_table_but_not_through_a_wall() {
        let cfg = ViewpointConfig::default();
        let mut grid = room();
        let g = grid.geometry;
        // A wall at x = 3 from y = 0 to y = 5.
        for r in 0..100 {
            grid.cells[g.index(60, r)] = OCCUPIED;
        }
        let view = MapView::new(&grid, &cfg).expect("view");
        let field = view.distance_field([1.0, 1.0]);
        let laptop = obj(1, 6.4, 3.0, 4.0);
        let cells = verifying_cells(&view, &field, &laptop, &cfg).expect("same grid");
        assert!(cells.contains(&g.world_to_index([5.0, 3.0]).expect("inside")), "over the table's edge");
        assert!(!cells.iter().any(|&i| g.index_center(i)[0] < 3.0), "nothing behind the wall");
        // An object in the middle of a deep solid block is not seen from outside the slack.
        let mut grid = room();
        paint(&mut grid, OCCUPIED, |p| (4.0..8.0).contains(&p[0]) && (1.0..5.0).contains(&p[1]));
        let view = MapView::new(&grid, &cfg).expect("view");
        let field = view.distance_field([1.0, 1.0]);
        assert!(verifying_cells(&view, &field, &obj(1, 6.0, 3.0, 4.0), &cfg).expect("same grid").is_empty());
    }

    #[test]
    fn a_vase_on_a_shelf_against_a_wall_is_verified_from_the_side_it_was_seen_from() {
        let cfg = ViewpointConfig::default();
        let mut grid = room();
        let g = grid.geometry;
        // A wall at x = 5 across the room but for a door at its top; a 0.4 m deep shelf against
        // its west face, the vase on it 0.2 m from the wall.
        paint(&mut grid, OCCUPIED, |p| {
            let wall = (5.0..5.1).contains(&p[0]) && p[1] < 5.0;
            let shelf = (4.6..5.0).contains(&p[0]) && (2.0..3.0).contains(&p[1]);
            wall || shelf
        });
        let view = MapView::new(&grid, &cfg).expect("view");
        let field = view.distance_field([1.0, 1.0]);
        let mut vase = obj(1, 4.8, 2.5, 3.0);
        let east = |cells: &[usize]| cells.iter().filter(|&&i| g.index_center(i)[0] > 5.1).count();
        // Without the bearing, the slack reaches through the shelf and the wall.
        let cells = verifying_cells(&view, &field, &vase, &cfg).expect("same grid");
        assert!(east(&cells) > 0, "the line of sight passes through the wall");
        // Seen from the west: only western cells verify.
        vase.seen_from_rad = Some(std::f64::consts::PI);
        let cells = verifying_cells(&view, &field, &vase, &cfg).expect("same grid");
        assert_eq!(east(&cells), 0);
        assert!(cells.contains(&g.world_to_index([3.0, 2.5]).expect("inside")));
        // A verification from (3.3, 3.6) failed: the next try keeps 1.5 m from there, within 30°
        // of the direction the vase was seen from.
        vase.avoid = Some([3.3, 3.6]);
        let retry = verifying_cells(&view, &field, &vase, &cfg).expect("same grid");
        assert!(!retry.is_empty() && retry.len() < cells.len());
        assert!(retry.iter().all(|&i| point_distance(g.index_center(i), [3.3, 3.6]) > AVOID_RADIUS_M));
        assert!(retry.iter().all(|&i| {
            let p = g.index_center(i);
            (p[1] - 2.5).atan2(p[0] - 4.8).abs() >= std::f64::consts::PI - RETRY_CONE_RAD - 0.05
        }));
    }

    #[test]
    fn cell_sets_intersect_like_sorted_lists() {
        let a: Vec<usize> = (0..5000).filter(|i| i % 3 == 0).collect();
        let b: Vec<usize> = (700..9000).filter(|i| i % 5 == 0).collect();
        let sa = CellSet::from_cells(10_000, &a);
        let sb = CellSet::from_cells(10_000, &b);
        assert_eq!(sa.cells().collect::<Vec<_>>(), a);
        assert_eq!(sa.intersect(&sb).cells().collect::<Vec<_>>(), intersect_sorted(&a, &b));
        let far = CellSet::from_cells(10_000, &[9_999]);
        assert!(sa.intersect(&far).is_empty() && CellSet::from_cells(10, &[]).is_empty());
    }

    #[test]
    fn unreachable_cells_do_not_verify() {
        let cfg = ViewpointConfig::default();
        let mut grid = room();
        let g = grid.geometry;
        // Split the room at x = 5 with a full wall: the robot is on the left.
        for r in 0..120 {
            grid.cells[g.index(100, r)] = OCCUPIED;
        }
        let view = MapView::new(&grid, &cfg).expect("view");
        let field = view.distance_field([1.0, 1.0]);
        let result = verification_viewpoints(&view, &field, &[obj(5, 8.0, 1.0, 2.0)], &cfg).expect("same grid");
        assert_eq!(result.unverifiable, vec![5]);
        assert!(result.viewpoints.is_empty());
    }
}
