//! One FMU instance: the FMI 2.0 Co-Simulation and Model Exchange state
//! machines, the variable values, and the integration of the unit's ODE
//! inside `fmi2DoStep`.
//!
//! Both interfaces share the values, the outputs, the events (the unit's
//! `on_event`, its time events), the FMU state and its serialization. Co-
//! Simulation integrates inside `do_step`; Model Exchange hands the right-hand
//! side to the master's integrator (`get_derivatives`, `get_event_indicators`)
//! and runs `on_event` in `new_discrete_states` when an indicator changed
//! sign since the last event (the crossing rule of `solver`: from `< 0` to
//! `>= 0` or from `> 0` to `<= 0`) or a time event is due: the event
//! semantics `do_step` has, so that the two agree to the integrators'
//! tolerances.

use crate::declare::{Decl, Declarations, Kind, Real};
use crate::describe::{self, FrameworkVars};
use crate::logger::{Category, Logger};
use crate::model::ModelError;
use crate::model::{ExactStep, InputLines, Model, SpacedUnit};
use crate::solver::linear::{LinearStep, LinearSystem, NotLinear, Probe};
use crate::solver::{Advance, Integrator, OdeSystem, SolverError, Tolerances};
use crate::values::Values;
use model_description::{BaseType, Causality, Initial};
use std::ffi::CString;
use std::path::PathBuf;
use std::sync::atomic::{AtomicPtr, Ordering};
use std::sync::{Arc, Mutex};

/// Which FMI interface an instance was made for (`fmi2Instantiate`'s fmuType).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

impl Interface {
    fn name(self) -> &'static str {
        match self {
            Interface::CoSimulation => "Co-Simulation",
            Interface::ModelExchange => "Model Exchange",
        }
    }
}

/// The phases of the Co-Simulation state machine (FMI 2.0, section 4.2.4)
/// and of the Model Exchange one (section 3.2.3), which shares the others.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
    Fatal,
    /// Model Exchange: discrete updates (`new_discrete_states`).
    EventMode,
    /// Model Exchange: the master integrates (`set_time`, `set_continuous_states`).
    ContinuousTimeMode,
}

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Phase::Instantiated => "instantiated",
            Phase::InitializationMode => "initialization mode",
            Phase::StepComplete => "step complete",
            Phase::StepFailed => "step failed",
            Phase::Terminated => "terminated",
            Phase::Error => "error",
            Phase::Fatal => "fatal",
            Phase::EventMode => "event mode",
            Phase::ContinuousTimeMode => "continuous-time mode",
        }
    }
}

/// Phases in which an FMI function may be called: the list, in the order
/// messages name them, and the same set as a bit mask (bit `phase as u16`),
/// which the check every FMI call makes tests in one instruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Allowed {
    phases: &'static [Phase],
    mask: u16,
}

impl Allowed {
    pub const fn new(phases: &'static [Phase]) -> Self {
        let mut mask = 0u16;
        let mut k = 0;
        while k < phases.len() {
            assert!(
                !matches!(phases[k], Phase::Fatal),
                "no FMI function but fmi2FreeInstance is allowed after a fatal error"
            );
            mask |= 1 << phases[k] as u16;
            k += 1;
        }
        Allowed { phases, mask }
    }

    /// The phases, in the order messages name them.
    pub fn phases(&self) -> &'static [Phase] {
        self.phases
    }

    #[inline(always)]
    pub fn contains(&self, phase: Phase) -> bool {
        self.mask & (1 << phase as u16) != 0
    }
}

/// The phases' names, joined by commas.
impl std::fmt::Display for Allowed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (k, p) in self.phases.iter().enumerate() {
            if k > 0 {
                f.write_str(", ")?;
            }
            f.write_str(p.name())?;
        }
        Ok(())
    }
}

// A Co-Simulation instance is never in EventMode or ContinuousTimeMode and a
// Model Exchange one never in StepComplete or StepFailed, so one list serves
// both interfaces.
pub const ANY: Allowed = Allowed::new(&[
    Phase::Instantiated,
    Phase::InitializationMode,
    Phase::StepComplete,
    Phase::StepFailed,
    Phase::Terminated,
    Phase::Error,
    Phase::EventMode,
    Phase::ContinuousTimeMode,
]);
pub const GET: Allowed = Allowed::new(&[
    Phase::InitializationMode,
    Phase::StepComplete,
    Phase::StepFailed,
    Phase::Terminated,
    Phase::Error,
    Phase::EventMode,
    Phase::ContinuousTimeMode,
]);
pub const SET: Allowed = Allowed::new(&[
    Phase::Instantiated,
    Phase::InitializationMode,
    Phase::StepComplete,
    Phase::EventMode,
    Phase::ContinuousTimeMode,
]);
pub const INSTANTIATED: Allowed = Allowed::new(&[Phase::Instantiated]);
pub const INIT_MODE: Allowed = Allowed::new(&[Phase::InitializationMode]);
pub const STEPPING: Allowed = Allowed::new(&[Phase::StepComplete]);
pub const RUNNING: Allowed = Allowed::new(&[Phase::InitializationMode, Phase::StepComplete]);
pub const TERMINATE: Allowed =
    Allowed::new(&[Phase::StepComplete, Phase::StepFailed, Phase::Error, Phase::EventMode, Phase::ContinuousTimeMode]);
/// Model Exchange (FMI 2.0, table of section 3.2.3).
pub const EVENT_MODE: Allowed = Allowed::new(&[Phase::EventMode]);
pub const CONTINUOUS_TIME_MODE: Allowed = Allowed::new(&[Phase::ContinuousTimeMode]);
pub const EVENT_OR_CONTINUOUS: Allowed = Allowed::new(&[Phase::EventMode, Phase::ContinuousTimeMode]);
/// fmi2GetDerivatives, fmi2GetEventIndicators, fmi2GetContinuousStates.
pub const ME_GET: Allowed = Allowed::new(&[
    Phase::InitializationMode,
    Phase::EventMode,
    Phase::ContinuousTimeMode,
    Phase::Terminated,
    Phase::Error,
]);
/// fmi2GetNominalsOfContinuousStates.
pub const ME_NOMINALS: Allowed =
    Allowed::new(&[Phase::Instantiated, Phase::EventMode, Phase::ContinuousTimeMode, Phase::Terminated, Phase::Error]);

/// Why an instance refused a call: the variable, the value and the bound, the
/// phase, or the unit's own reason ([`ModelError`]) or the integrator's
/// ([`SolverError`]) as the source. The FMI functions log its message with the
/// function's name and return `fmi2Error`.
#[derive(Debug, thiserror::Error)]
pub enum InstanceError {
    #[error("{function} is not allowed in the {} state (allowed in: {allowed})", .phase.name())]
    NotAllowed { function: &'static str, phase: Phase, allowed: Allowed },
    #[error("there is no {ty:?} variable with value reference {vr}")]
    NoVariable { ty: BaseType, vr: u32 },
    #[error("parameter '{name}' is fixed: it can only be set before fmi2ExitInitializationMode")]
    FixedParameter { name: String },
    #[error("'{name}' is a{} {causality:?} variable and cannot be set", article(*.causality))]
    NotSettable { name: String, causality: Causality },
    #[error("'{name}' = {value} is not a finite number")]
    NotFinite { name: String, value: f64 },
    #[error("'{name}' = {value}{} must be greater than 0", SpacedUnit(.unit))]
    NotPositive { name: String, value: f64, unit: String },
    #[error("'{name}' = {value}{u} is below its minimum {min}{u}", u = SpacedUnit(.unit))]
    BelowMinimum { name: String, value: f64, min: f64, unit: String },
    #[error("'{name}' = {value}{u} must be below {bound}{u}", u = SpacedUnit(.unit))]
    NotBelow { name: String, value: f64, bound: f64, unit: String },
    #[error("'{name}' = {value}{u} is above its maximum {max}{u}", u = SpacedUnit(.unit))]
    AboveMaximum { name: String, value: f64, max: f64, unit: String },
    #[error("'{name}' = {value} is outside its range {}..{}", OrNothing(*.min), OrNothing(*.max))]
    IntegerOutOfRange { name: String, value: i32, min: Option<i32>, max: Option<i32> },
    #[error("'{name}' = {value} is not an item of {type_name} (1..{}: {})", .items.len(), .items.join(", "))]
    NotAnItem { name: String, value: i32, type_name: String, items: Vec<String> },
    #[error("startTime = {start} is not finite")]
    StartTimeNotFinite { start: f64 },
    #[error("stopTime = {stop} s is before startTime = {start} s")]
    StopBeforeStart { start: f64, stop: f64 },
    #[error("tolerance = {tolerance} must be in (0, 1)")]
    ToleranceOutOfRange { tolerance: f64 },
    #[error("communicationStepSize = {h} s must be positive and finite")]
    StepSize { h: f64 },
    #[error("currentCommunicationPoint = {t_cp} s does not match the instance's time {t} s")]
    CommunicationPoint { t_cp: f64, t: f64 },
    /// The unit refused its parameters or an event.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The integrator failed.
    #[error(transparent)]
    Solver(#[from] SolverError),
    /// The integrator found that a state declared a quadrature is not one.
    #[error("{name}: {source}")]
    NotAQuadrature { name: String, source: SolverError },
    #[error("a state became NaN or infinite at t = {t} s")]
    StateNotFinite { t: f64 },
    #[error("more than {MAX_EVENTS_PER_STEP} events in one step at t = {t} s: the unit chatters")]
    Chattering { t: f64 },
    #[error("'{name}' is not a Real input: input derivatives are for inputs only")]
    NotAnInput { name: String },
    #[error("'{name}': derivative order {order} given; this FMU interpolates inputs to first order only")]
    InputDerivativeOrder { name: String, order: i32 },
    #[error("'{name}': derivative {value} is not finite")]
    InputDerivativeNotFinite { name: String, value: f64 },
    #[error("'{name}' is not an output")]
    NotAnOutput { name: String },
    #[error("'{name}': derivative order {order} asked; this FMU gives orders 1..{max}")]
    OutputDerivativeOrder { name: String, order: i32, max: i32 },
    #[error("the derivative of '{name}' is not available")]
    OutputDerivativeUnavailable { name: String },
    #[error("{function} is a {} function; this instance was instantiated for {}", .needs.name(), .has.name())]
    WrongInterface { function: &'static str, needs: Interface, has: Interface },
    #[error("these parameters cannot run as Model Exchange: {why}")]
    NotForModelExchange { why: String },
    #[error("{what}: {given} values given; this FMU has {expected}")]
    WrongLength { what: &'static str, given: usize, expected: usize },
    #[error("time = {t} s is not finite")]
    TimeNotFinite { t: f64 },
    #[error("time = {t} s is before the last event at {t_event} s: time goes back only within a step")]
    TimeBeforeEvent { t: f64, t_event: f64 },
    #[error("the FMU state was saved by a {} instance; this instance is {}", .state.name(), .instance.name())]
    StateOfOtherInterface { state: Interface, instance: Interface },
}

/// The article before a causality's name in a message.
fn article(c: Causality) -> &'static str {
    if matches!(c, Causality::Output | Causality::Input | Causality::Independent) {
        "n"
    } else {
        ""
    }
}

/// A bound of a range in a message, or nothing for none.
struct OrNothing(Option<i32>);

impl std::fmt::Display for OrNothing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Some(v) => write!(f, "{v}"),
            None => Ok(()),
        }
    }
}

/// What every instance of one FMU shares, read-only: built once per process.
pub struct Definition<M: Model> {
    pub prototype: M,
    pub decls: Declarations,
    pub framework: FrameworkVars,
    pub description: model_description::ModelDescription,
    pub xml: CString,
    pub documentation: CString,
    /// Per base type, value reference -> position in `decls.variables`.
    pub by_vr: [Vec<usize>; 4],
    /// The Real inputs, in declaration order.
    pub real_inputs: Vec<Real>,
    /// Real value reference -> position in `real_inputs`.
    pub input_slot: Vec<Option<usize>>,
    /// Real value reference -> whether it is a state's derivative `der(x)`.
    pub is_derivative: Vec<bool>,
    /// Real value reference -> the values fmi2SetReal accepts without a
    /// closer look (`RealRange`).
    pub real_ranges: Vec<RealRange>,
    /// The value references of each state and of its derivative, in state order.
    pub state_vrs: Vec<(usize, usize)>,
}

/// When a Real may be set, and the values it takes: what `set_reals` checks
/// on every call, kept per value reference so that a plainly acceptable
/// value costs a few comparisons. A value outside it goes through the
/// declaration's checks, which say what is wrong.
#[derive(Debug, Clone, Copy)]
pub struct RealRange {
    /// `settable` before and after fmi2ExitInitializationMode.
    settable_before_init: bool,
    settable_after_init: bool,
    lo: f64,
    /// `lo` itself is excluded (a positive variable: lo = 0).
    lo_open: bool,
    hi: f64,
    hi_open: bool,
}

impl RealRange {
    const NONE: RealRange = RealRange {
        settable_before_init: false,
        settable_after_init: false,
        lo: f64::NEG_INFINITY,
        lo_open: false,
        hi: f64::INFINITY,
        hi_open: false,
    };

    fn of(d: &Decl) -> RealRange {
        let Kind::Real { min, max, positive, below_max, .. } = &d.kind else { return RealRange::NONE };
        let mut lo = min.unwrap_or(f64::NEG_INFINITY);
        let mut lo_open = false;
        if *positive && lo <= 0.0 {
            (lo, lo_open) = (0.0, true);
        }
        RealRange {
            settable_before_init: settable(d, true),
            settable_after_init: settable(d, false),
            lo,
            lo_open,
            hi: max.unwrap_or(f64::INFINITY),
            hi_open: *below_max,
        }
    }

    /// Whether `value` may be set now with no further check.
    #[inline]
    fn admits(&self, value: f64, before_init: bool) -> bool {
        let settable = if before_init { self.settable_before_init } else { self.settable_after_init };
        settable
            && value.is_finite()
            && (value > self.lo || !self.lo_open && value == self.lo)
            && (value < self.hi || !self.hi_open && value == self.hi)
    }
}

/// Whether a variable may be set: inputs always, parameters and locals with
/// an exact or approximate start value before fmi2ExitInitializationMode.
fn settable(d: &Decl, before_init: bool) -> bool {
    match d.causality {
        Causality::Input => true,
        Causality::Parameter => before_init,
        Causality::Local => before_init && matches!(d.initial, Some(Initial::Exact) | Some(Initial::Approx)),
        _ => false,
    }
}

/// The per-FMU holder, a `static` in the unit's library (see `export_fmu!`).
/// Built on first use; [`DefinitionCell::release`] frees it when the library is
/// unloaded (a `OnceLock` would keep it for ever: 36 KB lost per
/// `dlopen`/`dlclose` of a unit, which masters such as fmpy do per run).
pub struct DefinitionCell<M: Model> {
    ptr: AtomicPtr<Definition<M>>,
    init: Mutex<()>,
}

impl<M: Model> Default for DefinitionCell<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M: Model> DefinitionCell<M> {
    pub const fn new() -> Self {
        DefinitionCell { ptr: AtomicPtr::new(std::ptr::null_mut()), init: Mutex::new(()) }
    }

    pub fn get(&'static self) -> &'static Definition<M> {
        let p = self.ptr.load(Ordering::Acquire);
        if !p.is_null() {
            // SAFETY: a leaked Box, freed only by `release` at unload.
            return unsafe { &*p };
        }
        let _guard = self.init.lock().unwrap_or_else(|e| e.into_inner());
        let p = self.ptr.load(Ordering::Acquire);
        if !p.is_null() {
            // SAFETY: as above.
            return unsafe { &*p };
        }
        let p = Box::into_raw(Box::new(Self::build()));
        self.ptr.store(p, Ordering::Release);
        // SAFETY: just leaked.
        unsafe { &*p }
    }

    /// Frees what `get` built.
    /// # Safety
    /// Only when nothing uses it any more: from the library's destructor
    /// (`dlclose`, process exit), after which no function of it is called.
    pub unsafe fn release(&'static self) {
        let _guard = self.init.lock().unwrap_or_else(|e| e.into_inner());
        let p = self.ptr.swap(std::ptr::null_mut(), Ordering::AcqRel);
        if !p.is_null() {
            // SAFETY: a Box leaked by `get`, no longer reachable.
            drop(unsafe { Box::from_raw(p) });
        }
    }

    fn build() -> Definition<M> {
        let (prototype, decls, framework) = describe::declarations::<M>();
        let description = describe::model_description::<M>();
        let xml = model_description::to_xml(&description).expect("a generated description always serializes");
        let mut by_vr: [Vec<usize>; 4] = Default::default();
        for (i, d) in decls.variables.iter().enumerate() {
            let t = base_type(d) as usize;
            let vr = d.value_reference as usize;
            if by_vr[t].len() <= vr {
                by_vr[t].resize(vr + 1, usize::MAX);
            }
            by_vr[t][vr] = i;
        }
        // Value references are dense per base type (`Declarations` counts
        // them out), which `get_reals` relies on: a Real's is known when it
        // indexes the values.
        assert!(
            by_vr[0].len() == decls.counts[0] as usize && by_vr[0].iter().all(|&i| i != usize::MAX),
            "Real value references are 0 .. the number of Reals"
        );
        let real_inputs: Vec<Real> = decls
            .variables
            .iter()
            .filter(|d| d.causality == Causality::Input && matches!(d.kind, Kind::Real { .. }))
            .map(|d| Real(d.value_reference))
            .collect();
        let mut input_slot = vec![None; by_vr[0].len()];
        for (slot, r) in real_inputs.iter().enumerate() {
            input_slot[r.0 as usize] = Some(slot);
        }
        let vr_at = |pos: usize| decls.variables[pos].value_reference as usize;
        let state_vrs: Vec<(usize, usize)> = decls.states.iter().map(|&(var, der)| (vr_at(var), vr_at(der))).collect();
        let mut is_derivative = vec![false; by_vr[0].len()];
        for &(_, der_vr) in &state_vrs {
            is_derivative[der_vr] = true;
        }
        let mut real_ranges = vec![RealRange::NONE; by_vr[0].len()];
        for d in decls.variables.iter().filter(|d| matches!(d.kind, Kind::Real { .. })) {
            real_ranges[d.value_reference as usize] = RealRange::of(d);
        }
        Definition {
            prototype,
            documentation: CString::new(M::info().documentation).unwrap_or_default(),
            decls,
            framework,
            xml: CString::new(xml).expect("no NUL in XML"),
            description,
            by_vr,
            real_inputs,
            input_slot,
            is_derivative,
            real_ranges,
            state_vrs,
        }
    }
}

/// The FMI base type of a declaration (an enumeration is an Integer).
pub(crate) fn base_type(d: &Decl) -> BaseType {
    match d.kind {
        Kind::Real { .. } => BaseType::Real,
        Kind::Integer { .. } | Kind::Enumeration { .. } => BaseType::Integer,
        Kind::Boolean { .. } => BaseType::Boolean,
        Kind::String { .. } => BaseType::String,
    }
}

/// Real inputs as functions of time within a step: the value set at `t_set`,
/// extrapolated with the slope given by fmi2SetRealInputDerivatives (zero
/// unless given; a new fmi2SetReal of the input resets it).
#[derive(Debug, PartialEq)]
pub struct Inputs {
    pub value: Vec<f64>,
    pub slope: Vec<f64>,
    pub t_set: Vec<f64>,
}

crate::clone_reusing!(Inputs { value, slope, t_set });

impl Inputs {
    /// The three vectors as slices, for loops that write them.
    #[inline(always)]
    fn slices(&mut self) -> (&mut [f64], &mut [f64], &mut [f64]) {
        (&mut self.value[..], &mut self.slope[..], &mut self.t_set[..])
    }
}

/// Everything that evolves: what an FMU state saves. The model (tables
/// derived from the parameters, not changed during a simulation) is shared
/// by the states through an `Arc`; the rest is copied, into the vectors of
/// the target when it is an earlier state (`clone_from`).
pub struct SimState<M: Model> {
    pub model: Arc<M>,
    pub values: Values,
    pub x: Vec<f64>,
    pub t: f64,
    pub inputs: Inputs,
    pub integrator: Option<Integrator>,
    /// The exact stepper of a unit that is linear at its parameters
    /// (`Model::linear`, checked when it is built); it takes the steps
    /// without a time event, the integrator the others.
    pub linear: Option<LinearStep>,
    pub phase: Phase,
    /// Inputs or parameters changed since outputs were last computed.
    pub dirty: bool,
    /// Outputs were computed since the `der(x)` values were: those are
    /// computed when read (`Instance::refresh_reals`), or serialized
    /// (`serial::serialize`), not with every output, since a master seldom
    /// asks for them.
    pub derivatives_stale: bool,
    pub(crate) dx: Vec<f64>,
    /// The interface the state belongs to (an FMU state is restored only
    /// into an instance of the same interface).
    pub interface: Interface,
    /// Model Exchange's event bookkeeping; empty for Co-Simulation.
    pub me: MeState,
}

/// What Model Exchange keeps between calls, beside the states: saved with
/// the FMU state.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MeState {
    /// The indicators at the start of the current continuous-time phase
    /// (after the last event), moved to the end of each completed
    /// integrator step: a sign change against them is a state event.
    pub z_ref: Vec<f64>,
    /// Scratch for the indicators at an event.
    pub z: Vec<f64>,
    /// The next time event (`Model::next_time_event` after the last event).
    pub next_time_event: Option<f64>,
    /// The time of the last event (the start of the continuous phase).
    pub t_event: f64,
}

impl MeState {
    fn clone_from_reusing(&mut self, s: &MeState) {
        self.z_ref.clone_from(&s.z_ref);
        self.z.clone_from(&s.z);
        self.next_time_event = s.next_time_event;
        self.t_event = s.t_event;
    }
}

/// What `fmi2NewDiscreteStates` returns (`fmi2EventInfo`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventInfo {
    pub new_discrete_states_needed: bool,
    pub terminate_simulation: bool,
    pub nominals_changed: bool,
    pub values_changed: bool,
    pub next_event_time: Option<f64>,
}

/// A hair after the present, relative to max(1, |t|): later than the units'
/// "condition already holds" indicators cross (1e-12, power_electronics and
/// bldc_actuator), within the integrators' event location (about 1e-12).
const HAIR: f64 = 4e-12;

/// Whether an indicator crossed from `z0` to `z1`: the integrators' rule
/// (`solver`, "Details"): from < 0 to >= 0 or from > 0 to <= 0.
#[inline]
fn crossed(z0: f64, z1: f64) -> bool {
    (z0 < 0.0 && z1 >= 0.0) || (z0 > 0.0 && z1 <= 0.0)
}

pub struct UnitInstance<M: Model> {
    pub definition: &'static Definition<M>,
    pub logger: Logger,
    pub sim: SimState<M>,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    /// Strings handed out by the last fmi2GetString, kept alive until the next call.
    pub string_buffer: Vec<CString>,
    /// Start values of a calibrated description (see `calibration`), applied
    /// at instantiation and again by fmi2Reset.
    pub calibration: Vec<crate::calibration::Start>,
    /// Whether the unit's own closed-form step ([`Model::exact_step`]) is
    /// asked before the integrator; always true in an FMU, false only where a
    /// test compares it with the integrator (`Runner::set_exact_steps`).
    pub exact_steps: bool,
    /// Scratch for the inputs with a slope over a step (`Ramp`), made with
    /// the capacity of every input.
    pub(crate) ramps: Vec<Ramp>,
}

/// The unit's ODE with its inputs interpolated at the solver's times.
struct Ode<'a, M: Model> {
    model: &'a M,
    values: &'a mut Values,
    /// The inputs with a slope over this step: the others are held, as the
    /// values already have them.
    ramps: &'a [Ramp],
}

/// A Real input on its line over a step (fmi2SetRealInputDerivatives): the
/// value at `t` is `value + slope (t - t_set)`, as `apply_inputs` computes
/// it. `integrate` lists these once per step, so that each evaluation of
/// the rates moves only the inputs that move, without the test of every
/// slope.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ramp {
    vr: usize,
    value: f64,
    slope: f64,
    t_set: f64,
}

impl<M: Model> Ode<'_, M> {
    #[inline]
    fn apply_inputs(&mut self, t: f64) {
        for r in self.ramps {
            self.values.reals[r.vr] = r.value + r.slope * (t - r.t_set);
        }
    }
}

/// The inputs of `inputs` with a slope, into `ramps` (cleared first; its
/// capacity is the number of inputs, so nothing is allocated).
fn ramps_into(inputs: &Inputs, real_inputs: &[Real], ramps: &mut Vec<Ramp>) {
    ramps.clear();
    let slots = real_inputs.iter().zip(&inputs.value).zip(&inputs.slope).zip(&inputs.t_set);
    for (((r, &value), &slope), &t_set) in slots {
        if slope != 0.0 {
            ramps.push(Ramp { vr: r.0 as usize, value, slope, t_set });
        }
    }
}

#[inline]
fn apply_inputs(inputs: &Inputs, real_inputs: &[Real], values: &mut Values, t: f64) {
    let slots = real_inputs.iter().zip(&inputs.value).zip(&inputs.slope).zip(&inputs.t_set);
    for (((r, value), slope), t_set) in slots {
        if *slope != 0.0 {
            values[*r] = value + slope * (t - t_set);
        }
    }
}

impl<M: Model> OdeSystem for Ode<'_, M> {
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        self.apply_inputs(t);
        self.model.derivatives(t, x, self.values, dx);
    }
    fn event_indicators(&mut self, t: f64, x: &[f64], z: &mut [f64]) {
        self.apply_inputs(t);
        self.model.event_indicators(t, x, self.values, z);
    }
}

/// The model's rates as functions of the states, the Real inputs and the
/// held values (`Declarations::held`), for probing its linearity: those
/// written into a copy of the values.
struct ModelProbe<'a, M: Model> {
    model: &'a M,
    values: Values,
    real_inputs: &'a [Real],
    held: &'a [Real],
}

impl<M: Model> ModelProbe<'_, M> {
    fn set_inputs(&mut self, u: &[f64]) {
        for (r, &u) in self.real_inputs.iter().chain(self.held).zip(u) {
            self.values[*r] = u;
        }
    }
}

impl<M: Model> Probe for ModelProbe<'_, M> {
    fn rates(&mut self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.set_inputs(u);
        self.model.derivatives(t, x, &self.values, dx);
    }
    fn indicators(&mut self, t: f64, x: &[f64], u: &[f64], z: &mut [f64]) {
        self.set_inputs(u);
        self.model.event_indicators(t, x, &self.values, z);
    }
}

/// The exact stepper for the model at the values in `sim`: `Ok(None)` when
/// the model does not claim to be linear there, `Err` (for the log) when it
/// claims it and the probes disprove it.
fn linear_step<M: Model>(definition: &Definition<M>, sim: &SimState<M>) -> Result<Option<LinearStep>, NotLinear> {
    if !sim.model.linear(&sim.values) {
        return Ok(None);
    }
    // The Reals the unit computes (outputs, locals) are NaN in the probes'
    // copy: rates that read one come out NaN, and the claim is refused. The
    // held values among them are coordinates of the step: the probes set them.
    let mut values = sim.values.clone();
    for d in &definition.decls.variables {
        if matches!(d.kind, Kind::Real { .. }) && matches!(d.causality, Causality::Output | Causality::Local) {
            values.reals[d.value_reference as usize] = f64::NAN;
        }
    }
    let held = &definition.decls.held;
    let mut probe = ModelProbe { model: &*sim.model, values, real_inputs: &definition.real_inputs, held };
    let (n, m, n_z) = (definition.decls.n_states(), definition.real_inputs.len(), definition.decls.n_event_indicators);
    LinearSystem::probe(&mut probe, sim.t, n, m, held.len(), n_z).map(|s| Some(LinearStep::new(s)))
}

/// The stepper, or none with the reason logged as a warning (the states by name).
fn logged<M: Model>(
    linear: Result<Option<LinearStep>, NotLinear>,
    definition: &Definition<M>,
    logger: &Logger,
) -> Option<LinearStep> {
    linear.unwrap_or_else(|e| {
        let e = e.describe(|state| format!("'{}'", definition.decls.variables[definition.decls.states[state].0].name));
        logger.log(Category::Warning, &format!("declared linear, but {e}: stepping with the integrator"));
        None
    })
}

/// Whether `value` is in the range a Real declaration gives it; the error says why not.
fn check_real_value(d: &Decl, value: f64) -> Result<(), InstanceError> {
    if let Kind::Real { min, max, positive, below_max, unit, .. } = &d.kind {
        // The name and unit are copied only into an error: nothing allocated per call.
        if !value.is_finite() {
            return Err(InstanceError::NotFinite { name: d.name.clone(), value });
        }
        if *positive && value <= 0.0 {
            return Err(InstanceError::NotPositive { name: d.name.clone(), value, unit: unit.clone() });
        }
        if let Some(min) = *min {
            if value < min {
                return Err(InstanceError::BelowMinimum { name: d.name.clone(), value, min, unit: unit.clone() });
            }
        }
        if let Some(hi) = *max {
            if *below_max && value >= hi {
                return Err(InstanceError::NotBelow { name: d.name.clone(), value, bound: hi, unit: unit.clone() });
            }
            if value > hi {
                return Err(InstanceError::AboveMaximum { name: d.name.clone(), value, max: hi, unit: unit.clone() });
            }
        }
    }
    Ok(())
}

/// The most events handled within one communication step before the step is
/// refused as chattering.
pub(crate) const MAX_EVENTS_PER_STEP: usize = 100_000;

impl<M: Model> Clone for SimState<M> {
    fn clone(&self) -> Self {
        let SimState {
            model,
            values,
            x,
            t,
            inputs,
            integrator,
            linear,
            phase,
            dirty,
            derivatives_stale,
            dx,
            interface,
            me,
        } = self;
        SimState {
            model: model.clone(),
            values: values.clone(),
            x: x.clone(),
            t: *t,
            inputs: inputs.clone(),
            integrator: integrator.clone(),
            linear: linear.clone(),
            phase: *phase,
            dirty: *dirty,
            derivatives_stale: *derivatives_stale,
            dx: dx.clone(),
            interface: *interface,
            me: me.clone(),
        }
    }

    fn clone_from(&mut self, s: &Self) {
        let SimState {
            model,
            values,
            x,
            t,
            inputs,
            integrator,
            linear,
            phase,
            dirty,
            derivatives_stale,
            dx,
            interface,
            me,
        } = self;
        model.clone_from(&s.model);
        values.clone_from(&s.values);
        x.clone_from(&s.x);
        *t = s.t;
        inputs.clone_from(&s.inputs);
        integrator.clone_from(&s.integrator);
        linear.clone_from(&s.linear);
        *phase = s.phase;
        *dirty = s.dirty;
        *derivatives_stale = s.derivatives_stale;
        dx.clone_from(&s.dx);
        *interface = s.interface;
        me.clone_from_reusing(&s.me);
    }
}

impl<M: Model> SimState<M> {
    /// The `der(x)` values at the current (t, x), from the inputs and outputs
    /// `compute_outputs` left in the values: what it used to compute with
    /// every output.
    fn refresh_derivatives(&mut self, definition: &Definition<M>) {
        apply_inputs(&self.inputs, &definition.real_inputs, &mut self.values, self.t);
        self.model.derivatives(self.t, &self.x, &self.values, &mut self.dx);
        for (&(_, der_vr), dx) in definition.state_vrs.iter().zip(&self.dx) {
            self.values.reals[der_vr] = *dx;
        }
        self.derivatives_stale = false;
    }

    pub fn new(definition: &'static Definition<M>, interface: Interface) -> Self {
        let n = definition.decls.n_states();
        let n_z = definition.decls.n_event_indicators;
        let me = match interface {
            Interface::CoSimulation => MeState::default(),
            Interface::ModelExchange => {
                MeState { z_ref: vec![0.0; n_z], z: vec![0.0; n_z], next_time_event: None, t_event: 0.0 }
            }
        };
        let n_in = definition.real_inputs.len();
        let values = Values::from_declarations(&definition.decls);
        SimState {
            model: Arc::new(definition.prototype.clone()),
            inputs: Inputs {
                value: definition.real_inputs.iter().map(|r| values[*r]).collect(),
                slope: vec![0.0; n_in],
                t_set: vec![0.0; n_in],
            },
            values,
            x: vec![0.0; n],
            t: 0.0,
            integrator: None,
            linear: None,
            phase: Phase::Instantiated,
            dirty: true,
            derivatives_stale: false,
            dx: vec![0.0; n],
            interface,
            me,
        }
    }
}

impl<M: Model> UnitInstance<M> {
    pub fn new(definition: &'static Definition<M>, logger: Logger, interface: Interface) -> Self {
        UnitInstance {
            definition,
            logger,
            sim: SimState::new(definition, interface),
            stop_time: None,
            tolerance: None,
            string_buffer: Vec::new(),
            calibration: Vec::new(),
            exact_steps: true,
            ramps: Vec::with_capacity(definition.real_inputs.len()),
        }
    }

    pub fn phase(&self) -> Phase {
        self.sim.phase
    }

    pub fn interface(&self) -> Interface {
        self.sim.interface
    }

    /// Refuses a function of the other interface.
    #[inline]
    pub fn check_interface(&self, function: &'static str, needs: Interface) -> Result<(), InstanceError> {
        if self.sim.interface == needs {
            Ok(())
        } else {
            Err(InstanceError::WrongInterface { function, needs, has: self.sim.interface })
        }
    }

    #[inline(always)]
    pub fn check_phase(&self, function: &'static str, allowed: Allowed) -> Result<(), InstanceError> {
        if allowed.contains(self.sim.phase) {
            Ok(())
        } else {
            Err(InstanceError::NotAllowed { function, phase: self.sim.phase, allowed })
        }
    }

    #[inline]
    pub fn log(&self, category: Category, message: &str) {
        self.logger.log(category, message);
    }

    /// The declaration for a value reference of a base type.
    pub fn decl(&self, ty: BaseType, vr: u32) -> Result<&'static Decl, InstanceError> {
        let table = &self.definition.by_vr[ty as usize];
        match table.get(vr as usize) {
            Some(&i) if i != usize::MAX => Ok(&self.definition.decls.variables[i]),
            _ => Err(InstanceError::NoVariable { ty, vr }),
        }
    }

    /// Whether the variable may be set now; the error says why not.
    fn before_init(&self) -> bool {
        matches!(self.sim.phase, Phase::Instantiated | Phase::InitializationMode)
    }

    /// Whether the variable may be set now (`settable`); the error says why not.
    fn check_settable(&self, d: &Decl) -> Result<(), InstanceError> {
        if settable(d, self.before_init()) {
            Ok(())
        } else if d.causality == Causality::Parameter {
            Err(InstanceError::FixedParameter { name: d.name.clone() })
        } else {
            Err(InstanceError::NotSettable { name: d.name.clone(), causality: d.causality })
        }
    }

    #[inline]
    pub fn set_reals(&mut self, vrs: &[u32], vals: &[f64]) -> Result<(), InstanceError> {
        // Validate everything first, so that a refused call changes nothing.
        let before_init = self.before_init();
        for (&vr, &value) in vrs.iter().zip(vals) {
            let admitted = self.definition.real_ranges.get(vr as usize).is_some_and(|r| r.admits(value, before_init));
            if !admitted {
                self.check_real(vr, value)?;
            }
        }
        let mut input_changed = false;
        for (&vr, &value) in vrs.iter().zip(vals) {
            self.sim.values.reals[vr as usize] = value;
            if let Some(slot) = self.definition.input_slot[vr as usize] {
                self.sim.inputs.value[slot] = value;
                self.sim.inputs.slope[slot] = 0.0;
                self.sim.inputs.t_set[slot] = self.sim.t;
                input_changed = true;
            }
        }
        if input_changed {
            self.inputs_changed();
        }
        self.sim.dirty = true;
        Ok(())
    }

    /// An Integer or Boolean input changed: besides the integrator's
    /// caches, the exact stepper's matrices may be stale (the rates may read
    /// the input), so it is built again once it exists.
    fn discrete_input_changed(&mut self) {
        self.inputs_changed();
        if self.sim.phase == Phase::StepComplete {
            self.rebuild_linear();
        }
    }

    /// The declaration's checks of a Real value to be set, with the reason
    /// of a refusal: for a value outside its `RealRange`.
    #[cold]
    fn check_real(&self, vr: u32, value: f64) -> Result<(), InstanceError> {
        let d = self.decl(BaseType::Real, vr)?;
        self.check_settable(d)?;
        check_real_value(d, value)
    }

    /// A new input value or slope makes the integrator's cached f(t, x) (FSAL)
    /// and event signs stale (`Integrator::inputs_changed`). Real inputs call
    /// it whenever they are set; Integer and Boolean inputs when their value
    /// changes.
    fn inputs_changed(&mut self) {
        // With an exact stepper the integrator is restarted before each step
        // it takes instead (`integrate`).
        if let (Some(i), None) = (self.sim.integrator.as_mut(), &self.sim.linear) {
            i.inputs_changed();
        }
    }

    pub fn set_integers(&mut self, vrs: &[u32], vals: &[i32]) -> Result<(), InstanceError> {
        for (&vr, &value) in vrs.iter().zip(vals) {
            let d = self.decl(BaseType::Integer, vr)?;
            self.check_settable(d)?;
            match &d.kind {
                Kind::Integer { min, max, .. } => {
                    if min.is_some_and(|lo| value < lo) || max.is_some_and(|hi| value > hi) {
                        let (min, max) = (*min, *max);
                        return Err(InstanceError::IntegerOutOfRange { name: d.name.clone(), value, min, max });
                    }
                }
                Kind::Enumeration { type_name, .. } => {
                    let et = self.definition.decls.enum_types.iter().find(|e| &e.name == type_name).expect("declared");
                    if value < 1 || value as usize > et.items.len() {
                        return Err(InstanceError::NotAnItem {
                            name: d.name.clone(),
                            value,
                            type_name: type_name.clone(),
                            items: et.items.iter().map(|(n, _)| n.clone()).collect(),
                        });
                    }
                }
                _ => unreachable!(),
            }
        }
        let mut input_changed = false;
        for (&vr, &value) in vrs.iter().zip(vals) {
            let old = std::mem::replace(&mut self.sim.values.ints[vr as usize], value);
            input_changed |=
                old != value && self.decl(BaseType::Integer, vr).is_ok_and(|d| d.causality == Causality::Input);
        }
        if input_changed {
            self.discrete_input_changed();
        }
        self.sim.dirty = true;
        Ok(())
    }

    /// `vals` as an iterator: fmi2SetBoolean's fmi2Booleans are read as they
    /// are, without a vector of bools per call.
    pub fn set_booleans(&mut self, vrs: &[u32], vals: impl IntoIterator<Item = bool>) -> Result<(), InstanceError> {
        for &vr in vrs {
            let d = self.decl(BaseType::Boolean, vr)?;
            self.check_settable(d)?;
        }
        let mut input_changed = false;
        for (&vr, value) in vrs.iter().zip(vals) {
            let old = std::mem::replace(&mut self.sim.values.bools[vr as usize], value);
            input_changed |=
                old != value && self.decl(BaseType::Boolean, vr).is_ok_and(|d| d.causality == Causality::Input);
        }
        if input_changed {
            self.discrete_input_changed();
        }
        self.sim.dirty = true;
        Ok(())
    }

    pub fn set_strings(&mut self, vrs: &[u32], vals: &[String]) -> Result<(), InstanceError> {
        for &vr in vrs {
            let d = self.decl(BaseType::String, vr)?;
            self.check_settable(d)?;
        }
        for (&vr, value) in vrs.iter().zip(vals) {
            self.sim.values.strings[vr as usize] = value.clone();
        }
        self.sim.dirty = true;
        Ok(())
    }

    /// Brings outputs up to date before a get.
    #[inline]
    pub fn refresh(&mut self) -> Result<(), InstanceError> {
        if !self.sim.dirty {
            return Ok(());
        }
        self.refresh_dirty()
    }

    /// `refresh` when something changed since the outputs were computed.
    #[inline(never)]
    fn refresh_dirty(&mut self) -> Result<(), InstanceError> {
        match self.sim.phase {
            Phase::InitializationMode => self.initialize()?,
            Phase::StepComplete | Phase::EventMode | Phase::ContinuousTimeMode => self.compute_outputs(),
            _ => {}
        }
        self.sim.dirty = false;
        Ok(())
    }

    /// Runs the unit's initialization from the current parameters: calculated
    /// parameters, initial states, outputs.
    fn initialize(&mut self) -> Result<(), InstanceError> {
        let sim = &mut self.sim;
        let mut model = self.definition.prototype.clone();
        model.initialize(&mut sim.values)?;
        sim.model = Arc::new(model);
        sim.x.iter_mut().for_each(|x| *x = 0.0);
        sim.model.initial_state(&sim.values, &mut sim.x);
        self.compute_outputs();
        Ok(())
    }

    /// Outputs and states into the values, at the current time; the
    /// derivatives when they are read (`refresh_derivatives`).
    fn compute_outputs(&mut self) {
        let sim = &mut self.sim;
        apply_inputs(&sim.inputs, &self.definition.real_inputs, &mut sim.values, sim.t);
        sim.model.outputs(sim.t, &sim.x, &mut sim.values);
        let reals = &mut sim.values.reals[..];
        for (&(x_vr, _), x) in self.definition.state_vrs.iter().zip(&sim.x) {
            reals[x_vr] = *x;
        }
        sim.derivatives_stale = !sim.x.is_empty();
        // Held values (`Declarations::held`) may have changed with the
        // outputs: for the integrator they are inputs, whose cached rate
        // (FSAL) is now stale, as after a set of an input.
        if !self.definition.decls.held.is_empty() {
            if let (Some(i), None) = (sim.integrator.as_mut(), &sim.linear) {
                i.inputs_changed();
            }
        }
    }

    /// fmi2GetReal: the values of `vrs` into `out`, outputs brought up to
    /// date first, and the `der(x)` values when one of `vrs` is one (what
    /// `refresh_reals` does, in the same pass as the copy). Real value
    /// references are dense (0 .. the number of Reals), so a value
    /// reference is known when it indexes the values.
    #[inline]
    pub fn get_reals(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), InstanceError> {
        self.refresh()?;
        let definition = self.definition;
        for (&vr, o) in vrs.iter().zip(out.iter_mut()) {
            let r = vr as usize;
            let Some(&is_derivative) = definition.is_derivative.get(r) else {
                return Err(InstanceError::NoVariable { ty: BaseType::Real, vr });
            };
            if is_derivative && self.sim.derivatives_stale {
                self.sim.refresh_derivatives(definition);
            }
            *o = self.sim.values.reals[r];
        }
        Ok(())
    }

    /// Brings outputs up to date, and the `der(x)` values too when one of
    /// `vrs` (Real value references) is one: what a get of those needs.
    pub fn refresh_reals(&mut self, vrs: &[u32]) -> Result<(), InstanceError> {
        self.refresh()?;
        if self.sim.derivatives_stale
            && vrs.iter().any(|&r| self.definition.is_derivative.get(r as usize).copied().unwrap_or(false))
        {
            self.sim.refresh_derivatives(self.definition);
        }
        Ok(())
    }

    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), InstanceError> {
        if !start.is_finite() {
            return Err(InstanceError::StartTimeNotFinite { start });
        }
        if let Some(stop) = stop {
            if !(stop >= start) {
                return Err(InstanceError::StopBeforeStart { start, stop });
            }
        }
        if let Some(tolerance) = tolerance {
            if !(tolerance > 0.0 && tolerance < 1.0) {
                return Err(InstanceError::ToleranceOutOfRange { tolerance });
            }
        }
        self.sim.t = start;
        self.sim.inputs.t_set.iter_mut().for_each(|t| *t = start);
        self.stop_time = stop;
        self.tolerance = tolerance;
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) {
        self.sim.phase = Phase::InitializationMode;
        self.sim.dirty = true;
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), InstanceError> {
        self.initialize()?;
        for w in self.sim.model.warnings(&self.sim.values) {
            self.log(Category::Warning, &w);
        }
        self.sim.dirty = false;
        match self.sim.interface {
            Interface::CoSimulation => {
                self.sim.integrator = self.new_integrator();
                self.rebuild_linear();
                self.sim.phase = Phase::StepComplete;
            }
            Interface::ModelExchange => {
                if let Some(why) = self.sim.model.model_exchange_refusal(&self.sim.values) {
                    return Err(InstanceError::NotForModelExchange { why });
                }
                // The master integrates: no integrator, no exact stepper.
                self.sim.phase = Phase::EventMode;
                self.start_continuous_phase();
            }
        }
        Ok(())
    }

    fn tolerances(&self) -> Tolerances {
        let info = M::info();
        let fw = self.definition.framework;
        let rel = match (self.tolerance, fw.rel_tol) {
            (Some(t), _) => t,
            (None, Some(h)) => self.sim.values[h],
            (None, None) => info.rel_tol,
        };
        let abs = fw.abs_tol.map_or(info.abs_tol, |h| self.sim.values[h]);
        Tolerances { rel, abs, max_step: self.sim.model.max_step(&self.sim.values) }
    }

    /// The exact stepper for the current parameters and discrete values;
    /// a model that claims linearity and fails the check is logged and keeps
    /// its integrator.
    fn rebuild_linear(&mut self) {
        let had_stepper = self.sim.linear.is_some();
        self.sim.linear = logged(linear_step(self.definition, &self.sim), self.definition, &self.logger);
        if let (true, None, Some(i)) = (had_stepper, &self.sim.linear, self.sim.integrator.as_mut()) {
            // It has not followed the states or the inputs while the stepper
            // took the steps, and `integrate` no longer restarts it.
            i.restart();
        }
    }

    fn new_integrator(&self) -> Option<Integrator> {
        let n = self.definition.decls.n_states();
        let ne = self.definition.decls.n_event_indicators;
        (n > 0 || ne > 0).then(|| {
            Integrator::new(M::info().method, n, ne, self.tolerances())
                .with_quadratures(&self.definition.decls.quadratures)
        })
    }

    pub fn do_step(&mut self, t_cp: f64, h: f64) -> Result<(), InstanceError> {
        if !(h > 0.0 && h.is_finite()) {
            return Err(InstanceError::StepSize { h });
        }
        let t = self.sim.t;
        if !t_cp.is_finite() || (t_cp - t).abs() > 1e-9 * t.abs().max(1.0) {
            return Err(InstanceError::CommunicationPoint { t_cp, t });
        }
        self.sim.t = t_cp;
        let result = self.integrate(t_cp + h, h);
        if result.is_err() {
            // The states may be anywhere between the two points now.
            self.sim.phase = Phase::Error;
        }
        result
    }

    /// Integrates from the current time to `t_end`, handling events. `h` is
    /// the master's step: the exact stepper keys its matrices on it.
    fn integrate(&mut self, t_end: f64, h: f64) -> Result<(), InstanceError> {
        let definition = self.definition;
        let exact_steps = self.exact_steps;
        let sim = &mut self.sim;
        let ramps = &mut self.ramps;
        let mut ramps_listed = false;
        let mut events = 0usize;
        while sim.t < t_end {
            // A time event on the communication point itself is handled in
            // this step, so that the next step's `next_time_event` (strictly
            // after its start) does not skip it.
            let t_event = sim.model.next_time_event(sim.t, &sim.values).filter(|&te| te > sim.t && te <= t_end);
            if let (None, Some(linear), 0) = (t_event, sim.linear.as_mut(), events) {
                let (inputs, values, held) = (&sim.inputs, &sim.values, &definition.decls.held);
                let held = |c: usize| values[held[c]];
                if linear.step(h, sim.t, &mut sim.x, &inputs.value, &inputs.slope, &inputs.t_set, held) {
                    sim.t = t_end;
                    break;
                }
            }
            if let (Some(_), Some(i), 0) = (&sim.linear, sim.integrator.as_mut(), events) {
                // The states moved and the inputs changed without it.
                i.restart();
            }
            let target = t_event.unwrap_or(t_end);
            let own = if exact_steps {
                apply_inputs(&sim.inputs, &definition.real_inputs, &mut sim.values, sim.t);
                let lines = InputLines {
                    value: &sim.inputs.value,
                    slope: &sim.inputs.slope,
                    t_set: &sim.inputs.t_set,
                    slot: &definition.input_slot,
                    values: &sim.values,
                };
                sim.model.exact_step(sim.t, target, &mut sim.x, &sim.values, &lines)
            } else {
                ExactStep::Declined
            };
            if own != ExactStep::Declined {
                // The states moved without the integrator.
                if let Some(i) = sim.integrator.as_mut() {
                    i.restart();
                }
            }
            let hit = match (own, sim.integrator.as_mut()) {
                (ExactStep::Reached, _) => {
                    sim.t = target;
                    Advance::Reached
                }
                (ExactStep::Event { t, indicator }, _) => {
                    sim.t = t.clamp(sim.t, target);
                    Advance::Event { indicator }
                }
                (ExactStep::Declined, Some(integrator)) => {
                    // The inputs do not change within the step (events change
                    // discrete values and states only).
                    if !ramps_listed {
                        ramps_into(&sim.inputs, &definition.real_inputs, ramps);
                        ramps_listed = true;
                    }
                    let mut ode = Ode { model: &*sim.model, values: &mut sim.values, ramps };
                    integrator.advance(&mut ode, &mut sim.t, &mut sim.x, target).map_err(|e| match e {
                        SolverError::NotAQuadrature { state, .. } => {
                            let name = definition.decls.variables[definition.decls.states[state].0].name.clone();
                            InstanceError::NotAQuadrature { name, source: e }
                        }
                        e => InstanceError::Solver(e),
                    })?
                }
                (ExactStep::Declined, None) => {
                    sim.t = target;
                    Advance::Reached
                }
            };
            let is_event = match hit {
                Advance::Event { indicator } => {
                    if self.logger.enabled(Category::Events) {
                        self.logger.log(
                            Category::Events,
                            &format!("state event: indicator {indicator} crossed zero at t = {} s", sim.t),
                        );
                    }
                    true
                }
                Advance::Reached if t_event.is_some() => {
                    sim.t = target;
                    if self.logger.enabled(Category::Events) {
                        self.logger.log(Category::Events, &format!("time event at t = {} s", sim.t));
                    }
                    true
                }
                Advance::Reached => false,
            };
            if is_event {
                events += 1;
                if events > MAX_EVENTS_PER_STEP {
                    return Err(InstanceError::Chattering { t: sim.t });
                }
                apply_inputs(&sim.inputs, &definition.real_inputs, &mut sim.values, sim.t);
                sim.model.on_event(sim.t, &mut sim.x, &mut sim.values)?;
                if let Some(i) = sim.integrator.as_mut() {
                    i.restart();
                }
                // The discrete values may have changed the rates.
                sim.linear = logged(linear_step(definition, sim), definition, &self.logger);
            }
        }
        sim.t = t_end;
        if sim.x.iter().any(|x| !x.is_finite()) {
            return Err(InstanceError::StateNotFinite { t: t_end });
        }
        self.compute_outputs();
        self.sim.dirty = false;
        Ok(())
    }

    #[inline]
    pub fn set_input_derivatives(&mut self, vrs: &[u32], orders: &[i32], vals: &[f64]) -> Result<(), InstanceError> {
        for ((&vr, &order), &value) in vrs.iter().zip(orders).zip(vals) {
            let is_input = self.definition.input_slot.get(vr as usize).is_some_and(Option::is_some);
            if !(is_input && order == 1 && value.is_finite()) {
                return Err(self.input_derivative_refusal(vr, order, value));
            }
        }
        let sim = &mut self.sim;
        let t = sim.t;
        let reals = &sim.values.reals[..];
        let (in_value, in_slope, in_t_set) = sim.inputs.slices();
        let input_slot = &self.definition.input_slot[..];
        for (&vr, &value) in vrs.iter().zip(vals) {
            let r = vr as usize;
            let slot = input_slot[r].expect("checked");
            // The line through the input's value now (`vr` is the input of `slot`).
            in_value[slot] = reals[r];
            in_t_set[slot] = t;
            in_slope[slot] = value;
        }
        if !vrs.is_empty() {
            self.inputs_changed();
        }
        Ok(())
    }

    /// Why fmi2SetRealInputDerivatives refused a value.
    #[cold]
    fn input_derivative_refusal(&self, vr: u32, order: i32, value: f64) -> InstanceError {
        let d = match self.decl(BaseType::Real, vr) {
            Ok(d) => d,
            Err(e) => return e,
        };
        let name = d.name.clone();
        if self.definition.input_slot.get(vr as usize).copied().flatten().is_none() {
            InstanceError::NotAnInput { name }
        } else if order != 1 {
            InstanceError::InputDerivativeOrder { name, order }
        } else {
            InstanceError::InputDerivativeNotFinite { name, value }
        }
    }

    pub fn get_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        out: &mut [f64],
    ) -> Result<(), InstanceError> {
        self.refresh()?;
        let max = M::info().max_output_derivative_order as i32;
        let n = vrs.len().min(orders.len()).min(out.len());
        let (vrs, out) = (&vrs[..n], &mut out[..n]);
        for (&vr, &order) in vrs.iter().zip(orders) {
            let d = self.decl(BaseType::Real, vr)?;
            if d.causality != Causality::Output {
                return Err(InstanceError::NotAnOutput { name: d.name.clone() });
            }
            if order < 1 || order > max {
                return Err(InstanceError::OutputDerivativeOrder { name: d.name.clone(), order, max });
            }
        }
        // Every asked derivative from one call of the model (one evaluation,
        // for a unit that implements `output_derivatives`).
        let sim = &self.sim;
        sim.model.output_derivatives(sim.t, &sim.x, &sim.values, Real::slice(vrs), out).map_err(|r| {
            let name = self.decl(BaseType::Real, r.0).map_or_else(|_| r.0.to_string(), |d| d.name.clone());
            InstanceError::OutputDerivativeUnavailable { name }
        })
    }

    pub fn reset(&mut self) {
        let resources = self.sim.values.resources.take();
        self.sim = SimState::new(self.definition, self.sim.interface);
        self.sim.values.resources = resources;
        self.stop_time = None;
        self.tolerance = None;
        let calibration = std::mem::take(&mut self.calibration);
        self.set_calibration(calibration).expect("accepted at instantiation");
    }

    /// The FMU's resources folder, where the unit opens a relative file
    /// name ([`Values::file`]): set at instantiation, kept by fmi2Reset and
    /// FMU states.
    pub fn set_resources(&mut self, dir: PathBuf) {
        self.sim.values.resources = Some(Arc::from(dir));
    }

    /// Applies a calibrated description's start values (checked like any set).
    pub fn set_calibration(&mut self, starts: Vec<crate::calibration::Start>) -> Result<(), InstanceError> {
        use crate::calibration::Start;
        for s in &starts {
            match s {
                Start::Real(vr, v) => self.set_reals(&[*vr], &[*v])?,
                Start::Integer(vr, v) => self.set_integers(&[*vr], &[*v])?,
                Start::Boolean(vr, v) => self.set_booleans(&[*vr], [*v])?,
                Start::String(vr, v) => self.set_strings(&[*vr], std::slice::from_ref(v))?,
            }
        }
        // Inputs' start values are part of the new defaults too.
        for (slot, r) in self.definition.real_inputs.iter().enumerate() {
            self.sim.inputs.value[slot] = self.sim.values[*r];
        }
        self.calibration = starts;
        Ok(())
    }

    /// Restores a saved simulation (from get/set FMU state or deserialization),
    /// one saved by an instance of the same interface.
    pub fn restore(&mut self, sim: &SimState<M>) -> Result<(), InstanceError> {
        if sim.interface != self.sim.interface {
            return Err(InstanceError::StateOfOtherInterface { state: sim.interface, instance: self.sim.interface });
        }
        self.sim.clone_from(sim);
        Ok(())
    }

    pub fn terminate(&mut self) {
        self.sim.phase = Phase::Terminated;
    }
}

/// The Model Exchange state machine (FMI 2.0, section 3.2.3): the master
/// integrates the unit's ODE; the instance gives it the rates and the event
/// indicators at the time and states it sets, and runs the unit's events.
impl<M: Model> UnitInstance<M> {
    fn me_check(&self, function: &'static str, allowed: Allowed) -> Result<(), InstanceError> {
        self.check_interface(function, Interface::ModelExchange)?;
        self.check_phase(function, allowed)
    }

    /// In initialization mode, the initial states and the values from the
    /// current parameters. Elsewhere nothing: the rates and indicators see
    /// the values as the last output evaluation left them (a get, an event),
    /// as the integrator inside `do_step` sees those of the last
    /// communication point. Outputs are computed when they are read.
    fn initialized(&mut self) -> Result<(), InstanceError> {
        if self.sim.phase == Phase::InitializationMode {
            self.refresh()?;
        }
        Ok(())
    }

    fn check_len(what: &'static str, given: usize, expected: usize) -> Result<(), InstanceError> {
        if given == expected {
            Ok(())
        } else {
            Err(InstanceError::WrongLength { what, given, expected })
        }
    }

    /// The indicators at the current time, states and inputs, into `z`.
    fn indicators_into(sim: &mut SimState<M>, definition: &Definition<M>, z: &mut [f64]) {
        apply_inputs(&sim.inputs, &definition.real_inputs, &mut sim.values, sim.t);
        z.iter_mut().for_each(|z| *z = 0.0);
        sim.model.event_indicators(sim.t, &sim.x, &sim.values, z);
    }

    /// The start of a continuous-time phase: the indicators' signs from
    /// which a crossing is judged, and the next time event.
    fn start_continuous_phase(&mut self) {
        let sim = &mut self.sim;
        let mut z_ref = std::mem::take(&mut sim.me.z_ref);
        Self::indicators_into(sim, self.definition, &mut z_ref);
        sim.me.z_ref = z_ref;
        sim.me.t_event = sim.t;
        sim.me.next_time_event = sim.model.next_time_event(sim.t, &sim.values).filter(|&te| te > sim.t);
    }

    /// fmi2SetTime.
    pub fn set_time(&mut self, t: f64) -> Result<(), InstanceError> {
        self.me_check("fmi2SetTime", EVENT_OR_CONTINUOUS)?;
        if !t.is_finite() {
            return Err(InstanceError::TimeNotFinite { t });
        }
        // Time may step back within a step the master rejects, never before
        // the last event (the start of the current continuous phase).
        let t_event = self.sim.me.t_event;
        if t < t_event - 1e-12 * t_event.abs().max(1.0) {
            return Err(InstanceError::TimeBeforeEvent { t, t_event });
        }
        self.sim.t = t;
        self.sim.dirty = true;
        Ok(())
    }

    /// fmi2SetContinuousStates: all states, finite (a NaN is refused with
    /// the state's name).
    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), InstanceError> {
        self.me_check("fmi2SetContinuousStates", CONTINUOUS_TIME_MODE)?;
        let decls = &self.definition.decls;
        Self::check_len("x", x.len(), decls.n_states())?;
        if let Some(k) = x.iter().position(|v| !v.is_finite()) {
            let name = decls.variables[decls.states[k].0].name.clone();
            return Err(InstanceError::NotFinite { name, value: x[k] });
        }
        self.sim.x.copy_from_slice(x);
        self.sim.dirty = true;
        Ok(())
    }

    /// fmi2GetContinuousStates (in initialization mode, the initial states).
    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), InstanceError> {
        self.me_check("fmi2GetContinuousStates", ME_GET)?;
        Self::check_len("x", x.len(), self.definition.decls.n_states())?;
        self.initialized()?;
        x.copy_from_slice(&self.sim.x);
        Ok(())
    }

    /// fmi2GetNominalsOfContinuousStates: each state's declared `nominal`.
    pub fn get_nominals(&self, x: &mut [f64]) -> Result<(), InstanceError> {
        self.me_check("fmi2GetNominalsOfContinuousStates", ME_NOMINALS)?;
        let decls = &self.definition.decls;
        Self::check_len("x_nominal", x.len(), decls.n_states())?;
        for (o, &(var, _)) in x.iter_mut().zip(&decls.states) {
            *o = match &decls.variables[var].kind {
                Kind::Real { nominal: Some(n), .. } => *n,
                _ => 1.0,
            };
        }
        Ok(())
    }

    /// fmi2GetDerivatives at the current time, states and inputs.
    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), InstanceError> {
        self.me_check("fmi2GetDerivatives", ME_GET)?;
        Self::check_len("derivatives", dx.len(), self.definition.decls.n_states())?;
        self.initialized()?;
        let sim = &mut self.sim;
        apply_inputs(&sim.inputs, &self.definition.real_inputs, &mut sim.values, sim.t);
        sim.model.derivatives(sim.t, &sim.x, &sim.values, dx);
        Ok(())
    }

    /// fmi2GetEventIndicators at the current time, states and inputs.
    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), InstanceError> {
        self.me_check("fmi2GetEventIndicators", ME_GET)?;
        Self::check_len("eventIndicators", z.len(), self.definition.decls.n_event_indicators)?;
        self.initialized()?;
        Self::indicators_into(&mut self.sim, self.definition, z);
        Ok(())
    }

    /// fmi2EnterEventMode.
    pub fn enter_event_mode(&mut self) -> Result<(), InstanceError> {
        self.me_check("fmi2EnterEventMode", EVENT_OR_CONTINUOUS)?;
        self.sim.phase = Phase::EventMode;
        Ok(())
    }

    /// fmi2NewDiscreteStates: runs the unit's `on_event` once when an
    /// indicator crossed since the start of the continuous phase or the
    /// time event is due (what `do_step` does at a located event), then
    /// gives the next time event. One call settles the event: the unit's
    /// `on_event` sets every discrete variable from the states, as in
    /// Co-Simulation, so no further iteration is needed.
    pub fn new_discrete_states(&mut self) -> Result<EventInfo, InstanceError> {
        self.me_check("fmi2NewDiscreteStates", EVENT_MODE)?;
        let definition = self.definition;
        let sim = &mut self.sim;
        let mut z = std::mem::take(&mut sim.me.z);
        Self::indicators_into(sim, definition, &mut z);
        let mut state_event = sim.me.z_ref.iter().zip(&z).position(|(&z0, &z1)| crossed(z0, z1));
        let t = sim.t;
        if state_event.is_none() && !z.is_empty() {
            // An indicator whose condition already holds (an input jumped, or
            // the outputs were just computed) crosses a hair after the
            // present: do_step locates it there, so it is this event too.
            let hair = t + HAIR * t.abs().max(1.0);
            let mut later = std::mem::take(&mut sim.me.z_ref);
            later.iter_mut().for_each(|z| *z = 0.0);
            sim.model.event_indicators(hair, &sim.x, &sim.values, &mut later);
            if z.iter().zip(&later).any(|(&z0, &z1)| crossed(z0, z1)) {
                state_event = z.iter().zip(&later).position(|(&z0, &z1)| crossed(z0, z1));
            }
            // z_ref is set again below, from the indicators after the event.
            sim.me.z_ref = later;
        }
        sim.me.z = z;
        // Due exactly at its time: a master that stops short of it (fmpy
        // merges an event within its tolerance into an output point) is
        // given the same time again and comes back there, so the event is
        // handled at the unit's instant, as `do_step` handles it.
        let time_event = sim.me.next_time_event.is_some_and(|te| t >= te);
        let event = state_event.is_some() || time_event;
        if event {
            if self.logger.enabled(Category::Events) {
                let what = match state_event {
                    Some(k) => format!("state event: indicator {k} crossed zero"),
                    None => "time event".to_string(),
                };
                self.logger.log(Category::Events, &format!("{what} at t = {t} s"));
            }
            let sim = &mut self.sim;
            sim.model.on_event(t, &mut sim.x, &mut sim.values)?;
            sim.dirty = true;
        } else if self.logger.enabled(Category::Events) {
            self.logger.log(Category::Events, &format!("event mode at t = {t} s: no indicator crossed, no time event"));
        }
        // The indicators after the discrete update (their functions may
        // depend on the new modes) start the next continuous phase.
        self.start_continuous_phase();
        Ok(EventInfo {
            new_discrete_states_needed: false,
            terminate_simulation: false,
            nominals_changed: false,
            values_changed: event,
            next_event_time: self.sim.me.next_time_event,
        })
    }

    /// fmi2EnterContinuousTimeMode.
    pub fn enter_continuous_time_mode(&mut self) -> Result<(), InstanceError> {
        self.me_check("fmi2EnterContinuousTimeMode", EVENT_MODE)?;
        // Inputs set in event mode after the last fmi2NewDiscreteStates
        // count from here.
        self.start_continuous_phase();
        self.sim.phase = Phase::ContinuousTimeMode;
        Ok(())
    }

    /// fmi2CompletedIntegratorStep: `true` would ask for event mode; the
    /// units have no step events, so it says no. It checks the states, and
    /// moves the indicators' reference signs to the accepted step's end, so
    /// that an indicator that crossed back and forth over several steps is
    /// judged against its last side; one that crossed in this step keeps its
    /// old sign (the master's event mode follows, after this call in fmpy).
    pub fn completed_integrator_step(&mut self) -> Result<bool, InstanceError> {
        self.me_check("fmi2CompletedIntegratorStep", CONTINUOUS_TIME_MODE)?;
        if self.sim.x.iter().any(|x| !x.is_finite()) {
            return Err(InstanceError::StateNotFinite { t: self.sim.t });
        }
        let sim = &mut self.sim;
        if !sim.me.z.is_empty() {
            let mut z = std::mem::take(&mut sim.me.z);
            Self::indicators_into(sim, self.definition, &mut z);
            for (z_ref, &z) in sim.me.z_ref.iter_mut().zip(&z) {
                if !crossed(*z_ref, z) {
                    *z_ref = z;
                }
            }
            sim.me.z = z;
        }
        Ok(false)
    }
}

/// Serialization of an FMU state: a versioned little-endian byte layout.
pub mod serial {
    use super::*;
    use sha2::{Digest, Sha256};

    const MAGIC: &[u8; 8] = b"FMUBST01";

    /// Why bytes are not a serialized state of this FMU (`fmi2DeSerializeFMUstate`).
    #[derive(Debug, thiserror::Error)]
    pub enum SerialError {
        #[error("the bytes are not a serialized FMU state of fmu-builder")]
        NotAState,
        #[error("the serialized FMU state is truncated")]
        Truncated,
        #[error(
            "the serialized FMU state is damaged or truncated: its SHA-256 checksum does not match its {len} bytes"
        )]
        Checksum { len: usize },
        #[error("the serialized FMU state belongs to another FMU (GUID {guid}, this FMU {expected})")]
        OtherFmu { guid: String, expected: String },
        #[error("the serialized FMU state has an unknown phase")]
        UnknownPhase { code: u8 },
        #[error("the serialized FMU state has an unknown interface")]
        UnknownInterface { code: u8 },
        #[error("the serialized FMU state was saved by a {} instance; this instance is {}", .state.name(), .instance.name())]
        OtherInterface { state: Interface, instance: Interface },
        #[error("the serialized FMU state has {found} {what}, this FMU {expected}")]
        Count { what: &'static str, found: usize, expected: usize },
        /// `what`: Integer, Boolean or String.
        #[error("the serialized FMU state has another number of {what} values")]
        ValueCount { what: &'static str, found: usize, expected: usize },
        #[error("a serialized String is not UTF-8")]
        StringNotUtf8(#[source] std::string::FromUtf8Error),
        #[error("the serialized FMU state has {n} bytes too many")]
        TrailingBytes { n: usize },
        /// The unit refused the saved parameters when its tables were rebuilt.
        #[error(transparent)]
        Model(#[from] ModelError),
    }

    fn phase_code(p: Phase) -> u8 {
        match p {
            Phase::Instantiated => 0,
            Phase::InitializationMode => 1,
            Phase::StepComplete => 2,
            Phase::StepFailed => 3,
            Phase::Terminated => 4,
            Phase::Error => 5,
            Phase::Fatal => 6,
            Phase::EventMode => 7,
            Phase::ContinuousTimeMode => 8,
        }
    }

    fn phase_of(c: u8) -> Option<Phase> {
        Some(match c {
            0 => Phase::Instantiated,
            1 => Phase::InitializationMode,
            2 => Phase::StepComplete,
            3 => Phase::StepFailed,
            4 => Phase::Terminated,
            5 => Phase::Error,
            6 => Phase::Fatal,
            7 => Phase::EventMode,
            8 => Phase::ContinuousTimeMode,
            _ => return None,
        })
    }

    fn put_f64s(out: &mut Vec<u8>, v: &[f64]) {
        out.extend_from_slice(&(v.len() as u64).to_le_bytes());
        for x in v {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }

    pub fn serialize<M: Model>(inst: &UnitInstance<M>, sim: &SimState<M>) -> Vec<u8> {
        // The der(x) values as they are when read: a deserialized state
        // starts with them up to date.
        let fresh;
        let sim = if sim.derivatives_stale {
            let mut s = sim.clone();
            s.refresh_derivatives(inst.definition);
            fresh = s;
            &fresh
        } else {
            sim
        };
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        let guid = inst.definition.description.guid.as_bytes();
        out.extend_from_slice(&(guid.len() as u64).to_le_bytes());
        out.extend_from_slice(guid);
        out.push(phase_code(sim.phase));
        out.push(sim.dirty as u8);
        out.extend_from_slice(&sim.t.to_le_bytes());
        let hint = sim.integrator.as_ref().map_or(0.0, |i| i.step_hint());
        out.extend_from_slice(&hint.to_le_bytes());
        put_f64s(&mut out, &sim.x);
        put_f64s(&mut out, &sim.values.reals);
        out.extend_from_slice(&(sim.values.ints.len() as u64).to_le_bytes());
        for i in &sim.values.ints {
            out.extend_from_slice(&i.to_le_bytes());
        }
        out.extend_from_slice(&(sim.values.bools.len() as u64).to_le_bytes());
        out.extend(sim.values.bools.iter().map(|&b| b as u8));
        out.extend_from_slice(&(sim.values.strings.len() as u64).to_le_bytes());
        for s in &sim.values.strings {
            out.extend_from_slice(&(s.len() as u64).to_le_bytes());
            out.extend_from_slice(s.as_bytes());
        }
        put_f64s(&mut out, &sim.inputs.value);
        put_f64s(&mut out, &sim.inputs.slope);
        put_f64s(&mut out, &sim.inputs.t_set);
        // The interface, and Model Exchange's event bookkeeping (empty for
        // Co-Simulation).
        out.push(match sim.interface {
            Interface::CoSimulation => 0,
            Interface::ModelExchange => 1,
        });
        put_f64s(&mut out, &sim.me.z_ref);
        out.extend_from_slice(&sim.me.next_time_event.unwrap_or(f64::NAN).to_le_bytes());
        out.extend_from_slice(&sim.me.t_event.to_le_bytes());
        // A checksum of all the above: flipped or replaced bytes are refused
        // on deserialization instead of being stepped (to NaN, or worse).
        let digest = Sha256::digest(&out);
        out.extend_from_slice(&digest);
        out
    }

    /// The length of the checksum at the end of a serialized state.
    pub const CHECKSUM_LEN: usize = 32;

    struct Reader<'a> {
        bytes: &'a [u8],
        pos: usize,
    }

    impl Reader<'_> {
        fn take(&mut self, n: usize) -> Result<&[u8], SerialError> {
            let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or(SerialError::Truncated)?;
            let s = &self.bytes[self.pos..end];
            self.pos = end;
            Ok(s)
        }
        fn u8(&mut self) -> Result<u8, SerialError> {
            Ok(self.take(1)?[0])
        }
        fn u64(&mut self) -> Result<usize, SerialError> {
            Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")) as usize)
        }
        fn f64(&mut self) -> Result<f64, SerialError> {
            Ok(f64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
        }
        fn f64s(&mut self, expected: usize, what: &'static str) -> Result<Vec<f64>, SerialError> {
            let found = self.u64()?;
            if found != expected {
                return Err(SerialError::Count { what, found, expected });
            }
            (0..found).map(|_| self.f64()).collect()
        }
    }

    pub fn deserialize<M: Model>(inst: &UnitInstance<M>, bytes: &[u8]) -> Result<SimState<M>, SerialError> {
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(SerialError::NotAState);
        }
        if bytes.len() < MAGIC.len() + CHECKSUM_LEN {
            return Err(SerialError::Truncated);
        }
        let (bytes, checksum) = bytes.split_at(bytes.len() - CHECKSUM_LEN);
        if Sha256::digest(bytes).as_slice() != checksum {
            return Err(SerialError::Checksum { len: bytes.len() });
        }
        let mut r = Reader { bytes, pos: 0 };
        r.take(MAGIC.len())?;
        let n = r.u64()?;
        let guid = r.take(n)?;
        if guid != inst.definition.description.guid.as_bytes() {
            return Err(SerialError::OtherFmu {
                guid: String::from_utf8_lossy(guid).into_owned(),
                expected: inst.definition.description.guid.clone(),
            });
        }
        let mut sim = SimState::new(inst.definition, inst.sim.interface);
        sim.values.resources.clone_from(&inst.sim.values.resources);
        let code = r.u8()?;
        sim.phase = phase_of(code).ok_or(SerialError::UnknownPhase { code })?;
        sim.dirty = r.u8()? != 0;
        sim.t = r.f64()?;
        let hint = r.f64()?;
        sim.x = r.f64s(sim.x.len(), "states")?;
        sim.values.reals = r.f64s(sim.values.reals.len(), "Real values")?;
        let count = |what, found, expected| SerialError::ValueCount { what, found, expected };
        let ni = r.u64()?;
        if ni != sim.values.ints.len() {
            return Err(count("Integer", ni, sim.values.ints.len()));
        }
        for i in 0..ni {
            sim.values.ints[i] = i32::from_le_bytes(r.take(4)?.try_into().expect("4 bytes"));
        }
        let nb = r.u64()?;
        if nb != sim.values.bools.len() {
            return Err(count("Boolean", nb, sim.values.bools.len()));
        }
        for i in 0..nb {
            sim.values.bools[i] = r.u8()? != 0;
        }
        let ns = r.u64()?;
        if ns != sim.values.strings.len() {
            return Err(count("String", ns, sim.values.strings.len()));
        }
        for i in 0..ns {
            let len = r.u64()?;
            sim.values.strings[i] = String::from_utf8(r.take(len)?.to_vec()).map_err(SerialError::StringNotUtf8)?;
        }
        let n_in = sim.inputs.value.len();
        sim.inputs.value = r.f64s(n_in, "input values")?;
        sim.inputs.slope = r.f64s(n_in, "input slopes")?;
        sim.inputs.t_set = r.f64s(n_in, "input times")?;
        let code = r.u8()?;
        let interface = match code {
            0 => Interface::CoSimulation,
            1 => Interface::ModelExchange,
            _ => return Err(SerialError::UnknownInterface { code }),
        };
        if interface != inst.sim.interface {
            return Err(SerialError::OtherInterface { state: interface, instance: inst.sim.interface });
        }
        let n_z = sim.me.z_ref.len();
        sim.me.z_ref = r.f64s(n_z, "event indicators")?;
        let te = r.f64()?;
        sim.me.next_time_event = (!te.is_nan()).then_some(te);
        sim.me.t_event = r.f64()?;
        if r.pos != bytes.len() {
            return Err(SerialError::TrailingBytes { n: bytes.len() - r.pos });
        }
        if matches!(
            sim.phase,
            Phase::StepComplete
                | Phase::StepFailed
                | Phase::Terminated
                | Phase::Error
                | Phase::EventMode
                | Phase::ContinuousTimeMode
        ) {
            // The model's tables from the saved parameters. `initialize` also
            // writes calculated parameters and resets discrete variables (the
            // values at the start of a simulation): it works on a copy, so
            // the saved values, discrete state included, are kept as saved.
            let mut scratch = sim.values.clone();
            let mut model = inst.definition.prototype.clone();
            model.initialize(&mut scratch)?;
            sim.model = Arc::new(model);
            // An integrator like the one that was saved: same tolerances, same
            // next step size; event signs are re-evaluated on the next step.
            let mut tmp = UnitInstance {
                definition: inst.definition,
                logger: Logger::new(None, std::ptr::null_mut(), "", false),
                sim,
                stop_time: None,
                tolerance: inst.tolerance,
                string_buffer: Vec::new(),
                calibration: Vec::new(),
                exact_steps: inst.exact_steps,
                ramps: Vec::new(),
            };
            if tmp.sim.interface == Interface::CoSimulation {
                tmp.sim.integrator = tmp.new_integrator();
                if let Some(i) = tmp.sim.integrator.as_mut() {
                    i.set_step_hint(hint);
                }
                tmp.rebuild_linear();
            }
            sim = tmp.sim;
        }
        Ok(sim)
    }
}

#[cfg(test)]
mod tests {
    use super::{check_real_value, RealRange};
    use crate::declare::Var;

    /// The quick check `set_reals` makes lets a value through exactly when
    /// the declaration's own checks would, on both sides of every bound.
    #[test]
    fn the_quick_range_check_agrees_with_the_declaration() {
        let vars = [
            Var::parameter("free", "m", 0.0, ""),
            Var::parameter("min", "m", 1.0, "").min(-2.0),
            Var::parameter("max", "m", 1.0, "").max(3.0),
            Var::parameter("below", "m", 0.5, "").below(1.0),
            Var::parameter("positive", "m", 1.0, "").positive(),
            Var::parameter("positive_min_below_0", "m", 1.0, "").positive().min(-1.0),
            Var::parameter("positive_min_0", "m", 1.0, "").positive().min(0.0),
            Var::parameter("positive_min_above_0", "m", 1.0, "").positive().min(0.25),
            Var::parameter("min_and_below", "m", 1.0, "").min(0.0).below(1.0),
        ];
        let mut values = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, -f64::MAX];
        for bound in [-2.0, -1.0, 0.0, 0.25, 1.0, 3.0] {
            values.extend([bound, f64::next_down(bound), f64::next_up(bound)]);
        }
        let mut admitted = 0;
        for var in &vars {
            let d = &var.decl;
            let range = RealRange::of(d);
            for &value in &values {
                let expected = check_real_value(d, value).is_ok();
                assert_eq!(range.admits(value, true), expected, "'{}' = {value:e}", d.name);
                admitted += expected as usize;
                // A parameter after initialization: never without a closer look.
                assert!(!range.admits(value, false), "'{}' = {value:e} after initialization", d.name);
            }
        }
        assert!(admitted > vars.len() * values.len() / 3, "the values reach both sides of the bounds");
    }
}
