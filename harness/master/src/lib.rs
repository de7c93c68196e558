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
use crate::graph::loops_of;
use crate::graph::CouplingGraph;
use crate::loops::solve_loop;
use crate::loops::AlgebraicLoop;
use crate::loops::Propagate;
use crate::loops::Watched;
use crate::node::Node;
use crate::values::FmiValue;
use crate::values::Signals;
use harness_host::fmu::FmiError;
use harness_host::fmu::Instance;
use harness_host::fmu::StepResult;
use harness_system::scenario::Scenario;
use harness_system::scenario::StartValue;
use harness_system::scenario::{Algorithm, Port};
use model_description::BaseType;
use model_description::Causality;
use std::collections::HashMap;
use std::time::Instant;

mod energy;
mod graph;
mod loops;
mod node;
mod observer;
mod result;
mod slave;
mod values;

pub use graph::{algebraic_loops, find_algebraic_loop};
pub use loops::LOOP_MAX_ITERATIONS;
pub use observer::Observer;
pub use result::RunResult;
pub use slave::Slave;

#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    /// An FMU's call failed.
    #[error(transparent)]
    Fmi(#[from] FmiError),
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
}

impl Coupling {
    fn of(algorithm: Algorithm) -> Coupling {
        match algorithm {
            Algorithm::Jacobi => Coupling::Jacobi,
            Algorithm::GaussSeidel | Algorithm::Adaptive => Coupling::GaussSeidel,
        }
    }
}

/// The coupled system of a scenario, instantiated and ready to run.
pub struct Master<'s, S: Slave = Instance> {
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
    /// Per bond: effort a, flow a, effort b, flow b.
    bond_ports: Vec<[BondPort; 4]>,
    /// Observed values at the start of the current step.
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
type LedgerSlots = (String, Vec<usize>, Vec<usize>, Vec<usize>);

impl<'s> Master<'s> {
    /// Instantiates every FMU, sets start values and parameter connections,
    /// initializes, and fills the signal table at the start time.
    pub fn new(scenario: &'s Scenario) -> Result<Self, MasterError> {
        Master::build(scenario, |spec| spec.fmu.instantiate(&spec.name, false))
    }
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

    /// Builds the master, each instance's slave made by `make`.
    fn build(
        scenario: &'s Scenario,
        mut make: impl FnMut(&harness_system::scenario::Instance) -> Result<S, FmiError>,
    ) -> Result<Self, MasterError> {
        let graph = CouplingGraph::of(scenario);
        for (cycle, members) in &graph.loops {
            let stateless = members.iter().find(|&&i| {
                let cs = scenario.instances[i].fmu.description.co_simulation.as_ref();
                !cs.and_then(|c| c.can_get_and_set_fmu_state).unwrap_or(false)
            });
            if let Some(&i) = stateless {
                let inst = &scenario.instances[i];
                return Err(MasterError::Coupling(format!(
                    "{}: algebraic loop: {cycle}. The master solves a loop by fixed-point iteration only when every FMU in it can get and set its state, \
                     and {} ({}) cannot (canGetAndSetFMUstate is not \"true\"). Break the loop (an output in it that does not need to depend directly on its input) \
                     or couple those units in one FMU",
                    scenario.path.display(),
                    inst.name,
                    inst.fmu_path.display()
                )));
            }
        }
        let deps = &graph.dependencies;
        // Signal slots: one per distinct connected output.
        let mut slot: HashMap<(usize, BaseType, u32), usize> = HashMap::new();
        let mut sig = Signals::default();
        for c in &scenario.connections {
            if let std::collections::hash_map::Entry::Vacant(e) = slot.entry((c.from.instance, c.from.ty, c.from.vr)) {
                e.insert(sig.add_slot(c.from.ty).ok_or_else(|| {
                    MasterError::Coupling(format!("{}: String connections are not supported", c.text))
                })?);
            }
        }
        let mut nodes = Vec::new();
        for (i, spec) in scenario.instances.iter().enumerate() {
            let cs = spec.fmu.description.co_simulation.clone().unwrap_or_default();
            let inst = make(spec)?;
            let mut node = Node::new(&spec.name, inst, &cs);
            for c in scenario.connections.iter().filter(|c| c.to.instance == i) {
                node.inputs.push(c.to.ty, c.to.vr, slot[&(c.from.instance, c.from.ty, c.from.vr)]);
                if deps[i].values().any(|d| d.contains(&c.to.vr)) {
                    node.feedthrough = true;
                }
            }
            let mut published: Vec<(BaseType, u32)> = Vec::new();
            for c in scenario.connections.iter().filter(|c| c.from.instance == i) {
                if published.contains(&(c.from.ty, c.from.vr)) {
                    continue;
                }
                published.push((c.from.ty, c.from.vr));
                node.outputs.push(c.from.ty, c.from.vr, slot[&(i, c.from.ty, c.from.vr)]);
            }
            let n_real = node.inputs.real.vr.len();
            node.real_in.prev = vec![0.0; n_real];
            node.real_in.slope = vec![0.0; n_real];
            nodes.push(node);
        }
        // Observed ports: recorded, bonds, ledgers.
        let mut obs_index: HashMap<(usize, BaseType, u32), usize> = HashMap::new();
        let mut observe = |p: &Port, nodes: &mut Vec<Node<S>>| -> usize {
            let key = (p.instance, p.ty, p.vr);
            if let Some(&k) = obs_index.get(&key) {
                return k;
            }
            let k = obs_index.len();
            obs_index.insert(key, k);
            nodes[p.instance].observed.push(p.ty, p.vr, k);
            k
        };
        let record_slots: Vec<usize> = scenario.record.iter().map(|p| observe(p, &mut nodes)).collect();
        let bond_ports: Vec<[BondPort; 4]> = scenario
            .bonds
            .iter()
            .map(|b| {
                [&b.a.effort, &b.a.flow, &b.b.effort, &b.b.flow].map(|p| {
                    let obs = observe(p, &mut nodes);
                    let input = (p.causality == Causality::Input)
                        .then(|| {
                            nodes[p.instance].inputs.real.vr.iter().position(|&vr| vr == p.vr).map(|k| (p.instance, k))
                        })
                        .flatten();
                    BondPort { obs, input, held: 0.0, slope: 0.0 }
                })
            })
            .collect();
        let mut ledger_slots = Vec::new();
        for inst in &scenario.instances {
            if let Some(l) = &inst.ledger {
                let mut f = |ps: &[Port]| ps.iter().map(|p| observe(p, &mut nodes)).collect::<Vec<_>>();
                let (a, b, c) = (f(&l.injected), f(&l.stored), f(&l.dissipated));
                ledger_slots.push((inst.name.clone(), a, b, c));
            }
        }
        let n_obs = obs_index.len();
        let gs_order = graph.gauss_seidel.clone();
        let position: Vec<usize> = (0..nodes.len())
            .map(|i| gs_order.iter().position(|&j| j == i).expect("every instance is ordered"))
            .collect();
        // Algebraic loops: members in Gauss-Seidel order, the signals they publish.
        let mut loops: Vec<AlgebraicLoop> = Vec::new();
        for (l, (name, members)) in graph.loops.iter().cloned().enumerate() {
            let mut members = members;
            members.sort_by_key(|&i| position[i]);
            let mut lp = AlgebraicLoop {
                name,
                last_gs: members.iter().map(|&i| position[i]).max().expect("a loop has members"),
                members,
                reals: Watched::default(),
                real_names: vec![],
                ints: Watched::default(),
                bools: Watched::default(),
            };
            for &i in &lp.members {
                nodes[i].in_loop = Some(l);
                let outputs = &nodes[i].outputs;
                lp.reals.extend(&outputs.real.slot);
                for &k in &outputs.real.slot {
                    let c = scenario.connections.iter().find(|c| {
                        c.from.instance == i
                            && c.from.ty == BaseType::Real
                            && slot[&(i, BaseType::Real, c.from.vr)] == k
                    });
                    lp.real_names.push(c.map_or_else(|| "?".to_string(), |c| c.from.name.clone()));
                }
                lp.ints.extend(&outputs.int.slot);
                lp.bools.extend(&outputs.bool.slot);
            }
            loops.push(lp);
        }
        for (i, node) in nodes.iter_mut().enumerate() {
            // A loop-mate does not publish when it steps (see the module
            // doc): its output is not interpolated but extrapolated.
            let in_loop = node.in_loop;
            node.real_in.src_before = scenario
                .connections
                .iter()
                .filter(|c| c.to.instance == i && c.to.ty == BaseType::Real)
                .map(|c| {
                    position[c.from.instance] < position[i]
                        && (in_loop.is_none() || in_loop != loops_of(&loops, c.from.instance))
                })
                .collect();
            let continuous = |p: &Port| {
                let var = p.name.split_once('.').map_or(p.name.as_str(), |(_, v)| v);
                scenario.instances[p.instance]
                    .fmu
                    .variable(var)
                    .is_some_and(|v| v.variability() == model_description::Variability::Continuous)
            };
            node.real_in.continuous = scenario
                .connections
                .iter()
                .filter(|c| c.to.instance == i && c.to.ty == BaseType::Real)
                .map(|c| continuous(&c.from) && continuous(&c.to))
                .collect();
        }
        // Feedthrough propagation order: topological over connections (acyclic
        // at the variable level, checked above; at the instance level a
        // component may still be cyclic: its feedthrough members come in
        // Gauss-Seidel order, which is as good as any).
        let feedthrough_order: Vec<usize> = gs_order.iter().copied().filter(|&i| nodes[i].feedthrough).collect();
        // With loops: each loop solved where its first member comes.
        let mut propagation = Vec::new();
        for &i in &feedthrough_order {
            match nodes[i].in_loop {
                None => propagation.push(Propagate::One(i)),
                Some(l) => {
                    if !propagation.iter().any(|p| matches!(p, Propagate::Loop(m) if *m == l)) {
                        propagation.push(Propagate::Loop(l));
                    }
                }
            }
        }
        let mut m = Master {
            loops,
            propagation,
            loop_solves: 0,
            loop_iterations: 0,
            loop_max_iterations: 0,
            discarded_by: None,
            parameter_values: Vec::new(),
            scenario,
            nodes,
            gs_order,
            feedthrough_order,
            sig,
            sig_start: Signals::default(),
            obs: vec![0.0; n_obs],
            obs_prev: vec![0.0; n_obs],
            record_slots,
            bond_ports,
            ledger_slots,
        };
        m.initialize()?;
        Ok(m)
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
                n.publish(&mut self.sig)?;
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

    /// Notes what the bond inputs of node `n` hold during this step.
    fn hold_bond_inputs(&mut self, n: usize) {
        let node = &self.nodes[n];
        for ports in &mut self.bond_ports {
            for p in ports.iter_mut() {
                if let Some((i, k)) = p.input {
                    if i == n {
                        p.held = node.inputs.real.buf[k];
                        p.slope = if node.slopes_applied { node.real_in.slope[k] } else { 0.0 };
                    }
                }
            }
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
            let n = &mut self.nodes[k];
            n.exchange_in(&self.sig)?;
            n.slopes_applied = false;
            if extrapolate {
                n.extrapolate(h_prev)?;
            }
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
        for n in &mut self.nodes {
            n.publish(&mut self.sig)?;
            n.remember_inputs();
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
                None => n.publish(&mut self.sig)?,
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

    /// Back to the last checkpoint (every FMU's state, the signal table and
    /// the observed values saved there), then the steps taken since, again:
    /// restored to the same states and given the same inputs, the FMUs
    /// repeat them. The run is then where it was before the step that failed.
    fn roll_back(&mut self, checkpoint: &Checkpoint, coupling: Coupling) -> Result<(), MasterError> {
        for n in &mut self.nodes {
            n.restore()?;
        }
        self.sig.clone_from(&checkpoint.sig);
        self.obs.clone_from(&checkpoint.obs);
        for &(t, h, h_prev) in &checkpoint.since {
            self.obs_prev.clone_from(&self.obs);
            self.apply_inputs(t)?;
            if self.step(t, h, h_prev, coupling)? == StepResult::Discard {
                let who = self.discarded_by.map_or("an instance".to_string(), |i| self.nodes[i].name.clone());
                return Err(MasterError::Coupling(format!(
                    "{who} returned fmi2Discard for the step from t = {t} s of {h} s when it was repeated from the state \
                     saved before it, though it had accepted that step: the FMU does not repeat a step from a restored state"
                )));
            }
            self.observe()?;
        }
        Ok(())
    }

    /// Runs to the stop time, the recorded rows kept in the result's
    /// `times` and `rows`. `progress` is called with the fraction done.
    pub fn run(&mut self, progress: impl FnMut(f64)) -> Result<RunResult, MasterError> {
        let mut kept = observer::Kept { times: Vec::new(), rows: Vec::new(), progress };
        let mut result = self.run_observed(&mut kept)?;
        result.times = kept.times;
        result.rows = kept.rows;
        Ok(result)
    }

    /// Runs to the stop time, each recorded row (time, values in the order
    /// of `columns`) handed to `observer` as it comes; the result's
    /// `times`/`rows` stay empty: results go to disk during the run.
    pub fn run_observed(&mut self, observer: &mut dyn Observer) -> Result<RunResult, MasterError> {
        let started = Instant::now();
        let s = self.scenario;
        let e = &s.experiment;
        let adaptive = e.algorithm == Algorithm::Adaptive;
        let coupling = Coupling::of(e.algorithm);
        let rollback = self.all_can_state();
        if adaptive && s.bonds.is_empty() {
            return Err(MasterError::Coupling(format!(
                "{}: the adaptive algorithm needs power bonds ([[bonds]]) to measure the energy defect",
                s.path.display()
            )));
        }
        let h_min = e.min_step.unwrap_or(e.step * 1e-3);
        let h_max = e.max_step.unwrap_or(e.step * 100.0);
        let mut result = RunResult {
            columns: s.record.iter().map(|p| p.name.clone()).collect(),
            order: self.gs_order.iter().map(|&i| self.nodes[i].name.clone()).collect(),
            ..Default::default()
        };
        let mut bond_energy = vec![(0.0, 0.0, 0.0); s.bonds.len()];
        let mut bond_defect_abs = vec![0.0; s.bonds.len()];
        self.observe()?;
        let mut row = Vec::new();
        let mut record_row = |m: &Master<S>, observer: &mut dyn Observer, t: f64| -> Result<(), MasterError> {
            row.clear();
            row.extend(m.record_slots.iter().map(|&k| m.obs[k]));
            observer.row(t, &row).map_err(|source| MasterError::Results { t, source })
        };
        record_row(self, observer, e.start)?;
        let mut t = e.start;
        let mut h = e.step;
        let mut h_prev = 0.0;
        // Rollback (a discarded or, adaptive, a rejected step): the states
        // are saved at a checkpoint, before every step when adaptive (where
        // rejections are common), else every CHECKPOINT_STEPS steps, and the
        // steps since are repeated after the restore (`roll_back`). Saving
        // every FMU's state before each fixed step cost a tenth of the loop.
        let checkpoint_every = if adaptive { 1 } else { CHECKPOINT_STEPS };
        let mut checkpoint =
            Checkpoint { sig: self.sig.clone(), obs: self.obs.clone(), since: Vec::with_capacity(checkpoint_every) };
        let mut checkpointed = false;
        // The bonds' energies over the current step (reused: no allocation per step).
        let mut energies = Vec::with_capacity(s.bonds.len());
        let eps = 1e-12 * e.stop.abs().max(1.0);
        // Fixed steps land on the grid start + k step exactly (no accumulated
        // rounding, no sliver step at the end); after a discarded step the
        // grid intervals are crossed in the halved sub-steps from then on.
        let mut grid_k: u64 = 0;
        let mut retry_limit = f64::INFINITY;
        // The next multiple of --output-interval to record at.
        let mut out_k: u64 = 1;
        let max_steps = e.max_steps();
        while t < e.stop - eps {
            if result.steps + result.rejected + result.retried >= max_steps {
                return Err(MasterError::Coupling(format!(
                    "{}: stopped at t = {t} s after {max_steps} steps, the limit (raise it with --max-steps N or experiment.max_steps)",
                    s.path.display()
                )));
            }
            let t_grid = (e.start + (grid_k + 1) as f64 * e.step).min(e.stop);
            let h_try = if adaptive { h.min(e.stop - t) } else { (t_grid - t).min(retry_limit) };
            if rollback && (!checkpointed || checkpoint.since.len() >= checkpoint_every) {
                self.save_all()?;
                checkpoint.sig.clone_from(&self.sig);
                checkpoint.obs.clone_from(&self.obs);
                checkpoint.since.clear();
                checkpointed = true;
            }
            self.obs_prev.clone_from(&self.obs);
            self.apply_inputs(t)?;
            match self.step(t, h_try, h_prev, coupling)? {
                StepResult::Discard => {
                    if !rollback {
                        let who = self.discarded_by.map_or("an instance".to_string(), |i| self.nodes[i].name.clone());
                        let stateless: Vec<&str> =
                            self.nodes.iter().filter(|n| !n.can_state).map(|n| n.name.as_str()).collect();
                        return Err(MasterError::Coupling(format!(
                            "{who} returned fmi2Discard for the step from t = {t} s of {h_try} s, and the step cannot be retried with a smaller one: \
                             {} cannot restore {} state (canGetAndSetFMUstate is not \"true\"). Use a smaller experiment.step",
                            stateless.join(", "),
                            if stateless.len() == 1 { "its" } else { "their" }
                        )));
                    }
                    if h_try / 2.0 < h_min {
                        return Err(MasterError::Coupling(format!(
                            "fmi2Discard at t = {t} s even with a step of {h_try} s (minimum {h_min} s)"
                        )));
                    }
                    self.roll_back(&checkpoint, coupling)?;
                    result.retried += 1;
                    h = h_try / 2.0;
                    retry_limit = h_try / 2.0;
                    continue;
                }
                StepResult::Ok => {}
            }
            self.observe()?;
            self.bond_energies(h_try, &mut energies);
            if adaptive {
                // The step's defect relative to the energy the bond carried
                // over it, but no less than the bond's mean power so far
                // times the step: where the power passes through zero the
                // defect is small in absolute terms, and a purely relative
                // measure would spend steps there for nothing.
                let elapsed = t - e.start;
                let mut err: f64 = 0.0;
                for (k, &(ea, eb)) in energies.iter().enumerate() {
                    let mean_power = if elapsed > 0.0 { bond_energy[k].2 / elapsed } else { 0.0 };
                    let scale = (0.5 * (ea.abs() + eb.abs())).max(h_try * mean_power);
                    if scale > 0.0 {
                        err = err.max((ea + eb).abs() / (e.energy_tolerance * scale));
                    }
                }
                if err > 1.0 && h_try > h_min && rollback {
                    self.roll_back(&checkpoint, coupling)?;
                    result.rejected += 1;
                    h = (h_try * (0.9 / err.sqrt()).max(0.2)).max(h_min);
                    continue;
                }
                let factor = if err > 0.0 { (0.9 / err.sqrt()).clamp(0.2, 2.0) } else { 2.0 };
                h = (h_try * factor).clamp(h_min, h_max);
            }
            for (k, &(ea, eb)) in energies.iter().enumerate() {
                bond_defect_abs[k] += (ea + eb).abs();
                bond_energy[k].0 += ea;
                bond_energy[k].1 += eb;
                bond_energy[k].2 += 0.5 * (ea.abs() + eb.abs());
            }
            let t_step = t;
            if !adaptive && t + h_try >= t_grid - eps {
                // The reduced step after a discard is kept: the FMU refused
                // the longer one, and asking again each interval costs steps.
                t = t_grid;
                grid_k += 1;
            } else {
                t += h_try;
            }
            if rollback {
                checkpoint.since.push((t_step, h_try, h_prev));
            }
            h_prev = h_try;
            result.steps += 1;
            // --output-interval: a row at each multiple of it (the first
            // communication point at or after it) and at the stop.
            let due = match e.output_interval {
                None => true,
                Some(dt) => {
                    let tol = 1e-9 * dt;
                    let due = t >= e.start + out_k as f64 * dt - tol || t >= e.stop - eps;
                    while e.start + out_k as f64 * dt <= t + tol {
                        out_k += 1;
                    }
                    due
                }
            };
            if due {
                record_row(self, observer, t)?;
            }
            observer.progress((t - e.start) / (e.stop - e.start));
        }
        for n in &mut self.nodes {
            n.inst.terminate()?;
        }
        result.bond_energy =
            s.bonds.iter().zip(bond_energy).map(|(b, (a, bb, c))| (b.name.clone(), a, bb, c)).collect();
        result.ledger = self
            .ledger_slots
            .iter()
            .map(|(name, inj, sto, dis)| {
                let sum = |v: &[usize]| v.iter().map(|&k| self.obs[k]).sum::<f64>();
                (name.clone(), sum(inj), sum(sto), sum(dis))
            })
            .collect();
        result.bond_defect_abs = bond_defect_abs;
        result.loops = self.loops.iter().map(|l| l.name.clone()).collect();
        result.loop_solves = self.loop_solves;
        result.loop_iterations = self.loop_iterations;
        result.loop_max_iterations = self.loop_max_iterations;
        result.wall_seconds = started.elapsed().as_secs_f64();
        Ok(result)
    }
}
