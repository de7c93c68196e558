//! The probe itself, in the child process (`harness probe <fmu>`): a
//! function per step, each finding written to stdout at once (see the
//! module documentation of [`super`]).

use super::{Finding, Line, Severity, MARK, PROBE_SET_ENV};
use crate::assignment::{Assignment, AssignmentError};
use crate::fmu::{self, FmiError, Fmu, Instance, Interface, StepResult, PLATFORM};
use crate::value::{self, Given, StartValue, ValueError};
use model_description::{CoSimulation, ModelDescription, ScalarVariable, VariableKind};
use std::io::Write;
use std::path::Path;

/// The steps compared after an FMU state is restored.
const ROUND_TRIP_STEPS: usize = 20;

struct Out {
    check: String,
}

impl Out {
    fn line(&self, line: &Line) {
        let text = serde_json::to_string(line).unwrap_or_default();
        // Written straight to the stdout handle (not print!), flushed at once:
        // the parent keeps what came before a crash.
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{MARK}{text}");
        let _ = out.flush();
    }
    fn step(&mut self, name: &str) {
        self.check = format!("probe: {name}");
        self.line(&Line::Step(name.to_string()));
    }
    fn finding(&self, severity: Severity, message: impl Into<String>) {
        self.line(&Line::Finding(Finding { severity, check: self.check.clone(), message: message.into() }));
    }
    fn ok(&self, m: impl Into<String>) {
        self.finding(Severity::Info, m)
    }
    fn warn(&self, m: impl Into<String>) {
        self.finding(Severity::Warning, m)
    }
    fn error(&self, m: impl Into<String>) {
        self.finding(Severity::Error, m)
    }
}

/// The experiment the probe uses: DefaultExperiment's start, stop, tolerance
/// and step (else stop/100, else 1e-3).
struct Experiment {
    start: f64,
    stop: Option<f64>,
    tolerance: Option<f64>,
    h: f64,
}

impl Experiment {
    fn of(md: &ModelDescription) -> Experiment {
        let de = md.default_experiment.clone().unwrap_or_default();
        let start = de.start_time.unwrap_or(0.0);
        let stop = de.stop_time;
        let h = de
            .step_size
            .filter(|h| *h > 0.0)
            .or_else(|| stop.map(|s| (s - start) / 100.0).filter(|h| *h > 0.0))
            .unwrap_or(1e-3);
        Experiment { start, stop, tolerance: de.tolerance, h }
    }
}

/// Reals of all Real variables (for the state round trip).
fn all_reals(inst: &mut Instance, vrs: &[u32]) -> Result<Vec<f64>, FmiError> {
    let mut v = vec![0.0; vrs.len()];
    inst.get_real(vrs, &mut v)?;
    Ok(v)
}

/// Two rows of values after a step: bit for bit (NaN equal to NaN); after a
/// serialized state, the Reals (the first `n_real`) to 1e-9 relative: the
/// bytes keep the integrator's next step size but not its history (a
/// TR-BDF2 Jacobian), which moves the last digits. Discrete values exactly.
fn same_row(a: &[f64], b: &[f64], n_real: usize, serialized: bool) -> bool {
    a.iter().zip(b).enumerate().all(|(i, (&x, &y))| {
        x.to_bits() == y.to_bits()
            || (x.is_nan() && y.is_nan())
            || (serialized && i < n_real && (x - y).abs() <= 1e-9 * x.abs().max(y.abs()) + 1e-12)
    })
}

/// The probe itself, run in the child process (`harness probe <fmu>`).
/// Writes its findings on stdout (see the module documentation).
pub fn probe_child(path: &Path) {
    fmu::install_logger();
    let mut out = Out { check: "probe".into() };
    probe_steps(path, &mut out);
    out.line(&Line::Done);
}

fn probe_steps(path: &Path, out: &mut Out) {
    out.step("load");
    match fmu::Described::read(path) {
        // A Model Exchange FMU only.
        Ok(d) if d.interface == Interface::ModelExchange => return probe_model_exchange(path, out),
        _ => {}
    }
    let fmu = match Fmu::load(path) {
        Ok(f) => f,
        Err(e) => return out.error(e.to_string()),
    };
    out.ok(format!("binaries/{PLATFORM}/{}.so loads", fmu.model_identifier()));
    out.step("symbols");
    symbols(&fmu, out);
    let md = fmu.description.clone();
    let cs = md.co_simulation.clone().unwrap_or_default();
    let x = Experiment::of(&md);
    out.step("wrong GUID");
    wrong_guid(&fmu, out);
    out.step("doStep before initialization");
    if !early_step(&fmu, &x, out) {
        return;
    }
    out.step("start values");
    let Some(mut inst) = start_values(&fmu, &md, &x, out) else { return };
    out.step("initialization and one step");
    let Some(reals) = initialize_and_step(&mut inst, &md, &x, out) else { return };
    out.step("FMU state");
    if cs.can_get_and_set_fmu_state == Some(true) {
        let vars = StateVariables::of(&md, reals);
        if let Err(e) = state_round_trips(&mut inst, &cs, &x, &vars, out) {
            out.error(e.to_string());
        }
    } else {
        out.ok("canGetAndSetFMUstate is not set: not probed");
    }
    out.step("terminate and reset");
    terminate_and_reset(&mut inst, &x, out);
    drop(inst);
    out.step("free");
    out.ok(
        "fmi2FreeInstance works; freeing an instance twice is not probed: it is undefined behaviour in FMI 2.0 and could crash a third-party FMU",
    );
    if md.model_exchange.is_some() {
        probe_model_exchange(path, out);
    }
}

/// The Model Exchange kind of the archive: its functions, a wrong GUID,
/// initialization and the first event iteration, the states, derivatives,
/// nominals and indicators finite (and the nominals positive), ten explicit
/// Euler steps over the DefaultExperiment's first step with
/// fmi2CompletedIntegratorStep after each (and the event iteration where the
/// FMU asks for it), terminate.
fn probe_model_exchange(path: &Path, out: &mut Out) {
    out.step("Model Exchange: load");
    let fmu = match Fmu::load_as(path, Interface::ModelExchange) {
        Ok(f) => f,
        Err(e) => return out.error(e.to_string()),
    };
    out.ok(format!("binaries/{PLATFORM}/{}.so loads as Model Exchange", fmu.model_identifier()));
    out.step("Model Exchange: symbols");
    let mandatory = fmu::mandatory_functions(Interface::ModelExchange);
    let missing = fmu.missing_functions(&mandatory);
    if missing.is_empty() {
        out.ok(format!("all {} mandatory FMI 2.0 functions (common and Model Exchange) are exported", mandatory.len()));
    } else {
        out.error(format!(
            "{} of the mandatory FMI 2.0 Model Exchange functions are not exported: {}",
            missing.len(),
            missing.join(", ")
        ));
    }
    out.step("Model Exchange: wrong GUID");
    wrong_guid(&fmu, out);
    let md = fmu.description.clone();
    let x = Experiment::of(&md);
    let n = md.model_structure.derivatives.as_ref().map_or(0, |d| d.unknowns.len());
    let nz = md.number_of_event_indicators.unwrap_or(0) as usize;
    out.step("Model Exchange: initialization and event iteration");
    let mut inst = match fmu.instantiate("probe_model_exchange", false) {
        Ok(i) => i,
        Err(e) => return out.error(format!("fmi2Instantiate (fmi2ModelExchange) failed: {e}")),
    };
    // --set: these values, as for Co-Simulation.
    let asked = match asked_values(&md) {
        Ok(a) => a,
        Err(e) => return out.error(e.to_string()),
    };
    let setup = (|| -> Result<(), FmiError> {
        inst.setup_experiment(x.tolerance, x.start, x.stop)?;
        for (v, value) in &asked {
            value.set(&mut inst, v.value_reference)?;
        }
        inst.enter_initialization_mode()
    })();
    if let Err(e) = setup {
        return out.error(format!("fmi2SetupExperiment, a --set value or fmi2EnterInitializationMode failed: {e}"));
    }
    if let Err(e) = inst.exit_initialization_mode() {
        // An FMU may refuse Model Exchange at some parameters (ours:
        // piezo_stack's series mount); what it says is reported.
        return out.warn(format!(
            "fmi2ExitInitializationMode refuses Model Exchange at these parameters (the probe of this kind stops; give others with --set): {e}"
        ));
    }
    let init = (|| -> Result<(), FmiError> {
        event_iteration(&mut inst)?;
        inst.enter_continuous_time_mode()
    })();
    if let Err(e) = init {
        return out.error(format!("the event iteration or fmi2EnterContinuousTimeMode failed: {e}"));
    }
    out.ok("initialized; the event iteration settles; Continuous-Time Mode entered");
    out.step("Model Exchange: states, derivatives and indicators");
    let (mut xs, mut dx, mut nominals, mut z) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; nz]);
    let read = (|| -> Result<(), FmiError> {
        if n > 0 {
            inst.get_continuous_states(&mut xs)?;
            inst.get_nominals_of_continuous_states(&mut nominals)?;
            inst.get_derivatives(&mut dx)?;
        }
        if nz > 0 {
            inst.get_event_indicators(&mut z)?;
        }
        Ok(())
    })();
    if let Err(e) = read {
        return out.error(e.to_string());
    }
    let bad = |v: &[f64]| v.iter().position(|x| !x.is_finite());
    if let Some(i) = bad(&xs).or(bad(&dx)).or(bad(&z)) {
        return out.error(format!("a state, derivative or event indicator is not finite (entry {i})"));
    }
    if let Some(i) = nominals.iter().position(|v| !(*v > 0.0 && v.is_finite())) {
        out.error(format!("the nominal of state {i} is {}; nominals are positive", nominals[i]));
    }
    out.ok(format!("{n} states (ModelStructure/Derivatives), {nz} event indicators, all finite"));
    out.step("Model Exchange: integration steps");
    let dt = x.h / 10.0;
    let mut t = x.start;
    let mut events = 0;
    for _ in 0..10 {
        let stepped = (|| -> Result<bool, FmiError> {
            for (xi, di) in xs.iter_mut().zip(&dx) {
                *xi += dt * di;
            }
            t += dt;
            inst.set_time(t)?;
            if n > 0 {
                inst.set_continuous_states(&xs)?;
            }
            let (enter, terminate) = inst.completed_integrator_step(true)?;
            if enter {
                inst.enter_event_mode()?;
                event_iteration(&mut inst)?;
                inst.enter_continuous_time_mode()?;
                if n > 0 {
                    inst.get_continuous_states(&mut xs)?;
                }
            }
            if n > 0 {
                inst.get_derivatives(&mut dx)?;
            }
            Ok(enter && !terminate)
        })();
        match stepped {
            Ok(e) => events += e as u32,
            Err(e) => return out.error(format!("at t = {t} s: {e}")),
        }
        if let Some(i) = bad(&xs).or(bad(&dx)) {
            return out.error(format!("at t = {t} s a state or derivative is not finite (entry {i})"));
        }
    }
    out.ok(format!(
        "10 Euler steps to t = {t} s with fmi2CompletedIntegratorStep ({events} events asked for), all finite"
    ));
    out.step("Model Exchange: terminate");
    match inst.terminate() {
        Ok(()) => out.ok("fmi2Terminate works"),
        Err(e) => out.error(e.to_string()),
    }
}

/// fmi2NewDiscreteStates until no new discrete states are needed (at most 100 passes).
fn event_iteration(inst: &mut Instance) -> Result<(), FmiError> {
    for _ in 0..100 {
        let info = inst.new_discrete_states()?;
        if !info.new_discrete_states_needed || info.terminate_simulation {
            return Ok(());
        }
    }
    Err(FmiError {
        instance: inst.name().to_string(),
        function: "fmi2NewDiscreteStates",
        status: fmu::Status::Error,
        message: "the event iteration did not settle in 100 passes".into(),
    })
}

/// The mandatory functions, fmi2GetVersion and fmi2GetTypesPlatform.
fn symbols(fmu: &Fmu, out: &Out) {
    let mandatory = fmu::mandatory_functions(Interface::CoSimulation);
    let missing = fmu.missing_functions(&mandatory);
    if missing.is_empty() {
        out.ok(format!("all {} mandatory FMI 2.0 functions (common and Co-Simulation) are exported", mandatory.len()));
    } else {
        out.error(format!(
            "{} of the mandatory FMI 2.0 functions are not exported (the standard requires all, even unsupported ones returning fmi2Error): {}",
            missing.len(),
            missing.join(", ")
        ));
    }
    let (version, platform) = fmu.version_and_platform();
    match version.as_deref() {
        Some("2.0") => out.ok("fmi2GetVersion() = \"2.0\""),
        Some(v) => out.error(format!("fmi2GetVersion() = \"{v}\"; an FMI 2.0 binary returns \"2.0\"")),
        None => out.error("fmi2GetVersion is missing or returns NULL"),
    }
    match platform.as_deref() {
        Some("default") => out.ok("fmi2GetTypesPlatform() = \"default\""),
        Some(p) => out.error(format!("fmi2GetTypesPlatform() = \"{p}\"; the standard's types platform is \"default\"")),
        None => out.error("fmi2GetTypesPlatform is missing or returns NULL"),
    }
}

/// fmi2Instantiate with a wrong GUID must return NULL.
fn wrong_guid(fmu: &Fmu, out: &Out) {
    match fmu.instantiate_with_guid("probe_wrong_guid", false, "{00000000-0000-0000-0000-000000000000}-not-this-fmu") {
        Ok(inst) => {
            out.error("fmi2Instantiate accepted a wrong GUID: it must return NULL, so that a description of another build is not used with this binary");
            drop(inst);
        }
        Err(_) => out.ok("fmi2Instantiate with a wrong GUID returns NULL"),
    }
}

/// fmi2DoStep before initialization must be refused. False if the FMU
/// cannot be instantiated (the probe stops).
fn early_step(fmu: &Fmu, x: &Experiment, out: &Out) -> bool {
    match fmu.instantiate("probe_early_step", false) {
        Err(e) => {
            out.error(format!("fmi2Instantiate with the description's GUID failed: {e}"));
            false
        }
        Ok(mut inst) => {
            match inst.do_step(x.start, x.h, true) {
                Ok(StepResult::Ok) => out.error(
                    "fmi2DoStep returned fmi2OK on an instance that was never initialized; it must refuse (fmi2Error)",
                ),
                Ok(StepResult::Discard) => out.ok("fmi2DoStep before initialization is refused (fmi2Discard)"),
                Err(e) => out.ok(format!("fmi2DoStep before initialization is refused ({})", e.status)),
            }
            true
        }
    }
}

/// A `validate --set` value the probe cannot set.
#[derive(Debug, thiserror::Error)]
enum SetError {
    #[error(transparent)]
    Syntax(#[from] AssignmentError),
    #[error("--set {item}: the FMU has no variable '{name}'")]
    NoVariable { item: String, name: String },
    #[error("--set {item}: '{text}' is not a value of {name}")]
    NotAValue { item: String, text: String, name: String },
    #[error("--set {item}: {source}")]
    Value { item: String, source: ValueError },
}

/// The `validate --set` values ([`PROBE_SET_ENV`]), each read against its
/// variable.
fn asked_values(md: &ModelDescription) -> Result<Vec<(&ScalarVariable, StartValue)>, SetError> {
    let asked = std::env::var(PROBE_SET_ENV).unwrap_or_default();
    let mut values = Vec::new();
    for item in asked.lines().map(str::trim).filter(|l| !l.is_empty()) {
        let a = Assignment::parse("--set", "var=value", item)?;
        let Some(v) = md.variable(&a.target) else {
            return Err(SetError::NoVariable { item: item.to_string(), name: a.target });
        };
        match value::resolve(md, v, &Given::Text(&a.value)) {
            Ok(value) => values.push((v, value)),
            Err(ValueError::WrongType { .. }) => {
                return Err(SetError::NotAValue { item: item.to_string(), text: a.value, name: v.name.clone() });
            }
            Err(source) => return Err(SetError::Value { item: item.to_string(), source }),
        }
    }
    Ok(values)
}

/// A fresh instance with every parameter and input set (its start value, or
/// the `--set` value) in Initialization Mode, each read back. None if the
/// probe stops.
fn start_values(fmu: &Fmu, md: &ModelDescription, x: &Experiment, out: &Out) -> Option<Instance> {
    let mut inst = match fmu.instantiate("probe", false) {
        Ok(i) => i,
        Err(e) => {
            out.error(format!("fmi2Instantiate failed: {e}"));
            return None;
        }
    };
    if let Err(e) = inst.setup_experiment(x.tolerance, x.start, x.stop) {
        out.error(e.to_string());
        return None;
    }
    // --set: these values instead of the start values (set and read back alike).
    let asked = match asked_values(md) {
        Ok(a) => a,
        Err(e) => {
            out.error(e.to_string());
            return None;
        }
    };
    let mut settable: Vec<(&ScalarVariable, StartValue)> = md
        .model_variables
        .variables
        .iter()
        .filter(|v| fmu::settable_before_init(v))
        .filter(|v| !asked.iter().any(|(a, _)| a.name == v.name))
        .filter_map(|v| StartValue::declared(v).map(|s| (v, s)))
        .collect();
    if !asked.is_empty() {
        out.ok(format!(
            "--set: {}",
            asked.iter().map(|(v, x)| format!("{} = {x:?}", v.name)).collect::<Vec<_>>().join(", ")
        ));
    }
    settable.extend(asked);
    let mut set_ok = Vec::new();
    for (v, value) in &settable {
        match value.set(&mut inst, v.value_reference) {
            Ok(()) => set_ok.push((*v, value)),
            Err(e) => out.error(format!("setting {} to its start value {value:?} failed: {e}", v.name)),
        }
    }
    if let Err(e) = inst.enter_initialization_mode() {
        out.error(e.to_string());
        return None;
    }
    let mut round_trips = 0;
    for (v, value) in &set_ok {
        match value.get_like(&mut inst, v.value_reference) {
            Ok(got) if got == **value => round_trips += 1,
            Ok(got) => out.error(format!("{} was set to {value:?} and reads back as {got:?}", v.name)),
            Err(e) => out.error(format!("reading {} back failed: {e}", v.name)),
        }
    }
    if round_trips == set_ok.len() && set_ok.len() == settable.len() {
        out.ok(format!("the start values of {} parameters and inputs set and read back unchanged", round_trips));
    }
    Some(inst)
}

/// Leaves Initialization Mode and takes one step; the value references of
/// the Real variables, whose values after it must be finite. None if the
/// probe stops.
fn initialize_and_step(inst: &mut Instance, md: &ModelDescription, x: &Experiment, out: &Out) -> Option<Vec<u32>> {
    if let Err(e) = inst.exit_initialization_mode() {
        out.error(e.to_string());
        return None;
    }
    let (start, h) = (x.start, x.h);
    match inst.do_step(start, h, false) {
        Ok(StepResult::Ok) => out.ok(format!("initialized, and fmi2DoStep(t = {start}, h = {h}) returns fmi2OK")),
        Ok(StepResult::Discard) => {
            out.warn(format!("fmi2DoStep(t = {start}, h = {h}) was discarded: {}", inst.take_messages()));
            return None;
        }
        Err(e) => {
            out.error(e.to_string());
            return None;
        }
    }
    let real_vars: Vec<&ScalarVariable> =
        md.model_variables.variables.iter().filter(|v| matches!(v.kind, VariableKind::Real(_))).collect();
    let reals: Vec<u32> = real_vars.iter().map(|v| v.value_reference).collect();
    match all_reals(inst, &reals) {
        Err(e) => out.error(format!("fmi2GetReal of all Real variables after the step failed: {e}")),
        Ok(values) => {
            let bad: Vec<String> = real_vars
                .iter()
                .zip(&values)
                .filter(|(_, x)| !x.is_finite())
                .map(|(v, x)| format!("{} = {x}", v.name))
                .collect();
            if !bad.is_empty() {
                out.warn(format!("not finite after the first step: {}", bad.join(", ")));
            }
        }
    }
    Some(reals)
}

/// The variables a state round trip compares: every Real, Integer
/// (Enumeration) and Boolean, in that order, with their names.
struct StateVariables {
    reals: Vec<u32>,
    integers: Vec<u32>,
    booleans: Vec<u32>,
    names: Vec<String>,
}

impl StateVariables {
    fn of(md: &ModelDescription, reals: Vec<u32>) -> StateVariables {
        let of = |f: fn(&VariableKind) -> bool| -> Vec<&ScalarVariable> {
            md.model_variables.variables.iter().filter(|v| f(&v.kind)).collect()
        };
        let int_vars = of(|k| matches!(k, VariableKind::Integer(_) | VariableKind::Enumeration(_)));
        let bool_vars = of(|k| matches!(k, VariableKind::Boolean(_)));
        let names = of(|k| matches!(k, VariableKind::Real(_)))
            .iter()
            .chain(&int_vars)
            .chain(&bool_vars)
            .map(|v| v.name.clone())
            .collect();
        StateVariables {
            reals,
            integers: int_vars.iter().map(|v| v.value_reference).collect(),
            booleans: bool_vars.iter().map(|v| v.value_reference).collect(),
            names,
        }
    }

    /// [`ROUND_TRIP_STEPS`] steps from `t1`, every variable after each.
    fn steps(&self, inst: &mut Instance, t1: f64, h: f64) -> Result<Vec<Vec<f64>>, RoundTripError> {
        let mut rows = Vec::new();
        for k in 0..ROUND_TRIP_STEPS {
            let t = t1 + k as f64 * h;
            match inst.do_step(t, h, false)? {
                StepResult::Ok => {}
                StepResult::Discard => return Err(RoundTripError::Discarded { t }),
            }
            let mut row = all_reals(inst, &self.reals)?;
            let mut ints = vec![0; self.integers.len()];
            inst.get_integer(&self.integers, &mut ints)?;
            let mut bools = vec![false; self.booleans.len()];
            inst.get_boolean(&self.booleans, &mut bools)?;
            row.extend(ints.iter().map(|&i| i as f64));
            row.extend(bools.iter().map(|&b| b as u8 as f64));
            rows.push(row);
        }
        Ok(rows)
    }

    /// Where two runs of the steps differ, if they do.
    fn compare(&self, a: &[Vec<f64>], b: &[Vec<f64>], serialized: bool) -> Option<String> {
        let n_real = self.reals.len();
        let differ = a.iter().zip(b).filter(|(x, y)| !same_row(x, y, n_real, serialized)).count();
        let (k, (x, y)) = a.iter().zip(b).enumerate().find(|(_, (x, y))| !same_row(x, y, n_real, serialized))?;
        let i = x.iter().zip(y.iter()).position(|(p, q)| p.to_bits() != q.to_bits()).unwrap_or(0);
        Some(format!(
            "{differ} of {ROUND_TRIP_STEPS} steps differ; first at step {k}: {}: {} then {}",
            self.names.get(i).map_or("?", |n| n.as_str()),
            x[i],
            y[i]
        ))
    }
}

/// Why a state round trip failed.
#[derive(Debug, thiserror::Error)]
enum RoundTripError {
    #[error(transparent)]
    Fmi(#[from] FmiError),
    #[error("fmi2DoStep(t = {t}) was discarded")]
    Discarded { t: f64 },
    #[error("the steps from a restored state give other values than the same steps before ({0})")]
    Restored(String),
    #[error("the steps from a serialized and deserialized state give other values ({0})")]
    Deserialized(String),
}

/// The steps after fmi2SetFMUstate must repeat those after fmi2GetFMUstate
/// (and after a serialized and deserialized state, if the FMU can).
fn state_round_trips(
    inst: &mut Instance,
    cs: &CoSimulation,
    x: &Experiment,
    vars: &StateVariables,
    out: &Out,
) -> Result<(), RoundTripError> {
    let t1 = x.start + x.h;
    let mut state = inst.get_state()?;
    let first = vars.steps(inst, t1, x.h)?;
    inst.set_state(&state)?;
    let again = vars.steps(inst, t1, x.h)?;
    if let Some(d) = vars.compare(&first, &again, false) {
        return Err(RoundTripError::Restored(d));
    }
    out.ok(format!(
        "fmi2GetFMUstate / fmi2SetFMUstate: {ROUND_TRIP_STEPS} steps from the restored state repeat the same values"
    ));
    if cs.can_serialize_fmu_state == Some(true) {
        let bytes = inst.serialize_state(&state)?;
        let copy = inst.deserialize_state(&bytes)?;
        inst.set_state(&copy)?;
        let third = vars.steps(inst, t1, x.h)?;
        if let Some(d) = vars.compare(&first, &third, true) {
            return Err(RoundTripError::Deserialized(d));
        }
        out.ok(format!(
            "serialized state ({} bytes) deserializes and repeats the same {ROUND_TRIP_STEPS} steps (discrete variables exactly, Reals to 1e-9)",
            bytes.len()
        ));
    }
    inst.update_state(&mut state)?;
    Ok(())
}

/// Terminate, reset, a new initialization and a step.
fn terminate_and_reset(inst: &mut Instance, x: &Experiment, out: &Out) {
    let result = (|| -> Result<(), FmiError> {
        inst.terminate()?;
        inst.reset()?;
        inst.setup_experiment(x.tolerance, x.start, x.stop)?;
        inst.enter_initialization_mode()?;
        inst.exit_initialization_mode()?;
        inst.do_step(x.start, x.h, false)?;
        inst.terminate()?;
        Ok(())
    })();
    match result {
        Ok(()) => out.ok("fmi2Terminate, fmi2Reset, a new initialization and step work"),
        Err(e) => out.error(e.to_string()),
    }
}
