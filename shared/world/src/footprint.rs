//! Planar geometry of oriented rectangles: containment, distances and overlap, used by the
//! validator, the rasteriser and the tests.

use crate::Footprint;

impl Footprint {
    /// The unit vectors of the rectangle's own x and y axes in the map frame.
    pub fn axes(&self) -> ([f64; 2], [f64; 2]) {
        let (s, c) = self.yaw_rad.sin_cos();
        ([c, s], [-s, c])
    }

    /// A point in the map frame expressed in the rectangle's frame (origin at its centre).
    pub fn to_local(&self, p: [f64; 2]) -> [f64; 2] {
        let (ax, ay) = self.axes();
        let d = [p[0] - self.center[0], p[1] - self.center[1]];
        [dot(d, ax), dot(d, ay)]
    }

    /// A point in the rectangle's frame expressed in the map frame.
    pub fn to_world(&self, p: [f64; 2]) -> [f64; 2] {
        let (ax, ay) = self.axes();
        [self.center[0] + p[0] * ax[0] + p[1] * ay[0], self.center[1] + p[0] * ax[1] + p[1] * ay[1]]
    }

    /// The four corners, counter-clockwise.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let [hx, hy] = self.half_extents;
        [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]].map(|p| self.to_world(p))
    }

    /// The axis-aligned bounding box as `(min, max)`.
    pub fn aabb(&self) -> ([f64; 2], [f64; 2]) {
        let (ax, ay) = self.axes();
        let [hx, hy] = self.half_extents;
        let ex = hx * ax[0].abs() + hy * ay[0].abs();
        let ey = hx * ax[1].abs() + hy * ay[1].abs();
        ([self.center[0] - ex, self.center[1] - ey], [self.center[0] + ex, self.center[1] + ey])
    }

    /// Whether `p` lies inside or on the boundary.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let l = self.to_local(p);
        l[0].abs() <= self.half_extents[0] && l[1].abs() <= self.half_extents[1]
    }

    /// The distance from `p` to the rectangle: 0 inside.
    pub fn distance_to_point(&self, p: [f64; 2]) -> f64 {
        let l = self.to_local(p);
        let dx = (l[0].abs() - self.half_extents[0]).max(0.0);
        let dy = (l[1].abs() - self.half_extents[1]).max(0.0);
        dx.hypot(dy)
    }

    /// The distance from the segment `a`-`b` to the rectangle: 0 when they touch or cross.
    pub fn distance_to_segment(&self, a: [f64; 2], b: [f64; 2]) -> f64 {
        let la = self.to_local(a);
        let lb = self.to_local(b);
        if segment_hits_box(la, lb, self.half_extents) {
            return 0.0;
        }
        let local = Footprint { center: [0.0, 0.0], half_extents: self.half_extents, yaw_rad: 0.0 };
        let mut best = local.distance_to_point(la).min(local.distance_to_point(lb));
        for c in local.corners() {
            best = best.min(point_segment_distance(c, la, lb));
        }
        best
    }

    /// How deep the two rectangles overlap (separating-axis test): positive when they overlap,
    /// zero or negative when they are separated along some axis.
    pub fn penetration(&self, other: &Footprint) -> f64 {
        let (a0, a1) = self.axes();
        let (b0, b1) = other.axes();
        let d = [other.center[0] - self.center[0], other.center[1] - self.center[1]];
        let mut depth = f64::INFINITY;
        for u in [a0, a1, b0, b1] {
            let ra = self.half_extents[0] * dot(a0, u).abs() + self.half_extents[1] * dot(a1, u).abs();
            let rb = other.half_extents[0] * dot(b0, u).abs() + other.half_extents[1] * dot(b1, u).abs();
            depth = depth.min(ra + rb - dot(d, u).abs());
        }
        depth
    }

    /// Whether `other` lies entirely inside this rectangle, up to `tolerance_m`.
    pub fn encloses(&self, other: &Footprint, tolerance_m: f64) -> bool {
        other.corners().iter().all(|&c| {
            let l = self.to_local(c);
            l[0].abs() <= self.half_extents[0] + tolerance_m && l[1].abs() <= self.half_extents[1] + tolerance_m
        })
    }
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// The distance from `p` to the segment `a`-`b`.
pub fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let ap = [p[0] - a[0], p[1] - a[1]];
    let len2 = dot(ab, ab);
    let t = if len2 > 0.0 { (dot(ap, ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (ap[0] - t * ab[0]).hypot(ap[1] - t * ab[1])
}

/// Whether the segment `a`-`b` meets the box `[-h, h]` (slab clipping).
fn segment_hits_box(a: [f64; 2], b: [f64; 2], h: [f64; 2]) -> bool {
    let mut t0: f64 = 0.0;
    let mut t1: f64 = 1.0;
    for i in 0..2 {
        let d = b[i] - a[i];
        if d == 0.0 {
            if a[i].abs() > h[i] {
                return false;
            }
        } else {
            let mut lo = (-h[i] - a[i]) / d;
            let mut hi = (h[i] - a[i]) / d;
            if lo > hi {
                std::mem::swap(&mut lo, &mut hi);
            }
            t0 = t0.max(lo);
            t1 = t1.min(hi);
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_4;

    fn unit_square() -> Footprint {
        Footprint { center: [0.0, 0.0], half_extents: [1.0, 1.0], yaw_rad: 0.0 }
    }

    #[test]
    fn distance_to_segment_is_zero_when_crossing_and_exact_beside() {
        let f = unit_square();
        assert_eq!(f.distance_to_segment([-3.0, 0.0], [3.0, 0.0]), 0.0);
        assert!((f.distance_to_segment([-3.0, 2.0], [3.0, 2.0]) - 1.0).abs() < 1e-12);
        // A segment passing a corner diagonally.
        let d = f.distance_to_segment([3.0, 0.0], [0.0, 3.0]);
        assert!((d - 0.5f64.sqrt()).abs() < 1e-12, "{d}");
    }

    #[test]
    fn rotated_squares_overlap_only_when_close() {
        let a = unit_square();
        let b = Footprint { center: [2.3, 0.0], half_extents: [1.0, 1.0], yaw_rad: FRAC_PI_4 };
        // The rotated square reaches to 2.3 - sqrt(2) = 0.886 < 1: they overlap.
        assert!(a.penetration(&b) > 0.1);
        let c = Footprint { center: [2.5, 0.0], ..b };
        assert!(a.penetration(&c) < 0.0);
    }
}
