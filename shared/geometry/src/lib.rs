//! Poses in the plane and in space, and the one place where they are converted between the
//! message layout (plain `f64` fields), glam (parry3d, rapier2d) and nalgebra (estimation maths).
//!
//! Conventions: the map frame has x east, y north, z up; yaw is counter-clockwise from +x in
//! radians, always normalised to (-pi, pi].

use std::f64::consts::PI;

/// A planar rigid transform: the pose of a robot or a sensor in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Pose2 {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

impl Pose2 {
    pub const IDENTITY: Pose2 = Pose2 { x: 0.0, y: 0.0, yaw: 0.0 };

    pub fn new(x: f64, y: f64, yaw: f64) -> Self {
        Pose2 { x, y, yaw: normalize_angle(yaw) }
    }

    /// `self ∘ other`: `other` expressed in `self`'s frame, mapped to the parent frame.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        Pose2::new(self.x + c * other.x - s * other.y, self.y + s * other.x + c * other.y, self.yaw + other.yaw)
    }

    pub fn inverse(&self) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        Pose2::new(-c * self.x - s * self.y, s * self.x - c * self.y, -self.yaw)
    }

    /// The motion from `self` to `other` in `self`'s frame: `self.compose(&self.between(other)) == other`.
    pub fn between(&self, other: &Pose2) -> Pose2 {
        self.inverse().compose(other)
    }

    /// Maps a point given in this pose's frame to the parent frame.
    pub fn transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw.sin_cos();
        [self.x + c * p[0] - s * p[1], self.y + s * p[0] + c * p[1]]
    }

    pub fn translation_distance(&self, other: &Pose2) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    pub fn to_isometry(&self) -> nalgebra::Isometry2<f64> {
        nalgebra::Isometry2::new(nalgebra::Vector2::new(self.x, self.y), self.yaw)
    }

    pub fn from_isometry(iso: &nalgebra::Isometry2<f64>) -> Pose2 {
        Pose2::new(iso.translation.x, iso.translation.y, iso.rotation.angle())
    }

    /// The glam pose used by rapier2d (single precision).
    pub fn to_glam(&self) -> glamx::Pose2 {
        glamx::Pose2::new(glamx::Vec2::new(self.x as f32, self.y as f32), self.yaw as f32)
    }

    pub fn from_glam(pose: &glamx::Pose2) -> Pose2 {
        Pose2::new(f64::from(pose.translation.x), f64::from(pose.translation.y), f64::from(pose.rotation.angle()))
    }
}

/// A rigid transform in space: a sensor mounted on the robot, in the map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose3 {
    pub translation: [f64; 3],
    /// Rotation as a unit quaternion `[w, x, y, z]`.
    pub rotation_wxyz: [f64; 4],
}

impl Pose3 {
    /// The pose of a sensor mounted at `height_m` above the floor on a robot at `base`, looking
    /// along the robot's heading and pitched down by `tilt_down_rad`.
    pub fn sensor_on_robot(base: &Pose2, forward_m: f64, height_m: f64, tilt_down_rad: f64) -> Pose3 {
        let rot = nalgebra::UnitQuaternion::from_euler_angles(0.0, tilt_down_rad, base.yaw);
        let p = base.transform_point([forward_m, 0.0]);
        let q = rot.into_inner();
        Pose3 { translation: [p[0], p[1], height_m], rotation_wxyz: [q.w, q.i, q.j, q.k] }
    }

    pub fn to_nalgebra(&self) -> nalgebra::Isometry3<f64> {
        let [w, i, j, k] = self.rotation_wxyz;
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, i, j, k));
        let t = nalgebra::Translation3::new(self.translation[0], self.translation[1], self.translation[2]);
        nalgebra::Isometry3::from_parts(t, q)
    }

    /// Maps a direction given in the sensor frame (x forward, y left, z up) to the map frame.
    pub fn rotate_vector(&self, v: [f64; 3]) -> [f64; 3] {
        let r = self.to_nalgebra().rotation * nalgebra::Vector3::new(v[0], v[1], v[2]);
        [r.x, r.y, r.z]
    }

    /// The rotation as a row-major 3x3 matrix: `m[r][c]`, so that a sensor-frame direction `v`
    /// maps to the map-frame direction `m * v`. Computed once, it lets hot loops (one ray per
    /// pixel) rotate vectors without rebuilding a quaternion each time.
    pub fn rotation_matrix(&self) -> [[f64; 3]; 3] {
        let m = self.to_nalgebra().rotation.to_rotation_matrix();
        let m = m.matrix();
        [[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]]
    }

    /// Maps a point given in the sensor frame (x forward, y left, z up) to the map frame.
    pub fn transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        let r = self.rotate_vector(p);
        [r[0] + self.translation[0], r[1] + self.translation[1], r[2] + self.translation[2]]
    }

    pub fn to_glam(&self) -> glamx::Pose3 {
        let [w, i, j, k] = self.rotation_wxyz;
        let t = glamx::Vec3::new(self.translation[0] as f32, self.translation[1] as f32, self.translation[2] as f32);
        let r = glamx::Quat::from_xyzw(i as f32, j as f32, k as f32, w as f32).normalize();
        glamx::Pose3::from_parts(t, r)
    }
}

/// The distance between two points of the plane.
pub fn point_distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Wraps an angle to (-pi, pi].
pub fn normalize_angle(a: f64) -> f64 {
    if !a.is_finite() {
        return a;
    }
    let mut r = a % (2.0 * PI);
    if r <= -PI {
        r += 2.0 * PI;
    } else if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// Converts between a glam vector and a plain array, single precision.
pub fn vec3_to_glam(v: [f64; 3]) -> glamx::Vec3 {
    glamx::Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

pub fn vec2_to_glam(v: [f64; 2]) -> glamx::Vec2 {
    glamx::Vec2::new(v[0] as f32, v[1] as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &Pose2, b: &Pose2) -> bool {
        (a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9 && normalize_angle(a.yaw - b.yaw).abs() < 1e-9
    }

    #[test]
    fn between_then_compose_returns_the_target() {
        let a = Pose2::new(1.0, -2.0, 2.9);
        let b = Pose2::new(-3.0, 0.5, -2.8);
        assert!(close(&a.compose(&a.between(&b)), &b));
        assert!(close(&a.compose(&a.inverse()), &Pose2::IDENTITY));
    }

    #[test]
    fn point_distance_is_euclidean() {
        assert!((point_distance([0.0, 0.0], [3.0, 4.0]) - 5.0).abs() < 1e-12);
        assert_eq!(point_distance([1.0, -2.0], [1.0, -2.0]), 0.0);
    }

    #[test]
    fn normalize_angle_wraps_into_half_open_interval() {
        assert!((normalize_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((normalize_angle(-PI) - PI).abs() < 1e-12);
        assert!((normalize_angle(0.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn nalgebra_and_glam_round_trip() {
        let a = Pose2::new(1.5, 2.5, -1.0);
        assert!(close(&Pose2::from_isometry(&a.to_isometry()), &a));
        let g = Pose2::from_glam(&a.to_glam());
        assert!((g.x - a.x).abs() < 1e-5 && (g.yaw - a.yaw).abs() < 1e-5);
    }

    #[test]
    fn rotation_matrix_agrees_with_rotate_vector_and_transform_point() {
        let cam = Pose3::sensor_on_robot(&Pose2::new(1.0, 2.0, 0.7), 0.1, 1.2, 0.35);
        let m = cam.rotation_matrix();
        let v = [0.3, -0.8, 0.5];
        let r = cam.rotate_vector(v);
        for (row, r_i) in m.iter().zip(r) {
            let mv = row[0] * v[0] + row[1] * v[1] + row[2] * v[2];
            assert!((mv - r_i).abs() < 1e-12, "{m:?} {r:?}");
        }
        let p = cam.transform_point(v);
        for i in 0..3 {
            assert!((p[i] - (r[i] + cam.translation[i])).abs() < 1e-12);
        }
        let origin = cam.transform_point([0.0; 3]);
        assert!((origin[2] - 1.2).abs() < 1e-12 && (origin[0] - (1.0 + 0.1 * 0.7f64.cos())).abs() < 1e-12);
    }

    #[test]
    fn tilted_sensor_looks_forward_and_down() {
        let base = Pose2::new(0.0, 0.0, PI / 2.0);
        let cam = Pose3::sensor_on_robot(&base, 0.0, 1.2, 0.3);
        let d = cam.rotate_vector([1.0, 0.0, 0.0]);
        assert!(d[0].abs() < 1e-9, "{d:?}");
        assert!(d[1] > 0.9 && d[2] < -0.2, "{d:?}");
    }
}
