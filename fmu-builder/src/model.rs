//! What a unit implements: its declaration and its dynamics in ODE form.

use crate::declare::{Declarations, Real};
use crate::solver::Method;
use crate::values::Values;

/// Facts about a unit that do not depend on its parameters.
#[derive(Debug, Clone, Copy)]
pub struct ModelInfo {
    /// modelName and modelIdentifier: the crate's library name.
    pub name: &'static str,
    pub description: &'static str,
    pub version: &'static str,
    /// The unit's physics documentation (Markdown), put into the FMU's
    /// `documentation/index.html` with the generated variable table.
    pub documentation: &'static str,
    /// The integrator inside `fmi2DoStep`; ignored by units without states.
    pub method: Method,
    /// Default solver tolerances; declared as the parameters `rel_tol` and `abs_tol`.
    pub rel_tol: f64,
    pub abs_tol: f64,
    /// DefaultExperiment: stop time and communication step [s].
    pub stop_time: f64,
    pub step_size: f64,
    /// 1 when `output_derivative` gives first derivatives of some outputs.
    pub max_output_derivative_order: u32,
}

/// A unit's physics. The framework owns the FMI state machine, the values,
/// the integration inside `fmi2DoStep`, events, FMU state and logging.
///
/// Contract: the model struct holds handles and tables derived from the
/// parameters in `initialize`; it does not change during a simulation. All
/// that evolves lives in the continuous states `x` or in declared discrete
/// variables of `Values`, so that an FMU state is complete.
pub trait Model: Clone + Send + Sync + 'static {
    fn info() -> ModelInfo;

    /// Declares every variable and state; returns the model with its handles.
    fn declare(d: &mut Declarations) -> Self;

    /// Checks the parameters, computes the calculated parameters (written into
    /// `v`) and internal tables. Called when initialization values are read and
    /// on `fmi2ExitInitializationMode`. An `Err` names the parameter and says
    /// what is wrong ([`ModelError`]); it becomes `fmi2Error` with its message
    /// logged.
    fn initialize(&mut self, v: &mut Values) -> Result<(), ModelError>;

    /// Initial values of the continuous states (all zero unless set here).
    fn initial_state(&self, _v: &Values, _x: &mut [f64]) {}

    /// dx/dt. `v` holds the inputs at time `t` (interpolated within a step when
    /// the master gave input derivatives) and the discrete variables.
    fn derivatives(&self, _t: f64, _x: &[f64], _v: &Values, _dx: &mut [f64]) {}

    /// Outputs and locals at (t, x) from the inputs in `v`.
    fn outputs(&self, t: f64, x: &[f64], v: &mut Values);

    /// Event indicators (as many as declared); an event is a sign change.
    fn event_indicators(&self, _t: f64, _x: &[f64], _v: &Values, _z: &mut [f64]) {}

    /// The next time event strictly after `t`, if any.
    fn next_time_event(&self, _t: f64, _v: &Values) -> Option<f64> {
        None
    }

    /// Discrete update at an event (indicator crossing or time event): may
    /// change discrete variables and states. `Err` stops the step with fmi2Error.
    fn on_event(&self, _t: f64, _x: &mut [f64], _v: &mut Values) -> Result<(), ModelError> {
        Ok(())
    }

    /// First time derivative of an output, for fmi2GetRealOutputDerivatives.
    fn output_derivative(&self, _t: f64, _x: &[f64], _v: &Values, _output: Real) -> Option<f64> {
        None
    }

    /// First time derivatives of several outputs at once, for one
    /// fmi2GetRealOutputDerivatives: `out[k]` that of `outputs[k]` (the
    /// framework has checked that each is an output). `Err(output)`: the
    /// derivative of `output` is not available, and the call fails naming
    /// it. The default asks `output_derivative` for each; a unit whose
    /// derivatives all come from one evaluation of its model (full_vehicle,
    /// suspension) evaluates it once here, and answers `output_derivative`
    /// from the same code, so that the two agree bit for bit.
    fn output_derivatives(&self, t: f64, x: &[f64], v: &Values, outputs: &[Real], out: &mut [f64]) -> Result<(), Real> {
        for (o, &r) in out.iter_mut().zip(outputs) {
            *o = self.output_derivative(t, x, v, r).ok_or(r)?;
        }
        Ok(())
    }

    /// True when, at these parameters and discrete values, the unit is
    /// linear: every state's rate is affine in the states and the Real
    /// inputs, except integrals (an energy ledger's states), whose rates may
    /// be quadratic in them and which no rate reads; the rates do not depend
    /// on time, and the event indicators do not change. The rates may read
    /// the parameters and discrete variables (the stepper is built again
    /// after an event and when an Integer or Boolean input changes), but no
    /// Real variable that the unit computes itself, such as an output kept
    /// in the values, the probes cannot move it, unless it is declared held
    /// over the step (`Declarations::held`), which makes it a coordinate of
    /// the step like an input without a slope. The framework then
    /// takes every step without a time event exactly (`solver::linear`): no
    /// truncation error, no step control, a few matrix-vector products. It
    /// reads the matrices off `derivatives`, checks the claim at points of
    /// its own, and keeps the integrator (with a logged warning) when the
    /// check fails. False (the default) leaves every step to the integrator.
    /// The exact step costs about N²/2 multiply-adds per integral, N being
    /// the moving states plus twice the inputs read plus one: worth it for a
    /// few states and inputs, not for full_vehicle's 47.
    fn linear(&self, _v: &Values) -> bool {
        false
    }

    /// A step the unit takes itself, in closed form, in place of its
    /// integrator (Co-Simulation only: `fmi2DoStep`): from `t` towards
    /// `t_end`, with `x` the states at `t` and `v` the values there (inputs
    /// at `t`), each Real input on its line over the step (`lines`). The
    /// unit either leaves `x` untouched and returns [`ExactStep::Declined`]
    /// (the integrator takes the step, as without this method), or moves `x`
    /// to `t_end` ([`ExactStep::Reached`]), or to the first time an
    /// indicator crosses zero by the integrators' rule (`solver`, "Details":
    /// on the side after the crossing, where the indicator already has its
    /// new sign), [`ExactStep::Event`]: the framework calls `on_event` there
    /// and asks again for the rest of the step. It is asked at every part of
    /// a step without a time event in it, so it must locate every indicator
    /// that can cross in its part (or decline). Declined by default. Tests
    /// compare it with the integrator through `Runner::set_exact_steps`.
    fn exact_step(&self, _t: f64, _t_end: f64, _x: &mut [f64], _v: &Values, _lines: &InputLines) -> ExactStep {
        ExactStep::Declined
    }

    /// Largest internal step of the integrator [s] for these parameters
    /// (`f64::INFINITY`, the default: none). Read when the integrator is made,
    /// at the end of initialization, so it may depend on parameters, not on
    /// inputs or states.
    fn max_step(&self, _v: &Values) -> f64 {
        f64::INFINITY
    }

    /// Why the unit cannot run as Model Exchange at these parameters, if it
    /// cannot: a unit whose rates read what it computes per communication
    /// step (piezo_stack's series mount differentiates its force input over
    /// the step) has no meaning without the steps. `fmi2ExitInitializationMode`
    /// of a Model Exchange instance then returns fmi2Error with this reason.
    /// None (the default): the ODE, its indicators and its events are the
    /// unit's whole dynamics, and Model Exchange integrates them as
    /// `fmi2DoStep` does.
    fn model_exchange_refusal(&self, _v: &Values) -> Option<String> {
        None
    }

    /// Warnings about the parameter set, logged once at the end of
    /// initialization (e.g. a stack stiff enough to lock the suspension).
    fn warnings(&self, _v: &Values) -> Vec<String> {
        Vec::new()
    }
}

/// What [`Model::exact_step`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExactStep {
    /// Not taken, nothing changed: the integrator takes the step.
    Declined,
    /// The states are at `t_end`.
    Reached,
    /// The states are at `t` (after the start, at most `t_end`), where
    /// `indicator` crossed zero.
    Event { t: f64, indicator: usize },
}

/// The Real inputs over a step, as the framework gives them to
/// `derivatives`: held, or on the line of their value and slope
/// (fmi2SetRealInputDerivatives).
pub struct InputLines<'a> {
    pub(crate) value: &'a [f64],
    pub(crate) slope: &'a [f64],
    pub(crate) t_set: &'a [f64],
    /// Real value reference -> position in the three above.
    pub(crate) slot: &'a [Option<usize>],
    /// The values, for the held inputs.
    pub(crate) values: &'a Values,
}

impl InputLines<'_> {
    #[inline]
    fn slot_of(&self, r: Real) -> Option<usize> {
        self.slot.get(r.0 as usize).copied().flatten()
    }

    /// The slope of input `r` over the step: 0 when it is held (or `r` is
    /// not an input).
    #[inline]
    pub fn slope(&self, r: Real) -> f64 {
        self.slot_of(r).map_or(0.0, |s| self.slope[s])
    }

    /// Input `r` at time `t`, bit for bit what `derivatives` sees there.
    #[inline]
    pub fn at(&self, r: Real, t: f64) -> f64 {
        match self.slot_of(r) {
            Some(s) if self.slope[s] != 0.0 => self.value[s] + self.slope[s] * (t - self.t_set[s]),
            _ => self.values[r],
        }
    }
}

/// Why a unit refuses its parameters ([`Model::initialize`]) or an event
/// ([`Model::on_event`]). The framework returns it as `fmi2Error` with its
/// message logged (through `fmi2ExitInitializationMode`, `fmi2DoStep`, ...).
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A parameter outside the values the unit accepts, read as
    /// `name = value unit: range` (`unit` empty for none): e.g.
    /// `ModelError::out_of_range("m1", m1, "kg", "a mass must be positive and finite")`.
    #[error("{name} = {value}{}: {range}", SpacedUnit(unit))]
    ParameterOutOfRange { name: String, value: f64, unit: &'static str, range: String },
    /// Anything else, in words: a condition between parameters, a table
    /// that cannot be built. `From<String>` and `From<&str>` make one.
    #[error("{0}")]
    Rejected(String),
    /// An error of the unit's own type (a file it reads, its own checks),
    /// kept with its sources; its message is the unit's.
    #[error(transparent)]
    Other(Box<dyn std::error::Error + Send + Sync + 'static>),
}

impl ModelError {
    /// A [`ModelError::ParameterOutOfRange`].
    pub fn out_of_range(name: impl Into<String>, value: f64, unit: &'static str, range: impl Into<String>) -> Self {
        ModelError::ParameterOutOfRange { name: name.into(), value, unit, range: range.into() }
    }

    /// A [`ModelError::Other`] from the unit's own error.
    pub fn other(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        ModelError::Other(Box::new(e))
    }
}

impl From<String> for ModelError {
    fn from(why: String) -> Self {
        ModelError::Rejected(why)
    }
}

impl From<&str> for ModelError {
    fn from(why: &str) -> Self {
        ModelError::Rejected(why.to_string())
    }
}

/// A unit after a space in a message, or nothing for no unit.
pub(crate) struct SpacedUnit<'a>(pub(crate) &'a str);

impl std::fmt::Display for SpacedUnit<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.is_empty() {
            Ok(())
        } else {
            write!(f, " {}", self.0)
        }
    }
}
