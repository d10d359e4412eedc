//! Viewpoint generation for integrated exploration, coverage and object verification (the
//! paper's sections 4.1, 4.2 and 5.2), and the timing of its regeneration (4.3, 5.3).
//!
//! The input is an occupancy grid (`Grid<i8>`: -1 unknown, 0..100) classified once into a
//! [`MapView`] (free, occupied, clearance, where the robot fits), and a [`DistanceField`] of
//! path distances from the robot over the cells where it fits. From those:
//!
//! - [`frontiers`] and [`exploration_viewpoint`]: V_e, the closest reachable frontier-cluster
//!   candidate; exploration is complete when none is reachable.
//! - [`CoverageTargets::extract`], [`coverage_viewpoints`]: V_c, a minimum set of candidates
//!   (skeleton junctions plus auxiliary ones) that sees every coverable target not yet covered;
//!   [`CoverageState`] records what real camera frames covered.
//! - [`verification_viewpoints`]: V_v, one viewpoint per group of low-confidence objects whose
//!   verification disks share a reachable, placeable point in line of sight of each.
//! - [`Regenerator`]: which sets to regenerate on a grid update or a new object, and why.
//! - [`Generator`]: all of the above as one state machine over a tick's inputs (grid, camera
//!   frames, objects, the planner's target, the navigator's report), with every rule of what is
//!   settled, retried and given up; the process only converts messages for it.
//! - [`inspect`] and [`draw_png`]: what the generator publishes for one map, drawn.
//!
//! Architecture invariant: pure computation on plain data. No IPC, no clock, no message types
//! (the codes are `vantage_vocab`'s); every random draw comes
//! from a generator seeded by the configuration; the one thread is a scoped one that finds the
//! frontiers while the distance field is computed. The only I/O is writing a PNG
//! ([`draw_png`] for the inspection command, `Image::write_png` for the launcher's
//! `mission.png`).

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod config;
pub mod coverage;
mod draw;
pub mod frontier;
mod generator;
pub mod heights;
mod map;
pub mod setcover;
pub mod skeleton;
mod timing;
pub mod verification;

pub use config::{CameraHead, ViewpointConfig};
pub use coverage::{
    CameraView, CandidateKind, CoverageCandidate, CoverageLayers, CoverageResult, CoverageState, CoverageTarget,
    CoverageTargets, CoverageViewpoint, VerticalView, coverage_candidates, coverage_layers, coverage_viewpoints,
    coverage_viewpoints_with, informative_band, target_visible, visibility,
};
pub use draw::{Image, InspectionLayers, draw_png, inspect, render};
pub use frontier::{
    ExplorationCandidate, ExplorationResult, FrontierCluster, exploration_viewpoint, frontier_cells, frontiers,
};
pub use generator::{
    CameraFrame, CoverageCause, Event, Generator, GeneratorInput, GeneratorOutput, NavReport, NavState, ObjectReport,
    PublishedSets, Recorded, STREAM, STREAM_VERSION, TourTarget, Viewpoint, ViewpointKind, ViewpointTriggers,
};
pub use map::{DistanceField, MapView, headings_towards, occupancy_from_reachable, sector_headings};
pub use setcover::{
    ExactBudget, ExactStats, exact_set_cover, exact_set_cover_stats, greedy_set_cover, plain_greedy_set_cover,
};
pub use skeleton::{junctions, skeleton};
pub use timing::{COVERAGE_TRIGGERS, Regenerator};
pub use vantage_grid::occupancy::crop_to_known;
pub use verification::{
    LowConfidenceObject, VerificationResult, VerificationViewpoint, verification_viewpoints, verifying_cells,
};

/// The most headings (and objects) one viewpoint carries: `vantage_msg::MAX_VIEWPOINT_HEADINGS`.
pub const MAX_HEADINGS: usize = 8;

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum ViewpointError {
    /// A configuration value is out of range.
    #[error("viewpoints configuration: {0}")]
    Config(String),
    /// The grid's cells do not match its geometry.
    #[error("the grid has {got} cells but its geometry has {expected}")]
    GridSize { expected: usize, got: usize },
    /// Inputs computed on different grids were combined (a programming error in the caller).
    #[error("inputs do not belong together: {0}")]
    Mismatch(&'static str),
    /// A computation on a helper thread panicked.
    #[error("{0} panicked")]
    Panicked(&'static str),
    /// Writing or encoding an image failed (the message names the file).
    #[error(transparent)]
    File(#[from] vantage_record::WriteError),
}
