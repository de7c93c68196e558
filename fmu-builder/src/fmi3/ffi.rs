//! The bodies of the FMI 3.0 C functions, generic over the unit.
//! `__export_fmi3!` defines the `#[no_mangle]` symbols that call these.
//!
//! As for FMI 2.0 (`crate::ffi`): every function checks that the instance is
//! a live FMI 3.0 instance of this library, checks the state machine with the
//! FMI 3.0 function's name, runs inside `catch_unwind` (a panic becomes
//! fmi3Fatal with a log line, never an unwind across the C boundary), and
//! logs the reason of every fmi3Error. The instance is the FMI 2.0 one
//! ([`UnitInstance`]), wrapped with the FMI 3.0 value-reference mapping; the
//! FMI 3.0 instances and FMU states have their own registries, so a pointer
//! of one version handed to the other's functions is refused, not read.
//!
//! Not provided, each refused with fmi3Error and a logged reason (the
//! description says so with its capability flags): Scheduled Execution,
//! directional and adjoint derivatives, variable dependencies at run time,
//! configuration mode (no structural parameters), clocks, event mode in
//! Co-Simulation (`hasEventMode="false"`), `fmi3EvaluateDiscreteStates`.
//! Types the units do not have (Float32, the 8/16-bit and unsigned integers,
//! Binary, Clock) answer an empty call with fmi3OK and any value reference
//! with fmi3Error ("no Float32 variable with value reference ...").

use super::{Definition3, Definition3Cell, Var3};
use crate::instance::serial::SerialError;
use crate::instance::{self, Allowed, DefinitionCell, InstanceError, Interface, Phase, SimState, UnitInstance};
use crate::logger::{Category, Logger, UnknownCategory};
use crate::model::Model;
use fmi_sys::fmi3::*;
use std::collections::{HashMap, HashSet};
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Mutex;

pub const OK: fmi3Status = fmi3Status_fmi3OK;
pub const ERROR: fmi3Status = fmi3Status_fmi3Error;
pub const FATAL: fmi3Status = fmi3Status_fmi3Fatal;

/// Why an FMI 3.0 function returns fmi3Error; logged with the function's name.
#[derive(Debug, thiserror::Error)]
pub enum CallError {
    #[error("{what} is NULL")]
    Null { what: &'static str },
    #[error("{what} is NULL with {n} elements")]
    NullArray { what: &'static str, n: usize },
    #[error("{what} is not UTF-8")]
    NotUtf8 { what: &'static str, source: std::str::Utf8Error },
    #[error("FMUState {state:#x} is not a live state of this FMU (freed already, or made by another FMU)")]
    StateNotLive { state: usize },
    #[error("FMUState was freed meanwhile")]
    StateFreed,
    #[error("the buffer has {size} bytes; the state needs {needed}")]
    BufferTooSmall { size: usize, needed: usize },
    #[error("there is no {ty} variable with value reference {vr}")]
    NoVariable { ty: &'static str, vr: u32 },
    #[error("value reference {vr} is a {is} variable, not a {ty} one")]
    WrongType { ty: &'static str, vr: u32, is: &'static str },
    #[error("nValues = {values} for {refs} value references; every variable of this FMU is a scalar")]
    ValueCount { refs: usize, values: usize },
    #[error("'{name}' (value reference {vr}) cannot be set: {why}")]
    NotSettable { name: String, vr: u32, why: &'static str },
    #[error("'{name}' = {value} is not an item of its enumeration")]
    NotAnItem { name: String, value: i64 },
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

/// Why fmi3InstantiateCoSimulation/ModelExchange returns NULL; logged
/// through the given logMessage callback.
#[derive(Debug, thiserror::Error)]
pub enum InstantiateError {
    #[error("instanceName is NULL or empty")]
    NoInstanceName,
    #[error(transparent)]
    Argument(#[from] CallError),
    #[error("instantiationToken {given} is not this binary's {compiled}, and resourcePath is NULL (a calibrated FMU has its description in the resources)")]
    NoResources { given: String, compiled: String },
    #[error("instantiationToken is not this binary's: {0} (the modelDescription.xml belongs to another build)")]
    Calibration(#[source] crate::calibration::CalibrationError),
    #[error("a calibrated start value is refused: {0}")]
    CalibratedStart(#[source] InstanceError),
    #[error(
        "'{model}' does not provide Scheduled Execution (the description offers Model Exchange and Co-Simulation)"
    )]
    ScheduledExecution { model: &'static str },
}

/// An FMI 3.0 instance: the unit's instance and the buffers of the value
/// reference mapping (so that a get or set allocates nothing once warm).
pub struct Instance3<M: Model> {
    pub inst: UnitInstance<M>,
    pub def3: &'static Definition3,
    /// FMI 2.0 value references of the current call.
    vrs: Vec<u32>,
    ints: Vec<i32>,
    /// The event indicators, for a get of their variables.
    z: Vec<f64>,
}

/// The live FMI 3.0 instances of this library (addresses).
static LIVE: Mutex<Option<HashSet<usize>>> = Mutex::new(None);
/// The live FMI 3.0 FMU states: address -> the instance that made it.
static STATES: Mutex<Option<HashMap<usize, usize>>> = Mutex::new(None);

fn live() -> std::sync::MutexGuard<'static, Option<HashSet<usize>>> {
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}
fn states() -> std::sync::MutexGuard<'static, Option<HashMap<usize, usize>>> {
    STATES.lock().unwrap_or_else(|e| e.into_inner())
}
fn is_live(p: usize) -> bool {
    p != 0 && live().as_ref().is_some_and(|s| s.contains(&p))
}
fn state_is_live(p: usize) -> bool {
    states().as_ref().is_some_and(|s| s.contains_key(&p))
}
fn state_insert(p: usize, owner: usize) {
    states().get_or_insert_with(HashMap::new).insert(p, owner);
}

/// The state behind `state`, if it is a live FMI 3.0 state of this library.
/// # Safety
/// Live states are `Box<SimState<M>>` leaked by this module.
unsafe fn live_state<'a, M: Model>(state: fmi3FMUState) -> Result<&'a mut SimState<M>, CallError> {
    if state.is_null() {
        return Err(CallError::Null { what: "FMUState" });
    }
    if !state_is_live(state as usize) {
        return Err(CallError::StateNotLive { state: state as usize });
    }
    // SAFETY: as documented.
    Ok(unsafe { &mut *(state as *mut SimState<M>) })
}

/// The library's destructor: frees the FMI 3.0 definition and registries.
/// # Safety
/// Only from the library's destructor.
pub unsafe fn unload(cell: &'static Definition3Cell) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: as the caller promises.
        unsafe { cell.release() };
        live().take();
        states().take();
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

/// Runs `body` on the instance behind `c` if it is live, of the interface
/// `interface` (when given) and in an allowed phase.
/// # Safety
/// `c` must be null or a pointer returned by this library's fmi3Instantiate*.
pub unsafe fn call<M: Model>(
    c: fmi3Instance,
    function: &'static str,
    interface: Option<Interface>,
    allowed: Allowed,
    body: impl FnOnce(&mut Instance3<M>) -> Result<fmi3Status, CallError>,
) -> fmi3Status {
    if c.is_null() || !is_live(c as usize) {
        return ERROR;
    }
    // SAFETY: live pointers are Box<Instance3<M>> leaked by `instantiate`.
    let i3 = unsafe { &mut *(c as *mut Instance3<M>) };
    if i3.inst.phase() == Phase::Fatal {
        i3.inst.log(
            Category::Fatal,
            &format!("{function}: the instance had a fatal error; only fmi3FreeInstance is allowed"),
        );
        return FATAL;
    }
    let checked = match interface {
        Some(needs) => i3.inst.check_interface(function, needs),
        None => Ok(()),
    }
    .and_then(|_| i3.inst.check_phase(function, allowed));
    if let Err(e) = checked {
        i3.inst.log(Category::Error, &e.to_string());
        return ERROR;
    }
    i3.inst.log(Category::Calls, function);
    match catch_unwind(AssertUnwindSafe(|| body(&mut *i3))) {
        Ok(Ok(status)) => status,
        Ok(Err(e)) => {
            i3.inst.log(Category::Error, &format!("{function}: {}", fmi3_wording(&e.to_string())));
            ERROR
        }
        Err(p) => {
            i3.inst.sim.phase = Phase::Fatal;
            i3.inst.log(Category::Fatal, &format!("{function}: internal error (panic): {}", panic_message(&*p)));
            FATAL
        }
    }
}

/// The shared state machine's messages name FMI 2.0's functions where a
/// phase is meant; in an FMI 3.0 call they name FMI 3.0's.
fn fmi3_wording(message: &str) -> String {
    message.replace("fmi2ExitInitializationMode", "fmi3ExitInitializationMode")
}

unsafe fn string_arg(p: fmi3String, what: &'static str) -> Result<String, CallError> {
    if p.is_null() {
        return Err(CallError::Null { what });
    }
    // SAFETY: the caller passes a NUL-terminated string.
    unsafe { CStr::from_ptr(p) }.to_str().map(str::to_string).map_err(|source| CallError::NotUtf8 { what, source })
}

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

/// Writes an output argument, or refuses a NULL one.
unsafe fn put<T>(p: *mut T, value: T, what: &'static str) -> Result<(), CallError> {
    if p.is_null() {
        return Err(CallError::Null { what });
    }
    // SAFETY: the caller passes a valid pointer.
    unsafe { p.write(value) };
    Ok(())
}

fn check_counts(refs: usize, values: usize) -> Result<(), CallError> {
    if refs == values {
        Ok(())
    } else {
        Err(CallError::ValueCount { refs, values })
    }
}

pub fn version() -> *const c_char {
    c"3.0".as_ptr()
}

/// The FMI 3.0 description XML and terminals, for the packager.
pub fn model_description_xml<M: Model>(
    fmu: &'static DefinitionCell<M>,
    cell: &'static Definition3Cell,
) -> *const c_char {
    catch_unwind(AssertUnwindSafe(|| cell.get(fmu.get()).xml.as_ptr())).unwrap_or(std::ptr::null())
}

pub fn terminals_xml<M: Model>(fmu: &'static DefinitionCell<M>, cell: &'static Definition3Cell) -> *const c_char {
    catch_unwind(AssertUnwindSafe(|| cell.get(fmu.get()).terminals_xml.as_ptr())).unwrap_or(std::ptr::null())
}

/// fmi3InstantiateCoSimulation and fmi3InstantiateModelExchange.
/// # Safety
/// Arguments as in the FMI 3.0 standard.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate<M: Model>(
    fmu: &'static DefinitionCell<M>,
    cell: &'static Definition3Cell,
    interface: Interface,
    function: &'static str,
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    logging_on: fmi3Boolean,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let result = catch_unwind(AssertUnwindSafe(|| unsafe {
        let name = string_arg(instance_name, "instanceName").unwrap_or_default();
        // A NULL logMessage is allowed in FMI 3.0: then nothing is logged.
        let logger = Logger::new_fmi3(log_message, environment, &name, logging_on);
        let fail = |e: InstantiateError| {
            logger.log(Category::Error, &format!("{function}: {e}"));
            std::ptr::null_mut()
        };
        if name.is_empty() {
            return fail(InstantiateError::NoInstanceName);
        }
        let definition = fmu.get();
        let def3 = cell.get(definition);
        let given = match string_arg(token, "instantiationToken") {
            Ok(g) => g,
            Err(e) => return fail(e.into()),
        };
        // The resources folder (a native path; NULL is allowed: none).
        let calibrating = given != definition.description.guid;
        let resources = match (!resource_path.is_null()).then(|| string_arg(resource_path, "resourcePath")) {
            Some(Err(e)) if calibrating => return fail(e.into()),
            Some(Err(e)) => {
                let why = format!("{function}: {e}; a relative file name is opened against the working directory");
                logger.log(Category::Warning, &why);
                None
            }
            Some(Ok(p)) => Some(p),
            None => None,
        };
        // Another token: a calibrated re-packaging of this unit (its
        // description in the resources, as for FMI 2.0), or a mistake.
        let calibrated = if calibrating {
            let Some(path) = resources.as_deref() else {
                return fail(InstantiateError::NoResources { given, compiled: definition.description.guid.clone() });
            };
            let uri = if path.starts_with('/') { format!("file://{path}") } else { format!("file:///{path}") };
            match crate::calibration::calibrated_starts(&definition.description, &uri, &given) {
                Ok(starts) => starts,
                Err(e) => return fail(InstantiateError::Calibration(e)),
            }
        } else {
            Vec::new()
        };
        let mut inst = UnitInstance::<M>::new(definition, logger, interface);
        if let Some(dir) = resources {
            inst.set_resources(std::path::PathBuf::from(dir));
        }
        if let Err(e) = inst.set_calibration(calibrated) {
            inst.log(Category::Error, &format!("{function}: {}", InstantiateError::CalibratedStart(e)));
            return std::ptr::null_mut();
        }
        let n_z = definition.decls.n_event_indicators;
        let i3 = Box::new(Instance3 { inst, def3, vrs: Vec::new(), ints: Vec::new(), z: vec![0.0; n_z] });
        let p = Box::into_raw(i3) as fmi3Instance;
        live().get_or_insert_with(HashSet::new).insert(p as usize);
        p
    }));
    result.unwrap_or(std::ptr::null_mut())
}

/// fmi3InstantiateScheduledExecution: refused, with the reason logged.
/// # Safety
/// Arguments as in the FMI 3.0 standard.
pub unsafe fn instantiate_scheduled_execution<M: Model>(
    instance_name: fmi3String,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let _ = catch_unwind(AssertUnwindSafe(|| unsafe {
        let name = string_arg(instance_name, "instanceName").unwrap_or_default();
        let logger = Logger::new_fmi3(log_message, environment, &name, false);
        let e = InstantiateError::ScheduledExecution { model: M::info().name };
        logger.log(Category::Error, &format!("fmi3InstantiateScheduledExecution: {e}"));
    }));
    std::ptr::null_mut()
}

/// # Safety
/// `c` as returned by fmi3Instantiate*.
pub unsafe fn free_instance<M: Model>(c: fmi3Instance) {
    if c.is_null() {
        return;
    }
    let removed = live().as_mut().is_some_and(|s| s.remove(&(c as usize)));
    if !removed {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: it was live, so it is our leaked box; removed from LIVE first.
        drop(unsafe { Box::from_raw(c as *mut Instance3<M>) });
        let mine: Vec<usize> = {
            let mut guard = states();
            let Some(s) = guard.as_mut() else { return };
            let mine: Vec<usize> = s.iter().filter(|(_, &o)| o == c as usize).map(|(&p, _)| p).collect();
            for p in &mine {
                s.remove(p);
            }
            mine
        };
        for p in mine {
            // SAFETY: a live state of this library, removed from STATES first.
            drop(unsafe { Box::from_raw(p as *mut SimState<M>) });
        }
    }));
}

/// # Safety
/// Arguments as in the FMI 3.0 standard.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi3Instance,
    on: fmi3Boolean,
    n: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3SetDebugLogging", None, instance::ANY, |i3| {
            let cats = slice(categories, n, "categories")?;
            let names = cats.iter().map(|&p| string_arg(p, "category")).collect::<Result<Vec<_>, _>>()?;
            i3.inst.logger.set_debug(on, &names)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arguments as in the FMI 3.0 standard.
pub unsafe fn enter_initialization_mode<M: Model>(
    c: fmi3Instance,
    tolerance_defined: fmi3Boolean,
    tolerance: fmi3Float64,
    start: fmi3Float64,
    stop_defined: fmi3Boolean,
    stop: fmi3Float64,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3EnterInitializationMode", None, instance::INSTANTIATED, |i3| {
            i3.inst.setup_experiment(tolerance_defined.then_some(tolerance), start, stop_defined.then_some(stop))?;
            i3.inst.enter_initialization_mode();
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by fmi3Instantiate*.
pub unsafe fn exit_initialization_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3ExitInitializationMode", None, instance::INIT_MODE, |i3| {
            i3.inst.exit_initialization_mode()?;
            Ok(OK)
        })
    }
}

/// fmi3EnterEventMode: Model Exchange only (Co-Simulation has no event mode
/// here, `hasEventMode="false"`).
/// # Safety
/// `c` as returned by fmi3Instantiate*.
pub unsafe fn enter_event_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    let function = "fmi3EnterEventMode";
    unsafe {
        call::<M>(c, function, Some(Interface::ModelExchange), instance::CONTINUOUS_TIME_MODE, |i3| {
            i3.inst.enter_event_mode()?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by fmi3Instantiate*.
pub unsafe fn terminate<M: Model>(c: fmi3Instance) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3Terminate", None, instance::TERMINATE, |i3| {
            i3.inst.terminate();
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by fmi3Instantiate*.
pub unsafe fn reset<M: Model>(c: fmi3Instance) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3Reset", None, instance::ANY, |i3| {
            i3.inst.reset();
            Ok(OK)
        })
    }
}

impl<M: Model> Instance3<M> {
    /// The meaning of `vr`, or the error for a value reference this FMU lacks.
    fn var(&self, vr: u32, ty: &'static str) -> Result<Var3, CallError> {
        self.def3.var(vr).ok_or(CallError::NoVariable { ty, vr })
    }

    /// The name of the variable behind an FMI 3.0 value reference.
    fn name_of(&self, vr: u32) -> String {
        self.def3.description.variable_by_vr(vr).map(|v| v.name().to_string()).unwrap_or_default()
    }

    /// The FMI 2.0 Real value references of `vrs` (Float64s) into `self.vrs`,
    /// refusing any other type; `settable` also refuses `time` and the
    /// event indicators, which no set may write.
    fn float64_refs(&mut self, vrs: &[u32], settable: bool) -> Result<(), CallError> {
        self.vrs.clear();
        for &vr in vrs {
            match self.var(vr, "Float64")? {
                Var3::Float64(r) => self.vrs.push(r),
                Var3::Time | Var3::EventIndicator(_) if !settable => {}
                Var3::Time => {
                    return Err(CallError::NotSettable {
                        name: "time".into(),
                        vr,
                        why: "it is the independent variable",
                    })
                }
                Var3::EventIndicator(_) => {
                    let why = "it is an event indicator, computed by the FMU";
                    return Err(CallError::NotSettable { name: self.name_of(vr), vr, why });
                }
                other => return Err(CallError::WrongType { ty: "Float64", vr, is: other.type_name() }),
            }
        }
        Ok(())
    }

    fn get_float64(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), CallError> {
        self.float64_refs(vrs, false)?;
        self.inst.refresh_reals(&self.vrs)?;
        let mut indicators_fresh = false;
        for (&vr, o) in vrs.iter().zip(out.iter_mut()) {
            *o = match self.def3.vars[vr as usize] {
                Var3::Time => self.inst.sim.t,
                Var3::Float64(r) => self.inst.sim.values.reals[r as usize],
                Var3::EventIndicator(k) => {
                    if !indicators_fresh {
                        let sim = &self.inst.sim;
                        self.z.iter_mut().for_each(|z| *z = 0.0);
                        sim.model.event_indicators(sim.t, &sim.x, &sim.values, &mut self.z);
                        indicators_fresh = true;
                    }
                    self.z[k]
                }
                _ => unreachable!("checked by float64_refs"),
            };
        }
        Ok(())
    }

    /// The FMI 2.0 Integer value references of `vrs`, which must all be of
    /// the kind `want` picks (Int32 or Enumeration).
    fn integer_refs(&mut self, vrs: &[u32], ty: &'static str, enumeration: bool) -> Result<(), CallError> {
        self.vrs.clear();
        for &vr in vrs {
            match (self.var(vr, ty)?, enumeration) {
                (Var3::Int32(r), false) | (Var3::Enumeration(r), true) => self.vrs.push(r),
                (other, _) => return Err(CallError::WrongType { ty, vr, is: other.type_name() }),
            }
        }
        Ok(())
    }

    fn other_refs(&mut self, vrs: &[u32], ty: &'static str, want: fn(Var3) -> Option<u32>) -> Result<(), CallError> {
        self.vrs.clear();
        for &vr in vrs {
            let v = self.var(vr, ty)?;
            match want(v) {
                Some(r) => self.vrs.push(r),
                None => return Err(CallError::WrongType { ty, vr, is: v.type_name() }),
            }
        }
        Ok(())
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn get_float64<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    out: *mut fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetFloat64", None, instance::GET, |i3| {
            check_counts(n, n_values)?;
            let vrs = slice(vr, n, "valueReferences")?;
            let out = slice_mut(out, n, "values")?;
            i3.get_float64(vrs, out)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn set_float64<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    vals: *const fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3SetFloat64", None, instance::SET, |i3| {
            check_counts(n, n_values)?;
            let vals = slice(vals, n, "values")?;
            i3.float64_refs(slice(vr, n, "valueReferences")?, true)?;
            let Instance3 { inst, vrs, .. } = i3;
            inst.set_reals(vrs, vals)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn get_int32<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    out: *mut fmi3Int32,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetInt32", None, instance::GET, |i3| {
            check_counts(n, n_values)?;
            let out = slice_mut(out, n, "values")?;
            i3.integer_refs(slice(vr, n, "valueReferences")?, "Int32", false)?;
            i3.inst.refresh()?;
            for (&r, o) in i3.vrs.iter().zip(out.iter_mut()) {
                *o = i3.inst.sim.values.ints[r as usize];
            }
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn set_int32<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    vals: *const fmi3Int32,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3SetInt32", None, instance::SET, |i3| {
            check_counts(n, n_values)?;
            let vals = slice(vals, n, "values")?;
            i3.integer_refs(slice(vr, n, "valueReferences")?, "Int32", false)?;
            let Instance3 { inst, vrs, .. } = i3;
            inst.set_integers(vrs, vals)?;
            Ok(OK)
        })
    }
}

/// fmi3GetInt64: the units' Enumerations (items 1..n).
/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn get_int64<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    out: *mut fmi3Int64,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetInt64", None, instance::GET, |i3| {
            check_counts(n, n_values)?;
            let out = slice_mut(out, n, "values")?;
            i3.integer_refs(slice(vr, n, "valueReferences")?, "Int64 (Enumeration)", true)?;
            i3.inst.refresh()?;
            for (&r, o) in i3.vrs.iter().zip(out.iter_mut()) {
                *o = i64::from(i3.inst.sim.values.ints[r as usize]);
            }
            Ok(OK)
        })
    }
}

/// fmi3SetInt64: the units' Enumerations, checked against their items.
/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn set_int64<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    vals: *const fmi3Int64,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3SetInt64", None, instance::SET, |i3| {
            check_counts(n, n_values)?;
            let vrs3 = slice(vr, n, "valueReferences")?;
            let vals = slice(vals, n, "values")?;
            i3.integer_refs(vrs3, "Int64 (Enumeration)", true)?;
            i3.ints.clear();
            for (&vr, &v) in vrs3.iter().zip(vals) {
                // Items are 1..n; a value beyond i32 is no item either (the
                // instance's check names the items for the others).
                let v = i32::try_from(v).map_err(|_| CallError::NotAnItem { name: i3.name_of(vr), value: v })?;
                i3.ints.push(v);
            }
            let Instance3 { inst, vrs, ints, .. } = i3;
            inst.set_integers(vrs, ints)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn get_boolean<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    out: *mut fmi3Boolean,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetBoolean", None, instance::GET, |i3| {
            check_counts(n, n_values)?;
            let out = slice_mut(out, n, "values")?;
            i3.other_refs(slice(vr, n, "valueReferences")?, "Boolean", |v| match v {
                Var3::Boolean(r) => Some(r),
                _ => None,
            })?;
            i3.inst.refresh()?;
            for (&r, o) in i3.vrs.iter().zip(out.iter_mut()) {
                *o = i3.inst.sim.values.bools[r as usize];
            }
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn set_boolean<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    vals: *const fmi3Boolean,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3SetBoolean", None, instance::SET, |i3| {
            check_counts(n, n_values)?;
            // Read as bytes: a C caller may pass any non-zero byte for true,
            // which is no valid Rust bool.
            let vals = slice(vals as *const u8, n, "values")?;
            i3.other_refs(slice(vr, n, "valueReferences")?, "Boolean", |v| match v {
                Var3::Boolean(r) => Some(r),
                _ => None,
            })?;
            let Instance3 { inst, vrs, .. } = i3;
            inst.set_booleans(vrs, vals.iter().map(|&b| b != 0))?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard. The returned strings stay valid until
/// the next call on this instance.
pub unsafe fn get_string<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    out: *mut fmi3String,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetString", None, instance::GET, |i3| {
            check_counts(n, n_values)?;
            let out = slice_mut(out, n, "values")?;
            i3.other_refs(slice(vr, n, "valueReferences")?, "String", |v| match v {
                Var3::String(r) => Some(r),
                _ => None,
            })?;
            i3.inst.refresh()?;
            let inst = &mut i3.inst;
            inst.string_buffer.clear();
            for &r in &i3.vrs {
                let s = CString::new(inst.sim.values.strings[r as usize].replace('\0', " ")).unwrap_or_default();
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
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn set_string<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    vals: *const fmi3String,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3SetString", None, instance::SET, |i3| {
            check_counts(n, n_values)?;
            let vals =
                slice(vals, n, "values")?.iter().map(|&p| string_arg(p, "value")).collect::<Result<Vec<_>, _>>()?;
            i3.other_refs(slice(vr, n, "valueReferences")?, "String", |v| match v {
                Var3::String(r) => Some(r),
                _ => None,
            })?;
            let Instance3 { inst, vrs, .. } = i3;
            inst.set_strings(vrs, &vals)?;
            Ok(OK)
        })
    }
}

/// A get or set of a type the units do not have (Float32, Int8, UInt8,
/// Int16, UInt16, UInt32, UInt64, Binary, Clock): fmi3OK for no value
/// references, otherwise fmi3Error naming the first.
/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn absent_type<M: Model>(
    c: fmi3Instance,
    function: &'static str,
    ty: &'static str,
    allowed: Allowed,
    vr: *const fmi3ValueReference,
    n: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, function, None, allowed, |_| {
            let vrs = slice(vr, n, "valueReferences")?;
            match vrs.first() {
                Some(&vr) => Err(CallError::NoVariable { ty, vr }),
                None => Ok(OK),
            }
        })
    }
}

/// # Safety
/// `c` as returned by fmi3Instantiate*.
pub unsafe fn unsupported<M: Model>(c: fmi3Instance, function: &'static str, why: &'static str) -> fmi3Status {
    unsafe { call::<M>(c, function, None, instance::ANY, |_| Err(CallError::Unsupported { why })) }
}

// --- FMU states ---------------------------------------------------------------------

/// # Safety
/// `c` as returned by fmi3Instantiate*; `state` a valid pointer.
pub unsafe fn get_fmu_state<M: Model>(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetFMUState", None, instance::ANY, |i3| {
            if state.is_null() {
                return Err(CallError::Null { what: "FMUState" });
            }
            if (*state).is_null() {
                let p = Box::into_raw(Box::new(i3.inst.sim.clone())) as fmi3FMUState;
                state_insert(p as usize, i3 as *const Instance3<M> as usize);
                *state = p;
            } else {
                // Reuse the importer's earlier state: no allocation in a loop of saves.
                live_state::<M>(*state)?.clone_from(&i3.inst.sim);
            }
            Ok(OK)
        })
    }
}

/// # Safety
/// `state` as returned by fmi3GetFMUState.
pub unsafe fn set_fmu_state<M: Model>(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3SetFMUState", None, instance::ANY, |i3| {
            i3.inst.restore(live_state::<M>(state)?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `state` as returned by fmi3GetFMUState.
pub unsafe fn free_fmu_state<M: Model>(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3FreeFMUState", None, instance::ANY, |_| {
            if state.is_null() || (*state).is_null() {
                return Ok(OK);
            }
            live_state::<M>(*state)?;
            let removed = states().as_mut().is_some_and(|s| s.remove(&(*state as usize)).is_some());
            if !removed {
                return Err(CallError::StateFreed);
            }
            drop(Box::from_raw(*state as *mut SimState<M>));
            *state = std::ptr::null_mut();
            Ok(OK)
        })
    }
}

/// # Safety
/// `state` as returned by fmi3GetFMUState.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi3Instance,
    state: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3SerializedFMUStateSize", None, instance::ANY, |i3| {
            if size.is_null() {
                return Err(CallError::Null { what: "size" });
            }
            let sim = live_state::<M>(state)?;
            *size = instance::serial::serialize(&i3.inst, sim).len();
            Ok(OK)
        })
    }
}

/// # Safety
/// `state` as returned by fmi3GetFMUState; `bytes` of `size` bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi3Instance,
    state: fmi3FMUState,
    bytes: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3SerializeFMUState", None, instance::ANY, |i3| {
            let sim = live_state::<M>(state)?;
            let data = instance::serial::serialize(&i3.inst, sim);
            if data.len() > size {
                return Err(CallError::BufferTooSmall { size, needed: data.len() });
            }
            slice_mut(bytes, data.len(), "serializedState")?.copy_from_slice(&data);
            Ok(OK)
        })
    }
}

/// # Safety
/// `bytes` of `size` bytes; `state` a valid pointer.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi3Instance,
    bytes: *const fmi3Byte,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3DeserializeFMUState", None, instance::ANY, |i3| {
            if state.is_null() {
                return Err(CallError::Null { what: "FMUState" });
            }
            let data = slice(bytes, size, "serializedState")?;
            let sim = instance::serial::deserialize(&i3.inst, data)?;
            if (*state).is_null() {
                let p = Box::into_raw(Box::new(sim)) as fmi3FMUState;
                state_insert(p as usize, i3 as *const Instance3<M> as usize);
                *state = p;
            } else {
                *live_state::<M>(*state)? = sim;
            }
            Ok(OK)
        })
    }
}

// --- Co-Simulation ------------------------------------------------------------------

/// fmi3DoStep: integrates to the end of the step, handling the unit's
/// events inside (no event mode), so there is never an event to hand back,
/// no early return, and no termination request.
/// # Safety
/// Output pointers valid, as in the FMI 3.0 standard.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    c: fmi3Instance,
    t: fmi3Float64,
    h: fmi3Float64,
    _no_set_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3DoStep", Some(Interface::CoSimulation), instance::STEPPING, |i3| {
            for (p, what) in [
                (event_handling_needed, "eventHandlingNeeded"),
                (terminate_simulation, "terminateSimulation"),
                (early_return, "earlyReturn"),
            ] {
                if p.is_null() {
                    return Err(CallError::Null { what });
                }
            }
            if last_successful_time.is_null() {
                return Err(CallError::Null { what: "lastSuccessfulTime" });
            }
            let result = i3.inst.do_step(t, h);
            put(event_handling_needed, false, "eventHandlingNeeded")?;
            put(terminate_simulation, false, "terminateSimulation")?;
            put(early_return, false, "earlyReturn")?;
            put(last_successful_time, i3.inst.sim.t, "lastSuccessfulTime")?;
            result?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn get_output_derivatives<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n: usize,
    orders: *const fmi3Int32,
    out: *mut fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetOutputDerivatives", Some(Interface::CoSimulation), instance::STEPPING, |i3| {
            check_counts(n, n_values)?;
            let orders = slice(orders, n, "orders")?;
            let out = slice_mut(out, n, "values")?;
            i3.float64_refs(slice(vr, n, "valueReferences")?, true)?;
            let Instance3 { inst, vrs, .. } = i3;
            inst.get_output_derivatives(vrs, orders, out)?;
            Ok(OK)
        })
    }
}

// --- Model Exchange -----------------------------------------------------------------

const ME: Option<Interface> = Some(Interface::ModelExchange);

/// # Safety
/// `c` as returned by fmi3Instantiate*.
pub unsafe fn set_time<M: Model>(c: fmi3Instance, t: fmi3Float64) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3SetTime", ME, instance::EVENT_OR_CONTINUOUS, |i3| {
            i3.inst.set_time(t)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn set_continuous_states<M: Model>(c: fmi3Instance, x: *const fmi3Float64, nx: usize) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3SetContinuousStates", ME, instance::CONTINUOUS_TIME_MODE, |i3| {
            i3.inst.set_continuous_states(slice(x, nx, "continuousStates")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn get_continuous_states<M: Model>(c: fmi3Instance, x: *mut fmi3Float64, nx: usize) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetContinuousStates", ME, instance::ME_GET, |i3| {
            i3.inst.get_continuous_states(slice_mut(x, nx, "continuousStates")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn get_derivatives<M: Model>(c: fmi3Instance, dx: *mut fmi3Float64, nx: usize) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetContinuousStateDerivatives", ME, instance::ME_GET, |i3| {
            i3.inst.get_derivatives(slice_mut(dx, nx, "derivatives")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn get_event_indicators<M: Model>(c: fmi3Instance, z: *mut fmi3Float64, nz: usize) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetEventIndicators", ME, instance::ME_GET, |i3| {
            i3.inst.get_event_indicators(slice_mut(z, nz, "eventIndicators")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Arrays as in the FMI 3.0 standard.
pub unsafe fn get_nominals<M: Model>(c: fmi3Instance, x: *mut fmi3Float64, nx: usize) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetNominalsOfContinuousStates", ME, instance::ME_NOMINALS, |i3| {
            i3.inst.get_nominals(slice_mut(x, nx, "nominals")?)?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `n` a valid pointer.
pub unsafe fn get_number_of_continuous_states<M: Model>(c: fmi3Instance, n: *mut usize) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetNumberOfContinuousStates", None, instance::ANY, |i3| {
            put(n, i3.inst.definition.decls.n_states(), "nContinuousStates")?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `n` a valid pointer.
pub unsafe fn get_number_of_event_indicators<M: Model>(c: fmi3Instance, n: *mut usize) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3GetNumberOfEventIndicators", None, instance::ANY, |i3| {
            put(n, i3.inst.definition.decls.n_event_indicators, "nEventIndicators")?;
            Ok(OK)
        })
    }
}

/// fmi3UpdateDiscreteStates: the unit's events (`new_discrete_states`).
/// # Safety
/// Output pointers valid, as in the FMI 3.0 standard.
pub unsafe fn update_discrete_states<M: Model>(
    c: fmi3Instance,
    discrete_states_need_update: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    nominals_changed: *mut fmi3Boolean,
    values_changed: *mut fmi3Boolean,
    next_event_time_defined: *mut fmi3Boolean,
    next_event_time: *mut fmi3Float64,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3UpdateDiscreteStates", ME, instance::EVENT_MODE, |i3| {
            for (p, what) in [
                (discrete_states_need_update, "discreteStatesNeedUpdate"),
                (terminate_simulation, "terminateSimulation"),
                (nominals_changed, "nominalsOfContinuousStatesChanged"),
                (values_changed, "valuesOfContinuousStatesChanged"),
                (next_event_time_defined, "nextEventTimeDefined"),
            ] {
                if p.is_null() {
                    return Err(CallError::Null { what });
                }
            }
            if next_event_time.is_null() {
                return Err(CallError::Null { what: "nextEventTime" });
            }
            let info = i3.inst.new_discrete_states()?;
            put(discrete_states_need_update, info.new_discrete_states_needed, "discreteStatesNeedUpdate")?;
            put(terminate_simulation, info.terminate_simulation, "terminateSimulation")?;
            put(nominals_changed, info.nominals_changed, "nominalsOfContinuousStatesChanged")?;
            put(values_changed, info.values_changed, "valuesOfContinuousStatesChanged")?;
            put(next_event_time_defined, info.next_event_time.is_some(), "nextEventTimeDefined")?;
            put(next_event_time, info.next_event_time.unwrap_or(0.0), "nextEventTime")?;
            Ok(OK)
        })
    }
}

/// # Safety
/// `c` as returned by fmi3Instantiate*.
pub unsafe fn enter_continuous_time_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3EnterContinuousTimeMode", ME, instance::EVENT_MODE, |i3| {
            i3.inst.enter_continuous_time_mode()?;
            Ok(OK)
        })
    }
}

/// # Safety
/// Output pointers valid, as in the FMI 3.0 standard.
pub unsafe fn completed_integrator_step<M: Model>(
    c: fmi3Instance,
    _no_set_prior: fmi3Boolean,
    enter_event_mode: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
) -> fmi3Status {
    unsafe {
        call::<M>(c, "fmi3CompletedIntegratorStep", ME, instance::CONTINUOUS_TIME_MODE, |i3| {
            if enter_event_mode.is_null() {
                return Err(CallError::Null { what: "enterEventMode" });
            }
            if terminate_simulation.is_null() {
                return Err(CallError::Null { what: "terminateSimulation" });
            }
            let event = i3.inst.completed_integrator_step()?;
            put(enter_event_mode, event, "enterEventMode")?;
            put(terminate_simulation, false, "terminateSimulation")?;
            Ok(OK)
        })
    }
}
