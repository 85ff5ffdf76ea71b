//! The leakage-free step in closed form: the implementation behind
//! [`Drivetrain::advance`] when `pump.leakage = 0`.
//!
//! It is split into three parts so that a caller who steps many start states
//! with the same inputs and decision (the optimiser) can share the work that
//! does not depend on the start state, and defer the costly half of the gas
//! law until it knows the result is needed:
//!
//! 1. [`Drivetrain::exact_step`]: the engagement for the inputs and decision;
//! 2. [`Drivetrain::step_end`]: where the step ends, in the coordinate its last
//!    phase moves linearly in (gas volume while displacement-limited, stored
//!    energy while torque-limited), from the start volume and its energy;
//! 3. [`Drivetrain::finish`]: the other coordinate of that end, and
//!    [`Drivetrain::step_energies`]: the energy flows of the step.
//!
//! `advance` runs the three in order, so a caller that does the same gets the
//! same numbers bit for bit.

use super::{Decision, Direction, Drivetrain, Energies, Engagement, Exchange, Gas, Mode};
use crate::model::params::Inputs;

/// An engaged step without leakage: everything that does not depend on the
/// start state.
#[derive(Clone, Copy, Debug)]
pub struct ExactStep {
    engagement: Engagement,
    duration_s: f64,
    /// The gas at the switch pressure (snapped to the window), when the
    /// caller has computed it in advance.
    switch: Option<Gas>,
}

/// Where a step ends, in the coordinate its last phase moves linearly in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepEnd {
    /// Ended displacement-limited at this gas volume; its stored energy is
    /// still to be computed.
    Volume(f64),
    /// Ended torque-limited with this stored energy; its gas volume is still
    /// to be computed.
    Energy(f64),
    /// Ended at a window end or a phase boundary, or did not move: both known.
    Known { volume_m3: f64, energy_j: f64 },
}

/// How a step runs from its start volume (see [`Drivetrain::course`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Course {
    /// Already full (pumping) or depleted (motoring): nothing moves.
    AtWindowEnd,
    /// Torque-limited over the whole step, or until full.
    TorqueLimited,
    /// Crosses the switch volume during the step, or reaches the window end
    /// in its first phase.
    Crossing,
    /// Displacement-limited over the whole step, or until depleted.
    DisplacementLimited,
}

impl Course {
    /// The order in which the courses come along ascending start volumes.
    pub fn rank(self, pumping: bool) -> u8 {
        match (self, pumping) {
            (Course::AtWindowEnd, true) => 0,
            (Course::TorqueLimited, true) => 1,
            (Course::Crossing, true) => 2,
            (Course::DisplacementLimited, true) => 3,
            (Course::TorqueLimited, false) => 0,
            (Course::Crossing, false) => 1,
            (Course::DisplacementLimited, false) => 2,
            (Course::AtWindowEnd, false) => 3,
        }
    }
}

impl ExactStep {
    /// Gas volume moved by a displacement-limited phase lasting the whole step.
    pub fn travel_m3(&self) -> f64 {
        self.engagement.flow_m3_per_s * self.duration_s
    }

    /// Stored energy moved by a torque-limited phase lasting the whole step.
    pub fn energy_change_j(&self) -> f64 {
        self.engagement.torque_limited_power_w * self.duration_s
    }

    pub fn is_pumping(&self) -> bool {
        self.engagement.direction == Direction::Pumping
    }

    /// Precomputes the gas at the switch pressure, for a caller that will
    /// step many start states with this step.
    pub fn with_switch(mut self, drivetrain: &Drivetrain) -> Self {
        self.switch = Some(drivetrain.gas_at_pressure(self.engagement.switch_pressure_pa));
        self
    }
}

impl Drivetrain {
    /// The engaged leakage-free step for `inputs` and `decision` over
    /// `duration_s`, or the mode of an open clutch.
    pub fn exact_step(
        &self,
        inputs: &Inputs,
        decision: &Decision,
        duration_s: f64,
    ) -> Result<ExactStep, Mode> {
        self.engagement(inputs, decision)
            .map(|engagement| ExactStep {
                engagement,
                duration_s,
                switch: None,
            })
    }

    /// The gas where the limit switches (snapped to the window ends when
    /// the switch lies beyond them).
    fn switch_gas(&self, step: &ExactStep) -> Gas {
        step.switch
            .unwrap_or_else(|| self.gas_at_pressure(step.engagement.switch_pressure_pa))
    }

    /// Where `step` ends from gas volume `volume_m3` holding `energy_j`.
    #[inline]
    pub fn step_end(&self, step: &ExactStep, volume_m3: f64, energy_j: f64) -> StepEnd {
        match self.course(step, volume_m3, energy_j) {
            Course::AtWindowEnd => StepEnd::Known {
                volume_m3,
                energy_j,
            },
            Course::TorqueLimited => self.torque_limited_end(step, energy_j),
            Course::DisplacementLimited => self.displacement_limited_end(step, volume_m3),
            Course::Crossing => self.crossing_end(step, volume_m3, energy_j),
        }
    }

    /// How the step runs from `volume_m3` holding `energy_j`.
    ///
    /// Pumping is displacement-limited (the volume falls at constant flow)
    /// while `p < p_switch` and torque-limited (the energy rises at constant
    /// power) from there, until full; motoring is torque-limited while
    /// `p > p_switch` and displacement-limited from there, until depleted.
    /// Each test is a threshold in the start volume, so along ascending start
    /// volumes the courses come in the order [`Course::rank`] gives.
    #[inline]
    pub fn course(&self, step: &ExactStep, volume_m3: f64, energy_j: f64) -> Course {
        let acc = &self.accumulator;
        let e = &step.engagement;
        let pressure = || acc.pressure_from(volume_m3, energy_j);
        match e.direction {
            Direction::Pumping => {
                if volume_m3 <= acc.full_volume_m3 {
                    Course::AtWindowEnd
                } else if pressure() >= e.switch_pressure_pa {
                    Course::TorqueLimited
                } else if volume_m3 - self.switch_gas(step).volume_m3 > step.travel_m3() {
                    Course::DisplacementLimited
                } else {
                    Course::Crossing
                }
            }
            Direction::Motoring => {
                if volume_m3 >= acc.empty_volume_m3 {
                    Course::AtWindowEnd
                } else if pressure() <= e.switch_pressure_pa {
                    Course::DisplacementLimited
                } else if energy_j - self.switch_gas(step).energy_j > step.energy_change_j() {
                    Course::TorqueLimited
                } else {
                    Course::Crossing
                }
            }
        }
    }

    /// The end of a step that is torque-limited throughout: it depends on
    /// the start energy, the demand and the duration, not on the displacement
    /// or the ratio, so every option of a stage that runs this course ends at
    /// the same state.
    #[inline]
    pub fn torque_limited_end(&self, step: &ExactStep, energy_j: f64) -> StepEnd {
        match step.engagement.direction {
            Direction::Pumping => {
                self.pumping_torque_phase(&step.engagement, energy_j, step.duration_s)
            }
            Direction::Motoring => StepEnd::Energy(energy_j - step.energy_change_j()),
        }
    }

    /// The end of a step that is displacement-limited throughout.
    #[inline]
    pub fn displacement_limited_end(&self, step: &ExactStep, volume_m3: f64) -> StepEnd {
        match step.engagement.direction {
            Direction::Pumping => StepEnd::Volume(volume_m3 - step.travel_m3()),
            Direction::Motoring => {
                self.motoring_displacement_phase(&step.engagement, volume_m3, step.duration_s)
            }
        }
    }

    /// The end of a step that crosses the switch pressure (or reaches the
    /// window end in its first phase): for a start whose course is
    /// [`Course::Crossing`].
    pub fn crossing_end(&self, step: &ExactStep, volume: f64, energy: f64) -> StepEnd {
        let acc = &self.accumulator;
        let e = &step.engagement;
        let duration = step.duration_s;
        let switch = self.switch_gas(step);
        match e.direction {
            Direction::Pumping => {
                if e.switch_pressure_pa >= acc.max_pressure_pa {
                    return self.full();
                }
                let remaining = duration - (volume - switch.volume_m3) / e.flow_m3_per_s;
                if remaining <= 0.0 {
                    return StepEnd::Known {
                        volume_m3: switch.volume_m3,
                        energy_j: switch.energy_j,
                    };
                }
                self.pumping_torque_phase(e, switch.energy_j, remaining)
            }
            Direction::Motoring => {
                if e.switch_pressure_pa <= acc.min_pressure_pa {
                    return self.empty();
                }
                let remaining = duration - (energy - switch.energy_j) / e.torque_limited_power_w;
                if remaining <= 0.0 {
                    return StepEnd::Known {
                        volume_m3: switch.volume_m3,
                        energy_j: switch.energy_j,
                    };
                }
                self.motoring_displacement_phase(e, switch.volume_m3, remaining)
            }
        }
    }

    /// Constant power into the accumulator from `energy` for `duration_s`.
    fn pumping_torque_phase(&self, e: &Engagement, energy: f64, duration_s: f64) -> StepEnd {
        let gain = e.torque_limited_power_w * duration_s;
        if self.accumulator.capacity_j - energy <= gain {
            self.full()
        } else {
            StepEnd::Energy(energy + gain)
        }
    }

    fn full(&self) -> StepEnd {
        StepEnd::Known {
            volume_m3: self.accumulator.full_volume_m3,
            energy_j: self.accumulator.capacity_j,
        }
    }

    /// Constant flow out of the accumulator from `volume` for `duration_s`.
    fn motoring_displacement_phase(&self, e: &Engagement, volume: f64, duration_s: f64) -> StepEnd {
        let travel = e.flow_m3_per_s * duration_s;
        if self.accumulator.empty_volume_m3 - volume <= travel {
            self.empty()
        } else {
            StepEnd::Volume(volume + travel)
        }
    }

    fn empty(&self) -> StepEnd {
        StepEnd::Known {
            volume_m3: self.accumulator.empty_volume_m3,
            energy_j: 0.0,
        }
    }

    /// The gas volume and stored energy at `end`.
    pub fn finish(&self, end: StepEnd) -> (f64, f64) {
        let gas = match end {
            StepEnd::Volume(volume) => self.gas_at_volume(volume),
            StepEnd::Energy(energy) => self.gas_at_energy(energy),
            StepEnd::Known {
                volume_m3,
                energy_j,
            } => Gas {
                volume_m3,
                energy_j,
            },
        };
        (gas.volume_m3, gas.energy_j)
    }

    /// The energy flows of one step, from zero (see
    /// [`Drivetrain::add_step_energies`]).
    pub fn step_energies(
        &self,
        inputs: &Inputs,
        duration_s: f64,
        step: Option<&ExactStep>,
        start_energy_j: f64,
        end_energy_j: f64,
    ) -> Energies {
        let mut delta = Energies::default();
        self.add_step_energies(
            inputs,
            duration_s,
            step,
            start_energy_j,
            end_energy_j,
            &mut delta,
        );
        delta
    }

    /// Adds the energy flows of one step to `energy`: the demand at the
    /// wheels and, when `step` is engaged, the exchange that took the stored
    /// energy from `start_energy_j` to `end_energy_j` (without leakage the
    /// work of the flow is the stored change itself).
    pub fn add_step_energies(
        &self,
        inputs: &Inputs,
        duration_s: f64,
        step: Option<&ExactStep>,
        start_energy_j: f64,
        end_energy_j: f64,
        energy: &mut Energies,
    ) {
        let exchange = step.map(|step| {
            let direction = step.engagement.direction;
            let stored_change_j = end_energy_j - start_energy_j;
            Exchange {
                direction,
                stored_change_j,
                geometric_work_j: match direction {
                    Direction::Pumping => stored_change_j,
                    Direction::Motoring => -stored_change_j,
                },
            }
        });
        self.book_energies(inputs, duration_s, exchange, energy);
    }

    /// One leakage-free step from gas volume `volume_m3` holding `energy_j`:
    /// the gas it ends at; its energy flows are added to `flows`.
    pub(super) fn exact_advance(
        &self,
        volume_m3: f64,
        energy_j: f64,
        inputs: &Inputs,
        decision: &Decision,
        duration_s: f64,
        flows: &mut Energies,
    ) -> (f64, f64) {
        match self.exact_step(inputs, decision, duration_s) {
            Ok(step) => {
                let (end_volume, end_energy) =
                    self.finish(self.step_end(&step, volume_m3, energy_j));
                self.add_step_energies(
                    inputs,
                    duration_s,
                    Some(&step),
                    energy_j,
                    end_energy,
                    flows,
                );
                (end_volume, end_energy)
            }
            Err(_) => {
                self.add_step_energies(inputs, duration_s, None, 0.0, 0.0, flows);
                (volume_m3, energy_j)
            }
        }
    }
}

impl Energies {
    /// Adds the flows of one step.
    pub fn accumulate(&mut self, delta: &Energies) {
        self.braking_j += delta.braking_j;
        self.recovered_j += delta.recovered_j;
        self.reused_j += delta.reused_j;
        self.friction_j += delta.friction_j;
        self.traction_j += delta.traction_j;
        self.motor_j += delta.motor_j;
        self.losses_j += delta.losses_j;
        self.discharged_j += delta.discharged_j;
    }
}
