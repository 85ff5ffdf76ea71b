//! Simulation time as an integer count of nanosecond ticks.
//!
//! Integer time does not drift: ten million steps of 1 ms end at exactly
//! 10^13 ticks, and converting back gives the double nearest to 10 000 s.
//!
//! # A communication step on the tick grid
//!
//! The FMU's time `t` is a tick; the master's time is a double, often a
//! sum of step sizes (`t += h`) that drifts off the multiples of `h` by
//! rounding. `fmi2DoStep(tc, h)` is accepted when
//!
//! * `h` is finite and > 0, of any size: there is no smallest step;
//! * `tc` is `t` up to the off-time tolerance, `|tc - t| <= 1e-9 max(|t|,
//!   1 s)`: 1 ns absolute up to 1 s, 1e-9 relative beyond
//!   ([`off_time_tolerance_s`]);
//! * `tc + h` is not past the stop time by more than the tolerance at the
//!   stop time.
//!
//! The step ends at the tick nearest `tc + h`, never before `t`, and at the
//! stop time when `tc + h` is within the tolerance past it. The model
//! advances by exactly the ticks between the two: a step whose end rounds
//! to the current tick (the 2.8e-13 s residual of a master that added 0.1 s
//! 3000 times and closes on 300 s) advances it by nothing and is accepted
//! with `fmi2OK`. After every step the FMU's time is the tick nearest the
//! master's own `tc + h`, so the master's rounding never accumulates in the
//! FMU, and a master whose communication points are multiples of its step
//! lands on exact ticks.

use crate::model::TimeTolerance;

use super::call_log::real;

/// Ticks per second: the time resolution is 1 ns.
pub const TICKS_PER_SECOND: f64 = 1e9;

/// Largest time the clock accepts, about 285 years: room for absolute
/// (epoch-based) time axes, far from the end of `i64` ticks.
pub const MAX_TIME_S: f64 = 9.0e9;

/// The relative part of the off-time tolerance.
pub const OFF_TIME_RELATIVE: f64 = 1e-9;

/// Below this magnitude of time the off-time tolerance is absolute:
/// `OFF_TIME_RELATIVE` of it, 1 ns.
pub const OFF_TIME_FLOOR_S: f64 = 1.0;

/// How far a communication point may be from the FMU's time `time_s` (and
/// a step's end past the stop time `time_s`) and still count as that time:
/// `1e-9 max(|time_s|, 1 s)`. Far more than the rounding of any sum of step
/// sizes, far less than any step a master means.
pub fn off_time_tolerance_s(time_s: f64) -> f64 {
    OFF_TIME_RELATIVE * time_s.abs().max(OFF_TIME_FLOOR_S)
}

/// The tick nearest to `time_s`.
pub fn ticks_from_seconds(time_s: f64) -> Result<i64, String> {
    if !time_s.is_finite() || time_s.abs() > MAX_TIME_S {
        return Err(format!(
            "time {} s is not finite or beyond +-{} s",
            real(time_s),
            real(MAX_TIME_S)
        ));
    }
    Ok(round_to_integer(time_s * TICKS_PER_SECOND))
}

/// `x.round() as i64` (halfway cases away from zero) for `|x| < 2^63`,
/// without the call to the C library's `round` that the portable x86-64
/// target makes for `f64::round`. Truncation is exact, and so is the
/// fraction `x - trunc(x)`: below 2^52 it is the low bits of `x`, above it
/// `x` is an integer and the fraction is 0.
#[inline]
fn round_to_integer(x: f64) -> i64 {
    let truncated = x as i64;
    let fraction = x - truncated as f64;
    if fraction >= 0.5 {
        truncated + 1
    } else if fraction <= -0.5 {
        truncated - 1
    } else {
        truncated
    }
}

/// The time of `ticks` in seconds (the double nearest to it).
pub fn seconds(ticks: i64) -> f64 {
    ticks as f64 / TICKS_PER_SECOND
}

/// The clock of one instance: the current time and the experiment's bounds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Clock {
    pub now_ticks: i64,
    pub start_ticks: i64,
    /// The stop time of `fmi2SetupExperiment`, when defined.
    pub stop_ticks: Option<i64>,
}

impl Clock {
    pub fn now_s(&self) -> f64 {
        seconds(self.now_ticks)
    }

    /// The start time of the run (`fmi2SetupExperiment`'s `startTime`).
    pub fn start_s(&self) -> f64 {
        seconds(self.start_ticks)
    }

    /// The time since the start of the run: the model's time axis. (Beyond
    /// `i64` ticks, some 292 years, it stays at the largest time.)
    #[inline]
    pub fn run_time_s(&self) -> f64 {
        match self.now_ticks.checked_sub(self.start_ticks) {
            Some(ticks) => seconds(ticks),
            None => seconds(i64::MAX),
        }
    }

    /// The off-time tolerance as the model evaluates it on its own time
    /// axis, the time since the start of the run: the same rule, about the
    /// start time. It changes only with the start time, so it is set with
    /// the clock, not at every step.
    pub fn model_tolerance(&self) -> TimeTolerance {
        TimeTolerance {
            origin_s: self.start_s(),
            relative: OFF_TIME_RELATIVE,
            floor_s: OFF_TIME_FLOOR_S,
        }
    }

    /// The end tick of a communication step of `step_s` from
    /// `current_point_s`, after checking the step against the clock (see
    /// the module documentation): the tick nearest `current_point_s +
    /// step_s`, so a master that computes its communication points as
    /// multiples of its step lands on exact ticks; the current tick for a
    /// step below the resolution.
    pub fn step_end(&self, current_point_s: f64, step_s: f64) -> Result<i64, String> {
        match self.usual_step_end(current_point_s, step_s) {
            Some(end_ticks) => Ok(end_ticks),
            None => self.step_end_checked(current_point_s, step_s),
        }
    }

    /// The end tick of the usual step, which passes every check at once and
    /// ends after the current tick and not after the stop time; `None` for
    /// any other, left to [`Clock::step_end_checked`]: the checks one by
    /// one with the reason of a failure, and the steps that end on the
    /// current tick or at the stop time. NaN fails every comparison, and an
    /// infinite step gives an infinite end.
    #[inline(always)]
    pub fn usual_step_end(&self, current_point_s: f64, step_s: f64) -> Option<i64> {
        let now_s = self.now_s();
        let end_s = current_point_s + step_s;
        let plausible = step_s > 0.0
            && (current_point_s - now_s).abs() <= off_time_tolerance_s(now_s)
            && end_s.abs() <= MAX_TIME_S;
        if plausible {
            let end_ticks = round_to_integer(end_s * TICKS_PER_SECOND);
            if end_ticks > self.now_ticks && self.stop_ticks.is_none_or(|stop| end_ticks <= stop) {
                return Some(end_ticks);
            }
        }
        None
    }

    /// [`Clock::step_end`] for the steps [`Clock::usual_step_end`] leaves:
    /// the end tick, which may be the current tick, or why the step is
    /// refused.
    #[cold]
    pub fn step_end_checked(&self, current_point_s: f64, step_s: f64) -> Result<i64, String> {
        if !(step_s.is_finite() && step_s > 0.0) {
            return Err(format!(
                "communicationStepSize must be finite and > 0, got {} s",
                real(step_s)
            ));
        }
        let now_s = self.now_s();
        let tolerance_s = off_time_tolerance_s(now_s);
        if !current_point_s.is_finite() || (current_point_s - now_s).abs() > tolerance_s {
            return Err(format!(
                "currentCommunicationPoint {} s does not match the FMU time {} s (tolerance {} s: 1e-9 of the time, at least 1 ns)",
                real(current_point_s),
                real(now_s),
                real(tolerance_s)
            ));
        }
        let end_s = current_point_s + step_s;
        // Never back: a step that ends within half a tick of the current
        // time, or before it from a point within the tolerance before it,
        // leaves the time where it is.
        let end_ticks = ticks_from_seconds(end_s)?.max(self.now_ticks);
        match self.stop_ticks {
            Some(stop_ticks) if end_ticks > stop_ticks => {
                let stop_s = seconds(stop_ticks);
                if end_s - stop_s <= off_time_tolerance_s(stop_s) {
                    return Ok(stop_ticks);
                }
                Err(format!(
                    "the step from {} s to {} s passes the stop time {} s set by fmi2SetupExperiment (tolerance {} s)",
                    real(now_s),
                    real(end_s),
                    real(stop_s),
                    real(off_time_tolerance_s(stop_s))
                ))
            }
            _ => Ok(end_ticks),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ten_million_millisecond_steps_end_exactly() {
        let mut clock = Clock::default();
        let step_s = 1e-3;
        for k in 0..10_000_000u64 {
            // The master's own communication point, as a multiple of its step.
            let point_s = k as f64 * step_s;
            clock.now_ticks = clock.step_end(point_s, step_s).unwrap();
        }
        assert_eq!(clock.now_ticks, 10_000_000_000_000);
        assert_eq!(clock.now_s(), 10_000.0);
    }

    /// A master that adds its step (`t += h`) `steps` times from
    /// `start_s`, then closes on `stop_s` with the residual: every step is
    /// accepted, the FMU's time after each is the tick nearest the master's
    /// time, and the run ends on the stop time's tick.
    fn accumulate(start_s: f64, h: f64, steps: u32, stop_s: f64) {
        let start_ticks = ticks_from_seconds(start_s).unwrap();
        let mut clock = Clock {
            now_ticks: start_ticks,
            start_ticks,
            stop_ticks: Some(ticks_from_seconds(stop_s).unwrap()),
        };
        let mut master_s = start_s;
        for k in 0..steps {
            clock.now_ticks = clock
                .step_end(master_s, h)
                .unwrap_or_else(|e| panic!("step {k} from {master_s} s: {e}"));
            master_s += h;
            assert_eq!(clock.now_ticks, ticks_from_seconds(master_s).unwrap());
        }
        let residual_s = stop_s - master_s;
        assert!(residual_s.abs() < 1e-6, "{residual_s:e}");
        if residual_s > 0.0 {
            clock.now_ticks = clock.step_end(master_s, residual_s).unwrap();
        }
        assert_eq!(Some(clock.now_ticks), clock.stop_ticks);
    }

    #[test]
    fn an_accumulating_master_stays_in_step() {
        // The residual of 3000 x 0.1 s is 2.8e-13 s, below the resolution:
        // a step of zero ticks.
        let mut master_s = 0.0;
        for _ in 0..3000 {
            master_s += 0.1;
        }
        assert_eq!(300.0 - master_s, 2.8421709430404007e-13);
        let at_300 = Clock {
            now_ticks: 300_000_000_000,
            start_ticks: 0,
            stop_ticks: Some(300_000_000_000),
        };
        assert_eq!(
            at_300.step_end(master_s, 300.0 - master_s),
            Ok(300_000_000_000)
        );
        accumulate(0.0, 0.1, 3000, 300.0);
        // 10^5 x 0.01 s ends 7.6e-10 s short of 1000 s: a residual of one tick.
        accumulate(0.0, 0.01, 100_000, 1000.0);
        accumulate(0.0, 1e-3, 100_000, 100.0);
        for start_s in [100.0, 0.25, 3600.5, -7.3] {
            accumulate(start_s, 0.1, 3000, start_s + 300.0);
        }
    }

    #[test]
    fn steps_below_the_resolution_advance_by_nothing_and_keep_up() {
        let clock = Clock {
            now_ticks: 1_000_000_000,
            start_ticks: 0,
            stop_ticks: None,
        };
        for h in [
            1e-12,
            2.8421709430404007e-13,
            4e-10,
            f64::MIN_POSITIVE,
            5e-324,
        ] {
            assert_eq!(clock.step_end(1.0, h), Ok(1_000_000_000), "{h:e}");
        }
        assert_eq!(clock.step_end(1.0, 6e-10), Ok(1_000_000_001));
        // From a point within the tolerance before the FMU's time, a step
        // that ends before it leaves the time where it is.
        assert_eq!(clock.step_end(1.0 - 0.9e-9, 0.5e-9), Ok(1_000_000_000));
        // Ten thousand steps of 0.1 ns: the FMU follows the master's sum.
        let mut clock = clock;
        let mut master_s = 1.0;
        for _ in 0..10_000 {
            clock.now_ticks = clock.step_end(master_s, 1e-10).unwrap();
            master_s += 1e-10;
        }
        assert_eq!(clock.now_ticks, ticks_from_seconds(master_s).unwrap());
        assert_eq!(clock.now_ticks, 1_000_001_000);
    }

    #[test]
    fn the_off_time_tolerance_is_1e_9_relative_and_1_ns_absolute() {
        assert_eq!(off_time_tolerance_s(0.0), 1e-9);
        assert_eq!(off_time_tolerance_s(0.5), 1e-9);
        assert_eq!(off_time_tolerance_s(-1.0), 1e-9);
        assert_eq!(off_time_tolerance_s(1000.0), 1e-9 * 1000.0);
        assert_eq!(off_time_tolerance_s(-5000.0), 1e-9 * 5000.0);
        for now_s in [0.0, 0.5, 1000.0, 3600.5, 1e6, -5000.0] {
            let clock = Clock {
                now_ticks: ticks_from_seconds(now_s).unwrap(),
                start_ticks: ticks_from_seconds(now_s.min(0.0)).unwrap(),
                stop_ticks: None,
            };
            let tolerance_s = off_time_tolerance_s(now_s);
            let h = 0.1;
            for side in [1.0, -1.0] {
                let inside = now_s + side * 0.9 * tolerance_s;
                let expected = ticks_from_seconds(inside + h).unwrap();
                assert_eq!(clock.step_end(inside, h), Ok(expected), "{now_s} {side}");
                let outside = now_s + side * 1.1 * tolerance_s;
                let err = clock.step_end(outside, h).unwrap_err();
                assert!(
                    err.contains("does not match the FMU time") && err.contains("tolerance"),
                    "{err}"
                );
            }
        }
    }

    #[test]
    fn a_step_a_hair_past_the_stop_time_ends_on_it() {
        for stop_s in [1.0, 300.0, 3600.5, 1e6] {
            let stop_ticks = ticks_from_seconds(stop_s).unwrap();
            let now_s = stop_s - 0.5;
            let clock = Clock {
                now_ticks: ticks_from_seconds(now_s).unwrap(),
                start_ticks: 0,
                stop_ticks: Some(stop_ticks),
            };
            let tolerance_s = off_time_tolerance_s(stop_s);
            let hair = 0.5 + 0.9 * tolerance_s;
            assert_eq!(clock.step_end(now_s, hair), Ok(stop_ticks), "{stop_s}");
            let err = clock.step_end(now_s, 0.5 + 1.1 * tolerance_s).unwrap_err();
            assert!(err.contains("passes the stop time"), "{err}");
            // At the stop time, a residual step is accepted, a real one is not.
            let at_stop = Clock {
                now_ticks: stop_ticks,
                ..clock
            };
            assert_eq!(at_stop.step_end(stop_s, 0.5 * tolerance_s), Ok(stop_ticks));
            assert!(at_stop.step_end(stop_s, 1e-3).is_err());
        }
    }

    #[test]
    fn step_checks() {
        let clock = Clock {
            now_ticks: 1_000_000_000,
            start_ticks: 0,
            stop_ticks: Some(2_000_000_000),
        };
        for bad in [
            0.0,
            -0.0,
            -1e-3,
            -5e-324,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            let err = clock.step_end(1.0, bad).unwrap_err();
            assert!(
                err.starts_with("communicationStepSize must be finite and > 0, got "),
                "{err}"
            );
        }
        assert_eq!(
            clock.step_end(1.0, -1e-300).unwrap_err(),
            "communicationStepSize must be finite and > 0, got -1e-300 s"
        );
        let err = clock.step_end(1.5, 1e-3).unwrap_err();
        assert!(
            err.contains("1.5 s") && err.contains("FMU time 1 s"),
            "{err}"
        );
        assert!(clock.step_end(f64::NAN, 1e-3).is_err());
        assert_eq!(clock.step_end(1.0 + 1e-12, 1e-3), Ok(1_001_000_000));
        assert_eq!(clock.step_end(1.0, 1.0), Ok(2_000_000_000));
        assert!(clock.step_end(1.0, 1.000_001).is_err());
        let unbounded = Clock {
            stop_ticks: None,
            ..clock
        };
        let err = unbounded.step_end(1.0, 1e10).unwrap_err();
        assert!(err.contains("beyond"), "{err}");
    }

    #[test]
    fn the_models_tolerance_is_the_clocks_about_the_start() {
        for start_s in [0.0, 0.25, 100.0, 3600.5, -7.3, -5000.0, 1.7e9] {
            let start_ticks = ticks_from_seconds(start_s).unwrap();
            let clock = Clock {
                now_ticks: start_ticks,
                start_ticks,
                stop_ticks: None,
            };
            let tolerance = clock.model_tolerance();
            assert_eq!(
                tolerance.at(0.0),
                off_time_tolerance_s(start_s),
                "{start_s}"
            );
            for run_s in [1e-9, 0.5, 300.0, 6600.0, 1e6] {
                let expected = off_time_tolerance_s(start_s + run_s);
                let got = tolerance.at(run_s);
                assert!(
                    (got - expected).abs() <= 1e-15 * expected,
                    "{start_s} {run_s}"
                );
            }
        }
        assert_eq!(crate::model::TimeTolerance::EXACT.at(1e6), 0.0);
    }

    #[test]
    fn run_time_counts_from_the_start() {
        let clock = Clock {
            now_ticks: 3_700_500_000_000,
            start_ticks: 3_600_500_000_000,
            stop_ticks: None,
        };
        assert_eq!(clock.run_time_s(), 100.0);
        assert_eq!(clock.start_s(), 3600.5);
        let extreme = Clock {
            now_ticks: i64::MAX,
            start_ticks: i64::MIN,
            stop_ticks: None,
        };
        assert!(extreme.run_time_s() > 9e9);
    }

    #[test]
    fn rounding_matches_f64_round() {
        let mut cases = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            4503599627370495.5,
            -4503599627370495.5,
            4503599627370496.0,
            9007199254740993.0,
            9.0e18,
            -9.0e18,
            1e-300,
            123456789.5,
            1e6 * 0.001,
        ];
        // Millisecond and odd steps as a master computes them, in ticks.
        for k in 0..200_000u64 {
            cases.push(k as f64 * 1e-3 * TICKS_PER_SECOND);
            cases.push((k as f64 * 1e-3 + 1e-3) * TICKS_PER_SECOND);
            cases.push(k as f64 * 0.1 * 1.000_000_1 * TICKS_PER_SECOND);
            cases.push(-(k as f64) * 0.37 * TICKS_PER_SECOND);
        }
        for x in cases {
            assert_eq!(round_to_integer(x), x.round() as i64, "{x:e}");
        }
    }

    #[test]
    fn conversions() {
        assert_eq!(ticks_from_seconds(0.001), Ok(1_000_000));
        assert_eq!(ticks_from_seconds(-2.5), Ok(-2_500_000_000));
        assert!(ticks_from_seconds(f64::NAN).is_err());
        assert!(ticks_from_seconds(1e10).is_err());
        assert_eq!(seconds(100_000_000_000), 100.0);
    }
}
