//! Integration tests of the planner library: the TSP solver on TSPLIB instances, solver
//! invariants as property tests, the strategies on scripted viewpoint streams, and the replay of
//! a recorded mission.

mod properties;
mod replay;
mod strategies;
mod tsplib_instances;
