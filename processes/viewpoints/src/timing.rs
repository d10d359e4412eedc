//! When each viewpoint set is regenerated (paper 4.3 and 5.3), as a pure state machine.
//!
//! - V_e on every grid update.
//! - V_c when the known free area has grown by more than th_f since the last V_c generation,
//!   or when exploration becomes complete (on the transition, once per completion: a complete
//!   map does not change enough to need a new V_c at every update; if a frontier reappears and
//!   is explored, completion fires again). The first generation happens once the free area
//!   exceeds th_f, as the baseline starts at zero.
//! - Between those, while exploring, V_c is extended (not regenerated) when the free area grew by
//!   more than `incremental_growth_m2` since the last V_c generation of either kind (not in the
//!   paper; off when 0): the newly mapped targets get viewpoints while the robot is near them.
//! - V_v whenever a low-confidence object id that was never seen before is reported.

use std::collections::BTreeSet;
use vantage_vocab::ViewpointTriggers;

/// The triggers that regenerate V_c.
pub const COVERAGE_TRIGGERS: ViewpointTriggers =
    ViewpointTriggers::FREE_AREA_GROWTH.union(ViewpointTriggers::EXPLORATION_COMPLETE);

/// The regeneration timing.
#[derive(Debug, Clone, PartialEq)]
pub struct Regenerator {
    free_area_growth_m2: f64,
    recompletion_growth_m2: f64,
    incremental_growth_m2: f64,
    /// Exploration was complete at least once.
    completed_once: bool,
    area_at_last_coverage_m2: f64,
    /// The free area at the last V_c generation or extension.
    area_at_last_extension_m2: f64,
    exploration_complete: bool,
    seen_objects: BTreeSet<u32>,
    n_coverage_generations: u64,
}

impl Regenerator {
    /// With th_f from the configuration.
    pub fn from_config(cfg: &crate::ViewpointConfig) -> Regenerator {
        Regenerator::new(cfg.free_area_growth_m2, cfg.recompletion_growth_m2)
            .with_incremental_growth(cfg.incremental_growth_m2)
    }

    /// Without extensions.
    pub fn new(free_area_growth_m2: f64, recompletion_growth_m2: f64) -> Regenerator {
        Regenerator {
            free_area_growth_m2,
            recompletion_growth_m2,
            incremental_growth_m2: 0.0,
            completed_once: false,
            area_at_last_coverage_m2: 0.0,
            area_at_last_extension_m2: 0.0,
            exploration_complete: false,
            seen_objects: BTreeSet::new(),
            n_coverage_generations: 0,
        }
    }

    /// V_c is extended after this much growth while exploring (0: never).
    pub fn with_incremental_growth(self, incremental_growth_m2: f64) -> Regenerator {
        Regenerator { incremental_growth_m2, ..self }
    }

    /// A new grid: V_e always; V_c when the free area grew by more than th_f since the last V_c
    /// generation or exploration has just become complete: the first time, and afterwards only
    /// when the free area grew by more than `recompletion_growth_m2` since the last generation.
    /// A fired V_c trigger records the area as the new baseline. Otherwise, while exploring,
    /// V_c is extended when the area grew by more than the incremental growth since the last
    /// generation or extension.
    pub fn on_grid_update(&mut self, free_area_m2: f64, exploration_complete: bool) -> ViewpointTriggers {
        let mut bits = ViewpointTriggers::GRID_UPDATE;
        let growth = free_area_m2 - self.area_at_last_coverage_m2;
        if growth > self.free_area_growth_m2 {
            bits |= ViewpointTriggers::FREE_AREA_GROWTH;
        }
        if exploration_complete
            && !self.exploration_complete
            && (!self.completed_once || growth > self.recompletion_growth_m2)
        {
            bits |= ViewpointTriggers::EXPLORATION_COMPLETE;
        }
        self.completed_once |= exploration_complete;
        self.exploration_complete = exploration_complete;
        if bits == ViewpointTriggers::GRID_UPDATE
            && !exploration_complete
            && self.incremental_growth_m2 > 0.0
            && free_area_m2 - self.area_at_last_extension_m2 > self.incremental_growth_m2
        {
            bits |= ViewpointTriggers::NEW_AREA;
        }
        let fired = bits;
        if fired.intersects(COVERAGE_TRIGGERS) {
            self.area_at_last_coverage_m2 = free_area_m2;
            self.n_coverage_generations += 1;
        }
        if fired.intersects(COVERAGE_TRIGGERS.union(ViewpointTriggers::NEW_AREA)) {
            self.area_at_last_extension_m2 = free_area_m2;
        }
        fired
    }

    /// The current low-confidence objects: V_v when any id was not reported before.
    pub fn on_objects(&mut self, low_confidence_ids: &[u32]) -> ViewpointTriggers {
        let mut new = false;
        for &id in low_confidence_ids {
            new |= self.seen_objects.insert(id);
        }
        if new { ViewpointTriggers::NEW_LOW_CONFIDENCE_OBJECT } else { ViewpointTriggers::EMPTY }
    }

    /// The free area at the last V_c generation.
    pub fn area_at_last_coverage_m2(&self) -> f64 {
        self.area_at_last_coverage_m2
    }

    pub fn n_coverage_generations(&self) -> u64 {
        self.n_coverage_generations
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coverage_is_extended_between_generations_while_exploring() {
        let mut r = Regenerator::new(100.0, 5.0).with_incremental_growth(25.0);
        assert!(!r.on_grid_update(25.0, false).contains(ViewpointTriggers::NEW_AREA), "exactly 25 m² is not more");
        let t = r.on_grid_update(26.0, false);
        assert_eq!(t, ViewpointTriggers::GRID_UPDATE | ViewpointTriggers::NEW_AREA);
        assert!(!t.intersects(COVERAGE_TRIGGERS));
        assert!(
            !r.on_grid_update(50.0, false).contains(ViewpointTriggers::NEW_AREA),
            "growth counts from the last extension"
        );
        assert!(r.on_grid_update(52.0, false).contains(ViewpointTriggers::NEW_AREA));
        let t = r.on_grid_update(101.0, false);
        assert_eq!(t, ViewpointTriggers::GRID_UPDATE | ViewpointTriggers::FREE_AREA_GROWTH, "a generation, not both");
        assert!(
            !r.on_grid_update(120.0, false).contains(ViewpointTriggers::NEW_AREA),
            "a generation is a new baseline too"
        );
        let t = r.on_grid_update(140.0, true);
        assert_eq!(t, ViewpointTriggers::GRID_UPDATE | ViewpointTriggers::EXPLORATION_COMPLETE);
        assert!(
            !r.on_grid_update(170.0, true).contains(ViewpointTriggers::NEW_AREA),
            "not once exploration is complete"
        );
        assert_eq!(r.n_coverage_generations(), 2);
        let mut off = Regenerator::new(100.0, 5.0);
        assert!(!off.on_grid_update(60.0, false).contains(ViewpointTriggers::NEW_AREA), "off by default");
    }

    #[test]
    fn coverage_regenerates_after_more_than_th_f_of_growth_and_on_completion() {
        let mut r = Regenerator::new(100.0, 5.0);
        let t = r.on_grid_update(40.0, false);
        assert_eq!(t, ViewpointTriggers::GRID_UPDATE);
        assert!(t.contains(ViewpointTriggers::GRID_UPDATE) && !t.intersects(COVERAGE_TRIGGERS));
        assert!(!r.on_grid_update(100.0, false).intersects(COVERAGE_TRIGGERS), "exactly th_f is not more than th_f");
        let t = r.on_grid_update(100.5, false);
        assert!(t.contains(ViewpointTriggers::FREE_AREA_GROWTH | ViewpointTriggers::GRID_UPDATE));
        assert_eq!(r.area_at_last_coverage_m2(), 100.5);
        assert!(
            !r.on_grid_update(190.0, false).intersects(COVERAGE_TRIGGERS),
            "growth counts from the last generation"
        );
        assert!(r.on_grid_update(201.0, false).contains(ViewpointTriggers::FREE_AREA_GROWTH));
        let t = r.on_grid_update(205.0, true);
        assert_eq!(t, ViewpointTriggers::GRID_UPDATE | ViewpointTriggers::EXPLORATION_COMPLETE);
        assert_eq!(r.area_at_last_coverage_m2(), 205.0);
        assert!(!r.on_grid_update(206.0, true).intersects(COVERAGE_TRIGGERS), "once per completion");
        r.on_grid_update(206.0, false);
        assert!(
            !r.on_grid_update(209.0, true).intersects(COVERAGE_TRIGGERS),
            "a frontier that flickered shut again: 4 m² of growth"
        );
        r.on_grid_update(209.0, false);
        assert!(
            r.on_grid_update(211.0, true).contains(ViewpointTriggers::EXPLORATION_COMPLETE),
            "completed again after 6 m²"
        );
        assert_eq!(r.n_coverage_generations(), 4);
    }

    #[test]
    fn verification_regenerates_on_every_new_low_confidence_object() {
        let mut r = Regenerator::new(100.0, 5.0);
        assert!(r.on_objects(&[]).is_empty());
        assert!(r.on_objects(&[3, 5]).contains(ViewpointTriggers::NEW_LOW_CONFIDENCE_OBJECT));
        assert!(r.on_objects(&[5, 3]).is_empty());
        assert!(r.on_objects(&[5]).is_empty(), "a verified object leaving is not new");
        assert_eq!(r.on_objects(&[5, 9]), ViewpointTriggers::NEW_LOW_CONFIDENCE_OBJECT);
    }
}
