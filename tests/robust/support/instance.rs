//! A thin importer-side wrapper around one FMU instance: owns the callbacks
//! and a log sink, and turns each FMI call into a plain Rust call that returns
//! the raw status. Nothing here hides a failure: every status is passed back.

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::ptr;
use std::sync::Mutex;

use super::abi::*;
use super::vars::{self, Values};

/// One call of the FMU's logger.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRecord {
    pub instance_name: Option<String>,
    pub status: Status,
    pub category: Option<String>,
    pub message: Option<String>,
}

impl LogRecord {
    pub fn text(&self) -> &str {
        self.message.as_deref().unwrap_or("")
    }
}

/// Collects log records; the FMU's `componentEnvironment` points here.
#[derive(Default)]
pub struct LogSink {
    records: Mutex<Vec<LogRecord>>,
}

impl LogSink {
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    pub fn since(&self, start: usize) -> Vec<LogRecord> {
        self.lock()
            .get(start..)
            .map(<[_]>::to_vec)
            .unwrap_or_default()
    }

    pub fn all(&self) -> Vec<LogRecord> {
        self.since(0)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<LogRecord>> {
        // A poisoned lock only means another test thread panicked while
        // holding it; the records are still valid.
        self.records.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn push(&self, record: LogRecord) {
        if std::env::var_os("PHHS_TEST_LOG").is_some() {
            eprintln!("[fmu log] {record:?}");
        }
        self.lock().push(record);
    }
}

/// # Safety
/// `text` must be NULL or a NUL-terminated string.
unsafe fn optional_string(text: *const c_char) -> Option<String> {
    (!text.is_null()).then(|| CStr::from_ptr(text).to_string_lossy().into_owned())
}

/// The logger handed to the FMU. It must never unwind into the FMU.
///
/// # Safety
/// `environment` is NULL or the `LogSink` given at instantiation; the strings
/// are NULL or NUL-terminated.
pub unsafe extern "C" fn record_log(
    environment: *mut c_void,
    instance_name: *const c_char,
    status: Status,
    category: *const c_char,
    message: *const c_char,
) {
    if environment.is_null() {
        return;
    }
    let sink = &*(environment as *const LogSink);
    sink.push(LogRecord {
        instance_name: optional_string(instance_name),
        status,
        category: optional_string(category),
        message: optional_string(message),
    });
}

/// Memory callbacks, for importers that pass them (the FMU declares it does
/// not need them).
pub unsafe extern "C" fn calloc_memory(count: usize, size: usize) -> *mut c_void {
    libc_calloc(count, size)
}

pub unsafe extern "C" fn free_memory(object: *mut c_void) {
    libc_free(object)
}

extern "C" {
    #[link_name = "calloc"]
    fn libc_calloc(count: usize, size: usize) -> *mut c_void;
    #[link_name = "free"]
    fn libc_free(object: *mut c_void);
}

/// How to instantiate.
#[derive(Clone, Debug)]
pub struct Setup {
    pub instance_name: Option<String>,
    pub fmu_type: c_int,
    pub guid: Option<String>,
    pub resource_location: Option<String>,
    pub with_logger: bool,
    pub with_memory_callbacks: bool,
    pub visible: Boolean,
    pub logging_on: Boolean,
}

impl Default for Setup {
    fn default() -> Self {
        Setup {
            instance_name: Some("robust".into()),
            fmu_type: CO_SIMULATION,
            guid: Some(phhs::description::guid().to_string()),
            resource_location: Some(default_resource_location()),
            with_logger: true,
            with_memory_callbacks: true,
            visible: FALSE,
            logging_on: FALSE,
        }
    }
}

/// A `file:` URI of an existing, empty resources directory.
pub fn default_resource_location() -> String {
    let dir = std::env::temp_dir().join("phhs-robust-resources");
    std::fs::create_dir_all(&dir).expect("temporary resources directory");
    format!("file://{}", dir.display())
}

/// One FMU instance and the importer-side memory it needs.
pub struct Instance {
    pub api: &'static Api,
    pub c: Component,
    pub log: Box<LogSink>,
    // Kept alive until after fmi2FreeInstance: the FMU may keep the pointer.
    _callbacks: Box<CallbackFunctions>,
}

// SAFETY: FMI 2.0 allows an instance to be used from any thread as long as
// calls are not concurrent; `&mut self` on every mutating call and the
// absence of `Sync` make Rust enforce exactly that.
unsafe impl Send for Instance {}

impl Instance {
    /// Instantiates; `None` if the FMU returned NULL (with the log it wrote).
    pub fn try_new(api: &'static Api, setup: &Setup) -> Result<Instance, Vec<LogRecord>> {
        let log = Box::<LogSink>::default();
        let callbacks = Box::new(CallbackFunctions {
            logger: setup.with_logger.then_some(record_log as LoggerFn),
            allocate_memory: setup
                .with_memory_callbacks
                .then_some(calloc_memory as AllocateMemoryFn),
            free_memory: setup
                .with_memory_callbacks
                .then_some(free_memory as FreeMemoryFn),
            step_finished: None,
            component_environment: &*log as *const LogSink as *mut c_void,
        });
        // The strings live only for the duration of the call: the standard
        // lets the importer free them afterwards, so the FMU must copy them.
        let name = setup.instance_name.as_deref().map(c_string);
        let guid = setup.guid.as_deref().map(c_string);
        let resources = setup.resource_location.as_deref().map(c_string);
        // SAFETY: every pointer is NULL or valid for the call.
        let c = unsafe {
            (api.instantiate)(
                opt_ptr(&name),
                setup.fmu_type,
                opt_ptr(&guid),
                opt_ptr(&resources),
                &*callbacks,
                setup.visible,
                setup.logging_on,
            )
        };
        drop((name, guid, resources));
        if c.is_null() {
            return Err(log.all());
        }
        Ok(Instance {
            api,
            c,
            log,
            _callbacks: callbacks,
        })
    }

    pub fn new(api: &'static Api) -> Instance {
        Self::try_new(api, &Setup::default())
            .unwrap_or_else(|log| panic!("fmi2Instantiate returned NULL: {log:?}"))
    }

    pub fn log_len(&self) -> usize {
        self.log.len()
    }

    pub fn logs_since(&self, start: usize) -> Vec<LogRecord> {
        self.log.since(start)
    }

    // ---- life cycle ----

    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> Status {
        // SAFETY: `self.c` is a live instance.
        unsafe {
            (self.api.setup_experiment)(
                self.c,
                FALSE,
                0.0,
                start_time,
                stop_time.is_some() as Boolean,
                stop_time.unwrap_or(0.0),
            )
        }
    }

    pub fn enter_initialization_mode(&mut self) -> Status {
        // SAFETY: `self.c` is a live instance.
        unsafe { (self.api.enter_initialization_mode)(self.c) }
    }

    pub fn exit_initialization_mode(&mut self) -> Status {
        // SAFETY: `self.c` is a live instance.
        unsafe { (self.api.exit_initialization_mode)(self.c) }
    }

    pub fn terminate(&mut self) -> Status {
        // SAFETY: `self.c` is a live instance.
        unsafe { (self.api.terminate)(self.c) }
    }

    pub fn reset(&mut self) -> Status {
        // SAFETY: `self.c` is a live instance.
        unsafe { (self.api.reset)(self.c) }
    }

    pub fn do_step(&mut self, time_s: f64, step_s: f64) -> Status {
        // SAFETY: `self.c` is a live instance.
        unsafe { (self.api.do_step)(self.c, time_s, step_s, FALSE) }
    }

    /// setupExperiment(start) + enter + exit initialization mode, asserting OK.
    pub fn initialize(&mut self, start_time: f64) {
        let steps = [
            (
                "fmi2SetupExperiment",
                self.setup_experiment(start_time, None),
            ),
            (
                "fmi2EnterInitializationMode",
                self.enter_initialization_mode(),
            ),
            (
                "fmi2ExitInitializationMode",
                self.exit_initialization_mode(),
            ),
        ];
        for (name, status) in steps {
            assert_eq!(
                status,
                OK,
                "{name}: {}; log {:?}",
                status_name(status),
                self.log.all()
            );
        }
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status {
        let owned: Vec<CString> = categories.iter().map(|s| c_string(s)).collect();
        let pointers: Vec<*const c_char> = owned.iter().map(|s| s.as_ptr()).collect();
        // SAFETY: `pointers` holds `categories.len()` valid strings.
        unsafe {
            (self.api.set_debug_logging)(
                self.c,
                on as Boolean,
                pointers.len(),
                if pointers.is_empty() {
                    ptr::null()
                } else {
                    pointers.as_ptr()
                },
            )
        }
    }

    // ---- values ----

    pub fn get_real(&mut self, vrs: &[ValueReference]) -> (Status, Vec<f64>) {
        let mut values = vec![f64::from_bits(0x7ff8_dead_beef_0001); vrs.len()];
        // SAFETY: both arrays hold `vrs.len()` elements.
        let status =
            unsafe { (self.api.get_real)(self.c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
        (status, values)
    }

    pub fn get_integer(&mut self, vrs: &[ValueReference]) -> (Status, Vec<c_int>) {
        let mut values = vec![c_int::MIN; vrs.len()];
        // SAFETY: both arrays hold `vrs.len()` elements.
        let status =
            unsafe { (self.api.get_integer)(self.c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
        (status, values)
    }

    pub fn get_boolean(&mut self, vrs: &[ValueReference]) -> (Status, Vec<Boolean>) {
        let mut values = vec![-7; vrs.len()];
        // SAFETY: both arrays hold `vrs.len()` elements.
        let status =
            unsafe { (self.api.get_boolean)(self.c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
        (status, values)
    }

    pub fn get_string(&mut self, vrs: &[ValueReference]) -> (Status, Vec<Option<String>>) {
        let mut values = vec![ptr::null::<c_char>(); vrs.len()];
        // SAFETY: both arrays hold `vrs.len()` elements.
        let status =
            unsafe { (self.api.get_string)(self.c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
        // SAFETY: the FMU returns NULL or valid strings.
        let strings = values
            .iter()
            .map(|&p| unsafe { optional_string(p) })
            .collect();
        (status, strings)
    }

    pub fn set_real(&mut self, vrs: &[ValueReference], values: &[f64]) -> Status {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: both arrays hold `vrs.len()` elements.
        unsafe { (self.api.set_real)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    pub fn set_integer(&mut self, vrs: &[ValueReference], values: &[c_int]) -> Status {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: both arrays hold `vrs.len()` elements.
        unsafe { (self.api.set_integer)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    pub fn set_boolean(&mut self, vrs: &[ValueReference], values: &[Boolean]) -> Status {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: both arrays hold `vrs.len()` elements.
        unsafe { (self.api.set_boolean)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    pub fn set_string(&mut self, vrs: &[ValueReference], values: &[&str]) -> Status {
        assert_eq!(vrs.len(), values.len());
        let owned: Vec<CString> = values.iter().map(|s| c_string(s)).collect();
        let pointers: Vec<*const c_char> = owned.iter().map(|s| s.as_ptr()).collect();
        // SAFETY: both arrays hold `vrs.len()` elements.
        unsafe { (self.api.set_string)(self.c, vrs.as_ptr(), vrs.len(), pointers.as_ptr()) }
    }

    pub fn get_real_one(&mut self, vr: ValueReference) -> f64 {
        let (status, values) = self.get_real(&[vr]);
        assert_eq!(status, OK, "fmi2GetReal({vr}): {}", status_name(status));
        values[0]
    }

    /// Every readable value, or the first failing status.
    pub fn values(&mut self) -> Result<Values, Status> {
        let (status, reals) = self.get_real(&vars::reals());
        if status != OK {
            return Err(status);
        }
        let (status, integers) = self.get_integer(&vars::integers());
        if status != OK {
            return Err(status);
        }
        let (status, booleans) = self.get_boolean(&vars::booleans());
        if status != OK {
            return Err(status);
        }
        Ok(Values {
            real_bits: reals.iter().map(|v| v.to_bits()).collect(),
            integers,
            booleans,
        })
    }

    // ---- FMU state ----

    pub fn get_fmu_state(&mut self, state: &mut FmuState) -> Status {
        // SAFETY: `state` is a valid out-pointer.
        unsafe { (self.api.get_fmu_state)(self.c, state) }
    }

    pub fn set_fmu_state(&mut self, state: FmuState) -> Status {
        // SAFETY: `self.c` is a live instance; the FMU must check `state`.
        unsafe { (self.api.set_fmu_state)(self.c, state) }
    }

    pub fn free_fmu_state(&mut self, state: &mut FmuState) -> Status {
        // SAFETY: `state` is a valid in/out pointer.
        unsafe { (self.api.free_fmu_state)(self.c, state) }
    }

    pub fn serialized_size(&mut self, state: FmuState) -> (Status, usize) {
        let mut size = usize::MAX;
        // SAFETY: `size` is a valid out-pointer.
        let status = unsafe { (self.api.serialized_fmu_state_size)(self.c, state, &mut size) };
        (status, size)
    }

    /// Serializes into a buffer of exactly `size` bytes.
    pub fn serialize_into(&mut self, state: FmuState, size: usize) -> (Status, Vec<u8>) {
        let mut bytes = vec![0xA5u8; size];
        // SAFETY: `bytes` holds `size` bytes.
        let status = unsafe {
            (self.api.serialize_fmu_state)(self.c, state, bytes.as_mut_ptr().cast(), size)
        };
        (status, bytes)
    }

    /// Size query plus serialization, asserting both succeed.
    pub fn serialize(&mut self, state: FmuState) -> Vec<u8> {
        let (status, size) = self.serialized_size(state);
        assert_eq!(
            status,
            OK,
            "fmi2SerializedFMUstateSize: {}",
            status_name(status)
        );
        let (status, bytes) = self.serialize_into(state, size);
        assert_eq!(status, OK, "fmi2SerializeFMUstate: {}", status_name(status));
        bytes
    }

    pub fn deserialize(&mut self, bytes: &[u8], state: &mut FmuState) -> Status {
        let data = if bytes.is_empty() {
            ptr::null()
        } else {
            bytes.as_ptr().cast()
        };
        // SAFETY: `data` holds `bytes.len()` bytes; `state` is a valid out-pointer.
        unsafe { (self.api.de_serialize_fmu_state)(self.c, data, bytes.len(), state) }
    }

    /// Takes a snapshot, serializes it and frees it.
    pub fn snapshot_bytes(&mut self) -> Vec<u8> {
        let mut state = ptr::null_mut();
        let status = self.get_fmu_state(&mut state);
        assert_eq!(status, OK, "fmi2GetFMUstate: {}", status_name(status));
        let bytes = self.serialize(state);
        assert_eq!(self.free_fmu_state(&mut state), OK);
        bytes
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if !self.c.is_null() {
            // SAFETY: `self.c` is a live instance, freed exactly once.
            unsafe { (self.api.free_instance)(self.c) };
            self.c = ptr::null_mut();
        }
    }
}

pub fn c_string(text: &str) -> CString {
    CString::new(text).expect("test strings contain no NUL")
}

fn opt_ptr(text: &Option<CString>) -> *const c_char {
    text.as_ref().map_or(ptr::null(), |s| s.as_ptr())
}

/// Whether `message` could be misread by a printf-style logger: any `%`
/// not doubled.
pub fn has_format_directive(message: &str) -> bool {
    let mut chars = message.chars();
    while let Some(c) = chars.next() {
        if c == '%' && chars.next() != Some('%') {
            return true;
        }
    }
    false
}
