//! The lockstep protocol and the message round trip over real iceoryx2 shared memory, with one
//! thread per stage.
#![allow(clippy::unwrap_used)]

use std::thread;
use std::time::Duration;
use vantage_msg::services::{CMD_VEL, ODOMETRY};
use vantage_msg::*;
use vantage_runtime::{RunControl, Stage, StageArgs, cleanup_run, run_files};

fn args(prefix: &str, id: u32, name: &str) -> StageArgs {
    StageArgs {
        run_prefix: prefix.to_string(),
        stage_id: id,
        stage_name: name.to_string(),
        seed: 7,
        env: "A".into(),
        config: None,
        robot: None,
        out_dir: None,
        start_timeout_s: 20.0,
    }
}

fn prefix(test: &str) -> String {
    format!("vtest_{}_{}_", std::process::id(), test)
}

/// Removes a test's shared-memory files however the test ends.
struct Cleanup(String);

impl Drop for Cleanup {
    fn drop(&mut self) {
        cleanup_run(&self.0);
    }
}

const N_TICKS: u64 = 30;

#[test]
fn lockstep_delivers_other_stages_messages_one_tick_later_and_sim_messages_the_same_tick() {
    let prefix = prefix("lockstep");
    let _cleanup = Cleanup(prefix.clone());
    let mut control = RunControl::new(&prefix).unwrap();

    let p = prefix.clone();
    let sim = thread::spawn(move || {
        let mut stage = Stage::new_clock_owner(&args(&p, SIM_STAGE_ID, "sim")).unwrap();
        let mut odom = stage.output(&ODOMETRY).unwrap();
        stage.ready().unwrap();
        stage.wait_for_start().unwrap();
        for n in 0..=N_TICKS {
            let tick = stage.begin_tick(n, 50_000_000, n == N_TICKS);
            odom.publish(&tick, tick.woke_ns, |m| m.pose.x_m = n as f64).unwrap();
            stage.publish_tick(&tick).unwrap();
            stage.wait_for_acks(&tick).unwrap();
        }
        stage.finish(N_TICKS).unwrap();
    });

    let p = prefix.clone();
    let producer = thread::spawn(move || {
        let mut stage = Stage::new(&args(&p, 1, "producer")).unwrap();
        let mut cmd = stage.output(&CMD_VEL).unwrap();
        stage.ready().unwrap();
        loop {
            let tick = stage.next_tick().unwrap();
            // Take a little time, so that a consumer racing ahead would see nothing yet.
            thread::sleep(Duration::from_micros(200));
            cmd.publish(&tick, tick.woke_ns, |m| m.linear_mps = tick.tick as f64).unwrap();
            stage.tick_done(&tick).unwrap();
            if tick.shutdown {
                stage.finish(tick.tick).unwrap();
                return;
            }
        }
    });

    let p = prefix.clone();
    let consumer = thread::spawn(move || {
        let mut stage = Stage::new(&args(&p, 2, "consumer")).unwrap();
        let mut odom = stage.input(&ODOMETRY).unwrap();
        let mut cmd = stage.input(&CMD_VEL).unwrap();
        stage.ready().unwrap();
        let mut seen = Vec::new();
        loop {
            let tick = stage.next_tick().unwrap();
            let odoms: Vec<f64> = odom.take(&tick).unwrap().iter().map(|s| s.payload().pose.x_m).collect();
            let cmds: Vec<f64> = cmd.take(&tick).unwrap().iter().map(|s| s.payload().linear_mps).collect();
            seen.push((tick.tick, odoms, cmds));
            stage.tick_done(&tick).unwrap();
            if tick.shutdown {
                stage.finish(tick.tick).unwrap();
                return seen;
            }
        }
    });

    while !control.all_ready(&[0, 1, 2]) {
        control.poll().unwrap();
        thread::sleep(Duration::from_millis(5));
    }
    control.start(&[1, 2], true, 1.0).unwrap();
    sim.join().unwrap();
    producer.join().unwrap();
    let seen = consumer.join().unwrap();

    assert_eq!(seen.len() as u64, N_TICKS + 1);
    for (n, odoms, cmds) in &seen {
        assert_eq!(odoms, &vec![*n as f64], "tick {n}: the simulator's message of the same tick");
        let expected: Vec<f64> = if *n == 0 { vec![] } else { vec![(*n - 1) as f64] };
        assert_eq!(cmds, &expected, "tick {n}: the producer's message of the previous tick");
    }

    // Every stage's report arrives, with its message counts.
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while control.seen.values().filter(|s| s.report.is_some()).count() < 3 && std::time::Instant::now() < deadline {
        control.poll().unwrap();
        thread::sleep(Duration::from_millis(5));
    }
    let consumer_report = control.seen[&2].report.clone().expect("consumer report");
    let odom_in = consumer_report.inputs.iter().find(|i| i.service == ODOMETRY.name).unwrap();
    assert_eq!(odom_in.received, N_TICKS + 1);
    assert_eq!(consumer_report.ticks, N_TICKS + 1);
    let producer_report = control.seen[&1].report.clone().expect("producer report");
    assert_eq!(producer_report.outputs[0].published, N_TICKS + 1);
    assert!(producer_report.outputs[0].compute_time.p50_ns >= 200_000);

    drop(control);
    cleanup_run(&prefix);
    assert!(run_files(&prefix).is_empty(), "left behind: {:?}", run_files(&prefix));
}

/// Sends one message of a type with `fill` and checks it arrives equal, header included.
fn round_trip<T>(stage: &mut Stage, topic: &Topic<T>, fill: impl Fn(&mut T))
where
    T: std::fmt::Debug + ZeroCopySend + PlacementDefault + Message + PartialEq + Copy + 'static,
{
    let mut input = stage.input(topic).unwrap();
    let mut output = stage.output(topic).unwrap();
    let tick = stage.begin_tick(0, 50_000_000, false);
    output.publish(&tick, 11, &fill).unwrap();
    let received = input.take(&tick).unwrap();
    assert_eq!(received.len(), 1, "{}", topic.name);
    let got = received[0].payload();
    assert_eq!(got.header().source_ns, 11);
    assert_eq!(got.header().stage_id, SIM_STAGE_ID);
    assert!(got.header().publish_ns >= got.header().compute_start_ns);
    // Compare with a second message built the same way, ignoring the header.
    output.publish(&tick, 11, &fill).unwrap();
    let again = input.take(&tick).unwrap();
    let mut a = *got;
    let mut b = *again[0].payload();
    *a.header_mut() = Header::default();
    *b.header_mut() = Header::default();
    assert!(a == b, "{} did not round-trip", topic.name);
}

#[test]
fn every_message_type_round_trips_through_shared_memory() {
    // Large messages are copied onto the stack for the comparison: give the thread room.
    thread::Builder::new().stack_size(64 << 20).spawn(round_trip_all).unwrap().join().unwrap();
}

fn round_trip_all() {
    use vantage_msg::services::*;
    let prefix = prefix("roundtrip");
    let _cleanup = Cleanup(prefix.clone());
    // The clock owner's stage id is 0, so its own messages are ready in the tick they are sent.
    let mut stage = Stage::new_clock_owner(&args(&prefix, SIM_STAGE_ID, "roundtrip")).unwrap();
    round_trip(&mut stage, &CMD_VEL, |m| m.angular_radps = -0.5);
    round_trip(&mut stage, &ODOMETRY, |m| m.pose = Pose2Msg { x_m: 1.0, y_m: 2.0, yaw_rad: 3.0 });
    round_trip(&mut stage, &GROUND_TRUTH, |m| m.collisions_total = 4);
    round_trip(&mut stage, &CONTACT, |m| m.collisions_total = 5);
    round_trip(&mut stage, &SCAN, |m| {
        m.n_beams = 720;
        m.ranges_m[719] = f32::INFINITY;
        m.ranges_m[3] = 2.5;
    });
    round_trip(&mut stage, &DEPTH, |m| {
        m.width = 160;
        m.height = 120;
        m.depth_m[160 * 120 - 1] = 4.25;
        m.instance[77] = 9;
        m.instance_class[9] = 58;
    });
    round_trip(&mut stage, &POSE_ESTIMATE, |m| m.covariance[8] = 0.01);
    round_trip(&mut stage, &GRID, |m| {
        // A 100 m x 100 m building at 0.05 m: the message's whole capacity.
        m.width = MAX_GRID_SIDE_CELLS as u32;
        m.height = MAX_GRID_SIDE_CELLS as u32;
        m.cells[MAX_GRID_CELLS - 1] = 100;
        m.cells[0] = CELL_UNKNOWN;
    });
    round_trip(&mut stage, &OBJECTS, |m| {
        m.n_objects = 256;
        m.objects[255].class_id = 63;
        m.objects[255].position_m = [1.0, 2.0, 0.8];
    });
    round_trip(&mut stage, &VIEWPOINTS, |m| {
        m.n_viewpoints = 2;
        m.viewpoints[1].kind = ViewpointKind::Verification.code();
        m.viewpoints[1].headings_rad[7] = 1.5;
    });
    round_trip(&mut stage, &TOUR, |m| {
        m.n_stops = 3;
        m.stops[2].x_m = 7.0;
        m.has_target = 1;
    });
    round_trip(&mut stage, &MISSION, |m| m.n_reached = [1, 2, 3, 4]);
    round_trip(&mut stage, &PATH, |m| {
        m.n_points = 2;
        m.points[1] = [3.0, 4.0];
    });
    round_trip(&mut stage, &NAV_STATUS, |m| m.state = NavState::Unreachable.code());
    drop(stage);
}
