//! The PHHS model: pure Rust physics and controller, independent of FMI.

pub mod accumulator;
pub mod control;
pub mod cycles;
pub mod drivetrain;
pub mod fields;
pub mod memory;
pub mod objective;
pub mod params;
pub mod tables;
pub mod vehicle;

pub use accumulator::Accumulator;
pub use control::{ModelTables, Notice, TablesError, TimeTolerance};
pub use drivetrain::{Decision, Drivetrain, Energies, Mode, OperatingPoint, State};
pub use memory::{ControlMemory, Notices};
pub use params::{
    ControlMode, Cycle, InputError, InputField, Inputs, ParamError, ParamField, Params,
};

/// Parameters, inputs and state of one PHHS, with the step function.
///
/// Time is kept by the caller and passed in: the model needs it only for
/// the time-indexed DP schedule.
///
/// The model owns the DP tables its controller needs (decoded on first
/// use, see [`ModelTables`]); they go with it.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    drivetrain: Drivetrain,
    tables: ModelTables,
    pub inputs: Inputs,
    pub state: State,
    /// The tolerance of the clock the model's times come from (see
    /// [`Model::set_time_tolerance`]).
    time_tolerance: TimeTolerance,
}

impl Default for Model {
    fn default() -> Self {
        Model::new(Params::default())
    }
}

impl Model {
    /// A model at its initial state. `params` are not validated here; call
    /// [`Model::check`] before stepping.
    pub fn new(params: Params) -> Self {
        let drivetrain = Drivetrain::new(&params);
        let state = drivetrain.initial_state();
        Model {
            drivetrain,
            tables: ModelTables::for_params(&params),
            inputs: Inputs::default(),
            state,
            time_tolerance: TimeTolerance::EXACT,
        }
    }

    pub fn params(&self) -> &Params {
        &self.drivetrain.params
    }

    pub fn drivetrain(&self) -> &Drivetrain {
        &self.drivetrain
    }

    pub fn accumulator(&self) -> &Accumulator {
        &self.drivetrain.accumulator
    }

    /// The DP tables of this model's controller.
    pub fn tables(&self) -> &ModelTables {
        &self.tables
    }

    /// Puts `tables` in place of the model's own, for testing what the model
    /// and the instance do with unusable ones.
    #[cfg(test)]
    pub(crate) fn replace_tables(&mut self, tables: ModelTables) {
        self.tables = tables;
    }

    /// Replaces the parameters and restarts from the initial state they
    /// define. The decoded tables stay when the new parameters need the same
    /// ones (same `control.mode`, and `control.cycle` for `dpSchedule`).
    pub fn set_params(&mut self, params: Params) {
        self.tables.fit(&params);
        self.drivetrain = Drivetrain::new(&params);
        self.state = self.drivetrain.initial_state();
    }

    /// Checks that the parameters are consistent and the controller can
    /// run; decodes the DP tables the controller needs, if not yet done.
    pub fn check(&self) -> Result<(), ModelError> {
        self.params().validate().map_err(ModelError::Parameter)?;
        self.tables.check().map_err(ModelError::Tables)
    }

    /// Sets the tolerance of the clock the model's times come from: times
    /// closer than it are one time, so a `dpSchedule` stage boundary within
    /// it of a step's start or end is taken as that start or end
    /// (docs/model.md, "Conventions"). [`TimeTolerance::EXACT`], the
    /// default, for exact times; the schedule allows at least for the
    /// rounding of multiples of a step. Set it whenever the clock's origin
    /// changes; the model evaluates it at each time it compares.
    pub fn set_time_tolerance(&mut self, tolerance: TimeTolerance) {
        self.time_tolerance = tolerance;
    }

    /// The controller's decision at `time_s` for the current state and inputs.
    pub fn decision(&self, time_s: f64) -> Decision {
        control::decide(
            &self.drivetrain,
            &self.tables,
            time_s,
            &self.time_tolerance,
            &self.state,
            &self.inputs,
        )
    }

    /// Instantaneous outputs at `time_s`.
    pub fn operating_point(&self, time_s: f64) -> OperatingPoint {
        let decision = self.decision(time_s);
        self.drivetrain
            .operating_point(&self.state, &self.inputs, &decision)
    }

    /// Advances the model from `time_s` (time since the start of the run)
    /// by `duration_s` with the current inputs. Returns the notices the
    /// controller raised for the first time in this step, for the log (see
    /// [`Model::notice`]); each notice is raised once per run, the
    /// record of it is part of `state`.
    pub fn step(&mut self, time_s: f64, duration_s: f64) -> Notices {
        control::advance(
            &self.drivetrain,
            &self.tables,
            &mut self.state,
            &self.inputs,
            time_s,
            duration_s,
            &self.time_tolerance,
        )
    }

    /// What the message of one notice returned by [`Model::step`] says. Its
    /// times count from the start of the run, as the model's do; the
    /// instance words them on the importer's time axis too.
    pub fn notice(&self, notice: Notices) -> Notice {
        control::notice(notice, self.params(), &self.state.control, &self.tables)
    }
}

/// Why a model cannot run.
#[derive(Clone, Debug, PartialEq)]
pub enum ModelError {
    /// A parameter breaks one of the rules.
    Parameter(ParamError),
    /// The DP tables the control mode needs are unusable.
    Tables(TablesError),
}

impl std::fmt::Display for ModelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ModelError::Parameter(e) => e.fmt(f),
            ModelError::Tables(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for ModelError {}
