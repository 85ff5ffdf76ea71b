//! The fast evaluator of one decision stage: `J_k` on a block of grid
//! points from `J_{k+1}`, bit for bit what every option through
//! [`Drivetrain::step_from`] gives, with far fewer gas-law evaluations.
//!
//! It runs the three parts of the model's step function
//! ([`Drivetrain::exact_step`], [`Drivetrain::step_end`],
//! [`Drivetrain::finish`]) and shares and defers work:
//!
//! * The per-option part is computed once per stage, and where each option
//!   runs which course (torque-limited, crossing the switch pressure,
//!   displacement-limited) once per stage by bisection.
//! * All torque-limited options end at the same state, so only the first
//!   one (the one the maximisation keeps among equals) is evaluated.
//! * Every other option is first bounded: the costly half of the gas law
//!   (`energy_at` after a displacement-limited phase, `volume_for_energy`
//!   after a torque-limited one) is replaced by the cubic Hermite
//!   interpolant of the stored energy between grid points, exact in value
//!   and slope (`dE/dV = -p`) at both, within `h^4/384 * max |d4E/dV4|`
//!   (about 1e-6 J on the default grid) inside. A displacement-limited step
//!   moves the gas volume by the same amount from every start, so its end
//!   lies at the same place in the cell a fixed number of cells away: its
//!   bounds over a block are one loop over contiguous arrays.
//!   An end given by its stored energy is bounded by the chord of the
//!   cell it lies in and the chord lowered by the cell's sag.
//! * Only the options whose upper bound reaches the best lower bound at a
//!   point are finished exactly, so the maximum and the first maximising
//!   option are those of the full evaluation. Values the bounds already
//!   give exactly (ends at a known state, a constant reward over a level
//!   cell) are not evaluated again, and a known end an earlier option
//!   reached from the same start is not evaluated at all: same value, later
//!   index.
//!
//! [`Drivetrain::step_from`]: crate::model::Drivetrain::step_from
//! [`Drivetrain::exact_step`]: crate::model::Drivetrain::exact_step
//! [`Drivetrain::step_end`]: crate::model::Drivetrain::step_end
//! [`Drivetrain::finish`]: crate::model::Drivetrain::finish
//!
//! The parts, by idea: [`plan`] is one stage's inputs and rewards,
//! [`grid_data`] what every stage shares of the grid (the Hermite
//! interpolant and its bounds), [`layout`] where each option runs which
//! course on the grid, and [`solver`] the evaluation of `J_k` block by block.

mod grid_data;
mod layout;
mod plan;
mod solver;

pub(super) use grid_data::GridData;
pub(super) use layout::StageLayout;
pub(super) use plan::StagePlan;
pub(super) use solver::{Scratch, StageSolver, BLOCK};
