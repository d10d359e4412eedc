//! The 3D world: yaw-rotated boxes in a parry3d bounding-volume hierarchy, and ray casting.

use parry3d::bounding_volume::Aabb;
use parry3d::math::Vector;
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::query::{Ray, RayCast};

use crate::{Environment, Hit, Part, World};

/// A solid box of the world: a wall segment, a piece of furniture or an object, rotated about
/// the vertical axis only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solid {
    /// Centre of the box in the map frame.
    pub center: [f64; 3],
    /// Half the size along the box's own x and y axes and along z.
    pub half_extents: [f64; 3],
    pub yaw_rad: f64,
    pub part: Part,
}

/// A solid in single precision with its rotation precomputed, for the ray-cast inner loop.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FastBox {
    center: Vector,
    half: Vector,
    cos: f32,
    sin: f32,
}

/// How much the hierarchy's boxes are loosened so that single-precision rounding never culls a
/// grazing hit.
const AABB_SLACK_M: f32 = 1e-4;

impl FastBox {
    fn new(s: &Solid) -> FastBox {
        FastBox {
            center: to_vec(s.center),
            half: to_vec(s.half_extents),
            cos: s.yaw_rad.cos() as f32,
            sin: s.yaw_rad.sin() as f32,
        }
    }

    fn aabb(&self) -> Aabb {
        let (c, s) = (self.cos.abs(), self.sin.abs());
        let h = self.half;
        let e = Vector::new(c * h.x + s * h.y, s * h.x + c * h.y, h.z) + Vector::splat(AABB_SLACK_M);
        Aabb::new(self.center - e, self.center + e)
    }

    /// The ray in the box's frame (centred, axes aligned).
    #[inline]
    fn local_ray(&self, ray: &Ray) -> Ray {
        let p = ray.origin - self.center;
        let d = ray.dir;
        Ray::new(
            Vector::new(self.cos * p.x + self.sin * p.y, -self.sin * p.x + self.cos * p.y, p.z),
            Vector::new(self.cos * d.x + self.sin * d.y, -self.sin * d.x + self.cos * d.y, d.z),
        )
    }

    #[inline]
    pub(crate) fn cast(&self, ray: &Ray, max_toi: f32) -> Option<f32> {
        Aabb::new(-self.half, self.half).cast_local_ray(&self.local_ray(ray), max_toi, true)
    }

    /// The map-frame normal of the face the ray enters through.
    fn normal(&self, ray: &Ray, max_toi: f32) -> Option<Vector> {
        let hit =
            Aabb::new(-self.half, self.half).cast_local_ray_and_get_normal(&self.local_ray(ray), max_toi, true)?;
        let n = hit.normal;
        Some(Vector::new(self.cos * n.x - self.sin * n.y, self.sin * n.x + self.cos * n.y, n.z))
    }
}

pub(crate) fn to_vec(v: [f64; 3]) -> Vector {
    Vector::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

/// The solids of an environment: wall segments, furniture, then objects.
pub fn solids(env: &Environment) -> Vec<Solid> {
    let mut out = Vec::new();
    for wall in &env.walls {
        let hz = 0.5 * wall.height_m;
        for f in wall.segment_footprints() {
            out.push(Solid {
                center: [f.center[0], f.center[1], hz],
                half_extents: [f.half_extents[0], f.half_extents[1], hz],
                yaw_rad: f.yaw_rad,
                part: Part::Wall,
            });
        }
    }
    for (i, p) in env.furniture.iter().enumerate() {
        let hz = 0.5 * p.height_m;
        out.push(Solid {
            center: [p.center[0], p.center[1], hz],
            half_extents: [0.5 * p.size[0], 0.5 * p.size[1], hz],
            yaw_rad: p.yaw_rad,
            part: Part::Furniture(i),
        });
    }
    for (i, o) in env.objects.iter().enumerate() {
        out.push(Solid {
            center: o.center_3d(),
            half_extents: [0.5 * o.size[0], 0.5 * o.size[1], 0.5 * o.size[2]],
            yaw_rad: o.yaw_rad,
            part: Part::Object(i),
        });
    }
    out
}

pub fn build(env: &Environment) -> World {
    let solids = solids(env);
    let fast: Vec<FastBox> = solids.iter().map(FastBox::new).collect();
    let aabbs: Vec<Aabb> = fast.iter().map(FastBox::aabb).collect();
    let bvh = Bvh::from_leaves(BvhBuildStrategy::default(), &aabbs);
    World { env: env.clone(), solids, fast, bvh }
}

/// The start of every cast: `None` for a ray that can hit nothing (a non-finite origin or
/// direction, no positive length); else the floor plane's hit, if within `max_m`, and the
/// distance that bounds the search through the boxes (the floor's, or `max_m`).
pub(crate) fn floor_and_limit(origin: [f64; 3], dir: [f64; 3], max_m: f64) -> Option<(Option<f64>, f64)> {
    if max_m.is_nan() || max_m <= 0.0 || !origin.iter().chain(dir.iter()).all(|x| x.is_finite()) {
        return None;
    }
    let floor = (dir[2] < 0.0 && origin[2] >= 0.0).then(|| -origin[2] / dir[2]).filter(|t| *t <= max_m);
    Some((floor, floor.unwrap_or(max_m)))
}

impl World {
    pub(crate) fn cast_ray_impl(&self, origin: [f64; 3], dir: [f64; 3], max_m: f64) -> Option<Hit> {
        // The floor plane first: it bounds the search through the boxes.
        let (floor, limit) = floor_and_limit(origin, dir, max_m)?;
        let ray = Ray::new(to_vec(origin), to_vec(dir));
        let best = self
            .bvh
            .cast_ray(&ray, limit as f32, |leaf, best| self.fast.get(leaf as usize).and_then(|b| b.cast(&ray, best)));
        if let Some((leaf, toi)) = best {
            let leaf = leaf as usize;
            if let (Some(b), Some(s)) = (self.fast.get(leaf), self.solids.get(leaf)) {
                let n = b
                    .normal(&ray, toi + 1e-3)
                    .filter(|n| n.length_squared() > 0.5)
                    .unwrap_or(-ray.dir)
                    .normalize_or_zero();
                return Some(Hit {
                    distance_m: f64::from(toi),
                    part: s.part,
                    normal: [f64::from(n.x), f64::from(n.y), f64::from(n.z)],
                });
            }
        }
        floor.map(|t| Hit { distance_m: t, part: Part::Wall, normal: [0.0, 0.0, 1.0] })
    }
}
