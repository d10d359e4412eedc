//! The live view end to end: `vantage run --foxglove PORT` serves the recording's channels over
//! the Foxglove WebSocket protocol while a real-time mission runs, and a client subscribed to the
//! grid and the pose estimate receives both, as Foxglove's app would.
#![allow(clippy::unwrap_used)]

use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// The workspace's binaries: the profile folder above `deps/`.
fn vantage_bin() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let bin = exe.parent().unwrap().parent().unwrap().join("vantage");
    assert!(
        bin.is_file(),
        "{} is missing: build the binaries first (cargo build --release --workspace --bins)",
        bin.display()
    );
    bin
}

/// A port nobody listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

type Client = WebSocket<MaybeTlsStream<std::net::TcpStream>>;

/// Connects with the Foxglove subprotocol, retrying while the run starts its recorder.
fn connect(port: u16, within: Duration) -> Client {
    let start = Instant::now();
    loop {
        let mut request = format!("ws://127.0.0.1:{port}/").into_client_request().unwrap();
        request.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        match tungstenite::connect(request) {
            Ok((client, response)) => {
                let protocol =
                    response.headers().get("Sec-WebSocket-Protocol").map(|v| v.to_str().unwrap().to_string());
                assert_eq!(protocol.as_deref(), Some("foxglove.sdk.v1"), "the server chose another protocol");
                if let MaybeTlsStream::Plain(tcp) = client.get_ref() {
                    tcp.set_read_timeout(Some(Duration::from_millis(500))).unwrap();
                }
                return client;
            }
            Err(e) if start.elapsed() > within => panic!("no live view on port {port} after {within:?}: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(200)),
        }
    }
}

#[test]
fn a_foxglove_client_receives_the_grid_and_the_pose_while_a_real_time_mission_runs() {
    let port = free_port();
    let out = std::env::temp_dir().join(format!("vantage-live-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let port_arg = port.to_string();
    let run = Command::new(vantage_bin())
        .args(["run", "--env", "A", "--strategy", "int", "--clock", "realtime", "--rtf", "2"])
        .args(["--max-sim-time", "30", "--progress", "0", "--foxglove", &port_arg, "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut client = connect(port, Duration::from_secs(60));

    // The server advertises every channel with its schema; the client subscribes to two.
    let wanted = ["/map/grid", "/pose/estimate"];
    let mut channels: BTreeMap<String, (u64, String)> = BTreeMap::new();
    let mut subscribed = false;
    let mut received: BTreeMap<&str, Value> = BTreeMap::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    while received.len() < wanted.len() && Instant::now() < deadline {
        let message = match client.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
            {
                continue;
            }
            Err(e) => panic!("the live view closed: {e}"),
        };
        match message {
            Message::Text(text) => {
                let v: Value = serde_json::from_str(&text).unwrap();
                if v["op"] == "advertise" {
                    for c in v["channels"].as_array().unwrap() {
                        let topic = c["topic"].as_str().unwrap().to_string();
                        assert_eq!(c["encoding"], "json", "{c}");
                        assert_eq!(c["schemaEncoding"], "jsonschema", "{c}");
                        assert!(!c["schema"].as_str().unwrap().is_empty(), "{c}");
                        channels.insert(topic, (c["id"].as_u64().unwrap(), c["schemaName"].as_str().unwrap().into()));
                    }
                }
            }
            Message::Binary(bytes) => {
                // Message data: opcode 1, subscription id (u32), log time (u64), the message.
                assert!(
                    bytes.len() > 13 && bytes[0] == 1,
                    "unexpected binary message {:?}",
                    &bytes[..bytes.len().min(16)]
                );
                let subscription = u32::from_le_bytes(bytes[1..5].try_into().unwrap()) as usize;
                let payload: Value = serde_json::from_slice(&bytes[13..]).unwrap();
                // SLAM's grid of tick 0, before its first scan, has no cells: a client that
                // connects early sees it first; the test waits for a map.
                let empty_grid = payload["column_count"].as_u64() == Some(0);
                if !empty_grid {
                    received.entry(wanted[subscription - 1]).or_insert(payload);
                }
            }
            _ => {}
        }
        if !subscribed && wanted.iter().all(|t| channels.contains_key(*t)) {
            let subscriptions: Vec<Value> =
                wanted.iter().enumerate().map(|(i, t)| json!({"id": i + 1, "channelId": channels[*t].0})).collect();
            client
                .send(Message::Text(json!({"op": "subscribe", "subscriptions": subscriptions}).to_string().into()))
                .unwrap();
            subscribed = true;
        }
    }
    assert_eq!(channels.get("/map/grid").map(|c| c.1.as_str()), Some("foxglove.Grid"), "{channels:?}");
    assert_eq!(channels.get("/pose/estimate").map(|c| c.1.as_str()), Some("foxglove.PoseInFrame"), "{channels:?}");
    let grid = received
        .get("/map/grid")
        .unwrap_or_else(|| panic!("no grid with cells within 60 s; got {:?}", received.keys()));
    assert!(grid["column_count"].as_u64().unwrap() > 0 && !grid["data"].as_str().unwrap().is_empty(), "{grid}");
    let pose =
        received.get("/pose/estimate").unwrap_or_else(|| panic!("no pose within 60 s; got {:?}", received.keys()));
    assert!(pose["pose"]["position"]["x"].is_number(), "{pose}");
    drop(client);

    // The run goes on to its end and writes its outputs as without a viewer.
    let output = run.wait_with_output().unwrap();
    assert!(output.status.success(), "the run failed: {}", String::from_utf8_lossy(&output.stderr));
    assert!(out.join("run.mcap").is_file());
    let _ = std::fs::remove_dir_all(&out);
}
