//! A DP problem: the stages of a drive cycle, the options, the objective
//! and the state grid, all built from the FMU's own parameters and models.

use crate::model::control::grid::VolumeGrid;
use crate::model::control::lookahead::{options_for, paper_displacements, Judge};
use crate::model::cycles::SpeedTrace;
use crate::model::objective::{ElectricVehicle, Objective};
use crate::model::vehicle::{RoadLoad, Stage};
use crate::model::{Decision, Drivetrain, Params};
use crate::variables::names;

/// Default number of gas-volume grid points
/// (docs/model.md, "Dynamic programming").
pub const DEFAULT_GRID_POINTS: usize = 1000;

#[derive(Clone, Debug)]
pub struct Problem {
    pub drivetrain: Drivetrain,
    pub cycle_name: String,
    /// The cycle's speed at every stage boundary.
    pub boundary_speed_mps: Vec<f64>,
    /// Constant inputs per stage, from the backward road-load model.
    pub stages: Vec<Stage>,
    /// Option 0 is the open clutch.
    pub options: Vec<Decision>,
    pub objective: Objective,
    pub ev: ElectricVehicle,
    pub grid: VolumeGrid,
}

/// The road-load model for `params`: the vehicle of
/// docs/model.md, "Road load", with the mass and tyre radius the FMU is
/// parameterised with.
pub fn road_load(params: &Params) -> RoadLoad {
    RoadLoad {
        mass_kg: params.vehicle_mass_kg,
        tire_radius_m: params.tire_radius_m,
        ..RoadLoad::default()
    }
}

/// The 41 options of the decision set
/// (docs/model.md, "Dynamic programming") for `params`' two coupler ratios.
pub fn dp_options(params: &Params) -> Vec<Decision> {
    options_for(
        &paper_displacements(),
        [params.ratio_low, params.ratio_high],
    )
}

impl Problem {
    /// The problem of `trace` in stages of `stage_s` seconds (the trace is
    /// resampled when its own interval differs; a stage takes the mean speed
    /// and acceleration of its interval) on a grid of `grid_points`.
    pub fn for_cycle(
        params: &Params,
        trace: &SpeedTrace,
        stage_s: f64,
        grid_points: usize,
        objective: Objective,
    ) -> Result<Problem, String> {
        params.validate().map_err(|e| names::param_error(&e))?;
        if !(stage_s.is_finite() && stage_s > 0.0) {
            return Err(format!("the stage length must be > 0 s, got {stage_s}"));
        }
        if grid_points < 2 {
            return Err(format!(
                "the grid needs at least 2 points, got {grid_points}"
            ));
        }
        let same_interval = (trace.sample_interval_s - stage_s).abs() <= 1e-12 * stage_s;
        let staged = if same_interval {
            trace.clone()
        } else {
            trace.resampled(stage_s)
        };
        let stages = road_load(params).stages(&staged);
        if stages.is_empty() {
            return Err("the cycle has no stages".to_string());
        }
        let drivetrain = Drivetrain::new(params);
        Ok(Problem {
            grid: VolumeGrid::new(&drivetrain.accumulator, grid_points),
            drivetrain,
            cycle_name: trace.name.clone(),
            boundary_speed_mps: staged.speed_mps,
            stages,
            options: dp_options(params),
            objective,
            ev: ElectricVehicle::for_params(params),
        })
    }

    pub fn params(&self) -> &Params {
        &self.drivetrain.params
    }

    pub fn judge(&self) -> Judge<'_> {
        Judge {
            drivetrain: &self.drivetrain,
            objective: self.objective,
            ev: &self.ev,
        }
    }

    /// Whether every option of stage `k` leaves the clutch open, so that the
    /// stage has nothing to decide.
    pub fn is_idle(&self, k: usize) -> bool {
        let inputs = self.stages[k].inputs();
        self.options
            .iter()
            .all(|d| self.drivetrain.exact_step(&inputs, d, 1.0).is_err())
    }

    /// The same problem with another objective.
    pub fn with_objective(&self, objective: Objective) -> Problem {
        Problem {
            objective,
            ..self.clone()
        }
    }

    /// The same problem restricted to `options` (indices into the full set,
    /// which must include 0, the open clutch).
    pub fn with_options(&self, indices: &[usize]) -> Problem {
        Problem {
            options: indices.iter().map(|&i| self.options[i]).collect(),
            ..self.clone()
        }
    }
}
