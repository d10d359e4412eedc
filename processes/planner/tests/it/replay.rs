//! Golden scenario: the planner's inputs recorded from a lockstep mission (`int`, seed 6, on
//! `tests/envs/two_rooms.toml`, the mission the viewpoint stream comes from), replayed through a
//! new [`Session`]: every step must return what the process published and logged then. A change
//! of the planner's behaviour fails here first; when it is deliberate, record the stream again
//! (see `tests/streams/README.md`).
#![allow(clippy::unwrap_used)]

use vantage_planner::{Event, Recorded, STREAM, STREAM_VERSION, Session, Termination, ViewpointKind};

#[test]
fn two_rooms_mission_replays_step_for_step() {
    let path = vantage_tests::recorded_stream("two_rooms_int_s6.planner.stream");
    let records: Vec<Recorded> = vantage_record::read_stream(&path, STREAM, STREAM_VERSION).unwrap();
    let Some(Recorded::Config { config, robot }) = records.first() else {
        panic!("{}: no configuration first", path.display())
    };
    let mut cfg = config.clone();
    cfg.apply_robot(robot);
    let mut session = Session::new(&cfg);
    let (mut n_grids, mut last) = (0, None);
    let (mut kinds_chosen, mut kinds_planned) = ([false; 3], [false; 3]);
    let mut ended = Vec::new();
    for (k, record) in records[1..].iter().enumerate() {
        let Recorded::Step { input, output } = record else { panic!("record {} is not a step", k + 1) };
        let replayed = session.step(input);
        assert_eq!(&replayed, output, "step {k} at t = {:.2} s differs", input.time_s);
        n_grids += usize::from(input.grid.is_some());
        for event in &replayed.events {
            match event {
                Event::TargetChosen { kind, .. } => kinds_chosen[kind.index()] = true,
                Event::MissionOver { termination, completed } => ended.push((*termination, *completed)),
                Event::NoReachableTarget { .. } | Event::ExplorationTargetSwitched(_) => {}
            }
        }
        if let Some(out) = replayed.planner {
            for c in &out.tour {
                kinds_planned[c.kind.index()] = true;
            }
            last = Some(out);
        }
    }
    // The map grew during the mission; viewpoints of every kind were in a tour, exploration and
    // coverage ones became targets (in this mission the generator settles both verification
    // viewpoints from where the robot is, within half a second, before one is the target); the
    // mission ended once, completed.
    assert!(n_grids > 10, "{n_grids} maps");
    assert_eq!(kinds_planned, [true; 3], "exploration, coverage and verification viewpoints were all planned");
    assert_eq!(kinds_chosen[..2], [true; 2], "exploration and coverage targets were chosen");
    assert_eq!(ended, [(Termination::Completed, true)], "the mission ended once, completed");
    let last = last.unwrap();
    assert!(last.done && last.completed && last.target.is_none() && last.tour.is_empty(), "{last:?}");
    let counters = last.counters;
    assert!(counters.n_reached[ViewpointKind::Coverage.index()] > 0 && counters.n_dropped == 0, "{counters:?}");
    assert_eq!(counters.n_replans, counters.n_replans_by_trigger.iter().sum::<u32>(), "{counters:?}");
}
