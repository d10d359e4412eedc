//! The live view: the recording's channels served over the Foxglove WebSocket protocol while the
//! run goes (`vantage run --foxglove [PORT]`), through the Foxglove SDK's server.
//!
//! The writer thread logs every message it writes to the file to the channel of the same topic
//! and schema here, so the stream and `run.mcap` carry the same messages; a client that connects
//! late sees what is logged from then on (the grid when it next changes, the poses within
//! 0.1 s). The server runs on the SDK's own threads and never blocks the writer: a slow client
//! loses its oldest messages, not the recording.

use std::collections::BTreeMap;
use std::sync::Arc;

/// The server and one channel per topic of the recording.
pub struct LiveView {
    context: Arc<::foxglove::Context>,
    server: Option<::foxglove::WebSocketServerHandle>,
    channels: BTreeMap<String, Arc<::foxglove::RawChannel>>,
}

impl std::fmt::Debug for LiveView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveView").field("port", &self.port()).field("channels", &self.channels.len()).finish()
    }
}

/// The server could not start (the port is taken, the address is not this machine's, ...).
#[derive(Debug, thiserror::Error)]
#[error("the Foxglove live view cannot listen on {host}:{port}: {message}")]
pub struct LiveViewError {
    pub host: String,
    pub port: u16,
    pub message: String,
}

impl LiveView {
    /// Starts serving on `host:port` (port 0: one the system picks; see [`LiveView::port`]).
    pub fn start(host: &str, port: u16) -> Result<LiveView, LiveViewError> {
        let context = ::foxglove::Context::new();
        let server = ::foxglove::WebSocketServer::new()
            .name("vantage")
            .bind(host, port)
            .context(&context)
            .start_blocking()
            .map_err(|e| LiveViewError { host: host.to_string(), port, message: e.to_string() })?;
        Ok(LiveView { context, server: Some(server), channels: BTreeMap::new() })
    }

    /// The port the server listens on.
    pub fn port(&self) -> Option<u16> {
        self.server.as_ref().map(|s| s.port())
    }

    /// Opens the channel of `topic` (once; later calls are no-ops), advertised to every client.
    pub fn open(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema: &[u8],
        encoding: &str,
    ) -> Result<(), String> {
        if self.channels.contains_key(topic) {
            return Ok(());
        }
        let schema = ::foxglove::Schema::new(schema_name, schema_encoding, schema.to_vec());
        let built = ::foxglove::ChannelBuilder::new(topic)
            .message_encoding(encoding)
            .schema(schema)
            .context(&self.context)
            .build_raw()
            .map_err(|e| format!("the live view's channel {topic}: {e}"))?;
        self.channels.insert(topic.to_string(), built);
        Ok(())
    }

    /// Sends one message of `topic` to the clients subscribed to it.
    pub fn log(&self, topic: &str, stamp_ns: u64, data: &[u8]) {
        if let Some(channel) = self.channels.get(topic) {
            channel.log_with_meta(data, ::foxglove::PartialMetadata { log_time: Some(stamp_ns) });
        }
    }

    /// Closes the connections and stops the server.
    pub fn stop(mut self) {
        for channel in self.channels.values() {
            channel.close();
        }
        if let Some(server) = self.server.take() {
            // Waits until the clients were told and the connections closed.
            server.stop().wait_blocking();
        }
    }
}
