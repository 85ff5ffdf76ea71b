//! The FMU's 34 functions linked in directly from the `phhs` rlib (built
//! with the fuzzer's coverage instrumentation), in the table the shared test
//! driver takes.

use std::ffi::{c_char, c_int};

// The fuzz targets use the driver and the instance wrapper of the shared
// test support, not its library loader or cycle drives.
#[allow(dead_code, unused_imports)]
#[path = "../../tests/robust/support/mod.rs"]
pub mod robust;

use robust::abi::*;

// The exported symbols of the phhs crate, declared with the raw ABI types
// of the test driver; the linker resolves them to the crate's
// `#[no_mangle]` functions.
extern "C" {
    fn fmi2GetTypesPlatform() -> *const c_char;
    fn fmi2GetVersion() -> *const c_char;
    fn fmi2SetDebugLogging(
        c: Component,
        on: Boolean,
        n: usize,
        categories: *const *const c_char,
    ) -> Status;
    fn fmi2Instantiate(
        name: *const c_char,
        kind: c_int,
        guid: *const c_char,
        resources: *const c_char,
        functions: *const CallbackFunctions,
        visible: Boolean,
        logging_on: Boolean,
    ) -> Component;
    fn fmi2FreeInstance(c: Component);
    fn fmi2SetupExperiment(
        c: Component,
        td: Boolean,
        tol: f64,
        start: f64,
        sd: Boolean,
        stop: f64,
    ) -> Status;
    fn fmi2EnterInitializationMode(c: Component) -> Status;
    fn fmi2ExitInitializationMode(c: Component) -> Status;
    fn fmi2Terminate(c: Component) -> Status;
    fn fmi2Reset(c: Component) -> Status;
    fn fmi2GetReal(c: Component, vr: *const ValueReference, n: usize, v: *mut f64) -> Status;
    fn fmi2GetInteger(c: Component, vr: *const ValueReference, n: usize, v: *mut c_int) -> Status;
    fn fmi2GetBoolean(c: Component, vr: *const ValueReference, n: usize, v: *mut c_int) -> Status;
    fn fmi2GetString(
        c: Component,
        vr: *const ValueReference,
        n: usize,
        v: *mut *const c_char,
    ) -> Status;
    fn fmi2SetReal(c: Component, vr: *const ValueReference, n: usize, v: *const f64) -> Status;
    fn fmi2SetInteger(c: Component, vr: *const ValueReference, n: usize, v: *const c_int)
        -> Status;
    fn fmi2SetBoolean(c: Component, vr: *const ValueReference, n: usize, v: *const c_int)
        -> Status;
    fn fmi2SetString(
        c: Component,
        vr: *const ValueReference,
        n: usize,
        v: *const *const c_char,
    ) -> Status;
    fn fmi2GetFMUstate(c: Component, s: *mut FmuState) -> Status;
    fn fmi2SetFMUstate(c: Component, s: FmuState) -> Status;
    fn fmi2FreeFMUstate(c: Component, s: *mut FmuState) -> Status;
    fn fmi2SerializedFMUstateSize(c: Component, s: FmuState, size: *mut usize) -> Status;
    fn fmi2SerializeFMUstate(c: Component, s: FmuState, bytes: *mut c_char, size: usize) -> Status;
    fn fmi2DeSerializeFMUstate(
        c: Component,
        bytes: *const c_char,
        size: usize,
        s: *mut FmuState,
    ) -> Status;
    fn fmi2GetDirectionalDerivative(
        c: Component,
        unknown: *const ValueReference,
        nu: usize,
        known: *const ValueReference,
        nk: usize,
        dv_known: *const f64,
        dv_unknown: *mut f64,
    ) -> Status;
    fn fmi2SetRealInputDerivatives(
        c: Component,
        vr: *const ValueReference,
        n: usize,
        order: *const c_int,
        v: *const f64,
    ) -> Status;
    fn fmi2GetRealOutputDerivatives(
        c: Component,
        vr: *const ValueReference,
        n: usize,
        order: *const c_int,
        v: *mut f64,
    ) -> Status;
    fn fmi2DoStep(c: Component, t: f64, h: f64, no_prior: Boolean) -> Status;
    fn fmi2CancelStep(c: Component) -> Status;
    fn fmi2GetStatus(c: Component, kind: c_int, v: *mut Status) -> Status;
    fn fmi2GetRealStatus(c: Component, kind: c_int, v: *mut f64) -> Status;
    fn fmi2GetIntegerStatus(c: Component, kind: c_int, v: *mut c_int) -> Status;
    fn fmi2GetBooleanStatus(c: Component, kind: c_int, v: *mut c_int) -> Status;
    fn fmi2GetStringStatus(c: Component, kind: c_int, v: *mut *const c_char) -> Status;
}

/// Keeps the crate (and so its exported symbols) in the link.
pub use phhs as _;

pub static API: Api = Api {
    get_types_platform: fmi2GetTypesPlatform,
    get_version: fmi2GetVersion,
    set_debug_logging: fmi2SetDebugLogging,
    instantiate: fmi2Instantiate,
    free_instance: fmi2FreeInstance,
    setup_experiment: fmi2SetupExperiment,
    enter_initialization_mode: fmi2EnterInitializationMode,
    exit_initialization_mode: fmi2ExitInitializationMode,
    terminate: fmi2Terminate,
    reset: fmi2Reset,
    get_real: fmi2GetReal,
    get_integer: fmi2GetInteger,
    get_boolean: fmi2GetBoolean,
    get_string: fmi2GetString,
    set_real: fmi2SetReal,
    set_integer: fmi2SetInteger,
    set_boolean: fmi2SetBoolean,
    set_string: fmi2SetString,
    get_fmu_state: fmi2GetFMUstate,
    set_fmu_state: fmi2SetFMUstate,
    free_fmu_state: fmi2FreeFMUstate,
    serialized_fmu_state_size: fmi2SerializedFMUstateSize,
    serialize_fmu_state: fmi2SerializeFMUstate,
    de_serialize_fmu_state: fmi2DeSerializeFMUstate,
    get_directional_derivative: fmi2GetDirectionalDerivative,
    set_real_input_derivatives: fmi2SetRealInputDerivatives,
    get_real_output_derivatives: fmi2GetRealOutputDerivatives,
    do_step: fmi2DoStep,
    cancel_step: fmi2CancelStep,
    get_status: fmi2GetStatus,
    get_real_status: fmi2GetRealStatus,
    get_integer_status: fmi2GetIntegerStatus,
    get_boolean_status: fmi2GetBooleanStatus,
    get_string_status: fmi2GetStringStatus,
};
