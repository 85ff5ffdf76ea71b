//! The FMI instance: state machine, status handling, logging, time, FMU state.
//!
//! This layer knows the FMI 2.0 rules but no C types and no pointers: the
//! `extern "C"` glue in [`crate::fmi2`] checks and converts the arguments
//! (a NULL array arrives as a [`BadArgument`]) and calls the methods here.
//! Every method that stands for an FMI function goes through
//! [`Instance::call`], which checks the call sequence against the table in
//! [`lifecycle`] and escalates the lifecycle state on failure.
//!
//! This file holds that plumbing with the life-cycle calls that use it
//! directly (instantiate to reset) and their unit tests, a little over 600
//! lines: the calls are short and read best beside the plumbing. The other
//! FMI functions are in the submodules, by group.

mod call_log;
pub mod clock;
mod cosim;
mod fmu_state;
pub mod lifecycle;
pub mod logging;
#[cfg(test)]
mod master;
mod outputs;
pub mod resource;
pub mod snapshot;
mod values;

use std::ffi::CStr;
use std::fmt;
use std::path::{Path, PathBuf};

use crate::description;
use crate::model::{Model, Params};
use crate::variables::names;

pub use clock::Clock;
pub use cosim::StatusKind;
#[cfg(any(test, feature = "panic-hook"))]
pub use cosim::PANIC_TRIGGER_TORQUE_NM;
pub use fmu_state::StateHandle;
pub use lifecycle::{Function, Lifecycle};
pub use logging::{Category, LogSink};
pub use snapshot::Snapshot;

/// The status an FMI function returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

impl Status {
    /// Error or fatal: always logged, and the lifecycle state escalates.
    pub fn is_failure(self) -> bool {
        matches!(self, Status::Error | Status::Fatal)
    }
}

/// An argument the importer passed that cannot be used: NULL although it
/// had to point somewhere (an array with a positive length, or an output),
/// or an array length no real array can have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BadArgument {
    pub argument: &'static str,
    pub problem: &'static str,
}

impl BadArgument {
    const NULL: &'static str = "is NULL";

    pub fn null(argument: &'static str) -> BadArgument {
        BadArgument {
            argument,
            problem: Self::NULL,
        }
    }

    /// Whether the argument is a NULL pointer (and not, say, an impossible
    /// length).
    pub fn is_null(&self) -> bool {
        self.problem == Self::NULL
    }
}

impl fmt::Display for BadArgument {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "argument {} {}", self.argument, self.problem)
    }
}

impl From<BadArgument> for String {
    #[cold]
    #[inline(never)]
    fn from(bad: BadArgument) -> String {
        bad.to_string()
    }
}

/// An argument as the glue hands it over: the value, or why there is none.
pub type Arg<T> = Result<T, BadArgument>;

/// A C string argument as a call log shows it: quoted, or `NULL`.
fn quoted_or_null(text: Option<&str>) -> String {
    match text {
        Some(text) => format!("\"{text}\""),
        None => "NULL".to_owned(),
    }
}

/// The interface an importer asks for in `fmi2Instantiate`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interface {
    ModelExchange,
    CoSimulation,
    /// A value that is neither.
    Other(i32),
}

/// What an importer passes to `fmi2Instantiate`, apart from the callbacks.
#[derive(Clone, Copy, Debug)]
pub struct Instantiation<'a> {
    pub instance_name: &'a str,
    pub interface: Interface,
    pub guid: &'a str,
    /// `fmuResourceLocation`; `None` when the importer passed NULL.
    pub resource_location: Option<&'a str>,
    pub logging_on: bool,
}

/// One FMU instance.
#[derive(Debug)]
pub struct Instance {
    name: String,
    resource_dir: Option<PathBuf>,
    log: logging::Log,
    lifecycle: Lifecycle,
    clock: Clock,
    /// The clock's time since the start of the run ([`Clock::run_time_s`]),
    /// the model's time: kept with the clock, since every step and every
    /// refresh of the outputs reads it.
    run_time_s: f64,
    model: Model,
    /// The outputs at the current time, inputs and state, recomputed on the
    /// first read after any of them changes.
    outputs: outputs::OutputCache,
    /// FMU states taken by `fmi2GetFMUstate` or `fmi2DeSerializeFMUstate`;
    /// a handle is the index + 1.
    saved_states: Vec<Option<Snapshot>>,
}

impl Instance {
    /// `fmi2Instantiate`: a new instance, or `None` (with the reason logged
    /// through `sink`) when the request does not fit this FMU.
    pub fn instantiate(request: &Instantiation, sink: Box<dyn LogSink>) -> Option<Instance> {
        let log = logging::Log::new(sink, request.logging_on);
        let fail = |reason: String| {
            log.message(
                Status::Error,
                Category::Error,
                &format!("fmi2Instantiate: {reason}"),
            );
        };
        match request.interface {
            Interface::CoSimulation => {}
            Interface::ModelExchange => {
                fail("this FMU implements Co-Simulation only; fmuType fmi2ModelExchange is not supported".to_owned());
                return None;
            }
            Interface::Other(value) => {
                fail(format!(
                    "fmuType {value} is neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)"
                ));
                return None;
            }
        }
        if request.guid != description::guid() {
            fail(format!(
                "fmuGUID {} does not match this FMU's GUID {}: the modelDescription.xml comes from another build",
                request.guid,
                description::guid()
            ));
            return None;
        }
        let resource_dir = match request.resource_location.filter(|l| !l.is_empty()) {
            None => None,
            Some(location) => match resource::resource_path(location) {
                Ok(path) => Some(path),
                Err(reason) => {
                    log.message(
                        Status::Warning,
                        Category::Warning,
                        &format!("fmi2Instantiate: {reason}; the FMU needs no resources and continues without them"),
                    );
                    None
                }
            },
        };
        let instance = Instance {
            name: request.instance_name.to_owned(),
            resource_dir,
            log,
            lifecycle: Lifecycle::Instantiated,
            clock: Clock::default(),
            run_time_s: 0.0,
            model: Model::default(),
            outputs: outputs::OutputCache::new(),
            saved_states: Vec::new(),
        };
        instance.log.message_with(Status::Ok, Category::Calls, || {
            format!(
                "fmi2Instantiate(instanceName = \"{}\", fmuResourceLocation = {})",
                request.instance_name,
                quoted_or_null(request.resource_location)
            )
        });
        Some(instance)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The decoded `fmuResourceLocation`, when one was given.
    pub fn resource_dir(&self) -> Option<&Path> {
        self.resource_dir.as_deref()
    }

    pub fn lifecycle(&self) -> Lifecycle {
        self.lifecycle
    }

    pub fn clock(&self) -> &Clock {
        &self.clock
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Sets the clock, and the model's time tolerance to the clock's: the
    /// model judges its times with the clock's tolerance at each of them.
    fn set_clock(&mut self, clock: Clock) {
        self.clock = clock;
        self.run_time_s = clock.run_time_s();
        self.model.set_time_tolerance(clock.model_tolerance());
    }

    /// Runs the body of FMI function `function`: logs the call (category
    /// `logCalls`), checks the call sequence, logs a failure's reason and
    /// escalates the lifecycle state.
    ///
    /// This is the fixed cost of every FMI call, so the usual path is one
    /// test of the logging switch, one test of the state mask and the body;
    /// logging and failures are out of line.
    #[inline(always)]
    fn call(
        &mut self,
        function: Function,
        arguments: impl FnOnce() -> String,
        body: impl FnOnce(&mut Instance) -> Result<Status, String>,
    ) -> Status {
        if self.log.is_enabled(Category::Calls) {
            self.log_call(function, arguments());
        }
        if !function.allowed_in().contains(self.lifecycle) {
            return self.illegal_call(function);
        }
        match body(self) {
            Ok(status) => self.escalate(status),
            Err(reason) => self.failed(function, &reason),
        }
    }

    #[cold]
    #[inline(never)]
    fn log_call(&self, function: Function, arguments: String) {
        self.log.message(
            Status::Ok,
            Category::Calls,
            &format!("{}({arguments})", function.name()),
        );
    }

    #[cold]
    #[inline(never)]
    fn illegal_call(&mut self, function: Function) -> Status {
        self.log.message(
            Status::Error,
            Category::Error,
            &format!("{}: Illegal call sequence.", function.name()),
        );
        self.escalate(Status::Error)
    }

    #[cold]
    #[inline(never)]
    fn failed(&mut self, function: Function, reason: &str) -> Status {
        self.log.message(
            Status::Error,
            Category::Error,
            &format!("{}: {reason}", function.name()),
        );
        self.escalate(Status::Error)
    }

    /// The one place where a failed call changes the lifecycle state: an
    /// error leads to the error state (which accepts what the terminated
    /// state accepts), a fatal error to the fatal state, where only
    /// `fmi2FreeInstance` is left.
    #[inline]
    fn escalate(&mut self, status: Status) -> Status {
        match status {
            Status::Error if self.lifecycle != Lifecycle::Fatal => {
                self.lifecycle = Lifecycle::Error;
            }
            Status::Fatal => self.lifecycle = Lifecycle::Fatal,
            _ => {}
        }
        status
    }

    /// Logs a discarded request (category `logWarning`) and answers it.
    fn discard(&self, function: Function, reason: &str) -> Result<Status, String> {
        self.log.message(
            Status::Discard,
            Category::Warning,
            &format!("{}: {reason}", function.name()),
        );
        Ok(Status::Discard)
    }

    /// A panic was caught while running `function`: the instance can no
    /// longer be trusted and goes to the fatal state.
    pub fn panicked(&mut self, function: Function, panic_message: &str) {
        self.lifecycle = Lifecycle::Fatal;
        self.log.message(
            Status::Fatal,
            Category::StatusFatal,
            &format!(
                "{}: internal error, the FMU panicked ({panic_message}); only fmi2FreeInstance is possible now",
                function.name()
            ),
        );
    }

    /// `fmi2FreeInstance`.
    pub fn free_instance(self) {
        self.log_call(Function::FreeInstance, String::new());
    }

    /// `fmi2SetDebugLogging`; an empty list of categories selects all of them.
    pub fn set_debug_logging(
        &mut self,
        logging_on: bool,
        categories: Arg<&[Option<String>]>,
    ) -> Status {
        self.call(
            Function::SetDebugLogging,
            || {
                format!(
                    "loggingOn = {}, categories = {}",
                    call_log::boolean(logging_on),
                    call_log::array(categories, |name| quoted_or_null(name.as_deref()))
                )
            },
            |inst| {
                let mut names = Vec::new();
                for (i, name) in categories?.iter().enumerate() {
                    names.push(
                        name.as_deref()
                            .ok_or_else(|| format!("categories[{i}] is NULL"))?,
                    );
                }
                inst.log.configure(logging_on, &names)?;
                Ok(Status::Ok)
            },
        )
    }

    /// `fmi2SetupExperiment`. The tolerance is not used: the model is
    /// integrated exactly within each step.
    pub fn setup_experiment(&mut self, start_time_s: f64, stop_time_s: Option<f64>) -> Status {
        self.call(
            Function::SetupExperiment,
            || {
                let start = call_log::real(start_time_s);
                match stop_time_s {
                    Some(stop) => format!(
                        "startTime = {start}, stopTimeDefined = fmi2True, stopTime = {}",
                        call_log::real(stop)
                    ),
                    None => format!("startTime = {start}, stopTimeDefined = fmi2False"),
                }
            },
            |inst| {
                let start_ticks = clock::ticks_from_seconds(start_time_s)
                    .map_err(|e| format!("startTime: {e}"))?;
                let stop_ticks = match stop_time_s {
                    None => None,
                    Some(stop_s) => {
                        let stop_ticks = clock::ticks_from_seconds(stop_s)
                            .map_err(|e| format!("stopTime: {e}"))?;
                        if stop_ticks < start_ticks {
                            return Err(format!(
                                "stopTime {stop_s} s is before startTime {start_time_s} s"
                            ));
                        }
                        Some(stop_ticks)
                    }
                };
                inst.set_clock(Clock {
                    now_ticks: start_ticks,
                    start_ticks,
                    stop_ticks,
                });
                inst.outputs.invalidate();
                Ok(Status::Ok)
            },
        )
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Status {
        self.call(Function::EnterInitializationMode, String::new, |inst| {
            inst.lifecycle = Lifecycle::InitializationMode;
            Ok(Status::Ok)
        })
    }

    /// `fmi2ExitInitializationMode`: the parameters must now be consistent.
    pub fn exit_initialization_mode(&mut self) -> Status {
        self.call(Function::ExitInitializationMode, String::new, |inst| {
            inst.model
                .check()
                .map_err(|error| format!("invalid parameters: {}", names::model_error(&error)))?;
            inst.lifecycle = Lifecycle::StepComplete;
            Ok(Status::Ok)
        })
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Status {
        self.call(Function::Terminate, String::new, |inst| {
            inst.lifecycle = Lifecycle::Terminated;
            Ok(Status::Ok)
        })
    }

    /// `fmi2Reset`: as freshly instantiated, keeping the name, the resource
    /// location, the logger with its settings and the saved FMU states (they
    /// belong to the importer until it frees them).
    pub fn reset(&mut self) -> Status {
        self.call(Function::Reset, String::new, |inst| {
            inst.model = Model::new(Params::default());
            inst.set_clock(Clock::default());
            inst.outputs.invalidate();
            inst.lifecycle = Lifecycle::Instantiated;
            Ok(Status::Ok)
        })
    }
}

/// The empty C string, for status strings.
pub const EMPTY_C_STRING: &CStr = c"";

#[cfg(test)]
pub(crate) mod test_support;

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;

    #[test]
    fn instantiate_checks_guid_and_interface() {
        let (inst, lines) = instance_with(&request("{wrong}"));
        assert!(inst.is_none());
        let messages = lines.messages();
        assert_eq!(messages.len(), 1);
        assert!(messages[0].contains("{wrong}") && messages[0].contains(description::guid()));

        let mut me = request(description::guid());
        me.interface = Interface::ModelExchange;
        let (inst, lines) = instance_with(&me);
        assert!(inst.is_none());
        assert!(lines.messages()[0].contains("ModelExchange"));
    }

    #[test]
    fn resource_location_is_decoded() {
        let (inst, _) = instance();
        assert_eq!(
            inst.resource_dir(),
            Some(Path::new("/tmp/phhs test/resources"))
        );
        let mut other = request(description::guid());
        other.resource_location = Some("http://example.com/x");
        let (inst, lines) = instance_with(&other);
        assert_eq!(inst.unwrap().resource_dir(), None);
        // A warning, not shown while logging is off.
        assert!(lines.take().is_empty());
    }

    #[test]
    fn illegal_call_sequence_is_logged_and_escalates() {
        let (mut inst, lines) = instance();
        assert_eq!(inst.do_step(0.0, 1e-3, true), Status::Error);
        assert_eq!(lines.messages(), ["fmi2DoStep: Illegal call sequence."]);
        assert_eq!(inst.lifecycle(), Lifecycle::Error);
        assert_eq!(inst.reset(), Status::Ok);
        assert_eq!(inst.lifecycle(), Lifecycle::Instantiated);
    }

    #[test]
    fn invalid_parameters_are_refused_at_exit_initialization() {
        let (mut inst, lines) = instance();
        let vr = crate::variables::value_reference("accumulator.minPressure").unwrap();
        assert_eq!(inst.set_real(Ok(&[vr]), Ok(&[4e6])), Status::Ok);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(inst.exit_initialization_mode(), Status::Error);
        let messages = lines.messages();
        assert!(
            messages[0].starts_with(
                "fmi2ExitInitializationMode: invalid parameters: parameter accumulator.minPressure"
            ),
            "{messages:?}"
        );
    }

    #[test]
    fn an_unusable_dp_table_is_refused_at_exit_initialization() {
        use crate::model::tables::baked_schedule_bytes;
        use crate::model::ModelTables;
        use crate::model::{ControlMode, Cycle};
        let (mut inst, lines) = instance();
        let mode = crate::variables::value_reference("control.mode").unwrap();
        let dp_schedule = 2;
        assert_eq!(
            inst.set_integer(Ok(&[mode]), Ok(&[dp_schedule])),
            Status::Ok
        );
        assert_eq!(inst.model.params().control_mode, ControlMode::DpSchedule);
        let truncated = &baked_schedule_bytes(Cycle::Udds)[..1000];
        let tables = ModelTables::decoded_from(inst.model.params(), truncated);
        inst.model.replace_tables(tables);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(inst.exit_initialization_mode(), Status::Error);
        let logged = lines.take();
        assert_eq!(logged.len(), 1, "{logged:?}");
        assert_eq!(
            (logged[0].0, logged[0].1.as_str()),
            (Status::Error, "logError")
        );
        assert!(
            logged[0].2.starts_with(
                "fmi2ExitInitializationMode: invalid parameters: control.mode = dpSchedule: \
                 the baked udds schedule is unusable: table"
            ),
            "{logged:?}"
        );
        assert_eq!(inst.lifecycle(), Lifecycle::Error);
        // Reset gives a model of its own again, with the embedded tables.
        assert_eq!(inst.reset(), Status::Ok);
        assert_eq!(
            inst.set_integer(Ok(&[mode]), Ok(&[dp_schedule])),
            Status::Ok
        );
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        assert!(inst.model.tables().is_decoded());
    }

    #[test]
    fn setup_experiment_checks_times() {
        let (mut inst, lines) = instance();
        assert_eq!(inst.setup_experiment(2.0, Some(1.0)), Status::Error);
        assert!(lines.messages()[0].contains("before startTime"));
        let (mut inst, _) = instance();
        assert_eq!(inst.setup_experiment(f64::NAN, None), Status::Error);
        let (mut inst, _) = instance();
        assert_eq!(inst.setup_experiment(1.5, Some(3.0)), Status::Ok);
        assert_eq!(inst.clock().now_ticks, 1_500_000_000);
        assert_eq!(inst.clock().stop_ticks, Some(3_000_000_000));
    }

    #[test]
    fn debug_logging_selects_categories() {
        let (mut inst, lines) = instance();
        let calls = [Some("logCalls".to_owned())];
        assert_eq!(inst.set_debug_logging(true, Ok(&calls)), Status::Ok);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(
            lines.take(),
            [(
                Status::Ok,
                "logCalls".to_owned(),
                "fmi2EnterInitializationMode()".to_owned()
            )]
        );
        let unknown = [Some("logEverything".to_owned())];
        assert_eq!(inst.set_debug_logging(true, Ok(&unknown)), Status::Error);
        assert!(lines
            .messages()
            .iter()
            .any(|m| m.contains("unknown log category \"logEverything\"")));
        let (mut inst, _) = instance();
        assert_eq!(inst.set_debug_logging(true, Ok(&[None])), Status::Error);
    }

    #[test]
    fn panic_goes_to_fatal() {
        let (mut inst, lines) = initialized();
        inst.panicked(Function::DoStep, "boom 100%");
        assert_eq!(inst.lifecycle(), Lifecycle::Fatal);
        let logged = lines.take();
        assert_eq!(logged[0].0, Status::Fatal);
        assert_eq!(logged[0].1, "logStatusFatal");
        assert!(logged[0].2.contains("boom 100%%"));
        assert_eq!(inst.terminate(), Status::Error);
        assert_eq!(inst.lifecycle(), Lifecycle::Fatal);
        assert_eq!(inst.reset(), Status::Error);
    }
}
