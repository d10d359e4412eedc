//! Golden scenario: the generator's inputs recorded from a lockstep mission (`int`, seed 6, on
//! `tests/envs/two_rooms.toml`), replayed through a new [`Generator`]: every step must return
//! what the process published then. A change of the generator's behaviour fails here first;
//! when it is deliberate, record the stream again (see `tests/streams/README.md`).
#![allow(clippy::unwrap_used)]

use vantage_viewpoints::{Generator, Recorded, STREAM, STREAM_VERSION, ViewpointKind};

#[test]
fn two_rooms_mission_replays_step_for_step() {
    let path = vantage_tests::recorded_stream("two_rooms_int_s6.viewpoints.stream");
    let records: Vec<Recorded> = vantage_record::read_stream(&path, STREAM, STREAM_VERSION).unwrap();
    let Some(Recorded::Config { config, robot }) = records.first() else {
        panic!("{}: no configuration first", path.display())
    };
    let mut cfg = config.clone();
    cfg.apply_robot(robot);
    let mut generator = Generator::new(&cfg).unwrap();
    let (mut n_published, mut last) = (0, None);
    let mut kinds_seen = [false; 3];
    for (k, record) in records[1..].iter().enumerate() {
        let Recorded::Step { input, output } = record else { panic!("record {} is not a step", k + 1) };
        let replayed = generator.step(input).unwrap();
        assert_eq!(&replayed, output, "step {k} at t = {:.2} s differs", input.time_s);
        if let Some(sets) = &replayed.sets {
            n_published += 1;
            for v in &sets.viewpoints {
                kinds_seen[v.kind.index()] = true;
            }
            last = Some(sets.clone());
        }
    }
    // The mission went through all three kinds and ended with everything done.
    assert!(n_published > 10, "{n_published} publications");
    assert_eq!(kinds_seen, [true; 3], "exploration, coverage and verification viewpoints all appeared");
    let last = last.unwrap();
    assert!(last.exploration_complete && last.coverage_complete && last.verification_complete, "{last:?}");
    assert!(last.viewpoints.iter().all(|v| v.kind != ViewpointKind::Exploration));
    assert!(last.n_targets_covered > 0 && last.n_targets_covered <= last.n_targets_coverable, "{last:?}");
}
