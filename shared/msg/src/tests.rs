//! Layout assertions: a change of any message's size or alignment is a change of the contract
//! and must be deliberate (bump the `/vN` of its type name).

use super::*;
use std::mem::{align_of, size_of};

macro_rules! assert_layout {
    ($($t:ty => ($size:expr, $align:expr)),* $(,)?) => {
        $(const _: () = assert!(size_of::<$t>() == $size && align_of::<$t>() == $align);)*
        #[test]
        fn layouts_are_as_documented() {
            $(assert_eq!((size_of::<$t>(), align_of::<$t>()), ($size, $align), stringify!($t));)*
        }
    };
}

assert_layout!(
    Header => (56, 8),
    Pose2Msg => (24, 8),
    ClockTick => (80, 8),
    Control => (88, 8),
    StageAck => (104, 8),
    VelocityCmd => (88, 8),
    Odometry => (104, 8),
    GroundTruthPose => (112, 8),
    ContactEvent => (88, 8),
    LaserScan => (56 + 32 + 4 * MAX_BEAMS, 8),
    DepthFrame => (56 + 48 + 6 * MAX_PIXELS + 2 * MAX_INSTANCES, 8),
    PoseEstimate => (160, 8),
    OccupancyGrid => (56 + 48 + MAX_GRID_CELLS, 8),
    MapObject => (64, 8),
    ObjectMap => (56 + 16 + 64 * MAX_OBJECTS, 8),
    Viewpoint => (32 + 12 * MAX_VIEWPOINT_HEADINGS, 8),
    ViewpointSets => (56 + 40 + (32 + 12 * MAX_VIEWPOINT_HEADINGS) * MAX_VIEWPOINTS, 8),
    Tour => (56 + 24 + (32 + 12 * MAX_VIEWPOINT_HEADINGS) * (MAX_VIEWPOINTS + 1), 8),
    MissionState => (56 + 64, 8),
    PlannedPath => (56 + 24 + 8 * MAX_PATH_POINTS, 8),
    NavStatus => (104, 8),
);

#[test]
fn type_names_are_stable_and_versioned() {
    // SAFETY: `type_name` only returns a static string; it has no preconditions.
    #[allow(unsafe_code)]
    let names = unsafe {
        [
            <LaserScan as ZeroCopySend>::type_name(),
            <OccupancyGrid as ZeroCopySend>::type_name(),
            <ClockTick as ZeroCopySend>::type_name(),
        ]
    };
    assert_eq!(names, ["vantage::msg::LaserScan/v1", "vantage::msg::OccupancyGrid/v1", "vantage::msg::ClockTick/v1"]);
}

#[test]
fn service_names_are_unique() {
    let mut names: Vec<&str> = services::ALL.iter().map(|s| s.name).collect();
    names.push(services::STATS.name);
    names.push(services::CLOCK_EVENT);
    names.push(services::ACK_EVENT);
    let n = names.len();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), n);
}

fn sample_report() -> StageReport {
    StageReport {
        stage: "lrf".into(),
        stage_id: 2,
        pid: 42,
        ticks: 10,
        tick_compute: LatencySummary { count: 10, mean_ns: 6, p50_ns: 5, p99_ns: 9, max_ns: 10 },
        deadline_misses: 1,
        ticks_skipped: 2,
        input_wakes: 7,
        inputs: vec![InputReport { service: "a".into(), received: 3, ..Default::default() }],
        outputs: vec![OutputReport { service: "b".into(), published: 4, ..Default::default() }],
        extra: vec![("raycast_ns".into(), 1.5), ("beams".into(), 360.0)],
    }
}

#[test]
fn stage_report_round_trips_through_json_and_names_what_is_wrong() {
    let report = sample_report();
    assert_eq!(StageReport::decode(&report.encode()), Ok(report));
    let err = StageReport::decode(&[0xff, 0xff]).expect_err("not JSON");
    assert!(err.contains("JSON expected") && err.contains("line 1"), "{err}");
}

#[test]
fn stage_report_extras_are_an_object_in_order_with_null_for_not_finite() {
    let mut report = sample_report();
    report.extra.push(("ratio".into(), f64::NAN));
    let json: serde_json::Value = serde_json::from_slice(&report.encode()).expect("JSON");
    assert_eq!(json["extra"], serde_json::json!({"raycast_ns": 1.5, "beams": 360.0, "ratio": null}));
    let back = StageReport::decode(&report.encode()).expect("decodes");
    let names: Vec<&str> = back.extra.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["raycast_ns", "beams", "ratio"]);
    assert!(back.extra[2].1.is_nan());
}

#[test]
fn the_contract_lists_every_key_of_the_stage_report_json() {
    let json: serde_json::Value = serde_json::from_slice(&sample_report().encode()).expect("JSON");
    let objects = contract::stage_report_fields();
    let listed = |name: &str| -> Vec<&str> {
        let object = objects.iter().find(|o| o.name == name).expect("listed object");
        object.fields.iter().map(|f| f.name).collect()
    };
    let keys = |v: &serde_json::Value| -> Vec<String> {
        v.as_object().expect("an object").keys().cloned().collect::<Vec<_>>()
    };
    let sorted = |mut v: Vec<String>| {
        v.sort();
        v
    };
    let expect = |name: &str| sorted(listed(name).into_iter().map(String::from).collect());
    assert_eq!(sorted(keys(&json)), expect("StageReport"));
    assert_eq!(sorted(keys(&json["inputs"][0])), expect("InputReport"));
    assert_eq!(sorted(keys(&json["outputs"][0])), expect("OutputReport"));
    assert_eq!(sorted(keys(&json["tick_compute"])), expect("LatencySummary"));
}

#[test]
fn fixed_strings_round_trip_and_truncate() {
    let s: [u8; 8] = fixed_str("detector");
    assert_eq!(read_fixed_str(&s), "detector");
    let t: [u8; 4] = fixed_str("navigator");
    assert_eq!(read_fixed_str(&t), "navi");
}

#[test]
fn typed_accessors_read_the_raw_fields_and_reject_unknown_codes() {
    for &kind in ViewpointKind::ALL {
        assert_eq!(Viewpoint { kind: kind.code(), ..Default::default() }.kind(), Ok(kind));
    }
    assert!(Viewpoint::default().kind().is_err(), "kind 0 is no viewpoint kind");
    for &phase in MissionPhase::ALL {
        for &termination in Termination::ALL {
            let m = MissionState { phase: phase.code(), termination: termination.code(), ..Default::default() };
            assert_eq!((m.phase(), m.termination()), (Ok(phase), Ok(termination)));
        }
    }
    for &state in NavState::ALL {
        assert_eq!(NavStatus { state: state.code(), ..Default::default() }.state(), Ok(state));
    }
    assert_eq!(
        NavStatus { state: u8::MAX, ..Default::default() }.state(),
        Err(UnknownCode { vocabulary: "NavState", code: 255 })
    );
    let flags = ObjectFlags::LOW_CONFIDENCE | ObjectFlags::VERIFIED;
    assert_eq!(MapObject { flags: flags.bits(), ..Default::default() }.flags(), Ok(flags));
}

#[test]
fn per_kind_counters_have_a_slot_per_viewpoint_kind() {
    let m = MissionState::default();
    // `n_reached` has one more slot, for the test driver's route waypoints.
    assert_eq!(m.n_reached.len(), ViewpointKind::ALL.len() + 1);
    assert_eq!(m.n_left.len(), ViewpointKind::ALL.len());
    let mut indices: Vec<usize> = ViewpointKind::ALL.iter().map(|k| k.index()).collect();
    indices.dedup();
    assert!(indices.iter().all(|&i| i < m.n_left.len()) && indices.len() == m.n_left.len());
}
