//! Pump/motor, torque coupler and clutch: the operating point for given
//! inputs, and the exact advance of the accumulator state over a step.
//!
//! Inside a step the inputs and the controller's decision are constant, so the
//! system moves through at most three phases, each with a closed form when
//! leakage is zero:
//!
//! * pumping (braking): displacement-limited (constant flow) while
//!   `p < p_switch`, then torque-limited (constant power, eq. 17), then "full"
//!   at `p_max` with the clutch open;
//! * motoring (traction): torque-limited (constant power) while `p > p_switch`,
//!   then displacement-limited, then "depleted" at `p_min` with the clutch open.
//!
//! The phase boundaries are located exactly in the gas volume, so the result of
//! a step does not depend on how the master splits time. With leakage the flow
//! depends on pressure and the phases are integrated by RK4 with a bounded
//! substep and the same exact event location.
//!
//! This file holds what both share: the engagement, the operating point and
//! the energy bookkeeping of a step; [`exact`] is the closed form without
//! leakage, [`leaky`] the integration with it.

use std::f64::consts::TAU;

use super::accumulator::Accumulator;
use super::memory::ControlMemory;
use super::params::{Inputs, Params};

mod exact;
mod leaky;
pub use exact::{Course, ExactStep, StepEnd};

/// What the controller asks of the PHHS for one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// Whether the clutch may engage at all.
    pub engage: bool,
    pub displacement_m3_per_rev: f64,
    /// Coupler ratio `i`.
    pub ratio: f64,
}

impl Decision {
    pub const CLUTCH_OPEN: Decision = Decision {
        engage: false,
        displacement_m3_per_rev: 0.0,
        ratio: 0.0,
    };
}

/// The `phhs.mode` output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    Idle = 0,
    Regenerating = 1,
    Motoring = 2,
    Full = 3,
    Depleted = 4,
    OverSpeed = 5,
}

/// Cumulative energies, all in joules and all non-decreasing.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// Braking energy demanded at the wheels.
    pub braking_j: f64,
    /// Energy stored in the accumulator while braking (exact integral of p dV).
    pub recovered_j: f64,
    /// Energy delivered to the wheels by motoring.
    pub reused_j: f64,
    /// Braking energy left to the friction brakes.
    pub friction_j: f64,
    /// Traction energy demanded at the wheels.
    pub traction_j: f64,
    /// Traction energy left to the electric motor.
    pub motor_j: f64,
    /// Pump/motor mechanical and leakage losses.
    pub losses_j: f64,
    /// Energy drawn from the accumulator while motoring.
    pub discharged_j: f64,
}

impl Energies {
    /// `recovered / braking`, 0 before any braking.
    pub fn recovery_efficiency(&self) -> f64 {
        if self.braking_j > 0.0 {
            self.recovered_j / self.braking_j
        } else {
            0.0
        }
    }

    /// Change of stored energy implied by the flows at the wheels:
    /// `braking - friction - losses - reused`. Equals the change of
    /// accumulator energy when the balance closes.
    pub fn implied_storage_change_j(&self) -> f64 {
        self.braking_j - self.friction_j - self.losses_j - self.reused_j
    }
}

/// The PHHS's dynamic state: everything a step changes.
///
/// The stored energy is carried beside the gas volume (both exact functions
/// of each other) so that pressure, energy and state of charge need no
/// transcendental function: `p V = (n-1) E + p_min V_empty`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    pub gas_volume_m3: f64,
    /// Energy stored above the empty state (eq. 4).
    pub stored_energy_j: f64,
    pub energy: Energies,
    /// What the controller remembers between steps (see [`ControlMemory`]).
    pub control: ControlMemory,
}

/// Where one step leaves the gas, and the energy flows of the step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    pub volume_m3: f64,
    pub energy_j: f64,
    pub flows: Energies,
}

/// Instantaneous values at the current state and inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OperatingPoint {
    pub mode: Mode,
    pub clutch_engaged: bool,
    pub pressure_pa: f64,
    /// Effective displacement, after the torque limit of eq. 17.
    pub displacement_m3_per_rev: f64,
    pub ratio: f64,
    pub pump_speed_rad_per_s: f64,
    /// Net flow into the accumulator.
    pub flow_m3_per_s: f64,
    /// PHHS torque at the wheels, signed like the demand.
    pub wheel_torque_nm: f64,
    /// Braking torque left to the friction brakes, >= 0.
    pub friction_torque_nm: f64,
    /// Traction torque left to the electric motor, >= 0.
    pub motor_torque_nm: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Direction {
    Pumping,
    Motoring,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Limit {
    Displacement,
    Torque,
}

/// An engaged pump/motor for one step: everything that does not depend on
/// the gas volume.
#[derive(Clone, Copy, Debug)]
struct Engagement {
    direction: Direction,
    displacement_m3_per_rev: f64,
    ratio: f64,
    pump_speed_rad_per_s: f64,
    /// Wheel torque per unit `p * q`.
    wheel_torque_per_pq: f64,
    demand_abs_nm: f64,
    /// Geometric flow when displacement-limited.
    flow_m3_per_s: f64,
    /// Hydraulic power `p * Q_geom` when torque-limited.
    torque_limited_power_w: f64,
    /// Pressure at which the torque limit starts (pumping) or ends (motoring).
    switch_pressure_pa: f64,
}

/// A point of the gas: volume and the energy stored at it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Gas {
    volume_m3: f64,
    energy_j: f64,
}

/// The drivetrain for one parameter set, with the gas law precomputed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drivetrain {
    pub params: Params,
    pub accumulator: Accumulator,
}

/// What an engaged pump/motor exchanged with the accumulator in one step.
#[derive(Clone, Copy, Debug)]
struct Exchange {
    direction: Direction,
    /// Change of the stored energy.
    stored_change_j: f64,
    /// `int p Q_geom dt`, the work of the geometric flow. Without leakage it
    /// is the stored change while pumping and minus it while motoring.
    geometric_work_j: f64,
}

impl Drivetrain {
    pub fn new(params: &Params) -> Self {
        Drivetrain {
            params: *params,
            accumulator: Accumulator::new(
                params.precharge_pressure_pa,
                params.precharge_volume_m3,
                params.min_pressure_pa,
                params.max_pressure_pa,
                params.polytropic_exponent,
            ),
        }
    }

    pub fn initial_state(&self) -> State {
        let gas = self.gas_at_pressure(self.params.initial_pressure_pa);
        State {
            gas_volume_m3: gas.volume_m3,
            stored_energy_j: gas.energy_j,
            energy: Energies::default(),
            control: ControlMemory::default(),
        }
    }

    /// The gas at `pressure_pa`, snapped exactly to the window ends so that
    /// "full" and "empty" are exact.
    fn gas_at_pressure(&self, pressure_pa: f64) -> Gas {
        let acc = &self.accumulator;
        if pressure_pa >= acc.max_pressure_pa {
            Gas {
                volume_m3: acc.full_volume_m3,
                energy_j: acc.capacity_j,
            }
        } else if pressure_pa <= acc.min_pressure_pa {
            Gas {
                volume_m3: acc.empty_volume_m3,
                energy_j: 0.0,
            }
        } else {
            self.gas_at_volume(acc.volume_at(pressure_pa))
        }
    }

    fn gas_at_volume(&self, volume_m3: f64) -> Gas {
        Gas {
            volume_m3,
            energy_j: self.accumulator.energy_at(volume_m3),
        }
    }

    fn gas_at_energy(&self, energy_j: f64) -> Gas {
        Gas {
            volume_m3: self.accumulator.volume_for_energy(energy_j),
            energy_j,
        }
    }

    fn pressure(&self, gas: Gas) -> f64 {
        self.accumulator.pressure_from(gas.volume_m3, gas.energy_j)
    }

    /// The pump/motor engagement the inputs and decision call for, or the
    /// mode of an open clutch.
    fn engagement(&self, inputs: &Inputs, decision: &Decision) -> Result<Engagement, Mode> {
        let p = &self.params;
        let torque = inputs.torque_demand_nm;
        let q = decision
            .displacement_m3_per_rev
            .min(p.max_displacement_m3_per_rev);
        let engages = decision.engage && torque != 0.0 && q > 0.0 && decision.ratio > 0.0;
        if !engages || inputs.speed_mps <= p.min_speed_mps {
            return Err(Mode::Idle);
        }
        let pump_speed = inputs.speed_mps * p.pump_speed_per_vehicle_speed(decision.ratio);
        if pump_speed > p.rated_speed_rad_per_s {
            return Err(Mode::OverSpeed);
        }
        let gear = decision.ratio * p.transmission_ratio * p.final_drive_ratio;
        let eta = p.pump_efficiency;
        let wheel_speed = inputs.speed_mps / p.tire_radius_m;
        let demand = torque.abs();
        // Pumping absorbs p q / (2 pi eta) at the shaft, motoring delivers p q eta / (2 pi).
        let (direction, wheel_torque_per_pq, power) = if torque < 0.0 {
            (
                Direction::Pumping,
                gear / (TAU * eta),
                eta * demand * wheel_speed,
            )
        } else {
            (
                Direction::Motoring,
                gear * eta / TAU,
                demand * wheel_speed / eta,
            )
        };
        Ok(Engagement {
            direction,
            displacement_m3_per_rev: q,
            ratio: decision.ratio,
            pump_speed_rad_per_s: pump_speed,
            wheel_torque_per_pq,
            demand_abs_nm: demand,
            flow_m3_per_s: q * pump_speed / TAU,
            torque_limited_power_w: power,
            switch_pressure_pa: demand / (wheel_torque_per_pq * q),
        })
    }

    /// Pumping is torque-limited once `p >= p_switch`; motoring while `p > p_switch`.
    fn limit_at(e: &Engagement, pressure_pa: f64) -> Limit {
        let torque_limited = match e.direction {
            Direction::Pumping => pressure_pa >= e.switch_pressure_pa,
            Direction::Motoring => pressure_pa > e.switch_pressure_pa,
        };
        if torque_limited {
            Limit::Torque
        } else {
            Limit::Displacement
        }
    }

    fn at_window_end(&self, direction: Direction, gas: Gas) -> bool {
        match direction {
            Direction::Pumping => gas.volume_m3 <= self.accumulator.full_volume_m3,
            Direction::Motoring => gas.volume_m3 >= self.accumulator.empty_volume_m3,
        }
    }

    /// Instantaneous outputs at `state` with the given inputs and decision.
    pub fn operating_point(
        &self,
        state: &State,
        inputs: &Inputs,
        decision: &Decision,
    ) -> OperatingPoint {
        let gas = Gas {
            volume_m3: state.gas_volume_m3,
            energy_j: state.stored_energy_j,
        };
        let pressure = self.pressure(gas);
        let demand = inputs.torque_demand_nm;
        let mut op = OperatingPoint {
            mode: Mode::Idle,
            clutch_engaged: false,
            pressure_pa: pressure,
            displacement_m3_per_rev: 0.0,
            // An open clutch still reports the ratio the controller selected.
            ratio: if decision.ratio > 0.0 {
                decision.ratio
            } else {
                self.params.ratio_low
            },
            pump_speed_rad_per_s: 0.0,
            flow_m3_per_s: 0.0,
            wheel_torque_nm: 0.0,
            friction_torque_nm: (-demand).max(0.0),
            motor_torque_nm: demand.max(0.0),
        };
        let e = match self.engagement(inputs, decision) {
            Ok(e) => e,
            Err(mode) => {
                op.mode = mode;
                return op;
            }
        };
        op.ratio = e.ratio;
        if self.at_window_end(e.direction, gas) {
            op.mode = if e.direction == Direction::Pumping {
                Mode::Full
            } else {
                Mode::Depleted
            };
            return op;
        }
        let q = match Self::limit_at(&e, pressure) {
            Limit::Displacement => e.displacement_m3_per_rev,
            Limit::Torque => (e.demand_abs_nm / (e.wheel_torque_per_pq * pressure))
                .min(e.displacement_m3_per_rev),
        };
        let geometric_flow = q * e.pump_speed_rad_per_s / TAU;
        let leakage = self.params.leakage_m3_per_s_per_pa * pressure;
        let wheel_torque = (e.wheel_torque_per_pq * pressure * q).min(e.demand_abs_nm);
        op.clutch_engaged = true;
        op.displacement_m3_per_rev = q;
        op.pump_speed_rad_per_s = e.pump_speed_rad_per_s;
        match e.direction {
            Direction::Pumping => {
                op.mode = Mode::Regenerating;
                op.flow_m3_per_s = geometric_flow - leakage;
                op.wheel_torque_nm = -wheel_torque;
                op.friction_torque_nm = e.demand_abs_nm - wheel_torque;
            }
            Direction::Motoring => {
                op.mode = Mode::Motoring;
                op.flow_m3_per_s = -(geometric_flow + leakage);
                op.wheel_torque_nm = wheel_torque;
                op.motor_torque_nm = e.demand_abs_nm - wheel_torque;
            }
        }
        op
    }

    /// Advances `state` by `duration_s` with constant inputs and decision.
    /// Without leakage this is the closed-form step of [`exact`], the one the
    /// optimiser evaluates; with leakage the RK4 phases.
    pub fn advance(
        &self,
        state: &mut State,
        inputs: &Inputs,
        decision: &Decision,
        duration_s: f64,
    ) {
        if duration_s <= 0.0 {
            return;
        }
        if self.params.leakage_m3_per_s_per_pa == 0.0 {
            (state.gas_volume_m3, state.stored_energy_j) = self.exact_advance(
                state.gas_volume_m3,
                state.stored_energy_j,
                inputs,
                decision,
                duration_s,
                &mut state.energy,
            );
            return;
        }
        let exchange = self.engagement(inputs, decision).ok().map(|e| {
            let start = Gas {
                volume_m3: state.gas_volume_m3,
                energy_j: state.stored_energy_j,
            };
            let (end, geometric_work_j) = self.run_phases(start, &e, duration_s);
            state.gas_volume_m3 = end.volume_m3;
            state.stored_energy_j = end.energy_j;
            Exchange {
                direction: e.direction,
                stored_change_j: end.energy_j - start.energy_j,
                geometric_work_j,
            }
        });
        self.book_energies(inputs, duration_s, exchange, &mut state.energy);
    }

    /// Adds the energy flows of one step to `energy`: the demand at the
    /// wheels and, when the pump/motor was engaged, its `exchange` with the
    /// accumulator; what the PHHS does not take or give is left to the
    /// brakes or the motor. The bookkeeping of both step functions, the
    /// closed form of [`exact`] and the RK4 phases with leakage.
    #[inline]
    fn book_energies(
        &self,
        inputs: &Inputs,
        duration_s: f64,
        exchange: Option<Exchange>,
        energy: &mut Energies,
    ) {
        let wheel_power = inputs.torque_demand_nm * inputs.speed_mps / self.params.tire_radius_m;
        let demanded_j = wheel_power.abs() * duration_s;
        let eta = self.params.pump_efficiency;
        let exchanged_j = match exchange {
            None => 0.0,
            Some(Exchange {
                direction: Direction::Pumping,
                stored_change_j,
                geometric_work_j,
            }) => {
                let shaft_j = geometric_work_j / eta;
                energy.recovered_j += stored_change_j;
                energy.losses_j += shaft_j - stored_change_j;
                shaft_j
            }
            Some(Exchange {
                direction: Direction::Motoring,
                stored_change_j,
                geometric_work_j,
            }) => {
                let delivered_j = geometric_work_j * eta;
                energy.discharged_j -= stored_change_j;
                energy.reused_j += delivered_j;
                energy.losses_j += -stored_change_j - delivered_j;
                delivered_j
            }
        };
        let residual_j = (demanded_j - exchanged_j).max(0.0);
        if wheel_power < 0.0 {
            energy.braking_j += demanded_j;
            energy.friction_j += residual_j;
        } else {
            energy.traction_j += demanded_j;
            energy.motor_j += residual_j;
        }
    }

    /// The step function of [`Drivetrain::advance`] without a state to
    /// update: from gas volume `volume_m3` holding `energy_j`
    /// (`= energy_at(volume_m3)`), where the gas is after `duration_s` with
    /// constant inputs and decision, and the energy flows of the step.
    pub fn step_from(
        &self,
        volume_m3: f64,
        energy_j: f64,
        inputs: &Inputs,
        decision: &Decision,
        duration_s: f64,
    ) -> StepOutcome {
        let mut state = State {
            gas_volume_m3: volume_m3,
            stored_energy_j: energy_j,
            energy: Energies::default(),
            control: ControlMemory::default(),
        };
        self.advance(&mut state, inputs, decision, duration_s);
        StepOutcome {
            volume_m3: state.gas_volume_m3,
            energy_j: state.stored_energy_j,
            flows: state.energy,
        }
    }
}
