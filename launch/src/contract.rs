//! `vantage contract`: the message contract of `vantage_msg::contract`, plus who publishes and
//! who subscribes each service in each built-in pipeline.
//!
//! The services each built-in process opens are listed once, in [`PROCESS_PORTS`]; a test reads
//! every process's `node.rs` (and the recorder) and checks its `stage.input(&X)` and
//! `stage.output(&X)` calls against the table. The protocol's own ports (clock, acknowledgements,
//! control, reports) are the runtime's and the same for every stage: [`protocol_ports`].

use crate::launchfile::{CLOCK_OWNER, LaunchFile};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use vantage_msg::LAUNCHER_STAGE_ID;
use vantage_msg::contract::{Contract, FieldLayout, TypeLayout};
use vantage_msg::services::*;

/// The services one built-in process opens through its own `stage.input` and `stage.output`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProcessPorts {
    /// The built-in command (the binary's name and `processes/NAME`), or `launcher`.
    pub process: &'static str,
    pub subscribes: &'static [&'static str],
    pub publishes: &'static [&'static str],
    /// Subscriptions the process opens only in some configuration, with that configuration.
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    pub subscribes_when: &'static [(&'static str, &'static str)],
}

/// The launcher's recorder, which records what the run is scored with.
pub const RECORDER: &str = "launcher";

/// What every built-in process (and the launcher's recorder) opens beyond the protocol's ports.
pub const PROCESS_PORTS: &[ProcessPorts] = &[
    ProcessPorts {
        process: "sim",
        subscribes: &[CMD_VEL.name],
        publishes: &[ODOMETRY.name, GROUND_TRUTH.name, CONTACT.name],
        subscribes_when: &[],
    },
    ProcessPorts { process: "lrf", subscribes: &[GROUND_TRUTH.name], publishes: &[SCAN.name], subscribes_when: &[] },
    ProcessPorts { process: "rgbd", subscribes: &[GROUND_TRUTH.name], publishes: &[DEPTH.name], subscribes_when: &[] },
    ProcessPorts {
        process: "driver",
        subscribes: &[GROUND_TRUTH.name],
        publishes: &[CMD_VEL.name, MISSION.name],
        subscribes_when: &[],
    },
    ProcessPorts {
        process: "slam",
        subscribes: &[SCAN.name, ODOMETRY.name, DEPTH.name],
        publishes: &[POSE_ESTIMATE.name, GRID.name],
        subscribes_when: &[(GROUND_TRUTH.name, "--pose-source ground-truth")],
    },
    ProcessPorts {
        process: "detector",
        subscribes: &[DEPTH.name, POSE_ESTIMATE.name, ODOMETRY.name, MISSION.name],
        publishes: &[OBJECTS.name],
        subscribes_when: &[],
    },
    ProcessPorts {
        process: "viewpoints",
        subscribes: &[
            GRID.name,
            POSE_ESTIMATE.name,
            ODOMETRY.name,
            OBJECTS.name,
            DEPTH.name,
            TOUR.name,
            NAV_STATUS.name,
        ],
        publishes: &[VIEWPOINTS.name],
        subscribes_when: &[],
    },
    ProcessPorts {
        process: "planner",
        subscribes: &[VIEWPOINTS.name, GRID.name, POSE_ESTIMATE.name, NAV_STATUS.name],
        publishes: &[TOUR.name, MISSION.name],
        subscribes_when: &[],
    },
    ProcessPorts {
        process: "navigator",
        subscribes: &[TOUR.name, GRID.name, POSE_ESTIMATE.name, ODOMETRY.name],
        publishes: &[CMD_VEL.name, PATH.name, NAV_STATUS.name],
        subscribes_when: &[],
    },
    ProcessPorts {
        process: "recorder",
        subscribes: &[
            GRID.name,
            SCAN.name,
            DEPTH.name,
            POSE_ESTIMATE.name,
            GROUND_TRUTH.name,
            ODOMETRY.name,
            PATH.name,
            VIEWPOINTS.name,
            TOUR.name,
            OBJECTS.name,
            MISSION.name,
            ACK.name,
        ],
        publishes: &[],
        subscribes_when: &[],
    },
    ProcessPorts {
        process: RECORDER,
        subscribes: &[
            GROUND_TRUTH.name,
            ODOMETRY.name,
            POSE_ESTIMATE.name,
            MISSION.name,
            CONTACT.name,
            DEPTH.name,
            GRID.name,
            OBJECTS.name,
            VIEWPOINTS.name,
            TOUR.name,
            NAV_STATUS.name,
            SCAN.name,
            CMD_VEL.name,
            PATH.name,
        ],
        publishes: &[],
        subscribes_when: &[],
    },
];

/// The protocol's ports of one participant, as `vantage_runtime` opens them.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Ports {
    pub subscribes: Vec<&'static str>,
    pub publishes: Vec<&'static str>,
    pub listens: Vec<&'static str>,
    pub notifies: Vec<&'static str>,
}

/// The roles of the protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The simulator: publishes the clock, waits for the acknowledgements.
    ClockOwner,
    /// Every other stage, and the launcher's recorder.
    Follower,
    /// The launcher's run control (`vantage_runtime::RunControl`): start, stop, reports.
    RunControl,
}

/// The protocol's ports of a role (`Stage::new_clock_owner`, `Stage::new`, `RunControl::new`).
pub fn protocol_ports(role: Role) -> Ports {
    match role {
        Role::ClockOwner => Ports {
            subscribes: vec![ACK.name, CONTROL.name],
            publishes: vec![CLOCK.name, ACK.name, STATS.name],
            listens: vec![ACK_EVENT],
            notifies: vec![CLOCK_EVENT, ACK_EVENT],
        },
        Role::Follower => Ports {
            subscribes: vec![CLOCK.name],
            publishes: vec![ACK.name, STATS.name],
            listens: vec![CLOCK_EVENT],
            notifies: vec![ACK_EVENT],
        },
        Role::RunControl => Ports {
            subscribes: vec![ACK.name, STATS.name],
            publishes: vec![CONTROL.name],
            listens: vec![],
            notifies: vec![],
        },
    }
}

/// The protocol's ports of each role.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProtocolPorts {
    pub clock_owner: Ports,
    pub follower: Ports,
    pub run_control: Ports,
}

/// One participant of a pipeline: its role's ports plus its process's (`processes`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Participant {
    pub name: String,
    pub role: Role,
    /// Its entry of [`PROCESS_PORTS`], if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub process: Option<&'static str>,
    /// Every port it opens.
    #[serde(skip)]
    pub ports: Ports,
}

/// Who publishes and who subscribes one service in one pipeline (one entry per port).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ServiceUse {
    pub service: &'static str,
    pub publishers: Vec<String>,
    pub subscribers: Vec<String>,
}

/// Who notifies and who listens on one event service in one pipeline.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EventUse {
    pub event: &'static str,
    pub notifiers: Vec<String>,
    pub listeners: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PipelineContract {
    pub name: &'static str,
    pub description: String,
    pub participants: Vec<Participant>,
    pub services: Vec<ServiceUse>,
    pub events: Vec<EventUse>,
}

/// The contract as `vantage contract` prints it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContractDocument {
    #[serde(flatten)]
    pub messages: Contract,
    /// What each role opens for the protocol.
    pub protocol_ports: ProtocolPorts,
    /// What each built-in process opens beyond the protocol's ports.
    pub processes: &'static [ProcessPorts],
    pub pipelines: Vec<PipelineContract>,
}

fn process_ports(command: &str) -> anyhow::Result<&'static ProcessPorts> {
    PROCESS_PORTS
        .iter()
        .find(|p| p.process == command)
        .ok_or_else(|| anyhow::anyhow!("no port table for the built-in process {command:?}"))
}

fn with_protocol(name: String, own: &ProcessPorts, role: Role) -> Participant {
    let mut ports = protocol_ports(role);
    ports.subscribes.extend(own.subscribes);
    ports.publishes.extend(own.publishes);
    Participant { name, role, process: Some(own.process), ports }
}

/// The participants of a launch file: its processes, then the launcher's recorder and its two
/// run controls (the run's and the recorder's own, which sends the stop).
pub fn participants(launch: &LaunchFile) -> anyhow::Result<Vec<Participant>> {
    let mut out = Vec::new();
    for p in &launch.processes {
        let command = p.command.first().map(String::as_str).unwrap_or_default();
        let role = if p.name == CLOCK_OWNER { Role::ClockOwner } else { Role::Follower };
        out.push(with_protocol(p.name.clone(), process_ports(command)?, role));
    }
    out.push(with_protocol(format!("{RECORDER} (recorder)"), process_ports(RECORDER)?, Role::Follower));
    for name in ["run", "recorder"] {
        let role = Role::RunControl;
        out.push(Participant {
            name: format!("{RECORDER} ({name} control)"),
            role,
            process: None,
            ports: protocol_ports(role),
        });
    }
    Ok(out)
}

/// The stage ids that subscribe each service in a launch file (the launcher's recorder as
/// [`LAUNCHER_STAGE_ID`]): a built-in process by its command, a swapped one as the built-in
/// process of its name; a process of neither kind is left out.
pub fn subscribers_by_service(launch: &LaunchFile) -> BTreeMap<&'static str, Vec<u32>> {
    let mut out: BTreeMap<&'static str, Vec<u32>> = BTreeMap::new();
    for (p, id) in launch.processes.iter().zip(launch.stage_ids()) {
        let command = p.command.first().map(String::as_str).unwrap_or_default();
        let Ok(ports) = process_ports(command).or_else(|_| process_ports(&p.name)) else { continue };
        for service in ports.subscribes {
            out.entry(service).or_default().push(id);
        }
    }
    for service in process_ports(RECORDER).map(|p| p.subscribes).unwrap_or_default() {
        out.entry(service).or_default().push(LAUNCHER_STAGE_ID);
    }
    out
}

fn names_with(participants: &[Participant], has: impl Fn(&Ports) -> bool) -> Vec<String> {
    participants.iter().filter(|p| has(&p.ports)).map(|p| p.name.clone()).collect()
}

/// Who uses each service of the contract in one pipeline.
pub fn pipeline_contract(name: &'static str, messages: &Contract) -> anyhow::Result<PipelineContract> {
    let launch = LaunchFile::load(name)?;
    let participants = participants(&launch)?;
    let services = messages
        .services
        .iter()
        .map(|s| ServiceUse {
            service: s.name,
            publishers: names_with(&participants, |p| p.publishes.contains(&s.name)),
            subscribers: names_with(&participants, |p| p.subscribes.contains(&s.name)),
        })
        .collect();
    let events = messages
        .events
        .iter()
        .map(|e| match e.topic {
            // A topic's wake-up event: each publisher notifies it, each subscriber listens.
            Some(topic) => EventUse {
                event: e.name,
                notifiers: names_with(&participants, |p| p.publishes.contains(&topic)),
                listeners: names_with(&participants, |p| p.subscribes.contains(&topic)),
            },
            None => EventUse {
                event: e.name,
                notifiers: names_with(&participants, |p| p.notifies.contains(&e.name)),
                listeners: names_with(&participants, |p| p.listens.contains(&e.name)),
            },
        })
        .collect();
    Ok(PipelineContract { name, description: launch.description, participants, services, events })
}

/// The whole contract: messages, services, protocol, and every built-in pipeline.
pub fn document() -> anyhow::Result<ContractDocument> {
    let messages = vantage_msg::contract::contract();
    let pipelines =
        LaunchFile::builtin_names().into_iter().map(|n| pipeline_contract(n, &messages)).collect::<Result<_, _>>()?;
    let protocol_ports = ProtocolPorts {
        clock_owner: protocol_ports(Role::ClockOwner),
        follower: protocol_ports(Role::Follower),
        run_control: protocol_ports(Role::RunControl),
    };
    Ok(ContractDocument { messages, protocol_ports, processes: PROCESS_PORTS, pipelines })
}

/// The contract as pretty-printed JSON, ending in a newline.
pub fn to_json(doc: &ContractDocument) -> anyhow::Result<String> {
    Ok(serde_json::to_string_pretty(doc)? + "\n")
}

fn list(names: &[String]) -> String {
    if names.is_empty() { "-".to_string() } else { names.join(", ") }
}

fn field_row(out: &mut String, f: &FieldLayout) {
    let mut notes = Vec::new();
    if let Some(codes) = f.codes {
        notes.push(format!("codes: {codes}"));
    }
    if let Some(count) = f.count {
        notes.push(format!("valid: {count}"));
    }
    if f.padding_before > 0 {
        notes.push(format!("{} bytes of padding before", f.padding_before));
    }
    let _ = writeln!(
        out,
        "| `{}` | {} | {} | `{}` | {} | {} |",
        f.name,
        f.offset,
        f.size,
        f.rust_type,
        f.unit.unwrap_or(""),
        notes.join("; ")
    );
}

fn type_section(out: &mut String, t: &TypeLayout) {
    let _ = writeln!(
        out,
        "\n### {}\n\n`{}`: {} bytes, alignment {}{}.\n",
        t.name,
        t.type_name,
        t.size,
        t.alignment,
        if t.trailing_padding > 0 {
            format!(", {} bytes of trailing padding", t.trailing_padding)
        } else {
            String::new()
        }
    );
    out.push_str("| field | offset | size | type | unit | notes |\n|---|---:|---:|---|---|---|\n");
    for f in &t.fields {
        field_row(out, f);
    }
}

/// The contract as Markdown, for people: the same content as the JSON.
pub fn to_markdown(doc: &ContractDocument) -> String {
    let m = &doc.messages;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# The vantage contract\n\nGenerated by `vantage contract` from `shared/msg` (format {}); \
         `vantage contract --json` prints the same as JSON. Do not edit by hand.\n\n## The lockstep protocol\n",
        m.format
    );
    for (i, rule) in m.protocol.iter().enumerate() {
        let _ = writeln!(out, "{}. {rule}", i + 1);
    }
    out.push_str(
        "\n## Services\n\nEvery port opens a service with these settings; `max_nodes` is the same \
         for all.\n\n| service | message | type name | size | align | buffer | borrowed | history | \
         max subscribers | max publishers |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for s in &m.services {
        let _ = writeln!(
            out,
            "| `{}` | {}{} | `{}` | {} | {} | {} | {} | {} | {} | {} |",
            s.name,
            s.message,
            s.encoding.map(|e| format!(" ({e})")).unwrap_or_default(),
            s.type_name,
            s.size,
            s.alignment,
            s.subscriber_buffer,
            s.max_borrowed,
            s.history,
            s.max_subscribers,
            s.max_publishers
        );
    }
    out.push_str("\n| event | notified | max listeners | max notifiers |\n|---|---|---:|---:|\n");
    for e in &m.events {
        let _ = writeln!(out, "| `{}` | {} | {} | {} |", e.name, e.notified, e.max_listeners, e.max_notifiers);
    }
    out.push_str("\n## Pipelines\n\nBesides these, every stage publishes `vantage/ack` and `vantage/stats`.\n");
    for p in &doc.pipelines {
        let _ = writeln!(
            out,
            "\n### {}\n\n{}\n\n| service | publishers | subscribers |\n|---|---|---|",
            p.name, p.description
        );
        for s in p.services.iter().filter(|s| !(s.publishers.is_empty() && s.subscribers.is_empty())) {
            if s.service == ACK.name || s.service == STATS.name {
                continue;
            }
            let _ = writeln!(out, "| `{}` | {} | {} |", s.service, list(&s.publishers), list(&s.subscribers));
        }
    }
    out.push_str("\n## Messages\n");
    for t in &m.types {
        type_section(&mut out, t);
    }
    out.push_str(
        "\n## The stage report\n\nThe payload of `vantage/stats`: one JSON object `StageReport`, UTF-8, \
         in one sample.\n",
    );
    for o in &m.stage_report {
        let _ = write!(out, "\n### {}\n\n| field | type | unit | meaning |\n|---|---|---|---|\n", o.name);
        for f in &o.fields {
            let _ = writeln!(out, "| `{}` | {} | {} | {} |", f.name, f.json_type, f.unit.unwrap_or(""), f.meaning);
        }
    }
    out.push_str("\n## Codes\n");
    for v in &m.vocabularies {
        let values: Vec<String> = v.values.iter().map(|c| format!("{} = `{}`", c.value, c.name)).collect();
        let _ = writeln!(out, "\n- **{}** ({}): {}", v.name, v.kind, values.join(", "));
    }
    out.push_str("\n## Constants\n\n");
    for c in &m.constants {
        let _ = writeln!(out, "- `{}` = {}", c.name, c.value);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;
    use std::path::{Path, PathBuf};

    fn repo() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    const REGENERATE: &str = "cargo run --release -p vantage-launch -- contract --json > shared/msg/contract.json \
                              && cargo run --release -p vantage-launch -- contract > shared/msg/contract.md \
                              && cargo run --release -p vantage-launch -- contract --python > python/vantage_stage/messages.py";

    #[test]
    fn checked_in_contract_matches_the_generated_one() {
        let doc = document().expect("the contract builds");
        for (file, generated) in [
            ("shared/msg/contract.json", to_json(&doc).expect("the contract serialises")),
            ("shared/msg/contract.md", to_markdown(&doc)),
            ("python/vantage_stage/messages.py", crate::python_contract::to_python(&doc)),
        ] {
            let path = repo().join(file);
            let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
            let first_difference = checked_in
                .lines()
                .zip(generated.lines())
                .enumerate()
                .find(|(_, (a, b))| a != b)
                .map(|(i, (a, b))| format!("line {}: checked in {a:?}, generated {b:?}", i + 1))
                .unwrap_or_else(|| "one is longer".to_string());
            assert!(
                checked_in == generated,
                "{file} differs from the contract generated from shared/msg ({first_difference}): \
                 a message layout, service setting or port changed. If that is deliberate, regenerate it \
                 with\n  {REGENERATE}\nand commit it (bump the `/vN` of a changed message's type name)."
            );
        }
    }

    /// The service constants a source file passes to `stage.input(&X)` or `stage.output(&X)`.
    fn ports_in_source(path: &Path, call: &str) -> BTreeSet<&'static str> {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let pattern = format!("stage.{call}(");
        let mut found = BTreeSet::new();
        for (at, _) in text.match_indices(&pattern) {
            let rest = &text[at + pattern.len()..];
            let arg = rest.split(')').next().unwrap_or_default();
            let constant = arg.strip_prefix('&').unwrap_or_else(|| {
                panic!("{}: stage.{call}({arg}): the port table can only follow a service constant", path.display())
            });
            let info = ALL.iter().find(|s| s.constant == constant);
            found
                .insert(info.unwrap_or_else(|| panic!("{}: unknown service constant {constant}", path.display())).name);
        }
        found
    }

    fn source_of(process: &str) -> PathBuf {
        if process == RECORDER {
            repo().join("launch/src/recorder.rs")
        } else {
            repo().join("processes").join(process).join("src/node.rs")
        }
    }

    #[test]
    fn port_table_matches_what_each_process_opens() {
        for p in PROCESS_PORTS {
            let path = source_of(p.process);
            let table_inputs: BTreeSet<&str> =
                p.subscribes.iter().copied().chain(p.subscribes_when.iter().map(|(s, _)| *s)).collect();
            let table_outputs: BTreeSet<&str> = p.publishes.iter().copied().collect();
            assert_eq!(ports_in_source(&path, "input"), table_inputs, "{}: subscriptions", p.process);
            assert_eq!(ports_in_source(&path, "output"), table_outputs, "{}: publications", p.process);
        }
    }

    #[test]
    fn every_built_in_process_has_a_port_table_and_only_the_simulator_owns_the_clock() {
        for name in LaunchFile::builtin_names() {
            let launch = LaunchFile::load(name).expect("built-in pipelines parse");
            for p in &launch.processes {
                let process = process_ports(&p.command[0]).expect("a port table");
                let source = std::fs::read_to_string(source_of(process.process)).expect("the node's source");
                let owner = source.contains("Stage::new_clock_owner(");
                assert_eq!(owner, p.name == CLOCK_OWNER, "{name}: {}", p.name);
            }
        }
    }

    #[test]
    fn built_in_pipelines_stay_within_every_service_limit() {
        let doc = document().expect("the contract builds");
        for p in &doc.pipelines {
            for (use_, s) in p.services.iter().zip(&doc.messages.services) {
                assert!(use_.publishers.len() <= s.max_publishers, "{}: {} publishers", p.name, s.name);
                assert!(use_.subscribers.len() <= s.max_subscribers, "{}: {} subscribers", p.name, s.name);
                // What a process reads, another one of the pipeline writes (the launcher's
                // recorder reads everything it can score, and the recorder process everything it
                // can record, whether the pipeline has it or not).
                let read_by_a_process = p.participants.iter().any(|q| {
                    q.role != Role::RunControl
                        && !matches!(q.process, Some(RECORDER | "recorder"))
                        && q.ports.subscribes.contains(&s.name)
                });
                if read_by_a_process {
                    assert!(!use_.publishers.is_empty(), "{}: nobody publishes {}", p.name, s.name);
                }
            }
            for (use_, e) in p.events.iter().zip(&doc.messages.events) {
                assert!(use_.notifiers.len() <= e.max_notifiers, "{}: {} notifiers", p.name, e.name);
                assert!(use_.listeners.len() <= e.max_listeners, "{}: {} listeners", p.name, e.name);
            }
        }
    }

    #[test]
    fn mission_pipeline_lists_who_publishes_the_tour_and_who_reads_it() {
        let doc = document().expect("the contract builds");
        let mission = doc.pipelines.iter().find(|p| p.name == "mission").expect("the mission pipeline");
        let tour = mission.services.iter().find(|s| s.service == TOUR.name).expect("the tour");
        assert_eq!(tour.publishers, ["planner"]);
        assert_eq!(tour.subscribers, ["viewpoints", "navigator", "recorder", "launcher (recorder)"]);
        let control = mission.services.iter().find(|s| s.service == CONTROL.name).expect("control");
        assert_eq!(control.subscribers, ["sim"]);
    }
}
