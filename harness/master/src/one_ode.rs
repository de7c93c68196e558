//! `algorithm = "one-ode"`: every instance of the scenario is a Model
//! Exchange FMU, and the master integrates all their continuous states as
//! one ODE, the couplings inside the right-hand side, instead of stepping
//! each instance over a communication step with its inputs held.
//!
//! The state vector stacks each instance's continuous states (in scenario
//! order), scaled by their nominals (fmi2GetNominalsOfContinuousStates), so
//! that one relative tolerance (the smallest the instances ask for: each
//! one's `tolerance`, else its DefaultExperiment's, else
//! [`crate::DEFAULT_TOLERANCE`]) and an absolute one of that times each
//! state's nominal hold for all of them, as CVode's atol = rtol x nominal in
//! fmpy. The integrator is fmu-builder's Dormand-Prince 5(4), the one
//! `integrating.rs` uses for a single instance.
//!
//! A right-hand side evaluation at (t, x): fmi2SetTime and
//! fmi2SetContinuousStates on every instance; then every instance's
//! connected outputs are read (those without direct feedthrough are now
//! final), the instances with direct feedthrough take their inputs and are
//! read again in topological order, the scenario's linear maps `a.x * F + O
//! -> b.y` applied as in the co-simulation (`Batches::get_into`), and the
//! other instances take their inputs; then fmi2GetDerivatives of each. The
//! event indicators of all instances are one vector, evaluated after the
//! same steps: a sign change of any of them is located on the step's dense
//! output and stops the joint integration.
//!
//! Events: at every point where the integrator stops (a communication
//! point, the earliest nextEventTime of the instances, a located crossing)
//! the accepted point is set and fmi2CompletedIntegratorStep called on each
//! instance. When a crossing was located, a time event is due, or an
//! instance asks for it, every instance enters Event Mode; then passes of
//! fmi2NewDiscreteStates on all of them, each pass followed by the
//! propagation above (discrete inputs included), until no instance asks for
//! another pass and the propagated signals stop changing; then every
//! instance enters Continuous-Time Mode, the states and nominals are read
//! back and the integrator restarted.
//!
//! Results are recorded on the scenario's communication grid: the joint
//! integration stops at each grid point (Dormand-Prince's last step is cut
//! to land there) and the master records and accounts energies there as for
//! any algorithm. An algebraic loop through direct feedthrough cannot be
//! evaluated in order and is refused (`build.rs`), and so is a Co-Simulation
//! instance (`harness_system::scenario`: every instance runs as Model
//! Exchange under this algorithm).

use crate::integrating::Joint;
use crate::node::Node;
use crate::slave::Slave;
use crate::values::Signals;
use crate::{Master, MasterError};
use fmu_builder::solver::{Advance, Integrator, Method, OdeSystem, Tolerances};
use harness_host::fmu::FmiError;

/// Events handled within one communication step before the run is given up
/// as chattering.
const MAX_EVENTS_PER_STEP: u32 = 10_000;
/// Passes of the joint event iteration before giving up.
const MAX_EVENT_ITERATIONS: u32 = 1_000;

/// Where an instance's states and indicators sit in the joint vectors.
#[derive(Debug, Clone, Copy)]
struct Slice {
    x0: usize,
    n: usize,
    z0: usize,
    nz: usize,
}

/// The joint integration's state between communication steps.
pub(crate) struct OneOde {
    layout: Vec<Slice>,
    /// The stacked states over their nominals (one dummy slot of
    /// derivative 0 when no instance has a state).
    y: Vec<f64>,
    scale: Vec<f64>,
    /// Scratch: the unscaled states and derivatives of a right-hand side.
    x: Vec<f64>,
    dx: Vec<f64>,
    integrator: Integrator,
    t: f64,
    next_event: Option<f64>,
    /// The signal table before an event pass (to see whether it changed).
    sig_before: Signals,
    /// The names of the instances, for messages.
    names: String,
    /// Joint events handled so far.
    events: u64,
}

fn member<S: Slave>(node: &mut Node<S>) -> &mut dyn Joint {
    node.inst.joint().expect("every instance of a one-ODE scenario is Model Exchange (checked in build)")
}

/// The instances' outputs, with every input taken from them (see the module
/// doc for the order).
fn propagate<S: Slave>(
    nodes: &mut [Node<S>],
    sig: &mut Signals,
    gs_order: &[usize],
    feedthrough_order: &[usize],
) -> Result<(), FmiError> {
    for &i in gs_order {
        nodes[i].publish(sig)?;
    }
    for &i in feedthrough_order {
        let n = &mut nodes[i];
        n.exchange_in(sig)?;
        n.publish(sig)?;
    }
    for n in nodes.iter_mut().filter(|n| !n.feedthrough) {
        n.exchange_in(sig)?;
    }
    Ok(())
}

/// The joint system as the integrator sees it; the first FMI error is kept
/// (and NaN returned, which stops the integrator).
struct Eval<'a, S: Slave> {
    nodes: &'a mut [Node<S>],
    sig: &'a mut Signals,
    gs_order: &'a [usize],
    feedthrough_order: &'a [usize],
    layout: &'a [Slice],
    scale: &'a [f64],
    x: &'a mut [f64],
    dx: &'a mut [f64],
    err: Option<FmiError>,
}

impl<S: Slave> Eval<'_, S> {
    /// Every instance at (t, y), and the signals between them.
    fn at(&mut self, t: f64, y: &[f64]) -> Result<(), FmiError> {
        for ((x, y), s) in self.x.iter_mut().zip(y).zip(self.scale) {
            *x = y * s;
        }
        for (node, s) in self.nodes.iter_mut().zip(self.layout) {
            member(node).set_point(t, &self.x[s.x0..s.x0 + s.n])?;
        }
        propagate(self.nodes, self.sig, self.gs_order, self.feedthrough_order)
    }
}

impl<S: Slave> OdeSystem for Eval<'_, S> {
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        if self.err.is_none() {
            let r = self.at(t, y).and_then(|_| {
                for (node, s) in self.nodes.iter_mut().zip(self.layout) {
                    member(node).derivatives(&mut self.dx[s.x0..s.x0 + s.n])?;
                }
                Ok(())
            });
            match r {
                Ok(()) => {
                    for ((d, dx), s) in dy.iter_mut().zip(self.dx.iter()).zip(self.scale) {
                        *d = dx / s;
                    }
                    // The dummy state of a stateless system.
                    dy[self.dx.len()..].fill(0.0);
                    return;
                }
                Err(e) => self.err = Some(e),
            }
        }
        dy.fill(f64::NAN);
    }

    fn event_indicators(&mut self, t: f64, y: &[f64], z: &mut [f64]) {
        if z.is_empty() {
            return;
        }
        if self.err.is_none() {
            let r = self.at(t, y).and_then(|_| {
                for (node, s) in self.nodes.iter_mut().zip(self.layout) {
                    member(node).event_indicators(&mut z[s.z0..s.z0 + s.nz])?;
                }
                Ok(())
            });
            match r {
                Ok(()) => return,
                Err(e) => self.err = Some(e),
            }
        }
        // No sign: no event; the error stops the step after `advance`.
        z.fill(f64::NAN);
    }
}

/// A nominal the states can be scaled by (1 for none or a bad one).
fn usable(nominal: f64) -> f64 {
    if nominal > 0.0 && nominal.is_finite() {
        nominal
    } else {
        1.0
    }
}

impl OneOde {
    /// The joint vectors of the initialized instances (each already in
    /// Continuous-Time Mode after its first event iteration).
    pub(crate) fn new<S: Slave>(nodes: &mut [Node<S>], start: f64) -> OneOde {
        let mut layout = Vec::with_capacity(nodes.len());
        let (mut nx, mut nz, mut rel) = (0, 0, f64::INFINITY);
        let mut next_event: Option<f64> = None;
        for node in nodes.iter_mut() {
            let j = member(node);
            let (n, z) = j.sizes();
            layout.push(Slice { x0: nx, n, z0: nz, nz: z });
            nx += n;
            nz += z;
            rel = rel.min(j.tolerance());
            next_event = earliest(next_event, j.next_event());
        }
        let names = nodes.iter().map(|n| n.name.as_str()).collect::<Vec<_>>().join(", ");
        let tol = Tolerances { rel, abs: rel, max_step: f64::INFINITY };
        let mut ode = OneOde {
            layout,
            y: vec![0.0; nx.max(1)],
            scale: vec![1.0; nx],
            x: vec![0.0; nx],
            dx: vec![0.0; nx],
            integrator: Integrator::new(Method::DormandPrince, nx.max(1), nz, tol),
            t: start,
            next_event,
            sig_before: Signals::default(),
            names,
            events: 0,
        };
        ode.read_states(nodes);
        ode
    }

    /// The states and nominals of every instance into the joint vector.
    fn read_states<S: Slave>(&mut self, nodes: &mut [Node<S>]) {
        for (node, s) in nodes.iter_mut().zip(&self.layout) {
            let (x, nominals) = member(node).states();
            for (i, &xi) in x.iter().enumerate().take(s.n) {
                let k = s.x0 + i;
                self.scale[k] = usable(nominals.get(i).copied().unwrap_or(1.0));
                self.y[k] = xi / self.scale[k];
            }
        }
    }

    /// Steps accepted and rejected by the joint integrator, and the joint
    /// events handled.
    pub(crate) fn counts(&self) -> (u64, u64, u64) {
        let (a, r) = self.integrator.counts();
        (a, r, self.events)
    }
}

fn earliest(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, None) => a,
        (None, b) => b,
    }
}

impl<S: Slave> Master<'_, S> {
    /// One communication step of the joint integration, from `t` to `t + h`.
    pub(crate) fn step_one_ode(&mut self, t: f64, h: f64) -> Result<(), MasterError> {
        let mut ode = self.one_ode.take().expect("built for the one-ODE algorithm");
        let r = self.integrate_one_ode(&mut ode, t, t + h);
        self.one_ode = Some(ode);
        r
    }

    fn integrate_one_ode(&mut self, ode: &mut OneOde, t: f64, t_end: f64) -> Result<(), MasterError> {
        ode.t = t;
        if self.scenario.inputs.is_some() {
            // An --input-file table set inputs at t: the cached f is stale.
            ode.integrator.inputs_changed();
        }
        let mut events = 0u32;
        while ode.t < t_end {
            let target = match ode.next_event {
                Some(te) if te <= t_end => te.max(ode.t),
                _ => t_end,
            };
            let mut eval = Eval {
                nodes: &mut self.nodes,
                sig: &mut self.sig,
                gs_order: &self.gs_order,
                feedthrough_order: &self.feedthrough_order,
                layout: &ode.layout,
                scale: &ode.scale,
                x: &mut ode.x,
                dx: &mut ode.dx,
                err: None,
            };
            let advanced = ode.integrator.advance(&mut eval, &mut ode.t, &mut ode.y, target);
            if let Some(e) = eval.err.take() {
                return Err(e.into());
            }
            let advanced = advanced.map_err(|e| {
                MasterError::Coupling(format!(
                    "{}: the one-ODE integrator (Dormand-Prince 5(4)) over {} failed: {e}",
                    self.scenario.path.display(),
                    ode.names
                ))
            })?;
            // The accepted point, and every instance told the step is complete.
            eval.at(ode.t, &ode.y)?;
            let mut asked = false;
            for node in self.nodes.iter_mut() {
                asked |= member(node).completed_step(ode.t)?;
            }
            let time_event = ode.next_event.is_some_and(|te| ode.t >= te);
            if asked || time_event || matches!(advanced, Advance::Event { .. }) {
                events += 1;
                if events > MAX_EVENTS_PER_STEP {
                    return Err(MasterError::Coupling(format!(
                        "{}: more than {MAX_EVENTS_PER_STEP} events of {} in the step to t = {t_end} s (at t = {} s): the events chatter",
                        self.scenario.path.display(),
                        ode.names,
                        ode.t
                    )));
                }
                self.event_one_ode(ode)?;
            }
        }
        Ok(())
    }

    /// The joint event iteration at `ode.t` (see the module doc).
    fn event_one_ode(&mut self, ode: &mut OneOde) -> Result<(), MasterError> {
        let t = ode.t;
        ode.events += 1;
        for node in self.nodes.iter_mut() {
            member(node).enter_event_mode()?;
        }
        let mut passes = 0;
        loop {
            let mut needed = false;
            for node in self.nodes.iter_mut() {
                needed |= member(node).new_discrete_states(t)?;
            }
            ode.sig_before.clone_from(&self.sig);
            propagate(&mut self.nodes, &mut self.sig, &self.gs_order, &self.feedthrough_order)?;
            let s = &self.sig;
            let b = &ode.sig_before;
            let changed = s.ints != b.ints
                || s.bools != b.bools
                || s.reals.iter().zip(&b.reals).any(|(x, y)| x.to_bits() != y.to_bits());
            if !needed && !changed {
                break;
            }
            passes += 1;
            if passes >= MAX_EVENT_ITERATIONS {
                return Err(MasterError::Coupling(format!(
                    "{}: the joint event iteration of {} at t = {t} s did not settle in {MAX_EVENT_ITERATIONS} passes",
                    self.scenario.path.display(),
                    ode.names
                )));
            }
        }
        let mut next_event = None;
        for node in self.nodes.iter_mut() {
            let j = member(node);
            j.enter_continuous_time_mode()?;
            next_event = earliest(next_event, j.next_event());
        }
        ode.next_event = next_event;
        ode.read_states(&mut self.nodes);
        ode.integrator.restart();
        Ok(())
    }
}
