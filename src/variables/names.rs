//! The model's errors and notices in the FMU's words: each field named by
//! its variable, each value with the variable's unit, each control mode and
//! cycle by its enumeration item. The model reports in its own terms; the
//! instance (and the optimiser's command line) log these.

use super::{FmuNames, CONTROL_MODE_TYPE};
use crate::model::control::{Mismatch, NoticeDetail};
use crate::model::fields::Names;
use crate::model::{
    ControlMode, InputError, InputField, ModelError, Notice, ParamError, ParamField, TablesError,
};

/// `parameter accumulator.minPressure: must be >= ...`.
pub fn param_error(error: &ParamError) -> String {
    error.describe(&FmuNames)
}

/// `input vehicle.speed: must be >= 0 ...`.
pub fn input_error(error: &InputError) -> String {
    error.describe(&FmuNames)
}

/// What an input value breaks, without the input's name.
pub fn input_rule(error: &InputError) -> String {
    error.rule(&FmuNames)
}

/// `control.mode = dpSchedule: the baked udds schedule is unusable: ...`.
pub fn tables_error(error: &TablesError) -> String {
    format!("{}: {}", mode_setting(error.mode), error.reason)
}

pub fn model_error(error: &ModelError) -> String {
    match error {
        ModelError::Parameter(e) => param_error(e),
        ModelError::Tables(e) => tables_error(e),
    }
}

/// `control.mode = dpSchedule`.
pub fn mode_setting(mode: ControlMode) -> String {
    let name = FmuNames.name(ParamField::control_mode);
    let item = CONTROL_MODE_TYPE
        .item_name(mode as i32)
        .unwrap_or(mode.name());
    format!("{name} = {item}")
}

/// A time `run_s` after the start of the run, on the importer's time axis
/// where the run started at `run_start_s`: `t = 123.000 s (23.000 s into the
/// run)`, or `t = 23.000 s` for a run that started at 0.
fn time_in_run(run_s: f64, run_start_s: f64) -> String {
    if run_start_s == 0.0 {
        format!("t = {run_s:.3} s")
    } else {
        format!(
            "t = {:.3} s ({run_s:.3} s into the run)",
            run_start_s + run_s
        )
    }
}

/// The log message of a raised notice. The notice's times count from the
/// start of the run (the model's time axis); `run_start_s` is where the run
/// started on the importer's, so that the message gives its times on that
/// axis too.
pub fn notice(notice: &Notice, run_start_s: f64) -> String {
    let mode = mode_setting(notice.mode);
    match notice.detail {
        NoticeDetail::DepartedFromCycle {
            cycle,
            time_s,
            speed_mps,
            cycle_speed_mps,
        } => format!(
            "{mode}: at {} the vehicle speed {speed_mps:.3} m/s departs from the baked {} cycle \
             ({cycle_speed_mps:.3} m/s); the schedule stays closed-loop in the accumulator state \
             but is no longer the optimum for this run",
            time_in_run(time_s, run_start_s),
            cycle.name()
        ),
        NoticeDetail::ParametersDiffer(Some(Mismatch {
            field,
            value,
            baked,
        })) => format!(
            "{mode}: parameter {} = {value} differs from {baked}, the value the DP tables were \
             computed with; their decisions are no longer optimal",
            FmuNames.name(field)
        ),
        NoticeDetail::ParametersDiffer(None) => {
            format!("{mode}: parameters differ from the DP tables'")
        }
        NoticeDetail::PastEndOfCycle { cycle, end_s } => format!(
            "{mode}: the run goes on past the end of the baked {} cycle (at {}); the clutch \
             stays open from there",
            cycle.name(),
            time_in_run(end_s, run_start_s)
        ),
        NoticeDetail::Unknown(bits) => format!("{mode}: notice {bits:#04x}"),
    }
}

/// The parameters the baked DP tables depend on, by variable name, with
/// their values in `params`: what a table records of the parameters it was
/// computed with.
pub fn dp_table_parameters(params: &crate::model::Params) -> Vec<(String, f64)> {
    params
        .dp_table_values()
        .map(|(field, value)| (FmuNames.name(field).to_string(), value))
        .collect()
}

/// The variable name of parameter `field`.
pub fn parameter_name(field: ParamField) -> &'static str {
    FmuNames.name(field)
}

/// The variable name of input `field`.
pub fn input_name(field: InputField) -> &'static str {
    FmuNames.name(field)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::tables::baked_tables;
    use crate::model::tables::format::{PolicyTable, ScheduleTable};
    use crate::model::{Inputs, Params};

    #[test]
    fn errors_name_variables_with_units() {
        let p = Params {
            min_pressure_pa: 4e6,
            ..Params::default()
        };
        assert_eq!(
            param_error(&p.validate().unwrap_err()),
            "parameter accumulator.minPressure: must be >= accumulator.prechargePressure \
             (5000000 Pa), got 4000000 Pa"
        );
        let p = Params {
            pump_efficiency: 1.5,
            ..Params::default()
        };
        assert_eq!(
            param_error(&p.validate().unwrap_err()),
            "parameter pump.efficiency: must lie in (0, 1], got 1.5"
        );
        let e = Inputs::check(InputField::speed_mps, -3.0).unwrap_err();
        assert_eq!(
            input_error(&e),
            "input vehicle.speed: must be >= 0 (the model drives forwards), got -3 m/s"
        );
    }

    #[test]
    fn notices_give_their_times_on_the_importers_axis_too() {
        let departed = Notice {
            mode: ControlMode::DpSchedule,
            detail: NoticeDetail::DepartedFromCycle {
                cycle: crate::model::Cycle::Jp1015,
                time_s: 30.0,
                speed_mps: 12.0,
                cycle_speed_mps: 9.0,
            },
        };
        let from_zero = notice(&departed, 0.0);
        assert!(
            from_zero.starts_with("control.mode = dpSchedule: at t = 30.000 s the vehicle speed"),
            "{from_zero}"
        );
        let from_100 = notice(&departed, 100.0);
        assert!(
            from_100.contains("at t = 130.000 s (30.000 s into the run) the vehicle speed"),
            "{from_100}"
        );
        let past_end = Notice {
            mode: ControlMode::DpSchedule,
            detail: NoticeDetail::PastEndOfCycle {
                cycle: crate::model::Cycle::Jp1015,
                end_s: 660.0,
            },
        };
        assert!(notice(&past_end, 0.5).contains(
            "past the end of the baked jp1015 cycle (at t = 660.500 s (660.000 s into the run))"
        ));
    }

    /// The tables record the parameters under the names this build gives
    /// them, in the same order.
    #[test]
    fn the_baked_tables_record_the_table_s_names() {
        let expected: Vec<String> = dp_table_parameters(&Params::default())
            .into_iter()
            .map(|(name, _)| name)
            .collect();
        let [udds, jp1015, policy] = baked_tables();
        let recorded = [
            ScheduleTable::decode(udds).unwrap().header.parameters,
            ScheduleTable::decode(jp1015).unwrap().header.parameters,
            PolicyTable::decode(policy).unwrap().header.parameters,
        ];
        for parameters in recorded {
            let names: Vec<String> = parameters.into_iter().map(|(name, _)| name).collect();
            assert_eq!(names, expected);
        }
    }
}
