//! The environment file format: parsing with spans and validation.
//!
//! An environment is a TOML file. Lengths are in metres and angles in degrees, counter-clockwise
//! from +x. The map frame has x east and y north with its origin at the lower-left corner, and
//! everything must lie inside `[0, width_m] x [0, height_m]`. Integers are accepted wherever a
//! number is expected. Unknown keys are errors.
//!
//! Top-level keys (TOML requires them before the first table):
//! - `name`: a string.
//! - `width_m`, `height_m`: the extent of the map, positive and at most [`MAX_EXTENT_M`] (250 m:
//!   the evaluator rasterises the floor at 5 cm, 5000 x 5000 cells at most).
//! - `route` (optional): `[[x, y], ...]`, the default waypoint route of the `driver` process. Every
//!   waypoint must leave room for the robot (radius 0.25 m), and so must the straight leg from
//!   each waypoint to the next.
//!
//! Tables:
//! - `[robot_start]`: `x`, `y`, optional `yaw_deg` (default 0). The robot must fit there.
//! - `[[walls]]`: `points = [[x, y], ...]`, a polyline of at least two points; optional
//!   `thickness_m` (default 0.1) and `height_m` (default 2.5). Each segment is a box as long as
//!   the segment plus the thickness (half-thickness caps at both ends), so corners close.
//!   Instead of `points`, a wall may be an axis-aligned box, `rect = [[x_min, y_min], [x_max,
//!   y_max]]` (without `thickness_m`): what the importers write for the rectangles of a raster
//!   plan.
//! - `[[furniture]]`: `kind` (`table`, `shelf`, `cabinet`, `sofa`, `bed` or `desk`), `center = [x,
//!   y]`, `size = [sx, sy]` along the piece's own axes, `height_m`, optional `yaw_deg` (default 0)
//!   and optional `id`, a unique name objects use to stand on it. A piece is a solid box from the
//!   floor to `height_m`; it must not overlap another piece or a wall.
//! - `[[objects]]`: `class`, one of the 80 COCO class names in their exact spelling (`"potted
//!   plant"`, `"tv"`, `"dining table"`); `center = [x, y]`; `size = [sx, sy, sz]`; optional
//!   `yaw_deg` (default 0); optional `on = "<furniture id>"`. An object `on` a piece stands on its
//!   top (its base is at the piece's height) and its footprint must fit within the piece's.
//!   Without `on` it stands on the floor and must not overlap walls, furniture or other floor
//!   objects.
//!
//! Overlaps are oriented-box overlaps with a tolerance of 1 cm, so pieces may touch walls and
//! each other. Every mistake is reported as `FILE:LINE:COLUMN: message`, pointing at the
//! offending value.
//!
//! A small complete example (a 6 m x 4 m room with a desk and a shelf):
//!
//! ```toml
//! name = "example"
//! width_m = 6.0
//! height_m = 4.0
//! route = [[1.0, 1.0], [5.0, 1.0], [5.0, 2.0]]
//!
//! [robot_start]
//! x = 1.0
//! y = 1.0
//! yaw_deg = 0.0
//!
//! [[walls]]
//! points = [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]]
//! thickness_m = 0.2
//!
//! [[furniture]]
//! id = "desk"
//! kind = "desk"
//! center = [3.0, 3.45]
//! size = [1.4, 0.7]
//! height_m = 0.75
//!
//! [[furniture]]
//! id = "shelf"
//! kind = "shelf"
//! center = [5.7, 2.5]
//! size = [0.4, 1.2]
//! height_m = 1.0
//!
//! [[objects]]
//! class = "laptop"
//! on = "desk"
//! center = [3.0, 3.4]
//! size = [0.35, 0.25, 0.25]
//! yaw_deg = -90
//!
//! [[objects]]
//! class = "vase"
//! on = "shelf"
//! center = [5.7, 2.3]
//! size = [0.15, 0.15, 0.3]
//!
//! [[objects]]
//! class = "potted plant"
//! center = [0.5, 3.5]
//! size = [0.4, 0.4, 0.6]
//! ```

use std::ops::Range;

use serde::Deserialize;
use toml::Spanned;
use vantage_geometry::{Pose2, normalize_angle};

use crate::{
    DEFAULT_WALL_HEIGHT_M, EnvError, Environment, Footprint, Furniture, FurnitureKind, Object, ROBOT_RADIUS_M, Wall,
    coco,
};

/// The default wall thickness.
pub const DEFAULT_WALL_THICKNESS_M: f64 = 0.1;

/// The largest `width_m` and `height_m`: rasters of the floor are sized by them, so an extent
/// is bounded before anything is (250 m is 5000 cells at the evaluator's 5 cm).
pub const MAX_EXTENT_M: f64 = 250.0;

/// How deep two boxes may overlap before it is an error.
const OVERLAP_TOLERANCE_M: f64 = 0.01;

/// How far an object may stick out over the edge of the piece it stands on.
const FIT_TOLERANCE_M: f64 = 0.001;

/// Slack for the bounds and robot-clearance checks (rounding only).
const EPS: f64 = 1e-9;

type S<T> = Spanned<T>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEnv {
    name: S<String>,
    width_m: S<f64>,
    height_m: S<f64>,
    route: Option<S<Vec<S<Vec<f64>>>>>,
    robot_start: S<RawStart>,
    #[serde(default)]
    walls: Vec<S<RawWall>>,
    #[serde(default)]
    furniture: Vec<S<RawFurniture>>,
    #[serde(default)]
    objects: Vec<S<RawObject>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStart {
    x: S<f64>,
    y: S<f64>,
    yaw_deg: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWall {
    points: Option<S<Vec<S<Vec<f64>>>>>,
    rect: Option<S<Vec<S<Vec<f64>>>>>,
    thickness_m: Option<S<f64>>,
    height_m: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFurniture {
    id: Option<S<String>>,
    kind: S<String>,
    center: S<Vec<f64>>,
    size: S<Vec<f64>>,
    height_m: S<f64>,
    yaw_deg: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObject {
    class: S<String>,
    on: Option<S<String>>,
    center: S<Vec<f64>>,
    size: S<Vec<f64>>,
    yaw_deg: Option<S<f64>>,
}

/// Turns byte spans into `FILE:LINE:COLUMN` errors.
struct Ctx<'a> {
    src: &'a str,
    file: &'a str,
}

impl Ctx<'_> {
    fn err(&self, span: Range<usize>, message: impl Into<String>) -> EnvError {
        let (line, column) = line_column(self.src, span.start);
        EnvError { file: self.file.to_string(), line, column, message: message.into() }
    }

    fn finite(&self, v: &S<f64>, what: &str) -> Result<f64, EnvError> {
        let x = *v.get_ref();
        if x.is_finite() { Ok(x) } else { Err(self.err(v.span(), format!("{what} must be a finite number, got {x}"))) }
    }

    fn positive(&self, v: &S<f64>, what: &str) -> Result<f64, EnvError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(v.span(), format!("{what} must be positive, got {x}")))
        }
    }

    fn extent(&self, v: &S<f64>, what: &str) -> Result<f64, EnvError> {
        let x = self.positive(v, what)?;
        if x <= MAX_EXTENT_M {
            Ok(x)
        } else {
            Err(self.err(v.span(), format!("{what} must be at most {MAX_EXTENT_M} m, got {x}")))
        }
    }

    fn positive_array<const N: usize>(&self, v: &S<Vec<f64>>, what: &str) -> Result<[f64; N], EnvError> {
        let a: [f64; N] = self.array(v, what)?;
        if a.iter().all(|x| x.is_finite() && *x > 0.0) {
            Ok(a)
        } else {
            Err(self.err(v.span(), format!("{what} must be positive in every dimension, got {}", fmt_list(&a))))
        }
    }

    /// An array of exactly `N` numbers.
    fn array<const N: usize>(&self, v: &S<Vec<f64>>, what: &str) -> Result<[f64; N], EnvError> {
        let a = v.get_ref();
        <[f64; N]>::try_from(a.as_slice()).map_err(|_| {
            let shape = if N == 2 { "[x, y]" } else { "[sx, sy, sz]" };
            self.err(v.span(), format!("{what} must be {shape}, an array of {N} numbers, got {} numbers", a.len()))
        })
    }

    fn angle(&self, v: &Option<S<f64>>, what: &str) -> Result<f64, EnvError> {
        match v {
            Some(v) => Ok(normalize_angle(self.finite(v, what)?.to_radians())),
            None => Ok(0.0),
        }
    }
}

/// 1-based line and column (in characters) of byte offset `offset` in `src`.
pub fn line_column(src: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(src.len());
    while !src.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &src[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

fn fmt_list(a: &[f64]) -> String {
    let items: Vec<String> = a.iter().map(|x| format!("{x}")).collect();
    format!("[{}]", items.join(", "))
}

fn fmt_point(p: [f64; 2]) -> String {
    format!("({}, {})", p[0], p[1])
}

/// Something the robot or an object can bump into, for messages.
#[derive(Clone, Copy)]
enum Obstacle {
    Wall(usize),
    Furniture(usize),
    FloorObject(usize),
}

/// A footprint with the item it belongs to.
struct Placed {
    footprint: Footprint,
    what: Obstacle,
}

/// Parses and validates an environment file's text.
pub(crate) fn parse(src: &str, file: &str) -> Result<Environment, EnvError> {
    let ctx = Ctx { src, file };
    let raw: RawEnv = toml::from_str(src).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let mut message = tidy_toml_message(e.message());
        // A missing key is reported at the table's header: name the table.
        if message.starts_with("missing key") {
            let (line, _) = line_column(src, span.start);
            if let Some(header) = src.lines().nth(line - 1).map(str::trim).filter(|l| l.starts_with('[')) {
                message = format!("{message} in {header}");
            }
        }
        ctx.err(span, message)
    })?;

    let width_m = ctx.extent(&raw.width_m, "width_m")?;
    let height_m = ctx.extent(&raw.height_m, "height_m")?;
    let mut v = Validator {
        ctx: &ctx,
        bounds: Bounds { width: width_m, height: height_m },
        placed: Vec::new(),
        walls: Vec::with_capacity(raw.walls.len()),
        furniture: Vec::with_capacity(raw.furniture.len()),
        furniture_ids: Vec::with_capacity(raw.furniture.len()),
        objects: Vec::with_capacity(raw.objects.len()),
        on_top: Vec::new(),
    };
    for w in &raw.walls {
        v.add_wall(w.get_ref(), w.span())?;
    }
    for f in &raw.furniture {
        v.add_furniture(f.get_ref())?;
    }
    for o in &raw.objects {
        v.add_object(o.get_ref())?;
    }
    let robot_start = v.robot_start(raw.robot_start.get_ref())?;
    let route = match &raw.route {
        Some(r) => v.route(r.get_ref())?,
        None => Vec::new(),
    };
    Ok(Environment {
        name: raw.name.into_inner(),
        width_m,
        height_m,
        robot_start,
        walls: v.walls,
        furniture: v.furniture,
        objects: v.objects,
        route,
    })
}

/// The environment being assembled, item by item, in file order: each item is checked against
/// everything before it.
struct Validator<'a> {
    ctx: &'a Ctx<'a>,
    bounds: Bounds,
    /// The footprints of everything on the floor so far.
    placed: Vec<Placed>,
    walls: Vec<Wall>,
    furniture: Vec<Furniture>,
    furniture_ids: Vec<Option<String>>,
    objects: Vec<Object>,
    /// Objects standing on furniture: (object index, footprint, furniture index).
    on_top: Vec<(usize, Footprint, usize)>,
}

impl Validator<'_> {
    fn add_wall(&mut self, w: &RawWall, span: Range<usize>) -> Result<(), EnvError> {
        let (ctx, wi) = (self.ctx, self.walls.len());
        let height_m = match &w.height_m {
            Some(h) => ctx.positive(h, "height_m")?,
            None => DEFAULT_WALL_HEIGHT_M,
        };
        let wall = match (&w.points, &w.rect) {
            (Some(points), None) => self.polyline_wall(w, points, height_m)?,
            (None, Some(rect)) => {
                if let Some(t) = &w.thickness_m {
                    let message = format!("wall {}: `thickness_m` applies to `points` walls, not to `rect`", wi + 1);
                    return Err(ctx.err(t.span(), message));
                }
                self.rect_wall(rect, height_m)?
            }
            (Some(_), Some(rect)) => {
                let message = format!("wall {} has both `points` and `rect`; give one", wi + 1);
                return Err(ctx.err(rect.span(), message));
            }
            (None, None) => {
                let message = format!(
                    "wall {} needs `points = [[x, y], ...]` or `rect = [[x_min, y_min], [x_max, y_max]]`",
                    wi + 1
                );
                return Err(ctx.err(span, message));
            }
        };
        self.placed.extend(wall.segment_footprints().map(|footprint| Placed { footprint, what: Obstacle::Wall(wi) }));
        self.walls.push(wall);
        Ok(())
    }

    fn polyline_wall(&self, w: &RawWall, points: &S<Vec<S<Vec<f64>>>>, height_m: f64) -> Result<Wall, EnvError> {
        let (ctx, wi) = (self.ctx, self.walls.len());
        let thickness_m = match &w.thickness_m {
            Some(t) => ctx.positive(t, "thickness_m")?,
            None => DEFAULT_WALL_THICKNESS_M,
        };
        let raw_points = points.get_ref();
        if raw_points.len() < 2 {
            return Err(ctx.err(points.span(), format!("a wall needs at least 2 points, got {}", raw_points.len())));
        }
        let mut out: Vec<[f64; 2]> = Vec::with_capacity(raw_points.len());
        for (pi, p) in raw_points.iter().enumerate() {
            let q = finite_point(ctx, p, "a wall point")?;
            if !self.bounds.contains(q) {
                let message = format!("wall {} point {} {} is {}", wi + 1, pi + 1, fmt_point(q), self.bounds.outside());
                return Err(ctx.err(p.span(), message));
            }
            if out.last() == Some(&q) {
                let message = format!("wall {} segment {pi} has zero length: point {} repeats", wi + 1, fmt_point(q));
                return Err(ctx.err(p.span(), message));
            }
            out.push(q);
        }
        Ok(Wall { points: out, thickness_m, height_m })
    }

    fn rect_wall(&self, rect: &S<Vec<S<Vec<f64>>>>, height_m: f64) -> Result<Wall, EnvError> {
        let (ctx, wi) = (self.ctx, self.walls.len());
        let [lo, hi] = match rect.get_ref().as_slice() {
            [lo, hi] => [lo, hi],
            other => {
                let message = format!(
                    "wall {}: `rect` must be [[x_min, y_min], [x_max, y_max]], two corners, got {}",
                    wi + 1,
                    other.len()
                );
                return Err(ctx.err(rect.span(), message));
            }
        };
        let (min, max) = (finite_point(ctx, lo, "a rect corner")?, finite_point(ctx, hi, "a rect corner")?);
        for (corner, q) in [(lo, min), (hi, max)] {
            if !self.bounds.contains(q) {
                let message = format!("wall {} corner {} is {}", wi + 1, fmt_point(q), self.bounds.outside());
                return Err(ctx.err(corner.span(), message));
            }
        }
        if !(max[0] > min[0] && max[1] > min[1]) {
            let message = format!(
                "wall {}: `rect` corner {} must lie above and to the right of {}",
                wi + 1,
                fmt_point(max),
                fmt_point(min)
            );
            return Err(ctx.err(hi.span(), message));
        }
        Ok(Wall::from_rect(min, max, height_m))
    }

    fn add_furniture(&mut self, f: &RawFurniture) -> Result<(), EnvError> {
        let (ctx, fi) = (self.ctx, self.furniture.len());
        let kind = FurnitureKind::from_name(f.kind.get_ref()).ok_or_else(|| {
            let names: Vec<&str> = FurnitureKind::ALL.iter().map(|k| k.name()).collect();
            let message =
                format!("unknown furniture kind `{}`; expected one of {}", f.kind.get_ref(), names.join(", "));
            ctx.err(f.kind.span(), message)
        })?;
        if let Some(id) = &f.id
            && let Some(first) = self.furniture_index(id.get_ref())
        {
            let message =
                format!("duplicate furniture id `{}` (already used by furniture {})", id.get_ref(), first + 1);
            return Err(ctx.err(id.span(), message));
        }
        let center = finite_point(ctx, &f.center, "center")?;
        let size = ctx.positive_array(&f.size, "size")?;
        let height_m = ctx.positive(&f.height_m, "height_m")?;
        let yaw_rad = ctx.angle(&f.yaw_deg, "yaw_deg")?;
        let piece = Furniture { kind, center, size, height_m, yaw_rad };
        let footprint = piece.footprint();
        let what = format!("{} at {}", kind.name(), fmt_point(center));
        if !self.bounds.encloses(&footprint) {
            let message = format!("{what} with size {} x {} is {}", size[0], size[1], self.bounds.outside());
            return Err(ctx.err(f.center.span(), message));
        }
        if let Some((other, depth)) = first_overlap(&footprint, &self.placed) {
            let message = format!("{what} overlaps {} by {depth:.3} m", self.describe(other));
            return Err(ctx.err(f.center.span(), message));
        }
        self.placed.push(Placed { footprint, what: Obstacle::Furniture(fi) });
        self.furniture.push(piece);
        self.furniture_ids.push(f.id.as_ref().map(|id| id.get_ref().clone()));
        Ok(())
    }

    fn add_object(&mut self, o: &RawObject) -> Result<(), EnvError> {
        let (ctx, oi) = (self.ctx, self.objects.len());
        let class = o.class.get_ref();
        let class_id = coco::class_id(class).ok_or_else(|| {
            let hint = coco::closest_class_name(class).map(|n| format!("; did you mean `{n}`?")).unwrap_or_default();
            ctx.err(o.class.span(), format!("unknown object class `{class}`: not one of the 80 COCO classes{hint}"))
        })?;
        let center = finite_point(ctx, &o.center, "center")?;
        let size = ctx.positive_array(&o.size, "size")?;
        let yaw_rad = ctx.angle(&o.yaw_deg, "yaw_deg")?;
        let mut object = Object { class_id, center, size, yaw_rad, on: None, base_z_m: 0.0 };
        let footprint = object.footprint();
        let at = fmt_point(center);
        match &o.on {
            Some(on) => {
                let id = on.get_ref();
                let Some(fi) = self.furniture_index(id) else {
                    let known: Vec<&str> = self.furniture_ids.iter().flatten().map(String::as_str).collect();
                    let known = if known.is_empty() {
                        "no furniture has an id".to_string()
                    } else {
                        format!("known ids: {}", known.join(", "))
                    };
                    return Err(ctx.err(on.span(), format!("unknown furniture id `{id}` in `on`; {known}")));
                };
                let piece = &self.furniture[fi];
                if !piece.footprint().encloses(&footprint, FIT_TOLERANCE_M) {
                    let message = format!(
                        "{class} at {at} with size {} x {} does not fit on top of {} ({} x {} m)",
                        size[0],
                        size[1],
                        self.describe(Obstacle::Furniture(fi)),
                        piece.size[0],
                        piece.size[1]
                    );
                    return Err(ctx.err(o.center.span(), message));
                }
                if let Some((other, _, _)) = self
                    .on_top
                    .iter()
                    .find(|(_, fp, other_fi)| *other_fi == fi && footprint.penetration(fp) > OVERLAP_TOLERANCE_M)
                {
                    let message =
                        format!("{class} at {at} overlaps {} on the same piece", self.describe_object(*other));
                    return Err(ctx.err(o.center.span(), message));
                }
                object.on = Some(fi);
                object.base_z_m = piece.height_m;
                self.on_top.push((oi, footprint, fi));
            }
            None => {
                if !self.bounds.encloses(&footprint) {
                    return Err(ctx.err(o.center.span(), format!("{class} at {at} is {}", self.bounds.outside())));
                }
                if let Some((other, depth)) = first_overlap(&footprint, &self.placed) {
                    let message =
                        format!("{class} on the floor at {at} overlaps {} by {depth:.3} m", self.describe(other));
                    return Err(ctx.err(o.center.span(), message));
                }
                self.placed.push(Placed { footprint, what: Obstacle::FloorObject(oi) });
            }
        }
        self.objects.push(object);
        Ok(())
    }

    fn robot_start(&self, start: &RawStart) -> Result<Pose2, EnvError> {
        let ctx = self.ctx;
        let p = [ctx.finite(&start.x, "x")?, ctx.finite(&start.y, "y")?];
        let yaw = ctx.angle(&start.yaw_deg, "yaw_deg")?;
        let what = format!("robot start {}", fmt_point(p));
        self.check_robot_fits(p, &what, start.x.span())?;
        Ok(Pose2::new(p[0], p[1], yaw))
    }

    fn route(&self, raw: &[S<Vec<f64>>]) -> Result<Vec<[f64; 2]>, EnvError> {
        let ctx = self.ctx;
        let mut route: Vec<[f64; 2]> = Vec::with_capacity(raw.len());
        for (i, wp) in raw.iter().enumerate() {
            let q = finite_point(ctx, wp, "a route waypoint")?;
            self.check_robot_fits(q, &format!("route waypoint {} {}", i + 1, fmt_point(q)), wp.span())?;
            if let Some(&prev) = route.last()
                && let Some((other, d)) = self
                    .placed
                    .iter()
                    .map(|pl| (pl.what, pl.footprint.distance_to_segment(prev, q)))
                    .find(|(_, d)| *d < ROBOT_RADIUS_M - EPS)
            {
                let message = format!(
                    "route leg from waypoint {i} {} to waypoint {} {} passes {d:.3} m from {}, less than the robot \
                     radius {ROBOT_RADIUS_M} m",
                    fmt_point(prev),
                    i + 1,
                    fmt_point(q),
                    self.describe(other),
                );
                return Err(ctx.err(wp.span(), message));
            }
            route.push(q);
        }
        Ok(route)
    }

    /// Checks that the robot's disk at `p` lies in bounds and clear of every footprint.
    fn check_robot_fits(&self, p: [f64; 2], what: &str, span: Range<usize>) -> Result<(), EnvError> {
        if !self.bounds.contains(p) {
            return Err(self.ctx.err(span, format!("{what} is {}", self.bounds.outside())));
        }
        if let Some((other, d)) = closest_within(p, ROBOT_RADIUS_M, &self.placed) {
            let message = format!(
                "{what} is inside an obstacle: {} is {d:.3} m away, less than the robot radius {ROBOT_RADIUS_M} m",
                self.describe(other)
            );
            return Err(self.ctx.err(span, message));
        }
        Ok(())
    }

    fn furniture_index(&self, id: &str) -> Option<usize> {
        self.furniture_ids.iter().position(|x| x.as_deref() == Some(id))
    }

    fn describe(&self, o: Obstacle) -> String {
        match o {
            Obstacle::Wall(i) => format!("wall {}", i + 1),
            Obstacle::Furniture(i) => {
                let kind = self.furniture.get(i).map_or("?", |f| f.kind.name());
                match self.furniture_ids.get(i).and_then(|id| id.as_deref()) {
                    Some(id) => format!("furniture {} (`{id}`, a {kind})", i + 1),
                    None => format!("furniture {} (a {kind})", i + 1),
                }
            }
            Obstacle::FloorObject(i) => self.describe_object(i),
        }
    }

    fn describe_object(&self, i: usize) -> String {
        let class = self.objects.get(i).and_then(|o| coco::class_name(o.class_id)).unwrap_or("?");
        format!("object {} ({class})", i + 1)
    }
}

fn finite_point(ctx: &Ctx<'_>, p: &S<Vec<f64>>, what: &str) -> Result<[f64; 2], EnvError> {
    let q: [f64; 2] = ctx.array(p, what)?;
    if q.iter().all(|x| x.is_finite()) {
        Ok(q)
    } else {
        Err(ctx.err(p.span(), format!("{what} must be finite, got {}", fmt_list(&q))))
    }
}

/// The first placed footprint that `f` overlaps by more than the tolerance, with the depth.
fn first_overlap(f: &Footprint, placed: &[Placed]) -> Option<(Obstacle, f64)> {
    placed.iter().map(|p| (p.what, f.penetration(&p.footprint))).find(|(_, depth)| *depth > OVERLAP_TOLERANCE_M)
}

/// The closest placed footprint nearer to `p` than `radius`, with its distance.
fn closest_within(p: [f64; 2], radius: f64, placed: &[Placed]) -> Option<(Obstacle, f64)> {
    placed
        .iter()
        .map(|pl| (pl.what, pl.footprint.distance_to_point(p)))
        .filter(|(_, d)| *d < radius - EPS)
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

struct Bounds {
    width: f64,
    height: f64,
}

impl Bounds {
    fn contains(&self, p: [f64; 2]) -> bool {
        p[0] >= -EPS && p[0] <= self.width + EPS && p[1] >= -EPS && p[1] <= self.height + EPS
    }

    fn encloses(&self, f: &Footprint) -> bool {
        f.corners().iter().all(|&c| self.contains(c))
    }

    fn outside(&self) -> String {
        format!("outside the environment [0, {}] x [0, {}]", self.width, self.height)
    }
}

/// Rewords serde's messages in the file's vocabulary.
fn tidy_toml_message(message: &str) -> String {
    let m = message.trim();
    if let Some(rest) = m.strip_prefix("unknown field") {
        let rest =
            rest.replacen(", expected one of", "; allowed keys:", 1).replacen(", expected `", "; allowed key: `", 1);
        format!("unknown key{rest}")
    } else if let Some(rest) = m.strip_prefix("missing field") {
        format!("missing key{rest}")
    } else if m.starts_with("invalid type") {
        m.replace("expected f64", "expected a number")
            .replace("expected a sequence", "expected an array")
            .replace("expected a string", "expected a quoted string")
    } else {
        m.to_string()
    }
}
