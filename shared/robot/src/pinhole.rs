//! The pinhole depth camera every stage uses: the simulated camera renders with it, the
//! detector, SLAM and the viewpoint generator read frames with it, and the evaluator scores with
//! it.
//!
//! Conventions (those of the `rgbd` process):
//!
//! - the mount frame: x forward along the optical axis, y left, z up;
//! - the optical frame of the pixel grid: x right, y down, z forward; a direction
//!   `(x_o, y_o, z_o)` there is `(z_o, -x_o, -y_o)` in the mount frame;
//! - pixel `(u, v)` (column, row from the top-left) is index `v * width + u`, its centre at
//!   integer coordinates, looking along `((u - cx) / fx, (v - cy) / fy, 1)`, with
//!   `cx = (width - 1) / 2`, `cy = (height - 1) / 2`, `fx = (width / 2) / tan(hfov / 2)`,
//!   `fy = (height / 2) / tan(vfov / 2)`, so that the image's outer edges span exactly the
//!   fields of view;
//! - depth is z-depth along the optical axis, valid within `[range_min_m, range_max_m]`.

/// A pinhole depth camera: its intrinsics and the range of valid z-depths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub range_min_m: f64,
    pub range_max_m: f64,
}

impl Pinhole {
    /// The camera whose image of `width` x `height` pixels spans the fields of view.
    pub fn from_fov(width: usize, height: usize, hfov_rad: f64, vfov_rad: f64, range_m: [f64; 2]) -> Pinhole {
        let fx = 0.5 * width as f64 / (0.5 * hfov_rad).tan();
        let fy = 0.5 * height as f64 / (0.5 * vfov_rad).tan();
        Pinhole {
            width,
            height,
            fx,
            fy,
            cx: 0.5 * (width as f64 - 1.0),
            cy: 0.5 * (height as f64 - 1.0),
            range_min_m: range_m[0],
            range_max_m: range_m[1],
        }
    }

    /// The horizontal field of view the intrinsics span.
    pub fn hfov_rad(&self) -> f64 {
        2.0 * (0.5 * self.width as f64 / self.fx).atan()
    }

    /// The vertical field of view the intrinsics span.
    pub fn vfov_rad(&self) -> f64 {
        2.0 * (0.5 * self.height as f64 / self.fy).atan()
    }

    /// The index of pixel `(u, v)` in a row-major image.
    pub fn index(&self, u: usize, v: usize) -> usize {
        v * self.width + u
    }

    /// Whether the z-depth `z_m` lies within the camera's range.
    pub fn in_range(&self, z_m: f64) -> bool {
        z_m >= self.range_min_m && z_m <= self.range_max_m
    }

    /// The unnormalised optical-frame direction `((u - cx) / fx, (v - cy) / fy, 1)` through the
    /// image point `(u, v)`: scaled by a z-depth it is the point.
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        [(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0]
    }

    /// The optical-frame point at z-depth `z_m` on the ray through the image point `(u, v)`.
    pub fn back_project(&self, u: f64, v: f64, z_m: f64) -> [f64; 3] {
        let r = self.ray(u, v);
        [r[0] * z_m, r[1] * z_m, z_m]
    }

    /// The image point `[u, v]` and z-depth of the optical-frame point `o`, or `None` when it is
    /// not in front of the camera. The point may fall outside the image.
    pub fn project(&self, o: [f64; 3]) -> Option<[f64; 3]> {
        if o[2] <= 0.0 {
            return None;
        }
        Some([self.cx + self.fx * o[0] / o[2], self.cy + self.fy * o[1] / o[2], o[2]])
    }
}

/// Maps a direction from the optical frame (x right, y down, z forward) to the mount frame
/// (x forward, y left, z up).
pub fn optical_to_mount(v: [f64; 3]) -> [f64; 3] {
    [v[2], -v[0], -v[1]]
}

/// Maps a direction from the mount frame to the optical frame.
pub fn mount_to_optical(v: [f64; 3]) -> [f64; 3] {
    [-v[1], -v[2], v[0]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_of_view_round_trip_through_the_intrinsics() {
        let p = Pinhole::from_fov(160, 120, 58f64.to_radians(), 45f64.to_radians(), [0.5, 4.5]);
        assert!((p.hfov_rad() - 58f64.to_radians()).abs() < 1e-12);
        assert!((p.vfov_rad() - 45f64.to_radians()).abs() < 1e-12);
        assert_eq!((p.cx, p.cy), (79.5, 59.5));
    }

    #[test]
    fn projection_inverts_back_projection() {
        let p = Pinhole::from_fov(40, 30, 1.0, 0.8, [0.5, 4.5]);
        let o = p.back_project(3.25, 20.5, 2.0);
        let uvz = p.project(o).expect("in front");
        assert!((uvz[0] - 3.25).abs() < 1e-12 && (uvz[1] - 20.5).abs() < 1e-12 && uvz[2] == 2.0);
        assert_eq!(p.project([0.0, 0.0, -1.0]), None);
        assert_eq!(mount_to_optical(optical_to_mount([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0]);
    }
}
