//! Integration tests of the planner library: the TSP solver on TSPLIB instances, solver
//! invariants as property tests, and the strategies on scripted viewpoint streams.

mod properties;
mod strategies;
mod tsplib_instances;
