//! The FMI 2.0 Co-Simulation C ABI as raw Rust types, written from the
//! standard's `fmi2FunctionTypes.h` signatures: every pointer stays a raw
//! pointer and every enum an integer, so a test can pass exactly what a
//! careless or hostile importer would.

use std::ffi::{c_char, c_int, c_void};

pub type Component = *mut c_void;
pub type FmuState = *mut c_void;
pub type Status = c_int;
pub type ValueReference = u32;
/// `fmi2Boolean` is a C `int`.
pub type Boolean = c_int;

pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;
pub const PENDING: Status = 5;

pub const TRUE: Boolean = 1;
pub const FALSE: Boolean = 0;

/// `fmi2Type`.
pub const MODEL_EXCHANGE: c_int = 0;
pub const CO_SIMULATION: c_int = 1;

/// `fmi2StatusKind`.
pub const DO_STEP_STATUS: c_int = 0;
pub const PENDING_STATUS: c_int = 1;
pub const LAST_SUCCESSFUL_TIME: c_int = 2;
pub const TERMINATED: c_int = 3;

pub fn status_name(status: Status) -> String {
    match status {
        OK => "fmi2OK".into(),
        WARNING => "fmi2Warning".into(),
        DISCARD => "fmi2Discard".into(),
        ERROR => "fmi2Error".into(),
        FATAL => "fmi2Fatal".into(),
        PENDING => "fmi2Pending".into(),
        other => format!("status {other}"),
    }
}

/// The logger. The standard declares it variadic; the FMU passes a
/// pre-formatted message and no further arguments, and on the x86-64 System V
/// and AArch64 Linux ABIs a non-variadic callee reads the fixed arguments
/// from the same registers a variadic caller fills.
pub type LoggerFn =
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char);
pub type AllocateMemoryFn = unsafe extern "C" fn(usize, usize) -> *mut c_void;
pub type FreeMemoryFn = unsafe extern "C" fn(*mut c_void);
pub type StepFinishedFn = unsafe extern "C" fn(*mut c_void, Status);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct CallbackFunctions {
    pub logger: Option<LoggerFn>,
    pub allocate_memory: Option<AllocateMemoryFn>,
    pub free_memory: Option<FreeMemoryFn>,
    pub step_finished: Option<StepFinishedFn>,
    pub component_environment: *mut c_void,
}

pub type GetStrFn = unsafe extern "C" fn() -> *const c_char;
pub type SetDebugLoggingFn =
    unsafe extern "C" fn(Component, Boolean, usize, *const *const c_char) -> Status;
pub type InstantiateFn = unsafe extern "C" fn(
    *const c_char,
    c_int,
    *const c_char,
    *const c_char,
    *const CallbackFunctions,
    Boolean,
    Boolean,
) -> Component;
pub type FreeInstanceFn = unsafe extern "C" fn(Component);
pub type SetupExperimentFn =
    unsafe extern "C" fn(Component, Boolean, f64, f64, Boolean, f64) -> Status;
pub type ComponentFn = unsafe extern "C" fn(Component) -> Status;
pub type GetRealFn =
    unsafe extern "C" fn(Component, *const ValueReference, usize, *mut f64) -> Status;
pub type GetIntFn =
    unsafe extern "C" fn(Component, *const ValueReference, usize, *mut c_int) -> Status;
pub type GetStringFn =
    unsafe extern "C" fn(Component, *const ValueReference, usize, *mut *const c_char) -> Status;
pub type SetRealFn =
    unsafe extern "C" fn(Component, *const ValueReference, usize, *const f64) -> Status;
pub type SetIntFn =
    unsafe extern "C" fn(Component, *const ValueReference, usize, *const c_int) -> Status;
pub type SetStringFn =
    unsafe extern "C" fn(Component, *const ValueReference, usize, *const *const c_char) -> Status;
pub type GetFmuStateFn = unsafe extern "C" fn(Component, *mut FmuState) -> Status;
pub type SetFmuStateFn = unsafe extern "C" fn(Component, FmuState) -> Status;
pub type FreeFmuStateFn = unsafe extern "C" fn(Component, *mut FmuState) -> Status;
pub type SerializedSizeFn = unsafe extern "C" fn(Component, FmuState, *mut usize) -> Status;
pub type SerializeFn = unsafe extern "C" fn(Component, FmuState, *mut c_char, usize) -> Status;
pub type DeSerializeFn =
    unsafe extern "C" fn(Component, *const c_char, usize, *mut FmuState) -> Status;
pub type GetDirectionalDerivativeFn = unsafe extern "C" fn(
    Component,
    *const ValueReference,
    usize,
    *const ValueReference,
    usize,
    *const f64,
    *mut f64,
) -> Status;
pub type SetRealInputDerivativesFn = unsafe extern "C" fn(
    Component,
    *const ValueReference,
    usize,
    *const c_int,
    *const f64,
) -> Status;
pub type GetRealOutputDerivativesFn =
    unsafe extern "C" fn(Component, *const ValueReference, usize, *const c_int, *mut f64) -> Status;
pub type DoStepFn = unsafe extern "C" fn(Component, f64, f64, Boolean) -> Status;
pub type GetStatusFn = unsafe extern "C" fn(Component, c_int, *mut Status) -> Status;
pub type GetRealStatusFn = unsafe extern "C" fn(Component, c_int, *mut f64) -> Status;
pub type GetIntStatusFn = unsafe extern "C" fn(Component, c_int, *mut c_int) -> Status;
pub type GetStringStatusFn = unsafe extern "C" fn(Component, c_int, *mut *const c_char) -> Status;

/// Declares [`Api`] and [`FUNCTION_NAMES`] from one list: per function the
/// field, the exported symbol and its type. It is the project's one list of
/// the FMI 2.0 Co-Simulation functions: `tests/python/test_exports.py` reads
/// the symbol names from the list below.
macro_rules! fmi2_functions {
    ($($field:ident: $symbol:literal => $ty:ty,)*) => {
        /// All 34 functions of FMI 2.0 Co-Simulation.
        #[derive(Clone, Copy)]
        pub struct Api {
            $(pub $field: $ty,)*
        }

        /// The exported symbol names, in the order of the fields of [`Api`].
        pub const FUNCTION_NAMES: [&str; [$($symbol),*].len()] = [$($symbol),*];

        impl Api {
            /// The table of the functions `lookup` finds by symbol name, or
            /// the names it does not find.
            ///
            /// # Safety
            /// Each address `lookup` returns must be the function of that
            /// name, with the signature of the FMI 2.0 standard.
            pub unsafe fn resolve(
                mut lookup: impl FnMut(&str) -> Option<*const ()>,
            ) -> Result<Api, String> {
                let missing: Vec<&str> = FUNCTION_NAMES
                    .iter()
                    .copied()
                    .filter(|name| lookup(name).is_none())
                    .collect();
                if !missing.is_empty() {
                    return Err(format!("missing exports: {}", missing.join(", ")));
                }
                Ok(Api {
                    $(
                        // SAFETY: the address is the function of this name
                        // (the caller's promise), whose type is `$ty`.
                        $field: std::mem::transmute::<*const (), $ty>(
                            lookup($symbol).expect("found above"),
                        ),
                    )*
                })
            }
        }
    };
}

fmi2_functions! {
    get_types_platform: "fmi2GetTypesPlatform" => GetStrFn,
    get_version: "fmi2GetVersion" => GetStrFn,
    set_debug_logging: "fmi2SetDebugLogging" => SetDebugLoggingFn,
    instantiate: "fmi2Instantiate" => InstantiateFn,
    free_instance: "fmi2FreeInstance" => FreeInstanceFn,
    setup_experiment: "fmi2SetupExperiment" => SetupExperimentFn,
    enter_initialization_mode: "fmi2EnterInitializationMode" => ComponentFn,
    exit_initialization_mode: "fmi2ExitInitializationMode" => ComponentFn,
    terminate: "fmi2Terminate" => ComponentFn,
    reset: "fmi2Reset" => ComponentFn,
    get_real: "fmi2GetReal" => GetRealFn,
    get_integer: "fmi2GetInteger" => GetIntFn,
    get_boolean: "fmi2GetBoolean" => GetIntFn,
    get_string: "fmi2GetString" => GetStringFn,
    set_real: "fmi2SetReal" => SetRealFn,
    set_integer: "fmi2SetInteger" => SetIntFn,
    set_boolean: "fmi2SetBoolean" => SetIntFn,
    set_string: "fmi2SetString" => SetStringFn,
    get_fmu_state: "fmi2GetFMUstate" => GetFmuStateFn,
    set_fmu_state: "fmi2SetFMUstate" => SetFmuStateFn,
    free_fmu_state: "fmi2FreeFMUstate" => FreeFmuStateFn,
    serialized_fmu_state_size: "fmi2SerializedFMUstateSize" => SerializedSizeFn,
    serialize_fmu_state: "fmi2SerializeFMUstate" => SerializeFn,
    de_serialize_fmu_state: "fmi2DeSerializeFMUstate" => DeSerializeFn,
    get_directional_derivative: "fmi2GetDirectionalDerivative" => GetDirectionalDerivativeFn,
    set_real_input_derivatives: "fmi2SetRealInputDerivatives" => SetRealInputDerivativesFn,
    get_real_output_derivatives: "fmi2GetRealOutputDerivatives" => GetRealOutputDerivativesFn,
    do_step: "fmi2DoStep" => DoStepFn,
    cancel_step: "fmi2CancelStep" => ComponentFn,
    get_status: "fmi2GetStatus" => GetStatusFn,
    get_real_status: "fmi2GetRealStatus" => GetRealStatusFn,
    get_integer_status: "fmi2GetIntegerStatus" => GetIntStatusFn,
    get_boolean_status: "fmi2GetBooleanStatus" => GetIntStatusFn,
    get_string_status: "fmi2GetStringStatus" => GetStringStatusFn,
}
