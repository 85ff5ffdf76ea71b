//! Gas accumulator with a polytropic gas law (paper eq. 3) and its exact
//! stored energy (eq. 4).
//!
//! The state is the gas volume. Oil flowing into the accumulator compresses the
//! gas, so `dV_gas/dt = -Q_oil`. Pressures are gauge pressures.

/// The accumulator's gas law and working window, precomputed from the parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accumulator {
    /// `p0 * V0^n`, the polytropic constant.
    polytropic_constant: f64,
    /// Polytropic exponent `n`.
    pub exponent: f64,
    pub min_pressure_pa: f64,
    pub max_pressure_pa: f64,
    /// Gas volume at `min_pressure_pa` (the empty accumulator).
    pub empty_volume_m3: f64,
    /// Gas volume at `max_pressure_pa` (the full accumulator).
    pub full_volume_m3: f64,
    /// Energy stored between `empty_volume_m3` and `full_volume_m3`.
    pub capacity_j: f64,
}

impl Accumulator {
    pub fn new(
        precharge_pressure_pa: f64,
        precharge_volume_m3: f64,
        min_pressure_pa: f64,
        max_pressure_pa: f64,
        exponent: f64,
    ) -> Self {
        let mut acc = Accumulator {
            polytropic_constant: precharge_pressure_pa * precharge_volume_m3.powf(exponent),
            exponent,
            min_pressure_pa,
            max_pressure_pa,
            empty_volume_m3: 0.0,
            full_volume_m3: 0.0,
            capacity_j: 0.0,
        };
        acc.empty_volume_m3 = acc.volume_at(min_pressure_pa);
        acc.full_volume_m3 = acc.volume_at(max_pressure_pa);
        acc.capacity_j = acc.energy_at(acc.full_volume_m3);
        acc
    }

    /// Gas pressure at gas volume `volume_m3` (eq. 3).
    pub fn pressure_at(&self, volume_m3: f64) -> f64 {
        self.polytropic_constant / volume_m3.powf(self.exponent)
    }

    /// Gas pressure from the volume and the stored energy, without a
    /// transcendental function: `p V = (n-1) E + p_min V_empty` (eq. 4).
    pub fn pressure_from(&self, volume_m3: f64, energy_j: f64) -> f64 {
        ((self.exponent - 1.0) * energy_j + self.min_pressure_pa * self.empty_volume_m3) / volume_m3
    }

    /// Gas volume at which the gas is at `pressure_pa` (eq. 3 inverted).
    pub fn volume_at(&self, pressure_pa: f64) -> f64 {
        (self.polytropic_constant / pressure_pa).powf(1.0 / self.exponent)
    }

    /// Energy stored above the empty state, `E = int_V^V_empty p dV'` (eq. 4).
    ///
    /// Written as `p_min V_empty * expm1((n-1) x) / (n-1)` with
    /// `x = ln(V_empty / V)`, which is exact, stays accurate for small charges
    /// and has the isothermal limit `p_min V_empty x` at `n = 1`.
    pub fn energy_at(&self, volume_m3: f64) -> f64 {
        let x = (self.empty_volume_m3 / volume_m3).ln();
        self.min_pressure_pa * self.empty_volume_m3 * expm1_over(self.exponent - 1.0, x)
    }

    /// The gas volume that holds `energy_j` above the empty state (inverse of
    /// [`Accumulator::energy_at`]).
    pub fn volume_for_energy(&self, energy_j: f64) -> f64 {
        let y = energy_j / (self.min_pressure_pa * self.empty_volume_m3);
        let k = self.exponent - 1.0;
        let x = if k.abs() < 1e-12 {
            y
        } else {
            (k * y).ln_1p() / k
        };
        self.empty_volume_m3 * (-x).exp()
    }
}

/// `expm1(k x) / k`, continuous at `k = 0` where it equals `x`.
fn expm1_over(k: f64, x: f64) -> f64 {
    if k.abs() < 1e-12 {
        x
    } else {
        (k * x).exp_m1() / k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vehicle_accumulator() -> Accumulator {
        Accumulator::new(5e6, 0.025, 5.6e6, 31.5e6, 1.4)
    }

    #[test]
    fn gas_law_round_trips() {
        let acc = vehicle_accumulator();
        for p in [5e6, 5.6e6, 12e6, 31.5e6] {
            let v = acc.volume_at(p);
            assert!((acc.pressure_at(v) - p).abs() < 1e-6 * p);
        }
        assert!((acc.volume_at(5e6) - 0.025).abs() < 1e-15);
    }

    #[test]
    fn stored_energy_matches_paper_eq4() {
        // Eq. 4: E = p1 V1 / (n-1) * ((p1/p)^((1-n)/n) - 1)
        let acc = vehicle_accumulator();
        let (p1, v1, n) = (5.6e6, acc.empty_volume_m3, 1.4);
        for p in [6e6, 10e6, 20e6, 31.5e6] {
            let eq4 = p1 * v1 / (n - 1.0) * ((p1 / p).powf((1.0 - n) / n) - 1.0);
            let e = acc.energy_at(acc.volume_at(p));
            assert!((e - eq4).abs() < 1e-9 * eq4, "{e} vs {eq4}");
            // and the equivalent (pV - p_min V_empty)/(n-1) of
            // docs/model.md, "Accumulator"
            let v = acc.volume_at(p);
            let pv = (p * v - p1 * v1) / (n - 1.0);
            assert!((e - pv).abs() < 1e-9 * pv);
        }
        assert_eq!(acc.energy_at(acc.empty_volume_m3), 0.0);
    }

    #[test]
    fn energy_inverts() {
        let acc = vehicle_accumulator();
        for v in [acc.empty_volume_m3, 0.02, 0.015, acc.full_volume_m3] {
            let back = acc.volume_for_energy(acc.energy_at(v));
            assert!((back - v).abs() < 1e-14, "{back} vs {v}");
        }
    }

    #[test]
    fn isothermal_limit_is_continuous() {
        let iso = Accumulator::new(5e6, 0.025, 5.6e6, 31.5e6, 1.0);
        let near = Accumulator::new(5e6, 0.025, 5.6e6, 31.5e6, 1.0 + 1e-9);
        let v = iso.volume_at(20e6);
        let expected = 5.6e6 * iso.empty_volume_m3 * (iso.empty_volume_m3 / v).ln();
        assert!((iso.energy_at(v) - expected).abs() < 1e-9 * expected);
        assert!((near.energy_at(near.volume_at(20e6)) - expected).abs() < 1e-6 * expected);
    }
}
