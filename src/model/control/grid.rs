//! The gas-volume grid of the DP and the linear interpolation of a
//! cost-to-go over it, shared by the optimiser and the FMU so that both
//! compute the same numbers.

use crate::model::accumulator::Accumulator;

/// `points` gas volumes evenly spaced from full (index 0) to empty (the
/// last index), both ends exact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VolumeGrid {
    pub full_volume_m3: f64,
    pub empty_volume_m3: f64,
    pub points: usize,
    step_m3: f64,
    per_step: f64,
}

impl VolumeGrid {
    /// The grid over the working window of `accumulator`; `points >= 2`.
    pub fn new(accumulator: &Accumulator, points: usize) -> Self {
        Self::over(
            accumulator.full_volume_m3,
            accumulator.empty_volume_m3,
            points,
        )
    }

    /// The grid from `full` to `empty` gas volume; `points >= 2`.
    pub fn over(full: f64, empty: f64, points: usize) -> Self {
        assert!(points >= 2, "a volume grid needs at least two points");
        let step = (empty - full) / (points - 1) as f64;
        VolumeGrid {
            full_volume_m3: full,
            empty_volume_m3: empty,
            points,
            step_m3: step,
            per_step: 1.0 / step,
        }
    }

    pub fn step_m3(&self) -> f64 {
        self.step_m3
    }

    /// The gas volume of grid point `index`.
    pub fn volume(&self, index: usize) -> f64 {
        if index + 1 >= self.points {
            self.empty_volume_m3
        } else {
            self.lower_volume(index as i64)
        }
    }

    /// The volume of an inner grid point. Signed, because converting between
    /// `i64` and `f64` is one instruction and `usize` is not.
    fn lower_volume(&self, index: i64) -> f64 {
        self.full_volume_m3 + index as f64 * self.step_m3
    }

    /// The cell `a` (between points `a` and `a + 1`) holding `volume` and the
    /// weight of point `a + 1`; the weight is exactly 0 on a grid point, so
    /// interpolation there returns the stored value itself. Volumes outside
    /// the window are clamped to its ends.
    #[inline]
    pub fn locate(&self, volume: f64) -> (usize, f64) {
        let last_cell = self.points as i64 - 2;
        if volume <= self.full_volume_m3 {
            return (0, 0.0);
        }
        if volume >= self.empty_volume_m3 {
            return (last_cell as usize, 1.0);
        }
        let scaled = (volume - self.full_volume_m3) * self.per_step;
        let mut cell = (scaled as i64).min(last_cell);
        // The scaled position can round across a grid point; settle on the
        // cell whose lower point is at or below the volume. Both points
        // compared are inner points, below the exact empty end.
        if volume < self.lower_volume(cell) {
            cell -= 1;
        } else if cell < last_cell && volume >= self.lower_volume(cell + 1) {
            cell += 1;
        }
        (
            cell as usize,
            (volume - self.lower_volume(cell)) * self.per_step,
        )
    }

    /// Linear interpolation of `values` (one per grid point) at `volume`.
    #[inline]
    pub fn interpolate(&self, values: &[f64], volume: f64) -> f64 {
        let (cell, weight) = self.locate(volume);
        Self::blend(values[cell], values[cell + 1], weight)
    }

    /// `lower + weight * (upper - lower)`: the one interpolation formula.
    #[inline]
    pub fn blend(lower: f64, upper: f64, weight: f64) -> f64 {
        if weight == 1.0 {
            upper
        } else {
            lower + weight * (upper - lower)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Drivetrain, Params};

    fn grid(points: usize) -> VolumeGrid {
        VolumeGrid::new(&Drivetrain::new(&Params::default()).accumulator, points)
    }

    #[test]
    fn interpolation_is_exact_on_grid_points_and_linear_between() {
        let g = grid(101);
        let values: Vec<f64> = (0..101).map(|j| (j as f64 * 0.37).sin() * 1e5).collect();
        for (j, value) in values.iter().enumerate() {
            assert_eq!(g.interpolate(&values, g.volume(j)), *value, "point {j}");
        }
        let mid = 0.5 * (g.volume(10) + g.volume(11));
        let expected = 0.5 * (values[10] + values[11]);
        assert!((g.interpolate(&values, mid) - expected).abs() < 1e-6);
        assert_eq!(g.interpolate(&values, 0.0), values[0]);
        assert_eq!(g.interpolate(&values, 1.0), values[100]);
    }

    #[test]
    fn located_cells_hold_the_volume() {
        let g = grid(1000);
        for k in 0..20_000 {
            let v = g.full_volume_m3 + (g.empty_volume_m3 - g.full_volume_m3) * k as f64 / 19_999.0;
            let (cell, weight) = g.locate(v);
            assert!((0.0..=1.0).contains(&weight), "{v} {cell} {weight}");
            assert!(g.volume(cell) <= v && v <= g.volume(cell + 1));
        }
    }
}
