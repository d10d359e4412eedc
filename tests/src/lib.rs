//! End-to-end tests that start the real processes through the launcher (see `tests/`).
//!
//! They need the workspace's binaries next to the test executable's profile folder: build them
//! first with `cargo build --release --workspace --bins` (the README's test command does).
