//! A Model Exchange FMU as a co-simulation slave: `do_step(t, h)` integrates
//! the FMU's ODE over [t, t+h] with the project's integrators
//! (fmu-builder's `solver`: Dormand-Prince 5(4) with its dense output and
//! event location), with FMI 2.0 ME's event handling (section 3.2.2 of the
//! standard), so that the master, the results and everything above run an
//! ME FMU as they run a Co-Simulation one.
//!
//! Over a step, in Continuous-Time Mode:
//! - the right-hand side at (t, x) is fmi2SetTime, fmi2SetContinuousStates,
//!   fmi2GetDerivatives; the event indicators at (t, x) are
//!   fmi2GetEventIndicators after the same two calls;
//! - the integrator advances to the end of the step or to the next time
//!   event (fmi2EventInfo's nextEventTime), whichever is first, and stops
//!   earlier at a state event: an indicator changing sign, located on the
//!   step's dense output (Illinois method; the time returned is within about
//!   1e-12 max(1, |t|) after the crossing);
//! - at every point where it stops, the accepted (t, x) is set and
//!   fmi2CompletedIntegratorStep called; a state event, a time event
//!   reached, or the FMU asking (enterEventMode) is handled in Event Mode:
//!   fmi2EnterEventMode, fmi2NewDiscreteStates until no new discrete states
//!   are needed, fmi2EnterContinuousTimeMode; the continuous states are
//!   read back (they may have been re-initialized, e.g. a bounce), the next
//!   time event taken, and the integrator restarted (a discontinuity).
//!
//! Inputs are held over the step, as for a Co-Simulation FMU that cannot
//! interpolate them (the master gives the value at t; see
//! [`harness_host::fmu::capabilities`]). Real inputs of continuous
//! variability are set directly (the integrator's cached f is dropped at
//! the next step); a discrete input (Integer, Boolean, String, or a Real
//! of discrete variability), which FMI 2.0 ME lets change only in Event
//! Mode, is compared with the FMU's value and, when it changed, set in an
//! event iteration of its own.
//!
//! Tolerances: relative `rel` = the instance's `tolerance` (scenario key),
//! else the DefaultExperiment's tolerance, else [`DEFAULT_TOLERANCE`];
//! absolute `rel` times the smallest of the states' nominals
//! (fmi2GetNominalsOfContinuousStates, 1 where the FMU gives none).
//!
//! Not done here: FMU states (the master's rollback and algebraic loops)
//! for ME, and terminateSimulation, which ends the run with an error
//! naming the time.

use fmu_builder::solver::{Advance, Integrator, Method, OdeSystem, Tolerances};
use harness_host::fmu::{EventInfo, FmiError, FmuState, Instance, Instance3, Status, StepResult};
use model_description::{Causality, ModelDescription, Variability, VariableKind};

/// The relative tolerance of an ME instance given none (DOPRI5's error per
/// step, RMS over the states, relative to rel max(|x|) + abs).
pub const DEFAULT_TOLERANCE: f64 = 1e-6;

/// Events handled within one communication step before the step is given
/// up as chattering (an FMU whose event iteration never settles in time).
const MAX_EVENTS_PER_STEP: u32 = 10_000;
/// Passes of fmi2NewDiscreteStates in one event iteration before giving up.
const MAX_EVENT_ITERATIONS: u32 = 1_000;

/// The calls the integration makes of a Model Exchange instance, with FMI
/// 2.0's names: FMI 2.0's `Instance` and FMI 3.0's `Instance3` (whose
/// fmi3UpdateDiscreteStates is `new_discrete_states`, its
/// fmi3GetContinuousStateDerivatives `get_derivatives`).
pub trait ModelExchangeFmu: Send {
    fn name(&self) -> &str;
    fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Result<(), FmiError>;
    fn enter_initialization_mode(&mut self) -> Result<(), FmiError>;
    fn exit_initialization_mode(&mut self) -> Result<(), FmiError>;
    fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> Result<(), FmiError>;
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<(), FmiError>;
    fn get_integer(&mut self, vr: &[u32], out: &mut [i32]) -> Result<(), FmiError>;
    fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<(), FmiError>;
    fn get_boolean(&mut self, vr: &[u32], out: &mut [bool]) -> Result<(), FmiError>;
    fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<(), FmiError>;
    fn get_string(&mut self, vr: &[u32]) -> Result<Vec<String>, FmiError>;
    fn set_string(&mut self, vr: &[u32], values: &[&str]) -> Result<(), FmiError>;
    fn enter_event_mode(&mut self) -> Result<(), FmiError>;
    fn new_discrete_states(&mut self) -> Result<EventInfo, FmiError>;
    fn enter_continuous_time_mode(&mut self) -> Result<(), FmiError>;
    fn completed_integrator_step(&mut self, no_set_prior: bool) -> Result<(bool, bool), FmiError>;
    fn set_time(&mut self, t: f64) -> Result<(), FmiError>;
    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), FmiError>;
    fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), FmiError>;
    fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), FmiError>;
    fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), FmiError>;
    fn get_nominals_of_continuous_states(&mut self, nominals: &mut [f64]) -> Result<(), FmiError>;
    fn terminate(&mut self) -> Result<(), FmiError>;
}

macro_rules! model_exchange_fmu {
    ($t:ty, $discrete:ident) => {
        impl ModelExchangeFmu for $t {
            fn name(&self) -> &str {
                <$t>::name(self)
            }
            fn setup_experiment(
                &mut self,
                tolerance: Option<f64>,
                start: f64,
                stop: Option<f64>,
            ) -> Result<(), FmiError> {
                <$t>::setup_experiment(self, tolerance, start, stop)
            }
            fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
                <$t>::enter_initialization_mode(self)
            }
            fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
                <$t>::exit_initialization_mode(self)
            }
            #[inline]
            fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> Result<(), FmiError> {
                <$t>::get_real(self, vr, out)
            }
            #[inline]
            fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<(), FmiError> {
                <$t>::set_real(self, vr, values)
            }
            fn get_integer(&mut self, vr: &[u32], out: &mut [i32]) -> Result<(), FmiError> {
                <$t>::get_integer(self, vr, out)
            }
            fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<(), FmiError> {
                <$t>::set_integer(self, vr, values)
            }
            fn get_boolean(&mut self, vr: &[u32], out: &mut [bool]) -> Result<(), FmiError> {
                <$t>::get_boolean(self, vr, out)
            }
            fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<(), FmiError> {
                <$t>::set_boolean(self, vr, values)
            }
            fn get_string(&mut self, vr: &[u32]) -> Result<Vec<String>, FmiError> {
                <$t>::get_string(self, vr)
            }
            fn set_string(&mut self, vr: &[u32], values: &[&str]) -> Result<(), FmiError> {
                <$t>::set_string(self, vr, values)
            }
            fn enter_event_mode(&mut self) -> Result<(), FmiError> {
                <$t>::enter_event_mode(self)
            }
            fn new_discrete_states(&mut self) -> Result<EventInfo, FmiError> {
                <$t>::$discrete(self)
            }
            fn enter_continuous_time_mode(&mut self) -> Result<(), FmiError> {
                <$t>::enter_continuous_time_mode(self)
            }
            fn completed_integrator_step(&mut self, no_set_prior: bool) -> Result<(bool, bool), FmiError> {
                <$t>::completed_integrator_step(self, no_set_prior)
            }
            #[inline]
            fn set_time(&mut self, t: f64) -> Result<(), FmiError> {
                <$t>::set_time(self, t)
            }
            #[inline]
            fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), FmiError> {
                <$t>::set_continuous_states(self, x)
            }
            fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), FmiError> {
                <$t>::get_continuous_states(self, x)
            }
            #[inline]
            fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), FmiError> {
                <$t>::get_derivatives(self, dx)
            }
            #[inline]
            fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), FmiError> {
                <$t>::get_event_indicators(self, z)
            }
            fn get_nominals_of_continuous_states(&mut self, nominals: &mut [f64]) -> Result<(), FmiError> {
                <$t>::get_nominals_of_continuous_states(self, nominals)
            }
            fn terminate(&mut self) -> Result<(), FmiError> {
                <$t>::terminate(self)
            }
        }
    };
}

model_exchange_fmu!(Instance, new_discrete_states);
model_exchange_fmu!(Instance3, update_discrete_states);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Instantiated or in Initialization Mode: calls pass through.
    Setup,
    /// Continuous-Time Mode between steps.
    Continuous,
    /// In Event Mode for the one-ODE coupling ([`Joint`]): inputs, discrete
    /// ones included, pass through.
    Event,
}

/// A Model Exchange instance stepped by the harness's integrator (FMI 2.0's
/// `Instance` by default, FMI 3.0's `Instance3`).
pub struct Integrating<F: ModelExchangeFmu = Instance> {
    inst: F,
    phase: Phase,
    /// Number of continuous states and of event indicators.
    n: usize,
    nz: usize,
    /// The states (at least one slot: an FMU without states integrates a
    /// dummy state of derivative 0, so that time and events still advance).
    x: Vec<f64>,
    nominals: Vec<f64>,
    integrator: Option<Integrator>,
    rel_tol: f64,
    t: f64,
    next_event: Option<f64>,
    /// An input changed since the last step: the integrator's cached f(t, x)
    /// is stale.
    inputs_changed: bool,
    /// Value references of discrete Real inputs, sorted (set in Event Mode).
    discrete_real_inputs: Vec<u32>,
    scratch_real: Vec<f64>,
    scratch_int: Vec<i32>,
    scratch_bool: Vec<bool>,
}

/// The right-hand side and the indicators through the FMU; the first FMI
/// error is kept (and NaN returned, which stops the integrator).
struct Rhs<'a, F: ModelExchangeFmu> {
    inst: &'a mut F,
    n: usize,
    err: Option<FmiError>,
}

impl<F: ModelExchangeFmu> Rhs<'_, F> {
    fn at(&mut self, t: f64, x: &[f64]) -> Result<(), FmiError> {
        self.inst.set_time(t)?;
        if self.n > 0 {
            self.inst.set_continuous_states(&x[..self.n])?;
        }
        Ok(())
    }
}

impl<F: ModelExchangeFmu> OdeSystem for Rhs<'_, F> {
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        if self.err.is_none() {
            if self.n == 0 {
                dx.fill(0.0);
                return;
            }
            match self.at(t, x).and_then(|_| self.inst.get_derivatives(&mut dx[..self.n])) {
                Ok(()) => return,
                Err(e) => self.err = Some(e),
            }
        }
        dx.fill(f64::NAN);
    }

    fn event_indicators(&mut self, t: f64, x: &[f64], z: &mut [f64]) {
        if z.is_empty() {
            return;
        }
        if self.err.is_none() {
            match self.at(t, x).and_then(|_| self.inst.get_event_indicators(z)) {
                Ok(()) => return,
                Err(e) => self.err = Some(e),
            }
        }
        // No sign: no event; the error stops the step after `advance`.
        z.fill(f64::NAN);
    }
}

impl<F: ModelExchangeFmu> Integrating<F> {
    /// Wraps an instance created as Model Exchange (`Fmu::load_as(..,
    /// Interface::ModelExchange)`); `tolerance` is the scenario's, if any.
    pub fn new(inst: F, md: &ModelDescription, tolerance: Option<f64>) -> Integrating<F> {
        let n = md.model_structure.derivatives.as_ref().map_or(0, |d| d.unknowns.len());
        let nz = md.number_of_event_indicators.unwrap_or(0) as usize;
        let rel_tol = tolerance
            .or_else(|| md.default_experiment.as_ref().and_then(|d| d.tolerance))
            .filter(|t| *t > 0.0 && t.is_finite())
            .unwrap_or(DEFAULT_TOLERANCE);
        let mut discrete_real_inputs: Vec<u32> = md
            .model_variables
            .variables
            .iter()
            .filter(|v| {
                v.causality == Causality::Input
                    && matches!(v.kind, VariableKind::Real(_))
                    && v.variability() == Variability::Discrete
            })
            .map(|v| v.value_reference)
            .collect();
        discrete_real_inputs.sort_unstable();
        Integrating {
            inst,
            phase: Phase::Setup,
            n,
            nz,
            x: vec![0.0; n.max(1)],
            nominals: vec![1.0; n],
            integrator: None,
            rel_tol,
            t: 0.0,
            next_event: None,
            inputs_changed: false,
            discrete_real_inputs,
            scratch_real: Vec::new(),
            scratch_int: Vec::new(),
            scratch_bool: Vec::new(),
        }
    }

    /// The instance (its name, messages; the ME calls for a test).
    pub fn instance(&mut self) -> &mut F {
        &mut self.inst
    }

    /// Steps taken and rejected by the integrator so far.
    pub fn counts(&self) -> (u64, u64) {
        self.integrator.as_ref().map_or((0, 0), |i| i.counts())
    }

    fn error(&self, function: &'static str, message: String) -> FmiError {
        FmiError { instance: self.inst.name().to_string(), function, status: Status::Error, message }
    }

    /// fmi2NewDiscreteStates until settled (the FMU in Event Mode), then
    /// Continuous-Time Mode, the states read back and the next time event.
    fn event_iteration(&mut self) -> Result<(), FmiError> {
        let mut passes = 0;
        let info = loop {
            let info = self.inst.new_discrete_states()?;
            if info.terminate_simulation {
                return Err(self.error(
                    "fmi2NewDiscreteStates",
                    format!("the FMU asked to terminate the simulation (terminateSimulation) at t = {} s", self.t),
                ));
            }
            if !info.new_discrete_states_needed {
                break info;
            }
            passes += 1;
            if passes >= MAX_EVENT_ITERATIONS {
                return Err(self.error(
                    "fmi2NewDiscreteStates",
                    format!("the event iteration at t = {} s did not settle in {MAX_EVENT_ITERATIONS} passes", self.t),
                ));
            }
        };
        self.inst.enter_continuous_time_mode()?;
        if self.n > 0 {
            self.inst.get_continuous_states(&mut self.x[..self.n])?;
            if info.nominals_changed {
                self.inst.get_nominals_of_continuous_states(&mut self.nominals)?;
            }
        }
        self.next_event = info.next_event_time;
        if let Some(i) = &mut self.integrator {
            i.restart();
        }
        Ok(())
    }

    /// An event at the current time: Event Mode, `inside` (e.g. setting a
    /// discrete input), the event iteration.
    fn event(&mut self, inside: impl FnOnce(&mut F) -> Result<(), FmiError>) -> Result<(), FmiError> {
        self.inst.enter_event_mode()?;
        inside(&mut self.inst)?;
        self.event_iteration()
    }

    fn tolerances(&self) -> Tolerances {
        let smallest = self.nominals.iter().copied().filter(|v| *v > 0.0 && v.is_finite()).fold(1.0, f64::min);
        Tolerances { rel: self.rel_tol, abs: self.rel_tol * smallest, max_step: f64::INFINITY }
    }
}

impl<F: ModelExchangeFmu> crate::Slave for Integrating<F> {
    type State = FmuState;

    fn name(&self) -> &str {
        self.inst.name()
    }

    fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Result<(), FmiError> {
        self.t = start;
        self.inst.setup_experiment(tolerance.or(Some(self.rel_tol)), start, stop)
    }

    fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        self.inst.enter_initialization_mode()
    }

    /// Leaves Initialization Mode, which FMI 2.0 ME leaves in Event Mode:
    /// the first event iteration, then Continuous-Time Mode.
    fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        self.inst.exit_initialization_mode()?;
        if self.n > 0 {
            self.inst.get_nominals_of_continuous_states(&mut self.nominals)?;
        }
        self.event_iteration()?;
        self.integrator = Some(Integrator::new(Method::DormandPrince, self.x.len(), self.nz, self.tolerances()));
        self.phase = Phase::Continuous;
        Ok(())
    }

    #[inline]
    fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> Result<(), FmiError> {
        self.inst.get_real(vr, out)
    }

    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<(), FmiError> {
        if self.phase != Phase::Continuous {
            return self.inst.set_real(vr, values);
        }
        self.inputs_changed = true;
        if self.discrete_real_inputs.is_empty()
            || !vr.iter().any(|v| self.discrete_real_inputs.binary_search(v).is_ok())
        {
            return self.inst.set_real(vr, values);
        }
        // Continuous ones now; discrete ones, where changed, in Event Mode.
        let mut cont = (Vec::new(), Vec::new());
        let mut disc = (Vec::new(), Vec::new());
        for (&r, &v) in vr.iter().zip(values) {
            let side = if self.discrete_real_inputs.binary_search(&r).is_ok() { &mut disc } else { &mut cont };
            side.0.push(r);
            side.1.push(v);
        }
        self.inst.set_real(&cont.0, &cont.1)?;
        self.scratch_real.resize(disc.0.len(), 0.0);
        self.inst.get_real(&disc.0, &mut self.scratch_real)?;
        if self.scratch_real.iter().zip(&disc.1).any(|(a, b)| a.to_bits() != b.to_bits()) {
            self.event(|i| i.set_real(&disc.0, &disc.1))?;
        }
        Ok(())
    }

    #[inline]
    fn get_integer(&mut self, vr: &[u32], out: &mut [i32]) -> Result<(), FmiError> {
        self.inst.get_integer(vr, out)
    }

    fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<(), FmiError> {
        if self.phase != Phase::Continuous {
            return self.inst.set_integer(vr, values);
        }
        self.scratch_int.resize(vr.len(), 0);
        self.inst.get_integer(vr, &mut self.scratch_int)?;
        if self.scratch_int != values {
            self.inputs_changed = true;
            self.event(|i| i.set_integer(vr, values))?;
        }
        Ok(())
    }

    #[inline]
    fn get_boolean(&mut self, vr: &[u32], out: &mut [bool]) -> Result<(), FmiError> {
        self.inst.get_boolean(vr, out)
    }

    fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<(), FmiError> {
        if self.phase != Phase::Continuous {
            return self.inst.set_boolean(vr, values);
        }
        self.scratch_bool.resize(vr.len(), false);
        let mut current = std::mem::take(&mut self.scratch_bool);
        let read = self.inst.get_boolean(vr, &mut current);
        let changed = current != values;
        self.scratch_bool = current;
        read?;
        if changed {
            self.inputs_changed = true;
            self.event(|i| i.set_boolean(vr, values))?;
        }
        Ok(())
    }

    fn set_string(&mut self, vr: &[u32], values: &[&str]) -> Result<(), FmiError> {
        if self.phase != Phase::Continuous {
            return self.inst.set_string(vr, values);
        }
        let current = self.inst.get_string(vr)?;
        if current.iter().zip(values).any(|(a, b)| a != b) {
            self.inputs_changed = true;
            self.event(|i| i.set_string(vr, values))?;
        }
        Ok(())
    }

    fn set_real_input_derivatives(&mut self, _vr: &[u32], _order: &[i32], _values: &[f64]) -> Result<(), FmiError> {
        Err(self.error(
            "fmi2SetRealInputDerivatives",
            "a Model Exchange instance holds its inputs over the step (no input derivatives)".into(),
        ))
    }

    fn do_step(&mut self, t: f64, h: f64, _no_set_prior: bool) -> Result<StepResult, FmiError> {
        if self.phase != Phase::Continuous {
            return Err(self.error("fmi2DoStep", "the Model Exchange instance is not initialized".into()));
        }
        let t_end = t + h;
        self.t = t;
        let mut integrator = self.integrator.take().expect("created at initialization");
        if std::mem::take(&mut self.inputs_changed) {
            integrator.inputs_changed();
        }
        let result = self.integrate(&mut integrator, t_end);
        self.integrator = Some(integrator);
        result.map(|_| StepResult::Ok)
    }

    fn get_state(&mut self) -> Result<FmuState, FmiError> {
        Err(self.no_states("fmi2GetFMUstate"))
    }
    fn update_state(&mut self, _state: &mut FmuState) -> Result<(), FmiError> {
        Err(self.no_states("fmi2GetFMUstate"))
    }
    fn set_state(&mut self, _state: &FmuState) -> Result<(), FmiError> {
        Err(self.no_states("fmi2SetFMUstate"))
    }

    fn terminate(&mut self) -> Result<(), FmiError> {
        self.inst.terminate()
    }

    fn joint(&mut self) -> Option<&mut dyn Joint> {
        Some(self)
    }
}

impl<F: ModelExchangeFmu> Integrating<F> {
    fn no_states(&self, function: &'static str) -> FmiError {
        self.error(function, "the harness does not save the state of a Model Exchange instance".into())
    }

    /// Integrates from `self.t` to `t_end` (see the module's documentation).
    fn integrate(&mut self, integrator: &mut Integrator, t_end: f64) -> Result<(), FmiError> {
        let mut events = 0u32;
        while self.t < t_end {
            let target = match self.next_event {
                Some(te) if te <= t_end => te.max(self.t),
                _ => t_end,
            };
            let mut rhs = Rhs { inst: &mut self.inst, n: self.n, err: None };
            let advanced = integrator.advance(&mut rhs, &mut self.t, &mut self.x, target);
            if let Some(e) = rhs.err {
                return Err(e);
            }
            let advanced = advanced.map_err(|e| {
                self.error("fmi2GetDerivatives", format!("the harness's integrator (Dormand-Prince 5(4)) failed: {e}"))
            })?;
            // The accepted point, and the FMU told the step is complete.
            self.inst.set_time(self.t)?;
            if self.n > 0 {
                self.inst.set_continuous_states(&self.x[..self.n])?;
            }
            let (step_event, terminate) = self.inst.completed_integrator_step(true)?;
            if terminate {
                return Err(self.error(
                    "fmi2CompletedIntegratorStep",
                    format!("the FMU asked to terminate the simulation (terminateSimulation) at t = {} s", self.t),
                ));
            }
            let time_event = self.next_event.is_some_and(|te| self.t >= te);
            if step_event || time_event || matches!(advanced, Advance::Event { .. }) {
                events += 1;
                if events > MAX_EVENTS_PER_STEP {
                    return Err(self.error(
                        "fmi2NewDiscreteStates",
                        format!(
                            "more than {MAX_EVENTS_PER_STEP} events in the step to t = {t_end} s (at t = {} s): the events chatter",
                            self.t
                        ),
                    ));
                }
                self.event(|_| Ok(()))?;
                integrator.restart();
            }
        }
        Ok(())
    }
}

/// What the one-ODE coupling (`one_ode.rs`) does with a Model Exchange
/// instance: its continuous states and indicators become a slice of the
/// master's, and the master's integrator and event iteration drive it
/// through these calls (the instance's own integrator stays unused).
pub trait Joint {
    /// Number of continuous states and of event indicators.
    fn sizes(&self) -> (usize, usize);
    /// The relative tolerance this instance asks for (see the module doc).
    fn tolerance(&self) -> f64;
    /// The states and their nominals as the last event iteration left them.
    fn states(&self) -> (&[f64], &[f64]);
    /// The next time event (nextEventTime) the last event iteration gave.
    fn next_event(&self) -> Option<f64>;
    /// fmi2SetTime and fmi2SetContinuousStates (`x`: this instance's slice).
    fn set_point(&mut self, t: f64, x: &[f64]) -> Result<(), FmiError>;
    fn derivatives(&mut self, dx: &mut [f64]) -> Result<(), FmiError>;
    fn event_indicators(&mut self, z: &mut [f64]) -> Result<(), FmiError>;
    /// fmi2CompletedIntegratorStep: whether the FMU asks for Event Mode
    /// (terminateSimulation is an error naming the time).
    fn completed_step(&mut self, t: f64) -> Result<bool, FmiError>;
    fn enter_event_mode(&mut self) -> Result<(), FmiError>;
    /// One fmi2NewDiscreteStates: whether another pass is needed
    /// (terminateSimulation is an error naming the time).
    fn new_discrete_states(&mut self, t: f64) -> Result<bool, FmiError>;
    /// fmi2EnterContinuousTimeMode; the states and nominals read back.
    fn enter_continuous_time_mode(&mut self) -> Result<(), FmiError>;
}

impl<F: ModelExchangeFmu> Joint for Integrating<F> {
    fn sizes(&self) -> (usize, usize) {
        (self.n, self.nz)
    }
    fn tolerance(&self) -> f64 {
        self.rel_tol
    }
    fn states(&self) -> (&[f64], &[f64]) {
        (&self.x[..self.n], &self.nominals)
    }
    fn next_event(&self) -> Option<f64> {
        self.next_event
    }
    #[inline]
    fn set_point(&mut self, t: f64, x: &[f64]) -> Result<(), FmiError> {
        self.inst.set_time(t)?;
        if self.n > 0 {
            self.inst.set_continuous_states(x)?;
        }
        Ok(())
    }
    #[inline]
    fn derivatives(&mut self, dx: &mut [f64]) -> Result<(), FmiError> {
        if self.n == 0 {
            return Ok(());
        }
        self.inst.get_derivatives(dx)
    }
    #[inline]
    fn event_indicators(&mut self, z: &mut [f64]) -> Result<(), FmiError> {
        if self.nz == 0 {
            return Ok(());
        }
        self.inst.get_event_indicators(z)
    }
    fn completed_step(&mut self, t: f64) -> Result<bool, FmiError> {
        let (event, terminate) = self.inst.completed_integrator_step(true)?;
        if terminate {
            return Err(self.error(
                "fmi2CompletedIntegratorStep",
                format!("the FMU asked to terminate the simulation (terminateSimulation) at t = {t} s"),
            ));
        }
        Ok(event)
    }
    fn enter_event_mode(&mut self) -> Result<(), FmiError> {
        self.inst.enter_event_mode()?;
        self.phase = Phase::Event;
        Ok(())
    }
    fn new_discrete_states(&mut self, t: f64) -> Result<bool, FmiError> {
        let info = self.inst.new_discrete_states()?;
        if info.terminate_simulation {
            return Err(self.error(
                "fmi2NewDiscreteStates",
                format!("the FMU asked to terminate the simulation (terminateSimulation) at t = {t} s"),
            ));
        }
        self.next_event = info.next_event_time;
        Ok(info.new_discrete_states_needed)
    }
    fn enter_continuous_time_mode(&mut self) -> Result<(), FmiError> {
        self.inst.enter_continuous_time_mode()?;
        self.phase = Phase::Continuous;
        if self.n > 0 {
            self.inst.get_continuous_states(&mut self.x[..self.n])?;
            self.inst.get_nominals_of_continuous_states(&mut self.nominals)?;
        }
        Ok(())
    }
}
