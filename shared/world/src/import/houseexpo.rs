//! HouseExpo plans: the boundary polygon of the free space becomes walls just outside it.

use serde::Deserialize;

use super::{ImportConfig, ImportError, Plan, PlanWall};
use crate::Footprint;
use crate::footprint::point_segment_distance;

/// How a HouseExpo polygon becomes walls.
#[derive(Debug, Clone, PartialEq)]
pub struct HouseExpoConfig {
    /// The thickness of each wall, metres; thinner where the plan leaves less room outside an
    /// edge (a slit narrower than two walls).
    pub wall_thickness_m: f64,
    /// Vertices nearer than this to the simplified outline are dropped (Douglas-Peucker, in the
    /// plan's metres): the plans' outlines step by 1 cm along straight walls.
    pub simplify_m: f64,
    /// Room left between the outermost wall and the edges of the environment, metres.
    pub margin_m: f64,
}

impl Default for HouseExpoConfig {
    fn default() -> Self {
        HouseExpoConfig { wall_thickness_m: 0.1, simplify_m: 0.02, margin_m: 0.1 }
    }
}

impl HouseExpoConfig {
    pub fn validate(&self) -> Result<(), ImportError> {
        let bad = |key: &str, v: f64| Err(ImportError::Config(format!("houseexpo.{key}: must be positive, got {v}")));
        if !(self.wall_thickness_m.is_finite() && self.wall_thickness_m > 0.0) {
            return bad("wall_thickness_m", self.wall_thickness_m);
        }
        if !(self.simplify_m.is_finite() && self.simplify_m >= 0.0) {
            return Err(ImportError::Config(format!(
                "houseexpo.simplify_m: must be zero or positive, got {}",
                self.simplify_m
            )));
        }
        if !(self.margin_m.is_finite() && self.margin_m > 0.0) {
            return bad("margin_m", self.margin_m);
        }
        Ok(())
    }
}

#[derive(Deserialize)]
struct RawHouse {
    verts: Vec<Vec<f64>>,
    #[serde(default)]
    id: Option<String>,
    #[serde(default)]
    room_num: Option<u64>,
}

/// The plan of a HouseExpo JSON text (`file` names it in errors and in the file's header).
pub fn houseexpo_plan(text: &str, file: &str, cfg: &ImportConfig) -> Result<Plan, ImportError> {
    cfg.validate()?;
    let input = |message: String| ImportError::Input { file: file.to_string(), message };
    let raw: RawHouse = serde_json::from_str(text).map_err(|e| {
        let message = e.to_string();
        let message = message.rfind(" at line ").map_or(message.as_str(), |i| &message[..i]).to_string();
        ImportError::Input { file: format!("{file}:{}:{}", e.line(), e.column()), message }
    })?;
    let mut outline: Vec<[f64; 2]> = Vec::with_capacity(raw.verts.len());
    for (i, v) in raw.verts.iter().enumerate() {
        let p = match v.as_slice() {
            [x, y] if x.is_finite() && y.is_finite() => [*x, *y],
            _ => return Err(input(format!("verts[{i}]: expected [x, y], two finite numbers, got {v:?}"))),
        };
        // A repeated vertex (or the first one repeated at the end) adds no edge.
        if outline.last() != Some(&p) {
            outline.push(p);
        }
    }
    if outline.len() > 1 && outline.first() == outline.last() {
        outline.pop();
    }
    if outline.len() < 3 {
        return Err(input(format!("verts: a boundary needs at least 3 distinct vertices, got {}", outline.len())));
    }
    if let Some((i, j)) = first_crossing(&outline) {
        return Err(input(format!(
            "verts: the boundary crosses itself: the edge from verts[{i}] meets the edge from verts[{j}]"
        )));
    }
    let n_verts = outline.len();
    let he = &cfg.houseexpo;
    let mut poly = simplify_closed(&outline, he.simplify_m);
    if first_crossing(&poly).is_some() || poly.len() < 3 {
        return Err(input(format!(
            "verts: simplified at {} m the boundary crosses itself; import with a smaller simplification",
            he.simplify_m
        )));
    }
    if signed_area(&poly) < 0.0 {
        poly.reverse();
    }
    for p in &mut poly {
        *p = [p[0] * cfg.scale, p[1] * cfg.scale];
    }
    let segments = walls_outside(&poly, he.wall_thickness_m).map_err(input)?;

    // Shift so that every wall lies `margin_m` inside the environment, on a 1 cm grid.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &(a, b, t) in &segments {
        let (l, h) = segment_box(a, b, t).aabb();
        for k in 0..2 {
            lo[k] = lo[k].min(l[k]);
            hi[k] = hi[k].max(h[k]);
        }
    }
    let offset = [((he.margin_m - lo[0]) * 100.0).ceil() / 100.0, ((he.margin_m - lo[1]) * 100.0).ceil() / 100.0];
    let width_m = ((hi[0] + offset[0] + he.margin_m) * 100.0).ceil() / 100.0;
    let height_m = ((hi[1] + offset[1] + he.margin_m) * 100.0).ceil() / 100.0;
    let shift = |p: [f64; 2]| [p[0] + offset[0], p[1] + offset[1]];
    let walls = segments
        .iter()
        .map(|&(a, b, thickness_m)| PlanWall::Segment { a: shift(a), b: shift(b), thickness_m })
        .collect();
    let about = match (&raw.id, raw.room_num) {
        (Some(id), Some(n)) => format!(" (id {id}, {n} rooms)"),
        (Some(id), None) => format!(" (id {id})"),
        _ => String::new(),
    };
    Ok(Plan {
        source: vec![
            format!(
                "{file}, a HouseExpo plan{about}: a boundary of {n_verts} vertices, {} after simplifying at {} m.",
                poly.len(),
                he.simplify_m
            ),
            format!(
                "Each edge is a wall up to {} m thick just outside the free space; the plan's point (x, y) is at \
                 ({} x + {}, {} y + {}).",
                he.wall_thickness_m, cfg.scale, offset[0], cfg.scale, offset[1]
            ),
        ],
        width_m,
        height_m,
        walls,
        interior: Some(poly.iter().map(|&p| shift(p)).collect()),
    })
}

/// Twice the signed area: positive when the polygon runs counter-clockwise.
fn signed_area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    (0..n).map(|i| cross(poly[i], poly[(i + 1) % n])).sum()
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// The first pair of edges (by their first vertex) that meet although they are not neighbours.
fn first_crossing(poly: &[[f64; 2]]) -> Option<(usize, usize)> {
    let n = poly.len();
    for i in 0..n {
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            if segments_meet(poly[i], poly[(i + 1) % n], poly[j], poly[(j + 1) % n]) {
                return Some((i, j));
            }
        }
    }
    None
}

fn segments_meet(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let side = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| cross(sub(q, p), sub(r, p));
    let (d1, d2) = (side(a, b, c), side(a, b, d));
    let (d3, d4) = (side(c, d, a), side(c, d, b));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    // Touching or collinear overlap.
    point_segment_distance(c, a, b) == 0.0
        || point_segment_distance(d, a, b) == 0.0
        || point_segment_distance(a, c, d) == 0.0
        || point_segment_distance(b, c, d) == 0.0
}

/// Douglas-Peucker on a closed polygon: split at the lowest-leftmost vertex and the vertex
/// farthest from it, simplify both chains.
fn simplify_closed(poly: &[[f64; 2]], tolerance: f64) -> Vec<[f64; 2]> {
    let n = poly.len();
    if tolerance <= 0.0 || n <= 3 {
        return poly.to_vec();
    }
    let first = (0..n).min_by(|&i, &j| poly[i][1].total_cmp(&poly[j][1]).then(poly[i][0].total_cmp(&poly[j][0])));
    let first = first.unwrap_or(0);
    let ring: Vec<[f64; 2]> = (0..=n).map(|k| poly[(first + k) % n]).collect();
    let far = (1..n)
        .max_by(|&i, &j| {
            let (di, dj) = (sub(ring[i], ring[0]), sub(ring[j], ring[0]));
            dot(di, di).total_cmp(&dot(dj, dj)).then(j.cmp(&i))
        })
        .unwrap_or(n / 2);
    let mut keep = vec![false; n + 1];
    keep[0] = true;
    keep[far] = true;
    keep[n] = true;
    let mut stack = vec![(0, far), (far, n)];
    while let Some((s, e)) = stack.pop() {
        let (mut best, mut best_d) = (0, 0.0);
        for k in s + 1..e {
            let d = point_segment_distance(ring[k], ring[s], ring[e]);
            if d > best_d {
                (best, best_d) = (k, d);
            }
        }
        if best_d > tolerance {
            keep[best] = true;
            stack.push((s, best));
            stack.push((best, e));
        }
    }
    (0..n).filter(|&k| keep[k]).map(|k| ring[k]).collect()
}

/// A straight wall: from `a` to `b`, `thickness` thick.
type Segment = ([f64; 2], [f64; 2], f64);

/// The box of a wall segment from `a` to `b`, `t` thick (half-thickness caps at both ends).
fn segment_box(a: [f64; 2], b: [f64; 2], t: f64) -> Footprint {
    let d = sub(b, a);
    Footprint {
        center: [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])],
        half_extents: [0.5 * d[0].hypot(d[1]) + 0.5 * t, 0.5 * t],
        yaw_rad: d[1].atan2(d[0]),
    }
}

/// One wall per edge of the counter-clockwise polygon `poly`: a box on the edge's outer side,
/// `max_thickness_m` thick or less, as `(a, b, thickness)` segments.
///
/// Where the outline turns left (a convex corner of the free space) the box runs on by half its
/// thickness, so that neighbouring walls close the corner; where it turns right it stops at the
/// corner, or before it where the wall between the two edges is narrower than a right angle, so
/// that no box reaches into the free space. A box that would still meet another edge of the
/// outline (a slit narrower than the thickness) is made thinner.
fn walls_outside(poly: &[[f64; 2]], max_thickness_m: f64) -> Result<Vec<Segment>, String> {
    let n = poly.len();
    let dir = |i: usize| {
        let d = sub(poly[(i + 1) % n], poly[i]);
        let len = d[0].hypot(d[1]);
        ([d[0] / len, d[1] / len], len)
    };
    // At vertex i (between edge i - 1 and edge i): convex, or how far past the corner a wall
    // must stop per metre of thickness.
    let corner = |i: usize| -> (bool, f64) {
        let (u_in, _) = dir((i + n - 1) % n);
        let (u_out, _) = dir(i);
        let turn = cross(u_in, u_out);
        if turn >= 0.0 {
            return (true, 0.0);
        }
        let cos_wedge = -dot(u_in, u_out);
        (false, if cos_wedge > 0.0 { cos_wedge / -turn } else { 0.0 })
    };
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let (u, len) = dir(i);
        let normal = [u[1], -u[0]];
        let (p, (start_convex, start_pull), (end_convex, end_pull)) = (poly[i], corner(i), corner((i + 1) % n));
        let mut t = max_thickness_m;
        let mut placed = None;
        for _ in 0..12 {
            let s0 = if start_convex { -0.5 * t } else { start_pull * t };
            let s1 = if end_convex { len + 0.5 * t } else { len - end_pull * t };
            if s1 - s0 - t > 1e-6 {
                let at = |s: f64| [p[0] + u[0] * s + normal[0] * 0.5 * t, p[1] + u[1] * s + normal[1] * 0.5 * t];
                let (a, b) = (at(s0 + 0.5 * t), at(s1 - 0.5 * t));
                let mut inner = segment_box(a, b, t);
                inner.half_extents = [inner.half_extents[0] - 1e-6, inner.half_extents[1] - 1e-6];
                let meets =
                    (0..n).filter(|&j| j != i).any(|j| inner.distance_to_segment(poly[j], poly[(j + 1) % n]) == 0.0);
                if !meets {
                    placed = Some((a, b, t));
                    break;
                }
            }
            t *= 0.5;
        }
        let wall = placed.ok_or_else(|| {
            format!(
                "verts: no wall fits outside the edge from ({}, {}) to ({}, {}) without reaching into the free space",
                poly[i][0],
                poly[i][1],
                poly[(i + 1) % n][0],
                poly[(i + 1) % n][1]
            )
        })?;
        out.push(wall);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simplifying_drops_the_one_centimetre_steps_of_a_straight_wall() {
        // A 4 m x 2 m room whose south wall steps up by 1 cm halfway.
        let poly = [[0.0, 0.0], [2.0, 0.0], [2.0, 0.01], [4.0, 0.01], [4.0, 2.0], [0.0, 2.0]];
        let simple = simplify_closed(&poly, 0.02);
        assert_eq!(simple, [[0.0, 0.0], [4.0, 0.01], [4.0, 2.0], [0.0, 2.0]]);
        assert_eq!(simplify_closed(&poly, 0.0).len(), 6);
    }

    #[test]
    fn walls_of_a_room_with_a_slit_stay_outside_it() {
        // A 4 m x 3 m room (counter-clockwise) with a 0.06 m slit from the south wall, 1.5 m deep.
        let poly = [[0.0, 0.0], [1.97, 0.0], [1.97, 1.5], [2.03, 1.5], [2.03, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]];
        let walls = walls_outside(&poly, 0.1).unwrap();
        assert_eq!(walls.len(), poly.len());
        // The slit's sides are thinned to fit it.
        assert!(walls[1].2 <= 0.06 && walls[3].2 <= 0.06, "{walls:?}");
        assert_eq!(walls[0].2, 0.1);
        // No wall box holds a point of the free space: sample the room.
        for ix in 1..400 {
            for iy in 1..300 {
                let p = [ix as f64 * 0.01, iy as f64 * 0.01];
                let in_slit = (1.97..=2.03).contains(&p[0]) && p[1] <= 1.5;
                if in_slit {
                    continue;
                }
                for &(a, b, t) in &walls {
                    let mut f = segment_box(a, b, t);
                    f.half_extents = [f.half_extents[0] - 1e-9, f.half_extents[1] - 1e-9];
                    assert!(!f.contains(p), "{p:?} is inside the wall {a:?}-{b:?}");
                }
            }
        }
        // The corners of the room are closed: a point just outside each corner is in a wall.
        for c in [[-0.05, -0.05], [4.05, -0.05], [4.05, 3.05], [-0.05, 3.05]] {
            assert!(walls.iter().any(|&(a, b, t)| segment_box(a, b, t).contains(c)), "{c:?}");
        }
    }

    #[test]
    fn a_crossing_boundary_is_an_error_naming_the_edges() {
        let cfg = ImportConfig::default();
        let text = r#"{"verts": [[0, 0], [2, 0], [0, 2], [2, 2]]}"#;
        let e = houseexpo_plan(text, "bow.json", &cfg).unwrap_err().to_string();
        assert!(e.starts_with("bow.json: verts: the boundary crosses itself"), "{e}");
    }

    #[test]
    fn malformed_json_names_the_file_line_and_column() {
        let cfg = ImportConfig::default();
        let e = houseexpo_plan("{\"verts\": [[0, 0],\n [1, x]]}", "bad.json", &cfg).unwrap_err().to_string();
        assert!(e.starts_with("bad.json:2:"), "{e}");
        let e = houseexpo_plan("{\"bbox\": {}}", "novert.json", &cfg).unwrap_err().to_string();
        assert!(e.contains("novert.json") && e.contains("missing field `verts`"), "{e}");
        let e = houseexpo_plan("{\"verts\": [[0, 0], [1], [1, 1]]}", "short.json", &cfg).unwrap_err().to_string();
        assert_eq!(e, "short.json: verts[1]: expected [x, y], two finite numbers, got [1.0]");
    }
}
