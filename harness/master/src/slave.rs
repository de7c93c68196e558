//! What the master couples: a co-simulation slave. An FMU instance is the
//! one the harness runs, as a [`Unit`]: a Co-Simulation instance
//! (harness_host's `Instance`), or a Model Exchange instance stepped by the
//! harness's integrator ([`Integrating`]); a test may give the master
//! slaves of its own ([`crate::Master::with_slaves`]).

use crate::integrating::{Integrating, Joint};
use harness_host::fmu::{FmiError, FmuState, FmuState3, Instance, Instance3, StepResult};

/// The FMI 2.0 Co-Simulation calls the master makes, with FMI's meaning.
pub trait Slave: Send {
    /// A saved state (fmi2FMUstate).
    type State: Send;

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
    fn set_string(&mut self, vr: &[u32], values: &[&str]) -> Result<(), FmiError>;
    /// fmi2SetRealInputDerivatives (called only where canInterpolateInputs).
    fn set_real_input_derivatives(&mut self, vr: &[u32], order: &[i32], values: &[f64]) -> Result<(), FmiError>;
    fn do_step(&mut self, t: f64, h: f64, no_set_prior: bool) -> Result<StepResult, FmiError>;
    /// A new saved state (called only where canGetAndSetFMUstate).
    fn get_state(&mut self) -> Result<Self::State, FmiError>;
    /// Saves the current state into `state` (fmi2GetFMUstate on an existing one).
    fn update_state(&mut self, state: &mut Self::State) -> Result<(), FmiError>;
    fn set_state(&mut self, state: &Self::State) -> Result<(), FmiError>;
    fn terminate(&mut self) -> Result<(), FmiError>;
    /// The Model Exchange instance under this slave, for the one-ODE
    /// coupling (`one_ode.rs`); none for a Co-Simulation one.
    fn joint(&mut self) -> Option<&mut dyn Joint> {
        None
    }
}

impl Slave for Instance {
    type State = FmuState;

    fn name(&self) -> &str {
        Instance::name(self)
    }
    fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Result<(), FmiError> {
        Instance::setup_experiment(self, tolerance, start, stop)
    }
    fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        Instance::enter_initialization_mode(self)
    }
    fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        Instance::exit_initialization_mode(self)
    }
    #[inline]
    fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> Result<(), FmiError> {
        Instance::get_real(self, vr, out)
    }
    #[inline]
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<(), FmiError> {
        Instance::set_real(self, vr, values)
    }
    #[inline]
    fn get_integer(&mut self, vr: &[u32], out: &mut [i32]) -> Result<(), FmiError> {
        Instance::get_integer(self, vr, out)
    }
    #[inline]
    fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<(), FmiError> {
        Instance::set_integer(self, vr, values)
    }
    #[inline]
    fn get_boolean(&mut self, vr: &[u32], out: &mut [bool]) -> Result<(), FmiError> {
        Instance::get_boolean(self, vr, out)
    }
    #[inline]
    fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<(), FmiError> {
        Instance::set_boolean(self, vr, values)
    }
    fn set_string(&mut self, vr: &[u32], values: &[&str]) -> Result<(), FmiError> {
        Instance::set_string(self, vr, values)
    }
    #[inline]
    fn set_real_input_derivatives(&mut self, vr: &[u32], order: &[i32], values: &[f64]) -> Result<(), FmiError> {
        Instance::set_real_input_derivatives(self, vr, order, values)
    }
    #[inline]
    fn do_step(&mut self, t: f64, h: f64, no_set_prior: bool) -> Result<StepResult, FmiError> {
        Instance::do_step(self, t, h, no_set_prior)
    }
    fn get_state(&mut self) -> Result<FmuState, FmiError> {
        Instance::get_state(self)
    }
    fn update_state(&mut self, state: &mut FmuState) -> Result<(), FmiError> {
        Instance::update_state(self, state)
    }
    fn set_state(&mut self, state: &FmuState) -> Result<(), FmiError> {
        Instance::set_state(self, state)
    }
    fn terminate(&mut self) -> Result<(), FmiError> {
        Instance::terminate(self)
    }
}

/// An FMI 3.0 Co-Simulation instance, with the FMI 2.0 meaning of each call.
impl Slave for Instance3 {
    type State = FmuState3;

    fn name(&self) -> &str {
        Instance3::name(self)
    }
    fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Result<(), FmiError> {
        Instance3::setup_experiment(self, tolerance, start, stop)
    }
    fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        Instance3::enter_initialization_mode(self)
    }
    fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        Instance3::exit_initialization_mode(self)
    }
    #[inline]
    fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> Result<(), FmiError> {
        Instance3::get_real(self, vr, out)
    }
    #[inline]
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<(), FmiError> {
        Instance3::set_real(self, vr, values)
    }
    fn get_integer(&mut self, vr: &[u32], out: &mut [i32]) -> Result<(), FmiError> {
        Instance3::get_integer(self, vr, out)
    }
    fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<(), FmiError> {
        Instance3::set_integer(self, vr, values)
    }
    fn get_boolean(&mut self, vr: &[u32], out: &mut [bool]) -> Result<(), FmiError> {
        Instance3::get_boolean(self, vr, out)
    }
    fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<(), FmiError> {
        Instance3::set_boolean(self, vr, values)
    }
    fn set_string(&mut self, vr: &[u32], values: &[&str]) -> Result<(), FmiError> {
        Instance3::set_string(self, vr, values)
    }
    fn set_real_input_derivatives(&mut self, _vr: &[u32], _order: &[i32], _values: &[f64]) -> Result<(), FmiError> {
        Err(FmiError {
            instance: self.name().to_string(),
            function: "fmi3DoStep",
            status: harness_host::fmu::Status::Error,
            message: "FMI 3.0 Co-Simulation has no input derivatives; the inputs are held".into(),
        })
    }
    #[inline]
    fn do_step(&mut self, t: f64, h: f64, no_set_prior: bool) -> Result<StepResult, FmiError> {
        Instance3::do_step(self, t, h, no_set_prior)
    }
    fn get_state(&mut self) -> Result<FmuState3, FmiError> {
        Instance3::get_state(self)
    }
    fn update_state(&mut self, state: &mut FmuState3) -> Result<(), FmiError> {
        Instance3::update_state(self, state)
    }
    fn set_state(&mut self, state: &FmuState3) -> Result<(), FmiError> {
        Instance3::set_state(self, state)
    }
    fn terminate(&mut self) -> Result<(), FmiError> {
        Instance3::terminate(self)
    }
}

/// An instance of a scenario as the master runs it: one `match` per call
/// (the Co-Simulation path is the `Instance`'s own call after it).
pub enum Unit {
    CoSimulation(Instance),
    /// An FMI 3.0 Co-Simulation FMU.
    CoSimulation3(Instance3),
    ModelExchange(Box<Integrating>),
    /// An FMI 3.0 Model Exchange FMU.
    ModelExchange3(Box<Integrating<Instance3>>),
}

/// A saved state of a [`Unit`].
pub enum UnitState {
    V2(FmuState),
    V3(FmuState3),
}

macro_rules! each {
    ($self:ident, $s:ident => $e:expr) => {
        match $self {
            Unit::CoSimulation($s) => $e,
            Unit::CoSimulation3($s) => $e,
            Unit::ModelExchange(b) => {
                let $s: &mut Integrating = &mut **b;
                $e
            }
            Unit::ModelExchange3(b) => {
                let $s: &mut Integrating<Instance3> = &mut **b;
                $e
            }
        }
    };
}

fn wrong_state(name: &str, function: &'static str) -> FmiError {
    FmiError {
        instance: name.to_string(),
        function,
        status: harness_host::fmu::Status::Error,
        message: "the state is of another FMI version".into(),
    }
}

impl Slave for Unit {
    type State = UnitState;

    fn name(&self) -> &str {
        match self {
            Unit::CoSimulation(s) => Instance::name(s),
            Unit::CoSimulation3(s) => Instance3::name(s),
            Unit::ModelExchange(s) => Slave::name(&**s),
            Unit::ModelExchange3(s) => Slave::name(&**s),
        }
    }
    fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Result<(), FmiError> {
        each!(self, s => Slave::setup_experiment(s, tolerance, start, stop))
    }
    fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        each!(self, s => Slave::enter_initialization_mode(s))
    }
    fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        each!(self, s => Slave::exit_initialization_mode(s))
    }
    #[inline]
    fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> Result<(), FmiError> {
        each!(self, s => Slave::get_real(s, vr, out))
    }
    #[inline]
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<(), FmiError> {
        each!(self, s => Slave::set_real(s, vr, values))
    }
    #[inline]
    fn get_integer(&mut self, vr: &[u32], out: &mut [i32]) -> Result<(), FmiError> {
        each!(self, s => Slave::get_integer(s, vr, out))
    }
    #[inline]
    fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<(), FmiError> {
        each!(self, s => Slave::set_integer(s, vr, values))
    }
    #[inline]
    fn get_boolean(&mut self, vr: &[u32], out: &mut [bool]) -> Result<(), FmiError> {
        each!(self, s => Slave::get_boolean(s, vr, out))
    }
    #[inline]
    fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<(), FmiError> {
        each!(self, s => Slave::set_boolean(s, vr, values))
    }
    fn set_string(&mut self, vr: &[u32], values: &[&str]) -> Result<(), FmiError> {
        each!(self, s => Slave::set_string(s, vr, values))
    }
    #[inline]
    fn set_real_input_derivatives(&mut self, vr: &[u32], order: &[i32], values: &[f64]) -> Result<(), FmiError> {
        each!(self, s => Slave::set_real_input_derivatives(s, vr, order, values))
    }
    #[inline]
    fn do_step(&mut self, t: f64, h: f64, no_set_prior: bool) -> Result<StepResult, FmiError> {
        each!(self, s => Slave::do_step(s, t, h, no_set_prior))
    }
    fn get_state(&mut self) -> Result<UnitState, FmiError> {
        match self {
            Unit::CoSimulation(s) => s.get_state().map(UnitState::V2),
            Unit::CoSimulation3(s) => s.get_state().map(UnitState::V3),
            Unit::ModelExchange(s) => s.get_state().map(UnitState::V2),
            Unit::ModelExchange3(s) => s.get_state().map(UnitState::V2),
        }
    }
    fn update_state(&mut self, state: &mut UnitState) -> Result<(), FmiError> {
        match (self, state) {
            (Unit::CoSimulation(s), UnitState::V2(st)) => s.update_state(st),
            (Unit::CoSimulation3(s), UnitState::V3(st)) => s.update_state(st),
            (Unit::ModelExchange(s), UnitState::V2(st)) => s.update_state(st),
            (Unit::ModelExchange3(s), UnitState::V2(st)) => s.update_state(st),
            (u, _) => Err(wrong_state(u.name(), "fmi2GetFMUstate")),
        }
    }
    fn set_state(&mut self, state: &UnitState) -> Result<(), FmiError> {
        match (self, state) {
            (Unit::CoSimulation(s), UnitState::V2(st)) => s.set_state(st),
            (Unit::CoSimulation3(s), UnitState::V3(st)) => s.set_state(st),
            (Unit::ModelExchange(s), UnitState::V2(st)) => s.set_state(st),
            (Unit::ModelExchange3(s), UnitState::V2(st)) => s.set_state(st),
            (u, _) => Err(wrong_state(u.name(), "fmi2SetFMUstate")),
        }
    }
    fn terminate(&mut self) -> Result<(), FmiError> {
        each!(self, s => Slave::terminate(s))
    }
    fn joint(&mut self) -> Option<&mut dyn Joint> {
        match self {
            Unit::CoSimulation(_) | Unit::CoSimulation3(_) => None,
            Unit::ModelExchange(s) => Some(&mut **s),
            Unit::ModelExchange3(s) => Some(&mut **s),
        }
    }
}
