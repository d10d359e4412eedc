//! Exploration targets across re-solves: which frontier the robot is heading for, when it gives
//! one up for another, and how often it comes back to one it gave up (issue 18: on a large floor
//! the robot drove a corridor back and forth between two frontiers).
//!
//! - The **exploration target** is the first exploration viewpoint of the tour: in the
//!   sequential strategies while exploring that is the navigator's target; in the integrated ones
//!   the robot may visit coverage or verification viewpoints on the way to it.
//! - A **goal** is an exploration target's identity across viewpoint-set updates. The generator
//!   moves a frontier's viewpoint a little as the map grows and gives it a new id when it
//!   regenerates V_e, so a viewpoint is the same goal as an earlier one when it has that goal's
//!   id, or lies within [`GoalTracker::match_m`] of the goal's last position (the nearest such
//!   goal). A goal that was reached or dropped as unreachable is **settled** and matches nothing
//!   again: a frontier offered later at that place is a new goal.
//! - A **switch** is a re-solve whose exploration target is another goal than before. The goal
//!   switched away from is **abandoned** unless it was settled. The generator offers one V_e (the
//!   closest frontier), so an abandoned goal is no longer offered either: its frontier may have
//!   closed on the way, or another frontier came closer.
//! - A goal is **re-chosen** when it becomes the exploration target again after it was abandoned.
//!   The mission's figure is the largest number of times any one goal was re-chosen.

use crate::strategy::{Candidate, ViewpointKind};
use serde::{Deserialize, Serialize};
use vantage_geometry::point_distance;

/// The mission's exploration-target figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SwitchCounts {
    /// Exploration targets chosen that differ from the previous one (the first is no switch).
    pub n_switches: u32,
    /// Switches away from a goal that was neither reached nor dropped.
    pub n_abandoned: u32,
    /// Goals chosen again after being abandoned, summed over goals.
    pub n_rechosen: u32,
    /// The largest number of times one goal was chosen again after being abandoned.
    pub max_rechosen: u32,
}

/// What became of the previous goal at a switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Previous {
    /// There was none: the mission's first exploration target.
    None,
    /// Reached or dropped as unreachable.
    Settled,
    /// Neither: given up for the new one.
    Abandoned,
}

/// One switch, for the log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Switch {
    /// The previous goal's number and last position, if there was one.
    pub from: Option<(u32, [f64; 2])>,
    pub previous: Previous,
    /// The new goal's number (goals are numbered from 1 in the order they were first chosen) and
    /// the viewpoint that is the target now.
    pub to: u32,
    pub id: u32,
    pub position: [f64; 2],
    /// How many times the new goal has been re-chosen after being abandoned, this time included
    /// (0 when it was not abandoned before).
    pub rechosen: u32,
}

#[derive(Debug, Clone, PartialEq)]
struct Goal {
    id: u32,
    position: [f64; 2],
    settled: bool,
    /// Abandoned, and not chosen since.
    abandoned: bool,
    rechosen: u32,
}

/// Tracks the goals of one mission (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct GoalTracker {
    /// A viewpoint within this distance of a goal's last position is that goal, metres.
    pub match_m: f64,
    goals: Vec<Goal>,
    current: Option<usize>,
    counts: SwitchCounts,
}

impl GoalTracker {
    pub fn new(match_m: f64) -> GoalTracker {
        GoalTracker { match_m, goals: Vec::new(), current: None, counts: SwitchCounts::default() }
    }

    pub fn counts(&self) -> SwitchCounts {
        self.counts
    }

    /// The current goal's number and its last position, unless it is settled.
    pub fn current(&self) -> Option<(u32, [f64; 2])> {
        let k = self.current?;
        let g = &self.goals[k];
        (!g.settled).then_some((k as u32 + 1, g.position))
    }

    /// True when `c` is the current, unsettled goal.
    pub fn is_current(&self, c: &Candidate) -> bool {
        self.current.is_some_and(|k| !self.goals[k].settled && self.matches(&self.goals[k], c))
    }

    fn matches(&self, g: &Goal, c: &Candidate) -> bool {
        c.kind == ViewpointKind::Exploration && (c.id == g.id || point_distance(c.position, g.position) <= self.match_m)
    }

    /// The unsettled goal `c` is: the current one if it matches, else one with its id, else the
    /// nearest within the tolerance.
    fn find(&self, c: &Candidate) -> Option<usize> {
        if let Some(k) = self.current.filter(|&k| !self.goals[k].settled && self.matches(&self.goals[k], c)) {
            return Some(k);
        }
        let open = || self.goals.iter().enumerate().filter(|(_, g)| !g.settled);
        if let Some((k, _)) = open().find(|(_, g)| g.id == c.id) {
            return Some(k);
        }
        open()
            .map(|(k, g)| (k, point_distance(c.position, g.position)))
            .filter(|(_, d)| *d <= self.match_m)
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .map(|(k, _)| k)
    }

    /// After a re-solve: `target` is the tour's first exploration viewpoint (`None` when the
    /// tour has none, which keeps the current goal). Returns the switch, if the target is another
    /// goal than before.
    pub fn observe(&mut self, target: Option<&Candidate>) -> Option<Switch> {
        let c = target?;
        let found = self.find(c);
        if let Some(k) = found {
            let g = &mut self.goals[k];
            g.id = c.id;
            g.position = c.position;
            if self.current == Some(k) {
                return None;
            }
        }
        let to = found.unwrap_or_else(|| {
            self.goals.push(Goal { id: c.id, position: c.position, settled: false, abandoned: false, rechosen: 0 });
            self.goals.len() - 1
        });
        let previous = match self.current {
            None => Previous::None,
            Some(k) if self.goals[k].settled => Previous::Settled,
            Some(k) => {
                self.goals[k].abandoned = true;
                self.counts.n_abandoned += 1;
                Previous::Abandoned
            }
        };
        let from = self.current.map(|k| (k as u32 + 1, self.goals[k].position));
        self.counts.n_switches += u32::from(from.is_some());
        let g = &mut self.goals[to];
        if g.abandoned {
            g.abandoned = false;
            g.rechosen += 1;
            self.counts.n_rechosen += 1;
            self.counts.max_rechosen = self.counts.max_rechosen.max(g.rechosen);
        }
        let rechosen = g.rechosen;
        self.current = Some(to);
        Some(Switch { from, previous, to: to as u32 + 1, id: c.id, position: c.position, rechosen })
    }

    /// An exploration viewpoint was reached or dropped as unreachable: the goal it is (if any)
    /// is settled.
    pub fn settle(&mut self, c: &Candidate) {
        if let Some(k) = self.find(c) {
            self.goals[k].settled = true;
            self.goals[k].abandoned = false;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frontier(id: u32, x: f64) -> Candidate {
        Candidate {
            id,
            kind: ViewpointKind::Exploration,
            position: [x, 0.0],
            headings_rad: vec![0.0],
            tilts_down_rad: vec![0.0],
            object_ids: vec![],
        }
    }

    #[test]
    fn a_goal_keeps_its_identity_under_a_new_id_nearby() {
        let mut t = GoalTracker::new(1.0);
        let first = t.observe(Some(&frontier(1, 10.0))).unwrap();
        assert_eq!((first.previous, first.to), (Previous::None, 1));
        // Regenerated: a new id 0.6 m away is the same goal, and so is its old id far away.
        assert_eq!(t.observe(Some(&frontier(7, 10.6))), None);
        assert_eq!(t.observe(Some(&frontier(7, 14.0))), None);
        assert_eq!(t.current(), Some((1, [14.0, 0.0])));
        assert_eq!(t.counts(), SwitchCounts::default());
    }

    #[test]
    fn alternating_between_two_goals_counts_each_return() {
        let mut t = GoalTracker::new(1.0);
        let both = [frontier(1, -13.5), frontier(2, 13.5)];
        let mut log = Vec::new();
        for k in 0..7 {
            // The generator renews the ids; the positions make the goals.
            let mut c = both[k % 2].clone();
            c.id = 10 + k as u32;
            let s = t.observe(Some(&c)).unwrap();
            log.push((s.to, s.previous, s.rechosen));
        }
        use Previous::{Abandoned, None as First};
        assert_eq!(
            log,
            [
                (1, First, 0),
                (2, Abandoned, 0),
                (1, Abandoned, 1),
                (2, Abandoned, 1),
                (1, Abandoned, 2),
                (2, Abandoned, 2),
                (1, Abandoned, 3)
            ]
        );
        assert_eq!(t.counts(), SwitchCounts { n_switches: 6, n_abandoned: 6, n_rechosen: 5, max_rechosen: 3 });
    }

    #[test]
    fn a_reached_goal_is_not_abandoned_and_matches_nothing_again() {
        let mut t = GoalTracker::new(1.0);
        t.observe(Some(&frontier(1, 5.0)));
        t.settle(&frontier(1, 5.2));
        assert_eq!(t.current(), None);
        let s = t.observe(Some(&frontier(2, 9.0))).unwrap();
        assert_eq!((s.previous, s.from), (Previous::Settled, Some((1, [5.0, 0.0]))));
        // A frontier where goal 1 was is a new goal; goal 2 was abandoned for it.
        let s = t.observe(Some(&frontier(3, 5.0))).unwrap();
        assert_eq!((s.to, s.previous, s.rechosen), (3, Previous::Abandoned, 0));
        // Back to goal 2 (re-chosen once); goal 2 dropped; a frontier there is new again.
        let s = t.observe(Some(&frontier(4, 9.3))).unwrap();
        assert_eq!((s.to, s.rechosen), (2, 1));
        t.settle(&frontier(4, 9.3));
        let s = t.observe(Some(&frontier(5, 9.3))).unwrap();
        assert_eq!((s.to, s.previous, s.rechosen), (4, Previous::Settled, 0));
        assert_eq!(t.counts(), SwitchCounts { n_switches: 4, n_abandoned: 2, n_rechosen: 1, max_rechosen: 1 });
    }

    #[test]
    fn a_tour_without_a_frontier_keeps_the_goal() {
        let mut t = GoalTracker::new(1.0);
        t.observe(Some(&frontier(1, 5.0)));
        assert_eq!(t.observe(None), None);
        assert_eq!(t.observe(Some(&frontier(1, 5.0))), None);
        assert_eq!(t.counts().n_switches, 0);
    }
}
