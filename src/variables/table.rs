//! The entries of the variable table: every variable of the FMU, in value
//! reference order, and the enumeration types they use.

use super::macros::{declared_max, declared_min, evaluate, kind_mask};
use super::{Access, EnumType, OutputValues, Variable, View};
use crate::model::{ControlMode, Cycle, InputField, ParamField, State};

pub const CONTROL_MODE_TYPE: EnumType = EnumType {
    name: "ControlMode",
    items: &[
        (
            ControlMode::Fixed.name(),
            ControlMode::Fixed as i32,
            "fixed displacement and ratio (the paper's rule without DP)",
        ),
        (
            ControlMode::DpSchedule.name(),
            ControlMode::DpSchedule as i32,
            "DP optimum of the baked cycle, closed loop in the state",
        ),
        (
            ControlMode::DpPolicy.name(),
            ControlMode::DpPolicy as i32,
            "cycle-independent DP-derived state-feedback policy",
        ),
        (
            ControlMode::External.name(),
            ControlMode::External as i32,
            "displacement and ratio from the command inputs",
        ),
    ],
};

pub const CYCLE_TYPE: EnumType = EnumType {
    name: "DriveCycle",
    items: &[
        (
            Cycle::Udds.name(),
            Cycle::Udds as i32,
            "US EPA Urban Dynamometer Driving Schedule",
        ),
        (
            Cycle::Jp1015.name(),
            Cycle::Jp1015 as i32,
            "Japanese 10-15 mode",
        ),
    ],
};

const PA: Option<&str> = Some("Pa");
const MPA: Option<&str> = Some("MPa");
const M3: Option<&str> = Some("m3");
const LITRE: Option<&str> = Some("L");
const M3_PER_REV: Option<&str> = Some("m3/rev");
const L_PER_REV: Option<&str> = Some("L/rev");
const RAD_PER_S: Option<&str> = Some("rad/s");
const RPM: Option<&str> = Some("rpm");
const JOULE: Option<&str> = Some("J");
const KJ: Option<&str> = Some("kJ");
const NM: Option<&str> = Some("N.m");
const ONE: Option<&str> = Some("1");

variable_table! {
    // ---- inputs ----
    real_input!("vehicle.speed", speed_mps, Some("m/s"), Some("km/h"),
        "Vehicle speed (forward, >= 0); in the bench set-up the flywheel speed in rad/s"),
    real_input!("vehicle.torqueDemand", torque_demand_nm, NM, None,
        "Wheel torque demanded by the vehicle: > 0 traction, < 0 braking"),
    real_input!("control.displacementCommand", displacement_command_m3_per_rev, M3_PER_REV, L_PER_REV,
        "Pump/motor displacement command, used when control.mode = external (saturated at pump.maxDisplacement)"),
    real_input!("control.ratioCommand", ratio_command, ONE, None,
        "Coupler ratio command (> 0), used when control.mode = external"),
    // ---- outputs ----
    real_output!("phhs.wheelTorque", NM, None, true, |v| v.op.wheel_torque_nm,
        "PHHS torque at the wheels, signed like vehicle.torqueDemand"),
    real_output!("brake.frictionTorque", NM, None, true, |v| v.op.friction_torque_nm,
        "Braking torque left to the friction brakes (>= 0)"),
    real_output!("motor.torqueDemand", NM, None, true, |v| v.op.motor_torque_nm,
        "Traction torque left to the electric motor (>= 0)"),
    real_output!("accumulator.pressure", PA, MPA, false, |v| v.op.pressure_pa,
        "Accumulator gas pressure (gauge)"),
    state_output!("accumulator.gasVolume", M3, LITRE, gas_volume_m3,
        "Accumulator gas volume"),
    state_output!("accumulator.energy", JOULE, KJ, stored_energy_j,
        "Energy stored in the accumulator above the minimum-pressure state (eq. 4)"),
    real_output!("accumulator.stateOfCharge", ONE, None, false,
        |v| v.state.stored_energy_j / v.accumulator.capacity_j,
        "Stored energy over the energy at maximum pressure (0 empty, 1 full)"),
    real_output!("pump.displacement", M3_PER_REV, L_PER_REV, true, |v| v.op.displacement_m3_per_rev,
        "Effective pump/motor displacement, after the torque limit"),
    real_output!("pump.speed", RAD_PER_S, RPM, true, |v| v.op.pump_speed_rad_per_s,
        "Pump/motor shaft speed while the clutch is engaged, else 0"),
    real_output!("pump.flow", Some("m3/s"), Some("L/min"), true, |v| v.op.flow_m3_per_s,
        "Net oil flow into the accumulator (> 0 charging)"),
    real_output!("coupler.ratio", ONE, None, true, |v| v.op.ratio,
        "Coupler ratio in use (the commanded one while the clutch is open)"),
    boolean_output!("clutch.engaged", true, |v| v.op.clutch_engaged,
        "Whether the clutch connects the pump/motor to the driveline"),
    integer_output!("phhs.mode", Some(0.0), Some(5.0), true, |v| v.op.mode as i32,
        "Operating mode: 0 idle, 1 regenerating, 2 motoring, 3 full, 4 depleted, 5 over-speed"),
    state_output!("energy.braking", JOULE, KJ, energy.braking_j,
        "Cumulative braking energy demanded at the wheels"),
    state_output!("energy.recovered", JOULE, KJ, energy.recovered_j,
        "Cumulative energy stored in the accumulator while braking"),
    state_output!("energy.reused", JOULE, KJ, energy.reused_j,
        "Cumulative energy delivered to the wheels by motoring"),
    state_output!("energy.friction", JOULE, KJ, energy.friction_j,
        "Cumulative braking energy left to the friction brakes"),
    real_output!("energy.recoveryEfficiency", ONE, None, false, |v| v.state.energy.recovery_efficiency(),
        "energy.recovered / energy.braking (0 before any braking)"),
    state_output!("energy.traction", JOULE, KJ, energy.traction_j,
        "Cumulative traction energy demanded at the wheels"),
    state_output!("energy.motor", JOULE, KJ, energy.motor_j,
        "Cumulative traction energy left to the electric motor"),
    state_output!("energy.losses", JOULE, KJ, energy.losses_j,
        "Cumulative pump/motor mechanical and leakage losses"),
    state_output!("energy.discharged", JOULE, KJ, energy.discharged_j,
        "Cumulative energy drawn from the accumulator while motoring"),
    // ---- parameters ----
    enum_param!("control.mode", control_mode, &CONTROL_MODE_TYPE, |p| p.control_mode as i32,
        |p, v| ControlMode::from_index(v).map(|m| p.control_mode = m).is_some(),
        "Controller: fixed, dpSchedule, dpPolicy or external"),
    enum_param!("control.cycle", control_cycle, &CYCLE_TYPE, |p| p.control_cycle as i32,
        |p, v| Cycle::from_index(v).map(|c| p.control_cycle = c).is_some(),
        "Baked drive cycle used by control.mode = dpSchedule"),
    real_param!("control.fixedDisplacement", fixed_displacement_m3_per_rev, M3_PER_REV, L_PER_REV,
        "Displacement of the fixed rule (paper: 0.035 L/rev on UDDS, 0.02 L/rev on 10-15)"),
    real_param!("control.fixedRatio", fixed_ratio, ONE, None,
        "Coupler ratio of the fixed rule"),
    real_param!("control.ratioLow", ratio_low, ONE, None,
        "Low coupler ratio offered to the DP controller"),
    real_param!("control.ratioHigh", ratio_high, ONE, None,
        "High coupler ratio offered to the DP controller"),
    real_param!("control.minSpeed", min_speed_mps, Some("m/s"), Some("km/h"),
        "The clutch stays open at or below this vehicle speed"),
    real_param!("vehicle.mass", vehicle_mass_kg, Some("kg"), None,
        "Vehicle mass (used by the DP tables; the FMU takes the torque demand as input)"),
    real_param!("vehicle.tireRadius", tire_radius_m, Some("m"), None,
        "Tyre rolling radius r"),
    real_param!("vehicle.transmissionRatio", transmission_ratio, ONE, None,
        "Transmission ratio i0"),
    real_param!("vehicle.finalDriveRatio", final_drive_ratio, ONE, None,
        "Final drive ratio ig"),
    real_param!("pump.maxDisplacement", max_displacement_m3_per_rev, M3_PER_REV, L_PER_REV,
        "Maximum pump/motor displacement"),
    real_param!("pump.ratedSpeed", rated_speed_rad_per_s, RAD_PER_S, RPM,
        "Rated pump/motor speed; the clutch does not engage above it (eq. 19)"),
    real_param!("pump.efficiency", pump_efficiency, ONE, None,
        "Mechanical efficiency of the pump/motor"),
    real_param!("pump.leakage", leakage_m3_per_s_per_pa, Some("m3/(s.Pa)"), Some("L/(min.MPa)"),
        "Leakage coefficient: leakage flow = pump.leakage * pressure while the pump is engaged"),
    real_param!("accumulator.prechargePressure", precharge_pressure_pa, PA, MPA,
        "Gas precharge pressure p0"),
    real_param!("accumulator.prechargeVolume", precharge_volume_m3, M3, LITRE,
        "Gas volume at the precharge pressure V0"),
    real_param!("accumulator.minPressure", min_pressure_pa, PA, MPA,
        "Minimum working pressure (the empty accumulator)"),
    real_param!("accumulator.maxPressure", max_pressure_pa, PA, MPA,
        "Maximum working pressure (the full accumulator)"),
    real_param!("accumulator.polytropicExponent", polytropic_exponent, ONE, None,
        "Polytropic exponent n of the gas"),
    real_param!("accumulator.initialPressure", initial_pressure_pa, PA, MPA,
        "Accumulator pressure at the start"),
}
