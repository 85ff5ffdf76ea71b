//! The "start/end" column of the standard's call-state table: no instance.
//! Every function that takes a component, called with NULL for it, returns
//! fmi2Error (there is no logger to tell) and leaves the process intact.

use std::ffi::c_int;
use std::ptr;

use crate::support::abi::*;
use crate::support::host::api;

/// The "start/end" column: no instance. Every function that takes a
/// component must reject NULL with fmi2Error (there is no logger to tell).
#[test]
fn null_component_is_rejected_everywhere() {
    let api = api();
    let null = ptr::null_mut();
    let vrs = [0u32];
    let mut real = [0.0];
    let mut int = [0 as c_int];
    let mut text = [ptr::null()];
    let mut state: FmuState = ptr::null_mut();
    let mut size = 0usize;
    let byte = [0 as std::ffi::c_char; 4];
    // SAFETY: all pointers are valid; the component is deliberately NULL.
    let statuses: Vec<(&str, Status)> = unsafe {
        vec![
            (
                "fmi2SetDebugLogging",
                (api.set_debug_logging)(null, TRUE, 0, ptr::null()),
            ),
            (
                "fmi2SetupExperiment",
                (api.setup_experiment)(null, FALSE, 0.0, 0.0, FALSE, 0.0),
            ),
            (
                "fmi2EnterInitializationMode",
                (api.enter_initialization_mode)(null),
            ),
            (
                "fmi2ExitInitializationMode",
                (api.exit_initialization_mode)(null),
            ),
            ("fmi2Terminate", (api.terminate)(null)),
            ("fmi2Reset", (api.reset)(null)),
            (
                "fmi2GetReal",
                (api.get_real)(null, vrs.as_ptr(), 1, real.as_mut_ptr()),
            ),
            (
                "fmi2GetInteger",
                (api.get_integer)(null, vrs.as_ptr(), 1, int.as_mut_ptr()),
            ),
            (
                "fmi2GetBoolean",
                (api.get_boolean)(null, vrs.as_ptr(), 1, int.as_mut_ptr()),
            ),
            (
                "fmi2GetString",
                (api.get_string)(null, vrs.as_ptr(), 1, text.as_mut_ptr()),
            ),
            (
                "fmi2SetReal",
                (api.set_real)(null, vrs.as_ptr(), 1, real.as_ptr()),
            ),
            (
                "fmi2SetInteger",
                (api.set_integer)(null, vrs.as_ptr(), 1, int.as_ptr()),
            ),
            (
                "fmi2SetBoolean",
                (api.set_boolean)(null, vrs.as_ptr(), 1, int.as_ptr()),
            ),
            (
                "fmi2SetString",
                (api.set_string)(null, vrs.as_ptr(), 1, text.as_ptr()),
            ),
            ("fmi2GetFMUstate", (api.get_fmu_state)(null, &mut state)),
            ("fmi2SetFMUstate", (api.set_fmu_state)(null, state)),
            ("fmi2FreeFMUstate", (api.free_fmu_state)(null, &mut state)),
            (
                "fmi2SerializedFMUstateSize",
                (api.serialized_fmu_state_size)(null, state, &mut size),
            ),
            (
                "fmi2SerializeFMUstate",
                (api.serialize_fmu_state)(null, state, byte.as_ptr().cast_mut(), 4),
            ),
            (
                "fmi2DeSerializeFMUstate",
                (api.de_serialize_fmu_state)(null, byte.as_ptr(), 4, &mut state),
            ),
            (
                "fmi2GetDirectionalDerivative",
                (api.get_directional_derivative)(
                    null,
                    vrs.as_ptr(),
                    1,
                    vrs.as_ptr(),
                    1,
                    real.as_ptr(),
                    real.as_mut_ptr(),
                ),
            ),
            (
                "fmi2SetRealInputDerivatives",
                (api.set_real_input_derivatives)(
                    null,
                    vrs.as_ptr(),
                    1,
                    int.as_ptr(),
                    real.as_ptr(),
                ),
            ),
            (
                "fmi2GetRealOutputDerivatives",
                (api.get_real_output_derivatives)(
                    null,
                    vrs.as_ptr(),
                    1,
                    int.as_ptr(),
                    real.as_mut_ptr(),
                ),
            ),
            ("fmi2DoStep", (api.do_step)(null, 0.0, 1.0, FALSE)),
            ("fmi2CancelStep", (api.cancel_step)(null)),
            (
                "fmi2GetStatus",
                (api.get_status)(null, DO_STEP_STATUS, int.as_mut_ptr()),
            ),
            (
                "fmi2GetRealStatus",
                (api.get_real_status)(null, LAST_SUCCESSFUL_TIME, real.as_mut_ptr()),
            ),
            (
                "fmi2GetIntegerStatus",
                (api.get_integer_status)(null, PENDING_STATUS, int.as_mut_ptr()),
            ),
            (
                "fmi2GetBooleanStatus",
                (api.get_boolean_status)(null, TERMINATED, int.as_mut_ptr()),
            ),
            (
                "fmi2GetStringStatus",
                (api.get_string_status)(null, PENDING_STATUS, text.as_mut_ptr()),
            ),
        ]
    };
    let wrong: Vec<String> = statuses
        .iter()
        .filter(|(_, s)| *s != ERROR)
        .map(|(name, s)| format!("{name}(NULL) returned {}", status_name(*s)))
        .collect();
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    // SAFETY: freeing NULL must be a no-op.
    unsafe { (api.free_instance)(null) };
}
