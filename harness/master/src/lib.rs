//! The master algorithms: Jacobi, Gauss-Seidel and an energy-driven adaptive
//! macro step, over the connections of a scenario.
//!
//! At a communication point every output that another instance reads is in
//! the signal table. A step:
//! - Jacobi: every instance gets its inputs from the table (values at t), steps
//!   to t+h, then publishes its outputs.
//! - Gauss-Seidel: instances step one after another in an order derived from
//!   the connections and the declared direct dependencies; each takes the
//!   newest values (t+h from those already stepped, t from the others).
//!
//! Then, for the instances with direct feedthrough, inputs are set and outputs
//! read again in topological order, so that the table at t+h is consistent.
//! With `extrapolate_inputs`, an input's slope (u(t) - u(t - h_prev)) / h_prev
//! is given through fmi2SetRealInputDerivatives where the FMU can interpolate.
//!
//! The FMI calls of a step, without algebraic loops: an instance's outputs
//! and observed values (recorded, bonds', ledgers') are one get per value
//! kind, at its last read of the step (`node::AfterStep`: after its step
//! without feedthrough, else in the propagation); a feedthrough instance's
//! outputs are read after its step as well only when some instance reads
//! them before the propagation publishes them again. A Real input that
//! holds its value already (the propagation set it) is not set again before
//! its slopes: fmi2SetRealInputDerivatives gives it its value, time and
//! slope anew. With loops, and in the one ODE, every instance publishes
//! after its step and the observed values are read apart after it.
//!
//! Adaptive: after each step the energy each side of every power bond saw over
//! the step is compared; the defect, relative to the energy the bond carried,
//! drives the next step size (the ECCO idea of Sadjina et al. 2017), and a
//! step with too large a defect is rolled back from saved FMU states.
//!
//! An instance that answers fmi2Discard makes the master restore every FMU
//! and retry with half the step, if every FMU can get and set its state;
//! otherwise the run stops, naming who discarded and who cannot restore.
//! Fixed steps save the states every CHECKPOINT_STEPS steps: the restore goes
//! back there and repeats the steps since (`Master::roll_back`).
//!
//! Algebraic loops: connections and declared direct dependencies may close a
//! loop at the variable level (an output depending directly on an input fed,
//! through other feedthrough instances, by that output). Each loop is found
//! (strongly connected components of the variable graph; loops sharing an
//! instance are solved together) and named. It is solved at every
//! communication point, and at initialization, by fixed-point iteration:
//! the loop's members (in Gauss-Seidel order) take their inputs from the
//! table and publish their outputs, sweep after sweep, until every signal
//! they publish changes by at most 1e-10 relative + 1e-14 absolute (at most
//! 100 sweeps; otherwise the run stops naming the loop and the last change).
//! The trial inputs of the sweeps are set into the FMUs; so that nothing an
//! FMU does with them (latched inputs, discrete updates, counters) remains,
//! each member's state is saved before the sweeps and restored after, and
//! the converged inputs are set once more. This is why a loop needs every
//! member to have canGetAndSetFMUstate; if one has not, the scenario is
//! refused with a message naming it.
//!
//! Why the fixed point at the communication points makes the macro step
//! consistent, without iterating the step itself: with held inputs (or
//! inputs extrapolated from past communication points) an instance's inputs
//! over [t, t+h] are functions of the table at t (and before) only. The
//! table at t satisfies the loop's equations, so every member integrates
//! from a consistent point, exactly as a non-loop Jacobi coupling does;
//! the coupling error is the usual one of holding inputs (O(h)), not an
//! inconsistency. At t+h the loop is solved again before anything reads the
//! table, so recorded values, bond energies and the next step's inputs all
//! satisfy the loop's equations. Jacobi needs nothing more. Gauss-Seidel
//! would break this: a member stepped after a loop-mate would take the
//! mate's output evaluated with its new state and its *old* input, a value
//! of no consistent point. So loop members do not publish when they step;
//! when the last member of a loop has stepped the loop is solved at t+h
//! (with the newest values of the instances stepped before), and only then
//! do instances later in the order read it. Within a loop, Gauss-Seidel is
//! thus Jacobi from the consistent point at t. Iterating the macro step
//! (inputs at t+h fed back into a redone step) would make the step an
//! implicit one, a different scheme, not a consistency repair.
//!
//! Scenarios without loops take none of these paths: no extra FMI call and
//! no allocation per step.

use crate::energy::product_integral;
use crate::energy::BondPort;
use crate::loops::solve_loop;
use crate::loops::AlgebraicLoop;
use crate::loops::Propagate;
use crate::node::AfterStep;
use crate::node::Node;
use crate::values::FmiValue;
use crate::values::Signals;
use harness_host::fmu::StepResult;
use harness_host::fmu::{FmiError, LoadError};
use harness_host::fmu::{FmiVersion, Interface};
use harness_system::scenario::Scenario;
use harness_system::scenario::StartValue;
use harness_system::scenario::{Algorithm, Port};
use model_description::BaseType;

mod build;
mod energy;
mod graph;
mod integrating;
mod loops;
mod node;
mod observer;
mod one_ode;
mod result;
mod run;
mod slave;
mod values;

pub use graph::{algebraic_loops, find_algebraic_loop};
pub use integrating::{Integrating, ModelExchangeFmu, DEFAULT_TOLERANCE};
pub use loops::LOOP_MAX_ITERATIONS;
pub use observer::Observer;
pub use result::RunResult;
pub use slave::{Slave, Unit, UnitState};

#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    /// An FMU's call failed.
    #[error(transparent)]
    Fmi(#[from] FmiError),
    /// An instance's FMU could not be loaded (extracted, its binary opened).
    #[error("{}: instances.{instance}.fmu: {source}", .scenario.display())]
    Load { scenario: std::path::PathBuf, instance: String, source: Box<LoadError> },
    /// The observer could not take a row (results.csv could not be written).
    #[error("writing the results at t = {t} s: {source}")]
    Results { t: f64, source: std::io::Error },
    /// What the master itself found: a coupling it cannot run, a step it
    /// cannot take, a limit reached. The message says what and where.
    #[error("{0}")]
    Coupling(String),
}

/// Fixed steps between two saves of every FMU's state for a rollback.
const CHECKPOINT_STEPS: usize = 32;

/// Where a rollback restarts from: the signal table and the observed values
/// when the FMU states were saved, and the steps taken since (start, size,
/// the size of the step before, which the inputs' extrapolation uses).
struct Checkpoint {
    sig: Signals,
    obs: Vec<f64>,
    since: Vec<(f64, f64, f64)>,
}

/// How the instances take each other's outputs within a macro step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Coupling {
    /// All from the table at t, stepped together.
    Jacobi,
    /// In order, each from the newest values (the adaptive step couples so too).
    GaussSeidel,
    /// Every instance's states in one ODE (`one_ode.rs`).
    OneOde,
}

impl Coupling {
    fn of(algorithm: Algorithm) -> Coupling {
        match algorithm {
            Algorithm::Jacobi => Coupling::Jacobi,
            Algorithm::GaussSeidel | Algorithm::Adaptive => Coupling::GaussSeidel,
            Algorithm::OneOde => Coupling::OneOde,
        }
    }
}

/// The coupled system of a scenario, instantiated and ready to run.
pub struct Master<'s, S: Slave = Unit> {
    scenario: &'s Scenario,
    nodes: Vec<Node<S>>,
    gs_order: Vec<usize>,
    feedthrough_order: Vec<usize>,
    sig: Signals,
    /// The signals at the start of the current step (Gauss-Seidel interpolation).
    sig_start: Signals,
    /// Observed values, one slot per observed port.
    obs: Vec<f64>,
    record_slots: Vec<usize>,
    /// The recorded columns are the first observed slots, in order (a row
    /// is then `obs[..record_slots.len()]`, not a copy).
    record_in_order: bool,
    /// A step reads the observed values with the outputs (`Node::after_step`):
    /// no algebraic loops and not the one ODE. Otherwise they are read apart
    /// after each step (`Master::observe`).
    observe_in_step: bool,
    /// Per bond: effort a, flow a, effort b, flow b.
    bond_ports: Vec<[BondPort; 4]>,
    /// Per instance: the bond ports that are its inputs, as (bond, port,
    /// position among its Real inputs).
    held_ports: Vec<Vec<(usize, usize, usize)>>,
    /// The observed slots of the bond ports that are not held inputs (an
    /// output's energy takes its value at both ends of the step).
    bond_observed: Vec<usize>,
    /// Observed values at the start of the current step (those of
    /// `bond_observed` only).
    obs_prev: Vec<f64>,
    ledger_slots: Vec<LedgerSlots>,
    /// Algebraic loops, and the feedthrough propagation with them (used only
    /// when there are loops).
    loops: Vec<AlgebraicLoop>,
    propagation: Vec<Propagate>,
    loop_solves: u64,
    loop_iterations: u64,
    loop_max_iterations: u64,
    /// The instance whose fmi2Discard ended the last step.
    discarded_by: Option<usize>,
    /// The value each parameter connection set, in the scenario's order.
    parameter_values: Vec<StartValue>,
    /// The joint integration of `algorithm = "one-ode"`.
    one_ode: Option<one_ode::OneOde>,
}

/// Reads one variable of one instance and sets it as another's (a parameter
/// connection); returns the value copied.
fn copy_value<T: FmiValue, S: Slave>(nodes: &mut [Node<S>], from: &Port, to: &Port) -> Result<T, FmiError> {
    let mut v = [T::default()];
    T::get(&mut nodes[from.instance].inst, &[from.vr], &mut v)?;
    T::set(&mut nodes[to.instance].inst, &[to.vr], &v)?;
    Ok(v[0])
}

/// An instance's ledger: its name, and the observed slots of what is
/// injected, stored and dissipated.
struct LedgerSlots {
    name: String,
    injected: Vec<usize>,
    stored: Vec<usize>,
    dissipated: Vec<usize>,
}

impl<'s> Master<'s> {
    /// Instantiates every FMU, sets start values and parameter connections,
    /// initializes, and fills the signal table at the start time.
    pub fn new(scenario: &'s Scenario) -> Result<Self, MasterError> {
        Master::build(scenario, |spec| {
            let fmu = loaded_fmu(scenario, spec)?;
            if fmu.fmi_version() == FmiVersion::V3 {
                let inst = fmu.instantiate3(&spec.name, false)?;
                return Ok(match fmu.interface {
                    Interface::CoSimulation => Unit::CoSimulation3(inst),
                    Interface::ModelExchange => {
                        Unit::ModelExchange3(Box::new(Integrating::new(inst, &fmu.description, spec.tolerance)))
                    }
                });
            }
            let inst = fmu.instantiate(&spec.name, false)?;
            Ok(match fmu.interface {
                Interface::CoSimulation => Unit::CoSimulation(inst),
                Interface::ModelExchange => {
                    Unit::ModelExchange(Box::new(Integrating::new(inst, &fmu.description, spec.tolerance)))
                }
            })
        })
    }
}

/// Loads every instance's FMU (extracts it, opens its binary), as
/// [`Master::new`] does, for a caller that refuses a scenario whose FMUs
/// cannot be loaded before it writes or runs anything. Loaded once: the
/// master then takes the same `Fmu`s.
pub fn load_fmus(scenario: &Scenario) -> Result<(), MasterError> {
    for spec in &scenario.instances {
        loaded_fmu(scenario, spec)?;
    }
    Ok(())
}

/// The instance's FMU with its binary loaded, or the error naming its entry.
fn loaded_fmu<'a>(
    scenario: &Scenario,
    spec: &'a harness_system::scenario::Instance,
) -> Result<&'a harness_host::fmu::Fmu, MasterError> {
    spec.fmu.loaded().map_err(|source| MasterError::Load {
        scenario: scenario.path.clone(),
        instance: spec.name.clone(),
        source: Box::new(source),
    })
}

impl<'s, S: Slave> Master<'s, S> {
    /// Like [`Master::new`] with the given slaves, one per scenario
    /// instance and in its order, instead of instances of the FMUs: what
    /// the scenario declares of each (capabilities, variables, direct
    /// dependencies) is taken as the slave's.
    pub fn with_slaves(scenario: &'s Scenario, slaves: Vec<S>) -> Result<Self, MasterError> {
        if slaves.len() != scenario.instances.len() {
            return Err(MasterError::Coupling(format!(
                "{}: {} slaves for {} instances",
                scenario.path.display(),
                slaves.len(),
                scenario.instances.len()
            )));
        }
        let mut slaves = slaves.into_iter();
        Master::build(scenario, |_| Ok(slaves.next().expect("one slave per instance")))
    }

    fn initialize(&mut self) -> Result<(), MasterError> {
        let s = self.scenario;
        let e = &s.experiment;
        for (i, spec) in s.instances.iter().enumerate() {
            let inst = &mut self.nodes[i].inst;
            for (p, v) in &spec.starts {
                match v {
                    StartValue::Real(x) => inst.set_real(&[p.vr], &[*x])?,
                    StartValue::Integer(x) => inst.set_integer(&[p.vr], &[*x])?,
                    StartValue::Boolean(x) => inst.set_boolean(&[p.vr], &[*x])?,
                    StartValue::String(x) => inst.set_string(&[p.vr], &[x.as_str()])?,
                }
            }
            inst.setup_experiment(None, e.start, Some(e.stop))?;
            inst.enter_initialization_mode()?;
        }
        self.apply_inputs(e.start)?;
        // Parameter connections, in file order: a calculated parameter is read
        // in initialization mode and set as the other's parameter.
        for c in &s.parameter_connections {
            let nodes = &mut self.nodes;
            let value = match c.from.ty {
                BaseType::Real => StartValue::Real(copy_value::<f64, S>(nodes, &c.from, &c.to)?),
                BaseType::Integer => StartValue::Integer(copy_value::<i32, S>(nodes, &c.from, &c.to)?),
                BaseType::Boolean => StartValue::Boolean(copy_value::<bool, S>(nodes, &c.from, &c.to)?),
                BaseType::String => {
                    return Err(MasterError::Coupling(format!(
                        "{}: String parameter connections are not supported",
                        c.text
                    )))
                }
            };
            self.parameter_values.push(value);
        }
        // Initial values along the connections, in order, before exit; a
        // loop is solved where its last member comes (no FMU states here:
        // not every FMU gives one in initialization mode).
        for k in 0..self.gs_order.len() {
            let i = self.gs_order[k];
            let n = &mut self.nodes[i];
            match n.in_loop {
                None => {
                    n.exchange_in(&self.sig)?;
                    n.publish(&mut self.sig)?;
                }
                Some(l) if self.loops[l].last_gs == k => self.solve(l, e.start, false)?,
                Some(_) => {}
            }
        }
        for n in &mut self.nodes {
            n.inst.exit_initialization_mode()?;
        }
        self.propagate_all(e.start)?;
        for n in &mut self.nodes {
            n.exchange_in(&self.sig)?;
            n.remember_inputs();
        }
        Ok(())
    }

    /// Every instance publishes; then feedthrough instances take their new
    /// inputs and publish again, in order.
    fn propagate_all(&mut self, t: f64) -> Result<(), MasterError> {
        for &i in &self.gs_order {
            self.nodes[i].publish(&mut self.sig)?;
        }
        self.propagate_feedthrough(t)
    }

    /// Feedthrough instances take their new inputs and publish, in order;
    /// loops are solved (at time `t`) in their place.
    fn propagate_feedthrough(&mut self, t: f64) -> Result<(), MasterError> {
        if self.loops.is_empty() {
            for &i in &self.feedthrough_order {
                let n = &mut self.nodes[i];
                n.exchange_in(&self.sig)?;
                if self.observe_in_step {
                    n.publish_observe(&mut self.sig, &mut self.obs)?;
                } else {
                    n.publish(&mut self.sig)?;
                }
            }
            return Ok(());
        }
        for k in 0..self.propagation.len() {
            match self.propagation[k] {
                Propagate::One(i) => {
                    let n = &mut self.nodes[i];
                    n.exchange_in(&self.sig)?;
                    n.publish(&mut self.sig)?;
                }
                Propagate::Loop(l) => self.solve(l, t, true)?,
            }
        }
        Ok(())
    }

    /// Solves loop `l` at time `t` by fixed-point iteration, and counts.
    fn solve(&mut self, l: usize, t: f64, use_state: bool) -> Result<(), MasterError> {
        let sweeps = solve_loop(&mut self.nodes, &mut self.sig, &mut self.loops[l], t, use_state)? as u64;
        self.loop_solves += 1;
        self.loop_iterations += sweeps;
        self.loop_max_iterations = self.loop_max_iterations.max(sweeps);
        Ok(())
    }

    fn observe(&mut self) -> Result<(), MasterError> {
        for n in &mut self.nodes {
            n.observe(&mut self.obs)?;
        }
        Ok(())
    }

    /// The observed values after a step: read in it already where
    /// `observe_in_step`, else now.
    fn observe_after_step(&mut self) -> Result<(), MasterError> {
        if self.observe_in_step {
            return Ok(());
        }
        self.observe()
    }

    /// Notes what the bond inputs of node `n` hold during this step.
    fn hold_bond_inputs(&mut self, n: usize) {
        let node = &self.nodes[n];
        for &(b, j, k) in &self.held_ports[n] {
            let p = &mut self.bond_ports[b][j];
            p.held = node.inputs.real.buf[k];
            p.slope = if node.slopes_applied { node.real_in.slope[k] } else { 0.0 };
        }
    }

    /// Notes the observed values the bonds' energies take at the start of
    /// the step.
    fn note_step_start(&mut self) {
        for &k in &self.bond_observed {
            self.obs_prev[k] = self.obs[k];
        }
    }

    /// Node `i` has stepped: what it publishes (and observes) now.
    fn read_after_step(&mut self, i: usize) -> Result<(), FmiError> {
        let n = &mut self.nodes[i];
        if !self.observe_in_step {
            return n.publish(&mut self.sig);
        }
        match n.after_step {
            AfterStep::PublishObserve => n.publish_observe(&mut self.sig, &mut self.obs),
            AfterStep::Publish => n.publish(&mut self.sig),
            AfterStep::Nothing => Ok(()),
        }
    }

    /// Energy into each side of every bond over the step just taken, from what
    /// each side saw: its own outputs varying linearly from the start to the
    /// end of the step, its inputs as the master held (or extrapolated) them.
    fn bond_energies(&self, h: f64, out: &mut Vec<(f64, f64)>) {
        let ends = |p: &BondPort| match p.input {
            Some(_) => (p.held, p.held + p.slope * h),
            None => (self.obs_prev[p.obs], self.obs[p.obs]),
        };
        let energies = self.scenario.bonds.iter().zip(&self.bond_ports).map(|(b, ports)| {
            let side = |e: &BondPort, f: &BondPort, sign: f64| {
                let ((e0, e1), (f0, f1)) = (ends(e), ends(f));
                sign * h * product_integral(e0, e1, f0, f1)
            };
            (side(&ports[0], &ports[1], b.a.sign), side(&ports[2], &ports[3], b.b.sign))
        });
        out.clear();
        out.extend(energies);
    }

    /// One macro step with the scenario's coupling.
    fn step(&mut self, t: f64, h: f64, h_prev: f64, coupling: Coupling) -> Result<StepResult, MasterError> {
        let stepped = match coupling {
            Coupling::Jacobi => self.step_jacobi(t, h, h_prev)?,
            Coupling::GaussSeidel => self.step_gauss_seidel(t, h, h_prev)?,
            Coupling::OneOde => {
                // Ends with every instance at t+h and the signals propagated.
                self.step_one_ode(t, h)?;
                return Ok(StepResult::Ok);
            }
        };
        if stepped == StepResult::Discard {
            return Ok(StepResult::Discard);
        }
        self.propagate_feedthrough(t + h)?;
        Ok(StepResult::Ok)
    }

    /// Jacobi: every instance takes its inputs at t, all step (on threads
    /// with `experiment.parallel`), then all publish.
    fn step_jacobi(&mut self, t: f64, h: f64, h_prev: f64) -> Result<StepResult, MasterError> {
        let extrapolate = self.scenario.experiment.extrapolate_inputs;
        for k in 0..self.nodes.len() {
            self.nodes[k].exchange_in_jacobi(&self.sig, h_prev, extrapolate)?;
            self.hold_bond_inputs(k);
        }
        let discarded = if self.scenario.experiment.parallel {
            let results: Vec<Result<StepResult, FmiError>> = std::thread::scope(|sc| {
                let handles: Vec<_> =
                    self.nodes.iter_mut().map(|n| sc.spawn(move || n.inst.do_step(t, h, false))).collect();
                handles.into_iter().map(|h| h.join().expect("a stepping thread panicked")).collect()
            });
            let mut d = false;
            for (k, r) in results.into_iter().enumerate() {
                if r? == StepResult::Discard && !d {
                    d = true;
                    self.discarded_by = Some(k);
                }
            }
            d
        } else {
            let mut d = false;
            for (k, n) in self.nodes.iter_mut().enumerate() {
                if n.inst.do_step(t, h, false)? == StepResult::Discard && !d {
                    d = true;
                    self.discarded_by = Some(k);
                }
            }
            d
        };
        if discarded {
            return Ok(StepResult::Discard);
        }
        for k in 0..self.nodes.len() {
            self.read_after_step(k)?;
            self.nodes[k].remember_inputs();
        }
        Ok(StepResult::Ok)
    }

    /// Gauss-Seidel: instances step in order, each taking the newest values;
    /// a loop is solved at t+h once its last member has stepped.
    fn step_gauss_seidel(&mut self, t: f64, h: f64, h_prev: f64) -> Result<StepResult, MasterError> {
        let extrapolate = self.scenario.experiment.extrapolate_inputs;
        self.sig_start.clone_from(&self.sig);
        for k in 0..self.gs_order.len() {
            let i = self.gs_order[k];
            let n = &mut self.nodes[i];
            n.exchange_in_gauss_seidel(&self.sig_start, &self.sig, h, h_prev, extrapolate)?;
            self.hold_bond_inputs(i);
            let n = &mut self.nodes[i];
            if n.inst.do_step(t, h, false)? == StepResult::Discard {
                self.discarded_by = Some(i);
                return Ok(StepResult::Discard);
            }
            n.remember_inputs();
            match n.in_loop {
                None => self.read_after_step(i)?,
                // A loop member publishes when the loop is solved at
                // t+h, after its last member has stepped (module doc).
                Some(l) if self.loops[l].last_gs == k => self.solve(l, t + h, true)?,
                Some(_) => {}
            }
        }
        Ok(StepResult::Ok)
    }

    /// The value each of the scenario's parameter connections set in
    /// initialization, in its order (what an SSP export writes as the
    /// receiving parameter's value: docs/ssp.md).
    pub fn parameter_values(&self) -> &[StartValue] {
        &self.parameter_values
    }

    /// Sets the inputs of the `--input-file` table at time `t`
    /// (harness_system::input_table: interpolated or step-wise, held over the step).
    fn apply_inputs(&mut self, t: f64) -> Result<(), MasterError> {
        let Some(table) = &self.scenario.inputs else { return Ok(()) };
        for (c, col) in table.columns.iter().enumerate() {
            let v = table.value(c, t);
            let inst = &mut self.nodes[col.port.instance].inst;
            match col.port.ty {
                BaseType::Real => inst.set_real(&[col.port.vr], &[v])?,
                BaseType::Integer => inst.set_integer(&[col.port.vr], &[v as i32])?,
                BaseType::Boolean => inst.set_boolean(&[col.port.vr], &[v != 0.0])?,
                BaseType::String => {}
            }
        }
        Ok(())
    }

    fn all_can_state(&self) -> bool {
        self.nodes.iter().all(|n| n.can_state)
    }

    fn save_all(&mut self) -> Result<(), MasterError> {
        for n in &mut self.nodes {
            n.save()?;
        }
        Ok(())
    }
}
