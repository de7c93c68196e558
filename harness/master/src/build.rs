//! Building the master from a scenario: the signal slots, the nodes with
//! their batches, the observed slots (record, bonds, ledgers), the algebraic
//! loops in Gauss-Seidel order, and the feedthrough propagation; then
//! initialization.

use crate::energy::BondPort;
use crate::graph::{loops_of, CouplingGraph};
use crate::loops::{AlgebraicLoop, Propagate, Watched};
use crate::node::{AfterStep, Node};
use crate::one_ode::OneOde;
use crate::slave::Slave;
use crate::values::Signals;
use crate::{LedgerSlots, Master, MasterError};
use harness_system::scenario::{Algorithm, Instance, Port, Scenario};
use model_description::{BaseType, Causality};
use std::collections::HashMap;

/// A connected output: (instance, kind, value reference).
type Output = (usize, BaseType, u32);
/// A signal: an output, and the linear map its connection applies (none: a
/// copy). Connections of one output with one map share a slot.
type Signal = (Output, Option<(u64, u64)>);

fn signal_of(c: &harness_system::scenario::Connection) -> Signal {
    ((c.from.instance, c.from.ty, c.from.vr), c.linear.map(|l| l.key()))
}

/// Where the observed values go: one slot per observed port.
struct Observed {
    record: Vec<usize>,
    bonds: Vec<[BondPort; 4]>,
    ledgers: Vec<LedgerSlots>,
    count: usize,
}

impl<'s, S: Slave> Master<'s, S> {
    /// Builds the master, each instance's slave made by `make`, and
    /// initializes it.
    pub(crate) fn build(
        scenario: &'s Scenario,
        make: impl FnMut(&Instance) -> Result<S, MasterError>,
    ) -> Result<Self, MasterError> {
        let graph = CouplingGraph::of(scenario);
        let one_ode = scenario.experiment.algorithm == Algorithm::OneOde;
        if one_ode {
            refuse_loops_in_one_ode(scenario, &graph)?;
        }
        refuse_stateless_loops(scenario, &graph)?;
        let (slot, sig) = signal_slots(scenario)?;
        let mut nodes = make_nodes(scenario, &graph, &slot, make)?;
        if one_ode {
            if let Some(n) = nodes.iter_mut().find_map(|n| n.inst.joint().is_none().then_some(&n.name)) {
                return Err(MasterError::Coupling(format!(
                    "{}: instances.{}: experiment.algorithm = \"one-ode\" integrates Model Exchange instances, and this one is not",
                    scenario.path.display(),
                    n
                )));
            }
        }
        let observed = observe(scenario, &mut nodes);
        let gs_order = graph.gauss_seidel.clone();
        let position: Vec<usize> = (0..nodes.len())
            .map(|i| gs_order.iter().position(|&j| j == i).expect("every instance is ordered"))
            .collect();
        let loops = loops_in_order(scenario, &graph, &slot, &position, &mut nodes);
        interpolation_facts(scenario, &loops, &position, &mut nodes);
        // Feedthrough propagation order: topological over connections (acyclic
        // at the variable level, checked above; at the instance level a
        // component may still be cyclic: its feedthrough members come in
        // Gauss-Seidel order, which is as good as any).
        let feedthrough_order: Vec<usize> = gs_order.iter().copied().filter(|&i| nodes[i].feedthrough).collect();
        let propagation = propagation(&feedthrough_order, &nodes);
        let observe_in_step = loops.is_empty() && !one_ode;
        if observe_in_step {
            after_step(scenario, &gs_order, &feedthrough_order, &mut nodes);
        }
        let mut held_ports = vec![Vec::new(); nodes.len()];
        let mut bond_observed = Vec::new();
        for (b, ports) in observed.bonds.iter().enumerate() {
            for (j, p) in ports.iter().enumerate() {
                match p.input {
                    Some((i, k)) => held_ports[i].push((b, j, k)),
                    None if !bond_observed.contains(&p.obs) => bond_observed.push(p.obs),
                    None => {}
                }
            }
        }
        let record_in_order = observed.record.iter().enumerate().all(|(j, &k)| j == k);
        let mut m = Master {
            loops,
            propagation,
            loop_solves: 0,
            loop_iterations: 0,
            loop_max_iterations: 0,
            discarded_by: None,
            parameter_values: Vec::new(),
            one_ode: None,
            scenario,
            nodes,
            gs_order,
            feedthrough_order,
            sig,
            sig_start: Signals::default(),
            obs: vec![0.0; observed.count],
            obs_prev: vec![0.0; observed.count],
            record_slots: observed.record,
            record_in_order,
            observe_in_step,
            bond_ports: observed.bonds,
            held_ports,
            bond_observed,
            ledger_slots: observed.ledgers,
        };
        m.initialize()?;
        if one_ode {
            m.one_ode = Some(OneOde::new(&mut m.nodes, scenario.experiment.start));
        }
        Ok(m)
    }
}

/// The one ODE evaluates the instances in direct-feedthrough order at every
/// right-hand side: a loop through direct feedthrough has no such order.
fn refuse_loops_in_one_ode(scenario: &Scenario, graph: &CouplingGraph) -> Result<(), MasterError> {
    let Some((cycle, members)) = graph.loops.first() else { return Ok(()) };
    let names: Vec<&str> = members.iter().map(|&i| scenario.instances[i].name.as_str()).collect();
    Err(MasterError::Coupling(format!(
        "{}: algebraic loop through direct feedthrough: {cycle} (instances {}). experiment.algorithm = \"one-ode\" evaluates \
         the instances in direct-feedthrough order at every right-hand side and does not solve a loop: break it (an output in it \
         that does not need to depend directly on its input), or co-simulate with another algorithm",
        scenario.path.display(),
        names.join(", ")
    )))
}

/// A loop is solved by fixed-point iteration from saved states: every FMU
/// in it must be able to save its state.
fn refuse_stateless_loops(scenario: &Scenario, graph: &CouplingGraph) -> Result<(), MasterError> {
    for (cycle, members) in &graph.loops {
        let stateless = members
            .iter()
            .find(|&&i| !scenario.instances[i].fmu.capabilities().can_get_and_set_fmu_state.unwrap_or(false));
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
    Ok(())
}

/// The signal table: one slot per distinct connected output.
fn signal_slots(scenario: &Scenario) -> Result<(HashMap<Signal, usize>, Signals), MasterError> {
    let mut slot: HashMap<Signal, usize> = HashMap::new();
    let mut sig = Signals::default();
    for c in &scenario.connections {
        if let std::collections::hash_map::Entry::Vacant(e) = slot.entry(signal_of(c)) {
            e.insert(
                sig.add_slot(c.from.ty).ok_or_else(|| {
                    MasterError::Coupling(format!("{}: String connections are not supported", c.text))
                })?,
            );
        }
    }
    Ok((slot, sig))
}

/// One node per instance, with the batches of its connected inputs and outputs.
fn make_nodes<S: Slave>(
    scenario: &Scenario,
    graph: &CouplingGraph,
    slot: &HashMap<Signal, usize>,
    mut make: impl FnMut(&Instance) -> Result<S, MasterError>,
) -> Result<Vec<Node<S>>, MasterError> {
    let mut nodes = Vec::new();
    for (i, spec) in scenario.instances.iter().enumerate() {
        let cs = spec.fmu.capabilities();
        let inst = make(spec)?;
        let mut node = Node::new(&spec.name, inst, &cs);
        for c in scenario.connections.iter().filter(|c| c.to.instance == i) {
            node.inputs.push(c.to.ty, c.to.vr, slot[&signal_of(c)]);
            if graph.dependencies[i].values().any(|d| d.contains(&c.to.vr)) {
                node.feedthrough = true;
            }
        }
        let mut published: Vec<Signal> = Vec::new();
        for c in scenario.connections.iter().filter(|c| c.from.instance == i) {
            let signal = signal_of(c);
            if published.contains(&signal) {
                continue;
            }
            published.push(signal);
            match c.linear {
                Some(l) => node.reads.push_linear(c.from.vr, slot[&signal], l.factor, l.offset),
                None => node.reads.push_output(c.from.ty, c.from.vr, slot[&signal]),
            }
        }
        let n_real = node.inputs.real.vr.len();
        node.real_in.prev = vec![0.0; n_real];
        node.real_in.slope = vec![0.0; n_real];
        nodes.push(node);
    }
    Ok(nodes)
}

/// The observed ports: recorded, bonds, ledgers; a port observed twice has one slot.
fn observe<S: Slave>(scenario: &Scenario, nodes: &mut [Node<S>]) -> Observed {
    let mut index: HashMap<Output, usize> = HashMap::new();
    let mut observe = |p: &Port, nodes: &mut [Node<S>]| -> usize {
        let key = (p.instance, p.ty, p.vr);
        if let Some(&k) = index.get(&key) {
            return k;
        }
        let k = index.len();
        index.insert(key, k);
        nodes[p.instance].reads.push_observed(p.ty, p.vr, k);
        k
    };
    let record: Vec<usize> = scenario.record.iter().map(|p| observe(p, nodes)).collect();
    let bonds: Vec<[BondPort; 4]> = scenario
        .bonds
        .iter()
        .map(|b| {
            [&b.a.effort, &b.a.flow, &b.b.effort, &b.b.flow].map(|p| {
                let obs = observe(p, nodes);
                // One ODE: an input is its source's value at every point,
                // not held: both ends vary over the step like outputs.
                let held = scenario.experiment.algorithm != Algorithm::OneOde;
                let input = (held && p.causality == Causality::Input)
                    .then(|| {
                        nodes[p.instance].inputs.real.vr.iter().position(|&vr| vr == p.vr).map(|k| (p.instance, k))
                    })
                    .flatten();
                BondPort { obs, input, held: 0.0, slope: 0.0 }
            })
        })
        .collect();
    let mut ledgers = Vec::new();
    for inst in &scenario.instances {
        if let Some(l) = &inst.ledger {
            let mut slots = |ps: &[Port]| ps.iter().map(|p| observe(p, nodes)).collect::<Vec<_>>();
            let (injected, stored, dissipated) = (slots(&l.injected), slots(&l.stored), slots(&l.dissipated));
            ledgers.push(LedgerSlots { name: inst.name.clone(), injected, stored, dissipated });
        }
    }
    Observed { record, bonds, ledgers, count: index.len() }
}

/// The algebraic loops, their members in Gauss-Seidel order, with the
/// signals they publish (watched for convergence).
fn loops_in_order<S: Slave>(
    scenario: &Scenario,
    graph: &CouplingGraph,
    slot: &HashMap<Signal, usize>,
    position: &[usize],
    nodes: &mut [Node<S>],
) -> Vec<AlgebraicLoop> {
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
            let outputs = &nodes[i].reads;
            lp.reals.extend(&outputs.real.sig);
            for &k in &outputs.real.sig {
                let c = scenario
                    .connections
                    .iter()
                    .find(|c| c.from.instance == i && c.from.ty == BaseType::Real && slot[&signal_of(c)] == k);
                lp.real_names.push(c.map_or_else(|| "?".to_string(), |c| c.from.name.clone()));
            }
            lp.ints.extend(&outputs.int.sig);
            lp.bools.extend(&outputs.bool.sig);
        }
        loops.push(lp);
    }
    loops
}

/// Per Real input: whether its source steps first (Gauss-Seidel: then it is
/// interpolated), and whether both ends are continuous-time.
fn interpolation_facts<S: Slave>(
    scenario: &Scenario,
    loops: &[AlgebraicLoop],
    position: &[usize],
    nodes: &mut [Node<S>],
) {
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
                    && (in_loop.is_none() || in_loop != loops_of(loops, c.from.instance))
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
}

/// What a step reads of each instance once it has stepped, in a scenario
/// without loops (`AfterStep`). An instance without feedthrough is not set
/// again in the step: its outputs and observed values are read together. A
/// feedthrough instance is set and read again by the propagation, which
/// reads its observed values then; its outputs after its step are read only
/// if some instance reads them before that: Gauss-Seidel, an instance that
/// steps after it; either coupling, a feedthrough instance that the
/// propagation sets before it (or it itself).
fn after_step<S: Slave>(scenario: &Scenario, gs_order: &[usize], feedthrough_order: &[usize], nodes: &mut [Node<S>]) {
    let gauss_seidel = scenario.experiment.algorithm != Algorithm::Jacobi;
    let at = |order: &[usize], i: usize| order.iter().position(|&j| j == i);
    for (i, node) in nodes.iter_mut().enumerate() {
        let Some(ft) = at(feedthrough_order, i) else {
            node.after_step = AfterStep::PublishObserve;
            continue;
        };
        let gs = |i: usize| at(gs_order, i).expect("every instance is ordered");
        let read_before_propagated = scenario.connections.iter().filter(|c| c.from.instance == i).any(|c| {
            let to = c.to.instance;
            (gauss_seidel && gs(to) > gs(i)) || at(feedthrough_order, to).is_some_and(|p| p <= ft)
        });
        node.after_step = if read_before_propagated { AfterStep::Publish } else { AfterStep::Nothing };
    }
}

/// The feedthrough propagation: instances in order, each loop solved where
/// its first member comes.
fn propagation<S: Slave>(feedthrough_order: &[usize], nodes: &[Node<S>]) -> Vec<Propagate> {
    let mut propagation = Vec::new();
    for &i in feedthrough_order {
        match nodes[i].in_loop {
            None => propagation.push(Propagate::One(i)),
            Some(l) => {
                if !propagation.iter().any(|p| matches!(p, Propagate::Loop(m) if *m == l)) {
                    propagation.push(Propagate::Loop(l));
                }
            }
        }
    }
    propagation
}
