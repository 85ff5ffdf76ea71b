//! The optimiser: dynamic programming over a known drive cycle
//! (docs/model.md, "Dynamic programming"), on the FMU's own step function.

pub mod backward;
pub mod bake;
pub mod forward;
pub mod problem;
mod stage;

pub use backward::{solve, solve_reference, Solution};
pub use forward::{Run, StageRecord, Totals};
pub use problem::{dp_options, road_load, Problem, DEFAULT_GRID_POINTS};
