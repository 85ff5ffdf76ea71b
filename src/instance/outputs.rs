//! Reads by value reference, made cheap: every output computed together into
//! a cache indexed by value reference, which lives until the inputs,
//! parameters, state or time change, and the set of output value references
//! of each type as a bit mask.
//!
//! A master reads all outputs after every step, so computing them together
//! costs nothing extra and shares the operating point between them. The
//! cache is filled by [`write_outputs`], generated from the variable table,
//! so it holds exactly what the table's accessors give. The read a master
//! makes after every step takes it on a path of its own
//! ([`Instance::get_real_outputs`] and its siblings).

use crate::model::Model;
use crate::variables::{
    write_outputs, OutputValues, View, BOOLEAN_OUTPUTS, INTEGER_OUTPUTS, MAX_VARIABLES,
    REAL_OUTPUTS,
};

use super::{Category, Function, Instance, Status};

/// Whether `vr` is in the set `mask` of value references.
#[inline(always)]
fn contains(mask: u64, vr: u32) -> bool {
    vr < u64::BITS && mask >> vr & 1 != 0
}

/// Copies the outputs `vrs` of one type (the set `mask`, their values in
/// `slots`) into `values`, converted by `convert`; `false` as soon as one of
/// `vrs` is not in the set (the values before it are then written).
///
/// Four value references at a time: one range test for the four, then a
/// bit test each. This is the loop of every read a master makes.
#[inline(always)]
fn gather<S: Copy, T>(
    mask: u64,
    slots: &[S; MAX_VARIABLES],
    vrs: &[u32],
    values: &mut [T],
    convert: impl Fn(S) -> T,
) -> bool {
    let in_set = |vr: u32| mask.wrapping_shr(vr) & 1 != 0;
    let slot = |vr: u32| convert(slots[(vr & 63) as usize]);
    let n = vrs.len().min(values.len());
    let (vr_quads, vr_rest) = vrs[..n].as_chunks::<4>();
    let (value_quads, value_rest) = values[..n].as_chunks_mut::<4>();
    for (&[a, b, c, d], quad) in vr_quads.iter().zip(value_quads) {
        let in_range = (a | b | c | d) < u64::BITS;
        if !(in_range && in_set(a) && in_set(b) && in_set(c) && in_set(d)) {
            return false;
        }
        *quad = [slot(a), slot(b), slot(c), slot(d)];
    }
    for (&vr, value) in vr_rest.iter().zip(value_rest) {
        if !(vr < u64::BITS && in_set(vr)) {
            return false;
        }
        *value = slot(vr);
    }
    true
}

/// The outputs of one instance.
#[derive(Debug, Default)]
pub struct OutputCache {
    values: OutputValues,
    fresh: bool,
}

impl OutputCache {
    pub fn new() -> OutputCache {
        OutputCache::default()
    }

    /// The Real output `vr`, or `None` when `vr` is not a Real output; current
    /// after [`OutputCache::refresh`].
    #[inline(always)]
    pub fn real(&self, vr: u32) -> Option<f64> {
        // `contains` bounds `vr` below 64, the length of the slot array.
        contains(REAL_OUTPUTS, vr).then(|| self.values.reals[(vr & 63) as usize])
    }

    /// The Integer output `vr`, as for [`OutputCache::real`].
    #[inline(always)]
    pub fn integer(&self, vr: u32) -> Option<i32> {
        contains(INTEGER_OUTPUTS, vr).then(|| self.values.integers[(vr & 63) as usize])
    }

    /// The Boolean output `vr`, as for [`OutputCache::real`].
    #[inline(always)]
    pub fn boolean(&self, vr: u32) -> Option<bool> {
        contains(BOOLEAN_OUTPUTS, vr).then(|| self.values.booleans[(vr & 63) as usize])
    }

    /// Copies the Real outputs `vrs` into `values`, or gives `false` when
    /// one of `vrs` is not a Real output; current after
    /// [`OutputCache::refresh`].
    #[inline(always)]
    pub fn read_reals(&self, vrs: &[u32], values: &mut [f64]) -> bool {
        gather(REAL_OUTPUTS, &self.values.reals, vrs, values, |x| x)
    }

    /// As [`OutputCache::read_reals`] for the Integer outputs.
    #[inline(always)]
    pub fn read_integers(&self, vrs: &[u32], values: &mut [i32]) -> bool {
        gather(INTEGER_OUTPUTS, &self.values.integers, vrs, values, |x| x)
    }

    /// As [`OutputCache::read_reals`] for the Boolean outputs, in the
    /// importer's boolean type `B`.
    #[inline(always)]
    pub fn read_booleans<B: From<bool>>(&self, vrs: &[u32], values: &mut [B]) -> bool {
        gather(BOOLEAN_OUTPUTS, &self.values.booleans, vrs, values, B::from)
    }

    /// Whether the outputs are current.
    #[inline(always)]
    pub fn is_fresh(&self) -> bool {
        self.fresh
    }

    /// Something the outputs depend on has changed.
    #[inline]
    pub fn invalidate(&mut self) {
        self.fresh = false;
    }

    /// Recomputes every output of `model` at `now_s` unless still fresh.
    #[inline(always)]
    pub fn refresh(&mut self, model: &Model, now_s: impl FnOnce() -> f64) {
        if !self.fresh {
            self.compute(model, now_s());
        }
    }

    #[inline(never)]
    fn compute(&mut self, model: &Model, now_s: f64) {
        let op = model.operating_point(now_s);
        let view = View {
            params: model.params(),
            inputs: &model.inputs,
            state: &model.state,
            accumulator: model.accumulator(),
            op: &op,
        };
        write_outputs(&view, &mut self.values);
        self.fresh = true;
    }
}

impl Instance {
    /// The instance with its outputs brought up to date, for reading (at
    /// the model's time, since the start of the run).
    #[inline(always)]
    pub(super) fn fresh(&mut self) -> &Instance {
        debug_assert_eq!(self.run_time_s, self.clock.run_time_s());
        let run_time_s = self.run_time_s;
        self.outputs.refresh(&self.model, || run_time_s);
        self
    }

    /// The read a master makes after every step, on a path of its own with
    /// few checks: value references of outputs of one type only, call
    /// logging off, a state that allows reading. Anything else gives `None`
    /// and is left to the `get_*` method of the function, which starts over
    /// (overwriting what was written to `values` here).
    #[inline(always)]
    fn read_outputs<T>(
        &mut self,
        function: Function,
        vrs: &[u32],
        values: &mut [T],
        read: impl Fn(&OutputCache, &[u32], &mut [T]) -> bool,
    ) -> Option<Status> {
        if self.log.is_enabled(Category::Calls) || !function.allowed_in().contains(self.lifecycle) {
            return None;
        }
        if !self.outputs.is_fresh() {
            return self.refresh_then_read(vrs, values, read);
        }
        read(&self.outputs, vrs, values).then_some(Status::Ok)
    }

    /// The first read after a change: out of line, so that the usual read
    /// makes no call.
    #[inline(never)]
    fn refresh_then_read<T>(
        &mut self,
        vrs: &[u32],
        values: &mut [T],
        read: impl Fn(&OutputCache, &[u32], &mut [T]) -> bool,
    ) -> Option<Status> {
        read(&self.fresh().outputs, vrs, values).then_some(Status::Ok)
    }

    /// `fmi2GetReal` when it reads Real outputs only, with call logging
    /// off and in a state that allows it; `None` leaves the call to
    /// [`Instance::get_real`].
    #[inline(always)]
    pub fn get_real_outputs(&mut self, vrs: &[u32], values: &mut [f64]) -> Option<Status> {
        self.read_outputs(Function::GetReal, vrs, values, OutputCache::read_reals)
    }

    /// As [`Instance::get_real_outputs`], for `fmi2GetInteger`.
    #[inline(always)]
    pub fn get_integer_outputs(&mut self, vrs: &[u32], values: &mut [i32]) -> Option<Status> {
        self.read_outputs(
            Function::GetInteger,
            vrs,
            values,
            OutputCache::read_integers,
        )
    }

    /// As [`Instance::get_real_outputs`], for `fmi2GetBoolean`.
    #[inline(always)]
    pub fn get_boolean_outputs<B: From<bool>>(
        &mut self,
        vrs: &[u32],
        values: &mut [B],
    ) -> Option<Status> {
        self.read_outputs(
            Function::GetBoolean,
            vrs,
            values,
            OutputCache::read_booleans,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Inputs, Params};
    use crate::variables::{Access, VARIABLES};

    /// Models in each operating mode: idle, regenerating, motoring, full,
    /// depleted, over-speed, and mid-way with energies accumulated.
    fn models() -> Vec<Model> {
        let mut models = Vec::new();
        let cases: [(f64, f64, f64, u32); 7] = [
            (0.0, 0.0, 5.6e6, 0),
            (10.0, -2000.0, 5.6e6, 100),
            (10.0, 1500.0, 20e6, 100),
            (10.0, -2000.0, 31.5e6, 3),
            (10.0, 1500.0, 5.6e6, 3),
            (200.0, -2000.0, 12e6, 3),
            (12.0, -800.0, 8e6, 2500),
        ];
        for (speed_mps, torque_nm, pressure_pa, steps) in cases {
            let mut model = Model::new(Params {
                initial_pressure_pa: pressure_pa,
                ..Params::default()
            });
            model.inputs = Inputs {
                speed_mps,
                torque_demand_nm: torque_nm,
                ..Inputs::default()
            };
            for k in 0..steps {
                model.step(f64::from(k) * 1e-3, 1e-3);
            }
            models.push(model);
        }
        models
    }

    #[test]
    fn cache_agrees_with_every_accessor_of_the_table() {
        for model in models() {
            let mut cache = OutputCache::new();
            let now_s = 0.25;
            cache.refresh(&model, || now_s);
            let op = model.operating_point(now_s);
            let view = View {
                params: model.params(),
                inputs: &model.inputs,
                state: &model.state,
                accumulator: model.accumulator(),
                op: &op,
            };
            for (vr, v) in (0u32..).zip(VARIABLES) {
                let (real, integer, boolean) =
                    (cache.real(vr), cache.integer(vr), cache.boolean(vr));
                match v.access {
                    Access::RealOutput(get) => {
                        assert_eq!(
                            real.map(f64::to_bits),
                            Some(get(&view).to_bits()),
                            "{}",
                            v.name
                        );
                        assert_eq!((integer, boolean), (None, None), "{}", v.name);
                    }
                    Access::StateOutput(get, _) => {
                        assert_eq!(
                            real.map(f64::to_bits),
                            Some(get(&model.state).to_bits()),
                            "{}",
                            v.name
                        );
                        assert_eq!((integer, boolean), (None, None), "{}", v.name);
                    }
                    Access::IntegerOutput(get) => {
                        assert_eq!(integer, Some(get(&view)), "{}", v.name);
                        assert_eq!((real, boolean), (None, None), "{}", v.name);
                    }
                    Access::BooleanOutput(get) => {
                        assert_eq!(boolean, Some(get(&view)), "{}", v.name);
                        assert_eq!((real, integer), (None, None), "{}", v.name);
                    }
                    _ => assert_eq!((real, integer, boolean), (None, None, None), "{}", v.name),
                }
            }
        }
    }

    #[test]
    fn modes_of_the_test_models_differ() {
        // The agreement test above covers every operating mode.
        let modes: std::collections::HashSet<_> = models()
            .iter()
            .map(|m| m.operating_point(0.25).mode)
            .collect();
        assert_eq!(modes.len(), 6, "{modes:?}");
    }

    #[test]
    fn value_references_beyond_the_table_are_no_outputs() {
        let cache = OutputCache::new();
        for vr in [VARIABLES.len() as u32, 63, 64, 65, 127, u32::MAX] {
            assert_eq!(cache.real(vr), None);
            assert_eq!(cache.integer(vr), None);
            assert_eq!(cache.boolean(vr), None);
        }
    }
}
