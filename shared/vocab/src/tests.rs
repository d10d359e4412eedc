//! Every code round-trips, unknown codes are rejected by value, and names are unique.

use super::*;
use std::collections::HashSet;

/// Checks one enum: every value round-trips through its code, the names are unique, and
/// `unknown` is rejected with its value in the error.
macro_rules! check_enum {
    ($name:ident, $unknown:expr) => {{
        let mut names = HashSet::new();
        for &value in $name::ALL {
            assert_eq!($name::try_from(value.code()), Ok(value), "{value:?}");
            assert!(names.insert(value.name()), "{value:?}: duplicate name");
            assert_eq!(value.to_string(), value.name());
        }
        let err = $name::try_from($unknown).expect_err("an unknown code");
        assert_eq!(err, UnknownCode { vocabulary: stringify!($name), code: u32::from($unknown) });
        assert_eq!(err.to_string(), format!("unknown {} code {}", stringify!($name), $unknown));
    }};
}

#[test]
fn viewpoint_kinds_round_trip_and_reject_unknown_codes() {
    check_enum!(ViewpointKind, 0u8);
    let indices: Vec<usize> = ViewpointKind::ALL.iter().map(|k| k.index()).collect();
    assert_eq!(indices, [0, 1, 2]);
}

#[test]
fn nav_states_round_trip_and_reject_unknown_codes() {
    check_enum!(NavState, 6u8);
    let finals: Vec<NavState> = NavState::ALL.iter().copied().filter(|s| s.is_final()).collect();
    assert_eq!(finals, [NavState::Arrived, NavState::Unreachable, NavState::Stuck]);
}

#[test]
fn mission_phases_round_trip_and_reject_unknown_codes() {
    check_enum!(MissionPhase, 7u8);
}

#[test]
fn terminations_round_trip_and_reject_unknown_codes() {
    check_enum!(Termination, 4u32);
}

#[test]
fn stop_reasons_round_trip_and_reject_unknown_codes() {
    check_enum!(StopReason, 5u32);
}

#[test]
fn pose_sources_round_trip_and_reject_unknown_codes() {
    check_enum!(PoseSource, 3u8);
}

#[test]
fn trigger_flags_are_single_distinct_bits_with_unique_names() {
    let mut seen = 0u32;
    let mut names = HashSet::new();
    for &flag in ViewpointTriggers::ALL {
        assert_eq!(flag.bits().count_ones(), 1, "{flag:?}");
        assert_eq!(seen & flag.bits(), 0, "{flag:?}: bit used twice");
        seen |= flag.bits();
        let name: Vec<&str> = flag.names().collect();
        assert_eq!(name.len(), 1);
        assert!(names.insert(name[0]), "{flag:?}: duplicate name");
    }
}

#[test]
fn trigger_sets_round_trip_and_name_their_flags_in_bit_order() {
    let set = ViewpointTriggers::NEW_AREA | ViewpointTriggers::GRID_UPDATE;
    assert_eq!(ViewpointTriggers::try_from(set.bits()), Ok(set));
    assert!(set.contains(ViewpointTriggers::GRID_UPDATE) && !set.contains(ViewpointTriggers::FREE_AREA_GROWTH));
    assert!(!set.contains(ViewpointTriggers::GRID_UPDATE | ViewpointTriggers::FREE_AREA_GROWTH));
    assert!(set.intersects(ViewpointTriggers::GRID_UPDATE | ViewpointTriggers::FREE_AREA_GROWTH));
    assert_eq!(set.names().collect::<Vec<_>>(), ["grid_update", "new_area"]);
    assert!(ViewpointTriggers::EMPTY.is_empty() && ViewpointTriggers::EMPTY.names().next().is_none());
}

#[test]
fn unknown_trigger_bits_are_rejected_by_value() {
    let err = ViewpointTriggers::try_from(ViewpointTriggers::GRID_UPDATE.bits() | 0x40).expect_err("bit 6");
    assert_eq!(err, UnknownBits { vocabulary: "ViewpointTriggers", bits: 0x40 });
    assert_eq!(err.to_string(), "unknown ViewpointTriggers bits 0x40");
}

#[test]
fn object_flags_set_clear_and_reject_unknown_bits() {
    let mut flags = ObjectFlags::EMPTY;
    flags.set(ObjectFlags::LOW_CONFIDENCE, true);
    flags.set(ObjectFlags::VERIFIED, true);
    flags.set(ObjectFlags::LOW_CONFIDENCE, false);
    assert_eq!(flags, ObjectFlags::VERIFIED);
    assert_eq!(ObjectFlags::try_from(flags.bits()), Ok(flags));
    assert_eq!(
        (ObjectFlags::LOW_CONFIDENCE | ObjectFlags::VERIFIED).names().collect::<Vec<_>>(),
        ["low_confidence", "verified"]
    );
    assert_eq!(ObjectFlags::try_from(4u16), Err(UnknownBits { vocabulary: "ObjectFlags", bits: 4 }));
    assert_eq!(ObjectFlags::from_bits_truncate(4 | ObjectFlags::VERIFIED.bits()), ObjectFlags::VERIFIED);
}
