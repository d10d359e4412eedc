//! Benchmarks (`benches/`, criterion) and the transport latency harness (`src/bin/latency.rs`).
//!
//! Performance targets are measured here and reported in issue notes; tests never assert on time.
