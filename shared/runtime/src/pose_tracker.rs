//! The robot's estimated pose at any recent stamp: the newest estimate moved by the odometry
//! between its stamp and the one asked for (the usual map-odom correction). Estimates arrive a
//! tick or more after the data they were computed from; odometry arrives every tick.

use std::collections::VecDeque;
use vantage_geometry::Pose2;

#[derive(Debug, Clone)]
pub struct PoseTracker {
    odometry: VecDeque<(u64, Pose2)>,
    capacity: usize,
    estimate: Option<(u64, Pose2)>,
}

impl PoseTracker {
    /// Keeps the last `capacity` odometry poses (200 is 10 s at 20 Hz).
    pub fn new(capacity: usize) -> PoseTracker {
        PoseTracker { odometry: VecDeque::with_capacity(capacity), capacity: capacity.max(1), estimate: None }
    }

    pub fn add_odometry(&mut self, stamp_ns: u64, pose: Pose2) {
        if self.odometry.len() == self.capacity {
            self.odometry.pop_front();
        }
        self.odometry.push_back((stamp_ns, pose));
    }

    pub fn set_estimate(&mut self, stamp_ns: u64, pose: Pose2) {
        self.estimate = Some((stamp_ns, pose));
    }

    /// The odometry pose recorded at exactly this stamp.
    pub fn odometry_at(&self, stamp_ns: u64) -> Option<Pose2> {
        let i = self.odometry.partition_point(|(s, _)| *s < stamp_ns);
        self.odometry.get(i).filter(|(s, _)| *s == stamp_ns).map(|(_, p)| *p)
    }

    /// The pose at `stamp_ns`: the estimate moved by the odometry from its stamp to this one;
    /// the bare estimate when the odometry of either stamp is missing; `None` before any estimate.
    pub fn pose_at(&self, stamp_ns: u64) -> Option<Pose2> {
        let (est_stamp, est) = self.estimate?;
        match (self.odometry_at(est_stamp), self.odometry_at(stamp_ns)) {
            (Some(then), Some(now)) => Some(est.compose(&then.between(&now))),
            _ => Some(est),
        }
    }

    /// The pose at the newest odometry stamp.
    pub fn pose_now(&self) -> Option<Pose2> {
        match self.odometry.back() {
            Some((stamp, _)) => self.pose_at(*stamp),
            None => self.estimate.map(|(_, p)| p),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_old_estimate_is_moved_by_the_odometry_since_its_stamp() {
        let mut t = PoseTracker::new(10);
        assert_eq!(t.pose_now(), None);
        // Odometry drifted: it says y = 0.1 where the estimate says y = 0.
        for i in 0..5u64 {
            t.add_odometry(i, Pose2::new(i as f64 * 0.1, 0.1, 0.0));
        }
        t.set_estimate(2, Pose2::new(0.2, 0.0, 0.0));
        let now = t.pose_now().expect("pose");
        assert!((now.x - 0.4).abs() < 1e-12 && now.y.abs() < 1e-12, "{now:?}");
        let earlier = t.pose_at(1).expect("pose");
        assert!((earlier.x - 0.1).abs() < 1e-12, "{earlier:?}");
        // A stamp without odometry gives the bare estimate.
        assert_eq!(t.pose_at(99), Some(Pose2::new(0.2, 0.0, 0.0)));
    }

    #[test]
    fn a_rotated_estimate_carries_the_motion_in_its_own_frame() {
        let mut t = PoseTracker::new(4);
        t.add_odometry(0, Pose2::new(0.0, 0.0, 0.0));
        t.add_odometry(1, Pose2::new(1.0, 0.0, 0.0));
        t.set_estimate(0, Pose2::new(5.0, 5.0, std::f64::consts::FRAC_PI_2));
        let p = t.pose_at(1).expect("pose");
        assert!((p.x - 5.0).abs() < 1e-12 && (p.y - 6.0).abs() < 1e-12, "{p:?}");
    }
}
