//! What every stage shares of the grid: volumes, energies and the cubic
//! Hermite interpolant of the energy between grid points with its error
//! bounds.

use crate::dp::problem::Problem;
use crate::model::control::grid::VolumeGrid;

/// Grid data shared by all stages: volumes, energies, and the cubic
/// Hermite interpolant of the energy between grid points with its error
/// bound, one array per coefficient so that loops over cells vectorise.
pub(in crate::dp) struct GridData {
    pub(super) grid: VolumeGrid,
    pub(super) volumes: Vec<f64>,
    pub(super) energies: Vec<f64>,
    /// Per cell `a`: `H(w) = E_a + w rise + w (1 - w) ((1 - w) c1 - w c2)`,
    /// with `rise = E_{a+1} - E_a` and `c = h dE/dV - rise` at either end.
    pub(super) rise: Vec<f64>,
    pub(super) c1: Vec<f64>,
    pub(super) c2: Vec<f64>,
    /// Per cell, a bound of `|energy_at - H|` inside it, with rounding slack.
    pub(super) error_j: Vec<f64>,
    /// Per cell, `error_j` plus the most `H` changes when its weight is off
    /// by up to `weight_tolerance`.
    pub(super) shifted_error_j: Vec<f64>,
    /// A bound of how far the weight `locate` finds for an end volume can
    /// be from the weight of the exact shift between grid points: the
    /// rounding of the volumes, in grid steps.
    pub(super) weight_tolerance: f64,
    /// Per cell, `1 / rise`, and the weight by which the cell's sag (an
    /// upper bound of `chord - energy_at` inside it, `h^2/8 * max E''`, the
    /// energy being convex in the volume) moves the chord's inverse.
    pub(super) inverse_rise: Vec<f64>,
    pub(super) sag_weight: Vec<f64>,
    /// Per energy bucket, a cell whose upper energy is at least the bucket's top.
    pub(super) bucket_cell: Vec<u32>,
    pub(super) buckets_per_joule: f64,
    pub(super) capacity_j: f64,
}

impl GridData {
    pub(in crate::dp) fn new(problem: &Problem) -> GridData {
        let grid = problem.grid;
        let acc = &problem.drivetrain.accumulator;
        let volumes: Vec<f64> = (0..grid.points).map(|j| grid.volume(j)).collect();
        let energies: Vec<f64> = volumes.iter().map(|&v| acc.energy_at(v)).collect();
        let pressures: Vec<f64> = volumes.iter().map(|&v| acc.pressure_at(v)).collect();
        let h = grid.step_m3();
        let n = acc.exponent;
        let capacity_j = acc.capacity_j;
        let rounding_j = 1e-12 * capacity_j;
        let cells = grid.points - 1;
        // A few roundings of volumes up to the empty one and of positions up
        // to the grid's size, in grid steps, with a wide factor.
        let weight_tolerance =
            64.0 * f64::EPSILON * (grid.empty_volume_m3 / h.abs() + grid.points as f64 + 1.0);
        let mut data = GridData {
            grid,
            rise: Vec::with_capacity(cells),
            c1: Vec::with_capacity(cells),
            c2: Vec::with_capacity(cells),
            error_j: Vec::with_capacity(cells),
            shifted_error_j: Vec::with_capacity(cells),
            weight_tolerance,
            inverse_rise: Vec::with_capacity(cells),
            sag_weight: Vec::with_capacity(cells),
            bucket_cell: Vec::new(),
            buckets_per_joule: 0.0,
            capacity_j,
            volumes,
            energies,
        };
        for a in 0..cells {
            let rise = data.energies[a + 1] - data.energies[a];
            let c1 = -h * pressures[a] - rise;
            let c2 = -h * pressures[a + 1] - rise;
            // The fourth derivative n (n+1) (n+2) p / V^3 is largest at the
            // cell's smaller volume.
            let v = data.volumes[a];
            let fourth = n * (n + 1.0) * (n + 2.0) * pressures[a] / (v * v * v);
            let error = h.powi(4) / 384.0 * fourth * (1.0 + 1e-6) + rounding_j;
            // |H'(w)| <= |rise| + |c1| + |c2| + |c1 + c2| / 4 on [0, 1].
            let steepest = rise.abs() + 1.25 * (c1.abs() + c2.abs());
            data.rise.push(rise);
            data.c1.push(c1);
            data.c2.push(c2);
            data.error_j.push(error);
            data.shifted_error_j
                .push(error + weight_tolerance * steepest * (1.0 + 1e-6));
            // E'' = n p / V, largest at the cell's smaller volume.
            let sag_j = h * h / 8.0 * n * pressures[a] / v * (1.0 + 1e-6) + rounding_j;
            data.inverse_rise.push(1.0 / rise);
            data.sag_weight.push(sag_j / rise.abs());
        }
        data.index_energy_buckets();
        data
    }

    /// Fills the buckets [`GridData::cell_of_energy`] starts from.
    pub(super) fn index_energy_buckets(&mut self) {
        let cells = self.grid.points - 1;
        let buckets = 4 * self.grid.points;
        self.buckets_per_joule = buckets as f64 / self.capacity_j;
        let mut cell = 0usize;
        self.bucket_cell = (0..=buckets)
            .map(|b| {
                let top = self.capacity_j - b as f64 / self.buckets_per_joule;
                while cell + 1 < cells && self.energies[cell + 1] >= top {
                    cell += 1;
                }
                cell as u32
            })
            .collect();
    }

    /// The Hermite estimate of the energy at weight `w` in `cell`.
    pub(super) fn hermite_at(&self, cell: usize, w: f64) -> f64 {
        let (c1, c2) = (self.c1[cell], self.c2[cell]);
        self.energies[cell] + w * self.rise[cell] + w * (1.0 - w) * ((1.0 - w) * c1 - w * c2)
    }

    /// The cell `a` with `E[a] >= energy >= E[a+1]`.
    pub(super) fn cell_of_energy(&self, energy: f64) -> usize {
        let last_cell = self.grid.points - 2;
        let bucket = ((self.capacity_j - energy) * self.buckets_per_joule) as i64;
        let bucket = bucket.clamp(0, self.bucket_cell.len() as i64 - 1) as usize;
        let mut cell = self.bucket_cell[bucket] as usize;
        while cell > 0 && self.energies[cell] < energy {
            cell -= 1;
        }
        while cell < last_cell && self.energies[cell + 1] > energy {
            cell += 1;
        }
        cell
    }

    /// Bounds of `cost` (one value per grid point, interpolated linearly) at
    /// the gas volume that holds `energy`. The energy is convex in the
    /// volume, so inside its cell that volume lies between where the chord
    /// and where the chord lowered by the cell's sag reach `energy`.
    pub(super) fn cost_bounds_at_energy(&self, cost: &[f64], energy: f64) -> (f64, f64) {
        let cell = self.cell_of_energy(energy);
        let chord_w = ((energy - self.energies[cell]) * self.inverse_rise[cell]).clamp(0.0, 1.0);
        let low_w = (chord_w - self.sag_weight[cell]).max(0.0);
        let (low, high) = (cost[cell], cost[cell + 1]);
        let a = VolumeGrid::blend(low, high, low_w);
        let b = VolumeGrid::blend(low, high, chord_w);
        // The volumes the model computes are within rounding of the true one.
        let slack = 1e-9 * (high - low).abs();
        (a.min(b) - slack, a.max(b) + slack)
    }
}
