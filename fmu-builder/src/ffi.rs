//! The bodies of the FMI 2.0 Co-Simulation and Model Exchange C functions,
//! generic over the unit.
//! `export_fmu!` defines the `#[no_mangle]` symbols that call these.
//!
//! Every function: checks that the component is a live instance of this
//! library, checks the state machine, runs inside `catch_unwind` (a panic
//! becomes fmi2Fatal with a log line, never an unwind across the C boundary),
//! and logs the reason of every fmi2Error.

use crate::calibration::CalibrationError;
use crate::instance::serial::SerialError;
use crate::instance::{self, Allowed, DefinitionCell, InstanceError, Interface, Phase, UnitInstance};
use crate::logger::{Category, Logger, UnknownCategory};
use crate::model::Model;
use fmi_sys::fmi2::*;
use std::collections::{HashMap, HashSet};
use std::ffi::{c_char, c_int, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

pub const OK: fmi2Status = fmi2Status_fmi2OK;
pub const WARNING: fmi2Status = fmi2Status_fmi2Warning;
pub const DISCARD: fmi2Status = fmi2Status_fmi2Discard;
pub const ERROR: fmi2Status = fmi2Status_fmi2Error;
pub const FATAL: fmi2Status = fmi2Status_fmi2Fatal;

/// Why an FMI function returns fmi2Error: an argument it cannot use, or the
/// refusal of the instance, of a serialized state or of a log category. Its
/// message is logged with the function's name (see [`call`]).
#[derive(Debug, thiserror::Error)]
pub enum CallError {
    #[error("{what} is NULL")]
    Null { what: &'static str },
    #[error("{what} is NULL with {n} elements")]
    NullArray { what: &'static str, n: usize },
    #[error("{what} is not UTF-8")]
    NotUtf8 { what: &'static str, source: std::str::Utf8Error },
    /// `state`: the pointer's address.
    #[error("FMUstate {state:#x} is not a live state of this FMU (freed already, or made by another FMU)")]
    StateNotLive { state: usize },
    #[error("FMUstate was freed meanwhile")]
    StateFreed,
    #[error("the buffer has {size} bytes; the state needs {needed}")]
    BufferTooSmall { size: usize, needed: usize },
    #[error("fmi2DoStep runs synchronously: there is no step to cancel")]
    NoStepToCancel,
    /// A function this FMU does not provide, and why.
    #[error("{why}")]
    Unsupported { why: &'static str },
    #[error(transparent)]
    Instance(#[from] InstanceError),
    #[error(transparent)]
    State(#[from] SerialError),
    #[error(transparent)]
    Logging(#[from] UnknownCategory),
}

/// Why fmi2Instantiate returns NULL; logged as `fmi2Instantiate: <message>`.
#[derive(Debug, thiserror::Error)]
pub enum InstantiateError {
    #[error("instanceName is NULL or empty")]
    NoInstanceName,
    #[error("the callback functions allocateMemory and freeMemory must not be NULL")]
    NoMemoryCallbacks,
    #[error(
        "fmuType {fmu_type} is neither fmi2ModelExchange ({}) nor fmi2CoSimulation ({}), which '{model}' supports",
        fmi2Type_fmi2ModelExchange,
        fmi2Type_fmi2CoSimulation
    )]
    UnknownFmuType { model: &'static str, fmu_type: fmi2Type },
    /// fmuGUID or fmuResourceLocation is NULL or not UTF-8.
    #[error(transparent)]
    Argument(#[from] CallError),
    #[error("fmuResourceLocation '{location}' is not a file URI (file:///... or file:/...)")]
    NotFileUri { location: String },
    /// Another GUID, and no calibrated description of this binary for it.
    #[error("{0} (the modelDescription.xml belongs to another build)")]
    Calibration(#[source] CalibrationError),
    #[error("a calibrated start value is refused: {0}")]
    CalibratedStart(#[source] InstanceError),
}

/// Addresses of the live instances of this library. Guards against calls
/// with a freed or foreign pointer (a double free is refused, not a crash).
/// With its lock-free copy below and the states' registry, it is the only
/// process-wide mutable state, and it holds no simulation data.
static LIVE: Mutex<Option<HashSet<usize>>> = Mutex::new(None);

/// A lock-free copy of LIVE for the check every FMI call makes: a lock and a
/// hash per call cost 8 % of a macro step, and the diagnosis's worker
/// threads, each stepping its own instances, contended for the lock (a
/// thread-local cache of LIVE instead reached its variables through
/// `__tls_get_addr`, another 70 instructions a call from a shared library).
/// An instance is written into one of `LIVE_PROBES` slots from its address's
/// hash when it is created and cleared before it is freed, both under LIVE's
/// lock. A slot holding the address proves the instance live; an address in
/// none of its slots (they were taken) is looked up in LIVE.
const LIVE_SLOTS: usize = 64;
const LIVE_PROBES: usize = 4;
static LIVE_FAST: [AtomicUsize; LIVE_SLOTS] = [const { AtomicUsize::new(0) }; LIVE_SLOTS];

/// The first slot for the address `p`: Fibonacci hashing of its 16-byte
/// granules, so that instances a few kilobytes apart land apart.
fn live_slot(p: usize) -> usize {
    ((p as u64 >> 4).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - LIVE_SLOTS.trailing_zeros())) as usize
}

fn live_probes(p: usize) -> impl Iterator<Item = &'static AtomicUsize> {
    let first = live_slot(p);
    (0..LIVE_PROBES).map(move |k| &LIVE_FAST[(first + k) % LIVE_SLOTS])
}

fn live_insert(p: usize) {
    let mut guard = LIVE.lock().unwrap_or_else(|e| e.into_inner());
    guard.get_or_insert_with(HashSet::new).insert(p);
    if let Some(slot) = live_probes(p).find(|s| s.load(Ordering::Relaxed) == 0) {
        slot.store(p, Ordering::Release);
    }
}
fn live_remove(p: usize) -> bool {
    let mut guard = LIVE.lock().unwrap_or_else(|e| e.into_inner());
    for slot in live_probes(p) {
        if slot.load(Ordering::Relaxed) == p {
            slot.store(0, Ordering::Release);
        }
    }
    guard.as_mut().is_some_and(|s| s.remove(&p))
}
#[inline]
fn is_live(p: usize) -> bool {
    p != 0 && (live_probes(p).any(|s| s.load(Ordering::Acquire) == p) || is_live_locked(p))
}
#[cold]
fn is_live_locked(p: usize) -> bool {
    LIVE.lock().unwrap_or_else(|e| e.into_inner()).as_ref().is_some_and(|s| s.contains(&p))
}

/// The live FMU states of this library (address -> the instance that made
/// it), checked like instances: a state freed twice, a freed state, or
/// another library's state is refused with fmi2Error instead of being read.
/// An instance's states are freed with it.
static STATES: Mutex<Option<HashMap<usize, usize>>> = Mutex::new(None);

fn states() -> std::sync::MutexGuard<'static, Option<HashMap<usize, usize>>> {
    STATES.lock().unwrap_or_else(|e| e.into_inner())
}
fn state_insert(p: usize, owner: usize) {
    states().get_or_insert_with(HashMap::new).insert(p, owner);
}
fn state_remove(p: usize) -> bool {
    states().as_mut().is_some_and(|s| s.remove(&p).is_some())
}
fn state_is_live(p: usize) -> bool {
    states().as_ref().is_some_and(|s| s.contains_key(&p))
}
/// Removes and returns the states made by the instance `owner`.
fn states_of(owner: usize) -> Vec<usize> {
    let mut guard = states();
    let Some(s) = guard.as_mut() else { return Vec::new() };
    let mine: Vec<usize> = s.iter().filter(|(_, &o)| o == owner).map(|(&p, _)| p).collect();
    for p in &mine {
        s.remove(p);
    }
    mine
}

/// The state behind `state`, if it is a live state of this library.
/// # Safety
/// Live states are `Box<SimState<M>>` leaked by `get_fmu_state`/`deserialize_fmu_state`.
unsafe fn live_state<'a, M: Model>(state: fmi2FMUstate) -> Result<&'a mut instance::SimState<M>, CallError> {
    if state.is_null() {
        return Err(CallError::Null { what: "FMUstate" });
    }
    if !state_is_live(state as usize) {
        return Err(CallError::StateNotLive { state: state as usize });
    }
    // SAFETY: as documented.
    Ok(unsafe { &mut *(state as *mut instance::SimState<M>) })
}

/// Frees the registries of live instances and states (the library is being
/// unloaded: `export_fmu!`'s destructor calls it with [`DefinitionCell::release`]).
pub fn release_globals() {
    let mut guard = LIVE.lock().unwrap_or_else(|e| e.into_inner());
    guard.take();
    LIVE_FAST.iter().for_each(|s| s.store(0, Ordering::Release));
    drop(guard);
    states().take();
}

/// The destructor of a unit's library (`dlclose`, process exit): frees the
/// shared description and tables and the registries.
/// # Safety
/// Only from the library's destructor.
pub unsafe fn unload<M: Model>(fmu: &'static DefinitionCell<M>) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: as the caller promises.
        unsafe { fmu.release() };
        release_globals();
    }));
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

/// Runs `body` on the instance behind `c` if it is live and in an allowed phase.
/// Inlined into each exported function, with its refusals out of line: what
/// a call that goes through costs is the live check, one test of the phase
/// against the allowed set's mask, the log filter and `body`.
/// # Safety
/// `c` must be null or a pointer returned by this library's `fmi2Instantiate`.
#[inline(always)]
pub unsafe fn call<M: Model>(
    c: fmi2Component,
    function: &'static str,
    allowed: Allowed,
    body: impl FnOnce(&mut UnitInstance<M>) -> Result<fmi2Status, CallError>,
) -> fmi2Status {
    if c.is_null() || !is_live(c as usize) {
        return ERROR;
    }
    // SAFETY: live pointers are Box<UnitInstance<M>> leaked by `instantiate`.
    let inst = unsafe { &mut *(c as *mut UnitInstance<M>) };
    // No set allows the fatal phase (`Allowed::new` refuses one that does).
    if !allowed.contains(inst.phase()) {
        return refused(inst, function, allowed);
    }
    inst.log(Category::Calls, function);
    match catch_unwind(AssertUnwindSafe(|| body(&mut *inst))) {
        Ok(Ok(status)) => status,
        Ok(Err(e)) => failed(&inst.logger, function, e),
        Err(p) => panicked(inst, function, p),
    }
}

/// A call in a phase that does not allow it: fmi2Fatal after a fatal
/// error, fmi2Error otherwise, with the reason logged.
#[cold]
#[inline(never)]
fn refused<M: Model>(inst: &UnitInstance<M>, function: &'static str, allowed: Allowed) -> fmi2Status {
    if inst.phase() == Phase::Fatal {
        inst.log(
            Category::Fatal,
            &format!("{function}: the instance had a fatal error; only fmi2FreeInstance is allowed"),
        );
        return FATAL;
    }
    if let Err(e) = inst.check_phase(function, allowed) {
        inst.log(Category::Error, &e.to_string());
    }
    ERROR
}

/// A call that failed: its reason logged.
#[cold]
#[inline(never)]
fn failed(logger: &Logger, function: &'static str, e: CallError) -> fmi2Status {
    logger.log(Category::Error, &format!("{function}: {e}"));
    ERROR
}

/// A call that panicked: the instance is fatal from now on.
#[cold]
#[inline(never)]
fn panicked<M: Model>(
    inst: &mut UnitInstance<M>,
    function: &'static str,
    p: Box<dyn std::any::Any + Send>,
) -> fmi2Status {
    inst.sim.phase = Phase::Fatal;
    inst.log(Category::Fatal, &format!("{function}: internal error (panic): {}", panic_message(&*p)));
    FATAL
}

/// A C string argument, or an error naming it.
unsafe fn string_arg(p: fmi2String, what: &'static str) -> Result<String, CallError> {
    if p.is_null() {
        return Err(CallError::Null { what });
    }
    // SAFETY: the caller passes a NUL-terminated string.
    unsafe { CStr::from_ptr(p) }.to_str().map(str::to_string).map_err(|source| CallError::NotUtf8 { what, source })
}

/// A C array argument of n elements, or an error (NULL with n > 0).
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &'static str) -> Result<&'a [T], CallError> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(CallError::NullArray { what, n });
    }
    // SAFETY: the caller passes n valid elements.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &'static str) -> Result<&'a mut [T], CallError> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(CallError::NullArray { what, n });
    }
    // SAFETY: the caller passes n valid elements.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

pub fn types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn version() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate<M: Model>(
    fmu: &'static DefinitionCell<M>,
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let result = catch_unwind(AssertUnwindSafe(|| unsafe {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        let cb = *functions;
        let name = string_arg(instance_name, "instanceName").unwrap_or_default();
        let logger = Logger::new(cb.logger, cb.componentEnvironment, &name, logging_on != 0);
        let fail = |e: InstantiateError| {
            logger.log(Category::Error, &format!("fmi2Instantiate: {e}"));
            std::ptr::null_mut()
        };
        if cb.logger.is_none() {
            return std::ptr::null_mut();
        }
        if name.is_empty() {
            return fail(InstantiateError::NoInstanceName);
        }
        if cb.allocateMemory.is_none() || cb.freeMemory.is_none() {
            return fail(InstantiateError::NoMemoryCallbacks);
        }
        #[allow(non_upper_case_globals)]
        let interface = match fmu_type {
            fmi2Type_fmi2CoSimulation => Interface::CoSimulation,
            fmi2Type_fmi2ModelExchange => Interface::ModelExchange,
            _ => return fail(InstantiateError::UnknownFmuType { model: M::info().name, fmu_type }),
        };
        let definition = fmu.get();
        let given = match string_arg(guid, "fmuGUID") {
            Ok(g) => g,
            Err(e) => return fail(e.into()),
        };
        let location = match string_arg(resource_location, "fmuResourceLocation") {
            Ok(loc) if loc.starts_with("file:///") || loc.starts_with("file:/") => loc,
            Ok(location) => return fail(InstantiateError::NotFileUri { location }),
            Err(e) => return fail(e.into()),
        };
        // Another GUID: a calibrated re-packaging of this unit, or a mistake.
        let calibrated = if given != definition.description.guid {
            match crate::calibration::calibrated_starts(&definition.description, &location, &given) {
                Ok(starts) => starts,
                Err(e) => return fail(InstantiateError::Calibration(e)),
            }
        } else {
            Vec::new()
        };
        let mut inst = Box::new(UnitInstance::<M>::new(definition, logger, interface));
        match crate::calibration::resources_of(&location) {
            Ok(dir) => inst.set_resources(dir),
            Err(e) => inst.log(
                Category::Warning,
                &format!("fmi2Instantiate: fmuResourceLocation: {e}; a relative file name is opened against the working directory"),
            ),
        }
        if let Err(e) = inst.set_calibration(calibrated) {
            let e = InstantiateError::CalibratedStart(e);
            inst.log(Category::Error, &format!("fmi2Instantiate: {e}"));
            return std::ptr::null_mut();
        }
        let p = Box::into_raw(inst) as fmi2Component;
        live_insert(p as usize);
        p
    }));
    result.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    if c.is_null() || !live_remove(c as usize) {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: it was live, so it is our leaked box; removed from LIVE first.
        drop(unsafe { Box::from_raw(c as *mut UnitInstance<M>) });
        for p in states_of(c as usize) {
            // SAFETY: a live state of this library, removed from STATES first.
            drop(unsafe { Box::from_raw(p as *mut instance::SimState<M>) });
        }
    }));
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetDebugLogging", instance::ANY, |inst| {
            let cats = slice(categories, n, "categories")?;
            let names = cats.iter().map(|&p| string_arg(p, "category")).collect::<Result<Vec<_>, _>>()?;
            inst.logger.set_debug(on != 0, &names)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start: fmi2Real,
    stop_defined: fmi2Boolean,
    stop: fmi2Real,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetupExperiment", instance::INSTANTIATED, |inst| {
            inst.setup_experiment(
                (tolerance_defined != 0).then_some(tolerance),
                start,
                (stop_defined != 0).then_some(stop),
            )?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2EnterInitializationMode", instance::INSTANTIATED, |inst| {
            inst.enter_initialization_mode();
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2ExitInitializationMode", instance::INIT_MODE, |inst| {
            inst.exit_initialization_mode()?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn terminate<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2Terminate", instance::TERMINATE, |inst| {
            inst.terminate();
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn reset<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2Reset", instance::ANY, |inst| {
            inst.reset();
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays of `n` elements, as in the FMI 2.0 standard.
pub unsafe fn get_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    out: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetReal", instance::GET, |inst| {
            inst.get_reals(slice(vr, n, "vr")?, slice_mut(out, n, "value")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays of `n` elements, as in the FMI 2.0 standard.
pub unsafe fn get_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    out: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetInteger", instance::GET, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let out = slice_mut(out, n, "value")?;
            inst.refresh()?;
            for (&r, o) in vrs.iter().zip(out.iter_mut()) {
                inst.decl(model_description::BaseType::Integer, r)?;
                *o = inst.sim.values.ints[r as usize];
            }
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays of `n` elements, as in the FMI 2.0 standard.
pub unsafe fn get_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    out: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetBoolean", instance::GET, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let out = slice_mut(out, n, "value")?;
            inst.refresh()?;
            for (&r, o) in vrs.iter().zip(out.iter_mut()) {
                inst.decl(model_description::BaseType::Boolean, r)?;
                *o = inst.sim.values.bools[r as usize] as fmi2Boolean;
            }
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays of `n` elements, as in the FMI 2.0 standard. The returned strings
/// stay valid until the next call on this instance.
pub unsafe fn get_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    out: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetString", instance::GET, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let out = slice_mut(out, n, "value")?;
            inst.refresh()?;
            inst.string_buffer.clear();
            for &r in vrs {
                inst.decl(model_description::BaseType::String, r)?;
                let s =
                    std::ffi::CString::new(inst.sim.values.strings[r as usize].replace('\0', " ")).unwrap_or_default();
                inst.string_buffer.push(s);
            }
            for (o, s) in out.iter_mut().zip(&inst.string_buffer) {
                *o = s.as_ptr();
            }
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays of `n` elements, as in the FMI 2.0 standard.
pub unsafe fn set_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    vals: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetReal", instance::SET, |inst| {
            inst.set_reals(slice(vr, n, "vr")?, slice(vals, n, "value")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays of `n` elements, as in the FMI 2.0 standard.
pub unsafe fn set_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    vals: *const fmi2Integer,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetInteger", instance::SET, |inst| {
            inst.set_integers(slice(vr, n, "vr")?, slice(vals, n, "value")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays of `n` elements, as in the FMI 2.0 standard.
pub unsafe fn set_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    vals: *const fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetBoolean", instance::SET, |inst| {
            let vals = slice(vals, n, "value")?.iter().map(|&b| b != 0);
            inst.set_booleans(slice(vr, n, "vr")?, vals)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays of `n` elements, as in the FMI 2.0 standard.
pub unsafe fn set_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    vals: *const fmi2String,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetString", instance::SET, |inst| {
            let vals =
                slice(vals, n, "value")?.iter().map(|&p| string_arg(p, "value")).collect::<Result<Vec<_>, _>>()?;
            inst.set_strings(slice(vr, n, "vr")?, &vals)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays of `n` elements, as in the FMI 2.0 standard.
pub unsafe fn set_real_input_derivatives<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    order: *const fmi2Integer,
    vals: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetRealInputDerivatives", instance::RUNNING, |inst| {
            inst.check_interface("fmi2SetRealInputDerivatives", Interface::CoSimulation)?;
            inst.set_input_derivatives(slice(vr, n, "vr")?, slice(order, n, "order")?, slice(vals, n, "value")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays of `n` elements, as in the FMI 2.0 standard.
pub unsafe fn get_real_output_derivatives<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    order: *const fmi2Integer,
    out: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetRealOutputDerivatives", instance::STEPPING, |inst| {
            inst.get_output_derivatives(slice(vr, n, "vr")?, slice(order, n, "order")?, slice_mut(out, n, "value")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn do_step<M: Model>(c: fmi2Component, t: fmi2Real, h: fmi2Real, _no_set_prior: fmi2Boolean) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2DoStep", instance::STEPPING, |inst| {
            inst.do_step(t, h)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn cancel_step<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe { call::<M>(c, "fmi2CancelStep", instance::ANY, |_| Err(CallError::NoStepToCancel)) }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn get_status<M: Model>(c: fmi2Component, _kind: fmi2StatusKind, _value: *mut fmi2Status) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetStatus", instance::ANY, |inst| {
            inst.log(Category::Warning, "fmi2GetStatus: fmi2DoStep runs synchronously, so no status is pending");
            Ok(DISCARD)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn get_real_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Real) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetRealStatus", instance::ANY, |inst| {
            if kind != fmi2StatusKind_fmi2LastSuccessfulTime {
                inst.log(Category::Warning, &format!("fmi2GetRealStatus: status kind {kind} has no Real value"));
                return Ok(DISCARD);
            }
            let out = slice_mut(value, 1, "value")?;
            out[0] = inst.sim.t;
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn get_integer_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetIntegerStatus", instance::ANY, |inst| {
            inst.log(Category::Warning, &format!("fmi2GetIntegerStatus: status kind {kind} has no Integer value"));
            Ok(DISCARD)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetBooleanStatus", instance::ANY, |inst| {
            if kind != fmi2StatusKind_fmi2Terminated {
                inst.log(Category::Warning, &format!("fmi2GetBooleanStatus: status kind {kind} has no Boolean value"));
                return Ok(DISCARD);
            }
            slice_mut(value, 1, "value")?[0] = 0;
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn get_string_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetStringStatus", instance::ANY, |inst| {
            inst.log(Category::Warning, &format!("fmi2GetStringStatus: status kind {kind} has no String value"));
            Ok(DISCARD)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`; `state` a valid pointer.
pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetFMUstate", instance::ANY, |inst| {
            if state.is_null() {
                return Err(CallError::Null { what: "FMUstate" });
            }
            if (*state).is_null() {
                let p = Box::into_raw(Box::new(inst.sim.clone())) as fmi2FMUstate;
                state_insert(p as usize, inst as *const UnitInstance<M> as usize);
                *state = p;
            } else {
                // Reuse the master's earlier state: no allocation in a loop of saves.
                live_state::<M>(*state)?.clone_from(&inst.sim);
            }
            Ok(OK)
        })
    }
}

/// # Safety
/// `state` as returned by `fmi2GetFMUstate` of this instance.
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetFMUstate", instance::ANY, |inst| {
            inst.restore(live_state::<M>(state)?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `state` as returned by `fmi2GetFMUstate` of this instance.
pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2FreeFMUstate", instance::ANY, |_| {
            if state.is_null() || (*state).is_null() {
                return Ok(OK);
            }
            live_state::<M>(*state)?;
            if !state_remove(*state as usize) {
                return Err(CallError::StateFreed);
            }
            drop(Box::from_raw(*state as *mut instance::SimState<M>));
            *state = std::ptr::null_mut();
            Ok(OK)
        })
    }
}

/// # Safety
/// `state` as returned by `fmi2GetFMUstate` of this instance.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SerializedFMUstateSize", instance::ANY, |inst| {
            if size.is_null() {
                return Err(CallError::Null { what: "size" });
            }
            let sim = live_state::<M>(state)?;
            *size = instance::serial::serialize(inst, sim).len();
            Ok(OK)
        })
    }
}

/// # Safety
/// `state` as returned by `fmi2GetFMUstate`; `bytes` of `size` bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SerializeFMUstate", instance::ANY, |inst| {
            let sim = live_state::<M>(state)?;
            let data = instance::serial::serialize(inst, sim);
            if data.len() > size {
                return Err(CallError::BufferTooSmall { size, needed: data.len() });
            }
            let out = slice_mut(bytes as *mut u8, data.len(), "serializedState")?;
            out.copy_from_slice(&data);
            Ok(OK)
        })
    }
}

/// # Safety
/// `bytes` of `size` bytes; `state` a valid pointer.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2DeSerializeFMUstate", instance::ANY, |inst| {
            if state.is_null() {
                return Err(CallError::Null { what: "FMUstate" });
            }
            let data = slice(bytes as *const u8, size, "serializedState")?;
            let sim = instance::serial::deserialize(inst, data)?;
            if (*state).is_null() {
                let p = Box::into_raw(Box::new(sim)) as fmi2FMUstate;
                state_insert(p as usize, inst as *const UnitInstance<M> as usize);
                *state = p;
            } else {
                *live_state::<M>(*state)? = sim;
            }
            Ok(OK)
        })
    }
}

// --- Model Exchange ----------------------------------------------------------

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn set_time<M: Model>(c: fmi2Component, t: fmi2Real) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetTime", instance::EVENT_OR_CONTINUOUS, |inst| {
            inst.set_time(t)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `x` of `nx` elements.
pub unsafe fn set_continuous_states<M: Model>(c: fmi2Component, x: *const fmi2Real, nx: usize) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetContinuousStates", instance::CONTINUOUS_TIME_MODE, |inst| {
            inst.set_continuous_states(slice(x, nx, "x")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn enter_event_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2EnterEventMode", instance::EVENT_OR_CONTINUOUS, |inst| {
            inst.enter_event_mode()?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `info` a valid pointer.
pub unsafe fn new_discrete_states<M: Model>(c: fmi2Component, info: *mut fmi2EventInfo) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2NewDiscreteStates", instance::EVENT_MODE, |inst| {
            if info.is_null() {
                return Err(CallError::Null { what: "fmi2eventInfo" });
            }
            let e = inst.new_discrete_states()?;
            let info = &mut *info;
            info.newDiscreteStatesNeeded = e.new_discrete_states_needed as fmi2Boolean;
            info.terminateSimulation = e.terminate_simulation as fmi2Boolean;
            info.nominalsOfContinuousStatesChanged = e.nominals_changed as fmi2Boolean;
            info.valuesOfContinuousStatesChanged = e.values_changed as fmi2Boolean;
            info.nextEventTimeDefined = e.next_event_time.is_some() as fmi2Boolean;
            info.nextEventTime = e.next_event_time.unwrap_or(0.0);
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn enter_continuous_time_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2EnterContinuousTimeMode", instance::EVENT_MODE, |inst| {
            inst.enter_continuous_time_mode()?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `enter_event_mode` and `terminate` valid pointers.
pub unsafe fn completed_integrator_step<M: Model>(
    c: fmi2Component,
    _no_set_prior: fmi2Boolean,
    enter_event_mode: *mut fmi2Boolean,
    terminate: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2CompletedIntegratorStep", instance::CONTINUOUS_TIME_MODE, |inst| {
            if enter_event_mode.is_null() {
                return Err(CallError::Null { what: "enterEventMode" });
            }
            if terminate.is_null() {
                return Err(CallError::Null { what: "terminateSimulation" });
            }
            let event = inst.completed_integrator_step()?;
            *enter_event_mode = event as fmi2Boolean;
            *terminate = 0;
            Ok(OK)
        })
    }
}

/// # Safety
/// `dx` of `nx` elements.
pub unsafe fn get_derivatives<M: Model>(c: fmi2Component, dx: *mut fmi2Real, nx: usize) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetDerivatives", instance::ME_GET, |inst| {
            inst.get_derivatives(slice_mut(dx, nx, "derivatives")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `z` of `nz` elements.
pub unsafe fn get_event_indicators<M: Model>(c: fmi2Component, z: *mut fmi2Real, nz: usize) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetEventIndicators", instance::ME_GET, |inst| {
            inst.get_event_indicators(slice_mut(z, nz, "eventIndicators")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `x` of `nx` elements.
pub unsafe fn get_continuous_states<M: Model>(c: fmi2Component, x: *mut fmi2Real, nx: usize) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetContinuousStates", instance::ME_GET, |inst| {
            inst.get_continuous_states(slice_mut(x, nx, "x")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `x` of `nx` elements.
pub unsafe fn get_nominals<M: Model>(c: fmi2Component, x: *mut fmi2Real, nx: usize) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2GetNominalsOfContinuousStates", instance::ME_NOMINALS, |inst| {
            inst.get_nominals(slice_mut(x, nx, "x_nominal")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by `fmi2Instantiate`.
pub unsafe fn unsupported<M: Model>(c: fmi2Component, function: &'static str, why: &'static str) -> fmi2Status {
    unsafe { call::<M>(c, function, instance::ANY, |_| Err(CallError::Unsupported { why })) }
}

/// The model description XML, for the packager (a C-ABI entry point, so it
/// is read through `dlopen` without a Rust ABI).
pub fn model_description_xml<M: Model>(fmu: &'static DefinitionCell<M>) -> *const c_char {
    catch_unwind(AssertUnwindSafe(|| fmu.get().xml.as_ptr())).unwrap_or(std::ptr::null())
}

/// The unit's documentation (Markdown), for the packager.
pub fn documentation<M: Model>(fmu: &'static DefinitionCell<M>) -> *const c_char {
    catch_unwind(AssertUnwindSafe(|| fmu.get().documentation.as_ptr())).unwrap_or(std::ptr::null())
}

#[doc(hidden)]
pub type CInt = c_int;
#[doc(hidden)]
pub type CVoid = c_void;
