//! The contract as data: every service with its settings, every message's layout field by field,
//! the codes that cross the wire, and the lockstep protocol. `vantage contract` prints it, and a
//! copy is checked into the repository (`shared/msg/contract.json`), compared with this by a test.
//!
//! Nothing here is typed by hand that the compiler knows: offsets come from `offset_of!`, sizes
//! and alignments from `size_of` and `align_of`, field types and array capacities from the
//! fields' Rust types (through [`FieldType`]), type names from iceoryx2's own `TypeDetail`, and
//! codes from `vantage-vocab`. What is written by hand (the field names of each message, a few
//! units and the vocabulary a code field takes) is checked by the compiler too: each [`describe!`]
//! destructures its message without `..`, so a field left out or misspelt does not compile.

use crate::services::{self, Topic};
use crate::*;
use iceoryx2::service::static_config::message_type_details::{TypeDetail, TypeVariant};
use serde::Serialize;
use std::mem::{align_of, offset_of, size_of};

/// The version of this document's format; grows when its structure changes.
pub const CONTRACT_FORMAT: u32 = 2;

/// The whole contract of the message crate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Contract {
    pub format: u32,
    /// The lockstep protocol, as a short normative list.
    pub protocol: Vec<&'static str>,
    /// Every publish-subscribe service.
    pub services: Vec<ServiceContract>,
    /// Every event service.
    pub events: Vec<EventContract>,
    /// Every message type and every struct a message contains.
    pub types: Vec<TypeLayout>,
    /// The codes and bit sets that code fields carry.
    pub vocabularies: Vec<Vocabulary>,
    /// Array capacities and special values.
    pub constants: Vec<Constant>,
    /// The JSON objects of the final stage report on `vantage/stats`, the report first.
    pub stage_report: Vec<JsonObject>,
}

/// One JSON object of the stage report: its fields in the order they are written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JsonObject {
    pub name: &'static str,
    pub fields: Vec<JsonField>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JsonField {
    pub name: &'static str,
    /// `string`, `integer`, `number`, another object's name, `array of` one, or `object of number
    /// or null` (name to value).
    #[serde(rename = "type")]
    pub json_type: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unit: Option<&'static str>,
    pub meaning: &'static str,
}

/// One publish-subscribe service: its name, its payload and the settings every port must open it
/// with (iceoryx2 refuses to open a service with other settings or another payload type).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ServiceContract {
    pub name: &'static str,
    /// The constant in `vantage_msg::services`.
    pub constant: &'static str,
    /// The Rust payload type: a message of [`Contract::types`], or `[u8]`.
    pub message: &'static str,
    /// The payload's iceoryx2 type name, which a foreign binding must declare.
    pub type_name: String,
    /// `fixed_size`, or `dynamic` for a slice whose length each sample sets.
    pub type_variant: &'static str,
    /// Payload size in bytes (of one element for a dynamic payload).
    pub size: usize,
    pub alignment: usize,
    /// The iceoryx2 type name of the user header (`()`: none).
    pub user_header: String,
    /// For a byte payload: how its bytes are encoded.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub encoding: Option<&'static str>,
    /// How many messages a subscriber buffers before the oldest is dropped.
    pub subscriber_buffer: usize,
    /// How many received messages a subscriber may hold at once.
    pub max_borrowed: usize,
    /// How many of the last messages a late subscriber receives.
    pub history: usize,
    pub max_subscribers: usize,
    pub max_publishers: usize,
    pub max_nodes: usize,
    /// The wake-up event every publisher notifies after each message (none for the protocol's
    /// own services).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wake: Option<&'static str>,
}

/// One event service (a wake-up without payload).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EventContract {
    pub name: &'static str,
    /// The constant in `vantage_msg::services`; for a topic's wake-up event `<TOPIC>_WAKE` (the
    /// topic's `wake` field in Rust).
    pub constant: String,
    /// The publish-subscribe service whose publishers notify it, for a topic's wake-up event.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub topic: Option<&'static str>,
    /// Who notifies and when.
    pub notified: &'static str,
    pub max_listeners: usize,
    pub max_notifiers: usize,
    pub max_nodes: usize,
}

/// The layout of one `#[repr(C)]` type.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TypeLayout {
    /// The Rust name (`LaserScan`).
    pub name: &'static str,
    /// Its iceoryx2 type name (`vantage::msg::LaserScan/v1`).
    pub type_name: String,
    pub size: usize,
    pub alignment: usize,
    /// Every field in memory order.
    pub fields: Vec<FieldLayout>,
    /// Bytes after the last field up to `size`.
    pub trailing_padding: usize,
}

/// One field of a [`TypeLayout`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldLayout {
    pub name: &'static str,
    pub offset: usize,
    pub size: usize,
    /// The Rust type (`[f32; 2048]`).
    #[serde(rename = "type")]
    pub rust_type: String,
    /// The element type: a primitive (`u8` ... `f64`) or a type of [`Contract::types`].
    pub element: &'static str,
    /// Array capacities, outermost first; empty for a scalar.
    pub shape: Vec<usize>,
    /// The unit of the value (of each element of an array).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unit: Option<&'static str>,
    /// The vocabulary of [`Contract::vocabularies`] whose codes or bits the field holds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub codes: Option<&'static str>,
    /// For an array: the field (or expression of fields) giving the number of valid entries.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub count: Option<&'static str>,
    /// Bytes of padding between the previous field and this one.
    #[serde(skip_serializing_if = "is_zero")]
    pub padding_before: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The codes (an enumeration) or bits (a bit set) of one vocabulary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Vocabulary {
    pub name: &'static str,
    /// `codes` (one value of the list) or `bits` (any combination of them).
    pub kind: &'static str,
    pub values: Vec<Code>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Code {
    pub value: u64,
    pub name: &'static str,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Constant {
    pub name: &'static str,
    pub value: i64,
}

/// A type that can be a field of a message: its element type and its array capacities.
pub trait FieldType {
    /// A primitive's name (`u8`, `f64`) or a struct's name (`Header`).
    fn element() -> &'static str;

    /// Array capacities, outermost first.
    fn shape() -> Vec<usize> {
        Vec::new()
    }
}

macro_rules! primitive_field_types {
    ($($t:ty),*) => {
        $(impl FieldType for $t {
            fn element() -> &'static str {
                stringify!($t)
            }
        })*
    };
}

primitive_field_types!(u8, u16, u32, u64, i8, i16, i32, i64, f32, f64);

impl<T: FieldType, const N: usize> FieldType for [T; N] {
    fn element() -> &'static str {
        T::element()
    }

    fn shape() -> Vec<usize> {
        std::iter::once(N).chain(T::shape()).collect()
    }
}

/// A `#[repr(C)]` type whose layout the contract lists.
pub trait Described {
    fn layout() -> TypeLayout;
}

/// The unit a field name's suffix gives (`ranges_m`: metres).
pub fn unit_of(field: &str) -> Option<&'static str> {
    const SUFFIXES: &[(&str, &str)] =
        &[("_ns", "ns"), ("_m", "m"), ("_m2", "m^2"), ("_rad", "rad"), ("_mps", "m/s"), ("_radps", "rad/s")];
    SUFFIXES.iter().find(|(suffix, _)| field.ends_with(suffix)).map(|(_, unit)| *unit)
}

/// The Rust spelling of an element type with array capacities (`[[f32; 2]; 2048]`).
fn rust_type(element: &str, shape: &[usize]) -> String {
    shape.iter().rev().fold(element.to_string(), |inner, n| format!("[{inner}; {n}]"))
}

/// One field's entry; `_field` only tells the compiler the field's type.
fn field<M, T: FieldType>(name: &'static str, offset: usize, _field: fn(&M) -> &T) -> FieldLayout {
    let shape = T::shape();
    FieldLayout {
        name,
        offset,
        size: size_of::<T>(),
        rust_type: rust_type(T::element(), &shape),
        element: T::element(),
        shape,
        unit: unit_of(name),
        codes: None,
        count: None,
        padding_before: 0,
    }
}

fn type_detail<T: ZeroCopySend>(variant: TypeVariant) -> TypeDetail {
    TypeDetail::new::<T>(variant)
}

/// Fills in the padding of each field and after the last from the offsets and sizes.
fn type_layout<T: ZeroCopySend>(name: &'static str, mut fields: Vec<FieldLayout>) -> TypeLayout {
    let mut end = 0;
    for f in &mut fields {
        f.padding_before = f.offset.saturating_sub(end);
        end = f.offset + f.size;
    }
    TypeLayout {
        name,
        type_name: type_detail::<T>(TypeVariant::FixedSize).type_name().to_string(),
        size: size_of::<T>(),
        alignment: align_of::<T>(),
        fields,
        trailing_padding: size_of::<T>().saturating_sub(end),
    }
}

/// Implements [`Described`] and [`FieldType`] for a message: every field by name, in memory
/// order, each optionally with `[unit = ..., codes = ..., count = ...]`.
macro_rules! describe {
    ($($t:ident { $($f:ident $([$($key:ident = $value:expr),* $(,)?])?),* $(,)? })*) => {
        $(
            impl Described for $t {
                fn layout() -> TypeLayout {
                    // Every field is named without `..`: a field missing here does not compile
                    // (rustc says that the pattern requires `..`).
                    let _every_field_is_listed = |m: &$t| {
                        let $t { $($f: _),* } = m;
                    };
                    type_layout::<$t>(stringify!($t), vec![$({
                        #[allow(unused_mut)]
                        let mut f = field(stringify!($f), offset_of!($t, $f), |m: &$t| &m.$f);
                        $($(f.$key = Some($value);)*)?
                        f
                    }),*])
                }
            }

            impl FieldType for $t {
                fn element() -> &'static str {
                    stringify!($t)
                }
            }
        )*
    };
}

describe! {
    Header { tick, sequence, stamp_ns, source_ns, compute_start_ns, publish_ns, stage_id, reserved }
    Pose2Msg { x_m, y_m, yaw_rad }
    ClockTick { header, sim_time_ns, tick_period_ns, mode [codes = "clock_mode"], shutdown, reserved }
    Control {
        header,
        command [codes = "control_command"],
        reason [codes = "StopReason"],
        participants_mask,
        mode [codes = "clock_mode"],
        reserved,
        real_time_factor,
    }
    StageAck { header, kind [codes = "ack_kind"], pid, compute_ns, stage_name [unit = "zero-padded UTF-8"] }
    VelocityCmd { header, linear_mps, angular_radps, head_tilt_down_rad, head, reserved }
    Odometry { header, pose, linear_mps, angular_radps, head_tilt_down_rad }
    GroundTruthPose { header, pose, linear_mps, angular_radps, head_tilt_down_rad, collisions_total, in_contact, reserved }
    ContactEvent { header, pose, collisions_total, reserved }
    LaserScan {
        header,
        angle_min_rad,
        angle_increment_rad,
        range_min_m,
        range_max_m,
        mount_x_m,
        mount_z_m,
        n_beams,
        reserved,
        ranges_m [count = "n_beams"],
    }
    DepthFrame {
        header,
        width [unit = "px"],
        height [unit = "px"],
        fx [unit = "px"],
        fy [unit = "px"],
        cx [unit = "px"],
        cy [unit = "px"],
        range_min_m,
        range_max_m,
        mount_x_m,
        mount_z_m,
        tilt_down_rad,
        reserved,
        depth_m [count = "width * height"],
        instance [count = "width * height"],
        instance_class,
    }
    PoseEstimate { header, pose, covariance [unit = "m^2, m*rad, rad^2 (x, y, yaw)"], source [codes = "PoseSource"], reserved }
    OccupancyGrid {
        header,
        resolution_m,
        origin_x_m,
        origin_y_m,
        width,
        height,
        version,
        free_area_m2,
        cells [unit = "occupancy percent, -1 unknown", count = "width * height"],
    }
    MapObject {
        id,
        class_id,
        flags [codes = "ObjectFlags"],
        position_m,
        best_confidence,
        first_confidence,
        n_observations,
        seen_from_rad,
        first_seen_ns,
        verified_ns,
    }
    ObjectMap { header, n_objects, reserved, version, objects [count = "n_objects"] }
    Viewpoint {
        id,
        kind [codes = "ViewpointKind"],
        n_headings,
        n_objects,
        reserved,
        x_m,
        y_m,
        headings_rad [count = "n_headings"],
        tilts_down_rad [count = "n_headings"],
        object_ids [count = "n_objects"],
        n_targets,
        reserved2,
    }
    ViewpointSets {
        header,
        triggers [codes = "ViewpointTriggers"],
        n_viewpoints,
        version,
        exploration_complete,
        coverage_complete,
        verification_complete,
        reserved,
        n_targets_covered,
        n_targets_coverable,
        n_targets_uncoverable,
        n_objects_unverifiable,
        viewpoints [count = "n_viewpoints"],
    }
    Tour { header, n_stops, has_target, reserved, target_seq, target, length_m, stops [count = "n_stops"] }
    MissionState {
        header,
        phase [codes = "MissionPhase"],
        done,
        completed,
        reserved,
        termination [codes = "Termination"],
        n_replans,
        n_reached,
        n_dropped,
        n_replans_by_trigger,
        n_left,
        reserved2,
    }
    PlannedPath { header, target_seq, n_points, reserved, length_m, points [unit = "m", count = "n_points"] }
    NavStatus { header, target_seq, state [codes = "NavState"], reserved, pose, n_replans, reserved2 }
}

/// The lockstep protocol every stage follows; `vantage_runtime::Stage` implements it in Rust.
pub const PROTOCOL: &[&str] = &[
    "Join: open iceoryx2 with `global.prefix` set to the run prefix (`--run-prefix` or \
     VANTAGE_RUN_PREFIX) and open every service with exactly the payload type and settings listed \
     here. Stamp every message with the stage id given (`--stage-id` or VANTAGE_STAGE_ID).",
    "READY: once all its ports exist, a stage publishes a StageAck with kind READY on vantage/ack \
     and notifies vantage/ack/wake. The launcher sends START on vantage/control only when every \
     process is ready; the simulator (stage id SIM_STAGE_ID) owns the clock and waits for it.",
    "Tick: for tick n the simulator first publishes its own outputs stamped n, then a ClockTick \
     with header.tick = n on vantage/clock, and notifies vantage/clock/wake. A stage waits on that \
     event and handles the newest ClockTick it has received.",
    "Holding back: in lockstep (ClockTick.mode = LOCKSTEP) a message is ready at tick n when its \
     header.tick < n, or header.tick = n and header.stage_id = SIM_STAGE_ID. Every other message \
     stamped n is kept, not dropped, and handed over at tick n + 1. In real time (mode = REALTIME) \
     every message is ready when it arrives.",
    "Wake-ups: in real time, after each message on a topic its publisher notifies the topic's \
     wake-up event (`<service>/wake`, listed with the events; the protocol's own services have \
     none), and a stage listens on the wake-up events of the topics it subscribes. In lockstep \
     publishers do not notify them and a stage waits only on vantage/clock/wake (the system calls \
     would cost every tick and wake nobody). In real time it waits on both: when an \
     input's event fires during tick n, it handles tick n again at once (takes its inputs, \
     publishes outputs stamped n), so that a hop costs the transport, not a tick. Work due once \
     per tick, such as a sensor's reading, belongs to the ClockTick's wake-up.",
    "Outputs: every message a stage publishes during tick n has header.tick = n, header.sequence \
     counting from 0 per publisher, header.stamp_ns the simulated time of its data, \
     header.stage_id the stage's id, and source_ns, compute_start_ns and publish_ns readings of \
     CLOCK_MONOTONIC in nanoseconds (see Header).",
    "TICK_DONE: in lockstep, after publishing everything of tick n, a stage publishes a StageAck \
     with kind TICK_DONE and header.tick = n on vantage/ack and notifies vantage/ack/wake. The \
     simulator starts tick n + 1 only when every stage of the START command's participants_mask \
     has acknowledged tick n. In real time nobody acknowledges and nobody waits.",
    "Stop: the launcher sends STOP (with a StopReason) on vantage/control before it acknowledges \
     the tick at which the run ends. The simulator finishes that tick and publishes one more, the \
     shutdown tick, with ClockTick.shutdown = 1.",
    "Shutdown tick: a stage handles it like any tick (inputs, outputs, TICK_DONE), then publishes \
     its final StageReport on vantage/stats, then a StageAck with kind EXITING and header.tick = \
     the shutdown tick, and exits with status 0.",
    "Failure: a stage that does not acknowledge within the start timeout stalls the clock, which \
     names the missing stage ids; a process that exits early or with another status ends the run.",
];

/// The stage report's encoding on [`services::STATS`].
const STATS_ENCODING: &str = "UTF-8 JSON of one StageReport object (see the stage report)";

/// The fields of the stage report's JSON objects (`crate::StageReport` and the types it holds);
/// a test serialises a report and compares its keys with these.
pub fn stage_report_fields() -> Vec<JsonObject> {
    fn f(name: &'static str, json_type: &'static str, meaning: &'static str) -> JsonField {
        JsonField { name, json_type, unit: unit_of(name), meaning }
    }
    let latency = |name, meaning| f(name, "LatencySummary", meaning);
    vec![
        JsonObject {
            name: "StageReport",
            fields: vec![
                f("stage", "string", "the stage's name (--stage-name)"),
                f("stage_id", "integer", "the stage's id (--stage-id)"),
                f("pid", "integer", "the process id"),
                f("ticks", "integer", "ticks handled, the shutdown tick included"),
                latency("tick_compute", "wall time per step from waking (for the ClockTick or an input) to its end"),
                f("deadline_misses", "integer", "in real time, ticks whose compute exceeded the tick period"),
                f("ticks_skipped", "integer", "in real time, clock ticks skipped while busy with an earlier one"),
                f(
                    "input_wakes",
                    "integer",
                    "in real time, steps run again for the current tick because an input arrived (not in ticks)",
                ),
                f("inputs", "array of InputReport", "one per subscribed service"),
                f("outputs", "array of OutputReport", "one per published service"),
                f("extra", "object of number or null", "stage-specific figures by name (null: not finite)"),
            ],
        },
        JsonObject {
            name: "InputReport",
            fields: vec![
                f("service", "string", "the service name"),
                f("received", "integer", "messages received"),
                latency("hop_latency", "receive time minus the message's header.publish_ns"),
                latency("end_to_end_latency", "receive time minus the message's header.source_ns"),
            ],
        },
        JsonObject {
            name: "OutputReport",
            fields: vec![
                f("service", "string", "the service name"),
                f("published", "integer", "messages published"),
                latency("compute_time", "header.publish_ns minus header.compute_start_ns"),
            ],
        },
        JsonObject {
            name: "LatencySummary",
            fields: vec![
                f("count", "integer", "samples; 0 and all figures 0 when there were none"),
                f("mean_ns", "integer", "the mean"),
                f("p50_ns", "integer", "the median"),
                f("p99_ns", "integer", "the 99th percentile"),
                f("max_ns", "integer", "the largest sample"),
            ],
        },
    ]
}

fn service<T: ?Sized>(
    topic: &Topic<T>,
    constant: &'static str,
    message: &'static str,
    detail: TypeDetail,
) -> ServiceContract {
    ServiceContract {
        name: topic.name,
        constant,
        message,
        type_name: detail.type_name().to_string(),
        type_variant: match detail.variant() {
            TypeVariant::FixedSize => "fixed_size",
            TypeVariant::Dynamic => "dynamic",
        },
        size: detail.size(),
        alignment: detail.alignment(),
        user_header: type_detail::<()>(TypeVariant::FixedSize).type_name().to_string(),
        encoding: None,
        subscriber_buffer: topic.subscriber_buffer,
        max_borrowed: topic.max_borrowed,
        history: topic.history,
        max_subscribers: topic.max_subscribers,
        max_publishers: topic.max_publishers,
        max_nodes: MAX_STAGES as usize,
        wake: (!topic.wake.is_empty()).then_some(topic.wake),
    }
}

/// Every publish-subscribe service.
pub fn service_contracts() -> Vec<ServiceContract> {
    let mut out: Vec<ServiceContract> =
        services::ALL.iter().map(|s| service(&s.settings, s.constant, s.message, (s.type_detail)())).collect();
    out.push(ServiceContract {
        encoding: Some(STATS_ENCODING),
        ..service(&services::STATS, "STATS", "[u8]", type_detail::<u8>(TypeVariant::Dynamic))
    });
    out
}

/// Every event service: the clock's, the acknowledgements', then each topic's wake-up event.
pub fn event_contracts() -> Vec<EventContract> {
    let max = MAX_STAGES as usize;
    let topics = services::ALL.iter().filter(|s| !s.settings.wake.is_empty()).map(|s| EventContract {
        name: s.settings.wake,
        constant: format!("{}_WAKE", s.constant),
        topic: Some(s.name),
        notified: "by every publisher of the topic after each message",
        max_listeners: s.settings.wake_max_listeners(),
        max_notifiers: s.settings.wake_max_notifiers(),
        max_nodes: max,
    });
    let protocol = [
        EventContract {
            name: services::CLOCK_EVENT,
            constant: "CLOCK_EVENT".into(),
            topic: None,
            notified: "by the simulator after each ClockTick",
            max_listeners: max,
            max_notifiers: max,
            max_nodes: max,
        },
        EventContract {
            name: services::ACK_EVENT,
            constant: "ACK_EVENT".into(),
            topic: None,
            notified: "by every stage after each StageAck",
            max_listeners: max,
            max_notifiers: max,
            max_nodes: max,
        },
    ];
    protocol.into_iter().chain(topics).collect()
}

/// Every message type, then the structs they contain.
pub fn type_layouts() -> Vec<TypeLayout> {
    vec![
        ClockTick::layout(),
        Control::layout(),
        StageAck::layout(),
        VelocityCmd::layout(),
        Odometry::layout(),
        GroundTruthPose::layout(),
        ContactEvent::layout(),
        LaserScan::layout(),
        DepthFrame::layout(),
        PoseEstimate::layout(),
        OccupancyGrid::layout(),
        ObjectMap::layout(),
        ViewpointSets::layout(),
        Tour::layout(),
        MissionState::layout(),
        PlannedPath::layout(),
        NavStatus::layout(),
        Header::layout(),
        Pose2Msg::layout(),
        MapObject::layout(),
        Viewpoint::layout(),
    ]
}

fn codes<T: Copy>(
    name: &'static str,
    all: &[T],
    value: impl Fn(T) -> u64,
    text: impl Fn(T) -> &'static str,
) -> Vocabulary {
    Vocabulary { name, kind: "codes", values: all.iter().map(|v| Code { value: value(*v), name: text(*v) }).collect() }
}

fn bits<T: Copy>(
    name: &'static str,
    all: &[T],
    value: impl Fn(T) -> u64,
    text: impl Fn(T) -> &'static str,
) -> Vocabulary {
    Vocabulary { kind: "bits", ..codes(name, all, value, text) }
}

fn constant_codes(name: &'static str, values: &[(u64, &'static str)]) -> Vocabulary {
    Vocabulary { name, kind: "codes", values: values.iter().map(|&(value, name)| Code { value, name }).collect() }
}

/// Every vocabulary a code field refers to.
pub fn vocabularies() -> Vec<Vocabulary> {
    vec![
        constant_codes(
            "clock_mode",
            &[(clock_mode::LOCKSTEP.into(), "LOCKSTEP"), (clock_mode::REALTIME.into(), "REALTIME")],
        ),
        constant_codes(
            "control_command",
            &[(control_command::START.into(), "START"), (control_command::STOP.into(), "STOP")],
        ),
        constant_codes(
            "ack_kind",
            &[
                (ack_kind::READY.into(), "READY"),
                (ack_kind::TICK_DONE.into(), "TICK_DONE"),
                (ack_kind::EXITING.into(), "EXITING"),
            ],
        ),
        codes("StopReason", StopReason::ALL, |v| v.code().into(), StopReason::name),
        codes("PoseSource", PoseSource::ALL, |v| v.code().into(), PoseSource::name),
        codes("ViewpointKind", ViewpointKind::ALL, |v| v.code().into(), ViewpointKind::name),
        codes("MissionPhase", MissionPhase::ALL, |v| v.code().into(), MissionPhase::name),
        codes("Termination", Termination::ALL, |v| v.code().into(), Termination::name),
        codes("NavState", NavState::ALL, |v| v.code().into(), NavState::name),
        bits("ObjectFlags", ObjectFlags::ALL, |v| v.bits().into(), |v| v.names().next().unwrap_or("")),
        bits("ViewpointTriggers", ViewpointTriggers::ALL, |v| v.bits().into(), |v| v.names().next().unwrap_or("")),
    ]
}

/// Array capacities, stage ids and special cell and class values.
pub fn constants() -> Vec<Constant> {
    let n = |name, value: usize| Constant { name, value: value as i64 };
    vec![
        Constant { name: "SIM_STAGE_ID", value: SIM_STAGE_ID.into() },
        Constant { name: "LAUNCHER_STAGE_ID", value: LAUNCHER_STAGE_ID.into() },
        Constant { name: "MAX_STAGES", value: MAX_STAGES.into() },
        n("MAX_BEAMS", MAX_BEAMS),
        n("MAX_PIXELS", MAX_PIXELS),
        n("MAX_INSTANCES", MAX_INSTANCES),
        Constant { name: "NO_CLASS", value: NO_CLASS.into() },
        n("MAX_GRID_CELLS", MAX_GRID_CELLS),
        n("MAX_GRID_SIDE_CELLS", MAX_GRID_SIDE_CELLS),
        Constant { name: "CELL_UNKNOWN", value: CELL_UNKNOWN.into() },
        n("MAX_OBJECTS", MAX_OBJECTS),
        n("MAX_VIEWPOINT_HEADINGS", MAX_VIEWPOINT_HEADINGS),
        n("MAX_VIEWPOINTS", MAX_VIEWPOINTS),
        n("MAX_PATH_POINTS", MAX_PATH_POINTS),
    ]
}

/// The whole contract.
pub fn contract() -> Contract {
    Contract {
        format: CONTRACT_FORMAT,
        protocol: PROTOCOL.to_vec(),
        services: service_contracts(),
        events: event_contracts(),
        types: type_layouts(),
        vocabularies: vocabularies(),
        constants: constants(),
        stage_report: stage_report_fields(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_layout_accounts_for_every_byte_in_increasing_offsets() {
        for t in type_layouts() {
            let mut end = 0;
            for f in &t.fields {
                assert!(f.offset >= end, "{}.{}: offset {} overlaps the field before", t.name, f.name, f.offset);
                assert_eq!(f.offset - end, f.padding_before, "{}.{}", t.name, f.name);
                end = f.offset + f.size;
            }
            let padding: usize = t.fields.iter().map(|f| f.padding_before).sum::<usize>() + t.trailing_padding;
            let sizes: usize = t.fields.iter().map(|f| f.size).sum();
            assert_eq!(sizes + padding, t.size, "{}", t.name);
        }
    }

    #[test]
    fn messages_have_no_implicit_padding() {
        // Every byte is a named field (`reserved` where needed), so a struct declared field by
        // field in another language has the same layout without knowing C's padding rules.
        for t in type_layouts() {
            let padded: Vec<&str> = t.fields.iter().filter(|f| f.padding_before > 0).map(|f| f.name).collect();
            assert!(padded.is_empty() && t.trailing_padding == 0, "{}: implicit padding before {padded:?}", t.name);
        }
    }

    #[test]
    fn field_sizes_are_element_size_times_capacities() {
        let primitive = |e: &str| match e {
            "u8" | "i8" => Some(1),
            "u16" | "i16" => Some(2),
            "u32" | "i32" | "f32" => Some(4),
            "u64" | "i64" | "f64" => Some(8),
            _ => None,
        };
        let layouts = type_layouts();
        for t in &layouts {
            for f in &t.fields {
                let element =
                    primitive(f.element).or_else(|| layouts.iter().find(|s| s.name == f.element).map(|s| s.size));
                let element =
                    element.unwrap_or_else(|| panic!("{}.{}: {} is not in the contract", t.name, f.name, f.element));
                assert_eq!(element * f.shape.iter().product::<usize>(), f.size, "{}.{}", t.name, f.name);
            }
        }
    }

    #[test]
    fn type_names_are_iceoryx2_s_and_versioned() {
        for t in type_layouts() {
            assert!(t.type_name.starts_with("vantage::msg::") && t.type_name.contains("/v"), "{}", t.type_name);
        }
        let scan = type_layouts().into_iter().find(|t| t.name == "LaserScan").map(|t| t.type_name);
        assert_eq!(scan.as_deref(), Some("vantage::msg::LaserScan/v1"));
    }

    #[test]
    fn every_service_payload_is_a_listed_type_of_the_same_size() {
        let layouts = type_layouts();
        for s in service_contracts() {
            if s.type_variant == "dynamic" {
                assert_eq!((s.message, s.size), ("[u8]", 1));
                continue;
            }
            let t = layouts.iter().find(|t| t.name == s.message).unwrap_or_else(|| panic!("{} not listed", s.message));
            assert_eq!((&t.type_name, t.size, t.alignment), (&s.type_name, s.size, s.alignment), "{}", s.name);
        }
        assert_eq!(service_contracts().len(), services::ALL.len() + 1, "every pub-sub service and the reports");
    }

    #[test]
    fn code_fields_name_a_listed_vocabulary_and_counts_name_fields() {
        let vocabularies = vocabularies();
        for t in type_layouts() {
            for f in &t.fields {
                if let Some(codes) = f.codes {
                    assert!(vocabularies.iter().any(|v| v.name == codes), "{}.{}: {codes}", t.name, f.name);
                }
                if let Some(count) = f.count {
                    for name in count.split(" * ") {
                        assert!(t.fields.iter().any(|g| g.name == name), "{}.{}: count {count}", t.name, f.name);
                    }
                    assert!(!f.shape.is_empty(), "{}.{} has a count but is no array", t.name, f.name);
                }
            }
        }
    }

    #[test]
    fn units_come_from_the_name_suffix() {
        assert_eq!(unit_of("ranges_m"), Some("m"));
        assert_eq!(unit_of("free_area_m2"), Some("m^2"));
        assert_eq!(unit_of("stamp_ns"), Some("ns"));
        assert_eq!(unit_of("angular_radps"), Some("rad/s"));
        assert_eq!(unit_of("linear_mps"), Some("m/s"));
        assert_eq!(unit_of("n_beams"), None);
    }

    #[test]
    fn nested_arrays_spell_their_rust_type_outermost_last() {
        let path = PlannedPath::layout();
        let points = path.fields.iter().find(|f| f.name == "points").expect("points");
        assert_eq!(
            (points.rust_type.as_str(), points.shape.as_slice()),
            ("[[f32; 2]; 2048]", &[MAX_PATH_POINTS, 2][..])
        );
    }
}
