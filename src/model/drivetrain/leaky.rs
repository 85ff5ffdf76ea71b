//! The step with leakage: the leakage flow depends on the pressure, so the
//! phases of a step have no closed form and are integrated by RK4 with a
//! bounded substep, their boundaries (the limit switch, the window ends)
//! located by bisection. The implementation behind
//! [`Drivetrain::advance`] when `pump.leakage > 0`.

use super::{Direction, Drivetrain, Engagement, Gas, Limit};

/// Longest RK4 substep for the leaky model.
const LEAKY_SUBSTEP_S: f64 = 1e-3;

/// Where a phase ended.
struct PhaseEnd {
    gas: Gas,
    elapsed_s: f64,
    /// Integral of `p * Q_geom` over the phase.
    geometric_work_j: f64,
    /// Whether the phase ran into its boundary (limit switch or window end).
    reached_boundary: bool,
}

impl Drivetrain {
    /// Runs the engaged phases of one step with leakage from `start`: where
    /// the gas ends and the work of the geometric flow, `int p Q_geom dt`.
    pub(super) fn run_phases(&self, start: Gas, e: &Engagement, duration_s: f64) -> (Gas, f64) {
        let mut gas = start;
        let mut remaining = duration_s;
        let mut geometric_work_j = 0.0;
        let mut limit = Self::limit_at(e, self.pressure(gas));
        // At most two phases: the limit switches once, then the window end stops.
        while remaining > 0.0 && !self.at_window_end(e.direction, gas) {
            let end = self.run_leaky_phase(e, limit, gas, remaining);
            geometric_work_j += end.geometric_work_j;
            gas = end.gas;
            remaining -= end.elapsed_s;
            if !end.reached_boundary {
                break;
            }
            limit = match limit {
                Limit::Displacement => Limit::Torque,
                Limit::Torque => Limit::Displacement,
            };
        }
        (gas, geometric_work_j)
    }

    /// The boundary that ends a phase: the limit switch if it lies inside the
    /// window in the direction of travel, else the window end.
    fn boundary(&self, e: &Engagement, limit: Limit) -> Gas {
        let acc = &self.accumulator;
        let switch_ahead = match (e.direction, limit) {
            (Direction::Pumping, Limit::Displacement) => e.switch_pressure_pa < acc.max_pressure_pa,
            (Direction::Motoring, Limit::Torque) => e.switch_pressure_pa > acc.min_pressure_pa,
            _ => false,
        };
        if switch_ahead {
            self.gas_at_pressure(e.switch_pressure_pa)
        } else {
            match e.direction {
                Direction::Pumping => self.gas_at_pressure(acc.max_pressure_pa),
                Direction::Motoring => self.gas_at_pressure(acc.min_pressure_pa),
            }
        }
    }

    /// Rates `(dV/dt, d(int p Q_geom)/dt)` of the leaky model in one phase.
    fn leaky_rates(&self, e: &Engagement, limit: Limit, volume: f64) -> (f64, f64) {
        let p = self.accumulator.pressure_at(volume);
        let geometric_flow = match limit {
            Limit::Displacement => e.flow_m3_per_s,
            Limit::Torque => e.torque_limited_power_w / p,
        };
        let leakage = self.params.leakage_m3_per_s_per_pa * p;
        let volume_rate = match e.direction {
            Direction::Pumping => -(geometric_flow - leakage),
            Direction::Motoring => geometric_flow + leakage,
        };
        (volume_rate, p * geometric_flow)
    }

    fn rk4(&self, e: &Engagement, limit: Limit, volume: f64, h: f64) -> (f64, f64) {
        let f = |v: f64| self.leaky_rates(e, limit, v);
        let (k1, w1) = f(volume);
        let (k2, w2) = f(volume + 0.5 * h * k1);
        let (k3, w3) = f(volume + 0.5 * h * k2);
        let (k4, w4) = f(volume + h * k3);
        (
            volume + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4),
            h / 6.0 * (w1 + 2.0 * w2 + 2.0 * w3 + w4),
        )
    }

    /// RK4 phase with leakage, in substeps of at most [`LEAKY_SUBSTEP_S`];
    /// the crossing of the boundary is located by bisection on the substep length.
    fn run_leaky_phase(&self, e: &Engagement, limit: Limit, gas: Gas, max_s: f64) -> PhaseEnd {
        let boundary = self.boundary(e, limit);
        let passed = |volume: f64| match e.direction {
            Direction::Pumping => volume <= boundary.volume_m3,
            Direction::Motoring => volume >= boundary.volume_m3,
        };
        let substeps = (max_s / LEAKY_SUBSTEP_S).ceil().max(1.0);
        let h = max_s / substeps;
        let (mut volume, mut work, mut elapsed) = (gas.volume_m3, 0.0, 0.0);
        for _ in 0..substeps as u64 {
            let (next, dw) = self.rk4(e, limit, volume, h);
            if passed(next) {
                let (mut lo, mut hi) = (0.0, h);
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    if passed(self.rk4(e, limit, volume, mid).0) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                let (_, dw_hit) = self.rk4(e, limit, volume, hi);
                return PhaseEnd {
                    gas: boundary,
                    elapsed_s: (elapsed + hi).min(max_s),
                    geometric_work_j: work + dw_hit,
                    reached_boundary: true,
                };
            }
            volume = next;
            work += dw;
            elapsed += h;
        }
        PhaseEnd {
            gas: self.gas_at_volume(volume),
            elapsed_s: max_s,
            geometric_work_j: work,
            reached_boundary: false,
        }
    }
}
