//! Stall detection in lockstep: the launcher watches the acknowledgements and names the stage
//! that holds the clock when no tick has completed for `--stall-timeout` seconds of wall time.
//!
//! A tick completes when every participant has acknowledged it. When the lowest tick that every
//! participant has acknowledged has not advanced for the timeout, the participants still at that
//! tick hold the clock; when every participant is there, nobody received the next tick and the
//! simulator, which publishes it, is the one stalled.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use vantage_msg::SIM_STAGE_ID;

/// What a stall looks like: the tick that did not complete, who did not acknowledge it, and for
/// how long the clock has waited.
#[derive(Debug, Clone, PartialEq)]
pub struct Stall {
    pub tick: u64,
    /// Stage ids; [`SIM_STAGE_ID`] when the next tick was never published.
    pub waiting_for: Vec<u32>,
    pub waited: Duration,
}

#[derive(Debug, Clone)]
pub struct StallWatch {
    participants: Vec<u32>,
    timeout: Duration,
    /// The lowest tick acknowledged by every participant, and since when.
    completed: Option<Option<u64>>,
    since: Instant,
}

impl StallWatch {
    pub fn new(participants: &[u32], timeout: Duration, now: Instant) -> StallWatch {
        StallWatch { participants: participants.to_vec(), timeout, completed: None, since: now }
    }

    /// Checks the last tick each stage acknowledged (`None`: none yet) at `now`.
    pub fn check(&mut self, last_done: &BTreeMap<u32, Option<u64>>, now: Instant) -> Option<Stall> {
        let done = |id: &u32| last_done.get(id).copied().flatten();
        let completed = self.participants.iter().map(done).min().flatten();
        if self.completed != Some(completed) {
            self.completed = Some(completed);
            self.since = now;
            return None;
        }
        let waited = now.duration_since(self.since);
        if waited < self.timeout || self.participants.is_empty() {
            return None;
        }
        let behind: Vec<u32> = self.participants.iter().copied().filter(|id| done(id) == completed).collect();
        let all_behind = behind.len() == self.participants.len();
        Some(Stall {
            tick: completed.map_or(0, |t| t + 1),
            waiting_for: if all_behind { vec![SIM_STAGE_ID] } else { behind },
            waited,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn done(pairs: &[(u32, Option<u64>)]) -> BTreeMap<u32, Option<u64>> {
        pairs.iter().copied().collect()
    }

    #[test]
    fn the_stage_behind_is_named_once_the_tick_has_waited_the_timeout() {
        let t0 = Instant::now();
        let mut watch = StallWatch::new(&[1, 2, 63], Duration::from_secs(10), t0);
        let stuck = done(&[(1, Some(41)), (2, Some(40)), (63, Some(41))]);
        assert_eq!(watch.check(&stuck, t0), None);
        assert_eq!(watch.check(&stuck, t0 + Duration::from_secs(9)), None);
        let stall = watch.check(&stuck, t0 + Duration::from_secs(11)).expect("a stall");
        assert_eq!((stall.tick, stall.waiting_for), (41, vec![2]));
        assert_eq!(stall.waited, Duration::from_secs(11));
    }

    #[test]
    fn progress_restarts_the_wait() {
        let t0 = Instant::now();
        let mut watch = StallWatch::new(&[1, 2], Duration::from_secs(10), t0);
        assert_eq!(watch.check(&done(&[(1, Some(5)), (2, Some(5))]), t0), None);
        let later = t0 + Duration::from_secs(9);
        assert_eq!(watch.check(&done(&[(1, Some(6)), (2, Some(6))]), later), None);
        assert_eq!(watch.check(&done(&[(1, Some(6)), (2, Some(6))]), later + Duration::from_secs(9)), None);
    }

    #[test]
    fn when_everybody_waits_the_simulator_is_stalled() {
        let t0 = Instant::now();
        let mut watch = StallWatch::new(&[1, 2], Duration::from_secs(1), t0);
        let all = done(&[(1, Some(7)), (2, Some(7))]);
        watch.check(&all, t0);
        let stall = watch.check(&all, t0 + Duration::from_secs(2)).expect("a stall");
        assert_eq!((stall.tick, stall.waiting_for), (8, vec![SIM_STAGE_ID]));
    }

    #[test]
    fn a_stage_that_never_acknowledged_holds_the_first_tick() {
        let t0 = Instant::now();
        let mut watch = StallWatch::new(&[1, 2], Duration::from_secs(1), t0);
        let first = done(&[(1, Some(0))]);
        watch.check(&first, t0);
        let stall = watch.check(&first, t0 + Duration::from_secs(2)).expect("a stall");
        assert_eq!((stall.tick, stall.waiting_for), (0, vec![2]));
    }
}
